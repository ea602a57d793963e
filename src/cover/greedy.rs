//! Lazy greedy covering and redundancy removal.
//!
//! # Greedy (Chvátal 1979)
//! Repeatedly take the column with the smallest price per newly covered row,
//! `σ_j = c_j / μ_j`, where `μ_j` counts the rows of column `j` still short of their
//! requirement `r_i`, until every row is covered `r_i` times. `μ_j` only shrinks as columns
//! are taken, so `σ_j` only grows: a priority queue keyed by a stale `σ_j` is a valid lower
//! bound, and a popped column whose re-evaluated key is still ≤ the next key is the true
//! minimum ("lazy evaluation"). Cost is `O(nnz log n)` instead of `O(n)` per pick.
//!
//! The same routine serves the Lagrangian heuristic with Caprara–Fischetti–Toth scores:
//! given multipliers `u ≥ 0`, `γ_j = c_j − Σ_{i∈j short} u_i` and
//! `σ_j = γ_j / μ_j` if `γ_j > 0`, else `γ_j · μ_j`. Covering rows makes `γ_j` grow and
//! `μ_j` shrink, so this `σ_j` is non-decreasing too and lazy evaluation stays exact.
//! With `u = 0` it is the plain greedy. `μ_j` and `Σ_{i∈j short} u_i` are kept per column
//! and updated once per row when the row gets covered (over that row's columns), so
//! re-evaluating a popped column costs O(1).
//!
//! # Redundancy removal
//! A chosen column is redundant if every one of its rows is covered more than `r_i` times.
//! Columns are tried in decreasing cost (ties: higher index first) and dropped while
//! redundant, which leaves a cover in which no single column can be removed.
//!
//! [`remove_redundant_best`] is Caprara–Fischetti–Toth's version (1999; also AC-CFT's
//! `heuristic_removal` + `enumeration_removal`, github.com/c4v4/cft): while more
//! than [`ENUM_MAX`] columns are redundant, the most expensive one is dropped; then the
//! subset of the remaining redundant columns of largest total cost whose removal keeps the
//! cover is found by enumeration (depth first, most expensive first, pruned by the cost
//! still removable).

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use super::{RawSolution, SetCoverInstance, Stage};

/// Plain greedy + redundancy removal.
pub(crate) fn solve(inst: &SetCoverInstance, req: &[u32]) -> RawSolution {
    let t0 = std::time::Instant::now();
    let mut cover = PartialCover::new(inst, req);
    let picks = cover.complete(inst, req, None, None);
    let mut cols = cover.columns();
    remove_redundant(inst, req, &mut cols);
    RawSolution {
        stages: vec![Stage {
            name: "greedy+prune".into(),
            value: inst.cost_of(&cols),
            elapsed_s: t0.elapsed().as_secs_f64(),
        }],
        columns: cols,
        lower_bound: None,
        optimal: false,
        iterations: picks,
    }
}

/// Greedy cover of `inst` (plain prices), pruned. Convenience for the other methods.
pub(crate) fn greedy_cover(inst: &SetCoverInstance, req: &[u32]) -> Vec<u32> {
    let mut cover = PartialCover::new(inst, req);
    cover.complete(inst, req, None, None);
    let mut cols = cover.columns();
    remove_redundant(inst, req, &mut cols);
    cols
}

/// A set of chosen columns with the coverage count of every row.
pub(crate) struct PartialCover {
    pub chosen: Vec<bool>,
    pub cov: Vec<u32>,
}

