//! Box detection in one depth frame: the poses and sizes of the boxes whose top faces the
//! camera sees whole, each with a fit residual and a top grasp.
//!
//! The method follows the plane-then-rectangle pipeline of Monica, Aleotti and Rizzini (IRC
//! 2020, parcel boxes in 3D point clouds for pallet unloading) as far as its outline goes:
//! 1. deproject the valid pixels; "up" is the base frame's z when the camera's pose is known,
//!    else the mean of the camera-facing normals;
//! 2. grow regions on the pixel grid of pixels at one height along up (each within 4 sigma
//!    of a D435's depth noise of the region's mean, and within 15 mm of its neighbour);
//! 3. per region of at least [`DetectOptions::min_pixels`] pixels that does not touch the
//!    image border (a face seen whole): a least-squares plane (its RMS distance is the
//!    residual; a plane tilted more than 10 deg from up is no top face), then the
//!    minimum-area rectangle of the points in that plane (rotating calipers on their convex
//!    hull);
//! 5. with a known footprint, keep the rectangles within `footprint_tolerance` of it (either
//!    way round).
//!
//! Everything is in the camera's optical frame (z forward, x right, y down).

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};

use robots::{DepthFrame, DepthIntrinsics};

/// Settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectOptions {
    /// The boxes' footprint (length >= width, m), when known.
    pub footprint: Option<[f64; 2]>,
    /// Relative size difference from the footprint still accepted.
    pub footprint_tolerance: f64,
    /// Smallest region taken for a face (px).
    pub min_pixels: usize,
    /// Largest angle between a pixel's normal and up (rad).
    pub max_tilt: f64,
    /// Largest height step between neighbours of one face (m).
    pub max_step: f64,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            footprint: None,
            footprint_tolerance: 0.2,
            min_pixels: 300,
            max_tilt: 10f64.to_radians(),
            max_step: 0.015,
        }
    }
}

/// One detected box.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectedBox {
    /// `camera_from_top`: the centre of the top face, x along its length, z the face's normal
    /// towards the camera.
    pub camera_from_top: Isometry3<f64>,
    /// Length and width of the face (m), length first.
    pub size: [f64; 2],
    /// RMS distance of the face's points from its plane (m).
    pub residual_m: f64,
    /// Pixels of the face.
    pub pixels: usize,
}

impl DetectedBox {
    /// A top grasp of the box: the TCP on the face's centre, its z into the box.
    pub fn camera_from_grasp_tcp(&self) -> Isometry3<f64> {
        self.camera_from_top
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    }
}

