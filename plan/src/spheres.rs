//! The collision model's fast stage: forward kinematics on rotation matrices, every robot
//! primitive as a set of spheres that holds it, and the environment as oriented boxes in a
//! uniform grid. It is conservative: a pair it clears is farther apart than the margin, so the
//! exact (parry) stage only sees the pairs it cannot clear, and the model's answers are the
//! exact model's answers.
//!
//! Capsules become chains of spheres along their segment (radius `sqrt(r^2 + (s/2)^2)` for
//! spacing `s` holds the capsule), balls themselves, cuboids and cylinders the spheres
//! circumscribing a grid of sub-boxes of their (bounding) box. Environment solids are tested
//! as their bounding oriented boxes (a cylinder's is its square prism); each grid cell lists
//! the solids whose world AABB, grown by the grid's reach (the largest robot sphere, or the
//! largest primitive up to 0.3 m for the whole-primitive test, plus the margin), reaches the
//! cell, with a lower bound on each one's distance from the cell, so a sphere looks up the one
//! cell of its centre. Solids larger than 20 m (the floor) are tested by every query.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use robots::{DOF, KinematicChain};
use wide::f32x8;

/// Frames the fast stage places primitives in: chain frames 0..=DOF, then the flange.
pub(crate) const FLANGE_FRAME: usize = DOF + 1;

/// Largest sphere radius over the spheres of capsules and balls, relative to the capsule's
/// radius (sets the spacing along a capsule: 1.1 gives about one sphere per radius).
pub(crate) const CAPSULE_OVERSHOOT: f64 = 1.1;

/// Cell edge of the environment grid (m).
const CELL: f64 = 0.1;

/// Most cells the grid may have; a larger scene gets coarser cells.
const MAX_CELLS: usize = 1 << 21;

/// An environment solid larger than this in any direction (m) is tested by every sphere
/// instead of going into the grid (the floor slab).
const GLOBAL_EXTENT: f64 = 20.0;

/// A rigid transform as a rotation matrix and a translation: cheaper to chain than a
/// unit quaternion, and what the sphere tests need.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
}

impl Frame {
    pub fn from_isometry(iso: &Isometry3<f64>) -> Frame {
        Frame {
            r: *iso.rotation.to_rotation_matrix().matrix(),
            t: iso.translation.vector,
        }
    }

    pub fn identity() -> Frame {
        Frame {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
        }
    }

    #[inline]
    pub fn mul(&self, other: &Frame) -> Frame {
        Frame {
            r: self.r * other.r,
            t: self.r * other.t + self.t,
        }
    }

    #[inline]
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.r * p + self.t
    }

    pub fn to_isometry(self) -> Isometry3<f64> {
        let rotation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.r));
        Isometry3::from_parts(Translation3::from(self.t), rotation)
    }
}

/// Forward kinematics to every chain frame and the flange, world frame folded in.
#[derive(Debug, Clone)]
pub(crate) struct Kinematics {
    world_from_base: Frame,
    origins: [Frame; DOF],
    axes: [Vector3<f64>; DOF],
    /// Joint axis is the frame's z (the common case): the rotation is two columns' mix.
    z_axis: [bool; DOF],
    flange_offset: Frame,
}

/// `world_from_frame` for frames 0..=DOF and the flange (index [`FLANGE_FRAME`]).
pub(crate) type Frames = [Frame; DOF + 2];

impl Kinematics {
    pub fn new(chain: &KinematicChain, world_from_base: &Isometry3<f64>) -> Kinematics {
        let axes = std::array::from_fn(|i| chain.joints[i].axis.into_inner());
        Kinematics {
            world_from_base: Frame::from_isometry(world_from_base),
            origins: std::array::from_fn(|i| Frame::from_isometry(&chain.joints[i].origin)),
            axes,
            z_axis: std::array::from_fn(|i| (axes[i] - Vector3::z()).norm() < 1e-12),
            flange_offset: Frame::from_isometry(&chain.flange_offset),
        }
    }

