//! A trajectory as the MAVLink stage consumes it: time-stamped samples of the
//! vehicle state in the local ENU frame, plus the instants at which a planned
//! view is taken. The optimiser produces it; resampling, exports, the safety
//! gate and the streamer read it.
//!
//! Frames: positions, velocities and accelerations in local ENU (x east,
//! y north, z up), metres and seconds, about the mission origin. Attitude is
//! the unit quaternion (scalar first, Hamilton) rotating body FLU vectors into
//! ENU. Yaw is the ENU heading of the body x axis, counter-clockwise from east
//! (yaw_ned = π/2 − yaw_enu is done in `frames`, nowhere else).

use nalgebra::{Point3, Vector3};
use serde::Serialize;

/// One sample of the planned flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectorySample {
    /// Time since the start of the trajectory, seconds.
    pub t_s: f64,
    /// Position, local ENU, metres.
    pub position_enu_m: Point3<f64>,
    /// Velocity, local ENU, m/s.
    pub velocity_enu_m_s: Vector3<f64>,
    /// Acceleration, local ENU, m/s².
    pub accel_enu_m_s2: Vector3<f64>,
    /// Attitude body FLU → ENU, unit quaternion [w, x, y, z].
    pub attitude_wxyz: [f64; 4],
    /// Heading of the body x axis in ENU, radians, counter-clockwise from east.
    pub yaw_enu_rad: f64,
    /// Yaw rate about ENU z, rad/s.
    pub yaw_rate_rad_s: f64,
    /// Collective thrust magnitude, newtons.
    pub thrust_n: f64,
    /// Camera (gimbal) pitch relative to the horizon, radians, negative looking down.
    pub camera_pitch_rad: f64,
}

/// Why an image is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CaptureKind {
    /// A view of the cover selection: the trajectory's waypoint, where the
    /// mission may hold before the picture.
    #[default]
    View,
    /// An image taken in passing on the way between views (it fills a gap in
    /// the coverage the views leave, see `plan::captures`): a pass-through
    /// waypoint, never held at.
    InPassing,
}

/// A planned image: where and when the camera is triggered.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ViewEvent {
    /// Time since the start of the trajectory, seconds.
    pub t_s: f64,
    /// Index of the view in the cover selection.
    pub view_id: usize,
    /// Camera position, local ENU, metres.
    pub position_enu_m: Point3<f64>,
    /// The point the camera looks at, local ENU, metres.
    pub look_at_enu_m: Point3<f64>,
    /// A view of the selection or an image in passing.
    pub kind: CaptureKind,
}

/// A planned flight, ready for resampling into MAVLink.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SampledTrajectory {
    /// Samples in increasing time, first at t = 0.
    pub samples: Vec<TrajectorySample>,
    /// Planned views in increasing time.
    pub views: Vec<ViewEvent>,
}

impl SampledTrajectory {
    /// Duration, seconds (0 for an empty trajectory).
    pub fn duration_s(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t_s)
    }

    /// Path length, metres (polyline through the samples).
    pub fn path_length_m(&self) -> f64 {
        self.samples
            .windows(2)
            .map(|w| (w[1].position_enu_m - w[0].position_enu_m).norm())
            .sum()
    }
}
