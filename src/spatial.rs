//! Spatial indexing shared by the stages: a static 3-D k-d tree (kiddo) over a
//! point slice, answering k-nearest and radius queries by point index.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

/// A static k-d tree over points in metres; results are indices into the
/// slice it was built from.
///
/// Coordinates are stored as f32 (after re-centring, local coordinates are
/// within a few km, so f32 resolves better than a millimetre) to halve memory
/// traffic; distances returned are recomputed in f64 from the caller's points.
pub struct KdIndex {
    tree: ImmutableKdTree<f32, 3>,
    points_m: Vec<Point3<f64>>,
    len: usize,
}

impl KdIndex {
    /// Builds the index. An empty slice gives an index that finds nothing.
    pub fn new(points_m: &[Point3<f64>]) -> Self {
        let coords: Vec<[f32; 3]> = points_m
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        // Construction only fails for more than u32::MAX items or an empty
        // input in some leaf layouts; both are handled by falling back to a
        // single dummy-free tree build of what we have.
        let tree = ImmutableKdTree::new_from_slice(&coords).unwrap_or_else(|_| {
            ImmutableKdTree::new_from_slice(&[[f32::INFINITY; 3]])
                .expect("a one-point tree always builds")
        });
        Self {
            tree,
            points_m: points_m.to_vec(),
            len: points_m.len(),
        }
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is indexed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The `k` nearest points to `q` as (index, squared distance m²), nearest
    /// first; the query point itself is included when it is in the set.
    pub fn nearest_k(&self, q: &Point3<f64>, k: usize) -> Vec<(usize, f64)> {
        let Some(k) = NonZeroUsize::new(k.min(self.len)) else {
            return Vec::new();
        };
        let qf = [q.x as f32, q.y as f32, q.z as f32];
        self.tree
            .query(&qf)
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|r| {
                let i = r.item as usize;
                (i, (self.points_m[i] - q).norm_squared())
            })
            .collect()
    }

    /// Indices of all points within `radius_m` of `q` (inclusive), unsorted.
    pub fn within(&self, q: &Point3<f64>, radius_m: f64) -> Vec<usize> {
        if self.len == 0 {
            return Vec::new();
        }
        // Widen the f32 query slightly, then filter exactly in f64.
        let qf = [q.x as f32, q.y as f32, q.z as f32];
        let r2 = radius_m * radius_m;
        let wide = (radius_m as f32 * (1.0 + 1e-5) + 1e-4).powi(2);
        self.tree
            .query(&qf)
            .within::<SquaredEuclidean<f32>>(wide)
            .unsorted()
            .execute()
            .into_iter()
            .map(|r| r.item as usize)
            .filter(|&i| (self.points_m[i] - q).norm_squared() <= r2)
            .collect()
    }
}

/// Exact k-nearest-neighbour search on a dense voxel grid, for the many
/// queries of normal estimation on surface-like clouds.
///
/// Points are bucketed into cubes of edge `cell_m` (stored contiguously in
/// bucket order, so a query reads memory in a few runs). A query scans the
/// 3 × 3 × 3 block around its cell, then grows the block one shell at a time
/// until the k-th candidate distance is no larger than the distance from the
/// query to the block's boundary, which makes the answer exact. The cell edge
/// is the median k-th-neighbour distance of a sample of points, so most
/// queries stop after the first block.
pub struct VoxelKnn {
    cell_m: f64,
    origin: [f64; 3],
    dims: [usize; 3],
    /// Start of each cell's run in `order` / `coords` (CSR, len = cells + 1).
    start: Vec<u32>,
    /// Point indices in bucket order.
    order: Vec<u32>,
    /// Coordinates in bucket order.
    coords: Vec<[f64; 3]>,
}

