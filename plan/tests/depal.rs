//! The chapter 1 depalletization pipeline: what it extracts is really feasible (every state of
//! every segment re-checked against a fresh collision model, the held box level along the
//! whole transport, approach and retreat straight), its trajectories respect the joint limits,
//! and the same spec gives the same motions.

use nalgebra::Vector3;
use plan::depal::{DepalCell, DepalOptions, DepalResult, DepalSpec, GraspSide};
use plan::{
    CollisionModel, HeldBox, Limits, RrtConnect, UprightConstraint, check_limits, time_parameterize,
};
use world::{BasePolicy, CellConfig, MobileMount, RackSize, RobotModelId};

fn spec(pallet: RackSize, h: f64, d: f64) -> DepalSpec {
    DepalSpec {
        robot: RobotModelId::Ur10,
        mount: MobileMount::Hc,
        policy: BasePolicy::CpCentered,
        pallet,
        h,
        d,
    }
}

fn opts(max_boxes: usize) -> DepalOptions {
    DepalOptions {
        max_boxes: Some(max_boxes),
        ..DepalOptions::default()
    }
}

/// The states the planner checks along `path`: its edge steps (0.01 rad and the sweep bound).
fn planner_states(checker: &RrtConnect, path: &plan::JointPath) -> Vec<robots::Joints> {
    let w = &path.waypoints;
    let mut out = vec![w[0]];
    for s in w.windows(2) {
        let n = checker.edge_steps(&s[0], &s[1], 0.01);
        out.extend((1..=n).map(|k| {
            let t = k as f64 / n as f64;
            std::array::from_fn(|i| s[0][i] + (s[1][i] - s[0][i]) * t)
        }));
    }
    out
}

/// A fresh collision model of `scene` at `margin` with the solids `gone` left out.
fn model_without<'a>(
    cell: &DepalCell,
    scene: &world::Scene,
    margin: f64,
    gone: impl Iterator<Item = &'a String>,
) -> CollisionModel {
    let mut model = CollisionModel::new(&cell.robot, Some(&cell.gripper), scene, margin);
    for name in gone {
        assert!(model.set_enabled(name, false), "{name}");
    }
    model
}

/// Assert `model` is collision-free at every state of `states`; `what` names them.
fn assert_free(model: &CollisionModel, states: &[robots::Joints], what: &str) {
    for q in states {
        assert!(!model.in_collision(q), "{what}: {:?}", model.collisions(q));
    }
}

