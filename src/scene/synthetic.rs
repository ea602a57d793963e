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
//! [`generate_random`] draws other sites of the same kind from a seed
//! ([`random_layout`]): sloped or steep ground, a target building that is a
//! block, an L, a courtyard, an arch (a passage through it) or a block
//! bridged to a neighbour, with or without overhanging eaves and a chimney;
//! 0–2 towers, 0–3 other buildings, trees hugging the target's walls (crown
//! 0.7–2 m from them) and trees anywhere clear; outliers in the air and a few
//! below the ground. Buildings are unions of boxes, sampled on their exposed
//! faces only.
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
    /// The L-shaped building, its roof and chimney (the intended target); in
    /// a random layout, the target building with its decks and bridges.
    Building,
    /// Random layouts: another, smaller building number `n` (an obstacle).
    OtherBuilding(u16),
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
    /// Building footprint corners (counter-clockwise, x/y metres); for a
    /// random layout, the turned bounding rectangle of the target's wings.
    pub building_outline_m: Vec<[f64; 2]>,
    /// Building eaves height above the ground at its lowest corner, metres
    /// (random layouts: the highest eaves).
    pub building_height_m: f64,
    /// The random layout the scene was drawn from (None: the built-in scene).
    pub layout: Option<Layout>,
}

/// Ground elevation of the synthetic site, metres.
pub fn ground_z_m(x: f64, y: f64) -> f64 {
    BUILT_IN_GROUND.z_m(x, y)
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

impl Builder {
    /// An empty builder whose draws come from `seed`, with 2 cm range noise.
    fn new(seed: u64) -> Self {
        Builder {
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise: Normal::new(0.0, 0.02).expect("constant, valid standard deviation"),
            positions: Vec::new(),
            colors: Vec::new(),
            labels: Vec::new(),
            normals: Vec::new(),
        }
    }

    /// Ground on a jittered 0.25 m grid over the whole site, less the points
    /// `covered` says stand under a building.
    fn ground(&mut self, g: &GroundShape, covered: impl Fn(&Point3<f64>) -> bool) {
        let spacing = 0.25;
        let n = (2.0 * HALF_EXTENT_M / spacing) as usize;
        for i in 0..n {
            for j in 0..n {
                let x = -HALF_EXTENT_M + (i as f64 + self.rng.random::<f64>()) * spacing;
                let y = -HALF_EXTENT_M + (j as f64 + self.rng.random::<f64>()) * spacing;
                let p = Point3::new(x, y, g.z_m(x, y));
                if covered(&p) {
                    continue;
                }
                self.push(p, g.normal(x, y), SyntheticLabel::Ground, [96, 120, 70]);
            }
        }
    }

    /// A chimney standing on `base` (its foot's centre): the side and a
    /// dark cap, `size_m` = [radius, height].
    fn chimney(&mut self, base: Point3<f64>, size_m: [f64; 2], label: SyntheticLabel) {
        let [r, h] = size_m;
        self.cylinder(base, r, h, 0.12, label, [150, 80, 60]);
        self.disc(base + Vector3::z() * h, r, 0.12, true, label, [60, 60, 60]);
    }

    /// A tower's tank standing on `bottom` (its floor's centre): side, floor
    /// and top, `size_m` = [radius, height].
    fn tank(&mut self, bottom: Point3<f64>, size_m: [f64; 2]) {
        let [r, h] = size_m;
        let (label, colour) = (SyntheticLabel::Tower, [200, 200, 210]);
        self.cylinder(bottom, r, h, 0.2, label, colour);
        self.disc(bottom, r, 0.2, false, label, colour);
        self.disc(bottom + Vector3::z() * h, r, 0.2, true, label, colour);
    }

    /// A tree's foliage: a shell round `centre`, crown radius `r` (flattened
    /// to 0.85 r vertically), points up to 35 % deep into it.
    fn foliage(&mut self, centre: Point3<f64>, r: f64, label: SyntheticLabel) {
        let count = (4.0 * std::f64::consts::PI * r * r * 20.0) as usize;
        for _ in 0..count {
            // A direction on the unit sphere, a depth into the foliage shell.
            let z: f64 = self.rng.random_range(-1.0..1.0);
            let a = self.rng.random::<f64>() * std::f64::consts::TAU;
            let s = (1.0 - z * z).sqrt();
            let dir = Vector3::new(s * a.cos(), s * a.sin(), z);
            let depth = 1.0 - 0.35 * self.rng.random::<f64>().powi(2);
            let p = centre + Vector3::new(dir.x * r, dir.y * r, dir.z * r * 0.85) * depth;
            self.push(p, dir, label, [40, 110, 40]);
        }
    }

    /// Isolated outliers anywhere over the site: `air` of them 3–30 m above
    /// the ground, then `below` of them 0.5–3 m under it (multipath).
    fn outliers(&mut self, g: &GroundShape, air: usize, below: usize) {
        for k in 0..air + below {
            let x = self.rng.random_range(-HALF_EXTENT_M..HALF_EXTENT_M);
            let y = self.rng.random_range(-HALF_EXTENT_M..HALF_EXTENT_M);
            let dz = if k < air {
                self.rng.random_range(3.0..30.0)
            } else {
                -self.rng.random_range(0.5..3.0)
            };
            self.push(
                Point3::new(x, y, g.z_m(x, y) + dz),
                Vector3::z(),
                SyntheticLabel::Noise,
                [255, 0, 255],
            );
        }
    }

    /// The scene made of the points pushed so far, with its ground truth.
    fn into_scene(
        self,
        building_outline_m: Vec<[f64; 2]>,
        building_height_m: f64,
        layout: Option<Layout>,
    ) -> SyntheticScene {
        SyntheticScene {
            cloud: PointCloud {
                positions_m: self.positions,
                colors: Some(self.colors),
                normals: None,
                classes: None,
                offset_m: Vector3::zeros(),
            },
            labels: self.labels,
            true_normals: self.normals,
            building_outline_m,
            building_height_m,
            layout,
        }
    }
}

/// The ground of the built-in scene, [`ground_z_m`].
const BUILT_IN_GROUND: GroundShape = GroundShape {
    slope_x: 0.04,
    slope_y: 0.02,
    amplitude_m: 0.3,
    wavelength_x_m: 9.0,
    wavelength_y_m: 11.0,
};

/// Generates the built-in scene for a seed. Same seed, same cloud, bit for bit.
pub fn generate(seed: u64) -> SyntheticScene {
    let mut b = Builder::new(seed);
    // Ground, not under the building.
    b.ground(&BUILT_IN_GROUND, |p| inside_l(p.x, p.y, 0.0));
    let eaves_z = built_in_walls(&mut b);
    built_in_roof(&mut b, eaves_z);
    // Chimney on the roof of the east wing.
    let roof_top = eaves_z + SLAB_M;
    b.chimney(
        Point3::new(8.0, 12.0, roof_top),
        [0.6, 2.5],
        SyntheticLabel::Building,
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
    b.tank(tower + Vector3::z() * 14.0, [3.0, 4.0]);
    built_in_trees(&mut b);
    // Isolated outliers in the air (0.05 % of the points).
    let air = b.positions.len() / 2000;
    b.outliers(&BUILT_IN_GROUND, air, 0);
    b.into_scene(OUTLINE.to_vec(), EAVES_M, None)
}

/// The built-in building's walls, from the ground up to the eaves, their
/// base at the lowest corner; returns the eaves' height (local ENU z, metres).
fn built_in_walls(b: &mut Builder) -> f64 {
    let wall_color = [190, 170, 150];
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
    top_z
}

/// The built-in building's roof slab on the eaves at `eaves_z` (metres),
/// overhanging the walls: its top, its soffit (the underside beyond the
/// walls) and its fascia.
fn built_in_roof(b: &mut Builder, eaves_z: f64) {
    let wall_color = [190, 170, 150];
    let roof_color = [120, 60, 50];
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
                Point3::new(x, y, eaves_z + SLAB_M),
                Vector3::z(),
                SyntheticLabel::Building,
                roof_color,
            );
            if !inside_l(x, y, 0.0) {
                b.push(
                    Point3::new(x, y, eaves_z),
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
            Point3::new(p0[0], p0[1], eaves_z),
            d,
            Vector3::z() * SLAB_M,
            0.1,
            outward,
            SyntheticLabel::Building,
            roof_color,
        );
    }
}

/// The built-in scene's trees, trunk and foliage; two stand close to the
/// south wall.
fn built_in_trees(b: &mut Builder) {
    // (x, y, crown radius, trunk height).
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
        b.foliage(base + Vector3::z() * (trunk_h + r * 0.9), r, label);
    }
}

