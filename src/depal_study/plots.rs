//! The study's figures as PNGs: Figs. 1.10-1.12 (grouped bars per environment) and
//! Figs. 1.13-1.14 (heat maps of boxes extracted over h x d).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{EnvSummary, HeatPanel, pallet_name, policy_name, robot_name};

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn e<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// Bars for >= 75 % and for 100 % of the boxes.
const AT_LEAST_75: RGBColor = RGBColor(140, 185, 230);
const ALL_BOXES: RGBColor = RGBColor(25, 75, 150);
/// A heat-map cell without a run.
const NO_RUN: RGBColor = RGBColor(225, 225, 225);

/// Figs. 1.10-1.12: per environment of one mount, the (h, d) with >= 75 % and with 100 % of
/// the boxes extracted.
pub(super) fn bars(path: &Path, title: &str, envs: &[&EnvSummary]) -> Result<(), String> {
    let n = envs.len() as i32;
    let width = (320 + 48 * envs.len() as u32).max(900);
    let root = BitMapBackend::new(path, (width, 780)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let labels: Vec<String> = envs
        .iter()
        .map(|s| {
            format!(
                "{} {} {}",
                robot_name(s.env.robot),
                policy_name(s.env.policy),
                pallet_name(s.env.pallet)
            )
        })
        .collect();
    let top = envs.iter().map(|s| s.runs).max().unwrap_or(1).max(1) as f64 * 1.12;
    // Each environment takes three units: its two bars and a gap; the label sits between the
    // bars, at 3i + 1.
    let keys: Vec<i32> = (0..n).map(|i| 3 * i + 1).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title}: (h, d) with at least 75 % and with 100 % of the boxes extracted"),
            ("sans-serif", 22),
        )
        .margin(20)
        .x_label_area_size(240)
        .y_label_area_size(60)
        .build_cartesian_2d((-1..3 * n).with_key_points(keys), 0.0..top)
        .map_err(e)?;
    // The environments' names are drawn below, rotated: the mesh centres rotated labels on
    // the axis.
    chart
        .configure_mesh()
        .disable_x_mesh()
        .y_desc("(h, d) pairs")
        .x_label_formatter(&|_| String::new())
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .bold_line_style(RGBColor(205, 205, 205))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(e)?;
    for (k, (colour, name)) in [
        (AT_LEAST_75, "at least 75 % of the boxes"),
        (ALL_BOXES, "100 % of the boxes"),
    ]
    .into_iter()
    .enumerate()
    {
        let value = |s: &EnvSummary| if k == 0 { s.at_least_75 } else { s.complete };
        chart
            .draw_series(envs.iter().enumerate().map(|(i, s)| {
                let x = 3 * i as i32 + k as i32;
                Rectangle::new([(x, 0.0), (x + 1, value(s) as f64)], colour.filled())
            }))
            .map_err(e)?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], colour.filled()));
        chart
            .draw_series(envs.iter().enumerate().map(|(i, s)| {
                let x = 3 * i as i32 + k as i32;
                EmptyElement::at((x, value(s) as f64))
                    + Text::new(value(s).to_string(), (1, -15), ("sans-serif", 12))
            }))
            .map_err(e)?;
    }
    let rotated =
        TextStyle::from(("sans-serif", 14).into_font()).transform(FontTransform::Rotate90);
    for (i, label) in labels.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(3 * i as i32 + 1, 0.0));
        root.draw(&Text::new(label.as_str(), (x + 7, y + 10), rotated.clone()))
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
    root.present().map_err(e)
}

