//! `palletwin study depal` (the chapter 1 grid on every core), `palletwin study merge` (shard
//! CSVs into one result) and `palletwin plan` (one motion query of the pipeline).

use std::path::{Path, PathBuf};
use std::time::Instant;

use palletwin::depal_boxes;
use palletwin::depal_study::{self as study, Selection, StudyRow};
use plan::depal::{DepalCell, DepalOptions, DepalSpec, Memo};
use serde_json::json;
use world::cell::{D_RANGE, H_RANGE};

use crate::Failure;

/// Where `study depal` and `study merge` write without `--out`.
const DEFAULT_OUT: &str = "results/depal";

/// Which part of the grid to run; every flag filters one axis (default: the whole axis).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SelectionFlags {
    /// Cobots, comma separated [default: ur10,crx10ia,crx10ia_l,h2515,hc20dt].
    #[arg(long, value_name = "LIST")]
    pub robots: Option<String>,
    /// Mounts: HC, VC, VRC [default: all].
    #[arg(long, value_name = "LIST")]
    pub mounts: Option<String>,
    /// Placement policies: cp-fixed, cp-centered (HC, VC), cp-shifted (VRC) [default: all].
    #[arg(long, value_name = "LIST")]
    pub policies: Option<String>,
    /// Pallets: low, medium, high [default: all].
    #[arg(long, value_name = "LIST")]
    pub pallets: Option<String>,
    /// Base top heights h (m): numbers and lo:step:hi ranges, comma separated
    /// [default: 0:0.1:0.8].
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub h: Option<String>,
    /// Distances d to the pallet (m), like --h [default: 0.1:0.1:1.1].
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub d: Option<String>,
    /// Only shard I of N (1 <= I <= N): the runs whose index in the selection, in grid order,
    /// is I-1 modulo N. Merge the shards' runs.csv with `study merge`. Left out inside a Slurm
    /// array task, the task's shard (`SLURM_ARRAY_TASK_ID`, `_MIN`, `_COUNT`).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}

impl SelectionFlags {
    /// The selection these flags ask for.
    pub fn selection(&self) -> Result<Selection, Failure> {
        let input = Failure::Input;
        Ok(Selection {
            robots: self
                .robots
                .as_deref()
                .map(|s| study::parse_list("--robots", s))
                .transpose()
                .map_err(input)?,
            mounts: self
                .mounts
                .as_deref()
                .map(|s| study::parse_list("--mounts", s))
                .transpose()
                .map_err(input)?,
            policies: self
                .policies
                .as_deref()
                .map(|s| study::parse_list("--policies", s))
                .transpose()
                .map_err(input)?,
            pallets: self
                .pallets
                .as_deref()
                .map(|s| study::parse_list("--pallets", s))
                .transpose()
                .map_err(input)?,
            h: self
                .h
                .as_deref()
                .map(|s| study::parse_values("--h", s, H_RANGE, "the base top height h"))
                .transpose()
                .map_err(input)?,
            d: self
                .d
                .as_deref()
                .map(|s| study::parse_values("--d", s, D_RANGE, "the distance to the pallet d"))
                .transpose()
                .map_err(input)?,
            shard: study::Shard::of_study(self.shard.as_deref()).map_err(input)?,
        })
    }
}

/// `palletwin study depal`.
#[derive(Debug, Clone, clap::Args)]
pub struct DepalArgs {
    #[command(flatten)]
    /// The runs.
    pub selection: SelectionFlags,
    /// Worker threads [default: one per core]. The rows do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Stop each run after this many extracted boxes (a quick look: such runs are not complete).
    #[arg(long, value_name = "N")]
    pub max_boxes: Option<usize>,
    /// Give up a grasp candidate after this many failed pick or transport searches [default:
    /// 3]. The thesis' pipeline retries without a limit: a large number does that.
    #[arg(long, value_name = "N")]
    pub max_search_failures: Option<usize>,
    /// Choose each run's ready pose as the collision-free IK solution nearest this
    /// configuration: six joint angles in degrees, e.g. `165,-105,-82,-173,75,0` [default: the
    /// model's home]. A configuration is one robot's, so the selection must hold one robot.
    #[arg(long, value_name = "DEG,...", allow_hyphen_values = true)]
    pub ready_near: Option<String>,
    /// Output folder for runs.csv, tables.md and the figures [default: results/depal; with
    /// --json, nothing is written unless --out is given].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the one selected run as JSON, box by box (the selection must be exactly one run).
    #[arg(long)]
    pub json: bool,
    /// Replace a runs.csv in --out that holds runs of another selection (without it such a
    /// folder is refused, so a quick look cannot overwrite a whole study).
    #[arg(long)]
    pub force: bool,
    /// Also execute each run in physics (the twin, suction, the base driving) and write
    /// physics.csv and physics.md: boxes delivered against boxes extracted, the shortfall
    /// classified. Both runs plan with the physics settings (a box carrying another is picked
    /// after it; a box pulled out of its row goes 10 cm past the load).
    #[arg(long)]
    pub physics: bool,
    /// With --physics: the mass of every box (kg) [default: the chapter 1 load's, 5 kg].
    #[arg(long, value_name = "KG")]
    pub box_mass: Option<f64>,
    /// How the planner checks edges: `certified` (bisection, neighbours certified by
    /// clearance) or `rake` (every state, eight at a time in f32 lanes). The same edges are
    /// valid either way; rows can differ where a failed edge names other blocking boxes.
    #[arg(long, value_enum, default_value_t = Edges::Certified)]
    pub edges: Edges,
    /// Where on a box's top face the gripper goes: `centre`, or `centre-then-front` (the
    /// centre's candidates, then a point near the face's front edge). The thesis does not say
    /// where on the top surface (§1.3.2).
    #[arg(long, value_enum, default_value_t = TopGraspArg::Centre)]
    pub top_grasp: TopGraspArg,
    /// How the robot's links are shaped for collision checking: `capsules` (the URDFs',
    /// each holding its vendor mesh) or `hulls` (the convex hull of each link's vendor
    /// collision mesh, robots/hulls; tighter, slower to check).
    #[arg(long, value_enum, default_value_t = GeometryArg::Capsules)]
    pub geometry: GeometryArg,
    /// The link geometry the ready pose is chosen in [default: --geometry's]. With
    /// `--geometry hulls --ready-geometry capsules` every run starts from the ready pose the
    /// capsules give, so only the checks change.
    #[arg(long, value_enum)]
    pub ready_geometry: Option<GeometryArg>,
    /// Where on the mobile base a box is put down: `fixed` (one spot, 0.1 m ahead of the base
    /// centre and 0.25 m right of it, for every robot and mount) or `reachable` (per robot and
    /// mount, the spot on the base's right half nearest that one where a box held by each face
    /// has a level, collision-free configuration). The thesis says only "on the right side of
    /// the mobile base" (§1.3.2).
    #[arg(long, value_enum, default_value_t = DepositArg::Fixed)]
    pub deposit: DepositArg,
    /// Grasp configurations tried per face of a box: the collision-free IK solutions nearest
    /// the ready pose [default: 3]. The thesis does not say how many MoveIt tried.
    #[arg(long, value_name = "N")]
    pub candidates_per_side: Option<usize>,
}

