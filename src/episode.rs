//! The episode runner: build the backend, pick the controller the scenario calls for, tick
//! observe -> update -> step until the controller is done, fails or time runs out, and report.

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use control::{PickAndProbe, ProbeConfig, ProbeResult, Routine, Step};
use robots::{Command, Observation, Robot};
use sim::{Event, Twin};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The controller finished its task.
    Completed,
    /// The controller or the robot gave up.
    Failed,
    /// The time limit passed first.
    TimedOut,
}

/// The JSON report of an episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeReport {
    /// How it ended.
    pub outcome: Outcome,
    /// Why, when it did not complete.
    pub failure: Option<String>,
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Controller.
    pub controller: String,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Wall-clock time of the loop (s). Not reproducible, unlike everything else.
    pub wall_time_s: f64,
    /// Simulated over wall time.
    pub real_time_factor: f64,
    /// Control periods run.
    pub ticks: u64,
    /// Physics steps run.
    pub physics_steps: u64,
    /// Twin events: grasps, detachments, protective stops.
    pub events: Vec<Event>,
    /// Deepest box contact penetration seen (m).
    pub max_penetration_m: f64,
    /// Box displacement in the gripper the scenario asked for (x m, y m, theta rad).
    pub grasp_offset_planned: Option<[f64; 3]>,
    /// Box displacement in the gripper at the end of the pick, measured in the twin.
    pub grasp_offset_true: Option<[f64; 3]>,
    /// What the peg probe found.
    pub probe: Option<ProbeResult>,
    /// Controller phases with their start times (s).
    pub phases: Vec<(f64, String)>,
}

/// Something that watches the episode tick by tick (the Rerun recorder).
pub trait Observer {
    /// Before the first tick.
    fn start(&mut self, twin: &Twin) -> Result<(), String>;
    /// After every tick.
    fn tick(&mut self, twin: &Twin, obs: &Observation, tick: u64) -> Result<(), String>;
    /// After the last tick.
    fn finish(&mut self, twin: &Twin, report: &EpisodeReport) -> Result<(), String>;
}

/// The controller of a scenario: the peg probe on cells with a peg.
pub fn controller_for(twin: &Twin) -> Result<(PickAndProbe, String), String> {
    let scenario = twin.scenario();
    let peg = scenario
        .pegs
        .first()
        .ok_or("the scenario has no peg: the default episode picks a box and probes a peg")?;
    let target = twin
        .scene()
        .boxes
        .first()
        .ok_or("the scenario has no boxes to pick")?
        .clone();
    let world_from_base = twin.world_from_base();
    let base_from_world = world_from_base.inverse();
    let detected = twin
        .detect_box(&target.name)
        .ok_or("the target box vanished")?;
    let peg_world = peg.pose.isometry();
    let peg_axis = base_from_world * peg_world.translation.vector;
    let peg_base = base_from_world * nalgebra::Point3::from(peg_axis);
    let peg_bottom = base_from_world * nalgebra::Point3::from(peg_world.translation.vector);
    let peg_xy = Vector2::new(peg_bottom.x, peg_bottom.y);
    let _ = peg_base;
    // Touch the peg at 80 % of its height; push from the robot's side, away from the base.
    let contact_z = peg_bottom.z + 0.8 * peg.height;
    let approach = peg_xy;
    let tau_max = if target.mass < 1.0 { 1.0 } else { 3.0 };
    let config = ProbeConfig::new(
        base_from_world * detected,
        Vector3::new(target.size.x, target.size.y, target.size.z),
        twin.gripper().flange_from_tcp,
        peg_xy,
        peg.radius,
        contact_z,
        approach,
        tau_max,
    );
    Ok((
        PickAndProbe::new(twin.model().clone(), config),
        target.name.clone(),
    ))
}

/// Run `routine` on `twin` for at most `max_time` simulated seconds.
pub fn run(
    twin: &mut Twin,
    routine: &mut PickAndProbe,
    target: &str,
    max_time: f64,
    mut observer: Option<&mut dyn Observer>,
) -> Result<EpisodeReport, String> {
    if let Some(o) = observer.as_deref_mut() {
        o.start(twin)?;
    }
    let started = Instant::now();
    let mut obs = twin.observe();
    let mut ticks = 0u64;
    let mut grasp_offset_true = None;
    let (outcome, failure) = loop {
        if obs.time() >= max_time {
            break (
                Outcome::TimedOut,
                Some(format!("not done after {max_time} s of simulated time")),
            );
        }
        let command = match routine.update(&obs) {
            Step::Command(c) => c,
            Step::ZeroFtSensor => {
                twin.zero_ft_sensor().map_err(|e| e.to_string())?;
                continue;
            }
            Step::Done => break (Outcome::Completed, None),
            Step::Failed(why) => break (Outcome::Failed, Some(why)),
        };
        obs = match twin.step(&command) {
            Ok(o) => o,
            Err(e) => break (Outcome::Failed, Some(e.to_string())),
        };
        ticks += 1;
        if obs.safety_mode == robots::SafetyMode::ProtectiveStop {
            // Hold still for the record, then stop: the controller cannot clear it.
            let _ = twin.step(&Command::stop(routine.outputs()));
            break (Outcome::Failed, Some("protective stop".into()));
        }
        if grasp_offset_true.is_none() && obs.input(robots::io::DI_PART_PRESENT) {
            grasp_offset_true = twin.true_grasp_offset().map(|(x, y, t)| [x, y, t]);
        }
        if let Some(o) = observer.as_deref_mut() {
            o.tick(twin, &obs, ticks)?;
        }
    };
    let wall = started.elapsed().as_secs_f64();
    let sim_time = twin.sim_time();
    let report = EpisodeReport {
        outcome,
        failure,
        scenario: twin.scenario().name.clone(),
        seed: twin.scenario().seed,
        controller: routine.name().into(),
        sim_time_s: sim_time,
        wall_time_s: wall,
        real_time_factor: if wall > 0.0 { sim_time / wall } else { 0.0 },
        ticks,
        physics_steps: twin.physics_steps(),
        events: twin.events().to_vec(),
        max_penetration_m: twin.max_penetration(),
        grasp_offset_planned: twin.planned_grasp_offset(target).map(|(x, y, t)| [x, y, t]),
        grasp_offset_true,
        probe: routine.result().cloned(),
        phases: routine.log().to_vec(),
    };
    if let Some(o) = observer {
        o.finish(twin, &report)?;
    }
    Ok(report)
}
