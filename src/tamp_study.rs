//! The chapter 2 experiments (`palletwin study tamp`): the three planners on the six tasks in
//! the finite symbolic space (Figs. 2.10-2.11), PROTAMP-RRT in the unlimited space (Figs.
//! 2.12-2.13), the hyperparameter grids of §2.3.3 (Figs. 2.7-2.9) and the scalability of
//! Transfer 2 (Figs. 2.14-2.15). Every run is seeded by its index (1..=runs), so results do not
//! depend on the thread count; every solution is replayed by the validator.

use std::path::{Path, PathBuf};
use std::time::Duration;

use plan::tamp::{
    Domain, DomainOptions, PlannerKind, ProbParams, ProtampConfig, Strategy, validate,
};
use serde::{Deserialize, Serialize};
use world::tamp::TampProblem;

mod plots;

/// The six tasks of thesis §2.3.2, in its order.
pub const TASKS: [&str; 6] = [
    "transfer1",
    "transfer2",
    "transfer3",
    "extraction",
    "regrasping",
    "culprit",
];

/// Box counts of the scalability experiment (Fig. 2.14: 1-8; 10 and 12 beyond it).
pub const SCALING: [usize; 10] = [1, 2, 3, 4, 5, 6, 7, 8, 10, 12];

/// The experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// Figs. 2.10-2.11: every planner on every task, finite symbolic space.
    Compare,
    /// Figs. 2.12-2.13: PROTAMP-RRT on every task, unlimited symbolic space.
    Unlimited,
    /// Figs. 2.7-2.8: D x P_0^e x P_min on Transfer 2 and Culprit (unlimited space).
    GridProb,
    /// Fig. 2.9: P_mult x P_low on Transfer 2 and Culprit (unlimited space).
    GridTask,
    /// Figs. 2.14-2.15: Transfer 2 with 1-12 boxes, both task planners (unlimited space).
    Scaling,
    /// Beyond the thesis: `compare` without the straight approach to each sub-goal that all
    /// three planners share (the RRTs aim at the grasp or placement itself).
    Ablation,
}

impl Experiment {
    /// Its CLI name.
    pub fn as_str(self) -> &'static str {
        match self {
            Experiment::Compare => "compare",
            Experiment::Unlimited => "unlimited",
            Experiment::GridProb => "grid-prob",
            Experiment::GridTask => "grid-task",
            Experiment::Scaling => "scaling",
            Experiment::Ablation => "ablation",
        }
    }

    /// Length of the straight approach to each sub-goal in the experiment's domain (m).
    pub fn approach(self) -> f64 {
        match self {
            Experiment::Ablation => 0.0,
            _ => plan::tamp::APPROACH,
        }
    }
}

/// One run to do.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The experiment.
    pub experiment: Experiment,
    /// Task name (file stem).
    pub task: String,
    /// Its problem file.
    pub file: PathBuf,
    /// The planner.
    pub planner: PlannerKind,
    /// Seed (the run's index).
    pub seed: u64,
    /// Unlimited symbolic space.
    pub unlimited: bool,
    /// PROTAMP-RRT's settings (seed and time limit replaced per run).
    pub protamp: ProtampConfig,
    /// The settings that differ from the defaults, for the tables ("" when none).
    pub params: String,
    /// Boxes (scaling) or 0.
    pub objects: usize,
}

/// What tells runs apart: experiment, task, planner, task planner, settings, boxes, seed.
pub type RowKey = (String, String, String, String, String, usize, u64);

impl RunSpec {
    /// PROTAMP-RRT's task planner (`hybrid`, `best-first`), or `-` for the other planners.
    pub fn task_planner(&self) -> &'static str {
        if self.planner == PlannerKind::Protamp {
            match self.protamp.task_strategy {
                Strategy::Hybrid => "hybrid",
                Strategy::BestFirst => "best-first",
            }
        } else {
            "-"
        }
    }

    /// The key of the row this run gives.
    pub fn key(&self) -> RowKey {
        (
            self.experiment.as_str().to_string(),
            self.task.clone(),
            self.planner.as_str().to_string(),
            self.task_planner().to_string(),
            self.params.clone(),
            self.objects,
            self.seed,
        )
    }
}

