//! Resampling a trajectory into a fixed-rate offboard setpoint stream.
//!
//! The trajectory is evaluated at `t_k = k / rate_hz`: position by cubic
//! Hermite interpolation between the two bracketing samples (it uses their
//! velocities, so a coarse optimiser grid still gives a smooth path),
//! velocity, acceleration, yaw rate and camera pitch linearly, yaw along the
//! shorter arc. Everything is then converted to NED in [`crate::frames`].
//!
//! Gimbal: the stream carries the trajectory's camera pitch with zero yaw
//! relative to the vehicle (the optimiser points the body at the target); at a
//! view the trigger carries the exact pitch / yaw from the camera position to
//! the view's look-at point, relative to the vehicle heading at that instant.

use mavlink::dialects::ardupilotmega::{
    GimbalManagerFlags, MavCmd, MavFrame, MavMessage, PositionTargetTypemask, COMMAND_LONG_DATA,
    SET_POSITION_TARGET_GLOBAL_INT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::{Point3, Vector3};

use super::{validate_trajectory, ExportError};
use crate::frames::{self, AltitudeFrame, Geodetic, LocalFrame};
use crate::traj::{SampledTrajectory, TrajectorySample};

/// Which fields of SET_POSITION_TARGET_* the vehicle should use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetpointFields {
    /// x, y, z.
    pub position: bool,
    /// vx, vy, vz (feed-forward).
    pub velocity: bool,
    /// afx, afy, afz (feed-forward).
    pub acceleration: bool,
    /// yaw.
    pub yaw: bool,
    /// yaw_rate.
    pub yaw_rate: bool,
}

impl Default for SetpointFields {
    /// Everything: type_mask 0x0000.
    fn default() -> Self {
        Self {
            position: true,
            velocity: true,
            acceleration: true,
            yaw: true,
            yaw_rate: true,
        }
    }
}

impl SetpointFields {
    /// The POSITION_TARGET_TYPEMASK: a set bit means "ignore this field".
    /// All fields → 0x0000; position only → 0x0DF8; pos+vel+acc → 0x0C00.
    pub fn type_mask(&self) -> PositionTargetTypemask {
        use PositionTargetTypemask as M;
        let mut m = M::empty();
        if !self.position {
            m |= M::POSITION_TARGET_TYPEMASK_X_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Z_IGNORE;
        }
        if !self.velocity {
            m |= M::POSITION_TARGET_TYPEMASK_VX_IGNORE
                | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
                | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE;
        }
        if !self.acceleration {
            m |= M::POSITION_TARGET_TYPEMASK_AX_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE;
        }
        if !self.yaw {
            m |= M::POSITION_TARGET_TYPEMASK_YAW_IGNORE;
        }
        if !self.yaw_rate {
            m |= M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
        }
        m
    }
}

/// How to resample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointConfig {
    /// Stream rate, Hz (PX4 needs ≥ 2 Hz; 20–50 Hz is usual).
    pub rate_hz: f64,
    /// Fields the vehicle should use.
    pub fields: SetpointFields,
    /// Gimbal command every this many setpoints (0 = only at views).
    pub gimbal_every: usize,
}

impl Default for SetpointConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            fields: SetpointFields::default(),
            gimbal_every: 10,
        }
    }
}

/// One setpoint, in the frames MAVLink wants.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Setpoint {
    /// Time since the start of the stream, seconds.
    pub t_s: f64,
    /// Position, local NED about the origin, metres.
    pub position_ned_m: Vector3<f64>,
    /// Velocity, NED, m/s.
    pub velocity_ned_m_s: Vector3<f64>,
    /// Acceleration, NED, m/s².
    pub accel_ned_m_s2: Vector3<f64>,
    /// Heading, NED (clockwise from north), radians in (−π, π].
    pub yaw_ned_rad: f64,
    /// Yaw rate about NED down, rad/s.
    pub yaw_rate_ned_rad_s: f64,
    /// The same position in WGS84.
    pub geo: Geodetic,
    /// Gimbal pitch, radians, negative down.
    pub gimbal_pitch_rad: f64,
    /// Gimbal yaw relative to the vehicle heading, radians (positive clockwise).
    pub gimbal_yaw_rad: f64,
}

/// A camera trigger at a planned view.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CameraTrigger {
    /// Time since the start, seconds.
    pub t_s: f64,
    /// The view's id in the cover selection.
    pub view_id: usize,
    /// Index of the setpoint at or after `t_s` with which it is sent.
    pub setpoint_index: usize,
    /// Gimbal pitch toward the look-at point, radians, negative down.
    pub gimbal_pitch_rad: f64,
    /// Gimbal yaw toward the look-at point relative to the vehicle heading, radians.
    pub gimbal_yaw_rad: f64,
}