/// Re-check every extracted box of `result` from scratch, with a new collision model per box
/// and the boxes extracted before it gone:
/// - at the planner's own states (0.01 rad, 1 cm sweep), its claims: the robot at the margin,
///   the held box shrunk by margin + 1 mm per face (it starts on its support);
/// - at 0.005 rad in between, what the sweep bound guarantees there: nothing touches at margin
///   0, the held box sinks in by no more than 1 mm + half the 1 cm sweep;
/// - the tilt at every 0.01 rad state.
fn validate(cell: &DepalCell, result: &DepalResult) {
    let opts = DepalOptions::default();
    let limits = Limits::of(&cell.robot).unwrap();
    let mut gone: Vec<String> = Vec::new();
    for record in &result.extracted {
        let e = &record.extraction;
        // The cell with the mobile base where this pick put it (CP-centered moves it).
        let mut scenario = cell.scenario.clone();
        let CellConfig::Rack(rack) = &mut scenario.cell else {
            panic!("a rack cell")
        };
        let shift =
            e.world_from_base.translation.y - cell.scene.world_from_robot_base.translation.y;
        rack.y = Some(rack.y() + shift);
        let scene = world::Scene::build(&scenario);
        assert!(
            (scene.world_from_robot_base.translation.vector - e.world_from_base.translation.vector)
                .norm()
                < 1e-9
        );
        let without = || gone.iter().chain(std::iter::once(&record.name));
        let model = model_without(cell, &scene, opts.margin, without());
        let exact = model_without(cell, &scene, 0.0, without());
        // The pick with the box still standing there, the approach without it (the cup
        // touches it).
        let with_target = model_without(cell, &scene, opts.margin, gone.iter());
        let exact_with_target = model_without(cell, &scene, 0.0, gone.iter());
        for (name, path, model, exact) in [
            ("pick", &e.pick, &with_target, &exact_with_target),
            ("approach", &e.approach, &model, &exact),
        ] {
            let checker = RrtConnect::new(model, cell.robot.chain.limits());
            let what = format!("{} {name}", record.name);
            assert_free(model, &planner_states(&checker, path), &what);
            let between = format!("{what} between checked states");
            assert_free(exact, &path.interpolated(0.005), &between);
        }
        // Retreat and transport: at the planner's states its own model (the held box shrunk by
        // margin + 1 mm per face, as it starts on its support); between them margin 0, the box
        // shrunk by 1 mm + half the sweep.
        let size = cell.scene.scene_box(&record.name).unwrap().size;
        let shrink = 2.0 * (opts.margin + 0.001);
        let mut planned = model.clone();
        planned.hold_box(HeldBox {
            flange_from_box: e.flange_from_box,
            size: size.map(|s| s - shrink),
        });
        let mut between = exact.clone();
        between.hold_box(HeldBox {
            flange_from_box: e.flange_from_box,
            size: size.map(|s| s - 2.0 * (0.001 + plan::DEFAULT_MAX_SWEEP / 2.0)),
        });
        let c = UprightConstraint::new(
            &cell.robot.chain,
            e.world_from_base.inverse().rotation * Vector3::z(),
            e.flange_from_box.rotation * Vector3::z(),
            opts.tilt_tolerance,
        );
        for (name, path) in [("retreat", &e.retreat), ("transport", &e.transport)] {
            let checker = RrtConnect::new(&planned, cell.robot.chain.limits());
            let what = format!("{} {name}", record.name);
            assert_free(&planned, &planner_states(&checker, path), &what);
            let gap = format!("{what} between checked states");
            assert_free(&between, &path.interpolated(0.005), &gap);
            for q in path.interpolated(0.01) {
                assert!(
                    c.tilt(&q) <= opts.tilt_tolerance + 1e-9,
                    "{} {name}: box tilted {:.2} deg",
                    record.name,
                    c.tilt(&q).to_degrees()
                );
            }
        }
        // The approach is a straight line of the TCP, the retreat one or two (lift, then out).
        let tcp = |q: &robots::Joints| {
            (cell.robot.flange_pose(q) * cell.gripper.flange_from_tcp)
                .translation
                .vector
        };
        let straight = |p: &[Vector3<f64>]| {
            let (a, b) = (p[0], p[p.len() - 1]);
            let dir = (b - a).normalize();
            p.iter()
                .all(|x| ((x - a) - dir * (x - a).dot(&dir)).norm() < 1e-4)
        };
        let approach: Vec<Vector3<f64>> = e.approach.waypoints.iter().map(tcp).collect();
        assert!(
            straight(&approach),
            "{} approach: not straight",
            record.name
        );
        let retreat: Vec<Vector3<f64>> = e.retreat.waypoints.iter().map(tcp).collect();
        let n = retreat.len();
        assert!(
            straight(&retreat)
                || (1..n - 1).any(|m| straight(&retreat[..=m]) && straight(&retreat[m..])),
            "{} retreat: neither one nor two straight lines",
            record.name
        );
        // Every segment time-parameterizes within the joint limits.
        for (name, path) in e.segments() {
            let t = time_parameterize(path, &limits, 0.01).unwrap();
            check_limits(&t, &limits, 1e-6)
                .unwrap_or_else(|v| panic!("{} {name}: {v:?}", record.name));
        }
        assert!(record.motion_time_s.is_finite() && record.motion_time_s > 0.0);
        gone.push(record.name.clone());
    }
}

#[test]
fn extracted_boxes_are_feasible_level_and_within_limits() {
    let s = spec(RackSize::Medium, 0.5, 0.3);
    let cell = DepalCell::new(&s, &opts(6)).unwrap();
    let result = cell.run();
    assert_eq!(result.boxes_total, 112);
    assert_eq!(
        result.extracted.len(),
        6,
        "failures by stage: {:?}",
        result.failures
    );
    validate(&cell, &result);
    // Under the shelf the first boxes of the top layer come out from the front.
    assert!(result.count(GraspSide::Front) > 0);
    // Each extraction ran a pick and a transport search that found a path, inside the run.
    let t = result.search_times;
    assert!(t.pick_ok_s > 0.0 && t.transport_ok_s > 0.0, "{t:?}");
    let searched = t.pick_ok_s + t.pick_failed_s + t.transport_ok_s + t.transport_failed_s;
    assert!(
        searched <= result.wall_time_s,
        "{searched} s of searches in a {} s run",
        result.wall_time_s
    );
}

