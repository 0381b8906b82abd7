//! Look at the boxes before picking them (thesis §4.3.3, the cycle's Detection step): a planned
//! transfer to an observation pose above them, a moment at rest, one depth frame
//! ([`Step::Capture`]), box detection on it ([`crate::detect`]), and each box the controller
//! expects from the layout matched to what the camera found.

use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use robots::{DepthFrame, DepthIntrinsics, IkOptions, Joints, Observation, RobotModel};

use plan::Limits;

use crate::detect::{DetectOptions, DetectedBox, detect_boxes};
use crate::motion::{Routine, Step};
use crate::skill::PathMove;
use crate::transfer::TransferPlanner;

/// Time at rest at the observation pose before the frame is taken (s): the arm's last
/// millimetres of settling would blur a real frame.
const SETTLE: f64 = 0.2;
/// Share of a box's top face that must lie inside the image, with this margin (px), for an
/// observation pose to count as seeing it.
const VIEW_MARGIN: f64 = 20.0;

/// Where an eye-in-hand camera looks from: the heights above the highest top face, in the order
/// tried (m): 0.6 m first (the D435 gives depth from 0.28 m and its noise grows with the square
/// of the distance), then farther up, 0.5 m, and farther still; and the camera yaws about the
/// vertical.
const HEIGHTS: [f64; 6] = [0.6, 0.7, 0.8, 0.5, 0.9, 1.0];
const YAW_STEPS: usize = 12;

/// The observation pose of a camera at `flange_from_camera` with `intrinsics` that sees the
/// whole top face of every box in `base_from_boxes` (centres, sizes): the camera looking
/// straight down from above their middle, the first height of [`HEIGHTS`] at which some yaw
/// is reachable, and of those yaws the one whose IK lies nearest `seed`. Returns
/// `base_from_flange`; None where no candidate is reachable.
pub fn observation_pose(
    model: &RobotModel,
    seed: &Joints,
    flange_from_camera: &Isometry3<f64>,
    intrinsics: &DepthIntrinsics,
    base_from_boxes: &[(Isometry3<f64>, Vector3<f64>)],
) -> Option<Isometry3<f64>> {
    if base_from_boxes.is_empty() {
        return None;
    }
    let corners: Vec<Point3<f64>> = base_from_boxes
        .iter()
        .flat_map(|(pose, size)| {
            [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sx, sy)| {
                pose * Point3::new(sx * size.x / 2.0, sy * size.y / 2.0, size.z / 2.0)
            })
        })
        .collect();
    let n = corners.len() as f64;
    let middle = corners.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let top = corners.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let (w, h) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
    for height in HEIGHTS {
        let best = (0..YAW_STEPS)
            .filter_map(|k| {
                let yaw = std::f64::consts::TAU * k as f64 / YAW_STEPS as f64;
                let base_from_camera = Isometry3::from_parts(
                    Translation3::new(middle.x, middle.y, top + height),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * down,
                );
                let camera_from_base = base_from_camera.inverse();
                let in_view = corners.iter().all(|c| {
                    let p = camera_from_base * c;
                    let (u, v) = intrinsics.project(&p);
                    p.z > 0.0
                        && (VIEW_MARGIN..w - VIEW_MARGIN).contains(&u)
                        && (VIEW_MARGIN..h - VIEW_MARGIN).contains(&v)
                });
                if !in_view {
                    return None;
                }
                let base_from_flange = base_from_camera * flange_from_camera.inverse();
                let q = model.ik_near(&base_from_flange, seed, &IkOptions::default())?;
                Some((robots::joint_distance(&q, seed), base_from_flange))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, pose)) = best {
            return Some(pose);
        }
    }
    None
}

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Viewpoint {
    /// A camera on the flange at `flange_from_camera`, the flange moved to `base_from_flange`.
    EyeInHand {
        /// The observation pose.
        base_from_flange: Isometry3<f64>,
        /// The camera's mount (for a frame that does not carry its pose).
        flange_from_camera: Isometry3<f64>,
    },
    /// A camera fixed in the cell: observe from where the arm stands.
    Fixed,
}

#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one phase at a time: its size does not matter
enum Phase {
    Start,
    ToObservation(PathMove),
    Settle { since: f64 },
    Capture,
    Done,
}

/// The Detection step: move to the observation pose, take one frame, detect the boxes.
#[derive(Debug, Clone)]
pub struct ObserveBoxes {
    planner: TransferPlanner,
    limits: Limits,
    period: f64,
    viewpoint: Viewpoint,
    options: DetectOptions,
    phase: Phase,
    outputs: u8,
    /// `base_from_flange` when the frame was asked for.
    base_from_flange: Isometry3<f64>,
    base_from_camera: Option<Isometry3<f64>>,
    detections: Vec<DetectedBox>,
    planning_s: f64,
    processing_s: f64,
    log: Vec<(f64, String)>,
}

impl ObserveBoxes {
    /// Observe from `viewpoint`, the transfer planned by `planner` at `speed` of `model`'s
    /// limits, commanded at `period` (s), the digital outputs held at `outputs`; detect with
    /// `options`.
    pub fn new(
        model: &RobotModel,
        planner: TransferPlanner,
        period: f64,
        speed: f64,
        viewpoint: Viewpoint,
        options: DetectOptions,
        outputs: u8,
    ) -> Result<ObserveBoxes, String> {
        let limits = Limits::of(model).map_err(|e| e.to_string())?;
        let limits = limits.scaled(speed, speed * speed).unwrap_or(limits);
        Ok(ObserveBoxes {
            planner,
            limits,
            period,
            viewpoint,
            options,
            phase: Phase::Start,
            outputs,
            base_from_flange: Isometry3::identity(),
            base_from_camera: None,
            detections: Vec::new(),
            planning_s: 0.0,
            processing_s: 0.0,
            log: Vec::new(),
        })
    }

