//! End-to-end tests of the `palletwin` command line: every command, every shipped scenario, and
//! the corpus of malformed scenarios in `tests/malformed/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use robots::{RobotModel, pose_distance};
use world::RobotModelId;

/// The episodes over RTDE keep a real-time servo loop that a late client breaks (0.02 rad of
/// tracking error): they run alone, holding the write side, while the tests that load both
/// cores share the read side and still run beside one another.
static CORES: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    CORES.write().unwrap_or_else(|e| e.into_inner())
}

fn busy() -> std::sync::RwLockReadGuard<'static, ()> {
    CORES.read().unwrap_or_else(|e| e.into_inner())
}

fn palletwin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_palletwin"))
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

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn no_arguments_runs_and_records_the_default_episode() {
    let _cores = busy();
    let o = palletwin(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("scenario default seed 1: Completed"), "{out}");
    // The palletization cycle: three boxes placed, each with its Fig. 4.11 time split.
    assert_eq!(out.matches("placed source/").count(), 3, "{out}");
    assert!(!out.contains("given up"), "{out}");
    assert_eq!(out.matches("estimation ").count(), 3, "{out}");
    let rrd = repo("recordings/default.rrd");
    assert!(
        std::fs::metadata(&rrd)
            .map(|m| m.len() > 10_000)
            .unwrap_or(false)
    );
}

