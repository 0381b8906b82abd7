//! One controller, two backends (issue 6): the palletization cycle run in-process on the twin,
//! and the very same controller over RTDE against the twin behind the virtual UR controller.
//! Both must place the box, within 2 mm of each other: only timing separates them.

use palletwin::episode::{self, Cell, Controller, Outcome};
use robots::ur::{UrOptions, UrRobot, UrTarget};
use sim::Twin;
use sim::virtual_ur::{ServeConfig, VirtualUr};

/// The episodes over RTDE run one at a time: each client keeps a real-time servo loop, and
/// three of them beside their in-process twins on two cores left a client late enough for a
/// tracking error (0.02 rad) about once in five runs.
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn real_time() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// The default cart cell with one box on the source pallet, touched once on the peg (M2).
fn scenario() -> world::Scenario {
    let mut s = world::default_scenario().unwrap();
    for p in &mut s.pallets {
        if let Some(l) = p.load.as_mut() {
            l.columns = 1;
        }
    }
    s
}

fn controller(cell: &Cell) -> (Controller, episode::CycleTargets) {
    let points = control::contacts::configuration("M2").unwrap();
    // The twin's calibrated outline shrink for an empty box (docs/results/chapter4.md).
    episode::palletize_controller(cell, points, [0.0066, 0.0061]).unwrap()
}

/// The addresses a client connects to for `server`.
fn target_of(server: &VirtualUr<Twin>) -> UrTarget {
    UrTarget {
        host: "127.0.0.1".into(),
        rtde_port: server.rtde_addr().port(),
        dashboard_port: server.dashboard_addr().port(),
        script_port: server.script_addrs()[0].port(),
    }
}

#[test]
fn the_same_cycle_places_the_box_in_process_and_over_rtde() {
    let _one_at_a_time = real_time();
    let scenario = scenario();
    let cell = Cell::new(&scenario).unwrap();

    let mut twin = Twin::build(&scenario).unwrap();
    let (mut local, targets) = controller(&cell);
    let first = targets[0].0.clone();
    let report = episode::run(&mut twin, &cell, &mut local, &first, 300.0, None).unwrap();
    assert_eq!(report.outcome, Outcome::Completed, "{:?}", report.failure);
    let in_process = episode::placements(&twin, &local, &targets);

    // Twice real time: a client late by some wall time drifts twice that in the twin's time,
    // and at 4x a late client crossed the follower's 0.02 rad tracking limit now and then.
    let config = ServeConfig {
        speedup: 2.0,
        ..ServeConfig::ephemeral()
    };
    let server = VirtualUr::start(Twin::build(&scenario).unwrap(), config).unwrap();
    let target = target_of(&server);
    // Built before connecting: the program's watchdog stops an arm that waits 100 ms for its
    // first command.
    let (mut remote, _) = controller(&cell);
    let mut robot = UrRobot::connect(cell.model(), &target, UrOptions::default()).unwrap();
    let report_rtde = episode::run(&mut robot, &cell, &mut remote, &first, 300.0, None).unwrap();
    drop(robot);
    let stats = server.stats();
    let served = server.shutdown();
    assert_eq!(
        report_rtde.outcome,
        Outcome::Completed,
        "{:?}",
        report_rtde.failure
    );
    let over_rtde = episode::placements(&served, &remote, &targets);

    for (a, b) in in_process.iter().zip(&over_rtde) {
        assert!(a.failure.is_none() && b.failure.is_none(), "{a:?} {b:?}");
        assert!(a.error_xy_m < 0.01 && b.error_xy_m < 0.01, "{a:?} {b:?}");
        let pa = twin.box_pose(&a.object).unwrap().translation.vector;
        let pb = served.box_pose(&b.object).unwrap().translation.vector;
        let d = (pa - pb).norm();
        assert!(
            d < 0.002,
            "{}: in-process and RTDE placements {:.2} mm apart",
            a.object,
            d * 1e3
        );
        eprintln!(
            "{}: in-process {:.2} mm / RTDE {:.2} mm from target, {:.3} mm apart; {} cycles, {} overruns",
            a.object,
            a.error_xy_m * 1e3,
            b.error_xy_m * 1e3,
            d * 1e3,
            stats.cycles,
            stats.overruns
        );
    }
    // The same phases in the same order, at nearly the same times.
    let names =
        |r: &episode::EpisodeReport| r.phases.iter().map(|p| p.1.clone()).collect::<Vec<_>>();
    assert_eq!(names(&report), names(&report_rtde));
}

