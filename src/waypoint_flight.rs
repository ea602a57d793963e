//! A waypoint mission flown the way an autopilot's position controller flies
//! it: straight legs, a trapezoidal speed profile per leg (accelerate at
//! `accel_m_s2`, cruise at `cruise_m_s`, decelerate), and at each waypoint
//! either a **stop** or a **pass-through**:
//!
//! - turn angle θ between the legs ≥ `stop_turn_rad` → the vehicle stops at
//!   the waypoint (what PX4 / ArduPilot do at the sharp corners of a survey
//!   or structure scan);
//! - smaller turns are flown through at the junction speed
//!   v_j = min(v_cruise, √(a ρ)), ρ = ½ min(L_in, L_out) / tan(θ/2) the radius
//!   of the arc tangent to both legs at half the shorter leg (θ → 0: cruise).
//!
//! A forward and a backward pass (v_{i+1}² ≤ v_i² + 2 a L_i) make every leg's
//! entry and exit speed reachable, and each leg is then a trapezoid (or a
//! triangle when it is too short to reach cruise). The acceleration of a
//! sample is the tangential one plus the centripetal v² κ of the turn it is
//! nearest to (κ = θ / mean adjacent leg length, pass-through junctions
//! only), so the thrust is T = m (a + g ẑ) of a point mass.
//!
//! Shared by the baselines of `compare` and the waypoint fallback of `plan`;
//! [`waypoint_trajectory`] turns the profile into a [`SampledTrajectory`].
//!
//! Frames: local ENU metres, seconds.

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::traj::model::G0;
use crate::traj::{CaptureKind, SampledTrajectory, TrajectorySample, ViewEvent};
use crate::views::camera::Pose;

/// One waypoint of a baseline mission.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Waypoint {
    /// Position, local ENU m.
    pub position_m: Point3<f64>,
    /// Camera boresight here (unit, ENU); interpolated between waypoints.
    pub camera_dir: Vector3<f64>,
    /// Whether an image is taken here.
    pub image: bool,
}

/// Speed and acceleration limits of the waypoint mission.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedLimits {
    /// Cruise speed, m/s.
    pub cruise_m_s: f64,
    /// Largest acceleration (tangential and centripetal), m/s².
    pub accel_m_s2: f64,
    /// Turns at or above this angle stop the vehicle, rad.
    pub stop_turn_rad: f64,
    /// Vehicle mass, kg (for the thrust).
    pub mass_kg: f64,
}

/// One sample of a flown baseline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightSample {
    /// Time since the start, s.
    pub t_s: f64,
    /// Position, ENU m.
    pub position_m: Point3<f64>,
    /// Velocity, ENU m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Acceleration, ENU m/s².
    pub accel_m_s2: Vector3<f64>,
    /// Camera boresight (unit, ENU).
    pub camera_dir: Vector3<f64>,
    /// Collective thrust ‖m (a + g ẑ)‖, N.
    pub thrust_n: f64,
}

/// The timing of a flown waypoint mission.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlownMission {
    /// Time of arrival at every (de-duplicated) waypoint, s.
    pub waypoint_times_s: Vec<f64>,
    /// Speed at every waypoint, m/s.
    pub waypoint_speeds_m_s: Vec<f64>,
    /// The waypoints after merging zero-length legs.
    pub waypoints: Vec<Waypoint>,
    /// Total time, s.
    pub duration_s: f64,
    /// Path length, m.
    pub length_m: f64,
    /// Samples at the requested rate (last one at the end).
    pub samples: Vec<FlightSample>,
}

struct Leg {
    l: f64,
    d: Vector3<f64>,
    v0: f64,
    vp: f64,
    t_acc: f64,
    t_cruise: f64,
    t_dec: f64,
}

