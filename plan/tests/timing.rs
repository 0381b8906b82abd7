//! Time parameterization on UR10 limits: a straight move against the continuous trapezoid,
//! random sparse (RRT-like) and dense (constrained-path-like) paths within every limit, also
//! resampled at the servoj period, a sharp corner, determinism, speed scaling and bad input.

use std::time::Instant;

use plan::{
    JointPath, LimitKind, LimitViolation, Limits, TimingError, Trajectory, check_limits,
    check_velocities, time_parameterize,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robots::{DOF, Joints, RobotModel};
use world::RobotModelId;

const SERVOJ: f64 = 0.002;

fn ur10() -> Limits {
    Limits::of(&RobotModel::load(RobotModelId::Ur10).unwrap()).unwrap()
}

/// Continuous minimum time over `d` from rest to rest: trapezoid, or triangle when the speed
/// limit is not reached.
fn trapezoid(d: f64, v: f64, a: f64) -> f64 {
    if d > v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// Continuous minimum time along the polyline stopping at every waypoint: per straight
/// segment, a trapezoid under the tightest joint's limits projected on its direction.
fn stop_at_every_waypoint(path: &JointPath, limits: &Limits) -> f64 {
    path.waypoints
        .windows(2)
        .map(|w| {
            let len = robots::joint_distance(&w[0], &w[1]);
            let tightest = |limit: &[f64; DOF]| {
                (0..DOF)
                    .map(|j| limit[j] * len / (w[1][j] - w[0][j]).abs())
                    .fold(f64::INFINITY, f64::min)
            };
            trapezoid(
                len,
                tightest(&limits.velocity),
                tightest(&limits.acceleration),
            )
        })
        .sum()
}

fn straight(joint: usize, from: f64, to: f64) -> JointPath {
    let mut a = [0.0; DOF];
    let mut b = [0.0; DOF];
    a[joint] = from;
    b[joint] = to;
    JointPath {
        waypoints: vec![a, b],
    }
}

/// Six random waypoints: what RRT-Connect gives after shortcutting.
fn sparse(seed: u64) -> JointPath {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    JointPath {
        waypoints: (0..6)
            .map(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0)))
            .collect(),
    }
}

/// 500 states along a random smooth curve, 0.003-0.03 rad apart, some with IK-like jitter:
/// what orientation-constrained and Cartesian straight-line planning give.
fn dense(seed: u64) -> JointPath {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centre: Joints = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
    let amp: Joints = std::array::from_fn(|_| rng.random_range(0.2..1.5));
    let freq: Joints = std::array::from_fn(|_| rng.random_range(0.3..1.5));
    let phase: Joints = std::array::from_fn(|_| rng.random_range(0.0..std::f64::consts::TAU));
    let jitter = if seed.is_multiple_of(2) { 0.0 } else { 1e-4 };
    let n = 500;
    JointPath {
        waypoints: (0..n)
            .map(|i| {
                let s = i as f64 / (n - 1) as f64;
                std::array::from_fn(|j| {
                    let noise = if i == 0 || i == n - 1 {
                        0.0
                    } else {
                        jitter * rng.random_range(-1.0..1.0)
                    };
                    centre[j]
                        + amp[j] * (std::f64::consts::TAU * freq[j] * s + phase[j]).sin()
                        + noise
                })
            })
            .collect(),
    }
}

/// Every property a result must have, whatever the path.
fn assert_executable(path: &JointPath, traj: &Trajectory, limits: &Limits, what: &str) {
    assert_eq!(traj.times.len(), traj.states.len(), "{what}");
    assert_eq!(traj.times[0], 0.0, "{what}");
    assert!(
        traj.times.windows(2).all(|t| t[1] > t[0]),
        "{what}: times not strictly increasing"
    );
    assert_eq!(traj.states[0], path.waypoints[0], "{what}: start");
    assert_eq!(
        traj.states.last(),
        path.waypoints.last(),
        "{what}: end state"
    );
    if let Err(v) = check_limits(traj, limits, 1e-6) {
        panic!("{what}: {v}");
    }
    let streamed = traj.resample(SERVOJ);
    assert_eq!(
        streamed.duration(),
        traj.duration(),
        "{what}: resampled end"
    );
    assert_eq!(streamed.states.last(), traj.states.last(), "{what}");
    assert!(
        streamed
            .times
            .windows(2)
            .all(|t| t[1] - t[0] <= SERVOJ * (1.0 + 1e-9)),
        "{what}: resample period"
    );
    // Corners make resampled accelerations larger (one period averages over a corner); the
    // velocities are averages of segment velocities, so they stay within the limits.
    if let Err(v) = check_velocities(&streamed, limits, 1e-6) {
        panic!("{what}: resampled: {v}");
    }
}

