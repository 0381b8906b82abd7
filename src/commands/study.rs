//! `palletwin study estimation`: Tables 4.1 and 4.2 of the thesis reproduced in the twin, the
//! residual error against the number of contacts as a PNG, and the trials as a contact data set.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use palletwin::calibrate::calibrate;
use palletwin::study::{Trial, mode_mass, trial, trial_seed};
use world::GraspOffsetMode;

use crate::Failure;

/// Thesis Table 4.2, (r_xy mm, r_theta deg) per configuration for E-DET, H-DET, E-MAN, H-MAN.
const THESIS_TABLE_4_2: [[(f64, f64); 4]; 24] = [
    [(6.23, 0.55), (4.50, 0.76), (26.55, 6.17), (25.53, 7.84)],
    [(6.16, 0.55), (2.19, 0.76), (9.46, 6.17), (18.47, 7.84)],
    [(4.96, 0.55), (2.51, 0.76), (7.33, 6.17), (6.02, 7.84)],
    [(4.00, 0.58), (3.46, 0.89), (24.63, 6.30), (24.72, 10.99)],
    [(6.14, 2.23), (2.22, 7.22), (9.09, 7.42), (16.87, 4.93)],
    [(2.68, 0.67), (1.40, 0.64), (2.47, 4.78), (3.75, 11.04)],
    [(5.10, 2.30), (3.38, 7.23), (5.91, 4.96), (4.35, 13.15)],
    [(5.30, 0.68), (3.21, 0.68), (7.95, 0.29), (4.09, 1.32)],
    [(5.14, 0.48), (4.01, 0.61), (25.13, 1.74), (24.81, 0.87)],
    [(6.14, 1.01), (2.19, 1.43), (8.99, 2.02), (16.89, 2.12)],
    [(4.97, 1.02), (2.67, 1.15), (8.34, 0.63), (4.34, 1.97)],
    [(2.35, 8.57), (0.77, 4.90), (4.79, 9.80), (4.73, 4.13)],
    [(4.93, 0.31), (2.63, 1.58), (7.81, 4.86), (4.63, 6.29)],
    [(3.82, 0.48), (2.27, 0.61), (4.48, 1.74), (3.61, 0.87)],
    [(0.88, 1.01), (0.65, 1.43), (3.15, 2.02), (2.40, 2.12)],
    [(2.48, 0.96), (1.65, 2.68), (2.07, 6.20), (2.88, 2.36)],
    [(5.28, 0.28), (3.37, 0.73), (7.86, 0.38), (4.17, 0.48)],
    [(4.58, 0.60), (3.61, 0.44), (24.67, 1.43), (24.76, 0.72)],
    [(6.15, 0.44), (2.19, 0.92), (8.95, 1.29), (16.87, 0.57)],
    [(3.36, 1.45), (1.51, 0.80), (3.26, 2.72), (2.49, 0.82)],
    [(5.25, 0.26), (3.22, 0.80), (6.88, 1.31), (3.95, 0.90)],
    [(3.01, 0.26), (1.86, 0.49), (3.39, 1.22), (3.52, 0.38)],
    [(3.01, 0.30), (1.62, 0.41), (1.93, 1.37), (2.84, 0.55)],
    [(2.96, 0.28), (1.62, 0.42), (2.02, 1.78), (2.84, 0.57)],
];

const MODES: [GraspOffsetMode; 4] = [
    GraspOffsetMode::EDet,
    GraspOffsetMode::HDet,
    GraspOffsetMode::EMan,
    GraspOffsetMode::HMan,
];

