//! Skills: the small steps an episode is composed of (follow a planned path, switch the vacuum,
//! wait for the part-present input, press onto a face, lower a load until it rests, drive the
//! mobile base), run one after
//! the other by a [`Sequence`]. Written against `Robot` observations and commands only.

use nalgebra::{Isometry3, Translation3, Vector3};

use plan::{JointPath, Limits, time_parameterize};
use robots::{Command, Joints, Observation, RobotModel};

use crate::follow::FollowTrajectory;
use crate::motion::{CartesianMove, Step};

/// Joint resolution of the time parameterization for execution (rad). The timed trajectory is
/// piecewise linear, its speed stepping at every state by up to a * T (T the segment's
/// duration, long at low speeds), which an acceleration-limited arm follows a * T^2 / 2 behind:
/// 0.01 rad (the planner's resolution) left 0.02 rad of tracking error on a UR10e, 0.001 rad
/// leaves well under a milliradian (control/tests/follow.rs).
pub const TIMING_RESOLUTION: f64 = 0.001;

/// A planned joint path, timed when the skill starts: from the arm's actual state, so a path
/// planned from a state the arm stopped just short of (an approach cut short by the seal)
/// starts where the arm is.
#[derive(Debug, Clone, PartialEq)]
pub struct PathMove {
    path: JointPath,
    limits: Limits,
    until_input: Option<u8>,
    requires_input: Option<u8>,
    follow: Option<FollowTrajectory>,
}

impl PathMove {
    /// Follow `path` within `limits` (the arm's, or scaled down like a speed slider).
    pub fn new(path: JointPath, limits: Limits) -> PathMove {
        PathMove {
            path,
            limits,
            until_input: None,
            requires_input: None,
            follow: None,
        }
    }

    /// Stop early, at rest, once digital input `k` reads high.
    pub fn until_input(mut self, k: u8) -> PathMove {
        self.until_input = Some(k);
        self
    }

    /// Fail when digital input `k` reads low.
    pub fn requiring_input(mut self, k: u8) -> PathMove {
        self.requires_input = Some(k);
        self
    }

    /// The digital input the move needs high, if any.
    pub fn required_input(&self) -> Option<u8> {
        self.requires_input
    }

    /// The command for this period: the path is timed from `obs` on the first call.
    pub fn update(&mut self, obs: &Observation, outputs: u8, period: f64) -> Step {
        if self.follow.is_none() {
            let mut waypoints = self.path.waypoints.clone();
            // Start from where the arm is: replace a first state it is close to, else join it.
            match waypoints.first() {
                Some(first) if joint_gap(first, &obs.q) < 0.02 => waypoints[0] = obs.q,
                _ => waypoints.insert(0, obs.q),
            }
            let path = JointPath { waypoints };
            let limits = crate::follow::executable_limits(&self.limits);
            let trajectory = match time_parameterize(&path, &limits, TIMING_RESOLUTION) {
                Ok(t) => t,
                Err(e) => return Step::Failed(format!("the planned path cannot be timed: {e}")),
            };
            let mut f = FollowTrajectory::new(trajectory);
            if let Some(k) = self.until_input {
                f = f.until_input(k);
            }
            if let Some(k) = self.requires_input {
                f = f.requiring_input(k);
            }
            self.follow = Some(f);
        }
        match self.follow.as_mut() {
            Some(f) => f.update(obs, outputs, period),
            None => Step::Failed("no trajectory".into()),
        }
    }
}