#[test]
fn straight_move_takes_the_trapezoid_time() {
    let limits = ur10();
    // Triangle on the shoulder, trapezoid on the wrist (v^2/a = pi rad < 6 rad), short elbow move.
    for (joint, d) in [(0, 1.0), (5, 6.0), (2, 0.3)] {
        let path = straight(joint, -d / 2.0, d / 2.0);
        let traj = time_parameterize(&path, &limits, 0.001).unwrap();
        assert_executable(&path, &traj, &limits, &format!("joint {joint}"));
        let t = trapezoid(d, limits.velocity[joint], limits.acceleration[joint]);
        let ratio = traj.duration() / t;
        assert!(
            (0.99..=1.01).contains(&ratio),
            "joint {joint} by {d} rad: {} s, trapezoid {t} s (ratio {ratio})",
            traj.duration()
        );
        // The peak speed reaches (nearly) the continuous one.
        let peak = traj
            .velocities()
            .iter()
            .map(|v| v[joint].abs())
            .fold(0.0, f64::max);
        let v_peak = limits.velocity[joint].min((limits.acceleration[joint] * d).sqrt());
        assert!(
            peak > 0.97 * v_peak,
            "joint {joint}: peak {peak} < {v_peak}"
        );
    }
}

#[test]
fn random_sparse_paths_stay_within_limits() {
    let limits = ur10();
    let (mut best, mut worst) = (f64::INFINITY, 0.0_f64);
    for seed in 0..200 {
        let path = sparse(seed);
        let traj = time_parameterize(&path, &limits, 0.01).unwrap();
        let what = format!("sparse seed {seed}");
        assert_executable(&path, &traj, &limits, &what);
        for q in &path.waypoints {
            assert!(traj.states.contains(q), "{what}: waypoint {q:?} lost");
        }
        // Near optimal: no slower than stopping at every waypoint with continuous trapezoids
        // (sharp corners force near stops at this resolution; mild ones are taken faster).
        let stop = stop_at_every_waypoint(&path, &limits);
        let ratio = traj.duration() / stop;
        best = best.min(ratio);
        worst = worst.max(ratio);
        assert!(ratio < 1.03, "{what}: {} s vs {stop} s", traj.duration());
    }
    println!("sparse: duration / stop-at-every-waypoint {best:.4} to {worst:.4}");
}

#[test]
fn dense_paths_stay_within_limits() {
    let limits = ur10();
    for seed in 0..40 {
        let path = dense(seed);
        // As given, and subdivided further.
        for resolution in [f64::INFINITY, 0.01] {
            let traj = time_parameterize(&path, &limits, resolution).unwrap();
            let what = format!("dense seed {seed} at {resolution}");
            assert_executable(&path, &traj, &limits, &what);
            if resolution.is_infinite() {
                assert_eq!(traj.states, path.waypoints, "{what}: states changed");
            }
        }
    }
}

#[test]
fn sharp_corner_slows_down() {
    let limits = ur10();
    let corner = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let path = JointPath {
        waypoints: vec![[0.0; DOF], corner, [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]],
    };
    let traj = time_parameterize(&path, &limits, 0.01).unwrap();
    assert_executable(&path, &traj, &limits, "corner");
    let speeds: Vec<f64> = traj
        .velocities()
        .iter()
        .map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    let at = traj.states.iter().position(|q| *q == corner).unwrap();
    let corner_speed = speeds[at - 1].max(speeds[at]);
    // The same 2 rad along a straight line, at the same distance from the start.
    let line = time_parameterize(&straight(0, 0.0, 2.0), &limits, 0.01).unwrap();
    let line_at = line.states.iter().position(|q| q[0] == 1.0).unwrap();
    let line_speed = line.velocities()[line_at][0].abs();
    assert!(
        corner_speed < 0.25 * line_speed,
        "corner {corner_speed} rad/s, straight {line_speed} rad/s"
    );
    println!("corner {corner_speed:.4} rad/s, straight {line_speed:.4} rad/s");
    assert!(corner_speed > 0.0);
    assert!(traj.duration() > line.duration());
}

