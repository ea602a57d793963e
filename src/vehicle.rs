//! The vehicle's limits, shared by the stages that keep a plan flyable: the
//! views stage (gimbal pitch, altitude, ground clearance), the trajectory
//! (mass, thrust, rates, speeds) and the safety gate. A mission file's
//! `[vehicle]` section maps onto [`VehicleSection`].

use serde::{Deserialize, Serialize};

use crate::traj::{CameraMount, VehicleParams};

/// `[vehicle]`: mass, inertia and limits (defaults: a ~1.5 kg quadrotor).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleSection {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia (body x, y, z), kg·m².
    pub inertia_diag_kg_m2: [f64; 3],
    /// Least collective thrust, N.
    pub thrust_min_n: f64,
    /// Largest collective thrust, N.
    pub thrust_max_n: f64,
    /// Largest tilt, degrees.
    pub max_tilt_deg: f64,
    /// Largest speed, m/s.
    pub max_speed_m_s: f64,
    /// Largest body rate, degrees/s.
    pub max_rate_deg_s: f64,
    /// Largest torque per axis, N·m.
    pub max_torque_nm: f64,
    /// Largest rate of change of thrust, N/s.
    pub max_thrust_rate_n_s: f64,
    /// Largest climb rate, m/s (the autopilot's, e.g. PX4 MPC_Z_VEL_MAX_UP;
    /// the emulator's 3); absent: only the speed limit.
    pub max_climb_m_s: Option<f64>,
    /// Largest descent rate, m/s (e.g. PX4 MPC_Z_VEL_MAX_DN; the emulator's
    /// 1.5); absent: only the speed limit.
    pub max_descent_m_s: Option<f64>,
    /// Lowest gimbal pitch, degrees (−90 = straight down).
    pub gimbal_pitch_min_deg: f64,
    /// Highest gimbal pitch, degrees (0 = horizontal, positive = up).
    pub gimbal_pitch_max_deg: f64,
    /// How the camera is carried: `"gimbal"` (a stabilised pitch axis, the
    /// default) or `"body"` (fixed along body x: the vehicle pitches to aim).
    pub camera_mount: CameraMountKind,
    /// Largest gimbal pitch rate, degrees/s.
    pub gimbal_rate_deg_s: f64,
    /// Highest allowed altitude, metres above the local frame's z = 0.
    pub max_alt_m: f64,
    /// Lowest allowed height above the ground under the target, metres.
    pub min_clearance_m: f64,
}

impl Default for VehicleSection {
    fn default() -> Self {
        let v = VehicleParams::default();
        Self {
            mass_kg: v.mass_kg,
            inertia_diag_kg_m2: v.inertia_diag_kg_m2,
            thrust_min_n: v.thrust_min_n,
            thrust_max_n: v.thrust_max_n,
            max_tilt_deg: v.max_tilt_rad.to_degrees(),
            max_speed_m_s: v.max_speed_m_s,
            max_rate_deg_s: v.max_rate_rad_s.to_degrees(),
            max_torque_nm: v.max_torque_nm,
            max_thrust_rate_n_s: v.max_thrust_rate_n_s,
            max_climb_m_s: None,
            max_descent_m_s: None,
            gimbal_pitch_min_deg: -90.0,
            gimbal_pitch_max_deg: 30.0,
            camera_mount: CameraMountKind::Gimbal,
            gimbal_rate_deg_s: v.camera.max_rate_rad_s().to_degrees(),
            max_alt_m: 120.0,
            min_clearance_m: 2.0,
        }
    }
}

/// `[vehicle] camera_mount`: how the camera is carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CameraMountKind {
    /// A stabilised pitch gimbal.
    #[default]
    Gimbal,
    /// Fixed along body x.
    Body,
}

impl CameraMountKind {
    /// The name the mission file uses.
    pub fn as_str(&self) -> &'static str {
        match self {
            CameraMountKind::Gimbal => "gimbal",
            CameraMountKind::Body => "body",
        }
    }
}

/// `Ok` when `x` is finite and positive, else (`field`, what was expected).
pub(crate) fn positive(field: &str, x: f64) -> Result<(), (String, String)> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("is {x}, expected > 0")))
    }
}

