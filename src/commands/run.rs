//! `palletwin run`: a headless episode on the twin, with an optional recording and report.

use std::path::{Path, PathBuf};

use palletwin::episode::{self, EpisodeReport, Observer, Outcome};
use palletwin::record::Recorder;
use robots::Observation;
use sim::Twin;

use crate::Failure;

/// What `palletwin run` was asked to do.
#[derive(Debug, Clone, Default)]
pub struct RunArgs {
    /// Scenario file; the embedded default when `None`.
    pub scenario: Option<PathBuf>,
    /// Seed override.
    pub seed: Option<u64>,
    /// Simulated time limit (s); `None`: 60, 400 for a contact plan, 1200 for the cycle,
    /// 60 + 30 per box for a rack depalletization.
    pub max_time: Option<f64>,
    /// JSON report path.
    pub report: Option<PathBuf>,
    /// `.rrd` recording path.
    pub record: Option<PathBuf>,
    /// Stream to a viewer: `Some(None)` spawns one, `Some(Some(url))` connects.
    pub viewer: Option<Option<String>>,
    /// Print the JSON report.
    pub json: bool,
    /// Run a contact plan and estimate the grasp offset: `M1`..`M24` or points `1,5,7`.
    pub contacts: Option<String>,
    /// Run the palletization cycle (with the contact plan, M8 by default).
    pub palletize: bool,
    /// How the probe pushes onto the peg: `line` or `force-mode`; None: `line`.
    pub push: Option<String>,
    /// Drive this arm over RTDE (`rtde://HOST[:PORT]`) instead of the twin in-process; the
    /// scenario's `backend` when left out.
    pub robot: Option<String>,
    /// Rack cells: stop after the planner has extracted this many boxes.
    pub max_boxes: Option<usize>,
    /// TAMP problems: the planner.
    pub planner: super::tamp::Planner,
    /// TAMP problems: the planner's wall-time limit (s).
    pub plan_time: f64,
    /// TAMP problems: plan in the unlimited symbolic space (PROTAMP-RRT samples poses).
    pub unlimited: bool,
    /// Write the gripper camera's frame at the start here.
    pub capture: Option<PathBuf>,
}

/// Progress over simulated time on stderr (hidden when stderr is not a terminal).
struct Progress {
    bar: indicatif::ProgressBar,
    name: String,
    inner: Vec<Box<dyn Observer>>,
}

impl Observer for Progress {
    fn start(&mut self, twin: &Twin) -> Result<(), String> {
        self.inner.iter_mut().try_for_each(|o| o.start(twin))
    }

    fn tick(&mut self, twin: &Twin, obs: &Observation, tick: u64) -> Result<(), String> {
        if tick.is_multiple_of(250) {
            self.bar.set_position((obs.time() * 10.0) as u64);
            if twin.world_from_mobile_base().is_some() {
                let boxes = twin.boxes();
                let delivered = boxes.iter().filter(|b| b.taken).count();
                self.bar.set_message(format!(
                    "{}: {delivered} / {} boxes delivered",
                    self.name,
                    boxes.len()
                ));
            }
        }
        self.inner
            .iter_mut()
            .try_for_each(|o| o.tick(twin, obs, tick))
    }

    fn plan(&mut self, path: &palletwin::episode::PlannedTcp) -> Result<(), String> {
        self.inner.iter_mut().try_for_each(|o| o.plan(path))
    }

    fn depth_frame(
        &mut self,
        frame: &robots::DepthFrame,
        world_from_camera: &nalgebra::Isometry3<f64>,
        detections: &[control::DetectedBox],
    ) -> Result<(), String> {
        self.inner
            .iter_mut()
            .try_for_each(|o| o.depth_frame(frame, world_from_camera, detections))
    }

    fn tick_remote(&mut self, obs: &Observation, tick: u64) {
        if tick.is_multiple_of(250) {
            self.bar.set_position((obs.time() * 10.0) as u64);
        }
    }

