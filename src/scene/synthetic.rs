//! The built-in default scene: a deterministic, LiDAR-like point cloud of a
//! small site, with the true label and surface normal of every point.
//!
//! Layout (local ENU, metres, origin at the site centre):
//! - sloped, undulating, noisy ground over 80 m × 80 m:
//!   z_g(x, y) = 0.04 x + 0.02 y + 0.3 sin(x / 9) cos(y / 11), σ = 2 cm;
//! - an L-shaped building (wings 24 m × 8 m and 8 m × 12 m, 9 m to the eaves)
//!   with a flat roof slab that overhangs the walls by 0.6 m (top, fascia and
//!   soffit are scanned) and a chimney on the roof: the target;
//! - a free-standing 18 m tower (a mast with a tank on top) that any flight
//!   around the building must avoid;
//! - trees (trunk + foliage shell) around the building, some close enough to
//!   occlude its walls from low viewpoints;
//! - a sprinkle of isolated outliers in the air, as real scans have.
//!
//! Surfaces are sampled on jittered grids (about 25 points/m² on walls and
//! roof, 16 on the ground) with Gaussian range noise along the normal, the way a
//! terrestrial/UAV LiDAR or a photogrammetric cloud looks after registration.

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::cloud::{PointCloud, Rgb8};

/// What a synthetic point belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum SyntheticLabel {
    /// Bare earth.
    Ground,
    /// The L-shaped building, its roof and chimney (the intended target).
    Building,
    /// The free-standing tower.
    Tower,
    /// Tree number `n` (trunk and foliage).
    Tree(u16),
    /// An isolated outlier.
    Noise,
}

/// The synthetic scene with its ground truth.
#[derive(Debug, Clone)]
pub struct SyntheticScene {
    /// The cloud, local ENU metres, with colours.
    pub cloud: PointCloud,
    /// True label of each point.
    pub labels: Vec<SyntheticLabel>,
    /// True outward unit normal of each point's surface (outliers: +z).
    pub true_normals: Vec<Vector3<f64>>,
    /// Building footprint corners (counter-clockwise, x/y metres).
    pub building_outline_m: Vec<[f64; 2]>,
    /// Building eaves height above the ground at its lowest corner, metres.
    pub building_height_m: f64,
}

/// Ground elevation of the synthetic site, metres.
pub fn ground_z_m(x: f64, y: f64) -> f64 {
    0.04 * x + 0.02 * y + 0.3 * (x / 9.0).sin() * (y / 11.0).cos()
}

/// The building outline, counter-clockwise.
const OUTLINE: [[f64; 2]; 6] = [
    [-12.0, -4.0],
    [12.0, -4.0],
    [12.0, 16.0],
    [4.0, 16.0],
    [4.0, 4.0],
    [-12.0, 4.0],
];
const EAVES_M: f64 = 9.0;
const OVERHANG_M: f64 = 0.6;
const SLAB_M: f64 = 0.3;
const HALF_EXTENT_M: f64 = 40.0;

fn inside_l(x: f64, y: f64, grow: f64) -> bool {
    let a = (-12.0 - grow..=12.0 + grow).contains(&x) && (-4.0 - grow..=4.0 + grow).contains(&y);
    let b = (4.0 - grow..=12.0 + grow).contains(&x) && (-4.0 - grow..=16.0 + grow).contains(&y);
    a || b
}

struct Builder {
    rng: ChaCha8Rng,
    noise: Normal<f64>,
    positions: Vec<Point3<f64>>,
    colors: Vec<Rgb8>,
    labels: Vec<SyntheticLabel>,
    normals: Vec<Vector3<f64>>,
}

impl Builder {
    fn push(&mut self, p: Point3<f64>, n: Vector3<f64>, label: SyntheticLabel, color: Rgb8) {
        let e = self.noise.sample(&mut self.rng);
        let shade = self.rng.random_range(-12i16..=12);
        let c = color.map(|v| (v as i16 + shade).clamp(0, 255) as u8);
        self.positions.push(p + n * e);
        self.normals.push(n);
        self.labels.push(label);
        self.colors.push(c);
    }

