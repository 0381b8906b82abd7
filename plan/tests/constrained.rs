//! Orientation-constrained RRT-Connect: a UR10 carries a box level over a wall. Every state the
//! path passes through (checked at 0.005 rad, finer than the planner's 0.01) keeps the box within
//! the 5 deg tolerance, the path is collision-free, and the same seed gives the same path.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use plan::{
    CollisionModel, EdgeValidation, HeldBox, PlanError, RrtConfig, RrtConnect, UprightConstraint,
};
use robots::{EndEffector, IkOptions, Joints, RobotModel};
use world::{GripperId, RobotModelId, Scene};

const TOLERANCE_DEG: f64 = 5.0;

struct Cell {
    model: CollisionModel,
    /// The same cell at margin 0: what really touches.
    touching: CollisionModel,
    constraint: UprightConstraint,
    limits: [robots::JointLimit; 6],
    start: Joints,
    goal: Joints,
}

fn cell() -> Cell {
    let robot = RobotModel::load(RobotModelId::Ur10).unwrap();
    let gripper = EndEffector::new(GripperId::VacuumBlock, None);
    let scene = Scene {
        world_from_robot_base: Isometry3::translation(0.0, 0.0, 0.5),
        objects: Vec::new(),
        boxes: Vec::new(),
        world_from_deposit: None,
    };
    let mut model = CollisionModel::new(&robot, Some(&gripper), &scene, 0.01);
    // A 0.2 m box under the cup, its z against the tool's.
    let flange_from_box = gripper.flange_from_tcp * Isometry3::translation(0.0, 0.0, 0.1);
    model.hold_box(HeldBox {
        flange_from_box,
        size: Vector3::new(0.2, 0.2, 0.2),
    });
    // A wall between start and goal, 0.7 m above the base: the box goes over or around it.
    model.add_box(
        "wall",
        Isometry3::translation(0.75, 0.0, 0.85),
        Vector3::new(0.5, 0.05, 0.7),
    );
    let mut touching = CollisionModel::new(&robot, Some(&gripper), &scene, 0.0);
    touching.hold_box(HeldBox {
        flange_from_box,
        size: Vector3::new(0.2, 0.2, 0.2),
    });
    touching.add_box(
        "wall",
        Isometry3::translation(0.75, 0.0, 0.85),
        Vector3::new(0.5, 0.05, 0.7),
    );
    let down = |xyz: [f64; 3], seed: &Joints| {
        let pose = Isometry3::from_parts(
            Vector3::from(xyz).into(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        robot
            .ik_near(&pose, seed, &IkOptions::default())
            .expect("reachable")
    };
    let home = RobotModelId::Ur10.default_home();
    let start = down([0.7, -0.45, 0.45], &home);
    let goal = down([0.7, 0.45, 0.45], &start);
    let constraint = UprightConstraint::new(
        &robot.chain,
        Vector3::z(),
        // The box hangs under the cup: its up is the tool's -z.
        flange_from_box.rotation * -Vector3::z(),
        TOLERANCE_DEG.to_radians(),
    );
    assert!(
        !model.in_collision(&start),
        "{:?}",
        model.collisions(&start)
    );
    assert!(!model.in_collision(&goal), "{:?}", model.collisions(&goal));
    Cell {
        model,
        touching,
        constraint,
        limits: robot.chain.limits(),
        start,
        goal,
    }
}

fn config(seed: u64) -> RrtConfig {
    RrtConfig {
        seed,
        max_iterations: 4000,
        max_step: 0.2,
        ..RrtConfig::default()
    }
}

#[test]
fn the_box_stays_level_at_every_state_of_every_path() {
    let c = cell();
    let planner = RrtConnect::new(&c.model, c.limits).with_constraint(&c.constraint);
    // The straight joint-space move goes through the wall.
    assert!(!planner.segment_valid(&c.start, &c.goal, 0.01));
    let mut solved = 0;
    let mut worst: f64 = 0.0;
    for seed in 0..20 {
        let Ok((path, _)) = planner.plan(&c.start, &c.goal, &config(seed)) else {
            continue;
        };
        solved += 1;
        assert_eq!(path.waypoints.first(), Some(&c.start));
        assert_eq!(path.waypoints.last(), Some(&c.goal));
        // Finer than the planner checked: the margin (1 cm) may be grazed between its
        // samples (each point moves at most 1 cm between them), but nothing may touch.
        for q in path.interpolated(0.002) {
            let tilt = c.constraint.tilt(&q).to_degrees();
            worst = worst.max(tilt);
            assert!(
                tilt <= TOLERANCE_DEG + 1e-9,
                "seed {seed}: tilt {tilt:.3} deg"
            );
            assert!(
                c.touching.distance(&q) > 0.0,
                "seed {seed}: {:?}",
                c.touching.collisions(&q)
            );
        }
    }
    assert!(solved >= 18, "solved {solved} of 20");
    println!("solved {solved}/20, worst tilt {worst:.3} deg");
}

#[test]
fn same_seed_same_constrained_path() {
    let c = cell();
    let planner = RrtConnect::new(&c.model, c.limits).with_constraint(&c.constraint);
    let a = planner.plan(&c.start, &c.goal, &config(7)).map(|r| r.0);
    let b = planner.plan(&c.start, &c.goal, &config(7)).map(|r| r.0);
    assert_eq!(a, b);
}

#[test]
fn a_tilted_goal_is_refused() {
    let c = cell();
    let planner = RrtConnect::new(&c.model, c.limits).with_constraint(&c.constraint);
    let mut tilted = c.goal;
    tilted[4] += 0.3; // wrist 2: ~17 deg of tilt
    assert!(c.constraint.tilt(&tilted).to_degrees() > TOLERANCE_DEG);
    match planner.plan(&c.start, &tilted, &config(1)) {
        Err(PlanError::ConstraintViolated { which, .. }) => assert_eq!(which, "goal"),
        other => panic!("expected a constraint error, got {other:?}"),
    }
}

/// The rake (every state, in f32 lane batches, the tilt tested in the lanes) and certified
/// bisection accept the same edges: the same seeds give the same constrained paths, solved or not.
#[test]
fn the_rake_and_certified_edges_give_the_same_constrained_paths() {
    let c = cell();
    for seed in 0..6 {
        let paths = [EdgeValidation::Rake, EdgeValidation::Certified].map(|v| {
            RrtConnect::new(&c.model, c.limits)
                .with_constraint(&c.constraint)
                .with_edge_validation(v)
                .plan(&c.start, &c.goal, &config(seed))
                .map(|r| r.0)
        });
        assert_eq!(paths[0], paths[1], "seed {seed}");
    }
}
