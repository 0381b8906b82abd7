//! The joint actuator model shared by every simulated backend: a position-controlled arm that
//! tracks servo, speed and stop commands within its speed and acceleration limits, like a UR
//! controller running `servoj`, `speedj` and `stopj`.

use crate::chain::{DOF, Joints};
use crate::robot::{Motion, RobotSpec};

/// Speed for the next period that moves towards `error` (rad) without overshoot: limited by the
/// speed limit, by the distance left, by the braking distance, and by the acceleration from the
/// current speed.
pub fn servo_speed(error: f64, current: f64, v_max: f64, a_max: f64, dt: f64) -> f64 {
    // Largest speed v with v dt + v^2 / (2 a) <= |error|: after this period the arm can still
    // brake to rest before the target (discrete braking covers less than v^2 / 2a).
    let braking = a_max * (-dt + (dt * dt + 2.0 * error.abs() / a_max).sqrt());
    let wanted = error.signum() * (error.abs() / dt).min(v_max).min(braking);
    wanted.clamp(current - a_max * dt, current + a_max * dt)
}

/// Joint positions and speeds after one period of `motion` from `(q, qd)`. Targets are clamped
/// into the position limits; a speed command that runs into a limit stops there, as the
/// controller would. `motion` must be finite (callers refuse non-finite commands first).
/// `Motion::Force` needs the force-torque sensor: a backend turns it into joint speeds
/// ([`crate::force`]) before this; one that reaches here brakes the arm as `Stop` does.
pub fn actuate(spec: &RobotSpec, q: &Joints, qd: &Joints, motion: &Motion) -> (Joints, Joints) {
    let dt = spec.period;
    let mut q_next = *q;
    let mut qd_next = *qd;
    for i in 0..DOF {
        let l = spec.limits[i];
        let a = spec.acceleration[i];
        let v = match motion {
            Motion::Servo { q: target } => {
                let target = target[i].clamp(l.lower, l.upper);
                servo_speed(target - q[i], qd[i], l.velocity, a, dt)
            }
            Motion::Speed { qd: wanted } => {
                let wanted = wanted[i].clamp(-l.velocity, l.velocity);
                wanted.clamp(qd[i] - a * dt, qd[i] + a * dt)
            }
            Motion::Stop | Motion::Force(_) => 0.0_f64.clamp(qd[i] - a * dt, qd[i] + a * dt),
        };
        let next = q[i] + v * dt;
        if next < l.lower || next > l.upper {
            q_next[i] = next.clamp(l.lower, l.upper);
            qd_next[i] = 0.0;
        } else {
            q_next[i] = next;
            qd_next[i] = v;
        }
    }
    (q_next, qd_next)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_speed_brakes_before_the_target() {
        let (v_max, a_max, dt) = (2.0, 2.0, 0.002);
        let mut q = 0.0;
        let mut v = 0.0;
        for _ in 0..5000 {
            v = servo_speed(1.0 - q, v, v_max, a_max, dt);
            q += v * dt;
            assert!(q <= 1.0 + 1e-12, "overshoot: {q}");
            assert!(v.abs() <= v_max + 1e-12);
        }
        assert!((q - 1.0).abs() < 1e-9 && v.abs() < 1e-6);
    }
}
