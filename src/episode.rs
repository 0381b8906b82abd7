//! The episode runner: build the backend, pick the controller the scenario calls for, tick
//! observe -> update -> step until the controller is done, fails or time runs out, and report.

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use nalgebra::Isometry3;

pub use control::PlannedTcp;
use control::{
    AttemptOutcome, DepalSpeeds, Depalletize, PickAndProbe, ProbeConfig, ProbeFace, ProbeResult,
    Routine, Step,
};
use robots::{Command, EndEffector, Observation, Robot, RobotModel};
use sim::{Event, Twin};
use world::{Scenario, Scene};

/// What a controller knows of the cell before it starts: the scenario, its layout, the arm and
/// gripper, its camera, and where it believes each box is. Built from the scenario alone, so the
/// twin in-process and an arm over RTDE get the very same controller.
#[derive(Debug, Clone)]
pub struct Cell {
    scenario: Scenario,
    scene: Scene,
    model: RobotModel,
    gripper: EndEffector,
    /// Each scene box's offset from the layout as the controller believes it (the scenario's
    /// fixed or MAN-mode grasp offset); zero in the DET modes, where the camera looks first.
    offsets: Vec<(f64, f64, f64)>,
}

impl Cell {
    /// The cell of a scenario.
    pub fn new(scenario: &Scenario) -> Result<Cell, String> {
        let scene = Scene::build(scenario);
        let gripper = EndEffector::new(scenario.gripper.model, scenario.gripper.cup());
        let offsets = robots::grasp_offsets(scenario, &scene, &gripper);
        Ok(Cell {
            model: RobotModel::load(scenario.robot.model).map_err(|e| e.to_string())?,
            gripper,
            scenario: scenario.clone(),
            scene,
            offsets,
        })
    }

    /// The cell the twin simulates.
    pub fn of(twin: &Twin) -> Cell {
        Cell {
            scenario: twin.scenario().clone(),
            scene: twin.scene().clone(),
            model: twin.model().clone(),
            gripper: twin.gripper().clone(),
            offsets: twin
                .scene()
                .boxes
                .iter()
                .map(|b| twin.planned_grasp_offset(&b.name).unwrap_or_default())
                .collect(),
        }
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Its layout.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The arm.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The end effector.
    pub fn gripper(&self) -> &EndEffector {
        &self.gripper
    }

    /// `world_from_base` of the arm.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        self.scene.world_from_robot_base
    }

    /// Whether the controller looks at the boxes with the camera before it picks them: the
    /// DET modes (`GraspOffsetMode::grasps_after_detection`).
    pub fn grasps_after_detection(&self) -> bool {
        matches!(
            self.scenario.grasp_offset,
            Some(world::GraspOffsetConfig::Mode { mode }) if mode.grasps_after_detection()
        )
    }

    /// The scenario's camera as the controller knows it: its intrinsics and, on the flange,
    /// `flange_from_camera`; None without a camera.
    pub fn camera(&self) -> Option<(robots::DepthIntrinsics, Option<Isometry3<f64>>)> {
        let c = self.scenario.camera.as_ref()?;
        let intrinsics = sim::camera::CameraProfile::of(c.model).intrinsics();
        let flange_from_camera = match sim::camera::CameraMount::of(c) {
            sim::camera::CameraMount::Flange(pose) => Some(pose),
            sim::camera::CameraMount::Fixed(_) => None,
        };
        Some((intrinsics, flange_from_camera))
    }

    /// Where the controller believes box `name` is before the episode starts: its place in the
    /// layout, moved so that a top grasp there holds the box displaced by the scenario's fixed
    /// or MAN-mode offset (`robots::detected_box_pose`); in the DET modes the layout alone,
    /// which the camera's detection replaces ([`Controller::Observed`]).
    pub fn prior_box_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        let (b, offset) = self
            .scene
            .boxes
            .iter()
            .zip(&self.offsets)
            .find(|(b, _)| b.name == name)?;
        Some(robots::detected_box_pose(
            &b.world_from_box,
            &b.size,
            *offset,
        ))
    }
}

/// A robot an episode runs on: the twin, whose ground truth feeds the report and the recorder,
/// or an arm over RTDE, which reports only what a UR reports.
pub trait EpisodeRobot: Robot {
    /// The twin, when the episode runs in-process.
    fn twin(&self) -> Option<&Twin> {
        None
    }

    /// The twin, mutably (the runner takes delivered boxes off the mobile base).
    fn twin_mut(&mut self) -> Option<&mut Twin> {
        None
    }

    /// Start driving the mobile base to `world_from_mobile_base`; it moves while the arm is
    /// stepped. An error where no mobile base is reachable from here.
    fn drive_base_to(&mut self, _world_from_mobile_base: Isometry3<f64>) -> Result<(), String> {
        Err("this robot has no mobile base the episode can drive".into())
    }

    /// Whether the mobile base is still on its way; an error where that cannot be known.
    fn base_moving(&mut self) -> Result<bool, String> {
        Ok(false)
    }

    /// A frame of the cell's depth camera now; an error where the robot has none.
    fn capture_depth(&mut self) -> Result<robots::DepthFrame, String> {
        Err(
            "this robot has no depth camera the episode can read: the DET modes look at the \
             boxes before picking them; run in the twin, or use a MAN mode"
                .into(),
        )
    }
}

impl EpisodeRobot for Twin {
    fn twin(&self) -> Option<&Twin> {
        Some(self)
    }

    fn twin_mut(&mut self) -> Option<&mut Twin> {
        Some(self)
    }

    fn drive_base_to(&mut self, world_from_mobile_base: Isometry3<f64>) -> Result<(), String> {
        Twin::drive_base_to(self, world_from_mobile_base).map_err(|e| e.to_string())
    }

    fn base_moving(&mut self) -> Result<bool, String> {
        Ok(Twin::base_moving(self))
    }

    fn capture_depth(&mut self) -> Result<robots::DepthFrame, String> {
        robots::DepthCamera::capture(self)
    }
}

/// Over RTDE the mobile base is driven through palletwin's own dashboard commands, which
/// `palletwin serve` of a rack cell answers (`palletwin base goto X Y Z`, `palletwin base`);
/// a real UR does not know them, and its answer is reported.
impl EpisodeRobot for robots::ur::UrRobot {
    fn drive_base_to(&mut self, world_from_mobile_base: Isometry3<f64>) -> Result<(), String> {
        let p = world_from_mobile_base.translation.vector;
        let reply = self
            .dashboard_command(&format!("palletwin base goto {} {} {}", p.x, p.y, p.z))
            .map_err(|e| e.to_string())?;
        match reply.trim() {
            "palletwin base moving" => Ok(()),
            "palletwin base none" => Err(
                "the cell behind this controller has no mobile base: serve a rack scenario \
                 (`palletwin serve FILE`)"
                    .into(),
            ),
            other => Err(format!(
                "the controller cannot drive a mobile base (it answered `{other}`): the rack \
                 episode over RTDE needs `palletwin serve` of the same scenario"
            )),
        }
    }

