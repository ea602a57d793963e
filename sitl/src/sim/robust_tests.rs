//! Property tests of the vehicle's receive path (issue 8): arbitrary bytes through the MAVLink
//! frame parser into [`Sim::handle`], corrupted valid frames, known message types with random
//! field values, out-of-range commands, mission transfers out of sequence and with counts 0 or
//! beyond capacity. The vehicle never panics, always answers a command addressed to it with
//! exactly one COMMAND_ACK for that command, and never ends with a partial mission stored.
use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavHeader, MavlinkVersion, Message};
use proptest::prelude::*;

use super::test_support::{command_long, item, mission_count, GCS};
use super::*;

/// Message ids the vehicle acts on (plus a few it ignores).
const HANDLED: [u32; 22] = [
    0, 11, 20, 21, 23, 37, 38, 39, 40, 41, 43, 44, 45, 47, 51, 73, 75, 76, 84, 86, 66, 256,
];

fn booted(p: Personality) -> Sim {
    let mut cfg = SimConfig::new(p);
    cfg.prearm_settle_s = 0.5;
    let mut sim = Sim::new(cfg);
    sim.step(1.0);
    sim
}

fn frame(msg: &MavMessage, seq: u8) -> Vec<u8> {
    let mut buf = Vec::new();
    let header = MavHeader {
        sequence: seq,
        ..GCS
    };
    mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, header, msg)
        .expect("in-memory write");
    buf
}

/// Feeds a byte stream through the same parser the server's connection uses, then into the
/// vehicle; returns every reply and the parsed messages.
fn feed_bytes(sim: &mut Sim, bytes: &[u8]) -> (Vec<MavMessage>, Vec<MavMessage>) {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    let (mut replies, mut parsed) = (Vec::new(), Vec::new());
    loop {
        match reader.read_any_message::<MavMessage>() {
            Ok((h, m)) => {
                replies.extend(sim.handle(&m, &h));
                parsed.push(m);
            }
            Err(mavlink::error::MessageReadError::Io(_)) => break, // end of the bytes
            Err(mavlink::error::MessageReadError::Parse(_)) => continue,
        }
    }
    (replies, parsed)
}

fn state_is_sane(sim: &Sim) -> bool {
    let s = &sim.quad().state;
    s.pos_ned_m
        .iter()
        .chain(s.vel_ned_m_s.iter())
        .all(|x| x.is_finite())
        && s.att.coords.iter().all(|x| x.is_finite())
}

/// The command invariant: a COMMAND_LONG / COMMAND_INT addressed to us gets exactly one
/// COMMAND_ACK for that command with a result from the protocol's set.
fn check_command_answer(
    sim: &Sim,
    msg: &MavMessage,
    replies: &[MavMessage],
) -> Result<(), TestCaseError> {
    let (command, ts) = match msg {
        MavMessage::COMMAND_LONG(d) => (d.command, d.target_system),
        MavMessage::COMMAND_INT(d) => (d.command, d.target_system),
        _ => return Ok(()),
    };
    let acks: Vec<_> = replies
        .iter()
        .filter_map(|m| match m {
            MavMessage::COMMAND_ACK(a) => Some(a),
            _ => None,
        })
        .collect();
    if ts != 0 && ts != sim.config().sysid {
        prop_assert!(acks.is_empty(), "a command for system {ts} was answered");
        return Ok(());
    }
    prop_assert_eq!(acks.len(), 1, "replies {:?}", replies);
    prop_assert_eq!(acks[0].command, command);
    Ok(())
}

fn personality() -> impl Strategy<Value = Personality> {
    prop_oneof![Just(Personality::Px4), Just(Personality::ArduPilot)]
}

/// A known message id with random payload bytes, decoded the way the parser decodes frames
/// (MAVLink 2 zero-extends short payloads); ids whose random fields do not decode (e.g. an
/// enum value out of range) are dropped as the parser would drop them.
fn random_known_message() -> impl Strategy<Value = Option<MavMessage>> {
    (
        prop_oneof![
            4 => proptest::sample::select(HANDLED.to_vec()),
            1 => 0u32..400,
        ],
        proptest::collection::vec(any::<u8>(), 0..255),
        any::<bool>(),
    )
        .prop_map(|(id, mut payload, to_us)| {
            let mut m = MavMessage::parse(MavlinkVersion::V2, id, &payload).ok()?;
            if to_us {
                // Make half of them addressed to the vehicle so they are not simply ignored.
                if let Some(ts) = m.target_system_id_mut() {
                    *ts = 1;
                }
            }
            payload.clear();
            Some(m)
        })
}

