//! What is refused before SCvx runs: a malformed problem, limits no trajectory
//! can meet, and a tour that does not visit every view once.
//!
//! The checks run in a fixed order and the first that fails is reported:
//! the vehicle's and the problem's limits ([`check_limits`]), hover within the
//! thrust range, the points (altitudes, finite coordinates), then what no
//! trajectory can reach (above `max_altitude_m`, inside a keep-out, a look-at
//! at its view).

use nalgebra::{Point3, Vector3};

use crate::traj::error::TrajectoryError;
use crate::traj::model::G0;
use crate::traj::problem::{LosMode, TrajectoryProblem, VehicleParams};
use crate::traj::tour::Tour;

pub(super) fn invalid(field: &str, problem: String) -> TrajectoryError {
    TrajectoryError::Invalid {
        field: field.into(),
        problem,
    }
}

/// Refuses a value that is not finite and positive.
fn positive(name: &str, x: f64) -> Result<(), TrajectoryError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, format!("is {x}, expected > 0")))
    }
}

/// Checks the problem for malformed values and for limits no trajectory can meet.
pub fn check_problem(p: &TrajectoryProblem) -> Result<(), TrajectoryError> {
    check_limits(p)?;
    check_hover(&p.vehicle)?;
    check_points(p)?;
    check_reachable(p)
}

/// The vehicle's limits, the line-of-sight angles, the segment-time bounds
/// and the node count.
fn check_limits(p: &TrajectoryProblem) -> Result<(), TrajectoryError> {
    let v = &p.vehicle;
    positive("vehicle.mass_kg", v.mass_kg)?;
    for (i, j) in v.inertia_diag_kg_m2.iter().enumerate() {
        positive(&format!("vehicle.inertia_diag_kg_m2[{i}]"), *j)?;
    }
    for (name, x) in [
        ("vehicle.thrust_max_n", v.thrust_max_n),
        ("vehicle.max_tilt_rad", v.max_tilt_rad),
        ("vehicle.max_speed_m_s", v.max_speed_m_s),
        ("vehicle.max_rate_rad_s", v.max_rate_rad_s),
        ("vehicle.max_torque_nm", v.max_torque_nm),
        ("vehicle.max_thrust_rate_n_s", v.max_thrust_rate_n_s),
    ] {
        positive(name, x)?;
    }
    for (name, x) in [
        ("vehicle.max_climb_m_s", v.max_climb_m_s),
        ("vehicle.max_descent_m_s", v.max_descent_m_s),
    ] {
        if x.is_nan() || x <= 0.0 {
            return Err(invalid(
                name,
                format!("is {x}, expected > 0 (infinite: no limit)"),
            ));
        }
    }
    positive("los.psi_max_rad", p.los.psi_max_rad)?;
    positive("los.view_psi_rad", p.los.view_psi_rad)?;
    positive("view_tolerance_m", p.view_tolerance_m)?;
    if !(v.thrust_min_n >= 0.0 && v.thrust_min_n < v.thrust_max_n) {
        return Err(invalid(
            "vehicle.thrust_min_n",
            format!(
                "is {}, expected 0 ≤ thrust_min_n < thrust_max_n = {}",
                v.thrust_min_n, v.thrust_max_n
            ),
        ));
    }
    if v.max_tilt_rad >= std::f64::consts::FRAC_PI_2 {
        return Err(invalid(
            "vehicle.max_tilt_rad",
            format!("is {}, expected < π/2", v.max_tilt_rad),
        ));
    }
    let (smin, smax) = p.segment_time_bounds_s;
    if !(smin > 0.0 && smax > smin && smax.is_finite()) {
        return Err(invalid(
            "segment_time_bounds_s",
            format!("is ({smin}, {smax}), expected 0 < min < max"),
        ));
    }
    if p.nodes < p.views.len() + 2 || p.nodes < 3 {
        return Err(invalid(
            "nodes",
            format!(
                "is {}, expected at least views + 2 = {}",
                p.nodes,
                p.views.len() + 2
            ),
        ));
    }
    Ok(())
}

/// Hover (m·g) within the thrust range.
fn check_hover(v: &VehicleParams) -> Result<(), TrajectoryError> {
    let hover = v.mass_kg * G0;
    if v.thrust_max_n <= hover || v.thrust_min_n >= hover {
        return Err(TrajectoryError::Infeasible {
            constraint: "thrust (hover needs m·g within [thrust_min_n, thrust_max_n])".into(),
            t_s: 0.0,
            value: hover,
            limit: if v.thrust_max_n <= hover {
                v.thrust_max_n
            } else {
                v.thrust_min_n
            },
        });
    }
    Ok(())
}

