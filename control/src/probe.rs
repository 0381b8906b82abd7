//! Pick a box from the top and probe the peg with it (thesis §4.2.1, one *Collide*): the
//! routine of the default episode. A planned transfer to the pre-grasp above the detected box,
//! straight descent, vacuum on and wait for DI1, lift, a planned transfer to above the peg with
//! the box attached, lowered beside it with the box horizontal, zero the F/T sensor, push slowly
//! towards the peg until the filtered flange torque passes `tau_max`, back off and hold; with a
//! place pose, up beside the peg, a planned transfer above the place and straight down onto it.
//! Transfers are planned by `plan` ([`TransferPlanner`]); the straight lines are Cartesian. At
//! the peg the routine composes the thesis' actions (§4.2.3, [`crate::actions`]): *Move* to a
//! point's start, *Collide*, *Move* back, and between sides *Rotate* in place before the next
//! *Move*.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;

use robots::{
    Command, IkOptions, Joints, Observation, RobotModel, Wrench, io, top_grasp_tcp_from_box,
};

use plan::Limits;

pub use crate::actions::ProbePush;
use crate::actions::{Collide, Collided, MOVE_TURN_TOLERANCE, Move, Rotate};
use crate::depal::PlannedTcp;
use crate::motion::{CartesianMove, Routine, Step};
use crate::skill::PathMove;
use crate::transfer::TransferPlanner;

/// The push onto the peg (m/s). The thesis says only that the collisions are slow, "to prevent
/// the package, and its content, from being damaged" (ch. 4). ur_rtde's own `moveUntilContact`
/// example pushes at 0.100 m/s (sdurobotics/ur_rtde, examples/cpp/move_until_contact.cpp). In
/// the twin, at that speed the 1.6 kg box peels off its cups on the rebound: 16 of 40 H-MAN
/// trials of M9, M18, M21 and M24 failed, against 2 at 70, 50 and 35 mm/s (BENCHMARKS.md,
/// 2026-12-25). The push runs at 50 mm/s, below the fastest speed that held, by a margin.
pub const PUSH_SPEED: f64 = 0.05;

/// Where things are and how to probe, in the robot base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeConfig {
    /// The box's name (the planner's obstacle it is).
    pub name: String,
    /// The box as detected (`base_from_box`, its centre).
    pub base_from_box: Isometry3<f64>,
    /// Box size (m).
    pub box_size: Vector3<f64>,
    /// `flange_from_tcp` of the gripper.
    pub flange_from_tcp: Isometry3<f64>,
    /// Peg axis position (x, y) in the base frame (m).
    pub peg_xy: Vector2<f64>,
    /// Peg radius (m).
    pub peg_radius: f64,
    /// Height of the intended contact point on the peg, base z (m).
    pub contact_z: f64,
    /// Direction of the push, horizontal unit vector in the base frame.
    pub approach: Vector2<f64>,
    /// Torque threshold of the contact detector (N m): 1 for empty boxes, 3 at 1.6 kg.
    pub tau_max: f64,
    /// Push speed (m/s), reached at ur_rtde's `moveUntilContact` default acceleration.
    pub probe_speed: f64,
    /// How the arm pushes the box onto the peg.
    pub push: ProbePush,
    /// Gap between box face and peg at the start of the push (m).
    pub start_gap: f64,
    /// Longest push before giving up (m).
    pub max_travel: f64,
    /// Cup lip stand-off above the top face when the vacuum is switched on (m).
    pub standoff: f64,
    /// Which side of the box meets the peg, when `targets` is empty.
    pub face: ProbeFace,
    /// Points of the ideal outline to bring against the peg, in order (a contact plan); empty:
    /// the middle of `face`.
    pub targets: Vec<ContactTarget>,
    /// Extra distance kept from the peg when lowering the box beside it (m): a box displaced
    /// in the gripper by more than `start_gap` would otherwise come down onto the peg.
    pub lowering_margin: f64,
    /// After the contacts: put the box down here (`base_from_box`, its centre), the grasp
    /// corrected by the estimate; `None`: hold it.
    pub place: Option<Isometry3<f64>>,
    /// `[f_x, f_y]` the ideal outline is shrunk by for the estimate (m, thesis §4.3.1).
    pub shrink: [f64; 2],
}

/// A point of the ideal box outline to touch the peg with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTarget {
    /// The point, TCP frame (m).
    pub point: Vector2<f64>,
    /// Outward normal of its side, TCP frame (unit).
    pub normal: Vector2<f64>,
}

/// The side of the held box pushed onto the peg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeFace {
    /// A long side (the box's length across the push): the contact lands on TCP +y.
    LongSide,
    /// A short side (the box's length along the push): the contact lands on TCP +x.
    ShortSide,
}