#[derive(PartialEq)]
struct Key(f64, u32);
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Key {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

impl PartialCover {
    /// Nothing chosen.
    pub fn new(inst: &SetCoverInstance, _req: &[u32]) -> Self {
        Self {
            chosen: vec![false; inst.n_cols()],
            cov: vec![0; inst.n_rows()],
        }
    }

    /// Adds column `j` (no-op if already chosen).
    pub fn add(&mut self, inst: &SetCoverInstance, j: u32) {
        if !self.chosen[j as usize] {
            self.chosen[j as usize] = true;
            for &i in &inst.cols()[j as usize] {
                self.cov[i as usize] += 1;
            }
        }
    }

    /// Chosen columns, ascending.
    pub fn columns(&self) -> Vec<u32> {
        (0..self.chosen.len() as u32)
            .filter(|&j| self.chosen[j as usize])
            .collect()
    }

    /// Completes the cover greedily. `u`: optional row multipliers for the
    /// Caprara–Fischetti–Toth score; `allowed`: optional column mask (columns outside it
    /// are used only when a row cannot be covered otherwise). Returns the number of picks.
    pub fn complete(
        &mut self,
        inst: &SetCoverInstance,
        req: &[u32],
        u: Option<&[f64]>,
        allowed: Option<&[bool]>,
    ) -> u64 {
        let mut picks = self
            .complete_masked(inst, req, u, allowed, usize::MAX)
            .len();
        if allowed.is_some() {
            // Rows the mask cannot cover: fall back to all columns.
            picks += self.complete_masked(inst, req, u, None, usize::MAX).len();
        }
        picks as u64
    }

    /// The first `limit` columns the greedy with multipliers `u` would pick, in the order
    /// it picks them (they are added to the cover).
    pub fn first_picks(
        &mut self,
        inst: &SetCoverInstance,
        req: &[u32],
        u: &[f64],
        limit: usize,
    ) -> Vec<u32> {
        self.complete_masked(inst, req, Some(u), None, limit)
    }

    fn complete_masked(
        &mut self,
        inst: &SetCoverInstance,
        req: &[u32],
        u: Option<&[f64]>,
        allowed: Option<&[bool]>,
        limit: usize,
    ) -> Vec<u32> {
        // `mu[j]` rows of `j` still short, `su[j]` their multipliers: kept up to date as
        // rows get covered (each row once), so a column's score costs O(1).
        let n = inst.n_cols();
        let mut mu = vec![0u32; n];
        let mut su = vec![0.0f64; n];
        for (i, cols) in inst.rows().iter().enumerate() {
            if self.cov[i] < req[i] {
                let ui = u.map_or(0.0, |u| u[i]);
                for &j in cols {
                    mu[j as usize] += 1;
                    su[j as usize] += ui;
                }
            }
        }
        let score = |mu: &[u32], su: &[f64], j: usize| -> Option<f64> {
            if mu[j] == 0 {
                return None;
            }
            let gamma = inst.costs()[j] - su[j];
            Some(if gamma > 0.0 {
                gamma / mu[j] as f64
            } else {
                gamma * mu[j] as f64
            })
        };
        let mut heap: BinaryHeap<Reverse<Key>> = (0..n)
            .filter(|&j| !self.chosen[j] && allowed.is_none_or(|a| a[j]))
            .filter_map(|j| score(&mu, &su, j).map(|s| Reverse(Key(s, j as u32))))
            .collect();
        let mut picks = Vec::new();
        while picks.len() < limit {
            let Some(Reverse(Key(_, j))) = heap.pop() else {
                break;
            };
            let Some(s) = score(&mu, &su, j as usize) else {
                continue;
            };
            let still_best = heap
                .peek()
                .is_none_or(|Reverse(top)| Key(s, j).cmp(top) != Ordering::Greater);
            if still_best {
                self.chosen[j as usize] = true;
                for &i in &inst.cols()[j as usize] {
                    let i = i as usize;
                    self.cov[i] += 1;
                    if self.cov[i] == req[i] {
                        let ui = u.map_or(0.0, |u| u[i]);
                        for &l in &inst.rows()[i] {
                            mu[l as usize] -= 1;
                            su[l as usize] -= ui;
                        }
                    }
                }
                picks.push(j);
            } else {
                heap.push(Reverse(Key(s, j)));
            }
        }
        picks
    }
}

/// Redundant columns left to the exact enumeration of [`remove_redundant_best`].
pub(crate) const ENUM_MAX: usize = 12;

/// Drops the most costly removable set of redundant columns from `cols` (see the module
/// docs): greedily while more than [`ENUM_MAX`] are redundant, then by enumeration.
pub(crate) fn remove_redundant_best(inst: &SetCoverInstance, req: &[u32], cols: &mut Vec<u32>) {
    let mut cov = vec![0u32; inst.n_rows()];
    for &j in cols.iter() {
        for &i in &inst.cols()[j as usize] {
            cov[i as usize] += 1;
        }
    }
    let redundant = |cov: &[u32], j: u32| {
        inst.cols()[j as usize]
            .iter()
            .all(|&i| cov[i as usize] > req[i as usize])
    };
    let by_cost_desc = |a: &u32, b: &u32| {
        inst.costs()[*b as usize]
            .total_cmp(&inst.costs()[*a as usize])
            .then(b.cmp(a))
    };
    let mut removed: Vec<u32> = Vec::new();
    let mut red: Vec<u32> = cols
        .iter()
        .copied()
        .filter(|&j| redundant(&cov, j))
        .collect();
    red.sort_by(by_cost_desc);
    while red.len() > ENUM_MAX {
        let j = red.remove(0);
        if !redundant(&cov, j) {
            continue;
        }
        for &i in &inst.cols()[j as usize] {
            cov[i as usize] -= 1;
        }
        removed.push(j);
        red.retain(|&k| redundant(&cov, k));
    }
    if !red.is_empty() {
        // Suffix sums of the costs: the most that can still be removed from position k on.
        let mut rest = vec![0.0; red.len() + 1];
        for k in (0..red.len()).rev() {
            rest[k] = rest[k + 1] + inst.costs()[red[k] as usize];
        }
        let mut best_set: Vec<u32> = Vec::new();
        let mut best_val = 0.0;
        let mut cur: Vec<u32> = Vec::new();
        enumerate_removals(
            inst,
            req,
            &red,
            &rest,
            0,
            0.0,
            &mut cov,
            &mut cur,
            &mut best_set,
            &mut best_val,
        );
        removed.extend(best_set);
    }
    if !removed.is_empty() {
        let mut drop = vec![false; inst.n_cols()];
        for &j in &removed {
            drop[j as usize] = true;
        }
        cols.retain(|&j| !drop[j as usize]);
    }
}

/// Depth-first search of [`remove_redundant_best`]: decide column `red[k]` (remove it if it
/// is still redundant, or keep it), pruned when even removing everything left cannot beat
/// `best_val`.
#[allow(clippy::too_many_arguments)]
fn enumerate_removals(
    inst: &SetCoverInstance,
    req: &[u32],
    red: &[u32],
    rest: &[f64],
    k: usize,
    val: f64,
    cov: &mut [u32],
    cur: &mut Vec<u32>,
    best_set: &mut Vec<u32>,
    best_val: &mut f64,
) {
    if val > *best_val + 1e-12 {
        *best_val = val;
        best_set.clone_from(cur);
    }
    if k == red.len() || val + rest[k] <= *best_val + 1e-12 {
        return;
    }
    let j = red[k];
    let rows = &inst.cols()[j as usize];
    if rows.iter().all(|&i| cov[i as usize] > req[i as usize]) {
        for &i in rows {
            cov[i as usize] -= 1;
        }
        cur.push(j);
        let c = inst.costs()[j as usize];
        enumerate_removals(
            inst,
            req,
            red,
            rest,
            k + 1,
            val + c,
            cov,
            cur,
            best_set,
            best_val,
        );
        cur.pop();
        for &i in rows {
            cov[i as usize] += 1;
        }
    }
    enumerate_removals(
        inst,
        req,
        red,
        rest,
        k + 1,
        val,
        cov,
        cur,
        best_set,
        best_val,
    );
}

/// Drops redundant columns from `cols` (decreasing cost, ties higher index first).
pub(crate) fn remove_redundant(inst: &SetCoverInstance, req: &[u32], cols: &mut Vec<u32>) {
    let mut cov = vec![0u32; inst.n_rows()];
    for &j in cols.iter() {
        for &i in &inst.cols()[j as usize] {
            cov[i as usize] += 1;
        }
    }
    let mut order = cols.clone();
    order.sort_by(|&a, &b| {
        inst.costs()[b as usize]
            .total_cmp(&inst.costs()[a as usize])
            .then(b.cmp(&a))
    });
    let mut keep = vec![false; inst.n_cols()];
    for &j in cols.iter() {
        keep[j as usize] = true;
    }
    for j in order {
        let rows = &inst.cols()[j as usize];
        if rows.iter().all(|&i| cov[i as usize] > req[i as usize]) {
            keep[j as usize] = false;
            for &i in rows {
                cov[i as usize] -= 1;
            }
        }
    }
    cols.retain(|&j| keep[j as usize]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enumeration_removes_the_costliest_redundant_set() {
        // Rows 0, 1; X = {0, 1} costs 5, Y = {0} and Z = {1} cost 3 each. All three are
        // redundant in {X, Y, Z}: dropping the most expensive first (X) keeps Y + Z = 6,
        // the best removal (Y and Z) keeps X = 5.
        let inst =
            SetCoverInstance::new(2, vec![5.0, 3.0, 3.0], vec![vec![0, 1], vec![0], vec![1]])
                .unwrap();
        let req = [1, 1];
        let mut by_cost = vec![0, 1, 2];
        remove_redundant(&inst, &req, &mut by_cost);
        assert_eq!(by_cost, vec![1, 2]);
        let mut best = vec![0, 1, 2];
        remove_redundant_best(&inst, &req, &mut best);
        assert_eq!(best, vec![0]);
    }

    #[test]
    fn enumeration_respects_multicover_requirements() {
        // Row 0 needs 2 of the 3 columns: only the most expensive one can go.
        let inst =
            SetCoverInstance::new(1, vec![1.0, 4.0, 2.0], vec![vec![0], vec![0], vec![0]]).unwrap();
        let mut cols = vec![0, 1, 2];
        remove_redundant_best(&inst, &[2], &mut cols);
        assert_eq!(cols, vec![0, 2]);
    }
}
