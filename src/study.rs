//! `study estimation`: the thesis' Table 4.1 / 4.2 experiment in the twin. For each contact
//! configuration and execution mode, run trials (pick with the mode's grasp offset, touch the
//! peg at the configuration's points, estimate) and average the ground-truth offsets and the
//! residual errors. Trials are seeded by (mode, trial), independent of threads and shared by the
//! configurations: paired trials.
//!
//! A [`Trial`] serialises to one line of the contact data set (`study estimation --export`,
//! `docs/contact-datasets.md`): the contacts with the wrench around each, so estimators can be
//! worked on without running the twin.

use serde::{Deserialize, Serialize};

use control::contacts::configuration;
use robots::{Observation, Wrench};
use sim::Twin;
use world::{GraspOffsetConfig, GraspOffsetMode, Scenario};

use crate::episode::{self, Controller, EpisodeReport, Observer, Outcome};

/// Wrench window around a contact: from this long before its detection (s)...
pub const WINDOW_BEFORE: f64 = 0.3;
/// ... to this long after it (s).
pub const WINDOW_AFTER: f64 = 0.1;

/// One trial; also one line of `trials.jsonl` (`study estimation --export`):
///
/// ```text
/// {"configuration":"M8","mode":"e-det","seed":25,
///  "box_size":[0.315,0.23,0.2],"shrink":[fx,fy],
///  "truth":[x,y,theta] | null,
///  "contacts":[{"point":[x,y],"time":t,"torque":tau,
///               "wrench":{"time":[t..],"force":[[fx,fy,fz]..],"torque":[[tx,ty,tz]..]}}, ..],
///  "estimate":[x,y,theta] | null,
///  "error_xy_m":r | null,"error_theta_rad":r | null,
///  "failure":"why" | null}
/// ```
///
/// SI units throughout (m, rad, s, N, N m); contact points in the gripper (TCP) frame.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Trial {
    /// Configuration (`M1`..`M24`).
    pub configuration: String,
    /// Mode (`e-det`, `h-det`, `e-man`, `h-man`).
    pub mode: String,
    /// Seed.
    pub seed: u64,
    /// Box size (m): the estimator's ideal outline is its x, y less `2 * shrink`.
    pub box_size: [f64; 3],
    /// `[f_x, f_y]` the outline was shrunk by for the estimate (m).
    pub shrink: [f64; 2],
    /// The true offset (x, y m, theta rad), when the pick sealed.
    pub truth: Option<[f64; 3]>,
    /// The contacts the probe detected, in order (also those of a trial that failed later).
    pub contacts: Vec<Contact>,
    /// The estimate (x, y m, theta rad), when the trial completed.
    pub estimate: Option<[f64; 3]>,
    /// Position error of the estimate (m), when the trial completed.
    pub error_xy_m: Option<f64>,
    /// Orientation error of the estimate (rad), when the trial completed.
    pub error_theta_rad: Option<f64>,
    /// Why it did not complete.
    pub failure: Option<String>,
}

impl Trial {
    /// `[r_xy m, r_theta rad]`, when the trial completed against a known truth.
    pub fn error(&self) -> Option<[f64; 2]> {
        self.error_xy_m
            .zip(self.error_theta_rad)
            .map(|(a, b)| [a, b])
    }
}

/// One detected contact.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Contact {
    /// The contact point, gripper (TCP) frame (x, y m).
    pub point: [f64; 2],
    /// Simulated time of the detection (s).
    pub time: f64,
    /// Filtered horizontal flange torque that passed the threshold (N m).
    pub torque: f64,
    /// The flange wrench from `WINDOW_BEFORE` before to `WINDOW_AFTER` after `time`; empty
    /// unless the trial recorded it.
    pub wrench: WrenchWindow,
}

/// A wrench time series, one entry per control period: the flange wrench of each
/// `Observation` (base frame at the flange, F/T sensor zeroed before the pushes, noise included).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchWindow {
    /// Simulated time (s).
    pub time: Vec<f64>,
    /// Force (N).
    pub force: Vec<[f64; 3]>,
    /// Torque (N m).
    pub torque: Vec<[f64; 3]>,
}

/// An [`Observer`] that keeps every tick's (time, wrench), to cut windows from once the
/// contact times are known.
#[derive(Debug, Clone, Default)]
pub struct WrenchLog {
    /// (`Observation::time_ns`, wrench): whole nanoseconds, so window ends cut exactly.
    samples: Vec<(u64, Wrench)>,
}

impl WrenchLog {
    /// The samples with `from <= time <= to` (s, to the nanosecond).
    pub fn window(&self, from: f64, to: f64) -> WrenchWindow {
        let ns = |t: f64| (t * 1e9).round().max(0.0) as u64;
        let (from, to) = (ns(from), ns(to));
        // Ticks come in time order: binary search both ends.
        let a = self.samples.partition_point(|(t, _)| *t < from);
        let b = self.samples.partition_point(|(t, _)| *t <= to).max(a);
        let mut w = WrenchWindow::default();
        for (t, x) in &self.samples[a..b] {
            w.time.push(*t as f64 * 1e-9);
            w.force.push([x.force.x, x.force.y, x.force.z]);
            w.torque.push([x.torque.x, x.torque.y, x.torque.z]);
        }
        w
    }

    fn push(&mut self, obs: &Observation) {
        self.samples.push((obs.time_ns, obs.wrench));
    }
}

