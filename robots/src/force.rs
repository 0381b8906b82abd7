//! UR force mode (`force_mode(task_frame, selection, wrench, 2, limits)`): along the selected
//! axes of a task frame the arm moves so that the tool applies a wanted wrench on what it
//! touches (an admittance: tool speed proportional to the wrench error, up to a limit per
//! axis); along the others it follows the running motion. Shared by every backend that has a
//! force-torque sensor (the twin, and the virtual UR's URScript emulation), so the same command
//! moves them alike.

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};

use crate::chain::{DOF, Joints, KinematicChain};
use crate::robot::Wrench;

/// A force-mode command (UR `force_mode` of type 2: the task frame as given). The moment
/// reference point and the turning point of the rotational axes is the flange (palletwin's
/// control program runs with a zero TCP offset, `set_tcp(p[0, 0, 0, 0, 0, 0])`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceMode {
    /// `base_from_task`: the frame the selection, wrench and limits are given in.
    pub base_from_task: Isometry3<f64>,
    /// Compliant axes (x, y, z, rx, ry, rz of the task frame).
    pub selection: [bool; 6],
    /// The wrench to apply on the environment along the compliant axes (N, N m).
    pub wrench: [f64; 6],
    /// Largest tool speed along the compliant axes (m/s, rad/s; magnitudes).
    pub limits: [f64; 6],
}

impl ForceMode {
    /// Push along `direction` (base frame, any length) with `force` (N) at most `speed` (m/s),
    /// every other axis held: a guarded push that presses with `force` once it meets
    /// something. `None` for a zero direction.
    pub fn push(direction: &Vector3<f64>, force: f64, speed: f64) -> Option<ForceMode> {
        let x = direction.try_normalize(1e-9)?;
        // Any frame whose x is the push direction.
        let rotation = nalgebra::UnitQuaternion::rotation_between(&Vector3::x(), &x)
            .unwrap_or_else(|| {
                // x opposite to the base's x: half a turn about z.
                nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
            });
        Some(ForceMode {
            base_from_task: Isometry3::from_parts(nalgebra::Translation3::identity(), rotation),
            selection: [true, false, false, false, false, false],
            wrench: [force, 0.0, 0.0, 0.0, 0.0, 0.0],
            limits: [speed.abs(), 0.0, 0.0, 0.0, 0.0, 0.0],
        })
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        let p = &self.base_from_task;
        p.translation.vector.iter().all(|v| v.is_finite())
            && p.rotation.coords.iter().all(|v| v.is_finite())
            && self
                .wrench
                .iter()
                .chain(&self.limits)
                .all(|v| v.is_finite())
    }
}

/// The admittance that turns a [`ForceMode`] into a tool twist, with its wrench filter's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Admittance {
    /// The applied wrench low-passed (base frame), so the sensor's noise does not become speed
    /// noise; None before the first period.
    filtered: Option<[f64; 6]>,
}

impl Admittance {
    /// Speed per newton of wrench error (m/s/N) and per newton metre (rad/s/(N m)): 10 N of
    /// error moves the tool at 2 cm/s (an estimate of a UR's default damping, not a
    /// published value).
    pub const GAINS: [f64; 2] = [0.002, 0.02];
    /// Time constant of the wrench's low-pass filter (s).
    pub const FILTER: f64 = 0.02;

