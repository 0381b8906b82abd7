//! Planet (Thomason & Knepper 2019), the second baseline of thesis §2.3.4, as its public code
//! runs (`../shared/research/tamp-baselines.md` §2), with the thesis' modification: an action's
//! precondition is met at the pre-sampled sub-goal of the action (variant B of §2.7), not found
//! by gradient descent.
//!
//! One RRT over robot configurations and modes (a mode is a symbolic state: the `held` bits are
//! Planet's universe, the `at` bits its config). Every reached mode puts its (mode, action)
//! entries into one weighted distribution, weighted by an FF-like relaxed-plan heuristic
//! (helpful actions 1/h^2, others 5 % of the smallest helpful weight, a mode without
//! suggestions one null entry of weight 4), each divided by 1 + failures + 100 successes. Each
//! iteration draws an entry; with probability `coin_bias` the sample is the action's sub-goal
//! (a failure if it collides), else a uniform configuration in the entry's mode. The nearest
//! node of that mode is extended towards it by at most the range (0.2 of the joint space's
//! extent, OMPL's default); a step that falls short drops the action. A collision on the edge
//! is a failure of the carried action; reaching its sub-goal is a success and a transition
//! into the mode after the action, whose entries then join the distribution.
//!
//! Adaptations, written down as the issue asks:
//! - Fixed arm: the state is the six joints; object poses follow from the mode (the finite
//!   symbolic space), so the distance within a mode is the joint distance, and the only
//!   cross-mode moves are transitions.
//! - The sub-goal is the action's pre-pose; reaching it, the tree follows the straight approach
//!   to q_end(a) (checked in the old mode: a blocked approach is a failure of the action) and
//!   backs out along it in the new mode, as PROTAMP-RRT and our TM-RRT do. Planet's separate
//!   "transition state, then a cross-mode edge" is that one step here.
//! - The heuristic's STRIPS grounding: `at(o, l)` per object/pose pair, `held(pick)` per pick
//!   action (the grasp decides the places that may follow), `hand-empty`, `free(l)` per
//!   location. Pick needs `at` and `hand-empty` and adds `held` and `free(from)`; place needs
//!   `held` and `free(to)` and adds `at(o, to)` and `hand-empty` (deletes are ignored, as in
//!   every delete relaxation). The goal is each goal object at its goal pose.
//! - A single wall-clock limit instead of the public driver's doubling budgets (§2.4 step 7).
//! - Finite symbolic space only (as in the thesis' comparison).

use std::collections::HashSet;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robots::Joints;

use super::domain::{ActionKind, Domain};
use super::protamp::TampResult;
use super::state::{Pair, SymState};
use super::task::TaskDomain;
use super::tree::{Tree, dist2, extract};

/// Planet's settings (public code defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanetConfig {
    /// Probability of a heuristic sample (the drawn action's sub-goal).
    pub coin_bias: f64,
    /// Weight of successes in the priority divisor.
    pub success_scale: f64,
    /// Weight of the null entry of a mode with no suggested actions.
    pub goal_weight: f64,
    /// Priority of a non-helpful action relative to the smallest helpful one.
    pub non_helpful: f64,
    /// RRT range as a fraction of the joint space's extent (OMPL's default).
    pub range_fraction: f64,
    /// Seed.
    pub seed: u64,
    /// Wall-clock budget.
    pub time_limit: Duration,
    /// Iteration budget.
    pub max_iterations: usize,
}

impl Default for PlanetConfig {
    fn default() -> Self {
        PlanetConfig {
            coin_bias: 0.3,
            success_scale: 100.0,
            goal_weight: 4.0,
            non_helpful: 0.05,
            range_fraction: 0.2,
            seed: 0,
            time_limit: Duration::from_secs(60),
            max_iterations: 10_000_000,
        }
    }
}