/// The boxes in `frame` (camera frame), nearest first.
pub fn detect_boxes(frame: &DepthFrame, opts: &DetectOptions) -> Vec<DetectedBox> {
    let k = frame.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    if frame.depth.len() != w * h {
        return Vec::new();
    }
    // Per pixel: the ray's x and y at unit depth, the depth (NaN: none).
    let xs: Vec<f64> = (0..w).map(|u| (u as f64 - k.ppx) / k.fx).collect();
    let ys: Vec<f64> = (0..h).map(|v| (v as f64 - k.ppy) / k.fy).collect();
    let z: Vec<f64> = frame
        .depth
        .iter()
        .map(|d| {
            if *d == 0 {
                f64::NAN
            } else {
                f64::from(*d) * k.depth_scale
            }
        })
        .collect();
    let point = |i: usize| Vector3::new(xs[i % w] * z[i], ys[i / w] * z[i], z[i]);
    // Normals over +-6 px: at a metre the depth noise (3-4 mm) tilts a normal over +-2 px by
    // tens of degrees; they serve only to find "up" when the frame has no camera pose.
    const STEP: usize = 6;
    let up = match frame.base_from_camera {
        Some(base_from_camera) => base_from_camera.rotation.inverse() * Vector3::z(),
        None => {
            let normal = |u: usize, v: usize| -> Option<Vector3<f64>> {
                if u < STEP || v < STEP || u + STEP >= w || v + STEP >= h {
                    return None;
                }
                let p = |u: usize, v: usize| {
                    let i = v * w + u;
                    z[i].is_finite().then(|| point(i))
                };
                let dx = p(u + STEP, v)? - p(u - STEP, v)?;
                let dy = p(u, v + STEP)? - p(u, v - STEP)?;
                // Facing the camera: x right and y down make dx x dy point away: flip it.
                dy.cross(&dx).try_normalize(1e-12)
            };
            // Every 29th pixel: some 14 000 normals at 848 x 480, plenty for their mean.
            let normals: Vec<Vector3<f64>> = (0..w * h)
                .step_by(29)
                .filter_map(|i| normal(i % w, i / w))
                .collect();
            up_from_normals(&normals)
        }
    };
    // Row by row: `point(i)` without the division per pixel that recovers (u, v) from i.
    let mut height = Vec::with_capacity(w * h);
    for (v, y) in ys.iter().enumerate() {
        for (u, x) in xs.iter().enumerate() {
            let zi = z[v * w + u];
            height.push(if zi.is_finite() {
                Vector3::new(x * zi, y * zi, zi).dot(&up)
            } else {
                f64::NAN
            });
        }
    }
    // Regions of pixels at one height: each neighbour within the tolerance of the region's
    // mean height so far (a side face, whose height runs away, is left out). A face's heights
    // stay within 4 sigma of a D435's depth noise at the point's depth, 1 cm at least.
    // The regions grow on a grid of 2 x 2 cells (a quarter of the work), then take their
    // pixels at full resolution.
    const NONE: u32 = u32::MAX;
    let tolerance = |i: usize| 0.01 + 0.015 * z[i] * z[i];
    let (cw, ch) = (w / 2, h / 2);
    // A cell whose four pixels all have a depth, at one height within the noise (a cell
    // across a gap between boxes would join their faces): its first pixel stands for it.
    // (NONE: no such pixel; `u32` halves the table of a full-resolution frame.)
    let cell_pixel: Vec<u32> = (0..cw * ch)
        .map(|c| {
            let (u, v) = (2 * (c % cw), 2 * (c / cw));
            let px = [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(du, dv)| (v + dv) * w + u + du);
            if px.iter().any(|&i| !z[i].is_finite()) {
                return NONE;
            }
            let hs = px.map(|i| height[i]);
            let spread = hs.iter().fold(f64::MIN, |a, b| a.max(*b))
                - hs.iter().fold(f64::MAX, |a, b| a.min(*b));
            if spread < tolerance(px[0]) {
                px[0] as u32
            } else {
                NONE
            }
        })
        .collect();
    let cell_height: Vec<f64> = cell_pixel
        .iter()
        .map(|&p| {
            if p == NONE {
                f64::NAN
            } else {
                height[p as usize]
            }
        })
        .collect();
    let mut cell_label = vec![NONE; cw * ch];
    let mut stack: Vec<usize> = Vec::new();
    let mut candidates: Vec<u32> = Vec::new();
    let mut means: Vec<f64> = Vec::new();
    let mut region = 0u32;
    for seed in 0..cw * ch {
        if cell_height[seed].is_nan() || cell_label[seed] != NONE {
            continue;
        }
        let (mut sum, mut count, mut depth_sum) = (0.0, 0usize, 0.0);
        let mut touches_border = false;
        cell_label[seed] = region;
        stack.push(seed);
        while let Some(c) = stack.pop() {
            let hc = cell_height[c];
            let i = if cell_pixel[c] == NONE {
                0
            } else {
                cell_pixel[c] as usize
            };
            sum += hc;
            depth_sum += z[i];
            count += 1;
            let mean = sum / count as f64;
            let (u, v) = (c % cw, c / cw);
            touches_border |= u == 0 || v == 0 || u + 1 >= cw || v + 1 >= ch;
            let neighbours = [
                (u > 0).then(|| c - 1),
                (u + 1 < cw).then(|| c + 1),
                (v > 0).then(|| c - cw),
                (v + 1 < ch).then(|| c + cw),
            ];
            for d in neighbours.into_iter().flatten() {
                if cell_label[d] != NONE {
                    continue;
                }
                let hd = cell_height[d];
                let j = if cell_pixel[d] == NONE {
                    0
                } else {
                    cell_pixel[d] as usize
                };
                // (NaN fails both tests.)
                if (hd - hc).abs() < opts.max_step && (hd - mean).abs() < tolerance(j) {
                    cell_label[d] = region;
                    stack.push(d);
                }
            }
        }
        means.push(sum / count as f64);
        // A face seen whole, of the footprint's size in pixels at its depth (+-60 %).
        let pixels = 4.0 * count as f64;
        let plausible = match opts.footprint {
            None => true,
            Some(f) => {
                let zm = depth_sum / count as f64;
                let expected = f[0] * f[1] * k.fx * k.fy / (zm * zm);
                pixels < 1.6 * expected && pixels > 0.4 * expected
            }
        };
        if pixels >= opts.min_pixels as f64 && !touches_border && plausible {
            candidates.push(region);
        }
        region += 1;
    }
    // Region id -> its place among the candidates; then each candidate's pixels: those of
    // its cells within the tolerance of its mean height.
    let mut slot = vec![NONE; region as usize];
    for (n, r) in candidates.iter().enumerate() {
        slot[*r as usize] = n as u32;
    }
    let mut label = vec![NONE; w * h];
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); candidates.len()];
    // A pixel joins its cell's region, or, in a cell left out (an edge), a neighbouring
    // cell's, where its height fits.
    for v in 0..2 * ch {
        for u in 0..2 * cw {
            let i = v * w + u;
            if !z[i].is_finite() {
                continue;
            }
            let (cu, cv) = (u / 2, v / 2);
            let own = cell_label[cv * cw + cu];
            let around = [
                own,
                if cu > 0 {
                    cell_label[cv * cw + cu - 1]
                } else {
                    NONE
                },
                if cu + 1 < cw {
                    cell_label[cv * cw + cu + 1]
                } else {
                    NONE
                },
                if cv > 0 {
                    cell_label[(cv - 1) * cw + cu]
                } else {
                    NONE
                },
                if cv + 1 < ch {
                    cell_label[(cv + 1) * cw + cu]
                } else {
                    NONE
                },
            ];
            let choices = if own != NONE {
                &around[..1]
            } else {
                &around[1..]
            };
            let hi = height[i];
            if let Some(&l) = choices.iter().find(|&&l| {
                l != NONE
                    && slot[l as usize] != NONE
                    && (hi - means[l as usize]).abs() < tolerance(i)
            }) {
                label[i] = l;
                members[slot[l as usize] as usize].push(i);
            }
        }
    }
    let mut found: Vec<DetectedBox> = candidates
        .iter()
        .zip(&members)
        .filter_map(|(r, m)| {
            let pts: Vec<Vector3<f64>> = m.iter().map(|&i| point(i)).collect();
            // The outline: pixels with a neighbour outside the region.
            let edge: Vec<Vector3<f64>> = m
                .iter()
                .filter(|&&i| {
                    let (u, v) = (i % w, i / w);
                    [i - 1, i + 1, i - w, i + w].iter().any(|&j| label[j] != *r) || u == 0 || v == 0
                })
                .map(|&i| point(i))
                .collect();
            fit_face(&pts, &edge, &up)
        })
        .filter(|b| (b.camera_from_top.rotation * Vector3::z()).dot(&up) > opts.max_tilt.cos())
        .filter(|b| match opts.footprint {
            None => true,
            Some(f) => {
                let close = |a: f64, b: f64| (a - b).abs() <= opts.footprint_tolerance * b;
                close(b.size[0], f[0].max(f[1])) && close(b.size[1], f[0].min(f[1]))
            }
        })
        .collect();
    found.sort_by(|a, b| {
        a.camera_from_top
            .translation
            .vector
            .norm()
            .total_cmp(&b.camera_from_top.translation.vector.norm())
    });
    found
}

