//! The collision model: the robot's links (URDF collision primitives), its end effector's parts
//! and an optional held box against the static solids and boxes of a `world::Scene`, plus the
//! robot against itself. A pair counts as colliding when its parry distance is at most the safety
//! margin (touching or interpenetrating counts at margin 0).
//!
//! `in_collision` runs the conservative fast stage of `spheres` first and gives parry only the
//! pairs it cannot clear (capsule or ball against cuboid in closed form); `collisions`,
//! `distance` and `in_collision_exact` use world AABBs loosened by the margin in a BVH, then
//! parry's queries on the exact primitives. Links that never move (on the base frame) are not
//! checked against the environment: they sit on their mount by design.

use nalgebra::{Isometry3, Vector3};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robots::{CollisionShape, DOF, EndEffector, Joints, KinematicChain, RobotModel};

mod batch;
pub use batch::TiltBound;

/// Configurations one batched check places at once.
pub const BATCH_LANES: usize = spheres::LANES;

use crate::spheres::{self, FLANGE_FRAME, Frame, Frames, Grid, Kinematics, Obb, Sphere};
use world::{Scene, Shape};

/// The name collisions report for the held box.
pub const HELD_BOX: &str = "held box";
/// The name collisions report for the floor (the plane z = 0, modelled as a slab below it).
pub const FLOOR: &str = "floor";
/// The name of the end effector's body.
pub const GRIPPER: &str = "gripper";

/// Default number of random configurations the self-collision pair filter samples.
pub const SELF_PAIR_SAMPLES: usize = 2000;
/// Seed of the self-collision sampling (fixed: the pair set is a property of the model).
pub const SELF_PAIR_SEED: u64 = 0x5e1f;

/// Pairs colliding in more than this fraction of the samples touch by design and are not checked.
pub const ALWAYS_COLLIDING_FRACTION: f64 = 0.95;

/// The floor slab: 100 m square, 1 m thick, top face at z = 0.
const FLOOR_HALF: [f64; 3] = [50.0, 50.0, 0.5];

/// A box rigidly attached to the flange (held by the gripper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldBox {
    /// `flange_from_box`: the box centre.
    pub flange_from_box: Isometry3<f64>,
    /// Full size (m).
    pub size: Vector3<f64>,
}

/// Where a robot primitive rides.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mount {
    /// Chain frame k (0 the base, k = i + 1 after joint i).
    Frame(usize),
    /// The flange.
    Flange,
}

/// One primitive of a robot body.
#[derive(Debug, Clone)]
struct RobotShape {
    body: usize,
    mount: Mount,
    /// `mount_from_shape`, with parry's axis convention folded in.
    mount_from_shape: Isometry3<f64>,
    shape: SharedShape,
    /// Radius of a sphere about the shape's origin that holds it (cheap pretest).
    bound: f64,
    /// Capsules and balls with the margin added to their radius: "within the margin" is then
    /// exactly a boolean intersection test, cheaper than a distance query.
    inflated: Option<SharedShape>,
    /// Points (shape frame) and a radius: the union of the balls of that radius about the
    /// points' hull holds the shape (capsule: its segment's ends and radius; ball: its centre
    /// and radius; cuboid: its corners and 0). For the box-frame pretest against cuboids.
    outline: Option<(Vec<Vector>, f64)>,
    /// Which checks the primitive takes part in.
    role: Role,
}

/// Which checks a robot primitive takes part in (`ChainLink::self_collisions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Against the environment and the robot's other links.
    Both,
    /// Against the environment only: the link has a separate self-collision model.
    Environment,
    /// Against the robot's other links only.
    SelfOnly,
}

impl Role {
    fn environment(self) -> bool {
        self != Role::SelfOnly
    }

    fn self_pairs(self) -> bool {
        self != Role::Environment
    }
}

impl RobotShape {
    fn new(
        body: usize,
        mount: Mount,
        mount_from_shape: Isometry3<f64>,
        shape: SharedShape,
    ) -> Self {
        let bound = shape_bound(&shape);
        let outline = if let Some(c) = shape.as_capsule() {
            Some((vec![c.segment.a, c.segment.b], c.radius))
        } else if let Some(b) = shape.as_ball() {
            Some((vec![Vector::ZERO], b.radius))
        } else {
            shape.as_cuboid().map(|c| {
                let h = c.half_extents;
                let corners = (0..8)
                    .map(|k| {
                        let sign = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                        Vector::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z)
                    })
                    .collect();
                (corners, 0.0)
            })
        };
        RobotShape {
            body,
            mount,
            mount_from_shape,
            shape,
            bound,
            inflated: None,
            outline,
            role: Role::Both,
        }
    }

    fn with_role(mut self, role: Role) -> Self {
        self.role = role;
        self
    }

    fn inflate(&mut self, margin: f64) {
        self.inflated = if let Some(c) = self.shape.as_capsule() {
            Some(SharedShape::capsule(
                c.segment.a,
                c.segment.b,
                c.radius + margin,
            ))
        } else {
            self.shape
                .as_ball()
                .map(|b| SharedShape::ball(b.radius + margin))
        };
    }

    /// Whether this shape at `p` is within `margin` of `other` at `q`: a capsule or ball
    /// against a cuboid in closed form, the rest by parry.
    fn within(&self, p: &Pose, other: &SharedShape, q: &Pose, margin: f64) -> bool {
        if let Some(c) = other.as_cuboid() {
            let cuboid_from_shape = q.inv_mul(p);
            let h = c.half_extents;
            if let Some(cap) = self.shape.as_capsule() {
                let reach = cap.radius + margin;
                let d2 = segment_box_distance_squared(
                    cuboid_from_shape.transform_point(cap.segment.a),
                    cuboid_from_shape.transform_point(cap.segment.b),
                    h,
                );
                return d2 <= reach * reach;
            }
            if let Some(ball) = self.shape.as_ball() {
                let reach = ball.radius + margin;
                let c = cuboid_from_shape.translation;
                let d = (c.abs() - h).max(Vector::ZERO);
                return d.length_squared() <= reach * reach;
            }
        }
        match &self.inflated {
            Some(inflated) => query::intersection_test(p, inflated.as_ref(), q, other.as_ref())
                .map_or(true, |i| i.intersecting),
            None => pair_distance(p, &self.shape, q, other) <= margin,
        }
    }
}

/// Radius of a sphere about the shape's local origin that holds `shape`.
fn shape_bound(shape: &SharedShape) -> f64 {
    let aabb = shape.compute_local_aabb();
    let m = aabb.mins.abs().max(aabb.maxs.abs());
    (m.x * m.x + m.y * m.y + m.z * m.z).sqrt()
}

/// A rigid robot body: a link, the gripper or the held box.
#[derive(Debug, Clone)]
struct Body {
    name: String,
    /// Chain frame the body moves with (DOF for the flange).
    frame: usize,
}

/// A static solid of the environment.
#[derive(Debug, Clone)]
struct EnvShape {
    name: String,
    pose: Pose,
    shape: SharedShape,
    /// World AABB loosened by the margin.
    aabb: Aabb,
    enabled: bool,
    /// Cuboids: `shape_from_world` and half extents, for the sphere and outline pretests.
    cuboid: Option<(Isometry3<f64>, Vector3<f64>)>,
}

impl EnvShape {
    /// Whether a sphere (world centre, radius) is certainly farther than `margin` from it.
    fn sphere_clear(&self, centre: &Vector3<f64>, radius: f64, margin: f64) -> bool {
        match &self.cuboid {
            Some((shape_from_world, h)) => {
                let c = shape_from_world * nalgebra::Point3::from(*centre);
                let d = Vector3::new(
                    (c.x.abs() - h.x).max(0.0),
                    (c.y.abs() - h.y).max(0.0),
                    (c.z.abs() - h.z).max(0.0),
                );
                d.norm_squared() > (radius + margin) * (radius + margin)
            }
            None => false,
        }
    }

    /// Whether robot shape `s` at `p` is certainly farther than `margin` from this solid: the
    /// solid is a cuboid and the bounds of `s`'s outline in the cuboid's frame, grown by the
    /// outline radius and the margin, miss it. Exact-conservative (never clear when within the
    /// margin), and much cheaper than GJK, which decides the pairs it cannot rule out.
    fn outline_clear(&self, s: &RobotShape, p: &Pose, margin: f64) -> bool {
        self.cuboid.is_some_and(|(_, h)| {
            outline_misses_cuboid(&self.pose, Vector::new(h.x, h.y, h.z), s, p, margin)
        })
    }
}

/// Whether the outline of `s` at `p`, grown by its radius and `margin`, misses the cuboid of
/// half extents `h` at `cuboid_pose` along one of the cuboid's axes (so `s` is farther than
/// `margin` from it). False when `s` has no outline.
fn outline_misses_cuboid(
    cuboid_pose: &Pose,
    h: Vector,
    s: &RobotShape,
    p: &Pose,
    margin: f64,
) -> bool {
    let Some((points, radius)) = &s.outline else {
        return false;
    };
    let cuboid_from_shape = cuboid_pose.inv_mul(p);
    let mut lo = Vector::splat(f64::INFINITY);
    let mut hi = Vector::splat(f64::NEG_INFINITY);
    for &v in points {
        let w = cuboid_from_shape.transform_point(v);
        lo = lo.min(w);
        hi = hi.max(w);
    }
    let r = radius + margin;
    (lo - r).cmpgt(h).any() || (hi + r).cmplt(-h).any()
}

