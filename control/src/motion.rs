//! Motion primitives that produce one `Command` per control period: a joint move (servo to a
//! target until the arm is there and at rest) and a straight Cartesian move of the flange at a
//! constant speed (IK each period, nearest solution).

use nalgebra::{Isometry3, Vector3};

use robots::{Command, DOF, IkOptions, Joints, Observation, RobotModel, Wrench};

/// What a routine wants this period.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Send this command.
    Command(Command),
    /// Zero the force-torque sensor now, then ask again.
    ZeroFtSensor,
    /// Drive the mobile base to `world_from_mobile_base` with the arm held still, then ask
    /// again (a separate device from the arm: the episode runner drives it).
    DriveBase(Isometry3<f64>),
    /// Take a depth frame now, with the arm at rest, and hand it to the routine, then ask
    /// again (the camera is a separate device from the arm: the episode runner captures).
    Capture,
    /// Finished.
    Done,
    /// Cannot go on.
    Failed(String),
}

/// Servo to a joint target; done when within `tolerance` (rad) and at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMove {
    /// Target (rad).
    pub target: Joints,
    /// Arrival tolerance (rad).
    pub tolerance: f64,
}

impl JointMove {
    /// A move to `target` with a 1 mrad tolerance.
    pub fn to(target: Joints) -> JointMove {
        JointMove {
            target,
            tolerance: 1e-3,
        }
    }

    /// The command for this period, or `Done`.
    pub fn update(&self, obs: &Observation, outputs: u8) -> Step {
        let err = (0..DOF)
            .map(|i| (obs.q[i] - self.target[i]).abs())
            .fold(0.0, f64::max);
        let speed = obs.qd.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if err < self.tolerance && speed < 1e-3 {
            Step::Done
        } else {
            Step::Command(Command::servo(self.target, outputs))
        }
    }
}

/// A straight line of the flange from `start` to `end` (base frame) at `speed` (m/s), the
/// orientation interpolated along; each period's target is solved by IK nearest the current q.
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianMove {
    start: Isometry3<f64>,
    end: Isometry3<f64>,
    duration: f64,
    timing: Timing,
    started_at: Option<f64>,
}

/// Angular speed (rad/s) and acceleration (rad/s^2) of the orientation change of a
/// [`CartesianMove::trapezoid`]: ur_rtde's `moveJ` defaults (1.05 rad/s, 1.4 rad/s^2), as the
/// turns of a held box about the vertical are made mostly by the last wrist joint.
pub const TURN_SPEED: f64 = 1.05;
/// See [`TURN_SPEED`].
pub const TURN_ACCELERATION: f64 = 1.4;

/// Time (s) and ramp time (s) of a rest-to-rest trapezoid over `distance` at `speed` and
/// `acceleration` (a triangle when `distance` is too short to reach `speed`).
fn trapezoid_time(distance: f64, speed: f64, acceleration: f64) -> (f64, f64) {
    let (v, a) = (speed.max(1e-6), acceleration.max(1e-6));
    if distance >= v * v / a {
        (distance / v + v / a, v / a)
    } else {
        let ramp = (distance / a).sqrt();
        (2.0 * ramp, ramp)
    }
}

/// How a [`CartesianMove`] runs along its line.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Timing {
    /// Constant speed from the first period (a step in speed at each end).
    Constant,
    /// Smoothstep (3s^2 - 2s^3), rest to rest.
    Eased,
    /// Rest to rest: constant acceleration for `ramp` seconds, constant speed, and the mirror.
    Trapezoid { ramp: f64 },
}

impl CartesianMove {
    /// A move of the flange from `start` to `end` at `speed` m/s (at least 0.5 s for the
    /// rotation part when the line is short).
    pub fn new(start: Isometry3<f64>, end: Isometry3<f64>, speed: f64) -> CartesianMove {
        let length = (end.translation.vector - start.translation.vector).norm();
        let angle = start.rotation.angle_to(&end.rotation);
        let duration = (length / speed.max(1e-6)).max(angle / 0.5);
        CartesianMove {
            start,
            end,
            duration,
            timing: Timing::Constant,
            started_at: None,
        }
    }