impl TampRow {
    /// Its run's key ([`RunSpec::key`]).
    pub fn key(&self) -> RowKey {
        (
            self.experiment.clone(),
            self.task.clone(),
            self.planner.clone(),
            self.task_planner.clone(),
            self.params.clone(),
            self.objects,
            self.seed,
        )
    }
}

/// What a run came to: a row of runs.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TampRow {
    /// Experiment name.
    pub experiment: String,
    /// Task.
    pub task: String,
    /// Planner.
    pub planner: String,
    /// PROTAMP-RRT's task planner (hybrid, best-first) or "-".
    pub task_planner: String,
    /// Non-default settings.
    pub params: String,
    /// Boxes (scaling) or 0.
    pub objects: usize,
    /// Seed.
    pub seed: u64,
    /// The time limit (s).
    pub time_limit_s: f64,
    /// Solved and validated.
    pub solved: bool,
    /// Why not, if not.
    pub failure: String,
    /// Wall time (s).
    pub planning_time_s: f64,
    /// Robot configurations in the tree.
    pub configurations: usize,
    /// Symbolic states in the tree.
    pub symbolic_states: usize,
    /// Significant poses sampled.
    pub sampled_poses: usize,
    /// Task planner calls.
    pub task_plans: usize,
    /// Mean wall time of the first 10 task planner calls (s; 0 without calls).
    pub task_time_first10_s: f64,
    /// Wall time of each of the first 10 task planner calls, in order (s; Fig. 2.15). Empty in
    /// runs.csv files written before the column existed.
    #[serde(default, with = "call_times")]
    pub task_call_times_s: Vec<f64>,
    /// Bytes the largest task planner call held.
    pub task_peak_bytes: usize,
    /// Collision checks.
    pub collision_checks: usize,
    /// Actions of the solution (0 if none).
    pub actions: usize,
}

/// A list of seconds as one CSV field, `;`-separated (a CSV row holds no sequence).
mod call_times {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(times: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let text: Vec<String> = times.iter().map(|t| t.to_string()).collect();
        s.serialize_str(&text.join(";"))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let text = String::deserialize(d)?;
        text.split(';')
            .filter(|t| !t.is_empty())
            .map(|t| {
                t.parse::<f64>().map_err(|e| {
                    serde::de::Error::custom(format!(
                        "task_call_times_s: {t:?} is not a number of seconds ({e}); \
                         write them separated by ';'"
                    ))
                })
            })
            .collect()
    }
}

/// The task files under `root` (the repository's scenarios/tamp).
pub fn task_file(root: &Path, task: &str) -> PathBuf {
    root.join(format!("{task}.toml"))
}

/// The scaled Transfer 2 with `n` boxes.
pub fn scaling_file(root: &Path, n: usize) -> PathBuf {
    root.join("scaling").join(format!("transfer2_n{n}.toml"))
}

/// The model constants of the first grid: all denominators D, N_0^c = D - 1.
pub fn grid_prob_params(d: u32, p0e: f64, pmin: f64) -> ProbParams {
    ProbParams {
        n0e: (p0e * d as f64).round() as u32,
        d0e: d,
        n0c: d - 1,
        d0c: d,
        nmin: (pmin * d as f64).round() as u32,
        dmin: d,
    }
}

/// What the best-first task planner may hold in the scaling experiment (bytes, the search's
/// own estimate, allocator overhead left out): 4 GB, so that two runs at once stay well inside
/// the 24 GB development VM.
pub const SCALING_TASK_BYTES: usize = 4_000_000_000;

/// The grid values of §2.3.3.
pub const GRID_D: [u32; 5] = [10, 20, 30, 50, 100];
/// See [`GRID_D`].
pub const GRID_P0E: [f64; 3] = [0.6, 0.8, 0.9];
/// See [`GRID_D`].
pub const GRID_PMIN: [f64; 3] = [0.4, 0.5, 0.6];
/// See [`GRID_D`].
pub const GRID_PMULT: [f64; 3] = [0.1, 0.2, 0.3];
/// See [`GRID_D`].
pub const GRID_PLOW: [f64; 3] = [0.6, 0.7, 0.8];

