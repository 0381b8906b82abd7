//! The controller-wide state of the virtual UR: input and output registers, digital I/O, power
//! and program state, and the RTDE output fields computed from the robot's observation.
//!
//! Program state and registers are controller-wide and outlive client connections, as on a UR;
//! input-name ownership is per connection (see `server`).

use nalgebra::{Isometry3, Vector3};
use rtde::Value;

use robots::dynamics::{Loads, Payload, inverse_dynamics, linear_momentum};
use robots::{Command, DOF, Joints, Motion, Observation, RobotMode, RobotModel, RobotSpec};

use super::drives::{DriveParams, Drives};
use super::programs::Program;

/// How long a UR makes the operator wait after a protective stop before it can be unlocked (s).
pub const PROTECTIVE_STOP_WAIT: f64 = 5.0;

/// `runtime_state` codes.
pub mod runtime {
    /// Stopping.
    pub const STOPPING: u32 = 0;
    /// Stopped.
    pub const STOPPED: u32 = 1;
    /// Playing.
    pub const PLAYING: u32 = 2;
}

/// The client inputs (what input recipes write).
#[derive(Debug, Clone)]
pub struct Inputs {
    /// `input_int_register_N`.
    pub int: [i32; 48],
    /// `input_double_register_N`.
    pub double: [f64; 48],
    /// `input_bit_register_N` for N in 0..128 (0..63 through the packed words).
    pub bits: [bool; 128],
    /// Standard digital outputs DO0-7.
    pub standard_do: u8,
    /// Configurable digital outputs.
    pub configurable_do: u8,
    /// Tool digital outputs.
    pub tool_do: u8,
    /// Speed slider (0..1).
    pub speed_slider: f64,
    /// Analog outputs (ratio 0..1).
    pub analog_out: [f64; 2],
    /// Analog output type bits (1 voltage, 0 current).
    pub analog_type: u8,
    /// `external_force_torque`.
    pub external_ft: [f64; 6],
}

impl Default for Inputs {
    fn default() -> Inputs {
        Inputs {
            int: [0; 48],
            double: [0.0; 48],
            bits: [false; 128],
            standard_do: 0,
            configurable_do: 0,
            tool_do: 0,
            speed_slider: 1.0,
            analog_out: [0.0; 2],
            analog_type: 0,
            external_ft: [0.0; 6],
        }
    }
}

/// An armed `rtde_set_watchdog`: stop the program if `name` is not written for `timeout_cycles`.
#[derive(Debug, Clone)]
pub struct Watchdog {
    /// The watched input.
    pub name: String,
    /// Cycles allowed without an update.
    pub timeout_cycles: u64,
    /// The cycle of the last update.
    pub last_update: u64,
}

/// The controller's joint set-point for one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Target {
    /// Positions (rad).
    pub q: Joints,
    /// Speeds (rad/s).
    pub qd: Joints,
    /// Accelerations (rad/s^2).
    pub qdd: Joints,
}