impl VehicleSection {
    /// The vehicle parameters in SI units.
    pub fn params(&self) -> VehicleParams {
        VehicleParams {
            mass_kg: self.mass_kg,
            inertia_diag_kg_m2: self.inertia_diag_kg_m2,
            thrust_min_n: self.thrust_min_n,
            thrust_max_n: self.thrust_max_n,
            max_tilt_rad: self.max_tilt_deg.to_radians(),
            max_speed_m_s: self.max_speed_m_s,
            max_rate_rad_s: self.max_rate_deg_s.to_radians(),
            max_torque_nm: self.max_torque_nm,
            max_thrust_rate_n_s: self.max_thrust_rate_n_s,
            max_climb_m_s: self.max_climb_m_s.unwrap_or(f64::INFINITY),
            max_descent_m_s: self.max_descent_m_s.unwrap_or(f64::INFINITY),
            camera: match self.camera_mount {
                CameraMountKind::Body => CameraMount::Body,
                CameraMountKind::Gimbal => CameraMount::Gimbal {
                    pitch_min_rad: self.gimbal_pitch_min_deg.to_radians(),
                    pitch_max_rad: self.gimbal_pitch_max_deg.to_radians(),
                    max_rate_rad_s: self.gimbal_rate_deg_s.to_radians(),
                },
            },
        }
    }

    /// Range checks; the error names the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        positive("vehicle.mass_kg", self.mass_kg)?;
        for (i, j) in self.inertia_diag_kg_m2.iter().enumerate() {
            positive(&format!("vehicle.inertia_diag_kg_m2[{i}]"), *j)?;
        }
        positive("vehicle.thrust_max_n", self.thrust_max_n)?;
        if !(self.thrust_min_n >= 0.0 && self.thrust_min_n < self.thrust_max_n) {
            return Err((
                "vehicle.thrust_min_n".into(),
                format!(
                    "is {}, expected 0 <= thrust_min_n < thrust_max_n ({})",
                    self.thrust_min_n, self.thrust_max_n
                ),
            ));
        }
        let hover = self.mass_kg * crate::traj::model::G0;
        if self.thrust_max_n <= hover {
            return Err((
                "vehicle.thrust_max_n".into(),
                format!(
                    "is {} N, below the {hover:.2} N needed to hover {} kg",
                    self.thrust_max_n, self.mass_kg
                ),
            ));
        }
        if !(self.max_tilt_deg > 0.0 && self.max_tilt_deg < 90.0) {
            return Err((
                "vehicle.max_tilt_deg".into(),
                format!("is {}, expected 0 < max_tilt_deg < 90", self.max_tilt_deg),
            ));
        }
        positive("vehicle.max_speed_m_s", self.max_speed_m_s)?;
        positive("vehicle.max_rate_deg_s", self.max_rate_deg_s)?;
        positive("vehicle.max_torque_nm", self.max_torque_nm)?;
        positive("vehicle.max_thrust_rate_n_s", self.max_thrust_rate_n_s)?;
        for (field, x) in [
            ("vehicle.max_climb_m_s", self.max_climb_m_s),
            ("vehicle.max_descent_m_s", self.max_descent_m_s),
        ] {
            if let Some(x) = x {
                positive(field, x)?;
            }
        }
        let lo = self.gimbal_pitch_min_deg;
        let hi = self.gimbal_pitch_max_deg;
        if !(lo.is_finite() && (-90.0..=90.0).contains(&lo)) {
            return Err((
                "vehicle.gimbal_pitch_min_deg".into(),
                format!("is {lo}, expected -90..=90"),
            ));
        }
        if !(hi.is_finite() && (-90.0..=90.0).contains(&hi) && hi >= lo) {
            return Err((
                "vehicle.gimbal_pitch_max_deg".into(),
                format!("is {hi}, expected gimbal_pitch_min_deg ({lo})..=90"),
            ));
        }
        positive("vehicle.gimbal_rate_deg_s", self.gimbal_rate_deg_s)?;
        if !self.max_alt_m.is_finite() {
            return Err((
                "vehicle.max_alt_m".into(),
                format!("is {}, expected a finite altitude", self.max_alt_m),
            ));
        }
        if !(self.min_clearance_m.is_finite() && self.min_clearance_m >= 0.0) {
            return Err((
                "vehicle.min_clearance_m".into(),
                format!("is {}, expected a number >= 0", self.min_clearance_m),
            ));
        }
        Ok(())
    }
}
