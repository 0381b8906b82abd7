//! Task and motion planning (thesis ch. 2): the symbolic states and actions of pick-and-place
//! problems over significant object poses, PROTAMP-RRT's probabilistic model and task planner,
//! the unified RRT of Algorithm 1, and a validator that replays solutions.

pub mod domain;
pub mod prob;
pub mod protamp;
pub mod state;
pub mod task;
pub mod tmrrt;
mod tree;
pub mod validate;

pub use domain::{
    APPROACH, Action, ActionKind, Approach, Domain, DomainOptions, Grasp, Hits, Location,
    TAMP_MARGIN,
};
pub use prob::{ProbModel, ProbParams, Sample};
pub use protamp::{ProtampConfig, SolvedAction, TampResult, solve};
pub use state::{Pair, SymState};
pub use task::{TaskDomain, TaskOutcome, TaskPlan, TaskSearch};
pub use validate::{InvalidSolution, validate};