/// What to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Experiments.
    pub experiments: Vec<Experiment>,
    /// Planners (compare).
    pub planners: Vec<PlannerKind>,
    /// Tasks (compare, unlimited; grids use Transfer 2 and Culprit of these).
    pub tasks: Vec<String>,
    /// Box counts (scaling).
    pub objects: Vec<usize>,
    /// Runs per cell.
    pub runs: usize,
    /// Runs per cell of the grids and the scaling (the thesis: 25).
    pub grid_runs: usize,
}

/// Every run of `plan`, in a fixed order.
pub fn specs(plan: &Plan, root: &Path) -> Vec<RunSpec> {
    let base = ProtampConfig::default();
    let mut out = Vec::new();
    let mut push = |experiment,
                    task: &str,
                    file: PathBuf,
                    planner,
                    unlimited,
                    protamp,
                    params: String,
                    objects,
                    runs| {
        for seed in 1..=runs as u64 {
            out.push(RunSpec {
                experiment,
                task: task.to_string(),
                file: file.clone(),
                planner,
                seed,
                unlimited,
                protamp,
                params: params.clone(),
                objects,
            });
        }
    };
    let grid_tasks: Vec<&String> = plan
        .tasks
        .iter()
        .filter(|t| *t == "transfer2" || *t == "culprit")
        .collect();
    for &e in &plan.experiments {
        match e {
            Experiment::Compare | Experiment::Ablation => {
                for t in &plan.tasks {
                    for &p in &plan.planners {
                        push(
                            e,
                            t,
                            task_file(root, t),
                            p,
                            false,
                            base,
                            if e == Experiment::Ablation {
                                "approach=0".to_string()
                            } else {
                                String::new()
                            },
                            0,
                            plan.runs,
                        );
                    }
                }
            }
            Experiment::Unlimited => {
                for t in &plan.tasks {
                    let cfg = ProtampConfig {
                        sample_poses: true,
                        ..base
                    };
                    push(
                        e,
                        t,
                        task_file(root, t),
                        PlannerKind::Protamp,
                        true,
                        cfg,
                        String::new(),
                        0,
                        plan.runs,
                    );
                }
            }
            Experiment::GridProb => {
                for t in &grid_tasks {
                    for d in GRID_D {
                        for p0e in GRID_P0E {
                            for pmin in GRID_PMIN {
                                let cfg = ProtampConfig {
                                    sample_poses: true,
                                    prob: grid_prob_params(d, p0e, pmin),
                                    ..base
                                };
                                let label = format!("D={d} P0e={p0e} Pmin={pmin}");
                                push(
                                    e,
                                    t,
                                    task_file(root, t),
                                    PlannerKind::Protamp,
                                    true,
                                    cfg,
                                    label,
                                    0,
                                    plan.grid_runs,
                                );
                            }
                        }
                    }
                }
            }
            Experiment::GridTask => {
                for t in &grid_tasks {
                    for p_mult in GRID_PMULT {
                        for p_low in GRID_PLOW {
                            // Eq. 2.9 with P_0^e = 0.9.
                            let cfg = ProtampConfig {
                                sample_poses: true,
                                p_h: 1.005 * 0.9f64.powi(2),
                                p_mult,
                                p_low,
                                ..base
                            };
                            let label = format!("Pmult={p_mult} Plow={p_low}");
                            push(
                                e,
                                t,
                                task_file(root, t),
                                PlannerKind::Protamp,
                                true,
                                cfg,
                                label,
                                0,
                                plan.grid_runs,
                            );
                        }
                    }
                }
            }
            Experiment::Scaling => {
                for &n in &plan.objects {
                    for (strategy, nodes, bytes) in [
                        (Strategy::Hybrid, base.max_task_nodes, None),
                        // The thesis' search bounded by memory only, as the thesis' was by its
                        // 32 GB: SCALING_TASK_BYTES per run, two runs at once on the 24 GB VM.
                        (Strategy::BestFirst, usize::MAX, Some(SCALING_TASK_BYTES)),
                    ] {
                        let cfg = ProtampConfig {
                            sample_poses: true,
                            task_strategy: strategy,
                            max_task_nodes: nodes,
                            max_task_bytes: bytes,
                            ..base
                        };
                        push(
                            e,
                            "transfer2",
                            scaling_file(root, n),
                            PlannerKind::Protamp,
                            true,
                            cfg,
                            String::new(),
                            n,
                            plan.grid_runs,
                        );
                    }
                }
            }
        }
    }
    out
}

