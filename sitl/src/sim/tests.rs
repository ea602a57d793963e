use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;

use super::test_support::{command_long, item, mission_count, GCS};
use super::*;

fn cmd(sim: &mut Sim, command: MavCmd, p: [f32; 7]) -> (MavResult, Vec<MavMessage>) {
    cmd_conf(sim, command, p, 0)
}

static SEQ: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(1);

fn cmd_conf(sim: &mut Sim, command: MavCmd, p: [f32; 7], conf: u8) -> (MavResult, Vec<MavMessage>) {
    let seq = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    cmd_seq(sim, command, p, conf, seq)
}

fn cmd_seq(
    sim: &mut Sim,
    command: MavCmd,
    p: [f32; 7],
    conf: u8,
    sequence: u8,
) -> (MavResult, Vec<MavMessage>) {
    let header = MavHeader { sequence, ..GCS };
    let out = sim.handle(&command_long(command, p, conf), &header);
    let r = out
        .iter()
        .find_map(|m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .expect("every command is acknowledged");
    (r, out)
}

/// Numbers the items 0, 1, … in their order.
fn renumber(items: &mut [MISSION_ITEM_INT_DATA]) {
    for (i, it) in items.iter_mut().enumerate() {
        it.seq = i as u16;
    }
}

/// A LOITER_UNLIM at (`lat`, `lon`), `z` m above home (seq 0: number it).
fn loiter_unlim(lat: i32, lon: i32, z: f32) -> MISSION_ITEM_INT_DATA {
    item(
        0,
        MavCmd::MAV_CMD_NAV_LOITER_UNLIM,
        REL,
        [0.0; 4],
        lat,
        lon,
        z,
    )
}

/// Command params 1 to 7: `first`, then zeros.
fn params(first: &[f32]) -> [f32; 7] {
    let mut p = [0.0; 7];
    p[..first.len()].copy_from_slice(first);
    p
}

/// COMMAND_LONG arm (param1 = 1).
fn arm(sim: &mut Sim) -> (MavResult, Vec<MavMessage>) {
    cmd(sim, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, params(&[1.0]))
}

/// COMMAND_LONG NAV_TAKEOFF to `alt` (param7; the frame is the personality's).
fn takeoff(sim: &mut Sim, alt: f32) -> (MavResult, Vec<MavMessage>) {
    cmd(
        sim,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt],
    )
}

fn run(sim: &mut Sim, seconds: f64) -> Vec<MavMessage> {
    let mut out = Vec::new();
    for _ in 0..(seconds / 0.02).round() as usize {
        out.extend(sim.step(0.02));
    }
    out
}

fn run_until(sim: &mut Sim, max_s: f64, f: impl Fn(&Sim) -> bool) -> Vec<MavMessage> {
    let mut out = Vec::new();
    let mut t = 0.0;
    while t < max_s {
        out.extend(sim.step(0.02));
        t += 0.02;
        if f(sim) {
            return out;
        }
    }
    panic!(
        "condition not met within {max_s} s: mode {:?} armed {} pos {:?} seq {}",
        sim.mode(),
        sim.armed(),
        sim.quad().state.pos_ned_m,
        sim.mission_seq()
    );
}

/// An item without a position (a DO or condition item, MAV_FRAME_MISSION).
fn do_item(seq: u16, command: MavCmd, p: [f32; 4]) -> MISSION_ITEM_INT_DATA {
    item(seq, command, MIS, p, 0, 0, 0.0)
}

/// param1..4 of a NAV item with no hold, radius or orbit, its yaw left to the vehicle.
const NO_YAW: [f32; 4] = [0.0, 0.0, 0.0, f32::NAN];

/// lat/lon degE7 of a point `n`, `e` metres from home.
fn ll(sim: &Sim, n: f64, e: f64) -> (i32, i32) {
    let g = sim.origin().to_geo(&nalgebra::Vector3::new(n, e, 0.0));
    (g.lat_deg_e7(), g.lon_deg_e7())
}

fn upload(sim: &mut Sim, items: &[MISSION_ITEM_INT_DATA]) {
    let out = sim.handle(
        &mission_count(items.len() as u16, MavMissionType::MAV_MISSION_TYPE_MISSION),
        &GCS,
    );
    assert!(!out.is_empty());
    let mut last = vec![];
    for it in items {
        last = sim.handle(&MavMessage::MISSION_ITEM_INT(it.clone()), &GCS);
    }
    assert!(
        last.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)),
        "{last:?}"
    );
}

/// ArduPilot's seq 0: the home position, a placeholder the vehicle replaces with its own.
fn home_placeholder() -> MISSION_ITEM_INT_DATA {
    item(
        0,
        MavCmd::MAV_CMD_NAV_WAYPOINT,
        MavFrame::MAV_FRAME_GLOBAL,
        [0.0; 4],
        0,
        0,
        0.0,
    )
}

const REL: MavFrame = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
const MIS: MavFrame = MavFrame::MAV_FRAME_MISSION;

fn scan_mission(sim: &Sim, home_item: bool) -> Vec<MISSION_ITEM_INT_DATA> {
    use MavCmd::*;
    let (a_lat, a_lon) = ll(sim, 30.0, 0.0);
    let (b_lat, b_lon) = ll(sim, 30.0, 20.0);
    let nan = f32::NAN;
    let mut v = vec![];
    if home_item {
        v.push(home_placeholder());
    }
    let body = [
        item(0, MAV_CMD_NAV_TAKEOFF, REL, NO_YAW, 0, 0, 10.0),
        do_item(0, MAV_CMD_DO_CHANGE_SPEED, [1.0, 6.0, -1.0, 0.0]),
        item(
            0,
            MAV_CMD_NAV_WAYPOINT,
            REL,
            [1.0, 1.5, 0.0, 90.0],
            a_lat,
            a_lon,
            12.0,
        ),
        item(
            0,
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            MIS,
            // ArduPilot refuses NaN rates (INVALID_PARAM3); PX4 takes NaN = "no rate".
            if home_item {
                [-30.0, 0.0, 0.0, 0.0]
            } else {
                [-30.0, 0.0, nan, nan]
            },
            0,
            0,
            0.0,
        ),
        do_item(0, MAV_CMD_IMAGE_START_CAPTURE, [0.0, 0.0, 1.0, 0.0]),
        item(
            0,
            MAV_CMD_NAV_WAYPOINT,
            REL,
            [0.0, 2.0, 0.0, nan],
            b_lat,
            b_lon,
            12.0,
        ),
        item(0, MAV_CMD_NAV_LAND, REL, [0.0; 4], 0, 0, 0.0),
    ];
    v.extend(body);
    if !home_item {
        // PX4: the mission takes gimbal control before pointing it (without it the
        // gimbal manager denies the mission's PITCHYAW, as real PX4 does).
        let at = v
            .iter()
            .position(|x| x.command == MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW)
            .unwrap();
        v.insert(
            at,
            do_item(
                0,
                MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
                [-2.0, -2.0, -1.0, -1.0],
            ),
        );
    }
    renumber(&mut v);
    v
}

#[test]
fn px4_prearm_then_flies_the_mission_with_capture_and_lands() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let mission = scan_mission(&sim, false);
    upload(&mut sim, &mission);
    // Not armable before the GPS/EKF settle.
    let (r, out) = arm(&mut sim);
    assert_eq!(r, MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    assert!(out.iter().any(|m| matches!(m, MavMessage::STATUSTEXT(_))));
    run(&mut sim, 5.1);
    assert!(sim.prearm_ok());
    let (r, _) = arm(&mut sim);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let (r, _) = cmd(&mut sim, MavCmd::MAV_CMD_MISSION_START, [0.0; 7]);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.mode(), FlightMode::Mission);
    let hb = sim.heartbeat_msg();
    let MavMessage::HEARTBEAT(hb) = hb else {
        unreachable!()
    };
    assert_eq!(hb.custom_mode, (4 << 16) | (4 << 24));
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    let out = run_until(&mut sim, 120.0, |s| !s.armed());
    let reached: Vec<u16> = out
        .iter()
        .filter_map(|m| match m {
            MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .collect();
    // NAV items only, each repeated about once a second while it is the last reached.
    let mut firsts = reached.clone();
    firsts.dedup();
    assert_eq!(firsts, vec![0, 2, 6, 7]);
    assert!(reached.len() > firsts.len(), "repeated: {reached:?}");
    assert_eq!(sim.mission_state(), MissionState::MISSION_STATE_COMPLETE);
    // The capture happened at waypoint A, heading east (param4 = 90°), camera 30° down.
    assert_eq!(sim.captures().len(), 1);
    let c = &sim.captures()[0];
    assert!(
        (c.pos_ned_m - nalgebra::Vector3::new(30.0, 0.0, -12.0)).norm() < 1.6,
        "{:?}",
        c.pos_ned_m
    );
    assert!(
        (c.vehicle_yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 0.1,
        "{}",
        c.vehicle_yaw_rad
    );
    assert!((c.gimbal_pitch_rad + 30f64.to_radians()).abs() < 1e-9);
    assert!(out
        .iter()
        .any(|m| matches!(m, MavMessage::CAMERA_IMAGE_CAPTURED(i) if i.image_index == 0)));
    assert!(out
        .iter()
        .any(|m| matches!(m, MavMessage::CAMERA_TRIGGER(t) if t.seq == 0)));
    // Landed at waypoint B.
    let p = sim.quad().state.pos_ned_m;
    // NAV_LAND without lat/lon lands where it is: within the acceptance radius (2 m) of B.
    assert!(
        (p - nalgebra::Vector3::new(30.0, 20.0, 0.0)).norm() < 2.5,
        "{p:?}"
    );
    assert!((sim.cruise_speed_m_s() - 6.0).abs() < 1e-9);
}

#[test]
fn same_seed_same_telemetry() {
    let fly = || {
        let mut sim = Sim::new(SimConfig {
            seed: 7,
            ..SimConfig::new(Personality::Px4)
        });
        run(&mut sim, 6.0);
        arm(&mut sim);
        takeoff(&mut sim, 40.0);
        format!("{:?}", run(&mut sim, 8.0))
    };
    assert_eq!(fly(), fly());
}

#[test]
fn px4_takeoff_command_is_amsl_and_ends_in_hold() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    run(&mut sim, 5.5);
    arm(&mut sim);
    let (r, _) = takeoff(&mut sim, 38.0);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.mode(), FlightMode::Takeoff);
    run_until(&mut sim, 20.0, |s| s.mode() == FlightMode::Hold);
    run(&mut sim, 3.0);
    assert!((sim.quad().state.pos_ned_m.z + 8.0).abs() < 0.3);
    // Disarm in the air is refused; RTL brings it home and it disarms itself.
    let (r, _) = cmd(&mut sim, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    let (r, _) = cmd(&mut sim, MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    run_until(&mut sim, 90.0, |s| !s.armed());
    assert!(sim.quad().state.pos_ned_m.norm() < 1.0);
}

#[test]
fn duplicate_and_unsupported_commands() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    run(&mut sim, 5.5);
    let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let (r1, _) = cmd_seq(&mut sim, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm, 0, 77);
    let n_events = sim
        .drain_log()
        .iter()
        .filter(|r| matches!(r, LogRecord::Event(e) if e.kind == "arm"))
        .count();
    // The same frame delivered twice (same sequence number): cached ack, not re-executed.
    let (r2, _) = cmd_seq(&mut sim, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm, 0, 77);
    let again = sim
        .drain_log()
        .iter()
        .filter(|r| matches!(r, LogRecord::Event(e) if e.kind == "arm"))
        .count();
    assert_eq!(
        (r1, r2),
        (
            MavResult::MAV_RESULT_ACCEPTED,
            MavResult::MAV_RESULT_ACCEPTED
        )
    );
    assert_eq!((n_events, again), (1, 0), "duplicate executed twice");
    let (r, _) = cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_SERVO, [1.0; 7]);
    assert_eq!(r, MavResult::MAV_RESULT_UNSUPPORTED);
}

