//! The collision model's fast stage (spheres against oriented boxes in a grid) is conservative
//! on random configurations of every robot in every cell kind: whenever it clears a
//! configuration, the exact model (parry behind its own AABB broad phase, `collisions`) finds
//! no pair within the margin; and `in_collision`, the fast stage with parry behind it, gives
//! the exact answer; and the states its clearance certifies along an edge
//! (`certified_steps`) are free; the batched check (`in_collision_batch`) gives
//! `in_collision`'s answers and its lanes never clear a colliding configuration. The share of configurations the fast stage alone rejects but the exact
//! model accepts is printed (`cargo test -p palletwin-plan --test fast_stage -- --nocapture`).

use nalgebra::{Isometry3, Vector3};
use plan::depal::{DepalCell, DepalOptions, DepalSpec};
use plan::{CollisionModel, HeldBox};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robots::{EndEffector, Joints, RobotModel};
use world::tamp::TampProblem;
use world::{BasePolicy, MobileMount, RackSize, RobotModelId};

/// Configurations per cell (half over the joint limits, half near the ready pose; every other
/// one holding a box).
const SAMPLES: usize = 400;

struct Tally {
    configurations: usize,
    exact_free: usize,
    rejected_but_free: usize,
    /// Configurations whose clearance certified at least one neighbouring edge state.
    certified_states: usize,
    /// Free configurations of the batches, and how many of them the lanes alone cleared.
    lane_free: usize,
    lane_cleared: usize,
}

fn compare(
    label: &str,
    model: &mut CollisionModel,
    robot: &RobotModel,
    ready: Joints,
    seed: u64,
) -> Tally {
    let limits = robot.chain.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let held = HeldBox {
        flange_from_box: Isometry3::translation(0.0, 0.0, 0.25),
        size: Vector3::new(0.3, 0.2, 0.24),
    };
    let mut tally = Tally {
        configurations: 0,
        exact_free: 0,
        rejected_but_free: 0,
        certified_states: 0,
        lane_free: 0,
        lane_cleared: 0,
    };
    for k in 0..SAMPLES {
        if k % 2 == 1 {
            model.hold_box(held);
        } else {
            model.release_box();
        }
        let q: Joints = std::array::from_fn(|i| {
            if k % 4 < 2 {
                rng.random_range(limits[i].lower..=limits[i].upper)
            } else {
                ready[i] + rng.random_range(-0.8..=0.8)
            }
        });
        let exact_free = model.collisions(&q).is_empty();
        let cleared = !model.in_collision_conservative(&q);
        assert!(
            !cleared || exact_free,
            "{label}: the fast stage cleared {q:?}, but {:?} are within the margin",
            model.collisions(&q)
        );
        assert_eq!(model.in_collision(&q), !exact_free, "{label}: {q:?}");
        // The batched check gives in_collision's answers: q and 7 states around it (some
        // in collision, some not) in one batch.
        let batch: Vec<Joints> = (0..8)
            .map(|j| {
                let spread = 0.05 * j as f64;
                std::array::from_fn(|i| q[i] + rng.random_range(-spread..=spread))
            })
            .collect();
        let answers = model.in_collision_batch(&batch);
        let lanes = model.lanes_clear(&batch);
        for ((p, answer), clear) in batch.iter().zip(&answers).zip(&lanes) {
            let scalar = model.in_collision(p);
            assert_eq!(*answer, scalar, "{label}: batched {p:?}");
            assert!(
                !(*clear && scalar),
                "{label}: the lanes cleared a colliding {p:?}"
            );
            tally.lane_free += usize::from(!scalar);
            tally.lane_cleared += usize::from(*clear);
        }
        assert_eq!(model.in_collision_exact(&q), !exact_free, "{label}: {q:?}");
        // What the clearance certifies along a random edge through q is free.
        let step: Joints = std::array::from_fn(|_| rng.random_range(-0.01..=0.01));
        let m = model.certified_steps(&q, &step);
        if m > 0 {
            assert!(
                exact_free,
                "{label}: {m} steps certified around a colliding {q:?}"
            );
            tally.certified_states += 1;
            for k in [1, m.div_ceil(2), m].map(|k| k.min(400) as f64) {
                for sign in [-1.0, 1.0] {
                    let p: Joints = std::array::from_fn(|i| q[i] + sign * k * step[i]);
                    assert!(
                        model.collisions(&p).is_empty(),
                        "{label}: {m} steps certified from {q:?} along {step:?}, but {:?} at {k}",
                        model.collisions(&p)
                    );
                }
            }
        }
        tally.configurations += 1;
        tally.exact_free += usize::from(exact_free);
        tally.rejected_but_free += usize::from(exact_free && !cleared);
    }
    model.release_box();
    tally
}

