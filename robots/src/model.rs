//! The six cobot models: their URDFs (written by the project, embedded), datasheet facts, and
//! the kinematics built from them.

use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

use world::RobotModelId;

use crate::chain::{DOF, JointLimit, Joints, KinematicChain};
use crate::error::RobotsError;
use crate::ik::{IkOptions, UrDh, nearest_equivalent, random_joints, solve_numeric};
use crate::urdf::parse_chain;

/// Datasheet facts (thesis Table 1.1; UR10e from thesis §3.2.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datasheet {
    /// Vendor and model, as printed.
    pub name: &'static str,
    /// Rated payload (kg).
    pub payload_kg: f64,
    /// Rated reach (m).
    pub reach_m: f64,
    /// Arm mass (kg).
    pub weight_kg: f64,
}

/// How the vendor measures reach (they differ), so it can be recomputed from the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReachDefinition {
    /// Largest distance from the J2 axis point (J2 frame origin) to a point on the tool axis
    /// `offset` m behind the flange (0 = the flange centre; HC20DT: the wrist centre, 0.2 m).
    FromShoulderPoint {
        /// Distance behind the flange along its z axis (m).
        offset: f64,
    },
    /// Largest distance from the J2 axis line to a point `offset` m behind the flange (UR: the
    /// wrist 2/3 intersection, d6 behind the flange, reproduces |a2| + |a3| + d5).
    FromShoulderAxis {
        /// Distance behind the flange along its z axis (m).
        offset: f64,
    },
}

/// Which IK solver a model uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkSolver {
    /// Closed form, all solutions (UR family).
    UrClosedForm(UrDh),
    /// Levenberg-Marquardt with random restarts.
    Numeric,
}

/// One cobot model: description, limits and kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// Id.
    pub id: RobotModelId,
    /// Datasheet facts.
    pub datasheet: Datasheet,
    /// The chain from `base_link` to `tool0`.
    pub chain: KinematicChain,
    /// Joint acceleration limits (rad/s^2); see `acceleration_limits` for sources.
    pub acceleration: [f64; DOF],
    /// How reach is defined for this model.
    pub reach_definition: ReachDefinition,
    /// The IK solver.
    pub ik_solver: IkSolver,
}

/// The URDF text the project ships for `id`.
pub fn urdf_source(id: RobotModelId) -> &'static str {
    match id {
        RobotModelId::Ur10 => include_str!("../urdf/ur10.urdf"),
        RobotModelId::Ur10e => include_str!("../urdf/ur10e.urdf"),
        RobotModelId::Crx10ia => include_str!("../urdf/crx10ia.urdf"),
        RobotModelId::Crx10iaL => include_str!("../urdf/crx10ia_l.urdf"),
        RobotModelId::H2515 => include_str!("../urdf/h2515.urdf"),
        RobotModelId::Hc20dt => include_str!("../urdf/hc20dt.urdf"),
    }
}

/// The convex hulls of the vendor's collision meshes the project ships for `id`
/// (robots/hulls, written by scripts/fit_hulls.py).
pub fn hull_source(id: RobotModelId) -> &'static str {
    match id {
        RobotModelId::Ur10 => include_str!("../hulls/ur10.json"),
        RobotModelId::Ur10e => include_str!("../hulls/ur10e.json"),
        RobotModelId::Crx10ia => include_str!("../hulls/crx10ia.json"),
        RobotModelId::Crx10iaL => include_str!("../hulls/crx10ia_l.json"),
        RobotModelId::H2515 => include_str!("../hulls/h2515.json"),
        RobotModelId::Hc20dt => include_str!("../hulls/hc20dt.json"),
    }
}

/// How a model's links are shaped for collision checking against the environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LinkGeometry {
    /// The URDF's capsules: each holds its link's vendor mesh, a few centimetres proud of it
    /// at its round ends and across flat housings.
    #[default]
    Capsules,
    /// One convex hull per link of the vendor's collision meshes (robots/hulls): the tightest
    /// convex shape holding the mesh, as MoveIt + FCL would check a convex collision mesh.
    Hulls,
}

