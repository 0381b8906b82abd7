//! Poses and the two primitive solids a cell is made of, with the overlap test validation needs.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A pose as written in scenario files: translation (m) and fixed-axis roll, pitch, yaw (rad),
/// composed like URDF: R = Rz(yaw) Ry(pitch) Rx(roll).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// Translation (m).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (rad).
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseConfig {
    /// A pure translation.
    pub fn at(xyz: [f64; 3]) -> Self {
        PoseConfig { xyz, rpy: [0.0; 3] }
    }

    /// A translation and a rotation about z.
    pub fn at_yaw(xyz: [f64; 3], yaw: f64) -> Self {
        PoseConfig {
            xyz,
            rpy: [0.0, 0.0, yaw],
        }
    }

    /// The pose of an isometry (its rotation as roll, pitch, yaw).
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        let (r, p, y) = iso.rotation.euler_angles();
        PoseConfig {
            xyz: [t.x, t.y, t.z],
            rpy: [r, p, y],
        }
    }

    /// The isometry `parent_from_child` this pose describes.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.xyz;
        let [r, p, yaw] = self.rpy;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(r, p, yaw),
        )
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.xyz
            .iter()
            .chain(self.rpy.iter())
            .all(|v| v.is_finite())
    }
}

/// A solid shape in its own frame (centred at the origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// A box with these half extents (m).
    Cuboid {
        /// Half extents along x, y, z (m).
        half_extents: Vector3<f64>,
    },
    /// A cylinder along the local z axis.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half of the height (m).
        half_height: f64,
    },
}

impl Shape {
    /// A cuboid from its full size (m).
    pub fn cuboid(size: Vector3<f64>) -> Self {
        Shape::Cuboid {
            half_extents: size / 2.0,
        }
    }

    /// Half extents of the shape's own bounding box (a cylinder is treated as its square prism,
    /// which is what the conservative overlap test below uses).
    pub fn half_extents(&self) -> Vector3<f64> {
        match *self {
            Shape::Cuboid { half_extents } => half_extents,
            Shape::Cylinder {
                radius,
                half_height,
            } => Vector3::new(radius, radius, half_height),
        }
    }
}

/// An oriented box in the world, the only solid the validator intersects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    /// `world_from_box`: the box centre and axes.
    pub world_from_box: Isometry3<f64>,
    /// Half extents (m).
    pub half_extents: Vector3<f64>,
}

impl OrientedBox {
    /// Penetration depth along the best separating axis (m): negative or zero when the boxes are
    /// apart or touching, positive when they interpenetrate. Separating-axis test over the 15
    /// candidate axes (Gottschalk et al. 1996).
    pub fn penetration(&self, other: &OrientedBox) -> f64 {
        let ra = self.world_from_box.rotation.to_rotation_matrix();
        let rb = other.world_from_box.rotation.to_rotation_matrix();
        let a_axes = [
            ra.matrix().column(0).into_owned(),
            ra.matrix().column(1).into_owned(),
            ra.matrix().column(2).into_owned(),
        ];
        let b_axes = [
            rb.matrix().column(0).into_owned(),
            rb.matrix().column(1).into_owned(),
            rb.matrix().column(2).into_owned(),
        ];
        let t = other.world_from_box.translation.vector - self.world_from_box.translation.vector;
        let mut min_overlap = f64::INFINITY;
        let mut test = |axis: Vector3<f64>| {
            let n = axis.norm();
            if n < 1e-9 {
                return; // parallel edges: the face axes already cover this direction
            }
            let axis = axis / n;
            let project = |axes: &[Vector3<f64>; 3], half: &Vector3<f64>| {
                (0..3)
                    .map(|i| half[i] * axes[i].dot(&axis).abs())
                    .sum::<f64>()
            };
            let overlap = project(&a_axes, &self.half_extents)
                + project(&b_axes, &other.half_extents)
                - t.dot(&axis).abs();
            min_overlap = min_overlap.min(overlap);
        };
        for a in &a_axes {
            test(*a);
        }
        for b in &b_axes {
            test(*b);
        }
        for a in &a_axes {
            for b in &b_axes {
                test(a.cross(b));
            }
        }
        min_overlap
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(x: f64, y: f64, yaw: f64) -> OrientedBox {
        OrientedBox {
            world_from_box: PoseConfig::at_yaw([x, y, 0.0], yaw).isometry(),
            half_extents: Vector3::new(0.5, 0.5, 0.5),
        }
    }

    #[test]
    fn separating_axis_depth_is_signed() {
        assert!((cube(0.0, 0.0, 0.0).penetration(&cube(0.9, 0.0, 0.0)) - 0.1).abs() < 1e-12);
        assert!(cube(0.0, 0.0, 0.0).penetration(&cube(1.0, 0.0, 0.0)).abs() < 1e-12);
        assert!(cube(0.0, 0.0, 0.0).penetration(&cube(1.2, 0.0, 0.0)) < -0.19);
        // A cube turned 45 degrees reaches 0.707 m: 1.1 m apart still overlaps by ~0.107 m.
        let d = cube(0.0, 0.0, 0.0).penetration(&cube(1.1, 0.0, std::f64::consts::FRAC_PI_4));
        assert!((d - (0.5 + 0.5_f64.hypot(0.5) - 1.1)).abs() < 1e-9, "{d}");
        // Diagonal placement that only the edge-edge axes separate.
        let a = OrientedBox {
            world_from_box: PoseConfig {
                xyz: [0.0; 3],
                rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_4],
            }
            .isometry(),
            half_extents: Vector3::new(1.0, 0.05, 0.05),
        };
        let b = OrientedBox {
            world_from_box: PoseConfig {
                xyz: [0.0, 0.0, 0.2],
                rpy: [0.0, 0.0, -std::f64::consts::FRAC_PI_4],
            }
            .isometry(),
            half_extents: Vector3::new(1.0, 0.05, 0.05),
        };
        assert!(a.penetration(&b) < 0.0);
    }

    #[test]
    fn pose_config_composes_like_urdf() {
        let p = PoseConfig {
            xyz: [1.0, 2.0, 3.0],
            rpy: [0.1, 0.2, 0.3],
        };
        let expected = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3)
            * nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), 0.2)
            * nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1);
        let got = p.isometry().rotation.to_rotation_matrix();
        assert!((got.matrix() - expected.matrix()).norm() < 1e-12);
    }
}
