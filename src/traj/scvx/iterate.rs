//! One SCvx iteration: the subproblem linearised and discretised about the
//! reference is written into the workspace (from the second iteration on; the
//! first is the one the workspace was set up with), solved, and its solution
//! evaluated: the linearised merit L the subproblem predicts, the nonlinear
//! merit J of its own discretisation, and the scaled step from the reference.

use std::time::Instant;

use super::convergence::{buffers, BufferMax};
use super::cost::Weights;
use super::subproblem::Subproblem;
use super::variables::Iterate;
use super::workspace::Workspace;
use crate::traj::discretize::Segment;
use crate::traj::error::TrajectoryError;

/// The subproblem's solution and how good it is.
pub(super) struct Candidate {
    /// The solution.
    pub it: Iterate,
    /// Its discretisation.
    pub disc: Vec<Segment>,
    /// Its ‖ν‖₁ (scaled).
    pub nu_l1: f64,
    /// Its Σ b (scaled).
    pub b_sum: f64,
    /// Its largest buffer per group.
    pub bufs: [BufferMax; 5],
    /// Linearised merit L (what the subproblem predicts).
    pub l_pred: f64,
    /// Nonlinear merit J.
    pub j: f64,
    /// Largest scaled step from the reference.
    pub step: f64,
    /// Seconds linearising and writing the values into the solver.
    pub update_s: f64,
    /// Seconds in Clarabel's solve.
    pub solve_s: f64,
    /// Seconds discretising the candidate.
    pub discretise_s: f64,
    /// Clarabel interior-point iterations.
    pub ipm_iterations: u32,
}

/// SCvx iteration `iteration` about the reference `re` / `disc` with weights `w`.
pub(super) fn iterate(
    sp: &Subproblem<'_>,
    ws: &mut Workspace,
    re: &Iterate,
    disc: &[Segment],
    w: &Weights,
    iteration: usize,
) -> Result<Candidate, TrajectoryError> {
    let t_update = Instant::now();
    if iteration > 0 {
        ws.update(sp, re, disc, w, iteration)?;
    }
    let update_s = t_update.elapsed().as_secs_f64();
    let t_solve = Instant::now();
    let (sol, ipm_iterations) = ws.solve(iteration)?;
    let solve_s = t_solve.elapsed().as_secs_f64();
    let (it, nu_l1, b_sum) = sp.unpack(sol);
    let bufs = buffers(&sp.lay, sol);
    let l_pred = sp.linear_merit(&it, nu_l1, &bufs, &w.buffer);
    let t_disc = Instant::now();
    let disc_cand = sp.discretise(&it);
    let discretise_s = t_disc.elapsed().as_secs_f64();
    let j = sp.merit(&it, &disc_cand, &w.buffer);
    let step = sp.step_norm(&it, re);
    Ok(Candidate {
        it,
        disc: disc_cand,
        nu_l1,
        b_sum,
        bufs,
        l_pred,
        j,
        step,
        update_s,
        solve_s,
        discretise_s,
        ipm_iterations,
    })
}
