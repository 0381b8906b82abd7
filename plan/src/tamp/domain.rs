//! The geometric side of a TAMP problem: significant poses (locations), the pick and place
//! actions with their sub-goal configurations (thesis §2.3.2), and a collision model that can
//! be put in any symbolic state and says which object/pose pairs a configuration hits.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use robots::{EndEffector, IkOptions, Joints, RobotModel, joint_distance};
use world::tamp::{GoalTarget, GraspFace, PLACE_CLEARANCE, RegionPose, TampProblem};
use world::{GripperId, Scene};

use super::state::{Pair, SymState};
use super::task::TaskDomain;
use crate::{CollisionModel, HeldBox, RrtConnect};

/// Collision margin of the TAMP planners (m).
pub const TAMP_MARGIN: f64 = 0.002;

/// Default length of the straight approach to a grasp or a placement (m): the RRT aims at
/// the pre-pose this far out along the grasp face normal, as MoveIt's pick and place do.
/// 12 cm rather than 8: on a first Culprit layout (a side slot 3 mm wider than the gripper each
/// side) the grasp through the slot then started 4 cm clear of it, and 4 of 5 seeds solved it
/// within 20 s instead of 1 (BENCHMARKS.md).
pub const APPROACH: f64 = 0.12;

/// A sub-goal with its approach: the pre-pose configuration, the joint-space line from it to
/// q_end (0.01 rad steps, both ends included; the same IK branch, so nearly straight in
/// Cartesian space over a few cm).
#[derive(Debug, Clone, PartialEq)]
pub struct Approach {
    /// q_end(a).
    pub q_end: Joints,
    /// The pre-pose.
    pub q_pre: Joints,
    /// q_pre .. q_end.
    pub line: Vec<Joints>,
}

/// Settings of the action generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DomainOptions {
    /// Turns of the gripper about a face normal per grasp face (1-4, quarter turns).
    pub turns: usize,
    /// IK solutions kept per grasp and location (nearest q0 first).
    pub ik_per_grasp: usize,
    /// Collision margin (m).
    pub margin: f64,
    /// Straight approach length (m).
    pub approach: f64,
}

impl Default for DomainOptions {
    fn default() -> Self {
        DomainOptions {
            turns: 2,
            ik_per_grasp: 2,
            margin: TAMP_MARGIN,
            approach: APPROACH,
        }
    }
}

/// Clearance each side of an object's footprint that a sampled pose keeps from the other
/// significant poses (m): the 0.1 m gripper over a 0.08 m box overhangs it by 1 cm a side, and
/// 2 cm leave room for its approach.
pub const POSE_CLEARANCE: f64 = 0.02;

/// A significant object pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Location {
    /// Object `o`'s start pose (only `o` may be there).
    Start(usize),
    /// A pose on a region (predefined or sampled).
    OnRegion(RegionPose),
}

/// A grasp: which face, which quarter turn about its normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Grasp {
    /// Face.
    pub face: GraspFace,
    /// Quarter turns about the face normal.
    pub turn: usize,
}

/// What an action does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActionKind {
    /// Approach the object at `from` with the gripper empty and attach it.
    Pick,
    /// Carry the object held by pick action `pick` to `to` and release it.
    Place {
        /// The pick whose grasp it continues.
        pick: usize,
    },
}

/// A symbolic action with its sub-goal configuration q_end(a).
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    /// Pick or place.
    pub kind: ActionKind,
    /// Object index.
    pub object: usize,
    /// Location the object is taken from (pick) or was taken from (place).
    pub from: usize,
    /// Location it ends at (pick: `from`).
    pub to: usize,
    /// The grasp.
    pub grasp: Grasp,
    /// q_end(a).
    pub q_end: Joints,
    /// The pre-pose the approach starts from, and the line to q_end.
    pub approach: Approach,
}

