//! The control programs the virtual controller recognises and emulates natively (it does not
//! interpret URScript): ur_rtde's `rtde_control` register protocol and palletwin's own
//! `palletwin_control` (robots::ur::protocol). Each runs once per 2 ms cycle, as the scripts'
//! main loops do.

use robots::ur::protocol;
use robots::{Admittance, DOF, ForceMode, Joints, Motion};

use super::controller::{Controller, Watchdog, pose_from_vector, pose_vector, runtime};

/// A running program.
#[derive(Debug, Clone)]
pub enum Program {
    /// ur_rtde's RTDEControlInterface script.
    UrRtde(Box<UrRtdeControl>),
    /// palletwin's driver script.
    Palletwin(PalletwinControl),
}

impl Program {
    /// Recognise an uploaded script by its `def NAME():` line.
    pub fn recognise(script: &str) -> Option<Program> {
        let first = script.lines().find(|l| !l.trim().is_empty())?;
        let name = first
            .strip_prefix("def ")
            .or_else(|| first.strip_prefix("sec "))?
            .split('(')
            .next()?
            .trim();
        match name {
            "rtde_control" => Some(Program::UrRtde(Box::default())),
            n if n == protocol::PROGRAM_NAME => {
                Some(Program::Palletwin(PalletwinControl::default()))
            }
            _ => None,
        }
    }

    /// The program's name.
    pub fn name(&self) -> &'static str {
        match self {
            Program::UrRtde(_) => "rtde_control",
            Program::Palletwin(_) => protocol::PROGRAM_NAME,
        }
    }

    /// What the script does before its loop.
    pub fn on_start(&mut self, c: &mut Controller) {
        match self {
            Program::UrRtde(p) => p.on_start(c),
            Program::Palletwin(p) => p.on_start(c),
        }
    }

    /// One control cycle: the motion to run.
    pub fn cycle(&mut self, c: &mut Controller) -> Motion {
        match self {
            Program::UrRtde(p) => p.cycle(c),
            Program::Palletwin(p) => p.cycle(c),
        }
    }
}

/// palletwin's program: mode, tick and zero counter in int registers 24-26, the target in double
/// registers 24-29.
#[derive(Debug, Clone, Default)]
pub struct PalletwinControl {
    zeroed: i32,
    /// The admittance's state while the program is in force mode (mode 3).
    force: Option<Admittance>,
}

impl PalletwinControl {
    fn on_start(&mut self, c: &mut Controller) {
        c.flange_from_tcp = nalgebra::Isometry3::identity();
        c.watchdog = Some(Watchdog {
            name: protocol::TICK.into(),
            timeout_cycles: (1.0 / protocol::WATCHDOG_HZ / c.period()).round() as u64,
            last_update: c.cycle,
        });
        self.zeroed = c.inputs.int[protocol::index::ZERO_FT];
        c.out_int[protocol::index::RUNNING] = 1;
    }

    fn cycle(&mut self, c: &mut Controller) -> Motion {
        let i = &c.inputs;
        let zero = i.int[protocol::index::ZERO_FT];
        if zero != self.zeroed {
            c.pending_zero_ft = true;
            self.zeroed = zero;
        }
        let v: Joints = std::array::from_fn(|k| i.double[protocol::index::TARGET + k]);
        let mode = i.int[protocol::index::MODE];
        let force = (mode == protocol::mode::FORCE).then(|| {
            let selection = i.int[protocol::index::FORCE_SELECTION];
            ForceMode {
                base_from_task: pose_from_vector(&v),
                selection: std::array::from_fn(|k| selection & (1 << k) != 0),
                wrench: std::array::from_fn(|k| i.double[protocol::index::FORCE_WRENCH + k]),
                limits: std::array::from_fn(|k| i.double[protocol::index::FORCE_LIMITS + k].abs()),
            }
        });
        c.out_int[protocol::index::TICK_APPLIED] = i.int[protocol::index::TICK];
        if !v.iter().all(|x| x.is_finite()) || force.is_some_and(|f| !f.is_finite()) {
            // URScript would raise a runtime error on a NaN target: the program stops.
            c.stop_program("non-finite joint target or force-mode argument");
            return Motion::Stop;
        }
        match (mode, force) {
            (_, Some(f)) => {
                // force_mode, then speedl of zero: the compliant axes from the admittance, the
                // others held (end_force_mode when the mode changes).
                let admittance = self.force.get_or_insert_with(Admittance::default);
                let twist = admittance.twist(&f, [0.0; 6], c.applied_wrench(), c.period());
                Motion::Speed {
                    qd: c.joint_speeds_for(&twist),
                }
            }
            (protocol::mode::SERVO, None) => {
                self.force = None;
                Motion::Servo { q: v }
            }
            (protocol::mode::SPEED, None) => {
                self.force = None;
                Motion::Speed { qd: v }
            }
            _ => {
                self.force = None;
                Motion::Stop
            }
        }
    }
}

