//! What stays fixed over the SCvx iterations: the problem, the model, the
//! variable layout, the scaling and the view nodes.
//!
//! Scaling: x = D_x x̂, u = D_u û, s = D_s ŝ with D_x = (L, v_max, 1, ω_max,
//! y_s, 1) (L the extent of the scene from the start, y_s the CTCS scale,
//! raised to the first guess's y at the end when that is larger, so that the
//! subproblem stays conditioned for a guess that violates its path
//! constraints badly; the gimbal pitch in radians), D_u = (T_max, τ_max,
//! φ̇_max) and D_s the first guess's final time.

use super::guess::FirstGuess;
use super::layout::Layout;
use super::settings::ScvxSettings;
use super::variables::Iterate;
use crate::traj::discretize::Segment;
use crate::traj::model::{los_value, Control, LosGradient, Model, State, PHI, PHI_RATE, Y};
use crate::traj::problem::TrajectoryProblem;

/// The fixed data of the convex subproblem.
pub(super) struct Subproblem<'a> {
    pub p: &'a TrajectoryProblem,
    pub model: &'a Model,
    pub set: &'a ScvxSettings,
    pub lay: Layout,
    /// D_x.
    pub dx: State,
    /// D_u.
    pub du: Control,
    /// D_s, s.
    pub ds: f64,
    /// Δτ = 1/(N − 1).
    pub dtau: f64,
    /// The fixed first state.
    pub x_start: State,
    /// (node, view index) in flight order.
    pub view_nodes: Vec<(usize, usize)>,
    /// cos of the look-at cone at a view's node.
    pub look_cos: f64,
}

impl<'a> Subproblem<'a> {
    /// The subproblem of `p` about the first guess `g`.
    pub fn new(
        p: &'a TrajectoryProblem,
        model: &'a Model,
        set: &'a ScvxSettings,
        g: &FirstGuess,
    ) -> Self {
        let veh = &p.vehicle;
        let mut dx = State::zeros();
        for i in 0..3 {
            dx[i] = model.length_scale_m;
            dx[3 + i] = veh.max_speed_m_s;
            dx[10 + i] = veh.max_rate_rad_s;
        }
        for i in 6..10 {
            dx[i] = 1.0;
        }
        dx[Y] = set.ctcs_scale;
        let y_end = g.iterate.x[p.nodes - 1][Y];
        if y_end > dx[Y] {
            dx[Y] = y_end;
        }
        dx[PHI] = 1.0;
        let mut du = Control::from_element(veh.max_torque_nm);
        du[0] = veh.thrust_max_n;
        du[PHI_RATE] = veh.camera.max_rate_rad_s().max(0.1);
        Self {
            p,
            model,
            set,
            lay: Layout::new(p, &g.iterate.x),
            dx,
            du,
            ds: g.final_time_s,
            dtau: 1.0 / (p.nodes - 1) as f64,
            x_start: g.iterate.x[0],
            view_nodes: g.view_nodes.clone(),
            look_cos: p.los.view_psi_rad.cos(),
        }
    }

    pub fn scale_x(&self, x: &State) -> State {
        x.component_div(&self.dx)
    }
    pub fn scale_u(&self, u: &Control) -> Control {
        u.component_div(&self.du)
    }

    /// The look-at constraint of view `v` at state `x`: its value and its
    /// gradients in r, q and φ.
    pub fn view_look(&self, v: usize, x: &State) -> (f64, LosGradient) {
        let look = self.p.views[v].look_at_m.coords;
        let r = x.fixed_rows::<3>(0).into_owned();
        let q = x.fixed_rows::<4>(6).into_owned();
        los_value(&self.p.vehicle.camera, self.look_cos, &look, &r, &q, x[PHI])
    }

    pub fn discretise(&self, it: &Iterate) -> Vec<Segment> {
        it.discretise(self.model, self.dtau, self.set.substeps)
    }

    /// The iterate of a subproblem solution, its ‖ν‖₁ and Σ b (scaled).
    pub fn unpack(&self, sol: &[f64]) -> (Iterate, f64, f64) {
        let lay = &self.lay;
        let n = lay.n;
        let x = (0..n)
            .map(|k| State::from_fn(|i, _| sol[lay.x(k, i)] * self.dx[i]))
            .collect();
        let u = (0..n)
            .map(|k| Control::from_fn(|j, _| sol[lay.u(k, j)] * self.du[j]))
            .collect();
        let s = (0..n - 1).map(|k| sol[lay.s(k)] * self.ds).collect();
        let nu: f64 = sol[lay.ivp..lay.ib].iter().map(|v| v.abs()).sum();
        let bsum: f64 = sol[lay.ib..lay.nvar].iter().map(|v| v.max(0.0)).sum();
        (Iterate { x, u, s }, nu, bsum)
    }

    /// Largest scaled difference of two iterates (∞-norm).
    pub fn step_norm(&self, a: &Iterate, b: &Iterate) -> f64 {
        let mut m: f64 = 0.0;
        for k in 0..self.lay.n {
            m = m.max(self.scale_x(&(a.x[k] - b.x[k])).amax());
            m = m.max(self.scale_u(&(a.u[k] - b.u[k])).amax());
        }
        for k in 0..self.lay.n - 1 {
            m = m.max(((a.s[k] - b.s[k]) / self.ds).abs());
        }
        m
    }

    /// Names the constraint behind buffer `index` of group `g`.
    pub fn buffer_name(&self, g: usize, index: usize) -> String {
        match g {
            0 => format!("ctcs (segment {index})"),
            1 => {
                let (k, e) = self.lay.ko_pairs.get(index).copied().unwrap_or_default();
                format!("keep_out[{e}] (node {k})")
            }
            2 => format!("line_of_sight (node {index})"),
            3 => {
                let (k, v) = self.view_nodes[index];
                format!("view_look[{v}] (node {k})")
            }
            _ => format!("slow_zone (node {index})"),
        }
    }
}
