//! Depalletization in physics: the mobile base drives from its parking pose, the planner's
//! extractions are executed on the twin with the suction model, and every box the planner
//! extracts arrives on the deposit spot, without an unplanned arm contact, the same way twice.

use palletwin::episode::{self, EpisodeReport, Outcome};
use plan::depal::{DepalOptions, DepalSpec};
use sim::{Event, Twin};
use world::{BasePolicy, MobileMount, RackSize, RobotModelId};

fn spec(policy: BasePolicy, pallet: RackSize, h: f64, d: f64) -> DepalSpec {
    DepalSpec {
        robot: RobotModelId::Ur10,
        mount: MobileMount::Hc,
        policy,
        pallet,
        h,
        d,
    }
}

/// The physics episode of `spec` with `box_mass` kg boxes, stopping after `boxes` boxes.
/// Counts what the runner shows an observer: ticks and planned paths.
#[derive(Default)]
struct Watcher {
    ticks: u64,
    plans: Vec<String>,
}

impl episode::Observer for Watcher {
    fn start(&mut self, _twin: &Twin) -> Result<(), String> {
        Ok(())
    }
    fn tick(&mut self, _twin: &Twin, _obs: &robots::Observation, _tick: u64) -> Result<(), String> {
        self.ticks += 1;
        Ok(())
    }
    fn plan(&mut self, path: &episode::PlannedTcp) -> Result<(), String> {
        assert!(path.points.len() >= 2, "{}", path.label);
        self.plans.push(path.label.clone());
        Ok(())
    }
    fn finish(&mut self, _twin: &Twin, _report: &EpisodeReport) -> Result<(), String> {
        Ok(())
    }
}

fn physics(spec: &DepalSpec, boxes: usize, box_mass: f64) -> (EpisodeReport, Twin) {
    physics_watched(spec, boxes, box_mass, &mut Watcher::default())
}

fn physics_watched(
    spec: &DepalSpec,
    boxes: usize,
    box_mass: f64,
    watcher: &mut Watcher,
) -> (EpisodeReport, Twin) {
    let mut scenario = spec.scenario().unwrap();
    for p in &mut scenario.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = box_mass;
        }
    }
    let mut twin = Twin::build(&scenario).unwrap();
    let cell = episode::Cell::new(&scenario).unwrap();
    let opts = DepalOptions {
        max_boxes: Some(boxes),
        ..episode::physical_depal_options()
    };
    let (mut controller, target) = episode::depal_controller(&cell, &opts).unwrap();
    let report = episode::run(
        &mut twin,
        &cell,
        &mut controller,
        &target,
        400.0,
        Some(watcher),
    )
    .unwrap();
    (report, twin)
}

