//! The Caprara–Fischetti–Toth heuristic (CFT; "A heuristic method for the set covering
//! problem", Operations Research 47(5), 1999; the 2000 survey with the same authors):
//! core problems priced from Lagrangian reduced costs, subgradient optimisation on the
//! core, a greedy primal heuristic driven by many near-optimal multiplier vectors, column
//! fixing, and a refinement loop that fixes the "good" part of the best cover and searches
//! the rest again. Implemented from the papers' description, for multicover requirements
//! `r_i` (the papers have `r_i = 1`).
//!
//! # Lagrangian relaxation
//! For the residual problem left after fixing columns `F` to 1 (rows need
//! `r̄_i = max(0, r_i − |F ∩ J_i|)`; `J_i` = columns covering row `i`, `I_j` = rows of
//! column `j`), with multipliers `u ≥ 0` on the covering rows,
//!
//! ```text
//! L(u) = Σ_i r̄_i u_i + Σ_{j free} min(0, c̃_j),   c̃_j = c_j − Σ_{i∈I_j} u_i,
//! ```
//!
//! and `L(u) + c(F)` is a lower bound on every cover containing `F`.
//!
//! # Core and pricing
//! The subgradient works on a *core*: the free columns with `c̃_j < 0.1·c_min` (at most
//! `5 m̄` of them, smallest first; `m̄` = rows still short, `c_min` the smallest positive
//! cost — CFT's 0.1 for OR-Library's unit scale) plus, for every short row, its `5`
//! (or `r̄_i`) free columns of smallest `c̃_j`. `L_core(u) ≥ L(u)`, so only the full
//! `L(u)` (computed at pricing) is a bound. Pricing happens every `T` steps, `T` starting
//! at 10 and adapted by `Δ = (L_core − L)/UB`: `Δ ≤ 10⁻⁶ → T·10`, `≤ 0.02 → T·5`,
//! `≤ 0.2 → T·2`, else `T = 10`, with `T ≤ min(1000, m̄/3)`. A row's smallest `c̃_j` are
//! kept in a short sorted list while its columns are scanned (one pass, no per-row sort:
//! pricing is a full pass over the matrix and must stay cheap on the rail instances).
//!
//! # Subgradient phase
//! `s_i = r̄_i − Σ_{j∈core, c̃_j<0} a_ij` (0 where `u_i = 0` and `s_i < 0`),
//! `u ← max(0, u + λ (UB − L_core(u)) / ‖s‖² · s)` with `UB` the best cover's cost minus
//! `c(F)`. Step rule: `λ` starts at 2 (cold start from `u_i = min_{j∈J_i} c_j/|I_j|`) or
//! 0.25 (warm start from near-optimal multipliers) and is halved after 30 steps without a
//! better `L_core` (the Held–Karp / Beasley rule; CFT's own rule — `λ = 0.1`, adapted
//! every 20 steps by the spread of `L` — was measured to converge far slower here, see
//! `docs/setcover.md`). The phase ends when `λ < 0.005`, when 300 steps raised the best
//! `L_core` by less than 0.1 %, at 5000 steps, or when the priced bound proves that
//! nothing below `UB` is left.
//!
//! # Heuristic phase
//! From the best multipliers `u*`, 250 more subgradient steps with a constant `λ = 0.02`
//! (no halving, so the multipliers keep moving near `u*`; AC-CFT, the C++ implementation
//! at github.com/c4v4/cft, also keeps the step size fixed in this phase), each followed by
//! the greedy on the core with the CFT scores of [`super::greedy`]
//! (`γ_j = c_j − Σ_{i∈I_j short} u_i`; `γ_j/μ_j` if `γ_j > 0`, else `γ_j μ_j`), plus the
//! fixed columns. Redundant columns are then removed as in CFT: the
//! most expensive first while more than 12 are redundant, then the best subset of the rest
//! by enumeration ([`super::greedy::remove_redundant_best`]). The cheapest cover is kept.
//!
//! # Column fixing and the three-phase loop
//! Fix to 1 every core column with `c̃_j(u*) < 0` that no other such column overlaps on a
//! short row (it is in every Lagrangian solution near `u*`), then the first
//! `max(1, ⌊m/200⌋)` columns the greedy with `u*` picks (`m` = rows of the whole problem,
//! as in AC-CFT; with `m̄`, the rows still short, a refinement round on a residual of
//! fewer than 200 short rows fixed one greedy column per iteration). Repeat subgradient
//! (from `u*` perturbed by a factor uniform in `[0.9, 1.1]`, seeded), heuristic, fixing,
//! until the fixed columns cover everything or the bound shows the residual cannot beat
//! the best.
//!
//! # Refinement
//! With the best cover `S*` and the root multipliers `u*`, score each `j ∈ S*` by
//! `δ_j = max(c̃_j, 0) + Σ_{i∈I_j} u*_i (cov_i − r_i)/cov_i` (`cov_i = |S* ∩ J_i|`: what
//! the column pays beyond its Lagrangian share), fix the columns of smallest `δ_j` until a
//! fraction `π` of the rows is covered, and run the three-phase loop on the rest. `π`
//! starts at 0.3, is reset to 0.3 when the best cover improves and grows by 10 %
//! otherwise; a refinement cycle ends when `π ≥ 1` (nothing is left free). While time
//! remains, up to 6 cycles run, each from the root multipliers perturbed by a factor
//! uniform in `[0.7, 1.3]`; the search stops early when the root bound proves the cover
//! optimal.
//!
//! All random choices come from a ChaCha8 stream seeded with the method's seed; the
//! results are deterministic unless the time limit cuts the search.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::greedy::{remove_redundant_best, PartialCover};
use super::residual::{proves, Residual};
use super::SetCoverInstance;

