//! palletwin's motion planning: the collision model of a robot, its end effector and a held box
//! against a `world::Scene` (a conservative fast stage of spheres against oriented boxes in a
//! grid, parry behind it for what the spheres cannot clear, every query able to name what
//! collided), and RRT-Connect in joint space with densely checked edges (a checked state's
//! clearance certifies its neighbours) and random shortcutting.
//!
//! ```
//! use plan::{CollisionModel, RrtConfig, RrtConnect};
//! use robots::{EndEffector, RobotModel};
//! use world::{GripperId, RobotModelId};
//!
//! let robot = RobotModel::load(RobotModelId::Ur10e).unwrap();
//! let gripper = EndEffector::new(GripperId::VacuumBlock, None);
//! let scene = world::Scene::build(&world::default_scenario().unwrap());
//! let model = CollisionModel::new(&robot, Some(&gripper), &scene, 0.01);
//! let home = RobotModelId::Ur10e.default_home();
//! assert!(!model.in_collision(&home), "{:?}", model.collisions(&home));
//! ```

pub mod cartesian;
pub mod collision;
pub mod constraint;
pub mod depal;
mod error;
pub mod rrt;
mod spheres;
pub mod tamp;
pub mod timing;

pub use cartesian::{LineConfig, check_line, line_states, straight_line};
pub use collision::{CollisionModel, FLOOR, HELD_BOX, HeldBox, SelfCollisionPairs, SphereModel};
pub use constraint::UprightConstraint;
pub use error::PlanError;
pub use rrt::{
    DEFAULT_MAX_SWEEP, EdgeValidation, JointPath, RoadTree, RrtConfig, RrtConnect, RrtStats,
};
pub use timing::{
    LimitKind, LimitViolation, Limits, TimingError, Trajectory, check_limits, check_velocities,
    time_parameterize,
};
