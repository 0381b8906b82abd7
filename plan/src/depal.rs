//! The depalletization pipeline of thesis §1.3.2, one (cobot, mount, policy, pallet, h, d) run:
//!
//! 1. pick the available box closest to the end effector in the initial configuration;
//! 2. place the mobile base by the policy (CP-fixed: centred on the pallet; CP-centered: the
//!    initial end effector over the target box; CP-shifted: 0.6 m to the left);
//! 3. try a top grasp, then 4. front, left and right grasps: for each, a grasp configuration
//!    with the gripper against the face, a straight approach along the face normal from a
//!    pre-grasp 5 cm out, a straight retreat that pulls the held box clear of its neighbours
//!    (up, or out of the rack; top grasps may lift 2 cm and then pull out), RRT-Connect from
//!    the initial configuration to the pre-grasp, and orientation-constrained RRT-Connect (box
//!    level within the tolerance) from the retreat to a deposit configuration on the right side
//!    of the mobile base;
//! 5. on success the box leaves the scene and the set of available boxes is reset; on failure the
//!    box leaves the available set until the next success.
//!
//! Budgets are iteration counts, never wall-clock: the same spec gives the same result on any
//! machine and thread count. Planning time is measured and reported, not used.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use robots::{EndEffector, IkOptions, Joints, RobotModel, joint_distance};
use world::{
    BasePolicy, CellConfig, GripperId, MobileMount, RackSize, RobotModelId, Scenario, Scene,
    SceneBox,
};

use crate::cartesian::{LineConfig, check_line, line_states};
use crate::collision::{CollisionModel, HeldBox, SelfCollisionPairs};
use crate::constraint::UprightConstraint;
use crate::error::PlanError;
use crate::rrt::{EdgeValidation, JointPath, RoadTree, RrtConfig, RrtConnect};

/// Candidate TCP positions of the initial configuration, from the robot base in world axes (m):
/// ahead (towards the rack) and up, then behind, tried in order.
const READY_OFFSETS: [[f64; 3]; 8] = [
    [0.35, 0.0, 0.45],
    [0.2, 0.0, 0.55],
    [0.0, 0.0, 0.65],
    [0.4, 0.0, 0.2],
    [0.5, 0.0, 0.0],
    // Behind the base, over the mobile base: vertical mounts stand at its front edge, so
    // anything ahead of them is already in the rack.
    [-0.2, 0.0, 0.45],
    [-0.35, 0.0, 0.3],
    [-0.3, 0.0, 0.6],
];

/// One run of the study: a cell and a base placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepalSpec {
    /// The cobot.
    pub robot: RobotModelId,
    /// Its mount on the mobile base.
    pub mount: MobileMount,
    /// Lateral placement policy.
    pub policy: BasePolicy,
    /// Pallet (rack) size.
    pub pallet: RackSize,
    /// Height of the mobile base's top surface (m).
    pub h: f64,
    /// Distance of the mobile base to the pallet (m).
    pub d: f64,
}

impl DepalSpec {
    /// The planning benchmark cell (issue 20): UR10, HC mount, CP-centered, medium pallet
    /// (112 boxes), h 0.5 m, d 0.3 m.
    pub const BENCHMARK_CELL: DepalSpec = DepalSpec {
        robot: RobotModelId::Ur10,
        mount: MobileMount::Hc,
        policy: BasePolicy::CpCentered,
        pallet: RackSize::Medium,
        h: 0.5,
        d: 0.3,
    };

    /// A stable label, e.g. `ur10/HC/cp-fixed/medium/h0.50/d0.30`.
    pub fn label(&self) -> String {
        format!(
            "{}/{}/{}/{}/h{:.2}/d{:.2}",
            self.robot.as_str(),
            self.mount.as_str(),
            self.policy.as_str(),
            self.pallet.as_str(),
            self.h,
            self.d
        )
    }

    /// The run's seed: FNV-1a of the label, so it depends on the run alone, not on the order or
    /// the thread that runs it.
    pub fn seed(&self) -> u64 {
        self.label().bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    }

    /// The rack-cell scenario of this run (vacuum block gripper, the thesis' load).
    pub fn scenario(&self) -> Result<Scenario, world::ScenarioError> {
        let src = format!(
            "name = \"depal\"\nseed = {seed}\nbackend = \"sim\"\n\n[robot]\nmodel = \"{robot}\"\n\n\
             [gripper]\nmodel = \"vacuum-block\"\n\n[cell.rack]\npallet = \"{pallet}\"\n\
             mount = \"{mount}\"\npolicy = \"{policy}\"\nh = {h}\nd = {d}\n",
            seed = self.seed(),
            robot = self.robot.as_str(),
            pallet = self.pallet.as_str(),
            mount = self.mount.as_str(),
            policy = self.policy.as_str(),
            h = self.h,
            d = self.d,
        );
        Scenario::from_toml_str(&src, std::path::Path::new(&self.label()))
    }
}

/// Planner settings of the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct DepalOptions {
    /// Collision margin of the robot and gripper (m). Below the 5 mm gap between boxes.
    pub margin: f64,
    /// Largest tilt of a held box (rad).
    pub tilt_tolerance: f64,
    /// Distance of the pre-grasp from the face (m).
    pub standoff: f64,
    /// RRT-Connect iteration budget to the pre-grasp.
    pub pick_iterations: usize,
    /// Constrained RRT-Connect iteration budget to the deposit. Three times the pick's: failed
    /// transports were budget limits (they succeeded with more), and a failed box is retried
    /// after every success, so a short budget cost more than it saved (BENCHMARKS.md: HC20DT
    /// h 0.5 d 0.9 medium 98 -> 108 boxes and 68 -> 20 s at 1500 -> 4500).
    pub transport_iterations: usize,
    /// Joint-space edge resolution (rad).
    pub edge_resolution: f64,
    /// Grasp configurations (IK solutions) tried with full planning per side.
    pub candidates_per_side: usize,
    /// Random shortcut attempts on each RRT-Connect path. Successful shortcuts re-check a long
    /// edge and dominate the planning cost: 25 instead of the planner's 100 cut the checks per
    /// box by 45 % for 4.5 % more motion time (BENCHMARKS.md).
    pub shortcut_attempts: usize,
    /// A grasp candidate whose pick or transport search has failed this many times is not
    /// tried again in the run, even after boxes it touched have left. The pipeline (§1.3.2)
    /// retries a failed box after every success; a seeded search in unchanged obstacles would
    /// fail again (the failure memo skips it), but an RRT touches so many boxes that nearly
    /// every success re-opened it, and such retries were up to 90 % of a partial run's time
    /// for no extra box on the sample runs (BENCHMARKS.md).
    pub max_search_failures: usize,
    /// Stop after this many extracted boxes (None: the whole pallet).
    pub max_boxes: Option<usize>,
    /// The configuration the ready pose's IK solution is chosen nearest to (rad); None: the
    /// model's home. The grasp candidates follow the ready pose's IK branch, and the nearest
    /// to the home is not always the branch a mount works best in (docs/results/chapter1.md,
    /// "The ready pose"): this names one, as a MoveIt setup names its ready state.
    pub ready_near: Option<Joints>,
    /// A box that carries another (a remaining box rests on its top face) is not available
    /// until the boxes on it are gone. The thesis' pipeline (§1.3.2) has no such rule: its
    /// boxes are static obstacles, so a box can be pulled out from under the one above it,
    /// which in physics drags that box along (docs/results/chapter1-physics.md). Off by
    /// default: the study follows the thesis.
    pub respect_support: bool,
    /// How far past the load's front a pull-out retreat takes the box (m). The study's 2 cm
    /// leave a box sagging on its cup a few millimetres from its neighbours when the transport
    /// starts (docs/results/chapter1-physics.md).
    pub pull_out_clearance: f64,
    /// How a box held by a vertical face (front or side) leaves its row.
    pub face_retreat: FaceRetreat,
    /// The held box the transport is checked with. The retreat starts with the box touching
    /// its support, so it is checked with the box shrunk by the margin plus 1 mm; None (the
    /// study's setting, as its committed results were made) keeps that shrunk box for the
    /// transport too, which lets a box pass 1 mm into the top of a lower box or the mobile
    /// base. In physics such boxes scraped and peeled off their cup
    /// (docs/results/chapter1-physics.md).
    pub transport_box: Option<TransportBox>,
    /// Height of the held box's bottom above the deposit surface where it is released (m).
    pub deposit_clearance: f64,
    /// How the planners check edges (the plans are the same either way; see
    /// [`EdgeValidation`]).
    pub edge_validation: EdgeValidation,
    /// Where on a box's top face the gripper may go. The thesis places the end effector
    /// "against the top surface of the box" (§1.3.2) and does not say where on it.
    pub top_grasp: TopGrasp,
    /// Where on the mobile base a box is put down, when the scenario does not say. The thesis
    /// has "a deposit configuration on the right side of the mobile base" (§1.3.2) only.
    pub deposit: DepositRule,
    /// How the robot's links are shaped for collision checking. The thesis planned with
    /// MoveIt + FCL on the vendors' meshes; the study's setting (its committed results) is
    /// the URDFs' capsules, which stand a few centimetres proud of the meshes.
    pub geometry: robots::LinkGeometry,
    /// The link geometry the ready pose is chosen in (None: `geometry`). The ready pose is the
    /// first TCP offset with a collision-free IK solution, so a tighter geometry can move it
    /// to another IK branch, and every grasp candidate with it; this keeps it where another
    /// geometry puts it, so that a geometry experiment changes only the checks.
    pub ready_geometry: Option<robots::LinkGeometry>,
}

/// Where the deposit spot on the mobile base's top face is, when the scenario leaves it open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepositRule {
    /// The cell's default spot for every robot and mount, `world::cell::DEFAULT_DEPOSIT_XY`
    /// (the study's setting, as its committed results were made).
    #[default]
    Fixed,
    /// Per robot and mount: the default spot if a box held by each of its four faces has a
    /// level, collision-free configuration there; otherwise the spot on the base's right half
    /// (a 5 cm grid, the box's footprint inside that half) where the most faces have one,
    /// nearest the default among equals. See [`DepalCell::reachable_deposit`].
    Reachable,
}

/// Where on a box's top face the gripper is placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TopGrasp {
    /// At the face's centre (the study's setting, as its committed results were made).
    #[default]
    Centre,
    /// The centre's candidates first, then those of a point as near the face's front edge
    /// (towards the load's front, world -x) as keeps the vacuum block's 0.1 m footprint on the
    /// face, within the candidates tried per side.
    CentreThenFront,
}

/// The held box as the transport checks it: as a compliant cup carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransportBox {
    /// Growth of the box's true size on every side (m).
    pub padding: f64,
    /// Angle by which a box held by a side face hangs on its cup (rad): the box turned this far
    /// about the grasp point, far end down, as the cup holds it under its weight.
    pub sag: f64,
}

