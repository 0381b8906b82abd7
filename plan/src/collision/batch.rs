//! Collision checks of [`LANES`] configurations at once (VAMP's idea, Thomason et al. 2024):
//! forward kinematics and every sphere's placement in f32 lanes, each configuration leaving
//! the test as soon as one of its spheres may touch a solid. A configuration the lanes clear
//! is certainly free (every bound is padded for f32 rounding); the others are decided by the
//! scalar check (`CollisionModel::in_collision`, parry behind it), so the answers are exactly
//! `in_collision`'s.

use nalgebra::Vector3;
use wide::f32x8;

use robots::{DOF, Joints};

use super::CollisionModel;
use crate::spheres::{FLANGE_FRAME, Frames8, LANES, Obb, f32s};

/// Padding on every bound for the f32 lanes (m). f32 keeps about 7 digits: a coordinate of
/// a few metres rounds by under a micrometre per operation, and the seven frames of the arm
/// chain stack a few dozen of those, so 0.1 mm leaves a wide margin (an estimate;
/// plan/tests/fast_stage.rs checks on random configurations of every robot and cell that the
/// lanes never clear a colliding one). The grid's reach includes it.
pub(crate) const F32_SLACK: f64 = 1e-4;

/// Lanes as a bit mask.
type Mask = u32;

/// A tilt bound the batch checks beside the collisions (the transport constraint): the
/// flange axis `axis_in_flange` must stay within the angle whose cosine is `cos_tolerance` of
/// `up_in_world`.
#[derive(Debug, Clone, Copy)]
pub struct TiltBound {
    /// The held box's z axis in the flange frame.
    pub axis_in_flange: Vector3<f64>,
    /// World up.
    pub up_in_world: Vector3<f64>,
    /// Cosine of the largest tilt.
    pub cos_tolerance: f64,
}

/// Lanes whose cosine is this close to the bound are decided in f64 by the caller.
const TILT_BAND: f32 = 1e-5;

/// What the lanes found for one batch.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneVerdict {
    /// Lanes certainly collision-free (and within the tilt bound if one was given).
    pub clear: Mask,
    /// Lanes certainly outside the tilt bound (invalid whatever their collisions).
    pub tilted: Mask,
}

impl CollisionModel {
    /// `in_collision` for each of `qs` (any number, [`LANES`] at a time): the same answers.
    pub fn in_collision_batch(&self, qs: &[Joints]) -> Vec<bool> {
        let mut out = Vec::with_capacity(qs.len());
        for chunk in qs.chunks(LANES) {
            let lanes = fill(chunk);
            let v = self.lanes(&lanes, None);
            for (l, q) in chunk.iter().enumerate() {
                out.push(v.clear & (1 << l) == 0 && self.in_collision(q));
            }
        }
        out
    }

    /// Which of `qs` the lanes alone clear; the others `in_collision_batch` hands to the
    /// scalar check. For measuring the lanes, not for deciding.
    pub fn lanes_clear(&self, qs: &[Joints]) -> Vec<bool> {
        let mut out = Vec::with_capacity(qs.len());
        for chunk in qs.chunks(LANES) {
            let v = self.lanes(&fill(chunk), None);
            out.extend((0..chunk.len()).map(|l| v.clear & (1 << l) != 0));
        }
        out
    }

    /// The first of `qs` (at most [`LANES`], in order) that is in collision or, with `tilt`,
    /// outside its bound (`exact_tilt` decides the lanes too close to it to call in f32):
    /// `None` when every one is valid. The scalar check decides the lanes the batch cannot
    /// clear, in order, so the answer and the solids a failed check records (`record_hits`)
    /// are those of checking `qs` one by one up to the first invalid one.
    pub fn first_invalid(
        &self,
        qs: &[Joints],
        tilt: Option<&TiltBound>,
        exact_tilt: &dyn Fn(&Joints) -> bool,
    ) -> Option<usize> {
        debug_assert!(qs.len() <= LANES);
        let lanes = fill(qs);
        let v = self.lanes(&lanes, tilt);
        for (l, q) in qs.iter().enumerate() {
            let bit = 1 << l;
            if v.clear & bit != 0 {
                continue;
            }
            if v.tilted & bit != 0 {
                return Some(l);
            }
            if tilt.is_some() && !exact_tilt(q) {
                return Some(l);
            }
            if self.in_collision(q) {
                return Some(l);
            }
        }
        None
    }

