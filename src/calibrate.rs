//! The contact-detection calibration of thesis §4.3.1, run in the twin: push a held box onto the
//! peg with a long side and with a short side, for an empty and a heavy box, and measure how far
//! inside the box the detected contact point lies (the box tilts on its cups before the torque
//! passes tau_max, so the gripper travels on past the first touch). Those depths are the
//! amounts `f_x`, `f_y` by which the estimator shrinks the ideal outline.
//!
//! [`fit_compliance`] turns the same pushes round: it finds the bending stiffness of the grasp
//! joint at which the empty box's depths are the thesis' measured ones, so the heavy box's can
//! be predicted with nothing refitted.

use serde::Serialize;

use control::ProbeFace;
use sim::Twin;
use sim::suction::GraspStiffness;
use world::Scenario;

use crate::episode::{self, Controller, Outcome};

/// One calibration push.
#[derive(Debug, Clone, Serialize)]
pub struct Push {
    /// Box mass (kg).
    pub mass: f64,
    /// Side pushed.
    pub face: ProbeFace,
    /// Torque threshold (N m).
    pub tau_max: f64,
    /// How far inside the ideal face the detected contact lies (m).
    pub depth: f64,
    /// Gripper travel from the start of the push to detection (m).
    pub travel: f64,
}

/// The calibration: `f_x` (shrink of the box's length, from short-side pushes) and `f_y` (of its
/// width, from long-side pushes), per box mass.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Every push.
    pub pushes: Vec<Push>,
}

impl Calibration {
    /// The depth measured pushing `face` of a box of `mass` (m), if that push ran.
    pub fn depth(&self, mass: f64, face: ProbeFace) -> Option<f64> {
        self.pushes
            .iter()
            .find(|p| p.face == face && (p.mass - mass).abs() < 1e-9)
            .map(|p| p.depth)
    }

    /// `[f_x, f_y]` for a box of `mass`: the short-side and long-side depths (0 where missing).
    pub fn shrink(&self, mass: f64) -> [f64; 2] {
        [
            self.depth(mass, ProbeFace::ShortSide).unwrap_or(0.0),
            self.depth(mass, ProbeFace::LongSide).unwrap_or(0.0),
        ]
    }
}

/// Run the four pushes on `scenario` (its first box, with masses `empty` and `heavy`), with the
/// gripper's own grasp stiffness.
pub fn calibrate(scenario: &Scenario, masses: &[f64]) -> Result<Calibration, String> {
    calibrate_with(scenario, masses, None)
}

/// [`calibrate`] with the grasp joint's stiffness set to `stiffness` (None: the gripper's own).
pub fn calibrate_with(
    scenario: &Scenario,
    masses: &[f64],
    stiffness: Option<GraspStiffness>,
) -> Result<Calibration, String> {
    let mut pushes = Vec::new();
    for &mass in masses {
        for face in [ProbeFace::ShortSide, ProbeFace::LongSide] {
            pushes.push(push(scenario, mass, face, stiffness)?);
        }
    }
    Ok(Calibration { pushes })
}

/// One push of `face` of the first box at `mass`.
fn push(
    scenario: &Scenario,
    mass: f64,
    face: ProbeFace,
    stiffness: Option<GraspStiffness>,
) -> Result<Push, String> {
    let mut s = scenario.clone();
    s.grasp_offset = None;
    for p in &mut s.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = mass;
        }
    }
    let mut twin = Twin::build(&s).map_err(|e| e.to_string())?;
    if let Some(k) = stiffness {
        twin.set_grasp_stiffness(k);
    }
    let cell = episode::Cell::of(&twin);
    let (probe, target) = episode::probe_controller(&cell, face)?;
    let size = twin
        .scene()
        .scene_box(&target)
        .map(|b| b.size)
        .ok_or("the target box vanished")?;
    let mut controller = Controller::Probe(probe);
    let report = episode::run(&mut twin, &cell, &mut controller, &target, 60.0, None)?;
    if report.outcome != Outcome::Completed {
        return Err(format!(
            "calibration push ({mass} kg, {face:?}) did not complete: {}",
            report.failure.unwrap_or_default()
        ));
    }
    let probe = report.probe.ok_or("no contact detected")?;
    // The ideal face in the TCP frame, corrected by the true grasp (no offset was asked for; the
    // grasp joint's sag is what remains).
    let [ox, oy, _] = report.grasp_offset_true.unwrap_or([0.0; 3]);
    let (half, along, detected) = match face {
        ProbeFace::ShortSide => (size.x / 2.0, ox, probe.contact_in_tcp[0]),
        ProbeFace::LongSide => (size.y / 2.0, oy, probe.contact_in_tcp[1]),
    };
    Ok(Push {
        mass,
        face,
        tau_max: if mass < 1.0 { 1.0 } else { 3.0 },
        depth: half + along - detected,
        travel: probe.travel,
    })
}

