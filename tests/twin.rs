//! The physics twin end to end: suction holds and lets go as the model says, the F/T sensor reads
//! what hangs on it, the peg tilts the box, stacks do not sink, episodes repeat bit for bit, and
//! randomized episodes never blow up.

use control::{PickAndProbe, Step};
use palletwin::episode::{self, Outcome};
use robots::{Command, Observation, Robot, io};
use sim::{Event, Twin};
use world::Scenario;

fn scenario_from(toml: &str) -> Scenario {
    Scenario::from_toml_str(toml, std::path::Path::new("test.toml")).expect("valid scenario")
}

fn default_with(extra: &str) -> Scenario {
    scenario_from(&format!("{}\n{extra}", world::DEFAULT_SCENARIO_TOML))
}

fn with_box_mass(mut scenario: Scenario, mass: f64) -> Scenario {
    for p in &mut scenario.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = mass;
        }
    }
    scenario
}

/// Run the default routine until `stop` says so or it ends.
fn run_until(
    scenario: &Scenario,
    mut stop: impl FnMut(&mut Twin, &PickAndProbe) -> bool,
    max_time: f64,
) -> (Twin, PickAndProbe) {
    let mut twin = Twin::build(scenario).unwrap();
    let (controller, _) = episode::controller_for(&episode::Cell::of(&twin)).unwrap();
    let episode::Controller::Probe(mut routine) = controller else {
        panic!("a cart cell with a peg runs the probe");
    };
    let mut obs = twin.observe();
    while obs.time() < max_time && !stop(&mut twin, &routine) {
        let c = match routine.update(&obs) {
            Step::Command(c) => c,
            Step::ZeroFtSensor => {
                twin.zero_ft_sensor().unwrap();
                continue;
            }
            _ => break,
        };
        obs = twin.step(&c).unwrap();
    }
    (twin, routine)
}

fn phase(r: &PickAndProbe) -> &str {
    r.log().last().map(|(_, p)| p.as_str()).unwrap_or("")
}

fn hold(twin: &mut Twin, outputs: u8, seconds: f64) -> Vec<Observation> {
    let q = twin.observe().q;
    (0..(seconds / 0.002).round() as usize)
        .map(|_| twin.step(&Command::servo(q, outputs)).unwrap())
        .collect()
}

const VACUUM: u8 = 1 << io::DO_VACUUM_ON;
const BLOW: u8 = 1 << io::DO_BLOW_OFF;

/// Pick the first box and stop once it is lifted (the routine is about to carry it).
fn picked(scenario: &Scenario, zero_first: bool) -> Twin {
    let mut first = true;
    let (twin, _) = run_until(
        scenario,
        |twin, r| {
            if first && zero_first {
                twin.zero_ft_sensor().unwrap();
            }
            first = false;
            phase(r) == "ToPeg"
        },
        40.0,
    );
    twin
}

#[test]
fn a_held_heavy_box_stays_on_spb1_50_cups_and_the_sensor_reads_its_weight() {
    let scenario = with_box_mass(default_with(""), 1.6);
    let mut twin = picked(&scenario, true);
    assert_eq!(twin.held_box(), Some("source/0"), "{:?}", twin.events());
    hold(&mut twin, VACUUM, 0.5);
    let obs = hold(&mut twin, VACUUM, 1.0);
    assert_eq!(twin.held_box(), Some("source/0"), "{:?}", twin.events());
    assert!(
        obs.iter()
            .all(|o| o.input(io::DI_PART_PRESENT) && !o.input(io::DI_VACUUM_ERROR))
    );
    let n = obs.len() as f64;
    let mean = obs
        .iter()
        .map(|o| o.wrench.force)
        .sum::<nalgebra::Vector3<f64>>()
        / n;
    let weight = 1.6 * 9.81;
    assert!(
        (mean.norm() - weight).abs() < 1.0 && mean.z < 0.0,
        "sensor mean {mean:?}, weight {weight} N"
    );
}

#[test]
fn an_overloaded_box_falls_off_one_pspf_33_cup() {
    let toml = world::DEFAULT_SCENARIO_TOML
        .replace("model = \"schmalz-pxt\"", "model = \"vacuum-block\"")
        .replace("cup = \"spb1-50\"", "cup = \"pspf-33\"");
    let scenario = with_box_mass(scenario_from(&toml), 30.0);
    let (twin, _) = run_until(
        &scenario,
        |twin, _| {
            twin.events()
                .iter()
                .any(|e| matches!(e, Event::Detach { .. }))
        },
        40.0,
    );
    let detach = twin.events().iter().find_map(|e| match e {
        Event::Detach { reason, .. } => Some(reason.clone()),
        _ => None,
    });
    assert_eq!(detach.as_deref(), Some("overload"), "{:?}", twin.events());
    assert!(twin.held_box().is_none());
}

