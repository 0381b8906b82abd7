//! Depalletization of a rack (thesis §1.3.2) executed on a robot: the mobile base drives from
//! its parking pose to its placement, and box after box `plan::depal` plans the extraction
//! (grasp side, approach, retreat, level transport to the deposit spot) which the skills then
//! execute: follow the pick path, vacuum on, approach until DI1 (part present), press the last
//! millimetres if needed, check DI1 before lifting, retreat and carry with DI1 watched, lower
//! the box onto the deposit until the force-torque sensor feels it rest, blow off, then a
//! planned move back to the ready pose. Under CP-centered the base
//! drives to each box's placement with the arm at the ready pose.
//!
//! The controller sees only observations: what it knows of the boxes is the scene it was
//! given and what DI1 tells it. A box the gripper never sealed on is put back in the plan's
//! scene (it is still there); a box lost on the way stays out of it (it left the pallet).

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use plan::depal::{DepalCell, DepalState};
use plan::{JointPath, Limits};
use robots::{Joints, Observation, io};

use crate::motion::{Routine, Step};
use crate::skill::{GuardedLower, PathMove, Sequence, Skill};

/// Speed scales (a speed slider on the arm's limits: speeds times s, accelerations times s^2)
/// of the parts of an extraction. Choices, not calibrated: slow near the boxes, and a carry
/// that a single vacuum pad holds through.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DepalSpeeds {
    /// Moves with nothing held (to the pre-grasp, back to the ready pose).
    pub free: f64,
    /// The straight approach onto the face.
    pub approach: f64,
    /// The straight retreat with the box, out of its slot.
    pub retreat: f64,
    /// The level transport to the deposit spot.
    pub carry: f64,
}

impl Default for DepalSpeeds {
    fn default() -> Self {
        DepalSpeeds {
            free: 1.0,
            approach: 0.2,
            retreat: 0.3,
            carry: 0.5,
        }
    }
}

/// How one box's attempt ended, as the controller knows it (DI1 and its own plan).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AttemptOutcome {
    /// Carried to the deposit spot and blown off.
    Released,
    /// DI1 never rose on the face: the box stayed, it goes back into the plan's scene.
    SealNotFormed,
    /// DI1 fell during the retreat or the carry.
    LostInTransport,
    /// The episode ended during the attempt.
    Aborted,
}

impl AttemptOutcome {
    /// The name used in reports (`released`, `seal_not_formed`, ...), as serialized.
    pub fn as_str(self) -> &'static str {
        match self {
            AttemptOutcome::Released => "released",
            AttemptOutcome::SealNotFormed => "seal_not_formed",
            AttemptOutcome::LostInTransport => "lost_in_transport",
            AttemptOutcome::Aborted => "aborted",
        }
    }
}

/// One box the planner extracted and the robot then handled.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoxAttempt {
    /// The box.
    pub name: String,
    /// Grasped face (`top`, `front`, `left`, `right`).
    pub side: String,
    /// Wall time of its planning (s).
    pub planning_time_s: f64,
    /// Simulated time its execution started (s).
    pub started_s: f64,
    /// Simulated time the arm was back at the ready pose (s); None if it never was.
    pub finished_s: Option<f64>,
    /// How it ended.
    pub outcome: AttemptOutcome,
}

/// A path the controller planned, for a viewer: the TCP through its waypoints (world).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedTcp {
    /// What it is (`rack/27 pick`).
    pub label: String,
    /// TCP positions (world, m).
    pub points: Vec<Vector3<f64>>,
}

#[derive(Debug)]
enum Stage {
    /// Plan the next box.
    Plan,
    /// Executing the extraction of attempt `k`.
    Extract(usize),
    /// Back to the ready pose after attempt `k` (None: the first move); backing off the face
    /// by `leave` first.
    Return(Option<usize>, f64),
    Finished,
}

/// Depalletize the rack of a `DepalCell` on whatever robot the observations come from.
#[derive(Debug)]
pub struct Depalletize {
    cell: DepalCell,
    state: DepalState,
    home: Joints,
    limits: Limits,
    speeds: DepalSpeeds,
    period: f64,
    /// Where the controller has driven the base (it starts parked).
    world_from_mobile_base: Isometry3<f64>,
    stage: Stage,
    sequence: Option<Sequence>,
    attempts: Vec<BoxAttempt>,
    log: Vec<(f64, String)>,
    plans: Vec<PlannedTcp>,
    seed: u64,
}