    fn base_moving(&mut self) -> Result<bool, String> {
        let reply = self
            .dashboard_command("palletwin base")
            .map_err(|e| e.to_string())?;
        let reply = reply.trim();
        if reply == "palletwin base moving" {
            Ok(true)
        } else if reply.starts_with("palletwin base stopped") {
            Ok(false)
        } else {
            Err(format!("mobile base: {reply}"))
        }
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The controller finished its task.
    Completed,
    /// The controller or the robot gave up.
    Failed,
    /// The time limit passed first.
    TimedOut,
}

/// The JSON report of an episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeReport {
    /// How it ended.
    pub outcome: Outcome,
    /// Why, when it did not complete.
    pub failure: Option<String>,
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Controller.
    pub controller: String,
    /// How the peg probe pushed (`line` or `force-mode`); None without a probe.
    pub probe_push: Option<String>,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Wall-clock time of the loop (s). Not reproducible, unlike everything else.
    pub wall_time_s: f64,
    /// Simulated over wall time.
    pub real_time_factor: f64,
    /// Control periods run.
    pub ticks: u64,
    /// Physics steps run.
    pub physics_steps: u64,
    /// Twin events: grasps, detachments, protective stops.
    pub events: Vec<Event>,
    /// Deepest box contact penetration seen (m).
    pub max_penetration_m: f64,
    /// The two objects of that contact.
    pub max_penetration_between: Option<(String, String)>,
    /// Boxes the solver simulated per control period, on average (dynamic and awake; the
    /// twin freezes and puts to sleep the others). None over RTDE.
    pub live_boxes_mean: Option<f64>,
    /// Box displacement in the gripper the scenario asked for (x m, y m, theta rad).
    pub grasp_offset_planned: Option<[f64; 3]>,
    /// Box displacement in the gripper at the end of the pick, measured in the twin.
    pub grasp_offset_true: Option<[f64; 3]>,
    /// What the peg probe found (its first contact).
    pub probe: Option<ProbeResult>,
    /// The in-hand estimate, for episodes that ran a contact plan.
    pub estimation: Option<crate::estimation::EstimationReport>,
    /// Rack depalletization: boxes on the pallet at the start (None for other episodes).
    pub boxes_total: Option<usize>,
    /// Rack depalletization: boxes that came to rest on the mobile base's deposit spot
    /// (ground truth; None over RTDE, where there is none).
    pub boxes_delivered: Option<usize>,
    /// Rack depalletization: boxes the gripper lost, or that ended off the pallet and off the
    /// deposit spot after an attempt at them (ground truth).
    pub boxes_dropped: Option<usize>,
    /// Rack depalletization: boxes never attempted that moved more than 1 cm or 2 deg from
    /// where they stood (ground truth).
    pub boxes_knocked: Option<usize>,
    /// Rack depalletization: contacts of the arm or gripper with anything but the box being
    /// handled, counted as contacts that start (ground truth).
    pub unplanned_contacts: Option<usize>,
    /// Rack depalletization: what became of each box.
    pub boxes: Vec<BoxOutcome>,
    /// Palletization cycle: where each box ended against its target.
    pub placements: Vec<Placement>,
    /// Whether the episode ran on the twin in-process: events, penetration, grasp truth and
    /// box outcomes are its ground truth; over RTDE they are not known (empty, `null`).
    pub ground_truth: bool,
    /// Controller phases with their start times (s).
    pub phases: Vec<(f64, String)>,
    /// Palletization cycle: each box's time split as in thesis Fig. 4.11.
    pub cycle_timing: Vec<BoxTiming>,
    /// TAMP: whether every goal holds in the twin's final state (ground truth; None over RTDE
    /// and for other episodes).
    pub goal_satisfied: Option<bool>,
    /// TAMP: each goal against the final state.
    pub goals: Vec<GoalCheck>,
    /// TAMP: the plan's actions and whether each ran to its end.
    pub actions: Vec<ActionOutcome>,
    /// TAMP: how the plan was made.
    pub tamp: Option<TampPlanning>,
}

/// How the executed TAMP plan was made.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TampPlanning {
    /// The planner (`protamp`, `tm-rrt`, `planet`).
    pub planner: String,
    /// Planning wall time (s); the twin does not run meanwhile.
    pub planning_time_s: f64,
    /// `finite` (the predefined poses) or `unlimited` (sampled poses).
    pub symbolic_space: String,
}

/// One action of an executed TAMP plan.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ActionOutcome {
    /// Its name (`pick(O1, top, start)`).
    pub name: String,
    /// Whether it ran to its end (a pick sealed on its object, a place released it).
    pub executed: bool,
}

/// How far a goal object may end from its goal pose (m): the planner places to the
/// millimetre; the object drops 4 mm (`PLACE_CLEARANCE`) when it is blown off.
pub const GOAL_POSITION_TOLERANCE: f64 = 0.01;
/// How far it may sit above or below resting on its region's surface (m).
pub const GOAL_HEIGHT_TOLERANCE: f64 = 0.005;
/// How far it may be turned from its goal yaw, or tilted (rad; 5 deg).
pub const GOAL_ANGLE_TOLERANCE: f64 = 0.0873;

/// One goal condition against the twin's final state.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct GoalCheck {
    /// The object.
    pub object: String,
    /// What it must satisfy: `pose g1` or `region placetable`.
    pub target: String,
    /// Whether it does.
    pub satisfied: bool,
    /// Horizontal distance from the goal pose (m); None for a region goal.
    pub position_error_m: Option<f64>,
    /// Height above resting on the region's surface (m).
    pub height_error_m: f64,
    /// Tilt from upright (rad).
    pub tilt_rad: f64,
    /// Yaw from the goal pose's, modulo a half turn (a cuboid's symmetry; rad); None for a
    /// region goal.
    pub yaw_error_rad: Option<f64>,
}

