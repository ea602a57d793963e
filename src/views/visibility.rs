//! Visibility of the surface cells from each candidate and the viewability
//! matrix A (thesis 3.3.2, eq. 3.1: a_ij = 1 when view j sees cell i).
//!
//! For candidate j at C with boresight f, and target points pᵢ with outward
//! unit normals nᵢ:
//!
//! 1. **frustum culling** — cells whose bounding ball misses the frustum are
//!    skipped; of the rest, a point is kept when it is inside the field of view
//!    and range interval ([`Frustum::contains`]). Points are *not* culled by
//!    their normals: the scene stage's outward orientation can flip a whole
//!    wall (seen on the built-in scene's south wall), and a wall whose normals
//!    point inward must still occlude what is behind it;
//!    Of each cell at most `views.hpr_points_per_cell` points (evenly strided
//!    by index, default 4) are used: the quickhull behind HPR costs about
//!    1 µs per input point, and a few points per cell sample both the cell's
//!    visibility and its surface as an occluder (at 10 cm cells, 4 points are
//!    ~5 cm apart); with 0 every point is used;
//! 2. **hidden-point removal** on the kept subset ([`super::hpr`]);
//! 3. a cell i is **seen** when, with v_i its visible points and n_i its points,
//!    - v_i ≥ max(1, ⌈φ · n_i⌉) (n_i its sampled points), φ = `views.min_visible_fraction` (default ½:
//!      most of the cell is in the picture and unoccluded),
//!    - the **glance angle** between its normal line and the ray to the camera
//!      is below the threshold: |n̂ · (C − c)|/‖C − c‖ ≥ cos α_max (unsigned, for
//!      the same reason; which side of a surface faces the camera is decided by
//!      HPR: the far side of a closed surface is hidden behind its near side,
//!      only a lone sheet counts from both sides),
//!    - its centroid is within the range interval, and
//!    - the segment from its centroid c to C crosses no **other obstacle**: the
//!      obstacle's hull as the polytope {x : nₖ · x ≤ dₖ} (its keep-out
//!      half-spaces with the margin taken off), tested by Cyrus–Beck clipping
//!      of the segment against every plane, after a bounding-sphere check.
//!
//! The result is stored column-wise (CSC: per candidate, the ascending cells it
//! sees), which is exactly the column list a set-cover instance needs; the row
//! counts give each cell's coverability (seen by ≥ 1 candidate).
//!
//! Candidates are processed in parallel (rayon); each worker reuses its
//! buffers, and the output order is the candidate order, so the result is
//! deterministic.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use super::camera::{Camera, Frustum, Pose};
use super::candidates::Candidate;
use super::hpr::{self, HprOutcome, HprScratch};
use super::surface::Surface;
use crate::scene::keepout::KeepOut;

/// Visibility settings in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VisibilityParams {
    /// The camera.
    pub camera: Camera,
    /// Maximum glance angle between a cell normal and the ray to the camera, radians.
    pub glance_max_rad: f64,
    /// HPR radius exponent γ.
    pub hpr_gamma: f64,
    /// Fraction of a cell's (sampled) points that must be visible, (0, 1].
    pub min_visible_fraction: f64,
    /// At most this many points of a cell (evenly strided) enter the HPR and
    /// the visible fraction; 0 uses every point.
    pub hpr_points_per_cell: usize,
}

/// An obstacle as a convex polytope that blocks lines of sight.
#[derive(Debug, Clone, PartialEq)]
pub struct Occluder {
    /// Planes n · x ≤ d (n unit outward), metres.
    pub planes: Vec<(Vector3<f64>, f64)>,
    /// Centre of a ball that holds the polytope, metres.
    pub centre_m: Vector3<f64>,
    /// Radius of that ball, metres.
    pub radius_m: f64,
}

