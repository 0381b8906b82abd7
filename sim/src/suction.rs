//! The vacuum gripper model of design/physics-model.md §1: the GCPi vacuum generator with its
//! I/O, the compliant grasp joint's stiffness, and the per-cup detachment criterion. Everything
//! here is plain arithmetic, testable without Rapier; `twin` wires it to the physics.

use nalgebra::{Vector2, Vector3};

use robots::{CupSpec, EndEffector};
use world::{CupId, GripperId};

/// Vacuum generator and cup parameters. Values marked (estimate) in physics-model.md are
/// parameters so a catalogue value can replace them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VacuumParams {
    /// Largest vacuum the generator pulls on a tight seal (Pa below ambient), estimate.
    pub dp_max: f64,
    /// Leak of a sealed cup on cardboard (ratio of leak to generator conductance): 0.3 takes
    /// 0.75 bar down to 0.58 bar, the 0.4-0.6 bar expected on corrugated board.
    pub surface_leak: f64,
    /// Leak of fully open cups: all cups open settle near 0.05 bar.
    pub open_leak: f64,
    /// Time constant of building vacuum (s): cup and hose volume over the GCPi's flow.
    pub tau_build: f64,
    /// Time constant of losing vacuum with DO0 off and no blow-off (s).
    pub tau_release: f64,
    /// Time constant of the blow-off pulse (s).
    pub tau_blow: f64,
    /// Vacuum at which a sealed cup starts to hold (Pa).
    pub seal_level: f64,
    /// DI1 "part present" switch point H2 (Pa).
    pub part_present_on: f64,
    /// DI1 hysteresis h2 (Pa).
    pub part_present_hysteresis: f64,
    /// DI0 "error" when DI1 is not reached within this time of DO0 rising (s).
    pub error_timeout: f64,
    /// After DO1 rises the grasp is released no later than this (s).
    pub blow_off_release: f64,
    /// A cup detaches once its limits are exceeded for this long (s): one-step solver spikes
    /// must not drop boxes.
    pub detach_after: f64,
    /// Friction of the cup lip on cardboard.
    pub lip_friction: f64,
    /// Peel factor kappa: a bending moment M lifts the lip like a pull of M / (kappa r).
    pub peel_factor: f64,
    /// Rim rays per cup for the seal test.
    pub seal_rays: usize,
}

impl Default for VacuumParams {
    fn default() -> Self {
        VacuumParams {
            dp_max: 0.75e5,
            surface_leak: 0.3,
            open_leak: 13.7,
            tau_build: 0.05,
            tau_release: 0.15,
            tau_blow: 0.025,
            seal_level: 0.2e5,
            part_present_on: 0.45e5,
            part_present_hysteresis: 0.05e5,
            error_timeout: 1.0,
            blow_off_release: 0.05,
            detach_after: 0.01,
            lip_friction: 0.5,
            peel_factor: 0.7,
            seal_rays: 16,
        }
    }
}

/// How far a cup lip reaches towards a face and how much tilt it follows (physics-model.md
/// §1.3): a bellows stretches 8 mm and follows 15 deg, a flat cup 3 mm and 5 deg.
pub fn seal_reach(spec: &CupSpec) -> (f64, f64) {
    if spec.bellows {
        (0.008, 15f64.to_radians())
    } else {
        (0.003, 5f64.to_radians())
    }
}

/// Stiffness of the grasp joint between the gripper (TCP frame: z towards the part) and the
/// held box, with damping ratio and bending stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspStiffness {
    /// Linear stiffness along TCP x, y, z (N/m).
    pub linear: Vector3<f64>,
    /// Angular stiffness about TCP x, y (bending) and z (twist) (N m/rad).
    pub angular: Vector3<f64>,
    /// Hard stop of the bending angle (rad).
    pub bend_stop: f64,
    /// Damping ratio of every axis.
    pub damping_ratio: f64,
}