/// The retreats tried for a box held by a vertical face (its front, or a side), in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FaceRetreat {
    /// Front face: pull it out; where that is blocked, lift it straight up. Side face: lift it
    /// straight up; where that is blocked, pull it out (the thesis' pipeline: any straight
    /// retreat).
    #[default]
    OutThenUp,
    /// Front face: lift it 2 cm off its support, then pull it out; where that is blocked,
    /// pull it out. Never straight up. Side face: as `OutThenUp`. In physics a box pulled out
    /// over a lower box drags that one out of the rack by friction, and a box lifted straight up while it hangs back on the compliant
    /// cup jams against its support and the box behind until the cup peels
    /// (docs/results/chapter1-physics.md).
    LiftThenOut,
    /// Front or side face: pull it out, then lift it 4 cm clear of what it slid on; never lift
    /// it straight up out of its row. A box held by a vertical face and lifted where it stands
    /// pivots about its far bottom edge on its support, and where a box stands beyond it that
    /// edge jams against it until the cup peels (docs/results/chapter1-physics.md: a front
    /// grasp against the box behind; rack-low's rack/51, held by its right face, against its
    /// neighbour in the row).
    OutThenLift,
    /// Front or side face: pull it out and up at once, 3 cm each, then out the rest of the way
    /// and up to 4 cm in all; where that is blocked, as `OutThenLift`. A box
    /// hanging on its cup rests its far bottom edge on what it stands on until its near end has
    /// risen by the sag (0.24 m x sin 5 deg = 2.1 cm), and pulled out flat it drags that edge
    /// over the box below for its whole depth, moving the column under it by friction
    /// (docs/results/chapter1-physics.md); the slant lifts the edge off within the first
    /// centimetres, and moving out as far as it rises keeps the box's far top edge from swinging
    /// back into the box behind.
    SlantOutThenLift,
}

impl Default for DepalOptions {
    fn default() -> Self {
        DepalOptions {
            margin: 0.002,
            tilt_tolerance: 5f64.to_radians(),
            standoff: 0.05,
            pick_iterations: 1500,
            transport_iterations: 4500,
            edge_resolution: 0.01,
            candidates_per_side: 3,
            shortcut_attempts: 25,
            max_search_failures: 3,
            max_boxes: None,
            ready_near: None,
            respect_support: false,
            pull_out_clearance: 0.02,
            face_retreat: FaceRetreat::OutThenUp,
            transport_box: None,
            deposit_clearance: 0.01,
            edge_validation: EdgeValidation::default(),
            top_grasp: TopGrasp::Centre,
            deposit: DepositRule::Fixed,
            geometry: robots::LinkGeometry::Capsules,
            ready_geometry: None,
        }
    }
}

/// Which face of the box the gripper holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GraspSide {
    /// The top face.
    Top,
    /// The face towards the aisle (-x).
    Front,
    /// The left face seen from the aisle (+y).
    Left,
    /// The right face (-y).
    Right,
}

impl GraspSide {
    /// In the thesis' order of priority.
    pub const ALL: [GraspSide; 4] = [
        GraspSide::Top,
        GraspSide::Front,
        GraspSide::Left,
        GraspSide::Right,
    ];

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            GraspSide::Top => "top",
            GraspSide::Front => "front",
            GraspSide::Left => "left",
            GraspSide::Right => "right",
        }
    }

    /// The face's outward normal in the world (rack cell frame).
    pub fn normal(self) -> Vector3<f64> {
        match self {
            GraspSide::Top => Vector3::z(),
            GraspSide::Front => -Vector3::x(),
            GraspSide::Left => Vector3::y(),
            GraspSide::Right => -Vector3::y(),
        }
    }
}

/// The motion of one extraction, segment by segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// The box.
    pub box_name: String,
    /// The grasped face.
    pub side: GraspSide,
    /// `world_from_robot_base` during this extraction.
    pub world_from_base: Isometry3<f64>,
    /// Initial configuration to pre-grasp (RRT-Connect).
    pub pick: JointPath,
    /// Pre-grasp to grasp, straight along the face normal.
    pub approach: JointPath,
    /// Grasp to clear of the neighbours, straight, box held.
    pub retreat: JointPath,
    /// To the deposit, box held level (constrained RRT-Connect).
    pub transport: JointPath,
    /// `flange_from_box` of the held box.
    pub flange_from_box: Isometry3<f64>,
}

impl Extraction {
    /// Every segment in execution order, with its name.
    pub fn segments(&self) -> [(&'static str, &JointPath); 4] {
        [
            ("pick", &self.pick),
            ("approach", &self.approach),
            ("retreat", &self.retreat),
            ("transport", &self.transport),
        ]
    }
}

/// The record of one extracted box.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxRecord {
    /// The box (`rack/27`).
    pub name: String,
    /// Layer (0 = bottom).
    pub layer: usize,
    /// The grasped face.
    pub side: GraspSide,
    /// Planning time of this box's successful attempt, grasp + unload (s).
    pub planning_time_s: f64,
    /// Collision checks of that attempt.
    pub collision_checks: usize,
    /// Duration of the motion, time-parameterized under the joint speed and acceleration
    /// limits, at rest between segments (s): a cycle-time estimate.
    pub motion_time_s: f64,
    /// The motion.
    pub extraction: Extraction,
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct DepalResult {
    /// The run.
    pub spec: DepalSpec,
    /// Boxes on the pallet.
    pub boxes_total: usize,
    /// Extracted boxes, in order.
    pub extracted: Vec<BoxRecord>,
    /// Failed box attempts (a box that fails leaves the available set until the next success).
    pub failed_attempts: usize,
    /// Wall time of the whole run (s).
    pub wall_time_s: f64,
    /// Collision checks of the whole run, failures included.
    pub collision_checks: usize,
    /// Why the run could not start, if it could not (no collision-free initial configuration).
    pub not_started: Option<String>,
    /// Failed grasp sides and candidates by stage, in `FailureStage::ALL` order.
    pub failures: [usize; 7],
    /// Wall time inside the pick and transport searches, by outcome: where a run's time goes.
    pub search_times: SearchTimes,
    /// What became of each box, in scene order.
    pub boxes: Vec<BoxFate>,
}

/// What became of one box in a run: where it stood and how its attempts went.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxFate {
    /// The box (`rack/27`).
    pub name: String,
    /// Layer (0 = bottom).
    pub layer: usize,
    /// Row: the rank of its centre's distance behind the load's front among the distinct
    /// centre positions (to the millimetre) of its layer's boxes, 0 at the front. Interlocked
    /// patterns (boxes turned in the inner rows) give more ranks than rows of boxes.
    pub row: usize,
    /// Column: the same rank along the rack (world y, lowest first).
    pub column: usize,
    /// Times it was the chosen target (`DepalCell::next_extraction`'s attempts on it).
    pub attempts: usize,
    /// Its failed grasp sides and candidates by stage, in `FailureStage::ALL` order.
    pub failures: [usize; 7],
    /// Its place in the extraction order and the grasped face, when it was extracted.
    pub extracted: Option<(usize, GraspSide)>,
}

/// Wall time (s) spent in the RRT-Connect searches of a run, by search and outcome. The rest
/// of a run's time is IK, straight moves, the deposit configurations and time parameterization.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SearchTimes {
    /// Pick searches (home road tree to the pre-grasp) that found a path.
    pub pick_ok_s: f64,
    /// Pick searches that ran out of budget.
    pub pick_failed_s: f64,
    /// Constrained transport searches that found a path.
    pub transport_ok_s: f64,
    /// Transport searches that ran out of budget.
    pub transport_failed_s: f64,
}

/// The two RRT-Connect searches of an extraction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// Home road tree to the pre-grasp.
    Pick,
    /// Constrained, from the lifted box to the deposit.
    Transport,
}

impl SearchTimes {
    /// Count `seconds` of a `search` that found a path (`ok`) or ran out of budget.
    pub fn add(&mut self, search: Search, ok: bool, seconds: f64) {
        let slot = match (search, ok) {
            (Search::Pick, true) => &mut self.pick_ok_s,
            (Search::Pick, false) => &mut self.pick_failed_s,
            (Search::Transport, true) => &mut self.transport_ok_s,
            (Search::Transport, false) => &mut self.transport_failed_s,
        };
        *slot += seconds;
    }
}

impl DepalResult {
    /// Extracted boxes grasped on `side`.
    pub fn count(&self, side: GraspSide) -> usize {
        self.extracted.iter().filter(|b| b.side == side).count()
    }

    /// Whether every box came off.
    pub fn complete(&self) -> bool {
        self.extracted.len() == self.boxes_total
    }
}

/// Where one depalletization stands, between the extractions [`DepalCell::next_extraction`]
/// plans: which boxes are gone, which are set aside until the next success, what the searches
/// can reuse, and the record so far.
#[derive(Debug)]
pub struct DepalState {
    removed: Vec<bool>,
    unavailable: Vec<bool>,
    memo: Memo,
    started: Instant,
    /// The record so far (wall time set by [`DepalState::finish`]).
    pub result: DepalResult,
}

impl DepalState {
    /// Put box `index` back where it was: its extraction was planned but the box never left
    /// (the gripper did not seal on it). It becomes unavailable until the next success, like
    /// a box whose planning failed. The road trees are dropped: their nodes were checked with
    /// its slot empty.
    pub fn restore(&mut self, index: usize) {
        if let Some(r) = self.removed.get_mut(index) {
            *r = false;
            self.unavailable[index] = true;
            self.memo.roads.clear();
        }
    }

    /// The record, its wall time counted from [`DepalCell::start`].
    pub fn finish(mut self) -> DepalResult {
        self.result.wall_time_s = self.started.elapsed().as_secs_f64();
        self.result
    }
}

/// Why a run could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum DepalError {
    /// The spec makes an invalid scenario (e.g. a vertical mount for a robot that has none).
    #[error("{0}")]
    Scenario(#[from] world::ScenarioError),
    /// The robot model failed to load.
    #[error("{0}")]
    Robot(#[from] robots::RobotsError),
    /// The scenario is not a rack cell (`[cell.rack]`), which the pipeline needs.
    #[error("scenario `{0}` has no [cell.rack]: the depalletization pipeline plans rack cells")]
    NotRack(String),
}

/// A grasp candidate: a configuration with the gripper against a face.
#[derive(Debug, Clone)]
struct Grasp {
    side: GraspSide,
    q: Joints,
    flange_from_box: Isometry3<f64>,
    /// The face's outward normal in the robot base frame.
    normal_in_base: Vector3<f64>,
    /// The world's down direction in the TCP frame at the grasp.
    down_in_tcp: Vector3<f64>,
}

/// The stage at which one grasp candidate failed (counted per run, to explain the results).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FailureStage {
    /// No IK solution puts the gripper against the face.
    NoGraspIk,
    /// Every grasp configuration collides.
    GraspInCollision,
    /// The straight approach is blocked or unreachable.
    Approach,
    /// No straight retreat pulls the box clear.
    Retreat,
    /// No level, collision-free deposit configuration.
    Deposit,
    /// RRT-Connect to the pre-grasp ran out of iterations.
    Pick,
    /// Constrained RRT-Connect to the deposit ran out of iterations.
    Transport,
}

