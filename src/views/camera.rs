//! The camera model and a view pose (thesis 3.3.1–3.3.2).
//!
//! A pose is a position C (local ENU metres) and a look-at point T. The
//! boresight is f = (T − C)/‖T − C‖; yaw ψ = atan2(f_y, f_x) is measured in ENU
//! from east, counter-clockwise (MAVLink's NED yaw is π/2 − ψ, converted in
//! `frames`), and the gimbal pitch θ = asin(f_z) is positive up, −π/2 straight
//! down. With roll zero the camera axes are
//!
//! - forward f = (cos θ cos ψ, cos θ sin ψ, sin θ),
//! - right   r = (sin ψ, −cos ψ, 0),
//! - up      u = r × f.
//!
//! A point p with d = p − C is inside the view frustum when its camera
//! coordinates (x, y, z) = (d·r, d·u, d·f) satisfy z > 0, |x| ≤ z tan(h/2),
//! |y| ≤ z tan(v/2) and r_min ≤ ‖d‖ ≤ r_max (h, v the fields of view).

use nalgebra::{Point3, Vector3};
use serde::Serialize;

/// A pinhole camera with a usable range interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Camera {
    /// Horizontal field of view, radians.
    pub hfov_rad: f64,
    /// Vertical field of view, radians.
    pub vfov_rad: f64,
    /// Nearest usable distance, metres.
    pub min_range_m: f64,
    /// Farthest usable distance, metres.
    pub max_range_m: f64,
}

/// A camera pose: position and look direction (roll zero), local ENU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    /// Camera position, metres.
    pub position_m: [f64; 3],
    /// Yaw ψ, radians, ENU (from east, counter-clockwise), in (−π, π].
    pub yaw_rad: f64,
    /// Gimbal pitch θ, radians, positive up, in [−π/2, π/2].
    pub pitch_rad: f64,
}

impl Pose {
    /// The pose at `position_m` looking at `target_m`; `None` when they coincide.
    pub fn look_at(position_m: Point3<f64>, target_m: Point3<f64>) -> Option<Self> {
        let f = (target_m - position_m).try_normalize(1e-9)?;
        let pitch = f.z.clamp(-1.0, 1.0).asin();
        // Straight up or down: yaw is arbitrary; take 0 (east).
        let yaw = if f.x.abs() < 1e-12 && f.y.abs() < 1e-12 {
            0.0
        } else {
            f.y.atan2(f.x)
        };
        Some(Self {
            position_m: position_m.coords.into(),
            yaw_rad: yaw,
            pitch_rad: pitch,
        })
    }

    /// The camera position as a point.
    pub fn position(&self) -> Point3<f64> {
        Point3::from(self.position_m)
    }

    /// (forward, right, up) unit axes in ENU.
    pub fn axes(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (sy, cy) = self.yaw_rad.sin_cos();
        let (sp, cp) = self.pitch_rad.sin_cos();
        let f = Vector3::new(cp * cy, cp * sy, sp);
        let r = Vector3::new(sy, -cy, 0.0);
        let u = r.cross(&f);
        (f, r, u)
    }
}

/// A pose and camera ready for fast frustum tests.
#[derive(Debug, Clone, Copy)]
pub struct Frustum {
    c: Vector3<f64>,
    f: Vector3<f64>,
    r: Vector3<f64>,
    u: Vector3<f64>,
    tan_h: f64,
    tan_v: f64,
    min2: f64,
    max2: f64,
}

impl Frustum {
    /// The frustum of `camera` at `pose`.
    pub fn new(camera: &Camera, pose: &Pose) -> Self {
        let (f, r, u) = pose.axes();
        Self {
            c: Vector3::from(pose.position_m),
            f,
            r,
            u,
            tan_h: (camera.hfov_rad / 2.0).tan(),
            tan_v: (camera.vfov_rad / 2.0).tan(),
            min2: camera.min_range_m * camera.min_range_m,
            max2: camera.max_range_m * camera.max_range_m,
        }
    }

    /// True when `p` is inside the field of view and the range interval.
    #[inline]
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        let d = p - self.c;
        let z = d.dot(&self.f);
        if z <= 0.0 {
            return false;
        }
        let n2 = d.norm_squared();
        if n2 < self.min2 || n2 > self.max2 {
            return false;
        }
        d.dot(&self.r).abs() <= z * self.tan_h && d.dot(&self.u).abs() <= z * self.tan_v
    }

    /// True when some point of the ball (centre `p`, radius `r_m`) may be
    /// inside the frustum (conservative: never false for a ball that is).
    pub fn may_contain_ball(&self, p: &Vector3<f64>, r_m: f64) -> bool {
        let d = p - self.c;
        let n = d.norm();
        if n + r_m < self.min2.sqrt() || n - r_m > self.max2.sqrt() {
            return false;
        }
        let z = d.dot(&self.f);
        if z < -r_m {
            return false;
        }
        // Side planes through C with inward normals; distance test.
        let ch = (1.0 + self.tan_h * self.tan_h).sqrt();
        let cv = (1.0 + self.tan_v * self.tan_v).sqrt();
        let x = d.dot(&self.r);
        let y = d.dot(&self.u);
        (x.abs() - z * self.tan_h) / ch <= r_m && (y.abs() - z * self.tan_v) / cv <= r_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_gives_yaw_and_pitch() {
        let p = Pose::look_at(Point3::new(0.0, 0.0, 10.0), Point3::new(0.0, 10.0, 0.0)).unwrap();
        assert!((p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((p.pitch_rad + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        let (f, r, u) = p.axes();
        assert!((f - Vector3::new(0.0, 1.0, -1.0).normalize()).norm() < 1e-12);
        assert!((r - Vector3::x()).norm() < 1e-12);
        assert!(u.z > 0.0 && u.dot(&f).abs() < 1e-12);
    }

    #[test]
    fn frustum_contains_the_centre_not_the_back() {
        let cam = Camera {
            hfov_rad: 1.0,
            vfov_rad: 0.8,
            min_range_m: 1.0,
            max_range_m: 20.0,
        };
        let pose = Pose::look_at(Point3::origin(), Point3::new(10.0, 0.0, 0.0)).unwrap();
        let fr = Frustum::new(&cam, &pose);
        assert!(fr.contains(&Vector3::new(5.0, 0.0, 0.0)));
        assert!(!fr.contains(&Vector3::new(-5.0, 0.0, 0.0)));
        assert!(!fr.contains(&Vector3::new(0.5, 0.0, 0.0)));
        assert!(!fr.contains(&Vector3::new(25.0, 0.0, 0.0)));
        // tan(0.5) ≈ 0.546: y = 2.5 at x = 5 is inside, 3 is not.
        assert!(fr.contains(&Vector3::new(5.0, 2.5, 0.0)));
        assert!(!fr.contains(&Vector3::new(5.0, 3.0, 0.0)));
        assert!(fr.may_contain_ball(&Vector3::new(5.0, 3.0, 0.0), 0.5));
        assert!(!fr.may_contain_ball(&Vector3::new(5.0, 5.0, 0.0), 0.5));
    }
}