    #[inline]
    pub fn frames(&self, q: &[f64; DOF]) -> Frames {
        let mut out = [Frame::identity(); DOF + 2];
        out[0] = self.world_from_base;
        for i in 0..DOF {
            let o = out[i].mul(&self.origins[i]);
            let (s, c) = q[i].sin_cos();
            let r = if self.z_axis[i] {
                let (x, y) = (o.r.column(0), o.r.column(1));
                Matrix3::from_columns(&[x * c + y * s, y * c - x * s, o.r.column(2).into()])
            } else {
                o.r * rotation(&self.axes[i], s, c)
            };
            out[i + 1] = Frame { r, t: o.t };
        }
        out[FLANGE_FRAME] = out[DOF].mul(&self.flange_offset);
        out
    }
}

/// Configurations placed at once by [`Kinematics::frames8`]: one per f32 lane of `wide`'s
/// `f32x8` (two SSE registers on a baseline x86-64 build, one AVX register where enabled).
pub(crate) const LANES: usize = 8;

/// A rigid transform in [`LANES`] lanes, f32: the rotation row-major (`r[3 * row + col]`)
/// and the translation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame8 {
    pub r: [f32x8; 9],
    pub t: [f32x8; 3],
}

impl Frame8 {
    fn splat(f: &Frame) -> Frame8 {
        Frame8 {
            r: std::array::from_fn(|k| f32x8::splat(f.r[(k / 3, k % 3)] as f32)),
            t: std::array::from_fn(|k| f32x8::splat(f.t[k] as f32)),
        }
    }

    /// `self * other` for a transform `other` the same in every lane.
    #[inline]
    fn then(&self, other: &Frame32) -> Frame8 {
        let r = &self.r;
        let o = &other.r;
        Frame8 {
            r: std::array::from_fn(|k| {
                let (row, col) = (k / 3, k % 3);
                r[3 * row] * o[col] + r[3 * row + 1] * o[3 + col] + r[3 * row + 2] * o[6 + col]
            }),
            t: self.point(&other.t),
        }
    }

    /// The point `p` (the same in every lane) moved by each lane's transform.
    #[inline]
    pub fn point(&self, p: &[f32; 3]) -> [f32x8; 3] {
        let r = &self.r;
        std::array::from_fn(|row| {
            r[3 * row] * p[0] + r[3 * row + 1] * p[1] + r[3 * row + 2] * p[2] + self.t[row]
        })
    }

    /// The direction `v` (the same in every lane) turned by each lane's rotation.
    #[inline]
    pub fn turn(&self, v: &[f32; 3]) -> [f32x8; 3] {
        let r = &self.r;
        std::array::from_fn(|row| r[3 * row] * v[0] + r[3 * row + 1] * v[1] + r[3 * row + 2] * v[2])
    }
}

/// A constant transform in f32, row-major rotation.
#[derive(Debug, Clone, Copy)]
struct Frame32 {
    r: [f32; 9],
    t: [f32; 3],
}

impl Frame32 {
    fn new(f: &Frame) -> Frame32 {
        Frame32 {
            r: std::array::from_fn(|k| f.r[(k / 3, k % 3)] as f32),
            t: std::array::from_fn(|k| f.t[k] as f32),
        }
    }
}

/// `world_from_frame` in lanes for frames 0..=DOF and the flange.
pub(crate) type Frames8 = [Frame8; DOF + 2];

