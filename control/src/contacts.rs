//! Contact plans of the induced-collision estimation (thesis §4.3.2, Fig. 4.10): the 12 reference
//! points p1-p12 (three per side of the box outline), the 24 configurations M1-M24, and the order
//! of *Move*, *Rotate* and *Collide* actions that visits a configuration's points in the least time.
//!
//! The thesis gives the configurations' sizes and a few hints, not their members (Fig. 4.10 is an
//! image); the sets below are inferred from its Table 4.2 (which translations each leaves free,
//! whether it sees theta, which share their theta) and keep its hints. Frames: the ideal box
//! outline in the gripper frame, centred, x along the box's length.
//!
//! Reference points, counter-clockwise from the +x side, each at 25 %, 50 % and 75 % along its
//! side: p1-p3 on the +x side (x = +l/2, y = -w/4, 0, +w/4), p4-p6 on the +y side, p7-p9 on the -x
//! side, p10-p12 on the -y side.

use nalgebra::Vector2;
use serde::Serialize;

/// A reference contact point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReferencePoint {
    /// 1..=12.
    pub index: usize,
    /// Side 0 (+x), 1 (+y), 2 (-x), 3 (-y).
    pub side: usize,
    /// Position on the ideal outline, gripper frame (m).
    pub position: [f64; 2],
}

/// The 12 reference points of an outline `length` x `width` (m).
pub fn reference_points(length: f64, width: f64) -> [ReferencePoint; 12] {
    let (l, w) = (length / 2.0, width / 2.0);
    // Corners counter-clockwise starting at the -y end of the +x side.
    let corners = [
        Vector2::new(l, -w),
        Vector2::new(l, w),
        Vector2::new(-l, w),
        Vector2::new(-l, -w),
    ];
    std::array::from_fn(|i| {
        let side = i / 3;
        let t = [0.25, 0.5, 0.75][i % 3];
        let (a, b) = (corners[side], corners[(side + 1) % 4]);
        let p = a + (b - a) * t;
        ReferencePoint {
            index: i + 1,
            side,
            position: [p.x, p.y],
        }
    })
}

/// The 24 configurations, `(name, reference point indices, why)`, inferred from the thesis'
/// Table 4.2 (docs/contact-configurations.md gives each constraint and choice). The classes the
/// table's rows imply: r_xy in H-MAN near M1's (about 25 mm) means x is left free, so every
/// point lies on a long side (M1, M4, M9, M18); near M2's (17-18 mm) means y is left free, every
/// point on a short side (M2, M5, M10, M19); r_theta equal to Table 4.1's ground truth in every
/// mode means theta is unseen (M1-M3); equal r_theta columns mean the same theta-determining
/// points (M9 and M14, M10 and M15).
pub const CONFIGURATIONS: [(&str, &[usize], &str); 24] = [
    ("M1", &[5], "one point, middle of a long side: fixes y only"),
    (
        "M2",
        &[2],
        "one point, middle of a short side: fixes x only (§4.3.2)",
    ),
    ("M3", &[2, 5], "middles of two adjacent sides: theta unseen"),
    (
        "M4",
        &[5, 10],
        "opposite long sides (§4.3.2): x free, theta over a 79 mm lever",
    ),
    (
        "M5",
        &[1, 8],
        "opposite short sides (§4.3.2): y free, theta over a 58 mm lever",
    ),
    (
        "M6",
        &[2, 4, 5],
        "theta from two points 79 mm apart on a long side",
    ),
    (
        "M7",
        &[2, 3, 11],
        "theta from two points 58 mm apart on a short side",
    ),
    (
        "M8",
        &[1, 10, 12],
        "theta from the far ends of a long side, x from an off-centre point",
    ),
    ("M9", &[4, 6, 11], "long sides only: x free"),
    ("M10", &[1, 2, 3], "one short side: y free"),
    (
        "M11",
        &[3, 4, 10],
        "theta from a diagonal across the long sides",
    ),
    (
        "M12",
        &[1, 2, 5],
        "theta from two points 58 mm apart, y from a middle",
    ),
    (
        "M13",
        &[1, 2, 4, 5],
        "theta from two short levers on adjacent sides",
    ),
    (
        "M14",
        &[2, 4, 6, 11],
        "M9 and a short side's middle: M9's theta",
    ),
    (
        "M15",
        &[1, 2, 3, 5],
        "M10 and a long side's middle: M10's theta",
    ),
    (
        "M16",
        &[2, 5, 7, 11],
        "theta from a 58 mm lever across the short sides",
    ),
    (
        "M17",
        &[2, 4, 6, 10],
        "theta from the far ends of a long side and the other long side",
    ),
    ("M18", &[4, 6, 10, 12], "long sides only, two each: x free"),
    ("M19", &[1, 2, 3, 7, 9], "short sides only: y free"),
    (
        "M20",
        &[1, 4, 6, 8, 11],
        "five points on all four sides (§4.3.2)",
    ),
    ("M21", &[1, 2, 3, 4, 5, 6], "two full adjacent sides"),
    (
        "M22",
        &[1, 3, 4, 6, 7, 9],
        "two points on each of three sides (§4.3.2)",
    ),
    (
        "M23",
        &[1, 3, 4, 6, 7, 9, 10, 12],
        "two points on each side",
    ),
    (
        "M24",
        &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12],
        "all twelve",
    ),
];