    /// The tool twist (base frame: linear m/s, angular rad/s) for one period `dt`: `twist`
    /// (the running motion's) with its compliant axes replaced by the admittance's speed for
    /// `applied`, the wrench the tool applies now (base frame, see [`applied_wrench`]).
    pub fn twist(
        &mut self,
        mode: &ForceMode,
        twist: [f64; 6],
        applied: [f64; 6],
        dt: f64,
    ) -> [f64; 6] {
        let k = (dt / Self::FILTER).min(1.0);
        let applied = match self.filtered {
            Some(f) => std::array::from_fn(|i| f[i] + k * (applied[i] - f[i])),
            None => applied,
        };
        self.filtered = Some(applied);
        let r = mode.base_from_task.rotation;
        let to_task = |v: [f64; 3]| r.inverse() * Vector3::from(v);
        let (mut lin, mut ang) = (
            to_task([twist[0], twist[1], twist[2]]),
            to_task([twist[3], twist[4], twist[5]]),
        );
        let (f, m) = (
            to_task([applied[0], applied[1], applied[2]]),
            to_task([applied[3], applied[4], applied[5]]),
        );
        for k in 0..3 {
            if mode.selection[k] {
                let v = Self::GAINS[0] * (mode.wrench[k] - f[k]);
                lin[k] = v.clamp(-mode.limits[k].abs(), mode.limits[k].abs());
            }
            if mode.selection[k + 3] {
                let w = Self::GAINS[1] * (mode.wrench[k + 3] - m[k]);
                ang[k] = w.clamp(-mode.limits[k + 3].abs(), mode.limits[k + 3].abs());
            }
        }
        let (lin, ang) = (r * lin, r * ang);
        [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    }
}

/// The wrench the tool applies on what it touches (base frame, moment about the TCP at
/// `base_from_tcp`): the flange's F/T load (`Observation::wrench`, base frame, at the flange)
/// with the sign turned.
pub fn applied_wrench(
    load: &Wrench,
    base_from_flange: &Isometry3<f64>,
    base_from_tcp: &Isometry3<f64>,
) -> [f64; 6] {
    let lever = base_from_flange.translation.vector - base_from_tcp.translation.vector;
    let moment = load.torque + lever.cross(&load.force);
    let (f, m) = (-load.force, -moment);
    [f.x, f.y, f.z, m.x, m.y, m.z]
}

/// Joint speeds (rad/s) that give the TCP at `flange_from_tcp` the twist `twist` (base frame)
/// at `q`: damped least squares on the flange's Jacobian, so a singular pose gives bounded
/// speeds instead of none.
pub fn joint_speeds_for_twist(
    chain: &KinematicChain,
    q: &Joints,
    flange_from_tcp: &Isometry3<f64>,
    twist: &[f64; 6],
) -> Joints {
    let frames = chain.frames(q);
    let jac = chain.jacobian_from_frames(&frames);
    let w = Vector3::new(twist[3], twist[4], twist[5]);
    // The flange moves as the TCP does, less the rotation's share of the lever between.
    let r = (frames.base_from_flange * flange_from_tcp)
        .translation
        .vector
        - frames.base_from_flange.translation.vector;
    let v = Vector3::new(twist[0], twist[1], twist[2]) - w.cross(&r);
    let x = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
    const DAMPING: f64 = 1e-2;
    let jjt = jac * jac.transpose() + Matrix6::identity() * DAMPING * DAMPING;
    match jjt.cholesky() {
        Some(ch) => {
            let qd = jac.transpose() * ch.solve(&x);
            std::array::from_fn(|i| qd[i])
        }
        None => [0.0; DOF],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_push_moves_at_its_limit_in_free_space_and_stops_where_the_force_is_reached() {
        let mode = ForceMode::push(&Vector3::new(0.0, -2.0, 0.0), 15.0, 0.01).unwrap();
        let mut a = Admittance::default();
        // Nothing touched: the full limit along -y, nothing else.
        let t = a.twist(&mode, [0.0; 6], [0.0; 6], 0.002);
        assert!((t[1] + 0.01).abs() < 1e-12, "{t:?}");
        assert!(t[0].abs() < 1e-12 && t[2].abs() < 1e-12 && t[3..].iter().all(|v| *v == 0.0));
        // Pressing with the wanted 15 N along -y: at rest.
        let mut a = Admittance::default();
        let t = a.twist(&mode, [0.0; 6], [0.0, -15.0, 0.0, 0.0, 0.0, 0.0], 0.002);
        assert!(t.iter().all(|v| v.abs() < 1e-12), "{t:?}");
        // Pressing harder: it backs off.
        let mut a = Admittance::default();
        let t = a.twist(&mode, [0.0; 6], [0.0, -20.0, 0.0, 0.0, 0.0, 0.0], 0.002);
        assert!(t[1] > 0.0, "{t:?}");
        // A push opposite to the base's x still gets a frame.
        let back = ForceMode::push(&-Vector3::x(), 20.0, 0.02).unwrap();
        let t = Admittance::default().twist(&back, [0.0; 6], [0.0; 6], 0.002);
        assert!((t[0] + 0.02).abs() < 1e-12, "{t:?}");
        assert!(ForceMode::push(&Vector3::zeros(), 5.0, 0.02).is_none());
    }

    #[test]
    fn the_applied_wrench_turns_the_load_and_moves_the_moment_to_the_tcp() {
        let load = Wrench {
            force: Vector3::new(0.0, 0.0, 10.0),
            torque: Vector3::zeros(),
        };
        let flange = Isometry3::translation(0.0, 0.0, 1.0);
        let tcp = Isometry3::translation(0.1, 0.0, 1.0);
        let w = applied_wrench(&load, &flange, &tcp);
        assert_eq!(&w[..3], &[0.0, 0.0, -10.0]);
        // Lever (-0.1, 0, 0) x (0, 0, 10) = (0, 1, 0); turned: (0, -1, 0).
        assert!((w[4] + 1.0).abs() < 1e-12, "{w:?}");
    }
}