// ---------------------------------------------------------------------------
// Randomised layouts (`scene.layout = "random"`): the same kind of site, drawn
// from a seed. `generate` above is untouched: the built-in scene stays bit for
// bit what it was.

/// The kind of the target building of a random layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetKind {
    /// One rectangular block.
    Block,
    /// Two wings in an L (wings of different heights).
    LShape,
    /// Four wings round an open courtyard.
    Courtyard,
    /// Two blocks joined above a gateway: a passage through the building.
    Arch,
    /// A block joined to a smaller neighbour by an elevated footbridge.
    Bridged,
}

impl TargetKind {
    const ALL: [TargetKind; 5] = [
        TargetKind::Block,
        TargetKind::LShape,
        TargetKind::Courtyard,
        TargetKind::Arch,
        TargetKind::Bridged,
    ];
}

/// An axis-aligned box of a building, in the building's frame: x, y metres
/// from the building's centre along its yaw, z the local ENU height, metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BoxPart {
    /// Lower corner (building frame x, y; ENU z), metres.
    pub min_m: [f64; 3],
    /// Upper corner (building frame x, y; ENU z), metres.
    pub max_m: [f64; 3],
    /// True for a part that stands on the ground (a wing); false for a roof
    /// slab, a gateway deck or a footbridge.
    pub on_ground: bool,
}

impl BoxPart {
    fn contains(&self, p: &Point3<f64>, eps: f64) -> bool {
        (0..3).all(|k| p[k] >= self.min_m[k] - eps && p[k] <= self.max_m[k] + eps)
    }

    /// Horizontal distance from (x, y) (building frame) to the footprint, metres.
    fn footprint_distance_m(&self, x: f64, y: f64) -> f64 {
        let dx = (self.min_m[0] - x).max(x - self.max_m[0]).max(0.0);
        let dy = (self.min_m[1] - y).max(y - self.max_m[1]).max(0.0);
        dx.hypot(dy)
    }
}

/// The ground of a random layout:
/// z(x, y) = slope_x·x + slope_y·y + amplitude·sin(x / wavelength_x)·cos(y / wavelength_y), metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GroundShape {
    /// Rise over run along x (east).
    pub slope_x: f64,
    /// Rise over run along y (north).
    pub slope_y: f64,
    /// Undulation amplitude, metres.
    pub amplitude_m: f64,
    /// Undulation length along x, metres (per radian).
    pub wavelength_x_m: f64,
    /// Undulation length along y, metres (per radian).
    pub wavelength_y_m: f64,
}

impl GroundShape {
    /// Ground elevation at (x, y), local ENU metres.
    pub fn z_m(&self, x: f64, y: f64) -> f64 {
        self.slope_x * x
            + self.slope_y * y
            + self.amplitude_m * (x / self.wavelength_x_m).sin() * (y / self.wavelength_y_m).cos()
    }

    /// Magnitude of the planar slope (rise over run, undulation left out).
    pub fn slope(&self) -> f64 {
        self.slope_x.hypot(self.slope_y)
    }

    fn normal(&self, x: f64, y: f64) -> Vector3<f64> {
        let h = 1e-3;
        let gx = (self.z_m(x + h, y) - self.z_m(x - h, y)) / (2.0 * h);
        let gy = (self.z_m(x, y + h) - self.z_m(x, y - h)) / (2.0 * h);
        Vector3::new(-gx, -gy, 1.0).normalize()
    }
}

