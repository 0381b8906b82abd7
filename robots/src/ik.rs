//! Inverse kinematics: closed form for the UR family (all up to 8 solutions), damped least
//! squares (Levenberg-Marquardt) with seeded random restarts for the other arms.

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

use crate::chain::{DOF, JointLimit, Joints, KinematicChain};

/// Tuning of the numeric solver and how close a solution must reproduce the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Position tolerance (m).
    pub tolerance_m: f64,
    /// Orientation tolerance (rad).
    pub tolerance_rad: f64,
    /// Levenberg-Marquardt iterations per attempt.
    pub max_iterations: usize,
    /// Attempts: the seed first, then random starts.
    pub attempts: usize,
    /// Seed of the random starts (same seed, same solutions).
    pub seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tolerance_m: 1e-9,
            tolerance_rad: 1e-9,
            max_iterations: 100,
            attempts: 32,
            seed: 0,
        }
    }
}

/// Standard DH parameters of a UR arm, read off its chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrDh {
    /// Shoulder height (m).
    pub d1: f64,
    /// Upper arm (m, negative in UR's convention).
    pub a2: f64,
    /// Forearm (m, negative).
    pub a3: f64,
    /// Shoulder-to-wrist lateral offset (m).
    pub d4: f64,
    /// Wrist 1 to wrist 2 (m).
    pub d5: f64,
    /// Wrist 2 to flange (m).
    pub d6: f64,
    /// `base_link_from_dh_base` (UR's controller `base` frame is `base_link` turned pi about z).
    pub base_link_from_dh: Isometry3<f64>,
}

const ALPHA: [f64; DOF] = [PI / 2.0, 0.0, 0.0, PI / 2.0, -PI / 2.0, 0.0];

impl UrDh {
    /// Read the DH parameters off a chain laid out like UR's URDF; `None` if the chain is not a
    /// UR arm (checked by comparing DH and chain FK on a few configurations).
    pub fn from_chain(chain: &KinematicChain) -> Option<UrDh> {
        let o = |i: usize| chain.joints[i].origin.translation.vector;
        let dh = UrDh {
            d1: o(0).z,
            a2: o(2).x,
            a3: o(3).x,
            d4: o(3).z,
            d5: -o(4).y,
            d6: o(5).y,
            base_link_from_dh: Isometry3::from_parts(
                Translation3::identity(),
                chain.joints[0].origin.rotation,
            ),
        };
        let probes: [Joints; 3] = [
            [0.0; DOF],
            [0.3, -1.1, 0.7, -0.4, 1.2, 2.5],
            [-2.0, 0.4, -2.2, 1.9, -0.6, -1.3],
        ];
        probes
            .iter()
            .all(|q| pose_distance(&dh.forward(q), &chain.flange_pose(q)) < 1e-9)
            .then_some(dh)
    }

    fn d(&self) -> [f64; DOF] {
        [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6]
    }

    fn a(&self) -> [f64; DOF] {
        [0.0, self.a2, self.a3, 0.0, 0.0, 0.0]
    }

    /// `base_link_from_tool0` by the DH formula.
    pub fn forward(&self, q: &Joints) -> Isometry3<f64> {
        let (d, a) = (self.d(), self.a());
        let mut t = self.base_link_from_dh;
        for i in 0..DOF {
            t *= dh_standard(q[i], d[i], a[i], ALPHA[i]);
        }
        t
    }

