//! PROTAMP-RRT's task planner (thesis §2.2.3): best-first search over symbolic states for the
//! action sequence alpha that reaches the goal with the highest P(alpha) = prod P(a_i | s_i-1),
//! expanding the node with the highest F = P(alpha') H(s), H(s) = P_H^U(s) (U: unsatisfied goal
//! conditions). Bounded by a previous plan's probability: a partial plan below it is pruned.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use super::prob::ProbModel;
use super::state::SymState;

/// What the task planner needs of a problem.
pub trait TaskDomain {
    /// Every action applicable in `s` and the state it leads to, appended to `out` in a fixed
    /// order (the search is deterministic).
    fn successors(&self, s: &SymState, out: &mut Vec<(usize, SymState)>);
    /// Goal conditions `s` violates.
    fn unsatisfied(&self, s: &SymState) -> usize;
    /// A necessary condition for a plan from `s` to exist, cheap to test (false: no plan, the
    /// search is skipped). The default claims nothing.
    fn may_reach_goal(&self, _s: &SymState) -> bool {
        true
    }
}

/// Which search the task planner runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Strategy {
    /// The thesis' A*-like best-first search: the first goal state it expands.
    BestFirst,
    /// Best-first with depth-first dives (beyond the thesis, issue item 7): from every node
    /// taken from the open list a depth-first search, most promising child first, runs to a
    /// goal (or 2000 expansions), backtracking out of dead ends; what it leaves is queued; a plan found so far prunes every partial plan no more probable
    /// than it. It stops on the A* criterion (no open node's F above the best plan's
    /// probability), returning what A* would, or, at the node limit, with the best plan
    /// found: bounded memory, and a plan from the first dive on.
    #[default]
    Hybrid,
}

/// A task plan.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskPlan {
    /// a_1 .. a_n.
    pub actions: Vec<usize>,
    /// s_0 .. s_n.
    pub states: Vec<SymState>,
    /// P(alpha) when it was found.
    pub probability: f64,
}

/// Settings of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSearch {
    /// A priori probability of an action in the heuristic.
    pub p_h: f64,
    /// Search nodes allowed before giving up (the thesis' A* ran out of 32 GB at 8 objects);
    /// the hybrid search returns its best plan there.
    pub max_nodes: usize,
    /// Bytes the search may hold ([`TaskStats::bytes`]) before it stops and says it ran out
    /// of memory; None: no bound but `max_nodes`.
    pub max_bytes: Option<usize>,
    /// The search.
    pub strategy: Strategy,
}

/// How a search ended.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskOutcome {
    /// The best plan found.
    Plan(TaskPlan),
    /// No plan with a nonzero probability (or above the bound).
    NoPlan,
    /// `max_nodes` reached first.
    NodeLimit,
    /// `max_bytes` reached first (the bytes held are in the stats).
    OutOfMemory,
}

/// Search effort.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TaskStats {
    /// Nodes created.
    pub nodes: usize,
    /// Nodes expanded.
    pub expanded: usize,
    /// Bytes the search held at its end (node arena, open list, duplicate table; an estimate
    /// from their sizes, allocator overhead left out).
    pub bytes: usize,
}

struct Open {
    f: f64,
    order: usize,
    node: usize,
}

