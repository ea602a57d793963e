//! Hidden-point removal (Katz, Tal & Basri, "Direct visibility of point sets",
//! SIGGRAPH 2007), the visibility operator of thesis 3.3.2.
//!
//! With the viewpoint C at the origin, every point pᵢ is reflected through a
//! sphere of radius R about C by the *spherical flip*
//!
//! ```text
//! p̂ᵢ = pᵢ + 2 (R − ‖pᵢ‖) pᵢ / ‖pᵢ‖        (so ‖p̂ᵢ‖ = 2R − ‖pᵢ‖),
//! ```
//!
//! and pᵢ is marked visible from C exactly when p̂ᵢ is a vertex of the convex
//! hull of {p̂ᵢ} ∪ {C}. The radius is R = max‖pᵢ − C‖ · 10^γ (γ exposed as
//! `views.hpr_gamma`). A point at depth d + Δ behind neighbours at depth d that are
//! δ radians apart is hidden when Δ ≳ (2R − d) δ²/8, so a larger γ marks *more*
//! points visible (as γ → ∞ everything is), a smaller γ hides more, including
//! points of a noisy or concave surface; sparse sampling (large δ) needs a
//! smaller γ for thin occluders. The hull is parry3d-f64's quickhull (`try_convex_hull`);
//! since parry returns copies of the hull vertices, not their indices, the
//! vertices are matched back to the input by the exact bit pattern of their
//! coordinates (a flipped point and its hull copy are bit-identical; exact
//! duplicates are all marked visible together).
//!
//! A hull failure (degenerate input) or fewer than four points gives "all
//! visible" for < 4 points (nothing can occlude) and "none visible" when the
//! hull fails, which never claims coverage that was not established.

use nalgebra::Vector3;
use parry3d_f64::math::Vector as PVec;

/// Reusable buffers for [`visible`], one per worker thread.
#[derive(Debug, Default)]
pub struct HprScratch {
    flipped: Vec<PVec>,
    keys: Vec<[u64; 3]>,
}

/// What happened in one HPR call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HprOutcome {
    /// The hull was computed; `visible` holds the result.
    Hull,
    /// Fewer than four points: every point is visible.
    TooFewPoints,
    /// The hull could not be computed: no point is marked visible.
    HullFailed,
}

fn key(v: &PVec) -> [u64; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

/// Marks which of `points_m` are visible from `viewpoint_m` (local ENU metres),
/// writing one flag per point into `visible` (resized). `gamma` is the radius
/// exponent γ.
pub fn visible(
    viewpoint_m: &Vector3<f64>,
    points_m: &[Vector3<f64>],
    gamma: f64,
    scratch: &mut HprScratch,
    visible: &mut Vec<bool>,
) -> HprOutcome {
    visible.clear();
    visible.resize(points_m.len(), false);
    if points_m.len() < 4 {
        visible.iter_mut().for_each(|v| *v = true);
        return HprOutcome::TooFewPoints;
    }
    let max_d = points_m
        .iter()
        .map(|p| (p - viewpoint_m).norm_squared())
        .fold(0.0, f64::max)
        .sqrt();
    let r = max_d * 10f64.powf(gamma);
    let flipped = &mut scratch.flipped;
    flipped.clear();
    // C itself is the origin of the flip frame.
    for p in points_m {
        let d = p - viewpoint_m;
        let n = d.norm();
        let q = if n > 0.0 { d * (2.0 * r / n - 1.0) } else { d };
        flipped.push(PVec::new(q.x, q.y, q.z));
    }
    flipped.push(PVec::new(0.0, 0.0, 0.0));
    // parry asserts on some degenerate facets: never let that reach the caller.
    let hull = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        parry3d_f64::transformation::try_convex_hull(flipped)
    }));
    let Ok(Ok((verts, _))) = hull else {
        return HprOutcome::HullFailed;
    };
    let keys = &mut scratch.keys;
    keys.clear();
    keys.extend(verts.iter().map(key));
    keys.sort_unstable();
    for (v, q) in visible.iter_mut().zip(flipped.iter()) {
        *v = keys.binary_search(&key(q)).is_ok();
    }
    HprOutcome::Hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fewer_than_four_points_are_visible() {
        let mut s = HprScratch::default();
        let mut v = Vec::new();
        let pts = [Vector3::new(1.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0)];
        assert_eq!(
            visible(&Vector3::zeros(), &pts, 2.0, &mut s, &mut v),
            HprOutcome::TooFewPoints
        );
        assert_eq!(v, vec![true, true]);
    }
}