    /// Every solution (up to 8) for `base_link_from_tool0`, each joint in (-pi, pi].
    pub fn solve(&self, target: &Isometry3<f64>) -> Vec<Joints> {
        let t = self.base_link_from_dh.inverse() * target;
        let r = t.rotation.to_rotation_matrix();
        let m = r.matrix();
        let (n, o, z) = (m.column(0), m.column(1), m.column(2));
        let p = t.translation.vector;
        let p05 = p - self.d6 * z;
        let radius = p05.x.hypot(p05.y);
        let mut out = Vec::with_capacity(8);
        if radius < self.d4.abs() - 1e-12 {
            return out;
        }
        let phi = p05.y.atan2(p05.x);
        let psi = (self.d4 / radius).clamp(-1.0, 1.0).asin();
        for theta1 in [phi + psi, phi + PI - psi] {
            let (s1, c1) = theta1.sin_cos();
            let c5 = (p.x * s1 - p.y * c1 - self.d4) / self.d6;
            if c5.abs() > 1.0 + 1e-10 {
                continue;
            }
            let acos5 = c5.clamp(-1.0, 1.0).acos();
            for theta5 in [acos5, -acos5] {
                let s5 = theta5.sin();
                let theta6 = if s5.abs() < 1e-12 {
                    0.0 // wrist singularity: joints 4 and 6 are coupled; any split works
                } else {
                    ((-o.x * s1 + o.y * c1) / s5).atan2((n.x * s1 - n.y * c1) / s5)
                };
                // T14 = T01^-1 T06 T56^-1 T45^-1: the planar 3R problem of joints 2-4.
                let t01 = dh_standard(theta1, self.d1, 0.0, ALPHA[0]);
                let t45 = dh_standard(theta5, self.d5, 0.0, ALPHA[4]);
                let t56 = dh_standard(theta6, self.d6, 0.0, ALPHA[5]);
                let t14 = t01.inverse() * t * t56.inverse() * t45.inverse();
                let x = t14.translation.x;
                let y = t14.translation.y;
                let r14 = t14.rotation.to_rotation_matrix();
                let theta234 = r14.matrix()[(1, 0)].atan2(r14.matrix()[(0, 0)]);
                let c3 = (x * x + y * y - self.a2 * self.a2 - self.a3 * self.a3)
                    / (2.0 * self.a2 * self.a3);
                if c3.abs() > 1.0 + 1e-10 {
                    continue;
                }
                let acos3 = c3.clamp(-1.0, 1.0).acos();
                for theta3 in [acos3, -acos3] {
                    let theta2 = y.atan2(x)
                        - (self.a3 * theta3.sin()).atan2(self.a2 + self.a3 * theta3.cos());
                    let theta4 = theta234 - theta2 - theta3;
                    out.push([theta1, theta2, theta3, theta4, theta5, theta6].map(wrap_pi));
                }
            }
        }
        out
    }
}

/// Standard (distal) DH: Rz(theta) Tz(d) Tx(a) Rx(alpha).
fn dh_standard(theta: f64, d: f64, a: f64, alpha: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta),
    ) * Isometry3::from_parts(
        Translation3::new(a, 0.0, d),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha),
    )
}

/// Wrap an angle into (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Position error (m) plus orientation error (rad) between two poses: the larger of the two.
pub fn pose_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = a.rotation.angle_to(&b.rotation);
    dp.max(dr)
}

/// Among the 2 pi-equivalents of each joint that lie within its limits, pick the one nearest the
/// seed. `None` if some joint has no equivalent within limits.
pub fn nearest_equivalent(q: &Joints, seed: &Joints, limits: &[JointLimit; DOF]) -> Option<Joints> {
    let mut out = [0.0; DOF];
    for i in 0..DOF {
        let base = q[i] + TAU * ((seed[i] - q[i]) / TAU).round();
        let mut best: Option<f64> = None;
        for k in -2..=2 {
            let c = base + k as f64 * TAU;
            if limits[i].contains(c, 1e-12)
                && best.is_none_or(|b| (c - seed[i]).abs() < (b - seed[i]).abs())
            {
                best = Some(c.clamp(limits[i].lower, limits[i].upper));
            }
        }
        out[i] = best?;
    }
    Some(out)
}

/// The 6-vector pose error `[p_target - p; rotation vector of R_target R^T]` in the base frame.
fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

fn bring_within(q: &mut Joints, limits: &[JointLimit; DOF]) {
    for i in 0..DOF {
        let l = &limits[i];
        if l.contains(q[i], 0.0) {
            continue;
        }
        if l.upper - l.lower >= TAU {
            let shifted = q[i] - TAU * ((q[i] - l.lower) / TAU).floor();
            if l.contains(shifted, 0.0) {
                q[i] = shifted;
                continue;
            }
        }
        q[i] = q[i].clamp(l.lower, l.upper);
    }
}