impl Leg {
    fn duration(&self) -> f64 {
        self.t_acc + self.t_cruise + self.t_dec
    }
    /// (distance along the leg, speed, tangential acceleration) at time τ.
    fn at(&self, tau: f64, a: f64) -> (f64, f64, f64) {
        if tau < self.t_acc {
            (self.v0 * tau + 0.5 * a * tau * tau, self.v0 + a * tau, a)
        } else if tau < self.t_acc + self.t_cruise {
            let s_acc = (self.vp * self.vp - self.v0 * self.v0) / (2.0 * a);
            (s_acc + self.vp * (tau - self.t_acc), self.vp, 0.0)
        } else {
            let tt = (tau - self.t_acc - self.t_cruise).min(self.t_dec);
            let s_acc = (self.vp * self.vp - self.v0 * self.v0) / (2.0 * a);
            let s0 = s_acc + self.vp * self.t_cruise;
            (
                (s0 + self.vp * tt - 0.5 * a * tt * tt).min(self.l),
                (self.vp - a * tt).max(0.0),
                -a,
            )
        }
    }
}

fn trapezoid(l: f64, v0: f64, v1: f64, vmax: f64, a: f64) -> (f64, f64, f64, f64) {
    let vp = vmax
        .min(((2.0 * a * l + v0 * v0 + v1 * v1) / 2.0).sqrt())
        .max(v0.max(v1));
    let t_acc = (vp - v0) / a;
    let t_dec = (vp - v1) / a;
    let d_acc = (vp * vp - v0 * v0) / (2.0 * a);
    let d_dec = (vp * vp - v1 * v1) / (2.0 * a);
    let t_cruise = ((l - d_acc - d_dec).max(0.0)) / vp.max(1e-9);
    (vp, t_acc, t_cruise, t_dec)
}

/// Flies `waypoints` (at rest at the first and the last) with `limits` and
/// samples the flight at `rate_hz`.
pub fn fly(waypoints: &[Waypoint], limits: &SpeedLimits, rate_hz: f64) -> FlownMission {
    let a = limits.accel_m_s2.max(1e-6);
    let vmax = limits.cruise_m_s.max(1e-6);
    // Merge zero-length legs (keep the image flag).
    let mut wps: Vec<Waypoint> = Vec::with_capacity(waypoints.len());
    for w in waypoints {
        match wps.last_mut() {
            Some(last) if (last.position_m - w.position_m).norm() < 1e-6 => {
                last.image |= w.image;
                if w.image {
                    last.camera_dir = w.camera_dir;
                }
            }
            _ => wps.push(*w),
        }
    }
    let n = wps.len();
    if n < 2 {
        let samples = wps
            .first()
            .map(|w| FlightSample {
                t_s: 0.0,
                position_m: w.position_m,
                velocity_m_s: Vector3::zeros(),
                accel_m_s2: Vector3::zeros(),
                camera_dir: w.camera_dir,
                thrust_n: limits.mass_kg * G0,
            })
            .into_iter()
            .collect();
        return FlownMission {
            waypoint_times_s: vec![0.0; n],
            waypoint_speeds_m_s: vec![0.0; n],
            waypoints: wps,
            duration_s: 0.0,
            length_m: 0.0,
            samples,
        };
    }
    let lens: Vec<f64> = wps
        .windows(2)
        .map(|w| (w[1].position_m - w[0].position_m).norm())
        .collect();
    let dirs: Vec<Vector3<f64>> = wps
        .windows(2)
        .zip(&lens)
        .map(|(w, l)| (w[1].position_m - w[0].position_m) / *l)
        .collect();
    // Junction speeds and curvatures.
    let mut v = vec![0.0; n];
    let mut kappa = vec![0.0; n];
    let mut normal = vec![Vector3::zeros(); n];
    for i in 1..n - 1 {
        let (d0, d1) = (dirs[i - 1], dirs[i]);
        let theta = d0.dot(&d1).clamp(-1.0, 1.0).acos();
        if theta < 1e-6 {
            v[i] = vmax;
        } else if theta >= limits.stop_turn_rad {
            v[i] = 0.0;
        } else {
            let rho = 0.5 * lens[i - 1].min(lens[i]) / (theta / 2.0).tan();
            v[i] = vmax.min((a * rho).sqrt());
            kappa[i] = theta / (0.5 * (lens[i - 1] + lens[i]));
            normal[i] = (d1 - d0)
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::zeros);
        }
    }
    for i in 0..n - 1 {
        v[i + 1] = v[i + 1].min((v[i] * v[i] + 2.0 * a * lens[i]).sqrt());
    }
    for i in (0..n - 1).rev() {
        v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * a * lens[i]).sqrt());
    }
    let legs: Vec<Leg> = (0..n - 1)
        .map(|i| {
            let (vp, t_acc, t_cruise, t_dec) = trapezoid(lens[i], v[i], v[i + 1], vmax, a);
            Leg {
                l: lens[i],
                d: dirs[i],
                v0: v[i],
                vp,
                t_acc,
                t_cruise,
                t_dec,
            }
        })
        .collect();
    let mut times = vec![0.0; n];
    for i in 0..n - 1 {
        times[i + 1] = times[i] + legs[i].duration();
    }
    let tf = times[n - 1];
    let rate = if rate_hz.is_finite() && rate_hz > 0.0 {
        rate_hz
    } else {
        10.0
    };
    let count = (tf * rate).floor() as usize;
    let mut ts: Vec<f64> = (0..=count).map(|k| k as f64 / rate).collect();
    if ts.last().is_some_and(|t| tf - t > 1e-9) {
        ts.push(tf);
    }
    let mut samples = Vec::with_capacity(ts.len());
    let mut i = 0;
    for t in ts {
        while i + 1 < n - 1 && times[i + 1] <= t {
            i += 1;
        }
        let leg = &legs[i];
        let (s, speed, at) = leg.at(t - times[i], a);
        let frac = if leg.l > 0.0 { s / leg.l } else { 0.0 };
        let p = wps[i].position_m + leg.d * s;
        // Centripetal part of the nearer junction's turn.
        let j = if frac < 0.5 { i } else { i + 1 };
        let ac = normal[j] * (speed * speed * kappa[j]).min(a);
        // Tangential and centripetal parts together are held to a (the
        // corner is an approximation of the rounded turn).
        let acc = leg.d * at + ac;
        let acc = if acc.norm() > a {
            acc * (a / acc.norm())
        } else {
            acc
        };
        let cam = (wps[i].camera_dir * (1.0 - frac) + wps[i + 1].camera_dir * frac)
            .try_normalize(1e-9)
            .unwrap_or(wps[i + 1].camera_dir);
        let thrust = limits.mass_kg * (acc + Vector3::new(0.0, 0.0, G0));
        samples.push(FlightSample {
            t_s: t,
            position_m: p,
            velocity_m_s: leg.d * speed,
            accel_m_s2: acc,
            camera_dir: cam,
            thrust_n: thrust.norm(),
        });
    }
    FlownMission {
        waypoint_times_s: times,
        waypoint_speeds_m_s: v,
        waypoints: wps,
        duration_s: tf,
        length_m: lens.iter().sum(),
        samples,
    }
}

