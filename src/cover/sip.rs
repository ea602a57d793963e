//! Sequential integer programming (thesis §3.4.2), made competitive.
//!
//! # Stage 1: LP relaxation (thesis eq. 3.10)
//! ```text
//! min cᵀv   s.t.  A v ≥ r,  0 ≤ v ≤ 1
//! ```
//! over the coverable rows (the slack δ of eq. 3.9 is 1 exactly on the uncoverable rows,
//! which are dropped, see [`super`]). Solved with Clarabel in its conic form
//! `A_c x + s = b, s ≥ 0` with `A_c = [−A; I; −I]`, `b = [−r; u; −l]` (`u`, `l` the
//! column bounds, normally 1 and 0). The LP value `z_LP` is a lower bound; the row duals
//! `y ≥ 0` give reduced costs `d_j = c_j − Σ_i A_ij y_i`.
//!
//! # Reduced-cost fixing
//! With a cover of cost `UB` (the greedy one), any cover containing column `j` costs at
//! least `z_LP + d_j`; if that exceeds `UB − 1` (integer costs) the column is fixed to 0.
//! The QPs below only carry the remaining columns (a fixed column is never the last one
//! of a row).
//!
//! # Stage 2: sequence of convex QPs (thesis eq. 3.11–3.13)
//! The integrality penalty `f(v) = Σ_j v_j (1 − v_j)` is concave and zero exactly on
//! `{0,1}^n`. Linearising it at the iterate `v^k` and adding a quadratic trust region
//! gives the convex subproblem
//!
//! ```text
//! v^{k+1} = argmin  cᵀv + λ_k ∇f(v^k)ᵀ v + (ρ/2)‖v − v^k‖²   s.t.  A v ≥ r,  l ≤ v ≤ u
//! ∇f(v)_j = 1 − 2 v_j
//! ```
//!
//! i.e. `P = ρI` and `q = c + λ_k (1 − 2v^k) − ρ v^k`. The smoothed penalty
//! `f(v) = √(v(1−v) + c²) − c` (gradient `(1 − 2v) / (2√(v(1−v) + c²))`) is implemented
//! too (unit-tested on the symmetric cycle), but `solve` uses `v(1 − v)`. Measured once on
//! the OR-Library set with `c = 0.1` and the same `λ, ρ`: rounding after the QPs was 1–3
//! better on 4 of 8 weighted instances, worse by up to 4 on 3 of 10 unicost ones, and the
//! final values after the polish were identical. Because `f` is concave its
//! linearisation majorises it, so each step does not increase `cᵀv + λ_k f(v)`
//! (a convex–concave / DC iteration). `λ_k` grows geometrically (`λ_{k+1} = 1.5 λ_k`,
//! `λ_0 = 0.2·mean(c)`), `ρ = 0.5·mean(c)`. The Clarabel solver is built once and updated
//! in place (`update_q` for the linearisation, `update_b` for fixings; presolve off).
//! The sequence stops when every `v_j` is within `10⁻³` of 0 or 1, or at 60 QPs.
//!
//! # Symmetry breaking
//! `v = ½` is a stationary point of the symmetric penalty: there `∇f = 0`, and on an
//! instance whose columns are interchangeable (e.g. a cycle: every row covered by two
//! columns, LP optimum `v = ½` everywhere) the QP step is zero and the plain method stalls.
//! Two principled remedies are applied:
//! 1. the LP reduced costs `d_j` bias the linearisation (`q_j += λ_k · d_j / mean(c)`), so
//!    among tied columns those the LP prices as unattractive go to 0 first;
//! 2. when a step is shorter than `10⁻⁴` while fractional entries remain, or the number of
//!    fractional entries has not dropped for 3 QPs (the iterates can also cycle between
//!    fractional vertices once `λ` dominates the trust region), the fractional
//!    columns with the largest `v_j` (ties: smallest `d_j`, then lowest index; one, or 5 %
//!    of the fractional ones when there are many) are fixed to 1
//!    (a dive; fixing a column to 1 never makes the problem infeasible), and columns already
//!    at `v_j ≥ 1 − 10⁻³` are fixed to 1 as well.
//!
//! # Rounding, pruning, polish
//! `v_j ≥ ½ → 1`, any row still short is completed with the greedy, redundant columns are
//! dropped. The polish is the same as the Lagrangian method's: column-fixing dives
//! warm-started from the LP duals (which are optimal Lagrangian multipliers), then the
//! row-weighting local search. [`super::Selection::stages`] records the value after each
//! step, so it is visible what the QP sequence itself achieved and what the polish added.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus,
};