#[test]
fn the_planning_benchmark_cell_delivers_what_the_planner_extracts() {
    // UR10, HC, CP-centered, medium pallet, h 0.5, d 0.3: the base drives to each box.
    let s = spec(BasePolicy::CpCentered, RackSize::Medium, 0.5, 0.3);
    let boxes = 3;
    let kinematic = plan::depal::run(
        &s,
        &DepalOptions {
            max_boxes: Some(boxes),
            ..episode::physical_depal_options()
        },
    )
    .unwrap();
    // 2 kg cartons (the benchmark scene's): the vacuum block's one Ø 80 mm pad holds them by
    // a side face; 5 kg ones peel off it (the next test).
    let extracted: Vec<&str> = kinematic
        .extracted
        .iter()
        .map(|b| b.name.as_str())
        .collect();
    let mut watcher = Watcher::default();
    let (report, twin) = physics_watched(&s, boxes, 2.0, &mut watcher);
    // Every extraction's four segments and each move back to the ready pose went to the viewer.
    for b in &extracted {
        for segment in ["pick", "approach", "retreat", "transport", "return"] {
            let label = format!("{b} {segment}");
            assert!(
                watcher.plans.contains(&label),
                "{label} not in {:?}",
                watcher.plans
            );
        }
    }
    assert!(watcher.plans.iter().any(|p| p == "ready pose"));
    assert_eq!(watcher.ticks, report.ticks);
    assert_eq!(report.outcome, Outcome::Completed, "{:?}", report.failure);
    let extracted: Vec<&str> = kinematic
        .extracted
        .iter()
        .map(|b| b.name.as_str())
        .collect();
    let delivered: Vec<&str> = report
        .boxes
        .iter()
        .filter(|b| b.outcome == "delivered")
        .map(|b| b.name.as_str())
        .collect();
    let mut sorted = extracted.clone();
    sorted.sort();
    let mut got = delivered.clone();
    got.sort();
    assert_eq!(got, sorted, "{:?}", report.boxes);
    assert_eq!(report.boxes_delivered, Some(boxes));
    assert_eq!(report.boxes_dropped, Some(0));
    assert_eq!(report.boxes_knocked, Some(0));
    assert_eq!(report.unplanned_contacts, Some(0), "{:?}", report.failure);
    assert_eq!(report.boxes_total, Some(112));
    assert!(
        !report
            .events
            .iter()
            .any(|e| matches!(e, Event::ProtectiveStop { .. })),
        "{:?}",
        report.events
    );
    // The base ended at the last box's placement, not where it was parked.
    let parked = match &s.scenario().unwrap().cell {
        world::CellConfig::Rack(r) => r.world_from_parking(),
        _ => unreachable!(),
    };
    let now = twin.world_from_mobile_base().unwrap();
    assert!(
        (now.translation.vector - parked.translation.vector).norm() > 1.0,
        "{now:?}"
    );
    for b in report.boxes.iter().filter(|b| b.outcome == "delivered") {
        assert!(
            b.planning_time_s.is_some() && b.sim_time_s.is_some_and(|t| t > 1.0),
            "{b:?}"
        );
    }
}

#[test]
fn a_depalletization_repeats_bit_for_bit() {
    let s = spec(BasePolicy::CpFixed, RackSize::Low, 0.3, 0.3);
    let (a, ta) = physics(&s, 1, 2.0);
    let (b, tb) = physics(&s, 1, 2.0);
    assert_eq!(a.outcome, Outcome::Completed, "{:?}", a.failure);
    assert_eq!(a.boxes_delivered, Some(1), "{:?}", a.boxes);
    assert_eq!(a.sim_time_s, b.sim_time_s);
    assert_eq!(a.events, b.events);
    let outcomes = |r: &EpisodeReport| -> Vec<(String, String)> {
        r.boxes
            .iter()
            .map(|b| (b.name.clone(), b.outcome.clone()))
            .collect()
    };
    assert_eq!(outcomes(&a), outcomes(&b));
    for (x, y) in ta.boxes().iter().zip(tb.boxes()) {
        assert_eq!(x.world_from_box, y.world_from_box, "{}", x.name);
    }
}

#[test]
fn a_carton_too_heavy_for_a_side_grasp_is_lost_and_counted_as_dropped() {
    // 5 kg (the study's default carton) held by its front face: 5.9 N m of peel on one pad.
    let s = spec(BasePolicy::CpFixed, RackSize::Low, 0.3, 0.3);
    let (r, twin) = physics(&s, 1, 5.0);
    assert_eq!(r.outcome, Outcome::Completed, "{:?}", r.failure);
    let attempted: Vec<_> = r.boxes.iter().filter(|b| b.side.is_some()).collect();
    assert_eq!(attempted.len(), 1, "{:?}", r.boxes);
    assert_eq!(attempted[0].side.as_deref(), Some("front"));
    assert_eq!(attempted[0].outcome, "dropped");
    assert_eq!((r.boxes_delivered, r.boxes_dropped), (Some(0), Some(1)));
    assert!(r.events.iter().any(|e| matches!(
        e,
        Event::Detach { reason, .. } if reason == "overload"
    )));
    assert!(
        r.phases
            .iter()
            .any(|(_, p)| p.contains("failed: digital input 1 fell")),
        "{:?}",
        r.phases
    );
    // The arm went back to the ready pose and the episode ended cleanly.
    assert!(twin.held_box().is_none());
}
