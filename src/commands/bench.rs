//! `palletwin bench twin`: real-time factor of the physics twin, recording off and on, on the
//! 168-box high-pallet rack cell and on the default episode. One thread.

use std::path::Path;
use std::time::Instant;

use palletwin::episode::{self, Observer};
use palletwin::record::Recorder;
use robots::{Command, Robot};
use sim::Twin;

use crate::Failure;

fn job(e: impl std::fmt::Display) -> Failure {
    Failure::Job(e.to_string())
}

/// The rack cell with the arm sweeping back and forth beside the stack for `seconds`.
fn sweep(seconds: f64, record: Option<&Path>) -> Result<(f64, f64), Failure> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bench-high-pallet.toml");
    let scenario = world::Scenario::load(&path).map_err(|e| Failure::Input(e.to_string()))?;
    let mut twin = Twin::build(&scenario).map_err(job)?;
    let mut recorder = match record {
        Some(p) => Some(Recorder::to_file(p, "bench-high-pallet").map_err(Failure::Input)?),
        None => None,
    };
    if let Some(r) = recorder.as_mut() {
        r.start(&twin).map_err(Failure::Job)?;
    }
    let home = twin.observe().q;
    let mut far = home;
    far[0] += 1.2;
    far[1] += 0.4;
    far[2] -= 0.6;
    let started = Instant::now();
    let mut tick = 0u64;
    while twin.sim_time() < seconds {
        // Alternate between the two poses every 2 s of simulated time.
        let target = if ((twin.sim_time() / 2.0) as u64).is_multiple_of(2) {
            far
        } else {
            home
        };
        let obs = twin.step(&Command::servo(target, 0)).map_err(job)?;
        tick += 1;
        if let Some(r) = recorder.as_mut() {
            r.tick(&twin, &obs, tick).map_err(Failure::Job)?;
        }
    }
    if let Some(r) = recorder.as_ref() {
        r.flush().map_err(Failure::Job)?;
    }
    let wall = started.elapsed().as_secs_f64();
    Ok((twin.sim_time(), wall))
}

fn default_episode(record: Option<&Path>) -> Result<(f64, f64), Failure> {
    let scenario = world::default_scenario().map_err(job)?;
    let mut twin = Twin::build(&scenario).map_err(job)?;
    let (mut routine, target) = episode::controller_for(&twin).map_err(Failure::Job)?;
    let mut recorder = match record {
        Some(p) => Some(Recorder::to_file(p, "default-bench").map_err(Failure::Input)?),
        None => None,
    };
    let report = episode::run(
        &mut twin,
        &mut routine,
        &target,
        60.0,
        recorder.as_mut().map(|r| r as &mut dyn Observer),
    )
    .map_err(Failure::Job)?;
    Ok((report.sim_time_s, report.wall_time_s))
}

/// Run the benchmark and print a Markdown table.
pub fn twin(seconds: f64) -> Result<String, Failure> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(Failure::Input(format!(
            "--seconds: {seconds} is not a positive number"
        )));
    }
    let dir = std::env::temp_dir().join(format!("palletwin-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(job)?;
    let mut out = String::from(
        "| scene | recording | simulated (s) | wall (s) | real-time factor |\n|---|---|---|---|---|\n",
    );
    let runs: [(&str, bool); 4] = [
        ("bench-high-pallet (168 boxes, arm sweeping)", false),
        ("bench-high-pallet (168 boxes, arm sweeping)", true),
        ("default episode (pick, carry, peg probe)", false),
        ("default episode (pick, carry, peg probe)", true),
    ];
    for (k, (name, rec)) in runs.iter().enumerate() {
        let path = dir.join(format!("run{k}.rrd"));
        let record = rec.then_some(path.as_path());
        let (sim_t, wall) = if k < 2 {
            sweep(seconds, record)?
        } else {
            default_episode(record)?
        };
        out += &format!(
            "| {name} | {} | {sim_t:.1} | {wall:.2} | {:.1}x |\n",
            if *rec { "on (.rrd file)" } else { "off" },
            sim_t / wall
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(out)
}
