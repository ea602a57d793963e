//! One cold solve of the OpenSCvx-comparable gate course (N = 33, ten gates,
//! continuous line of sight), with the per-iteration split of discretisation
//! and convex-solve time. Run and time the whole process:
//!
//! ```text
//! cargo build --release --example openscvx_n33
//! /usr/bin/time -v target/release/examples/openscvx_n33
//! ```
//!
//! Optional arguments: the number of nodes (default 33), the tilt limit in
//! degrees (default 45), the speed limit in m/s (default 15), `ptr` for the
//! geometric (OpenSCvx-style) trust-region update, `guess=F` for the initial
//! guess speed as a fraction of the limit (default 0.8, falling back to 0.5).

use scanplan::traj::bench_problems::openscvx_gates;
use scanplan::traj::{solve, ScvxSettings};

fn main() -> std::process::ExitCode {
    let nodes = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(33);
    let arg = |i: usize| std::env::args().nth(i).and_then(|a| a.parse::<f64>().ok());
    let mut p = openscvx_gates(nodes);
    if let Some(t) = arg(2) {
        p.vehicle.max_tilt_rad = t.to_radians();
    }
    if let Some(v) = arg(3) {
        p.vehicle.max_speed_m_s = v;
    }
    let mut set = ScvxSettings::default();
    if std::env::args().any(|a| a == "ptr") {
        set.trust = scanplan::traj::TrustUpdate::Geometric;
    }
    if let Some(f) =
        std::env::args().find_map(|a| a.strip_prefix("guess=").and_then(|f| f.parse::<f64>().ok()))
    {
        set.guess_speed_fraction = f;
    }
    match solve(&p, &set) {
        Ok(t) => {
            println!(
                "iter  w_tr      rho     step      |nu|_1    acc  disc_ms  upd_ms  solve_ms ipm"
            );
            for (i, h) in t.history.iter().enumerate() {
                println!(
                    "{i:>4}  {:<8.3} {:>7.3} {:>9.2e} {:>9.2e} {:>4} {:>8.3} {:>7.3} {:>9.3} {:>3}",
                    h.w_trust,
                    h.rho,
                    h.step,
                    h.virtual_l1,
                    if h.accepted { "y" } else { "n" },
                    h.discretise_s * 1e3,
                    h.update_s * 1e3,
                    h.solve_s * 1e3,
                    h.ipm_iterations
                );
            }
            let tm = &t.timing;
            println!(
                "N = {nodes}: {} iterations, converged {}, t_f = {:.2} s, path {:.1} m",
                t.iterations(),
                t.converged,
                t.final_time_s(),
                t.report.path_length_m
            );
            println!(
                "time: guess {:.1} ms, setup {:.1} ms, iterations {:.1} ms (discretise {:.1}, update {:.1}, clarabel {:.1}), verify {:.1} ms, total {:.1} ms",
                tm.guess_s * 1e3,
                tm.setup_s * 1e3,
                tm.iterations_s * 1e3,
                tm.discretise_s * 1e3,
                tm.update_s * 1e3,
                tm.solve_s * 1e3,
                tm.verify_s * 1e3,
                tm.total_s * 1e3
            );
            for v in &t.report.constraints {
                println!(
                    "  {:<18} worst {:>10.4e} limit {:>10.4e} at t = {:.2} s",
                    v.constraint, v.value, v.limit, v.t_s
                );
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("N = {nodes}: {e}");
            std::process::ExitCode::from(2)
        }
    }
}
