//! The trust region: whether a step is taken, and how the weight w_tr of the
//! quadratic step penalty changes.
//!
//! With J the nonlinear merit and L the linearised merit the subproblem
//! minimised ([`super::cost`]), the ratio of actual to predicted decrease is
//!
//! ```text
//! ρ = (J(x̄) − J(x*)) / (J(x̄) − L(x*))          (1 when |J(x̄) − L(x*)| < 1e-9)
//! ```
//!
//! [`TrustUpdate::Ratio`]: ρ < 0 rejects the step (unless the step is already
//! below `tol_step`) and quadruples w_tr; an accepted step with ρ < 0.25
//! doubles it, with ρ > 0.7 halves it (not below `w_trust_min`).
//! [`TrustUpdate::Geometric`] (the penalised trust region of OpenSCvx): every
//! step is accepted and w_tr grows by `w_trust_growth` per iteration, up to
//! `w_trust_max_factor` × `w_trust`.

use super::settings::{ScvxSettings, TrustUpdate};

/// ρ, the actual over the predicted decrease of the merit.
pub(super) fn ratio(j_ref: f64, l_pred: f64, j_cand: f64) -> f64 {
    let pred = j_ref - l_pred;
    if pred.abs() < 1e-9 {
        1.0
    } else {
        (j_ref - j_cand) / pred
    }
}

/// Whether the step (ratio `rho`, scaled size `step`) is accepted; updates
/// the trust weight `w_trust`.
pub(super) fn update(set: &ScvxSettings, w_trust: &mut f64, rho: f64, step: f64) -> bool {
    match set.trust {
        TrustUpdate::Geometric => {
            *w_trust = (*w_trust * set.w_trust_growth).min(set.w_trust * set.w_trust_max_factor);
            true
        }
        TrustUpdate::Ratio => {
            let accepted = rho >= 0.0 || step < set.tol_step;
            if !accepted {
                *w_trust *= 4.0;
            } else if rho < 0.25 {
                *w_trust *= 2.0;
            } else if rho > 0.7 {
                *w_trust = (*w_trust / 2.0).max(set.w_trust_min);
            }
            accepted
        }
    }
}
