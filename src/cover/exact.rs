//! Exact set cover (thesis §3.4.1: the ILP `min cᵀv, A v ≥ r, v ∈ {0,1}ⁿ`).
//!
//! * With the cargo feature `highs`, the Lagrangian method runs first (incumbent and
//!   bound); unless that already proves optimality, the ILP goes to HiGHS (branch and cut),
//!   hot-started from the incumbent, with the rest of the time limit and
//!   `mip_rel_gap = 1e-9`. The better of the two covers is returned, the larger of the two
//!   bounds reported, and `optimal` is set only when HiGHS says so. The default build does
//!   not have it (HiGHS needs cmake and libclang to build).
//! * Without it, a pure-Rust depth-first branch and bound runs. Each node is the residual
//!   problem after fixing some columns to 1 and others to 0; its bound is the Lagrangian
//!   bound of [`super::lagrangian`] (subgradient warm-started from the parent's multipliers)
//!   plus the cost of the columns fixed to 1. A node is pruned when that bound, rounded up
//!   for integer costs, reaches the incumbent, or when some row has fewer free columns than
//!   it still needs. Branching picks the short row with the fewest free columns and, on it,
//!   the free column of smallest reduced cost: first `v_j = 1`, then `v_j = 0`. The
//!   incumbent starts from the Lagrangian method (one CFT run and its polish, without the
//!   restarts, so the rest of the time goes to the search). Meant for small instances (views of one
//!   structure); on the OR-Library sets it often proves optimality in seconds when the root
//!   gap is small, otherwise it returns the incumbent and the root bound at the time limit.

use std::time::Instant;

use super::lagrangian::{self, SubgradientParams};
use super::residual::{proves, Residual};
use super::{CoverError, Job, RawSolution, Stage};

/// Exact method entry point.
pub(crate) fn solve(job: &Job) -> Result<RawSolution, CoverError> {
    #[cfg(feature = "highs")]
    {
        highs_ilp::solve(job.inst, job.req, job.seed, job.deadline)
    }
    #[cfg(not(feature = "highs"))]
    {
        Ok(branch_and_bound(job))
    }
}

#[cfg_attr(feature = "highs", allow(dead_code))]
struct Node {
    fixed1: Vec<u32>,
    fixed0: Vec<u32>,
    u: Vec<f64>,
}

/// Pure-Rust branch and bound on the Lagrangian bound.
#[cfg_attr(feature = "highs", allow(dead_code))]
pub(crate) fn branch_and_bound(job: &Job) -> RawSolution {
    let t0 = Instant::now();
    let start = lagrangian::solve_once(job);
    let (inst, req, deadline) = (job.inst, job.req, job.deadline);
    let mut best = start.columns.clone();
    let mut best_cost = inst.cost_of(&best);
    let root_lb = start.lower_bound.unwrap_or(0.0);
    let mut stages = start.stages;
    stages.push(Stage {
        name: "incumbent (lagrangian)".into(),
        value: best_cost,
        elapsed_s: t0.elapsed().as_secs_f64(),
    });
    if start.optimal || proves(inst, root_lb, best_cost) {
        return RawSolution {
            columns: best,
            lower_bound: Some(root_lb),
            optimal: true,
            iterations: start.iterations,
            stages,
        };
    }
    let t1 = Instant::now();
    let mut stack = vec![Node {
        fixed1: Vec::new(),
        fixed0: Vec::new(),
        u: Vec::new(),
    }];
    let mut nodes: u64 = 0;
    let mut complete = true;
    let n = inst.n_cols();
    while let Some(node) = stack.pop() {
        if Instant::now() >= deadline {
            complete = false;
            break;
        }
        nodes += 1;
        let mut excluded = vec![false; n];
        for &j in &node.fixed0 {
            excluded[j as usize] = true;
        }
        let mut res = Residual::root(inst, req, Some(&excluded));
        for &j in &node.fixed1 {
            res.fix(inst, j);
        }
        if res.done() {
            let mut cols = res.fixed.clone();
            super::greedy::remove_redundant(inst, req, &mut cols);
            let c = inst.cost_of(&cols);
            if c < best_cost - 1e-9 {
                best_cost = c;
                best = cols;
            }
            continue;
        }
        // Feasibility: every row needs enough free columns.
        let mut free_count = vec![0u32; inst.n_rows()];
        for (i, row) in inst.rows().iter().enumerate() {
            free_count[i] = row.iter().filter(|&&j| res.free[j as usize]).count() as u32;
        }
        if (0..inst.n_rows()).any(|i| free_count[i] < res.req[i]) {
            continue;
        }
        let u0 = if node.u.is_empty() {
            None
        } else {
            Some(&node.u[..])
        };
        let params = if node.u.is_empty() {
            SubgradientParams::ROOT
        } else {
            SubgradientParams::DIVE
        };
        let dual = lagrangian::subgradient(
            inst,
            req,
            &res,
            u0,
            (best.clone(), best_cost),
            params,
            deadline,
        );
        if dual.best_cost < best_cost - 1e-9 {
            best_cost = dual.best_cost;
            best = dual.best.clone();
        }
        if proves(inst, dual.lower_bound + res.fixed_cost, best_cost) {
            continue;
        }
        // Branch: short row with the fewest free columns, its smallest reduced cost column.
        let Some(row) = (0..inst.n_rows())
            .filter(|&i| res.req[i] > 0)
            .min_by_key(|&i| (free_count[i], i))
        else {
            continue;
        };
        let Some(j) = inst.rows()[row]
            .iter()
            .copied()
            .filter(|&j| res.free[j as usize])
            .min_by(|&a, &b| {
                dual.reduced[a as usize]
                    .total_cmp(&dual.reduced[b as usize])
                    .then(a.cmp(&b))
            })
        else {
            continue;
        };
        let mut zero = Node {
            fixed1: node.fixed1.clone(),
            fixed0: node.fixed0,
            u: dual.u.clone(),
        };
        zero.fixed0.push(j);
        let mut one = Node {
            fixed1: node.fixed1,
            fixed0: zero.fixed0[..zero.fixed0.len() - 1].to_vec(),
            u: dual.u,
        };
        one.fixed1.push(j);
        // Depth first, the `v_j = 1` child first.
        stack.push(zero);
        stack.push(one);
    }
    stages.push(Stage {
        name: format!(
            "branch-and-bound ({nodes} nodes, {})",
            if complete { "complete" } else { "time limit" }
        ),
        value: best_cost,
        elapsed_s: t1.elapsed().as_secs_f64(),
    });
    best.sort_unstable();
    RawSolution {
        columns: best,
        lower_bound: Some(if complete { best_cost } else { root_lb }),
        optimal: complete,
        iterations: start.iterations + nodes,
        stages,
    }
}

