//! The first guess in the triggered line-of-sight mode (Problem 2): it flies
//! at [`GUESS_SLOW`] × the slow-zone speed inside the trigger zones and
//! [`GUESS_FAST`] × the speed limit between them (per-segment times; the
//! nodes are spread along the tour by that flight time, so the slow parts get
//! more nodes), and pitches the camera only as far as its constraints need
//! ([`attitude`]): a tilt at hover thrust accelerates the vehicle, and a
//! pitched camera at the slow speed started SCvx deep in slow-zone violation
//! between the nodes.

use nalgebra::{Point3, Vector3, Vector4};

use crate::traj::model::{look_quaternion, Model, State};
use crate::traj::problem::TrajectoryProblem;

/// Triggered mode: the guess's speed inside a trigger zone, as a fraction of
/// the slow-zone limit.
const GUESS_SLOW: f64 = 0.8;
/// Triggered mode: the guess's speed between the zones, as a fraction of the
/// speed limit. 0.4 (2 m/s for 5 m/s) converges on the 4-view test ring
/// (12 iterations), the built-in scene (23) and the lion (13); 0.5 left the
/// ring's virtual control at 4e-2 and 0.3 the built-in's at 2e-3 after 40
/// iterations.
const GUESS_FAST: f64 = 0.4;

/// Triggered mode: the guess's speed at a point (slow inside a trigger zone).
fn guess_speed_m_s(model: &Model, p: &TrajectoryProblem, r: &Vector3<f64>) -> f64 {
    let fast = GUESS_FAST * p.vehicle.max_speed_m_s;
    let slow = (GUESS_SLOW * p.los.slow_speed_m_s).min(fast);
    if model.trigger(r).0 > 0.0 {
        slow
    } else {
        fast
    }
}

/// Triggered mode: the time the guess takes along the straight leg a → b,
/// slow inside the trigger zones and fast between them (the leg sampled every
/// ≤ 5 cm).
pub(super) fn leg_time_s(
    model: &Model,
    p: &TrajectoryProblem,
    a: &Point3<f64>,
    b: &Point3<f64>,
) -> f64 {
    let len = (b - a).norm();
    let steps = ((len / 0.05).ceil() as usize).clamp(1, 10_000);
    let dl = len / steps as f64;
    (0..steps)
        .map(|i| {
            let t = (i as f64 + 0.5) / steps as f64;
            let r = a.coords * (1.0 - t) + b.coords * t;
            dl / guess_speed_m_s(model, p, &r)
        })
        .sum()
}

/// Triggered mode: the guess's segment times (positions in `xs`): each
/// segment's length at the speed of its slower end or midpoint, within the
/// segment-time bounds.
pub(super) fn segment_times_s(model: &Model, p: &TrajectoryProblem, xs: &[State]) -> Vec<f64> {
    let (smin, smax) = p.segment_time_bounds_s;
    xs.windows(2)
        .map(|w| {
            let a = w[0].fixed_rows::<3>(0).into_owned();
            let b = w[1].fixed_rows::<3>(0).into_owned();
            let speed = [a, (a + b) / 2.0, b]
                .iter()
                .map(|r| guess_speed_m_s(model, p, r))
                .fold(f64::INFINITY, f64::min);
            // a zero-length segment (two waypoints at one point) still takes
            // a little time, so that the controls can turn the camera
            ((b - a).norm() / speed).max(0.2).clamp(smin, smax)
        })
        .collect()
}

/// Triggered mode: the guess's attitude at node `k` (position `r`). A tilt
/// accelerates the vehicle (with hover thrust, g·tan θ horizontally), and the
/// guess flies at constant speed inside the zones, so the camera is pitched no
/// more than its constraint needs: at a view's node, to within half the view
/// tolerance of the view's look-at; inside a zone, to within 0.8 ψ_max of the
/// target; level outside the zones. The yaw points at the look-at (view node)
/// or the target.
pub(super) fn attitude(
    model: &Model,
    p: &TrajectoryProblem,
    view_nodes: &[(usize, usize)],
    k: usize,
    r: &Vector3<f64>,
) -> Vector4<f64> {
    let (d, slack) = match view_nodes.iter().find(|(kv, _)| *kv == k) {
        Some(&(_, v)) => (p.views[v].look_at_m.coords - r, 0.5 * p.los.view_psi_rad),
        None if model.trigger(r).0 > 0.0 => (model.target_m - r, 0.8 * p.los.psi_max_rad),
        None => (model.target_m - r, std::f64::consts::FRAC_PI_2),
    };
    let el = d.z.atan2(d.xy().norm());
    let el_max = 0.8 * p.vehicle.max_tilt_rad;
    let pitch = (el.abs() - slack).clamp(0.0, el_max).copysign(el);
    let h = Vector3::new(d.x, d.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    look_quaternion(&(h * pitch.cos() + Vector3::z() * pitch.sin()))
}
