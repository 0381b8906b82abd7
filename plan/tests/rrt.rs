//! RRT-Connect on a UR10e with the vacuum block: a narrow slot it must lower the gripper into
//! (3 cm clearance on each side, 1 cm of it margin), a goal walled off from the start, colliding
//! endpoints, and determinism.

mod common;

use std::time::{Duration, Instant};

use common::*;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use plan::{CollisionModel, EdgeValidation, JointPath, PlanError, RrtConfig, RrtConnect};
use robots::{EndEffector, IkOptions, Joints, RobotModel};
use world::{GripperId, RobotModelId};

const MARGIN: f64 = 0.01;
/// Gap between the pillars: the 0.1 m gripper block plus 3 cm on each side.
const GAP: f64 = 0.16;

struct Slot {
    robot: RobotModel,
    model: CollisionModel,
    /// The same cell at margin 0: what really touches.
    touching: CollisionModel,
    start: Joints,
    goal: Joints,
    pre_goal: Joints,
}

/// Flange pointing straight down at `xyz` (base frame = world frame here), IK nearest `seed`.
fn down_at(robot: &RobotModel, xyz: [f64; 3], seed: &Joints) -> Joints {
    let pose = Isometry3::from_parts(
        Vector3::from(xyz).into(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    robot
        .ik_near(&pose, seed, &IkOptions::default())
        .expect("reachable")
}

/// Two 0.3 m tall pillars 0.16 m apart; the goal holds the gripper 0.1 m deep between them.
fn slot() -> Slot {
    let robot = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let gripper = EndEffector::new(GripperId::VacuumBlock, None);
    let mut scene = empty_scene(Isometry3::identity());
    let y = GAP / 2.0 + 0.15;
    scene.boxes = vec![
        scene_box("pillar/left", [0.6, y, 0.15], 0.0, [0.6, 0.3, 0.3]),
        scene_box("pillar/right", [0.6, -y, 0.15], 0.0, [0.6, 0.3, 0.3]),
    ];
    let model = CollisionModel::new(&robot, Some(&gripper), &scene, MARGIN);
    let touching = CollisionModel::new(&robot, Some(&gripper), &scene, 0.0);
    let home = RobotModelId::Ur10e.default_home();
    // Gripper block spans 0.11 m below the flange: its bottom 0.1 m below the pillar tops.
    let goal = down_at(&robot, [0.6, 0.0, 0.31], &home);
    let pre_goal = down_at(&robot, [0.6, 0.0, 0.6], &goal);
    let mut seed = home;
    seed[0] += std::f64::consts::FRAC_PI_2;
    let start = down_at(&robot, [-0.1, 0.7, 0.5], &seed);
    Slot {
        robot,
        model,
        touching,
        start,
        goal,
        pre_goal,
    }
}

fn every_state_free(model: &CollisionModel, path: &JointPath, resolution: f64) -> bool {
    // Independent of the planner's own check: interpolate here and ask the model directly.
    path.waypoints.windows(2).all(|w| {
        let n = w[0]
            .iter()
            .zip(&w[1])
            .map(|(a, b)| ((a - b).abs() / resolution).ceil() as usize)
            .max()
            .unwrap()
            .max(1);
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            let q: Joints = std::array::from_fn(|i| w[0][i] + (w[1][i] - w[0][i]) * t);
            !model.in_collision(&q)
        })
    })
}

#[test]
fn the_slot_scene_is_feasible_and_narrow() {
    let s = slot();
    // Known feasible: start -> above the slot -> straight down into it.
    let known = JointPath {
        waypoints: vec![s.start, s.pre_goal, s.goal],
    };
    assert!(every_state_free(&s.model, &known, 0.005), "{:?}", known);
    // Narrow: the gripper is within 3 cm of the pillars at the goal, and 4 cm to the side collides.
    let d = s.model.distance(&s.goal);
    assert!(d > MARGIN && d < 0.031, "clearance {d}");
    let beside = down_at(&s.robot, [0.6, 0.04, 0.31], &s.goal);
    let pairs = s.model.collisions(&beside);
    assert!(
        pairs
            .iter()
            .any(|(a, b)| a == "gripper" && b == "pillar/left"),
        "{pairs:?}"
    );
}

