//! Surface cells: a linear octree over the target's points (thesis 3.3.3).
//!
//! The root is the cube that holds the target's bounding box, with edge
//! L = max extent. It is split `depth = ⌈log₂(L / cell_m)⌉` times, so a leaf has
//! edge `L / 2^depth ≤ cell_m`. A point's leaf is given by its integer grid
//! coordinates (i, j, k) at that depth; the leaf's Morton code interleaves their
//! bits, so sorting leaves by Morton code lists them in the depth-first order of
//! the octree. Every occupied leaf is one surface cell with
//!
//! - centroid c = (1/n) Σ pᵢ,
//! - normal  n̂ = Σ nᵢ / ‖Σ nᵢ‖ (the mean of the points' outward unit normals;
//!   when the normals cancel — a sheet scanned from both sides — the cell takes
//!   the normal of its first point),
//! - its point count n and the indices of its points.
//!
//! The order (Morton code, then point index within a cell) depends only on the
//! input, so cells and their ids are deterministic.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

/// One surface cell, local ENU metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SurfaceCell {
    /// Centroid of the cell's points, metres.
    pub centroid_m: [f64; 3],
    /// Outward unit normal (mean of the points' normals, normalised).
    pub normal: [f64; 3],
    /// Number of target points in the cell.
    pub points: u32,
    /// Radius of the ball around the centroid that holds every point, metres.
    pub radius_m: f64,
}

/// The target's surface as octree leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Requested cell size, metres.
    pub cell_m: f64,
    /// Actual leaf edge (≤ `cell_m`), metres.
    pub leaf_m: f64,
    /// Octree depth below the root cube.
    pub depth: u32,
    /// Cells in octree (Morton) order.
    pub cells: Vec<SurfaceCell>,
    /// CSR offsets into `point_indices`: cell c holds
    /// `point_indices[cell_start[c]..cell_start[c + 1]]`.
    pub cell_start: Vec<u32>,
    /// Target point indices grouped by cell, ascending within a cell.
    pub point_indices: Vec<u32>,
    /// The cell of every target point.
    pub point_cell: Vec<u32>,
}

impl Surface {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// True when there is no cell.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Indices of the target points in cell `c`.
    pub fn points_of(&self, c: usize) -> &[u32] {
        &self.point_indices[self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
    }
}

/// Spreads the low 21 bits of `v` to every third bit.
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// Morton code of leaf (i, j, k).
pub fn morton(i: u32, j: u32, k: u32) -> u64 {
    spread(i as u64) | spread(j as u64) << 1 | spread(k as u64) << 2
}

/// Builds the surface cells of `points_m` with outward unit `normals`
/// (same length). `cell_m` must be positive (validated with the mission).
/// The octree is capped at depth 21 (2²¹ leaves a side).
pub fn build_surface(points_m: &[Point3<f64>], normals: &[Vector3<f64>], cell_m: f64) -> Surface {
    let empty = Surface {
        cell_m,
        leaf_m: cell_m,
        depth: 0,
        cells: Vec::new(),
        cell_start: vec![0],
        point_indices: Vec::new(),
        point_cell: Vec::new(),
    };
    let Some(first) = points_m.first() else {
        return empty;
    };
    let (lo, hi) = points_m
        .iter()
        .fold((*first, *first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let extent = (hi - lo).max().max(cell_m * 1e-9);
    let depth = ((extent / cell_m).log2().ceil().max(0.0) as u32).min(21);
    let n_side = 1u32 << depth;
    let leaf = extent / n_side as f64;
    let key = |p: &Point3<f64>| {
        let g = |v: f64, o: f64| (((v - o) / leaf).floor().max(0.0) as u32).min(n_side - 1);
        morton(g(p.x, lo.x), g(p.y, lo.y), g(p.z, lo.z))
    };
    let mut order: Vec<(u64, u32)> = points_m
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p), i as u32))
        .collect();
    order.sort_unstable();
    let mut cells = Vec::new();
    let mut cell_start = vec![0u32];
    let mut point_indices = Vec::with_capacity(points_m.len());
    let mut point_cell = vec![0u32; points_m.len()];
    let mut s = 0;
    while s < order.len() {
        let mut e = s;
        while e < order.len() && order[e].0 == order[s].0 {
            e += 1;
        }
        let members = &order[s..e];
        let c = cells.len() as u32;
        let mut sum_p = Vector3::zeros();
        let mut sum_n = Vector3::zeros();
        for &(_, i) in members {
            sum_p += points_m[i as usize].coords;
            sum_n += normals.get(i as usize).copied().unwrap_or_else(Vector3::z);
            point_indices.push(i);
            point_cell[i as usize] = c;
        }
        let centroid = sum_p / members.len() as f64;
        let first_n = normals
            .get(members[0].1 as usize)
            .copied()
            .unwrap_or_else(Vector3::z);
        let normal = sum_n
            .try_normalize(1e-3 * members.len() as f64)
            .or_else(|| first_n.try_normalize(1e-12))
            .unwrap_or_else(Vector3::z);
        let radius = members
            .iter()
            .map(|&(_, i)| (points_m[i as usize].coords - centroid).norm())
            .fold(0.0, f64::max);
        cells.push(SurfaceCell {
            centroid_m: centroid.into(),
            normal: normal.into(),
            points: members.len() as u32,
            radius_m: radius,
        });
        cell_start.push(point_indices.len() as u32);
        s = e;
    }
    Surface {
        cell_m,
        leaf_m: leaf,
        depth,
        cells,
        cell_start,
        point_indices,
        point_cell,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves() {
        assert_eq!(morton(1, 0, 0), 1);
        assert_eq!(morton(0, 1, 0), 2);
        assert_eq!(morton(0, 0, 1), 4);
        assert_eq!(morton(3, 3, 3), 63);
    }

    #[test]
    fn a_plane_gives_one_cell_per_leaf() {
        let pts: Vec<Point3<f64>> = (0..400)
            .map(|i| {
                Point3::new(
                    (i % 20) as f64 * 0.1 + 0.05,
                    (i / 20) as f64 * 0.1 + 0.05,
                    0.0,
                )
            })
            .collect();
        let nrm = vec![Vector3::z(); pts.len()];
        let s = build_surface(&pts, &nrm, 0.5);
        // Extent 1.9 m → depth 2 → leaf 0.475 m → 4 × 4 leaves.
        assert_eq!(s.depth, 2);
        assert_eq!(s.len(), 16);
        assert_eq!(s.cells.iter().map(|c| c.points).sum::<u32>(), 400);
        assert!(s.cells.iter().all(|c| (c.normal[2] - 1.0).abs() < 1e-12));
        for c in 0..s.len() {
            for &i in s.points_of(c) {
                assert_eq!(s.point_cell[i as usize] as usize, c);
            }
        }
    }
}