/// A building of a random layout: boxes in its own frame, placed and turned.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BuildingSpec {
    /// Centre of the building frame, local ENU x, y metres.
    pub centre_m: [f64; 2],
    /// Rotation of the building frame about +z (counter-clockwise from east), radians.
    pub yaw_rad: f64,
    /// Its boxes (wings, roof slabs, decks, bridges).
    pub parts: Vec<BoxPart>,
    /// Roof overhang beyond the walls, metres (0: none).
    pub overhang_m: f64,
    /// A chimney on the roof: building-frame x, y, the roof's ENU z, metres
    /// (radius, height follow).
    pub chimney: Option<[f64; 3]>,
    /// Chimney radius and height, metres.
    pub chimney_size_m: [f64; 2],
}

impl BuildingSpec {
    fn to_world(&self, p: &Point3<f64>) -> Point3<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        Point3::new(
            self.centre_m[0] + c * p.x - s * p.y,
            self.centre_m[1] + s * p.x + c * p.y,
            p.z,
        )
    }

    fn to_local(&self, p: &Point3<f64>) -> Point3<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (p.x - self.centre_m[0], p.y - self.centre_m[1]);
        Point3::new(c * dx + s * dy, -s * dx + c * dy, p.z)
    }

    fn rotate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// Whether the world point is inside (or on) one of its boxes.
    fn contains_world(&self, p: &Point3<f64>) -> bool {
        let q = self.to_local(p);
        self.parts.iter().any(|b| b.contains(&q, 0.0))
    }

    /// Radius of the horizontal circle about the centre that holds every box, metres.
    pub fn radius_m(&self) -> f64 {
        self.parts
            .iter()
            .flat_map(|b| {
                [
                    (b.min_m[0], b.min_m[1]),
                    (b.min_m[0], b.max_m[1]),
                    (b.max_m[0], b.min_m[1]),
                    (b.max_m[0], b.max_m[1]),
                ]
            })
            .map(|(x, y)| x.hypot(y))
            .fold(0.0, f64::max)
    }

    /// Least horizontal distance from the world point (x, y) to a wing's
    /// footprint (the ground-standing boxes' walls), metres.
    pub fn wall_distance_m(&self, x: f64, y: f64) -> f64 {
        let q = self.to_local(&Point3::new(x, y, 0.0));
        self.parts
            .iter()
            .filter(|b| b.on_ground)
            .map(|b| b.footprint_distance_m(q.x, q.y))
            .fold(f64::INFINITY, f64::min)
    }

    /// Least horizontal distance from the world point (x, y) to any box, metres.
    fn distance_m(&self, x: f64, y: f64) -> f64 {
        let q = self.to_local(&Point3::new(x, y, 0.0));
        self.parts
            .iter()
            .map(|b| b.footprint_distance_m(q.x, q.y))
            .fold(f64::INFINITY, f64::min)
    }
}

/// A free-standing tower: a mast, with a tank on top or not.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TowerSpec {
    /// Foot of the mast's axis, local ENU x, y metres.
    pub centre_m: [f64; 2],
    /// Mast radius and height, metres.
    pub mast_m: [f64; 2],
    /// Tank radius and height on top of the mast, metres (None: a bare mast).
    pub tank_m: Option<[f64; 2]>,
}

impl TowerSpec {
    /// Largest horizontal radius, metres.
    pub fn radius_m(&self) -> f64 {
        self.tank_m
            .map_or(self.mast_m[0], |t| t[0].max(self.mast_m[0]))
    }
}

/// A tree: trunk and an ellipsoidal foliage shell.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TreeSpec {
    /// Foot of the trunk, local ENU x, y metres.
    pub centre_m: [f64; 2],
    /// Crown radius (horizontal), metres.
    pub crown_m: f64,
    /// Trunk height below the crown, metres.
    pub trunk_m: f64,
}

/// A random layout: what [`generate_random`] builds for a seed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Layout {
    /// The seed it was drawn from.
    pub seed: u64,
    /// The ground surface.
    pub ground: GroundShape,
    /// Kind of the target building.
    pub kind: TargetKind,
    /// The target building (at the site centre).
    pub target: BuildingSpec,
    /// Other, smaller buildings (obstacles).
    pub others: Vec<BuildingSpec>,
    /// Free-standing towers (obstacles).
    pub towers: Vec<TowerSpec>,
    /// Trees (obstacles, some close to the target's walls).
    pub trees: Vec<TreeSpec>,
}

/// What a layout has, for the corpus table and the tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LayoutFeatures {
    /// Kind of the target building.
    pub kind: TargetKind,
    /// Free-standing towers.
    pub towers: usize,
    /// Trees whose crown is within 2 m (horizontally) of the target's walls.
    pub trees_near_walls: usize,
    /// Planar ground slope ≥ [`STEEP_SLOPE`].
    pub steep_ground: bool,
    /// Buildings, the target's neighbour across a footbridge included.
    pub buildings: usize,
    /// The target's roof overhangs its walls.
    pub overhang: bool,
}

/// Rise over run from which a layout's ground counts as steep (≈ 11.3°).
pub const STEEP_SLOPE: f64 = 0.2;

impl Layout {
    /// The layout's features, measured from its geometry.
    pub fn features(&self) -> LayoutFeatures {
        LayoutFeatures {
            kind: self.kind,
            towers: self.towers.len(),
            trees_near_walls: self
                .trees
                .iter()
                .filter(|t| {
                    self.target.wall_distance_m(t.centre_m[0], t.centre_m[1]) - t.crown_m <= 2.0
                })
                .count(),
            steep_ground: self.ground.slope() >= STEEP_SLOPE,
            buildings: 1 + self.others.len() + usize::from(self.kind == TargetKind::Bridged),
            overhang: self.target.overhang_m > 0.0,
        }
    }
}

