//! The Lagrangian method and the Lagrangian tools the other methods share.
//!
//! [`solve`] (the `lagrangian` method) is: greedy cover → the Caprara–Fischetti–Toth
//! heuristic of [`super::cft`] (core problems, subgradient with pricing, greedy on many
//! multiplier vectors, column fixing, refinement) → with the time left, the column-fixing
//! dives and the row-weighting local search of [`super::local_search`] from the CFT root
//! multipliers (see *Column-fixing dives* and *Polish* below) → while time still remains,
//! the cover is not proven optimal and one of the last 3 runs improved it, CFT again from
//! the best cover with a new seed (multi-start). The bound it reports is the best CFT root bound `L(u*)` of these runs.
//!
//! The rest of this module — a full-matrix subgradient, reduced-cost fixing and
//! column-fixing dives — is the polish of `sip` (warm-started from its LP duals) and the
//! node bound of `exact`'s pure-Rust branch and bound.
//!
//! # Relaxation (Beasley 1990; Caprara, Fischetti, Toth 1999)
//! Dualising the covering rows `Σ_j A_ij v_j ≥ r_i` with multipliers `u ≥ 0` gives
//!
//! ```text
//! L(u) = Σ_i r_i u_i + Σ_j min(0, c̃_j),     c̃_j = c_j − Σ_{i∈j} u_i   (reduced costs)
//! ```
//!
//! and `L(u) ≤ OPT` for every `u ≥ 0` (the minimiser is `v_j = 1 ⇔ c̃_j < 0`).
//! Subgradient ascent: `g_i = r_i − Σ_j A_ij v_j(u)` (set to 0 where `u_i = 0` and
//! `g_i < 0`), step `t = f · (1.05·UB − L(u)) / ‖g‖²`, `u ← max(0, u + t g)`; `f` starts
//! at 2 and is halved after 30 steps without a better bound; stop when `f < 0.005`, when
//! the bound meets the best cover (`⌈L⌉ ≥ UB` for integer costs), or at the step budget.
//!
//! # Primal heuristic
//! Every 5 steps (and at the best bound) a cover is built from the current multipliers:
//! start from `{j : c̃_j < 0}`, complete with the greedy using CFT scores (`γ_j/μ_j`, see
//! [`super::greedy`]), drop redundant columns. The cheapest cover is the upper bound `UB`.
//!
//! # Reduced-cost fixing
//! At multipliers `u`, any cover containing `j` costs at least `L(u) + c̃_j` (for
//! `c̃_j ≥ 0`). Columns with `L(u) + c̃_j > UB − 1` (integer costs; `> UB` otherwise)
//! cannot be in a strictly better cover and are barred from the dives and the polish.
//!
//! # Column-fixing dives (Caprara–Fischetti–Toth's refinement)
//! A dive repeatedly fixes a fraction `π` of the current heuristic cover to 1 — its
//! columns of smallest reduced cost — and re-optimises the multipliers of the residual
//! problem (rows still short, free columns only; 150 warm-started steps, `f₀ = 0.25`),
//! building a cover from them at each level. A dive stops as soon as its residual bound
//! plus the fixed cost proves it cannot beat the best cover. Weighted instances get 8
//! dives with `π = 0.1, 0.2, …, 0.8`; unicost instances 1 (their duals are degenerate and
//! the local search does better there).
//!
//! # Polish
//! For `sip` the dives come first. The row-weighting local search of
//! [`super::local_search`] starts from the best cover on the *core* — for each row the 10 (unicost: 30) non-fixed columns of smallest reduced
//! cost, plus the best cover — with initial row weights `1 + u_i` (unicost: 1).
//! `L(u*)` is reported as [`super::Selection::lower_bound`] (rounded up for integer costs);
//! when it meets the cover's cost the method stops early and reports the cover optimal.

use std::time::Instant;

use super::greedy::{remove_redundant, PartialCover};
use super::local_search::{rwls, Budget};
use super::residual::{proves, Residual};
use super::{Job, RawSolution, SetCoverInstance, Stage};