impl LinkGeometry {
    /// Every value, in order.
    pub const ALL: [LinkGeometry; 2] = [LinkGeometry::Capsules, LinkGeometry::Hulls];

    /// The CLI and CSV name.
    pub fn as_str(self) -> &'static str {
        match self {
            LinkGeometry::Capsules => "capsules",
            LinkGeometry::Hulls => "hulls",
        }
    }
}

impl std::str::FromStr for LinkGeometry {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        LinkGeometry::ALL
            .into_iter()
            .find(|g| g.as_str() == s)
            .ok_or_else(|| format!("unknown link geometry `{s}`; use capsules or hulls"))
    }
}

fn datasheet(id: RobotModelId) -> Datasheet {
    let (name, payload_kg, reach_m, weight_kg) = match id {
        RobotModelId::Ur10 => ("Universal Robots UR10", 10.0, 1.300, 28.9),
        RobotModelId::Ur10e => ("Universal Robots UR10e", 12.5, 1.300, 33.5),
        RobotModelId::Crx10ia => ("FANUC CRX-10iA", 10.0, 1.249, 40.0),
        RobotModelId::Crx10iaL => ("FANUC CRX-10iA/L", 10.0, 1.418, 40.0),
        RobotModelId::H2515 => ("Doosan H2515", 25.0, 1.500, 72.0),
        RobotModelId::Hc20dt => ("Yaskawa HC20DT", 20.0, 1.700, 140.0),
    };
    Datasheet {
        name,
        payload_kg,
        reach_m,
        weight_kg,
    }
}

/// Joint acceleration limits (rad/s^2). Only Doosan publishes them (100, 70, 100, 180, 180,
/// 225 deg/s^2, DRCF controller file). For the others palletwin assumes the same ratio to each
/// joint's speed limit as Doosan's (about 1 s to full speed), a conservative choice for planning.
fn acceleration_limits(id: RobotModelId, limits: &[JointLimit; DOF]) -> [f64; DOF] {
    match id {
        RobotModelId::H2515 => [100.0, 70.0, 100.0, 180.0, 180.0, 225.0].map(f64::to_radians),
        _ => std::array::from_fn(|i| limits[i].velocity),
    }
}

impl RobotModel {
    /// The model `id` from the project's embedded URDF.
    pub fn load(id: RobotModelId) -> Result<RobotModel, RobotsError> {
        let chain = parse_chain(
            urdf_source(id),
            &format!("robots/urdf/{}.urdf", id.as_str()),
        )?;
        Ok(RobotModel::from_chain(id, chain))
    }

    /// The model `id` with its links shaped as `geometry` says.
    pub fn load_with(id: RobotModelId, geometry: LinkGeometry) -> Result<RobotModel, RobotsError> {
        let model = RobotModel::load(id)?;
        match geometry {
            LinkGeometry::Capsules => Ok(model),
            LinkGeometry::Hulls => model.with_hulls(
                hull_source(id),
                &format!("robots/hulls/{}.json", id.as_str()),
            ),
        }
    }

