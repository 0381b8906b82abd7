//! palletwin's robots: the six cobots' descriptions (URDFs written by the project), kinematic
//! chains with FK and Jacobians, closed-form UR and numeric IK, the end effectors, and the
//! `Robot` trait that is the boundary between controllers and simulated or real arms.
//!
//! ```
//! use robots::{RobotModel, IkOptions};
//! let ur = RobotModel::load(world::RobotModelId::Ur10e).unwrap();
//! let q = [0.1, -1.2, 1.3, -1.6, -1.5, 0.4];
//! let pose = ur.flange_pose(&q);
//! let solutions = ur.ik_all(&pose, &IkOptions::default());
//! assert!(solutions.len() >= 1 && solutions.len() <= 8);
//! ```

pub mod actuator;
pub mod camera;
pub mod chain;
pub mod conformance;
pub mod dynamics;
mod error;
pub mod force;
pub mod gripper;
pub mod ik;
pub mod kinematic;
pub mod model;
pub mod robot;
pub mod ur;
mod urdf;

pub use camera::{DepthCamera, DepthFrame, DepthIntrinsics};
pub use chain::{
    ChainFrames, ChainJoint, ChainLink, CollisionShape, DOF, JointLimit, Joints, KinematicChain,
    LinkCollision, LinkInertial,
};
pub use error::{RobotError, RobotsError};
pub use force::{Admittance, ForceMode};
pub use gripper::{
    CupSpec, EndEffector, GripperPart, MountedCup, detected_box_pose, grasp_offsets,
    top_grasp_tcp_from_box,
};
pub use ik::{IkOptions, UrDh, pose_distance, wrap_pi};
pub use kinematic::{KinematicRobot, control_period, robot_spec};
pub use model::{
    Datasheet, IkSolver, LinkGeometry, ReachDefinition, RobotModel, hull_source, joint_distance,
    urdf_source,
};
pub use robot::{
    Command, Motion, Observation, Robot, RobotMode, RobotSpec, SafetyMode, Wrench, io,
};
pub use urdf::{BASE_LINK, FLANGE_LINK};

/// Parse URDF text into a chain (for tools and tests that check other descriptions).
pub fn parse_urdf_chain(xml: &str, source_name: &str) -> Result<KinematicChain, RobotsError> {
    urdf::parse_chain(xml, source_name)
}
