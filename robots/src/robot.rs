//! The sim/real boundary: one `Robot` trait that the physics twin, the kinematic backend and the
//! real UR driver implement, ticked once per control period.
//!
//! Only what a real UR controller reports crosses it (RTDE outputs): joint state, flange pose
//! and wrench, digital I/O, robot and safety modes, a timestamp. Ground truth of a simulation
//! never does.

use nalgebra::{Isometry3, Vector3};

use world::RobotModelId;

use crate::chain::{DOF, JointLimit, Joints};
use crate::error::RobotError;

/// Static facts a controller may rely on.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// Model.
    pub model: RobotModelId,
    /// Joint names, base first.
    pub joint_names: [String; DOF],
    /// Position, speed and torque limits.
    pub limits: [JointLimit; DOF],
    /// Acceleration limits (rad/s^2).
    pub acceleration: [f64; DOF],
    /// Control period (s): 0.002 on e-Series (RTDE at 500 Hz), 0.008 on CB3.
    pub period: f64,
}

impl RobotSpec {
    /// The period in whole nanoseconds (timestamps are integer nanoseconds).
    pub fn period_ns(&self) -> u64 {
        (self.period * 1e9).round() as u64
    }
}

/// Robot mode, with UR's RTDE codes (`robot_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(i8)]
pub enum RobotMode {
    /// No controller (-1).
    NoController = -1,
    /// Disconnected (0).
    Disconnected = 0,
    /// Confirm safety (1).
    ConfirmSafety = 1,
    /// Booting (2).
    Booting = 2,
    /// Power off (3).
    PowerOff = 3,
    /// Power on (4).
    PowerOn = 4,
    /// Idle: powered, brakes released, no program running (5).
    Idle = 5,
    /// Backdrive (6).
    Backdrive = 6,
    /// Running (7).
    Running = 7,
    /// Updating firmware (8).
    UpdatingFirmware = 8,
}

/// Safety mode, with UR's RTDE codes (`safety_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum SafetyMode {
    /// Normal (1).
    Normal = 1,
    /// Reduced (2).
    Reduced = 2,
    /// Protective stop (3).
    ProtectiveStop = 3,
    /// Recovery (4).
    Recovery = 4,
    /// Safeguard stop (5).
    SafeguardStop = 5,
    /// System emergency stop (6).
    SystemEmergencyStop = 6,
    /// Robot emergency stop (7).
    RobotEmergencyStop = 7,
    /// Violation (8).
    Violation = 8,
    /// Fault (9).
    Fault = 9,
}

/// Standard digital inputs the vacuum gripper drives (Schmalz GCPi wiring, thesis §3.3.3).
pub mod io {
    /// DI0: the vacuum generator reports an error.
    pub const DI_VACUUM_ERROR: u8 = 0;
    /// DI1: part present (enough vacuum on the part).
    pub const DI_PART_PRESENT: u8 = 1;
    /// DO0: vacuum on.
    pub const DO_VACUUM_ON: u8 = 0;
    /// DO1: blow-off (release).
    pub const DO_BLOW_OFF: u8 = 1;
}

/// A force and a torque.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force (N).
    pub force: Vector3<f64>,
    /// Torque (N m).
    pub torque: Vector3<f64>,
}

/// What the controller reports each period.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Time since the robot was started (ns), a whole number of periods.
    pub time_ns: u64,
    /// Actual joint positions (rad).
    pub q: Joints,
    /// Actual joint speeds (rad/s).
    pub qd: Joints,
    /// `base_from_flange` (UR `actual_TCP_pose` with a zero TCP offset).
    pub base_from_flange: Isometry3<f64>,
    /// Flange wrench in the base frame at the flange (UR `actual_TCP_force`), minus the
    /// configured payload, sensor noise included.
    pub wrench: Wrench,
    /// Standard digital inputs, bit k = DI k.
    pub digital_inputs: u8,
    /// Standard digital outputs as applied, bit k = DO k.
    pub digital_outputs: u8,
    /// Robot mode.
    pub robot_mode: RobotMode,
    /// Safety mode.
    pub safety_mode: SafetyMode,
}

impl Observation {
    /// Time since start (s).
    pub fn time(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Digital input `k`.
    pub fn input(&self, k: u8) -> bool {
        self.digital_inputs & (1 << k) != 0
    }

    /// Digital output `k`.
    pub fn output(&self, k: u8) -> bool {
        self.digital_outputs & (1 << k) != 0
    }
}

/// How the arm should move during the next period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Track a joint position target (UR `servoj`): the arm moves towards it as fast as its
    /// speed and acceleration limits allow.
    Servo {
        /// Target joint positions (rad).
        q: Joints,
    },
    /// Run at joint speeds (UR `speedj`), reached within the acceleration limit.
    Speed {
        /// Target joint speeds (rad/s).
        qd: Joints,
    },
    /// Decelerate to rest at the acceleration limit (UR `stopj`) and hold.
    Stop,
    /// UR force mode ([`ForceMode`](crate::force::ForceMode)): along its compliant axes the
    /// tool moves to apply the wrench, the other axes are held. Only backends with a
    /// force-torque sensor carry it out; others refuse it with `RobotError::InvalidCommand`.
    Force(crate::force::ForceMode),
}

/// One period's command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The motion.
    pub motion: Motion,
    /// Standard digital outputs to set, bit k = DO k (DO0 vacuum on, DO1 blow-off).
    pub digital_outputs: u8,
}

impl Command {
    /// Hold still with the given outputs.
    pub fn stop(digital_outputs: u8) -> Command {
        Command {
            motion: Motion::Stop,
            digital_outputs,
        }
    }

    /// Servo to `q` with the given outputs.
    pub fn servo(q: Joints, digital_outputs: u8) -> Command {
        Command {
            motion: Motion::Servo { q },
            digital_outputs,
        }
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        match self.motion {
            Motion::Servo { q } => q.iter().all(|v| v.is_finite()),
            Motion::Speed { qd } => qd.iter().all(|v| v.is_finite()),
            Motion::Stop => true,
            Motion::Force(f) => f.is_finite(),
        }
    }
}

/// A robot that a controller can drive, simulated or real.
///
/// Contract (checked by `conformance`): `step` runs exactly one period and returns the
/// observation at its end; time advances by `spec().period` per step (a real arm streams in
/// real time, so a client that falls behind sees whole periods skipped); joint positions never
/// leave the limits and speeds never exceed them; a non-finite command is refused with
/// `RobotError::InvalidCommand` and leaves the state unchanged; digital outputs are applied and
/// reported back; after a protective stop the arm does not move.
pub trait Robot {
    /// Static facts.
    fn spec(&self) -> &RobotSpec;
    /// The latest observation.
    fn observe(&self) -> Observation;
    /// Apply `command` for one period and return the observation at its end.
    fn step(&mut self, command: &Command) -> Result<Observation, RobotError>;
    /// Zero the force-torque sensor at the current load (UR `zero_ftsensor`): from now on the
    /// reported wrench is relative to the wrench at this moment.
    fn zero_ft_sensor(&mut self) -> Result<(), RobotError>;
}