    /// This model with each link's environment shapes (`ChainLink::collisions`) replaced by the
    /// rounded convex hull that `json` gives for it (scripts/fit_hulls.py's format: `links`, a
    /// map from link name to `points`, in m in the link frame, and the `radius` the points'
    /// hull is grown by to hold the mesh); a link's own self-collision shapes
    /// (`self_collisions`) stay. Every link with collision shapes must have a hull.
    pub fn with_hulls(mut self, json: &str, source_name: &str) -> Result<RobotModel, RobotsError> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct LinkHull {
            radius: f64,
            points: Vec<[f64; 3]>,
        }
        #[derive(serde::Deserialize)]
        struct HullFile {
            links: std::collections::BTreeMap<String, LinkHull>,
        }
        let err = |message: String| RobotsError::Urdf {
            source_name: source_name.to_string(),
            message,
        };
        let file: HullFile = serde_json::from_str(json).map_err(|e| {
            err(format!(
                "not a hull file ({e}); regenerate it: bash scripts/fit_hulls.sh"
            ))
        })?;
        for link in self
            .chain
            .links
            .iter_mut()
            .filter(|l| !l.collisions.is_empty())
        {
            let hull = file.links.get(&link.name).ok_or_else(|| {
                err(format!(
                    "no hull for link `{}`; regenerate the file: bash scripts/fit_hulls.sh",
                    link.name
                ))
            })?;
            let points = &hull.points;
            if !(hull.radius.is_finite() && (0.0..0.1).contains(&hull.radius)) {
                return Err(err(format!(
                    "links.{}.radius = {}: give a rounding radius in [0, 0.1) m",
                    link.name, hull.radius
                )));
            }
            if points.len() < 4 || points.iter().flatten().any(|v| !v.is_finite()) {
                return Err(err(format!(
                    "links.{}.points: {} points; a hull needs at least 4 finite points",
                    link.name,
                    points.len()
                )));
            }
            // The shape frame at the centre of the points' bounding box: the planner's fast
            // stage bounds a shape by its box about the shape origin.
            let (lo, hi) = points.iter().fold(
                ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
                |(lo, hi), p| {
                    (
                        std::array::from_fn(|i| lo[i].min(p[i])),
                        std::array::from_fn(|i| hi[i].max(p[i])),
                    )
                },
            );
            let centre = nalgebra::Vector3::from(std::array::from_fn(|i| (lo[i] + hi[i]) / 2.0));
            let points: Vec<nalgebra::Point3<f64>> = points
                .iter()
                .map(|p| nalgebra::Point3::from(nalgebra::Vector3::from(*p) - centre))
                .collect();
            link.collisions = vec![crate::chain::LinkCollision {
                link_from_shape: nalgebra::Isometry3::translation(centre.x, centre.y, centre.z),
                shape: crate::chain::CollisionShape::ConvexHull {
                    points: points.into(),
                    radius: hull.radius,
                },
            }];
        }
        Ok(self)
    }

    /// The model `id` with its kinematics from a URDF file on disk (for checking a changed or
    /// calibrated description).
    pub fn load_urdf_file(id: RobotModelId, path: &Path) -> Result<RobotModel, RobotsError> {
        let xml = std::fs::read_to_string(path).map_err(|source| RobotsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let chain = parse_chain(&xml, &path.display().to_string())?;
        Ok(RobotModel::from_chain(id, chain))
    }

    fn from_chain(id: RobotModelId, chain: KinematicChain) -> RobotModel {
        let ik_solver = match id {
            RobotModelId::Ur10 | RobotModelId::Ur10e => UrDh::from_chain(&chain)
                .map(IkSolver::UrClosedForm)
                .unwrap_or(IkSolver::Numeric),
            _ => IkSolver::Numeric,
        };
        let reach_definition = match (id, ik_solver) {
            (_, IkSolver::UrClosedForm(dh)) => ReachDefinition::FromShoulderAxis { offset: dh.d6 },
            (RobotModelId::Hc20dt, _) => ReachDefinition::FromShoulderPoint { offset: 0.2 },
            _ => ReachDefinition::FromShoulderPoint { offset: 0.0 },
        };
        let acceleration = acceleration_limits(id, &chain.limits());
        RobotModel {
            id,
            datasheet: datasheet(id),
            chain,
            acceleration,
            reach_definition,
            ik_solver,
        }
    }

    /// `base_from_flange` for `q`.
    pub fn flange_pose(&self, q: &Joints) -> Isometry3<f64> {
        self.chain.flange_pose(q)
    }

    /// Every IK solution found for `base_from_flange`, within joint limits. Closed form (UR):
    /// all of up to 8, each joint in (-pi, pi]. Numeric: distinct solutions from
    /// `opts.attempts` seeded starts (the model's home first).
    pub fn ik_all(&self, base_from_flange: &Isometry3<f64>, opts: &IkOptions) -> Vec<Joints> {
        match self.ik_solver {
            IkSolver::UrClosedForm(dh) => dh
                .solve(base_from_flange)
                .into_iter()
                .filter(|q| self.chain.within_limits(q, 1e-12))
                .collect(),
            IkSolver::Numeric => solve_numeric(
                &self.chain,
                base_from_flange,
                &[self.id.default_home()],
                opts,
                false,
            ),
        }
    }

    /// The IK solution nearest `seed` in joint space (each joint's 2 pi-equivalent nearest the
    /// seed, within limits). Numeric models descend from the seed first, then restart randomly.
    pub fn ik_near(
        &self,
        base_from_flange: &Isometry3<f64>,
        seed: &Joints,
        opts: &IkOptions,
    ) -> Option<Joints> {
        let limits = self.chain.limits();
        let candidates = match self.ik_solver {
            IkSolver::UrClosedForm(dh) => dh.solve(base_from_flange),
            IkSolver::Numeric => solve_numeric(&self.chain, base_from_flange, &[*seed], opts, true),
        };
        candidates
            .iter()
            .filter_map(|q| nearest_equivalent(q, seed, &limits))
            .min_by(|a, b| joint_distance(a, seed).total_cmp(&joint_distance(b, seed)))
    }

    /// The reach as the vendor defines it, recomputed from the chain by maximising over joint
    /// space (random samples, then coordinate ascent). Deterministic.
    pub fn reach(&self) -> f64 {
        let limits = self.chain.limits();
        let distance = |q: &Joints| self.reach_distance(q);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut best_q = [0.0; DOF];
        let mut best = distance(&best_q);
        for _ in 0..4000 {
            let q = random_joints(&mut rng, &limits);
            let d = distance(&q);
            if d > best {
                best = d;
                best_q = q;
            }
        }
        let mut step = 0.2;
        while step > 1e-7 {
            let mut improved = false;
            for i in 0..DOF {
                for sign in [1.0, -1.0] {
                    let mut q = best_q;
                    q[i] = (q[i] + sign * step).clamp(limits[i].lower, limits[i].upper);
                    let d = distance(&q);
                    if d > best {
                        best = d;
                        best_q = q;
                        improved = true;
                    }
                }
            }
            if !improved {
                step /= 2.0;
            }
        }
        best
    }

    fn reach_distance(&self, q: &Joints) -> f64 {
        let frames = self.chain.frames(q);
        let shoulder = frames.base_from_frame[2];
        let flange = frames.base_from_flange;
        let (offset, along_axis) = match self.reach_definition {
            ReachDefinition::FromShoulderPoint { offset } => (offset, false),
            ReachDefinition::FromShoulderAxis { offset } => (offset, true),
        };
        let point = flange.translation.vector - offset * (flange.rotation * Vector3::z());
        let v = point - shoulder.translation.vector;
        if along_axis {
            let axis = shoulder.rotation * self.chain.joints[1].axis.into_inner();
            (v - axis * axis.dot(&v)).norm()
        } else {
            v.norm()
        }
    }
}

/// Euclidean distance between joint vectors (rad).
pub fn joint_distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

impl RobotModel {
    /// Check a scenario's start joints against this model's limits.
    pub fn check_home(&self, home: &Joints) -> Result<(), world::FieldProblem> {
        for (i, (q, l)) in home.iter().zip(self.chain.limits()).enumerate() {
            if !l.contains(*q, 1e-12) {
                return Err(world::FieldProblem {
                    field: format!("robot.home[{i}]"),
                    message: format!(
                        "{} = {q} rad is outside the joint's range [{:.4}, {:.4}] rad",
                        self.chain.joints[i].name, l.lower, l.upper
                    ),
                    fix:
                        "give joint positions in rad within the model's limits (`palletwin robots`)"
                            .into(),
                });
            }
        }
        Ok(())
    }
}