    fn finish(&mut self, twin: &Twin, report: &EpisodeReport) -> Result<(), String> {
        self.bar.finish_and_clear();
        self.inner
            .iter_mut()
            .try_for_each(|o| o.finish(twin, report))
    }
}

/// Run the episode.
pub fn run(args: &RunArgs) -> Result<String, Failure> {
    let mut scenario = match &args.scenario {
        Some(p) => match world::Scenario::load(p) {
            Err(world::ScenarioError::WrongKind { .. }) => return run_tamp(args, p),
            other => other?,
        },
        None => world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?,
    };
    let tamp_only = [
        (args.planner != super::tamp::Planner::Protamp, "--planner"),
        (args.unlimited, "--unlimited"),
    ];
    if let Some((_, flag)) = tamp_only.iter().find(|(given, _)| *given) {
        return Err(Failure::Input(format!(
            "{flag}: scenario `{}` is a cell, not a TAMP problem; {flag} applies to \
             `palletwin run scenarios/tamp/TASK.toml`",
            scenario.name
        )));
    }
    if let Some(s) = args.seed {
        scenario.seed = s;
    }
    let max_time = args.max_time.unwrap_or(if args.palletize {
        1200.0
    } else if args.contacts.is_some() {
        400.0
    } else {
        60.0
    });
    if !(max_time.is_finite() && max_time > 0.0) {
        return Err(Failure::Input(format!(
            "--max-time: {max_time} is not a positive number of seconds"
        )));
    }
    let remote = match (&args.robot, &scenario.backend) {
        (Some(url), _) => Some(url.clone()),
        (None, world::Backend::Rtde { .. }) => Some(scenario.backend.to_string()),
        (None, _) => None,
    };
    let cell = episode::Cell::new(&scenario).map_err(Failure::Job)?;
    if args.max_boxes.is_some() && !matches!(scenario.cell, world::CellConfig::Rack(_)) {
        return Err(Failure::Input(format!(
            "--max-boxes: scenario `{}` is not a rack cell ([cell.rack]); leave --max-boxes out",
            scenario.name
        )));
    }
    // A rack depalletization runs box after box: allow 30 s of simulated time per box.
    let max_time = match (&scenario.cell, args.max_time) {
        (world::CellConfig::Rack(_), None) => 60.0 + 30.0 * cell.scene().boxes.len() as f64,
        _ => max_time,
    };
    let plan = match &args.contacts {
        None => None,
        Some(spec) => Some((spec.to_uppercase(), parse_plan(spec)?)),
    };
    if args.palletize {
        super::require_peg(&scenario, args.scenario.as_deref(), "--palletize")?;
    } else if args.contacts.is_some() {
        super::require_peg(&scenario, args.scenario.as_deref(), "--contacts")?;
    }
    let push = match args.push.as_deref() {
        None => None,
        Some(how) => Some(control::ProbePush::parse(how).ok_or_else(|| {
            Failure::Input(format!(
                "--push: `{how}` is not a way to push; give `line` or `force-mode`"
            ))
        })?),
    };
    let mut cycle_targets = Vec::new();
    let (mut routine, target) = match &plan {
        _ if args.palletize => {
            let points = plan.as_ref().map(|(_, p)| p.clone()).unwrap_or_else(|| {
                control::contacts::configuration("M8")
                    .unwrap_or(&[2])
                    .to_vec()
            });
            let shrink = shrink_for(&scenario, &cell)?;
            let (c, targets) =
                episode::palletize_controller(&cell, &points, shrink).map_err(Failure::Input)?;
            let first = targets.first().map(|t| t.0.clone()).unwrap_or_default();
            cycle_targets = targets;
            (c, first)
        }
        None if matches!(scenario.cell, world::CellConfig::Rack(_)) => {
            if args.max_boxes == Some(0) {
                return Err(Failure::Input(
                    "--max-boxes: 0 boxes is no depalletization; give 1 or more".into(),
                ));
            }
            let opts = plan::depal::DepalOptions {
                max_boxes: args.max_boxes,
                ..episode::physical_depal_options()
            };
            // A cell without a ready pose or boxes is a job that cannot run, not bad input.
            episode::depal_controller(&cell, &opts).map_err(Failure::Job)?
        }
        None => episode::controller_for(&cell).map_err(Failure::Input)?,
        Some((_, points)) => {
            let (probe, target) =
                episode::estimation_controller(&cell, points).map_err(Failure::Input)?;
            (
                episode::observed(&cell, episode::Controller::Probe(probe))
                    .map_err(Failure::Input)?,
                target,
            )
        }
    };
    if let Some(push) = push
        && !routine.set_probe_push(push)
        && push != control::ProbePush::Line
    {
        return Err(Failure::Input(format!(
            "--push: `{}` applies to the peg probe (--contacts, --palletize or a cart cell's episode); this episode has no probe",
            push.as_str()
        )));
    }
    if let Some(url) = remote {
        if args.capture.is_some() {
            return Err(Failure::Input(
                "--capture: the camera is the twin's; it cannot capture over --robot".into(),
            ));
        }
        let report = run_remote(args, &url, &cell, &mut routine, &target, max_time, &plan)?;
        return finish(args, &report);
    }
    let mut twin = Twin::build(&scenario).map_err(|e| Failure::Job(e.to_string()))?;
    let observers = recorders(args, &scenario)?;
    let bar = progress_bar(max_time, &scenario.name);
    let mut progress = Progress {
        bar,
        name: scenario.name.clone(),
        inner: observers,
    };
    if let Some(dir) = &args.capture {
        use robots::DepthCamera;
        if twin.camera().is_none() {
            return Err(Failure::Input(format!(
                "--capture: scenario `{}` has no camera; add a [camera] table (model = \"d435\")",
                scenario.name
            )));
        }
        let frame = twin.capture().map_err(Failure::Job)?;
        super::detect::write_frame(dir, "frame_0000", &frame)?;
        // The recording shows the frame and what a detection with the scene's box footprint
        // finds in it.
        let footprint = cell
            .scene()
            .boxes
            .first()
            .map(|b| [b.size.x.max(b.size.y), b.size.x.min(b.size.y)]);
        let found = control::detect_boxes(
            &frame,
            &control::DetectOptions {
                footprint,
                ..Default::default()
            },
        );
        let pose = twin
            .world_from_camera()
            .ok_or_else(|| Failure::Job("no camera".into()))?;
        progress
            .depth_frame(&frame, &pose, &found)
            .map_err(Failure::Job)?;
    }
    let report = episode::run(
        &mut twin,
        &cell,
        &mut routine,
        &target,
        max_time,
        Some(&mut progress),
    )
    .map_err(Failure::Job)?;
    let mut report = report;
    if args.palletize {
        report.placements = episode::placements(&twin, &routine, &cycle_targets);
    }
    if let (Some((name, _)), Some(probe)) = (&plan, routine.probe())
        && report.outcome == Outcome::Completed
    {
        report.estimation = Some(estimate_episode(
            &scenario, &cell, name, probe, &target, &report,
        )?);
    }
    finish(args, &report)
}