use super::greedy::{remove_redundant, PartialCover};
use super::lagrangian::{self, Dual};
use super::residual::proves;
use super::{CoverError, Job, Method, RawSolution, SetCoverInstance, Stage};

/// Integrality tolerance: `v_j` within this of 0 or 1 counts as integral.
const TOL_INT: f64 = 1e-3;
/// Step tolerance: a QP step shorter than this (∞-norm) is a stall.
const TOL_STEP: f64 = 1e-4;
/// Trust-region weight `ρ`, relative to the mean cost.
const RHO: f64 = 0.2;
/// Initial penalty weight `λ_0`, relative to the mean cost.
const LAMBDA0: f64 = 0.05;
/// Geometric growth of `λ`.
const LAMBDA_GROWTH: f64 = 1.5;
/// QPs without fewer fractional entries before a dive fixing (oscillation guard).
const MAX_NO_PROGRESS: usize = 3;
/// Maximum number of QPs.
const MAX_QP: usize = 40;
/// Columns of smallest LP reduced cost kept per row in the QP core.
const CORE_PER_ROW: usize = 10;

/// Integrality penalty `f` of the QP sequence (both concave, zero exactly on `{0,1}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Penalty {
    /// `f(v) = v(1 − v)` — the one [`solve`] uses.
    Quadratic,
    /// `f(v) = √(v(1 − v) + c²) − c`: steeper near 0 and 1 (thesis alternative).
    #[cfg_attr(not(test), allow(dead_code))]
    Smoothed {
        /// Smoothing `c > 0`.
        c: f64,
    },
}

impl Penalty {
    /// `f'(v)`.
    fn gradient(self, v: f64) -> f64 {
        match self {
            Penalty::Quadratic => 1.0 - 2.0 * v,
            Penalty::Smoothed { c } => (1.0 - 2.0 * v) / (2.0 * (v * (1.0 - v) + c * c).sqrt()),
        }
    }
}

/// The LP/QP over a subset of the columns.
struct Model {
    /// Original index of each model column.
    cols: Vec<u32>,
    /// Number of row constraints.
    m_rows: usize,
    a: CscMatrix<f64>,
    /// `[−r; u; −l]`.
    b: Vec<f64>,
}

impl Model {
    fn new(inst: &SetCoverInstance, req: &[u32], cols: Vec<u32>) -> Self {
        let mut row_index = vec![usize::MAX; inst.n_rows()];
        let mut m_rows = 0;
        for (i, &r) in req.iter().enumerate() {
            if r > 0 {
                row_index[i] = m_rows;
                m_rows += 1;
            }
        }
        let n = cols.len();
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for (k, &j) in cols.iter().enumerate() {
            for &i in &inst.cols()[j as usize] {
                let ri = row_index[i as usize];
                if ri != usize::MAX {
                    rowval.push(ri);
                    nzval.push(-1.0);
                }
            }
            rowval.push(m_rows + k);
            nzval.push(1.0);
            rowval.push(m_rows + n + k);
            nzval.push(-1.0);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m_rows + 2 * n, n, colptr, rowval, nzval);
        let mut b = Vec::with_capacity(m_rows + 2 * n);
        b.extend(req.iter().filter(|&&r| r > 0).map(|&r| -(r as f64)));
        b.extend(std::iter::repeat_n(1.0, n));
        b.extend(std::iter::repeat_n(0.0, n));
        Self { cols, m_rows, a, b }
    }

    fn n(&self) -> usize {
        self.cols.len()
    }

    fn fix_one(&mut self, k: usize) {
        let n = self.n();
        self.b[self.m_rows + n + k] = -1.0;
    }

    fn is_fixed_one(&self, k: usize) -> bool {
        self.b[self.m_rows + self.n() + k] < -0.5
    }

