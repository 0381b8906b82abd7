//! The scenario file: parse, resolve every default, validate, write the resolved form back.
//!
//! Two types: [`ScenarioFile`] is what a file says (optional sections may be left out);
//! [`Scenario`] is the resolved, validated whole that the rest of palletwin consumes. A resolved
//! scenario written with [`Scenario::to_toml`] parses back to the same `Scenario`.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::cell::{
    CART_SIZE, CartCellConfig, CellConfig, DepositFixtureConfig, PegConfig, RackCellConfig,
};
use crate::error::{Location, ScenarioError, line_col};
use crate::geometry::PoseConfig;
use crate::ids::{CupId, GripperId, RobotModelId};
use crate::load::{CH4_EMPTY_BOX_MASS, EPAL_WIDTH, LoadConfig, PalletConfig, THESIS_CH4_BOX};
use crate::validate::Validator;

/// Where the controllers' `Robot` comes from.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Backend {
    /// The Rapier physics twin.
    #[default]
    Sim,
    /// Perfect servo tracking, no physics (for testing controllers and planners).
    Kinematic,
    /// A real (or virtual) UR controller over RTDE.
    Rtde {
        /// Host name or address.
        host: String,
        /// RTDE port (30004 on a UR).
        port: u16,
    },
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Backend::Sim => f.write_str("sim"),
            Backend::Kinematic => f.write_str("kinematic"),
            Backend::Rtde { host, port } => write!(f, "rtde://{host}:{port}"),
        }
    }
}

impl FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sim" => Ok(Backend::Sim),
            "kinematic" => Ok(Backend::Kinematic),
            _ => {
                let Some(rest) = s.strip_prefix("rtde://") else {
                    return Err(format!(
                        "unknown backend `{s}`; expected `sim`, `kinematic` or `rtde://HOST[:PORT]`"
                    ));
                };
                let (host, port) = match rest.rsplit_once(':') {
                    Some((h, p)) => (
                        h,
                        p.parse::<u16>().map_err(|_| {
                            format!("backend `{s}`: port `{p}` is not a number in 1-65535")
                        })?,
                    ),
                    None => (rest, 30004),
                };
                if host.is_empty() || port == 0 {
                    return Err(format!("backend `{s}`: expected `rtde://HOST[:PORT]`"));
                }
                Ok(Backend::Rtde {
                    host: host.to_string(),
                    port,
                })
            }
        }
    }
}

impl Serialize for Backend {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Backend {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The robot of the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Model id (`ur10e`, ...).
    pub model: RobotModelId,
    /// Joint positions at the start (rad). Default: the model's home pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub home: Option<[f64; 6]>,
}

impl RobotConfig {
    /// The start joint vector in force (rad).
    pub fn home(&self) -> [f64; 6] {
        self.home.unwrap_or_else(|| self.model.default_home())
    }
}

/// The end effector of the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    /// Gripper id.
    pub model: GripperId,
    /// Cup type (Schmalz PXT only). Default SPB1-50.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cup: Option<CupId>,
}

impl GripperConfig {
    /// The cup in force: the configured one, SPB1-50 on the PXT, none on the vacuum block.
    pub fn cup(&self) -> Option<CupId> {
        match self.model {
            GripperId::SchmalzPxt => Some(self.cup.unwrap_or(CupId::Spb1_50)),
            GripperId::VacuumBlock => self.cup,
        }
    }
}

/// Largest |x| and |y| of an explicit `[grasp_offset]` (m): above any Table 4.1 mean.
pub const GRASP_OFFSET_MAX_TRANSLATION: f64 = 0.05;
/// Largest |theta| of an explicit `[grasp_offset]` (rad, about 20 deg).
pub const GRASP_OFFSET_MAX_ROTATION: f64 = 0.35;

/// A thesis execution mode (§4.3.2, Table 4.1): empty (E) or heavy (H) box, grasped after automatic
/// object detection (DET) or attached to the gripper by hand (MAN).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GraspOffsetMode {
    /// Empty box, grasped after object detection.
    #[serde(rename = "e-det")]
    EDet,
    /// Heavy box, grasped after object detection.
    #[serde(rename = "h-det")]
    HDet,
    /// Empty box, attached by hand.
    #[serde(rename = "e-man")]
    EMan,
    /// Heavy box, attached by hand.
    #[serde(rename = "h-man")]
    HMan,
}

impl GraspOffsetMode {
    /// Every mode, in Table 4.1 order.
    pub const ALL: [GraspOffsetMode; 4] = [
        GraspOffsetMode::EDet,
        GraspOffsetMode::HDet,
        GraspOffsetMode::EMan,
        GraspOffsetMode::HMan,
    ];