/// The resampled stream.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SetpointStream {
    /// Rate, Hz.
    pub rate_hz: f64,
    /// Fields the vehicle should use.
    #[serde(skip)]
    pub fields: SetpointFields,
    /// Gimbal command period in setpoints (0 = only at views).
    pub gimbal_every: usize,
    /// Setpoints at `k / rate_hz`, the last at the trajectory's end.
    pub setpoints: Vec<Setpoint>,
    /// Camera triggers in time order.
    pub triggers: Vec<CameraTrigger>,
}

fn lerp(a: f64, b: f64, s: f64) -> f64 {
    a + (b - a) * s
}

/// The trajectory's state at `t_s` (clamped to its time span); see the module
/// doc for the interpolation. Needs a validated trajectory (≥ 2 samples).
pub fn sample_at(traj: &SampledTrajectory, t_s: f64) -> TrajectorySample {
    let s = &traj.samples;
    let t = t_s.clamp(s[0].t_s, s[s.len() - 1].t_s);
    // First sample with time > t, kept within 1..len-1 so (i-1, i) brackets t.
    let i = s.partition_point(|x| x.t_s <= t).clamp(1, s.len() - 1);
    let (a, b) = (&s[i - 1], &s[i]);
    let h = b.t_s - a.t_s;
    let u = ((t - a.t_s) / h).clamp(0.0, 1.0);
    let (u2, u3) = (u * u, u * u * u);
    let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    let h10 = u3 - 2.0 * u2 + u;
    let h01 = -2.0 * u3 + 3.0 * u2;
    let h11 = u3 - u2;
    let p = a.position_enu_m.coords * h00
        + a.velocity_enu_m_s * (h10 * h)
        + b.position_enu_m.coords * h01
        + b.velocity_enu_m_s * (h11 * h);
    let dyaw = frames::wrap_pi(b.yaw_enu_rad - a.yaw_enu_rad);
    TrajectorySample {
        t_s: t,
        position_enu_m: Point3::from(p),
        velocity_enu_m_s: a.velocity_enu_m_s.lerp(&b.velocity_enu_m_s, u),
        accel_enu_m_s2: a.accel_enu_m_s2.lerp(&b.accel_enu_m_s2, u),
        attitude_wxyz: if u < 0.5 {
            a.attitude_wxyz
        } else {
            b.attitude_wxyz
        },
        yaw_enu_rad: frames::wrap_pi(a.yaw_enu_rad + dyaw * u),
        yaw_rate_rad_s: lerp(a.yaw_rate_rad_s, b.yaw_rate_rad_s, u),
        thrust_n: lerp(a.thrust_n, b.thrust_n, u),
        camera_pitch_rad: lerp(a.camera_pitch_rad, b.camera_pitch_rad, u),
    }
}

/// Gimbal (pitch, yaw relative to the vehicle heading) that aims the camera
/// from `from` at `to` with the vehicle heading `vehicle_yaw_enu_rad`; radians,
/// NED sense (yaw positive clockwise).
pub fn aim_gimbal(from: &Point3<f64>, to: &Point3<f64>, vehicle_yaw_enu_rad: f64) -> (f64, f64) {
    let d = to - from;
    let horiz = d.x.hypot(d.y);
    let pitch = d.z.atan2(horiz);
    if horiz < 1e-9 {
        return (pitch, 0.0);
    }
    let cam_yaw_enu = d.y.atan2(d.x);
    // ENU yaw is counter-clockwise; gimbal yaw is clockwise.
    let rel = frames::wrap_pi(-(cam_yaw_enu - vehicle_yaw_enu_rad));
    (pitch, rel)
}

/// Converts one ENU sample into a setpoint.
pub fn to_setpoint(frame: &LocalFrame, s: &TrajectorySample) -> Setpoint {
    Setpoint {
        t_s: s.t_s,
        position_ned_m: frames::enu_to_ned(&s.position_enu_m.coords),
        velocity_ned_m_s: frames::enu_to_ned(&s.velocity_enu_m_s),
        accel_ned_m_s2: frames::enu_to_ned(&s.accel_enu_m_s2),
        yaw_ned_rad: frames::yaw_enu_to_ned(s.yaw_enu_rad),
        yaw_rate_ned_rad_s: frames::yaw_rate_enu_to_ned(s.yaw_rate_rad_s),
        geo: frame.enu_to_geodetic(&s.position_enu_m),
        gimbal_pitch_rad: s.camera_pitch_rad,
        gimbal_yaw_rad: 0.0,
    }
}

