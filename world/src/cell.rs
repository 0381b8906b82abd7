//! The cells of the thesis: the storage-rack cell with a mobile base (ch. 1), the wheeled cart
//! cell (ch. 3-4) and the table cell of the TAMP tasks (ch. 2); plus the fixtures (peg, deposit
//! fixture).
//!
//! Rack cell frame (`world`): origin on the floor at the centre of the rack's front opening, +x
//! into the rack, +y to the left seen from the aisle, z up. Cart cell frame: origin on the floor
//! under the cart's centre, +x along the cart's long side towards mount B, z up.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::PoseConfig;
use crate::ids::RobotModelId;

/// Which cell the scenario builds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum CellConfig {
    /// A pallet in a storage rack, a mobile base in the aisle (thesis ch. 1).
    Rack(RackCellConfig),
    /// The wheeled cart with the robot on top, pallets beside it (thesis ch. 3-4).
    Cart(CartCellConfig),
    /// A fixed robot among static solids (tables, a pedestal, walls) and loose boxes: the
    /// TAMP tasks of thesis ch. 2, built from a TAMP file (`TampProblem::scenario`).
    Table(TableCellConfig),
}

impl CellConfig {
    /// Short name for summaries.
    pub fn kind(&self) -> &'static str {
        match self {
            CellConfig::Rack(_) => "rack",
            CellConfig::Cart(_) => "cart",
            CellConfig::Table(_) => "table",
        }
    }
}

/// Rack sizes of thesis §1.2.3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RackSize {
    /// Low pallet: 2 layers.
    Low,
    /// Medium pallet: 4 layers.
    Medium,
    /// High pallet: 6 layers.
    High,
}

impl RackSize {
    /// Every size, low first.
    pub const ALL: [RackSize; 3] = [RackSize::Low, RackSize::Medium, RackSize::High];

    /// Box layers on the pallet.
    pub fn layers(self) -> u32 {
        match self {
            RackSize::Low => 2,
            RackSize::Medium => 4,
            RackSize::High => 6,
        }
    }

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            RackSize::Low => "low",
            RackSize::Medium => "medium",
            RackSize::High => "high",
        }
    }
}

/// How the cobot sits on the mobile base (thesis §1.2.2, Fig. 1.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MobileMount {
    /// Horizontal: on the top surface, on the long axis, base 5 cm from the front edge.
    #[serde(rename = "HC")]
    Hc,
    /// Vertical: on the front face of a centred 0.55 m extension, delta_lon = 0.6 m.
    #[serde(rename = "VC")]
    Vc,
    /// Vertical, right: on the right face of an extension shifted right, delta_lat = 0.4 m,
    /// delta_lon = 0.5 m.
    #[serde(rename = "VRC")]
    Vrc,
}

impl MobileMount {
    /// Name as in the thesis.
    pub fn as_str(self) -> &'static str {
        match self {
            MobileMount::Hc => "HC",
            MobileMount::Vc => "VC",
            MobileMount::Vrc => "VRC",
        }
    }
}

/// Lateral placement policy of the mobile base (thesis §1.3.1, Fig. 1.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BasePolicy {
    /// Base fixed and centred on the pallet.
    CpFixed,
    /// Base re-placed at each pick so the initial end effector is centred on the target box.
    CpCentered,
    /// VRC only: base fixed 0.6 m to the left of the pallet centre.
    CpShifted,
}

impl BasePolicy {
    /// Name as in the thesis.
    pub fn as_str(self) -> &'static str {
        match self {
            BasePolicy::CpFixed => "cp-fixed",
            BasePolicy::CpCentered => "cp-centered",
            BasePolicy::CpShifted => "cp-shifted",
        }
    }

    /// The lateral offset y the base starts from (m).
    pub fn initial_y(self) -> f64 {
        match self {
            BasePolicy::CpFixed | BasePolicy::CpCentered => 0.0,
            BasePolicy::CpShifted => CP_SHIFTED_Y,
        }
    }
}