/// ur_rtde's command ids (`input_int_register_0`).
mod cmd {
    pub const CLEAR: i32 = 0;
    pub const MOVE_J: i32 = 1;
    pub const MOVE_L: i32 = 3;
    pub const FORCE_MODE: i32 = 6;
    pub const FORCE_MODE_STOP: i32 = 7;
    pub const ZERO_FT_SENSOR: i32 = 8;
    pub const SPEED_J: i32 = 9;
    pub const SPEED_L: i32 = 10;
    pub const SERVO_J: i32 = 11;
    pub const SPEED_STOP: i32 = 15;
    pub const SERVO_STOP: i32 = 16;
    pub const SET_PAYLOAD: i32 = 17;
    pub const SERVO_L: i32 = 24;
    pub const TOOL_CONTACT: i32 = 25;
    pub const GET_STEP_TIME: i32 = 26;
    pub const SET_TCP: i32 = 29;
    pub const TRIGGER_PROTECTIVE_STOP: i32 = 31;
    pub const STOP_L: i32 = 33;
    pub const STOP_J: i32 = 34;
    pub const SET_WATCHDOG: i32 = 35;
    pub const GET_JOINT_TORQUES: i32 = 38;
    pub const GET_TCP_OFFSET: i32 = 40;
    pub const FK_DEFAULT: i32 = 43;
    pub const FK_Q: i32 = 44;
    pub const IS_STEADY: i32 = 47;
    pub const MOVE_UNTIL_CONTACT: i32 = 51;
    pub const GET_FLANGE_POSE: i32 = 58;
    pub const GET_TARGET_QDD: i32 = 69;
    pub const STOP_SCRIPT: i32 = 255;
    /// Real-time commands: processed every cycle with the latest registers.
    pub const REALTIME: [i32; 16] = [24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71];
}

/// `output_int_register_0` values.
const READY: i32 = 1;
const DONE: i32 = 2;
/// `output_int_register_2`: async progress. Bit 15 = running; all clear = finished.
const ASYNC_RUNNING: i32 = 1 << 15;
const ASYNC_FINISHED: i32 = 0;

/// What the arm is doing under ur_rtde's script.
#[derive(Debug, Clone, Default)]
enum Activity {
    /// Holding.
    #[default]
    Idle,
    /// The servo thread: tracking the latest target.
    Servo(Joints),
    /// The speed thread: running at the latest speeds (`speedj`), or decelerating to rest
    /// (`stopj`, servoStop, speedStop: a zero target).
    Speed(SpeedRamp),
    /// A moveJ.
    MoveJ(JointMove),
    /// A moveL.
    MoveL(LinearMove),
    /// The tool-speed thread (`speedl`, `stopl`): the TCP twist ramps to its target.
    SpeedL(SpeedRamp),
    /// moveUntilContact: `speedl` until the tool feels a contact, then back to where it did.
    UntilContact(UntilContact),
}

