//! The chapter 1 depalletization study (thesis §1.4): the grid of runs, a selection of it,
//! running it in parallel, one CSV row per run, and the thesis' tables and figures from rows.
//!
//! The grid: five cobots (UR10, CRX-10iA, CRX-10iA/L, H2515, HC20DT); the HC mount for all of
//! them, VC and VRC for those that mount vertically (UR10, CRX-10iA, CRX-10iA/L); CP-fixed and
//! CP-centered on HC and VC, CP-shifted on VRC; low, medium and high pallets; base heights
//! h = 0.0, 0.1, ..., 0.8 m and distances d = 0.1, 0.2, ..., 1.1 m. That is 57 environments
//! (cobot, mount, policy, pallet) times 99 (h, d) = 5643 runs.
//!
//! The canonical order of the grid (and of every `runs.csv`) is robot, mount, policy, pallet,
//! h, d, each in its own catalogue order, h and d ascending. Each run seeds itself from its
//! spec ([`DepalSpec::seed`]), so rows do not depend on the thread count or the order in which
//! runs are done; only the timing columns (`planning_time_*`, `wall_time_s`) vary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use plan::depal::{DepalOptions, DepalResult, DepalSpec, FailureStage, GraspSide};
use robots::Joints;
use serde::{Deserialize, Serialize};
use world::{BasePolicy, MobileMount, RackSize, RobotModelId};

mod plots;

/// The study's cobots, in grid order.
pub const ROBOTS: [RobotModelId; 5] = [
    RobotModelId::Ur10,
    RobotModelId::Crx10ia,
    RobotModelId::Crx10iaL,
    RobotModelId::H2515,
    RobotModelId::Hc20dt,
];

/// Base heights h of the grid (m): 0.0, 0.1, ..., 0.8.
pub fn h_values() -> Vec<f64> {
    (0..=8).map(|i| f64::from(i) / 10.0).collect()
}

/// Distances d of the grid (m): 0.1, 0.2, ..., 1.1.
pub fn d_values() -> Vec<f64> {
    (1..=11).map(|i| f64::from(i) / 10.0).collect()
}

/// Whether a cobot, mount and policy go together (thesis §1.2.2, §1.3.1): H2515 and HC20DT
/// mount on HC only; CP-shifted is the VRC policy, CP-fixed and CP-centered the HC/VC ones.
pub fn valid(robot: RobotModelId, mount: MobileMount, policy: BasePolicy) -> bool {
    let mount_ok = mount == MobileMount::Hc || robot.supports_vertical_mount();
    let policy_ok = match policy {
        BasePolicy::CpShifted => mount == MobileMount::Vrc,
        BasePolicy::CpFixed | BasePolicy::CpCentered => mount != MobileMount::Vrc,
    };
    mount_ok && policy_ok
}

/// What a selection with no valid combination should change.
pub const VALID_COMBINATIONS: &str = "HC and VC go with cp-fixed or cp-centered, VRC with \
     cp-shifted; h2515 and hc20dt mount on HC only";

/// One environment of the study: everything but (h, d).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Environment {
    /// The cobot.
    pub robot: RobotModelId,
    /// Its mount.
    pub mount: MobileMount,
    /// The base placement policy.
    pub policy: BasePolicy,
    /// The pallet size.
    pub pallet: RackSize,
}

fn position<T: PartialEq>(all: &[T], v: &T) -> usize {
    all.iter().position(|x| x == v).unwrap_or(all.len())
}

/// A length in whole micrometres: the key h and d are compared and sorted by.
fn micro(x: f64) -> i64 {
    (x * 1e6).round() as i64
}

impl Environment {
    /// Sort key in grid order.
    pub fn order(&self) -> (usize, usize, usize, usize) {
        (
            position(&RobotModelId::ALL, &self.robot),
            position(&MobileMount::ALL, &self.mount),
            position(&BasePolicy::ALL, &self.policy),
            position(&RackSize::ALL, &self.pallet),
        )
    }

    /// `ur10/HC/cp-fixed/medium`.
    pub fn label(&self) -> String {
        format!(
            "{}/{}/{}/{}",
            self.robot.as_str(),
            self.mount.as_str(),
            self.policy.as_str(),
            self.pallet.as_str()
        )
    }

    /// The run of this environment at (h, d).
    pub fn spec(&self, h: f64, d: f64) -> DepalSpec {
        DepalSpec {
            robot: self.robot,
            mount: self.mount,
            policy: self.policy,
            pallet: self.pallet,
            h,
            d,
        }
    }
}

impl PartialOrd for Environment {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Environment {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.order().cmp(&other.order())
    }
}

/// The valid environments of the given axes, in grid order.
pub fn environments(
    robots: &[RobotModelId],
    mounts: &[MobileMount],
    policies: &[BasePolicy],
    pallets: &[RackSize],
) -> Vec<Environment> {
    let mut out = Vec::new();
    for robot in RobotModelId::ALL.into_iter().filter(|r| robots.contains(r)) {
        for mount in MobileMount::ALL.into_iter().filter(|m| mounts.contains(m)) {
            for policy in BasePolicy::ALL.into_iter().filter(|p| policies.contains(p)) {
                if !valid(robot, mount, policy) {
                    continue;
                }
                for pallet in RackSize::ALL.into_iter().filter(|p| pallets.contains(p)) {
                    out.push(Environment {
                        robot,
                        mount,
                        policy,
                        pallet,
                    });
                }
            }
        }
    }
    out
}

/// The thesis' 57 environments.
pub fn thesis_environments() -> Vec<Environment> {
    environments(&ROBOTS, &MobileMount::ALL, &BasePolicy::ALL, &RackSize::ALL)
}

/// The whole grid, 5643 runs in canonical order.
pub fn grid() -> Vec<DepalSpec> {
    Selection::default()
        .specs()
        .expect("the thesis grid is valid")
}

pub use crate::shard::Shard;

/// A part of the grid: each axis filtered (`None`: the whole axis), h and d replaced by given
/// values, then optionally one shard of what is left.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selection {
    /// Cobots (`None`: the study's five).
    pub robots: Option<Vec<RobotModelId>>,
    /// Mounts.
    pub mounts: Option<Vec<MobileMount>>,
    /// Policies.
    pub policies: Option<Vec<BasePolicy>>,
    /// Pallet sizes.
    pub pallets: Option<Vec<RackSize>>,
    /// Base heights (m), ascending (`None`: 0.0..0.8 step 0.1).
    pub h: Option<Vec<f64>>,
    /// Distances (m), ascending (`None`: 0.1..1.1 step 0.1).
    pub d: Option<Vec<f64>>,
    /// One shard of the selection.
    pub shard: Option<Shard>,
}

/// Parse a comma-separated list of names for `flag`.
pub fn parse_list<T: FromStr<Err = String>>(flag: &str, s: &str) -> Result<Vec<T>, String> {
    let items: Vec<&str> = s
        .split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .collect();
    if items.is_empty() {
        return Err(format!("{flag}: empty list; give comma-separated values"));
    }
    items
        .into_iter()
        .map(|x| x.parse::<T>().map_err(|e| format!("{flag}: {e}")))
        .collect()
}

