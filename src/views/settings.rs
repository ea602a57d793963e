//! The views stage's settings: the `[views]` section of a mission file (and
//! the gimbal and altitude limits of its `[vehicle]` section, [`crate::vehicle`])
//! map onto these: the camera, how candidate viewpoints are sampled, when a
//! surface cell counts as seen.
//!
//! ```toml
//! [views]
//! hfov_deg = 84.0            # camera horizontal field of view
//! vfov_deg = 62.0            # vertical field of view
//! min_range_m = 1.0          # nearest usable distance to a surface point
//! max_range_m = 40.0         # farthest usable distance
//! standoff_m = 8.0           # distance from the target's hull / surface
//! ring_heights = [0.15, 0.45, 0.75, 1.05]  # cylinder rings, fractions of target height
//! ring_views = 24            # views per ring (0 disables rings)
//! sphere_views = 48          # hemisphere views (0 disables)
//! surface_spacing_m = 4.0    # surface-offset views thinned to one per cube of this size (0 disables)
//! glance_max_deg = 70.0      # max angle between a cell normal and the ray to the camera
//! hpr_gamma = 2.0            # hidden-point removal radius R = max|p-C| * 10^gamma
//! cell_m = 1.0               # surface cell (octree leaf) size
//! min_visible_fraction = 0.5 # a cell is seen when this share of its points is visible
//! hpr_points_per_cell = 4    # points per cell used by HPR (0 = all)
//! k = 1                      # required views per cell (k-coverage)
//! method = "greedy"          # set-cover method: greedy | sip | lagrangian | exact
//! pointing_margin_deg = 0.0  # the cover counts a cell only if it stays in frame this far off-axis
//! in_passing_max = 40        # images in passing that fill coverage gaps (0 disables)
//! in_passing_interval_s = 0.2  # shortest time between two images (the camera's trigger interval)
//! in_passing_k = 2           # then images in passing add redundancy up to this many per cell
//! front_overlap_pct = 80.0   # images along the whole way, each overlapping the last by this much (0 disables)
//!
//! [vehicle]
//! gimbal_pitch_min_deg = -90.0  # straight down
//! gimbal_pitch_max_deg = 30.0   # up
//! max_alt_m = 120.0             # above the local frame's z = 0
//! min_clearance_m = 2.0         # above the ground under the target
//! ```

use serde::{Deserialize, Serialize};

/// The `[views]` section. Angles in degrees (file units), distances in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewsSection {
    /// Camera horizontal field of view, degrees, in (0, 180).
    pub hfov_deg: f64,
    /// Camera vertical field of view, degrees, in (0, 180).
    pub vfov_deg: f64,
    /// Nearest distance at which a point is in focus / usable, metres.
    pub min_range_m: f64,
    /// Farthest distance at which a point is resolved well enough, metres.
    pub max_range_m: f64,
    /// Distance of the candidate primitives from the target's hull (rings,
    /// hemisphere) or surface (surface-offset views), metres.
    pub standoff_m: f64,
    /// Heights of the cylinder rings as fractions of the target's height above
    /// its ground (0 = ground, 1 = top; values above 1 are above the top).
    pub ring_heights: Vec<f64>,
    /// Views per ring, evenly spaced in azimuth (0 disables the rings).
    pub ring_views: usize,
    /// Views on the hemisphere above the target's centre (0 disables).
    pub sphere_views: usize,
    /// Surface-offset views (one per cell, along its normal at the standoff)
    /// are thinned to at most one per cube of this edge, metres (0 disables).
    pub surface_spacing_m: f64,
    /// Maximum angle between a cell's normal and the ray to the camera, degrees.
    pub glance_max_deg: f64,
    /// Hidden-point removal exponent γ: the flip radius is R = max‖p − C‖ · 10^γ
    /// (larger γ marks more points visible, smaller hides more).
    pub hpr_gamma: f64,
    /// Surface cell (octree leaf) edge, metres.
    pub cell_m: f64,
    /// A cell is seen by a view when at least this fraction of its points (and
    /// at least one) is visible, in (0, 1].
    pub min_visible_fraction: f64,
    /// At most this many points per cell (evenly strided) take part in the
    /// hidden-point removal and the visible fraction; 0 uses all.
    pub hpr_points_per_cell: usize,
    /// Views required per coverable cell (k-coverage; 2 for multi-view stereo).
    pub k: usize,
    /// Set-cover method: `greedy`, `sip`, `lagrangian` or `exact`.
    pub method: String,
    /// Pointing margin, degrees: the viewability matrix the cover reads is
    /// built with the field of view narrowed by this on every side, so a cell
    /// it counts stays in frame when the camera axis is this far off the
    /// planned one (the trajectory holds it within `trajectory.view_look_deg`).
    /// Coverage of flown or baseline poses is always scored with the full
    /// field of view.
    pub pointing_margin_deg: f64,
    /// Images in passing (`plan::captures`): after the trajectory is
    /// optimised, at most this many pictures on the way between views are
    /// added where they see cells the views, as flown, leave short of k
    /// (0 disables).
    pub in_passing_max: usize,
    /// Shortest time between two images, views or in passing, seconds (the
    /// camera's trigger interval).
    pub in_passing_interval_s: f64,
    /// With the images left after the k-coverage gaps, images in passing add
    /// redundancy: cells seen by fewer than this many images (≤ k: none).
    pub in_passing_k: usize,
    /// Continuous acquisition (`plan::captures`): wherever the target is in
    /// view, an image each time the share of the last image's target
    /// surface still in the frame would drop below this, % (0 disables).
    pub front_overlap_pct: f64,
}