/// The probe pushing in UR force mode (issue 27), in-process and over RTDE, where the
/// driver's control program runs `force_mode` and the virtual controller emulates it: the same
/// contact, the same estimate within the sensor's noise.
#[test]
fn a_force_mode_probe_over_rtde_gives_the_in_process_estimate() {
    let _one_at_a_time = real_time();
    let scenario = scenario();
    let cell = Cell::new(&scenario).unwrap();
    let points = control::contacts::configuration("M2").unwrap();
    let probe = || {
        let (probe, target) = episode::estimation_controller(&cell, points).unwrap();
        let mut c = Controller::Probe(probe);
        assert!(c.set_probe_push(control::ProbePush::FORCE_MODE));
        (c, target)
    };
    let estimate = |c: &Controller| {
        let p = c.probe().unwrap();
        assert_eq!(p.results().len(), 1);
        p.estimate_with([0.0066, 0.0061]).unwrap().displacement
    };

    let mut twin = Twin::build(&scenario).unwrap();
    let (mut local, target) = probe();
    let report = episode::run(&mut twin, &cell, &mut local, &target, 300.0, None).unwrap();
    assert_eq!(report.outcome, Outcome::Completed, "{:?}", report.failure);

    // Twice real time: a client late by some wall time drifts twice that in the twin's time,
    // and at 4x a late client crossed the follower's 0.02 rad tracking limit now and then.
    let config = ServeConfig {
        speedup: 2.0,
        ..ServeConfig::ephemeral()
    };
    let server = VirtualUr::start(Twin::build(&scenario).unwrap(), config).unwrap();
    let (mut remote, _) = probe();
    let mut robot =
        UrRobot::connect(cell.model(), &target_of(&server), UrOptions::default()).unwrap();
    let report_rtde = episode::run(&mut robot, &cell, &mut remote, &target, 300.0, None).unwrap();
    drop(robot);
    server.shutdown();
    assert_eq!(
        report_rtde.outcome,
        Outcome::Completed,
        "{:?}",
        report_rtde.failure
    );
    assert_eq!(report_rtde.probe_push.as_deref(), Some("force-mode"));
    let (a, b) = (estimate(&local), estimate(&remote));
    eprintln!("in-process {a:?}, over RTDE {b:?}");
    // One contact determines x only. Over RTDE the controller sees the wrench and commands
    // the arm some periods later than in-process, so the torque passes its threshold a little
    // further into the push: at the 50 mm/s push onto the compliant grasp (issue 24) they came
    // out 0.80 mm apart (0.06 mm at 10 mm/s before).
    assert!((a.x - b.x).abs() < 1.5e-3, "{a:?} vs {b:?}");
}

#[test]
fn a_client_for_another_arm_is_refused_by_name() {
    let scenario = scenario();
    let server =
        VirtualUr::start(Twin::build(&scenario).unwrap(), ServeConfig::ephemeral()).unwrap();
    let target = target_of(&server);
    // A UR10 (CB3, 125 Hz) client against the UR10e (e-Series) being served.
    let ur10 = robots::RobotModel::load(world::RobotModelId::Ur10).unwrap();
    let e = UrRobot::connect(&ur10, &target, UrOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, robots::RobotError::Mismatch(_)), "{e}");
    assert!(e.to_string().contains("e-Series"), "{e}");
    let _ = server.shutdown();
}

#[test]
fn a_client_planning_for_another_cell_is_refused() {
    let scenario = scenario();
    let config = ServeConfig {
        cell: Some("default cart".into()),
        ..ServeConfig::ephemeral()
    };
    let server = VirtualUr::start(Twin::build(&scenario).unwrap(), config).unwrap();
    let target = target_of(&server);
    let cell = Cell::new(&scenario).unwrap();
    let options = |c: &str| UrOptions {
        cell: Some(c.into()),
        ..UrOptions::default()
    };
    let e = UrRobot::connect(cell.model(), &target, options("rack-medium rack"))
        .err()
        .unwrap();
    assert!(matches!(e, robots::RobotError::Mismatch(_)), "{e}");
    assert!(e.to_string().contains("default cart"), "{e}");
    let robot = UrRobot::connect(cell.model(), &target, options("default cart"));
    assert!(robot.is_ok(), "{:?}", robot.err());
    drop(robot);
    let _ = server.shutdown();
}