/// Core columns per short row.
const CORE_PER_ROW: usize = 5;
/// Columns taken by the reduced-cost threshold: at most this many per short row.
const CORE_CAP_PER_ROW: usize = 5;
/// Core threshold on `c̃_j`, relative to the smallest positive cost.
const CORE_THRESHOLD: f64 = 0.1;
/// Initial step factor of a cold subgradient phase (from the `c_j/|I_j|` multipliers).
const LAMBDA_COLD: f64 = 2.0;
/// Initial step factor of a warm phase (from near-optimal multipliers).
const LAMBDA_WARM: f64 = 0.25;
/// Constant step factor of the heuristic phase (no halving: the greedy should see
/// multipliers that keep moving around `u*`, as in AC-CFT's heuristic phase).
const LAMBDA_HEURISTIC: f64 = 0.02;
/// Steps without a better `L` before `λ` is halved.
const HALVE_AFTER: u32 = 30;
/// A phase ends when `λ` falls below this.
const LAMBDA_MIN: f64 = 0.005;
/// Steps between progress checks of the subgradient phase.
const PROGRESS_WINDOW: u64 = 300;
/// Relative bound improvement per progress window below which the phase stops.
const MIN_PROGRESS: f64 = 1e-3;
/// Step cap of one subgradient phase.
const MAX_STEPS: u64 = 5000;
/// Subgradient steps (each with a greedy) of the heuristic phase.
const HEURISTIC_STEPS: u64 = 250;
/// Initial (and reset) refinement fraction `π`.
const PI0: f64 = 0.3;
/// Growth of `π` after a refinement round without improvement.
const PI_GROWTH: f64 = 1.1;
/// Refinement cycles (each from freshly perturbed root multipliers) while time remains.
const REFINEMENT_CYCLES: u32 = 6;

/// What [`solve`] found.
pub(crate) struct Outcome {
    /// Best cover (sorted).
    pub best: Vec<u32>,
    /// Its cost.
    pub best_cost: f64,
    /// Certified lower bound `L(u)` of the full problem.
    pub lower_bound: f64,
    /// Multipliers of the root subgradient phase.
    pub u: Vec<f64>,
    /// Cost after the first three-phase run (before refinement).
    pub three_phase_cost: f64,
    /// Seconds of that run.
    pub three_phase_s: f64,
    /// Refinement rounds run.
    pub rounds: u32,
    /// Subgradient steps taken.
    pub steps: u64,
}

/// The search state shared by all phases: instance, incumbent, clock, random stream.
struct Search<'a> {
    inst: &'a SetCoverInstance,
    req: &'a [u32],
    deadline: Instant,
    best: Vec<u32>,
    best_cost: f64,
    steps: u64,
    rng: ChaCha8Rng,
    /// Smallest positive cost (1 if none).
    c_min: f64,
}

