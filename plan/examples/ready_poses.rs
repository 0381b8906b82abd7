//! The ready pose of every run of the chapter 1 grid, as CSV on stdout: the joint angles (deg)
//! and their distance from the model's home (rad), to see which cells start in another IK
//! branch than the home's.
//!
//! `cargo run --release -p palletwin-plan --example ready_poses [ROBOT,...] > ready.csv`

use std::process::ExitCode;

use plan::depal::{DepalCell, DepalOptions, DepalSpec};
use world::{BasePolicy, MobileMount, RackSize, RobotModelId};

fn main() -> ExitCode {
    let robots: Result<Vec<RobotModelId>, String> = match std::env::args().nth(1) {
        Some(list) => list
            .split(',')
            .map(|r| r.parse().map_err(|e| format!("robot {r:?}: {e}")))
            .collect(),
        None => Ok(vec![
            RobotModelId::Ur10,
            RobotModelId::Crx10ia,
            RobotModelId::Crx10iaL,
            RobotModelId::H2515,
            RobotModelId::Hc20dt,
        ]),
    };
    let robots = match robots {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ready_poses: {e}\nusage: ready_poses [ROBOT,...]");
            return ExitCode::from(2);
        }
    };
    println!("robot,mount,policy,pallet,h,d,q1,q2,q3,q4,q5,q6,distance_from_home_rad");
    let opts = DepalOptions::default();
    for robot in robots {
        let home = robot.default_home();
        for mount in MobileMount::ALL {
            if mount != MobileMount::Hc && !robot.supports_vertical_mount() {
                continue;
            }
            let policies: &[BasePolicy] = match mount {
                MobileMount::Vrc => &[BasePolicy::CpShifted],
                _ => &[BasePolicy::CpFixed, BasePolicy::CpCentered],
            };
            for &policy in policies {
                for pallet in [RackSize::Low, RackSize::Medium, RackSize::High] {
                    for hi in 0..=8 {
                        for di in 1..=11 {
                            let (h, d) = (hi as f64 / 10.0, di as f64 / 10.0);
                            let spec = DepalSpec {
                                robot,
                                mount,
                                policy,
                                pallet,
                                h,
                                d,
                            };
                            let cell = match DepalCell::new(&spec, &opts) {
                                Ok(c) => c,
                                Err(e) => {
                                    eprintln!("ready_poses: {}: {e}", spec.label());
                                    return ExitCode::FAILURE;
                                }
                            };
                            let (q, dist) = match cell.home() {
                                Some(q) => (
                                    q.map(|v| format!("{:.1}", v.to_degrees())).join(","),
                                    format!("{:.3}", robots::joint_distance(&q, &home)),
                                ),
                                None => (",,,,,".to_string(), String::new()),
                            };
                            println!(
                                "{},{},{},{},{h:.1},{d:.1},{q},{dist}",
                                robot.as_str(),
                                mount.as_str(),
                                policy.as_str(),
                                pallet.as_str()
                            );
                        }
                    }
                }
            }
        }
    }
    ExitCode::SUCCESS
}