/// Check the goals of `problem` against the twin's ground truth: a pose goal holds when the
/// object rests on its region (height and tilt within tolerance) within
/// [`GOAL_POSITION_TOLERANCE`] and [`GOAL_ANGLE_TOLERANCE`] of the pose; a region goal when it
/// rests on the region with its footprint inside. `finite`: the symbolic space the plan was
/// made in (pose goals there, region goals in the unlimited one).
pub fn check_goals(
    twin: &Twin,
    problem: &world::tamp::TampProblem,
    finite: bool,
) -> Vec<GoalCheck> {
    use world::tamp::GoalTarget;
    problem
        .goals
        .iter()
        .map(|g| {
            let object = &problem.objects[g.object];
            let pose = twin.box_pose(&object.name);
            let (target, region) = match g.target(finite) {
                GoalTarget::Pose(p) => (
                    format!("pose {}", problem.pose_name(p)),
                    problem.poses[p].region,
                ),
                GoalTarget::Region(r) => (format!("region {}", problem.regions[r].name), r),
            };
            let Some(pose) = pose else {
                return GoalCheck {
                    object: object.name.clone(),
                    target,
                    satisfied: false,
                    position_error_m: None,
                    height_error_m: f64::NAN,
                    tilt_rad: f64::NAN,
                    yaw_error_rad: None,
                };
            };
            let surface = &problem.regions[region];
            let p = pose.translation.vector;
            let height = p.z - (surface.center.z + object.size.z / 2.0);
            let up = pose.rotation * Vector3::z();
            let tilt = up.z.clamp(-1.0, 1.0).acos();
            let x_axis = pose.rotation * Vector3::x();
            let yaw = x_axis.y.atan2(x_axis.x);
            let resting = height.abs() <= GOAL_HEIGHT_TOLERANCE && tilt <= GOAL_ANGLE_TOLERANCE;
            let (position_error, yaw_error, placed) = match g.target(finite) {
                GoalTarget::Pose(k) => {
                    let goal = &problem.poses[k];
                    let d = Vector2::new(p.x - goal.xy[0], p.y - goal.xy[1]).norm();
                    let turn = std::f64::consts::PI;
                    let dyaw = ((yaw - goal.yaw).rem_euclid(turn) + turn / 2.0).rem_euclid(turn)
                        - turn / 2.0;
                    (
                        Some(d),
                        Some(dyaw.abs()),
                        d <= GOAL_POSITION_TOLERANCE && dyaw.abs() <= GOAL_ANGLE_TOLERANCE,
                    )
                }
                GoalTarget::Region(r) => (
                    None,
                    None,
                    problem.regions[r].holds(&object.size, [p.x, p.y], yaw),
                ),
            };
            GoalCheck {
                object: object.name.clone(),
                target,
                satisfied: resting && placed,
                position_error_m: position_error,
                height_error_m: height,
                tilt_rad: tilt,
                yaw_error_rad: yaw_error,
            }
        })
        .collect()
}

/// Where one box's cycle time went, split as in thesis Fig. 4.11, whose times are the cycle's
/// divided by the number of boxes.
///
/// Detection is the cycle's Detection step (the DET modes) shared out over the boxes: the
/// simulated move to the observation pose and the rest before the frame, plus the detection's
/// wall time on the frame; `None` where the cycle took no frame (the MAN modes, whose box was
/// put into the gripper by hand), never a 0 that would read as measured. Planning is the wall
/// time of the box's transfer plans, with its share of the observation move's plan: the twin
/// runs in lockstep with the controller and does not advance while it plans or detects, as a
/// real arm would wait, so both are added to the simulated time. Estimation runs from the
/// arrival above the peg to the hold after the last contact; everything else (pick, carry,
/// place) is Other.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BoxTiming {
    /// Box index in the cycle.
    pub index: usize,
    /// Simulated time from the box's first phase to its `Done`, plus its planning (s).
    pub total_s: f64,
    /// Camera detection (s); None: not modelled.
    pub detection_s: Option<f64>,
    /// Motion planning, wall time (s).
    pub planning_s: Option<f64>,
    /// Induced contacts and estimation (simulated s).
    pub estimation_s: f64,
    /// Pick, transfer and place (simulated s).
    pub other_s: f64,
}

/// The Fig. 4.11 split of each box of a cycle that finished, from its phase log and planning
/// times; empty for other controllers.
pub fn cycle_timing(controller: &Controller) -> Vec<BoxTiming> {
    let Some((routines, _)) = controller.cycle() else {
        return Vec::new();
    };
    // The Detection step's time and its plan's, per box of the cycle.
    let n = routines.len().max(1) as f64;
    let (detection, observe_planning) = match controller {
        Controller::Observed(o) => (
            o.detection_sim_s()
                .map(|s| (s + o.observe().processing_s()) / n),
            o.observe().planning_s() / n,
        ),
        _ => (None, 0.0),
    };
    let mut out = Vec::new();
    for (k, r) in routines.iter().enumerate() {
        let log = r.log();
        let at = |name: &str| log.iter().find(|(_, p)| p == name).map(|(t, _)| *t);
        let (Some(first), Some(done)) = (log.first(), at("Done")) else {
            break;
        };
        let estimation = match (at("Lower"), at("Hold")) {
            (Some(a), Some(b)) if b >= a => b - a,
            _ => 0.0,
        };
        let simulated = done - first.0;
        let planning = r.planning_s() + observe_planning;
        out.push(BoxTiming {
            index: k,
            total_s: simulated + planning + detection.unwrap_or(0.0),
            detection_s: detection,
            planning_s: Some(planning),
            estimation_s: estimation,
            other_s: simulated - estimation,
        });
    }
    out
}

/// What became of one box of a rack depalletization.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BoxOutcome {
    /// The box.
    pub name: String,
    /// `delivered`, `dropped`, `seal_not_formed` (attempted, never held; still in place),
    /// `knocked` (never attempted, moved), `not_extracted` (the planner found no extraction;
    /// in place), or, over RTDE without ground truth, the controller's view (`released`,
    /// `lost_in_transport`, `aborted`).
    pub outcome: String,
    /// Grasped face, for attempted boxes.
    pub side: Option<String>,
    /// Wall time its planning took (s), for attempted boxes.
    pub planning_time_s: Option<f64>,
    /// Simulated time from the start of its pick to the arm back at the ready pose (s).
    pub sim_time_s: Option<f64>,
}

/// Where a box ended, against where the cycle meant to put it.
#[derive(Debug, Clone, Serialize)]
pub struct Placement {
    /// The box.
    pub object: String,
    /// Horizontal distance of its centre from the target (m).
    pub error_xy_m: f64,
    /// Yaw error, modulo the box's half-turn symmetry (rad).
    pub error_theta_rad: f64,
    /// Why the cycle gave it up, if it did.
    pub failure: Option<String>,
}

/// The placements of a cycle: each box's final pose against its target.
pub fn placements(
    twin: &Twin,
    controller: &Controller,
    targets: &[(String, Isometry3<f64>)],
) -> Vec<Placement> {
    let failures = controller
        .cycle()
        .map(|(_, f)| f.to_vec())
        .unwrap_or_default();
    targets
        .iter()
        .enumerate()
        .filter_map(|(k, (name, target))| {
            let pose = twin.box_pose(name)?;
            let d = target.inverse() * pose;
            let (_, _, yaw) = d.rotation.euler_angles();
            Some(Placement {
                object: name.clone(),
                error_xy_m: d.translation.vector.xy().norm(),
                error_theta_rad: (robots::wrap_pi(2.0 * yaw) / 2.0).abs(),
                failure: failures
                    .iter()
                    .find(|(i, _)| *i == k)
                    .map(|(_, w)| w.clone()),
            })
        })
        .collect()
}