impl FailureStage {
    /// Every stage, in pipeline order.
    pub const ALL: [FailureStage; 7] = [
        FailureStage::NoGraspIk,
        FailureStage::GraspInCollision,
        FailureStage::Approach,
        FailureStage::Retreat,
        FailureStage::Deposit,
        FailureStage::Pick,
        FailureStage::Transport,
    ];

    /// Snake-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            FailureStage::NoGraspIk => "no_grasp_ik",
            FailureStage::GraspInCollision => "grasp_in_collision",
            FailureStage::Approach => "approach",
            FailureStage::Retreat => "retreat",
            FailureStage::Deposit => "deposit",
            FailureStage::Pick => "pick",
            FailureStage::Transport => "transport",
        }
    }
}

/// A straight move of one grasp candidate: (box, side, candidate, move kind, length in mm).
type LineKey = (usize, GraspSide, usize, u8, i64);

/// What one run can reuse between attempts: everything that depends on the robot and the target
/// box alone, not on which other boxes are still there (grasp IK solutions, the joint states
/// of straight moves), and the search trees of successful extractions.
#[derive(Debug, Default)]
pub struct Memo {
    grasps: HashMap<(usize, GraspSide), Vec<Grasp>>,
    lines: HashMap<LineKey, Result<Vec<Joints>, PlanError>>,
    /// Failed attempts by (box, side, candidate). While every solid that blocked a query of
    /// the last attempt remains, the attempt is not retried: its straight moves would meet the
    /// same solids, and its searches would run with the same seed in the same obstacles (only
    /// from larger road trees, see `roads`).
    failures: HashMap<(usize, GraspSide, usize), FailedAttempt>,
    /// Road trees: one rooted at home per base pose (picks), one rooted at the deposit
    /// configurations per base pose and held-box geometry (transports). Boxes only leave, so
    /// a node checked against every solid present stays valid: a pick search (the target is
    /// an obstacle) always keeps its growth; a transport search (the target is held, its slot
    /// empty) only when the attempt succeeds and the target leaves.
    roads: HashMap<Vec<u64>, RoadTree>,
    /// Collision models with every box present, by `world_from_robot_base` (the few most
    /// recent): an extraction clones one and leaves the removed boxes out, instead of
    /// building the model and its fast stage's grid again.
    models: Vec<(Vec<u64>, CollisionModel)>,
}

/// Collision models [`Memo`] keeps (each holds its grid; a base pose serves a column of boxes).
const MODELS_KEPT: usize = 32;

/// The last failure of one grasp candidate.
#[derive(Debug, Clone)]
struct FailedAttempt {
    stage: FailureStage,
    /// Environment solids (indices) that blocked any query of the attempt.
    blockers: Vec<usize>,
    /// How many of the candidate's attempts failed in a pick or transport search.
    search_failures: usize,
}

/// Largest road tree kept (nodes): its nearest-neighbour search is a linear scan.
const ROAD_CAP: usize = 4000;

/// Key of a road tree: the base pose and, for transports, how the box is held and its size
/// (bit patterns: exact equality).
fn road_key(world_from_base: &Isometry3<f64>, held: Option<&HeldBox>) -> Vec<u64> {
    let pose = |p: &Isometry3<f64>| {
        let t = p.translation.vector;
        let r = p.rotation.coords;
        [t.x, t.y, t.z, r.x, r.y, r.z, r.w]
    };
    let mut key: Vec<f64> = pose(world_from_base).to_vec();
    if let Some(h) = held {
        key.extend(pose(&h.flange_from_box));
        key.extend(h.size.iter());
    }
    key.into_iter().map(f64::to_bits).collect()
}

/// The deposit spot [`DepalCell::reachable_deposit`] chose, and which faces a box can be held
/// by to put it down there.
#[derive(Debug, Clone, PartialEq)]
pub struct DepositChoice {
    /// `mobile_base_from_box` of the deposited box's centre (m; the base frame is the centre
    /// of its top face).
    pub mobile_base_from_box: [f64; 3],
    /// The faces a box held by has a level, collision-free configuration there.
    pub faces: Vec<GraspSide>,
}

impl DepositChoice {
    /// The cell's own spot, no face checked.
    fn fixed(rack: &world::RackCellConfig, half_height: f64) -> DepositChoice {
        DepositChoice {
            mobile_base_from_box: rack.deposit(2.0 * half_height).xyz,
            faces: Vec::new(),
        }
    }
}

/// One grasp candidate and what it collides with ([`DepalCell::grasp_contacts`]).
#[derive(Debug, Clone)]
pub struct GraspContacts {
    /// The face grasped.
    pub side: GraspSide,
    /// The grasp configuration (rad).
    pub q: Joints,
    /// The colliding pairs (robot body, environment solid or robot body) at the planner's
    /// margin; empty when the configuration is valid.
    pub contacts: Vec<(String, String)>,
    /// Every deposit configuration for the box held as this candidate holds it (level on the
    /// deposit pose, four yaws, every IK solution), each with its colliding pairs with the box
    /// held: why a candidate fails at `deposit`.
    pub deposits: Vec<(Joints, Vec<(String, String)>)>,
}

/// The fixed parts of one run: models, the scenario and the cached configurations.
pub struct DepalCell {
    /// The run.
    pub spec: DepalSpec,
    /// The robot.
    pub robot: RobotModel,
    /// The vacuum block.
    pub gripper: EndEffector,
    /// The scenario at the policy's initial base placement.
    pub scenario: Scenario,
    /// Its scene.
    pub scene: Scene,
    pairs: SelfCollisionPairs,
    opts: DepalOptions,
    /// The initial configuration (tool down in front of the robot), if one is collision-free.
    home: Option<Joints>,
    /// `world_from_tcp` at home with the base at its initial placement.
    home_tcp_in_mobile_base: Vector3<f64>,
    /// For each box, the boxes resting on it (scene indices).
    carried: Vec<Vec<usize>>,
}

impl std::fmt::Debug for DepalCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DepalCell")
            .field("spec", &self.spec)
            .field("opts", &self.opts)
            .field("home", &self.home)
            .finish_non_exhaustive()
    }
}

impl DepalCell {
    /// Build the cell of `spec`.
    pub fn new(spec: &DepalSpec, opts: &DepalOptions) -> Result<DepalCell, DepalError> {
        let scenario = spec.scenario()?;
        Self::build(spec, scenario, opts, true)
    }

    /// The cell of a rack scenario as written (its robot, gripper, load and masses), for an
    /// episode that executes the plans: the spec (and so the planner seed) is the scenario's
    /// cell, so the same cell plans the same extractions as the study's run of that spec. The
    /// deposit is the scenario's ([`DepalOptions::deposit`] does not move it).
    pub fn for_scenario(scenario: &Scenario, opts: &DepalOptions) -> Result<DepalCell, DepalError> {
        let CellConfig::Rack(rack) = &scenario.cell else {
            return Err(DepalError::NotRack(scenario.name.clone()));
        };
        let spec = DepalSpec {
            robot: scenario.robot.model,
            mount: rack.mount,
            policy: rack.policy,
            pallet: rack.pallet,
            h: rack.h,
            d: rack.d,
        };
        Self::build(&spec, scenario.clone(), opts, false)
    }

    /// `deposit_open`: the deposit is the cell's default, not one a scenario file chose, so
    /// [`DepositRule::Reachable`] may move it.
    fn build(
        spec: &DepalSpec,
        scenario: Scenario,
        opts: &DepalOptions,
        deposit_open: bool,
    ) -> Result<DepalCell, DepalError> {
        let robot = RobotModel::load_with(spec.robot, opts.geometry)?;
        let gripper = EndEffector::new(scenario.gripper.model, scenario.gripper.cup());
        let scene = Scene::build(&scenario);
        let pairs = self_pairs(
            (spec.robot, opts.geometry),
            (scenario.gripper.model, scenario.gripper.cup()),
            &robot,
            &gripper,
            opts.margin,
        );
        let mut cell = DepalCell {
            spec: *spec,
            robot,
            gripper,
            scenario,
            scene,
            pairs,
            opts: opts.clone(),
            home: None,
            home_tcp_in_mobile_base: Vector3::zeros(),
            carried: Vec::new(),
        };
        if deposit_open && opts.deposit == DepositRule::Reachable {
            let choice = cell.reachable_deposit();
            if let CellConfig::Rack(r) = &mut cell.scenario.cell {
                r.deposit = Some(world::PoseConfig::at(choice.mobile_base_from_box));
            }
            cell.scene = Scene::build(&cell.scenario);
        }
        cell.carried = carried_boxes(&cell.scene.boxes);
        cell.home = cell.find_home();
        if let Some(q) = cell.home {
            let rack = cell.rack();
            let world_from_tcp = cell.scene.world_from_robot_base
                * cell.robot.flange_pose(&q)
                * cell.gripper.flange_from_tcp;
            cell.home_tcp_in_mobile_base = (rack.world_from_mobile_base().inverse()
                * world_from_tcp)
                .translation
                .vector;
        }
        Ok(cell)
    }

    fn rack(&self) -> &world::RackCellConfig {
        match &self.scenario.cell {
            CellConfig::Rack(r) => r,
            _ => unreachable!("DepalSpec::scenario builds a rack cell"),
        }
    }

    /// Where boxes are put down: `mobile_base_from_box` of the deposited box's centre (m), the
    /// scenario's or the [`DepositRule`]'s.
    pub fn deposit(&self) -> [f64; 3] {
        let rack = self.rack();
        let height = self.scene.boxes.first().map_or(0.0, |b| b.size.z);
        rack.deposit(height).xyz
    }

    /// The planner settings.
    pub fn options(&self) -> &DepalOptions {
        &self.opts
    }

    /// The initial configuration, if the robot has a collision-free one in this cell.
    pub fn home(&self) -> Option<Joints> {
        self.home
    }

    /// The ready pose: the tool pointing down, the TCP at the first of a few offsets from the
    /// robot base (ahead towards the rack and up) that has a collision-free IK solution; of
    /// those, the one nearest `DepalOptions::ready_near` (by default the model's home).
    fn find_home(&self) -> Option<Joints> {
        let model = match self.opts.ready_geometry {
            Some(g) if g != self.opts.geometry => {
                let robot = RobotModel::load_with(self.spec.robot, g).ok()?;
                let tool = (self.scenario.gripper.model, self.scenario.gripper.cup());
                let pairs = self_pairs(
                    (self.spec.robot, g),
                    tool,
                    &robot,
                    &self.gripper,
                    self.opts.margin,
                );
                CollisionModel::with_self_pairs(
                    &robot,
                    Some(&self.gripper),
                    &self.scene,
                    self.opts.margin,
                    &pairs,
                )
            }
            _ => self.collision_model(&self.scene, &[]),
        };
        let world_from_base = self.scene.world_from_robot_base;
        let default = self.spec.robot.default_home();
        // The robot's own lateral TCP offset at its home (UR and CRX wrists sit 0.15-0.17 m to
        // the side of the base axis): keeping it makes the ready pose one the arm holds
        // naturally, and CP-centered then centres this TCP, not the base, on the box.
        let world_from_default_tcp =
            world_from_base * self.robot.flange_pose(&default) * self.gripper.flange_from_tcp;
        let lateral =
            world_from_default_tcp.translation.vector.y - world_from_base.translation.vector.y;
        let near = self.opts.ready_near.unwrap_or(default);
        for offset in READY_OFFSETS {
            let p =
                world_from_base.translation.vector + Vector3::new(offset[0], lateral, offset[2]);
            let world_from_tcp = Isometry3::from_parts(
                Translation3::from(p),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            );
            let base_from_flange =
                world_from_base.inverse() * world_from_tcp * self.gripper.flange_from_tcp.inverse();
            let mut solutions = self.ik_all(&base_from_flange);
            solutions.sort_by(|a, b| joint_distance(a, &near).total_cmp(&joint_distance(b, &near)));
            if let Some(q) = solutions.into_iter().find(|q| !model.in_collision(q)) {
                return Some(q);
            }
        }
        None
    }

