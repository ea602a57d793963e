//! Keep-out zones: the convex hull of a cluster, inflated by a safety margin,
//! in the three forms the trajectory stage can use (thesis eq. 4.9):
//!
//! - **half-spaces** {x : nᵢ · x ≤ dᵢ + m}: one per distinct hull face plane,
//!   nᵢ the outward unit normal, m the margin. Their intersection contains the
//!   hull grown by m (the Minkowski sum with a ball of radius m);
//! - a **bounding ellipsoid** {x : (x − c)ᵀ Q⁻¹ (x − c) ≤ 1}: the minimum-volume
//!   enclosing ellipsoid of the hull vertices (Khachiyan 1996, tolerance 1e-4),
//!   each semi-axis then lengthened by m, which contains the grown hull;
//! - a **bounding vertical cylinder**: the smallest circle around the hull's
//!   (x, y) vertices (Welzl 1991) plus m, from z_min − m to z_max + m.
//!
//! Hulls come from parry3d-f64 (`try_convex_hull`). Degenerate clusters
//! (coplanar or collinear, e.g. a flat sign) are thickened by a tiny jitter
//! along their thin axis before hulling, so they still get a zone.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use parry3d_f64::math::Vector as PVec;
use serde::Serialize;

/// A plane n · x ≤ d, n unit outward, local ENU metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HalfSpace {
    /// Outward unit normal.
    pub normal: [f64; 3],
    /// Offset d, metres (margin included).
    pub offset_m: f64,
}

/// An ellipsoid (x − c)ᵀ R diag(a)⁻² Rᵀ (x − c) ≤ 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ellipsoid {
    /// Centre, local ENU metres.
    pub centre_m: [f64; 3],
    /// Semi-axis lengths, metres (margin included).
    pub semi_axes_m: [f64; 3],
    /// Columns are the unit axis directions (row-major 3 × 3).
    pub axes: [[f64; 3]; 3],
}

impl Ellipsoid {
    /// The shape matrix inverse Q⁻¹ = R diag(a)⁻² Rᵀ, so x is inside when
    /// (x − c)ᵀ Q⁻¹ (x − c) ≤ 1.
    pub fn shape_inverse(&self) -> Matrix3<f64> {
        let r = Matrix3::from_fn(|i, j| self.axes[i][j]);
        let d = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| 1.0 / self.semi_axes_m[i].powi(2)));
        r * d * r.transpose()
    }

    /// True when `p` is inside or on the ellipsoid.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        let d = p - Point3::from(self.centre_m);
        d.dot(&(self.shape_inverse() * d)) <= 1.0 + 1e-9
    }
}

/// A vertical cylinder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cylinder {
    /// Axis position (x, y), metres.
    pub centre_xy_m: [f64; 2],
    /// Radius, metres (margin included).
    pub radius_m: f64,
    /// Bottom, metres.
    pub z_min_m: f64,
    /// Top, metres.
    pub z_max_m: f64,
}

/// What a keep-out zone surrounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KeepOutKind {
    /// The target itself (views look at it from outside this zone).
    Target,
    /// Any other cluster: trees, walls, towers.
    Obstacle,
}

/// One keep-out zone, local ENU metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeepOut {
    /// Cluster id it came from (clusters are numbered largest first).
    pub cluster_id: usize,
    /// Target or obstacle.
    pub kind: KeepOutKind,
    /// Margin that was added, metres.
    pub margin_m: f64,
    /// Hull vertices (not inflated).
    pub hull_vertices_m: Vec<[f64; 3]>,
    /// Hull triangles, indices into `hull_vertices_m`, counter-clockwise seen from outside.
    pub hull_triangles: Vec<[u32; 3]>,
    /// Inflated half-spaces.
    pub half_spaces: Vec<HalfSpace>,
    /// Inflated bounding ellipsoid.
    pub ellipsoid: Ellipsoid,
    /// Inflated bounding vertical cylinder.
    pub cylinder: Cylinder,
}

impl KeepOut {
    /// max over faces of nᵢ · p − dᵢ: negative inside the inflated polytope, and
    /// a lower bound on the distance outside it, metres.
    pub fn half_space_margin_m(&self, p: &Point3<f64>) -> f64 {
        self.half_spaces
            .iter()
            .map(|h| Vector3::from(h.normal).dot(&p.coords) - h.offset_m)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// True when `p` is inside the inflated polytope.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        self.half_space_margin_m(p) <= 0.0
    }
}