/// CP-shifted lateral offset: 0.6 m to the left of the pallet centre.
pub const CP_SHIFTED_Y: f64 = 0.6;
/// Mobile base size: length (along its x, towards the pallet), width, height (m).
pub const MOBILE_BASE_SIZE: [f64; 3] = [1.2, 0.8, 0.3];
/// Height of the VC/VRC vertical extension above the base top (m).
pub const EXTENSION_HEIGHT: f64 = 0.55;
/// Footprint of the vertical extension: along the face the cobot is mounted on, and its
/// thickness (m). Not given by the thesis; chosen to carry the widest vertically mounted base.
pub const EXTENSION_FOOTPRINT: [f64; 2] = [0.2, 0.15];
/// Default deposit spot on the mobile base's top face (m, base frame: x towards the rack, y to
/// the left): the right side ("a deposit configuration on the right side of the mobile base",
/// thesis §1.3.2), just behind the middle. It is clear of the robot's footprint and of the
/// VC/VRC extensions (x >= 0.4) for every mount. A spot on the rear quarter (x = -0.3) was
/// tried first: a vertically mounted UR10 cannot reach it around its extension, so every VC
/// run failed at the deposit.
pub const DEFAULT_DEPOSIT_XY: [f64; 2] = [0.1, -0.25];
/// How far behind its placement the mobile base is parked when an episode starts (m): clear
/// of the rack with the arm at any home (the longest arm, the HC20DT, reaches 1.7 m).
pub const PARKING_BACKOFF: f64 = 2.0;
/// Range of the base top height h (m), thesis §1.2.2.
pub const H_RANGE: (f64, f64) = (0.0, 0.8);
/// Range accepted for the distance d to the pallet (m); the thesis grid is 0.1-1.1 m.
pub const D_RANGE: (f64, f64) = (0.0, 2.0);
/// Largest lateral offset |y| accepted (m).
pub const Y_LIMIT: f64 = 2.0;

fn default_side_clearance() -> f64 {
    0.12
}
fn default_top_clearance() -> f64 {
    0.1
}
fn default_rack_structure() -> f64 {
    0.05
}

/// The chapter 1 cell: a rack holding a loaded pallet and a mobile base in front of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RackCellConfig {
    /// Rack (and pallet load) size.
    pub pallet: RackSize,
    /// Cobot mount on the mobile base.
    pub mount: MobileMount,
    /// Lateral placement policy.
    pub policy: BasePolicy,
    /// Height of the mobile base's top surface above the floor (m), in [0, 0.8].
    pub h: f64,
    /// Distance from the mobile base's front edge to the pallet's front face (m).
    pub d: f64,
    /// Lateral offset of the mobile base centre from the pallet centre (m, + = left).
    /// Default: 0, or 0.6 for CP-shifted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    /// Free space on each side of the pallet, delta (m).
    #[serde(default = "default_side_clearance")]
    pub side_clearance: f64,
    /// Free space between the top of the load and the shelf above, gamma (m).
    #[serde(default = "default_top_clearance")]
    pub top_clearance: f64,
    /// Thickness of the rack's side panels, back wall and shelf (m).
    #[serde(default = "default_rack_structure")]
    pub structure_thickness: f64,
    /// Where an unloaded box is put down, `mobile_base_from_box` (box centre; the base frame is
    /// the centre of its top face). Default: [`DEFAULT_DEPOSIT_XY`], on the right side of the
    /// top surface.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deposit: Option<PoseConfig>,
}

impl RackCellConfig {
    /// The lateral offset in force (the explicit one, else the policy's).
    pub fn y(&self) -> f64 {
        self.y.unwrap_or(self.policy.initial_y())
    }

    /// The deposit pose in force, `mobile_base_from_box` for a box of height `box_height`.
    pub fn deposit(&self, box_height: f64) -> PoseConfig {
        self.deposit.unwrap_or_else(|| {
            let [x, y] = DEFAULT_DEPOSIT_XY;
            PoseConfig::at([x, y, box_height / 2.0])
        })
    }

    /// `world_from_mobile_base`: centre of the base's top face, x towards the rack.
    pub fn world_from_mobile_base(&self) -> Isometry3<f64> {
        Isometry3::translation(-(self.d + MOBILE_BASE_SIZE[0] / 2.0), self.y(), self.h)
    }

    /// `world_from_mobile_base` where the base waits before it drives to its placement:
    /// [`PARKING_BACKOFF`] straight back from it (the twin starts there).
    pub fn world_from_parking(&self) -> Isometry3<f64> {
        Isometry3::translation(-PARKING_BACKOFF, 0.0, 0.0) * self.world_from_mobile_base()
    }

    /// `mobile_base_from_robot`: the robot's `base_link` on its mount.
    pub fn mobile_base_from_robot(&self, robot: RobotModelId) -> Isometry3<f64> {
        let half_len = MOBILE_BASE_SIZE[0] / 2.0;
        let lift = EXTENSION_HEIGHT - robot.base_width() / 2.0;
        match self.mount {
            MobileMount::Hc => {
                Isometry3::translation(half_len - 0.05 - robot.base_length() / 2.0, 0.0, 0.0)
            }
            // Robot z along the base's +x (towards the rack), robot x up.
            MobileMount::Vc => isometry_from_axes(
                Vector3::new(half_len, 0.0, lift),
                Vector3::z(),
                Vector3::x(),
            ),
            // Robot z along the base's -y (to the right), robot x up.
            MobileMount::Vrc => {
                isometry_from_axes(Vector3::new(0.5, -0.4, lift), Vector3::z(), -Vector3::y())
            }
        }
    }

