//! Time parameterization of a joint-space path under per-joint speed and acceleration limits:
//! an executable trajectory (stream it at the controller's period with [`Trajectory::resample`])
//! and its duration as a cycle-time estimate.
//!
//! The trajectory is piecewise linear in time through finely spaced states, so its acceleration
//! is discrete: at each state, the change of segment velocity divided by the mean of the two
//! segment durations, with the robot at rest before the first state and after the last
//! ([`Trajectory::accelerations`]). This is exact for phases of constant acceleration (segment
//! velocities are the continuous ones at the segment midpoints) and errs only where the
//! acceleration switches inside a segment: a move of a single segment would come out at 0.71 of
//! its true time, so [`time_parameterize`] first subdivides the path.
//!
//! Each segment gets one constant path speed, as fast as a forward pass (speeding up from rest),
//! a backward pass (braking to rest) and, should the two disagree at a state, repair sweeps
//! allow. The result is checked with the formulas [`Trajectory`] uses, 1e-7 below the limits,
//! so [`check_limits`] passes on it even though the stored times are rounded.

use robots::{DOF, Joints, RobotModel};

use crate::rrt::JointPath;

/// Relative margin kept below every limit while optimizing. The times of a [`Trajectory`] are
/// rounded to the last bit of their magnitude, and accelerations recomputed from them differ by
/// about speed * ulp(t) / dt^2: 1e-9 relative at 0.001 rad steps over a few seconds.
const MARGIN: f64 = 1e-7;
/// Factor on the closed-form speed bounds so rounding never puts them just above a limit.
const SAFE: f64 = 1.0 - 1e-12;
/// Relative tolerance of the final check of the speeds, on exact segment durations.
const CHECK_TOLERANCE: f64 = 1e-9;
/// A state within this (rad, every joint) of the previous one is dropped: the direction of such
/// a segment is rounding noise, which would be a fake sharp corner and stop the robot.
const DUPLICATE: f64 = 1e-9;
/// Most repair sweeps; in practice a few settle every path.
const MAX_SWEEPS: usize = 1000;

/// Per-joint speed (rad/s) and acceleration (rad/s^2) limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest joint speed (rad/s).
    pub velocity: [f64; DOF],
    /// Largest joint acceleration (rad/s^2).
    pub acceleration: [f64; DOF],
}

impl Limits {
    /// Limits from explicit values; each must be positive and finite.
    pub fn new(velocity: [f64; DOF], acceleration: [f64; DOF]) -> Result<Limits, TimingError> {
        let limits = Limits {
            velocity,
            acceleration,
        };
        limits.validate()?;
        Ok(limits)
    }

    /// The model's limits: speeds from its URDF chain, accelerations from `model.acceleration`.
    pub fn of(model: &RobotModel) -> Result<Limits, TimingError> {
        Limits::new(model.chain.limits().map(|l| l.velocity), model.acceleration)
    }

    /// Every speed limit times `velocity_scale` and every acceleration limit times
    /// `acceleration_scale` (a speed slider). Scaling speeds by s and accelerations by s^2
    /// stretches every trajectory in time by exactly 1/s.
    pub fn scaled(
        self,
        velocity_scale: f64,
        acceleration_scale: f64,
    ) -> Result<Limits, TimingError> {
        Limits::new(
            self.velocity.map(|v| v * velocity_scale),
            self.acceleration.map(|a| a * acceleration_scale),
        )
    }

    /// The first limit that is not positive and finite, as an error.
    pub fn validate(&self) -> Result<(), TimingError> {
        for (kind, values) in [
            (LimitKind::Velocity, &self.velocity),
            (LimitKind::Acceleration, &self.acceleration),
        ] {
            if let Some(joint) = values.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(TimingError::BadLimit {
                    kind,
                    joint,
                    value: values[joint],
                });
            }
        }
        Ok(())
    }
}

/// Which limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// Joint speed, per segment.
    Velocity,
    /// Joint acceleration, per state (vertex).
    Acceleration,
}

impl LimitKind {
    /// What the index of a violation of this kind counts.
    fn place(self) -> &'static str {
        match self {
            LimitKind::Velocity => "segment",
            LimitKind::Acceleration => "state",
        }
    }
}

