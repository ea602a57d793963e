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
//!
//! [`Trajectory::sampled`] makes one of the optimiser's [`Trajectory`]: from
//! every node the nonlinear dynamics are integrated with the first-order-hold
//! controls at 200 Hz, and the samples interpolate linearly between those steps.

use nalgebra::{Point3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::discretize::propagate;
use super::model::{boresight, camera_axis_of, rotation, Control, State};
use super::scvx::Trajectory;

/// The step of [`Trajectory::dense`], s (200 Hz).
pub const DENSE_STEP_S: f64 = 0.005;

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

impl TrajectorySample {
    /// The camera axis, unit ENU: the heading [`Self::yaw_enu_rad`] pitched
    /// by [`Self::camera_pitch_rad`] (a gimbal's or, body-fixed, the body's).
    pub fn camera_dir_enu(&self) -> Vector3<f64> {
        let (sp, cp) = self.camera_pitch_rad.sin_cos();
        let (sy, cy) = self.yaw_enu_rad.sin_cos();
        Vector3::new(cp * cy, cp * sy, sp)
    }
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

/// The state and control at `t` between the [`Trajectory::dense`] samples `j`
/// and `j + 1` (linear; clamped to them).
pub(super) fn interpolate(fine: &[(f64, State, Control)], j: usize, t: f64) -> (State, Control) {
    let (ta, xa, ua) = &fine[j];
    let (tb, xb, ub) = &fine[(j + 1).min(fine.len() - 1)];
    let a = if tb > ta {
        ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (xa * (1.0 - a) + xb * a, ua * (1.0 - a) + ub * a)
}

impl Trajectory {
    /// The state and control from every node propagated by the nonlinear
    /// dynamics with the FOH controls every [`DENSE_STEP_S`] (each node once),
    /// with their times.
    pub fn dense(&self) -> Vec<(f64, State, Control)> {
        let mut fine = Vec::new();
        self.propagate_segments(DENSE_STEP_S, |k, t, x, u| {
            if t > 0.0 || k == 0 {
                fine.push((self.node_times_s[k] + t, *x, *u));
            }
        });
        fine
    }

    /// Each segment's node state propagated by the nonlinear dynamics under the
    /// FOH controls, in equal steps of at most `max_step_s`: `visit(k, t, x, u)`
    /// at `t` s into segment `k`, from 0 (the node) to the segment's end.
    pub fn propagate_segments(
        &self,
        max_step_s: f64,
        mut visit: impl FnMut(usize, f64, &State, &Control),
    ) {
        for k in 0..self.segment_dt_s.len() {
            let dt = self.segment_dt_s[k];
            let steps = (dt / max_step_s).ceil().max(1.0) as usize;
            propagate(
                &self.model,
                &self.states[k],
                &self.controls[k],
                &self.controls[k + 1],
                dt,
                steps,
                |t, x, u| visit(k, t, x, u),
            );
        }
    }

    /// The trajectory resampled at `rate_hz` (linear interpolation of
    /// [`Trajectory::dense`]), with a view event at every view node.
    pub fn sampled(&self, rate_hz: f64) -> SampledTrajectory {
        let rate = if rate_hz.is_finite() && rate_hz > 0.0 {
            rate_hz
        } else {
            10.0
        };
        let fine = self.dense();
        let tf = self.final_time_s();
        let count = (tf * rate).floor() as usize;
        let mut times: Vec<f64> = (0..=count).map(|i| i as f64 / rate).collect();
        if times.last().is_some_and(|t| tf - t > 1e-9) {
            times.push(tf);
        }
        let mut samples = Vec::with_capacity(times.len());
        let mut j = 0;
        for t in times {
            while j + 2 < fine.len() && fine[j + 1].0 < t {
                j += 1;
            }
            let (x, u) = interpolate(&fine, j, t);
            samples.push(self.sample_at(t, &x, &u));
        }
        let views = self
            .view_nodes
            .iter()
            .map(|&(k, v)| ViewEvent {
                t_s: self.node_times_s[k],
                view_id: v,
                position_enu_m: Point3::from(self.states[k].fixed_rows::<3>(0).into_owned()),
                look_at_enu_m: self.look_at_m[v],
                kind: CaptureKind::View,
            })
            .collect();
        SampledTrajectory { samples, views }
    }

    fn sample_at(&self, t: f64, x: &State, u: &Control) -> TrajectorySample {
        let q = x.fixed_rows::<4>(6).into_owned();
        let qn = q / q.norm();
        let f = self.model.f(x, u);
        let (c, _) = boresight(&qn);
        let cam = camera_axis_of(&self.model.camera, x);
        // heading ψ = atan2(c_y, c_x) of body x c = R e₁ (the camera's
        // heading on a gimbal too), ċ = R (ω × e₁)
        let om = x.fixed_rows::<3>(10).into_owned();
        let cdot = rotation(&qn) * Vector3::new(0.0, om.z, -om.y);
        let h2 = (c.x * c.x + c.y * c.y).max(1e-12);
        let yaw_rate = (c.x * cdot.y - c.y * cdot.x) / h2;
        let uq =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qn[0], qn[1], qn[2], qn[3]));
        TrajectorySample {
            t_s: t,
            position_enu_m: Point3::from(x.fixed_rows::<3>(0).into_owned()),
            velocity_enu_m_s: x.fixed_rows::<3>(3).into_owned(),
            accel_enu_m_s2: f.fixed_rows::<3>(3).into_owned(),
            attitude_wxyz: [uq.w, uq.i, uq.j, uq.k],
            yaw_enu_rad: c.y.atan2(c.x),
            yaw_rate_rad_s: yaw_rate,
            thrust_n: u[0],
            camera_pitch_rad: cam.z.atan2(cam.xy().norm()),
        }
    }
}
