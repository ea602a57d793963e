//! From a [`SampledTrajectory`](crate::traj::SampledTrajectory) to what an
//! autopilot flies:
//!
//! - [`setpoints`]: a fixed-rate offboard stream (SET_POSITION_TARGET_LOCAL_NED
//!   or _GLOBAL_INT with position, velocity, acceleration, yaw and yaw rate),
//!   gimbal pitch / yaw (DO_GIMBAL_MANAGER_PITCHYAW) and camera triggers at the
//!   planned view times;
//! - [`mission`]: a MISSION_ITEM_INT list (take-off, Douglas–Peucker-thinned
//!   waypoints with bounded deviation, yaw, speed changes, gimbal, capture,
//!   RTL / land) in a PX4 or ArduPilot flavour;
//! - [`export`]: QGroundControl `.plan`, ArduPilot `QGC WPL 110`, setpoint CSV,
//!   GeoJSON and KML, written atomically.
//!
//! Every frame conversion goes through [`crate::frames`].

use std::path::PathBuf;

pub mod export;
pub mod fence;
pub mod limits;
pub mod mission;
pub mod setpoints;
pub mod synthetic;

pub use mission::{build_mission, MissionConfig, MissionEnd, MissionItem, MissionPlan};
pub use setpoints::{resample, SetpointConfig, SetpointFields, SetpointStream};

/// Which autopilot firmware the output is for; they differ in mission
/// conventions (ArduPilot: seq 0 is home, CONDITION_YAW; PX4: yaw in
/// NAV_WAYPOINT param4) and in their custom flight modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flavour {
    /// PX4 autopilot.
    Px4,
    /// ArduPilot Copter.
    ArduPilot,
}

impl Flavour {
    /// QGroundControl `firmwareType` (MAV_AUTOPILOT): 12 PX4, 3 ArduPilot.
    pub fn mav_autopilot(self) -> u8 {
        match self {
            Flavour::Px4 => 12,
            Flavour::ArduPilot => 3,
        }
    }
}

impl std::str::FromStr for Flavour {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "px4" => Ok(Flavour::Px4),
            "ardupilot" | "apm" | "arducopter" => Ok(Flavour::ArduPilot),
            _ => Err(format!(
                "unknown autopilot flavour {s:?}: expected px4 or ardupilot"
            )),
        }
    }
}

/// A failure to build or write an output from a trajectory.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The trajectory cannot be turned into output.
    #[error("trajectory: {0}")]
    Trajectory(String),
    /// A configuration value is out of range.
    #[error("{field}: {reason}")]
    Config {
        /// The configuration field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The mission does not fit the protocol (e.g. more than 65535 items).
    #[error("mission: {0}")]
    Mission(String),
    /// An output file could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A file read back (`.plan`, WPL) is malformed.
    #[error("{path}:{line}: {reason}")]
    Parse {
        /// The file (or `<text>` for in-memory input).
        path: PathBuf,
        /// 1-based line (0 when the whole document is at fault).
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Checks the invariants the MAVLink stage relies on: at least two samples,
/// strictly increasing finite times starting at 0, finite states.
pub fn validate_trajectory(traj: &crate::traj::SampledTrajectory) -> Result<(), ExportError> {
    let bad = |m: String| Err(ExportError::Trajectory(m));
    if traj.samples.len() < 2 {
        return bad(format!(
            "needs at least 2 samples, has {}",
            traj.samples.len()
        ));
    }
    for (i, w) in traj.samples.windows(2).enumerate() {
        if w[1].t_s.partial_cmp(&w[0].t_s) != Some(std::cmp::Ordering::Greater) {
            return bad(format!(
                "samples[{}].t_s = {} does not increase from samples[{i}].t_s = {}",
                i + 1,
                w[1].t_s,
                w[0].t_s
            ));
        }
    }
    for (i, s) in traj.samples.iter().enumerate() {
        let finite = s.t_s.is_finite()
            && s.position_enu_m.iter().all(|v| v.is_finite())
            && s.velocity_enu_m_s.iter().all(|v| v.is_finite())
            && s.accel_enu_m_s2.iter().all(|v| v.is_finite())
            && s.yaw_enu_rad.is_finite()
            && s.yaw_rate_rad_s.is_finite()
            && s.camera_pitch_rad.is_finite();
        if !finite {
            return bad(format!("samples[{i}] has a non-finite value: {s:?}"));
        }
    }
    for (i, v) in traj.views.iter().enumerate() {
        if !(v.t_s.is_finite() && v.t_s >= 0.0 && v.t_s <= traj.duration_s() + 1e-9) {
            return bad(format!(
                "views[{i}].t_s = {} is outside the trajectory's 0..={} s",
                v.t_s,
                traj.duration_s()
            ));
        }
    }
    Ok(())
}
