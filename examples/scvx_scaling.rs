//! Cost of one SCvx iteration against the node count N (`cargo run --release
//! --example scvx_scaling`): the helix of views of `bench_problems::ring_views`
//! (one view per 10 nodes) with 1 and with 30 keep-outs, three iterations each;
//! per iteration the Clarabel solve, its interior-point iterations, the
//! linearisation / update and the discretisation.

use scanplan::traj::scvx::solve_unchecked;
use scanplan::traj::{bench_problems, ScvxSettings};

fn main() {
    let set = ScvxSettings {
        max_iterations: 3,
        ..ScvxSettings::default()
    };
    println!(
        "| N | keep-outs | Clarabel s / iter | IPM iters | update s / iter | discretise s / iter |"
    );
    println!("|---|---|---|---|---|---|");
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let ns = if args.is_empty() {
        vec![100, 200, 400, 600, 1000]
    } else {
        args
    };
    for n_ko in [1usize, 30] {
        for &n in &ns {
            let mut p = bench_problems::ring_views(n / 10, n);
            for i in 1..n_ko {
                let a = i as f64 * 0.7;
                p.keep_outs.push(bench_problems::sphere(
                    [25.0 * a.cos(), 25.0 * a.sin(), 3.0],
                    1.5,
                ));
            }
            match solve_unchecked(&p, &scanplan::traj::tour::of_problem(&p), &set) {
                Ok(t) => {
                    let h = &t.history;
                    let k = h.len().max(1) as f64;
                    println!(
                        "| {n} | {n_ko} | {:.3} | {:.0} | {:.3} | {:.3} |",
                        h.iter().map(|x| x.solve_s).sum::<f64>() / k,
                        h.iter().map(|x| x.ipm_iterations as f64).sum::<f64>() / k,
                        h.iter().map(|x| x.update_s).sum::<f64>() / k,
                        h.iter().map(|x| x.discretise_s).sum::<f64>() / k,
                    );
                }
                Err(e) => println!("| {n} | {n_ko} | error: {e} | | | |"),
            }
        }
    }
}