/// Something that watches the episode tick by tick (the Rerun recorder).
pub trait Observer {
    /// Before the first tick.
    fn start(&mut self, twin: &Twin) -> Result<(), String>;
    /// After every tick.
    fn tick(&mut self, twin: &Twin, obs: &Observation, tick: u64) -> Result<(), String>;
    /// After every tick of an episode on a remote arm (no twin to look at).
    fn tick_remote(&mut self, _obs: &Observation, _tick: u64) {}
    /// A path the controller has just planned (its TCP, world frame).
    fn plan(&mut self, _path: &PlannedTcp) -> Result<(), String> {
        Ok(())
    }
    /// A depth frame the twin's camera took from `world_from_camera`, and the boxes detected
    /// in it (camera frame).
    fn depth_frame(
        &mut self,
        _frame: &robots::DepthFrame,
        _world_from_camera: &Isometry3<f64>,
        _detections: &[control::DetectedBox],
    ) -> Result<(), String> {
        Ok(())
    }
    /// After the last tick.
    fn finish(&mut self, twin: &Twin, report: &EpisodeReport) -> Result<(), String>;
}

/// The controller an episode runs.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // one per episode: its size does not matter
pub enum Controller {
    /// Cart cell with a peg: pick one box, probe the peg with it, hold it.
    Probe(PickAndProbe),
    /// Rack cell: depalletize the rack with planned motions (thesis §1.3.2).
    Depal(Box<Depalletize>),
    /// Palletization cycle (thesis §4.3.3): for each source box, pick, estimate at the peg,
    /// place on the destination pallet corrected by the estimate. A box that fails is given
    /// up (vacuum off) and the cycle goes on with the next.
    Cycle(Vec<PickAndProbe>, usize, Vec<GivenUp>),
    /// Table cell: execute a TAMP solution (thesis ch. 2) with suction.
    Tamp(Box<control::ExecuteTampPlan>),
    /// The Detection step, then the probe or cycle inside, its boxes picked where the camera
    /// saw them (the DET modes, thesis §4.3.2-4.3.3).
    Observed(Box<Observed>),
}

/// A box a cycle gave up: its index in the cycle and why.
pub type GivenUp = (usize, String);

/// The Detection step before a probe or a cycle: the camera looks at the boxes from the
/// observation pose, and each of the inner controller's picks goes where the camera saw its
/// box (one not seen is given up).
#[derive(Debug)]
pub struct Observed {
    observe: control::ObserveBoxes,
    inner: Controller,
    observing: bool,
}

/// How far from its place in the layout a box is still taken for the one detected (m): under
/// half the 0.23 m width of the cell's boxes, so a neighbour is never taken for it.
const DETECTION_MATCH: f64 = 0.1;

impl Observed {
    /// The Detection step.
    pub fn observe(&self) -> &control::ObserveBoxes {
        &self.observe
    }

    /// The controller it runs after the Detection step.
    pub fn inner(&self) -> &Controller {
        &self.inner
    }

    /// Simulated time of the Detection step: from its start to the frame (s); None before the
    /// frame.
    pub fn detection_sim_s(&self) -> Option<f64> {
        let log = self.observe.log();
        let start = log.first()?.0;
        let capture = log.iter().find(|(_, p)| p == "Capture")?.0;
        Some(capture - start)
    }

    /// Hand each pick its box as detected.
    fn apply_detections(&mut self) {
        let observe = &self.observe;
        let set = |r: &mut PickAndProbe| {
            let c = r.config();
            let seen = observe.detected_box(&c.base_from_box, &c.box_size, DETECTION_MATCH);
            r.set_detection(seen);
        };
        match &mut self.inner {
            Controller::Probe(r) => set(r),
            Controller::Cycle(routines, _, _) => routines.iter_mut().for_each(set),
            _ => {}
        }
    }
}

impl Routine for Controller {
    fn update(&mut self, obs: &Observation) -> Step {
        match self {
            Controller::Probe(r) => r.update(obs),
            Controller::Depal(r) => r.update(obs),
            Controller::Tamp(r) => r.update(obs),
            Controller::Observed(o) => {
                if o.observing {
                    match o.observe.update(obs) {
                        Step::Done => {
                            o.apply_detections();
                            o.observing = false;
                        }
                        other => return other,
                    }
                }
                o.inner.update(obs)
            }
            Controller::Cycle(routines, k, failures) => loop {
                let Some(r) = routines.get_mut(*k) else {
                    return if failures.len() == routines.len() {
                        Step::Failed("every box failed".into())
                    } else {
                        Step::Done
                    };
                };
                let ended = match r.update(obs) {
                    Step::Done => None,
                    Step::Failed(why) => Some(why),
                    other => return other,
                };
                // The next box is planned in the cell as this routine left it.
                let mut planner = r.planner().clone();
                if let Some(why) = ended {
                    // A given-up box may be anywhere: off the flange, out of the obstacles.
                    planner.lose_held();
                    failures.push((*k, why));
                }
                *k += 1;
                if let Some(next) = routines.get_mut(*k) {
                    next.set_planner(planner);
                }
            },
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Controller::Probe(r) => Routine::name(r),
            Controller::Depal(r) => Routine::name(r.as_ref()),
            Controller::Cycle(..) => "palletization-cycle",
            Controller::Tamp(r) => Routine::name(r.as_ref()),
            Controller::Observed(o) => o.inner.name(),
        }
    }
}

impl Controller {
    /// Paths planned since the last call, for a viewer.
    fn take_plans(&mut self) -> Vec<PlannedTcp> {
        match self {
            Controller::Probe(r) => r.take_plans(),
            Controller::Depal(r) => r.take_plans(),
            Controller::Tamp(r) => r.take_plans(),
            Controller::Cycle(routines, _, _) => {
                routines.iter_mut().flat_map(|r| r.take_plans()).collect()
            }
            Controller::Observed(o) => o.inner.take_plans(),
        }
    }

    /// The routines of a palletization cycle, observed or not, and the boxes it gave up.
    pub fn cycle(&self) -> Option<(&[PickAndProbe], &[GivenUp])> {
        match self {
            Controller::Cycle(routines, _, failures) => Some((routines, failures)),
            Controller::Observed(o) => o.inner.cycle(),
            _ => None,
        }
    }

    /// How this controller's peg probes push; None without a probe.
    pub fn probe_push(&self) -> Option<control::ProbePush> {
        match self {
            Controller::Probe(r) => Some(r.config().push),
            Controller::Cycle(routines, _, _) => routines.first().map(|r| r.config().push),
            Controller::Observed(o) => o.inner.probe_push(),
            Controller::Depal(_) | Controller::Tamp(_) => None,
        }
    }

    /// Make every peg probe of this controller push with `push`; false when it has none.
    pub fn set_probe_push(&mut self, push: control::ProbePush) -> bool {
        match self {
            Controller::Probe(r) => {
                r.set_push(push);
                true
            }
            Controller::Cycle(routines, _, _) => {
                routines.iter_mut().for_each(|r| r.set_push(push));
                !routines.is_empty()
            }
            Controller::Observed(o) => o.inner.set_probe_push(push),
            Controller::Depal(_) | Controller::Tamp(_) => false,
        }
    }

    /// The pick-and-probe routine of a probe episode, observed or not.
    pub fn probe(&self) -> Option<&PickAndProbe> {
        match self {
            Controller::Probe(r) => Some(r),
            Controller::Observed(o) => o.inner.probe(),
            _ => None,
        }
    }