/// Lowest and highest ground under a building-frame rectangle, metres.
fn ground_range(g: &GroundShape, spec: &BuildingSpec, lo: [f64; 2], hi: [f64; 2]) -> (f64, f64) {
    let n = 8;
    let mut r = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..=n {
        for j in 0..=n {
            let x = lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64;
            let y = lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64;
            let w = spec.to_world(&Point3::new(x, y, 0.0));
            let z = g.z_m(w.x, w.y);
            r = (r.0.min(z), r.1.max(z));
        }
    }
    r
}

/// Wings in plan (building frame: [x0, y0, x1, y1], eaves height above the
/// ground at the footprint's centre) → ground-standing boxes, each at least
/// 2.5 m above the highest ground under it.
fn wings(g: &GroundShape, spec: &BuildingSpec, plan: &[([f64; 4], f64)]) -> Vec<BoxPart> {
    let all = BoxPart {
        min_m: [
            plan.iter().map(|w| w.0[0]).fold(f64::INFINITY, f64::min),
            plan.iter().map(|w| w.0[1]).fold(f64::INFINITY, f64::min),
            0.0,
        ],
        max_m: [
            plan.iter()
                .map(|w| w.0[2])
                .fold(f64::NEG_INFINITY, f64::max),
            plan.iter()
                .map(|w| w.0[3])
                .fold(f64::NEG_INFINITY, f64::max),
            0.0,
        ],
        on_ground: true,
    };
    let (base, _) = ground_range(
        g,
        spec,
        [all.min_m[0], all.min_m[1]],
        [all.max_m[0], all.max_m[1]],
    );
    plan.iter()
        .map(|&(r, h)| {
            let (_, top_ground) = ground_range(g, spec, [r[0], r[1]], [r[2], r[3]]);
            let c = spec.to_world(&Point3::new(0.5 * (r[0] + r[2]), 0.5 * (r[1] + r[3]), 0.0));
            let top = (g.z_m(c.x, c.y) + h).max(top_ground + 2.5);
            BoxPart {
                min_m: [r[0], r[1], base - 0.2],
                max_m: [r[2], r[3], top],
                on_ground: true,
            }
        })
        .collect()
}

/// Roof slabs over every wing, grown by the overhang, 0.3 m thick.
fn roof_slabs(parts: &[BoxPart], overhang_m: f64) -> Vec<BoxPart> {
    parts
        .iter()
        .filter(|b| b.on_ground)
        .map(|b| BoxPart {
            min_m: [b.min_m[0] - overhang_m, b.min_m[1] - overhang_m, b.max_m[2]],
            max_m: [
                b.max_m[0] + overhang_m,
                b.max_m[1] + overhang_m,
                b.max_m[2] + SLAB_M,
            ],
            on_ground: false,
        })
        .collect()
}

fn recentre(plan: &mut [([f64; 4], f64)]) -> [f64; 2] {
    let x0 = plan.iter().map(|w| w.0[0]).fold(f64::INFINITY, f64::min);
    let x1 = plan
        .iter()
        .map(|w| w.0[2])
        .fold(f64::NEG_INFINITY, f64::max);
    let y0 = plan.iter().map(|w| w.0[1]).fold(f64::INFINITY, f64::min);
    let y1 = plan
        .iter()
        .map(|w| w.0[3])
        .fold(f64::NEG_INFINITY, f64::max);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    for w in plan.iter_mut() {
        w.0[0] -= cx;
        w.0[2] -= cx;
        w.0[1] -= cy;
        w.0[3] -= cy;
    }
    [cx, cy]
}

/// Draws the layout of a seed (no points yet): same seed, same layout.
///
/// The draws come in a fixed order, each step below taking the next ones:
/// the ground, the target's kind and yaw, its wings, the part that joins
/// them (an arch's deck, a footbridge), its eaves, its chimney, then the
/// towers, the other buildings and the trees.
pub fn random_layout(seed: u64) -> Layout {
    // A stream of its own, so that the layout does not depend on how many
    // points are sampled.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5ca9_1a40_u64.rotate_left(32));
    let ground = draw_ground(&mut rng);
    let kind = TargetKind::ALL[rng.random_range(0..TargetKind::ALL.len())];
    let target = draw_target(&mut rng, kind, &ground);
    let mut placer = Placer {
        placed: vec![([0.0, 0.0], target.radius_m())],
    };
    let towers = draw_towers(&mut rng, &mut placer);
    let others = draw_other_buildings(&mut rng, &mut placer, &ground, &target);
    let mut trees = Vec::new();
    let site = TreeSite {
        placed: &placer.placed,
        others: &others,
        target: &target,
    };
    site.draw_wall_trees(&mut rng, &mut trees);
    site.draw_free_trees(&mut rng, &mut trees);
    Layout {
        seed,
        ground,
        kind,
        target,
        others,
        towers,
        trees,
    }
}

/// A layout's ground: a planar slope up to 0.35 in any direction, with
/// undulations up to 0.8 m.
fn draw_ground(rng: &mut ChaCha8Rng) -> GroundShape {
    let slope = rng.random_range(0.0..0.35);
    let dir = rng.random_range(0.0..std::f64::consts::TAU);
    GroundShape {
        slope_x: slope * dir.cos(),
        slope_y: slope * dir.sin(),
        amplitude_m: rng.random_range(0.0..0.8),
        wavelength_x_m: rng.random_range(6.0..14.0),
        wavelength_y_m: rng.random_range(6.0..14.0),
    }
}

/// A building frame at `centre_m` with a drawn yaw, no parts yet.
fn draw_frame(rng: &mut ChaCha8Rng, centre_m: [f64; 2]) -> BuildingSpec {
    BuildingSpec {
        centre_m,
        yaw_rad: rng.random_range(0.0..std::f64::consts::PI),
        parts: Vec::new(),
        overhang_m: 0.0,
        chimney: None,
        chimney_size_m: [0.0, 0.0],
    }
}

