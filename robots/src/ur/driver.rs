//! The real UR driver: a `Robot` over RTDE. Each `step` writes one command package (mode,
//! target, digital outputs, tick) and returns the next state package the controller streams at
//! its control rate; palletwin's control program (`protocol::CONTROL_SCRIPT`), uploaded at
//! connect, turns the registers into `servoj`/`speedj`/`stopj`.
//!
//! Client-side safety: targets are clamped into the joint limits and speeds into the speed
//! limits before they are sent; the program's watchdog stops the arm if commands stop coming for
//! 0.1 s; a closed or silent link fails the step at once and every later one.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Vector3};
use rtde::{ClientPackage, Framer, Recipe, ServerPackage, Value};

use crate::chain::DOF;
use crate::error::RobotError;
use crate::kinematic::robot_spec;
use crate::model::RobotModel;
use crate::robot::{Command, Motion, Observation, Robot, RobotMode, RobotSpec, SafetyMode, Wrench};

use super::dashboard::Dashboard;
use super::protocol;

/// Where the controller is: `rtde://HOST[:PORT][?dashboard=PORT&script=PORT]`. Without ports the
/// UR defaults (30004, 29999, 30002); with an RTDE port P and no others, the dashboard is at P-5
/// and the script port at P-2, the UR layout shifted (what `palletwin serve --rtde-port` uses).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UrTarget {
    /// Host name or address.
    pub host: String,
    /// RTDE port.
    pub rtde_port: u16,
    /// Dashboard port.
    pub dashboard_port: u16,
    /// Script port the program is uploaded to.
    pub script_port: u16,
}

impl UrTarget {
    /// Parse `rtde://HOST[:PORT][?dashboard=PORT&script=PORT]`.
    pub fn parse(url: &str) -> Result<UrTarget, String> {
        let fix =
            "write it as rtde://HOST[:PORT], e.g. rtde://192.168.1.10 or rtde://127.0.0.1:30004";
        let rest = url
            .strip_prefix("rtde://")
            .ok_or_else(|| format!("robot `{url}` is not an rtde:// address: {fix}"))?;
        let (hostport, query) = rest.split_once('?').unwrap_or((rest, ""));
        let hostport = hostport.trim_end_matches('/');
        let (host, port) = match hostport.rsplit_once(':') {
            Some((h, p)) if !h.contains(':') || h.starts_with('[') => {
                let p: u16 = p.parse().map_err(|_| {
                    format!("robot `{url}`: port `{p}` is not a number 1-65535: {fix}")
                })?;
                (h.trim_matches(['[', ']']).to_string(), Some(p))
            }
            _ => (hostport.to_string(), None),
        };
        if host.is_empty() {
            return Err(format!("robot `{url}` has no host: {fix}"));
        }
        let rtde_port = port.unwrap_or(rtde::RTDE_PORT);
        if rtde_port < 6 {
            return Err(format!("robot `{url}`: port {rtde_port} is too low: {fix}"));
        }
        let mut t = UrTarget {
            host,
            rtde_port,
            dashboard_port: rtde_port - (rtde::RTDE_PORT - rtde::DASHBOARD_PORT),
            script_port: rtde_port - (rtde::RTDE_PORT - rtde::SECONDARY_PORT),
        };
        for pair in query.split('&').filter(|s| !s.is_empty()) {
            let (k, v) = pair
                .split_once('=')
                .ok_or_else(|| format!("robot `{url}`: `{pair}` is not KEY=PORT"))?;
            let v: u16 = v
                .parse()
                .map_err(|_| format!("robot `{url}`: {k}={v} is not a port number"))?;
            match k {
                "dashboard" => t.dashboard_port = v,
                "script" => t.script_port = v,
                _ => {
                    return Err(format!(
                        "robot `{url}`: unknown option `{k}` (known: dashboard, script)"
                    ));
                }
            }
        }
        Ok(t)
    }
}

/// Where `OUTPUTS` keeps the fields read by position.
const SAFETY_MODE: usize = 8;
const RUNTIME_STATE: usize = 9;
const PROGRAM_RUNNING: usize = 11;
const TICK_APPLIED: usize = 12;

/// Fields the driver reads each period.
const OUTPUTS: [&str; 13] = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "actual_TCP_force",
    "actual_digital_input_bits",
    "actual_digital_output_bits",
    "robot_mode",
    "safety_mode",
    "runtime_state",
    "safety_status_bits",
    protocol::RUNNING,
    protocol::TICK_APPLIED,
];

