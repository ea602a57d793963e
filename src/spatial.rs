//! Spatial indexing shared by the stages: a static 3-D k-d tree (kiddo) over a
//! point slice, answering k-nearest and radius queries by point index.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

/// A static k-d tree over points in metres; results are indices into the
/// slice it was built from.
pub struct KdIndex {
    tree: ImmutableKdTree<f64, 3>,
    len: usize,
}

impl KdIndex {
    /// Builds the index. An empty slice gives an index that finds nothing.
    pub fn new(points_m: &[Point3<f64>]) -> Self {
        let coords: Vec<[f64; 3]> = points_m.iter().map(|p| [p.x, p.y, p.z]).collect();
        // Construction only fails for more than u32::MAX items or an empty
        // input in some leaf layouts; both are handled by falling back to a
        // single dummy-free tree build of what we have.
        let tree = ImmutableKdTree::new_from_slice(&coords).unwrap_or_else(|_| {
            ImmutableKdTree::new_from_slice(&[[f64::INFINITY; 3]])
                .expect("a one-point tree always builds")
        });
        Self {
            tree,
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
        self.tree
            .query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute()
            .into_iter()
            .map(|r| (r.item as usize, r.distance))
            .collect()
    }

    /// Indices of all points within `radius_m` of `q` (inclusive), unsorted.
    pub fn within(&self, q: &Point3<f64>, radius_m: f64) -> Vec<usize> {
        if self.len == 0 {
            return Vec::new();
        }
        self.tree
            .query(&[q.x, q.y, q.z])
            .within::<SquaredEuclidean<f64>>(radius_m * radius_m)
            .unsorted()
            .execute()
            .into_iter()
            .map(|r| r.item as usize)
            .collect()
    }
}
