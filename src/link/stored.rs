//! How each autopilot stores mission items, so that a verification by download
//! compares what the vehicle *can* hold with what it *does* hold.
//!
//! Neither autopilot returns an uploaded item bit for bit:
//!
//! - **ArduPilot** (AP_Mission, Copter) converts each MISSION_ITEM_INT into a
//!   packed command and back (`mavlink_int_to_mission_cmd` /
//!   `mission_cmd_to_mavlink_int`): non-location items come back in frame
//!   MAV_FRAME_GLOBAL (0); location items in GLOBAL_RELATIVE_ALT (3) or GLOBAL
//!   (0), the `_INT` frames folded; altitudes in whole centimetres (the float
//!   `z · 100` truncated to an integer); NAV_WAYPOINT keeps only its delay
//!   (param1, whole seconds: Copter has no per-item acceptance radius or
//!   heading); gimbal-manager angles as whole degrees (int8 pitch, int16 yaw,
//!   truncated); `autocontinue` always 1. Fence items (AC_PolyFence) keep only
//!   their command, vertex count or radius and position, in frame 0, with
//!   `autocontinue` 0.
//! - **PX4** stores every mission field as sent (NaN included) but returns
//!   items with a position in the `_INT` frames: GLOBAL (0) → GLOBAL_INT (5),
//!   GLOBAL_RELATIVE_ALT (3) → GLOBAL_RELATIVE_ALT_INT (6), GLOBAL_TERRAIN_ALT
//!   (10) → GLOBAL_TERRAIN_ALT_INT (11). Fence and rally points keep only
//!   their command, frame, position and vertex count or radius (param1), and
//!   come back with `autocontinue` 0.
//!
//! [`stored_form`] maps an item to the form its autopilot stores it in;
//! [`compare`] checks a downloaded item against that form and names the field
//! that differs, with the sent, storable and held values.

#![allow(deprecated)] // the non-INT frames are what ArduPilot returns.

use mavlink::dialects::ardupilotmega::{MavCmd, MavFrame, MavMissionType};

use crate::mavlink_out::mission::{is_global_frame, MissionItem};
use crate::mavlink_out::Flavour;

/// Whether ArduPilot's AP_Mission keeps a location (lat, lon, alt) for `c`.
fn ardupilot_has_location(c: MavCmd) -> bool {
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
            | MAV_CMD_DO_LAND_START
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

/// C's float → integer conversion (truncation toward zero), saturated.
fn trunc(v: f32) -> f32 {
    if v.is_finite() {
        v.trunc()
    } else {
        0.0
    }
}

/// The relative / absolute non-INT frame ArduPilot reports for a location item.
fn ardupilot_location_frame(f: MavFrame) -> MavFrame {
    use MavFrame::*;
    match f {
        MAV_FRAME_GLOBAL_RELATIVE_ALT | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            MAV_FRAME_GLOBAL_RELATIVE_ALT
        }
        MAV_FRAME_GLOBAL_TERRAIN_ALT | MAV_FRAME_GLOBAL_TERRAIN_ALT_INT => {
            MAV_FRAME_GLOBAL_TERRAIN_ALT
        }
        _ => MAV_FRAME_GLOBAL,
    }
}