    fn solver(
        &self,
        p: &CscMatrix<f64>,
        q: &[f64],
        deadline: Instant,
    ) -> Result<DefaultSolver<f64>, CoverError> {
        let cones = [NonnegativeConeT(self.b.len())];
        DefaultSolver::new(p, q, &self.a, &self.b, &cones, settings(deadline)?).map_err(|e| {
            CoverError::Solver {
                method: Method::Sip,
                message: e.to_string(),
            }
        })
    }
}

fn settings(deadline: Instant) -> Result<DefaultSettings<f64>, CoverError> {
    let remaining = deadline
        .saturating_duration_since(Instant::now())
        .as_secs_f64()
        .max(0.01);
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .time_limit(remaining)
        .tol_gap_abs(1e-7)
        .tol_gap_rel(1e-7)
        .tol_feas(1e-7)
        .build()
        .map_err(|e| CoverError::Solver {
            method: Method::Sip,
            message: format!("settings: {e}"),
        })
}

fn check_status(status: SolverStatus, what: &str) -> Result<(), CoverError> {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(()),
        other => Err(CoverError::Solver {
            method: Method::Sip,
            message: format!("{what}: Clarabel status {other:?}"),
        }),
    }
}

/// Outcome of the LP + QP sequence, before rounding.
pub(crate) struct SipRelaxation {
    /// LP value (lower bound).
    pub lp_value: f64,
    /// Final iterate over all columns (fixed-to-0 columns are 0).
    pub v: Vec<f64>,
    /// LP row duals (0 on uncoverable rows).
    pub y: Vec<f64>,
    /// Reduced costs `c − Aᵀy`.
    pub reduced: Vec<f64>,
    /// QPs solved.
    pub qps: u64,
    /// Columns fixed to 1 by the symmetry-breaking dive.
    pub dive_fixings: u64,
    /// Whether the QP sequence ended integral.
    pub integral: bool,
    /// Seconds spent on the LP.
    pub lp_s: f64,
    /// Status of a QP that failed and ended the sequence early.
    pub qp_failure: Option<SolverStatus>,
}

/// Stage 1 + stage 2: LP, reduced-cost fixing against `ub`, QP sequence.
/// `break_symmetry = false` gives the plain thesis method (no bias, no fixing, no dives;
/// for comparison and tests).
pub(crate) fn relax(
    inst: &SetCoverInstance,
    req: &[u32],
    ub: f64,
    break_symmetry: bool,
    penalty: Penalty,
    deadline: Instant,
) -> Result<SipRelaxation, CoverError> {
    let mut lp = solve_lp(inst, req, deadline)?;
    let keep = if break_symmetry {
        fix_by_reduced_cost(inst, req, &mut lp, ub)
    } else {
        vec![true; inst.n_cols()]
    };
    let qcols = qp_core(inst, req, &mut lp, &keep);
    let mut model = Model::new(inst, req, qcols);
    let objective = QpObjective::new(inst, &model, &lp.reduced, break_symmetry, penalty);
    let qp = qp_sequence(&mut model, &objective, &mut lp.v, break_symmetry, deadline)?;
    Ok(SipRelaxation {
        lp_value: lp.value,
        v: lp.v,
        y: lp.y,
        reduced: lp.reduced,
        qps: qp.qps,
        dive_fixings: qp.dive_fixings,
        integral: qp.integral,
        lp_s: lp.seconds,
        qp_failure: qp.qp_failure,
    })
}

/// The LP relaxation's solution, over all columns.
struct LpRelaxation {
    /// The LP's columns: those that cover some required row.
    cols: Vec<u32>,
    /// Lower bound: the LP value less the solver's tolerance.
    value: f64,
    /// Row duals (0 on uncoverable rows).
    y: Vec<f64>,
    /// Reduced costs `c − Aᵀy`.
    reduced: Vec<f64>,
    /// The LP solution, clamped to [0, 1] (0 off the LP's columns); the
    /// steps after it update it.
    v: Vec<f64>,
    /// Seconds spent on the LP.
    seconds: f64,
}

