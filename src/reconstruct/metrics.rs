//! What a reconstruction is worth, against the target's own points.
//!
//! * **Completeness at τ**: the share of the reference points (the target's
//!   points as the scene stage kept them) that have a reconstructed point
//!   within τ (2 and 5 cm).
//! * **Accuracy**: for the reconstructed points within 0.5 m of the target,
//!   the median and 90th percentile of the distance to the target surface:
//!   |n·(p − q)| to the tangent plane of the nearest reference point q (normal
//!   n) when the reference has normals — a sparse reference (the built-in
//!   scene's 0.2 m spacing) would otherwise put a perfect point up to half a
//!   spacing off — else ‖p − q‖.
//! * A free SfM model lives in a frame of its own. It is brought into the
//!   planning frame by the similarity (s, R, t) that best maps its camera
//!   centres onto the planned ones (Umeyama 1991, least squares), which needs
//!   three registered images not on one line; the residual of that fit is
//!   reported (how far the free model's cameras are from the plan's).

use nalgebra::{Matrix3, Point3, Vector3};
use serde::Serialize;

use crate::spatial::KdIndex;

/// Completeness and accuracy of a point set against the reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quality {
    /// Share of reference points with a reconstructed point within 2 cm, %.
    pub completeness_2cm_pct: f64,
    /// Share of reference points with a reconstructed point within 5 cm, %.
    pub completeness_5cm_pct: f64,
    /// Reconstructed points within 0.5 m of the target.
    pub points_on_target: usize,
    /// Median distance of those to the nearest reference point, m.
    pub accuracy_median_m: f64,
    /// 90th percentile of that distance, m.
    pub accuracy_p90_m: f64,
}

/// Radius around the target within which reconstructed points count, m.
const ON_TARGET_M: f64 = 0.5;

/// Quality of `points_m` (planning frame) against `reference_m` (with its
/// unit normals, when known, for the accuracy).
pub fn quality(
    reference_m: &[Point3<f64>],
    normals: Option<&[Vector3<f64>]>,
    points_m: &[Point3<f64>],
) -> Quality {
    let rec = KdIndex::new(points_m);
    let (mut c2, mut c5) = (0usize, 0usize);
    if !rec.is_empty() {
        for p in reference_m {
            if let Some(&(_, d2)) = rec.nearest_k(p, 1).first() {
                c2 += usize::from(d2 <= 0.02 * 0.02);
                c5 += usize::from(d2 <= 0.05 * 0.05);
            }
        }
    }
    let refs = KdIndex::new(reference_m);
    let normals = normals.filter(|n| n.len() == reference_m.len());
    let mut d: Vec<f64> = points_m
        .iter()
        .filter_map(|p| refs.nearest_k(p, 1).first().copied())
        .zip(points_m)
        .filter(|&((_, d2), _)| d2.sqrt() <= ON_TARGET_M)
        .map(|((j, d2), p)| match normals {
            Some(n) => n[j].dot(&(p - reference_m[j])).abs(),
            None => d2.sqrt(),
        })
        .collect();
    d.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        d.get(((d.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let n = reference_m.len().max(1) as f64;
    Quality {
        completeness_2cm_pct: 100.0 * c2 as f64 / n,
        completeness_5cm_pct: 100.0 * c5 as f64 / n,
        points_on_target: d.len(),
        accuracy_median_m: pct(0.5),
        accuracy_p90_m: pct(0.9),
    }
}

/// A similarity transform x ↦ s R x + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Scale.
    pub scale: f64,
    /// Rotation.
    pub rotation: Matrix3<f64>,
    /// Translation.
    pub translation: Vector3<f64>,
    /// RMS distance of the mapped sources to their targets, m.
    pub rms_m: f64,
}

impl Similarity {
    /// Applies the transform.
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.scale * (self.rotation * p.coords) + self.translation)
    }
}