#[test]
fn rrt_connect_solves_the_slot_in_at_least_99_of_100_seeds_with_collision_free_paths() {
    let s = slot();
    let planner = RrtConnect::new(&s.model, s.robot.chain.limits());
    let mut times = Vec::new();
    let mut checks = Vec::new();
    let mut solved = 0;
    for seed in 0..100 {
        let cfg = RrtConfig {
            seed,
            ..RrtConfig::default()
        };
        match planner.plan(&s.start, &s.goal, &cfg) {
            Ok((path, stats)) => {
                assert_eq!(path.waypoints.first(), Some(&s.start));
                assert_eq!(path.waypoints.last(), Some(&s.goal));
                // The planner keeps each checked state 1 cm clear and moves no point more than
                // 1 cm between them: at twice its joint resolution nothing touches.
                assert!(
                    every_state_free(&s.touching, &path, cfg.edge_resolution / 2.0),
                    "seed {seed}"
                );
                assert!(path.length() <= stats.raw_length + 1e-9);
                solved += 1;
                times.push(stats.seconds);
                checks.push(stats.collision_checks);
            }
            Err(e) => eprintln!("seed {seed}: {e}"),
        }
    }
    times.sort_by(f64::total_cmp);
    checks.sort();
    eprintln!(
        "solved {solved}/100; planning time median {:.1} ms, p90 {:.1} ms, max {:.1} ms; collision checks median {}",
        times[times.len() / 2] * 1e3,
        times[times.len() * 9 / 10] * 1e3,
        times[times.len() - 1] * 1e3,
        checks[checks.len() / 2]
    );
    assert!(solved >= 99, "solved {solved} of 100");
}

#[test]
fn the_same_seed_gives_the_same_path() {
    let s = slot();
    let planner = RrtConnect::new(&s.model, s.robot.chain.limits());
    let cfg = RrtConfig {
        seed: 7,
        ..RrtConfig::default()
    };
    let (a, _) = planner.plan(&s.start, &s.goal, &cfg).unwrap();
    let (b, _) = planner.plan(&s.start, &s.goal, &cfg).unwrap();
    assert_eq!(a, b);
    let other = RrtConfig { seed: 8, ..cfg };
    let (c, _) = planner.plan(&s.start, &s.goal, &other).unwrap();
    assert_ne!(a, c, "the seed should matter");
}

/// The rake (every state, in f32 lane batches) and certified bisection accept the same edges:
/// the same seeds give the same paths through the slot.
#[test]
fn the_rake_and_certified_edges_give_the_same_paths() {
    let s = slot();
    for seed in 0..8 {
        let cfg = RrtConfig {
            seed,
            ..RrtConfig::default()
        };
        let paths = [EdgeValidation::Rake, EdgeValidation::Certified].map(|v| {
            RrtConnect::new(&s.model, s.robot.chain.limits())
                .with_edge_validation(v)
                .plan(&s.start, &s.goal, &cfg)
                .map(|r| r.0)
        });
        assert_eq!(paths[0], paths[1], "seed {seed}");
    }
}

