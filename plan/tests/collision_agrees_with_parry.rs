//! The collision model (broad phase, pair filter, frames) agrees with a brute-force reference
//! built straight from the URDF chain and exact parry distance queries: a pair is reported
//! exactly when its distance is within the margin.

mod common;

use std::collections::BTreeSet;

use common::*;
use nalgebra::{Isometry3, Vector3};
use parry3d_f64::query;
use plan::{CollisionModel, HELD_BOX, HeldBox};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robots::{EndEffector, RobotModel};
use world::{GripperId, RobotModelId, Shape};

const MARGIN: f64 = 0.02;

fn scene() -> world::Scene {
    let mut scene = empty_scene(Isometry3::translation(0.0, 0.0, 0.4));
    scene.boxes = vec![
        scene_box("a", [0.6, 0.0, 0.3], 0.0, [0.3, 0.3, 0.6]),
        scene_box("b", [-0.5, 0.45, 0.8], 0.3, [0.4, 0.2, 0.3]),
        scene_box("c", [0.1, -0.7, 1.1], -0.7, [0.3, 0.4, 0.2]),
        scene_box("d", [-0.3, -0.5, 0.5], 1.1, [0.25, 0.25, 0.25]),
    ];
    scene.objects = vec![scene_object(
        "post",
        Isometry3::new(Vector3::new(0.3, 0.7, 0.6), Vector3::new(0.4, 0.0, 0.0)),
        Shape::Cylinder {
            radius: 0.08,
            half_height: 0.5,
        },
    )];
    scene
}

fn reference_pairs(
    robot: &RobotModel,
    gripper: &EndEffector,
    model: &CollisionModel,
    scene: &world::Scene,
    held: Option<&HeldBox>,
    q: &robots::Joints,
) -> (BTreeSet<(String, String)>, f64) {
    let mut shapes = reference_robot(robot, gripper, &scene.world_from_robot_base, q);
    if let Some(h) = held {
        let p = scene.world_from_robot_base * robot.flange_pose(q) * h.flange_from_box;
        shapes.push(RefShape {
            body: HELD_BOX.into(),
            frame: 6,
            pose: pose(&p),
            shape: parry3d_f64::shape::SharedShape::cuboid(
                h.size.x / 2.0,
                h.size.y / 2.0,
                h.size.z / 2.0,
            ),
            environment: true,
            self_pairs: true,
        });
    }
    let env = reference_env(scene);
    let self_pairs: BTreeSet<(String, String)> = model.self_pairs().into_iter().collect();
    let mut hits = BTreeSet::new();
    let mut min = f64::INFINITY;
    for s in shapes.iter().filter(|s| s.frame != 0 && s.environment) {
        for (name, p, shape) in &env {
            let d = query::distance(&s.pose, s.shape.as_ref(), p, shape.as_ref())
                .unwrap()
                .distance;
            min = min.min(d);
            if d <= MARGIN {
                hits.insert((s.body.clone(), name.clone()));
            }
        }
    }
    // The held box is a solid like the environment's: links meet it with their environment
    // primitives, and each other with their self-collision ones.
    let takes_part = |s: &RefShape, other: &RefShape| {
        if s.body == HELD_BOX || other.body == HELD_BOX {
            s.environment
        } else {
            s.self_pairs
        }
    };
    for a in &shapes {
        for b in &shapes {
            if self_pairs.contains(&(a.body.clone(), b.body.clone()))
                && takes_part(a, b)
                && takes_part(b, a)
            {
                let d = query::distance(&a.pose, a.shape.as_ref(), &b.pose, b.shape.as_ref())
                    .unwrap()
                    .distance;
                min = min.min(d);
                if d <= MARGIN {
                    hits.insert((a.body.clone(), b.body.clone()));
                }
            }
        }
    }
    (hits, min)
}

#[test]
fn the_model_reports_exactly_the_pairs_within_the_margin_on_random_configurations() {
    agrees_on_random_configurations(RobotModelId::Ur10e);
}

/// The H2515 checks its links against each other with Doosan's controller capsules and
/// against everything else with the mesh-bound ones.
#[test]
fn a_separate_self_collision_model_agrees_too() {
    let robot = RobotModel::load(RobotModelId::H2515).unwrap();
    assert!(
        robot
            .chain
            .links
            .iter()
            .any(|l| !l.self_collisions.is_empty())
    );
    agrees_on_random_configurations(RobotModelId::H2515);
}

fn agrees_on_random_configurations(id: RobotModelId) {
    let robot = RobotModel::load(id).unwrap();
    let gripper = EndEffector::new(GripperId::VacuumBlock, None);
    let scene = scene();
    let mut model = CollisionModel::new(&robot, Some(&gripper), &scene, MARGIN);
    let held = HeldBox {
        flange_from_box: gripper.flange_from_tcp * Isometry3::translation(0.0, 0.0, 0.12),
        size: Vector3::new(0.3, 0.2, 0.24),
    };
    let limits = robot.chain.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let (mut colliding, mut env_hits, mut self_hits, mut held_hits) = (0, 0, 0, 0);
    for k in 0..200 {
        // Every other configuration holds a box, to cover the attached body too.
        let holding = k % 2 == 1;
        if holding {
            model.hold_box(held);
        } else {
            model.release_box();
        }
        // Half over the whole joint range (mostly colliding), half around home (mostly free).
        let home = id.default_home();
        let q: robots::Joints = std::array::from_fn(|i| {
            if k % 4 < 2 {
                rng.random_range(limits[i].lower..=limits[i].upper)
            } else {
                home[i] + rng.random_range(-1.2..=1.2)
            }
        });
        let (expected, min) = reference_pairs(
            &robot,
            &gripper,
            &model,
            &scene,
            holding.then_some(&held),
            &q,
        );
        // Skip the measure-zero case of a distance within rounding of the margin.
        if (min - MARGIN).abs() < 1e-9 {
            continue;
        }
        let got: BTreeSet<(String, String)> = model.collisions(&q).into_iter().collect();
        assert_eq!(got, expected, "configuration {k}: {q:?}");
        assert_eq!(model.in_collision(&q), !expected.is_empty(), "{q:?}");
        // The fast stage alone is conservative: what it clears is clear.
        if !model.in_collision_conservative(&q) {
            assert!(expected.is_empty(), "cleared but {expected:?} at {q:?}");
        }
        let d = model.distance(&q);
        assert!((d - min).abs() < 1e-9, "distance {d} vs {min} at {q:?}");
        colliding += usize::from(!expected.is_empty());
        env_hits += usize::from(expected.iter().any(|(_, b)| b.len() == 1 || b == "post"));
        self_hits += usize::from(
            expected
                .iter()
                .any(|(_, b)| b.contains("link") || b == "gripper" || b == HELD_BOX),
        );
        held_hits += usize::from(expected.iter().any(|(a, _)| a == HELD_BOX));
    }
    // The comparison is only worth something if both outcomes and every kind of pair occur.
    assert!(
        (40..=160).contains(&colliding),
        "{colliding} of 200 colliding"
    );
    assert!(
        env_hits >= 10 && self_hits >= 10 && held_hits >= 5,
        "{env_hits} {self_hits} {held_hits}"
    );
}