fn input_names() -> Vec<String> {
    let mut names = vec![
        protocol::MODE.to_string(),
        protocol::TICK.to_string(),
        protocol::ZERO_FT.to_string(),
    ];
    names.extend(protocol::TARGET.iter().map(|s| s.to_string()));
    names.push(protocol::FORCE_SELECTION.to_string());
    names.extend(protocol::FORCE_WRENCH.iter().map(|s| s.to_string()));
    names.extend(protocol::FORCE_LIMITS.iter().map(|s| s.to_string()));
    names.push("standard_digital_output_mask".into());
    names.push("standard_digital_output".into());
    names
}

/// Options of the driver.
#[derive(Debug, Clone)]
pub struct UrOptions {
    /// Longest wait for the next state package before the link counts as lost. A UR streams
    /// every 2 ms; ur_rtde waits 2.5 s. 0.1 s is the program's watchdog time: by then the arm
    /// is stopping anyway.
    pub data_timeout: Duration,
    /// Power on and release the brakes from the dashboard if the arm is not RUNNING.
    pub power_up: bool,
    /// The cell this client planned for, `<scenario name> <cart|rack>`: refused with
    /// `RobotError::Mismatch` when a `palletwin serve` behind the address serves another (a
    /// real controller does not say, and is not checked). None: not checked.
    pub cell: Option<String>,
}

impl Default for UrOptions {
    fn default() -> UrOptions {
        UrOptions {
            data_timeout: Duration::from_millis(100),
            power_up: true,
            cell: None,
        }
    }
}

/// How the link kept time, as the driver sees it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Steps run.
    pub steps: u64,
    /// Steps whose command missed its control cycle (the program had not applied it when the
    /// state package was sent).
    pub late_commands: u64,
    /// Control periods skipped between consecutive state packages (the client fell behind).
    pub skipped_periods: u64,
}

/// A UR arm over RTDE.
#[derive(Debug)]
pub struct UrRobot {
    spec: RobotSpec,
    stream: TcpStream,
    addr: SocketAddr,
    framer: Framer,
    outputs: Recipe,
    inputs: Recipe,
    last: Observation,
    last_timestamp: f64,
    first_timestamp: f64,
    tick: i32,
    zero_counter: i32,
    failure: Option<RobotError>,
    options: UrOptions,
    link: LinkStats,
    /// Kept open for the program's lifetime: some controllers end a program whose socket closes.
    _script: Option<TcpStream>,
    /// The dashboard connection, kept for commands during the run.
    dashboard: Option<Dashboard>,
}

fn link(addr: impl std::fmt::Display, what: impl std::fmt::Display) -> RobotError {
    RobotError::Link(format!("RTDE {addr}: {what}"))
}

