//! Kinematics of the six cobots against independent implementations of the published tables
//! (kinematics.md): DH forward kinematics, closed-form and numeric IK, reach, Jacobian.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robots::ik::random_joints;
use robots::{IkOptions, IkSolver, Joints, RobotModel, pose_distance, wrap_pi};
use world::RobotModelId;

fn rot(axis: Vector3<f64>, angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_scaled_axis(axis * angle),
    )
}

/// Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha).
fn dh_standard(rows: &[(f64, f64, f64); 6], q: &Joints) -> Isometry3<f64> {
    let mut t = Isometry3::identity();
    for (i, &(a, d, alpha)) in rows.iter().enumerate() {
        t = t
            * rot(Vector3::z(), q[i])
            * Isometry3::translation(0.0, 0.0, d)
            * Isometry3::translation(a, 0.0, 0.0)
            * rot(Vector3::x(), alpha);
    }
    t
}

/// Modified (Craig) DH: Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i); rows (alpha, a, d, offset).
fn dh_modified(rows: &[(f64, f64, f64, f64); 6], q: &Joints) -> Isometry3<f64> {
    let mut t = Isometry3::identity();
    for (i, &(alpha, a, d, offset)) in rows.iter().enumerate() {
        t = t
            * rot(Vector3::x(), alpha)
            * Isometry3::translation(a, 0.0, 0.0)
            * rot(Vector3::z(), q[i] + offset)
            * Isometry3::translation(0.0, 0.0, d);
    }
    t
}

/// `base_link_from_tool0` from the kinematics.md DH tables, typed in independently of the URDFs.
fn reference_fk(id: RobotModelId, q: &Joints) -> Isometry3<f64> {
    let ur = |d1, a2, a3, d4, d5, d6| {
        [
            (0.0, d1, FRAC_PI_2),
            (a2, 0.0, 0.0),
            (a3, 0.0, 0.0),
            (0.0, d4, FRAC_PI_2),
            (0.0, d5, -FRAC_PI_2),
            (0.0, d6, 0.0),
        ]
    };
    let crx = |l2: f64| {
        [
            (0.0, 0.0, 0.245, 0.0),
            (-FRAC_PI_2, 0.0, 0.0, -FRAC_PI_2),
            (PI, l2, 0.0, 0.0),
            (-FRAC_PI_2, 0.0, -0.540, 0.0),
            (FRAC_PI_2, 0.0, 0.150, 0.0),
            (-FRAC_PI_2, 0.0, -0.160, 0.0),
        ]
    };
    match id {
        RobotModelId::Ur10 => {
            rot(Vector3::z(), PI)
                * dh_standard(&ur(0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922), q)
        }
        RobotModelId::Ur10e => {
            rot(Vector3::z(), PI)
                * dh_standard(&ur(0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655), q)
        }
        RobotModelId::Crx10ia => dh_modified(&crx(0.540), q) * rot(Vector3::x(), PI),
        RobotModelId::Crx10iaL => dh_modified(&crx(0.710), q) * rot(Vector3::x(), PI),
        RobotModelId::H2515 => dh_modified(
            &[
                (0.0, 0.0, 0.3443, 0.0),
                (-FRAC_PI_2, 0.0, 0.0099, -FRAC_PI_2),
                (0.0, 0.7595, 0.0, FRAC_PI_2),
                (FRAC_PI_2, 0.0, 0.6195, 0.0),
                (-FRAC_PI_2, 0.0, 0.0, 0.0),
                (FRAC_PI_2, 0.0, 0.121, 0.0),
            ],
            q,
        ),
        RobotModelId::Hc20dt => {
            dh_modified(
                &[
                    (0.0, 0.0, 0.380, 0.0),
                    (-FRAC_PI_2, 0.0, 0.0, -FRAC_PI_2),
                    (PI, 0.820, 0.0, 0.0),
                    (-FRAC_PI_2, 0.0, -0.880, 0.0),
                    (FRAC_PI_2, 0.0, 0.0, 0.0),
                    (-FRAC_PI_2, 0.0, -0.200, 0.0),
                ],
                q,
            ) * rot(Vector3::x(), PI)
        }
    }
}