impl Occluder {
    /// The hull of an obstacle keep-out (its half-spaces with the margin removed).
    pub fn of(k: &KeepOut) -> Option<Self> {
        if k.hull_vertices_m.is_empty() || k.half_spaces.is_empty() {
            return None;
        }
        let verts: Vec<Vector3<f64>> = k
            .hull_vertices_m
            .iter()
            .map(|v| Vector3::from(*v))
            .collect();
        let c = verts.iter().fold(Vector3::zeros(), |a, v| a + v) / verts.len() as f64;
        let r = verts.iter().map(|v| (v - c).norm()).fold(0.0, f64::max);
        Some(Self {
            planes: k
                .half_spaces
                .iter()
                .map(|h| (Vector3::from(h.normal), h.offset_m - k.margin_m))
                .collect(),
            centre_m: c,
            radius_m: r,
        })
    }

    /// True when the segment a→b passes through the polytope's interior.
    pub fn blocks(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        if segment_point_distance(a, b, &self.centre_m) > self.radius_m {
            return false;
        }
        let d = b - a;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (n, off) in &self.planes {
            let num = off - n.dot(a);
            let den = n.dot(&d);
            if den.abs() < 1e-15 {
                if num < 0.0 {
                    return false;
                }
            } else {
                let t = num / den;
                if den > 0.0 {
                    t1 = t1.min(t);
                } else {
                    t0 = t0.max(t);
                }
                if t0 >= t1 {
                    return false;
                }
            }
        }
        t1 - t0 > 1e-9
    }
}

fn segment_point_distance(a: &Vector3<f64>, b: &Vector3<f64>, p: &Vector3<f64>) -> f64 {
    crate::spatial::point_segment_distance(&Point3::from(*p), &Point3::from(*a), &Point3::from(*b))
}

/// Counters summed over all candidates.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct VisibilityStats {
    /// Points that passed frustum culling and the per-cell cap (the HPR inputs).
    pub hpr_points: u64,
    /// Points HPR marked visible.
    pub visible_points: u64,
    /// Candidates whose hull failed (counted as seeing nothing).
    pub hull_failures: u32,
    /// (cell, candidate) pairs with enough visible points but rejected by the
    /// glance angle.
    pub rejected_glance: u64,
    /// … rejected by range.
    pub rejected_range: u64,
    /// … rejected because another obstacle blocks the line of sight.
    pub rejected_occluded: u64,
}

/// The viewability matrix A (cells × candidates), binary and sparse, stored
/// by column.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Viewability {
    /// Rows: surface cells.
    pub n_cells: usize,
    /// Columns: candidates.
    pub n_candidates: usize,
    /// CSC column pointers (`n_candidates + 1`): column j holds
    /// `rows[col_start[j]..col_start[j + 1]]`.
    pub col_start: Vec<u32>,
    /// Row (cell) indices, ascending within a column.
    pub rows: Vec<u32>,
    /// Per cell: the number of candidates that see it (row sums of A).
    pub views_per_cell: Vec<u32>,
    /// Counters.
    pub stats: VisibilityStats,
}

impl Viewability {
    /// The cells candidate `j` sees.
    pub fn column(&self, j: usize) -> &[u32] {
        &self.rows[self.col_start[j] as usize..self.col_start[j + 1] as usize]
    }

    /// Number of nonzeros.
    pub fn nnz(&self) -> usize {
        self.rows.len()
    }

    /// Cells seen by at least one candidate.
    pub fn coverable_cells(&self) -> usize {
        self.views_per_cell.iter().filter(|&&c| c > 0).count()
    }

    /// The columns as lists of rows (the set-cover form).
    pub fn columns(&self) -> Vec<Vec<u32>> {
        (0..self.n_candidates)
            .map(|j| self.column(j).to_vec())
            .collect()
    }