#[test]
fn request_message_and_capabilities() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (r, out) = cmd(&mut sim, MavCmd::MAV_CMD_REQUEST_MESSAGE, params(&[148.0]));
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let caps = out.iter().find_map(|m| match m {
        MavMessage::AUTOPILOT_VERSION(v) => Some(v.capabilities),
        _ => None,
    });
    let caps = caps.expect("AUTOPILOT_VERSION answered");
    assert!(caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT));
    assert!(caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2));
    let (r, out) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        params(&[1.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert!(out
        .iter()
        .any(|m| matches!(m, MavMessage::AUTOPILOT_VERSION(_))));
    // SET_MESSAGE_INTERVAL: ATTITUDE at 2 Hz instead of 20 Hz.
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        params(&[30.0, 500_000.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let out = run(&mut sim, 1.9);
    let n = out
        .iter()
        .filter(|m| matches!(m, MavMessage::ATTITUDE(_)))
        .count();
    assert_eq!(n, 4, "ATTITUDE at 2 Hz over 1.9 s");
    let hb: Vec<_> = out
        .iter()
        .filter_map(|m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(hb.len(), 2);
    assert_eq!(hb[0].autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(hb[0].mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb[0].custom_mode, 0);
    assert!(hb[0]
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
}

#[test]
fn ardupilot_guided_takeoff_then_auto_with_condition_yaw() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (a_lat, a_lon) = ll(&sim, 20.0, 0.0);
    let items = vec![
        item(
            0,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_GLOBAL,
            [0.0; 4],
            0,
            0,
            0.0,
        ),
        item(1, MAV_CMD_NAV_TAKEOFF, REL, [0.0; 4], 0, 0, 8.0),
        item(2, MAV_CMD_NAV_WAYPOINT, REL, [0.0; 4], a_lat, a_lon, 8.0),
        do_item(3, MAV_CMD_CONDITION_YAW, [270.0, 30.0, 1.0, 0.0]),
        item(4, MAV_CMD_DO_DIGICAM_CONTROL, MIS, [0.0; 4], 1, 0, 0.0),
        do_item(5, MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 4]),
    ];
    upload(&mut sim, &items);
    // ArduPilot: arming before the fix FAILS (Copter reports every arming failure as
    // MAV_RESULT_FAILED) with an "Arm: " text.
    let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let (r, out) = cmd(&mut sim, MAV_CMD_COMPONENT_ARM_DISARM, arm);
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert!(has_text(&out, "Arm: "), "{out:?}");
    run(&mut sim, 5.5);
    let guided = [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        cmd(&mut sim, MAV_CMD_DO_SET_MODE, guided).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        cmd_conf(&mut sim, MAV_CMD_COMPONENT_ARM_DISARM, arm, 1).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        cmd(
            &mut sim,
            MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0]
        )
        .0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    run_until(&mut sim, 15.0, |s| s.quad().state.pos_ned_m.z < -4.8);
    assert_eq!(sim.mode(), FlightMode::Guided);
    let auto = [1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        cmd(&mut sim, MAV_CMD_DO_SET_MODE, auto).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(sim.mission_seq(), 1, "ArduPilot starts after home");
    run_until(&mut sim, 120.0, |s| !s.armed());
    let c = &sim.captures()[0];
    assert!((crate::vehicle::wrap_pi(c.vehicle_yaw_rad - 270f64.to_radians())).abs() < 0.04);
    assert!(sim.quad().state.pos_ned_m.norm() < 1.0);
}

#[test]
fn px4_offboard_needs_stream_and_fails_safe() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    run(&mut sim, 5.5);
    let offboard = [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, offboard).0,
        MavResult::MAV_RESULT_DENIED
    );
    let sp = |sim: &mut Sim| {
        sim.handle(
            &MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                x: 5.0,
                y: 3.0,
                z: -6.0,
                yaw: 1.0,
                // 0x09F8: position + yaw (0x0DF8 would ignore yaw too).
                type_mask: PositionTargetTypemask::from_bits_retain(0x09F8),
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                target_system: 1,
                target_component: 1,
                ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
            }),
            &GCS,
        )
    };
    for _ in 0..5 {
        sp(&mut sim);
        run(&mut sim, 0.1);
    }
    assert_eq!(
        cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, offboard).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    arm(&mut sim);
    for _ in 0..100 {
        sp(&mut sim);
        run(&mut sim, 0.1);
    }
    let p = sim.quad().state.pos_ned_m;
    assert!(
        (p - nalgebra::Vector3::new(5.0, 3.0, -6.0)).norm() < 0.3,
        "{p:?}"
    );
    assert!((sim.quad().state.yaw_rad() - 1.0).abs() < 0.05);
    // Stream stops: after 1 s the vehicle holds.
    run(&mut sim, 0.8);
    assert_eq!(sim.mode(), FlightMode::Guided);
    run(&mut sim, 0.4);
    assert_eq!(sim.mode(), FlightMode::Hold);
}

#[test]
fn mission_set_current_and_clear() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let m = scan_mission(&sim, false);
    upload(&mut sim, &m);
    let out = sim.handle(
        &MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
            seq: 2,
            target_system: 1,
            target_component: 1,
        }),
        &GCS,
    );
    assert!(out
        .iter()
        .any(|m| matches!(m, MavMessage::MISSION_CURRENT(c) if c.seq == 2 && c.total == 8)));
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
        params(&[40.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    let out = sim.handle(
        &MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
        &GCS,
    );
    assert!(out.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)));
    assert!(sim.missions().mission().is_empty());
    assert_eq!(sim.mission_state(), MissionState::MISSION_STATE_NO_MISSION);
}

#[test]
fn messages_for_other_systems_are_ignored() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let out = sim.handle(
        &MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
            param1: 148.0,
            target_system: 42,
            ..COMMAND_LONG_DATA::DEFAULT
        }),
        &GCS,
    );
    assert!(out.is_empty());
}

#[test]
fn fence_and_rally_are_separate_stores_and_legacy_float_items_are_accepted() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let mission = scan_mission(&sim, true);
    upload(&mut sim, &mission);
    let send_count =
        |sim: &mut Sim, t: MavMissionType, n: u16| sim.handle(&mission_count(n, t), &GCS);
    // Fence: a circle, sent as legacy float MISSION_ITEM (degrees), answering MISSION_REQUEST.
    let out = send_count(&mut sim, MavMissionType::MAV_MISSION_TYPE_FENCE, 1);
    assert!(
        matches!(out.as_slice(), [MavMessage::MISSION_REQUEST(r)] if r.seq == 0 && r.mission_type == MavMissionType::MAV_MISSION_TYPE_FENCE)
    );
    let out = sim.handle(
        &MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
            param1: 80.0,
            x: 47.655,
            y: -122.308,
            z: 0.0,
            seq: 0,
            command: MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            target_system: 1,
            target_component: 1,
            ..MISSION_ITEM_DATA::DEFAULT
        }),
        &GCS,
    );
    assert!(out.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED && a.mission_type == MavMissionType::MAV_MISSION_TYPE_FENCE)));
    let fence = &sim
        .missions()
        .store(MavMissionType::MAV_MISSION_TYPE_FENCE)
        .items;
    assert_eq!(fence.len(), 1);
    // f32 degrees carry only ~0.5 m of resolution at this longitude (why MISSION_ITEM is
    // deprecated): compare within half an f32 ulp.
    assert!((fence[0].x - 476_550_000).abs() <= 20, "{}", fence[0].x);
    assert!((fence[0].y + 1_223_080_000).abs() <= 40, "{}", fence[0].y);
    // A waypoint is not a rally point: rejected, and nothing else changed.
    send_count(&mut sim, MavMissionType::MAV_MISSION_TYPE_RALLY, 1);
    let mut wp = mission[2].clone();
    wp.seq = 0;
    wp.mission_type = MavMissionType::MAV_MISSION_TYPE_RALLY;
    let out = sim.handle(&MavMessage::MISSION_ITEM_INT(wp), &GCS);
    assert!(out.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_UNSUPPORTED)));
    assert!(sim
        .missions()
        .store(MavMissionType::MAV_MISSION_TYPE_RALLY)
        .items
        .is_empty());
    assert_eq!(sim.missions().mission().len(), mission.len());
    // Downloading the fence gives it back.
    let out = sim.handle(
        &MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
        }),
        &GCS,
    );
    assert!(matches!(out.as_slice(), [MavMessage::MISSION_COUNT(c)] if c.count == 1));
}

