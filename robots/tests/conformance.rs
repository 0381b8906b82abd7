//! The `Robot` conformance suite on the kinematic backend, for every model.

use robots::{KinematicRobot, RobotModel, conformance};
use world::RobotModelId;

#[test]
fn kinematic_backend_passes_the_conformance_suite_for_every_model() {
    for id in RobotModelId::ALL {
        let model = RobotModel::load(id).unwrap();
        conformance::run_all(&model, || {
            KinematicRobot::new(model.clone(), id.default_home())
        })
        .unwrap_or_else(|e| panic!("{id}: {e}"));
    }
}

#[test]
fn kinematic_backend_holds_the_arm_in_protective_stop() {
    let model = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let mut robot = KinematicRobot::new(model.clone(), RobotModelId::Ur10e.default_home());
    conformance::protective_stop_holds_the_arm(&mut robot, &model, |r| r.trigger_protective_stop())
        .unwrap();
}

#[test]
fn kinematic_backend_refuses_force_mode_it_has_no_sensor_for() {
    use robots::{Command, ForceMode, Motion, Robot, RobotError};
    let model = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let mut robot = KinematicRobot::new(model, RobotModelId::Ur10e.default_home());
    let before = robot.observe();
    let push = ForceMode::push(&nalgebra::Vector3::x(), 20.0, 0.01).unwrap();
    let refused = robot.step(&Command {
        motion: Motion::Force(push),
        digital_outputs: 0,
    });
    assert!(
        matches!(&refused, Err(RobotError::InvalidCommand(why)) if why.contains("force-torque")),
        "{refused:?}"
    );
    assert_eq!(robot.observe(), before);
}