/// Parse values for `flag`: a comma-separated list of numbers and `lo:step:hi` ranges (both
/// ends included), each within `range` (inclusive, m); returned ascending without duplicates.
pub fn parse_values(
    flag: &str,
    s: &str,
    range: (f64, f64),
    what: &str,
) -> Result<Vec<f64>, String> {
    let number = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{flag}: `{}` is not a number ({what}, m)", x.trim()))
    };
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        let parts: Vec<&str> = item.split(':').collect();
        match parts.as_slice() {
            [v] => out.push(number(v)?),
            [lo, step, hi] => {
                let (lo, step, hi) = (number(lo)?, number(step)?, number(hi)?);
                if step <= 0.0 || hi < lo {
                    return Err(format!(
                        "{flag}: `{item}`: a range is lo:step:hi with step > 0 and lo <= hi"
                    ));
                }
                let n = ((hi - lo) / step + 1e-9).floor();
                if n > 10_000.0 {
                    return Err(format!("{flag}: `{item}` gives more than 10000 values"));
                }
                for k in 0..=(n as usize) {
                    // Rounded to the nanometre so that 0.1:0.1:0.3 gives 0.3, not 0.30000000000000004.
                    out.push(((lo + k as f64 * step) * 1e9).round() / 1e9);
                }
            }
            _ => {
                return Err(format!("{flag}: `{item}`: expected a number or lo:step:hi"));
            }
        }
    }
    if out.is_empty() {
        return Err(format!(
            "{flag}: empty list; give numbers (m) or lo:step:hi"
        ));
    }
    if let Some(v) = out.iter().find(|v| **v < range.0 || **v > range.1) {
        return Err(format!(
            "{flag}: {v} is out of range: {what} is {} to {} m",
            range.0, range.1
        ));
    }
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| micro(*a) == micro(*b));
    Ok(out)
}

impl Selection {
    /// The valid environments of the selection, in grid order.
    pub fn environments(&self) -> Vec<Environment> {
        environments(
            self.robots.as_deref().unwrap_or(&ROBOTS),
            self.mounts.as_deref().unwrap_or(&MobileMount::ALL),
            self.policies.as_deref().unwrap_or(&BasePolicy::ALL),
            self.pallets.as_deref().unwrap_or(&RackSize::ALL),
        )
    }

    /// The selected runs in canonical order. An error when the filters leave no valid
    /// environment (an empty shard is not an error).
    pub fn specs(&self) -> Result<Vec<DepalSpec>, String> {
        let envs = self.environments();
        if envs.is_empty() {
            return Err(format!(
                "the selection (--robots, --mounts, --policies) has no valid combination: \
                 {VALID_COMBINATIONS}; e.g. add --mounts HC"
            ));
        }
        let hs = self.h.clone().unwrap_or_else(h_values);
        let ds = self.d.clone().unwrap_or_else(d_values);
        let mut out = Vec::with_capacity(envs.len() * hs.len() * ds.len());
        for env in &envs {
            for &h in &hs {
                for &d in &ds {
                    out.push(env.spec(h, d));
                }
            }
        }
        if let Some(shard) = self.shard {
            out = out
                .into_iter()
                .enumerate()
                .filter(|(i, _)| shard.contains(*i))
                .map(|(_, s)| s)
                .collect();
        }
        Ok(out)
    }
}

/// Names of the failure-stage columns, `fail_<stage>`, in `FailureStage::ALL` order.
pub fn failure_columns() -> [String; 7] {
    FailureStage::ALL.map(|s| format!("fail_{}", s.as_str()))
}

/// The header of `runs.csv`: `StudyRow`'s fields in order.
pub const HEADER: [&str; 34] = [
    "robot",
    "mount",
    "policy",
    "pallet",
    "h",
    "d",
    "seed",
    "boxes_total",
    "boxes_extracted",
    "complete",
    "top",
    "front",
    "left",
    "right",
    "failed_attempts",
    "not_started",
    "planning_time_mean_s",
    "planning_time_std_s",
    "planning_time_median_s",
    "planning_time_p90_s",
    "planning_time_max_s",
    "motion_time_mean_s",
    "collision_checks",
    "wall_time_s",
    "fail_no_grasp_ik",
    "fail_grasp_in_collision",
    "fail_approach",
    "fail_retreat",
    "fail_deposit",
    "fail_pick",
    "fail_transport",
    "revision",
    "geometry",
    "options",
];

/// The columns of a runs.csv written before the rows recorded how they were planned
/// (`revision`, `geometry`, `options`).
pub const LEGACY_COLUMNS: usize = 31;

/// The columns measured on the wall clock, which vary from one execution to the next.
pub const TIMING_COLUMNS: [&str; 6] = [
    "planning_time_mean_s",
    "planning_time_std_s",
    "planning_time_median_s",
    "planning_time_p90_s",
    "planning_time_max_s",
    "wall_time_s",
];

/// One run, one line of `runs.csv`. Planning-time statistics are over the extracted boxes
/// (empty when none was); the standard deviation is the population one (n in the
/// denominator), so that rows pool exactly ([`pooled`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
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
    /// The run's seed.
    pub seed: u64,
    /// Boxes on the pallet.
    pub boxes_total: usize,
    /// Boxes extracted.
    pub boxes_extracted: usize,
    /// Every box extracted.
    pub complete: bool,
    /// Extracted with a top grasp.
    pub top: usize,
    /// Extracted with a front grasp.
    pub front: usize,
    /// Extracted with a left grasp.
    pub left: usize,
    /// Extracted with a right grasp.
    pub right: usize,
    /// Failed box attempts.
    pub failed_attempts: usize,
    /// Why the run did not start (empty: it did).
    pub not_started: Option<String>,
    /// Mean planning time per extracted box (s).
    pub planning_time_mean_s: Option<f64>,
    /// Its population standard deviation (s).
    pub planning_time_std_s: Option<f64>,
    /// Median (s).
    pub planning_time_median_s: Option<f64>,
    /// 90th percentile, linear interpolation (s).
    pub planning_time_p90_s: Option<f64>,
    /// Largest (s).
    pub planning_time_max_s: Option<f64>,
    /// Mean motion time per extracted box (s).
    pub motion_time_mean_s: Option<f64>,
    /// Collision checks of the whole run.
    pub collision_checks: usize,
    /// Wall time of the run (s).
    pub wall_time_s: f64,
    /// Failures: no grasp IK solution.
    pub fail_no_grasp_ik: usize,
    /// Failures: every grasp configuration in collision.
    pub fail_grasp_in_collision: usize,
    /// Failures: approach blocked.
    pub fail_approach: usize,
    /// Failures: no retreat.
    pub fail_retreat: usize,
    /// Failures: no deposit configuration.
    pub fail_deposit: usize,
    /// Failures: pick RRT-Connect out of iterations.
    pub fail_pick: usize,
    /// Failures: transport RRT-Connect out of iterations.
    pub fail_transport: usize,
    /// The revision of the binary that planned the run (`provenance::REVISION`); empty in
    /// a file written before rows recorded it.
    #[serde(default)]
    pub revision: String,
    /// The fingerprint of the robot geometry it planned with (`provenance::geometry_of`:
    /// URDFs, and the hull files with `--geometry hulls`); empty in older files.
    #[serde(default)]
    pub geometry: String,
    /// The planner options that change rows, `name=value` by flag name, `;`-separated (as
    /// study.json's `options`); empty in older files.
    #[serde(default)]
    pub options: String,
}