impl VoxelKnn {
    /// Builds the grid for queries of about `k` neighbours.
    pub fn new(points_m: &[Point3<f64>], k: usize) -> Self {
        let n = points_m.len();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points_m {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if n == 0 {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        // Cell edge from the k-th neighbour distance of a deterministic sample.
        let mut cell = if n > k.max(1) {
            let tree = KdIndex::new(points_m);
            let step = (n / 256).max(1);
            let mut d: Vec<f64> = (0..n)
                .step_by(step)
                .filter_map(|i| {
                    tree.nearest_k(&points_m[i], k.max(1) + 1)
                        .last()
                        .map(|&(_, d2)| d2.sqrt())
                })
                .collect();
            d.sort_by(f64::total_cmp);
            // 1.3 × the median: most queries then finish within the first 3 × 3 × 3 block.
            1.3 * d.get(d.len() / 2).copied().unwrap_or(1.0)
        } else {
            (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max)
        };
        if !(cell.is_finite() && cell > 0.0) {
            cell = 1.0;
        }
        // Keep the dense grid within 2^24 cells.
        let extent = |c: f64| {
            (0..3)
                .map(|a| ((hi[a] - lo[a]) / c).floor() as usize + 1)
                .collect::<Vec<_>>()
        };
        while extent(cell).iter().product::<usize>() > 1 << 24 {
            cell *= 1.25;
        }
        let e = extent(cell);
        let dims = [e[0], e[1], e[2]];
        let cell_of = |p: &Point3<f64>| -> usize {
            let i = (((p.x - lo[0]) / cell) as usize).min(dims[0] - 1);
            let j = (((p.y - lo[1]) / cell) as usize).min(dims[1] - 1);
            let l = (((p.z - lo[2]) / cell) as usize).min(dims[2] - 1);
            (l * dims[1] + j) * dims[0] + i
        };
        let ncells = dims[0] * dims[1] * dims[2];
        let mut start = vec![0u32; ncells + 1];
        let cells: Vec<usize> = points_m.iter().map(cell_of).collect();
        for &c in &cells {
            start[c + 1] += 1;
        }
        for c in 0..ncells {
            start[c + 1] += start[c];
        }
        let mut fill: Vec<u32> = start[..ncells].to_vec();
        let mut order = vec![0u32; n];
        for (i, &c) in cells.iter().enumerate() {
            order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let coords = order
            .iter()
            .map(|&i| {
                let p = points_m[i as usize];
                [p.x, p.y, p.z]
            })
            .collect();
        Self {
            cell_m: cell,
            origin: lo,
            dims,
            start,
            order,
            coords,
        }
    }

    /// The `k` nearest points to `q` as (index, squared distance m²), nearest
    /// first, written into `out` (cleared first); `scratch` is reused between
    /// calls to avoid allocation.
    pub fn nearest_k_into(
        &self,
        q: &Point3<f64>,
        k: usize,
        scratch: &mut Vec<(f64, u32)>,
        out: &mut Vec<(usize, f64)>,
    ) {
        out.clear();
        scratch.clear();
        let n = self.order.len();
        if n == 0 || k == 0 {
            return;
        }
        let k = k.min(n);
        let c = self.cell_m;
        let home = [0, 1, 2].map(|a| {
            let v = ((q[a] - self.origin[a]) / c).floor();
            v.clamp(0.0, (self.dims[a] - 1) as f64) as isize
        });
        let dims = self.dims.map(|d| d as isize);
        let mut r: isize = 0;
        loop {
            // Add the shell at Chebyshev distance r.
            for l in (home[2] - r).max(0)..=(home[2] + r).min(dims[2] - 1) {
                for j in (home[1] - r).max(0)..=(home[1] + r).min(dims[1] - 1) {
                    let on_shell_lj = (l - home[2]).abs() == r || (j - home[1]).abs() == r;
                    let row = (l * dims[1] + j) * dims[0];
                    let mut i = (home[0] - r).max(0);
                    let i_end = (home[0] + r).min(dims[0] - 1);
                    while i <= i_end {
                        if !on_shell_lj && (i - home[0]).abs() != r {
                            // Interior of this row was scanned in earlier shells: jump to the far edge.
                            i = home[0] + r;
                            continue;
                        }
                        let cell = (row + i) as usize;
                        let (s, e) = (self.start[cell] as usize, self.start[cell + 1] as usize);
                        for t in s..e {
                            let p = self.coords[t];
                            let d2 =
                                (p[0] - q.x).powi(2) + (p[1] - q.y).powi(2) + (p[2] - q.z).powi(2);
                            scratch.push((d2, self.order[t]));
                        }
                        i += 1;
                    }
                }
            }
            let covers_all = (0..3).all(|a| home[a] - r <= 0 && home[a] + r >= dims[a] - 1);
            if scratch.len() >= k {
                scratch.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
                let dk = scratch[k - 1].0;
                // Distance from q to the searched block's boundary.
                let reach = (0..3)
                    .map(|a| {
                        let lo_edge = if home[a] - r <= 0 {
                            f64::INFINITY
                        } else {
                            q[a] - (self.origin[a] + (home[a] - r) as f64 * c)
                        };
                        let hi_edge = if home[a] + r >= dims[a] - 1 {
                            f64::INFINITY
                        } else {
                            self.origin[a] + (home[a] + r + 1) as f64 * c - q[a]
                        };
                        lo_edge.min(hi_edge)
                    })
                    .fold(f64::INFINITY, f64::min);
                if dk <= reach * reach || covers_all {
                    scratch.truncate(k);
                    scratch.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    out.extend(scratch.iter().map(|&(d2, i)| (i as usize, d2)));
                    return;
                }
            } else if covers_all {
                scratch.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                out.extend(scratch.iter().map(|&(d2, i)| (i as usize, d2)));
                return;
            }
            r += 1;
        }
    }
}

/// Distance from `p` to the segment [a, b] (to `a` when the segment is a
/// point), in the points' unit.
pub fn point_segment_distance(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_knn_matches_kd_tree() {
        // A noisy surface plus a far cluster, so some queries need many shells.
        let mut pts = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let x = i as f64 * 0.05 + ((i * 7 + j * 13) % 10) as f64 * 0.003;
                let y = j as f64 * 0.05;
                pts.push(Point3::new(x, y, (x * 3.0).sin() * 0.1));
            }
        }
        for i in 0..20 {
            pts.push(Point3::new(10.0 + i as f64 * 0.01, 10.0, 5.0));
        }
        let grid = VoxelKnn::new(&pts, 30);
        let tree = KdIndex::new(&pts);
        let (mut scratch, mut out) = (Vec::new(), Vec::new());
        for (qi, q) in pts.iter().enumerate().step_by(37) {
            for k in [1, 10, 30, 50] {
                grid.nearest_k_into(q, k, &mut scratch, &mut out);
                let want = tree.nearest_k(q, k);
                assert_eq!(out.len(), want.len());
                // Same distances (ties may swap indices).
                for (a, b) in out.iter().zip(&want) {
                    // (the k-d tree ranks in f32, so near-ties may differ by ~1e-8 m²)
                    assert!((a.1 - b.1).abs() < 1e-6, "query {qi} k {k}: {a:?} vs {b:?}");
                }
            }
        }
        // A query far outside the cloud still finds the true nearest.
        let q = Point3::new(-5.0, -5.0, 0.0);
        grid.nearest_k_into(&q, 3, &mut scratch, &mut out);
        let want = tree.nearest_k(&q, 3);
        assert!((out[0].1 - want[0].1).abs() < 1e-9);
    }
}