/// The recorders `--record` and `--viewer` ask for, named after the scenario and its seed.
fn recorders(
    args: &RunArgs,
    scenario: &world::Scenario,
) -> Result<Vec<Box<dyn Observer>>, Failure> {
    let recording_id = format!("{}-seed{}", scenario.name, scenario.seed);
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    if let Some(path) = &args.record {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure::Input(format!("--record {}: {e}", path.display())))?;
        }
        observers.push(Box::new(
            Recorder::to_file(path, &recording_id).map_err(Failure::Input)?,
        ));
    }
    if let Some(url) = &args.viewer {
        observers.push(Box::new(
            Recorder::live(url.as_deref(), &recording_id).map_err(Failure::Input)?,
        ));
    }
    Ok(observers)
}

/// Solve a TAMP problem and execute the plan on the twin with suction (thesis ch. 2 in
/// physics); the report says whether the goal holds in the twin's final state.
fn run_tamp(args: &RunArgs, path: &Path) -> Result<String, Failure> {
    let flags = [
        (args.contacts.is_some(), "--contacts"),
        (args.palletize, "--palletize"),
        (args.max_boxes.is_some(), "--max-boxes"),
        (args.push.as_deref().is_some_and(|p| p != "line"), "--push"),
    ];
    if let Some((_, flag)) = flags.iter().find(|(given, _)| *given) {
        return Err(Failure::Input(format!(
            "{flag}: {} is a TAMP problem and {flag} applies to cell scenarios; leave {flag} out",
            path.display()
        )));
    }
    if !(args.plan_time.is_finite() && args.plan_time > 0.0) {
        return Err(Failure::Input(format!(
            "--plan-time: {} is not a positive number of seconds",
            args.plan_time
        )));
    }
    if args.unlimited && !args.planner.kind().samples_poses() {
        return Err(Failure::Input(format!(
            "--unlimited: {} plans in the finite symbolic space only; leave --unlimited out",
            args.planner.kind().as_str()
        )));
    }
    let problem = world::tamp::TampProblem::load(path)?;
    let seed = args.seed.unwrap_or(1);
    let finite = !args.unlimited;
    let mut domain =
        plan::tamp::Domain::new(&problem, plan::tamp::DomainOptions::default(), finite)
            .map_err(|e| Failure::Job(e.to_string()))?;
    eprintln!(
        "{}: planning with {} (at most {} s)",
        problem.name,
        args.planner.kind().as_str(),
        args.plan_time
    );
    let result = args.planner.kind().solve(
        &mut domain,
        seed,
        std::time::Duration::from_secs_f64(args.plan_time),
        plan::tamp::ProtampConfig {
            sample_poses: args.unlimited,
            ..plan::tamp::ProtampConfig::default()
        },
    );
    let Some(solution) = result.solution.as_ref() else {
        return Err(Failure::Job(format!(
            "{}: no plan within {} s: {}",
            problem.name,
            args.plan_time,
            result.failure.as_deref().unwrap_or("the planner gave up")
        )));
    };
    let scenario = problem.scenario(seed);
    let cell = episode::Cell::new(&scenario).map_err(Failure::Job)?;
    let mut routine = episode::tamp_controller(&domain, solution, &cell).map_err(Failure::Job)?;
    let planning = episode::TampPlanning {
        planner: args.planner.kind().as_str().to_string(),
        planning_time_s: result.planning_time_s,
        symbolic_space: if finite { "finite" } else { "unlimited" }.to_string(),
    };
    // 20 s of simulated time per action is several times what one takes.
    let max_time = args.max_time.unwrap_or(30.0 + 20.0 * solution.len() as f64);
    if !(max_time.is_finite() && max_time > 0.0) {
        return Err(Failure::Input(format!(
            "--max-time: {max_time} is not a positive number of seconds"
        )));
    }
    if let Some(url) = &args.robot {
        // The same plan and controller over RTDE: the goal is the server's to judge (its
        // ground truth, `palletwin serve --report`), not known here.
        let mut report = run_remote(args, url, &cell, &mut routine, "", max_time, &None)?;
        report.tamp = Some(planning);
        return finish(args, &report);
    }
    let mut twin = Twin::build(&scenario).map_err(|e| Failure::Job(e.to_string()))?;
    let observers = recorders(args, &scenario)?;
    let mut progress = Progress {
        bar: progress_bar(max_time, &scenario.name),
        name: scenario.name.clone(),
        inner: observers,
    };
    let mut report = episode::run(
        &mut twin,
        &cell,
        &mut routine,
        "",
        max_time,
        Some(&mut progress),
    )
    .map_err(Failure::Job)?;
    report.goals = episode::check_goals(&twin, &problem, finite);
    report.goal_satisfied = Some(report.goals.iter().all(|g| g.satisfied));
    report.tamp = Some(planning);
    finish(args, &report)
}