/// `moveUntilContact(xd, direction, a)`.
#[derive(Debug, Clone)]
struct UntilContact {
    ramp: SpeedRamp,
    /// Contacts count along this direction (base frame); zero: any.
    direction: nalgebra::Vector3<f64>,
    /// Where the contact was felt, once it was.
    contact_q: Option<Joints>,
}

/// Force change that counts as a tool contact (N): six times the F/T sensor's 1.7 N noise
/// (`sim::ft`). A UR detects contact from its joint currents; the twin reads its sensor.
const TOOL_CONTACT_FORCE: f64 = 10.0;

/// The arm's trapezoidal profile along a path of length `distance`: speed `v`, acceleration
/// `a` (UR movej/movel).
#[derive(Debug, Clone, Copy)]
struct Trapezoid {
    distance: f64,
    v: f64,
    a: f64,
    duration: f64,
}

impl Trapezoid {
    fn new(distance: f64, v: f64, a: f64) -> Trapezoid {
        let v = v.min((distance * a).sqrt());
        let duration = if distance == 0.0 {
            0.0
        } else {
            distance / v + v / a
        };
        Trapezoid {
            distance,
            v,
            a,
            duration,
        }
    }

    /// Distance covered at time t.
    fn s(&self, t: f64) -> f64 {
        let ta = self.v / self.a;
        let t = t.clamp(0.0, self.duration);
        if t < ta {
            0.5 * self.a * t * t
        } else if t > self.duration - ta {
            let r = self.duration - t;
            self.distance - 0.5 * self.a * r * r
        } else {
            0.5 * self.a * ta * ta + self.v * (t - ta)
        }
    }

    /// Speed along the path at time t.
    fn s_dot(&self, t: f64) -> f64 {
        let ta = self.v / self.a;
        if t <= 0.0 || t >= self.duration {
            0.0
        } else if t < ta {
            self.a * t
        } else if t > self.duration - ta {
            self.a * (self.duration - t)
        } else {
            self.v
        }
    }

    /// The share of the path covered at time t (1 for a path of length 0).
    fn share(&self, t: f64) -> f64 {
        if self.distance > 0.0 {
            self.s(t) / self.distance
        } else {
            1.0
        }
    }
}

/// A moveL: the TCP along a straight line (orientation turned in step), at tool speed `v` and
/// acceleration `a`; a pure rotation takes them in rad/s and rad/s^2.
#[derive(Debug, Clone)]
struct LinearMove {
    from: nalgebra::Isometry3<f64>,
    to: nalgebra::Isometry3<f64>,
    profile: Trapezoid,
    t: f64,
    /// The joint set-point of the last cycle (the IK seed, and the feed-forward).
    last: Joints,
    end: Joints,
    asynchronous: bool,
}

impl LinearMove {
    fn pose(&self, t: f64) -> nalgebra::Isometry3<f64> {
        let f = self.profile.share(t);
        let p = self
            .from
            .translation
            .vector
            .lerp(&self.to.translation.vector, f);
        let r = self.from.rotation.slerp(&self.to.rotation, f);
        nalgebra::Isometry3::from_parts(p.into(), r)
    }
}

/// `speedj(qd, a)` and `stopj(a)`: the commanded joint speeds ramp linearly towards the target,
/// the leading axis (largest change) at acceleration `a`, and stay there until the next command.
#[derive(Debug, Clone, PartialEq)]
struct SpeedRamp {
    /// The speeds asked for (rad/s).
    target: Joints,
    /// Acceleration of the leading axis (rad/s^2).
    a: f64,
    /// The speeds commanded this cycle.
    current: Joints,
}

impl SpeedRamp {
    /// One cycle of `dt`: the speeds to command.
    fn step(&mut self, dt: f64) -> Joints {
        let lead = (0..DOF)
            .map(|i| (self.target[i] - self.current[i]).abs())
            .fold(0.0, f64::max);
        let step = self.a * dt;
        if lead <= step {
            self.current = self.target;
        } else {
            let f = step / lead;
            for i in 0..DOF {
                self.current[i] += (self.target[i] - self.current[i]) * f;
            }
        }
        self.current
    }