    /// A move from `start` to `end` that starts and ends at rest with a trapezoidal speed
    /// profile, as a UR `movel` runs: up to `speed` (m/s) at `acceleration` (m/s^2) and down
    /// again (a triangle when the line is too short to reach `speed`). The orientation change
    /// gets its own trapezoid at [`TURN_SPEED`] and [`TURN_ACCELERATION`]; the longer of the
    /// two sets the time, the profile stretched to it.
    pub fn trapezoid(
        start: Isometry3<f64>,
        end: Isometry3<f64>,
        speed: f64,
        acceleration: f64,
    ) -> CartesianMove {
        let length = (end.translation.vector - start.translation.vector).norm();
        let angle = start.rotation.angle_to(&end.rotation);
        let (travel, ramp) = trapezoid_time(length, speed, acceleration);
        let (turn, turn_ramp) = trapezoid_time(angle, TURN_SPEED, TURN_ACCELERATION);
        // The slower of the two sets the time and the shape; the other follows along.
        let (duration, ramp) = if turn > travel {
            (turn, turn_ramp)
        } else {
            (travel, ramp)
        };
        CartesianMove {
            start,
            end,
            duration,
            timing: Timing::Trapezoid { ramp },
            started_at: None,
        }
    }

    /// How long the move takes (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// A move from `start` to `end` that starts and ends at rest, timed by a smoothstep
    /// (3s^2 - 2s^3) with a peak speed of `peak_speed` m/s: no step in speed, so a held load
    /// is not jerked (a guarded move that reads the force-torque sensor needs that).
    pub fn eased(start: Isometry3<f64>, end: Isometry3<f64>, peak_speed: f64) -> CartesianMove {
        // The smoothstep's peak speed is 1.5 times its mean.
        let mut mv = CartesianMove::new(start, end, peak_speed / 1.5);
        mv.timing = Timing::Eased;
        mv
    }

