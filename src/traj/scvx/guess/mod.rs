//! The first guess of SCvx, through the tour it is given.
//!
//! Waypoints: the start, the views in tour order, the end. Waypoint i sits on
//! node round(c_i / c_M · (N − 1)), with c_i the cumulative leg length from the
//! start (line of sight everywhere) or the guess's flight time
//! ([`triggered::leg_time_s`]: slow legs inside the trigger zones get more
//! nodes), and consecutive waypoints at least [`MIN_WAYPOINT_GAP`] segments
//! apart when the nodes allow. A tour whose legs cannot be flown within the
//! segment-time bounds is refused ([`check_leg_times`]).
//!
//! The nodes are then filled by [`linear`] (positions piecewise linear, the
//! camera aimed at the target, hover thrust), or, with line of sight
//! everywhere and [`GuessKind::Flat`], by [`flat`] (minimum snap through the
//! waypoints, mapped by differential flatness). The CTCS state y is integrated
//! along the guess (its rate does not depend on y).

mod flat;
mod linear;
mod triggered;

use nalgebra::Point3;

use super::settings::{GuessKind, ScvxSettings};
use super::variables::Iterate;
use crate::traj::discretize::Segment;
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

/// The first guess and what it fixes of the subproblem.
pub(super) struct FirstGuess {
    /// The guess, y integrated along it.
    pub iterate: Iterate,
    /// Its discretisation.
    pub disc: Vec<Segment>,
    /// (node, view index) of every view, in flight order.
    pub view_nodes: Vec<(usize, usize)>,
    /// The guess's final time, s: the scale D_s of the dilations.
    pub final_time_s: f64,
}

/// The first guess through `tour` (the kind and speed in `set`).
pub(super) fn first_guess(
    p: &TrajectoryProblem,
    model: &Model,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<FirstGuess, TrajectoryError> {
    let wp = waypoints(p, model, tour);
    check_leg_times(p, &wp.points_m, &wp.nodes)?;
    let view_nodes: Vec<(usize, usize)> = tour
        .order
        .iter()
        .enumerate()
        .map(|(i, &v)| (wp.nodes[i + 1], v))
        .collect();
    let dtau = 1.0 / (p.nodes - 1) as f64;
    let (mut init, final_time_s) = if p.los.mode == LosMode::Always && set.guess == GuessKind::Flat
    {
        let wp_views: Vec<Option<usize>> = std::iter::once(None)
            .chain(tour.order.iter().map(|&i| Some(i)))
            .chain([None])
            .collect();
        let g = flat::flat(
            model,
            p,
            &wp.points_m,
            &wp.nodes,
            &wp_views,
            set.guess_speed_fraction,
        )?;
        let t0: f64 = g.segment_dt_s.iter().sum();
        let init = Iterate {
            x: g.x,
            u: g.u,
            s: g.segment_dt_s.iter().map(|dt| dt / dtau).collect(),
        };
        (init, t0)
    } else {
        linear::linear(p, model, set, &wp, &view_nodes)
    };
    // y of the guess: integrate the CTCS rate along it (f does not depend on y)
    let disc = init.discretise(model, dtau, set.substeps);
    for (k, seg) in disc.iter().enumerate() {
        init.x[k + 1][13] = init.x[k][13] + (seg.x_end[13] - init.x[k][13]);
    }
    let disc = init.discretise(model, dtau, set.substeps);
    Ok(FirstGuess {
        iterate: init,
        disc,
        view_nodes,
        final_time_s,
    })
}

/// The waypoints through `tour` on nodes spread along it.
fn waypoints(p: &TrajectoryProblem, model: &Model, tour: &Tour) -> Waypoints {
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
    Waypoints {
        points_m: wps,
        nodes: spread_nodes(&cum, total, p.nodes),
        total,
    }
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