/// Mean, population std, median, 90th percentile (linear interpolation) and max of `v`.
pub fn stats(v: &[f64]) -> Option<[f64; 5]> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let quantile = |q: f64| {
        let pos = q * (s.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos.fract());
        if i + 1 < s.len() {
            s[i] + f * (s[i + 1] - s[i])
        } else {
            s[i]
        }
    };
    Some([
        mean,
        var.sqrt(),
        quantile(0.5),
        quantile(0.9),
        s[s.len() - 1],
    ])
}

impl StudyRow {
    /// The row of a run.
    pub fn from_result(r: &DepalResult) -> StudyRow {
        let times: Vec<f64> = r.extracted.iter().map(|b| b.planning_time_s).collect();
        let st = stats(&times);
        let motion: Vec<f64> = r.extracted.iter().map(|b| b.motion_time_s).collect();
        let f = r.failures;
        StudyRow {
            robot: r.spec.robot,
            mount: r.spec.mount,
            policy: r.spec.policy,
            pallet: r.spec.pallet,
            h: r.spec.h,
            d: r.spec.d,
            seed: r.spec.seed(),
            boxes_total: r.boxes_total,
            boxes_extracted: r.extracted.len(),
            complete: r.complete(),
            top: r.count(GraspSide::Top),
            front: r.count(GraspSide::Front),
            left: r.count(GraspSide::Left),
            right: r.count(GraspSide::Right),
            failed_attempts: r.failed_attempts,
            not_started: r.not_started.clone(),
            planning_time_mean_s: st.map(|s| s[0]),
            planning_time_std_s: st.map(|s| s[1]),
            planning_time_median_s: st.map(|s| s[2]),
            planning_time_p90_s: st.map(|s| s[3]),
            planning_time_max_s: st.map(|s| s[4]),
            motion_time_mean_s: stats(&motion).map(|s| s[0]),
            collision_checks: r.collision_checks,
            wall_time_s: r.wall_time_s,
            fail_no_grasp_ik: f[0],
            fail_grasp_in_collision: f[1],
            fail_approach: f[2],
            fail_retreat: f[3],
            fail_deposit: f[4],
            fail_pick: f[5],
            fail_transport: f[6],
            revision: String::new(),
            geometry: String::new(),
            options: String::new(),
        }
    }

    /// Record in the row how it was planned: `provenance`'s revision, geometry and options.
    pub fn stamp(&mut self, provenance: &crate::provenance::Provenance) {
        self.revision = provenance.revision.clone();
        self.geometry = provenance.geometry.clone();
        self.options = provenance
            .options
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(";");
    }

    /// The row's environment.
    pub fn environment(&self) -> Environment {
        Environment {
            robot: self.robot,
            mount: self.mount,
            policy: self.policy,
            pallet: self.pallet,
        }
    }

    /// The row's run.
    pub fn spec(&self) -> DepalSpec {
        self.environment().spec(self.h, self.d)
    }

    /// Sort key in grid order; two rows of the same run have the same key.
    pub fn key(&self) -> ((usize, usize, usize, usize), i64, i64) {
        (self.environment().order(), micro(self.h), micro(self.d))
    }

    /// At least 75 % of the boxes extracted.
    pub fn at_least_75(&self) -> bool {
        4 * self.boxes_extracted >= 3 * self.boxes_total
    }

    /// Failures by stage, in `FailureStage::ALL` order.
    pub fn failures(&self) -> [usize; 7] {
        [
            self.fail_no_grasp_ik,
            self.fail_grasp_in_collision,
            self.fail_approach,
            self.fail_retreat,
            self.fail_deposit,
            self.fail_pick,
            self.fail_transport,
        ]
    }
}

/// Run `specs` on `threads` threads (a local rayon pool); rows in the order of `specs`, each
/// stamped with `provenance`.
/// `done` is called with each run's row as it finishes (from the worker threads).
pub fn run_rows(
    specs: &[DepalSpec],
    opts: &DepalOptions,
    threads: usize,
    provenance: &crate::provenance::Provenance,
    done: &(dyn Fn(&StudyRow, &[crate::depal_boxes::BoxRow]) + Sync),
) -> Result<Vec<StudyRow>, String> {
    let rows = run_parallel(
        specs,
        threads,
        |spec| {
            plan::depal::run(spec, opts)
                .map(|r| {
                    let mut row = StudyRow::from_result(&r);
                    row.stamp(provenance);
                    (row, crate::depal_boxes::box_rows(&r))
                })
                .map_err(|e| format!("{}: {e}", spec.label()))
        },
        &|(row, boxes): &(StudyRow, Vec<crate::depal_boxes::BoxRow>)| done(row, boxes),
    )?;
    Ok(rows.into_iter().map(|(row, _)| row).collect())
}

/// `row` of every spec on `threads` threads (a local rayon pool), in the order of `specs`;
/// `done` sees each row as it finishes (from the worker threads). The first error ends it.
pub fn run_parallel<T: Send>(
    specs: &[DepalSpec],
    threads: usize,
    row: impl Fn(&DepalSpec) -> Result<T, String> + Sync,
    done: &(dyn Fn(&T) + Sync),
) -> Result<Vec<T>, String> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| format!("cannot start {threads} threads: {e}"))?;
    pool.install(|| {
        specs
            .par_iter()
            .map(|spec| {
                let r = row(spec)?;
                done(&r);
                Ok(r)
            })
            .collect()
    })
}

/// The journal of a study in progress: each run's row is appended (and flushed) as it
/// finishes, so an interrupted study loses no finished run and can resume from it.
pub type Journal = crate::csv_rows::Journal<StudyRow>;

impl crate::csv_rows::Journal<StudyRow> {
    /// The journal's file name in an output folder: one per `--max-boxes`,
    /// `--max-search-failures` and `--ready-near` value, so a resumed study never mixes runs
    /// planned differently.
    pub fn file_name(
        max_boxes: Option<usize>,
        max_search_failures: usize,
        ready_near: Option<&Joints>,
    ) -> String {
        let mut name = String::from("runs.partial");
        if let Some(n) = max_boxes {
            name += &format!("-max{n}");
        }
        if max_search_failures != DepalOptions::default().max_search_failures {
            name += &format!("-retry{max_search_failures}");
        }
        if let Some(q) = ready_near {
            let deg: Vec<String> = q.iter().map(|v| format!("{:.1}", v.to_degrees())).collect();
            name += &format!("-ready{}", deg.join("_"));
        }
        name + ".csv"
    }
}

impl crate::csv_rows::CsvRow for StudyRow {
    const HEADER: &'static [&'static str] = &HEADER;
    const WHAT: &'static str = "`study depal` runs.csv";
    const WRITER: &'static str = "palletwin study depal";
    const LEGACY_LEN: Option<usize> = Some(LEGACY_COLUMNS);
}

