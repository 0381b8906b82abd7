//! The in-hand estimate of an episode that touched the peg at a contact plan's points, as a
//! report: the contacts the probe detected, the `f_x`, `f_y` the ideal outline was shrunk by
//! (thesis §4.3.1), the estimate (Eq. 4.3) and, in the twin, its error against the truth.

use serde::Serialize;

use control::PickAndProbe;
use control::estimate::Displacement;

/// What the estimation found.
#[derive(Debug, Clone, Serialize)]
pub struct EstimationReport {
    /// The contact plan (`M24`, or the points given).
    pub configuration: String,
    /// Detected contact points, gripper frame (m).
    pub contacts: Vec<[f64; 2]>,
    /// `[f_x, f_y]` the outline was shrunk by (m).
    pub shrink: [f64; 2],
    /// The estimate `D`.
    pub displacement: Displacement,
    /// Degrees of freedom the contacts determine.
    pub determined: Vec<&'static str>,
    /// Residual (m).
    pub residual: f64,
    /// Position error against the twin's true offset (m).
    pub error_xy_m: Option<f64>,
    /// Orientation error against the twin's true offset (rad).
    pub error_theta_rad: Option<f64>,
}

/// Estimate from the probe's contacts, the ideal outline shrunk by `shrink`.
pub fn estimate_from(
    configuration: &str,
    probe: &PickAndProbe,
    shrink: [f64; 2],
    truth: Option<[f64; 3]>,
) -> Result<EstimationReport, String> {
    let e = probe
        .estimate_with(shrink)
        .ok_or("no contacts to estimate from")?;
    let d = e.displacement;
    Ok(EstimationReport {
        configuration: configuration.to_string(),
        contacts: probe.contacts().iter().map(|c| [c.x, c.y]).collect(),
        shrink,
        displacement: d,
        determined: e.determined,
        residual: e.residual,
        error_xy_m: truth.map(|t| ((d.x - t[0]).powi(2) + (d.y - t[1]).powi(2)).sqrt()),
        error_theta_rad: truth.map(|t| (d.theta - t[2]).abs()),
    })
}