    /// The id used in files.
    pub fn as_str(self) -> &'static str {
        match self {
            GraspOffsetMode::EDet => "e-det",
            GraspOffsetMode::HDet => "h-det",
            GraspOffsetMode::EMan => "e-man",
            GraspOffsetMode::HMan => "h-man",
        }
    }

    /// Whether the box is grasped where the camera detects it (DET): its offset is the outcome
    /// of the detection's error, not drawn. In the MAN modes the box was put into the gripper
    /// by hand and its offset is drawn ([`GraspOffsetMode::draw`]).
    pub fn grasps_after_detection(self) -> bool {
        matches!(self, GraspOffsetMode::EDet | GraspOffsetMode::HDet)
    }

    /// Mean in-hand translation of the mode (m), Table 4.1's ground truth.
    pub fn mean_translation(&self) -> f64 {
        match self {
            GraspOffsetMode::EDet => 0.00704,
            GraspOffsetMode::HDet => 0.00392,
            GraspOffsetMode::EMan => 0.02805,
            GraspOffsetMode::HMan => 0.03162,
        }
    }

    /// Mean in-hand rotation |theta| of the mode (rad), Table 4.1's ground truth (in deg there).
    pub fn mean_rotation(&self) -> f64 {
        let deg: f64 = match self {
            GraspOffsetMode::EDet => 0.55,
            GraspOffsetMode::HDet => 0.76,
            GraspOffsetMode::EMan => 6.17,
            GraspOffsetMode::HMan => 7.84,
        };
        deg.to_radians()
    }

    /// How much wider the mode's offsets spread along TCP x (the box's length) than along y:
    /// the ratio of the standard deviations. The thesis' Table 4.2 gives it for the manual
    /// modes: M1 (one contact that fixes y only) leaves the mean |x| (26.55 mm in E-MAN, 25.53 in
    /// H-MAN) and M2 (fixes x only) the mean |y| (9.46, 18.47 mm). Those four numbers are inputs
    /// of the twin, not outputs. The DET modes have no such data: 1 (and their offsets come from
    /// the twin's detection, not from a draw).
    pub fn axis_ratio(&self) -> f64 {
        match self {
            GraspOffsetMode::EMan => 26.55 / 9.46,
            GraspOffsetMode::HMan => 25.53 / 18.47,
            GraspOffsetMode::EDet | GraspOffsetMode::HDet => 1.0,
        }
    }

    /// Draw one offset `(x, y, theta)` (m, m, rad, TCP frame) with the mode's means: x and y
    /// independent normals whose standard deviations stand in [`GraspOffsetMode::axis_ratio`],
    /// scaled so the mean translation is Table 4.1's; |theta| half-normal with a random sign.
    /// Table 4.1 gives only means; the distributions are our choice.
    pub fn draw(&self, rng: &mut impl rand::Rng) -> (f64, f64, f64) {
        self.draw_widened(rng, (1.0, 1.0))
    }

    /// [`GraspOffsetMode::draw`] with the translation's and the rotation's spreads multiplied
    /// by `widen` (translation, rotation).
    fn draw_widened(&self, rng: &mut impl rand::Rng, widen: (f64, f64)) -> (f64, f64, f64) {
        use std::f64::consts::{FRAC_PI_2, TAU};
        // sqrt(-2 ln U) with U in (0, 1]: a unit Rayleigh draw.
        fn unit_rayleigh(rng: &mut impl rand::Rng) -> f64 {
            (-2.0 * (1.0 - rng.random::<f64>()).ln()).sqrt()
        }
        // Box-Muller: a unit Rayleigh radius at a uniform angle gives two independent normals.
        let (r, phi) = (unit_rayleigh(rng), TAU * rng.random::<f64>());
        let (nx, ny) = (r * phi.cos(), r * phi.sin());
        let k = self.axis_ratio();
        let sigma_x = widen.0 * self.mean_translation() / mean_norm_of_normals(1.0, 1.0 / k);
        // |N(0, sigma)| has mean sigma * sqrt(2/pi).
        let n = unit_rayleigh(rng) * (TAU * rng.random::<f64>()).cos();
        let theta = widen.1 * self.mean_rotation() * FRAC_PI_2.sqrt() * n.abs();
        let theta = if rng.random::<bool>() { theta } else { -theta };
        (sigma_x * nx, sigma_x / k * ny, theta)
    }

    /// How much wider than [`GraspOffsetMode::draw`]'s the spreads must be (translation,
    /// rotation) for the draws `holds` keeps to have the mode's Table 4.1 means: Table 4.1 gives
    /// the means of the offsets the thesis' boxes had, all of them held on every cup, so the
    /// draws a hold rejects must not pull the kept ones' means down. Found by a fixed-point
    /// iteration over a fixed set of 16 000 draws (its own seed, the same answer every call), each
    /// factor multiplied by its mean's shortfall, within 1 to 4. Where `holds` keeps too few
    /// large offsets for a mean to be reached, its factor stops at 4.
    pub fn widening_for(&self, holds: impl Fn((f64, f64, f64)) -> bool) -> (f64, f64) {
        use rand::SeedableRng;
        const DRAWS: usize = 16_000;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x0077_6964_656e);
        // Unit draws: scaling a draw's translation and rotation is the same as drawing with
        // the wider spreads.
        let unit: Vec<(f64, f64, f64)> = (0..DRAWS).map(|_| self.draw(&mut rng)).collect();
        // The targets are the set's own means, which estimate the mode's: the widening then
        // undoes the hold's cut alone (1 where `holds` keeps every draw), not the set's scatter.
        let n = DRAWS as f64;
        let target_t = unit.iter().map(|d| d.0.hypot(d.1)).sum::<f64>() / n;
        let target_r = unit.iter().map(|d| d.2.abs()).sum::<f64>() / n;
        let mut widen = (1.0, 1.0);
        for _ in 0..30 {
            let (mut kept, mut t, mut r) = (0usize, 0.0, 0.0);
            for &(x, y, theta) in &unit {
                let d = (x * widen.0, y * widen.0, theta * widen.1);
                if holds(d) {
                    kept += 1;
                    t += d.0.hypot(d.1);
                    r += d.2.abs();
                }
            }
            if kept == 0 {
                break;
            }
            let (t, r) = (t / kept as f64, r / kept as f64);
            let next = (
                (widen.0 * target_t / t).clamp(1.0, 4.0),
                (widen.1 * target_r / r).clamp(1.0, 4.0),
            );
            let settled =
                (next.0 / widen.0 - 1.0).abs() < 1e-4 && (next.1 / widen.1 - 1.0).abs() < 1e-4;
            widen = next;
            if settled {
                break;
            }
        }
        widen
    }
}