/// Stage 1: the LP over the columns that cover something, with its bound,
/// duals and reduced costs.
fn solve_lp(
    inst: &SetCoverInstance,
    req: &[u32],
    deadline: Instant,
) -> Result<LpRelaxation, CoverError> {
    let n_all = inst.n_cols();
    let useful: Vec<u32> = (0..n_all as u32)
        .filter(|&j| inst.cols()[j as usize].iter().any(|&i| req[i as usize] > 0))
        .collect();
    let lp = Model::new(inst, req, useful);
    let q_lp: Vec<f64> = lp.cols.iter().map(|&j| inst.costs()[j as usize]).collect();
    let p0 = CscMatrix::<f64>::zeros((lp.n(), lp.n()));
    let t_lp = Instant::now();
    let mut solver = lp.solver(&p0, &q_lp, deadline)?;
    solver.solve();
    let seconds = t_lp.elapsed().as_secs_f64();
    check_status(solver.solution.status, "LP relaxation")?;
    // An interior-point value is only accurate to the solver tolerance: take the smaller
    // of primal and dual objective, minus that tolerance, as the bound.
    let value = solver.solution.obj_val.min(solver.solution.obj_val_dual)
        - 1e-6 * (1.0 + solver.solution.obj_val.abs());
    let mut y = vec![0.0; inst.n_rows()];
    {
        let mut k = 0;
        for (i, &r) in req.iter().enumerate() {
            if r > 0 {
                y[i] = solver.solution.z[k].max(0.0);
                k += 1;
            }
        }
    }
    let reduced: Vec<f64> = (0..n_all)
        .map(|j| inst.costs()[j] - inst.cols()[j].iter().map(|&i| y[i as usize]).sum::<f64>())
        .collect();
    let mut v = vec![0.0; n_all];
    for (k, &j) in lp.cols.iter().enumerate() {
        v[j as usize] = solver.solution.x[k].clamp(0.0, 1.0);
    }
    Ok(LpRelaxation {
        cols: lp.cols,
        value,
        y,
        reduced,
        v,
        seconds,
    })
}

/// Reduced-cost fixing to 0 against the cover cost `ub` (never the last
/// columns a row needs): the columns kept; a fixed column's `v` is set to 0.
fn fix_by_reduced_cost(
    inst: &SetCoverInstance,
    req: &[u32],
    lp: &mut LpRelaxation,
    ub: f64,
) -> Vec<bool> {
    let gap = if inst.integral_costs() {
        1.0 - 1e-6
    } else {
        1e-9
    };
    let reduced = &lp.reduced;
    let mut avail: Vec<u32> = inst.rows().iter().map(|r| r.len() as u32).collect();
    let mut order: Vec<u32> = lp.cols.clone();
    order.sort_by(|&a, &b| {
        reduced[b as usize]
            .total_cmp(&reduced[a as usize])
            .then(a.cmp(&b))
    });
    let mut keep = vec![true; inst.n_cols()];
    for &j in &order {
        let ju = j as usize;
        if lp.value + reduced[ju] <= ub - gap {
            break;
        }
        if inst.cols()[ju]
            .iter()
            .all(|&i| avail[i as usize] > req[i as usize])
        {
            keep[ju] = false;
            lp.v[ju] = 0.0;
            for &i in &inst.cols()[ju] {
                avail[i as usize] -= 1;
            }
        }
    }
    keep
}

/// The core for the QPs: per row the CORE_PER_ROW kept columns of smallest
/// reduced cost, plus the LP support. The QPs carry only these (the `v` of
/// the others not in the support is set to 0); rounding may still use any
/// column.
fn qp_core(inst: &SetCoverInstance, req: &[u32], lp: &mut LpRelaxation, keep: &[bool]) -> Vec<u32> {
    let reduced = &lp.reduced;
    let mut in_core = vec![false; inst.n_cols()];
    let mut buf: Vec<u32> = Vec::new();
    for (i, row) in inst.rows().iter().enumerate() {
        if req[i] == 0 {
            continue;
        }
        buf.clear();
        buf.extend(row.iter().copied().filter(|&j| keep[j as usize]));
        buf.sort_by(|&a, &b| {
            reduced[a as usize]
                .total_cmp(&reduced[b as usize])
                .then(a.cmp(&b))
        });
        for &j in buf.iter().take(CORE_PER_ROW.max(req[i] as usize)) {
            in_core[j as usize] = true;
        }
    }
    let qcols: Vec<u32> = lp
        .cols
        .iter()
        .copied()
        .filter(|&j| keep[j as usize] && (in_core[j as usize] || lp.v[j as usize] > TOL_INT))
        .collect();
    for (j, v) in lp.v.iter_mut().enumerate() {
        if !(keep[j] && in_core[j]) && *v <= TOL_INT {
            *v = 0.0;
        }
    }
    qcols
}