/// Resamples `traj` at `cfg.rate_hz` into NED setpoints and camera triggers.
pub fn resample(
    traj: &SampledTrajectory,
    frame: &LocalFrame,
    cfg: &SetpointConfig,
) -> Result<SetpointStream, ExportError> {
    validate_trajectory(traj)?;
    if !(cfg.rate_hz.is_finite() && (1.0..=1000.0).contains(&cfg.rate_hz)) {
        return Err(ExportError::Config {
            field: "rate_hz",
            reason: format!("is {}, expected 1..=1000 Hz", cfg.rate_hz),
        });
    }
    let dur = traj.duration_s();
    let t0 = traj.samples[0].t_s;
    let n = ((dur - t0) * cfg.rate_hz).ceil() as usize;
    let setpoints: Vec<Setpoint> = (0..=n)
        .map(|k| {
            let t = (t0 + k as f64 / cfg.rate_hz).min(dur);
            to_setpoint(frame, &sample_at(traj, t))
        })
        .collect();
    let triggers = traj
        .views
        .iter()
        .map(|v| {
            let s = sample_at(traj, v.t_s);
            let (pitch, yaw) = aim_gimbal(&v.position_enu_m, &v.look_at_enu_m, s.yaw_enu_rad);
            let k = (((v.t_s - t0) * cfg.rate_hz).ceil() as usize).min(n);
            CameraTrigger {
                t_s: v.t_s,
                view_id: v.view_id,
                setpoint_index: k,
                gimbal_pitch_rad: pitch,
                gimbal_yaw_rad: yaw,
            }
        })
        .collect();
    Ok(SetpointStream {
        rate_hz: cfg.rate_hz,
        fields: cfg.fields,
        gimbal_every: cfg.gimbal_every,
        setpoints,
        triggers,
    })
}

/// `position_target!(sp, fields, time_boot_ms, target => DATA { own fields })`: the
/// SET_POSITION_TARGET_* struct `DATA` for setpoint `sp`, with the fields both messages
/// share (time, velocity, acceleration, yaw, type mask, target) and the message's own
/// position and frame fields.
macro_rules! position_target {
    ($sp:expr, $fields:expr, $time_boot_ms:expr, $target:expr => $data:ident { $($own:tt)* }) => {{
        let (sp, target): (&Setpoint, (u8, u8)) = ($sp, $target);
        let (v, a) = (sp.velocity_ned_m_s, sp.accel_ned_m_s2);
        $data {
            time_boot_ms: $time_boot_ms,
            vx: v.x as f32,
            vy: v.y as f32,
            vz: v.z as f32,
            afx: a.x as f32,
            afy: a.y as f32,
            afz: a.z as f32,
            yaw: sp.yaw_ned_rad as f32,
            yaw_rate: sp.yaw_rate_ned_rad_s as f32,
            type_mask: $fields.type_mask(),
            target_system: target.0,
            target_component: target.1,
            $($own)*
        }
    }};
}

/// SET_POSITION_TARGET_LOCAL_NED for `sp` (frame LOCAL_NED, the origin's NED).
pub fn local_ned_message(
    sp: &Setpoint,
    fields: SetpointFields,
    time_boot_ms: u32,
    target: (u8, u8),
) -> MavMessage {
    let p = sp.position_ned_m;
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(position_target!(
        sp, fields, time_boot_ms, target => SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: p.x as f32,
            y: p.y as f32,
            z: p.z as f32,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        }
    ))
}

/// SET_POSITION_TARGET_GLOBAL_INT for `sp`, altitude relative to home or AMSL.
#[allow(deprecated)] // the _INT frames: what PX4 requires
pub fn global_int_message(
    sp: &Setpoint,
    fields: SetpointFields,
    frame: &LocalFrame,
    alt: AltitudeFrame,
    time_boot_ms: u32,
    target: (u8, u8),
) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_GLOBAL_INT(position_target!(
        sp, fields, time_boot_ms, target => SET_POSITION_TARGET_GLOBAL_INT_DATA {
            lat_int: frames::deg_to_e7(sp.geo.lat_deg),
            lon_int: frames::deg_to_e7(sp.geo.lon_deg),
            alt: frame.altitude_m(&sp.geo, alt) as f32,
            // The _INT frames: PX4 drops SET_POSITION_TARGET_GLOBAL_INT in frames 0 / 3
            // ("invalid coordinate frame"); ArduPilot takes both.
            coordinate_frame: match alt {
                AltitudeFrame::Relative => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                AltitudeFrame::Amsl => MavFrame::MAV_FRAME_GLOBAL_INT,
            },
        }
    ))
}

