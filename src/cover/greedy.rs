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
//! With `u = 0` it is the plain greedy.
//!
//! # Redundancy removal
//! A chosen column is redundant if every one of its rows is covered more than `r_i` times.
//! Columns are tried in decreasing cost (ties: higher index first) and dropped while
//! redundant, which leaves a cover in which no single column can be removed.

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
        let score = |cover: &Self, j: usize| -> Option<f64> {
            let mut mu = 0u32;
            let mut su = 0.0;
            for &i in &inst.cols()[j] {
                let i = i as usize;
                if cover.cov[i] < req[i] {
                    mu += 1;
                    if let Some(u) = u {
                        su += u[i];
                    }
                }
            }
            if mu == 0 {
                return None;
            }
            let gamma = inst.costs()[j] - su;
            Some(if gamma > 0.0 {
                gamma / mu as f64
            } else {
                gamma * mu as f64
            })
        };
        let mut heap: BinaryHeap<Reverse<Key>> = (0..inst.n_cols())
            .filter(|&j| !self.chosen[j] && allowed.is_none_or(|a| a[j]))
            .filter_map(|j| score(self, j).map(|s| Reverse(Key(s, j as u32))))
            .collect();
        let mut picks = Vec::new();
        while picks.len() < limit {
            let Some(Reverse(Key(_, j))) = heap.pop() else {
                break;
            };
            let Some(s) = score(self, j as usize) else {
                continue;
            };
            let still_best = heap
                .peek()
                .is_none_or(|Reverse(top)| Key(s, j).cmp(top) != Ordering::Greater);
            if still_best {
                self.add(inst, j);
                picks.push(j);
            } else {
                heap.push(Reverse(Key(s, j)));
            }
        }
        picks
    }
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
