//! What each firmware accepts in a mission upload and how it stores and returns the items.
//!
//! **ArduPilot** (`AP_Mission`): an item is first checked (`sanity_check_params`: NaN in
//! param1..4 refused except param4 of NAV_WAYPOINT / LOITER_UNLIM / LAND / TAKEOFF /
//! VTOL_TAKEOFF and param3+4 of VTOL_LAND; ±inf always refused → INVALID_PARAMn), then
//! packed into the 15-byte storage format (`mavlink_int_to_mission_cmd`): each command keeps
//! only the fields it has, in their C types (`uint8`, `int16`, `float`, …; float → integer is
//! C truncation, as on the x86 SITL build), location items keep lat/lon and the altitude as
//! int32 centimetres (latitude / longitude / |alt| < 83 km checked → INVALID_PARAM5_X / 6_Y / 7)
//! plus a relative / terrain flag. A download unpacks it (`mission_cmd_to_mavlink_int`): frame
//! GLOBAL (0) on every non-location item, GLOBAL_RELATIVE_ALT (3) / GLOBAL (0) /
//! GLOBAL_TERRAIN_ALT (10) on location items, z = cm × 0.01. Unknown commands →
//! MAV_MISSION_UNSUPPORTED. [`ardupilot_store`] is that round trip.
//!
//! **PX4** (`MavlinkMissionManager::parse_mavlink_mission_item`): global-frame items (frames
//! 0, 3, 5, 6) may be navigation / fence / rally commands, MAV_FRAME_MISSION (2) items DO /
//! condition commands (and NAV_RETURN_TO_LAUNCH, NAV_DELAY); anything else in a known frame →
//! UNSUPPORTED, other frames (terrain, local, body) → UNSUPPORTED_FRAME. Items are stored as
//! parsed; a download (`format_mavlink_mission_item`) returns MISSION-frame items as uploaded
//! and global items in frame GLOBAL_RELATIVE_ALT_INT (6) / GLOBAL_INT (5) (3 / 0 for legacy
//! MISSION_REQUEST), with only the parameters the navigator keeps ([`px4_download`]).
// Deprecated MAVLink items (legacy ROI / mount commands, *_INT frames) are what the
// firmwares still accept: emulating them is the point.
#![allow(deprecated)]
use mavlink::dialects::ardupilotmega::{MavCmd, MavFrame, MavMissionResult, MISSION_ITEM_INT_DATA};

/// C float → 32-bit integer as x86 `cvttss2si` does it: truncation toward zero, NaN and
/// out-of-range values become `i32::MIN`.
fn c_i32(v: f32) -> i32 {
    if v.is_nan() || !(-2_147_483_648.0..2_147_483_648.0).contains(&v) {
        i32::MIN
    } else {
        v as i32
    }
}
/// `uint8_t field = float` read back as a float.
fn u8f(v: f32) -> f32 {
    f32::from(c_i32(v) as u8)
}
fn i8f(v: f32) -> f32 {
    f32::from(c_i32(v) as i8)
}
fn u16f(v: f32) -> f32 {
    f32::from(c_i32(v) as u16)
}
fn i16f(v: f32) -> f32 {
    f32::from(c_i32(v) as i16)
}
/// `bool` stored from `v > 0`, read back as 0 / 1.
fn flag(b: bool) -> f32 {
    f32::from(u8::from(b))
}

/// `AP_Mission::stored_in_location`: the commands that keep a location.
pub fn ardupilot_has_location(c: MavCmd) -> bool {
    use MavCmd::*;
    matches!(
        c,
        MAV_CMD_NAV_WAYPOINT
            | MAV_CMD_NAV_LOITER_UNLIM
            | MAV_CMD_NAV_LOITER_TURNS
            | MAV_CMD_NAV_LOITER_TIME
            | MAV_CMD_NAV_LAND
            | MAV_CMD_NAV_TAKEOFF
            | MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT
            | MAV_CMD_NAV_LOITER_TO_ALT
            | MAV_CMD_NAV_SPLINE_WAYPOINT
            | MAV_CMD_NAV_GUIDED_ENABLE
            | MAV_CMD_DO_SET_HOME
            | MAV_CMD_DO_RETURN_PATH_START
            | MAV_CMD_DO_LAND_START
            | MAV_CMD_DO_GO_AROUND
            | MAV_CMD_DO_SET_ROI_LOCATION
            | MAV_CMD_DO_SET_ROI
            | MAV_CMD_NAV_VTOL_TAKEOFF
            | MAV_CMD_NAV_VTOL_LAND
            | MAV_CMD_NAV_PAYLOAD_PLACE
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            | MAV_CMD_NAV_FENCE_RETURN_POINT
            | MAV_CMD_NAV_RALLY_POINT
    )
}