/// The target building of a `kind` at the site centre: its frame, wings,
/// joining part, eaves and chimney.
fn draw_target(rng: &mut ChaCha8Rng, kind: TargetKind, ground: &GroundShape) -> BuildingSpec {
    let mut target = draw_frame(rng, [0.0, 0.0]);
    let mut plan = draw_wing_plan(rng, kind);
    recentre(&mut plan);
    target.parts = wings(ground, &target, &plan);
    let mut extra: Vec<BoxPart> = draw_joint(rng, kind, ground, &target).into_iter().collect();
    if rng.random_bool(0.6) {
        target.overhang_m = rng.random_range(0.3..0.8);
        let deck = extra.first().filter(|_| kind == TargetKind::Arch);
        let slabs = eaves_slabs(&target, deck);
        extra.extend(slabs);
    }
    if rng.random_bool(0.5) {
        if let Some((at, size_m)) = draw_chimney(rng, &target) {
            target.chimney = Some(at);
            target.chimney_size_m = size_m;
        }
    }
    target.parts.extend(extra);
    target
}

/// The wings of a target of `kind` in plan (building frame: [x0, y0, x1,
/// y1], eaves height above the ground), not yet centred.
fn draw_wing_plan(rng: &mut ChaCha8Rng, kind: TargetKind) -> Vec<([f64; 4], f64)> {
    match kind {
        TargetKind::Block => {
            let (w, d) = (rng.random_range(14.0..26.0), rng.random_range(9.0..16.0));
            vec![(
                [-w / 2.0, -d / 2.0, w / 2.0, d / 2.0],
                rng.random_range(7.0..14.0),
            )]
        }
        TargetKind::LShape => {
            let (w, d) = (rng.random_range(16.0..26.0), rng.random_range(8.0..11.0));
            let (ww, wl) = (rng.random_range(7.0..10.0), rng.random_range(6.0..12.0));
            let h: f64 = rng.random_range(7.0..13.0);
            let h2: f64 = (h + rng.random_range(-2.0..3.0)).max(7.0);
            vec![
                ([-w / 2.0, -d / 2.0, w / 2.0, d / 2.0], h),
                ([w / 2.0 - ww, -d / 2.0, w / 2.0, d / 2.0 + wl], h2),
            ]
        }
        TargetKind::Courtyard => {
            let (w, d) = (rng.random_range(20.0..28.0), rng.random_range(18.0..26.0));
            let t = rng.random_range(5.0..7.0);
            let h = rng.random_range(7.0..13.0);
            vec![
                ([-w / 2.0, -d / 2.0, w / 2.0, -d / 2.0 + t], h),
                ([-w / 2.0, d / 2.0 - t, w / 2.0, d / 2.0], h),
                ([-w / 2.0, -d / 2.0 + t, -w / 2.0 + t, d / 2.0 - t], h),
                ([w / 2.0 - t, -d / 2.0 + t, w / 2.0, d / 2.0 - t], h),
            ]
        }
        TargetKind::Arch => {
            let (ws, d) = (rng.random_range(7.0..11.0), rng.random_range(9.0..14.0));
            let gap = rng.random_range(4.0..7.0);
            let h = rng.random_range(8.0..14.0);
            vec![
                ([-gap / 2.0 - ws, -d / 2.0, -gap / 2.0, d / 2.0], h),
                ([gap / 2.0, -d / 2.0, gap / 2.0 + ws, d / 2.0], h),
            ]
        }
        TargetKind::Bridged => {
            let (w, d) = (rng.random_range(14.0..22.0), rng.random_range(9.0..14.0));
            let h = rng.random_range(8.5..13.0);
            let (w2, d2) = (rng.random_range(8.0..12.0), rng.random_range(8.0..12.0));
            let h2 = rng.random_range(7.5..h);
            let gap = rng.random_range(6.0..10.0);
            let dy = rng.random_range(-2.0..2.0);
            vec![
                ([-w / 2.0, -d / 2.0, w / 2.0, d / 2.0], h),
                (
                    [
                        w / 2.0 + gap,
                        dy - d2 / 2.0,
                        w / 2.0 + gap + w2,
                        dy + d2 / 2.0,
                    ],
                    h2,
                ),
            ]
        }
    }
}

/// The part that joins a target's two wings, for the kinds that have one:
/// an arch's deck over the passage, a bridged block's footbridge.
fn draw_joint(
    rng: &mut ChaCha8Rng,
    kind: TargetKind,
    ground: &GroundShape,
    target: &BuildingSpec,
) -> Option<BoxPart> {
    match kind {
        TargetKind::Arch => {
            // The deck over the passage, from the passage's height (above the
            // highest ground under it) to the eaves.
            let (west, east) = (target.parts[0], target.parts[1]);
            let (lo, hi) = (
                [west.max_m[0], west.min_m[1]],
                [east.min_m[0], west.max_m[1]],
            );
            let (_, ground_top) = ground_range(ground, target, lo, hi);
            let passage = ground_top + rng.random_range(3.5..5.0);
            let top = west.max_m[2].min(east.max_m[2]).max(passage + 2.5);
            Some(BoxPart {
                min_m: [lo[0], lo[1], passage],
                max_m: [hi[0], hi[1], top],
                on_ground: false,
            })
        }
        TargetKind::Bridged => {
            // A 3 m × 3 m footbridge between the two, 3.5 m or more above the
            // highest ground under it.
            let (a, b) = (target.parts[0], target.parts[1]);
            let yc = (0.5 * (b.min_m[1] + b.max_m[1])).clamp(a.min_m[1] + 1.5, a.max_m[1] - 1.5);
            let (lo, hi) = ([a.max_m[0], yc - 1.5], [b.min_m[0], yc + 1.5]);
            let (_, ground_top) = ground_range(ground, target, lo, hi);
            let low = ground_top + 3.5;
            let high = (a.max_m[2].min(b.max_m[2]) - 3.5).max(low + 0.1);
            let z0 = rng.random_range(low..high);
            Some(BoxPart {
                min_m: [lo[0], lo[1], z0],
                max_m: [hi[0], hi[1], z0 + 3.0],
                on_ground: false,
            })
        }
        _ => None,
    }
}