/// A TAMP plan (Transfer 1, PROTAMP-RRT, seed 1) executed in-process and over RTDE by the
/// same controller: the goal holds in both twins, every object within 2 mm of each other.
#[test]
fn the_same_tamp_plan_reaches_its_goal_in_process_and_over_rtde() {
    let _one_at_a_time = real_time();
    use plan::tamp::{Domain, DomainOptions, PlannerKind, ProtampConfig};
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/tamp/transfer1.toml");
    let problem = world::tamp::TampProblem::load(&path).unwrap();
    let mut domain = Domain::new(&problem, DomainOptions::default(), true).unwrap();
    let solution = PlannerKind::Protamp
        .solve(
            &mut domain,
            1,
            std::time::Duration::from_secs(60),
            ProtampConfig::default(),
        )
        .solution
        .unwrap();
    let scenario = problem.scenario(1);
    let cell = Cell::new(&scenario).unwrap();

    let mut twin = Twin::build(&scenario).unwrap();
    let mut local = episode::tamp_controller(&domain, &solution, &cell).unwrap();
    let report = episode::run(&mut twin, &cell, &mut local, "", 200.0, None).unwrap();
    assert_eq!(report.outcome, Outcome::Completed, "{:?}", report.failure);

    // The thesis' tasks use a UR10: a CB3 controller (125 Hz), as `palletwin serve` reports.
    // Real time, as a UR runs: at 4x, with the other RTDE tests' servers beside it on two
    // cores, a late client drifted past the follower's tracking limit, and at 2x it still did
    // once in a while with the tests one at a time (0.0217 rad in a CI run).
    let config = ServeConfig {
        speedup: 1.0,
        version: [3, 15, 8, 0],
        ..ServeConfig::ephemeral()
    };
    let server = VirtualUr::start(Twin::build(&scenario).unwrap(), config).unwrap();
    let target = target_of(&server);
    let mut remote = episode::tamp_controller(&domain, &solution, &cell).unwrap();
    let mut robot = UrRobot::connect(cell.model(), &target, UrOptions::default()).unwrap();
    let report_rtde = episode::run(&mut robot, &cell, &mut remote, "", 200.0, None).unwrap();
    drop(robot);
    let served = server.shutdown();
    assert_eq!(
        report_rtde.outcome,
        Outcome::Completed,
        "{:?}",
        report_rtde.failure
    );
    assert!(
        report_rtde.actions.iter().all(|a| a.executed),
        "{:?}",
        report_rtde.actions
    );
    for (name, twin) in [("in-process", &twin), ("over RTDE", &served)] {
        for g in episode::check_goals(twin, &problem, true) {
            assert!(g.satisfied, "{name}: {g:?}");
        }
    }
    for o in &problem.objects {
        let a = twin.box_pose(&o.name).unwrap().translation.vector;
        let b = served.box_pose(&o.name).unwrap().translation.vector;
        assert!(
            (a - b).norm() < 0.002,
            "{}: {:.2} mm apart",
            o.name,
            (a - b).norm() * 1e3
        );
    }
}

/// The planning benchmark cell (UR10, HC, CP-centered, medium pallet, h 0.5, d 0.3) with 2 kg
/// cartons, depalletized by the same controller in-process and over RTDE (the mobile base
/// driven through `palletwin serve`'s dashboard), at most `max_boxes` boxes: both reports and
/// both twins.
fn benchmark_cell_both_ways(max_boxes: Option<usize>) -> [(episode::EpisodeReport, Twin); 2] {
    use plan::depal::{DepalOptions, DepalSpec};
    let spec = DepalSpec::BENCHMARK_CELL;
    let mut scenario = spec.scenario().unwrap();
    for p in &mut scenario.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = 2.0;
        }
    }
    let cell = Cell::new(&scenario).unwrap();
    let opts = DepalOptions {
        max_boxes,
        ..episode::physical_depal_options()
    };
    let max_time = max_boxes.map_or(4000.0, |n| 100.0 + 40.0 * n as f64);

    let mut twin = Twin::build(&scenario).unwrap();
    let (mut local, first) = episode::depal_controller(&cell, &opts).unwrap();
    let report = episode::run(&mut twin, &cell, &mut local, &first, max_time, None).unwrap();

    // The thesis' UR10: a CB3 controller (125 Hz), as `palletwin serve` reports.
    // Twice real time: at 4x, with the other RTDE tests' servers beside it on two cores, a
    // late client drifted past the follower's tracking limit.
    let config = ServeConfig {
        speedup: 2.0,
        version: [3, 15, 8, 0],
        ..ServeConfig::ephemeral()
    };
    let server = VirtualUr::start(Twin::build(&scenario).unwrap(), config).unwrap();
    let target = target_of(&server);
    let (mut remote, _) = episode::depal_controller(&cell, &opts).unwrap();
    let mut robot = UrRobot::connect(cell.model(), &target, UrOptions::default()).unwrap();
    let report_rtde = episode::run(&mut robot, &cell, &mut remote, &first, max_time, None).unwrap();
    drop(robot);
    let served = server.shutdown();
    [(report, twin), (report_rtde, served)]
}

