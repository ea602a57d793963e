//! Successive convexification (SCvx) of the free-final-time 6-DoF problem,
//! written directly against Clarabel (thesis §4.3–4.5, Problem 1 / 3).
//!
//! Decision variables, all scaled (x = D_x x̂, u = D_u û, s = D_s ŝ, with D_x
//! = (L, v_max, 1, ω_max, y_s), D_u = (T_max, τ_max), D_s = t₀): x̂_k, û_k
//! (k = 0..N−1), the dilations ŝ_k, the virtual control ν_k = ν⁺_k − ν⁻_k
//! (ν± ≥ 0) of every segment and one virtual buffer b ≥ 0 per linearised
//! nonconvex row. The subproblem about the reference (x̄, ū, s̄):
//!
//! ```text
//! min  w_t Σ s_k Δτ + w_u/N Σ ‖û_k‖² + w_ν Σ ‖ν_k‖₁ + w_b Σ b
//!      + w_tr Σ (‖x̂_k − x̄̂_k‖² + ‖û_k − ū̂_k‖² + (ŝ_k − s̄̂_k)²)          (trust region)
//! s.t. x_{k+1} = A_k x_k + B⁻_k u_k + B⁺_k u_{k+1} + S_k s_k + z_k + ν_k  (4.40)
//!      x_0 = x_start; r, v, ω, (q_x, q_y) at N−1 fixed                    (4.16–4.21)
//!      ‖v_k‖ ≤ v_max, ‖ω_k‖ ≤ ω_max, ‖(q_x, q_y)‖ ≤ sin(θ_max/2)        (4.6–4.8)
//!      T_min ≤ T_k ≤ T_max, |τ_k| ≤ τ_max, |T_{k+1} − T_k| ≤ Ṫ_max Δτ s_k (4.13–4.15)
//!      z_k ≥ z_min, s_min ≤ s_k Δτ ≤ s_max
//!      y_{k+1} − y_k ≤ ε + b                                          (4.34, CTCS)
//!      keep-out, line of sight at every node, look-at at view nodes:
//!        g(x̄_k) + ∇g(x̄_k)ᵀ (x_k − x̄_k) ≤ b                           (4.9, 4.12)
//!      ‖r_k − p_view‖ ≤ tol at each view's node
//!      |q̄̂_kᵀ q_k − 1| ≤ 1e-4                                  (unit quaternion)
//! ```
//!
//! Every attitude constraint evaluates the rotation of q/‖q‖, as the dynamics
//! do: near a 10° look cone the quadratic form of a q with ‖q‖ = 1 + 4e-4
//! is already half a degree off, which the verifier (which normalises) saw.
//!
//! The thrust-rate row is linear in (T, s) because the segment length s_k Δτ is
//! itself a variable. The tilt cone is exact: for a unit quaternion
//! 1 − 2(q_x² + q_y²) = cos θ.
//!
//! The SOCP is assembled once (one triplet list in a fixed order, mapped to
//! Clarabel's CSC once) and each iteration only rewrites values
//! (`update_A/b/P/q`, presolve off). Trust region: the weight w_tr adapts with
//! the ratio ρ of actual to predicted decrease of the merit
//! J = w_t t_f + w_u/N Σ‖û‖² + w_ν Σ|defect| + w_b Σ max(0, g): ρ < 0 rejects
//! the step (unless the step is already below the step tolerance) and
//! quadruples w_tr, ρ < 0.25 doubles it, ρ > 0.7 halves it (not below
//! `w_trust_min`). The initial guess: positions piecewise linear through the
//! tour with the views at nodes spread by distance, velocities by central
//! differences at `guess_speed_fraction` (0.8) of the speed limit (the
//! trust region moves the final time only slowly: a guess at half the limit
//! converged to a flight ~40 % slower on the built-in scene), the camera (body x) aimed at the
//! target (elevation clipped to 0.8 θ_max, level at the ends, sign-continuous
//! quaternions), hover thrust, zero torque and rate; y integrated along it.
//! In the triggered mode (Problem 2) the guess instead flies at 0.8 × the
//! slow-zone speed inside the trigger zones and 0.4 × the speed limit between
//! them (per-segment times; nodes spread along the tour by that flight time,
//! so the slow parts get more nodes), and pitches the camera only as far as
//! its constraints need (to half the view tolerance of a view's look-at at its
//! node, to 0.8 ψ_max of the target inside a zone, level outside): a tilt at
//! hover thrust accelerates the vehicle, and the guess's pitched camera at the
//! slow speed started SCvx deep in slow-zone violation between the nodes.
//! After SCvx stops (converged or at `max_iterations`) the last accepted
//! iterate is verified and refused if any tolerance is exceeded.
//! Converged when the accepted step (∞-norm, scaled) and the virtual control
//! (‖ν‖₁, scaled) are below tolerance.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Point3, Vector3, Vector4};

use super::discretize::{segment, Segment};
use super::error::TrajectoryError;
use super::guess;
use super::model::{
    look_quaternion, los_value, model_of, Control, Model, State, G0, NU, NX, SLOW_ZONE,
};
use super::problem::{LosMode, TrajectoryProblem};
use super::tour::Tour;
use super::verify::{self, Tolerances, VerificationReport};

/// Fewest segments between consecutive waypoints of the initial guess.
const MIN_WAYPOINT_GAP: usize = 6;

/// Allowed |q̄̂ᵀq − 1| at a node in the subproblem.
const QUAT_NORM_TOL: f64 = 1e-4;

/// SCvx weights and tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScvxSettings {
    /// Largest number of SCvx iterations.
    pub max_iterations: usize,
    /// RK4 steps per segment in the discretisation.
    pub substeps: usize,
    /// Weight of the final time, per second.
    pub w_time: f64,
    /// Weight of the scaled control effort.
    pub w_effort: f64,
    /// Weight of the L1 virtual control.
    pub w_virtual: f64,
    /// Weight of the virtual buffers.
    pub w_buffer: f64,
    /// Initial trust-region weight.
    pub w_trust: f64,
    /// Smallest trust-region weight.
    pub w_trust_min: f64,
    /// CTCS budget ε per segment (eq. 4.34).
    pub ctcs_epsilon: f64,
    /// Scale of the CTCS state y.
    pub ctcs_scale: f64,
    /// Convergence: largest scaled step.
    pub tol_step: f64,
    /// Convergence: largest scaled virtual-control L1 norm.
    pub tol_virtual: f64,
    /// Convergence: largest virtual buffer on a linearised keep-out, line of
    /// sight, view look-angle or slow-zone row (units of the constraint g).
    pub tol_buffer: f64,
    /// Convergence: largest CTCS buffer, as a fraction of `ctcs_epsilon`.
    pub tol_buffer_ctcs: f64,
    /// Factor on a buffer group's weight when its slack persists at a small step.
    pub w_buffer_growth: f64,
    /// Largest buffer weight.
    pub w_buffer_max: f64,
    /// Verification tolerances.
    pub tolerances: Tolerances,
    /// How the trust-region weight evolves.
    pub trust: TrustUpdate,
    /// Speed of the initial guess (line of sight everywhere) as a fraction
    /// of the speed limit.
    pub guess_speed_fraction: f64,
    /// [`TrustUpdate::Geometric`]: factor per iteration.
    pub w_trust_growth: f64,
    /// The first guess (line of sight everywhere).
    pub guess: GuessKind,
    /// [`TrustUpdate::Geometric`]: largest weight as a multiple of `w_trust`.
    pub w_trust_max_factor: f64,
}

/// How the first guess of Problem 1 is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuessKind {
    /// Minimum-snap polynomial through the tour mapped through differential
    /// flatness ([`super::guess`]).
    Flat,
    /// Piecewise-linear positions at constant speed, camera aimed at the
    /// target, hover thrust (dynamically inconsistent at the corners).
    Linear,
}

/// Trust-region update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrustUpdate {
    /// SCvx ratio test: ρ = actual / predicted merit decrease; ρ < 0 rejects
    /// the step and quadruples the weight, ρ < 0.25 doubles it, ρ > 0.7 halves it.
    Ratio,
    /// Penalised trust region (PTR, as OpenSCvx): every step is accepted and
    /// the weight grows by `w_trust_growth` per iteration up to
    /// `w_trust_max_factor` × `w_trust`.
    Geometric,
}