/// Run one spec within `time_limit`.
pub fn run(spec: &RunSpec, time_limit: Duration) -> Result<TampRow, String> {
    let problem = TampProblem::load(&spec.file).map_err(|e| e.to_string())?;
    let opts = DomainOptions {
        approach: spec.experiment.approach(),
        ..DomainOptions::default()
    };
    let mut domain = Domain::new(&problem, opts, !spec.unlimited)
        .map_err(|e| format!("{}: {e}", spec.file.display()))?;
    let r = spec
        .planner
        .solve(&mut domain, spec.seed, time_limit, spec.protamp);
    let verdict = r
        .solution
        .as_ref()
        .map(|s| validate(&domain, s, 0.0).map_err(|e| e.to_string()));
    let (solved, failure) = match (&verdict, &r.failure) {
        (Some(Ok(())), _) => (true, String::new()),
        (Some(Err(e)), _) => (false, format!("invalid solution: {e}")),
        (None, f) => (false, f.clone().unwrap_or_default()),
    };
    let first10 = &r.task_times_s[..r.task_times_s.len().min(10)];
    Ok(TampRow {
        experiment: spec.experiment.as_str().to_string(),
        task: spec.task.clone(),
        planner: spec.planner.as_str().to_string(),
        task_planner: spec.task_planner().to_string(),
        params: spec.params.clone(),
        objects: spec.objects,
        seed: spec.seed,
        time_limit_s: time_limit.as_secs_f64(),
        solved,
        failure,
        planning_time_s: r.planning_time_s,
        configurations: r.configurations,
        symbolic_states: r.symbolic_states,
        sampled_poses: r.sampled_poses,
        task_plans: r.task_plans,
        task_time_first10_s: if first10.is_empty() {
            0.0
        } else {
            first10.iter().sum::<f64>() / first10.len() as f64
        },
        task_call_times_s: first10.to_vec(),
        task_peak_bytes: r.task_peak_bytes,
        collision_checks: r.collision_checks,
        actions: r.solution.map_or(0, |s| s.len()),
    })
}

/// [`run`], a panic in it caught and written down as the run's failure (the other runs'
/// results are kept); an error (a problem file that does not load) stays an error.
pub fn run_caught(spec: &RunSpec, time_limit: Duration) -> Result<TampRow, String> {
    match std::panic::catch_unwind(|| run(spec, time_limit)) {
        Ok(row) => row,
        Err(e) => {
            let why = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Ok(TampRow {
                experiment: spec.experiment.as_str().to_string(),
                task: spec.task.clone(),
                planner: spec.planner.as_str().to_string(),
                task_planner: "-".to_string(),
                params: spec.params.clone(),
                objects: spec.objects,
                seed: spec.seed,
                time_limit_s: time_limit.as_secs_f64(),
                solved: false,
                failure: format!("panicked: {}", why.lines().next().unwrap_or("")),
                planning_time_s: 0.0,
                configurations: 0,
                symbolic_states: 0,
                sampled_poses: 0,
                task_plans: 0,
                task_time_first10_s: 0.0,
                task_call_times_s: Vec::new(),
                task_peak_bytes: 0,
                collision_checks: 0,
                actions: 0,
            })
        }
    }
}

/// One cell of the tables: the runs of one (experiment, task, planner, task planner, params,
/// objects).
#[derive(Debug, Clone)]
pub struct Cell {
    /// Experiment.
    pub experiment: String,
    /// Task.
    pub task: String,
    /// Planner.
    pub planner: String,
    /// Task planner.
    pub task_planner: String,
    /// Settings.
    pub params: String,
    /// Boxes.
    pub objects: usize,
    /// Its rows.
    pub rows: Vec<TampRow>,
}

impl Cell {
    /// Solved fraction.
    pub fn success(&self) -> f64 {
        self.rows.iter().filter(|r| r.solved).count() as f64 / self.rows.len().max(1) as f64
    }