impl UrRobot {
    /// Connect, set up the recipes, upload and start the control program, and wait for it to
    /// run (5 s).
    pub fn connect(
        model: &RobotModel,
        target: &UrTarget,
        options: UrOptions,
    ) -> Result<UrRobot, RobotError> {
        let spec = robot_spec(model);
        let addr = resolve(&target.host, target.rtde_port)?;
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).map_err(|e| {
            link(
                addr,
                format!("cannot connect: {e} (is the controller, or `palletwin serve`, running?)"),
            )
        })?;
        stream.set_nodelay(true).map_err(|e| link(addr, e))?;
        stream
            .set_read_timeout(Some(Duration::from_secs(2)))
            .map_err(|e| link(addr, e))?;
        let input_names = input_names();
        let mut robot = UrRobot {
            spec,
            _script: None,
            stream,
            addr,
            framer: Framer::new(),
            outputs: Recipe::new(1, &OUTPUTS.map(String::from)).expect("canonical names"),
            inputs: Recipe::new(1, &input_names).expect("canonical names"),
            last: placeholder_observation(),
            last_timestamp: f64::NEG_INFINITY,
            first_timestamp: 0.0,
            tick: 0,
            zero_counter: 0,
            failure: None,
            options,
            link: LinkStats::default(),
            dashboard: None,
        };
        robot.handshake(&input_names)?;
        let mut dashboard = Dashboard::connect(&target.host, target.dashboard_port)?;
        // The dashboard names the arm without its series (`UR10` for the UR10 and the UR10e).
        let family = model.id.to_string().to_uppercase();
        let family = family.trim_end_matches('E');
        let reported = dashboard.command("get robot model")?;
        if reported.trim() != family {
            return Err(RobotError::Mismatch(format!(
                "{}:{}: the controller reports a {}, the scenario's robot is a {}: pick the \
                 scenario of the arm behind this address",
                target.host,
                target.dashboard_port,
                reported.trim(),
                model.id
            )));
        }
        if let Some(expected) = robot.options.cell.clone() {
            let reply = dashboard.command("palletwin cell")?;
            if let Some(served) = reply.trim().strip_prefix("palletwin cell ")
                && served != expected
            {
                return Err(RobotError::Mismatch(format!(
                    "{}:{}: the twin behind this controller holds `{served}`, this run is \
                     `{expected}`: serve the same scenario (`palletwin serve FILE`)",
                    target.host, target.dashboard_port
                )));
            }
        }
        if robot.options.power_up {
            dashboard.power_up(Duration::from_secs(10))?;
        }
        robot.send(&ClientPackage::Start)?;
        match robot.reply()? {
            ServerPackage::Started { accepted: true } => {}
            other => return Err(link(addr, format!("start refused: {other:?}"))),
        }
        let first = robot.receive()?;
        robot.first_timestamp = robot.last_timestamp;
        robot.last = first;
        // Hold still with the current outputs until the program runs.
        let hold = Command::stop(robot.last.digital_outputs);
        robot.send_command(&hold)?;
        let script_addr = resolve(&target.host, target.script_port)?;
        let mut script =
            TcpStream::connect_timeout(&script_addr, Duration::from_secs(2)).map_err(|e| {
                link(
                    script_addr,
                    format!("cannot connect to the script port: {e}"),
                )
            })?;
        script
            .write_all(protocol::CONTROL_SCRIPT.as_bytes())
            .map_err(|e| link(script_addr, format!("program upload failed: {e}")))?;
        robot._script = Some(script);
        let start = Instant::now();
        loop {
            let obs_values = robot.receive_values()?;
            robot.last = robot.observation(&obs_values)?;
            if obs_values[PROGRAM_RUNNING].as_i64() == Some(1) {
                break;
            }
            if start.elapsed() > Duration::from_secs(5) {
                return Err(link(
                    addr,
                    format!(
                        "the control program `{}` did not start within 5 s (robot mode {}): \
                         is the arm in remote control and powered?",
                        protocol::PROGRAM_NAME,
                        dashboard.robot_mode().unwrap_or_default()
                    ),
                ));
            }
            robot.send_command(&hold)?;
        }
        robot
            .stream
            .set_read_timeout(Some(robot.options.data_timeout))
            .map_err(|e| link(addr, e))?;
        robot.dashboard = Some(dashboard);
        Ok(robot)
    }

    /// Send one dashboard command line and return the reply line.
    pub fn dashboard_command(&mut self, line: &str) -> Result<String, RobotError> {
        match self.dashboard.as_mut() {
            Some(d) => d.command(line),
            None => Err(RobotError::Link("no dashboard connection".into())),
        }
    }

    fn handshake(&mut self, input_names: &[String]) -> Result<(), RobotError> {
        let addr = self.addr;
        self.send(&ClientPackage::RequestProtocolVersion(
            rtde::PROTOCOL_VERSION,
        ))?;
        match self.reply()? {
            ServerPackage::ProtocolVersion { accepted: true } => {}
            other => return Err(link(addr, format!("RTDE protocol v2 refused: {other:?}"))),
        }
        self.send(&ClientPackage::GetUrControlVersion)?;
        let version = match self.reply()? {
            ServerPackage::UrControlVersion(v) => v,
            other => return Err(link(addr, format!("no controller version: {other:?}"))),
        };
        let control_hz = 1.0 / self.spec.period;
        let cb3 = version[0] <= 3;
        if cb3 != (control_hz <= 125.0) {
            return Err(RobotError::Mismatch(format!(
                "{addr}: controller {}.{} is {}, but the model {} runs at {control_hz} Hz \
                 ({}): pick the matching robot model in the scenario",
                version[0],
                version[1],
                if cb3 {
                    "a CB3 (125 Hz)"
                } else {
                    "an e-Series (500 Hz)"
                },
                self.spec.model,
                if control_hz <= 125.0 {
                    "CB3"
                } else {
                    "e-Series"
                }
            )));
        }
        self.send(&ClientPackage::SetupOutputs {
            frequency: control_hz,
            names: self.outputs.names.clone(),
        })?;
        match self.reply()? {
            ServerPackage::OutputsSetUp { types, .. } => {
                check_types(addr, &self.outputs.names, &types)?
            }
            other => return Err(link(addr, format!("output setup failed: {other:?}"))),
        }
        self.send(&ClientPackage::SetupInputs {
            names: input_names.to_vec(),
        })?;
        match self.reply()? {
            ServerPackage::InputsSetUp { recipe, types } => {
                check_types(addr, input_names, &types)?;
                self.inputs.id = recipe;
            }
            other => return Err(link(addr, format!("input setup failed: {other:?}"))),
        }
        Ok(())
    }

    fn send(&mut self, p: &ClientPackage) -> Result<(), RobotError> {
        let bytes = p.encode().map_err(|e| link(self.addr, e))?;
        self.stream
            .write_all(&bytes)
            .map_err(|e| link(self.addr, format!("write failed: {e}")))
    }

    fn read_package(&mut self) -> Result<ServerPackage, RobotError> {
        let mut buf = [0u8; 4096];
        loop {
            match self.framer.next_package() {
                Ok(Some((kind, payload))) => {
                    return ServerPackage::decode(kind, &payload).map_err(|e| {
                        link(self.addr, format!("bad package from the controller: {e}"))
                    });
                }
                Ok(None) => {}
                Err(e) => return Err(link(self.addr, e)),
            }
            match self.stream.read(&mut buf) {
                Ok(0) => return Err(link(self.addr, "the controller closed the connection")),
                Ok(n) => self.framer.push(&buf[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Err(link(
                        self.addr,
                        format!(
                            "no data from the controller for {} ms",
                            self.stream
                                .read_timeout()
                                .ok()
                                .flatten()
                                .map_or(0, |d| d.as_millis())
                        ),
                    ));
                }
                Err(e) => return Err(link(self.addr, format!("read failed: {e}"))),
            }
        }
    }

    /// The reply to a setup request: the next package that is not a text message.
    fn reply(&mut self) -> Result<ServerPackage, RobotError> {
        loop {
            match self.read_package()? {
                ServerPackage::TextMessage(_) => continue,
                p => return Ok(p),
            }
        }
    }

    /// The next state package newer than the last (the newest, if several are queued).
    fn receive_values(&mut self) -> Result<Vec<Value>, RobotError> {
        let mut newest: Option<Vec<Value>> = None;
        loop {
            // Block only while nothing new has arrived; then drain what is already buffered.
            if !self.framer.has_package()
                && let Some(values) = newest.take()
            {
                return Ok(values);
            }
            if let ServerPackage::Data { fields, .. } = self.read_package()? {
                let (values, _) = self
                    .outputs
                    .decode(&fields)
                    .map_err(|e| link(self.addr, format!("state package: {e}")))?;
                let t = values[0].as_f64().unwrap_or(f64::NAN);
                if t > self.last_timestamp {
                    self.last_timestamp = t;
                    newest = Some(values);
                }
            }
        }
    }

    fn receive(&mut self) -> Result<Observation, RobotError> {
        let v = self.receive_values()?;
        self.observation(&v)
    }

    fn observation(&self, v: &[Value]) -> Result<Observation, RobotError> {
        let bad = |what: &str| {
            link(
                self.addr,
                format!("state package: {what} has the wrong type"),
            )
        };
        let v6 = |i: usize, what: &str| v[i].as_vector6().ok_or_else(|| bad(what));
        let int = |i: usize, what: &str| v[i].as_i64().ok_or_else(|| bad(what));
        let q = v6(1, "actual_q")?;
        let qd = v6(2, "actual_qd")?;
        let pose = v6(3, "actual_TCP_pose")?;
        let f = v6(4, "actual_TCP_force")?;
        let t = self.last_timestamp - self.first_timestamp;
        let period_ns = self.spec.period_ns();
        Ok(Observation {
            time_ns: (t / self.spec.period).round().max(0.0) as u64 * period_ns,
            q,
            qd,
            base_from_flange: Isometry3::new(
                Vector3::new(pose[0], pose[1], pose[2]),
                Vector3::new(pose[3], pose[4], pose[5]),
            ),
            wrench: Wrench {
                force: Vector3::new(f[0], f[1], f[2]),
                torque: Vector3::new(f[3], f[4], f[5]),
            },
            digital_inputs: (int(5, "actual_digital_input_bits")? & 0xff) as u8,
            digital_outputs: (int(6, "actual_digital_output_bits")? & 0xff) as u8,
            robot_mode: robot_mode(int(7, "robot_mode")?),
            safety_mode: safety_mode(int(8, "safety_mode")?),
        })
    }

    fn send_command(&mut self, command: &Command) -> Result<(), RobotError> {
        let mut force = (0_i32, [0.0; 6], [0.0; 6]);
        let (mode, target) = match command.motion {
            Motion::Servo { q } => (
                protocol::mode::SERVO,
                std::array::from_fn(|i| {
                    q[i].clamp(self.spec.limits[i].lower, self.spec.limits[i].upper)
                }),
            ),
            Motion::Speed { qd } => (
                protocol::mode::SPEED,
                std::array::from_fn(|i| {
                    let v = self.spec.limits[i].velocity;
                    qd[i].clamp(-v, v)
                }),
            ),
            Motion::Stop => (protocol::mode::STOP, self.last.q),
            Motion::Force(f) => {
                let p = &f.base_from_task;
                let r = p.rotation.scaled_axis();
                let t = p.translation.vector;
                force = (
                    (0..6).filter(|&k| f.selection[k]).map(|k| 1 << k).sum(),
                    f.wrench,
                    f.limits.map(f64::abs),
                );
                (protocol::mode::FORCE, [t.x, t.y, t.z, r.x, r.y, r.z])
            }
        };
        self.tick = self.tick.wrapping_add(1);
        let mut values = vec![
            Value::I32(mode),
            Value::I32(self.tick),
            Value::I32(self.zero_counter),
        ];
        values.extend(target.iter().map(|x: &f64| Value::F64(*x)));
        values.push(Value::I32(force.0));
        values.extend(force.1.iter().chain(&force.2).map(|x| Value::F64(*x)));
        values.push(Value::U8(0xff));
        values.push(Value::U8(command.digital_outputs));
        let fields = self
            .inputs
            .encode(&values)
            .map_err(|e| link(self.addr, e))?;
        self.send(&ClientPackage::Data {
            recipe: self.inputs.id,
            fields,
        })
    }

    fn fail(&mut self, e: RobotError) -> RobotError {
        self.failure = Some(e.clone());
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
        e
    }
}

