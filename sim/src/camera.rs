//! The twin's depth camera: a stereo depth camera (Intel RealSense D435 or Luxonis OAK-D Pro)
//! on the gripper plate or fixed in the cell, rendering the depth of the twin's colliders.
//!
//! Depth comes from z-buffering every enabled collider's surface (cuboids exactly; cylinders,
//! capsules and balls as 24-sided prisms and spheres), which gives for each pixel centre what a
//! ray cast against the colliders gives (a test checks that against parry's ray casts), at a
//! few milliseconds per frame. Then what a stereo camera does to it, seeded:
//! - axial noise growing with the square of the distance, as stereo matching gives:
//!   sigma(z) = z^2 * subpixel / (fx * baseline) (Intel, "Tuning depth cameras for best
//!   performance", the RMS error formula);
//! - no depth where the right imager cannot see the point (the occlusion band beside a near
//!   object's edge), at grazing angles (beyond 80 deg of incidence), on the one-pixel band of a
//!   depth discontinuity (mixed pixels), and outside the camera's range;
//! - depth quantised to the stream's unit (1 mm).

use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rapier3d::prelude::ColliderSet;

use robots::{DepthFrame, DepthIntrinsics};

use crate::convert::{to_iso, to_vector3};

/// A depth camera's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraProfile {
    /// Name.
    pub name: &'static str,
    /// Depth stream width (px).
    pub width: u32,
    /// Depth stream height (px).
    pub height: u32,
    /// Horizontal field of view (rad).
    pub hfov: f64,
    /// Vertical field of view (rad).
    pub vfov: f64,
    /// Stereo baseline (m); the right imager sits this far along the optical frame's x.
    pub baseline: f64,
    /// RMS disparity error (px).
    pub subpixel: f64,
    /// Nearest depth it gives (m).
    pub min_depth: f64,
    /// Farthest depth it gives (m).
    pub max_depth: f64,
    /// Metres per depth unit.
    pub depth_scale: f64,
}

impl CameraProfile {
    /// Intel RealSense D435 at 848 x 480 (Intel RealSense D400 Series Product Family
    /// Datasheet: depth field of view 87 x 58 deg, 50 mm baseline, min-Z 0.28 m at full
    /// resolution, ideal range 0.3-3 m; subpixel 0.08 px from Intel's depth-tuning paper).
    pub const D435: CameraProfile = CameraProfile {
        name: "D435",
        width: 848,
        height: 480,
        hfov: 87.0 * std::f64::consts::PI / 180.0,
        vfov: 58.0 * std::f64::consts::PI / 180.0,
        baseline: 0.050,
        subpixel: 0.08,
        min_depth: 0.28,
        max_depth: 3.0,
        depth_scale: 0.001,
    };

    /// Luxonis OAK-D Pro at 640 x 400 (Luxonis hardware docs: OV9282 stereo pair, 80 x 55 deg
    /// HFOV x VFOV, 75 mm baseline, ideal range 0.7-12 m, minimum about 0.35 m at 400P without
    /// extended disparity); subpixel 0.1 px (an estimate: its subpixel mode at 3 bits).
    pub const OAK_D_PRO: CameraProfile = CameraProfile {
        name: "OAK-D Pro",
        width: 640,
        height: 400,
        hfov: 80.0 * std::f64::consts::PI / 180.0,
        vfov: 55.0 * std::f64::consts::PI / 180.0,
        baseline: 0.075,
        subpixel: 0.1,
        min_depth: 0.35,
        max_depth: 12.0,
        depth_scale: 0.001,
    };

    /// The profile of a scenario's camera model.
    pub fn of(model: world::CameraModel) -> CameraProfile {
        match model {
            world::CameraModel::D435 => CameraProfile::D435,
            world::CameraModel::OakDPro => CameraProfile::OAK_D_PRO,
        }
    }