/// The roof slabs of a target whose eaves overhang by its `overhang_m`:
/// one over every wing and, for an arch, one over its `deck`.
fn eaves_slabs(target: &BuildingSpec, deck: Option<&BoxPart>) -> Vec<BoxPart> {
    let overhang_m = target.overhang_m;
    let mut slabs = roof_slabs(&target.parts, overhang_m);
    if let Some(deck) = deck {
        slabs.push(BoxPart {
            min_m: [deck.min_m[0], deck.min_m[1] - overhang_m, deck.max_m[2]],
            max_m: [
                deck.max_m[0],
                deck.max_m[1] + overhang_m,
                deck.max_m[2] + SLAB_M,
            ],
            on_ground: false,
        });
    }
    slabs
}

/// A chimney on the highest wing wider than 3 m both ways (none if there
/// is no such wing): its foot (building frame x, y, roof z) and its
/// [radius, height], metres.
fn draw_chimney(rng: &mut ChaCha8Rng, target: &BuildingSpec) -> Option<([f64; 3], [f64; 2])> {
    let r = target
        .parts
        .iter()
        .filter(|b| b.max_m[0] - b.min_m[0] > 3.0 && b.max_m[1] - b.min_m[1] > 3.0)
        .max_by(|a, b| a.max_m[2].total_cmp(&b.max_m[2]))
        .copied()?;
    let x = rng.random_range(r.min_m[0] + 1.5..r.max_m[0] - 1.5);
    let y = rng.random_range(r.min_m[1] + 1.5..r.max_m[1] - 1.5);
    let z = r.max_m[2] + if target.overhang_m > 0.0 { SLAB_M } else { 0.0 };
    Some((
        [x, y, z],
        [rng.random_range(0.4..0.7), rng.random_range(1.5..3.0)],
    ))
}

/// Where the towers and other buildings stand round the target, none
/// overlapping: circles (centre, radius, metres), the target's first.
struct Placer {
    placed: Vec<([f64; 2], f64)>,
}

impl Placer {
    /// A place for a circle of radius `r` (metres) at least `gap` from every
    /// circle placed so far and inside the site, from up to 60 draws; the
    /// circle is placed there.
    fn place(&mut self, rng: &mut ChaCha8Rng, r: f64, gap: f64) -> Option<[f64; 2]> {
        let target_r = self.placed[0].1;
        for _ in 0..60 {
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let d = rng.random_range(target_r + r + gap..(target_r + r + gap).max(37.0 - r) + 0.1);
            let p = [d * a.cos(), d * a.sin()];
            let inside =
                p[0].abs() <= HALF_EXTENT_M - r - 1.0 && p[1].abs() <= HALF_EXTENT_M - r - 1.0;
            let clear = self
                .placed
                .iter()
                .all(|(q, rq)| (p[0] - q[0]).hypot(p[1] - q[1]) >= r + rq + gap);
            if inside && clear {
                self.placed.push((p, r));
                return Some(p);
            }
        }
        None
    }
}

/// Up to two towers (a mast with a tank, or a taller bare mast), each 6 m or
/// more clear of the rest.
fn draw_towers(rng: &mut ChaCha8Rng, placer: &mut Placer) -> Vec<TowerSpec> {
    let n_towers = [0, 1, 1, 2][rng.random_range(0..4)];
    let mut towers = Vec::new();
    for _ in 0..n_towers {
        let t = if rng.random_bool(0.6) {
            TowerSpec {
                centre_m: [0.0, 0.0],
                mast_m: [rng.random_range(0.5..0.9), rng.random_range(10.0..18.0)],
                tank_m: Some([rng.random_range(2.0..3.0), rng.random_range(3.0..4.5)]),
            }
        } else {
            TowerSpec {
                centre_m: [0.0, 0.0],
                mast_m: [rng.random_range(1.0..1.6), rng.random_range(15.0..25.0)],
                tank_m: None,
            }
        };
        if let Some(p) = placer.place(rng, t.radius_m(), 6.0) {
            towers.push(TowerSpec { centre_m: p, ..t });
        }
    }
    towers
}

/// The bounding rectangle of a building's wings (its ground-standing
/// boxes), building frame: ([x0, y0], [x1, y1]), metres.
fn wing_bounds_m(spec: &BuildingSpec) -> ([f64; 2], [f64; 2]) {
    spec.parts.iter().filter(|p| p.on_ground).fold(
        (
            [f64::INFINITY, f64::INFINITY],
            [f64::NEG_INFINITY, f64::NEG_INFINITY],
        ),
        |(lo, hi), p| {
            (
                [lo[0].min(p.min_m[0]), lo[1].min(p.min_m[1])],
                [hi[0].max(p.max_m[0]), hi[1].max(p.max_m[1])],
            )
        },
    )
}

/// Up to three smaller one-box buildings, each 5 m or more clear of the
/// rest, no wider, deeper or taller than most of the target.
fn draw_other_buildings(
    rng: &mut ChaCha8Rng,
    placer: &mut Placer,
    ground: &GroundShape,
    target: &BuildingSpec,
) -> Vec<BuildingSpec> {
    let (lo, hi) = wing_bounds_m(target);
    let (tw, td) = (hi[0] - lo[0], hi[1] - lo[1]);
    let target_h = target
        .parts
        .iter()
        .filter(|b| b.on_ground)
        .map(|b| b.max_m[2] - b.min_m[2])
        .fold(0.0, f64::max);
    let n_others = rng.random_range(0..=3);
    let mut others = Vec::new();
    for _ in 0..n_others {
        let w = rng.random_range(6.0..(0.6 * tw).max(7.0));
        let d = rng.random_range(5.0..(0.6 * td).max(6.0));
        let h = rng.random_range(4.0..(0.7 * target_h).max(5.0));
        let r = 0.5 * w.hypot(d);
        let Some(p) = placer.place(rng, r, 5.0) else {
            continue;
        };
        let mut spec = draw_frame(rng, p);
        spec.parts = wings(
            ground,
            &spec,
            &[([-w / 2.0, -d / 2.0, w / 2.0, d / 2.0], h)],
        );
        others.push(spec);
    }
    others
}

