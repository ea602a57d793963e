//! Successive convexification (SCvx) of the free-final-time 6-DoF problem,
//! written directly against Clarabel (thesis §4.3–4.5, Problem 1 / 3), through
//! a tour of the views computed before ([`crate::traj::tour`]).
//!
//! **Free final time.** Each segment k of the N − 1 between the nodes lives in
//! normalised time τ ∈ [0, Δτ], Δτ = 1/(N − 1), and lasts s_k Δτ seconds: the
//! dilations s_k are variables, and the final time is Σ s_k Δτ.
//!
//! **First-order hold.** The control is linear between the nodes, so the
//! nonlinear dynamics x' = s f(x, u) linearised about the reference (x̄, ū, s̄)
//! and integrated exactly over each segment ([`crate::traj::discretize`]) give
//!
//! ```text
//! x_{k+1} = A_k x_k + B⁻_k u_k + B⁺_k u_{k+1} + S_k s_k + z_k + ν_k          (4.40)
//! ```
//!
//! **Virtual control.** ν_k = ν⁺_k − ν⁻_k (ν± ≥ 0) keeps every subproblem
//! feasible however far the reference is from a flyable trajectory; its L1
//! norm is penalised by w_ν, so it vanishes at convergence.
//!
//! **CTCS.** The path constraints g_i(x) ≤ 0 between the nodes are the
//! integral state y, ẏ = Σ max(0, g_i)² ([`crate::traj::model`]): each segment
//! may add at most ε, y_{k+1} − y_k ≤ ε + ε b (4.34).
//!
//! **Virtual buffers.** The nonconvex constraints at the nodes (keep-out, line
//! of sight, slow zone, the look-at at a view's node) enter linearised,
//! g(x̄_k) + ∇g(x̄_k)ᵀ (x_k − x̄_k) ≤ b with b ≥ 0 penalised by w_b per group.
//!
//! **Trust region.** A quadratic penalty w_tr ‖z − z̄‖² (scaled) keeps the
//! step where the linearisation holds; w_tr adapts with the ratio of actual
//! to predicted decrease of the merit (`trust_region`).
//!
//! The subproblem, in scaled variables x = D_x x̂, u = D_u û, s = D_s ŝ
//! (`subproblem`):
//!
//! ```text
//! min  w_t Σ s_k Δτ + w_u/N Σ ‖û_k‖² + w_ν Σ ‖ν_k‖₁ + w_b Σ b
//!      + w_tr Σ (‖x̂_k − x̄̂_k‖² + ‖û_k − ū̂_k‖² + (ŝ_k − s̄̂_k)²)          (trust region)
//! s.t. x_{k+1} = A_k x_k + B⁻_k u_k + B⁺_k u_{k+1} + S_k s_k + z_k + ν_k  (4.40)
//!      x_0 = x_start; r, v, ω, (q_x, q_y) at N−1 fixed                    (4.16–4.21)
//!      ‖v_k‖ ≤ v_max, ‖ω_k‖ ≤ ω_max, ‖(q_x, q_y)‖ ≤ sin(θ_max/2)        (4.6–4.8)
//!      T_min ≤ T_k ≤ T_max, |τ_k| ≤ τ_max, |T_{k+1} − T_k| ≤ Ṫ_max Δτ s_k (4.13–4.15)
//!      z_k ≥ z_min, s_min ≤ s_k Δτ ≤ s_max
//!      y_{k+1} − y_k ≤ ε (1 + b)                                      (4.34, CTCS)
//!      keep-out, line of sight at every node, look-at at view nodes:
//!        g(x̄_k) + ∇g(x̄_k)ᵀ (x_k − x̄_k) ≤ b                           (4.9, 4.12)
//!      ‖r_k − p_view‖ ≤ tol at each view's node
//!      |q̄̂_kᵀ q_k − 1| ≤ 1e-4                                  (unit quaternion)
//! ```
//!
//! Every attitude constraint evaluates the rotation of q/‖q‖, as the dynamics
//! do: near a 10° look cone the quadratic form of a q with ‖q‖ = 1 + 4e-4
//! is already half a degree off, which the verifier (which normalises) saw.
//! The thrust-rate row is linear in (T, s) because the segment length s_k Δτ is
//! itself a variable. The tilt cone is exact: for a unit quaternion
//! 1 − 2(q_x² + q_y²) = cos θ.
//!
//! One run ([`solve_once`]): check the problem and the tour (`check`),
//! build the first guess through the tour (`guess`), fix the layout and the
//! scaling (`layout`, `subproblem`), assemble the SOCP once and set
//! Clarabel up on it (`rows`, `cost`, `workspace`), then iterate
//! (`solver`: one iteration is `iterate`, then `trust_region` and
//! `convergence`) until converged or at `max_iterations`; the last accepted
//! iterate is verified between the nodes ([`crate::traj::verify`]) and
//! returned (`solution`). [`solve_unchecked`] retries from other first
//! guesses; [`solve`] refuses what did not converge or verify.
//!
//! | module | holds |
//! |---|---|
//! | `settings` | weights, tolerances, trust-region rule, guess kind |
//! | `check` | what is refused before SCvx runs |
//! | `guess` | the first guess (linear, triggered, flat) |
//! | `variables` | the iterate (x, u, s) and its discretisation |
//! | `layout` | the column of every variable |
//! | `subproblem` | what stays fixed over the iterations: scaling, view nodes |
//! | `rows` | the constraint rows |
//! | `cost` | the cost, the linearised and nonlinear merits, the weights |
//! | `workspace` | the buffers and the Clarabel solver, updated in place |
//! | `iterate` | one iteration |
//! | `trust_region` | the ratio test and the trust-weight update |
//! | `convergence` | the convergence test and the buffer-weight growth |
//! | `solver` | the loop |
//! | `solution` | the trajectory and its logs |
//! | `log` | progress and trace output |

