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
    /// Cell, with every cell default set.
    pub cell: CellConfig,
    /// Pallets.
    pub pallets: Vec<PalletConfig>,
    /// Pegs.
    pub pegs: Vec<PegConfig>,
    /// Deposit fixtures.
    pub deposits: Vec<DepositFixtureConfig>,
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
        let de = toml::Deserializer::parse(src).map_err(|e| toml_error(src, path, None, &e))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            let field = (field != ".").then_some(field);
            toml_error(src, path, field, e.inner())
        })
    }

    /// Read and parse a scenario file.
    pub fn read(path: &Path) -> Result<ScenarioFile, ScenarioError> {
        let src = read_text(path)?;
        ScenarioFile::parse(&src, path)
    }

    /// Fill in every default. Does not validate.
    pub fn resolve(self) -> Scenario {
        let gripper = self.gripper.unwrap_or(match self.cell {
            CellConfig::Rack(_) => GripperConfig {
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
            cart @ CellConfig::Cart(_) => cart,
        };
        let pegs = self.pegs.unwrap_or_else(|| default_pegs(&cell));
        let deposits = self.deposits.unwrap_or_else(|| default_deposits(&cell));
        Scenario {
            name: self.name,
            description: self.description,
            seed: self.seed,
            backend: self.backend,
            robot,
            gripper,
            cell,
            pallets,
            pegs,
            deposits,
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
            CellConfig::Cart(_) => None,
        }
    }

    /// The cart cell, if this is one.
    pub fn cart(&self) -> Option<&CartCellConfig> {
        match &self.cell {
            CellConfig::Cart(c) => Some(c),
            CellConfig::Rack(_) => None,
        }
    }
}

fn read_text(path: &Path) -> Result<String, ScenarioError> {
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

fn toml_error(src: &str, path: &Path, field: Option<String>, e: &toml::de::Error) -> ScenarioError {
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
        message.push_str(
            "; a scenario needs `name`, [robot] with `model`, and [cell.rack] or [cell.cart] (see scenarios/README.md)",
        );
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
            message = format!("{message} (at `{line}`)");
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
    /// Source pallet centre: beside the cart's long side, towards mount B.
    pub const SOURCE_PALLET: [f64; 3] = [0.55, -0.85, 0.0];
    /// Destination pallet centre: the opposite side.
    pub const DESTINATION_PALLET: [f64; 3] = [0.55, 0.85, 0.0];
    /// The three source boxes sit on the pallet's edge nearest the cart.
    pub const SOURCE_LAYER_OFFSET: [f64; 2] = [0.0, 0.35];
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
    }
}

fn default_pegs(cell: &CellConfig) -> Vec<PegConfig> {
    match cell {
        CellConfig::Rack(_) => Vec::new(),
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
        CellConfig::Rack(_) => Vec::new(),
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
    }
}