/// A failure to build a keep-out zone.
#[derive(Debug, thiserror::Error)]
pub enum KeepOutError {
    /// Fewer than four distinct points.
    #[error("cluster {cluster_id} has {points} distinct points, a hull needs at least 4")]
    TooFewPoints {
        /// Cluster id.
        cluster_id: usize,
        /// Distinct points.
        points: usize,
    },
    /// parry could not build a hull.
    #[error("convex hull of cluster {cluster_id} failed: {message}")]
    Hull {
        /// Cluster id.
        cluster_id: usize,
        /// parry's message.
        message: String,
    },
}

/// Builds the keep-out zone of one cluster's points.
pub fn keep_out_zone(
    points_m: &[Point3<f64>],
    cluster_id: usize,
    kind: KeepOutKind,
    margin_m: f64,
) -> Result<KeepOut, KeepOutError> {
    if points_m.len() < 4 {
        return Err(KeepOutError::TooFewPoints {
            cluster_id,
            points: points_m.len(),
        });
    }
    let centroid =
        points_m.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points_m.len() as f64;
    // Thicken degenerate (flat or linear) clusters along their thin axes.
    let mut cov = Matrix3::zeros();
    for p in points_m {
        let d = p.coords - centroid;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / points_m.len() as f64);
    let thin: Vec<Vector3<f64>> = (0..3)
        .filter(|&i| eig.eigenvalues[i].max(0.0).sqrt() < 1e-3)
        .map(|i| eig.eigenvectors.column(i).into_owned())
        .collect();
    let mut pts: Vec<PVec> = points_m.iter().map(|p| PVec::new(p.x, p.y, p.z)).collect();
    if !thin.is_empty() {
        let extra: Vec<PVec> = points_m
            .iter()
            .take(64)
            .flat_map(|p| {
                thin.iter()
                    .flat_map(move |t| [p.coords + t * 1e-3, p.coords - t * 1e-3])
            })
            .map(|v| PVec::new(v.x, v.y, v.z))
            .collect();
        pts.extend(extra);
    }
    let (verts, tris) =
        parry3d_f64::transformation::try_convex_hull(&pts).map_err(|e| KeepOutError::Hull {
            cluster_id,
            message: format!("{e:?}"),
        })?;
    let hull_vertices_m: Vec<[f64; 3]> = verts.iter().map(|v| [v.x, v.y, v.z]).collect();
    let vp: Vec<Point3<f64>> = hull_vertices_m.iter().map(|v| Point3::from(*v)).collect();
    let hull_centroid = vp.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / vp.len() as f64;
    // Distinct face planes, outward.
    let mut planes: Vec<(Vector3<f64>, f64)> = Vec::new();
    let mut hull_triangles = Vec::with_capacity(tris.len());
    for t in &tris {
        let (a, b, c) = (vp[t[0] as usize], vp[t[1] as usize], vp[t[2] as usize]);
        let mut n = (b - a).cross(&(c - a));
        let mut tri = *t;
        if n.dot(&(a.coords - hull_centroid)) < 0.0 {
            n = -n;
            tri.swap(1, 2);
        }
        hull_triangles.push(tri);
        let Some(n) = n.try_normalize(1e-12) else {
            continue;
        };
        let d = n.dot(&a.coords);
        if !planes
            .iter()
            .any(|(m, e)| m.dot(&n) > 1.0 - 1e-6 && (e - d).abs() < 1e-6)
        {
            planes.push((n, d));
        }
    }
    // Every hull vertex must satisfy every plane: recompute d as the support.
    let half_spaces = planes
        .iter()
        .map(|(n, _)| {
            let d = vp
                .iter()
                .map(|p| n.dot(&p.coords))
                .fold(f64::NEG_INFINITY, f64::max);
            HalfSpace {
                normal: [n.x, n.y, n.z],
                offset_m: d + margin_m,
            }
        })
        .collect();
    let ellipsoid = min_volume_ellipsoid(&vp, margin_m);
    let cylinder = bounding_cylinder(&vp, margin_m);
    Ok(KeepOut {
        cluster_id,
        kind,
        margin_m,
        hull_vertices_m,
        hull_triangles,
        half_spaces,
        ellipsoid,
        cylinder,
    })
}

