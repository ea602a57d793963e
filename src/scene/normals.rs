//! Surface normals by principal component analysis over the k nearest
//! neighbours, with consistent orientation.
//!
//! For point pᵢ with neighbours N(i) (k nearest, itself included) the
//! covariance C = 1/k Σ (pⱼ − p̄)(pⱼ − p̄)ᵀ has eigenvalues λ₀ ≤ λ₁ ≤ λ₂; the
//! normal is the eigenvector of λ₀ and the surface variation ("curvature",
//! Pauly et al. 2002) is λ₀ / (λ₀ + λ₁ + λ₂), as in PCL's `NormalEstimation`.
//!
//! PCA gives a normal's line, not its sign. Two orientations are offered:
//! - [`Orientation::TowardViewpoint`]: flip so that n · (v − p) ≥ 0 (PCL's
//!   rule for a scan taken from a known sensor position);
//! - [`Orientation::Outward`]: Hoppe et al. (1992) propagation. A minimum
//!   spanning tree over the k-NN graph with edge weight 1 − |nᵢ · nⱼ| is grown
//!   from the highest point of each connected component, whose normal is set
//!   to point up (+z: the top of anything standing on the ground faces the
//!   sky), and every normal is flipped to agree with its parent. This keeps
//!   normals outward across the concave corners of an L-shaped building, where
//!   "away from the centroid" fails.

use std::cmp::Ordering;

use std::collections::BinaryHeap;

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rayon::prelude::*;

use crate::spatial::VoxelKnn;

/// How normal signs are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientation {
    /// Leave PCA's arbitrary sign.
    None,
    /// Toward a sensor position (local ENU, metres).
    TowardViewpoint(Point3<f64>),
    /// Outward, by MST propagation from the top of each component.
    Outward,
}

/// Normals and surface variation of a cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct Normals {
    /// Unit normal per point, ENU.
    pub normals: Vec<Vector3<f64>>,
    /// Surface variation λ₀ / (λ₀ + λ₁ + λ₂) per point, in [0, 1/3].
    pub curvature: Vec<f64>,
}

/// The unit eigenvector of the smallest eigenvalue of a symmetric 3 × 3
/// matrix, and the surface variation.
///
/// Closed form (Smith 1961): with q = tr(C)/3 and p² = ‖C − qI‖²_F / 6, the
/// eigenvalues are q + 2p cos(φ + 2πj/3), φ = acos(det((C − qI)/p)/2)/3. The
/// eigenvector of the smallest is the largest cross product of two rows of
/// C − λ₀I. Falls back to nalgebra's iterative solver when the spectrum is
/// degenerate (two equal small eigenvalues: a line or a single point).
fn smallest_eigen(c: Matrix3<f64>) -> (Vector3<f64>, f64) {
    let q = c.trace() / 3.0;
    let b = c - Matrix3::identity() * q;
    let p2 = (b.norm_squared()) / 6.0;
    if p2 <= 1e-30 {
        return (Vector3::z(), 1.0 / 3.0);
    }
    let p = p2.sqrt();
    let r = (b / p).determinant() / 2.0;
    let phi = r.clamp(-1.0, 1.0).acos() / 3.0;
    let l_max = q + 2.0 * p * phi.cos();
    let l_min = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l_mid = 3.0 * q - l_max - l_min;
    let sum = l_max.max(0.0) + l_mid.max(0.0) + l_min.max(0.0);
    let curv = if sum > 0.0 { l_min.max(0.0) / sum } else { 0.0 };
    let m = c - Matrix3::identity() * l_min;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let cands = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = cands
        .iter()
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
        .copied()
        .unwrap_or_else(Vector3::z);
    let scale = m.norm_squared();
    if best.norm_squared() > 1e-20 * scale * scale {
        return (best.normalize(), curv);
    }
    // Degenerate: let the iterative solver decide.
    let eig = SymmetricEigen::new(c);
    let i = (0..3)
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
        .unwrap_or(0);
    let n = eig.eigenvectors.column(i).into_owned();
    (n.try_normalize(1e-12).unwrap_or_else(Vector3::z), curv)
}

