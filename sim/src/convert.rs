//! Conversions between palletwin's `f64` nalgebra types and Rapier's `f32` glam types. Rapier's
//! math types stay inside this crate (design/architecture.md: the sim boundary).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

/// nalgebra isometry to a Rapier pose.
pub(crate) fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// Rapier pose to a nalgebra isometry.
pub(crate) fn to_iso(pose: &Pose) -> Isometry3<f64> {
    let t = pose.translation;
    let r = pose.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

/// nalgebra vector to a Rapier vector.
pub(crate) fn to_vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Rapier vector to a nalgebra vector.
pub(crate) fn to_vector3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_a_quarter_turn() {
        let iso = Isometry3::new(
            Vector3::new(0.1, -0.2, 1.3),
            Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        let pose = to_pose(&iso);
        // A quarter turn about z maps x to y in both libraries.
        let x = pose.rotation * Vector::X;
        assert!((x - Vector::Y).length() < 1e-6);
        let back = to_iso(&pose);
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
    }
}