/// The linear term of the QPs over a model's columns (module doc):
/// `q = c + λ (∇f(v) + bias) − ρ v`, the bias `d / mean(c)` when breaking
/// symmetry.
struct QpObjective {
    /// Costs of the model's columns.
    c: Vec<f64>,
    /// LP reduced costs of the model's columns.
    d: Vec<f64>,
    /// Mean cost over all columns (at least 10⁻⁹).
    mean_c: f64,
    /// Trust-region weight `ρ`.
    rho: f64,
    break_symmetry: bool,
    penalty: Penalty,
}

impl QpObjective {
    fn new(
        inst: &SetCoverInstance,
        model: &Model,
        reduced: &[f64],
        break_symmetry: bool,
        penalty: Penalty,
    ) -> Self {
        let mean_c = (inst.costs().iter().sum::<f64>() / inst.n_cols().max(1) as f64).max(1e-9);
        Self {
            c: model
                .cols
                .iter()
                .map(|&j| inst.costs()[j as usize])
                .collect(),
            d: model.cols.iter().map(|&j| reduced[j as usize]).collect(),
            mean_c,
            rho: RHO * mean_c,
            break_symmetry,
            penalty,
        }
    }

    /// `q` at the iterate `v` with penalty weight `lambda`.
    fn q(&self, v: &[f64], lambda: f64) -> Vec<f64> {
        (0..self.c.len())
            .map(|k| {
                let bias = if self.break_symmetry {
                    self.d[k] / self.mean_c
                } else {
                    0.0
                };
                self.c[k] + lambda * (self.penalty.gradient(v[k]) + bias) - self.rho * v[k]
            })
            .collect()
    }
}

/// What the QP sequence did.
struct QpOutcome {
    qps: u64,
    dive_fixings: u64,
    integral: bool,
    qp_failure: Option<SolverStatus>,
}

/// The fractional entries of `v` (farther than TOL_INT from 0 and 1).
fn count_fractional(v: &[f64]) -> usize {
    v.iter().filter(|&&x| x.min(1.0 - x) > TOL_INT).count()
}

/// Stage 2: the QP sequence over `model`'s columns, from and back into
/// `v_all` (all columns), until integral, MAX_QP QPs, a failed QP or the
/// deadline; with `break_symmetry`, a stall dives.
fn qp_sequence(
    model: &mut Model,
    objective: &QpObjective,
    v_all: &mut [f64],
    break_symmetry: bool,
    deadline: Instant,
) -> Result<QpOutcome, CoverError> {
    let n = model.n();
    let rho = objective.rho;
    let mut lambda = LAMBDA0 * objective.mean_c;
    let mut v: Vec<f64> = model.cols.iter().map(|&j| v_all[j as usize]).collect();
    let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![rho; n]);
    let mut solver = model.solver(&p, &objective.q(&v, lambda), deadline)?;
    let mut out = QpOutcome {
        qps: 0,
        dive_fixings: 0,
        integral: count_fractional(&v) == 0,
        qp_failure: None,
    };
    let mut best_frac = usize::MAX;
    let mut no_progress = 0;
    while !out.integral && (out.qps as usize) < MAX_QP && Instant::now() < deadline {
        solver.solve();
        out.qps += 1;
        if check_status(solver.solution.status, "QP").is_err() {
            // A failed subproblem ends the sequence; round from the last good iterate.
            out.qp_failure = Some(solver.solution.status);
            break;
        }
        let mut step: f64 = 0.0;
        for (vk, &x) in v.iter_mut().zip(&solver.solution.x) {
            let x = x.clamp(0.0, 1.0);
            step = step.max((x - *vk).abs());
            *vk = x;
        }
        let n_frac = count_fractional(&v);
        out.integral = n_frac == 0;
        if out.integral {
            break;
        }
        if n_frac < best_frac {
            best_frac = n_frac;
            no_progress = 0;
        } else {
            no_progress += 1;
        }
        let mut b_changed = false;
        if break_symmetry && (step < TOL_STEP || no_progress >= MAX_NO_PROGRESS) {
            no_progress = 0;
            let (fixings, changed) = dive(model, &v, &objective.d);
            out.dive_fixings += fixings;
            b_changed = changed;
        }
        lambda *= LAMBDA_GROWTH;
        let q = objective.q(&v, lambda);
        let upd = solver.update_q(&q).and_then(|()| {
            if b_changed {
                solver.update_b(&model.b)
            } else {
                Ok(())
            }
        });
        upd.map_err(|e| CoverError::Solver {
            method: Method::Sip,
            message: format!("in-place update: {e:?}"),
        })?;
    }
    for (k, &j) in model.cols.iter().enumerate() {
        v_all[j as usize] = v[k];
    }
    Ok(out)
}