    /// A profile by name: `d435` or `oak-d-pro` (case-insensitive).
    pub fn by_name(name: &str) -> Option<CameraProfile> {
        match name.to_ascii_lowercase().as_str() {
            "d435" => Some(CameraProfile::D435),
            "oak-d-pro" | "oakdpro" | "oak-d" => Some(CameraProfile::OAK_D_PRO),
            _ => None,
        }
    }

    /// Its pinhole intrinsics (principal point at the image centre).
    pub fn intrinsics(&self) -> DepthIntrinsics {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        DepthIntrinsics {
            width: self.width,
            height: self.height,
            fx: w / 2.0 / (self.hfov / 2.0).tan(),
            fy: h / 2.0 / (self.vfov / 2.0).tan(),
            ppx: (w - 1.0) / 2.0,
            ppy: (h - 1.0) / 2.0,
            depth_scale: self.depth_scale,
        }
    }

    /// RMS axial error at depth z (m).
    pub fn depth_sigma(&self, z: f64) -> f64 {
        z * z * self.subpixel / (self.intrinsics().fx * self.baseline)
    }
}

/// Where the camera is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraMount {
    /// On the gripper: `flange_from_camera` (optical frame).
    Flange(Isometry3<f64>),
    /// Fixed in the cell: `world_from_camera`.
    Fixed(Isometry3<f64>),
}

impl CameraMount {
    /// On the gripper plate beside the cups, looking along the tool, as the eye-in-hand camera
    /// of the thesis' prototype (`world::CameraConfig::EYE_IN_HAND_POSE`).
    pub fn gripper_default() -> CameraMount {
        CameraMount::Flange(world::CameraConfig::EYE_IN_HAND_POSE.isometry())
    }

    /// The mount a scenario's `[camera]` names (a fixed camera without a pose stands at the
    /// world origin; validation refuses it).
    pub fn of(config: &world::CameraConfig) -> CameraMount {
        let pose = config.pose.unwrap_or_default().isometry();
        match config.mount {
            world::CameraMountKind::Flange => CameraMount::Flange(pose),
            world::CameraMountKind::Fixed => CameraMount::Fixed(pose),
        }
    }
}

/// Incidence angle beyond which stereo matching finds no depth (rad).
const GRAZING: f64 = 80.0 * std::f64::consts::PI / 180.0;
/// Relative depth step between neighbours that marks a discontinuity (mixed pixels).
const DISCONTINUITY: f64 = 0.05;
/// Nearest distance rendered at all (m): geometry closer is clipped.
const NEAR_CLIP: f64 = 0.02;

/// A camera of the twin.
#[derive(Debug, Clone)]
pub struct TwinCamera {
    /// Figures.
    pub profile: CameraProfile,
    /// Mount.
    pub mount: CameraMount,
    rng: ChaCha8Rng,
}

/// What the renderer leaves per pixel before the sensor model.
#[derive(Debug, Clone)]
pub struct RenderedDepth {
    /// Depth along the optical axis (m); infinite where nothing was hit.
    pub z: Vec<f32>,
    /// Cosine of the incidence angle of what was hit.
    pub cos_incidence: Vec<f32>,
}

