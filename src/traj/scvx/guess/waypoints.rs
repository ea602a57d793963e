//! The waypoints of the first guess and their nodes.
//!
//! Waypoints: the start, the views in tour order, the end. Waypoint i sits on
//! node round(c_i / c_M · (N − 1)), with c_i the cumulative leg length from the
//! start (line of sight everywhere) or the guess's flight time
//! ([`super::triggered::leg_time_s`]: slow legs inside the trigger zones get
//! more nodes), and consecutive waypoints at least [`MIN_WAYPOINT_GAP`]
//! segments apart when the nodes allow. A tour whose legs cannot be flown
//! within the segment-time bounds is refused ([`check_leg_times`]).

use nalgebra::Point3;

use super::triggered;
use crate::traj::error::TrajectoryError;
use crate::traj::model::Model;
use crate::traj::problem::{LosMode, TrajectoryProblem};
use crate::traj::tour::Tour;

/// Fewest segments between consecutive waypoints of the initial guess.
const MIN_WAYPOINT_GAP: usize = 6;

/// The waypoints of the guess and their nodes.
pub(super) struct Waypoints {
    /// Start, the views in tour order, end, ENU m.
    pub points_m: Vec<Point3<f64>>,
    /// The node of each waypoint.
    pub nodes: Vec<usize>,
    /// The tour's length, m (line of sight everywhere), or the guess's
    /// flight time along it, s (triggered mode).
    pub total: f64,
}

/// The waypoints through `tour` on nodes spread along it; refuses legs that
/// cannot be flown within the segment-time bounds.
pub(super) fn waypoints(
    p: &TrajectoryProblem,
    model: &Model,
    tour: &Tour,
) -> Result<Waypoints, TrajectoryError> {
    let mut wps = vec![p.start_m];
    wps.extend(tour.order.iter().map(|&i| p.views[i].position_m));
    wps.push(p.end_m);
    let mut cum = vec![0.0];
    for w in wps.windows(2) {
        let l = match p.los.mode {
            LosMode::Always => (w[1] - w[0]).norm().max(1e-3),
            // nodes spread by the guess's flight time: slow legs (inside the
            // zones) get more nodes
            LosMode::Triggered => triggered::leg_time_s(model, p, &w[0], &w[1]).max(1e-3),
        };
        cum.push(cum.last().copied().unwrap_or(0.0) + l);
    }
    let total = cum.last().copied().unwrap_or(1.0);
    let nodes = spread_nodes(&cum, total, p.nodes);
    check_leg_times(p, &wps, &nodes)?;
    Ok(Waypoints {
        points_m: wps,
        nodes,
        total,
    })
}

/// The node of each waypoint at cumulative distance (or time) `cum` of
/// `total`, over `n` nodes.
fn spread_nodes(cum: &[f64], total: f64, n: usize) -> Vec<usize> {
    let mut wp_nodes: Vec<usize> = cum
        .iter()
        .map(|c| ((c / total) * (n - 1) as f64).round() as usize)
        .collect();
    wp_nodes[0] = 0;
    let m = wp_nodes.len();
    wp_nodes[m - 1] = n - 1;
    // at least `gap` segments between consecutive waypoints (when the nodes
    // allow it): two close views with different camera attitudes need
    // segments to turn between them (the lion's views 19 and 11, 0.5 m apart,
    // had 2 segments and left a 20° look-angle slack)
    let gap = ((n - 1) / (m - 1)).clamp(1, MIN_WAYPOINT_GAP);
    for i in 1..m {
        let lo = wp_nodes[i - 1] + gap;
        let hi = n - 1 - (m - 1 - i) * gap;
        wp_nodes[i] = wp_nodes[i].clamp(lo, hi.max(lo));
    }
    wp_nodes
}

/// Refuses a tour that cannot be flown in the time the segment bounds allow:
/// every leg between consecutive waypoints (start, views, end) with k_w
/// segments needs at least its length / max speed, and at most k_w ·
/// segment_time_max_s is available.
fn check_leg_times(
    p: &TrajectoryProblem,
    wps: &[Point3<f64>],
    wp_nodes: &[usize],
) -> Result<(), TrajectoryError> {
    let smax = p.segment_time_bounds_s.1;
    let vmax = p.vehicle.max_speed_m_s;
    for w in 0..wps.len() - 1 {
        let len = (wps[w + 1] - wps[w]).norm();
        let k = (wp_nodes[w + 1] - wp_nodes[w]) as f64;
        let need = len / vmax;
        let have = k * smax;
        if need > have * (1.0 + 1e-9) {
            let leg = |i: usize| match i {
                0 => "start".to_string(),
                i if i == wps.len() - 1 => "end".to_string(),
                i => format!("view at {:.1?}", wps[i].coords.as_slice()),
            };
            return Err(TrajectoryError::Unreachable {
                requirement: "trajectory.segment_time_max_s".into(),
                detail: format!(
                    "the leg {} → {} is {len:.2} m: at max_speed_m_s = {vmax} it needs ≥ {need:.2} s, \
                     but its {k} segments × segment_time_max_s = {smax} s give {have:.2} s \
                     (raise segment_time_max_s, nodes or max_speed_m_s)",
                    leg(w),
                    leg(w + 1)
                ),
            });
        }
    }
    Ok(())
}
