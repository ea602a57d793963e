//! The images a flight would take: a pinhole camera rendering the scene's
//! point cloud by z-buffered surfel splatting.
//!
//! # Camera
//! The views stage's camera ([`crate::views::camera`]): at pose (C, ψ, θ) the
//! axes are forward f, right r and up u (roll zero). The image has square
//! pixels; with width W and the horizontal field of view h,
//!
//! ```text
//! f_x = f_y = (W / 2) / tan(h / 2),   H = round(W · tan(v / 2) / tan(h / 2)),
//! c_x = W / 2,  c_y = H / 2,
//! (x, y, z) = (d·r, −d·u, d·f),  d = p − C      (COLMAP's camera frame: x right, y down)
//! pixel = (c_x + f_x x / z, c_y + f_y y / z)       (pixel (i, j) covers [i, i+1) × [j, j+1))
//! ```
//!
//! so a point is inside the image exactly when it is inside the frustum the
//! visibility model tests (|x| ≤ z tan(h/2), |y| ≤ z tan(v/2)). The rotation
//! world → camera has the rows r, −u, f; COLMAP's `images.txt` takes it as a
//! quaternion with t = −R C ([`Intrinsics::world_to_camera`]).
//!
//! # Splatting
//! Every point is a disc (a surfel) of radius ρ_i = the mean distance to its
//! four nearest neighbours, in the plane of its normal (PCA of its 12
//! nearest neighbours when the cloud has none). For each pixel of the disc's
//! screen bound, the pixel's ray q = t (x̂, ŷ, 1) meets the disc's plane at
//! t = (n·p)/(n·q̂); the pixel takes the disc when the hit is within ρ_i of the
//! centre and nearer than what the pixel holds (a z-buffer). Rays that meet a
//! disc within 15° of its plane use a camera-facing disc at the centre's depth
//! instead, so edges seen side-on do not smear. The discs close the surface,
//! so what is behind it is hidden, as in a photograph.
//!
//! # Colour
//! A cloud's own colours where it has them (a photogrammetric or coloured
//! laser scan). Otherwise — no colours, or a synthetic scene's per-class
//! colours, which carry no texture — a deterministic procedural texture of
//! the world position of the hit, tinted by the point's colour: value noise summed over four octaves (5 cm to 1.35 m
//! periods), so that every surface has structure at the scales feature
//! detectors use, and the same surface point has the same colour in every
//! image. Rays that hit nothing see a far textured backdrop, a function of the
//! ray direction only (a scene at infinity: consistent between images).

use image::RgbImage;
use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use crate::scene::cloud::PointCloud;
use crate::scene::normals::{estimate_normals, Orientation};
use crate::spatial::VoxelKnn;
use crate::views::camera::{Camera, Pose};

/// A pinhole camera's intrinsics, pixels (square pixels, no distortion).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Principal point x, pixels.
    pub cx_px: f64,
    /// Principal point y, pixels.
    pub cy_px: f64,
}

impl Intrinsics {
    /// The camera's fields of view at `width_px` pixels across.
    pub fn of_camera(camera: &Camera, width_px: u32) -> Self {
        let width_px = width_px.max(2);
        let th = (camera.hfov_rad / 2.0).tan();
        let tv = (camera.vfov_rad / 2.0).tan();
        let height_px = ((width_px as f64) * tv / th).round().max(2.0) as u32;
        Self {
            width_px,
            height_px,
            focal_px: (width_px as f64 / 2.0) / th,
            cx_px: width_px as f64 / 2.0,
            cy_px: height_px as f64 / 2.0,
        }
    }

    /// World → camera rotation (rows r, −u, f) at `pose`.
    pub fn rotation_world_to_camera(pose: &Pose) -> Matrix3<f64> {
        let (f, r, u) = pose.axes();
        Matrix3::from_rows(&[r.transpose(), (-u).transpose(), f.transpose()])
    }

