//! `palletwin calibrate`: f_x, f_y of the contact detection measured in the twin (§4.3.1).

use std::path::Path;

use palletwin::calibrate::calibrate;

use crate::Failure;

/// Thesis §4.3.1 on the real UR10e: (f_x, f_y) = (6.5, 5.5) mm empty, (10.0, 8.5) mm at 1.6 kg.
const THESIS: [(f64, f64, f64); 2] = [(0.25, 6.5, 5.5), (1.6, 10.0, 8.5)];

/// Run the calibration on `scenario` (the embedded default when `None`).
pub fn run(scenario: Option<&Path>, json: bool) -> Result<String, Failure> {
    let path = scenario;
    let scenario = match scenario {
        Some(p) => world::Scenario::load(p)?,
        None => world::default_scenario().map_err(|e| Failure::Job(e.to_string()))?,
    };
    super::require_peg(&scenario, path, "`palletwin calibrate`")?;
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