    /// The vertical extension as (centre in the base frame, size), if the mount has one.
    pub fn extension(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let [along, thick] = EXTENSION_FOOTPRINT;
        let h = EXTENSION_HEIGHT;
        match self.mount {
            MobileMount::Hc => None,
            MobileMount::Vc => Some((
                Vector3::new(MOBILE_BASE_SIZE[0] / 2.0 - thick / 2.0, 0.0, h / 2.0),
                Vector3::new(thick, along, h),
            )),
            MobileMount::Vrc => Some((
                Vector3::new(0.5, -0.4 + thick / 2.0, h / 2.0),
                Vector3::new(along, thick, h),
            )),
        }
    }
}

/// Build a pose from an origin, the child's x axis and its z axis (both in the parent frame).
fn isometry_from_axes(origin: Vector3<f64>, x: Vector3<f64>, z: Vector3<f64>) -> Isometry3<f64> {
    let y = z.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// Mount points on the wheeled cart (thesis Fig. 3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CartMount {
    /// Centre of the top surface.
    A,
    /// 0.41 m from the centre towards a short edge (the prototype's mount).
    B,
}

/// Wheeled cart size: length, width, height (m), thesis §3.1.
pub const CART_SIZE: [f64; 3] = [1.05, 0.61, 1.05];
/// Offset of mount B from the cart centre along the long axis (m).
pub const CART_MOUNT_B_OFFSET: f64 = 0.41;

/// The chapter 2 cell: a robot on a fixed base among static solids, boxes standing loose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableCellConfig {
    /// `world_from_robot_base`.
    pub robot_base: PoseConfig,
    /// Static solids.
    #[serde(default)]
    pub obstacles: Vec<SolidConfig>,
    /// Loose boxes (no pallet under them).
    #[serde(default)]
    pub boxes: Vec<LooseBoxConfig>,
}

/// A static cuboid of a table cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidConfig {
    /// Unique name.
    pub name: String,
    /// `world_from_solid`: its centre.
    pub pose: PoseConfig,
    /// Full size (m).
    pub size: [f64; 3],
}

/// A box standing loose in a table cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LooseBoxConfig {
    /// Unique name.
    pub name: String,
    /// `world_from_box`: its centre.
    pub pose: PoseConfig,
    /// Full size (m).
    pub size: [f64; 3],
    /// Mass (kg).
    pub mass: f64,
}

/// The chapter 4 cell: the robot on the wheeled cart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartCellConfig {
    /// Where the robot stands on the cart.
    pub mount: CartMount,
    /// `world_from_cart` (origin on the floor under the cart centre).
    #[serde(default)]
    pub pose: PoseConfig,
    /// Rotation of the robot's base about the mount's vertical axis (rad).
    #[serde(default)]
    pub robot_yaw: f64,
}

impl CartCellConfig {
    /// `cart_from_robot`: the robot's `base_link` on the cart's top surface.
    pub fn cart_from_robot(&self) -> Isometry3<f64> {
        let x = match self.mount {
            CartMount::A => 0.0,
            CartMount::B => CART_MOUNT_B_OFFSET,
        };
        PoseConfig::at_yaw([x, 0.0, CART_SIZE[2]], self.robot_yaw).isometry()
    }
}

fn default_peg_radius() -> f64 {
    0.015
}
fn default_peg_height() -> f64 {
    0.25
}

/// A steel peg: a vertical cylinder the held box is pushed against (thesis §4.2, F).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PegConfig {
    /// Unique name.
    pub name: String,
    /// Radius (m).
    #[serde(default = "default_peg_radius")]
    pub radius: f64,
    /// Height (m).
    #[serde(default = "default_peg_height")]
    pub height: f64,
    /// `world_from_peg`: centre of the peg's bottom face.
    pub pose: PoseConfig,
}

fn default_wall_height() -> f64 {
    0.03
}
fn default_wall_thickness() -> f64 {
    0.01
}

/// The deposit fixture D: a rectangular frame of known pose a box is placed into to measure the
/// real displacement (thesis §4.3, Fig. 4.7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepositFixtureConfig {
    /// Unique name.
    pub name: String,
    /// Inner size of the frame along its x and y (m).
    pub inner_size: [f64; 2],
    /// Height of the walls (m).
    #[serde(default = "default_wall_height")]
    pub wall_height: f64,
    /// Thickness of the walls (m).
    #[serde(default = "default_wall_thickness")]
    pub wall_thickness: f64,
    /// `world_from_fixture`: centre of the frame's bottom.
    pub pose: PoseConfig,
}