/// The boxes taken off the deposit spot, in scene order, with where they were taken.
fn delivered(t: &Twin) -> Vec<(String, nalgebra::Vector3<f64>)> {
    t.boxes()
        .into_iter()
        .filter(|b| b.taken)
        .map(|b| (b.name, b.world_from_box.translation.vector))
        .collect()
}

/// Each box's last seal and last release, from the twin's events (ground truth):
/// `(world_from_box, world_from_flange)` at the seal and at the release, and the seal's time.
type Handling = (
    (nalgebra::Isometry3<f64>, nalgebra::Isometry3<f64>),
    (nalgebra::Isometry3<f64>, nalgebra::Isometry3<f64>),
    f64,
);

fn handling(t: &Twin) -> std::collections::HashMap<String, Handling> {
    let mut seals = std::collections::HashMap::new();
    let mut out = std::collections::HashMap::new();
    for e in t.events() {
        match e {
            sim::Event::Grasp {
                object,
                world_from_box,
                world_from_flange,
                time,
                ..
            } => {
                seals.insert(object.clone(), (*world_from_box, *world_from_flange, *time));
            }
            sim::Event::Detach {
                object,
                world_from_box,
                world_from_flange,
                ..
            } => {
                if let Some(&(b, f, t)) = seals.get(object) {
                    out.insert(
                        object.clone(),
                        ((b, f), (*world_from_box, *world_from_flange), t),
                    );
                }
            }
            _ => {}
        }
    }
    out
}