fn ardupilot_mission_item(it: &MissionItem) -> MissionItem {
    use MavCmd::*;
    let p = it.params;
    let mut s = MissionItem {
        frame: MavFrame::MAV_FRAME_GLOBAL,
        command: it.command,
        params: [0.0; 4],
        x: 0,
        y: 0,
        z: 0.0,
        autocontinue: true,
    };
    #[allow(deprecated)]
    let mount = MAV_CMD_DO_MOUNT_CONTROL;
    match it.command {
        // Copter: the delay (uint16 seconds) only.
        MAV_CMD_NAV_WAYPOINT | MAV_CMD_NAV_TAKEOFF | MAV_CMD_NAV_SPLINE_WAYPOINT => {
            s.params[0] = trunc(p[0]).clamp(0.0, 65535.0);
        }
        MAV_CMD_NAV_LAND => {
            s.params[0] = trunc(p[0]).clamp(0.0, 65535.0);
            s.params[3] = if p[3] < 0.0 { -1.0 } else { 1.0 };
        }
        MAV_CMD_CONDITION_YAW => {
            s.params = [p[0], p[1], trunc(p[2]), trunc(p[3]).max(0.0)];
        }
        MAV_CMD_DO_CHANGE_SPEED => {
            s.params = [trunc(p[0]).max(0.0), p[1], p[2], 0.0];
        }
        MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW => {
            s.params = [
                trunc(p[0]).clamp(-128.0, 127.0),
                trunc(p[1]).clamp(-32768.0, 32767.0),
                trunc(p[2]).clamp(-128.0, 127.0),
                trunc(p[3]).clamp(-128.0, 127.0),
            ];
            s.x = it.x & 0xFF;
            s.z = trunc(it.z).clamp(0.0, 255.0);
        }
        MAV_CMD_IMAGE_START_CAPTURE => {
            s.params = [
                trunc(p[0]).clamp(0.0, 255.0),
                p[1],
                trunc(p[2]).clamp(0.0, 65535.0),
                trunc(p[3]).clamp(0.0, 65535.0),
            ];
        }
        MAV_CMD_DO_DIGICAM_CONTROL => {
            s.params = p.map(trunc);
            s.x = it.x;
            s.y = it.y;
        }
        c if c == mount => {
            s.params = [p[0], p[1], p[2], 0.0];
            s.z = 2.0; // MAV_MOUNT_MODE_MAVLINK_TARGETING
        }
        MAV_CMD_NAV_RETURN_TO_LAUNCH => {}
        // Commands without a rule here: compared as sent.
        _ => {
            s.params = p;
            s.x = it.x;
            s.y = it.y;
            s.z = it.z;
        }
    }
    if ardupilot_has_location(it.command) {
        s.frame = ardupilot_location_frame(it.frame);
        s.x = it.x;
        s.y = it.y;
        // int32 centimetres: (z · 100) truncated, back × 0.01.
        s.z = trunc(it.z * 100.0) * 0.01;
    }
    s
}

fn ardupilot_fence_item(it: &MissionItem) -> MissionItem {
    MissionItem {
        frame: MavFrame::MAV_FRAME_GLOBAL,
        command: it.command,
        params: [it.params[0], 0.0, 0.0, 0.0],
        x: it.x,
        y: it.y,
        z: 0.0,
        // MissionItemProtocol_Fence builds the item with autocontinue 0.
        autocontinue: false,
    }
}

/// The `_INT` twin of a global frame, as PX4 returns items with a position.
fn px4_int_frame(f: MavFrame) -> MavFrame {
    use MavFrame::*;
    match f {
        MAV_FRAME_GLOBAL => MAV_FRAME_GLOBAL_INT,
        MAV_FRAME_GLOBAL_RELATIVE_ALT => MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        MAV_FRAME_GLOBAL_TERRAIN_ALT => MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        other => other,
    }
}

/// `item` as `flavour` stores it in list `mission_type` (what a download returns).
pub fn stored_form(
    item: &MissionItem,
    flavour: Flavour,
    mission_type: MavMissionType,
) -> MissionItem {
    match (flavour, mission_type) {
        (Flavour::ArduPilot, MavMissionType::MAV_MISSION_TYPE_FENCE) => ardupilot_fence_item(item),
        (Flavour::ArduPilot, _) => ardupilot_mission_item(item),
        // Fence points and rally points keep command, frame, position and the
        // vertex count / radius only (mission_fence_point_s, mission_safe_point_s).
        (Flavour::Px4, MavMissionType::MAV_MISSION_TYPE_FENCE) => MissionItem {
            frame: px4_int_frame(item.frame),
            params: [item.params[0], 0.0, 0.0, 0.0],
            autocontinue: false,
            ..*item
        },
        (Flavour::Px4, MavMissionType::MAV_MISSION_TYPE_RALLY) => MissionItem {
            frame: px4_int_frame(item.frame),
            params: [0.0; 4],
            autocontinue: false,
            ..*item
        },
        (Flavour::Px4, _) if is_global_frame(item.frame) => MissionItem {
            frame: px4_int_frame(item.frame),
            ..*item
        },
        (Flavour::Px4, _) => *item,
    }
}

