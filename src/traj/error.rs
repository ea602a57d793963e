//! The trajectory stage's error.

/// A failure of the trajectory stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A constraint cannot be met (or is not met by the converged plan).
    #[error("infeasible: {}", infeasible_text(.constraint, *.t_s, *.value, *.limit))]
    Infeasible {
        /// Which constraint.
        constraint: String,
        /// Where, seconds from the start.
        t_s: f64,
        /// Its value there.
        value: f64,
        /// The limit it exceeds.
        limit: f64,
    },
    /// The problem itself is malformed.
    #[error("invalid trajectory problem: {field} {problem}")]
    Invalid {
        /// Which field.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// A requirement of the problem that no trajectory can meet, found before
    /// optimising (which requirement, and the numbers that contradict it).
    #[error("cannot be met: {requirement}: {detail}")]
    Unreachable {
        /// What is required (names the view, zone or field).
        requirement: String,
        /// Why it cannot be met, with the numbers.
        detail: String,
    },
    /// SCvx stopped at `max_iterations` without converging: a buffer on a
    /// linearised constraint (or the virtual control, or the step) is still
    /// above its tolerance.
    #[error("SCvx did not converge in {iterations} iterations: {constraint} is {value:.3e}, tolerance {tolerance:.3e}")]
    NotConverged {
        /// The constraint with slack, or `virtual_control` / `trust_region_step`.
        constraint: String,
        /// Its buffer (or norm) at the last iteration.
        value: f64,
        /// The convergence tolerance.
        tolerance: f64,
        /// Iterations run.
        iterations: usize,
    },
    /// The initial guess could not be built (a degenerate tour).
    #[error("initial guess: {0}")]
    Guess(String),
    /// The convex solver failed on a subproblem.
    #[error("convex subproblem failed at SCvx iteration {iteration}: {status}")]
    Solver {
        /// The SCvx iteration.
        iteration: usize,
        /// The solver status.
        status: String,
    },
}

/// The `Infeasible` message in the user's units: the angle constraints
/// (`tilt`, `view_look`, `gimbal_pitch_*` in radians, `rate`, `gimbal_rate`
/// in rad/s) in degrees, the others
/// as they are (metres, m/s, newtons, or the unitless line-of-sight margin).
fn infeasible_text(constraint: &str, t_s: f64, value: f64, limit: f64) -> String {
    let unit = match constraint {
        "tilt" | "view_look" | "gimbal_pitch_max" | "gimbal_pitch_min" => Some("°"),
        "rate" | "gimbal_rate" => Some("°/s"),
        _ => None,
    };
    match unit {
        Some(u) => format!(
            "{constraint} at t = {t_s:.3} s is {:.2}{u}, limit {:.2}{u}",
            value.to_degrees(),
            limit.to_degrees()
        ),
        None => format!("{constraint} at t = {t_s:.3} s is {value:.6}, limit {limit:.6}"),
    }
}