#[test]
fn the_same_spec_gives_the_same_motions() {
    let s = spec(RackSize::Low, 0.2, 0.4);
    let a = plan::depal::run(&s, &opts(3)).unwrap();
    let b = plan::depal::run(&s, &opts(3)).unwrap();
    assert!(
        !a.extracted.is_empty(),
        "nothing extracted: {:?}",
        a.failures
    );
    assert_eq!(a.extracted.len(), b.extracted.len());
    for (x, y) in a.extracted.iter().zip(&b.extracted) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.side, y.side);
        assert_eq!(x.extraction, y.extraction, "{}", x.name);
        assert_eq!(x.collision_checks, y.collision_checks);
    }
    assert_eq!(a.failures, b.failures);
}

#[test]
fn rake_and_certified_edges_extract_the_same_boxes_the_same_way() {
    let s = spec(RackSize::Low, 0.2, 0.4);
    let certified = plan::depal::run(&s, &opts(3)).unwrap();
    let rake = plan::depal::run(
        &s,
        &DepalOptions {
            edge_validation: plan::EdgeValidation::Rake,
            ..opts(3)
        },
    )
    .unwrap();
    assert!(!certified.extracted.is_empty());
    assert_eq!(rake.extracted.len(), certified.extracted.len());
    for (x, y) in rake.extracted.iter().zip(&certified.extracted) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.extraction, y.extraction, "{}", x.name);
    }
}

#[test]
fn a_run_says_why_boxes_did_not_come_off() {
    // Vertically mounted 0.1 m from the pallet: the shoulder housing, 0.23 m ahead of the
    // mobile base's front edge, is inside the load.
    let s = DepalSpec {
        mount: MobileMount::Vc,
        policy: BasePolicy::CpFixed,
        ..spec(RackSize::Low, 0.0, 0.1)
    };
    let r = plan::depal::run(&s, &opts(1)).unwrap();
    assert!(r.extracted.is_empty());
    assert!(
        r.not_started
            .as_deref()
            .is_some_and(|why| why.contains("initial configuration")),
        "{r:?}"
    );
    // 1.1 m from a high pallet at floor height: the top layers are out of reach, so the
    // run stops with every remaining box failed, and the failures say at which stage.
    let far = plan::depal::run(&spec(RackSize::High, 0.0, 1.1), &opts(200)).unwrap();
    assert!(far.not_started.is_none());
    assert!(far.extracted.len() < far.boxes_total, "{far:?}");
    assert!(
        far.failures[plan::depal::FailureStage::NoGraspIk as usize] > 0,
        "{:?}",
        far.failures
    );
}

#[test]
fn every_mount_unloads_boxes_onto_its_deposit() {
    // The thesis has the UR10 depalletize medium pallets in VC and VRC as well as HC; the
    // deposit spot must be reachable around the vertical extension. Each run is validated like
    // the HC one above.
    for (mount, policy, h, d) in [
        (MobileMount::Vc, BasePolicy::CpFixed, 0.4, 0.9),
        (MobileMount::Vrc, BasePolicy::CpShifted, 0.0, 0.2),
    ] {
        let s = DepalSpec {
            mount,
            policy,
            ..spec(RackSize::Medium, h, d)
        };
        let cell = DepalCell::new(&s, &opts(2)).unwrap();
        let result = cell.run();
        assert_eq!(
            result.extracted.len(),
            2,
            "{}: failures by stage {:?}",
            s.label(),
            result.failures
        );
        validate(&cell, &result);
    }
}