/// Khachiyan's algorithm for the minimum-volume enclosing ellipsoid of the
/// points, then every semi-axis lengthened by `margin_m`.
pub fn min_volume_ellipsoid(points_m: &[Point3<f64>], margin_m: f64) -> Ellipsoid {
    let n = points_m.len();
    // Lift to homogeneous coordinates q_i = (p_i, 1).
    let q: Vec<nalgebra::Vector4<f64>> = points_m
        .iter()
        .map(|p| nalgebra::Vector4::new(p.x, p.y, p.z, 1.0))
        .collect();
    let mut u = vec![1.0 / n as f64; n];
    let d = 3.0;
    for _ in 0..2000 {
        let mut x = nalgebra::Matrix4::zeros();
        for (qi, &ui) in q.iter().zip(&u) {
            x += qi * qi.transpose() * ui;
        }
        let Some(xi) = x.try_inverse() else { break };
        let (mut jmax, mut mmax) = (0, f64::NEG_INFINITY);
        for (j, qj) in q.iter().enumerate() {
            let m = qj.dot(&(xi * qj));
            if m > mmax {
                mmax = m;
                jmax = j;
            }
        }
        let step = (mmax - d - 1.0) / ((d + 1.0) * (mmax - 1.0));
        if !step.is_finite() || step < 1e-4 {
            break;
        }
        for ui in u.iter_mut() {
            *ui *= 1.0 - step;
        }
        u[jmax] += step;
    }
    let c = points_m
        .iter()
        .zip(&u)
        .fold(Vector3::zeros(), |a, (p, &w)| a + p.coords * w);
    let mut s = Matrix3::zeros();
    for (p, &w) in points_m.iter().zip(&u) {
        s += p.coords * p.coords.transpose() * w;
    }
    s -= c * c.transpose();
    // A = (S)^-1 / d; scale so every point is inside (Khachiyan's tolerance).
    let shape = s * d; // Q: (x-c)^T Q^-1 (x-c) <= 1
    let eig = SymmetricEigen::new(shape);
    let mut axes = [[0.0; 3]; 3];
    let mut semi = [0.0; 3];
    for i in 0..3 {
        semi[i] = eig.eigenvalues[i].max(1e-12).sqrt();
        #[allow(clippy::needless_range_loop)] // row index into a row-major matrix
        for r in 0..3 {
            axes[r][i] = eig.eigenvectors[(r, i)];
        }
    }
    let mut e = Ellipsoid {
        centre_m: [c.x, c.y, c.z],
        semi_axes_m: semi,
        axes,
    };
    // Guarantee containment: grow uniformly to the worst point.
    let qi = e.shape_inverse();
    let worst = points_m
        .iter()
        .map(|p| {
            let dd = p.coords - c;
            dd.dot(&(qi * dd))
        })
        .fold(0.0, f64::max);
    let grow = worst.max(1.0).sqrt();
    for a in e.semi_axes_m.iter_mut() {
        *a = *a * grow + margin_m;
    }
    e
}

/// Smallest enclosing circle (Welzl, iterative move-to-front) of the points'
/// (x, y), as a vertical cylinder over their z range, grown by `margin_m`.
pub fn bounding_cylinder(points_m: &[Point3<f64>], margin_m: f64) -> Cylinder {
    let pts: Vec<[f64; 2]> = points_m.iter().map(|p| [p.x, p.y]).collect();
    let (c, r) = min_circle(&pts);
    let z_min = points_m.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let z_max = points_m
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    Cylinder {
        centre_xy_m: c,
        radius_m: r + margin_m,
        z_min_m: z_min - margin_m,
        z_max_m: z_max + margin_m,
    }
}

fn circle2(a: [f64; 2], b: [f64; 2]) -> ([f64; 2], f64) {
    let c = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    (c, ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2)).sqrt())
}

