//! `boxes.csv` of `study depal`: one line per box of every run, beside `runs.csv`. It says
//! which boxes a run lost and why: where each box stood (layer, row from the load's front,
//! column along the rack), whether it was extracted (in which order, by which face), how often
//! it was the target, and its failed grasp candidates by stage.
//!
//! Like `runs.csv`, the rows go to a journal as each run finishes (`boxes.partial*.csv`, named
//! after the runs' journal), so a resumed study writes every finished run's boxes.

use std::path::{Path, PathBuf};

use plan::depal::{DepalResult, DepalSpec};
use serde::{Deserialize, Serialize};
use world::{BasePolicy, MobileMount, RackSize, RobotModelId};

/// One box of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxRow {
    /// Cobot.
    pub robot: RobotModelId,
    /// Mount.
    pub mount: MobileMount,
    /// Placement policy.
    pub policy: BasePolicy,
    /// Pallet size.
    pub pallet: RackSize,
    /// Base top height (m).
    pub h: f64,
    /// Distance to the pallet (m).
    pub d: f64,
    /// The box (`rack/27`).
    #[serde(rename = "box")]
    pub name: String,
    /// Layer (0 = bottom).
    pub layer: usize,
    /// Row within its layer: 0 at the load's front.
    pub row: usize,
    /// Column within its layer, along the rack (world y, lowest first).
    pub column: usize,
    /// `extracted`, `failed` (attempted, never extracted) or `not_attempted`.
    pub outcome: String,
    /// Place in the extraction order (0 first), when extracted.
    pub order: Option<usize>,
    /// Grasped face, when extracted.
    pub side: Option<String>,
    /// Times the pipeline chose it as the target.
    pub attempts: usize,
    /// Its failed candidates: no grasp IK solution.
    pub fail_no_grasp_ik: usize,
    /// Every grasp configuration in collision.
    pub fail_grasp_in_collision: usize,
    /// Approach blocked.
    pub fail_approach: usize,
    /// No retreat.
    pub fail_retreat: usize,
    /// No deposit configuration.
    pub fail_deposit: usize,
    /// Pick RRT-Connect out of iterations.
    pub fail_pick: usize,
    /// Transport RRT-Connect out of iterations.
    pub fail_transport: usize,
}

/// The header of `boxes.csv`: `BoxRow`'s fields in order.
pub const HEADER: [&str; 21] = [
    "robot",
    "mount",
    "policy",
    "pallet",
    "h",
    "d",
    "box",
    "layer",
    "row",
    "column",
    "outcome",
    "order",
    "side",
    "attempts",
    "fail_no_grasp_ik",
    "fail_grasp_in_collision",
    "fail_approach",
    "fail_retreat",
    "fail_deposit",
    "fail_pick",
    "fail_transport",
];

impl BoxRow {
    /// The run the row belongs to.
    pub fn spec(&self) -> DepalSpec {
        DepalSpec {
            robot: self.robot,
            mount: self.mount,
            policy: self.policy,
            pallet: self.pallet,
            h: self.h,
            d: self.d,
        }
    }
}

/// The rows of every box of a run, in scene order.
pub fn box_rows(r: &DepalResult) -> Vec<BoxRow> {
    r.boxes
        .iter()
        .map(|b| {
            let f = b.failures;
            let outcome = match (b.extracted, b.attempts) {
                (Some(_), _) => "extracted",
                (None, 0) => "not_attempted",
                (None, _) => "failed",
            };
            BoxRow {
                robot: r.spec.robot,
                mount: r.spec.mount,
                policy: r.spec.policy,
                pallet: r.spec.pallet,
                h: r.spec.h,
                d: r.spec.d,
                name: b.name.clone(),
                layer: b.layer,
                row: b.row,
                column: b.column,
                outcome: outcome.into(),
                order: b.extracted.map(|(i, _)| i),
                side: b.extracted.map(|(_, s)| s.as_str().to_string()),
                attempts: b.attempts,
                fail_no_grasp_ik: f[0],
                fail_grasp_in_collision: f[1],
                fail_approach: f[2],
                fail_retreat: f[3],
                fail_deposit: f[4],
                fail_pick: f[5],
                fail_transport: f[6],
            }
        })
        .collect()
}

