//! The trajectory problem: everything the optimiser is given, as plain values
//! (SI units; positions in the mission's local ENU frame).

use nalgebra::Point3;

use crate::scene::keepout::Ellipsoid;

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
    /// How the camera is carried: on a pitch gimbal (the default) or fixed to
    /// the body.
    pub camera: CameraMount,
}

/// How the camera is carried.
///
/// A gimbal is a stabilised pitch axis: the camera looks along the body's
/// heading (the horizontal projection of body x), pitched by the gimbal angle
/// φ from the horizon, whatever the body's roll and pitch. Body-fixed: the
/// camera is body x, so pitching the camera pitches the whole vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraMount {
    /// Camera along body +x (FLU).
    Body,
    /// A stabilised pitch gimbal with its limits.
    Gimbal {
        /// Lowest pitch from the horizon, rad (−π/2 straight down).
        pitch_min_rad: f64,
        /// Highest pitch from the horizon, rad (positive up).
        pitch_max_rad: f64,
        /// Largest pitch rate, rad/s.
        max_rate_rad_s: f64,
    },
}

impl Default for CameraMount {
    /// A gimbal from straight down to 30° up, 90°/s.
    fn default() -> Self {
        CameraMount::Gimbal {
            pitch_min_rad: -std::f64::consts::FRAC_PI_2,
            pitch_max_rad: 30f64.to_radians(),
            max_rate_rad_s: 90f64.to_radians(),
        }
    }
}

impl CameraMount {
    /// The gimbal's pitch range, rad (`[0, 0]` for a body-fixed camera).
    pub fn pitch_range_rad(&self) -> (f64, f64) {
        match *self {
            CameraMount::Body => (0.0, 0.0),
            CameraMount::Gimbal {
                pitch_min_rad,
                pitch_max_rad,
                ..
            } => (pitch_min_rad, pitch_max_rad),
        }
    }

    /// The gimbal's rate limit, rad/s (0 for a body-fixed camera).
    pub fn max_rate_rad_s(&self) -> f64 {
        match *self {
            CameraMount::Body => 0.0,
            CameraMount::Gimbal { max_rate_rad_s, .. } => max_rate_rad_s,
        }
    }

    /// Whether the camera is on a gimbal.
    pub fn is_gimbal(&self) -> bool {
        matches!(self, CameraMount::Gimbal { .. })
    }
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
            camera: CameraMount::default(),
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
