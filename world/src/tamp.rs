//! Task-and-motion planning problems (thesis ch. 2, §2.2): a fixed robot, static boxes (the
//! environment E), movable boxes with the faces the gripper may hold and the regions they may be
//! put in, regions with a pose sampler (flat surfaces), predefined significant poses, and the
//! goal. Files live in `scenarios/tamp/`; every length is in m, every angle in rad.

use std::collections::HashSet;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::error::{Location, ScenarioError};
use crate::geometry::PoseConfig;
use crate::ids::RobotModelId;

/// Gap between a placed object and its support (m): above the planner's 2 mm margin, so an
/// object standing on a table and the gripper holding it are not counted as colliding with it.
pub const PLACE_CLEARANCE: f64 = 0.004;

/// Mass of an object whose file gives none (kg). The thesis' ch. 2 tasks disregard dynamics
/// and give no masses; 0.5 kg is a full 8 x 8 x 12 cm carton of small goods (~650 kg/m^3).
pub const DEFAULT_OBJECT_MASS: f64 = 0.5;

/// What a TAMP file must hold (appended to a missing-field error).
const NEEDS: &str = "a TAMP problem needs `name`, [robot] with `model`, at least one [[object]] and one [[goal]] (see scenarios/tamp/README.md)";

/// A TAMP problem file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TampFile {
    /// Short name (`transfer1`).
    pub name: String,
    /// What the task is, in a sentence.
    #[serde(default)]
    pub description: String,
    /// The fixed robot.
    pub robot: TampRobotConfig,
    /// Static boxes: tables, walls, shelves.
    #[serde(default)]
    pub obstacle: Vec<ObstacleConfig>,
    /// Flat surfaces where objects may be put and poses sampled.
    #[serde(default)]
    pub region: Vec<RegionConfig>,
    /// Movable boxes.
    pub object: Vec<ObjectConfig>,
    /// Predefined significant poses on regions (the finite symbolic space).
    #[serde(default)]
    pub pose: Vec<PoseDefConfig>,
    /// Goal conditions, all to hold at the end.
    pub goal: Vec<GoalConfig>,
}

/// The fixed robot of a TAMP problem.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TampRobotConfig {
    /// Model id.
    pub model: RobotModelId,
    /// `world_from_base` (default: the world origin).
    #[serde(default)]
    pub base: PoseConfig,
    /// Initial joint positions q0 (rad; default: the model's home).
    #[serde(default)]
    pub home: Option<[f64; 6]>,
}

/// A static box.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Unique name.
    pub name: String,
    /// Centre (m).
    pub center: [f64; 3],
    /// Full size (m).
    pub size: [f64; 3],
}

/// A flat, axis-aligned rectangle of allowed object centres at the height of a support surface.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionConfig {
    /// Unique name.
    pub name: String,
    /// Centre of the rectangle, on the support surface (m).
    pub center: [f64; 3],
    /// Extent along x and y (m) of the rectangle an object's footprint must stay in.
    pub size: [f64; 2],
}

/// A face of a box the gripper may hold, in the box's own frame (the robot looks along +x).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GraspFace {
    /// +z.
    Top,
    /// -x: the face towards the robot.
    Front,
    /// +x.
    Back,
    /// +y.
    Left,
    /// -y.
    Right,
}

impl GraspFace {
    /// Outward normal in the box frame.
    pub fn normal(self) -> Vector3<f64> {
        match self {
            GraspFace::Top => Vector3::z(),
            GraspFace::Front => -Vector3::x(),
            GraspFace::Back => Vector3::x(),
            GraspFace::Left => Vector3::y(),
            GraspFace::Right => -Vector3::y(),
        }
    }

    /// Snake-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            GraspFace::Top => "top",
            GraspFace::Front => "front",
            GraspFace::Back => "back",
            GraspFace::Left => "left",
            GraspFace::Right => "right",
        }
    }
}

