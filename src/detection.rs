//! The detection study (issue 25): box detection on twin frames of random source-pallet
//! layouts seen from random reachable observation poses, against the ground truth, per camera
//! profile. Rows as CSV, a Markdown summary beside the thesis' DET-mode grasp errors.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use robots::{DepthCamera, IkOptions, RobotModel};
use sim::Twin;
use sim::camera::{CameraMount, CameraProfile, TwinCamera};

/// One detected (or missed) box of one frame.
#[derive(Debug, Clone, Serialize)]
pub struct DetectionRow {
    /// Camera profile.
    pub camera: String,
    /// Frame index.
    pub frame: usize,
    /// The box (ground truth name).
    pub name: String,
    /// Camera height above the top face (m).
    pub height_m: f64,
    /// Tilt of the optical axis from straight down (deg).
    pub tilt_deg: f64,
    /// Whether a detection matched it (within 5 cm).
    pub detected: bool,
    /// In-plane position error of the top face's centre (mm).
    pub error_xy_mm: Option<f64>,
    /// Height error of the top face (mm).
    pub error_z_mm: Option<f64>,
    /// Yaw error, modulo the face's half turn (deg).
    pub error_yaw_deg: Option<f64>,
}

/// The study's rows, and the count of detections that matched no box.
pub struct DetectionStudy {
    /// Rows.
    pub rows: Vec<DetectionRow>,
    /// Detections matching no visible box, per profile name.
    pub false_positives: Vec<(String, usize)>,
}

/// A random source-pallet layout of the default cart cell (1-3 columns, 1-2 rows, 1-2 layers,
/// 5-30 mm gaps, the layer offset +-5 cm).
fn random_scenario(rng: &mut ChaCha8Rng) -> Option<world::Scenario> {
    let mut s = world::default_scenario().ok()?;
    let p = s.pallets.iter_mut().find(|p| p.name == "source")?;
    let load = p.load.as_mut()?;
    load.columns = rng.random_range(1..=3);
    load.rows = rng.random_range(1..=2);
    load.layers = rng.random_range(1..=2);
    load.gap = rng.random_range(0.005..0.03);
    load.offset = [rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05)];
    Some(s)
}

/// Run `frames` frames per profile from `seed`; `tick` is called after each frame.
pub fn run(frames: usize, seed: u64, mut tick: impl FnMut()) -> Result<DetectionStudy, String> {
    let mut rows = Vec::new();
    let mut false_positives = Vec::new();
    for profile in [CameraProfile::D435, CameraProfile::OAK_D_PRO] {
        let mut fp = 0;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut frame = 0;
        let mut tries = 0;
        while frame < frames {
            tries += 1;
            if tries > 20 * frames + 100 {
                return Err("no reachable observation pose found for the layouts".into());
            }
            let Some(scenario) = random_scenario(&mut rng) else {
                continue;
            };
            let Ok(mut twin) = Twin::build(&scenario) else {
                continue;
            };
            let source: Vec<sim::BoxState> = twin
                .boxes()
                .into_iter()
                .filter(|b| b.name.starts_with("source"))
                .collect();
            if source.is_empty() {
                continue;
            }
            let top = source
                .iter()
                .map(|b| b.world_from_box.translation.z + b.size.z / 2.0)
                .fold(f64::MIN, f64::max);
            let centre = source
                .iter()
                .map(|b| b.world_from_box.translation.vector)
                .sum::<Vector3<f64>>()
                / source.len() as f64;
            // An observation pose: 0.6-1.2 m above the top, +-10 cm off the centre, tilted up to
            // 15 deg, any yaw; reachable by the gripper camera's flange.
            let height = rng.random_range(0.6..1.2);
            let tilt = rng.random_range(0.0..15f64.to_radians());
            let tilt_axis = rng.random_range(0.0..std::f64::consts::TAU);
            let yaw = rng.random_range(0.0..std::f64::consts::TAU);
            let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
            let tilt_q = UnitQuaternion::from_scaled_axis(
                Vector3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0) * tilt,
            );
            let position = Vector3::new(
                centre.x + rng.random_range(-0.1..0.1),
                centre.y + rng.random_range(-0.1..0.1),
                top + height,
            );
            let world_from_camera = Isometry3::from_parts(
                position.into(),
                tilt_q * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * down,
            );
            let CameraMount::Flange(flange_from_camera) = CameraMount::gripper_default() else {
                continue;
            };
            let base_from_flange =
                twin.world_from_base().inverse() * world_from_camera * flange_from_camera.inverse();
            let model = RobotModel::load(scenario.robot.model).map_err(|e| e.to_string())?;
            if model
                .ik_near(
                    &base_from_flange,
                    &robots::Robot::observe(&twin).q,
                    &IkOptions::default(),
                )
                .is_none()
            {
                continue;
            }
            twin.attach_camera(TwinCamera::new(
                profile,
                CameraMount::Fixed(world_from_camera),
                seed ^ frame as u64,
            ));
            let captured = twin.capture()?;
            let size = source[0].size;
            let found = control::detect_boxes(
                &captured,
                &control::DetectOptions {
                    footprint: Some([size.x.max(size.y), size.x.min(size.y)]),
                    ..Default::default()
                },
            );
            let detections: Vec<Isometry3<f64>> = found
                .iter()
                .map(|f| world_from_camera * f.camera_from_top)
                .collect();
            let k = captured.intrinsics;
            let camera_from_world = world_from_camera.inverse();
            let rendered = twin.render_depth().ok_or("no camera")?;
            let mut matched = vec![false; detections.len()];
            for b in &source {
                let world_from_top =
                    b.world_from_box * nalgebra::Translation3::new(0.0, 0.0, b.size.z / 2.0);
                if (world_from_top.translation.z - top).abs() > 0.01 {
                    continue;
                }
                // Visible: the top face's corners in the image and its centre not hidden.
                let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(x, y)| {
                    camera_from_world
                        * (world_from_top
                            * Point3::new(x * b.size.x / 2.0, y * b.size.y / 2.0, 0.0))
                });
                let inside = corners.iter().all(|c| {
                    let (u, v) = k.project(c);
                    c.z > 0.0
                        && u > 4.0
                        && v > 4.0
                        && u < f64::from(k.width) - 5.0
                        && v < f64::from(k.height) - 5.0
                });
                let c = camera_from_world * Point3::from(world_from_top.translation.vector);
                let (u, v) = k.project(&c);
                let seen = inside
                    && (f64::from(
                        rendered.z[(v.round() as u32 * k.width + u.round() as u32) as usize],
                    ) - c.z)
                        .abs()
                        < 0.005;
                if !seen {
                    continue;
                }
                let nearest = detections
                    .iter()
                    .enumerate()
                    .map(|(i, d)| {
                        (
                            i,
                            (d.translation.vector - world_from_top.translation.vector).norm(),
                        )
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .filter(|(_, d)| *d < 0.05);
                let mut row = DetectionRow {
                    camera: profile.name.into(),
                    frame,
                    name: b.name.clone(),
                    height_m: height,
                    tilt_deg: tilt.to_degrees(),
                    detected: nearest.is_some(),
                    error_xy_mm: None,
                    error_z_mm: None,
                    error_yaw_deg: None,
                };
                if let Some((i, _)) = nearest {
                    matched[i] = true;
                    let d = &detections[i];
                    let e = d.translation.vector - world_from_top.translation.vector;
                    let yaw = |p: &Isometry3<f64>| {
                        let x = p.rotation * Vector3::x();
                        x.y.atan2(x.x)
                    };
                    let long = if b.size.x >= b.size.y {
                        0.0
                    } else {
                        std::f64::consts::FRAC_PI_2
                    };
                    let mut dyaw =
                        (yaw(d) - yaw(&world_from_top) - long).rem_euclid(std::f64::consts::PI);
                    if dyaw > std::f64::consts::FRAC_PI_2 {
                        dyaw -= std::f64::consts::PI;
                    }
                    row.error_xy_mm = Some(e.xy().norm() * 1e3);
                    row.error_z_mm = Some(e.z * 1e3);
                    row.error_yaw_deg = Some(dyaw.to_degrees());
                }
                rows.push(row);
            }
            fp += matched.iter().filter(|m| !**m).count();
            frame += 1;
            tick();
        }
        false_positives.push((profile.name.to_string(), fp));
    }
    Ok(DetectionStudy {
        rows,
        false_positives,
    })
}

