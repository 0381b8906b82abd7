//! Why a planning query failed.

use robots::Joints;

/// A motion query that produced no path, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A joint value is NaN or infinite, or a configuration parameter is out of range.
    #[error("bad input: {0}")]
    BadInput(String),
    /// The start is outside the joint limits.
    #[error("start {q:?} is outside the joint limits (joint {joint})")]
    StartOutOfLimits {
        /// The start.
        q: Joints,
        /// First offending joint (0-based).
        joint: usize,
    },
    /// The goal is outside the joint limits.
    #[error("goal {q:?} is outside the joint limits (joint {joint})")]
    GoalOutOfLimits {
        /// The goal.
        q: Joints,
        /// First offending joint (0-based).
        joint: usize,
    },
    /// The start configuration collides.
    #[error("start in collision: {pairs:?}")]
    StartInCollision {
        /// Every colliding pair (robot body, other).
        pairs: Vec<(String, String)>,
    },
    /// The goal configuration collides.
    #[error("goal in collision: {pairs:?}")]
    GoalInCollision {
        /// Every colliding pair (robot body, other).
        pairs: Vec<(String, String)>,
    },
    /// The start or goal breaks the path constraint.
    #[error("{which} tilts the held box {:.2} deg, more than the {:.2} deg allowed", tilt.to_degrees(), tolerance.to_degrees())]
    ConstraintViolated {
        /// `start` or `goal`.
        which: &'static str,
        /// Its tilt (rad).
        tilt: f64,
        /// The tolerance (rad).
        tolerance: f64,
    },
    /// A straight move has no IK solution part way.
    #[error("straight move unreachable at {:.0} % of its length", fraction * 100.0)]
    LineUnreachable {
        /// How far along (0-1).
        fraction: f64,
    },
    /// A straight move jumps between IK branches or crosses a singularity.
    #[error("straight move jumps {jump:.3} rad at {:.0} % of its length", fraction * 100.0)]
    LineBranchJump {
        /// How far along (0-1).
        fraction: f64,
        /// The joint jump (rad).
        jump: f64,
    },
    /// A straight move collides (or breaks the constraint).
    #[error("straight move blocked at {:.0} % of its length: {pairs:?}", fraction * 100.0)]
    LineBlocked {
        /// How far along (0-1).
        fraction: f64,
        /// What collides at the end of the blocked step (empty: the path constraint broke).
        pairs: Vec<(String, String)>,
    },
    /// The iteration budget ran out before the trees connected.
    #[error("no path within {iterations} iterations ({nodes} tree nodes)")]
    IterationsExhausted {
        /// Iterations run.
        iterations: usize,
        /// Nodes in both trees.
        nodes: usize,
    },
    /// The wall-clock budget ran out before the trees connected.
    #[error("no path within {seconds:.3} s ({iterations} iterations, {nodes} tree nodes)")]
    TimeExhausted {
        /// The budget (s).
        seconds: f64,
        /// Iterations run.
        iterations: usize,
        /// Nodes in both trees.
        nodes: usize,
    },
}
