//! TM-RRT (Caccavale & Finzi 2022), the first baseline of thesis §2.3.4, as its public code runs
//! (`../shared/research/tamp-baselines.md` §1), adapted to a fixed arm in joint space.
//!
//! Each iteration: a random symbolic target (the goal with probability p_s, else every ground
//! atom true with probability 1/2); the cluster (tree nodes of one symbolic state) nearest it in
//! symbolic distance (the size of the symmetric difference of the true atoms); the applicable
//! action whose result is nearest the target; a configuration sample (the action's target with
//! probability p_c, else uniform); the nearest node, over clusters where the action applies, by
//! w_b |q - q_rand| + w_t d_sym; steps towards the sample up to `path_len`, the whole extension
//! rejected on any collision; a transition node when the action's target is reached.
//!
//! Adaptations, written down as the issue asks:
//! - Ground atoms: `at(o, l)` for every object/pose pair and `held(o, pick)` for every pick
//!   action (the grasp decides which places may follow); the same encoding as PROTAMP-RRT's
//!   states.
//! - The goal is the goal objects at their goal poses; atoms of objects without a goal do not
//!   count in the distance to it (the thesis gave the goal as a pose per object; Extraction's
//!   blue boxes have none).
//! - Geometry in joint space: Euclidean joint distance, steps of `step` rad, at most `path_len`
//!   rad per extension (the public code's 0.1 m steps and 0.9 m length are for a mobile base),
//!   snapping to the action target within `snap` rad.
//! - The action's target ("G function") is its pre-pose; reaching it, the tree follows the
//!   straight approach to q_end(a) and backs out along it in the new state, as in our
//!   PROTAMP-RRT, so both planners reach sub-goals the same way.
//! - Finite symbolic space only (as in the thesis' comparison).

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robots::Joints;

use super::domain::Domain;
use super::protamp::TampResult;
use super::state::{Pair, SymState};
use super::task::TaskDomain;
use super::tree::{Tree, dist2, extract, steer};

/// TM-RRT's settings (public code defaults where they carry over).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TmRrtConfig {
    /// Weight of the geometric distance.
    pub w_b: f64,
    /// Weight of the symbolic distance.
    pub w_t: f64,
    /// Probability that the symbolic target is the goal.
    pub p_s: f64,
    /// Probability that the configuration sample is the action's target.
    pub p_c: f64,
    /// Step (rad, joint-space norm).
    pub step: f64,
    /// Longest extension (rad).
    pub path_len: f64,
    /// Within this distance of the action target a step heads for it (rad).
    pub snap: f64,
    /// Seed.
    pub seed: u64,
    /// Wall-clock budget.
    pub time_limit: Duration,
    /// Iteration budget.
    pub max_iterations: usize,
}

impl Default for TmRrtConfig {
    fn default() -> Self {
        TmRrtConfig {
            w_b: 1.0,
            w_t: 5.0,
            p_s: 0.3,
            p_c: 0.3,
            step: 0.1,
            path_len: 0.9,
            snap: 0.05,
            seed: 0,
            time_limit: Duration::from_secs(60),
            max_iterations: 10_000_000,
        }
    }
}

/// A symbolic target: the atoms it wants true, and which atoms count.
struct Target {
    at: Vec<bool>,
    held: Vec<bool>,
    /// Only these objects' atoms count (the goal); `None`: all.
    objects: Option<Vec<bool>>,
}

/// Atom indexing of a domain.
struct Atoms {
    /// (object, location) -> index into `at`.
    pairs: Vec<Pair>,
    picks: Vec<usize>,
}

impl Atoms {
    fn of(domain: &Domain) -> Atoms {
        let picks = (0..domain.actions.len())
            .filter(|&a| domain.actions[a].kind == super::ActionKind::Pick)
            .collect();
        Atoms {
            pairs: domain.all_pairs(),
            picks,
        }
    }

    fn at_index(&self, c: Pair) -> Option<usize> {
        self.pairs.binary_search(&c).ok()
    }

    fn held_index(&self, pick: usize) -> Option<usize> {
        self.picks.binary_search(&pick).ok()
    }

    /// |atoms(s) symmetric-difference target| over the counted atoms.
    fn distance(&self, s: &SymState, t: &Target) -> usize {
        let counts = |o: u32| t.objects.as_ref().is_none_or(|m| m[o as usize]);
        let wanted =
            t.at.iter()
                .enumerate()
                .filter(|(i, w)| **w && counts(self.pairs[*i].object))
                .count()
                + if t.objects.is_none() {
                    t.held.iter().filter(|w| **w).count()
                } else {
                    0
                };
        let mut common = 0;
        let mut extra = 0;
        for c in s.pairs().filter(|c| counts(c.object)) {
            match self.at_index(c) {
                Some(i) if t.at[i] => common += 1,
                _ => extra += 1,
            }
        }
        if let Some((o, pick)) = s.held
            && t.objects.is_none()
            && counts(o)
        {
            match self.held_index(pick as usize) {
                Some(i) if t.held[i] => common += 1,
                _ => extra += 1,
            }
        }
        wanted - common + extra
    }
}

