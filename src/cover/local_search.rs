//! Row-weighting local search (the shared polish of `sip` and `lagrangian`).
//!
//! This is RWLS (Gao, Weise, Li 2015, "An efficient local search heuristic with row
//! weighting for the unicost set covering problem"), generalised to costs and to
//! multicover requirements `r_i`:
//!
//! * Keep a (possibly infeasible) column set `S` and row weights `w_i ≥ 1`. The weighted
//!   deficit is `F(S) = Σ_i w_i · max(0, r_i − cov_i(S))`.
//! * `score_j` is the decrease of `F` when column `j` changes state: for `j ∉ S`,
//!   `Σ_{i∈j, cov_i<r_i} w_i`; for `j ∈ S`, `−Σ_{i∈j, cov_i≤r_i} w_i`.
//! * Whenever `S` is a cover cheaper than the best, record it, then drop the column with the
//!   best `score/cost` so that the search continues strictly below the best cost.
//! * Each step removes the column of `S` with the best `score/cost` (not the one just
//!   added: tabu), picks a random short row, adds the best `score/cost` column covering it
//!   among those allowed by *configuration checking* (a column removed from `S` may re-enter
//!   only after one of its neighbours changed state), then removes further columns while the
//!   cost is not below the best. Ties go to the column unchanged for longest.
//! * The weight of every short row grows by 1, which makes persistently uncovered rows
//!   expensive and drives the search out of local optima.
//!
//! All choices are deterministic given the seed (a ChaCha8 stream picks the short row).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::SetCoverInstance;

const NONE: u32 = u32::MAX;

/// Budget of one local-search run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Budget {
    /// Maximum number of swap steps.
    pub max_steps: u64,
    /// Stop after this many steps without improving the best cover.
    pub max_stall: u64,
    /// Wall-clock safety net.
    pub deadline: Instant,
}

struct State<'a> {
    inst: &'a SetCoverInstance,
    req: &'a [u32],
    in_s: Vec<bool>,
    cov: Vec<u32>,
    w: Vec<f64>,
    score: Vec<f64>,
    time: Vec<u64>,
    can_add: Vec<bool>,
    /// Short rows (cov < req) and each row's position in that list.
    short: Vec<u32>,
    short_pos: Vec<u32>,
    sol: Vec<u32>,
    sol_pos: Vec<u32>,
    cost: f64,
}

impl<'a> State<'a> {
    fn new(inst: &'a SetCoverInstance, req: &'a [u32], w0: Option<&[f64]>) -> Self {
        let n = inst.n_cols();
        let m = inst.n_rows();
        let mut st = Self {
            inst,
            req,
            in_s: vec![false; n],
            cov: vec![0; m],
            w: vec![1.0; m],
            score: vec![0.0; n],
            time: vec![0; n],
            can_add: vec![true; n],
            short: Vec::new(),
            short_pos: vec![NONE; m],
            sol: Vec::new(),
            sol_pos: vec![NONE; n],
            cost: 0.0,
        };
        for (i, &r) in req.iter().enumerate() {
            if r > 0 {
                st.push_short(i);
            }
        }
        if let Some(w0) = w0 {
            st.w.copy_from_slice(w0);
        }
        for j in 0..n {
            st.score[j] = st.gain(j);
        }
        st
    }

    fn push_short(&mut self, i: usize) {
        self.short_pos[i] = self.short.len() as u32;
        self.short.push(i as u32);
    }

    fn pop_short(&mut self, i: usize) {
        let p = self.short_pos[i] as usize;
        let last = self.short.pop().unwrap_or(NONE); // list holds i, so it is non-empty
        if last as usize != i {
            self.short[p] = last;
            self.short_pos[last as usize] = p as u32;
        }
        self.short_pos[i] = NONE;
    }

    fn add(&mut self, j: usize, step: u64) {
        let inst = self.inst;
        self.in_s[j] = true;
        self.sol_pos[j] = self.sol.len() as u32;
        self.sol.push(j as u32);
        self.cost += inst.costs()[j];
        self.time[j] = step;
        for &i in &inst.cols()[j] {
            let i = i as usize;
            let r = self.req[i];
            let old = self.cov[i];
            self.cov[i] = old + 1;
            let wi = self.w[i];
            if r == 0 {
                continue;
            }
            if old + 1 == r {
                // Row becomes covered: outsiders stop gaining it.
                self.pop_short(i);
                for &l in &inst.rows()[i] {
                    let l = l as usize;
                    if !self.in_s[l] {
                        self.score[l] -= wi;
                    }
                    self.can_add[l] = true;
                }
            } else if old == r {
                // Row gets a spare: members stop losing it.
                for &l in &inst.rows()[i] {
                    let l = l as usize;
                    if self.in_s[l] && l != j {
                        self.score[l] += wi;
                    }
                    self.can_add[l] = true;
                }
            }
        }
        self.score[j] = -self.loss(j);
    }

