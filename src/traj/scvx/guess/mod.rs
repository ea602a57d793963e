//! The first guess of SCvx, through the tour it is given.
//!
//! Waypoints: the start, the views in tour order, the end, on nodes spread
//! along the tour ([`waypoints`]).
//!
//! The nodes are then filled by [`linear`] (positions piecewise linear, the
//! camera aimed at the target, hover thrust), or, with line of sight
//! everywhere and [`GuessKind::Flat`], by [`flat`] (minimum snap through the
//! waypoints, mapped by differential flatness). On a gimbal the camera's
//! pitch is then set by [`gimbal`]. The CTCS state y is integrated along the
//! guess (its rate does not depend on y).

mod flat;
mod gimbal;
mod linear;
mod triggered;
mod waypoints;

use super::settings::{GuessKind, ScvxSettings};
use super::variables::Iterate;
use crate::traj::discretize::Segment;
use crate::traj::error::TrajectoryError;
use crate::traj::model::{Model, Y};
use crate::traj::problem::{LosMode, TrajectoryProblem};
use crate::traj::tour::Tour;
use waypoints::Waypoints;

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
    let wp = waypoints::waypoints(p, model, tour)?;
    let view_nodes: Vec<(usize, usize)> = tour
        .order
        .iter()
        .enumerate()
        .map(|(i, &v)| (wp.nodes[i + 1], v))
        .collect();
    let dtau = 1.0 / (p.nodes - 1) as f64;
    let (mut init, final_time_s) = if p.los.mode == LosMode::Always && set.guess == GuessKind::Flat
    {
        flat_guess(p, model, tour, set, &wp)?
    } else {
        linear::linear(p, model, set, &wp, &view_nodes)
    };
    gimbal::aim(&mut init, p, model, &view_nodes, dtau);
    // y of the guess: integrate the CTCS rate along it (f does not depend on y)
    let disc = init.discretise(model, dtau, set.substeps);
    for (k, seg) in disc.iter().enumerate() {
        init.x[k + 1][Y] = init.x[k][Y] + (seg.x_end[Y] - init.x[k][Y]);
    }
    let disc = init.discretise(model, dtau, set.substeps);
    Ok(FirstGuess {
        iterate: init,
        disc,
        view_nodes,
        final_time_s,
    })
}

/// [`flat::flat`] through `wp` as an iterate, with its final time, s.
fn flat_guess(
    p: &TrajectoryProblem,
    model: &Model,
    tour: &Tour,
    set: &ScvxSettings,
    wp: &Waypoints,
) -> Result<(Iterate, f64), TrajectoryError> {
    let dtau = 1.0 / (p.nodes - 1) as f64;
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
    Ok((init, t0))
}