    /// Where the line is at time `t` after its start.
    pub fn pose_at(&self, t: f64) -> Isometry3<f64> {
        let s = if self.duration > 0.0 {
            (t / self.duration).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let s = match self.timing {
            Timing::Constant => s,
            Timing::Eased => s * s * (3.0 - 2.0 * s),
            Timing::Trapezoid { ramp } => {
                let (big_t, ta) = (self.duration, ramp.min(self.duration / 2.0));
                if ta <= 0.0 {
                    s
                } else {
                    // Normalised peak speed: the profile covers 1 in `big_t`.
                    let vn = 1.0 / (big_t - ta);
                    let t = s * big_t;
                    if t < ta {
                        0.5 * vn * t * t / ta
                    } else if t <= big_t - ta {
                        vn * (t - ta / 2.0)
                    } else {
                        1.0 - 0.5 * vn * (big_t - t).powi(2) / ta
                    }
                }
            }
        };
        self.start.lerp_slerp(&self.end, s.clamp(0.0, 1.0))
    }

    /// The unit direction of travel (base frame).
    pub fn direction(&self) -> Vector3<f64> {
        let d = self.end.translation.vector - self.start.translation.vector;
        d.try_normalize(1e-12).unwrap_or_else(Vector3::zeros)
    }

    /// The command for this period, or `Done` once the end pose is commanded and reached.
    pub fn update(&mut self, model: &RobotModel, obs: &Observation, outputs: u8) -> Step {
        let t0 = *self.started_at.get_or_insert(obs.time());
        // Lead by one period: the servo target is where the flange should be at the end of it.
        let t = obs.time() - t0 + 0.002;
        let target = self.pose_at(t);
        let Some(q) = model.ik_near(&target, &obs.q, &IkOptions::default()) else {
            return Step::Failed(format!(
                "no IK solution on the line at {:.3} m from its start",
                (target.translation.vector - self.start.translation.vector).norm()
            ));
        };
        if t >= self.duration
            && (obs.base_from_flange.translation.vector - self.end.translation.vector).norm() < 2e-4
            && obs.qd.iter().all(|v| v.abs() < 1e-3)
        {
            return Step::Done;
        }
        Step::Command(Command::servo(q, outputs))
    }
}

/// Of the IK solutions for `base_from_flange` that `keep` accepts, each wrapped nearest `seed`,
/// the one with the highest elbow (the upper arm stays clear of what lies below the target);
/// `None` if there is none.
pub fn ik_highest_elbow(
    model: &RobotModel,
    base_from_flange: &Isometry3<f64>,
    seed: &Joints,
    keep: impl Fn(&Joints) -> bool,
) -> Option<Joints> {
    let limits = model.chain.limits();
    let elbow_z = |q: &Joints| model.chain.frames(q).base_from_frame[3].translation.z;
    model
        .ik_all(base_from_flange, &IkOptions::default())
        .iter()
        .filter_map(|q| robots::ik::nearest_equivalent(q, seed, &limits))
        .filter(|q| keep(q))
        .max_by(|a, b| elbow_z(a).total_cmp(&elbow_z(b)))
}

/// A moving average over the last `n` torque readings, the contact detector's filter
/// (physics-model.md §2.3: filter in the controller, not in the sensor).
pub fn lowpass_torque(history: &[Wrench], n: usize) -> Vector3<f64> {
    let k = history.len().min(n).max(1);
    history
        .iter()
        .rev()
        .take(k)
        .map(|w| w.torque)
        .sum::<Vector3<f64>>()
        / k as f64
}

/// The name of an enum variant from its `Debug` form (`Approach(..)` -> `Approach`), for the
/// phase logs of the routines.
pub(crate) fn variant_name(value: &impl std::fmt::Debug) -> String {
    let text = format!("{value:?}");
    text.split(['(', ' ', '{']).next().unwrap_or("").to_string()
}

/// A controller the episode runner can tick.
pub trait Routine {
    /// The step for this period.
    fn update(&mut self, obs: &Observation) -> Step;
    /// A short name for reports.
    fn name(&self) -> &'static str;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trapezoid_keeps_to_its_speed_and_acceleration_and_ends_at_rest() {
        let start = Isometry3::translation(0.4, 0.1, 0.5);
        for (length, long) in [(0.3, true), (0.02, false)] {
            let end = Isometry3::translation(0.4 + length, 0.1, 0.5);
            let mv = CartesianMove::trapezoid(start, end, 0.25, 1.2);
            // 0.3 m reaches 0.25 m/s (length / v + v / a); 20 mm is a triangle.
            let expected = if long {
                length / 0.25 + 0.25 / 1.2
            } else {
                2.0 * (length / 1.2f64).sqrt()
            };
            assert!(
                (mv.duration() - expected).abs() < 1e-12,
                "{}",
                mv.duration()
            );
            let dt = 1e-3;
            let x = |t: f64| mv.pose_at(t).translation.x;
            let n = (mv.duration() / dt).ceil() as usize;
            let mut v_max: f64 = 0.0;
            for i in 0..n {
                let t = i as f64 * dt;
                let v = (x(t + dt) - x(t)) / dt;
                let v_next = (x(t + 2.0 * dt) - x(t + dt)) / dt;
                assert!(v >= -1e-12, "backwards at {t}");
                assert!(((v_next - v) / dt).abs() < 1.2 + 1e-3, "accel at {t}");
                v_max = v_max.max(v);
            }
            assert!(v_max <= 0.25 + 1e-9, "{v_max}");
            assert!((x(0.0) - 0.4).abs() < 1e-15);
            assert!((x(mv.duration()) - (0.4 + length)).abs() < 1e-12);
            // At rest at both ends.
            assert!((x(dt) - x(0.0)) / dt < 1.2 * dt + 1e-9);
        }
    }
}
