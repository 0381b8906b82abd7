//! The three actions the thesis' robot induces contacts with (§4.2.3): *Move* translates the
//! held box without turning it, *Rotate* turns it about the vertical without moving it, and
//! *Collide* pushes it towards the peg until the force-torque sensor feels the contact.
//! [`crate::PickAndProbe`] composes them; each is a routine of its own, stepped with the
//! observation of the period.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use robots::{Command, ForceMode, Motion, Observation, RobotModel, Wrench};

use crate::motion::{CartesianMove, Step, lowpass_torque};

/// Orientation change a [`Move`] tolerates between its start and its goal (rad): the tracking
/// error of the pose it starts from, not a turn.
pub(crate) const MOVE_TURN_TOLERANCE: f64 = 1e-3;

/// *Move*: a straight line of the flange between two rests, its orientation kept, at the speed
/// and acceleration given.
#[derive(Debug, Clone)]
pub struct Move(CartesianMove);

impl Move {
    /// From `start` to `goal`, which must have the same orientation (within the tracking error
    /// of the observed `start`); the goal's orientation is the one held.
    pub fn new(
        start: Isometry3<f64>,
        goal: Isometry3<f64>,
        speed: f64,
        acceleration: f64,
    ) -> Result<Move, String> {
        let turn = start.rotation.angle_to(&goal.rotation);
        if turn > MOVE_TURN_TOLERANCE {
            return Err(format!(
                "a move does not turn the box ({:.2} deg asked): rotate first",
                turn.to_degrees()
            ));
        }
        Ok(Move(CartesianMove::trapezoid(
            start,
            goal,
            speed,
            acceleration,
        )))
    }

    /// Unit direction of the move (base frame).
    pub fn direction(&self) -> Vector3<f64> {
        self.0.direction()
    }

    /// The step for this period.
    pub fn update(&mut self, model: &RobotModel, obs: &Observation, outputs: u8) -> Step {
        self.0.update(model, obs, outputs)
    }
}

/// *Rotate*: a turn of the flange about the vertical through it, in place, between two rests,
/// at the turn speed and acceleration of [`CartesianMove::trapezoid`] (ur_rtde's `moveJ`
/// defaults). The TCP lies on the flange's axis, vertical while the box is held level, so the
/// box turns about the TCP.
#[derive(Debug, Clone)]
pub struct Rotate(CartesianMove);

impl Rotate {
    /// From `start` to the orientation `to`, the flange's position kept.
    pub fn new(start: Isometry3<f64>, to: UnitQuaternion<f64>) -> Rotate {
        let goal = Isometry3::from_parts(start.translation, to);
        // The turn's speed sets the time: there is no travel.
        Rotate(CartesianMove::trapezoid(start, goal, 1.0, 1.0))
    }

    /// How far it turns (rad).
    pub fn angle(&self) -> f64 {
        self.0
            .pose_at(0.0)
            .rotation
            .angle_to(&self.0.pose_at(f64::MAX).rotation)
    }

    /// The step for this period.
    pub fn update(&mut self, model: &RobotModel, obs: &Observation, outputs: u8) -> Step {
        self.0.update(model, obs, outputs)
    }
}

/// How the push onto the peg is commanded. Either way the contact is where the flange torque
/// first passes `tau_max`, so both give the same contact points within the sensor's noise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ProbePush {
    /// The controller's own straight line at `probe_speed` (IK every period, joint speeds).
    #[default]
    Line,
    /// UR force mode along the push, as an integrator would write it on the arm: the robot's
    /// admittance moves the tool at up to `probe_speed` and presses with `force` (N) once it
    /// meets the peg; the controller watches the torque as for `Line`. `force` must be above
    /// the contact's force at `tau_max`, or the arm stops pressing before the detector fires
    /// (the push then ends at its time limit).
    ForceMode {
        /// The force to press with (N).
        force: f64,
    },
}

impl ProbePush {
    /// Force mode with a 60 N press: the admittance (2 mm/s per newton of error, robots::force)
    /// keeps the tool at the 50 mm/s push speed ([`crate::probe::PUSH_SPEED`]) until the contact takes 35 N.
    /// The contact sits about 0.2 m below the flange (the cup plane 0.1 m down, the peg's rim
    /// half a 0.2 m box below it), so the 1 and 3 N m thresholds fire near 5 and 15 N, well
    /// before.
    pub const FORCE_MODE: ProbePush = ProbePush::ForceMode { force: 60.0 };

    /// Parse `line` or `force-mode` (CLI and reports).
    pub fn parse(s: &str) -> Option<ProbePush> {
        match s {
            "line" => Some(ProbePush::Line),
            "force-mode" => Some(ProbePush::FORCE_MODE),
            _ => None,
        }
    }

