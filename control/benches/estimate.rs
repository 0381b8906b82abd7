//! Estimator solve time for 1, 3 and 12 contacts (thesis configurations of those sizes), on a
//! 0.315 x 0.23 m outline displaced by 20 mm and 5 deg.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;

use control::estimate::{DEFAULT_REGULARIZATION, Displacement, EstimateInput, estimate};

fn outline() -> [Vector2<f64>; 4] {
    control::estimate::outline(0.315, 0.23)
}

fn contacts(at: &[(usize, f64)]) -> Vec<Vector2<f64>> {
    let v = outline();
    let d = Displacement {
        x: 0.016,
        y: -0.012,
        theta: 5f64.to_radians(),
    };
    at.iter()
        .map(|&(k, t)| d.apply(&(v[k] + (v[(k + 1) % 4] - v[k]) * t)))
        .collect()
}

fn bench(c: &mut Criterion) {
    let all: Vec<(usize, f64)> = (0..4)
        .flat_map(|k| [0.25, 0.5, 0.75].map(|t| (k, t)))
        .collect();
    for (name, at) in [
        ("1 contact", vec![(1, 0.5)]),
        ("3 contacts", vec![(0, 0.25), (0, 0.75), (1, 0.5)]),
        ("12 contacts", all),
    ] {
        let input = EstimateInput {
            vertices: outline(),
            contacts: contacts(&at),
            regularization: DEFAULT_REGULARIZATION,
        };
        c.bench_function(&format!("estimate {name}"), |b| {
            b.iter(|| estimate(black_box(&input)).unwrap())
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