/// Result of the subgradient phase.
#[derive(Debug, Clone)]
pub(crate) struct Dual {
    /// Best multipliers found.
    pub u: Vec<f64>,
    /// `L(u)` at those multipliers (of the residual problem when columns are fixed).
    pub lower_bound: f64,
    /// Reduced costs at those multipliers.
    pub reduced: Vec<f64>,
    /// Best full cover found by the primal heuristic (fixed columns included).
    pub best: Vec<u32>,
    /// Cost of `best`.
    pub best_cost: f64,
    /// Subgradient steps taken.
    pub steps: u64,
}

/// Step-size control of [`subgradient`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct SubgradientParams {
    pub max_steps: u64,
    /// Initial step factor `f`.
    pub f0: f64,
    /// Halve `f` after this many steps without a better bound.
    pub halve_after: u32,
    /// Run the primal heuristic every this many steps.
    pub heuristic_every: u64,
}

impl SubgradientParams {
    /// Root node: full ascent.
    pub const ROOT: Self = Self {
        max_steps: 3000,
        f0: 2.0,
        halve_after: 30,
        heuristic_every: 5,
    };
    /// Inside a dive: warm start, short.
    pub const DIVE: Self = Self {
        max_steps: 150,
        f0: 0.25,
        halve_after: 15,
        heuristic_every: 3,
    };
}

/// Evaluates `L(u)` over the free columns; fills the reduced costs (of all columns).
fn lagrangian_value(inst: &SetCoverInstance, res: &Residual, u: &[f64], red: &mut [f64]) -> f64 {
    let mut l: f64 = res.req.iter().zip(u).map(|(&r, &ui)| r as f64 * ui).sum();
    for (j, col) in inst.cols().iter().enumerate() {
        let cj = inst.costs()[j] - col.iter().map(|&i| u[i as usize]).sum::<f64>();
        red[j] = cj;
        if cj < 0.0 && res.free[j] {
            l += cj;
        }
    }
    l
}

/// Builds a full cover from the fixed columns, multipliers `u` and reduced costs `red`
/// (CFT-style heuristic), pruned against the original requirements `req`.
pub(crate) fn primal_from_duals(
    inst: &SetCoverInstance,
    req: &[u32],
    res: &Residual,
    u: &[f64],
    red: &[f64],
) -> Vec<u32> {
    let mut cover = PartialCover::new(inst, req);
    for &j in &res.fixed {
        cover.add(inst, j);
    }
    for (j, &cj) in red.iter().enumerate() {
        if cj < 0.0 && res.free[j] {
            cover.add(inst, j as u32);
        }
    }
    cover.complete(inst, req, Some(u), Some(&res.free));
    let mut cols = cover.columns();
    remove_redundant(inst, req, &mut cols);
    cols
}

