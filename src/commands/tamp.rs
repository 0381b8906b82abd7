//! `palletwin tamp solve`: one TAMP problem (thesis ch. 2) with PROTAMP-RRT, TM-RRT or Planet, the solution
//! replayed by the validator.

use std::path::PathBuf;
use std::time::Duration;

use plan::tamp::{
    ActionKind, Domain, DomainOptions, PlannerKind, ProtampConfig, Strategy, validate,
};
use world::tamp::TampProblem;

use palletwin::tamp_study::Experiment;

use crate::Failure;

/// The TAMP planners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Planner {
    /// PROTAMP-RRT (thesis §2.2).
    #[default]
    Protamp,
    /// TM-RRT (Caccavale & Finzi 2022; finite symbolic space only).
    TmRrt,
    /// Planet (Thomason & Knepper 2019; finite symbolic space only).
    Planet,
}

impl Planner {
    pub fn kind(self) -> PlannerKind {
        match self {
            Planner::Protamp => PlannerKind::Protamp,
            Planner::TmRrt => PlannerKind::TmRrt,
            Planner::Planet => PlannerKind::Planet,
        }
    }

    fn as_str(self) -> &'static str {
        self.kind().as_str()
    }
}

/// PROTAMP-RRT's task planners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskPlanner {
    /// Best-first with depth-first dives and bounded memory (beyond the thesis).
    Hybrid,
    /// The thesis' A*-like best-first search.
    BestFirst,
}

impl TaskPlanner {
    /// The search it names.
    pub fn strategy(self) -> Strategy {
        match self {
            TaskPlanner::Hybrid => Strategy::Hybrid,
            TaskPlanner::BestFirst => Strategy::BestFirst,
        }
    }
}

/// `palletwin tamp solve`.
#[derive(Debug, Clone, clap::Args)]
pub struct SolveArgs {
    /// The problem file (scenarios/tamp/*.toml).
    pub scenario: PathBuf,
    /// The planner.
    #[arg(long, value_enum, default_value_t = Planner::Protamp)]
    pub planner: Planner,
    /// Planner seed: the same seed gives the same solution.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Wall-clock budget (s).
    #[arg(long, default_value_t = 60.0)]
    pub time_limit: f64,
    /// Sample new significant poses and aim at the goal regions (the unlimited symbolic space);
    /// without it, the file's predefined poses only, and the goals at their poses.
    #[arg(long)]
    pub unlimited: bool,
    /// PROTAMP-RRT's task planner: `hybrid` (best-first with depth-first dives, bounded
    /// memory) or `best-first` (the thesis' A*-like search).
    #[arg(long, value_enum, default_value_t = TaskPlanner::Hybrid)]
    pub task_planner: TaskPlanner,
    /// Search nodes each task planner call may hold (its memory bound; about 190 bytes each
    /// at 8 boxes).
    #[arg(long, default_value_t = ProtampConfig::default().max_task_nodes)]
    pub task_nodes: usize,
    /// Gigabytes (1e9 bytes) each task planner call may hold; past them the run ends "out of
    /// memory" (the thesis' A* ran out of its machine's 32 GB). Left out: no bound but
    /// --task-nodes.
    #[arg(long, value_name = "GB")]
    pub task_memory: Option<f64>,
    /// Write a Rerun recording (.rrd) of the tree and the solution.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Print JSON: solved, planning_time_s, configurations, symbolic_states, actions (with
    /// their joint paths, rad), and the validator's verdict. A problem left unsolved within the
    /// time limit prints the same document (`"solved": false`) and exits 1, as `palletwin plan`
    /// does when no extraction is found.
    #[arg(long)]
    pub json: bool,
}

