//! Link security and robustness: MAVLink 2 signing against the emulator (with our link and
//! with pymavlink as an independent signing GCS), the mission-transfer fault matrix (reduced),
//! offboard-stream loss, mode loss during a mission, and bad links (every MISSION_ACK error,
//! a link that dies mid-upload).

use std::io::Write;
use std::net::UdpSocket;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavMissionResult, MavMissionType, MavModeFlag, COMMAND_LONG_DATA,
    MISSION_ITEM_INT_DATA,
};
use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use num_traits::FromPrimitive;
use scanplan::link::command::{command_long, FlightMode};
use scanplan::link::offboard::StreamConfig;
use scanplan::link::signing::{LinkSigning, SigningKey};
use scanplan::link::{Link, LinkConfig, LinkError};
use scanplan::mavlink_out::mission::MissionItem;
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{build_mission, Flavour, MissionConfig};
use scanplan_sitl::server::{RunSummary, ServerConfig};
use scanplan_sitl::signing::{sign_frame, timestamp_now, SigningConfig, STALE_LIMIT};
use scanplan_sitl::sim::SimConfig;
use scanplan_sitl::{FlightMode as SimMode, Personality};

use crate::common::{
    airborne_orbit_stream, assert_success, frame, py_script, pymavlink, raw_vehicle, scanplan,
    Emulator,
};

#[path = "../../examples/fault_matrix/matrix.rs"]
mod matrix;

const KEY: [u8; 32] = [
    0x5c, 0x13, 0x7e, 0xa0, 0x01, 0xfe, 0x42, 0x99, 0x10, 0x20, 0x30, 0x40, 0x50, 0x60, 0x70, 0x80,
    0x90, 0xa0, 0xb0, 0xc0, 0xd0, 0xe0, 0xf0, 0x0f, 0x1e, 0x2d, 0x3c, 0x4b, 0x5a, 0x69, 0x78, 0x87,
];

fn hex(k: &[u8; 32]) -> String {
    k.iter().map(|b| format!("{b:02x}")).collect()
}

fn plan(flavour: Flavour, radius_m: f64, views: usize) -> Vec<MissionItem> {
    let mut c = MissionConfig::new(flavour);
    c.max_deviation_m = 3.0;
    build_mission(&orbit(radius_m, 10.0, 60.0, views), &frame(), &c)
        .unwrap()
        .items
}

/// What an emulator's thread hands back: its run summary, active mission and mode.
type Finished = (RunSummary, Vec<MISSION_ITEM_INT_DATA>, SimMode);
type Emu = Emulator<Finished>;

impl Emulator<Finished> {
    fn start(
        personality: Personality,
        sim: impl FnOnce(&mut SimConfig),
        server: impl FnOnce(&mut ServerConfig),
    ) -> Self {
        Self::spawn(personality, sim, server, |r, s| {
            (r, s.sim().missions().mission().to_vec(), s.sim().mode())
        })
    }

    fn signed(require: bool) -> Self {
        Self::start(
            Personality::Px4,
            |_| {},
            |s| {
                s.signing = SigningConfig {
                    key: Some(KEY),
                    require,
                }
            },
        )
    }
}

fn fast() -> LinkConfig {
    LinkConfig {
        timeout: Duration::from_millis(200),
        retries: 2,
        ..LinkConfig::default()
    }
}

fn signed_cfg(key: [u8; 32]) -> LinkConfig {
    LinkConfig {
        signing: Some(LinkSigning::new(SigningKey(key))),
        ..fast()
    }
}

fn connect(port: u16, cfg: LinkConfig) -> Link {
    Link::connect_with(&format!("udpout:127.0.0.1:{port}"), cfg).unwrap()
}

fn same_mission(stored: &[MISSION_ITEM_INT_DATA], expected: &[MissionItem]) -> bool {
    stored.len() == expected.len()
        && stored
            .iter()
            .zip(expected)
            .all(|(s, e)| e.same_as(&MissionItem::from_mavlink(s)).is_ok())
}

// ----- signing with our link ------------------------------------------------------------