/// The collision world and the action space of one problem.
pub struct Domain {
    /// The problem.
    pub problem: TampProblem,
    /// The robot.
    pub robot: RobotModel,
    /// The 0.1 x 0.1 x 0.11 m vacuum block.
    pub gripper: EndEffector,
    /// Significant poses L.
    pub locations: Vec<Location>,
    /// Actions A.
    pub actions: Vec<Action>,
    opts: DomainOptions,
    /// Goals as poses (the finite symbolic space) rather than regions.
    finite: bool,
    model: CollisionModel,
    /// Environment solid name -> the pair it stands for.
    slot_pairs: HashMap<String, Pair>,
    /// The state the model is in.
    current: Option<SymState>,
    /// Sub-goal configurations by (object, grasp, location): picks' and places' alike.
    configs: HashMap<(usize, Grasp, usize), Vec<Approach>>,
    /// Pick actions by (object, grasp).
    picks: HashMap<(usize, Grasp), Vec<usize>>,
    /// Pick actions by (object, location): the candidates when nothing is held.
    picks_at: HashMap<(usize, usize), Vec<usize>>,
    /// Place actions by the pick they follow: the candidates while it holds.
    places_of: HashMap<usize, Vec<usize>>,
}

/// What a configuration or a motion hit.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Hits {
    /// The static environment or the robot itself.
    pub environment: bool,
    /// Object/pose pairs.
    pub pairs: Vec<Pair>,
}

impl Hits {
    /// Nothing hit.
    pub fn is_empty(&self) -> bool {
        !self.environment && self.pairs.is_empty()
    }
}

fn slot_name(object: &str, location: usize) -> String {
    format!("{object}@{location}")
}

impl Domain {
    /// Build the collision world, the predefined locations and their actions. `finite`: the
    /// goals are the problem's goal poses (no pose sampling), else its goal regions.
    pub fn new(
        problem: &TampProblem,
        opts: DomainOptions,
        finite: bool,
    ) -> Result<Domain, robots::RobotsError> {
        let robot = RobotModel::load(problem.robot)?;
        let gripper = EndEffector::new(GripperId::VacuumBlock, None);
        let scene = Scene {
            world_from_robot_base: problem.world_from_base,
            objects: Vec::new(),
            boxes: Vec::new(),
            world_from_deposit: None,
        };
        let mut model = CollisionModel::new(&robot, Some(&gripper), &scene, opts.margin);
        for o in &problem.obstacles {
            model.add_box(&o.name, o.world_from_box, o.size);
        }
        let mut d = Domain {
            problem: problem.clone(),
            robot,
            gripper,
            locations: Vec::new(),
            actions: Vec::new(),
            opts,
            finite,
            model,
            slot_pairs: HashMap::new(),
            current: None,
            configs: HashMap::new(),
            picks: HashMap::new(),
            picks_at: HashMap::new(),
            places_of: HashMap::new(),
        };
        for o in 0..problem.objects.len() {
            d.add_location(Location::Start(o));
        }
        // The unlimited symbolic space starts without predefined poses: it samples its own.
        if finite {
            for p in problem.poses.clone() {
                d.add_location(Location::OnRegion(p));
            }
        }
        Ok(d)
    }

    /// The initial symbolic state s0: every object at its start.
    pub fn initial_state(&self) -> SymState {
        SymState {
            at: (0..self.problem.objects.len() as u32).collect(),
            held: None,
        }
    }

    /// The objects that may stand at location `l`.
    fn allowed(&self, l: &Location) -> Vec<usize> {
        match *l {
            Location::Start(o) => vec![o],
            Location::OnRegion(p) => (0..self.problem.objects.len())
                .filter(|&o| {
                    let ob = &self.problem.objects[o];
                    ob.regions.contains(&p.region)
                        && self.problem.regions[p.region].holds(&ob.size, p.xy, p.yaw)
                })
                .collect(),
        }
    }

    /// `world_from_object` of object `o` at location `l`.
    pub fn world_from_object(&self, o: usize, l: usize) -> Isometry3<f64> {
        match self.locations[l] {
            Location::Start(_) => self.problem.objects[o].world_from_start,
            Location::OnRegion(p) => self.problem.world_from_object_at(o, &p),
        }
    }