impl std::fmt::Display for LimitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LimitKind::Velocity => "velocity",
            LimitKind::Acceleration => "acceleration",
        })
    }
}

/// A trajectory over a limit: the first one found.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("joint {joint} {kind} {value} at {place} {index} exceeds the limit {limit}", place = .kind.place())]
pub struct LimitViolation {
    /// Which limit.
    pub kind: LimitKind,
    /// The joint (0-based).
    pub joint: usize,
    /// Segment index (velocity; segment i runs from state i to i + 1) or state index
    /// (acceleration).
    pub index: usize,
    /// The offending value (rad/s or rad/s^2, signed).
    pub value: f64,
    /// The limit.
    pub limit: f64,
}

/// Why a path could not be timed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimingError {
    /// A limit is zero, negative, NaN or infinite.
    #[error("{kind} limit of joint {joint} is {value}: limits must be positive and finite")]
    BadLimit {
        /// Which limit.
        kind: LimitKind,
        /// The joint (0-based).
        joint: usize,
        /// Its value.
        value: f64,
    },
    /// The resolution is NaN, zero or negative.
    #[error("resolution {0} rad: must be positive (infinity keeps the waypoints)")]
    BadResolution(f64),
    /// The path has no waypoint.
    #[error("the path has no waypoint")]
    EmptyPath,
    /// A waypoint has a NaN or infinite joint value.
    #[error("waypoint {index} has a non-finite joint value: {q:?}")]
    BadWaypoint {
        /// Its index.
        index: usize,
        /// The waypoint.
        q: Joints,
    },
    /// The speeds still broke a limit after the repair sweeps (a bug: report the path).
    #[error(
        "the speeds did not settle within the limits after {sweeps} repair sweeps: {violation}"
    )]
    NotConverged {
        /// Repair sweeps run.
        sweeps: usize,
        /// What was still violated.
        violation: LimitViolation,
    },
}

/// A trajectory piecewise linear in time: `states[i]` at `times[i]`, joints moving at constant
/// velocity in between.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Time of each state (s): `times[0] == 0`, strictly increasing.
    pub times: Vec<f64>,
    /// The states, as many as times.
    pub states: Vec<Joints>,
}

impl Trajectory {
    /// Time of the last state (s); the cycle-time estimate of the move.
    pub fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The state at time `t` (s), interpolated linearly; before the start (or NaN) the first
    /// state, after the end the last.
    ///
    /// # Panics
    /// If the trajectory has no state.
    pub fn sample(&self, t: f64) -> Joints {
        let last = self.states.len() - 1;
        if t.is_nan() || t <= self.times[0] {
            return self.states[0];
        }
        if t >= self.times[last] {
            return self.states[last];
        }
        // 1 <= i <= last: times[i - 1] <= t < times[i].
        let i = self.times.partition_point(|&ti| ti <= t);
        let s = (t - self.times[i - 1]) / (self.times[i] - self.times[i - 1]);
        lerp(&self.states[i - 1], &self.states[i], s)
    }

    /// The trajectory sampled every `dt` seconds (0.002 for UR's `servoj`), the exact end state
    /// at the exact duration last (the final step is shorter unless `dt` divides the duration).
    /// Sample times are `k * dt`, not a running sum, so they do not drift.
    ///
    /// # Panics
    /// If `dt` is not positive and finite, or the trajectory has no state.
    pub fn resample(&self, dt: f64) -> Trajectory {
        assert!(
            dt.is_finite() && dt > 0.0,
            "resample period must be positive and finite, got {dt}"
        );
        let duration = self.duration();
        let mut times = vec![0.0];
        // A last step shorter than a millionth of dt would turn rounding into velocity.
        times.extend(
            (1..)
                .map(|k| k as f64 * dt)
                .take_while(|&t| t < duration - dt * 1e-6),
        );
        if duration > 0.0 {
            times.push(duration);
        }
        let states = times.iter().map(|&t| self.sample(t)).collect();
        Trajectory { times, states }
    }

