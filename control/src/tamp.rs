//! Executing a TAMP solution (thesis ch. 2) on a robot: each solved action's joint path is
//! followed with the trajectory follower, its straight approach slowly and until the vacuum
//! reports the part; a pick switches the vacuum on and waits for DI1 (part present), a place
//! blows the object off. Written against `Robot` observations and commands only.

use nalgebra::Translation3;

use plan::tamp::{ActionKind, Domain, SolvedAction};
use plan::{JointPath, Limits};
use robots::{IkOptions, Joints, Observation, io};
use world::tamp::PLACE_CLEARANCE;

use crate::depal::{DepalSpeeds, PlannedTcp};
use crate::motion::{Routine, Step};
use crate::skill::{PathMove, Sequence, Skill};

/// Longest wait for DI1 on the face (s).
const SEAL_TIMEOUT: f64 = 1.5;
/// Press past the planned contact when DI1 has not risen at the approach's end (m), and how
/// fast (m/s): the plan's contact is exact, the arm stops within a millimetre of it.
const PRESS_DEPTH: f64 = 0.008;
const PRESS_SPEED: f64 = 0.02;
/// Blow-off time after a place before the vacuum is switched off (s).
const RELEASE_TIME: f64 = 0.3;

/// One action of the plan as executed: its name and whether it picks or places.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecutedAction {
    /// The action's name in the domain (`pick(O1, top, start)`).
    pub name: String,
    /// Pick (true) or place.
    pub pick: bool,
    /// The object it handles.
    pub object: String,
    /// The number of skills in the sequence up to and including this action's last.
    skills_through: usize,
}

/// Execute a TAMP solution: the actions in order, then a retreat from the last place.
#[derive(Debug)]
pub struct ExecuteTampPlan {
    sequence: Sequence,
    period: f64,
    actions: Vec<ExecutedAction>,
    plans: Vec<PlannedTcp>,
}

impl ExecuteTampPlan {
    /// The executor of `solution` (planned in `domain`) at control period `period` (s) and
    /// `speeds` (fractions of the arm's limits). Fails when the arm's limits are unusable or
    /// the solution is empty.
    pub fn new(
        domain: &Domain,
        solution: &[SolvedAction],
        period: f64,
        speeds: DepalSpeeds,
    ) -> Result<ExecuteTampPlan, String> {
        if solution.is_empty() {
            return Err("the TAMP solution has no action".into());
        }
        let limits = Limits::of(&domain.robot).map_err(|e| e.to_string())?;
        let scaled = |s: f64| limits.scaled(s, s * s).unwrap_or(limits);
        let (free, approach, carry) = (
            scaled(speeds.free),
            scaled(speeds.approach),
            scaled(speeds.carry),
        );
        let world_from_base = domain.problem.world_from_base;
        let flange_from_tcp = domain.gripper.flange_from_tcp;
        let tcp_polyline = |path: &[Joints]| {
            path.iter()
                .map(|q| {
                    (world_from_base * domain.robot.flange_pose(q) * flange_from_tcp)
                        .translation
                        .vector
                })
                .collect()
        };
        let mut seq = Sequence::new(0);
        let mut actions = Vec::new();
        let mut plans = Vec::new();
        let mut last_line: Vec<Joints> = Vec::new();
        for solved in solution {
            let action = domain
                .actions
                .get(solved.action)
                .ok_or_else(|| format!("action {} is not in the domain", solved.action))?;
            let object = domain.problem.objects[action.object].name.clone();
            let name = solved.name.clone();
            let (transit, line) = split_approach(&solved.path, &action.approach.line);
            // The last word names the viewer's entity: one per action, so the whole plan
            // shows at once.
            plans.push(PlannedTcp {
                label: format!("{name} action{}", actions.len() + 1),
                points: tcp_polyline(&solved.path),
            });
            let pick = matches!(action.kind, ActionKind::Pick);
            // The planner models every object PLACE_CLEARANCE above its support, where a real
            // one rests on it: grasp it that much lower, so that it is held where the plan
            // holds it (a side grasp held 4 mm low drags its bottom over the table while it
            // is slid into place).
            let lowered;
            let line = if pick {
                lowered = shifted_down(domain, line, PLACE_CLEARANCE);
                lowered.as_deref().unwrap_or(line)
            } else {
                line
            };
            if pick {
                seq = seq
                    .then(
                        format!("{name}: to the pre-grasp"),
                        Skill::Move(PathMove::new(path(transit), free)),
                    )
                    .then(
                        format!("{name}: vacuum on"),
                        Skill::Outputs(1 << io::DO_VACUUM_ON),
                    )
                    .then(
                        format!("{name}: approach"),
                        Skill::Move(
                            PathMove::new(path(line), approach).until_input(io::DI_PART_PRESENT),
                        ),
                    )
                    .then(
                        format!("{name}: press"),
                        Skill::Press {
                            model: Box::new(domain.robot.clone()),
                            flange_from_tcp,
                            depth: PRESS_DEPTH,
                            speed: PRESS_SPEED,
                            input: io::DI_PART_PRESENT,
                            line: None,
                        },
                    )
                    .then(
                        format!("{name}: seal"),
                        Skill::WaitInput {
                            input: io::DI_PART_PRESENT,
                            timeout: SEAL_TIMEOUT,
                            failure: format!("no vacuum on {object} (DI1 never rose)"),
                            since: None,
                        },
                    );
            } else {
                seq = seq
                    .then(
                        format!("{name}: carry"),
                        Skill::Move(
                            PathMove::new(path(transit), carry)
                                .requiring_input(io::DI_PART_PRESENT),
                        ),
                    )
                    .then(
                        format!("{name}: lower"),
                        Skill::Move(
                            PathMove::new(path(line), approach)
                                .requiring_input(io::DI_PART_PRESENT),
                        ),
                    )
                    .then(
                        format!("{name}: blow off"),
                        Skill::Outputs(1 << io::DO_BLOW_OFF),
                    )
                    .then(
                        format!("{name}: release"),
                        Skill::Dwell {
                            seconds: RELEASE_TIME,
                            since: None,
                        },
                    )
                    .then(format!("{name}: vacuum off"), Skill::Outputs(0));
            }
            last_line = line.to_vec();
            actions.push(ExecutedAction {
                name,
                pick,
                object,
                skills_through: seq.len(),
            });
        }
        // The next action's path starts with the retreat; the last one's is not planned:
        // back out along its approach.
        if actions.last().is_some_and(|a| !a.pick) && last_line.len() > 1 {
            last_line.reverse();
            seq = seq.then(
                "retreat",
                Skill::Move(PathMove::new(path(&last_line), approach)),
            );
        }
        Ok(ExecuteTampPlan {
            sequence: seq,
            period,
            actions,
            plans,
        })
    }