fn models() -> Vec<RobotModel> {
    RobotModelId::ALL
        .iter()
        .map(|&id| RobotModel::load(id).unwrap_or_else(|e| panic!("{id}: {e}")))
        .collect()
}

#[test]
fn fk_of_every_model_matches_the_published_dh_tables() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for model in models() {
        let limits = model.chain.limits();
        let mut worst = 0.0_f64;
        for k in 0..2000 {
            let q = if k == 0 {
                [0.0; 6]
            } else {
                random_joints(&mut rng, &limits)
            };
            let ours = model.flange_pose(&q);
            let reference = reference_fk(model.id, &q);
            worst = worst.max(pose_distance(&ours, &reference));
        }
        // The issue asks for 1e-6 m / 1e-6 rad; the chain agrees to rounding.
        assert!(worst < 1e-9, "{}: worst FK difference {worst}", model.id);
    }
}

#[test]
fn zero_poses_match_kinematics_md() {
    let expect = [
        (RobotModelId::Crx10ia, [0.700, -0.150, 0.785]),
        (RobotModelId::Crx10iaL, [0.700, -0.150, 0.955]),
        (RobotModelId::H2515, [0.0, 0.0099, 1.8443]),
        (RobotModelId::Hc20dt, [1.080, 0.0, 1.200]),
        // UR: `base` -> tool0 is (a2 + a3, -(d4 + d6), d1 - d5); base_link is `base` turned pi.
        (RobotModelId::Ur10, [1.1843, 0.256141, 0.0116]),
        (RobotModelId::Ur10e, [1.18425, 0.2907, 0.06085]),
    ];
    for (id, xyz) in expect {
        let p = RobotModel::load(id)
            .unwrap()
            .flange_pose(&[0.0; 6])
            .translation
            .vector;
        assert!(
            (p - Vector3::from(xyz)).norm() < 1e-9,
            "{id}: zero pose {p:?}, expected {xyz:?}"
        );
    }
}

#[test]
fn ur_closed_form_ik_returns_the_generating_vector_among_exact_solutions() {
    for id in [RobotModelId::Ur10, RobotModelId::Ur10e] {
        let model = RobotModel::load(id).unwrap();
        assert!(matches!(model.ik_solver, IkSolver::UrClosedForm(_)), "{id}");
        let limits = model.chain.limits();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let opts = IkOptions::default();
        for k in 0..10_000 {
            let q: Joints = std::array::from_fn(|i| {
                rand::Rng::random_range(&mut rng, limits[i].lower..=limits[i].upper)
            });
            let pose = model.flange_pose(&q);
            let solutions = model.ik_all(&pose, &opts);
            assert!(!solutions.is_empty() && solutions.len() <= 8, "{id} #{k}");
            for s in &solutions {
                let err = pose_distance(&model.flange_pose(s), &pose);
                assert!(err < 1e-9, "{id} #{k}: solution {s:?} is {err} off");
                assert!(
                    model.chain.within_limits(s, 0.0),
                    "{id} #{k}: {s:?} out of limits"
                );
            }
            let found = solutions
                .iter()
                .any(|s| s.iter().zip(&q).all(|(a, b)| wrap_pi(a - b).abs() < 1e-6));
            assert!(found, "{id} #{k}: {q:?} not among {solutions:?}");
            // ik_near from the generating vector gives it back, wraps included.
            let near = model.ik_near(&pose, &q, &opts).unwrap();
            assert!(near.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6));
        }
    }
}