/// Umeyama's least-squares similarity from `src` to `dst` (paired); `None`
/// with fewer than three pairs or when they are (nearly) collinear.
pub fn umeyama(src: &[Point3<f64>], dst: &[Point3<f64>]) -> Option<Similarity> {
    let n = src.len();
    if n < 3 || dst.len() != n {
        return None;
    }
    let mean = |v: &[Point3<f64>]| v.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n as f64;
    let (ms, md) = (mean(src), mean(dst));
    let mut cov = Matrix3::zeros();
    let mut var_s = 0.0;
    for (s, d) in src.iter().zip(dst) {
        let (a, b) = (s.coords - ms, d.coords - md);
        cov += b * a.transpose();
        var_s += a.norm_squared();
    }
    cov /= n as f64;
    var_s /= n as f64;
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let sv = svd.singular_values;
    if var_s <= 1e-12 || sv[1] <= 1e-9 * sv[0].max(1e-300) {
        return None;
    }
    let mut sgn = Matrix3::identity();
    if (u.determinant() * vt.determinant()) < 0.0 {
        sgn[(2, 2)] = -1.0;
    }
    let rotation = u * sgn * vt;
    let scale = (sv[0] * sgn[(0, 0)] + sv[1] * sgn[(1, 1)] + sv[2] * sgn[(2, 2)]) / var_s;
    let translation = md - scale * (rotation * ms);
    let mut sim = Similarity {
        scale,
        rotation,
        translation,
        rms_m: 0.0,
    };
    let ss: f64 = src
        .iter()
        .zip(dst)
        .map(|(s, d)| (sim.apply(s) - d).norm_squared())
        .sum();
    sim.rms_m = (ss / n as f64).sqrt();
    Some(sim)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn umeyama_recovers_a_similarity() {
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1).into_inner();
        let src: Vec<Point3<f64>> = (0..8)
            .map(|i| Point3::new(i as f64, (i * i) as f64 * 0.3, (i % 3) as f64))
            .collect();
        let dst: Vec<Point3<f64>> = src
            .iter()
            .map(|p| Point3::from(2.5 * (r * p.coords) + Vector3::new(1.0, -4.0, 7.0)))
            .collect();
        let s = umeyama(&src, &dst).expect("fit");
        assert!((s.scale - 2.5).abs() < 1e-9, "{}", s.scale);
        assert!((s.rotation - r).norm() < 1e-9);
        assert!(s.rms_m < 1e-9);
        let line: Vec<Point3<f64>> = (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(umeyama(&line, &line).is_none());
    }

    #[test]
    fn completeness_counts_reference_points_near_the_reconstruction() {
        let reference: Vec<Point3<f64>> = (0..100)
            .map(|i| Point3::new(i as f64 * 0.1, 0.0, 0.0))
            .collect();
        // Half the points reconstructed, 1 cm off; one stray point far away.
        let mut rec: Vec<Point3<f64>> = reference
            .iter()
            .take(50)
            .map(|p| p + Vector3::new(0.0, 0.01, 0.0))
            .collect();
        rec.push(Point3::new(0.0, 5.0, 0.0));
        let q = quality(&reference, None, &rec);
        // With normals (along y) the accuracy is the distance to the plane.
        let normals = vec![Vector3::y(); reference.len()];
        let on_plane: Vec<Point3<f64>> = reference
            .iter()
            .map(|p| p + Vector3::new(0.04, 0.0, 0.0))
            .collect();
        let qp = quality(&reference, Some(&normals), &on_plane);
        assert!(qp.accuracy_median_m < 1e-9, "{qp:?}");
        assert!((q.completeness_5cm_pct - 50.0).abs() < 1e-9, "{q:?}");
        assert!((q.completeness_2cm_pct - 50.0).abs() < 1e-9);
        assert_eq!(q.points_on_target, 50);
        assert!((q.accuracy_median_m - 0.01).abs() < 1e-6);
    }
}
