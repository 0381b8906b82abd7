//! Run one depalletization of the chapter 1 study and print what came off.
//!
//! `cargo run --release -p palletwin-plan --example depal_one -- ur10 HC cp-centered medium 0.5 0.3 [max_boxes]`

use plan::depal::{DepalOptions, DepalSpec, GraspSide, run};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let get = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let spec = DepalSpec {
        robot: get(0, "ur10").parse().expect("robot id"),
        mount: serde_plain(&get(1, "HC")),
        policy: serde_plain(&get(2, "cp-centered")),
        pallet: serde_plain(&get(3, "medium")),
        h: get(4, "0.5").parse().expect("h"),
        d: get(5, "0.3").parse().expect("d"),
    };
    let opts = DepalOptions {
        max_boxes: a.get(6).and_then(|s| s.parse().ok()),
        transport_iterations: std::env::var("TRANSPORT_ITERS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(DepalOptions::default().transport_iterations),
        pick_iterations: std::env::var("PICK_ITERS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(DepalOptions::default().pick_iterations),
        ..DepalOptions::default()
    };
    let r = run(&spec, &opts).expect("spec");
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
}

fn serde_plain<T: std::str::FromStr>(s: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    s.parse().expect("value")
}