    /// The actions of the plan, in order.
    pub fn actions(&self) -> &[ExecutedAction] {
        &self.actions
    }

    /// How many actions ran to their end (a pick sealed, a place released).
    pub fn actions_done(&self) -> usize {
        let finished = self.sequence.finished();
        self.actions
            .iter()
            .take_while(|a| a.skills_through <= finished)
            .count()
    }

    /// Skill starts with their times (s).
    pub fn log(&self) -> &[(f64, String)] {
        self.sequence.log()
    }

    /// Paths planned since the last call (all of them on the first), for a viewer.
    pub fn take_plans(&mut self) -> Vec<PlannedTcp> {
        std::mem::take(&mut self.plans)
    }

    /// The step for this period.
    pub fn update(&mut self, obs: &Observation) -> Step {
        let step = self.sequence.update(obs, self.period);
        if let Step::Failed(why) = &step {
            let label = self.sequence.current().map_or("", |(l, _)| l);
            return Step::Failed(format!("{label}: {why}"));
        }
        step
    }
}

impl Routine for ExecuteTampPlan {
    fn update(&mut self, obs: &Observation) -> Step {
        ExecuteTampPlan::update(self, obs)
    }

    fn name(&self) -> &'static str {
        "tamp-execute"
    }
}

/// `line` with the flange `dz` (m) lower in the world at every state, each solved on the IK
/// branch of the state it replaces; None where one has no solution.
fn shifted_down(domain: &Domain, line: &[Joints], dz: f64) -> Option<Vec<Joints>> {
    let world_from_base = domain.problem.world_from_base;
    let shift = world_from_base.inverse() * Translation3::new(0.0, 0.0, -dz) * world_from_base;
    let opts = IkOptions::default();
    line.iter()
        .map(|q| {
            let target = shift * domain.robot.flange_pose(q);
            domain.robot.ik_near(&target, q, &opts)
        })
        .collect()
}

fn path(waypoints: &[Joints]) -> JointPath {
    JointPath {
        waypoints: waypoints.to_vec(),
    }
}

/// Split an action's path into the transit to its pre-pose and the straight approach from the
/// pre-pose to q_end (the planners append `line`, the approach, to the path's end). A path
/// that does not end with the line is all transit, with a one-state approach.
fn split_approach<'a>(path: &'a [Joints], line: &[Joints]) -> (&'a [Joints], &'a [Joints]) {
    let n = line.len();
    if n >= 2 && path.len() >= n {
        let k = path.len() - n;
        let tail = &path[k..];
        let same = tail
            .iter()
            .zip(line)
            .all(|(a, b)| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9));
        if same {
            return (&path[..=k], tail);
        }
    }
    let last = path.len().saturating_sub(1);
    (path, &path[last..])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_approach_is_split_off_where_the_line_ends_the_path() {
        let q = |v: f64| [v, 0.0, 0.0, 0.0, 0.0, 0.0];
        let path = vec![q(0.0), q(0.5), q(1.0), q(1.01), q(1.02)];
        let line = vec![q(1.0), q(1.01), q(1.02)];
        let (transit, approach) = split_approach(&path, &line);
        assert_eq!(transit, &path[..3]);
        assert_eq!(approach, &line[..]);
        // A path that does not end with the line is all transit.
        let other = vec![q(1.0), q(1.01), q(1.03)];
        let (transit, approach) = split_approach(&path, &other);
        assert_eq!(transit.len(), 5);
        assert_eq!(approach, &path[4..]);
    }
}
