//! Replay a TAMP solution against a fresh collision world: every action applicable where it
//! is taken, every path continuous from q0 through each sub-goal, every state of every path
//! collision-free at 0.005 rad in its symbolic state, and the goal met at the end.

use robots::Joints;

use super::domain::{Domain, DomainOptions};
use super::protamp::SolvedAction;
use super::task::TaskDomain;

/// Why a solution is not valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidSolution {
    /// An action whose preconditions do not hold.
    #[error("action {index} ({name}) is not applicable in its state")]
    NotApplicable {
        /// Position in the solution.
        index: usize,
        /// Action name.
        name: String,
    },
    /// A path that does not start where the last one ended or does not end at q_end(a).
    #[error("action {index} ({name}): its path does not {which}")]
    Discontinuous {
        /// Position in the solution.
        index: usize,
        /// Action name.
        name: String,
        /// `start at the previous sub-goal` or `end at its sub-goal`.
        which: &'static str,
    },
    /// A colliding state.
    #[error("action {index} ({name}): state {state} of its path collides: {pairs:?}")]
    Collision {
        /// Position in the solution.
        index: usize,
        /// Action name.
        name: String,
        /// Index of the interpolated state.
        state: usize,
        /// What collides.
        pairs: Vec<(String, String)>,
    },
    /// The final state misses goal conditions.
    #[error("the final state misses {0} goal condition(s)")]
    GoalNotMet(usize),
}

fn close(a: &Joints, b: &Joints) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
}

/// Check `solution`, planned in `planned` (its locations, sampled ones included, are rebuilt
/// in a fresh world with margin `margin`).
pub fn validate(
    planned: &Domain,
    solution: &[SolvedAction],
    margin: f64,
) -> Result<(), InvalidSolution> {
    // Every free sub-goal, not the first `ik_per_grasp` nearest home: at a smaller margin a
    // solution nearer home can be free that was not when planning, and under the cap it
    // would push the planned one out of the fresh world's actions.
    let opts = DomainOptions {
        margin,
        ik_per_grasp: usize::MAX,
        ..planned.options()
    };
    let mut fresh = Domain::new(&planned.problem, opts, planned.finite())
        .expect("the robot loaded once already");
    for loc in planned.locations.iter().skip(fresh.locations.len()) {
        fresh.add_location(*loc);
    }
    debug_assert!(
        fresh
            .locations
            .iter()
            .zip(&planned.locations)
            .all(|(a, b)| a == b)
    );
    // The fresh world's actions are found by what they do, not by index: at margin 0 more
    // sub-goals are free of the environment, so the two lists differ.
    let same = |a: &crate::tamp::Action, b: &crate::tamp::Action| {
        std::mem::discriminant(&a.kind) == std::mem::discriminant(&b.kind)
            && a.object == b.object
            && a.from == b.from
            && a.to == b.to
            && a.grasp == b.grasp
            && a.q_end == b.q_end
    };
    let mut state = fresh.initial_state();
    let mut q = fresh.problem.home;
    for (index, step) in solution.iter().enumerate() {
        let name = step.name.clone();
        let planned_action = &planned.actions[step.action];
        let Some((action, next)) = (0..fresh.actions.len())
            .filter(|&j| same(&fresh.actions[j], planned_action))
            .find_map(|j| fresh.apply(j, &state).map(|n| (j, n)))
        else {
            return Err(InvalidSolution::NotApplicable { index, name });
        };
        let (first, last) = (step.path.first(), step.path.last());
        if !first.is_some_and(|p| close(p, &q)) {
            return Err(InvalidSolution::Discontinuous {
                index,
                name,
                which: "start at the previous sub-goal",
            });
        }
        let q_end = fresh.actions[action].q_end;
        if !last.is_some_and(|p| close(p, &q_end)) {
            return Err(InvalidSolution::Discontinuous {
                index,
                name,
                which: "end at its sub-goal",
            });
        }
        fresh.set_state(&state);
        let path = crate::JointPath {
            waypoints: step.path.clone(),
        };
        for (k, s) in path.interpolated(0.005).iter().enumerate() {
            if fresh.model().in_collision(s) {
                return Err(InvalidSolution::Collision {
                    index,
                    name,
                    state: k,
                    pairs: fresh.model().collisions(s),
                });
            }
        }
        state = next;
        q = q_end;
    }
    match fresh.unsatisfied(&state) {
        0 => Ok(()),
        n => Err(InvalidSolution::GoalNotMet(n)),
    }
}