    /// `object_from_tcp` of a grasp: the TCP at the face centre, PLACE_CLEARANCE out, its z into
    /// the face, turned `turn` quarter turns about the normal.
    fn object_from_tcp(&self, o: usize, g: Grasp) -> Isometry3<f64> {
        let size = self.problem.objects[o].size;
        let n = g.face.normal();
        let extent = (n.x.abs() * size.x + n.y.abs() * size.y + n.z.abs() * size.z) / 2.0;
        let z = -n;
        let u = if g.face == GraspFace::Top {
            Vector3::x()
        } else {
            Vector3::z()
        };
        let x = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(z),
            g.turn as f64 * std::f64::consts::FRAC_PI_2,
        ) * u;
        let y = z.cross(&x);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Isometry3::from_parts(
            Translation3::from(n * (extent + PLACE_CLEARANCE)),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// `flange_from_object` while object `o` is held with grasp `g`.
    pub fn flange_from_object(&self, o: usize, g: Grasp) -> Isometry3<f64> {
        (self.object_from_tcp(o, g) * self.gripper.flange_from_tcp.inverse()).inverse()
    }

    fn held_box(&self, o: usize, g: Grasp) -> HeldBox {
        HeldBox {
            flange_from_box: self.flange_from_object(o, g),
            size: self.problem.objects[o].size,
        }
    }

    /// Sub-goals for grasp `g` of object `o` at location `l`: IK solutions nearest q0 first,
    /// each with its approach from APPROACH out along the face normal, all free of the static
    /// environment (with the object held when `held`).
    fn grasp_configs(&mut self, o: usize, g: Grasp, l: usize, held: bool) -> Vec<Approach> {
        let world_from_object = self.world_from_object(o, l);
        let world_from_flange = world_from_object * self.flange_from_object(o, g).inverse();
        let out_dir = world_from_object.rotation * g.face.normal();
        let world_from_pre = Translation3::from(out_dir * self.opts.approach) * world_from_flange;
        let base_from_world = self.problem.world_from_base.inverse();
        let ik = IkOptions {
            seed: 0x7a3b,
            ..IkOptions::default()
        };
        let mut sols = self
            .robot
            .ik_all(&(base_from_world * world_from_flange), &ik);
        let pres = self.robot.ik_all(&(base_from_world * world_from_pre), &ik);
        let home = self.problem.home;
        sols.sort_by(|a, b| joint_distance(a, &home).total_cmp(&joint_distance(b, &home)));
        self.set_environment_only();
        if held {
            self.model.hold_box(self.held_box(o, g));
        }
        let checker = RrtConnect::new(&self.model, self.robot.chain.limits());
        let mut out = Vec::new();
        for q in sols {
            if out.len() >= self.opts.ik_per_grasp {
                break;
            }
            // The pre-pose on the same IK branch: the nearest solution, well under a radian away.
            let Some(pre) = pres
                .iter()
                .min_by(|a, b| joint_distance(a, &q).total_cmp(&joint_distance(b, &q)))
                .filter(|p| joint_distance(p, &q) < 0.5)
            else {
                continue;
            };
            let n = checker.edge_steps(pre, &q, 0.01).max(1);
            let line: Vec<Joints> = (0..=n)
                .map(|k| {
                    let t = k as f64 / n as f64;
                    std::array::from_fn(|i| pre[i] + (q[i] - pre[i]) * t)
                })
                .collect();
            if line.iter().all(|s| !self.model.in_collision(s)) {
                out.push(Approach {
                    q_end: q,
                    q_pre: *pre,
                    line,
                });
            }
        }
        self.model.release_box();
        out
    }

    fn grasps_of(&self, o: usize) -> Vec<Grasp> {
        let mut out = Vec::new();
        for &face in &self.problem.objects[o].grasps {
            for turn in 0..self.opts.turns.clamp(1, 4) {
                out.push(Grasp { face, turn });
            }
        }
        out
    }

    /// Disable every object slot (the model then holds the static environment only).
    fn set_environment_only(&mut self) {
        if let Some(s) = self.current.take() {
            for c in s.pairs() {
                let name = slot_name(
                    &self.problem.objects[c.object as usize].name,
                    c.location as usize,
                );
                self.model.set_enabled(&name, false);
            }
        }
        self.model.release_box();
    }

    /// Add a significant pose with its actions; returns its index. A location where no object
    /// has a free grasp configuration is kept (it can still hold a start) but adds no action.
    pub fn add_location(&mut self, loc: Location) -> usize {
        let l = self.locations.len();
        self.locations.push(loc);
        for o in self.allowed(&loc) {
            let name = slot_name(&self.problem.objects[o].name, l);
            let size = self.problem.objects[o].size;
            let pose = self.world_from_object(o, l);
            // Put the model back in its state after adding (new slots start enabled).
            let state = self.current.clone();
            self.set_environment_only();
            self.model.add_box(&name, pose, size);
            self.model.set_enabled(&name, false);
            self.slot_pairs.insert(
                name,
                Pair {
                    object: o as u32,
                    location: l as u32,
                },
            );
            if let Some(s) = state {
                self.set_state(&s);
            }
            for g in self.grasps_of(o) {
                let picks_cfg = self.grasp_configs(o, g, l, false);
                let place_cfg = self.grasp_configs(o, g, l, true);
                // Places into l from every earlier pick of this grasp elsewhere.
                let earlier: Vec<usize> = self.picks.get(&(o, g)).cloned().unwrap_or_default();
                for &p in &earlier {
                    if self.actions[p].from != l {
                        for q in &place_cfg {
                            self.push_place(p, l, q.clone());
                        }
                    }
                }
                for q in picks_cfg {
                    let p = self.actions.len();
                    self.actions.push(Action {
                        kind: ActionKind::Pick,
                        object: o,
                        from: l,
                        to: l,
                        grasp: g,
                        q_end: q.q_end,
                        approach: q,
                    });
                    self.picks.entry((o, g)).or_default().push(p);
                    self.picks_at.entry((o, l)).or_default().push(p);
                    // Places of the new pick into every other location it has configurations at.
                    let targets: Vec<(usize, Vec<Approach>)> = self
                        .configs
                        .iter()
                        .filter(|((oo, gg, ll), _)| *oo == o && *gg == g && *ll != l)
                        .map(|((_, _, ll), qs)| (*ll, qs.clone()))
                        .collect();
                    let mut targets = targets;
                    targets.sort_by_key(|(ll, _)| *ll);
                    for (ll, qs) in targets {
                        for q in qs {
                            self.push_place(p, ll, q);
                        }
                    }
                }
                self.configs.insert((o, g, l), place_cfg);
            }
        }
        l
    }

    fn push_place(&mut self, pick: usize, to: usize, q: Approach) {
        let p = &self.actions[pick];
        let a = Action {
            kind: ActionKind::Place { pick },
            object: p.object,
            from: p.from,
            to,
            grasp: p.grasp,
            q_end: q.q_end,
            approach: q,
        };
        self.places_of
            .entry(pick)
            .or_default()
            .push(self.actions.len());
        self.actions.push(a);
    }

    /// Sample a new pose on region `region` (uniform over the centres where the smallest
    /// allowed object fits, yaw 0) that some allowed object can be grasped at: up to `tries`
    /// draws. Returns the new location.
    pub fn sample_location(
        &mut self,
        region: usize,
        rng: &mut impl Rng,
        tries: usize,
    ) -> Option<usize> {
        let r = self.problem.regions[region].clone();
        let objects: Vec<usize> = (0..self.problem.objects.len())
            .filter(|&o| self.problem.objects[o].regions.contains(&region))
            .collect();
        for _ in 0..tries {
            let xy = [
                r.center.x + (rng.random::<f64>() - 0.5) * r.size[0],
                r.center.y + (rng.random::<f64>() - 0.5) * r.size[1],
            ];
            let pose = RegionPose {
                region,
                xy,
                yaw: 0.0,
            };
            let reachable = objects.iter().any(|&o| {
                self.problem.regions[region].holds(&self.problem.objects[o].size, xy, 0.0)
                    && self.grasps_of(o).into_iter().any(|g| {
                        let world_from_flange = self.problem.world_from_object_at(o, &pose)
                            * self.flange_from_object(o, g).inverse();
                        let base_from_flange =
                            self.problem.world_from_base.inverse() * world_from_flange;
                        !self
                            .robot
                            .ik_all(&base_from_flange, &IkOptions::default())
                            .is_empty()
                    })
            });
            if reachable && !self.overlaps_a_location(&pose, &objects) {
                return Some(self.add_location(Location::OnRegion(pose)));
            }
        }
        None
    }

    /// Whether the footprint of the largest of `objects` at `pose`, widened by the gripper's
    /// overhang ([`POSE_CLEARANCE`] each side), overlaps another significant pose's. Two
    /// objects can never stand on overlapping poses, so such a pose only grows the symbolic
    /// space with states that fail (each pick and place variant once, the probabilistic model
    /// being per action). Rectangles are compared axis-aligned, each the bounding box of its
    /// footprint turned by its yaw.
    fn overlaps_a_location(&self, pose: &RegionPose, objects: &[usize]) -> bool {
        let half = |size: &Vector3<f64>, yaw: f64| {
            let (s, c) = yaw.sin_cos();
            [
                (c.abs() * size.x + s.abs() * size.y) / 2.0 + POSE_CLEARANCE,
                (s.abs() * size.x + c.abs() * size.y) / 2.0 + POSE_CLEARANCE,
            ]
        };
        let largest = |obs: &mut dyn Iterator<Item = usize>| {
            obs.map(|o| self.problem.objects[o].size)
                .fold(Vector3::zeros(), |m: Vector3<f64>, s| m.sup(&s))
        };
        let mine = half(&largest(&mut objects.iter().copied()), pose.yaw);
        let world = |o: usize, l: usize| {
            let t = self.world_from_object(o, l).translation.vector;
            [t.x, t.y]
        };
        (0..self.locations.len()).any(|l| {
            let (xy, other) = match self.locations[l] {
                Location::Start(o) => (
                    world(o, l),
                    half(&self.problem.objects[o].size, {
                        let r = self.problem.objects[o].world_from_start.rotation;
                        r.euler_angles().2
                    }),
                ),
                Location::OnRegion(p) => {
                    let allowed: Vec<usize> = (0..self.problem.objects.len())
                        .filter(|&o| self.problem.objects[o].regions.contains(&p.region))
                        .collect();
                    (p.xy, half(&largest(&mut allowed.into_iter()), p.yaw))
                }
            };
            (xy[0] - pose.xy[0]).abs() < mine[0] + other[0]
                && (xy[1] - pose.xy[1]).abs() < mine[1] + other[1]
        })
    }

    /// Put the collision model in state `s`: its objects at their locations, the held one on
    /// the flange.
    pub fn set_state(&mut self, s: &SymState) {
        if self.current.as_ref() == Some(s) {
            return;
        }
        self.set_environment_only();
        for c in s.pairs() {
            let name = slot_name(
                &self.problem.objects[c.object as usize].name,
                c.location as usize,
            );
            self.model.set_enabled(&name, true);
        }
        if let Some((o, pick)) = s.held {
            let g = self.actions[pick as usize].grasp;
            self.model.hold_box(self.held_box(o as usize, g));
        }
        self.current = Some(s.clone());
    }

    /// The settings it was built with.
    pub fn options(&self) -> DomainOptions {
        self.opts
    }

    /// Whether its goals are poses (the finite symbolic space).
    pub fn finite(&self) -> bool {
        self.finite
    }

    /// The collision model (in the last state set).
    pub fn model(&self) -> &CollisionModel {
        &self.model
    }

    /// What `q` hits in the current state.
    pub fn hits(&self, q: &Joints) -> Hits {
        let mut h = Hits::default();
        for (_, solid) in self.model.collisions(q) {
            match self.slot_pairs.get(&solid) {
                Some(c) => {
                    if !h.pairs.contains(c) {
                        h.pairs.push(*c);
                    }
                }
                None => h.environment = true,
            }
        }
        h.pairs.sort();
        h
    }

    /// Check the straight motion `a` -> `b` in the current state at 0.01 rad and the sweep
    /// bound (`a` known free): what the first colliding state hits, and the checks made.
    pub fn motion_hits(&self, a: &Joints, b: &Joints) -> (Hits, usize) {
        let checker = RrtConnect::new(&self.model, self.robot.chain.limits());
        let n = checker.edge_steps(a, b, 0.01).max(1);
        for k in 1..=n {
            let t = k as f64 / n as f64;
            let q: Joints = std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t);
            if self.model.in_collision(&q) {
                return (self.hits(&q), k);
            }
        }
        (Hits::default(), n)
    }