/// Time to fly a straight leg of `l_m` from rest to rest: a trapezoid, or a
/// triangle 2√(l/a) when cruise is not reached.
pub fn rest_to_rest_time_s(l_m: f64, cruise_m_s: f64, accel_m_s2: f64) -> f64 {
    let (vp, t_acc, t_cruise, t_dec) = trapezoid(l_m, 0.0, 0.0, cruise_m_s, accel_m_s2);
    let _ = vp;
    t_acc + t_cruise + t_dec
}

/// The modelled flight of a waypoint mission as a [`SampledTrajectory`] and
/// the planned camera pose of each of its images (see the module doc).
pub fn waypoint_trajectory(flown: &FlownMission) -> (SampledTrajectory, Vec<Pose>) {
    // Heading of the vehicle (and of the gimbal, which build_mission turns
    // with it when the camera looks straight down): the camera's horizontal
    // direction c_h, blended as it goes nadir toward ±east, the yaw
    // `Pose::look_at` gives a nadir image (its footprint is the same at 0 and
    // π, so the one nearer the current heading): v = c_h + (0.5 − |c_h|)⁺ b
    // (a wide band, so the turn is spread over the leg on which the camera
    // tilts down, not a jump). A survey thus flies with the image's wide side
    // across its lines, as its spacing assumes. Only a nadir image depends on
    // the heading: the gimbal's yaw is given in the earth frame otherwise.
    let heading = |c: &Vector3<f64>, prev: f64| {
        let h = c.x.hypot(c.y);
        let b = if prev.cos() >= 0.0 { 1.0 } else { -1.0 };
        let (vx, vy) = (c.x + (0.5 - h).max(0.0) * b, c.y);
        (vx.hypot(vy) > 1e-9).then(|| vy.atan2(vx))
    };
    let mut yaw = flown
        .samples
        .iter()
        .find(|s| s.camera_dir.x.hypot(s.camera_dir.y) >= 0.1)
        .map_or(0.0, |s| s.camera_dir.y.atan2(s.camera_dir.x));
    // The profile's samples plus one at every interior waypoint, so that a
    // pass-through corner (a kink of the polyline) is a sample and the
    // resampling's Hermite curves do not bulge across it: velocity there
    // along the bisector of the legs at the junction speed.
    let mut src: Vec<FlightSample> = flown.samples.clone();
    let w = &flown.waypoints;
    for i in 1..w.len().saturating_sub(1) {
        let t = flown.waypoint_times_s[i];
        if src.iter().any(|s| (s.t_s - t).abs() < 1e-6) {
            continue;
        }
        let d_in = (w[i].position_m - w[i - 1].position_m).normalize();
        let d_out = (w[i + 1].position_m - w[i].position_m).normalize();
        let dir = (d_in + d_out).try_normalize(1e-9).unwrap_or(d_out);
        // The neighbouring profile sample for acceleration and thrust.
        let near = src
            .iter()
            .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
            .copied();
        let Some(near) = near else { continue };
        src.push(FlightSample {
            t_s: t,
            position_m: w[i].position_m,
            velocity_m_s: dir * flown.waypoint_speeds_m_s[i],
            accel_m_s2: near.accel_m_s2,
            camera_dir: w[i].camera_dir,
            thrust_n: near.thrust_n,
        });
    }
    src.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let mut samples: Vec<TrajectorySample> = Vec::with_capacity(src.len());
    let mut yaws: Vec<f64> = Vec::with_capacity(src.len());
    for s in &src {
        if samples.last().is_some_and(|l| s.t_s <= l.t_s + 1e-9) {
            continue;
        }
        if let Some(h) = heading(&s.camera_dir, yaw) {
            // Unwrapped: the nearest equivalent of h to the previous heading.
            yaw += crate::frames::wrap_pi(h - yaw);
        }
        let f = s.accel_m_s2 + Vector3::new(0.0, 0.0, G0);
        let zb = f.try_normalize(1e-9).unwrap_or_else(Vector3::z);
        let xc = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let yb = zb.cross(&xc).try_normalize(1e-9).unwrap_or_else(Vector3::y);
        let xb = yb.cross(&zb);
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[xb, yb, zb]),
        ));
        yaws.push(yaw);
        samples.push(TrajectorySample {
            t_s: s.t_s,
            position_enu_m: s.position_m,
            velocity_enu_m_s: s.velocity_m_s,
            accel_enu_m_s2: s.accel_m_s2,
            attitude_wxyz: [q.w, q.i, q.j, q.k],
            yaw_enu_rad: crate::frames::wrap_pi(yaw),
            yaw_rate_rad_s: 0.0,
            thrust_n: s.thrust_n,
            camera_pitch_rad: s.camera_dir.z.clamp(-1.0, 1.0).asin(),
        });
    }
    let n = samples.len();
    for i in 0..n {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = samples[b].t_s - samples[a].t_s;
        samples[i].yaw_rate_rad_s = if dt > 0.0 {
            (yaws[b] - yaws[a]) / dt
        } else {
            0.0
        };
    }
    let end_s = samples.last().map_or(0.0, |s| s.t_s);
    let mut views = Vec::new();
    let mut poses = Vec::new();
    for (w, &t) in flown.waypoints.iter().zip(&flown.waypoint_times_s) {
        if !w.image {
            continue;
        }
        let look_at = w.position_m + w.camera_dir * 10.0;
        let Some(pose) = Pose::look_at(w.position_m, look_at) else {
            continue;
        };
        views.push(ViewEvent {
            t_s: t.clamp(0.0, end_s),
            view_id: poses.len(),
            position_enu_m: w.position_m,
            look_at_enu_m: look_at,
            kind: CaptureKind::View,
        });
        poses.push(pose);
    }
    (SampledTrajectory { samples, views }, poses)
}