impl Search<'_> {
    fn timed_out(&self) -> bool {
        Instant::now() >= self.deadline
    }

    /// Prunes `cols` and keeps it if it is the cheapest cover so far.
    fn offer(&mut self, mut cols: Vec<u32>) {
        remove_redundant_best(self.inst, self.req, &mut cols);
        let c = self.inst.cost_of(&cols);
        if c < self.best_cost - 1e-9 {
            self.best_cost = c;
            self.best = cols;
        }
    }

    /// Whether the residual bound `lb` (plus the fixed cost) shows `res` cannot beat the best.
    fn pruned(&self, lb: f64, res: &Residual) -> bool {
        proves(self.inst, lb + res.fixed_cost, self.best_cost)
    }

    /// Upper bound of the residual problem for the step size.
    fn ub(&self, res: &Residual) -> f64 {
        self.best_cost - res.fixed_cost
    }
}

/// A core problem: some free columns over all rows.
struct Core {
    /// Core column `k` is column `map[k]` of the instance.
    map: Vec<u32>,
    inst: SetCoverInstance,
}

/// Prices at `u`: the full `L(u)` of the residual and the new core.
fn price(s: &Search, res: &Residual, u: &[f64]) -> (Core, f64) {
    let inst = s.inst;
    let red: Vec<f64> = inst
        .cols()
        .iter()
        .zip(inst.costs())
        .map(|(col, &c)| c - col.iter().map(|&i| u[i as usize]).sum::<f64>())
        .collect();
    let mut l: f64 = res.req.iter().zip(u).map(|(&r, &ui)| r as f64 * ui).sum();
    l += (0..inst.n_cols())
        .filter(|&j| res.free[j])
        .map(|j| red[j].min(0.0))
        .sum::<f64>();
    let short = res.req.iter().filter(|&&r| r > 0).count();
    let by_red = |a: &u32, b: &u32| red[*a as usize].total_cmp(&red[*b as usize]).then(a.cmp(b));
    let mut chosen = vec![false; inst.n_cols()];
    let mut cand: Vec<u32> = (0..inst.n_cols() as u32)
        .filter(|&j| res.free[j as usize] && red[j as usize] < CORE_THRESHOLD * s.c_min)
        .filter(|&j| {
            inst.cols()[j as usize]
                .iter()
                .any(|&i| res.req[i as usize] > 0)
        })
        .collect();
    let cap = CORE_CAP_PER_ROW * short;
    if cand.len() > cap {
        cand.select_nth_unstable_by(cap, by_red);
        cand.truncate(cap);
    }
    for &j in &cand {
        chosen[j as usize] = true;
    }
    // The `keep` smallest (c̃_j, j) of each short row, by insertion into a short sorted list.
    let mut top: Vec<(f64, u32)> = Vec::new();
    for (i, row) in inst.rows().iter().enumerate() {
        let r = res.req[i] as usize;
        if r == 0 {
            continue;
        }
        let keep = CORE_PER_ROW.max(r);
        top.clear();
        for &j in row {
            if !res.free[j as usize] {
                continue;
            }
            let e = (red[j as usize], j);
            let less = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
            if top.len() == keep {
                if less(&e, &top[keep - 1]).is_ge() {
                    continue;
                }
                top.pop();
            }
            let pos = top.partition_point(|x| less(x, &e).is_lt());
            top.insert(pos, e);
        }
        for &(_, j) in &top {
            chosen[j as usize] = true;
        }
    }
    let map: Vec<u32> = (0..inst.n_cols() as u32)
        .filter(|&j| chosen[j as usize])
        .collect();
    let core = Core {
        inst: inst.sub_instance(&map),
        map,
    };
    (core, l)
}

/// `L_core(u)`; fills `red` with the core's reduced costs.
fn core_value(core: &Core, req: &[u32], u: &[f64], red: &mut Vec<f64>) -> f64 {
    red.clear();
    red.extend(
        core.inst
            .cols()
            .iter()
            .zip(core.inst.costs())
            .map(|(col, &c)| c - col.iter().map(|&i| u[i as usize]).sum::<f64>()),
    );
    let l: f64 = req.iter().zip(u).map(|(&r, &ui)| r as f64 * ui).sum();
    l + red.iter().map(|&c| c.min(0.0)).sum::<f64>()
}