/// Squared distance between segments `p1 q1` and `p2 q2` (Ericson, Real-Time Collision
/// Detection, 5.1.9): capsule pairs in closed form instead of GJK.
fn segment_distance_squared(p1: Vector, q1: Vector, p2: Vector, q2: Vector) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    const EPS: f64 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let c1 = p1 + d1 * s;
    let c2 = p2 + d2 * t;
    (c1 - c2).length_squared()
}

/// Squared distance between the segment `a`-`b` and the box of half extents `h` about the
/// origin (axes the frame's), exactly: the squared distance along the segment is a convex
/// piecewise quadratic whose pieces end where the segment crosses a face plane; each piece's
/// minimum is in closed form.
fn segment_box_distance_squared(a: Vector, b: Vector, h: Vector) -> f64 {
    let d = b - a;
    // Breakpoints: where a coordinate crosses -h or +h, within (0, 1).
    let mut ts = [0.0f64; 8];
    let mut n = 0;
    ts[n] = 0.0;
    n += 1;
    for i in 0..3 {
        if d[i].abs() > 1e-15 {
            for plane in [-h[i], h[i]] {
                let t = (plane - a[i]) / d[i];
                if t > 0.0 && t < 1.0 {
                    ts[n] = t;
                    n += 1;
                }
            }
        }
    }
    ts[n] = 1.0;
    n += 1;
    ts[..n].sort_unstable_by(f64::total_cmp);
    let at = |t: f64| {
        let p = a + d * t;
        (p.abs() - h).max(Vector::ZERO).length_squared()
    };
    let mut best = at(0.0).min(at(1.0));
    for w in ts[..n].windows(2) {
        let (t0, t1) = (w[0], w[1]);
        if t1 - t0 <= 0.0 {
            continue;
        }
        // On this piece each axis is below, inside or above the box throughout: the squared
        // distance is the sum over the outside axes of (a_i + t d_i - face_i)^2.
        let mid = a + d * ((t0 + t1) / 2.0);
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..3 {
            let face = if mid[i] > h[i] {
                h[i]
            } else if mid[i] < -h[i] {
                -h[i]
            } else {
                continue;
            };
            num -= (a[i] - face) * d[i];
            den += d[i] * d[i];
        }
        if den > 0.0 {
            best = best.min(at((num / den).clamp(t0, t1)));
        } else {
            best = best.min(at((t0 + t1) / 2.0));
        }
    }
    best
}

/// Whether robot shapes `si` at `pi` and `sj` at `pj` are within `margin`: capsule pairs in
/// closed form, a cuboid against the other's outline first, GJK for the rest.
fn robot_pair_within(si: &RobotShape, pi: &Pose, sj: &RobotShape, pj: &Pose, margin: f64) -> bool {
    if let (Some(ci), Some(cj)) = (si.shape.as_capsule(), sj.shape.as_capsule()) {
        let r = ci.radius + cj.radius + margin;
        let d2 = segment_distance_squared(
            pi.transform_point(ci.segment.a),
            pi.transform_point(ci.segment.b),
            pj.transform_point(cj.segment.a),
            pj.transform_point(cj.segment.b),
        );
        return d2 <= r * r;
    }
    if let Some(c) = si.shape.as_cuboid()
        && outline_misses_cuboid(pi, c.half_extents, sj, pj, margin)
    {
        return false;
    }
    if let Some(c) = sj.shape.as_cuboid()
        && outline_misses_cuboid(pj, c.half_extents, si, pi, margin)
    {
        return false;
    }
    if si.shape.as_cuboid().is_some() {
        sj.within(pj, &si.shape, pi, margin)
    } else {
        si.within(pi, &sj.shape, pj, margin)
    }
}

/// The non-adjacent link pairs (by body name) that can collide, found once per robot and end
/// effector by sampling, as MoveIt's setup assistant does: adjacent links (on the same or
/// consecutive chain frames), pairs never within the margin over the samples, and pairs within
/// it in more than [`ALWAYS_COLLIDING_FRACTION`] of them (the conservative capsules overlap
/// there by design, e.g. UR's base and upper-arm capsules) are left out.
#[derive(Debug, Clone, PartialEq)]
pub struct SelfCollisionPairs {
    /// Body name pairs that are checked.
    pub pairs: Vec<(String, String)>,
    /// Non-adjacent pairs left out because no sample brought them within the margin.
    pub never_colliding: Vec<(String, String)>,
    /// Non-adjacent pairs left out because nearly every sample brought them within the margin.
    pub always_colliding: Vec<(String, String)>,
    /// Non-adjacent pairs left out because they are within the margin at the model's home
    /// configuration (MoveIt's "default" rule: the description's primitives overlap there by
    /// design, e.g. UR's base and upper-arm capsules).
    pub default_colliding: Vec<(String, String)>,
    /// Samples drawn.
    pub samples: usize,
}

impl SelfCollisionPairs {
    /// Sample `samples` configurations uniformly within the joint limits (seeded) and keep every
    /// non-adjacent body pair that came within `margin` (m) at least once.
    pub fn compute(
        robot: &RobotModel,
        gripper: Option<&EndEffector>,
        margin: f64,
        samples: usize,
        seed: u64,
    ) -> SelfCollisionPairs {
        let (bodies, mut shapes) = robot_bodies(&robot.chain, gripper);
        // Capsules and balls grown by the margin: "within the margin" becomes an intersection
        // test (`RobotShape::within`), cheaper than a distance.
        shapes.iter_mut().for_each(|s| s.inflate(margin));
        let limits = robot.chain.limits();
        let candidates: Vec<(usize, usize)> = (0..bodies.len())
            .flat_map(|a| (a + 1..bodies.len()).map(move |b| (a, b)))
            .filter(|&(a, b)| bodies[a].frame.abs_diff(bodies[b].frame) > 1)
            .collect();
        let mut hits = vec![0usize; candidates.len()];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut poses = Vec::new();
        // Each body's shapes that take part in self pairs, listed once.
        let of_body: Vec<Vec<usize>> = (0..bodies.len())
            .map(|b| {
                (0..shapes.len())
                    .filter(|&i| shapes[i].body == b && shapes[i].role.self_pairs())
                    .collect()
            })
            .collect();
        let colliding_at = |q: &Joints, poses: &mut Vec<Pose>| -> Vec<bool> {
            shape_poses(&robot.chain, &Isometry3::identity(), &shapes, q, poses);
            // Two shapes whose bounding spheres are more than the margin apart are: the
            // exact distance is asked only of the others (the same answers, far fewer queries).
            let within = |i: usize, j: usize| {
                let (a, b) = (&poses[i].translation, &poses[j].translation);
                let r = shapes[i].bound + shapes[j].bound + margin;
                let d2 = (a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2);
                d2 <= r * r && shapes[i].within(&poses[i], &shapes[j].shape, &poses[j], margin)
            };
            candidates
                .iter()
                .map(|&(a, b)| {
                    of_body[a]
                        .iter()
                        .any(|&i| of_body[b].iter().any(|&j| within(i, j)))
                })
                .collect()
        };
        let at_home = colliding_at(&robot.id.default_home(), &mut poses);
        for _ in 0..samples {
            let q: Joints = std::array::from_fn(|i| {
                let (lo, hi) = (limits[i].lower, limits[i].upper);
                if hi > lo {
                    rng.random_range(lo..=hi)
                } else {
                    lo
                }
            });
            for (k, hit) in colliding_at(&q, &mut poses).into_iter().enumerate() {
                hits[k] += usize::from(hit);
            }
        }
        let name = |&(a, b): &(usize, usize)| (bodies[a].name.clone(), bodies[b].name.clone());
        let always = |h: usize| h as f64 > ALWAYS_COLLIDING_FRACTION * samples as f64;
        let select = |keep: &dyn Fn(usize, bool) -> bool| -> Vec<(String, String)> {
            candidates
                .iter()
                .zip(hits.iter().zip(&at_home))
                .filter(|(_, (h, home))| keep(**h, **home))
                .map(|(p, _)| name(p))
                .collect()
        };
        SelfCollisionPairs {
            pairs: select(&|h, home| h > 0 && !always(h) && !home),
            never_colliding: select(&|h, _| h == 0),
            always_colliding: select(&|h, _| h > 0 && always(h)),
            default_colliding: select(&|h, home| h > 0 && !always(h) && home),
            samples,
        }
    }
}

/// A sphere's centre in its frame and its radius (m).
pub type SphereAt = (Vector3<f64>, f64);