/// Everything the virtual controller knows, shared by its threads behind one mutex.
#[derive(Debug)]
pub struct Controller {
    /// Static facts of the arm.
    pub spec: RobotSpec,
    /// Its kinematics (FK for pose outputs and script functions).
    pub model: RobotModel,
    /// Control cycles run.
    pub cycle: u64,
    /// Seconds added to the robot's time in `timestamp` (a controller that has been up a while).
    pub boot_offset: f64,
    /// Client inputs.
    pub inputs: Inputs,
    /// `output_int_register_N` (written by the program).
    pub out_int: [i32; 48],
    /// `output_double_register_N`.
    pub out_double: [f64; 48],
    /// The running program, if any.
    pub program: Option<Program>,
    /// The name of the program while its cycle runs (it is out of `program` meanwhile), so a
    /// program that stops itself (cmd 255, an unsupported command) is still logged by name.
    pub cycling: Option<&'static str>,
    /// `runtime_state`.
    pub runtime_state: u32,
    /// Power state (`robot_mode`): RUNNING once powered on and brakes released.
    pub robot_mode: RobotMode,
    /// The latest observation of the arm.
    pub obs: Observation,
    /// The previous one (finite differences).
    pub prev: Observation,
    /// The joint set-point of the running cycle: where the joint servos are taking the arm
    /// (`target_q`, `target_qd`, `target_qdd`), one period ahead of `actual_q`.
    pub target: Target,
    /// Gravity in the robot's base frame (m/s^2): the mounting the backend reports.
    pub gravity: Vector3<f64>,
    /// The joint drives' electrical and thermal state.
    pub drives: Drives,
    /// The TCP's velocity over the last period and the one before (base frame), for the tool
    /// accelerometer.
    pub tcp_velocity: [Vector3<f64>; 2],
    /// `output_bit_register_N` (written by the program), N in 0..128.
    pub out_bits: [bool; 128],
    /// When (robot time, s) the arm last went into protective stop, while it is in one.
    pub protective_since: Option<f64>,
    /// The watchdog, while armed.
    pub watchdog: Option<Watchdog>,
    /// `tcp_offset` set by the program (flange -> TCP).
    pub flange_from_tcp: Isometry3<f64>,
    /// Payload mass (kg) and centre of gravity (m) set by the program.
    pub payload: (f64, [f64; 3]),
    /// Payload inertia set by the program (`[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`, kg m^2, about the
    /// centre of gravity); zero for a point mass (`set_payload(m, cog)`).
    pub payload_inertia: [f64; 6],
    /// Wall time of the last robot step (s), for `actual_execution_time`.
    pub execution_time: f64,
    /// The program text last loaded (script port or dashboard `load`).
    pub loaded_program: Option<String>,
    /// Requests for the robot thread: zero the F/T sensor, clear a protective stop.
    pub pending_zero_ft: bool,
    /// See `pending_zero_ft`.
    pub pending_unlock: bool,
    /// The program asked for a protective stop (`triggerProtectiveStop`).
    pub pending_protective_stop: bool,
    /// A mobile base goal from the dashboard (`palletwin base goto`), for the robot thread.
    pub pending_base_goal: Option<Isometry3<f64>>,
    /// The mobile base after the last cycle: `world_from_mobile_base` and whether it moves;
    /// None where the served cell has none.
    pub base: Option<(Isometry3<f64>, bool)>,
    /// Why the robot thread refused the last base goal.
    pub base_refused: Option<String>,
    /// Messages for the log (program starts and stops, faults), drained by the server.
    pub log: Vec<String>,
}

impl Controller {
    /// A powered controller with brakes released and no program, for an arm in state `obs`.
    pub fn new(spec: RobotSpec, model: RobotModel, obs: Observation) -> Controller {
        let drives = Drives::new(DriveParams::for_model(&model));
        Controller {
            spec,
            model,
            cycle: 0,
            boot_offset: 100.0,
            inputs: Inputs::default(),
            out_int: [0; 48],
            out_double: [0.0; 48],
            program: None,
            cycling: None,
            runtime_state: runtime::STOPPED,
            robot_mode: RobotMode::Running,
            prev: obs.clone(),
            target: Target {
                q: obs.q,
                qd: obs.qd,
                qdd: [0.0; DOF],
            },
            obs,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            drives,
            tcp_velocity: [Vector3::zeros(); 2],
            out_bits: [false; 128],
            protective_since: None,
            watchdog: None,
            flange_from_tcp: Isometry3::identity(),
            payload: (0.0, [0.0; 3]),
            payload_inertia: [0.0; 6],
            execution_time: 0.0,
            loaded_program: None,
            pending_zero_ft: false,
            pending_unlock: false,
            pending_protective_stop: false,
            pending_base_goal: None,
            base: None,
            base_refused: None,
            log: Vec::new(),
        }
    }

    /// Seconds per control cycle.
    pub fn period(&self) -> f64 {
        self.spec.period
    }

    /// Start `program` (a recognised script arrived). Refused unless the arm is RUNNING.
    pub fn start_program(&mut self, program: Program) -> Result<(), String> {
        if self.robot_mode != RobotMode::Running {
            let why = format!(
                "program `{}` not started: robot mode is {:?}, not RUNNING (power on and \
                 release the brakes from the dashboard)",
                program.name(),
                self.robot_mode
            );
            self.log.push(why.clone());
            return Err(why);
        }
        self.stop_program("replaced by a new program");
        self.log
            .push(format!("program `{}` started", program.name()));
        self.runtime_state = runtime::PLAYING;
        let mut program = program;
        program.on_start(self);
        self.program = Some(program);
        Ok(())
    }

