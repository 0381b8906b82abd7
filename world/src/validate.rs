//! Semantic checks of a resolved scenario. The first problem found is reported, with the field
//! path, the line it is on (when the file wrote that field) and how to fix it.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use crate::cell::{BasePolicy, CellConfig, D_RANGE, H_RANGE, MobileMount, RackCellConfig, Y_LIMIT};
use crate::error::{Location, ScenarioError, line_col};
use crate::geometry::{OrientedBox, PoseConfig};
use crate::load::{LoadConfig, PalletConfig};
use crate::scenario::{
    DEFAULT_PREDICTION_DISTANCE, DEFAULT_SUBSTEPS, GRASP_OFFSET_MAX_ROTATION,
    GRASP_OFFSET_MAX_TRANSLATION, GraspOffsetConfig, PAYLOAD_MASS_MAX, PREDICTION_DISTANCE_RANGE,
    SUBSTEPS_RANGE, Scenario, SimConfig,
};
use crate::scene::Scene;

/// Boxes or solids may touch; they interpenetrate when the overlap exceeds this (m).
pub const OVERLAP_TOLERANCE: f64 = 1e-6;

type Check = Result<(), ScenarioError>;

pub(crate) struct Validator<'a> {
    src: &'a str,
    path: &'a Path,
}

impl<'a> Validator<'a> {
    pub(crate) fn new(src: &'a str, path: &'a Path) -> Self {
        Validator { src, path }
    }

    pub(crate) fn invalid(
        &self,
        field: &str,
        message: String,
        fix: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError::Invalid {
            location: Location {
                path: PathBuf::from(self.path),
                line_col: locate(self.src, field),
                field: Some(field.to_string()),
            },
            message,
            fix: fix.into(),
        }
    }

    /// Of two fields that clash, the one the file writes (so the error has a line), else the
    /// first.
    fn written<'f>(&self, first: &'f str, second: &'f str) -> &'f str {
        if locate_exact(self.src, first) || !locate_exact(self.src, second) {
            first
        } else {
            second
        }
    }