/// The fast stage's geometry as plain data: what another checker needs to test the same
/// spheres against the same boxes (`scripts/ompl_side_by_side.py` gives it to OMPL). Frame k
/// is `world_from_base * prod(origin_i * rot(axis_i, q_i))` over joints i < k, as
/// [`robots::KinematicChain`] places it; frame `DOF + 1` is frame `DOF` times the flange
/// offset.
#[derive(Debug, Clone)]
pub struct SphereModel {
    /// `world_from_base` (frame 0).
    pub world_from_base: Isometry3<f64>,
    /// `previous_frame_from_joint_frame` at q = 0, per joint.
    pub joint_origins: [Isometry3<f64>; DOF],
    /// Rotation axis of each joint in its own frame.
    pub joint_axes: [Vector3<f64>; DOF],
    /// `last_joint_frame_from_flange`.
    pub flange_offset: Isometry3<f64>,
    /// Per robot primitive (link capsule, gripper part, held box): its frame and its spheres
    /// (centre in that frame, radius), whose union holds the primitive.
    pub prims: Vec<(usize, Vec<SphereAt>)>,
    /// Per primitive, parallel to `prims`: for a cuboid (gripper part, held box),
    /// `frame_from_box` and its half extents, for a checker that tests boxes exactly.
    pub cuboids: Vec<Option<(Isometry3<f64>, Vector3<f64>)>>,
    /// The primitives tested against the environment (those that move with the arm).
    pub environment_prims: Vec<usize>,
    /// The primitive pairs tested against each other (the checked self pairs').
    pub self_pairs: Vec<(usize, usize)>,
    /// The enabled solids as boxes: `world_from_box` and half extents (a cylinder as the
    /// square prism that holds it).
    pub boxes: Vec<(Isometry3<f64>, Vector3<f64>)>,
    /// Clearance every test keeps (m).
    pub margin: f64,
}

/// Robot + end effector + held box against a scene and against itself.
#[derive(Debug, Clone)]
pub struct CollisionModel {
    chain: KinematicChain,
    world_from_base: Isometry3<f64>,
    margin: f64,
    bodies: Vec<Body>,
    shapes: Vec<RobotShape>,
    /// Index of the held box's body, when one is held.
    held_body: Option<usize>,
    /// Checked self pairs, by body index.
    self_pairs: Vec<(usize, usize)>,
    env: Vec<EnvShape>,
    /// Broad phase over `env`'s loosened AABBs (leaf k = env[k]).
    env_bvh: Bvh,
    /// Shape indices of each body checked against the environment (and the held box).
    body_shapes: Vec<Vec<usize>>,
    /// Shape indices of each body checked against the robot's other links.
    body_self_shapes: Vec<Vec<usize>>,
    /// While `Some`, every environment solid a query finds colliding is appended (by index in
    /// `environment_index` order): what a caller needs to know when a failed search would
    /// fail again once some solids are gone.
    hits: std::cell::RefCell<Option<Vec<usize>>>,
    /// The fast, conservative stage in front of parry (`spheres`).
    fast: Fast,
}

/// The fast stage's data: matrix kinematics, each robot primitive's spheres, each
/// environment solid's oriented box and the grid over them.
#[derive(Debug, Clone)]
struct Fast {
    kinematics: Kinematics,
    /// Distance of each joint's origin from the previous frame's (m).
    joint_lengths: [f64; DOF],
    /// Distance of the flange from the last frame (m).
    flange_length: f64,
    /// Per robot primitive (parallel to `CollisionModel::shapes`).
    prims: Vec<FastPrim>,
    spheres: Vec<Sphere>,
    /// Per environment solid (parallel to `CollisionModel::env`).
    obbs: Vec<Obb>,
    /// The same in f32, for the batched checks.
    obbs8: Vec<batch::Obb8>,
    /// Built from the enabled solids by the first query after the solids changed; disabling
    /// a solid keeps it (its entries are skipped), enabling one it lacks drops it.
    /// Shared by clones: the planner clones a kept model per query, and the grid is most of
    /// its memory (megabytes).
    grid: std::cell::OnceCell<std::sync::Arc<Grid>>,
    /// Disabled solids the next grid keeps anyway (they were enabled again once).
    keep: std::cell::RefCell<Vec<bool>>,
    /// The largest sphere radius any primitive gets.
    max_radius: f64,
    /// The largest bounding radius of an arm primitive's spheres (the held box's left out):
    /// the grid's reach is it plus the margin, so each primitive is first tested whole.
    max_bound: f64,
}

/// Largest primitive bound (m) the grid's reach is stretched to for the whole-primitive test.
const MAX_COARSE_BOUND: f64 = 0.3;

/// Most robot primitives whose centres a check keeps on the stack (more are placed per pair).
const MAX_PRIMS: usize = 48;

/// A robot primitive as the fast stage places it.
#[derive(Debug, Clone)]
struct FastPrim {
    /// Index into [`Frames`].
    frame: usize,
    /// `frame_from_shape`.
    frame_from_shape: Frame,
    /// Range of its spheres in `Fast::spheres` (in the frame's coordinates).
    spheres: std::ops::Range<usize>,
    /// Radius about `frame_from_shape.t` of a ball holding its spheres.
    bound: f64,
    /// Per joint, a bound on the distance of any point of its spheres from the joint's axis,
    /// whatever the configuration (0 for joints it does not move with): moving the joints by
    /// dq moves it by at most `sum(radii[i] * |dq[i]|)`.
    radii: [f64; DOF],
    /// A capsule's segment ends (frame coordinates) and radius: capsule pairs are decided in
    /// closed form.
    capsule: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// A solid the spheres hold only loosely (a link's convex hull): its self pairs are
    /// measured by parry directly, tighter and cheaper than its hundreds of spheres pair by pair.
    loose: bool,
}

impl Fast {
    fn new(chain: &KinematicChain, world_from_base: &Isometry3<f64>) -> Fast {
        Fast {
            kinematics: Kinematics::new(chain, world_from_base),
            joint_lengths: std::array::from_fn(|i| {
                chain.joints[i].origin.translation.vector.norm()
            }),
            flange_length: chain.flange_offset.translation.vector.norm(),
            prims: Vec::new(),
            spheres: Vec::new(),
            obbs: Vec::new(),
            obbs8: Vec::new(),
            grid: std::cell::OnceCell::new(),
            keep: std::cell::RefCell::new(Vec::new()),
            max_radius: 0.0,
            max_bound: 0.0,
        }
    }

    /// Place the robot primitives' spheres; boxes get spheres no larger than the largest
    /// capsule's or ball's (at least `MIN_BOX_SPHERE`).
    fn set_robot(&mut self, shapes: &[RobotShape], held_body: Option<usize>) {
        let lengths = self.joint_lengths;
        let flange = self.flange_length;
        const MIN_BOX_SPHERE: f64 = 0.06;
        let round = shapes
            .iter()
            .filter_map(|s| {
                s.shape
                    .as_capsule()
                    .map(|c| c.radius)
                    .or_else(|| s.shape.as_ball().map(|b| b.radius))
            })
            .fold(0.0f64, f64::max);
        let box_limit = (round * spheres::CAPSULE_OVERSHOOT).max(MIN_BOX_SPHERE);
        self.prims.clear();
        self.spheres.clear();
        for s in shapes {
            let frame_from_shape = Frame::from_isometry(&s.mount_from_shape);
            let start = self.spheres.len();
            let mut capsule = None;
            let mut loose = false;
            if let Some(c) = s.shape.as_capsule() {
                let a = frame_from_shape.point(&vec3(c.segment.a));
                let b = frame_from_shape.point(&vec3(c.segment.b));
                self.spheres
                    .extend(spheres::capsule_spheres(a, b, c.radius));
                capsule = Some((a, b, c.radius));
            } else if let Some(b) = s.shape.as_ball() {
                self.spheres.push(Sphere {
                    centre: frame_from_shape.t,
                    radius: b.radius,
                });
            } else if s.shape.as_cuboid().is_some() || s.shape.as_cylinder().is_some() {
                let h = box_half_extents(&s.shape);
                self.spheres
                    .extend(spheres::box_spheres(&frame_from_shape, h, box_limit));
            } else {
                loose = true;
                // Any other solid (a link's convex hull): the spheres of its box's cells that
                // reach it. Every point of the solid lies in some cell, whose sphere holds it
                // and so reaches the solid: the kept spheres still hold it, without the box's
                // empty corners.
                let h = box_half_extents(&s.shape);
                self.spheres.extend(
                    spheres::box_spheres(&Frame::identity(), h, box_limit)
                        .into_iter()
                        .filter(|b| {
                            let c = Vector::new(b.centre.x, b.centre.y, b.centre.z);
                            s.shape.as_ref().distance_to_local_point(c, true) <= b.radius
                        })
                        .map(|b| Sphere {
                            centre: frame_from_shape.point(&b.centre),
                            radius: b.radius,
                        }),
                );
            }
            let bound = self.spheres[start..]
                .iter()
                .map(|b| (b.centre - frame_from_shape.t).norm() + b.radius)
                .fold(0.0, f64::max);
            let (frame, local) = match s.mount {
                Mount::Frame(k) => (k, frame_from_shape.t.norm() + bound),
                Mount::Flange => (FLANGE_FRAME, frame_from_shape.t.norm() + bound + flange),
            };
            let last = frame.min(DOF);
            // Joint i turns frame i + 1 about an axis through its origin.
            let radii = std::array::from_fn(|i| {
                if i < last {
                    lengths[i + 1..last].iter().sum::<f64>() + local
                } else {
                    0.0
                }
            });
            self.prims.push(FastPrim {
                frame,
                frame_from_shape,
                spheres: start..self.spheres.len(),
                bound,
                radii,
                capsule,
                loose,
            });
        }
        // Every sphere is within the box limit (capsules' by their spacing, boxes' by their
        // cuts): taking the limit keeps the grid's reach the same with a box held or not.
        self.max_radius = self
            .spheres
            .iter()
            .map(|s| s.radius)
            .fold(box_limit, f64::max);
        self.max_bound = shapes
            .iter()
            .zip(&self.prims)
            .filter(|(s, _)| Some(s.body) != held_body)
            .map(|(_, p)| p.bound)
            .fold(self.max_radius, f64::max);
    }