    /// The depth frame a [`Step::Capture`] asked for: the boxes detected in it.
    fn take_frame(&mut self, frame: &robots::DepthFrame) -> Result<(), String> {
        match self {
            Controller::Observed(o) => o.observe.take_frame(frame),
            _ => Err("the controller asked for no depth frame".into()),
        }
    }

    fn log(&self) -> Vec<(f64, String)> {
        match self {
            Controller::Probe(r) => r.log().to_vec(),
            Controller::Depal(r) => r.log(),
            Controller::Tamp(r) => r.log().to_vec(),
            Controller::Cycle(routines, _, _) => routines
                .iter()
                .enumerate()
                .flat_map(|(i, r)| {
                    r.log()
                        .iter()
                        .map(move |(t, p)| (*t, format!("box {i}: {p}")))
                })
                .collect(),
            Controller::Observed(o) => o
                .observe
                .log()
                .iter()
                .map(|(t, p)| (*t, format!("detection: {p}")))
                .chain(o.inner.log())
                .collect(),
        }
    }
}

/// The executor of a TAMP `solution` planned in `domain`, for the table cell `cell` of the
/// same problem (`TampProblem::scenario`).
pub fn tamp_controller(
    domain: &plan::tamp::Domain,
    solution: &[plan::tamp::SolvedAction],
    cell: &Cell,
) -> Result<Controller, String> {
    let period = robots::robot_spec(cell.model()).period;
    let executor = control::ExecuteTampPlan::new(domain, solution, period, DepalSpeeds::default())?;
    Ok(Controller::Tamp(Box::new(executor)))
}

/// The controller of a scenario: the peg probe where there is a peg, else the depalletization
/// of the rack. Returns the controller and the first box it goes for.
pub fn controller_for(cell: &Cell) -> Result<(Controller, String), String> {
    if cell.scenario().pegs.is_empty() {
        return depal_controller(cell, &physical_depal_options());
    }
    let (p, name) = probe_controller(cell, ProbeFace::LongSide)?;
    Ok((observed(cell, Controller::Probe(p))?, name))
}

/// Share of the arm's joint speed (and its square, of the acceleration) of the move to the
/// observation pose: that of the probe's free transfers.
const OBSERVE_SPEED: f64 = 0.7;

/// `inner` with the Detection step before it where the cell grasps after detection (the DET
/// modes): the eye-in-hand camera looks down on the boxes `inner` picks from the nearest
/// observation pose that sees them all (`control::observation_pose`), or a fixed camera from
/// where it stands. Elsewhere `inner` itself.
pub fn observed(cell: &Cell, inner: Controller) -> Result<Controller, String> {
    if !cell.grasps_after_detection() {
        return Ok(inner);
    }
    let (intrinsics, flange_from_camera) = cell
        .camera()
        .ok_or("the DET modes grasp where the camera sees the box, and the cell has no camera")?;
    let boxes: Vec<(Isometry3<f64>, Vector3<f64>)> = match &inner {
        Controller::Probe(r) => vec![(r.config().base_from_box, r.config().box_size)],
        Controller::Cycle(routines, _, _) => routines
            .iter()
            .map(|r| (r.config().base_from_box, r.config().box_size))
            .collect(),
        _ => return Err("only the probe and the palletization cycle look before they pick".into()),
    };
    let viewpoint = match flange_from_camera {
        Some(flange_from_camera) => control::Viewpoint::EyeInHand {
            base_from_flange: control::observation_pose(
                cell.model(),
                &cell.scenario().robot.home(),
                &flange_from_camera,
                &intrinsics,
                &boxes,
            )
            .ok_or("no reachable observation pose sees all the boxes to pick")?,
            flange_from_camera,
        },
        None => control::Viewpoint::Fixed,
    };
    let footprint = boxes
        .first()
        .map(|(_, size)| [size.x.max(size.y), size.x.min(size.y)]);
    let observe = control::ObserveBoxes::new(
        cell.model(),
        transfer_planner(cell),
        robots::robot_spec(cell.model()).period,
        OBSERVE_SPEED,
        viewpoint,
        control::DetectOptions {
            footprint,
            ..Default::default()
        },
        0,
    )?;
    Ok(Controller::Observed(Box::new(Observed {
        observe,
        inner,
        observing: true,
    })))
}

/// How far past the load's front a box is pulled out before it is carried off, in physics (m):
/// a box held by its front face sags up to 5 deg on the cup and the transport may tilt it by
/// its 5 deg tolerance, which lowers the far end of a 0.24 m deep box by ~4 cm; the study's
/// 2 cm left it to meet its neighbours (docs/results/chapter1-physics.md).
pub const PULL_OUT_CLEARANCE: f64 = 0.10;

/// Padding of the held box in the transport's collision checks, in physics (m): the planner's
/// 2 mm margin is sized for the gripper's way into 5 mm gaps between boxes, and a box carried
/// at speed on a compliant cup, a few millimetres off its plan, scraped the mobile base's deck
/// and peeled (docs/results/chapter1-physics.md).
pub const TRANSPORT_PADDING: f64 = 0.005;

/// Height above the deposit spot at which the planned transport ends, in physics (m; from there
/// the controller lowers the box until it rests, `control::GuardedLower`): the study's 1 cm
/// plus the sag of a box held by its face, whose far end the cup's 5 deg bend stop lowers by
/// 0.24 m x sin 5 deg = 2.1 cm; at 1 cm such boxes met the deck on the way in and peeled
/// (docs/results/chapter1-physics.md).
pub const DEPOSIT_CLEARANCE: f64 = 0.035;

/// How far a box held by a side face hangs on the rack cells' vacuum block (rad): the bend
/// stop of its grasp joint in the twin (`sim::suction::GraspStiffness`), which a 2 kg box held
/// 0.12 m off its centre already reaches (2.4 N m on 25 N m/rad).
pub fn vacuum_block_sag() -> f64 {
    let block = robots::EndEffector::new(world::GripperId::VacuumBlock, None);
    sim::suction::GraspStiffness::for_gripper(&block).bend_stop
}

/// The planner settings a depalletization in physics runs with: the study's, and what a
/// suction gripper needs of the plan (docs/results/chapter1-physics.md):
/// - a box that carries another is not picked before the boxes on it
///   (`DepalOptions::respect_support`: pulled out from under them, it drags them along);
/// - a box held by its front face or a side face is pulled out [`PULL_OUT_CLEARANCE`] past the
///   load's front and then lifted, never lifted where it stands (`FaceRetreat::OutThenLift`:
///   lifted, it pivots on its support and jams against the box beyond);
/// - the transport is planned with the box at its true size plus [`TRANSPORT_PADDING`], hanging
///   [`vacuum_block_sag`] on its cup, and ending [`DEPOSIT_CLEARANCE`] above the deposit.
pub fn physical_depal_options() -> plan::depal::DepalOptions {
    plan::depal::DepalOptions {
        respect_support: true,
        pull_out_clearance: PULL_OUT_CLEARANCE,
        face_retreat: plan::depal::FaceRetreat::OutThenLift,
        transport_box: Some(plan::depal::TransportBox {
            padding: TRANSPORT_PADDING,
            sag: vacuum_block_sag(),
        }),
        deposit_clearance: DEPOSIT_CLEARANCE,
        ..Default::default()
    }
}