/// A movable box.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectConfig {
    /// Unique name.
    pub name: String,
    /// Full size (m).
    pub size: [f64; 3],
    /// Faces the gripper may hold.
    pub grasps: Vec<GraspFace>,
    /// Regions it may be put in.
    pub regions: Vec<String>,
    /// Where it starts: its centre and yaw (`{ xyz = [..], rpy = [0, 0, yaw] }`).
    pub start: PoseConfig,
    /// Display colour (`red`, `blue`); no effect on planning.
    #[serde(default)]
    pub color: Option<String>,
    /// Mass (kg) in physics; no effect on planning. Default [`DEFAULT_OBJECT_MASS`].
    #[serde(default)]
    pub mass: Option<f64>,
}

/// A predefined significant pose: an object centre over a region point.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseDefConfig {
    /// Unique name.
    pub name: String,
    /// The region it lies in.
    pub region: String,
    /// Object centre in x and y (m).
    pub xy: [f64; 2],
    /// Rotation about z (rad).
    #[serde(default)]
    pub yaw: f64,
}

/// A goal condition: `object` in `region` (the unlimited symbolic space), at the predefined
/// pose `pose` (the finite one, as the thesis' comparison ran), or both.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalConfig {
    /// The object.
    pub object: String,
    /// The region it must end in.
    #[serde(default)]
    pub region: Option<String>,
    /// The pose it must end at.
    #[serde(default)]
    pub pose: Option<String>,
}

/// A validated TAMP problem.
#[derive(Debug, Clone, PartialEq)]
pub struct TampProblem {
    /// Short name.
    pub name: String,
    /// What the task is.
    pub description: String,
    /// The robot.
    pub robot: RobotModelId,
    /// `world_from_base`.
    pub world_from_base: Isometry3<f64>,
    /// q0 (rad).
    pub home: [f64; 6],
    /// Static boxes.
    pub obstacles: Vec<Obstacle>,
    /// Regions.
    pub regions: Vec<Region>,
    /// Movable boxes.
    pub objects: Vec<TampObject>,
    /// Predefined poses on regions.
    pub poses: Vec<RegionPose>,
    /// The predefined poses' names, in order.
    pub pose_names: Vec<String>,
    /// Goal conditions.
    pub goals: Vec<Goal>,
}

/// A static box.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Name.
    pub name: String,
    /// `world_from_box`: its centre.
    pub world_from_box: Isometry3<f64>,
    /// Full size (m).
    pub size: Vector3<f64>,
}

/// A region of allowed object centres.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Name.
    pub name: String,
    /// Centre on the support surface (m).
    pub center: Vector3<f64>,
    /// Extent in x and y (m).
    pub size: [f64; 2],
}

impl Region {
    /// Whether a box of `size` centred at `xy` with `yaw` has its footprint inside.
    pub fn holds(&self, size: &Vector3<f64>, xy: [f64; 2], yaw: f64) -> bool {
        let (s, c) = yaw.sin_cos();
        let half_x = (c.abs() * size.x + s.abs() * size.y) / 2.0;
        let half_y = (s.abs() * size.x + c.abs() * size.y) / 2.0;
        let eps = 1e-9;
        (xy[0] - self.center.x).abs() + half_x <= self.size[0] / 2.0 + eps
            && (xy[1] - self.center.y).abs() + half_y <= self.size[1] / 2.0 + eps
    }
}

/// A movable box.
#[derive(Debug, Clone, PartialEq)]
pub struct TampObject {
    /// Name.
    pub name: String,
    /// Full size (m).
    pub size: Vector3<f64>,
    /// Faces it may be held by.
    pub grasps: Vec<GraspFace>,
    /// Indices of the regions it may be put in.
    pub regions: Vec<usize>,
    /// `world_from_object` at the start.
    pub world_from_start: Isometry3<f64>,
    /// Display colour.
    pub color: Option<String>,
    /// Mass (kg).
    pub mass: f64,
}

/// A significant pose on a region (object-independent: the centre height follows the object).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionPose {
    /// Region index.
    pub region: usize,
    /// Object centre x, y (m).
    pub xy: [f64; 2],
    /// Rotation about z (rad).
    pub yaw: f64,
}