/// Mean length of `(sx * u, sy * v)` with `u`, `v` independent standard normals: the radius is
/// Rayleigh (mean sqrt(pi/2)) and the angle uniform, so the mean is sqrt(pi/2) times the mean
/// over the angle of sqrt(sx^2 cos^2 + sy^2 sin^2) (an elliptic integral, summed numerically).
fn mean_norm_of_normals(sx: f64, sy: f64) -> f64 {
    const STEPS: usize = 720;
    let sum: f64 = (0..STEPS)
        .map(|i| {
            let a = std::f64::consts::TAU * (i as f64 + 0.5) / STEPS as f64;
            ((sx * a.cos()).powi(2) + (sy * a.sin()).powi(2)).sqrt()
        })
        .sum();
    std::f64::consts::FRAC_PI_2.sqrt() * sum / STEPS as f64
}

impl fmt::Display for GraspOffsetMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The true in-hand displacement of a box once grasped (thesis ch. 4): given, or drawn from a
/// thesis execution mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum GraspOffsetConfig {
    /// A fixed offset in the gripper (TCP) frame.
    Fixed {
        /// m, along TCP x.
        x: f64,
        /// m, along TCP y.
        y: f64,
        /// rad, about TCP z.
        theta: f64,
    },
    /// Drawn at random with the statistics of a Table 4.1 mode ([`GraspOffsetMode::draw`]).
    Mode {
        /// The mode.
        mode: GraspOffsetMode,
    },
}

impl GraspOffsetConfig {
    /// The true offset of each box (scene order; `sizes` are the boxes' sizes) for a scenario
    /// seeded with `seed`: the same numbers for the twin that realises them and for a controller
    /// that only has the scenario (the RTDE backend). A drawn offset that `holds` rejects (a cup
    /// off the top face) is drawn again, up to 100 times: whoever displaced the box by hand in
    /// the thesis' manual modes kept it on all the cups. The draws are widened so that the kept
    /// ones have Table 4.1's means ([`GraspOffsetMode::widening_for`], per box size). Fixed offsets are used as given. The
    /// DET modes draw none (zero here): there the controller grasps where its camera detects the
    /// box, and the offset is whatever that detection's error makes it.
    pub fn offsets(
        config: Option<&GraspOffsetConfig>,
        seed: u64,
        sizes: &[nalgebra::Vector3<f64>],
        holds: impl Fn(&nalgebra::Vector3<f64>, (f64, f64, f64)) -> bool,
    ) -> Vec<(f64, f64, f64)> {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x0067_7261_7370);
        let mut widenings: Vec<(nalgebra::Vector3<f64>, (f64, f64))> = Vec::new();
        sizes
            .iter()
            .map(|size| match config {
                None => (0.0, 0.0, 0.0),
                Some(GraspOffsetConfig::Fixed { x, y, theta }) => (*x, *y, *theta),
                // The camera's detection gives these (`grasps_after_detection`).
                Some(GraspOffsetConfig::Mode { mode }) if mode.grasps_after_detection() => {
                    (0.0, 0.0, 0.0)
                }
                Some(GraspOffsetConfig::Mode { mode }) => {
                    let widen = match widenings.iter().find(|(s, _)| s == size) {
                        Some((_, w)) => *w,
                        None => {
                            let w = mode.widening_for(|d| holds(size, d));
                            widenings.push((*size, w));
                            w
                        }
                    };
                    let mut d = mode.draw_widened(&mut rng, widen);
                    for _ in 0..100 {
                        if holds(size, d) {
                            break;
                        }
                        d = mode.draw_widened(&mut rng, widen);
                    }
                    d
                }
            })
            .collect()
    }
}

/// What a `[grasp_offset]` table may hold; which form it is follows from the keys.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GraspOffsetFields {
    mode: Option<GraspOffsetMode>,
    x: Option<f64>,
    y: Option<f64>,
    theta: Option<f64>,
}

impl<'de> Deserialize<'de> for GraspOffsetConfig {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let f = GraspOffsetFields::deserialize(d)?;
        match f.mode {
            None => Ok(GraspOffsetConfig::Fixed {
                x: f.x.unwrap_or(0.0),
                y: f.y.unwrap_or(0.0),
                theta: f.theta.unwrap_or(0.0),
            }),
            Some(mode) => {
                let given = [("x", f.x), ("y", f.y), ("theta", f.theta)];
                match given.iter().find(|(_, v)| v.is_some()) {
                    None => Ok(GraspOffsetConfig::Mode { mode }),
                    // A shape error, so it surfaces at parse time; it still says how to mend it.
                    Some((key, _)) => Err(serde::de::Error::custom(format!(
                        "`mode` and `{key}` are both given; fix: either draw the offset from a \
                         thesis mode with `mode` alone, or give it with `x`, `y`, `theta` and no `mode`"
                    ))),
                }
            }
        }
    }
}