#[test]
fn signed_link_uploads_to_a_vehicle_that_requires_signing() {
    let emu = Emu::signed(true);
    let mut link = connect(emu.port, signed_cfg(KEY));
    // Discovery needs the vehicle's signed HEARTBEAT and AUTOPILOT_VERSION to verify on our
    // side (unsigned frames are dropped) and our signed request to verify on the vehicle.
    link.discover(None, Duration::from_secs(5))
        .expect("discover");
    let items = plan(Flavour::Px4, 20.0, 4);
    link.upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("signed upload");
    link.verify(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .expect("signed verify");
    drop(link);
    let (sum, mission, _) = emu.finish();
    assert!(same_mission(&mission, &items));
    let s = sum.signing;
    assert!(s.accepted_signed > items.len() as u64, "{s:?}");
    assert_eq!(
        (
            s.accepted_unsigned,
            s.rejected_unsigned,
            s.rejected_bad_signature,
            s.rejected_replay,
            s.rejected_stale
        ),
        (0, 0, 0, 0, 0),
        "{s:?}"
    );
}

#[test]
fn unsigned_and_wrong_key_links_are_refused_by_a_vehicle_that_requires_signing() {
    let emu = Emu::signed(true);
    // Unsigned: the vehicle's (signed) HEARTBEAT is seen, but our AUTOPILOT_VERSION request
    // is refused: a timeout after the bounded retries, never a discovered vehicle.
    let mut link = connect(emu.port, fast());
    let e = link.discover(None, Duration::from_secs(3)).unwrap_err();
    assert!(matches!(e, LinkError::Timeout { attempts: 3, .. }), "{e}");
    assert!(e.to_string().contains("AUTOPILOT_VERSION"), "{e}");
    drop(link);
    // Wrong key: neither side accepts the other's frames.
    let mut wrong = KEY;
    wrong[0] ^= 1;
    let mut link = connect(emu.port, signed_cfg(wrong));
    let e = link
        .discover(None, Duration::from_millis(1500))
        .unwrap_err();
    assert!(matches!(e, LinkError::NoVehicle { .. }), "{e}");
    drop(link);
    let (sum, mission, _) = emu.finish();
    let s = sum.signing;
    assert!(s.rejected_unsigned >= 3, "{s:?}");
    assert!(s.rejected_bad_signature >= 1, "{s:?}");
    assert_eq!(s.accepted_signed + s.accepted_unsigned, 0, "{s:?}");
    assert_eq!(sum.received, 0, "nothing reached the vehicle");
    assert!(mission.is_empty());
}

fn request_version(seq: u8) -> (MavHeader, MavMessage) {
    (
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        },
        command_long(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            (1, 1),
            0,
        ),
    )
}

fn send_raw(sock: &UdpSocket, port: u16, f: &MAVLinkV2MessageRaw) {
    sock.send_to(f.raw_bytes(), ("127.0.0.1", port)).unwrap();
    std::thread::sleep(Duration::from_millis(60));
}

#[test]
fn replayed_and_stale_frames_are_refused() {
    let emu = Emu::signed(true);
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let now = timestamp_now();
    let (h, m) = request_version(1);
    let first = sign_frame(&KEY, 1, now, h, &m);
    send_raw(&sock, emu.port, &first); // accepted
    send_raw(&sock, emu.port, &first); // the same frame again: replay
    let (h2, m2) = request_version(2);
    let older = sign_frame(&KEY, 1, now - 10, h2, &m2);
    send_raw(&sock, emu.port, &older); // older timestamp on the same stream: replay
    let stale = sign_frame(&KEY, 7, now - 2 * STALE_LIMIT, h2, &m2);
    send_raw(&sock, emu.port, &stale); // a new stream two minutes old: stale
    let newer = sign_frame(&KEY, 1, now + 100, h2, &m2);
    send_raw(&sock, emu.port, &newer); // newer on the stream: accepted
    let (sum, _, _) = emu.finish();
    let s = sum.signing;
    assert_eq!(s.accepted_signed, 2, "{s:?}");
    assert_eq!(s.rejected_replay, 2, "{s:?}");
    assert_eq!(s.rejected_stale, 1, "{s:?}");
    assert_eq!(sum.received, 2);
}