impl Default for ScvxSettings {
    fn default() -> Self {
        Self {
            max_iterations: 40,
            substeps: 8,
            w_time: 1.0,
            w_effort: 0.1,
            w_virtual: 1e4,
            w_buffer: 1e3,
            w_trust: 10.0,
            w_trust_min: 1e-2,
            ctcs_epsilon: 1e-7,
            ctcs_scale: 1e-4,
            tol_step: 1e-3,
            tol_virtual: 1e-6,
            tol_buffer: 1e-5,
            tol_buffer_ctcs: 1e-2,
            w_buffer_growth: 10.0,
            w_buffer_max: 1e8,
            tolerances: Tolerances::default(),
            trust: TrustUpdate::Ratio,
            guess_speed_fraction: 0.8,
            w_trust_growth: 1.4,
            guess: GuessKind::Linear,
            w_trust_max_factor: 100.0,
        }
    }
}

/// One SCvx iteration, for the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationLog {
    /// Trust-region weight used.
    pub w_trust: f64,
    /// Actual / predicted merit decrease.
    pub rho: f64,
    /// Largest scaled step.
    pub step: f64,
    /// Scaled ‖ν‖₁ of the subproblem solution.
    pub virtual_l1: f64,
    /// Merit of the reference after the iteration.
    pub merit: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Seconds spent discretising the candidate (RK4 with the sensitivities).
    pub discretise_s: f64,
    /// Seconds spent in Clarabel's solve.
    pub solve_s: f64,
    /// Seconds spent linearising the constraints about the reference and
    /// writing the values into the solver (`update_A/b/P/q`).
    pub update_s: f64,
    /// Clarabel interior-point iterations.
    pub ipm_iterations: u32,
}

/// A converged, verified trajectory.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// States at the nodes.
    pub states: Vec<State>,
    /// Controls at the nodes (FOH between them).
    pub controls: Vec<Control>,
    /// Duration of each segment, s.
    pub segment_dt_s: Vec<f64>,
    /// Time of each node, s.
    pub node_times_s: Vec<f64>,
    /// (node, view index) of every view, in flight order.
    pub view_nodes: Vec<(usize, usize)>,
    /// The tour the initial guess came from.
    pub tour: Tour,
    /// Per-iteration log.
    pub history: Vec<IterationLog>,
    /// Whether SCvx met its convergence test (otherwise the last accepted
    /// iterate passed verification anyway).
    pub converged: bool,
    /// When SCvx stopped without converging: the constraint with slack.
    pub not_converged: Option<NotConverged>,
    /// The between-node verification.
    pub report: VerificationReport,
    /// The model the plan was made with.
    pub model: Model,
    /// The views' look-at points, by view index.
    pub look_at_m: Vec<Point3<f64>>,
    /// Wall-clock split of the solve.
    pub timing: SolveTiming,
    /// The SCvx runs, one per initial-guess speed tried (this trajectory is
    /// the last).
    pub guess_attempts: Vec<GuessAttempt>,
}

/// Where the time of one [`solve`] went, seconds (wall clock).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveTiming {
    /// Initial guess and its discretisation.
    pub guess_s: f64,
    /// Assembling the SOCP and Clarabel's setup (symbolic + first factorisation
    /// structures), once per problem.
    pub setup_s: f64,
    /// The SCvx iterations (sum of discretise, solve and update).
    pub iterations_s: f64,
    /// Sum over iterations of the discretisation.
    pub discretise_s: f64,
    /// Sum over iterations of the Clarabel solves.
    pub solve_s: f64,
    /// Sum over iterations of linearisation + in-place updates.
    pub update_s: f64,
    /// Verification at ≥ 100 Hz.
    pub verify_s: f64,
    /// The whole call.
    pub total_s: f64,
}

impl Trajectory {
    /// Number of SCvx iterations run.
    pub fn iterations(&self) -> usize {
        self.history.len()
    }

    /// Final time, s.
    pub fn final_time_s(&self) -> f64 {
        self.node_times_s.last().copied().unwrap_or(0.0)
    }
}

#[derive(Debug, Clone)]
struct Iterate {
    x: Vec<State>,
    u: Vec<Control>,
    s: Vec<f64>,
}

struct Layout {
    n: usize,
    /// Keep-out ellipsoids (all of them are in the CTCS integral).
    n_ko: usize,
    /// The (node, keep-out) pairs with a linearised row, by node: keep-outs
    /// far from a node's reference are left to the CTCS integral.
    ko_pairs: Vec<(usize, usize)>,
    /// `ko_pairs[ko_start[k]..ko_start[k + 1]]` are node k's.
    ko_start: Vec<usize>,
    n_views: usize,
    /// Slow-zone rows (n in the triggered mode, else 0).
    n_slow: usize,
    iu: usize,
    is: usize,
    ivp: usize,
    ivm: usize,
    ib: usize,
    nvar: usize,
}

impl Layout {
    fn x(&self, k: usize, i: usize) -> usize {
        k * NX + i
    }
    fn u(&self, k: usize, j: usize) -> usize {
        self.iu + k * NU + j
    }
    fn s(&self, k: usize) -> usize {
        self.is + k
    }
    fn nu_p(&self, k: usize, i: usize) -> usize {
        self.ivp + k * NX + i
    }
    fn nu_m(&self, k: usize, i: usize) -> usize {
        self.ivm + k * NX + i
    }
    // buffers: CTCS (n−1), keep-out (one per pair), LoS (n), view look (n_views)
    fn b_ctcs(&self, k: usize) -> usize {
        self.ib + k
    }
    fn b_ko(&self, pair: usize) -> usize {
        self.ib + (self.n - 1) + pair
    }
    fn b_los(&self, k: usize) -> usize {
        self.ib + (self.n - 1) + self.ko_pairs.len() + k
    }
    fn b_view(&self, v: usize) -> usize {
        self.ib + (self.n - 1) + self.ko_pairs.len() + self.n + v
    }
    fn b_slow(&self, k: usize) -> usize {
        self.ib + (self.n - 1) + self.ko_pairs.len() + self.n + self.n_views + k
    }
    /// Start column and length of each buffer group.
    fn groups(&self) -> [(usize, usize); 5] {
        [
            (self.b_ctcs(0), self.n - 1),
            (self.ib + (self.n - 1), self.ko_pairs.len()),
            (self.b_los(0), self.n),
            (self.b_view(0), self.n_views),
            (self.b_slow(0), self.n_slow),
        ]
    }
    fn n_buffers(&self) -> usize {
        (self.n - 1) + self.ko_pairs.len() + self.n + self.n_views + self.n_slow
    }
}

/// Triplets in a fixed order plus the right-hand side and cones.
#[derive(Default)]
struct Assembly {
    r: Vec<usize>,
    c: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Assembly {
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

struct Ctx<'a> {
    p: &'a TrajectoryProblem,
    model: &'a Model,
    set: &'a ScvxSettings,
    lay: Layout,
    dx: State,
    du: Control,
    ds: f64,
    dtau: f64,
    x_start: State,
    /// (node, view index) in flight order.
    view_nodes: Vec<(usize, usize)>,
    look_cos: f64,
    /// Buffer weight of each group ([`BUFFER_GROUPS`]); raised while slack persists.
    w_buf: [f64; 5],
}

/// The groups of virtual buffers, in layout order.
pub const BUFFER_GROUPS: [&str; 5] = [
    "ctcs",
    "keep_out",
    "line_of_sight",
    "view_look",
    "slow_zone",
];

/// Largest buffer of one group in a subproblem solution.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BufferMax {
    /// Largest buffer value.
    pub value: f64,
    /// Its index within the group (segment, node·zones + zone, node, view).
    pub index: usize,
    /// Sum of the group's buffers.
    pub sum: f64,
}