/// COMMAND_LONG MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: pitch / yaw in degrees
/// (yaw relative to the vehicle), rates NaN (not used), all gimbals.
pub fn gimbal_command(pitch_rad: f64, yaw_rad: f64, target: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: pitch_rad.to_degrees() as f32,
        param2: yaw_rad.to_degrees() as f32,
        param3: f32::NAN,
        param4: f32::NAN,
        param5: GimbalManagerFlags::empty().bits() as f32,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

/// COMMAND_LONG MAV_CMD_DO_DIGICAM_CONTROL with param5 = 1 (take one picture),
/// addressed to the autopilot: the trigger both autopilots accept from a GCS
/// (PX4's camera trigger with TRIG_MODE > 0, ArduPilot's camera with
/// CAM1_TYPE set). IMAGE_START_CAPTURE to the autopilot is refused by PX4
/// (it forwards that only from missions, to a camera component).
/// `sequence` (1-based) goes in param6, the command identity.
pub fn capture_command(sequence: u32, target: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 0.0,
        param2: 0.0,
        param3: 0.0,
        param4: 0.0,
        param5: 1.0,
        param6: sequence as f32,
        param7: 0.0,
        command: MavCmd::MAV_CMD_DO_DIGICAM_CONTROL,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

/// COMMAND_LONG MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE: `controller` (this
/// ground station's system / component id) takes primary control of all
/// gimbals, secondary unchanged. PX4 denies gimbal commands from anyone not
/// in control.
pub fn gimbal_configure_command(controller: (u8, u8), target: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: f32::from(controller.0),
        param2: f32::from(controller.1),
        param3: -1.0,
        param4: -1.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink_out::synthetic::orbit;

    /// The frame of the resampling tests: origin at 47° N, 8° E, 400 m AMSL.
    fn frame() -> LocalFrame {
        LocalFrame::new(Geodetic {
            lat_deg: 47.0,
            lon_deg: 8.0,
            alt_amsl_m: 400.0,
        })
    }

    #[test]
    fn type_masks_match_the_documented_constants() {
        assert_eq!(SetpointFields::default().type_mask().bits(), 0x0000);
        let pos_only = SetpointFields {
            position: true,
            velocity: false,
            acceleration: false,
            yaw: false,
            yaw_rate: false,
        };
        assert_eq!(pos_only.type_mask().bits(), 0x0DF8);
        let pva = SetpointFields {
            yaw: false,
            yaw_rate: false,
            ..SetpointFields::default()
        };
        assert_eq!(pva.type_mask().bits(), 0x0C00);
    }

    #[test]
    fn resampled_orbit_stays_on_the_circle_and_faces_the_centre() {
        let traj = orbit(20.0, 10.0, 60.0, 8);
        let frame = frame();
        let s = resample(&traj, &frame, &SetpointConfig::default()).unwrap();
        assert_eq!(s.setpoints.len(), 60 * 50 + 1);
        for sp in &s.setpoints {
            let r = sp.position_ned_m.x.hypot(sp.position_ned_m.y);
            assert!((r - 20.0).abs() < 0.01, "radius {r}");
            assert!((sp.position_ned_m.z + 10.0).abs() < 1e-9);
            // Facing the centre: heading = bearing from the vehicle to (0, 0).
            let bearing = (-sp.position_ned_m.y).atan2(-sp.position_ned_m.x);
            assert!(frames::wrap_pi(sp.yaw_ned_rad - bearing).abs() < 1e-3);
        }
        assert_eq!(s.triggers.len(), 8);
        for tr in &s.triggers {
            assert!(tr.gimbal_yaw_rad.abs() < 1e-3, "{tr:?}");
            // 10 m up, 20 m out: atan(10/20) below the horizon.
            assert!((tr.gimbal_pitch_rad + (0.5f64).atan()).abs() < 1e-6);
        }
    }

    #[test]
    fn bad_rate_is_refused_with_the_field_name() {
        let traj = orbit(20.0, 10.0, 60.0, 8);
        let frame = frame();
        let cfg = SetpointConfig {
            rate_hz: 0.0,
            ..SetpointConfig::default()
        };
        let e = resample(&traj, &frame, &cfg).unwrap_err().to_string();
        assert!(e.contains("rate_hz"), "{e}");
    }
}