    #[allow(clippy::too_many_arguments)] // geometry + spacing + label + colour: all plain values
    /// Samples the parallelogram `o + s·u + t·v`, s, t in [0, 1], on a jittered grid.
    fn rect(
        &mut self,
        o: Point3<f64>,
        u: Vector3<f64>,
        v: Vector3<f64>,
        spacing_m: f64,
        n: Vector3<f64>,
        label: SyntheticLabel,
        color: Rgb8,
    ) {
        let nu = (u.norm() / spacing_m).ceil().max(1.0) as usize;
        let nv = (v.norm() / spacing_m).ceil().max(1.0) as usize;
        for i in 0..nu {
            for j in 0..nv {
                let s = (i as f64 + self.rng.random::<f64>()) / nu as f64;
                let t = (j as f64 + self.rng.random::<f64>()) / nv as f64;
                self.push(o + u * s + v * t, n, label, color);
            }
        }
    }

    /// Samples the side of a vertical cylinder.
    fn cylinder(
        &mut self,
        c: Point3<f64>,
        r: f64,
        h: f64,
        spacing_m: f64,
        label: SyntheticLabel,
        color: Rgb8,
    ) {
        let count =
            ((2.0 * std::f64::consts::PI * r * h) / (spacing_m * spacing_m)).ceil() as usize;
        for _ in 0..count {
            let a = self.rng.random::<f64>() * std::f64::consts::TAU;
            let z = self.rng.random::<f64>() * h;
            let n = Vector3::new(a.cos(), a.sin(), 0.0);
            self.push(c + n * r + Vector3::z() * z, n, label, color);
        }
    }

    /// Samples a horizontal disc (normal up or down).
    fn disc(
        &mut self,
        c: Point3<f64>,
        r: f64,
        spacing_m: f64,
        up: bool,
        label: SyntheticLabel,
        color: Rgb8,
    ) {
        let count = ((std::f64::consts::PI * r * r) / (spacing_m * spacing_m)).ceil() as usize;
        let n = if up { Vector3::z() } else { -Vector3::z() };
        for _ in 0..count {
            let a = self.rng.random::<f64>() * std::f64::consts::TAU;
            let rr = r * self.rng.random::<f64>().sqrt();
            self.push(
                c + Vector3::new(rr * a.cos(), rr * a.sin(), 0.0),
                n,
                label,
                color,
            );
        }
    }
}

