//! The planner's hot path on the benchmark cell (UR10, HC mount, CP-centered base,
//! medium rack, h 0.5 m, d 0.3 m, 112 boxes), in the collision model the planner extracts the
//! first box in (`DepalCell::planning_model`), single thread:
//! - `check/*`: one configuration per call, `in_collision` (fast stage, then parry for what it
//!   cannot clear), `in_collision_exact` (parry behind a BVH, the checker before the fast
//!   stage) and `in_collision_conservative` (the fast stage alone), on configurations
//!   around the ready pose (mostly free, no early exit) and over the joint limits;
//! - `check_batch8/*`: the same configurations eight per call (`in_collision_batch`: f32
//!   lanes, the scalar check for what they cannot clear), per call of eight;
//! - `motion_validation/*`: one edge of 1 rad from the ready pose, checked by the rake
//!   (every state, in batches) and by certified bisection;
//! - `extraction_query`: planning the first box's whole extraction (grasp IK, approach, pick,
//!   retreat, transport), fresh memo.
//!
//! `cargo bench -p palletwin-plan --bench collision`

use criterion::{Criterion, criterion_group, criterion_main};
use plan::depal::{DepalCell, DepalOptions, DepalSpec, Memo, SearchTimes};
use plan::{EdgeValidation, RrtConfig, RrtConnect};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use world::RobotModelId;

fn cell() -> DepalCell {
    let spec = DepalSpec::BENCHMARK_CELL;
    DepalCell::new(&spec, &DepalOptions::default()).unwrap()
}

fn bench(c: &mut Criterion) {
    let cell = cell();
    let target = cell.first_target().unwrap();
    let home = cell.home().unwrap();
    let model = cell.planning_model(target).unwrap();
    let robot = robots::RobotModel::load(RobotModelId::Ur10).unwrap();
    let limits = robot.chain.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let random: Vec<robots::Joints> = (0..1024)
        .map(|_| std::array::from_fn(|i| rng.random_range(limits[i].lower..=limits[i].upper)))
        .collect();
    let near: Vec<robots::Joints> = (0..1024)
        .map(|_| std::array::from_fn(|i| home[i] + rng.random_range(-0.5..=0.5)))
        .collect();
    for (name, set) in [("near_ready", &near), ("random", &random)] {
        let colliding = set.iter().filter(|q| model.in_collision(q)).count();
        eprintln!("{name}: {colliding} of {} colliding", set.len());
        let mut k = 0;
        c.bench_function(&format!("check/{name}"), |b| {
            b.iter(|| {
                k = (k + 1) % set.len();
                black_box(model.in_collision(black_box(&set[k])))
            })
        });
        let mut k = 0;
        c.bench_function(&format!("check_exact/{name}"), |b| {
            b.iter(|| {
                k = (k + 1) % set.len();
                black_box(model.in_collision_exact(black_box(&set[k])))
            })
        });
        // Eight configurations per iteration: the per-configuration cost is an eighth.
        let mut k = 0;
        c.bench_function(&format!("check_batch8/{name}"), |b| {
            b.iter(|| {
                k = (k + 8) % (set.len() - 8);
                black_box(model.in_collision_batch(black_box(&set[k..k + 8])))
            })
        });
        let cleared = model.lanes_clear(set).iter().filter(|c| **c).count();
        eprintln!("{name}: the lanes alone clear {cleared} of {}", set.len());
        let mut k = 0;
        c.bench_function(&format!("check_conservative/{name}"), |b| {
            b.iter(|| {
                k = (k + 1) % set.len();
                black_box(model.in_collision_conservative(black_box(&set[k])))
            })
        });
    }
    // The rake explicitly: the checker's default is certified bisection (benched below).
    let checker = RrtConnect::new(&model, limits).with_edge_validation(EdgeValidation::Rake);
    let resolution = RrtConfig::default().edge_resolution;
    let far = near
        .iter()
        .map(|q| std::array::from_fn(|i| home[i] + (q[i] - home[i]) * 2.0))
        .find(|q: &robots::Joints| checker.segment_valid(&home, q, resolution))
        .expect("a free edge from the ready pose");
    let n = checker.edge_steps(&home, &far, resolution);
    let states: Vec<robots::Joints> = (1..=n)
        .map(|k| std::array::from_fn(|i| home[i] + (far[i] - home[i]) * k as f64 / n as f64))
        .collect();
    let cleared = model.lanes_clear(&states).iter().filter(|c| **c).count();
    eprintln!("motion_validation: {n} checked states, {cleared} cleared by the lanes alone");
    c.bench_function("motion_validation/rake", |b| {
        b.iter(|| black_box(checker.segment_valid(&home, black_box(&far), resolution)))
    });
    let certified = RrtConnect::new(&model, limits).with_edge_validation(EdgeValidation::Certified);
    c.bench_function("motion_validation/certified", |b| {
        b.iter(|| black_box(certified.segment_valid(&home, black_box(&far), resolution)))
    });
    let removed = vec![false; 112];
    let mut group = c.benchmark_group("extraction_query");
    group.sample_size(10);
    group.bench_function("first_box", |b| {
        b.iter(|| {
            let mut memo = Memo::default();
            let mut times = SearchTimes::default();
            black_box(cell.extract(target, &removed, &home, 1, &mut memo, &mut times))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