    /// Whether it has come to rest.
    fn at_rest(&self) -> bool {
        self.target == [0.0; DOF] && self.current == [0.0; DOF]
    }
}

/// Position gain of the trajectory tracking (1/s): corrects an error in ~50 ms, stable at
/// 125-500 Hz.
const TRACKING_GAIN: f64 = 20.0;

/// A synchronised trapezoidal joint move (UR `movej`: every joint starts and ends together,
/// the leading joint at speed `v` and acceleration `a`).
#[derive(Debug, Clone)]
struct JointMove {
    from: Joints,
    to: Joints,
    profile: Trapezoid,
    t: f64,
    asynchronous: bool,
}

impl JointMove {
    fn new(from: Joints, to: Joints, v: f64, a: f64, asynchronous: bool) -> JointMove {
        let distance = (0..DOF)
            .map(|i| (to[i] - from[i]).abs())
            .fold(0.0, f64::max);
        JointMove {
            from,
            to,
            profile: Trapezoid::new(distance, v, a),
            t: 0.0,
            asynchronous,
        }
    }

    fn target(&self) -> Joints {
        let f = self.profile.share(self.t);
        std::array::from_fn(|i| self.from[i] + (self.to[i] - self.from[i]) * f)
    }

    /// The joint speeds that follow the trajectory from `q`: its own speed (feed-forward) and
    /// a correction of the position error, as a UR's joint controllers track their set-point
    /// (a position servo alone lags a moving target by its braking distance).
    fn tracking_speed(&self, q: &Joints, speed_scale: f64) -> Joints {
        let p = &self.profile;
        let along = if p.distance > 0.0 {
            p.s_dot(self.t) / p.distance * speed_scale
        } else {
            0.0
        };
        let target = self.target();
        std::array::from_fn(|i| {
            (self.to[i] - self.from[i]) * along + TRACKING_GAIN * (target[i] - q[i])
        })
    }
}

/// ur_rtde's `rtde_control` script, emulated.
#[derive(Debug, Clone, Default)]
pub struct UrRtdeControl {
    executing: bool,
    activity: Activity,
    /// Force mode, while on.
    /// Force mode as the last `forceMode` set it, and its admittance's state.
    force: Option<(ForceMode, Admittance)>,
}

impl UrRtdeControl {
    fn on_start(&mut self, c: &mut Controller) {
        c.out_int[0] = READY;
        c.out_int[2] = ASYNC_FINISHED;
    }

    fn cycle(&mut self, c: &mut Controller) -> Motion {
        let command = c.inputs.int[0];
        if cmd::REALTIME.contains(&command) {
            self.realtime(command, c);
            c.out_int[0] = READY;
        } else if command == cmd::CLEAR {
            self.executing = false;
            c.out_int[0] = READY;
        } else if !self.executing {
            self.executing = true;
            self.once(command, c);
        }
        if c.runtime_state != runtime::PLAYING {
            return Motion::Stop;
        }
        self.motion(c)
    }