    /// Whether action `a` is applicable in `s`, and the state it leads to.
    pub fn apply(&self, a: usize, s: &SymState) -> Option<SymState> {
        let act = &self.actions[a];
        let o = act.object as u32;
        match act.kind {
            ActionKind::Pick => {
                if s.held.is_some() || s.at[act.object] != act.from as u32 {
                    return None;
                }
                let mut n = s.clone();
                n.held = Some((o, a as u32));
                Some(n)
            }
            ActionKind::Place { pick } => {
                if s.held != Some((o, pick as u32)) || s.occupied(act.to as u32) {
                    return None;
                }
                let mut n = s.clone();
                n.at[act.object] = act.to as u32;
                n.held = None;
                Some(n)
            }
        }
    }

    /// Whether object `o` at location `l` meets goal target `t`.
    fn meets(&self, o: usize, l: usize, t: GoalTarget) -> bool {
        match (t, self.locations[l]) {
            (GoalTarget::Region(r), Location::OnRegion(p)) => {
                p.region == r
                    && self.problem.regions[r].holds(&self.problem.objects[o].size, p.xy, p.yaw)
            }
            (GoalTarget::Pose(i), Location::OnRegion(p)) => p == self.problem.poses[i],
            (_, Location::Start(_)) => false,
        }
    }

