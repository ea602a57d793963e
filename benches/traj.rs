//! Trajectory-stage benchmark (`cargo bench --bench traj`): one whole SCvx solve
//! (tour, initial guess, iterations, verification) of four views on a ring
//! around a keep-out sphere, N = 20, 40 and 100 nodes.

use nalgebra::Point3;
use scanplan::scene::keepout::Ellipsoid;
use scanplan::traj::{
    solve, LosParams, PlannedView, ScvxSettings, TrajectoryProblem, VehicleParams,
};

fn problem(nodes: usize) -> TrajectoryProblem {
    let target = Point3::new(0.0, 0.0, 5.0);
    let views = (0..4)
        .map(|i| {
            let a = std::f64::consts::PI * (0.75 + 1.5 * i as f64 / 3.0);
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
        keep_outs: vec![Ellipsoid {
            centre_m: [0.0, 0.0, 5.0],
            semi_axes_m: [3.0; 3],
            axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }],
        vehicle: VehicleParams::default(),
        los: LosParams::default(),
        min_altitude_m: 0.5,
        view_tolerance_m: 0.3,
        nodes,
        segment_time_bounds_s: (0.05, 3.0),
        ..TrajectoryProblem::default()
    }
}

#[divan::bench(args = [20, 40, 100])]
fn scvx_solve(bencher: divan::Bencher, nodes: usize) {
    let p = problem(nodes);
    let set = ScvxSettings::default();
    bencher.bench(|| solve(divan::black_box(&p), &set).map(|t| t.iterations()));
}

fn main() {
    let set = ScvxSettings::default();
    for n in [20, 40, 100] {
        match solve(&problem(n), &set) {
            Ok(t) => {
                let disc: f64 = t.history.iter().map(|h| h.discretise_s).sum();
                let conv: f64 = t.history.iter().map(|h| h.solve_s).sum();
                eprintln!(
                    "N = {n}: {} iterations, converged {}, t_f {:.2} s, discretise {:.1} ms, clarabel {:.1} ms",
                    t.iterations(),
                    t.converged,
                    t.final_time_s(),
                    disc * 1e3,
                    conv * 1e3
                );
            }
            Err(e) => eprintln!("N = {n}: {e}"),
        }
    }
    divan::main();
}
