//! RRT-Connect (Kuffner & LaValle 2000) in joint space over a [`CollisionModel`]: two trees grown
//! from start and goal, each extension checked at a fixed joint-space resolution so no edge
//! tunnels through a thin obstacle, then random partial shortcuts and a last dense check of the
//! whole path. Seeded (ChaCha8): the same seed and inputs give the same path, bit for bit, as long
//! as the wall-clock budget does not cut the search short.

use std::cell::Cell;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robots::{DOF, JointLimit, Joints};

use crate::collision::CollisionModel;
use crate::constraint::UprightConstraint;
use crate::error::PlanError;

/// Planner settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RrtConfig {
    /// Seed of the sampler.
    pub seed: u64,
    /// Most extend-connect rounds.
    pub max_iterations: usize,
    /// Wall-clock budget on top of the iteration budget (None: iterations only).
    pub time_limit: Option<Duration>,
    /// Probability of sampling the other tree's root instead of a random state.
    pub goal_bias: f64,
    /// Longest tree edge (rad, Euclidean in joint space).
    pub max_step: f64,
    /// Largest change of any joint between two checked states of an edge (rad).
    pub edge_resolution: f64,
    /// Random shortcut attempts on the found path.
    pub shortcut_attempts: usize,
}

impl Default for RrtConfig {
    fn default() -> Self {
        RrtConfig {
            seed: 0,
            max_iterations: 20_000,
            time_limit: None,
            goal_bias: 0.05,
            max_step: 0.5,
            edge_resolution: 0.01,
            shortcut_attempts: 100,
        }
    }
}

/// A collision-free joint-space path: straight segments between waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPath {
    /// Waypoints, start first, goal last.
    pub waypoints: Vec<Joints>,
}

impl JointPath {
    /// Joint-space length (rad, Euclidean).
    pub fn length(&self) -> f64 {
        self.waypoints
            .windows(2)
            .map(|w| robots::joint_distance(&w[0], &w[1]))
            .sum()
    }

    /// Every state along the path with no joint changing more than `resolution` rad between
    /// consecutive states (waypoints included). A non-positive resolution gives the waypoints.
    pub fn interpolated(&self, resolution: f64) -> Vec<Joints> {
        let mut out: Vec<Joints> = self.waypoints.first().copied().into_iter().collect();
        for w in self.waypoints.windows(2) {
            let n = edge_steps(&w[0], &w[1], resolution);
            out.extend((1..=n).map(|k| lerp(&w[0], &w[1], k as f64 / n as f64)));
        }
        out
    }
}

/// What one query cost.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RrtStats {
    /// Extend-connect rounds run.
    pub iterations: usize,
    /// Nodes in both trees.
    pub nodes: usize,
    /// Collision checks (single configurations).
    pub collision_checks: usize,
    /// Waypoints before shortcutting.
    pub raw_waypoints: usize,
    /// Path length before shortcutting (rad).
    pub raw_length: f64,
    /// Wall-clock time (s).
    pub seconds: f64,
}

/// RRT-Connect over one collision model, within the robot's joint limits, optionally on the
/// manifold of an [`UprightConstraint`] (samples and extensions projected onto it, every
/// interpolated state of every edge checked against its tolerance).
#[derive(Debug)]
pub struct RrtConnect<'a> {
    model: &'a CollisionModel,
    limits: [JointLimit; DOF],
    constraint: Option<&'a UprightConstraint>,
    /// Largest distance any point of the robot or held box may travel between two checked
    /// states of an edge (m), on top of the joint-space resolution.
    max_sweep: Option<f64>,
    /// `CollisionModel::sweep_radii` of the model.
    radii: [f64; DOF],
    checks: Cell<usize>,
    validation: EdgeValidation,
}

/// How an edge's states are checked. Both answer whether every state of the edge is valid,
/// so plans are the same whichever is used, except where the solids a failed edge records
/// (`CollisionModel::record_hits`) differ because another colliding state was met first.
/// Certified is the default: on the planning benchmark cell it checks 2.7x fewer states and
/// plans the cell in 0.85x the rake's time on this project's 2-core VM (BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EdgeValidation {
    /// Every state, in batches of the collision model's lanes (VAMP's rake).
    Rake,
    /// The end, then bisection, each checked state's clearance certifying the neighbours
    /// it keeps free without a check of their own.
    #[default]
    Certified,
}