/// Subgradient optimisation of `L(u)` of the residual problem `res`, starting from `u0`
/// (or the usual `min c_j/|col j|` start). `ub` is the best known full cover.
pub(crate) fn subgradient(
    inst: &SetCoverInstance,
    req: &[u32],
    res: &Residual,
    u0: Option<&[f64]>,
    ub: (Vec<u32>, f64),
    params: SubgradientParams,
    deadline: Instant,
) -> Dual {
    let m = inst.n_rows();
    let n = inst.n_cols();
    let integral = inst.integral_costs();
    let (mut best, mut best_cost) = ub;
    let rreq = &res.req;
    let mut u: Vec<f64> = match u0 {
        Some(u0) => u0
            .iter()
            .zip(rreq)
            .map(|(&u, &r)| if r == 0 { 0.0 } else { u })
            .collect(),
        None => (0..m)
            .map(|i| {
                if rreq[i] == 0 {
                    0.0
                } else {
                    inst.rows()[i]
                        .iter()
                        .filter(|&&j| res.free[j as usize])
                        .map(|&j| inst.costs()[j as usize] / inst.cols()[j as usize].len() as f64)
                        .fold(f64::INFINITY, f64::min)
                        .min(1e12)
                }
            })
            .collect(),
    };
    let mut red = vec![0.0; n];
    let mut g = vec![0.0; m];
    let mut best_lb = f64::NEG_INFINITY;
    let mut best_u = u.clone();
    let mut f = params.f0;
    let mut since_improve = 0;
    let mut steps = 0;
    // Residual bound + fixed cost ≥ the cover cost: nothing better down this branch.
    let pruned = |lb: f64, ub: f64| {
        let lb = lb + res.fixed_cost;
        if integral {
            (lb - 1e-6).ceil() >= ub - 1e-9
        } else {
            lb >= ub - 1e-9 * ub.abs().max(1.0)
        }
    };
    while steps < params.max_steps {
        steps += 1;
        let l = lagrangian_value(inst, res, &u, &mut red);
        let improved = l > best_lb + 1e-12;
        if improved {
            best_lb = l;
            best_u.clone_from(&u);
            since_improve = 0;
        } else {
            since_improve += 1;
            if since_improve >= params.halve_after {
                f /= 2.0;
                since_improve = 0;
            }
        }
        if steps % params.heuristic_every == 1 || params.heuristic_every == 1 {
            let cols = primal_from_duals(inst, req, res, &u, &red);
            let c = inst.cost_of(&cols);
            if c < best_cost - 1e-9 {
                best_cost = c;
                best = cols;
            }
        }
        if pruned(best_lb, best_cost) || f < 0.005 || Instant::now() >= deadline {
            break;
        }
        g.iter_mut().zip(rreq).for_each(|(gi, &r)| *gi = r as f64);
        for (j, col) in inst.cols().iter().enumerate() {
            if red[j] < 0.0 && res.free[j] {
                for &i in col {
                    g[i as usize] -= 1.0;
                }
            }
        }
        let mut norm2 = 0.0;
        for i in 0..m {
            if rreq[i] == 0 || (u[i] <= 0.0 && g[i] < 0.0) {
                g[i] = 0.0;
            }
            norm2 += g[i] * g[i];
        }
        if norm2 == 0.0 {
            // v(u) is feasible and complementary: L(u) solves the relaxation.
            break;
        }
        let target = 1.05 * (best_cost - res.fixed_cost);
        let t = f * (target - l).max(1e-9) / norm2;
        for i in 0..m {
            u[i] = (u[i] + t * g[i]).max(0.0);
        }
    }
    let lower_bound = lagrangian_value(inst, res, &best_u, &mut red);
    let cols = primal_from_duals(inst, req, res, &best_u, &red);
    let c = inst.cost_of(&cols);
    if c < best_cost - 1e-9 {
        best_cost = c;
        best = cols;
    }
    Dual {
        u: best_u,
        lower_bound,
        reduced: red,
        best,
        best_cost,
        steps,
    }
}

/// Reduced-cost fixing at the root: columns that cannot be in a cover cheaper than `ub`
/// (`L + c̃_j > ub − 1` for integer costs).
pub(crate) fn excluded_columns(inst: &SetCoverInstance, dual: &Dual, ub: f64) -> Vec<bool> {
    let gap = if inst.integral_costs() {
        1.0 - 1e-6
    } else {
        1e-9
    };
    dual.reduced
        .iter()
        .map(|&cj| cj > 0.0 && dual.lower_bound + cj > ub - gap)
        .collect()
}

/// Columns worth offering to a local search: free after fixing, limited to the `per_row`
/// smallest reduced costs of each row, plus the columns of the best cover.
pub(crate) fn core_columns(
    inst: &SetCoverInstance,
    req: &[u32],
    dual: &Dual,
    excluded: &[bool],
    per_row: usize,
) -> Vec<bool> {
    let n = inst.n_cols();
    let mut allowed = vec![false; n];
    let mut buf: Vec<u32> = Vec::new();
    for (i, row) in inst.rows().iter().enumerate() {
        if req[i] == 0 {
            continue;
        }
        buf.clear();
        buf.extend(row.iter().copied().filter(|&j| !excluded[j as usize]));
        buf.sort_by(|&a, &b| {
            dual.reduced[a as usize]
                .total_cmp(&dual.reduced[b as usize])
                .then(a.cmp(&b))
        });
        for &j in buf.iter().take(per_row.max(req[i] as usize)) {
            allowed[j as usize] = true;
        }
    }
    for &j in &dual.best {
        allowed[j as usize] = true;
    }
    allowed
}