impl UrRobot {
    /// How the link kept time so far.
    pub fn link_stats(&self) -> LinkStats {
        self.link
    }
}

impl Drop for UrRobot {
    fn drop(&mut self) {
        if self.failure.is_none() {
            let hold = Command::stop(self.last.digital_outputs);
            let _ = self.send_command(&hold);
        }
    }
}

impl Robot for UrRobot {
    fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    fn observe(&self) -> Observation {
        self.last.clone()
    }

    fn step(&mut self, command: &Command) -> Result<Observation, RobotError> {
        if let Some(f) = &self.failure {
            return Err(f.clone());
        }
        if !command.is_finite() {
            return Err(RobotError::InvalidCommand(format!(
                "non-finite number in {command:?}"
            )));
        }
        if let Err(e) = self.send_command(command) {
            return Err(self.fail(e));
        }
        let values = match self.receive_values() {
            Ok(v) => v,
            Err(e) => return Err(self.fail(e)),
        };
        let stopped = values[PROGRAM_RUNNING].as_i64() != Some(1)
            || values[RUNTIME_STATE].as_i64() != Some(2);
        // A protective stop stops the program on a UR: the arm holds, and the caller sees the
        // stop in the observation's safety mode rather than a lost link.
        let protective = values[SAFETY_MODE].as_i64() == Some(SafetyMode::ProtectiveStop as i64);
        if stopped && !protective {
            let e = link(
                self.addr,
                format!(
                    "the control program stopped on the controller (runtime_state {}): \
                     watchdog, dashboard stop or power off",
                    values[RUNTIME_STATE].as_i64().unwrap_or(-1)
                ),
            );
            return Err(self.fail(e));
        }
        self.link.steps += 1;
        if values[TICK_APPLIED].as_i64() != Some(i64::from(self.tick)) {
            self.link.late_commands += 1;
        }
        match self.observation(&values) {
            Ok(o) => {
                let period = self.spec.period_ns();
                let advance = o.time_ns.saturating_sub(self.last.time_ns) / period.max(1);
                self.link.skipped_periods += advance.saturating_sub(1);
                self.last = o;
                Ok(self.last.clone())
            }
            Err(e) => Err(self.fail(e)),
        }
    }

