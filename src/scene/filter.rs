//! Cloud clean-up before segmentation: voxel-grid downsampling and
//! statistical outlier removal (as PCL's `VoxelGrid` and
//! `StatisticalOutlierRemoval`).
//!
//! **Voxel grid.** Space is cut into cubes of edge `voxel_m` aligned at the
//! origin; each occupied cube is replaced by the centroid of its points (colour
//! averaged too, the most frequent classification kept). Output order is the sorted voxel key order, so it is
//! deterministic.
//!
//! **Statistical outlier removal.** For each point the mean distance d̄ᵢ to its
//! k nearest neighbours is computed; with μ and σ the mean and standard
//! deviation of all d̄ᵢ, points with d̄ᵢ > μ + α σ are removed.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::cloud::PointCloud;
use crate::spatial::KdIndex;

/// Voxel-grid downsampling to one centroid per occupied voxel of edge
/// `voxel_m` metres. `voxel_m <= 0` returns the cloud unchanged.
pub fn voxel_downsample(cloud: &PointCloud, voxel_m: f64) -> PointCloud {
    if voxel_m <= 0.0 || cloud.is_empty() {
        return cloud.clone();
    }
    let inv = 1.0 / voxel_m;
    let mut keyed: Vec<((i64, i64, i64), u32)> = cloud
        .positions_m
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                (
                    (p.x * inv).floor() as i64,
                    (p.y * inv).floor() as i64,
                    (p.z * inv).floor() as i64,
                ),
                i as u32,
            )
        })
        .collect();
    keyed.par_sort_unstable();
    let mut positions = Vec::new();
    let mut colors = cloud.colors.as_ref().map(|_| Vec::new());
    let mut normals = cloud.normals.as_ref().map(|_| Vec::new());
    let mut classes = cloud.classes.as_ref().map(|_| Vec::new());
    let mut class_count = [0u32; 256];
    let mut start = 0;
    while start < keyed.len() {
        let key = keyed[start].0;
        let mut end = start;
        let mut sum = Vector3::zeros();
        let mut csum = [0u32; 3];
        let mut nsum = Vector3::zeros();
        while end < keyed.len() && keyed[end].0 == key {
            let i = keyed[end].1 as usize;
            sum += cloud.positions_m[i].coords;
            if let Some(c) = &cloud.colors {
                for k in 0..3 {
                    csum[k] += c[i][k] as u32;
                }
            }
            if let Some(n) = &cloud.normals {
                nsum += n[i];
            }
            if let Some(c) = &cloud.classes {
                class_count[c[i] as usize] += 1;
            }
            end += 1;
        }
        let count = (end - start) as f64;
        positions.push(Point3::from(sum / count));
        if let Some(c) = colors.as_mut() {
            let n = (end - start) as u32;
            c.push(csum.map(|v| ((v + n / 2) / n) as u8));
        }
        if let Some(n) = normals.as_mut() {
            n.push(nsum.try_normalize(1e-12).unwrap_or_else(Vector3::z));
        }
        if let (Some(out), Some(c)) = (classes.as_mut(), &cloud.classes) {
            // The voxel's most frequent class (ties: the lowest class number).
            let mut best = (0u32, 0u8);
            for &i in keyed[start..end].iter().map(|(_, i)| i) {
                let k = c[i as usize];
                let n = class_count[k as usize];
                if n > best.0 || (n == best.0 && k < best.1) {
                    best = (n, k);
                }
            }
            out.push(best.1);
            for &i in keyed[start..end].iter().map(|(_, i)| i) {
                class_count[c[i as usize] as usize] = 0;
            }
        }
        start = end;
    }
    PointCloud {
        positions_m: positions,
        colors,
        normals,
        classes,
        offset_m: cloud.offset_m,
    }
}

/// Indices of the points that pass statistical outlier removal with `k`
/// neighbours and threshold `std_ratio` (α above). Clouds with at most `k`
/// points are returned whole.
pub fn statistical_inliers(positions_m: &[Point3<f64>], k: usize, std_ratio: f64) -> Vec<usize> {
    if positions_m.len() <= k || k == 0 {
        return (0..positions_m.len()).collect();
    }
    let index = KdIndex::new(positions_m);
    let mean_d: Vec<f64> = positions_m
        .par_iter()
        .map(|p| {
            let nn = index.nearest_k(p, k + 1);
            // The first hit is the point itself (distance 0); duplicates are fine.
            let s: f64 = nn.iter().skip(1).map(|&(_, d2)| d2.sqrt()).sum();
            s / (nn.len().saturating_sub(1).max(1)) as f64
        })
        .collect();
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let var = mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let limit = mu + std_ratio * var.sqrt();
    (0..positions_m.len())
        .filter(|&i| mean_d[i] <= limit)
        .collect()
}