/// Generates the built-in scene for a seed. Same seed, same cloud, bit for bit.
pub fn generate(seed: u64) -> SyntheticScene {
    let mut b = Builder {
        rng: ChaCha8Rng::seed_from_u64(seed),
        noise: Normal::new(0.0, 0.02).expect("constant, valid standard deviation"),
        positions: Vec::new(),
        colors: Vec::new(),
        labels: Vec::new(),
        normals: Vec::new(),
    };
    let ground_color = [96, 120, 70];
    let wall_color = [190, 170, 150];
    let roof_color = [120, 60, 50];

    // Ground on a jittered 0.25 m grid, not under the building.
    let spacing = 0.25;
    let n = (2.0 * HALF_EXTENT_M / spacing) as usize;
    for i in 0..n {
        for j in 0..n {
            let x = -HALF_EXTENT_M + (i as f64 + b.rng.random::<f64>()) * spacing;
            let y = -HALF_EXTENT_M + (j as f64 + b.rng.random::<f64>()) * spacing;
            if inside_l(x, y, 0.0) {
                continue;
            }
            let h = 1e-3;
            let gx = (ground_z_m(x + h, y) - ground_z_m(x - h, y)) / (2.0 * h);
            let gy = (ground_z_m(x, y + h) - ground_z_m(x, y - h)) / (2.0 * h);
            let nrm = Vector3::new(-gx, -gy, 1.0).normalize();
            b.push(
                Point3::new(x, y, ground_z_m(x, y)),
                nrm,
                SyntheticLabel::Ground,
                ground_color,
            );
        }
    }

    // Building: walls from the ground up to the eaves, the base at the lowest corner.
    let base_z = OUTLINE
        .iter()
        .map(|c| ground_z_m(c[0], c[1]))
        .fold(f64::INFINITY, f64::min)
        - 0.2;
    let top_z = base_z + EAVES_M;
    let wall_spacing = 0.2;
    for k in 0..OUTLINE.len() {
        let p0 = OUTLINE[k];
        let p1 = OUTLINE[(k + 1) % OUTLINE.len()];
        let d = Vector3::new(p1[0] - p0[0], p1[1] - p0[1], 0.0);
        let outward = Vector3::new(d.y, -d.x, 0.0).normalize(); // CCW outline: right-hand normal is outward
        let len = d.norm();
        let steps = (len / wall_spacing).ceil() as usize;
        let zsteps = ((top_z - base_z) / wall_spacing).ceil() as usize;
        for i in 0..steps {
            let s = (i as f64 + b.rng.random::<f64>()) / steps as f64;
            let x = p0[0] + d.x * s;
            let y = p0[1] + d.y * s;
            let zg = ground_z_m(x, y);
            for j in 0..zsteps {
                let z =
                    base_z + (j as f64 + b.rng.random::<f64>()) * (top_z - base_z) / zsteps as f64;
                if z < zg {
                    continue; // below ground: not scanned
                }
                b.push(
                    Point3::new(x, y, z),
                    outward,
                    SyntheticLabel::Building,
                    wall_color,
                );
            }
        }
    }
    // Roof slab with overhang: top, soffit (underside beyond the walls) and fascia.
    let roof_spacing = 0.2;
    let (x0, x1, y0, y1) = (
        -12.0 - OVERHANG_M,
        12.0 + OVERHANG_M,
        -4.0 - OVERHANG_M,
        16.0 + OVERHANG_M,
    );
    let nx = ((x1 - x0) / roof_spacing).ceil() as usize;
    let ny = ((y1 - y0) / roof_spacing).ceil() as usize;
    for i in 0..nx {
        for j in 0..ny {
            let x = x0 + (i as f64 + b.rng.random::<f64>()) * (x1 - x0) / nx as f64;
            let y = y0 + (j as f64 + b.rng.random::<f64>()) * (y1 - y0) / ny as f64;
            if !inside_l(x, y, OVERHANG_M) {
                continue;
            }
            b.push(
                Point3::new(x, y, top_z + SLAB_M),
                Vector3::z(),
                SyntheticLabel::Building,
                roof_color,
            );
            if !inside_l(x, y, 0.0) {
                b.push(
                    Point3::new(x, y, top_z),
                    -Vector3::z(),
                    SyntheticLabel::Building,
                    wall_color,
                );
            }
        }
    }
    let g = OVERHANG_M;
    let grown = [
        [-12.0 - g, -4.0 - g],
        [12.0 + g, -4.0 - g],
        [12.0 + g, 16.0 + g],
        [4.0 - g, 16.0 + g],
        [4.0 - g, 4.0 + g],
        [-12.0 - g, 4.0 + g],
    ];
    for k in 0..grown.len() {
        let p0 = grown[k];
        let p1 = grown[(k + 1) % grown.len()];
        let d = Vector3::new(p1[0] - p0[0], p1[1] - p0[1], 0.0);
        let outward = Vector3::new(d.y, -d.x, 0.0).normalize();
        b.rect(
            Point3::new(p0[0], p0[1], top_z),
            d,
            Vector3::z() * SLAB_M,
            0.1,
            outward,
            SyntheticLabel::Building,
            roof_color,
        );
    }
    // Chimney on the roof of the east wing.
    let roof_top = top_z + SLAB_M;
    let chimney = Point3::new(8.0, 12.0, roof_top);
    b.cylinder(
        chimney,
        0.6,
        2.5,
        0.12,
        SyntheticLabel::Building,
        [150, 80, 60],
    );
    b.disc(
        chimney + Vector3::z() * 2.5,
        0.6,
        0.12,
        true,
        SyntheticLabel::Building,
        [60, 60, 60],
    );

    // Free-standing tower: a 0.8 m mast with a 3 m tank on top.
    let tower = Point3::new(-24.0, 16.0, ground_z_m(-24.0, 16.0));
    b.cylinder(
        tower,
        0.8,
        14.0,
        0.15,
        SyntheticLabel::Tower,
        [170, 170, 180],
    );
    let tank = tower + Vector3::z() * 14.0;
    b.cylinder(tank, 3.0, 4.0, 0.2, SyntheticLabel::Tower, [200, 200, 210]);
    b.disc(
        tank,
        3.0,
        0.2,
        false,
        SyntheticLabel::Tower,
        [200, 200, 210],
    );
    b.disc(
        tank + Vector3::z() * 4.0,
        3.0,
        0.2,
        true,
        SyntheticLabel::Tower,
        [200, 200, 210],
    );

    // Trees: (x, y, crown radius, trunk height). Two stand close to the south wall.
    let trees: [(f64, f64, f64, f64); 7] = [
        (-6.0, -9.5, 2.8, 2.5),
        (6.0, -10.0, 3.2, 3.0),
        (19.0, 6.0, 3.0, 2.8),
        (-22.0, -18.0, 3.5, 3.0),
        (22.0, -22.0, 2.5, 2.2),
        (-4.0, 24.0, 3.0, 2.6),
        (26.0, 24.0, 3.4, 3.2),
    ];
    for (id, &(x, y, r, trunk_h)) in trees.iter().enumerate() {
        let label = SyntheticLabel::Tree(id as u16);
        let base = Point3::new(x, y, ground_z_m(x, y));
        b.cylinder(base, 0.2, trunk_h + 0.5, 0.1, label, [90, 60, 40]);
        let centre = base + Vector3::z() * (trunk_h + r * 0.9);
        let count = (4.0 * std::f64::consts::PI * r * r * 20.0) as usize;
        for _ in 0..count {
            // A direction on the unit sphere, a depth into the foliage shell.
            let z: f64 = b.rng.random_range(-1.0..1.0);
            let a = b.rng.random::<f64>() * std::f64::consts::TAU;
            let s = (1.0 - z * z).sqrt();
            let dir = Vector3::new(s * a.cos(), s * a.sin(), z);
            let depth = 1.0 - 0.35 * b.rng.random::<f64>().powi(2);
            let p = centre + Vector3::new(dir.x * r, dir.y * r, dir.z * r * 0.85) * depth;
            b.push(p, dir, label, [40, 110, 40]);
        }
    }

    // Isolated outliers in the air (0.05 % of the points).
    let outliers = b.positions.len() / 2000;
    for _ in 0..outliers {
        let x = b.rng.random_range(-HALF_EXTENT_M..HALF_EXTENT_M);
        let y = b.rng.random_range(-HALF_EXTENT_M..HALF_EXTENT_M);
        let z = ground_z_m(x, y) + b.rng.random_range(3.0..30.0);
        b.push(
            Point3::new(x, y, z),
            Vector3::z(),
            SyntheticLabel::Noise,
            [255, 0, 255],
        );
    }

    SyntheticScene {
        cloud: PointCloud {
            positions_m: b.positions,
            colors: Some(b.colors),
            normals: None,
            classes: None,
            offset_m: Vector3::zeros(),
        },
        labels: b.labels,
        true_normals: b.normals,
        building_outline_m: OUTLINE.to_vec(),
        building_height_m: EAVES_M,
    }
}