/// Physics settings of the Rapier twin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Solver substeps per 2 ms physics step (1-32).
    pub substeps: u32,
    /// Let resting boxes sleep (faster; a sleeping box wakes when touched).
    pub sleeping: bool,
    /// Distance (m) within which the solver already treats two solids as in contact
    /// (Rapier's speculative contacts). It must exceed what a solid travels in one 2 ms step;
    /// beyond the gaps between boxes it makes every pair of neighbours a contact pair for the
    /// solver and the narrow phase. Default: Rapier's 0.02 m.
    pub prediction_distance: f64,
    /// Payload configured on the robot's F/T compensation (kg, 0-50). `None`: the gripper's own
    /// mass, which only the sim crate knows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payload_mass: Option<f64>,
}

/// Default of [`SimConfig::substeps`].
pub const DEFAULT_SUBSTEPS: u32 = 4;
/// Valid [`SimConfig::substeps`], inclusive.
pub const SUBSTEPS_RANGE: (u32, u32) = (1, 32);
/// Default of [`SimConfig::prediction_distance`] (m): Rapier's.
pub const DEFAULT_PREDICTION_DISTANCE: f64 = 0.02;
/// Valid [`SimConfig::prediction_distance`] (m), inclusive: from what a box falling 1 m travels
/// in one step (9 mm at 4.4 m/s) divided by four, to five times the default.
pub const PREDICTION_DISTANCE_RANGE: (f64, f64) = (0.002, 0.1);
/// Largest [`SimConfig::payload_mass`] (kg).
pub const PAYLOAD_MASS_MAX: f64 = 50.0;

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            substeps: DEFAULT_SUBSTEPS,
            sleeping: true,
            prediction_distance: DEFAULT_PREDICTION_DISTANCE,
            payload_mass: None,
        }
    }
}

/// A scenario as written in a file: sections that the cell can provide may be left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name (recordings and reports are named after it).
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Seed of every random number generator in the run.
    #[serde(default)]
    pub seed: u64,
    /// Where the robot comes from.
    #[serde(default)]
    pub backend: Backend,
    /// The robot.
    pub robot: RobotConfig,
    /// The end effector; default by cell (rack: vacuum block, cart: Schmalz PXT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper: Option<GripperConfig>,
    /// The true in-hand offset of a grasped box; none when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_offset: Option<GraspOffsetConfig>,
    /// Physics settings; defaults when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim: Option<SimConfig>,
    /// The cell.
    pub cell: CellConfig,
    /// Pallets and their loads; default by cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pallets: Option<Vec<PalletConfig>>,
    /// Pegs; default by cell (cart: one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pegs: Option<Vec<PegConfig>>,
    /// Deposit fixtures; default by cell (cart: one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deposits: Option<Vec<DepositFixtureConfig>>,
    /// The depth camera; default by cell (cart: a D435 on the gripper, rack: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<crate::CameraConfig>,
}

/// A problem with one field, found by a check outside this crate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldProblem {
    /// Field path (`robot.home[2]`).
    pub field: String,
    /// What is wrong.
    pub message: String,
    /// How to mend it.
    pub fix: String,
}

/// A resolved, validated scenario: every default is filled in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Seed.
    pub seed: u64,
    /// Backend.
    pub backend: Backend,
    /// Robot, with `home` set.
    pub robot: RobotConfig,
    /// Gripper, with `cup` set on the PXT.
    pub gripper: GripperConfig,
    /// True in-hand offset of a grasped box; `None` when the file gives none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp_offset: Option<GraspOffsetConfig>,
    /// Physics settings.
    pub sim: SimConfig,
    /// Cell, with every cell default set.
    pub cell: CellConfig,
    /// Pallets.
    pub pallets: Vec<PalletConfig>,
    /// Pegs.
    pub pegs: Vec<PegConfig>,
    /// Deposit fixtures.
    pub deposits: Vec<DepositFixtureConfig>,
    /// The depth camera, if the cell has one, its pose filled in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<crate::CameraConfig>,
}

impl ScenarioFile {
    /// Parse a scenario file's text. `path` names it in errors.
    pub fn parse(src: &str, path: &Path) -> Result<ScenarioFile, ScenarioError> {
        if src.lines().all(|l| {
            let l = l.trim();
            l.is_empty() || l.starts_with('#')
        }) {
            return Err(ScenarioError::Empty {
                path: path.to_path_buf(),
            });
        }
        if is_tamp_problem(src) == Some(true) {
            return Err(ScenarioError::WrongKind {
                path: path.to_path_buf(),
                what: "a TAMP problem ([[object]], [[goal]])",
                expected: "a cell scenario",
                fix: "run it in physics with `palletwin run FILE`, or solve it with `palletwin tamp solve FILE`",
            });
        }
        parse_toml(src, path, SCENARIO_NEEDS)
    }

    /// Read and parse a scenario file.
    pub fn read(path: &Path) -> Result<ScenarioFile, ScenarioError> {
        let src = read_text(path)?;
        ScenarioFile::parse(&src, path)
    }