/// Solve, validate, report.
pub fn solve_cmd(args: &SolveArgs) -> Result<String, Failure> {
    if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
        return Err(Failure::Input(format!(
            "--time-limit: {} is not a positive number of seconds",
            args.time_limit
        )));
    }
    let problem = TampProblem::load(&args.scenario)?;
    let mut domain = Domain::new(&problem, DomainOptions::default(), !args.unlimited)
        .map_err(|e| Failure::Job(e.to_string()))?;
    if args.task_nodes == 0 {
        return Err(Failure::Input(
            "--task-nodes: at least 1 (the search's root)".into(),
        ));
    }
    let max_task_bytes = match args.task_memory {
        None => None,
        Some(gb) if gb.is_finite() && gb > 0.0 => Some((gb * 1e9) as usize),
        Some(gb) => {
            return Err(Failure::Input(format!(
                "--task-memory: {gb} is not a positive number of gigabytes"
            )));
        }
    };
    if args.unlimited && !args.planner.kind().samples_poses() {
        return Err(Failure::Input(format!(
            "--unlimited: {} plans in the finite symbolic space only; leave --unlimited out",
            args.planner.as_str()
        )));
    }
    let result = args.planner.kind().solve(
        &mut domain,
        args.seed,
        Duration::from_secs_f64(args.time_limit),
        ProtampConfig {
            sample_poses: args.unlimited,
            task_strategy: args.task_planner.strategy(),
            max_task_nodes: args.task_nodes,
            max_task_bytes,
            ..ProtampConfig::default()
        },
    );
    let verdict = result
        .solution
        .as_ref()
        .map(|s| validate(&domain, s, 0.0).map_err(|e| e.to_string()));
    if let Some(path) = &args.record {
        palletwin::record::record_tamp(path, &domain, &result).map_err(Failure::Job)?;
    }
    if args.json {
        let actions: Vec<serde_json::Value> = result
            .solution
            .iter()
            .flatten()
            .map(|s| {
                let a = &domain.actions[s.action];
                serde_json::json!({
                    "name": s.name,
                    "kind": match a.kind { ActionKind::Pick => "pick", ActionKind::Place { .. } => "place" },
                    "object": domain.problem.objects[a.object].name,
                    "from_location": a.from,
                    "to_location": a.to,
                    "grasp": a.grasp.face.as_str(),
                    "q_end": a.q_end,
                    "path": s.path,
                })
            })
            .collect();
        let v = serde_json::json!({
            "problem": problem.name,
            "planner": args.planner.as_str(),
            "seed": args.seed,
            "solved": result.solution.is_some(),
            "failure": result.failure,
            "valid": verdict.as_ref().map(|v| v.is_ok()),
            "invalid_reason": verdict.as_ref().and_then(|v| v.as_ref().err()),
            "planning_time_s": result.planning_time_s,
            "configurations": result.configurations,
            "symbolic_states": result.symbolic_states,
            "iterations": result.iterations,
            "task_plans": result.task_plans,
            "task_peak_bytes": result.task_peak_bytes,
            "task_time_s": result.task_times_s.iter().sum::<f64>(),
            "sampled_poses": result.sampled_poses,
            "collision_checks": result.collision_checks,
            "actions": actions,
        });
        let document = format!("{v:#}\n");
        return match (&result.solution, &verdict) {
            (Some(_), Some(Ok(()))) => Ok(document),
            (None, _) => Err(Failure::Report {
                document,
                message: format!(
                    "{}: no solution ({})",
                    problem.name,
                    result.failure.as_deref().unwrap_or("the planner gave up")
                ),
            }),
            (Some(_), _) => Err(Failure::Report {
                document,
                message: format!("{}: the solution is not valid", problem.name),
            }),
        };
    }
    let picks = domain
        .actions
        .iter()
        .filter(|a| a.kind == ActionKind::Pick)
        .count();
    let mut out = format!(
        "{} locations, {} pick and {} place actions\n",
        domain.locations.len(),
        picks,
        domain.actions.len() - picks
    );
    out += &format!(
        "{}: {} in {:.3} s ({} configurations, {} symbolic states, {} task plans, {} sampled poses, {} collision checks)\n",
        problem.name,
        match &result.solution {
            Some(s) => format!("solved, {} actions", s.len()),
            None => format!(
                "not solved ({})",
                result.failure.as_deref().unwrap_or("unknown")
            ),
        },
        result.planning_time_s,
        result.configurations,
        result.symbolic_states,
        result.task_plans,
        result.sampled_poses,
        result.collision_checks,
    );
    for (i, s) in result.solution.iter().flatten().enumerate() {
        out += &format!("  {:>2}. {} ({} waypoints)\n", i + 1, s.name, s.path.len());
    }
    match verdict {
        Some(Ok(())) => out += "validated: every state collision-free at 0.005 rad, goal met\n",
        Some(Err(e)) => return Err(Failure::Job(format!("{out}invalid solution: {e}"))),
        None => {
            return Err(Failure::Job(format!(
                "{out}no solution: {}",
                result.failure.as_deref().unwrap_or("the planner gave up")
            )));
        }
    }
    Ok(out)
}