fn command_strategy() -> impl Strategy<Value = MavMessage> {
    use MavCmd::*;
    let cmds = vec![
        MAV_CMD_COMPONENT_ARM_DISARM,
        MAV_CMD_NAV_TAKEOFF,
        MAV_CMD_NAV_LAND,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        MAV_CMD_DO_SET_MODE,
        MAV_CMD_MISSION_START,
        MAV_CMD_DO_SET_MISSION_CURRENT,
        MAV_CMD_DO_CHANGE_SPEED,
        MAV_CMD_CONDITION_YAW,
        MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        MAV_CMD_DO_MOUNT_CONTROL,
        MAV_CMD_IMAGE_START_CAPTURE,
        MAV_CMD_IMAGE_STOP_CAPTURE,
        MAV_CMD_DO_DIGICAM_CONTROL,
        MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        MAV_CMD_REQUEST_MESSAGE,
        MAV_CMD_SET_MESSAGE_INTERVAL,
        MAV_CMD_GET_HOME_POSITION,
        MAV_CMD_DO_SET_SERVO,
        MAV_CMD_DO_REPOSITION,
        MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
    ];
    let param = prop_oneof![
        4 => -1000.0f32..1000.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-1.0f32),
        1 => any::<f32>(),
    ];
    (
        proptest::sample::select(cmds),
        proptest::array::uniform7(param),
        any::<u8>(),
        any::<bool>(),
    )
        .prop_map(|(command, p, confirmation, int)| {
            if int {
                MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                    param1: p[0],
                    param2: p[1],
                    param3: p[2],
                    param4: p[3],
                    x: p[4] as i32,
                    y: p[5] as i32,
                    z: p[6],
                    command,
                    target_system: 1,
                    target_component: 1,
                    frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    current: 0,
                    autocontinue: 0,
                })
            } else {
                command_long(command, p, confirmation)
            }
        })
}

/// One step of a hostile mission exchange.
#[derive(Debug, Clone)]
enum MissionOp {
    Count(u16, u8),
    Item(u16, u8, bool),
    Ack(u8),
    RequestList(u8),
    Request(u16, u8),
    Clear(u8),
    Wait(f64),
}

fn mission_type(t: u8) -> MavMissionType {
    match t % 4 {
        0 => MavMissionType::MAV_MISSION_TYPE_MISSION,
        1 => MavMissionType::MAV_MISSION_TYPE_FENCE,
        2 => MavMissionType::MAV_MISSION_TYPE_RALLY,
        _ => MavMissionType::MAV_MISSION_TYPE_ALL,
    }
}

fn mission_op() -> impl Strategy<Value = MissionOp> {
    prop_oneof![
        2 => (prop_oneof![Just(0u16), 1u16..6, Just(1001u16), Just(u16::MAX)], any::<u8>())
            .prop_map(|(n, t)| MissionOp::Count(n, t)),
        6 => (0u16..8, any::<u8>(), any::<bool>()).prop_map(|(s, t, ok)| MissionOp::Item(s, t, ok)),
        1 => any::<u8>().prop_map(MissionOp::Ack),
        1 => any::<u8>().prop_map(MissionOp::RequestList),
        1 => (0u16..8, any::<u8>()).prop_map(|(s, t)| MissionOp::Request(s, t)),
        1 => any::<u8>().prop_map(MissionOp::Clear),
        1 => (0.0f64..4.0).prop_map(MissionOp::Wait),
    ]
}