#[test]
fn run_writes_a_json_report_and_rejects_bad_arguments() {
    let dir = std::env::temp_dir().join(format!("palletwin-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let report = dir.join("report.json");
    let o = palletwin(&["run", "--seed", "4", "--report", report.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for key in [
        "outcome",
        "seed",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "events",
        "max_penetration_m",
    ] {
        assert!(v.get(key).is_some(), "report lacks {key}: {v}");
    }
    assert_eq!(v["outcome"], "completed");
    assert_eq!(v["seed"], 4);
    // A viewer URL nobody listens at is refused up front (a gRPC sink would hang at exit).
    let o = palletwin(&["run", "--viewer", "rerun+http://127.0.0.1:1/proxy"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing listens"), "{}", stderr(&o));
    let o = palletwin(&["run", "--max-time", "-3"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-time"));
    // A cart without its peg leaves an episode nothing to do: a clear input error.
    let no_peg = dir.join("no-peg.toml");
    std::fs::write(
        &no_peg,
        "name = \"no-peg\"\npegs = []\n[robot]\nmodel = \"ur10e\"\n[cell.cart]\nmount = \"B\"\n",
    )
    .unwrap();
    let o = palletwin(&["run", no_peg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no peg"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn robots_lists_the_six_models_with_table_1_1() {
    let o = palletwin(&["robots", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let hc20 = rows.iter().find(|r| r["id"] == "hc20dt").unwrap();
    assert_eq!(hc20["payload_kg"], 20.0);
    assert_eq!(hc20["weight_kg"], 140.0);
    assert_eq!(hc20["dof"], 6);
    let text = stdout(&palletwin(&["robots"]));
    for id in RobotModelId::ALL {
        assert!(text.contains(id.as_str()), "{text}");
    }
}

#[test]
fn fk_json_gives_the_flange_pose_in_the_mounting_frame() {
    let o = palletwin(&[
        "kin",
        "fk",
        "--robot",
        "hc20dt",
        "--joints",
        "0,0,0,0,0,0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p: Vec<f64> = serde_json::from_value(v["position"].clone()).unwrap();
    assert!((p[0] - 1.08).abs() < 1e-9 && p[1].abs() < 1e-9 && (p[2] - 1.2).abs() < 1e-9);
    let q: Vec<f64> = serde_json::from_value(v["quaternion_wxyz"].clone()).unwrap();
    assert_eq!(q.len(), 4);
    // Degrees at the edge: 90 deg == pi/2 rad.
    let a = stdout(&palletwin(&[
        "kin",
        "fk",
        "--robot",
        "ur10",
        "--joints",
        "90,0,0,0,0,0",
        "--deg",
        "--json",
    ]));
    let b = stdout(&palletwin(&[
        "kin",
        "fk",
        "--robot",
        "ur10",
        "--joints",
        "1.5707963267948966,0,0,0,0,0",
        "--json",
    ]));
    assert_eq!(a, b);
}

#[test]
fn ik_json_solutions_reproduce_the_pose_given_to_fk() {
    for (robot, q) in [
        ("ur10e", "0.3,-1.2,1.4,-1.7,-1.5,0.6"),
        ("crx10ia_l", "0.3,0.2,-0.5,0.4,-1.0,0.6"),
    ] {
        let fk = palletwin(&["kin", "fk", "--robot", robot, "--joints", q, "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&fk.stdout).unwrap();
        let p: Vec<f64> = serde_json::from_value(v["position"].clone()).unwrap();
        let r: Vec<f64> = serde_json::from_value(v["quaternion_wxyz"].clone()).unwrap();
        let pose = format!(
            "{},{},{},{},{},{},{}",
            p[0], p[1], p[2], r[0], r[1], r[2], r[3]
        );
        let ik = palletwin(&["kin", "ik", "--robot", robot, "--pose", &pose, "--json"]);
        assert!(ik.status.success(), "{}", stderr(&ik));
        let v: serde_json::Value = serde_json::from_slice(&ik.stdout).unwrap();
        let solutions: Vec<[f64; 6]> = serde_json::from_value(v["solutions"].clone()).unwrap();
        assert!(!solutions.is_empty(), "{robot}: no solution");
        let model = RobotModel::load(robot.parse().unwrap()).unwrap();
        let q: Vec<f64> = q.split(',').map(|s| s.parse().unwrap()).collect();
        let target = model.flange_pose(&q.try_into().unwrap());
        for s in &solutions {
            // JSON prints shortest round-trip floats: the pose survives to ~1e-12.
            assert!(
                pose_distance(&model.flange_pose(s), &target) < 1e-8,
                "{robot}: {s:?}"
            );
        }
    }
}

#[test]
fn bad_command_lines_exit_2_with_a_one_line_error() {
    let cases: &[&[&str]] = &[
        &["kin", "fk", "--robot", "ur5", "--joints", "0,0,0,0,0,0"],
        &["kin", "fk", "--robot", "ur10", "--joints", "0,0,0"],
        &["kin", "fk", "--robot", "ur10", "--joints", "0,0,x,0,0,0"],
        &["kin", "fk", "--robot", "ur10", "--joints", "0,0,nan,0,0,0"],
        &[
            "kin",
            "ik",
            "--robot",
            "ur10",
            "--pose",
            "0.5,0,0.5,2,0,0,0",
        ],
        &["kin", "ik", "--robot", "ur10", "--pose", "0.5,0,0.5"],
    ];
    for args in cases {
        let o = palletwin(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: --"), "{args:?}: {err}");
    }
    // clap's own usage errors also exit 2.
    assert_eq!(palletwin(&["kin", "fk"]).status.code(), Some(2));
}

#[test]
fn every_shipped_scenario_checks_and_its_resolved_form_round_trips() {
    let dir = std::env::temp_dir().join(format!("palletwin-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut count = 0;
    for entry in std::fs::read_dir(repo("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        count += 1;
        let file = path.to_str().unwrap();
        let o = palletwin(&["scenario", "check", file]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        assert!(stdout(&o).contains("ok"));
        let resolved = stdout(&palletwin(&["scenario", "show", file, "--resolved"]));
        let copy = dir.join(path.file_name().unwrap());
        std::fs::write(&copy, &resolved).unwrap();
        let again = palletwin(&["scenario", "show", copy.to_str().unwrap(), "--resolved"]);
        assert!(again.status.success(), "{file}: {}", stderr(&again));
        assert_eq!(
            stdout(&again),
            resolved,
            "{file}: resolved form is not a fixed point"
        );
        let raw = palletwin(&["scenario", "show", file]);
        assert!(raw.status.success(), "{file}");
    }
    assert!(count >= 2, "expected the shipped scenarios, found {count}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn malformed_scenarios_exit_2_with_one_line_naming_the_file() {
    let mut count = 0;
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo("tests/malformed"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    for path in files {
        count += 1;
        let bytes = std::fs::read(&path).unwrap();
        let first = bytes.split(|b| *b == b'\n').next().unwrap();
        let expect = String::from_utf8_lossy(first)
            .strip_prefix("# expect:")
            .unwrap_or_else(|| panic!("{}: first line must be `# expect: ...`", path.display()))
            .trim()
            .to_string();
        let file = path.to_str().unwrap();
        let o = palletwin(&["scenario", "check", file]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(!err.contains("panicked"), "{file}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{file}: {err}");
        assert!(err.starts_with(&format!("error: {file}")), "{file}: {err}");
        assert!(err.contains(&expect), "{file}: `{expect}` not in {err}");
        assert!(stdout(&o).is_empty(), "{file}: printed to stdout");
    }
    assert!(count >= 15, "the corpus has {count} files");
    let missing = repo("tests/malformed/does-not-exist.toml");
    let o = palletwin(&["scenario", "check", missing.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("does-not-exist.toml: cannot read"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_reader_that_closes_the_pipe_early_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_palletwin"))
        .args(["robots"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close our end before the command writes (`palletwin robots | head -0`).
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{err}");
}

#[test]
fn estimate_reads_contacts_and_rejects_bad_files() {
    let dir = std::env::temp_dir().join(format!("palletwin-est-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let outline = "[[-0.1575,-0.115],[0.1575,-0.115],[0.1575,0.115],[-0.1575,0.115]]";
    // Three contacts on a box shifted by (5, -3) mm: on the bottom edge twice and the right edge.
    let good = dir.join("good.json");
    std::fs::write(
        &good,
        format!(
            "{{\"vertices\":{outline},\"contacts\":[[-0.05,-0.118],[0.05,-0.118],[0.1625,0.02]],\"regularization\":[1e-7,1e-7,1e-7]}}"
        ),
    )
    .unwrap();
    let o = palletwin(&["estimate", "--input", good.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let d = &v["displacement"];
    assert!((d["x"].as_f64().unwrap() - 0.005).abs() < 1e-6, "{v}");
    assert!((d["y"].as_f64().unwrap() + 0.003).abs() < 1e-6, "{v}");
    assert!(d["theta"].as_f64().unwrap().abs() < 1e-6, "{v}");
    assert_eq!(v["determined"], serde_json::json!(["x", "y", "theta"]));
    for (name, body, expect) in [
        (
            "none.json",
            format!("{{\"vertices\":{outline},\"contacts\":[]}}"),
            "at least 1 contact",
        ),
        (
            "flat.json",
            "{\"vertices\":[[0,0],[1,0],[2,0],[3,0]],\"contacts\":[[0,0]]}".to_string(),
            "degenerate",
        ),
        (
            "three.json",
            "{\"vertices\":[[0,0],[1,0],[1,1]],\"contacts\":[[0,0]]}".to_string(),
            "vertices",
        ),
        (
            "typo.json",
            format!("{{\"vertices\":{outline},\"contact\":[[0,0]]}}"),
            "contact",
        ),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, body).unwrap();
        let o = palletwin(&["estimate", "--input", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn contacts_lists_the_configurations_and_plans_one() {
    let o = palletwin(&["contacts"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("| p12 |") && out.contains("| M24 |"), "{out}");
    let o = palletwin(&["contacts", "--config", "M22", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let collides = v["actions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["action"] == "collide")
        .count();
    assert_eq!(collides, 6);
    assert!(v["duration"].as_f64().unwrap() > 0.0);
    for args in [
        &["contacts", "--config", "M25"][..],
        &["contacts", "--points", "0,3"][..],
        &["contacts", "--config", "M1", "--points", "1"][..],
    ] {
        let o = palletwin(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert_eq!(stderr(&o).trim_end().lines().count(), 1, "{args:?}");
    }
}

#[test]
fn run_with_a_contact_plan_estimates_the_grasp_offset() {
    let _cores = busy();
    let o = palletwin(&["run", "--contacts", "M8", "--seed", "3", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let e = &v["estimation"];
    assert_eq!(e["configuration"], "M8");
    assert_eq!(e["contacts"].as_array().unwrap().len(), 3);
    assert_eq!(e["determined"], serde_json::json!(["x", "y", "theta"]));
    assert!(e["error_xy_m"].as_f64().unwrap() < 2e-3, "{e}");
    let o = palletwin(&["run", "--contacts", "M99"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--contacts"), "{}", stderr(&o));
}

#[test]
fn the_estimation_study_writes_its_tables() {
    let _cores = busy();
    let dir = std::env::temp_dir().join(format!("palletwin-study-{}", std::process::id()));
    let out = dir.join("tables.md");
    let o = palletwin(&[
        "study",
        "estimation",
        "--trials",
        "1",
        "--configs",
        "M8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("Table 4.1") && text.contains("| M8 |"),
        "{text}"
    );
    assert!(
        text.contains("/ 5.30"),
        "the thesis' M8 E-DET figure beside the twin's: {text}"
    );
    // Two shards of the same trials, merged with --from: the same tables.
    let mut files = Vec::new();
    for k in ["1/2", "2/2"] {
        let export = dir.join(format!("shard{}", &k[..1]));
        let o = palletwin(&[
            "study",
            "estimation",
            "--trials",
            "1",
            "--configs",
            "M8",
            "--shard",
            k,
            "--export",
            export.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let jsonl = export.join("trials.jsonl");
        assert_eq!(std::fs::read_to_string(&jsonl).unwrap().lines().count(), 2);
        assert!(export.join("study.json").exists());
        files.push(jsonl.to_str().unwrap().to_string());
    }
    // Shard 1 killed after its first trial, with half a line written, then run again: it
    // resumes from the journal and ends with the same trials.
    let killed = dir.join("killed");
    std::fs::create_dir_all(&killed).unwrap();
    let done = std::fs::read_to_string(&files[0]).unwrap();
    let first = done.lines().next().unwrap();
    std::fs::write(
        killed.join("trials.partial.jsonl"),
        format!("{first}\n{}", &first[..first.len() / 2]),
    )
    .unwrap();
    let o = palletwin(&[
        "study",
        "estimation",
        "--trials",
        "1",
        "--configs",
        "M8",
        "--shard",
        "1/2",
        "--export",
        killed.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 2 trials already done"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(killed.join("trials.jsonl")).unwrap(),
        done
    );
    assert!(!killed.join("trials.partial.jsonl").exists());
    let merged = dir.join("merged.md");
    let o = palletwin(&[
        "study",
        "estimation",
        "--from",
        &files.join(","),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), text);
    let o = palletwin(&[
        "study",
        "estimation",
        "--from",
        &format!("{},{}", files[0], files[0]),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is also in"), "{}", stderr(&o));
    let o = palletwin(&["study", "estimation", "--configs", "M8", "--shard", "1/2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--export"), "{}", stderr(&o));
    let o = palletwin(&["study", "estimation", "--configs", "M0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// docs/results/chapter4.md's tables are what the committed raw data gives: Tables 4.1 and 4.2
/// from `chapter4/estimation/trials.jsonl` (written with --no-wrench: no wrench windows), Table
/// 4.3 from `chapter4/cycle/cycles.jsonl`; nothing is simulated.
#[test]
fn chapter4s_tables_come_from_its_committed_raw_data() {
    let doc = std::fs::read_to_string(repo("docs/results/chapter4.md")).unwrap();
    let trials = repo("docs/results/chapter4/estimation/trials.jsonl");
    let text = std::fs::read_to_string(&trials).unwrap();
    assert_eq!(
        text.lines().count(),
        24 * 4 * 10,
        "24 configurations x 4 modes x 10 trials"
    );
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert!(
        first["contacts"][0]["wrench"]["time"]
            .as_array()
            .is_some_and(|t| t.is_empty()),
        "written without the wrench windows: {first}"
    );
    for (study, file) in [
        ("estimation", trials),
        ("cycle", repo("docs/results/chapter4/cycle/cycles.jsonl")),
    ] {
        let o = palletwin(&["study", study, "--from", file.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let tables = String::from_utf8_lossy(&o.stdout).into_owned();
        let rows: Vec<&str> = tables.lines().filter(|l| l.starts_with("| M")).collect();
        assert!(rows.len() >= 8, "{tables}");
        for row in rows {
            assert!(
                doc.contains(row),
                "chapter4.md lacks `{row}` of {}",
                file.display()
            );
        }
    }
}

#[test]
fn the_estimation_study_plots_and_exports_its_trials() {
    let _cores = busy();
    let dir = std::env::temp_dir().join(format!("palletwin-study-data-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("tables.md");
    let export = dir.join("data");
    let o = palletwin(&[
        "study",
        "estimation",
        "--trials",
        "1",
        "--configs",
        "M2,M8",
        "--out",
        out.to_str().unwrap(),
        "--export",
        export.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // With --out and no --plot, the plot lands beside the tables.
    let png = std::fs::read(dir.join("tables.png")).expect("the plot beside --out");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    assert!(
        (10_000..5_000_000).contains(&png.len()),
        "{} bytes",
        png.len()
    );
    // Width and height from the IHDR chunk: two panels side by side.
    let be = |i: usize| u32::from_be_bytes(png[i..i + 4].try_into().unwrap());
    assert!(be(16) > be(20) && be(20) >= 400, "{} x {}", be(16), be(20));

    let text = std::fs::read_to_string(export.join("trials.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object a line"))
        .collect();
    assert_eq!(lines.len(), 2 * 4, "2 configurations x 4 modes x 1 trial");
    let mut completed = 0;
    for v in &lines {
        for key in [
            "configuration",
            "mode",
            "seed",
            "box_size",
            "shrink",
            "truth",
            "contacts",
            "estimate",
            "error_xy_m",
            "error_theta_rad",
            "failure",
        ] {
            assert!(v.get(key).is_some(), "line lacks {key}: {v}");
        }
        if !v["failure"].is_null() {
            continue;
        }
        completed += 1;
        let n = if v["configuration"] == "M2" { 1 } else { 3 };
        let contacts = v["contacts"].as_array().unwrap();
        assert_eq!(contacts.len(), n, "{v}");
        assert_eq!(v["estimate"].as_array().unwrap().len(), 3);
        assert!(v["error_xy_m"].as_f64().unwrap() >= 0.0, "{v}");
        for c in contacts {
            assert_eq!(c["point"].as_array().unwrap().len(), 2);
            let t = c["time"].as_f64().unwrap();
            let w = &c["wrench"];
            let times = w["time"].as_array().unwrap();
            // 0.3 s before to 0.1 s after the detection at 500 Hz.
            assert_eq!(times.len(), 201, "{c}");
            assert_eq!(w["force"].as_array().unwrap().len(), times.len());
            assert_eq!(w["torque"].as_array().unwrap().len(), times.len());
            assert_eq!(w["force"][0].as_array().unwrap().len(), 3);
            let first = times[0].as_f64().unwrap();
            let last = times[times.len() - 1].as_f64().unwrap();
            assert!((t - first - 0.3).abs() < 1e-6 && (last - t - 0.1).abs() < 1e-6);
            // The push shows in the window: the torque near the detection passes the threshold.
            let peak = w["torque"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x[0].as_f64().unwrap().hypot(x[1].as_f64().unwrap()))
                .fold(0.0, f64::max);
            assert!(peak > 0.5, "peak horizontal torque {peak} N m");
        }
    }
    // All 8 complete today; a failed pick or a missed point leaves a line with its reason.
    assert!(completed > 0, "no trial completed: {text}");
    // Paired trials: in each mode M2 and M8 ran the same trial, the same seed and the same
    // grasp offset in the gripper.
    for mode in ["e-det", "h-det", "e-man", "h-man"] {
        let of = |config: &str| {
            lines
                .iter()
                .find(|v| v["configuration"] == config && v["mode"] == mode)
                .unwrap_or_else(|| panic!("no {config} {mode} line"))
        };
        let (a, b) = (of("M2"), of("M8"));
        assert_eq!(a["seed"], b["seed"], "{mode}");
        if !a["truth"].is_null() && !b["truth"].is_null() {
            for k in 0..3 {
                let (x, y) = (
                    a["truth"][k].as_f64().unwrap(),
                    b["truth"][k].as_f64().unwrap(),
                );
                assert!(
                    (x - y).abs() < 1e-4,
                    "{mode}: truth {} against {}",
                    a["truth"],
                    b["truth"]
                );
            }
        }
    }

    // Unwritable paths fail up front with one line and exit 2: a parent that is a file.
    let file = dir.join("a-file");
    std::fs::write(&file, "").unwrap();
    let cases = [
        ("--plot", file.join("plot.png")),
        ("--export", file.join("data")),
        ("--export", file.clone()),
    ];
    for (flag, path) in cases {
        let o = palletwin(&[
            "study",
            "estimation",
            "--configs",
            "M2",
            flag,
            path.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag} {}: {err}", path.display());
        assert!(
            err.starts_with(&format!("error: {flag} ")) && err.trim_end().lines().count() == 1,
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let o = palletwin(&[
        "study",
        "estimation",
        "--configs",
        "M2",
        "--plot",
        "/tmp/x.jpg",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(".png"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_palletization_cycle_places_boxes_corrected_by_the_estimate_with_planned_transfers() {
    let _cores = busy();
    let dir = std::env::temp_dir().join(format!("palletwin-cycle-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("h-man.toml");
    let text = std::fs::read_to_string(repo("scenarios/default.toml")).unwrap();
    std::fs::write(
        &scenario,
        format!("{text}\n[grasp_offset]\nmode = \"h-man\"\n"),
    )
    .unwrap();
    let o = palletwin(&[
        "run",
        scenario.to_str().unwrap(),
        "--palletize",
        "--seed",
        "2",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["outcome"], "completed");
    let events = v["events"].as_array().unwrap();
    assert!(
        !events.iter().any(|e| e["kind"] == "protective_stop"),
        "{events:?}"
    );
    // Manual (H-MAN) offsets, the first box held 28 mm and 12.4 deg off (seed 2, the widened
    // draws): its three contacts (M8) lie on three sides, one near a corner. Every box is put
    // down within 5 mm / 2 deg of its target: 1.50 / 0.64 / 1.83 mm and 0.69 / 0.17 / 0.80 deg
    // (2026-12-25; the twin's M8 averages 0.5 deg in E-MAN and 1.7 deg in H-MAN, Table 4.2;
    // an earlier widening put the first at 1.14 deg). Before the nearest-edge association was
    // fixed, a 40 mm error lost box 2.
    let placements = v["placements"].as_array().unwrap();
    assert_eq!(placements.len(), 3);
    for p in placements {
        assert!(p["failure"].is_null(), "{p}");
        assert!(p["error_xy_m"].as_f64().unwrap() < 5e-3, "{p}");
        assert!(
            p["error_theta_rad"].as_f64().unwrap() < 2f64.to_radians(),
            "{p}"
        );
    }
    // Fig. 4.11 split: planning measured (the transfers are planned), detection not modelled.
    let timing = v["cycle_timing"].as_array().unwrap();
    assert_eq!(timing.len(), 3);
    for t in timing {
        assert!(t["detection_s"].is_null(), "{t}");
        assert!(t["planning_s"].as_f64().unwrap() > 0.0, "{t}");
    }
    let phases: Vec<&str> = v["phases"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p[1].as_str())
        .collect();
    for planned in ["box 0: ToPick", "box 1: ToPeg", "box 2: ToPlace"] {
        assert!(phases.contains(&planned), "{phases:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Start `palletwin serve [scenario] --speedup S` on free ports with a report and a
/// recording, run `palletwin run [scenario] --robot ... --json` against it, shut the server
/// down by its dashboard; the client's output, the server's report and its recording's size.
fn serve_and_run(scenario: Option<&str>, speedup: &str) -> (Output, serde_json::Value, u64) {
    use std::io::{BufRead, BufReader, Read, Write};
    let tag = format!(
        "{}-{}",
        std::process::id(),
        scenario.map_or("default", |s| { s.rsplit('/').next().unwrap_or(s) })
    );
    let report = std::env::temp_dir().join(format!("palletwin-serve-{tag}.json"));
    let rrd = std::env::temp_dir().join(format!("palletwin-serve-{tag}.rrd"));
    let mut args = vec!["serve"];
    args.extend(scenario);
    args.extend(["--rtde-port", "0", "--speedup", speedup, "--report"]);
    // Free ports picked by the OS (several test runs may share the machine), read back from
    // the server's banner line.
    let mut server = Command::new(env!("CARGO_BIN_EXE_palletwin"))
        .args(&args)
        .arg(&report)
        .arg("--record")
        .arg(&rrd)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start palletwin serve");
    let mut log = BufReader::new(server.stderr.take().unwrap());
    let mut banner = String::new();
    log.read_line(&mut banner).unwrap();
    let port_after = |word: &str| -> u16 {
        let rest = banner
            .split(word)
            .nth(1)
            .unwrap_or_else(|| panic!("{banner}"));
        rest.trim_start()
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("{banner}"))
    };
    let (rtde, dashboard, script) = (
        port_after("RTDE"),
        port_after("dashboard"),
        port_after("script"),
    );
    let url = format!("rtde://127.0.0.1:{rtde}?dashboard={dashboard}&script={script}");
    let mut run = vec!["run"];
    run.extend(scenario);
    run.extend(["--robot", &url, "--json"]);
    let o = palletwin(&run);
    // Stop the server whatever happened, the way an operator would: the dashboard's shutdown.
    let mut d = std::net::TcpStream::connect(("127.0.0.1", dashboard)).unwrap();
    let mut r = BufReader::new(d.try_clone().unwrap());
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "Connected: Universal Robots Dashboard Server");
    writeln!(d, "shutdown").unwrap();
    line.clear();
    r.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "Shutting down");
    let mut rest = String::new();
    let _ = log.read_to_string(&mut rest);
    let served = server.wait().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(served.success(), "{banner}{rest}");
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let _ = std::fs::remove_file(&report);
    let recorded = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&rrd);
    (o, truth, recorded)
}

#[test]
fn run_drives_palletwin_serve_over_rtde() {
    let _alone = alone();
    // Real time (speedup 1): the planned transfers are followed with speedj, and at 2x a
    // client late by a period under the parallel tests' load drifted past the follower's
    // 0.02 rad tracking limit (twice in four runs).
    let (o, truth, recorded) = serve_and_run(None, "1");
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["outcome"], "completed");
    assert!(j["probe"]["torque"].as_f64().unwrap() >= 1.0);
    // The server side recorded the ground truth of the whole session.
    assert!(recorded > 100_000, "{recorded} bytes recorded");
    let events = truth["events"].as_array().unwrap();
    assert!(events.iter().any(|e| e["kind"] == "grasp"), "{events:?}");
    assert_eq!(truth["boxes"].as_array().unwrap().len(), 3);
}

#[test]
fn a_tamp_plan_runs_over_rtde_and_the_server_judges_its_goal() {
    let _alone = alone();
    let (o, truth, _) = serve_and_run(Some("scenarios/tamp/culprit.toml"), "1");
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["outcome"], "completed", "{j}");
    // The client has no ground truth: the goal is the server's to judge.
    assert!(j["goal_satisfied"].is_null(), "{j}");
    assert!(
        j["actions"]
            .as_array()
            .is_some_and(|a| a.len() == 4 && a.iter().all(|a| a["executed"] == true)),
        "{j}"
    );
    assert_eq!(truth["goal_satisfied"], true, "{truth}");
    assert_eq!(truth["goals"][0]["object"], "O1", "{truth}");
}

#[test]
fn rtde_runs_reject_bad_addresses_and_missing_servers_clearly() {
    let o = palletwin(&["run", "--robot", "tcp://127.0.0.1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--robot: robot `tcp://127.0.0.1` is not an rtde:// address"),
        "{}",
        stderr(&o)
    );
    let o = palletwin(&["run", "--robot", "rtde://127.0.0.1:43004"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("127.0.0.1:43004") && e.contains("cannot connect"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    let o = palletwin(&[
        "run",
        "--robot",
        "rtde://127.0.0.1:42999",
        "--record",
        "x.rrd",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("palletwin serve"), "{}", stderr(&o));
    let o = palletwin(&["serve", "--speedup", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--speedup 0"), "{}", stderr(&o));
    let o = palletwin(&["bench", "rtde", "--seconds", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = palletwin(&["bench", "plan", "--rounds", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--rounds"), "{}", stderr(&o));
    let o = palletwin(&["study", "depal", "--edges", "sideways"]);
    assert_eq!(o.status.code(), Some(2));
    let o = palletwin(&["bench", "settle", "--interval", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--interval 0"), "{}", stderr(&o));
}

/// The scene of the MuJoCo side by side: what palletwin simulated, written for the other
/// engine, and the front row of the top layer taken away on schedule.
#[test]
fn bench_settle_takes_the_top_row_away_and_writes_its_scene() {
    let _cores = busy();
    let scene = std::env::temp_dir().join(format!("palletwin-settle-{}.json", std::process::id()));
    let o = palletwin(&[
        "bench",
        "settle",
        "--settle",
        "0.1",
        "--interval",
        "0.02",
        "--rest",
        "0.1",
        "--no-sleep",
        "--scene-out",
        scene.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&scene).unwrap()).unwrap();
    let _ = std::fs::remove_file(&scene);
    assert_eq!(report["boxes"], 168);
    let removed = report["removed"].as_array().unwrap();
    assert_eq!(removed.len(), 7, "a row of the 4 x 7 layer");
    let boxes = written["boxes"].as_array().unwrap();
    assert_eq!(boxes.len(), 168);
    let z = |name: &serde_json::Value| {
        boxes.iter().find(|b| &b["name"] == name).unwrap()["pose"]["pos"][2]
            .as_f64()
            .unwrap()
    };
    let top = boxes
        .iter()
        .map(|b| b["pose"]["pos"][2].as_f64().unwrap())
        .fold(f64::MIN, f64::max);
    assert!(
        removed.iter().all(|n| (z(n) - top).abs() < 1e-6),
        "all from the top layer"
    );
    assert_eq!(written["schedule"]["removal"].as_array().unwrap().len(), 7);
    assert!((written["timestep_s"].as_f64().unwrap() - 0.002).abs() < 1e-12);
    let phases = report["phases"].as_array().unwrap();
    let simulated: f64 = phases.iter().map(|p| p["sim_s"].as_f64().unwrap()).sum();
    assert!(
        (simulated - (0.1 + 7.0 * 0.02 + 0.1)).abs() < 1e-9,
        "{simulated}"
    );
    // Every box dynamic: the stack settles into its contacts, by less than a millimetre.
    let sink = report["sink_max_m"].as_f64().unwrap();
    assert!(sink > 0.0 && sink < 1e-3, "{sink}");
}

#[test]
fn the_cycle_study_writes_table_4_3() {
    let _cores = busy();
    let out = std::env::temp_dir().join(format!("palletwin-t43-{}.md", std::process::id()));
    let o = palletwin(&[
        "study",
        "cycle",
        "--configs",
        "m2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = std::fs::read_to_string(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    // Fig. 4.11's split beside the table.
    let png = std::fs::read(out.with_extension("png")).expect("the plot beside --out");
    let _ = std::fs::remove_file(out.with_extension("png"));
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 5_000,
        "not a plot"
    );
    let row = table
        .lines()
        .find(|l| l.starts_with("| M2 |"))
        .unwrap_or_else(|| panic!("{table}"));
    // Cycle, detection and estimation time per box, twin / thesis, and all three boxes placed.
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    let cycle: f64 = cells[3].split(" / ").next().unwrap().parse().unwrap();
    let detection: f64 = cells[4].parse().unwrap();
    let estimation: f64 = cells[5].split(" / ").next().unwrap().parse().unwrap();
    assert!(cycle > estimation + detection && estimation > 1.0, "{row}");
    assert!(detection > 0.2, "the cycle looks first: {row}");
    assert!(
        cells[3].ends_with("/ 33.34") && cells[5].ends_with("/ 2.58"),
        "{row}"
    );
    assert_eq!(cells[7], "3 of 3", "{row}");
    // The same configuration as shard 2 of 2 of "M3,M2", merged with --from: the same row
    // (shard 1, M3, is left out of the merge: --from takes the shards given).
    let dir = std::env::temp_dir().join(format!("palletwin-t43-shards-{}", std::process::id()));
    let export = dir.join("shard2");
    let o = palletwin(&[
        "study",
        "cycle",
        "--configs",
        "m3,m2",
        "--shard",
        "2/2",
        "--export",
        export.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(export.join("study.json").exists());
    let jsonl = export.join("cycles.jsonl");
    let o = palletwin(&["study", "cycle", "--from", jsonl.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let merged = String::from_utf8_lossy(&o.stdout).into_owned();
    // The cycle and detection times hold wall-clock planning and detection: compare the rest.
    let simulated = |l: &str| {
        let c: Vec<&str> = l.split('|').map(str::trim).collect();
        [c[1], c[2], c[5], c[6], c[7]].join("|")
    };
    assert!(
        merged
            .lines()
            .any(|l| l.starts_with("| M2 |") && simulated(l) == simulated(row)),
        "{row}\n{merged}"
    );
    let twice = format!("{},{}", jsonl.display(), jsonl.display());
    let o = palletwin(&["study", "cycle", "--from", &twice]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("also in"), "{}", stderr(&o));
    let o = palletwin(&["study", "cycle", "--shard", "1/2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--export"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
    let o = palletwin(&["study", "cycle", "--configs", "M5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--configs: `M5`"), "{}", stderr(&o));
}

#[test]
fn tamp_solve_prints_a_validated_plan_and_names_bad_fields() {
    let _cores = busy();
    let file = repo("scenarios/tamp/transfer1.toml");
    let o = palletwin(&[
        "tamp",
        "solve",
        file.to_str().unwrap(),
        "--seed",
        "3",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["solved"], true, "{v}");
    assert_eq!(v["valid"], true, "{v}");
    assert!(v["planning_time_s"].as_f64().unwrap() > 0.0);
    assert!(v["configurations"].as_u64().unwrap() > 1);
    assert!(v["symbolic_states"].as_u64().unwrap() >= 7);
    let actions = v["actions"].as_array().unwrap();
    assert_eq!(actions.len(), 6);
    assert_eq!(actions[0]["kind"], "pick");
    assert!(actions[0]["path"].as_array().unwrap().len() >= 2);
    // Text output names the actions and the validator's verdict, for every planner.
    for planner in ["protamp", "tm-rrt", "planet"] {
        let text = stdout(&palletwin(&[
            "tamp",
            "solve",
            file.to_str().unwrap(),
            "--seed",
            "3",
            "--planner",
            planner,
        ]));
        assert!(
            text.contains("validated") && text.contains("place(O3"),
            "{planner}: {text}"
        );
    }
    // A bad field: one line naming the file, the field and the fix; exit 2.
    let dir = std::env::temp_dir().join(format!("palletwin-tamp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let src = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&bad, src.replace("grasps = [\"top\"]", "grasps = []")).unwrap();
    let o = palletwin(&["tamp", "solve", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("bad.toml") && err.contains("object[0].grasps") && err.contains("fix:"),
        "{err}"
    );
    let o = palletwin(&[
        "tamp",
        "solve",
        file.to_str().unwrap(),
        "--planner",
        "planet",
        "--unlimited",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("finite symbolic space"),
        "{}",
        stderr(&o)
    );
    let o = palletwin(&["tamp", "solve", file.to_str().unwrap(), "--time-limit", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--time-limit"));
    let o = palletwin(&[
        "tamp",
        "solve",
        file.to_str().unwrap(),
        "--task-memory",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--task-memory") && stderr(&o).contains("gigabytes"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `study tamp` on Transfer 1 (PROTAMP-RRT and Planet, 2 runs each) and the 2-box scaling
/// task (1 run per task planner), 60 s a run, 2 threads, with `extra` flags, into `out`.
fn small_tamp_study(extra: &[&str], out: &Path) -> Output {
    let mut args = vec![
        "study",
        "tamp",
        "--experiments",
        "compare,scaling",
        "--tasks",
        "transfer1",
        "--planners",
        "protamp,planet",
        "--objects",
        "2",
        "--runs",
        "2",
        "--grid-runs",
        "1",
        "--time-limit",
        "60",
        "--threads",
        "2",
    ];
    args.extend(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    palletwin(&args)
}

#[test]
fn study_tamp_writes_runs_tables_and_figures_and_names_bad_flags() {
    let _cores = busy();
    let dir = std::env::temp_dir().join(format!("palletwin-study-tamp-{}", std::process::id()));
    let o = small_tamp_study(&[], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    // No terminal here, so the progress bar is hidden and progress comes as lines.
    assert!(
        stderr(&o).contains("study tamp: 6/6 runs"),
        "{}",
        stderr(&o)
    );
    let rows = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    // 2 planners x 2 runs, and 2 task planners x 1 run of the 2-box Transfer 2.
    assert_eq!(rows.lines().count(), 1 + 4 + 2, "{rows}");
    assert!(rows.lines().skip(1).all(|l| l.contains(",true,")), "{rows}");
    let tables = std::fs::read_to_string(dir.join("tables.md")).unwrap();
    assert!(
        tables.contains("| transfer1 | planet | - | - | - | 2 | 100 % |"),
        "{tables}"
    );
    assert!(
        tables.contains("| transfer2 | protamp | best-first | - | 2 | 1 | 100 % |"),
        "{tables}"
    );
    for f in [
        "fig2_10.png",
        "fig2_11.png",
        "fig2_14.png",
        "fig2_15.png",
        "fig2_15_by_boxes.png",
    ] {
        let png = std::fs::read(dir.join(f)).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{f}");
    }
    // Two shards, merged with --from: the same runs, each once (wall-clock columns aside).
    let runs = |path: &std::path::Path| {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let keep: Vec<usize> = (0..header.len())
            .filter(|&i| !header[i].contains("time") || header[i] == "time_limit_s")
            .collect();
        let mut rows: Vec<String> = lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
            })
            .collect();
        rows.sort();
        rows
    };
    let whole = runs(&dir.join("runs.csv"));
    let mut shards = Vec::new();
    for k in ["1/2", "2/2"] {
        let out = dir.join(format!("shard{}", &k[..1]));
        let o = small_tamp_study(&["--shard", k], &out);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(out.join("study.json").exists());
        shards.push(out.join("runs.csv"));
    }
    // Shard 1 killed after its first run (half the next line written), run again: it resumes
    // from its journal and gives the same runs.
    let killed = dir.join("killed");
    std::fs::create_dir_all(&killed).unwrap();
    let first = &palletwin::tamp_study::read_rows(&shards[0]).unwrap()[0];
    let line = serde_json::to_string(first).unwrap();
    std::fs::write(
        killed.join("runs.partial.jsonl"),
        format!("{line}\n{}", &line[..line.len() / 2]),
    )
    .unwrap();
    let o = small_tamp_study(&["--shard", "1/2"], &killed);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 3 runs already done"),
        "{}",
        stderr(&o)
    );
    assert_eq!(runs(&killed.join("runs.csv")), runs(&shards[0]));
    assert!(!killed.join("runs.partial.jsonl").exists());
    let (a, b) = (shards[0].to_str().unwrap(), shards[1].to_str().unwrap());
    let merged = dir.join("merged");
    let o = palletwin(&[
        "study",
        "tamp",
        "--from",
        &format!("{a},{b}"),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(runs(&merged.join("runs.csv")), whole);
    let o = palletwin(&[
        "study",
        "tamp",
        "--from",
        &format!("{a},{a}"),
        "--out",
        dir.join("twice").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is also in"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).ok();
    let o = palletwin(&["study", "tamp", "--tasks", "tranfser1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--tasks: `tranfser1`"),
        "{}",
        stderr(&o)
    );
    let o = palletwin(&["study", "tamp", "--objects", "9"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--objects"), "{}", stderr(&o));
}

#[test]
fn run_on_a_rack_cell_depalletizes_with_planned_motions_and_records_the_plans() {
    let _cores = busy();
    let dir = std::env::temp_dir().join(format!("palletwin-depal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let report = dir.join("report.json");
    let rrd = dir.join("depal.rrd");
    let o = palletwin(&[
        "run",
        "scenarios/bench-high-pallet.toml",
        "--max-boxes",
        "1",
        "--report",
        report.to_str().unwrap(),
        "--record",
        rrd.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("depalletization: 1 of 168 boxes delivered"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for key in [
        "boxes_total",
        "boxes_delivered",
        "boxes_dropped",
        "boxes_knocked",
        "unplanned_contacts",
        "boxes",
    ] {
        assert!(v.get(key).is_some(), "no `{key}` in {v}");
    }
    assert_eq!(v["boxes_total"], 168);
    assert_eq!(v["unplanned_contacts"], 0);
    let boxes = v["boxes"].as_array().unwrap();
    assert_eq!(boxes.len(), 168);
    let delivered: Vec<_> = boxes
        .iter()
        .filter(|b| b["outcome"] == "delivered")
        .collect();
    assert_eq!(delivered.len(), 1, "{v}");
    assert!(delivered[0]["planning_time_s"].as_f64().unwrap() > 0.0);
    assert!(delivered[0]["sim_time_s"].as_f64().unwrap() > 1.0);
    assert!(
        std::fs::metadata(&rrd)
            .map(|m| m.len() > 10_000)
            .unwrap_or(false)
    );

    // A rack cell without a collision-free ready pose: the job cannot run (exit 1, one line).
    let cell = dir.join("no-ready-pose.toml");
    std::fs::write(
        &cell,
        "name = \"no-ready-pose\"\nseed = 1\n[robot]\nmodel = \"ur10\"\n[cell.rack]\n\
         pallet = \"low\"\nmount = \"VC\"\npolicy = \"cp-fixed\"\nh = 0.0\nd = 0.1\n",
    )
    .unwrap();
    let o = palletwin(&["run", cell.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no collision-free ready pose"),
        "{}",
        stderr(&o)
    );
    assert_eq!(stderr(&o).trim().lines().count(), 1, "{}", stderr(&o));

    // --max-boxes is for rack cells, and at least 1.
    let o = palletwin(&["run", "--max-boxes", "2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-boxes"), "{}", stderr(&o));
    let o = palletwin(&["run", "scenarios/rack-low.toml", "--max-boxes", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// The scenario files under `dir` (recursively), sorted.
fn scenario_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(scenario_files(&path));
        } else if path.extension().is_some_and(|e| e == "toml") {
            files.push(path);
        }
    }
    files.sort();
    files
}

/// Every file in `scenarios/` runs from the CLI and does its job: a cart cell's episode
/// completes, a rack cell delivers its first two boxes (the whole pallets are
/// measured in docs/results/chapter1-physics.md), a TAMP problem is solved and executed in
/// physics and its goal holds in the twin's final state.
#[test]
fn every_shipped_scenario_runs_and_does_its_job() {
    let _cores = busy();
    let files = scenario_files(&repo("scenarios"));
    assert!(files.len() >= 20, "{files:?}");
    for path in files {
        let file = path
            .strip_prefix(repo(""))
            .unwrap()
            .to_str()
            .unwrap()
            .to_string();
        let text = std::fs::read_to_string(&path).unwrap();
        let tamp = text.contains("[[object]]");
        let rack = text.contains("[cell.rack]");
        let mut args = vec!["run", file.as_str()];
        if rack {
            args.extend(["--max-boxes", "2"]);
        }
        let o = palletwin(&args);
        let out = stdout(&o);
        assert!(o.status.success(), "{file}: {}\n{out}", stderr(&o));
        assert!(out.contains(": Completed after"), "{file}: {out}");
        if tamp {
            assert!(out.contains("goal satisfied: true"), "{file}: {out}");
        } else if rack {
            assert!(out.contains("depalletization: 2 of "), "{file}: {out}");
            assert!(out.contains("unplanned arm contacts: 0"), "{file}: {out}");
        } else {
            // A cart cell runs its own episode (the cycle, or a peg contact).
            assert!(!out.contains("given up"), "{file}: {out}");
        }
    }
}

#[test]
fn the_compliance_fit_matches_its_inputs_and_predicts_the_heavy_box() {
    let _cores = busy();
    let o = palletwin(&["calibrate", "--fit-compliance", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let fit: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(fit["reached"], serde_json::json!([true, true]), "{fit}");
    let pushes = fit["calibration"]["pushes"].as_array().unwrap();
    assert_eq!(pushes.len(), 4, "{fit}");
    let depth = |mass: f64, face: &str| {
        pushes
            .iter()
            .find(|p| (p["mass"].as_f64().unwrap() - mass).abs() < 1e-9 && p["face"] == face)
            .and_then(|p| p["depth"].as_f64())
            .unwrap()
    };
    // The inputs: the empty box's thesis f_x (short side) and f_y (long side), within 1 mm.
    assert!((depth(0.25, "short_side") - 6.5e-3).abs() < 1e-3, "{fit}");
    assert!((depth(0.25, "long_side") - 5.5e-3).abs() < 1e-3, "{fit}");
    // The output: the heavy box tilts further before its 3 N m threshold.
    for face in ["short_side", "long_side"] {
        assert!(depth(1.6, face) > depth(0.25, face), "{fit}");
    }
    // The committed PXT stiffness is the fit's (sim::suction::GraspStiffness::for_gripper).
    let k: Vec<f64> = fit["stiffness"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (k[0] - 4.7).abs() < 0.3 && (k[1] - 3.0).abs() < 0.3,
        "{k:?}"
    );
}