/// Report an episode: JSON to `--report`, a summary (or the JSON) on stdout; a failed episode
/// is a failed job.
fn finish(args: &RunArgs, report: &EpisodeReport) -> Result<String, Failure> {
    let text = serde_json::to_string_pretty(&report).map_err(|e| Failure::Job(e.to_string()))?;
    if let Some(p) = &args.report {
        std::fs::write(p, format!("{text}\n"))
            .map_err(|e| Failure::Input(format!("--report {}: {e}", p.display())))?;
    }
    let mut summary = if args.json {
        format!("{text}\n")
    } else {
        summarize(report)
    };
    if let Some(p) = &args.record
        && !args.json
    {
        summary += &format!("recording: {}\n", p.display());
    }
    let failed = format!(
        "episode {:?}: {}{}",
        report.outcome,
        report.failure.as_deref().unwrap_or(""),
        stop_cause(report)
    );
    match report.outcome {
        Outcome::Completed if report.goal_satisfied == Some(false) => {
            let failed =
                "episode Completed, but the TAMP goal does not hold in the twin's final state";
            if args.json {
                Err(Failure::Report {
                    document: summary,
                    message: failed.into(),
                })
            } else {
                Err(Failure::Job(format!("{summary}{failed}")))
            }
        }
        Outcome::Completed => Ok(summary),
        // The report on stdout, the reason on stderr.
        _ if args.json => Err(Failure::Report {
            document: summary,
            message: failed,
        }),
        _ => Err(Failure::Job(format!("{summary}{failed}"))),
    }
}