/// A vector of three f32 components.
pub(crate) fn f32s(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl Kinematics {
    /// [`Kinematics::frames`] for [`LANES`] configurations at once, in f32 (errors of a few
    /// micrometres over a 3 m arm: callers pad their bounds for it).
    pub fn frames8(&self, qs: &[[f64; DOF]; LANES]) -> Frames8 {
        let base = Frame8::splat(&self.world_from_base);
        let mut out = [base; DOF + 2];
        for i in 0..DOF {
            let o = out[i].then(&Frame32::new(&self.origins[i]));
            let (s, c) = f32x8::new(std::array::from_fn(|l| qs[l][i] as f32)).sin_cos();
            let r = if self.z_axis[i] {
                // Columns x, y turn about z: x' = x c + y s, y' = y c - x s.
                let mut r = o.r;
                for row in 0..3 {
                    let (x, y) = (o.r[3 * row], o.r[3 * row + 1]);
                    r[3 * row] = x * c + y * s;
                    r[3 * row + 1] = y * c - x * s;
                }
                r
            } else {
                let a = f32s(&self.axes[i]);
                let one_c = f32x8::splat(1.0) - c;
                // Rodrigues: c I + s [a]x + (1 - c) a a^T, per lane.
                let k = [0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0];
                let rot: [f32x8; 9] = std::array::from_fn(|m| {
                    let (row, col) = (m / 3, m % 3);
                    let eye = if row == col { c } else { f32x8::splat(0.0) };
                    eye + s * k[m] + one_c * (a[row] * a[col])
                });
                std::array::from_fn(|m| {
                    let (row, col) = (m / 3, m % 3);
                    o.r[3 * row] * rot[col]
                        + o.r[3 * row + 1] * rot[3 + col]
                        + o.r[3 * row + 2] * rot[6 + col]
                })
            };
            out[i + 1] = Frame8 { r, t: o.t };
        }
        out[FLANGE_FRAME] = out[DOF].then(&Frame32::new(&self.flange_offset));
        out
    }
}

/// Rotation by the angle of (sin, cos) about unit `a` (Rodrigues).
fn rotation(a: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let k = Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0);
    Matrix3::identity() * c + k * s + a * a.transpose() * (1.0 - c)
}

/// A sphere in its primitive's mount frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sphere {
    pub centre: Vector3<f64>,
    pub radius: f64,
}

/// Spheres whose union holds a capsule (segment `a`-`b` in the mount frame, radius `r`): one
/// per spacing `s` along it, each of radius `sqrt(r^2 + (s/2)^2)`, the ends included. A point
/// of the capsule's cylinder lies within `r` of the segment and within `s/2` of a centre along
/// it; a point of an end cap within `r` of an end.
pub(crate) fn capsule_spheres(a: Vector3<f64>, b: Vector3<f64>, r: f64) -> Vec<Sphere> {
    let length = (b - a).norm();
    let spacing = 2.0 * r * (CAPSULE_OVERSHOOT * CAPSULE_OVERSHOOT - 1.0).sqrt();
    let n = if spacing > 0.0 {
        ((length / spacing).ceil() as usize).max(1)
    } else {
        1
    };
    let step = length / n as f64;
    let radius = (r * r + step * step / 4.0).sqrt();
    (0..=n)
        .map(|i| Sphere {
            centre: a + (b - a) * (i as f64 / n as f64),
            radius,
        })
        .collect()
}

/// Spheres whose union holds a box (`mount_from_box`, half extents `h`): the box cut into a
/// grid of sub-boxes, each inside its circumscribed sphere, with cuts added along the longest
/// sub-box edge until every sphere's radius is at most `max_radius`.
pub(crate) fn box_spheres(mount_from_box: &Frame, h: Vector3<f64>, max_radius: f64) -> Vec<Sphere> {
    let mut n = [1usize; 3];
    let sub = |n: &[usize; 3], i: usize| h[i] / n[i] as f64;
    let radius = |n: &[usize; 3]| (0..3).map(|i| sub(n, i).powi(2)).sum::<f64>().sqrt();
    while radius(&n) > max_radius && n.iter().product::<usize>() < 4096 {
        let longest = (0..3)
            .max_by(|&i, &j| sub(&n, i).total_cmp(&sub(&n, j)))
            .unwrap_or(0);
        n[longest] += 1;
    }
    let r = radius(&n);
    let mut out = Vec::with_capacity(n.iter().product());
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let local = Vector3::new(
                    -h.x + sub(&n, 0) * (2 * i + 1) as f64,
                    -h.y + sub(&n, 1) * (2 * j + 1) as f64,
                    -h.z + sub(&n, 2) * (2 * k + 1) as f64,
                );
                out.push(Sphere {
                    centre: mount_from_box.point(&local),
                    radius: r,
                });
            }
        }
    }
    out
}

