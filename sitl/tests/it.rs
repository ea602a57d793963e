//! Integration tests of the `scanplan-sitl` binary over real sockets on 127.0.0.1 (port 0):
//! golden-frame checks with the Rust mavlink crate as client, TCP transport, fault injection,
//! the flight log, and an independent MAVLink implementation (pymavlink, `tests/py/gcs.py`)
//! that uploads, downloads, arms and flies missions.
// MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES is deprecated but still sent by GCSs.
#![allow(deprecated)]
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavConnection, MavHeader};

#[path = "it/pymavlink.rs"]
mod pymavlink;
#[path = "it/soak.rs"]
mod soak;
#[path = "it/support.rs"]
mod support;

use pymavlink::pymavlink_available;
use support::{command, gcs_heartbeat, port_of, udp_client, Conn, GCS};

/// A running emulator, killed on drop.
struct Emulator {
    child: Child,
    url: String,
    port: u16,
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn(args: &[&str]) -> Emulator {
    let mut child = Command::new(env!("CARGO_BIN_EXE_scanplan-sitl"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start scanplan-sitl");
    let stdout = child.stdout.take().expect("piped stdout");
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("read the bound address");
    let url = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    let port = port_of(&url);
    assert_ne!(port, 0, "the real port is printed, not 0");
    Emulator { child, url, port }
}

/// [`spawn`] with `--personality personality --listen udpin:127.0.0.1:0` and `extra`.
fn spawn_udp(personality: &str, extra: &[&str]) -> Emulator {
    let mut args = vec![
        "--personality",
        personality,
        "--listen",
        "udpin:127.0.0.1:0",
    ];
    args.extend_from_slice(extra);
    spawn(&args)
}

/// Receives until `pred` matches (skipping frames that fail to parse), within `timeout`.
fn recv_until<T>(
    c: &(dyn MavConnection<MavMessage> + Send + Sync),
    timeout: Duration,
    mut pred: impl FnMut(&MavHeader, &MavMessage) -> Option<T>,
) -> Option<T> {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if let Ok((h, m)) = c.try_recv() {
            if let Some(t) = pred(&h, &m) {
                return Some(t);
            }
        } else {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    None
}

/// Sends the ground station's HEARTBEAT on `c` and waits up to 5 s for the vehicle's.
fn handshake(c: &Conn) {
    c.send(&GCS, &gcs_heartbeat()).unwrap();
    recv_until(&**c, Duration::from_secs(5), |_, m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .expect("HEARTBEAT");
}

/// Sends COMMAND_LONG `cmd` with params `p` on `c`; the result of its COMMAND_ACK within
/// `timeout`.
fn command_result(c: &Conn, p: [f32; 7], cmd: MavCmd, timeout: Duration) -> Option<MavResult> {
    c.send(&GCS, &command(p, cmd)).unwrap();
    recv_until(&**c, timeout, |_, m| match m {
        MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
        _ => None,
    })
}

#[test]
fn golden_heartbeat_and_autopilot_version_over_udp() {
    for (personality, autopilot, custom_mode, base) in [
        (
            "px4",
            MavAutopilot::MAV_AUTOPILOT_PX4,
            (4u32 << 16) | (3 << 24), // AUTO.LOITER
            MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED,
        ),
        (
            "ardupilot",
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            0, // STABILIZE
            MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
        ),
    ] {
        let emu = spawn_udp(personality, &["--sysid", "7", "--compid", "1"]);
        assert!(emu.url.starts_with("udpin:127.0.0.1:"));
        let c = udp_client(emu.port);
        c.send(&GCS, &gcs_heartbeat()).unwrap();
        let (h, hb) = recv_until(&*c, Duration::from_secs(5), |h, m| match m {
            MavMessage::HEARTBEAT(d) => Some((*h, d.clone())),
            _ => None,
        })
        .expect("HEARTBEAT");
        assert_eq!((h.system_id, h.component_id), (7, 1));
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(hb.autopilot, autopilot);
        assert_eq!(hb.custom_mode, custom_mode, "{personality}");
        assert_eq!(
            hb.base_mode, base,
            "{personality}: disarmed, no SAFETY_ARMED"
        );
        assert_eq!(hb.mavlink_version, 3);
        let mut req = command(
            [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
        );
        if let MavMessage::COMMAND_LONG(d) = &mut req {
            d.target_system = 7;
        }
        c.send(&GCS, &req).unwrap();
        let mut ack = None;
        let caps = recv_until(&*c, Duration::from_secs(3), |_, m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                ack = Some(a.clone());
                None
            }
            MavMessage::AUTOPILOT_VERSION(v) => Some(v.capabilities),
            _ => None,
        })
        .expect("AUTOPILOT_VERSION");
        let ack = ack.expect("COMMAND_ACK before AUTOPILOT_VERSION");
        assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!((ack.target_system, ack.target_component), (255, 190));
        for bit in [
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT,
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2,
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE,
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY,
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        ] {
            assert!(caps.contains(bit), "{personality}: {bit:?} missing");
        }
        // Telemetry fields a GCS reads first.
        let gp = recv_until(&*c, Duration::from_secs(3), |_, m| match m {
            MavMessage::GLOBAL_POSITION_INT(g) => Some(g.clone()),
            _ => None,
        })
        .expect("GLOBAL_POSITION_INT");
        assert_eq!(
            (gp.lat, gp.lon, gp.alt, gp.relative_alt),
            (476_550_000, -1_223_080_000, 30_000, 0)
        );
        let es = recv_until(&*c, Duration::from_secs(3), |_, m| match m {
            MavMessage::EXTENDED_SYS_STATE(e) => Some(e.clone()),
            _ => None,
        })
        .expect("EXTENDED_SYS_STATE");
        assert_eq!(es.landed_state, MavLandedState::MAV_LANDED_STATE_ON_GROUND);
        // Messages for another system are ignored: no ACK for target 9.
        let mut other = req.clone();
        if let MavMessage::COMMAND_LONG(d) = &mut other {
            d.target_system = 9;
            d.command = MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES;
        }
        c.send(&GCS, &other).unwrap();
        let got = recv_until(&*c, Duration::from_millis(600), |_, m| match m {
            MavMessage::COMMAND_ACK(a)
                if a.command == MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES =>
            {
                Some(())
            }
            _ => None,
        });
        assert!(
            got.is_none(),
            "{personality}: answered a command for system 9"
        );
    }
}

#[test]
fn tcp_transport_serves_a_client() {
    let emu = spawn(&["--listen", "tcpin:127.0.0.1:0"]);
    assert!(emu.url.starts_with("tcpin:127.0.0.1:"));
    let c = support::tcp_client(emu.port);
    c.send(&GCS, &gcs_heartbeat()).unwrap();
    let r = command_result(
        &c,
        [0.0; 7],
        MavCmd::MAV_CMD_DO_SET_SERVO,
        Duration::from_secs(5),
    );
    assert_eq!(r, Some(MavResult::MAV_RESULT_UNSUPPORTED));
}

fn tmp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scanplan-sitl-it-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn duplicated_inbound_frames_are_acked_twice_but_executed_once() {
    let log = tmp_path("dup.csv");
    let emu = spawn(&[
        "--listen",
        "udpin:127.0.0.1:0",
        "--dup-in",
        "100",
        "--prearm-s",
        "0",
        "--log",
        log.to_str().unwrap(),
    ]);
    let c = udp_client(emu.port);
    handshake(&c);
    std::thread::sleep(Duration::from_millis(200));
    c.send(
        &GCS,
        &command(
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        ),
    )
    .unwrap();
    let mut acks = vec![];
    recv_until(&*c, Duration::from_secs(2), |_, m| {
        if let MavMessage::COMMAND_ACK(a) = m {
            acks.push(a.result);
        }
        None::<()>
    });
    assert_eq!(acks, vec![MavResult::MAV_RESULT_ACCEPTED; 2]);
    drop(emu); // killed: the log was flushed within 0.5 s of the events.
    let events = std::fs::read_to_string(log.with_file_name("dup.events.csv")).unwrap();
    let arms = events
        .lines()
        .filter(|l| l.split(',').nth(1) == Some("arm"))
        .count();
    assert_eq!(arms, 1, "{events}");
    assert!(events.contains("duplicate: cached ack"), "{events}");
}

#[test]
fn total_outbound_loss_silences_the_vehicle() {
    let emu = spawn(&["--listen", "udpin:127.0.0.1:0", "--loss-out", "100"]);
    let c = udp_client(emu.port);
    c.send(&GCS, &gcs_heartbeat()).unwrap();
    let got = recv_until(&*c, Duration::from_millis(1500), |_, _| Some(()));
    assert!(got.is_none());
}

/// Runs the emulator with `args`, expects it to fail and gives its stderr.
fn refused_args(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_scanplan-sitl"))
        .args(args)
        .output()
        .unwrap();
    assert!(!out.status.success(), "{args:?} accepted");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn bad_arguments_fail_cleanly() {
    let err = refused_args(&["--listen", "udpout:127.0.0.1:1"]);
    assert!(err.contains("invalid listen address"), "{err}");
    let err = refused_args(&["--listen", "udpin:127.0.0.1:0", "--loss-in", "150"]);
    assert!(err.contains("0..=100"), "{err}");
    let err = refused_args(&["--listen", "serial:/dev/scanplan-no-such-tty:57600"]);
    assert!(
        err.contains("cannot open serial port /dev/scanplan-no-such-tty"),
        "{err}"
    );
}

// ----- pymavlink --------------------------------------------------------------------------

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/gcs.py")
}

/// Runs a gcs.py scenario against `emu`; returns its RESULT json.
fn run_gcs(scenario: &str, emu: &Emulator, personality: &str) -> serde_json::Value {
    let mut child = Command::new("python3")
        .arg(script())
        .args([scenario, &emu.port.to_string(), personality])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("gcs.py {scenario} {personality} timed out");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "gcs.py {scenario} {personality} failed:\n{stdout}\n{stderr}"
    );
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| panic!("no RESULT line:\n{stdout}\n{stderr}"));
    serde_json::from_str(line).expect("RESULT json")
}

const ACCEPTED: u64 = 0;

/// Runs gcs.py `scenario` against a fresh `udpin` emulator of each personality and hands
/// (personality, RESULT) to `check`; nothing when pymavlink is not available.
fn pymavlink_on_both(scenario: &str, check: impl Fn(&str, &serde_json::Value)) {
    if !pymavlink_available() {
        return;
    }
    for personality in ["px4", "ardupilot"] {
        let emu = spawn_udp(personality, &[]);
        check(personality, &run_gcs(scenario, &emu, personality));
    }
}

fn flight(personality: &str) {
    if !pymavlink_available() {
        return;
    }
    let log = tmp_path(&format!("flight-{personality}.csv"));
    let emu = spawn_udp(
        personality,
        &[
            "--speedup",
            "20",
            // 80 s simulated = 4 s wall: the first arm attempt (right after the first
            // HEARTBEAT) comes well before, even on a loaded machine.
            "--prearm-s",
            "80",
            "--seed",
            "3",
            "--log",
            log.to_str().unwrap(),
        ],
    );
    let r = run_gcs("flight", &emu, personality);
    let px4 = personality == "px4";
    assert_eq!(r["hb_type"], 2, "{r}");
    assert_eq!(r["hb_autopilot"], if px4 { 12 } else { 3 }, "{r}");
    let caps = r["capabilities"].as_u64().unwrap();
    assert_ne!(caps & 4, 0, "MISSION_INT capability");
    assert_ne!(caps & 8192, 0, "MAVLINK2 capability");
    assert_eq!(r["upload_ack"], ACCEPTED, "{r}");
    let legacy = if px4 {
        "MISSION_REQUEST_INT"
    } else {
        "MISSION_REQUEST"
    };
    assert_eq!(r["request_types"], serde_json::json!([legacy]), "{r}");
    assert_eq!(r["download_count"], if px4 { 5 } else { 6 }, "{r}");
    if px4 {
        // PX4 returns the relative-altitude INT items and the MISSION-frame items as sent.
        assert_eq!(r["download_identical"], true, "{r}");
    } else {
        // ArduPilot returns what AP_Mission stored: frame 3 (not 6) on the location items,
        // frame 0 on DO / RTL items, NAV_WAYPOINT with param1 only.
        assert_eq!(r["download_identical"], false, "{r}");
        assert_eq!(
            r["download_frames"],
            serde_json::json!([0, 3, 3, 0, 3, 0]),
            "{r}"
        );
        assert_eq!(
            r["download_params"][2],
            serde_json::json!([0.0, 0.0, 0.0, 0.0]),
            "{r}"
        );
    }
    if !px4 {
        assert_eq!(
            r["home_item"],
            serde_json::json!([476_550_000, -1_223_080_000, 30.0])
        );
        assert_eq!(r["guided_ack"], ACCEPTED);
        assert_eq!(r["auto_ack"], ACCEPTED);
        assert_eq!(r["mission_custom_mode"], 3);
    } else {
        assert_eq!(r["start_ack"], ACCEPTED);
        // AUTO.MISSION, or already AUTO.RTL (the mission's RTL item hands over to it).
        let mode = r["mission_custom_mode"].as_u64().unwrap();
        assert!(
            mode == (4 << 16) | (4 << 24) || mode == (4 << 16) | (5 << 24),
            "{r}"
        );
    }
    // Pre-arm: first attempt refused with a reason (no 3D fix yet), later accepted.
    assert!(r["fix_before_first_arm"].as_u64().unwrap() < 3, "{r}");
    assert_eq!(
        r["first_arm"],
        if px4 { 1 } else { 4 },
        "TEMPORARILY_REJECTED / FAILED: {r}"
    );
    assert!(!r["prearm_text"].as_array().unwrap().is_empty(), "{r}");
    assert_eq!(r["arm"], ACCEPTED);
    assert_eq!(r["takeoff"], ACCEPTED);
    // All NAV items reached, one capture, landed at home, mission complete.
    let off = if px4 { 0 } else { 1 };
    let reached: Vec<u64> = [0, 1, 3, 4].iter().map(|s| s + off).collect();
    // PX4 repeats the last reached item about once a second: compare first sightings.
    let mut got: Vec<u64> = r["reached"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    got.dedup();
    assert_eq!(got, reached, "{r}");
    // PX4 sends CAMERA_IMAGE_CAPTURED; ArduPilot only CAMERA_FEEDBACK (not in `common`).
    let captures = if px4 {
        serde_json::json!([0])
    } else {
        serde_json::json!([])
    };
    assert_eq!(r["captures"], captures, "{r}");
    assert_eq!(r["final_rel_alt_mm"], 0);
    let dlat = r["final_lat"].as_i64().unwrap() - 476_550_000;
    let dlon = r["final_lon"].as_i64().unwrap() + 1_223_080_000;
    assert!(
        dlat.abs() < 10 && dlon.abs() < 15,
        "landed {dlat} {dlon} degE7 from home"
    );
    assert_eq!(r["mission_state"], 5, "MISSION_STATE_COMPLETE");
    drop(emu);
    // The flight log: ≥ 50 Hz state rows, mode changes, mission progress, capture.
    let states = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<&str> = states.lines().skip(1).collect();
    let t_end: f64 = rows
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        rows.len() as f64 >= 49.0 * t_end,
        "{} rows over {t_end} s",
        rows.len()
    );
    let events =
        std::fs::read_to_string(log.with_file_name(format!("flight-{personality}.events.csv")))
            .unwrap();
    for kind in [
        "mode",
        "arm",
        "takeoff",
        "item_reached",
        "capture",
        "landed",
        "disarm",
        "mission_done",
    ] {
        assert!(
            events.lines().any(|l| l.split(',').nth(1) == Some(kind)),
            "no {kind} event:\n{events}"
        );
    }
}

#[test]
fn pymavlink_px4_upload_download_arm_fly_mission() {
    flight("px4");
}

#[test]
fn pymavlink_ardupilot_upload_download_arm_fly_mission() {
    flight("ardupilot");
}

#[test]
fn pymavlink_dropped_first_item_request_is_re_requested() {
    pymavlink_on_both("drop_first", |_, r| {
        assert_eq!(r["ack"], ACCEPTED, "{r}");
        assert_eq!(r["identical"], true, "{r}");
        assert_eq!(r["requests"], serde_json::json!([0, 0, 1, 2, 3]), "{r}");
        let d = r["rerequest_delay_s"].as_f64().unwrap();
        assert!(
            (1.3..2.5).contains(&d),
            "re-request after {d} s (timeout 1.5 s)"
        );
    });
}

#[test]
fn pymavlink_fetches_and_sets_parameters() {
    pymavlink_on_both("params", |personality, r| {
        let count = r["count"].as_u64().unwrap();
        assert!(count >= 8, "{r}");
        assert_eq!(
            r["received"].as_u64(),
            Some(count),
            "param_fetch_all got all: {r}"
        );
        let names: Vec<&str> = r["names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        let want: &[&str] = if personality == "px4" {
            &[
                "COM_OF_LOSS_T",
                "GF_ACTION",
                "GF_MAX_HOR_DIST",
                "GF_MAX_VER_DIST",
                "MIS_TAKEOFF_ALT",
                "MPC_XY_CRUISE",
                "NAV_ACC_RAD",
            ]
        } else {
            &[
                "FENCE_ACTION",
                "FENCE_ALT_MAX",
                "FENCE_ENABLE",
                "FENCE_RADIUS",
                "WPNAV_RADIUS",
                "WPNAV_SPEED",
            ]
        };
        for w in want {
            assert!(names.contains(w), "{w} missing: {r}");
        }
        let (good, action) = if personality == "px4" {
            (8.0, 2.0)
        } else {
            (800.0, 1.0)
        };
        assert_eq!(r["fence_action"].as_f64(), Some(action), "{r}");
        assert_eq!(r["after_good"].as_f64(), Some(good), "{r}");
        assert_eq!(
            r["after_bad"].as_f64(),
            Some(good),
            "out of range refused, value kept: {r}"
        );
        if personality == "px4" {
            assert_eq!(r["unknown_reply"], "STATUSTEXT", "{r}");
        }
    });
}

#[test]
fn pymavlink_failed_uploads_keep_the_old_mission() {
    pymavlink_on_both("cancel", |personality, r| {
        assert_eq!(r["ack_old"], ACCEPTED, "{r}");
        assert_eq!(r["gcs_cancel"], "cancelled", "{r}");
        assert_eq!(r["kept_after_gcs_cancel"], true, "{personality}: {r}");
        assert_eq!(r["opaque_unchanged"], true, "{r}");
        assert_eq!(r["vehicle_ack"], 2, "MAV_MISSION_UNSUPPORTED_FRAME: {r}");
        assert_eq!(r["kept_after_vehicle_reject"], true, "{r}");
        assert_eq!(r["no_space"], 4, "MAV_MISSION_NO_SPACE: {r}");
        assert_eq!(r["kept_after_no_space"], true, "{r}");
    });
}

#[test]
fn px4_offboard_stream_over_udp_at_speedup() {
    // 10 Hz wall-clock setpoints at 10× speed: the offboard checks run on link time, so the
    // stream is good enough to enter OFFBOARD, and its loss is noticed after 1 s of wall time.
    let emu = spawn(&[
        "--listen",
        "udpin:127.0.0.1:0",
        "--speedup",
        "10",
        "--prearm-s",
        "1",
    ]);
    let c = udp_client(emu.port);
    handshake(&c);
    let setpoint = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: 8.0,
        y: -4.0,
        z: -5.0,
        yaw: 0.5,
        type_mask: PositionTargetTypemask::from_bits_retain(0x09F8),
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        target_system: 1,
        target_component: 1,
        ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    // Stream for 0.5 s, then OFFBOARD + arm while streaming.
    for _ in 0..5 {
        c.send(&GCS, &setpoint).unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    for (p, cmd) in [
        (
            [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            MavCmd::MAV_CMD_DO_SET_MODE,
        ),
        (
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        ),
    ] {
        assert_eq!(
            command_result(&c, p, cmd, Duration::from_secs(2)),
            Some(MavResult::MAV_RESULT_ACCEPTED),
            "{cmd:?}"
        );
    }
    // 2 s wall = 20 s simulated of streaming: the vehicle gets there.
    for _ in 0..20 {
        c.send(&GCS, &setpoint).unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    // Drain what queued up while streaming; keep the newest position.
    let mut p = None;
    while let Ok((_, m)) = c.try_recv() {
        if let MavMessage::LOCAL_POSITION_NED(l) = m {
            p = Some((l.x, l.y, l.z));
        }
    }
    let p = p.expect("LOCAL_POSITION_NED");
    let err = ((p.0 - 8.0).powi(2) + (p.1 + 4.0).powi(2) + (p.2 + 5.0).powi(2)).sqrt();
    assert!(err < 0.5, "at {p:?}");
    // Stop streaming: after ~1 s wall the vehicle fails safe to AUTO.LOITER (hold).
    let hold = (4u32 << 16) | (3 << 24);
    let t0 = Instant::now();
    let modes = recv_until(&*c, Duration::from_secs(3), |_, m| match m {
        MavMessage::HEARTBEAT(h) if h.custom_mode == hold => Some(t0.elapsed()),
        _ => None,
    })
    .expect("fell back to AUTO.LOITER");
    assert!(
        modes > Duration::from_millis(800),
        "fell back after {modes:?}"
    );
}

#[test]
fn serial_pty_serves_heartbeat_and_command_ack() {
    use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
    use scanplan_sitl::sim::{Sim, SimConfig};
    use serialport::SerialPort;
    use std::io::Write;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;

    // The emulator opens the slave end by its path; this test talks on the master end with the
    // mavlink crate's reader and writer (no MAVLink connection object of ours on this side).
    let (mut master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let name = slave.name().expect("slave name");
    master.set_timeout(Duration::from_millis(20)).unwrap();
    let listen: ListenAddr = format!("serial:{name}:57600").parse().unwrap();
    assert_eq!(listen.to_string(), format!("serial:{name}:57600"));
    let mut cfg = ServerConfig::new(listen);
    cfg.max_sim_s = Some(120.0);
    let server = Server::bind(
        cfg,
        Sim::new(SimConfig::new(scanplan_sitl::Personality::Px4)),
    )
    .expect("open the pty slave");
    assert_eq!(server.local_url(), format!("serial:{name}:57600"));
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let vehicle = support::serve(server, s);
    let (tx, rx) = std::sync::mpsc::channel();
    let mut reader_port = master.try_clone_native().unwrap();
    let s = stop.clone();
    let reader = std::thread::spawn(move || {
        let mut r = mavlink::MavlinkReader::new(&mut reader_port);
        while !s.load(Ordering::Relaxed) {
            if let Ok((h, m)) = r.read_any_message::<MavMessage>() {
                let _ = tx.send((h, m));
            }
        }
    });
    let mut send = |m: &MavMessage| {
        let mut buf = Vec::new();
        mavlink::write_versioned_msg(&mut buf, mavlink::MavlinkVersion::V2, GCS, m).unwrap();
        master.write_all(&buf).unwrap();
    };
    let recv = |timeout: Duration, pred: &mut dyn FnMut(&MavHeader, &MavMessage) -> bool| {
        let end = Instant::now() + timeout;
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match rx.recv_timeout(left) {
                Ok((h, m)) if pred(&h, &m) => return Some(m),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        None
    };
    send(&gcs_heartbeat());
    let hb = recv(Duration::from_secs(5), &mut |h, m| {
        h.system_id == 1 && matches!(m, MavMessage::HEARTBEAT(_))
    })
    .expect("HEARTBEAT over the pty");
    let MavMessage::HEARTBEAT(hb) = hb else {
        unreachable!()
    };
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    send(&command(
        [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
    ));
    let ack = recv(Duration::from_secs(5), &mut |_, m| {
        matches!(m, MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE)
    })
    .expect("COMMAND_ACK over the pty");
    let MavMessage::COMMAND_ACK(ack) = ack else {
        unreachable!()
    };
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    recv(Duration::from_secs(5), &mut |_, m| {
        matches!(m, MavMessage::AUTOPILOT_VERSION(_))
    })
    .expect("AUTOPILOT_VERSION over the pty");
    // An unsupported command is answered too, not ignored.
    send(&command([0.0; 7], MavCmd::MAV_CMD_DO_SET_ROI_NONE));
    let ack = recv(Duration::from_secs(5), &mut |_, m| {
        matches!(m, MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_SET_ROI_NONE)
    })
    .expect("COMMAND_ACK of an unsupported command");
    let MavMessage::COMMAND_ACK(ack) = ack else {
        unreachable!()
    };
    assert_ne!(ack.result, MavResult::MAV_RESULT_ACCEPTED, "{ack:?}");
    stop.store(true, Ordering::Relaxed);
    let summary = vehicle.join().unwrap().expect("server run");
    assert!(summary.received >= 3 && summary.sent > 0, "{summary:?}");
    reader.join().unwrap();
    drop(slave);
}

/// pymavlink streams setpoints: PX4 OFFBOARD (stream first, then mode 6 and arm; the first
/// setpoint's altitude is the take-off) and ArduPilot GUIDED (mode 4, arm, NAV_TAKEOFF, then
/// LOCAL_NED and GLOBAL_INT targets); each setpoint is reached, then LAND disarms.
fn offboard(personality: &str) {
    if !pymavlink_available() {
        return;
    }
    let emu = spawn_udp(
        personality,
        &["--speedup", "10", "--prearm-s", "1", "--seed", "5"],
    );
    let r = run_gcs("offboard", &emu, personality);
    for k in ["mode_ack", "arm_ack", "land_ack"] {
        assert_eq!(r[k], ACCEPTED, "{k}: {r}");
    }
    if personality == "px4" {
        assert_eq!(r["custom_mode"], 6u64 << 16, "OFFBOARD: {r}");
        let refused = r["mode_ack_without_stream"].as_u64().expect("an ACK");
        assert_ne!(refused, ACCEPTED, "OFFBOARD without a stream: {r}");
        assert!(r["streamed_s"].as_f64().unwrap() >= 1.0, "{r}");
    } else {
        assert_eq!(r["custom_mode"], 4, "GUIDED: {r}");
    }
    let n = 3;
    let v3 = |v: &serde_json::Value| -> [f64; 3] {
        let a = v.as_array().expect("array");
        [0, 1, 2].map(|i| a[i].as_f64().expect("number"))
    };
    let reached = r["reached"].as_array().unwrap();
    let expected = r["expected"].as_array().unwrap();
    assert_eq!(reached.len(), n, "{r}");
    assert_eq!(expected.len(), n, "{r}");
    let tol = r["tol_m"].as_f64().unwrap();
    for (got, want) in reached.iter().zip(expected) {
        let (g, w) = (v3(got), v3(want));
        let d = ((g[0] - w[0]).powi(2) + (g[1] - w[1]).powi(2) + (g[2] - w[2]).powi(2)).sqrt();
        assert!(d < tol, "reached {g:?} for {w:?}: {r}");
    }
    // Landed under the last setpoint.
    let fin = v3(&r["final_ned"]);
    let last = v3(expected.last().unwrap());
    assert!(fin[2].abs() < 0.3, "{r}");
    assert!(
        ((fin[0] - last[0]).powi(2) + (fin[1] - last[1]).powi(2)).sqrt() < 1.0,
        "{r}"
    );
}

#[test]
fn pymavlink_px4_offboard_streams_setpoints() {
    offboard("px4");
}

#[test]
fn pymavlink_ardupilot_guided_setpoints() {
    offboard("ardupilot");
}