/// Column-fixing dives (Caprara–Fischetti–Toth's refinement): repeatedly fix the columns
/// with the most negative reduced costs, re-optimise the multipliers of the residual
/// problem (warm start), and build a cover from them; stop a dive when its bound shows it
/// cannot beat the best cover. Dive `d` fixes a fraction `π_d` of the current heuristic
/// cover at each level, `π` growing from 0.1. Returns the best cover and the steps taken.
pub(crate) fn dives(
    inst: &SetCoverInstance,
    req: &[u32],
    root: &Dual,
    excluded: &[bool],
    n_dives: usize,
    deadline: Instant,
) -> (Vec<u32>, f64, u64) {
    let mut best = root.best.clone();
    let mut best_cost = root.best_cost;
    let mut steps = 0;
    for d in 0..n_dives {
        let pi = (0.1 + 0.1 * d as f64).min(0.9);
        let mut res = Residual::root(inst, req, Some(excluded));
        let mut u = root.u.clone();
        let mut red = root.reduced.clone();
        let mut level_cover = root.best.clone();
        loop {
            // Fix the level cover's columns of smallest reduced cost.
            let mut cand: Vec<u32> = level_cover
                .iter()
                .copied()
                .filter(|&j| res.free[j as usize])
                .collect();
            if cand.is_empty() {
                break;
            }
            cand.sort_by(|&a, &b| red[a as usize].total_cmp(&red[b as usize]).then(a.cmp(&b)));
            let k = ((pi * cand.len() as f64).ceil() as usize).max(1);
            for &j in cand.iter().take(k) {
                res.fix(inst, j);
            }
            if res.done() {
                let mut cols = res.fixed.clone();
                remove_redundant(inst, req, &mut cols);
                let c = inst.cost_of(&cols);
                if c < best_cost - 1e-9 {
                    best_cost = c;
                    best = cols;
                }
                break;
            }
            let dual = subgradient(
                inst,
                req,
                &res,
                Some(&u),
                (best.clone(), best_cost),
                SubgradientParams::DIVE,
                deadline,
            );
            steps += dual.steps;
            if dual.best_cost < best_cost - 1e-9 {
                best_cost = dual.best_cost;
                best = dual.best.clone();
            }
            if proves(inst, dual.lower_bound + res.fixed_cost, best_cost)
                || Instant::now() >= deadline
            {
                break;
            }
            level_cover = primal_from_duals(inst, req, &res, &dual.u, &dual.reduced);
            u = dual.u;
            red = dual.reduced;
        }
        if Instant::now() >= deadline || proves(inst, root.lower_bound, best_cost) {
            break;
        }
    }
    best.sort_unstable();
    (best, best_cost, steps)
}

/// The Lagrangian method: greedy, CFT, local-search polish, then the CFT restarts.
pub(crate) fn solve(job: &Job) -> RawSolution {
    let mut out = solve_once(job);
    restarts(job.inst, job.req, job.seed, job.deadline, &mut out);
    out
}