    /// Velocity of each segment (rad/s): state difference over time difference; one fewer than
    /// the states.
    pub fn velocities(&self) -> Vec<Joints> {
        self.times
            .windows(2)
            .zip(self.states.windows(2))
            .map(|(t, q)| segment_velocity(&q[0], &q[1], t[1] - t[0]))
            .collect()
    }

    /// Acceleration at each state (rad/s^2), as many as the states (none for a single state):
    /// at an interior state `(v[i] - v[i-1]) / ((t[i+1] - t[i-1]) / 2)`; the robot is at rest
    /// before the first state and after the last, so the first is `v[0] / (dt[0] / 2)` and the
    /// last `-v[last] / (dt[last] / 2)`.
    pub fn accelerations(&self) -> Vec<Joints> {
        let dt: Vec<f64> = self.times.windows(2).map(|t| t[1] - t[0]).collect();
        accelerations_of(&self.velocities(), &dt)
    }
}

/// Accelerations at the states of segments with velocities `v` and durations `dt`, at rest
/// before and after.
fn accelerations_of(v: &[Joints], dt: &[f64]) -> Vec<Joints> {
    let n = v.len();
    if n == 0 {
        return Vec::new();
    }
    let mut out = Vec::with_capacity(n + 1);
    out.push(v[0].map(|x| x / (dt[0] / 2.0)));
    out.extend((1..n).map(|i| vertex_acceleration(&v[i - 1], &v[i], dt[i - 1], dt[i])));
    out.push(v[n - 1].map(|x| -x / (dt[n - 1] / 2.0)));
    out
}

/// The first segment velocity of `traj` above `limits` by more than `tolerance` (relative: a
/// value passes up to `limit * (1 + tolerance)`). NaN fails.
pub fn check_velocities(
    traj: &Trajectory,
    limits: &Limits,
    tolerance: f64,
) -> Result<(), LimitViolation> {
    first_violation(
        &traj.velocities(),
        &limits.velocity,
        tolerance,
        LimitKind::Velocity,
    )
}

/// The first segment velocity or state acceleration of `traj` above `limits` by more than
/// `tolerance` (relative), velocities checked first.
pub fn check_limits(
    traj: &Trajectory,
    limits: &Limits,
    tolerance: f64,
) -> Result<(), LimitViolation> {
    check_velocities(traj, limits, tolerance)?;
    first_violation(
        &traj.accelerations(),
        &limits.acceleration,
        tolerance,
        LimitKind::Acceleration,
    )
}

fn first_violation(
    values: &[Joints],
    limit: &[f64; DOF],
    tolerance: f64,
    kind: LimitKind,
) -> Result<(), LimitViolation> {
    for (index, value) in values.iter().enumerate() {
        for joint in 0..DOF {
            let x = value[joint];
            if x.is_nan() || x.abs() > limit[joint] * (1.0 + tolerance) {
                return Err(LimitViolation {
                    kind,
                    joint,
                    index,
                    value: x,
                    limit: limit[joint],
                });
            }
        }
    }
    Ok(())
}

/// A time-optimal-in-practice trajectory along `path` within `limits`, in the discrete model of
/// [`Trajectory::accelerations`], at rest at both ends; its duration is the cycle-time estimate.
///
/// The path is first subdivided so no joint moves more than `resolution` rad between states
/// (waypoints kept exact; `f64::INFINITY` keeps only the waypoints, for a path that is dense
/// already). At 0.01 rad a straight move takes the continuous trapezoid time to 1e-7. A sharp
/// corner between waypoints forces a near stop, the slower the finer the resolution (speed
/// about the square root of it: 0.14 rad/s through a right angle at 0.01 rad on a UR10), as a
/// polyline corner should. States within 1e-9 rad of the previous one are dropped (the end state
/// stays exact); a path of one state gives a zero-duration trajectory. Deterministic. Cost:
/// linear in the number of states, about 2 ms for 500 in the dev profile.
pub fn time_parameterize(
    path: &JointPath,
    limits: &Limits,
    resolution: f64,
) -> Result<Trajectory, TimingError> {
    limits.validate()?;
    if resolution.is_nan() || resolution <= 0.0 {
        return Err(TimingError::BadResolution(resolution));
    }
    if path.waypoints.is_empty() {
        return Err(TimingError::EmptyPath);
    }
    if let Some(index) = path
        .waypoints
        .iter()
        .position(|q| q.iter().any(|x| !x.is_finite()))
    {
        return Err(TimingError::BadWaypoint {
            index,
            q: path.waypoints[index],
        });
    }
    let states = distinct(subdivided(path, resolution));
    if states.len() == 1 {
        return Ok(Trajectory {
            times: vec![0.0],
            states,
        });
    }
    let problem = Problem::new(&states, limits);
    let (speeds, sweeps) = problem.solve();
    let durations = problem.durations(&speeds);
    problem
        .verify(&durations)
        .map_err(|violation| TimingError::NotConverged { sweeps, violation })?;
    Ok(Trajectory {
        times: running_sum(&durations),
        states,
    })
}