/// Where a goal wants its object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalTarget {
    /// Anywhere in the region (index).
    Region(usize),
    /// At the predefined pose (index into `poses`).
    Pose(usize),
}

/// A goal condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Goal {
    /// Object index.
    pub object: usize,
    /// The region it must end in (unlimited symbolic space).
    pub region: Option<usize>,
    /// The pose it must end at (finite symbolic space).
    pub pose: Option<usize>,
}

impl Goal {
    /// The condition in force: the pose in the finite space (else the region), the region in
    /// the unlimited one (else the pose).
    pub fn target(&self, finite: bool) -> GoalTarget {
        match (finite, self.pose, self.region) {
            (true, Some(p), _) | (false, Some(p), None) => GoalTarget::Pose(p),
            (_, _, Some(r)) => GoalTarget::Region(r),
            (_, None, None) => unreachable!("validation asks for one of them"),
        }
    }
}

impl TampProblem {
    /// The cell this problem describes, as a scenario the twin builds: the robot on its base,
    /// the obstacles as static solids, the objects as loose boxes at their start poses, the
    /// simulated vacuum block of thesis ch. 2 (0.1 x 0.1 x 0.11 m) as the gripper.
    pub fn scenario(&self, seed: u64) -> crate::Scenario {
        use crate::cell::{CellConfig, LooseBoxConfig, SolidConfig, TableCellConfig};
        use crate::scenario::{Backend, GripperConfig, RobotConfig, SimConfig};
        let table = TableCellConfig {
            robot_base: PoseConfig::from_isometry(&self.world_from_base),
            obstacles: self
                .obstacles
                .iter()
                .map(|o| SolidConfig {
                    name: o.name.clone(),
                    pose: PoseConfig::from_isometry(&o.world_from_box),
                    size: o.size.into(),
                })
                .collect(),
            boxes: self
                .objects
                .iter()
                .map(|o| LooseBoxConfig {
                    name: o.name.clone(),
                    pose: PoseConfig::from_isometry(&o.world_from_start),
                    size: o.size.into(),
                    mass: o.mass,
                })
                .collect(),
        };
        crate::Scenario {
            name: self.name.clone(),
            description: self.description.clone(),
            seed,
            backend: Backend::Sim,
            robot: RobotConfig {
                model: self.robot,
                home: Some(self.home),
            },
            gripper: GripperConfig {
                model: crate::GripperId::VacuumBlock,
                cup: None,
            },
            grasp_offset: None,
            sim: SimConfig::default(),
            cell: CellConfig::Table(table),
            pallets: Vec::new(),
            pegs: Vec::new(),
            deposits: Vec::new(),
            camera: None,
        }
    }

    /// Read, parse and validate a TAMP problem file.
    pub fn load(path: &Path) -> Result<TampProblem, ScenarioError> {
        let src = crate::scenario::read_text(path)?;
        TampProblem::from_toml_str(&src, path)
    }

    /// Parse and validate TAMP problem text; `path` names it in errors.
    pub fn from_toml_str(src: &str, path: &Path) -> Result<TampProblem, ScenarioError> {
        if crate::scenario::is_tamp_problem(src) == Some(false) {
            return Err(ScenarioError::WrongKind {
                path: path.to_path_buf(),
                what: "a cell scenario ([cell], [[pallets]])",
                expected: "a TAMP problem",
                fix: "run it with `palletwin run FILE` or check it with `palletwin scenario check FILE`",
            });
        }
        let file: TampFile = crate::scenario::parse_toml(src, path, NEEDS)?;
        file.validate(path)
    }

    /// `world_from_object` of object `o` standing at region pose `p`.
    pub fn world_from_object_at(&self, o: usize, p: &RegionPose) -> Isometry3<f64> {
        let r = &self.regions[p.region];
        let z = r.center.z + self.objects[o].size.z / 2.0 + PLACE_CLEARANCE;
        Isometry3::from_parts(
            Translation3::new(p.xy[0], p.xy[1], z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.yaw),
        )
    }

