//! `palletwin run`: a headless episode on the twin, with an optional recording and report.

use std::path::Path;

use crate::Failure;
use palletwin::episode::{self, Outcome};

/// Run the episode of `scenario` (the embedded default when `None`).
pub fn run(
    scenario: Option<&Path>,
    seed: Option<u64>,
    max_time: f64,
    report_path: Option<&Path>,
    json: bool,
) -> Result<String, Failure> {
    let mut scenario = match scenario {
        Some(p) => world::Scenario::load(p).map_err(|e| Failure::Input(e.to_string()))?,
        None => world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?,
    };
    if let Some(s) = seed {
        scenario.seed = s;
    }
    if !(max_time.is_finite() && max_time > 0.0) {
        return Err(Failure::Input(format!(
            "--max-time: {max_time} is not a positive number of seconds"
        )));
    }
    let mut twin = sim::Twin::build(&scenario).map_err(|e| Failure::Job(e.to_string()))?;
    let (mut routine, target) = episode::controller_for(&twin).map_err(Failure::Input)?;
    let report =
        episode::run(&mut twin, &mut routine, &target, max_time, None).map_err(Failure::Job)?;
    let text = serde_json::to_string_pretty(&report).map_err(|e| Failure::Job(e.to_string()))?;
    if let Some(p) = report_path {
        std::fs::write(p, format!("{text}\n"))
            .map_err(|e| Failure::Input(format!("--report {}: {e}", p.display())))?;
    }
    let summary = if json {
        format!("{text}\n")
    } else {
        summarize(&report)
    };
    match report.outcome {
        Outcome::Completed => Ok(summary),
        _ => Err(Failure::Job(format!(
            "{}episode {:?}: {}",
            summary,
            report.outcome,
            report.failure.as_deref().unwrap_or("")
        ))),
    }
}

fn summarize(r: &episode::EpisodeReport) -> String {
    let mut s = format!(
        "scenario {} seed {}: {:?} after {:.2} s simulated in {:.2} s ({:.1}x real time), {} events, max penetration {:.2} mm\n",
        r.scenario,
        r.seed,
        r.outcome,
        r.sim_time_s,
        r.wall_time_s,
        r.real_time_factor,
        r.events.len(),
        r.max_penetration_m * 1e3
    );
    if let Some(p) = &r.probe {
        s += &format!(
            "peg contact: {:.2} N m after {:.1} mm of push, contact at ({:.1}, {:.1}) mm in the gripper\n",
            p.torque,
            p.travel * 1e3,
            p.contact_in_tcp[0] * 1e3,
            p.contact_in_tcp[1] * 1e3
        );
    }
    if let (Some(a), Some(b)) = (r.grasp_offset_planned, r.grasp_offset_true) {
        s += &format!(
            "grasp offset: planned ({:.1} mm, {:.1} mm, {:.2} deg), in the twin ({:.1} mm, {:.1} mm, {:.2} deg)\n",
            a[0] * 1e3,
            a[1] * 1e3,
            a[2].to_degrees(),
            b[0] * 1e3,
            b[1] * 1e3,
            b[2].to_degrees()
        );
    }
    s
}