#[test]
fn ardupilot_guided_follows_velocity_setpoints_then_stops_after_timeout() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    run(&mut sim, 5.5);
    cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, params(&[1.0, 4.0]));
    arm(&mut sim);
    takeoff(&mut sim, 6.0);
    run_until(&mut sim, 15.0, |s| s.quad().state.pos_ned_m.z < -5.8);
    run(&mut sim, 1.0);
    // Velocity only (type_mask 0x0DC7): 2 m/s east.
    let vel = SET_POSITION_TARGET_LOCAL_NED_DATA {
        vy: 2.0,
        type_mask: PositionTargetTypemask::from_bits_retain(0x0DC7),
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        target_system: 1,
        target_component: 1,
        ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    };
    for _ in 0..30 {
        sim.handle(
            &MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel.clone()),
            &GCS,
        );
        run(&mut sim, 0.1);
    }
    let v = sim.quad().state.vel_ned_m_s;
    assert!((v.y - 2.0).abs() < 0.15 && v.x.abs() < 0.15, "{v:?}");
    // No more setpoints: after the 3 s GUIDED timeout the vehicle stops and holds.
    run(&mut sim, 6.0);
    assert!(sim.quad().state.vel_ned_m_s.norm() < 0.2);
    assert_eq!(sim.mode(), FlightMode::Guided);
}

#[test]
fn gimbal_commands_show_in_status_and_captures() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    // PX4: take gimbal control first (the sender's own sysid / compid).
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        params(&[255.0, 190.0, -1.0, -1.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    // Pitch −45°, yaw 30° right of the nose.
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        params(&[-45.0, 30.0, f32::NAN, f32::NAN]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let Some(MavMessage::GIMBAL_DEVICE_ATTITUDE_STATUS(g)) = sim.build_message(285) else {
        panic!("no gimbal status")
    };
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        f64::from(g.q[0]),
        f64::from(g.q[1]),
        f64::from(g.q[2]),
        f64::from(g.q[3]),
    ));
    let (roll, pitch, yaw) = q.euler_angles();
    assert!(
        roll.abs() < 1e-6
            && (pitch.to_degrees() + 45.0).abs() < 1e-3
            && (yaw.to_degrees() - 30.0).abs() < 1e-3
    );
    assert!((f64::from(g.delta_yaw).to_degrees() - 30.0).abs() < 1e-3);
    // A capture now records that camera orientation; boresight = camera x axis. (PX4 takes
    // pictures through camera_trigger: DO_DIGICAM_CONTROL with param5 = 1.)
    let (r, out) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_DIGICAM_CONTROL,
        params(&[0.0, 0.0, 0.0, 0.0, 1.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let Some(MavMessage::CAMERA_IMAGE_CAPTURED(c)) = out
        .iter()
        .find(|m| matches!(m, MavMessage::CAMERA_IMAGE_CAPTURED(_)))
    else {
        panic!("no CAMERA_IMAGE_CAPTURED: {out:?}")
    };
    assert_eq!(c.image_index, 0);
    let bore = sim.captures()[0].cam_att * nalgebra::Vector3::x();
    // 45° down, 30° east of north.
    assert!((bore.z - 45f64.to_radians().sin()).abs() < 1e-9, "{bore:?}");
    assert!((bore.y.atan2(bore.x).to_degrees() - 30.0).abs() < 1e-6);
    // DO_MOUNT_CONTROL (legacy) also aims it.
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_MOUNT_CONTROL,
        [-90.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
    );
    assert!((sim.gimbal().pitch_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-9);
}

// ----- parameters, geofence, wind / noise -------------------------------------------------

fn param_set(sim: &mut Sim, name: &str, value: f32, t: MavParamType) -> Vec<MavMessage> {
    sim.handle(
        &MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: t,
        }),
        &GCS,
    )
}

fn param_values(out: &[MavMessage]) -> Vec<PARAM_VALUE_DATA> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::PARAM_VALUE(v) => Some(v.clone()),
            _ => None,
        })
        .collect()
}

fn upload_typed(
    sim: &mut Sim,
    items: &[MISSION_ITEM_INT_DATA],
    t: MavMissionType,
) -> MavMissionResult {
    sim.handle(&mission_count(items.len() as u16, t), &GCS);
    let mut result = None;
    for (i, it) in items.iter().enumerate() {
        let it = MISSION_ITEM_INT_DATA {
            seq: i as u16,
            mission_type: t,
            ..it.clone()
        };
        for m in sim.handle(&MavMessage::MISSION_ITEM_INT(it), &GCS) {
            if let MavMessage::MISSION_ACK(a) = m {
                result = Some(a.mavtype);
            }
        }
    }
    result.expect("the upload ends with an ACK")
}

/// Takeoff to 10 m, then one waypoint `north_m` north of home at 10 m (acceptance radius from
/// the parameters: param2 = 0), then loiter.
fn straight_mission(sim: &Sim, north_m: f64, home_item: bool) -> Vec<MISSION_ITEM_INT_DATA> {
    use MavCmd::*;
    let (lat, lon) = ll(sim, north_m, 0.0);
    let mut v = vec![];
    if home_item {
        v.push(home_placeholder());
    }
    v.push(item(0, MAV_CMD_NAV_TAKEOFF, REL, NO_YAW, 0, 0, 10.0));
    v.push(item(0, MAV_CMD_NAV_WAYPOINT, REL, NO_YAW, lat, lon, 10.0));
    v.push(loiter_unlim(lat, lon, 10.0));
    renumber(&mut v);
    v
}

/// Uploads `items`, arms and starts the mission, and flies it (200 s at
/// most): the greatest climb and descent rates, m/s, while the current item
/// is one of `seqs`.
fn fly_max_climb_descent(
    sim: &mut Sim,
    items: &[MISSION_ITEM_INT_DATA],
    seqs: [u16; 2],
) -> (f64, f64) {
    upload(sim, items);
    arm_and_start(sim);
    let (mut up, mut down) = (0.0f64, 0.0f64);
    while sim.armed() && sim.time_s() < 200.0 {
        sim.step(0.02);
        if seqs.contains(&sim.mission_seq()) {
            let vz = sim.quad().state.vel_ned_m_s.z;
            up = up.max(-vz);
            down = down.max(vz);
        }
    }
    (up, down)
}

fn arm_and_start(sim: &mut Sim) {
    run(sim, 5.1);
    if sim.config().personality == Personality::ArduPilot {
        // ArduPilot arms in a non-AUTO mode, then switches.
        let (r, _) = cmd(sim, MavCmd::MAV_CMD_DO_SET_MODE, params(&[1.0, 5.0]));
        assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    }
    let (r, _) = arm(sim);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let (r, _) = cmd(sim, MavCmd::MAV_CMD_MISSION_START, [0.0; 7]);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
}

/// Flies until `seq` is reached; returns (max horizontal speed, horizontal distance to the
/// waypoint at the moment it was reached).
fn fly_to_reach(sim: &mut Sim, seq: u16, target_n: f64, max_s: f64) -> (f64, f64) {
    let mut vmax: f64 = 0.0;
    let mut t = 0.0;
    while t < max_s {
        let out = sim.step(0.02);
        t += 0.02;
        let v = sim.quad().state.vel_ned_m_s;
        vmax = vmax.max(v.xy().norm());
        if out
            .iter()
            .any(|m| matches!(m, MavMessage::MISSION_ITEM_REACHED(r) if r.seq == seq))
        {
            let p = sim.quad().state.pos_ned_m;
            return (vmax, (p.x - target_n).hypot(p.y));
        }
    }
    panic!(
        "item {seq} not reached in {max_s} s: pos {:?}",
        sim.quad().state.pos_ned_m
    );
}

#[test]
fn px4_param_protocol_list_read_set() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let list = param_values(&sim.handle(
        &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        }),
        &GCS,
    ));
    let n = sim.params().len();
    assert_eq!(list.len(), n);
    for (i, v) in list.iter().enumerate() {
        assert_eq!((v.param_index as usize, v.param_count as usize), (i, n));
    }
    let names: Vec<String> = list
        .iter()
        .map(|v| v.param_id.to_str().unwrap().to_string())
        .collect();
    for want in [
        "MPC_XY_CRUISE",
        "MIS_TAKEOFF_ALT",
        "COM_OF_LOSS_T",
        "GF_ACTION",
        "GF_MAX_HOR_DIST",
        "GF_MAX_VER_DIST",
        "NAV_ACC_RAD",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing from {names:?}"
        );
    }
    // GF_ACTION is INT32, bytewise-encoded.
    let gf = list
        .iter()
        .find(|v| v.param_id.to_str().unwrap() == "GF_ACTION")
        .unwrap();
    assert_eq!(gf.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
    assert_eq!(gf.param_value.to_bits(), 2);
    // Read by name and by index.
    let read = |sim: &mut Sim, id: &str, index: i16| {
        param_values(&sim.handle(
            &MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: index,
                target_system: 1,
                target_component: 1,
                param_id: id.into(),
            }),
            &GCS,
        ))
    };
    let by_name = read(&mut sim, "NAV_ACC_RAD", -1);
    assert_eq!(by_name.len(), 1);
    let by_index = read(&mut sim, "", by_name[0].param_index as i16);
    assert_eq!(by_index, by_name);
    // Unknown: STATUSTEXT, no PARAM_VALUE.
    let out = sim.handle(
        &MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: "NO_SUCH".into(),
        }),
        &GCS,
    );
    assert!(param_values(&out).is_empty());
    assert!(out.iter().any(|m| matches!(m, MavMessage::STATUSTEXT(t) if t.text.to_str().unwrap().contains("unknown param"))));
    // Set: echo with the new value; out of range: echo with the old value.
    let echo = param_values(&param_set(
        &mut sim,
        "MPC_XY_CRUISE",
        8.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ));
    assert_eq!(echo.len(), 1);
    assert_eq!(echo[0].param_value, 8.0);
    assert_eq!(sim.cruise_speed_m_s(), 8.0);
    let echo = param_values(&param_set(
        &mut sim,
        "MPC_XY_CRUISE",
        99.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ));
    assert_eq!(echo[0].param_value, 8.0);
    let out = param_set(
        &mut sim,
        "NOT_A_PARAM",
        1.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    assert!(param_values(&out).is_empty());
}