fn quantile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The Markdown summary: per profile, boxes seen and found, position and yaw errors.
pub fn summary(study: &DetectionStudy, frames: usize, seed: u64) -> String {
    let mut out = format!(
        "# Box detection on twin frames (issue 25)\n\nGenerated by `palletwin study detection --frames {frames} --seed {seed}` from `detections.csv` \
         beside this file. Each frame: a random source-pallet layout of the default cart cell (1-3 x 1-2 boxes of 0.315 x 0.23 x 0.2 m, 1-2 layers, 5-30 mm gaps, layer offset +-5 cm), seen from a random \
         observation pose the gripper camera's flange can reach (0.6-1.2 m above the top layer, +-10 cm off its centre, tilted up to 15 deg, any yaw). A box counts where its whole top face is in the image and not hidden. Errors of the top face's centre and yaw against the twin's ground truth.\n\n\
         | camera | frames | top faces in view | found | false detections | xy error median / p90 (mm) | height error median (mm) | yaw error median / p90 (deg) |\n|---|---|---|---|---|---|---|---|\n"
    );
    for (name, fp) in &study.false_positives {
        let rows: Vec<&DetectionRow> = study.rows.iter().filter(|r| &r.camera == name).collect();
        let found = rows.iter().filter(|r| r.detected).count();
        let mut xy: Vec<f64> = rows.iter().filter_map(|r| r.error_xy_mm).collect();
        let mut z: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.error_z_mm.map(f64::abs))
            .collect();
        let mut yaw: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.error_yaw_deg.map(f64::abs))
            .collect();
        out += &format!(
            "| {name} | {frames} | {} | {found} ({:.1} %) | {fp} | {:.2} / {:.2} | {:.2} | {:.3} / {:.3} |\n",
            rows.len(),
            100.0 * found as f64 / rows.len().max(1) as f64,
            quantile(&mut xy, 0.5),
            quantile(&mut xy, 0.9),
            quantile(&mut z, 0.5),
            quantile(&mut yaw, 0.5),
            quantile(&mut yaw, 0.9),
        );
    }
    out += "\nThe thesis' DET-mode grasp errors (Table 4.1, after detection and the pick): 7.04 mm / 0.55 deg (empty box), 3.92 mm / 0.76 deg (heavy box). These are detection errors alone, from random observation poses, before any grasp; in the DET modes the probe and the cycle pick where this detection sees the box from their observation pose, and Table 4.1's DET rows (docs/results/chapter4.md) are the grasp offsets that results in.\n";
    out
}