/// `--deposit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DepositArg {
    /// `plan::depal::DepositRule::Fixed`.
    Fixed,
    /// `plan::depal::DepositRule::Reachable`.
    Reachable,
}

impl DepositArg {
    fn option(self) -> plan::depal::DepositRule {
        match self {
            DepositArg::Fixed => plan::depal::DepositRule::Fixed,
            DepositArg::Reachable => plan::depal::DepositRule::Reachable,
        }
    }
}

/// `--geometry`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GeometryArg {
    /// `robots::LinkGeometry::Capsules`.
    Capsules,
    /// `robots::LinkGeometry::Hulls`.
    Hulls,
}

impl GeometryArg {
    fn option(self) -> robots::LinkGeometry {
        match self {
            GeometryArg::Capsules => robots::LinkGeometry::Capsules,
            GeometryArg::Hulls => robots::LinkGeometry::Hulls,
        }
    }
}

/// `--top-grasp`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TopGraspArg {
    /// `plan::depal::TopGrasp::Centre`.
    Centre,
    /// `plan::depal::TopGrasp::CentreThenFront`.
    CentreThenFront,
}

impl TopGraspArg {
    fn option(self) -> plan::depal::TopGrasp {
        match self {
            TopGraspArg::Centre => plan::depal::TopGrasp::Centre,
            TopGraspArg::CentreThenFront => plan::depal::TopGrasp::CentreThenFront,
        }
    }
}

/// `--edges`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Edges {
    /// `plan::EdgeValidation::Rake`.
    Rake,
    /// `plan::EdgeValidation::Certified`.
    Certified,
}

impl Edges {
    fn validation(self) -> plan::EdgeValidation {
        match self {
            Edges::Rake => plan::EdgeValidation::Rake,
            Edges::Certified => plan::EdgeValidation::Certified,
        }
    }
}

/// `palletwin study merge`.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// The shards' runs.csv files.
    #[arg(required = true, value_name = "CSV")]
    pub files: Vec<PathBuf>,
    /// Output folder for runs.csv, tables.md and the figures.
    #[arg(long, value_name = "DIR", default_value = DEFAULT_OUT)]
    pub out: PathBuf,
}

/// One run's cell: what `palletwin plan` plans in.
#[derive(Debug, Clone, clap::Args)]
pub struct SpecFlags {
    /// Robot id: ur10, ur10e, crx10ia, crx10ia_l, h2515, hc20dt.
    #[arg(long, required_unless_present = "scenario")]
    pub robot: Option<String>,
    /// Mount: HC, VC, VRC.
    #[arg(long, required_unless_present = "scenario")]
    pub mount: Option<String>,
    /// Placement policy: cp-fixed, cp-centered (HC, VC), cp-shifted (VRC).
    #[arg(long, required_unless_present = "scenario")]
    pub policy: Option<String>,
    /// Pallet: low, medium, high.
    #[arg(long, required_unless_present = "scenario")]
    pub pallet: Option<String>,
    /// Base top height h (m, 0 to 0.8).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "scenario")]
    pub h: Option<String>,
    /// Distance d to the pallet (m, 0 to 2).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "scenario")]
    pub d: Option<String>,
}

impl SpecFlags {
    /// The run these flags name; an input error for a combination the study leaves out.
    pub fn spec(&self) -> Result<DepalSpec, Failure> {
        let one = |flag: &str, s: &str, range, what| -> Result<f64, Failure> {
            match study::parse_values(flag, s, range, what)
                .map_err(Failure::Input)?
                .as_slice()
            {
                [v] => Ok(*v),
                _ => Err(Failure::Input(format!("{flag}: give one number (m)"))),
            }
        };
        let flag = |v: &Option<String>, name: &str| -> Result<String, Failure> {
            v.clone().ok_or_else(|| {
                Failure::Input(format!("{name}: give it, or a scenario file to plan in"))
            })
        };
        let (robot, mount, policy, pallet, h, d) = (
            flag(&self.robot, "--robot")?,
            flag(&self.mount, "--mount")?,
            flag(&self.policy, "--policy")?,
            flag(&self.pallet, "--pallet")?,
            flag(&self.h, "--h")?,
            flag(&self.d, "--d")?,
        );
        let spec = DepalSpec {
            robot: robot
                .parse()
                .map_err(|e: String| Failure::Input(format!("--robot: {e}")))?,
            mount: mount
                .parse()
                .map_err(|e: String| Failure::Input(format!("--mount: {e}")))?,
            policy: policy
                .parse()
                .map_err(|e: String| Failure::Input(format!("--policy: {e}")))?,
            pallet: pallet
                .parse()
                .map_err(|e: String| Failure::Input(format!("--pallet: {e}")))?,
            h: one("--h", &h, H_RANGE, "the base top height h")?,
            d: one("--d", &d, D_RANGE, "the distance to the pallet d")?,
        };
        if !study::valid(spec.robot, spec.mount, spec.policy) {
            return Err(Failure::Input(format!(
                "--robot {} --mount {} --policy {}: not a combination of the study ({}); change \
                 --mount or --policy",
                spec.robot.as_str(),
                spec.mount.as_str(),
                spec.policy.as_str(),
                study::VALID_COMBINATIONS
            )));
        }
        Ok(spec)
    }
}

