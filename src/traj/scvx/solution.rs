//! What SCvx returns: the trajectory with its iteration log, timing, the
//! verification report and, when it did not converge, what still had slack.

use nalgebra::Point3;

use super::settings::ScvxSettings;
use crate::traj::model::{Control, Model, State};
use crate::traj::tour::Tour;
use crate::traj::verify::{self, VerificationReport};
use crate::traj::TrajectoryError;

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

/// Where the time of one SCvx run ([`super::solve_once`]) went, seconds (wall clock).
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

impl SolveTiming {
    /// The sums over the iterations of `history` (the rest zero).
    pub(super) fn of_iterations(history: &[IterationLog]) -> Self {
        Self {
            discretise_s: history.iter().map(|h| h.discretise_s).sum(),
            solve_s: history.iter().map(|h| h.solve_s).sum(),
            update_s: history.iter().map(|h| h.update_s).sum(),
            ..Self::default()
        }
    }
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

/// One SCvx run from one initial guess.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GuessAttempt {
    /// The kind of guess: `"linear"` or `"flat"` ([`GuessKind`](super::GuessKind)).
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

impl GuessAttempt {
    /// The attempt that produced `t` (with the settings `set`).
    pub(super) fn of(set: &ScvxSettings, t: &Trajectory) -> Self {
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

    /// An attempt that failed with `e` before it produced a trajectory.
    pub(super) fn failed(set: &ScvxSettings, e: &TrajectoryError) -> Self {
        Self {
            guess: set.guess.name(),
            guess_speed_fraction: set.guess_speed_fraction,
            converged: false,
            verified: false,
            iterations: 0,
            final_time_s: None,
            failure: Some(e.to_string()),
        }
    }
}
