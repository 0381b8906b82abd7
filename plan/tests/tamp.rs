//! PROTAMP-RRT on the thesis' six manipulation tasks (scenarios/tamp): every solution validates
//! against a fresh collision world, the same seed gives the same solution, and the Culprit
//! task behaves as the thesis describes it.

use std::path::Path;
use std::time::Duration;

use plan::tamp::{ActionKind, Domain, DomainOptions, ProtampConfig, TampResult, solve, validate};
use world::tamp::TampProblem;

fn problem_text(name: &str) -> (String, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/tamp")
        .join(format!("{name}.toml"));
    (std::fs::read_to_string(&path).unwrap(), path)
}

fn problem(name: &str) -> TampProblem {
    let (_, path) = problem_text(name);
    TampProblem::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn cfg(seed: u64, seconds: u64) -> ProtampConfig {
    ProtampConfig {
        seed,
        time_limit: Duration::from_secs(seconds),
        ..ProtampConfig::default()
    }
}

fn solve_and_validate(name: &str, seed: u64) -> (Domain, TampResult) {
    let p = problem(name);
    let mut d = Domain::new(&p, DomainOptions::default(), true).unwrap();
    let r = solve(&mut d, &cfg(seed, 120));
    let sol = r
        .solution
        .as_ref()
        .unwrap_or_else(|| panic!("{name} seed {seed}: {:?}", r.failure));
    validate(&d, sol, 0.0).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
    (d, r)
}

fn names(d: &Domain, r: &TampResult) -> Vec<(String, &'static str)> {
    r.solution
        .iter()
        .flatten()
        .map(|s| {
            let a = &d.actions[s.action];
            let kind = match a.kind {
                ActionKind::Pick => "pick",
                ActionKind::Place { .. } => "place",
            };
            (d.problem.objects[a.object].name.clone(), kind)
        })
        .collect()
}

#[test]
fn transfer1_moves_three_boxes_the_same_way_twice() {
    let (d, r) = solve_and_validate("transfer1", 1);
    assert_eq!(r.solution.as_ref().unwrap().len(), 6);
    let (_, again) = solve_and_validate("transfer1", 1);
    assert_eq!(again.solution, r.solution);
    assert_eq!(again.configurations, r.configurations);
    assert_eq!(
        names(&d, &r).iter().filter(|(_, k)| *k == "pick").count(),
        3
    );
}

#[test]
fn a_plan_validates_when_a_sub_goal_nearer_home_is_free_only_at_margin_0() {
    // Transfer 1, seed 3: the validator's world (margin 0) frees an IK solution nearer home for
    // pick(O3, L2, top/0). Under the planner's two-per-grasp cap it pushed the planned one out
    // of the fresh world's actions, and this valid plan was reported "not applicable".
    solve_and_validate("transfer1", 3);
}

#[test]
fn the_walled_transfers_are_solved() {
    for name in ["transfer2", "transfer3"] {
        let (_, r) = solve_and_validate(name, 2);
        assert_eq!(r.solution.unwrap().len(), 6, "{name}");
    }
}

#[test]
fn extraction_moves_the_blue_boxes_first() {
    // Each red box comes out after the blue one in front of it (O3 before O1, O4 before O2).
    let (d, r) = solve_and_validate("extraction", 1);
    let seq = names(&d, &r);
    let at = |o: &str| seq.iter().position(|(x, _)| x == o).unwrap();
    assert!(at("O3") < at("O1") && at("O4") < at("O2"), "{seq:?}");
}

#[test]
fn regrasping_puts_the_box_down_on_the_table_and_takes_it_from_the_front() {
    let (d, r) = solve_and_validate("regrasping", 1);
    let sol = r.solution.unwrap();
    assert_eq!(
        sol.len(),
        4,
        "{:?}",
        sol.iter().map(|s| &s.name).collect::<Vec<_>>()
    );
    let faces: Vec<&str> = sol
        .iter()
        .map(|s| d.actions[s.action].grasp.face.as_str())
        .collect();
    assert_eq!(faces, ["top", "top", "front", "front"]);
}

#[test]
fn culprit_needs_the_panel_moved() {
    // Solved: the panel goes to the floor before the red box comes out.
    let (d, r) = solve_and_validate("culprit", 1);
    let seq = names(&d, &r);
    assert_eq!(seq[0].0, "O2", "{seq:?}");
    // The red box can be grasped through the opening with the panel in place (a pick whose
    // approach is free in the initial state) ...
    let p = problem("culprit");
    let mut d = Domain::new(&p, DomainOptions::default(), true).unwrap();
    let s0 = d.initial_state();
    d.set_state(&s0);
    let o1 = p.objects.iter().position(|o| o.name == "O1").unwrap();
    let reachable = d
        .actions
        .iter()
        .filter(|a| a.kind == ActionKind::Pick && a.object == o1)
        .any(|a| a.approach.line.iter().all(|q| !d.model().in_collision(q)));
    assert!(reachable, "no pick of O1 through the opening");
    // ... but cannot pass it: the part of the lid's opening the panel leaves free is wider
    // than the gripper with its margins and narrower than the box held by its top face.
    let panel = p.objects.iter().find(|o| o.name == "O2").unwrap();
    let lid_back = p.obstacles.iter().find(|o| o.name == "lid_back").unwrap();
    let panel_edge = panel.world_from_start.translation.x + panel.size.x / 2.0;
    let lid_edge = lid_back.world_from_box.translation.x - lid_back.size.x / 2.0;
    let free = lid_edge - panel_edge;
    let block = robots::gripper::VACUUM_BLOCK_SIZE;
    let gripper = block[0] + 2.0 * plan::tamp::TAMP_MARGIN;
    assert_eq!(p.objects[o1].grasps, [world::tamp::GraspFace::Top]);
    let red = &p.objects[o1].size;
    assert!(
        gripper < free && free < red.x.min(red.y),
        "free {free}, gripper {gripper}, box {red:?}"
    );
    // Without the panel (and its floor pose), the red box comes out.
    let (text, path) = problem_text("culprit");
    let fixed = text.replace(
        "\n[[pose]]\nname = \"f1\"\nregion = \"floor\"\nxy = [-0.5, 0.0]\n",
        "\n",
    );
    assert_ne!(fixed, text);
    let start = fixed.find("\n[[object]]\nname = \"O2\"").unwrap();
    let end = start + fixed[start + 1..].find("\n[[").unwrap() + 1;
    let no_panel = format!("{}{}", &fixed[..start], &fixed[end..]);
    let p = TampProblem::from_toml_str(&no_panel, &path).unwrap();
    let mut d = Domain::new(&p, DomainOptions::default(), true).unwrap();
    let r = solve(&mut d, &cfg(1, 60));
    let sol = r
        .solution
        .as_ref()
        .unwrap_or_else(|| panic!("{:?}", r.failure));
    validate(&d, sol, 0.0).unwrap();
}

#[test]
fn sampled_poses_lie_in_their_region_are_reachable_and_add_actions() {
    use rand::SeedableRng;
    let p = problem("transfer1");
    let sample = |seed: u64| {
        let mut d = Domain::new(&p, DomainOptions::default(), false).unwrap();
        // The unlimited space starts from the starts alone: no place action yet.
        assert_eq!(d.locations.len(), 3);
        assert!(d.actions.iter().all(|a| a.kind == ActionKind::Pick));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut added = Vec::new();
        for _ in 0..4 {
            let before = d.actions.len();
            let l = d
                .sample_location(0, &mut rng, 50)
                .expect("a reachable pose");
            let plan::tamp::Location::OnRegion(pose) = d.locations[l] else {
                panic!("a region pose")
            };
            let region = &p.regions[0];
            assert!(
                region.holds(&p.objects[0].size, pose.xy, pose.yaw),
                "{pose:?}"
            );
            // Reachable: picks at the new pose, and places into it from the starts.
            let new = &d.actions[before..];
            assert!(
                new.iter()
                    .any(|a| a.kind == ActionKind::Pick && a.from == l)
            );
            assert!(
                new.iter()
                    .any(|a| matches!(a.kind, ActionKind::Place { .. }) && a.to == l)
            );
            added.push(pose.xy);
        }
        added
    };
    assert_eq!(sample(5), sample(5), "same seed, same poses");
    assert_ne!(sample(5), sample(6));
}

#[test]
fn tm_rrt_solves_transfer1_and_extraction_and_repeats_itself() {
    use plan::tamp::tmrrt::{TmRrtConfig, solve as tm_solve};
    for name in ["transfer1", "extraction"] {
        let p = problem(name);
        let run = |seed| {
            let mut d = Domain::new(&p, DomainOptions::default(), true).unwrap();
            let cfg = TmRrtConfig {
                seed,
                time_limit: Duration::from_secs(120),
                ..TmRrtConfig::default()
            };
            let r = tm_solve(&mut d, &cfg);
            let sol = r
                .solution
                .clone()
                .unwrap_or_else(|| panic!("{name} seed {seed}: {:?}", r.failure));
            validate(&d, &sol, 0.0).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            r
        };
        for seed in 1..=3 {
            let r = run(seed);
            assert_eq!(r.task_plans, 0, "TM-RRT has no task planner");
        }
        assert_eq!(
            run(7).solution,
            run(7).solution,
            "{name}: same seed, same solution"
        );
    }
    // Unlimited space is PROTAMP-RRT's alone: TM-RRT refuses a domain without goal poses.
    let mut d = Domain::new(&problem("transfer1"), DomainOptions::default(), false).unwrap();
    let r = tm_solve(&mut d, &TmRrtConfig::default());
    assert!(r.solution.is_none() && r.failure.unwrap().contains("finite"));
}

#[test]
fn planets_relaxed_plan_takes_a_pick_and_a_place_per_box_still_to_move() {
    use plan::tamp::TaskDomain;
    use plan::tamp::planet::Relaxed;
    let d = Domain::new(&problem("transfer1"), DomainOptions::default(), true).unwrap();
    let goal = d.goal_pairs().unwrap();
    let relaxed = Relaxed::new(&d, &goal);
    let s0 = d.initial_state();
    let (h, helpful) = relaxed.plan(&s0).unwrap();
    assert_eq!(h, 6, "three boxes: pick and place each");
    let mut objects: Vec<usize> = helpful.iter().map(|&a| d.actions[a].object).collect();
    objects.dedup();
    assert_eq!(objects.len(), 3, "one helpful pick per box: {helpful:?}");
    assert!(
        helpful
            .iter()
            .all(|&a| d.actions[a].kind == ActionKind::Pick)
    );
    // Pick a box and put it on its goal pose: two actions fewer.
    let pick = helpful[0];
    let held = d.apply(pick, &s0).unwrap();
    assert_eq!(relaxed.plan(&held).unwrap().0, 5);
    let mut succ = Vec::new();
    d.successors(&held, &mut succ);
    let placed = succ
        .iter()
        .map(|(_, n)| n.clone())
        .find(|n| d.unsatisfied(n) == 2)
        .expect("a place on the goal pose");
    assert_eq!(relaxed.plan(&placed).unwrap().0, 4);
    // At the goal the relaxed plan is empty.
    let mut at_goal = s0.clone();
    for c in &goal {
        at_goal.at[c.object as usize] = c.location;
    }
    assert_eq!(relaxed.plan(&at_goal).unwrap(), (0, vec![]));
}

#[test]
fn planet_solves_transfer1_and_extraction_and_repeats_itself() {
    use plan::tamp::planet::{PlanetConfig, solve as planet_solve};
    for name in ["transfer1", "extraction"] {
        let p = problem(name);
        let run = |seed| {
            let mut d = Domain::new(&p, DomainOptions::default(), true).unwrap();
            let cfg = PlanetConfig {
                seed,
                time_limit: Duration::from_secs(120),
                ..PlanetConfig::default()
            };
            let r = planet_solve(&mut d, &cfg);
            let sol = r
                .solution
                .clone()
                .unwrap_or_else(|| panic!("{name} seed {seed}: {:?}", r.failure));
            validate(&d, &sol, 0.0).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            r
        };
        for seed in 1..=2 {
            let r = run(seed);
            assert_eq!(r.task_plans, 0, "Planet has no task planner");
            assert!(r.symbolic_states >= 2);
        }
        assert_eq!(
            run(7).solution,
            run(7).solution,
            "{name}: same seed, same solution"
        );
    }
    let mut d = Domain::new(&problem("transfer1"), DomainOptions::default(), false).unwrap();
    let r = planet_solve(&mut d, &PlanetConfig::default());
    assert!(r.solution.is_none() && r.failure.unwrap().contains("finite"));
}

fn scaled(n: usize) -> TampProblem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../scenarios/tamp/scaling/transfer2_n{n}.toml"));
    TampProblem::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn twelve_boxes_are_planned_in_bounded_memory_and_poses_do_not_overlap() {
    use plan::tamp::{Strategy, TaskDomain};
    let p = scaled(12);
    let mut d = Domain::new(&p, DomainOptions::default(), false).unwrap();
    // No region pose yet: no plan can exist, and the task planner says so without searching.
    assert!(!d.may_reach_goal(&d.initial_state()));
    let cfg = ProtampConfig {
        seed: 1,
        time_limit: Duration::from_secs(300),
        sample_poses: true,
        ..ProtampConfig::default()
    };
    assert_eq!(cfg.task_strategy, Strategy::Hybrid);
    let r = solve(&mut d, &cfg);
    let sol = r
        .solution
        .as_ref()
        .unwrap_or_else(|| panic!("12 boxes: {:?}", r.failure));
    validate(&d, sol, 0.0).unwrap_or_else(|e| panic!("12 boxes: {e}"));
    assert_eq!(sol.len(), 24, "a pick and a place per box");
    assert!(r.sampled_poses >= 12);
    // The node bound holds: 50k nodes of a 12-box state are well under 30 MB.
    assert!(
        r.task_peak_bytes > 0 && r.task_peak_bytes < 30 << 20,
        "{} bytes",
        r.task_peak_bytes
    );
    // Sampled poses keep the boxes' footprints and the gripper's overhang apart.
    let poses: Vec<[f64; 2]> = d
        .locations
        .iter()
        .filter_map(|l| match l {
            plan::tamp::Location::OnRegion(p) => Some(p.xy),
            _ => None,
        })
        .collect();
    for (i, a) in poses.iter().enumerate() {
        for b in &poses[i + 1..] {
            let gap = (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
            assert!(
                gap >= 0.08 + 2.0 * plan::tamp::POSE_CLEARANCE,
                "{a:?} {b:?}"
            );
        }
    }
}

/// Regrasping in the unlimited space once thrashed (docs/results/chapter2.md): with its two
/// regions full of significant poses (no new one clears the others), SampleNewObjectPose added
/// nothing, and lines 6-10 of Algorithm 1 called the task planner for the same unlikely plan
/// until the time limit, 390-490 thousand times in 60 s, for seeds 7, 9, 10, 12 and 17 of the
/// 25. A round that adds no pose now goes on with the plan, whose RRT samples move the model.
#[test]
fn a_region_with_no_room_for_a_new_pose_does_not_stall_the_task_planner() {
    let p = problem("regrasping");
    for seed in [7, 10, 12, 17] {
        let mut d = Domain::new(&p, DomainOptions::default(), false).unwrap();
        let cfg = ProtampConfig {
            sample_poses: true,
            ..cfg(seed, 120)
        };
        let r = solve(&mut d, &cfg);
        let sol = r
            .solution
            .as_ref()
            .unwrap_or_else(|| panic!("seed {seed}: {:?}, {} task plans", r.failure, r.task_plans));
        validate(&d, sol, 0.0).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        // Each solved in 7-11 task plans once the fix was in.
        assert!(
            r.task_plans < 100,
            "seed {seed}: {} task plans",
            r.task_plans
        );
    }
}