/// One subgradient step at `u` (core value `l`, reduced costs `red`) towards `target`.
/// Returns false when the subgradient vanishes (`u` solves the core's relaxation).
fn step(
    core: &Core,
    req: &[u32],
    u: &mut [f64],
    red: &[f64],
    l: f64,
    target: f64,
    lambda: f64,
) -> bool {
    let mut g: Vec<f64> = req.iter().map(|&r| r as f64).collect();
    for (col, &c) in core.inst.cols().iter().zip(red) {
        if c < 0.0 {
            for &i in col {
                g[i as usize] -= 1.0;
            }
        }
    }
    let mut norm2 = 0.0;
    for ((gi, &r), &ui) in g.iter_mut().zip(req).zip(u.iter()) {
        if r == 0 || (ui <= 0.0 && *gi < 0.0) {
            *gi = 0.0;
        }
        norm2 += *gi * *gi;
    }
    if norm2 == 0.0 {
        return false;
    }
    let t = lambda * (target - l).max(1e-9 * target.abs().max(1.0)) / norm2;
    for (ui, gi) in u.iter_mut().zip(&g) {
        *ui = (*ui + t * gi).max(0.0);
    }
    true
}

/// `λ` control (Held–Karp / Beasley): halve `λ` after [`HALVE_AFTER`] steps without a
/// better `L`.
struct StepControl {
    lambda: f64,
    best: f64,
    since: u32,
}

impl StepControl {
    fn new(lambda: f64) -> Self {
        Self {
            lambda,
            best: f64::NEG_INFINITY,
            since: 0,
        }
    }

    fn record(&mut self, l: f64) {
        if l > self.best + 1e-12 {
            self.best = l;
            self.since = 0;
        } else {
            self.since += 1;
            if self.since >= HALVE_AFTER {
                self.lambda /= 2.0;
                self.since = 0;
            }
        }
    }
}

/// Subgradient phase on the core with pricing. Returns the best multipliers and the best
/// priced (certified) residual bound; `core` ends priced at those multipliers.
fn subgradient_phase(
    s: &mut Search,
    res: &Residual,
    core: &mut Core,
    mut u: Vec<f64>,
    lambda0: f64,
) -> (Vec<f64>, f64) {
    let m_short = res.req.iter().filter(|&&r| r > 0).count();
    let t_max = 1000.min((m_short / 3).max(10)) as u64;
    let mut period: u64 = 10;
    let mut next_price = period;
    let mut ctl = StepControl::new(lambda0);
    let mut red = Vec::new();
    let (mut best_l, mut best_u) = (f64::NEG_INFINITY, u.clone());
    let mut best_priced = f64::NEG_INFINITY;
    let mut window_start = f64::NEG_INFINITY;
    let mut last_price = 0;
    for it in 1..=MAX_STEPS {
        if s.timed_out() {
            break;
        }
        s.steps += 1;
        let mut l = core_value(core, &res.req, &u, &mut red);
        if l > best_l {
            best_l = l;
            best_u.clone_from(&u);
        }
        ctl.record(l);
        let ub = s.ub(res);
        let stalled = ctl.lambda < LAMBDA_MIN
            || (it % PROGRESS_WINDOW == 0
                && best_l - window_start < MIN_PROGRESS * best_l.abs().max(1e-9));
        if it % PROGRESS_WINDOW == 0 {
            window_start = best_l;
        }
        // Price when due, when stalled, and once when the core bound reaches the cover.
        if it >= next_price || stalled || (l >= ub - 1e-9 && it >= last_price + 10) {
            let (priced, lf) = price(s, res, &u);
            *core = priced;
            last_price = it;
            best_priced = best_priced.max(lf);
            if s.pruned(best_priced, res) || stalled {
                break;
            }
            let delta = (l - lf) / ub.abs().max(1e-9);
            period = if delta <= 1e-6 {
                period * 10
            } else if delta <= 0.02 {
                period * 5
            } else if delta <= 0.2 {
                period * 2
            } else {
                10
            }
            .min(t_max);
            next_price = it + period;
            l = core_value(core, &res.req, &u, &mut red);
        }
        if !step(core, &res.req, &mut u, &red, l, ub, ctl.lambda) {
            break;
        }
    }
    let (priced, lf) = price(s, res, &best_u);
    *core = priced;
    (best_u, best_priced.max(lf))
}

