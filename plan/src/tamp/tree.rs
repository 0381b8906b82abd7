//! The unified tree over C x S shared by the TAMP planners: configurations grouped by symbolic
//! state, transition nodes where an action's sub-goal was reached, and the solution read back
//! from it.

use std::collections::HashMap;
use std::time::Instant;

use robots::{DOF, Joints};

use super::domain::{Approach, Domain};
use super::protamp::{SolvedAction, TampResult};
use super::state::SymState;
use super::task::TaskPlan;

/// The unified tree.
pub(crate) struct Tree {
    pub(crate) q: Vec<Joints>,
    pub(crate) state: Vec<usize>,
    pub(crate) parent: Vec<usize>,
    /// The action a transition node completes.
    pub(crate) via: Vec<Option<usize>>,
    pub(crate) states: Vec<SymState>,
    pub(crate) state_ids: HashMap<SymState, usize>,
    pub(crate) by_state: Vec<Vec<usize>>,
    /// (state before, action) -> the transition node after it.
    pub(crate) reached: HashMap<(usize, usize), usize>,
}

impl Tree {
    pub(crate) fn new(q0: Joints, s0: SymState) -> Tree {
        let mut t = Tree {
            q: Vec::new(),
            state: Vec::new(),
            parent: Vec::new(),
            via: Vec::new(),
            states: Vec::new(),
            state_ids: HashMap::new(),
            by_state: Vec::new(),
            reached: HashMap::new(),
        };
        let s = t.intern(&s0);
        t.push(q0, s, 0);
        t
    }

    pub(crate) fn intern(&mut self, s: &SymState) -> usize {
        if let Some(&i) = self.state_ids.get(s) {
            return i;
        }
        self.states.push(s.clone());
        self.by_state.push(Vec::new());
        self.state_ids.insert(s.clone(), self.states.len() - 1);
        self.states.len() - 1
    }

    pub(crate) fn push(&mut self, q: Joints, s: usize, parent: usize) -> usize {
        let i = self.q.len();
        self.q.push(q);
        self.state.push(s);
        self.parent.push(if i == 0 { 0 } else { parent });
        self.via.push(None);
        self.by_state[s].push(i);
        i
    }

    pub(crate) fn nearest(&self, s: usize, target: &Joints) -> usize {
        let mut best = (f64::INFINITY, usize::MAX);
        for &i in &self.by_state[s] {
            let d = dist2(&self.q[i], target);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// ReachableActions: the 0-based index of the first action of `plan` whose sub-goal the
    /// tree has not reached along the plan (`plan.actions.len()` when all are), and the
    /// transition node of the last one reached.
    pub(crate) fn reachable(&mut self, plan: &TaskPlan) -> (usize, Option<usize>) {
        let mut last = None;
        for (i, &a) in plan.actions.iter().enumerate() {
            let s = self.intern(&plan.states[i]);
            match self.reached.get(&(s, a)) {
                Some(&n) => last = Some(n),
                None => return (i, last),
            }
        }
        (plan.actions.len(), last)
    }
}

impl Tree {
    /// From `node` (at the action's pre-pose, state `s`) down the approach to q_end(a), then
    /// the transition node into `next_state`, recorded as completing `a`. Returns it.
    pub(crate) fn add_action(
        &mut self,
        node: usize,
        s: usize,
        a: usize,
        approach: &Approach,
        next_state: &SymState,
    ) -> usize {
        let mut node = node;
        for q in approach.line.iter().skip(1) {
            node = self.push(*q, s, node);
        }
        let next = self.intern(next_state);
        let transition = self.push(approach.q_end, next, node);
        self.via[transition] = Some(a);
        self.reached.insert((s, a), transition);
        transition
    }

    /// Back out along the approach from `transition` in its (new) state, when that is free:
    /// the retreat. Returns the collision checks made.
    pub(crate) fn add_retreat(
        &mut self,
        domain: &mut Domain,
        transition: usize,
        approach: &Approach,
    ) -> usize {
        let next = self.state[transition];
        domain.set_state(&self.states[next].clone());
        let mut checks = 0;
        let free = approach.line.iter().rev().skip(1).all(|q| {
            checks += 1;
            !domain.model().in_collision(q)
        });
        if free {
            let mut back = transition;
            for q in approach.line.iter().rev().skip(1) {
                back = self.push(*q, next, back);
            }
        }
        checks
    }

    /// Fill in a planner's result from the tree: its size, the time since `t0`, why it
    /// stopped (`None`: solved).
    pub(crate) fn finish(&self, result: &mut TampResult, t0: Instant, failure: Option<String>) {
        result.failure = failure;
        result.planning_time_s = t0.elapsed().as_secs_f64();
        result.configurations = self.q.len();
        result.symbolic_states = self.by_state.iter().filter(|v| !v.is_empty()).count();
        result.tree = self.q.clone();
    }
}

pub(crate) fn dist2(a: &Joints, b: &Joints) -> f64 {
    (0..DOF).map(|i| (a[i] - b[i]).powi(2)).sum()
}

pub(crate) fn steer(from: &Joints, to: &Joints, step: f64) -> (Joints, bool) {
    let d = dist2(from, to).sqrt();
    if d <= step {
        return (*to, true);
    }
    let t = step / d;
    (
        std::array::from_fn(|i| from[i] + (to[i] - from[i]) * t),
        false,
    )
}

/// The solution's action paths: walk up from the last transition node, cutting at the
/// transition nodes (the actions along the branch, which may differ from the current plan's
/// prefix when another branch reached the same state first).
pub(crate) fn extract(domain: &Domain, tree: &Tree, last: usize) -> Vec<SolvedAction> {
    let mut chain = vec![last];
    let mut i = last;
    while i != 0 {
        i = tree.parent[i];
        chain.push(i);
    }
    chain.reverse();
    let mut out = Vec::new();
    let mut path = vec![tree.q[chain[0]]];
    for w in chain.windows(2) {
        let (a, b) = (w[0], w[1]);
        match tree.via[b] {
            None => path.push(tree.q[b]),
            Some(action) => {
                out.push(SolvedAction {
                    action,
                    name: domain.action_name(action),
                    state: tree.states[tree.state[a]].clone(),
                    path: std::mem::take(&mut path),
                });
                path.push(tree.q[b]);
            }
        }
    }
    out
}
