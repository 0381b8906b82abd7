//! In-hand displacement estimation from induced contacts (thesis §4.2.2, Eq. 4.3).
//!
//! Each contact point (gripper frame, 2D) is associated with the nearest edge of the ideal box
//! outline; then `D' = (x', y', theta')`, the transform that carries the contacts onto those
//! edges, minimises `sum_j (line(s_j) . D' [c_j; 1])^2 + (eps_x x')^2 + (eps_y y')^2 +
//! (eps_theta theta')^2` by Levenberg-Marquardt. The displacement reported is `D = D'^-1`: the
//! actual outline is `D` applied to the ideal one.
//!
//! The solver is written here rather than taken from the `levenberg-marquardt` crate: that crate
//! (0.15) is built on nalgebra 0.34 while palletwin uses 0.35, and a 3-parameter problem with an
//! analytic Jacobian needs only a 3x3 damped normal-equation solve.

use nalgebra::{Matrix3, Rotation2, Vector2, Vector3};
use serde::Serialize;

/// The consistency weights of §4.3 (`eps_x = eps_y = eps_theta = 0.001`).
pub const DEFAULT_REGULARIZATION: [f64; 3] = [0.001, 0.001, 0.001];

/// A planar rigid displacement in the gripper frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Displacement {
    /// Translation along the gripper x axis (m).
    pub x: f64,
    /// Translation along the gripper y axis (m).
    pub y: f64,
    /// Rotation about the gripper z axis (rad).
    pub theta: f64,
}

impl Displacement {
    /// The identity.
    pub const IDENTITY: Displacement = Displacement {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    /// Apply to a point.
    pub fn apply(&self, p: &Vector2<f64>) -> Vector2<f64> {
        Rotation2::new(self.theta) * p + Vector2::new(self.x, self.y)
    }

    /// The inverse displacement.
    pub fn inverse(&self) -> Displacement {
        let t = Rotation2::new(-self.theta) * Vector2::new(self.x, self.y);
        Displacement {
            x: -t.x,
            y: -t.y,
            theta: -self.theta,
        }
    }
}

/// What the estimator needs.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateInput {
    /// The ideal box outline in the gripper frame, 4 vertices in order around it (m).
    pub vertices: [Vector2<f64>; 4],
    /// Contact points in the gripper frame (m).
    pub contacts: Vec<Vector2<f64>>,
    /// `[eps_x, eps_y, eps_theta]`.
    pub regularization: [f64; 3],
}

/// The estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// `D`: the actual outline is `D` applied to the ideal outline.
    pub displacement: Displacement,
    /// The degrees of freedom the contacts determine (`x`, `y`, `theta`); the others are held
    /// near the identity by the consistency terms only.
    pub determined: Vec<&'static str>,
    /// Root of the summed squared contact-to-edge distances at the solution (m).
    pub residual: f64,
    /// Edge index (0 = v1v2, ...) each contact was associated with.
    pub edges: Vec<usize>,
    /// Levenberg-Marquardt iterations used.
    pub iterations: usize,
}

/// The ideal outline of a `length` x `width` box centred in the gripper frame, x along the
/// length, vertices counter-clockwise from (-l/2, -w/2).
pub fn outline(length: f64, width: f64) -> [Vector2<f64>; 4] {
    let (l, w) = (length / 2.0, width / 2.0);
    [
        Vector2::new(-l, -w),
        Vector2::new(l, -w),
        Vector2::new(l, w),
        Vector2::new(-l, w),
    ]
}

/// Why an estimate cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimateError {
    /// Nothing to estimate from.
    #[error("contacts: at least 1 contact point is needed, got 0")]
    NoContacts,
    /// A number is NaN or infinite.
    #[error("{0}: not a finite number")]
    NotFinite(String),
    /// The outline has a zero-length edge or no area.
    #[error(
        "vertices: the outline is degenerate ({0}); give 4 distinct corners in order around the box"
    )]
    Degenerate(String),
    /// A consistency weight is not positive.
    #[error("regularization[{0}]: must be > 0 (the thesis uses 0.001)")]
    Regularization(usize),
}