/// Estimates normals with `k` neighbours and orients them.
pub fn estimate_normals(points_m: &[Point3<f64>], k: usize, orientation: Orientation) -> Normals {
    let k = k.max(3);
    let index = VoxelKnn::new(points_m, k);
    // Neighbour lists are kept only when the orientation step needs them.
    let keep = matches!(orientation, Orientation::Outward);
    let keep_k = k.min(10);
    let per_point: Vec<(Vector3<f64>, f64, Vec<u32>)> = points_m
        .par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(scratch, nn), p| {
                index.nearest_k_into(p, k, scratch, nn);
                let nn = &*nn;
                let (n, curv) = if nn.len() < 3 {
                    (Vector3::z(), 0.0)
                } else {
                    let mean = nn
                        .iter()
                        .fold(Vector3::zeros(), |acc, &(j, _)| acc + points_m[j].coords)
                        / nn.len() as f64;
                    let mut c = Matrix3::zeros();
                    for &(j, _) in nn {
                        let d = points_m[j].coords - mean;
                        c += d * d.transpose();
                    }
                    smallest_eigen(c / nn.len() as f64)
                };
                let nbrs = if keep {
                    nn.iter().take(keep_k).map(|&(j, _)| j as u32).collect()
                } else {
                    Vec::new()
                };
                (n, curv, nbrs)
            },
        )
        .collect();
    let mut normals: Vec<Vector3<f64>> = per_point.iter().map(|t| t.0).collect();
    let curvature: Vec<f64> = per_point.iter().map(|t| t.1).collect();
    match orientation {
        Orientation::None => {}
        Orientation::TowardViewpoint(v) => {
            normals
                .par_iter_mut()
                .zip(points_m.par_iter())
                .for_each(|(n, p)| {
                    if n.dot(&(v - p)) < 0.0 {
                        *n = -*n;
                    }
                });
        }
        Orientation::Outward => {
            let nbrs: Vec<Vec<u32>> = per_point.into_iter().map(|t| t.2).collect();
            propagate_orientation(points_m, &mut normals, &nbrs);
            vote_regions_outward(points_m, &mut normals, &nbrs);
        }
    }
    Normals { normals, curvature }
}

/// Second pass of [`Orientation::Outward`]: the surface is cut into smooth
/// regions (neighbours whose normals agree within 25°, signs made consistent
/// inside each region), and every region is flipped as a whole when rays cast
/// from sample points along its normals say it faces inward. A ray leaving a
/// closed surface outward crosses it an even number of times (usually none);
/// inward, an odd number. Crossings are counted by marching through an
/// occupancy grid of the cloud. This repairs the faces the sign propagation
/// gets wrong across sharp, thin features (a roof slab's fascia and soffit).
fn vote_regions_outward(points_m: &[Point3<f64>], normals: &mut [Vector3<f64>], nbrs: &[Vec<u32>]) {
    use std::collections::HashSet;
    let n = points_m.len();
    if n < 8 {
        return;
    }
    // Planar regions: grown from a seed while normals stay within 25° of the
    // seed's (not only of the neighbour's, which would creep round corners).
    let cos_smooth = 25f64.to_radians().cos();
    let mut root = vec![u32::MAX; n];
    for seed in 0..n {
        if root[seed] != u32::MAX {
            continue;
        }
        let ns = normals[seed];
        root[seed] = seed as u32;
        let mut stack = vec![seed];
        while let Some(i) = stack.pop() {
            for &j in &nbrs[i] {
                let j = j as usize;
                if root[j] == u32::MAX && normals[j].dot(&ns).abs() >= cos_smooth {
                    root[j] = seed as u32;
                    stack.push(j);
                }
            }
        }
    }
    // Typical spacing → march step and occupancy voxel.
    let mut d: Vec<f64> = (0..n)
        .step_by((n / 200).max(1))
        .filter_map(|i| {
            nbrs[i]
                .get(1)
                .map(|&j| (points_m[j as usize] - points_m[i]).norm())
        })
        .collect();
    d.sort_by(f64::total_cmp);
    let step = (2.0 * d.get(d.len() / 2).copied().unwrap_or(0.1)).max(1e-3);
    let key = |p: &Point3<f64>| {
        (
            (p.x / step).floor() as i64,
            (p.y / step).floor() as i64,
            (p.z / step).floor() as i64,
        )
    };
    let occupied: HashSet<(i64, i64, i64)> = points_m.iter().map(key).collect();
    let (lo, hi) = points_m
        .iter()
        .fold((points_m[0], points_m[0]), |(l, h), p| (l.inf(p), h.sup(p)));
    let reach = (hi - lo).norm() + step;
    let crossings = |p: &Point3<f64>, dir: &Vector3<f64>| -> usize {
        let mut t = 2.5 * step;
        let mut inside = false;
        let mut count = 0;
        while t < reach {
            let q = p + dir * t;
            let hit = occupied.contains(&key(&q));
            if hit && !inside {
                count += 1;
            }
            inside = hit;
            t += 0.5 * step;
        }
        count
    };
    // Members of each region, with signs made consistent by BFS inside it.
    let mut members: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for i in 0..n as u32 {
        members.entry(root[i as usize]).or_default().push(i);
    }
    let mut seen = vec![false; n];
    for list in members.values() {
        let start = list[0] as usize;
        seen[start] = true;
        let mut queue = vec![start];
        while let Some(i) = queue.pop() {
            for &j in &nbrs[i] {
                let j = j as usize;
                if !seen[j] && root[j] == root[i] {
                    if normals[i].dot(&normals[j]) < 0.0 {
                        normals[j] = -normals[j];
                    }
                    seen[j] = true;
                    queue.push(j);
                }
            }
        }
        // Vote with up to 24 evenly strided samples.
        let stride = (list.len() / 24).max(1);
        let mut vote = 0i64;
        for &i in list.iter().step_by(stride) {
            let p = &points_m[i as usize];
            let nn = normals[i as usize];
            let out = crossings(p, &nn) % 2 == 0;
            let back = crossings(p, &-nn) % 2 == 1;
            vote += match (out, back) {
                (true, true) => 2,
                (false, false) => -2,
                (true, false) => 1,
                (false, true) => -1,
            };
        }
        if vote < 0 {
            for &i in list {
                normals[i as usize] = -normals[i as usize];
            }
        }
    }
}

