//! A `Robot` without physics: joints track the command perfectly within speed and acceleration
//! limits. For testing controllers and planners before (or instead of) the twin.

use world::RobotModelId;

use crate::chain::{DOF, Joints};
use crate::error::RobotError;
use crate::model::RobotModel;
use crate::robot::{Command, Motion, Observation, Robot, RobotMode, RobotSpec, SafetyMode, Wrench};

/// The kinematic backend.
#[derive(Debug, Clone)]
pub struct KinematicRobot {
    model: RobotModel,
    spec: RobotSpec,
    q: Joints,
    qd: Joints,
    time_ns: u64,
    digital_outputs: u8,
}

/// Control period of a model (s): RTDE runs at 500 Hz on e-Series and is used for every model
/// but the CB3 UR10 (125 Hz).
pub fn control_period(id: RobotModelId) -> f64 {
    match id {
        RobotModelId::Ur10 => 0.008,
        _ => 0.002,
    }
}

/// The `RobotSpec` of a model.
pub fn robot_spec(model: &RobotModel) -> RobotSpec {
    RobotSpec {
        model: model.id,
        joint_names: std::array::from_fn(|i| model.chain.joints[i].name.clone()),
        limits: model.chain.limits(),
        acceleration: model.acceleration,
        period: control_period(model.id),
    }
}

impl KinematicRobot {
    /// A robot of `model` at rest at `q0` (clamped into the limits).
    pub fn new(model: RobotModel, q0: Joints) -> KinematicRobot {
        let spec = robot_spec(&model);
        let q = std::array::from_fn(|i| q0[i].clamp(spec.limits[i].lower, spec.limits[i].upper));
        KinematicRobot {
            model,
            spec,
            q,
            qd: [0.0; DOF],
            time_ns: 0,
            digital_outputs: 0,
        }
    }

    /// The model it moves.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }
}

/// Speed for the next period that moves towards `error` (rad) without overshoot: limited by the
/// speed limit, by the distance left, by the braking distance, and by the acceleration from the
/// current speed.
fn servo_speed(error: f64, current: f64, v_max: f64, a_max: f64, dt: f64) -> f64 {
    // Largest speed v with v dt + v^2 / (2 a) <= |error|: after this period the arm can still
    // brake to rest before the target (discrete braking covers less than v^2 / 2a).
    let braking = a_max * (-dt + (dt * dt + 2.0 * error.abs() / a_max).sqrt());
    let wanted = error.signum() * (error.abs() / dt).min(v_max).min(braking);
    wanted.clamp(current - a_max * dt, current + a_max * dt)
}

impl Robot for KinematicRobot {
    fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    fn observe(&self) -> Observation {
        Observation {
            time_ns: self.time_ns,
            q: self.q,
            qd: self.qd,
            base_from_flange: self.model.flange_pose(&self.q),
            wrench: Wrench::default(),
            // No vacuum physics: DI stay low.
            digital_inputs: 0,
            digital_outputs: self.digital_outputs,
            robot_mode: RobotMode::Running,
            safety_mode: SafetyMode::Normal,
        }
    }

    fn step(&mut self, command: &Command) -> Result<Observation, RobotError> {
        if !command.is_finite() {
            return Err(RobotError::InvalidCommand(format!(
                "non-finite number in {command:?}"
            )));
        }
        let dt = self.spec.period;
        for i in 0..DOF {
            let l = self.spec.limits[i];
            let a = self.spec.acceleration[i];
            let v = match command.motion {
                Motion::Servo { q } => {
                    let target = q[i].clamp(l.lower, l.upper);
                    servo_speed(target - self.q[i], self.qd[i], l.velocity, a, dt)
                }
                Motion::Speed { qd } => {
                    let wanted = qd[i].clamp(-l.velocity, l.velocity);
                    wanted.clamp(self.qd[i] - a * dt, self.qd[i] + a * dt)
                }
                Motion::Stop => 0.0_f64.clamp(self.qd[i] - a * dt, self.qd[i] + a * dt),
            };
            let next = self.q[i] + v * dt;
            // A speed command can run into a limit: stop there, as the controller would.
            if next < l.lower || next > l.upper {
                self.q[i] = next.clamp(l.lower, l.upper);
                self.qd[i] = 0.0;
            } else {
                self.q[i] = next;
                self.qd[i] = v;
            }
        }
        self.digital_outputs = command.digital_outputs;
        self.time_ns += self.spec.period_ns();
        Ok(self.observe())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_speed_brakes_before_the_target() {
        let (v_max, a_max, dt) = (2.0, 2.0, 0.002);
        let mut q = 0.0;
        let mut v = 0.0;
        for _ in 0..5000 {
            v = servo_speed(1.0 - q, v, v_max, a_max, dt);
            q += v * dt;
            assert!(q <= 1.0 + 1e-12, "overshoot: {q}");
            assert!(v.abs() <= v_max + 1e-12);
        }
        assert!((q - 1.0).abs() < 1e-9 && v.abs() < 1e-6);
    }
}
