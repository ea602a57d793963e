//! Candidate viewpoints around the target (thesis 3.3.1).
//!
//! Three primitives, all at the standoff distance s from the target:
//!
//! - **cylinder rings**: the target's vertical bounding cylinder (smallest
//!   circle around its hull's (x, y) vertices, radius r) grown to radius r + s;
//!   ring j at height z_j = z_g + h_j · H (z_g the ground under the target, H
//!   the height of the hull's top above it, h_j from `views.ring_heights`),
//!   `ring_views` poses evenly spaced in azimuth φ_k = 2πk/n, each aimed at the
//!   axis point (x_c, y_c, clamp(z_j, z_min, z_max));
//! - **hemisphere**: `sphere_views` points of a Fibonacci lattice on the upper
//!   half of the sphere about the hull's bounding-box centre c with radius
//!   ρ + s (ρ = the largest distance of a hull vertex from c): for
//!   i = 0..n, cos θ_i = (i + ½)/n, φ_i = i · π(3 − √5); aimed at c;
//! - **surface offsets**: for every surface cell, C = c_cell + s · n̂_cell, aimed
//!   at c_cell; thinned to the first (in cell order) per cube of edge
//!   `surface_spacing_m`.
//!
//! A candidate is dropped when it is inside any keep-out zone (the inflated
//! half-spaces of the target or of an obstacle), below the ground clearance
//! (z < z_g + `vehicle.min_clearance_m`), above `vehicle.max_alt_m`, or when its
//! gimbal pitch is outside the vehicle's limits. Yaw is free (a multirotor
//! turns to any heading). Order: rings (by ring, then azimuth), hemisphere,
//! surface; ids are positions in the kept list.

use std::collections::BTreeSet;

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use super::camera::Pose;
use super::surface::Surface;
use crate::scene::keepout::KeepOut;

/// Where a candidate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "primitive", rename_all = "lowercase")]
pub enum CandidateKind {
    /// Cylinder ring `ring`, azimuth index `index`.
    Ring {
        /// Ring number (order of `views.ring_heights`).
        ring: u32,
        /// Azimuth index.
        index: u32,
    },
    /// Hemisphere lattice point `index`.
    Hemisphere {
        /// Lattice index.
        index: u32,
    },
    /// Surface-offset view of cell `cell`.
    Surface {
        /// Surface cell id.
        cell: u32,
    },
}

/// One candidate viewpoint, local ENU metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Candidate {
    /// Position, yaw and gimbal pitch.
    pub pose: Pose,
    /// The point the camera is aimed at, metres.
    pub look_at_m: [f64; 3],
    /// The primitive it was sampled on.
    pub kind: CandidateKind,
}

/// The sampling settings, in SI units (radians, metres).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateParams {
    /// Standoff from the target's hull or surface, metres.
    pub standoff_m: f64,
    /// Ring heights as fractions of the target's height above its ground.
    pub ring_heights: Vec<f64>,
    /// Views per ring.
    pub ring_views: usize,
    /// Hemisphere views.
    pub sphere_views: usize,
    /// Thinning cube edge of the surface-offset views, metres (0 disables them).
    pub surface_spacing_m: f64,
    /// Lowest gimbal pitch, radians.
    pub pitch_min_rad: f64,
    /// Highest gimbal pitch, radians.
    pub pitch_max_rad: f64,
    /// Highest altitude, metres (local z).
    pub max_alt_m: f64,
    /// Lowest height above the ground under the target, metres.
    pub min_clearance_m: f64,
}

/// How many candidates each filter removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CandidateStats {
    /// Poses sampled on the primitives.
    pub generated: usize,
    /// Inside a keep-out zone.
    pub inside_keep_out: usize,
    /// Below the ground clearance.
    pub below_clearance: usize,
    /// Above the maximum altitude.
    pub above_max_alt: usize,
    /// Gimbal pitch outside the limits.
    pub pitch_out_of_limits: usize,
    /// Removed by the surface-offset thinning.
    pub thinned: usize,
    /// Kept.
    pub kept: usize,
}

/// The target's geometry the primitives are built on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TargetFrame {
    /// Axis of the bounding cylinder (x, y), metres.
    pub axis_xy_m: [f64; 2],
    /// Radius of the hull's bounding cylinder (no margin), metres.
    pub radius_m: f64,
    /// Lowest and highest hull z, metres.
    pub z_range_m: [f64; 2],
    /// Ground elevation under the target, metres.
    pub ground_z_m: f64,
    /// Bounding-box centre of the hull, metres.
    pub centre_m: [f64; 3],
    /// Largest distance of a hull vertex from the centre, metres.
    pub bounding_radius_m: f64,
}