/// `AP_Mission::sanity_check_params`: NaN allowed only where the firmware allows it, ±inf never.
fn ardupilot_sanity(it: &MISSION_ITEM_INT_DATA) -> Result<(), MavMissionResult> {
    use MavCmd::*;
    use MavMissionResult::*;
    let nan_ok: [bool; 4] = match it.command {
        MAV_CMD_NAV_WAYPOINT
        | MAV_CMD_NAV_LOITER_UNLIM
        | MAV_CMD_NAV_LAND
        | MAV_CMD_NAV_TAKEOFF
        | MAV_CMD_NAV_VTOL_TAKEOFF => [false, false, false, true],
        MAV_CMD_NAV_VTOL_LAND => [false, false, true, true],
        _ => [false; 4],
    };
    let p = [it.param1, it.param2, it.param3, it.param4];
    let err = [
        MAV_MISSION_INVALID_PARAM1,
        MAV_MISSION_INVALID_PARAM2,
        MAV_MISSION_INVALID_PARAM3,
        MAV_MISSION_INVALID_PARAM4,
    ];
    for i in 0..4 {
        if (p[i].is_nan() && !nan_ok[i]) || p[i].is_infinite() {
            return Err(err[i]);
        }
    }
    Ok(())
}

/// The item as ArduPilot stores it and returns it in a download, or the MISSION_ACK error
/// it refuses it with (module doc). `seq`, `mission_type`, `autocontinue` = 1 and
/// `current` = 0 are set; targets are zero.
pub fn ardupilot_store(
    it: &MISSION_ITEM_INT_DATA,
) -> Result<MISSION_ITEM_INT_DATA, MavMissionResult> {
    ardupilot_sanity(it)?;
    let p = ardupilot_stored_params(it).ok_or(MavMissionResult::MAV_MISSION_UNSUPPORTED)?;
    let (frame, x, y, z) = if ardupilot_has_location(it.command) {
        ardupilot_stored_location(it)?
    } else {
        let (x, y, z) = ardupilot_stored_xyz(it);
        (MavFrame::MAV_FRAME_GLOBAL, x, y, z)
    };
    Ok(MISSION_ITEM_INT_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        x,
        y,
        z,
        seq: it.seq,
        command: it.command,
        target_system: 0,
        target_component: 0,
        frame,
        current: 0,
        autocontinue: 1,
        mission_type: it.mission_type,
    })
}

