//! The point cloud value that every scene step takes and returns.
//!
//! Positions are in the local planning frame: ENU metres about the mission's
//! origin. Whatever was subtracted from the file's coordinates (after unit
//! scaling) to get there is kept in [`PointCloud::offset_m`], so a point's
//! original coordinate is `offset_m + position` (computed in f64, so UTM-sized
//! coordinates keep millimetre precision).

use nalgebra::{Point3, Vector3};

/// An RGB colour, 8 bits per channel.
pub type Rgb8 = [u8; 3];

/// A point cloud in the local ENU frame, metres.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions, local ENU, metres.
    pub positions_m: Vec<Point3<f64>>,
    /// Per-point colours, if the source had them (same length as `positions_m`).
    pub colors: Option<Vec<Rgb8>>,
    /// Per-point unit normals in ENU, if known (same length as `positions_m`).
    pub normals: Option<Vec<Vector3<f64>>>,
    /// Per-point ASPRS classification (LAS `classification`: 2 ground,
    /// 6 building, 3–5 vegetation, ...), if the source was classified (same
    /// length as `positions_m`).
    pub classes: Option<Vec<u8>>,
    /// What was subtracted from the source coordinates (already in metres) to give
    /// `positions_m`: source = `offset_m + position`.
    pub offset_m: Vector3<f64>,
}

impl PointCloud {
    /// A cloud of bare positions, no colours or normals, zero offset.
    pub fn from_positions(positions_m: Vec<Point3<f64>>) -> Self {
        Self {
            positions_m,
            ..Self::default()
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions_m.len()
    }

    /// True when the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.positions_m.is_empty()
    }

    /// The sub-cloud of the given indices, in that order, with colours,
    /// normals and classes carried along.
    pub fn select(&self, indices: &[usize]) -> Self {
        Self {
            positions_m: indices.iter().map(|&i| self.positions_m[i]).collect(),
            colors: self
                .colors
                .as_ref()
                .map(|c| indices.iter().map(|&i| c[i]).collect()),
            normals: self
                .normals
                .as_ref()
                .map(|n| indices.iter().map(|&i| n[i]).collect()),
            classes: self
                .classes
                .as_ref()
                .map(|c| indices.iter().map(|&i| c[i]).collect()),
            offset_m: self.offset_m,
        }
    }

    /// Axis-aligned bounding box `(min, max)` in metres, or `None` when empty.
    pub fn bounds_m(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let first = *self.positions_m.first()?;
        Some(
            self.positions_m
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
        )
    }
}