/// 0 and the running sums of `dt`, compensated (Neumaier) so thousands of short segments do not
/// add up their rounding errors.
fn running_sum(dt: &[f64]) -> Vec<f64> {
    let mut times = Vec::with_capacity(dt.len() + 1);
    times.push(0.0);
    let (mut sum, mut carry) = (0.0_f64, 0.0);
    for &x in dt {
        let t = sum + x;
        carry += if sum.abs() >= x.abs() {
            (sum - t) + x
        } else {
            (x - t) + sum
        };
        sum = t;
        times.push(sum + carry);
    }
    times
}

/// `path.interpolated(resolution)`, every waypoint exact: a + (b - a) * 1.0 need not be b.
fn subdivided(path: &JointPath, resolution: f64) -> Vec<Joints> {
    let mut states = vec![path.waypoints[0]];
    for w in path.waypoints.windows(2) {
        let edge = JointPath {
            waypoints: w.to_vec(),
        }
        .interpolated(resolution);
        states.extend_from_slice(&edge[1..edge.len() - 1]);
        states.push(w[1]);
    }
    states
}

/// `states` without near-duplicates; the first and the last state kept exact.
fn distinct(states: Vec<Joints>) -> Vec<Joints> {
    let near = |a: &Joints, b: &Joints| (0..DOF).all(|j| (a[j] - b[j]).abs() <= DUPLICATE);
    let end = states[states.len() - 1];
    let mut out = vec![states[0]];
    for q in &states[1..] {
        if !near(&out[out.len() - 1], q) {
            out.push(*q);
        }
    }
    if out.len() > 1 && out[out.len() - 1] != end {
        // The end was dropped as a near-duplicate of the last kept state: that one becomes it.
        out.pop();
        while out.len() > 1 && near(&out[out.len() - 1], &end) {
            out.pop();
        }
        if !near(&out[out.len() - 1], &end) {
            out.push(end);
        }
    }
    out
}

struct Segment {
    delta: Joints,
    /// Joint-space length (rad, Euclidean): the path speed w gives the duration length / w.
    length: f64,
}

/// The speed-selection problem: one path speed per segment, bounded per segment (joint speeds,
/// rest at the ends) and coupled pairwise at each interior state (joint accelerations).
struct Problem {
    segments: Vec<Segment>,
    /// Per segment: joint speed limits, and the rest conditions on the first and last segment.
    caps: Vec<f64>,
    /// Per state (index 0 unused): the largest speed both neighbouring segments may share.
    corners: Vec<f64>,
    /// Acceleration limits less the margin.
    acceleration: [f64; DOF],
    /// The limits themselves, for the final check.
    limits: Limits,
}

