//! A `Robot` without physics: joints track the command perfectly within speed and acceleration
//! limits. For testing controllers and planners before (or instead of) the twin.

use world::RobotModelId;

use crate::chain::{DOF, Joints};

use crate::actuator::actuate;
use crate::error::RobotError;
use crate::model::RobotModel;
use crate::robot::{Command, Observation, Robot, RobotMode, RobotSpec, SafetyMode, Wrench};

/// The kinematic backend.
#[derive(Debug, Clone)]
pub struct KinematicRobot {
    model: RobotModel,
    spec: RobotSpec,
    q: Joints,
    qd: Joints,
    time_ns: u64,
    digital_outputs: u8,
    safety: SafetyMode,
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
            safety: SafetyMode::Normal,
        }
    }

    /// Put the arm into protective stop (a program's request: the kinematic arm touches
    /// nothing): it brakes at its limits and holds until unlocked.
    pub fn trigger_protective_stop(&mut self) {
        self.safety = SafetyMode::ProtectiveStop;
    }

    /// Clear a protective stop.
    pub fn unlock_protective_stop(&mut self) {
        self.safety = SafetyMode::Normal;
    }

    /// The model it moves.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }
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
            safety_mode: self.safety,
        }
    }

    fn step(&mut self, command: &Command) -> Result<Observation, RobotError> {
        if !command.is_finite() {
            return Err(RobotError::InvalidCommand(format!(
                "non-finite number in {command:?}"
            )));
        }
        if let crate::robot::Motion::Force(_) = command.motion {
            return Err(RobotError::InvalidCommand(
                "force mode needs a force-torque sensor, which the kinematic backend does not model; run it on the twin or a UR".into(),
            ));
        }
        let motion = if self.safety == SafetyMode::ProtectiveStop {
            crate::robot::Motion::Stop
        } else {
            command.motion
        };
        (self.q, self.qd) = actuate(&self.spec, &self.q, &self.qd, &motion);
        self.digital_outputs = command.digital_outputs;
        self.time_ns += self.spec.period_ns();
        Ok(self.observe())
    }

    fn zero_ft_sensor(&mut self) -> Result<(), RobotError> {
        // No sensor model: the wrench is always zero.
        Ok(())
    }
}
