//! Kinematics speed: FK, closed-form UR IK, numeric IK. `cargo bench -p palletwin-robots`.
//! Figures go to BENCHMARKS.md with the machine they ran on.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robots::ik::random_joints;
use robots::{IkOptions, Joints, RobotModel};
use std::hint::black_box;
use world::RobotModelId;

fn joint_samples(model: &RobotModel, n: usize, seed: u64) -> Vec<Joints> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let limits = model.chain.limits();
    (0..n).map(|_| random_joints(&mut rng, &limits)).collect()
}

fn fk(c: &mut Criterion) {
    let mut group = c.benchmark_group("fk");
    for id in [
        RobotModelId::Ur10e,
        RobotModelId::Crx10ia,
        RobotModelId::Hc20dt,
    ] {
        let model = RobotModel::load(id).unwrap();
        let qs = joint_samples(&model, 1024, 1);
        let mut k = 0;
        group.bench_function(id.as_str(), |b| {
            b.iter(|| {
                k = (k + 1) % qs.len();
                black_box(model.flange_pose(black_box(&qs[k])))
            })
        });
    }
    let model = RobotModel::load(RobotModelId::Ur10e).unwrap();
    let qs = joint_samples(&model, 1024, 2);
    let mut k = 0;
    group.bench_function("ur10e_all_links", |b| {
        b.iter(|| {
            k = (k + 1) % qs.len();
            black_box(model.chain.link_poses(black_box(&qs[k])))
        })
    });
    group.finish();
}

fn ur_ik(c: &mut Criterion) {
    let mut group = c.benchmark_group("ik_closed_form");
    for id in [RobotModelId::Ur10, RobotModelId::Ur10e] {
        let model = RobotModel::load(id).unwrap();
        let poses: Vec<_> = joint_samples(&model, 1024, 3)
            .iter()
            .map(|q| model.flange_pose(q))
            .collect();
        let opts = IkOptions::default();
        let mut k = 0;
        group.bench_function(format!("{}_all_solutions", id.as_str()), |b| {
            b.iter(|| {
                k = (k + 1) % poses.len();
                black_box(model.ik_all(black_box(&poses[k]), &opts))
            })
        });
    }
    group.finish();
}

fn numeric_ik(c: &mut Criterion) {
    let mut group = c.benchmark_group("ik_numeric");
    for id in [
        RobotModelId::Crx10ia,
        RobotModelId::Crx10iaL,
        RobotModelId::H2515,
        RobotModelId::Hc20dt,
    ] {
        let model = RobotModel::load(id).unwrap();
        let poses: Vec<_> = joint_samples(&model, 256, 4)
            .iter()
            .map(|q| model.flange_pose(q))
            .collect();
        let home = id.default_home();
        print_query_distribution(&model, &poses, &home);
        let mut k = 0;
        // One query from the home pose to a random reachable pose (restarts included when the
        // first descent fails), like a planner asking for a grasp configuration.
        group.bench_function(format!("{}_near_home", id.as_str()), |b| {
            b.iter_batched(
                || {
                    k = (k + 1) % poses.len();
                    (
                        poses[k],
                        IkOptions {
                            seed: k as u64,
                            ..IkOptions::default()
                        },
                    )
                },
                |(pose, opts)| black_box(model.ik_near(&pose, &home, &opts)),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

/// Criterion reports per-sample averages; planners care about single queries, so time each of
/// the poses once and print the median, p90 and max.
fn print_query_distribution(model: &RobotModel, poses: &[nalgebra::Isometry3<f64>], home: &Joints) {
    let mut times: Vec<f64> = poses
        .iter()
        .enumerate()
        .map(|(k, pose)| {
            let opts = IkOptions {
                seed: k as u64,
                ..IkOptions::default()
            };
            let t = std::time::Instant::now();
            black_box(model.ik_near(pose, home, &opts));
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let at = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
    println!(
        "ik_numeric/{} single queries ({}): median {:.1} us, p90 {:.1} us, max {:.1} us",
        model.id.as_str(),
        times.len(),
        at(0.5),
        at(0.9),
        at(1.0)
    );
}

criterion_group!(benches, fk, ur_ik, numeric_ik);
criterion_main!(benches);