/// Table and plot label of a mode.
fn label(mode: GraspOffsetMode) -> String {
    mode.as_str().to_uppercase()
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// What `study estimation` was asked for.
#[derive(Debug, Clone, Default)]
pub struct EstimationArgs {
    /// Trials per configuration and mode.
    pub trials: usize,
    /// Configurations, comma separated (`None`: M1 .. M24).
    pub configs: Option<String>,
    /// The Markdown tables.
    pub out: Option<PathBuf>,
    /// The PNG plot (`None`: beside `out`, if given).
    pub plot: Option<PathBuf>,
    /// Folder for `trials.jsonl`.
    pub export: Option<PathBuf>,
    /// With `export`: leave out the wrench windows (about 27 kB per contact), keeping what the
    /// tables and the plot are made of.
    pub no_wrench: bool,
    /// `I/N`: only these trials (`None`: all, or the Slurm array task's shard).
    pub shard: Option<String>,
    /// Run nothing: tabulate the trials of these `trials.jsonl` files (shards).
    pub from: Vec<PathBuf>,
}

/// Fail before minutes of trials, not after, on a path that cannot be written; leaves no new
/// file behind (parent folders stay).
fn check_writable(flag: &str, path: &Path) -> Result<(), Failure> {
    let err = |e: std::io::Error| Failure::Input(format!("{flag} {}: {e}", path.display()));
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(err)?;
    }
    let existed = path.exists();
    // Append: an existing file keeps its content until the study has something to replace it.
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(err)?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// Run the study; write the Markdown tables to `out` (and return them), the plot, the data set.
pub fn estimation(args: &EstimationArgs) -> Result<String, Failure> {
    let trials = args.trials;
    let out = args.out.as_deref();
    if trials == 0 {
        return Err(Failure::Input("--trials: at least 1".into()));
    }
    let plot = png_beside(args.plot.as_deref(), args.out.as_deref())?;
    if !args.from.is_empty() {
        return estimation_from(args, out, plot.as_deref());
    }
    let shard = palletwin::shard::Shard::of_study(args.shard.as_deref()).map_err(Failure::Input)?;
    if shard.is_some() && args.export.is_none() {
        return Err(Failure::Input(
            "--shard: a shard's trials are merged from its trials.jsonl; give --export DIR".into(),
        ));
    }
    let export = args.export.as_ref().map(|d| d.join("trials.jsonl"));
    let names: Vec<String> = match args.configs.as_deref() {
        Some(list) => list.split(',').map(|s| s.trim().to_uppercase()).collect(),
        None => (1..=24).map(|i| format!("M{i}")).collect(),
    };
    for n in &names {
        if control::contacts::configuration(n).is_none() {
            return Err(Failure::Input(format!(
                "--configs: unknown configuration `{n}`; use M1 .. M24"
            )));
        }
    }
    if let Some(p) = &plot {
        check_writable("--plot", p)?;
    }
    if let Some(f) = &export {
        check_writable("--export", f)?;
    }
    if let Some(p) = out {
        check_writable("--out", p)?;
    }
    let base = world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?;
    // The twin's own f_x, f_y for both box masses (thesis §4.3.1).
    let cal = calibrate(&base, &[0.25, 1.6]).map_err(Failure::Job)?;
    let shrink = |mass: f64| cal.shrink(mass);
    let mut jobs = Vec::new();
    for (ci, name) in names.iter().enumerate() {
        let index = name[1..].parse::<usize>().unwrap_or(ci + 1);
        for (mi, mode) in MODES.iter().enumerate() {
            for k in 0..trials {
                jobs.push((name.clone(), index, mi, *mode, trial_seed(mi, k)));
            }
        }
    }
    // A shard: every N-th trial of that order.
    let jobs: Vec<_> = jobs
        .into_iter()
        .enumerate()
        .filter(|(j, _)| shard.is_none_or(|s| s.contains(*j)))
        .map(|(_, job)| job)
        .collect();
    // With --export, finished trials go to a journal at once; a rerun with the same --export
    // takes them from it instead of running them again (a killed Slurm task, resubmitted).
    let mut resumed: std::collections::HashMap<(String, String, u64), Trial> = Default::default();
    let journal = match &args.export {
        None => None,
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure::Input(format!("--export {}: {e}", dir.display())))?;
            let this = palletwin::provenance::Provenance::new(
                "estimation",
                BTreeMap::new(),
                shard.map(|s| s.to_string()),
            );
            let path = dir.join("trials.partial.jsonl");
            if path.exists() {
                if let Some(old) =
                    palletwin::provenance::Provenance::read(dir).map_err(Failure::Input)?
                    && let Some(why) = old.difference(&this)
                {
                    return Err(Failure::Input(format!(
                        "--export {}: its journal's trials were run differently ({why}); fix: \
                         give another --export, or delete {}",
                        dir.display(),
                        path.display()
                    )));
                }
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| Failure::Input(format!("--export {}: {e}", path.display())))?;
                // A line cut short by a kill is the trial that was being written: run it again.
                for t in text
                    .lines()
                    .filter_map(|l| serde_json::from_str::<Trial>(l).ok())
                {
                    resumed.insert((t.configuration.clone(), t.mode.clone(), t.seed), t);
                }
                let known = jobs
                    .iter()
                    .filter(|(n, _, _, m, seed)| {
                        resumed.contains_key(&(n.clone(), m.as_str().to_string(), *seed))
                    })
                    .count();
                eprintln!(
                    "study estimation: resuming from {}: {known} of {} trials already done",
                    path.display(),
                    jobs.len()
                );
            }
            this.write(dir)
                .map_err(|e| Failure::Input(format!("--export: {e}")))?;
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .map_err(|e| Failure::Input(format!("--export {}: {e}", path.display())))?;
            Some((path, Mutex::new(file)))
        }
    };
    let bar = indicatif::ProgressBar::new(jobs.len() as u64).with_style(
        indicatif::ProgressStyle::with_template("{spinner} trials {bar:30} {pos}/{len} ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let results: Mutex<Vec<(usize, Trial)>> = Mutex::new(Vec::new());
    let next = Mutex::new(0usize);
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let j = {
                        let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                        let j = *n;
                        *n += 1;
                        j
                    };
                    let Some((name, _, _, mode, seed)) = jobs.get(j) else {
                        break;
                    };
                    let key = (name.clone(), mode.as_str().to_string(), *seed);
                    let t = match resumed.get(&key) {
                        Some(t) => t.clone(),
                        None => {
                            let t = trial(
                                &base,
                                name,
                                *mode,
                                *seed,
                                shrink(mode_mass(*mode)),
                                export.is_some() && !args.no_wrench,
                            );
                            if let Some((_, file)) = &journal
                                && let Ok(line) = serde_json::to_string(&t)
                            {
                                let mut f = file.lock().unwrap_or_else(|e| e.into_inner());
                                // A journal that cannot be written costs only the resume.
                                let _ = writeln!(f, "{line}").and_then(|()| f.flush());
                            }
                            t
                        }
                    };
                    results
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((j, t));
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(j, _)| *j);
    let trials_done: Vec<Trial> = results.into_iter().map(|(_, t)| t).collect();
    if let Some(f) = &export {
        write_trials(f, &trials_done)
            .map_err(|e| Failure::Input(format!("--export {}: {e}", f.display())))?;
        eprintln!("contact data set: {}", f.display());
        // trials.jsonl holds every trial now: the journal has done its job.
        if let Some((path, file)) = journal {
            drop(file);
            std::fs::remove_file(&path)
                .map_err(|e| Failure::Input(format!("--export {}: {e}", path.display())))?;
        }
    }
    let s = estimation_tables(&trials_done, &names, trials, [shrink(0.25), shrink(1.6)]);
    write_estimation(&s, &trials_done, &names, trials, out, plot.as_deref())?;
    Ok(s)
}

