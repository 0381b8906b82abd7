//! End-to-end tests of the chapter 1 commands: `study depal`, `study merge` and `plan`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use palletwin::depal_study::{HEADER, TIMING_COLUMNS};

fn palletwin(args: &[&str]) -> Output {
    palletwin_with(args, &[])
}

/// `palletwin args` with the environment variables `env` set, and none of a Slurm array task's
/// besides (tests run inside a Slurm job must not shard).
fn palletwin_with(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_palletwin"));
    for k in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_STEP",
    ] {
        c.env_remove(k);
    }
    c.envs(env.iter().copied())
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run palletwin")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("palletwin-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Two runs of two boxes each: UR10 on HC, CP-centered, low pallet, h 0.5, d 0.5 and 0.7.
const TINY: [&str; 14] = [
    "--robots",
    "ur10",
    "--mounts",
    "HC",
    "--policies",
    "cp-centered",
    "--pallets",
    "low",
    "--h",
    "0.5",
    "--d",
    "0.5,0.7",
    "--max-boxes",
    "2",
];

fn depal(extra: &[&str], out: &Path) -> Output {
    let mut args = vec!["study", "depal"];
    args.extend(TINY);
    args.extend(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    palletwin(&args)
}

/// runs.csv without the columns measured on the wall clock.
fn deterministic_columns(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, HEADER.to_vec());
    let keep: Vec<usize> = (0..header.len())
        .filter(|i| !TIMING_COLUMNS.contains(&header[*i]))
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), header.len(), "{l}");
            keep.iter().map(|i| f[*i].to_string()).collect()
        })
        .collect()
}