impl Ctx<'_> {
    fn scale_x(&self, x: &State) -> State {
        x.component_div(&self.dx)
    }
    fn scale_u(&self, u: &Control) -> Control {
        u.component_div(&self.du)
    }

    fn view_look(&self, v: usize, x: &State) -> (f64, Vector3<f64>, Vector4<f64>) {
        let look = self.p.views[v].look_at_m.coords;
        let r = x.fixed_rows::<3>(0).into_owned();
        let q = x.fixed_rows::<4>(6).into_owned();
        los_value(self.look_cos, &look, &r, &q)
    }

    /// Appends every row of the subproblem linearised about `re` / `disc`.
    fn assemble(&self, re: &Iterate, disc: &[Segment], out: &mut Assembly) {
        let lay = &self.lay;
        let n = lay.n;
        let veh = &self.p.vehicle;
        // ---- zero cone: dynamics and boundary conditions
        let mut nz = 0;
        for (k, seg) in disc.iter().enumerate() {
            for i in 0..NX {
                let inv = 1.0 / self.dx[i];
                let row = out.row(seg.z[i] * inv);
                out.put(row, lay.x(k + 1, i), 1.0);
                for j in 0..NX {
                    out.put(row, lay.x(k, j), -seg.a[(i, j)] * self.dx[j] * inv);
                }
                for j in 0..NU {
                    out.put(row, lay.u(k, j), -seg.bm[(i, j)] * self.du[j] * inv);
                    out.put(row, lay.u(k + 1, j), -seg.bp[(i, j)] * self.du[j] * inv);
                }
                out.put(row, lay.s(k), -seg.s[i] * self.ds * inv);
                out.put(row, lay.nu_p(k, i), -1.0);
                out.put(row, lay.nu_m(k, i), 1.0);
                nz += 1;
            }
        }
        for i in 0..NX {
            let row = out.row(self.x_start[i] / self.dx[i]);
            out.put(row, lay.x(0, i), 1.0);
            nz += 1;
        }
        let end = self.p.end_m.coords;
        for i in [0usize, 1, 2, 3, 4, 5, 7, 8, 10, 11, 12] {
            let target = if i < 3 { end[i] } else { 0.0 };
            let row = out.row(target / self.dx[i]);
            out.put(row, lay.x(n - 1, i), 1.0);
            nz += 1;
        }
        out.cones.push(SupportedConeT::ZeroConeT(nz));
        // ---- nonnegative cone: a·x ≤ β
        let nn0 = out.b.len();
        let t_sc = self.du[0];
        for k in 0..n {
            let row = out.row(veh.thrust_max_n / t_sc);
            out.put(row, lay.u(k, 0), 1.0);
            let row = out.row(-veh.thrust_min_n / t_sc);
            out.put(row, lay.u(k, 0), -1.0);
            for j in 1..NU {
                for sign in [1.0, -1.0] {
                    let row = out.row(veh.max_torque_nm / self.du[j]);
                    out.put(row, lay.u(k, j), sign);
                }
            }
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
        let (smin, smax) = self.p.segment_time_bounds_s;
        for k in 0..n - 1 {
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
            out.put(row, lay.x(k + 1, 13), self.dx[13] / eps);
            out.put(row, lay.x(k, 13), -self.dx[13] / eps);
            out.put(row, lay.b_ctcs(k), -1.0);
        }
        // linearised keep-out and line of sight at every node
        for k in 0..n {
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
            for i in (0..3).chain(6..10) {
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
        for (vi, &(k, v)) in self.view_nodes.iter().enumerate() {
            let xk = &re.x[k];
            let (g, gr, gq) = self.view_look(v, xk);
            let r = xk.fixed_rows::<3>(0);
            let q = xk.fixed_rows::<4>(6);
            let row = out.row(gr.dot(&r) + gq.dot(&q) - g);
            for i in 0..3 {
                out.put(row, lay.x(k, i), gr[i] * self.dx[i]);
            }
            for i in 0..4 {
                out.put(row, lay.x(k, 6 + i), gq[i] * self.dx[6 + i]);
            }
            out.put(row, lay.b_view(vi), -1.0);
        }
        // unit quaternions to first order: |q̄̂_kᵀ q_k − 1| ≤ tol (the
        // constraints evaluate q/‖q‖, so this only keeps the subproblem from
        // drifting along ‖q‖, which its linearisation cannot see)
        for k in 1..n {
            let q = re.x[k].fixed_rows::<4>(6).into_owned();
            let qh = q / q.norm().max(1e-9);
            for sign in [1.0, -1.0] {
                let row = out.row(sign + QUAT_NORM_TOL);
                for i in 0..4 {
                    out.put(row, lay.x(k, 6 + i), sign * qh[i] * self.dx[6 + i]);
                }
            }
        }
        for col in lay.ivp..lay.nvar {
            let row = out.row(0.0);
            out.put(row, col, -1.0);
        }
        out.cones
            .push(SupportedConeT::NonnegativeConeT(out.b.len() - nn0));
        // ---- second-order cones
        let sin_half = (veh.max_tilt_rad / 2.0).sin();
        for k in 0..n {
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

    /// Diagonal of P and the vector q of the cost at reference `re`.
    fn cost(&self, re: &Iterate, w_tr: f64) -> (Vec<f64>, Vec<f64>) {
        let lay = &self.lay;
        let n = lay.n;
        let mut pd = vec![0.0; lay.ivp];
        let mut q = vec![0.0; lay.nvar];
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
            q[*c0..c0 + len].fill(self.w_buf[g]);
        }
        (pd, q)
    }

    fn discretise(&self, it: &Iterate) -> Vec<Segment> {
        (0..self.lay.n - 1)
            .map(|k| {
                segment(
                    self.model,
                    &it.x[k],
                    &it.u[k],
                    &it.u[k + 1],
                    it.s[k],
                    self.dtau,
                    self.set.substeps,
                )
            })
            .collect()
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

    /// Nonlinear merit: defects and constraint excess instead of ν and b.
    fn merit(&self, it: &Iterate, disc: &[Segment]) -> (f64, f64) {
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
            excess[0] += ((it.x[k + 1][13] - it.x[k][13] - eps) / eps).max(0.0);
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
        let pen: f64 = (0..5).map(|g| self.w_buf[g] * excess[g]).sum();
        (
            self.base_cost(it) + self.set.w_virtual * defect + pen,
            defect,
        )
    }

    /// Largest buffer of each group in a subproblem solution.
    fn buffers(&self, sol: &[f64]) -> [BufferMax; 5] {
        let mut out = [BufferMax::default(); 5];
        for (g, (c0, len)) in self.lay.groups().iter().enumerate() {
            for (i, b) in sol[*c0..c0 + len].iter().enumerate() {
                let b = b.max(0.0);
                out[g].sum += b;
                if b > out[g].value {
                    out[g].value = b;
                    out[g].index = i;
                }
            }
        }
        out
    }

    /// Tolerance of a buffer group.
    fn buffer_tol(&self, g: usize) -> f64 {
        if g == 0 {
            self.set.tol_buffer_ctcs
        } else {
            self.set.tol_buffer
        }
    }

    /// Names the constraint behind buffer `index` of group `g`.
    fn buffer_name(&self, g: usize, index: usize) -> String {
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

    fn unpack(&self, sol: &[f64]) -> (Iterate, f64, f64) {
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

    fn step_norm(&self, a: &Iterate, b: &Iterate) -> f64 {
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
}

/// Triggered mode: the guess's speed inside a trigger zone, as a fraction of
/// the slow-zone limit.
const TRIGGERED_GUESS_SLOW: f64 = 0.8;
/// Triggered mode: the guess's speed between the zones, as a fraction of the
/// speed limit. 0.4 (2 m/s for 5 m/s) converges on the 4-view test ring
/// (12 iterations), the built-in scene (23) and the lion (13); 0.5 left the
/// ring's virtual control at 4e-2 and 0.3 the built-in's at 2e-3 after 40
/// iterations.
const TRIGGERED_GUESS_FAST: f64 = 0.4;

/// Triggered mode: the guess's speed at a point (slow inside a trigger zone).
fn triggered_guess_speed_m_s(model: &Model, p: &TrajectoryProblem, r: &Vector3<f64>) -> f64 {
    let fast = TRIGGERED_GUESS_FAST * p.vehicle.max_speed_m_s;
    let slow = (TRIGGERED_GUESS_SLOW * p.los.slow_speed_m_s).min(fast);
    if model.trigger(r).0 > 0.0 {
        slow
    } else {
        fast
    }
}

/// Triggered mode: the time the guess takes along the straight leg a → b,
/// slow inside the trigger zones and fast between them (the leg sampled every
/// ≤ 5 cm).
fn triggered_leg_time_s(
    model: &Model,
    p: &TrajectoryProblem,
    a: &Point3<f64>,
    b: &Point3<f64>,
) -> f64 {
    let len = (b - a).norm();
    let steps = ((len / 0.05).ceil() as usize).clamp(1, 10_000);
    let dl = len / steps as f64;
    (0..steps)
        .map(|i| {
            let t = (i as f64 + 0.5) / steps as f64;
            let r = a.coords * (1.0 - t) + b.coords * t;
            dl / triggered_guess_speed_m_s(model, p, &r)
        })
        .sum()
}

/// Triggered mode: the guess's segment times (positions in `xs`): each
/// segment's length at the speed of its slower end or midpoint, within the
/// segment-time bounds.
fn triggered_segment_times_s(model: &Model, p: &TrajectoryProblem, xs: &[State]) -> Vec<f64> {
    let (smin, smax) = p.segment_time_bounds_s;
    xs.windows(2)
        .map(|w| {
            let a = w[0].fixed_rows::<3>(0).into_owned();
            let b = w[1].fixed_rows::<3>(0).into_owned();
            let speed = [a, (a + b) / 2.0, b]
                .iter()
                .map(|r| triggered_guess_speed_m_s(model, p, r))
                .fold(f64::INFINITY, f64::min);
            // a zero-length segment (two waypoints at one point) still takes
            // a little time, so that the controls can turn the camera
            ((b - a).norm() / speed).max(0.2).clamp(smin, smax)
        })
        .collect()
}

/// Triggered mode: the guess's attitude at node `k` (position `r`). A tilt
/// accelerates the vehicle (with hover thrust, g·tan θ horizontally), and the
/// guess flies at constant speed inside the zones, so the camera is pitched no
/// more than its constraint needs: at a view's node, to within half the view
/// tolerance of the view's look-at; inside a zone, to within 0.8 ψ_max of the
/// target; level outside the zones. The yaw points at the look-at (view node)
/// or the target.
fn triggered_guess_attitude(
    model: &Model,
    p: &TrajectoryProblem,
    view_nodes: &[(usize, usize)],
    k: usize,
    r: &Vector3<f64>,
) -> Vector4<f64> {
    let (d, slack) = match view_nodes.iter().find(|(kv, _)| *kv == k) {
        Some(&(_, v)) => (p.views[v].look_at_m.coords - r, 0.5 * p.los.view_psi_rad),
        None if model.trigger(r).0 > 0.0 => (model.target_m - r, 0.8 * p.los.psi_max_rad),
        None => (model.target_m - r, std::f64::consts::FRAC_PI_2),
    };
    let el = d.z.atan2(d.xy().norm());
    let el_max = 0.8 * p.vehicle.max_tilt_rad;
    let pitch = (el.abs() - slack).clamp(0.0, el_max).copysign(el);
    let h = Vector3::new(d.x, d.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    look_quaternion(&(h * pitch.cos() + Vector3::z() * pitch.sin()))
}

fn invalid(field: &str, problem: String) -> TrajectoryError {
    TrajectoryError::Invalid {
        field: field.into(),
        problem,
    }
}

/// Checks the problem for malformed values and for limits no trajectory can meet.
pub fn check_problem(p: &TrajectoryProblem) -> Result<(), TrajectoryError> {
    let v = &p.vehicle;
    let pos = |name: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(())
        } else {
            Err(invalid(name, format!("is {x}, expected > 0")))
        }
    };
    pos("vehicle.mass_kg", v.mass_kg)?;
    for (i, j) in v.inertia_diag_kg_m2.iter().enumerate() {
        pos(&format!("vehicle.inertia_diag_kg_m2[{i}]"), *j)?;
    }
    pos("vehicle.thrust_max_n", v.thrust_max_n)?;
    pos("vehicle.max_tilt_rad", v.max_tilt_rad)?;
    pos("vehicle.max_speed_m_s", v.max_speed_m_s)?;
    pos("vehicle.max_rate_rad_s", v.max_rate_rad_s)?;
    pos("vehicle.max_torque_nm", v.max_torque_nm)?;
    pos("vehicle.max_thrust_rate_n_s", v.max_thrust_rate_n_s)?;
    for (name, x) in [
        ("vehicle.max_climb_m_s", v.max_climb_m_s),
        ("vehicle.max_descent_m_s", v.max_descent_m_s),
    ] {
        if x.is_nan() || x <= 0.0 {
            return Err(invalid(
                name,
                format!("is {x}, expected > 0 (infinite: no limit)"),
            ));
        }
    }
    pos("los.psi_max_rad", p.los.psi_max_rad)?;
    pos("los.view_psi_rad", p.los.view_psi_rad)?;
    pos("view_tolerance_m", p.view_tolerance_m)?;
    if !(v.thrust_min_n >= 0.0 && v.thrust_min_n < v.thrust_max_n) {
        return Err(invalid(
            "vehicle.thrust_min_n",
            format!(
                "is {}, expected 0 ≤ thrust_min_n < thrust_max_n = {}",
                v.thrust_min_n, v.thrust_max_n
            ),
        ));
    }
    if v.max_tilt_rad >= std::f64::consts::FRAC_PI_2 {
        return Err(invalid(
            "vehicle.max_tilt_rad",
            format!("is {}, expected < π/2", v.max_tilt_rad),
        ));
    }
    let (smin, smax) = p.segment_time_bounds_s;
    if !(smin > 0.0 && smax > smin && smax.is_finite()) {
        return Err(invalid(
            "segment_time_bounds_s",
            format!("is ({smin}, {smax}), expected 0 < min < max"),
        ));
    }
    if p.nodes < p.views.len() + 2 || p.nodes < 3 {
        return Err(invalid(
            "nodes",
            format!(
                "is {}, expected at least views + 2 = {}",
                p.nodes,
                p.views.len() + 2
            ),
        ));
    }
    let hover = v.mass_kg * G0;
    if v.thrust_max_n <= hover || v.thrust_min_n >= hover {
        return Err(TrajectoryError::Infeasible {
            constraint: "thrust (hover needs m·g within [thrust_min_n, thrust_max_n])".into(),
            t_s: 0.0,
            value: hover,
            limit: if v.thrust_max_n <= hover {
                v.thrust_max_n
            } else {
                v.thrust_min_n
            },
        });
    }
    for (name, q) in [("start_m", p.start_m), ("end_m", p.end_m)] {
        if q.z < p.min_altitude_m - 1e-9 {
            return Err(TrajectoryError::Infeasible {
                constraint: format!("altitude of {name}"),
                t_s: 0.0,
                value: q.z,
                limit: p.min_altitude_m,
            });
        }
    }
    let finite = |q: &Point3<f64>| q.coords.iter().all(|x| x.is_finite());
    let all_points = [p.start_m, p.end_m, p.target_centre_m]
        .into_iter()
        .chain(p.views.iter().flat_map(|v| [v.position_m, v.look_at_m]));
    for q in all_points {
        if !finite(&q) {
            return Err(invalid("points", format!("{q:?} is not finite")));
        }
    }
    if !p.min_altitude_m.is_finite() {
        return Err(invalid(
            "min_altitude_m",
            format!("is {}, expected a finite number", p.min_altitude_m),
        ));
    }
    for (i, v) in p.views.iter().enumerate() {
        if v.position_m.z < p.min_altitude_m - p.view_tolerance_m {
            return Err(TrajectoryError::Infeasible {
                constraint: format!("altitude of view {i}"),
                t_s: 0.0,
                value: v.position_m.z,
                limit: p.min_altitude_m,
            });
        }
    }
    if p.los.mode == LosMode::Triggered {
        pos("los.trigger_radius_m", p.los.trigger_radius_m)?;
        pos("los.slow_speed_m_s", p.los.slow_speed_m_s)?;
    }
    if p.max_altitude_m.is_nan() || p.max_altitude_m <= p.min_altitude_m {
        return Err(invalid(
            "max_altitude_m",
            format!(
                "is {}, expected above min_altitude_m = {}",
                p.max_altitude_m, p.min_altitude_m
            ),
        ));
    }
    let pts = [
        ("start".to_string(), p.start_m),
        ("end".to_string(), p.end_m),
    ]
    .into_iter()
    .chain(
        p.views
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("view {i}"), v.position_m)),
    );
    for (what, q) in pts {
        if q.z > p.max_altitude_m + p.view_tolerance_m {
            return Err(TrajectoryError::Unreachable {
                requirement: format!("{what} at {:.2?} m ENU", q.coords.as_slice()),
                detail: format!(
                    "its altitude {:.2} m is above max_altitude_m = {:.2} m",
                    q.z, p.max_altitude_m
                ),
            });
        }
        for (i, e) in p.keep_outs.iter().enumerate() {
            if e.contains(&q) {
                return Err(TrajectoryError::Infeasible {
                    constraint: format!("{} contains {what}", p.keep_out_name(i)),
                    t_s: 0.0,
                    value: (q.coords - Vector3::from(e.centre_m)).norm(),
                    limit: e.semi_axes_m.iter().copied().fold(0.0, f64::max),
                });
            }
        }
    }
    // every look-at point must be reachable by the camera at all: a view
    // whose look-at lies inside a keep-out is fine (it is the target's own
    // zone), but the view's look-at must not coincide with the view
    for (i, v) in p.views.iter().enumerate() {
        if (v.look_at_m - v.position_m).norm() < 1e-6 {
            return Err(TrajectoryError::Unreachable {
                requirement: format!("view {i} look-at"),
                detail: "the look-at point is the view position: no camera direction".into(),
            });
        }
    }
    Ok(())
}

/// Checks that `tour` visits every view of `p` exactly once.
pub fn check_tour(p: &TrajectoryProblem, tour: &Tour) -> Result<(), TrajectoryError> {
    let mut seen = vec![false; p.views.len()];
    for &v in &tour.order {
        match seen.get_mut(v) {
            Some(s) if !*s => *s = true,
            _ => {
                return Err(invalid(
                    "tour",
                    format!(
                        "visits view {v} twice or out of range ({} views)",
                        p.views.len()
                    ),
                ))
            }
        }
    }
    if tour.order.len() != p.views.len() {
        return Err(invalid(
            "tour",
            format!("visits {} of the {} views", tour.order.len(), p.views.len()),
        ));
    }
    Ok(())
}

/// Refuses a tour that cannot be flown in the time the segment bounds allow:
/// every leg between consecutive waypoints (start, views, end) with k_w
/// segments needs at least its length / max speed, and at most k_w ·
/// segment_time_max_s is available.
fn check_leg_times(
    p: &TrajectoryProblem,
    wps: &[Point3<f64>],
    wp_nodes: &[usize],
) -> Result<(), TrajectoryError> {
    let smax = p.segment_time_bounds_s.1;
    let vmax = p.vehicle.max_speed_m_s;
    for w in 0..wps.len() - 1 {
        let len = (wps[w + 1] - wps[w]).norm();
        let k = (wp_nodes[w + 1] - wp_nodes[w]) as f64;
        let need = len / vmax;
        let have = k * smax;
        if need > have * (1.0 + 1e-9) {
            let leg = |i: usize| match i {
                0 => "start".to_string(),
                i if i == wps.len() - 1 => "end".to_string(),
                i => format!("view at {:.1?}", wps[i].coords.as_slice()),
            };
            return Err(TrajectoryError::Unreachable {
                requirement: "trajectory.segment_time_max_s".into(),
                detail: format!(
                    "the leg {} → {} is {len:.2} m: at max_speed_m_s = {vmax} it needs ≥ {need:.2} s, \
                     but its {k} segments × segment_time_max_s = {smax} s give {have:.2} s \
                     (raise segment_time_max_s, nodes or max_speed_m_s)",
                    leg(w),
                    leg(w + 1)
                ),
            });
        }
    }
    Ok(())
}

/// Optimises the trajectory through the views in `tour` order and verifies it
/// between nodes.
///
/// A plan that verifies but did not converge (step, virtual control or a
/// buffer on a linearised constraint above tolerance at `max_iterations`) is
/// refused with [`TrajectoryError::NotConverged`] naming the constraint.
pub fn solve(
    p: &TrajectoryProblem,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<Trajectory, TrajectoryError> {
    let t = solve_unchecked(p, tour, set)?;
    verify::check(&t.report, &set.tolerances)?;
    match &t.not_converged {
        Some(nc) => Err(TrajectoryError::NotConverged {
            constraint: nc.constraint.clone(),
            value: nc.value,
            tolerance: nc.tolerance,
            iterations: nc.iterations,
        }),
        None => Ok(t),
    }
}

/// Why SCvx stopped without converging: the worst offender at the last iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct NotConverged {
    /// The constraint with slack (`view_look[3] (node 40)`, …), or
    /// `virtual_control` / `trust_region_step`.
    pub constraint: String,
    /// Its buffer (or norm) at the last iteration.
    pub value: f64,
    /// The convergence tolerance it exceeds.
    pub tolerance: f64,
    /// SCvx iterations run.
    pub iterations: usize,
}

/// The fallback initial-guess speed, as a fraction of the speed limit.
pub const FALLBACK_GUESS_SPEED_FRACTION: f64 = 0.5;

/// One SCvx run from one initial guess.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GuessAttempt {
    /// The kind of guess: `"linear"` or `"flat"` ([`GuessKind`]).
    pub guess: &'static str,
    /// Guess speed as a fraction of the speed limit.
    pub guess_speed_fraction: f64,
    /// SCvx met its convergence test.
    pub converged: bool,
    /// Every constraint within `ScvxSettings::tolerances` between nodes.
    pub verified: bool,
    /// SCvx iterations.
    pub iterations: usize,
    /// Final time, s (None when the solver failed).
    pub final_time_s: Option<f64>,
    /// Why it was not taken (the solver's error, the worst excess, or what
    /// did not converge); None for a run that converged and verified.
    pub failure: Option<String>,
}

impl GuessKind {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            GuessKind::Flat => "flat",
            GuessKind::Linear => "linear",
        }
    }
}

impl GuessAttempt {
    fn of(set: &ScvxSettings, t: &Trajectory) -> Self {
        let checked = verify::check(&t.report, &set.tolerances);
        let verified = checked.is_ok();
        let failure = match (checked, &t.not_converged) {
            (Err(e), _) => Some(format!("verification: {e}")),
            (Ok(()), Some(nc)) => Some(format!(
                "not converged: {} is {:.3e}, tolerance {:.1e}",
                nc.constraint, nc.value, nc.tolerance
            )),
            (Ok(()), None) => None,
        };
        Self {
            guess: set.guess.name(),
            guess_speed_fraction: set.guess_speed_fraction,
            converged: t.converged,
            verified,
            iterations: t.iterations(),
            final_time_s: Some(t.final_time_s()),
            failure,
        }
    }
}

/// [`solve`] without the convergence and verification checks: the last
/// accepted iterate with its verification report (against
/// `set.tolerances`) and [`Trajectory::not_converged`] set when SCvx did not
/// converge (for callers that verify and refuse themselves).
///
/// Line of sight everywhere (Problem 1): SCvx starts from `set.guess` at
/// `set.guess_speed_fraction` of the speed limit (a guess near the limit
/// ends near a fast local optimum: the trust region moves the final time
/// only slowly); when it does not converge from there, fails in the convex
/// solver, or ends outside the tolerances, it runs again from the same kind
/// of guess at [`FALLBACK_GUESS_SPEED_FRACTION`] (the lion converges there),
/// then from the other kind ([`GuessKind`]: the flatness guess starts with
/// near-zero defects where the linear one's corners are far from dynamically
/// feasible). The first run that converges and verifies is taken, else the
/// last one that ran.
/// [`Trajectory::guess_attempts`] lists the runs.
pub fn solve_unchecked(
    p: &TrajectoryProblem,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<Trajectory, TrajectoryError> {
    let f0 = set.guess_speed_fraction;
    if !(f0 > 0.0 && f0 <= 1.0) {
        return Err(invalid(
            "guess_speed_fraction",
            format!("is {f0}, expected in (0, 1]"),
        ));
    }
    let mut plans = vec![*set];
    if p.los.mode == LosMode::Always {
        if f0 > FALLBACK_GUESS_SPEED_FRACTION {
            plans.push(ScvxSettings {
                guess_speed_fraction: FALLBACK_GUESS_SPEED_FRACTION,
                ..*set
            });
        }
        let other = match set.guess {
            GuessKind::Linear => GuessKind::Flat,
            GuessKind::Flat => GuessKind::Linear,
        };
        plans.push(ScvxSettings {
            guess: other,
            ..*set
        });
    }
    let mut attempts = Vec::with_capacity(plans.len());
    let mut last: Option<Result<Trajectory, TrajectoryError>> = None;
    for (i, s) in plans.iter().enumerate() {
        if i > 0 {
            crate::progress::report(
                "trajectory",
                0,
                0,
                &format!(
                    "SCvx attempt {} of {}: from the {} guess at {:.0} % of the speed limit (the last: {})",
                    i + 1,
                    plans.len(),
                    s.guess.name(),
                    100.0 * s.guess_speed_fraction,
                    attempts
                        .last()
                        .and_then(|a: &GuessAttempt| a.failure.clone())
                        .unwrap_or_default()
                ),
            );
        }
        match solve_once(p, tour, s) {
            Ok(t) => {
                let a = GuessAttempt::of(s, &t);
                let good = a.failure.is_none();
                attempts.push(a);
                last = Some(Ok(t));
                if good {
                    break;
                }
            }
            // only the solver (or a degenerate guess) can fare differently
            // from another guess
            Err(e @ (TrajectoryError::Solver { .. } | TrajectoryError::Guess(_))) => {
                attempts.push(GuessAttempt {
                    guess: s.guess.name(),
                    guess_speed_fraction: s.guess_speed_fraction,
                    converged: false,
                    verified: false,
                    iterations: 0,
                    final_time_s: None,
                    failure: Some(e.to_string()),
                });
                // a run that ran beats a solver failure
                if !matches!(last, Some(Ok(_))) {
                    last = Some(Err(e));
                }
            }
            Err(e) => return Err(e),
        }
    }
    // the last run that ran (or the last failure when none did)
    let mut t = match last {
        Some(r) => r?,
        None => unreachable_attempts()?,
    };
    t.guess_attempts = attempts;
    Ok(t)
}

fn unreachable_attempts() -> Result<Trajectory, TrajectoryError> {
    Err(TrajectoryError::Guess("no SCvx attempt ran".into()))
}

/// One SCvx run from the guess in `set` (`guess`, `guess_speed_fraction`),
/// without [`solve_unchecked`]'s further attempts.
pub fn solve_once(
    p: &TrajectoryProblem,
    tour: &Tour,
    set: &ScvxSettings,
) -> Result<Trajectory, TrajectoryError> {
    let t_total = Instant::now();
    check_problem(p)?;
    check_tour(p, tour)?;
    let model = model_of(p);
    let n = p.nodes;
    let n_views = p.views.len();
    let view_pts: Vec<Point3<f64>> = p.views.iter().map(|v| v.position_m).collect();

    // ---- initial guess: waypoints start, views (tour order), end at nodes
    // spread by distance along the tour
    let mut wps = vec![p.start_m];
    wps.extend(tour.order.iter().map(|&i| view_pts[i]));
    wps.push(p.end_m);
    let mut cum = vec![0.0];
    for w in wps.windows(2) {
        let l = match p.los.mode {
            LosMode::Always => (w[1] - w[0]).norm().max(1e-3),
            // nodes spread by the guess's flight time: slow legs (inside the
            // zones) get more nodes
            LosMode::Triggered => triggered_leg_time_s(&model, p, &w[0], &w[1]).max(1e-3),
        };
        cum.push(cum.last().copied().unwrap_or(0.0) + l);
    }
    let total = cum.last().copied().unwrap_or(1.0);
    let mut wp_nodes: Vec<usize> = cum
        .iter()
        .map(|c| ((c / total) * (n - 1) as f64).round() as usize)
        .collect();
    wp_nodes[0] = 0;
    let m = wp_nodes.len();
    wp_nodes[m - 1] = n - 1;
    // at least `gap` segments between consecutive waypoints (when the nodes
    // allow it): two close views with different camera attitudes need
    // segments to turn between them (the lion's views 19 and 11, 0.5 m apart,
    // had 2 segments and left a 20° look-angle slack)
    let gap = ((n - 1) / (m - 1)).clamp(1, MIN_WAYPOINT_GAP);
    for i in 1..m {
        let lo = wp_nodes[i - 1] + gap;
        let hi = n - 1 - (m - 1 - i) * gap;
        wp_nodes[i] = wp_nodes[i].clamp(lo, hi.max(lo));
    }
    check_leg_times(p, &wps, &wp_nodes)?;
    let view_nodes: Vec<(usize, usize)> = tour
        .order
        .iter()
        .enumerate()
        .map(|(i, &v)| (wp_nodes[i + 1], v))
        .collect();
    let veh = &p.vehicle;
    let (smin, smax) = p.segment_time_bounds_s;
    let dtau = 1.0 / (n - 1) as f64;
    // the guess flies at half the speed limit, or (triggered mode) below the
    // slow-zone limit so that it does not start deep in CTCS violation
    let guess_speed = match p.los.mode {
        LosMode::Always => set.guess_speed_fraction * veh.max_speed_m_s,
        LosMode::Triggered => (0.5 * veh.max_speed_m_s).min(0.9 * p.los.slow_speed_m_s),
    };
    let t0 = match p.los.mode {
        LosMode::Always => (total / guess_speed)
            .max(2.0)
            .clamp(smin * (n - 1) as f64, smax * (n - 1) as f64),
        // `total` is already the guess's flight time
        LosMode::Triggered => total
            .max(2.0)
            .clamp(smin * (n - 1) as f64, smax * (n - 1) as f64),
    };
    let dt0 = t0 / (n - 1) as f64;
    let mut xs = vec![State::zeros(); n];
    for w in 0..m - 1 {
        let (k0, k1) = (wp_nodes[w], wp_nodes[w + 1]);
        for (k, x) in xs.iter_mut().enumerate().take(k1 + 1).skip(k0) {
            let a = (k - k0) as f64 / (k1 - k0) as f64;
            let r = wps[w].coords * (1.0 - a) + wps[w + 1].coords * a;
            x.fixed_rows_mut::<3>(0).copy_from(&r);
        }
    }
    let yaw_only = |d: Vector3<f64>| look_quaternion(&Vector3::new(d.x, d.y, 0.0));
    // segment times of the guess: uniform, or (triggered) slow inside the
    // zones and fast between them
    // slow enough for the vertical speed limits on its steepest segment
    let dt_vertical = (0..n - 1)
        .map(|k| {
            let dz = xs[k + 1][2] - xs[k][2];
            if dz > 0.0 {
                dz / (0.8 * veh.max_climb_m_s)
            } else {
                -dz / (0.8 * veh.max_descent_m_s)
            }
        })
        .fold(0.0, f64::max);
    let dt0 = dt0.max(dt_vertical.min(smax));
    let seg_dt: Vec<f64> = match p.los.mode {
        LosMode::Always => vec![dt0; n - 1],
        LosMode::Triggered => triggered_segment_times_s(&model, p, &xs),
    };
    for k in 0..n {
        let r = xs[k].fixed_rows::<3>(0).into_owned();
        if k > 0 && k < n - 1 {
            let v = (xs[k + 1].fixed_rows::<3>(0) - xs[k - 1].fixed_rows::<3>(0))
                / (seg_dt[k - 1] + seg_dt[k]);
            xs[k].fixed_rows_mut::<3>(3).copy_from(&v);
        }
        let d = model.target_m - r;
        let q = if k == 0 || k == n - 1 {
            yaw_only(d)
        } else if p.los.mode == LosMode::Triggered {
            triggered_guess_attitude(&model, p, &view_nodes, k, &r)
        } else {
            let el_max = 0.8 * veh.max_tilt_rad;
            let el = d.z.atan2(d.xy().norm()).clamp(-el_max, el_max);
            let dd = Vector3::new(d.x, d.y, 0.0).normalize() * el.cos() + Vector3::z() * el.sin();
            look_quaternion(&dd)
        };
        // q and −q are the same attitude: keep the guess sign-continuous
        let q = if k > 0 && q.dot(&xs[k - 1].fixed_rows::<4>(6)) < 0.0 {
            -q
        } else {
            q
        };
        xs[k].fixed_rows_mut::<4>(6).copy_from(&q);
    }
    let hover = veh.mass_kg * G0;
    let mut init = Iterate {
        x: xs,
        u: vec![Control::new(hover, 0.0, 0.0, 0.0); n],
        s: match p.los.mode {
            LosMode::Always => vec![t0; n - 1],
            LosMode::Triggered => seg_dt.iter().map(|dt| dt / dtau).collect(),
        },
    };
    let mut t0 = t0;
    if p.los.mode == LosMode::Always && set.guess == GuessKind::Flat {
        let wp_views: Vec<Option<usize>> = std::iter::once(None)
            .chain(tour.order.iter().map(|&i| Some(i)))
            .chain([None])
            .collect();
        let g = guess::flat(
            &model,
            p,
            &wps,
            &wp_nodes,
            &wp_views,
            set.guess_speed_fraction,
        )?;
        t0 = g.segment_dt_s.iter().sum();
        init = Iterate {
            x: g.x,
            u: g.u,
            s: g.segment_dt_s.iter().map(|dt| dt / dtau).collect(),
        };
    }
    let x_start = init.x[0];

    let lay = {
        let n_ko = p.keep_outs.len();
        let iu = n * NX;
        let is = iu + n * NU;
        let ivp = is + (n - 1);
        let ivm = ivp + (n - 1) * NX;
        let ib = ivm + (n - 1) * NX;
        let (ko_pairs, ko_start) = keep_out_pairs(p, &init.x);
        let mut l = Layout {
            n,
            n_ko,
            ko_pairs,
            ko_start,
            n_views,
            n_slow: if p.los.mode == LosMode::Triggered {
                n
            } else {
                0
            },
            iu,
            is,
            ivp,
            ivm,
            ib,
            nvar: 0,
        };
        l.nvar = ib + l.n_buffers();
        l
    };
    let mut dx = State::zeros();
    for i in 0..3 {
        dx[i] = model.length_scale_m;
        dx[3 + i] = veh.max_speed_m_s;
        dx[10 + i] = veh.max_rate_rad_s;
    }
    for i in 6..10 {
        dx[i] = 1.0;
    }
    dx[13] = set.ctcs_scale;
    let du = Control::new(
        veh.thrust_max_n,
        veh.max_torque_nm,
        veh.max_torque_nm,
        veh.max_torque_nm,
    );
    let mut ctx = Ctx {
        p,
        model: &model,
        set,
        lay,
        dx,
        du,
        ds: t0,
        dtau,
        x_start,
        view_nodes: view_nodes.clone(),
        look_cos: p.los.view_psi_rad.cos(),
        w_buf: [set.w_buffer; 5],
    };

    // y of the guess: integrate the CTCS rate along it (f does not depend on y)
    let mut disc = ctx.discretise(&init);
    for (k, seg) in disc.iter().enumerate() {
        init.x[k + 1][13] = init.x[k][13] + (seg.x_end[13] - init.x[k][13]);
    }
    disc = ctx.discretise(&init);
    // a guess that violates its path constraints badly (e.g. far too fast)
    // accumulates a large y: scale y to it so the subproblem stays conditioned
    let y_end = init.x[n - 1][13];
    if y_end > ctx.dx[13] {
        ctx.dx[13] = y_end;
    }
    let mut re = init;
    if trace_views() {
        for &(k, v) in &ctx.view_nodes {
            let d = p.views[v].look_at_m - p.views[v].position_m;
            let el = d.z.atan2(d.xy().norm()).to_degrees();
            let prev = if k > 0 {
                (re.x[k].fixed_rows::<3>(0) - re.x[k - 1].fixed_rows::<3>(0)).norm()
            } else {
                0.0
            };
            eprintln!("view {v} node {k}: elevation {el:.1} deg, pos {:?}, look_at {:?}, node spacing {prev:.2} m", p.views[v].position_m, p.views[v].look_at_m);
        }
    }
    let (mut j_ref, _) = ctx.merit(&re, &disc);
    let mut w_tr = set.w_trust;
    let guess_s = t_total.elapsed().as_secs_f64();

    // ---- build the SOCP once
    let t_setup = Instant::now();
    let mut asm = Assembly::default();
    ctx.assemble(&re, &disc, &mut asm);
    let n_rows = asm.b.len();
    let mut order: Vec<usize> = (0..asm.v.len()).collect();
    order.sort_by_key(|&t| (asm.c[t], asm.r[t]));
    let mut colptr = vec![0usize; lay_nvar(&ctx) + 1];
    let mut rowval = Vec::with_capacity(order.len());
    let mut nzval = Vec::with_capacity(order.len());
    let mut perm = vec![0usize; order.len()];
    for (pos, &t) in order.iter().enumerate() {
        colptr[asm.c[t] + 1] += 1;
        rowval.push(asm.r[t]);
        nzval.push(asm.v[t]);
        perm[t] = pos;
    }
    for c in 0..lay_nvar(&ctx) {
        colptr[c + 1] += colptr[c];
    }
    let a_mat = CscMatrix::new(n_rows, lay_nvar(&ctx), colptr, rowval, nzval.clone());
    let (pd, q) = ctx.cost(&re, w_tr);
    let np = pd.len();
    let mut pcol = vec![0usize; lay_nvar(&ctx) + 1];
    for c in 0..lay_nvar(&ctx) {
        pcol[c + 1] = pcol[c] + usize::from(c < np);
    }
    let p_mat = CscMatrix::new(lay_nvar(&ctx), lay_nvar(&ctx), pcol, (0..np).collect(), pd);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(200)
        .build()
        .map_err(|e| TrajectoryError::Solver {
            iteration: 0,
            status: format!("settings: {e:?}"),
        })?;
    let mut solver =
        DefaultSolver::new(&p_mat, &q, &a_mat, &asm.b, &asm.cones, settings).map_err(|e| {
            TrajectoryError::Solver {
                iteration: 0,
                status: format!("setup: {e}"),
            }
        })?;

    let setup_s = t_setup.elapsed().as_secs_f64();
    let t_iters = Instant::now();
    let mut history = Vec::new();
    let mut converged = false;
    let mut last_slack: Option<(usize, BufferMax)> = None;
    let mut last_state = (f64::INFINITY, f64::INFINITY);
    // SCANPLAN_SCVX_TRACE=1 prints one line per iteration to stderr
    let trace = std::env::var_os("SCANPLAN_SCVX_TRACE").is_some();
    crate::progress::report(
        "trajectory",
        0,
        set.max_iterations as u64,
        &format!(
            "SCvx: {n_views} views, {n} nodes, {} variables, up to {} iterations (guess at {:.0} % of the speed limit, setup {:.1} s)",
            ctx.lay.nvar,
            set.max_iterations,
            100.0 * set.guess_speed_fraction,
            setup_s + guess_s
        ),
    );
    for it in 0..set.max_iterations {
        let t_update = Instant::now();
        if it > 0 {
            let mut a2 = Assembly::default();
            ctx.assemble(&re, &disc, &mut a2);
            for (t, v) in a2.v.iter().enumerate() {
                nzval[perm[t]] = *v;
            }
            let (pd, q) = ctx.cost(&re, w_tr);
            let upd = |e: clarabel::solver::DataUpdateError| TrajectoryError::Solver {
                iteration: it,
                status: format!("update: {e:?}"),
            };
            solver.update_A(&nzval).map_err(upd)?;
            solver.update_b(&a2.b).map_err(upd)?;
            solver.update_P(&pd).map_err(upd)?;
            solver.update_q(&q).map_err(upd)?;
        }
        let update_s = t_update.elapsed().as_secs_f64();
        let t_solve = Instant::now();
        solver.solve();
        let solve_s = t_solve.elapsed().as_secs_f64();
        let status = solver.solution.status;
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(TrajectoryError::Solver {
                iteration: it,
                status: format!("{status:?}"),
            });
        }
        let (cand, nu_l1, b_sum) = ctx.unpack(&solver.solution.x);
        let bufs = ctx.buffers(&solver.solution.x);
        let l_cand = ctx.base_cost(&cand)
            + set.w_virtual * nu_l1
            + (0..5).map(|g| ctx.w_buf[g] * bufs[g].sum).sum::<f64>();
        let t_disc = Instant::now();
        let disc_cand = ctx.discretise(&cand);
        let discretise_s = t_disc.elapsed().as_secs_f64();
        let (j_cand, _defect) = ctx.merit(&cand, &disc_cand);
        let step = ctx.step_norm(&cand, &re);
        if trace {
            let mut worst = (0.0, String::new());
            for k in 0..n {
                let dxk = ctx.scale_x(&(cand.x[k] - re.x[k]));
                for i in 0..NX {
                    if dxk[i].abs() > worst.0 {
                        worst = (
                            dxk[i].abs(),
                            format!("x[{k}][{i}] {} -> {}", re.x[k][i], cand.x[k][i]),
                        );
                    }
                }
                let duk = ctx.scale_u(&(cand.u[k] - re.u[k]));
                for j in 0..NU {
                    if duk[j].abs() > worst.0 {
                        worst = (
                            duk[j].abs(),
                            format!("u[{k}][{j}] {} -> {}", re.u[k][j], cand.u[k][j]),
                        );
                    }
                }
            }
            let mut dmax = (0.0, 0, 0);
            for (k, sg) in disc_cand.iter().enumerate() {
                let d = (sg.x_end - cand.x[k + 1]).component_div(&ctx.dx);
                for i in 0..NX {
                    if d[i].abs() > dmax.0 {
                        dmax = (d[i].abs(), k, i);
                    }
                }
            }
            let qn = cand
                .x
                .iter()
                .map(|x| (x.fixed_rows::<4>(6).norm() - 1.0).abs())
                .fold(0.0f64, f64::max);
            eprintln!(
                "   worst step {} ; worst defect {dmax:?} ; max |‖q‖-1| {qn:.2e}",
                worst.1
            );
        }
        let pred = j_ref - l_cand;
        let rho = if pred.abs() < 1e-9 {
            1.0
        } else {
            (j_ref - j_cand) / pred
        };
        let ptr = set.trust == TrustUpdate::Geometric;
        let accepted = ptr || rho >= 0.0 || step < set.tol_step;
        let w_used = w_tr;
        if ptr {
            re = cand;
            disc = disc_cand;
            j_ref = j_cand;
            w_tr = (w_tr * set.w_trust_growth).min(set.w_trust * set.w_trust_max_factor);
        } else if accepted {
            re = cand;
            disc = disc_cand;
            j_ref = j_cand;
            if rho < 0.25 {
                w_tr *= 2.0;
            } else if rho > 0.7 {
                w_tr = (w_tr / 2.0).max(set.w_trust_min);
            }
        } else {
            w_tr *= 4.0;
        }
        if trace {
            eprintln!(
                "scvx {it}: w_tr {w_used:.3e} rho {rho:.3} step {step:.2e} nu {nu_l1:.2e} b {b_sum:.2e} J {j_cand:.4e} (ref {j_ref:.4e}) acc {accepted} tf {:.2}",
                re.s.iter().sum::<f64>() * dtau
            );
            eprintln!(
                "   buffers max {:?}",
                (0..5)
                    .map(|g| format!(
                        "{} {:.1e}",
                        ctx.buffer_name(g, bufs[g].index),
                        bufs[g].value
                    ))
                    .collect::<Vec<_>>()
            );
        }
        history.push(IterationLog {
            w_trust: w_used,
            rho,
            step,
            virtual_l1: nu_l1,
            merit: j_ref,
            accepted,
            discretise_s,
            solve_s,
            update_s,
            ipm_iterations: solver.solution.iterations,
        });
        {
            let elapsed_s = t_iters.elapsed().as_secs_f64();
            let per_it = elapsed_s / (it + 1) as f64;
            crate::progress::report(
                "trajectory",
                (it + 1) as u64,
                set.max_iterations as u64,
                &format!(
                    "SCvx iteration {}/{}: ν {nu_l1:.2e}, step {step:.1e}, trust weight {w_used:.1e}, merit {j_ref:.5e}{}, {elapsed_s:.1} s, ≤ {:.0} s left",
                    it + 1,
                    set.max_iterations,
                    if accepted { "" } else { " (rejected)" },
                    per_it * (set.max_iterations - it - 1) as f64
                ),
            );
        }
        // honest convergence: the step, the virtual control and every
        // buffer on a linearised constraint below tolerance
        let slack: Vec<usize> = (0..5)
            .filter(|&g| bufs[g].value > ctx.buffer_tol(g))
            .collect();
        last_slack = slack.iter().map(|&g| (g, bufs[g])).max_by(|a, b| {
            (a.1.value / ctx.buffer_tol(a.0)).total_cmp(&(b.1.value / ctx.buffer_tol(b.0)))
        });
        last_state = (step, nu_l1);
        if accepted && step < set.tol_step && nu_l1 < set.tol_virtual && slack.is_empty() {
            converged = true;
            break;
        }
        // slack that persists once the steps are small: the exact-penalty
        // weight is below the constraint's multiplier, so raise it
        if accepted && step < 10.0 * set.tol_step && nu_l1 < set.tol_virtual && !slack.is_empty() {
            for &g in &slack {
                ctx.w_buf[g] = (ctx.w_buf[g] * set.w_buffer_growth).min(set.w_buffer_max);
            }
            j_ref = ctx.merit(&re, &disc).0;
            if trace {
                eprintln!("   raised buffer weights {:?}", ctx.w_buf);
            }
        }
    }
    let segment_dt_s: Vec<f64> = re.s.iter().map(|s| s * dtau).collect();
    let mut node_times_s = vec![0.0];
    for dt in &segment_dt_s {
        node_times_s.push(node_times_s.last().copied().unwrap_or(0.0) + dt);
    }
    let iterations_s = t_iters.elapsed().as_secs_f64();
    if trace {
        for &(k, v) in &view_nodes {
            let (g, _, _) = ctx.view_look(v, &re.x[k]);
            let q = re.x[k].fixed_rows::<4>(6).into_owned();
            let (c, _) = super::model::boresight(&(q / q.norm()));
            let r = re.x[k].fixed_rows::<3>(0).into_owned();
            let dir = (p.views[v].look_at_m.coords - r).normalize();
            eprintln!(
                "VIEW {v} node {k}: g {g:.3e} ang {:.3} deg qn {:.2e}",
                c.dot(&dir).clamp(-1.0, 1.0).acos().to_degrees(),
                q.norm() - 1.0
            );
        }
    }
    let look_at_m = p.views.iter().map(|v| v.look_at_m).collect();
    let t_verify = Instant::now();
    let report = verify::verify(
        p,
        &model,
        &re.x,
        &re.u,
        &segment_dt_s,
        &view_nodes,
        &set.tolerances,
    );
    let verify_s = t_verify.elapsed().as_secs_f64();
    let not_converged = if converged {
        None
    } else {
        let (step, nu) = last_state;
        Some(match last_slack {
            Some((g, b)) => NotConverged {
                constraint: ctx.buffer_name(g, b.index),
                value: b.value,
                tolerance: ctx.buffer_tol(g),
                iterations: history.len(),
            },
            None if nu >= set.tol_virtual => NotConverged {
                constraint: "virtual_control".into(),
                value: nu,
                tolerance: set.tol_virtual,
                iterations: history.len(),
            },
            None => NotConverged {
                constraint: "trust_region_step".into(),
                value: step,
                tolerance: set.tol_step,
                iterations: history.len(),
            },
        })
    };
    let timing = SolveTiming {
        guess_s,
        setup_s,
        iterations_s,
        discretise_s: history.iter().map(|h: &IterationLog| h.discretise_s).sum(),
        solve_s: history.iter().map(|h: &IterationLog| h.solve_s).sum(),
        update_s: history.iter().map(|h: &IterationLog| h.update_s).sum(),
        verify_s,
        total_s: t_total.elapsed().as_secs_f64(),
    };
    Ok(Trajectory {
        states: re.x,
        controls: re.u,
        segment_dt_s,
        node_times_s,
        view_nodes,
        tour: tour.clone(),
        history,
        converged,
        not_converged,
        report,
        model,
        look_at_m,
        timing,
        guess_attempts: Vec::new(),
    })
}

/// A keep-out gets a linearised row at a node when the node's first guess
/// is within this distance of the ellipsoid (beyond its largest semi-axis),
/// plus twice the guess's longest segment. The rest are far enough that the
/// trust region does not bring the node near them; they stay in the CTCS
/// integral and in the verification, so a node that does get near one is
/// still penalised and refused. On a small scene every pair has a row.
pub const KEEP_OUT_ROW_REACH_M: f64 = 15.0;

/// The (node, keep-out) pairs of the linearised keep-out rows, by node, and
/// where each node's pairs start.
fn keep_out_pairs(p: &TrajectoryProblem, xs: &[State]) -> (Vec<(usize, usize)>, Vec<usize>) {
    let longest_m = xs
        .windows(2)
        .map(|w| (w[1].fixed_rows::<3>(0) - w[0].fixed_rows::<3>(0)).norm())
        .fold(0.0, f64::max);
    let reach_m = KEEP_OUT_ROW_REACH_M + 2.0 * longest_m;
    let mut pairs = Vec::new();
    let mut start = Vec::with_capacity(xs.len() + 1);
    for (k, x) in xs.iter().enumerate() {
        start.push(pairs.len());
        let r = x.fixed_rows::<3>(0).into_owned();
        for (e, ko) in p.keep_outs.iter().enumerate() {
            let c = Vector3::from(ko.centre_m);
            let a = ko.semi_axes_m.iter().copied().fold(0.0, f64::max);
            if (r - c).norm() - a <= reach_m {
                pairs.push((k, e));
            }
        }
    }
    start.push(pairs.len());
    (pairs, start)
}

fn trace_views() -> bool {
    std::env::var_os("SCANPLAN_SCVX_TRACE").is_some()
}

fn lay_nvar(ctx: &Ctx<'_>) -> usize {
    ctx.lay.nvar
}
