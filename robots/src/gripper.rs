//! End effectors: the simulated vacuum block of thesis ch. 1-2 and the Schmalz PXT gripper of
//! ch. 3-4, with the cup positions and cup facts the suction model needs.

use nalgebra::{Isometry3, Vector3};

use world::{CupId, GripperId};

/// Facts of one suction cup type (thesis §3.3.2; force and area estimates from
/// design/physics-model.md §1.1, to be replaced by catalogue values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CupSpec {
    /// Id.
    pub id: CupId,
    /// Outer diameter (m).
    pub diameter: f64,
    /// Lip hardness (Shore A).
    pub shore_a: f64,
    /// Bellows cup (soft axially, follows tilted faces) rather than flat.
    pub bellows: bool,
    /// Effective area factor: A_eff = factor * pi d^2 / 4.
    pub area_factor: f64,
}

impl CupSpec {
    /// The cup `id`.
    pub fn of(id: CupId) -> CupSpec {
        match id {
            CupId::Spb1_50 => CupSpec {
                id,
                diameter: 0.050,
                shore_a: 65.0,
                bellows: true,
                area_factor: 0.70,
            },
            CupId::Sfb1_40 => CupSpec {
                id,
                diameter: 0.040,
                shore_a: 55.0,
                bellows: false,
                area_factor: 0.85,
            },
            CupId::Pspf33 => CupSpec {
                id,
                diameter: 0.033,
                shore_a: 30.0,
                bellows: false,
                area_factor: 0.85,
            },
        }
    }

    /// Effective suction area (m^2).
    pub fn effective_area(&self) -> f64 {
        self.area_factor * std::f64::consts::PI * self.diameter * self.diameter / 4.0
    }

    /// Holding force at a vacuum of `delta_p` Pa below ambient (N).
    pub fn holding_force(&self, delta_p: f64) -> f64 {
        delta_p * self.effective_area()
    }
}

/// A cup mounted on the gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountedCup {
    /// Cup type.
    pub spec: CupSpec,
    /// `flange_from_cup`: centre of the cup's lip, z out of the cup (towards the part).
    pub flange_from_cup: Isometry3<f64>,
}

/// A solid part of the gripper body, for collision checking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperPart {
    /// `flange_from_part`: the part's centre.
    pub flange_from_part: Isometry3<f64>,
    /// Full size (m).
    pub size: Vector3<f64>,
}

/// An end effector.
#[derive(Debug, Clone, PartialEq)]
pub struct EndEffector {
    /// Id.
    pub id: GripperId,
    /// Mass (kg).
    pub mass: f64,
    /// Body parts (boxes) for collision checking.
    pub parts: Vec<GripperPart>,
    /// Cups.
    pub cups: Vec<MountedCup>,
    /// `flange_from_tcp`: the grasp point, centre of the cup plane, z out of the gripper. A
    /// grasped face's outward normal points along -z of this frame.
    pub flange_from_tcp: Isometry3<f64>,
}

/// Vacuum block size (m): 0.1 x 0.1 x 0.11 (thesis §1.2.1).
pub const VACUUM_BLOCK_SIZE: [f64; 3] = [0.1, 0.1, 0.11];
/// PXT: flange-to-cup-lip distance (m), as assumed in the grasp-joint fit (physics-model.md §1.4).
pub const PXT_CUP_PLANE: f64 = 0.10;
/// PXT cup positions in the cup plane (m): on the two outer cross profiles, 140 x 90 mm apart,
/// so all four Ø 50 mm cups stay on a 0.315 x 0.23 m face with the thesis' manual grasp offsets
/// (E-MAN/H-MAN: 28-32 mm and 6-8 deg on average). The thesis gives no drawing; a
/// reconstruction.
pub const PXT_CUP_XY: [[f64; 2]; 4] = [
    [0.07, 0.045],
    [0.07, -0.045],
    [-0.07, 0.045],
    [-0.07, -0.045],
];

/// The true grasp offset of every box of `scene` (scene order): the scenario's `[grasp_offset]`,
/// drawn from its seed with every cup kept on the top face (`EndEffector::cups_on_top_face`).
/// The twin realises these; a controller that has only the scenario computes the same ones.
pub fn grasp_offsets(
    scenario: &world::Scenario,
    scene: &world::Scene,
    gripper: &EndEffector,
) -> Vec<(f64, f64, f64)> {
    let sizes: Vec<Vector3<f64>> = scene.boxes.iter().map(|b| b.size).collect();
    world::GraspOffsetConfig::offsets(
        scenario.grasp_offset.as_ref(),
        scenario.seed,
        &sizes,
        |size, d| gripper.cups_on_top_face(size, d),
    )
}

