//! The cell's depth camera as a scenario names it: which camera and where it is mounted.

use serde::{Deserialize, Serialize};

use crate::geometry::PoseConfig;

/// A depth camera model whose figures the twin knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CameraModel {
    /// Intel RealSense D435.
    #[serde(rename = "d435")]
    D435,
    /// Luxonis OAK-D Pro.
    #[serde(rename = "oak-d-pro")]
    OakDPro,
}

/// Where the camera is fixed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraMountKind {
    /// On the gripper plate (eye in hand): `pose` is `flange_from_camera`.
    #[default]
    Flange,
    /// In the cell: `pose` is `world_from_camera`.
    Fixed,
}

/// A `[camera]` table: the depth camera of the cell. Poses are of the optical frame (z forward,
/// x right, y down, as librealsense gives it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Which camera.
    pub model: CameraModel,
    /// Where it is mounted.
    #[serde(default)]
    pub mount: CameraMountKind,
    /// Its optical frame's pose in the mount's frame; on the flange, by default the thesis'
    /// prototype's ([`CameraConfig::EYE_IN_HAND_POSE`]). A fixed camera must give it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseConfig>,
}

impl CameraConfig {
    /// `flange_from_camera` of the eye-in-hand camera of the thesis' prototype (Fig. 3.12): on
    /// the gripper plate beside the cups, 9 cm off the tool axis and 4 cm along it, looking
    /// along the tool (optical z = flange z). Offsets estimated from the figure.
    pub const EYE_IN_HAND_POSE: PoseConfig = PoseConfig {
        xyz: [0.0, -0.09, 0.04],
        rpy: [0.0, 0.0, 0.0],
    };

    /// The cart cell's camera: a D435 on the gripper where the prototype carries it.
    pub fn eye_in_hand_d435() -> CameraConfig {
        CameraConfig {
            model: CameraModel::D435,
            mount: CameraMountKind::Flange,
            pose: Some(Self::EYE_IN_HAND_POSE),
        }
    }

    /// With every default filled in (a flange mount without a pose gets the prototype's).
    pub fn resolved(self) -> CameraConfig {
        let pose = match (self.mount, self.pose) {
            (CameraMountKind::Flange, None) => Some(Self::EYE_IN_HAND_POSE),
            (_, p) => p,
        };
        CameraConfig { pose, ..self }
    }
}
