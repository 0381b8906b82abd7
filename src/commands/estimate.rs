//! `palletwin estimate`: the in-hand displacement estimator on contact points from a file.

use std::path::Path;

use nalgebra::Vector2;
use serde::Deserialize;

use control::estimate::{DEFAULT_REGULARIZATION, EstimateInput, estimate, point_segment_distance};

use crate::Failure;

/// The input file: the ideal outline and the contacts in the gripper frame (m).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InputFile {
    vertices: [[f64; 2]; 4],
    contacts: Vec<[f64; 2]>,
    #[serde(default)]
    regularization: Option<[f64; 3]>,
}

const FORMAT: &str = "expected {\"vertices\":[[x,y],[x,y],[x,y],[x,y]], \"contacts\":[[x,y],...], \"regularization\":[eps_x,eps_y,eps_theta]} (m; regularization optional)";

/// Farthest a contact may lie from the ideal outline (m): a scenario's grasp offset is at most
/// 50 mm and 20 deg (`world::GRASP_OFFSET_MAX_TRANSLATION`, `_ROTATION`), which moves a
/// corner of a 0.315 x 0.23 m box by less than this.
const OUTLIER_DISTANCE: f64 = 0.1;

/// Run the estimator on `path`.
pub fn run(path: &Path, json: bool) -> Result<String, Failure> {
    let name = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("{name}: cannot read: {e}")))?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let file: InputFile = serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        Failure::Input(format!(
            "{name}:{}:{}: field `{field}`: {inner}; fix: {FORMAT}",
            inner.line(),
            inner.column()
        ))
    })?;
    let input = EstimateInput {
        vertices: file.vertices.map(|[x, y]| Vector2::new(x, y)),
        contacts: file
            .contacts
            .iter()
            .map(|[x, y]| Vector2::new(*x, *y))
            .collect(),
        regularization: file.regularization.unwrap_or(DEFAULT_REGULARIZATION),
    };
    // A contact far from the ideal outline is no offset a grasp can have: a unit slip (mm for
    // m) or a point of another box. Refused, not fitted.
    for (i, c) in input.contacts.iter().enumerate() {
        let v = &input.vertices;
        let d = (0..4)
            .map(|k| point_segment_distance(c, &v[k], &v[(k + 1) % 4]))
            .fold(f64::INFINITY, f64::min);
        if d > OUTLIER_DISTANCE {
            return Err(Failure::Input(format!(
                "{name}: field `contacts[{i}]`: ({:.4}, {:.4}) m lies {:.0} mm from the ideal \
                 outline, more than the {:.0} mm a grasp offset can move it; fix: give contacts \
                 in the gripper frame in metres, on the held box's outline",
                c.x,
                c.y,
                d * 1e3,
                OUTLIER_DISTANCE * 1e3
            )));
        }
    }
    let e = estimate(&input).map_err(|err| Failure::Input(format!("{name}: {err}")))?;
    if json {
        return serde_json::to_string_pretty(&e)
            .map(|s| format!("{s}\n"))
            .map_err(|err| Failure::Job(err.to_string()));
    }
    let d = e.displacement;
    Ok(format!(
        "displacement: x {:.2} mm, y {:.2} mm, theta {:.3} deg (the actual outline is this applied to the ideal one)\n\
         determined by the {} contacts: {}\nresidual: {:.3} mm\n",
        d.x * 1e3,
        d.y * 1e3,
        d.theta.to_degrees(),
        input.contacts.len(),
        if e.determined.is_empty() {
            "nothing".to_string()
        } else {
            e.determined.join(", ")
        },
        e.residual * 1e3
    ))
}