/// What stopped the arm, when, and in which controller phase, from the twin's protective-stop
/// event (` at 21.60 s in box 0: ToPeg: upper_arm_link#0 hit cart`); empty without one.
fn stop_cause(report: &EpisodeReport) -> String {
    report
        .events
        .iter()
        .find_map(|e| match e {
            sim::Event::ProtectiveStop { time, what } => {
                let phase = report
                    .phases
                    .iter()
                    .rev()
                    .find(|(t, _)| t <= time)
                    .map_or("its start", |(_, p)| p.as_str());
                Some(format!(" at {time:.2} s in {phase}: {what}"))
            }
            _ => None,
        })
        .unwrap_or_default()
}

/// The same controller over RTDE, against a UR or `palletwin serve`. Only what the arm reports
/// is known here: placements and grasp truth are the server's (`palletwin serve --report`).
fn run_remote(
    args: &RunArgs,
    url: &str,
    cell: &episode::Cell,
    routine: &mut episode::Controller,
    target: &str,
    max_time: f64,
    plan: &Option<(String, Vec<usize>)>,
) -> Result<EpisodeReport, Failure> {
    if args.record.is_some() || args.viewer.is_some() {
        return Err(Failure::Input(format!(
            "--record and --viewer need the twin's ground truth, which a run over RTDE ({url}) \
             does not have: record on the server side with `palletwin serve --record FILE`"
        )));
    }
    let ur_target =
        robots::ur::UrTarget::parse(url).map_err(|e| Failure::Input(format!("--robot: {e}")))?;
    if !cell.model().id.to_string().starts_with("ur") {
        return Err(Failure::Input(format!(
            "--robot {url}: RTDE drives Universal Robots arms, and scenario `{}` has a {} \
             ([robot] model); run it on the twin (leave --robot out) or pick a UR model",
            cell.scenario().name,
            cell.model().id
        )));
    }
    let mut robot = robots::ur::UrRobot::connect(
        cell.model(),
        &ur_target,
        robots::ur::UrOptions {
            cell: Some(format!(
                "{} {}",
                cell.scenario().name,
                cell.scenario().cell.kind()
            )),
            ..robots::ur::UrOptions::default()
        },
    )
    .map_err(|e| match e {
        // The arm behind the address is not the scenario's: bad input, not a failed job.
        robots::RobotError::Mismatch(_) => Failure::Input(format!("--robot {url}: {e}")),
        _ => Failure::Job(e.to_string()),
    })?;
    let bar = progress_bar(max_time, &format!("{} over {url}", cell.scenario().name));
    let mut progress = Progress {
        bar,
        name: cell.scenario().name.clone(),
        inner: Vec::new(),
    };
    let mut report = episode::run(
        &mut robot,
        cell,
        routine,
        target,
        max_time,
        Some(&mut progress),
    )
    .map_err(Failure::Job)?;
    if let (Some((name, _)), Some(probe)) = (plan, routine.probe())
        && report.outcome == Outcome::Completed
    {
        report.estimation = Some(estimate_episode(
            cell.scenario(),
            cell,
            name,
            probe,
            target,
            &report,
        )?);
    }
    drop(robot);
    Ok(report)
}