    /// COLMAP's (q, t) of `pose`: x_cam = R x_world + t.
    pub fn world_to_camera(pose: &Pose) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let r = Self::rotation_world_to_camera(pose);
        let q = UnitQuaternion::from_matrix(&r);
        let t = -(r * Vector3::from(pose.position_m));
        (q, t)
    }

    /// Pixel (u, v) and depth z, m, of `p`; `None` behind the camera.
    pub fn project(&self, pose: &Pose, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let pc = Self::rotation_world_to_camera(pose) * (p - pose.position());
        (pc.z > 1e-9).then(|| {
            (
                self.cx_px + self.focal_px * pc.x / pc.z,
                self.cy_px + self.focal_px * pc.y / pc.z,
                pc.z,
            )
        })
    }

    /// True when pixel (u, v) is inside the image.
    pub fn inside(&self, u: f64, v: f64) -> bool {
        u >= 0.0 && v >= 0.0 && u < self.width_px as f64 && v < self.height_px as f64
    }
}

/// How a splat is coloured.
#[derive(Debug, Clone)]
enum Texture {
    /// The cloud's own colours.
    Colours(Vec<[u8; 3]>),
    /// The procedural texture of the world position, tinted by the point's
    /// colour (the cloud's flat colours, or grey).
    Procedural(Vec<[u8; 3]>),
}

/// How the rendered surfaces are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Colouring {
    /// The cloud's own colours (a photogrammetric or coloured laser scan);
    /// the procedural texture where it has none.
    Own,
    /// The procedural texture, tinted by the cloud's colours where it has
    /// them (a synthetic scene's per-class colours carry no texture).
    Procedural,
}

/// A cloud prepared for rendering: surfel centres, normals, radii, colours.
#[derive(Debug, Clone)]
pub struct SplatCloud {
    centres_m: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    radii_m: Vec<f64>,
    texture: Texture,
}

/// Neighbours whose mean distance is a surfel's radius.
const RADIUS_NEIGHBOURS: usize = 4;
/// Neighbours of the PCA normal when the cloud has none.
const NORMAL_NEIGHBOURS: usize = 12;
/// Largest splat on screen, pixels (a point right at the lens).
const MAX_SPLAT_PX: f64 = 48.0;
/// Nearest rendered depth, m.
const NEAR_M: f64 = 0.05;