#[test]
fn px4_params_drive_cruise_speed_and_acceptance_radius() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    param_set(
        &mut sim,
        "MPC_XY_CRUISE",
        9.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    param_set(
        &mut sim,
        "NAV_ACC_RAD",
        6.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    let m = straight_mission(&sim, 80.0, false);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    let (vmax, d) = fly_to_reach(&mut sim, 1, 80.0, 60.0);
    assert!(
        vmax > 8.0 && vmax < 9.0 * 1.15,
        "max speed {vmax} m/s for cruise 9"
    );
    assert!(d > 4.5 && d <= 6.05, "reached at {d} m for NAV_ACC_RAD 6");
    // The defaults give a different flight: 5 m/s and 2 m.
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let m = straight_mission(&sim, 80.0, false);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    let (vmax, d) = fly_to_reach(&mut sim, 1, 80.0, 60.0);
    assert!(vmax < 5.0 * 1.15, "{vmax}");
    assert!(d <= 2.05, "{d}");
}

#[test]
fn ardupilot_params_wpnav_and_silent_rejections() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let r32 = MavParamType::MAV_PARAM_TYPE_REAL32;
    let echo = param_values(&param_set(&mut sim, "WPNAV_SPEED", 300.0, r32));
    assert_eq!(echo[0].param_value, 300.0);
    assert!(param_values(&param_set(&mut sim, "WPNAV_RADIUS", 500.0, r32)).len() == 1);
    // ArduPilot ignores the declared type; FENCE_ENABLE (INT8) set with a REAL32 type works
    // and is echoed as INT8 with a C-cast value.
    let echo = param_values(&param_set(&mut sim, "FENCE_ENABLE", 1.0, r32));
    assert_eq!(echo[0].param_type, MavParamType::MAV_PARAM_TYPE_INT8);
    assert_eq!(echo[0].param_value, 1.0);
    param_set(&mut sim, "FENCE_ENABLE", 0.0, r32);
    // Unknown names and NaN are ignored silently.
    assert!(param_set(&mut sim, "NOT_A_PARAM", 1.0, r32).is_empty());
    assert!(param_set(&mut sim, "WPNAV_SPEED", f32::NAN, r32).is_empty());
    assert_eq!(sim.params().get("WPNAV_SPEED"), Some(300.0));
    let m = straight_mission(&sim, 60.0, true);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    let (vmax, d) = fly_to_reach(&mut sim, 2, 60.0, 80.0);
    assert!(
        vmax > 2.6 && vmax < 3.0 * 1.15,
        "max speed {vmax} for WPNAV_SPEED 300 cm/s"
    );
    assert!(
        d > 3.5 && d <= 5.05,
        "reached at {d} m for WPNAV_RADIUS 500 cm"
    );
}

#[test]
fn px4_com_of_loss_t_sets_the_offboard_fallback() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    param_set(
        &mut sim,
        "COM_OF_LOSS_T",
        3.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    run(&mut sim, 5.1);
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        type_mask: PositionTargetTypemask::from_bits_retain(0x0DF8),
        z: -5.0,
        target_system: 1,
        target_component: 1,
        ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    for _ in 0..10 {
        sim.handle(&sp, &GCS);
        run(&mut sim, 0.1);
    }
    let (r, _) = cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, params(&[1.0, 6.0]));
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.mode(), FlightMode::Guided);
    // Stream stops: still OFFBOARD after 2.5 s (would have failed over after 1 s by default),
    // hold after 3 s.
    run(&mut sim, 2.5);
    assert_eq!(sim.mode(), FlightMode::Guided);
    run(&mut sim, 0.7);
    assert_eq!(sim.mode(), FlightMode::Hold);
}

fn square_fence(sim: &Sim, half_m: f64, inclusion: bool) -> Vec<MISSION_ITEM_INT_DATA> {
    let cmd = if inclusion {
        MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    } else {
        MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    };
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|&(n, e)| {
            let (lat, lon) = ll(sim, n * half_m, e * half_m);
            item(
                0,
                cmd,
                MavFrame::MAV_FRAME_GLOBAL_INT,
                [4.0, 0.0, 0.0, 0.0],
                lat,
                lon,
                0.0,
            )
        })
        .collect()
}

fn has_text(out: &[MavMessage], needle: &str) -> bool {
    out.iter().any(|m| matches!(m, MavMessage::STATUSTEXT(t) if t.text.to_str().unwrap_or("").contains(needle)))
}

#[test]
fn px4_leaving_an_inclusion_polygon_triggers_gf_action_rtl() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let fence = square_fence(&sim, 40.0, true);
    let fence_t = MavMissionType::MAV_MISSION_TYPE_FENCE;
    assert_eq!(
        upload_typed(&mut sim, &fence, fence_t),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(sim.fence_zones().len(), 1);
    // A malformed fence (vertex count 4, three vertices) is refused and the old one stays.
    assert_eq!(
        upload_typed(&mut sim, &fence[..3], fence_t),
        MavMissionResult::MAV_MISSION_INVALID_SEQUENCE
    );
    assert_eq!(sim.fence_zones().len(), 1);
    let echo = param_values(&param_set(
        &mut sim,
        "GF_ACTION",
        f32::from_bits(3),
        MavParamType::MAV_PARAM_TYPE_INT32,
    ));
    assert_eq!(echo[0].param_value.to_bits(), 3);
    let m = straight_mission(&sim, 80.0, false);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    let out = run_until(&mut sim, 60.0, |s| s.mode() != FlightMode::Mission);
    assert_eq!(sim.mode(), FlightMode::Rtl);
    assert_eq!(sim.fence_breach(), Some(crate::fence::Breach::Inclusion));
    assert!(has_text(&out, "Geofence violated: RTL"));
    let n = sim.quad().state.pos_ned_m.x;
    assert!((40.0..42.0).contains(&n), "breach detected at n = {n}");
    let log = sim.drain_log();
    assert!(log
        .iter()
        .any(|r| matches!(r, LogRecord::Event(e) if e.kind == "fence_breach")));
    // RTL brings it home and lands it; it never got far beyond the fence.
    let mut max_n: f64 = 0.0;
    for _ in 0..(120.0 / 0.02) as usize {
        sim.step(0.02);
        max_n = max_n.max(sim.quad().state.pos_ned_m.x);
        if !sim.armed() {
            break;
        }
    }
    assert!(!sim.armed(), "landed and disarmed after RTL");
    assert!(max_n < 50.0, "overshoot to n = {max_n}");
    assert!(sim.quad().state.pos_ned_m.xy().norm() < 1.5);
}

#[test]
fn ardupilot_flying_into_an_exclusion_circle_triggers_fence_action_land() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (lat, lon) = ll(&sim, 50.0, 0.0);
    let circle = item(
        0,
        MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        MavFrame::MAV_FRAME_GLOBAL_INT,
        [10.0, 0.0, 0.0, 0.0],
        lat,
        lon,
        0.0,
    );
    let fence_t = MavMissionType::MAV_MISSION_TYPE_FENCE;
    assert_eq!(
        upload_typed(&mut sim, &[circle], fence_t),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    let m = straight_mission(&sim, 80.0, true);
    upload(&mut sim, &m);
    // Fence disabled (FENCE_ENABLE 0, the default): the mission flies through the circle.
    {
        let mut free = Sim::new(SimConfig::new(Personality::ArduPilot));
        upload_typed(
            &mut free,
            &[sim.missions().store(fence_t).items[0].clone()],
            fence_t,
        );
        upload(&mut free, &m);
        arm_and_start(&mut free);
        fly_to_reach(&mut free, 2, 80.0, 60.0);
        assert_eq!(free.mode(), FlightMode::Mission);
    }
    let r32 = MavParamType::MAV_PARAM_TYPE_REAL32;
    param_set(&mut sim, "FENCE_ENABLE", 1.0, r32);
    param_set(&mut sim, "FENCE_ACTION", 2.0, r32);
    arm_and_start(&mut sim);
    let out = run_until(&mut sim, 60.0, |s| s.mode() != FlightMode::Mission);
    assert_eq!(sim.mode(), FlightMode::Land);
    assert!(has_text(&out, "Fence Breached: LAND (exclusion)"));
    let n = sim.quad().state.pos_ned_m.x;
    assert!((40.0..42.0).contains(&n), "breach detected at n = {n}");
    run_until(&mut sim, 60.0, |s| !s.airborne());
    assert!(
        sim.quad().state.pos_ned_m.x < 46.0,
        "landed short of the circle's centre"
    );
}

