//! `palletwin serve`: the twin behind a virtual UR controller (RTDE, dashboard, script ports),
//! paced to wall-clock time, until Ctrl-C or a dashboard `shutdown`.

use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use palletwin::episode::Observer;
use palletwin::record::Recorder;

use serde::Serialize;
use sim::Twin;
use sim::virtual_ur::{LoopStats, ServeConfig, VirtualUr};

use crate::Failure;

/// What `palletwin serve` was asked to do.
#[derive(Debug, Clone)]
pub struct ServeArgs {
    /// Scenario file; the embedded default when `None`.
    pub scenario: Option<PathBuf>,
    /// Seed override.
    pub seed: Option<u64>,
    /// Address to bind.
    pub host: IpAddr,
    /// RTDE port; the dashboard and script ports follow the UR layout below it unless given.
    pub rtde_port: u16,
    /// Dashboard port.
    pub dashboard_port: Option<u16>,
    /// Script ports.
    pub script_ports: Option<Vec<u16>>,
    /// Where to write the ground-truth report at shutdown.
    pub report: Option<PathBuf>,
    /// Control cycles per period of wall-clock time (1: real time).
    pub speedup: f64,
    /// Record the served twin to this `.rrd` file.
    pub record: Option<PathBuf>,
}

/// Ground truth when the server stops: where every box is, what happened, how the loop kept time.
#[derive(Debug, Serialize)]
pub struct ServeReport {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Loop timing.
    pub cycles: u64,
    /// Cycles that started more than one period late.
    pub overruns: u64,
    /// Longest robot step (s).
    pub max_step_s: f64,
    /// Twin events (grasps, detachments, protective stops).
    pub events: Vec<sim::Event>,
    /// Every box: name, centre (m), yaw (rad).
    pub boxes: Vec<BoxPose>,
    /// Rack cells: the boxes delivered on the mobile base's deposit spot and taken off it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub delivered: Vec<String>,
    /// Serving a TAMP problem: whether its goal holds at shutdown, read as the finite
    /// symbolic space reads it (a goal's pose where it names one, else its region).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_satisfied: Option<bool>,
    /// Serving a TAMP problem: each goal at shutdown.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub goals: Vec<palletwin::episode::GoalCheck>,
}

/// A box at shutdown.
#[derive(Debug, Serialize)]
pub struct BoxPose {
    /// Name.
    pub name: String,
    /// `world_from_box` translation (m).
    pub position: [f64; 3],
    /// Rotation about world z (rad).
    pub yaw: f64,
}

/// The report of a twin after serving.
pub fn report(twin: &Twin, stats: LoopStats) -> ServeReport {
    ServeReport {
        scenario: twin.scenario().name.clone(),
        seed: twin.scenario().seed,
        sim_time_s: twin.sim_time(),
        cycles: stats.cycles,
        overruns: stats.overruns,
        max_step_s: stats.max_step_s,
        events: twin.events().to_vec(),
        boxes: twin
            .scene()
            .boxes
            .iter()
            .filter_map(|b| {
                let p = twin.box_pose(&b.name)?;
                let t = p.translation.vector;
                Some(BoxPose {
                    name: b.name.clone(),
                    position: [t.x, t.y, t.z],
                    yaw: p.rotation.euler_angles().2,
                })
            })
            .collect(),
        delivered: twin
            .boxes()
            .into_iter()
            .filter(|b| b.taken)
            .map(|b| b.name)
            .collect(),
        goal_satisfied: None,
        goals: Vec::new(),
    }
}