    /// Stop the running program (cmd 255, watchdog, dashboard `stop`, power off): the arm
    /// decelerates, watchdogs are removed.
    pub fn stop_program(&mut self, why: &str) {
        let running = self.program.take().map(|p| p.name()).or(self.cycling);
        if let Some(name) = running
            && self.runtime_state == runtime::PLAYING
        {
            self.log.push(format!("program `{name}` stopped: {why}"));
        }
        self.runtime_state = runtime::STOPPED;
        self.watchdog = None;
    }

    /// Note that an input package wrote `names` (kicks a watchdog on one of them).
    pub fn inputs_written<'a>(&mut self, mut names: impl Iterator<Item = &'a String>) {
        if let Some(w) = &mut self.watchdog
            && names.any(|n| *n == w.name)
        {
            w.last_update = self.cycle;
        }
    }

    /// Apply one input data package's decoded fields.
    pub fn apply_inputs(&mut self, names: &[String], values: &[Value]) {
        let get = |wanted: &str| {
            names
                .iter()
                .position(|n| n == wanted)
                .and_then(|i| values[i].as_i64())
        };
        let masked = |old: u8, mask: Option<i64>, value: Option<i64>| match (mask, value) {
            (Some(m), Some(v)) => (old & !(m as u8)) | (v as u8 & m as u8),
            _ => old,
        };
        let i = &mut self.inputs;
        i.standard_do = masked(
            i.standard_do,
            get("standard_digital_output_mask"),
            get("standard_digital_output"),
        );
        i.configurable_do = masked(
            i.configurable_do,
            get("configurable_digital_output_mask"),
            get("configurable_digital_output"),
        );
        i.tool_do = masked(
            i.tool_do,
            get("tool_digital_output_mask"),
            get("tool_digital_output"),
        ) & 0b11;
        let analog_mask = get("standard_analog_output_mask").unwrap_or(0) as u8;
        let analog_type = get("standard_analog_output_type").unwrap_or(0) as u8;
        i.analog_type = (i.analog_type & !analog_mask) | (analog_type & analog_mask);
        for (n, v) in names.iter().zip(values) {
            if let Some((prefix, _, k)) = rtde::register(n) {
                let k = k as usize;
                match (prefix, v) {
                    ("input_int_register_", Value::I32(x)) => i.int[k] = *x,
                    ("input_double_register_", Value::F64(x)) => i.double[k] = *x,
                    ("input_bit_register_", Value::Bool(x)) => i.bits[k] = *x,
                    _ => {}
                }
                continue;
            }
            match (n.as_str(), v) {
                // A NaN or infinite value is refused as a UR refuses it: the old value stays.
                (n, Value::F64(x)) if !x.is_finite() => {
                    self.log
                        .push(format!("RTDE input {n} = {x} refused: not a finite number"));
                }
                ("speed_slider_fraction", Value::F64(x)) if get("speed_slider_mask") == Some(1) => {
                    i.speed_slider = x.clamp(0.0, 1.0);
                }
                ("standard_analog_output_0", Value::F64(x)) if analog_mask & 1 != 0 => {
                    i.analog_out[0] = x.clamp(0.0, 1.0);
                }
                ("standard_analog_output_1", Value::F64(x)) if analog_mask & 2 != 0 => {
                    i.analog_out[1] = x.clamp(0.0, 1.0);
                }
                ("input_bit_registers0_to_31", Value::U32(w)) => {
                    (0..32).for_each(|b| i.bits[b] = w & (1 << b) != 0);
                }
                ("input_bit_registers32_to_63", Value::U32(w)) => {
                    (0..32).for_each(|b| i.bits[32 + b] = w & (1 << b) != 0);
                }
                ("external_force_torque", Value::Vector6(x)) if x.iter().all(|v| v.is_finite()) => {
                    i.external_ft = *x
                }
                ("external_force_torque", Value::Vector6(_)) => {
                    self.log
                        .push("RTDE input external_force_torque refused: not finite".into());
                }
                _ => {}
            }
        }
        self.inputs_written(names.iter());
    }

    /// The command for the next cycle: the program's motion (or a stop), the digital outputs.
    /// Runs the watchdog and the program's per-cycle logic first.
    pub fn plan_cycle(&mut self) -> Command {
        if let Some(w) = &self.watchdog
            && self.cycle.saturating_sub(w.last_update) > w.timeout_cycles
        {
            let why = format!(
                "watchdog: no update of {} for {:.0} ms",
                w.name,
                w.timeout_cycles as f64 * self.period() * 1e3
            );
            self.stop_program(&why);
        }
        let motion = match self.program.take() {
            Some(mut p) => {
                self.cycling = Some(p.name());
                let m = p.cycle(self);
                self.cycling = None;
                // The program may have stopped itself (cmd 255, an unsupported command).
                if self.runtime_state == runtime::PLAYING {
                    self.program = Some(p);
                }
                m
            }
            None => Motion::Stop,
        };
        let motion = if self.robot_mode == RobotMode::Running {
            motion
        } else {
            Motion::Stop
        };
        let motion = if finite(&motion) {
            motion
        } else {
            // URScript raises a runtime error on a NaN or infinite argument: the program stops
            // and nothing non-finite reaches the joints.
            self.stop_program("non-finite joint target or speed");
            Motion::Stop
        };
        let (q, qd) = robots::actuator::actuate(&self.spec, &self.obs.q, &self.obs.qd, &motion);
        let dt = self.period();
        self.target = Target {
            q,
            qd,
            qdd: std::array::from_fn(|i| (qd[i] - self.target.qd[i]) / dt),
        };
        Command {
            motion,
            digital_outputs: self.inputs.standard_do,
        }
    }

    /// The trajectory time scaling the programs apply to the motions they time (moveJ's
    /// trajectory clock, speedJ's speeds and ramps): the speed slider. Safety-reduced mode is
    /// not modelled, so nothing else scales them. Streamed servoJ set-points are followed as
    /// they come: their client times them (ur_robot_driver reads `speed_scaling` to slow its
    /// own stream); a UR's own scaling of a servo stream is not modelled.
    pub fn speed_scaling(&self) -> f64 {
        self.inputs.speed_slider
    }

    /// Record the observation at the end of a cycle.
    pub fn finish_cycle(&mut self, obs: Observation, execution_time: f64) {
        self.prev = std::mem::replace(&mut self.obs, obs);
        self.execution_time = execution_time;
        self.cycle += 1;
        // A protective stop stops the program, as on a UR; the dashboard unlocks it.
        if self.obs.safety_mode == robots::SafetyMode::ProtectiveStop {
            if self.protective_since.is_none() {
                self.protective_since = Some(self.obs.time());
                self.stop_program("protective stop");
            }
        } else {
            self.protective_since = None;
        }
        let dt = self.period();
        let now = self.base_from_tcp();
        let before = self.prev.base_from_flange * self.flange_from_tcp;
        self.tcp_velocity = [
            (now.translation.vector - before.translation.vector) / dt,
            self.tcp_velocity[0],
        ];
        let powered = matches!(
            self.robot_mode,
            RobotMode::PowerOn | RobotMode::Idle | RobotMode::Running
        );
        let tau = self.actual_torques();
        let qd = self.obs.qd;
        self.drives.step(&tau, &qd, powered, dt);
    }

    /// The program's payload as the dynamics take it.
    fn payload_model(&self) -> Payload {
        Payload {
            mass: self.payload.0,
            flange_from_cog: Vector3::from(self.payload.1),
        }
    }

    /// Joint torques the set-point needs by the controller's model (`target_moment`): links,
    /// the program's payload, gravity; no contact forces (the model does not know them).
    pub fn target_torques(&self) -> Joints {
        let t = &self.target;
        let loads = Loads {
            payload: self.payload_model(),
            flange_force: Vector3::zeros(),
            flange_moment: Vector3::zeros(),
            gravity: self.gravity,
        };
        inverse_dynamics(&self.model.chain, &t.q, &t.qd, &t.qdd, &loads)
    }

    /// Joint torques of the arm's actual motion: the links and the program's payload as in
    /// [`Controller::target_torques`], plus the wrench the F/T sensor measures beyond that
    /// payload (what the tool holds or pushes against), at the measured accelerations.
    pub fn actual_torques(&self) -> Joints {
        let o = &self.obs;
        let dt = self.period();
        let qdd: Joints = std::array::from_fn(|i| (o.qd[i] - self.prev.qd[i]) / dt);
        let loads = Loads {
            payload: self.payload_model(),
            flange_force: -o.wrench.force,
            flange_moment: -o.wrench.torque,
            gravity: self.gravity,
        };
        inverse_dynamics(&self.model.chain, &o.q, &o.qd, &qdd, &loads)
    }

    /// `base_from_tcp` of the latest observation.
    pub fn base_from_tcp(&self) -> Isometry3<f64> {
        self.obs.base_from_flange * self.flange_from_tcp
    }

    /// Forward kinematics to the TCP, as `p[x, y, z, rx, ry, rz]`.
    pub fn fk_pose(&self, q: &Joints) -> [f64; 6] {
        pose_vector(&(self.model.flange_pose(q) * self.flange_from_tcp))
    }

    /// The value of output field `name`, with its canonical type; `None` for a name no UR has
    /// and for one the twin does not model, which a recipe setup answers `NOT_FOUND` (as a UR
    /// answers a name its software does not know), never a made-up value.
    ///
    /// Modelled: the arm's state and set-point, joint torques and currents from the rigid-body
    /// dynamics (`robots::dynamics`) and the drive model (`drives`), temperatures and voltages
    /// from it, the I/O and registers as clients and the program set them. The cell wires
    /// nothing to the analog and configurable inputs: they read an open input, 0.
    /// Refused: the tool connector's I/O and power (the cell's gripper is wired to the control
    /// box), safety-system ratios, TCP accelerations, wrenches from currents, the script line
    /// and the I/O supply current.
    pub fn output(&self, name: &str) -> Option<Value> {
        let ty = rtde::variable_type(name)?;
        let o = &self.obs;
        let dt = self.period();
        let v6 = |v: [f64; 6]| Value::Vector6(v);
        let v3 = |v: Vector3<f64>| Value::Vector3([v.x, v.y, v.z]);
        let j = |v: &Joints| Value::Vector6(*v);
        let wrench = [
            o.wrench.force.x,
            o.wrench.force.y,
            o.wrench.force.z,
            o.wrench.torque.x,
            o.wrench.torque.y,
            o.wrench.torque.z,
        ];
        if let Some((prefix, _, k)) = rtde::register(name) {
            let k = k as usize;
            return Some(match prefix {
                "output_int_register_" => Value::I32(self.out_int[k]),
                "input_int_register_" => Value::I32(self.inputs.int[k]),
                "output_double_register_" => Value::F64(self.out_double[k]),
                "input_double_register_" => Value::F64(self.inputs.double[k]),
                "input_bit_register_" => Value::Bool(self.inputs.bits[k]),
                "output_bit_register_" => Value::Bool(self.out_bits[k]),
                _ => return None,
            });
        }
        let powered = matches!(
            self.robot_mode,
            RobotMode::PowerOn | RobotMode::Idle | RobotMode::Running
        );
        let protective = o.safety_mode == robots::SafetyMode::ProtectiveStop;
        // Only the two target TCP outputs need the set-point's FK: not on every output's call.
        let target_tcp = || self.model.flange_pose(&self.target.q) * self.flange_from_tcp;
        let d = &self.drives;
        let value = match name {
            "timestamp" => Value::F64(self.boot_offset + o.time()),
            "actual_q" => j(&o.q),
            "actual_qd" => j(&o.qd),
            "actual_qdd" => v6(std::array::from_fn(|i| (o.qd[i] - self.prev.qd[i]) / dt)),
            "target_q" => j(&self.target.q),
            "target_qd" => j(&self.target.qd),
            "target_qdd" => j(&self.target.qdd),
            "target_moment" => j(&self.target_torques()),
            "target_current" => j(&d.currents(&self.target_torques(), &self.target.qd)),
            "actual_current" | "joint_control_output" => j(&d.current),
            "actual_moment" | "actual_current_as_torque" => j(&d.torque),
            "actual_TCP_pose" => v6(pose_vector(&self.base_from_tcp())),
            "target_TCP_pose" => v6(pose_vector(&target_tcp())),
            "actual_TCP_speed" => {
                let now = self.base_from_tcp();
                let before = self.prev.base_from_flange * self.flange_from_tcp;
                let v = (now.translation.vector - before.translation.vector) / dt;
                let w = (now.rotation * before.rotation.inverse()).scaled_axis() / dt;
                v6([v.x, v.y, v.z, w.x, w.y, w.z])
            }
            "target_TCP_speed" => {
                let now = self.base_from_tcp();
                let target_tcp = target_tcp();
                let v = (target_tcp.translation.vector - now.translation.vector) / dt;
                let w = (target_tcp.rotation * now.rotation.inverse()).scaled_axis() / dt;
                v6([v.x, v.y, v.z, w.x, w.y, w.z])
            }
            "actual_TCP_force" => v6(wrench),
            "tcp_force_scalar" => Value::F64(o.wrench.force.norm()),
            "ft_raw_wrench" => {
                // Before the payload compensation: the program's payload weight added back.
                let p = self.payload_model();
                let r = o.base_from_flange.rotation;
                let force = self.gravity * p.mass;
                let torque = (r * p.flange_from_cog).cross(&force);
                v6(std::array::from_fn(|i| {
                    wrench[i] + if i < 3 { force[i] } else { torque[i - 3] }
                }))
            }
            "actual_digital_input_bits" => Value::U64(u64::from(o.digital_inputs)),
            "actual_digital_output_bits" => Value::U64(
                u64::from(o.digital_outputs)
                    | u64::from(self.inputs.configurable_do) << 8
                    | u64::from(self.inputs.tool_do) << 16,
            ),
            "actual_configurable_digital_input_bits" => Value::U64(0),
            "actual_configurable_digital_output_bits" => {
                Value::U64(u64::from(self.inputs.configurable_do))
            }
            "joint_temperatures" => j(&d.temperature),
            "actual_joint_voltage" => j(&[d.robot_voltage; DOF]),
            "actual_main_voltage" => Value::F64(d.main_voltage),
            "actual_robot_voltage" => Value::F64(d.robot_voltage),
            "actual_robot_current" => Value::F64(d.robot_current),
            "actual_momentum" => Value::F64(
                linear_momentum(&self.model.chain, &o.q, &o.qd, &self.payload_model()).norm(),
            ),
            "actual_execution_time" => Value::F64(self.execution_time * 1e3),
            "robot_mode" => Value::I32(self.robot_mode as i32),
            "joint_mode" => Value::Vector6I32(
                [match self.robot_mode {
                    RobotMode::Running => 253,
                    RobotMode::Idle | RobotMode::PowerOn => 255,
                    _ => 239,
                }; 6],
            ),
            "safety_mode" | "safety_status" => Value::I32(o.safety_mode as i32),
            "actual_tool_accelerometer" => {
                // Specific force in the tool frame: the TCP's acceleration minus gravity.
                let a = (self.tcp_velocity[0] - self.tcp_velocity[1]) / dt;
                Value::Vector3(
                    (self.base_from_tcp().rotation.inverse() * (a - self.gravity)).into(),
                )
            }
            "target_gravity" => v3(self.gravity),
            "speed_scaling" => Value::F64(self.speed_scaling()),
            "target_speed_fraction" => Value::F64(self.inputs.speed_slider),
            "runtime_state" => Value::U32(self.runtime_state),
            "robot_status_bits" => Value::U32(
                u32::from(powered) | u32::from(self.runtime_state == runtime::PLAYING) << 1,
            ),
            "safety_status_bits" => Value::U32(if protective { 1 << 2 | 1 << 10 } else { 1 }),
            "standard_analog_input0" | "standard_analog_input1" => Value::F64(0.0),
            "standard_analog_output0" => Value::F64(self.inputs.analog_out[0]),
            "standard_analog_output1" => Value::F64(self.inputs.analog_out[1]),
            "analog_io_types" => Value::U32(u32::from(self.inputs.analog_type) << 2),
            "payload" => Value::F64(self.payload.0),
            "payload_cog" => Value::Vector3(self.payload.1),
            "payload_inertia" => v6(self.payload_inertia),
            "tcp_offset" => v6(pose_vector(&self.flange_from_tcp)),
            "elbow_position" => v3(self.elbow(&o.q)),
            "elbow_velocity" => v3((self.elbow(&o.q) - self.elbow(&self.prev.q)) / dt),
            "control_step" => Value::U64(self.cycle),
            "output_bit_registers0_to_31" => Value::U32(pack_bits(&self.out_bits[..32])),
            "output_bit_registers32_to_63" => Value::U32(pack_bits(&self.out_bits[32..64])),
            "input_bit_registers0_to_31" => Value::U32(pack_bits(&self.inputs.bits[..32])),
            "input_bit_registers32_to_63" => Value::U32(pack_bits(&self.inputs.bits[32..64])),
            "speed_slider_fraction" => Value::F64(self.inputs.speed_slider),
            "standard_digital_output" => Value::U8(self.inputs.standard_do),
            "configurable_digital_output" => Value::U8(self.inputs.configurable_do),
            "tool_digital_output" => Value::U8(self.inputs.tool_do),
            "external_force_torque" => v6(self.inputs.external_ft),
            _ => return None,
        };
        debug_assert_eq!(value.ty(), ty, "{name}");
        Some(value)
    }

    /// Joint positions that put the TCP at `base_from_tcp`, nearest `seed`.
    pub fn ik_tcp(&self, base_from_tcp: &Isometry3<f64>, seed: &Joints) -> Option<Joints> {
        let base_from_flange = base_from_tcp * self.flange_from_tcp.inverse();
        self.model
            .ik_near(&base_from_flange, seed, &robots::IkOptions::default())
    }

    /// The TCP's twist now (base frame: linear m/s, then angular rad/s).
    pub fn tcp_twist(&self) -> [f64; 6] {
        let v = self.tcp_velocity[0];
        let dt = self.period();
        let w = (self.obs.base_from_flange.rotation
            * self.prev.base_from_flange.rotation.inverse())
        .scaled_axis()
            / dt;
        [v.x, v.y, v.z, w.x, w.y, w.z]
    }

    /// Joint speeds that give the TCP `twist` (base frame) at the arm's pose: damped least
    /// squares on the Jacobian, so a pose near a singularity gets large but finite speeds
    /// (the joints' limits then clip them).
    pub fn joint_speeds_for(&self, twist: &[f64; 6]) -> Joints {
        robots::force::joint_speeds_for_twist(
            &self.model.chain,
            &self.obs.q,
            &self.flange_from_tcp,
            twist,
        )
    }

    /// The wrench the tool applies on what it touches (base frame, moment about the TCP):
    /// the F/T sensor's load with the sign turned.
    pub fn applied_wrench(&self) -> [f64; 6] {
        robots::force::applied_wrench(
            &self.obs.wrench,
            &self.obs.base_from_flange,
            &self.base_from_tcp(),
        )
    }

    /// Whether the tool feels a contact: the F/T sensor's load beyond `threshold` (N) along
    /// `direction` (base frame; a zero direction counts every direction).
    pub fn tool_contact(&self, direction: &Vector3<f64>, threshold: f64) -> bool {
        let f = self.obs.wrench.force;
        match direction.try_normalize(1e-9) {
            // The tool pushing along `direction` feels a load against it.
            Some(d) => -f.dot(&d) > threshold,
            None => f.norm() > threshold,
        }
    }

    /// Joint torques from external forces (URScript `get_joint_torques`): the actual torques
    /// less what the arm's own motion and payload take.
    pub fn external_torques(&self) -> Joints {
        let o = &self.obs;
        let dt = self.period();
        let qdd: Joints = std::array::from_fn(|i| (o.qd[i] - self.prev.qd[i]) / dt);
        let own = inverse_dynamics(
            &self.model.chain,
            &o.q,
            &o.qd,
            &qdd,
            &Loads {
                payload: self.payload_model(),
                flange_force: Vector3::zeros(),
                flange_moment: Vector3::zeros(),
                gravity: self.gravity,
            },
        );
        let actual = self.actual_torques();
        std::array::from_fn(|i| actual[i] - own[i])
    }

    /// The elbow (the origin of the third joint's frame), base frame.
    fn elbow(&self, q: &Joints) -> Vector3<f64> {
        let frames = self.model.chain.frames(q);
        frames.base_from_frame[DOF.min(3)].translation.vector
    }
}

fn finite(m: &Motion) -> bool {
    match m {
        Motion::Servo { q } => q.iter().all(|x| x.is_finite()),
        Motion::Speed { qd } => qd.iter().all(|x| x.is_finite()),
        Motion::Stop => true,
        Motion::Force(f) => f.is_finite(),
    }
}

fn pack_bits(bits: &[bool]) -> u32 {
    bits.iter()
        .enumerate()
        .fold(0, |w, (i, b)| w | (u32::from(*b) << i))
}

/// A pose as UR writes it: `[x, y, z, rx, ry, rz]`, the rotation as an axis-angle vector.
pub fn pose_vector(pose: &Isometry3<f64>) -> [f64; 6] {
    let t = pose.translation.vector;
    let r = pose.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// The inverse of `pose_vector`.
pub fn pose_from_vector(v: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::new(
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    )
}