/// `palletwin plan`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlanArgs {
    /// A scenario file to plan in (rack or cart cell) instead of the grid's flags.
    #[arg(value_name = "SCENARIO", conflicts_with_all = ["robot", "mount", "policy", "pallet", "h", "d"])]
    pub scenario: Option<PathBuf>,
    #[command(flatten)]
    /// The cell.
    pub spec: SpecFlags,
    /// Write the planned motion, timed within the arm's joint limits, as CSV: `t` (s), `q1`..`q6`
    /// (rad), `qd1`..`qd6` (rad/s), one row per control period.
    #[arg(long, value_name = "FILE")]
    pub trajectory: Option<PathBuf>,
    /// The box to extract (`rack/7`) [default: the pipeline's first, the closest to the
    /// initial TCP].
    #[arg(long = "box", value_name = "NAME")]
    pub box_name: Option<String>,
    /// Seed of the planners [default: the pipeline's seed for that box].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print JSON: outcome, box, side, planning time, collision checks, motion time, and the
    /// path segment by segment (waypoints in rad).
    #[arg(long)]
    pub json: bool,
    /// Boxes already taken off the pallet, comma-separated (`rack/108,rack/109`): the query
    /// runs in the load they leave (rack cells).
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub taken: Vec<String>,
    /// How the robot's links are shaped for collision checking (as `study depal --geometry`).
    #[arg(long, value_enum, default_value_t = GeometryArg::Capsules)]
    pub geometry: GeometryArg,
    /// Where on the mobile base the box is put down (as `study depal --deposit`).
    #[arg(long, value_enum, default_value_t = DepositArg::Fixed)]
    pub deposit: DepositArg,
    /// Also list every grasp candidate of the box, side by side, with the bodies it collides
    /// with at the planner's margin (why a box fails at `grasp_in_collision`).
    #[arg(long)]
    pub why: bool,
}

fn threads(args: &DepalArgs) -> Result<usize, Failure> {
    match args.threads {
        Some(0) => Err(Failure::Input(
            "--threads: at least 1 (or leave it out for one per core)".into(),
        )),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// A bar over `len` runs drawn with `template`, redrawn between runs too (one can take a while).
fn progress_bar(len: usize, template: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len as u64).with_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(500));
    bar
}

fn out_dir(flag: &str, dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::Input(format!("{flag} {}: {e}", dir.display())))
}

/// What `study depal` and `study merge` print: where the files went, then the tables.
fn report(outputs: &study::Outputs, head: &str) -> String {
    let mut s = format!("{head}\n");
    for p in &outputs.written {
        s += &format!("wrote {}\n", p.display());
    }
    for why in &outputs.skipped {
        s += &format!("skipped {why}\n");
    }
    s + "\n" + &outputs.tables
}