/// States per batch of the rake: the collision model's lanes.
const BATCH: usize = crate::collision::BATCH_LANES;

/// Default bound on the workspace motion between checked states (m). With every checked state
/// at least the margin clear, a point moving at most `s` between two of them is never farther
/// than `s / 2` from one of them: at `s <= 2 * margin` the whole edge is collision-free, not
/// only its samples.
pub const DEFAULT_MAX_SWEEP: f64 = 0.01;

/// Roots of a road tree that [`RrtConnect::plan_to_tree`] tries to reach by one straight edge
/// before searching.
pub const DIRECT_ROOTS: usize = 4;

/// Random draws a constrained sampler makes before giving up on one sample.
const PROJECTION_TRIES: usize = 20;

#[derive(Debug, Clone, Default)]
struct Tree {
    q: Vec<Joints>,
    parent: Vec<usize>,
    /// The first `roots` nodes are roots.
    roots: usize,
}

/// A tree kept between queries that share its roots: home for every pick of a cell, or the
/// deposit configurations for every transport of one held-box geometry. A query grows it from
/// its own state until the two meet ([`RrtConnect::plan_to_tree`]), so later queries start from
/// what earlier ones explored. Its nodes and edges must stay valid in every model it is used
/// with: the caller keeps it only while the obstacles it was checked against are still there
/// or have gone (boxes only leave a depalletization scene).
#[derive(Debug, Clone)]
pub struct RoadTree {
    tree: Tree,
}

impl RoadTree {
    /// A tree of its roots only (checked valid by the caller).
    pub fn new(roots: &[Joints]) -> RoadTree {
        RoadTree {
            tree: Tree::with_roots(roots),
        }
    }

    /// Nodes, roots included.
    pub fn len(&self) -> usize {
        self.tree.q.len()
    }

    /// Whether it has no node (not even a root).
    pub fn is_empty(&self) -> bool {
        self.tree.q.is_empty()
    }

    /// The roots.
    pub fn roots(&self) -> &[Joints] {
        &self.tree.q[..self.tree.roots]
    }
}

impl Tree {
    fn new(root: Joints) -> Tree {
        Tree::with_roots(&[root])
    }

    /// A forest: every root is its own parent.
    fn with_roots(roots: &[Joints]) -> Tree {
        Tree {
            q: roots.to_vec(),
            parent: (0..roots.len()).collect(),
            roots: roots.len(),
        }
    }

    /// The first node nearest `target` (linear scan; a node is dropped as soon as the first
    /// three joints already put it no nearer than the best so far).
    fn nearest(&self, target: &Joints) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, q) in self.q.iter().enumerate() {
            let near = (q[0] - target[0]).powi(2)
                + (q[1] - target[1]).powi(2)
                + (q[2] - target[2]).powi(2);
            if near >= best.0 {
                continue;
            }
            let d = near
                + (q[3] - target[3]).powi(2)
                + (q[4] - target[4]).powi(2)
                + (q[5] - target[5]).powi(2);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// Root-to-node waypoints.
    fn branch(&self, mut i: usize) -> Vec<Joints> {
        let mut out = vec![self.q[i]];
        while self.parent[i] != i {
            i = self.parent[i];
            out.push(self.q[i]);
        }
        out.reverse();
        out
    }
}

#[derive(PartialEq)]
enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

impl<'a> RrtConnect<'a> {
    /// A planner within `limits` (the robot's joint limits, `RobotModel::chain.limits()`, or
    /// tighter ones).
    pub fn new(model: &'a CollisionModel, limits: [JointLimit; DOF]) -> RrtConnect<'a> {
        RrtConnect {
            model,
            limits,
            constraint: None,
            max_sweep: Some(DEFAULT_MAX_SWEEP),
            radii: model.sweep_radii(),
            checks: Cell::new(0),
            validation: EdgeValidation::default(),
        }
    }

    /// Check edges the way `validation` says.
    pub fn with_edge_validation(mut self, validation: EdgeValidation) -> RrtConnect<'a> {
        self.validation = validation;
        self
    }

    /// Plan on the manifold of `constraint`: start, goal and every state of the path satisfy it.
    pub fn with_constraint(mut self, constraint: &'a UprightConstraint) -> RrtConnect<'a> {
        self.constraint = Some(constraint);
        self
    }

    /// The collision model it plans in.
    pub fn model(&self) -> &CollisionModel {
        self.model
    }

    /// Bound the workspace motion between checked states to `max_sweep` m (None: joint-space
    /// resolution only).
    pub fn with_max_sweep(mut self, max_sweep: Option<f64>) -> RrtConnect<'a> {
        self.max_sweep = max_sweep.filter(|s| s.is_finite() && *s > 0.0);
        self
    }