/// What a journal holds for a selection: the rows to keep, the runs still to do, and how many
/// of its rows lie outside the selection (or repeat a run).
pub struct Resume {
    /// Rows of the selection, each run once (the first row of a run wins).
    pub rows: Vec<StudyRow>,
    /// The selection's runs without a row, in selection order.
    pub todo: Vec<DepalSpec>,
    /// Journal rows not taken: the journal must then be kept.
    pub foreign: usize,
}

impl Resume {
    /// Split `specs` by the rows a journal already holds.
    pub fn split(journal_rows: Vec<StudyRow>, specs: &[DepalSpec]) -> Resume {
        let wanted: std::collections::HashSet<String> =
            specs.iter().map(DepalSpec::label).collect();
        let total = journal_rows.len();
        let mut finished = std::collections::HashSet::new();
        let rows: Vec<StudyRow> = journal_rows
            .into_iter()
            .filter(|r| {
                let label = r.spec().label();
                wanted.contains(&label) && finished.insert(label)
            })
            .collect();
        let todo = specs
            .iter()
            .filter(|s| !finished.contains(&s.label()))
            .copied()
            .collect();
        Resume {
            foreign: total - rows.len(),
            rows,
            todo,
        }
    }
}

/// Sort `rows` into the order of `specs` (rows of runs outside `specs` go last).
pub fn sort_like(rows: &mut [StudyRow], specs: &[DepalSpec]) {
    let order: std::collections::HashMap<String, usize> = specs
        .iter()
        .enumerate()
        .map(|(i, s)| (s.label(), i))
        .collect();
    rows.sort_by_key(|r| order.get(&r.spec().label()).copied().unwrap_or(usize::MAX));
}

/// Write `rows` as CSV to `path` (header first, also with no rows).
pub fn write_rows(path: &Path, rows: &[StudyRow]) -> Result<(), String> {
    crate::csv_rows::write_rows(path, rows)
}

/// Read a `runs.csv`. Errors name the file, the line and the field.
pub fn read_rows(path: &Path) -> Result<Vec<StudyRow>, String> {
    crate::csv_rows::read_rows(path)
}

/// Concatenate shard files: every run once (an error names both places of a duplicate), sorted
/// into grid order.
pub fn merge(files: &[PathBuf]) -> Result<Vec<StudyRow>, String> {
    let mut seen: BTreeMap<_, (usize, usize)> = BTreeMap::new();
    let mut rows = Vec::new();
    for (fi, f) in files.iter().enumerate() {
        for (li, row) in read_rows(f)?.into_iter().enumerate() {
            if let Some((pf, pl)) = seen.insert(row.key(), (fi, li + 2)) {
                return Err(format!(
                    "{}: line {}: run {} is also in {} line {}; merge each shard once",
                    f.display(),
                    li + 2,
                    row.spec().label(),
                    files[pf].display(),
                    pl
                ));
            }
            rows.push(row);
        }
    }
    rows.sort_by_key(StudyRow::key);
    Ok(rows)
}

/// Pooled mean and population standard deviation of groups given as (count, mean, population
/// std): exactly those of all their values together. `None` when the counts add up to 0.
pub fn pooled(groups: &[(usize, f64, f64)]) -> Option<(f64, f64)> {
    let n: usize = groups.iter().map(|g| g.0).sum();
    if n == 0 {
        return None;
    }
    let n = n as f64;
    let mean = groups.iter().map(|&(k, m, _)| k as f64 * m).sum::<f64>() / n;
    // Sum of squares about the pooled mean: within each group plus between groups.
    let ss = groups
        .iter()
        .map(|&(k, m, s)| k as f64 * (s * s + (m - mean) * (m - mean)))
        .sum::<f64>();
    Some((mean, (ss / n).max(0.0).sqrt()))
}

/// The aggregates of one environment.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSummary {
    /// The environment.
    pub env: Environment,
    /// Its runs in the rows.
    pub runs: usize,
    /// Runs that did not start.
    pub not_started: usize,
    /// Succ.: (h, d) with every box extracted.
    pub complete: usize,
    /// (h, d) with at least 75 % of the boxes extracted.
    pub at_least_75: usize,
    /// % top: 100 * top grasps / extracted boxes over the complete runs (0 if none).
    pub top_pct: f64,
    /// Max h over the complete runs.
    pub max_h: Option<f64>,
    /// Planning time per box over the extracted boxes of complete runs: mean, std (s), count.
    pub planning: Option<(f64, f64, usize)>,
}

/// One summary per environment present in `rows`, in grid order.
pub fn summarize(rows: &[StudyRow]) -> Vec<EnvSummary> {
    let mut by_env: BTreeMap<Environment, Vec<&StudyRow>> = BTreeMap::new();
    for r in rows {
        by_env.entry(r.environment()).or_default().push(r);
    }
    by_env
        .into_iter()
        .map(|(env, rs)| {
            let complete: Vec<&&StudyRow> = rs.iter().filter(|r| r.complete).collect();
            let extracted: usize = complete.iter().map(|r| r.boxes_extracted).sum();
            let top: usize = complete.iter().map(|r| r.top).sum();
            let groups: Vec<(usize, f64, f64)> = complete
                .iter()
                .filter_map(|r| {
                    Some((
                        r.boxes_extracted,
                        r.planning_time_mean_s?,
                        r.planning_time_std_s?,
                    ))
                })
                .collect();
            let n: usize = groups.iter().map(|g| g.0).sum();
            EnvSummary {
                env,
                runs: rs.len(),
                not_started: rs.iter().filter(|r| r.not_started.is_some()).count(),
                complete: complete.len(),
                at_least_75: rs.iter().filter(|r| r.at_least_75()).count(),
                top_pct: if extracted == 0 {
                    0.0
                } else {
                    100.0 * top as f64 / extracted as f64
                },
                max_h: complete.iter().map(|r| r.h).max_by(f64::total_cmp),
                planning: pooled(&groups).map(|(m, s)| (m, s, n)),
            }
        })
        .collect()
}

/// One row of thesis Tables 1.2-1.4: cobot, mount, policy, pallet, Succ., % top, Max h (m;
/// `None` where no run was complete).
pub type ThesisRow = (
    RobotModelId,
    MobileMount,
    BasePolicy,
    RackSize,
    u32,
    f64,
    Option<f64>,
);

