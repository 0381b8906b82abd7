//! The in-hand estimate of an episode that touched the peg at a contact plan's points: the
//! contacts the probe detected, the ideal outline shrunk by the twin's calibrated `f_x`, `f_y`
//! (thesis §4.3.1), the estimate (Eq. 4.3) and, in the twin, its error against the truth.

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use control::PickAndProbe;
use control::estimate::{DEFAULT_REGULARIZATION, Displacement, EstimateInput, estimate};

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

/// Estimate from the probe's contacts on a box of `size`.
pub fn estimate_from(
    configuration: &str,
    probe: &PickAndProbe,
    size: &Vector3<f64>,
    shrink: [f64; 2],
    truth: Option<[f64; 3]>,
) -> Result<EstimationReport, String> {
    let (hl, hw) = (size.x / 2.0 - shrink[0], size.y / 2.0 - shrink[1]);
    let vertices = [
        Vector2::new(-hl, -hw),
        Vector2::new(hl, -hw),
        Vector2::new(hl, hw),
        Vector2::new(-hl, hw),
    ];
    let contacts: Vec<Vector2<f64>> = probe
        .results()
        .iter()
        .map(|r| Vector2::new(r.contact_in_tcp[0], r.contact_in_tcp[1]))
        .collect();
    let e = estimate(&EstimateInput {
        vertices,
        contacts: contacts.clone(),
        regularization: DEFAULT_REGULARIZATION,
    })
    .map_err(|e| e.to_string())?;
    let d = e.displacement;
    Ok(EstimationReport {
        configuration: configuration.to_string(),
        contacts: contacts.iter().map(|c| [c.x, c.y]).collect(),
        shrink,
        displacement: d,
        determined: e.determined,
        residual: e.residual,
        error_xy_m: truth.map(|t| ((d.x - t[0]).powi(2) + (d.y - t[1]).powi(2)).sqrt()),
        error_theta_rad: truth.map(|t| (d.theta - t[2]).abs()),
    })
}