/// Bending stiffnesses (N m/rad) the fit searches between: from a tenth of one soft bellows
/// cup's to twice the stiffest flat cup's of the stiffness table, summed over the PXT's four
/// cups (`sim::suction::GraspStiffness::for_gripper`: 5-25 N m/rad a cup).
pub const FIT_RANGE: [f64; 2] = [2.0, 200.0];

/// The grasp's bending stiffness fitted on one box and the depths it predicts for another.
#[derive(Debug, Clone, Serialize)]
pub struct ComplianceFit {
    /// The box mass the fit matched (kg) and its target `[f_x, f_y]` (m): the inputs.
    pub fitted_mass: f64,
    /// See `fitted_mass`.
    pub targets: [f64; 2],
    /// The fitted stiffness about TCP x (a long side pushed: `f_y`) and about TCP y (a short
    /// side pushed: `f_x`), N m/rad.
    pub stiffness: [f64; 2],
    /// Whether each target was reached inside [`FIT_RANGE`]; false: the nearest end of it.
    pub reached: [bool; 2],
    /// The bending stop the fit held fixed (rad).
    pub bend_stop: f64,
    /// The pushes at the fitted stiffness: the fitted box, then the predicted ones (outputs).
    pub calibration: Calibration,
}

/// Fit the grasp joint's bending stiffness about TCP y on `targets[0]` (`f_x`, a short side
/// pushed) and about TCP x on `targets[1]` (`f_y`), with a box of `mass` and the bending stop at
/// `bend_stop` (rad), by bisection (the depth falls as the stiffness rises); then run the
/// calibration at the fitted stiffness for `mass` and for every mass of `predict`.
pub fn fit_compliance(
    scenario: &Scenario,
    mass: f64,
    targets: [f64; 2],
    predict: &[f64],
    bend_stop: f64,
) -> Result<ComplianceFit, String> {
    let twin = Twin::build(scenario).map_err(|e| e.to_string())?;
    let mut fitted = twin.grasp_stiffness();
    fitted.bend_stop = bend_stop;
    // (axis of `angular`, the side pushed, its target): f_x tilts the box about TCP y, f_y about
    // TCP x. Each axis is fitted with the other at its latest value, twice round (the two pushes
    // tilt the box about different axes, but not independently).
    let axes = [
        (1, ProbeFace::ShortSide, targets[0]),
        (0, ProbeFace::LongSide, targets[1]),
    ];
    let mut reached = [true; 2];
    for _round in 0..2 {
        for &(axis, face, target) in &axes {
            let current = fitted;
            let depth = |k: f64| {
                let mut s = current;
                s.angular[axis] = k;
                push(scenario, mass, face, Some(s)).map(|p| p.depth)
            };
            let (mut lo, mut hi) = (FIT_RANGE[0].ln(), FIT_RANGE[1].ln());
            reached[axis] = true;
            fitted.angular[axis] = if depth(lo.exp())? < target {
                reached[axis] = false;
                lo.exp()
            } else if depth(hi.exp())? > target {
                reached[axis] = false;
                hi.exp()
            } else {
                // 12 halvings of a 100x range: within 0.06 % of the stiffness.
                for _ in 0..12 {
                    let mid = 0.5 * (lo + hi);
                    if depth(mid.exp())? > target {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                (0.5 * (lo + hi)).exp()
            };
        }
    }
    let mut masses = vec![mass];
    masses.extend_from_slice(predict);
    let calibration = calibrate_with(scenario, &masses, Some(fitted))?;
    Ok(ComplianceFit {
        fitted_mass: mass,
        targets,
        stiffness: [fitted.angular.x, fitted.angular.y],
        reached,
        bend_stop,
        calibration,
    })
}