impl TwinCamera {
    /// A camera with these figures on this mount; `seed` drives its noise.
    pub fn new(profile: CameraProfile, mount: CameraMount, seed: u64) -> TwinCamera {
        TwinCamera {
            profile,
            mount,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x00ca_3e7a),
        }
    }

    /// `world_from_camera` for the flange at `world_from_flange`.
    pub fn world_from_camera(&self, world_from_flange: &Isometry3<f64>) -> Isometry3<f64> {
        match self.mount {
            CameraMount::Flange(flange_from_camera) => world_from_flange * flange_from_camera,
            CameraMount::Fixed(world_from_camera) => world_from_camera,
        }
    }

    /// The exact depth of every enabled collider, seen from `world_from_camera`.
    pub fn render(
        &self,
        colliders: &ColliderSet,
        world_from_camera: &Isometry3<f64>,
    ) -> RenderedDepth {
        let k = self.profile.intrinsics();
        let mut r = Raster::new(k);
        let camera_from_world = world_from_camera.inverse();
        for (_, c) in colliders.iter() {
            if !c.is_enabled() {
                continue;
            }
            let camera_from_shape = camera_from_world * to_iso(c.position());
            let tris = triangles(c.shape());
            if tris.is_empty() {
                continue;
            }
            // The shape's centre and radius: shapes wholly behind the camera or outside the
            // view are skipped; the centre orients the faces for back-face culling (every
            // shape here is convex and closed).
            let n = (tris.len() * 3) as f64;
            let centre_local = tris
                .iter()
                .flatten()
                .map(|p| p.coords)
                .sum::<Vector3<f64>>()
                / n;
            let radius = tris
                .iter()
                .flatten()
                .map(|p| (p.coords - centre_local).norm())
                .fold(0.0, f64::max);
            let centre = camera_from_shape * Point3::from(centre_local);
            if !r.may_see(&centre, radius) {
                continue;
            }
            for tri in tris {
                r.triangle(tri.map(|p| camera_from_shape * p), &centre);
            }
        }
        r.finish()
    }

    /// A frame as the camera gives it from `rendered`: noise, dropouts, quantisation.
    pub fn sense(&mut self, rendered: &RenderedDepth, time_ns: u64) -> DepthFrame {
        let p = self.profile;
        let k = p.intrinsics();
        let (w, h) = (p.width as usize, p.height as usize);
        let z = &rendered.z;
        let mut valid: Vec<bool> = (0..w * h)
            .map(|i| {
                let zi = f64::from(z[i]);
                zi.is_finite()
                    && zi >= p.min_depth
                    && zi <= p.max_depth
                    && f64::from(rendered.cos_incidence[i]) > GRAZING.cos()
            })
            .collect();
        for v in 0..h {
            let row = &z[v * w..(v + 1) * w];
            // Occlusion from the right imager: pixel u is hidden where a nearer point to its
            // right lands on the same or an earlier column there (u - disparity).
            let mut min_right = f64::INFINITY;
            for u in (0..w).rev() {
                let zu = f64::from(row[u]);
                if !zu.is_finite() {
                    continue;
                }
                let x_right = u as f64 - k.fx * p.baseline / zu;
                if x_right >= min_right - 0.5 {
                    valid[v * w + u] = false;
                }
                min_right = min_right.min(x_right);
            }
            // Mixed pixels on a depth discontinuity.
            for u in 0..w.saturating_sub(1) {
                let (a, b) = (f64::from(row[u]), f64::from(row[u + 1]));
                if (a.is_finite() != b.is_finite())
                    || (a.is_finite() && (a - b).abs() > DISCONTINUITY * a.min(b))
                {
                    let far = if a > b || !a.is_finite() { u } else { u + 1 };
                    valid[v * w + far] = false;
                }
            }
        }
        let unit = p.depth_scale;
        let gain = p.subpixel / (k.fx * p.baseline);
        let depth = (0..w * h)
            .map(|i| {
                if !valid[i] {
                    return 0;
                }
                let zi = f64::from(z[i]);
                let n: f64 = StandardNormal.sample(&mut self.rng);
                let noisy = zi + zi * zi * gain * n;
                let units = (noisy / unit).round();
                if units < 1.0 || units > f64::from(u16::MAX) {
                    0
                } else {
                    units as u16
                }
            })
            .collect();
        DepthFrame {
            time_ns,
            intrinsics: k,
            depth,
            base_from_camera: None,
        }
    }
}