#[derive(PartialEq)]
struct Edge {
    cost: f64,
    from: u32,
    to: u32,
}
impl Eq for Edge {}
impl Ord for Edge {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on cost, ties by index for determinism.
        other
            .cost
            .partial_cmp(&self.cost)
            .unwrap_or(Ordering::Equal)
            .then_with(|| other.to.cmp(&self.to))
            .then_with(|| other.from.cmp(&self.from))
    }
}
impl PartialOrd for Edge {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Hoppe-style sign propagation along a minimum spanning tree of the k-NN
/// graph (made symmetric), one tree per connected component, each rooted at
/// its highest point with the root normal pointing up.
fn propagate_orientation(
    points_m: &[Point3<f64>],
    normals: &mut [Vector3<f64>],
    nbrs: &[Vec<u32>],
) {
    let n = points_m.len();
    // Symmetric adjacency in CSR form.
    let mut deg = vec![0u32; n + 1];
    for (i, list) in nbrs.iter().enumerate() {
        for &j in list {
            if j as usize != i {
                deg[i] += 1;
                deg[j as usize] += 1;
            }
        }
    }
    let mut start = vec![0usize; n + 1];
    for i in 0..n {
        start[i + 1] = start[i] + deg[i] as usize;
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; start[n]];
    for (i, list) in nbrs.iter().enumerate() {
        for &j in list {
            if j as usize != i {
                adj[fill[i]] = j;
                fill[i] += 1;
                adj[fill[j as usize]] = i as u32;
                fill[j as usize] += 1;
            }
        }
    }
    // Roots in order of decreasing height, so each component starts at its top.
    let mut by_height: Vec<u32> = (0..n as u32).collect();
    by_height.sort_by(|&a, &b| {
        points_m[b as usize]
            .z
            .partial_cmp(&points_m[a as usize].z)
            .unwrap_or(Ordering::Equal)
            .then(a.cmp(&b))
    });
    let mut done = vec![false; n];
    let mut heap = BinaryHeap::new();
    for &root in &by_height {
        let r = root as usize;
        if done[r] {
            continue;
        }
        if normals[r].z < 0.0 {
            normals[r] = -normals[r];
        }
        done[r] = true;
        let push_from =
            |i: usize, heap: &mut BinaryHeap<Edge>, normals: &[Vector3<f64>], done: &[bool]| {
                for &j in &adj[start[i]..start[i + 1]] {
                    if !done[j as usize] {
                        let cost = 1.0 - normals[i].dot(&normals[j as usize]).abs();
                        heap.push(Edge {
                            cost,
                            from: i as u32,
                            to: j,
                        });
                    }
                }
            };
        push_from(r, &mut heap, normals, &done);
        while let Some(e) = heap.pop() {
            let j = e.to as usize;
            if done[j] {
                continue;
            }
            done[j] = true;
            if normals[e.from as usize].dot(&normals[j]) < 0.0 {
                normals[j] = -normals[j];
            }
            push_from(j, &mut heap, normals, &done);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_eigen_matches_nalgebra() {
        let mats = [
            Matrix3::new(2.0, 0.3, 0.1, 0.3, 1.0, 0.2, 0.1, 0.2, 0.05),
            Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1e-6),
            Matrix3::new(4.0, 1.0, -1.0, 1.0, 3.0, 0.5, -1.0, 0.5, 0.2),
            Matrix3::new(1.0, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 1e-6),
        ];
        for c in mats {
            let (n, _) = smallest_eigen(c);
            let eig = SymmetricEigen::new(c);
            let i = (0..3)
                .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
                .unwrap();
            let l0 = eig.eigenvalues[i];
            // n is an eigenvector of the smallest eigenvalue: C n = λ₀ n.
            assert!((c * n - n * l0).norm() < 1e-6, "{c} -> {n}");
        }
    }
}