    /// The lane test: which lanes are certainly free (the fast stage's tests, padded), and
    /// which certainly break the tilt bound.
    pub(crate) fn lanes(&self, qs: &[Joints; LANES], tilt: Option<&TiltBound>) -> LaneVerdict {
        let mut open: Mask = 0;
        for (l, q) in qs.iter().enumerate() {
            if q.iter().all(|v| v.is_finite()) {
                open |= 1 << l;
            }
        }
        let mut tilted = 0;
        let frames = self.fast.kinematics.frames8(qs);
        if let Some(b) = tilt {
            let axis = frames[FLANGE_FRAME].turn(&f32s(&b.axis_in_flange));
            let up = f32s(&b.up_in_world);
            let cos = axis[0] * up[0] + axis[1] * up[1] + axis[2] * up[2];
            let bound = b.cos_tolerance as f32;
            let sure = cos.simd_ge(f32x8::splat(bound + TILT_BAND)).to_bitmask();
            let out = cos.simd_lt(f32x8::splat(bound - TILT_BAND)).to_bitmask();
            tilted = out & open;
            // Lanes in the band are left to the exact test: not cleared here.
            open &= sure;
        }
        if open == 0 {
            return LaneVerdict { clear: 0, tilted };
        }
        // Every lane's joints within `delta` of the pivot lane's: a primitive's centre lies
        // within sum(radii * delta) of the pivot's (`FastPrim::radii`).
        let pivot = open.trailing_zeros() as usize;
        let delta: [f64; DOF] = std::array::from_fn(|k| {
            lanes_of(open)
                .map(|l| (qs[l][k] - qs[pivot][k]).abs())
                .fold(0.0, f64::max)
        });
        let clear = self.environment_lanes(&frames, open, pivot, &delta);
        let clear = if clear == 0 {
            0
        } else {
            self.self_lanes(&frames, clear)
        };
        LaneVerdict { clear, tilted }
    }

    /// Of the `open` lanes, those whose spheres are all clear of the environment.
    ///
    /// A ball (a primitive's bound, or one sphere) is looked up once for all lanes: the
    /// solids listed in the grid cell of one lane's centre within the ball's radius, the
    /// margin and the lanes' spread about that centre hold every solid any lane's ball can
    /// touch (each cell lists every solid within the grid's reach of it, with a lower bound on
    /// its distance). Each such solid is then tested in all lanes at once. A primitive whose
    /// bound and spread exceed the grid's reach is taken sphere by sphere; a sphere whose
    /// lanes spread that far (unrelated configurations), lane by lane.
    fn environment_lanes(
        &self,
        frames: &Frames8,
        mut open: Mask,
        pivot: usize,
        delta: &[f64; DOF],
    ) -> Mask {
        let fast = &self.fast;
        let margin = self.margin;
        for i in self.environment_prims() {
            let prim = &fast.prims[i];
            let frame = &frames[prim.frame];
            let centre = frame.point(&f32s(&prim.frame_from_shape.t));
            let mut near = [(0u32, 0 as Mask); MAX_NEAR];
            let spheres = &fast.spheres[prim.spheres.clone()];
            let spread: f64 = (0..DOF).map(|k| prim.radii[k] * delta[k]).sum();
            let ball = Ball {
                pivot,
                spread,
                radius: prim.bound + F32_SLACK,
            };
            match self.shared_near(&centre, &ball, open, &mut near) {
                // Nothing near the primitive in any lane.
                Some(0) => {}
                // The solids near the primitive whole, against each sphere.
                Some(n) => {
                    for sphere in spheres {
                        let c = frame.point(&f32s(&sphere.centre));
                        let reach = sphere.radius + F32_SLACK + margin;
                        for &(k, lanes) in &near[..n] {
                            open &= !(fast.obbs8[k as usize].within(&c, reach) & lanes);
                        }
                        if open == 0 {
                            return 0;
                        }
                    }
                }
                // Too large or too crowded: sphere by sphere.
                None => {
                    for sphere in spheres {
                        let c = frame.point(&f32s(&sphere.centre));
                        let radius = sphere.radius + F32_SLACK;
                        let ball = Ball { radius, ..ball };
                        match self.shared_near(&c, &ball, open, &mut near) {
                            Some(n) => {
                                for &(_, lanes) in &near[..n] {
                                    open &= !lanes;
                                }
                            }
                            None => open = self.sphere_lane_by_lane(&c, radius, open),
                        }
                        if open == 0 {
                            return 0;
                        }
                    }
                }
            }
        }
        open
    }