/// Stalled on a fractional point `v`: fixes to 1 the most promising
/// fractional columns (largest `v`, then smallest reduced cost `d`, then
/// lowest index; one, or 5 % of them) and those already at 1. Returns the
/// dive's fixings and whether any bound changed.
fn dive(model: &mut Model, v: &[f64], d: &[f64]) -> (u64, bool) {
    let mut fixings = 0;
    let mut changed = false;
    let mut fractional: Vec<usize> = (0..model.n())
        .filter(|&k| v[k].min(1.0 - v[k]) > TOL_INT)
        .collect();
    fractional.sort_by(|&a, &b| {
        v[b].total_cmp(&v[a])
            .then(d[a].total_cmp(&d[b]))
            .then(a.cmp(&b))
    });
    for &k in fractional.iter().take((fractional.len() / 20).max(1)) {
        model.fix_one(k);
        fixings += 1;
        changed = true;
    }
    for (k, &vk) in v.iter().enumerate() {
        if vk >= 1.0 - TOL_INT && !model.is_fixed_one(k) {
            model.fix_one(k);
            changed = true;
        }
    }
    (fixings, changed)
}

/// Rounds `v ≥ ½` up, completes with the greedy, prunes.
pub(crate) fn round(inst: &SetCoverInstance, req: &[u32], v: &[f64]) -> Vec<u32> {
    let mut cover = PartialCover::new(inst, req);
    for (j, &x) in v.iter().enumerate() {
        if x >= 0.5 {
            cover.add(inst, j as u32);
        }
    }
    cover.complete(inst, req, None, None);
    let mut cols = cover.columns();
    remove_redundant(inst, req, &mut cols);
    cols
}

/// What `sip` returns when its LP relaxation fails: the greedy cover, no bound, and a
/// stage that says why.
fn greedy_fallback(greedy: Vec<u32>, cost: f64, err: &CoverError, t0: Instant) -> RawSolution {
    let why = match err {
        CoverError::Solver { message, .. } => message.clone(),
        other => other.to_string(),
    };
    RawSolution {
        columns: greedy,
        lower_bound: None,
        optimal: false,
        iterations: 0,
        stages: vec![Stage {
            name: format!("greedy (LP stopped: {why})"),
            value: cost,
            elapsed_s: t0.elapsed().as_secs_f64(),
        }],
    }
}