#[test]
fn the_reachable_deposit_takes_a_box_held_by_any_face_for_every_robot_and_mount() {
    // The thesis' eleven mobile robots (§1.2.2): the H2515 and the HC20DT in HC only. Only
    // the HC20DT's spot moves: at the default one, 0.37 m from its axis, it cannot put down a
    // box held by every face (its folded upper arm meets its forearm).
    use plan::depal::DepositRule;
    let mounts = [
        (MobileMount::Hc, BasePolicy::CpFixed),
        (MobileMount::Vc, BasePolicy::CpFixed),
        (MobileMount::Vrc, BasePolicy::CpShifted),
    ];
    for robot in [
        RobotModelId::Ur10,
        RobotModelId::Crx10ia,
        RobotModelId::Crx10iaL,
        RobotModelId::H2515,
        RobotModelId::Hc20dt,
    ] {
        let robot_mounts = match robot {
            RobotModelId::H2515 | RobotModelId::Hc20dt => &mounts[..1],
            _ => &mounts[..],
        };
        for &(mount, policy) in robot_mounts {
            let s = DepalSpec {
                robot,
                mount,
                policy,
                ..spec(RackSize::Medium, 0.4, 0.6)
            };
            let reachable = DepalOptions {
                deposit: DepositRule::Reachable,
                ..opts(1)
            };
            let fixed = DepalCell::new(&s, &opts(1)).unwrap();
            let cell = DepalCell::new(&s, &reachable).unwrap();
            let choice = cell.reachable_deposit();
            assert_eq!(choice.faces, GraspSide::ALL.to_vec(), "{}", s.label());
            assert_eq!(cell.deposit(), choice.mobile_base_from_box, "{}", s.label());
            let [x, y, _] = choice.mobile_base_from_box;
            assert!(
                (-0.32..=-0.08).contains(&y) && x.abs() <= 0.52,
                "{}: {x}, {y}",
                s.label()
            );
            let moved = cell.deposit() != fixed.deposit();
            assert_eq!(moved, robot == RobotModelId::Hc20dt, "{}", s.label());
        }
    }
}

#[test]
fn lower_layer_boxes_come_out_from_the_top_once_the_box_above_is_gone() {
    // A low pallet: the top layer's front boxes come out from the front; the first layer's box
    // under each then has room for the gripper but not to lift clear of its neighbours, so it
    // lifts 2 cm and slides out. Validated like the others (the retreat as two lines).
    let s = spec(RackSize::Low, 0.2, 0.5);
    let cell = DepalCell::new(&s, &opts(8)).unwrap();
    let result = cell.run();
    assert_eq!(result.extracted.len(), 8, "{:?}", result.failures);
    let top: Vec<&plan::depal::BoxRecord> = result
        .extracted
        .iter()
        .filter(|b| b.side == GraspSide::Top)
        .collect();
    assert!(!top.is_empty(), "no top grasp in the first 8 boxes");
    assert!(
        top.iter().all(|b| b.layer == 0),
        "top grasps under the shelf?"
    );
    validate(&cell, &result);
}

#[test]
fn every_cobot_starts_from_a_collision_free_ready_pose() {
    // The H2515's mesh-bound link_2 and link_4 capsules overlap once the elbow folds past
    // ~135 deg, which every ready pose near its base needs: link against link it is checked
    // with Doosan's controller capsules, and it starts.
    for robot in [
        RobotModelId::Ur10,
        RobotModelId::Crx10ia,
        RobotModelId::Crx10iaL,
        RobotModelId::H2515,
        RobotModelId::Hc20dt,
    ] {
        let s = DepalSpec {
            robot,
            policy: BasePolicy::CpFixed,
            ..spec(RackSize::Medium, 0.5, 0.5)
        };
        let cell = DepalCell::new(&s, &opts(1)).unwrap();
        assert!(cell.home().is_some(), "{}: no ready pose", s.label());
    }
}

#[test]
fn ready_near_picks_the_ready_pose_branch() {
    // UR10 on the VRC plate at d 0.1: both elbow branches have a free solution at the first
    // ready TCP position. By default the one nearest the home (elbow up, q3 > 0) is taken;
    // `ready_near` in the other branch takes that one, at the same TCP.
    let s = DepalSpec {
        mount: MobileMount::Vrc,
        policy: BasePolicy::CpShifted,
        ..spec(RackSize::Medium, 0.2, 0.1)
    };
    let by_home = DepalCell::new(&s, &opts(1)).unwrap().home().unwrap();
    let near: robots::Joints = [165.0f64, -105.0, -82.0, -173.0, 75.0, 0.0].map(f64::to_radians);
    let o = DepalOptions {
        ready_near: Some(near),
        ..opts(1)
    };
    let cell = DepalCell::new(&s, &o).unwrap();
    let by_near = cell.home().unwrap();
    assert!(by_home[2] > 0.0, "default ready pose {by_home:?}");
    assert!(
        by_near[2] < 0.0,
        "ready pose near the other branch {by_near:?}"
    );
    let model = robots::RobotModel::load(RobotModelId::Ur10).unwrap();
    let (a, b) = (model.flange_pose(&by_home), model.flange_pose(&by_near));
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-6);
    assert!(robots::joint_distance(&by_near, &near) < robots::joint_distance(&by_home, &near));
}