    fn remove(&mut self, j: usize, step: u64) {
        let inst = self.inst;
        self.in_s[j] = false;
        let p = self.sol_pos[j] as usize;
        let last = self.sol.pop().unwrap_or(NONE); // j is in sol, so it is non-empty
        if last as usize != j {
            self.sol[p] = last;
            self.sol_pos[last as usize] = p as u32;
        }
        self.sol_pos[j] = NONE;
        self.cost -= inst.costs()[j];
        self.time[j] = step;
        for &i in &inst.cols()[j] {
            let i = i as usize;
            let r = self.req[i];
            let old = self.cov[i];
            self.cov[i] = old - 1;
            let wi = self.w[i];
            if r == 0 {
                continue;
            }
            if old == r + 1 {
                for &l in &inst.rows()[i] {
                    let l = l as usize;
                    if self.in_s[l] {
                        self.score[l] -= wi;
                    }
                    self.can_add[l] = true;
                }
            } else if old == r {
                self.push_short(i);
                for &l in &inst.rows()[i] {
                    let l = l as usize;
                    if !self.in_s[l] {
                        self.score[l] += wi;
                    }
                    self.can_add[l] = true;
                }
            }
        }
        self.score[j] = self.gain(j);
        self.can_add[j] = false;
    }

    fn loss(&self, j: usize) -> f64 {
        self.inst.cols()[j]
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| self.req[i] > 0 && self.cov[i] <= self.req[i])
            .map(|i| self.w[i])
            .sum()
    }

    fn gain(&self, j: usize) -> f64 {
        self.inst.cols()[j]
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| self.cov[i] < self.req[i])
            .map(|i| self.w[i])
            .sum()
    }

    fn ratio(&self, j: usize) -> f64 {
        self.score[j] / self.inst.costs()[j].max(1e-9)
    }

    /// Of columns `j` and `b`, the one with the higher score/cost; ties: older
    /// first, then the lower index.
    fn better(&self, j: usize, b: usize) -> usize {
        let (rj, rb) = (self.ratio(j), self.ratio(b));
        if rj > rb || (rj == rb && (self.time[j], j) < (self.time[b], b)) {
            j
        } else {
            b
        }
    }

    /// Member with the best score/cost, excluding `tabu`; ties: older first, then index.
    fn pick_remove(&self, tabu: u32) -> Option<usize> {
        let mut best: Option<usize> = None;
        for &j in &self.sol {
            if j == tabu {
                continue;
            }
            let j = j as usize;
            best = Some(best.map_or(j, |b| self.better(j, b)));
        }
        best
    }

    fn pick_add(&self, row: usize, allowed: Option<&[bool]>, respect_cc: bool) -> Option<usize> {
        let mut best: Option<usize> = None;
        for &j in &self.inst.rows()[row] {
            let j = j as usize;
            if self.in_s[j] || (respect_cc && !self.can_add[j]) || allowed.is_some_and(|a| !a[j]) {
                continue;
            }
            best = Some(best.map_or(j, |b| self.better(j, b)));
        }
        best
    }

    fn bump_weights(&mut self) {
        let inst = self.inst;
        for idx in 0..self.short.len() {
            let i = self.short[idx] as usize;
            self.w[i] += 1.0;
            for &l in &inst.rows()[i] {
                let l = l as usize;
                if self.in_s[l] {
                    self.score[l] -= 1.0;
                } else {
                    self.score[l] += 1.0;
                }
            }
        }
    }
}

/// Runs the local search from the cover `init` and returns the best cover found (never
/// worse than `init`) and the number of steps taken. `allowed` restricts the columns that
/// may enter (columns of `init` are always allowed).
pub(crate) fn rwls(
    inst: &SetCoverInstance,
    req: &[u32],
    init: &[u32],
    allowed: Option<&[bool]>,
    w0: Option<&[f64]>,
    seed: u64,
    budget: Budget,
) -> (Vec<u32>, u64) {
    let mut st = State::new(inst, req, w0);
    for &j in init {
        if !st.in_s[j as usize] {
            st.add(j as usize, 0);
        }
    }
    let mut best: Vec<u32> = init.to_vec();
    let mut best_cost = inst.cost_of(init);
    if !st.short.is_empty() {
        // Not a cover: nothing sound to improve on.
        return (best, 0);
    }
    let eps = 1e-9;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_c0de_5ca9_1a11);
    let mut step: u64 = 0;
    let mut last_improve: u64 = 0;
    let mut tabu = NONE;
    loop {
        while st.short.is_empty() {
            if st.cost < best_cost - eps {
                best_cost = st.cost;
                best.clone_from(&st.sol);
                last_improve = step;
            }
            match st.pick_remove(NONE) {
                Some(j) => st.remove(j, step),
                None => return finish(best, step),
            }
        }
        if step >= budget.max_steps
            || step - last_improve >= budget.max_stall
            || (step.is_multiple_of(256) && Instant::now() >= budget.deadline)
        {
            break;
        }
        step += 1;
        if let Some(j) = st.pick_remove(tabu) {
            st.remove(j, step);
        }
        if st.short.is_empty() {
            continue;
        }
        let r = st.short[rng.random_range(0..st.short.len())] as usize;
        let j = st
            .pick_add(r, allowed, true)
            .or_else(|| st.pick_add(r, allowed, false))
            .or_else(|| st.pick_add(r, None, false));
        if let Some(j) = j {
            st.add(j, step);
            tabu = j as u32;
        }
        while st.cost >= best_cost - eps && !st.short.is_empty() {
            match st.pick_remove(tabu).or_else(|| st.pick_remove(NONE)) {
                Some(j) => st.remove(j, step),
                None => break,
            }
        }
        st.bump_weights();
    }
    finish(best, step)
}

fn finish(mut best: Vec<u32>, steps: u64) -> (Vec<u32>, u64) {
    best.sort_unstable();
    (best, steps)
}
