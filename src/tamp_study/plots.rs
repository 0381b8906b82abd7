//! The chapter 2 figures as PNGs: averages as grouped bars on a log scale (Figs. 2.10, 2.12,
//! and the task planner against the number of boxes), success rate against the time limit
//! (Figs. 2.11, 2.13, 2.14) and the mean time of each task planner call (Fig. 2.15). A run
//! that solved the task in t seconds counts as solved for every limit >= t: the planners are
//! seeded and their choices do not depend on the clock, so one run at the longest limit gives
//! the curve.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Cell;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn e<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

const COLOURS: [RGBColor; 10] = [
    RGBColor(25, 75, 150),
    RGBColor(200, 80, 40),
    RGBColor(60, 150, 60),
    RGBColor(140, 60, 160),
    RGBColor(200, 160, 20),
    RGBColor(20, 160, 170),
    RGBColor(120, 120, 120),
    RGBColor(230, 110, 170),
    RGBColor(110, 70, 30),
    RGBColor(0, 0, 0),
];

/// One series of a bar chart: its name and a value per category.
struct Series {
    name: String,
    values: Vec<f64>,
}

/// Panels of grouped bars (one per metric), log y.
fn bars(
    path: &Path,
    title: &str,
    categories: &[String],
    metrics: &[(&str, Vec<Series>)],
) -> Result<(), String> {
    let root = BitMapBackend::new(path, (460 * metrics.len() as u32, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(e)?;
    let panels = root.split_evenly((1, metrics.len()));
    for (area, (label, series)) in panels.iter().zip(metrics) {
        bar_panel(area, label, categories, series)?;
    }
    root.present().map_err(e)
}

fn bar_panel(
    area: &Area<'_>,
    label: &str,
    categories: &[String],
    series: &[Series],
) -> Result<(), String> {
    let values = series
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .filter(|v| *v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    let (lo, hi) = if hi > 0.0 {
        (lo / 2.0, hi * 2.0)
    } else {
        (0.1, 10.0)
    };
    let n = categories.len();
    let k = series.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(label, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(60)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..n as f64, (lo..hi).log_scale())
        .map_err(e)?;
    let cats = categories.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 1e-6 && i < cats.len() {
                cats[i].clone()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| {
            if *y >= 1.0 {
                format!("{y:.0}")
            } else {
                format!("{y:.3}")
            }
        })
        .draw()
        .map_err(e)?;
    let w = 0.8 / k as f64;
    for (j, s) in series.iter().enumerate() {
        let colour = COLOURS[j % COLOURS.len()];
        chart
            .draw_series(
                s.values
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v > 0.0)
                    .map(|(i, v)| {
                        let x0 = i as f64 + 0.1 + j as f64 * w;
                        Rectangle::new([(x0, lo), (x0 + w * 0.9, *v)], colour.filled())
                    }),
            )
            .map_err(e)?
            .label(s.name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
    }
    if series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

/// One line of a success curve: name, solved times, runs.
struct Curve {
    name: String,
    solved: Vec<f64>,
    runs: usize,
}

/// Panels of success rate (%) against the time limit (log x), one line per curve.
fn curves(
    path: &Path,
    title: &str,
    panels: &[(String, Vec<Curve>)],
    t_max: f64,
) -> Result<(), String> {
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    let root =
        BitMapBackend::new(path, (420 * cols as u32, 340 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(e)?;
    let areas = root.split_evenly((rows, cols));
    let t_min = 0.01f64.min(t_max / 10.0);
    for (area, (label, lines)) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(label, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((t_min..t_max).log_scale(), 0f64..105.0)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("time limit (s)")
            .y_desc("success (%)")
            .x_label_formatter(&|x| format!("{x}"))
            .draw()
            .map_err(e)?;
        for (j, c) in lines.iter().enumerate() {
            let colour = COLOURS[j % COLOURS.len()];
            let mut t = c.solved.clone();
            t.sort_by(f64::total_cmp);
            let mut pts = vec![(t_min, 0.0)];
            for (i, ti) in t.iter().enumerate() {
                let ti = ti.clamp(t_min, t_max);
                pts.push((ti, 100.0 * i as f64 / c.runs as f64));
                pts.push((ti, 100.0 * (i + 1) as f64 / c.runs as f64));
            }
            pts.push((t_max, 100.0 * t.len() as f64 / c.runs.max(1) as f64));
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(e)?
                .label(c.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// A panel of [`call_curves`]: its title, and a name and the mean time of each call (s) per line.
type CallPanel = (String, Vec<(String, Vec<f64>)>);

/// Panels of the mean time of each task planner call against its index (ms, log y), a line
/// per named series.
fn call_curves(path: &Path, title: &str, panels: &[CallPanel]) -> Result<(), String> {
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    let root =
        BitMapBackend::new(path, (460 * cols as u32, 360 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(e)?;
    let areas = root.split_evenly((rows, cols));
    let all = || {
        panels
            .iter()
            .flat_map(|(_, l)| l.iter().flat_map(|(_, t)| t.iter()))
    };
    let ms = |t: f64| (1e3 * t).max(1e-3);
    let lo = all().copied().map(ms).fold(f64::INFINITY, f64::min);
    let hi = all().copied().map(ms).fold(0.0f64, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo / 2.0, hi * 2.0)
    } else {
        (1e-3, 1.0)
    };
    let calls = panels
        .iter()
        .flat_map(|(_, l)| l.iter().map(|(_, t)| t.len()))
        .max()
        .unwrap_or(1)
        .max(2);
    for (area, (label, lines)) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(label, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(1f64..calls as f64, (lo..hi).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("task planner call")
            .y_desc("mean time (ms)")
            .x_labels(calls)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y}"))
            .draw()
            .map_err(e)?;
        for (j, (name, times)) in lines.iter().enumerate() {
            let colour = COLOURS[j % COLOURS.len()];
            let pts: Vec<(f64, f64)> = times
                .iter()
                .enumerate()
                .map(|(i, t)| ((i + 1) as f64, ms(*t)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(e)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// One heat grid of the hyperparameter figures: rows x columns of values (None: no run).
struct Grid {
    title: String,
    rows: Vec<String>,
    cols: Vec<String>,
    values: Vec<Vec<Option<f64>>>,
    /// Formats a value for its cell.
    percent: bool,
}

/// Figs. 2.7-2.9: grids with the value written in each cell, shaded from white (lowest) to
/// blue (highest); success in %, times in s.
fn grids(path: &Path, title: &str, panels: &[Grid]) -> Result<(), String> {
    let cols = 2usize;
    let nrows = panels.len().div_ceil(cols).max(1);
    let width = panels.iter().map(|g| g.cols.len()).max().unwrap_or(3) as u32 * 95 + 150;
    let root = BitMapBackend::new(path, (width * cols as u32, 90 + 52 * 6 * nrows as u32))
        .into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(e)?;
    let areas = root.split_evenly((nrows, cols));
    for (area, g) in areas.iter().zip(panels) {
        let (nr, nc) = (g.rows.len() as i32, g.cols.len() as i32);
        let mut chart = ChartBuilder::on(area)
            .caption(&g.title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (0..2 * nc).with_key_points((0..nc).map(|j| 2 * j + 1).collect::<Vec<_>>()),
                (0..2 * nr).with_key_points((0..nr).map(|i| 2 * i + 1).collect::<Vec<_>>()),
            )
            .map_err(e)?;
        let tick = |labels: &[String], x: i32| {
            let i = (x - 1).div_euclid(2);
            if (x - 1).rem_euclid(2) == 0 && i >= 0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_label_formatter(&|x| tick(&g.cols, *x))
            .y_label_formatter(&|y| tick(&g.rows, *y))
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(e)?;
        let present = g.values.iter().flatten().flatten().copied();
        let (lo, hi) = present.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
        let shade = |v: f64| {
            let t = if hi > lo { (v - lo) / (hi - lo) } else { 1.0 };
            let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
            RGBColor(mix(245.0, 40.0), mix(248.0, 90.0), mix(255.0, 170.0))
        };
        for (i, row) in g.values.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let (x, y) = (2 * j as i32, 2 * i as i32);
                let fill = v.map_or(RGBColor(225, 225, 225), shade);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x, y), (x + 2, y + 2)],
                        fill.filled(),
                    )))
                    .map_err(e)?;
                if let Some(v) = v {
                    let text = if g.percent {
                        format!("{v:.0} %")
                    } else {
                        format!("{v:.2}")
                    };
                    let dark = hi > lo && (v - lo) / (hi - lo) > 0.55;
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text,
                            (x + 1, y + 1),
                            ("sans-serif", 12)
                                .into_font()
                                .color(if dark { &WHITE } else { &BLACK })
                                .pos(Pos::new(HPos::Center, VPos::Center)),
                        )))
                        .map_err(e)?;
                }
            }
        }
    }
    root.present().map_err(e)
}

/// The grid panels of one grid experiment: per task, success and mean time over
/// (row setting) x (column setting), the settings read from the cells' `params`.
fn grid_panels(cells: &[&Cell], row_key: &str, col_keys: &[&str]) -> Vec<Grid> {
    let value = |params: &str, key: &str| -> String {
        params
            .split(' ')
            .find_map(|kv| kv.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
            .unwrap_or("")
            .to_string()
    };
    let col_label = |params: &str| {
        col_keys
            .iter()
            .map(|k| format!("{k} {}", value(params, k)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let tasks = ordered(cells.iter().map(|c| c.task.clone()));
    let mut out = Vec::new();
    for t in tasks {
        let mine: Vec<&&Cell> = cells.iter().filter(|c| c.task == t).collect();
        let rows = ordered(mine.iter().map(|c| value(&c.params, row_key)));
        let cols = ordered(mine.iter().map(|c| col_label(&c.params)));
        for (what, percent) in [("success", true), ("mean planning time (s)", false)] {
            let values = rows
                .iter()
                .map(|r| {
                    cols.iter()
                        .map(|c| {
                            mine.iter()
                                .find(|x| {
                                    &value(&x.params, row_key) == r && &col_label(&x.params) == c
                                })
                                .map(|x| {
                                    if percent {
                                        100.0 * x.success()
                                    } else {
                                        x.mean(|r| r.planning_time_s)
                                    }
                                })
                        })
                        .collect()
                })
                .collect();
            out.push(Grid {
                title: format!("{t}: {what}, rows {row_key}"),
                rows: rows.clone(),
                cols: cols.clone(),
                values,
                percent,
            });
        }
    }
    out
}

/// The distinct items in their first order.
fn ordered(items: impl Iterator<Item = String>) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for i in items {
        if !v.contains(&i) {
            v.push(i);
        }
    }
    v
}

fn t_max(cells: &[&Cell]) -> f64 {
    cells
        .iter()
        .flat_map(|c| c.rows.iter().map(|r| r.time_limit_s))
        .fold(1.0, f64::max)
}

/// The figures of the experiments present in `cells`.
pub(super) fn figures(dir: &Path, cells: &[Cell]) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    let of = |exp: &str| -> Vec<&Cell> { cells.iter().filter(|c| c.experiment == exp).collect() };
    let compare = of("compare");
    if !compare.is_empty() {
        let tasks = ordered(compare.iter().map(|c| c.task.clone()));
        let planners = ordered(compare.iter().map(|c| c.planner.clone()));
        let value = |t: &str, p: &str, f: &dyn Fn(&Cell) -> f64| {
            compare
                .iter()
                .find(|c| c.task == t && c.planner == p)
                .map_or(0.0, |c| f(c))
        };
        let metric = |f: &dyn Fn(&Cell) -> f64| -> Vec<Series> {
            planners
                .iter()
                .map(|p| Series {
                    name: p.clone(),
                    values: tasks.iter().map(|t| value(t, p, f)).collect(),
                })
                .collect()
        };
        let path = dir.join("fig2_10.png");
        bars(
            &path,
            "Fig. 2.10: finite symbolic space, averages over all runs",
            &tasks,
            &[
                (
                    "mean planning time (s)",
                    metric(&|c| c.mean(|r| r.planning_time_s)),
                ),
                (
                    "mean robot configurations",
                    metric(&|c| c.mean(|r| r.configurations as f64)),
                ),
                (
                    "mean symbolic states",
                    metric(&|c| c.mean(|r| r.symbolic_states as f64)),
                ),
            ],
        )?;
        written.push(path);
        let panels: Vec<(String, Vec<Curve>)> = tasks
            .iter()
            .map(|t| {
                let lines = compare
                    .iter()
                    .filter(|c| &c.task == t)
                    .map(|c| Curve {
                        name: c.planner.clone(),
                        solved: c.solved_times(),
                        runs: c.rows.len(),
                    })
                    .collect();
                (t.clone(), lines)
            })
            .collect();
        let path = dir.join("fig2_11.png");
        curves(
            &path,
            "Fig. 2.11: success rate against the time limit, finite space",
            &panels,
            t_max(&compare),
        )?;
        written.push(path);
    }
    let unlimited = of("unlimited");
    if !unlimited.is_empty() {
        let tasks = ordered(unlimited.iter().map(|c| c.task.clone()));
        let one = |f: &dyn Fn(&Cell) -> f64| {
            vec![Series {
                name: "protamp".into(),
                values: tasks
                    .iter()
                    .map(|t| {
                        unlimited
                            .iter()
                            .find(|c| &c.task == t)
                            .map_or(0.0, |c| f(c))
                    })
                    .collect(),
            }]
        };
        let path = dir.join("fig2_12.png");
        bars(
            &path,
            "Fig. 2.12: PROTAMP-RRT in the unlimited symbolic space",
            &tasks,
            &[
                (
                    "mean planning time (s)",
                    one(&|c| c.mean(|r| r.planning_time_s)),
                ),
                (
                    "mean robot configurations",
                    one(&|c| c.mean(|r| r.configurations as f64)),
                ),
                (
                    "mean symbolic states",
                    one(&|c| c.mean(|r| r.symbolic_states as f64)),
                ),
                (
                    "mean sampled poses",
                    one(&|c| c.mean(|r| r.sampled_poses as f64)),
                ),
            ],
        )?;
        written.push(path);
        let lines = unlimited
            .iter()
            .map(|c| Curve {
                name: c.task.clone(),
                solved: c.solved_times(),
                runs: c.rows.len(),
            })
            .collect();
        let path = dir.join("fig2_13.png");
        curves(
            &path,
            "Fig. 2.13: PROTAMP-RRT success rate, unlimited space",
            &[("all tasks".into(), lines)],
            t_max(&unlimited),
        )?;
        written.push(path);
    }
    let grid_prob = of("grid-prob");
    if !grid_prob.is_empty() {
        let path = dir.join("fig2_7_8.png");
        grids(
            &path,
            "Figs. 2.7-2.8: D x P_0^e x P_min (unlimited space)",
            &grid_panels(&grid_prob, "D", &["P0e", "Pmin"]),
        )?;
        written.push(path);
    }
    let grid_task = of("grid-task");
    if !grid_task.is_empty() {
        let path = dir.join("fig2_9.png");
        grids(
            &path,
            "Fig. 2.9: P_mult x P_low (unlimited space)",
            &grid_panels(&grid_task, "Pmult", &["Plow"]),
        )?;
        written.push(path);
    }
    let scaling = of("scaling");
    if !scaling.is_empty() {
        let planners = ordered(scaling.iter().map(|c| c.task_planner.clone()));
        let panels: Vec<(String, Vec<Curve>)> = planners
            .iter()
            .map(|tp| {
                let lines = scaling
                    .iter()
                    .filter(|c| &c.task_planner == tp)
                    .map(|c| Curve {
                        name: format!("{} boxes", c.objects),
                        solved: c.solved_times(),
                        runs: c.rows.len(),
                    })
                    .collect();
                (format!("{tp} task planner"), lines)
            })
            .collect();
        let path = dir.join("fig2_14.png");
        curves(
            &path,
            "Fig. 2.14: Transfer 2 with n boxes, unlimited space",
            &panels,
            t_max(&scaling),
        )?;
        written.push(path);
        let counts: Vec<String> = ordered(scaling.iter().map(|c| c.objects.to_string()));
        let series = planners
            .iter()
            .map(|tp| Series {
                name: tp.clone(),
                values: counts
                    .iter()
                    .map(|n| {
                        scaling
                            .iter()
                            .find(|c| &c.task_planner == tp && c.objects.to_string() == *n)
                            .map_or(0.0, |c| 1e3 * c.mean(|r| r.task_time_first10_s))
                    })
                    .collect(),
            })
            .collect();
        let peak = planners
            .iter()
            .map(|tp| Series {
                name: tp.clone(),
                values: counts
                    .iter()
                    .map(|n| {
                        scaling
                            .iter()
                            .find(|c| &c.task_planner == tp && c.objects.to_string() == *n)
                            .map_or(0.0, |c| {
                                c.rows.iter().map(|r| r.task_peak_bytes).max().unwrap_or(0) as f64
                                    / 1e6
                            })
                    })
                    .collect(),
            })
            .collect();
        // Fig. 2.15 as the thesis draws it: call index against the mean time of that call.
        // The thesis draws 5, 6 and 7 boxes; below 5 every call is short, so those are drawn
        // only when the study has no larger count.
        let from = if scaling.iter().any(|c| c.objects >= 5) {
            5
        } else {
            0
        };
        let per_call: Vec<CallPanel> = planners
            .iter()
            .map(|tp| {
                let lines = scaling
                    .iter()
                    .filter(|c| &c.task_planner == tp && c.objects >= from)
                    .map(|c| (format!("{} boxes", c.objects), c.mean_call_times()))
                    .filter(|(_, t)| !t.is_empty())
                    .collect();
                (format!("{tp} task planner"), lines)
            })
            .collect();
        if per_call.iter().any(|(_, lines)| !lines.is_empty()) {
            let path = dir.join("fig2_15.png");
            call_curves(
                &path,
                "Fig. 2.15: mean time of the i-th task planner call, Transfer 2 with n boxes",
                &per_call,
            )?;
            written.push(path);
        }
        let path = dir.join("fig2_15_by_boxes.png");
        bars(
            &path,
            "The task planner against the number of boxes",
            &counts,
            &[
                ("mean time of the first 10 task plans (ms)", series),
                ("largest task planner call (MB)", peak),
            ],
        )?;
        written.push(path);
    }
    Ok(written)
}