    fn zero_ft_sensor(&mut self) -> Result<(), RobotError> {
        // Sent with the next command; the program zeroes before that period's motion.
        self.zero_counter = self.zero_counter.wrapping_add(1);
        Ok(())
    }
}

fn resolve(host: &str, port: u16) -> Result<SocketAddr, RobotError> {
    (host, port)
        .to_socket_addrs()
        .map_err(|e| link(format!("{host}:{port}"), format!("bad address: {e}")))?
        .next()
        .ok_or_else(|| link(format!("{host}:{port}"), "the host has no address"))
}

fn check_types(addr: SocketAddr, names: &[String], types: &[String]) -> Result<(), RobotError> {
    let bad: Vec<String> = names
        .iter()
        .zip(types)
        .filter(|(_, t)| *t == "NOT_FOUND" || *t == "IN_USE")
        .map(|(n, t)| format!("{n} ({t})"))
        .collect();
    if !bad.is_empty() {
        return Err(link(
            addr,
            format!(
                "the controller refused {}: IN_USE means another RTDE client or a fieldbus \
                 (EtherNet/IP, PROFINET, MODBUS) owns the register; NOT_FOUND means the \
                 controller software is too old",
                bad.join(", ")
            ),
        ));
    }
    if types.len() != names.len() {
        return Err(link(
            addr,
            format!(
                "setup reply has {} types for {} names",
                types.len(),
                names.len()
            ),
        ));
    }
    Ok(())
}