    /// Ramp the joint speeds to `qd` with leading-axis acceleration `a`: from the speeds the
    /// running ramp commands, or from the arm's speeds when it was doing something else. An
    /// acceleration that is not positive and finite uses the arm's own limit, as `Motion` does.
    fn ramp_to(&mut self, qd: Joints, a: f64, c: &Controller) {
        let limit = c
            .spec
            .acceleration
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::max);
        let a = if a > 0.0 && a.is_finite() {
            a.min(limit)
        } else {
            limit
        };
        let current = match &self.activity {
            Activity::Speed(r) => r.current,
            _ => c.obs.qd,
        };
        self.activity = Activity::Speed(SpeedRamp {
            target: qd,
            a,
            current,
        });
    }

    fn doubles(c: &Controller, from: usize) -> Joints {
        std::array::from_fn(|k| c.inputs.double[from + k])
    }

    fn realtime(&mut self, command: i32, c: &mut Controller) {
        match command {
            cmd::SERVO_J => self.activity = Activity::Servo(Self::doubles(c, 0)),
            cmd::SPEED_J => {
                let (qd, a) = (Self::doubles(c, 0), c.inputs.double[6]);
                if !qd.iter().all(|v| v.is_finite()) {
                    // URScript would raise a runtime error on a NaN speed: the program stops.
                    c.stop_program("speedj: non-finite joint speed");
                    return;
                }
                self.ramp_to(qd, a, c);
            }
            cmd::SERVO_L => {
                let seed = match &self.activity {
                    Activity::Servo(q) => *q,
                    _ => c.obs.q,
                };
                let pose = pose_from_vector(&Self::doubles(c, 0));
                match c.ik_tcp(&pose, &seed) {
                    Some(q) => self.activity = Activity::Servo(q),
                    None => c.stop_program("servoL: no inverse kinematics solution for the pose"),
                }
            }
            cmd::SPEED_L => {
                let (twist, a) = (Self::doubles(c, 0), c.inputs.double[6]);
                let a = if a > 0.0 && a.is_finite() { a } else { 1.2 };
                let current = match &self.activity {
                    Activity::SpeedL(r) => r.current,
                    _ => c.tcp_twist(),
                };
                self.activity = Activity::SpeedL(SpeedRamp {
                    target: twist,
                    a,
                    current,
                });
            }
            cmd::FORCE_MODE => {
                let i = &c.inputs;
                if i.int[1] != 2 {
                    c.stop_program(&format!(
                        "forceMode type {} is not emulated (only type 2: the task frame as given)",
                        i.int[1]
                    ));
                    return;
                }
                let mode = ForceMode {
                    base_from_task: pose_from_vector(&Self::doubles(c, 0)),
                    selection: std::array::from_fn(|k| i.int[2 + k] != 0),
                    wrench: Self::doubles(c, 6),
                    limits: Self::doubles(c, 12).map(f64::abs),
                };
                // A new call updates the mode; the wrench filter goes on.
                let admittance = self.force.map(|f| f.1).unwrap_or_default();
                self.force = Some((mode, admittance));
            }
            cmd::TOOL_CONTACT => {
                let direction = nalgebra::Vector3::new(
                    c.inputs.double[0],
                    c.inputs.double[1],
                    c.inputs.double[2],
                );
                c.out_int[1] = i32::from(c.tool_contact(&direction, TOOL_CONTACT_FORCE));
            }
            cmd::GET_JOINT_TORQUES => {
                let tau = c.external_torques();
                c.out_double[..6].copy_from_slice(&tau);
            }
            cmd::GET_STEP_TIME => c.out_double[0] = c.period(),
            cmd::GET_FLANGE_POSE => {
                let p = pose_vector(&c.obs.base_from_flange);
                c.out_double[..6].copy_from_slice(&p);
            }
            cmd::GET_TARGET_QDD => {
                let dt = c.period();
                for i in 0..DOF {
                    c.out_double[i] = (c.obs.qd[i] - c.prev.qd[i]) / dt;
                }
            }
            other => unsupported(other, c),
        }
    }

    fn once(&mut self, command: i32, c: &mut Controller) {
        let mut done = true;
        match command {
            cmd::MOVE_J => {
                let target = Self::doubles(c, 0);
                let v = c.inputs.double[6].clamp(1e-3, min_limit(c, |l| l.velocity));
                let a = c.inputs.double[7].clamp(
                    1e-3,
                    c.spec
                        .acceleration
                        .iter()
                        .copied()
                        .fold(f64::INFINITY, f64::min),
                );
                let asynchronous = c.inputs.int[1] == 1;
                if !target.iter().all(|x| x.is_finite())
                    || !(0..DOF).all(|i| c.spec.limits[i].contains(target[i], 1e-9))
                {
                    c.stop_program("movej: target outside the joint limits");
                    return;
                }
                self.activity =
                    Activity::MoveJ(JointMove::new(c.obs.q, target, v, a, asynchronous));
                if asynchronous {
                    c.out_int[2] = ASYNC_RUNNING | (command << 24);
                } else {
                    // A blocking movej signals DONE when the motion ends (see `motion`).
                    done = false;
                }
            }
            cmd::MOVE_L => {
                let to = pose_from_vector(&Self::doubles(c, 0));
                let from = c.base_from_tcp();
                let Some(end) = c.ik_tcp(&to, &c.obs.q) else {
                    c.stop_program("moveL: the target pose is out of reach");
                    return;
                };
                let distance = (to.translation.vector - from.translation.vector).norm();
                let distance = if distance > 1e-6 {
                    distance
                } else {
                    from.rotation.angle_to(&to.rotation)
                };
                let (v, a) = (c.inputs.double[6], c.inputs.double[7]);
                let asynchronous = c.inputs.int[1] == 1;
                self.activity = Activity::MoveL(LinearMove {
                    from,
                    to,
                    profile: Trapezoid::new(distance, v.clamp(1e-4, 3.0), a.clamp(1e-3, 150.0)),
                    t: 0.0,
                    last: c.obs.q,
                    end,
                    asynchronous,
                });
                if asynchronous {
                    c.out_int[2] = ASYNC_RUNNING | (command << 24);
                } else {
                    done = false;
                }
            }
            cmd::MOVE_UNTIL_CONTACT => {
                let d = &c.inputs.double;
                let a = if d[12] > 0.0 && d[12].is_finite() {
                    d[12]
                } else {
                    0.5
                };
                self.activity = Activity::UntilContact(UntilContact {
                    ramp: SpeedRamp {
                        target: Self::doubles(c, 0),
                        a,
                        current: c.tcp_twist(),
                    },
                    direction: nalgebra::Vector3::new(d[6], d[7], d[8]),
                    contact_q: None,
                });
                done = false;
            }
            cmd::FORCE_MODE_STOP => self.force = None,
            cmd::STOP_L => {
                let a = c.inputs.double[0];
                let a = if a > 0.0 && a.is_finite() { a } else { 10.0 };
                match &mut self.activity {
                    Activity::SpeedL(r) => {
                        r.target = [0.0; DOF];
                        r.a = a;
                    }
                    _ => self.ramp_to([0.0; DOF], 0.0, c),
                }
            }
            cmd::TRIGGER_PROTECTIVE_STOP => c.pending_protective_stop = true,
            cmd::ZERO_FT_SENSOR => c.pending_zero_ft = true,
            cmd::SPEED_STOP | cmd::SERVO_STOP | cmd::STOP_J => {
                // Deceleration in d0 (servoStop/speedStop default 10, stopJ 2 rad/s^2).
                self.ramp_to([0.0; DOF], c.inputs.double[0], c);
            }
            cmd::SET_WATCHDOG => {
                let hz = c.inputs.double[0];
                if hz > 0.0 && hz.is_finite() {
                    c.watchdog = Some(Watchdog {
                        name: "input_int_register_0".into(),
                        timeout_cycles: (1.0 / hz / c.period()).round() as u64,
                        last_update: c.cycle,
                    });
                }
            }
            cmd::SET_PAYLOAD => {
                let d = &c.inputs.double;
                c.payload = (d[0], [d[1], d[2], d[3]]);
            }
            cmd::SET_TCP => c.flange_from_tcp = pose_from_vector(&Self::doubles(c, 0)),
            cmd::GET_TCP_OFFSET => {
                let p = pose_vector(&c.flange_from_tcp);
                c.out_double[..6].copy_from_slice(&p);
            }
            cmd::FK_DEFAULT => {
                let p = c.fk_pose(&c.obs.q);
                c.out_double[..6].copy_from_slice(&p);
            }
            cmd::FK_Q => {
                let p = c.fk_pose(&Self::doubles(c, 0));
                c.out_double[..6].copy_from_slice(&p);
            }
            cmd::IS_STEADY => c.out_int[1] = i32::from(c.obs.qd.iter().all(|v| v.abs() < 1e-3)),
            cmd::STOP_SCRIPT => {
                c.stop_program("stopScript (cmd 255)");
                return;
            }
            other => {
                unsupported(other, c);
                return;
            }
        }
        if done {
            c.out_int[0] = DONE;
        }
    }

    fn motion(&mut self, c: &mut Controller) -> Motion {
        if let Some((mode, admittance)) = &mut self.force {
            // Force mode: the compliant axes from the admittance, the others from speedL.
            let s = c.speed_scaling();
            let twist = match &mut self.activity {
                Activity::SpeedL(r) => r.step(c.period() * s).map(|v| v * s),
                _ => [0.0; DOF],
            };
            let twist = admittance.twist(mode, twist, c.applied_wrench(), c.period());
            return Motion::Speed {
                qd: c.joint_speeds_for(&twist),
            };
        }
        match &mut self.activity {
            Activity::Idle => Motion::Stop,
            Activity::Servo(q) => Motion::Servo { q: *q },
            Activity::Speed(ramp) => {
                // Time-scaled by the speed slider: speeds by s, accelerations by s^2.
                let s = c.speed_scaling();
                let qd = ramp.step(c.period() * s);
                if ramp.at_rest() {
                    self.activity = Activity::Idle;
                    return Motion::Stop;
                }
                Motion::Speed {
                    qd: qd.map(|v| v * s),
                }
            }
            Activity::MoveJ(m) => {
                // The trajectory's clock runs at the speed slider's fraction of real time.
                let scale = c.speed_scaling();
                m.t += c.period() * scale;
                if m.t >= m.profile.duration {
                    // The set-point has arrived: the servo settles the arm on it.
                    let q = m.to;
                    if settled_at(c, &q) {
                        signal_done(c, m.asynchronous);
                        self.activity = Activity::Idle;
                    }
                    return Motion::Servo { q };
                }
                Motion::Speed {
                    qd: m.tracking_speed(&c.obs.q, scale),
                }
            }
            Activity::MoveL(m) => {
                let scale = c.speed_scaling();
                m.t += c.period() * scale;
                if m.t >= m.profile.duration {
                    let q = m.end;
                    if settled_at(c, &q) {
                        signal_done(c, m.asynchronous);
                        self.activity = Activity::Idle;
                    }
                    return Motion::Servo { q };
                }
                let Some(q) = c.ik_tcp(&m.pose(m.t), &m.last) else {
                    c.stop_program("moveL: the line leaves the arm's reach");
                    return Motion::Stop;
                };
                let dt = c.period();
                let qd = std::array::from_fn(|i| {
                    (q[i] - m.last[i]) / dt + TRACKING_GAIN * (q[i] - c.obs.q[i])
                });
                m.last = q;
                Motion::Speed { qd }
            }
            Activity::SpeedL(ramp) => {
                let s = c.speed_scaling();
                let twist = ramp.step(c.period() * s).map(|v| v * s);
                if ramp.at_rest() {
                    self.activity = Activity::Idle;
                    return Motion::Stop;
                }
                Motion::Speed {
                    qd: c.joint_speeds_for(&twist),
                }
            }
            Activity::UntilContact(u) => {
                if let Some(q) = u.contact_q {
                    // Back to where the contact was felt, then done.
                    if settled_at(c, &q) {
                        c.out_int[0] = DONE;
                        self.activity = Activity::Idle;
                    }
                    return Motion::Servo { q };
                }
                if c.tool_contact(&u.direction, TOOL_CONTACT_FORCE) {
                    u.contact_q = Some(c.obs.q);
                    return Motion::Servo { q: c.obs.q };
                }
                let s = c.speed_scaling();
                let twist = u.ramp.step(c.period() * s).map(|v| v * s);
                Motion::Speed {
                    qd: c.joint_speeds_for(&twist),
                }
            }
        }
    }
}