#[test]
fn px4_max_altitude_fence_holds() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    param_set(
        &mut sim,
        "GF_MAX_VER_DIST",
        6.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    let m = straight_mission(&sim, 30.0, false); // takes off to 10 m
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    run_until(&mut sim, 30.0, |s| s.mode() == FlightMode::Hold);
    assert_eq!(sim.fence_breach(), Some(crate::fence::Breach::MaxAltitude));
    run(&mut sim, 5.0);
    let alt = -sim.quad().state.pos_ned_m.z;
    assert!((5.5..8.0).contains(&alt), "held at {alt} m");
}

fn windy(seed: u64) -> SimConfig {
    let mut c = SimConfig::new(Personality::Px4);
    c.seed = seed;
    c.wind_ned_m_s = nalgebra::Vector3::new(0.0, 5.0, 0.0); // 5 m/s from the west
    c.gust_m_s = 1.5;
    c.gps_noise_m = 0.5;
    c
}

#[test]
fn wind_gusts_and_noise_track_within_bounds_and_are_seeded() {
    let fly = |seed: u64| {
        let mut sim = Sim::new(windy(seed));
        let m = straight_mission(&sim, 60.0, false);
        upload(&mut sim, &m);
        arm_and_start(&mut sim);
        // Cross-track error (east) while flying north, then station keeping at the loiter.
        let mut max_cross: f64 = 0.0;
        let mut hold_err: Vec<f64> = vec![];
        let mut t = 0.0;
        while t < 60.0 {
            sim.step(0.02);
            t += 0.02;
            let p = sim.quad().state.pos_ned_m;
            if sim.airborne() && p.z < -9.0 {
                max_cross = max_cross.max(p.y.abs());
            }
            if sim.mission_seq() == 2 && t > 30.0 {
                hold_err.push((p - nalgebra::Vector3::new(60.0, 0.0, -10.0)).norm());
            }
        }
        assert_eq!(sim.mission_seq(), 2, "mission flown to the loiter item");
        let rms = (hold_err.iter().map(|e| e * e).sum::<f64>() / hold_err.len() as f64).sqrt();
        (max_cross, rms, sim.drain_log())
    };
    let (cross, rms, log_a) = fly(7);
    assert!(
        cross < 2.5,
        "cross-track error {cross} m in 5 m/s wind + 1.5 m/s gusts"
    );
    assert!(rms < 1.5, "station-keeping RMS error {rms} m");
    assert!(rms > 0.05, "noise and gusts do move the vehicle ({rms} m)");
    let (_, _, log_b) = fly(7);
    assert_eq!(log_a, log_b, "one seed, one flight");
    let (_, _, log_c) = fly(8);
    assert_ne!(log_a, log_c, "another seed, another flight");
    // Without gusts and noise the steady wind alone is rejected almost perfectly.
    let mut c = windy(7);
    c.gust_m_s = 0.0;
    c.gps_noise_m = 0.0;
    let mut sim = Sim::new(c);
    let m = straight_mission(&sim, 20.0, false);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    run(&mut sim, 40.0);
    let e = (sim.quad().state.pos_ned_m - nalgebra::Vector3::new(20.0, 0.0, -10.0)).norm();
    assert!(e < 0.3, "steady-wind hover error {e} m");
}

/// Pass-through waypoints keep their speed straight on and slow to the
/// corner speed at a 90° turn.
#[test]
fn px4_pass_through_waypoints_keep_speed_and_slow_for_corners() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let wp = |sim: &Sim, n: f64, e: f64, hold: f32| {
        let (lat, lon) = ll(sim, n, e);
        item(
            0,
            MAV_CMD_NAV_WAYPOINT,
            REL,
            [hold, 0.0, 0.0, f32::NAN],
            lat,
            lon,
            10.0,
        )
    };
    let mut m = vec![item(0, MAV_CMD_NAV_TAKEOFF, REL, NO_YAW, 0, 0, 10.0)];
    m.push(wp(&sim, 40.0, 0.0, 0.0)); // 1: straight on to 2
    m.push(wp(&sim, 80.0, 0.0, 0.0)); // 2: a 90° corner toward 3
    m.push(wp(&sim, 80.0, 40.0, 2.0)); // 3: held 2 s
    m.push(wp(&sim, 80.0, 80.0, 0.0)); // 4
    let (lat, lon) = ll(&sim, 80.0, 80.0);
    m.push(loiter_unlim(lat, lon, 10.0));
    renumber(&mut m);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    let mut speed_at = [None::<f64>; 6];
    let mut t = 0.0;
    while t < 120.0 && speed_at[4].is_none() {
        let out = sim.step(0.02);
        t += 0.02;
        for msg in &out {
            if let MavMessage::MISSION_ITEM_REACHED(r) = msg {
                let v = sim.quad().state.vel_ned_m_s.xy().norm();
                speed_at[usize::from(r.seq)].get_or_insert(v);
            }
        }
    }
    let [_, Some(v1), Some(v2), Some(_), Some(_), _] = speed_at else {
        panic!("waypoints not reached: {speed_at:?}");
    };
    // Straight on: near cruise (5 m/s); a position-target stop would give
    // ≈ 3.8 m/s here (the P gain × the 2 m radius, with the velocity loop's lag).
    assert!(v1 > 4.5, "straight-on pass at {v1} m/s");
    // A 90° corner with the 2 m default acceptance radius: √(2.5 · 2) ≈ 2.2 m/s.
    assert!(v2 > 1.5 && v2 < 3.5, "corner at {v2} m/s");
    assert!(v2 < v1);
}

// ----- firmware-exact behaviour (see /work/shared/REAL_FIRMWARE.md and the firmware sources) --

fn reached_seqs(out: &[MavMessage]) -> Vec<u16> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .collect()
}

fn download_int(sim: &mut Sim, seq: u16) -> MISSION_ITEM_INT_DATA {
    let out = sim.handle(
        &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
        &GCS,
    );
    out.into_iter()
        .find_map(|m| match m {
            MavMessage::MISSION_ITEM_INT(i) => Some(i),
            _ => None,
        })
        .expect("MISSION_ITEM_INT")
}

fn ack_of(out: &[MavMessage], command: MavCmd) -> Option<MavResult> {
    out.iter().find_map(|m| match m {
        MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
        _ => None,
    })
}

#[test]
fn ardupilot_upload_refuses_nan_params_and_unknown_commands_and_keeps_the_old_mission() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let good = straight_mission(&sim, 20.0, true);
    upload(&mut sim, &good);
    let nan = f32::NAN;
    let cases = [
        // NaN param4 is allowed on NAV_WAYPOINT / TAKEOFF / LAND only.
        (
            do_item(
                0,
                MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                [-30.0, 0.0, 0.0, nan],
            ),
            MavMissionResult::MAV_MISSION_INVALID_PARAM4,
        ),
        (
            do_item(0, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, [nan, 0.0, 0.0, 0.0]),
            MavMissionResult::MAV_MISSION_INVALID_PARAM1,
        ),
        (
            item(
                0,
                MAV_CMD_NAV_WAYPOINT,
                REL,
                [0.0, nan, 0.0, nan],
                1,
                1,
                5.0,
            ),
            MavMissionResult::MAV_MISSION_INVALID_PARAM2,
        ),
        (
            do_item(
                0,
                MAV_CMD_IMAGE_START_CAPTURE,
                [0.0, 0.0, f32::INFINITY, 0.0],
            ),
            MavMissionResult::MAV_MISSION_INVALID_PARAM3,
        ),
        (
            item(0, MAV_CMD_NAV_WAYPOINT, REL, [0.0; 4], 1, 1, nan),
            MavMissionResult::MAV_MISSION_INVALID_PARAM7,
        ),
        (
            item(0, MAV_CMD_NAV_WAYPOINT, REL, [0.0; 4], 950_000_000, 1, 5.0),
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
        ),
        (
            do_item(
                0,
                MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
                [-2.0, -2.0, -1.0, -1.0],
            ),
            MavMissionResult::MAV_MISSION_UNSUPPORTED,
        ),
    ];
    for (bad, want) in cases {
        let items = vec![home_placeholder(), bad];
        let r = upload_typed(&mut sim, &items, MavMissionType::MAV_MISSION_TYPE_MISSION);
        assert_eq!(r, want);
        assert_eq!(
            sim.missions().mission().len(),
            good.len(),
            "old mission kept"
        );
    }
    // NaN param4 on a waypoint, take-off and land is fine.
    let ok = vec![
        home_placeholder(),
        item(1, MAV_CMD_NAV_TAKEOFF, REL, [0.0, 0.0, 0.0, nan], 0, 0, 5.0),
        item(2, MAV_CMD_NAV_WAYPOINT, REL, NO_YAW, 1, 1, 5.0),
        item(3, MAV_CMD_NAV_LAND, REL, [0.0, 0.0, 0.0, nan], 0, 0, 0.0),
    ];
    let r = upload_typed(&mut sim, &ok, MavMissionType::MAV_MISSION_TYPE_MISSION);
    assert_eq!(r, MavMissionResult::MAV_MISSION_ACCEPTED);
}