#[cfg(feature = "highs")]
mod highs_ilp {
    //! The ILP through HiGHS, hot-started from the Lagrangian method's cover.
    use std::time::Instant;

    use highs::{ColProblem, HighsModelStatus, Sense};

    use super::super::{lagrangian, CoverError, Method, RawSolution, SetCoverInstance, Stage};

    pub(crate) fn solve(
        inst: &SetCoverInstance,
        req: &[u32],
        seed: u64,
        deadline: Instant,
    ) -> Result<RawSolution, CoverError> {
        let start = lagrangian::solve_once(&super::super::Job {
            inst,
            req,
            seed,
            deadline,
        });
        let mut stages = start.stages.clone();
        let lag_lb = start.lower_bound.unwrap_or(f64::NEG_INFINITY);
        if start.optimal {
            return Ok(start);
        }
        let t1 = Instant::now();
        let mut pb = ColProblem::default();
        let rows: Vec<Option<highs::Row>> = req
            .iter()
            .map(|&r| (r > 0).then(|| pb.add_row(r as f64..)))
            .collect();
        for (j, col) in inst.cols().iter().enumerate() {
            let entries: Vec<(highs::Row, f64)> = col
                .iter()
                .filter_map(|&i| rows[i as usize].map(|row| (row, 1.0)))
                .collect();
            pb.add_integer_column(inst.costs()[j], 0.0..=1.0, &entries);
        }
        let mut model = pb.optimise(Sense::Minimise);
        model.make_quiet();
        let remaining = deadline
            .saturating_duration_since(Instant::now())
            .as_secs_f64()
            .max(0.01);
        let fail = |what: &str, e: &dyn std::fmt::Debug| CoverError::Solver {
            method: Method::Exact,
            message: format!("HiGHS {what}: {e:?}"),
        };
        model
            .try_set_option("time_limit", remaining)
            .map_err(|e| fail("time_limit option", &e))?;
        model
            .try_set_option("mip_rel_gap", 1e-9)
            .map_err(|e| fail("mip_rel_gap option", &e))?;
        let mut x0 = vec![0.0; inst.n_cols()];
        for &j in &start.columns {
            x0[j as usize] = 1.0;
        }
        // A rejected hot start only costs time.
        let _ = model.try_set_solution(Some(&x0), None, None, None);
        let solved = model.try_solve().map_err(|e| fail("solve", &e))?;
        let status = solved.status();
        let optimal = status == HighsModelStatus::Optimal;
        let x = solved.get_solution().columns().to_vec();
        let mut columns: Vec<u32> = (0..inst.n_cols() as u32)
            .filter(|&j| x.get(j as usize).is_some_and(|&v| v > 0.5))
            .collect();
        let highs_ok = matches!(
            status,
            HighsModelStatus::Optimal | HighsModelStatus::ReachedTimeLimit
        ) && super::super::covers(inst, req, &columns);
        if !highs_ok || inst.cost_of(&columns) > inst.cost_of(&start.columns) {
            columns.clone_from(&start.columns);
        }
        let highs_lb = solved
            .double_info_value(c"mip_dual_bound")
            .ok()
            .filter(|v| v.is_finite())
            .unwrap_or(f64::NEG_INFINITY);
        stages.push(Stage {
            name: format!("highs ({status:?})"),
            value: inst.cost_of(&columns),
            elapsed_s: t1.elapsed().as_secs_f64(),
        });
        Ok(RawSolution {
            columns,
            lower_bound: Some(lag_lb.max(highs_lb)),
            optimal: optimal && highs_ok,
            iterations: start.iterations,
            stages,
        })
    }
}