/// Where a camera with the given detection error sees a box whose true pose is `world_from_box`:
/// a top grasp at the seen pose holds the box displaced by exactly `grasp_offset` (x, y m, theta
/// rad, TCP frame). The detection error is what turns into a grasp offset (thesis ch. 4).
pub fn detected_box_pose(
    world_from_box: &Isometry3<f64>,
    box_size: &Vector3<f64>,
    grasp_offset: (f64, f64, f64),
) -> Isometry3<f64> {
    let a = top_grasp_tcp_from_box(box_size);
    let (x, y, theta) = grasp_offset;
    let d = Isometry3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, theta));
    world_from_box * a.inverse() * d.inverse() * a
}

#[cfg(test)]
mod offset_tests {
    use super::*;
    use world::{CupId, GripperId};

    #[test]
    fn the_kept_manual_offsets_on_the_pxt_have_table_4_1s_means() {
        let pxt = EndEffector::new(GripperId::SchmalzPxt, Some(CupId::Spb1_50));
        let sizes = vec![Vector3::new(0.315, 0.23, 0.2); 8000];
        for mode in [world::GraspOffsetMode::EMan, world::GraspOffsetMode::HMan] {
            let config = world::GraspOffsetConfig::Mode { mode };
            let kept = world::GraspOffsetConfig::offsets(Some(&config), 11, &sizes, |s, d| {
                pxt.cups_on_top_face(s, d)
            });
            assert!(kept.iter().all(|&d| pxt.cups_on_top_face(&sizes[0], d)));
            let n = kept.len() as f64;
            let t = kept.iter().map(|d| d.0.hypot(d.1)).sum::<f64>() / n;
            let r = kept.iter().map(|d| d.2.abs()).sum::<f64>() / n;
            eprintln!(
                "{mode}: {:.2} mm, {:.2} deg, widened {:?}",
                t * 1e3,
                r.to_degrees(),
                mode.widening_for(|d| pxt.cups_on_top_face(&sizes[0], d))
            );
            assert!(
                (t / mode.mean_translation() - 1.0).abs() < 0.03,
                "{mode}: {t}"
            );
            assert!((r / mode.mean_rotation() - 1.0).abs() < 0.03, "{mode}: {r}");
        }
    }

    #[test]
    fn cups_leave_the_face_beyond_the_margins() {
        let pxt = EndEffector::new(GripperId::SchmalzPxt, Some(CupId::Spb1_50));
        let size = Vector3::new(0.315, 0.23, 0.2);
        assert!(pxt.cups_on_top_face(&size, (0.0, 0.0, 0.0)));
        assert!(pxt.cups_on_top_face(&size, (0.03, 0.02, 0.1)));
        // Along the long side the cups have 62.5 mm of margin, across it 45 mm.
        assert!(pxt.cups_on_top_face(&size, (0.06, 0.0, 0.0)));
        assert!(!pxt.cups_on_top_face(&size, (0.065, 0.0, 0.0)));
        assert!(pxt.cups_on_top_face(&size, (0.0, -0.044, 0.0)));
        assert!(!pxt.cups_on_top_face(&size, (0.0, -0.046, 0.0)));
    }
}

/// `tcp_from_box` of a box grasped on its top face, centred and aligned: the TCP at the centre
/// of the top face, TCP z into the box (down), TCP x along the box's x.
pub fn top_grasp_tcp_from_box(box_size: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, box_size.z / 2.0),
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