#[test]
fn the_hc20dt_forearm_leaves_room_for_its_grasps() {
    // A single capsule over the HC20DT forearm and its offset wrist housing (r 0.133 m, kinematics.md
    // §7) put the forearm into the boxes beside the target: 11 boxes of this pallet came off.
    // Two capsules fitted to the mesh (scripts/fit_capsules.py) leave room for them.
    let s = DepalSpec {
        robot: RobotModelId::Hc20dt,
        policy: BasePolicy::CpFixed,
        ..spec(RackSize::Medium, 0.3, 0.7)
    };
    let cell = DepalCell::new(&s, &opts(16)).unwrap();
    let result = cell.run();
    assert_eq!(result.extracted.len(), 16, "{:?}", result.failures);
    validate(&cell, &result);
}

#[test]
fn a_candidate_whose_searches_keep_failing_is_given_up() {
    // CP-fixed at floor height 0.1 m from a medium pallet: the first boxes' failed picks are
    // retried after every success (each success removes a box their searches touched).
    // Giving a candidate up after one failed search saves those searches; on this run it
    // keeps the same boxes.
    let s = DepalSpec {
        policy: BasePolicy::CpFixed,
        ..spec(RackSize::Medium, 0.0, 0.1)
    };
    let run = |max_search_failures| {
        let o = DepalOptions {
            max_search_failures,
            ..opts(6)
        };
        plan::depal::run(&s, &o).unwrap()
    };
    let (once, always) = (run(1), run(usize::MAX));
    let names = |r: &DepalResult| {
        r.extracted
            .iter()
            .map(|b| b.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(names(&once), names(&always));
    assert!(!once.extracted.is_empty(), "{:?}", once.failures);
    assert!(
        once.failures[plan::depal::FailureStage::Pick as usize] > 0,
        "no failed pick to give up: {:?}",
        once.failures
    );
    assert!(
        once.collision_checks < always.collision_checks,
        "given up after one failed search: {} checks, retried every time: {}",
        once.collision_checks,
        always.collision_checks
    );
}

#[test]
fn the_way_back_from_a_face_the_gripper_failed_to_seal_on_leaves_that_box() {
    // The controller restores a box it could not seal on and plans back from the face, where
    // the gripper (pressed on it) is in collision with it: the back-off along the tool leaves
    // it, everything after must be free of it.
    let cell = DepalCell::new(&spec(RackSize::Medium, 0.5, 0.3), &opts(1)).unwrap();
    let mut state = cell.start();
    let record = cell.next_extraction(&mut state).unwrap().clone();
    let e = &record.extraction;
    let target = cell.box_index(&record.name).unwrap();
    state.restore(target);
    let on_face = *e.approach.waypoints.last().unwrap();
    let base = cell.world_from_mobile_base(&e.world_from_base);
    let home = cell.home().unwrap();
    let standoff = cell.options().standoff;
    let blocked = cell.free_path(&state, &base, &on_face, &home, standoff, None, 7);
    assert!(
        blocked.is_err(),
        "the face itself is in the box: {blocked:?}"
    );
    let path = cell
        .free_path(&state, &base, &on_face, &home, standoff, Some(target), 7)
        .unwrap();
    assert_eq!(path.waypoints.first(), Some(&on_face));
    assert_eq!(path.waypoints.last(), Some(&home));
}

/// The ready pose follows the link geometry (the first TCP offset with a collision-free IK
/// solution), and `ready_geometry` keeps it where another geometry puts it: the HC20DT in
/// `HC cp-fixed medium h 0.4 d 0.7` starts elsewhere with hulls than with capsules.
#[test]
fn the_ready_pose_can_be_chosen_in_another_link_geometry() {
    use robots::LinkGeometry;
    let spec = DepalSpec {
        robot: RobotModelId::Hc20dt,
        mount: MobileMount::Hc,
        policy: BasePolicy::CpFixed,
        pallet: RackSize::Medium,
        h: 0.4,
        d: 0.7,
    };
    let home = |geometry, ready_geometry| {
        let opts = DepalOptions {
            geometry,
            ready_geometry,
            ..DepalOptions::default()
        };
        DepalCell::new(&spec, &opts).unwrap().home().unwrap()
    };
    let capsules = home(LinkGeometry::Capsules, None);
    let hulls = home(LinkGeometry::Hulls, None);
    assert_ne!(capsules, hulls, "the geometry moves the ready pose here");
    assert_eq!(
        home(LinkGeometry::Hulls, Some(LinkGeometry::Capsules)),
        capsules
    );
    assert_eq!(home(LinkGeometry::Hulls, Some(LinkGeometry::Hulls)), hulls);
}