impl Problem {
    fn new(states: &[Joints], limits: &Limits) -> Problem {
        let velocity = limits.velocity.map(|v| v * (1.0 - MARGIN));
        let acceleration = limits.acceleration.map(|a| a * (1.0 - MARGIN));
        let segments: Vec<Segment> = states
            .windows(2)
            .map(|q| Segment {
                delta: std::array::from_fn(|j| q[1][j] - q[0][j]),
                length: robots::joint_distance(&q[0], &q[1]),
            })
            .collect();
        let mut caps: Vec<f64> = segments
            .iter()
            .map(|s| min_over_joints(|j| velocity[j] * s.length / s.delta[j].abs()))
            .collect();
        // From rest over one segment: |v0| / (dt0 / 2) = 2 w^2 |delta| / length^2 <= a.
        let rest = |s: &Segment| {
            SAFE * min_over_joints(|j| {
                (acceleration[j] * s.length * s.length / (2.0 * s.delta[j].abs())).sqrt()
            })
        };
        let last = segments.len() - 1;
        caps[0] = caps[0].min(rest(&segments[0]));
        caps[last] = caps[last].min(rest(&segments[last]));
        // Equal speeds w through state k: acceleration 2 w^2 (u_k - u_{k-1}) / (L_{k-1} + L_k),
        // u the unit directions; the discrete form of the curvature speed limit.
        let mut corners = vec![f64::INFINITY; segments.len()];
        for k in 1..segments.len() {
            let (p, n) = (&segments[k - 1], &segments[k]);
            corners[k] = SAFE
                * min_over_joints(|j| {
                    let turn = (n.delta[j] / n.length - p.delta[j] / p.length).abs();
                    (acceleration[j] * (p.length + n.length) / (2.0 * turn)).sqrt()
                });
        }
        Problem {
            segments,
            caps,
            corners,
            acceleration,
            limits: *limits,
        }
    }

    fn durations(&self, speeds: &[f64]) -> Vec<f64> {
        self.segments
            .iter()
            .zip(speeds)
            .map(|(s, w)| s.length / w)
            .collect()
    }

    /// Every limit, on the exact segment durations, with the formulas of [`Trajectory`].
    fn verify(&self, durations: &[f64]) -> Result<(), LimitViolation> {
        let v: Vec<Joints> = self
            .segments
            .iter()
            .zip(durations)
            .map(|(s, dt)| segment_velocity_of(&s.delta, *dt))
            .collect();
        first_violation(
            &v,
            &self.limits.velocity,
            CHECK_TOLERANCE,
            LimitKind::Velocity,
        )?;
        first_violation(
            &accelerations_of(&v, durations),
            &self.limits.acceleration,
            CHECK_TOLERANCE,
            LimitKind::Acceleration,
        )
    }

    /// Largest |acceleration| / limit over the joints at interior state `k`, with speed `a` on
    /// the segment before it and `b` on the one after: the formula of
    /// [`Trajectory::accelerations`].
    fn ratio(&self, k: usize, a: f64, b: f64) -> f64 {
        let (p, n) = (&self.segments[k - 1], &self.segments[k]);
        let (dp, dn) = (p.length / a, n.length / b);
        let acc = vertex_acceleration(
            &segment_velocity_of(&p.delta, dp),
            &segment_velocity_of(&n.delta, dn),
            dp,
            dn,
        );
        (0..DOF)
            .map(|j| acc[j].abs() / self.acceleration[j])
            .fold(0.0, f64::max)
    }

    fn feasible(&self, k: usize, a: f64, b: f64) -> bool {
        self.ratio(k, a, b) <= 1.0
    }

    /// Speeds within every limit, and the repair sweeps it took.
    fn solve(&self) -> (Vec<f64>, usize) {
        let n = self.segments.len();
        // Forward: each segment as fast as its caps and the speed-up from the previous allow.
        // Slowing down is left to the backward pass (the previous speed may still drop).
        let mut forward = self.caps.clone();
        for k in 1..n {
            let a = forward[k - 1];
            let m = self.caps[k].min(self.corners[k]);
            forward[k] = if m <= a || self.feasible(k, a, m) {
                m
            } else {
                largest(a, m, |b| self.feasible(k, a, b))
            };
        }
        // Backward, symmetric: braking to rest at the end.
        let mut backward = self.caps.clone();
        for k in (1..n).rev() {
            let b = backward[k];
            let m = self.caps[k - 1].min(self.corners[k]);
            backward[k - 1] = if m <= b || self.feasible(k, m, b) {
                m
            } else {
                largest(b, m, |a| self.feasible(k, a, b))
            };
        }
        let mut w: Vec<f64> = forward
            .iter()
            .zip(&backward)
            .map(|(f, b)| f.min(*b))
            .collect();
        let sweeps = self.settle(&mut w);
        (w, sweeps)
    }