/// `study estimation --from`: the tables and the plot of the trials in shards' trials.jsonl,
/// in the order one run of them all gives (configuration, mode, seed).
fn estimation_from(
    args: &EstimationArgs,
    out: Option<&Path>,
    plot: Option<&Path>,
) -> Result<String, Failure> {
    let mut all: Vec<Trial> = Vec::new();
    let mut seen = std::collections::HashMap::new();
    for (f, line, t) in
        read_shard_rows::<Trial>(&args.from, "a trial of `study estimation --export`")?
    {
        let key = (t.configuration.clone(), t.mode.clone(), t.seed);
        if let Some((g, l)) = seen.insert(key, (f.clone(), line)) {
            return Err(Failure::Input(format!(
                "--from {}: line {line}: trial {} {} seed {} is also in {} line {l}; merge each \
                 shard once",
                f.display(),
                t.configuration,
                t.mode,
                t.seed,
                g.display()
            )));
        }
        all.push(t);
    }
    if all.is_empty() {
        return Err(Failure::Input("--from: the files hold no trial".into()));
    }
    let config_index = |c: &str| c[1..].parse::<usize>().unwrap_or(usize::MAX);
    let mode_index = |m: &str| {
        MODES
            .iter()
            .position(|x| x.as_str() == m)
            .unwrap_or(usize::MAX)
    };
    all.sort_by_key(|t| (config_index(&t.configuration), mode_index(&t.mode), t.seed));
    let mut names: Vec<String> = all.iter().map(|t| t.configuration.clone()).collect();
    names.dedup();
    let mut per_cell: BTreeMap<(String, String), usize> = BTreeMap::new();
    for t in &all {
        *per_cell
            .entry((t.configuration.clone(), t.mode.clone()))
            .or_default() += 1;
    }
    let trials = per_cell.values().copied().max().unwrap_or(0);
    let shrink_of = |mass_mode: &[GraspOffsetMode]| {
        all.iter()
            .find(|t| mass_mode.iter().any(|m| m.as_str() == t.mode))
            .map_or([0.0; 2], |t| t.shrink)
    };
    let shrinks = [
        shrink_of(&[GraspOffsetMode::EDet, GraspOffsetMode::EMan]),
        shrink_of(&[GraspOffsetMode::HDet, GraspOffsetMode::HMan]),
    ];
    let s = estimation_tables(&all, &names, trials, shrinks);
    write_estimation(&s, &all, &names, trials, out, plot)?;
    Ok(s)
}

/// The rows of shards' JSONL files (`what` each line must be), with their file and line, after
/// checking that the shards were run alike (`palletwin::provenance::common`).
fn read_shard_rows<T: serde::de::DeserializeOwned>(
    files: &[PathBuf],
    what: &str,
) -> Result<Vec<(PathBuf, usize, T)>, Failure> {
    palletwin::provenance::common(files).map_err(|e| Failure::Input(format!("--from: {e}")))?;
    let mut rows = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f)
            .map_err(|e| Failure::Input(format!("--from {}: {e}", f.display())))?;
        for (i, line) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let row = serde_json::from_str(line).map_err(|e| {
                Failure::Input(format!(
                    "--from {}: line {}: not {what}: {e}",
                    f.display(),
                    i + 1
                ))
            })?;
            rows.push((f.clone(), i + 1, row));
        }
    }
    Ok(rows)
}

/// Write the tables to `out` and the plot to `plot`.
fn write_estimation(
    s: &str,
    trials_done: &[Trial],
    names: &[String],
    trials: usize,
    out: Option<&Path>,
    plot: Option<&Path>,
) -> Result<(), Failure> {
    if let Some(p) = plot {
        let series = by_contacts(trials_done, names);
        draw_plot(p, &series, trials)
            .map_err(|e| Failure::Job(format!("--plot {}: {e}", p.display())))?;
        eprintln!("plot: {}", p.display());
    }
    if let Some(p) = out {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure::Input(format!("--out {}: {e}", p.display())))?;
        }
        std::fs::write(p, s).map_err(|e| Failure::Input(format!("--out {}: {e}", p.display())))?;
    }
    Ok(())
}

