//! `palletwin bench twin`: real-time factor of the physics twin, recording off and on, on the
//! first 200 s of the 168-box high-pallet depalletization and on the default episode. One
//! thread.

use std::path::Path;

use palletwin::episode::{self, Observer};
use palletwin::record::Recorder;
use sim::Twin;

use crate::Failure;

fn job(e: impl std::fmt::Display) -> Failure {
    Failure::Job(e.to_string())
}

fn episode(
    scenario: Option<&str>,
    max_time: f64,
    record: Option<&Path>,
) -> Result<(f64, f64), Failure> {
    let scenario = match scenario {
        Some(file) => {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
            world::Scenario::load(&path)?
        }
        None => world::default_scenario().map_err(job)?,
    };
    let mut twin = Twin::build(&scenario).map_err(job)?;
    let cell = episode::Cell::of(&twin);
    let (mut routine, target) = episode::controller_for(&cell).map_err(Failure::Job)?;
    let mut recorder = match record {
        Some(p) => Some(Recorder::to_file(p, "bench").map_err(Failure::Input)?),
        None => None,
    };
    let report = episode::run(
        &mut twin,
        &cell,
        &mut routine,
        &target,
        max_time,
        recorder.as_mut().map(|r| r as &mut dyn Observer),
    )
    .map_err(Failure::Job)?;
    Ok((report.sim_time_s, report.wall_time_s))
}

