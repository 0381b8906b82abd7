//! PROTAMP-RRT on the thesis' manipulation tasks: solutions validate, the same seed gives the
//! same solution.

use std::path::Path;
use std::time::Duration;

use plan::tamp::{Domain, DomainOptions, ProtampConfig, solve, validate};
use world::tamp::TampProblem;

fn problem(name: &str) -> TampProblem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/tamp")
        .join(format!("{name}.toml"));
    TampProblem::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn cfg(seed: u64) -> ProtampConfig {
    ProtampConfig {
        seed,
        time_limit: Duration::from_secs(60),
        ..ProtampConfig::default()
    }
}

#[test]
fn transfer1_is_solved_and_the_solution_validates() {
    let p = problem("transfer1");
    let mut d = Domain::new(&p, DomainOptions::default(), true).unwrap();
    assert!(!d.actions.is_empty());
    let r = solve(&mut d, &cfg(1));
    let sol = r.solution.clone().unwrap_or_else(|| panic!("{r:?}"));
    // Three picks and three places.
    assert_eq!(
        sol.len(),
        6,
        "{:?}",
        sol.iter().map(|s| &s.name).collect::<Vec<_>>()
    );
    validate(&d, &sol, 0.0).unwrap();
    // Same seed, same solution.
    let mut again = Domain::new(&p, DomainOptions::default(), true).unwrap();
    let r2 = solve(&mut again, &cfg(1));
    assert_eq!(r2.solution, r.solution);
    assert_eq!(r2.configurations, r.configurations);
}