/// What the trees of a layout must keep clear of: the placed circles (the
/// target's first), the other buildings and the target.
struct TreeSite<'a> {
    placed: &'a [([f64; 2], f64)],
    others: &'a [BuildingSpec],
    target: &'a BuildingSpec,
}

impl TreeSite<'_> {
    /// Whether a crown of radius `r` at (x, y) (metres) is inside the site
    /// and clear of the towers and other buildings by 2 m, and of the
    /// `trees` so far by 1 m (the target is each caller's own test).
    fn clear_of_obstacles(&self, trees: &[TreeSpec], x: f64, y: f64, r: f64) -> bool {
        x.abs() <= HALF_EXTENT_M - r - 1.0
            && y.abs() <= HALF_EXTENT_M - r - 1.0
            && self.placed[1..]
                .iter()
                .all(|(q, rq)| (x - q[0]).hypot(y - q[1]) >= r + rq + 2.0)
            && self.others.iter().all(|o| o.distance_m(x, y) >= r + 2.0)
            && trees
                .iter()
                .all(|t| (x - t.centre_m[0]).hypot(y - t.centre_m[1]) >= r + t.crown_m + 1.0)
    }

    /// Up to three trees hugging the target's walls: crown 0.7–2 m from a
    /// wing's wall or the eaves, clear of every box by 0.7 m; 40 draws each.
    fn draw_wall_trees(&self, rng: &mut ChaCha8Rng, trees: &mut Vec<TreeSpec>) {
        let target = self.target;
        let n_near = [0, 1, 2, 3][rng.random_range(0..4)];
        let wings_only: Vec<BoxPart> = target
            .parts
            .iter()
            .filter(|b| b.on_ground)
            .copied()
            .collect();
        for _ in 0..n_near {
            for _ in 0..40 {
                let r = rng.random_range(2.0..3.2);
                let trunk = rng.random_range(2.0..3.2);
                let wing = wings_only[rng.random_range(0..wings_only.len())];
                let side = rng.random_range(0..4);
                let s = rng.random_range(0.15..0.85);
                let gap = rng.random_range((target.overhang_m + 0.7)..2.0);
                let (x, y) = match side {
                    0 => (
                        wing.min_m[0] + s * (wing.max_m[0] - wing.min_m[0]),
                        wing.min_m[1] - gap - r,
                    ),
                    1 => (
                        wing.max_m[0] + gap + r,
                        wing.min_m[1] + s * (wing.max_m[1] - wing.min_m[1]),
                    ),
                    2 => (
                        wing.min_m[0] + s * (wing.max_m[0] - wing.min_m[0]),
                        wing.max_m[1] + gap + r,
                    ),
                    _ => (
                        wing.min_m[0] - gap - r,
                        wing.min_m[1] + s * (wing.max_m[1] - wing.min_m[1]),
                    ),
                };
                let w = target.to_world(&Point3::new(x, y, 0.0));
                // Clear of every box (walls, eaves, decks) by 0.7 m, and of the rest.
                if target.distance_m(w.x, w.y) >= r + 0.7
                    && self.clear_of_obstacles(trees, w.x, w.y, r)
                {
                    trees.push(TreeSpec {
                        centre_m: [w.x, w.y],
                        crown_m: r,
                        trunk_m: trunk,
                    });
                    break;
                }
            }
        }
    }

    /// Three to eight trees anywhere 3 m or more clear of the target and
    /// clear of the rest; 40 draws each.
    fn draw_free_trees(&self, rng: &mut ChaCha8Rng, trees: &mut Vec<TreeSpec>) {
        let n_free = rng.random_range(3..=8);
        for _ in 0..n_free {
            for _ in 0..40 {
                let r = rng.random_range(2.0..3.5);
                let trunk = rng.random_range(2.0..3.2);
                let x = rng.random_range(-HALF_EXTENT_M..HALF_EXTENT_M);
                let y = rng.random_range(-HALF_EXTENT_M..HALF_EXTENT_M);
                if self.target.distance_m(x, y) >= r + 3.0
                    && self.clear_of_obstacles(trees, x, y, r)
                {
                    trees.push(TreeSpec {
                        centre_m: [x, y],
                        crown_m: r,
                        trunk_m: trunk,
                    });
                    break;
                }
            }
        }
    }
}

/// Jittered grid on the parallelogram `o + s·u + t·v`, s, t in [0, 1].
fn rect_points(
    rng: &mut ChaCha8Rng,
    o: Point3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    spacing_m: f64,
) -> Vec<Point3<f64>> {
    let nu = (u.norm() / spacing_m).ceil().max(1.0) as usize;
    let nv = (v.norm() / spacing_m).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            let s = (i as f64 + rng.random::<f64>()) / nu as f64;
            let t = (j as f64 + rng.random::<f64>()) / nv as f64;
            out.push(o + u * s + v * t);
        }
    }
    out
}