/// The surface of a collider shape as triangles in its own frame.
fn triangles(shape: &dyn rapier3d::parry::shape::Shape) -> Vec<[Point3<f64>; 3]> {
    let cuboid = |h: Vector3<f64>| {
        let c = |x: f64, y: f64, z: f64| Point3::new(x * h.x, y * h.y, z * h.z);
        let v = [
            c(-1., -1., -1.),
            c(1., -1., -1.),
            c(1., 1., -1.),
            c(-1., 1., -1.),
            c(-1., -1., 1.),
            c(1., -1., 1.),
            c(1., 1., 1.),
            c(-1., 1., 1.),
        ];
        const FACES: [[usize; 4]; 6] = [
            [0, 3, 2, 1],
            [4, 5, 6, 7],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [1, 2, 6, 5],
            [0, 4, 7, 3],
        ];
        FACES
            .iter()
            .flat_map(|f| [[v[f[0]], v[f[1]], v[f[2]]], [v[f[0]], v[f[2]], v[f[3]]]])
            .collect()
    };
    if let Some(c) = shape.as_cuboid() {
        return cuboid(to_vector3(c.half_extents));
    }
    if let Some(c) = shape.as_round_cuboid() {
        let r = f64::from(c.border_radius);
        return cuboid(to_vector3(c.inner_shape.half_extents) + Vector3::repeat(r));
    }
    if let Some(c) = shape.as_cylinder() {
        let h = f64::from(c.half_height);
        return prism(
            Point3::new(0.0, -h, 0.0),
            Point3::new(0.0, h, 0.0),
            f64::from(c.radius),
        );
    }
    if let Some(c) = shape.as_capsule() {
        let (a, b) = (to_vector3(c.segment.a), to_vector3(c.segment.b));
        let r = f64::from(c.radius);
        let axis = (b - a).try_normalize(1e-9).unwrap_or(Vector3::z());
        return prism((a - axis * r).into(), (b + axis * r).into(), r);
    }
    if let Some(b) = shape.as_ball() {
        return sphere(f64::from(b.radius));
    }
    Vec::new()
}

const SIDES: usize = 24;