/// The rack depalletization over RTDE (the benchmark cell's first two boxes): the same
/// controller delivers the same boxes as in-process, each taken off the deposit spot within
/// 2 mm of where the in-process one was.
#[test]
fn the_same_depalletization_delivers_the_same_boxes_in_process_and_over_rtde() {
    let _one_at_a_time = real_time();
    let [(report, twin), (report_rtde, served)] = benchmark_cell_both_ways(Some(2));
    assert_eq!(report.outcome, Outcome::Completed, "{:?}", report.failure);
    assert_eq!(report.boxes_delivered, Some(2), "{:?}", report.boxes);
    assert_eq!(
        report_rtde.outcome,
        Outcome::Completed,
        "{:?}",
        report_rtde.failure
    );
    // Over RTDE the client has no ground truth; the served twin does.
    assert_eq!(report_rtde.boxes_delivered, None);
    let (a, b) = (delivered(&twin), delivered(&served));
    assert_eq!(a.len(), 2, "{a:?}");
    assert_eq!(
        a.iter().map(|x| &x.0).collect::<Vec<_>>(),
        b.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    for ((name, pa), (_, pb)) in a.iter().zip(&b) {
        assert!(
            (pa - pb).norm() < 0.002,
            "{name}: delivered {:.2} mm apart",
            (pa - pb).norm() * 1e3
        );
    }
    // The base drove to the cell through the dashboard, as in-process.
    let (pa, pb) = (
        twin.world_from_mobile_base().unwrap().translation.vector,
        served.world_from_mobile_base().unwrap().translation.vector,
    );
    assert!((pa - pb).norm() < 1e-6, "{pa:?} {pb:?}");
}

/// Print, box by box, how far apart the two runs delivered each box and where the distance
/// arose; the largest distance (m). Both runs must deliver the same boxes.
fn compare_deliveries(
    label: &str,
    (report, twin): (&episode::EpisodeReport, &Twin),
    (report_other, served): (&episode::EpisodeReport, &Twin),
) -> f64 {
    let (a, b) = (delivered(twin), delivered(served));
    eprintln!(
        "in-process: {:?} ({:?}), {} delivered; {label}: {:?} ({:?}), {} delivered",
        report.outcome,
        report.failure,
        a.len(),
        report_other.outcome,
        report_other.failure,
        b.len()
    );
    assert_eq!(
        a.iter().map(|x| &x.0).collect::<Vec<_>>(),
        b.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    // Box by box, farthest first: where over RTDE each came to rest against in-process (mm).
    let mut apart: Vec<(f64, &str, nalgebra::Vector3<f64>)> = a
        .iter()
        .zip(&b)
        .map(|(x, y)| ((x.1 - y.1).norm(), x.0.as_str(), (y.1 - x.1) * 1e3))
        .collect();
    apart.sort_by(|x, y| y.0.total_cmp(&x.0));
    // Where the distance arises: the box's pose when the cups sealed (the rack's state), the
    // box in the hand (the seal), the flange at the release (the lowering's stop) and the box's
    // slide after it (the release), each as the distance between the two runs (mm).
    let (ha, hb) = (handling(twin), handling(served));
    // Each box's pose as the scenario lays it out, to tell how far the rack moved it before
    // its seal in each run.
    let initial: std::collections::HashMap<String, nalgebra::Vector3<f64>> =
        Twin::build(twin.scenario())
            .unwrap()
            .boxes()
            .into_iter()
            .map(|b| (b.name, b.world_from_box.translation.vector))
            .collect();
    let mm = |a: &nalgebra::Isometry3<f64>, b: &nalgebra::Isometry3<f64>| {
        (a.translation.vector - b.translation.vector).norm() * 1e3
    };
    for (d, name, v) in &apart {
        let parts = match (ha.get(*name), hb.get(*name)) {
            (Some(((sa, fa), (ra, ga), t)), Some(((sb, fb), (rb, gb), _))) => {
                let (ia, ib) = (fa.inverse() * sa, fb.inverse() * sb);
                let (ta, tb) = (
                    a.iter().find(|x| x.0 == *name).unwrap().1,
                    b.iter().find(|x| x.0 == *name).unwrap().1,
                );
                let moved = |s: &nalgebra::Isometry3<f64>| {
                    initial
                        .get(*name)
                        .map_or(f64::NAN, |i| (s.translation.vector - i).norm() * 1e3)
                };
                format!(
                    "sealed at {t:.0} s; moved in the rack before the seal {:.3} / {:.3}; box at seal {:.3}, box in hand {:.3} (yaw {:+.3} deg), flange at release {:.3}, box at release {:.3}, slide after {:.3} / {:.3}",
                    moved(sa),
                    moved(sb),
                    mm(sa, sb),
                    mm(&ia, &ib),
                    (ia.rotation.angle_to(&ib.rotation)).to_degrees(),
                    mm(ga, gb),
                    mm(ra, rb),
                    (ta - ra.translation.vector).norm() * 1e3,
                    (tb - rb.translation.vector).norm() * 1e3,
                )
            }
            _ => "no seal or release logged".into(),
        };
        eprintln!(
            "{name}: {:.3} mm (x {:+.2}, y {:+.2}, z {:+.2}); {parts}",
            d * 1e3,
            v.x,
            v.y,
            v.z
        );
    }
    let worst = apart.first().map_or(0.0, |x| x.0);
    eprintln!(
        "largest distance between the two placements: {:.3} mm",
        worst * 1e3
    );
    worst
}

/// The whole benchmark cell (2 kg), in-process and over RTDE: the same boxes delivered, each
/// within 2 mm; prints every box's distance. About 30 min in a release build (the RTDE run is
/// served at twice real time), so not in CI:
/// `cargo test --release --test rtde_episode -- --ignored --nocapture`; `RTDE_MAX_BOXES=N`
/// runs the first N boxes only.
#[test]
#[ignore]
fn the_whole_benchmark_cell_delivers_the_same_boxes_over_rtde() {
    let _one_at_a_time = real_time();
    let [(report, twin), (report_rtde, served)] = benchmark_cell_both_ways(
        std::env::var("RTDE_MAX_BOXES")
            .ok()
            .map(|v| v.parse().unwrap()),
    );
    let worst = compare_deliveries("over RTDE", (&report, &twin), (&report_rtde, &served));
    assert!(worst < 0.002, "{:.2} mm", worst * 1e3);
}

/// The twin with every command applied one period late, as over RTDE (the client answers an
/// observation after the controller has started the next period): the latency without the
/// network's jitter, deterministic.
struct OnePeriodLate {
    twin: Twin,
    pending: Option<robots::Command>,
}

impl robots::Robot for OnePeriodLate {
    fn spec(&self) -> &robots::RobotSpec {
        self.twin.spec()
    }
    fn observe(&self) -> robots::Observation {
        self.twin.observe()
    }
    fn step(
        &mut self,
        command: &robots::Command,
    ) -> Result<robots::Observation, robots::RobotError> {
        let due = self.pending.replace(*command).unwrap_or(*command);
        self.twin.step(&due)
    }
    fn zero_ft_sensor(&mut self) -> Result<(), robots::RobotError> {
        self.twin.zero_ft_sensor()
    }
}

impl episode::EpisodeRobot for OnePeriodLate {
    fn twin(&self) -> Option<&Twin> {
        Some(&self.twin)
    }
    fn twin_mut(&mut self) -> Option<&mut Twin> {
        Some(&mut self.twin)
    }
    fn drive_base_to(
        &mut self,
        world_from_mobile_base: nalgebra::Isometry3<f64>,
    ) -> Result<(), String> {
        self.twin
            .drive_base_to(world_from_mobile_base)
            .map_err(|e| e.to_string())
    }
    fn base_moving(&mut self) -> Result<bool, String> {
        Ok(self.twin.base_moving())
    }
}

/// The benchmark cell in-process, and again with every command one period late: how much
/// the placements depend on the controller's latency alone (no network, no jitter), in a
/// minute or two instead of the RTDE run's half hour:
/// `cargo test --release --test rtde_episode one_period -- --ignored --nocapture`
/// (`RTDE_MAX_BOXES=N` for the first N boxes; `RETREAT=...` for the face grasps' retreat,
/// [`face_retreat_from_env`]).
#[test]
#[ignore]
fn one_period_of_latency_moves_the_placements_this_much() {
    use plan::depal::{DepalOptions, DepalSpec};
    let max_boxes = std::env::var("RTDE_MAX_BOXES")
        .ok()
        .map(|v| v.parse().unwrap());
    let mut scenario = DepalSpec::BENCHMARK_CELL.scenario().unwrap();
    for p in &mut scenario.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = 2.0;
        }
    }
    let cell = Cell::new(&scenario).unwrap();
    let opts = DepalOptions {
        max_boxes,
        face_retreat: face_retreat_from_env(),
        ..episode::physical_depal_options()
    };
    let max_time = max_boxes.map_or(4000.0, |n| 100.0 + 40.0 * n as f64);
    let mut twin = Twin::build(&scenario).unwrap();
    let (mut c, first) = episode::depal_controller(&cell, &opts).unwrap();
    let report = episode::run(&mut twin, &cell, &mut c, &first, max_time, None).unwrap();
    let mut late = OnePeriodLate {
        twin: Twin::build(&scenario).unwrap(),
        pending: None,
    };
    let (mut c, first) = episode::depal_controller(&cell, &opts).unwrap();
    let report_late = episode::run(&mut late, &cell, &mut c, &first, max_time, None).unwrap();
    let worst = compare_deliveries(
        "one period late",
        (&report, &twin),
        (&report_late, &late.twin),
    );
    eprintln!("one period of latency: {:.3} mm at worst", worst * 1e3);
}