fn joint_gap(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Lower the held load straight down until it rests on something, read on the force-torque
/// sensor: a place onto a surface the arm does not release over (a box let go above its
/// deposit falls, and lands where the fall takes it). The arm holds still for `settle`
/// seconds and takes the mean force along the vertical over the second half as the load's
/// tare, then lowers the flange by up to `depth` along `down` (smoothstep-timed, so the load
/// is not jerked), and stops once the mean of the last [`GuardedLower::WINDOW`] readings
/// departs from the tare by `threshold`. A robot without a force sensor (the kinematic
/// backend reports a zero wrench) lowers the whole depth.
#[derive(Debug, Clone, PartialEq)]
pub struct GuardedLower {
    model: Box<RobotModel>,
    down: Vector3<f64>,
    depth: f64,
    peak_speed: f64,
    settle: f64,
    threshold: f64,
    since: Option<f64>,
    /// Sum and count of the readings taken for the tare.
    tare: (f64, usize),
    line: Option<(CartesianMove, f64)>,
    recent: Vec<f64>,
    touched: Option<f64>,
}

impl GuardedLower {
    /// Readings averaged for the contact test: 4 periods bring the sensor's 1.7 N noise
    /// (`sim::ft`) to 0.8 N.
    pub const WINDOW: usize = 4;
    /// Share of the tare the surface must take before the load counts as resting: a box that
    /// hangs tilted on its cup meets the surface with one edge first, and let go there it
    /// tips flat by itself, landing where the tipping takes it.
    pub const REST_SHARE: f64 = 0.7;

    /// Lower by up to `depth` (m) along `down` (a unit vector, base frame), peak speed
    /// `peak_speed` (m/s), after `settle` s at rest; contact is a change of `threshold` N.
    pub fn new(
        model: RobotModel,
        down: Vector3<f64>,
        depth: f64,
        peak_speed: f64,
        settle: f64,
        threshold: f64,
    ) -> GuardedLower {
        GuardedLower {
            model: Box::new(model),
            down: down.try_normalize(1e-12).unwrap_or_else(|| -Vector3::z()),
            depth,
            peak_speed,
            settle,
            threshold,
            since: None,
            tare: (0.0, 0),
            line: None,
            recent: Vec::new(),
            touched: None,
        }
    }

    /// How far the flange had gone down when the load was felt resting (m); None before, or
    /// when it never was.
    pub fn touched_at(&self) -> Option<f64> {
        self.touched
    }

    /// The command for this period, or `Done` once the load rests (or the depth is used up).
    pub fn update(&mut self, obs: &Observation, outputs: u8) -> Step {
        let t = obs.time();
        let up_force = -obs.wrench.force.dot(&self.down);
        let t0 = *self.since.get_or_insert(t);
        let Some((line, tare)) = self.line.as_mut() else {
            if t - t0 < self.settle {
                if t - t0 >= self.settle / 2.0 {
                    self.tare.0 += up_force;
                    self.tare.1 += 1;
                }
                return Step::Command(Command::stop(outputs));
            }
            let tare = match self.tare {
                (_, 0) => up_force,
                (sum, n) => sum / n as f64,
            };
            let end = Translation3::from(self.down * self.depth) * obs.base_from_flange;
            let line = CartesianMove::eased(obs.base_from_flange, end, self.peak_speed);
            self.line = Some((line, tare));
            return self.update(obs, outputs);
        };
        self.recent.push(up_force);
        if self.recent.len() > Self::WINDOW {
            self.recent.remove(0);
        }
        let mean = self.recent.iter().sum::<f64>() / self.recent.len() as f64;
        let threshold = self.threshold.max(Self::REST_SHARE * tare.abs());
        if self.recent.len() == Self::WINDOW && (mean - *tare).abs() > threshold {
            let start = line.pose_at(0.0).translation.vector;
            self.touched = Some((obs.base_from_flange.translation.vector - start).dot(&self.down));
            return Step::Done;
        }
        line.update(&self.model, obs, outputs)
    }
}

/// One step of an episode.
#[derive(Debug, Clone, PartialEq)]
pub enum Skill {
    /// Follow a planned path.
    Move(PathMove),
    /// Set the standard digital outputs (DO0 vacuum, DO1 blow-off); takes no time.
    Outputs(u8),
    /// Hold still for `seconds`.
    Dwell {
        /// How long (s).
        seconds: f64,
        /// When it started.
        since: Option<f64>,
    },
    /// Hold still until digital input `input` reads high; fail after `timeout` seconds.
    WaitInput {
        /// The input (`robots::io`).
        input: u8,
        /// Longest wait (s).
        timeout: f64,
        /// What failing means, for the report.
        failure: String,
        /// When it started.
        since: Option<f64>,
    },
    /// Press the TCP along its own z by `depth` (m) at `speed` (m/s), ending early when
    /// digital input `input` reads high: the last millimetres onto a face until the vacuum
    /// reports the part.
    Press {
        /// The arm, for the straight line's IK.
        model: Box<RobotModel>,
        /// The gripper's `flange_from_tcp`.
        flange_from_tcp: Isometry3<f64>,
        /// How far past the planned contact (m).
        depth: f64,
        /// Speed (m/s).
        speed: f64,
        /// The input that ends it.
        input: u8,
        /// The line, from where the press starts.
        line: Option<CartesianMove>,
    },
    /// Lower the held load until it rests ([`GuardedLower`]).
    Lower(GuardedLower),
    /// Drive the mobile base to `world_from_mobile_base` with the arm held still.
    DriveBase {
        /// The goal.
        world_from_mobile_base: Isometry3<f64>,
        /// Asked for already.
        sent: bool,
    },
}

impl Skill {
    /// A short name for logs.
    pub fn name(&self) -> &'static str {
        match self {
            Skill::Move(_) => "move",
            Skill::Outputs(_) => "outputs",
            Skill::Dwell { .. } => "dwell",
            Skill::WaitInput { .. } => "wait-input",
            Skill::Press { .. } => "press",
            Skill::Lower(_) => "lower",
            Skill::DriveBase { .. } => "drive-base",
        }
    }

    /// The step for this period; `outputs` is the state of the digital outputs the sequence
    /// keeps, which `Outputs` changes.
    pub fn update(&mut self, obs: &Observation, outputs: &mut u8, period: f64) -> Step {
        let t = obs.time();
        match self {
            Skill::Move(m) => m.update(obs, *outputs, period),
            Skill::Outputs(o) => {
                *outputs = *o;
                Step::Done
            }
            Skill::Dwell { seconds, since } => {
                let t0 = *since.get_or_insert(t);
                if t - t0 >= *seconds {
                    Step::Done
                } else {
                    Step::Command(Command::stop(*outputs))
                }
            }
            Skill::WaitInput {
                input,
                timeout,
                failure,
                since,
            } => {
                let t0 = *since.get_or_insert(t);
                if obs.input(*input) {
                    Step::Done
                } else if t - t0 > *timeout {
                    Step::Failed(failure.clone())
                } else {
                    Step::Command(Command::stop(*outputs))
                }
            }
            Skill::Press {
                model,
                flange_from_tcp,
                depth,
                speed,
                input,
                line,
            } => {
                if obs.input(*input) {
                    return Step::Done;
                }
                let mv = line.get_or_insert_with(|| {
                    let end = obs.base_from_flange
                        * *flange_from_tcp
                        * Isometry3::translation(0.0, 0.0, *depth)
                        * flange_from_tcp.inverse();
                    CartesianMove::new(obs.base_from_flange, end, *speed)
                });
                mv.update(model, obs, *outputs)
            }
            Skill::Lower(l) => l.update(obs, *outputs),
            Skill::DriveBase {
                world_from_mobile_base,
                sent,
            } => {
                if *sent {
                    Step::Done
                } else {
                    *sent = true;
                    Step::DriveBase(*world_from_mobile_base)
                }
            }
        }
    }
}