#[test]
fn blow_off_releases_the_box_within_100_ms() {
    let mut twin = picked(&default_with(""), false);
    assert!(twin.held_box().is_some());
    let mut steps = 0;
    while twin.held_box().is_some() && steps < 200 {
        twin.step(&Command::stop(BLOW)).unwrap();
        steps += 1;
    }
    assert!(steps as f64 * 0.002 <= 0.1, "released after {steps} steps");
    let obs = hold(&mut twin, 0, 0.3);
    assert!(!obs.last().unwrap().input(io::DI_PART_PRESENT));
    assert!(
        twin.events()
            .iter()
            .any(|e| matches!(e, Event::Detach { reason, .. } if reason == "released"))
    );
}

#[test]
fn part_present_and_error_inputs_follow_the_gcpi() {
    // Vacuum in free air: no DI1, DI0 once 1 s has passed, cleared with DO0.
    let mut twin = Twin::build(&default_with("")).unwrap();
    let obs = hold(&mut twin, VACUUM, 0.9);
    assert!(
        obs.iter()
            .all(|o| !o.input(io::DI_PART_PRESENT) && !o.input(io::DI_VACUUM_ERROR))
    );
    let obs = hold(&mut twin, VACUUM, 0.2);
    assert!(obs.last().unwrap().input(io::DI_VACUUM_ERROR));
    let obs = hold(&mut twin, 0, 0.01);
    assert!(!obs.last().unwrap().input(io::DI_VACUUM_ERROR));
    // On a box: DI1 within the vacuum's rise time, no error.
    let twin = picked(&default_with(""), false);
    let o = twin.observe();
    assert!(o.input(io::DI_PART_PRESENT) && !o.input(io::DI_VACUUM_ERROR));
    let seal_time = twin
        .events()
        .iter()
        .find_map(|e| match e {
            Event::Grasp { time, cups, .. } => Some((*time, *cups)),
            _ => None,
        })
        .unwrap();
    assert_eq!(seal_time.1, 4, "all four PXT cups seal on the top face");
}

#[test]
fn a_push_on_the_peg_tilts_the_box_and_the_torque_passes_1_nm() {
    let mut max_tilt: f64 = 0.0;
    let mut max_load_torque: f64 = 0.0;
    let (twin, routine) = run_until(
        &default_with(""),
        |twin, r| {
            if phase(r) == "Collide"
                && let (Some(pose), Some(load)) = (twin.box_pose("source/0"), twin.grasp_load())
            {
                let up = pose.rotation * nalgebra::Vector3::z();
                max_tilt = max_tilt.max(up.z.clamp(-1.0, 1.0).acos());
                max_load_torque = max_load_torque.max(load.torque.xy().norm());
            }
            phase(r) == "Done"
        },
        60.0,
    );
    let probe = routine.result().expect("the peg was detected");
    assert!(probe.torque > 1.0, "{probe:?}");
    assert_eq!(twin.held_box(), Some("source/0"), "{:?}", twin.events());
    // The tilt is what the grasp joint's bending stiffness gives for the moment it carries:
    // between the stiffer and the softer axis, within the bending stop.
    let k = twin.grasp_stiffness();
    assert!(
        max_tilt > 1e-3 && max_tilt <= k.bend_stop + 1e-3,
        "tilt {max_tilt} rad"
    );
    let (stiff, soft) = (k.angular.x.max(k.angular.y), k.angular.x.min(k.angular.y));
    let (lo, hi) = (max_load_torque / stiff, max_load_torque / soft);
    assert!(
        max_tilt > 0.5 * lo && max_tilt < 2.0 * hi + 2e-3,
        "tilt {max_tilt} rad for {max_load_torque} N m (model {lo}..{hi})"
    );
}

/// The twin of the 168-box benchmark rack (`scenarios/bench-high-pallet.toml`).
fn high_pallet_twin() -> Twin {
    let scenario = Scenario::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/bench-high-pallet.toml"
    )))
    .unwrap();
    Twin::build(&scenario).unwrap()
}