/// The greedy on the core with multipliers `u`, plus the fixed columns, offered as a cover.
fn core_greedy(s: &mut Search, res: &Residual, core: &Core, u: &[f64]) {
    let mut pc = PartialCover::new(&core.inst, &res.req);
    pc.complete(&core.inst, &res.req, Some(u), None);
    let mut cols = res.fixed.clone();
    cols.extend(pc.columns().into_iter().map(|k| core.map[k as usize]));
    s.offer(cols);
}

/// Heuristic phase: subgradient steps from `u_star`, a greedy at each.
fn heuristic_phase(s: &mut Search, res: &Residual, core: &Core, u_star: &[f64]) {
    let mut u = u_star.to_vec();
    let mut red = Vec::new();
    for _ in 0..HEURISTIC_STEPS {
        if s.timed_out() {
            return;
        }
        s.steps += 1;
        let l = core_value(core, &res.req, &u, &mut red);
        core_greedy(s, res, core, &u);
        let ub = s.ub(res);
        if !step(core, &res.req, &mut u, &red, l, ub, LAMBDA_HEURISTIC) {
            return;
        }
    }
}

/// Column fixing: the isolated negative-reduced-cost columns, then the greedy's first picks.
fn fix_columns(s: &Search, res: &mut Residual, core: &Core, u_star: &[f64]) {
    let mut red = Vec::new();
    core_value(core, &res.req, u_star, &mut red);
    let mut q_count = vec![0u32; s.inst.n_rows()];
    for (col, &c) in core.inst.cols().iter().zip(&red) {
        if c < 0.0 {
            for &i in col {
                q_count[i as usize] += 1;
            }
        }
    }
    let isolated: Vec<u32> = (0..core.map.len())
        .filter(|&k| red[k] < 0.0)
        .filter(|&k| {
            let rows = &core.inst.cols()[k];
            rows.iter().any(|&i| res.req[i as usize] > 0)
                && rows.iter().all(|&i| {
                    res.req[i as usize] == 0 || q_count[i as usize] <= res.req[i as usize]
                })
        })
        .map(|k| core.map[k])
        .collect();
    for j in isolated {
        res.fix(s.inst, j);
    }
    if res.done() {
        return;
    }
    let m_all = s.req.iter().filter(|&&r| r > 0).count();
    let mut pc = PartialCover::new(&core.inst, &res.req);
    let picks = pc.first_picks(&core.inst, &res.req, u_star, (m_all / 200).max(1));
    for k in picks {
        res.fix(s.inst, core.map[k as usize]);
    }
}

/// The three-phase loop on the residual problem `res`, starting from multipliers `u0`.
/// Returns the multipliers and certified residual bound of its first subgradient phase.
fn three_phase(s: &mut Search, mut res: Residual, u0: &[f64], lambda0: f64) -> (Vec<f64>, f64) {
    let (mut core, _) = price(s, &res, u0);
    let mut u = u0.to_vec();
    let mut first: Option<(Vec<f64>, f64)> = None;
    loop {
        if res.done() {
            s.offer(res.fixed.clone());
            break;
        }
        if first.is_some() {
            for ui in &mut u {
                *ui *= s.rng.random_range(0.9..=1.1);
            }
        }
        for (ui, &r) in u.iter_mut().zip(&res.req) {
            if r == 0 {
                *ui = 0.0;
            }
        }
        let lambda = if first.is_none() {
            lambda0
        } else {
            LAMBDA_WARM
        };
        let (u_star, lb) = subgradient_phase(s, &res, &mut core, u, lambda);
        if first.is_none() {
            first = Some((u_star.clone(), lb));
        }
        if s.pruned(lb, &res) || s.timed_out() {
            break;
        }
        heuristic_phase(s, &res, &core, &u_star);
        if s.timed_out() {
            break;
        }
        fix_columns(s, &mut res, &core, &u_star);
        if !res.done() {
            core = price(s, &res, &u_star).0;
        }
        u = u_star;
    }
    first.unwrap_or_else(|| (u0.to_vec(), f64::NEG_INFINITY))
}

