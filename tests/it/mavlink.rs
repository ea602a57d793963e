//! The MAVLink stage and the link: golden frames against pymavlink and a
//! hand-computed CRC, mission upload / download / verify against the sitl
//! emulator (PX4 and ArduPilot personalities) and against a pymavlink vehicle
//! that requests with legacy MISSION_REQUEST, refusals that must surface as
//! errors, and exports read back.
#![allow(deprecated)] // MISSION_REQUEST and friends: still on the wire.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavFrame, MavMessage, MavMissionResult, MavMissionType,
};
use mavlink::MavHeader;
use nalgebra::Point3;
use scanplan::frames::Geodetic;
use scanplan::link::command::FlightMode;
use scanplan::link::{Link, LinkConfig, LinkError};
use scanplan::mavlink_out::mission::MissionItem;
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{
    build_mission, export, resample, setpoints, Flavour, MissionConfig, SetpointConfig,
    SetpointFields,
};
use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

use crate::common::{
    airborne_orbit_stream, assert_success, frame, frame_bytes, py_script, pymavlink, raw_vehicle,
    scanplan, udpout, Emulator,
};

fn sitl(personality: Personality, tweak: impl FnOnce(&mut SimConfig)) -> Emulator {
    Emulator::new_with(personality, tweak, |_| {})
}

fn link_to(port: u16) -> Link {
    let mut link = Link::connect(&udpout(port)).expect("connect");
    link.discover(None, Duration::from_secs(5))
        .expect("discover");
    link
}

fn orbit_plan(flavour: Flavour) -> scanplan::mavlink_out::MissionPlan {
    build_mission(
        &orbit(20.0, 10.0, 60.0, 8),
        &frame(),
        &MissionConfig::new(flavour),
    )
    .unwrap()
}

// ----- golden frames -------------------------------------------------------------------

/// X.25 / CRC-16-MCRF4XX as MAVLink defines it.
fn crc_x25(bytes: &[u8], extra: u8) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes.iter().chain(std::iter::once(&extra)) {
        let mut tmp = b ^ (crc & 0xFF) as u8;
        tmp ^= tmp << 4;
        crc = (crc >> 8) ^ (u16::from(tmp) << 8) ^ (u16::from(tmp) << 3) ^ (u16::from(tmp) >> 4);
    }
    crc
}

fn golden_messages() -> Vec<(&'static str, MavMessage, u8)> {
    let sp = setpoints::Setpoint {
        t_s: 0.0,
        position_ned_m: nalgebra::Vector3::new(1.5, -2.25, -10.0),
        velocity_ned_m_s: nalgebra::Vector3::new(0.5, 0.25, -0.125),
        accel_ned_m_s2: nalgebra::Vector3::new(0.0625, -0.5, 1.0),
        yaw_ned_rad: 0.75,
        yaw_rate_ned_rad_s: -0.375,
        geo: frame().origin(),
        gimbal_pitch_rad: 0.0,
        gimbal_yaw_rad: 0.0,
    };
    let spm = setpoints::local_ned_message(&sp, SetpointFields::default(), 123_456, (1, 1));
    let item = MissionItem {
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        params: [0.0, 1.0, 0.0, 270.0],
        x: 476_573_000,
        y: -1_223_076_000,
        z: 10.5,
        autocontinue: true,
    };
    let mut body = item.to_mavlink(3, (1, 1), MavMissionType::MAV_MISSION_TYPE_MISSION);
    body.current = 0;
    let cmd = scanplan::link::command::command_long(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        (1, 1),
        0,
    );
    vec![
        ("set_position_target_local_ned", spm, 143),
        ("mission_item_int", MavMessage::MISSION_ITEM_INT(body), 38),
        ("command_long", cmd, 152),
    ]
}

#[test]
fn golden_frames_carry_a_hand_computed_crc() {
    for (name, msg, crc_extra) in golden_messages() {
        let b = frame_bytes(&msg);
        assert_eq!(b[0], 0xFD, "{name}: MAVLink 2 magic");
        let len = usize::from(b[1]);
        assert_eq!(b.len(), 10 + len + 2, "{name}: unsigned frame length");
        let crc = crc_x25(&b[1..10 + len], crc_extra);
        assert_eq!(
            u16::from_le_bytes([b[10 + len], b[11 + len]]),
            crc,
            "{name}: CRC"
        );
        // System / component / sequence in the header.
        assert_eq!((b[4], b[5], b[6]), (7, 255, 190), "{name}");
    }
}