/// param1..4 of `it` as ArduPilot returns them: per command, each through
/// its storage field's C type and back to float (None: a command it does
/// not store).
fn ardupilot_stored_params(it: &MISSION_ITEM_INT_DATA) -> Option<[f32; 4]> {
    use MavCmd::*;
    let [a, b, c, d] = [it.param1, it.param2, it.param3, it.param4];
    Some(match it.command {
        MAV_CMD_NAV_WAYPOINT
        | MAV_CMD_NAV_TAKEOFF
        | MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT
        | MAV_CMD_NAV_SPLINE_WAYPOINT
        | MAV_CMD_NAV_GUIDED_ENABLE
        | MAV_CMD_DO_SET_HOME
        | MAV_CMD_DO_SET_ROI_LOCATION
        | MAV_CMD_DO_SET_ROI_NONE
        | MAV_CMD_DO_SET_ROI
        | MAV_CMD_DO_FENCE_ENABLE
        | MAV_CMD_DO_PARACHUTE
        | MAV_CMD_DO_INVERTED_FLIGHT
        | MAV_CMD_DO_AUTOTUNE_ENABLE
        | MAV_CMD_NAV_VTOL_LAND
        | MAV_CMD_DO_SET_REVERSE
        | MAV_CMD_DO_PAUSE_CONTINUE
        | MAV_CMD_JUMP_TAG
        | MAV_CMD_IMAGE_STOP_CAPTURE => [u16f(a), 0.0, 0.0, 0.0],
        MAV_CMD_NAV_LOITER_UNLIM => {
            let r = u16f(c.abs());
            [0.0, 0.0, if c < 0.0 { -r } else { r }, 0.0]
        }
        MAV_CMD_NAV_LOITER_TURNS => loiter_turns_params(a, c, d),
        MAV_CMD_NAV_LOITER_TIME => [
            u16f(a),
            0.0,
            if c < 0.0 { -1.0 } else { 1.0 },
            flag(d > 0.0),
        ],
        MAV_CMD_NAV_RETURN_TO_LAUNCH
        | MAV_CMD_DO_RETURN_PATH_START
        | MAV_CMD_DO_LAND_START
        | MAV_CMD_DO_GO_AROUND
        | MAV_CMD_NAV_VTOL_TAKEOFF => [0.0; 4],
        MAV_CMD_NAV_LAND => {
            // yaw direction flag: is_negative(param4), NaN leaves it clear.
            let ccw = !d.is_nan() && d <= -f32::EPSILON;
            [u16f(a), 0.0, 0.0, if ccw { -1.0 } else { 1.0 }]
        }
        MAV_CMD_NAV_LOITER_TO_ALT => {
            let r = u16f(b.abs());
            [0.0, if b < 0.0 { -r } else { r }, 0.0, flag(d > 0.0)]
        }
        MAV_CMD_NAV_DELAY => [a, i8f(b), i8f(c), i8f(d)],
        MAV_CMD_CONDITION_DELAY | MAV_CMD_CONDITION_DISTANCE => [a, 0.0, 0.0, 0.0],
        MAV_CMD_CONDITION_YAW => [a, b, i8f(c), u8f(d)],
        MAV_CMD_DO_JUMP | MAV_CMD_DO_JUMP_TAG => [u16f(a), i16f(b), 0.0, 0.0],
        MAV_CMD_DO_CHANGE_SPEED => [u8f(a), b, c, 0.0],
        MAV_CMD_DO_SET_RELAY => [u8f(a), u8f(b), 0.0, 0.0],
        MAV_CMD_DO_REPEAT_RELAY => [u8f(a), i16f(b), c, 0.0],
        MAV_CMD_DO_SET_SERVO => [u8f(a), u16f(b), 0.0, 0.0],
        MAV_CMD_DO_REPEAT_SERVO => [u8f(a), u16f(b), i16f(c), d],
        MAV_CMD_DO_DIGICAM_CONFIGURE => [u8f(a), u16f(b), u8f(c), u16f(d)],
        MAV_CMD_DO_DIGICAM_CONTROL => [u8f(a), u8f(b), i8f(c), u8f(d)],
        MAV_CMD_DO_MOUNT_CONTROL => [a, b, c, 0.0],
        MAV_CMD_DO_SET_CAM_TRIGG_DIST => [a, 0.0, u8f(c), 0.0],
        MAV_CMD_DO_GRIPPER => [u8f(a), u8f(b), 0.0, 0.0],
        MAV_CMD_DO_GUIDED_LIMITS => [u16f(a), b, c, d],
        MAV_CMD_DO_VTOL_TRANSITION | MAV_CMD_VIDEO_START_CAPTURE | MAV_CMD_VIDEO_STOP_CAPTURE => {
            [u8f(a), 0.0, 0.0, 0.0]
        }
        MAV_CMD_DO_ENGINE_CONTROL => {
            let delay_cm = c_i32(c * 100.0) as u16;
            let allow = (d as i64 as u32) & 1 != 0;
            [
                flag(a > 0.0),
                flag(b > 0.0),
                f32::from(delay_cm) * 0.01,
                flag(allow),
            ]
        }
        MAV_CMD_NAV_PAYLOAD_PLACE => [f32::from(c_i32(a * 100.0) as u16) * 0.01, 0.0, 0.0, 0.0],
        MAV_CMD_NAV_SET_YAW_SPEED => [a, b, u8f(c), 0.0],
        MAV_CMD_DO_WINCH => [u8f(a), u8f(b), c, d],
        MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW => [i8f(a), i16f(b), i8f(c), i8f(d)],
        MAV_CMD_IMAGE_START_CAPTURE => [u8f(a), b, u16f(c), u16f(d)],
        MAV_CMD_SET_CAMERA_ZOOM | MAV_CMD_SET_CAMERA_FOCUS => [u8f(a), b, 0.0, 0.0],
        MAV_CMD_SET_CAMERA_SOURCE => [u8f(a), u8f(b), u8f(c), 0.0],
        _ => return None,
    })
}