/// The usual first multipliers: `u_i = min_{j∈J_i} c_j/|I_j|`.
fn initial_multipliers(inst: &SetCoverInstance, req: &[u32]) -> Vec<f64> {
    (0..inst.n_rows())
        .map(|i| {
            if req[i] == 0 {
                return 0.0;
            }
            inst.rows()[i]
                .iter()
                .map(|&j| inst.costs()[j as usize] / inst.cols()[j as usize].len() as f64)
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Refinement fixing: the best cover's columns of smallest `δ_j` until a fraction `pi` of
/// the rows is covered.
fn refinement_residual(s: &Search, u: &[f64], pi: f64) -> Residual {
    let inst = s.inst;
    let mut cov = vec![0u32; inst.n_rows()];
    for &j in &s.best {
        for &i in &inst.cols()[j as usize] {
            cov[i as usize] += 1;
        }
    }
    let delta = |j: u32| -> f64 {
        let col = &inst.cols()[j as usize];
        let red = inst.costs()[j as usize] - col.iter().map(|&i| u[i as usize]).sum::<f64>();
        red.max(0.0)
            + col
                .iter()
                .map(|&i| i as usize)
                .filter(|&i| s.req[i] > 0)
                .map(|i| u[i] * (cov[i] - s.req[i].min(cov[i])) as f64 / cov[i] as f64)
                .sum::<f64>()
    };
    let mut order: Vec<(f64, u32)> = s.best.iter().map(|&j| (delta(j), j)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let rows_needed = s.req.iter().filter(|&&r| r > 0).count();
    let target = (pi * rows_needed as f64).ceil() as usize;
    let mut res = Residual::root(inst, s.req, None);
    let mut covered = 0;
    for (_, j) in order {
        if covered >= target {
            break;
        }
        for &i in &inst.cols()[j as usize] {
            if res.req[i as usize] == 1 && s.req[i as usize] > 0 {
                covered += 1;
            }
        }
        res.fix(inst, j);
    }
    res
}

/// One refinement cycle from multipliers `u` (see the module docs); `lb` is the root
/// bound. Returns the rounds run.
fn refine(s: &mut Search, u: &[f64], lb: f64) -> u32 {
    let mut rounds = 0;
    let mut pi = PI0;
    while pi < 1.0 && !s.timed_out() && !proves(s.inst, lb, s.best_cost) {
        let res = refinement_residual(s, u, pi);
        if res.done() {
            break;
        }
        let before = s.best_cost;
        three_phase(s, res, u, LAMBDA_WARM);
        rounds += 1;
        pi = if s.best_cost < before - 1e-9 {
            PI0
        } else {
            pi * PI_GROWTH
        };
    }
    rounds
}

/// CFT from the cover `init`: three-phase on the whole problem, then refinement.
pub(crate) fn solve(
    inst: &SetCoverInstance,
    req: &[u32],
    init: Vec<u32>,
    seed: u64,
    deadline: Instant,
) -> Outcome {
    let c_min = inst
        .costs()
        .iter()
        .copied()
        .filter(|&c| c > 0.0)
        .fold(f64::INFINITY, f64::min);
    let best_cost = inst.cost_of(&init);
    let mut s = Search {
        inst,
        req,
        deadline,
        best: init,
        best_cost,
        steps: 0,
        rng: ChaCha8Rng::seed_from_u64(seed ^ 0xcf7_5eed),
        c_min: if c_min.is_finite() { c_min } else { 1.0 },
    };
    let t0 = Instant::now();
    let u0 = initial_multipliers(inst, req);
    let (u_root, lb) = three_phase(&mut s, Residual::root(inst, req, None), &u0, LAMBDA_COLD);
    let three_phase_cost = s.best_cost;
    let three_phase_s = t0.elapsed().as_secs_f64();
    let mut rounds = 0;
    let mut u_ref = u_root.clone();
    for cycle in 0..REFINEMENT_CYCLES {
        if cycle > 0 {
            // A new cycle: the same refinement from perturbed root multipliers.
            for (u, &ur) in u_ref.iter_mut().zip(&u_root) {
                *u = ur * s.rng.random_range(0.7..=1.3);
            }
        }
        rounds += refine(&mut s, &u_ref, lb);
        if s.timed_out() || proves(inst, lb, s.best_cost) {
            break;
        }
    }
    s.best.sort_unstable();
    Outcome {
        best: s.best,
        best_cost: s.best_cost,
        lower_bound: lb,
        u: u_root,
        three_phase_cost,
        three_phase_s,
        rounds,
        steps: s.steps,
    }
}