/// `palletwin study depal`: run the selection, write runs.csv, tables.md and the figures.
pub fn depal(args: &DepalArgs) -> Result<String, Failure> {
    let selection = args.selection.selection()?;
    let specs = selection.specs().map_err(Failure::Input)?;
    let threads = threads(args)?;
    if args.max_boxes == Some(0) {
        return Err(Failure::Input("--max-boxes: at least 1".into()));
    }
    if args.candidates_per_side == Some(0) {
        return Err(Failure::Input(
            "--candidates-per-side: at least 1 (a face with no candidate is never grasped)".into(),
        ));
    }
    if args.max_search_failures == Some(0) {
        return Err(Failure::Input(
            "--max-search-failures: at least 1 (every candidate gets one search)".into(),
        ));
    }
    let ready_near = ready_near(args, &specs)?;
    let opts = DepalOptions {
        ready_near,
        max_boxes: args.max_boxes,
        max_search_failures: args
            .max_search_failures
            .unwrap_or(DepalOptions::default().max_search_failures),
        edge_validation: args.edges.validation(),
        top_grasp: args.top_grasp.option(),
        geometry: args.geometry.option(),
        ready_geometry: args.ready_geometry.map(GeometryArg::option),
        deposit: args.deposit.option(),
        candidates_per_side: args
            .candidates_per_side
            .unwrap_or(DepalOptions::default().candidates_per_side),
        ..DepalOptions::default()
    };
    if args.json {
        return depal_json(args, &selection, &specs, &opts);
    }
    if args.physics {
        return depal_physics(args, &specs, threads);
    }
    if args.box_mass.is_some() {
        return Err(Failure::Input(
            "--box-mass: the kinematic study does not simulate masses; add --physics".into(),
        ));
    }
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
    out_dir("--out", &dir)?;
    let journal_path = dir.join(study::Journal::file_name(
        args.max_boxes,
        opts.max_search_failures,
        opts.ready_near.as_ref(),
    ));
    check_provenance(args, &dir, &journal_path, &selection, &opts)?;
    let previous = dir.join("runs.csv");
    if previous.exists() && !args.force {
        let rows =
            study::read_rows(&previous).map_err(|e| Failure::Input(format!("--out: {e}")))?;
        let other = study::Resume::split(rows, &specs).foreign;
        if other > 0 {
            return Err(Failure::Input(format!(
                "--out {}: its runs.csv holds {other} runs of another selection, which this \
                 study would replace; fix: give another --out, or add --force to replace them",
                dir.display()
            )));
        }
    }
    let bar = progress_bar(
        specs.len(),
        "{spinner} depal {bar:30} {pos}/{len} runs, {per_sec}, ETA {eta} [{elapsed_precise}]",
    );
    // Finished runs go to the journal at once; a rerun with the same --out resumes from it.
    let (journal, done_before) =
        study::Journal::open(&journal_path).map_err(|e| Failure::Input(format!("--out: {e}")))?;
    let (box_journal, _) = depal_boxes::Journal::open(&depal_boxes::journal_path(&journal_path))
        .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    let study::Resume {
        rows: resumed,
        todo,
        foreign,
    } = study::Resume::split(done_before, &specs);
    let already = resumed.len();
    if already > 0 {
        eprintln!(
            "study depal: resuming from {}: {already} of {} runs already done",
            journal_path.display(),
            specs.len()
        );
        bar.inc(already as u64);
        // The resumed runs took no time now: the rate must come from this session's runs.
        bar.reset_eta();
    }
    let journal_error = std::sync::Mutex::new(None::<String>);
    let t0 = Instant::now();
    let stamp = provenance(args, &selection, &opts);
    let new_rows = study::run_rows(&todo, &opts, threads, &stamp, &|row, boxes| {
        if let Err(e) = box_journal
            .append(boxes)
            .and_then(|()| journal.append(std::slice::from_ref(row)))
        {
            journal_error
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .get_or_insert(e);
        }
        bar.inc(1);
        super::report_progress(&bar, "study depal", already as u64, t0);
    })
    .map_err(Failure::Job)?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let ran = new_rows.len();
    let mut rows = resumed;
    rows.extend(new_rows);
    study::sort_like(&mut rows, &specs);
    let outputs = study::write_outputs(&dir, &rows, &preamble(args, specs.len()))
        .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    // The boxes of the same runs, from the box journal (this session's runs and the resumed
    // ones; a journal from before boxes.csv existed has none for its runs).
    let journal_boxes = depal_boxes::read_rows(box_journal.path())
        .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    let (box_rows, without_boxes) = depal_boxes::select(journal_boxes, &specs);
    depal_boxes::write_rows(&dir.join("boxes.csv"), &box_rows)
        .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    if !without_boxes.is_empty() {
        eprintln!(
            "study depal: boxes.csv lacks {} of the {} runs (resumed from a journal without their boxes)",
            without_boxes.len(),
            specs.len()
        );
    }
    // runs.csv now holds every run of the selection: the journals have done their job, unless
    // they hold rows of another selection or could not be written completely (then they are
    // kept: nothing is lost).
    match journal_error
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
    {
        Some(e) => eprintln!("study depal: the journal was not fully written ({e}); kept"),
        None if foreign > 0 => eprintln!(
            "study depal: {} kept: it holds {foreign} rows outside this selection",
            journal.path().display()
        ),
        None => {
            let paths = [
                journal.path().to_path_buf(),
                box_journal.path().to_path_buf(),
            ];
            drop(journal);
            drop(box_journal);
            for path in paths {
                std::fs::remove_file(&path)
                    .map_err(|e| Failure::Input(format!("--out: {}: {e}", path.display())))?;
            }
        }
    }
    Ok(report(
        &outputs,
        &format!(
            "{ran} runs on {threads} thread{} in {wall:.1} s ({:.2} runs/s){}",
            if threads == 1 { "" } else { "s" },
            ran as f64 / wall.max(1e-9),
            if rows.len() > ran {
                format!(", {} resumed from the journal", rows.len() - ran)
            } else {
                String::new()
            }
        ),
    ))
}

/// What the rows of `study depal` with `args` depend on besides the selection: the options
/// that change them.
fn provenance(
    args: &DepalArgs,
    selection: &Selection,
    opts: &DepalOptions,
) -> palletwin::provenance::Provenance {
    let options = std::collections::BTreeMap::from([
        (
            "max_boxes".to_string(),
            args.max_boxes.map_or("all".into(), |n| n.to_string()),
        ),
        (
            "max_search_failures".to_string(),
            opts.max_search_failures.to_string(),
        ),
        (
            "ready_near".to_string(),
            args.ready_near.clone().unwrap_or_else(|| "default".into()),
        ),
        (
            "edges".to_string(),
            format!("{:?}", args.edges).to_lowercase(),
        ),
    ]);
    // Recorded only when it is not the default, so that studies made before the option
    // existed keep their provenance.
    let mut options = options;
    if args.top_grasp != TopGraspArg::Centre {
        options.insert("top_grasp".into(), "centre-then-front".into());
    }
    if args.geometry != GeometryArg::Capsules {
        options.insert("geometry".into(), opts.geometry.as_str().into());
    }
    if let Some(g) = opts.ready_geometry {
        options.insert("ready_geometry".into(), g.as_str().into());
    }
    if args.deposit != DepositArg::Fixed {
        options.insert("deposit".into(), "reachable".into());
    }
    if opts.candidates_per_side != DepalOptions::default().candidates_per_side {
        options.insert(
            "candidates_per_side".into(),
            opts.candidates_per_side.to_string(),
        );
    }
    let mut p = palletwin::provenance::Provenance::new(
        "depal",
        options,
        selection.shard.map(|s| s.to_string()),
    );
    p.geometry = palletwin::provenance::geometry_of(opts.geometry);
    p
}

/// Record in `dir` how its rows are planned; a folder whose journal or runs.csv were planned
/// by another revision or with other options is refused (its rows would be mixed with these),
/// unless `--force` replaces them.
fn check_provenance(
    args: &DepalArgs,
    dir: &Path,
    journal: &Path,
    selection: &Selection,
    opts: &DepalOptions,
) -> Result<(), Failure> {
    let this = provenance(args, selection, opts);
    let recorded = palletwin::provenance::Provenance::read(dir).map_err(Failure::Input)?;
    let has_rows = journal.exists() || dir.join("runs.csv").exists();
    if let Some(old) = recorded
        && has_rows
        && !args.force
        && let Some(why) = old.difference(&this)
    {
        return Err(Failure::Input(format!(
            "--out {}: its runs were planned differently ({why}); fix: give another --out, or \
             add --force to replace them",
            dir.display()
        )));
    }
    this.write(dir)
        .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    Ok(())
}