    /// Checked states an edge from `a` to `b` is cut into: enough that no joint moves more than
    /// `resolution` rad and no point more than the sweep bound between two of them.
    pub fn edge_steps(&self, a: &Joints, b: &Joints, resolution: f64) -> usize {
        let joint = edge_steps(a, b, resolution);
        let Some(sweep) = self.max_sweep else {
            return joint;
        };
        let travel: f64 = (0..DOF).map(|i| (a[i] - b[i]).abs() * self.radii[i]).sum();
        joint.max((travel / sweep).ceil() as usize)
    }

    /// Collision checks made by the last query.
    pub fn collision_checks(&self) -> usize {
        self.checks.get()
    }

    /// Whether `q` satisfies the constraint (if any) and is collision-free: the validity test
    /// of every state the planner keeps.
    pub fn valid(&self, q: &Joints) -> bool {
        if let Some(c) = self.constraint
            && !c.satisfied(q)
        {
            return false;
        }
        self.checks.set(self.checks.get() + 1);
        !self.model.in_collision(q)
    }

    fn free(&self, q: &Joints) -> bool {
        self.valid(q)
    }

    /// Whether the straight segment from `a` (known valid) to `b` is valid at `resolution`.
    pub fn segment_valid(&self, a: &Joints, b: &Joints, resolution: f64) -> bool {
        self.edge_free(a, b, resolution)
    }

    /// Whether the straight segment from `a` (known free) to `b` is free at `resolution`:
    /// whether each of its `edge_steps` states is valid, checked the planner's
    /// [`EdgeValidation`] way.
    fn edge_free(&self, a: &Joints, b: &Joints, resolution: f64) -> bool {
        match self.validation {
            EdgeValidation::Rake => self.edge_free_rake(a, b, resolution),
            EdgeValidation::Certified => self.edge_free_certified(a, b, resolution),
        }
    }

    /// [`EdgeValidation::Rake`]: the edge's states in batches of the collision model's lanes,
    /// each batch a run of neighbouring states (so its lanes share one look-up of the solids
    /// around each primitive: the sweep bound keeps them within centimetres), the batch at
    /// the end first (most extensions fail there), then the others in bisection order, so an
    /// obstacle across a long edge is met after a few batches.
    fn edge_free_rake(&self, a: &Joints, b: &Joints, resolution: f64) -> bool {
        let n = self.edge_steps(a, b, resolution);
        let tilt = self
            .constraint
            .map(|c| c.tilt_bound(&self.model.world_from_base()));
        let exact_tilt = |q: &Joints| self.constraint.is_none_or(|c| c.satisfied(q));
        let blocks = n.div_ceil(BATCH);
        let mut batch = Vec::with_capacity(BATCH);
        for block in bisection_order(blocks) {
            // Block j holds the states n - BATCH * j - (BATCH - 1) ..= n - BATCH * j (from 1).
            let top = n - BATCH * block;
            let bottom = top.saturating_sub(BATCH - 1).max(1);
            batch.clear();
            for k in (bottom..=top).rev() {
                batch.push(if k == n {
                    *b
                } else {
                    lerp(a, b, k as f64 / n as f64)
                });
            }
            self.checks.set(self.checks.get() + batch.len());
            if self
                .model
                .first_invalid(&batch, tilt.as_ref(), &exact_tilt)
                .is_some()
            {
                return false;
            }
        }
        true
    }