fn item_for(sim: &Sim, seq: u16, t: MavMissionType, valid: bool) -> MISSION_ITEM_INT_DATA {
    let g = sim
        .origin()
        .to_geo(&nalgebra::Vector3::new(f64::from(seq) * 5.0, 3.0, 0.0));
    let command = match (t, valid) {
        (MavMissionType::MAV_MISSION_TYPE_FENCE, true) => {
            MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
        }
        (MavMissionType::MAV_MISSION_TYPE_RALLY, true) => MavCmd::MAV_CMD_NAV_RALLY_POINT,
        (_, true) => MavCmd::MAV_CMD_NAV_WAYPOINT,
        (_, false) => MavCmd::MAV_CMD_DO_SET_SERVO,
    };
    MISSION_ITEM_INT_DATA {
        mission_type: t,
        ..item(
            seq,
            command,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            [50.0, 0.0, 0.0, 0.0],
            g.lat_deg_e7(),
            g.lon_deg_e7(),
            10.0,
        )
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(p in personality(), bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let mut sim = booted(p);
        // Random bytes rarely form a CRC-valid frame: this checks that the parser, and whatever
        // it lets through, never bring the vehicle down.
        let _ = feed_bytes(&mut sim, &bytes);
        sim.step(0.5);
        prop_assert!(state_is_sane(&sim));
    }

    #[test]
    fn corrupted_valid_frames_are_dropped_or_answered(
        p in personality(),
        cmd in command_strategy(),
        flips in proptest::collection::vec((any::<usize>(), 1u8..=255), 1..4),
        junk in proptest::collection::vec(any::<u8>(), 0..64),
    ) {
        let mut sim = booted(p);
        let good = frame(&cmd, 7);
        let mut bad = good.clone();
        for (pos, x) in &flips {
            let i = pos % bad.len();
            bad[i] ^= x;
        }
        // Junk, the corrupted frame, then the intact frame repeated: a corrupted length byte
        // may swallow up to one maximum-size frame (280 bytes) after it, but the parser must
        // resynchronise and the vehicle answer a later copy.
        let mut stream = junk.clone();
        stream.extend(&bad);
        for _ in 0..(280 / good.len() + 2) {
            stream.extend(&good);
        }
        let (replies, parsed) = feed_bytes(&mut sim, &stream);
        // Compared as frames: NaN parameters make `==` on messages useless.
        prop_assert!(
            parsed.iter().any(|m| frame(m, 7) == good),
            "the intact frame was lost after corruption"
        );
        let acks = replies.iter().filter(|m| matches!(m, MavMessage::COMMAND_ACK(_))).count();
        prop_assert!(acks >= 1);
        prop_assert!(state_is_sane(&sim));
    }

    #[test]
    fn known_messages_with_random_fields(p in personality(), msgs in proptest::collection::vec(random_known_message(), 1..40)) {
        let mut sim = booted(p);
        for m in msgs.into_iter().flatten() {
            let replies = sim.handle(&m, &GCS);
            check_command_answer(&sim, &m, &replies)?;
            sim.step(0.05);
            prop_assert!(state_is_sane(&sim));
        }
        sim.step(2.0);
        prop_assert!(state_is_sane(&sim));
    }

    #[test]
    fn out_of_range_commands_get_one_ack_each(p in personality(), cmds in proptest::collection::vec(command_strategy(), 1..30)) {
        let mut sim = booted(p);
        for (i, c) in cmds.iter().enumerate() {
            let h = MavHeader { sequence: i as u8, ..GCS };
            let replies = sim.handle(c, &h);
            check_command_answer(&sim, c, &replies)?;
            sim.step(0.1);
        }
        sim.step(5.0);
        prop_assert!(state_is_sane(&sim));
    }

    #[test]
    fn hostile_mission_transfers_never_leave_a_partial_list(p in personality(), ops in proptest::collection::vec(mission_op(), 1..60)) {
        let mut sim = booted(p);
        let types = [
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            MavMissionType::MAV_MISSION_TYPE_RALLY,
        ];
        // What each store may legally hold: lists completed by an ACCEPTED ack.
        let mut counts: Vec<u16> = types.iter().map(|t| sim.missions().store(*t).items.len() as u16).collect();
        let mut announced: Option<(MavMissionType, u16)> = None;
        for op in ops {
            let replies = match op {
                MissionOp::Count(n, t) => {
                    let t = mission_type(t);
                    announced = Some((t, n));
                    sim.handle(&mission_count(n, t), &GCS)
                }
                MissionOp::Item(seq, t, ok) => {
                    let t = mission_type(t);
                    let it = item_for(&sim, seq, t, ok);
                    sim.handle(&MavMessage::MISSION_ITEM_INT(it), &GCS)
                }
                MissionOp::Ack(t) => sim.handle(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                    target_system: 1, target_component: 1,
                    mavtype: MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    mission_type: mission_type(t), opaque_id: 0,
                }), &GCS),
                MissionOp::RequestList(t) => sim.handle(&MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                    target_system: 1, target_component: 1, mission_type: mission_type(t),
                }), &GCS),
                MissionOp::Request(s, t) => sim.handle(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq: s, target_system: 1, target_component: 1, mission_type: mission_type(t),
                }), &GCS),
                MissionOp::Clear(t) => sim.handle(&MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                    target_system: 1, target_component: 1, mission_type: mission_type(t),
                }), &GCS),
                MissionOp::Wait(s) => sim.step(s),
            };
            for r in &replies {
                match r {
                    MavMessage::MISSION_ACK(a) => {
                        match a.mavtype {
                            MavMissionResult::MAV_MISSION_ACCEPTED => {
                                if a.mission_type == MavMissionType::MAV_MISSION_TYPE_ALL {
                                    counts = vec![0, 0, 0];
                                } else if let Some(i) = types.iter().position(|t| *t == a.mission_type) {
                                    counts[i] = sim.missions().store(a.mission_type).items.len() as u16;
                                    // Accepted means complete: the stored list has the announced count.
                                    if let Some((t, n)) = announced {
                                        if t == a.mission_type && counts[i] != 0 {
                                            prop_assert_eq!(counts[i], n);
                                        }
                                    }
                                }
                            }
                            MavMissionResult::MAV_MISSION_NO_SPACE => {
                                prop_assert!(announced.is_some_and(|(_, n)| usize::from(n) > sim.config().mission_capacity));
                            }
                            _ => {}
                        }
                    }
                    MavMessage::MISSION_REQUEST_INT(_) | MavMessage::MISSION_REQUEST(_) | MavMessage::MISSION_COUNT(_)
                    | MavMessage::MISSION_ITEM_INT(_) | MavMessage::MISSION_ITEM(_) | MavMessage::MISSION_CURRENT(_)
                    | MavMessage::STATUSTEXT(_) => {}
                    _ => {}
                }
            }
            // No store ever changes except through an ACCEPTED ack.
            for (i, t) in types.iter().enumerate() {
                prop_assert_eq!(sim.missions().store(*t).items.len() as u16, counts[i], "{:?} changed without ACCEPTED", t);
            }
            prop_assert!(state_is_sane(&sim));
        }
    }
}