/// Tables 4.1 and 4.2 of `trials_done` (in the order one run gives them) over the
/// configurations `names`, `trials` per configuration and mode, the outline shrunk by
/// `[empty, heavy]`.
fn estimation_tables(
    trials_done: &[Trial],
    names: &[String],
    trials: usize,
    [empty, heavy]: [[f64; 2]; 2],
) -> String {
    let mut s = format!(
        "Trials per configuration and mode: {trials}; outline shrunk by the twin's calibration: empty f_x {:.1} mm, f_y {:.1} mm; heavy f_x {:.1} mm, f_y {:.1} mm.\n\n",
        empty[0] * 1e3,
        empty[1] * 1e3,
        heavy[0] * 1e3,
        heavy[1] * 1e3
    );
    s += "Table 4.1, ground-truth offsets of the picks that sealed (twin / thesis):\n\n| | E-DET | H-DET | E-MAN | H-MAN |\n|---|---|---|---|---|\n";
    let thesis_41 = [(7.04, 0.55), (3.92, 0.76), (28.05, 6.17), (31.62, 7.84)];
    let gt = |m: GraspOffsetMode| {
        let v: Vec<[f64; 3]> = trials_done
            .iter()
            .filter(|t| t.mode == m.as_str())
            .filter_map(|t| t.truth)
            .collect();
        (
            mean(
                &v.iter()
                    .map(|t| (t[0].powi(2) + t[1].powi(2)).sqrt() * 1e3)
                    .collect::<Vec<_>>(),
            ),
            mean(
                &v.iter()
                    .map(|t| t[2].abs().to_degrees())
                    .collect::<Vec<_>>(),
            ),
        )
    };
    let fmt = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2}"));
    s += "| Avg. GT_xy (mm) |";
    for (i, m) in MODES.iter().enumerate() {
        s += &format!(" {} / {:.2} |", fmt(gt(*m).0), thesis_41[i].0);
    }
    s += "\n| Avg. GT_theta (deg) |";
    for (i, m) in MODES.iter().enumerate() {
        s += &format!(" {} / {:.2} |", fmt(gt(*m).1), thesis_41[i].1);
    }
    s += "\n\nTable 4.2, residual error r_xy (mm) and r_theta (deg), twin / thesis; `n` = completed trials:\n\n| config | E-DET r_xy | r_th | H-DET r_xy | r_th | E-MAN r_xy | r_th | H-MAN r_xy | r_th | n |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for name in names {
        let index = name[1..].parse::<usize>().unwrap_or(1);
        let mut row = format!("| {name} |");
        let mut n = Vec::new();
        for (mi, m) in MODES.iter().enumerate() {
            let e: Vec<[f64; 2]> = trials_done
                .iter()
                .filter(|t| &t.configuration == name && t.mode == m.as_str())
                .filter_map(Trial::error)
                .collect();
            let th = THESIS_TABLE_4_2[index - 1][mi];
            row += &format!(
                " {} / {:.2} | {} / {:.2} |",
                fmt(mean(&e.iter().map(|x| x[0] * 1e3).collect::<Vec<_>>())),
                th.0,
                fmt(mean(
                    &e.iter().map(|x| x[1].to_degrees()).collect::<Vec<_>>()
                )),
                th.1
            );
            n.push(e.len().to_string());
        }
        row += &format!(" {} |\n", n.join("/"));
        s += &row;
    }
    let failures: Vec<&Trial> = trials_done.iter().filter(|t| t.failure.is_some()).collect();
    s += &format!(
        "\n{} of {} trials did not complete",
        failures.len(),
        trials_done.len()
    );
    let mut why: std::collections::BTreeMap<String, usize> = Default::default();
    for f in &failures {
        let key = f.failure.clone().unwrap_or_default();
        let key = key.split(" (").next().unwrap_or("").to_string();
        *why.entry(key).or_default() += 1;
    }
    if !why.is_empty() {
        s += ": ";
        s += &why
            .iter()
            .map(|(k, n)| format!("{n} x {k}"))
            .collect::<Vec<_>>()
            .join("; ");
    }
    s += ".\n";
    s
}

/// One JSON line per trial (`palletwin::study::Trial`, docs/contact-datasets.md).
fn write_trials(path: &Path, trials: &[Trial]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    for t in trials {
        serde_json::to_writer(&mut w, t)?;
        w.write_all(b"\n")?;
    }
    w.flush()
}

/// A mode's points: (contact points, mean r_xy m, mean r_theta rad).
type Series = (GraspOffsetMode, Vec<(usize, f64, f64)>);

/// Per mode, the mean residual errors over the configurations of each size (number of contact
/// points), each configuration weighted alike by its own mean over its completed trials.
/// Sizes with no completed trial of the mode are left out.
fn by_contacts(trials: &[Trial], names: &[String]) -> Vec<Series> {
    MODES
        .iter()
        .map(|&mode| {
            let mut sizes: BTreeMap<usize, Vec<[f64; 2]>> = BTreeMap::new();
            for name in names {
                let Some(points) = control::contacts::configuration(name) else {
                    continue;
                };
                let e: Vec<[f64; 2]> = trials
                    .iter()
                    .filter(|t| &t.configuration == name && t.mode == mode.as_str())
                    .filter_map(Trial::error)
                    .collect();
                let xy = mean(&e.iter().map(|x| x[0]).collect::<Vec<_>>());
                let th = mean(&e.iter().map(|x| x[1]).collect::<Vec<_>>());
                if let (Some(xy), Some(th)) = (xy, th) {
                    sizes.entry(points.len()).or_default().push([xy, th]);
                }
            }
            let points = sizes
                .into_iter()
                .filter_map(|(n, v)| {
                    let xy = mean(&v.iter().map(|x| x[0]).collect::<Vec<_>>())?;
                    let th = mean(&v.iter().map(|x| x[1]).collect::<Vec<_>>())?;
                    Some((n, xy, th))
                })
                .collect();
            (mode, points)
        })
        .collect()
}

/// Colour and marker of each mode, in `MODES` order: E solid colours, H darker; DET circles
/// and triangles, MAN squares and crosses, so the lines stay apart in grey print too.
const STYLE: [(plotters::style::RGBColor, Marker); 4] = [
    (plotters::style::RGBColor(31, 119, 180), Marker::Circle),
    (plotters::style::RGBColor(214, 39, 40), Marker::Triangle),
    (plotters::style::RGBColor(44, 160, 44), Marker::Square),
    (plotters::style::RGBColor(148, 103, 189), Marker::Cross),
];

#[derive(Debug, Clone, Copy)]
enum Marker {
    Circle,
    Triangle,
    Square,
    Cross,
}