/// Run the benchmark and print a Markdown table: the rack's first 200 s once each way, the
/// default episode `rounds` times each way, alternated (median, min and max of its real-time
/// factor).
pub fn twin(rounds: usize) -> Result<String, Failure> {
    if rounds == 0 {
        return Err(Failure::Input("--rounds: give at least 1".into()));
    }
    let dir = std::env::temp_dir().join(format!("palletwin-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(job)?;
    let path = dir.join("run.rrd");
    let mut out = String::from(
        "| scene | recording | runs | simulated (s) | wall (s), median | real-time factor: median (min-max) |\n|---|---|---|---|---|---|\n",
    );
    let progress = indicatif::ProgressBar::new(2 + 2 * rounds as u64);
    let rack = "scenarios/bench-high-pallet.toml";
    for rec in [false, true] {
        let (sim_t, wall) = episode(Some(rack), 200.0, rec.then_some(path.as_path()))?;
        progress.inc(1);
        out += &row(
            "bench-high-pallet: 168-box depalletization, first 200 s simulated",
            rec,
            &[(sim_t, wall)],
        );
    }
    let mut default_runs = [Vec::new(), Vec::new()];
    for _ in 0..rounds {
        for rec in [false, true] {
            default_runs[usize::from(rec)].push(episode(
                None,
                200.0,
                rec.then_some(path.as_path()),
            )?);
            progress.inc(1);
        }
    }
    progress.finish_and_clear();
    for rec in [false, true] {
        out += &row(
            "default: pick, carry, peg probe (ch. 4 cart)",
            rec,
            &default_runs[usize::from(rec)],
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(out)
}

/// One table row of `twin`: runs of (simulated, wall) seconds.
fn row(name: &str, recording: bool, runs: &[(f64, f64)]) -> String {
    let mut rtf: Vec<f64> = runs.iter().map(|(s, w)| s / w).collect();
    rtf.sort_by(f64::total_cmp);
    let mut walls: Vec<f64> = runs.iter().map(|r| r.1).collect();
    walls.sort_by(f64::total_cmp);
    let range = if runs.len() > 1 {
        format!(" ({:.1}-{:.1}x)", rtf[0], rtf[rtf.len() - 1])
    } else {
        String::new()
    };
    format!(
        "| {name} | {} | {} | {:.1} | {:.3} | {:.1}x{range} |\n",
        if recording { "on (.rrd file)" } else { "off" },
        runs.len(),
        runs[0].0,
        percentile(&walls, 0.5),
        percentile(&rtf, 0.5),
    )
}

/// `palletwin bench plan`: the benchmark cell planned whole (kinematic study, one thread),
/// `rounds` times with each edge validation, alternately: boxes, per-box planning median and
/// p90, the run's wall time and collision checks.
pub fn plan(rounds: usize) -> Result<String, Failure> {
    use plan::EdgeValidation;
    use plan::depal::{DepalOptions, DepalSpec};
    if rounds == 0 {
        return Err(Failure::Input("--rounds: give at least 1".into()));
    }
    let spec = DepalSpec::BENCHMARK_CELL;
    let modes = [
        ("rake", EdgeValidation::Rake),
        ("certified", EdgeValidation::Certified),
    ];
    let mut out = format!(
        "Planning benchmark cell {} (kinematic, one thread), {rounds} round(s) each, alternately\n\n\
         | edges | round | boxes | per-box median (ms) | p90 (ms) | planning of the extracted boxes (s) | run wall (s) | collision checks |\n\
         |---|---|---|---|---|---|---|---|\n",
        spec.label()
    );
    let progress = indicatif::ProgressBar::new((rounds * modes.len()) as u64);
    for round in 1..=rounds {
        for (name, validation) in modes {
            let opts = DepalOptions {
                edge_validation: validation,
                ..DepalOptions::default()
            };
            let r = plan::depal::run(&spec, &opts).map_err(job)?;
            let mut times: Vec<f64> = r.extracted.iter().map(|b| b.planning_time_s).collect();
            times.sort_by(f64::total_cmp);
            let planning: f64 = times.iter().sum();
            out += &format!(
                "| {name} | {round} | {} / {} | {:.2} | {:.2} | {:.3} | {:.3} | {} |\n",
                r.extracted.len(),
                r.boxes_total,
                1e3 * percentile(&times, 0.5),
                1e3 * percentile(&times, 0.9),
                planning,
                r.wall_time_s,
                r.collision_checks
            );
            progress.inc(1);
        }
    }
    progress.finish_and_clear();
    Ok(out)
}

/// CPU time (s) of every thread of process `pid` (`/proc/PID/task/*/schedstat`, ns on CPU).
fn cpu_seconds(pid: &str) -> Result<f64, Failure> {
    let dir = format!("/proc/{pid}/task");
    let mut ns = 0u64;
    for entry in std::fs::read_dir(&dir).map_err(|e| job(format!("{dir}: {e}")))? {
        let path = entry.map_err(job)?.path().join("schedstat");
        if let Ok(text) = std::fs::read_to_string(&path) {
            ns += text
                .split_whitespace()
                .next()
                .and_then(|v| v.parse::<u64>().ok())
                .unwrap_or(0);
        }
    }
    Ok(ns as f64 * 1e-9)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// `palletwin bench rtde`: `palletwin serve` (the default scenario) in a child process, the
/// RTDE driver in this one servoing a slow sine for `seconds`: the period between state packages
/// as the client sees them (p50, p99, max), late commands, and the CPU use of the server idle
/// and serving.
pub fn rtde(seconds: f64) -> Result<String, Failure> {
    use std::io::{BufRead, BufReader, Write};
    use std::time::{Duration, Instant};

    if !(seconds.is_finite() && (1.0..=3600.0).contains(&seconds)) {
        return Err(Failure::Input(format!(
            "--seconds {seconds}: give 1 to 3600 seconds of servoing to time"
        )));
    }
    let exe = std::env::current_exe().map_err(job)?;
    let port = 41004u16;
    let mut child = std::process::Command::new(&exe)
        .args(["serve", "--rtde-port", &port.to_string()])
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .map_err(|e| job(format!("cannot start `palletwin serve`: {e}")))?;
    let pid = child.id().to_string();
    let result = (|| {
        let target = robots::ur::UrTarget::parse(&format!("rtde://127.0.0.1:{port}"))
            .map_err(Failure::Input)?;
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            if start.elapsed() > Duration::from_secs(30) {
                return Err(job("`palletwin serve` did not listen within 30 s"));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        // Idle: the 500 Hz loop with nobody connected.
        let idle_s = 3.0;
        let c0 = cpu_seconds(&pid)?;
        std::thread::sleep(Duration::from_secs_f64(idle_s));
        let idle_cpu = (cpu_seconds(&pid)? - c0) / idle_s;

        let model = robots::RobotModel::load(world::RobotModelId::Ur10e).map_err(job)?;
        let mut robot =
            robots::ur::UrRobot::connect(&model, &target, robots::ur::UrOptions::default())
                .map_err(job)?;
        let q0 = robots::Robot::observe(&robot).q;
        let steps = (seconds / 0.002).round() as usize;
        let mut periods = Vec::with_capacity(steps);
        let (s0, me0, t0) = (cpu_seconds(&pid)?, cpu_seconds("self")?, Instant::now());
        let mut last = Instant::now();
        for k in 0..steps {
            let t = k as f64 * 0.002;
            let mut q = q0;
            q[0] += 0.3 * (t * 0.5).sin();
            q[5] += 0.3 * (t * 0.5).sin();
            robots::Robot::step(&mut robot, &robots::Command::servo(q, 0)).map_err(job)?;
            let now = Instant::now();
            periods.push((now - last).as_secs_f64());
            last = now;
        }
        let wall = t0.elapsed().as_secs_f64();
        let serve_cpu = (cpu_seconds(&pid)? - s0) / wall;
        let client_cpu = (cpu_seconds("self")? - me0) / wall;
        let link = robot.link_stats();
        drop(robot);
        // Shut the server down the way an operator would.
        let mut d =
            std::net::TcpStream::connect(("127.0.0.1", target.dashboard_port)).map_err(job)?;
        let mut r = BufReader::new(d.try_clone().map_err(job)?);
        let mut line = String::new();
        r.read_line(&mut line).map_err(job)?;
        writeln!(d, "shutdown").map_err(job)?;
        line.clear();
        r.read_line(&mut line).map_err(job)?;
        periods.remove(0);
        periods.sort_by(f64::total_cmp);
        let ms = |v: f64| v * 1e3;
        Ok(format!(
            "| measure | value |\n|---|---|\n\
             | state packages timed | {} over {wall:.1} s |\n\
             | period p50 | {:.3} ms |\n| period p99 | {:.3} ms |\n| period max | {:.3} ms |\n\
             | period min | {:.3} ms |\n\
             | commands that missed their cycle | {} of {} |\n\
             | periods skipped by the client | {} |\n\
             | `palletwin serve` CPU, idle (no client) | {:.1} % of a core |\n\
             | `palletwin serve` CPU, serving the driver | {:.1} % of a core |\n\
             | driver (client) CPU | {:.1} % of a core |\n",
            periods.len(),
            ms(percentile(&periods, 0.5)),
            ms(percentile(&periods, 0.99)),
            ms(*periods.last().unwrap_or(&f64::NAN)),
            ms(*periods.first().unwrap_or(&f64::NAN)),
            link.late_commands,
            link.steps,
            link.skipped_periods,
            idle_cpu * 100.0,
            serve_cpu * 100.0,
            client_cpu * 100.0,
        ))
    })();
    if result.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    result
}

/// `palletwin bench camera`: per frame of the cart cell from the home pose (the gripper
/// camera), the render (z-buffer of the colliders), the sensor model and the detection, median
/// and 90th percentile over `frames` frames, one thread.
pub fn camera(frames: usize) -> Result<String, Failure> {
    use sim::camera::{CameraMount, CameraProfile, TwinCamera};
    use std::time::Instant;
    let frames = frames.max(1);
    let scenario = world::default_scenario().map_err(job)?;
    let mut twin = Twin::build(&scenario).map_err(job)?;
    let mut out = String::from(
        "| camera | resolution | render median / p90 (ms) | sensor model (ms) | detection (ms) | boxes |\n|---|---|---|---|---|---|\n",
    );
    for profile in [CameraProfile::D435, CameraProfile::OAK_D_PRO] {
        let mut camera = TwinCamera::new(profile, CameraMount::gripper_default(), 1);
        twin.attach_camera(camera.clone());
        let (mut render, mut sense, mut detect) = (Vec::new(), Vec::new(), Vec::new());
        let mut boxes = 0;
        for _ in 0..frames {
            let t = Instant::now();
            let rendered = twin.render_depth().ok_or_else(|| job("no camera"))?;
            render.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let frame = camera.sense(&rendered, 0);
            sense.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let found = control::detect_boxes(
                &frame,
                &control::DetectOptions {
                    footprint: Some([0.315, 0.23]),
                    ..Default::default()
                },
            );
            detect.push(t.elapsed().as_secs_f64());
            boxes = found.len();
        }
        let q = |v: &mut Vec<f64>, p: f64| {
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * p).round() as usize] * 1e3
        };
        out += &format!(
            "| {} | {} x {} | {:.2} / {:.2} | {:.2} | {:.2} | {boxes} |\n",
            profile.name,
            profile.width,
            profile.height,
            q(&mut render, 0.5),
            q(&mut render, 0.9),
            q(&mut sense, 0.5),
            q(&mut detect, 0.5),
        );
    }
    Ok(out)
}

/// What `palletwin bench settle` runs: the scripted rack scene of the MuJoCo side by side
/// (scripts/mujoco_side_by_side.py).
pub struct SettleOptions {
    /// Seconds the stack stands before the first box is taken away.
    pub settle_s: f64,
    /// Seconds between two boxes taken away.
    pub removal_interval_s: f64,
    /// Seconds the stack stands after the last box.
    pub rest_s: f64,
    /// The twin's freezing and Rapier's sleeping (`[sim] sleeping`); off, all 168 boxes stay
    /// dynamic bodies, as in a MuJoCo model without sleep.
    pub sleeping: bool,
    /// Write the scene (solids, boxes, schedule) as JSON here, for the other engine.
    pub scene_out: Option<std::path::PathBuf>,
}

/// The boxes of the top layer nearest the mobile base's placement, in a row (the first ones a
/// depalletization takes), nearest the rack's middle first.
fn front_row_of_top_layer(twin: &Twin) -> Vec<String> {
    let boxes = &twin.scene().boxes;
    let top = boxes
        .iter()
        .map(|b| b.world_from_box.translation.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let layer: Vec<_> = boxes
        .iter()
        .filter(|b| b.world_from_box.translation.z > top - 0.01)
        .collect();
    let Some(placement) = twin.scenario().rack().map(|r| r.world_from_mobile_base()) else {
        return Vec::new();
    };
    let centre = layer
        .iter()
        .map(|b| b.world_from_box.translation.vector)
        .sum::<nalgebra::Vector3<f64>>()
        / layer.len().max(1) as f64;
    // The direction from the layer's middle to the base, level.
    let mut towards = placement.translation.vector - centre;
    towards.z = 0.0;
    let towards = towards.normalize();
    let depth = |b: &world::SceneBox| (b.world_from_box.translation.vector - centre).dot(&towards);
    let front = layer
        .iter()
        .map(|b| depth(b))
        .fold(f64::NEG_INFINITY, f64::max);
    let mut row: Vec<_> = layer
        .into_iter()
        .filter(|b| depth(b) > front - 0.01)
        .collect();
    let across = |b: &world::SceneBox| {
        let v = b.world_from_box.translation.vector - centre;
        (v - towards * v.dot(&towards)).norm()
    };
    row.sort_by(|a, b| across(a).total_cmp(&across(b)).then(a.name.cmp(&b.name)));
    row.into_iter().map(|b| b.name.clone()).collect()
}

fn pose_json(p: &nalgebra::Isometry3<f64>) -> serde_json::Value {
    let q = p.rotation.quaternion();
    serde_json::json!({
        "pos": [p.translation.x, p.translation.y, p.translation.z],
        "quat_wxyz": [q.w, q.i, q.j, q.k],
    })
}

/// The twin's solids as another engine needs them: the fixed ones (the floor's top is z = 0),
/// the mobile base where it is parked, every box with its mass and inertia. The arm is left
/// out: parked at its home facing away from the rack, it touches nothing.
fn scene_json(twin: &Twin, schedule: &[(f64, String)], opts: &SettleOptions) -> serde_json::Value {
    use world::{Role, Shape};
    let mut statics = Vec::new();
    for o in &twin.scene().objects {
        if o.role == Role::MobileBase {
            continue;
        }
        let shape = match o.shape {
            Shape::Cuboid { half_extents: h } => {
                serde_json::json!({"kind": "box", "half_extents": [h.x, h.y, h.z]})
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                serde_json::json!({"kind": "cylinder", "radius": radius, "half_height": half_height})
            }
        };
        statics.push(serde_json::json!({"name": o.name, "shape": shape, "pose": pose_json(&o.world_from_object)}));
    }
    if let Some(world_from_mobile_base) = twin.world_from_mobile_base() {
        for (k, (mobile_base_from_part, h)) in twin.mobile_base_parts().iter().enumerate() {
            statics.push(serde_json::json!({
                "name": format!("mobile_base/{k}"),
                "shape": {"kind": "box", "half_extents": [h.x, h.y, h.z]},
                "pose": pose_json(&(world_from_mobile_base * mobile_base_from_part)),
            }));
        }
    }
    let boxes: Vec<_> = twin
        .boxes()
        .iter()
        .map(|b| {
            serde_json::json!({
                "name": b.name,
                "size": [b.size.x, b.size.y, b.size.z],
                "mass": b.mass,
                "inertia": [b.inertia.x, b.inertia.y, b.inertia.z],
                "pose": pose_json(&b.world_from_box),
            })
        })
        .collect();
    serde_json::json!({
        "scenario": twin.scenario().name,
        "timestep_s": sim::PHYSICS_DT,
        "palletwin_substeps": twin.scenario().sim.substeps,
        "palletwin_prediction_distance_m": twin.scenario().sim.prediction_distance,
        "gravity": [0.0, 0.0, -sim::GRAVITY],
        // Rapier averages a pair's two coefficients.
        "friction": {"box": sim::CARDBOARD_FRICTION, "fixed": sim::WOOD_FRICTION},
        "restitution": sim::BOX_RESTITUTION,
        "box_edge_radius_m": sim::BOX_EDGE_RADIUS,
        "statics": statics,
        "boxes": boxes,
        "schedule": {
            "settle_s": opts.settle_s,
            "removal": schedule.iter().map(|(t, n)| serde_json::json!({"t": t, "name": n})).collect::<Vec<_>>(),
            "removal_interval_s": opts.removal_interval_s,
            "rest_s": opts.rest_s,
        },
    })
}

/// `palletwin bench settle`: the 168-box high rack of scenarios/bench-high-pallet.toml with the
/// arm parked: it stands `settle_s`, the front row of the top layer is taken away one box every
/// `removal_interval_s`, and it stands `rest_s` more. JSON: wall and simulated time per phase,
/// how deep the stack settled and how far the boxes moved.
pub fn settle(opts: &SettleOptions) -> Result<String, Failure> {
    use robots::{Command, Robot};
    for (flag, v, least) in [
        ("--settle", opts.settle_s, 0.0),
        // At least one physics step between two boxes.
        ("--interval", opts.removal_interval_s, sim::PHYSICS_DT),
        ("--rest", opts.rest_s, 0.0),
    ] {
        if !v.is_finite() || v < least || v > 3600.0 {
            return Err(Failure::Input(format!(
                "{flag} {v}: give seconds from {least} to 3600"
            )));
        }
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bench-high-pallet.toml");
    let mut scenario = world::Scenario::load(&path)?;
    scenario.sim.sleeping = opts.sleeping;
    let mut twin = Twin::build(&scenario).map_err(job)?;
    let row = front_row_of_top_layer(&twin);
    if row.is_empty() {
        return Err(job("the bench scene has no rack and no top row"));
    }
    let schedule: Vec<(f64, String)> = row
        .iter()
        .enumerate()
        .map(|(k, n)| {
            (
                opts.settle_s + k as f64 * opts.removal_interval_s,
                n.clone(),
            )
        })
        .collect();
    if let Some(out) = &opts.scene_out {
        let text =
            serde_json::to_string_pretty(&scene_json(&twin, &schedule, opts)).map_err(job)?;
        std::fs::write(out, text)
            .map_err(|e| Failure::Input(format!("{}: cannot write: {e}", out.display())))?;
    }
    let layout: Vec<_> = twin.boxes().iter().map(|b| b.world_from_box).collect();
    let hold = Command::servo(twin.observe().q, 0);
    let dt = sim::PHYSICS_DT;
    let end_of_removal =
        schedule.last().map_or(opts.settle_s, |(t, _)| *t) + opts.removal_interval_s;
    let ends = [
        ("settle", opts.settle_s),
        ("removal", end_of_removal),
        ("rest", end_of_removal + opts.rest_s),
    ];
    let mut next = 0;
    let mut phases = Vec::new();
    let mut settled = Vec::new();
    let mut step: u64 = 0;
    let mut wall_total = 0.0;
    for (name, end) in ends {
        let started = std::time::Instant::now();
        let first = step;
        while (step as f64) * dt < end - 1e-9 {
            while next < schedule.len() && schedule[next].0 <= step as f64 * dt + 1e-9 {
                twin.remove_box(&schedule[next].1).map_err(job)?;
                next += 1;
            }
            twin.step(&hold).map_err(job)?;
            step += 1;
        }
        let wall = started.elapsed().as_secs_f64();
        wall_total += wall;
        let sim_s = (step - first) as f64 * dt;
        let awake = twin
            .boxes()
            .iter()
            .filter(|b| !b.sleeping && !b.taken)
            .count();
        phases.push(serde_json::json!({"name": name, "sim_s": sim_s, "wall_s": wall, "real_time_factor": sim_s / wall, "awake_at_end": awake, "solver_active_bodies_at_end": twin.active_bodies()}));
        if name == "settle" {
            settled = twin.boxes().iter().map(|b| b.world_from_box).collect();
        }
    }
    let end: Vec<_> = twin.boxes();
    let kept: Vec<usize> = (0..end.len()).filter(|&i| !end[i].taken).collect();
    let sink: Vec<f64> = kept
        .iter()
        .map(|&i| layout[i].translation.z - settled[i].translation.z)
        .collect();
    let moved_by_removal = kept
        .iter()
        .map(|&i| (end[i].world_from_box.translation.vector - settled[i].translation.vector).norm())
        .fold(0.0, f64::max);
    let sim_total = step as f64 * dt;
    let report = serde_json::json!({
        "engine": "palletwin (Rapier 0.36)",
        "settings": if opts.sleeping { "the twin's own: freezing far from the arm, Rapier sleeping" } else { "sleeping and freezing off: every box a dynamic body" },
        "boxes": end.len(),
        "removed": schedule.iter().map(|(_, n)| n).collect::<Vec<_>>(),
        "phases": phases,
        "sim_s": sim_total,
        "wall_s": wall_total,
        "real_time_factor": sim_total / wall_total,
        "sink_max_m": sink.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        "sink_mean_m": sink.iter().sum::<f64>() / sink.len().max(1) as f64,
        "max_penetration_m": twin.max_penetration(),
        "moved_by_removal_max_m": moved_by_removal,
    });
    serde_json::to_string_pretty(&report).map_err(job)
}
