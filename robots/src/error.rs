//! Errors of the robots crate.

/// What can go wrong loading a robot description or solving its kinematics.
#[derive(Debug, thiserror::Error)]
pub enum RobotsError {
    /// A URDF could not be parsed or does not describe a 6-axis chain palletwin can use.
    #[error("{source_name}: {message}")]
    Urdf {
        /// The file (or embedded description) it came from.
        source_name: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A URDF file could not be read.
    #[error("{path}: cannot read the URDF: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        source: std::io::Error,
    },
}

/// What can go wrong driving a `Robot`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The command cannot be executed as given (non-finite numbers, wrong mode).
    #[error("invalid command: {0}")]
    InvalidCommand(String),
    /// The robot stopped itself (a protective stop: collision, limit violation).
    #[error("protective stop: {0}")]
    ProtectiveStop(String),
    /// The link to the controller is lost or broke the protocol.
    #[error("link to the robot lost: {0}")]
    Link(String),
    /// The controller drives another robot than the one asked for (model or series).
    #[error("the controller is not this robot: {0}")]
    Mismatch(String),
    /// A numerical blow-up (NaN or runaway state) in a simulated backend.
    #[error("simulation diverged: {0}")]
    Diverged(String),
}