fn progress_bar(max_time: f64, message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new((max_time * 10.0) as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} simulating {bar:30} {msg} [{elapsed_precise}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(message.to_string());
    bar
}

/// The twin's f_x, f_y for the scenario's first box (thesis §4.3.1).
fn shrink_for(scenario: &world::Scenario, cell: &episode::Cell) -> Result<[f64; 2], Failure> {
    let mass = cell.scene().boxes.first().map_or(0.25, |b| b.mass);
    let cal = palletwin::calibrate::calibrate(scenario, &[mass]).map_err(Failure::Job)?;
    Ok(cal.shrink(mass))
}

/// `M24` or `1,5,7`.
fn parse_plan(spec: &str) -> Result<Vec<usize>, Failure> {
    if let Some(points) = control::contacts::configuration(spec) {
        return Ok(points.to_vec());
    }
    spec.split(',')
        .map(|p| {
            p.trim().parse::<usize>().ok().filter(|i| (1..=12).contains(i)).ok_or_else(|| {
                Failure::Input(format!(
                    "--contacts: `{spec}` is neither a configuration M1 .. M24 nor reference points 1 .. 12, comma separated"
                ))
            })
        })
        .collect()
}

/// The estimate of a contact-plan episode, with the outline shrunk by the twin's calibration
/// for this box (two calibration pushes, thesis §4.3.1).
fn estimate_episode(
    scenario: &world::Scenario,
    cell: &episode::Cell,
    name: &str,
    probe: &control::PickAndProbe,
    target: &str,
    report: &EpisodeReport,
) -> Result<palletwin::estimation::EstimationReport, Failure> {
    let b = cell
        .scene()
        .scene_box(target)
        .ok_or_else(|| Failure::Job("the target box vanished".into()))?;
    let cal = palletwin::calibrate::calibrate(scenario, &[b.mass]).map_err(Failure::Job)?;
    palletwin::estimation::estimate_from(name, probe, cal.shrink(b.mass), report.grasp_offset_true)
        .map_err(Failure::Job)
}

fn summarize(r: &EpisodeReport) -> String {
    let truth = if r.ground_truth {
        format!(
            "{} events, max penetration {:.2} mm",
            r.events.len(),
            r.max_penetration_m * 1e3
        )
    } else {
        "events and penetration not available over RTDE (the twin's ground truth: \
         `palletwin serve --report`)"
            .to_string()
    };
    let mut s = format!(
        "scenario {} seed {}: {:?} after {:.2} s simulated in {:.2} s ({:.1}x real time), {truth}\n",
        r.scenario, r.seed, r.outcome, r.sim_time_s, r.wall_time_s, r.real_time_factor,
    );
    if let Some(total) = r.boxes_total {
        let count = |k: &str| r.boxes.iter().filter(|b| b.outcome == k).count();
        let n = |v: Option<usize>| v.map_or("not known over RTDE".to_string(), |v| v.to_string());
        s += &format!(
            "depalletization: {} of {total} boxes delivered, {} dropped, {} knocked, {} seal not formed, {} not extracted by the planner; unplanned arm contacts: {}\n",
            n(r.boxes_delivered),
            n(r.boxes_dropped),
            n(r.boxes_knocked),
            count("seal_not_formed"),
            count("not_extracted"),
            n(r.unplanned_contacts),
        );
    }
    if let Some(p) = &r.probe {
        s += &format!(
            "peg contact: {:.2} N m after {:.1} mm of push ({}), contact at ({:.1}, {:.1}) mm in the gripper\n",
            p.torque,
            p.travel * 1e3,
            match r.probe_push.as_deref() {
                Some("force-mode") => "UR force mode",
                _ => "straight line",
            },
            p.contact_in_tcp[0] * 1e3,
            p.contact_in_tcp[1] * 1e3
        );
    }
    for p in &r.placements {
        s += &format!(
            "placed {}: {:.1} mm, {:.2} deg from its target{}\n",
            p.object,
            p.error_xy_m * 1e3,
            p.error_theta_rad.to_degrees(),
            p.failure
                .as_ref()
                .map(|f| format!(" (given up: {f})"))
                .unwrap_or_default()
        );
    }
    if let Some(t) = &r.tamp {
        let done = r.actions.iter().filter(|a| a.executed).count();
        s += &format!(
            "tamp: {} planned {} actions in {:.2} s ({} symbolic space); {done} of them executed\n",
            t.planner,
            r.actions.len(),
            t.planning_time_s,
            t.symbolic_space
        );
    }
    for g in &r.goals {
        let off = match (g.position_error_m, g.yaw_error_rad) {
            (Some(d), Some(y)) => format!("{:.1} mm, {:.1} deg from it, ", d * 1e3, y.to_degrees()),
            _ => String::new(),
        };
        s += &format!(
            "goal {} at {}: {} ({off}{:.1} mm above its surface, tilted {:.1} deg)\n",
            g.object,
            g.target,
            if g.satisfied {
                "holds"
            } else {
                "does not hold"
            },
            g.height_error_m * 1e3,
            g.tilt_rad.to_degrees()
        );
    }
    match (r.goal_satisfied, &r.tamp) {
        (Some(ok), _) => s += &format!("goal satisfied: {ok}\n"),
        (None, Some(_)) => {
            s += "goal satisfied: not known over RTDE (the twin's ground truth: `palletwin serve --report`)\n"
        }
        (None, None) => {}
    }
    let seconds = |v: Option<f64>| v.map_or("not modelled".to_string(), |v| format!("{v:.1} s"));
    for b in &r.cycle_timing {
        s += &format!(
            "box {} cycle {:.1} s: detection {}, planning {}, estimation {:.1} s, other {:.1} s\n",
            b.index,
            b.total_s,
            seconds(b.detection_s),
            seconds(b.planning_s),
            b.estimation_s,
            b.other_s
        );
    }
    if let Some(e) = &r.estimation {
        let d = e.displacement;
        s += &format!(
            "estimate from {} contacts ({}): ({:.1} mm, {:.1} mm, {:.2} deg), determined: {}\n",
            e.contacts.len(),
            e.configuration,
            d.x * 1e3,
            d.y * 1e3,
            d.theta.to_degrees(),
            e.determined.join(", ")
        );
        if let (Some(xy), Some(th)) = (e.error_xy_m, e.error_theta_rad) {
            s += &format!(
                "estimate error against the twin's truth: {:.2} mm, {:.2} deg\n",
                xy * 1e3,
                th.to_degrees()
            );
        }
    }
    if let (Some(planned), Some(b)) = (r.grasp_offset_planned, r.grasp_offset_true) {
        // The twin measures against the nearer of the box's two grasps a half turn apart, which
        // flips x and y; print the plan the same way so equal offsets read equal.
        let flipped = [-planned[0], -planned[1], planned[2]];
        let gap = |p: &[f64; 3]| (p[0] - b[0]).hypot(p[1] - b[1]);
        let a = if gap(&flipped) < gap(&planned) {
            flipped
        } else {
            planned
        };
        s += &format!(
            "grasp offset (against the nearer of the box's two half-turn grasps): planned ({:.1} mm, {:.1} mm, {:.2} deg), in the twin ({:.1} mm, {:.1} mm, {:.2} deg)\n",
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

/// `palletwin` with no arguments: the default episode, the palletization cycle of the default
/// scenario (thesis §4.3.3), recorded to `recordings/default.rrd`.
pub fn default_episode() -> Result<String, Failure> {
    run(&RunArgs {
        record: Some(Path::new("recordings/default.rrd").to_path_buf()),
        palletize: true,
        ..RunArgs::default()
    })
}