impl ProbeConfig {
    /// Defaults for everything but the geometry.
    #[allow(clippy::too_many_arguments)] // one argument per geometric fact of the cell
    pub fn new(
        name: &str,
        base_from_box: Isometry3<f64>,
        box_size: Vector3<f64>,
        flange_from_tcp: Isometry3<f64>,
        peg_xy: Vector2<f64>,
        peg_radius: f64,
        contact_z: f64,
        approach: Vector2<f64>,
        tau_max: f64,
    ) -> ProbeConfig {
        ProbeConfig {
            name: name.to_string(),
            base_from_box,
            box_size,
            flange_from_tcp,
            peg_xy,
            peg_radius,
            contact_z,
            approach: approach.try_normalize(1e-12).unwrap_or(Vector2::x()),
            tau_max,
            probe_speed: PUSH_SPEED,
            push: ProbePush::Line,
            start_gap: 0.03,
            max_travel: 0.06,
            standoff: 0.001,
            face: ProbeFace::LongSide,
            targets: Vec::new(),
            lowering_margin: 0.0,
            place: None,
            shrink: [0.0, 0.0],
        }
    }
}

/// What the probe found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProbeResult {
    /// Flange position when the torque passed the threshold (base frame, m).
    pub flange_at_contact: [f64; 3],
    /// How far the flange had pushed since the start of the push (m).
    pub travel: f64,
    /// Filtered torque magnitude about the horizontal axes at detection (N m).
    pub torque: f64,
    /// Time of detection (s).
    pub time: f64,
    /// The peg's surface point facing the box, in the TCP frame at detection (m): the contact
    /// point the estimator uses.
    pub contact_in_tcp: [f64; 3],
}

#[derive(Debug, Clone)]
enum Phase {
    Start,
    ToPick(PathMove),
    Descend(CartesianMove),
    Seal {
        since: f64,
    },
    Lift(CartesianMove),
    ToPeg(PathMove),
    Lower(Move),
    /// Turning the box for the next side's point, then moving to its safe pose (`then`).
    Rotate {
        turn: Rotate,
        then: Isometry3<f64>,
    },
    Align(Move),
    Settle {
        since: f64,
        zeroed: bool,
    },
    Approach(Move),
    Collide(Collide),
    BackOff(Move),
    Hold {
        since: f64,
    },
    LeavePeg(CartesianMove),
    ToPlace(PathMove),
    PlaceDown(CartesianMove),
    Release {
        since: f64,
    },
    PlaceLeave(CartesianMove),
    Done,
}

/// The routine.
#[derive(Debug, Clone)]
pub struct PickAndProbe {
    config: ProbeConfig,
    model: RobotModel,
    planner: TransferPlanner,
    limits: Limits,
    period: f64,
    phase: Phase,
    outputs: u8,
    wrenches: Vec<Wrench>,
    results: Vec<ProbeResult>,
    next: usize,
    log: Vec<(f64, String)>,
    plans: Vec<PlannedTcp>,
    planning_s: f64,
    /// The camera looked and did not see the box.
    not_seen: bool,
    /// The camera looked and the pick went where it saw the box: the grasp is known to the
    /// detection's error, not only to what a hand-placed box may be off by.
    detected: bool,
}

/// Height of the pre-grasp and of the pre-place above the box top, and of the stop above the
/// peg before the box is lowered beside it (m): the box's bottom then clears the peg's top.
const PRE_GRASP_HEIGHT: f64 = 0.15;
/// Straight lift off the source pallet (m): the box's bottom then clears its neighbours.
const LIFT: f64 = 0.25;
/// Speed (m/s) and acceleration (m/s^2) of the straight moves between rests (descents, lifts,
/// the moves beside the peg): ur_rtde's `moveL` defaults, what a UR integrator gets unless they
/// ask otherwise (sdurobotics/ur_rtde, `RTDEControlInterface::moveL(pose, speed = 0.25,
/// acceleration = 1.2)`).
const LINE_SPEED: f64 = 0.25;
const LINE_ACCELERATION: f64 = 1.2;
/// Acceleration of the push onto the peg (m/s^2): ur_rtde's `moveUntilContact` default.
const PUSH_ACCELERATION: f64 = 0.5;
/// Share of the arm's joint speed (and its square, of the acceleration) of a planned
/// transfer: empty, and carrying a box (which swings on its cups).
const FREE_SPEED: f64 = 0.7;
const CARRY_SPEED: f64 = 0.5;
/// How much the held box is grown on each side for the planner before the estimate (m): the
/// largest grasp offset a scenario may hold.
const GRASP_UNCERTAINTY: f64 = world::scenario::GRASP_OFFSET_MAX_TRANSLATION;
/// The same after the estimate (m): its residual is millimetres.
const ESTIMATE_UNCERTAINTY: f64 = 0.01;
/// How far the held box may be turned in the gripper (rad): before a detection or the contacts
/// determine theta, the largest grasp rotation a scenario may hold; after, the estimate's
/// residual (about a degree).
const ROTATION_UNCERTAINTY: f64 = world::scenario::GRASP_OFFSET_MAX_ROTATION;
const ESTIMATED_ROTATION_UNCERTAINTY: f64 = 0.02;
/// The last part of the place's descent left out of the planner's check (m): the box comes
/// down to a few millimetres above the pallet or a box, inside the margin by design.
const DESCENT_UNCHECKED: f64 = 0.02;
/// Height of the box above its target when it is let go (m).
const PLACE_HOVER: f64 = 0.003;
const SEAL_TIMEOUT: f64 = 1.5;
const SETTLE: f64 = 0.3;
const BACK_OFF: f64 = 0.02;
const HOLD: f64 = 0.5;