impl GraspStiffness {
    /// The stiffness of `gripper`'s grasp. The PXT uses one lumped joint (physics-model.md
    /// §1.4: the cups together with the box's flexing top panel) whose bending stiffness was
    /// fitted once on the thesis' empty-box tilt overshoot, f_x = 6.5 and f_y = 5.5 mm
    /// (`palletwin calibrate --fit-compliance`, 2026-12-25: inputs those two numbers, output the
    /// heavy box's f_x, f_y, BENCHMARKS.md), with the SPB1-50 bellows' 15 deg bending stop of
    /// the stiffness table held fixed; a one-cup gripper uses its cup's row of the table.
    pub fn for_gripper(gripper: &EndEffector) -> GraspStiffness {
        if gripper.id == GripperId::SchmalzPxt {
            return GraspStiffness {
                linear: Vector3::new(2e4, 2e4, 2e4),
                // Tilting about x is a push on the long (0.315 m) face (f_y): 4.7; about y
                // (f_x): 3.0.
                angular: Vector3::new(4.7, 3.0, 30.0),
                bend_stop: GraspStiffness::of_cup(CupId::Spb1_50).bend_stop,
                damping_ratio: 0.7,
            };
        }
        let cup = gripper
            .cups
            .first()
            .map(|c| c.spec.id)
            .unwrap_or(CupId::Sfb1_40);
        GraspStiffness::of_cup(cup)
    }

    /// One cup's row of the stiffness table (physics-model.md §1.4, estimates, ±2x).
    pub fn of_cup(cup: CupId) -> GraspStiffness {
        let (ax, lat, bend, twist, stop_deg) = match cup {
            CupId::Spb1_50 => (3e3, 2.5e3, 8.0, 8.0, 15.0),
            CupId::Sfb1_40 => (6e4, 1.5e4, 25.0, 30.0, 5.0),
            CupId::Pspf33 => (1.5e4, 4e3, 5.0, 6.0, 8.0),
        };
        GraspStiffness {
            linear: Vector3::new(lat, lat, ax),
            angular: Vector3::new(bend, bend, twist),
            bend_stop: f64::to_radians(stop_deg),
            damping_ratio: 0.7,
        }
    }
}

/// The load one cup carries, in its own frame (z = cup axis).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CupLoad {
    /// Pull-off force, tension positive (N).
    pub pull: f64,
    /// Shear force magnitude (N).
    pub shear: f64,
    /// Bending moment magnitude (N m).
    pub bend: f64,
    /// Twist moment (N m).
    pub twist: f64,
}

/// Share the load the box puts on the gripper (`force`, `torque` at the TCP origin in TCP
/// axes; force along +z pulls the box off) among cups at `cups` (TCP-plane positions), as a
/// rigid plate does: moments become force couples where the layout allows, the rest bends the
/// cups.
pub fn cup_loads(
    force: &Vector3<f64>,
    torque: &Vector3<f64>,
    cups: &[Vector2<f64>],
) -> Vec<CupLoad> {
    let n = cups.len();
    if n == 0 {
        return Vec::new();
    }
    let nf = n as f64;
    let c = cups.iter().sum::<Vector2<f64>>() / nf;
    let rel: Vec<Vector2<f64>> = cups.iter().map(|p| p - c).collect();
    // Moment about the centroid: M_c = M - c x F (c in the plane).
    let c3 = Vector3::new(c.x, c.y, 0.0);
    let m = torque - c3.cross(force);
    let sxx: f64 = rel.iter().map(|r| r.x * r.x).sum();
    let syy: f64 = rel.iter().map(|r| r.y * r.y).sum();
    let srr = sxx + syy;
    const TINY: f64 = 1e-9;
    // M_x = sum y_i f_i, M_y = -sum x_i f_i for f_i linear in (x_i, y_i).
    let (a, bend_x) = if syy > TINY {
        (m.x / syy, 0.0)
    } else {
        (0.0, m.x)
    };
    let (b, bend_y) = if sxx > TINY {
        (-m.y / sxx, 0.0)
    } else {
        (0.0, m.y)
    };
    let (twist_k, twist_left) = if srr > TINY {
        (m.z / srr, 0.0)
    } else {
        (0.0, m.z)
    };
    let bend = (bend_x * bend_x + bend_y * bend_y).sqrt() / nf;
    rel.iter()
        .map(|r| {
            let pull = force.z / nf + a * r.y + b * r.x;
            let shear = Vector2::new(force.x / nf - twist_k * r.y, force.y / nf + twist_k * r.x);
            CupLoad {
                pull,
                shear: shear.norm(),
                bend,
                twist: twist_left / nf,
            }
        })
        .collect()
}