    fn ik_options(&self) -> IkOptions {
        IkOptions {
            tolerance_m: 1e-6,
            tolerance_rad: 1e-6,
            max_iterations: 60,
            attempts: 12,
            seed: self.spec.seed(),
        }
    }

    fn ik_all(&self, base_from_flange: &Isometry3<f64>) -> Vec<Joints> {
        self.robot.ik_all(base_from_flange, &self.ik_options())
    }

    /// `collision_model`, from a copy of the scene's model kept in `memo` (built with its
    /// fast stage's grid the first time).
    fn cached_model(&self, scene: &Scene, removed: &[bool], memo: &mut Memo) -> CollisionModel {
        let key = road_key(&scene.world_from_robot_base, None);
        let position = memo.models.iter().position(|(k, _)| *k == key);
        let mut model = match position {
            Some(i) => memo.models[i].1.clone(),
            None => {
                let model = self.collision_model(scene, &[]);
                model.prepare();
                if memo.models.len() >= MODELS_KEPT {
                    memo.models.remove(0);
                }
                memo.models.push((key, model.clone()));
                model
            }
        };
        for (b, _) in scene.boxes.iter().zip(removed).filter(|(_, r)| **r) {
            model.set_enabled(&b.name, false);
        }
        model
    }

    fn collision_model(&self, scene: &Scene, removed: &[bool]) -> CollisionModel {
        let mut model = CollisionModel::with_self_pairs(
            &self.robot,
            Some(&self.gripper),
            scene,
            self.opts.margin,
            &self.pairs,
        );
        for (b, _) in scene.boxes.iter().zip(removed).filter(|(_, r)| **r) {
            model.set_enabled(&b.name, false);
        }
        model
    }

    /// The collision model `extract` plans box `target` in when nothing is removed yet: the
    /// mobile base placed for it by the policy, the target left out (it is the one grasped).
    pub fn planning_model(&self, target: usize) -> Option<CollisionModel> {
        let target_box = self.scene.boxes.get(target)?;
        let scene = self.scene_for(target_box);
        let mut model = self.collision_model(&scene, &vec![false; scene.boxes.len()]);
        model.set_enabled(&target_box.name, false);
        Some(model)
    }

    /// Every grasp candidate of box `target` with the boxes `removed` taken off, side by side in the
    /// pipeline's order, each with the pairs (robot body, solid) it collides in at the
    /// planner's margin (empty: a valid grasp configuration). Answers "why does this box fail
    /// at `grasp_in_collision`": which link meets which solid.
    pub fn grasp_contacts(&self, target: usize, removed: &[bool]) -> Vec<GraspContacts> {
        let (Some(target_box), Some(home)) = (self.scene.boxes.get(target), self.home) else {
            return Vec::new();
        };
        let scene = self.scene_for(target_box);
        let mut model = self.collision_model(&scene, removed);
        model.set_enabled(&target_box.name, false);
        let shrink = 2.0 * (self.opts.margin + 0.001);
        GraspSide::ALL
            .into_iter()
            .flat_map(|side| self.grasps(&scene, target_box, side, &home))
            .map(|g| {
                model.release_box();
                let contacts = model.collisions(&g.q);
                // Held as the transport holds it (shrunk by the margin, as in `attempt`).
                model.hold_box(HeldBox {
                    flange_from_box: g.flange_from_box,
                    size: target_box.size.map(|s| (s - shrink).max(0.001)),
                });
                let deposits = self
                    .deposit_configurations(&scene, &g)
                    .into_iter()
                    .map(|q| (q, model.collisions(&q)))
                    .collect();
                GraspContacts {
                    side: g.side,
                    contacts,
                    q: g.q,
                    deposits,
                }
            })
            .collect()
    }

    /// The scene box `target` is planned in: the mobile base placed for it by the policy.
    fn scene_for(&self, target: &SceneBox) -> Scene {
        match self.spec.policy {
            BasePolicy::CpCentered => self.scene_at(self.base_y_for(target)),
            _ => self.scene.clone(),
        }
    }

    /// The scene with the mobile base at lateral offset `y`.
    fn scene_at(&self, y: f64) -> Scene {
        let mut scenario = self.scenario.clone();
        if let CellConfig::Rack(r) = &mut scenario.cell {
            r.y = Some(y);
        }
        Scene::build(&scenario)
    }

    /// The lateral base offset for picking `target` under the policy.
    fn base_y_for(&self, target: &SceneBox) -> f64 {
        match self.spec.policy {
            BasePolicy::CpCentered => {
                target.world_from_box.translation.vector.y - self.home_tcp_in_mobile_base.y
            }
            BasePolicy::CpFixed | BasePolicy::CpShifted => self.rack().y(),
        }
    }

    /// Distance used to select the next box: from the initial TCP to the box centre. Under
    /// CP-centered the base follows the box, so only the x-z distance counts (ties broken
    /// towards the pallet centre).
    fn selection_distance(&self, b: &SceneBox) -> f64 {
        let rack = self.rack();
        let tcp =
            rack.world_from_mobile_base() * nalgebra::Point3::from(self.home_tcp_in_mobile_base);
        let c = b.world_from_box.translation.vector;
        match self.spec.policy {
            BasePolicy::CpCentered => {
                ((c.x - tcp.x).powi(2) + (c.z - tcp.z).powi(2)).sqrt() + 1e-6 * c.y.abs()
            }
            _ => (c - tcp.coords).norm(),
        }
    }

    /// The box the pipeline attempts first: the one closest to the initial TCP (an index into
    /// the scene's boxes; `None` on an empty pallet).
    pub fn first_target(&self) -> Option<usize> {
        self.closest(|_| true)
    }

    /// The index of the box named `name` (`rack/27`) in the scene's boxes.
    pub fn box_index(&self, name: &str) -> Option<usize> {
        self.scene.boxes.iter().position(|b| b.name == name)
    }

    /// The planner seed [`DepalCell::run`] gives [`DepalCell::extract`] for box `target` (an
    /// index into the scene's boxes), on every attempt at it.
    pub fn target_seed(&self, target: usize) -> u64 {
        self.spec.seed() ^ (target as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15)
    }

    /// Of the boxes for which `available` holds, the one closest to the initial TCP (stable on
    /// ties: scene order).
    fn closest(&self, available: impl Fn(usize) -> bool) -> Option<usize> {
        let boxes = &self.scene.boxes;
        (0..boxes.len()).filter(|&i| available(i)).min_by(|&a, &b| {
            self.selection_distance(&boxes[a])
                .total_cmp(&self.selection_distance(&boxes[b]))
        })
    }

    /// Run the whole depalletization.
    pub fn run(&self) -> DepalResult {
        let mut state = self.start();
        while self.next_extraction(&mut state).is_some() {}
        state.finish()
    }

    /// A depalletization about to start: every box in place, nothing planned yet. Without a
    /// collision-free initial configuration the record says so (`not_started`) and
    /// [`DepalCell::next_extraction`] plans nothing.
    pub fn start(&self) -> DepalState {
        let boxes = self.scene.boxes.len();
        DepalState {
            removed: vec![false; boxes],
            unavailable: vec![false; boxes],
            memo: Memo::default(),
            started: Instant::now(),
            result: DepalResult {
                spec: self.spec,
                boxes_total: boxes,
                extracted: Vec::new(),
                failed_attempts: 0,
                wall_time_s: 0.0,
                collision_checks: 0,
                not_started: self
                    .home
                    .is_none()
                    .then(|| "no collision-free initial configuration".into()),
                failures: [0; 7],
                search_times: SearchTimes::default(),
                boxes: self.box_places(),
            },
        }
    }

    /// Every box's layer, row and column, nothing attempted yet.
    fn box_places(&self) -> Vec<BoxFate> {
        let boxes = &self.scene.boxes;
        let layers: Vec<usize> = boxes.iter().map(|b| self.layer_of(b)).collect();
        // Distinct coordinates of a layer's box centres, to the millimetre.
        let mm = |v: f64| (v * 1000.0).round() as i64;
        let rank = |layer: usize, axis: usize, v: f64| {
            let mut seen: Vec<i64> = boxes
                .iter()
                .zip(&layers)
                .filter(|(_, l)| **l == layer)
                .map(|(o, _)| mm(o.world_from_box.translation.vector[axis]))
                .collect();
            seen.sort_unstable();
            seen.dedup();
            seen.iter().position(|&x| x == mm(v)).unwrap_or(0)
        };
        // The load's front faces the robot, towards -x (`retreat_moves` pulls out along -x).
        boxes
            .iter()
            .zip(&layers)
            .map(|(b, &layer)| {
                let t = b.world_from_box.translation.vector;
                BoxFate {
                    name: b.name.clone(),
                    layer,
                    row: rank(layer, 0, t.x),
                    column: rank(layer, 1, t.y),
                    attempts: 0,
                    failures: [0; 7],
                    extracted: None,
                }
            })
            .collect()
    }

