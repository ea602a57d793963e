//! The constraint rows of the subproblem, linearised about the reference, in
//! Clarabel's form A z + s = b, s ∈ K (scaled variables, [`super::layout`]):
//!
//! ```text
//! zero cone         x̂_{k+1} − (A_k x_k + B⁻_k u_k + B⁺_k u_{k+1} + S_k s_k + z_k)/D_x − ν⁺ + ν⁻ = 0
//!                   x_0 = x_start; r, v, ω, (q_x, q_y) at N−1 fixed
//! nonnegative cone  T_min ≤ T_k ≤ T_max, |τ_k| ≤ τ_max, z_k ≥ z_min (≤ z_max), v_z within
//!                   the climb / descent limits, φ_min ≤ φ_k ≤ φ_max, |φ̇_k| ≤ φ̇_max
//!                   (gimbal; φ̇_k = 0 body-fixed), |T_{k+1} − T_k| ≤ Ṫ_max Δτ s_k,
//!                   s_min ≤ s_k Δτ ≤ s_max, (y_{k+1} − y_k)/ε ≤ 1 + b_k        (CTCS)
//!                   g(x̄_k) + ∇g(x̄_k)ᵀ (x_k − x̄_k) ≤ b   keep-out, line of sight, slow zone
//!                   and the look-at at each view's node
//!                   |q̄̂_kᵀ q_k − 1| ≤ 1e-4, ν± ≥ 0, b ≥ 0
//! second-order      ‖v_k‖ ≤ v_max, ‖ω_k‖ ≤ ω_max, ‖(q_x, q_y)‖ ≤ sin(θ_max/2),
//!                   ‖r_k − p_view‖ ≤ tol at each view's node
//! ```
//!
//! The rows and the triplets come out in the same order every iteration, so
//! the CSC pattern built once from them stays valid and each iteration only
//! rewrites values ([`super::workspace`]).

use clarabel::solver::SupportedConeT;

use super::subproblem::Subproblem;
use super::variables::Iterate;
use crate::traj::discretize::Segment;
use crate::traj::model::{NX, PHI, PHI_RATE, SLOW_ZONE, Y};

/// Allowed |q̄̂ᵀq − 1| at a node in the subproblem.
const QUAT_NORM_TOL: f64 = 1e-4;

/// Triplets in a fixed order plus the right-hand side and cones.
#[derive(Default)]
pub(super) struct Assembly {
    pub r: Vec<usize>,
    pub c: Vec<usize>,
    pub v: Vec<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
}

impl Assembly {
    /// Empties it, keeping the allocations.
    pub fn clear(&mut self) {
        self.r.clear();
        self.c.clear();
        self.v.clear();
        self.b.clear();
        self.cones.clear();
    }
    fn row(&mut self, b: f64) -> usize {
        self.b.push(b);
        self.b.len() - 1
    }
    fn put(&mut self, row: usize, col: usize, val: f64) {
        self.r.push(row);
        self.c.push(col);
        self.v.push(val);
    }
}

