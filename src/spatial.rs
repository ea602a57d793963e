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
