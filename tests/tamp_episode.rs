//! TAMP executed in physics (issue 19, item 5): a PROTAMP-RRT solution followed on the twin
//! with suction, judged on the twin's final state, not on the plan.

use std::path::PathBuf;
use std::time::Duration;

use palletwin::episode::{self, Cell, EpisodeReport, Outcome};
use plan::tamp::{Domain, DomainOptions, PlannerKind, ProtampConfig};
use sim::Twin;
use world::tamp::TampProblem;

fn problem(task: &str) -> TampProblem {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/tamp/{task}.toml"));
    TampProblem::load(&path).unwrap()
}

/// Solve `task` with PROTAMP-RRT (finite symbolic space, seed 1) and execute the plan.
fn execute(task: &str) -> (EpisodeReport, Vec<episode::GoalCheck>) {
    let problem = problem(task);
    let mut domain = Domain::new(&problem, DomainOptions::default(), true).unwrap();
    let result = PlannerKind::Protamp.solve(
        &mut domain,
        1,
        Duration::from_secs(60),
        ProtampConfig::default(),
    );
    let solution = result.solution.expect("PROTAMP-RRT solves the task");
    let scenario = problem.scenario(1);
    let cell = Cell::new(&scenario).unwrap();
    let mut controller = episode::tamp_controller(&domain, &solution, &cell).unwrap();
    let mut twin = Twin::build(&scenario).unwrap();
    let max_time = 30.0 + 20.0 * solution.len() as f64;
    let report = episode::run(&mut twin, &cell, &mut controller, "", max_time, None).unwrap();
    let goals = episode::check_goals(&twin, &problem, true);
    (report, goals)
}

fn assert_reached(task: &str) {
    let (report, goals) = execute(task);
    assert_eq!(
        report.outcome,
        Outcome::Completed,
        "{task}: {:?} {:?}",
        report.failure,
        report.events
    );
    assert!(
        report.actions.iter().all(|a| a.executed),
        "{task}: {:?}",
        report.actions
    );
    // Every pick sealed and every place released: no box was lost on the way.
    assert!(
        !report.events.iter().any(|e| matches!(
            e,
            sim::Event::Detach { reason, .. } if reason == "overload"
        )),
        "{task}: {:?}",
        report.events
    );
    for g in &goals {
        assert!(g.satisfied, "{task}: {g:?}");
        assert!(g.position_error_m.unwrap() < 0.005, "{task}: {g:?}");
    }
}

#[test]
fn transfer_1_top_grasps_reach_their_goal_poses_in_physics() {
    assert_reached("transfer1");
}

#[test]
fn regrasping_with_side_grasps_reaches_its_goal_pose_in_physics() {
    assert_reached("regrasping");
}

#[test]
fn goals_are_judged_on_the_twin_state_not_on_the_plan() {
    // Nothing executed: every object still stands at its start, no goal holds.
    let problem = problem("transfer1");
    let twin = Twin::build(&problem.scenario(1)).unwrap();
    let goals = episode::check_goals(&twin, &problem, true);
    assert_eq!(goals.len(), 3);
    for g in &goals {
        assert!(!g.satisfied, "{g:?}");
        assert!(g.position_error_m.unwrap() > 0.5, "{g:?}");
        // Standing on the pick table: resting, upright.
        assert!(g.height_error_m.abs() < 0.005, "{g:?}");
        assert!(g.tilt_rad < 0.01, "{g:?}");
    }
}