/// The points of configuration `name` (`M1`..`M24`).
pub fn configuration(name: &str) -> Option<&'static [usize]> {
    CONFIGURATIONS
        .iter()
        .find(|(n, _, _)| n.eq_ignore_ascii_case(name))
        .map(|(_, points, _)| *points)
}

/// One action of the induced-collision sequence (§4.2.1), in the gripper frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum Action {
    /// Turn the box about the vertical axis (rad) so another side faces the peg.
    Rotate {
        /// Angle (rad), a multiple of 90 deg.
        angle: f64,
    },
    /// Shift the box across the approach direction (m) to line a point up with the peg.
    Move {
        /// Lateral distance (m).
        distance: f64,
    },
    /// Push towards the peg until contact, then back off.
    Collide {
        /// Reference point (1..=12).
        point: usize,
    },
}

/// Durations the planner weighs (s, m/s, rad/s): rotations cost more than moves (§4.3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionCosts {
    /// Fixed cost of a rotation (s): retreat from the peg, turn, come back.
    pub rotate_overhead: f64,
    /// Rotation speed about the vertical (rad/s).
    pub rotate_speed: f64,
    /// Fixed cost of a lateral move (s).
    pub move_overhead: f64,
    /// Lateral move speed (m/s).
    pub move_speed: f64,
    /// One collide and back-off (s): the settle and sensor zeroing, a 30 mm gap at 50 mm/s
    /// (`probe::PUSH_SPEED`) and the way back.
    pub collide: f64,
}

impl Default for ActionCosts {
    /// Rough costs after the probe routine's speeds (moves at ur_rtde's `moveL` 0.25 m/s, turns
    /// at its `moveJ` 1.05 rad/s, pushes at 50 mm/s), with overheads for the ramps, settles and
    /// back-offs: they order the actions, they do not predict the routine's time.
    fn default() -> Self {
        ActionCosts {
            rotate_overhead: 2.0,
            rotate_speed: 1.05,
            move_overhead: 0.5,
            move_speed: 0.25,
            collide: 2.0,
        }
    }
}

/// A planned sequence with its estimated duration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionPlan {
    /// The actions, in order.
    pub actions: Vec<Action>,
    /// Estimated duration (s).
    pub duration: f64,
}

/// Position of a point along its side, in the direction the side is traversed
/// counter-clockwise (m).
fn along(p: &ReferencePoint) -> f64 {
    let [x, y] = p.position;
    match p.side {
        0 => y,
        1 => -x,
        2 => -y,
        _ => x,
    }
}

/// The fastest order of actions that induces a contact at each of `points` (indices into
/// `reference_points(length, width)`), starting with side 0 facing the peg and the peg lined
/// up with the middle of that side. Exhaustive over the order of the sides visited and the
/// direction each side is swept: at most 4! x 2^4 = 384 candidates.
pub fn plan_actions(points: &[usize], length: f64, width: f64, costs: &ActionCosts) -> ActionPlan {
    let refs = reference_points(length, width);
    let mut by_side: [Vec<ReferencePoint>; 4] = Default::default();
    for &i in points {
        if let Some(p) = refs.get(i.wrapping_sub(1))
            && !by_side[p.side].iter().any(|q| q.index == p.index)
        {
            by_side[p.side].push(*p);
        }
    }
    for side in &mut by_side {
        side.sort_by(|a, b| along(a).total_cmp(&along(b)));
    }
    let sides: Vec<usize> = (0..4).filter(|&s| !by_side[s].is_empty()).collect();
    let mut best: Option<ActionPlan> = None;
    for order in permutations(&sides) {
        for mask in 0..(1u32 << order.len()) {
            let plan = build(&order, mask, &by_side, costs);
            if best
                .as_ref()
                .is_none_or(|b| plan.duration < b.duration - 1e-12)
            {
                best = Some(plan);
            }
        }
    }
    best.unwrap_or(ActionPlan {
        actions: Vec::new(),
        duration: 0.0,
    })
}