impl Observer for WrenchLog {
    fn start(&mut self, _twin: &Twin) -> Result<(), String> {
        self.samples.clear();
        Ok(())
    }

    fn tick(&mut self, _twin: &Twin, obs: &Observation, _tick: u64) -> Result<(), String> {
        self.push(obs);
        Ok(())
    }

    fn tick_remote(&mut self, obs: &Observation, _tick: u64) {
        self.push(obs);
    }

    fn finish(&mut self, _twin: &Twin, _report: &EpisodeReport) -> Result<(), String> {
        Ok(())
    }
}

/// Box mass of a mode: E = empty (0.25 kg), H = heavy (1.6 kg), thesis §4.3.2.
pub fn mode_mass(mode: GraspOffsetMode) -> f64 {
    match mode {
        GraspOffsetMode::EDet | GraspOffsetMode::EMan => 0.25,
        GraspOffsetMode::HDet | GraspOffsetMode::HMan => 1.6,
    }
}

/// Run one trial; with `record`, keep the wrench around each contact (for `--export`).
pub fn trial(
    base: &Scenario,
    config: &str,
    mode: GraspOffsetMode,
    seed: u64,
    shrink: [f64; 2],
    record: bool,
) -> Trial {
    let mut s = base.clone();
    s.seed = seed;
    s.grasp_offset = Some(GraspOffsetConfig::Mode { mode });
    for p in &mut s.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = mode_mass(mode);
        }
    }
    let mut t = Trial {
        configuration: config.to_string(),
        mode: mode.as_str().to_string(),
        seed,
        box_size: [0.0; 3],
        shrink,
        truth: None,
        contacts: Vec::new(),
        estimate: None,
        error_xy_m: None,
        error_theta_rad: None,
        failure: None,
    };
    let fail = |mut t: Trial, why: String| {
        t.failure = Some(why);
        t
    };
    let Some(points) = configuration(config) else {
        return fail(t, format!("unknown configuration {config}"));
    };
    let mut twin = match Twin::build(&s) {
        Ok(t) => t,
        Err(e) => return fail(t, e.to_string()),
    };
    let cell = episode::Cell::of(&twin);
    let (probe, target) = match episode::estimation_controller(&cell, points) {
        Ok(p) => p,
        Err(e) => return fail(t, e),
    };
    let size = probe.config().box_size;
    t.box_size = [size.x, size.y, size.z];
    let mut controller = match episode::observed(&cell, Controller::Probe(probe)) {
        Ok(c) => c,
        Err(e) => return fail(t, e),
    };
    let mut log = WrenchLog::default();
    let observer: Option<&mut dyn Observer> = if record { Some(&mut log) } else { None };
    let report = match episode::run(&mut twin, &cell, &mut controller, &target, 400.0, observer) {
        Ok(r) => r,
        Err(e) => return fail(t, e),
    };
    t.truth = report.grasp_offset_true;
    let Some(probe) = controller.probe() else {
        return fail(t, "not a probe".into());
    };
    t.contacts = probe
        .results()
        .iter()
        .map(|r| Contact {
            point: [r.contact_in_tcp[0], r.contact_in_tcp[1]],
            time: r.time,
            torque: r.torque,
            wrench: log.window(r.time - WINDOW_BEFORE, r.time + WINDOW_AFTER),
        })
        .collect();
    if report.outcome != Outcome::Completed {
        return fail(t, report.failure.unwrap_or_default());
    }
    match crate::estimation::estimate_from(config, probe, shrink, t.truth) {
        Ok(e) => {
            let d = e.displacement;
            t.estimate = Some([d.x, d.y, d.theta]);
            t.error_xy_m = e.error_xy_m;
            t.error_theta_rad = e.error_theta_rad;
            t
        }
        Err(e) => fail(t, e),
    }
}

/// Seed of trial `k` of a mode: independent of the order and the thread it runs on, and of
/// the configuration, so that every configuration is evaluated on the same trials (the same
/// grasp offsets, the same camera and sensor noise): paired trials, as the thesis' equal
/// columns across configurations suggest (issue 24).
pub fn trial_seed(mode_index: usize, k: usize) -> u64 {
    10_007 * mode_index as u64 + k as u64 + 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn a_window_keeps_both_ends_to_the_nanosecond() {
        // 500 Hz ticks: 2 ms apart; 0.3 s before to 0.1 s after a contact is 201 samples.
        let mut log = WrenchLog::default();
        for k in 0..1000u64 {
            let f = k as f64;
            log.samples.push((
                k * 2_000_000,
                Wrench {
                    force: Vector3::new(f, 0.0, 0.0),
                    torque: Vector3::new(0.0, f, 0.0),
                },
            ));
        }
        let t = 0.5;
        let w = log.window(t - WINDOW_BEFORE, t + WINDOW_AFTER);
        assert_eq!(w.time.len(), 201);
        assert_eq!((w.force.len(), w.torque.len()), (201, 201));
        assert!((w.time[0] - 0.2).abs() < 1e-12 && (w.time[200] - 0.6).abs() < 1e-12);
        assert_eq!(w.force[0], [100.0, 0.0, 0.0]);
        assert_eq!(w.torque[200], [0.0, 300.0, 0.0]);
        // Before the first tick and past the last: clipped, never a panic.
        assert_eq!(log.window(-1.0, 0.001).time.len(), 1);
        assert!(log.window(5.0, 6.0).time.is_empty());
    }
}