/// NAV_LOITER_TURNS' param1..4 as stored: turns (below 1 in 1/256) and
/// radius (above 255 m in tens of metres) packed in one `uint16`, the
/// exit-xtrack flag from param4.
fn loiter_turns_params(a: f32, c: f32, d: f32) -> [f32; 4] {
    let small = a > 0.0 && a < 1.0;
    let turns = if small { a * 256.0 } else { a };
    let lo = c_i32(turns.min(255.0)) as u16;
    let big = c.abs() > 255.0;
    let r = if big {
        c_i32((c.abs() * 0.1).min(255.0)) as u8
    } else {
        c_i32(c.abs()) as u8
    };
    let p1 = lo | (u16::from(r) << 8);
    let mut turns_out = f32::from(p1 & 0xff);
    if small {
        turns_out /= 256.0;
    }
    let mut rad = f32::from(p1 >> 8);
    if c < 0.0 {
        rad = -rad;
    }
    if big {
        rad *= 10.0;
    }
    [turns_out, 0.0, rad, flag(d > 0.0)]
}

/// x, y, z of a non-location item as ArduPilot returns them: the camera,
/// mount and gimbal commands keep some in their own fields, the rest none.
fn ardupilot_stored_xyz(it: &MISSION_ITEM_INT_DATA) -> (i32, i32, f32) {
    use MavCmd::*;
    match it.command {
        MAV_CMD_DO_DIGICAM_CONFIGURE => (i32::from(it.x as u8), i32::from(it.y as u8), it.z),
        MAV_CMD_DO_DIGICAM_CONTROL => (i32::from(it.x as u8), i32::from(it.y as u8), 0.0),
        MAV_CMD_DO_MOUNT_CONTROL => (0, 0, 2.0), // MAV_MOUNT_MODE_MAVLINK_TARGETING
        MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW => (i32::from(it.x as u8), 0, u8f(it.z)),
        _ => (0, 0, 0.0),
    }
}

/// The frame, x, y and z of a location item as ArduPilot returns them
/// (lat/lon as given, the altitude as int32 centimetres), or the error it
/// refuses a latitude, longitude, altitude or frame with.
fn ardupilot_stored_location(
    it: &MISSION_ITEM_INT_DATA,
) -> Result<(MavFrame, i32, i32, f32), MavMissionResult> {
    if it.x.unsigned_abs() > 900_000_000 {
        return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM5_X);
    }
    if it.y.unsigned_abs() > 1_800_000_000 {
        return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y);
    }
    if it.z.is_nan() || it.z.abs() >= 83_000.0 {
        return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM7);
    }
    let frame = match it.frame {
        MavFrame::MAV_FRAME_MISSION
        | MavFrame::MAV_FRAME_GLOBAL
        | MavFrame::MAV_FRAME_GLOBAL_INT => MavFrame::MAV_FRAME_GLOBAL,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
        }
        MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT => {
            MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT
        }
        _ => return Err(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME),
    };
    // int32 centimetres (float multiply, C truncation), back as float metres.
    Ok((frame, it.x, it.y, c_i32(it.z * 100.0) as f32 * 0.01))
}

/// Whether `f` is a global frame PX4 parses as a coordinate item (0, 3, 5, 6).
fn px4_global_frame(f: MavFrame) -> bool {
    use MavFrame::*;
    matches!(
        f,
        MAV_FRAME_GLOBAL
            | MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MAV_FRAME_GLOBAL_INT
            | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    )
}