/// Longest wait for DI1 on the face (s).
const SEAL_TIMEOUT: f64 = 1.5;
/// Press past the planned contact when DI1 has not risen at its end (m), and how fast (m/s).
const PRESS_DEPTH: f64 = 0.008;
const PRESS_SPEED: f64 = 0.02;
/// Blow-off time at the deposit before the vacuum is switched off (s).
const RELEASE_TIME: f64 = 0.5;
/// The guarded lowering onto the deposit (`skill::GuardedLower`): how far past the planned
/// release height it may go (m), its peak speed (m/s), the settle before it (s) and the force
/// change read as the box resting (N: 3 sigma of one sensor sample, 6 sigma of the mean of
/// four; a 2 kg box weighs 19.6 N). Choices, not calibrated.
const LOWER_PAST: f64 = 0.015;
const LOWER_SPEED: f64 = 0.05;
const LOWER_SETTLE: f64 = 0.3;
const CONTACT_FORCE: f64 = 5.0;

impl Depalletize {
    /// A controller for `cell`, the base parked at `world_from_parking`, the arm's control
    /// period `period` (s). Fails when the cell has no collision-free ready pose or the arm's
    /// limits are unusable.
    pub fn new(
        cell: DepalCell,
        world_from_parking: Isometry3<f64>,
        period: f64,
        speeds: DepalSpeeds,
    ) -> Result<Depalletize, String> {
        let home = cell
            .home()
            .ok_or("no collision-free ready pose in this rack cell: nothing can be planned")?;
        let limits = Limits::of(&cell.robot).map_err(|e| e.to_string())?;
        let state = cell.start();
        let seed = cell.spec.seed();
        Ok(Depalletize {
            cell,
            state,
            home,
            limits,
            speeds,
            period,
            world_from_mobile_base: world_from_parking,
            // First to the ready pose, where the base is parked.
            stage: Stage::Return(None, 0.0),
            sequence: None,
            attempts: Vec::new(),
            log: Vec::new(),
            plans: Vec::new(),
            seed,
        })
    }

    /// The planning cell.
    pub fn cell(&self) -> &DepalCell {
        &self.cell
    }

    /// Boxes attempted so far, in order.
    pub fn attempts(&self) -> &[BoxAttempt] {
        &self.attempts
    }

    /// The box being worked on, if any: the gripper may touch it.
    pub fn current_box(&self) -> Option<&str> {
        match self.stage {
            Stage::Extract(k) | Stage::Return(Some(k), _) => {
                self.attempts.get(k).map(|a| a.name.as_str())
            }
            _ => None,
        }
    }

    /// Paths planned since the last call, for a viewer.
    pub fn take_plans(&mut self) -> Vec<PlannedTcp> {
        std::mem::take(&mut self.plans)
    }

    /// Skill starts with their times (s), the running sequence's included.
    pub fn log(&self) -> Vec<(f64, String)> {
        let mut log = self.log.clone();
        if let Some(seq) = &self.sequence {
            log.extend(seq.log().iter().cloned());
        }
        log
    }

    fn scaled(&self, s: f64) -> Limits {
        self.limits.scaled(s, s * s).unwrap_or(self.limits)
    }

    fn record_plan(&mut self, label: String, path: &JointPath, world_from_base: Isometry3<f64>) {
        let flange_from_tcp = self.cell.gripper.flange_from_tcp;
        let points = path
            .waypoints
            .iter()
            .map(|q| {
                (world_from_base * self.cell.robot.flange_pose(q) * flange_from_tcp)
                    .translation
                    .vector
            })
            .collect();
        self.plans.push(PlannedTcp { label, points });
    }

    fn world_from_robot_base(&self) -> Isometry3<f64> {
        self.cell
            .world_from_robot_base(&self.world_from_mobile_base)
    }