impl EndEffector {
    /// Whether a top grasp of a box of `box_size` displaced by `grasp_offset` (x, y m, theta
    /// rad, TCP frame) puts every cup's whole lip on the top face, so all of them can seal.
    pub fn cups_on_top_face(&self, box_size: &Vector3<f64>, grasp_offset: (f64, f64, f64)) -> bool {
        let (x, y, theta) = grasp_offset;
        let d = Isometry3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, theta));
        let box_from_tcp = (d * top_grasp_tcp_from_box(box_size)).inverse();
        self.cups.iter().all(|c| {
            // A point, not a vector: the translations count.
            let lip = nalgebra::Point3::from(c.flange_from_cup.translation.vector);
            let p = box_from_tcp * self.flange_from_tcp.inverse() * lip;
            let r = c.spec.diameter / 2.0;
            p.x.abs() <= box_size.x / 2.0 - r && p.y.abs() <= box_size.y / 2.0 - r
        })
    }

    /// The gripper `id` with cups `cup` (the PXT; the vacuum block has its own pad).
    pub fn new(id: GripperId, cup: Option<CupId>) -> EndEffector {
        match id {
            GripperId::VacuumBlock => {
                let [sx, sy, sz] = VACUUM_BLOCK_SIZE;
                // Without a named cup, one lumped flat pad stands in for the block's pad array:
                // physics-model.md treats the VGC10-like block as one cup of ~150-250 N; a flat
                // Ø 80 mm pad at 0.6 bar gives 256 N. A named cup makes it a one-cup gripper.
                let pad = match cup {
                    Some(id) => CupSpec::of(id),
                    None => CupSpec {
                        id: CupId::Sfb1_40,
                        diameter: 0.08,
                        shore_a: 55.0,
                        bellows: false,
                        area_factor: 0.85,
                    },
                };
                EndEffector {
                    id,
                    mass: 0.814,
                    parts: vec![GripperPart {
                        flange_from_part: Isometry3::translation(0.0, 0.0, sz / 2.0),
                        size: Vector3::new(sx, sy, sz),
                    }],
                    cups: vec![MountedCup {
                        spec: pad,
                        flange_from_cup: Isometry3::translation(0.0, 0.0, sz),
                    }],
                    flange_from_tcp: Isometry3::translation(0.0, 0.0, sz),
                }
            }
            GripperId::SchmalzPxt => {
                let spec = CupSpec::of(cup.unwrap_or(CupId::Spb1_50));
                let profile = 0.03; // 30 mm aluminium profile section
                let plate = 0.012;
                let parts = vec![
                    // Flange adapter plate.
                    GripperPart {
                        flange_from_part: Isometry3::translation(0.0, 0.0, plate / 2.0),
                        size: Vector3::new(0.09, 0.09, plate),
                    },
                    // Main profile, 30 cm along x.
                    GripperPart {
                        flange_from_part: Isometry3::translation(0.0, 0.0, plate + profile / 2.0),
                        size: Vector3::new(0.30, profile, profile),
                    },
                    // Three 20 cm cross profiles along y (the middle one carries the camera).
                    GripperPart {
                        flange_from_part: Isometry3::translation(0.10, 0.0, plate + profile / 2.0),
                        size: Vector3::new(profile, 0.20, profile),
                    },
                    GripperPart {
                        flange_from_part: Isometry3::translation(0.0, 0.0, plate + profile / 2.0),
                        size: Vector3::new(profile, 0.20, profile),
                    },
                    GripperPart {
                        flange_from_part: Isometry3::translation(-0.10, 0.0, plate + profile / 2.0),
                        size: Vector3::new(profile, 0.20, profile),
                    },
                ];
                let cups = PXT_CUP_XY
                    .iter()
                    .map(|&[x, y]| MountedCup {
                        spec,
                        flange_from_cup: Isometry3::translation(x, y, PXT_CUP_PLANE),
                    })
                    .collect();
                EndEffector {
                    id,
                    // Plate, profiles and four cups with holders; the GCPi (3.22 kg) sits on
                    // the cart and only its hose reaches the gripper.
                    mass: 1.1,
                    parts,
                    cups,
                    flange_from_tcp: Isometry3::translation(0.0, 0.0, PXT_CUP_PLANE),
                }
            }
        }
    }

    /// Total effective suction area (m^2).
    pub fn effective_area(&self) -> f64 {
        self.cups.iter().map(|c| c.spec.effective_area()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cup_forces_match_the_physics_model_table() {
        // physics-model.md §1.1: F_v at 0.6 bar ≈ 82 / 64 / 44 N.
        for (id, expected) in [
            (CupId::Spb1_50, 82.0),
            (CupId::Sfb1_40, 64.0),
            (CupId::Pspf33, 44.0),
        ] {
            let f = CupSpec::of(id).holding_force(0.6e5);
            assert!((f - expected).abs() < 1.0, "{id}: {f}");
        }
    }

    #[test]
    fn pxt_cups_fit_the_chapter4_box_top_face() {
        let g = EndEffector::new(GripperId::SchmalzPxt, None);
        assert_eq!(g.cups.len(), 4);
        for c in &g.cups {
            let p = c.flange_from_cup.translation.vector;
            let r = c.spec.diameter / 2.0;
            assert!(p.x.abs() + r + 0.025 <= 0.315 / 2.0 && p.y.abs() + r + 0.025 <= 0.23 / 2.0);
            assert!((p.z - PXT_CUP_PLANE).abs() < 1e-12);
        }
        let block = EndEffector::new(GripperId::VacuumBlock, None);
        assert!((block.flange_from_tcp.translation.z - 0.11).abs() < 1e-12);
    }
}