    /// Steps 1-4 of the pipeline until one box is extracted: the closest available box is
    /// planned, and a box that fails leaves the available set until the next success. Returns
    /// the new record (the last of `state.result.extracted`), or `None` when no box is left
    /// to try or the run is at `DepalOptions::max_boxes`.
    pub fn next_extraction<'s>(&self, state: &'s mut DepalState) -> Option<&'s BoxRecord> {
        let home = self.home?;
        let boxes = &self.scene.boxes;
        loop {
            if self
                .opts
                .max_boxes
                .is_some_and(|m| state.result.extracted.len() >= m)
            {
                return None;
            }
            // Step 1: the closest available box (stable on ties: scene order).
            let carries_one = |i: usize| {
                self.opts.respect_support && self.carried[i].iter().any(|&j| !state.removed[j])
            };
            let target =
                self.closest(|i| !(state.removed[i] || state.unavailable[i] || carries_one(i)))?;
            // Seeded by the box, not the attempt: a retry of the same box replays its searches.
            let seed = self.target_seed(target);
            let t = Instant::now();
            let (outcome, checks, failures) = self.extract(
                target,
                &state.removed,
                &home,
                seed,
                &mut state.memo,
                &mut state.result.search_times,
            );
            state.result.collision_checks += checks;
            let fate = &mut state.result.boxes[target];
            fate.attempts += 1;
            for f in failures {
                state.result.failures[f as usize] += 1;
                fate.failures[f as usize] += 1;
            }
            match outcome {
                Some(extraction) => {
                    let planning_time_s = t.elapsed().as_secs_f64();
                    let b = &boxes[target];
                    let extraction_side = extraction.side;
                    state.result.extracted.push(BoxRecord {
                        name: b.name.clone(),
                        layer: self.layer_of(b),
                        side: extraction.side,
                        planning_time_s,
                        collision_checks: checks,
                        motion_time_s: self.motion_time(&extraction),
                        extraction,
                    });
                    state.result.boxes[target].extracted =
                        Some((state.result.extracted.len() - 1, extraction_side));
                    state.removed[target] = true;
                    state.unavailable.iter_mut().for_each(|u| *u = false);
                    return state.result.extracted.last();
                }
                None => {
                    state.result.failed_attempts += 1;
                    state.unavailable[target] = true;
                }
            }
        }
    }

    /// `world_from_mobile_base` (centre of its top face) when the robot base is at
    /// `world_from_robot_base`, e.g. where an [`Extraction`] was planned.
    pub fn world_from_mobile_base(&self, world_from_robot_base: &Isometry3<f64>) -> Isometry3<f64> {
        world_from_robot_base
            * self
                .rack()
                .mobile_base_from_robot(self.spec.robot)
                .inverse()
    }

    /// `world_from_robot_base` with the mobile base at `world_from_mobile_base`.
    pub fn world_from_robot_base(&self, world_from_mobile_base: &Isometry3<f64>) -> Isometry3<f64> {
        world_from_mobile_base * self.rack().mobile_base_from_robot(self.spec.robot)
    }

    /// The scene with the mobile base at `world_from_mobile_base` (parallel to the rack, as
    /// every placement is): its lateral offset and distance to the pallet follow from the pose.
    fn scene_with_base(&self, world_from_mobile_base: &Isometry3<f64>) -> Scene {
        let mut scenario = self.scenario.clone();
        if let CellConfig::Rack(r) = &mut scenario.cell {
            let p = world_from_mobile_base.translation.vector;
            r.y = Some(p.y);
            r.d = -p.x - world::cell::MOBILE_BASE_SIZE[0] / 2.0;
        }
        Scene::build(&scenario)
    }

    /// A collision-free path, nothing held, from `from` to `to` with the mobile base at
    /// `world_from_mobile_base` and the boxes `state` has removed gone: first a straight move
    /// of the TCP by `leave` along its own -z (the gripper backing off the face it let go of;
    /// 0 for none), then RRT-Connect to `to`. The move to the ready pose before the first box,
    /// and back to it after each delivery. `touching`: a box the gripper may be on at `from`
    /// (one it failed to seal on): the back-off leaves it and is checked without it, as the
    /// approach onto it was; everything after is checked with it.
    #[allow(clippy::too_many_arguments)]
    pub fn free_path(
        &self,
        state: &DepalState,
        world_from_mobile_base: &Isometry3<f64>,
        from: &Joints,
        to: &Joints,
        leave: f64,
        touching: Option<usize>,
        seed: u64,
    ) -> Result<JointPath, PlanError> {
        let scene = self.scene_with_base(world_from_mobile_base);
        let model = self.collision_model(&scene, &state.removed);
        let checker = RrtConnect::new(&model, self.robot.chain.limits())
            .with_edge_validation(self.opts.edge_validation);
        let mut waypoints = vec![*from];
        if leave > 0.0 {
            let base_from_tcp = self.robot.flange_pose(from) * self.gripper.flange_from_tcp;
            let back = base_from_tcp.rotation * Vector3::new(0.0, 0.0, -leave);
            let line = LineConfig {
                edge_resolution: self.opts.edge_resolution,
                ..LineConfig::default()
            };
            let states = line_states(&self.robot, from, &back, &line)?;
            match touching.and_then(|i| scene.boxes.get(i)) {
                Some(b) => {
                    let mut leaving = self.collision_model(&scene, &state.removed);
                    leaving.set_enabled(&b.name, false);
                    let leaving = RrtConnect::new(&leaving, self.robot.chain.limits())
                        .with_edge_validation(self.opts.edge_validation);
                    check_line(&leaving, &states, line.edge_resolution)?;
                }
                None => check_line(&checker, &states, line.edge_resolution)?,
            }
            waypoints = states;
        }
        let start = *waypoints.last().expect("starts with `from`");
        let cfg = RrtConfig {
            seed,
            max_iterations: self.opts.transport_iterations,
            edge_resolution: self.opts.edge_resolution,
            shortcut_attempts: self.opts.shortcut_attempts,
            ..RrtConfig::default()
        };
        let (path, _) = checker.plan(&start, to, &cfg)?;
        waypoints.extend(path.waypoints.into_iter().skip(1));
        Ok(JointPath { waypoints })
    }

    /// Duration of the extraction's four segments, each time-parameterized from rest to rest.
    pub fn motion_time(&self, e: &Extraction) -> f64 {
        let Ok(limits) = crate::timing::Limits::of(&self.robot) else {
            return f64::NAN;
        };
        e.segments()
            .iter()
            .map(|(_, p)| {
                crate::timing::time_parameterize(p, &limits, self.opts.edge_resolution)
                    .map_or(f64::NAN, |t| t.duration())
            })
            .sum()
    }

    fn layer_of(&self, b: &SceneBox) -> usize {
        let pallet_top = self
            .scenario
            .pallets
            .first()
            .map_or(0.0, |p| p.top() + p.pose.xyz[2]);
        ((b.world_from_box.translation.vector.z - b.size.z / 2.0 - pallet_top) / b.size.z)
            .round()
            .max(0.0) as usize
    }

    /// Plan the extraction of box `target` (an index into the scene's boxes) with the boxes in
    /// `removed` gone: sides in priority order, up to `candidates_per_side` grasp
    /// configurations each. Returns the motion (if any), the collision checks spent and the
    /// stage each failed side or candidate stopped at.
    pub fn extract(
        &self,
        target: usize,
        removed: &[bool],
        home: &Joints,
        seed: u64,
        memo: &mut Memo,
        times: &mut SearchTimes,
    ) -> (Option<Extraction>, usize, Vec<FailureStage>) {
        let mut failures = Vec::new();
        let target_box = &self.scene.boxes[target];
        let scene = self.scene_for(target_box);
        let mut model = self.cached_model(&scene, removed, memo);
        let mut checks = 0;
        if model.in_collision(home) {
            return (None, 1, vec![FailureStage::Pick]);
        }
        model.set_enabled(&target_box.name, false);
        let remaining: Vec<&SceneBox> = scene
            .boxes
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != target && !removed[*i])
            .map(|(_, b)| b)
            .collect();
        for side in GraspSide::ALL {
            let grasps = memo
                .grasps
                .entry((target, side))
                .or_insert_with(|| self.grasps(&scene, target_box, side, home))
                .clone();
            if grasps.is_empty() {
                failures.push(FailureStage::NoGraspIk);
                continue;
            }
            let mut tried = 0;
            for (k, grasp) in grasps.iter().enumerate() {
                if tried >= self.opts.candidates_per_side {
                    break;
                }
                model.release_box();
                let checker = RrtConnect::new(&model, self.robot.chain.limits())
                    .with_edge_validation(self.opts.edge_validation);
                if !checker.valid(&grasp.q) {
                    checks += checker.collision_checks();
                    continue;
                }
                tried += 1;
                checks += checker.collision_checks();
                let previous = memo.failures.get(&(target, side, k));
                if let Some(f) = previous
                    && (f.search_failures >= self.opts.max_search_failures
                        || f.blockers.iter().all(|&b| model.is_enabled(b)))
                {
                    failures.push(f.stage);
                    continue;
                }
                let search_failures = previous.map_or(0, |f| f.search_failures);
                let attempt_seed = seed ^ ((k as u64) << 32) ^ side as u64;
                model.record_hits();
                let out = self.attempt(
                    &mut model,
                    &scene,
                    (target, k),
                    &remaining,
                    grasp,
                    home,
                    attempt_seed,
                    &mut checks,
                    memo,
                    times,
                );
                let mut blockers = model.take_hits();
                // The retreat's direction and length depend on the boxes around the target:
                // they count as blockers too, hit or not.
                blockers.extend(
                    neighbours(target_box, &remaining)
                        .filter_map(|b| model.environment_index(&b.name)),
                );
                match out {
                    Ok(e) => return (Some(e), checks, failures),
                    Err(stage) => {
                        let searched =
                            matches!(stage, FailureStage::Pick | FailureStage::Transport);
                        memo.failures.insert(
                            (target, side, k),
                            FailedAttempt {
                                stage,
                                blockers,
                                search_failures: search_failures + usize::from(searched),
                            },
                        );
                        failures.push(stage);
                    }
                }
            }
            if tried == 0 {
                failures.push(FailureStage::GraspInCollision);
            }
        }
        (None, checks, failures)
    }

    #[allow(clippy::too_many_arguments)]
    fn attempt(
        &self,
        model: &mut CollisionModel,
        scene: &Scene,
        (target, k): (usize, usize),
        remaining: &[&SceneBox],
        grasp: &Grasp,
        home: &Joints,
        seed: u64,
        checks: &mut usize,
        memo: &mut Memo,
        times: &mut SearchTimes,
    ) -> Result<Extraction, FailureStage> {
        let limits = self.robot.chain.limits();
        let line = LineConfig {
            edge_resolution: self.opts.edge_resolution,
            ..LineConfig::default()
        };
        let target_box = &scene.boxes[target];
        // Keyed by the move's kind tag, which also fixes where a chained segment starts.
        let mut line_states_memo = |kind: u8, start: &Joints, displacement: Vector3<f64>| {
            let key = (
                target,
                grasp.side,
                k,
                kind,
                (displacement.norm() * 1000.0).round() as i64,
            );
            memo.lines
                .entry(key)
                .or_insert_with(|| line_states(&self.robot, start, &displacement, &line))
                .clone()
        };
        let world_from_base = scene.world_from_robot_base;
        let base_from_world = world_from_base.inverse();
        // Approach, planned backwards: from the grasp out along the normal.
        let approach = {
            let states = line_states_memo(0, &grasp.q, grasp.normal_in_base * self.opts.standoff)
                .map_err(|_| FailureStage::Approach)?;
            let checker =
                RrtConnect::new(model, limits).with_edge_validation(self.opts.edge_validation);
            let out = check_line(&checker, &states, line.edge_resolution);
            *checks += checker.collision_checks();
            out.map_err(|_| FailureStage::Approach)?;
            let mut waypoints = states;
            waypoints.reverse();
            JointPath { waypoints }
        };
        let pre_grasp = approach.waypoints[0];
        // Retreat with the box held, shrunk by the margin plus 1 mm: it starts touching its
        // support and 5 mm from its neighbours, and must count as free there.
        let shrink = 2.0 * (self.opts.margin + 0.001);
        let held = HeldBox {
            flange_from_box: grasp.flange_from_box,
            size: target_box.size.map(|s| (s - shrink).max(0.001)),
        };
        model.hold_box(held);
        let result = (|| {
            let mut retreat = None;
            'moves: for (kind, segments) in retreat_moves(
                target_box,
                remaining,
                grasp.side,
                self.opts.pull_out_clearance,
                self.opts.face_retreat,
            ) {
                // One straight line per segment, each from where the last one ended.
                let mut states: Vec<Joints> = Vec::new();
                for (j, displacement) in segments.iter().enumerate() {
                    let start = states.last().copied().unwrap_or(grasp.q);
                    let tag = kind * 10 + j as u8;
                    let Ok(line) =
                        line_states_memo(tag, &start, base_from_world.rotation * displacement)
                    else {
                        continue 'moves;
                    };
                    let skip = usize::from(!states.is_empty());
                    states.extend(line.into_iter().skip(skip));
                }
                let checker =
                    RrtConnect::new(model, limits).with_edge_validation(self.opts.edge_validation);
                let out = check_line(&checker, &states, line.edge_resolution)
                    .map(|()| JointPath { waypoints: states });
                *checks += checker.collision_checks();
                if let Ok(p) = out {
                    retreat = Some(p);
                    break;
                }
            }
            let retreat = retreat.ok_or(FailureStage::Retreat)?;
            let lifted = *retreat.waypoints.last().expect("a line has states");
            // Deposit: the box level on the base's deposit pose, `deposit_clearance` above it.
            let axis_in_flange = grasp.flange_from_box.rotation * Vector3::z();
            let up_in_base = base_from_world.rotation * Vector3::z();
            let constraint = UprightConstraint::new(
                &self.robot.chain,
                up_in_base,
                axis_in_flange,
                self.opts.tilt_tolerance,
            );
            let checker = RrtConnect::new(model, limits)
                .with_edge_validation(self.opts.edge_validation)
                .with_constraint(&constraint);
            // Every valid deposit configuration roots the transport road tree (in IK order: the
            // roots must not depend on the query).
            let mut valid_deposits = self.deposit_configurations(scene, grasp);
            valid_deposits.retain(|q| checker.valid(q));
            *checks += checker.collision_checks();
            if valid_deposits.is_empty() {
                return Err(FailureStage::Deposit);
            }
            if !constraint.satisfied(&lifted) {
                // A straight retreat keeps the orientation: the grasp itself is not level.
                return Err(FailureStage::Retreat);
            }
            // Pick first (without the box): cheaper and usually easy. From the pre-grasp to
            // the home road tree, then reversed. The target is an obstacle here (only the
            // approach may touch it), so every node the search adds was checked against every
            // solid still present and stays valid while boxes only leave: the road tree keeps
            // its growth whatever the outcome.
            model.release_box();
            let pick_key = road_key(&world_from_base, None);
            let mut pick_road = memo
                .roads
                .get(&pick_key)
                .cloned()
                .unwrap_or_else(|| RoadTree::new(&[*home]));
            model.set_enabled(&target_box.name, true);
            let started = Instant::now();
            let out = {
                let checker =
                    RrtConnect::new(model, limits).with_edge_validation(self.opts.edge_validation);
                let cfg = RrtConfig {
                    seed,
                    max_iterations: self.opts.pick_iterations,
                    edge_resolution: self.opts.edge_resolution,
                    shortcut_attempts: self.opts.shortcut_attempts,
                    ..RrtConfig::default()
                };
                let out = checker.plan_to_tree(&pre_grasp, &mut pick_road, &cfg);
                *checks += checker.collision_checks();
                out
            };
            times.add(Search::Pick, out.is_ok(), started.elapsed().as_secs_f64());
            model.set_enabled(&target_box.name, false);
            if pick_road.len() <= ROAD_CAP {
                memo.roads.insert(pick_key, pick_road);
            }
            let pick = {
                let mut path = out.map_err(|_| FailureStage::Pick)?.0;
                path.waypoints.reverse();
                path
            };
            let transported = match self.opts.transport_box {
                Some(t) => HeldBox {
                    flange_from_box: sagged(
                        &grasp.flange_from_box,
                        &self.gripper.flange_from_tcp,
                        &grasp.down_in_tcp,
                        t.sag,
                    ),
                    size: target_box.size.add_scalar(2.0 * t.padding),
                },
                None => held,
            };
            model.hold_box(transported);
            if self.opts.transport_box.is_some() {
                // The roots were checked with the shrunk box: check them and the transport's
                // start again.
                let checker =
                    RrtConnect::new(model, limits).with_edge_validation(self.opts.edge_validation);
                valid_deposits.retain(|q| checker.valid(q));
                let free = checker.valid(&lifted);
                *checks += checker.collision_checks();
                if valid_deposits.is_empty() {
                    return Err(FailureStage::Deposit);
                }
                if !free {
                    return Err(FailureStage::Retreat);
                }
            }
            let checker = RrtConnect::new(model, limits)
                .with_edge_validation(self.opts.edge_validation)
                .with_constraint(&constraint);
            let cfg = RrtConfig {
                seed: seed.wrapping_add(1),
                max_iterations: self.opts.transport_iterations,
                edge_resolution: self.opts.edge_resolution,
                max_step: 0.2,
                shortcut_attempts: self.opts.shortcut_attempts,
                ..RrtConfig::default()
            };
            let transport_key = road_key(&world_from_base, Some(&transported));
            let mut transport_road = memo
                .roads
                .get(&transport_key)
                .cloned()
                .unwrap_or_else(|| RoadTree::new(&valid_deposits));
            let started = Instant::now();
            let out = checker.plan_to_tree(&lifted, &mut transport_road, &cfg);
            *checks += checker.collision_checks();
            times.add(
                Search::Transport,
                out.is_ok(),
                started.elapsed().as_secs_f64(),
            );
            if let Ok((transport, _)) = out {
                // Its nodes were checked with every box present but the target, which leaves
                // now. A failed transport's growth is dropped: the target stays, and its nodes
                // may pass through the slot it left.
                if transport_road.len() <= ROAD_CAP {
                    memo.roads.insert(transport_key, transport_road);
                }
                return Ok(Extraction {
                    box_name: target_box.name.clone(),
                    side: grasp.side,
                    world_from_base,
                    pick,
                    approach: approach.clone(),
                    retreat,
                    transport,
                    flange_from_box: grasp.flange_from_box,
                });
            }
            Err(FailureStage::Transport)
        })();
        model.release_box();
        result
    }

    /// Grasp configurations for `side` of `b`: the TCP at the face centre (and, for the top
    /// face with [`TopGrasp::CentreThenFront`], then near its front edge), its z into the box,
    /// four turns about the normal; every IK solution, nearest `home` first at each point.
    fn grasps(&self, scene: &Scene, b: &SceneBox, side: GraspSide, home: &Joints) -> Vec<Grasp> {
        let n = side.normal();
        let rot = b.world_from_box.rotation;
        let half = b.size / 2.0;
        let (face_centre, u) = grasp_face(b, side);
        let z = -n;
        let base_from_world = scene.world_from_robot_base.inverse();
        let mut points = vec![face_centre];
        if side == GraspSide::Top && self.opts.top_grasp == TopGrasp::CentreThenFront {
            // The box's half extent along world x, less the block's half footprint.
            let local_x = rot.inverse() * Vector3::x();
            let half_x =
                local_x.x.abs() * half.x + local_x.y.abs() * half.y + local_x.z.abs() * half.z;
            let inset = half_x - robots::gripper::VACUUM_BLOCK_SIZE[0] / 2.0;
            if inset > 0.001 {
                points.push(face_centre - Vector3::x() * inset);
            }
        }
        let mut all = Vec::new();
        for point in points {
            let mut out = self.grasps_at(b, side, &point, &u, &z, &base_from_world);
            out.sort_by(|a, b| joint_distance(&a.q, home).total_cmp(&joint_distance(&b.q, home)));
            all.extend(out);
        }
        all
    }

    /// The grasps of `side` of `b` with the TCP at `point` (world), its z along `z`, turned
    /// four ways from `u` about it: every IK solution.
    fn grasps_at(
        &self,
        b: &SceneBox,
        side: GraspSide,
        point: &Vector3<f64>,
        u: &Vector3<f64>,
        z: &Vector3<f64>,
        base_from_world: &Isometry3<f64>,
    ) -> Vec<Grasp> {
        let n = -*z;
        let mut out = Vec::new();
        for world_from_tcp in tcp_turns(point, u, z) {
            let tcp_from_box = world_from_tcp.inverse() * b.world_from_box;
            let flange_from_box = self.gripper.flange_from_tcp * tcp_from_box;
            let base_from_flange =
                base_from_world * world_from_tcp * self.gripper.flange_from_tcp.inverse();
            for q in self.ik_all(&base_from_flange) {
                out.push(Grasp {
                    side,
                    q,
                    flange_from_box,
                    normal_in_base: base_from_world.rotation * n,
                    down_in_tcp: world_from_tcp.rotation.inverse() * -Vector3::z(),
                });
            }
        }
        out
    }

    /// Deposit configurations for a box held as `grasp` holds it: level on the deposit pose,
    /// 1 cm above the base top, four yaws; every IK solution.
    fn deposit_configurations(&self, scene: &Scene, grasp: &Grasp) -> Vec<Joints> {
        let Some(world_from_deposit) = scene.world_from_deposit else {
            return Vec::new();
        };
        (0..4)
            .flat_map(|turn| {
                let world_from_box = self.deposit_box(&world_from_deposit, turn);
                self.deposit_ik(scene, &world_from_box, &grasp.flange_from_box)
            })
            .collect()
    }

    /// The held box at the deposit `world_from_deposit`: `deposit_clearance` above it, turned
    /// `turn` quarter turns about the vertical.
    fn deposit_box(&self, world_from_deposit: &Isometry3<f64>, turn: usize) -> Isometry3<f64> {
        Translation3::new(0.0, 0.0, self.opts.deposit_clearance)
            * world_from_deposit
            * UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                turn as f64 * std::f64::consts::FRAC_PI_2,
            )
    }

    /// Every IK solution that puts a box held at `flange_from_box` at `world_from_box`.
    fn deposit_ik(
        &self,
        scene: &Scene,
        world_from_box: &Isometry3<f64>,
        flange_from_box: &Isometry3<f64>,
    ) -> Vec<Joints> {
        let base_from_flange =
            scene.world_from_robot_base.inverse() * world_from_box * flange_from_box.inverse();
        self.ik_all(&base_from_flange)
    }

    /// The deposit spot [`DepositRule::Reachable`] chooses for this robot and mount: the
    /// default spot if a box of the load, held by each of its four faces (the face's centre,
    /// four turns of the block, as the grasp candidates hold it), has a level, collision-free
    /// deposit configuration there; otherwise the spot of a 5 cm grid through the default,
    /// the box's footprint inside the base top's right half (y <= 0), where the most faces
    /// have one, nearest the default among equals. Checked with the base at h = 0 (the floor
    /// nearest the base top) and with the rack, pallet and load left out, so the spot is the
    /// robot's and the mount's, not the cell's.
    pub fn reachable_deposit(&self) -> DepositChoice {
        let rack = self.rack();
        let default = world::cell::DEFAULT_DEPOSIT_XY;
        let Some(load_box) = self.scene.boxes.first() else {
            return DepositChoice::fixed(rack, 0.0);
        };
        let half = load_box.size / 2.0;
        let mut scenario = self.scenario.clone();
        if let CellConfig::Rack(r) = &mut scenario.cell {
            r.h = 0.0;
            r.deposit = None;
        }
        let scene = Scene::build(&scenario);
        let mut model = self.collision_model(&scene, &vec![true; scene.boxes.len()]);
        for name in model.environment_names() {
            if !(name.starts_with("mobile_base") || name == crate::collision::FLOOR) {
                model.set_enabled(&name, false);
            }
        }
        let world_from_mobile_base = match &scenario.cell {
            CellConfig::Rack(r) => r.world_from_mobile_base(),
            _ => unreachable!("DepalSpec::scenario builds a rack cell"),
        };
        // How each face holds the box: the grasp candidates' holds, on the box as it stands.
        let holds: Vec<(GraspSide, Vec<Isometry3<f64>>)> = GraspSide::ALL
            .into_iter()
            .map(|side| (side, self.holds(load_box, side)))
            .collect();
        let shrink = 2.0 * (self.opts.margin + 0.001);
        let held_size = load_box.size.map(|s| (s - shrink).max(0.001));
        let [base_x, base_y, _] = world::cell::MOBILE_BASE_SIZE;
        let step = 0.05;
        let mut spots: Vec<[f64; 2]> = Vec::new();
        for i in -30..=30 {
            for j in -30..=30 {
                let xy = [default[0] + step * i as f64, default[1] + step * j as f64];
                if xy[0].abs() < base_x / 2.0 && xy[1] < 0.0 && xy[1] > -base_y / 2.0 {
                    spots.push(xy);
                }
            }
        }
        let distance = |xy: &[f64; 2]| (xy[0] - default[0]).hypot(xy[1] - default[1]);
        spots.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
        let mut best: Option<DepositChoice> = None;
        for xy in spots {
            let mobile_base_from_box = [xy[0], xy[1], half.z];
            let world_from_deposit = world_from_mobile_base
                * Isometry3::translation(
                    mobile_base_from_box[0],
                    mobile_base_from_box[1],
                    mobile_base_from_box[2],
                );
            let mut faces = Vec::new();
            for (side, side_holds) in &holds {
                let reached = (0..4).any(|turn| {
                    let world_from_box = self.deposit_box(&world_from_deposit, turn);
                    // The footprint inside the right half of the top face.
                    let r = (world_from_mobile_base.inverse() * world_from_box).rotation;
                    let ex = r * Vector3::x() * half.x;
                    let ey = r * Vector3::y() * half.y;
                    let reach_x = ex.x.abs() + ey.x.abs();
                    let reach_y = ex.y.abs() + ey.y.abs();
                    if xy[0].abs() + reach_x > base_x / 2.0
                        || xy[1] + reach_y > 0.0
                        || xy[1] - reach_y < -base_y / 2.0
                    {
                        return false;
                    }
                    side_holds.iter().any(|flange_from_box| {
                        model.hold_box(HeldBox {
                            flange_from_box: *flange_from_box,
                            size: held_size,
                        });
                        self.deposit_ik(&scene, &world_from_box, flange_from_box)
                            .iter()
                            .any(|q| !model.in_collision(q))
                    })
                });
                if reached {
                    faces.push(*side);
                }
            }
            if best.as_ref().is_none_or(|b| faces.len() > b.faces.len()) {
                let all = faces.len() == GraspSide::ALL.len();
                best = Some(DepositChoice {
                    mobile_base_from_box,
                    faces,
                });
                if all {
                    break;
                }
            }
        }
        best.unwrap_or_else(|| DepositChoice::fixed(rack, half.z))
    }

    /// The holds (`flange_from_box`) of the grasp candidates of `side` on `b`: the face's
    /// centre, the block turned four ways about the normal.
    fn holds(&self, b: &SceneBox, side: GraspSide) -> Vec<Isometry3<f64>> {
        let (point, u) = grasp_face(b, side);
        tcp_turns(&point, &u, &-side.normal())
            .into_iter()
            .map(|world_from_tcp| {
                self.gripper.flange_from_tcp * world_from_tcp.inverse() * b.world_from_box
            })
            .collect()
    }
}

