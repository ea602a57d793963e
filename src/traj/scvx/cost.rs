//! The subproblem's cost and the merits the trust region compares.
//!
//! ```text
//! cost   w_t Σ s_k Δτ + w_u/N Σ ‖û_k‖² + w_ν ‖ν‖₁ + Σ_g w_b,g Σ b_g
//!        + w_tr Σ (‖x̂_k − x̄̂_k‖² + ‖û_k − ū̂_k‖² + (ŝ_k − s̄̂_k)²)
//! L      = w_t t_f + w_u/N Σ‖û‖² + w_ν ‖ν‖₁ + Σ_g w_b,g Σ b_g        (linearised merit)
//! J      = w_t t_f + w_u/N Σ‖û‖² + w_ν Σ|defect| + Σ_g w_b,g Σ max(0, g)  (nonlinear merit)
//! ```
//!
//! The defects are the scaled differences between each node and the
//! nonlinear propagation from the one before; the excess of a group is that
//! of its nonconvex constraints at the nodes (the CTCS one per segment,
//! relative to ε). P is diagonal and q linear, written into the workspace's
//! vectors in place.

use super::convergence::BufferMax;
use super::settings::ScvxSettings;
use super::subproblem::Subproblem;
use super::variables::Iterate;
use crate::traj::discretize::Segment;
use crate::traj::model::{NU, NX, SLOW_ZONE, Y};

/// The adaptive weights of the cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Weights {
    /// The trust-region weight w_tr.
    pub trust: f64,
    /// The weight of each buffer group ([`super::BUFFER_GROUPS`]); raised while
    /// slack persists.
    pub buffer: [f64; 5],
}

impl Weights {
    /// The weights of the first iteration.
    pub fn initial(set: &ScvxSettings) -> Self {
        Self {
            trust: set.w_trust,
            buffer: [set.w_buffer; 5],
        }
    }
}

impl Subproblem<'_> {
    /// Writes the diagonal of P and the vector q of the cost at reference
    /// `re` into `pd` and `q`.
    pub fn cost(&self, re: &Iterate, w: &Weights, pd: &mut Vec<f64>, q: &mut Vec<f64>) {
        let lay = &self.lay;
        let n = lay.n;
        let w_tr = w.trust;
        pd.clear();
        pd.resize(lay.ivp, 0.0);
        q.clear();
        q.resize(lay.nvar, 0.0);
        let we = 2.0 * self.set.w_effort / n as f64;
        for k in 0..n {
            let xs = self.scale_x(&re.x[k]);
            for i in 0..NX {
                pd[lay.x(k, i)] = 2.0 * w_tr;
                q[lay.x(k, i)] = -2.0 * w_tr * xs[i];
            }
            let us = self.scale_u(&re.u[k]);
            for j in 0..NU {
                pd[lay.u(k, j)] = 2.0 * w_tr + we;
                q[lay.u(k, j)] = -2.0 * w_tr * us[j];
            }
        }
        for k in 0..n - 1 {
            pd[lay.s(k)] = 2.0 * w_tr;
            q[lay.s(k)] = -2.0 * w_tr * re.s[k] / self.ds + self.set.w_time * self.ds * self.dtau;
        }
        q[lay.ivp..lay.ib].fill(self.set.w_virtual);
        for (g, (c0, len)) in lay.groups().iter().enumerate() {
            q[*c0..c0 + len].fill(w.buffer[g]);
        }
    }

    /// Time + effort part of the merit (identical in the linear and nonlinear merits).
    fn base_cost(&self, it: &Iterate) -> f64 {
        let tf: f64 = it.s.iter().map(|s| s * self.dtau).sum();
        let eff: f64 =
            it.u.iter()
                .map(|u| self.scale_u(u).norm_squared())
                .sum::<f64>()
                * self.set.w_effort
                / self.lay.n as f64;
        self.set.w_time * tf + eff
    }

    /// Linearised merit L of a subproblem solution `it` with its ‖ν‖₁ and
    /// buffers: what the subproblem predicts.
    pub fn linear_merit(
        &self,
        it: &Iterate,
        nu_l1: f64,
        bufs: &[BufferMax; 5],
        w_buf: &[f64; 5],
    ) -> f64 {
        self.base_cost(it)
            + self.set.w_virtual * nu_l1
            + (0..5).map(|g| w_buf[g] * bufs[g].sum).sum::<f64>()
    }

    /// Nonlinear merit J: defects and constraint excess instead of ν and b.
    pub fn merit(&self, it: &Iterate, disc: &[Segment], w_buf: &[f64; 5]) -> f64 {
        let mut defect = 0.0;
        for (k, seg) in disc.iter().enumerate() {
            defect += (seg.x_end - it.x[k + 1])
                .component_div(&self.dx)
                .abs()
                .sum();
        }
        let mut excess = [0.0; 5];
        let eps = self.set.ctcs_epsilon;
        for k in 0..self.lay.n - 1 {
            excess[0] += ((it.x[k + 1][Y] - it.x[k][Y] - eps) / eps).max(0.0);
        }
        for k in 0..self.lay.n {
            let pcs = self.model.path_constraints(&it.x[k]);
            for (g, _) in pcs.iter().take(self.lay.n_ko) {
                excess[1] += g.max(0.0);
            }
            excess[2] += pcs[self.lay.n_ko].0.max(0.0);
            if self.lay.n_slow > 0 {
                excess[4] += pcs[self.lay.n_ko + SLOW_ZONE].0.max(0.0);
            }
        }
        for &(k, v) in &self.view_nodes {
            excess[3] += self.view_look(v, &it.x[k]).0.max(0.0);
        }
        let pen: f64 = (0..5).map(|g| w_buf[g] * excess[g]).sum();
        self.base_cost(it) + self.set.w_virtual * defect + pen
    }
}