#[test]
fn unknown_command_and_bad_mode_answers() {
    for p in [Personality::Px4, Personality::ArduPilot] {
        let mut sim = booted(p);
        let long =
            |command, p1: f32, p2: f32| command_long(command, [p1, p2, 0.0, 0.0, 0.0, 0.0, 0.0], 0);
        let ack = |sim: &mut Sim, m: &MavMessage, seq: u8| {
            let h = MavHeader {
                sequence: seq,
                ..GCS
            };
            sim.handle(m, &h).into_iter().find_map(|r| match r {
                MavMessage::COMMAND_ACK(a) => Some(a.result),
                _ => None,
            })
        };
        use MavCmd::*;
        use MavResult::*;
        assert_eq!(
            ack(&mut sim, &long(MAV_CMD_DO_SET_SERVO, 1.0, 1500.0), 1),
            Some(MAV_RESULT_UNSUPPORTED)
        );
        assert_eq!(
            ack(&mut sim, &long(MAV_CMD_DO_SET_MODE, 1.0, 99.0), 2),
            Some(MAV_RESULT_UNSUPPORTED)
        );
        assert_eq!(
            ack(&mut sim, &long(MAV_CMD_MISSION_START, 0.0, 0.0), 3),
            Some(MAV_RESULT_DENIED)
        );
        assert_eq!(
            ack(
                &mut sim,
                &long(MAV_CMD_SET_MESSAGE_INTERVAL, 99999.0, 1e6),
                4
            ),
            Some(MAV_RESULT_UNSUPPORTED)
        );
        assert_eq!(
            ack(&mut sim, &long(MAV_CMD_REQUEST_MESSAGE, f32::NAN, 0.0), 5),
            Some(MAV_RESULT_DENIED)
        );
        // Takeoff while disarmed is refused (Copter: FAILED, like every refused take-off).
        let refused = match p {
            Personality::Px4 => MAV_RESULT_DENIED,
            Personality::ArduPilot => MAV_RESULT_FAILED,
        };
        assert_eq!(
            ack(&mut sim, &long(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0), 6),
            Some(refused)
        );
        // Count 0 clears and is accepted; a huge count is NO_SPACE.
        let count = |n| mission_count(n, MavMissionType::MAV_MISSION_TYPE_MISSION);
        let r = sim.handle(&count(0), &GCS);
        assert!(r.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)));
        let r = sim.handle(&count(u16::MAX), &GCS);
        assert!(r.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_NO_SPACE)));
        // An item with no transfer running is ignored; a request past the end is INVALID_SEQUENCE.
        let r = sim.handle(
            &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq: 500,
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            }),
            &GCS,
        );
        assert!(r.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_INVALID_SEQUENCE)));
    }
}