    /// The solids within the ball's radius plus the margin of its centre `centre` in any of
    /// the `open` lanes, each with the lanes it is that near, written to `near`: how many, or
    /// `None` when the lanes' spread takes the look-up past the grid's reach or more than
    /// [`MAX_NEAR`] solids are near. The look-up is the pivot lane's cell.
    fn shared_near(
        &self,
        centre: &[f32x8; 3],
        ball: &Ball,
        open: Mask,
        near: &mut [(u32, Mask); MAX_NEAR],
    ) -> Option<usize> {
        let fast = &self.fast;
        let margin = self.margin;
        let grid = fast.grid(&self.env, margin);
        let p = ball.pivot;
        let pivot = Vector3::new(
            centre[0].as_array()[p] as f64,
            centre[1].as_array()[p] as f64,
            centre[2].as_array()[p] as f64,
        );
        let radius = ball.radius;
        let whole = radius + margin + ball.spread + 2.0 * F32_SLACK;
        if whole.is_nan() || whole > grid.reach() {
            return None;
        }
        let reach = (whole as f32).next_up();
        let (cell, global) = grid.near(&pivot, reach);
        let mut n = 0;
        for e in cell.iter().filter(|e| e.distance <= reach).chain(global) {
            let obb = &fast.obbs8[e.solid as usize];
            if !obb.enabled {
                continue;
            }
            let lanes = obb.within(centre, radius + margin) & open;
            if lanes == 0 {
                continue;
            }
            if n == MAX_NEAR {
                return None;
            }
            near[n] = (e.solid, lanes);
            n += 1;
        }
        Some(n)
    }

    /// The `open` lanes where the sphere (`centre`, `radius`) is clear of the environment,
    /// each lane looked up in its own cell.
    fn sphere_lane_by_lane(&self, centre: &[f32x8; 3], radius: f64, mut open: Mask) -> Mask {
        let fast = &self.fast;
        let margin = self.margin;
        let grid = fast.grid(&self.env, margin);
        let [x, y, z] = centre.map(|v| v.to_array());
        let reach = ((radius + margin) as f32).next_up();
        for l in lanes_of(open) {
            let c = Vector3::new(x[l] as f64, y[l] as f64, z[l] as f64);
            let (cell, global) = grid.near(&c, reach);
            let touches = cell
                .iter()
                .filter(|e| e.distance <= reach)
                .chain(global)
                .any(|e| {
                    let k = e.solid as usize;
                    self.env[k].enabled && fast.obbs[k].near_sphere(&c, radius, margin)
                });
            if touches {
                open &= !(1 << l);
            }
        }
        open
    }

    /// Of the `open` lanes, those whose checked self pairs are apart: bounding spheres, or
    /// else every pair of their spheres, farther than the margin.
    fn self_lanes(&self, frames: &Frames8, mut open: Mask) -> Mask {
        let fast = &self.fast;
        let centre = |p: &super::FastPrim| frames[p.frame].point(&f32s(&p.frame_from_shape.t));
        for &(a, b) in &self.self_pairs {
            let (la, lb) = self.pair_shapes(a, b);
            for &i in la {
                for &j in lb {
                    let r = (self.shapes[i].bound
                        + self.shapes[j].bound
                        + self.margin
                        + 2.0 * F32_SLACK) as f32;
                    let over = open & within(&centre(&fast.prims[i]), &centre(&fast.prims[j]), r);
                    if over == 0 {
                        continue;
                    }
                    let (pi, pj) = (&fast.prims[i], &fast.prims[j]);
                    // Bounds overlap. Two capsules: their segments' distance, exactly.
                    if let (Some((ai, bi, ri)), Some((aj, bj, rj))) = (pi.capsule, pj.capsule) {
                        let (fi, fj) = (&frames[pi.frame], &frames[pj.frame]);
                        let d2 = segment_distance_squared(
                            &fi.point(&f32s(&ai)),
                            &fi.point(&f32s(&bi)),
                            &fj.point(&f32s(&aj)),
                            &fj.point(&f32s(&bj)),
                        );
                        let r = (ri + rj + self.margin + 2.0 * F32_SLACK) as f32;
                        open &= !(over & d2.simd_le(f32x8::splat(r * r)).to_bitmask());
                        if open == 0 {
                            return 0;
                        }
                        continue;
                    }
                    // Else the spheres, pair by pair.
                    let placed: Vec<([f32x8; 3], f64)> = fast.spheres[pj.spheres.clone()]
                        .iter()
                        .map(|b| (frames[pj.frame].point(&f32s(&b.centre)), b.radius))
                        .collect();
                    let mut touching = 0;
                    for a in &fast.spheres[pi.spheres.clone()] {
                        let ca = frames[pi.frame].point(&f32s(&a.centre));
                        for (cb, rb) in &placed {
                            let r = (a.radius + rb + self.margin + 2.0 * F32_SLACK) as f32;
                            touching |= within(&ca, cb, r);
                        }
                        if touching & over == over {
                            break;
                        }
                    }
                    open &= !(touching & over);
                    if open == 0 {
                        return 0;
                    }
                }
            }
        }
        open
    }
}

