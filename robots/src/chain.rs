//! Serial kinematic chains: forward kinematics of every link and the flange, the geometric
//! Jacobian. Built from URDF (see `urdf.rs`); urdf-rs types never leave this crate.

use nalgebra::{Isometry3, Matrix3, Matrix6, Unit, UnitQuaternion, Vector3};

/// Number of joints of every cobot palletwin models.
pub const DOF: usize = 6;

/// A joint vector (rad).
pub type Joints = [f64; DOF];

/// Position and speed limits of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lowest position (rad).
    pub lower: f64,
    /// Highest position (rad).
    pub upper: f64,
    /// Largest speed (rad/s).
    pub velocity: f64,
    /// Largest torque (N m).
    pub effort: f64,
}

impl JointLimit {
    /// Whether `q` lies within the position range (with a tolerance of `eps` rad).
    pub fn contains(&self, q: f64, eps: f64) -> bool {
        q >= self.lower - eps && q <= self.upper + eps
    }
}

/// One revolute joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// URDF name.
    pub name: String,
    /// `previous_frame_from_joint_frame` at q = 0 (fixed URDF joints before it folded in). The
    /// previous frame is the base for joint 0, else the previous joint's frame.
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Limits.
    pub limit: JointLimit,
}

/// Collision primitives a link carries, in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionShape {
    /// A capsule along the local z axis: segment of `length` centred at the origin.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the segment between the cap centres (m).
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A box with these full sizes (m).
    Cuboid {
        /// Size along x, y, z (m).
        size: Vector3<f64>,
    },
    /// A cylinder along the local z axis.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Height (m).
        length: f64,
    },
    /// The convex hull of these points (m, shape frame), its surface grown by `radius`.
    ConvexHull {
        /// The hull's vertices (shared: a model is cloned per planning query).
        points: std::sync::Arc<[nalgebra::Point3<f64>]>,
        /// How far the surface stands out past the points' hull (m).
        radius: f64,
    },
}

/// A collision primitive placed in its link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCollision {
    /// `link_from_shape`.
    pub link_from_shape: Isometry3<f64>,
    /// The primitive.
    pub shape: CollisionShape,
}

/// A link's mass properties (URDF `<inertial>`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertial {
    /// Mass (kg).
    pub mass: f64,
    /// `link_from_com`: the centre of mass and the frame the inertia is given in.
    pub link_from_com: Isometry3<f64>,
    /// Inertia about the centre of mass, in the `com` frame (kg m^2).
    pub inertia: Matrix3<f64>,
}

/// A rigid link: which chain frame it rides on and where it sits there.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainLink {
    /// URDF name.
    pub name: String,
    /// 0 = the base; k = the frame of joint k-1 (so links after joint 1 ride on frame 1).
    pub frame: usize,
    /// `frame_from_link`.
    pub frame_from_link: Isometry3<f64>,
    /// Mass (kg), when the URDF gives one.
    pub mass: Option<f64>,
    /// Mass, centre of mass and inertia, when the URDF gives a mass.
    pub inertial: Option<LinkInertial>,
    /// Collision geometry: against the environment, and against the robot's other links unless
    /// `self_collisions` is given.
    pub collisions: Vec<LinkCollision>,
    /// A tighter model checked only against the robot's other links (a controller's own
    /// self-collision capsules, URDF `<collision name="self_collision">`); empty: `collisions`
    /// serve both. A controller stops the real arm on its model, so the twin allows what it
    /// allows.
    pub self_collisions: Vec<LinkCollision>,
}

/// A six-joint serial chain from `base_link` (the mounting face) to `tool0` (the flange, z out).
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicChain {
    /// The revolute joints, base first.
    pub joints: [ChainJoint; DOF],
    /// `last_joint_frame_from_flange`.
    pub flange_offset: Isometry3<f64>,
    /// Every link of the description.
    pub links: Vec<ChainLink>,
}

/// Frames of the chain for one joint vector: `base_from_frame[k]`, k = 0 the base, k = i + 1 after
/// joint i; and the flange.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainFrames {
    /// `base_from_frame`, 7 entries.
    pub base_from_frame: [Isometry3<f64>; DOF + 1],
    /// `base_from_flange`.
    pub base_from_flange: Isometry3<f64>,
}

impl KinematicChain {
    fn joint_transform(&self, i: usize, q: f64) -> Isometry3<f64> {
        let j = &self.joints[i];
        j.origin * UnitQuaternion::from_axis_angle(&j.axis, q)
    }

    /// `base_from_flange` for `q`.
    pub fn flange_pose(&self, q: &Joints) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for (i, &qi) in q.iter().enumerate() {
            t *= self.joint_transform(i, qi);
        }
        t * self.flange_offset
    }

    /// Every chain frame and the flange for `q`.
    pub fn frames(&self, q: &Joints) -> ChainFrames {
        let mut base_from_frame = [Isometry3::identity(); DOF + 1];
        for i in 0..DOF {
            base_from_frame[i + 1] = base_from_frame[i] * self.joint_transform(i, q[i]);
        }
        let base_from_flange = base_from_frame[DOF] * self.flange_offset;
        ChainFrames {
            base_from_frame,
            base_from_flange,
        }
    }

    /// `base_from_link` of every link, in `links` order.
    pub fn link_poses(&self, q: &Joints) -> Vec<Isometry3<f64>> {
        let frames = self.frames(q);
        self.links
            .iter()
            .map(|l| frames.base_from_frame[l.frame] * l.frame_from_link)
            .collect()
    }

    /// Geometric Jacobian of the flange in the base frame: rows 0-2 the linear velocity of the
    /// flange origin, rows 3-5 the angular velocity, per unit joint speed.
    pub fn jacobian(&self, q: &Joints) -> Matrix6<f64> {
        let frames = self.frames(q);
        self.jacobian_from_frames(&frames)
    }

    /// The Jacobian from frames already computed (saves one FK in iterative solvers).
    pub fn jacobian_from_frames(&self, frames: &ChainFrames) -> Matrix6<f64> {
        let p_end = frames.base_from_flange.translation.vector;
        let mut jac = Matrix6::zeros();
        for i in 0..DOF {
            // Joint i rotates frame i+1 about its axis through that frame's origin.
            let f = &frames.base_from_frame[i + 1];
            let z = f.rotation * self.joints[i].axis.into_inner();
            let lin = z.cross(&(p_end - f.translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        jac
    }

    /// Whether every joint of `q` is within its limits (tolerance `eps` rad).
    pub fn within_limits(&self, q: &Joints, eps: f64) -> bool {
        q.iter()
            .zip(&self.joints)
            .all(|(&qi, j)| j.limit.contains(qi, eps))
    }

    /// Joint limits in joint order.
    pub fn limits(&self) -> [JointLimit; DOF] {
        std::array::from_fn(|i| self.joints[i].limit)
    }
}

/// Build an isometry from URDF `xyz` and `rpy`.
pub(crate) fn isometry_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    // Scenario poses use the URDF convention too: one implementation for both.
    world::PoseConfig { xyz, rpy }.isometry()
}