#[test]
fn ardupilot_download_returns_items_as_ap_mission_stores_them() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (lat, lon) = ll(&sim, 10.0, 5.0);
    let items = vec![
        home_placeholder(),
        item(1, MAV_CMD_NAV_TAKEOFF, REL, NO_YAW, 0, 0, 10.0),
        item(
            2,
            MAV_CMD_NAV_WAYPOINT,
            REL,
            [2.9, 1.5, 0.5, 90.0],
            lat,
            lon,
            12.345,
        ),
        item(
            3,
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            MIS,
            [-30.7, 10.9, 0.0, 0.0],
            16,
            0,
            0.0,
        ),
        do_item(4, MAV_CMD_CONDITION_YAW, [90.0, 20.0, 1.0, 0.0]),
        do_item(5, MAV_CMD_DO_CHANGE_SPEED, [1.0, 4.0, -1.0, 3.0]),
        do_item(6, MAV_CMD_IMAGE_START_CAPTURE, [0.0, 0.0, 1.0, 0.0]),
        do_item(7, MAV_CMD_DO_MOUNT_CONTROL, [-45.0, 0.0, 0.0, 0.0]),
        item(
            8,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_GLOBAL_INT,
            [0.0; 4],
            lat,
            lon,
            42.0,
        ),
        item(9, MAV_CMD_NAV_LAND, REL, NO_YAW, 0, 0, 0.0),
    ];
    upload(&mut sim, &items);
    let wp = download_int(&mut sim, 2);
    assert_eq!(wp.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT);
    assert_eq!(
        [wp.param1, wp.param2, wp.param3, wp.param4],
        [2.0, 0.0, 0.0, 0.0]
    );
    assert_eq!((wp.x, wp.y), (lat, lon));
    assert_eq!(wp.z, 1234.0f32 * 0.01, "int32 centimetres");
    let g = download_int(&mut sim, 3);
    assert_eq!(g.frame, MavFrame::MAV_FRAME_GLOBAL, "frame 0 on DO items");
    assert_eq!((g.param1, g.param2, g.x, g.z), (-30.0, 10.0, 16, 0.0));
    let y = download_int(&mut sim, 4);
    assert_eq!(
        (y.frame, y.param1, y.param3),
        (MavFrame::MAV_FRAME_GLOBAL, 90.0, 1.0)
    );
    let sp = download_int(&mut sim, 5);
    assert_eq!(
        [sp.param1, sp.param2, sp.param3, sp.param4],
        [1.0, 4.0, -1.0, 0.0]
    );
    let m = download_int(&mut sim, 7);
    assert_eq!(
        (m.param1, m.z),
        (-45.0, 2.0),
        "MAV_MOUNT_MODE_MAVLINK_TARGETING in z"
    );
    assert_eq!(download_int(&mut sim, 8).frame, MavFrame::MAV_FRAME_GLOBAL);
    let land = download_int(&mut sim, 9);
    assert_eq!(land.param4, 1.0, "NaN yaw direction → +1");
    // seq 0 is the vehicle's own home.
    let home = download_int(&mut sim, 0);
    assert_eq!(
        (home.x, home.y),
        (
            sim.config().home.lat_deg_e7(),
            sim.config().home.lon_deg_e7()
        )
    );
}

#[test]
fn ardupilot_arming_failures_are_failed_with_arm_text() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (r, out) = arm(&mut sim);
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert!(has_text(&out, "Arm: "), "{out:?}");
    run(&mut sim, 5.5);
    let m = straight_mission(&sim, 20.0, true);
    upload(&mut sim, &m);
    for mode in [3.0, 6.0, 9.0] {
        let (r, _) = cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, params(&[1.0, mode]));
        assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED, "mode {mode}");
        let (r, out) = arm(&mut sim);
        assert_eq!(r, MavResult::MAV_RESULT_FAILED, "mode {mode}");
        assert!(has_text(&out, "mode not armable"), "{out:?}");
        assert!(!sim.armed());
    }
}

#[test]
fn ardupilot_guided_on_the_ground_ignores_targets_and_a_target_cancels_the_takeoff() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    run(&mut sim, 5.5);
    let guided = [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    // GUIDED is accepted while disarmed.
    assert_eq!(
        cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, guided).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!(!sim.armed());
    let target = |sim: &mut Sim| {
        sim.handle(
            &MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                x: 5.0,
                y: 0.0,
                z: -10.0,
                type_mask: PositionTargetTypemask::from_bits_retain(0x0DF8),
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                target_system: 1,
                target_component: 1,
                ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
            }),
            &GCS,
        )
    };
    // Armed on the ground: a position target is ignored, the vehicle stays down and
    // disarms itself ~10 s after arming.
    assert_eq!(arm(&mut sim).0, MavResult::MAV_RESULT_ACCEPTED);
    target(&mut sim);
    run(&mut sim, 3.0);
    assert!(!sim.airborne() && sim.quad().state.pos_ned_m.z > -0.1);
    run_until(&mut sim, 9.0, |s| !s.armed());
    // Take-off, then a target right after it: the take-off is cancelled and, still on the
    // ground, the vehicle sits and auto-disarms.
    assert_eq!(arm(&mut sim).0, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(takeoff(&mut sim, 10.0).0, MavResult::MAV_RESULT_ACCEPTED);
    target(&mut sim);
    run_until(&mut sim, 12.0, |s| !s.armed());
    assert!(sim.quad().state.pos_ned_m.z > -0.5);
    // Airborne: NAV_TAKEOFF again FAILS; a target during the climb cancels it and is flown.
    assert_eq!(arm(&mut sim).0, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(takeoff(&mut sim, 20.0).0, MavResult::MAV_RESULT_ACCEPTED);
    run_until(&mut sim, 10.0, |s| s.quad().state.pos_ned_m.z < -3.0);
    assert_eq!(takeoff(&mut sim, 20.0).0, MavResult::MAV_RESULT_FAILED);
    target(&mut sim);
    run(&mut sim, 15.0);
    let p = sim.quad().state.pos_ned_m;
    assert!(
        (p - nalgebra::Vector3::new(5.0, 0.0, -10.0)).norm() < 0.5,
        "{p:?}"
    );
}

/// The start of an ArduPilot mission to A, `north_m` north of home: home, the take-off
/// to 6 m and the waypoint A at 6 m (seqs 0 to 2).
fn ardupilot_start_to(sim: &Sim, north_m: f64) -> Vec<MISSION_ITEM_INT_DATA> {
    let (lat, lon) = ll(sim, north_m, 0.0);
    vec![
        home_placeholder(),
        item(1, MavCmd::MAV_CMD_NAV_TAKEOFF, REL, [0.0; 4], 0, 0, 6.0),
        item(
            2,
            MavCmd::MAV_CMD_NAV_WAYPOINT,
            REL,
            [0.0; 4],
            lat,
            lon,
            6.0,
        ),
    ]
}

#[test]
fn ardupilot_condition_yaw_blocks_the_do_queue_and_the_rest_is_dropped_at_the_next_waypoint() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (b_lat, b_lon) = ll(&sim, 12.0, 0.0);
    let mut items = ardupilot_start_to(&sim, 8.0);
    items.extend([
        // Leg A → B (4 m): speed, a slow 180° turn, then a picture behind it.
        do_item(3, MAV_CMD_DO_CHANGE_SPEED, [1.0, 2.0, -1.0, 0.0]),
        do_item(4, MAV_CMD_CONDITION_YAW, [180.0, 10.0, 1.0, 0.0]),
        item(5, MAV_CMD_DO_DIGICAM_CONTROL, MIS, [0.0; 4], 1, 0, 0.0),
        item(
            6,
            MAV_CMD_NAV_WAYPOINT,
            REL,
            [3.0, 0.0, 0.0, 0.0],
            b_lat,
            b_lon,
            6.0,
        ),
        // Leg B → land: yaw to 90° (quick), then the picture.
        do_item(7, MAV_CMD_CONDITION_YAW, [90.0, 0.0, 1.0, 0.0]),
        item(8, MAV_CMD_DO_DIGICAM_CONTROL, MIS, [0.0; 4], 1, 0, 0.0),
        item(
            9,
            MAV_CMD_NAV_LOITER_TIME,
            REL,
            [20.0, 0.0, 0.0, 0.0],
            b_lat,
            b_lon,
            6.0,
        ),
        item(10, MAV_CMD_NAV_LAND, REL, [0.0; 4], 0, 0, 0.0),
    ]);
    upload(&mut sim, &items);
    arm_and_start(&mut sim);
    let out = run_until(&mut sim, 150.0, |s| !s.armed());
    let reached = reached_seqs(&out);
    // Copter reports DO items it verifies itself (speed, CONDITION_YAW), not camera items.
    assert!(reached.contains(&3), "{reached:?}");
    assert!(
        !reached.contains(&4),
        "the slow turn never finished: {reached:?}"
    );
    assert!(reached.contains(&7) && !reached.contains(&5) && !reached.contains(&8));
    let log = sim.drain_log();
    let dropped: Vec<String> = log
        .iter()
        .filter_map(|r| match r {
            LogRecord::Event(e) if e.kind == "do_dropped" => Some(e.detail.clone()),
            _ => None,
        })
        .collect();
    assert!(
        dropped.contains(&"4".to_string()) && dropped.contains(&"5".to_string()),
        "{dropped:?}"
    );
    // Only the second picture was taken, facing east once the heading was reached.
    assert_eq!(sim.captures().len(), 1);
    let c = &sim.captures()[0];
    assert!(wrap_pi(c.vehicle_yaw_rad - 90f64.to_radians()).abs() < 2.5f64.to_radians());
}

/// Two waypoints 1 m apart, well inside WPNAV_RADIUS (2 m): AC_WPNav still flies
/// its target along the short leg, so the second is not reached at the instant the
/// leg starts and the DO items between them run (the emulator used to drop them).
#[test]
fn ardupilot_waypoints_closer_than_the_radius_still_run_the_items_between() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (b_lat, b_lon) = ll(&sim, 9.0, 0.0);
    let mut items = ardupilot_start_to(&sim, 8.0);
    items.extend([
        item(3, MAV_CMD_DO_DIGICAM_CONTROL, MIS, [0.0; 4], 1, 0, 0.0),
        do_item(4, MAV_CMD_DO_CHANGE_SPEED, [1.0, 2.0, -1.0, 0.0]),
        do_item(5, MAV_CMD_CONDITION_YAW, [0.0, 0.0, 1.0, 0.0]),
        item(6, MAV_CMD_NAV_WAYPOINT, REL, [0.0; 4], b_lat, b_lon, 6.0),
        item(7, MAV_CMD_DO_DIGICAM_CONTROL, MIS, [0.0; 4], 1, 0, 0.0),
        item(8, MAV_CMD_NAV_LAND, REL, [0.0; 4], 0, 0, 0.0),
    ]);
    upload(&mut sim, &items);
    arm_and_start(&mut sim);
    run_until(&mut sim, 150.0, |s| !s.armed());
    assert_eq!(sim.captures().len(), 2, "both pictures taken");
    let dropped: Vec<String> = sim
        .drain_log()
        .iter()
        .filter_map(|r| match r {
            LogRecord::Event(e) if e.kind == "do_dropped" => Some(e.detail.clone()),
            _ => None,
        })
        .collect();
    assert!(!dropped.contains(&"3".to_string()), "{dropped:?}");
}