/// Thesis Tables 1.2-1.4, one row per environment.
pub const THESIS_TABLES: [ThesisRow; 57] = {
    use BasePolicy::{CpCentered as C, CpFixed as F, CpShifted as S};
    use MobileMount::{Hc, Vc, Vrc};
    use RackSize::{High as H, Low as L, Medium as M};
    use RobotModelId::{Crx10ia as Crx, Crx10iaL as CrxL, H2515, Hc20dt, Ur10};
    [
        // Table 1.2, HC.
        (Ur10, Hc, F, L, 1, 37.0, Some(0.2)),
        (Ur10, Hc, F, M, 6, 53.0, Some(0.8)),
        (Ur10, Hc, F, H, 0, 0.0, None),
        (Ur10, Hc, C, L, 1, 37.0, Some(0.2)),
        (Ur10, Hc, C, M, 9, 56.0, Some(0.8)),
        (Ur10, Hc, C, H, 0, 0.0, None),
        (Crx, Hc, F, L, 1, 17.0, Some(0.2)),
        (Crx, Hc, F, M, 4, 49.0, Some(0.8)),
        (Crx, Hc, F, H, 0, 0.0, None),
        (Crx, Hc, C, L, 7, 10.0, Some(0.3)),
        (Crx, Hc, C, M, 9, 48.0, Some(0.8)),
        (Crx, Hc, C, H, 0, 0.0, None),
        (CrxL, Hc, F, L, 1, 33.0, Some(0.0)),
        (CrxL, Hc, F, M, 10, 55.0, Some(0.7)),
        (CrxL, Hc, F, H, 0, 0.0, None),
        (CrxL, Hc, C, L, 6, 25.0, Some(0.3)),
        (CrxL, Hc, C, M, 15, 54.0, Some(0.7)),
        (CrxL, Hc, C, H, 1, 68.0, Some(0.8)),
        (H2515, Hc, F, L, 0, 0.0, None),
        (H2515, Hc, F, M, 14, 34.0, Some(0.6)),
        (H2515, Hc, F, H, 3, 45.0, Some(0.8)),
        (H2515, Hc, C, L, 2, 20.0, Some(0.1)),
        (H2515, Hc, C, M, 12, 47.0, Some(0.6)),
        (H2515, Hc, C, H, 1, 59.0, Some(0.8)),
        (Hc20dt, Hc, F, L, 1, 0.0, Some(0.0)),
        (Hc20dt, Hc, F, M, 43, 30.0, Some(0.7)),
        (Hc20dt, Hc, F, H, 28, 49.0, Some(0.8)),
        (Hc20dt, Hc, C, L, 1, 1.0, Some(0.0)),
        (Hc20dt, Hc, C, M, 40, 34.0, Some(0.7)),
        (Hc20dt, Hc, C, H, 24, 54.0, Some(0.8)),
        // Table 1.3, VC.
        (Ur10, Vc, F, L, 2, 40.0, Some(0.1)),
        (Ur10, Vc, F, M, 9, 60.0, Some(0.6)),
        (Ur10, Vc, F, H, 1, 70.0, Some(0.7)),
        (Ur10, Vc, C, L, 0, 0.0, None),
        (Ur10, Vc, C, M, 7, 63.0, Some(0.2)),
        (Ur10, Vc, C, H, 2, 75.0, Some(0.7)),
        (Crx, Vc, F, L, 0, 0.0, None),
        (Crx, Vc, F, M, 2, 31.0, Some(0.4)),
        (Crx, Vc, F, H, 0, 0.0, None),
        (Crx, Vc, C, L, 1, 8.0, Some(0.0)),
        (Crx, Vc, C, M, 1, 25.0, Some(0.1)),
        (Crx, Vc, C, H, 0, 0.0, None),
        (CrxL, Vc, F, L, 0, 0.0, None),
        (CrxL, Vc, F, M, 2, 35.0, Some(0.4)),
        (CrxL, Vc, F, H, 0, 0.0, None),
        (CrxL, Vc, C, L, 1, 10.0, Some(0.0)),
        (CrxL, Vc, C, M, 1, 26.0, Some(0.1)),
        (CrxL, Vc, C, H, 0, 0.0, None),
        // Table 1.4, VRC.
        (Ur10, Vrc, S, L, 7, 21.0, Some(0.5)),
        (Ur10, Vrc, S, M, 4, 51.0, Some(0.5)),
        (Ur10, Vrc, S, H, 0, 0.0, None),
        (Crx, Vrc, S, L, 2, 36.0, Some(0.5)),
        (Crx, Vrc, S, M, 4, 35.0, Some(0.5)),
        (Crx, Vrc, S, H, 0, 0.0, None),
        (CrxL, Vrc, S, L, 0, 0.0, None),
        (CrxL, Vrc, S, M, 8, 52.0, Some(0.5)),
        (CrxL, Vrc, S, H, 1, 56.0, Some(0.7)),
    ]
};

/// The thesis' (Succ., % top, Max h) of an environment, if it has one.
pub fn thesis_values(env: &Environment) -> Option<(u32, f64, Option<f64>)> {
    THESIS_TABLES
        .iter()
        .find(|t| t.0 == env.robot && t.1 == env.mount && t.2 == env.policy && t.3 == env.pallet)
        .map(|t| (t.4, t.5, t.6))
}

/// The cobot's name as the thesis writes it.
pub fn robot_name(r: RobotModelId) -> &'static str {
    match r {
        RobotModelId::Ur10 => "UR10",
        RobotModelId::Ur10e => "UR10e",
        RobotModelId::Crx10ia => "CRX-10iA",
        RobotModelId::Crx10iaL => "CRX-10iA/L",
        RobotModelId::H2515 => "H2515",
        RobotModelId::Hc20dt => "HC20DT",
    }
}

/// The policy's name as the thesis writes it.
pub fn policy_name(p: BasePolicy) -> &'static str {
    match p {
        BasePolicy::CpFixed => "CP-fixed",
        BasePolicy::CpCentered => "CP-centered",
        BasePolicy::CpShifted => "CP-shifted",
    }
}

/// The pallet size as the thesis writes it.
pub fn pallet_name(p: RackSize) -> &'static str {
    match p {
        RackSize::Low => "Low",
        RackSize::Medium => "Medium",
        RackSize::High => "High",
    }
}

/// The table number of a mount's success table.
fn table_number(m: MobileMount) -> &'static str {
    match m {
        MobileMount::Hc => "1.2",
        MobileMount::Vc => "1.3",
        MobileMount::Vrc => "1.4",
    }
}

fn fmt_h(h: Option<f64>) -> String {
    h.map_or("-".into(), |h| format!("{h:.1}"))
}