/// `study depal --physics`: each run kinematic and in physics, physics.csv and physics.md.
fn depal_physics(args: &DepalArgs, specs: &[DepalSpec], threads: usize) -> Result<String, Failure> {
    if args.ready_near.is_some()
        || args.max_search_failures.is_some()
        || args.top_grasp != TopGraspArg::Centre
        || args.geometry != GeometryArg::Capsules
        || args.ready_geometry.is_some()
        || args.deposit != DepositArg::Fixed
        || args.candidates_per_side.is_some()
    {
        return Err(Failure::Input(
            "--physics runs the planner's defaults: leave out --ready-near, --max-search-failures, --top-grasp, --geometry, --ready-geometry, --deposit and --candidates-per-side"
                .into(),
        ));
    }
    let box_mass = match args.box_mass {
        None => world::LoadConfig::thesis_ch1(1).box_mass,
        Some(m) if m.is_finite() && m > 0.0 && m <= 50.0 => m,
        Some(m) => {
            return Err(Failure::Input(format!(
                "--box-mass: {m} kg is not a box mass; give a number in (0, 50] kg"
            )));
        }
    };
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
    out_dir("--out", &dir)?;
    let bar = progress_bar(
        specs.len(),
        "{spinner} depal --physics {bar:30} {pos}/{len} cells, ETA {eta} [{elapsed_precise}]",
    );
    let t0 = Instant::now();
    let rows =
        palletwin::depal_physics::run_cells(specs, box_mass, args.max_boxes, threads, &|_| {
            bar.inc(1);
            super::report_progress(&bar, "study depal --physics", 0, t0);
        })
        .map_err(Failure::Job)?;
    bar.finish_and_clear();
    let csv = dir.join("physics.csv");
    palletwin::depal_physics::write_rows(&csv, &rows).map_err(Failure::Input)?;
    let table = palletwin::depal_physics::agreement_table(&rows);
    let md = dir.join("physics.md");
    std::fs::write(&md, &table)
        .map_err(|e| Failure::Input(format!("--out: {}: {e}", md.display())))?;
    Ok(format!(
        "{} cells in {:.1} s: {} and {}\n\n{table}",
        rows.len(),
        t0.elapsed().as_secs_f64(),
        csv.display(),
        md.display()
    ))
}

/// `--ready-near` in radians, checked: six finite angles, and one robot in the selection.
fn ready_near(args: &DepalArgs, specs: &[DepalSpec]) -> Result<Option<robots::Joints>, Failure> {
    let Some(s) = &args.ready_near else {
        return Ok(None);
    };
    let q = super::numbers::<6>("--ready-near", s, "joint angles, deg")?;
    let mut robots: Vec<&str> = specs.iter().map(|s| s.robot.as_str()).collect();
    robots.sort_unstable();
    robots.dedup();
    if robots.len() > 1 {
        return Err(Failure::Input(format!(
            "--ready-near: a joint configuration is one robot's, and the selection has {} ({}): \
             select one with --robots",
            robots.len(),
            robots.join(", ")
        )));
    }
    Ok(Some(q.map(f64::to_radians)))
}

/// What was run, for the top of tables.md.
fn preamble(args: &DepalArgs, runs: usize) -> String {
    let f = &args.selection;
    let mut parts = Vec::new();
    for (flag, v) in [
        ("--robots", &f.robots),
        ("--mounts", &f.mounts),
        ("--policies", &f.policies),
        ("--pallets", &f.pallets),
        ("--h", &f.h),
        ("--d", &f.d),
        ("--shard", &f.shard),
    ] {
        if let Some(v) = v {
            parts.push(format!("{flag} {v}"));
        }
    }
    if let Some(n) = args.max_boxes {
        parts.push(format!("--max-boxes {n}"));
    }
    if let Some(n) = args.max_search_failures {
        parts.push(format!("--max-search-failures {n}"));
    }
    if let Some(q) = &args.ready_near {
        parts.push(format!("--ready-near {q}"));
    }
    let o = DepalOptions::default();
    let retries = args.max_search_failures.unwrap_or(o.max_search_failures);
    format!(
        "`palletwin study depal{}{}`: {runs} runs. Planner: margin {} mm, tilt tolerance {:.0} deg, \
         RRT-Connect budgets {} (pick) and {} (transport) iterations, {} grasp candidates per side, \
         a candidate given up after {} failed searches.{}",
        if parts.is_empty() { "" } else { " " },
        parts.join(" "),
        o.margin * 1e3,
        o.tilt_tolerance.to_degrees(),
        o.pick_iterations,
        o.transport_iterations,
        o.candidates_per_side,
        retries,
        if args.max_boxes.is_some() {
            " Runs stopped early by --max-boxes: Succ. and % top count only runs that emptied the pallet."
        } else {
            ""
        }
    )
}