    /// Fill in every default. Does not validate.
    pub fn resolve(self) -> Scenario {
        let gripper = self.gripper.unwrap_or(match self.cell {
            CellConfig::Rack(_) | CellConfig::Table(_) => GripperConfig {
                model: GripperId::VacuumBlock,
                cup: None,
            },
            CellConfig::Cart(_) => GripperConfig {
                model: GripperId::SchmalzPxt,
                cup: None,
            },
        });
        let gripper = GripperConfig {
            cup: gripper.cup(),
            ..gripper
        };
        let robot = RobotConfig {
            home: Some(self.robot.home()),
            ..self.robot
        };
        let pallets = self.pallets.unwrap_or_else(|| default_pallets(&self.cell));
        let cell = match self.cell {
            CellConfig::Rack(rack) => {
                // The deposit default stands a box of the load's height on the base top.
                let deposit = rack.deposit(crate::load::first_box_height(&pallets));
                CellConfig::Rack(RackCellConfig {
                    y: Some(rack.y()),
                    deposit: Some(deposit),
                    ..rack
                })
            }
            other => other,
        };
        let pegs = self.pegs.unwrap_or_else(|| default_pegs(&cell));
        let deposits = self.deposits.unwrap_or_else(|| default_deposits(&cell));
        let camera = match self.camera {
            Some(c) => Some(c.resolved()),
            None => matches!(cell, CellConfig::Cart(_)).then(crate::CameraConfig::eye_in_hand_d435),
        };
        Scenario {
            name: self.name,
            description: self.description,
            seed: self.seed,
            backend: self.backend,
            robot,
            gripper,
            grasp_offset: self.grasp_offset,
            sim: self.sim.unwrap_or_default(),
            cell,
            pallets,
            pegs,
            deposits,
            camera,
        }
    }

    /// The file form as TOML (what the file said, re-serialized).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string_pretty(self)
    }
}

impl Scenario {
    /// Parse, resolve and validate a scenario from text. `path` names it in errors.
    pub fn from_toml_str(src: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let scenario = ScenarioFile::parse(src, path)?.resolve();
        Validator::new(src, path).validate(&scenario)?;
        Ok(scenario)
    }

    /// Read, parse, resolve and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        Scenario::load_with(path, |_| Ok(()))
    }

    /// Like [`Scenario::load`], plus checks a higher crate owns (joint limits of the robot
    /// model, say). `extra` returns the offending field path, what is wrong and the fix; the
    /// error is reported with the file's line like every other validation error.
    pub fn load_with(
        path: &Path,
        extra: impl FnOnce(&Scenario) -> Result<(), FieldProblem>,
    ) -> Result<Scenario, ScenarioError> {
        let src = read_text(path)?;
        let scenario = Scenario::from_toml_str(&src, path)?;
        extra(&scenario)
            .map_err(|p| Validator::new(&src, path).invalid(&p.field, p.message, p.fix))?;
        Ok(scenario)
    }

    /// The resolved form as TOML; it parses back to the same scenario.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string_pretty(self)
    }

    /// The rack cell, if this is one.
    pub fn rack(&self) -> Option<&RackCellConfig> {
        match &self.cell {
            CellConfig::Rack(r) => Some(r),
            _ => None,
        }
    }

    /// The cart cell, if this is one.
    pub fn cart(&self) -> Option<&CartCellConfig> {
        match &self.cell {
            CellConfig::Cart(c) => Some(c),
            _ => None,
        }
    }
}

pub(crate) fn read_text(path: &Path) -> Result<String, ScenarioError> {
    let bytes = std::fs::read(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let valid = String::from_utf8_lossy(&e.as_bytes()[..offset]).into_owned();
        ScenarioError::NotText {
            path: path.to_path_buf(),
            line_col: line_col(&valid, offset),
            offset,
        }
    })
}

/// What a scenario file must hold (appended to a missing-field error).
const SCENARIO_NEEDS: &str = "a scenario needs `name`, [robot] with `model`, and [cell.rack] or [cell.cart] (see scenarios/README.md)";

/// Parse TOML text into `T`, with errors that name the file, the line and the field;
/// `needs` says what a file of this kind must hold (appended to a missing top-level field).
/// Which kind of file `src` is by its top-level tables: `Some(true)` a TAMP problem
/// (`[[object]]`, `[[goal]]`, `[[obstacle]]`), `Some(false)` a cell scenario (`[cell]`,
/// `[[pallets]]`), `None` neither or not TOML.
pub(crate) fn is_tamp_problem(src: &str) -> Option<bool> {
    let table: toml::Table = src.parse().ok()?;
    let has = |k: &str| table.contains_key(k);
    if has("object") || has("goal") || has("obstacle") {
        Some(true)
    } else if has("cell") || has("pallets") {
        Some(false)
    } else {
        None
    }
}

pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    src: &str,
    path: &Path,
    needs: &str,
) -> Result<T, ScenarioError> {
    let de = toml::Deserializer::parse(src).map_err(|e| toml_error(src, path, None, &e, needs))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let field = (field != ".").then_some(field);
        toml_error(src, path, field, e.inner(), needs)
    })
}

fn toml_error(
    src: &str,
    path: &Path,
    field: Option<String>,
    e: &toml::de::Error,
    needs: &str,
) -> ScenarioError {
    // toml's own message can span lines; keep one line.
    let mut message = e
        .message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    let missing_top_level = field.is_none() && message.starts_with("missing field");
    // A missing top-level field has no place in the file: say what to add instead.
    let line_col = if missing_top_level {
        None
    } else {
        e.span().map(|s| line_col(src, s.start))
    };
    if missing_top_level {
        message.push_str("; ");
        message.push_str(needs);
    } else if message.contains("wanted exactly 1 element") {
        message = "a scenario has exactly one cell: either [cell.rack] or [cell.cart]".into();
    } else if let Some(span) = e.span() {
        // Quote the line so messages such as `duplicate key` say which one.
        // `get` rather than indexing: a span off a char boundary must not panic.
        let (before, after) = (
            src.get(..span.start).unwrap_or(""),
            src.get(span.start..).unwrap_or(""),
        );
        let line = before.rsplit('\n').next().unwrap_or("").to_string()
            + after.split('\n').next().unwrap_or("");
        let line = line.trim();
        if !line.is_empty() && line.len() <= 80 {
            // The fix, if a deserializer gave one, stays last as in validation errors.
            message = match message.split_once("; fix: ") {
                Some((what, fix)) => format!("{what} (at `{line}`); fix: {fix}"),
                None => format!("{message} (at `{line}`)"),
            };
        }
    }
    ScenarioError::Parse {
        location: Location {
            path: PathBuf::from(path),
            line_col,
            field,
        },
        message,
    }
}