/// The delete relaxation of a domain's pick and place actions, for the FF-like heuristic.
pub struct Relaxed {
    pairs: Vec<Pair>,
    picks: Vec<usize>,
    locations: usize,
    /// Per domain action: preconditions and add effects as fact ids (`None`: it can never
    /// apply, its object/pose pair not being a slot).
    strips: Vec<Option<([usize; 2], [usize; 2])>>,
    /// Per fact: the actions that add it.
    adders: Vec<Vec<usize>>,
    goal: Vec<usize>,
}

impl Relaxed {
    /// Ground `domain` (its goal must be poses: the finite symbolic space).
    pub fn new(domain: &Domain, goal_pairs: &[Pair]) -> Relaxed {
        let pairs = domain.all_pairs();
        let picks: Vec<usize> = (0..domain.actions.len())
            .filter(|&a| domain.actions[a].kind == ActionKind::Pick)
            .collect();
        let mut r = Relaxed {
            pairs,
            picks,
            locations: domain.locations.len(),
            strips: Vec::new(),
            adders: Vec::new(),
            goal: Vec::new(),
        };
        let n_facts = r.pairs.len() + r.picks.len() + 1 + r.locations;
        r.adders = vec![Vec::new(); n_facts];
        for (a, act) in domain.actions.iter().enumerate() {
            let (o, from, to) = (act.object as u32, act.from, act.to);
            let strips = match act.kind {
                ActionKind::Pick => r
                    .at(o, from)
                    .map(|f| ([f, r.hand_empty()], [r.held(a), r.free(from)])),
                ActionKind::Place { pick } => r
                    .at(o, to)
                    .map(|f| ([r.held(pick), r.free(to)], [f, r.hand_empty()])),
            };
            for f in strips.iter().flat_map(|(_, add)| add) {
                r.adders[*f].push(a);
            }
            r.strips.push(strips);
        }
        r.goal = goal_pairs
            .iter()
            .filter_map(|c| r.at(c.object, c.location as usize))
            .collect();
        r
    }

    fn at(&self, o: u32, l: usize) -> Option<usize> {
        self.pairs
            .binary_search(&Pair {
                object: o,
                location: l as u32,
            })
            .ok()
    }

    fn held(&self, pick: usize) -> usize {
        self.pairs.len()
            + self
                .picks
                .binary_search(&pick)
                .expect("a place's pick is a pick action")
    }

    fn hand_empty(&self) -> usize {
        self.pairs.len() + self.picks.len()
    }

    fn free(&self, l: usize) -> usize {
        self.hand_empty() + 1 + l
    }

    fn facts(&self, s: &SymState) -> Vec<usize> {
        let mut f: Vec<usize> = s
            .pairs()
            .filter_map(|c| self.at(c.object, c.location as usize))
            .collect();
        match s.held {
            Some((_, pick)) => f.push(self.held(pick as usize)),
            None => f.push(self.hand_empty()),
        }
        f.extend(
            (0..self.locations)
                .filter(|&l| !s.occupied(l as u32))
                .map(|l| self.free(l)),
        );
        f
    }