/// Whether a cup holding with force `holding` (N, vacuum times effective area) carries `load`
/// (physics-model.md §1.2: peel, slip, twist).
pub fn cup_holds(load: &CupLoad, holding: f64, cup_radius: f64, params: &VacuumParams) -> bool {
    let spare = holding - load.pull;
    load.pull + load.bend / (params.peel_factor * cup_radius) <= holding
        && load.shear <= params.lip_friction * spare
        && load.twist.abs() <= params.lip_friction * spare * 2.0 / 3.0 * cup_radius
}

/// The Schmalz GCPi vacuum generator as the robot sees it: DO0 vacuum on, DO1 blow-off, DI1
/// part present, DI0 error.
#[derive(Debug, Clone, PartialEq)]
pub struct VacuumGenerator {
    params: VacuumParams,
    /// Vacuum below ambient (Pa).
    pressure: f64,
    part_present: bool,
    error: bool,
    since_vacuum_on: f64,
    part_seen: bool,
    vacuum_was_on: bool,
}

impl VacuumGenerator {
    /// A generator at rest (no vacuum).
    pub fn new(params: VacuumParams) -> VacuumGenerator {
        VacuumGenerator {
            params,
            pressure: 0.0,
            part_present: false,
            error: false,
            since_vacuum_on: 0.0,
            part_seen: false,
            vacuum_was_on: false,
        }
    }

    /// Advance by `dt` with the outputs and the mean seal quality of the cups (0 open, 1
    /// sealed).
    pub fn update(&mut self, dt: f64, vacuum_on: bool, blow_off: bool, seal: f64) {
        let p = &self.params;
        let seal = seal.clamp(0.0, 1.0);
        let (target, tau) = if blow_off {
            (0.0, p.tau_blow)
        } else if vacuum_on {
            let leak = p.surface_leak * seal + p.open_leak * (1.0 - seal);
            (p.dp_max / (1.0 + leak), p.tau_build)
        } else {
            (0.0, p.tau_release)
        };
        // Exact first-order step: stable for any dt.
        self.pressure = target + (self.pressure - target) * (-dt / tau).exp();

        let on = p.part_present_on;
        self.part_present = if self.part_present {
            self.pressure >= on - p.part_present_hysteresis
        } else {
            self.pressure >= on
        };
        if vacuum_on && !self.vacuum_was_on {
            self.since_vacuum_on = 0.0;
            self.part_seen = false;
        }
        self.vacuum_was_on = vacuum_on;
        if vacuum_on {
            self.since_vacuum_on += dt;
            self.part_seen |= self.part_present;
            let timed_out = !self.part_seen && self.since_vacuum_on > p.error_timeout;
            let dropped = self.part_seen && !self.part_present;
            self.error |= timed_out || dropped;
        } else {
            self.error = false;
        }
    }

    /// Vacuum below ambient (Pa).
    pub fn pressure(&self) -> f64 {
        self.pressure
    }

    /// DI1.
    pub fn part_present(&self) -> bool {
        self.part_present
    }

    /// DI0.
    pub fn error(&self) -> bool {
        self.error
    }

    /// The parameters.
    pub fn params(&self) -> &VacuumParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    fn run(g: &mut VacuumGenerator, seconds: f64, on: bool, blow: bool, seal: f64) {
        for _ in 0..(seconds / DT).round() as usize {
            g.update(DT, on, blow, seal);
        }
    }