#[test]
fn numeric_ik_solves_at_least_995_permille_of_reachable_poses() {
    for id in [
        RobotModelId::Crx10ia,
        RobotModelId::Crx10iaL,
        RobotModelId::H2515,
        RobotModelId::Hc20dt,
    ] {
        let model = RobotModel::load(id).unwrap();
        assert!(matches!(model.ik_solver, IkSolver::Numeric));
        let limits = model.chain.limits();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let trials = 1000;
        let mut solved = 0;
        for k in 0..trials {
            let q = random_joints(&mut rng, &limits);
            let pose = model.flange_pose(&q);
            let opts = IkOptions {
                seed: k,
                ..IkOptions::default()
            };
            if let Some(s) = model.ik_near(&pose, &id.default_home(), &opts) {
                let err = pose_distance(&model.flange_pose(&s), &pose);
                assert!(err < 1e-8, "{id} #{k}: {err}");
                assert!(model.chain.within_limits(&s, 1e-12), "{id} #{k}: {s:?}");
                solved += 1;
            }
        }
        let rate = solved as f64 / trials as f64;
        eprintln!("{id}: numeric IK solved {solved}/{trials}");
        assert!(rate >= 0.995, "{id}: solved {solved}/{trials}");
    }
}

#[test]
fn numeric_ik_is_deterministic_for_a_seed() {
    let model = RobotModel::load(RobotModelId::Hc20dt).unwrap();
    let pose = model.flange_pose(&[0.3, 0.2, -0.4, 1.0, -0.7, 0.5]);
    let opts = IkOptions {
        seed: 42,
        attempts: 16,
        ..IkOptions::default()
    };
    let a = model.ik_all(&pose, &opts);
    let b = model.ik_all(&pose, &opts);
    assert_eq!(a, b);
    assert!(
        a.len() >= 2,
        "expected several distinct solutions, got {}",
        a.len()
    );
}

#[test]
fn unreachable_poses_give_no_solution() {
    for model in models() {
        let far = Isometry3::translation(5.0, 0.0, 1.0);
        let opts = IkOptions {
            attempts: 4,
            ..IkOptions::default()
        };
        assert!(model.ik_all(&far, &opts).is_empty(), "{}", model.id);
        assert!(
            model.ik_near(&far, &[0.0; 6], &opts).is_none(),
            "{}",
            model.id
        );
    }
}

