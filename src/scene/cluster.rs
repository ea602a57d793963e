//! Euclidean cluster extraction (Rusu 2009, PCL's `EuclideanClusterExtraction`):
//! the connected components of the graph joining points closer than a
//! tolerance, found by breadth-first search over k-d tree radius queries.
//! Components smaller than `min_points` or larger than `max_points` are
//! dropped. Clusters are returned largest first (ties: lowest first index), so
//! cluster ids are deterministic.

use nalgebra::Point3;

use crate::spatial::KdIndex;

/// Clusters as lists of indices into `points_m` (each sorted ascending),
/// largest first.
pub fn euclidean_clusters(
    points_m: &[Point3<f64>],
    tolerance_m: f64,
    min_points: usize,
    max_points: usize,
) -> Vec<Vec<usize>> {
    let index = KdIndex::new(points_m);
    let mut label = vec![u32::MAX; points_m.len()];
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    let mut queue = Vec::new();
    for seed in 0..points_m.len() {
        if label[seed] != u32::MAX {
            continue;
        }
        let id = clusters.len() as u32;
        label[seed] = id;
        queue.clear();
        queue.push(seed);
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            for j in index.within(&points_m[i], tolerance_m) {
                if label[j] == u32::MAX {
                    label[j] = id;
                    queue.push(j);
                }
            }
        }
        let mut members = queue.clone();
        members.sort_unstable();
        clusters.push(members);
    }
    let mut kept: Vec<Vec<usize>> = clusters
        .into_iter()
        .filter(|c| c.len() >= min_points && c.len() <= max_points)
        .collect();
    kept.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    kept
}
