//! The palletwin scene as typed data: pallets, boxes and layer patterns, storage racks, the mobile
//! base and its mounts, the wheeled cart, fixtures, and the scenario file that names them all.
//!
//! SI units throughout (m, kg, rad). Poses are named `parent_from_child`.
//!
//! ```
//! let scenario = world::default_scenario().unwrap();
//! let scene = world::Scene::build(&scenario);
//! assert_eq!(scene.boxes.len(), 3);
//! ```

pub mod camera;
pub mod cell;
pub mod error;
pub mod geometry;
pub mod ids;
pub mod load;
pub mod scenario;
pub mod scene;
pub mod tamp;
mod validate;

pub use camera::{CameraConfig, CameraModel, CameraMountKind};
pub use cell::{
    BasePolicy, CartCellConfig, CartMount, CellConfig, DepositFixtureConfig, LooseBoxConfig,
    MobileMount, PegConfig, RackCellConfig, RackSize, SolidConfig, TableCellConfig,
};
pub use error::{Location, ScenarioError};
pub use geometry::{OrientedBox, PoseConfig, Shape};
pub use ids::{CupId, GripperId, RobotModelId};
pub use load::{BoxPlacement, LoadConfig, PalletConfig};
pub use scenario::{
    Backend, DEFAULT_SCENARIO_TOML, FieldProblem, GraspOffsetConfig, GraspOffsetMode,
    GripperConfig, RobotConfig, Scenario, ScenarioFile, SimConfig, default_scenario,
};
pub use scene::{Role, Scene, SceneBox, SceneObject};
pub use validate::OVERLAP_TOLERANCE;