/// Outcome of one Levenberg-Marquardt descent.
fn descend(
    chain: &KinematicChain,
    target: &Isometry3<f64>,
    start: Joints,
    limits: &[JointLimit; DOF],
    opts: &IkOptions,
) -> Option<Joints> {
    let mut q = start;
    bring_within(&mut q, limits);
    let mut frames = chain.frames(&q);
    let mut err = pose_error(&frames.base_from_flange, target);
    let mut cost = err.norm_squared();
    let mut lambda = 1e-3;
    let converged = |e: &Vector6<f64>| {
        e.fixed_rows::<3>(0).norm() <= opts.tolerance_m
            && e.fixed_rows::<3>(3).norm() <= opts.tolerance_rad
    };
    for _ in 0..opts.max_iterations {
        if converged(&err) {
            return Some(q);
        }
        let jac = chain.jacobian_from_frames(&frames);
        let jtj = jac.transpose() * jac;
        let jte = jac.transpose() * err;
        let mut improved = false;
        for _ in 0..8 {
            let damped = jtj + Matrix6::identity() * lambda;
            let Some(step) = damped.cholesky().map(|c| c.solve(&jte)) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = q;
            for i in 0..DOF {
                trial[i] += step[i];
            }
            bring_within(&mut trial, limits);
            let trial_frames = chain.frames(&trial);
            let trial_err = pose_error(&trial_frames.base_from_flange, target);
            let trial_cost = trial_err.norm_squared();
            if trial_cost < cost {
                q = trial;
                frames = trial_frames;
                err = trial_err;
                cost = trial_cost;
                lambda = (lambda / 3.0).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break; // a local minimum or a joint limit: let a restart try elsewhere
        }
    }
    converged(&err).then_some(q)
}

/// Uniform random joint vector within limits (full turns folded to one turn around zero).
pub fn random_joints(rng: &mut impl Rng, limits: &[JointLimit; DOF]) -> Joints {
    std::array::from_fn(|i| {
        let lo = limits[i].lower.max(-PI);
        let hi = limits[i].upper.min(PI);
        rng.random_range(lo..=hi)
    })
}

/// Numeric IK: solutions found from `seeds` then from random starts, deduplicated (joint
/// distance < 1e-4 rad after wrapping). `first_only` stops at the first solution.
pub fn solve_numeric(
    chain: &KinematicChain,
    target: &Isometry3<f64>,
    seeds: &[Joints],
    opts: &IkOptions,
    first_only: bool,
) -> Vec<Joints> {
    let limits = chain.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut found: Vec<Joints> = Vec::new();
    for attempt in 0..opts.attempts.max(seeds.len()) {
        let start = seeds
            .get(attempt)
            .copied()
            .unwrap_or_else(|| random_joints(&mut rng, &limits));
        if let Some(q) = descend(chain, target, start, &limits, opts) {
            let duplicate = found
                .iter()
                .any(|f| f.iter().zip(&q).all(|(a, b)| wrap_pi(a - b).abs() < 1e-4));
            if !duplicate {
                found.push(q);
                if first_only {
                    break;
                }
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_pi_maps_into_half_open_interval() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-12);
    }

    #[test]
    fn nearest_equivalent_respects_limits() {
        let full = JointLimit {
            lower: -TAU,
            upper: TAU,
            velocity: 1.0,
            effort: 1.0,
        };
        let half = JointLimit {
            lower: -PI,
            upper: PI,
            ..full
        };
        let limits = [full, half, full, full, full, full];
        let q = [3.0, 3.0, 0.0, 0.0, 0.0, 0.0];
        let seed = [-3.0, -3.0, 6.0, 0.0, 0.0, 0.0];
        let near = nearest_equivalent(&q, &seed, &limits).unwrap();
        assert!((near[0] - (3.0 - TAU)).abs() < 1e-12);
        assert!((near[1] - 3.0).abs() < 1e-12, "elbow cannot wrap past pi");
        assert!((near[2] - TAU).abs() < 1e-12);
    }
}