/// Whether the arm rests at `q` (within 1e-5 rad, below 1e-3 rad/s): a move has ended.
fn settled_at(c: &Controller, q: &Joints) -> bool {
    (0..DOF).all(|i| (c.obs.q[i] - q[i]).abs() < 1e-5 && c.obs.qd[i].abs() < 1e-3)
}

/// Tell the client a move ended: the async progress register, or DONE for a blocking one.
fn signal_done(c: &mut Controller, asynchronous: bool) {
    if asynchronous {
        c.out_int[2] = ASYNC_FINISHED;
    } else {
        c.out_int[0] = DONE;
    }
}

fn min_limit(c: &Controller, f: impl Fn(&robots::JointLimit) -> f64) -> f64 {
    c.spec.limits.iter().map(f).fold(f64::INFINITY, f64::min)
}

/// A command the emulation does not implement stops the program, as a URScript runtime error
/// would: the client sees the script end and its call return false.
fn unsupported(command: i32, c: &mut Controller) {
    c.stop_program(&format!(
        "ur_rtde command {command} is not emulated by palletwin's virtual controller \
         (supported: moveJ, moveL, servoJ, servoL, speedJ, speedL, stopJ, stopL, servoStop, \
         speedStop, forceMode (type 2), forceModeStop, moveUntilContact, toolContact, \
         zeroFtSensor, setWatchdog, kickWatchdog, setPayload, setTcp, getTCPOffset, \
         getForwardKinematics, getJointTorques, isSteady, getStepTime, \
         getActualToolFlangePose, getTargetJointAccelerations, triggerProtectiveStop, \
         stopScript)"
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_are_recognised_by_their_def_line() {
        assert!(matches!(
            Program::recognise("def rtde_control():\n  textmsg(1)\nend\n"),
            Some(Program::UrRtde(_))
        ));
        assert!(matches!(
            Program::recognise(protocol::CONTROL_SCRIPT),
            Some(Program::Palletwin(_))
        ));
        assert!(Program::recognise("def other():\nend\n").is_none());
        assert!(Program::recognise("").is_none());
    }

    #[test]
    fn speed_ramps_move_the_leading_axis_at_the_acceleration_and_keep_the_others_in_step() {
        let mut r = SpeedRamp {
            target: [0.2, -0.1, 0.0, 0.0, 0.0, 0.0],
            a: 0.5,
            current: [0.0; DOF],
        };
        // 0.2 rad/s at 0.5 rad/s^2: 0.4 s, 200 cycles of 2 ms.
        for k in 1..=200 {
            let qd = r.step(0.002);
            assert!((qd[0] - 0.001 * k as f64).abs() < 1e-9, "{k}: {qd:?}");
            assert!((qd[1] + 0.0005 * k as f64).abs() < 1e-9, "in step: {qd:?}");
        }
        assert_eq!(r.step(0.002), r.target);
        r.target = [0.0; DOF];
        assert!(!r.at_rest());
        for _ in 0..200 {
            r.step(0.002);
        }
        assert!(r.at_rest());
    }

    #[test]
    fn joint_moves_follow_a_trapezoid() {
        let m = JointMove::new([0.0; 6], [1.0, 0.5, 0.0, 0.0, 0.0, 0.0], 1.0, 2.0, false).profile;
        assert!((m.duration - 1.5).abs() < 1e-12);
        assert_eq!(m.s(0.0), 0.0);
        assert!((m.s(m.duration) - 1.0).abs() < 1e-12);
        assert!((m.s(0.75) - 0.5).abs() < 1e-12, "symmetric");
        assert_eq!(m.s_dot(0.75), 1.0);
        // Short moves never reach v: a triangle.
        let short =
            JointMove::new([0.0; 6], [0.02, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 2.0, false).profile;
        assert!(short.v < 1.0 && (short.s(short.duration) - 0.02).abs() < 1e-12);
    }
}
