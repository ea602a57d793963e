//! Trajectory stage: the tour through the chosen views and the SCvx-optimised
//! 6-DoF trajectory (thesis ch. 4, §5.3.3).
//!
//! Input: a [`TrajectoryProblem`] (start, end, the views, the target, keep-out
//! ellipsoids, vehicle limits). [`solve`] orders the views ([`tour`]), then hands
//! the tour to SCvx ([`scvx`]), which builds an initial guess through it, runs on
//! the model of [`model`] discretised by [`discretize`], checks the result
//! between nodes ([`verify`]) and returns a
//! [`Trajectory`]; [`Trajectory::sampled`] turns it into the
//! [`SampledTrajectory`] the MAVLink stage consumes.
//!
//! The camera ([`CameraMount`]) is on a stabilised pitch gimbal by default: it
//! looks along the body's heading, pitched by the gimbal angle (a state of the
//! model, its rate a control, both within the gimbal's limits), so line of
//! sight and the views' look-at are met by yaw and gimbal, not by tilting the
//! vehicle. A body-fixed camera (along +x, FLU) stays available: then the
//! camera's pitch is the body's, within the tilt limit.
//!
//! Line of sight has two modes ([`LosMode`]): Problem 1 / 3 keeps the camera
//! on the target over the whole flight (eq. 4.12); Problem 2 / 4 (eqs.
//! 4.22–4.26) triggers it, and a slow-zone speed limit, only inside a ball of
//! `trigger_radius_m` around each view, as the state-triggered constraint
//! h(x) = −min(g(x), 0) · c(x) ≤ 0 with the trigger g(x) = ‖r − p_v‖²/R² − 1.
pub mod bench_problems;
pub mod csv;
pub mod discretize;
mod error;
pub mod model;
mod problem;
pub mod sampled;
pub mod scvx;
pub mod snap;
pub mod tour;
pub mod verify;

pub use error::TrajectoryError;
pub use problem::{CameraMount, LosMode, LosParams, PlannedView, TrajectoryProblem, VehicleParams};
pub use sampled::{CaptureKind, SampledTrajectory, TrajectorySample, ViewEvent};
pub use scvx::{IterationLog, ScvxSettings, SolveTiming, Trajectory, TrustUpdate};
pub use verify::{Tolerances, VerificationReport, Violation};

use crate::scene::keepout::{Ellipsoid, KeepOut};

/// The trajectory stage: orders the views ([`tour::of_problem`]), then
/// optimises and verifies the flight through them ([`scvx::solve`]).
pub fn solve(p: &TrajectoryProblem, set: &ScvxSettings) -> Result<Trajectory, TrajectoryError> {
    scvx::solve(p, &tour::of_problem(p), set)
}

/// The bounding ellipsoids of the scene stage's keep-out zones (target and
/// obstacles alike), in the order given.
pub fn keep_out_ellipsoids(zones: &[KeepOut]) -> Vec<Ellipsoid> {
    zones.iter().map(|z| z.ellipsoid).collect()
}
