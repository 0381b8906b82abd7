//! Follow a time-parameterized joint trajectory (the planner's output) at the robot's period.
//!
//! Each period commands joint speeds (UR `speedj`): the trajectory's own speed at the end of the
//! period plus a correction of half the position error, so the arm rides the trajectory instead
//! of chasing one servo target after another (a servo target one period ahead makes a
//! position-controlled arm brake for it every period and lag by v^2 / 2a). The trajectory must
//! leave the arm headroom ([`executable_limits`]): timed at the full acceleration limit, a
//! lag the arm cannot make up turns into an overshoot it cannot brake out of while the
//! trajectory itself brakes at the limit (measured: 0.02 rad on a UR10e's base joint).

use robots::{Command, DOF, Joints, Motion, Observation, SafetyMode};

use plan::{Limits, Trajectory};

use crate::motion::Step;

/// Share of the arm's speed and acceleration limits a trajectory to follow is timed with: the
/// rest is the follower's room to correct.
pub const HEADROOM: (f64, f64) = (0.95, 0.8);

/// `limits` with the follower's [`HEADROOM`] taken off.
pub fn executable_limits(limits: &Limits) -> Limits {
    limits.scaled(HEADROOM.0, HEADROOM.1).unwrap_or(*limits)
}

/// Largest tracking error (rad, any joint) before a trajectory is abandoned: the arm is not
/// where the collision-free plan assumes it to be.
pub const MAX_TRACKING_ERROR: f64 = 0.02;
/// Arrival tolerance at the last state (rad, every joint) and speed counted as rest (rad/s).
const ARRIVAL: f64 = 1e-3;

/// A trajectory in progress; time counts from the first observation it sees.
#[derive(Debug, Clone, PartialEq)]
pub struct FollowTrajectory {
    trajectory: Trajectory,
    started_at: Option<f64>,
    /// Stop early (and succeed) once this digital input reads high: an approach that ends
    /// where the vacuum reports the part.
    until_input: Option<u8>,
    /// Fail if this digital input reads low: a carry that needs the part present.
    requires_input: Option<u8>,
    stopping: bool,
    worst_error: f64,
    /// Time of the last observation (s).
    last_seen: Option<f64>,
}

impl FollowTrajectory {
    /// Follow `trajectory` from its first state (the arm should be there, at rest).
    pub fn new(trajectory: Trajectory) -> FollowTrajectory {
        FollowTrajectory {
            trajectory,
            started_at: None,
            until_input: None,
            requires_input: None,
            stopping: false,
            worst_error: 0.0,
            last_seen: None,
        }
    }

    /// End the move, at rest, as soon as digital input `k` reads high.
    pub fn until_input(mut self, k: u8) -> FollowTrajectory {
        self.until_input = Some(k);
        self
    }

    /// Fail the move when digital input `k` reads low (a held part lost).
    pub fn requiring_input(mut self, k: u8) -> FollowTrajectory {
        self.requires_input = Some(k);
        self
    }

    /// The largest tracking error seen so far (rad, any joint).
    pub fn worst_error(&self) -> f64 {
        self.worst_error
    }

    /// The command for this period, `Done` once the last state is reached at rest, or `Failed`
    /// on a safety stop, a tracking error beyond [`MAX_TRACKING_ERROR`] or a lost input.
    pub fn update(&mut self, obs: &Observation, outputs: u8, period: f64) -> Step {
        if obs.safety_mode != SafetyMode::Normal {
            return Step::Failed(format!(
                "safety mode {:?} while following a trajectory",
                obs.safety_mode
            ));
        }
        if let Some(k) = self.requires_input
            && !obs.input(k)
        {
            return Step::Failed(format!("digital input {k} fell during the move"));
        }
        let rest = obs.qd.iter().all(|v| v.abs() < ARRIVAL);
        if let Some(k) = self.until_input
            && obs.input(k)
        {
            self.stopping = true;
        }
        if self.stopping {
            return if rest {
                Step::Done
            } else {
                Step::Command(Command::stop(outputs))
            };
        }
        // Periods skipped with the arm at rest: a real-time link held it still while the
        // controller thought (the episode runner does so on RTDE), so the trajectory waits too.
        if let (Some(last), Some(t0)) = (self.last_seen, self.started_at.as_mut()) {
            let gap = obs.time() - last;
            if gap > 1.5 * period && rest {
                *t0 += gap - period;
            }
        }
        self.last_seen = Some(obs.time());
        let t0 = *self.started_at.get_or_insert(obs.time());
        let t = obs.time() - t0;
        let reference = self.trajectory.sample(t);
        let error = max_abs_diff(&reference, &obs.q);
        self.worst_error = self.worst_error.max(error);
        if error > MAX_TRACKING_ERROR {
            return Step::Failed(format!(
                "tracking error {:.4} rad at {t:.3} s into a {:.3} s trajectory",
                error,
                self.trajectory.duration()
            ));
        }
        let duration = self.trajectory.duration();
        if t >= duration {
            let last = self.trajectory.sample(duration);
            if max_abs_diff(&last, &obs.q) < ARRIVAL && rest {
                return Step::Done;
            }
            // Settle the last fraction of a milliradian on the position itself.
            return Step::Command(Command::servo(last, outputs));
        }
        let next = self.trajectory.sample(t + period);
        let qd: Joints = std::array::from_fn(|i| {
            let feedforward = (next[i] - reference[i]) / period;
            feedforward + 0.5 * (reference[i] - obs.q[i]) / period
        });
        Step::Command(Command {
            motion: Motion::Speed { qd },
            digital_outputs: outputs,
        })
    }
}

fn max_abs_diff(a: &Joints, b: &Joints) -> f64 {
    (0..DOF).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}
