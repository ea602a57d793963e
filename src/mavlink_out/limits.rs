//! The autopilot's own speed limits, and a trajectory retimed to them.
//!
//! An autopilot flies a mission (and follows offboard setpoints) no faster
//! than its parameters allow: PX4 `MPC_XY_CRUISE` (5 m/s), `MPC_Z_V_AUTO_UP`
//! (3 m/s) and `MPC_Z_V_AUTO_DN` (1.5 m/s); ArduPilot Copter `WPNAV_SPEED`
//! (10 m/s), `WPNAV_SPEED_UP` (2.5 m/s) and `WPNAV_SPEED_DN` (1.5 m/s). A
//! trajectory that climbs at 4.9 m/s is flown late and off its path (real
//! PX4 in offboard: captures up to 7.6 m off, 95.6 % coverage). So what goes
//! to a vehicle is first [`retime`]d: the same path, the same views at the
//! same places, but no faster than the limits.
//!
//! Retiming: for samples `i` at times `t_i` with velocity `v_i`, the speed
//! factor `f_i = min(1, H / |v_xy|, U / v_z⁺, D / v_z⁻)` (with a 5 % margin for
//! tracking); each interval is stretched by the smaller factor of its ends,
//! `Δt' = Δt / min(f_i, f_{i+1})`; velocities and yaw rates are scaled by
//! `f_i`, accelerations recomputed from the new velocities; every event time
//! (views, captures) is carried through the same piecewise-linear time map.

use super::Flavour;
use crate::traj::SampledTrajectory;

/// Share of a limit the retimed trajectory uses (room for tracking).
const MARGIN: f64 = 0.95;

/// Speed limits of the autopilot flying the trajectory, m/s.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AutopilotLimits {
    /// Horizontal speed.
    pub horizontal_m_s: f64,
    /// Climb rate.
    pub climb_m_s: f64,
    /// Descent rate.
    pub descent_m_s: f64,
}

impl AutopilotLimits {
    /// The firmware defaults of `flavour` (see the module doc).
    pub fn defaults(flavour: Flavour) -> Self {
        match flavour {
            Flavour::Px4 => Self {
                horizontal_m_s: 5.0,
                climb_m_s: 3.0,
                descent_m_s: 1.5,
            },
            Flavour::ArduPilot => Self {
                horizontal_m_s: 10.0,
                climb_m_s: 2.5,
                descent_m_s: 1.5,
            },
        }
    }

    /// The parameter names of `flavour` and their unit scale to m/s.
    pub fn parameters(flavour: Flavour) -> [(&'static str, f64); 3] {
        match flavour {
            Flavour::Px4 => [
                ("MPC_XY_CRUISE", 1.0),
                ("MPC_Z_V_AUTO_UP", 1.0),
                ("MPC_Z_V_AUTO_DN", 1.0),
            ],
            Flavour::ArduPilot => [
                ("WPNAV_SPEED", 0.01),
                ("WPNAV_SPEED_UP", 0.01),
                ("WPNAV_SPEED_DN", 0.01),
            ],
        }
    }

    /// The speed factor (≤ 1) a velocity (ENU, m/s) must be scaled by.
    fn factor(&self, v: &nalgebra::Vector3<f64>) -> f64 {
        let mut f: f64 = 1.0;
        let h = v.x.hypot(v.y);
        if h > 1e-9 {
            f = f.min(MARGIN * self.horizontal_m_s / h);
        }
        if v.z > 1e-9 {
            f = f.min(MARGIN * self.climb_m_s / v.z);
        }
        if v.z < -1e-9 {
            f = f.min(MARGIN * self.descent_m_s / -v.z);
        }
        f.max(1e-3)
    }
}

/// `traj` no faster than `limits` (see the module doc); unchanged where it
/// already is.
pub fn retime(traj: &SampledTrajectory, limits: &AutopilotLimits) -> SampledTrajectory {
    let s = &traj.samples;
    if s.len() < 2 {
        return traj.clone();
    }
    let f: Vec<f64> = s
        .iter()
        .map(|p| limits.factor(&p.velocity_enu_m_s))
        .collect();
    // New sample times.
    let mut t_new = Vec::with_capacity(s.len());
    t_new.push(s[0].t_s);
    for i in 1..s.len() {
        let dt = s[i].t_s - s[i - 1].t_s;
        let prev = t_new[i - 1];
        t_new.push(prev + dt / f[i - 1].min(f[i]));
    }
    let map = |t: f64| -> f64 {
        let i = s.partition_point(|p| p.t_s <= t);
        if i == 0 {
            return t_new[0] + (t - s[0].t_s);
        }
        if i >= s.len() {
            return t_new[s.len() - 1] + (t - s[s.len() - 1].t_s);
        }
        let (a, b) = (s[i - 1].t_s, s[i].t_s);
        let u = if b > a { (t - a) / (b - a) } else { 0.0 };
        t_new[i - 1] + u * (t_new[i] - t_new[i - 1])
    };
    let mut out = traj.clone();
    for (i, p) in out.samples.iter_mut().enumerate() {
        p.t_s = t_new[i];
        p.velocity_enu_m_s *= f[i];
        p.yaw_rate_rad_s *= f[i];
    }
    let n = out.samples.len();
    for i in 0..n {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = out.samples[b].t_s - out.samples[a].t_s;
        if dt > 1e-9 && f[a].min(f[i]).min(f[b]) < 1.0 {
            out.samples[i].accel_enu_m_s2 =
                (out.samples[b].velocity_enu_m_s - out.samples[a].velocity_enu_m_s) / dt;
        }
    }
    for v in &mut out.views {
        v.t_s = map(v.t_s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink_out::synthetic::orbit;

    #[test]
    fn a_fast_climb_is_slowed_to_the_limit_and_the_path_and_views_stay() {
        // An orbit (2.1 m/s) with a climb of 4 m/s laid over it.
        let mut t = orbit(20.0, 10.0, 60.0, 4);
        for p in &mut t.samples {
            p.position_enu_m.z = 4.0 * p.t_s;
            p.velocity_enu_m_s.z = 4.0;
        }
        let lim = AutopilotLimits::defaults(Flavour::Px4);
        let r = retime(&t, &lim);
        assert_eq!(r.samples.len(), t.samples.len());
        for (a, b) in t.samples.iter().zip(&r.samples) {
            assert_eq!(a.position_enu_m, b.position_enu_m);
            assert!(b.velocity_enu_m_s.z <= 0.95 * 3.0 + 1e-9);
        }
        // 4 m/s → 2.85 m/s: the flight takes 4 / 2.85 as long.
        let ratio = r.duration_s() / t.duration_s();
        assert!((ratio - 4.0 / 2.85).abs() < 1e-6, "{ratio}");
        // Each view at the same place, at its new time.
        for (a, b) in t.views.iter().zip(&r.views) {
            assert_eq!(a.position_enu_m, b.position_enu_m);
            assert!((b.t_s - a.t_s * ratio).abs() < 1e-6, "{} {}", a.t_s, b.t_s);
        }
        // Within the limits already: unchanged.
        let slow = orbit(20.0, 10.0, 60.0, 4);
        assert_eq!(retime(&slow, &lim), slow);
    }
}
