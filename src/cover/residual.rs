//! What the Lagrangian bound, CFT and the exact search share: the residual
//! problem left after fixing columns, and whether a lower bound proves a
//! cover optimal.

use super::SetCoverInstance;

/// The residual problem left after fixing columns to 1.
pub(crate) struct Residual {
    /// Rows still to cover and how often.
    pub req: Vec<u32>,
    /// Columns still free (not fixed, not excluded).
    pub free: Vec<bool>,
    /// Fixed columns.
    pub fixed: Vec<u32>,
    /// Their cost.
    pub fixed_cost: f64,
}

impl Residual {
    /// Nothing fixed; `excluded` columns are barred.
    pub fn root(inst: &SetCoverInstance, req: &[u32], excluded: Option<&[bool]>) -> Self {
        Self {
            req: req.to_vec(),
            free: (0..inst.n_cols())
                .map(|j| excluded.is_none_or(|e| !e[j]))
                .collect(),
            fixed: Vec::new(),
            fixed_cost: 0.0,
        }
    }

    /// Fixes column `j` to 1.
    pub fn fix(&mut self, inst: &SetCoverInstance, j: u32) {
        if !self.free[j as usize] {
            return;
        }
        self.free[j as usize] = false;
        self.fixed.push(j);
        self.fixed_cost += inst.costs()[j as usize];
        for &i in &inst.cols()[j as usize] {
            let r = &mut self.req[i as usize];
            *r = r.saturating_sub(1);
        }
    }

    /// Whether every row is covered by the fixed columns.
    pub fn done(&self) -> bool {
        self.req.iter().all(|&r| r == 0)
    }
}

/// Whether a bound proves a cover of cost `ub` optimal.
pub(crate) fn proves(inst: &SetCoverInstance, lb: f64, ub: f64) -> bool {
    if inst.integral_costs() {
        (lb - 1e-6).ceil() >= ub - 1e-9
    } else {
        lb >= ub - 1e-9 * ub.abs().max(1.0)
    }
}
