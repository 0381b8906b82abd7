//! The trajectory follower on the kinematic backend: it rides a timed path within a fraction of
//! a milliradian, ends at rest on the last state in about the trajectory's duration, and gives
//! up on a robot that does not follow.

use control::{FollowTrajectory, Step};
use plan::{JointPath, Limits, time_parameterize};
use robots::{KinematicRobot, Robot, RobotModel};
use world::RobotModelId;

fn follow(robot: &mut KinematicRobot, f: &mut FollowTrajectory, max_time: f64) -> Step {
    let period = robot.spec().period;
    let mut obs = robot.observe();
    loop {
        if obs.time() > max_time {
            return Step::Failed("timed out".into());
        }
        match f.update(&obs, 0, period) {
            Step::Command(c) => obs = robot.step(&c).unwrap(),
            other => return other,
        }
    }
}

fn path() -> JointPath {
    JointPath {
        waypoints: vec![
            [0.0, -1.5, 1.5, -1.5, -1.5, 0.0],
            [0.8, -1.2, 1.0, -1.2, -1.5, 0.5],
            [1.2, -1.6, 1.7, -1.4, -1.2, -0.3],
        ],
    }
}

#[test]
fn the_follower_rides_a_timed_path_to_its_end() {
    for id in [RobotModelId::Ur10e, RobotModelId::Ur10] {
        let model = RobotModel::load(id).unwrap();
        let limits = control::follow::executable_limits(&Limits::of(&model).unwrap());
        let trajectory =
            time_parameterize(&path(), &limits, control::skill::TIMING_RESOLUTION).unwrap();
        let duration = trajectory.duration();
        let mut robot = KinematicRobot::new(model, path().waypoints[0]);
        let mut f = FollowTrajectory::new(trajectory);
        let step = follow(&mut robot, &mut f, 60.0);
        assert_eq!(step, Step::Done, "{id:?}");
        assert!(f.worst_error() < 2e-3, "{id:?}: {} rad", f.worst_error());
        let obs = robot.observe();
        let last = path().waypoints[2];
        for (q, l) in obs.q.iter().zip(&last) {
            assert!((q - l).abs() < 1e-3, "{id:?}: {:?}", obs.q);
        }
        // Done within a few periods of the trajectory's end.
        assert!(
            obs.time() < duration + 0.1,
            "{id:?}: {} s for a {duration} s trajectory",
            obs.time()
        );
    }
}

#[test]
fn the_follower_gives_up_when_the_arm_is_not_on_the_path() {
    let model = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let limits = control::follow::executable_limits(&Limits::of(&model).unwrap());
    let trajectory =
        time_parameterize(&path(), &limits, control::skill::TIMING_RESOLUTION).unwrap();
    // The arm starts 0.1 rad away from the path's first state.
    let mut start = path().waypoints[0];
    start[0] += 0.1;
    let mut robot = KinematicRobot::new(model, start);
    let mut f = FollowTrajectory::new(trajectory);
    match follow(&mut robot, &mut f, 60.0) {
        Step::Failed(why) => assert!(why.contains("tracking error"), "{why}"),
        other => panic!("expected a tracking failure, got {other:?}"),
    }
}