    /// The name `parse` reads.
    pub fn as_str(self) -> &'static str {
        match self {
            ProbePush::Line => "line",
            ProbePush::ForceMode { .. } => "force-mode",
        }
    }
}

/// Where *Collide* felt the contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// `base_from_flange` when the torque passed the threshold.
    pub base_from_flange: Isometry3<f64>,
    /// How far the flange had come from the push's start (m).
    pub travel: f64,
    /// The filtered horizontal torque at the contact (N m).
    pub torque: f64,
}

/// What a period of *Collide* gives.
#[derive(Debug, Clone)]
pub enum Collided {
    /// The contact, felt in this period's observation.
    Contact(Contact),
    /// Still pushing (the command), or failed.
    Step(Step),
}

/// *Collide*: push the held box from where it rests along `direction` until the horizontal
/// flange torque, averaged over the last 5 readings, passes `tau_max`; a push that runs its
/// whole travel without it fails.
#[derive(Debug, Clone)]
pub struct Collide {
    line: CartesianMove,
    push: ProbePush,
    speed: f64,
    max_travel: f64,
    tau_max: f64,
    started: Option<f64>,
}

impl Collide {
    /// From `start` along the unit `direction` for at most `max_travel` (m), at `speed` (m/s)
    /// and `acceleration` (m/s²), until the torque passes `tau_max` (N m).
    pub fn new(
        start: Isometry3<f64>,
        direction: Vector3<f64>,
        max_travel: f64,
        (speed, acceleration): (f64, f64),
        push: ProbePush,
        tau_max: f64,
    ) -> Collide {
        let end = Isometry3::translation(
            direction.x * max_travel,
            direction.y * max_travel,
            direction.z * max_travel,
        ) * start;
        Collide {
            line: CartesianMove::trapezoid(start, end, speed, acceleration),
            push,
            speed,
            max_travel,
            tau_max,
            started: None,
        }
    }

    /// Unit direction of the push (base frame).
    pub fn direction(&self) -> Vector3<f64> {
        self.line.direction()
    }

    /// The step for this period; `wrenches` are the latest readings, last newest.
    pub fn update(
        &mut self,
        model: &RobotModel,
        obs: &Observation,
        outputs: u8,
        wrenches: &[Wrench],
    ) -> Collided {
        let t = obs.time();
        let started = *self.started.get_or_insert(t);
        let tau = lowpass_torque(wrenches, 5);
        let tau_h = (tau.x * tau.x + tau.y * tau.y).sqrt();
        let start = self.line.pose_at(0.0).translation.vector;
        if tau_h > self.tau_max {
            return Collided::Contact(Contact {
                base_from_flange: obs.base_from_flange,
                travel: (obs.base_from_flange.translation.vector - start).norm(),
                torque: tau_h,
            });
        }
        let step = match self.push {
            ProbePush::Line => self.line.update(model, obs, outputs),
            ProbePush::ForceMode { force } => {
                let travel = (obs.base_from_flange.translation.vector - start).norm();
                // The push's own time at its speed, and a second for the press.
                let limit = self.max_travel / self.speed + 1.0;
                match ForceMode::push(&self.line.direction(), force, self.speed) {
                    _ if travel >= self.max_travel || t - started >= limit => Step::Done,
                    Some(mode) => Step::Command(Command {
                        motion: Motion::Force(mode),
                        digital_outputs: outputs,
                    }),
                    None => Step::Failed("a push without a direction".into()),
                }
            }
        };
        match step {
            Step::Done => Collided::Step(Step::Failed(format!(
                "no contact within {:.0} mm of push (torque {tau_h:.2} N m)",
                self.max_travel * 1e3
            ))),
            other => Collided::Step(other),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_move_refuses_to_turn_and_a_rotate_stays_in_place() {
        let start = Isometry3::translation(0.5, 0.1, 0.3);
        let turned = Isometry3::from_parts(
            nalgebra::Translation3::new(0.6, 0.1, 0.3),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
        );
        assert!(Move::new(start, turned, 0.25, 1.2).is_err());
        let ahead = Isometry3::translation(0.6, 0.1, 0.3);
        assert!(Move::new(start, ahead, 0.25, 1.2).is_ok());
        let r = Rotate::new(start, turned.rotation);
        assert!((r.angle() - 0.5).abs() < 1e-9);
        let end = r.0.pose_at(f64::MAX);
        assert!((end.translation.vector - start.translation.vector).norm() < 1e-12);
        // At the turn speed of moveJ: a 90 deg turn takes longer than a 0.1 m move.
        let quarter = Rotate::new(
            start,
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let step = Move::new(start, ahead, 0.25, 1.2).unwrap();
        assert!(quarter.0.duration() > step.0.duration());
    }
}