fn robot_mode(v: i64) -> RobotMode {
    match v {
        0 => RobotMode::Disconnected,
        1 => RobotMode::ConfirmSafety,
        2 => RobotMode::Booting,
        3 => RobotMode::PowerOff,
        4 => RobotMode::PowerOn,
        5 => RobotMode::Idle,
        6 => RobotMode::Backdrive,
        7 => RobotMode::Running,
        8 => RobotMode::UpdatingFirmware,
        _ => RobotMode::NoController,
    }
}

fn safety_mode(v: i64) -> SafetyMode {
    match v {
        1 => SafetyMode::Normal,
        2 => SafetyMode::Reduced,
        3 => SafetyMode::ProtectiveStop,
        4 => SafetyMode::Recovery,
        5 | 12 | 13 => SafetyMode::SafeguardStop,
        6 => SafetyMode::SystemEmergencyStop,
        7 => SafetyMode::RobotEmergencyStop,
        8 => SafetyMode::Violation,
        _ => SafetyMode::Fault,
    }
}

fn placeholder_observation() -> Observation {
    Observation {
        time_ns: 0,
        q: [0.0; DOF],
        qd: [0.0; DOF],
        base_from_flange: Isometry3::identity(),
        wrench: Wrench::default(),
        digital_inputs: 0,
        digital_outputs: 0,
        robot_mode: RobotMode::Disconnected,
        safety_mode: SafetyMode::Normal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positional_fields_name_what_they_read() {
        assert_eq!(OUTPUTS[SAFETY_MODE], "safety_mode");
        assert_eq!(OUTPUTS[RUNTIME_STATE], "runtime_state");
        assert_eq!(OUTPUTS[PROGRAM_RUNNING], protocol::RUNNING);
        assert_eq!(OUTPUTS[TICK_APPLIED], protocol::TICK_APPLIED);
    }

    #[test]
    fn targets_parse_with_ur_defaults_and_shifted_ports() {
        let t = UrTarget::parse("rtde://192.168.1.10").unwrap();
        assert_eq!(
            (t.rtde_port, t.dashboard_port, t.script_port),
            (30004, 29999, 30002)
        );
        let t = UrTarget::parse("rtde://127.0.0.1:40004").unwrap();
        assert_eq!(
            (
                t.host.as_str(),
                t.rtde_port,
                t.dashboard_port,
                t.script_port
            ),
            ("127.0.0.1", 40004, 39999, 40002)
        );
        let t = UrTarget::parse("rtde://localhost:40004?dashboard=1234&script=4321").unwrap();
        assert_eq!((t.dashboard_port, t.script_port), (1234, 4321));
        for bad in [
            "tcp://x",
            "rtde://",
            "rtde://h:99999",
            "rtde://h:x",
            "rtde://h?foo=1",
            "rtde://h?dashboard",
        ] {
            let e = UrTarget::parse(bad).unwrap_err();
            assert!(
                e.contains("rtde") || e.contains("port") || e.contains("KEY"),
                "{bad}: {e}"
            );
        }
    }
}
