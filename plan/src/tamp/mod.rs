//! Task and motion planning (thesis ch. 2): the symbolic states and actions of pick-and-place
//! problems over significant object poses, PROTAMP-RRT's probabilistic model and task planner,
//! the unified RRT of Algorithm 1, and a validator that replays solutions.

pub mod domain;
pub mod planet;
pub mod prob;
pub mod protamp;
pub mod state;
pub mod task;
pub mod tmrrt;
mod tree;
pub mod validate;

pub use domain::{
    APPROACH, Action, ActionKind, Approach, Domain, DomainOptions, Grasp, Hits, Location,
    POSE_CLEARANCE, TAMP_MARGIN,
};
pub use prob::{ProbModel, ProbParams, Sample};
pub use protamp::{ProtampConfig, SolvedAction, TampResult, solve};
pub use state::{Pair, SymState};
pub use task::{Strategy, TaskDomain, TaskOutcome, TaskPlan, TaskSearch};
pub use validate::{InvalidSolution, validate};

/// The three planners of thesis §2.3.4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PlannerKind {
    /// PROTAMP-RRT (thesis §2.2).
    Protamp,
    /// TM-RRT (Caccavale & Finzi 2022; finite symbolic space only).
    TmRrt,
    /// Planet (Thomason & Knepper 2019; finite symbolic space only).
    Planet,
}

impl PlannerKind {
    /// Every planner, in the thesis' order.
    pub const ALL: [PlannerKind; 3] = [
        PlannerKind::Protamp,
        PlannerKind::TmRrt,
        PlannerKind::Planet,
    ];

    /// Its CLI name.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Protamp => "protamp",
            PlannerKind::TmRrt => "tm-rrt",
            PlannerKind::Planet => "planet",
        }
    }

    /// Whether it can sample new significant poses (the unlimited symbolic space).
    pub fn samples_poses(self) -> bool {
        self == PlannerKind::Protamp
    }

    /// Run it with its default settings, `seed` and `time_limit`; `protamp` overrides
    /// PROTAMP-RRT's settings (its seed and time limit are replaced by these).
    pub fn solve(
        self,
        domain: &mut Domain,
        seed: u64,
        time_limit: std::time::Duration,
        protamp: ProtampConfig,
    ) -> TampResult {
        match self {
            PlannerKind::Protamp => solve(
                domain,
                &ProtampConfig {
                    seed,
                    time_limit,
                    ..protamp
                },
            ),
            PlannerKind::TmRrt => tmrrt::solve(
                domain,
                &tmrrt::TmRrtConfig {
                    seed,
                    time_limit,
                    ..Default::default()
                },
            ),
            PlannerKind::Planet => planet::solve(
                domain,
                &planet::PlanetConfig {
                    seed,
                    time_limit,
                    ..Default::default()
                },
            ),
        }
    }
}