/// `RETREAT=lift-then-out|out-then-up|out-then-lift|slant`: the face grasps' retreat, to test
/// how much of the moves the pull-out over the box below causes; else the physics default.
fn face_retreat_from_env() -> plan::depal::FaceRetreat {
    match std::env::var("RETREAT").as_deref() {
        Ok("lift-then-out") => plan::depal::FaceRetreat::LiftThenOut,
        Ok("out-then-up") => plan::depal::FaceRetreat::OutThenUp,
        Ok("out-then-lift") => plan::depal::FaceRetreat::OutThenLift,
        Ok("slant") => plan::depal::FaceRetreat::SlantOutThenLift,
        _ => episode::physical_depal_options().face_retreat,
    }
}

/// Samples every box's position every 0.1 s of an episode on the twin, and every tick the
/// normal impulse on the held box by the world direction its faces look (N s): below, above,
/// into the rack (+x), out of it (-x), +y, -y.
#[derive(Default)]
struct BoxTracks {
    names: Vec<String>,
    samples: Vec<(f64, Vec<nalgebra::Vector3<f64>>)>,
    held: Vec<(f64, [f64; 6])>,
}

/// [`BoxTracks::held`]'s directions.
const FACES: [&str; 6] = ["below", "above", "+x (rack)", "-x (aisle)", "+y", "-y"];

