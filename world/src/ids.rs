//! Names of the things a scenario can pick from a catalogue: robot models, grippers, cups.
//!
//! The catalogues themselves (URDFs, cup stiffness, kinematics) live in the `robots` crate; `world`
//! only knows the names and the few mounting facts the cell layout needs.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The six cobot models palletwin describes. The serde/CLI name is the id in `robots/urdf/<id>.urdf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotModelId {
    /// Universal Robots UR10 (CB3).
    Ur10,
    /// Universal Robots UR10e (e-Series), the prototype's robot.
    Ur10e,
    /// FANUC CRX-10iA.
    Crx10ia,
    /// FANUC CRX-10iA/L (long upper arm).
    #[serde(rename = "crx10ia_l")]
    Crx10iaL,
    /// Doosan Robotics H2515.
    H2515,
    /// Yaskawa Motoman HC20DT.
    Hc20dt,
}

impl RobotModelId {
    /// Every model, in catalogue order.
    pub const ALL: [RobotModelId; 6] = [
        RobotModelId::Ur10,
        RobotModelId::Ur10e,
        RobotModelId::Crx10ia,
        RobotModelId::Crx10iaL,
        RobotModelId::H2515,
        RobotModelId::Hc20dt,
    ];

    /// The id used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            RobotModelId::Ur10 => "ur10",
            RobotModelId::Ur10e => "ur10e",
            RobotModelId::Crx10ia => "crx10ia",
            RobotModelId::Crx10iaL => "crx10ia_l",
            RobotModelId::H2515 => "h2515",
            RobotModelId::Hc20dt => "hc20dt",
        }
    }

    /// Width of the robot's base footprint across a vertical mounting face (m).
    ///
    /// Thesis §1.2.2: on the VC/VRC extensions the cobot base height is h + 0.55 m minus half of
    /// this width. Values from the vendor collision meshes (kinematics.md summary); the UR10 uses
    /// the datasheet Ø 0.19 m flange plate rather than the Ø 0.15 m ROS mesh, and the HC20DT its
    /// shorter side (0.316 m).
    pub fn base_width(self) -> f64 {
        match self {
            RobotModelId::Ur10 | RobotModelId::Ur10e => 0.19,
            RobotModelId::Crx10ia | RobotModelId::Crx10iaL => 0.19,
            RobotModelId::H2515 => 0.248,
            RobotModelId::Hc20dt => 0.316,
        }
    }

    /// Length of the base footprint along the robot's x axis (m), used to place an HC-mounted
    /// base 5 cm from the front edge of the mobile base.
    pub fn base_length(self) -> f64 {
        match self {
            RobotModelId::Hc20dt => 0.368,
            other => other.base_width(),
        }
    }

    /// A compact start pose, arm folded above its base (rad). A cell choice, not a vendor fact;
    /// the `robots` crate tests that each lies within its model's limits.
    pub fn default_home(self) -> [f64; 6] {
        use std::f64::consts::FRAC_PI_2;
        match self {
            RobotModelId::Ur10 | RobotModelId::Ur10e => {
                [0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0]
            }
            RobotModelId::Crx10ia | RobotModelId::Crx10iaL | RobotModelId::Hc20dt => {
                [0.0, 0.0, 0.0, 0.0, -FRAC_PI_2, 0.0]
            }
            RobotModelId::H2515 => [0.0, 0.0, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0],
        }
    }

    /// Whether the vendor supports mounting the robot on a vertical face (thesis §1.2.2: the
    /// H2515 does not support it, the HC20DT runs into joint-range limits).
    pub fn supports_vertical_mount(self) -> bool {
        !matches!(self, RobotModelId::H2515 | RobotModelId::Hc20dt)
    }
}

impl fmt::Display for RobotModelId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RobotModelId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RobotModelId::ALL
            .into_iter()
            .find(|id| id.as_str() == s)
            .ok_or_else(|| {
                let known: Vec<&str> = RobotModelId::ALL.iter().map(|id| id.as_str()).collect();
                format!("unknown robot `{s}`; known robots: {}", known.join(", "))
            })
    }
}

/// End effectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GripperId {
    /// The simulated 0.1 x 0.1 x 0.11 m vacuum block of thesis ch. 1-2 (OnRobot VGC10-like).
    VacuumBlock,
    /// The Schmalz PXT modular gripper with the GCPi generator of thesis ch. 3-4.
    SchmalzPxt,
}

impl GripperId {
    /// The id used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            GripperId::VacuumBlock => "vacuum-block",
            GripperId::SchmalzPxt => "schmalz-pxt",
        }
    }
}

impl fmt::Display for GripperId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Suction cups of the Schmalz PXT gripper (thesis §3.3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CupId {
    /// SPB1-50: 1.5-fold bellows, Ø 50 mm, 65 Shore A, for stable cardboard boxes.
    #[serde(rename = "spb1-50")]
    Spb1_50,
    /// SFB1-40: flat, Ø 40 mm, 55 Shore A, for thin flexible cardboard.
    #[serde(rename = "sfb1-40")]
    Sfb1_40,
    /// PSPF-33: flat, very soft, Ø 33 mm, 30 Shore A, for unstable or liquid-filled packs.
    #[serde(rename = "pspf-33")]
    Pspf33,
}

impl CupId {
    /// The id used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            CupId::Spb1_50 => "spb1-50",
            CupId::Sfb1_40 => "sfb1-40",
            CupId::Pspf33 => "pspf-33",
        }
    }
}

impl fmt::Display for CupId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_ids_round_trip_through_strings_and_serde() {
        for id in RobotModelId::ALL {
            assert_eq!(id.as_str().parse::<RobotModelId>().unwrap(), id);
            let json = format!("\"{}\"", id.as_str());
            let back: RobotModelId = toml::Value::String(id.as_str().into())
                .try_into()
                .unwrap_or_else(|e| panic!("{json}: {e}"));
            assert_eq!(back, id);
        }
        assert!("ur5".parse::<RobotModelId>().unwrap_err().contains("ur10e"));
    }
}
