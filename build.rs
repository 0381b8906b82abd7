//! Records the commit the binary is built from (`PALLETWIN_REVISION`), so a study's output says
//! which planner produced it and `study merge` can refuse to mix revisions. `+dirty` marks a
//! build with uncommitted changes to tracked files; `unknown` a build outside a git checkout.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let revision = match git(&["rev-parse", "HEAD"]) {
        Some(rev) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{rev}+dirty") } else { rev }
        }
        None => "unknown".to_string(),
    };
    println!("cargo:rustc-env=PALLETWIN_REVISION={revision}");
    // A new commit, a staged change, or an edit to any source tree changes the answer.
    for path in [
        ".git/HEAD",
        ".git/index",
        ".git/packed-refs",
        "src",
        "plan/src",
        "robots/src",
        "robots/urdf",
        "world/src",
        "sim/src",
        "control/src",
        "rtde/src",
    ] {
        println!("cargo:rerun-if-changed={path}");
    }
    if let Some(head) = git(&["symbolic-ref", "-q", "HEAD"]) {
        println!("cargo:rerun-if-changed=.git/{head}");
    }
}