#[test]
fn setup_signing_provisions_the_emulator() {
    // A vehicle without a key that does not require signing (the provisioning link is trusted).
    let emu = Emu::start(Personality::ArduPilot, |_| {}, |_| {});
    let mut link = connect(emu.port, fast());
    link.discover(None, Duration::from_secs(5)).unwrap();
    link.setup_signing(&SigningKey(KEY)).unwrap();
    drop(link);
    // Now the vehicle signs: a link that accepts only frames signed with KEY discovers it and
    // uploads; one with another key hears nothing it trusts.
    let mut wrong = KEY;
    wrong[31] ^= 0x80;
    let mut bad = connect(emu.port, signed_cfg(wrong));
    assert!(matches!(
        bad.discover(None, Duration::from_millis(1200)),
        Err(LinkError::NoVehicle { .. })
    ));
    drop(bad);
    let mut link = connect(emu.port, signed_cfg(KEY));
    link.discover(None, Duration::from_secs(5))
        .expect("discover after SETUP_SIGNING");
    let items = plan(Flavour::ArduPilot, 15.0, 2);
    link.upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    link.verify(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    drop(link);
    let (sum, _, _) = emu.finish();
    assert!(sum.signing.setups >= 1, "{:?}", sum.signing);
    assert!(sum.signing.accepted_signed > 0, "{:?}", sum.signing);
    // The wrong-key link's frames carried signatures that do not verify: refused even
    // though unsigned frames would be accepted.
    assert!(sum.signing.rejected_bad_signature > 0, "{:?}", sum.signing);
}

#[test]
fn cli_bad_signing_key_file_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("gcs.key");
    std::fs::File::create(&key)
        .unwrap()
        .write_all(b"not a key")
        .unwrap();
    let out = scanplan()
        .args(["upload", "--connect", "udpout:127.0.0.1:9", "--signing-key"])
        .arg(&key)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gcs.key") && err.contains("64 hex digits"),
        "{err}"
    );
}

#[test]
fn cli_upload_with_a_signing_key_to_a_vehicle_that_requires_it() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("gcs.key");
    std::fs::write(&key, format!("{}\n", hex(&KEY))).unwrap();
    let emu = Emu::signed(true);
    let out = scanplan()
        .args([
            "upload",
            "--orbit",
            "15,8,30,2",
            "--wait-s",
            "5",
            "--no-home-check",
        ])
        .arg("--connect")
        .arg(format!("udpout:127.0.0.1:{}", emu.port))
        .arg("--signing-key")
        .arg(&key)
        .output()
        .unwrap();
    assert_success(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("uploaded and verified"));
    let (sum, mission, _) = emu.finish();
    assert!(!mission.is_empty());
    assert_eq!(sum.signing.rejected_unsigned, 0, "{:?}", sum.signing);
}

// ----- pymavlink as the signing GCS ------------------------------------------------------

