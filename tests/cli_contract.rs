//! The command line's output contract (README): with `--json`, exactly one JSON document on
//! stdout, success or failure; exit 0 when the job is done, 1 when it ran and failed, 2 on bad
//! input (arguments, files). Walks every subcommand with good and bad input.

use std::process::Command;

fn repo(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

/// Run `palletwin args`, check the exit code, and parse stdout as one JSON document.
fn json_run(args: &[&str], code: i32) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_palletwin"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(
        o.status.code(),
        Some(code),
        "palletwin {args:?}\nstdout: {stdout}\nstderr: {stderr}"
    );
    // One document: serde_json refuses trailing text.
    serde_json::from_str(&stdout).unwrap_or_else(|e| {
        panic!("palletwin {args:?}: stdout is not one JSON document ({e}): {stdout}")
    })
}

/// Bad input: exit 2, `outcome` "error", `error.kind` "input" and a message naming `needle`.
fn bad_input(args: &[&str], needle: &str) {
    let v = json_run(args, 2);
    assert_eq!(v["outcome"], "error", "{args:?}: {v}");
    assert_eq!(v["error"]["kind"], "input", "{args:?}: {v}");
    let message = v["error"]["message"].as_str().unwrap_or_default();
    assert!(
        message.contains(needle),
        "{args:?}: `{needle}` not in {message}"
    );
}