/// The self-collision pairs of `robot` with the vacuum block at `margin`, sampled once per
/// process: they are the same for every cell of the robot, and sampling them took a fifth of a
/// short run.
fn self_pairs(
    id: (RobotModelId, robots::LinkGeometry),
    tool: (GripperId, Option<world::CupId>),
    robot: &RobotModel,
    gripper: &EndEffector,
    margin: f64,
) -> SelfCollisionPairs {
    type Key = (
        (RobotModelId, robots::LinkGeometry),
        (GripperId, Option<world::CupId>),
        u64,
    );
    type Cache = Mutex<HashMap<Key, SelfCollisionPairs>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    // A poisoned lock only means another thread panicked while sampling: sample again.
    let mut cache = cache.lock().unwrap_or_else(|e| e.into_inner());
    cache
        .entry((id, tool, margin.to_bits()))
        .or_insert_with(|| {
            SelfCollisionPairs::compute(
                robot,
                Some(gripper),
                margin,
                crate::collision::SELF_PAIR_SAMPLES,
                crate::collision::SELF_PAIR_SEED,
            )
        })
        .clone()
}

/// The centre of face `side` of `b` (world) and the face's first in-face axis: world y for
/// the top face, world z on the sides.
fn grasp_face(b: &SceneBox, side: GraspSide) -> (Vector3<f64>, Vector3<f64>) {
    let n = side.normal();
    // Half extent of the box along the world normal.
    let half = b.size / 2.0;
    let local_n = b.world_from_box.rotation.inverse() * n;
    let extent = local_n.x.abs() * half.x + local_n.y.abs() * half.y + local_n.z.abs() * half.z;
    let u = if side == GraspSide::Top {
        Vector3::y()
    } else {
        Vector3::z()
    };
    (b.world_from_box.translation.vector + n * extent, u)
}