/// Skills run in order; the first failure ends the sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    skills: Vec<(String, Skill)>,
    next: usize,
    started: bool,
    outputs: u8,
    log: Vec<(f64, String)>,
}

impl Sequence {
    /// A sequence starting with digital outputs `outputs`.
    pub fn new(outputs: u8) -> Sequence {
        Sequence {
            skills: Vec::new(),
            next: 0,
            started: false,
            outputs,
            log: Vec::new(),
        }
    }

    /// Append `skill`, labelled `label` in the log.
    pub fn then(mut self, label: impl Into<String>, skill: Skill) -> Sequence {
        self.skills.push((label.into(), skill));
        self
    }

    /// The skill running (or that failed) with its label, if any.
    pub fn current(&self) -> Option<(&str, &Skill)> {
        self.skills.get(self.next).map(|(l, s)| (l.as_str(), s))
    }

    /// How many skills have finished (the index of the running one).
    pub fn finished(&self) -> usize {
        self.next
    }

    /// How many skills it holds.
    pub fn len(&self) -> usize {
        self.skills.len()
    }

    /// Whether it holds no skill.
    pub fn is_empty(&self) -> bool {
        self.skills.is_empty()
    }

    /// Skill starts with their times (s).
    pub fn log(&self) -> &[(f64, String)] {
        &self.log
    }

    /// The step for this period: the running skill's, `Done` after the last one, or the first
    /// failure (`current` then names the skill that failed).
    pub fn update(&mut self, obs: &Observation, period: f64) -> Step {
        loop {
            let Some((label, skill)) = self.skills.get_mut(self.next) else {
                return Step::Done;
            };
            if !self.started {
                self.started = true;
                self.log.push((obs.time(), label.clone()));
            }
            match skill.update(obs, &mut self.outputs, period) {
                Step::Done => {
                    self.next += 1;
                    self.started = false;
                }
                other => return other,
            }
        }
    }
}