#[test]
fn a_settled_high_pallet_sinks_less_than_1_mm() {
    let mut twin = high_pallet_twin();
    let before: Vec<_> = twin.boxes().iter().map(|b| b.world_from_box).collect();
    hold(&mut twin, 0, 1.5);
    let after = twin.boxes();
    let sink = before
        .iter()
        .zip(&after)
        .map(|(a, b)| a.translation.z - b.world_from_box.translation.z)
        .fold(0.0, f64::max);
    assert_eq!(after.len(), 168);
    assert!(sink <= 1e-3, "a box sank {sink} m");
    assert!(twin.max_penetration() <= 1e-3, "{}", twin.max_penetration());
    assert!(
        after.iter().filter(|b| b.sleeping).count() > 150,
        "a settled stack sleeps"
    );
}

#[test]
fn a_settled_high_pallet_creeps_less_than_1_mm_in_60_s() {
    // Issue 21's quality bar for every speed lever: at rest, no box drifts.
    let mut twin = high_pallet_twin();
    hold(&mut twin, 0, 1.5);
    let settled: Vec<_> = twin.boxes().iter().map(|b| b.world_from_box).collect();
    hold(&mut twin, 0, 60.0);
    let (creep, name) = settled
        .iter()
        .zip(twin.boxes())
        .map(|(a, b)| {
            (
                (a.translation.vector - b.world_from_box.translation.vector).norm(),
                b.name,
            )
        })
        .fold((0.0, String::new()), |m, c| if c.0 > m.0 { c } else { m });
    assert!(creep <= 1e-3, "{name} crept {creep} m in 60 s");
}