/// Tables 1.2-1.4 (one per mount present), Table 1.5 and the 75 % / 100 % counts, Markdown.
pub fn tables(summaries: &[EnvSummary]) -> String {
    let mut s = String::new();
    for mount in MobileMount::ALL {
        let rows: Vec<&EnvSummary> = summaries.iter().filter(|e| e.env.mount == mount).collect();
        if rows.is_empty() {
            continue;
        }
        s += &format!(
            "## Table {}: {} mount\n\n\
             Succ.: (h, d) with every box extracted, of `runs` simulated; % top: top grasps of the \
             boxes extracted in those runs; Max h: highest h (m) among them. Each cell twin / thesis.\n\n\
             | Cobot | P. policy | P. size | runs | Succ. | % top | Max h |\n\
             |---|---|---|---|---|---|---|\n",
            table_number(mount),
            mount.as_str()
        );
        for e in rows {
            let (ts, tt, th) = match thesis_values(&e.env) {
                Some((succ, top, h)) => (succ.to_string(), format!("{top:.0}"), fmt_h(h)),
                None => ("n/a".into(), "n/a".into(), "n/a".into()),
            };
            s += &format!(
                "| {} | {} | {} | {} | {} / {ts} | {:.0} / {tt} | {} / {th} |\n",
                robot_name(e.env.robot),
                policy_name(e.env.policy),
                pallet_name(e.env.pallet),
                e.runs,
                e.complete,
                e.top_pct,
                fmt_h(e.max_h),
            );
        }
        s += "\n";
    }
    // Table 1.5: (cobot, mount, policy) x pallet.
    let mut groups: Vec<(RobotModelId, MobileMount, BasePolicy)> = Vec::new();
    for e in summaries {
        let g = (e.env.robot, e.env.mount, e.env.policy);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    if !groups.is_empty() {
        s += "## Table 1.5: planning time per box\n\n\
              Mean ± standard deviation (s) over the boxes extracted in the complete runs, (n) \
              boxes; - where no run was complete.\n\n\
              | Cobot | Mount | P. policy | Low | Medium | High |\n|---|---|---|---|---|---|\n";
        for (robot, mount, policy) in groups {
            s += &format!(
                "| {} | {} | {} |",
                robot_name(robot),
                mount.as_str(),
                policy_name(policy)
            );
            for pallet in RackSize::ALL {
                let cell = summaries
                    .iter()
                    .find(|e| {
                        e.env
                            == Environment {
                                robot,
                                mount,
                                policy,
                                pallet,
                            }
                    })
                    .and_then(|e| e.planning)
                    .map_or("-".to_string(), |(m, sd, n)| {
                        format!("{m:.3} ± {sd:.3} ({n})")
                    });
                s += &format!(" {cell} |");
            }
            s += "\n";
        }
        s += "\n";
    }
    if !summaries.is_empty() {
        s += "## Figs. 1.10-1.12: (h, d) with at least 75 % and with 100 % of the boxes extracted\n\n\
              | Mount | Cobot | P. policy | P. size | runs | >= 75 % | 100 % | not started |\n\
              |---|---|---|---|---|---|---|---|\n";
        for e in summaries {
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                e.env.mount.as_str(),
                robot_name(e.env.robot),
                policy_name(e.env.policy),
                pallet_name(e.env.pallet),
                e.runs,
                e.at_least_75,
                e.complete,
                e.not_started
            );
        }
        s += "\n";
    }
    s
}

/// What [`write_outputs`] wrote.
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// Files written, in order.
    pub written: Vec<PathBuf>,
    /// Figures left out and why.
    pub skipped: Vec<String>,
    /// The content of `tables.md`.
    pub tables: String,
}

/// The figures: (file name, title).
const FIGURES: [(&str, &str); 5] = [
    ("fig1_10_hc.png", "Fig. 1.10 (HC)"),
    ("fig1_11_vc.png", "Fig. 1.11 (VC)"),
    ("fig1_12_vrc.png", "Fig. 1.12 (VRC)"),
    ("fig1_13_medium.png", "Fig. 1.13 (HC, medium pallet)"),
    ("fig1_14_low.png", "Fig. 1.14 (HC, low pallet)"),
];

/// Write `runs.csv`, the figures and `tables.md` to `dir` (created if missing). `preamble` goes
/// at the top of `tables.md` (what was run).
pub fn write_outputs(dir: &Path, rows: &[StudyRow], preamble: &str) -> Result<Outputs, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut out = Outputs::default();
    let csv_path = dir.join("runs.csv");
    write_rows(&csv_path, rows)?;
    out.written.push(csv_path);
    let summaries = summarize(rows);
    let mut figures = String::new();
    for (k, (file, title)) in FIGURES.iter().enumerate() {
        let path = dir.join(file);
        let drawn = match k {
            0..=2 => {
                let mount = MobileMount::ALL[k];
                let envs: Vec<&EnvSummary> =
                    summaries.iter().filter(|e| e.env.mount == mount).collect();
                if envs.is_empty() {
                    Ok(false)
                } else {
                    plots::bars(&path, title, &envs).map(|()| true)
                }
            }
            _ => {
                let pallet = if k == 3 {
                    RackSize::Medium
                } else {
                    RackSize::Low
                };
                let panels = heat_panels(rows, pallet);
                if panels.iter().all(|p| p.cells.is_empty()) {
                    Ok(false)
                } else {
                    plots::heat_maps(&path, title, &panels).map(|()| true)
                }
            }
        };
        match drawn.map_err(|e| format!("{}: {e}", path.display()))? {
            true => {
                figures += &format!("- {title}: `{file}`\n");
                out.written.push(path);
            }
            false => {
                let why = format!("{title}: `{file}` not drawn, the selection has no run for it");
                figures += &format!("- {why}\n");
                out.skipped.push(why);
            }
        }
    }
    let mut t = format!(
        "# Chapter 1 depalletization study in the twin\n\n{preamble}\n\n{} run{} in {} environment{}, {} complete.\n\n",
        rows.len(),
        if rows.len() == 1 { "" } else { "s" },
        summaries.len(),
        if summaries.len() == 1 { "" } else { "s" },
        rows.iter().filter(|r| r.complete).count()
    );
    t += &tables(&summaries);
    t += "## Figures\n\n";
    t += &figures;
    let tables_path = dir.join("tables.md");
    std::fs::write(&tables_path, &t).map_err(|e| format!("{}: {e}", tables_path.display()))?;
    out.written.push(tables_path);
    out.tables = t;
    Ok(out)
}

/// One heat map of Figs. 1.13-1.14: an environment's boxes extracted at each (h, d).
#[derive(Debug, Clone, PartialEq)]
pub struct HeatPanel {
    /// The environment.
    pub env: Environment,
    /// Boxes on the pallet.
    pub boxes_total: usize,
    /// (h, d, boxes extracted) of the runs present.
    pub cells: Vec<(f64, f64, usize)>,
}