/// The lanes where `a` and `b` are within `r`.
#[inline]
fn within(a: &[f32x8; 3], b: &[f32x8; 3], r: f32) -> Mask {
    let d = [0, 1, 2].map(|k| a[k] - b[k]);
    let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    d2.simd_le(f32x8::splat(r * r)).to_bitmask()
}

/// Squared distance between the segments `a1`-`b1` and `a2`-`b2` in each lane (closest
/// points clamped to both segments, Ericson, Real-Time Collision Detection 5.1.9). Parallel
/// segments take the first one's start; either way the points lie on the segments, and f32
/// rounding moves the result by micrometres (callers pad for it).
fn segment_distance_squared(
    a1: &[f32x8; 3],
    b1: &[f32x8; 3],
    a2: &[f32x8; 3],
    b2: &[f32x8; 3],
) -> f32x8 {
    let dot = |u: &[f32x8; 3], v: &[f32x8; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let d1 = [0, 1, 2].map(|k| b1[k] - a1[k]);
    let d2 = [0, 1, 2].map(|k| b2[k] - a2[k]);
    let r = [0, 1, 2].map(|k| a1[k] - a2[k]);
    let (a, e, f) = (dot(&d1, &d1), dot(&d2, &d2), dot(&d2, &r));
    let (b, c) = (dot(&d1, &d2), dot(&d1, &r));
    let zero = f32x8::splat(0.0);
    let one = f32x8::splat(1.0);
    let tiny = f32x8::splat(1e-12);
    let unit = |v: f32x8| v.max(zero).min(one);
    let denom = a * e - b * b;
    let s0 = denom
        .simd_gt(tiny)
        .select(unit((b * f - c * e) / denom.max(tiny)), zero);
    let t0 = (b * s0 + f) / e.max(tiny);
    let below = t0.simd_lt(zero);
    let above = t0.simd_gt(one);
    let s = below.select(
        unit(-c / a.max(tiny)),
        above.select(unit((b - c) / a.max(tiny)), s0),
    );
    let t = unit(t0);
    let gap = [0, 1, 2].map(|k| (a1[k] + d1[k] * s) - (a2[k] + d2[k] * t));
    dot(&gap, &gap)
}

/// `qs` padded to [`LANES`] with its last state (an empty slice: the zero configuration).
fn fill(qs: &[Joints]) -> [Joints; LANES] {
    let last = qs.last().copied().unwrap_or([0.0; DOF]);
    std::array::from_fn(|l| qs.get(l).copied().unwrap_or(last))
}

/// The lanes set in `mask`, lowest first.
fn lanes_of(mask: Mask) -> impl Iterator<Item = usize> {
    (0..LANES).filter(move |l| mask & (1 << l) != 0)
}

/// A ball whose centre is known in every lane: its radius, and how far the lanes' centres
/// may lie from the pivot lane's.
#[derive(Debug, Clone, Copy)]
struct Ball {
    pivot: usize,
    spread: f64,
    radius: f64,
}

/// Most solids near one primitive the lanes test together (more: looked up lane by lane).
const MAX_NEAR: usize = 16;

/// An environment solid's oriented box in f32 for the lanes.
#[derive(Debug, Clone)]
pub(crate) struct Obb8 {
    box_from_world: [f32; 9],
    centre: [f32; 3],
    half: [f32; 3],
    /// The box's axes are the world's (racks, pallets, boxes): no rotation to apply.
    aligned: bool,
    /// Whether queries see it (kept with `EnvShape::enabled`).
    pub enabled: bool,
}

impl Obb8 {
    pub(crate) fn new(o: &Obb, enabled: bool) -> Obb8 {
        Obb8 {
            box_from_world: std::array::from_fn(|k| o.box_from_world[(k / 3, k % 3)] as f32),
            centre: f32s(&o.centre),
            half: f32s(&o.half),
            aligned: (o.box_from_world - nalgebra::Matrix3::identity())
                .abs()
                .max()
                == 0.0,
            enabled,
        }
    }

    /// The lanes whose point `p` is within `reach` of the box (exact point-to-box distance
    /// in f32; callers pad `reach` for the rounding).
    #[inline]
    fn within(&self, p: &[f32x8; 3], reach: f64) -> Mask {
        let d = [0, 1, 2].map(|k| p[k] - self.centre[k]);
        let r = &self.box_from_world;
        let zero = f32x8::splat(0.0);
        let mut d2 = zero;
        for row in 0..3 {
            let local = if self.aligned {
                d[row]
            } else {
                r[3 * row] * d[0] + r[3 * row + 1] * d[1] + r[3 * row + 2] * d[2]
            };
            let out = (local.abs() - self.half[row]).max(zero);
            d2 += out * out;
        }
        let reach = reach as f32;
        d2.simd_le(f32x8::splat(reach * reach)).to_bitmask()
    }
}
