//! The piecewise-linear first guess: positions linear between the waypoints'
//! nodes, velocities by central differences, the camera aimed at the target
//! (a body-fixed camera: body x, elevation clipped to 0.8 θ_max, level at the
//! ends; on a gimbal the body level and headed at the target, the gimbal
//! pitching; sign-continuous quaternions), hover thrust, zero torque and rate.
//!
//! With line of sight everywhere it flies at `guess_speed_fraction` of the
//! speed limit (the trust region moves the final time only slowly: a guess at
//! half the limit converged to a flight ~40 % slower on the built-in scene),
//! every segment equally long in time; the velocities are slowed further to
//! the vertical speed limits on the steepest segment. In the triggered mode
//! the segment times and the attitudes are [`super::triggered`]'s.

use nalgebra::Vector3;

use super::triggered;
use super::waypoints::Waypoints;
use crate::traj::model::{look_quaternion, Control, Model, State, G0};
use crate::traj::problem::{LosMode, TrajectoryProblem};
use crate::traj::scvx::settings::ScvxSettings;
use crate::traj::scvx::variables::Iterate;

/// The linear guess through `wp` and its final time, s.
pub(super) fn linear(
    p: &TrajectoryProblem,
    model: &Model,
    set: &ScvxSettings,
    wp: &Waypoints,
    view_nodes: &[(usize, usize)],
) -> (Iterate, f64) {
    let n = p.nodes;
    let dtau = 1.0 / (n - 1) as f64;
    let t0 = final_time_s(p, set, wp.total);
    let mut xs = positions(wp, n);
    let seg_dt = segment_times_s(p, model, &xs, t0);
    set_velocities(&mut xs, &seg_dt);
    set_attitudes(&mut xs, p, model, view_nodes);
    let hover = p.vehicle.mass_kg * G0;
    let init = Iterate {
        x: xs,
        u: vec![hover_control(hover); n],
        s: match p.los.mode {
            LosMode::Always => vec![t0; n - 1],
            LosMode::Triggered => seg_dt.iter().map(|dt| dt / dtau).collect(),
        },
    };
    (init, t0)
}

/// Hover thrust, nothing else.
fn hover_control(hover_n: f64) -> Control {
    let mut u = Control::zeros();
    u[0] = hover_n;
    u
}

/// The guess's final time, s: the tour at the guess speed (line of sight
/// everywhere) or the triggered guess's flight time, at least 2 s and within
/// the segment-time bounds.
fn final_time_s(p: &TrajectoryProblem, set: &ScvxSettings, total: f64) -> f64 {
    let (smin, smax) = p.segment_time_bounds_s;
    let n1 = (p.nodes - 1) as f64;
    let t = match p.los.mode {
        LosMode::Always => total / (set.guess_speed_fraction * p.vehicle.max_speed_m_s),
        // `total` is already the guess's flight time
        LosMode::Triggered => total,
    };
    t.max(2.0).clamp(smin * n1, smax * n1)
}

/// States with the positions linear between the waypoints' nodes (all else zero).
fn positions(wp: &Waypoints, n: usize) -> Vec<State> {
    let (wps, wp_nodes) = (&wp.points_m, &wp.nodes);
    let mut xs = vec![State::zeros(); n];
    for w in 0..wps.len() - 1 {
        let (k0, k1) = (wp_nodes[w], wp_nodes[w + 1]);
        for (k, x) in xs.iter_mut().enumerate().take(k1 + 1).skip(k0) {
            let a = (k - k0) as f64 / (k1 - k0) as f64;
            let r = wps[w].coords * (1.0 - a) + wps[w + 1].coords * a;
            x.fixed_rows_mut::<3>(0).copy_from(&r);
        }
    }
    xs
}

/// The guess's segment times, s, for its velocities: uniform (`t0` over the
/// segments, slow enough for the vertical speed limits on the steepest
/// segment) or, triggered, slow inside the zones and fast between them.
fn segment_times_s(p: &TrajectoryProblem, model: &Model, xs: &[State], t0: f64) -> Vec<f64> {
    let n = xs.len();
    let veh = &p.vehicle;
    match p.los.mode {
        LosMode::Triggered => triggered::segment_times_s(model, p, xs),
        LosMode::Always => {
            let dt_vertical = (0..n - 1)
                .map(|k| {
                    let dz = xs[k + 1][2] - xs[k][2];
                    if dz > 0.0 {
                        dz / (0.8 * veh.max_climb_m_s)
                    } else {
                        -dz / (0.8 * veh.max_descent_m_s)
                    }
                })
                .fold(0.0, f64::max);
            let dt0 = t0 / (n - 1) as f64;
            let smax = p.segment_time_bounds_s.1;
            vec![dt0.max(dt_vertical.min(smax)); n - 1]
        }
    }
}

/// Interior velocities by central differences over `seg_dt` (zero at the ends).
fn set_velocities(xs: &mut [State], seg_dt: &[f64]) {
    let n = xs.len();
    for k in 1..n - 1 {
        let v = (xs[k + 1].fixed_rows::<3>(0) - xs[k - 1].fixed_rows::<3>(0))
            / (seg_dt[k - 1] + seg_dt[k]);
        xs[k].fixed_rows_mut::<3>(3).copy_from(&v);
    }
}

/// The camera aimed at the target (yaw only at the ends; triggered:
/// [`triggered::attitude`]), quaternions sign-continuous.
fn set_attitudes(
    xs: &mut [State],
    p: &TrajectoryProblem,
    model: &Model,
    view_nodes: &[(usize, usize)],
) {
    let n = xs.len();
    let yaw_only = |d: Vector3<f64>| look_quaternion(&Vector3::new(d.x, d.y, 0.0));
    for k in 0..n {
        let r = xs[k].fixed_rows::<3>(0).into_owned();
        let d = model.target_m - r;
        let q = if k == 0 || k == n - 1 {
            yaw_only(d)
        } else if p.vehicle.camera.is_gimbal() {
            // the body level, headed where the camera looks; the gimbal pitches
            let aim = view_nodes
                .iter()
                .find(|(kv, _)| *kv == k)
                .map_or(d, |&(_, v)| p.views[v].look_at_m.coords - r);
            yaw_only(aim)
        } else if p.los.mode == LosMode::Triggered {
            triggered::attitude(model, p, view_nodes, k, &r)
        } else {
            let el_max = 0.8 * p.vehicle.max_tilt_rad;
            let el = d.z.atan2(d.xy().norm()).clamp(-el_max, el_max);
            let dd = Vector3::new(d.x, d.y, 0.0).normalize() * el.cos() + Vector3::z() * el.sin();
            look_quaternion(&dd)
        };
        // q and −q are the same attitude: keep the guess sign-continuous
        let q = if k > 0 && q.dot(&xs[k - 1].fixed_rows::<4>(6)) < 0.0 {
            -q
        } else {
            q
        };
        xs[k].fixed_rows_mut::<4>(6).copy_from(&q);
    }
}