    /// FF's relaxed plan from `s`: its length and the actions it takes in the first layer
    /// (the helpful actions). `None` when the goal is unreachable even relaxed.
    pub fn plan(&self, s: &SymState) -> Option<(usize, Vec<usize>)> {
        const NEVER: u32 = u32::MAX;
        let mut fact_level = vec![NEVER; self.adders.len()];
        for f in self.facts(s) {
            fact_level[f] = 0;
        }
        let mut act_level = vec![NEVER; self.strips.len()];
        let reached = |fl: &[u32], t: u32| self.goal.iter().all(|&g| fl[g] <= t);
        let mut t = 0u32;
        while !reached(&fact_level, t) {
            let mut new: Vec<usize> = Vec::new();
            for (a, strips) in self.strips.iter().enumerate() {
                let Some((pre, add)) = strips else { continue };
                if act_level[a] == NEVER && pre.iter().all(|&p| fact_level[p] <= t) {
                    act_level[a] = t;
                    new.extend(add.iter().filter(|&&f| fact_level[f] == NEVER));
                }
            }
            if new.is_empty() {
                return None;
            }
            for f in new {
                fact_level[f] = t + 1;
            }
            t += 1;
        }
        // Backward extraction: each goal at its first level, achieved by the easiest action of
        // the layer below (least sum of precondition levels; the lowest index on ties).
        let top = t as usize;
        let mut goals: Vec<Vec<usize>> = vec![Vec::new(); top + 1];
        let mut true_at: Vec<HashSet<usize>> = vec![HashSet::new(); top + 1];
        for &g in &self.goal {
            let l = fact_level[g] as usize;
            if !goals[l].contains(&g) {
                goals[l].push(g);
            }
        }
        let mut length = 0;
        let mut helpful = Vec::new();
        for level in (1..=top).rev() {
            let mut i = 0;
            while i < goals[level].len() {
                let g = goals[level][i];
                i += 1;
                if true_at[level].contains(&g) {
                    continue;
                }
                let a = *self.adders[g]
                    .iter()
                    .filter(|&&a| act_level[a] == level as u32 - 1)
                    .min_by_key(|&&a| {
                        self.strips[a].map_or(u64::MAX, |(pre, _)| {
                            pre.iter().map(|&p| fact_level[p] as u64).sum::<u64>()
                        })
                    })
                    .expect("a fact of level > 0 has an achiever in the layer below");
                let (pre, add) = self.strips[a].expect("scheduled");
                length += 1;
                if level == 1 {
                    helpful.push(a);
                }
                for p in pre {
                    let l = fact_level[p] as usize;
                    if l > 0 && !goals[l].contains(&p) {
                        goals[l].push(p);
                    }
                }
                for f in add {
                    true_at[level].insert(f);
                    true_at[level - 1].insert(f);
                }
            }
        }
        helpful.sort_unstable();
        helpful.dedup();
        Some((length, helpful))
    }
}

/// One (mode, action) entry of the distribution.
struct Entry {
    mode: usize,
    action: Option<usize>,
    base: f64,
    failures: u32,
    successes: u32,
}

impl Entry {
    fn weight(&self, cfg: &PlanetConfig) -> f64 {
        self.base / (1.0 + self.failures as f64 + cfg.success_scale * self.successes as f64)
    }
}

/// The heuristic entries of a newly reached mode.
fn entries_of(
    domain: &Domain,
    relaxed: &Relaxed,
    cfg: &PlanetConfig,
    mode: usize,
    s: &SymState,
) -> Vec<Entry> {
    let entry = |action, base| Entry {
        mode,
        action,
        base,
        failures: 0,
        successes: 0,
    };
    let helpful = relaxed.plan(s).map(|(_, h)| h).unwrap_or_default();
    let mut helpful_w: Vec<(usize, f64)> = Vec::new();
    for &a in &helpful {
        let Some(next) = domain.apply(a, s) else {
            continue;
        };
        if let Some((h, _)) = relaxed.plan(&next) {
            let w = if h == 0 { 1.0 } else { 1.0 / (h * h) as f64 };
            helpful_w.push((a, w));
        }
    }
    if helpful_w.is_empty() {
        return vec![entry(None, cfg.goal_weight)];
    }
    let min_helpful = helpful_w
        .iter()
        .map(|(_, w)| *w)
        .fold(f64::INFINITY, f64::min);
    let mut succ = Vec::new();
    domain.successors(s, &mut succ);
    succ.iter()
        .map(|&(a, _)| {
            let w = helpful_w
                .iter()
                .find(|(h, _)| *h == a)
                .map(|(_, w)| *w)
                .unwrap_or(cfg.non_helpful * min_helpful);
            entry(Some(a), w)
        })
        .collect()
}

