//! Simple analytic trajectories (an orbit with views) for tests, benchmarks
//! and dry runs of the MAVLink stage without the optimiser.

use std::f64::consts::{PI, TAU};

use nalgebra::{Point3, UnitQuaternion, Vector3};

use crate::traj::{CaptureKind, SampledTrajectory, TrajectorySample, ViewEvent};

/// A constant-speed counter-clockwise orbit (ENU) of `radius_m` about the
/// origin at height `alt_m`, one revolution in `duration_s`, sampled every
/// 0.5 s, body facing the centre, camera pitched at the origin; `n_views`
/// evenly spaced views (the first at t = 0) looking at the origin.
pub fn orbit(radius_m: f64, alt_m: f64, duration_s: f64, n_views: usize) -> SampledTrajectory {
    let w = TAU / duration_s;
    let n = (duration_s / 0.5).round().max(1.0) as usize;
    let pitch = -(alt_m.atan2(radius_m));
    let state = |t: f64| {
        let th = w * t;
        let (s, c) = th.sin_cos();
        let yaw = crate::frames::wrap_pi(th + PI);
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        TrajectorySample {
            t_s: t,
            position_enu_m: Point3::new(radius_m * c, radius_m * s, alt_m),
            velocity_enu_m_s: Vector3::new(-radius_m * w * s, radius_m * w * c, 0.0),
            accel_enu_m_s2: Vector3::new(-radius_m * w * w * c, -radius_m * w * w * s, 0.0),
            attitude_wxyz: [q.w, q.i, q.j, q.k],
            yaw_enu_rad: yaw,
            yaw_rate_rad_s: w,
            thrust_n: 1.5 * 9.81,
            camera_pitch_rad: pitch,
        }
    };
    let samples = (0..=n)
        .map(|k| state(duration_s * k as f64 / n as f64))
        .collect();
    let views = (0..n_views)
        .map(|i| {
            let t = duration_s * i as f64 / n_views as f64;
            ViewEvent {
                t_s: t,
                view_id: i,
                position_enu_m: state(t).position_enu_m,
                look_at_enu_m: Point3::origin(),
                kind: CaptureKind::View,
            }
        })
        .collect();
    SampledTrajectory { samples, views }
}