    /// Lower speeds until every interior state is feasible; the sweeps that changed something.
    /// Where the two passes meet, a state can in principle still be over (feasibility along a
    /// speed change at a corner need not be monotone); none of the tested paths needs it.
    fn settle(&self, w: &mut [f64]) -> usize {
        let n = w.len();
        for sweep in 0..MAX_SWEEPS {
            let mut changed = false;
            // Alternate directions so a change propagates both ways.
            for i in 1..n {
                let k = if sweep % 2 == 0 { i } else { n - i };
                if !self.feasible(k, w[k - 1], w[k]) {
                    self.repair(k, w);
                    changed = true;
                }
            }
            if !changed {
                return sweep;
            }
        }
        MAX_SWEEPS
    }

    /// Make state `k` feasible by lowering the faster neighbouring segment as little as needed;
    /// if even equal speeds are over (above the corner cap), scale both to it (acceleration goes
    /// with the square of a common speed factor).
    fn repair(&self, k: usize, w: &mut [f64]) {
        let (a, b) = (w[k - 1], w[k]);
        let low = a.min(b);
        let equal = self.ratio(k, low, low);
        if equal <= 1.0 {
            if a > b {
                w[k - 1] = largest(b, a, |x| self.feasible(k, x, b));
            } else {
                w[k] = largest(a, b, |x| self.feasible(k, a, x));
            }
        } else {
            let scaled = low * SAFE / equal.sqrt();
            w[k - 1] = scaled;
            w[k] = scaled;
        }
    }
}

/// The largest x in [lo, hi] found feasible by bisection, given `lo` feasible and `hi` not
/// (feasibility need not be monotone: the answer is feasible, the best up to a local optimum).
fn largest(mut lo: f64, mut hi: f64, feasible: impl Fn(f64) -> bool) -> f64 {
    while hi - lo > 1e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if feasible(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Minimum of `f` over the joints (a joint that does not move gives infinity: no bound).
fn min_over_joints(f: impl Fn(usize) -> f64) -> f64 {
    (0..DOF).map(f).fold(f64::INFINITY, f64::min)
}

fn segment_velocity(a: &Joints, b: &Joints, dt: f64) -> Joints {
    std::array::from_fn(|j| (b[j] - a[j]) / dt)
}

fn segment_velocity_of(delta: &Joints, dt: f64) -> Joints {
    delta.map(|d| d / dt)
}

fn vertex_acceleration(v0: &Joints, v1: &Joints, dt0: f64, dt1: f64) -> Joints {
    let mean = (dt0 + dt1) / 2.0;
    std::array::from_fn(|j| (v1[j] - v0[j]) / mean)
}

fn lerp(a: &Joints, b: &Joints, s: f64) -> Joints {
    std::array::from_fn(|j| a[j] + (b[j] - a[j]) * s)
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// The repair sweeps, which the passes leave nothing to on every tested path, settle from
    /// arbitrary speeds below the caps.
    #[test]
    fn repair_settles_from_random_speeds() {
        let limits = Limits::new(
            [2.0, 2.0, 3.0, 3.0, 3.0, 3.0],
            [2.0, 2.0, 3.0, 3.0, 3.0, 3.0],
        )
        .unwrap();
        for seed in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let waypoints: Vec<Joints> = (0..4)
                .map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0)))
                .collect();
            let states = subdivided(&JointPath { waypoints }, 0.02);
            let problem = Problem::new(&states, &limits);
            let mut w: Vec<f64> = problem
                .caps
                .iter()
                .map(|c| c * rng.random_range(0.01..1.0))
                .collect();
            let sweeps = problem.settle(&mut w);
            assert!(
                sweeps > 0 && sweeps < MAX_SWEEPS,
                "seed {seed}: {sweeps} sweeps"
            );
            assert_eq!(
                problem.verify(&problem.durations(&w)),
                Ok(()),
                "seed {seed}"
            );
        }
    }
}