/// `study depal --json`: the one run, box by box.
fn depal_json(
    args: &DepalArgs,
    selection: &Selection,
    specs: &[DepalSpec],
    opts: &DepalOptions,
) -> Result<String, Failure> {
    let [spec] = specs else {
        return Err(Failure::Input(format!(
            "--json prints one run, and the selection has {}: narrow it to one value each of \
             --robots, --mounts, --policies, --pallets, --h and --d",
            specs.len()
        )));
    };
    if let Some(dir) = &args.out {
        out_dir("--out", dir)?;
    }
    let r =
        plan::depal::run(spec, opts).map_err(|e| Failure::Job(format!("{}: {e}", spec.label())))?;
    let mut row = StudyRow::from_result(&r);
    row.stamp(&provenance(args, selection, opts));
    if let Some(dir) = &args.out {
        study::write_outputs(dir, std::slice::from_ref(&row), &preamble(args, 1))
            .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    }
    let failures: serde_json::Map<String, serde_json::Value> = plan::depal::FailureStage::ALL
        .iter()
        .zip(r.failures)
        .map(|(s, n)| (s.as_str().to_string(), json!(n)))
        .collect();
    let boxes: Vec<serde_json::Value> = r
        .extracted
        .iter()
        .map(|b| {
            json!({
                "name": b.name,
                "layer": b.layer,
                "side": b.side.as_str(),
                "planning_time_s": b.planning_time_s,
                "collision_checks": b.collision_checks,
                "motion_time_s": b.motion_time_s,
            })
        })
        .collect();
    let v = json!({
        "robot": spec.robot.as_str(),
        "mount": spec.mount.as_str(),
        "policy": spec.policy.as_str(),
        "pallet": spec.pallet.as_str(),
        "h": spec.h,
        "d": spec.d,
        "seed": spec.seed(),
        "boxes_total": r.boxes_total,
        "boxes_extracted": r.extracted.len(),
        "complete": r.complete(),
        "grasp_sides": {
            "top": row.top,
            "front": row.front,
            "left": row.left,
            "right": row.right,
        },
        "failed_attempts": r.failed_attempts,
        "not_started": r.not_started,
        "failures": failures,
        "collision_checks": r.collision_checks,
        "wall_time_s": r.wall_time_s,
        "boxes": boxes,
    });
    let text = serde_json::to_string_pretty(&v).map_err(|e| Failure::Job(e.to_string()))?;
    Ok(format!("{text}\n"))
}

/// `palletwin study merge`: shard CSVs into one runs.csv, with the tables and figures.
pub fn merge(args: &MergeArgs) -> Result<String, Failure> {
    let provenance = palletwin::provenance::common(&args.files).map_err(Failure::Input)?;
    let rows = study::merge(&args.files).map_err(Failure::Input)?;
    out_dir("--out", &args.out)?;
    if let Some(mut p) = provenance {
        p.shard = None;
        p.write(&args.out)
            .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    }
    let files: Vec<String> = args
        .files
        .iter()
        .map(|f| format!("`{}`", f.display()))
        .collect();
    let outputs = study::write_outputs(
        &args.out,
        &rows,
        &format!("`palletwin study merge` of {}.", files.join(", ")),
    )
    .map_err(|e| Failure::Input(format!("--out: {e}")))?;
    // The boxes.csv beside each runs.csv, merged the same way (a study made before boxes.csv
    // existed has none).
    let beside: Vec<PathBuf> = args
        .files
        .iter()
        .map(|f| f.with_file_name("boxes.csv"))
        .collect();
    if beside.iter().all(|b| b.exists()) {
        let mut all = Vec::new();
        for b in &beside {
            all.extend(depal_boxes::read_rows(b).map_err(Failure::Input)?);
        }
        let specs: Vec<DepalSpec> = rows.iter().map(StudyRow::spec).collect();
        let (boxes, missing) = depal_boxes::select(all, &specs);
        depal_boxes::write_rows(&args.out.join("boxes.csv"), &boxes)
            .map_err(|e| Failure::Input(format!("--out: {e}")))?;
        if !missing.is_empty() {
            eprintln!(
                "study merge: boxes.csv lacks {} of the {} runs",
                missing.len(),
                specs.len()
            );
        }
    } else {
        eprintln!(
            "study merge: not every runs.csv has a boxes.csv beside it; no boxes.csv written"
        );
    }
    Ok(report(
        &outputs,
        &format!(
            "{} runs from {} file{}",
            rows.len(),
            args.files.len(),
            if args.files.len() == 1 { "" } else { "s" }
        ),
    ))
}