impl PartialEq for Open {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Open {
    /// Highest F first; on ties the earlier node (deterministic).
    fn cmp(&self, o: &Self) -> Ordering {
        self.f
            .total_cmp(&o.f)
            .then_with(|| o.order.cmp(&self.order))
    }
}

struct Node {
    state: SymState,
    parent: Option<usize>,
    action: usize,
    p: f64,
}

/// Search from `s0` for the most probable plan under `model`; with `bound`, partial plans less
/// probable than it are pruned.
pub fn plan(
    domain: &impl TaskDomain,
    model: &ProbModel,
    s0: &SymState,
    search: &TaskSearch,
    bound: Option<f64>,
) -> (TaskOutcome, TaskStats) {
    if !domain.may_reach_goal(s0) {
        return (TaskOutcome::NoPlan, TaskStats::default());
    }
    match search.strategy {
        Strategy::BestFirst => best_first(domain, model, s0, search, bound),
        Strategy::Hybrid => hybrid(domain, model, s0, search, bound),
    }
}

/// The plan that ends at `node`.
fn plan_to(nodes: &[Node], node: usize) -> TaskPlan {
    let mut actions = Vec::new();
    let mut states = vec![nodes[node].state.clone()];
    let mut i = node;
    while let Some(parent) = nodes[i].parent {
        actions.push(nodes[i].action);
        states.push(nodes[parent].state.clone());
        i = parent;
    }
    actions.reverse();
    states.reverse();
    TaskPlan {
        actions,
        states,
        probability: nodes[node].p,
    }
}

/// What the search holds: nodes (with their states' heap part), open entries, table entries.
fn held_bytes(nodes: &[Node], open: usize, table: usize) -> usize {
    let state_heap = nodes.first().map_or(0, |n| n.state.at.len() * 4);
    let entry = std::mem::size_of::<SymState>() + state_heap;
    nodes.len() * (std::mem::size_of::<Node>() + state_heap)
        + open * std::mem::size_of::<Open>()
        + table * (entry + std::mem::size_of::<f64>() + 8)
}

/// Nodes between two checks of the bytes held against [`TaskSearch::max_bytes`].
const MEMORY_CHECK_NODES: usize = 4096;

/// Whether the search holds more than `search.max_bytes` (checked every
/// [`MEMORY_CHECK_NODES`] nodes; the estimate is cheap, but not free).
fn over_memory(
    search: &TaskSearch,
    stats: &mut TaskStats,
    nodes: &[Node],
    open: usize,
    table: usize,
) -> bool {
    let Some(max) = search.max_bytes else {
        return false;
    };
    if !stats.nodes.is_multiple_of(MEMORY_CHECK_NODES) {
        return false;
    }
    stats.bytes = held_bytes(nodes, open, table);
    stats.bytes > max
}

/// Expansions of one dive before its leftovers go back to the open list.
const DIVE_EXPANSIONS: usize = 2_000;

/// [`Strategy::Hybrid`].
fn hybrid(
    domain: &impl TaskDomain,
    model: &ProbModel,
    s0: &SymState,
    search: &TaskSearch,
    bound: Option<f64>,
) -> (TaskOutcome, TaskStats) {
    let mut stats = TaskStats {
        nodes: 1,
        ..TaskStats::default()
    };
    let h = |s: &SymState| search.p_h.powi(domain.unsatisfied(s) as i32);
    let mut nodes = vec![Node {
        state: s0.clone(),
        parent: None,
        action: usize::MAX,
        p: 1.0,
    }];
    let mut best: HashMap<SymState, f64> = HashMap::from([(s0.clone(), 1.0)]);
    let mut open = BinaryHeap::from([Open {
        f: h(s0),
        order: 0,
        node: 0,
    }]);
    // The best plan so far: its last node and probability.
    let mut incumbent: Option<(usize, f64)> = None;
    let mut full = false;
    let mut succ = Vec::new();
    let mut children: Vec<Open> = Vec::new();
    'search: while let Some(Open { f, node, .. }) = open.pop() {
        if incumbent.is_some_and(|(_, p)| f <= p) {
            break; // A*'s criterion: the incumbent beats everything still open
        }
        if best
            .get(&nodes[node].state)
            .is_some_and(|&b| nodes[node].p < b)
        {
            continue;
        }
        // The dive: depth-first from `node`, the most promising child first, backtracking
        // out of dead ends, until a goal or DIVE_EXPANSIONS; what it leaves goes to the open
        // list.
        let mut stack = vec![Open {
            f,
            order: node,
            node,
        }];
        let mut budget = DIVE_EXPANSIONS;
        while let Some(top) = stack.pop() {
            let cur = top.node;
            let (p, state) = (nodes[cur].p, nodes[cur].state.clone());
            if best.get(&state).is_some_and(|&b| p < b) || incumbent.is_some_and(|(_, q)| p <= q) {
                continue;
            }
            if domain.unsatisfied(&state) == 0 {
                if incumbent.is_none_or(|(_, q)| p > q) {
                    incumbent = Some((cur, p));
                }
                break;
            }
            if budget == 0 {
                stack.push(top);
                break;
            }
            budget -= 1;
            stats.expanded += 1;
            succ.clear();
            domain.successors(&state, &mut succ);
            children.clear();
            for (a, next) in succ.drain(..) {
                let pn = p * model.p(a, &state);
                if pn <= 0.0
                    || bound.is_some_and(|b| pn < b)
                    || incumbent.is_some_and(|(_, q)| pn <= q)
                    || best.get(&next).is_some_and(|&b| pn <= b)
                {
                    continue;
                }
                if stats.nodes >= search.max_nodes {
                    full = true;
                    break 'search;
                }
                if over_memory(
                    search,
                    &mut stats,
                    &nodes,
                    open.len() + stack.len(),
                    best.len(),
                ) {
                    return (TaskOutcome::OutOfMemory, stats);
                }
                best.insert(next.clone(), pn);
                let f = pn * h(&next);
                nodes.push(Node {
                    state: next,
                    parent: Some(cur),
                    action: a,
                    p: pn,
                });
                stats.nodes += 1;
                children.push(Open {
                    f,
                    order: nodes.len() - 1,
                    node: nodes.len() - 1,
                });
            }
            // The best child on top of the stack.
            children.sort();
            stack.append(&mut children);
        }
        open.extend(stack.drain(..));
    }
    stats.bytes = held_bytes(&nodes, open.len(), best.len());
    match incumbent {
        Some((node, _)) => (TaskOutcome::Plan(plan_to(&nodes, node)), stats),
        None if full => (TaskOutcome::NodeLimit, stats),
        None => (TaskOutcome::NoPlan, stats),
    }
}