fn circle3(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> ([f64; 2], f64) {
    let d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]));
    if d.abs() < 1e-12 {
        // Collinear: the circle on the farthest pair.
        let cands = [circle2(a, b), circle2(a, c), circle2(b, c)];
        return cands
            .into_iter()
            .fold(([0.0, 0.0], -1.0), |m, x| if x.1 > m.1 { x } else { m });
    }
    let (a2, b2, c2) = (
        a[0] * a[0] + a[1] * a[1],
        b[0] * b[0] + b[1] * b[1],
        c[0] * c[0] + c[1] * c[1],
    );
    let ux = (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d;
    let uy = (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d;
    let r = ((a[0] - ux).powi(2) + (a[1] - uy).powi(2)).sqrt();
    ([ux, uy], r)
}

fn min_circle(pts: &[[f64; 2]]) -> ([f64; 2], f64) {
    let inside = |c: [f64; 2], r: f64, p: [f64; 2]| {
        ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt() <= r * (1.0 + 1e-12) + 1e-12
    };
    let Some(&first) = pts.first() else {
        return ([0.0, 0.0], 0.0);
    };
    let (mut c, mut r) = (first, 0.0);
    for i in 1..pts.len() {
        if inside(c, r, pts[i]) {
            continue;
        }
        (c, r) = (pts[i], 0.0);
        for j in 0..i {
            if inside(c, r, pts[j]) {
                continue;
            }
            (c, r) = circle2(pts[i], pts[j]);
            for k in 0..j {
                if !inside(c, r, pts[k]) {
                    (c, r) = circle3(pts[i], pts[j], pts[k]);
                }
            }
        }
    }
    (c, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(side: f64) -> Vec<Point3<f64>> {
        let mut v = Vec::new();
        for i in 0..=4 {
            for j in 0..=4 {
                for k in 0..=4 {
                    v.push(Point3::new(i as f64, j as f64, k as f64) * (side / 4.0));
                }
            }
        }
        v
    }

    #[test]
    fn cube_hull_has_six_planes_and_margin() {
        let k = keep_out_zone(&cube(2.0), 0, KeepOutKind::Obstacle, 0.5).unwrap();
        assert_eq!(k.half_spaces.len(), 6);
        assert!(k.contains(&Point3::new(-0.49, 1.0, 1.0)));
        assert!(!k.contains(&Point3::new(-0.51, 1.0, 1.0)));
        // Every hull vertex grown by the margin in any direction is inside the ellipsoid and cylinder.
        for v in &k.hull_vertices_m {
            let p = Point3::from(*v);
            for d in [
                Vector3::x(),
                -Vector3::x(),
                Vector3::y(),
                -Vector3::z(),
                Vector3::new(1.0, 1.0, 1.0).normalize(),
            ] {
                let q = p + d * 0.5;
                assert!(k.ellipsoid.contains(&q), "{q:?} outside ellipsoid");
                let c = k.cylinder;
                let r =
                    ((q.x - c.centre_xy_m[0]).powi(2) + (q.y - c.centre_xy_m[1]).powi(2)).sqrt();
                assert!(
                    r <= c.radius_m + 1e-9 && q.z >= c.z_min_m - 1e-9 && q.z <= c.z_max_m + 1e-9
                );
            }
        }
        // The MVEE of a cube is its circumscribed sphere: radius √3 (+ margin).
        for a in k.ellipsoid.semi_axes_m {
            assert!((a - (3.0f64.sqrt() + 0.5)).abs() < 0.02, "semi-axis {a}");
        }
    }

    #[test]
    fn flat_cluster_still_gets_a_zone() {
        let flat: Vec<Point3<f64>> = (0..50)
            .map(|i| Point3::new((i % 10) as f64, (i / 10) as f64, 0.0))
            .collect();
        let k = keep_out_zone(&flat, 3, KeepOutKind::Obstacle, 1.0).unwrap();
        assert!(k.contains(&Point3::new(4.0, 2.0, 0.9)));
        assert!(!k.contains(&Point3::new(4.0, 2.0, 1.1)));
    }

    #[test]
    fn min_circle_of_square() {
        let (c, r) = min_circle(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0]]);
        assert!((c[0] - 1.0).abs() < 1e-9 && (c[1] - 1.0).abs() < 1e-9);
        assert!((r - 2f64.sqrt()).abs() < 1e-9);
    }
}