    #[test]
    fn sealed_vacuum_reaches_cardboard_level_and_sets_part_present() {
        let mut g = VacuumGenerator::new(VacuumParams::default());
        run(&mut g, 0.5, true, false, 1.0);
        assert!((g.pressure() - 0.577e5).abs() < 0.01e5, "{}", g.pressure());
        assert!(g.part_present() && !g.error());
    }

    #[test]
    fn open_cups_never_reach_part_present_and_raise_the_error_after_the_timeout() {
        let mut g = VacuumGenerator::new(VacuumParams::default());
        run(&mut g, 0.9, true, false, 0.0);
        assert!(!g.part_present() && !g.error());
        assert!(g.pressure() < 0.06e5);
        run(&mut g, 0.2, true, false, 0.0);
        assert!(g.error(), "DI0 after 1 s without DI1");
        run(&mut g, 0.01, false, false, 0.0);
        assert!(!g.error(), "DI0 clears when DO0 goes off");
    }

    #[test]
    fn losing_the_part_while_vacuum_is_on_is_an_error_and_blow_off_is_fast() {
        let mut g = VacuumGenerator::new(VacuumParams::default());
        run(&mut g, 0.5, true, false, 1.0);
        run(&mut g, 0.3, true, false, 0.0);
        assert!(!g.part_present() && g.error());
        let mut g = VacuumGenerator::new(VacuumParams::default());
        run(&mut g, 0.5, true, false, 1.0);
        run(&mut g, 0.1, false, true, 1.0);
        assert!(g.pressure() < 0.02e5, "blow-off empties the cups in 100 ms");
    }

    #[test]
    fn a_rigid_plate_shares_a_pull_equally_and_turns_a_moment_into_a_couple() {
        let cups = [
            Vector2::new(0.1, 0.06),
            Vector2::new(0.1, -0.06),
            Vector2::new(-0.1, 0.06),
            Vector2::new(-0.1, -0.06),
        ];
        let loads = cup_loads(&Vector3::new(0.0, 0.0, 20.0), &Vector3::zeros(), &cups);
        assert!(
            loads
                .iter()
                .all(|l| (l.pull - 5.0).abs() < 1e-12 && l.bend == 0.0)
        );
        // 1.8 N m about x: +-1.8 / (4 * 0.06) = 7.5 N per cup.
        let loads = cup_loads(&Vector3::zeros(), &Vector3::new(1.8, 0.0, 0.0), &cups);
        assert!((loads[0].pull - 7.5).abs() < 1e-9 && (loads[1].pull + 7.5).abs() < 1e-9);
        // Check the moment balance: sum y_i f_i = M_x.
        let mx: f64 = cups.iter().zip(&loads).map(|(c, l)| c.y * l.pull).sum();
        assert!((mx - 1.8).abs() < 1e-9);
        // A single cup bends instead.
        let one = cup_loads(
            &Vector3::zeros(),
            &Vector3::new(1.8, 0.0, 0.0),
            &[Vector2::zeros()],
        );
        assert!((one[0].bend - 1.8).abs() < 1e-12 && one[0].pull == 0.0);
    }

    #[test]
    fn the_side_grasp_example_of_the_physics_model_fails_on_one_cup() {
        // physics-model.md §1.2: M_b = 1.8 N m > kappa r F_v = 1.4 N m for one SPB1-50.
        let p = VacuumParams::default();
        let spec = CupSpec::of(CupId::Spb1_50);
        let holding = spec.holding_force(0.6e5);
        let load = CupLoad {
            pull: 0.0,
            shear: 1.6 * 9.81,
            bend: 1.8,
            twist: 0.0,
        };
        assert!(!cup_holds(&load, holding, spec.diameter / 2.0, &p));
        let light = CupLoad { bend: 0.5, ..load };
        assert!(cup_holds(&light, holding, spec.diameter / 2.0, &p));
    }
}