/// `palletwin plan`: plan the extraction of one box from the full pallet, as the pipeline's
/// first attempt at it does, in a grid cell (the flags) or a rack scenario (with the planner
/// settings `palletwin run` executes); in a cart scenario, the transfer from the home to the
/// pre-grasp above the box. A query that finds no motion prints its document and exits 1.
pub fn plan(args: &PlanArgs) -> Result<String, Failure> {
    let scenario = match &args.scenario {
        Some(p) => Some(super::scenario::load(p)?),
        None => None,
    };
    if let Some(s) = &scenario
        && matches!(s.cell, world::CellConfig::Cart(_))
    {
        return plan_cart(args, s);
    }
    let geometry = args.geometry.option();
    let deposit = args.deposit.option();
    if let Some(s) = &scenario
        && args.deposit != DepositArg::Fixed
    {
        return Err(Failure::Input(format!(
            "{}: --deposit is for the grid's cells; a scenario file puts the box where its \
             `cell.rack.deposit` says (set that instead)",
            s.name
        )));
    }
    let cell = match &scenario {
        Some(s) => DepalCell::for_scenario(
            s,
            &DepalOptions {
                geometry,
                deposit,
                ..palletwin::episode::physical_depal_options()
            },
        )
        .map_err(|e| Failure::Job(format!("{}: {e}", s.name)))?,
        None => {
            let spec = args.spec.spec()?;
            DepalCell::new(
                &spec,
                &DepalOptions {
                    geometry,
                    deposit,
                    ..DepalOptions::default()
                },
            )
            .map_err(|e| Failure::Job(format!("{}: {e}", spec.label())))?
        }
    };
    let spec = cell.spec;
    let boxes = &cell.scene.boxes;
    let target = match &args.box_name {
        Some(name) => cell.box_index(name).ok_or_else(|| {
            Failure::Input(format!(
                "--box `{name}`: no such box on the {} pallet; its boxes are {} .. {}",
                spec.pallet.as_str(),
                boxes.first().map_or("", |b| b.name.as_str()),
                boxes.last().map_or("", |b| b.name.as_str()),
            ))
        })?,
        None => cell
            .first_target()
            .ok_or_else(|| Failure::Job(format!("{}: the pallet has no box", spec.label())))?,
    };
    let mut removed = vec![false; boxes.len()];
    for name in &args.taken {
        let i = cell.box_index(name).ok_or_else(|| {
            Failure::Input(format!(
                "--taken `{name}`: no such box on the {} pallet; its boxes are {} .. {}",
                spec.pallet.as_str(),
                boxes.first().map_or("", |b| b.name.as_str()),
                boxes.last().map_or("", |b| b.name.as_str()),
            ))
        })?;
        if i == target {
            return Err(Failure::Input(format!(
                "--taken `{name}` is the box to extract (--box); leave it out of --taken"
            )));
        }
        removed[i] = true;
    }
    let name = boxes[target].name.clone();
    let seed = args.seed.unwrap_or_else(|| cell.target_seed(target));
    let t0 = Instant::now();
    let (extraction, checks, failures, reason) = match cell.home() {
        Some(home) => {
            let mut times = plan::depal::SearchTimes::default();
            let (e, checks, failures) = cell.extract(
                target,
                &removed,
                &home,
                seed,
                &mut Memo::default(),
                &mut times,
            );
            (e, checks, failures, None)
        }
        None => (
            None,
            0,
            Vec::new(),
            Some("no collision-free initial configuration"),
        ),
    };
    let planning_time_s = t0.elapsed().as_secs_f64();
    let motion_time_s = extraction.as_ref().map(|e| cell.motion_time(e));
    if let (Some(path), Some(e)) = (&args.trajectory, &extraction) {
        let waypoints: Vec<robots::Joints> = e
            .segments()
            .into_iter()
            .flat_map(|(_, p)| p.waypoints.iter().copied())
            .collect();
        write_trajectory(path, &cell.robot, &waypoints)?;
    }
    let failures: Vec<&str> = failures.iter().map(|f| f.as_str()).collect();
    if args.json {
        let path: Vec<serde_json::Value> = extraction
            .iter()
            .flat_map(|e| e.segments())
            .map(|(segment, p)| json!({"segment": segment, "waypoints": p.waypoints}))
            .collect();
        let v = json!({
            "spec": {
                "robot": spec.robot.as_str(),
                "mount": spec.mount.as_str(),
                "policy": spec.policy.as_str(),
                "pallet": spec.pallet.as_str(),
                "h": spec.h,
                "d": spec.d,
                "seed": spec.seed(),
            },
            "planner_seed": seed,
            "outcome": if extraction.is_some() { "extracted" } else { "failed" },
            "reason": reason,
            "box": name,
            "side": extraction.as_ref().map(|e| e.side.as_str()),
            "planning_time_s": planning_time_s,
            "collision_checks": checks,
            "motion_time_s": motion_time_s,
            "failures": failures,
            "home": cell.home(),
            "deposit": cell.deposit(),
            "path": path,
        });
        let mut v = v;
        if args.why {
            v["grasp_candidates"] = cell
                .grasp_contacts(target, &removed)
                .into_iter()
                .map(|c| {
                    let deposits: Vec<_> = c
                        .deposits
                        .iter()
                        .map(|(q, contacts)| json!({"q": q, "contacts": contacts}))
                        .collect();
                    json!({"side": c.side.as_str(), "q": c.q, "contacts": c.contacts,
                           "deposits": deposits})
                })
                .collect();
        }
        let text = serde_json::to_string_pretty(&v).map_err(|e| Failure::Job(e.to_string()))?;
        if extraction.is_none() {
            return Err(Failure::Report {
                document: format!("{text}\n"),
                message: format!(
                    "{}, box {name}: no extraction ({})",
                    spec.label(),
                    reason.unwrap_or("every grasp side failed")
                ),
            });
        }
        return Ok(format!("{text}\n"));
    }
    let mut s = format!("{}, box {name}: ", spec.label());
    match &extraction {
        Some(e) => {
            s += &format!(
                "extracted with a {} grasp; planning {planning_time_s:.3} s, {checks} collision \
                 checks, motion {:.2} s\n  waypoints:",
                e.side.as_str(),
                motion_time_s.unwrap_or(f64::NAN)
            );
            for (segment, p) in e.segments() {
                s += &format!(" {segment} {}", p.waypoints.len());
            }
            s += "\n";
        }
        None => {
            s += &format!(
                "failed ({}); planning {planning_time_s:.3} s, {checks} collision checks\n",
                reason.unwrap_or("every grasp side failed")
            );
        }
    }
    if !failures.is_empty() {
        s += &format!("  failed candidates: {}\n", failures.join(", "));
    }
    if args.why {
        let [x, y, _] = cell.deposit();
        s += &format!("  deposit: ({x:.2}, {y:.2}) m on the mobile base\n");
        s += &grasp_contacts_text(&cell, target, &removed);
    }
    // No extraction is a job that ran and failed.
    match extraction {
        Some(_) => Ok(s),
        None => Err(Failure::Job(s.trim_end().to_string())),
    }
}