#[test]
fn ardupilot_camera_feedback_not_image_captured_and_cam_and_mount_types_gate_them() {
    let mut sim = Sim::new(SimConfig::new(Personality::ArduPilot));
    let (r, out) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_IMAGE_START_CAPTURE,
        params(&[0.0, 0.0, 1.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.captures().len(), 1);
    assert!(!out
        .iter()
        .any(|m| matches!(m, MavMessage::CAMERA_IMAGE_CAPTURED(_))));
    let fb = out
        .iter()
        .find_map(|m| match m {
            MavMessage::CAMERA_FEEDBACK(f) => Some(f.clone()),
            _ => None,
        })
        .expect("CAMERA_FEEDBACK");
    assert_eq!(fb.img_idx, 1);
    assert_eq!(fb.lat, sim.captures()[0].geo.lat_deg_e7());
    assert!(sim
        .drain_log()
        .iter()
        .any(|r| matches!(r, LogRecord::Event(e)
        if e.kind == "camera_feedback" && e.detail.starts_with("img_idx=1 "))));
    let gimbal = [-30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        cmd(&mut sim, MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, gimbal).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // CAM1_TYPE / MNT1_TYPE 0: no camera / mount backend.
    param_set(
        &mut sim,
        "CAM1_TYPE",
        0.0,
        MavParamType::MAV_PARAM_TYPE_INT8,
    );
    param_set(
        &mut sim,
        "MNT1_TYPE",
        0.0,
        MavParamType::MAV_PARAM_TYPE_INT8,
    );
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_IMAGE_START_CAPTURE,
        params(&[0.0, 0.0, 1.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert_eq!(sim.captures().len(), 1);
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        params(&[-60.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert!((sim.gimbal().pitch_rad + 30f64.to_radians()).abs() < 1e-9);
}

#[test]
fn px4_accepts_its_mission_commands_and_rejects_others() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let (lat, lon) = ll(&sim, 10.0, 0.0);
    let ok = vec![
        item(0, MAV_CMD_NAV_TAKEOFF, REL, NO_YAW, 0, 0, 5.0),
        do_item(
            0,
            MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
            [-2.0, -2.0, -1.0, -1.0],
        ),
        do_item(0, MAV_CMD_NAV_DELAY, [1.0, -1.0, -1.0, -1.0]),
        do_item(0, MAV_CMD_VIDEO_START_CAPTURE, [0.0; 4]),
        do_item(0, MAV_CMD_VIDEO_STOP_CAPTURE, [0.0; 4]),
        do_item(0, MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL, [0.0; 4]),
        do_item(0, MAV_CMD_CONDITION_DELAY, [0.0; 4]),
        item(
            0,
            MAV_CMD_NAV_LOITER_TIME,
            REL,
            [1.0, 0.0, 0.0, 0.0],
            lat,
            lon,
            5.0,
        ),
        do_item(0, MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 4]),
    ];
    assert_eq!(
        upload_typed(&mut sim, &ok, MavMissionType::MAV_MISSION_TYPE_MISSION),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    for (bad, want) in [
        (
            do_item(0, MAV_CMD_CONDITION_YAW, [0.0; 4]),
            MavMissionResult::MAV_MISSION_UNSUPPORTED,
        ),
        (
            item(0, MAV_CMD_NAV_RETURN_TO_LAUNCH, REL, [0.0; 4], 0, 0, 0.0),
            MavMissionResult::MAV_MISSION_UNSUPPORTED,
        ),
        (
            item(0, MAV_CMD_NAV_WAYPOINT, MIS, [0.0; 4], 0, 0, 5.0),
            MavMissionResult::MAV_MISSION_UNSUPPORTED,
        ),
        (
            item(
                0,
                MAV_CMD_NAV_WAYPOINT,
                MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
                [0.0; 4],
                lat,
                lon,
                5.0,
            ),
            MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
        ),
    ] {
        let items = vec![ok[0].clone(), bad];
        assert_eq!(
            upload_typed(&mut sim, &items, MavMissionType::MAV_MISSION_TYPE_MISSION),
            want
        );
        assert_eq!(sim.missions().mission().len(), ok.len(), "old mission kept");
    }
}

#[test]
fn px4_download_returns_relative_items_in_frame_6_and_the_rest_as_uploaded() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let (lat, lon) = ll(&sim, 10.0, 0.0);
    let rel = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT;
    let items = vec![
        item(0, MAV_CMD_NAV_TAKEOFF, rel, NO_YAW, 0, 0, 5.0),
        item(
            1,
            MAV_CMD_NAV_WAYPOINT,
            rel,
            [1.0, 2.0, 0.0, f32::NAN],
            lat,
            lon,
            5.25,
        ),
        item(
            2,
            MAV_CMD_NAV_WAYPOINT,
            MavFrame::MAV_FRAME_GLOBAL,
            [0.0; 4],
            lat,
            lon,
            40.0,
        ),
        item(
            3,
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            MIS,
            [-30.5, 0.0, f32::NAN, f32::NAN],
            12,
            0,
            0.0,
        ),
    ];
    upload(&mut sim, &items);
    let wp = download_int(&mut sim, 1);
    assert_eq!(wp.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
    assert_eq!(
        (wp.x, wp.y, wp.z, wp.param1, wp.param2),
        (lat, lon, 5.25, 1.0, 2.0)
    );
    assert!(wp.param4.is_nan());
    assert_eq!(
        download_int(&mut sim, 2).frame,
        MavFrame::MAV_FRAME_GLOBAL_INT
    );
    let g = download_int(&mut sim, 3);
    assert_eq!((g.frame, g.param1, g.x), (MIS, -30.5, 12));
    assert!(g.param3.is_nan() && g.param4.is_nan());
}

fn global_target(sim: &mut Sim, frame: MavFrame, n: f64, alt: f32) -> Vec<MavMessage> {
    let (lat, lon) = ll(sim, n, 0.0);
    sim.handle(
        &MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
            lat_int: lat,
            lon_int: lon,
            alt,
            type_mask: PositionTargetTypemask::from_bits_retain(0x0DF8),
            coordinate_frame: frame,
            target_system: 1,
            target_component: 1,
            ..SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
        }),
        &GCS,
    )
}

#[test]
fn px4_drops_global_targets_in_non_int_frames_with_a_statustext() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    run(&mut sim, 5.5);
    let out = global_target(&mut sim, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, 5.0, 8.0);
    assert!(
        has_text(&out, "SET_POSITION_TARGET_GLOBAL_INT invalid coordinate"),
        "{out:?}"
    );
    let out = global_target(&mut sim, MavFrame::MAV_FRAME_GLOBAL, 5.0, 38.0);
    assert!(has_text(&out, "invalid coordinate"), "{out:?}");
    // Dropped: no stream, OFFBOARD refused.
    let offboard = [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, offboard).0,
        MavResult::MAV_RESULT_DENIED
    );
    // The _INT frames stream fine.
    for _ in 0..5 {
        let out = global_target(
            &mut sim,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            5.0,
            8.0,
        );
        assert!(!has_text(&out, "invalid"));
        run(&mut sim, 0.1);
    }
    assert_eq!(
        cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, offboard).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
}

#[test]
fn px4_camera_goes_through_camera_trigger_and_trig_mode() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    assert_eq!(sim.params().get("TRIG_MODE"), Some(4.0));
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_IMAGE_START_CAPTURE,
        params(&[0.0, 0.0, 1.0]),
    );
    assert_eq!(
        r,
        MavResult::MAV_RESULT_UNSUPPORTED,
        "IMAGE_START_CAPTURE to the autopilot"
    );
    assert!(sim.captures().is_empty());
    let digicam = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    let (r, out) = cmd(&mut sim, MavCmd::MAV_CMD_DO_DIGICAM_CONTROL, digicam);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert!(out
        .iter()
        .any(|m| matches!(m, MavMessage::CAMERA_TRIGGER(_))));
    assert!(out
        .iter()
        .any(|m| matches!(m, MavMessage::CAMERA_IMAGE_CAPTURED(_))));
    // TRIG_MODE 0: camera_trigger is not running; nobody answers, nothing is taken.
    param_set(
        &mut sim,
        "TRIG_MODE",
        f32::from_bits(0),
        MavParamType::MAV_PARAM_TYPE_INT32,
    );
    let out = sim.handle(
        &command_long(MavCmd::MAV_CMD_DO_DIGICAM_CONTROL, digicam, 0),
        &MavHeader {
            sequence: 200,
            ..GCS
        },
    );
    assert_eq!(ack_of(&out, MavCmd::MAV_CMD_DO_DIGICAM_CONTROL), None);
    assert_eq!(sim.captures().len(), 1);
}

