//! `palletwin tamp solve`: one TAMP problem (thesis ch. 2) with PROTAMP-RRT, TM-RRT or Planet, the solution
//! replayed by the validator.

use std::path::PathBuf;
use std::time::Duration;

use plan::tamp::{
    ActionKind, Domain, DomainOptions, PlannerKind, ProtampConfig, Strategy, validate,
};
use world::tamp::TampProblem;

use crate::Failure;

/// The TAMP planners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Planner {
    /// PROTAMP-RRT (thesis §2.2).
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
    /// Search nodes each task planner call may hold (its memory bound; about 330 bytes each
    /// at 8 boxes).
    #[arg(long, default_value_t = ProtampConfig::default().max_task_nodes)]
    pub task_nodes: usize,
    /// Write a Rerun recording (.rrd) of the tree and the solution.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Print JSON: solved, planning_time_s, configurations, symbolic_states, actions (with
    /// their joint paths, rad), and the validator's verdict.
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
    let problem = TampProblem::load(&args.scenario).map_err(|e| Failure::Input(e.to_string()))?;
    let mut domain = Domain::new(&problem, DomainOptions::default(), !args.unlimited)
        .map_err(|e| Failure::Job(e.to_string()))?;
    if args.task_nodes == 0 {
        return Err(Failure::Input(
            "--task-nodes: at least 1 (the search's root)".into(),
        ));
    }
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
        return Ok(format!("{v:#}\n"));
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
        None => {}
    }
    Ok(out)
}
