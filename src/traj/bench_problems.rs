//! Benchmark problems shared by the example, the benches and the tests.
//!
//! [`openscvx_gates`] mirrors OpenSCvx's drone-racing-with-viewpoint example
//! (`examples/drone/dr_vp.py`: N = 33, ten gates, a 6-DoF quadrotor of 1 kg
//! and unit inertia, thrust up to 4.18 g, torque 18.665 N·m, rates 10 rad/s,
//! altitude 15–50 m, start = end = (10, 0, 20), a sensor cone of half-angle
//! π/6 on body x kept on the targets in continuous time (CTCS), minimum
//! time). Differences, on purpose or by model: each gate is a ball of radius
//! 2.5 m (inscribed in OpenSCvx's 5 m square gate) reached at its node; the
//! line of sight is to the centroid (110, −50, 20) of OpenSCvx's ten random
//! targets (they sit in a 20 m square around it) rather than to each of them;
//! one torque bound for all axes; the flight ends at rest and level (OpenSCvx
//! leaves the final velocity and attitude free); g = 9.80665 (their 9.18);
//! tilt ≤ 45° and speed ≤ 15 m/s. The sensor is body-fixed, as OpenSCvx's.
//!
//! [`arc_views`] puts `n` views on an arc around a target inside a keep-out sphere,
//! the small problem of the SCvx benchmark and tests.
//!
//! [`ring_views`] puts `n` views on a helix around a target inside a keep-out
//! sphere, for the time-against-N benchmark and the ≥ 60-view test.

use nalgebra::Point3;

use super::problem::{CameraMount, LosParams, PlannedView, TrajectoryProblem, VehicleParams};
use crate::scene::keepout::Ellipsoid;

/// A sphere as a keep-out ellipsoid.
pub fn sphere(centre_m: [f64; 3], radius_m: f64) -> Ellipsoid {
    Ellipsoid {
        centre_m,
        semi_axes_m: [radius_m; 3],
        axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// OpenSCvx `dr_vp`'s ten gate centres (after its +2.5 m shift in x and z), ENU m.
pub const OPENSCVX_GATES_M: [[f64; 3]; 10] = [
    [61.936, 0.0, 22.5],
    [95.464, -23.750, 28.024],
    [95.464, -29.274, 22.5],
    [95.464, -23.750, 22.5],
    [132.650, -23.750, 22.5],
    [154.900, -73.152, 22.5],
    [95.464, -75.080, 22.5],
    [95.464, -68.556, 22.5],
    [61.936, -81.358, 22.5],
    [24.750, -42.672, 22.5],
];

/// The N = 33 gate course with a continuous line-of-sight constraint.
pub fn openscvx_gates(nodes: usize) -> TrajectoryProblem {
    let target = Point3::new(110.0, -50.0, 20.0);
    let views = OPENSCVX_GATES_M
        .iter()
        .map(|g| PlannedView {
            position_m: Point3::from(*g),
            look_at_m: target,
        })
        .collect();
    TrajectoryProblem {
        start_m: Point3::new(10.0, 0.0, 20.0),
        end_m: Point3::new(10.0, 0.0, 20.0),
        views,
        target_centre_m: target,
        keep_outs: Vec::new(),
        vehicle: VehicleParams {
            mass_kg: 1.0,
            inertia_diag_kg_m2: [1.0, 1.0, 1.0],
            thrust_min_n: 0.0,
            thrust_max_n: 4.179446268 * 9.81,
            // tighter than OpenSCvx's (free tilt, |v_i| ≤ 100): with 80° / 40 m/s
            // the ratio-test SCvx does not converge within 40 iterations here
            max_tilt_rad: 45f64.to_radians(),
            max_speed_m_s: 15.0,
            max_rate_rad_s: 10.0,
            max_torque_nm: 18.665,
            max_thrust_rate_n_s: 400.0,
            // OpenSCvx's sensor is fixed to the body
            camera: CameraMount::Body,
            ..VehicleParams::default()
        },
        los: LosParams {
            psi_max_rad: std::f64::consts::PI / 6.0,
            view_psi_rad: std::f64::consts::PI / 6.0,
            ..LosParams::default()
        },
        min_altitude_m: 15.0,
        max_altitude_m: 50.0,
        view_tolerance_m: 2.5,
        nodes,
        segment_time_bounds_s: (0.05, 10.0),
        keep_view_order: true,
        keep_out_names: Vec::new(),
    }
}

/// `n_views` views on a two-turn helix of radius 10 m around a target at
/// (0, 0, 6) inside a 4 m keep-out sphere, looking at it; start and end 16 m
/// out at 2 m; `nodes` nodes.
pub fn ring_views(n_views: usize, nodes: usize) -> TrajectoryProblem {
    let target = Point3::new(0.0, 0.0, 6.0);
    let views = (0..n_views)
        .map(|i| {
            let f = i as f64 / n_views.max(1) as f64;
            let a = std::f64::consts::TAU * 2.0 * f;
            PlannedView {
                position_m: Point3::new(10.0 * a.cos(), 10.0 * a.sin(), 3.0 + 6.0 * f),
                look_at_m: target,
            }
        })
        .collect();
    TrajectoryProblem {
        start_m: Point3::new(16.0, -2.0, 2.0),
        end_m: Point3::new(16.0, 2.0, 2.0),
        views,
        target_centre_m: target,
        keep_outs: vec![sphere([0.0, 0.0, 6.0], 4.0)],
        min_altitude_m: 1.0,
        nodes,
        segment_time_bounds_s: (0.02, 3.0),
        ..TrajectoryProblem::default()
    }
}

/// `n_views` views on three quarters of a ring of radius 8 m at 5 m around a target
/// at (0, 0, 5) inside a 3 m keep-out sphere, looking at it; start and end 12 m out
/// at 2 m; `nodes` nodes; the default vehicle, line of sight and bounds.
pub fn arc_views(n_views: usize, nodes: usize) -> TrajectoryProblem {
    let target = Point3::new(0.0, 0.0, 5.0);
    let views = (0..n_views)
        .map(|i| {
            let a = std::f64::consts::PI * (0.75 + 1.5 * i as f64 / (n_views - 1).max(1) as f64);
            PlannedView {
                position_m: Point3::new(8.0 * a.cos(), 8.0 * a.sin(), 5.0),
                look_at_m: target,
            }
        })
        .collect();
    TrajectoryProblem {
        start_m: Point3::new(-12.0, 0.0, 2.0),
        end_m: Point3::new(-12.0, 3.0, 2.0),
        views,
        target_centre_m: target,
        keep_outs: vec![sphere([0.0, 0.0, 5.0], 3.0)],
        nodes,
        ..TrajectoryProblem::default()
    }
}