fn report(label: &str, t: &Tally) {
    println!(
        "{label:<40} {:>4} configurations, {:>4} free, {:>4} of them rejected by the fast stage alone ({:.1} %), {:>4} certifying neighbours; batches: {} free, {:.1} % of them cleared by the lanes alone",
        t.configurations,
        t.exact_free,
        t.rejected_but_free,
        100.0 * t.rejected_but_free as f64 / t.exact_free.max(1) as f64,
        t.certified_states,
        t.lane_free,
        100.0 * t.lane_cleared as f64 / t.lane_free.max(1) as f64
    );
}

#[test]
fn the_fast_stage_is_conservative_for_every_robot_in_every_rack_cell() {
    let (mut free, mut rejected) = (0, 0);
    for robot_id in RobotModelId::ALL {
        let robot = RobotModel::load(robot_id).unwrap();
        for (mount, policy) in [
            (MobileMount::Hc, BasePolicy::CpCentered),
            (MobileMount::Vc, BasePolicy::CpFixed),
            (MobileMount::Vrc, BasePolicy::CpShifted),
        ] {
            if mount != MobileMount::Hc && !robot_id.supports_vertical_mount() {
                continue;
            }
            for pallet in [RackSize::Low, RackSize::High] {
                let spec = DepalSpec {
                    robot: robot_id,
                    mount,
                    policy,
                    pallet,
                    h: 0.5,
                    d: 0.3,
                };
                let cell = DepalCell::new(&spec, &DepalOptions::default()).unwrap();
                let Some(ready) = cell.home() else { continue };
                let mut model = cell.planning_model(cell.first_target().unwrap()).unwrap();
                let t = compare(&spec.label(), &mut model, &robot, ready, 7);
                report(&spec.label(), &t);
                free += t.exact_free;
                rejected += t.rejected_but_free;
            }
        }
    }
    println!(
        "rack cells: {rejected} of {free} free configurations rejected by the fast stage alone ({:.1} %)",
        100.0 * rejected as f64 / free.max(1) as f64
    );
    assert!(
        free > 500,
        "{free} free configurations: too few to say anything"
    );
}

/// The same with every link shaped as its vendor mesh's convex hull (`--geometry hulls`): the
/// fast stage bounds a hull by spheres over its box, parry checks the hull itself.
#[test]
fn the_fast_stage_is_conservative_with_convex_hull_links() {
    let (mut free, mut rejected) = (0, 0);
    for (robot_id, mount, policy) in [
        (
            RobotModelId::Hc20dt,
            MobileMount::Hc,
            BasePolicy::CpCentered,
        ),
        (RobotModelId::Ur10, MobileMount::Vc, BasePolicy::CpFixed),
        (RobotModelId::H2515, MobileMount::Hc, BasePolicy::CpFixed),
    ] {
        let geometry = robots::LinkGeometry::Hulls;
        let robot = RobotModel::load_with(robot_id, geometry).unwrap();
        let spec = DepalSpec {
            robot: robot_id,
            mount,
            policy,
            pallet: RackSize::Medium,
            h: 0.5,
            d: 0.3,
        };
        let opts = DepalOptions {
            geometry,
            ..DepalOptions::default()
        };
        let cell = DepalCell::new(&spec, &opts).unwrap();
        let Some(ready) = cell.home() else { continue };
        let mut model = cell.planning_model(cell.first_target().unwrap()).unwrap();
        let label = format!("{} hulls", spec.label());
        let t = compare(&label, &mut model, &robot, ready, 11);
        report(&label, &t);
        free += t.exact_free;
        rejected += t.rejected_but_free;
    }
    assert!(
        free > 200,
        "{free} free configurations: too few to say anything"
    );
    println!(
        "hull cells: {rejected} of {free} free configurations rejected by the fast stage alone"
    );
}