/// The field names a user reads in the MAVLink spec, for one command's params.
fn param_name(command: MavCmd, i: usize) -> String {
    use MavCmd::*;
    let name = match (command, i) {
        (MAV_CMD_NAV_WAYPOINT, 0) => "hold, s",
        (MAV_CMD_NAV_WAYPOINT, 1) => "acceptance radius, m",
        (MAV_CMD_NAV_WAYPOINT, 3) => "yaw, deg",
        (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0) => "pitch, deg",
        (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 1) => "yaw, deg",
        (MAV_CMD_CONDITION_YAW, 0) => "heading, deg",
        (MAV_CMD_DO_CHANGE_SPEED, 1) => "speed, m/s",
        _ => "",
    };
    if name.is_empty() {
        format!("param{}", i + 1)
    } else {
        format!("param{} ({name})", i + 1)
    }
}

/// Checks the downloaded `got` against `sent`: the vehicle holds the item
/// if it holds it as sent, or as `flavour` stores it. The error names the
/// command and field, with the value sent, the value the autopilot would
/// store and the value it holds.
pub fn compare(
    sent: &MissionItem,
    got: &MissionItem,
    flavour: Flavour,
    mission_type: MavMissionType,
) -> Result<(), String> {
    if sent.same_as(got).is_ok() {
        return Ok(());
    }
    compare_stored(sent, got, flavour, mission_type)
}