#[test]
fn same_input_same_output_bit_for_bit() {
    let limits = ur10();
    for path in [sparse(7), dense(3)] {
        let a = time_parameterize(&path, &limits, 0.01).unwrap();
        let b = time_parameterize(&path, &limits, 0.01).unwrap();
        let bits = |t: &Trajectory| {
            (
                t.times.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                t.states
                    .iter()
                    .flat_map(|q| q.map(f64::to_bits))
                    .collect::<Vec<_>>(),
            )
        };
        assert_eq!(bits(&a), bits(&b));
    }
}

#[test]
fn halving_speed_limits_slows_long_moves() {
    let limits = ur10();
    // Speed-saturated: accelerations high enough that cruising dominates (v^2/a = 0.1 rad).
    let stiff = limits.scaled(1.0, 20.0).unwrap();
    let path = straight(0, -3.0, 3.0);
    let fast = time_parameterize(&path, &stiff, 0.001).unwrap();
    let slow = time_parameterize(&path, &stiff.scaled(0.5, 1.0).unwrap(), 0.001).unwrap();
    let ratio = slow.duration() / fast.duration();
    assert!(ratio >= 1.9, "half speed: {ratio} x");
    // On the real UR10 accelerations the same move spends a third of its time accelerating:
    // the continuous ratio is (6/v*2 + v/(2a)) / (6/v + v/a) = 1.625.
    let fast = time_parameterize(&path, &limits, 0.001).unwrap();
    let slow = time_parameterize(&path, &limits.scaled(0.5, 1.0).unwrap(), 0.001).unwrap();
    let ratio = slow.duration() / fast.duration();
    assert!((1.6..1.65).contains(&ratio), "half speed, UR10: {ratio} x");
    // Speeds by s and accelerations by s^2 stretch time by exactly 1/s, corners included.
    let path = sparse(11);
    let fast = time_parameterize(&path, &limits, 0.01).unwrap();
    let slow = time_parameterize(&path, &limits.scaled(0.5, 0.25).unwrap(), 0.01).unwrap();
    let ratio = slow.duration() / fast.duration();
    assert!((ratio - 2.0).abs() < 1e-6, "time scaling: {ratio} x");
}

#[test]
fn bad_input_gives_errors() {
    let limits = ur10();
    let path = sparse(0);
    let mut v = limits.velocity;
    v[2] = 0.0;
    assert!(matches!(
        Limits::new(v, limits.acceleration),
        Err(TimingError::BadLimit {
            kind: LimitKind::Velocity,
            joint: 2,
            ..
        })
    ));
    let mut a = limits.acceleration;
    a[4] = f64::NAN;
    assert!(matches!(
        Limits::new(limits.velocity, a),
        Err(TimingError::BadLimit {
            kind: LimitKind::Acceleration,
            joint: 4,
            ..
        })
    ));
    for (sv, sa) in [
        (0.0, 1.0),
        (1.0, -1.0),
        (f64::NAN, 1.0),
        (1.0, f64::INFINITY),
    ] {
        assert!(limits.scaled(sv, sa).is_err(), "scale {sv} {sa}");
    }
    // Limits built field by field are checked too.
    let bad = Limits {
        velocity: limits.velocity,
        acceleration: a,
    };
    assert!(matches!(
        time_parameterize(&path, &bad, 0.01),
        Err(TimingError::BadLimit { .. })
    ));
    assert_eq!(
        time_parameterize(&JointPath { waypoints: vec![] }, &limits, 0.01),
        Err(TimingError::EmptyPath)
    );
    for r in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            time_parameterize(&path, &limits, r),
            Err(TimingError::BadResolution(_))
        ));
    }
    let mut nan = path.clone();
    nan.waypoints[3][1] = f64::NAN;
    assert!(matches!(
        time_parameterize(&nan, &limits, 0.01),
        Err(TimingError::BadWaypoint { index: 3, .. })
    ));
    // One state, or the same state twice: at rest, zero duration.
    let q = path.waypoints[0];
    for waypoints in [vec![q], vec![q, q]] {
        let traj = time_parameterize(&JointPath { waypoints }, &limits, 0.01).unwrap();
        assert_eq!(traj.times, vec![0.0]);
        assert_eq!(traj.states, vec![q]);
        assert_eq!(traj.duration(), 0.0);
        assert_eq!(traj.sample(1.0), q);
        assert_eq!(traj.resample(SERVOJ), traj);
        assert!(traj.accelerations().is_empty());
        assert_eq!(check_limits(&traj, &limits, 0.0), Ok(()));
    }
}