/// Where the ch. 4 cell puts things, in the cart frame (origin on the floor under the cart
/// centre). The thesis gives no drawing with dimensions: these are a reconstruction that keeps
/// every box within the UR10e's reach from mount B and leaves room to turn a box around the peg.
mod cart_layout {
    /// Source pallet centre: beside the cart's long side, towards mount B. At x = 0.55 the far
    /// box's place pose (the mirror image of its pick, but with the shoulder offset on the other
    /// side) dropped the upper arm into the cart top; 0.50 leaves it clear.
    pub const SOURCE_PALLET: [f64; 3] = [0.50, -0.85, 0.0];
    /// Destination pallet centre: the opposite side.
    pub const DESTINATION_PALLET: [f64; 3] = [0.50, 0.85, 0.0];
    /// The three source boxes sit on the pallet's edge nearest the cart.
    pub const SOURCE_LAYER_OFFSET: [f64; 2] = [0.0, 0.0];
    /// Gap between the three source boxes (m).
    pub const SOURCE_GAP: f64 = 0.05;
    /// Peg on the cart top, between the robot and the deposit fixture.
    pub const PEG: [f64; 2] = [-0.05, 0.18];
    /// Deposit fixture centre on the cart top.
    pub const DEPOSIT: [f64; 2] = [-0.33, -0.1];
    /// Clearance of the deposit fixture around the box footprint (m, per side).
    pub const DEPOSIT_CLEARANCE: f64 = 0.0025;
}

fn cart_pose(cart: &CartCellConfig, xyz: [f64; 3]) -> PoseConfig {
    let world = cart.pose.isometry() * PoseConfig::at(xyz).isometry();
    let (r, p, y) = world.rotation.euler_angles();
    PoseConfig {
        xyz: world.translation.vector.into(),
        rpy: [r, p, y],
    }
}