fn py_gcs(port: u16, mode: &str, key: &[u8; 32]) -> serde_json::Value {
    let script = py_script("signing_gcs.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(port.to_string())
        .arg(mode)
        .arg(hex(key))
        .output()
        .expect("python3");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| {
            panic!(
                "signing_gcs.py gave no RESULT: {text} {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    serde_json::from_str(line).unwrap()
}

/// A vehicle that requires signing and what pymavlink, as GCS `mode` with `key`, made of
/// it; `None` without pymavlink (the test then skips).
fn py_gcs_on_a_signed_vehicle(mode: &str, key: &[u8; 32]) -> Option<(Emu, serde_json::Value)> {
    if !pymavlink() {
        return None;
    }
    let emu = Emu::signed(true);
    let r = py_gcs(emu.port, mode, key);
    Some((emu, r))
}

#[test]
fn pymavlink_signing_gcs_is_accepted_and_verifies_the_vehicle() {
    let Some((emu, r)) = py_gcs_on_a_signed_vehicle("good", &KEY) else {
        return;
    };
    // pymavlink accepted the vehicle's signatures (it refuses unsigned and bad ones) ...
    assert_eq!(r["heartbeat"], true, "{r}");
    assert!(r["goodsig_count"].as_u64().unwrap() > 0, "{r}");
    assert_eq!(r["badsig_count"], 0, "{r}");
    // ... and the vehicle accepted pymavlink's.
    assert_eq!(r["autopilot_version"], true, "{r}");
    assert_eq!(r["mission_ack"], "MAV_MISSION_ACCEPTED", "{r}");
    let (sum, mission, _) = emu.finish();
    assert_eq!(mission.len(), 3);
    assert_eq!(sum.signing.rejected_bad_signature, 0, "{:?}", sum.signing);
    assert!(sum.signing.accepted_signed >= 5, "{:?}", sum.signing);
}

#[test]
fn pymavlink_unsigned_or_wrong_key_gcs_is_refused() {
    let Some((emu, r)) = py_gcs_on_a_signed_vehicle("unsigned", &KEY) else {
        return;
    };
    assert_eq!(r["autopilot_version"], false, "{r}");
    assert!(r["mission_ack"].is_null(), "{r}");
    let mut wrong = KEY;
    wrong[5] ^= 0x10;
    let r = py_gcs(emu.port, "good", &wrong);
    // pymavlink refuses the vehicle's frames signed with the other key ...
    assert_eq!(r["heartbeat"], false, "{r}");
    assert!(r["badsig_count"].as_u64().unwrap() > 0, "{r}");
    let (sum, mission, _) = emu.finish();
    // ... and the vehicle refused every frame of both GCSs.
    assert!(mission.is_empty());
    assert_eq!(sum.received, 0, "{:?}", sum.signing);
    assert!(sum.signing.rejected_unsigned > 0, "{:?}", sum.signing);
    assert!(sum.signing.rejected_bad_signature > 0, "{:?}", sum.signing);
}

// ----- fault matrix (reduced; the full one is examples/fault_matrix) ---------------------

#[test]
fn fault_matrix_reduced_every_run_verified_or_a_clean_failure() {
    let missions = matrix::Missions::new();
    let timing = matrix::Timing::default();
    let all = matrix::settings();
    let pick = [
        "clean",
        "loss 10% both ways",
        "loss 30% both ways",
        "loss 10 + dup 10 + reorder 10",
        "corrupt 5% both ways",
        // Found a real emulator bug: a late GCS ACK ACCEPTED (end of the verify download)
        // cancelled the next upload.
        "reorder 30% + jitter 10 ms",
    ];
    let mut rows = Vec::new();
    for name in pick {
        let s = all.iter().find(|s| s.name == name).unwrap();
        rows.push(matrix::run_setting(s, 10, 4, &missions, timing));
    }
    let table = matrix::table(&rows);
    eprintln!("{table}");
    for r in &rows {
        assert_eq!(r.other, 0, "{table}");
        assert_eq!(r.verified + r.clean, r.runs, "{table}");
    }
    assert_eq!(
        rows[0].verified, 10,
        "a clean link always verifies: {table}"
    );
    assert!(rows[1].verified >= 5, "10 % loss mostly recovers: {table}");
    assert_eq!(rows[5].verified, 10, "reordering loses nothing: {table}");
}

// ----- offboard stream loss, mode loss in a mission -------------------------------------

#[test]
fn px4_offboard_loss_falls_back_to_hold_and_the_streamer_reports_it() {
    let emu = Emu::start(
        Personality::Px4,
        |c| {
            c.prearm_settle_s = 0.5;
        },
        |_| {},
    );
    let mut link = connect(
        emu.port,
        LinkConfig {
            timeout: Duration::from_millis(500),
            ..LinkConfig::default()
        },
    );
    link.discover(None, Duration::from_secs(5)).unwrap();
    let stream = airborne_orbit_stream(&mut link);
    // Cut the GCS → vehicle direction 1.5 s into the stream (telemetry keeps flowing).
    let cut = emu.cut.clone();
    let cutter = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1500));
        cut.store(true, Ordering::Relaxed);
        Instant::now()
    });
    let cfg = StreamConfig {
        pre_stream_s: 0.3,
        ..StreamConfig::default()
    };
    let e = link
        .stream_offboard(&stream, &frame(), &cfg, &AtomicBool::new(false))
        .unwrap_err();
    let noticed = Instant::now();
    let cut_at = cutter.join().unwrap();
    match e {
        LinkError::ModeLost { custom_mode, .. } => {
            assert!(
                FlightMode::Hold.matches(Flavour::Px4, custom_mode),
                "{custom_mode:#x}"
            );
        }
        other => panic!("expected ModeLost (hold), got {other}"),
    }
    eprintln!(
        "offboard loss: cut → streamer noticed hold after {:.2} s",
        (noticed - cut_at).as_secs_f64()
    );
    assert!(link
        .state
        .statustexts
        .iter()
        .any(|t| t.contains("offboard signal lost")));
    drop(link);
    let (_, _, mode) = emu.finish();
    assert_eq!(mode, SimMode::Hold);
}

