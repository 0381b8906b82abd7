//! The cart cell's transfer planner: collision-free paths that end where the straight moves
//! that follow are free too, and a belief of the cell that follows the boxes.

use nalgebra::{Isometry3, Vector3};

use control::TransferPlanner;
use plan::RrtConnect;
use robots::{EndEffector, RobotModel, top_grasp_tcp_from_box};
use world::Scene;

fn cell() -> (world::Scenario, RobotModel, EndEffector, Scene) {
    let scenario = world::default_scenario().unwrap();
    let robot = RobotModel::load(scenario.robot.model).unwrap();
    let gripper = EndEffector::new(scenario.gripper.model, scenario.gripper.cup());
    let scene = Scene::build(&scenario);
    (scenario, robot, gripper, scene)
}

/// `base_from_flange` with the cups `height` above the top face of `name`, and the cups on it.
fn over_box(scene: &Scene, gripper: &EndEffector, name: &str, height: f64) -> [Isometry3<f64>; 2] {
    let b = scene.scene_box(name).unwrap();
    let base_from_box = scene.world_from_robot_base.inverse() * b.world_from_box;
    let tcp = base_from_box * top_grasp_tcp_from_box(&b.size).inverse();
    let flange =
        |h: f64| tcp * Isometry3::translation(0.0, 0.0, -h) * gripper.flange_from_tcp.inverse();
    [flange(height), flange(0.001)]
}

#[test]
fn a_transfer_to_a_pre_grasp_is_free_and_ends_on_the_goal() {
    let (scenario, robot, gripper, scene) = cell();
    let mut planner = TransferPlanner::new(&robot, &gripper, &scene, scenario.robot.home(), 1);
    planner.ignore("source/0");
    let [pre, lip] = over_box(&scene, &gripper, "source/0", 0.15);
    let t = planner
        .plan(&scenario.robot.home(), &pre, &[lip], false)
        .expect("a path to the pre-grasp");
    assert!(t.planning_s > 0.0);
    let first = t.path.waypoints.first().unwrap();
    let last = t.path.waypoints.last().unwrap();
    assert!(robots::joint_distance(first, &scenario.robot.home()) < 1e-9);
    let reached = robot.flange_pose(last);
    assert!((reached.translation.vector - pre.translation.vector).norm() < 1e-6);
    let checker = RrtConnect::new(planner.model(), robot.chain.limits());
    for q in t.path.interpolated(0.005) {
        assert!(checker.valid(&q), "{:?}", planner.model().collisions(&q));
    }
    // The same seed plans the same path.
    let mut again = TransferPlanner::new(&robot, &gripper, &scene, scenario.robot.home(), 1);
    again.ignore("source/0");
    let u = again
        .plan(&scenario.robot.home(), &pre, &[lip], false)
        .unwrap();
    assert_eq!(t.path, u.path);
}

#[test]
fn a_box_put_down_is_an_obstacle_where_it_was_put() {
    let (scenario, robot, gripper, scene) = cell();
    let mut planner = TransferPlanner::new(&robot, &gripper, &scene, scenario.robot.home(), 1);
    let home = scenario.robot.home();
    // A descent from the pre-grasp that ends 2 cm into source/1's top is blocked by the box.
    let [pre, lip] = over_box(&scene, &gripper, "source/1", 0.15);
    let into = Isometry3::translation(0.0, 0.0, -0.021) * lip;
    assert!(planner.plan(&home, &pre, &[into], false).is_err());
    // Put down on the destination pallet, it is gone from the source and in the way there.
    let size = Vector3::new(0.315, 0.23, 0.2);
    planner.hold(
        "source/1",
        gripper.flange_from_tcp * top_grasp_tcp_from_box(&size),
        size,
    );
    let b = scene.scene_box("source/1").unwrap();
    let shift = Isometry3::translation(0.0, 1.7, 0.0);
    let base_from_target = scene.world_from_robot_base.inverse() * shift * b.world_from_box;
    planner.put_down("source/1", base_from_target);
    let freed = planner.plan(&home, &pre, &[into], false);
    assert!(freed.is_ok(), "{freed:?}");
    let (pre_there, into_there) = (shift * pre, shift * into);
    assert!(
        planner
            .plan(&home, &pre_there, &[into_there], false)
            .is_err()
    );
    // Stopping 1 cm above it (out of the 5 mm margin) is free.
    let clear_there = Isometry3::translation(0.0, 0.0, 0.01) * shift * lip;
    let above = planner.plan(&home, &pre_there, &[clear_there], false);
    assert!(above.is_ok(), "{above:?}");
}