    /// The sequence that brings the arm back to the ready pose from `q`.
    fn return_sequence(
        &mut self,
        q: &Joints,
        leave: f64,
        label: String,
    ) -> Result<Sequence, String> {
        let seed = self.seed ^ (self.attempts.len() as u64).wrapping_mul(0x5851_f42d_4c95_7f2d);
        let base = self.world_from_mobile_base;
        // A box the gripper failed to seal on is still under it: the back-off leaves it.
        let touching = self
            .attempts
            .last()
            .filter(|a| a.outcome == AttemptOutcome::SealNotFormed)
            .and_then(|a| self.cell.box_index(&a.name));
        let path = self
            .cell
            .free_path(&self.state, &base, q, &self.home, leave, touching, seed)
            .or_else(|first| {
                if leave > 0.0 {
                    self.cell
                        .free_path(&self.state, &base, q, &self.home, 0.0, None, seed)
                } else {
                    Err(first)
                }
            })
            .map_err(|e| format!("no collision-free path back to the ready pose: {e}"))?;
        let wfb = self.world_from_robot_base();
        self.record_plan(label.clone(), &path, wfb);
        Ok(Sequence::new(0).then(
            label,
            Skill::Move(PathMove::new(path, self.scaled(self.speeds.free))),
        ))
    }

    /// Plan the next box and the sequence that extracts it; None when the pipeline is done.
    fn plan_next(&mut self, t: f64) -> Option<Sequence> {
        let record = self.cell.next_extraction(&mut self.state)?.clone();
        let e = &record.extraction;
        let world_from_mobile_base = self.cell.world_from_mobile_base(&e.world_from_base);
        let name = record.name.clone();
        let mut seq = Sequence::new(0);
        let moved = (world_from_mobile_base.translation.vector
            - self.world_from_mobile_base.translation.vector)
            .norm();
        if moved > 1e-6 {
            seq = seq.then(
                format!("{name} base"),
                Skill::DriveBase {
                    world_from_mobile_base,
                    sent: false,
                },
            );
            self.world_from_mobile_base = world_from_mobile_base;
        }
        for (label, path) in e.segments() {
            self.record_plan(format!("{name} {label}"), path, e.world_from_base);
        }
        let free = self.scaled(self.speeds.free);
        let approach = self.scaled(self.speeds.approach);
        let retreat = self.scaled(self.speeds.retreat);
        let carry = self.scaled(self.speeds.carry);
        let down_in_base = e.world_from_base.rotation.inverse() * -Vector3::z();
        let lower = GuardedLower::new(
            self.cell.robot.clone(),
            down_in_base,
            self.cell.options().deposit_clearance + LOWER_PAST,
            LOWER_SPEED,
            LOWER_SETTLE,
            CONTACT_FORCE,
        );
        seq = seq
            .then(
                format!("{name} pick"),
                Skill::Move(PathMove::new(e.pick.clone(), free)),
            )
            .then(
                format!("{name} vacuum on"),
                Skill::Outputs(1 << io::DO_VACUUM_ON),
            )
            .then(
                format!("{name} approach"),
                Skill::Move(
                    PathMove::new(e.approach.clone(), approach).until_input(io::DI_PART_PRESENT),
                ),
            )
            .then(
                format!("{name} press"),
                Skill::Press {
                    model: Box::new(self.cell.robot.clone()),
                    flange_from_tcp: self.cell.gripper.flange_from_tcp,
                    depth: PRESS_DEPTH,
                    speed: PRESS_SPEED,
                    input: io::DI_PART_PRESENT,
                    line: None,
                },
            )
            .then(
                format!("{name} seal"),
                Skill::WaitInput {
                    input: io::DI_PART_PRESENT,
                    timeout: SEAL_TIMEOUT,
                    failure: "no vacuum on the box (DI1 never rose)".into(),
                    since: None,
                },
            )
            .then(
                format!("{name} retreat"),
                Skill::Move(
                    PathMove::new(e.retreat.clone(), retreat).requiring_input(io::DI_PART_PRESENT),
                ),
            )
            .then(
                format!("{name} transport"),
                Skill::Move(
                    PathMove::new(e.transport.clone(), carry).requiring_input(io::DI_PART_PRESENT),
                ),
            )
            .then(format!("{name} lower"), Skill::Lower(lower))
            .then(
                format!("{name} blow off"),
                Skill::Outputs(1 << io::DO_BLOW_OFF),
            )
            .then(
                format!("{name} release"),
                Skill::Dwell {
                    seconds: RELEASE_TIME,
                    since: None,
                },
            )
            .then(format!("{name} vacuum off"), Skill::Outputs(0));
        self.attempts.push(BoxAttempt {
            name,
            side: record.side.as_str().to_string(),
            planning_time_s: record.planning_time_s,
            started_s: t,
            finished_s: None,
            outcome: AttemptOutcome::Aborted,
        });
        Some(seq)
    }