    fn enter(&mut self, phase: Phase, time: f64) {
        self.log.push((time, crate::motion::variant_name(&phase)));
        self.phase = phase;
    }

    /// The frame asked for by [`Step::Capture`]: detect the boxes in it. A frame that is not a
    /// depth image of the stated size fails the step.
    pub fn take_frame(&mut self, frame: &DepthFrame) -> Result<(), String> {
        if !matches!(self.phase, Phase::Capture) {
            return Err("a depth frame came before the arm was at the observation pose".into());
        }
        let started = Instant::now();
        crate::detect::check_frame(frame)?;
        self.base_from_camera = frame.base_from_camera.or(match self.viewpoint {
            Viewpoint::EyeInHand {
                flange_from_camera, ..
            } => Some(self.base_from_flange * flange_from_camera),
            Viewpoint::Fixed => None,
        });
        if self.base_from_camera.is_none() {
            return Err(
                "the frame does not say where the camera was, and the camera is not on the flange"
                    .into(),
            );
        }
        self.detections = detect_boxes(frame, &self.options);
        self.processing_s += started.elapsed().as_secs_f64();
        self.phase = Phase::Done;
        Ok(())
    }

    /// The boxes detected, camera frame.
    pub fn detections(&self) -> &[DetectedBox] {
        &self.detections
    }

    /// `base_from_camera` of the frame, once taken.
    pub fn base_from_camera(&self) -> Option<Isometry3<f64>> {
        self.base_from_camera
    }

    /// Wall time of the transfer's planning (s).
    pub fn planning_s(&self) -> f64 {
        self.planning_s
    }

    /// Wall time of the detection on the frame (s).
    pub fn processing_s(&self) -> f64 {
        self.processing_s
    }

    /// Phase changes with their times (s).
    pub fn log(&self) -> &[(f64, String)] {
        &self.log
    }

    /// Where the camera saw the box the layout puts at `base_from_box` (its centre; `size`):
    /// the detected top face whose centre lies nearest the layout's, within `max_distance` (m)
    /// across and 3 cm in height. The pose keeps the layout's vertical (boxes stand on the
    /// pallet; a face's fitted normal carries the sensor's noise) and takes the face's centre,
    /// height and yaw, the box's x along the face's length for a box longer in x (else along
    /// its width), of the two half turns the one nearer the layout's. None: not seen there.
    pub fn detected_box(
        &self,
        base_from_box: &Isometry3<f64>,
        size: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<Isometry3<f64>> {
        let base_from_camera = self.base_from_camera?;
        let up = base_from_box.rotation * Vector3::z();
        let nominal_top = base_from_box.translation.vector + up * size.z / 2.0;
        let (top, long) = self
            .detections
            .iter()
            .map(|d| {
                let base_from_top = base_from_camera * d.camera_from_top;
                (
                    base_from_top.translation.vector,
                    base_from_top.rotation * Vector3::x(),
                )
            })
            .filter(|(top, _)| {
                let d = top - nominal_top;
                let along = d.dot(&up);
                along.abs() < 0.03 && (d - up * along).norm() < max_distance
            })
            .min_by(|a, b| {
                let across = |t: &Vector3<f64>| {
                    let d = t - nominal_top;
                    (d - up * d.dot(&up)).norm()
                };
                across(&a.0).total_cmp(&across(&b.0))
            })?;
        let long = (long - up * long.dot(&up)).try_normalize(1e-9)?;
        let mut x = if size.x >= size.y {
            long
        } else {
            up.cross(&long)
        };
        if x.dot(&(base_from_box.rotation * Vector3::x())) < 0.0 {
            x = -x;
        }
        let rotation =
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, up.cross(&x), up]));
        Some(Isometry3::from_parts(
            Translation3::from(top - up * size.z / 2.0),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ))
    }
}

impl Routine for ObserveBoxes {
    fn update(&mut self, obs: &Observation) -> Step {
        let t = obs.time();
        loop {
            match &mut self.phase {
                Phase::Start => match self.viewpoint {
                    Viewpoint::Fixed => self.enter(Phase::Settle { since: t }, t),
                    Viewpoint::EyeInHand {
                        base_from_flange: goal,
                        ..
                    } => {
                        let transfer = match self.planner.plan(&obs.q, &goal, &[], false) {
                            Ok(p) => p,
                            Err(e) => {
                                return Step::Failed(format!(
                                    "no collision-free path to the observation pose: {e}"
                                ));
                            }
                        };
                        self.planning_s += transfer.planning_s;
                        let m = PathMove::new(transfer.path, self.limits);
                        self.enter(Phase::ToObservation(m), t);
                    }
                },
                Phase::ToObservation(m) => match m.update(obs, self.outputs, self.period) {
                    Step::Done => self.enter(Phase::Settle { since: t }, t),
                    other => return other,
                },
                Phase::Settle { since } => {
                    if t - *since < SETTLE {
                        return Step::Command(robots::Command::servo(obs.q, self.outputs));
                    }
                    self.base_from_flange = obs.base_from_flange;
                    self.enter(Phase::Capture, t);
                    return Step::Capture;
                }
                Phase::Capture => {
                    return Step::Failed(
                        "no depth frame came: the robot has no camera to take one".into(),
                    );
                }
                Phase::Done => return Step::Done,
            }
        }
    }

    fn name(&self) -> &'static str {
        "observe-boxes"
    }
}
