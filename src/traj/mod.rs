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
//! The camera is fixed to the body along +x (FLU); its pitch relative to the
//! horizon is the pitch of the body x axis. (A gimbal is not modelled: line of
//! sight is met by the attitude of the whole body, within the tilt limit.)
//!
//! Line of sight has two modes ([`LosMode`]): Problem 1 / 3 keeps the camera
//! on the target over the whole flight (eq. 4.12); Problem 2 / 4 (eqs.
//! 4.22–4.26) triggers it, and a slow-zone speed limit, only inside a ball of
//! `trigger_radius_m` around each view, as the state-triggered constraint
//! h(x) = −min(g(x), 0) · c(x) ≤ 0 with the trigger g(x) = ‖r − p_v‖²/R² − 1.
pub mod bench_problems;
pub mod csv;
pub mod discretize;
pub mod guess;
pub mod model;
pub mod sampled;
pub mod scvx;
pub mod snap;
pub mod tour;
pub mod verify;

use nalgebra::Point3;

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

/// Mass, inertia and limits of the vehicle (SI units, body FLU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia about body x, y, z, kg·m².
    pub inertia_diag_kg_m2: [f64; 3],
    /// Least collective thrust, N.
    pub thrust_min_n: f64,
    /// Largest collective thrust, N.
    pub thrust_max_n: f64,
    /// Largest tilt of the thrust axis from vertical, rad (eq. 4.7).
    pub max_tilt_rad: f64,
    /// Largest speed, m/s (eq. 4.6).
    pub max_speed_m_s: f64,
    /// Largest body rate, rad/s (eq. 4.8).
    pub max_rate_rad_s: f64,
    /// Largest torque per body axis, N·m (eq. 4.15).
    pub max_torque_nm: f64,
    /// Largest rate of change of thrust, N/s (eq. 4.14).
    pub max_thrust_rate_n_s: f64,
    /// Largest climb rate (ENU v_z), m/s; infinite: no limit beyond the speed.
    pub max_climb_m_s: f64,
    /// Largest descent rate (−v_z), m/s; infinite: no limit beyond the speed.
    pub max_descent_m_s: f64,
}

impl Default for VehicleParams {
    /// A ~1.5 kg quadrotor (thrust-to-weight about 2).
    fn default() -> Self {
        Self {
            mass_kg: 1.5,
            inertia_diag_kg_m2: [0.029, 0.029, 0.055],
            thrust_min_n: 2.0,
            thrust_max_n: 30.0,
            max_tilt_rad: 35f64.to_radians(),
            max_speed_m_s: 5.0,
            max_rate_rad_s: 120f64.to_radians(),
            max_torque_nm: 0.5,
            max_thrust_rate_n_s: 60.0,
            max_climb_m_s: f64::INFINITY,
            max_descent_m_s: f64::INFINITY,
        }
    }
}

/// Where line of sight is required.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LosMode {
    /// Over the whole flight (Problem 1 / 3, eq. 4.12).
    #[default]
    Always,
    /// Only inside the trigger zones around the views, together with the slow
    /// zone speed limit (Problem 2 / 4, eqs. 4.22–4.26).
    Triggered,
}

/// Line-of-sight settings (eqs. 4.10–4.12; 4.22–4.26 when triggered).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LosParams {
    /// Largest angle between the camera axis and the direction to the target, rad.
    pub psi_max_rad: f64,
    /// Largest angle between the camera axis and the view's look-at at a view node, rad.
    pub view_psi_rad: f64,
    /// Whole flight or triggered near the views.
    pub mode: LosMode,
    /// Radius of the trigger / slow zone around each view, m (triggered mode).
    pub trigger_radius_m: f64,
    /// Speed limit inside a trigger zone, m/s (triggered mode).
    pub slow_speed_m_s: f64,
}

impl Default for LosParams {
    fn default() -> Self {
        Self {
            psi_max_rad: 45f64.to_radians(),
            view_psi_rad: 10f64.to_radians(),
            mode: LosMode::Always,
            trigger_radius_m: 3.0,
            slow_speed_m_s: 1.5,
        }
    }
}

/// A view to be taken: a waypoint where the camera looks at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedView {
    /// Camera position, ENU m.
    pub position_m: Point3<f64>,
    /// The point the camera looks at, ENU m.
    pub look_at_m: Point3<f64>,
}

/// Everything the trajectory optimiser needs, as plain values.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryProblem {
    /// Start position (at rest, level), ENU m.
    pub start_m: Point3<f64>,
    /// End position (at rest, level), ENU m.
    pub end_m: Point3<f64>,
    /// The views, in any order (the tour orders them).
    pub views: Vec<PlannedView>,
    /// The line-of-sight target, ENU m.
    pub target_centre_m: Point3<f64>,
    /// Keep-out ellipsoids (eq. 4.9).
    pub keep_outs: Vec<Ellipsoid>,
    /// Vehicle parameters.
    pub vehicle: VehicleParams,
    /// Line-of-sight settings.
    pub los: LosParams,
    /// Lowest altitude between the start and the end, ENU z m.
    pub min_altitude_m: f64,
    /// Largest distance of a view node from its view, m.
    pub view_tolerance_m: f64,
    /// Number of nodes N (≥ number of views + 2).
    pub nodes: usize,
    /// Bounds of a segment's duration, s (time dilation, eq. 4.35).
    pub segment_time_bounds_s: (f64, f64),
    /// Highest altitude, ENU z m (`f64::INFINITY`: none).
    pub max_altitude_m: f64,
    /// Visit the views in the given order instead of ordering them by the tour
    /// (gates of a race course).
    pub keep_view_order: bool,
    /// A name per keep-out zone for reports (same order as `keep_outs`; a
    /// missing name is reported as `keep_out[i]`).
    pub keep_out_names: Vec<String>,
}

impl Default for TrajectoryProblem {
    /// An empty hop from the origin to itself at 2 m (no views, no zones),
    /// 20 nodes: fill in the geometry.
    fn default() -> Self {
        Self {
            start_m: Point3::new(0.0, 0.0, 2.0),
            end_m: Point3::new(0.0, 0.0, 2.0),
            views: Vec::new(),
            target_centre_m: Point3::new(0.0, 0.0, 2.0),
            keep_outs: Vec::new(),
            vehicle: VehicleParams::default(),
            los: LosParams::default(),
            min_altitude_m: 0.5,
            view_tolerance_m: 0.3,
            nodes: 20,
            segment_time_bounds_s: (0.05, 3.0),
            max_altitude_m: f64::INFINITY,
            keep_view_order: false,
            keep_out_names: Vec::new(),
        }
    }
}

impl TrajectoryProblem {
    /// The report name of keep-out zone `i`: `keep_out[i]`, with its given
    /// name in parentheses when there is one.
    pub fn keep_out_name(&self, i: usize) -> String {
        match self.keep_out_names.get(i) {
            Some(n) if !n.is_empty() => format!("keep_out[{i}] ({n})"),
            _ => format!("keep_out[{i}]"),
        }
    }
}

/// A failure of the trajectory stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A constraint cannot be met (or is not met by the converged plan).
    #[error("infeasible: {constraint} at t = {t_s:.3} s is {value:.6}, limit {limit:.6}")]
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
