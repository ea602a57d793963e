//! The settings of SCvx: the weights of the subproblem's cost, the trust-region
//! rule, the convergence tolerances, the first guess, and the verification
//! tolerances the result is checked against.

use crate::traj::verify::Tolerances;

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
    /// flatness (`guess::flat`).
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

impl GuessKind {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            GuessKind::Flat => "flat",
            GuessKind::Linear => "linear",
        }
    }
}