fn default_pallets(cell: &CellConfig) -> Vec<PalletConfig> {
    match cell {
        CellConfig::Rack(rack) => vec![PalletConfig::epal(
            "rack",
            // Pallet length (1.2 m) across the rack opening, width (1.0 m) into the rack.
            PoseConfig::at_yaw([EPAL_WIDTH / 2.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2),
            Some(LoadConfig::thesis_ch1(rack.pallet.layers())),
        )],
        CellConfig::Cart(cart) => {
            let source_load = LoadConfig {
                box_size: THESIS_CH4_BOX,
                box_mass: CH4_EMPTY_BOX_MASS,
                turned: false,
                columns: 3,
                rows: 1,
                layers: 1,
                gap: cart_layout::SOURCE_GAP,
                offset: cart_layout::SOURCE_LAYER_OFFSET,
            };
            vec![
                PalletConfig::epal(
                    "source",
                    cart_pose(cart, cart_layout::SOURCE_PALLET),
                    Some(source_load),
                ),
                PalletConfig::epal(
                    "destination",
                    cart_pose(cart, cart_layout::DESTINATION_PALLET),
                    None,
                ),
            ]
        }
        CellConfig::Table(_) => Vec::new(),
    }
}

fn default_pegs(cell: &CellConfig) -> Vec<PegConfig> {
    match cell {
        CellConfig::Rack(_) | CellConfig::Table(_) => Vec::new(),
        CellConfig::Cart(cart) => {
            let [x, y] = cart_layout::PEG;
            vec![PegConfig {
                name: "peg".into(),
                radius: 0.015,
                height: 0.25,
                pose: cart_pose(cart, [x, y, CART_SIZE[2]]),
            }]
        }
    }
}

fn default_deposits(cell: &CellConfig) -> Vec<DepositFixtureConfig> {
    match cell {
        CellConfig::Rack(_) | CellConfig::Table(_) => Vec::new(),
        CellConfig::Cart(cart) => {
            let [x, y] = cart_layout::DEPOSIT;
            let c = 2.0 * cart_layout::DEPOSIT_CLEARANCE;
            vec![DepositFixtureConfig {
                name: "deposit".into(),
                inner_size: [THESIS_CH4_BOX[0] + c, THESIS_CH4_BOX[1] + c],
                wall_height: 0.03,
                wall_thickness: 0.01,
                pose: cart_pose(cart, [x, y, CART_SIZE[2]]),
            }]
        }
    }
}

/// The scenario compiled into `palletwin` as the default: the ch. 4 cart cell with a UR10e.
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../../scenarios/default.toml");

/// The default scenario, resolved.
pub fn default_scenario() -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(DEFAULT_SCENARIO_TOML, Path::new("scenarios/default.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backends_parse_and_print() {
        assert_eq!("sim".parse::<Backend>().unwrap(), Backend::Sim);
        assert_eq!(
            "rtde://10.0.0.2".parse::<Backend>().unwrap(),
            Backend::Rtde {
                host: "10.0.0.2".into(),
                port: 30004
            }
        );
        let b: Backend = "rtde://localhost:40004".parse().unwrap();
        assert_eq!(b.to_string(), "rtde://localhost:40004");
        assert!("rtde://host:99999".parse::<Backend>().is_err());
        assert!("gazebo".parse::<Backend>().unwrap_err().contains("rtde://"));
    }

    #[test]
    fn default_scenario_resolves_and_round_trips() {
        let s = default_scenario().unwrap();
        assert_eq!(s.robot.model, RobotModelId::Ur10e);
        assert_eq!(s.gripper.model, GripperId::SchmalzPxt);
        assert_eq!(s.pallets.len(), 2);
        assert_eq!(s.pegs.len(), 1);
        let text = s.to_toml().unwrap();
        let back = Scenario::from_toml_str(&text, Path::new("resolved.toml")).unwrap();
        assert_eq!(back, s);
        assert_eq!(s.grasp_offset, None);
        assert_eq!(s.sim, SimConfig::default());
    }

    fn cart_with(extra: &str) -> Result<Scenario, ScenarioError> {
        let src = format!("{DEFAULT_SCENARIO_TOML}\n{extra}");
        Scenario::from_toml_str(&src, Path::new("inline.toml"))
    }

    fn round_trips(s: &Scenario) {
        let text = s.to_toml().unwrap();
        let back = Scenario::from_toml_str(&text, Path::new("resolved.toml"))
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(&back, s, "{text}");
    }

    #[test]
    fn grasp_offset_and_sim_tables_resolve_and_round_trip() {
        let fixed = cart_with("[grasp_offset]\nx = 0.006\ny = -0.004\ntheta = 0.01\n").unwrap();
        assert_eq!(
            fixed.grasp_offset,
            Some(GraspOffsetConfig::Fixed {
                x: 0.006,
                y: -0.004,
                theta: 0.01
            })
        );
        round_trips(&fixed);
        let partial = cart_with("[grasp_offset]\ntheta = 0.01\n").unwrap();
        assert_eq!(
            partial.grasp_offset,
            Some(GraspOffsetConfig::Fixed {
                x: 0.0,
                y: 0.0,
                theta: 0.01
            })
        );
        for mode in GraspOffsetMode::ALL {
            let s = cart_with(&format!("[grasp_offset]\nmode = \"{mode}\"\n")).unwrap();
            assert_eq!(s.grasp_offset, Some(GraspOffsetConfig::Mode { mode }));
            round_trips(&s);
        }
        let sim =
            cart_with("[sim]\nsubsteps = 8\npayload_mass = 30.0\nprediction_distance = 0.004\n")
                .unwrap();
        assert_eq!(
            sim.sim,
            SimConfig {
                substeps: 8,
                sleeping: true,
                prediction_distance: 0.004,
                payload_mass: Some(30.0)
            }
        );
        round_trips(&sim);
        let both =
            cart_with("[grasp_offset]\nmode = \"h-man\"\n[sim]\nsleeping = false\n").unwrap();
        assert!(!both.sim.sleeping);
        round_trips(&both);
    }

    #[test]
    fn the_camera_table_resolves_by_cell_and_round_trips() {
        use crate::{CameraConfig, CameraModel, CameraMountKind};
        // A cart cell carries the prototype's eye-in-hand D435 unless the file says otherwise.
        let default = cart_with("").unwrap();
        assert_eq!(default.camera, Some(CameraConfig::eye_in_hand_d435()));
        round_trips(&default);
        let oak = cart_with("[camera]\nmodel = \"oak-d-pro\"\n").unwrap();
        let c = oak.camera.unwrap();
        assert_eq!(
            (c.model, c.mount),
            (CameraModel::OakDPro, CameraMountKind::Flange)
        );
        assert_eq!(c.pose, Some(CameraConfig::EYE_IN_HAND_POSE));
        round_trips(&oak);
        let fixed = cart_with(
            "[camera]\nmodel = \"d435\"\nmount = \"fixed\"\npose = { xyz = [1.0, 0.0, 2.0], rpy = [3.14159, 0.0, 0.0] }\n",
        )
        .unwrap();
        assert_eq!(fixed.camera.unwrap().mount, CameraMountKind::Fixed);
        round_trips(&fixed);
        // A rack cell has none.
        let rack = Scenario::from_toml_str(
            include_str!("../../scenarios/rack-low.toml"),
            Path::new("r.toml"),
        )
        .unwrap();
        assert_eq!(rack.camera, None);
    }

    #[test]
    fn bad_camera_tables_name_the_field() {
        let cases = [
            ("[camera]\nmodel = \"kinect\"\n", "camera.model"),
            (
                "[camera]\nmodel = \"d435\"\nmount = \"fixed\"\n",
                "field `camera.pose`",
            ),
            (
                "[camera]\nmodel = \"d435\"\npose = { xyz = [nan, 0.0, 0.0] }\n",
                "field `camera.pose`",
            ),
            (
                "[camera]\nmodel = \"d435\"\nfps = 30\n",
                "unknown field `fps`",
            ),
        ];
        for (extra, expect) in cases {
            let e = cart_with(extra).unwrap_err().to_string();
            assert!(e.contains(expect), "{extra}: `{expect}` not in {e}");
            assert!(e.starts_with("inline.toml:"), "{extra}: {e}");
        }
        // The DET modes look before they pick: a cell without a camera cannot run them.
        let e = Scenario::from_toml_str(
            &format!(
                "{}\n[grasp_offset]\nmode = \"e-det\"\n",
                include_str!("../../scenarios/rack-low.toml")
            ),
            Path::new("r.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("grasp_offset.mode") && e.contains("no camera"),
            "{e}"
        );
    }

    #[test]
    fn bad_grasp_offset_and_sim_tables_name_the_field() {
        let cases = [
            (
                "[grasp_offset]\nmode = \"e-det\"\nx = 0.01\n",
                "`mode` and `x`",
            ),
            ("[grasp_offset]\nmode = \"x-det\"\n", "grasp_offset.mode"),
            ("[grasp_offset]\nx = 0.2\n", "field `grasp_offset.x`"),
            ("[grasp_offset]\ny = nan\n", "field `grasp_offset.y`"),
            (
                "[grasp_offset]\ntheta = -0.5\n",
                "field `grasp_offset.theta`",
            ),
            ("[grasp_offset]\nz = 0.0\n", "unknown field `z`"),
            ("[sim]\nsubsteps = 0\n", "field `sim.substeps`"),
            ("[sim]\nsubsteps = 33\n", "field `sim.substeps`"),
            (
                "[sim]\nprediction_distance = 0.0\n",
                "field `sim.prediction_distance`",
            ),
            (
                "[sim]\nprediction_distance = nan\n",
                "field `sim.prediction_distance`",
            ),
            ("[sim]\npayload_mass = 60.0\n", "field `sim.payload_mass`"),
            ("[sim]\npayload_mass = -1.0\n", "field `sim.payload_mass`"),
        ];
        for (extra, expect) in cases {
            let e = cart_with(extra).unwrap_err().to_string();
            assert!(e.contains(expect), "{extra}: `{expect}` not in {e}");
            assert!(e.starts_with("inline.toml:"), "{extra}: {e}");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
        let e = cart_with("[grasp_offset]\nx = 0.2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fix:"), "{e}");
        // The parse-time conflict keeps its fix last, after the quoted line.
        let e = cart_with("[grasp_offset]\nmode = \"e-det\"\ntheta = 0.0\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("field `grasp_offset`: `mode` and `theta`"),
            "{e}"
        );
        assert!(e.contains("(at `[grasp_offset]`); fix: "), "{e}");
    }

    #[test]
    fn a_30_kg_box_is_valid() {
        let s = cart_with(
            "[[pallets]]\nname = \"p\"\npose = { xyz = [0.55, -0.85, 0.0] }\n\
             [[pallets.boxes]]\nsize = [0.4, 0.3, 0.3]\nmass = 30.0\n\
             pose = { xyz = [0.0, 0.0, 0.294] }\n",
        )
        .unwrap();
        assert_eq!(s.pallets[0].boxes[0].mass, 30.0);
    }

    #[test]
    fn kept_offsets_have_the_table_4_1_means_where_a_hold_rejects_large_ones() {
        // A hold that rejects about a tenth of the unwidened manual draws.
        let holds = |_: &nalgebra::Vector3<f64>, (x, y, t): (f64, f64, f64)| {
            x.abs() <= 0.06 && y.abs() <= 0.045 && t.abs() <= 0.3
        };
        let sizes = vec![nalgebra::Vector3::new(0.315, 0.23, 0.2); 20_000];
        for mode in [GraspOffsetMode::EMan, GraspOffsetMode::HMan] {
            let widen = mode.widening_for(|d| holds(&sizes[0], d));
            assert!(widen.0 > 1.05, "{mode}: {widen:?}");
            let config = GraspOffsetConfig::Mode { mode };
            let kept = GraspOffsetConfig::offsets(Some(&config), 3, &sizes, holds);
            assert!(kept.iter().all(|&d| holds(&sizes[0], d)));
            let n = kept.len() as f64;
            let t = kept.iter().map(|d| d.0.hypot(d.1)).sum::<f64>() / n;
            let r = kept.iter().map(|d| d.2.abs()).sum::<f64>() / n;
            let close = |got: f64, want: f64| (got / want - 1.0).abs() < 0.03;
            assert!(close(t, mode.mean_translation()), "{mode}: {t}");
            assert!(close(r, mode.mean_rotation()), "{mode}: {r}");
        }
        // A hold that keeps everything widens nothing.
        assert_eq!(GraspOffsetMode::EMan.widening_for(|_| true), (1.0, 1.0));
    }

    #[test]
    fn mode_draws_reproduce_the_table_4_1_means() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        for mode in GraspOffsetMode::ALL {
            let (mut t, mut r, mut positive) = (0.0, 0.0, 0);
            let (mut ax, mut ay) = (0.0, 0.0);
            for _ in 0..n {
                let (x, y, theta) = mode.draw(&mut rng);
                t += x.hypot(y);
                r += theta.abs();
                positive += usize::from(theta > 0.0);
                ax += x.abs();
                ay += y.abs();
            }
            let (t, r) = (t / n as f64, r / n as f64);
            let close = |got: f64, want: f64| (got / want - 1.0).abs() < 0.03;
            assert!(close(t, mode.mean_translation()), "{mode}: {t}");
            // Mean |x| over mean |y| is the ratio of the normals' deviations.
            assert!(close(ax / ay, mode.axis_ratio()), "{mode}: {}", ax / ay);
            assert!(close(r, mode.mean_rotation()), "{mode}: {r}");
            assert!(
                (positive as f64 / n as f64 - 0.5).abs() < 0.02,
                "{mode}: sign"
            );
        }
        assert!((GraspOffsetMode::HMan.mean_rotation() - 7.84f64.to_radians()).abs() < 1e-15);
        assert_eq!(GraspOffsetMode::EMan.mean_translation(), 0.02805);
    }
}
