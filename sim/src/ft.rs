//! The UR10e flange force-torque sensor model (design/physics-model.md §2.3): the true wrench
//! plus a per-episode bias that `zero` resets to a small residual, a slow random-walk drift and
//! white noise per 500 Hz sample, saturated at the sensor's range. Seeded.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use robots::Wrench;

/// Noise and range figures of the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FtParams {
    /// Force range (N).
    pub force_range: f64,
    /// Torque range (N m).
    pub torque_range: f64,
    /// White noise per sample (N): a 5 N precision read as 3 sigma.
    pub force_sigma: f64,
    /// White noise per sample (N m): 0.2 N m precision as 3 sigma.
    pub torque_sigma: f64,
    /// Bias before any zeroing, uniform within +- this (N): the 5.5 N accuracy.
    pub force_bias: f64,
    /// Bias before any zeroing (N m).
    pub torque_bias: f64,
    /// Residual bias right after zeroing, 1 sigma (N).
    pub force_residual: f64,
    /// Residual bias right after zeroing, 1 sigma (N m).
    pub torque_residual: f64,
    /// Drift, 1 sigma per minute (N).
    pub force_drift: f64,
    /// Drift, 1 sigma per minute (N m).
    pub torque_drift: f64,
}

impl Default for FtParams {
    fn default() -> Self {
        FtParams {
            force_range: 100.0,
            torque_range: 10.0,
            force_sigma: 1.7,
            torque_sigma: 0.07,
            force_bias: 5.5,
            torque_bias: 0.5,
            force_residual: 0.5,
            torque_residual: 0.03,
            force_drift: 0.5,
            torque_drift: 0.02,
        }
    }
}

/// The sensor's state.
#[derive(Debug, Clone)]
pub struct FtSensor {
    params: FtParams,
    rng: ChaCha8Rng,
    bias: Wrench,
    reference: Wrench,
}

fn gaussian(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    // sigma > 0 always (checked by the parameter defaults); a zero sigma gives zeros.
    match Normal::new(0.0, sigma) {
        Ok(n) => Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng)),
        Err(_) => Vector3::zeros(),
    }
}

impl FtSensor {
    /// A sensor with its episode bias drawn from `seed`.
    pub fn new(params: FtParams, seed: u64) -> FtSensor {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut uniform =
            |range: f64| Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0) * range);
        let bias = Wrench {
            force: uniform(params.force_bias),
            torque: uniform(params.torque_bias),
        };
        FtSensor {
            params,
            rng,
            bias,
            reference: Wrench::default(),
        }
    }

    /// One sample of the sensor loaded with `truth` (flange frame), after `dt` seconds.
    pub fn measure(&mut self, truth: &Wrench, dt: f64) -> Wrench {
        let p = self.params;
        let per_minute = (dt / 60.0).sqrt();
        self.bias.force += gaussian(&mut self.rng, p.force_drift * per_minute);
        self.bias.torque += gaussian(&mut self.rng, p.torque_drift * per_minute);
        let force = truth.force - self.reference.force
            + self.bias.force
            + gaussian(&mut self.rng, p.force_sigma);
        let torque = truth.torque - self.reference.torque
            + self.bias.torque
            + gaussian(&mut self.rng, p.torque_sigma);
        Wrench {
            force: force.map(|v| v.clamp(-p.force_range, p.force_range)),
            torque: torque.map(|v| v.clamp(-p.torque_range, p.torque_range)),
        }
    }

    /// Zero at the current true load: what remains is a small residual bias.
    pub fn zero(&mut self, truth: &Wrench) {
        let p = self.params;
        self.reference = *truth;
        self.bias = Wrench {
            force: gaussian(&mut self.rng, p.force_residual),
            torque: gaussian(&mut self.rng, p.torque_residual),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_of(sensor: &mut FtSensor, truth: &Wrench, n: usize) -> Wrench {
        let mut sum = Wrench::default();
        for _ in 0..n {
            let w = sensor.measure(truth, 0.002);
            sum.force += w.force;
            sum.torque += w.torque;
        }
        Wrench {
            force: sum.force / n as f64,
            torque: sum.torque / n as f64,
        }
    }

    #[test]
    fn zeroing_leaves_a_small_residual_and_the_noise_matches_the_datasheet() {
        let truth = Wrench {
            force: Vector3::new(3.0, -2.0, 15.0),
            torque: Vector3::new(0.3, 0.1, 0.0),
        };
        let mut s = FtSensor::new(FtParams::default(), 7);
        s.zero(&truth);
        let m = mean_of(&mut s, &truth, 2000);
        assert!(m.force.norm() < 2.0 && m.torque.norm() < 0.15, "{m:?}");
        // Spread of single samples: 1.7 N per axis.
        let samples: Vec<f64> = (0..4000)
            .map(|_| s.measure(&truth, 0.002).force.x)
            .collect();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let var = samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / samples.len() as f64;
        assert!((var.sqrt() - 1.7).abs() < 0.1, "sigma {}", var.sqrt());
    }

    #[test]
    fn readings_saturate_at_the_range_and_the_same_seed_repeats() {
        let big = Wrench {
            force: Vector3::new(500.0, 0.0, 0.0),
            torque: Vector3::new(0.0, -50.0, 0.0),
        };
        let mut a = FtSensor::new(FtParams::default(), 3);
        let mut b = FtSensor::new(FtParams::default(), 3);
        let wa = a.measure(&big, 0.002);
        assert_eq!(wa.force.x, 100.0);
        assert_eq!(wa.torque.y, -10.0);
        assert_eq!(wa, b.measure(&big, 0.002));
    }
}