/// `line(v_k v_l)` of Eq. 4.2: `(a, b, c)` with `a x + b y + c = 0` and `(a, b)` a unit normal.
fn line(vk: &Vector2<f64>, vl: &Vector2<f64>) -> Vector3<f64> {
    let d = (vk - vl).norm();
    Vector3::new(
        (vk.y - vl.y) / d,
        (vl.x - vk.x) / d,
        (vk.x * vl.y - vl.x * vk.y) / d,
    )
}

/// Distance from `p` to the segment `a`-`b` (m).
pub fn point_segment_distance(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (a + ab * t - p).norm()
}

fn validate(input: &EstimateInput) -> Result<(), EstimateError> {
    if input.contacts.is_empty() {
        return Err(EstimateError::NoContacts);
    }
    for (i, v) in input.vertices.iter().enumerate() {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(EstimateError::NotFinite(format!("vertices[{i}]")));
        }
    }
    for (i, c) in input.contacts.iter().enumerate() {
        if !c.iter().all(|x| x.is_finite()) {
            return Err(EstimateError::NotFinite(format!("contacts[{i}]")));
        }
    }
    for (i, e) in input.regularization.iter().enumerate() {
        if !e.is_finite() {
            return Err(EstimateError::NotFinite(format!("regularization[{i}]")));
        }
        if *e <= 0.0 {
            return Err(EstimateError::Regularization(i));
        }
    }
    let v = &input.vertices;
    let scale = (0..4)
        .map(|k| (v[(k + 1) % 4] - v[k]).norm())
        .fold(0.0, f64::max);
    for k in 0..4 {
        if (v[(k + 1) % 4] - v[k]).norm() <= 1e-9 * scale.max(1e-12) {
            return Err(EstimateError::Degenerate(format!(
                "edge {} has zero length",
                k + 1
            )));
        }
    }
    // Shoelace area against the size: collinear corners have none.
    let area = (0..4)
        .map(|k| {
            let (a, b) = (v[k], v[(k + 1) % 4]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        / 2.0;
    if area.abs() <= 1e-6 * scale * scale {
        return Err(EstimateError::Degenerate(
            "the corners enclose no area".into(),
        ));
    }
    Ok(())
}

/// Associate each contact with its nearest ideal edge (§4.2.2).
pub fn associate(vertices: &[Vector2<f64>; 4], contacts: &[Vector2<f64>]) -> Vec<usize> {
    contacts
        .iter()
        .map(|c| {
            (0..4)
                .min_by(|&a, &b| {
                    let da = point_segment_distance(c, &vertices[a], &vertices[(a + 1) % 4]);
                    let db = point_segment_distance(c, &vertices[b], &vertices[(b + 1) % 4]);
                    da.total_cmp(&db)
                })
                .unwrap_or(0)
        })
        .collect()
}

/// Data residuals and their Jacobian rows at `p = (x', y', theta')`.
fn residuals(
    lines: &[Vector3<f64>],
    contacts: &[Vector2<f64>],
    p: &Vector3<f64>,
) -> Vec<(f64, Vector3<f64>)> {
    let (s, c) = p.z.sin_cos();
    lines
        .iter()
        .zip(contacts)
        .map(|(l, q)| {
            let px = c * q.x - s * q.y + p.x;
            let py = s * q.x + c * q.y + p.y;
            let r = l.x * px + l.y * py + l.z;
            let dtheta = l.x * (-s * q.x - c * q.y) + l.y * (c * q.x - s * q.y);
            (r, Vector3::new(l.x, l.y, dtheta))
        })
        .collect()
}

fn cost(data: &[(f64, Vector3<f64>)], p: &Vector3<f64>, eps: &[f64; 3]) -> f64 {
    data.iter().map(|(r, _)| r * r).sum::<f64>()
        + (eps[0] * p.x).powi(2)
        + (eps[1] * p.y).powi(2)
        + (eps[2] * p.z).powi(2)
}

/// Estimate the displacement of the held box from the contacts.
///
/// The association of §4.2.2 is made on the raw contacts, then redone on the contacts carried
/// by the estimate, until it no longer changes (at most 5 rounds): with 30 mm and 8 deg of
/// displacement a contact near a corner can start out nearer the neighbouring edge.
pub fn estimate(input: &EstimateInput) -> Result<Estimate, EstimateError> {
    validate(input)?;
    let v = &input.vertices;
    let mut edges = associate(v, &input.contacts);
    let mut iterations = 0;
    let mut solution = solve(v, &edges, &input.contacts, &input.regularization);
    for _ in 0..5 {
        iterations += solution.2;
        let moved: Vec<Vector2<f64>> = input.contacts.iter().map(|c| solution.0.apply(c)).collect();
        let again = associate(v, &moved);
        if again == edges {
            break;
        }
        edges = again;
        solution = solve(v, &edges, &input.contacts, &input.regularization);
    }
    let (d_prime, data, _) = solution;
    let residual = data.iter().map(|(r, _)| r * r).sum::<f64>().sqrt();
    Ok(Estimate {
        displacement: d_prime.inverse(),
        determined: determined(&data, v),
        residual,
        edges,
        iterations,
    })
}

/// Estimate the displacement of the held box from contacts whose edges are known: `edges[i]`
/// (0 = v1v2, ... as in [`Estimate::edges`]) is the side contact `i` was made with. A robot
/// that pushed a side onto the peg knows it: the first point of a convex box to meet the peg
/// lies on the side whose outward normal is nearest the push, whatever the offset (up to 45
/// deg of rotation). Nearest-edge association ([`estimate`]) can pair a contact near a corner
/// with the neighbouring side under a large offset and settle there.
pub fn estimate_on_edges(
    input: &EstimateInput,
    edges: &[usize],
) -> Result<Estimate, EstimateError> {
    validate(input)?;
    if edges.len() != input.contacts.len() || edges.iter().any(|&k| k > 3) {
        return Err(EstimateError::Degenerate(format!(
            "{} edges (each 0-3) for {} contacts",
            edges.len(),
            input.contacts.len()
        )));
    }
    let v = &input.vertices;
    let (d_prime, data, iterations) = solve(v, edges, &input.contacts, &input.regularization);
    let residual = data.iter().map(|(r, _)| r * r).sum::<f64>().sqrt();
    Ok(Estimate {
        displacement: d_prime.inverse(),
        determined: determined(&data, v),
        residual,
        edges: edges.to_vec(),
        iterations,
    })
}

type Residuals = Vec<(f64, Vector3<f64>)>;

/// Levenberg-Marquardt on Eq. 4.3 for a fixed association: `D'`, the data residuals at it, and
/// the iterations used.
fn solve(
    v: &[Vector2<f64>; 4],
    edges: &[usize],
    contacts: &[Vector2<f64>],
    eps: &[f64; 3],
) -> (Displacement, Residuals, usize) {
    let lines: Vec<Vector3<f64>> = edges
        .iter()
        .map(|&k| line(&v[k], &v[(k + 1) % 4]))
        .collect();
    let reg = Matrix3::from_diagonal(&Vector3::new(
        eps[0] * eps[0],
        eps[1] * eps[1],
        eps[2] * eps[2],
    ));
    let mut p = Vector3::zeros();
    let mut data = residuals(&lines, contacts, &p);
    let mut f = cost(&data, &p, eps);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for _ in 0..100 {
        iterations += 1;
        let mut jtj = reg;
        let mut jtr = reg * p;
        for (r, j) in &data {
            jtj += j * j.transpose();
            jtr += j * *r;
        }
        let mut improved = false;
        // Damped steps, raising the damping until the cost falls (Marquardt's diagonal scaling).
        for _ in 0..30 {
            let damped = jtj + Matrix3::from_diagonal(&jtj.diagonal()) * lambda;
            let Some(step) = damped.lu().solve(&-jtr) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = p + step;
            let cand_data = residuals(&lines, contacts, &candidate);
            let cand_f = cost(&cand_data, &candidate, eps);
            if cand_f <= f {
                let converged = step.norm() < 1e-14 || f - cand_f <= 1e-20 * (1.0 + f);
                p = candidate;
                data = cand_data;
                f = cand_f;
                lambda = (lambda / 10.0).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (
        Displacement {
            x: p.x,
            y: p.y,
            theta: p.z,
        },
        data,
        iterations,
    )
}

/// The degrees of freedom the data terms constrain: a dof is determined when its axis has
/// almost no component in the null space of `J^T J` (theta scaled by the outline's size so the
/// three columns compare).
fn determined(data: &[(f64, Vector3<f64>)], v: &[Vector2<f64>; 4]) -> Vec<&'static str> {
    let centre = v.iter().sum::<Vector2<f64>>() / 4.0;
    let size = v
        .iter()
        .map(|p| (p - centre).norm())
        .fold(0.0, f64::max)
        .max(1e-9);
    let mut jtj = Matrix3::zeros();
    for (_, j) in data {
        let js = Vector3::new(j.x, j.y, j.z / size);
        jtj += js * js.transpose();
    }
    let eig = jtj.symmetric_eigen();
    let max = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
    let null: Vec<Vector3<f64>> = (0..3)
        .filter(|&i| eig.eigenvalues[i] <= 1e-6 * max.max(1e-300))
        .map(|i| eig.eigenvectors.column(i).into_owned())
        .collect();
    ["x", "y", "theta"]
        .iter()
        .enumerate()
        .filter(|(i, _)| {
            let axis = Vector3::ith(*i, 1.0);
            let in_null: f64 = null.iter().map(|n| n.dot(&axis).powi(2)).sum();
            in_null.sqrt() < 0.1
        })
        .map(|(_, name)| *name)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points at fractions `t` along the edges `k` of the outline displaced by `d`.
    fn contacts_on(
        d: &Displacement,
        v: &[Vector2<f64>; 4],
        at: &[(usize, f64)],
    ) -> Vec<Vector2<f64>> {
        at.iter()
            .map(|&(k, t)| d.apply(&(v[k] + (v[(k + 1) % 4] - v[k]) * t)))
            .collect()
    }

    fn input(v: [Vector2<f64>; 4], contacts: Vec<Vector2<f64>>) -> EstimateInput {
        EstimateInput {
            vertices: v,
            contacts,
            regularization: DEFAULT_REGULARIZATION,
        }
    }

    fn exact(v: [Vector2<f64>; 4], contacts: Vec<Vector2<f64>>) -> EstimateInput {
        // The consistency terms bias the optimum by eps^2 * value / curvature: ~2e-6 rad at the
        // thesis' 0.001 for a 0.05 rad turn seen over 0.1 m levers. Exactness is tested without.
        EstimateInput {
            regularization: [1e-7; 3],
            ..input(v, contacts)
        }
    }

    #[test]
    fn exact_contacts_on_two_sides_recover_the_displacement() {
        let v = outline(0.315, 0.23);
        let d = Displacement {
            x: 0.012,
            y: -0.007,
            theta: 0.05,
        };
        let c = contacts_on(&d, &v, &[(0, 0.25), (0, 0.75), (1, 0.5)]);
        let e = estimate(&exact(v, c.clone())).unwrap();
        let got = e.displacement;
        assert!(
            (got.x - d.x).abs() < 1e-6 && (got.y - d.y).abs() < 1e-6,
            "{got:?}"
        );
        assert!((got.theta - d.theta).abs() < 1e-6, "{got:?}");
        assert_eq!(e.determined, vec!["x", "y", "theta"]);
        assert!(e.residual < 1e-9);
        // With the thesis' weights the bias stays far below a millimetre or a tenth of a degree.
        let thesis = estimate(&input(v, c)).unwrap().displacement;
        assert!((thesis.x - d.x).abs() < 1e-5 && (thesis.theta - d.theta).abs() < 1e-5);
    }

    #[test]
    fn a_single_contact_fixes_one_translation_and_leaves_the_rest_near_identity() {
        let v = outline(0.315, 0.23);
        let d = Displacement {
            x: 0.02,
            y: 0.01,
            theta: 0.03,
        };
        // One contact in the middle of the right edge (x = +w/2, on the gripper's x axis): it
        // tells how far the box reaches along x only.
        let c = contacts_on(&d, &v, &[(1, 0.5)]);
        let e = estimate(&input(v, c.clone())).unwrap();
        assert_eq!(e.determined, vec!["x"]);
        // The contact ends up on the ideal edge; y and theta stay near zero.
        assert!(e.residual < 1e-6);
        assert!(
            e.displacement.y.abs() < 2e-3 && e.displacement.theta.abs() < 0.02,
            "{e:?}"
        );
        // Two contacts on opposite sides fix the same single dof.
        let c2 = contacts_on(&d, &v, &[(1, 0.5), (3, 0.5)]);
        let e2 = estimate(&input(v, c2)).unwrap();
        assert!(!e2.determined.contains(&"y"), "{e2:?}");
    }

    #[test]
    fn association_picks_the_right_edge_for_large_offsets() {
        use std::f64::consts::TAU;
        let v = outline(0.315, 0.23);
        // Three reference points per side (thesis Fig. 4.10), offsets up to 30 mm / 8 deg.
        let at: Vec<(usize, f64)> = (0..4)
            .flat_map(|k| [0.25, 0.5, 0.75].map(|t| (k, t)))
            .collect();
        for i in 0..200 {
            let a = i as f64 / 200.0 * TAU;
            let r = 0.03 * ((i % 7) as f64 + 1.0) / 7.0;
            let d = Displacement {
                x: r * a.cos(),
                y: r * a.sin(),
                theta: (8f64).to_radians() * (a * 3.0).sin(),
            };
            let c = contacts_on(&d, &v, &at);
            let e = estimate(&exact(v, c)).unwrap();
            let expected: Vec<usize> = at.iter().map(|(k, _)| *k).collect();
            assert_eq!(e.edges, expected, "offset {d:?}");
            let got = e.displacement;
            assert!(
                (got.x - d.x).abs() < 1e-6 && (got.y - d.y).abs() < 1e-6,
                "{got:?} vs {d:?}"
            );
            assert!((got.theta - d.theta).abs() < 1e-6, "{got:?} vs {d:?}");
        }
    }

    #[test]
    fn bad_input_is_refused_with_the_field() {
        let v = outline(0.3, 0.2);
        assert_eq!(estimate(&input(v, vec![])), Err(EstimateError::NoContacts));
        let nan = estimate(&input(v, vec![Vector2::new(f64::NAN, 0.0)])).unwrap_err();
        assert_eq!(nan.to_string(), "contacts[0]: not a finite number");
        let flat = [v[0], v[1], v[1] * 2.0 - v[0], v[1] * 3.0 - v[0] * 2.0];
        assert!(matches!(
            estimate(&input(flat, vec![Vector2::zeros()])),
            Err(EstimateError::Degenerate(_))
        ));
        let mut i = input(v, vec![Vector2::zeros()]);
        i.regularization[2] = 0.0;
        assert_eq!(estimate(&i), Err(EstimateError::Regularization(2)));
    }
}