/// An environment solid as the fast stage sees it: its (bounding) oriented box.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Obb {
    /// `world_from_box` rotation, transposed (`box_from_world`).
    pub box_from_world: Matrix3<f64>,
    pub centre: Vector3<f64>,
    pub half: Vector3<f64>,
}

impl Obb {
    /// Whether the sphere (world centre, radius) is within `margin` of the box: exact
    /// point-to-box distance.
    #[inline]
    pub fn near_sphere(&self, c: &Vector3<f64>, radius: f64, margin: f64) -> bool {
        let p = self.box_from_world * (c - self.centre);
        let dx = (p.x.abs() - self.half.x).max(0.0);
        let dy = (p.y.abs() - self.half.y).max(0.0);
        let dz = (p.z.abs() - self.half.z).max(0.0);
        let reach = radius + margin;
        dx * dx + dy * dy + dz * dz <= reach * reach
    }

    /// Distance from the world point `c` to the box (0 inside).
    #[inline]
    pub fn distance_to_point(&self, c: &Vector3<f64>) -> f64 {
        let p = self.box_from_world * (c - self.centre);
        let dx = (p.x.abs() - self.half.x).max(0.0);
        let dy = (p.y.abs() - self.half.y).max(0.0);
        let dz = (p.z.abs() - self.half.z).max(0.0);
        (dx * dx + dy * dy + dz * dz).sqrt()
    }

    /// World AABB of the box.
    fn aabb(&self) -> (Vector3<f64>, Vector3<f64>) {
        let world_from_box = self.box_from_world.transpose();
        let e = world_from_box.abs() * self.half;
        (self.centre - e, self.centre + e)
    }
}

/// A box prepared for the grid's distance bounds.
struct Bound<'a> {
    obb: &'a Obb,
    /// The world AABB when the box's axes are the world's (most racks, pallets and boxes).
    aligned: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl Bound<'_> {
    fn new(obb: &Obb) -> Bound<'_> {
        let aligned = obb
            .box_from_world
            .iter()
            .all(|v| v.abs() < 1e-12 || (v.abs() - 1.0).abs() < 1e-12)
            .then(|| obb.aabb());
        Bound { obb, aligned }
    }

    /// A lower bound on the distance from any point of the world AABB `lo`-`hi` to the box:
    /// exact for an axis-aligned box, else the distance from the AABB's centre less its half
    /// diagonal.
    fn distance_to_aabb(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
        if let Some((a, b)) = &self.aligned {
            let gap = Vector3::from_fn(|i, _| (a[i] - hi[i]).max(lo[i] - b[i]).max(0.0));
            gap.norm()
        } else {
            let c = (lo + hi) / 2.0;
            (self.obb.distance_to_point(&c) - (hi - lo).norm() / 2.0).max(0.0)
        }
    }
}

/// The environment solids (by index into the model's list) per cell of a uniform grid, each
/// with a lower bound on its distance from any point of the cell.
#[derive(Debug, Clone, Default)]
pub(crate) struct Grid {
    origin: Vector3<f64>,
    cell: f64,
    inv_cell: f64,
    reach: f64,
    dims: [usize; 3],
    /// `dims` as f64 (the bounds test of every query would convert them otherwise).
    dims_f: [f64; 3],
    /// Per cell: where its solids lie in `items`, and the nearest of them (one load per query).
    cells: Vec<Cell>,
    items: Vec<Entry>,
    /// Solids every query tests (too large for the grid).
    global: Vec<Entry>,
    /// Which solids the grid was built with.
    pub included: Vec<bool>,
}