impl PickAndProbe {
    /// A routine for `model` with `config`, its transfers planned by `planner` (the cell as the
    /// controller believes it), commanded at the arm's control `period` (s).
    pub fn new(
        model: RobotModel,
        config: ProbeConfig,
        planner: TransferPlanner,
        period: f64,
    ) -> Result<PickAndProbe, String> {
        let limits = Limits::of(&model).map_err(|e| e.to_string())?;
        Ok(PickAndProbe {
            config,
            model,
            planner,
            limits,
            period,
            phase: Phase::Start,
            outputs: 0,
            wrenches: Vec::new(),
            results: Vec::new(),
            next: 0,
            log: Vec::new(),
            plans: Vec::new(),
            planning_s: 0.0,
            not_seen: false,
            detected: false,
        })
    }

    /// The transfer planner, with what the routine has done to the cell so far (the next
    /// routine of a cycle plans with it).
    pub fn planner(&self) -> &TransferPlanner {
        &self.planner
    }

    /// Replace the transfer planner: hand on the previous routine's belief of the cell.
    pub fn set_planner(&mut self, planner: TransferPlanner) {
        self.planner = planner;
    }

    /// Wall time spent planning transfers so far (s).
    pub fn planning_s(&self) -> f64 {
        self.planning_s
    }

    /// Paths planned since the last call, for a viewer.
    pub fn take_plans(&mut self) -> Vec<PlannedTcp> {
        std::mem::take(&mut self.plans)
    }