    /// Rebuild the boxes of the environment and drop the grid (after `set_robot`).
    fn set_environment(&mut self, env: &[EnvShape]) {
        self.obbs = env
            .iter()
            .map(|e| {
                let world_from_shape = Frame::from_isometry(&pose_to_isometry(&e.pose));
                Obb {
                    box_from_world: world_from_shape.r.transpose(),
                    centre: world_from_shape.t,
                    half: box_half_extents(&e.shape),
                }
            })
            .collect();
        self.obbs8 = self
            .obbs
            .iter()
            .zip(env)
            .map(|(o, e)| batch::Obb8::new(o, e.enabled))
            .collect();
        self.grid = std::cell::OnceCell::new();
        self.keep.borrow_mut().clear();
    }

    /// The grid, built now if the solids changed since the last query.
    fn grid(&self, env: &[EnvShape], margin: f64) -> &Grid {
        self.grid.get_or_init(|| {
            let keep = self.keep.borrow();
            std::sync::Arc::new(Grid::build(
                &self.obbs,
                |k| env[k].enabled || keep.get(k).copied().unwrap_or(false),
                self.reach(margin),
            ))
        })
    }

    /// The grid's reach: the largest sphere plus the margin (and the f32 lanes' padding), and enough for the whole-primitive
    /// test of primitives up to [`MAX_COARSE_BOUND`] (larger ones go straight to their
    /// spheres): a longer reach lengthens every cell's list.
    fn reach(&self, margin: f64) -> f64 {
        self.max_radius.max(self.max_bound.min(MAX_COARSE_BOUND)) + margin + batch::F32_SLACK
    }

    /// Drop the grid because solid `k` came back: the next one keeps it (a solid toggled, like
    /// the box being grasped, costs one rebuild, not one per toggle).
    fn readmit(&mut self, k: usize, solids: usize) {
        let mut keep = self.keep.borrow_mut();
        keep.resize(solids, false);
        keep[k] = true;
        drop(keep);
        self.grid = std::cell::OnceCell::new();
    }
}

/// Half extents of the box that holds `shape` in its own frame (a cuboid's own; a cylinder's
/// square prism, parry's axis y; anything else its local AABB about the origin).
fn box_half_extents(shape: &SharedShape) -> Vector3<f64> {
    if let Some(c) = shape.as_cuboid() {
        vec3(c.half_extents)
    } else if let Some(c) = shape.as_cylinder() {
        Vector3::new(c.radius, c.half_height, c.radius)
    } else {
        let aabb = shape.compute_local_aabb();
        vec3(aabb.mins.abs().max(aabb.maxs.abs()))
    }
}