impl SplatCloud {
    /// Surfels of `cloud`, coloured as asked.
    pub fn new(cloud: &PointCloud, colouring: Colouring) -> Self {
        let pts = &cloud.positions_m;
        let normals = match &cloud.normals {
            Some(n) if n.len() == pts.len() => n.clone(),
            _ => estimate_normals(pts, NORMAL_NEIGHBOURS, Orientation::None).normals,
        };
        let knn = VoxelKnn::new(pts, RADIUS_NEIGHBOURS + 1);
        let mut radii_m: Vec<f64> = pts
            .par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(scratch, nn), p| {
                    knn.nearest_k_into(p, RADIUS_NEIGHBOURS + 1, scratch, nn);
                    let d: Vec<f64> = nn
                        .iter()
                        .map(|&(_, d2)| d2.sqrt())
                        .filter(|&d| d > 0.0)
                        .collect();
                    if d.is_empty() {
                        0.0
                    } else {
                        d.iter().sum::<f64>() / d.len() as f64
                    }
                },
            )
            .collect();
        // Isolated points (outliers that survived) must not paint big discs.
        let mut sorted: Vec<f64> = radii_m.iter().copied().filter(|&r| r > 0.0).collect();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.01);
        for r in &mut radii_m {
            *r = if *r > 0.0 {
                r.min(3.0 * median)
            } else {
                median
            };
        }
        let texture = match &cloud.colors {
            Some(c) if c.len() == pts.len() && colouring == Colouring::Own => {
                Texture::Colours(c.clone())
            }
            Some(c) if c.len() == pts.len() => Texture::Procedural(c.clone()),
            _ => Texture::Procedural(vec![[200, 200, 200]; pts.len()]),
        };
        Self {
            centres_m: pts.iter().map(|p| p.coords).collect(),
            normals,
            radii_m,
            texture,
        }
    }

    /// Number of surfels.
    pub fn len(&self) -> usize {
        self.centres_m.len()
    }

    /// True when there is nothing to render.
    pub fn is_empty(&self) -> bool {
        self.centres_m.is_empty()
    }

    /// True when the colours are the cloud's own.
    pub fn has_own_colours(&self) -> bool {
        matches!(self.texture, Texture::Colours(_))
    }

    /// The image at `pose`, and the surfels it shows.
    pub fn render(&self, intr: &Intrinsics, pose: &Pose) -> Render {
        let (w, h) = (intr.width_px as usize, intr.height_px as usize);
        let mut zbuf = vec![f64::INFINITY; w * h];
        let mut hit_idx = vec![u32::MAX; w * h];
        let mut hit_world = vec![Vector3::zeros(); w * h];
        let rot = Intrinsics::rotation_world_to_camera(pose);
        let c = Vector3::from(pose.position_m);
        let fp = intr.focal_px;
        // A ray within 15° of a disc's plane meets it side-on.
        let sin_graze = 15.0f64.to_radians().sin();
        for i in 0..self.centres_m.len() {
            let pc = rot * (self.centres_m[i] - c);
            if pc.z < NEAR_M {
                continue;
            }
            let rad = self.radii_m[i];
            let (u0, v0) = (intr.cx_px + fp * pc.x / pc.z, intr.cy_px + fp * pc.y / pc.z);
            let rad_px = (fp * rad / (pc.z - rad).max(NEAR_M)).min(MAX_SPLAT_PX) + 0.5;
            if u0 + rad_px < 0.0
                || v0 + rad_px < 0.0
                || u0 - rad_px >= w as f64
                || v0 - rad_px >= h as f64
            {
                continue;
            }
            let nc = rot * self.normals[i];
            let (ia, ib) = (
                (u0 - rad_px).floor().max(0.0) as usize,
                (u0 + rad_px).ceil().min(w as f64 - 1.0) as usize,
            );
            let (ja, jb) = (
                (v0 - rad_px).floor().max(0.0) as usize,
                (v0 + rad_px).ceil().min(h as f64 - 1.0) as usize,
            );
            let rad2 = rad * rad;
            for j in ja..=jb {
                let y = (j as f64 + 0.5 - intr.cy_px) / fp;
                for ii in ia..=ib {
                    let x = (ii as f64 + 0.5 - intr.cx_px) / fp;
                    let ray = Vector3::new(x, y, 1.0);
                    let denom = nc.dot(&ray);
                    let t = if denom.abs() > sin_graze * ray.norm() {
                        let t = nc.dot(&pc) / denom;
                        let hit = ray * t;
                        if t <= NEAR_M || (hit - pc).norm_squared() > rad2 {
                            continue;
                        }
                        t
                    } else {
                        // Side-on: a camera-facing disc at the centre's depth.
                        let hit = ray * pc.z;
                        if (hit - pc).norm_squared() > rad2 {
                            continue;
                        }
                        pc.z
                    };
                    let k = j * w + ii;
                    if t < zbuf[k] {
                        zbuf[k] = t;
                        hit_idx[k] = i as u32;
                        if matches!(self.texture, Texture::Procedural(_)) {
                            hit_world[k] = c + rot.transpose() * (ray * t);
                        }
                    }
                }
            }
        }
        let inv = rot.transpose();
        let mut img = RgbImage::new(intr.width_px, intr.height_px);
        for (k, px) in img.pixels_mut().enumerate() {
            let rgb = match (hit_idx[k], &self.texture) {
                (u32::MAX, _) => {
                    let (ii, j) = (k % w, k / w);
                    let ray = Vector3::new(
                        (ii as f64 + 0.5 - intr.cx_px) / fp,
                        (j as f64 + 0.5 - intr.cy_px) / fp,
                        1.0,
                    );
                    backdrop(&(inv * ray).normalize())
                }
                (i, Texture::Colours(c)) => c[i as usize],
                (i, Texture::Procedural(tint)) => {
                    let g = procedural(&hit_world[k]);
                    let t = tint[i as usize];
                    [0, 1, 2].map(|c| ((g[c] as u32 * (t[c] as u32 + 55)) / 255).min(255) as u8)
                }
            };
            px.0 = rgb;
        }
        let mut visible: Vec<u32> = hit_idx.iter().copied().filter(|&i| i != u32::MAX).collect();
        visible.sort_unstable();
        visible.dedup();
        Render {
            image: img,
            visible,
            pixel_surfel: hit_idx,
        }
    }
}