/// Greedy, CFT and the local-search polish, without the restarts (the incumbent of
/// `exact`, which keeps the rest of the time for its branch and bound).
pub(crate) fn solve_once(job: &Job) -> RawSolution {
    let (inst, req, seed, deadline) = (job.inst, job.req, job.seed, job.deadline);
    let t0 = Instant::now();
    let init = super::greedy::greedy_cover(inst, req);
    let greedy_cost = inst.cost_of(&init);
    let mut stages = vec![Stage {
        name: "greedy".into(),
        value: greedy_cost,
        elapsed_s: t0.elapsed().as_secs_f64(),
    }];
    let t1 = Instant::now();
    let found = super::cft::solve(inst, req, init, seed, deadline);
    stages.push(Stage {
        name: "cft three-phase".into(),
        value: found.three_phase_cost,
        elapsed_s: found.three_phase_s,
    });
    stages.push(Stage {
        name: format!("cft refinement ({} rounds)", found.rounds),
        value: found.best_cost,
        elapsed_s: t1.elapsed().as_secs_f64() - found.three_phase_s,
    });
    let lb = found.lower_bound;
    let mut out = RawSolution {
        columns: found.best.clone(),
        lower_bound: Some(lb),
        optimal: false,
        iterations: found.steps,
        stages,
    };
    if proves(inst, lb, found.best_cost) {
        out.optimal = true;
        return out;
    }
    let mut red = vec![0.0; inst.n_cols()];
    lagrangian_value(inst, &Residual::root(inst, req, None), &found.u, &mut red);
    let dual = Dual {
        u: found.u,
        lower_bound: lb,
        reduced: red,
        best: found.best,
        best_cost: found.best_cost,
        steps: 0,
    };
    // With time left: the column-fixing dives from the CFT multipliers, then the local
    // search (they find what the refinement missed, e.g. scp61 with seed 7: 140 → 138).
    polish_pipeline(inst, req, dual, seed, deadline, "", &mut out);
    out
}

/// Restarts of [`restarts`] in a row without a better cover after which it stops.
const RESTARTS_WITHOUT_GAIN: u32 = 3;