/// [`Strategy::BestFirst`].
fn best_first(
    domain: &impl TaskDomain,
    model: &ProbModel,
    s0: &SymState,
    search: &TaskSearch,
    bound: Option<f64>,
) -> (TaskOutcome, TaskStats) {
    let mut stats = TaskStats::default();
    let mut nodes = vec![Node {
        state: s0.clone(),
        parent: None,
        action: usize::MAX,
        p: 1.0,
    }];
    let h = |s: &SymState| search.p_h.powi(domain.unsatisfied(s) as i32);
    let mut best: HashMap<SymState, f64> = HashMap::from([(s0.clone(), 1.0)]);
    let mut open = BinaryHeap::from([Open {
        f: h(s0),
        order: 0,
        node: 0,
    }]);
    let mut succ = Vec::new();
    stats.nodes = 1;
    while let Some(Open { node, .. }) = open.pop() {
        let (p, state) = (nodes[node].p, nodes[node].state.clone());
        if best.get(&state).is_some_and(|&b| p < b) {
            continue; // a better way here was found after this one was queued
        }
        if domain.unsatisfied(&state) == 0 {
            stats.bytes = held_bytes(&nodes, open.len(), best.len());
            return (TaskOutcome::Plan(plan_to(&nodes, node)), stats);
        }
        stats.expanded += 1;
        succ.clear();
        domain.successors(&state, &mut succ);
        for (a, next) in succ.drain(..) {
            let pn = p * model.p(a, &state);
            if pn <= 0.0 || bound.is_some_and(|b| pn < b) {
                continue;
            }
            if best.get(&next).is_some_and(|&b| pn <= b) {
                continue;
            }
            if stats.nodes >= search.max_nodes {
                stats.bytes = held_bytes(&nodes, open.len(), best.len());
                return (TaskOutcome::NodeLimit, stats);
            }
            if over_memory(search, &mut stats, &nodes, open.len(), best.len()) {
                return (TaskOutcome::OutOfMemory, stats);
            }
            best.insert(next.clone(), pn);
            let f = pn * h(&next);
            nodes.push(Node {
                state: next,
                parent: Some(node),
                action: a,
                p: pn,
            });
            stats.nodes += 1;
            open.push(Open {
                f,
                order: nodes.len() - 1,
                node: nodes.len() - 1,
            });
        }
    }
    stats.bytes = held_bytes(&nodes, open.len(), best.len());
    (TaskOutcome::NoPlan, stats)
}

/// P(alpha) of `plan`'s actions from its first state under `model` (equation 2.4).
pub fn probability(model: &ProbModel, plan: &TaskPlan) -> f64 {
    plan.actions
        .iter()
        .zip(&plan.states)
        .map(|(&a, s)| model.p(a, s))
        .product()
}

