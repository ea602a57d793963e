//! Trajectory-stage benchmark (`cargo bench --bench traj`): one whole SCvx solve
//! (tour, initial guess, iterations, verification) of four views on a ring
//! around a keep-out sphere, N = 20, 40 and 100 nodes; the OpenSCvx-comparable
//! gate course (N = 33, continuous line of sight); time against N on a helix
//! of views (N = 33, 100, 300 nodes with 6, 20, 60 views).

use scanplan::traj::bench_problems::{arc_views, openscvx_gates, ring_views};
use scanplan::traj::{solve, ScvxSettings};

#[divan::bench(args = [20, 40, 100])]
fn scvx_solve(bencher: divan::Bencher, nodes: usize) {
    let p = arc_views(4, nodes);
    let set = ScvxSettings::default();
    bencher.bench(|| solve(divan::black_box(&p), &set).map(|t| t.iterations()));
}

#[divan::bench]
fn openscvx_gates_n33(bencher: divan::Bencher) {
    let p = openscvx_gates(33);
    let set = ScvxSettings::default();
    bencher.bench(|| solve(divan::black_box(&p), &set).map(|t| t.iterations()));
}

#[divan::bench(args = [33, 100, 300], sample_count = 3)]
fn helix_time_vs_nodes(bencher: divan::Bencher, nodes: usize) {
    let p = ring_views(nodes / 5, nodes);
    let set = ScvxSettings::default();
    bencher.bench(|| solve(divan::black_box(&p), &set).map(|t| t.iterations()));
}

fn main() {
    let set = ScvxSettings::default();
    for n in [20, 40, 100] {
        match solve(&arc_views(4, n), &set) {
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
    for n in [33, 100, 300] {
        let p = ring_views(n / 5, n);
        match solve(&p, &set) {
            Ok(t) => {
                let tm = t.timing;
                let attempts: Vec<String> = t
                    .guess_attempts
                    .iter()
                    .map(|a| {
                        format!(
                            "guess {} {} ({} it.)",
                            a.guess_speed_fraction,
                            if a.failure.is_none() { "ok" } else { "failed" },
                            a.iterations
                        )
                    })
                    .collect();
                eprintln!(
                    "helix {} views N = {n}: [{}] taken run {} iterations, total {:.0} ms (setup {:.1}, discretise {:.1}, update {:.1}, clarabel {:.1}, verify {:.1} ms)",
                    n / 5,
                    attempts.join(", "),
                    t.iterations(),
                    tm.total_s * 1e3,
                    tm.setup_s * 1e3,
                    tm.discretise_s * 1e3,
                    tm.update_s * 1e3,
                    tm.solve_s * 1e3,
                    tm.verify_s * 1e3
                );
            }
            Err(e) => eprintln!("helix N = {n}: {e}"),
        }
    }
    divan::main();
}