/// PX4's upload check (module doc): `Ok` or the MISSION_ACK error.
pub fn px4_accept(it: &MISSION_ITEM_INT_DATA) -> Result<(), MavMissionResult> {
    use MavCmd::*;
    use MavMissionResult::*;
    let roi_mode = c_i32(it.param1);
    if px4_global_frame(it.frame) {
        match it.command {
            MAV_CMD_NAV_WAYPOINT
            | MAV_CMD_NAV_LOITER_UNLIM
            | MAV_CMD_NAV_LOITER_TIME
            | MAV_CMD_NAV_LAND
            | MAV_CMD_NAV_TAKEOFF
            | MAV_CMD_NAV_LOITER_TO_ALT
            | MAV_CMD_DO_SET_ROI_LOCATION
            | MAV_CMD_NAV_VTOL_TAKEOFF
            | MAV_CMD_NAV_VTOL_LAND
            | MAV_CMD_CONDITION_GATE
            | MAV_CMD_NAV_FENCE_RETURN_POINT
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            | MAV_CMD_NAV_RALLY_POINT
            | MAV_CMD_COMPONENT_ARM_DISARM
            | MAV_CMD_DO_AUTOTUNE_ENABLE => Ok(()),
            // MAV_ROI_LOCATION (3) or MAV_ROI_NONE (0)
            MAV_CMD_NAV_ROI | MAV_CMD_DO_SET_ROI if roi_mode == 3 || roi_mode == 0 => Ok(()),
            MAV_CMD_NAV_ROI | MAV_CMD_DO_SET_ROI => Err(MAV_MISSION_INVALID_PARAM1),
            _ => Err(MAV_MISSION_UNSUPPORTED),
        }
    } else if it.frame == MavFrame::MAV_FRAME_MISSION {
        match it.command {
            MAV_CMD_DO_JUMP
            | MAV_CMD_DO_WINCH
            | MAV_CMD_DO_GRIPPER
            | MAV_CMD_DO_CHANGE_SPEED
            | MAV_CMD_DO_SET_HOME
            | MAV_CMD_DO_LAND_START
            | MAV_CMD_DO_TRIGGER_CONTROL
            | MAV_CMD_DO_DIGICAM_CONTROL
            | MAV_CMD_DO_MOUNT_CONFIGURE
            | MAV_CMD_DO_MOUNT_CONTROL
            | MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
            | MAV_CMD_SET_CAMERA_FOCUS
            | MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
            | MAV_CMD_IMAGE_START_CAPTURE
            | MAV_CMD_IMAGE_STOP_CAPTURE
            | MAV_CMD_VIDEO_START_CAPTURE
            | MAV_CMD_VIDEO_STOP_CAPTURE
            | MAV_CMD_DO_CONTROL_VIDEO
            | MAV_CMD_DO_SET_CAM_TRIGG_DIST
            | MAV_CMD_OBLIQUE_SURVEY
            | MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL
            | MAV_CMD_SET_CAMERA_MODE
            | MAV_CMD_SET_CAMERA_SOURCE
            | MAV_CMD_DO_VTOL_TRANSITION
            | MAV_CMD_NAV_DELAY
            | MAV_CMD_NAV_RETURN_TO_LAUNCH
            | MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET
            | MAV_CMD_DO_SET_ROI_NONE
            | MAV_CMD_CONDITION_DELAY
            | MAV_CMD_CONDITION_DISTANCE
            | MAV_CMD_DO_SET_ACTUATOR
            | MAV_CMD_DO_AUTOTUNE_ENABLE
            | MAV_CMD_COMPONENT_ARM_DISARM => Ok(()),
            // MAV_ROI_NONE, WPNEXT, WPINDEX
            MAV_CMD_NAV_ROI | MAV_CMD_DO_SET_ROI if (0..=2).contains(&roi_mode) => Ok(()),
            MAV_CMD_NAV_ROI | MAV_CMD_DO_SET_ROI => Err(MAV_MISSION_INVALID_PARAM1),
            _ => Err(MAV_MISSION_UNSUPPORTED),
        }
    } else {
        Err(MAV_MISSION_UNSUPPORTED_FRAME)
    }
}

/// PX4's `math::degrees(wrap_2pi(math::radians(deg)))` in single precision (NaN stays NaN).
fn px4_yaw_deg(deg: f32) -> f32 {
    let pi = std::f64::consts::PI as f32;
    let r = deg * (pi / 180.0);
    let high = (2.0 * std::f64::consts::PI) as f32;
    let w = if (0.0..high).contains(&r) {
        r
    } else {
        let n = (r * (1.0 / high)).floor();
        r - high * n
    };
    w * (180.0 / pi)
}

