//! The guarded lowering onto a surface (`control::GuardedLower`) on the kinematic backend:
//! with a surface that takes the load as the flange presses into it, the move stops within a
//! millimetre of where the load rests, and without a force sensor (a zero wrench) it lowers
//! its whole depth.

use control::{GuardedLower, Step};
use nalgebra::Vector3;
use robots::{KinematicRobot, Observation, Robot, RobotModel};
use world::RobotModelId;

/// The arm holding a 2 kg load, the surface `contact` m below the flange's start: the load's
/// weight (19.6 N, down in the base frame) passes to the surface over 2 mm of the cup's
/// compression. None: no sensor.
fn run(contact: Option<f64>, depth: f64) -> (Step, GuardedLower, f64) {
    let model = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let mut robot = KinematicRobot::new(model.clone(), [0.0, -1.5, 1.5, -1.5, -1.5, 0.0]);
    let z0 = robot.observe().base_from_flange.translation.z;
    let weight = 2.0 * 9.81;
    let sensed = |mut obs: Observation| {
        if let Some(c) = contact {
            let pressed = (z0 - c - obs.base_from_flange.translation.z).max(0.0);
            let carried = weight * (1.0 - (pressed / 0.002).min(1.0));
            obs.wrench.force = Vector3::new(0.0, 0.0, -carried);
        }
        obs
    };
    let mut lower = GuardedLower::new(model, -Vector3::z(), depth, 0.05, 0.3, 5.0);
    let mut obs = sensed(robot.observe());
    let step = loop {
        assert!(obs.time() < 10.0, "timed out");
        match lower.update(&obs, 1) {
            Step::Command(c) => obs = sensed(robot.step(&c).unwrap()),
            other => break other,
        }
    };
    (step, lower, z0 - obs.base_from_flange.translation.z)
}

#[test]
fn the_lowering_stops_where_the_load_rests() {
    let (step, lower, went) = run(Some(0.02), 0.05);
    assert_eq!(step, Step::Done);
    let touched = lower.touched_at().expect("the load was felt resting");
    // 70 % of the load on the surface is 1.4 mm into the compression; a period or two late.
    assert!((0.0212..0.0225).contains(&touched), "touched at {touched}");
    assert!(
        (went - touched).abs() < 1e-3,
        "went {went}, touched {touched}"
    );
}

#[test]
fn without_a_force_sensor_the_lowering_goes_its_whole_depth() {
    let (step, lower, went) = run(None, 0.03);
    assert_eq!(step, Step::Done);
    assert_eq!(lower.touched_at(), None);
    assert!((went - 0.03).abs() < 3e-4, "went {went}");
}
