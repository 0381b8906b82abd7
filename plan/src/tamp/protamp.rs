//! PROTAMP-RRT (thesis §2.2.4, Algorithm 1): one RRT over C x S, guided by the task plan of
//! highest probability, the probabilistic model updated by every sample (Algorithm 2).
//!
//! Choices where the thesis leaves room, all written down here:
//! - Extend is RRT-Connect's connect: from the nearest configuration of the tree in state
//!   s_{r-1}, steps of at most `step` rad (joint-space norm) towards the sample until it is
//!   reached or a step collides; edges are checked at 0.01 rad and the sweep bound. The
//!   progress is one collision-free sample (Algorithm 2 lines 9-13, "closest" if any step got
//!   nearer the sub-goal than the tree had been), the blocking step one colliding sample
//!   (lines 4-7, C_new what its first colliding state hits).
//! - Each sub-goal is reached as MoveIt's pick and place reach theirs: the RRT aims at a
//!   pre-pose 12 cm out along the grasp face normal ([`crate::tamp::APPROACH`]), then follows the
//!   straight approach to q_end(a); after the action it backs out along the same line in the
//!   new state when that is free (the retreat). The narrow last centimetres of a grasp are
//!   not left to random sampling.
//! - SampleState takes the pre-pose with probability P_goal, else a uniform configuration
//!   within the joint limits; on the first visit of a sub-goal it takes the pre-pose, and the
//!   approach line's own check against the objects of the state is Algorithm 2's "goal
//!   unreachable" test.
//! - Reaching q_end(a_r) adds a transition node (same q, state s_r) under the node that
//!   reached it: ReachableActions descends the tree by these.
//! - SampleNewObjectPose (line 7) may add nothing: a new pose keeps clear of every other
//!   significant pose, and a small region has room for few. Lines 6-10 then go on with the plan
//!   they have, which the task planner would only return again; with no plan at all they draw
//!   again, up to [`EMPTY_ROUNDS`] rounds. In the thesis the loop always adds a pose.
//! - A probability set to 0 by "goal unreachable" stays 0 (a later success must not restore
//!   it to N_min / D_min), and a sub-goal that meets the static environment makes the action 0
//!   everywhere (sub-goals are generated free of it, so only a held object can do that).

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robots::Joints;

use super::domain::{Domain, Hits};
use super::prob::{ProbModel, ProbParams, Sample};
use super::state::SymState;
use super::task::{self, Strategy, TaskOutcome, TaskPlan, TaskSearch};
use super::tree::{Tree, dist2, extract, steer};

/// PROTAMP-RRT's settings (thesis §2.3.1 defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtampConfig {
    /// The probabilistic model's constants.
    pub prob: ProbParams,
    /// A priori action probability of the heuristic.
    pub p_h: f64,
    /// Replan when P(alpha_best) falls below P_best P_mult.
    pub p_mult: f64,
    /// Sample new poses while P_obj(alpha_best) <= P_low^(unreached sub-goals).
    pub p_low: f64,
    /// Probability of sampling the sub-goal.
    pub p_goal: f64,
    /// Sample new significant poses (false: the finite symbolic space).
    pub sample_poses: bool,
    /// Seed.
    pub seed: u64,
    /// Wall-clock budget.
    pub time_limit: Duration,
    /// Iteration budget of the main loop.
    pub max_iterations: usize,
    /// RRT step (rad, joint-space norm).
    pub step: f64,
    /// Search nodes per task planner call.
    pub max_task_nodes: usize,
    /// Bytes one task planner call may hold ([`task::TaskStats::bytes`]); past them the run
    /// ends "out of memory", as the thesis' A* ended when it filled the machine's RAM.
    pub max_task_bytes: Option<usize>,
    /// The task planner's search.
    pub task_strategy: Strategy,
}

impl Default for ProtampConfig {
    fn default() -> Self {
        ProtampConfig {
            prob: ProbParams::default(),
            p_h: 0.815,
            p_mult: 0.1,
            p_low: 0.8,
            p_goal: 0.3,
            sample_poses: false,
            seed: 0,
            time_limit: Duration::from_secs(60),
            max_iterations: 2_000_000,
            step: 0.3,
            max_task_nodes: 50_000,
            max_task_bytes: None,
            task_strategy: Strategy::Hybrid,
        }
    }
}

/// One action of a solution and the joint path that performs it (from the previous
/// sub-goal, or q0, to q_end(a)).
#[derive(Debug, Clone, PartialEq)]
pub struct SolvedAction {
    /// Action index in the domain.
    pub action: usize,
    /// Its name.
    pub name: String,
    /// The symbolic state the motion happens in.
    pub state: SymState,
    /// Joint path, from its first to its last waypoint.
    pub path: Vec<Joints>,
}

