//! The `[vehicle]` and `[trajectory]` sections of a mission file.
//!
//! ```toml
//! [vehicle]
//! mass_kg = 1.5
//! inertia_diag_kg_m2 = [0.029, 0.029, 0.055]
//! thrust_min_n = 2.0
//! thrust_max_n = 30.0
//! max_tilt_deg = 35.0
//! max_speed_m_s = 5.0
//! max_rate_deg_s = 120.0
//! max_torque_nm = 0.5
//! max_thrust_rate_n_s = 60.0
//!
//! [trajectory]
//! nodes = 30
//! los_max_deg = 45.0        # camera axis within this of the target, whole flight
//! view_look_deg = 10.0      # camera axis within this of the view's look-at at its node
//! view_tolerance_m = 0.3
//! min_altitude_m = 1.0
//! segment_time_min_s = 0.05
//! segment_time_max_s = 3.0
//! max_iterations = 40
//! sample_rate_hz = 20.0
//! los_mode = "always"       # or "triggered": LoS + slow zone only near the views
//! slow_zone_radius_m = 3.0  # trigger / slow zone radius around each view
//! slow_zone_speed_m_s = 1.5 # speed limit inside a slow zone
//! slow_zone_max_tilt_deg = 5.0 # triggered: largest body tilt a view may need (camera pitch beyond view_look_deg)
//! # start_m = [x, y, z]   # optional take-off / hover point, ENU m (default: chosen by `plan`)
//! # end_m = [x, y, z]     # optional end point (default: the start)
//!
//! [trajectory.tolerances]   # allowed excess per constraint when the plan is verified at 100 Hz
//! check_dt_s = 0.01         # largest verification step, s (≤ 0.01: at least 100 Hz)
//! keep_out_m = 0.05         # depth inside a keep-out ellipsoid, m
//! line_of_sight = 0.001     # c₁ = cos(los_max) − cos(angle to the target), no unit
//! speed_m_s = 0.02          # speed, climb, descent, slow-zone speed
//! rate_deg_s = 1.146        # body rate (0.02 rad/s)
//! tilt_deg = 0.286          # tilt (0.005 rad)
//! altitude_m = 0.01         # lowest / highest altitude
//! defect_m = 0.01           # position jump between a propagated segment and its next node
//! defect_attitude = 0.001   # attitude jump there (quaternion components)
//! view_position_m = 0.01    # a view node's distance beyond view_tolerance_m
//! view_look_deg = 0.286     # a view node's camera angle beyond view_look_deg (0.005 rad)
//! control_rel = 0.0001      # thrust, torque and thrust-rate bounds, relative
//! ```

use serde::{Deserialize, Serialize};

use nalgebra::Point3;

use crate::scene::keepout::Ellipsoid;
use crate::traj::{LosMode, LosParams, PlannedView, ScvxSettings, Tolerances, TrajectoryProblem};
use crate::vehicle::{positive, VehicleSection};

/// `los_mode` of the `[trajectory]` section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LosModeSetting {
    /// Line of sight over the whole flight (Problem 1).
    #[default]
    Always,
    /// Line of sight and the slow zone only inside the trigger zones (Problem 2).
    Triggered,
}

/// `[trajectory]`: SCvx discretisation and the camera constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySection {
    /// Number of nodes N (at least views + 2).
    pub nodes: usize,
    /// Line-of-sight cone half-angle over the whole flight, degrees.
    pub los_max_deg: f64,
    /// Camera-axis tolerance at a view's node, degrees.
    pub view_look_deg: f64,
    /// Largest distance of a view node from its view, m.
    pub view_tolerance_m: f64,
    /// Lowest altitude, ENU z m.
    pub min_altitude_m: f64,
    /// Shortest segment, s.
    pub segment_time_min_s: f64,
    /// Longest segment, s.
    pub segment_time_max_s: f64,
    /// Largest number of SCvx iterations.
    pub max_iterations: usize,
    /// Rate of the sampled trajectory, Hz.
    pub sample_rate_hz: f64,
    /// Where line of sight is required.
    pub los_mode: LosModeSetting,
    /// Radius of the trigger / slow zone around each view, m.
    pub slow_zone_radius_m: f64,
    /// Speed limit inside a slow zone, m/s.
    pub slow_zone_speed_m_s: f64,
    /// Triggered mode with a body-fixed camera (`vehicle.camera_mount =
    /// "body"`): the largest body tilt, degrees, that a view inside a slow
    /// zone may require. The camera's boresight is body x, so a view whose
    /// camera points |e| below (or above) the horizon
    /// needs the body pitched by at least |e| − `view_look_deg`; near hover a
    /// tilt θ accelerates the vehicle horizontally at g·tan θ (5° ≈ 0.86 m/s²),
    /// which the slow-zone speed limit absorbs only briefly. `plan` leaves out
    /// the candidates that would need more (reason
    /// `pitched_beyond_slow_zone_tilt` in plan.json). Unused in `always` mode
    /// and on a gimbal.
    pub slow_zone_max_tilt_deg: f64,
    /// Take-off (hover) point, ENU m; None: `scanplan plan` picks a clear one.
    pub start_m: Option<[f64; 3]>,
    /// End point, ENU m; None: the start.
    pub end_m: Option<[f64; 3]>,
    /// `[trajectory.tolerances]`: what the verification allows.
    pub tolerances: TolerancesSection,
}