/// A closed prism of radius `r` from `a` to `b` (a cylinder's stand-in).
fn prism(a: Point3<f64>, b: Point3<f64>, r: f64) -> Vec<[Point3<f64>; 3]> {
    let axis = (b - a).normalize();
    let u = axis
        .cross(&if axis.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let v = axis.cross(&u);
    let rim = |c: Point3<f64>, k: usize| {
        let t = k as f64 / SIDES as f64 * std::f64::consts::TAU;
        c + (u * t.cos() + v * t.sin()) * r
    };
    let mut out = Vec::with_capacity(SIDES * 4);
    for k in 0..SIDES {
        let (a0, a1, b0, b1) = (rim(a, k), rim(a, k + 1), rim(b, k), rim(b, k + 1));
        out.push([a0, a1, b1]);
        out.push([a0, b1, b0]);
        out.push([a, a1, a0]);
        out.push([b, b0, b1]);
    }
    out
}

/// A sphere of radius `r` as a latitude-longitude mesh.
fn sphere(r: f64) -> Vec<[Point3<f64>; 3]> {
    let (rings, sides) = (8, 12);
    let p = |i: usize, j: usize| {
        let th = i as f64 / rings as f64 * std::f64::consts::PI;
        let ph = j as f64 / sides as f64 * std::f64::consts::TAU;
        Point3::new(
            r * th.sin() * ph.cos(),
            r * th.sin() * ph.sin(),
            r * th.cos(),
        )
    };
    let mut out = Vec::new();
    for i in 0..rings {
        for j in 0..sides {
            out.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            out.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    out
}

/// A z-buffer in the camera's image.
struct Raster {
    k: DepthIntrinsics,
    z: Vec<f32>,
    /// Per pixel, the index of the drawn triangle's normal in `normals`.
    face: Vec<u32>,
    normals: Vec<Vector3<f64>>,
    /// Half-angle tangents of the view (x, y), for culling.
    tan: (f64, f64),
}

impl Raster {
    fn new(k: DepthIntrinsics) -> Raster {
        let n = (k.width * k.height) as usize;
        Raster {
            k,
            z: vec![f32::INFINITY; n],
            face: vec![0; n],
            normals: vec![Vector3::z()],
            tan: (
                (f64::from(k.width) / 2.0 + 1.0) / k.fx,
                (f64::from(k.height) / 2.0 + 1.0) / k.fy,
            ),
        }
    }

    /// Whether a sphere (optical frame) may show in the image.
    fn may_see(&self, c: &Point3<f64>, r: f64) -> bool {
        if c.z + r < NEAR_CLIP {
            return false;
        }
        // Outside one of the four side planes of the view frustum.
        let side = |t: f64, x: f64| (x.abs() - t * c.z) / (1.0 + t * t).sqrt() <= r;
        side(self.tan.0, c.x) && side(self.tan.1, c.y)
    }

    fn finish(self) -> RenderedDepth {
        let k = self.k;
        let w = k.width as usize;
        // The pixel's ray (x_u, y_v, 1) before normalising, by column and by row.
        let xs: Vec<f64> = (0..k.width)
            .map(|u| (f64::from(u) - k.ppx) / k.fx)
            .collect();
        let ys: Vec<f64> = (0..k.height)
            .map(|v| (f64::from(v) - k.ppy) / k.fy)
            .collect();
        let cos_incidence = (0..self.z.len())
            .map(|i| {
                if !self.z[i].is_finite() {
                    return 0.0;
                }
                let (x, y) = (xs[i % w], ys[i / w]);
                let n = &self.normals[self.face[i] as usize];
                ((n.x * x + n.y * y + n.z).abs() / (x * x + y * y + 1.0).sqrt()) as f32
            })
            .collect();
        RenderedDepth {
            z: self.z,
            cos_incidence,
        }
    }

    /// Draw one triangle (optical frame) of a convex shape centred at `centre`, clipped at
    /// the near plane; a face turned away from the camera is skipped.
    fn triangle(&mut self, t: [Point3<f64>; 3], centre: &Point3<f64>) {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
        let Some(mut n) = n.try_normalize(1e-15) else {
            return;
        };
        let mid = (t[0].coords + t[1].coords + t[2].coords) / 3.0;
        if n.dot(&(mid - centre.coords)) < 0.0 {
            n = -n;
        }
        // Outward normal pointing away from the camera (at the origin): a back face.
        if n.dot(&mid) > 0.0 {
            return;
        }
        // Clip against z >= NEAR_CLIP (Sutherland-Hodgman): up to 4 vertices.
        let mut poly: [Point3<f64>; 4] = [Point3::origin(); 4];
        let mut len = 0;
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            let (ina, inb) = (a.z >= NEAR_CLIP, b.z >= NEAR_CLIP);
            if ina {
                poly[len] = a;
                len += 1;
            }
            if ina != inb {
                let s = (NEAR_CLIP - a.z) / (b.z - a.z);
                poly[len] = a + (b - a) * s;
                len += 1;
            }
        }
        if len < 3 {
            return;
        }
        let face = self.normals.len() as u32;
        self.normals.push(n);
        for i in 1..len - 1 {
            self.clipped(&[poly[0], poly[i], poly[i + 1]], face);
        }
    }

    fn clipped(&mut self, t: &[Point3<f64>; 3], face: u32) {
        let k = self.k;
        let s: [(f64, f64); 3] = std::array::from_fn(|i| k.project(&t[i]));
        let inv_z: [f64; 3] = std::array::from_fn(|i| 1.0 / t[i].z);
        let area = (s[1].0 - s[0].0) * (s[2].1 - s[0].1) - (s[2].0 - s[0].0) * (s[1].1 - s[0].1);
        if area.abs() < 1e-12 {
            return;
        }
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        let lo = |a: f64, b: f64, c: f64| a.min(b).min(c).floor().max(0.0);
        let hi = |a: f64, b: f64, c: f64, m: f64| a.max(b).max(c).ceil().min(m - 1.0);
        let (u0, u1) = (lo(s[0].0, s[1].0, s[2].0), hi(s[0].0, s[1].0, s[2].0, w));
        let (v0, v1) = (lo(s[0].1, s[1].1, s[2].1), hi(s[0].1, s[1].1, s[2].1, h));
        if u0 > u1 || v0 > v1 {
            return;
        }
        // Barycentrics as affine functions of the pixel: w_k(u, v) = a_k u + b_k v + c_k.
        let inv_area = 1.0 / area;
        let coeff = |a: (f64, f64), b: (f64, f64)| {
            // edge(a, b, p) = (b.x - a.x)(p.y - a.y) - (b.y - a.y)(p.x - a.x)
            let cu = -(b.1 - a.1) * inv_area;
            let cv = (b.0 - a.0) * inv_area;
            let c0 = ((b.1 - a.1) * a.0 - (b.0 - a.0) * a.1) * inv_area;
            (cu, cv, c0)
        };
        let e0 = coeff(s[1], s[2]);
        let e1 = coeff(s[2], s[0]);
        // w2 = 1 - w0 - w1.
        let e2 = (-e0.0 - e1.0, -e0.1 - e1.1, 1.0 - e0.2 - e1.2);
        let width = k.width as usize;
        for v in v0 as usize..=v1 as usize {
            let vf = v as f64;
            // The row's span: every w_k = a u + b >= 0 bounds u from one side.
            let (mut lo, mut hi) = (u0, u1);
            for e in [e0, e1, e2] {
                let b = e.1 * vf + e.2;
                if e.0.abs() < 1e-15 {
                    if b < 0.0 {
                        lo = f64::INFINITY;
                    }
                } else if e.0 > 0.0 {
                    lo = lo.max((-b / e.0).ceil());
                } else {
                    hi = hi.min((-b / e.0).floor());
                }
            }
            if lo > hi {
                continue;
            }
            let row = v * width;
            for u in lo as usize..=hi as usize {
                let uf = u as f64;
                let w0 = e0.0 * uf + e0.1 * vf + e0.2;
                let w1 = e1.0 * uf + e1.1 * vf + e1.2;
                let w2 = 1.0 - w0 - w1;
                // The span's ends are rounded: keep the exact test.
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                // 1/z is linear in the image for a planar triangle.
                let z = (1.0 / (w0 * inv_z[0] + w1 * inv_z[1] + w2 * inv_z[2])) as f32;
                let i = row + u;
                if z < self.z[i] {
                    self.z[i] = z;
                    self.face[i] = face;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::to_pose;
    use rapier3d::parry::query::Ray;
    use rapier3d::prelude::ColliderBuilder;

    /// A floor 1.2 m below a camera looking straight down, a box on it, a lying cylinder.
    fn scene() -> (ColliderSet, Isometry3<f64>) {
        let mut set = ColliderSet::new();
        set.insert(
            ColliderBuilder::cuboid(2.0, 2.0, 0.05)
                .translation(rapier3d::math::Vector::new(0.0, 0.0, -0.05)),
        );
        set.insert(
            ColliderBuilder::round_cuboid(0.15, 0.1, 0.16, 0.004).position(to_pose(
                &Isometry3::new(Vector3::new(0.1, 0.05, 0.164), Vector3::z() * 0.3),
            )),
        );
        set.insert(
            ColliderBuilder::cylinder(0.2, 0.05).position(to_pose(&Isometry3::new(
                Vector3::new(-0.3, -0.2, 0.05),
                Vector3::x() * 0.4,
            ))),
        );
        // Optical z down: turned pi about x.
        let world_from_camera = Isometry3::new(
            Vector3::new(0.0, 0.0, 1.2),
            Vector3::x() * std::f64::consts::PI,
        );
        (set, world_from_camera)
    }

    #[test]
    fn rendered_depth_is_what_ray_casts_against_the_colliders_give() {
        let (set, world_from_camera) = scene();
        let cam = TwinCamera::new(
            CameraProfile::D435,
            CameraMount::Fixed(world_from_camera),
            1,
        );
        let r = cam.render(&set, &world_from_camera);
        let k = cam.profile.intrinsics();
        let mut compared = 0;
        for v in (3..k.height - 3).step_by(7) {
            for u in (3..k.width - 3).step_by(7) {
                let dir = k.ray(f64::from(u), f64::from(v));
                let origin = world_from_camera.translation.vector;
                let dir_w = world_from_camera.rotation * dir;
                let ray = Ray::new(
                    crate::convert::to_vector(&origin),
                    crate::convert::to_vector(&dir_w),
                );
                let toi = set
                    .iter()
                    .filter_map(|(_, c)| c.shape().cast_ray(c.position(), &ray, 10.0, true))
                    .fold(f32::INFINITY, f32::min);
                let expected = f64::from(toi) * dir.z;
                let at = |u: u32, v: u32| f64::from(r.z[(v * k.width + u) as usize]);
                let got = at(u, v);
                // Silhouettes: where the stand-in shapes' outlines differ from the exact ones.
                let edge = [(u - 2, v), (u + 2, v), (u, v - 2), (u, v + 2)]
                    .iter()
                    .any(|&(a, b)| (at(a, b) - got).abs() > 0.005);
                if edge {
                    continue;
                }
                // The prism stands in for the cylinder, and the box's 4 mm rounding is square:
                // both differ from the exact shape by millimetres at most, away from edges.
                let tol = if (got - 1.2).abs() > 1e-3 {
                    0.006
                } else {
                    1e-4
                };
                assert!(
                    (got - expected).abs() < tol,
                    "pixel ({u}, {v}): rendered {got} m, ray cast {expected} m"
                );
                compared += usize::from((got - expected).abs() < tol);
            }
        }
        assert!(compared > 7000, "{compared} pixels agree");
    }

    #[test]
    fn noise_grows_as_the_datasheet_error_model_and_edges_drop_out() {
        let (set, world_from_camera) = scene();
        let mut cam = TwinCamera::new(
            CameraProfile::D435,
            CameraMount::Fixed(world_from_camera),
            7,
        );
        let r = cam.render(&set, &world_from_camera);
        let frame = cam.sense(&r, 0);
        let k = frame.intrinsics;
        // Floor pixels (1.2 m): RMS error against the exact depth.
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..r.z.len() {
            let z = f64::from(r.z[i]);
            if (z - 1.2).abs() < 1e-3 && frame.depth[i] != 0 {
                let e = f64::from(frame.depth[i]) * k.depth_scale - z;
                sum += e * e;
                n += 1;
            }
        }
        let rms = (sum / n as f64).sqrt();
        let sigma = cam.profile.depth_sigma(1.2);
        // Quantisation to 1 mm adds 1/sqrt(12) mm in quadrature.
        let expected = (sigma * sigma + 1e-6 / 12.0).sqrt();
        assert!(
            (rms - expected).abs() < 0.1 * expected,
            "{rms} against {expected}"
        );
        // Some pixels beside the box's edges have no depth (occlusion and mixed pixels).
        assert!(
            frame.fill() > 0.9 && frame.fill() < 0.999,
            "{}",
            frame.fill()
        );
        // Same seed, same frame.
        let mut again = TwinCamera::new(
            CameraProfile::D435,
            CameraMount::Fixed(world_from_camera),
            7,
        );
        assert_eq!(again.sense(&r, 0).depth, frame.depth);
    }

    #[test]
    fn profiles_give_their_fields_of_view() {
        for p in [CameraProfile::D435, CameraProfile::OAK_D_PRO] {
            let k = p.intrinsics();
            let h = 2.0 * (f64::from(p.width) / 2.0 / k.fx).atan();
            assert!((h - p.hfov).abs() < 1e-12, "{}", p.name);
        }
        assert_eq!(CameraProfile::by_name("D435"), Some(CameraProfile::D435));
        assert!(CameraProfile::by_name("kinect").is_none());
    }
}