/// The ten panels of Fig. 1.13 (medium) or 1.14 (low): the five cobots on HC, CP-fixed and
/// CP-centered, from `rows` (panels without runs have no cells).
pub fn heat_panels(rows: &[StudyRow], pallet: RackSize) -> Vec<HeatPanel> {
    let mut out = Vec::new();
    for policy in [BasePolicy::CpFixed, BasePolicy::CpCentered] {
        for robot in ROBOTS {
            let env = Environment {
                robot,
                mount: MobileMount::Hc,
                policy,
                pallet,
            };
            let rs: Vec<&StudyRow> = rows.iter().filter(|r| r.environment() == env).collect();
            out.push(HeatPanel {
                env,
                boxes_total: rs.iter().map(|r| r.boxes_total).max().unwrap_or(0),
                cells: rs.iter().map(|r| (r.h, r.d, r.boxes_extracted)).collect(),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_planner_option_gets_its_own_journal() {
        let retries = DepalOptions::default().max_search_failures;
        assert_eq!(Journal::file_name(None, retries, None), "runs.partial.csv");
        assert_eq!(
            Journal::file_name(Some(2), retries, None),
            "runs.partial-max2.csv"
        );
        assert_eq!(
            Journal::file_name(None, 10, None),
            "runs.partial-retry10.csv"
        );
        let q = [165.0f64, -105.0, -82.0, -173.0, 75.0, 0.0].map(f64::to_radians);
        assert_eq!(
            Journal::file_name(None, retries, Some(&q)),
            "runs.partial-ready165.0_-105.0_-82.0_-173.0_75.0_0.0.csv"
        );
    }

    fn row(env: Environment, h: f64, d: f64) -> StudyRow {
        StudyRow {
            robot: env.robot,
            mount: env.mount,
            policy: env.policy,
            pallet: env.pallet,
            h,
            d,
            seed: env.spec(h, d).seed(),
            boxes_total: 8,
            boxes_extracted: 0,
            complete: false,
            top: 0,
            front: 0,
            left: 0,
            right: 0,
            failed_attempts: 0,
            not_started: None,
            planning_time_mean_s: None,
            planning_time_std_s: None,
            planning_time_median_s: None,
            planning_time_p90_s: None,
            planning_time_max_s: None,
            motion_time_mean_s: None,
            collision_checks: 0,
            wall_time_s: 0.5,
            fail_no_grasp_ik: 0,
            fail_grasp_in_collision: 0,
            fail_approach: 0,
            fail_retreat: 0,
            fail_deposit: 0,
            fail_pick: 0,
            fail_transport: 0,
            revision: String::new(),
            geometry: String::new(),
            options: String::new(),
        }
    }

    fn env(
        robot: RobotModelId,
        mount: MobileMount,
        policy: BasePolicy,
        pallet: RackSize,
    ) -> Environment {
        Environment {
            robot,
            mount,
            policy,
            pallet,
        }
    }

    fn ur10_hc_fixed_low() -> Environment {
        env(
            RobotModelId::Ur10,
            MobileMount::Hc,
            BasePolicy::CpFixed,
            RackSize::Low,
        )
    }

    #[test]
    fn the_grid_has_57_environments_and_5643_runs() {
        let envs = thesis_environments();
        assert_eq!(envs.len(), 57);
        assert_eq!(h_values().len() * d_values().len(), 99);
        let g = grid();
        assert_eq!(g.len(), 5643);
        // Per mount: HC 5 cobots x 2 policies x 3 pallets, VC 3 x 2 x 3, VRC 3 x 1 x 3.
        let count = |m: MobileMount| envs.iter().filter(|e| e.mount == m).count();
        assert_eq!(
            (
                count(MobileMount::Hc),
                count(MobileMount::Vc),
                count(MobileMount::Vrc)
            ),
            (30, 18, 9)
        );
        assert!(envs.iter().all(|e| valid(e.robot, e.mount, e.policy)));
        // Every environment has its thesis values, and the table has no others.
        assert!(envs.iter().all(|e| thesis_values(e).is_some()));
        assert_eq!(THESIS_TABLES.len(), envs.len());
        // Canonical order: sorted, no duplicates; h and d as written.
        let keys: Vec<_> = g
            .iter()
            .map(|s| {
                (
                    env(s.robot, s.mount, s.policy, s.pallet).order(),
                    micro(s.h),
                    micro(s.d),
                )
            })
            .collect();
        assert!(keys.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(g[0].label(), "ur10/HC/cp-fixed/low/h0.00/d0.10");
        assert_eq!(g[1].d, 0.2);
        assert_eq!(g[11].h, 0.1);
        assert_eq!(g[5642].label(), "hc20dt/HC/cp-centered/high/h0.80/d1.10");
    }

    #[test]
    fn invalid_combinations_are_left_out_and_only_invalid_is_an_error() {
        let sel = Selection {
            robots: Some(vec![RobotModelId::H2515, RobotModelId::Ur10]),
            mounts: Some(vec![MobileMount::Vc]),
            ..Selection::default()
        };
        let specs = sel.specs().unwrap();
        assert_eq!(specs.len(), 2 * 3 * 99);
        assert!(specs.iter().all(|s| s.robot == RobotModelId::Ur10));
        for sel in [
            Selection {
                robots: Some(vec![RobotModelId::Hc20dt]),
                mounts: Some(vec![MobileMount::Vrc]),
                ..Selection::default()
            },
            Selection {
                mounts: Some(vec![MobileMount::Hc]),
                policies: Some(vec![BasePolicy::CpShifted]),
                ..Selection::default()
            },
        ] {
            let e = sel.specs().unwrap_err();
            assert!(e.contains("--mounts") && e.contains("cp-shifted"), "{e}");
        }
    }

    #[test]
    fn shards_partition_the_selection() {
        let all = grid();
        for n in [1, 2, 3, 7] {
            let mut seen = vec![0usize; all.len()];
            for i in 1..=n {
                let shard = Selection {
                    shard: Some(format!("{i}/{n}").parse().unwrap()),
                    ..Selection::default()
                }
                .specs()
                .unwrap();
                for s in &shard {
                    let k = all.iter().position(|a| a == s).unwrap();
                    seen[k] += 1;
                }
            }
            assert!(seen.iter().all(|c| *c == 1), "{n} shards");
        }
        for bad in ["0/2", "3/2", "1/0", "2", "a/b", "1/2/3"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("--shard"), "{e}");
        }
    }

    #[test]
    fn value_lists_and_ranges_parse() {
        assert_eq!(
            parse_values("--h", "0.5", (0.0, 0.8), "h").unwrap(),
            vec![0.5]
        );
        assert_eq!(
            parse_values("--d", "0.7, 0.1:0.1:0.3,0.2", (0.0, 2.0), "d").unwrap(),
            vec![0.1, 0.2, 0.3, 0.7]
        );
        assert_eq!(
            parse_values("--h", "0:0.1:0.8", (0.0, 0.8), "h").unwrap(),
            h_values()
        );
        for bad in ["0.9", "x", "0.5:0:0.6", "0.6:0.1:0.5", "1:2", ""] {
            let e = parse_values("--h", bad, (0.0, 0.8), "h").unwrap_err();
            assert!(e.starts_with("--h"), "{e}");
        }
        let e = parse_list::<RobotModelId>("--robots", "ur10,ur11").unwrap_err();
        assert!(e.contains("--robots") && e.contains("ur11"), "{e}");
    }

    #[test]
    fn pooled_mean_and_std_are_those_of_all_values() {
        let a = [0.1, 0.4, 0.2];
        let b = [1.0, 0.5];
        let c = [0.3];
        let all: Vec<f64> = a.iter().chain(&b).chain(&c).copied().collect();
        let whole = stats(&all).unwrap();
        let groups: Vec<(usize, f64, f64)> = [&a[..], &b[..], &c[..]]
            .iter()
            .map(|g| {
                let s = stats(g).unwrap();
                (g.len(), s[0], s[1])
            })
            .collect();
        let (m, s) = pooled(&groups).unwrap();
        assert!((m - whole[0]).abs() < 1e-12 && (s - whole[1]).abs() < 1e-12);
        assert_eq!(pooled(&[(0, 0.0, 0.0)]), None);
        // Median and 90th percentile by linear interpolation.
        let s = stats(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(s[2], 2.5);
        assert!((s[3] - 3.7).abs() < 1e-12);
        assert_eq!(s[4], 4.0);
    }

    #[test]
    fn tables_aggregate_hand_made_rows() {
        let e = ur10_hc_fixed_low();
        let mut rows = Vec::new();
        // Complete at h 0.2 (8 boxes: 6 top, planning 1 s +- 0) and h 0.1 (8 boxes: 2 top,
        // planning 3 s +- 1); 6 of 8 at h 0.3 (>= 75 %); 5 of 8 at h 0.4; not started at 0.5.
        for (h, extracted, top, mean, std) in [
            (0.2, 8, 6, 1.0, 0.0),
            (0.1, 8, 2, 3.0, 1.0),
            (0.3, 6, 6, 9.0, 9.0),
            (0.4, 5, 0, 9.0, 9.0),
        ] {
            let mut r = row(e, h, 0.5);
            r.boxes_extracted = extracted;
            r.complete = extracted == 8;
            r.top = top;
            r.front = extracted - top;
            r.planning_time_mean_s = Some(mean);
            r.planning_time_std_s = Some(std);
            rows.push(r);
        }
        let mut r = row(e, 0.5, 0.5);
        r.not_started = Some("no collision-free initial configuration".into());
        rows.push(r);
        let other = env(
            RobotModelId::Ur10,
            MobileMount::Vc,
            BasePolicy::CpCentered,
            RackSize::High,
        );
        rows.push(row(other, 0.0, 0.1));
        let s = summarize(&rows);
        assert_eq!(s.len(), 2);
        let a = &s[0];
        assert_eq!(a.env, e);
        assert_eq!(
            (a.runs, a.complete, a.at_least_75, a.not_started),
            (5, 2, 3, 1)
        );
        assert!((a.top_pct - 50.0).abs() < 1e-12);
        assert_eq!(a.max_h, Some(0.2));
        // 16 boxes: 8 at 1 s, 8 at 3 +- 1 s: mean 2, variance (8 * 0 + 8 * 1) / 16 + 1 = 1.5.
        let (m, sd, n) = a.planning.unwrap();
        assert_eq!(n, 16);
        assert!((m - 2.0).abs() < 1e-12 && (sd - 1.5f64.sqrt()).abs() < 1e-12);
        let b = &s[1];
        assert_eq!((b.runs, b.complete, b.top_pct, b.max_h), (1, 0, 0.0, None));
        let t = tables(&s);
        assert!(t.contains("## Table 1.2: HC mount"), "{t}");
        assert!(t.contains("## Table 1.3: VC mount"), "{t}");
        assert!(!t.contains("Table 1.4"), "{t}");
        assert!(
            t.contains("| UR10 | CP-fixed | Low | 5 | 2 / 1 | 50 / 37 | 0.2 / 0.2 |"),
            "{t}"
        );
        assert!(
            t.contains("| UR10 | CP-centered | High | 1 | 0 / 2 | 0 / 75 | - / 0.7 |"),
            "{t}"
        );
        assert!(
            t.contains("| UR10 | HC | CP-fixed | 2.000 ± 1.225 (16) | - | - |"),
            "{t}"
        );
        assert!(t.contains("| UR10 | VC | CP-centered | - | - | - |"), "{t}");
        assert!(
            t.contains("| HC | UR10 | CP-fixed | Low | 5 | 3 | 2 | 1 |"),
            "{t}"
        );
    }

    #[test]
    fn the_figures_draw_for_the_whole_grid() {
        // Kept with PALLETWIN_KEEP_FIGURES=1, to look at.
        let dir =
            std::env::temp_dir().join(format!("palletwin-depal-figures-{}", std::process::id()));
        let rows: Vec<StudyRow> = grid()
            .iter()
            .map(|s| {
                let mut r = row(env(s.robot, s.mount, s.policy, s.pallet), s.h, s.d);
                r.boxes_total = 4 * s.pallet.layers() as usize;
                r.boxes_extracted = (r.seed % (r.boxes_total as u64 + 1)) as usize;
                r.complete = r.boxes_extracted == r.boxes_total;
                r.top = r.boxes_extracted / 2;
                r.front = r.boxes_extracted - r.top;
                r
            })
            .collect();
        let out = write_outputs(&dir, &rows, "Synthetic rows.").unwrap();
        assert!(out.skipped.is_empty(), "{:?}", out.skipped);
        assert_eq!(out.written.len(), 7);
        for (file, _) in FIGURES {
            let png = std::fs::read(dir.join(file)).unwrap();
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{file}");
        }
        assert_eq!(read_rows(&dir.join("runs.csv")).unwrap(), rows);
        // A runs.csv from before the rows recorded their provenance (31 columns) reads the
        // same, with those fields empty.
        let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
        let legacy: String = text
            .lines()
            .map(|l| {
                l.split(',')
                    .take(LEGACY_COLUMNS)
                    .collect::<Vec<_>>()
                    .join(",")
                    + "\n"
            })
            .collect();
        std::fs::write(dir.join("legacy.csv"), legacy).unwrap();
        assert_eq!(read_rows(&dir.join("legacy.csv")).unwrap(), rows);
        // A journal of that age resumes: rewritten with today's header, then appended to.
        let (journal, resumed) = Journal::open(&dir.join("legacy.csv")).unwrap();
        assert_eq!(resumed, rows);
        let mut newer = rows[0].clone();
        newer.revision = "abc".into();
        journal.append(std::slice::from_ref(&newer)).unwrap();
        drop(journal);
        let mut all = rows.clone();
        all.push(newer);
        assert_eq!(read_rows(&dir.join("legacy.csv")).unwrap(), all);
        assert!(
            out.tables.contains("5643 runs in 57 environments"),
            "{}",
            out.tables
        );
        if std::env::var_os("PALLETWIN_KEEP_FIGURES").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn rows_round_trip_through_csv_and_merge_rejects_duplicates() {
        let dir = std::env::temp_dir().join(format!("palletwin-depal-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = ur10_hc_fixed_low();
        let mut a = row(e, 0.3, 0.7);
        a.not_started = Some("why, with a comma".into());
        a.planning_time_mean_s = Some(0.1 + 0.2);
        a.motion_time_mean_s = Some(12.5);
        let b = row(e, 0.0, 0.1);
        let p1 = dir.join("a.csv");
        let p2 = dir.join("b.csv");
        write_rows(&p1, std::slice::from_ref(&a)).unwrap();
        write_rows(&p2, std::slice::from_ref(&b)).unwrap();
        assert_eq!(read_rows(&p1).unwrap(), vec![a.clone()]);
        let text = std::fs::read_to_string(&p1).unwrap();
        assert_eq!(text.lines().next().unwrap(), HEADER.join(","));
        assert_eq!(
            HEADER[24..LEGACY_COLUMNS].to_vec(),
            failure_columns().to_vec()
        );
        // The header is the struct's own field list.
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(&b).unwrap();
        let own = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(own.lines().next().unwrap(), HEADER.join(","));
        // Merged into grid order.
        assert_eq!(merge(&[p1.clone(), p2.clone()]).unwrap(), vec![b, a]);
        let e = merge(&[p1.clone(), p2.clone(), p1.clone()]).unwrap_err();
        assert!(e.contains("a.csv: line 2") && e.contains("also in"), "{e}");
        // An empty selection still writes the header.
        write_rows(&p2, &[]).unwrap();
        assert_eq!(read_rows(&p2).unwrap(), vec![]);
        // Errors name the file, line and field.
        std::fs::write(&p2, text.replacen(",0.7,", ",far,", 1)).unwrap();
        let e = read_rows(&p2).unwrap_err();
        assert!(e.contains("b.csv: line 2: field `d`"), "{e}");
        std::fs::write(&p2, text.replacen("robot,", "cobot,", 1)).unwrap();
        let e = read_rows(&p2).unwrap_err();
        assert!(e.contains("b.csv: line 1") && e.contains("`cobot`"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
