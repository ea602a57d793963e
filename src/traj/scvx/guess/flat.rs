//! A dynamically consistent first guess for SCvx (line of sight everywhere,
//! Problem 1): a minimum-snap polynomial through the tour ([`crate::traj::snap`]),
//! mapped to states and controls by the quadrotor's differential flatness
//! (Mellinger & Kumar 2011).
//!
//! Flat outputs are the position r(t) and the camera heading ψ(t). With the
//! thrust along body +z and the camera along body +x:
//!
//! ```text
//! f = m (r̈ + g e_z),  T = ‖f‖,  z_B = f / T
//! x_C = (cos ψ, sin ψ, 0),  y_B = z_B × x_C / ‖z_B × x_C‖,  x_B = y_B × z_B
//! [ω]× = Rᵀ Ṙ,  τ = J ω̇ + ω × J ω     (Ṙ, ω̇ by central differences)
//! ```
//!
//! ψ(t) points at the target centre, plus an offset that is the look-at's
//! heading at each view, blended between views by a smoothstep. On a gimbal
//! the camera's pitch is then the gimbal's ([`super::gimbal`]); with a
//! body-fixed camera it is the body's, and SCvx pitches the body at the views
//! itself (fixing the accelerations g·tan θ a pitched view needs made the
//! polynomial swing at 30 m/s between views).
//!
//! Leg times: rest-to-rest times of each leg at `speed_fraction` of the speed
//! limit (vertical legs within 0.8 of the climb / descent limits) with a_c,
//! the horizontal acceleration of a 0.8 θ_max tilt, halved (legs of unequal
//! shape make the polynomial overshoot; rest-to-rest times keep neighbouring
//! legs consistent), then one uniform time scaling so that the polynomial's
//! peak speed is `speed_fraction` of the limit, or less where the vertical
//! rates (0.95 of their limits) or the acceleration of 0.8 θ_max need it;
//! each leg's nodes are spread uniformly in time within the segment-time
//! bounds.

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3, Vector4};

use crate::frames::wrap_pi;
use crate::traj::error::TrajectoryError;
use crate::traj::model::{Control, Model, State, G0};
use crate::traj::problem::TrajectoryProblem;
use crate::traj::snap::{LegPeaks, Snap};

/// States, controls and segment times of a guess.
#[derive(Debug, Clone)]
pub(super) struct Guess {
    /// State at each node (y = 0; the caller integrates it).
    pub x: Vec<State>,
    /// Control at each node.
    pub u: Vec<Control>,
    /// Duration of each segment, s.
    pub segment_dt_s: Vec<f64>,
}

/// Peak speed / rate / tilt allowed in the guess, as a fraction of the limit.
const PEAK_FRACTION: f64 = 0.95;

/// Heading (ENU, rad) of the horizontal direction a → b.
fn heading(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let d = b - a;
    d.y.atan2(d.x)
}

/// Body → ENU rotation from the thrust direction and the camera heading.
fn attitude(accel_m_s2: &Vector3<f64>, yaw_rad: f64) -> Matrix3<f64> {
    let f = accel_m_s2 + Vector3::new(0.0, 0.0, G0);
    let zb = f.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    let xc = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
    let yb = zb.cross(&xc).try_normalize(1e-9).unwrap_or_else(Vector3::y);
    let xb = yb.cross(&zb);
    Matrix3::from_columns(&[xb, yb, zb])
}

fn quat_wxyz(r: &Matrix3<f64>) -> Vector4<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Vector4::new(q.w, q.i, q.j, q.k)
}

/// Body rate from R(t ± h): vee(Rᵀ Ṙ).
fn body_rate(r0: &Matrix3<f64>, rm: &Matrix3<f64>, rp: &Matrix3<f64>, h: f64) -> Vector3<f64> {
    let w = r0.transpose() * (rp - rm) / (2.0 * h);
    Vector3::new(
        0.5 * (w[(2, 1)] - w[(1, 2)]),
        0.5 * (w[(0, 2)] - w[(2, 0)]),
        0.5 * (w[(1, 0)] - w[(0, 1)]),
    )
}