#[test]
fn px4_mission_captures_fire_only_with_trig_mode() {
    let fly = |trig: i32| {
        let mut sim = Sim::new(SimConfig::new(Personality::Px4));
        param_set(
            &mut sim,
            "TRIG_MODE",
            f32::from_bits(trig as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        );
        let m = scan_mission(&sim, false);
        upload(&mut sim, &m);
        arm_and_start(&mut sim);
        run_until(&mut sim, 120.0, |s| !s.armed());
        sim.captures().len()
    };
    assert_eq!(fly(4), 1);
    assert_eq!(fly(0), 0);
}

#[test]
fn px4_gimbal_is_denied_until_configure_takes_control() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let pitchyaw = [-45.0, 0.0, f32::NAN, f32::NAN, 0.0, 0.0, 0.0];
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        pitchyaw,
    );
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    let set = |sim: &mut Sim, pitch_deg: f32| {
        sim.handle(
            &MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(GIMBAL_MANAGER_SET_PITCHYAW_DATA {
                pitch: pitch_deg.to_radians(),
                yaw: 0.0,
                pitch_rate: f32::NAN,
                yaw_rate: f32::NAN,
                target_system: 1,
                target_component: 1,
                ..GIMBAL_MANAGER_SET_PITCHYAW_DATA::DEFAULT
            }),
            &GCS,
        )
    };
    set(&mut sim, -20.0);
    assert_eq!(sim.gimbal().pitch_rad, 0.0, "ignored without control");
    // −2 hands control to the autopilot itself: the GCS is still denied.
    let (r, _) = cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        params(&[-2.0, -2.0, -1.0, -1.0]),
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        cmd(
            &mut sim,
            MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            pitchyaw
        )
        .0,
        MavResult::MAV_RESULT_DENIED
    );
    // The sender's own ids: accepted, and the streamed message works too.
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        params(&[255.0, 190.0, -1.0, -1.0]),
    );
    assert_eq!(
        cmd(
            &mut sim,
            MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            pitchyaw
        )
        .0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!((sim.gimbal().pitch_rad + 45f64.to_radians()).abs() < 1e-9);
    set(&mut sim, -20.0);
    assert!((sim.gimbal().pitch_rad + 20f64.to_radians()).abs() < 1e-6);
    // MNT_MODE_IN −1: no gimbal module, nobody answers.
    param_set(
        &mut sim,
        "MNT_MODE_IN",
        f32::from_bits((-1i32) as u32),
        MavParamType::MAV_PARAM_TYPE_INT32,
    );
    let out = sim.handle(
        &command_long(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, pitchyaw, 0),
        &MavHeader {
            sequence: 201,
            ..GCS
        },
    );
    assert_eq!(
        ack_of(&out, MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW),
        None
    );
    // A mission without its own DO_GIMBAL_MANAGER_CONFIGURE cannot point the gimbal.
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let mut m = scan_mission(&sim, false);
    m.retain(|x| x.command != MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE);
    renumber(&mut m);
    upload(&mut sim, &m);
    arm_and_start(&mut sim);
    run_until(&mut sim, 120.0, |s| !s.armed());
    assert_eq!(sim.captures()[0].gimbal_pitch_rad, 0.0);
}

#[test]
fn px4_item_reached_repeats_for_nav_items_and_rtl_item_switches_to_auto_rtl() {
    use MavCmd::*;
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    let (lat, lon) = ll(&sim, 15.0, 0.0);
    let items = vec![
        item(0, MAV_CMD_NAV_TAKEOFF, REL, NO_YAW, 0, 0, 5.0),
        do_item(1, MAV_CMD_DO_CHANGE_SPEED, [1.0, 4.0, -1.0, 0.0]),
        item(2, MAV_CMD_NAV_WAYPOINT, REL, NO_YAW, lat, lon, 5.0),
        do_item(3, MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 4]),
    ];
    upload(&mut sim, &items);
    arm_and_start(&mut sim);
    let out = run_until(&mut sim, 60.0, |s| s.mode() == FlightMode::Rtl);
    let reached = reached_seqs(&out);
    assert!(
        !reached.contains(&1),
        "no MISSION_ITEM_REACHED for DO items: {reached:?}"
    );
    // Seq 0 is repeated about once a second until seq 2 is reached.
    assert!(
        reached.iter().filter(|&&s| s == 0).count() >= 3,
        "{reached:?}"
    );
    assert_eq!(reached.last(), Some(&3));
    assert_eq!(
        sim.config().personality.encode_mode(sim.mode()),
        (4 << 16) | (5 << 24)
    );
    // RTL climbs to RTL_RETURN_ALT (30 m) first, then lands at home and disarms.
    let mut top = 0.0f64;
    let mut repeats = 0;
    let t0 = sim.link_s();
    while sim.armed() && sim.time_s() < 200.0 {
        let out = sim.step(0.02);
        repeats += reached_seqs(&out).iter().filter(|&&s| s == 3).count();
        top = top.max(-sim.quad().state.pos_ned_m.z);
    }
    assert!(!sim.armed());
    assert!(top > 29.0, "climbed to {top}");
    assert!(sim.quad().state.pos_ned_m.norm() < 1.0);
    assert!(
        sim.link_s() - t0 > 10.0 && repeats == 10,
        "10 more repeats of seq 3: {repeats}"
    );
}

#[test]
fn px4_offboard_loss_holds_and_nothing_lands_it() {
    let mut sim = Sim::new(SimConfig::new(Personality::Px4));
    run(&mut sim, 5.5);
    let sp = |sim: &mut Sim| {
        sim.handle(
            &MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                z: -6.0,
                type_mask: PositionTargetTypemask::from_bits_retain(0x0DF8),
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                target_system: 1,
                target_component: 1,
                ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
            }),
            &GCS,
        );
        run(sim, 0.1);
    };
    for _ in 0..5 {
        sp(&mut sim);
    }
    cmd(&mut sim, MavCmd::MAV_CMD_DO_SET_MODE, params(&[1.0, 6.0]));
    arm(&mut sim);
    for _ in 0..100 {
        sp(&mut sim);
    }
    assert_eq!(sim.mode(), FlightMode::Guided);
    run(&mut sim, 2.0);
    assert_eq!(sim.mode(), FlightMode::Hold);
    run(&mut sim, 120.0);
    assert_eq!(sim.mode(), FlightMode::Hold);
    assert!(sim.armed() && sim.airborne());
    assert!((sim.quad().state.pos_ned_m.z + 6.0).abs() < 0.5);
}

/// The default auto speeds (ArduPilot's WPNAV_*, PX4's MPC_*) limit the climb and the
/// descent between two waypoints over the same point: (personality, the defaults, the
/// top waypoint's altitude, the climb's bounds).
#[test]
fn default_auto_speeds_limit_climb_and_descent() {
    use MavCmd::*;
    type Case = (Personality, &'static [(&'static str, f64)], f32, (f64, f64));
    let cases: [Case; 2] = [
        (
            Personality::ArduPilot,
            &[
                ("WPNAV_SPEED", 1000.0),
                ("WPNAV_SPEED_UP", 250.0),
                ("WPNAV_SPEED_DN", 150.0),
                ("WPNAV_ACCEL", 250.0),
                ("WPNAV_RADIUS", 200.0),
            ],
            30.0,
            (1.5, 2.5),
        ),
        (
            Personality::Px4,
            &[
                ("MPC_XY_CRUISE", 5.0),
                ("MPC_Z_V_AUTO_UP", 3.0),
                ("MPC_Z_V_AUTO_DN", 1.5),
                ("MPC_ACC_HOR", 3.0),
            ],
            35.0,
            (2.0, 3.0),
        ),
    ];
    for (p, defaults, top_m, (min_up, max_up)) in cases {
        let mut sim = Sim::new(SimConfig::new(p));
        for &(n, v) in defaults {
            assert_eq!(sim.params().get(n), Some(v), "{p:?} {n}");
        }
        let (lat, lon) = ll(&sim, 5.0, 0.0);
        // ArduPilot's mission starts with the home item, and its waypoints keep their yaw.
        let (mut items, yaw) = match p {
            Personality::ArduPilot => (vec![home_placeholder()], [0.0; 4]),
            Personality::Px4 => (Vec::new(), NO_YAW),
        };
        let first = items.len() as u16;
        items.extend([
            item(first, MAV_CMD_NAV_TAKEOFF, REL, yaw, 0, 0, 3.0),
            item(first + 1, MAV_CMD_NAV_WAYPOINT, REL, yaw, lat, lon, top_m),
            item(first + 2, MAV_CMD_NAV_WAYPOINT, REL, yaw, lat, lon, 5.0),
            item(first + 3, MAV_CMD_NAV_LAND, REL, [0.0; 4], 0, 0, 0.0),
        ]);
        let (up, down) = fly_max_climb_descent(&mut sim, &items, [first + 1, first + 2]);
        assert!(up > min_up && up < max_up * 1.1, "{p:?} climb {up}");
        assert!(down > 1.2 && down < 1.5 * 1.1, "{p:?} descent {down}");
    }
}

#[test]
fn sys_status_reports_the_geofence_once_uploaded() {
    let geofence = MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
    let status = |sim: &mut Sim| match sim.build_message(1) {
        Some(MavMessage::SYS_STATUS(s)) => s,
        other => panic!("{other:?}"),
    };
    for p in [Personality::Px4, Personality::ArduPilot] {
        let mut sim = Sim::new(SimConfig::new(p));
        let s = status(&mut sim);
        assert!(
            !s.onboard_control_sensors_present.contains(geofence),
            "{p:?}"
        );
        let fence = square_fence(&sim, 50.0, true);
        assert_eq!(
            upload_typed(&mut sim, &fence, MavMissionType::MAV_MISSION_TYPE_FENCE),
            MavMissionResult::MAV_MISSION_ACCEPTED
        );
        if p == Personality::ArduPilot {
            let s = status(&mut sim);
            assert!(s.onboard_control_sensors_present.contains(geofence));
            assert!(!s.onboard_control_sensors_enabled.contains(geofence));
            param_set(
                &mut sim,
                "FENCE_ENABLE",
                1.0,
                MavParamType::MAV_PARAM_TYPE_INT8,
            );
        }
        let s = status(&mut sim);
        assert!(
            s.onboard_control_sensors_present.contains(geofence),
            "{p:?}"
        );
        assert!(
            s.onboard_control_sensors_enabled.contains(geofence),
            "{p:?}"
        );
        assert!(s.onboard_control_sensors_health.contains(geofence), "{p:?}");
    }
}