/// `world_from_tcp` at `point` with its z along `z`, its x along `u` turned 0, 1, 2 and 3
/// quarter turns about z: the four block turns of a grasp.
fn tcp_turns(point: &Vector3<f64>, u: &Vector3<f64>, z: &Vector3<f64>) -> [Isometry3<f64>; 4] {
    std::array::from_fn(|turn| {
        let x = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(*z),
            turn as f64 * std::f64::consts::FRAC_PI_2,
        ) * u;
        let y = z.cross(&x);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, *z]));
        Isometry3::from_parts(
            Translation3::from(*point),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    })
}

/// For each box, the boxes resting on it: a box whose bottom face lies within 1 cm above the
/// other's top face, their footprints overlapping by more than 1 cm each way (world
/// axis-aligned bounds: boxes stand upright in their layers).
fn carried_boxes(boxes: &[SceneBox]) -> Vec<Vec<usize>> {
    let bounds: Vec<_> = boxes.iter().map(bounds).collect();
    (0..boxes.len())
        .map(|i| {
            let (lo, hi) = bounds[i];
            (0..boxes.len())
                .filter(|&j| {
                    let (lo_j, hi_j) = bounds[j];
                    j != i
                        && (lo_j.z - hi.z).abs() < 0.01
                        && hi_j.x.min(hi.x) - lo_j.x.max(lo.x) > 0.01
                        && hi_j.y.min(hi.y) - lo_j.y.max(lo.y) > 0.01
                })
                .collect()
        })
        .collect()
}

/// `flange_from_box` with the box turned by `angle` about the TCP, its centre towards `down`
/// (the world's down in the TCP frame): how a box held off its centre of mass hangs on a
/// compliant cup. A box whose centre lies on the down line through the TCP stays.
fn sagged(
    flange_from_box: &Isometry3<f64>,
    flange_from_tcp: &Isometry3<f64>,
    down: &Vector3<f64>,
    angle: f64,
) -> Isometry3<f64> {
    let tcp_from_box = flange_from_tcp.inverse() * flange_from_box;
    let axis = tcp_from_box.translation.vector.cross(down);
    if angle == 0.0 || axis.norm() < 1e-6 {
        return *flange_from_box;
    }
    let turn = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    flange_from_tcp * Isometry3::from_parts(Translation3::identity(), turn) * tcp_from_box
}

/// Half width of the neighbourhood `retreat_moves` looks at around the target (m).
const RETREAT_NEIGHBOURHOOD: f64 = 0.3;

/// The remaining boxes `retreat_moves` can depend on: any in the column above `target`, and any
/// beside or in front of it at its height or up to the lift above it (overlapping that z range,
/// within the neighbourhood in y).
fn neighbours<'a>(
    target: &'a SceneBox,
    remaining: &'a [&'a SceneBox],
) -> impl Iterator<Item = &'a SceneBox> + 'a {
    let (lo, hi) = bounds(target);
    remaining.iter().copied().filter(move |o| {
        let (olo, ohi) = bounds(o);
        let column = olo.x < hi.x && ohi.x > lo.x && olo.y < hi.y && ohi.y > lo.y;
        let level = olo.z < hi.z + RETREAT_LIFT + 0.001 && ohi.z > lo.z - 0.001;
        let near_y = olo.y < hi.y + RETREAT_NEIGHBOURHOOD && ohi.y > lo.y - RETREAT_NEIGHBOURHOOD;
        column || (level && near_y)
    })
}

/// World axis-aligned bounds of a box (min, max).
fn bounds(b: &SceneBox) -> (Vector3<f64>, Vector3<f64>) {
    let r = b.world_from_box.rotation.to_rotation_matrix();
    let h = b.size / 2.0;
    let e = r.matrix().abs() * h;
    let c = b.world_from_box.translation.vector;
    (c - e, c + e)
}

/// Lift of the lift-then-pull-out retreat (m): off the support, below the shelf or box above.
const RETREAT_LIFT: f64 = 0.02;

/// Lift after a pull-out (m): out of its row a box has nothing above it but the shelf (the
/// boxes in front of it are gone, and with them the boxes they carried), and 4 cm clear the
/// far end of a box up to 0.38 m deep hanging 5 deg on its cup (`TransportBox::sag`)
/// over what it slid on, with the 5 mm transport padding and the 2 mm margin.
const OUT_LIFT: f64 = 0.04;

/// Rise, and run, of the slanted start of the `SlantOutThenLift` retreat (m): more than the
/// 2.1 cm by which the far end of a 0.24 m box hangs 5 deg on its cup, within the rack's 0.1 m
/// gap above the top layer.
const SLANT_RISE: f64 = 0.03;