impl Builder {
    /// The exposed surface of a building's union of boxes: every face of
    /// every box, less what lies inside another box or under the ground; a
    /// face shared by two boxes in one plane is sampled once.
    fn building(
        &mut self,
        spec: &BuildingSpec,
        ground: &GroundShape,
        label: SyntheticLabel,
        wall: Rgb8,
        roof: Rgb8,
    ) {
        let eps = 1e-6;
        for (i, b) in spec.parts.iter().enumerate() {
            let lo = Point3::from(b.min_m);
            let hi = Point3::from(b.max_m);
            let d = hi - lo;
            let (ex, ey, ez) = (Vector3::x() * d.x, Vector3::y() * d.y, Vector3::z() * d.z);
            let faces = [
                (lo, ey, ez, -Vector3::x()),
                (lo + ex, ey, ez, Vector3::x()),
                (lo, ex, ez, -Vector3::y()),
                (lo + ey, ex, ez, Vector3::y()),
                (lo, ex, ey, -Vector3::z()),
                (lo + ez, ex, ey, Vector3::z()),
            ];
            for (o, u, v, n) in faces {
                let spacing = if u.norm().min(v.norm()) < 0.5 {
                    0.1
                } else {
                    0.2
                };
                let colour = if n.z > 0.5 { roof } else { wall };
                for p in rect_points(&mut self.rng, o, u, v, spacing) {
                    let out = p + n * eps * 10.0;
                    let hidden = spec
                        .parts
                        .iter()
                        .enumerate()
                        .any(|(j, c)| j != i && c.contains(&out, eps));
                    // A coplanar face of an earlier box owns the shared part.
                    let duplicate = spec.parts[..i]
                        .iter()
                        .any(|c| c.contains(&p, eps) && !c.contains(&out, eps));
                    if hidden || duplicate {
                        continue;
                    }
                    let w = spec.to_world(&p);
                    if w.z < ground.z_m(w.x, w.y) {
                        continue; // below ground: not scanned
                    }
                    self.push(w, spec.rotate(&n), label, colour);
                }
            }
        }
        if let Some(c) = spec.chimney {
            self.chimney(spec.to_world(&Point3::from(c)), spec.chimney_size_m, label);
        }
    }
}

/// Generates the scene of a random layout ([`random_layout`]) for a seed:
/// the same kind of site as [`generate`] (80 m × 80 m, LiDAR-like sampling
/// and noise, outliers), drawn from the seed. Same seed, same cloud, bit for
/// bit. The target building (label [`SyntheticLabel::Building`]) stands at
/// the site centre; other buildings are [`SyntheticLabel::OtherBuilding`].
pub fn generate_random(seed: u64) -> SyntheticScene {
    let layout = random_layout(seed);
    let g = layout.ground;
    let mut b = Builder::new(seed);
    let buildings: Vec<&BuildingSpec> = std::iter::once(&layout.target)
        .chain(&layout.others)
        .collect();
    b.ground(&g, |p| buildings.iter().any(|s| s.contains_world(p)));
    b.building(
        &layout.target,
        &g,
        SyntheticLabel::Building,
        [190, 170, 150],
        [120, 60, 50],
    );
    for (k, o) in layout.others.iter().enumerate() {
        b.building(
            o,
            &g,
            SyntheticLabel::OtherBuilding(k as u16),
            [170, 170, 160],
            [90, 90, 100],
        );
    }
    for t in &layout.towers {
        b.tower(t, &g);
    }
    for (id, t) in layout.trees.iter().enumerate() {
        b.tree(t, SyntheticLabel::Tree(id as u16), &g);
    }
    // Outliers: 0.05 % in the air, and a few below the ground (multipath).
    let (air, below) = (b.positions.len() / 2000, b.positions.len() / 20000);
    b.outliers(&g, air, below);
    let (outline, height_m) = target_outline(&layout.target);
    b.into_scene(outline, height_m, Some(layout))
}

/// A random target's outline (its wings' turned bounding rectangle, local
/// ENU x/y metres, counter-clockwise) and its eaves' height above its base
/// (the highest eaves, metres).
fn target_outline(t: &BuildingSpec) -> (Vec<[f64; 2]>, f64) {
    let ([x0, y0], [x1, y1]) = wing_bounds_m(t);
    let outline: Vec<[f64; 2]> = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
        .iter()
        .map(|c| {
            let w = t.to_world(&Point3::new(c[0], c[1], 0.0));
            [w.x, w.y]
        })
        .collect();
    let wings = t.parts.iter().filter(|p| p.on_ground);
    let base = wings
        .clone()
        .map(|p| p.min_m[2])
        .fold(f64::INFINITY, f64::min)
        + 0.2;
    let top = wings.map(|p| p.max_m[2]).fold(f64::NEG_INFINITY, f64::max);
    (outline, top - base)
}

impl Builder {
    /// A tower of a random layout: its mast, sunk into the slope so that no
    /// side floats above the ground, then its tank or a cap on the mast.
    fn tower(&mut self, t: &TowerSpec, g: &GroundShape) {
        let [r, h] = t.mast_m;
        let sink = r * g.slope() + 0.3;
        let foot = Point3::new(
            t.centre_m[0],
            t.centre_m[1],
            g.z_m(t.centre_m[0], t.centre_m[1]),
        );
        let start = self.positions.len();
        self.cylinder(
            foot - Vector3::z() * sink,
            r,
            h + sink,
            0.15,
            SyntheticLabel::Tower,
            [170, 170, 180],
        );
        self.drop_below_ground(start, g);
        let top = foot + Vector3::z() * h;
        match t.tank_m {
            Some(size_m) => self.tank(top, size_m),
            None => self.disc(top, r, 0.15, true, SyntheticLabel::Tower, [170, 170, 180]),
        }
    }

    /// A tree of a random layout: its trunk, sunk 0.3 m into the ground,
    /// and its foliage.
    fn tree(&mut self, t: &TreeSpec, label: SyntheticLabel, g: &GroundShape) {
        let (x, y, r) = (t.centre_m[0], t.centre_m[1], t.crown_m);
        let base = Point3::new(x, y, g.z_m(x, y));
        let start = self.positions.len();
        self.cylinder(
            base - Vector3::z() * 0.3,
            0.2,
            t.trunk_m + 0.8,
            0.1,
            label,
            [90, 60, 40],
        );
        self.drop_below_ground(start, g);
        self.foliage(base + Vector3::z() * (t.trunk_m + r * 0.9), r, label);
    }

    /// Drops the points pushed since `start` that lie below the ground.
    fn drop_below_ground(&mut self, start: usize, g: &GroundShape) {
        let mut k = start;
        for i in start..self.positions.len() {
            let p = self.positions[i];
            if p.z >= g.z_m(p.x, p.y) {
                self.positions.swap(k, i);
                self.normals.swap(k, i);
                self.labels.swap(k, i);
                self.colors.swap(k, i);
                k += 1;
            }
        }
        self.positions.truncate(k);
        self.normals.truncate(k);
        self.labels.truncate(k);
        self.colors.truncate(k);
    }
}