impl TargetFrame {
    /// The frame of the target's keep-out zone (its hull and cylinder; the
    /// inflation margin is taken off again).
    pub fn of(target: &KeepOut, ground_z_m: f64) -> Self {
        let c = target.cylinder;
        let m = target.margin_m;
        let verts: Vec<Point3<f64>> = target
            .hull_vertices_m
            .iter()
            .map(|v| Point3::from(*v))
            .collect();
        let (lo, hi) = verts.iter().fold(
            (
                Point3::from([f64::INFINITY; 3]),
                Point3::from([f64::NEG_INFINITY; 3]),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let centre = if verts.is_empty() {
            Point3::new(c.centre_xy_m[0], c.centre_xy_m[1], ground_z_m)
        } else {
            nalgebra::center(&lo, &hi)
        };
        let rho = verts
            .iter()
            .map(|p| (p - centre).norm())
            .fold(0.0, f64::max);
        Self {
            axis_xy_m: c.centre_xy_m,
            radius_m: (c.radius_m - m).max(0.0),
            z_range_m: [c.z_min_m + m, c.z_max_m - m],
            ground_z_m,
            centre_m: centre.coords.into(),
            bounding_radius_m: rho,
        }
    }
}

/// Samples the primitives and filters the poses.
pub fn generate(
    frame: &TargetFrame,
    surface: &Surface,
    keep_outs: &[KeepOut],
    p: &CandidateParams,
) -> (Vec<Candidate>, CandidateStats) {
    let mut raw: Vec<(Point3<f64>, Point3<f64>, CandidateKind)> = Vec::new();
    let [ax, ay] = frame.axis_xy_m;
    let [z_lo, z_hi] = frame.z_range_m;
    let height = (z_hi - frame.ground_z_m).max(0.0);
    if p.ring_views > 0 {
        let r = frame.radius_m + p.standoff_m;
        for (j, h) in p.ring_heights.iter().enumerate() {
            let z = frame.ground_z_m + h * height;
            let aim = Point3::new(ax, ay, z.clamp(z_lo, z_hi));
            for k in 0..p.ring_views {
                let phi = std::f64::consts::TAU * k as f64 / p.ring_views as f64;
                let pos = Point3::new(ax + r * phi.cos(), ay + r * phi.sin(), z);
                raw.push((
                    pos,
                    aim,
                    CandidateKind::Ring {
                        ring: j as u32,
                        index: k as u32,
                    },
                ));
            }
        }
    }
    if p.sphere_views > 0 {
        let c = Point3::from(frame.centre_m);
        let rho = frame.bounding_radius_m + p.standoff_m;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        for i in 0..p.sphere_views {
            let cz = (i as f64 + 0.5) / p.sphere_views as f64;
            let sz = (1.0 - cz * cz).max(0.0).sqrt();
            let phi = golden * i as f64;
            let pos = c + Vector3::new(sz * phi.cos(), sz * phi.sin(), cz) * rho;
            raw.push((pos, c, CandidateKind::Hemisphere { index: i as u32 }));
        }
    }
    let mut stats = CandidateStats::default();
    if p.surface_spacing_m > 0.0 {
        let mut taken: BTreeSet<[i64; 3]> = BTreeSet::new();
        for (i, cell) in surface.cells.iter().enumerate() {
            let c = Point3::from(cell.centroid_m);
            let pos = c + Vector3::from(cell.normal) * p.standoff_m;
            let k = pos.coords.map(|v| (v / p.surface_spacing_m).floor() as i64);
            if taken.insert([k.x, k.y, k.z]) {
                raw.push((pos, c, CandidateKind::Surface { cell: i as u32 }));
            } else {
                stats.thinned += 1;
            }
        }
    }
    stats.generated = raw.len() + stats.thinned;
    let mut out = Vec::with_capacity(raw.len());
    for (pos, aim, kind) in raw {
        if keep_outs.iter().any(|k| k.contains(&pos)) {
            stats.inside_keep_out += 1;
            continue;
        }
        if pos.z < frame.ground_z_m + p.min_clearance_m {
            stats.below_clearance += 1;
            continue;
        }
        if pos.z > p.max_alt_m {
            stats.above_max_alt += 1;
            continue;
        }
        let Some(pose) = Pose::look_at(pos, aim) else {
            stats.inside_keep_out += 1;
            continue;
        };
        if pose.pitch_rad < p.pitch_min_rad - 1e-12 || pose.pitch_rad > p.pitch_max_rad + 1e-12 {
            stats.pitch_out_of_limits += 1;
            continue;
        }
        out.push(Candidate {
            pose,
            look_at_m: aim.coords.into(),
            kind,
        });
    }
    stats.kept = out.len();
    (out, stats)
}