/// Two panels, r_xy (mm) and r_theta (deg) against the number of contact points.
fn draw_plot(path: &Path, series: &[Series], trials: usize) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let root = BitMapBackend::new(path, (1400, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root
        .titled(
            &format!(
                "In-hand estimation in the twin: residual error against contact points \
                 ({trials} trial{} per configuration and mode)",
                if trials == 1 { "" } else { "s" }
            ),
            ("sans-serif", 24),
        )
        .map_err(e)?;
    let (left, right) = root.split_horizontally(700);
    panel(&left, "Position", "r_xy (mm)", series, |(n, xy, _)| {
        (*n, xy * 1e3)
    })?;
    panel(&right, "Orientation", "r_θ (deg)", series, |(n, _, th)| {
        (*n, th.to_degrees())
    })?;
    root.present().map_err(e)
}

fn panel<DB: plotters::prelude::DrawingBackend>(
    area: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    y_label: &str,
    series: &[Series],
    value: impl Fn(&(usize, f64, f64)) -> (usize, f64),
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let values: Vec<(GraspOffsetMode, Vec<(i32, f64)>)> = series
        .iter()
        .map(|(m, v)| {
            let pts = v
                .iter()
                .map(|p| {
                    let (n, y) = value(p);
                    (n as i32, y)
                })
                .collect();
            (*m, pts)
        })
        .collect();
    let top = values
        .iter()
        .flat_map(|(_, v)| v.iter().map(|p| p.1))
        .fold(0.0f64, f64::max);
    let top = if top > 0.0 { top * 1.15 } else { 1.0 };
    // Ticks at the sizes the configurations have (1, 2, 3, 4, 5, 6, 8, 12).
    let mut sizes: Vec<i32> = (1..=24)
        .filter_map(|i| control::contacts::configuration(&format!("M{i}")))
        .map(|p| p.len() as i32)
        .collect();
    sizes.sort_unstable();
    sizes.dedup();
    let x_max = sizes.last().copied().unwrap_or(12) + 1;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((0..x_max).with_key_points(sizes), 0.0..top)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("contact points of the configuration")
        .y_desc(y_label)
        .bold_line_style(RGBColor(205, 205, 205))
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(1)
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    for (k, (mode, pts)) in values.iter().enumerate() {
        let (colour, marker) = STYLE[k % STYLE.len()];
        let style = ShapeStyle::from(colour).stroke_width(2);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), style))
            .map_err(e)?
            .label(label(*mode))
            .legend(move |(x, y)| {
                EmptyElement::at((x + 10, y))
                    + PathElement::new(vec![(-10, 0), (10, 0)], style)
                    + marker_element(marker, style.filled())
            });
        chart
            .draw_series(
                pts.iter()
                    .map(|p| EmptyElement::at(*p) + marker_element(marker, style.filled())),
            )
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e)?;
    Ok(())
}

/// A marker, in pixels about the point it is drawn at.
fn marker_element<DB: plotters::prelude::DrawingBackend>(
    marker: Marker,
    style: plotters::style::ShapeStyle,
) -> plotters::element::DynElement<'static, DB, (i32, i32)> {
    use plotters::prelude::*;
    match marker {
        Marker::Circle => Circle::new((0, 0), 5, style).into_dyn(),
        Marker::Triangle => TriangleMarker::new((0, 0), 6, style).into_dyn(),
        Marker::Square => Rectangle::new([(-4, -4), (4, 4)], style).into_dyn(),
        Marker::Cross => Cross::new((0, 0), 5, style.stroke_width(2)).into_dyn(),
    }
}

/// Thesis Table 4.3: the configurations in bold in Table 4.2, with the palletization cycle time
/// per box and the estimation time per box (s).
const THESIS_TABLE_4_3: [(&str, f64, f64); 8] = [
    ("M2", 33.34, 2.58),
    ("M3", 35.20, 4.50),
    ("M8", 36.41, 5.88),
    ("M15", 43.26, 8.78),
    ("M20", 42.21, 11.00),
    ("M22", 41.21, 11.02),
    ("M23", 49.46, 14.66),
    ("M24", 49.41, 17.01),
];

/// `palletwin study cycle`.
#[derive(Debug, Clone, Default)]
pub struct CycleArgs {
    /// Configurations, comma separated (`None`: the eight of Table 4.3).
    pub configs: Option<String>,
    /// The Markdown table.
    pub out: Option<PathBuf>,
    /// The Fig. 4.11 split as a PNG (`None`: beside `out`, if given).
    pub plot: Option<PathBuf>,
    /// `I/N`: only these configurations (`None`: all, or the Slurm array task's shard).
    pub shard: Option<String>,
    /// Folder for `cycles.jsonl` (a shard's rows) and `study.json`.
    pub export: Option<PathBuf>,
    /// Run nothing: tabulate the rows of these `cycles.jsonl` files (shards).
    pub from: Vec<PathBuf>,
}

/// One row of Table 4.3: the cycle of one configuration, per box.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct CycleRow {
    /// Configuration.
    config: String,
    /// Its contact points.
    points: usize,
    /// Scenario seed.
    seed: u64,
    /// The outline shrink (m).
    shrink: [f64; 2],
    /// Cycle time per box (s); None when no box finished.
    cycle_s: Option<f64>,
    /// Detection per box (s); None when not modelled (no frame taken).
    detection_s: Option<f64>,
    /// Estimation per box (s).
    estimation_s: Option<f64>,
    /// Mean placement error of the boxes placed (m, rad).
    error_xy_m: f64,
    /// As above, rad.
    error_theta_rad: f64,
    /// Boxes placed, of `boxes`.
    placed: usize,
    /// Boxes of the cycle.
    boxes: usize,
    /// How the episode ended, when not completed.
    ended: Option<String>,
}