/// One rendered image.
#[derive(Debug, Clone)]
pub struct Render {
    /// The picture.
    pub image: RgbImage,
    /// Indices of the surfels it shows (ascending).
    pub visible: Vec<u32>,
    /// Per pixel (row-major), the index of the surfel it shows (`u32::MAX`:
    /// the backdrop).
    pub pixel_surfel: Vec<u32>,
}

/// An integer lattice hash in [0, 1).
fn hash3(x: i64, y: i64, z: i64, seed: u64) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ seed.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Trilinear value noise with smoothstep weights, in [0, 1).
fn value_noise(p: &Vector3<f64>, seed: u64) -> f64 {
    let (fx, fy, fz) = (p.x.floor(), p.y.floor(), p.z.floor());
    let (ix, iy, iz) = (fx as i64, fy as i64, fz as i64);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (tx, ty, tz) = (s(p.x - fx), s(p.y - fy), s(p.z - fz));
    let mut acc = 0.0;
    for (dx, wx) in [(0, 1.0 - tx), (1, tx)] {
        for (dy, wy) in [(0, 1.0 - ty), (1, ty)] {
            for (dz, wz) in [(0, 1.0 - tz), (1, tz)] {
                acc += wx * wy * wz * hash3(ix + dx, iy + dy, iz + dz, seed);
            }
        }
    }
    acc
}

/// Periods (m) and weights of the procedural texture's octaves.
const OCTAVES: [(f64, f64); 4] = [(0.05, 0.35), (0.15, 0.3), (0.45, 0.2), (1.35, 0.15)];

/// The procedural colour of world point `p_m`.
pub fn procedural(p_m: &Vector3<f64>) -> [u8; 3] {
    let mut g = 0.0;
    for (k, &(period, weight)) in OCTAVES.iter().enumerate() {
        g += weight * value_noise(&(p_m / period), k as u64 + 1);
    }
    // Stretch the sum (≈ N(0.5, small)) to use the range.
    let g = ((g - 0.5) * 2.6 + 0.5).clamp(0.0, 1.0);
    let tint = value_noise(&(p_m / 2.0), 99);
    let r = 40.0 + 200.0 * g;
    let gg = 40.0 + 190.0 * g * (0.8 + 0.2 * tint);
    let b = 40.0 + 170.0 * g * (1.0 - 0.3 * tint);
    [r as u8, gg as u8, b as u8]
}

/// The backdrop's colour along world direction `d` (a unit vector).
pub fn backdrop(d: &Vector3<f64>) -> [u8; 3] {
    let g = 0.6 * value_noise(&(d * 12.0), 7) + 0.4 * value_noise(&(d * 40.0), 8);
    let sky = (0.5 + 0.5 * d.z).clamp(0.0, 1.0);
    let v = 90.0 + 110.0 * g;
    [
        (v * (0.8 + 0.1 * sky)) as u8,
        (v * 0.9) as u8,
        (v * (0.85 + 0.2 * sky)).min(255.0) as u8,
    ]
}
