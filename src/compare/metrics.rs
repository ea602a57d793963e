//! The figures every plan is scored by (ours and each baseline), from its
//! images and its flown (sampled) path.
//!
//! - coverage: surface cells seen by ≥ 1 and ≥ k images under the views
//!   stage's visibility model ([`crate::views::seen_by`]);
//! - path length Σ‖Δr‖, flight time, energy proxy ∫‖T‖² dt (trapezoid rule);
//! - line of sight: g(t) = cos ψ_max − c(t) · (r_t − r)/‖r_t − r‖ (eq. 4.12;
//!   ≤ 0 when the target centre r_t is within ψ_max of the boresight c), the
//!   largest value and angle;
//! - clearance: min over samples and keep-outs of max_k (n_k · r − d_k) with
//!   d_k the face offsets of the *raw* keep-out hull (the zone's margin taken
//!   back off): the signed distance bound to the hull of the obstacle itself,
//!   exact inside (negative) and a lower bound outside — the same definition
//!   as the safety gate's `keep_out` check ([`crate::safety`]), for every
//!   plan alike. A value ≥ the zone's margin means outside the inflated zone.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::scene::keepout::KeepOut;

/// One sample of a flown plan, in the form every plan can give.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathSample {
    /// Time, s.
    pub t_s: f64,
    /// Position, ENU m.
    pub position_m: Point3<f64>,
    /// Velocity, ENU m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Camera boresight, unit ENU.
    pub camera_dir: Vector3<f64>,
    /// Collective thrust, N.
    pub thrust_n: f64,
    /// Tilt of the thrust axis from vertical, rad.
    pub tilt_rad: f64,
    /// Body-rate magnitude, rad/s (finite differences of the attitude; 0
    /// for the point-mass baselines).
    pub rate_rad_s: f64,
}

/// Coverage of a set of images: per cell, how many images see it.
pub fn cell_counts(n_cells: usize, columns: impl IntoIterator<Item = Vec<u32>>) -> Vec<u32> {
    let mut counts = vec![0u32; n_cells];
    for col in columns {
        for r in col {
            counts[r as usize] += 1;
        }
    }
    counts
}

/// Cells seen at least `k` times.
pub fn covered(counts: &[u32], k: u32) -> usize {
    counts.iter().filter(|&&c| c >= k).count()
}

/// Σ‖Δr‖, m.
pub fn path_length_m(samples: &[PathSample]) -> f64 {
    samples
        .windows(2)
        .map(|w| (w[1].position_m - w[0].position_m).norm())
        .sum()
}

/// ∫‖T‖² dt by the trapezoid rule, N²·s.
pub fn energy_n2_s(samples: &[PathSample]) -> f64 {
    samples
        .windows(2)
        .map(|w| 0.5 * (w[0].thrust_n.powi(2) + w[1].thrust_n.powi(2)) * (w[1].t_s - w[0].t_s))
        .sum()
}

/// g = cos ψ_max − c · (r_t − r)/‖r_t − r‖ of one sample.
pub fn los_value(cos_max: f64, target_m: &Point3<f64>, s: &PathSample) -> f64 {
    let d = target_m - s.position_m;
    let n = d.norm();
    if n < 1e-9 {
        return cos_max - 1.0;
    }
    cos_max - s.camera_dir.dot(&(d / n))
}

/// Angle between the boresight and the direction to the target, rad.
pub fn los_angle_rad(target_m: &Point3<f64>, s: &PathSample) -> f64 {
    let d = target_m - s.position_m;
    match d.try_normalize(1e-9) {
        Some(u) => s.camera_dir.dot(&u).clamp(-1.0, 1.0).acos(),
        None => 0.0,
    }
}

