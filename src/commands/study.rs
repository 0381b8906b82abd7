//! `palletwin study estimation`: Tables 4.1 and 4.2 of the thesis reproduced in the twin.

use std::path::Path;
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

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Run the study and write the Markdown tables to `out` (and return them).
pub fn estimation(
    trials: usize,
    configs: Option<&str>,
    out: Option<&Path>,
) -> Result<String, Failure> {
    if trials == 0 {
        return Err(Failure::Input("--trials: at least 1".into()));
    }
    let names: Vec<String> = match configs {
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
    let base = world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?;
    // The twin's own f_x, f_y for both box masses (thesis §4.3.1).
    let cal = calibrate(&base, &[0.25, 1.6]).map_err(Failure::Job)?;
    let shrink = |mass: f64| cal.shrink(mass);
    let mut jobs = Vec::new();
    for (ci, name) in names.iter().enumerate() {
        let index = name[1..].parse::<usize>().unwrap_or(ci + 1);
        for (mi, mode) in MODES.iter().enumerate() {
            for k in 0..trials {
                jobs.push((name.clone(), index, mi, *mode, trial_seed(index, mi, k)));
            }
        }
    }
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
                    let t = trial(&base, name, *mode, *seed, shrink(mode_mass(*mode)));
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

    let mut s = format!(
        "Trials per configuration and mode: {trials}; outline shrunk by the twin's calibration: empty f_x {:.1} mm, f_y {:.1} mm; heavy f_x {:.1} mm, f_y {:.1} mm.\n\n",
        shrink(0.25)[0] * 1e3,
        shrink(0.25)[1] * 1e3,
        shrink(1.6)[0] * 1e3,
        shrink(1.6)[1] * 1e3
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
    for name in &names {
        let index = name[1..].parse::<usize>().unwrap_or(1);
        let mut row = format!("| {name} |");
        let mut n = Vec::new();
        for (mi, m) in MODES.iter().enumerate() {
            let e: Vec<[f64; 2]> = trials_done
                .iter()
                .filter(|t| &t.configuration == name && t.mode == m.as_str())
                .filter_map(|t| t.error)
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
    if let Some(p) = out {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure::Input(format!("--out {}: {e}", p.display())))?;
        }
        std::fs::write(p, &s).map_err(|e| Failure::Input(format!("--out {}: {e}", p.display())))?;
    }
    Ok(s)
}