#[test]
fn reach_from_the_chain_is_within_one_percent_of_table_1_1() {
    for model in models() {
        let reach = model.reach();
        let rated = model.datasheet.reach_m;
        eprintln!("{}: reach {reach:.5} m (rated {rated} m)", model.id);
        assert!(
            (reach - rated).abs() <= 0.01 * rated,
            "{}: chain reach {reach:.4} m vs rated {rated} m",
            model.id
        );
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for model in models() {
        let limits = model.chain.limits();
        for _ in 0..20 {
            let q = random_joints(&mut rng, &limits);
            let jac = model.chain.jacobian(&q);
            let base = model.flange_pose(&q);
            let h = 1e-6;
            for i in 0..6 {
                let mut qh = q;
                qh[i] += h;
                let moved = model.flange_pose(&qh);
                let dp = (moved.translation.vector - base.translation.vector) / h;
                let dr = (moved.rotation * base.rotation.inverse()).scaled_axis() / h;
                let col = jac.column(i);
                assert!((col.fixed_rows::<3>(0) - dp).norm() < 1e-5, "{}", model.id);
                assert!((col.fixed_rows::<3>(3) - dr).norm() < 1e-5, "{}", model.id);
            }
        }
    }
}

#[test]
fn default_homes_lie_within_limits_and_speeds_match_the_datasheets() {
    let deg = |v: [f64; 6]| v.map(f64::to_radians);
    // UR and FANUC share one speed table.
    let ur_fanuc = deg([120.0, 120.0, 180.0, 180.0, 180.0, 180.0]);
    let speeds = [
        (RobotModelId::Ur10, ur_fanuc),
        (RobotModelId::Ur10e, ur_fanuc),
        (RobotModelId::Crx10ia, ur_fanuc),
        (RobotModelId::Crx10iaL, ur_fanuc),
        (
            RobotModelId::H2515,
            deg([100.0, 80.0, 100.0, 180.0, 180.0, 225.0]),
        ),
        (
            RobotModelId::Hc20dt,
            deg([80.0, 80.0, 120.0, 130.0, 180.0, 180.0]),
        ),
    ];
    for (id, v) in speeds {
        let model = RobotModel::load(id).unwrap();
        assert!(model.chain.within_limits(&id.default_home(), 0.0), "{id}");
        for (i, l) in model.chain.limits().iter().enumerate() {
            assert!(
                (l.velocity - v[i]).abs() < 1e-3,
                "{id} joint {i}: {}",
                l.velocity
            );
        }
        assert!(model.chain.links.iter().any(|l| !l.collisions.is_empty()));
    }
}

#[test]
fn malformed_urdfs_give_errors_that_name_the_file() {
    let good = robots::urdf_source(RobotModelId::Crx10ia);
    let cases = [
        ("not xml", "<robot name=".to_string()),
        ("no flange", good.replace("\"tool0\"", "\"tip\"")),
        (
            "mesh collision",
            good.replacen(
                "<capsule radius=\"0.097\"",
                "<mesh filename=\"base.stl\"/><capsule radius=\"0.097\"",
                1,
            ),
        ),
        (
            "five joints",
            good.replace(
                "type=\"revolute\">\n    <parent link=\"J5_link\"",
                "type=\"fixed\">\n    <parent link=\"J5_link\"",
            ),
        ),
        ("empty", String::new()),
    ];
    for (what, xml) in cases {
        match robots::parse_urdf_chain(&xml, "bad.urdf") {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.starts_with("bad.urdf: "), "{what}: {msg}");
                assert!(!msg.contains('\n'), "{what}: {msg}");
            }
        }
    }
}

/// palletwin models the H2515 with exact pi/2 (the controller's DH); Doosan's ROS URDF writes
/// 1.571. Pin the size of that choice: the published table composed as written stays within
/// 0.6 mm / 1e-3 rad of our FK over the joint space.
#[test]
fn h2515_differs_from_the_published_ros_urdf_only_by_its_rounded_half_pi() {
    let r = 1.571;
    let table: [([f64; 3], [f64; 3]); 6] = [
        ([0.0, 0.0, 0.3443], [0.0, 0.0, 0.0]),
        ([0.0, 0.0099, 0.0], [0.0, -r, -r]),
        ([0.7595, 0.0, 0.0], [0.0, 0.0, r]),
        ([0.0, -0.6195, 0.0], [r, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [-r, 0.0, 0.0]),
        ([0.0, -0.121, 0.0], [r, 0.0, 0.0]),
    ];
    let published = |q: &Joints| {
        let mut t = Isometry3::identity();
        for (i, (xyz, rpy)) in table.iter().enumerate() {
            t =
                t * Isometry3::from_parts(
                    Translation3::new(xyz[0], xyz[1], xyz[2]),
                    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
                ) * rot(Vector3::z(), q[i]);
        }
        t
    };
    let model = RobotModel::load(RobotModelId::H2515).unwrap();
    let limits = model.chain.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let (mut dp, mut dr) = (0.0_f64, 0.0_f64);
    for _ in 0..2000 {
        let q = random_joints(&mut rng, &limits);
        let (a, b) = (model.flange_pose(&q), published(&q));
        dp = dp.max((a.translation.vector - b.translation.vector).norm());
        dr = dr.max(a.rotation.angle_to(&b.rotation));
    }
    assert!(dp < 6e-4 && dr < 1e-3, "{dp} m, {dr} rad");
    assert!(dp > 1e-4, "the rounding should show: {dp} m");
}