/// Smallest signed clearance to the raw keep-out hulls, m (negative
/// inside; see the module doc), and the time where it occurs.
pub fn min_clearance_m(samples: &[PathSample], keep_outs: &[KeepOut]) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for s in samples {
        for k in keep_outs {
            if k.half_spaces.is_empty() {
                continue;
            }
            let m = k.half_space_margin_m(&s.position_m) + k.margin_m;
            if m < best.0 {
                best = (m, s.t_s);
            }
        }
    }
    best
}

/// One plan's row of the comparison table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanMetrics {
    /// Plan name (`ours`, `survey`, `orbits`, `structure_scan`).
    pub plan: String,
    /// Number of images.
    pub images: usize,
    /// Surface cells of the target.
    pub cells: usize,
    /// Cells seen by ≥ 1 image.
    pub covered_1: usize,
    /// Cells seen by ≥ k images.
    pub covered_k: usize,
    /// The k of `covered_k`.
    pub k: u32,
    /// covered_1 / cells, %.
    pub coverage_1_pct: f64,
    /// covered_k / cells, %.
    pub coverage_k_pct: f64,
    /// Path length, m.
    pub path_length_m: f64,
    /// Flight time, s.
    pub flight_time_s: f64,
    /// ∫‖T‖² dt, N²·s.
    pub energy_n2_s: f64,
    /// Largest line-of-sight value g (≤ 0 satisfied), dimensionless.
    pub max_los_value: f64,
    /// Largest angle between the boresight and the target centre, degrees.
    pub max_los_angle_deg: f64,
    /// Share of the flight time with g > 0, %.
    pub los_violated_pct: f64,
    /// Smallest clearance to the raw keep-out hulls, m (negative: inside).
    pub min_clearance_m: f64,
    /// Largest speed, m/s.
    pub max_speed_m_s: f64,
    /// Cells multi-view stereo can triangulate from the images, % of `cells`
    /// ([`super::reconstructability`], default criteria); set by `compare`.
    pub reconstructable_pct: f64,
}

/// Scores one plan.
#[allow(clippy::too_many_arguments)] // the figures of one plan, all plain values
pub fn score(
    plan: &str,
    images: usize,
    counts: &[u32],
    k: u32,
    samples: &[PathSample],
    target_m: &Point3<f64>,
    cos_los: f64,
    keep_outs: &[KeepOut],
) -> PlanMetrics {
    let cells = counts.len();
    let (c1, ck) = (covered(counts, 1), covered(counts, k));
    let pct = |c: usize| {
        if cells == 0 {
            0.0
        } else {
            100.0 * c as f64 / cells as f64
        }
    };
    let g: Vec<f64> = samples
        .iter()
        .map(|s| los_value(cos_los, target_m, s))
        .collect();
    let tf = samples.last().map_or(0.0, |s| s.t_s);
    let violated: f64 = samples
        .windows(2)
        .zip(g.windows(2))
        .filter(|(_, gg)| gg[0] > 0.0 || gg[1] > 0.0)
        .map(|(w, _)| w[1].t_s - w[0].t_s)
        .sum::<f64>()
        + 0.0; // an empty f64 sum is −0
    PlanMetrics {
        plan: plan.into(),
        images,
        cells,
        covered_1: c1,
        covered_k: ck,
        k,
        coverage_1_pct: pct(c1),
        coverage_k_pct: pct(ck),
        path_length_m: path_length_m(samples),
        flight_time_s: tf,
        energy_n2_s: energy_n2_s(samples),
        max_los_value: g.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        max_los_angle_deg: samples
            .iter()
            .map(|s| los_angle_rad(target_m, s))
            .fold(0.0, f64::max)
            .to_degrees(),
        los_violated_pct: if tf > 0.0 { 100.0 * violated / tf } else { 0.0 },
        min_clearance_m: min_clearance_m(samples, keep_outs).0,
        max_speed_m_s: samples
            .iter()
            .map(|s| s.velocity_m_s.norm())
            .fold(0.0, f64::max),
        reconstructable_pct: 0.0,
    }
}
