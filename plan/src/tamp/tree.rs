//! The unified tree over C x S shared by the TAMP planners: configurations grouped by symbolic
//! state, transition nodes where an action's sub-goal was reached, and the solution read back
//! from it.

use std::collections::HashMap;

use robots::{DOF, Joints};

use super::domain::Domain;
use super::protamp::SolvedAction;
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