/// Retreats for a box grasped on `side`, each a kind tag (for caching: 1 up, 2 out, 3 lift then
/// out, 4 out then lift, 5 slant, out, lift) and its straight segments as world displacements, in the order to try:
/// - up until its bottom clears the boxes around it at its level;
/// - out of the rack (-x) until it clears the load's front;
/// - for top grasps, a 2 cm lift off the support and then out: under the shelf, or under the
///   box above a lower-layer box, there is no room to lift clear, but the box can slide out
///   once the boxes in front of it are gone.
///
/// A direction blocked by a remaining box is left out.
fn retreat_moves(
    target: &SceneBox,
    remaining: &[&SceneBox],
    side: GraspSide,
    clearance: f64,
    face: FaceRetreat,
) -> Vec<(u8, Vec<Vector3<f64>>)> {
    let (lo, hi) = bounds(target);
    let overlap = |a0: f64, a1: f64, b0: f64, b1: f64| a0 < b1 - 0.001 && b0 < a1 - 0.001;
    let near = RETREAT_NEIGHBOURHOOD;
    let up = {
        let blocked = remaining.iter().any(|o| {
            let (olo, ohi) = bounds(o);
            overlap(lo.x, hi.x, olo.x, ohi.x)
                && overlap(lo.y, hi.y, olo.y, ohi.y)
                && olo.z >= hi.z - 0.001
        });
        // Clear the neighbours at its own level; taller stacks around are the transport's job.
        let top = remaining
            .iter()
            .map(|o| bounds(o))
            .filter(|(olo, ohi)| {
                olo.x < hi.x + near
                    && ohi.x > lo.x - near
                    && olo.y < hi.y + near
                    && ohi.y > lo.y - near
                    && olo.z < hi.z + 0.001
                    && ohi.z > lo.z - 0.001
            })
            .map(|(_, ohi)| ohi.z)
            .fold(lo.z, f64::max);
        (!blocked).then(|| (1, vec![Vector3::z() * (top - lo.z + 0.02).max(0.03)]))
    };
    // Out of the rack with the box's z range raised by `lift`: blocked by a box in front of it
    // in that range, else as far as the load's front there (+2 cm).
    let out_at = |lift: f64| {
        let (zlo, zhi) = (lo.z + lift, hi.z + lift);
        let blocked = remaining.iter().any(|o| {
            let (olo, ohi) = bounds(o);
            overlap(lo.y, hi.y, olo.y, ohi.y)
                && overlap(zlo, zhi, olo.z, ohi.z)
                && ohi.x <= lo.x + 0.001
        });
        let front = remaining
            .iter()
            .map(|o| bounds(o))
            .filter(|(olo, ohi)| {
                olo.z < zhi + 0.001
                    && ohi.z > zlo - 0.001
                    && olo.y < hi.y + near
                    && ohi.y > lo.y - near
            })
            .map(|(olo, _)| olo.x)
            .fold(hi.x, f64::min);
        (!blocked).then(|| (hi.x - front + clearance).max(0.03))
    };
    let out = out_at(0.0).map(|dist| (2, vec![-Vector3::x() * dist]));
    let out_lift = out
        .as_ref()
        .map(|(_, pull)| (4, vec![pull[0], Vector3::z() * OUT_LIFT]));
    // The slant sweeps the z range from the box's own up to `SLANT_RISE` above it.
    let slant = out_at(0.0).zip(out_at(SLANT_RISE)).map(|(a, b)| {
        let dist = a.max(b).max(SLANT_RISE);
        let mut segments = vec![(Vector3::z() - Vector3::x()) * SLANT_RISE];
        if dist - SLANT_RISE > 1e-3 {
            segments.push(-Vector3::x() * (dist - SLANT_RISE));
        }
        segments.push(Vector3::z() * (OUT_LIFT - SLANT_RISE));
        (5, segments)
    });
    let lift_out = out_at(RETREAT_LIFT)
        .map(|dist| (3, vec![Vector3::z() * RETREAT_LIFT, -Vector3::x() * dist]));
    let order = match side {
        GraspSide::Top => [up, lift_out],
        GraspSide::Front => match face {
            FaceRetreat::OutThenUp => [out, up],
            FaceRetreat::LiftThenOut => [lift_out, out],
            FaceRetreat::OutThenLift => [out_lift, None],
            FaceRetreat::SlantOutThenLift => [slant, out_lift],
        },
        GraspSide::Left | GraspSide::Right => match face {
            FaceRetreat::OutThenLift => [out_lift, None],
            FaceRetreat::SlantOutThenLift => [slant, out_lift],
            FaceRetreat::OutThenUp | FaceRetreat::LiftThenOut => [up, out],
        },
    };
    order.into_iter().flatten().collect()
}

/// Run one spec end to end.
pub fn run(spec: &DepalSpec, opts: &DepalOptions) -> Result<DepalResult, DepalError> {
    Ok(DepalCell::new(spec, opts)?.run())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene_box(name: &str, x: f64, z: f64) -> SceneBox {
        SceneBox {
            name: name.into(),
            pallet: "rack".into(),
            size: Vector3::new(0.24, 0.4, 0.32),
            mass: 2.0,
            world_from_box: Isometry3::translation(x, 0.0, z),
            source: "test".into(),
        }
    }

    #[test]
    fn the_front_top_grasps_follow_the_centre_ones_with_the_block_on_the_face() {
        let spec = DepalSpec::BENCHMARK_CELL;
        let centre = DepalCell::new(&spec, &DepalOptions::default()).unwrap();
        let opts = DepalOptions {
            top_grasp: TopGrasp::CentreThenFront,
            ..DepalOptions::default()
        };
        let front = DepalCell::new(&spec, &opts).unwrap();
        let home = centre.home().unwrap();
        // A box of the top layer, whose top face is free.
        let top = centre
            .scene
            .boxes
            .iter()
            .max_by(|a, b| {
                a.world_from_box
                    .translation
                    .z
                    .total_cmp(&b.world_from_box.translation.z)
            })
            .unwrap();
        let a = centre.grasps(&centre.scene, top, GraspSide::Top, &home);
        let b = front.grasps(&front.scene, top, GraspSide::Top, &home);
        assert!(
            !a.is_empty() && b.len() > a.len(),
            "{} then {}",
            a.len(),
            b.len()
        );
        // The centre's candidates first, in the same order.
        assert!(a.iter().zip(&b).all(|(x, y)| x.q == y.q));
        // The others hold the box behind the TCP: its centre lies along world +x from the
        // TCP by the box's half depth less the block's half footprint.
        for g in &b[a.len()..] {
            let tcp_from_box = centre.gripper.flange_from_tcp.inverse() * g.flange_from_box;
            let off = tcp_from_box.translation.vector.xy().norm();
            assert!(
                off > 0.04 && off < top.size.x.max(top.size.y) / 2.0,
                "{off}"
            );
        }
        // Side faces get no extra point.
        let side = front.grasps(&front.scene, top, GraspSide::Front, &home);
        assert_eq!(
            side.len(),
            centre
                .grasps(&centre.scene, top, GraspSide::Front, &home)
                .len()
        );
    }

    #[test]
    fn a_front_grasp_lifts_then_pulls_out_or_pulls_out_never_straight_up_with_lift_then_out() {
        // A second-row box with the box behind it and nothing in front or above: every move is
        // open.
        let target = scene_box("target", 0.38, 0.16);
        let behind = scene_box("behind", 0.63, 0.16);
        let remaining = [&behind];
        let kinds = |front| -> Vec<u8> {
            retreat_moves(&target, &remaining, GraspSide::Front, 0.1, front)
                .into_iter()
                .map(|(k, _)| k)
                .collect()
        };
        assert_eq!(kinds(FaceRetreat::OutThenUp), vec![2, 1]);
        assert_eq!(kinds(FaceRetreat::LiftThenOut), vec![3, 2]);
        assert_eq!(kinds(FaceRetreat::OutThenLift), vec![4]);
        assert_eq!(kinds(FaceRetreat::SlantOutThenLift), vec![5, 4]);
        // The lift comes first, 2 cm up, then the pull-out: clear of the box behind by the
        // 10 cm clearance.
        let moves = retreat_moves(
            &target,
            &remaining,
            GraspSide::Front,
            0.1,
            FaceRetreat::LiftThenOut,
        );
        let (_, segments) = &moves[0];
        assert!((segments[0] - Vector3::z() * RETREAT_LIFT).norm() < 1e-12);
        assert!(
            (segments[1] + Vector3::x() * 0.1).norm() < 1e-9,
            "{:?}",
            segments[1]
        );
    }

    #[test]
    fn out_then_lift_pulls_out_then_lifts_and_never_lifts_a_face_grasp_where_it_stands() {
        let target = scene_box("target", 0.38, 0.16);
        let behind = scene_box("behind", 0.63, 0.16);
        let moves = retreat_moves(
            &target,
            &[&behind],
            GraspSide::Front,
            0.1,
            FaceRetreat::OutThenLift,
        );
        assert_eq!(moves.len(), 1);
        let (kind, segments) = &moves[0];
        assert_eq!(*kind, 4);
        assert!(
            (segments[0] + Vector3::x() * 0.1).norm() < 1e-9,
            "{segments:?}"
        );
        assert!((segments[1] - Vector3::z() * OUT_LIFT).norm() < 1e-12);
        // A box in front at its level blocks the pull-out, and nothing is left to try.
        let front = scene_box("front", 0.13, 0.16);
        assert!(
            retreat_moves(
                &target,
                &[&behind, &front],
                GraspSide::Front,
                0.1,
                FaceRetreat::OutThenLift
            )
            .is_empty()
        );
        // A box held by a side face is pulled out then lifted too, never lifted where it
        // stands; the thesis' retreats lift it first.
        for side in [GraspSide::Left, GraspSide::Right] {
            let moves = retreat_moves(&target, &[&behind], side, 0.1, FaceRetreat::OutThenLift);
            let kinds: Vec<u8> = moves.iter().map(|m| m.0).collect();
            assert_eq!(kinds, [4], "{side:?}");
            let moves = retreat_moves(&target, &[&behind], side, 0.1, FaceRetreat::OutThenUp);
            let kinds: Vec<u8> = moves.iter().map(|m| m.0).collect();
            assert_eq!(kinds, [1, 2], "{side:?}");
        }
    }

    #[test]
    fn a_box_held_by_a_side_face_hangs_its_far_end_down_and_a_top_held_box_stays() {
        // TCP 11 cm below the flange, z into the box; the box's centre 0.12 m further in.
        let flange_from_tcp = Isometry3::translation(0.0, 0.0, 0.11);
        let flange_from_box = Isometry3::translation(0.0, 0.0, 0.23);
        let angle = 5f64.to_radians();
        // Face grasp: the TCP's z is horizontal and world down is the TCP's +x.
        let hung = sagged(&flange_from_box, &flange_from_tcp, &Vector3::x(), angle);
        let c = hung.translation.vector;
        assert!((c.x - 0.12 * angle.sin()).abs() < 1e-12, "{c:?}");
        assert!((c.z - (0.11 + 0.12 * angle.cos())).abs() < 1e-12, "{c:?}");
        assert!((hung.rotation.angle() - angle).abs() < 1e-12);
        // Top grasp: down is the TCP's z, along the lever: nothing to turn.
        let top = sagged(&flange_from_box, &flange_from_tcp, &Vector3::z(), angle);
        assert_eq!(top, flange_from_box);
        assert_eq!(
            sagged(&flange_from_box, &flange_from_tcp, &Vector3::x(), 0.0),
            flange_from_box
        );
    }
}