/// Run TM-RRT on `domain` (finite symbolic space) from q0 and s0.
pub fn solve(domain: &mut Domain, cfg: &TmRrtConfig) -> TampResult {
    let t0 = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let s0 = domain.initial_state();
    let mut tree = Tree::new(domain.problem.home, s0);
    let limits = domain.robot.chain.limits();
    let atoms = Atoms::of(domain);
    let mut result = TampResult::default();
    let Some(goal_pairs) = domain.goal_pairs() else {
        tree.finish(
            &mut result,
            t0,
            Some("TM-RRT needs a goal pose for every goal (the finite symbolic space)".into()),
        );
        return result;
    };
    let goal = {
        let mut at = vec![false; atoms.pairs.len()];
        let mut objects = vec![false; domain.problem.objects.len()];
        for c in &goal_pairs {
            if let Some(i) = atoms.at_index(*c) {
                at[i] = true;
            }
            objects[c.object as usize] = true;
        }
        Target {
            at,
            held: vec![false; atoms.picks.len()],
            objects: Some(objects),
        }
    };
    let mut succ = Vec::new();
    for it in 0..cfg.max_iterations {
        result.iterations = it + 1;
        if t0.elapsed() > cfg.time_limit {
            tree.finish(&mut result, t0, Some("time limit".into()));
            return result;
        }
        // RANDOM_SYM.
        let random;
        let target = if rng.random::<f64>() < cfg.p_s {
            &goal
        } else {
            random = Target {
                at: (0..atoms.pairs.len())
                    .map(|_| rng.random::<bool>())
                    .collect(),
                held: (0..atoms.picks.len())
                    .map(|_| rng.random::<bool>())
                    .collect(),
                objects: None,
            };
            &random
        };
        // NEAREST_SYM: the nearest clusters, one at random.
        let clusters: Vec<usize> = (0..tree.states.len())
            .filter(|&c| !tree.by_state[c].is_empty())
            .collect();
        let d: Vec<usize> = clusters
            .iter()
            .map(|&c| atoms.distance(&tree.states[c], target))
            .collect();
        let best = *d.iter().min().expect("the root cluster");
        let nearest: Vec<usize> = clusters
            .iter()
            .zip(&d)
            .filter(|(_, x)| **x == best)
            .map(|(c, _)| *c)
            .collect();
        let cluster = nearest[rng.random_range(0..nearest.len())];
        // SELECT_ACTION (BEST): the applicable action whose result is nearest the target.
        succ.clear();
        domain.successors(&tree.states[cluster], &mut succ);
        if succ.is_empty() {
            continue;
        }
        let ds: Vec<usize> = succ
            .iter()
            .map(|(_, n)| atoms.distance(n, target))
            .collect();
        let best = *ds.iter().min().expect("non-empty");
        let options: Vec<usize> = (0..succ.len()).filter(|&i| ds[i] == best).collect();
        let a = succ[options[rng.random_range(0..options.len())]].0;
        let approach = domain.actions[a].approach.clone();
        // RAND_CONF.
        let toward_target = rng.random::<f64>() < cfg.p_c;
        let q_rand: Joints = if toward_target {
            approach.q_pre
        } else {
            std::array::from_fn(|i| {
                let l = limits[i];
                l.lower + rng.random::<f64>() * (l.upper - l.lower)
            })
        };
        // NEAREST_NEIGHBOR over the clusters where the action applies.
        let mut near = None;
        let mut near_d = f64::INFINITY;
        for &c in &clusters {
            if domain.apply(a, &tree.states[c]).is_none() {
                continue;
            }
            let sym = cfg.w_t * atoms.distance(&tree.states[c], target) as f64;
            if sym >= near_d {
                continue;
            }
            for &n in &tree.by_state[c] {
                let dd = cfg.w_b * dist2(&tree.q[n], &q_rand).sqrt() + sym;
                if dd < near_d {
                    near_d = dd;
                    near = Some(n);
                }
            }
        }
        let Some(near) = near else {
            continue;
        };
        let s = tree.state[near];
        let state = tree.states[s].clone();
        domain.set_state(&state);
        // NEW_STATE and CHECK: the whole extension or nothing.
        let mut steps: Vec<Joints> = Vec::new();
        let mut q = tree.q[near];
        let mut travelled = 0.0;
        let mut reached = false;
        let mut free = true;
        while travelled < cfg.path_len {
            let aim = if dist2(&q, &approach.q_pre).sqrt() < cfg.snap {
                approach.q_pre
            } else {
                q_rand
            };
            let (next, at_aim) = steer(&q, &aim, cfg.step);
            let (h, checks) = domain.motion_hits(&q, &next);
            result.collision_checks += checks;
            if !h.is_empty() {
                free = false;
                break;
            }
            travelled += dist2(&q, &next).sqrt();
            steps.push(next);
            q = next;
            if at_aim && aim == approach.q_pre {
                reached = true;
                break;
            }
            if at_aim {
                break;
            }
        }
        if !free || steps.is_empty() {
            continue;
        }
        let mut node = near;
        for q in &steps {
            node = tree.push(*q, s, node);
        }
        if !reached {
            continue;
        }
        // The approach in this state, then the transition, then the retreat in the next.
        let approach_free = approach.line.iter().skip(1).all(|q| {
            result.collision_checks += 1;
            !domain.model().in_collision(q)
        });
        if !approach_free {
            continue;
        }
        let next_state = domain.apply(a, &state).expect("applicable: checked above");
        let transition = tree.add_action(node, s, a, &approach, &next_state);
        if domain.unsatisfied(&next_state) == 0 {
            result.solution = Some(extract(domain, &tree, transition));
            tree.finish(&mut result, t0, None);
            return result;
        }
        result.collision_checks += tree.add_retreat(domain, transition, &approach);
    }
    tree.finish(&mut result, t0, Some("iteration limit".into()));
    result
}