/// The normal impulse of this tick's contacts on the held box, by [`FACES`] (N s).
fn held_box_impulses(twin: &Twin) -> Option<[f64; 6]> {
    let name = twin.held_box()?;
    let b = twin.boxes().into_iter().find(|b| b.name == name)?;
    let box_from_world = b.world_from_box.inverse();
    let half = b.size / 2.0;
    let mut faces = [0.0; 6];
    for c in twin.contacts() {
        let p = box_from_world * nalgebra::Point3::from(c.point);
        // On the held box's surface (within 6 mm of a face), else another pair's contact.
        let inside = (0..3).all(|i| p[i].abs() <= half[i] + 0.006);
        let near_face = (0..3).any(|i| (p[i].abs() - half[i]).abs() < 0.006);
        if !(inside && near_face) {
            continue;
        }
        let axis = (0..3)
            .max_by(|&i, &j| (p[i].abs() / half[i]).total_cmp(&(p[j].abs() / half[j])))
            .unwrap_or(2);
        let mut n = nalgebra::Vector3::zeros();
        n[axis] = p[axis].signum();
        let n = b.world_from_box.rotation * n;
        let k = (0..3)
            .max_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs()))
            .unwrap_or(2);
        let slot = match (k, n[k] > 0.0) {
            (2, false) => 0,
            (2, true) => 1,
            (0, true) => 2,
            (0, false) => 3,
            (1, true) => 4,
            _ => 5,
        };
        // `contacts` gives the step's impulse as a force over the twin's 2 ms step.
        faces[slot] += c.force.norm() * 0.002;
    }
    Some(faces)
}

impl episode::Observer for BoxTracks {
    fn start(&mut self, twin: &Twin) -> Result<(), String> {
        self.names = twin.boxes().into_iter().map(|b| b.name).collect();
        Ok(())
    }

    fn tick(&mut self, twin: &Twin, obs: &robots::Observation, _tick: u64) -> Result<(), String> {
        let t = obs.time();
        if let Some(faces) = held_box_impulses(twin) {
            self.held.push((t, faces));
        }
        if self.samples.last().is_none_or(|(last, _)| t - last >= 0.1) {
            let p = twin
                .boxes()
                .into_iter()
                .map(|b| b.world_from_box.translation.vector)
                .collect();
            self.samples.push((t, p));
        }
        Ok(())
    }

    fn finish(&mut self, _twin: &Twin, _report: &episode::EpisodeReport) -> Result<(), String> {
        Ok(())
    }
}