/// One COMMAND_LONG DO_SET_MODE from a second, raw ground station (as a pilot's RC switch
/// or another GCS would change the mode).
fn other_gcs_sets_mode(port: u16, flavour: Flavour, mode: FlightMode) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (main, sub) = mode.main_sub(flavour);
    let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        param1: f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits()),
        param2: main as f32,
        param3: sub as f32,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let mut f = MAVLinkV2MessageRaw::new();
    f.serialize_message(
        MavHeader {
            system_id: 250,
            component_id: 190,
            sequence: 0,
        },
        &msg,
    );
    sock.send_to(f.raw_bytes(), ("127.0.0.1", port)).unwrap();
}

/// An emulator of `p` (pre-arm settle 0.5 s, time sped up by `speedup`) and a link to it
/// that has uploaded `plan(flavour, radius_m, views)` and started it (`fly_mission`).
fn flying_mission(
    p: Personality,
    flavour: Flavour,
    speedup: f64,
    radius_m: f64,
    views: usize,
) -> (Emu, Link, Vec<MissionItem>) {
    let emu = Emu::start(
        p,
        |c| {
            c.prearm_settle_s = 0.5;
            c.speedup = speedup;
        },
        |_| {},
    );
    let mut link = connect(emu.port, LinkConfig::default());
    link.discover(None, Duration::from_secs(5)).unwrap();
    let items = plan(flavour, radius_m, views);
    link.upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    link.fly_mission(Duration::from_secs(10)).unwrap();
    (emu, link, items)
}

#[test]
fn leaving_auto_during_a_mission_is_reported_by_the_monitor() {
    let (emu, mut link, items) = flying_mission(Personality::Px4, Flavour::Px4, 4.0, 20.0, 4);
    assert!(link
        .wait_mode(FlightMode::Mission, Duration::from_secs(5))
        .unwrap());
    let port = emu.port;
    let switcher = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1500));
        other_gcs_sets_mode(port, Flavour::Px4, FlightMode::Hold);
    });
    let e = link
        .monitor_mission(&items, Duration::from_secs(120), Duration::from_secs(3))
        .unwrap_err();
    switcher.join().unwrap();
    match e {
        LinkError::ModeLost {
            custom_mode,
            ref expected,
        } => {
            assert!(
                FlightMode::Hold.matches(Flavour::Px4, custom_mode),
                "{custom_mode:#x}"
            );
            assert!(expected.contains("Mission"), "{expected}");
        }
        other => panic!("expected ModeLost, got {other}"),
    }
}

#[test]
fn monitor_follows_a_mission_to_its_end() {
    let (_emu, mut link, items) =
        flying_mission(Personality::ArduPilot, Flavour::ArduPilot, 10.0, 15.0, 2);
    let r = link
        .monitor_mission(&items, Duration::from_secs(120), Duration::from_secs(3))
        .expect("mission flown to its end");
    // It ends with RTL: watched to the landing, each item counted once.
    assert!(r.landed && !link.state.armed, "{r:?}");
    let mut distinct = r.reached.clone();
    distinct.dedup();
    assert_eq!(distinct, r.reached, "{r:?}");
    assert!(r.reached.len() >= 4, "{r:?}");
}

// ----- bad links --------------------------------------------------------------------------