#[test]
fn trajectory_quantities_follow_their_definitions() {
    let q = |x: f64| [x, 0.0, 0.0, 0.0, 0.0, -x];
    let traj = Trajectory {
        times: vec![0.0, 1.0, 3.0],
        states: vec![q(0.0), q(1.0), q(1.0)],
    };
    assert_eq!(traj.velocities(), vec![q(1.0), q(0.0)]);
    // Rest before: 1 / (1/2); interior: -1 / ((1 + 2) / 2); rest after: 0.
    assert_eq!(traj.accelerations(), vec![q(2.0), q(-2.0 / 3.0), q(0.0)]);
    assert_eq!(traj.sample(-1.0), q(0.0));
    assert_eq!(traj.sample(0.25), q(0.25));
    assert_eq!(traj.sample(2.0), q(1.0));
    assert_eq!(traj.sample(9.0), q(1.0));
    let r = traj.resample(0.4);
    assert_eq!(r.times.len(), 9); // 0, 0.4, ..., 2.8, then 3.0
    assert_eq!(r.times[8], 3.0);
    assert!((r.times[7] - 2.8).abs() < 1e-12);
    assert!((r.states[1][0] - 0.4).abs() < 1e-12);

    let limits = Limits::new([1.5; DOF], [2.5; DOF]).unwrap();
    assert_eq!(check_limits(&traj, &limits, 0.0), Ok(()));
    let tight = Limits::new([0.9; DOF], [2.5; DOF]).unwrap();
    assert_eq!(
        check_limits(&traj, &tight, 0.0),
        Err(LimitViolation {
            kind: LimitKind::Velocity,
            joint: 0,
            index: 0,
            value: 1.0,
            limit: 0.9
        })
    );
    let mut tight = Limits::new([1.5; DOF], [2.5; DOF]).unwrap();
    tight.acceleration[5] = 1.9;
    let err = check_limits(&traj, &tight, 0.0).unwrap_err();
    assert_eq!(
        (err.kind, err.joint, err.index),
        (LimitKind::Acceleration, 5, 0)
    );
    assert_eq!(err.value, -2.0);
    // Within the relative tolerance.
    assert_eq!(check_limits(&traj, &tight, 0.06), Ok(()));
    assert_eq!(check_velocities(&traj, &tight, 0.0), Ok(()));
}

/// `cargo test -p palletwin-plan --test timing -- --ignored --nocapture`
#[test]
#[ignore = "timing report, not a check"]
fn time_500_dense_states() {
    let limits = ur10();
    let path = dense(2);
    let mut runs = Vec::new();
    let mut traj = None;
    for _ in 0..21 {
        let start = Instant::now();
        traj = Some(time_parameterize(&path, &limits, f64::INFINITY).unwrap());
        runs.push(start.elapsed().as_secs_f64());
    }
    runs.sort_by(f64::total_cmp);
    let traj = traj.unwrap();
    println!(
        "{} states, {:.3} s trajectory: time_parameterize median {:.3} ms (min {:.3}, max {:.3})",
        traj.states.len(),
        traj.duration(),
        runs[runs.len() / 2] * 1e3,
        runs[0] * 1e3,
        runs[runs.len() - 1] * 1e3
    );
}