    /// Name of the predefined pose `i`.
    pub fn pose_name(&self, i: usize) -> String {
        match self.pose_names.get(i) {
            Some(name) => name.clone(),
            None => format!("{}/{}", self.regions[self.poses[i].region].name, i),
        }
    }
}

impl TampFile {
    /// Check names, references, sizes and poses; resolve them into a problem.
    pub fn validate(self, path: &Path) -> Result<TampProblem, ScenarioError> {
        let invalid = |field: String, message: String, fix: &str| ScenarioError::Invalid {
            location: Location {
                path: path.to_path_buf(),
                line_col: None,
                field: Some(field),
            },
            message,
            fix: fix.to_string(),
        };
        let mut names = HashSet::new();
        let mut unique = |field: String, name: &str| {
            if name.is_empty() || !names.insert(name.to_string()) {
                Err(invalid(
                    field,
                    format!("name `{name}` is empty or used twice"),
                    "give every obstacle, region, object and pose its own non-empty name",
                ))
            } else {
                Ok(())
            }
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let positive = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x > 0.0);
        let home = self
            .robot
            .home
            .unwrap_or_else(|| self.robot.model.default_home());
        if !finite(&home) || !finite(&self.robot.base.xyz) || !finite(&self.robot.base.rpy) {
            return Err(invalid(
                "robot".into(),
                "a number is not finite".into(),
                "write finite numbers for `base` and `home`",
            ));
        }
        let mut obstacles = Vec::new();
        for (i, o) in self.obstacle.iter().enumerate() {
            unique(format!("obstacle[{i}].name"), &o.name)?;
            if !finite(&o.center) || !positive(&o.size) {
                return Err(invalid(
                    format!("obstacle[{i}]"),
                    format!("`{}`: centre not finite or a size not positive", o.name),
                    "write a finite `center` and three positive `size` values (m)",
                ));
            }
            obstacles.push(Obstacle {
                name: o.name.clone(),
                world_from_box: Isometry3::translation(o.center[0], o.center[1], o.center[2]),
                size: Vector3::from(o.size),
            });
        }
        let mut regions = Vec::new();
        for (i, r) in self.region.iter().enumerate() {
            unique(format!("region[{i}].name"), &r.name)?;
            if !finite(&r.center) || !positive(&r.size) {
                return Err(invalid(
                    format!("region[{i}]"),
                    format!("`{}`: centre not finite or a size not positive", r.name),
                    "write a finite `center` and two positive `size` values (m)",
                ));
            }
            regions.push(Region {
                name: r.name.clone(),
                center: Vector3::from(r.center),
                size: r.size,
            });
        }
        let region_index = |field: String, name: &str| {
            self.region
                .iter()
                .position(|r| r.name == name)
                .ok_or_else(|| {
                    invalid(
                        field,
                        format!("no region named `{name}`"),
                        "name one of the [[region]] entries",
                    )
                })
        };
        if self.object.is_empty() {
            return Err(invalid(
                "object".into(),
                "no movable object".into(),
                "add at least one [[object]]",
            ));
        }
        let mut objects = Vec::new();
        for (i, o) in self.object.iter().enumerate() {
            unique(format!("object[{i}].name"), &o.name)?;
            if !positive(&o.size) || !finite(&o.start.xyz) || !finite(&o.start.rpy) {
                return Err(invalid(
                    format!("object[{i}]"),
                    format!("`{}`: a size not positive or the start not finite", o.name),
                    "write three positive `size` values (m) and a finite `start`",
                ));
            }
            let mass = o.mass.unwrap_or(DEFAULT_OBJECT_MASS);
            if !(mass.is_finite() && mass > 0.0) {
                return Err(invalid(
                    format!("object[{i}].mass"),
                    format!("`{}`: mass {mass} is not a positive number", o.name),
                    "give the mass in kg, or leave `mass` out for 0.5 kg",
                ));
            }
            if o.grasps.is_empty() {
                return Err(invalid(
                    format!("object[{i}].grasps"),
                    format!("`{}` has no grasp face", o.name),
                    "list at least one of top, front, back, left, right",
                ));
            }
            let object_regions = o
                .regions
                .iter()
                .enumerate()
                .map(|(k, r)| region_index(format!("object[{i}].regions[{k}]"), r))
                .collect::<Result<Vec<_>, _>>()?;
            objects.push(TampObject {
                name: o.name.clone(),
                size: Vector3::from(o.size),
                grasps: o.grasps.clone(),
                regions: object_regions,
                world_from_start: o.start.isometry(),
                color: o.color.clone(),
                mass,
            });
        }
        let mut poses = Vec::new();
        for (i, p) in self.pose.iter().enumerate() {
            unique(format!("pose[{i}].name"), &p.name)?;
            let region = region_index(format!("pose[{i}].region"), &p.region)?;
            if !finite(&p.xy) || !p.yaw.is_finite() {
                return Err(invalid(
                    format!("pose[{i}]"),
                    format!("`{}`: not finite", p.name),
                    "write finite `xy` (m) and `yaw` (rad)",
                ));
            }
            let fits = objects
                .iter()
                .filter(|o| o.regions.contains(&region))
                .any(|o| regions[region].holds(&o.size, p.xy, p.yaw));
            if !fits {
                return Err(invalid(
                    format!("pose[{i}].xy"),
                    format!(
                        "`{}`: no object allowed in `{}` fits inside it there",
                        p.name, p.region
                    ),
                    "move the pose inside the region by at least half an object's footprint",
                ));
            }
            poses.push(RegionPose {
                region,
                xy: p.xy,
                yaw: p.yaw,
            });
        }
        if self.goal.is_empty() {
            return Err(invalid(
                "goal".into(),
                "no goal condition".into(),
                "add at least one [[goal]] with `object` and `region` or `pose`",
            ));
        }
        let mut goals = Vec::new();
        for (i, g) in self.goal.iter().enumerate() {
            let object = self
                .object
                .iter()
                .position(|o| o.name == g.object)
                .ok_or_else(|| {
                    invalid(
                        format!("goal[{i}].object"),
                        format!("no object named `{}`", g.object),
                        "name one of the [[object]] entries",
                    )
                })?;
            if g.region.is_none() && g.pose.is_none() {
                return Err(invalid(
                    format!("goal[{i}]"),
                    "give `region`, `pose` or both".into(),
                    "write `region = \"...\"` and/or `pose = \"...\"`",
                ));
            }
            let region = match &g.region {
                Some(r) => {
                    let r = region_index(format!("goal[{i}].region"), r)?;
                    if !objects[object].regions.contains(&r) {
                        return Err(invalid(
                            format!("goal[{i}].region"),
                            format!("`{}` may not be put in that region", g.object),
                            "add the region to the object's `regions`",
                        ));
                    }
                    Some(r)
                }
                None => None,
            };
            let pose = match &g.pose {
                Some(p) => {
                    let p = self.pose.iter().position(|d| &d.name == p).ok_or_else(|| {
                        invalid(
                            format!("goal[{i}].pose"),
                            format!("no pose named `{p}`"),
                            "name one of the [[pose]] entries",
                        )
                    })?;
                    if !objects[object].regions.contains(&poses[p].region)
                        || region.is_some_and(|r| r != poses[p].region)
                    {
                        return Err(invalid(
                            format!("goal[{i}].pose"),
                            format!(
                                "`{}` may not be put in that pose's region, or it is not the goal's region",
                                g.object
                            ),
                            "pick a pose on the goal region, in one of the object's `regions`",
                        ));
                    }
                    Some(p)
                }
                None => None,
            };
            if goals.iter().any(|h: &Goal| h.object == object) {
                return Err(invalid(
                    format!("goal[{i}].object"),
                    format!("a second goal for `{}`", g.object),
                    "give each object at most one goal condition",
                ));
            }
            goals.push(Goal {
                object,
                region,
                pose,
            });
        }
        Ok(TampProblem {
            name: self.name,
            description: self.description,
            robot: self.robot.model,
            world_from_base: self.robot.base.isometry(),
            home,
            obstacles,
            regions,
            objects,
            pose_names: self.pose.iter().map(|p| p.name.clone()).collect(),
            poses,
            goals,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
name = "t"
[robot]
model = "ur10"
[[obstacle]]
name = "table"
center = [0.6, 0, 0.2]
size = [0.4, 0.4, 0.4]
[[region]]
name = "table"
center = [0.6, 0, 0.4]
size = [0.4, 0.4]
"#;

    fn with(extra: &str) -> Result<TampProblem, ScenarioError> {
        TampProblem::from_toml_str(&format!("{OK}{extra}"), Path::new("t.toml"))
    }

    #[test]
    fn errors_name_the_field_and_the_fix() {
        // `table` is both an obstacle and a region.
        let e = with("[[object]]\nname = \"a\"\nsize = [0.1, 0.1, 0.1]\ngrasps = [\"top\"]\nregions = [\"table\"]\nstart = { xyz = [0.6, 0, 0.45] }\n[[goal]]\nobject = \"a\"\nregion = \"table\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("region[0].name") && e.contains("fix:"), "{e}");
        let ok = OK.replace(
            "name = \"table\"\ncenter = [0.6, 0, 0.4]",
            "name = \"top\"\ncenter = [0.6, 0, 0.4]",
        );
        let parse = |extra: &str| {
            TampProblem::from_toml_str(&format!("{ok}{extra}"), Path::new("t.toml"))
                .map_err(|e| e.to_string())
        };
        let object = "[[object]]\nname = \"a\"\nsize = [0.1, 0.1, 0.1]\ngrasps = [\"top\"]\nregions = [\"top\"]\nstart = { xyz = [0.6, 0, 0.45] }\n";
        let p = parse(&format!(
            "{object}[[goal]]\nobject = \"a\"\nregion = \"top\"\n"
        ))
        .unwrap();
        assert_eq!(p.goals[0].target(true), GoalTarget::Region(0));
        let e = parse(&format!(
            "{object}[[goal]]\nobject = \"b\"\nregion = \"top\"\n"
        ))
        .unwrap_err();
        assert!(e.contains("goal[0].object") && e.contains("`b`"), "{e}");
        let e = parse(&format!("{object}[[goal]]\nobject = \"a\"\n")).unwrap_err();
        assert!(e.contains("`region`, `pose` or both"), "{e}");
        let e = parse(&format!(
            "{object}[[pose]]\nname = \"p\"\nregion = \"top\"\nxy = [0.79, 0]\n[[goal]]\nobject = \"a\"\npose = \"p\"\n"
        ))
        .unwrap_err();
        assert!(e.contains("pose[0].xy") && e.contains("fits"), "{e}");
        let e = parse(&object.replace("[\"top\"]\nregions", "[\"side\"]\nregions")).unwrap_err();
        assert!(
            e.contains("object[0].grasps") || e.contains("grasps"),
            "{e}"
        );
        let e = parse("[[goal]]\nobject = \"a\"\nregion = \"top\"\n").unwrap_err();
        assert!(e.contains("object"), "{e}");
    }

    #[test]
    fn a_footprint_must_fit_its_region() {
        let r = Region {
            name: "r".into(),
            center: Vector3::new(0.0, 0.0, 0.5),
            size: [0.4, 0.2],
        };
        let s = Vector3::new(0.1, 0.2, 0.1);
        assert!(r.holds(&s, [0.15, 0.0], 0.0));
        assert!(!r.holds(&s, [0.16, 0.0], 0.0));
        // Turned a quarter, the 0.2 m side lies along x.
        assert!(r.holds(&s, [0.1, 0.05], std::f64::consts::FRAC_PI_2));
        assert!(!r.holds(&s, [0.11, 0.05], std::f64::consts::FRAC_PI_2));
    }
}