/// Speed scale of the rack episode's moves with nothing held: the 70 % the palletization
/// cycle's empty transfers use (`control::PickAndProbe`). At 100 % a UR10 served over RTDE at
/// 125 Hz left the benchmark cell's 10th pick 0.0203 rad off its trajectory, past the
/// follower's 0.02 rad limit (twice, 2026-12-24); in-process it held.
pub const RACK_FREE_SPEED: f64 = 0.7;

/// The rack depalletization of a rack scenario with planner settings `opts` (e.g. a box limit):
/// the base parked [`world::cell::PARKING_BACKOFF`] behind its placement, the plans of
/// `plan::depal` executed by `control::Depalletize`. Returns the controller and the first box
/// the pipeline goes for.
pub fn depal_controller(
    cell: &Cell,
    opts: &plan::depal::DepalOptions,
) -> Result<(Controller, String), String> {
    let world::CellConfig::Rack(rack) = &cell.scenario().cell else {
        return Err("the scenario has no peg and no rack: nothing for an episode to do".into());
    };
    let depal =
        plan::depal::DepalCell::for_scenario(cell.scenario(), opts).map_err(|e| e.to_string())?;
    let first = depal
        .first_target()
        .map(|i| depal.scene.boxes[i].name.clone())
        .ok_or("the rack has no boxes")?;
    let period = robots::robot_spec(cell.model()).period;
    let controller = Depalletize::new(
        depal,
        rack.world_from_parking(),
        period,
        DepalSpeeds {
            free: RACK_FREE_SPEED,
            ..DepalSpeeds::default()
        },
    )?;
    Ok((Controller::Depal(Box::new(controller)), first))
}

/// The peg probe on the first box of the first loaded pallet, pushing `face` onto the peg;
/// tau_max 1 N m for boxes under 1 kg, else 3 N m (thesis §4.3.1).
pub fn probe_controller(cell: &Cell, face: ProbeFace) -> Result<(PickAndProbe, String), String> {
    let scenario = cell.scenario();
    let peg = scenario
        .pegs
        .first()
        .ok_or("the scenario has no peg: the default episode picks a box and probes a peg")?;
    let target = cell
        .scene()
        .boxes
        .first()
        .ok_or("the scenario has no boxes to pick")?
        .clone();
    let world_from_base = cell.world_from_base();
    let base_from_world = world_from_base.inverse();
    let detected = cell
        .prior_box_pose(&target.name)
        .ok_or("the target box vanished")?;
    let peg_world = peg.pose.isometry();
    let peg_bottom = base_from_world * nalgebra::Point3::from(peg_world.translation.vector);
    let peg_xy = Vector2::new(peg_bottom.x, peg_bottom.y);
    // The box hangs from its top face, so a push tilts it about the cups and its face leans onto
    // the highest point of contact: the peg's top rim, half a box height below the cup plane
    // (physics-model.md §1.4).
    let contact_z = peg_bottom.z + peg.height;
    // A long side goes onto the peg from the robot's side; a short side from beyond the peg
    // (towards the robot), since the box's length along the push would reach the upper arm.
    let approach = match face {
        ProbeFace::LongSide => peg_xy,
        ProbeFace::ShortSide => -peg_xy,
    };
    let tau_max = if target.mass < 1.0 { 1.0 } else { 3.0 };
    let mut config = ProbeConfig::new(
        &target.name,
        base_from_world * detected,
        Vector3::new(target.size.x, target.size.y, target.size.z),
        cell.gripper().flange_from_tcp,
        peg_xy,
        peg.radius,
        contact_z,
        approach,
        tau_max,
    );
    config.face = face;
    Ok((
        probe_routine(cell, config, &transfer_planner(cell))?,
        target.name.clone(),
    ))
}

/// The contact-plan probe (thesis §4.3.2): pick the first box, then touch the peg with the
/// reference points `points` (1..=12, `control::contacts`) in the planned order, from beyond the
/// peg towards the robot so the box has room to turn.
pub fn estimation_controller(
    cell: &Cell,
    points: &[usize],
) -> Result<(PickAndProbe, String), String> {
    let (probe, target) = probe_controller(cell, ProbeFace::ShortSide)?;
    let size = probe.config().box_size;
    let refs = control::contacts::reference_points(size.x, size.y);
    let plan = control::contacts::plan_actions(
        points,
        size.x,
        size.y,
        &control::contacts::ActionCosts::default(),
    );
    let normals = [Vector2::x(), Vector2::y(), -Vector2::x(), -Vector2::y()];
    let targets: Vec<control::ContactTarget> = plan
        .actions
        .iter()
        .filter_map(|a| match a {
            control::contacts::Action::Collide { point } => refs.get(point - 1),
            _ => None,
        })
        .map(|r| control::ContactTarget {
            point: Vector2::new(r.position[0], r.position[1]),
            normal: normals[r.side],
        })
        .collect();
    if targets.is_empty() {
        return Err("the contact plan has no points".into());
    }
    let mut config = probe.config().clone();
    config.targets = targets;
    // Push across the line from the robot to the peg: backing off to turn the box then keeps
    // it at the same distance from the base, clear of the upper arm and of the cart's edge.
    let p = config.peg_xy;
    config.approach = Vector2::new(p.y, -p.x).normalize() * APPROACH_SIDE;
    // The push starts 10 mm short of where the peg is expected (2.5 mm of it to reach the push
    // speed): what is still unknown of the box's side is added per push (the routine's push
    // margin), so the gap itself needs to cover only the ramp and the estimate's residual.
    config.start_gap = 0.01;
    // A displaced box can meet the peg up to its offset earlier or later than planned.
    config.max_travel = config.start_gap + 0.12;
    config.lowering_margin = 0.06;
    let planner = probe.planner().clone();
    Ok((probe_routine(cell, config, &planner)?, target))
}

/// The transfer planner of a cart cell: its scene as laid out, seeded with the scenario's seed.
pub fn transfer_planner(cell: &Cell) -> control::TransferPlanner {
    control::TransferPlanner::new(
        cell.model(),
        cell.gripper(),
        cell.scene(),
        cell.scenario().robot.home(),
        cell.scenario().seed,
    )
}

/// A probe routine for `config` in `cell`, its transfers planned by a copy of `planner`.
fn probe_routine(
    cell: &Cell,
    config: ProbeConfig,
    planner: &control::TransferPlanner,
) -> Result<PickAndProbe, String> {
    let period = robots::robot_spec(cell.model()).period;
    PickAndProbe::new(cell.model().clone(), config, planner.clone(), period)
}

/// Each box of a cycle with its target pose (world).
pub type CycleTargets = Vec<(String, Isometry3<f64>)>;