impl Subproblem<'_> {
    /// Appends every row of the subproblem linearised about `re` / `disc`.
    pub fn assemble(&self, re: &Iterate, disc: &[Segment], out: &mut Assembly) {
        // ---- zero cone: dynamics and boundary conditions
        let nz0 = out.b.len();
        self.dynamics_rows(disc, out);
        self.boundary_rows(out);
        out.cones.push(SupportedConeT::ZeroConeT(out.b.len() - nz0));
        // ---- nonnegative cone: a·x ≤ β
        let nn0 = out.b.len();
        self.node_bound_rows(out);
        self.segment_rows(out);
        self.path_rows(re, out);
        self.view_look_rows(re, out);
        self.quaternion_rows(re, out);
        for col in self.lay.ivp..self.lay.nvar {
            let row = out.row(0.0);
            out.put(row, col, -1.0);
        }
        out.cones
            .push(SupportedConeT::NonnegativeConeT(out.b.len() - nn0));
        // ---- second-order cones
        self.cone_rows(out);
        self.view_position_rows(out);
    }

    /// The discretised dynamics (4.40) with the virtual control ν⁺ − ν⁻.
    fn dynamics_rows(&self, disc: &[Segment], out: &mut Assembly) {
        let lay = &self.lay;
        for (k, seg) in disc.iter().enumerate() {
            for i in 0..NX {
                let inv = 1.0 / self.dx[i];
                let row = out.row(seg.z[i] * inv);
                out.put(row, lay.x(k + 1, i), 1.0);
                for j in 0..NX {
                    out.put(row, lay.x(k, j), -seg.a[(i, j)] * self.dx[j] * inv);
                }
                for j in 0..crate::traj::model::NU {
                    out.put(row, lay.u(k, j), -seg.bm[(i, j)] * self.du[j] * inv);
                    out.put(row, lay.u(k + 1, j), -seg.bp[(i, j)] * self.du[j] * inv);
                }
                out.put(row, lay.s(k), -seg.s[i] * self.ds * inv);
                out.put(row, lay.nu_p(k, i), -1.0);
                out.put(row, lay.nu_m(k, i), 1.0);
            }
        }
    }

    /// x_0 = x_start; at rest and level at the end position.
    fn boundary_rows(&self, out: &mut Assembly) {
        let lay = &self.lay;
        for i in 0..NX {
            let row = out.row(self.x_start[i] / self.dx[i]);
            out.put(row, lay.x(0, i), 1.0);
        }
        let end = self.p.end_m.coords;
        for i in [0usize, 1, 2, 3, 4, 5, 7, 8, 10, 11, 12] {
            let target = if i < 3 { end[i] } else { 0.0 };
            let row = out.row(target / self.dx[i]);
            out.put(row, lay.x(lay.n - 1, i), 1.0);
        }
    }

    /// Thrust, torque, altitude and vertical-speed bounds at every node.
    fn node_bound_rows(&self, out: &mut Assembly) {
        let lay = &self.lay;
        let veh = &self.p.vehicle;
        let t_sc = self.du[0];
        for k in 0..lay.n {
            let row = out.row(veh.thrust_max_n / t_sc);
            out.put(row, lay.u(k, 0), 1.0);
            let row = out.row(-veh.thrust_min_n / t_sc);
            out.put(row, lay.u(k, 0), -1.0);
            for j in 1..4 {
                for sign in [1.0, -1.0] {
                    let row = out.row(veh.max_torque_nm / self.du[j]);
                    out.put(row, lay.u(k, j), sign);
                }
            }
            self.gimbal_rows(k, out);
            let row = out.row(-self.p.min_altitude_m / self.dx[2]);
            out.put(row, lay.x(k, 2), -1.0);
            // vertical speed: v_z ≤ v_up, −v_z ≤ v_down
            if veh.max_climb_m_s.is_finite() {
                let row = out.row(veh.max_climb_m_s / self.dx[5]);
                out.put(row, lay.x(k, 5), 1.0);
            }
            if veh.max_descent_m_s.is_finite() {
                let row = out.row(veh.max_descent_m_s / self.dx[5]);
                out.put(row, lay.x(k, 5), -1.0);
            }
            if self.p.max_altitude_m.is_finite() {
                let row = out.row(self.p.max_altitude_m / self.dx[2]);
                out.put(row, lay.x(k, 2), 1.0);
            }
        }
    }

    /// The gimbal's pitch range and rate at node `k` (a body-fixed camera:
    /// no pitch rate, so φ stays at its start, 0).
    fn gimbal_rows(&self, k: usize, out: &mut Assembly) {
        let lay = &self.lay;
        let mount = &self.p.vehicle.camera;
        let (lo, hi) = mount.pitch_range_rad();
        let rate = mount.max_rate_rad_s();
        for sign in [1.0, -1.0] {
            let row = out.row(rate / self.du[PHI_RATE]);
            out.put(row, lay.u(k, PHI_RATE), sign);
        }
        if mount.is_gimbal() {
            let row = out.row(hi / self.dx[PHI]);
            out.put(row, lay.x(k, PHI), 1.0);
            let row = out.row(-lo / self.dx[PHI]);
            out.put(row, lay.x(k, PHI), -1.0);
        }
    }

    /// Thrust rate, segment-time bounds and the CTCS budget of every segment.
    fn segment_rows(&self, out: &mut Assembly) {
        let lay = &self.lay;
        let veh = &self.p.vehicle;
        let t_sc = self.du[0];
        let (smin, smax) = self.p.segment_time_bounds_s;
        for k in 0..lay.n - 1 {
            for sign in [1.0, -1.0] {
                let row = out.row(0.0);
                out.put(row, lay.u(k + 1, 0), sign);
                out.put(row, lay.u(k, 0), -sign);
                out.put(
                    row,
                    lay.s(k),
                    -veh.max_thrust_rate_n_s * self.dtau * self.ds / t_sc,
                );
            }
            let row = out.row(smax / (self.dtau * self.ds));
            out.put(row, lay.s(k), 1.0);
            let row = out.row(-smin / (self.dtau * self.ds));
            out.put(row, lay.s(k), -1.0);
            // CTCS: (y_{k+1} − y_k) ≤ ε + b ε
            let eps = self.set.ctcs_epsilon;
            let row = out.row(1.0);
            out.put(row, lay.x(k + 1, Y), self.dx[Y] / eps);
            out.put(row, lay.x(k, Y), -self.dx[Y] / eps);
            out.put(row, lay.b_ctcs(k), -1.0);
        }
    }

    /// Linearised keep-out and line of sight (and slow zone) at every node.
    fn path_rows(&self, re: &Iterate, out: &mut Assembly) {
        let lay = &self.lay;
        for k in 0..lay.n {
            let xk = &re.x[k];
            let pcs = self.model.path_constraints(xk);
            for pair in lay.ko_start[k]..lay.ko_start[k + 1] {
                let (g, gx) = &pcs[lay.ko_pairs[pair].1];
                let row = out.row(gx.dot(xk) - g);
                for i in 0..3 {
                    out.put(row, lay.x(k, i), gx[i] * self.dx[i]);
                }
                out.put(row, lay.b_ko(pair), -1.0);
            }
            let (g, gx) = &pcs[lay.n_ko];
            let row = out.row(gx.dot(xk) - g);
            for i in (0..3).chain(6..10).chain([PHI]) {
                out.put(row, lay.x(k, i), gx[i] * self.dx[i]);
            }
            out.put(row, lay.b_los(k), -1.0);
            if lay.n_slow > 0 {
                let (g, gx) = &pcs[lay.n_ko + SLOW_ZONE];
                let row = out.row(gx.dot(xk) - g);
                for i in 0..6 {
                    out.put(row, lay.x(k, i), gx[i] * self.dx[i]);
                }
                out.put(row, lay.b_slow(k), -1.0);
            }
        }
    }

    /// The linearised look-at of each view at its node.
    fn view_look_rows(&self, re: &Iterate, out: &mut Assembly) {
        let lay = &self.lay;
        for (vi, &(k, v)) in self.view_nodes.iter().enumerate() {
            let xk = &re.x[k];
            let (g, (gr, gq, gphi)) = self.view_look(v, xk);
            let r = xk.fixed_rows::<3>(0);
            let q = xk.fixed_rows::<4>(6);
            let row = out.row(gr.dot(&r) + gq.dot(&q) + gphi * xk[PHI] - g);
            for i in 0..3 {
                out.put(row, lay.x(k, i), gr[i] * self.dx[i]);
            }
            for i in 0..4 {
                out.put(row, lay.x(k, 6 + i), gq[i] * self.dx[6 + i]);
            }
            out.put(row, lay.x(k, PHI), gphi * self.dx[PHI]);
            out.put(row, lay.b_view(vi), -1.0);
        }
    }

    /// Unit quaternions to first order: |q̄̂_kᵀ q_k − 1| ≤ tol (the
    /// constraints evaluate q/‖q‖, so this only keeps the subproblem from
    /// drifting along ‖q‖, which its linearisation cannot see).
    fn quaternion_rows(&self, re: &Iterate, out: &mut Assembly) {
        let lay = &self.lay;
        for k in 1..lay.n {
            let q = re.x[k].fixed_rows::<4>(6).into_owned();
            let qh = q / q.norm().max(1e-9);
            for sign in [1.0, -1.0] {
                let row = out.row(sign + QUAT_NORM_TOL);
                for i in 0..4 {
                    out.put(row, lay.x(k, 6 + i), sign * qh[i] * self.dx[6 + i]);
                }
            }
        }
    }

    /// Speed, body-rate and tilt cones at every node.
    fn cone_rows(&self, out: &mut Assembly) {
        let lay = &self.lay;
        let veh = &self.p.vehicle;
        let sin_half = (veh.max_tilt_rad / 2.0).sin();
        for k in 0..lay.n {
            out.row(1.0);
            for i in 3..6 {
                let row = out.row(0.0);
                out.put(row, lay.x(k, i), -self.dx[i] / veh.max_speed_m_s);
            }
            out.cones.push(SupportedConeT::SecondOrderConeT(4));
            out.row(1.0);
            for i in 10..13 {
                let row = out.row(0.0);
                out.put(row, lay.x(k, i), -self.dx[i] / veh.max_rate_rad_s);
            }
            out.cones.push(SupportedConeT::SecondOrderConeT(4));
            out.row(1.0);
            for i in 7..9 {
                let row = out.row(0.0);
                out.put(row, lay.x(k, i), -self.dx[i] / sin_half);
            }
            out.cones.push(SupportedConeT::SecondOrderConeT(3));
        }
    }

    /// ‖r_k − p_view‖ ≤ tol at each view's node.
    fn view_position_rows(&self, out: &mut Assembly) {
        let lay = &self.lay;
        let tol = self.p.view_tolerance_m;
        for &(k, v) in &self.view_nodes {
            let pv = self.p.views[v].position_m.coords;
            out.row(1.0);
            for i in 0..3 {
                let row = out.row(-pv[i] / tol);
                out.put(row, lay.x(k, i), -self.dx[i] / tol);
            }
            out.cones.push(SupportedConeT::SecondOrderConeT(4));
        }
    }
}
