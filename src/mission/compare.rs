//! `[compare]`: the settings of the ground-station patterns `scanplan compare`
//! flies against our plan (see [`crate::compare::baselines`]). Every key is
//! optional; the defaults are QGroundControl-like.
//!
//! ```toml
//! [compare]
//! survey_front_overlap_pct = 80.0     # along-track overlap of the nadir survey
//! survey_side_overlap_pct = 70.0      # across-track overlap
//! survey_above_top_m = 5.0            # survey height above the target's top (default: views.standoff_m)
//! orbit_height_fractions = [0.2, 0.55, 0.9, 1.25]  # orbit heights / target height above its ground
//! orbit_step_deg = 15.0               # azimuth between two orbit images
//! standoff_m = 5.0                    # orbits' and structure scan's distance from the footprint (default: views.standoff_m)
//! structure_front_overlap_pct = 70.0  # structure scan, along a layer
//! structure_side_overlap_pct = 60.0   # structure scan, between layers
//! ```
//!
//! Ranges: overlaps 0 ≤ x ≤ 95 %; 1–16 orbit fractions, each in (0, 3];
//! orbit step in [1°, 120°]; standoff in (0, 1000] m; survey height in
//! [0, 1000] m.

use serde::{Deserialize, Serialize};

/// The `[compare]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompareSection {
    /// Survey along-track overlap, %.
    pub survey_front_overlap_pct: f64,
    /// Survey across-track overlap, %.
    pub survey_side_overlap_pct: f64,
    /// Survey height above the target's top, m (None: `views.standoff_m`).
    pub survey_above_top_m: Option<f64>,
    /// Orbit heights as fractions of the target's height above its ground.
    pub orbit_height_fractions: Vec<f64>,
    /// Azimuth between two orbit images, degrees.
    pub orbit_step_deg: f64,
    /// Orbits' and structure scan's standoff from the footprint, m (None: `views.standoff_m`).
    pub standoff_m: Option<f64>,
    /// Structure-scan overlap along a layer, %.
    pub structure_front_overlap_pct: f64,
    /// Structure-scan overlap between layers, %.
    pub structure_side_overlap_pct: f64,
}

impl Default for CompareSection {
    fn default() -> Self {
        Self {
            survey_front_overlap_pct: 80.0,
            survey_side_overlap_pct: 70.0,
            survey_above_top_m: None,
            orbit_height_fractions: vec![0.2, 0.55, 0.9, 1.25],
            orbit_step_deg: 15.0,
            standoff_m: None,
            structure_front_overlap_pct: 70.0,
            structure_side_overlap_pct: 60.0,
        }
    }
}

impl CompareSection {
    /// Range checks; the error is (dotted field, what is wrong and what was expected).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, p: String| Err((format!("compare.{f}"), p));
        for (f, v) in [
            ("survey_front_overlap_pct", self.survey_front_overlap_pct),
            ("survey_side_overlap_pct", self.survey_side_overlap_pct),
            (
                "structure_front_overlap_pct",
                self.structure_front_overlap_pct,
            ),
            (
                "structure_side_overlap_pct",
                self.structure_side_overlap_pct,
            ),
        ] {
            if !(v.is_finite() && (0.0..=95.0).contains(&v)) {
                return bad(f, format!("is {v}, expected 0..=95 %"));
            }
        }
        if let Some(v) = self.survey_above_top_m {
            if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
                return bad("survey_above_top_m", format!("is {v}, expected 0..=1000 m"));
            }
        }
        if let Some(v) = self.standoff_m {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return bad("standoff_m", format!("is {v}, expected > 0 and ≤ 1000 m"));
            }
        }
        let n = self.orbit_height_fractions.len();
        if !(1..=16).contains(&n) {
            return bad(
                "orbit_height_fractions",
                format!("has {n} entries, expected 1 to 16"),
            );
        }
        if let Some((i, v)) = self
            .orbit_height_fractions
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0 && **v <= 3.0))
        {
            return bad(
                "orbit_height_fractions",
                format!("[{i}] is {v}, expected a fraction of the target height in (0, 3]"),
            );
        }
        let s = self.orbit_step_deg;
        if !(s.is_finite() && (1.0..=120.0).contains(&s)) {
            return bad(
                "orbit_step_deg",
                format!("is {s}, expected 1..=120 degrees"),
            );
        }
        Ok(())
    }
}