    /// The step for this period.
    pub fn update(&mut self, obs: &Observation) -> Step {
        let t = obs.time();
        loop {
            if let Some(seq) = self.sequence.as_mut() {
                let step = seq.update(obs, self.period);
                if matches!(step, Step::Done | Step::Failed(_)) {
                    self.log.extend(seq.log().iter().cloned());
                }
                match step {
                    Step::Done => {
                        self.sequence = None;
                        self.stage = match self.stage {
                            Stage::Plan | Stage::Finished => Stage::Plan,
                            Stage::Extract(k) => {
                                self.attempts[k].outcome = AttemptOutcome::Released;
                                Stage::Return(Some(k), self.cell.options().standoff)
                            }
                            Stage::Return(Some(k), _) => {
                                self.attempts[k].finished_s = Some(t);
                                Stage::Plan
                            }
                            Stage::Return(None, _) => Stage::Plan,
                        };
                        continue;
                    }
                    Step::Failed(why) => {
                        let (label, skill) = match seq.current() {
                            Some((label, skill)) => (label.to_string(), Some(skill.clone())),
                            None => (String::new(), None),
                        };
                        self.sequence = None;
                        let Stage::Extract(k) = self.stage else {
                            return Step::Failed(format!("{label}: {why}"));
                        };
                        // A box that never sealed is still in place; one that the gripper
                        // held and now does not is lost. Anything else ends the episode.
                        let part_present = obs.input(io::DI_PART_PRESENT);
                        self.attempts[k].outcome = match skill {
                            Some(Skill::WaitInput { .. }) => {
                                if let Some(i) = self.cell.box_index(&self.attempts[k].name) {
                                    self.state.restore(i);
                                }
                                AttemptOutcome::SealNotFormed
                            }
                            Some(Skill::Move(m))
                                if m.required_input() == Some(io::DI_PART_PRESENT)
                                    && !part_present =>
                            {
                                AttemptOutcome::LostInTransport
                            }
                            _ => return Step::Failed(format!("{label}: {why}")),
                        };
                        self.log.push((t, format!("{label} failed: {why}")));
                        // Vacuum off, and back off along the tool before the way back: the
                        // gripper is on the face, or where it lost the box, next to the load
                        // (the way back falls back to no back-off when the line is blocked).
                        self.stage = Stage::Return(Some(k), self.cell.options().standoff);
                        continue;
                    }
                    other => return other,
                }
            }
            match self.stage {
                Stage::Plan => match self.plan_next(t) {
                    Some(seq) => {
                        self.stage = Stage::Extract(self.attempts.len() - 1);
                        self.sequence = Some(seq);
                        // Planning took wall time: on a real-time link `obs` is stale by now,
                        // and a trajectory timed from it would start behind the arm.
                        return Step::Command(robots::Command::stop(0));
                    }
                    None => {
                        self.stage = Stage::Finished;
                        return Step::Done;
                    }
                },
                Stage::Return(k, leave) => {
                    // A move cut short (a lost box) leaves the arm moving: stop it before the
                    // way back is planned from where it is.
                    if obs.qd.iter().any(|v| v.abs() > 1e-3) {
                        return Step::Command(robots::Command::stop(0));
                    }
                    let label = match k {
                        Some(k) => format!("{} return", self.attempts[k].name),
                        None => "ready pose".into(),
                    };
                    match self.return_sequence(&obs.q, leave, label) {
                        Ok(seq) => {
                            self.sequence = Some(seq);
                            // As after planning a box: start from a fresh observation.
                            return Step::Command(robots::Command::stop(0));
                        }
                        Err(why) => return Step::Failed(why),
                    }
                }
                Stage::Extract(_) => {
                    return Step::Failed("internal: an extraction without its sequence".into());
                }
                Stage::Finished => return Step::Done,
            }
        }
    }
}

impl Routine for Depalletize {
    fn update(&mut self, obs: &Observation) -> Step {
        Depalletize::update(self, obs)
    }

    fn name(&self) -> &'static str {
        "depalletize"
    }
}