/// The box journal that goes with the runs' journal `runs_journal` (same folder, the name's
/// `runs.partial` read `boxes.partial`).
pub fn journal_path(runs_journal: &Path) -> PathBuf {
    let name = runs_journal
        .file_name()
        .map(|n| {
            n.to_string_lossy()
                .replacen("runs.partial", "boxes.partial", 1)
        })
        .unwrap_or_else(|| "boxes.partial.csv".into());
    runs_journal.with_file_name(name)
}

/// Rows appended (and flushed) run by run.
pub type Journal = crate::csv_rows::Journal<BoxRow>;

impl crate::csv_rows::CsvRow for BoxRow {
    const HEADER: &'static [&'static str] = &HEADER;
    const WHAT: &'static str = "`study depal` boxes.csv";
    const WRITER: &'static str = "palletwin study depal";
}

/// The rows of the runs in `specs`, in their order (scene order within a run); where a run's
/// rows appear more than once, its first set. Also the specs with no rows.
pub fn select(rows: Vec<BoxRow>, specs: &[DepalSpec]) -> (Vec<BoxRow>, Vec<DepalSpec>) {
    // A run's rows are contiguous in a journal: a block of a run already taken is a repeat.
    let mut by_run: std::collections::HashMap<String, Vec<BoxRow>> =
        std::collections::HashMap::new();
    let mut current: Option<(String, bool)> = None;
    for r in rows {
        let label = r.spec().label();
        if current.as_ref().is_none_or(|(l, _)| *l != label) {
            let repeat = by_run.contains_key(&label);
            current = Some((label.clone(), !repeat));
        }
        if current.as_ref().is_some_and(|(_, take)| *take) {
            by_run.entry(label).or_default().push(r);
        }
    }
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for s in specs {
        match by_run.remove(&s.label()) {
            Some(rows) => out.extend(rows),
            None => missing.push(*s),
        }
    }
    (out, missing)
}

/// Write `rows` as CSV to `path` (header first, also with no rows).
pub fn write_rows(path: &Path, rows: &[BoxRow]) -> Result<(), String> {
    crate::csv_rows::write_rows(path, rows)
}

/// Read a `boxes.csv` (or its journal). Errors name the file, the line and the field.
pub fn read_rows(path: &Path) -> Result<Vec<BoxRow>, String> {
    crate::csv_rows::read_rows(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use plan::depal::DepalSpec;

    fn row(spec: &DepalSpec, name: &str) -> BoxRow {
        BoxRow {
            robot: spec.robot,
            mount: spec.mount,
            policy: spec.policy,
            pallet: spec.pallet,
            h: spec.h,
            d: spec.d,
            name: name.into(),
            layer: 0,
            row: 0,
            column: 0,
            outcome: "not_attempted".into(),
            order: None,
            side: None,
            attempts: 0,
            fail_no_grasp_ik: 0,
            fail_grasp_in_collision: 0,
            fail_approach: 0,
            fail_retreat: 0,
            fail_deposit: 0,
            fail_pick: 0,
            fail_transport: 0,
        }
    }

    #[test]
    fn a_run_repeated_in_the_journal_is_taken_once_and_runs_without_rows_are_named() {
        let a = DepalSpec::BENCHMARK_CELL;
        let b = DepalSpec { d: 0.4, ..a };
        let c = DepalSpec { d: 0.5, ..a };
        let journal = vec![
            row(&b, "rack/0"),
            row(&b, "rack/1"),
            row(&a, "rack/0"),
            row(&b, "rack/0"),
            row(&b, "rack/1"),
        ];
        let (rows, missing) = select(journal, &[a, b, c]);
        let names: Vec<(f64, &str)> = rows.iter().map(|r| (r.d, r.name.as_str())).collect();
        assert_eq!(names, [(0.3, "rack/0"), (0.4, "rack/0"), (0.4, "rack/1")]);
        assert_eq!(missing, vec![c]);
    }

    #[test]
    fn rows_round_trip_through_csv() {
        let dir = std::env::temp_dir().join(format!("palletwin-boxes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("boxes.csv");
        let mut r = row(&DepalSpec::BENCHMARK_CELL, "rack/5");
        r.outcome = "extracted".into();
        r.order = Some(3);
        r.side = Some("top".into());
        r.attempts = 2;
        r.fail_transport = 1;
        write_rows(&path, std::slice::from_ref(&r)).unwrap();
        assert_eq!(read_rows(&path).unwrap(), vec![r]);
        std::fs::write(&path, "robot,mount\nur10,HC\n").unwrap();
        let e = read_rows(&path).unwrap_err();
        assert!(e.contains("boxes.csv") && e.contains("line 1"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