/// P_obj(alpha) of the first `r` actions (equation 2.7).
pub fn probability_obj(model: &ProbModel, plan: &TaskPlan, r: usize) -> f64 {
    plan.actions
        .iter()
        .zip(&plan.states)
        .take(r)
        .map(|(&a, s)| model.p_obj(a, s))
        .product()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tamp::prob::{ProbParams, Sample};
    use crate::tamp::state::Pair;

    /// One object on a line of locations 0..n; action `2 * l + 0` moves it one step right from
    /// l, `2 * l + 1` jumps two steps right. Goal: at location `goal`.
    struct Line {
        n: u32,
        goal: u32,
    }

    impl TaskDomain for Line {
        fn successors(&self, s: &SymState, out: &mut Vec<(usize, SymState)>) {
            let l = s.at[0];
            for (k, step) in [1u32, 2].into_iter().enumerate() {
                if l + step < self.n {
                    out.push((
                        2 * l as usize + k,
                        SymState {
                            at: vec![l + step],
                            held: None,
                        },
                    ));
                }
            }
        }
        fn unsatisfied(&self, s: &SymState) -> usize {
            usize::from(s.at[0] != self.goal)
        }
    }

    fn s(l: u32) -> SymState {
        SymState {
            at: vec![l],
            held: None,
        }
    }

    const SEARCH: TaskSearch = TaskSearch {
        p_h: 0.815,
        max_nodes: 10_000,
        max_bytes: None,
        strategy: Strategy::BestFirst,
    };

    /// Both searches, on every test: they return the same plans.
    const STRATEGIES: [Strategy; 2] = [Strategy::BestFirst, Strategy::Hybrid];

    #[test]
    fn the_most_probable_plan_is_found() {
        for strategy in STRATEGIES {
            most_probable(TaskSearch { strategy, ..SEARCH });
        }
    }

    fn most_probable(search: TaskSearch) {
        let line = Line { n: 5, goal: 4 };
        let mut model = ProbModel::new(ProbParams::default());
        // Uniform probabilities: the fewest actions (two jumps).
        let (TaskOutcome::Plan(p), _) = plan(&line, &model, &s(0), &search, None) else {
            panic!("no plan")
        };
        assert_eq!(p.actions, vec![1, 5]);
        assert!((p.probability - 0.81).abs() < 1e-12);
        // Jumping from 0 keeps colliding with the environment: 0.9^3 for three steps and a jump
        // beats 0.9 * P(jump from 0) once that is below 0.81.
        for _ in 0..10 {
            model.update(
                1,
                &s(0),
                &Sample::Collision {
                    environment: true,
                    pairs: &[],
                },
            );
        }
        let (TaskOutcome::Plan(p), _) = plan(&line, &model, &s(0), &search, None) else {
            panic!("no plan")
        };
        // Best by hand: step 0 -> 1, jump 1 -> 3, step 3 -> 4 = 0.9^3 = 0.729; or step, step,
        // jump = 0.729 too; step 0 -> 1 then jump 1 -> 3 ... the first found at equal P is
        // the one expanded first. Any of them is 0.729, all above 45/60 * 0.9 = 0.675.
        assert!((p.probability - 0.729).abs() < 1e-12, "{p:?}");
        assert_eq!(p.actions[0], 0);
        assert!((probability(&model, &p) - p.probability).abs() < 1e-12);
        // A sub-goal blocked by the environment: no plan starts with that action.
        model.update(
            0,
            &s(0),
            &Sample::GoalUnreachable {
                pairs: &[],
                environment: true,
            },
        );
        let (TaskOutcome::Plan(p), _) = plan(&line, &model, &s(0), &search, None) else {
            panic!("no plan")
        };
        assert_eq!(p.actions, vec![1, 5], "{p:?}");
        assert!((p.probability - 0.75 * 0.9).abs() < 1e-12);
        // A pair that can never be left behind in the goal state: no plan at all.
        let line = Line { n: 3, goal: 2 };
        let mut model = ProbModel::new(ProbParams::default());
        let here = Pair {
            object: 0,
            location: 0,
        };
        for a in [0, 1] {
            model.update(
                a,
                &s(0),
                &Sample::GoalUnreachable {
                    pairs: &[here],
                    environment: false,
                },
            );
        }
        assert_eq!(
            plan(&line, &model, &s(0), &search, None).0,
            TaskOutcome::NoPlan
        );
    }

    #[test]
    fn the_bound_prunes_and_the_node_limit_stops() {
        for strategy in STRATEGIES {
            bound_and_limit(TaskSearch { strategy, ..SEARCH });
        }
    }

    fn bound_and_limit(search: TaskSearch) {
        let line = Line { n: 8, goal: 7 };
        let mut model = ProbModel::new(ProbParams::default());
        // The jump 1 -> 3 is unlikely (P = 0.5): reached from 1 it is below any plan's
        // probability, so a search bounded by the best plan never creates that node.
        for _ in 0..40 {
            model.update(
                3,
                &s(1),
                &Sample::Collision {
                    environment: true,
                    pairs: &[],
                },
            );
        }
        let (full, all) = plan(&line, &model, &s(0), &search, None);
        let TaskOutcome::Plan(best) = full else {
            panic!()
        };
        let (again, bounded) = plan(&line, &model, &s(0), &search, Some(best.probability));
        assert_eq!(again, TaskOutcome::Plan(best.clone()));
        assert!(bounded.nodes < all.nodes, "{bounded:?} vs {all:?}");
        // Above every plan's probability: nothing.
        let (none, _) = plan(&line, &model, &s(0), &search, Some(best.probability * 1.01));
        assert_eq!(none, TaskOutcome::NoPlan);
        let tiny = TaskSearch {
            max_nodes: 3,
            ..search
        };
        assert_eq!(
            plan(&line, &model, &s(0), &tiny, None).0,
            TaskOutcome::NodeLimit
        );
    }

    /// `k` boxes to carry, one at a time: lift box i (action i), drop it done (action k + i).
    /// Two actions per goal condition, as pick and place: with uniform probabilities and
    /// P_H ~ P_0^2 every order of the boxes is about as promising, the thesis' A* trap.
    struct Carry {
        k: usize,
    }

    impl TaskDomain for Carry {
        fn successors(&self, s: &SymState, out: &mut Vec<(usize, SymState)>) {
            if let Some((i, _)) = s.held {
                let mut n = s.clone();
                n.at[i as usize] = 1;
                n.held = None;
                out.push((self.k + i as usize, n));
                return;
            }
            for i in 0..self.k {
                if s.at[i] == 0 {
                    let mut n = s.clone();
                    n.held = Some((i as u32, 0));
                    out.push((i, n));
                }
            }
        }
        fn unsatisfied(&self, s: &SymState) -> usize {
            s.at.iter().filter(|&&a| a == 0).count()
        }
    }

    #[test]
    fn the_hybrid_search_plans_where_best_first_runs_out_of_nodes() {
        let carry = Carry { k: 12 };
        let s0 = SymState {
            at: vec![0; 12],
            held: None,
        };
        let model = ProbModel::new(ProbParams::default());
        let search = TaskSearch {
            max_nodes: 2_000,
            ..SEARCH
        };
        let (outcome, stats) = plan(&carry, &model, &s0, &search, None);
        assert_eq!(outcome, TaskOutcome::NodeLimit, "{stats:?}");
        let hybrid = TaskSearch {
            strategy: Strategy::Hybrid,
            ..search
        };
        let (TaskOutcome::Plan(p), hs) = plan(&carry, &model, &s0, &hybrid, None) else {
            panic!("the first dive reaches the goal")
        };
        assert_eq!(p.actions.len(), 24);
        assert!((p.probability - 0.9f64.powi(24)).abs() < 1e-12);
        // The dive's 24 expansions and their siblings, and then nothing open beats the plan.
        assert!(hs.expanded <= 30 && hs.nodes < 200, "{hs:?}");
        assert!(
            hs.bytes > 0 && hs.bytes < stats.bytes,
            "{hs:?} vs {stats:?}"
        );
        // Given the nodes, best-first finds a plan equally probable.
        let roomy = TaskSearch {
            max_nodes: 1_000_000,
            ..SEARCH
        };
        let (TaskOutcome::Plan(q), all) = plan(&carry, &model, &s0, &roomy, None) else {
            panic!()
        };
        assert!((q.probability - p.probability).abs() < 1e-12);
        assert!(all.nodes > 20 * hs.nodes, "{all:?} vs {hs:?}");
        // Bounded by bytes instead: best-first stops, says so, and tells what it held, a little
        // above the bound (checked every MEMORY_CHECK_NODES nodes); the hybrid search plans
        // within the same bound.
        let bound = all.bytes / 4;
        let small = TaskSearch {
            max_nodes: usize::MAX,
            max_bytes: Some(bound),
            ..SEARCH
        };
        let (outcome, oom) = plan(&carry, &model, &s0, &small, None);
        assert_eq!(outcome, TaskOutcome::OutOfMemory, "{oom:?}");
        assert!(
            oom.bytes > bound && oom.bytes < 2 * bound,
            "{oom:?}, bound {bound}"
        );
        let small_hybrid = TaskSearch {
            strategy: Strategy::Hybrid,
            ..small
        };
        assert!(matches!(
            plan(&carry, &model, &s0, &small_hybrid, None).0,
            TaskOutcome::Plan(_)
        ));
    }
}