    /// Names of one kind of thing are unique (scene object names are built from them).
    fn unique(&self, seen: &mut HashSet<String>, kind: &str, name: &str, field: &str) -> Check {
        if seen.insert(format!("{kind}/{name}")) {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("{kind} name `{name}` is used twice"),
                format!("give every {kind} its own name"),
            ))
        }
    }

    fn positive(&self, field: &str, value: f64) -> Check {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("must be a positive length or mass, got {value}"),
                "give a finite number > 0 in SI units (m, kg)",
            ))
        }
    }

    fn finite_pose(&self, field: &str, pose: &PoseConfig) -> Check {
        if pose.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("pose has a non-finite number: {pose:?}"),
                "write xyz in m and rpy in rad as finite numbers",
            ))
        }
    }

    pub(crate) fn validate(&self, s: &Scenario) -> Check {
        if s.name.trim().is_empty() {
            return Err(self.invalid(
                "name",
                "is empty".into(),
                "name the scenario; recordings are named after it",
            ));
        }
        if let Some(bad) = s.robot.home().iter().find(|v| !v.is_finite()) {
            return Err(self.invalid(
                "robot.home",
                format!("joint value {bad} is not finite"),
                "give six joint positions in rad",
            ));
        }
        if let Some(offset) = &s.grasp_offset {
            self.grasp_offset(offset)?;
        }
        self.sim(&s.sim)?;
        self.camera(s)?;
        match &s.cell {
            CellConfig::Rack(rack) => self.rack(s, rack)?,
            CellConfig::Cart(cart) => {
                self.finite_pose("cell.cart.pose", &cart.pose)?;
                if !cart.robot_yaw.is_finite() {
                    return Err(self.invalid(
                        "cell.cart.robot_yaw",
                        "is not finite".into(),
                        "give the yaw in rad",
                    ));
                }
            }
            CellConfig::Table(_) => {
                return Err(self.invalid(
                    "cell.table",
                    "a table cell is built from a TAMP problem file, not written in a cell \
                     scenario"
                        .into(),
                    "write the task as a TAMP problem (scenarios/tamp/README.md) and run it \
                     with `palletwin run FILE`",
                ));
            }
        }
        let mut names = HashSet::new();
        for (i, pallet) in s.pallets.iter().enumerate() {
            self.pallet(&format!("pallets[{i}]"), pallet)?;
            self.unique(
                &mut names,
                "pallet",
                &pallet.name,
                &format!("pallets[{i}].name"),
            )?;
        }
        for (i, peg) in s.pegs.iter().enumerate() {
            let f = format!("pegs[{i}]");
            self.positive(&format!("{f}.radius"), peg.radius)?;
            self.positive(&format!("{f}.height"), peg.height)?;
            self.finite_pose(&format!("{f}.pose"), &peg.pose)?;
            self.unique(&mut names, "peg", &peg.name, &format!("{f}.name"))?;
        }
        for (i, d) in s.deposits.iter().enumerate() {
            let f = format!("deposits[{i}]");
            self.positive(&format!("{f}.inner_size[0]"), d.inner_size[0])?;
            self.positive(&format!("{f}.inner_size[1]"), d.inner_size[1])?;
            self.positive(&format!("{f}.wall_height"), d.wall_height)?;
            self.positive(&format!("{f}.wall_thickness"), d.wall_thickness)?;
            self.finite_pose(&format!("{f}.pose"), &d.pose)?;
            self.unique(&mut names, "deposit fixture", &d.name, &format!("{f}.name"))?;
        }
        let total: usize = s
            .pallets
            .iter()
            .map(|p| {
                p.load
                    .as_ref()
                    .map_or(0, |l| l.count())
                    .saturating_add(p.boxes.len())
            })
            .fold(0, usize::saturating_add);
        if total > crate::load::MAX_BOXES {
            return Err(self.invalid(
                "pallets",
                format!(
                    "{total} boxes in all is more than the {} a scenario may hold",
                    crate::load::MAX_BOXES
                ),
                "use fewer or smaller loads",
            ));
        }
        self.no_interpenetration(&Scene::build(s))
    }

    fn camera(&self, s: &Scenario) -> Check {
        if let Some(c) = &s.camera {
            match &c.pose {
                Some(pose) => self.finite_pose("camera.pose", pose)?,
                None => {
                    return Err(self.invalid(
                        "camera.pose",
                        "a fixed camera has no pose".into(),
                        "give `pose = { xyz = [..], rpy = [..] }`, world_from_camera of its \
                         optical frame (z forward, x right, y down)",
                    ));
                }
            }
        }
        if let Some(GraspOffsetConfig::Mode { mode }) = &s.grasp_offset
            && mode.grasps_after_detection()
            && s.camera.is_none()
        {
            return Err(self.invalid(
                "grasp_offset.mode",
                format!(
                    "`{mode}` grasps where the camera detects the box, and the cell has no camera"
                ),
                "add a [camera] table (model = \"d435\"), or use a MAN mode (`e-man`, `h-man`)",
            ));
        }
        Ok(())
    }

    fn grasp_offset(&self, offset: &GraspOffsetConfig) -> Check {
        let GraspOffsetConfig::Fixed { x, y, theta } = *offset else {
            return Ok(());
        };
        let (t, r) = (GRASP_OFFSET_MAX_TRANSLATION, GRASP_OFFSET_MAX_ROTATION);
        for (key, v, max, unit) in [
            ("x", x, t, "m"),
            ("y", y, t, "m"),
            ("theta", theta, r, "rad"),
        ] {
            let message = if !v.is_finite() {
                format!("{key} is {v}, not a finite number")
            } else if v.abs() > max + 1e-12 {
                format!("{key} = {v} {unit} is outside [-{max}, {max}] {unit}")
            } else {
                continue;
            };
            return Err(self.invalid(
                &format!("grasp_offset.{key}"),
                message,
                format!(
                    "give x and y within ±{t} m and theta within ±{r} rad, in the TCP frame \
                     (Table 4.1's largest means are 31.6 mm and 0.137 rad), or use `mode`"
                ),
            ));
        }
        Ok(())
    }

    fn sim(&self, sim: &SimConfig) -> Check {
        let (lo, hi) = SUBSTEPS_RANGE;
        if !(lo..=hi).contains(&sim.substeps) {
            return Err(self.invalid(
                "sim.substeps",
                format!("substeps = {} is outside {lo}-{hi}", sim.substeps),
                format!(
                    "use {lo} to {hi} solver substeps per 2 ms physics step (default {DEFAULT_SUBSTEPS})"
                ),
            ));
        }
        let (lo, hi) = PREDICTION_DISTANCE_RANGE;
        let d = sim.prediction_distance;
        if !(d.is_finite() && (lo..=hi).contains(&d)) {
            return Err(self.invalid(
                "sim.prediction_distance",
                format!("prediction_distance = {d} m is outside [{lo}, {hi}] m"),
                format!(
                    "give the speculative contact distance in metres, {lo} to {hi} (default {DEFAULT_PREDICTION_DISTANCE})"
                ),
            ));
        }
        if let Some(m) = sim.payload_mass
            && !(m.is_finite() && (0.0..=PAYLOAD_MASS_MAX).contains(&m))
        {
            return Err(self.invalid(
                "sim.payload_mass",
                format!("payload_mass = {m} kg is outside [0, {PAYLOAD_MASS_MAX}] kg"),
                format!(
                    "give the F/T payload in kg, 0 to {PAYLOAD_MASS_MAX}, or leave it out to use the gripper's own mass"
                ),
            ));
        }
        Ok(())
    }

    fn rack(&self, s: &Scenario, rack: &RackCellConfig) -> Check {
        let in_range = |field: &str, v: f64, (lo, hi): (f64, f64), what: &str| {
            if !v.is_finite() {
                Err(self.invalid(
                    field,
                    format!("{what} is {v}, not a finite number"),
                    format!("choose a value in [{lo}, {hi}] m"),
                ))
            } else if v >= lo - 1e-12 && v <= hi + 1e-12 {
                Ok(())
            } else {
                Err(self.invalid(
                    field,
                    format!("{what} = {v} m is outside [{lo}, {hi}] m"),
                    format!("choose a value in [{lo}, {hi}] m"),
                ))
            }
        };
        in_range("cell.rack.h", rack.h, H_RANGE, "mobile base top height h")?;
        in_range("cell.rack.d", rack.d, D_RANGE, "distance to the pallet d")?;
        in_range(
            "cell.rack.y",
            rack.y(),
            (-Y_LIMIT, Y_LIMIT),
            "lateral offset y",
        )?;
        self.positive("cell.rack.side_clearance", rack.side_clearance)?;
        self.positive("cell.rack.top_clearance", rack.top_clearance)?;
        self.positive("cell.rack.structure_thickness", rack.structure_thickness)?;
        if let Some(deposit) = &rack.deposit {
            self.finite_pose("cell.rack.deposit", deposit)?;
        }
        let vertical = matches!(rack.mount, MobileMount::Vc | MobileMount::Vrc);
        if vertical && !s.robot.model.supports_vertical_mount() {
            return Err(self.invalid(
                "cell.rack.mount",
                format!(
                    "{} cannot be mounted vertically ({}); the thesis evaluates it on HC only",
                    s.robot.model,
                    if s.robot.model == crate::ids::RobotModelId::H2515 {
                        "the vendor does not support a wall mount"
                    } else {
                        "its joint ranges block a vertical mount"
                    }
                ),
                "use mount = \"HC\", or a ur10/ur10e/crx10ia/crx10ia_l robot",
            ));
        }
        let consistent = match rack.policy {
            BasePolicy::CpShifted => rack.mount == MobileMount::Vrc,
            BasePolicy::CpFixed | BasePolicy::CpCentered => rack.mount != MobileMount::Vrc,
        };
        if !consistent {
            return Err(self.invalid(
                "cell.rack.policy",
                format!(
                    "policy {} does not go with mount {} (thesis §1.3.1: CP-shifted is the VRC policy, CP-fixed and CP-centered the HC/VC ones)",
                    rack.policy.as_str(),
                    rack.mount.as_str()
                ),
                if rack.mount == MobileMount::Vrc {
                    "use policy = \"cp-shifted\""
                } else {
                    "use policy = \"cp-fixed\" or \"cp-centered\""
                },
            ));
        }
        Ok(())
    }

    fn pallet(&self, f: &str, p: &PalletConfig) -> Check {
        if p.name.trim().is_empty() {
            return Err(self.invalid(&format!("{f}.name"), "is empty".into(), "name the pallet"));
        }
        for (k, v) in p.size.iter().enumerate() {
            self.positive(&format!("{f}.size[{k}]"), *v)?;
        }
        self.finite_pose(&format!("{f}.pose"), &p.pose)?;
        if let Some(load) = &p.load {
            self.load(&format!("{f}.load"), load, p)?;
        }
        for (k, b) in p.boxes.iter().enumerate() {
            let bf = format!("{f}.boxes[{k}]");
            for (j, v) in b.size.iter().enumerate() {
                self.positive(&format!("{bf}.size[{j}]"), *v)?;
            }
            self.positive(&format!("{bf}.mass"), b.mass)?;
            self.finite_pose(&format!("{bf}.pose"), &b.pose)?;
            let bottom = b.pose.xyz[2] - b.size[2] / 2.0;
            if bottom < p.top() - 1e-9 {
                return Err(self.invalid(
                    &format!("{bf}.pose"),
                    format!(
                        "box bottom at z = {bottom:.4} m is below the pallet top ({:.4} m)",
                        p.top()
                    ),
                    format!(
                        "box poses are box centres in the pallet frame: z >= {:.4} m",
                        p.top() + b.size[2] / 2.0
                    ),
                ));
            }
        }
        Ok(())
    }

    fn load(&self, f: &str, load: &LoadConfig, p: &PalletConfig) -> Check {
        for (k, v) in load.box_size.iter().enumerate() {
            self.positive(&format!("{f}.box_size[{k}]"), *v)?;
        }
        self.positive(&format!("{f}.box_mass"), load.box_mass)?;
        if load.columns == 0 || load.rows == 0 {
            return Err(self.invalid(
                &format!("{f}.{}", if load.columns == 0 { "columns" } else { "rows" }),
                "a layer needs at least one box".into(),
                "use columns >= 1 and rows >= 1, or layers = 0 for an empty pallet",
            ));
        }
        if !(load.gap.is_finite() && load.gap >= 0.0) {
            return Err(self.invalid(
                &format!("{f}.gap"),
                format!("gap = {} m: boxes would interpenetrate", load.gap),
                "use a gap >= 0 m (the thesis layers use a few mm)",
            ));
        }
        if load.offset.iter().any(|v| !v.is_finite()) {
            return Err(self.invalid(
                &format!("{f}.offset"),
                "offset is not finite".into(),
                "give the layer offset in m",
            ));
        }
        if load.count() > crate::load::MAX_BOXES {
            return Err(self.invalid(
                f,
                format!(
                    "{} x {} x {} boxes is more than the {} a scenario may hold",
                    load.columns,
                    load.rows,
                    load.layers,
                    crate::load::MAX_BOXES
                ),
                "use fewer columns, rows or layers",
            ));
        }
        let [ex, ey] = load.layer_extent();
        let [ox, oy] = load.offset;
        let fits_x = ox.abs() + ex / 2.0 <= p.size[0] / 2.0 + 1e-9;
        let fits_y = oy.abs() + ey / 2.0 <= p.size[1] / 2.0 + 1e-9;
        if !(fits_x && fits_y) {
            return Err(self.invalid(
                f,
                format!(
                    "a layer of {} x {} boxes covers {ex:.3} x {ey:.3} m (offset {ox:.3}, {oy:.3}), more than the {:.3} x {:.3} m pallet",
                    load.columns, load.rows, p.size[0], p.size[1]
                ),
                "use fewer columns/rows, smaller boxes, a smaller gap or offset, or `turned = true`",
            ));
        }
        Ok(())
    }

    fn no_interpenetration(&self, scene: &Scene) -> Check {
        let boxes: Vec<OrientedBox> = scene.boxes.iter().map(|b| b.oriented_box()).collect();
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                let depth = boxes[i].penetration(&boxes[j]);
                if depth > OVERLAP_TOLERANCE {
                    let (a, b) = (&scene.boxes[i], &scene.boxes[j]);
                    return Err(self.invalid(
                        &b.source,
                        format!(
                            "box `{}` interpenetrates box `{}` by {:.1} mm",
                            b.name,
                            a.name,
                            depth * 1e3
                        ),
                        "move the box, or widen the gap of the layer pattern",
                    ));
                }
            }
        }
        let solids: Vec<OrientedBox> = scene
            .objects
            .iter()
            .map(|o| OrientedBox {
                world_from_box: o.world_from_object,
                half_extents: o.shape.half_extents(),
            })
            .collect();
        for (b, bb) in scene.boxes.iter().zip(&boxes) {
            for (o, ob) in scene.objects.iter().zip(&solids) {
                let depth = bb.penetration(ob);
                if depth > OVERLAP_TOLERANCE {
                    return Err(self.invalid(
                        self.written(&b.source, &o.source),
                        format!(
                            "box `{}` interpenetrates `{}` by {:.1} mm",
                            b.name,
                            o.name,
                            depth * 1e3
                        ),
                        "move the pallet, the box or the fixture clear of the other",
                    ));
                }
            }
        }
        for i in 0..solids.len() {
            for j in i + 1..solids.len() {
                let (a, b) = (&scene.objects[i], &scene.objects[j]);
                if a.assembly == b.assembly {
                    continue;
                }
                let depth = solids[i].penetration(&solids[j]);
                if depth > OVERLAP_TOLERANCE {
                    return Err(self.invalid(
                        self.written(&b.source, &a.source),
                        format!(
                            "`{}` interpenetrates `{}` by {:.1} mm",
                            b.name,
                            a.name,
                            depth * 1e3
                        ),
                        "move one of them; poses are in the world frame (see scenarios/README.md)",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// 1-based line and column where the file writes `field` (`pallets[1].load.gap`), or the nearest
/// enclosing table it writes; `None` when the file does not mention it.
fn locate(src: &str, field: &str) -> Option<(usize, usize)> {
    find(src, field).map(|(span, _)| line_col(src, span.start))
}

/// Whether the file itself writes `field` (not only an enclosing table).
fn locate_exact(src: &str, field: &str) -> bool {
    find(src, field).is_some_and(|(_, exact)| exact)
}

/// Walk `field` through the parsed document: the span of the deepest part found, and whether
/// the whole path was found.
fn find(src: &str, field: &str) -> Option<(std::ops::Range<usize>, bool)> {
    let root = toml::de::DeTable::parse(src).ok()?;
    let mut best: Option<std::ops::Range<usize>> = None;
    let mut current: Option<&toml::Spanned<toml::de::DeValue<'_>>> = None;
    for segment in field.split('.') {
        let (key, indices) = match segment.find('[') {
            Some(i) => (&segment[..i], &segment[i..]),
            None => (segment, ""),
        };
        let next = match current {
            None => root.get_ref().get(key),
            Some(v) => v.get_ref().get(key),
        };
        let Some(mut value) = next else {
            return best.map(|b| (b, false));
        };
        best = Some(value.span());
        for index in indices
            .split(['[', ']'])
            .filter(|s| !s.is_empty())
            .filter_map(|s| s.parse::<usize>().ok())
        {
            match value.get_ref().get(index) {
                Some(v) => value = v,
                None => return best.map(|b| (b, false)),
            }
            best = Some(value.span());
        }
        current = Some(value);
    }
    best.map(|b| (b, true))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_fields() {
        let src = "name = \"x\"\n[cell.rack]\nh = 2.0\n\n[[pallets]]\nname = \"a\"\n[[pallets]]\nname = \"b\"\n[pallets.load]\ngap = -1\n";
        assert_eq!(locate(src, "cell.rack.h"), Some((3, 5)));
        assert_eq!(locate(src, "pallets[1].load.gap").map(|l| l.0), Some(10));
        assert_eq!(locate(src, "pallets[1].name").map(|l| l.0), Some(8));
        // Missing field: nearest parent.
        assert!(locate(src, "cell.rack.y").is_some());
        assert_eq!(locate(src, "robot.home"), None);
    }
}