/// A stored PX4 item as a download returns it (module doc); `int` = MISSION_REQUEST_INT.
pub fn px4_download(it: &MISSION_ITEM_INT_DATA, int: bool) -> MISSION_ITEM_INT_DATA {
    use MavCmd::*;
    if !px4_global_frame(it.frame) {
        return it.clone();
    }
    let relative = matches!(
        it.frame,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    );
    let frame = match (relative, int) {
        (true, true) => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        (true, false) => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        (false, true) => MavFrame::MAV_FRAME_GLOBAL_INT,
        (false, false) => MavFrame::MAV_FRAME_GLOBAL,
    };
    let [a, b, c, d] = [it.param1, it.param2, it.param3, it.param4];
    let p = match it.command {
        MAV_CMD_NAV_WAYPOINT => [a, b, 0.0, px4_yaw_deg(d)],
        MAV_CMD_NAV_LOITER_UNLIM => [0.0, 0.0, c, px4_yaw_deg(d)],
        MAV_CMD_NAV_LOITER_TIME => [a, flag(b > 0.0), c, flag(d > 0.0)],
        MAV_CMD_NAV_LAND => [0.0, b, 0.0, px4_yaw_deg(d)],
        MAV_CMD_NAV_TAKEOFF | MAV_CMD_NAV_VTOL_TAKEOFF | MAV_CMD_NAV_VTOL_LAND => {
            [0.0, 0.0, 0.0, px4_yaw_deg(d)]
        }
        MAV_CMD_NAV_LOITER_TO_ALT => [flag(a > 0.0), b, 0.0, flag(d > 0.0)],
        MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
            [f32::from(c_i32(a + 0.5) as u16), 0.0, 0.0, 0.0]
        }
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => {
            [a, 0.0, 0.0, 0.0]
        }
        _ => [0.0; 4],
    };
    MISSION_ITEM_INT_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        frame,
        ..it.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use MavCmd::*;
    use MavMissionResult::*;

    use crate::sim::test_support::item;
    const REL_INT: MavFrame = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
    const MIS: MavFrame = MavFrame::MAV_FRAME_MISSION;
    const NAN: f32 = f32::NAN;

    fn ap(i: MISSION_ITEM_INT_DATA) -> ([f32; 4], MavFrame, i32, i32, f32) {
        let s = ardupilot_store(&i).expect("accepted");
        (
            [s.param1, s.param2, s.param3, s.param4],
            s.frame,
            s.x,
            s.y,
            s.z,
        )
    }

    /// Cases worked out from AP_Mission.cpp (storage types in AP_Mission.h).
    #[test]
    fn ardupilot_round_trip_matches_ap_mission() {
        // NAV_WAYPOINT: param1 → uint16 p1 (1.7 s → 1), the rest dropped; NaN param4 allowed;
        // INT relative frame → 3; 12.345 m → 1234 cm → 12.34.
        let (p, f, x, y, z) = ap(item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            REL_INT,
            [1.7, 1.5, 3.0, NAN],
            476_550_000,
            -1_223_080_000,
            12.345,
        ));
        assert_eq!(p, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(f, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT);
        assert_eq!((x, y), (476_550_000, -1_223_080_000));
        assert_eq!(z, 1234.0f32 * 0.01);
        assert!((z - 12.34).abs() < 1e-5);
        // GLOBAL_INT → GLOBAL; negative altitudes truncate toward zero.
        let (_, f, _, _, z) = ap(item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_GLOBAL_INT,
            [0.0; 4],
            1,
            1,
            -0.019,
        ));
        assert_eq!((f, z), (MavFrame::MAV_FRAME_GLOBAL, -0.01));
        // The params stored of (command, frame, params sent, z).
        for (command, frame, p, z, stored) in [
            // NAV_TAKEOFF keeps param1 only.
            (
                MAV_CMD_NAV_TAKEOFF,
                REL_INT,
                [15.0, 2.0, 3.0, NAN],
                10.0,
                [15.0, 0.0, 0.0, 0.0],
            ),
            // NAV_LAND: param4 → ±1 (NaN → +1).
            (
                MAV_CMD_NAV_LAND,
                REL_INT,
                [0.0, 0.0, 0.0, NAN],
                0.0,
                [0.0, 0.0, 0.0, 1.0],
            ),
            (
                MAV_CMD_NAV_LAND,
                REL_INT,
                [0.0, 0.0, 0.0, -90.0],
                0.0,
                [0.0, 0.0, 0.0, -1.0],
            ),
            // IMAGE_START_CAPTURE: uint8 instance, float interval, uint16 count / start seq.
            (
                MAV_CMD_IMAGE_START_CAPTURE,
                MIS,
                [0.0, 0.5, 3.9, 0.0],
                0.0,
                [0.0, 0.5, 3.0, 0.0],
            ),
            // CONDITION_YAW: float angle / rate, int8 direction, uint8 relative.
            (
                MAV_CMD_CONDITION_YAW,
                MIS,
                [90.5, 10.0, -1.0, 1.0],
                0.0,
                [90.5, 10.0, -1.0, 1.0],
            ),
            // DO_CHANGE_SPEED: uint8 type, float speed / throttle, param4 dropped.
            (
                MAV_CMD_DO_CHANGE_SPEED,
                MIS,
                [1.0, 6.5, -1.0, 7.0],
                0.0,
                [1.0, 6.5, -1.0, 0.0],
            ),
            // uint16 from a negative float: truncation to int32 then wrap (x86 SITL).
            (
                MAV_CMD_NAV_WAYPOINT,
                REL_INT,
                [-1.0, 0.0, 0.0, 0.0],
                5.0,
                [65535.0, 0.0, 0.0, 0.0],
            ),
        ] {
            assert_eq!(
                ap(item(3, command, frame, p, 0, 0, z)).0,
                stored,
                "{command:?} {p:?}"
            );
        }
        // RTL: nothing kept, frame 0.
        let (p, f, _, _, _) = ap(item(
            3,
            MAV_CMD_NAV_RETURN_TO_LAUNCH,
            MIS,
            [0.0; 4],
            0,
            0,
            0.0,
        ));
        assert_eq!((p, f), ([0.0; 4], MavFrame::MAV_FRAME_GLOBAL));
        // Gimbal: int8 pitch, int16 yaw, int8 rates, uint8 flags in x, uint8 gimbal id in z.
        let (p, f, x, _, z) = ap(item(
            3,
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            MIS,
            [-30.6, 95.9, 0.0, 0.0],
            16 + 256,
            0,
            1.0,
        ));
        assert_eq!(
            (p, f, x, z),
            ([-30.0, 95.0, 0.0, 0.0], MavFrame::MAV_FRAME_GLOBAL, 16, 1.0)
        );
        // DO_MOUNT_CONTROL: pitch / roll / yaw floats, z = MAV_MOUNT_MODE_MAVLINK_TARGETING.
        let (p, _, _, _, z) = ap(item(
            3,
            MAV_CMD_DO_MOUNT_CONTROL,
            MIS,
            [-45.5, 0.0, 10.0, 0.0],
            0,
            0,
            0.0,
        ));
        assert_eq!((p, z), ([-45.5, 0.0, 10.0, 0.0], 2.0));
        // DIGICAM_CONTROL keeps shooting_cmd in x.
        let (p, _, x, _, _) = ap(item(
            3,
            MAV_CMD_DO_DIGICAM_CONTROL,
            MIS,
            [0.0; 4],
            1,
            0,
            0.0,
        ));
        assert_eq!((p, x), ([0.0; 4], 1));
    }

    #[test]
    fn ardupilot_refusals() {
        let wp = |p: [f32; 4], x: i32, y: i32, z: f32| {
            ardupilot_store(&item(3, MAV_CMD_NAV_WAYPOINT, REL_INT, p, x, y, z))
        };
        assert_eq!(
            wp([NAN, 0.0, 0.0, 0.0], 0, 0, 1.0),
            Err(MAV_MISSION_INVALID_PARAM1)
        );
        assert_eq!(
            wp([0.0, NAN, 0.0, 0.0], 0, 0, 1.0),
            Err(MAV_MISSION_INVALID_PARAM2)
        );
        assert_eq!(
            wp([0.0, 0.0, NAN, 0.0], 0, 0, 1.0),
            Err(MAV_MISSION_INVALID_PARAM3)
        );
        assert_eq!(
            wp([0.0, 0.0, 0.0, f32::INFINITY], 0, 0, 1.0),
            Err(MAV_MISSION_INVALID_PARAM4)
        );
        assert_eq!(
            wp([0.0; 4], 900_000_001, 0, 1.0),
            Err(MAV_MISSION_INVALID_PARAM5_X)
        );
        assert_eq!(
            wp([0.0; 4], 0, -1_800_000_001, 1.0),
            Err(MAV_MISSION_INVALID_PARAM6_Y)
        );
        assert_eq!(wp([0.0; 4], 0, 0, NAN), Err(MAV_MISSION_INVALID_PARAM7));
        assert_eq!(
            wp([0.0; 4], 0, 0, 83_000.0),
            Err(MAV_MISSION_INVALID_PARAM7)
        );
        // NaN param4 of a DO item (the gimbal's yaw rate) is refused.
        let g = item(
            3,
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            MIS,
            [-30.0, 0.0, NAN, NAN],
            0,
            0,
            0.0,
        );
        assert_eq!(ardupilot_store(&g), Err(MAV_MISSION_INVALID_PARAM3));
        let c = item(
            3,
            MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
            MIS,
            [-2.0, -2.0, -1.0, -1.0],
            0,
            0,
            0.0,
        );
        assert_eq!(ardupilot_store(&c), Err(MAV_MISSION_UNSUPPORTED));
        let local = item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_LOCAL_NED,
            [0.0; 4],
            0,
            0,
            1.0,
        );
        assert_eq!(ardupilot_store(&local), Err(MAV_MISSION_UNSUPPORTED_FRAME));
    }

    #[test]
    fn px4_accepts_its_list_and_downloads_int_frames() {
        for (c, f) in [
            (MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, MIS),
            (MAV_CMD_NAV_DELAY, MIS),
            (MAV_CMD_VIDEO_START_CAPTURE, MIS),
            (MAV_CMD_VIDEO_STOP_CAPTURE, MIS),
            (MAV_CMD_IMAGE_START_CAPTURE, MIS),
            (MAV_CMD_IMAGE_STOP_CAPTURE, MIS),
            (MAV_CMD_DO_DIGICAM_CONTROL, MIS),
            (MAV_CMD_DO_SET_CAM_TRIGG_DIST, MIS),
            (MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL, MIS),
            (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, MIS),
            (MAV_CMD_DO_CHANGE_SPEED, MIS),
            (MAV_CMD_NAV_RETURN_TO_LAUNCH, MIS),
            (MAV_CMD_CONDITION_DELAY, MIS),
            (MAV_CMD_CONDITION_DISTANCE, MIS),
            (MAV_CMD_NAV_WAYPOINT, REL_INT),
            (MAV_CMD_NAV_LOITER_UNLIM, REL_INT),
            (MAV_CMD_NAV_LOITER_TIME, REL_INT),
            (MAV_CMD_NAV_LAND, REL_INT),
            (MAV_CMD_NAV_TAKEOFF, REL_INT),
            (MAV_CMD_NAV_VTOL_TAKEOFF, REL_INT),
            (MAV_CMD_NAV_VTOL_LAND, REL_INT),
        ] {
            assert_eq!(
                px4_accept(&item(3, c, f, [0.0; 4], 0, 0, 0.0)),
                Ok(()),
                "{c:?}"
            );
        }
        for (c, f, want) in [
            (MAV_CMD_CONDITION_YAW, MIS, MAV_MISSION_UNSUPPORTED),
            (MAV_CMD_NAV_WAYPOINT, MIS, MAV_MISSION_UNSUPPORTED),
            (
                MAV_CMD_NAV_RETURN_TO_LAUNCH,
                REL_INT,
                MAV_MISSION_UNSUPPORTED,
            ),
            (MAV_CMD_DO_CHANGE_SPEED, REL_INT, MAV_MISSION_UNSUPPORTED),
            (
                MAV_CMD_NAV_WAYPOINT,
                MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
                MAV_MISSION_UNSUPPORTED_FRAME,
            ),
            (
                MAV_CMD_NAV_WAYPOINT,
                MavFrame::MAV_FRAME_LOCAL_NED,
                MAV_MISSION_UNSUPPORTED_FRAME,
            ),
        ] {
            assert_eq!(
                px4_accept(&item(3, c, f, [0.0; 4], 0, 0, 0.0)),
                Err(want),
                "{c:?} {f:?}"
            );
        }
        // Frame 3 comes back as 6 (0 as 5); a MISSION-frame item exactly as uploaded, NaN included.
        let w = item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            [1.0, 2.0, 0.0, NAN],
            5,
            6,
            7.5,
        );
        let d = px4_download(&w, true);
        assert_eq!(
            (d.frame, d.x, d.y, d.z, d.param1, d.param2),
            (REL_INT, 5, 6, 7.5, 1.0, 2.0)
        );
        assert!(d.param4.is_nan());
        assert_eq!(
            px4_download(&w, false).frame,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
        );
        let abs = item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_GLOBAL,
            [0.0; 4],
            5,
            6,
            7.5,
        );
        assert_eq!(
            px4_download(&abs, true).frame,
            MavFrame::MAV_FRAME_GLOBAL_INT
        );
        // Yaw goes through wrap_2pi: −90° comes back as 270°.
        let yaw = item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            REL_INT,
            [0.0, 0.0, 0.0, -90.0],
            5,
            6,
            7.5,
        );
        assert!((px4_download(&yaw, true).param4 - 270.0).abs() < 1e-3);
        let g = item(
            3,
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            MIS,
            [-30.0, 0.0, NAN, NAN],
            0,
            0,
            0.0,
        );
        let dg = px4_download(&g, true);
        assert_eq!((dg.frame, dg.param1), (MIS, -30.0));
        assert!(dg.param3.is_nan() && dg.param4.is_nan());
    }
}