    /// Every object/pose pair an object may take (one per slot of the collision world), sorted.
    pub fn all_pairs(&self) -> Vec<Pair> {
        let mut v: Vec<Pair> = self.slot_pairs.values().copied().collect();
        v.sort();
        v
    }

    /// The goal as pairs, in the finite space: each goal object at the location of its goal
    /// pose (`None` when a goal has no pose or its pose is not a location).
    pub fn goal_pairs(&self) -> Option<Vec<Pair>> {
        self.problem
            .goals
            .iter()
            .map(|g| {
                let pose = self.problem.poses[g.pose?];
                let l = self
                    .locations
                    .iter()
                    .position(|l| *l == Location::OnRegion(pose))?;
                Some(Pair {
                    object: g.object as u32,
                    location: l as u32,
                })
            })
            .collect()
    }

    /// A readable name of action `a`.
    pub fn action_name(&self, a: usize) -> String {
        let act = &self.actions[a];
        let o = &self.problem.objects[act.object].name;
        let face = act.grasp.face.as_str();
        match act.kind {
            ActionKind::Pick => format!("pick({o}, L{}, {face}/{})", act.from, act.grasp.turn),
            ActionKind::Place { .. } => {
                format!(
                    "place({o}, L{} -> L{}, {face}/{})",
                    act.from, act.to, act.grasp.turn
                )
            }
        }
    }
}

