//! The transport constraint of thesis §1.3.2: while a box is held it stays horizontal, i.e. the
//! box's z axis stays within a tolerance of world up along the whole path.
//!
//! Why projection and not a precomputed constrained-state database (Sucan & Chitta 2012, what the
//! thesis used through MoveIt): the study has 57 cells and the constraint lives in the world
//! frame, so its shape in joint space changes with the mount (HC, VC, VRC tilt the robot base by
//! 90 deg) and with the grasp side (a top grasp holds the box along the tool axis, a side grasp
//! across it). A database per (robot, mount, grasp side) would have to be sampled and stored for
//! every combination and still only approximates the manifold; projecting onto it with the
//! Jacobian (OMPL's projected state space, Kingston et al. 2019) is exact to the solver's
//! tolerance, needs no precomputation and costs a few forward-kinematics calls per state.

use nalgebra::{Isometry3, Matrix3, Matrix3x6, Unit, Vector3};

use robots::{DOF, JointLimit, Joints, KinematicChain};

use crate::collision::TiltBound;

/// Newton iterations of one projection.
const PROJECTION_ITERATIONS: usize = 30;
/// Damping of the least-squares step (rad^2): keeps the step bounded near singularities.
const DAMPING: f64 = 1e-6;

/// Keep an axis fixed to the flange (the held box's z) within `tolerance` of an axis fixed to
/// the base (world up, seen from the robot base).
#[derive(Debug, Clone, PartialEq)]
pub struct UprightConstraint {
    chain: KinematicChain,
    /// World up in the robot base frame.
    up_in_base: Unit<Vector3<f64>>,
    /// The held box's z axis in the flange frame.
    axis_in_flange: Unit<Vector3<f64>>,
    tolerance: f64,
    /// Projections stop below this tilt (rad), well inside the tolerance, so the straight edges
    /// between projected states stay inside it too.
    target: f64,
}

impl UprightConstraint {
    /// The constraint for a box whose z axis is `axis_in_flange` (flange frame), with the robot
    /// base turned so that world up is `up_in_base`, allowing `tolerance` rad of tilt.
    pub fn new(
        chain: &KinematicChain,
        up_in_base: Vector3<f64>,
        axis_in_flange: Vector3<f64>,
        tolerance: f64,
    ) -> UprightConstraint {
        let tolerance = if tolerance.is_finite() {
            tolerance.clamp(1e-6, std::f64::consts::FRAC_PI_2)
        } else {
            1e-6
        };
        UprightConstraint {
            chain: chain.clone(),
            up_in_base: Unit::new_normalize(up_in_base),
            axis_in_flange: Unit::new_normalize(axis_in_flange),
            tolerance,
            target: tolerance * 1e-3,
        }
    }

    /// The tolerance (rad).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Angle between the held axis and up at `q` (rad, in [0, pi]).
    pub fn tilt(&self, q: &Joints) -> f64 {
        let b = self.chain.flange_pose(q).rotation * self.axis_in_flange.into_inner();
        b.dot(&self.up_in_base).clamp(-1.0, 1.0).acos()
    }

    /// Whether `q` satisfies the constraint.
    pub fn satisfied(&self, q: &Joints) -> bool {
        self.tilt(q) <= self.tolerance
    }

    /// The bound in world terms, for a robot base at `world_from_base`: what the batched
    /// checks test in their lanes.
    pub fn tilt_bound(&self, world_from_base: &Isometry3<f64>) -> TiltBound {
        TiltBound {
            axis_in_flange: self.axis_in_flange.into_inner(),
            up_in_world: world_from_base.rotation * self.up_in_base.into_inner(),
            cos_tolerance: self.tolerance.cos(),
        }
    }

    /// The state on the constraint manifold nearest `q` in the least-squares sense: damped
    /// Gauss-Newton steps (minimum-norm joint step) that rotate the held axis b onto up about
    /// `b x up` by the tilt angle. `None` when it does not converge or the result leaves
    /// `limits`.
    pub fn project(&self, q: &Joints, limits: &[JointLimit; DOF]) -> Option<Joints> {
        let up = self.up_in_base.into_inner();
        let mut q = *q;
        debug_assert!(self.axis_in_flange.norm() > 0.5);
        for _ in 0..PROJECTION_ITERATIONS {
            let frames = self.chain.frames(&q);
            let b = frames.base_from_flange.rotation * self.axis_in_flange.into_inner();
            let cos = b.dot(&up);
            if cos > 0.0 && cos.clamp(-1.0, 1.0).acos() <= self.target {
                return (0..DOF)
                    .all(|i| limits[i].contains(q[i], 1e-9))
                    .then_some(q);
            }
            // The rotation that levels b: about b x up by the tilt angle. Only angular velocity
            // across b moves b, so the equations are (I - b b^T) J_w dq = axis * angle.
            let cross = b.cross(&up);
            let axis = if cross.norm() > 1e-9 {
                cross.normalize()
            } else {
                // Upside down: any horizontal axis across b.
                b.cross(&Vector3::x())
                    .try_normalize(1e-9)
                    .unwrap_or_else(|| b.cross(&Vector3::y()).normalize())
            };
            let error = -axis * cos.clamp(-1.0, 1.0).acos();
            let jac = self.chain.jacobian_from_frames(&frames);
            let across = Matrix3::identity() - b * b.transpose();
            let mut j = Matrix3x6::zeros();
            for i in 0..DOF {
                let w = Vector3::new(jac[(3, i)], jac[(4, i)], jac[(5, i)]);
                j.set_column(i, &(across * w));
            }
            let jjt = j * j.transpose() + Matrix3::identity() * DAMPING;
            let step = j.transpose() * jjt.try_inverse()? * error;
            if !step.iter().all(|v| v.is_finite()) {
                return None;
            }
            // Bound the step so one iteration cannot flip to another branch of the arm.
            let norm = step.norm();
            let scale = if norm > 0.5 { 0.5 / norm } else { 1.0 };
            for i in 0..DOF {
                q[i] -= step[i] * scale;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use robots::RobotModel;
    use world::RobotModelId;

    #[test]
    fn projection_levels_a_tool_down_box() {
        let robot = RobotModel::load(RobotModelId::Ur10).unwrap();
        let limits = robot.chain.limits();
        // A top grasp holds the box with its z against the tool z.
        let c =
            UprightConstraint::new(&robot.chain, Vector3::z(), -Vector3::z(), 5f64.to_radians());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut projected = 0;
        for _ in 0..200 {
            let q = robots::ik::random_joints(&mut rng, &limits);
            if let Some(p) = c.project(&q, &limits) {
                projected += 1;
                assert!(c.tilt(&p) < 1e-4, "tilt {}", c.tilt(&p));
                // A projection moves the arm, but not wildly.
                assert!(robots::joint_distance(&p, &q) < 3.2);
            }
        }
        assert!(projected > 150, "only {projected} of 200 projected");
    }
}