fn build(
    order: &[usize],
    mask: u32,
    by_side: &[Vec<ReferencePoint>; 4],
    costs: &ActionCosts,
) -> ActionPlan {
    let mut actions = Vec::new();
    let mut duration = 0.0;
    let mut facing = 0usize;
    let mut offset = 0.0; // where along the facing side the peg is lined up
    for (k, &side) in order.iter().enumerate() {
        if side != facing {
            // The shorter way round: +-90 or 180 deg.
            let steps = (side + 4 - facing) % 4;
            let quarter = std::f64::consts::FRAC_PI_2;
            let angle = match steps {
                1 => quarter,
                2 => 2.0 * quarter,
                _ => -quarter,
            };
            actions.push(Action::Rotate { angle });
            duration += costs.rotate_overhead + angle.abs() / costs.rotate_speed;
            facing = side;
            offset = 0.0;
        }
        let mut pts = by_side[side].clone();
        if mask & (1 << k) != 0 {
            pts.reverse();
        }
        for p in pts {
            let d = along(&p) - offset;
            if d.abs() > 1e-12 {
                actions.push(Action::Move { distance: d });
                duration += costs.move_overhead + d.abs() / costs.move_speed;
                offset = along(&p);
            }
            actions.push(Action::Collide { point: p.index });
            duration += costs.collide;
        }
    }
    ActionPlan { actions, duration }
}