    /// The same matrix by row (CSR): (row pointers, column indices).
    pub fn to_csr(&self) -> (Vec<u32>, Vec<u32>) {
        let mut start = vec![0u32; self.n_cells + 1];
        for &r in &self.rows {
            start[r as usize + 1] += 1;
        }
        for i in 0..self.n_cells {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut cols = vec![0u32; self.rows.len()];
        for j in 0..self.n_candidates {
            for &r in self.column(j) {
                cols[fill[r as usize] as usize] = j as u32;
                fill[r as usize] += 1;
            }
        }
        (start, cols)
    }
}

#[derive(Default)]
struct Scratch {
    hpr: HprScratch,
    pts: Vec<Vector3<f64>>,
    cell_of: Vec<u32>,
    visible: Vec<bool>,
    counts: Vec<u32>,
    touched: Vec<u32>,
}

struct Column {
    rows: Vec<u32>,
    stats: VisibilityStats,
}

/// Computes A for `candidates` over the target points `points_m`, grouped
/// into `surface` cells (whose normals the glance test uses), with the `occluders` blocking
/// lines of sight.
pub fn viewability(
    points_m: &[Vector3<f64>],
    surface: &Surface,
    candidates: &[Candidate],
    params: &VisibilityParams,
    occluders: &[Occluder],
) -> Viewability {
    let poses: Vec<Pose> = candidates.iter().map(|c| c.pose).collect();
    viewability_of_poses(points_m, surface, &poses, params, occluders)
}

/// The same visibility model (frustum → HPR → glance → range → occluders)
/// for arbitrary camera poses, e.g. a baseline's images or the attitudes an
/// optimised trajectory actually reaches at its views: column j of the result
/// holds the cells `poses[j]` sees.
pub fn viewability_of_poses(
    points_m: &[Vector3<f64>],
    surface: &Surface,
    poses: &[Pose],
    params: &VisibilityParams,
    occluders: &[Occluder],
) -> Viewability {
    let candidates = poses;
    let (centre, radius) = target_ball(surface);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = candidates.len();
    let step = (total / 10).max(1);
    let columns: Vec<Column> = candidates
        .par_iter()
        .map_init(Scratch::default, |s, pose| {
            let c = column(
                points_m, surface, pose, params, occluders, &centre, radius, s,
            );
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if k.is_multiple_of(step) || k == total {
                crate::progress::report(
                    "visibility",
                    k as u64,
                    total as u64,
                    &format!("{} target cells, camera poses seen", surface.len()),
                );
            }
            c
        })
        .collect();
    let mut col_start = Vec::with_capacity(candidates.len() + 1);
    col_start.push(0u32);
    let mut rows = Vec::new();
    let mut views_per_cell = vec![0u32; surface.len()];
    let mut stats = VisibilityStats::default();
    for c in columns {
        for &r in &c.rows {
            views_per_cell[r as usize] += 1;
        }
        rows.extend_from_slice(&c.rows);
        col_start.push(rows.len() as u32);
        stats.hpr_points += c.stats.hpr_points;
        stats.visible_points += c.stats.visible_points;
        stats.hull_failures += c.stats.hull_failures;
        stats.rejected_glance += c.stats.rejected_glance;
        stats.rejected_range += c.stats.rejected_range;
        stats.rejected_occluded += c.stats.rejected_occluded;
    }
    Viewability {
        n_cells: surface.len(),
        n_candidates: candidates.len(),
        col_start,
        rows,
        views_per_cell,
        stats,
    }
}

/// A ball around the target's cells (centre, radius), for pruning occluders per pose.
fn target_ball(surface: &Surface) -> (Vector3<f64>, f64) {
    let centre = if surface.cells.is_empty() {
        Vector3::zeros()
    } else {
        surface
            .cells
            .iter()
            .fold(Vector3::zeros(), |a, c| a + Vector3::from(c.centroid_m))
            / surface.cells.len() as f64
    };
    let radius = surface
        .cells
        .iter()
        .map(|c| (Vector3::from(c.centroid_m) - centre).norm() + c.radius_m)
        .fold(0.0, f64::max);
    (centre, radius)
}

/// Everything [`viewability`] judges a pose with, as one value: the target
/// points, their surface cells, the camera and thresholds, and the occluders.
/// [`VisibilityModel::cells_seen`] answers "which cells does a camera at this
/// pose see" with exactly the test that built A, so coverage can be recomputed
/// for poses that were actually flown (the dry run's captures).
#[derive(Debug, Clone)]
pub struct VisibilityModel {
    /// Target points, local ENU metres (indexed by the surface cells).
    pub points_m: Vec<Vector3<f64>>,
    /// The surface cells.
    pub surface: Surface,
    /// Camera and thresholds.
    pub params: VisibilityParams,
    /// Line-of-sight blockers.
    pub occluders: Vec<Occluder>,
}

impl VisibilityModel {
    /// The cells (ascending ids) a camera at `pose` sees: column j of A when
    /// `pose` is candidate j's pose.
    pub fn cells_seen(&self, pose: &Pose) -> Vec<u32> {
        let (centre, radius) = target_ball(&self.surface);
        let mut s = Scratch::default();
        column(
            &self.points_m,
            &self.surface,
            pose,
            &self.params,
            &self.occluders,
            &centre,
            radius,
            &mut s,
        )
        .rows
    }
}

/// The stride that takes at most `hpr_points_per_cell` of cell `ci`'s points.
fn stride(surface: &Surface, ci: usize, params: &VisibilityParams) -> usize {
    let n = surface.points_of(ci).len();
    match params.hpr_points_per_cell {
        0 => 1,
        cap => n.div_ceil(cap).max(1),
    }
}

#[allow(clippy::too_many_arguments)] // the per-candidate kernel: plain inputs + scratch
fn column(
    points_m: &[Vector3<f64>],
    surface: &Surface,
    pose: &Pose,
    params: &VisibilityParams,
    occluders: &[Occluder],
    target_centre: &Vector3<f64>,
    target_radius: f64,
    s: &mut Scratch,
) -> Column {
    let mut stats = VisibilityStats::default();
    let c = Vector3::from(pose.position_m);
    let fr = Frustum::new(&params.camera, pose);
    s.pts.clear();
    s.cell_of.clear();
    for (ci, cell) in surface.cells.iter().enumerate() {
        if !fr.may_contain_ball(&Vector3::from(cell.centroid_m), cell.radius_m) {
            continue;
        }
        for &pi in surface
            .points_of(ci)
            .iter()
            .step_by(stride(surface, ci, params))
        {
            let p = &points_m[pi as usize];
            if !fr.contains(p) {
                continue;
            }
            s.pts.push(*p);
            s.cell_of.push(ci as u32);
        }
    }
    stats.hpr_points = s.pts.len() as u64;
    let outcome = hpr::visible(&c, &s.pts, params.hpr_gamma, &mut s.hpr, &mut s.visible);
    if outcome == HprOutcome::HullFailed {
        stats.hull_failures = 1;
    }
    if s.counts.len() != surface.len() {
        s.counts = vec![0; surface.len()];
    }
    s.touched.clear();
    for (k, &v) in s.visible.iter().enumerate() {
        if v {
            let ci = s.cell_of[k] as usize;
            if s.counts[ci] == 0 {
                s.touched.push(ci as u32);
            }
            s.counts[ci] += 1;
        }
    }
    stats.visible_points = s
        .touched
        .iter()
        .map(|&ci| s.counts[ci as usize] as u64)
        .sum();
    s.touched.sort_unstable();
    let near: Vec<&Occluder> = occluders
        .iter()
        .filter(|o| {
            segment_point_distance(&c, target_centre, &o.centre_m) <= o.radius_m + target_radius
        })
        .collect();
    let cos_max = params.glance_max_rad.cos();
    let (rmin, rmax) = (params.camera.min_range_m, params.camera.max_range_m);
    let mut rows = Vec::with_capacity(s.touched.len());
    for &ci in &s.touched {
        let n_vis = std::mem::take(&mut s.counts[ci as usize]);
        let cell = &surface.cells[ci as usize];
        let sampled =
            surface
                .points_of(ci as usize)
                .len()
                .div_ceil(stride(surface, ci as usize, params));
        let need = ((params.min_visible_fraction * sampled as f64).ceil() as u32).max(1);
        if n_vis < need {
            continue;
        }
        let cc = Vector3::from(cell.centroid_m);
        let ray = c - cc;
        let dist = ray.norm();
        if dist < rmin || dist > rmax {
            stats.rejected_range += 1;
            continue;
        }
        if Vector3::from(cell.normal).dot(&ray).abs() < cos_max * dist {
            stats.rejected_glance += 1;
            continue;
        }
        if near.iter().any(|o| o.blocks(&cc, &c)) {
            stats.rejected_occluded += 1;
            continue;
        }
        rows.push(ci);
    }
    Column { rows, stats }
}