/// Leg i spans `seg_counts[i]` segments; its duration is kept within their
/// segment-time bounds (1 % inside).
struct Legs {
    seg_counts: Vec<f64>,
    smin: f64,
    smax: f64,
}

impl Legs {
    fn bounds(&self, i: usize, t: f64) -> f64 {
        t.clamp(
            self.seg_counts[i] * self.smin * 1.01,
            self.seg_counts[i] * self.smax * 0.99,
        )
    }
}

/// The flatness guess through `waypoints_m` (start, views in tour order,
/// end) with waypoint i on node `wp_nodes[i]`; `views[i]` is the view index
/// of interior waypoint i (None for the ends).
pub(super) fn flat(
    model: &Model,
    p: &TrajectoryProblem,
    waypoints_m: &[Point3<f64>],
    wp_nodes: &[usize],
    views: &[Option<usize>],
    speed_fraction: f64,
) -> Result<Guess, TrajectoryError> {
    let (smin, smax) = p.segment_time_bounds_s;
    let wps: Vec<Vector3<f64>> = waypoints_m.iter().map(|w| w.coords).collect();
    let legs = Legs {
        seg_counts: wp_nodes.windows(2).map(|w| (w[1] - w[0]) as f64).collect(),
        smin,
        smax,
    };
    let (snap, durations) = timed_snap(p, &wps, &legs, speed_fraction)?;
    if std::env::var_os("SCANPLAN_SCVX_TRACE").is_some() {
        for (i, pk) in snap.leg_peaks().iter().enumerate() {
            eprintln!(
                "guess leg {i}: {:.2} m in {:.2} s over {} segments, peaks {pk:?}",
                (wps[i + 1] - wps[i]).norm(),
                durations[i],
                legs.seg_counts[i]
            );
        }
    }
    let node_t = node_times_s(&snap, &durations, &legs.seg_counts, p.nodes)?;
    let flight = Flight {
        knots: heading_knots(p, model, &wps, views, &snap),
        target_m: model.target_m,
        snap,
    };
    let (mut xs, us) = flight.nodes(p, &node_t);
    // the ends are level (the boundary conditions fix q_x = q_y = 0 at the end)
    let n = p.nodes;
    for k in [0, n - 1] {
        let yaw = flight.yaw_at(node_t[k]);
        let mut q = Vector4::new((yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin());
        let nb = if k == 0 { 1 } else { n - 2 };
        if q.dot(&xs[nb].fixed_rows::<4>(6)) < 0.0 {
            q = -q;
        }
        xs[k].fixed_rows_mut::<4>(6).copy_from(&q);
    }
    let segment_dt_s = node_t.windows(2).map(|w| w[1] - w[0]).collect();
    Ok(Guess {
        x: xs,
        u: us,
        segment_dt_s,
    })
}

/// The minimum-snap polynomial through `wps` with its leg durations:
/// rest-to-rest leg times at the guess speed (vertical legs slower), then one
/// uniform time scaling.
fn timed_snap(
    p: &TrajectoryProblem,
    wps: &[Vector3<f64>],
    legs: &Legs,
    speed_fraction: f64,
) -> Result<(Snap, Vec<f64>), TrajectoryError> {
    let veh = &p.vehicle;
    let m = wps.len() - 1;
    let tilt_guess = 0.8 * veh.max_tilt_rad;
    let a_c = 0.5 * G0 * tilt_guess.tan();
    let v_c = speed_fraction * veh.max_speed_m_s;
    // rest-to-rest leg times at the guess speed (vertical legs slower)
    let mut durations: Vec<f64> = (0..m)
        .map(|i| {
            let d = wps[i + 1] - wps[i];
            let l = d.norm();
            let vz_lim = if d.z > 0.0 {
                0.8 * veh.max_climb_m_s
            } else {
                0.8 * veh.max_descent_m_s
            };
            let v = if d.z.abs() > 1e-9 {
                v_c.min(vz_lim * l / d.z.abs())
            } else {
                v_c
            };
            let t = if l >= v * v / a_c {
                l / v + v / a_c
            } else {
                2.0 * (l / a_c).sqrt()
            };
            legs.bounds(i, t.max(0.4))
        })
        .collect();
    let accel: Vec<Option<Vector3<f64>>> = vec![None; m + 1];
    let mut snap = Snap::through(wps, &durations, &accel)?;
    // one uniform time scaling: the polynomial's shape is kept, its speeds
    // scale by 1/α and its accelerations by 1/α², so the peak speed becomes
    // `speed_fraction` of the limit unless a vertical rate or the
    // acceleration of 0.8 θ_max needs it slower
    let peaks = snap.leg_peaks();
    let max_of = |f: &dyn Fn(&LegPeaks) -> f64| peaks.iter().map(f).fold(0.0, f64::max);
    let alpha = [
        max_of(&|pk| pk.speed_m_s) / v_c,
        max_of(&|pk| pk.climb_m_s) / (PEAK_FRACTION * veh.max_climb_m_s),
        max_of(&|pk| pk.descent_m_s) / (PEAK_FRACTION * veh.max_descent_m_s),
        (max_of(&|pk| pk.accel_xy_m_s2) / (G0 * tilt_guess.tan())).sqrt(),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    if alpha.is_finite() && alpha > 0.0 && (alpha - 1.0).abs() > 1e-3 {
        for (i, d) in durations.iter_mut().enumerate() {
            *d = legs.bounds(i, *d * alpha);
        }
        snap = Snap::through(wps, &durations, &accel)?;
    }
    Ok((snap, durations))
}

/// Node times, s: each leg's nodes uniform in time.
fn node_times_s(
    snap: &Snap,
    durations: &[f64],
    seg_counts: &[f64],
    n: usize,
) -> Result<Vec<f64>, TrajectoryError> {
    let mut node_t = Vec::with_capacity(n);
    let starts = snap.leg_starts_s();
    for i in 0..durations.len() {
        let k = seg_counts[i] as usize;
        for j in 0..k {
            node_t.push(starts[i] + durations[i] * j as f64 / k as f64);
        }
    }
    node_t.push(snap.duration_s());
    if node_t.len() != n {
        return Err(TrajectoryError::Guess(format!(
            "{} node times for {n} nodes",
            node_t.len()
        )));
    }
    Ok(node_t)
}

/// The heading offset (look-at against target heading) at each waypoint, at
/// the waypoint's time.
fn heading_knots(
    p: &TrajectoryProblem,
    model: &Model,
    wps: &[Vector3<f64>],
    views: &[Option<usize>],
    snap: &Snap,
) -> Vec<(f64, f64)> {
    let m = wps.len() - 1;
    let starts = snap.leg_starts_s();
    (0..=m)
        .map(|i| {
            let t = if i < m { starts[i] } else { snap.duration_s() };
            let off = match views[i] {
                Some(v) => wrap_pi(
                    heading(&wps[i], &p.views[v].look_at_m.coords)
                        - heading(&wps[i], &model.target_m),
                ),
                None => 0.0,
            };
            (t, off)
        })
        .collect()
}

/// Half-width of the central differences of the body rate and its
/// derivative, s.
const RATE_STEP_S: f64 = 0.02;

/// The polynomial with its heading: the flat outputs (r, ψ) mapped to states.
struct Flight {
    snap: Snap,
    /// (time s, heading offset rad) at each waypoint.
    knots: Vec<(f64, f64)>,
    target_m: Vector3<f64>,
}

impl Flight {
    /// ψ(t): towards the target plus the offsets blended by a smoothstep.
    fn yaw_at(&self, t: f64) -> f64 {
        let knots = &self.knots;
        let r = self.snap.at(t).position_m;
        let base = heading(&r, &self.target_m);
        let i = knots
            .windows(2)
            .position(|w| t <= w[1].0)
            .unwrap_or(knots.len() - 2);
        let (t0, o0) = knots[i];
        let (t1, o1) = knots[i + 1];
        let s = ((t - t0) / (t1 - t0).max(1e-9)).clamp(0.0, 1.0);
        let s = s * s * (3.0 - 2.0 * s);
        base + o0 + wrap_pi(o1 - o0) * s
    }

    fn rot_at(&self, t: f64) -> Matrix3<f64> {
        attitude(&self.snap.at(t).accel_m_s2, self.yaw_at(t))
    }

    fn rate_at(&self, t: f64) -> Vector3<f64> {
        let (tm, tp) = self.around(t);
        let hh = 0.5 * (tp - tm);
        body_rate(
            &self.rot_at(t),
            &self.rot_at(tm),
            &self.rot_at(tp),
            hh.max(1e-9),
        )
    }

    /// t ∓ [`RATE_STEP_S`] within the flight.
    fn around(&self, t: f64) -> (f64, f64) {
        let h = RATE_STEP_S;
        ((t - h).max(0.0), (t + h).min(self.snap.duration_s()))
    }

    /// States and controls at the node times (quaternions sign-continuous,
    /// rest at the ends, thrust and torques within their limits).
    fn nodes(&self, p: &TrajectoryProblem, node_t: &[f64]) -> (Vec<State>, Vec<Control>) {
        let veh = &p.vehicle;
        let n = node_t.len();
        let jd = Vector3::from(veh.inertia_diag_kg_m2);
        let mut xs = Vec::with_capacity(n);
        let mut us = Vec::with_capacity(n);
        let mut prev_q: Option<Vector4<f64>> = None;
        for (k, &t) in node_t.iter().enumerate() {
            let fo = self.snap.at(t);
            let mut q = quat_wxyz(&self.rot_at(t));
            if prev_q.is_some_and(|pq| pq.dot(&q) < 0.0) {
                q = -q;
            }
            prev_q = Some(q);
            let at_end = k == 0 || k == n - 1;
            let w = if at_end {
                Vector3::zeros()
            } else {
                self.rate_at(t)
            };
            let (tm, tp) = self.around(t);
            let wdot = if at_end {
                Vector3::zeros()
            } else {
                (self.rate_at(tp) - self.rate_at(tm)) / (tp - tm).max(1e-9)
            };
            let tau = jd.component_mul(&wdot) + w.cross(&jd.component_mul(&w));
            let thrust = (veh.mass_kg * (fo.accel_m_s2 + Vector3::new(0.0, 0.0, G0)).norm())
                .clamp(veh.thrust_min_n, veh.thrust_max_n);
            let mut x = State::zeros();
            x.fixed_rows_mut::<3>(0).copy_from(&fo.position_m);
            if !at_end {
                x.fixed_rows_mut::<3>(3).copy_from(&fo.velocity_m_s);
            }
            x.fixed_rows_mut::<4>(6).copy_from(&q);
            x.fixed_rows_mut::<3>(10).copy_from(&w);
            xs.push(x);
            let lim = veh.max_torque_nm;
            let mut u = Control::zeros();
            u[0] = thrust;
            for i in 0..3 {
                u[1 + i] = tau[i].clamp(-lim, lim);
            }
            us.push(u);
        }
        (xs, us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attitude_tilts_towards_the_acceleration() {
        // forward acceleration along +x at yaw 0: nose down (camera pitched down)
        let r = attitude(&Vector3::new(G0 * 0.3f64.tan(), 0.0, 0.0), 0.0);
        let cam = r.column(0);
        assert!((cam.z + 0.3f64.sin()).abs() < 1e-9, "{cam}");
        // hover at yaw 90°: body x north, level
        let r = attitude(&Vector3::zeros(), std::f64::consts::FRAC_PI_2);
        assert!((r.column(0) - Vector3::y()).norm() < 1e-9);
    }
}