/// The start, the end and the views above the lowest altitude, every point
/// finite, and the triggered mode's zone and speed.
fn check_points(p: &TrajectoryProblem) -> Result<(), TrajectoryError> {
    for (name, q) in [("start_m", p.start_m), ("end_m", p.end_m)] {
        if q.z < p.min_altitude_m - 1e-9 {
            return Err(TrajectoryError::Infeasible {
                constraint: format!("altitude of {name}"),
                t_s: 0.0,
                value: q.z,
                limit: p.min_altitude_m,
            });
        }
    }
    let finite = |q: &Point3<f64>| q.coords.iter().all(|x| x.is_finite());
    let all_points = [p.start_m, p.end_m, p.target_centre_m]
        .into_iter()
        .chain(p.views.iter().flat_map(|v| [v.position_m, v.look_at_m]));
    for q in all_points {
        if !finite(&q) {
            return Err(invalid("points", format!("{q:?} is not finite")));
        }
    }
    if !p.min_altitude_m.is_finite() {
        return Err(invalid(
            "min_altitude_m",
            format!("is {}, expected a finite number", p.min_altitude_m),
        ));
    }
    for (i, v) in p.views.iter().enumerate() {
        if v.position_m.z < p.min_altitude_m - p.view_tolerance_m {
            return Err(TrajectoryError::Infeasible {
                constraint: format!("altitude of view {i}"),
                t_s: 0.0,
                value: v.position_m.z,
                limit: p.min_altitude_m,
            });
        }
    }
    if p.los.mode == LosMode::Triggered {
        positive("los.trigger_radius_m", p.los.trigger_radius_m)?;
        positive("los.slow_speed_m_s", p.los.slow_speed_m_s)?;
    }
    Ok(())
}

/// The highest altitude above the lowest, no point above it or inside a
/// keep-out, and every look-at away from its view.
fn check_reachable(p: &TrajectoryProblem) -> Result<(), TrajectoryError> {
    if p.max_altitude_m.is_nan() || p.max_altitude_m <= p.min_altitude_m {
        return Err(invalid(
            "max_altitude_m",
            format!(
                "is {}, expected above min_altitude_m = {}",
                p.max_altitude_m, p.min_altitude_m
            ),
        ));
    }
    let pts = [
        ("start".to_string(), p.start_m),
        ("end".to_string(), p.end_m),
    ]
    .into_iter()
    .chain(
        p.views
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("view {i}"), v.position_m)),
    );
    for (what, q) in pts {
        if q.z > p.max_altitude_m + p.view_tolerance_m {
            return Err(TrajectoryError::Unreachable {
                requirement: format!("{what} at {:.2?} m ENU", q.coords.as_slice()),
                detail: format!(
                    "its altitude {:.2} m is above max_altitude_m = {:.2} m",
                    q.z, p.max_altitude_m
                ),
            });
        }
        for (i, e) in p.keep_outs.iter().enumerate() {
            if e.contains(&q) {
                return Err(TrajectoryError::Infeasible {
                    constraint: format!("{} contains {what}", p.keep_out_name(i)),
                    t_s: 0.0,
                    value: (q.coords - Vector3::from(e.centre_m)).norm(),
                    limit: e.semi_axes_m.iter().copied().fold(0.0, f64::max),
                });
            }
        }
    }
    // every look-at point must be reachable by the camera at all: a view
    // whose look-at lies inside a keep-out is fine (it is the target's own
    // zone), but the view's look-at must not coincide with the view
    for (i, v) in p.views.iter().enumerate() {
        if (v.look_at_m - v.position_m).norm() < 1e-6 {
            return Err(TrajectoryError::Unreachable {
                requirement: format!("view {i} look-at"),
                detail: "the look-at point is the view position: no camera direction".into(),
            });
        }
    }
    Ok(())
}

/// Checks that `tour` visits every view of `p` exactly once.
pub fn check_tour(p: &TrajectoryProblem, tour: &Tour) -> Result<(), TrajectoryError> {
    let mut seen = vec![false; p.views.len()];
    for &v in &tour.order {
        match seen.get_mut(v) {
            Some(s) if !*s => *s = true,
            _ => {
                return Err(invalid(
                    "tour",
                    format!(
                        "visits view {v} twice or out of range ({} views)",
                        p.views.len()
                    ),
                ))
            }
        }
    }
    if tour.order.len() != p.views.len() {
        return Err(invalid(
            "tour",
            format!("visits {} of the {} views", tour.order.len(), p.views.len()),
        ));
    }
    Ok(())
}