/// `[trajectory.tolerances]`: the allowed excess of each constraint when a
/// plan is verified between its nodes (`traj::verify`), in mission units;
/// the defaults are [`Tolerances::default`]. A plan with any constraint
/// beyond its limit by more than this is not flown as the SCvx plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TolerancesSection {
    /// Largest verification step, s (≤ 0.01: at least 100 Hz).
    pub check_dt_s: f64,
    /// Depth inside a keep-out ellipsoid, m.
    pub keep_out_m: f64,
    /// Line of sight: c₁ = cos(los_max) − cos(angle to the target), no unit.
    pub line_of_sight: f64,
    /// Speed, climb, descent and slow-zone speed, m/s.
    pub speed_m_s: f64,
    /// Body rate, degrees/s.
    pub rate_deg_s: f64,
    /// Tilt, degrees.
    pub tilt_deg: f64,
    /// Lowest and highest altitude, m.
    pub altitude_m: f64,
    /// Position defect at a node, m.
    pub defect_m: f64,
    /// Attitude defect at a node (quaternion components).
    pub defect_attitude: f64,
    /// A view node's distance beyond `trajectory.view_tolerance_m`, m.
    pub view_position_m: f64,
    /// A view node's camera angle beyond `trajectory.view_look_deg`, degrees.
    pub view_look_deg: f64,
    /// Thrust, torque and thrust-rate bounds, relative.
    pub control_rel: f64,
}

impl Default for TolerancesSection {
    fn default() -> Self {
        let t = Tolerances::default();
        Self {
            check_dt_s: t.check_dt_s,
            keep_out_m: t.keep_out_m,
            line_of_sight: t.line_of_sight,
            speed_m_s: t.speed_m_s,
            rate_deg_s: t.rate_rad_s.to_degrees(),
            tilt_deg: t.tilt_rad.to_degrees(),
            altitude_m: t.altitude_m,
            defect_m: t.defect_m,
            defect_attitude: t.defect_q,
            view_position_m: t.view_m,
            view_look_deg: t.view_rad.to_degrees(),
            control_rel: t.control_rel,
        }
    }
}

impl TolerancesSection {
    /// The verification tolerances in SI units (radians).
    pub fn tolerances(&self) -> Tolerances {
        Tolerances {
            check_dt_s: self.check_dt_s,
            keep_out_m: self.keep_out_m,
            line_of_sight: self.line_of_sight,
            speed_m_s: self.speed_m_s,
            rate_rad_s: self.rate_deg_s.to_radians(),
            tilt_rad: self.tilt_deg.to_radians(),
            altitude_m: self.altitude_m,
            defect_m: self.defect_m,
            defect_q: self.defect_attitude,
            view_m: self.view_position_m,
            view_rad: self.view_look_deg.to_radians(),
            control_rel: self.control_rel,
        }
    }

    /// Range checks; the error names the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let dt = self.check_dt_s;
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.01) {
            return Err((
                "trajectory.tolerances.check_dt_s".into(),
                format!("is {dt}, expected 0 < check_dt_s <= 0.01 (at least 100 Hz)"),
            ));
        }
        for (f, v) in [
            ("keep_out_m", self.keep_out_m),
            ("line_of_sight", self.line_of_sight),
            ("speed_m_s", self.speed_m_s),
            ("rate_deg_s", self.rate_deg_s),
            ("tilt_deg", self.tilt_deg),
            ("altitude_m", self.altitude_m),
            ("defect_m", self.defect_m),
            ("defect_attitude", self.defect_attitude),
            ("view_position_m", self.view_position_m),
            ("view_look_deg", self.view_look_deg),
            ("control_rel", self.control_rel),
        ] {
            positive(&format!("trajectory.tolerances.{f}"), v)?;
        }
        Ok(())
    }
}