fn permutations(items: &[usize]) -> Vec<Vec<usize>> {
    if items.len() <= 1 {
        return vec![items.to_vec()];
    }
    let mut out = Vec::new();
    for i in 0..items.len() {
        let mut rest = items.to_vec();
        let first = rest.remove(i);
        for mut p in permutations(&rest) {
            p.insert(0, first);
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{DEFAULT_REGULARIZATION, EstimateInput, estimate};

    const L: f64 = 0.315;
    const W: f64 = 0.23;

    fn sides_of(points: &[usize]) -> Vec<usize> {
        let refs = reference_points(L, W);
        let mut s: Vec<usize> = points.iter().map(|&i| refs[i - 1].side).collect();
        s.sort();
        s
    }

    #[test]
    fn the_configurations_have_the_thesis_sizes_and_hints() {
        let mut sizes: Vec<usize> = CONFIGURATIONS.iter().map(|(_, p, _)| p.len()).collect();
        sizes.sort();
        assert_eq!(
            sizes,
            vec![
                1, 1, 2, 2, 2, 3, 3, 3, 3, 3, 3, 3, 4, 4, 4, 4, 4, 4, 5, 5, 6, 6, 8, 12
            ]
        );
        for (name, points, _) in CONFIGURATIONS {
            let mut sorted = points.to_vec();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), points.len(), "{name} repeats a point");
            assert!(points.iter().all(|&i| (1..=12).contains(&i)), "{name}");
        }
        let opposite = |m: &str| {
            let s = sides_of(configuration(m).unwrap());
            s.len() == 2 && (s[1] - s[0]) == 2
        };
        assert!(opposite("M4") && opposite("M5"));
        let mut m20 = sides_of(configuration("M20").unwrap());
        m20.dedup();
        assert_eq!((configuration("M20").unwrap().len(), m20.len()), (5, 4));
        let m22 = sides_of(configuration("M22").unwrap());
        let mut distinct = m22.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), 3);
        assert!(
            distinct
                .iter()
                .all(|s| m22.iter().filter(|x| *x == s).count() == 2)
        );
        assert_eq!(configuration("m24").unwrap().len(), 12);
    }

    /// The contacts of configuration `m` for a box displaced by `(x, y, theta)` in the gripper,
    /// each reference point brought to the peg and the contact found `noise[i]` (m) off the
    /// displaced side along its normal (the same noise per point in every configuration, as
    /// the thesis' shared trials), and the estimate from them.
    fn estimate_of(m: &str, d: [f64; 3], noise: &[f64; 12]) -> crate::estimate::Estimate {
        let refs = reference_points(L, W);
        let normals = [Vector2::x(), Vector2::y(), -Vector2::x(), -Vector2::y()];
        let (l, w) = (L / 2.0, W / 2.0);
        let half = [l, w, l, w];
        let (c, s) = (d[2].cos(), d[2].sin());
        let contacts = configuration(m)
            .unwrap()
            .iter()
            .map(|&i| {
                let r = &refs[i - 1];
                let n = normals[r.side];
                let p = Vector2::from(r.position);
                // The displaced side: points q with n . R^T (q - t) = half; along n from p.
                let rn = Vector2::new(c * n.x - s * n.y, s * n.x + c * n.y);
                let t = Vector2::new(d[0], d[1]);
                let along = (half[r.side] - rn.dot(&(p - t))) / rn.dot(&n);
                p + n * (along + noise[i - 1])
            })
            .collect();
        estimate(&EstimateInput {
            vertices: crate::estimate::outline(L, W),
            contacts,
            regularization: DEFAULT_REGULARIZATION,
        })
        .unwrap()
    }

    #[test]
    fn the_configurations_leave_free_what_the_thesis_table_says() {
        let none = [0.0; 12];
        let d = [0.012, -0.006, 0.03];
        let free_x = ["M1", "M4", "M9", "M18"];
        let free_y = ["M2", "M5", "M10", "M19"];
        let theta_unseen = ["M1", "M2", "M3"];
        for (name, _, _) in CONFIGURATIONS {
            let mut expected = vec!["x", "y", "theta"];
            if free_x.contains(&name) {
                expected.retain(|d| *d != "x");
            }
            if free_y.contains(&name) {
                expected.retain(|d| *d != "y");
            }
            if theta_unseen.contains(&name) {
                expected.retain(|d| *d != "theta");
            }
            let e = estimate_of(name, d, &none);
            assert_eq!(e.determined, expected, "{name}");
            // Where all three are determined, exact contacts give the exact displacement.
            if expected.len() == 3 {
                let got = [e.displacement.x, e.displacement.y, e.displacement.theta];
                for k in 0..3 {
                    assert!((got[k] - d[k]).abs() < 1e-4, "{name}: {got:?}");
                }
            }
        }
    }

    #[test]
    fn only_the_thesis_pairs_share_their_theta() {
        // Contact noise of a millimetre or two, the same per point in every configuration.
        let noise = [
            0.0013, -0.0008, 0.0021, -0.0015, 0.0004, 0.0017, -0.0011, 0.0009, -0.0019, 0.0006,
            -0.0003, 0.0012,
        ];
        let d = [0.02, 0.008, -0.05];
        let theta: Vec<(&str, f64)> = CONFIGURATIONS
            .iter()
            .filter(|(n, _, _)| !["M1", "M2", "M3"].contains(n))
            .map(|(n, _, _)| (*n, estimate_of(n, d, &noise).displacement.theta))
            .collect();
        let shared = [("M9", "M14"), ("M10", "M15")];
        for (i, (a, ta)) in theta.iter().enumerate() {
            for (b, tb) in &theta[i + 1..] {
                let same = (ta - tb).abs() < 1e-6;
                let expected = shared.contains(&(*a, *b));
                assert_eq!(same, expected, "{a} {ta} / {b} {tb}");
            }
        }
        // Theta unseen: held at the identity.
        for m in ["M1", "M2", "M3"] {
            assert!(
                estimate_of(m, d, &noise).displacement.theta.abs() < 1e-3,
                "{m}"
            );
        }
    }

    #[test]
    fn the_plan_visits_every_point_once_with_the_fewest_turns() {
        let costs = ActionCosts::default();
        for (name, points, _) in CONFIGURATIONS {
            let plan = plan_actions(points, L, W, &costs);
            let mut visited: Vec<usize> = plan
                .actions
                .iter()
                .filter_map(|a| match a {
                    Action::Collide { point } => Some(*point),
                    _ => None,
                })
                .collect();
            visited.sort();
            let mut expected = points.to_vec();
            expected.sort();
            assert_eq!(visited, expected, "{name}");
            // One rotation per extra side at most.
            let mut sides = sides_of(points);
            sides.dedup();
            let turns = plan
                .actions
                .iter()
                .filter(|a| matches!(a, Action::Rotate { .. }))
                .count();
            assert!(
                turns <= sides.len(),
                "{name}: {turns} turns for {} sides",
                sides.len()
            );
        }
        // A single side needs no rotation; sweeping it in order moves the least.
        let one = plan_actions(&[1, 2, 3], L, W, &costs);
        assert!(
            one.actions
                .iter()
                .all(|a| !matches!(a, Action::Rotate { .. }))
        );
        let moved: f64 = one
            .actions
            .iter()
            .map(|a| match a {
                Action::Move { distance } => distance.abs(),
                _ => 0.0,
            })
            .sum();
        assert!((moved - (W / 4.0 + W / 2.0)).abs() < 1e-12, "{moved}");
        // More points never take less time.
        let t = |m: &str| plan_actions(configuration(m).unwrap(), L, W, &costs).duration;
        assert!(t("M2") < t("M8") && t("M8") < t("M24"));
    }
}