fn compare_stored(
    sent: &MissionItem,
    got: &MissionItem,
    flavour: Flavour,
    mission_type: MavMissionType,
) -> Result<(), String> {
    let want = stored_form(sent, flavour, mission_type);
    // Altitudes may differ by the centimetre rounding of f32 arithmetic.
    let ztol = match flavour {
        Flavour::ArduPilot => 0.011,
        Flavour::Px4 => 1e-4,
    };
    let feq = |a: f32, b: f32, abs: f32| {
        (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= abs.max(1e-4 * a.abs().max(1.0))
    };
    let cmd = format!("{:?}", sent.command);
    let differs = |field: String, s: String, w: String, g: String| {
        if s == w {
            format!("{cmd} {field}: sent {s}, vehicle holds {g}")
        } else {
            format!("{cmd} {field}: sent {s} ({flavour:?} stores it as {w}), vehicle holds {g}")
        }
    };
    if want.command != got.command {
        return Err(format!(
            "command: sent {:?}, vehicle holds {:?}",
            sent.command, got.command
        ));
    }
    if want.frame != got.frame {
        return Err(differs(
            "frame".into(),
            format!("{:?}", sent.frame),
            format!("{:?}", want.frame),
            format!("{:?}", got.frame),
        ));
    }
    for i in 0..4 {
        if !feq(want.params[i], got.params[i], 0.0) {
            return Err(differs(
                param_name(sent.command, i),
                sent.params[i].to_string(),
                want.params[i].to_string(),
                got.params[i].to_string(),
            ));
        }
    }
    let degrees = |v: i32| {
        if want.is_global() {
            format!("{:.7}°", f64::from(v) * 1e-7)
        } else {
            v.to_string()
        }
    };
    // (field, its name in a global frame, sent, stored, held)
    for (field, global, s, w, g) in [
        ("x", "latitude", sent.x, want.x, got.x),
        ("y", "longitude", sent.y, want.y, got.y),
    ] {
        if w != g {
            let name = if want.is_global() { global } else { field };
            return Err(differs(name.into(), degrees(s), degrees(w), degrees(g)));
        }
    }
    if !feq(want.z, got.z, ztol) {
        return Err(differs(
            if want.is_global() {
                "altitude, m".into()
            } else {
                "param7".into()
            },
            sent.z.to_string(),
            want.z.to_string(),
            got.z.to_string(),
        ));
    }
    if want.autocontinue != got.autocontinue {
        return Err(differs(
            "autocontinue".into(),
            sent.autocontinue.to_string(),
            want.autocontinue.to_string(),
            got.autocontinue.to_string(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use MavCmd::*;
    use MavFrame::*;

    const MISSION: MavMissionType = MavMissionType::MAV_MISSION_TYPE_MISSION;

    /// How a vehicle of `flavour` stores mission item `item`.
    fn mission_form(item: &MissionItem, flavour: Flavour) -> MissionItem {
        stored_form(item, flavour, MISSION)
    }

    fn wp(frame: MavFrame, z: f32) -> MissionItem {
        MissionItem {
            frame,
            command: MAV_CMD_NAV_WAYPOINT,
            params: [1.0, 1.0, 0.0, 270.0],
            x: 476_573_123,
            y: -1_223_076_456,
            z,
            autocontinue: true,
        }
    }

    #[test]
    fn ardupilot_keeps_only_what_ap_mission_packs() {
        // A waypoint: the hold only, altitude in centimetres, frame 3.
        let s = mission_form(
            &wp(MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 12.3456),
            Flavour::ArduPilot,
        );
        assert_eq!(s.frame, MAV_FRAME_GLOBAL_RELATIVE_ALT);
        assert_eq!(s.params, [1.0, 0.0, 0.0, 0.0]);
        assert!((s.z - 12.34).abs() < 1e-5, "{}", s.z);
        // A gimbal item: whole degrees (truncated), frame 0.
        let g = MissionItem {
            x: 12 | 0x100,
            ..MissionItem::command(
                MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                [-12.7, 271.9, 0.0, 0.0],
                0.0,
            )
        };
        let s = mission_form(&g, Flavour::ArduPilot);
        assert_eq!(s.frame, MAV_FRAME_GLOBAL);
        assert_eq!(s.params, [-12.0, 271.0, 0.0, 0.0]);
        assert_eq!(s.x, 12, "flags are a uint8");
        // NAV_LAND param4 NaN comes back as +1.
        let l = MissionItem {
            command: MAV_CMD_NAV_LAND,
            params: [0.0, 0.0, 0.0, f32::NAN],
            ..wp(MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0)
        };
        assert_eq!(mission_form(&l, Flavour::ArduPilot).params[3], 1.0);
    }

    #[test]
    fn px4_returns_int_frames_and_everything_else_as_sent() {
        let s = mission_form(&wp(MAV_FRAME_GLOBAL_RELATIVE_ALT, 12.3456), Flavour::Px4);
        assert_eq!(s.frame, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!(s.params, [1.0, 1.0, 0.0, 270.0]);
        let g = MissionItem::command(
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            [-12.7, 1.0, f32::NAN, f32::NAN],
            0.0,
        );
        let s = mission_form(&g, Flavour::Px4);
        assert_eq!(s.frame, MAV_FRAME_MISSION);
        assert!(
            compare(&g, &s, Flavour::Px4, MISSION).is_ok(),
            "NaN equals NaN"
        );
    }

    #[test]
    fn fence_points_come_back_with_param1_only_and_no_autocontinue() {
        // Both seen on real firmware: an item-by-item check of a fence that did not
        // model this failed on "autocontinue: sent true, vehicle holds false".
        let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
        let c = MissionItem {
            command: MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
            params: [100.0, 0.0, 0.0, 0.0],
            ..wp(MAV_FRAME_GLOBAL, 0.0)
        };
        for f in [Flavour::ArduPilot, Flavour::Px4] {
            let s = stored_form(&c, f, fence);
            assert!(!s.autocontinue, "{f:?}");
            assert_eq!(s.params, [100.0, 0.0, 0.0, 0.0]);
        }
        assert_eq!(
            stored_form(&c, Flavour::Px4, fence).frame,
            MAV_FRAME_GLOBAL_INT
        );
        assert_eq!(
            stored_form(&c, Flavour::ArduPilot, fence).frame,
            MAV_FRAME_GLOBAL
        );
    }

    #[test]
    fn a_real_difference_names_the_field_and_the_three_values() {
        let sent = wp(MAV_FRAME_GLOBAL_RELATIVE_ALT, 12.3456);
        let mut got = mission_form(&sent, Flavour::ArduPilot);
        assert!(compare(&sent, &got, Flavour::ArduPilot, MISSION).is_ok());
        got.z = 15.0;
        let e = compare(&sent, &got, Flavour::ArduPilot, MISSION).unwrap_err();
        assert!(
            e.contains("NAV_WAYPOINT altitude, m: sent 12.3456 (ArduPilot stores it as 12.34"),
            "{e}"
        );
        assert!(e.ends_with("vehicle holds 15"), "{e}");
        let mut got = mission_form(&sent, Flavour::Px4);
        got.params[0] = 0.0;
        let e = compare(&sent, &got, Flavour::Px4, MISSION).unwrap_err();
        assert_eq!(
            e,
            "MAV_CMD_NAV_WAYPOINT param1 (hold, s): sent 1, vehicle holds 0"
        );
    }
}