/// How a TAMP planner ended.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TampResult {
    /// The solution, if one was found.
    pub solution: Option<Vec<SolvedAction>>,
    /// Why not, when none was.
    pub failure: Option<String>,
    /// Wall time (s).
    pub planning_time_s: f64,
    /// Robot configurations in the tree.
    pub configurations: usize,
    /// Distinct symbolic states in the tree.
    pub symbolic_states: usize,
    /// Main-loop iterations.
    pub iterations: usize,
    /// Task planner calls.
    pub task_plans: usize,
    /// Wall time of each task planner call, in order (s).
    pub task_times_s: Vec<f64>,
    /// The most bytes one task planner call held ([`task::TaskStats::bytes`]).
    pub task_peak_bytes: usize,
    /// Significant poses sampled.
    pub sampled_poses: usize,
    /// Collision checks.
    pub collision_checks: usize,
    /// Every configuration of the tree (for recordings).
    pub tree: Vec<Joints>,
}

/// Rounds of pose sampling (50 draws per region each) that may add nothing while the task
/// planner finds no plan at all, before the run gives up.
const EMPTY_ROUNDS: usize = 20;

/// Run PROTAMP-RRT on `domain` from q0 and s0.
pub fn solve(domain: &mut Domain, cfg: &ProtampConfig) -> TampResult {
    let t0 = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut model = ProbModel::new(cfg.prob);
    let s0 = domain.initial_state();
    let q0 = domain.problem.home;
    let mut tree = Tree::new(q0, s0.clone());
    let search = TaskSearch {
        p_h: cfg.p_h,
        max_nodes: cfg.max_task_nodes,
        max_bytes: cfg.max_task_bytes,
        strategy: cfg.task_strategy,
    };
    let limits = domain.robot.chain.limits();
    let mut result = TampResult::default();
    let mut plan: Option<TaskPlan> = None;
    let mut p_best = 1.0;
    let mut r = 0usize;
    let mut last_goal: Option<(usize, usize)> = None;
    // Closest distance to the current sub-goal among the tree's nodes of its state.
    let mut best_dist = f64::INFINITY;
    // Task planning, with new poses sampled while the plan is unlikely (lines 4-11).
    let replan = |domain: &mut Domain,
                  model: &ProbModel,
                  tree: &mut Tree,
                  previous: Option<&TaskPlan>,
                  rng: &mut ChaCha8Rng,
                  result: &mut TampResult|
     -> Result<(TaskPlan, usize), String> {
        let bound = previous.map(|p| task::probability(model, p));
        let mut empty_rounds = 0;
        loop {
            result.task_plans += 1;
            let started = Instant::now();
            let (outcome, stats) =
                task::plan(&*domain, model, &s0, &search, bound.filter(|b| *b > 0.0));
            result.task_peak_bytes = result.task_peak_bytes.max(stats.bytes);
            let outcome = match outcome {
                // The bound may exclude everything once the previous plan got likelier.
                TaskOutcome::NoPlan if bound.is_some() => {
                    let (again, stats) = task::plan(&*domain, model, &s0, &search, None);
                    result.task_peak_bytes = result.task_peak_bytes.max(stats.bytes);
                    again
                }
                other => other,
            };
            result.task_times_s.push(started.elapsed().as_secs_f64());
            let found = match outcome {
                TaskOutcome::Plan(p) => Some(p),
                TaskOutcome::NoPlan => None,
                // No plan within the memory bound: with pose sampling, more poses make one
                // likelier (and easier to find); without, that is the end.
                TaskOutcome::NodeLimit if cfg.sample_poses => None,
                TaskOutcome::NodeLimit => return Err("task planner node limit".into()),
                TaskOutcome::OutOfMemory => {
                    return Err(format!(
                        "task planner out of memory: {:.2} GB held (the bound: {:.2} GB)",
                        result.task_peak_bytes as f64 / 1e9,
                        cfg.max_task_bytes.unwrap_or(0) as f64 / 1e9
                    ));
                }
            };
            if let Some(p) = &found {
                // Line 6 with equation 2.7: P_obj of the actions up to the first unreached one
                // against P_low to the number of unreached ones.
                let (r, _) = tree.reachable(p);
                let unreached = (p.actions.len() - r) as i32;
                let likely = task::probability_obj(model, p, r + 1) > cfg.p_low.powi(unreached);
                if likely || !cfg.sample_poses {
                    return Ok((found.expect("just matched"), r));
                }
            } else if !cfg.sample_poses {
                return Err("no symbolic plan: every action sequence has probability 0".into());
            }
            if t0.elapsed() > cfg.time_limit {
                return Err("time limit".into());
            }
            // SampleNewObjectPose on every region.
            let mut added = 0;
            for region in 0..domain.problem.regions.len() {
                if domain.sample_location(region, rng, 50).is_some() {
                    added += 1;
                }
            }
            result.sampled_poses += added;
            if added > 0 {
                empty_rounds = 0;
                continue;
            }
            // No region took a new pose (each is full of significant poses, or none of the
            // draws was reachable): the domain and the model are as they were, so the task
            // planner would return the same plan, and the loop of lines 6-10 would repeat it
            // until the time limit (the thrash of docs/results/chapter2.md). Go on with the
            // plan: the RRT's samples change the model. With no plan at all, only a new pose
            // can help: draw again, up to EMPTY_ROUNDS rounds.
            empty_rounds += 1;
            match found {
                Some(p) => {
                    let (r, _) = tree.reachable(&p);
                    return Ok((p, r));
                }
                None if empty_rounds >= EMPTY_ROUNDS => {
                    return Err(format!(
                        "no symbolic plan, and no region took a new pose in {EMPTY_ROUNDS} rounds"
                    ));
                }
                None => {}
            }
        }
    };
    for it in 0..cfg.max_iterations {
        result.iterations = it + 1;
        if t0.elapsed() > cfg.time_limit {
            tree.finish(&mut result, t0, Some("time limit".into()));
            return result;
        }
        let needs_plan = match &plan {
            None => true,
            Some(p) => task::probability(&model, p) < p_best * cfg.p_mult,
        };
        if needs_plan {
            match replan(
                domain,
                &model,
                &mut tree,
                plan.as_ref(),
                &mut rng,
                &mut result,
            ) {
                Ok((p, reach)) => {
                    p_best = task::probability(&model, &p);
                    r = reach;
                    plan = Some(p);
                }
                Err(why) => {
                    tree.finish(&mut result, t0, Some(why));
                    return result;
                }
            }
        }
        let p = plan.as_ref().expect("planned above");
        if r >= p.actions.len() {
            // Every sub-goal of the plan is already in the tree.
            let (_, last) = tree.reachable(p);
            result.solution = Some(extract(domain, &tree, last.expect("a reached action")));
            tree.finish(&mut result, t0, None);
            return result;
        }
        let a = p.actions[r];
        let s = tree.intern(&p.states[r]);
        let state = tree.states[s].clone();
        // The RRT aims at the pre-pose; the approach line from it to q_end(a) is checked
        // once, on the first visit, with the sub-goal itself.
        let approach = domain.actions[a].approach.clone();
        let q_goal = approach.q_pre;
        domain.set_state(&state);
        let first_visit = last_goal != Some((a, s));
        if first_visit {
            last_goal = Some((a, s));
            best_dist = tree.by_state[s]
                .iter()
                .map(|&i| dist2(&tree.q[i], &q_goal))
                .fold(f64::INFINITY, f64::min);
            // The sub-goal itself: Algorithm 2's "goal unreachable" test.
            let mut h = Hits::default();
            for q in &approach.line {
                result.collision_checks += 1;
                if domain.model().in_collision(q) {
                    let more = domain.hits(q);
                    h.environment |= more.environment;
                    for c in more.pairs {
                        if !h.pairs.contains(&c) {
                            h.pairs.push(c);
                        }
                    }
                }
            }
            if !h.is_empty() {
                model.update(
                    a,
                    &state,
                    &Sample::GoalUnreachable {
                        pairs: &h.pairs,
                        environment: h.environment,
                    },
                );
                continue;
            }
        }
        let towards_goal = first_visit || rng.random::<f64>() < cfg.p_goal;
        let target = if towards_goal {
            q_goal
        } else {
            std::array::from_fn(|i| {
                let l = limits[i];
                l.lower + rng.random::<f64>() * (l.upper - l.lower)
            })
        };
        // Extend greedily (RRT-Connect's connect): step towards the target until it is reached
        // or a step collides. Progress and the blocking collision each count as a sample.
        let mut node = tree.nearest(s, &target);
        let mut blocked = None;
        let mut reached = false;
        let mut closest = false;
        let mut progressed = false;
        loop {
            let (q_new, at_target) = steer(&tree.q[node], &target, cfg.step);
            let (h, checks) = domain.motion_hits(&tree.q[node], &q_new);
            result.collision_checks += checks;
            if !h.is_empty() {
                blocked = Some(h);
                break;
            }
            let d = dist2(&q_new, &q_goal);
            closest |= d < best_dist;
            best_dist = best_dist.min(d);
            node = tree.push(q_new, s, node);
            progressed = true;
            if at_target {
                reached = true;
                break;
            }
        }
        if progressed {
            model.update(a, &state, &Sample::Free { closest });
        }
        if let Some(h) = &blocked {
            model.update(
                a,
                &state,
                &Sample::Collision {
                    environment: h.environment,
                    pairs: &h.pairs,
                },
            );
        }
        if reached && towards_goal {
            // Down the approach to q_end(a), then the transition, then back out along the
            // approach in the new state when that is free (the retreat).
            let transition = tree.add_action(node, s, a, &approach, &p.states[r + 1]);
            if r + 1 == p.actions.len() {
                result.solution = Some(extract(domain, &tree, transition));
                tree.finish(&mut result, t0, None);
                return result;
            }
            result.collision_checks += tree.add_retreat(domain, transition, &approach);
            model.set_solved(a, &state);
            r += 1;
        }
    }
    tree.finish(&mut result, t0, Some("iteration limit".into()));
    result
}