impl TaskDomain for Domain {
    fn successors(&self, s: &SymState, out: &mut Vec<(usize, SymState)>) {
        match s.held {
            Some((_, pick)) => {
                for &a in self.places_of.get(&(pick as usize)).into_iter().flatten() {
                    if let Some(n) = self.apply(a, s) {
                        out.push((a, n));
                    }
                }
            }
            None => {
                for (o, &l) in s.at.iter().enumerate() {
                    for &a in self.picks_at.get(&(o, l as usize)).into_iter().flatten() {
                        if let Some(n) = self.apply(a, s) {
                            out.push((a, n));
                        }
                    }
                }
            }
        }
    }

    /// Every goal object needs a location of its own that meets its goal and that a place
    /// action of the object reaches: a matching of goal objects to such locations must exist
    /// (Kuhn's augmenting paths). Without one no plan
    /// exists, however long: the unlimited space must sample more poses first.
    fn may_reach_goal(&self, _s: &SymState) -> bool {
        // A location can take the object if some place action puts it there (or it starts
        // there).
        let mut placeable = vec![vec![false; self.locations.len()]; self.problem.objects.len()];
        for a in &self.actions {
            if matches!(a.kind, ActionKind::Place { .. }) {
                placeable[a.object][a.to] = true;
            }
        }
        let candidates: Vec<Vec<usize>> = self
            .problem
            .goals
            .iter()
            .map(|g| {
                (0..self.locations.len())
                    .filter(|&l| {
                        (placeable[g.object][l] || self.locations[l] == Location::Start(g.object))
                            && self.meets(g.object, l, g.target(self.finite))
                    })
                    .collect()
            })
            .collect();
        let mut owner: Vec<Option<usize>> = vec![None; self.locations.len()];
        fn augment(
            g: usize,
            candidates: &[Vec<usize>],
            owner: &mut [Option<usize>],
            seen: &mut [bool],
        ) -> bool {
            for &l in &candidates[g] {
                if seen[l] {
                    continue;
                }
                seen[l] = true;
                if owner[l].is_none_or(|o| augment(o, candidates, owner, seen)) {
                    owner[l] = Some(g);
                    return true;
                }
            }
            false
        }
        (0..candidates.len()).all(|g| {
            let mut seen = vec![false; self.locations.len()];
            augment(g, &candidates, &mut owner, &mut seen)
        })
    }

    fn unsatisfied(&self, s: &SymState) -> usize {
        self.problem
            .goals
            .iter()
            .filter(|g| {
                let held = s.held.is_some_and(|(o, _)| o as usize == g.object);
                held || !self.meets(g.object, s.at[g.object] as usize, g.target(self.finite))
            })
            .count()
    }
}