fn report_json(seed: u64) -> serde_json::Value {
    let mut scenario = default_with("[grasp_offset]\nmode = \"e-det\"\n");
    scenario.seed = seed;
    let mut twin = Twin::build(&scenario).unwrap();
    let (mut routine, target) = episode::controller_for(&episode::Cell::of(&twin)).unwrap();
    let cell = episode::Cell::of(&twin);
    let report = episode::run(&mut twin, &cell, &mut routine, &target, 60.0, None).unwrap();
    let mut v = serde_json::to_value(&report).unwrap();
    for k in ["wall_time_s", "real_time_factor"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

#[test]
fn the_same_seed_gives_the_same_report() {
    let a = report_json(5);
    assert_eq!(a["outcome"], "completed", "{a}");
    assert_eq!(a, report_json(5));
    assert_ne!(a["grasp_offset_true"], report_json(6)["grasp_offset_true"]);
}

#[test]
fn a_fixed_grasp_offset_is_what_the_gripper_holds() {
    let scenario = default_with("[grasp_offset]\nx = 0.012\ny = -0.008\ntheta = 0.05\n");
    let twin = picked(&scenario, false);
    let (x, y, theta) = twin.true_grasp_offset().unwrap();
    // A half-turned grasp sees x and y with the other sign.
    let s = x.signum() * 0.012_f64.signum();
    assert!(
        (x - s * 0.012).abs() < 1.5e-3 && (y + s * 0.008).abs() < 1.5e-3,
        "{x} {y}"
    );
    assert!((theta - 0.05).abs() < 0.01, "{theta}");
}

#[test]
fn randomized_episodes_never_blow_up() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let modes = ["e-det", "h-det", "e-man", "h-man"];
    let mut drops = 0;
    for k in 0..100 {
        let mode = modes[k % 4];
        let mass = rng.random_range(0.1..3.0);
        let mut scenario = with_box_mass(
            default_with(&format!("[grasp_offset]\nmode = \"{mode}\"\n")),
            mass,
        );
        scenario.seed = rng.random();
        let mut twin = Twin::build(&scenario).unwrap();
        let (mut routine, target) = episode::controller_for(&episode::Cell::of(&twin)).unwrap();
        // The pick and the carry: long enough to grasp, lift and move.
        let cell = episode::Cell::of(&twin);
        let report = episode::run(&mut twin, &cell, &mut routine, &target, 12.0, None).unwrap();
        // A large manual offset can put a cup off the face: a failed pick, not a blow-up. A box
        // held centimetres off centre may swing off the compliant grasp on the carry: dropped,
        // not a blow-up either, but rare (counted below).
        let no_seal = report.failure.as_deref().is_some_and(|f| f.contains("DI1"));
        let dropped = report
            .failure
            .as_deref()
            .is_some_and(|f| f.contains("the box was lost"));
        drops += usize::from(dropped);
        assert!(
            matches!(report.outcome, Outcome::TimedOut | Outcome::Completed) || no_seal || dropped,
            "episode {k} ({mass:.2} kg): {:?} {:?}",
            report.outcome,
            report.failure
        );
        for b in twin.boxes() {
            let p = b.world_from_box.translation.vector;
            assert!(
                p.iter().all(|v| v.is_finite()) && p.norm() < 10.0,
                "episode {k}: {b:?}"
            );
        }
        assert!(twin.observe().wrench.force.iter().all(|v| v.is_finite()));
    }
    // The fitted grasp (issue 24) dropped 1 of these 100 (h-man, 1.21 kg).
    assert!(drops <= 3, "{drops} of 100 boxes dropped on the carry");
}

#[test]
fn the_twin_passes_the_robot_conformance_suite() {
    let scenario = default_with("");
    let model = robots::RobotModel::load(scenario.robot.model).unwrap();
    robots::conformance::run_all(&model, || Twin::build(&scenario).unwrap()).unwrap();
    let mut twin = Twin::build(&scenario).unwrap();
    robots::conformance::protective_stop_holds_the_arm(&mut twin, &model, |t| {
        t.trigger_protective_stop("the conformance check")
    })
    .unwrap();
}

#[test]
fn the_contact_calibration_finds_the_tilt_overshoot_growing_with_the_load() {
    let cal = palletwin::calibrate::calibrate(&default_with(""), &[0.25, 1.6]).unwrap();
    assert_eq!(cal.pushes.len(), 4);
    for p in &cal.pushes {
        // The detected contact lies inside the box (it tilted before the torque passed
        // tau_max), by millimetres.
        assert!(p.depth > 0.5e-3 && p.depth < 20e-3, "{p:?}");
    }
    // The PXT's bending stiffness was fitted on the empty box's thesis f_x, f_y (6.5, 5.5 mm;
    // `palletwin calibrate --fit-compliance`): the fit's inputs come back within a millimetre.
    let empty = cal.shrink(0.25);
    assert!(
        (empty[0] - 6.5e-3).abs() < 1e-3 && (empty[1] - 5.5e-3).abs() < 1e-3,
        "{empty:?}"
    );
    for face in [control::ProbeFace::ShortSide, control::ProbeFace::LongSide] {
        let d = |m: f64| {
            cal.pushes
                .iter()
                .find(|p| p.face == face && (p.mass - m).abs() < 1e-9)
                .unwrap()
                .depth
        };
        assert!(
            d(1.6) > d(0.25),
            "{face:?}: heavy {} vs empty {}",
            d(1.6),
            d(0.25)
        );
    }
}

/// One contact-plan trial: pick with the scenario's offset mode, touch the peg at the plan's
/// points, estimate with the outline shrunk by the twin's calibration (empty box: f_x 6.6 mm,
/// f_y 6.1 mm, `palletwin calibrate`); returns (estimate, true offset).
fn estimation_trial(
    config: &str,
    mode: &str,
    seed: u64,
) -> (control::estimate::Estimate, [f64; 3]) {
    estimation_trial_pushing(config, mode, seed, control::ProbePush::Line)
}

/// [`estimation_trial`] with the pushes onto the peg commanded as `push`.
fn estimation_trial_pushing(
    config: &str,
    mode: &str,
    seed: u64,
    push: control::ProbePush,
) -> (control::estimate::Estimate, [f64; 3]) {
    let mut scenario = default_with(&format!("[grasp_offset]\nmode = \"{mode}\"\n"));
    scenario.seed = seed;
    let mut twin = Twin::build(&scenario).unwrap();
    let points = control::contacts::configuration(config).unwrap();
    let (probe, target) =
        episode::estimation_controller(&episode::Cell::of(&twin), points).unwrap();
    let cell = episode::Cell::of(&twin);
    let mut controller = episode::observed(&cell, episode::Controller::Probe(probe)).unwrap();
    assert!(controller.set_probe_push(push));
    let report = episode::run(&mut twin, &cell, &mut controller, &target, 300.0, None).unwrap();
    assert_eq!(report.outcome, Outcome::Completed, "{:?}", report.failure);
    assert_eq!(report.probe_push.as_deref(), Some(push.as_str()));
    let probe = controller.probe().unwrap();
    assert_eq!(probe.results().len(), points.len());
    let e = probe.estimate_with([0.0066, 0.0061]).unwrap();
    (e, report.grasp_offset_true.unwrap())
}

#[test]
fn twelve_contacts_in_the_twin_recover_the_grasp_offset() {
    // A manual offset: centimetres, where a DET pick is off by a fraction of a millimetre.
    let (e, truth) = estimation_trial("M24", "e-man", 1);
    let d = e.displacement;
    let err = ((d.x - truth[0]).powi(2) + (d.y - truth[1]).powi(2)).sqrt();
    assert!(err < 2e-3, "{d:?} vs {truth:?}: {err} m");
    assert!(
        (d.theta - truth[2]).abs() < 0.5f64.to_radians(),
        "{d:?} vs {truth:?}"
    );
    assert_eq!(e.determined, vec!["x", "y", "theta"]);
}

#[test]
fn force_mode_pushes_give_the_line_pushes_estimate_within_the_noise() {
    // The same trial (grasp offset and sensor noise from one seed), the pushes onto the peg
    // commanded as the controller's own straight line and as UR force mode.
    let (line, truth) = estimation_trial_pushing("M8", "e-man", 1, control::ProbePush::Line);
    let (force, truth_force) =
        estimation_trial_pushing("M8", "e-man", 1, control::ProbePush::FORCE_MODE);
    assert_eq!(truth, truth_force);
    let (a, b) = (line.displacement, force.displacement);
    let apart = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
    eprintln!(
        "line {a:?}, force mode {b:?}, truth {truth:?}: {:.3} mm apart",
        apart * 1e3
    );
    // Both stop at the same torque threshold at the same push speed: what separates them is
    // the sensor's noise at the moment the threshold is passed and the admittance's own lag,
    // over the tilt of the compliant grasp (0.90 mm apart at the 50 mm/s push, issue 24; 0.28
    // mm at 10 mm/s before).
    assert!(apart < 1.5e-3, "{a:?} vs {b:?}: {apart} m");
    assert!(
        (a.theta - b.theta).abs() < 0.5f64.to_radians(),
        "{a:?} vs {b:?}"
    );
    let err = ((b.x - truth[0]).powi(2) + (b.y - truth[1]).powi(2)).sqrt();
    assert!(err < 3e-3, "{b:?} vs {truth:?}: {err} m");
}

#[test]
fn one_contact_in_the_twin_reduces_the_manual_grasp_error() {
    let (e, truth) = estimation_trial("M2", "e-man", 2);
    let before = (truth[0].powi(2) + truth[1].powi(2)).sqrt();
    let d = e.displacement;
    let after = ((d.x - truth[0]).powi(2) + (d.y - truth[1]).powi(2)).sqrt();
    assert!(
        after < before,
        "{after} m after one contact, {before} m before"
    );
    assert_eq!(e.determined, vec!["x"]);
}

#[test]
fn twelve_contacts_recover_a_manual_grasp_offset() {
    // E-MAN: the thesis' largest offsets (28 mm, 6 deg on average); the plan corrects its later
    // targets by the estimate so far.
    let (e, truth) = estimation_trial("M24", "e-man", 2);
    let d = e.displacement;
    let before = (truth[0].powi(2) + truth[1].powi(2)).sqrt();
    let err = ((d.x - truth[0]).powi(2) + (d.y - truth[1]).powi(2)).sqrt();
    assert!(before > 0.01, "a manual offset: {truth:?}");
    assert!(err < 2e-3, "{d:?} vs {truth:?}: {err} m");
    assert!(
        (d.theta - truth[2]).abs() < 0.5f64.to_radians(),
        "{d:?} vs {truth:?}"
    );
}

/// The twin keeps its chain frames with its joints (one forward kinematics per tick): at every
/// tick of a pick the flange and the link frames it reports are those of a fresh forward
/// kinematics of the joints it reports, bit for bit.
#[test]
fn the_arm_pose_the_twin_reports_is_that_of_its_joints_at_every_tick() {
    let scenario = world::default_scenario().unwrap();
    let mut ticks = 0;
    let mut moving = 0;
    let mut last_q = None;
    run_until(
        &scenario,
        |twin, _| {
            let q = twin.observe().q;
            let frames = twin.model().chain.frames(&q);
            let base = twin.world_from_base();
            assert_eq!(twin.world_from_flange(), base * frames.base_from_flange);
            assert_eq!(
                twin.link_frames(),
                frames
                    .base_from_frame
                    .iter()
                    .chain(std::iter::once(&frames.base_from_flange))
                    .map(|f| base * f)
                    .collect::<Vec<_>>()
            );
            ticks += 1;
            moving += usize::from(last_q.is_some_and(|l| l != q));
            last_q = Some(q);
            false
        },
        6.0,
    );
    assert!(
        ticks > 2_000 && moving > 500,
        "{ticks} ticks, {moving} moving"
    );
}