    /// What the camera saw of the box before the routine starts: pick it at `base_from_box`
    /// (its centre, as detected), or, with None, fail at the start (not seen).
    pub fn set_detection(&mut self, base_from_box: Option<Isometry3<f64>>) {
        match base_from_box {
            Some(pose) => {
                self.config.base_from_box = pose;
                self.detected = true;
            }
            None => self.not_seen = true,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ProbeConfig {
        &self.config
    }

    /// Push onto the peg with `push` from now on.
    pub fn set_push(&mut self, push: ProbePush) {
        self.config.push = push;
    }

    /// The first contact found.
    pub fn result(&self) -> Option<&ProbeResult> {
        self.results.first()
    }

    /// Every contact found, in the order of the targets.
    pub fn results(&self) -> &[ProbeResult] {
        &self.results
    }

    /// Target `k` moved by the estimate from the contacts found so far: with a large grasp
    /// offset the ideal point can lie beside the actual box, and the push would miss it.
    fn corrected_target(&self, k: usize) -> ContactTarget {
        let target = self.targets()[k];
        if self.results.is_empty() || k < self.results.len() {
            return target;
        }
        match self.estimate_with([0.0, 0.0]) {
            Some(e) => {
                let d = e.displacement;
                ContactTarget {
                    point: d.apply(&target.point),
                    normal: nalgebra::Rotation2::new(d.theta) * target.normal,
                }
            }
            None => target,
        }
    }

    /// The contacts found so far, 2D in the TCP frame (m).
    pub fn contacts(&self) -> Vec<Vector2<f64>> {
        self.results
            .iter()
            .map(|r| Vector2::new(r.contact_in_tcp[0], r.contact_in_tcp[1]))
            .collect()
    }

    /// The estimate from the contacts found so far, the ideal outline shrunk by `shrink`
    /// (`[f_x, f_y]`, m) on each side, each contact on the side that was pushed onto the peg
    /// (`estimate::estimate_on_edges`).
    pub fn estimate_with(&self, shrink: [f64; 2]) -> Option<crate::estimate::Estimate> {
        if self.results.is_empty() {
            return None;
        }
        let size = &self.config.box_size;
        let input = crate::estimate::EstimateInput {
            vertices: crate::estimate::outline(size.x - 2.0 * shrink[0], size.y - 2.0 * shrink[1]),
            contacts: self.contacts(),
            regularization: crate::estimate::DEFAULT_REGULARIZATION,
        };
        // Each contact lies on the side the routine pushed onto the peg.
        let targets = self.targets();
        let edges: Vec<usize> = (0..self.results.len())
            .map(|k| edge_of(&targets[k].normal))
            .collect();
        crate::estimate::estimate_on_edges(&input, &edges).ok()
    }

    /// The estimate of the grasp displacement from the contacts found, the outline shrunk by
    /// `shrink`.
    pub fn estimate(&self) -> Option<crate::estimate::Estimate> {
        self.estimate_with(self.config.shrink)
    }

    /// Where the TCP must be to leave the box at the place pose, given the estimated grasp
    /// (`tcp_from_box = D * aligned`).
    fn place_tcp(&self) -> Option<Isometry3<f64>> {
        let target = self.config.place?;
        let d = self
            .estimate()
            .map(|e| e.displacement)
            .unwrap_or(crate::estimate::Displacement::IDENTITY);
        let d_iso = Isometry3::new(Vector3::new(d.x, d.y, 0.0), Vector3::new(0.0, 0.0, d.theta));
        let tcp_from_box = d_iso * top_grasp_tcp_from_box(&self.config.box_size);
        Some(target * tcp_from_box.inverse())
    }

    /// The targets the routine touches, in order.
    pub fn targets(&self) -> Vec<ContactTarget> {
        let c = &self.config;
        if !c.targets.is_empty() {
            return c.targets.clone();
        }
        vec![match c.face {
            ProbeFace::LongSide => ContactTarget {
                point: Vector2::new(0.0, c.box_size.y / 2.0),
                normal: Vector2::y(),
            },
            ProbeFace::ShortSide => ContactTarget {
                point: Vector2::new(c.box_size.x / 2.0, 0.0),
                normal: Vector2::x(),
            },
        }]
    }

    /// Phase changes with their times (s).
    pub fn log(&self) -> &[(f64, String)] {
        &self.log
    }

    fn flange_for_tcp(&self, base_from_tcp: &Isometry3<f64>) -> Isometry3<f64> {
        base_from_tcp * self.config.flange_from_tcp.inverse()
    }

    fn ik(&self, base_from_flange: &Isometry3<f64>, seed: &Joints) -> Option<Joints> {
        self.model
            .ik_near(base_from_flange, seed, &IkOptions::default())
    }

    /// The top-grasp TCP pose over the detected box, of the two symmetric yaws the one whose
    /// IK lies nearest `seed`, and the IK of its pre-grasp.
    fn grasp_tcp(&self, seed: &Joints) -> Option<(Isometry3<f64>, Joints)> {
        let c = &self.config;
        let tcp_from_box = top_grasp_tcp_from_box(&c.box_size);
        // A box is symmetric under a half turn about its vertical axis: of the two aligned
        // grasps take the one whose IK is nearer (it also picks the arm's branch).
        let flip = Isometry3::rotation(Vector3::new(0.0, 0.0, std::f64::consts::PI));
        [Isometry3::identity(), flip]
            .iter()
            .filter_map(|f| {
                let tcp = c.base_from_box * f * tcp_from_box.inverse();
                let lip = tcp * Isometry3::translation(0.0, 0.0, -c.standoff - PRE_GRASP_HEIGHT);
                self.ik(&self.flange_for_tcp(&lip), seed).map(|q| (tcp, q))
            })
            .min_by(|a, b| {
                robots::joint_distance(&a.1, seed).total_cmp(&robots::joint_distance(&b.1, seed))
            })
    }

    /// TCP poses for target `k`: `(safe, start)`. At the start of the push the target point
    /// is `start_gap` short of the peg's surface, its side facing the peg; the safe pose is
    /// backed off along the push until the whole box clears the peg, so it can turn there.
    fn target_poses(&self, k: usize) -> (Isometry3<f64>, Isometry3<f64>) {
        let c = &self.config;
        let target = self.corrected_target(k);
        let u = Vector2::new(c.approach.x, c.approach.y);
        let n = target.normal;
        // TCP x axis (world, horizontal) such that the TCP-frame normal n points along u,
        // with TCP z down (then TCP y = z x TCP x = (a.y, -a.x)).
        let a = Vector2::new(n.x * u.x - n.y * u.y, n.y * u.x + n.x * u.y);
        let b = Vector2::new(a.y, -a.x);
        let surface = c.peg_xy - u * c.peg_radius;
        let goal = surface - u * c.start_gap;
        let p = target.point;
        let tcp_xy = goal - (a * p.x + b * p.y);
        let top = c.contact_z + c.box_size.z / 2.0;
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::new(a.x, a.y, 0.0),
            Vector3::new(b.x, b.y, 0.0),
            Vector3::new(0.0, 0.0, -1.0),
        ]));
        let start = Isometry3::from_parts(
            Translation3::new(tcp_xy.x, tcp_xy.y, top),
            UnitQuaternion::from_rotation_matrix(&r),
        );
        // Turning between targets needs the whole box clear of the peg; a single target none.
        let back = if self.targets().len() > 1 {
            let half_diagonal = (c.box_size.x.powi(2) + c.box_size.y.powi(2)).sqrt() / 2.0;
            (half_diagonal - n.dot(&p)).max(0.0) + 0.02
        } else {
            0.0
        }
        .max(c.lowering_margin);
        let safe = Isometry3::translation(-u.x * back, -u.y * back, 0.0) * start;
        (safe, start)
    }

    /// Whether target `k + 1` lies on the same side of the box as target `k`: the box then
    /// needs no turn between them (thesis §4.3.3: collisions on one side are cheaper).
    fn same_side_next(&self, k: usize) -> bool {
        let targets = self.targets();
        k + 1 < targets.len() && edge_of(&targets[k].normal) == edge_of(&targets[k + 1].normal)
    }

    /// Between two targets on one side: how far back from the start of the push the box moves
    /// sideways (m, along the push). The side is known where the last contact touched it; at
    /// the next point, `lateral` away along it, a side turned by the rotation still unknown lies
    /// up to `lateral * sin(rotation)` nearer, so that is added to the push's own start gap.
    fn same_side_retreat(&self, k: usize, uncertainty: f64) -> f64 {
        let targets = self.targets();
        let lateral = (targets[k + 1].point - targets[k].point).norm();
        lateral * uncertainty.sin()
    }

    /// The rotation still unknown of the held box (rad), from the detection and the contacts
    /// so far.
    fn rotation_uncertainty(&self) -> f64 {
        if self.detected || self.determines("theta") {
            ESTIMATED_ROTATION_UNCERTAINTY
        } else {
            ROTATION_UNCERTAINTY
        }
    }

    /// Whether the contacts so far determine `dof` (`x`, `y` or `theta`).
    fn determines(&self, dof: &str) -> bool {
        self.estimate_with([0.0, 0.0])
            .is_some_and(|e| e.determined.contains(&dof))
    }

    /// The translation still unknown of the held box along `normal` (TCP frame), from the
    /// detection and the contacts so far (m).
    fn translation_uncertainty(&self, normal: &Vector2<f64>) -> f64 {
        let dof = if normal.x.abs() > normal.y.abs() {
            "x"
        } else {
            "y"
        };
        if self.detected || self.determines(dof) {
            ESTIMATE_UNCERTAINTY
        } else {
            GRASP_UNCERTAINTY
        }
    }

    /// How much further back than `start_gap` the push onto target `k` starts (m, along the
    /// push), so the box cannot meet the peg before the guarded push: what is still unknown of
    /// where its side lies at the target point. Next to a contact on the same side that is
    /// only the unknown rotation over the distance between the two points; otherwise the
    /// unknown translation along the push and the unknown rotation over the point's distance
    /// from its side's middle, but never from behind the target's safe pose (the box came down
    /// there, and the planner checked the way from it; behind it may be the cart).
    fn push_margin(&self, k: usize) -> f64 {
        if k > 0 && self.same_side_next(k - 1) && self.results.len() >= k {
            return self.same_side_retreat(k - 1, self.rotation_uncertainty());
        }
        let t = self.targets()[k];
        let lateral = (t.point.x * t.normal.y - t.point.y * t.normal.x).abs();
        let wanted =
            self.translation_uncertainty(&t.normal) + lateral * self.rotation_uncertainty().sin();
        let (safe, start) = self.target_poses(k);
        wanted.min((safe.translation.vector - start.translation.vector).norm())
    }

    /// The TCP pose from which the box moves sideways between target `k` and the next on the
    /// same side, and the one it moves sideways to (before the next push): both backed off from
    /// their start poses by the same retreat.
    fn same_side_poses(&self, k: usize, uncertainty: f64) -> (Isometry3<f64>, Isometry3<f64>) {
        let u = self.config.approach;
        let back = self.same_side_retreat(k, uncertainty);
        let shift = Isometry3::translation(-u.x * back, -u.y * back, 0.0);
        let (_, from) = self.target_poses(k);
        let (_, to) = self.target_poses(k + 1);
        (shift * from, shift * to)
    }

    fn enter(&mut self, phase: Phase, time: f64) {
        self.log.push((time, crate::motion::variant_name(&phase)));
        self.phase = phase;
    }

    /// `flange_from_box` of the held box: the aligned top grasp, displaced by the estimate
    /// once there is one.
    fn flange_from_held_box(&self) -> Isometry3<f64> {
        let aligned = top_grasp_tcp_from_box(&self.config.box_size);
        let tcp_from_box = match self.estimate() {
            Some(e) => {
                let d = e.displacement;
                Isometry3::new(Vector3::new(d.x, d.y, 0.0), Vector3::new(0.0, 0.0, d.theta))
                    * aligned
            }
            None => aligned,
        };
        self.config.flange_from_tcp * tcp_from_box
    }

    /// The held box for the planner, grown by what is not known of the grasp.
    fn hold_in_planner(&mut self) {
        let grow = if self.estimate().is_some() {
            ESTIMATE_UNCERTAINTY
        } else {
            GRASP_UNCERTAINTY
        };
        let size = self.config.box_size + Vector3::new(2.0 * grow, 2.0 * grow, 0.0);
        let name = self.config.name.clone();
        self.planner.hold(&name, self.flange_from_held_box(), size);
    }

    /// Plan a transfer from `q` to the flange at `base_from_flange`, the straight moves through
    /// `then` free from there (`TransferPlanner::plan`), timed at `speed` of the arm's limits, the planned TCP kept for a viewer.
    #[allow(clippy::too_many_arguments)] // the planner's query and how to time its answer
    fn transfer(
        &mut self,
        label: &str,
        q: &Joints,
        base_from_flange: &Isometry3<f64>,
        then: &[Isometry3<f64>],
        then_with_held_box: bool,
        arm_tail: &[Isometry3<f64>],
        speed: f64,
    ) -> Result<PathMove, String> {
        let transfer = self
            .planner
            .plan_with_arm_tail(q, base_from_flange, then, then_with_held_box, arm_tail)
            .map_err(|e| format!("no collision-free path {label}: {e}"))?;
        self.planning_s += transfer.planning_s;
        let world_from_base = self.planner.model().world_from_base();
        let points = transfer
            .path
            .waypoints
            .iter()
            .map(|q| {
                (world_from_base * self.model.flange_pose(q) * self.config.flange_from_tcp)
                    .translation
                    .vector
            })
            .collect();
        self.plans.push(PlannedTcp {
            label: format!("{} {label}", self.config.name),
            points,
        });
        let limits = self
            .limits
            .scaled(speed, speed * speed)
            .unwrap_or(self.limits);
        Ok(PathMove::new(transfer.path, limits))
    }

    /// The flange poses the straight moves at the peg go through, for the nominal targets:
    /// lowered to each target's safe pose, pushed past the contact, backed off, and up beside
    /// the peg at the end.
    fn probe_lines(&self) -> Vec<Isometry3<f64>> {
        let c = &self.config;
        let u = Vector3::new(c.approach.x, c.approach.y, 0.0);
        let n = self.targets().len();
        let mut tcp = Vec::new();
        for k in 0..n {
            let (safe, start) = self.target_poses(k);
            // Entered from the previous target's side: sideways at the retreat.
            if k == 0 || !self.same_side_next(k - 1) {
                tcp.push(safe);
            }
            tcp.push(start);
            tcp.push(Isometry3::translation(u.x * c.start_gap, u.y * c.start_gap, 0.0) * start);
            if self.same_side_next(k) {
                let (from, to) = self.same_side_poses(k, ROTATION_UNCERTAINTY);
                tcp.push(from);
                tcp.push(to);
            } else {
                tcp.push(if k + 1 < n {
                    safe
                } else {
                    Isometry3::translation(-u.x * BACK_OFF, -u.y * BACK_OFF, 0.0) * start
                });
            }
        }
        if let Some(last) = tcp.last().copied() {
            tcp.push(Isometry3::translation(0.0, 0.0, PRE_GRASP_HEIGHT) * last);
        }
        tcp.iter().map(|p| self.flange_for_tcp(p)).collect()
    }

    /// A straight move of the flange by `d` (m, base frame) from where it is ([`line`]).
    fn line_by(&self, obs: &Observation, d: Vector3<f64>) -> CartesianMove {
        let end = Isometry3::from_parts(Translation3::from(d), UnitQuaternion::identity())
            * obs.base_from_flange;
        line(obs.base_from_flange, end)
    }

    /// The step for this period.
    pub fn update(&mut self, obs: &Observation) -> Step {
        self.wrenches.push(obs.wrench);
        if self.wrenches.len() > 64 {
            self.wrenches.drain(..32);
        }
        let t = obs.time();
        let vacuum = 1u8 << io::DO_VACUUM_ON;
        let period = self.period;
        loop {
            match &mut self.phase {
                Phase::Start => {
                    if self.not_seen {
                        return Step::Failed("the camera did not see the box".into());
                    }
                    // A planned transfer to the pre-grasp above the box, from where the cups
                    // go straight down onto its top face.
                    let Some((tcp, _)) = self.grasp_tcp(&obs.q) else {
                        return Step::Failed("the box is out of reach: no pre-grasp IK".into());
                    };
                    let down = PRE_GRASP_HEIGHT;
                    let lip = tcp * Isometry3::translation(0.0, 0.0, -self.config.standoff - down);
                    let name = self.config.name.clone();
                    self.planner.ignore(&name);
                    let goal = self.flange_for_tcp(&lip);
                    let then = [self.flange_for_tcp(
                        &(tcp * Isometry3::translation(0.0, 0.0, -self.config.standoff)),
                    )];
                    match self.transfer(
                        "to the pre-grasp",
                        &obs.q,
                        &goal,
                        &then,
                        false,
                        &[],
                        FREE_SPEED,
                    ) {
                        Ok(m) => self.enter(Phase::ToPick(m), t),
                        Err(why) => return Step::Failed(why),
                    }
                }
                Phase::ToPick(m) => match m.update(obs, self.outputs, period) {
                    Step::Done => {
                        let Some((tcp, _)) = self.grasp_tcp(&obs.q) else {
                            return Step::Failed("lost the grasp IK".into());
                        };
                        let lip = tcp * Isometry3::translation(0.0, 0.0, -self.config.standoff);
                        let mv = line(obs.base_from_flange, self.flange_for_tcp(&lip));
                        self.enter(Phase::Descend(mv), t);
                    }
                    other => return other,
                },
                Phase::Descend(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        self.outputs = vacuum;
                        self.enter(Phase::Seal { since: t }, t);
                    }
                    other => return other,
                },
                Phase::Seal { since } => {
                    if obs.input(io::DI_PART_PRESENT) {
                        let mv = self.line_by(obs, Vector3::new(0.0, 0.0, LIFT));
                        self.enter(Phase::Lift(mv), t);
                        continue;
                    }
                    if obs.input(io::DI_VACUUM_ERROR) || t - *since > SEAL_TIMEOUT {
                        return Step::Failed("no vacuum on the box (DI1 never rose)".into());
                    }
                    return Step::Command(Command::servo(obs.q, self.outputs));
                }
                Phase::Lift(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        // Planned to above the first target's safe pose beside the peg, the
                        // held box grown by the unknown grasp offset; lowered from there.
                        self.hold_in_planner();
                        let (safe, _) = self.target_poses(0);
                        let above = Isometry3::translation(0.0, 0.0, PRE_GRASP_HEIGHT) * safe;
                        let goal = self.flange_for_tcp(&above);
                        let then = self.probe_lines();
                        match self.transfer(
                            "to the peg",
                            &obs.q,
                            &goal,
                            &then,
                            false,
                            &[],
                            CARRY_SPEED,
                        ) {
                            Ok(m) => {
                                self.enter(Phase::ToPeg(m.requiring_input(io::DI_PART_PRESENT)), t)
                            }
                            Err(why) => return Step::Failed(why),
                        }
                    }
                    other => return other,
                },
                Phase::ToPeg(m) => match m.update(obs, self.outputs, period) {
                    Step::Done => {
                        let (safe, _) = self.target_poses(0);
                        match move_to(obs.base_from_flange, self.flange_for_tcp(&safe)) {
                            Ok(mv) => self.enter(Phase::Lower(mv), t),
                            Err(why) => return Step::Failed(why),
                        }
                    }
                    Step::Failed(why) if !obs.input(io::DI_PART_PRESENT) => {
                        self.planner.lose_held();
                        return Step::Failed(format!(
                            "the box was lost on the way to the peg ({why})"
                        ));
                    }
                    other => return other,
                },
                Phase::Rotate { turn, then } => match turn.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        let then = *then;
                        match move_to(obs.base_from_flange, then) {
                            Ok(mv) => self.enter(Phase::Align(mv), t),
                            Err(why) => return Step::Failed(why),
                        }
                    }
                    other => return other,
                },
                Phase::Lower(m) | Phase::Align(m) => match m.update(&self.model, obs, self.outputs)
                {
                    Step::Done => self.enter(
                        Phase::Settle {
                            since: t,
                            zeroed: false,
                        },
                        t,
                    ),
                    other => return other,
                },
                Phase::Settle { since, zeroed } => {
                    if t - *since < SETTLE {
                        return Step::Command(Command::servo(obs.q, self.outputs));
                    }
                    if !*zeroed {
                        *zeroed = true;
                        self.wrenches.clear();
                        return Step::ZeroFtSensor;
                    }
                    let (_, start) = self.target_poses(self.next);
                    let u = self.config.approach;
                    let back = self.push_margin(self.next);
                    let start = Isometry3::translation(-u.x * back, -u.y * back, 0.0) * start;
                    match move_to(obs.base_from_flange, self.flange_for_tcp(&start)) {
                        Ok(mv) => self.enter(Phase::Approach(mv), t),
                        Err(why) => return Step::Failed(why),
                    }
                }
                Phase::Approach(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        let u = Vector3::new(self.config.approach.x, self.config.approach.y, 0.0);
                        let travel = self.config.max_travel + self.push_margin(self.next);
                        let collide = Collide::new(
                            obs.base_from_flange,
                            u,
                            travel,
                            (self.config.probe_speed, PUSH_ACCELERATION),
                            self.config.push,
                            self.config.tau_max,
                        );
                        self.enter(Phase::Collide(collide), t);
                    }
                    other => return other,
                },
                Phase::Collide(collide) => {
                    let contact =
                        match collide.update(&self.model, obs, self.outputs, &self.wrenches) {
                            Collided::Contact(contact) => contact,
                            Collided::Step(step) => return step,
                        };
                    let dir = collide.direction();
                    let p = contact.base_from_flange.translation.vector;
                    let tcp = contact.base_from_flange * self.config.flange_from_tcp;
                    // The peg's surface point facing the box: where a box that had not
                    // tilted would touch it.
                    let u = self.config.approach * self.config.peg_radius;
                    let peg = nalgebra::Point3::new(
                        self.config.peg_xy.x - u.x,
                        self.config.peg_xy.y - u.y,
                        self.config.contact_z,
                    );
                    let c = tcp.inverse() * peg;
                    self.results.push(ProbeResult {
                        flange_at_contact: [p.x, p.y, p.z],
                        travel: contact.travel,
                        torque: contact.torque,
                        time: t,
                        contact_in_tcp: [c.x, c.y, c.z],
                    });
                    self.wrenches.clear();
                    // Back off 20 mm after the last contact; before another, all the way
                    // to the safe distance, where the box may turn.
                    let back = if self.next + 1 < self.targets().len() {
                        let safe = if self.same_side_next(self.next) {
                            // Estimated with this contact: the next point's side is known.
                            let uncertainty = self.rotation_uncertainty();
                            self.same_side_poses(self.next, uncertainty).0
                        } else {
                            self.target_poses(self.next).0
                        };
                        let d = safe.translation.vector - tcp.translation.vector;
                        Isometry3::translation(d.x, d.y, 0.0) * obs.base_from_flange
                    } else {
                        Isometry3::translation(-dir.x * BACK_OFF, -dir.y * BACK_OFF, 0.0)
                            * obs.base_from_flange
                    };
                    match move_to(obs.base_from_flange, back) {
                        Ok(mv) => self.enter(Phase::BackOff(mv), t),
                        Err(why) => return Step::Failed(why),
                    }
                    continue;
                }
                Phase::BackOff(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        self.next += 1;
                        if self.next >= self.targets().len() {
                            self.enter(Phase::Hold { since: t }, t);
                            continue;
                        }
                        // Out to the safe distance first, then turn and shift for the next
                        // point well clear of the peg; on the same side, sideways at the
                        // retreat.
                        let previous = self.next - 1;
                        let safe_next = if self.same_side_next(previous) {
                            let uncertainty = self.rotation_uncertainty();
                            self.same_side_poses(previous, uncertainty).1
                        } else {
                            self.target_poses(self.next).0
                        };
                        // Rotate in place for another side, then Move (thesis §4.2.3).
                        let goal = self.flange_for_tcp(&safe_next);
                        if obs.base_from_flange.rotation.angle_to(&goal.rotation)
                            > MOVE_TURN_TOLERANCE
                        {
                            let turn = Rotate::new(obs.base_from_flange, goal.rotation);
                            self.enter(Phase::Rotate { turn, then: goal }, t);
                        } else {
                            match move_to(obs.base_from_flange, goal) {
                                Ok(mv) => self.enter(Phase::Align(mv), t),
                                Err(why) => return Step::Failed(why),
                            }
                        }
                    }
                    other => return other,
                },
                Phase::Hold { since } => {
                    if t - *since >= HOLD {
                        if self.config.place.is_some() {
                            // Straight up beside the peg until the box clears its top.
                            let mv = self.line_by(obs, Vector3::new(0.0, 0.0, PRE_GRASP_HEIGHT));
                            self.enter(Phase::LeavePeg(mv), t);
                        } else {
                            self.enter(Phase::Done, t);
                        }
                        continue;
                    }
                    return Step::Command(Command::servo(obs.q, self.outputs));
                }
                Phase::LeavePeg(_) | Phase::ToPlace(_) | Phase::PlaceDown(_)
                    if !obs.input(io::DI_PART_PRESENT) =>
                {
                    self.planner.lose_held();
                    return Step::Failed(
                        "the box was lost on the way to its place (DI1 fell)".into(),
                    );
                }
                Phase::LeavePeg(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        // Planned to above the place pose with the estimated grasp, from where
                        // the box goes straight down onto the pallet.
                        let Some(tcp) = self.place_tcp() else {
                            return Step::Failed("no place pose".into());
                        };
                        self.hold_in_planner();
                        let above = Isometry3::translation(0.0, 0.0, PRE_GRASP_HEIGHT) * tcp;
                        let goal = self.flange_for_tcp(&above);
                        // Down to where the box is let go, the last of it (inside the margin
                        // by design, over the pallet or a box) unchecked.
                        let low = Isometry3::translation(0.0, 0.0, PLACE_HOVER + DESCENT_UNCHECKED);
                        let then = [self.flange_for_tcp(&(low * tcp))];
                        // ... and the arm alone on down to where the box is let go.
                        let hover = Isometry3::translation(0.0, 0.0, PLACE_HOVER);
                        let tail = [self.flange_for_tcp(&(hover * tcp))];
                        match self.transfer(
                            "to the place",
                            &obs.q,
                            &goal,
                            &then,
                            true,
                            &tail,
                            CARRY_SPEED,
                        ) {
                            Ok(m) => self.enter(Phase::ToPlace(m), t),
                            Err(why) => return Step::Failed(why),
                        }
                    }
                    other => return other,
                },
                Phase::ToPlace(m) => match m.update(obs, self.outputs, period) {
                    Step::Done => {
                        let Some(tcp) = self.place_tcp() else {
                            return Step::Failed("no place pose".into());
                        };
                        // Down to a few millimetres above the target, then let go.
                        let over = Isometry3::translation(0.0, 0.0, PLACE_HOVER) * tcp;
                        let mv = line(obs.base_from_flange, self.flange_for_tcp(&over));
                        self.enter(Phase::PlaceDown(mv), t);
                    }
                    other => return other,
                },
                Phase::PlaceDown(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => {
                        self.outputs = 1 << io::DO_BLOW_OFF;
                        self.enter(Phase::Release { since: t }, t);
                    }
                    other => return other,
                },
                Phase::Release { since } => {
                    if t - *since < 0.25 {
                        return Step::Command(Command::servo(obs.q, self.outputs));
                    }
                    self.outputs = 0;
                    if let Some(place) = self.config.place {
                        let name = self.config.name.clone();
                        self.planner.put_down(&name, place);
                    }
                    let mv = self.line_by(obs, Vector3::new(0.0, 0.0, PRE_GRASP_HEIGHT));
                    self.enter(Phase::PlaceLeave(mv), t);
                }
                Phase::PlaceLeave(m) => match m.update(&self.model, obs, self.outputs) {
                    Step::Done => self.enter(Phase::Done, t),
                    other => return other,
                },
                Phase::Done => return Step::Done,
            }
        }
    }
}