/// The SIP method: relaxation + QP sequence, rounding, then the shared polish.
pub(crate) fn solve(job: &Job) -> Result<RawSolution, CoverError> {
    let (inst, req, seed, deadline) = (job.inst, job.req, job.seed, job.deadline);
    let t0 = Instant::now();
    let greedy = super::greedy::greedy_cover(inst, req);
    let greedy_cost = inst.cost_of(&greedy);
    if req.iter().all(|&r| r == 0) {
        return Ok(RawSolution {
            columns: Vec::new(),
            lower_bound: Some(0.0),
            optimal: true,
            ..RawSolution::default()
        });
    }
    let rel = match relax(inst, req, greedy_cost, true, Penalty::Quadratic, deadline) {
        Ok(rel) => rel,
        // The LP did not finish (time limit or a numerical failure): the greedy cover is
        // the best cover this method has, and it is returned rather than no cover.
        Err(e) => return Ok(greedy_fallback(greedy, greedy_cost, &e, t0)),
    };
    let mut stages = vec![
        Stage {
            name: "lp".into(),
            value: rel.lp_value,
            elapsed_s: rel.lp_s,
        },
        Stage {
            name: format!(
                "qp-sequence ({} QPs, {} dive fixings, {}{})",
                rel.qps,
                rel.dive_fixings,
                if rel.integral {
                    "integral"
                } else {
                    "fractional"
                },
                rel.qp_failure
                    .map(|st| format!(", stopped on QP status {st:?}"))
                    .unwrap_or_default()
            ),
            value: (0..inst.n_cols()).map(|j| inst.costs()[j] * rel.v[j]).sum(),
            elapsed_s: t0.elapsed().as_secs_f64() - rel.lp_s,
        },
    ];
    let t1 = Instant::now();
    let mut cols = round(inst, req, &rel.v);
    let mut cost = inst.cost_of(&cols);
    stages.push(Stage {
        name: "round+prune".into(),
        value: cost,
        elapsed_s: t1.elapsed().as_secs_f64(),
    });
    if cost > greedy_cost {
        cols = greedy;
        cost = greedy_cost;
    }
    let lb = rel.lp_value;
    let mut out = RawSolution {
        columns: cols.clone(),
        lower_bound: Some(lb),
        optimal: false,
        iterations: rel.qps,
        stages,
    };
    if proves(inst, lb, cost) {
        out.optimal = true;
        return Ok(out);
    }
    // ---- Polish: Lagrangian dives from the LP duals, then local search.
    let dual = Dual {
        u: rel.y,
        lower_bound: rel.lp_value,
        reduced: rel.reduced,
        best: cols,
        best_cost: cost,
        steps: 0,
    };
    lagrangian::polish_pipeline(inst, req, dual, seed, deadline, "polish: ", &mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Odd cycle: column j covers rows j and j+1 (mod n). LP optimum v = ½ everywhere
    /// (value n/2), integer optimum ⌈n/2⌉, every column interchangeable.
    fn cycle(n: u32) -> SetCoverInstance {
        let cols = (0..n).map(|j| vec![j, (j + 1) % n]).collect();
        SetCoverInstance::new(n as usize, vec![1.0; n as usize], cols).unwrap()
    }

    fn far() -> Instant {
        Instant::now() + std::time::Duration::from_secs(60)
    }

    #[test]
    fn plain_sip_stalls_at_one_half_on_a_symmetric_cycle() {
        let inst = cycle(7);
        let req = inst.requirements(1);
        let rel = relax(&inst, &req, 4.0, false, Penalty::Quadratic, far()).unwrap();
        assert!((rel.lp_value - 3.5).abs() < 1e-4);
        assert!(!rel.integral);
        assert!(rel.v.iter().all(|&x| (x - 0.5).abs() < 1e-3), "{:?}", rel.v);
    }

    #[test]
    fn symmetry_breaking_makes_the_qp_sequence_integral() {
        for (n, penalty) in [
            (5, Penalty::Quadratic),
            (7, Penalty::Quadratic),
            (8, Penalty::Quadratic),
            (7, Penalty::Smoothed { c: 0.1 }),
        ] {
            let inst = cycle(n);
            let req = inst.requirements(1);
            let rel = relax(&inst, &req, f64::from(n), true, penalty, far()).unwrap();
            assert!(rel.integral, "C{n}: {:?}", rel.v);
            assert!(rel.dive_fixings > 0);
            let cols = round(&inst, &req, &rel.v);
            assert!(crate::cover::covers(&inst, &req, &cols));
            // The QP sequence + rounding alone (before any polish) is optimal here.
            assert_eq!(cols.len() as u32, n.div_ceil(2), "C{n}: {cols:?}");
        }
    }

    #[test]
    fn sip_matches_hand_optimum_on_a_tiny_weighted_instance() {
        // Rows 0..4. Cheapest cover: columns 1 + 3 (cost 2 + 2 = 4); greedy takes the
        // big cheap-per-row column 0 first and pays 3 + 2 = 5.
        let inst = SetCoverInstance::new(
            4,
            vec![3.0, 2.0, 2.0, 2.0],
            vec![vec![0, 1, 2], vec![0, 1], vec![2], vec![2, 3]],
        )
        .unwrap();
        let req = inst.requirements(1);
        let out = solve(&Job {
            inst: &inst,
            req: &req,
            seed: 0,
            deadline: far(),
        })
        .unwrap();
        let mut cols = out.columns.clone();
        cols.sort_unstable();
        assert_eq!(cols, vec![1, 3]);
    }
}