impl Default for TrajectorySection {
    fn default() -> Self {
        let los = LosParams::default();
        Self {
            nodes: 30,
            los_max_deg: los.psi_max_rad.to_degrees(),
            view_look_deg: los.view_psi_rad.to_degrees(),
            view_tolerance_m: 0.3,
            min_altitude_m: 1.0,
            segment_time_min_s: 0.05,
            segment_time_max_s: 3.0,
            max_iterations: 40,
            sample_rate_hz: 20.0,
            los_mode: LosModeSetting::Always,
            slow_zone_radius_m: los.trigger_radius_m,
            slow_zone_speed_m_s: los.slow_speed_m_s,
            slow_zone_max_tilt_deg: 5.0,
            start_m: None,
            end_m: None,
            tolerances: TolerancesSection::default(),
        }
    }
}

impl TrajectorySection {
    /// The line-of-sight settings in radians.
    pub fn los(&self) -> LosParams {
        LosParams {
            psi_max_rad: self.los_max_deg.to_radians(),
            view_psi_rad: self.view_look_deg.to_radians(),
            mode: match self.los_mode {
                LosModeSetting::Always => LosMode::Always,
                LosModeSetting::Triggered => LosMode::Triggered,
            },
            trigger_radius_m: self.slow_zone_radius_m,
            slow_speed_m_s: self.slow_zone_speed_m_s,
        }
    }

    /// The optimiser's input for these settings and the given geometry (ENU m).
    pub fn problem(
        &self,
        vehicle: &VehicleSection,
        start_m: Point3<f64>,
        end_m: Point3<f64>,
        views: Vec<PlannedView>,
        target_centre_m: Point3<f64>,
        keep_outs: Vec<Ellipsoid>,
    ) -> TrajectoryProblem {
        TrajectoryProblem {
            start_m,
            end_m,
            views,
            target_centre_m,
            keep_outs,
            vehicle: vehicle.params(),
            los: self.los(),
            min_altitude_m: self.min_altitude_m,
            view_tolerance_m: self.view_tolerance_m,
            nodes: self.nodes,
            segment_time_bounds_s: (self.segment_time_min_s, self.segment_time_max_s),
            max_altitude_m: vehicle.max_alt_m,
            keep_view_order: false,
            keep_out_names: Vec::new(),
        }
    }

    /// SCvx settings (defaults, with this section's iteration limit and
    /// verification tolerances).
    pub fn settings(&self) -> ScvxSettings {
        ScvxSettings {
            max_iterations: self.max_iterations,
            tolerances: self.tolerances.tolerances(),
            ..ScvxSettings::default()
        }
    }

    /// Range checks; the error names the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(3..=2000).contains(&self.nodes) {
            return Err((
                "trajectory.nodes".into(),
                format!("is {}, expected 3..=2000", self.nodes),
            ));
        }
        for (f, v) in [
            ("trajectory.los_max_deg", self.los_max_deg),
            ("trajectory.view_look_deg", self.view_look_deg),
        ] {
            if !(v > 0.0 && v < 90.0) {
                return Err((f.into(), format!("is {v}, expected 0 < angle < 90")));
            }
        }
        positive("trajectory.view_tolerance_m", self.view_tolerance_m)?;
        if !self.min_altitude_m.is_finite() {
            return Err((
                "trajectory.min_altitude_m".into(),
                format!("is {}, expected a finite number", self.min_altitude_m),
            ));
        }
        positive("trajectory.segment_time_min_s", self.segment_time_min_s)?;
        if !(self.segment_time_max_s.is_finite()
            && self.segment_time_max_s > self.segment_time_min_s)
        {
            return Err((
                "trajectory.segment_time_max_s".into(),
                format!(
                    "is {}, expected > segment_time_min_s ({})",
                    self.segment_time_max_s, self.segment_time_min_s
                ),
            ));
        }
        if !(1..=1000).contains(&self.max_iterations) {
            return Err((
                "trajectory.max_iterations".into(),
                format!("is {}, expected 1..=1000", self.max_iterations),
            ));
        }
        positive("trajectory.slow_zone_radius_m", self.slow_zone_radius_m)?;
        positive("trajectory.slow_zone_speed_m_s", self.slow_zone_speed_m_s)?;
        let t = self.slow_zone_max_tilt_deg;
        if !(t.is_finite() && (0.0..90.0).contains(&t)) {
            return Err((
                "trajectory.slow_zone_max_tilt_deg".into(),
                format!("is {t}, expected 0 <= slow_zone_max_tilt_deg < 90"),
            ));
        }
        for (f, p) in [
            ("trajectory.start_m", self.start_m),
            ("trajectory.end_m", self.end_m),
        ] {
            if let Some(p) = p {
                if !p.iter().all(|x| x.is_finite()) {
                    return Err((f.into(), format!("is {p:?}, expected finite ENU metres")));
                }
            }
        }
        positive("trajectory.sample_rate_hz", self.sample_rate_hz)?;
        self.tolerances.validate()
    }
}