    /// [`EdgeValidation::Certified`]: the end first (most extensions fail there), then the
    /// states in between by bisection (the midpoint, then the quarters, ...), so an obstacle
    /// across a long edge is found after a few checks. A checked state's clearance
    /// (`CollisionModel::certified_steps`, and the tilt left to the constraint's tolerance)
    /// certifies the neighbours the robot reaches without using it up: those are valid
    /// without a check of their own. The answer is that of checking every state.
    fn edge_free_certified(&self, a: &Joints, b: &Joints, resolution: f64) -> bool {
        let n = self.edge_steps(a, b, resolution);
        // Per state step: each joint's change, and the largest turn of any body (each joint
        // turns what it carries by its own angle at most).
        let step: Joints = std::array::from_fn(|i| (b[i] - a[i]) / n as f64);
        let turn: f64 = step.iter().map(|d| d.abs()).sum();
        let Some(m) = self.probe(b, &step, turn) else {
            return false;
        };
        // (lo, hi, last state lo certifies, first state hi certifies).
        let mut intervals = std::collections::VecDeque::from([(0, n, 0, n.saturating_sub(m))]);
        while let Some((lo, hi, lo_reach, hi_reach)) = intervals.pop_front() {
            let (first, last) = (
                (lo + 1).max(lo_reach + 1),
                (hi - 1).min(hi_reach.wrapping_sub(1)),
            );
            if hi_reach == 0 || first > last || hi - lo < 2 {
                continue;
            }
            let mid = (first + last) / 2;
            let Some(m) = self.probe(&lerp(a, b, mid as f64 / n as f64), &step, turn) else {
                return false;
            };
            intervals.push_back((lo, mid, lo_reach, mid.saturating_sub(m)));
            intervals.push_back((mid, hi, mid + m, hi_reach));
        }
        true
    }

    /// Check state `q` of an edge whose states are `step` (per joint) and at most `turn` rad
    /// of any body's rotation apart: `None` when it is not valid, else how many states on
    /// each side it certifies.
    fn probe(&self, q: &Joints, step: &Joints, turn: f64) -> Option<usize> {
        // Rounding slack on the tilt bound (rad).
        const SLACK: f64 = 1e-9;
        let mut certified = usize::MAX / 4;
        if let Some(c) = self.constraint {
            let tilt = c.tilt(q);
            if tilt > c.tolerance() {
                return None;
            }
            let room = c.tolerance() - tilt - SLACK;
            certified = if room <= 0.0 {
                0
            } else if turn > 0.0 {
                (room / turn).floor().min(certified as f64) as usize
            } else {
                certified
            };
        }
        self.checks.set(self.checks.get() + 1);
        Some(certified.min(self.model.edge_state(q, step)?))
    }

    fn extend(&self, tree: &mut Tree, target: &Joints, cfg: &RrtConfig) -> Extend {
        let near = tree.nearest(target);
        self.extend_from(tree, near, target, cfg)
    }

    /// Extend from node `near` towards `target`.
    fn extend_from(
        &self,
        tree: &mut Tree,
        near: usize,
        target: &Joints,
        cfg: &RrtConfig,
    ) -> Extend {
        let from = tree.q[near];
        let d = squared_distance(&from, target).sqrt();
        let (to, reached) = if d <= cfg.max_step {
            (*target, true)
        } else {
            let step = lerp(&from, target, cfg.max_step / d);
            match self.constraint {
                None => (step, false),
                // Project the step back onto the manifold; it must still make progress.
                Some(c) => match c.project(&step, &self.limits) {
                    Some(p) if squared_distance(&p, target).sqrt() < d - 1e-9 => (p, false),
                    _ => return Extend::Trapped,
                },
            }
        };
        if !self.edge_free(&from, &to, cfg.edge_resolution) {
            return Extend::Trapped;
        }
        tree.q.push(to);
        tree.parent.push(near);
        let id = tree.q.len() - 1;
        if reached {
            Extend::Reached(id)
        } else {
            Extend::Advanced(id)
        }
    }

    fn check_input(&self, q: &Joints, is_start: bool) -> Result<(), PlanError> {
        if !q.iter().all(|v| v.is_finite()) {
            return Err(PlanError::BadInput(format!(
                "{} {q:?} is not finite",
                if is_start { "start" } else { "goal" }
            )));
        }
        if let Some(joint) = (0..DOF).find(|&i| !self.limits[i].contains(q[i], 1e-9)) {
            return Err(if is_start {
                PlanError::StartOutOfLimits { q: *q, joint }
            } else {
                PlanError::GoalOutOfLimits { q: *q, joint }
            });
        }
        if let Some(c) = self.constraint
            && !c.satisfied(q)
        {
            return Err(PlanError::ConstraintViolated {
                which: if is_start { "start" } else { "goal" },
                tilt: c.tilt(q),
                tolerance: c.tolerance(),
            });
        }
        let pairs = self.model.collisions(q);
        if !pairs.is_empty() {
            return Err(if is_start {
                PlanError::StartInCollision { pairs }
            } else {
                PlanError::GoalInCollision { pairs }
            });
        }
        Ok(())
    }