fn vec3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// parry's pose to a nalgebra isometry.
fn pose_to_isometry(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

impl CollisionModel {
    /// The robot of `robot` with `gripper` on its flange, placed at the scene's
    /// `world_from_robot_base`, against the scene's objects, boxes and the floor, with a safety
    /// margin (m; negative values are taken as 0). Samples the self-collision pairs
    /// ([`SELF_PAIR_SAMPLES`] configurations); reuse them with [`CollisionModel::with_self_pairs`].
    pub fn new(
        robot: &RobotModel,
        gripper: Option<&EndEffector>,
        scene: &Scene,
        margin: f64,
    ) -> CollisionModel {
        let margin = sanitize_margin(margin);
        let pairs =
            SelfCollisionPairs::compute(robot, gripper, margin, SELF_PAIR_SAMPLES, SELF_PAIR_SEED);
        CollisionModel::with_self_pairs(robot, gripper, scene, margin, &pairs)
    }

    /// As [`CollisionModel::new`] with self-collision pairs computed before (pairs naming
    /// bodies this robot does not have are ignored).
    pub fn with_self_pairs(
        robot: &RobotModel,
        gripper: Option<&EndEffector>,
        scene: &Scene,
        margin: f64,
        pairs: &SelfCollisionPairs,
    ) -> CollisionModel {
        let margin = sanitize_margin(margin);
        let (bodies, mut shapes) = robot_bodies(&robot.chain, gripper);
        shapes.iter_mut().for_each(|s| s.inflate(margin));
        let index = |name: &str| bodies.iter().position(|b| b.name == name);
        let self_pairs = pairs
            .pairs
            .iter()
            .filter_map(|(a, b)| Some((index(a)?, index(b)?)))
            .collect();
        let mut model = CollisionModel {
            chain: robot.chain.clone(),
            world_from_base: scene.world_from_robot_base,
            margin,
            bodies,
            shapes,
            held_body: None,
            self_pairs,
            env: Vec::new(),
            env_bvh: Bvh::new(),
            body_shapes: Vec::new(),
            body_self_shapes: Vec::new(),
            hits: std::cell::RefCell::new(None),
            fast: Fast::new(&robot.chain, &scene.world_from_robot_base),
        };
        model.fast.set_robot(&model.shapes, None);
        model.push_env(
            FLOOR,
            Isometry3::translation(0.0, 0.0, -FLOOR_HALF[2]),
            SharedShape::cuboid(FLOOR_HALF[0], FLOOR_HALF[1], FLOOR_HALF[2]),
        );
        for o in &scene.objects {
            let (pose, shape) = world_shape(&o.shape, &o.world_from_object);
            model.push_env(&o.name, pose, shape);
        }
        for b in &scene.boxes {
            let h = b.size / 2.0;
            model.push_env(
                &b.name,
                b.world_from_box,
                SharedShape::cuboid(h.x, h.y, h.z),
            );
        }
        model.rebuild_indices();
        model
    }

    /// Rebuild the environment BVH and the body-to-shape lists after a change.
    fn rebuild_indices(&mut self) {
        let leaves: Vec<Aabb> = self.env.iter().map(|e| e.aabb).collect();
        self.env_bvh = Bvh::from_leaves(BvhBuildStrategy::default(), &leaves);
        self.body_shapes = vec![Vec::new(); self.bodies.len()];
        self.body_self_shapes = vec![Vec::new(); self.bodies.len()];
        for (i, s) in self.shapes.iter().enumerate() {
            if s.role.environment() {
                self.body_shapes[s.body].push(i);
            }
            if s.role.self_pairs() {
                self.body_self_shapes[s.body].push(i);
            }
        }
        self.fast.set_environment(&self.env);
    }

    fn push_env(&mut self, name: &str, world_from_shape: Isometry3<f64>, shape: SharedShape) {
        let pose = to_pose(&world_from_shape);
        let aabb = shape.compute_aabb(&pose).loosened(self.margin);
        let cuboid = shape.as_cuboid().map(|c| {
            let h = c.half_extents;
            (world_from_shape.inverse(), Vector3::new(h.x, h.y, h.z))
        });
        self.env.push(EnvShape {
            name: name.to_string(),
            pose,
            shape,
            aabb,
            enabled: true,
            cuboid,
        });
    }

    /// Add a static box (centre pose, full size in m) to the environment, e.g. a test fixture.
    pub fn add_box(&mut self, name: &str, world_from_box: Isometry3<f64>, size: Vector3<f64>) {
        let h = size.abs() / 2.0;
        self.push_env(name, world_from_box, SharedShape::cuboid(h.x, h.y, h.z));
        self.rebuild_indices();
    }

    /// Leave the environment solid `name` out of (or back in) every query, e.g. the box being
    /// grasped. Returns whether such a solid exists.
    pub fn set_enabled(&mut self, name: &str, enabled: bool) -> bool {
        let mut found = false;
        let mut readmit = Vec::new();
        for (k, e) in self
            .env
            .iter_mut()
            .enumerate()
            .filter(|(_, e)| e.name == name)
        {
            e.enabled = enabled;
            if let Some(o) = self.fast.obbs8.get_mut(k) {
                o.enabled = enabled;
            }
            found = true;
            if enabled && self.fast.grid.get().is_some_and(|g| !g.included[k]) {
                readmit.push(k);
            }
        }
        for k in readmit {
            self.fast.readmit(k, self.env.len());
        }
        found
    }

    /// Move the environment solid `name` to `world_from_shape` (e.g. a box put down elsewhere)
    /// and enable it. Returns whether such a solid exists.
    pub fn move_solid(&mut self, name: &str, world_from_shape: Isometry3<f64>) -> bool {
        let margin = self.margin;
        let mut found = false;
        for e in self.env.iter_mut().filter(|e| e.name == name) {
            e.pose = to_pose(&world_from_shape);
            e.aabb = e.shape.compute_aabb(&e.pose).loosened(margin);
            if let Some((shape_from_world, _)) = e.cuboid.as_mut() {
                *shape_from_world = world_from_shape.inverse();
            }
            e.enabled = true;
            found = true;
        }
        if found {
            self.rebuild_indices();
        }
        found
    }

    /// Attach a box to the flange (replacing any held before). It is checked against the
    /// environment and every robot link except the gripper and the last link, which hold it.
    pub fn hold_box(&mut self, held: HeldBox) {
        self.release_box();
        let h = held.size.abs() / 2.0;
        self.bodies.push(Body {
            name: HELD_BOX.into(),
            frame: DOF,
        });
        let body = self.bodies.len() - 1;
        self.shapes.push(RobotShape::new(
            body,
            Mount::Flange,
            held.flange_from_box,
            SharedShape::cuboid(h.x, h.y, h.z),
        ));
        for (i, b) in self.bodies.iter().enumerate().take(body) {
            if b.name != GRIPPER && b.frame < DOF {
                self.self_pairs.push((i, body));
            }
        }
        self.held_body = Some(body);
        self.body_shapes.push(vec![self.shapes.len() - 1]);
        self.body_self_shapes.push(vec![self.shapes.len() - 1]);
        self.refresh_robot();
    }

    /// Re-place the fast stage's robot spheres after the primitives changed; the grid is
    /// rebuilt only when its reach changes.
    fn refresh_robot(&mut self) {
        let before = self.fast.reach(self.margin);
        self.fast.set_robot(&self.shapes, self.held_body);
        if self.fast.reach(self.margin) != before {
            self.fast.grid = std::cell::OnceCell::new();
        }
    }

    /// Drop the held box, if any.
    pub fn release_box(&mut self) {
        if let Some(body) = self.held_body.take() {
            self.shapes.retain(|s| s.body != body);
            self.self_pairs.retain(|&(a, b)| a != body && b != body);
            self.bodies.truncate(body);
            self.body_shapes.truncate(body);
            self.body_self_shapes.truncate(body);
            self.refresh_robot();
        }
    }

    /// For each joint, a bound on how far any point of the robot's checked bodies (links beyond
    /// the joint, gripper, held box) can be from the joint's axis, whatever the configuration
    /// (m): the chain lengths out to the body plus the body's extent. Moving joint i by dq
    /// moves no point farther than `radii[i] * |dq|`.
    pub fn sweep_radii(&self) -> [f64; DOF] {
        let t: Vec<f64> = self
            .chain
            .joints
            .iter()
            .map(|j| j.origin.translation.vector.norm())
            .collect();
        let flange = self.chain.flange_offset.translation.vector.norm();
        let mut r = [0.0f64; DOF];
        for s in &self.shapes {
            let (frame, extra) = match s.mount {
                Mount::Frame(k) => (k, 0.0),
                Mount::Flange => (DOF, flange),
            };
            let local = s.mount_from_shape.translation.vector.norm() + s.bound + extra;
            // Joint i turns frame i + 1 about an axis through its origin.
            for (i, ri) in r.iter_mut().enumerate().take(frame) {
                let chain: f64 = t[i + 1..frame].iter().sum();
                *ri = f64::max(*ri, chain + local);
            }
        }
        r
    }

    /// Build the fast stage's grid now (the first query would), over every solid present, so
    /// that clones share it and solids disabled later only have their entries skipped.
    pub fn prepare(&self) {
        self.fast.grid(&self.env, self.margin);
    }

    /// Start recording the environment solids that queries find colliding (clears any record).
    pub fn record_hits(&self) {
        *self.hits.borrow_mut() = Some(Vec::new());
    }

    /// Stop recording and return the indices (into [`CollisionModel::environment_index`]'s
    /// numbering) of every solid found colliding since `record_hits`, sorted, without repeats.
    /// A query that came out colliding comes out colliding again while those solids remain.
    pub fn take_hits(&self) -> Vec<usize> {
        let mut h = self.hits.borrow_mut().take().unwrap_or_default();
        h.sort_unstable();
        h.dedup();
        h
    }

    /// Index of the environment solid `name` (the floor is 0, then the scene's objects, then its
    /// boxes, in scene order, then added boxes).
    pub fn environment_index(&self, name: &str) -> Option<usize> {
        self.env.iter().position(|e| e.name == name)
    }

    /// Whether environment solid `index` is enabled.
    pub fn is_enabled(&self, index: usize) -> bool {
        self.env.get(index).is_some_and(|e| e.enabled)
    }

    /// The safety margin (m).
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// `world_from_robot_base`.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        self.world_from_base
    }

    /// The checked self-collision pairs, by body name.
    pub fn self_pairs(&self) -> Vec<(String, String)> {
        self.self_pairs
            .iter()
            .map(|&(a, b)| (self.bodies[a].name.clone(), self.bodies[b].name.clone()))
            .collect()
    }
    /// The fast stage's spheres, frames and boxes as plain data ([`SphereModel`]).
    pub fn sphere_model(&self) -> SphereModel {
        let fast = &self.fast;
        let chain = &self.chain;
        let mut self_pairs = Vec::new();
        for &(a, b) in &self.self_pairs {
            let (la, lb) = self.pair_shapes(a, b);
            for &i in la {
                for &j in lb {
                    self_pairs.push((i, j));
                }
            }
        }
        SphereModel {
            world_from_base: self.world_from_base,
            joint_origins: std::array::from_fn(|i| chain.joints[i].origin),
            joint_axes: std::array::from_fn(|i| chain.joints[i].axis.into_inner()),
            flange_offset: chain.flange_offset,
            prims: fast
                .prims
                .iter()
                .map(|p| {
                    let spheres = fast.spheres[p.spheres.clone()]
                        .iter()
                        .map(|s| (s.centre, s.radius))
                        .collect();
                    (p.frame, spheres)
                })
                .collect(),
            cuboids: self
                .shapes
                .iter()
                .map(|s| {
                    s.shape
                        .as_cuboid()
                        .map(|c| (s.mount_from_shape, vec3(c.half_extents)))
                })
                .collect(),
            environment_prims: self.environment_prims().collect(),
            self_pairs,
            boxes: self
                .env
                .iter()
                .filter(|e| e.enabled)
                .map(|e| (pose_to_isometry(&e.pose), box_half_extents(&e.shape)))
                .collect(),
            margin: self.margin,
        }
    }

    /// Names of the robot's bodies (links with collision geometry, `gripper`, `held box`).
    pub fn body_names(&self) -> Vec<String> {
        self.bodies.iter().map(|b| b.name.clone()).collect()
    }

    /// Names of the enabled environment solids (`floor`, scene objects, scene boxes, added boxes).
    pub fn environment_names(&self) -> Vec<String> {
        self.env
            .iter()
            .filter(|e| e.enabled)
            .map(|e| e.name.clone())
            .collect()
    }

    /// Whether any checked pair is within the margin at `q`. Early exit on the first hit;
    /// a non-finite `q` counts as colliding.
    ///
    /// The fast stage (spheres against oriented boxes, see `spheres`) clears most pairs; parry
    /// decides the rest, so the answer is the exact model's.
    pub fn in_collision(&self, q: &Joints) -> bool {
        self.check::<true>(q)
    }

    /// `in_collision` without the fast stage: parry on every pair the AABB broad phase (a
    /// BVH over the environment) and the bounding-sphere pretests leave, as before the fast
    /// stage existed. The same answer, slower; the reference the fast stage is measured
    /// against (`cargo bench -p palletwin-plan --bench collision`).
    pub fn in_collision_exact(&self, q: &Joints) -> bool {
        let mut hit = false;
        self.visit(q, &mut |_, _| {
            hit = true;
            false
        });
        hit
    }

    /// The fast stage alone: false means no checked pair is within the margin (the exact check
    /// agrees); true means some pair may be (the exact check may still find it free). For
    /// measuring the fast stage; planners use [`CollisionModel::in_collision`].
    pub fn in_collision_conservative(&self, q: &Joints) -> bool {
        self.check::<false>(q)
    }

    /// The check behind `in_collision` (`EXACT`: parry confirms what the spheres cannot clear)
    /// and `in_collision_conservative`. Bodies in order, each primitive's spheres against the
    /// solids of their grid cell, then the self pairs; the first hit ends it.
    fn check<const EXACT: bool>(&self, q: &Joints) -> bool {
        if !q.iter().all(|v| v.is_finite()) {
            return true;
        }
        self.check_at::<EXACT>(&self.fast.kinematics.frames(q))
    }

    /// The primitives checked against the environment: those of every body that moves with
    /// the arm (the base link, frame 0, stands on its mount), body by body.
    fn environment_prims(&self) -> impl Iterator<Item = usize> + '_ {
        self.bodies
            .iter()
            .zip(&self.body_shapes)
            .filter(|(body, _)| body.frame != 0)
            .flat_map(|(_, shapes)| shapes.iter().copied())
    }

    /// `check` with the frames of the configuration placed.
    fn check_at<const EXACT: bool>(&self, frames: &Frames) -> bool {
        let fast = &self.fast;
        let margin = self.margin;
        let grid = fast.grid(&self.env, margin);
        for i in self.environment_prims() {
            let prim = &fast.prims[i];
            let frame = &frames[prim.frame];
            // The primitive whole first (VAMP's coarse sphere): most are far from all.
            let whole = prim.bound + margin;
            if whole <= grid.reach() {
                let centre = frame.point(&prim.frame_from_shape.t);
                if grid.clear(&centre, (whole as f32).next_up())
                    && grid.global().iter().all(|e| {
                        let k = e.solid as usize;
                        !self.env[k].enabled
                            || !fast.obbs[k].near_sphere(&centre, prim.bound, margin)
                    })
                {
                    continue;
                }
            }
            // Solids already handed to parry for this primitive (a few at most).
            let mut tried = [u32::MAX; 8];
            let mut n_tried = 0;
            for sphere in &fast.spheres[prim.spheres.clone()] {
                let c = frame.point(&sphere.centre);
                // f32 rounded up: the bounds are rounded down, so nothing near is skipped.
                let reach = ((sphere.radius + margin) as f32).next_up();
                let (cell, global) = grid.near(&c, reach);
                let in_reach = cell.iter().filter(|e| e.distance <= reach);
                for entry in in_reach.chain(global) {
                    let k = entry.solid;
                    if !self.env[k as usize].enabled
                        || !fast.obbs[k as usize].near_sphere(&c, sphere.radius, margin)
                        || tried[..n_tried].contains(&k)
                    {
                        continue;
                    }
                    if !EXACT {
                        return true;
                    }
                    if n_tried < tried.len() {
                        tried[n_tried] = k;
                        n_tried += 1;
                    }
                    if self.exact_env(i, frames, k as usize) {
                        if let Some(h) = self.hits.borrow_mut().as_mut() {
                            h.push(k as usize);
                        }
                        return true;
                    }
                }
            }
        }
        // World centres of the primitives' bounding spheres, for the self pairs' pretest.
        let (centres, placed) = self.prim_centres(frames);
        self.self_pairs.iter().any(|&(a, b)| {
            let (la, lb) = self.pair_shapes(a, b);
            la.iter().any(|&i| {
                lb.iter().any(|&j| {
                    let r = self.shapes[i].bound + self.shapes[j].bound + margin;
                    let (ci, cj) = if placed {
                        (centres[i], centres[j])
                    } else {
                        let (pi, pj) = (&fast.prims[i], &fast.prims[j]);
                        (
                            frames[pi.frame].point(&pi.frame_from_shape.t),
                            frames[pj.frame].point(&pj.frame_from_shape.t),
                        )
                    };
                    (ci - cj).norm_squared() <= r * r && self.self_pair::<EXACT>(i, j, frames)
                })
            })
        })
    }

    /// How many states on each side of `q` along a straight joint-space edge are certainly
    /// collision-free, the states being `step` apart (per joint, rad): the fast stage's lower
    /// bound on each primitive's distance beyond the margin, against how far the primitive
    /// can travel per step (its own joint radii; two primitives of a self pair approach by at
    /// most the sum). 0 says nothing (`in_collision` decides); not finite `q`: 0.
    pub fn certified_steps(&self, q: &Joints, step: &Joints) -> usize {
        if !q.iter().all(|v| v.is_finite()) {
            return 0;
        }
        self.certified_steps_at(&self.fast.kinematics.frames(q), step)
    }

    /// A state of an edge whose states are `step` apart: `None` when it is in collision
    /// (`in_collision`), else how many states on each side its clearance certifies
    /// (`certified_steps`). One forward kinematics for both.
    pub fn edge_state(&self, q: &Joints, step: &Joints) -> Option<usize> {
        if !q.iter().all(|v| v.is_finite()) {
            return None;
        }
        let frames = self.fast.kinematics.frames(q);
        match self.certified_steps_at(&frames, step) {
            0 => (!self.check_at::<true>(&frames)).then_some(0),
            m => Some(m),
        }
    }

    fn certified_steps_at(&self, frames: &Frames, step: &Joints) -> usize {
        // Rounding slack on every bound (m).
        const SLACK: f64 = 1e-9;
        const UNBOUNDED: usize = usize::MAX / 4;
        let fast = &self.fast;
        let margin = self.margin;
        let grid = fast.grid(&self.env, margin);
        let step_abs = step.map(f64::abs);
        let travel = |i: usize| -> f64 {
            let r = &fast.prims[i].radii;
            (0..DOF).map(|k| r[k] * step_abs[k]).sum()
        };
        // States certified by a distance bound `d` for primitives travelling `t` per step.
        let steps = |d: f64, t: f64| -> usize {
            let room = d - margin - SLACK;
            if room <= 0.0 {
                0
            } else if t <= 0.0 {
                UNBOUNDED
            } else {
                (room / t).floor().min(UNBOUNDED as f64) as usize
            }
        };
        // Solids not listed in a point's cell (or outside the grid) are farther than this.
        let unlisted = grid.reach();
        let global_distance = |c: &Vector3<f64>| {
            let mut d = f64::INFINITY;
            for e in grid.global() {
                if self.env[e.solid as usize].enabled {
                    d = d.min(fast.obbs[e.solid as usize].distance_to_point(c));
                }
            }
            d
        };
        // Certifying more than this many states per side saves little and would make every
        // sphere measure its distance to solids far away.
        const MOST: usize = 32;
        let mut certified = MOST;
        for i in self.environment_prims() {
            let t = travel(i);
            // A distance at or above `enough` does not lower `certified`.
            let enough = margin + SLACK + t * (certified as f64 + 1.0);
            let prim = &fast.prims[i];
            let frame = &frames[prim.frame];
            let centre = frame.point(&prim.frame_from_shape.t);
            // The primitive whole: its spheres lie within `bound` of its centre.
            let cell_bound = f64::from(grid.nearest(&centre)).min(unlisted);
            let global = global_distance(&centre);
            if cell_bound.min(global) - prim.bound >= enough {
                continue;
            }
            // Far enough from the global solids as a whole: the spheres need not ask.
            let global_enough = global - prim.bound >= enough;
            let mut lowest = f64::INFINITY;
            for sphere in &fast.spheres[prim.spheres.clone()] {
                let c = frame.point(&sphere.centre);
                let global = if global_enough {
                    global - prim.bound + sphere.radius
                } else {
                    global_distance(&c)
                };
                let mut best = unlisted.min(global) - sphere.radius;
                let (cell, _) = grid.near(&c, f32::INFINITY);
                for entry in cell {
                    if f64::from(entry.distance) - sphere.radius >= best.min(enough) {
                        continue;
                    }
                    let k = entry.solid as usize;
                    if self.env[k].enabled {
                        best = best.min(fast.obbs[k].distance_to_point(&c) - sphere.radius);
                    }
                }
                lowest = lowest.min(best);
                if lowest <= margin {
                    return 0;
                }
            }
            certified = certified.min(steps(lowest, t));
        }
        let (centres, placed) = self.prim_centres(frames);
        for &(a, b) in &self.self_pairs {
            let (la, lb) = self.pair_shapes(a, b);
            for &i in la {
                for &j in lb {
                    // Joints before the lower primitive's frame carry both rigidly: only
                    // those between the two frames move one relative to the other.
                    let (pi, pj) = (&fast.prims[i], &fast.prims[j]);
                    let (outer, inner) = if pi.frame >= pj.frame {
                        (pi, pj)
                    } else {
                        (pj, pi)
                    };
                    let t: f64 = (inner.frame.min(DOF)..DOF)
                        .map(|k| outer.radii[k] * step_abs[k])
                        .sum();
                    let enough = margin + SLACK + t * (certified as f64 + 1.0);
                    let (ci, cj) = if placed {
                        (centres[i], centres[j])
                    } else {
                        (
                            frames[pi.frame].point(&pi.frame_from_shape.t),
                            frames[pj.frame].point(&pj.frame_from_shape.t),
                        )
                    };
                    if (ci - cj).norm() - self.shapes[i].bound - self.shapes[j].bound >= enough {
                        continue;
                    }
                    certified = certified.min(steps(self.pair_distance_bound(i, j, frames), t));
                    if certified == 0 {
                        return 0;
                    }
                }
            }
        }
        certified
    }

    /// For a capsule pair, or a capsule and a cuboid (a link against the gripper or the held
    /// box): the squared distance between their cores (segments, or segment and box) and the
    /// radii to take off it, exactly. None for other pairs.
    fn core_gap(&self, i: usize, j: usize, frames: &Frames) -> Option<(f64, f64)> {
        let (pi, pj) = (&self.fast.prims[i], &self.fast.prims[j]);
        let (fi, fj) = (&frames[pi.frame], &frames[pj.frame]);
        if let (Some((ai, bi, ri)), Some((aj, bj, rj))) = (pi.capsule, pj.capsule) {
            let d2 = segment_distance_squared(
                vector(fi.point(&ai)),
                vector(fi.point(&bi)),
                vector(fj.point(&aj)),
                vector(fj.point(&bj)),
            );
            return Some((d2, ri + rj));
        }
        let (si, sj) = (&self.shapes[i], &self.shapes[j]);
        for (cap, cap_frame, cuboid, cuboid_prim, cuboid_frame) in
            [(pi, fi, sj, pj, fj), (pj, fj, si, pi, fi)]
        {
            if let (Some((a, b, r)), Some(c)) = (cap.capsule, cuboid.shape.as_cuboid()) {
                let world_from_box = cuboid_frame.mul(&cuboid_prim.frame_from_shape);
                let box_from_world = world_from_box.r.transpose();
                let to_box = |v: &Vector3<f64>| {
                    vector(box_from_world * (cap_frame.point(v) - world_from_box.t))
                };
                let d2 = segment_box_distance_squared(to_box(&a), to_box(&b), c.half_extents);
                return Some((d2, r));
            }
        }
        None
    }

    /// A lower bound on the distance between robot primitives `i` and `j`: capsule pairs and
    /// capsule-cuboid pairs exactly, others by their spheres.
    fn pair_distance_bound(&self, i: usize, j: usize, frames: &Frames) -> f64 {
        if let Some((d2, radii)) = self.core_gap(i, j, frames) {
            return d2.sqrt() - radii;
        }
        let (pi, pj) = (&self.fast.prims[i], &self.fast.prims[j]);
        if pi.loose || pj.loose {
            return pair_distance(
                &self.prim_pose(i, frames),
                &self.shapes[i].shape,
                &self.prim_pose(j, frames),
                &self.shapes[j].shape,
            );
        }
        let (fi, fj) = (&frames[pi.frame], &frames[pj.frame]);
        let spheres = &self.fast.spheres;
        let mut best = f64::INFINITY;
        for a in &spheres[pi.spheres.clone()] {
            let ca = fi.point(&a.centre);
            for b in &spheres[pj.spheres.clone()] {
                best = best.min((ca - fj.point(&b.centre)).norm() - a.radius - b.radius);
            }
        }
        best
    }

    /// World centres of the primitives' bounding spheres, when there are at most
    /// [`MAX_PRIMS`] of them (the bool; else the caller places each itself).
    fn prim_centres(&self, frames: &Frames) -> ([Vector3<f64>; MAX_PRIMS], bool) {
        let mut centres = [Vector3::zeros(); MAX_PRIMS];
        let placed = self.fast.prims.len() <= MAX_PRIMS;
        if placed {
            for (c, p) in centres.iter_mut().zip(&self.fast.prims) {
                *c = frames[p.frame].point(&p.frame_from_shape.t);
            }
        }
        (centres, placed)
    }

    /// World pose of robot primitive `i` (parry's), from the fast stage's frames.
    fn prim_pose(&self, i: usize, frames: &Frames) -> Pose {
        let p = &self.fast.prims[i];
        to_pose(&frames[p.frame].mul(&p.frame_from_shape).to_isometry())
    }

    /// The exact test of robot primitive `i` against environment solid `k`.
    fn exact_env(&self, i: usize, frames: &Frames, k: usize) -> bool {
        let (s, e) = (&self.shapes[i], &self.env[k]);
        let pose = self.prim_pose(i, frames);
        let centre = Vector3::new(pose.translation.x, pose.translation.y, pose.translation.z);
        !(e.sphere_clear(&centre, s.bound, self.margin) || e.outline_clear(s, &pose, self.margin))
            && s.within(&pose, &e.shape, &e.pose, self.margin)
    }

    /// Whether robot primitives `i` and `j` (bounding spheres overlapping) are within the
    /// margin: capsules in closed form, others sphere against sphere, then (`EXACT`) parry.
    fn self_pair<const EXACT: bool>(&self, i: usize, j: usize, frames: &Frames) -> bool {
        let margin = self.margin;
        if let Some((d2, radii)) = self.core_gap(i, j, frames) {
            let reach = radii + margin;
            return d2 <= reach * reach;
        }
        let (pi, pj) = (&self.fast.prims[i], &self.fast.prims[j]);
        let (fi, fj) = (&frames[pi.frame], &frames[pj.frame]);
        let (si, sj) = (&self.shapes[i], &self.shapes[j]);
        if EXACT && (pi.loose || pj.loose) {
            return robot_pair_within(
                si,
                &self.prim_pose(i, frames),
                sj,
                &self.prim_pose(j, frames),
                margin,
            );
        }
        let spheres = &self.fast.spheres;
        let near = spheres[pi.spheres.clone()].iter().any(|a| {
            let ca = fi.point(&a.centre);
            spheres[pj.spheres.clone()].iter().any(|b| {
                let reach = a.radius + b.radius + margin;
                (ca - fj.point(&b.centre)).norm_squared() <= reach * reach
            })
        });
        if !near || !EXACT {
            return near;
        }
        robot_pair_within(
            si,
            &self.prim_pose(i, frames),
            sj,
            &self.prim_pose(j, frames),
            margin,
        )
    }

    /// Every colliding pair at `q`: (robot body, environment solid or robot body). A non-finite
    /// `q` reports one pair (`joints`, `not finite`).
    pub fn collisions(&self, q: &Joints) -> Vec<(String, String)> {
        if !q.iter().all(|v| v.is_finite()) {
            return vec![("joints".into(), "not finite".into())];
        }
        let mut out = Vec::new();
        self.visit(q, &mut |a, b| {
            out.push((a.to_string(), b.to_string()));
            true
        });
        out
    }

    /// The smallest distance (m) over every checked pair at `q` (0 when touching or
    /// penetrating; infinite when nothing is checked or `q` is not finite). Exact, no broad
    /// phase: slower than `in_collision`.
    pub fn distance(&self, q: &Joints) -> f64 {
        if !q.iter().all(|v| v.is_finite()) {
            return 0.0;
        }
        let mut poses = Vec::new();
        shape_poses(
            &self.chain,
            &self.world_from_base,
            &self.shapes,
            q,
            &mut poses,
        );
        let mut best = f64::INFINITY;
        for (i, s) in self.shapes.iter().enumerate() {
            if self.bodies[s.body].frame == 0 || !s.role.environment() {
                continue;
            }
            for e in self.env.iter().filter(|e| e.enabled) {
                best = best.min(pair_distance(&poses[i], &s.shape, &e.pose, &e.shape));
            }
        }
        for &(a, b) in &self.self_pairs {
            let (la, lb) = self.pair_shapes(a, b);
            for &i in la {
                for &j in lb {
                    let (si, sj) = (&self.shapes[i], &self.shapes[j]);
                    best = best.min(pair_distance(&poses[i], &si.shape, &poses[j], &sj.shape));
                }
            }
        }
        best
    }

    /// The primitives of bodies `a` and `b` checked against each other: the held box is a
    /// solid like the environment's, so the links meet it with their environment primitives;
    /// link against link uses the self-collision model.
    fn pair_shapes(&self, a: usize, b: usize) -> (&[usize], &[usize]) {
        if self.held_body == Some(a) || self.held_body == Some(b) {
            (&self.body_shapes[a], &self.body_shapes[b])
        } else {
            (&self.body_self_shapes[a], &self.body_self_shapes[b])
        }
    }

    /// Call `hit(robot body, other)` for each colliding pair; stop when it returns false.
    fn visit(&self, q: &Joints, hit: &mut dyn FnMut(&str, &str) -> bool) {
        if !q.iter().all(|v| v.is_finite()) {
            hit("joints", "not finite");
            return;
        }
        let mut poses = Vec::with_capacity(self.shapes.len());
        shape_poses(
            &self.chain,
            &self.world_from_base,
            &self.shapes,
            q,
            &mut poses,
        );
        let aabbs: Vec<Aabb> = self
            .shapes
            .iter()
            .zip(&poses)
            .map(|(s, p)| s.shape.compute_aabb(p))
            .collect();
        let margin = self.margin;
        let centres: Vec<Vector3<f64>> = poses
            .iter()
            .map(|p| Vector3::new(p.translation.x, p.translation.y, p.translation.z))
            .collect();
        // Environment: one report per (body, solid) even when several primitives touch it.
        let mut reported: Vec<usize> = Vec::new();
        for (body_index, body) in self.bodies.iter().enumerate() {
            if body.frame == 0 {
                continue;
            }
            reported.clear();
            for &i in &self.body_shapes[body_index] {
                let s = &self.shapes[i];
                for leaf in self.env_bvh.intersect_aabb(&aabbs[i]) {
                    let k = leaf as usize;
                    let e = &self.env[k];
                    if !e.enabled
                        || reported.contains(&k)
                        || e.sphere_clear(&centres[i], s.bound, margin)
                        || e.outline_clear(s, &poses[i], margin)
                    {
                        continue;
                    }
                    if s.within(&poses[i], &e.shape, &e.pose, margin) {
                        reported.push(k);
                        if let Some(h) = self.hits.borrow_mut().as_mut() {
                            h.push(k);
                        }
                        if !hit(&body.name, &e.name) {
                            return;
                        }
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            let (la, lb) = self.pair_shapes(a, b);
            let colliding = la.iter().any(|&i| {
                lb.iter().any(|&j| {
                    let (si, sj) = (&self.shapes[i], &self.shapes[j]);
                    let r = si.bound + sj.bound + margin;
                    (centres[i] - centres[j]).norm_squared() <= r * r
                        && aabbs[i].loosened(margin).intersects(&aabbs[j])
                        && robot_pair_within(si, &poses[i], sj, &poses[j], margin)
                })
            });
            if colliding && !hit(&self.bodies[a].name, &self.bodies[b].name) {
                return;
            }
        }
    }
}

fn sanitize_margin(margin: f64) -> f64 {
    if margin.is_finite() {
        margin.max(0.0)
    } else {
        0.0
    }
}

fn vector(v: Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// Parry distance; a pair parry cannot measure counts as touching (conservative).
fn pair_distance(p1: &Pose, s1: &SharedShape, p2: &Pose, s2: &SharedShape) -> f64 {
    query::distance(p1, s1.as_ref(), p2, s2.as_ref()).map_or(0.0, |d| d.distance)
}

/// nalgebra isometry to parry's pose.
pub fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rot3::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// Parry's cylinders run along y; URDF's and `world`'s along z. This turns parry's y into z.
fn z_cylinder_frame() -> Isometry3<f64> {
    Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2)
}

/// A parry shape for a URDF collision primitive, and `primitive_from_parry_shape`.
pub fn link_shape(shape: &CollisionShape) -> (Isometry3<f64>, SharedShape) {
    match *shape {
        CollisionShape::Capsule { radius, length } => (
            Isometry3::identity(),
            SharedShape::capsule_z(length.abs() / 2.0, radius.abs()),
        ),
        CollisionShape::Sphere { radius } => {
            (Isometry3::identity(), SharedShape::ball(radius.abs()))
        }
        CollisionShape::Cuboid { size } => {
            let h = size.abs() / 2.0;
            (Isometry3::identity(), SharedShape::cuboid(h.x, h.y, h.z))
        }
        CollisionShape::Cylinder { radius, length } => (
            z_cylinder_frame(),
            SharedShape::cylinder(length.abs() / 2.0, radius.abs()),
        ),
        CollisionShape::ConvexHull { ref points, radius } => {
            let points: Vec<Vector> = points.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
            // A degenerate (flat) point set: its bounding box grown by the radius, which
            // still holds it.
            let radius = radius.max(0.0);
            let shape = SharedShape::round_convex_hull(&points, radius).unwrap_or_else(|| {
                let h = points.iter().fold(Vector::ZERO, |m, p| m.max(p.abs()))
                    + Vector::splat(radius + 1e-4);
                SharedShape::cuboid(h.x, h.y, h.z)
            });
            (Isometry3::identity(), shape)
        }
    }
}

/// A scene shape at `world_from_object` as a parry pose and shape.
pub fn world_shape(
    shape: &Shape,
    world_from_object: &Isometry3<f64>,
) -> (Isometry3<f64>, SharedShape) {
    match *shape {
        Shape::Cuboid { half_extents } => {
            let h = half_extents.abs();
            (*world_from_object, SharedShape::cuboid(h.x, h.y, h.z))
        }
        Shape::Cylinder {
            radius,
            half_height,
        } => (
            world_from_object * z_cylinder_frame(),
            SharedShape::cylinder(half_height.abs(), radius.abs()),
        ),
    }
}

/// The bodies and primitives of a chain and an end effector.
fn robot_bodies(
    chain: &KinematicChain,
    gripper: Option<&EndEffector>,
) -> (Vec<Body>, Vec<RobotShape>) {
    let mut bodies = Vec::new();
    let mut shapes = Vec::new();
    for link in chain
        .links
        .iter()
        .filter(|l| !l.collisions.is_empty() || !l.self_collisions.is_empty())
    {
        bodies.push(Body {
            name: link.name.clone(),
            frame: link.frame,
        });
        let own_role = if link.self_collisions.is_empty() {
            Role::Both
        } else {
            Role::Environment
        };
        let placed = link
            .collisions
            .iter()
            .map(|c| (c, own_role))
            .chain(link.self_collisions.iter().map(|c| (c, Role::SelfOnly)));
        for (c, role) in placed {
            let (primitive_from_parry, shape) = link_shape(&c.shape);
            shapes.push(
                RobotShape::new(
                    bodies.len() - 1,
                    Mount::Frame(link.frame),
                    link.frame_from_link * c.link_from_shape * primitive_from_parry,
                    shape,
                )
                .with_role(role),
            );
        }
    }
    if let Some(g) = gripper.filter(|g| !g.parts.is_empty()) {
        bodies.push(Body {
            name: GRIPPER.into(),
            frame: DOF,
        });
        for p in &g.parts {
            let h = p.size.abs() / 2.0;
            shapes.push(RobotShape::new(
                bodies.len() - 1,
                Mount::Flange,
                p.flange_from_part,
                SharedShape::cuboid(h.x, h.y, h.z),
            ));
        }
        // Cups that stand out of the body (the PXT's, on holders under its profiles) as a
        // square prism from the body's far face to the lip, one cup diameter wide.
        let body_end = g
            .parts
            .iter()
            .map(|p| p.flange_from_part.translation.z + p.size.z.abs() / 2.0)
            .fold(f64::NEG_INFINITY, f64::max);
        for c in &g.cups {
            let lip = c.flange_from_cup.translation.vector;
            let length = lip.z - body_end;
            if length > 1e-6 {
                let r = c.spec.diameter / 2.0;
                shapes.push(RobotShape::new(
                    bodies.len() - 1,
                    Mount::Flange,
                    Isometry3::translation(lip.x, lip.y, body_end + length / 2.0),
                    SharedShape::cuboid(r, r, length / 2.0),
                ));
            }
        }
    }
    (bodies, shapes)
}

/// World poses of every robot primitive at `q`, into `out`.
fn shape_poses(
    chain: &KinematicChain,
    world_from_base: &Isometry3<f64>,
    shapes: &[RobotShape],
    q: &Joints,
    out: &mut Vec<Pose>,
) {
    let frames = chain.frames(q);
    out.clear();
    out.extend(shapes.iter().map(|s| {
        let base_from_mount = match s.mount {
            Mount::Frame(k) => frames.base_from_frame[k],
            Mount::Flange => frames.base_from_flange,
        };
        to_pose(&(world_from_base * base_from_mount * s.mount_from_shape))
    }));
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{GripperId, RobotModelId};

    fn empty_scene() -> Scene {
        Scene {
            world_from_robot_base: Isometry3::translation(0.0, 0.0, 0.5),
            objects: Vec::new(),
            boxes: Vec::new(),
            world_from_deposit: None,
        }
    }

    #[test]
    fn segment_to_box_distance_matches_parry() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let h = Vector::new(0.3, 0.1, 0.2);
        let cuboid = SharedShape::cuboid(h.x, h.y, h.z);
        for _ in 0..5000 {
            let mut p = || {
                Vector::new(
                    rng.random_range(-0.8..0.8),
                    rng.random_range(-0.8..0.8),
                    rng.random_range(-0.8..0.8),
                )
            };
            let (a, b) = (p(), p());
            let segment = SharedShape::segment(a, b);
            let want = pair_distance(&Pose::IDENTITY, &segment, &Pose::IDENTITY, &cuboid);
            let got = segment_box_distance_squared(a, b, h).sqrt();
            assert!((got - want).abs() < 1e-9, "{a:?} {b:?}: {got} vs {want}");
        }
    }

    #[test]
    fn adjacent_pairs_are_never_checked_and_some_pairs_are() {
        let robot = RobotModel::load(RobotModelId::Ur10e).unwrap();
        let gripper = EndEffector::new(GripperId::VacuumBlock, None);
        let pairs = SelfCollisionPairs::compute(&robot, Some(&gripper), 0.0, 500, 1);
        assert!(!pairs.pairs.is_empty());
        let frame = |n: &str| {
            if n == GRIPPER {
                DOF
            } else {
                robot
                    .chain
                    .links
                    .iter()
                    .find(|l| l.name == n)
                    .unwrap()
                    .frame
            }
        };
        for (a, b) in &pairs.pairs {
            assert!(frame(a).abs_diff(frame(b)) > 1, "{a} {b}");
        }
        // The gripper can fold back onto the upper arm.
        assert!(
            pairs
                .pairs
                .iter()
                .any(|(a, b)| a == "upper_arm_link" && b == GRIPPER),
            "{pairs:?}"
        );
    }

    #[test]
    fn a_box_in_front_of_the_gripper_is_named_and_releasing_works() {
        let robot = RobotModel::load(RobotModelId::Ur10e).unwrap();
        let gripper = EndEffector::new(GripperId::VacuumBlock, None);
        let mut model = CollisionModel::new(&robot, Some(&gripper), &empty_scene(), 0.01);
        let q = RobotModelId::Ur10e.default_home();
        assert!(!model.in_collision(&q), "{:?}", model.collisions(&q));
        let world_from_tcp =
            model.world_from_base() * robot.flange_pose(&q) * gripper.flange_from_tcp;
        // A block just below the cup plane, 5 mm away: inside the 10 mm margin.
        let below = world_from_tcp * Isometry3::translation(0.0, 0.0, 0.055);
        model.add_box("block", below, Vector3::new(0.1, 0.1, 0.1));
        assert_eq!(
            model.collisions(&q),
            vec![(GRIPPER.to_string(), "block".to_string())]
        );
        assert!(model.distance(&q) > 0.004 && model.distance(&q) < 0.006);
        assert!(model.set_enabled("block", false));
        assert!(!model.in_collision(&q));
        // Holding a box that reaches into the block again.
        model.set_enabled("block", true);
        model.set_enabled("block", false);
        model.hold_box(HeldBox {
            flange_from_box: gripper.flange_from_tcp * Isometry3::translation(0.0, 0.0, 0.1),
            size: Vector3::new(0.2, 0.2, 0.2),
        });
        assert!(!model.in_collision(&q), "{:?}", model.collisions(&q));
        model.set_enabled("block", true);
        assert!(
            model
                .collisions(&q)
                .contains(&(HELD_BOX.to_string(), "block".to_string()))
        );
        model.release_box();
        assert!(!model.body_names().iter().any(|n| n == HELD_BOX));
        assert!(model.in_collision(&[f64::NAN; DOF]));
    }
}