/// One cell of a [`Grid`]: `items[start..end]` are its solids, `nearest` the smallest of their
/// distance bounds (infinite when it has none).
#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    start: u32,
    end: u32,
    nearest: f32,
}

impl Cell {
    const EMPTY: Cell = Cell {
        start: 0,
        end: 0,
        nearest: f32::INFINITY,
    };
}

/// A solid listed in a cell: its index and a lower bound on its distance from the cell.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Entry {
    pub solid: u32,
    /// Rounded down to f32 (8-byte entries keep the lists in cache).
    pub distance: f32,
}

/// The largest f32 not above `v` (a lower bound stays one).
fn round_down(v: f64) -> f32 {
    let f = v as f32;
    if f as f64 > v { f.next_down() } else { f }
}

impl Grid {
    /// A grid over the solids `include` selects, where each cell lists every one that could be
    /// within `reach` of a point in it.
    pub fn build(solids: &[Obb], include: impl Fn(usize) -> bool, reach: f64) -> Grid {
        let mut global = Vec::new();
        let mut boxes = Vec::new();
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for (k, s) in solids.iter().enumerate().filter(|(k, _)| include(*k)) {
            let (a, b) = s.aabb();
            if (b - a).max() > GLOBAL_EXTENT || !(a.iter().chain(b.iter()).all(|v| v.is_finite())) {
                global.push(Entry {
                    solid: k as u32,
                    distance: 0.0,
                });
                continue;
            }
            let (ga, gb) = (a.add_scalar(-reach), b.add_scalar(reach));
            lo = lo.inf(&ga);
            hi = hi.sup(&gb);
            boxes.push((k, ga, gb));
        }
        let included = (0..solids.len()).map(&include).collect();
        if boxes.is_empty() {
            return Grid {
                global,
                included,
                cells: vec![Cell::EMPTY],
                dims: [1, 1, 1],
                dims_f: [1.0; 3],
                cell: CELL,
                inv_cell: 1.0 / CELL,
                reach,
                ..Grid::default()
            };
        }
        let extent = hi - lo;
        let mut cell = CELL;
        let dims = loop {
            let d = [0, 1, 2].map(|i| ((extent[i] / cell).ceil() as usize).max(1));
            if d.iter().product::<usize>() <= MAX_CELLS {
                break d;
            }
            cell *= 2.0;
        };
        let mut grid = Grid {
            origin: lo,
            cell,
            inv_cell: 1.0 / cell,
            reach,
            dims,
            dims_f: dims.map(|d| d as f64),
            global,
            included,
            ..Grid::default()
        };
        // Two passes: count, then fill (compressed rows).
        let n_cells = dims.iter().product::<usize>();
        let mut counts = vec![0u32; n_cells];
        let ranges: Vec<_> = boxes
            .iter()
            .map(|(k, a, b)| (*k, grid.cell_range(a), grid.cell_range(b)))
            .collect();
        for (_, a, b) in &ranges {
            grid.for_cells(a, b, |c, _| counts[c] += 1);
        }
        let mut offsets = vec![0u32; n_cells + 1];
        for c in 0..n_cells {
            offsets[c + 1] = offsets[c] + counts[c];
        }
        let mut fill = offsets.clone();
        let mut items = vec![
            Entry {
                solid: 0,
                distance: 0.0
            };
            offsets[n_cells] as usize
        ];
        let mut nearest = vec![f32::INFINITY; n_cells];
        for (k, a, b) in &ranges {
            let solid = Bound::new(&solids[*k]);
            grid.for_cells(a, b, |c, (cell_lo, cell_hi)| {
                let distance = round_down(solid.distance_to_aabb(&cell_lo, &cell_hi));
                items[fill[c] as usize] = Entry {
                    solid: *k as u32,
                    distance,
                };
                fill[c] += 1;
                nearest[c] = nearest[c].min(distance);
            });
        }
        grid.cells = (0..n_cells)
            .map(|c| Cell {
                start: offsets[c],
                end: offsets[c + 1],
                nearest: nearest[c],
            })
            .collect();
        grid.items = items;
        grid
    }