#[test]
fn every_subcommand_prints_one_json_document_and_the_documented_exit_code() {
    let dir = std::env::temp_dir().join(format!("palletwin-contract-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    // Done: exit 0 and the result.
    let v = json_run(&["robots", "--json"], 0);
    assert!(v.as_array().is_some_and(|a| a.len() == 6), "{v}");
    let joints = "0,-1.5708,1.5708,-1.5708,-1.5708,0";
    let v = json_run(
        &[
            "kin", "fk", "--robot", "ur10e", "--joints", joints, "--json",
        ],
        0,
    );
    assert_eq!(v["position"].as_array().map(|p| p.len()), Some(3), "{v}");
    let reachable = "0.6,0.2,0.4,0,1,0,0";
    let v = json_run(
        &[
            "kin", "ik", "--robot", "ur10e", "--pose", reachable, "--json",
        ],
        0,
    );
    assert!(!v["solutions"].as_array().unwrap().is_empty(), "{v}");
    let v = json_run(&["contacts", "--config", "M8", "--json"], 0);
    assert!(v.is_object(), "{v}");
    let input = dir.join("estimate.json");
    std::fs::write(
        &input,
        r#"{"vertices":[[-0.1575,-0.115],[0.1575,-0.115],[0.1575,0.115],[-0.1575,0.115]],
            "contacts":[[0.16,0.0],[0.0,0.118],[-0.05,0.118]],
            "regularization":[0.001,0.001,0.001]}"#,
    )
    .unwrap();
    let v = json_run(
        &["estimate", "--input", input.to_str().unwrap(), "--json"],
        0,
    );
    assert!(v["displacement"]["x"].is_number(), "{v}");
    // The shipped example: three contacts on a box displaced by (5 mm, -3 mm, 1 deg).
    let example = repo("docs/examples/estimate-contacts.json");
    let v = json_run(&["estimate", "--input", &example, "--json"], 0);
    let d = &v["displacement"];
    assert!((d["x"].as_f64().unwrap() - 0.005).abs() < 2e-4, "{v}");
    assert!((d["y"].as_f64().unwrap() + 0.003).abs() < 2e-4, "{v}");
    assert!(
        (d["theta"].as_f64().unwrap() - 1f64.to_radians()).abs() < 2e-3,
        "{v}"
    );
    // A contact 0.4 m off the box is refused, naming it.
    let far = dir.join("far.json");
    std::fs::write(
        &far,
        r#"{"vertices":[[-0.1575,-0.115],[0.1575,-0.115],[0.1575,0.115],[-0.1575,0.115]],
            "contacts":[[0.16,0.0],[0.0,0.52]]}"#,
    )
    .unwrap();
    bad_input(
        &["estimate", "--input", far.to_str().unwrap(), "--json"],
        "contacts[1]",
    );
    // Joints out of the model's limits; degrees given as radians get a hint.
    bad_input(
        &[
            "kin",
            "fk",
            "--robot",
            "ur10e",
            "--joints",
            "0,-90,90,-90,-90,0",
            "--json",
        ],
        "--deg",
    );
    // A file of the other kind names the command that reads it.
    let tamp = repo("scenarios/tamp/transfer1.toml");
    bad_input(&["plan", &tamp, "--json"], "tamp solve");
    let cell = repo("scenarios/default.toml");
    bad_input(&["tamp", "solve", &cell, "--json"], "palletwin run");

    // The job ran and failed: exit 1, still one document on stdout.
    let unreachable = "5,0,0,1,0,0,0";
    let v = json_run(
        &[
            "kin",
            "ik",
            "--robot",
            "ur10e",
            "--pose",
            unreachable,
            "--json",
        ],
        1,
    );
    assert_eq!(v["solutions"].as_array().map(|s| s.len()), Some(0), "{v}");
    // An episode cut short by its time limit: the report, outcome `timed_out`.
    let v = json_run(&["run", "--max-time", "0.5", "--json"], 1);
    assert_eq!(v["outcome"], "timed_out", "{v}");
    assert!(v["failure"].as_str().is_some(), "{v}");

    // Bad input: exit 2 and an error document naming the problem.
    bad_input(&["robots", "--json", "--bogus"], "--bogus");
    bad_input(
        &["kin", "fk", "--robot", "ur11", "--joints", joints, "--json"],
        "ur11",
    );
    bad_input(
        &["run", "/nonexistent/cell.toml", "--json"],
        "/nonexistent/cell.toml",
    );
    bad_input(&["run", "--push", "sideways", "--json"], "--push");
    // A scenario error carries its file and field.
    let bad_field = dir.join("bad-field.toml");
    let default_text = std::fs::read_to_string(repo("scenarios/default.toml")).unwrap();
    std::fs::write(
        &bad_field,
        default_text.replace("mount = \"B\"", "mount = \"Q\""),
    )
    .unwrap();
    let v = json_run(&["run", bad_field.to_str().unwrap(), "--json"], 2);
    assert_eq!(v["error"]["kind"], "input", "{v}");
    assert_eq!(v["error"]["file"], bad_field.to_str().unwrap(), "{v}");
    assert_eq!(v["error"]["field"], "cell.cart.mount", "{v}");
    let rack = repo("scenarios/bench-high-pallet.toml");
    // No peg: the same error, exit 2, for every way of asking for a peg.
    for args in [
        vec!["run", rack.as_str(), "--palletize", "--json"],
        vec!["run", rack.as_str(), "--contacts", "M8", "--json"],
        vec!["calibrate", rack.as_str(), "--json"],
    ] {
        bad_input(&args, "[[pegs]]");
    }
    bad_input(
        &[
            "plan", "--robot", "ur10", "--mount", "XX", "--policy", "cp-fixed", "--pallet", "low",
            "--h", "0.5", "--d", "0.3", "--json",
        ],
        "--mount",
    );
    bad_input(
        &[
            "plan", "--robot", "ur10", "--mount", "HC", "--policy", "cp-fixed", "--pallet", "low",
            "--h", "0.5", "--d", "0.3", "--taken", "rack/999", "--json",
        ],
        "--taken `rack/999`",
    );
    bad_input(
        &["tamp", "solve", "/nonexistent/task.toml", "--json"],
        "/nonexistent/task.toml",
    );
    bad_input(
        &[
            "estimate",
            "--input",
            "/nonexistent/contacts.json",
            "--json",
        ],
        "/nonexistent",
    );
    bad_input(
        &["scenario", "check", "/nonexistent/cell.toml", "--json"],
        "--json",
    );
    bad_input(&["study", "cycle", "--configs", "M99", "--json"], "--json");
    // Over RTDE only a UR can be driven: refused before connecting.
    let h2515 = dir.join("h2515.toml");
    let text = std::fs::read_to_string(repo("scenarios/default.toml")).unwrap();
    std::fs::write(
        &h2515,
        text.replace("model = \"ur10e\"", "model = \"h2515\""),
    )
    .unwrap();
    bad_input(
        &[
            "run",
            h2515.to_str().unwrap(),
            "--robot",
            "rtde://127.0.0.1:30004",
            "--json",
        ],
        "Universal Robots",
    );
    // `scenario check` checks the start: a home in collision names what touches what.
    let bad_home = dir.join("bad-home.toml");
    std::fs::write(
        &bad_home,
        text.replace(
            "model = \"ur10e\"",
            "model = \"ur10e\"\nhome = [0.0, 1.2, 0.0, 0.0, 0.0, 0.0]",
        ),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_palletwin"))
        .args(["scenario", "check", bad_home.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("robot.home") && err.contains("upper_arm_link touches cart"),
        "{err}"
    );
    let o = Command::new(env!("CARGO_BIN_EXE_palletwin"))
        .args(["scenario", "check", &repo("scenarios/rack-medium.toml")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("ready pose exists"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plan_plans_in_a_scenario_and_writes_a_timed_trajectory() {
    let dir = std::env::temp_dir().join(format!("palletwin-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let check_csv = |path: &std::path::Path| {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("t,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6")
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() > 10, "{} rows", rows.len());
        assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]), "time increases");
        // Speeds agree with the positions (one period apart) and end at rest.
        for w in rows.windows(2) {
            let dt = w[1][0] - w[0][0];
            for j in 1..=6 {
                let v = (w[1][j] - w[0][j]) / dt;
                // Positions are printed to 1e-9 rad; the last step can be microseconds long.
                assert!((v - w[0][j + 6]).abs() < 1e-6 + 2e-9 / dt, "{w:?}");
            }
        }
        assert!(rows.last().unwrap()[7..].iter().all(|v| *v == 0.0));
    };
    // A cart scenario: home to the pre-grasp over the box.
    let csv = dir.join("cart.csv");
    let v = json_run(
        &[
            "plan",
            &repo("scenarios/default.toml"),
            "--box",
            "source/1",
            "--json",
            "--trajectory",
            csv.to_str().unwrap(),
        ],
        0,
    );
    assert_eq!(v["outcome"], "planned", "{v}");
    assert_eq!(v["box"], "source/1");
    check_csv(&csv);
    // A rack scenario: the extraction of a box of the top layer's front row, planned with
    // the full pallet as `palletwin run` plans it (the first target, rack/109, has no free
    // grasp then: exit 1).
    let csv = dir.join("rack.csv");
    let v = json_run(
        &["plan", &repo("scenarios/bench-high-pallet.toml"), "--json"],
        1,
    );
    assert_eq!(v["outcome"], "failed", "{v}");
    let v = json_run(
        &[
            "plan",
            &repo("scenarios/bench-high-pallet.toml"),
            "--box",
            "rack/111",
            "--json",
            "--trajectory",
            csv.to_str().unwrap(),
        ],
        0,
    );
    assert_eq!(v["outcome"], "extracted", "{v}");
    check_csv(&csv);
    bad_input(
        &[
            "plan",
            &repo("scenarios/default.toml"),
            "--box",
            "nope",
            "--json",
        ],
        "--box `nope`",
    );
    bad_input(
        &[
            "plan",
            &repo("scenarios/default.toml"),
            "--robot",
            "ur10",
            "--json",
        ],
        "--robot",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_executes_a_tamp_problem_and_says_whether_its_goal_holds() {
    let culprit = repo("scenarios/tamp/culprit.toml");
    let v = json_run(&["run", &culprit, "--json"], 0);
    assert_eq!(v["outcome"], "completed", "{v}");
    assert_eq!(v["goal_satisfied"], true, "{v}");
    assert_eq!(v["tamp"]["planner"], "protamp", "{v}");
    let actions = v["actions"].as_array().unwrap();
    assert!(!actions.is_empty(), "{v}");
    assert!(actions.iter().all(|a| a["executed"] == true), "{v}");
    assert!(
        v["goals"]
            .as_array()
            .is_some_and(|g| !g.is_empty() && g.iter().all(|g| g["satisfied"] == true)),
        "{v}"
    );
    // Options of the other kind of file are refused, naming the option.
    // Over RTDE with nothing listening: the job fails (exit 1), one document.
    let v = json_run(
        &[
            "run",
            &culprit,
            "--robot",
            "rtde://127.0.0.1:43104",
            "--json",
        ],
        1,
    );
    assert_eq!(v["error"]["kind"], "job", "{v}");
    bad_input(&["run", &culprit, "--palletize", "--json"], "--palletize");
    bad_input(
        &[
            "run",
            &culprit,
            "--planner",
            "planet",
            "--unlimited",
            "--json",
        ],
        "--unlimited",
    );
    bad_input(
        &[
            "run",
            &repo("scenarios/default.toml"),
            "--planner",
            "tm-rrt",
            "--json",
        ],
        "--planner",
    );
    // A goal naming no object, and a file without goals: exit 2 naming the file and field.
    let dir = std::env::temp_dir().join(format!("palletwin-tamp-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = std::fs::read_to_string(&culprit).unwrap();
    let unknown = dir.join("unknown-object.toml");
    std::fs::write(&unknown, src.replace("object = \"O1\"", "object = \"O9\"")).unwrap();
    let v = json_run(&["run", unknown.to_str().unwrap(), "--json"], 2);
    assert_eq!(v["error"]["file"], unknown.to_str().unwrap(), "{v}");
    assert!(
        v["error"]["field"]
            .as_str()
            .is_some_and(|f| f.starts_with("goal")),
        "{v}"
    );
    let no_goal = dir.join("no-goal.toml");
    let cut = src.find("[[goal]]").unwrap();
    std::fs::write(&no_goal, &src[..cut]).unwrap();
    let v = json_run(&["run", no_goal.to_str().unwrap(), "--json"], 2);
    assert!(
        v["error"]["message"]
            .as_str()
            .is_some_and(|m| m.contains("goal")),
        "{v}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `plan --why` lists every grasp candidate and what it collides with, in the load `--taken`
/// leaves; `--geometry hulls` checks the links as their vendor meshes' convex hulls. The
/// HC20DT's top grasp of rack/80 (third layer) with the box above it gone: with capsules the
/// flange link (link_6_t, a 9 cm ball) meets the boxes beside the empty slot; its hull does not.
#[test]
fn plan_why_names_what_each_grasp_candidate_collides_with() {
    let args = |geometry: &'static str| {
        vec![
            "plan",
            "--robot",
            "hc20dt",
            "--mount",
            "HC",
            "--policy",
            "cp-centered",
            "--pallet",
            "medium",
            "--h",
            "0.5",
            "--d",
            "0.5",
            "--box",
            "rack/80",
            "--taken",
            "rack/108",
            "--geometry",
            geometry,
            "--why",
            "--json",
        ]
    };
    let top_contacts = |v: &serde_json::Value| -> Vec<String> {
        let candidates = v["grasp_candidates"].as_array().expect("grasp_candidates");
        assert!(!candidates.is_empty(), "{v}");
        let top = &candidates[0];
        assert_eq!(top["side"], "top", "{v}");
        top["contacts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| format!("{}-{}", p[0].as_str().unwrap(), p[1].as_str().unwrap()))
            .collect()
    };
    let capsules = json_run(&args("capsules"), 1);
    let hulls = json_run(&args("hulls"), 1);
    let (c, h) = (top_contacts(&capsules), top_contacts(&hulls));
    assert!(c.iter().any(|p| p.starts_with("link_6_t-rack/")), "{c:?}");
    assert!(!h.iter().any(|p| p.starts_with("link_6_t-")), "{h:?}");
    // The wrist housing meets the neighbours of the empty slot either way.
    assert!(h.iter().any(|p| p.starts_with("link_5_b-rack/10")), "{h:?}");
}

/// Issue 22, item 1: the HC20DT's first top grasp in the twin comes from the link geometry.
/// `hc20dt HC cp-fixed medium h 0.4 d 0.7` with the 19 boxes the study takes before it gone
/// (the front rows of the upper layers): rack/24, front row of the bottom layer, comes off by
/// its top face with the hulls; with the capsules the wrist's 0.127 m ball meets the boxes
/// behind (rack/45, rack/73) and it comes off by its front.
#[test]
fn the_hc20dt_top_grasps_a_box_with_hull_links_where_its_capsules_collide() {
    let taken = "rack/80,rack/79,rack/81,rack/52,rack/51,rack/53,rack/78,rack/82,rack/50,\
                 rack/54,rack/108,rack/107,rack/109,rack/77,rack/83,rack/106,rack/110,rack/49,rack/55";
    let run = |geometry: &str| {
        json_run(
            &[
                "plan",
                "--robot",
                "hc20dt",
                "--mount",
                "HC",
                "--policy",
                "cp-fixed",
                "--pallet",
                "medium",
                "--h",
                "0.4",
                "--d",
                "0.7",
                "--box",
                "rack/24",
                "--taken",
                taken,
                "--geometry",
                geometry,
                "--why",
                "--json",
            ],
            0,
        )
    };
    let hulls = run("hulls");
    assert_eq!(hulls["side"], "top", "{hulls}");
    let capsules = run("capsules");
    assert_eq!(capsules["side"], "front", "{capsules}");
    let first_top = &capsules["grasp_candidates"][0];
    assert_eq!(first_top["side"], "top");
    let contacts = first_top["contacts"].to_string();
    assert!(
        contacts.contains("link_5_b") && contacts.contains("rack/45"),
        "{contacts}"
    );
}

#[test]
fn the_reachable_deposit_gives_the_hc20dt_somewhere_to_put_a_low_box_down() {
    // Layer 1 of the high pallet, the four layers above gone, the base at h 0.1 m, d 0.1 m.
    // At the one fixed spot (0.37 m from its axis) none of the HC20DT's free grasps of rack/35
    // can set the box down (its folded upper arm meets its forearm); 5 cm further back, every
    // one can.
    let taken: Vec<String> = (56..168).map(|i| format!("rack/{i}")).collect();
    let taken = taken.join(",");
    let args = |deposit: &'static str| -> Vec<&str> {
        vec![
            "plan",
            "--robot",
            "hc20dt",
            "--mount",
            "HC",
            "--policy",
            "cp-centered",
            "--pallet",
            "high",
            "--h",
            "0.1",
            "--d",
            "0.1",
            "--box",
            "rack/35",
            "--taken",
            &taken,
            "--deposit",
            deposit,
            "--why",
            "--json",
        ]
    };
    // Of the collision-free grasp candidates: how many, and how many have a free deposit.
    let free = |v: &serde_json::Value| -> (usize, usize) {
        let candidates = v["grasp_candidates"].as_array().expect("grasp_candidates");
        let free: Vec<_> = candidates
            .iter()
            .filter(|c| c["contacts"].as_array().unwrap().is_empty())
            .collect();
        let placed = free
            .iter()
            .filter(|c| {
                c["deposits"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|d| d["contacts"].as_array().unwrap().is_empty())
            })
            .count();
        (free.len(), placed)
    };
    let fixed = json_run(&args("fixed"), 1);
    let reachable = json_run(&args("reachable"), 1);
    assert_eq!(fixed["deposit"][0], 0.1, "{}", fixed["deposit"]);
    assert_eq!(reachable["deposit"][0], 0.05, "{}", reachable["deposit"]);
    let (n, placed) = free(&fixed);
    assert!(n > 0 && placed == 0, "fixed: {placed} of {n}");
    let (n, placed) = free(&reachable);
    assert!(n > 0 && placed == n, "reachable: {placed} of {n}");
    bad_input(
        &["study", "depal", "--candidates-per-side", "0", "--json"],
        "--candidates-per-side",
    );
}