mod check;
mod convergence;
mod cost;
mod guess;
mod iterate;
mod layout;
mod log;
mod rows;
mod settings;
mod solution;
mod solver;
mod subproblem;
mod trust_region;
mod variables;
mod workspace;

use std::time::Instant;

pub use check::{check_problem, check_tour};
pub use convergence::BufferMax;
pub use layout::{BUFFER_GROUPS, KEEP_OUT_ROW_REACH_M};
pub use settings::{GuessKind, ScvxSettings, TrustUpdate};
pub use solution::{GuessAttempt, IterationLog, NotConverged, SolveTiming, Trajectory};

use crate::traj::error::TrajectoryError;
use crate::traj::model::model_of;
use crate::traj::problem::{LosMode, TrajectoryProblem};
use crate::traj::tour::Tour;
use crate::traj::verify;

/// The fallback initial-guess speed, as a fraction of the speed limit.
pub const FALLBACK_GUESS_SPEED_FRACTION: f64 = 0.5;

/// Optimises the trajectory through the views in `tour` order and verifies it
/// between nodes.
///
/// A plan that verifies but did not converge (step, virtual control or a
/// buffer on a linearised constraint above tolerance at `max_iterations`) is
/// refused with [`TrajectoryError::NotConverged`] naming the constraint.
pub fn solve(
    p: &TrajectoryProblem,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<Trajectory, TrajectoryError> {
    let t = solve_unchecked(p, tour, set)?;
    verify::check(&t.report, &set.tolerances)?;
    match &t.not_converged {
        Some(nc) => Err(TrajectoryError::NotConverged {
            constraint: nc.constraint.clone(),
            value: nc.value,
            tolerance: nc.tolerance,
            iterations: nc.iterations,
        }),
        None => Ok(t),
    }
}

/// [`solve`] without the convergence and verification checks: the last
/// accepted iterate with its verification report (against
/// `set.tolerances`) and [`Trajectory::not_converged`] set when SCvx did not
/// converge (for callers that verify and refuse themselves).
///
/// Line of sight everywhere (Problem 1): SCvx starts from `set.guess` at
/// `set.guess_speed_fraction` of the speed limit (a guess near the limit
/// ends near a fast local optimum: the trust region moves the final time
/// only slowly); when it does not converge from there, fails in the convex
/// solver, or ends outside the tolerances, it runs again from the same kind
/// of guess at [`FALLBACK_GUESS_SPEED_FRACTION`] (the lion converges there),
/// then from the other kind ([`GuessKind`]: the flatness guess starts with
/// near-zero defects where the linear one's corners are far from dynamically
/// feasible). The first run that verifies is taken — converged, or stopped
/// at `max_iterations` with every constraint of the nonlinear, between-node
/// verification within tolerance (a feasible, flyable trajectory that SCvx
/// had not yet proved optimal; [`Trajectory::not_converged`] says so) —
/// else the last one that ran.
/// [`Trajectory::guess_attempts`] lists the runs.
pub fn solve_unchecked(
    p: &TrajectoryProblem,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<Trajectory, TrajectoryError> {
    let plans = attempt_settings(p, set)?;
    let mut attempts: Vec<GuessAttempt> = Vec::with_capacity(plans.len());
    let mut last: Option<Result<Trajectory, TrajectoryError>> = None;
    for (i, s) in plans.iter().enumerate() {
        if i > 0 {
            log::report_attempt(i, plans.len(), s, attempts.last());
        }
        match solve_once(p, tour, s) {
            Ok(t) => {
                let a = GuessAttempt::of(s, &t);
                let good = a.verified;
                attempts.push(a);
                last = Some(Ok(t));
                if good {
                    break;
                }
            }
            // only the solver (or a degenerate guess) can fare differently
            // from another guess
            Err(e @ (TrajectoryError::Solver { .. } | TrajectoryError::Guess(_))) => {
                attempts.push(GuessAttempt::failed(s, &e));
                // a run that ran beats a solver failure
                if !matches!(last, Some(Ok(_))) {
                    last = Some(Err(e));
                }
            }
            Err(e) => return Err(e),
        }
    }
    // the last run that ran (or the last failure when none did)
    let mut t =
        last.unwrap_or_else(|| Err(TrajectoryError::Guess("no SCvx attempt ran".into())))?;
    t.guess_attempts = attempts;
    Ok(t)
}

/// The settings of each attempt of [`solve_unchecked`], in order.
fn attempt_settings(
    p: &TrajectoryProblem,
    set: &ScvxSettings,
) -> Result<Vec<ScvxSettings>, TrajectoryError> {
    let f0 = set.guess_speed_fraction;
    if !(f0 > 0.0 && f0 <= 1.0) {
        return Err(check::invalid(
            "guess_speed_fraction",
            format!("is {f0}, expected in (0, 1]"),
        ));
    }
    let mut plans = vec![*set];
    if p.los.mode == LosMode::Always {
        if f0 > FALLBACK_GUESS_SPEED_FRACTION {
            plans.push(ScvxSettings {
                guess_speed_fraction: FALLBACK_GUESS_SPEED_FRACTION,
                ..*set
            });
        }
        let other = match set.guess {
            GuessKind::Linear => GuessKind::Flat,
            GuessKind::Flat => GuessKind::Linear,
        };
        plans.push(ScvxSettings {
            guess: other,
            ..*set
        });
    }
    Ok(plans)
}

/// One SCvx run from the guess in `set` (`guess`, `guess_speed_fraction`)
/// through `tour`, without [`solve_unchecked`]'s further attempts.
pub fn solve_once(
    p: &TrajectoryProblem,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<Trajectory, TrajectoryError> {
    let t_total = Instant::now();
    check_problem(p)?;
    check_tour(p, tour)?;
    let model = model_of(p);
    let first = guess::first_guess(p, &model, tour, set)?;
    let sp = subproblem::Subproblem::new(p, &model, set, &first);
    if log::trace_enabled() {
        log::trace_views(&sp, &first.iterate);
    }
    let scvx = solver::Scvx::new(&sp, first.iterate, first.disc);
    let guess_s = t_total.elapsed().as_secs_f64();
    let t_setup = Instant::now();
    let mut ws = scvx.workspace(&sp)?;
    let setup_s = t_setup.elapsed().as_secs_f64();
    log::report_start(&sp, setup_s + guess_s);
    let out = scvx.run(&sp, &mut ws)?;
    if log::trace_enabled() {
        log::trace_final_views(&sp, &out.re);
    }
    let segment_dt_s: Vec<f64> = out.re.s.iter().map(|s| s * sp.dtau).collect();
    let t_verify = Instant::now();
    let report = verify::verify(
        p,
        &model,
        &out.re.x,
        &out.re.u,
        &segment_dt_s,
        &sp.view_nodes,
        &set.tolerances,
    );
    let verify_s = t_verify.elapsed().as_secs_f64();
    let timing = SolveTiming {
        guess_s,
        setup_s,
        iterations_s: out.iterations_s,
        verify_s,
        total_s: t_total.elapsed().as_secs_f64(),
        ..SolveTiming::of_iterations(&out.history)
    };
    let mut node_times_s = vec![0.0];
    for dt in &segment_dt_s {
        node_times_s.push(node_times_s.last().copied().unwrap_or(0.0) + dt);
    }
    Ok(Trajectory {
        states: out.re.x,
        controls: out.re.u,
        segment_dt_s,
        node_times_s,
        view_nodes: sp.view_nodes,
        tour: tour.clone(),
        converged: out.not_converged.is_none(),
        not_converged: out.not_converged,
        history: out.history,
        report,
        model,
        look_at_m: p.views.iter().map(|v| v.look_at_m).collect(),
        timing,
        guess_attempts: Vec::new(),
    })
}