impl DepositFixtureConfig {
    /// The four walls as (centre in the fixture frame, size).
    pub fn walls(&self) -> [(Vector3<f64>, Vector3<f64>); 4] {
        let [ix, iy] = self.inner_size;
        let t = self.wall_thickness;
        let h = self.wall_height;
        let ox = ix + 2.0 * t;
        [
            (
                Vector3::new(0.0, (iy + t) / 2.0, h / 2.0),
                Vector3::new(ox, t, h),
            ),
            (
                Vector3::new(0.0, -(iy + t) / 2.0, h / 2.0),
                Vector3::new(ox, t, h),
            ),
            (
                Vector3::new((ix + t) / 2.0, 0.0, h / 2.0),
                Vector3::new(t, iy, h),
            ),
            (
                Vector3::new(-(ix + t) / 2.0, 0.0, h / 2.0),
                Vector3::new(t, iy, h),
            ),
        ]
    }
}

/// Parse a name as written in files and on the command line (`as_str`), or fail naming the
/// accepted ones.
fn parse_named<T: Copy>(
    s: &str,
    all: &[T],
    name: fn(T) -> &'static str,
    what: &str,
) -> Result<T, String> {
    all.iter()
        .copied()
        .find(|v| name(*v).eq_ignore_ascii_case(s.trim()))
        .ok_or_else(|| {
            let names: Vec<&str> = all.iter().map(|v| name(*v)).collect();
            format!("unknown {what} `{s}`: expected one of {}", names.join(", "))
        })
}

impl MobileMount {
    /// Every mount.
    pub const ALL: [MobileMount; 3] = [MobileMount::Hc, MobileMount::Vc, MobileMount::Vrc];
}

impl BasePolicy {
    /// Every policy.
    pub const ALL: [BasePolicy; 3] = [
        BasePolicy::CpFixed,
        BasePolicy::CpCentered,
        BasePolicy::CpShifted,
    ];
}

impl std::str::FromStr for MobileMount {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        parse_named(s, &MobileMount::ALL, MobileMount::as_str, "mount")
    }
}

impl std::str::FromStr for BasePolicy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        parse_named(s, &BasePolicy::ALL, BasePolicy::as_str, "placement policy")
    }
}

impl std::str::FromStr for RackSize {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        parse_named(s, &RackSize::ALL, RackSize::as_str, "pallet size")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_unknown_ones_list_the_choices() {
        for m in MobileMount::ALL {
            assert_eq!(m.as_str().parse::<MobileMount>(), Ok(m));
        }
        for p in BasePolicy::ALL {
            assert_eq!(p.as_str().parse::<BasePolicy>(), Ok(p));
        }
        for r in RackSize::ALL {
            assert_eq!(r.as_str().parse::<RackSize>(), Ok(r));
        }
        assert_eq!("hc".parse::<MobileMount>(), Ok(MobileMount::Hc));
        let e = "side".parse::<MobileMount>().unwrap_err();
        assert!(e.contains("`side`") && e.contains("HC, VC, VRC"), "{e}");
    }

    fn rack(mount: MobileMount) -> RackCellConfig {
        RackCellConfig {
            pallet: RackSize::Medium,
            mount,
            policy: BasePolicy::CpFixed,
            h: 0.5,
            d: 0.3,
            y: None,
            side_clearance: 0.12,
            top_clearance: 0.1,
            structure_thickness: 0.05,
            deposit: None,
        }
    }

    #[test]
    fn vertical_mounts_put_the_base_at_h_plus_055_minus_half_width() {
        for mount in [MobileMount::Vc, MobileMount::Vrc] {
            let cell = rack(mount);
            let world_from_robot =
                cell.world_from_mobile_base() * cell.mobile_base_from_robot(RobotModelId::Ur10);
            let z = world_from_robot.translation.z;
            assert!((z - (0.5 + 0.55 - 0.095)).abs() < 1e-12, "{mount:?}: {z}");
        }
        // VC: robot z towards the rack (+x); VRC: robot z to the right (-y).
        let vc = rack(MobileMount::Vc).mobile_base_from_robot(RobotModelId::Ur10);
        assert!((vc.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        let vrc = rack(MobileMount::Vrc).mobile_base_from_robot(RobotModelId::Ur10);
        assert!((vrc.rotation * Vector3::z() + Vector3::y()).norm() < 1e-12);
        assert!((vrc.translation.vector - Vector3::new(0.5, -0.4, 0.455)).norm() < 1e-12);
    }

    #[test]
    fn horizontal_mount_is_5cm_behind_the_front_edge() {
        let cell = rack(MobileMount::Hc);
        let p = cell
            .mobile_base_from_robot(RobotModelId::Ur10e)
            .translation
            .vector;
        assert!((p.x + 0.095 - (0.6 - 0.05)).abs() < 1e-12);
        let world = cell.world_from_mobile_base().translation.vector;
        // Front edge 0.3 m in front of the pallet face at x = 0.
        assert!((world.x + 0.6 + 0.3).abs() < 1e-12);
    }
}