/// `palletwin study cycle`: thesis Table 4.3 in the twin. The palletization cycle of the default
/// scenario (three boxes, source to destination pallet) in the E-DET mode (the camera looks at
/// the boxes first, as in the thesis' cycle) for each bold configuration, with the cycle time,
/// the detection and the estimation time per box (simulated s, Fig. 4.11 split) and the
/// placement errors. With a shard, every N-th configuration, its rows to `--export`; with
/// `--from`, the table of shards' rows.
pub fn cycle(args: &CycleArgs) -> Result<String, Failure> {
    if let Some(p) = &args.out {
        check_writable("--out", p)?;
    }
    // A bad --plot is refused before the cycles run.
    let plot = png_beside(args.plot.as_deref(), args.out.as_deref())?;
    let rows = if args.from.is_empty() {
        run_cycles(args)?
    } else {
        read_cycles(&args.from)?
    };
    let s = cycle_table(&rows);
    if let Some(p) = &args.out {
        std::fs::write(p, &s).map_err(|e| Failure::Input(format!("--out {}: {e}", p.display())))?;
    }
    if let Some(p) = plot {
        draw_cycle_split(&p, &rows)
            .map_err(|e| Failure::Job(format!("--plot {}: {e}", p.display())))?;
        eprintln!("plot: {}", p.display());
    }
    Ok(s)
}

/// The plot's path: `plot`, else `out` with the extension .png; a name that does not end in
/// .png is refused.
fn png_beside(plot: Option<&Path>, out: Option<&Path>) -> Result<Option<PathBuf>, Failure> {
    let Some(path) = plot.map(Path::to_path_buf).or_else(|| {
        out.map(|o| {
            let p = o.with_extension("png");
            if p == o {
                o.with_extension("plot.png")
            } else {
                p
            }
        })
    }) else {
        return Ok(None);
    };
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        return Err(Failure::Input(format!(
            "--plot {}: the plot is a PNG; give a file name ending in .png",
            path.display()
        )));
    }
    Ok(Some(path))
}

/// Fig. 4.11 from Table 4.3's rows: per configuration, the cycle time per box split into
/// detection (when the twin modelled it), estimation and the rest, twin beside thesis (the
/// thesis' split from Table 4.3's cycle and estimation times; its detection is inside "rest").
fn draw_cycle_split(path: &Path, rows: &[CycleRow]) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    // (label, [detection, estimation, rest]) per bar, twin then thesis per configuration.
    let mut bars: Vec<(String, bool, [f64; 3])> = Vec::new();
    for r in rows {
        let Some(cycle) = r.cycle_s else { continue };
        let detection = r.detection_s.unwrap_or(0.0);
        let estimation = r.estimation_s.unwrap_or(0.0);
        bars.push((
            r.config.clone(),
            true,
            [
                detection,
                estimation,
                (cycle - detection - estimation).max(0.0),
            ],
        ));
        if let Some(t) = THESIS_TABLE_4_3.iter().find(|t| t.0 == r.config) {
            bars.push((r.config.clone(), false, [0.0, t.2, t.1 - t.2]));
        }
    }
    if bars.is_empty() {
        return Err("no configuration finished a box".into());
    }
    let top = bars
        .iter()
        .map(|b| b.2.iter().sum::<f64>())
        .fold(0.0f64, f64::max)
        * 1.15;
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let n = rows.len() as i32;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Palletization cycle per box, twin (left bar) and thesis (right bar): Fig. 4.11's split",
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..(2 * n) as f64, 0.0..top)
        .map_err(e)?;
    let names: Vec<String> = rows.iter().map(|r| r.config.clone()).collect();
    // Unit 2k..2k+1 is configuration k in the twin, 2k+1..2k+2 in the thesis; the bars are
    // named below the axis by hand (plotters' integer key points overflow on one or two bars).
    chart
        .configure_mesh()
        .disable_x_mesh()
        .max_light_lines(0)
        .x_label_formatter(&|_| String::new())
        .x_desc("configuration (contact points: Table 4.3)")
        .y_desc("time per box (s, simulated for the twin)")
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let colours = [
        RGBColor(120, 120, 200),
        RGBColor(220, 120, 60),
        RGBColor(150, 150, 150),
    ];
    let parts = ["detection", "estimation", "rest of the cycle"];
    for (part, (colour, name)) in colours.into_iter().zip(parts).enumerate() {
        let rects: Vec<_> = bars
            .iter()
            .filter_map(|(config, twin, split)| {
                let k = names.iter().position(|c| c == config)? as i32;
                let i = 2 * k + i32::from(!*twin);
                let y0: f64 = split[..part].iter().sum();
                let y1 = y0 + split[part];
                // The thesis' bars in the same colour, paler (opaque, so no grid shows through).
                let pale = |c: u8| c + ((255 - c) as f64 * 0.55) as u8;
                let style = if *twin {
                    colour.filled()
                } else {
                    RGBColor(pale(colour.0), pale(colour.1), pale(colour.2)).filled()
                };
                (split[part] > 0.0).then(|| {
                    // A gap after each configuration's pair.
                    let (left, right) = if *twin { (0.1, 0.98) } else { (0.02, 0.9) };
                    let x = i as f64;
                    Rectangle::new([(x + left, y0), (x + right, y1)], style)
                })
            })
            .collect();
        chart
            .draw_series(rects)
            .map_err(e)?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e)?;
    let font = ("sans-serif", 14).into_font().color(&BLACK);
    for (k, name) in names.iter().enumerate() {
        for (offset, text) in [(0.25, format!("{name} twin")), (1.3, "thesis".to_string())] {
            let (x, y) = chart.backend_coord(&(2.0 * k as f64 + offset, 0.0));
            root.draw(&Text::new(text, (x, y + 8), font.clone()))
                .map_err(e)?;
        }
    }
    root.present().map_err(e)
}