/// A scripted vehicle on a raw UDP socket: answers discovery, requests items in order and,
/// at item `at`, either answers MISSION_ACK `result` or (None) falls silent. Its thread
/// returns (frames received after falling silent, whether it fell silent).
fn scripted_vehicle(
    at: u16,
    result: Option<MavMissionResult>,
) -> (u16, Arc<AtomicBool>, JoinHandle<(u32, bool)>) {
    use mavlink::dialects::ardupilotmega::*;
    let req = |seq| {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 255,
            target_component: 190,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        })
    };
    // (frames received after falling silent, silent)
    let (port, stop, th) = raw_vehicle((0u32, false), move |(after_silence, silent), m, send| {
        if *silent {
            if matches!(
                m,
                MavMessage::MISSION_ITEM_INT(_) | MavMessage::MISSION_COUNT(_)
            ) {
                *after_silence += 1;
            }
            return;
        }
        match m {
            MavMessage::MISSION_COUNT(_) => send(&req(0)),
            MavMessage::MISSION_ITEM_INT(i) => {
                if i.seq + 1 == at {
                    match result {
                        Some(r) => send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                            target_system: 255,
                            target_component: 190,
                            mavtype: r,
                            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                            opaque_id: 0,
                        })),
                        None => *silent = true,
                    }
                } else {
                    send(&req(i.seq + 1));
                }
            }
            _ => {}
        }
    });
    (port, stop, th)
}

#[test]
fn every_mission_ack_error_is_a_rejection_naming_the_result() {
    let items = plan(Flavour::Px4, 20.0, 2);
    let mut seen = 0;
    for code in 1..=15u32 {
        let result = MavMissionResult::from_u32(code).unwrap();
        let (port, stop, th) = scripted_vehicle(3, Some(result));
        let mut link = connect(port, fast());
        link.discover(None, Duration::from_secs(3)).unwrap();
        let e = link
            .upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
            .unwrap_err();
        match &e {
            LinkError::MissionRejected { result: r, at, .. } => {
                assert_eq!(*r, result);
                assert_eq!(*at, Some(2), "{e}");
            }
            other => panic!("{result:?}: expected MissionRejected, got {other}"),
        }
        let name = format!("{result:?}");
        assert!(e.to_string().contains(&name), "{e}");
        stop.store(true, Ordering::Relaxed);
        th.join().unwrap();
        seen += 1;
    }
    assert_eq!(seen, 15);
}

#[test]
fn a_vehicle_that_falls_silent_mid_upload_is_a_timeout_not_success() {
    let items = plan(Flavour::Px4, 20.0, 2);
    let (port, stop, th) = scripted_vehicle(5, None);
    let mut link = connect(port, fast());
    link.discover(None, Duration::from_secs(3)).unwrap();
    let e = link
        .upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap_err();
    assert!(matches!(e, LinkError::Timeout { attempts: 3, .. }), "{e}");
    assert!(e.to_string().contains("after item 4"), "{e}");
    stop.store(true, Ordering::Relaxed);
    // Items are not resent unasked (the vehicle must re-request), except the final-ACK case.
    assert_eq!(th.join().unwrap().0, 0);
}

#[test]
fn a_link_that_dies_mid_upload_leaves_the_old_mission_active() {
    let old = plan(Flavour::Px4, 15.0, 0);
    let new = plan(Flavour::Px4, 30.0, 8);
    assert!(new.len() > 25, "{}", new.len());
    // Inbound frames until the cut: 1 heartbeat + REQUEST_MESSAGE + COUNT + the old items,
    // then COUNT and ~10 items of the new mission (a second heartbeat moves it by one).
    let n = old.len() as u64 + 3 + 12;
    let emu = Emu::start(
        Personality::Px4,
        |c| c.mission_retry_timeout_s = 0.1,
        |s| s.fault_in.cut_after = Some(n),
    );
    let mut link = connect(emu.port, fast());
    link.discover(None, Duration::from_secs(3)).unwrap();
    link.upload(&old, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap();
    let e = link
        .upload(&new, MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap_err();
    assert!(
        matches!(
            e,
            LinkError::Timeout { .. } | LinkError::MissionRejected { .. }
        ),
        "{e}"
    );
    // Let the vehicle's own retries run out (5 × 0.1 s) before stopping it.
    std::thread::sleep(Duration::from_millis(800));
    drop(link);
    let (sum, mission, _) = emu.finish();
    assert!(sum.fault_in.dropped > 0, "{:?}", sum.fault_in);
    assert!(same_mission(&mission, &old), "{} items", mission.len());
}