/// Viridis, from dark purple (0) to yellow (1): matplotlib's colours at nine stops.
pub(super) fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Figs. 1.13-1.14: one heat map per panel (two rows of five), boxes extracted over h (rows)
/// x d (columns), with a colour bar.
pub(super) fn heat_maps(path: &Path, title: &str, panels: &[HeatPanel]) -> Result<(), String> {
    let mut hs: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.cells.iter().map(|c| c.0))
        .collect();
    let mut ds: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.cells.iter().map(|c| c.1))
        .collect();
    for v in [&mut hs, &mut ds] {
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| super::micro(*a) == super::micro(*b));
    }
    let max = panels
        .iter()
        .map(|p| p.boxes_total)
        .max()
        .unwrap_or(0)
        .max(1);
    let cols = 5;
    let rows = panels.len().div_ceil(cols).max(1);
    let (panel_w, panel_h) = (
        (60 + 24 * ds.len() as u32).max(260),
        (70 + 24 * hs.len() as u32).max(240),
    );
    let bar_w = 120;
    let root = BitMapBackend::new(
        path,
        (cols as u32 * panel_w + bar_w, rows as u32 * panel_h + 50),
    )
    .into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root
        .titled(
            &format!("{title}: boxes extracted (of {max}) over h (rows) and d (columns)"),
            ("sans-serif", 22),
        )
        .map_err(e)?;
    let (maps, bar) = root.split_horizontally(cols as u32 * panel_w);
    let areas = maps.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        heat_map(area, panel, &hs, &ds, max)?;
    }
    colour_bar(&bar, max)?;
    root.present().map_err(e)
}

fn heat_map(
    area: &Area<'_>,
    panel: &HeatPanel,
    hs: &[f64],
    ds: &[f64],
    max: usize,
) -> Result<(), String> {
    let (nh, nd) = (hs.len() as i32, ds.len() as i32);
    // Cell j spans [2j, 2j + 2]: its centre 2j + 1 is a whole number, for the tick labels.
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{} {}",
                robot_name(panel.env.robot),
                policy_name(panel.env.policy)
            ),
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(44)
        .build_cartesian_2d(
            (0..2 * nd).with_key_points((0..nd).map(|j| 2 * j + 1).collect::<Vec<_>>()),
            (0..2 * nh).with_key_points((0..nh).map(|i| 2 * i + 1).collect::<Vec<_>>()),
        )
        .map_err(e)?;
    let tick = |values: &[f64], x: i32| {
        let i = (x - 1).div_euclid(2);
        if (x - 1).rem_euclid(2) == 0 && i >= 0 && (i as usize) < values.len() {
            format!("{:.1}", values[i as usize])
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("d (m)")
        .y_desc("h (m)")
        .x_label_formatter(&|x| tick(ds, *x))
        .y_label_formatter(&|y| tick(hs, *y))
        .label_style(("sans-serif", 11))
        .axis_desc_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    let index = |values: &[f64], v: f64| {
        values
            .iter()
            .position(|x| super::micro(*x) == super::micro(v))
            .unwrap_or(0) as i32
    };
    // Every cell grey first: the runs that are there paint over it.
    chart
        .draw_series((0..nd).flat_map(|j| {
            (0..nh).map(move |i| {
                Rectangle::new([(2 * j, 2 * i), (2 * j + 2, 2 * i + 2)], NO_RUN.filled())
            })
        }))
        .map_err(e)?;
    let cells: Vec<(i32, i32, usize)> = panel
        .cells
        .iter()
        .map(|&(h, d, n)| (index(ds, d), index(hs, h), n))
        .collect();
    chart
        .draw_series(cells.iter().map(|&(j, i, n)| {
            Rectangle::new(
                [(2 * j, 2 * i), (2 * j + 2, 2 * i + 2)],
                viridis(n as f64 / max as f64).filled(),
            )
        }))
        .map_err(e)?;
    // The counts, where a cell is wide enough to hold them.
    let (w, _) = area.dim_in_pixel();
    if w / (nd.max(1) as u32) >= 18 {
        chart
            .draw_series(cells.iter().map(|&(j, i, n)| {
                let t = n as f64 / max as f64;
                let colour = if t < 0.6 { WHITE } else { BLACK };
                Text::new(
                    n.to_string(),
                    (2 * j + 1, 2 * i + 1),
                    ("sans-serif", 11)
                        .into_font()
                        .color(&colour)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                )
            }))
            .map_err(e)?;
    }
    Ok(())
}

fn colour_bar(area: &Area<'_>, max: usize) -> Result<(), String> {
    let steps = 100;
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(60)
        .margin_left(10)
        .margin_right(10)
        .y_label_area_size(50)
        .build_cartesian_2d(0..1, 0.0..max as f64)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("boxes extracted")
        .y_labels(max.min(10) + 1)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    chart
        .draw_series((0..steps).map(|k| {
            let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
            Rectangle::new(
                [(0, a * max as f64), (1, b * max as f64)],
                viridis((a + b) / 2.0).filled(),
            )
        }))
        .map_err(e)?;
    Ok(())
}