/// The palletization cycle of the ch. 4 cell: every box of the first loaded pallet is picked,
/// touched on the peg at `points`, and put on the pallet named `destination` where it stood on
/// its source pallet, the grasp corrected by the estimate (outline shrunk by `shrink`). Returns
/// the controller and each box's target pose (world).
pub fn palletize_controller(
    cell: &Cell,
    points: &[usize],
    shrink: [f64; 2],
) -> Result<(Controller, CycleTargets), String> {
    let scenario = cell.scenario();
    let source = scenario
        .pallets
        .iter()
        .find(|p| p.load.is_some() || !p.boxes.is_empty())
        .ok_or("no loaded pallet")?;
    let destination = scenario
        .pallets
        .iter()
        .find(|p| p.name == "destination")
        .ok_or("the cycle needs a pallet named `destination`")?;
    let world_from_source = source.pose.isometry();
    let world_from_destination = destination.pose.isometry();
    let base_from_world = cell.world_from_base().inverse();
    let (template, _) = estimation_controller(cell, points)?;
    let mut routines = Vec::new();
    let mut targets = Vec::new();
    for b in cell
        .scene()
        .boxes
        .iter()
        .filter(|b| b.pallet == source.name)
    {
        let detected = cell.prior_box_pose(&b.name).ok_or("a box vanished")?;
        let world_target = world_from_destination * world_from_source.inverse() * b.world_from_box;
        let mut config = template.config().clone();
        config.name = b.name.clone();
        config.base_from_box = base_from_world * detected;
        config.place = Some(base_from_world * world_target);
        config.shrink = shrink;
        routines.push(probe_routine(cell, config, template.planner())?);
        targets.push((b.name.clone(), world_target));
    }
    if routines.is_empty() {
        return Err("the source pallet has no boxes".into());
    }
    let cycle = observed(cell, Controller::Cycle(routines, 0, Vec::new()))?;
    Ok((cycle, targets))
}

/// Which way round the contact-plan probe pushes (+1 or -1, see `estimation_controller`).
const APPROACH_SIDE: f64 = 1.0;

/// `routine.update(obs)` for a robot on a real-time link: while the controller thinks longer
/// than a control period (a motion plan takes tens of milliseconds, and the UR program's
/// watchdog stops the arm after 100 ms without a command), the arm is held still with a stop
/// command every period. Controllers plan only with the arm at rest, so holding does not change
/// what they planned from; the step returned was computed from `obs`, stale by the time it is
/// sent, so a controller that plans returns a stop for that period and starts the planned
/// motion on the next observation (`control::Depalletize` does). Returns the step and the
/// latest observation.
fn update_keeping_link<R: EpisodeRobot>(
    robot: &mut R,
    routine: &mut Controller,
    obs: &Observation,
) -> Result<(Step, Observation), String> {
    let period = std::time::Duration::from_nanos(robot.spec().period_ns());
    let mut latest = obs.clone();
    let step = std::thread::scope(|scope| {
        let thinking = scope.spawn(|| routine.update(obs));
        let started = Instant::now();
        let mut held = 0u32;
        while !thinking.is_finished() {
            if started.elapsed() < period * (held + 1) {
                std::thread::sleep(std::time::Duration::from_micros(100));
                continue;
            }
            held += 1;
            latest = robot
                .step(&Command::stop(obs.digital_outputs))
                .map_err(|e| e.to_string())?;
        }
        thinking
            .join()
            .map_err(|_| "the controller panicked".to_string())
    })?;
    Ok((step, latest))
}

/// Ground truth of a rack depalletization on the twin, gathered tick by tick: boxes taken off
/// the deposit spot, and contacts of the arm that the plan did not ask for.
#[derive(Debug, Default)]
struct DepalTruth {
    /// Box poses at the start, by scene index.
    initial: Vec<(String, Isometry3<f64>)>,
    delivered: Vec<String>,
    /// Arm-part / object pairs in contact at the last tick.
    touching: std::collections::HashSet<(String, String)>,
    unplanned_contacts: usize,
    /// The first few unplanned contacts, for the report's failure line.
    first_contacts: Vec<String>,
}

impl DepalTruth {
    fn new(twin: &Twin) -> DepalTruth {
        DepalTruth {
            initial: twin
                .boxes()
                .into_iter()
                .map(|b| (b.name, b.world_from_box))
                .collect(),
            ..DepalTruth::default()
        }
    }

    fn tick(&mut self, twin: &mut Twin, current: Option<&str>, time: f64) {
        self.delivered.extend(twin.take_delivered());
        let now: std::collections::HashSet<(String, String)> = twin
            .arm_contacts()
            .into_iter()
            // The gripper on the box it is handling is the plan's own contact.
            .filter(|(part, other)| {
                !(part.starts_with("gripper/") && Some(other.as_str()) == current)
            })
            .collect();
        for pair in now.difference(&self.touching) {
            self.unplanned_contacts += 1;
            if self.first_contacts.len() < 5 {
                self.first_contacts
                    .push(format!("{:.2} s: {} touched {}", time, pair.0, pair.1));
            }
        }
        self.touching = now;
    }
}

/// The report's box outcomes of a depalletization: the controller's attempts, judged against
/// the twin's ground truth when there is one.
fn depal_outcomes(
    controller: &Depalletize,
    truth: Option<(&DepalTruth, &Twin)>,
) -> (Vec<BoxOutcome>, [Option<usize>; 3]) {
    let attempts = controller.attempts();
    let scene = &controller.cell().scene;
    let mut out = Vec::new();
    let (mut delivered, mut dropped, mut knocked) = (0, 0, 0);
    for b in &scene.boxes {
        let attempt = attempts.iter().rev().find(|a| a.name == b.name);
        let outcome = match (truth, attempt) {
            (Some((t, _)), _) if t.delivered.contains(&b.name) => {
                delivered += 1;
                "delivered".to_string()
            }
            (Some((t, twin)), attempt) => {
                let moved = match (
                    twin.box_pose(&b.name),
                    t.initial.iter().find(|(n, _)| *n == b.name),
                ) {
                    (Some(now), Some((_, then))) => {
                        let d = then.inverse() * now;
                        d.translation.vector.norm() > 0.01 || d.rotation.angle() > 2f64.to_radians()
                    }
                    _ => false,
                };
                match attempt {
                    Some(a) if a.outcome == AttemptOutcome::SealNotFormed && !moved => {
                        "seal_not_formed".to_string()
                    }
                    Some(_) => {
                        dropped += 1;
                        "dropped".to_string()
                    }
                    None if moved => {
                        knocked += 1;
                        "knocked".to_string()
                    }
                    None => "not_extracted".to_string(),
                }
            }
            (None, Some(a)) => a.outcome.as_str().to_string(),
            (None, None) => "not_extracted".to_string(),
        };
        out.push(BoxOutcome {
            name: b.name.clone(),
            outcome,
            side: attempt.map(|a| a.side.clone()),
            planning_time_s: attempt.map(|a| a.planning_time_s),
            sim_time_s: attempt.and_then(|a| a.finished_s.map(|f| f - a.started_s)),
        });
    }
    let counts = match truth {
        Some(_) => [Some(delivered), Some(dropped), Some(knocked)],
        None => [None, None, None],
    };
    (out, counts)
}

