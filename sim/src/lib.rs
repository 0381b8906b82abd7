//! palletwin's digital twin: a Rapier world with the cell from `world` (floor, racks, pallets,
//! mobile base or cart, peg, deposit fixture), dynamic cardboard boxes, the cobot as kinematic
//! links that follow a UR-like servo actuator, the vacuum gripper (seal, vacuum build-up,
//! compliant grasp joint, detachment, GCPi I/O) and the flange force-torque sensor. The twin
//! implements `robots::Robot`: controllers drive it exactly as they drive the real arm.
//!
//! The only crate that sees Rapier; its glam types are converted at this boundary.

pub mod camera;
mod convert;
pub mod ft;
pub mod suction;
mod twin;
pub mod virtual_ur;

pub use twin::{
    BOX_EDGE_RADIUS, BOX_RESTITUTION, BoxState, CARDBOARD_FRICTION, ContactPoint, Event, GRAVITY,
    PHYSICS_DT, Twin, WOOD_FRICTION,
};

/// What can go wrong building a twin.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The robot description could not be loaded.
    #[error(transparent)]
    Robot(#[from] robots::RobotsError),
    /// The twin cannot do what was asked in this cell.
    #[error("{0}")]
    Cell(String),
}