/// Which steps of the depalletization move the boxes still in the rack, and by how much: the
/// in-process run of the first `RTDE_MAX_BOXES` (default 40) boxes of the benchmark cell, each
/// box's displacement over each step of the controller's log, the largest printed. About a
/// minute in a release build, not in CI:
/// `cargo test --release --test rtde_episode which_steps -- --ignored --nocapture`.
#[test]
#[ignore]
fn which_steps_move_the_boxes_in_the_rack() {
    use plan::depal::{DepalOptions, DepalSpec};
    let max_boxes = std::env::var("RTDE_MAX_BOXES")
        .ok()
        .map_or(40, |v| v.parse().unwrap());
    let mut scenario = DepalSpec::BENCHMARK_CELL.scenario().unwrap();
    for p in &mut scenario.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = 2.0;
        }
    }
    // `SUBSTEPS=N`: the twin's solver substeps, to test how much of the moves the solver's
    // convergence causes.
    if let Ok(n) = std::env::var("SUBSTEPS") {
        scenario.sim.substeps = n.parse().unwrap();
    }
    let cell = Cell::new(&scenario).unwrap();
    let opts = DepalOptions {
        max_boxes: Some(max_boxes),
        face_retreat: face_retreat_from_env(),
        ..episode::physical_depal_options()
    };
    let mut twin = Twin::build(&scenario).unwrap();
    let (mut controller, first) = episode::depal_controller(&cell, &opts).unwrap();
    let mut tracks = BoxTracks::default();
    let report = episode::run(
        &mut twin,
        &cell,
        &mut controller,
        &first,
        100.0 + 40.0 * max_boxes as f64,
        Some(&mut tracks),
    )
    .unwrap();
    let at = |t: f64| {
        let k = tracks.samples.partition_point(|(s, _)| *s < t);
        &tracks.samples[k.min(tracks.samples.len() - 1)].1
    };
    // Per step of the log: each box's displacement over it, the box the step handles left out
    // (it is moved on purpose), boxes taken off the rack left out after their seal.
    let mut moves: Vec<(f64, String, String)> = Vec::new();
    let mut per_kind: std::collections::BTreeMap<String, f64> = Default::default();
    let phases = &report.phases;
    for (k, (t0, label)) in phases.iter().enumerate() {
        let t1 = phases.get(k + 1).map_or(report.sim_time_s, |p| p.0);
        let (a, b) = (at(*t0), at(t1));
        let handled = label.split_whitespace().next().unwrap_or("");
        let kind = label
            .split_whitespace()
            .skip(1)
            .collect::<Vec<_>>()
            .join(" ");
        for (i, name) in tracks.names.iter().enumerate() {
            if name == handled {
                continue;
            }
            // A box already taken is off the rack: its motion is not the rack's.
            let taken = phases
                .iter()
                .any(|(t, l)| *t <= *t0 && l.starts_with(&format!("{name} seal")));
            if taken {
                continue;
            }
            let d = (b[i] - a[i]).norm() * 1e3;
            if d > 0.01 {
                moves.push((d, name.clone(), format!("{label} ({t0:.1}-{t1:.1} s)")));
                *per_kind.entry(kind.clone()).or_default() += d;
            }
        }
    }
    moves.sort_by(|x, y| y.0.total_cmp(&x.0));
    eprintln!(
        "{} boxes, {:?}; largest moves of a box in the rack during another box's step:",
        max_boxes, report.outcome
    );
    for (d, name, step) in moves.iter().take(40) {
        eprintln!("  {name}: {d:.3} mm during {step}");
    }
    // When in its step each of the largest moves happened: the box's distance from where the
    // step found it, every 0.5 s.
    eprintln!("the largest moves over their step (mm from the step's start, every 0.5 s):");
    for (_, name, step) in moves.iter().take(6) {
        let Some(i) = tracks.names.iter().position(|n| n == name) else {
            continue;
        };
        let Some((_, window)) = step.rsplit_once(" (") else {
            continue;
        };
        let times: Vec<f64> = window
            .trim_end_matches(" s)")
            .split('-')
            .filter_map(|v| v.parse().ok())
            .collect();
        let [t0, t1] = times[..] else { continue };
        let start = at(t0)[i];
        let profile: Vec<String> = (0..)
            .map(|k| t0 + 0.5 * k as f64)
            .take_while(|t| *t <= t1 + 0.25)
            .map(|t| format!("{:.2}", (at(t)[i] - start).norm() * 1e3))
            .collect();
        eprintln!("  {name} in {step}: {}", profile.join(" "));
    }
    // What the held box touched in each retreat: its contacts' normal impulse by direction,
    // the retreats that moved the rack most first.
    let mut retreats: Vec<(f64, f64, f64, String)> = Vec::new();
    for (k, (t0, label)) in phases.iter().enumerate() {
        if !label.ends_with(" retreat") {
            continue;
        }
        let t1 = phases.get(k + 1).map_or(report.sim_time_s, |p| p.0);
        let moved: f64 = moves
            .iter()
            .filter(|m| m.2.starts_with(&format!("{label} (")))
            .map(|m| m.0)
            .sum();
        retreats.push((moved, *t0, t1, label.clone()));
    }
    retreats.sort_by(|x, y| y.0.total_cmp(&x.0));
    eprintln!("the held box's contact impulse in each retreat (N s, by the way its face looks):");
    for (moved, t0, t1, label) in retreats.iter().take(12) {
        let mut sum = [0.0; 6];
        for (_, f) in tracks.held.iter().filter(|(t, _)| t >= t0 && t < t1) {
            for i in 0..6 {
                sum[i] += f[i];
            }
        }
        let parts: Vec<String> = FACES
            .iter()
            .zip(sum)
            .filter(|(_, v)| *v > 0.005)
            .map(|(f, v)| format!("{f} {v:.2}"))
            .collect();
        eprintln!(
            "  {label} ({t0:.1}-{t1:.1} s), the rack moved {moved:.2} mm: {}",
            parts.join(", ")
        );
    }
    eprintln!("summed over the boxes in the rack, per kind of step (mm):");
    for (kind, d) in &per_kind {
        eprintln!("  {kind}: {d:.2}");
    }
    assert!(!tracks.samples.is_empty());
}