#[test]
fn the_fast_stage_is_conservative_in_the_cart_and_table_cells() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut scenarios: Vec<(String, world::Scenario)> = ["default.toml", "cart-heavy.toml"]
        .iter()
        .map(|f| {
            let s = world::Scenario::load(&root.join("scenarios").join(f)).unwrap();
            (f.to_string(), s)
        })
        .collect();
    for task in ["transfer1", "extraction", "culprit", "regrasping"] {
        let path = root.join(format!("scenarios/tamp/{task}.toml"));
        let problem = TampProblem::load(&path).unwrap();
        scenarios.push((task.to_string(), problem.scenario(1)));
    }
    for (label, scenario) in scenarios {
        let robot = RobotModel::load(scenario.robot.model).unwrap();
        let gripper = EndEffector::new(scenario.gripper.model, scenario.gripper.cup());
        let scene = world::Scene::build(&scenario);
        let mut model = CollisionModel::new(&robot, Some(&gripper), &scene, 0.01);
        let t = compare(&label, &mut model, &robot, robot.id.default_home(), 8);
        report(&label, &t);
        assert!(t.exact_free > 10, "{label}: {} free", t.exact_free);
    }
}

/// `CollisionModel::sphere_model` hands another checker (scripts/ompl_side_by_side.py) the fast
/// stage's geometry: its frames, placed from the exported chain, put the flange where the
/// robot's chain does; and whenever the exported spheres are all clear of the exported boxes and
/// of each other's (self pairs) by the margin, the exact model finds no pair within it.
#[test]
fn the_exported_sphere_model_places_the_robot_and_holds_its_shapes() {
    use nalgebra::{Translation3, UnitQuaternion};
    let cell = DepalCell::new(&DepalSpec::BENCHMARK_CELL, &DepalOptions::default()).unwrap();
    let target = cell.first_target().unwrap();
    let home = cell.home().unwrap();
    let mut model = cell.planning_model(target).unwrap();
    model.hold_box(HeldBox {
        flange_from_box: Isometry3::translation(0.0, 0.0, 0.25),
        size: Vector3::new(0.3, 0.2, 0.24),
    });
    let m = model.sphere_model();
    assert_eq!(m.prims.len(), m.cuboids.len());
    assert!(
        m.cuboids.iter().filter(|c| c.is_some()).count() >= 1,
        "the held box is a cuboid"
    );
    assert!(!m.boxes.is_empty() && !m.self_pairs.is_empty());
    let limits = cell.robot.chain.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut sphere_free, mut exact_free) = (0, 0);
    for k in 0..600 {
        let q: Joints = std::array::from_fn(|i| {
            if k % 2 == 0 {
                home[i] + rng.random_range(-0.6..0.6)
            } else {
                rng.random_range(limits[i].lower..limits[i].upper)
            }
        });
        let mut frames = vec![m.world_from_base];
        for i in 0..robots::DOF {
            let turn = UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(m.joint_axes[i]),
                q[i],
            );
            let next = frames[i]
                * m.joint_origins[i]
                * Isometry3::from_parts(Translation3::identity(), turn);
            frames.push(next);
        }
        frames.push(frames[robots::DOF] * m.flange_offset);
        let want = m.world_from_base * cell.robot.chain.flange_pose(&q);
        assert!(
            (frames[robots::DOF + 1].translation.vector - want.translation.vector).norm() < 1e-9
        );
        let placed: Vec<Vec<(Vector3<f64>, f64)>> = m
            .prims
            .iter()
            .map(|(f, spheres)| {
                spheres
                    .iter()
                    .map(|(c, r)| (frames[*f].transform_point(&(*c).into()).coords, *r))
                    .collect()
            })
            .collect();
        let env_clear = m.environment_prims.iter().all(|&i| {
            placed[i].iter().all(|(c, r)| {
                m.boxes.iter().all(|(pose, half)| {
                    let local = pose.inverse_transform_point(&(*c).into()).coords;
                    let out = local.abs() - half;
                    out.map(|v| v.max(0.0)).norm() > r + m.margin
                })
            })
        });
        let self_clear = m.self_pairs.iter().all(|&(i, j)| {
            placed[i].iter().all(|(ci, ri)| {
                placed[j]
                    .iter()
                    .all(|(cj, rj)| (ci - cj).norm() > ri + rj + m.margin)
            })
        });
        let exact = model.collisions(&q).is_empty();
        if env_clear && self_clear {
            sphere_free += 1;
            assert!(
                exact,
                "the exported spheres clear {q:?}, the exact model does not"
            );
        }
        exact_free += usize::from(exact);
    }
    eprintln!("exported spheres clear {sphere_free} of {exact_free} free configurations");
    assert!(sphere_free > 0);
}