impl Default for ViewsSection {
    fn default() -> Self {
        Self {
            hfov_deg: 84.0,
            vfov_deg: 62.0,
            min_range_m: 1.0,
            max_range_m: 40.0,
            standoff_m: 8.0,
            ring_heights: vec![0.15, 0.45, 0.75, 1.05],
            ring_views: 24,
            sphere_views: 48,
            surface_spacing_m: 4.0,
            glance_max_deg: 70.0,
            hpr_gamma: 2.0,
            cell_m: 1.0,
            min_visible_fraction: 0.5,
            hpr_points_per_cell: 4,
            k: 1,
            method: "greedy".into(),
            pointing_margin_deg: 0.0,
            in_passing_max: 40,
            in_passing_interval_s: 0.2,
            in_passing_k: 2,
            front_overlap_pct: 80.0,
        }
    }
}

type FieldError = (String, String);

fn positive(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("is {v}, expected a positive number")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("is {v}, expected a number >= 0")))
    }
}

impl ViewsSection {
    /// Range checks; the error is (dotted field, problem).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (field, v) in [
            ("views.hfov_deg", self.hfov_deg),
            ("views.vfov_deg", self.vfov_deg),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 180.0) {
                return Err((
                    field.into(),
                    format!("is {v}, expected a field of view in (0, 180) degrees"),
                ));
            }
        }
        let m = self.pointing_margin_deg;
        let half_fov = 0.5 * self.hfov_deg.min(self.vfov_deg);
        if !(m.is_finite() && m >= 0.0 && m < half_fov) {
            return Err((
                "views.pointing_margin_deg".into(),
                format!(
                    "is {m}, expected 0 <= margin < half the smaller field of view ({half_fov})"
                ),
            ));
        }
        non_negative("views.min_range_m", self.min_range_m)?;
        positive("views.max_range_m", self.max_range_m)?;
        if self.max_range_m <= self.min_range_m {
            return Err((
                "views.max_range_m".into(),
                format!(
                    "is {}, expected more than views.min_range_m ({})",
                    self.max_range_m, self.min_range_m
                ),
            ));
        }
        positive("views.standoff_m", self.standoff_m)?;
        positive("views.in_passing_interval_s", self.in_passing_interval_s)?;
        if !(self.front_overlap_pct.is_finite() && (0.0..=99.0).contains(&self.front_overlap_pct)) {
            return Err((
                "views.front_overlap_pct".into(),
                format!(
                    "is {}, expected 0..=99 (0 disables continuous acquisition)",
                    self.front_overlap_pct
                ),
            ));
        }
        if self.in_passing_k > 100 {
            return Err((
                "views.in_passing_k".into(),
                format!("is {}, expected at most 100", self.in_passing_k),
            ));
        }
        if self.in_passing_max > 10_000 {
            return Err((
                "views.in_passing_max".into(),
                format!("is {}, expected at most 10000", self.in_passing_max),
            ));
        }
        for (i, h) in self.ring_heights.iter().enumerate() {
            if !(h.is_finite() && (-1.0..=3.0).contains(h)) {
                return Err((
                    format!("views.ring_heights[{i}]"),
                    format!("is {h}, expected a fraction of the target height in -1..=3"),
                ));
            }
        }
        if self.ring_views > 100_000 || self.sphere_views > 100_000 {
            return Err((
                "views.ring_views".into(),
                "more than 100000 views per primitive".into(),
            ));
        }
        non_negative("views.surface_spacing_m", self.surface_spacing_m)?;
        if !(self.glance_max_deg.is_finite()
            && self.glance_max_deg > 0.0
            && self.glance_max_deg < 90.0)
        {
            return Err((
                "views.glance_max_deg".into(),
                format!(
                    "is {}, expected an angle in (0, 90) degrees",
                    self.glance_max_deg
                ),
            ));
        }
        if !(self.hpr_gamma.is_finite() && (0.0..=8.0).contains(&self.hpr_gamma)) {
            return Err((
                "views.hpr_gamma".into(),
                format!("is {}, expected 0..=8", self.hpr_gamma),
            ));
        }
        positive("views.cell_m", self.cell_m)?;
        if !(self.min_visible_fraction.is_finite()
            && self.min_visible_fraction > 0.0
            && self.min_visible_fraction <= 1.0)
        {
            return Err((
                "views.min_visible_fraction".into(),
                format!("is {}, expected (0, 1]", self.min_visible_fraction),
            ));
        }
        if self.k == 0 || self.k > 64 {
            return Err(("views.k".into(), format!("is {}, expected 1..=64", self.k)));
        }
        if !matches!(
            self.method.as_str(),
            "greedy" | "sip" | "lagrangian" | "exact"
        ) {
            return Err((
                "views.method".into(),
                format!(
                    "is \"{}\", expected \"greedy\", \"sip\", \"lagrangian\" or \"exact\"",
                    self.method
                ),
            ));
        }
        Ok(())
    }
}