/// `palletwin study tamp`.
#[derive(Debug, Clone, clap::Args)]
pub struct StudyArgs {
    /// Experiments, comma separated [default: compare,unlimited,grid-prob,grid-task,scaling].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub experiments: Vec<Experiment>,
    /// Planners of the comparison, comma separated [default: all three].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub planners: Vec<Planner>,
    /// Tasks, comma separated [default: transfer1,transfer2,transfer3,extraction,regrasping,culprit].
    #[arg(long, value_delimiter = ',')]
    pub tasks: Vec<String>,
    /// Box counts of the scalability experiment [default: 1,2,3,4,5,6,7,8,10,12].
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<usize>,
    /// Runs per task and planner (compare, unlimited; the thesis: 50).
    #[arg(long, default_value_t = 50)]
    pub runs: usize,
    /// Runs per grid cell and box count (the thesis: 25).
    #[arg(long, default_value_t = 25)]
    pub grid_runs: usize,
    /// Time limit of each run (s; the thesis: 600).
    #[arg(long, default_value_t = 600.0)]
    pub time_limit: f64,
    /// Worker threads [default: every core].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "results/tamp")]
    pub out: PathBuf,
    /// Run nothing: read these runs.csv files (comma separated; e.g. from several machines or
    /// experiments) and write their tables and figures to --out.
    #[arg(long, value_delimiter = ',', value_name = "CSV")]
    pub from: Vec<PathBuf>,
    /// Where the task files are [default: this checkout's scenarios/tamp].
    #[arg(long, value_name = "DIR")]
    pub scenarios: Option<PathBuf>,
    /// Only shard I of N (1 <= I <= N): the runs whose index in the selection's order is I-1
    /// modulo N; merge the shards' runs.csv with --from. Left out inside a Slurm array task,
    /// the task's shard (`SLURM_ARRAY_TASK_ID`, `_MIN`, `_COUNT`).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}

/// Run the experiments, write runs.csv, tables.md and the figures.
pub fn study_cmd(args: &StudyArgs) -> Result<String, Failure> {
    use palletwin::tamp_study as ts;
    if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
        return Err(Failure::Input(format!(
            "--time-limit: {} is not a positive number of seconds",
            args.time_limit
        )));
    }
    if !args.from.is_empty() {
        let provenance = palletwin::provenance::common(&args.from)
            .map_err(|e| Failure::Input(format!("--from: {e}")))?;
        let mut rows = Vec::new();
        let mut seen = std::collections::HashMap::new();
        for f in &args.from {
            for (line, row) in ts::read_rows(f)
                .map_err(|e| Failure::Input(format!("--from: {e}")))?
                .into_iter()
                .enumerate()
            {
                let key = row.key();
                if let Some((g, l)) = seen.insert(key, (f.clone(), line + 2)) {
                    return Err(Failure::Input(format!(
                        "--from: {}: line {}: run {} {} {} seed {} is also in {} line {l}; merge \
                         each shard once",
                        f.display(),
                        line + 2,
                        row.experiment,
                        row.task,
                        row.planner,
                        row.seed,
                        g.display()
                    )));
                }
                rows.push(row);
            }
        }
        std::fs::create_dir_all(&args.out)
            .map_err(|e| Failure::Input(format!("--out {}: {e}", args.out.display())))?;
        if let Some(mut p) = provenance {
            p.shard = None;
            p.write(&args.out)
                .map_err(|e| Failure::Input(format!("--out: {e}")))?;
        }
        let preamble = format!(
            "# palletwin study tamp\n\n{} runs read from {}. Means are over all runs (an unsolved run counts at its time); success = solved and validated.",
            rows.len(),
            args.from
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let written = ts::write_outputs(&args.out, &rows, &preamble).map_err(Failure::Job)?;
        let mut out = String::new();
        for p in written {
            out += &format!("wrote {}\n", p.display());
        }
        return Ok(out + &ts::tables(&ts::cells(&rows)));
    }
    if args.runs == 0 || args.grid_runs == 0 {
        return Err(Failure::Input("--runs, --grid-runs: at least 1".into()));
    }
    let root = args
        .scenarios
        .clone()
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/tamp"));
    let tasks: Vec<String> = if args.tasks.is_empty() {
        ts::TASKS.iter().map(|s| s.to_string()).collect()
    } else {
        args.tasks.clone()
    };
    for t in &tasks {
        if !ts::TASKS.contains(&t.as_str()) {
            return Err(Failure::Input(format!(
                "--tasks: `{t}` is not a task; use {}",
                ts::TASKS.join(", ")
            )));
        }
    }
    let objects = if args.objects.is_empty() {
        ts::SCALING.to_vec()
    } else {
        args.objects.clone()
    };
    for &n in &objects {
        if !ts::SCALING.contains(&n) {
            return Err(Failure::Input(format!(
                "--objects: no scaled Transfer 2 with {n} boxes; use {:?} (scripts/tamp_scenarios.py writes more)",
                ts::SCALING
            )));
        }
    }
    let plan = ts::Plan {
        experiments: if args.experiments.is_empty() {
            vec![
                Experiment::Compare,
                Experiment::Unlimited,
                Experiment::GridProb,
                Experiment::GridTask,
                Experiment::Scaling,
            ]
        } else {
            args.experiments.clone()
        },
        planners: if args.planners.is_empty() {
            PlannerKind::ALL.to_vec()
        } else {
            args.planners.iter().map(|p| p.kind()).collect()
        },
        tasks,
        objects,
        runs: args.runs,
        grid_runs: args.grid_runs,
    };
    let shard = palletwin::shard::Shard::of_study(args.shard.as_deref()).map_err(Failure::Input)?;
    let specs: Vec<ts::RunSpec> = ts::specs(&plan, &root)
        .into_iter()
        .enumerate()
        .filter(|(i, _)| shard.is_none_or(|s| s.contains(*i)))
        .map(|(_, s)| s)
        .collect();
    if specs.is_empty() {
        return Err(Failure::Input(
            "the selection holds no run (the grids need transfer2 or culprit in --tasks)".into(),
        ));
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(Failure::Input("--threads: at least 1".into()));
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::Input(format!("--out {}: {e}", args.out.display())))?;
    // Which rows a merge may mix with these: the time limit changes them (a run cut at it).
    let provenance = palletwin::provenance::Provenance::new(
        "tamp",
        std::collections::BTreeMap::from([(
            "time_limit_s".to_string(),
            args.time_limit.to_string(),
        )]),
        shard.map(|s| s.to_string()),
    );
    // Finished runs go to a journal at once; a rerun with the same --out takes them from it
    // (a killed Slurm task, resubmitted) instead of planning them again.
    let journal_path = args.out.join("runs.partial.jsonl");
    let mut resumed: std::collections::HashMap<ts::RowKey, ts::TampRow> = Default::default();
    if journal_path.exists() {
        if let Some(old) =
            palletwin::provenance::Provenance::read(&args.out).map_err(Failure::Input)?
            && let Some(why) = old.difference(&provenance)
        {
            return Err(Failure::Input(format!(
                "--out {}: its journal's runs were planned differently ({why}); fix: give \
                 another --out, or delete {}",
                args.out.display(),
                journal_path.display()
            )));
        }
        let text = std::fs::read_to_string(&journal_path)
            .map_err(|e| Failure::Input(format!("--out {}: {e}", journal_path.display())))?;
        // A line cut short by a kill is the run that was being written: plan it again.
        for row in text
            .lines()
            .filter_map(|l| serde_json::from_str::<ts::TampRow>(l).ok())
        {
            resumed.insert(row.key(), row);
        }
        let known = specs
            .iter()
            .filter(|s| resumed.contains_key(&s.key()))
            .count();
        eprintln!(
            "study tamp: resuming from {}: {known} of {} runs already done",
            journal_path.display(),
            specs.len()
        );
    }
    provenance
        .write(&args.out)
        .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    let journal = std::sync::Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&journal_path)
            .map_err(|e| Failure::Input(format!("--out {}: {e}", journal_path.display())))?,
    );
    let limit = Duration::from_secs_f64(args.time_limit);
    let bar = indicatif::ProgressBar::new(specs.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} tamp {bar:30} {pos}/{len} runs, ETA {eta} [{elapsed_precise}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(Duration::from_millis(500));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure::Job(format!("cannot start {threads} threads: {e}")))?;
    let t0 = std::time::Instant::now();
    let rows: Result<Vec<ts::TampRow>, String> = pool.install(|| {
        use rayon::prelude::*;
        specs
            .par_iter()
            .map(|s| {
                let row = match resumed.get(&s.key()) {
                    Some(r) => Ok(r.clone()),
                    None => {
                        let row = ts::run_caught(s, limit);
                        if let Ok(r) = &row
                            && let Ok(line) = serde_json::to_string(r)
                        {
                            use std::io::Write;
                            let mut f = journal.lock().unwrap_or_else(|e| e.into_inner());
                            // A journal that cannot be written costs only the resume.
                            let _ = writeln!(f, "{line}").and_then(|()| f.flush());
                        }
                        row
                    }
                };
                bar.inc(1);
                super::report_progress(&bar, "study tamp", 0, t0);
                row
            })
            .collect()
    });
    bar.finish_and_clear();
    let rows = rows.map_err(Failure::Job)?;
    let wall = t0.elapsed().as_secs_f64();
    let preamble = format!(
        "# palletwin study tamp\n\n`palletwin study tamp --experiments {} --runs {} --grid-runs {} --time-limit {}`: {} runs on {threads} threads in {wall:.0} s. Means are over all runs (an unsolved run counts at its time); success = solved and validated.",
        plan.experiments
            .iter()
            .map(|e| e.as_str())
            .collect::<Vec<_>>()
            .join(","),
        args.runs,
        args.grid_runs,
        args.time_limit,
        rows.len(),
    );
    let written = ts::write_outputs(&args.out, &rows, &preamble).map_err(Failure::Job)?;
    // runs.csv holds every run now: the journal has done its job.
    drop(journal);
    std::fs::remove_file(&journal_path)
        .map_err(|e| Failure::Input(format!("--out {}: {e}", journal_path.display())))?;
    let mut out = format!("{} runs in {wall:.1} s on {threads} threads\n", rows.len());
    for p in written {
        out += &format!("wrote {}\n", p.display());
    }
    out += &ts::tables(&ts::cells(&rows));
    Ok(out)
}