    /// Mean of `f` over all runs (the thesis' averages include unsolved runs at the limit).
    pub fn mean(&self, f: impl Fn(&TampRow) -> f64) -> f64 {
        self.rows.iter().map(f).sum::<f64>() / self.rows.len().max(1) as f64
    }

    /// Mean wall time of the i-th task planner call over the runs that made it (s), for the
    /// calls the rows recorded (`task_call_times_s`; empty for rows written without it).
    pub fn mean_call_times(&self) -> Vec<f64> {
        let n = self
            .rows
            .iter()
            .map(|r| r.task_call_times_s.len())
            .max()
            .unwrap_or(0);
        (0..n)
            .map(|i| {
                let t: Vec<f64> = self
                    .rows
                    .iter()
                    .filter_map(|r| r.task_call_times_s.get(i).copied())
                    .collect();
                t.iter().sum::<f64>() / t.len() as f64
            })
            .collect()
    }

    /// Median planning time of the solved runs.
    pub fn median_solved_time(&self) -> Option<f64> {
        let mut t: Vec<f64> = self
            .rows
            .iter()
            .filter(|r| r.solved)
            .map(|r| r.planning_time_s)
            .collect();
        if t.is_empty() {
            return None;
        }
        t.sort_by(f64::total_cmp);
        Some(t[t.len() / 2])
    }

    /// Planning times of the solved runs (for success-rate curves).
    pub fn solved_times(&self) -> Vec<f64> {
        self.rows
            .iter()
            .filter(|r| r.solved)
            .map(|r| r.planning_time_s)
            .collect()
    }
}

/// Group rows into cells, in the order of their first row.
pub fn cells(rows: &[TampRow]) -> Vec<Cell> {
    let mut out: Vec<Cell> = Vec::new();
    for r in rows {
        let key = |c: &Cell| {
            c.experiment == r.experiment
                && c.task == r.task
                && c.planner == r.planner
                && c.task_planner == r.task_planner
                && c.params == r.params
                && c.objects == r.objects
        };
        match out.iter_mut().find(|c| key(c)) {
            Some(c) => c.rows.push(r.clone()),
            None => out.push(Cell {
                experiment: r.experiment.clone(),
                task: r.task.clone(),
                planner: r.planner.clone(),
                task_planner: r.task_planner.clone(),
                params: r.params.clone(),
                objects: r.objects,
                rows: vec![r.clone()],
            }),
        }
    }
    out
}

/// The Markdown tables: one per experiment.
pub fn tables(cells: &[Cell]) -> String {
    let mut s = String::new();
    let mut experiments: Vec<&str> = cells.iter().map(|c| c.experiment.as_str()).collect();
    experiments.dedup();
    for e in experiments {
        s += &format!(
            "## {e}\n\n| task | planner | task planner | settings | boxes | runs | success | 95 % interval (Wilson) | mean time (s) | median time, solved (s) | mean configurations | mean symbolic states | mean sampled poses | mean task plans | first 10 task plans, mean (ms) | task planner peak (MB) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
        );
        for c in cells.iter().filter(|c| c.experiment == e) {
            let peak = c.rows.iter().map(|r| r.task_peak_bytes).max().unwrap_or(0);
            let solved = c.rows.iter().filter(|r| r.solved).count();
            let wilson = wilson_interval(solved, c.rows.len());
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {:.0} % | {:.0}-{:.0} % | {:.2} | {} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
                c.task,
                c.planner,
                c.task_planner,
                if c.params.is_empty() { "-" } else { &c.params },
                if c.objects == 0 {
                    "-".to_string()
                } else {
                    c.objects.to_string()
                },
                c.rows.len(),
                100.0 * c.success(),
                100.0 * wilson.0,
                100.0 * wilson.1,
                c.mean(|r| r.planning_time_s),
                c.median_solved_time()
                    .map_or("-".to_string(), |t| format!("{t:.2}")),
                c.mean(|r| r.configurations as f64),
                c.mean(|r| r.symbolic_states as f64),
                c.mean(|r| r.sampled_poses as f64),
                c.mean(|r| r.task_plans as f64),
                1e3 * c.mean(|r| r.task_time_first10_s),
                peak as f64 / 1e6,
            );
        }
        s += "\n";
        if e != Experiment::Scaling.as_str() {
            continue;
        }
        let timed: Vec<(&Cell, Vec<f64>)> = cells
            .iter()
            .filter(|c| c.experiment == e)
            .map(|c| (c, c.mean_call_times()))
            .filter(|(_, t)| !t.is_empty())
            .collect();
        if !timed.is_empty() {
            let n = timed.iter().map(|(_, t)| t.len()).max().unwrap_or(0);
            s += "Mean time of the i-th task planner call (ms; Fig. 2.15), over the runs that made it:\n\n| task planner | boxes |";
            for i in 1..=n {
                s += &format!(" {i} |");
            }
            s += "\n|---|---|";
            s += &"---|".repeat(n);
            s += "\n";
            for (c, t) in timed {
                s += &format!("| {} | {} |", c.task_planner, c.objects);
                for i in 0..n {
                    s += &t
                        .get(i)
                        .map_or(" - |".to_string(), |t| format!(" {:.3} |", 1e3 * t));
                }
                s += "\n";
            }
            s += "\n";
        }
    }
    s
}