    fn cell_range(&self, p: &Vector3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|i| {
            let v = ((p[i] - self.origin[i]) / self.cell).floor();
            (v.max(0.0) as usize).min(self.dims[i] - 1)
        })
    }

    /// Call `f(cell index, (cell min, cell max))` for the cells from `a` to `b`.
    fn for_cells(
        &self,
        a: &[usize; 3],
        b: &[usize; 3],
        mut f: impl FnMut(usize, (Vector3<f64>, Vector3<f64>)),
    ) {
        for x in a[0]..=b[0] {
            for y in a[1]..=b[1] {
                for z in a[2]..=b[2] {
                    let lo = self.origin + Vector3::new(x as f64, y as f64, z as f64) * self.cell;
                    f(
                        (x * self.dims[1] + y) * self.dims[2] + z,
                        (lo, lo.add_scalar(self.cell)),
                    );
                }
            }
        }
    }

    /// The cell holding `p` (None outside the grid).
    #[inline]
    fn cell_of(&self, p: &Vector3<f64>) -> Option<usize> {
        let mut index = 0;
        for i in 0..3 {
            let v = (p[i] - self.origin[i]) * self.inv_cell;
            if !(v >= 0.0 && v < self.dims_f[i]) {
                return None;
            }
            // 0 <= v < dims <= MAX_CELLS: the u32 conversion is exact and, unlike one to
            // usize, a single instruction on x86-64 (this runs for every sphere of a check).
            index = index * self.dims[i] + v as u32 as usize;
        }
        Some(index)
    }

    /// The reach the grid was built for: every solid within it of a cell is listed there.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// The solids that may be within `reach` (at most [`Grid::reach`]) of `p`: the entries of
    /// its cell (a caller skips those whose distance bound exceeds `reach`; none outside the
    /// grid or when the cell's nearest is farther), then the global ones.
    #[inline]
    pub fn near(&self, p: &Vector3<f64>, reach: f32) -> (&[Entry], &[Entry]) {
        let cell = match self.cell_of(p) {
            Some(c) => {
                let cell = self.cells[c];
                if cell.nearest <= reach {
                    &self.items[cell.start as usize..cell.end as usize]
                } else {
                    &[]
                }
            }
            _ => &[],
        };
        (cell, &self.global)
    }

    /// A lower bound on the distance from `p` to the nearest solid listed in its cell
    /// (infinite outside the grid or for an empty cell: then every grid solid is farther than
    /// [`Grid::reach`]).
    #[inline]
    pub fn nearest(&self, p: &Vector3<f64>) -> f32 {
        self.cell_of(p)
            .map_or(f32::INFINITY, |c| self.cells[c].nearest)
    }

    /// The solids too large for the grid, which every query tests.
    pub fn global(&self) -> &[Entry] {
        &self.global
    }

    /// Whether no grid solid can be within `reach` (at most [`Grid::reach`]) of `p`: the
    /// coarse test of a primitive's bounding sphere. The global solids are not counted.
    #[inline]
    pub fn clear(&self, p: &Vector3<f64>, reach: f32) -> bool {
        self.cell_of(p)
            .is_none_or(|c| self.cells[c].nearest > reach)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn inside_any(p: &Vector3<f64>, spheres: &[Sphere]) -> bool {
        spheres
            .iter()
            .any(|s| (p - s.centre).norm() <= s.radius + 1e-12)
    }

    #[test]
    fn capsule_spheres_hold_the_capsule() {
        let (a, b, r) = (
            Vector3::new(0.1, -0.2, 0.0),
            Vector3::new(0.1, 0.3, 0.2),
            0.05,
        );
        let spheres = capsule_spheres(a, b, r);
        assert!(
            spheres
                .iter()
                .all(|s| s.radius <= r * CAPSULE_OVERSHOOT + 1e-12)
        );
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20_000 {
            let t: f64 = rng.random_range(0.0..=1.0);
            let dir = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if dir.norm() < 1e-6 {
                continue;
            }
            // A point on the capsule's surface (radius r about a point of the segment).
            let p = a + (b - a) * t + dir.normalize() * r;
            let d = {
                let ab = b - a;
                let u = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                (p - (a + ab * u)).norm()
            };
            if d <= r {
                assert!(inside_any(&p, &spheres), "{p:?}");
            }
        }
    }

    #[test]
    fn box_spheres_hold_the_box_and_keep_their_radius() {
        let frame = Frame::from_isometry(&Isometry3::new(
            Vector3::new(0.3, 0.0, 0.1),
            Vector3::new(0.2, -0.4, 0.9),
        ));
        let h = Vector3::new(0.2, 0.15, 0.04);
        let spheres = box_spheres(&frame, h, 0.06);
        assert!(spheres.iter().all(|s| s.radius <= 0.06));
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..20_000 {
            let local = Vector3::new(
                rng.random_range(-h.x..=h.x),
                rng.random_range(-h.y..=h.y),
                rng.random_range(-h.z..=h.z),
            );
            assert!(inside_any(&frame.point(&local), &spheres));
        }
    }

    #[test]
    fn grid_lists_every_box_within_reach_of_a_cell() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let solids: Vec<Obb> = (0..40)
            .map(|_| {
                let iso = Isometry3::new(
                    Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.0..2.0),
                    ),
                    Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ),
                );
                Obb {
                    box_from_world: iso.rotation.to_rotation_matrix().matrix().transpose(),
                    centre: iso.translation.vector,
                    half: Vector3::new(
                        rng.random_range(0.01..0.3),
                        rng.random_range(0.01..0.3),
                        rng.random_range(0.01..0.3),
                    ),
                }
            })
            .collect();
        let (radius, margin) = (0.08, 0.01);
        let grid = Grid::build(&solids, |_| true, radius + margin);
        for _ in 0..20_000 {
            let p = Vector3::new(
                rng.random_range(-1.6..1.6),
                rng.random_range(-1.6..1.6),
                rng.random_range(-0.6..2.6),
            );
            let (cell, global) = grid.near(&p, (radius + margin) as f32);
            for (k, s) in solids.iter().enumerate() {
                if s.near_sphere(&p, radius, margin) {
                    let listed = cell
                        .iter()
                        .chain(global)
                        .any(|e| e.solid == k as u32 && e.distance as f64 <= radius + margin);
                    assert!(listed, "{k} at {p:?}");
                }
            }
        }
    }

    #[test]
    fn matrix_kinematics_match_the_chain() {
        let robot = robots::RobotModel::load(world::RobotModelId::Ur10).unwrap();
        let base = Isometry3::new(Vector3::new(0.4, -1.0, 0.7), Vector3::new(0.0, 0.0, 0.5));
        let fk = Kinematics::new(&robot.chain, &base);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..100 {
            let q: [f64; DOF] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
            let frames = fk.frames(&q);
            let chain = robot.chain.frames(&q);
            for (frame, base_from_frame) in frames.iter().zip(&chain.base_from_frame) {
                let want = base * base_from_frame;
                let got = frame.to_isometry();
                assert!((want.translation.vector - got.translation.vector).norm() < 1e-12);
                assert!(want.rotation.angle_to(&got.rotation) < 1e-9);
            }
            let want = base * chain.base_from_flange;
            assert!((frames[FLANGE_FRAME].t - want.translation.vector).norm() < 1e-12);
        }
    }
}