/// `plan --why`: each grasp candidate of box `target`, its joints in degrees and what it
/// collides with.
fn grasp_contacts_text(cell: &DepalCell, target: usize, removed: &[bool]) -> String {
    let candidates = cell.grasp_contacts(target, removed);
    if candidates.is_empty() {
        return "  grasp candidates: none (no IK solution on any face, or no initial configuration)\n"
            .into();
    }
    let mut s = String::from(
        "  grasp candidates (side, joints in deg, collisions at the planner's margin):\n",
    );
    for c in &candidates {
        let q: Vec<String> =
            c.q.iter()
                .map(|v| format!("{:.0}", v.to_degrees()))
                .collect();
        let contacts = if c.contacts.is_empty() {
            "free".to_string()
        } else {
            c.contacts
                .iter()
                .map(|(a, b)| format!("{a}-{b}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        s += &format!("    {} [{}]: {contacts}\n", c.side.as_str(), q.join(", "));
        s += &format!("      deposit: {}\n", deposit_summary(&c.deposits));
    }
    s
}

/// `plan --why`, one grasp candidate's deposit: how many level deposit configurations it has,
/// how many are free, and the pairs the others collide in (with how many configurations each).
fn deposit_summary(deposits: &[(robots::Joints, Vec<(String, String)>)]) -> String {
    if deposits.is_empty() {
        return "no IK solution for the box level on the deposit pose".into();
    }
    let free = deposits.iter().filter(|(_, c)| c.is_empty()).count();
    let mut pairs: std::collections::BTreeMap<String, usize> = Default::default();
    for (_, contacts) in deposits {
        let unique: std::collections::BTreeSet<String> =
            contacts.iter().map(|(a, b)| format!("{a}-{b}")).collect();
        for p in unique {
            *pairs.entry(p).or_default() += 1;
        }
    }
    let mut s = format!("{free} of {} configurations free", deposits.len());
    if !pairs.is_empty() {
        let list: Vec<String> = pairs.iter().map(|(p, n)| format!("{p} x{n}")).collect();
        s += &format!("; the others collide in {}", list.join(", "));
    }
    s
}

/// `plan` in a cart scenario: the transfer from the home to the pre-grasp above `--box` (the
/// source pallet's first box by default), planned as the palletization cycle plans it.
fn plan_cart(args: &PlanArgs, scenario: &world::Scenario) -> Result<String, Failure> {
    if !args.taken.is_empty()
        || args.why
        || args.geometry != GeometryArg::Capsules
        || args.deposit != DepositArg::Fixed
    {
        return Err(Failure::Input(format!(
            "{}: --taken, --why, --geometry and --deposit are for rack cells; a cart scenario plans one transfer",
            scenario.name
        )));
    }
    let cell = palletwin::episode::Cell::new(scenario).map_err(Failure::Job)?;
    let boxes = &cell.scene().boxes;
    let target = match &args.box_name {
        Some(name) => boxes.iter().find(|b| &b.name == name).ok_or_else(|| {
            Failure::Input(format!(
                "--box `{name}`: no such box in scenario `{}`; its boxes are {}",
                scenario.name,
                boxes
                    .iter()
                    .map(|b| b.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?,
        None => boxes
            .first()
            .ok_or_else(|| Failure::Job(format!("{}: the cell has no box", scenario.name)))?,
    };
    let mut planner = control::TransferPlanner::new(
        cell.model(),
        cell.gripper(),
        cell.scene(),
        scenario.robot.home(),
        args.seed.unwrap_or(scenario.seed),
    );
    planner.ignore(&target.name);
    let base_from_box = cell.world_from_base().inverse() * target.world_from_box;
    let tcp = base_from_box * robots::top_grasp_tcp_from_box(&target.size).inverse();
    let flange_from_tcp = cell.gripper().flange_from_tcp;
    let flange =
        |h: f64| tcp * nalgebra::Isometry3::translation(0.0, 0.0, -h) * flange_from_tcp.inverse();
    let home = scenario.robot.home();
    let t0 = Instant::now();
    let result = planner.plan(&home, &flange(0.15), &[flange(0.001)], false);
    // Timed here, so a failed query reports what it cost too.
    let planning_time_s = t0.elapsed().as_secs_f64();
    let (path, failure) = match result {
        Ok(t) => (Some(t.path), None),
        Err(e) => (None, Some(e)),
    };
    if let (Some(file), Some(p)) = (&args.trajectory, &path) {
        write_trajectory(file, cell.model(), &p.waypoints)?;
    }
    let v = json!({
        "scenario": scenario.name,
        "outcome": if path.is_some() { "planned" } else { "failed" },
        "reason": failure,
        "box": target.name,
        "motion": "home to the pre-grasp 0.15 m above the box",
        "planning_time_s": planning_time_s,
        "home": home,
        "path": path.as_ref().map(|p| p.waypoints.clone()),
    });
    let text = if args.json {
        format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| Failure::Job(e.to_string()))?
        )
    } else {
        match &path {
            Some(p) => format!(
                "{}, box {}: home to the pre-grasp planned in {planning_time_s:.3} s, {} waypoints\n",
                scenario.name,
                target.name,
                p.waypoints.len()
            ),
            None => String::new(),
        }
    };
    match failure {
        None => Ok(text),
        Some(why) if args.json => Err(Failure::Report {
            document: text,
            message: format!("{}, box {}: {why}", scenario.name, target.name),
        }),
        Some(why) => Err(Failure::Job(format!(
            "{}, box {}: {why}",
            scenario.name, target.name
        ))),
    }
}

/// Write `waypoints`, timed within `robot`'s joint limits, to `path` as CSV: one row per
/// control period, `t` (s), `q1`..`q6` (rad), `qd1`..`qd6` (rad/s).
fn write_trajectory(
    path: &Path,
    robot: &robots::RobotModel,
    waypoints: &[robots::Joints],
) -> Result<(), Failure> {
    let limits = plan::Limits::of(robot).map_err(|e| Failure::Job(e.to_string()))?;
    let joint_path = plan::JointPath {
        waypoints: waypoints.to_vec(),
    };
    let timed = plan::time_parameterize(&joint_path, &limits, control::skill::TIMING_RESOLUTION)
        .map_err(|e| Failure::Job(format!("the planned path cannot be timed: {e}")))?
        .resample(robots::robot_spec(robot).period);
    let speeds = timed.velocities();
    let mut out = String::from("t,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6\n");
    for (k, (t, q)) in timed.times.iter().zip(&timed.states).enumerate() {
        let qd = speeds.get(k).copied().unwrap_or([0.0; 6]);
        let cells: Vec<String> = std::iter::once(format!("{t:.9}"))
            .chain(q.iter().map(|v| format!("{v:.9}")))
            .chain(qd.iter().map(|v| format!("{v:.9}")))
            .collect();
        out += &cells.join(",");
        out.push('\n');
    }
    std::fs::write(path, out)
        .map_err(|e| Failure::Input(format!("--trajectory {}: {e}", path.display())))
}