#[test]
fn study_depal_writes_the_same_rows_on_any_thread_count_and_shards_merge_back() {
    let dir = temp_dir("depal-study");
    let one = dir.join("one");
    let o = depal(&["--threads", "1"], &one);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("2 runs on 1 thread"), "{text}");
    let rows = deterministic_columns(&one.join("runs.csv"));
    assert_eq!(rows.len(), 2);
    let col = |name: &str| {
        HEADER
            .iter()
            .filter(|h| !TIMING_COLUMNS.contains(h))
            .position(|h| *h == name)
            .unwrap()
    };
    assert_eq!(rows[0][col("robot")], "ur10");
    assert_eq!(rows[0][col("mount")], "HC");
    assert_eq!(rows[0][col("policy")], "cp-centered");
    assert_eq!(
        (rows[0][col("d")].as_str(), rows[1][col("d")].as_str()),
        ("0.5", "0.7")
    );
    // Each row says how it was planned: the binary, the geometry, the options.
    let study_json = std::fs::read_to_string(one.join("study.json")).unwrap();
    for row in &rows {
        assert!(!row[col("revision")].is_empty(), "{row:?}");
        assert!(
            study_json.contains(&format!("\"{}\"", row[col("geometry")])),
            "{row:?} against {study_json}"
        );
        assert!(row[col("options")].contains("max_boxes=2"), "{row:?}");
    }
    let tables = std::fs::read_to_string(one.join("tables.md")).unwrap();
    assert!(tables.contains("## Table 1.2: HC mount"), "{tables}");
    assert!(
        tables.contains("| UR10 | CP-centered | Low | 2 |"),
        "{tables}"
    );
    assert!(tables.contains("## Table 1.5"), "{tables}");
    assert!(tables.contains("--max-boxes 2"), "{tables}");
    // HC bars and the low-pallet heat maps are drawn; the rest is said to be absent.
    for png in ["fig1_10_hc.png", "fig1_14_low.png"] {
        let bytes = std::fs::read(one.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{png}");
    }
    for absent in ["fig1_11_vc.png", "fig1_12_vrc.png", "fig1_13_medium.png"] {
        assert!(!one.join(absent).exists(), "{absent}");
        assert!(
            tables.contains(&format!("`{absent}` not drawn")),
            "{tables}"
        );
    }

    // Two threads: the same rows but for the timing columns.
    let two = dir.join("two");
    let o = depal(&["--threads", "2"], &two);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(deterministic_columns(&two.join("runs.csv")), rows);

    // Two shards of one run each, merged: the same rows again, in grid order.
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (shard, out) in [("2/2", &b), ("1/2", &a)] {
        let o = depal(&["--shard", shard, "--threads", "2"], out);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(deterministic_columns(&out.join("runs.csv")).len(), 1);
    }
    let merged = dir.join("merged");
    let (ca, cb) = (a.join("runs.csv"), b.join("runs.csv"));
    let o = palletwin(&[
        "study",
        "merge",
        cb.to_str().unwrap(),
        ca.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("2 runs from 2 files"), "{}", stdout(&o));
    assert_eq!(deterministic_columns(&merged.join("runs.csv")), rows);
    assert!(merged.join("tables.md").exists() && merged.join("fig1_10_hc.png").exists());
    // The shards' boxes merge into the one-thread study's boxes.csv, byte for byte.
    assert_eq!(
        std::fs::read_to_string(merged.join("boxes.csv")).unwrap(),
        std::fs::read_to_string(one.join("boxes.csv")).unwrap()
    );

    // A run twice is refused, naming the file.
    let o = palletwin(&[
        "study",
        "merge",
        ca.to_str().unwrap(),
        one.join("runs.csv").to_str().unwrap(),
        "--out",
        dir.join("dup").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("one/runs.csv: line 2"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("also in"), "{}", stderr(&o));
    // So is a file that is not a runs.csv.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "robot,mount\nur10,HC\n").unwrap();
    let o = palletwin(&[
        "study",
        "merge",
        bad.to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.csv: line 1"), "{}", stderr(&o));

    // Inside a Slurm array task without --shard: the task's shard (task 1 of tasks 0-1 is the
    // second of two), recorded with the revision and options in study.json.
    let c = dir.join("c");
    let mut args = vec!["study", "depal"];
    args.extend(TINY);
    args.extend(["--threads", "1", "--out", c.to_str().unwrap()]);
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "1"),
        ("SLURM_ARRAY_TASK_MIN", "0"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
    ];
    let o = palletwin_with(&args, &slurm);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        deterministic_columns(&c.join("runs.csv")),
        deterministic_columns(&cb)
    );
    let recorded: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(c.join("study.json")).unwrap()).unwrap();
    assert_eq!(recorded["shard"], "2/2", "{recorded}");
    assert_eq!(recorded["study"], "depal");
    assert_eq!(recorded["options"]["max_boxes"], "2", "{recorded}");
    assert_eq!(recorded["revision"], palletwin::provenance::REVISION);
    // A shard planned by another revision is neither merged with this one's nor resumed.
    let mut other = recorded.clone();
    other["revision"] = "0123456789abcdef0123456789abcdef01234567".into();
    std::fs::write(c.join("study.json"), other.to_string()).unwrap();
    let o = palletwin(&[
        "study",
        "merge",
        ca.to_str().unwrap(),
        c.join("runs.csv").to_str().unwrap(),
        "--out",
        dir.join("mixed").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("planned differently (revision"),
        "{}",
        stderr(&o)
    );
    let o = palletwin_with(&args, &slurm);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("its runs were planned differently"),
        "{}",
        stderr(&o)
    );
    // A Slurm environment that names no task of the array is refused, naming the variable.
    let o = palletwin_with(
        &args,
        &[
            ("SLURM_ARRAY_TASK_ID", "x"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("SLURM_ARRAY_TASK_ID"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", stdout(o)))
}

const CELL: [&str; 12] = [
    "--robot",
    "ur10",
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
];

#[test]
fn plan_extracts_the_pipelines_first_box_with_a_path() {
    let mut args = vec!["plan"];
    args.extend(CELL);
    args.push("--json");
    let v = json(&palletwin(&args));
    assert_eq!(v["outcome"], "extracted", "{v}");
    assert_eq!(v["spec"]["robot"], "ur10");
    let side = v["side"].as_str().unwrap();
    assert!(["top", "front", "left", "right"].contains(&side), "{v}");
    assert!(v["planning_time_s"].as_f64().unwrap() > 0.0);
    assert!(v["motion_time_s"].as_f64().unwrap() > 0.0);
    assert!(v["collision_checks"].as_u64().unwrap() > 0);
    let path = v["path"].as_array().unwrap();
    let names: Vec<&str> = path
        .iter()
        .map(|s| s["segment"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["pick", "approach", "retreat", "transport"]);
    for s in path {
        let w = s["waypoints"].as_array().unwrap();
        assert!(w.len() >= 2, "{s}");
        assert!(w.iter().all(|q| q.as_array().unwrap().len() == 6));
    }
    // The pick starts at the initial configuration; each segment starts where the last ended.
    assert_eq!(path[0]["waypoints"][0], v["home"]);
    for k in 1..path.len() {
        let prev = path[k - 1]["waypoints"].as_array().unwrap();
        let a: Vec<f64> = serde_json::from_value(prev.last().unwrap().clone()).unwrap();
        let b: Vec<f64> = serde_json::from_value(path[k]["waypoints"][0].clone()).unwrap();
        assert!(
            a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9),
            "{k}: {a:?} {b:?}"
        );
    }

    // The same box, side and collision checks as the pipeline's first extraction.
    let mut args = vec!["study", "depal"];
    for pair in CELL.chunks(2) {
        let flag = match pair[0] {
            "--robot" => "--robots",
            "--mount" => "--mounts",
            "--policy" => "--policies",
            "--pallet" => "--pallets",
            f => f,
        };
        args.extend([flag, pair[1]]);
    }
    args.extend(["--max-boxes", "1", "--json"]);
    let run = json(&palletwin(&args));
    assert_eq!(run["boxes_extracted"], 1, "{run}");
    assert_eq!(run["complete"], false);
    assert_eq!(run["h"], 0.5);
    assert!(run["boxes_total"].as_u64().unwrap() > 1);
    assert_eq!(run["failures"].as_object().unwrap().len(), 7);
    let first = &run["boxes"][0];
    assert_eq!(first["name"], v["box"], "{run}\n{v}");
    assert_eq!(first["side"], v["side"]);
    assert_eq!(first["collision_checks"], v["collision_checks"]);
    assert_eq!(first["motion_time_s"], v["motion_time_s"]);
    for key in ["layer", "planning_time_s"] {
        assert!(first.get(key).is_some(), "{first}");
    }

    // Text mode and another box by name.
    let mut args = vec!["plan"];
    args.extend(CELL);
    let box_name = v["box"].as_str().unwrap().to_string();
    args.extend(["--box", &box_name, "--seed", "3"]);
    let o = palletwin(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains(&format!("box {box_name}")),
        "{}",
        stdout(&o)
    );
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let out = temp_dir("depal-bad");
    let out = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["study", "depal", "--robots", "ur11"], "--robots"),
        (vec!["study", "depal", "--mounts", "HX"], "--mounts"),
        (vec!["study", "depal", "--shard", "3/2"], "--shard"),
        (vec!["study", "depal", "--h", "0.9"], "--h"),
        (vec!["study", "depal", "--d", "-1"], "--d"),
        (vec!["study", "depal", "--d", "0.1:0:1"], "--d"),
        (vec!["study", "depal", "--threads", "0"], "--threads"),
        (
            vec![
                "study",
                "depal",
                "--robots",
                "h2515,hc20dt",
                "--mounts",
                "VC,VRC",
            ],
            "--mounts",
        ),
        (
            vec!["study", "depal", "--robots", "ur10", "--json"],
            "--json",
        ),
        (
            vec![
                "study",
                "depal",
                "--robots",
                "ur10",
                "--ready-near",
                "0,-90,90",
            ],
            "--ready-near: expected 6 comma-separated numbers",
        ),
        (
            vec![
                "study",
                "depal",
                "--robots",
                "ur10",
                "--ready-near",
                "0,-90,x,0,0,0",
            ],
            "--ready-near: value 3 `x` is not a finite number",
        ),
        (
            vec![
                "study",
                "depal",
                "--robots",
                "ur10,crx10ia",
                "--ready-near",
                "0,-90,90,0,0,0",
            ],
            "--ready-near: a joint configuration is one robot's",
        ),
        (
            vec!["study", "merge", "/nonexistent/runs.csv"],
            "/nonexistent/runs.csv",
        ),
        (
            vec![
                "plan", "--robot", "ur11", "--mount", "HC", "--policy", "cp-fixed", "--pallet",
                "low", "--h", "0", "--d", "0.5",
            ],
            "--robot",
        ),
        (
            vec![
                "plan", "--robot", "ur10", "--mount", "HC", "--policy", "cp-fixed", "--pallet",
                "low", "--h", "0.85", "--d", "0.5",
            ],
            "--h",
        ),
        (
            vec![
                "plan", "--robot", "h2515", "--mount", "VC", "--policy", "cp-fixed", "--pallet",
                "low", "--h", "0", "--d", "0.5",
            ],
            "--mount",
        ),
        (
            vec![
                "plan", "--robot", "ur10", "--mount", "HC", "--policy", "cp-fixed", "--pallet",
                "low", "--h", "0", "--d", "0.5", "--box", "rack/999",
            ],
            "--box",
        ),
    ];
    for (mut args, flag) in cases {
        if args[0] == "study" {
            args.extend(["--out", out]);
        }
        let o = palletwin(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(flag), "{args:?}: {err}");
        if args.contains(&"--json") {
            // The output contract: with --json, the error as one JSON document on stdout.
            let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
            assert_eq!(v["error"]["kind"], "input", "{args:?}: {v}");
        } else {
            assert!(stdout(&o).is_empty(), "{args:?}: {}", stdout(&o));
        }
    }
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn an_interrupted_study_resumes_from_its_journal() {
    let dir = temp_dir("depal-resume");
    let full = dir.join("full");
    let o = depal(&["--threads", "1"], &full);
    assert!(o.status.success(), "{}", stderr(&o));
    let journal_name = "runs.partial-max2.csv";
    assert!(
        !full.join(journal_name).exists(),
        "the journal goes once runs.csv holds every run"
    );
    // An interrupted study: its journal holds the first run only.
    let text = std::fs::read_to_string(full.join("runs.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let resumed = dir.join("resumed");
    std::fs::create_dir_all(&resumed).unwrap();
    std::fs::write(
        resumed.join(journal_name),
        format!("{}\n{}\n", lines[0], lines[1]),
    )
    .unwrap();
    // Its box journal, the first run's boxes.
    let full_boxes = std::fs::read_to_string(full.join("boxes.csv")).unwrap();
    let first_run: Vec<&str> = full_boxes
        .lines()
        .enumerate()
        .filter(|(i, l)| *i == 0 || l.contains(",0.5,0.5,"))
        .map(|(_, l)| l)
        .collect();
    assert!(first_run.len() > 1, "{full_boxes}");
    std::fs::write(
        resumed.join("boxes.partial-max2.csv"),
        first_run.join("\n") + "\n",
    )
    .unwrap();
    let o = depal(&["--threads", "1"], &resumed);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 2 runs already done"),
        "{}",
        stderr(&o)
    );
    assert!(
        stdout(&o).contains("1 resumed from the journal"),
        "{}",
        stdout(&o)
    );
    // The journal's row is taken as it was (its wall-clock columns too), the other is run.
    let again = std::fs::read_to_string(resumed.join("runs.csv")).unwrap();
    assert_eq!(again.lines().nth(1), Some(lines[1]));
    assert_eq!(
        deterministic_columns(&full.join("runs.csv")),
        deterministic_columns(&resumed.join("runs.csv"))
    );
    assert!(!resumed.join(journal_name).exists());
    // Every box of both runs, the resumed one's from its journal.
    assert_eq!(
        std::fs::read_to_string(resumed.join("boxes.csv")).unwrap(),
        full_boxes
    );
    assert!(!resumed.join("boxes.partial-max2.csv").exists());
    // Rows of another selection are never dropped: the journal stays.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    let foreign = lines[1].replacen("ur10", "crx10ia", 1);
    std::fs::write(
        other.join(journal_name),
        format!("{}\n{foreign}\n", lines[0]),
    )
    .unwrap();
    let o = depal(&["--threads", "1"], &other);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 rows outside this selection"),
        "{}",
        stderr(&o)
    );
    let kept = std::fs::read_to_string(other.join(journal_name)).unwrap();
    assert!(
        kept.contains(&foreign) && kept.lines().count() == 4,
        "{kept}"
    );
    // A journal that is not one is an error that names it, and it is left as it was.
    let broken = "robot,mount\nur10,HC\n";
    std::fs::write(resumed.join(journal_name), broken).unwrap();
    let o = depal(&["--threads", "1"], &resumed);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(journal_name), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(resumed.join(journal_name)).unwrap(),
        broken
    );
}

#[test]
fn a_study_does_not_overwrite_the_runs_of_another_selection() {
    let out = temp_dir("depal-overwrite");
    let o = depal(&[], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut other: Vec<&str> = vec!["study", "depal"];
    other.extend(TINY);
    let d = other.iter().position(|a| *a == "--d").unwrap();
    other[d + 1] = "0.9";
    other.extend(["--out", out.to_str().unwrap()]);
    let o = palletwin(&other);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("runs.csv")).unwrap(),
        before
    );
    other.push("--force");
    let o = palletwin(&other);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(
        std::fs::read_to_string(out.join("runs.csv")).unwrap(),
        before
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// `boxes.csv` holds every box of every run: the runs' extracted boxes in order, each box's
/// failures adding up to its run's failure columns, and no journal left behind.
#[test]
fn study_depal_writes_every_box_of_every_run_beside_runs_csv() {
    let dir = temp_dir("depal-boxes");
    let o = depal(&["--threads", "2"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let runs = palletwin::depal_study::read_rows(&dir.join("runs.csv")).unwrap();
    let boxes = palletwin::depal_boxes::read_rows(&dir.join("boxes.csv")).unwrap();
    assert_eq!(runs.len(), 2);
    for run in &runs {
        let mine: Vec<_> = boxes.iter().filter(|b| b.spec() == run.spec()).collect();
        assert_eq!(
            mine.len(),
            run.boxes_total,
            "one row per box of {:?}",
            run.spec()
        );
        let mut orders: Vec<usize> = mine.iter().filter_map(|b| b.order).collect();
        orders.sort_unstable();
        assert_eq!(orders, (0..run.boxes_extracted).collect::<Vec<_>>());
        for b in &mine {
            assert_eq!(b.outcome == "extracted", b.order.is_some(), "{b:?}");
            assert_eq!(b.side.is_some(), b.order.is_some(), "{b:?}");
            assert!(b.outcome == "not_attempted" || b.attempts >= 1, "{b:?}");
        }
        let failures = |f: fn(&palletwin::depal_boxes::BoxRow) -> usize| -> usize {
            mine.iter().map(|b| f(b)).sum()
        };
        assert_eq!(
            [
                failures(|b| b.fail_no_grasp_ik),
                failures(|b| b.fail_grasp_in_collision),
                failures(|b| b.fail_approach),
                failures(|b| b.fail_retreat),
                failures(|b| b.fail_deposit),
                failures(|b| b.fail_pick),
                failures(|b| b.fail_transport),
            ],
            run.failures()
        );
        // Rows and columns within each layer start at 0.
        assert!(mine.iter().any(|b| b.row == 0) && mine.iter().any(|b| b.column == 0));
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(left.is_empty(), "journals left: {left:?}");
}