#[test]
fn golden_frames_match_pymavlink_byte_for_byte() {
    if !pymavlink() {
        return;
    }
    let out = Command::new("python3")
        .arg(py_script("vehicle.py"))
        .arg("golden")
        .output()
        .expect("python3");
    assert_success(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap();
    let want: serde_json::Value = serde_json::from_str(line).unwrap();
    for (name, msg, _) in golden_messages() {
        let hex: String = frame_bytes(&msg)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(hex, want[name].as_str().unwrap(), "{name}");
    }
}

#[test]
fn setpoint_and_mission_frames_round_trip_through_the_parser() {
    let traj = orbit(20.0, 10.0, 20.0, 4);
    let stream = resample(&traj, &frame(), &SetpointConfig::default()).unwrap();
    let plan = orbit_plan(Flavour::Px4);
    let mut msgs: Vec<MavMessage> = stream
        .setpoints
        .iter()
        .step_by(97)
        .map(|sp| setpoints::local_ned_message(sp, stream.fields, 5, (1, 1)))
        .collect();
    msgs.extend(
        plan.to_mavlink((1, 1))
            .into_iter()
            .map(MavMessage::MISSION_ITEM_INT),
    );
    for m in msgs {
        let bytes = frame_bytes(&m);
        let mut r = mavlink::MavlinkReader::new(&bytes[..]);
        let (_, back) = r.read_any_message::<MavMessage>().expect("parse");
        // NaN params (gimbal rates) do not compare equal: compare the bytes again.
        assert_eq!(frame_bytes(&back), bytes);
    }
}

// ----- sitl -----------------------------------------------------------------------------

fn upload_download_verify(personality: Personality, flavour: Flavour) {
    let v = sitl(personality, |_| {});
    let mut link = link_to(v.port);
    assert_eq!(link.vehicle().unwrap().flavour, flavour);
    let plan = orbit_plan(flavour);
    let rep = link
        .upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("upload");
    assert_eq!(usize::from(rep.items), plan.items.len());
    // PX4 asks with MISSION_REQUEST_INT, ArduPilot with the legacy MISSION_REQUEST.
    match flavour {
        Flavour::Px4 => assert_eq!(rep.legacy_requests, 0),
        Flavour::ArduPilot => assert_eq!(rep.legacy_requests, u32::from(rep.items)),
    }
    let got = link
        .verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("verify");
    assert_eq!(got.len(), plan.items.len());

    // Fence (a square inclusion polygon) and rally (one point) lists.
    let fr = frame();
    let vertex = |e: f64, n: f64| {
        let g = fr.enu_to_geodetic(&Point3::new(e, n, 0.0));
        MissionItem {
            frame: MavFrame::MAV_FRAME_GLOBAL,
            command: MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            params: [4.0, 0.0, 0.0, 0.0],
            x: scanplan::frames::deg_to_e7(g.lat_deg),
            y: scanplan::frames::deg_to_e7(g.lon_deg),
            z: 0.0,
            autocontinue: true,
        }
    };
    let fence = vec![
        vertex(-50.0, -50.0),
        vertex(50.0, -50.0),
        vertex(50.0, 50.0),
        vertex(-50.0, 50.0),
    ];
    link.upload(&fence, MavMissionType::MAV_MISSION_TYPE_FENCE)
        .expect("fence upload");
    link.verify(&fence, MavMissionType::MAV_MISSION_TYPE_FENCE)
        .expect("fence verify");
    let mut rally = vertex(10.0, 10.0);
    rally.command = MavCmd::MAV_CMD_NAV_RALLY_POINT;
    rally.frame = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT;
    rally.params = [0.0; 4];
    rally.z = 15.0;
    link.upload(&[rally], MavMissionType::MAV_MISSION_TYPE_RALLY)
        .expect("rally upload");
    link.verify(&[rally], MavMissionType::MAV_MISSION_TYPE_RALLY)
        .expect("rally verify");

    link.set_current(3).expect("set current");
    link.clear(MavMissionType::MAV_MISSION_TYPE_FENCE)
        .expect("clear");
    assert!(link
        .download(MavMissionType::MAV_MISSION_TYPE_FENCE)
        .unwrap()
        .is_empty());
    // The mission is untouched by the fence clear.
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("mission still there");
}

#[test]
fn sitl_px4_upload_download_verify_mission_fence_rally() {
    upload_download_verify(Personality::Px4, Flavour::Px4);
}

#[test]
fn sitl_ardupilot_upload_download_verify_mission_fence_rally() {
    upload_download_verify(Personality::ArduPilot, Flavour::ArduPilot);
}

#[test]
fn sitl_refusals_are_errors_and_the_old_mission_stays() {
    let v = sitl(Personality::Px4, |c| c.mission_capacity = 50);
    let mut link = link_to(v.port);
    let good = orbit_plan(Flavour::Px4);
    let mut small = good.items.clone();
    small.truncate(20);
    link.upload(&small, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();

    // PX4 has no CONDITION_YAW: the ArduPilot flavour is refused (UNSUPPORTED) mid-upload.
    let mut ap = orbit_plan(Flavour::ArduPilot).items;
    ap.remove(0); // no home item for PX4
    ap.truncate(30);
    match link.upload(&ap, MavMissionType::MAV_MISSION_TYPE_MISSION) {
        Err(LinkError::MissionRejected {
            result: MavMissionResult::MAV_MISSION_UNSUPPORTED,
            ..
        }) => {}
        other => panic!("expected MISSION_ACK UNSUPPORTED, got {other:?}"),
    }
    // Over capacity: NO_SPACE right after MISSION_COUNT.
    let big = vec![good.items[3]; 51];
    let e = link
        .upload(&big, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap_err();
    assert!(
        matches!(
            e,
            LinkError::MissionRejected {
                result: MavMissionResult::MAV_MISSION_NO_SPACE,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("NO_SPACE"), "{e}");
    link.verify(&small, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("old mission kept");
}

#[test]
fn no_vehicle_and_wrong_system_id_are_clear_errors() {
    // Nothing listens on this port.
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = sock.local_addr().unwrap().port();
    drop(sock);
    let mut link = Link::connect(&udpout(port)).unwrap();
    let t0 = Instant::now();
    let e = link.discover(None, Duration::from_millis(400)).unwrap_err();
    assert!(matches!(e, LinkError::NoVehicle { .. }), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert!(matches!(
        link.upload(&[], MavMissionType::MAV_MISSION_TYPE_MISSION),
        Err(LinkError::NotDiscovered)
    ));

    let v = sitl(Personality::Px4, |_| {});
    let mut link = Link::connect(&udpout(v.port)).unwrap();
    let e = link
        .discover(Some(42), Duration::from_millis(1500))
        .unwrap_err();
    assert!(e.to_string().contains("from system 42"), "{e}");
}

fn arm_takeoff_and_stream(personality: Personality, global: bool) {
    let v = sitl(personality, |c| {
        c.speedup = 1.0;
        c.prearm_settle_s = 0.5;
    });
    let mut link = link_to(v.port);
    // Up first, watched to the height: real ArduPilot drops a NAV_TAKEOFF the
    // moment a position target arrives, and ignores targets on the ground.
    link.take_off_to(10.0, 30.0, Duration::from_secs(10), Duration::from_secs(30))
        .expect("take-off");
    assert!(link.state.relative_alt_m.unwrap() > 8.0, "{:?}", link.state);
    // A short orbit streamed at 50 Hz.
    let traj = orbit(5.0, 10.0, 3.0, 2);
    let stream = resample(&traj, &frame(), &SetpointConfig::default()).unwrap();
    let stop = AtomicBool::new(false);
    let rep = link
        .stream_offboard(
            &stream,
            &frame(),
            &scanplan::link::offboard::StreamConfig {
                pre_stream_s: 0.5,
                global: global.then_some(scanplan::frames::AltitudeFrame::Relative),
                ..Default::default()
            },
            &stop,
        )
        .expect("stream");
    assert_eq!(rep.trajectory_setpoints_sent, stream.setpoints.len());
    assert_eq!(rep.captures_sent, 2);
    assert_eq!(rep.captures_accepted, 2, "{rep:?}");
    assert_eq!(rep.gimbal_accepted, rep.gimbal_sent, "{rep:?}");
    assert!((rep.period_mean_ms - 20.0).abs() < 1.0, "{rep:?}");
    assert!(link
        .wait_mode(FlightMode::Hold, Duration::from_secs(3))
        .unwrap());
}

/// `flight::stream_gated` as the CLI runs it: from the ground (take-off
/// first, stream at the height), again from the air, and after a landing
/// (ArduPilot refuses to arm in LAND: GUIDED first).
fn stream_from_ground_air_and_after_landing(personality: Personality) {
    use scanplan::link::offboard::{StreamConfig, StreamEnd};
    let v = sitl(personality, |c| {
        c.speedup = 4.0;
        c.prearm_settle_s = 0.5;
    });
    let mut link = link_to(v.port);
    let traj = orbit(5.0, 8.0, 3.0, 1);
    let sc = SetpointConfig {
        rate_hz: 50.0,
        ..SetpointConfig::default()
    };
    let mut out =
        scanplan::flight::build(&traj, frame(), &MissionConfig::new(Flavour::Px4), &sc).unwrap();
    out.stream.rate_hz *= 4.0; // trajectory time at the emulator's speed-up
    let stop = AtomicBool::new(false);
    let cfg = |end| StreamConfig {
        pre_stream_s: 0.5,
        end,
        ..StreamConfig::default()
    };
    let arm = Duration::from_secs(10);
    for (what, end) in [("ground", StreamEnd::Hold), ("air", StreamEnd::Land)] {
        let r = scanplan::flight::stream_gated(&mut link, &out, arm, &cfg(end), &stop)
            .unwrap_or_else(|e| panic!("{personality:?} from the {what}: {e}"));
        assert_eq!(r.captures_accepted, 1, "{personality:?} {what}: {r:?}");
    }
    // Landed by the second stream's end: wait for the disarm, then once more.
    let t0 = Instant::now();
    while link.state.armed && t0.elapsed() < Duration::from_secs(20) {
        link.idle(Duration::from_millis(100)).unwrap();
    }
    assert!(
        !link.state.armed,
        "{personality:?}: not disarmed after LAND"
    );
    scanplan::flight::stream_gated(&mut link, &out, arm, &cfg(StreamEnd::Hold), &stop)
        .unwrap_or_else(|e| panic!("{personality:?} after a landing: {e}"));
}

#[test]
fn sitl_px4_stream_takes_off_first_from_ground_air_and_after_landing() {
    stream_from_ground_air_and_after_landing(Personality::Px4);
}

#[test]
fn sitl_ardupilot_stream_takes_off_first_from_ground_air_and_after_landing() {
    stream_from_ground_air_and_after_landing(Personality::ArduPilot);
}

/// A vehicle that disarms mid-stream ends the stream at once with an error
/// that says so (the old streamer went on sending to a disarmed vehicle and
/// exited 0): the setpoints here lead it down to the ground, where it lands
/// and auto-disarms.
#[test]
fn sitl_a_disarm_during_the_stream_is_an_error_at_once() {
    let v = sitl(Personality::ArduPilot, |c| {
        c.speedup = 2.0;
        c.prearm_settle_s = 0.5;
    });
    let mut link = link_to(v.port);
    link.take_off_to(5.0, 30.0, Duration::from_secs(10), Duration::from_secs(30))
        .expect("take-off");
    let mut traj = orbit(3.0, 5.0, 40.0, 0);
    for s in &mut traj.samples {
        s.position_enu_m.z = (5.0 - s.t_s).max(0.0);
        s.velocity_enu_m_s = nalgebra::Vector3::zeros();
        s.accel_enu_m_s2 = nalgebra::Vector3::zeros();
    }
    let mut stream = resample(&traj, &frame(), &SetpointConfig::default()).unwrap();
    stream.rate_hz *= 2.0;
    let stop = AtomicBool::new(false);
    let t0 = Instant::now();
    let e = link
        .stream_offboard(&stream, &frame(), &Default::default(), &stop)
        .unwrap_err();
    assert!(matches!(e, LinkError::Disarmed { .. }), "{e}");
    assert!(
        e.to_string().contains("disarmed during offboard stream"),
        "{e}"
    );
    // Well before the 20 s (wall) the stream would have taken.
    assert!(t0.elapsed() < Duration::from_secs(12), "{:?}", t0.elapsed());
}

#[test]
fn sitl_px4_arm_takeoff_and_offboard_stream() {
    arm_takeoff_and_stream(Personality::Px4, false);
}

#[test]
fn sitl_ardupilot_arm_takeoff_and_guided_global_int_stream() {
    arm_takeoff_and_stream(Personality::ArduPilot, true);
}

#[test]
fn upload_over_tcp() {
    let mut cfg = SimConfig::new(Personality::Px4);
    cfg.seed = 1;
    let listen = ListenAddr::TcpIn("127.0.0.1:0".parse().unwrap());
    let mut server = Server::bind(ServerConfig::new(listen), Sim::new(cfg)).unwrap();
    let port = server.local_addr().port();
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let th = std::thread::spawn(move || server.run(s));
    let mut link = Link::connect(&format!("tcpout:127.0.0.1:{port}")).unwrap();
    link.discover(None, Duration::from_secs(5)).unwrap();
    let plan = orbit_plan(Flavour::Px4);
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    drop(link);
    stop.store(true, Ordering::Relaxed);
    let _ = th.join();
}

// ----- pymavlink as the vehicle --------------------------------------------------------

struct PyVehicle {
    child: Child,
    out: BufReader<std::process::ChildStdout>,
    port: u16,
}

impl PyVehicle {
    fn spawn(scenario: &str) -> Self {
        let mut child = Command::new("python3")
            .arg(py_script("vehicle.py"))
            .arg(scenario)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("python3");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let port = line
            .trim()
            .strip_prefix("PORT ")
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("vehicle.py said {line:?}"));
        Self { child, out, port }
    }

    fn result(mut self) -> serde_json::Value {
        let mut s = String::new();
        let end = Instant::now() + Duration::from_secs(25);
        while Instant::now() < end {
            s.clear();
            if self.out.read_line(&mut s).unwrap() == 0 {
                break;
            }
            if let Some(j) = s.trim().strip_prefix("RESULT ") {
                let _ = self.child.wait();
                return serde_json::from_str(j).unwrap();
            }
        }
        let _ = self.child.kill();
        panic!("vehicle.py gave no RESULT");
    }
}

#[test]
fn pymavlink_vehicle_with_legacy_requests_gets_the_whole_mission() {
    if !pymavlink() {
        return;
    }
    let py = PyVehicle::spawn("ok");
    let mut link = link_to(py.port);
    assert_eq!(link.vehicle().unwrap().flavour, Flavour::ArduPilot);
    let plan = orbit_plan(Flavour::ArduPilot);
    let rep = link
        .upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("upload");
    assert_eq!(rep.legacy_requests, u32::from(rep.items));
    // This vehicle keeps seq 0 as uploaded; verify compares everything after it.
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("verify");
    let r = py.result();
    assert_eq!(r["uploaded"].as_u64().unwrap() as usize, plan.items.len());
    let items = r["items"].as_array().unwrap();
    for (i, (it, want)) in items.iter().zip(&plan.items).enumerate() {
        assert_eq!(it["seq"].as_u64().unwrap() as usize, i);
        assert_eq!(it["x"].as_i64().unwrap(), i64::from(want.x), "item {i}");
        assert_eq!(it["y"].as_i64().unwrap(), i64::from(want.y), "item {i}");
        assert_eq!(
            it["command"].as_u64().unwrap(),
            num_traits::ToPrimitive::to_u64(&want.command).unwrap()
        );
    }
}

#[test]
fn pymavlink_vehicle_that_denies_is_an_error_not_a_success() {
    if !pymavlink() {
        return;
    }
    let py = PyVehicle::spawn("deny");
    let mut link = link_to(py.port);
    let plan = orbit_plan(Flavour::ArduPilot);
    let e = link
        .upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap_err();
    assert!(
        matches!(
            e,
            LinkError::MissionRejected {
                result: MavMissionResult::MAV_MISSION_DENIED,
                at: Some(2),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("DENIED"), "{e}");
    let r = py.result();
    assert_eq!(r["denied_after"], 3);
    assert!(r["uploaded"].is_null());
}

#[test]
fn a_vehicle_that_never_requests_times_out_after_bounded_retries() {
    // A silent UDP "vehicle": answers discovery by hand, then ignores MISSION_COUNT.
    let (port, stop, th) = raw_vehicle(0u32, |counts, m, _| {
        if matches!(m, MavMessage::MISSION_COUNT(_)) {
            *counts += 1;
        }
    });
    let mut link = Link::connect_with(
        &udpout(port),
        LinkConfig {
            timeout: Duration::from_millis(200),
            ..LinkConfig::default()
        },
    )
    .unwrap();
    link.discover(None, Duration::from_secs(5)).unwrap();
    let plan = orbit_plan(Flavour::Px4);
    let e = link
        .upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap_err();
    assert!(matches!(e, LinkError::Timeout { attempts: 6, .. }), "{e}");
    assert!(e.to_string().contains("MISSION_REQUEST"), "{e}");
    stop.store(true, Ordering::Relaxed);
    // The first COUNT plus 5 resends.
    assert_eq!(th.join().unwrap(), 6);
}

// ----- exports --------------------------------------------------------------------------

#[test]
fn exports_parse_back() {
    let dir = tempfile::tempdir().unwrap();
    let traj = orbit(20.0, 10.0, 60.0, 8);
    let fr = frame();
    for flavour in [Flavour::Px4, Flavour::ArduPilot] {
        let plan = build_mission(&traj, &fr, &MissionConfig::new(flavour)).unwrap();
        let stream = resample(&traj, &fr, &SetpointConfig::default()).unwrap();
        let sub = dir.path().join(format!("{flavour:?}"));
        let files = export::write_all(&sub, &traj, &plan, None, &stream, &fr).unwrap();

        // .plan: the fields QGroundControl writes, and our reader gives the items back.
        let text = std::fs::read_to_string(&files.plan).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["fileType"], "Plan");
        assert_eq!(v["version"], 1);
        assert_eq!(v["mission"]["version"], 2);
        assert_eq!(v["geoFence"]["version"], 2);
        assert_eq!(v["rallyPoints"]["version"], 2);
        assert_eq!(
            v["mission"]["firmwareType"],
            match flavour {
                Flavour::Px4 => 12,
                Flavour::ArduPilot => 3,
            }
        );
        assert_eq!(v["mission"]["plannedHomePosition"][0], 47.655);
        let first = &v["mission"]["items"][0];
        assert_eq!(first["type"], "SimpleItem");
        assert_eq!(first["command"], 22); // NAV_TAKEOFF (ArduPilot home is not an item)
        assert_eq!(first["params"].as_array().unwrap().len(), 7);
        let back = export::read_plan(&text, &files.plan).unwrap();
        assert_eq!(back.flavour, flavour);
        assert_eq!(back.items.len(), plan.items.len());
        for (i, (a, b)) in plan.items.iter().zip(&back.items).enumerate() {
            a.same_as(b)
                .unwrap_or_else(|e| panic!(".plan item {i}: {e}"));
        }

        // WPL: header, 12 tab-separated fields, 8 decimals; read back.
        let wpl = std::fs::read_to_string(&files.waypoints).unwrap();
        let mut lines = wpl.lines();
        assert_eq!(lines.next(), Some("QGC WPL 110"));
        for l in lines {
            let f: Vec<&str> = l.split('\t').collect();
            assert_eq!(f.len(), 12, "{l}");
            assert!(f[8].split('.').nth(1).unwrap().len() >= 7, "{l}");
        }
        let back = export::read_wpl(&wpl, &files.waypoints).unwrap();
        let skip = usize::from(flavour == Flavour::Px4); // PX4 gets a home line 0
        assert_eq!(back.items.len(), plan.items.len() + skip);
        for (i, (a, b)) in plan.items.iter().zip(&back.items[skip..]).enumerate() {
            a.same_as(b).unwrap_or_else(|e| panic!("WPL item {i}: {e}"));
        }
        if pymavlink() {
            let out = Command::new("python3")
                .args([
                    "-c",
                    "import sys; from pymavlink import mavwp; w = mavwp.MAVWPLoader(); \
                     n = w.load(sys.argv[1]); print(n, w.wp(1).command, round(w.wp(2).x, 7))",
                ])
                .arg(&files.waypoints)
                .output()
                .unwrap();
            let s = String::from_utf8_lossy(&out.stdout);
            let f: Vec<&str> = s.split_whitespace().collect();
            assert_eq!(f.len(), 3, "{s} {}", String::from_utf8_lossy(&out.stderr));
            assert_eq!(f[0].parse::<usize>().unwrap(), back.items.len());
            assert_eq!(f[1], "22");
            let lat: f64 = f[2].parse().unwrap();
            let want = scanplan::frames::e7_to_deg(back.items[2].x);
            assert!((lat - want).abs() < 1e-7, "{lat} vs {want}");
        }

        // CSV: one row per setpoint plus the header; the capture column names the views.
        let csv = std::fs::read_to_string(&files.setpoints_csv).unwrap();
        assert_eq!(csv.lines().count(), stream.setpoints.len() + 1);
        let captures = csv.lines().skip(1).filter(|l| !l.ends_with(',')).count();
        assert_eq!(captures, 8);

        // GeoJSON and KML.
        let g: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&files.geojson).unwrap()).unwrap();
        assert_eq!(g["type"], "FeatureCollection");
        assert_eq!(g["features"].as_array().unwrap().len(), 2 + 8);
        let kml = std::fs::read_to_string(&files.kml).unwrap();
        assert!(
            kml.starts_with("<?xml") && kml.contains("<LineString>") && kml.ends_with("</kml>\n")
        );
        assert_eq!(kml.matches("<Point>").count(), 8);
    }
}

#[test]
fn malformed_wpl_names_the_line() {
    let e = export::read_wpl(
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.6\t-122.3\t30\n",
        Path::new("m.waypoints"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("m.waypoints:2") && e.contains("11 tab-separated fields"),
        "{e}"
    );
    let e = export::read_plan("{\"fileType\": \"Mission\"}", Path::new("x.plan"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fileType"), "{e}");
}

// ----- CLI ------------------------------------------------------------------------------

/// `scanplan COMMAND --orbit ORBIT --wait-s WAIT_S --connect URL`.
fn orbit_command(command: &str, orbit: &str, wait_s: &str, url: &str) -> Command {
    let mut c = scanplan();
    c.args([
        command,
        "--orbit",
        orbit,
        "--wait-s",
        wait_s,
        "--connect",
        url,
    ]);
    c
}

#[test]
fn cli_export_upload_and_bad_input() {
    let bin = env!("CARGO_BIN_EXE_scanplan");
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin)
        .args([
            "export",
            "--flavour",
            "ardupilot",
            "--orbit",
            "15,8,30,4",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_success(&out);
    for f in [
        "mission.plan",
        "mission.waypoints",
        "setpoints.csv",
        "flight.geojson",
        "flight.kml",
    ] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let out = Command::new(bin)
        .args(["export", "--orbit", "15,8", "--out"])
        .arg(dir.path().join("bad"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--orbit"));
    assert!(!dir.path().join("bad").exists(), "no partial output");

    // A vehicle whose home is not the plan's take-off point (the built-in
    // mission's origin, ~270 m away) is refused before anything is uploaded.
    let v = sitl(Personality::ArduPilot, |c| c.prearm_settle_s = 0.2);
    let out = orbit_command("upload", "15,8,30,4", "5", &udpout(v.port))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("m from the plan's take-off point") && stderr.contains("more than 3 m"),
        "{stderr}"
    );
    drop(v);
    let origin = scanplan::mission::Mission::builtin().origin;
    let v = sitl(Personality::ArduPilot, |c| {
        c.prearm_settle_s = 0.2;
        c.home = scanplan_sitl::geo::GeoPoint {
            lat_deg: origin.lat_deg,
            lon_deg: origin.lon_deg,
            alt_m: origin.alt_m,
        };
    });
    let out = orbit_command("upload", "15,8,30,4", "5", &udpout(v.port))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_success(&out);
    assert!(
        stdout.contains("verified") && stdout.contains("ArduPilot"),
        "{stdout}"
    );

    let out = orbit_command("upload", "15,8,30,4", "0.3", "udpout:127.0.0.1:9")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no vehicle HEARTBEAT"));
}

/// The built mission is flyable: the emulator takes off, passes every view
/// waypoint, captures one image per view and comes back (RTL).
fn fly_orbit_mission(personality: Personality) {
    let v = sitl(personality, |c| {
        c.speedup = 20.0;
        c.prearm_settle_s = 0.5;
    });
    let mut link = link_to(v.port);
    let flavour = link.vehicle().unwrap().flavour;
    let plan = orbit_plan(flavour);
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    link.fly_mission(Duration::from_secs(10))
        .expect("arm + start");
    let views = orbit(20.0, 10.0, 60.0, 8).views;
    let mut worst = 0.0f64;
    let mut captures = 0;
    let end = Instant::now() + Duration::from_secs(30);
    let last_capture_seq = plan
        .items
        .iter()
        .rposition(|i| i.command == MavCmd::MAV_CMD_IMAGE_START_CAPTURE)
        .unwrap() as u16;
    while Instant::now() < end && captures < 8 {
        // PX4 reports CAMERA_IMAGE_CAPTURED, ArduPilot CAMERA_FEEDBACK.
        if let Some((lat, lon, alt_amsl_m)) = link
            .recv_until(Duration::from_millis(200), |_, m| match m {
                MavMessage::CAMERA_IMAGE_CAPTURED(c) => {
                    assert_eq!(
                        c.capture_result,
                        mavlink::dialects::ardupilotmega::MavBool::MAV_BOOL_TRUE
                    );
                    Some((c.lat, c.lon, f64::from(c.alt) / 1000.0))
                }
                MavMessage::CAMERA_FEEDBACK(f) => Some((f.lat, f.lng, f64::from(f.alt_msl))),
                _ => None,
            })
            .unwrap()
        {
            captures += 1;
            // Our geodesy against the emulator's: the capture happens where the view is
            // (within the 1 m acceptance radius plus the vehicle's tracking error).
            let p = frame().geodetic_to_enu(&Geodetic {
                lat_deg: scanplan::frames::e7_to_deg(lat),
                lon_deg: scanplan::frames::e7_to_deg(lon),
                alt_amsl_m,
            });
            let nearest = views
                .iter()
                .map(|v| (v.position_enu_m - p).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(nearest);
        }
    }
    assert_eq!(
        captures, 8,
        "{personality:?}: captures; reached {:?}",
        link.state.reached
    );
    assert!(
        worst < 2.0,
        "{personality:?}: a capture {worst:.2} m from its view"
    );
    eprintln!("{personality:?}: captures within {worst:.2} m of the planned views");
    // The mission went past the last capture item.
    assert!(link.state.mission_current.unwrap_or(0) >= last_capture_seq);
}

#[test]
fn sitl_px4_flies_the_orbit_mission_and_captures_every_view() {
    fly_orbit_mission(Personality::Px4);
}

#[test]
fn sitl_ardupilot_flies_the_orbit_mission_and_captures_every_view() {
    fly_orbit_mission(Personality::ArduPilot);
}

/// A vehicle still waiting for its position estimate refuses GUIDED (the
/// ArduPilot pre-arm mode) with DENIED; `fly_mission` asks again until it is
/// ready instead of failing the flight (the CI race of session 3: upload
/// finished before the emulator's EKF settled).
#[test]
fn sitl_ardupilot_fly_mission_waits_for_the_position_estimate() {
    let v = sitl(Personality::ArduPilot, |c| {
        c.speedup = 1.0;
        c.prearm_settle_s = 2.0;
    });
    let mut link = link_to(v.port);
    let plan = orbit_plan(Flavour::ArduPilot);
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    // Asked once, now: refused, and the error names why.
    let e = link.set_mode(FlightMode::Offboard).unwrap_err();
    assert!(
        e.to_string().contains("no position estimate"),
        "expected a position-estimate refusal, got {e}"
    );
    let t0 = Instant::now();
    link.fly_mission(Duration::from_secs(10))
        .expect("fly_mission waits for the vehicle to become ready");
    assert!(
        t0.elapsed() >= Duration::from_millis(500),
        "{:?}",
        t0.elapsed()
    );
    assert!(link
        .wait_mode(FlightMode::Mission, Duration::from_secs(3))
        .unwrap());
    // A vehicle that never becomes ready within the time given is still a refusal.
    let v = sitl(Personality::ArduPilot, |c| {
        c.speedup = 1.0;
        c.prearm_settle_s = 60.0;
    });
    let mut link = link_to(v.port);
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    let e = link.fly_mission(Duration::from_millis(1500)).unwrap_err();
    assert!(e.to_string().contains("no position estimate"), "{e}");
}

#[test]
fn upload_and_verify_survive_a_lossy_duplicating_link() {
    let v = Emulator::new_with(
        Personality::ArduPilot,
        |c| c.seed = 11,
        |s| {
            s.fault_in.loss_pct = 8.0;
            s.fault_in.dup_pct = 10.0;
            s.fault_out.loss_pct = 8.0;
            s.fault_out.dup_pct = 10.0;
        },
    );
    let mut link = link_to(v.port);
    let mut cfg = MissionConfig::new(Flavour::ArduPilot);
    cfg.max_deviation_m = 3.0;
    let plan = build_mission(&orbit(20.0, 10.0, 60.0, 2), &frame(), &cfg).unwrap();
    assert!(plan.items.len() >= 10, "{}", plan.items.len());
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("upload over a lossy link");
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("verify over a lossy link");
}

#[test]
fn offboard_stream_stops_when_telemetry_stops() {
    let mut v = sitl(Personality::Px4, |c| c.prearm_settle_s = 0.5);
    let mut link = link_to(v.port);
    let stream = airborne_orbit_stream(&mut link);
    // Kill the vehicle 1 s into the stream.
    let vstop = v.stop.clone();
    let th = v.thread.take();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(1));
        vstop.store(true, Ordering::Relaxed);
        if let Some(t) = th {
            let _ = t.join();
        }
    });
    let t0 = Instant::now();
    let cfg = scanplan::link::offboard::StreamConfig {
        pre_stream_s: 0.2,
        telemetry_timeout: Duration::from_millis(1500),
        ..Default::default()
    };
    let e = link
        .stream_offboard(&stream, &frame(), &cfg, &AtomicBool::new(false))
        .unwrap_err();
    assert!(matches!(e, LinkError::TelemetryLost { .. }), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    killer.join().unwrap();
}

#[test]
fn cli_stream_stops_cleanly_on_ctrl_c() {
    let v = sitl(Personality::Px4, |c| c.prearm_settle_s = 0.5);
    let mut child = orbit_command("stream", "10,10,60,0", "5", &udpout(v.port))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    // SAFETY: plain kill(2) on our own child.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let end = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(50));
    }
    if child.try_wait().unwrap().is_none() {
        let _ = child.kill();
        panic!("scanplan stream did not stop on SIGINT");
    }
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_success(&out);
    assert!(stdout.contains("interrupted"), "{stdout}");
    assert!(stdout.contains("\"interrupted\": true"), "{stdout}");
}

/// The emulator's pure `Sim` behind the master end of a pty pair; the link
/// opens the slave end as `serial:/dev/pts/N:57600`.
#[test]
fn upload_and_verify_over_a_serial_pty() {
    use mavlink::MavlinkVersion;
    use serialport::SerialPort;
    use std::io::Write;
    let (mut master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let name = slave.name().expect("slave name");
    master.set_timeout(Duration::from_millis(20)).unwrap();
    let mut reader_port = master.try_clone_native().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let s1 = stop.clone();
    let reader = std::thread::spawn(move || {
        let mut r = mavlink::MavlinkReader::new(&mut reader_port);
        while !s1.load(Ordering::Relaxed) {
            if let Ok(m) = r.read_any_message::<MavMessage>() {
                let _ = tx.send(m);
            }
        }
    });
    let s2 = stop.clone();
    let vehicle = std::thread::spawn(move || {
        let cfg = SimConfig::new(Personality::Px4);
        let header = scanplan_sitl::sim::vehicle_header(&cfg);
        let mut sim = Sim::new(cfg);
        let mut seq = 0u8;
        let mut send = |m: &MavMessage, master: &mut serialport::TTYPort| {
            let h = MavHeader {
                sequence: seq,
                ..header
            };
            seq = seq.wrapping_add(1);
            let mut buf = Vec::new();
            mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, h, m).unwrap();
            let _ = master.write_all(&buf);
        };
        while !s2.load(Ordering::Relaxed) {
            while let Ok((h, m)) = rx.try_recv() {
                for out in sim.handle(&m, &h) {
                    send(&out, &mut master);
                }
            }
            for out in sim.step(0.005) {
                send(&out, &mut master);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    let mut link = Link::connect(&format!("serial:{name}:57600")).expect("open pty");
    link.discover(None, Duration::from_secs(5))
        .expect("discover over serial");
    let plan = orbit_plan(Flavour::Px4);
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("upload over serial");
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("verify over serial");
    drop(link);
    stop.store(true, Ordering::Relaxed);
    vehicle.join().unwrap();
    reader.join().unwrap();
    drop(slave);
}

/// `scanplan mission clear` and `mission set-current` on both personalities:
/// the vehicle's list is what the command says afterwards.
#[test]
fn cli_mission_clear_and_set_current() {
    let bin = env!("CARGO_BIN_EXE_scanplan");
    for p in [Personality::Px4, Personality::ArduPilot] {
        let v = sitl(p, |c| c.prearm_settle_s = 0.2);
        let mut link = link_to(v.port);
        let plan = orbit_plan(link.vehicle().unwrap().flavour);
        link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)
            .unwrap();
        drop(link);
        let addr = udpout(v.port);
        let run = |args: &[&str]| {
            let out = Command::new(bin)
                .args(args)
                .args(["--wait-s", "5", "--connect", &addr])
                .output()
                .unwrap();
            (
                out.status.code(),
                String::from_utf8_lossy(&out.stdout).to_string()
                    + &String::from_utf8_lossy(&out.stderr),
            )
        };
        let (code, text) = run(&["mission", "set-current", "3"]);
        assert_eq!(code, Some(0), "{p:?}: {text}");
        assert!(text.contains("item 3 of"), "{text}");
        let (code, text) = run(&["mission", "set-current", "9999"]);
        assert_eq!(code, Some(2), "{p:?}: {text}");
        assert!(text.contains("holds") && text.contains("items"), "{text}");
        let (code, text) = run(&["mission", "clear"]);
        assert_eq!(code, Some(0), "{p:?}: {text}");
        let left = usize::from(p == Personality::ArduPilot);
        assert!(
            text.contains(&format!("now holds {left} mission items")),
            "{p:?}: {text}"
        );
    }
}
