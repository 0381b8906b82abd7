//! Run one depalletization of the chapter 1 study and print what came off.
//!
//! `cargo run --release -p palletwin-plan --example depal_one -- ur10 HC cp-centered medium 0.5 0.3 [max_boxes]`
//!
//! Environment: `PICK_ITERS`, `TRANSPORT_ITERS` override the search budgets.

use std::process::ExitCode;
use std::str::FromStr;

use plan::depal::{DepalOptions, DepalSpec, GraspSide, run};

const USAGE: &str = "usage: depal_one ROBOT MOUNT POLICY PALLET H D [MAX_BOXES]\n  e.g. depal_one ur10 HC cp-centered medium 0.5 0.3";

fn main() -> ExitCode {
    match depal_one() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("depal_one: {e}\n{USAGE}");
            ExitCode::from(2)
        }
    }
}

/// Argument `i` (`name` in messages) parsed, or `default` when absent.
fn arg<T: FromStr>(a: &[String], i: usize, name: &str, default: &str) -> Result<T, String>
where
    T::Err: std::fmt::Display,
{
    let text = a.get(i).map_or(default, String::as_str);
    text.parse()
        .map_err(|e| format!("argument {} ({name}) = {text:?}: {e}", i + 1))
}

/// An environment variable parsed, or `default` when unset.
fn env_or(name: &str, default: usize) -> Result<usize, String> {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .map_err(|e| format!("{name}={v:?}: {e} (a whole number of iterations)")),
        Err(_) => Ok(default),
    }
}

fn depal_one() -> Result<(), String> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() > 7 {
        return Err(format!("{} arguments, at most 7", a.len()));
    }
    let spec = DepalSpec {
        robot: arg(&a, 0, "robot", "ur10")?,
        mount: arg(&a, 1, "mount", "HC")?,
        policy: arg(&a, 2, "policy", "cp-centered")?,
        pallet: arg(&a, 3, "pallet", "medium")?,
        h: arg(&a, 4, "h (m)", "0.5")?,
        d: arg(&a, 5, "d (m)", "0.3")?,
    };
    let defaults = DepalOptions::default();
    let opts = DepalOptions {
        max_boxes: match a.get(6) {
            Some(_) => Some(arg(&a, 6, "max_boxes", "")?),
            None => None,
        },
        transport_iterations: env_or("TRANSPORT_ITERS", defaults.transport_iterations)?,
        pick_iterations: env_or("PICK_ITERS", defaults.pick_iterations)?,
        ..defaults
    };
    let r = run(&spec, &opts).map_err(|e| e.to_string())?;
    for b in &r.extracted {
        println!(
            "{:>10} layer {} {:>5} {:>7.1} ms {:>7} checks, motion {:.2} s",
            b.name,
            b.layer,
            b.side.as_str(),
            b.planning_time_s * 1e3,
            b.collision_checks,
            b.motion_time_s
        );
    }
    let times: Vec<f64> = r.extracted.iter().map(|b| b.planning_time_s).collect();
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    println!(
        "{}: {}/{} boxes (top {}, front {}, left {}, right {}), {} failed attempts, median {:.1} ms, wall {:.2} s, {} checks, not started: {:?}",
        spec.label(),
        r.extracted.len(),
        r.boxes_total,
        r.count(GraspSide::Top),
        r.count(GraspSide::Front),
        r.count(GraspSide::Left),
        r.count(GraspSide::Right),
        r.failed_attempts,
        median * 1e3,
        r.wall_time_s,
        r.collision_checks,
        r.not_started
    );
    let t = &r.search_times;
    println!(
        "  searches: pick ok {:.2} s, pick failed {:.2} s, transport ok {:.2} s, transport failed {:.2} s",
        t.pick_ok_s, t.pick_failed_s, t.transport_ok_s, t.transport_failed_s
    );
    for (stage, n) in plan::depal::FailureStage::ALL.iter().zip(r.failures) {
        println!("  failed at {:>20}: {n}", stage.as_str());
    }
    Ok(())
}