/// A straight move of the flange between two rests at [`LINE_SPEED`] and [`LINE_ACCELERATION`].
fn line(start: Isometry3<f64>, end: Isometry3<f64>) -> CartesianMove {
    CartesianMove::trapezoid(start, end, LINE_SPEED, LINE_ACCELERATION)
}

/// A *Move* of the flange between two rests at [`LINE_SPEED`] and [`LINE_ACCELERATION`].
fn move_to(start: Isometry3<f64>, goal: Isometry3<f64>) -> Result<Move, String> {
    Move::new(start, goal, LINE_SPEED, LINE_ACCELERATION)
}

/// The edge of `estimate::outline` (0 = -y side, 1 = +x, 2 = +y, 3 = -x) whose outward normal
/// is nearest `normal` (TCP frame).
fn edge_of(normal: &Vector2<f64>) -> usize {
    let normals = [-Vector2::y(), Vector2::x(), Vector2::y(), -Vector2::x()];
    (0..4)
        .max_by(|&a, &b| normals[a].dot(normal).total_cmp(&normals[b].dot(normal)))
        .unwrap_or(0)
}

impl Routine for PickAndProbe {
    fn update(&mut self, obs: &Observation) -> Step {
        PickAndProbe::update(self, obs)
    }

    fn name(&self) -> &'static str {
        "pick-and-probe"
    }
}