/// Run Planet on `domain` (finite symbolic space) from q0 and s0.
pub fn solve(domain: &mut Domain, cfg: &PlanetConfig) -> TampResult {
    let t0 = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let s0 = domain.initial_state();
    let mut tree = Tree::new(domain.problem.home, s0.clone());
    let limits = domain.robot.chain.limits();
    let extent = limits
        .iter()
        .map(|l| (l.upper - l.lower).powi(2))
        .sum::<f64>()
        .sqrt();
    let range = cfg.range_fraction * extent;
    let mut result = TampResult::default();
    let Some(goal_pairs) = domain.goal_pairs() else {
        tree.finish(
            &mut result,
            t0,
            Some("Planet needs a goal pose for every goal (the finite symbolic space)".into()),
        );
        return result;
    };
    let relaxed = Relaxed::new(domain, &goal_pairs);
    let mut entries = entries_of(domain, &relaxed, cfg, 0, &s0);
    let mut modes_reached = vec![true];
    for it in 0..cfg.max_iterations {
        result.iterations = it + 1;
        if t0.elapsed() > cfg.time_limit {
            tree.finish(&mut result, t0, Some("time limit".into()));
            return result;
        }
        // Draw an entry by weight.
        let weights: Vec<f64> = entries.iter().map(|e| e.weight(cfg)).collect();
        let total: f64 = weights.iter().sum();
        let mut r = rng.random::<f64>() * total;
        let mut e = entries.len() - 1;
        for (i, w) in weights.iter().enumerate() {
            if r < *w {
                e = i;
                break;
            }
            r -= w;
        }
        let mode = entries[e].mode;
        let state = tree.states[mode].clone();
        domain.set_state(&state);
        // Heuristic sample (the action's sub-goal) or ordinary sample.
        let mut carried = None;
        let mut q_rand = None;
        if rng.random::<f64>() < cfg.coin_bias
            && let Some(a) = entries[e].action
        {
            let q_pre = domain.actions[a].approach.q_pre;
            result.collision_checks += 1;
            if domain.model().in_collision(&q_pre) {
                entries[e].failures += 1;
            } else {
                carried = Some(a);
                q_rand = Some(q_pre);
            }
        }
        let q_rand: Joints = q_rand.unwrap_or_else(|| {
            std::array::from_fn(|i| {
                let l = limits[i];
                l.lower + rng.random::<f64>() * (l.upper - l.lower)
            })
        });
        // Nearest in the mode, steered by the range (a short step drops the action).
        let near = tree.nearest(mode, &q_rand);
        let d = dist2(&tree.q[near], &q_rand).sqrt();
        let q_new: Joints = if d > range {
            carried = None;
            let t = range / d;
            std::array::from_fn(|i| tree.q[near][i] + (q_rand[i] - tree.q[near][i]) * t)
        } else {
            q_rand
        };
        let (h, checks) = domain.motion_hits(&tree.q[near], &q_new);
        result.collision_checks += checks;
        if !h.is_empty() {
            if carried.is_some() {
                entries[e].failures += 1;
            }
            continue;
        }
        let node = tree.push(q_new, mode, near);
        let Some(a) = carried else {
            continue;
        };
        let approach = domain.actions[a].approach.clone();
        let approach_free = approach.line.iter().skip(1).all(|q| {
            result.collision_checks += 1;
            !domain.model().in_collision(q)
        });
        if !approach_free {
            entries[e].failures += 1;
            continue;
        }
        entries[e].successes += 1;
        let next_state = domain.apply(a, &state).expect("an entry's action applies");
        let transition = tree.add_action(node, mode, a, &approach, &next_state);
        if domain.unsatisfied(&next_state) == 0 {
            result.solution = Some(extract(domain, &tree, transition));
            tree.finish(&mut result, t0, None);
            return result;
        }
        result.collision_checks += tree.add_retreat(domain, transition, &approach);
        let next = tree.state[transition];
        if modes_reached.len() <= next {
            modes_reached.resize(next + 1, false);
        }
        if !modes_reached[next] {
            modes_reached[next] = true;
            entries.extend(entries_of(domain, &relaxed, cfg, next, &next_state));
        }
    }
    tree.finish(&mut result, t0, Some("iteration limit".into()));
    result
}