    /// A collision-free path from `start` to `goal`, with what it cost; or why there is none.
    pub fn plan(
        &self,
        start: &Joints,
        goal: &Joints,
        cfg: &RrtConfig,
    ) -> Result<(JointPath, RrtStats), PlanError> {
        self.plan_to_any(start, std::slice::from_ref(goal), cfg)
    }

    /// A path from `start` to whichever of `goals` the search reaches first (the goal tree is a
    /// forest rooted at every valid goal, e.g. the IK solutions of one pose). Invalid goals are
    /// skipped; when none is valid the first goal's error is returned.
    pub fn plan_to_any(
        &self,
        start: &Joints,
        goals: &[Joints],
        cfg: &RrtConfig,
    ) -> Result<(JointPath, RrtStats), PlanError> {
        let t0 = Instant::now();
        self.checks.set(0);
        check_config(cfg)?;
        if goals.is_empty() {
            return Err(PlanError::BadInput("no goal configuration given".into()));
        }
        self.check_input(start, true)?;
        let mut valid_goals = Vec::with_capacity(goals.len());
        let mut first_error = None;
        for g in goals {
            match self.check_input(g, false) {
                Ok(()) => valid_goals.push(*g),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if valid_goals.is_empty() {
            return Err(first_error.expect("goals is not empty"));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut stats = RrtStats::default();
        let direct = valid_goals
            .iter()
            .find(|g| self.edge_free(start, g, cfg.edge_resolution));
        let raw = match direct {
            Some(g) => vec![*start, *g],
            None => self.connect_trees(start, &valid_goals, cfg, &mut rng, &mut stats, t0)?,
        };
        Ok(self.finish(raw, cfg, &mut rng, stats, t0))
    }

    /// A path from `start` to one of the roots of `road`, grown in `road` (which keeps every
    /// node it gains, also when the query fails: drop the tree, or a copy of it, when those
    /// nodes may not stay valid). As in [`RrtConnect::plan_to_any`], a direct edge is tried
    /// first, to the [`DIRECT_ROOTS`] roots nearest the start.
    pub fn plan_to_tree(
        &self,
        start: &Joints,
        road: &mut RoadTree,
        cfg: &RrtConfig,
    ) -> Result<(JointPath, RrtStats), PlanError> {
        let t0 = Instant::now();
        self.checks.set(0);
        check_config(cfg)?;
        if road.is_empty() {
            return Err(PlanError::BadInput("the road tree has no root".into()));
        }
        self.check_input(start, true)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut stats = RrtStats::default();
        let mut nearest_roots: Vec<&Joints> = road.roots().iter().collect();
        nearest_roots
            .sort_by(|a, b| squared_distance(a, start).total_cmp(&squared_distance(b, start)));
        if let Some(g) = nearest_roots
            .into_iter()
            .take(DIRECT_ROOTS)
            .find(|g| self.edge_free(start, g, cfg.edge_resolution))
        {
            let raw = vec![*start, *g];
            return Ok(self.finish(raw, cfg, &mut rng, stats, t0));
        }
        let mut trees = [Tree::new(*start), std::mem::take(&mut road.tree)];
        let out = self.connect(&mut trees, cfg, &mut rng, &mut stats, t0);
        let [_, grown] = trees;
        road.tree = grown;
        let raw = out?;
        Ok(self.finish(raw, cfg, &mut rng, stats, t0))
    }

    /// Shortcut a raw path, re-check it as a whole, and fill in the stats.
    fn finish(
        &self,
        raw: Vec<Joints>,
        cfg: &RrtConfig,
        rng: &mut ChaCha8Rng,
        mut stats: RrtStats,
        t0: Instant,
    ) -> (JointPath, RrtStats) {
        stats.raw_waypoints = raw.len();
        let raw_path = JointPath { waypoints: raw };
        stats.raw_length = raw_path.length();
        let (short, unchecked) = self.shortcut(raw_path.clone(), cfg, rng);
        // Every edge of the raw path was checked when the trees grew, and every shortcut when it
        // was made; what neither checked are the pieces of old edges a shortcut cut at a new
        // waypoint: those are checked now, and should one fail the raw path is handed out.
        let pieces_free = unchecked.iter().all(|&k| {
            self.edge_free(
                &short.waypoints[k],
                &short.waypoints[k + 1],
                cfg.edge_resolution,
            )
        });
        let path = if pieces_free { short } else { raw_path };
        if cfg!(debug_assertions) {
            // Tests build with debug assertions: there every edge is checked again (the count of
            // checks left as a release build reports it).
            let checks = self.checks.get();
            assert!(
                self.path_free(&path, cfg.edge_resolution),
                "a path with a colliding edge"
            );
            self.checks.set(checks);
        }
        stats.collision_checks = self.checks.get();
        stats.seconds = t0.elapsed().as_secs_f64();
        (path, stats)
    }

    fn connect_trees(
        &self,
        start: &Joints,
        goals: &[Joints],
        cfg: &RrtConfig,
        rng: &mut ChaCha8Rng,
        stats: &mut RrtStats,
        t0: Instant,
    ) -> Result<Vec<Joints>, PlanError> {
        let mut trees = [Tree::new(*start), Tree::with_roots(goals)];
        self.connect(&mut trees, cfg, rng, stats, t0)
    }

    /// RRT-Connect between `trees[0]` (rooted at the start) and `trees[1]` (rooted at the
    /// goals): the path from the start to a goal root.
    fn connect(
        &self,
        trees: &mut [Tree; 2],
        cfg: &RrtConfig,
        rng: &mut ChaCha8Rng,
        stats: &mut RrtStats,
        t0: Instant,
    ) -> Result<Vec<Joints>, PlanError> {
        let mut a = 0;
        for it in 0..cfg.max_iterations {
            stats.iterations = it + 1;
            if let Some(limit) = cfg.time_limit
                && t0.elapsed() > limit
            {
                return Err(PlanError::TimeExhausted {
                    seconds: limit.as_secs_f64(),
                    iterations: it,
                    nodes: trees[0].q.len() + trees[1].q.len(),
                });
            }
            let b = 1 - a;
            let target = if rng.random::<f64>() < cfg.goal_bias {
                // One root: no draw, so single-goal queries keep their random sequence.
                let roots = trees[b].roots;
                trees[b].q[if roots > 1 {
                    rng.random_range(0..roots)
                } else {
                    0
                }]
            } else {
                self.sample(rng)
            };
            let new = match self.extend(&mut trees[a], &target, cfg) {
                Extend::Trapped => None,
                Extend::Advanced(i) | Extend::Reached(i) => Some(i),
            };
            if let Some(new) = new {
                let q_new = trees[a].q[new];
                // Connect: step the other tree towards the new node until blocked or there.
                // After the first step the node just added is the nearest to the target (it
                // lies on the segment towards it), so only the first step searches the tree.
                let mut near = trees[b].nearest(&q_new);
                loop {
                    match self.extend_from(&mut trees[b], near, &q_new, cfg) {
                        Extend::Trapped => break,
                        Extend::Advanced(i) => near = i,
                        Extend::Reached(j) => {
                            stats.nodes = trees[0].q.len() + trees[1].q.len();
                            let mut from_a = trees[a].branch(new);
                            let mut from_b = trees[b].branch(j);
                            from_b.pop(); // q_new twice
                            from_b.reverse();
                            from_a.extend(from_b);
                            if a == 1 {
                                from_a.reverse();
                            }
                            return Ok(from_a);
                        }
                    }
                }
            }
            a = b;
        }
        stats.nodes = trees[0].q.len() + trees[1].q.len();
        Err(PlanError::IterationsExhausted {
            iterations: cfg.max_iterations,
            nodes: stats.nodes,
        })
    }

    fn sample(&self, rng: &mut ChaCha8Rng) -> Joints {
        let Some(c) = self.constraint else {
            return self.sample_box(rng);
        };
        for _ in 0..PROJECTION_TRIES {
            if let Some(q) = c.project(&self.sample_box(rng), &self.limits) {
                return q;
            }
        }
        // Off the manifold: the extension towards it is projected anyway.
        self.sample_box(rng)
    }

    fn sample_box(&self, rng: &mut ChaCha8Rng) -> Joints {
        std::array::from_fn(|i| {
            let (lo, hi) = (self.limits[i].lower, self.limits[i].upper);
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        })
    }

    /// Random partial shortcuts: two random points on two different segments, joined by a
    /// straight edge when it is free (the points lie on checked edges, so they are free).
    /// Returns the path and the indices of its segments that no check has seen as they stand:
    /// the pieces of old edges between an old waypoint and a new one.
    fn shortcut(
        &self,
        mut path: JointPath,
        cfg: &RrtConfig,
        rng: &mut ChaCha8Rng,
    ) -> (JointPath, Vec<usize>) {
        // Per segment: whether it was checked exactly as it stands.
        let mut checked = vec![true; path.waypoints.len().saturating_sub(1)];
        for _ in 0..cfg.shortcut_attempts {
            let segments = path.waypoints.len() - 1;
            if segments < 2 {
                break;
            }
            let i = rng.random_range(0..segments);
            let j = rng.random_range(0..segments);
            let (i, j) = if i <= j { (i, j) } else { (j, i) };
            let (ti, tj) = (rng.random::<f64>(), rng.random::<f64>());
            if i == j {
                continue;
            }
            let w = &path.waypoints;
            let pa = lerp(&w[i], &w[i + 1], ti);
            let pb = lerp(&w[j], &w[j + 1], tj);
            if self.edge_free(&pa, &pb, cfg.edge_resolution) {
                // w[..=i], pa, pb, w[j + 1..], a waypoint equal to the one before dropped (as
                // `dedup` does), each with whether the segment ending at it was checked as it
                // stands: not the pieces w[i] -> pa and pb -> w[j + 1].
                let old = |k: usize| (w[k], k.checked_sub(1).is_none_or(|s| checked[s]));
                let items = (0..=i)
                    .map(old)
                    .chain([(pa, false), (pb, true), (w[j + 1], false)])
                    .chain((j + 2..w.len()).map(old));
                let mut next: Vec<Joints> = Vec::with_capacity(w.len() + 2);
                let mut flags = Vec::with_capacity(w.len() + 1);
                for (q, flag) in items {
                    if next.last() != Some(&q) {
                        if !next.is_empty() {
                            flags.push(flag);
                        }
                        next.push(q);
                    }
                }
                path.waypoints = next;
                checked = flags;
            }
        }
        let unchecked = (0..checked.len()).filter(|&k| !checked[k]).collect();
        (path, unchecked)
    }

    /// Whether every state along `path` at `resolution` is free (the first included).
    pub fn path_free(&self, path: &JointPath, resolution: f64) -> bool {
        let w = &path.waypoints;
        w.first().is_none_or(|q| self.free(q))
            && w.windows(2)
                .all(|s| self.edge_free(&s[0], &s[1], resolution))
    }
}

/// The settings a query can run with.
fn check_config(cfg: &RrtConfig) -> Result<(), PlanError> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(cfg.max_step)
        || !positive(cfg.edge_resolution)
        || !(0.0..=1.0).contains(&cfg.goal_bias)
    {
        return Err(PlanError::BadInput(format!(
            "max_step {} and edge_resolution {} must be > 0, goal_bias {} in [0, 1]",
            cfg.max_step, cfg.edge_resolution, cfg.goal_bias
        )));
    }
    Ok(())
}

/// 0..n with 0 first, then the rest by bisection (the middle, then the quarters, ...).
fn bisection_order(n: usize) -> impl Iterator<Item = usize> {
    let mut queue = std::collections::VecDeque::new();
    if n > 1 {
        queue.push_back((1, n));
    }
    let rest = std::iter::from_fn(move || {
        let (lo, hi) = queue.pop_front()?;
        let mid = lo + (hi - lo) / 2;
        if lo < mid {
            queue.push_back((lo, mid));
        }
        if mid + 1 < hi {
            queue.push_back((mid + 1, hi));
        }
        Some(mid)
    });
    (n > 0).then_some(0).into_iter().chain(rest)
}

/// Segments needed so no joint moves more than `resolution` rad per segment (at least 1).
fn edge_steps(a: &Joints, b: &Joints, resolution: f64) -> usize {
    if resolution.is_nan() || resolution <= 0.0 {
        return 1;
    }
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    ((max / resolution).ceil() as usize).max(1)
}

fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

fn squared_distance(a: &Joints, b: &Joints) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

#[cfg(test)]
mod tests {
    use super::bisection_order;

    #[test]
    fn bisection_order_visits_every_block_once_the_end_first() {
        for n in 0..40 {
            let order: Vec<usize> = bisection_order(n).collect();
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "{n}: {order:?}");
            if n > 0 {
                assert_eq!(order[0], 0);
            }
        }
        assert_eq!(bisection_order(5).collect::<Vec<_>>(), [0, 3, 2, 4, 1]);
    }
}
