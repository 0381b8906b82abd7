//! The dependency rules of design/architecture.md, checked so they stay true: `world` and `rtde`
//! depend on no workspace crate, `robots` only on `world` and `rtde`, `plan` only on `world` and
//! `robots`, `control` on `plan` and `robots` but never on `sim`, and urdf-rs stays private to
//! one module.

use std::path::Path;

fn manifest_deps(crate_dir: &str) -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(crate_dir)
        .join("Cargo.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let doc: toml::Table = text.parse().unwrap();
    ["dependencies", "build-dependencies"]
        .iter()
        .filter_map(|section| doc.get(*section).and_then(|d| d.as_table()))
        .flat_map(|t| t.keys().cloned())
        .collect()
}

const WORKSPACE_CRATES: [&str; 7] = [
    "world",
    "rtde",
    "robots",
    "plan",
    "control",
    "sim",
    "palletwin",
];

#[test]
fn world_depends_on_no_workspace_crate() {
    let deps = manifest_deps("world");
    for c in WORKSPACE_CRATES {
        assert!(!deps.iter().any(|d| d == c), "world depends on {c}");
    }
}

#[test]
fn the_protocol_crate_depends_on_no_workspace_crate() {
    let deps = manifest_deps("rtde");
    for c in WORKSPACE_CRATES {
        assert!(!deps.iter().any(|d| d == c), "rtde depends on {c}");
    }
}

#[test]
fn robots_depends_only_on_world_and_rtde() {
    let deps = manifest_deps("robots");
    for c in WORKSPACE_CRATES
        .iter()
        .filter(|c| **c != "world" && **c != "rtde")
    {
        assert!(!deps.iter().any(|d| d == c), "robots depends on {c}");
    }
}

#[test]
fn plan_depends_only_on_world_and_robots() {
    let deps = manifest_deps("plan");
    assert!(deps.iter().any(|d| d == "world") && deps.iter().any(|d| d == "robots"));
    for c in WORKSPACE_CRATES
        .iter()
        .filter(|c| **c != "world" && **c != "robots")
    {
        assert!(!deps.iter().any(|d| d == c), "plan depends on {c}");
    }
}

#[test]
fn control_depends_on_plan_but_never_on_sim() {
    // The same controllers drive the twin and the real arm: control sees `Robot`, never the
    // Rapier twin.
    let deps = manifest_deps("control");
    assert!(deps.iter().any(|d| d == "plan") && deps.iter().any(|d| d == "robots"));
    for c in ["sim", "palletwin", "rtde"] {
        assert!(!deps.iter().any(|d| d == c), "control depends on {c}");
    }
}

fn rust_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out
}

#[test]
fn urdf_rs_is_used_only_by_the_urdf_module() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/src");
    for path in rust_files(&src) {
        let text = std::fs::read_to_string(&path).unwrap();
        if path.file_name().unwrap() != "urdf.rs" {
            assert!(!text.contains("urdf_rs"), "{} uses urdf_rs", path.display());
        }
    }
}

#[test]
fn sim_and_control_stay_apart() {
    let sim = manifest_deps("sim");
    let control = manifest_deps("control");
    assert!(
        !sim.iter().any(|d| d == "control" || d == "plan"),
        "sim: {sim:?}"
    );
    assert!(!control.iter().any(|d| d == "sim"), "control: {control:?}");
}

#[test]
fn only_sim_sees_rapier_and_only_the_root_sees_rerun() {
    // plan uses parry3d-f64 (its own f64 build), never Rapier or sim's f32 parry.
    for krate in ["world", "rtde", "robots", "plan", "control"] {
        let deps = manifest_deps(krate);
        assert!(
            !deps
                .iter()
                .any(|d| d.starts_with("rapier") || d == "parry3d"),
            "{krate}: {deps:?}"
        );
        assert!(!deps.iter().any(|d| d == "rerun"), "{krate}: {deps:?}");
    }
    assert!(!manifest_deps("sim").iter().any(|d| d == "rerun"));
}