/// Multi-start: while time remains, the cover is not proven optimal and one of the last
/// [`RESTARTS_WITHOUT_GAIN`] runs improved it, CFT again from the best cover with a new
/// seed (a fresh random stream for the multiplier perturbations of its three-phase loop
/// and refinement cycles). The bound reported is the best of the runs' root bounds.
/// Appends one stage for all restarts.
fn restarts(
    inst: &SetCoverInstance,
    req: &[u32],
    seed: u64,
    deadline: Instant,
    out: &mut RawSolution,
) {
    let t0 = Instant::now();
    let mut runs = 0u64;
    let mut lb = out.lower_bound.unwrap_or(f64::NEG_INFINITY);
    let mut best_cost = inst.cost_of(&out.columns);
    let mut since_gain = 0;
    while !out.optimal && Instant::now() < deadline && since_gain < RESTARTS_WITHOUT_GAIN {
        runs += 1;
        let run_seed = seed.wrapping_add(runs.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let found = super::cft::solve(inst, req, out.columns.clone(), run_seed, deadline);
        out.iterations += found.steps;
        lb = lb.max(found.lower_bound);
        since_gain += 1;
        if found.best_cost < best_cost - 1e-9 {
            best_cost = found.best_cost;
            out.columns = found.best;
            since_gain = 0;
        }
        out.optimal = proves(inst, lb, best_cost);
    }
    if runs > 0 {
        out.lower_bound = Some(lb);
        out.stages.push(Stage {
            name: format!("cft restarts ({runs})"),
            value: best_cost,
            elapsed_s: t0.elapsed().as_secs_f64(),
        });
    }
}

/// The polish shared by `lagrangian` and `sip`: reduced-cost fixing against the best
/// cover, column-fixing dives warm-started from `dual.u`, then the row-weighting local
/// search on the core. Appends its stages (names prefixed by `prefix`) to `out`, updates
/// `out.columns`, `out.iterations` and `out.optimal` (`out.lower_bound` must hold the
/// bound that `dual` certifies).
pub(crate) fn polish_pipeline(
    inst: &SetCoverInstance,
    req: &[u32],
    mut dual: Dual,
    seed: u64,
    deadline: Instant,
    prefix: &str,
    out: &mut RawSolution,
) {
    let lb = out.lower_bound.unwrap_or(f64::NEG_INFINITY);
    let t2 = Instant::now();
    dual.best.clone_from(&out.columns);
    dual.best_cost = inst.cost_of(&out.columns);
    let excluded = excluded_columns(inst, &dual, dual.best_cost);
    // Unicost: duals are highly degenerate and the local search does the heavy lifting.
    let unicost = inst.costs().iter().all(|&c| c == inst.costs()[0]);
    let n_dives = if unicost { 1 } else { 8 };
    let (cols, cost, steps) = dives(inst, req, &dual, &excluded, n_dives, deadline);
    out.iterations += steps;
    out.stages.push(Stage {
        name: format!("{prefix}dives"),
        value: cost,
        elapsed_s: t2.elapsed().as_secs_f64(),
    });
    out.columns = cols;
    if proves(inst, lb, cost) {
        out.optimal = true;
        return;
    }
    dual.best.clone_from(&out.columns);
    dual.best_cost = cost;
    local_search_stage(inst, req, &dual, &excluded, seed, deadline, prefix, out);
}

/// The row-weighting local search from `out.columns` on the core of `dual` (columns not
/// `excluded`, 10 per row by reduced cost, 30 for unicost), row weights `1 + u_i`
/// (unicost: 1). Appends its stage and updates `out.columns` and `out.iterations`.
#[allow(clippy::too_many_arguments)]
fn local_search_stage(
    inst: &SetCoverInstance,
    req: &[u32],
    dual: &Dual,
    excluded: &[bool],
    seed: u64,
    deadline: Instant,
    prefix: &str,
    out: &mut RawSolution,
) {
    let t3 = Instant::now();
    let unicost = inst.costs().iter().all(|&c| c == inst.costs()[0]);
    let per_row = if unicost { 30 } else { 10 };
    let allowed = core_columns(inst, req, dual, excluded, per_row);
    let w0: Vec<f64> = dual.u.iter().map(|&u| 1.0 + u).collect();
    let w0 = if unicost { None } else { Some(&w0[..]) };
    let budget = Budget {
        max_steps: 400_000,
        // Weighted: the dives usually end where the search cannot improve; stop sooner.
        max_stall: if unicost { 400_000 } else { 40_000 },
        deadline,
    };
    let (cols, ls_steps) = polish(inst, req, &out.columns, &allowed, w0, seed, budget);
    out.iterations += ls_steps;
    out.stages.push(Stage {
        name: format!("{prefix}local-search"),
        value: inst.cost_of(&cols),
        elapsed_s: t3.elapsed().as_secs_f64(),
    });
    out.columns = cols;
}

/// Row-weighting local search from `init`, on the sub-instance of the `allowed` columns.
pub(crate) fn polish(
    inst: &SetCoverInstance,
    req: &[u32],
    init: &[u32],
    allowed: &[bool],
    w0: Option<&[f64]>,
    seed: u64,
    budget: Budget,
) -> (Vec<u32>, u64) {
    // Search on the core sub-instance: much shorter row lists, same answers.
    let map: Vec<u32> = (0..inst.n_cols() as u32)
        .filter(|&j| allowed[j as usize])
        .collect();
    let mut back = vec![u32::MAX; inst.n_cols()];
    for (k, &j) in map.iter().enumerate() {
        back[j as usize] = k as u32;
    }
    let costs = map.iter().map(|&j| inst.costs()[j as usize]).collect();
    let cols = map
        .iter()
        .map(|&j| inst.cols()[j as usize].clone())
        .collect();
    let core = match SetCoverInstance::new(inst.n_rows(), costs, cols) {
        Ok(c) => c,
        // Cannot happen (a subset of a valid instance is valid); search the full one then.
        Err(_) => return rwls(inst, req, init, Some(allowed), w0, seed, budget),
    };
    // Rows the core cannot cover as often as the full instance: keep their requirement
    // feasible (init's columns are in the core, so init still covers them).
    let core_req: Vec<u32> = req
        .iter()
        .zip(core.rows())
        .map(|(&r, cols)| r.min(cols.len() as u32))
        .collect();
    let init_core: Vec<u32> = init.iter().map(|&j| back[j as usize]).collect();
    let (sol, steps) = rwls(&core, &core_req, &init_core, None, w0, seed, budget);
    let mut sol: Vec<u32> = sol.into_iter().map(|k| map[k as usize]).collect();
    sol.sort_unstable();
    (sol, steps)
}