/// The Wilson score interval at 95 % (z = 1.96) for `k` successes in `n` trials, as fractions;
/// (0, 1) for no trials.
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.96f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Write runs.csv, tables.md and the figures of the experiments present to `dir`; returns the
/// paths written.
pub fn write_outputs(dir: &Path, rows: &[TampRow], preamble: &str) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    let csv_path = dir.join("runs.csv");
    let mut w =
        csv::Writer::from_path(&csv_path).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    for r in rows {
        w.serialize(r)
            .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    }
    w.flush()
        .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    written.push(csv_path);
    let cells = cells(rows);
    let md = dir.join("tables.md");
    std::fs::write(&md, format!("{preamble}\n\n{}", tables(&cells)))
        .map_err(|e| format!("{}: {e}", md.display()))?;
    written.push(md);
    written.extend(plots::figures(dir, &cells)?);
    Ok(written)
}

/// Read a runs.csv back.
pub fn read_rows(path: &Path) -> Result<Vec<TampRow>, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.map_err(|e| format!("{} row {}: {e}", path.display(), i + 2)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(task: &str, planner: &str, solved: bool, t: f64) -> TampRow {
        TampRow {
            experiment: "compare".into(),
            task: task.into(),
            planner: planner.into(),
            task_planner: "-".into(),
            params: String::new(),
            objects: 0,
            seed: 1,
            time_limit_s: 10.0,
            solved,
            failure: String::new(),
            planning_time_s: t,
            configurations: 10,
            symbolic_states: 3,
            sampled_poses: 0,
            task_plans: 0,
            task_time_first10_s: 0.0,
            task_call_times_s: Vec::new(),
            task_peak_bytes: 0,
            collision_checks: 100,
            actions: 2,
        }
    }

    #[test]
    fn cells_group_runs_and_averages_count_unsolved_runs_at_their_time() {
        let rows = vec![
            row("transfer1", "planet", true, 1.0),
            row("transfer1", "tm-rrt", true, 2.0),
            row("transfer1", "planet", false, 10.0),
            row("transfer1", "planet", true, 3.0),
        ];
        let c = cells(&rows);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].rows.len(), 3);
        assert!((c[0].success() - 2.0 / 3.0).abs() < 1e-12);
        assert!((c[0].mean(|r| r.planning_time_s) - 14.0 / 3.0).abs() < 1e-12);
        assert_eq!(c[0].median_solved_time(), Some(3.0));
        let t = tables(&c);
        assert!(
            t.contains("| transfer1 | planet | - | - | - | 3 | 67 % |"),
            "{t}"
        );
    }

    #[test]
    fn the_grids_and_the_scaling_are_laid_out_as_in_the_thesis() {
        let plan = Plan {
            experiments: vec![
                Experiment::GridProb,
                Experiment::GridTask,
                Experiment::Scaling,
            ],
            planners: PlannerKind::ALL.to_vec(),
            tasks: TASKS.iter().map(|s| s.to_string()).collect(),
            objects: SCALING.to_vec(),
            runs: 2,
            grid_runs: 3,
        };
        let s = specs(&plan, Path::new("scenarios/tamp"));
        // 45 + 9 settings on two tasks, 10 box counts x 2 task planners; 3 runs each.
        assert_eq!(s.len(), (2 * 45 + 2 * 9 + 20) * 3);
        let p = grid_prob_params(20, 0.6, 0.5);
        assert_eq!(
            (p.n0e, p.d0e, p.n0c, p.d0c, p.nmin, p.dmin),
            (12, 20, 19, 20, 10, 20)
        );
        assert!(s.iter().all(|r| r.unlimited && r.protamp.sample_poses));
        let seeds: Vec<u64> = s.iter().take(3).map(|r| r.seed).collect();
        assert_eq!(seeds, vec![1, 2, 3]);
        assert!(
            s.iter()
                .any(|r| r.file.ends_with("scaling/transfer2_n12.toml"))
        );
    }

    #[test]
    fn the_ablation_is_the_comparison_without_the_approach() {
        let plan = |e| Plan {
            experiments: vec![e],
            planners: PlannerKind::ALL.to_vec(),
            tasks: TASKS.iter().map(|s| s.to_string()).collect(),
            objects: vec![],
            runs: 2,
            grid_runs: 1,
        };
        let root = Path::new("scenarios/tamp");
        let (compare, ablation) = (
            specs(&plan(Experiment::Compare), root),
            specs(&plan(Experiment::Ablation), root),
        );
        assert_eq!(compare.len(), ablation.len());
        for (c, a) in compare.iter().zip(&ablation) {
            assert_eq!((&c.task, c.planner, c.seed), (&a.task, a.planner, a.seed));
            assert!(!a.unlimited && c.params.is_empty() && a.params == "approach=0");
        }
        assert_eq!(Experiment::Ablation.approach(), 0.0);
        assert_eq!(Experiment::Compare.approach(), plan::tamp::APPROACH);
    }

    #[test]
    fn wilson_intervals_match_the_published_values() {
        // Newcombe (1998), Table I: 0/10 -> 0-0.2775, 10/10 -> 0.7225-1, 5/10 -> 0.2366-0.7634.
        let close = |(a, b): (f64, f64), (c, d): (f64, f64)| {
            assert!((a - c).abs() < 1e-4 && (b - d).abs() < 1e-4, "{a} {b}")
        };
        close(wilson_interval(0, 10), (0.0, 0.2775));
        close(wilson_interval(10, 10), (0.7225, 1.0));
        close(wilson_interval(5, 10), (0.2366, 0.7634));
        assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
    }

    #[test]
    fn call_times_round_trip_and_older_files_read_without_them() {
        let mut a = row("transfer2", "protamp", true, 1.0);
        a.experiment = "scaling".into();
        a.objects = 5;
        a.task_call_times_s = vec![0.25, 0.125];
        let mut b = a.clone();
        b.task_call_times_s = vec![0.75];
        let dir = std::env::temp_dir().join(format!("tamp-calls-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("runs.csv");
        let mut w = csv::Writer::from_path(&path).unwrap();
        w.serialize(&a).unwrap();
        w.serialize(&b).unwrap();
        w.flush().unwrap();
        drop(w);
        let back = read_rows(&path).unwrap();
        assert_eq!(back, vec![a, b]);
        // Call 1 averages both runs, call 2 the one run that made it.
        assert_eq!(cells(&back)[0].mean_call_times(), vec![0.5, 0.125]);
        let t = tables(&cells(&back));
        assert!(t.contains("| - | 5 | 500.000 | 125.000 |"), "{t}");
        // A runs.csv from before the column: every other field, and no call times.
        let text = std::fs::read_to_string(&path).unwrap();
        let old: String = text
            .lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(16);
                f.join(",") + "\n"
            })
            .collect();
        assert!(text.lines().next().unwrap().split(',').nth(16) == Some("task_call_times_s"));
        std::fs::write(&path, old).unwrap();
        let back = read_rows(&path).unwrap();
        assert!(back.iter().all(|r| r.task_call_times_s.is_empty()));
        assert_eq!(back[0].task_time_first10_s, 0.0);
        assert!(cells(&back)[0].mean_call_times().is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
