//! `palletwin calibrate`: f_x, f_y of the contact detection measured in the twin (§4.3.1).

use std::path::Path;

use palletwin::calibrate::{FIT_RANGE, calibrate, fit_compliance};

use crate::Failure;

/// Thesis §4.3.1 on the real UR10e: (f_x, f_y) = (6.5, 5.5) mm empty, (10.0, 8.5) mm at 1.6 kg.
const THESIS: [(f64, f64, f64); 2] = [(0.25, 6.5, 5.5), (1.6, 10.0, 8.5)];

/// Run the calibration on `scenario` (the embedded default when `None`), or with `fit` the
/// compliance fit.
pub fn run(scenario: Option<&Path>, json: bool, fit: bool) -> Result<String, Failure> {
    let path = scenario;
    let scenario = match scenario {
        Some(p) => world::Scenario::load(p)?,
        None => world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?,
    };
    super::require_peg(&scenario, path, "`palletwin calibrate`")?;
    if fit {
        return fit_table(&scenario, json);
    }
    let cal = calibrate(&scenario, &[0.25, 1.6]).map_err(Failure::Job)?;
    if json {
        return serde_json::to_string_pretty(&cal)
            .map(|s| format!("{s}\n"))
            .map_err(|e| Failure::Job(e.to_string()));
    }
    let mut s = String::from(
        "| box | tau_max | f_x (short side pushed) | f_y (long side pushed) | thesis f_x, f_y (real UR10e) |\n|---|---|---|---|---|\n",
    );
    for (mass, tx, ty) in THESIS {
        let depth = |face| cal.depth(mass, face).map_or(f64::NAN, |d| d * 1e3);
        s += &format!(
            "| {mass} kg | {} N m | {:.1} mm | {:.1} mm | {tx} mm, {ty} mm |\n",
            if mass < 1.0 { 1 } else { 3 },
            depth(control::ProbeFace::ShortSide),
            depth(control::ProbeFace::LongSide)
        );
    }
    Ok(s)
}

/// The compliance fit: inputs the empty box's thesis f_x, f_y; outputs the fitted stiffnesses
/// and the heavy box's f_x, f_y.
fn fit_table(scenario: &world::Scenario, json: bool) -> Result<String, Failure> {
    let [(empty, ex, ey), (heavy, hx, hy)] = THESIS;
    // The bending stop of the scenario's cup (the stiffness table's): a prior, not fitted.
    let cup = scenario.gripper.cup().unwrap_or(world::CupId::Spb1_50);
    let stop = sim::suction::GraspStiffness::of_cup(cup).bend_stop;
    let fit = fit_compliance(scenario, empty, [ex * 1e-3, ey * 1e-3], &[heavy], stop)
        .map_err(Failure::Job)?;
    if json {
        return serde_json::to_string_pretty(&fit)
            .map(|s| format!("{s}\n"))
            .map_err(|e| Failure::Job(e.to_string()));
    }
    let note = |reached: bool| {
        if reached {
            String::new()
        } else {
            format!(
                " (target not reached between {} and {} N m/rad: the nearer end)",
                FIT_RANGE[0], FIT_RANGE[1]
            )
        }
    };
    let mut s = format!(
        "Grasp bending stiffness fitted on the {empty} kg box, the bending stop held at the cup's {:.0} deg: about TCP x (long side pushed, f_y) {:.1} N m/rad{}, about TCP y (short side pushed, f_x) {:.1} N m/rad{}\n\n",
        fit.bend_stop.to_degrees(),
        fit.stiffness[0],
        note(fit.reached[0]),
        fit.stiffness[1],
        note(fit.reached[1]),
    );
    s += "| box | role | f_x twin / thesis | f_y twin / thesis |\n|---|---|---|---|\n";
    for (mass, tx, ty, role) in [
        (empty, ex, ey, "fitted (input)"),
        (heavy, hx, hy, "predicted (output)"),
    ] {
        let depth = |face| {
            fit.calibration
                .depth(mass, face)
                .map_or(f64::NAN, |d| d * 1e3)
        };
        s += &format!(
            "| {mass} kg | {role} | {:.1} / {tx} mm | {:.1} / {ty} mm |\n",
            depth(control::ProbeFace::ShortSide),
            depth(control::ProbeFace::LongSide)
        );
    }
    Ok(s)
}
