//! The ready pose of every run of the chapter 1 grid (`palletwin::depal_study::grid`), as CSV
//! on stdout: the joint angles (deg) and their distance from the model's home (rad), to see
//! which cells start in another IK branch than the home's.
//!
//! `cargo run --release --example ready_poses [ROBOT,...] > ready.csv`

use std::process::ExitCode;

use plan::depal::{DepalCell, DepalOptions};
use world::RobotModelId;

fn main() -> ExitCode {
    let robots: Option<Result<Vec<RobotModelId>, String>> = std::env::args().nth(1).map(|list| {
        list.split(',')
            .map(|r| r.parse().map_err(|e| format!("robot {r:?}: {e}")))
            .collect()
    });
    let robots = match robots.transpose() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ready_poses: {e}\nusage: ready_poses [ROBOT,...]");
            return ExitCode::from(2);
        }
    };
    println!("robot,mount,policy,pallet,h,d,q1,q2,q3,q4,q5,q6,distance_from_home_rad");
    let opts = DepalOptions::default();
    let grid = palletwin::depal_study::grid();
    for spec in grid
        .iter()
        .filter(|s| robots.as_ref().is_none_or(|r| r.contains(&s.robot)))
    {
        let cell = match DepalCell::new(spec, &opts) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("ready_poses: {}: {e}", spec.label());
                return ExitCode::FAILURE;
            }
        };
        let (q, dist) = match cell.home() {
            Some(q) => (
                q.map(|v| format!("{:.1}", v.to_degrees())).join(","),
                format!(
                    "{:.3}",
                    robots::joint_distance(&q, &spec.robot.default_home())
                ),
            ),
            None => (",,,,,".to_string(), String::new()),
        };
        println!(
            "{},{},{},{},{:.1},{:.1},{q},{dist}",
            spec.robot.as_str(),
            spec.mount.as_str(),
            spec.policy.as_str(),
            spec.pallet.as_str(),
            spec.h,
            spec.d
        );
    }
    ExitCode::SUCCESS
}