/// Run the cycles of `args`' configurations (or shard).
fn run_cycles(args: &CycleArgs) -> Result<Vec<CycleRow>, Failure> {
    let selected: Vec<(&str, f64, f64)> = match args.configs.as_deref() {
        None => THESIS_TABLE_4_3.to_vec(),
        Some(list) => list
            .split(',')
            .map(|c| {
                let c = c.trim().to_uppercase();
                THESIS_TABLE_4_3
                    .iter()
                    .find(|(n, _, _)| *n == c)
                    .copied()
                    .ok_or_else(|| {
                        Failure::Input(format!(
                            "--configs: `{c}` is not one of Table 4.3's configurations (M2, M3, \
                             M8, M15, M20, M22, M23, M24)"
                        ))
                    })
            })
            .collect::<Result<_, _>>()?,
    };
    let shard = palletwin::shard::Shard::of_study(args.shard.as_deref()).map_err(Failure::Input)?;
    if shard.is_some() && args.export.is_none() {
        return Err(Failure::Input(
            "--shard: a shard's cycles are merged from its cycles.jsonl; give --export DIR".into(),
        ));
    }
    let selected: Vec<_> = selected
        .into_iter()
        .enumerate()
        .filter(|(k, _)| shard.is_none_or(|s| s.contains(*k)))
        .map(|(_, r)| r)
        .collect();
    let mut scenario = world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?;
    scenario.grasp_offset = Some(world::GraspOffsetConfig::Mode {
        mode: GraspOffsetMode::EDet,
    });
    let cell = palletwin::episode::Cell::new(&scenario).map_err(Failure::Job)?;
    let mass = cell.scene().boxes.first().map_or(0.25, |b| b.mass);
    let shrink = calibrate(&scenario, &[mass])
        .map_err(Failure::Job)?
        .shrink(mass);
    let bar = indicatif::ProgressBar::new(selected.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} cycles {bar:30} {pos}/{len} {msg} [{elapsed_precise}, ETA {eta}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut rows = Vec::new();
    for (name, _, _) in selected {
        bar.set_message(name);
        let points = control::contacts::configuration(name)
            .ok_or_else(|| Failure::Job(format!("unknown configuration {name}")))?;
        let mut twin = sim::Twin::build(&scenario).map_err(|e| Failure::Job(e.to_string()))?;
        let (mut controller, targets) =
            palletwin::episode::palletize_controller(&cell, points, shrink)
                .map_err(Failure::Job)?;
        let first = targets.first().map(|t| t.0.clone()).unwrap_or_default();
        let report =
            palletwin::episode::run(&mut twin, &cell, &mut controller, &first, 1200.0, None)
                .map_err(Failure::Job)?;
        let placements = palletwin::episode::placements(&twin, &controller, &targets);
        let timing = &report.cycle_timing;
        // Placed: not given up, and standing on its target (an aborted cycle leaves boxes
        // behind without a failure of their own).
        let placed: Vec<_> = placements
            .iter()
            .filter(|p| p.failure.is_none() && p.error_xy_m < 0.02)
            .collect();
        let n = timing.len().max(1) as f64;
        let m = placed.len().max(1) as f64;
        let any = !timing.is_empty();
        rows.push(CycleRow {
            config: name.to_string(),
            points: points.len(),
            seed: scenario.seed,
            shrink,
            cycle_s: any.then(|| timing.iter().map(|t| t.total_s).sum::<f64>() / n),
            detection_s: timing
                .iter()
                .map(|t| t.detection_s)
                .sum::<Option<f64>>()
                .filter(|_| any)
                .map(|d| d / n),
            estimation_s: any.then(|| timing.iter().map(|t| t.estimation_s).sum::<f64>() / n),
            error_xy_m: placed.iter().map(|p| p.error_xy_m).sum::<f64>() / m,
            error_theta_rad: placed.iter().map(|p| p.error_theta_rad).sum::<f64>() / m,
            placed: placed.len(),
            boxes: placements.len(),
            ended: match report.outcome {
                palletwin::episode::Outcome::Completed => None,
                other => Some(format!("{other:?}: {}", report.failure.unwrap_or_default())),
            },
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(dir) = &args.export {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::Input(format!("--export {}: {e}", dir.display())))?;
        palletwin::provenance::Provenance::new(
            "cycle",
            BTreeMap::new(),
            shard.map(|s| s.to_string()),
        )
        .write(dir)
        .map_err(|e| Failure::Input(format!("--export: {e}")))?;
        let path = dir.join("cycles.jsonl");
        let mut text = String::new();
        for r in &rows {
            text += &serde_json::to_string(r).map_err(|e| Failure::Job(e.to_string()))?;
            text.push('\n');
        }
        std::fs::write(&path, text)
            .map_err(|e| Failure::Input(format!("--export {}: {e}", path.display())))?;
    }
    Ok(rows)
}

/// The rows of shards' cycles.jsonl, in Table 4.3's order; a configuration found twice, or
/// shards of different revisions, are refused.
fn read_cycles(files: &[PathBuf]) -> Result<Vec<CycleRow>, Failure> {
    let mut rows: Vec<CycleRow> = Vec::new();
    for (f, line, r) in read_shard_rows::<CycleRow>(files, "a row of `study cycle --export`")? {
        if rows.iter().any(|x| x.config == r.config) {
            return Err(Failure::Input(format!(
                "--from {}: line {line}: configuration {} is also in an earlier file; merge each \
                 shard once",
                f.display(),
                r.config
            )));
        }
        rows.push(r);
    }
    let order = |c: &str| THESIS_TABLE_4_3.iter().position(|(n, _, _)| *n == c);
    rows.sort_by_key(|r| order(&r.config));
    if rows.is_empty() {
        return Err(Failure::Input("--from: the files hold no cycle".into()));
    }
    Ok(rows)
}

/// Table 4.3 of `rows`, twin / thesis.
fn cycle_table(rows: &[CycleRow]) -> String {
    let (seed, shrink) = rows.first().map_or((0, [0.0; 2]), |r| (r.seed, r.shrink));
    let mut s = format!(
        "Table 4.3, palletization cycle per box in the twin (scenario `default` in the E-DET mode, \
         seed {}, 3 boxes, outline shrunk by {:.1} / {:.1} mm), twin / thesis; detection is the \
         twin's share per box of the Detection step (Fig. 4.11 gives it only as a bar):\n\n\
         | config | points | cycle time (s) | detection (s) | estimation (s) | placement error (mm, deg) | boxes placed |\n\
         |---|---|---|---|---|---|---|\n",
        seed,
        shrink[0] * 1e3,
        shrink[1] * 1e3
    );
    for r in rows {
        let (cycle_thesis, estimation_thesis) = THESIS_TABLE_4_3
            .iter()
            .find(|(n, _, _)| *n == r.config)
            .map_or((f64::NAN, f64::NAN), |t| (t.1, t.2));
        let f1 = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
        let detection = r
            .detection_s
            .map_or("not modelled".to_string(), |d| format!("{d:.1}"));
        s += &format!(
            "| {} | {} | {} / {cycle_thesis:.2} | {detection} | {} / {estimation_thesis:.2} | {:.1}, {:.2} | {} of {}{} |\n",
            r.config,
            r.points,
            f1(r.cycle_s),
            f1(r.estimation_s),
            r.error_xy_m * 1e3,
            r.error_theta_rad.to_degrees(),
            r.placed,
            r.boxes,
            r.ended
                .as_ref()
                .map_or(String::new(), |e| format!(" ({e})")),
        );
    }
    s
}

/// `palletwin study detection`.
pub fn detection(frames: usize, seed: u64, out: &Path) -> Result<String, Failure> {
    if frames == 0 {
        return Err(Failure::Input("--frames 0: give at least one frame".into()));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| Failure::Input(format!("--out {}: {e}", out.display())))?;
    let bar = indicatif::ProgressBar::new(2 * frames as u64).with_style(
        indicatif::ProgressStyle::with_template("detection {bar:40} {pos}/{len} frames {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let study = palletwin::detection::run(frames, seed, || bar.inc(1)).map_err(Failure::Job)?;
    bar.finish_and_clear();
    let csv_path = out.join("detections.csv");
    let mut w = csv::Writer::from_path(&csv_path)
        .map_err(|e| Failure::Job(format!("{}: {e}", csv_path.display())))?;
    for r in &study.rows {
        w.serialize(r)
            .map_err(|e| Failure::Job(format!("{}: {e}", csv_path.display())))?;
    }
    w.flush()
        .map_err(|e| Failure::Job(format!("{}: {e}", csv_path.display())))?;
    let summary = palletwin::detection::summary(&study, frames, seed);
    let md = out.join("summary.md");
    std::fs::write(&md, &summary).map_err(|e| Failure::Job(format!("{}: {e}", md.display())))?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(config: &str, mode: GraspOffsetMode, error: Option<[f64; 2]>) -> Trial {
        Trial {
            configuration: config.into(),
            mode: mode.as_str().into(),
            seed: 1,
            box_size: [0.315, 0.23, 0.2],
            shrink: [0.0; 2],
            truth: error.map(|_| [0.0; 3]),
            contacts: Vec::new(),
            estimate: error.map(|_| [0.0; 3]),
            error_xy_m: error.map(|e| e[0]),
            error_theta_rad: error.map(|e| e[1]),
            failure: error.is_none().then(|| "missed".to_string()),
        }
    }

    #[test]
    fn the_plot_averages_configurations_of_a_size_and_skips_failures() {
        // M3 and M4 both have two contact points; M8 has three.
        let n = |c: &str| control::contacts::configuration(c).unwrap().len();
        assert_eq!(n("M3"), n("M4"));
        let e = GraspOffsetMode::EDet;
        let trials = vec![
            trial("M3", e, Some([0.002, 0.01])),
            trial("M3", e, Some([0.004, 0.03])),
            trial("M4", e, Some([0.009, 0.04])),
            trial("M4", e, None),
            trial("M8", GraspOffsetMode::HMan, Some([0.001, 0.002])),
        ];
        let names: Vec<String> = ["M3", "M4", "M8"].map(String::from).to_vec();
        let s = by_contacts(&trials, &names);
        assert_eq!(s.len(), 4);
        let (mode, pts) = &s[0];
        assert_eq!(*mode, e);
        // Configuration means 3 mm and 9 mm, weighted alike: 6 mm.
        assert_eq!(pts.len(), 1);
        assert_eq!(pts[0].0, n("M3"));
        assert!((pts[0].1 - 0.006).abs() < 1e-12, "{pts:?}");
        assert!((pts[0].2 - 0.03).abs() < 1e-12, "{pts:?}");
        assert!(s[1].1.is_empty() && s[2].1.is_empty());
        assert_eq!(s[3].1, vec![(n("M8"), 0.001, 0.002)]);
    }
}