/// "Up" in the camera frame without the camera's pose: the mean of the normals that face the
/// camera (tops of boxes, the pallet, the floor).
fn up_from_normals(normals: &[Vector3<f64>]) -> Vector3<f64> {
    let facing = -Vector3::z();
    let sum: Vector3<f64> = normals.iter().filter(|n| n.dot(&facing) > 0.7).sum();
    sum.try_normalize(1e-9).unwrap_or(facing)
}

/// The plane of one face's points, and the rectangle around its outline's points.
fn fit_face(
    pts: &[Vector3<f64>],
    outline: &[Vector3<f64>],
    up: &Vector3<f64>,
) -> Option<DetectedBox> {
    let n = pts.len() as f64;
    let centroid = pts.iter().sum::<Vector3<f64>>() / n;
    let cov = pts.iter().fold(Matrix3::zeros(), |m, p| {
        let d = p - centroid;
        m + d * d.transpose()
    }) / n;
    let eig = cov.symmetric_eigen();
    let (imin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let mut normal: Vector3<f64> = eig.eigenvectors.column(imin).into();
    if normal.dot(up) < 0.0 {
        normal = -normal;
    }
    let residual = eig.eigenvalues[imin].max(0.0).sqrt();
    // In-plane axes, then the points in them.
    let e1 = normal
        .cross(&if normal.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let e2 = normal.cross(&e1);
    let flat: Vec<Vector2<f64>> = outline
        .iter()
        .map(|p| {
            let d = p - centroid;
            Vector2::new(d.dot(&e1), d.dot(&e2))
        })
        .collect();
    let (centre, axis, size) = min_area_rectangle(&flat)?;
    let x = (e1 * axis.x + e2 * axis.y).normalize();
    let y = normal.cross(&x);
    let origin = centroid + e1 * centre.x + e2 * centre.y;
    let rotation = Rotation3::from_basis_unchecked(&[x, y, normal]);
    Some(DetectedBox {
        camera_from_top: Isometry3::from_parts(
            origin.into(),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        size,
        residual_m: residual,
        pixels: pts.len(),
    })
}

/// A rectangle in a plane: centre, the unit direction of its long side, [length, width].
type Rectangle = (Vector2<f64>, Vector2<f64>, [f64; 2]);

/// The minimum-area rectangle around `pts`.
fn min_area_rectangle(pts: &[Vector2<f64>]) -> Option<Rectangle> {
    let hull = convex_hull(pts);
    if hull.len() < 3 {
        return None;
    }
    let mut best: Option<(f64, Rectangle)> = None;
    for i in 0..hull.len() {
        let Some(d) = (hull[(i + 1) % hull.len()] - hull[i]).try_normalize(1e-12) else {
            continue;
        };
        let nrm = Vector2::new(-d.y, d.x);
        let (mut a0, mut a1, mut b0, mut b1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &hull {
            let (a, b) = (p.dot(&d), p.dot(&nrm));
            (a0, a1, b0, b1) = (a0.min(a), a1.max(a), b0.min(b), b1.max(b));
        }
        let area = (a1 - a0) * (b1 - b0);
        if best.as_ref().is_none_or(|(a, _)| area < *a) {
            let centre = d * (a0 + a1) / 2.0 + nrm * (b0 + b1) / 2.0;
            let (len_a, len_b) = (a1 - a0, b1 - b0);
            let (axis, size) = if len_a >= len_b {
                (d, [len_a, len_b])
            } else {
                (nrm, [len_b, len_a])
            };
            best = Some((area, (centre, axis, size)));
        }
    }
    best.map(|(_, r)| r)
}

/// Andrew's monotone chain, counter-clockwise.
fn convex_hull(pts: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut p: Vec<Vector2<f64>> = pts.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

/// Check that `frame` can be read: valid intrinsics, and one depth value per pixel.
pub fn check_frame(frame: &DepthFrame) -> Result<(), String> {
    let k: DepthIntrinsics = frame.intrinsics;
    k.validate()?;
    let expected = (k.width as usize) * (k.height as usize);
    if frame.depth.len() != expected {
        return Err(format!(
            "{} depth values for a {} x {} image",
            frame.depth.len(),
            k.width,
            k.height
        ));
    }
    Ok(())
}