/// The arm pointing down over the table, its wrist and elbow held within 0.1 rad of that pose,
/// and a floor-to-ceiling wall on the +x axis between start (+y) and goal (-y): the base joint
/// (limited to [-2.2, 2.2] rad) cannot swing the arm past it either way, so no path exists.
#[test]
fn a_walled_off_goal_is_reported_as_a_failure_within_its_budgets() {
    let robot = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let gripper = EndEffector::new(GripperId::VacuumBlock, None);
    let mut scene = empty_scene(Isometry3::identity());
    scene.boxes = vec![scene_box("wall", [1.45, 0.0, 1.5], 0.0, [2.0, 0.02, 3.0])];
    let model = CollisionModel::new(&robot, Some(&gripper), &scene, MARGIN);
    let home = RobotModelId::Ur10e.default_home();
    let mut start = home;
    start[0] = std::f64::consts::FRAC_PI_2;
    let mut goal = home;
    goal[0] = -std::f64::consts::FRAC_PI_2;
    let mut limits = robot.chain.limits();
    limits[0].lower = -2.2;
    limits[0].upper = 2.2;
    for i in 1..6 {
        limits[i].lower = home[i] - 0.1;
        limits[i].upper = home[i] + 0.1;
    }
    assert!(!model.in_collision(&start) && !model.in_collision(&goal));
    let planner = RrtConnect::new(&model, limits);
    let cfg = RrtConfig {
        seed: 3,
        max_iterations: 3000,
        ..RrtConfig::default()
    };
    let t0 = Instant::now();
    match planner.plan(&start, &goal, &cfg) {
        Err(PlanError::IterationsExhausted { iterations, nodes }) => {
            assert_eq!(iterations, 3000);
            assert!(nodes > 100, "{nodes}");
        }
        other => panic!("expected IterationsExhausted, got {other:?}"),
    }
    eprintln!(
        "3000 iterations: {:.0} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    // The wall-clock budget stops it too.
    let timed = RrtConfig {
        max_iterations: usize::MAX,
        time_limit: Some(Duration::from_millis(200)),
        ..cfg
    };
    let t0 = Instant::now();
    let r = planner.plan(&start, &goal, &timed);
    let elapsed = t0.elapsed();
    assert!(matches!(r, Err(PlanError::TimeExhausted { .. })), "{r:?}");
    assert!(elapsed < Duration::from_millis(400), "{elapsed:?}");
}

#[test]
fn colliding_or_bad_endpoints_are_named() {
    let s = slot();
    let planner = RrtConnect::new(&s.model, s.robot.chain.limits());
    let cfg = RrtConfig::default();
    // The gripper inside the left pillar.
    let inside = down_at(&s.robot, [0.6, 0.2, 0.31], &s.goal);
    match planner.plan(&s.start, &inside, &cfg) {
        Err(PlanError::GoalInCollision { pairs }) => assert!(
            pairs.contains(&("gripper".to_string(), "pillar/left".to_string())),
            "{pairs:?}"
        ),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        planner.plan(&inside, &s.goal, &cfg),
        Err(PlanError::StartInCollision { .. })
    ));
    let mut nan = s.goal;
    nan[2] = f64::NAN;
    assert!(matches!(
        planner.plan(&s.start, &nan, &cfg),
        Err(PlanError::BadInput(_))
    ));
    let mut far = s.goal;
    far[2] = 10.0;
    assert!(matches!(
        planner.plan(&s.start, &far, &cfg),
        Err(PlanError::GoalOutOfLimits { joint: 2, .. })
    ));
    let bad = RrtConfig {
        edge_resolution: 0.0,
        ..cfg
    };
    assert!(matches!(
        planner.plan(&s.start, &s.goal, &bad),
        Err(PlanError::BadInput(_))
    ));
}

#[test]
fn a_road_tree_kept_between_queries_makes_later_ones_cheaper() {
    // Queries from several starts to the slot, each growing one tree rooted at the goal: every
    // path runs from its start to the root and touches nothing; later queries start from what
    // earlier ones explored, so together they need fewer checks than with a fresh tree each.
    let s = slot();
    let planner = RrtConnect::new(&s.model, s.robot.chain.limits());
    let home = RobotModelId::Ur10e.default_home();
    let starts: Vec<Joints> = [
        [-0.1f64, 0.7, 0.5],
        [0.1, -0.7, 0.6],
        [-0.5, 0.3, 0.7],
        [0.3, 0.6, 0.4],
    ]
    .iter()
    .map(|xyz| {
        let mut seed = home;
        seed[0] = xyz[1].atan2(xyz[0]);
        down_at(&s.robot, *xyz, &seed)
    })
    .collect();
    let mut road = plan::RoadTree::new(&[s.goal]);
    let (mut shared, mut fresh) = (0, 0);
    for (k, start) in starts.iter().enumerate() {
        let cfg = RrtConfig {
            seed: k as u64,
            ..RrtConfig::default()
        };
        let before = road.len();
        let (path, stats) = planner.plan_to_tree(start, &mut road, &cfg).unwrap();
        assert_eq!(path.waypoints.first(), Some(start));
        assert_eq!(path.waypoints.last(), Some(&s.goal));
        assert!(
            every_state_free(&s.touching, &path, cfg.edge_resolution / 2.0),
            "query {k}"
        );
        assert!(road.len() >= before, "the tree keeps its nodes");
        assert_eq!(road.roots(), &[s.goal]);
        shared += stats.collision_checks;
        let mut own = plan::RoadTree::new(&[s.goal]);
        fresh += planner
            .plan_to_tree(start, &mut own, &cfg)
            .unwrap()
            .1
            .collision_checks;
    }
    eprintln!("collision checks: {shared} with one tree, {fresh} with a fresh tree per query");
    assert!(road.len() > 1);
    assert!(shared < fresh, "{shared} >= {fresh}");
}