/// Run `routine` on `robot` in `cell` for at most `max_time` simulated seconds.
pub fn run<R: EpisodeRobot>(
    robot: &mut R,
    cell: &Cell,
    routine: &mut Controller,
    target: &str,
    max_time: f64,
    mut observer: Option<&mut dyn Observer>,
) -> Result<EpisodeReport, String> {
    if let (Some(o), Some(twin)) = (observer.as_deref_mut(), robot.twin()) {
        o.start(twin)?;
    }
    let started = Instant::now();
    let mut obs = robot.observe();
    let mut ticks = 0u64;
    let mut grasp_offset_true = None;
    let mut truth = match (&*routine, robot.twin()) {
        (Controller::Depal(_), Some(twin)) => Some(DepalTruth::new(twin)),
        _ => None,
    };
    let mut driving = false;
    let (outcome, failure) = loop {
        if obs.time() >= max_time {
            break (
                Outcome::TimedOut,
                Some(format!("not done after {max_time} s of simulated time")),
            );
        }
        let moving = match driving {
            true => match robot.base_moving() {
                Ok(m) => m,
                Err(e) => break (Outcome::Failed, Some(e)),
            },
            false => false,
        };
        let command = if moving {
            // The arm holds still while the base drives.
            Command::stop(obs.digital_outputs)
        } else {
            driving = false;
            let step = if robot.twin().is_some() {
                // In lockstep: the twin waits for the controller, however long it thinks.
                routine.update(&obs)
            } else {
                match update_keeping_link(robot, routine, &obs) {
                    Ok((step, latest)) => {
                        obs = latest;
                        step
                    }
                    Err(e) => break (Outcome::Failed, Some(e)),
                }
            };
            match step {
                Step::Command(c) => c,
                Step::ZeroFtSensor => {
                    robot.zero_ft_sensor().map_err(|e| e.to_string())?;
                    continue;
                }
                Step::Capture => {
                    let frame = match robot.capture_depth() {
                        Ok(f) => f,
                        Err(e) => break (Outcome::Failed, Some(e)),
                    };
                    if let Err(e) = routine.take_frame(&frame) {
                        break (Outcome::Failed, Some(e));
                    }
                    if let (Some(o), Controller::Observed(d)) = (observer.as_deref_mut(), &*routine)
                        && let Some(base_from_camera) = d.observe().base_from_camera()
                    {
                        let world_from_camera = cell.world_from_base() * base_from_camera;
                        o.depth_frame(&frame, &world_from_camera, d.observe().detections())?;
                    }
                    continue;
                }
                Step::DriveBase(goal) => {
                    if let Err(why) = robot.drive_base_to(goal) {
                        break (Outcome::Failed, Some(why));
                    }
                    driving = true;
                    continue;
                }
                Step::Done => break (Outcome::Completed, None),
                Step::Failed(why) => break (Outcome::Failed, Some(why)),
            }
        };
        obs = match robot.step(&command) {
            Ok(o) => o,
            Err(e) => break (Outcome::Failed, Some(e.to_string())),
        };
        ticks += 1;
        if let (Controller::Depal(d), Some(t), Some(twin)) =
            (&*routine, truth.as_mut(), robot.twin_mut())
        {
            t.tick(twin, d.current_box(), obs.time());
        }
        if let Some(o) = observer.as_deref_mut() {
            for p in routine.take_plans() {
                o.plan(&p)?;
            }
        }
        if obs.safety_mode == robots::SafetyMode::ProtectiveStop {
            // Hold still for the record, then stop: the controller cannot clear it.
            let _ = robot.step(&Command::stop(obs.digital_outputs));
            break (Outcome::Failed, Some("protective stop".into()));
        }
        // The offset is defined for top grasps (the probe episode); rack picks grasp a side.
        if grasp_offset_true.is_none()
            && routine.probe().is_some()
            && obs.input(robots::io::DI_PART_PRESENT)
        {
            grasp_offset_true = robot
                .twin()
                .and_then(|t| t.true_grasp_offset())
                .map(|(x, y, t)| [x, y, t]);
        }
        if let Some(o) = observer.as_deref_mut() {
            match robot.twin() {
                Some(twin) => o.tick(twin, &obs, ticks)?,
                None => o.tick_remote(&obs, ticks),
            }
        }
    };
    let wall = started.elapsed().as_secs_f64();
    let twin = robot.twin();
    let sim_time = obs.time();
    let report = EpisodeReport {
        outcome,
        failure,
        scenario: cell.scenario().name.clone(),
        seed: cell.scenario().seed,
        controller: routine.name().into(),
        probe_push: routine.probe_push().map(|p| p.as_str().to_string()),
        sim_time_s: sim_time,
        wall_time_s: wall,
        real_time_factor: if wall > 0.0 { sim_time / wall } else { 0.0 },
        ticks,
        physics_steps: twin.map_or(0, |t| t.physics_steps()),
        events: twin.map(|t| t.events().to_vec()).unwrap_or_default(),
        max_penetration_m: twin.map_or(0.0, |t| t.max_penetration()),
        max_penetration_between: twin.and_then(|t| t.deepest_contact().cloned()),
        live_boxes_mean: twin.and_then(|t| t.live_boxes_mean()),
        grasp_offset_planned: twin
            .and_then(|t| t.planned_grasp_offset(target))
            .map(|(x, y, t)| [x, y, t]),
        grasp_offset_true,
        probe: routine.probe().and_then(|r| r.result().cloned()),
        estimation: None,
        boxes_total: None,
        boxes_delivered: None,
        boxes_dropped: None,
        boxes_knocked: None,
        unplanned_contacts: truth.as_ref().map(|t| t.unplanned_contacts),
        boxes: Vec::new(),
        placements: Vec::new(),
        ground_truth: twin.is_some(),
        phases: routine.log(),
        cycle_timing: cycle_timing(routine),
        goal_satisfied: None,
        goals: Vec::new(),
        tamp: None,
        actions: match routine {
            Controller::Tamp(r) => {
                let done = r.actions_done();
                r.actions()
                    .iter()
                    .enumerate()
                    .map(|(i, a)| ActionOutcome {
                        name: a.name.clone(),
                        executed: i < done,
                    })
                    .collect()
            }
            _ => Vec::new(),
        },
    };
    let mut report = report;
    if let Controller::Depal(d) = routine {
        let (boxes, [delivered, dropped, knocked]) = depal_outcomes(d, truth.as_ref().zip(twin));
        report.boxes_total = Some(boxes.len());
        report.boxes_delivered = delivered;
        report.boxes_dropped = dropped;
        report.boxes_knocked = knocked;
        report.boxes = boxes;
        if let (Some(t), Some(f)) = (&truth, report.failure.as_mut())
            && !t.first_contacts.is_empty()
        {
            f.push_str(&format!(
                " (first unplanned contacts: {})",
                t.first_contacts.join("; ")
            ));
        }
    }
    if let (Some(o), Some(twin)) = (observer, twin) {
        o.finish(twin, &report)?;
    }
    Ok(report)
}