/// Serve until stopped.
pub fn serve(args: &ServeArgs) -> Result<String, Failure> {
    let mut problem = None;
    let mut scenario = match &args.scenario {
        // A TAMP problem serves its table cell: the client plans and executes the plan.
        Some(p) => match world::Scenario::load(p) {
            Err(world::ScenarioError::WrongKind { .. }) => {
                let tamp = world::tamp::TampProblem::load(p)?;
                let scenario = tamp.scenario(args.seed.unwrap_or(1));
                problem = Some(tamp);
                scenario
            }
            other => other?,
        },
        None => world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?,
    };
    if let Some(s) = args.seed {
        scenario.seed = s;
    }
    if !matches!(
        scenario.robot.model,
        world::RobotModelId::Ur10e | world::RobotModelId::Ur10
    ) {
        return Err(Failure::Input(format!(
            "{}: the virtual controller is a UR controller, the scenario's robot is {}: set \
             [robot] model = \"ur10e\" (or \"ur10\")",
            args.scenario
                .as_ref()
                .map_or("the default scenario".into(), |p| p.display().to_string()),
            scenario.robot.model
        )));
    }
    let below = |k: u16| {
        args.rtde_port.checked_sub(k).ok_or_else(|| {
            Failure::Input(format!(
                "--rtde-port {}: too low to put the dashboard and script ports below it; give \
                 --dashboard-port and --script-ports",
                args.rtde_port
            ))
        })
    };
    let dashboard_port = match args.dashboard_port {
        Some(p) => p,
        None if args.rtde_port == 0 => 0,
        None => below(5)?,
    };
    let script_ports = match &args.script_ports {
        Some(p) => p.clone(),
        None if args.rtde_port == 0 => vec![0, 0],
        None => vec![below(2)?, below(1)?],
    };
    if !(args.speedup.is_finite() && (0.01..=100.0).contains(&args.speedup)) {
        return Err(Failure::Input(format!(
            "--speedup {}: give a factor between 0.01 and 100 (1 is real time)",
            args.speedup
        )));
    }
    let twin = Twin::build(&scenario).map_err(|e| Failure::Job(e.to_string()))?;
    let config = ServeConfig {
        host: args.host,
        rtde_port: args.rtde_port,
        dashboard_port,
        script_ports,
        speedup: args.speedup,
        cell: Some(format!("{} {}", scenario.name, scenario.cell.kind())),
        // What the real controller reports: ur_rtde picks 125 Hz for a CB3 (major 3), 500 Hz
        // for an e-Series.
        version: if scenario.robot.model == world::RobotModelId::Ur10 {
            [3, 15, 8, 0]
        } else {
            ServeConfig::default().version
        },
        ..ServeConfig::default()
    };
    let recorder = match &args.record {
        None => None,
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .map_err(|e| Failure::Input(format!("--record {}: {e}", path.display())))?;
            }
            let id = format!("{}-seed{}-served", scenario.name, scenario.seed);
            let mut r = Recorder::to_file(path, &id).map_err(Failure::Input)?;
            r.start(&twin).map_err(Failure::Job)?;
            Some(Arc::new(Mutex::new(r)))
        }
    };
    // The recorder rides on the robot thread; a failing sink is reported once, not per cycle.
    let hook = recorder.clone().map(|r| {
        let mut failed = false;
        Box::new(move |twin: &Twin, obs: &robots::Observation, cycle: u64| {
            let result = r
                .lock()
                .map_err(|e| e.to_string())
                .and_then(|mut r| r.tick(twin, obs, cycle));
            if let (Err(e), false) = (result, failed) {
                failed = true;
                eprintln!("palletwin serve: recording stopped: {e}");
            }
        }) as sim::virtual_ur::CycleHook<Twin>
    });
    let server = VirtualUr::start_with_hook(twin, config, hook)
        .map_err(|e| Failure::Input(e.to_string()))?;
    let stop = server.stopper();
    ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
        .map_err(|e| Failure::Job(format!("cannot install the Ctrl-C handler: {e}")))?;
    let ports: Vec<String> = server
        .script_addrs()
        .iter()
        .map(|a| a.port().to_string())
        .collect();
    eprintln!(
        "palletwin serve: {} ({}) on {}: RTDE {}, dashboard {}, script {}; stop with Ctrl-C or \
         the dashboard's `shutdown`",
        scenario.name,
        scenario.robot.model,
        args.host,
        server.rtde_addr().port(),
        server.dashboard_addr().port(),
        ports.join("/")
    );
    let (twin, stats) = server.wait();
    let mut r = report(&twin, stats);
    if let Some(problem) = &problem {
        r.goals = palletwin::episode::check_goals(&twin, problem, true);
        r.goal_satisfied = Some(r.goals.iter().all(|g| g.satisfied));
    }
    let text = serde_json::to_string_pretty(&r).map_err(|e| Failure::Job(e.to_string()))?;
    if let Some(rec) = recorder {
        let mut rec = rec.lock().map_err(|e| Failure::Job(e.to_string()))?;
        rec.log_report(&text).map_err(Failure::Job)?;
        rec.flush().map_err(Failure::Job)?;
    }
    if let Some(p) = &args.report {
        std::fs::write(p, format!("{text}\n"))
            .map_err(|e| Failure::Input(format!("--report {}: {e}", p.display())))?;
    }
    Ok(format!(
        "served {:.1} s of simulated time in {} cycles, {} overruns, longest step {:.2} ms\n",
        r.sim_time_s,
        r.cycles,
        r.overruns,
        r.max_step_s * 1e3
    ))
}
