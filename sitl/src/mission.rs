//! Mission, fence and rally stores and the vehicle side of the MAVLink mission protocol.
//!
//! Upload: the GCS sends MISSION_COUNT; the vehicle requests item after item (MISSION_REQUEST_INT,
//! or legacy MISSION_REQUEST for the ArduPilot personality) and ends with MISSION_ACK. The
//! vehicle re-requests the expected item after [`RETRY_TIMEOUT_S`] (link time) up to
//! [`MAX_RETRIES`] times, re-requests the expected item when an out-of-sequence one arrives,
//! and replaces the stored list only when the upload is complete: an error ACK (either
//! side's) ends the transfer and the old list stays. Every completed upload gets a new
//! `opaque_id`.
//!
//! Download: MISSION_REQUEST_LIST → MISSION_COUNT, then each MISSION_REQUEST_INT (answered
//! with MISSION_ITEM_INT) or MISSION_REQUEST (answered with the legacy MISSION_ITEM); the
//! GCS ends with MISSION_ACK. ArduPilot: seq 0 of the mission is home and is reported as the
//! current home position.
// The legacy MISSION_ITEM / MISSION_REQUEST and the *_INT frames are deprecated in the XML but
// real autopilots and GCSs still use them: emulating them is the point.
#![allow(deprecated)]
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavFrame, MavMessage, MavMissionResult, MavMissionType, MISSION_ACK_DATA,
    MISSION_COUNT_DATA, MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA, MISSION_REQUEST_DATA,
    MISSION_REQUEST_INT_DATA,
};

use crate::personality::Personality;

/// Time the vehicle waits for a requested item before requesting it again, seconds.
pub const RETRY_TIMEOUT_S: f64 = 1.5;
/// How often one item is re-requested before the upload is cancelled.
pub const MAX_RETRIES: u32 = 5;

/// One stored list (mission, fence or rally).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Store {
    /// The items, `seq` equal to their index.
    pub items: Vec<MISSION_ITEM_INT_DATA>,
    /// Identifier of this version of the list (changes with every completed upload or clear).
    pub opaque_id: u32,
}

/// A GCS endpoint (system id, component id).
pub type Peer = (u8, u8);

#[derive(Debug, Clone)]
struct Upload {
    mission_type: MavMissionType,
    count: u16,
    items: Vec<MISSION_ITEM_INT_DATA>,
    peer: Peer,
    last_request_s: f64,
    retries: u32,
}

/// What a completed exchange changed, for the mode machine and the log.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionEvent {
    /// A new list of this type was stored.
    Replaced(MavMissionType),
    /// The list(s) of this type were cleared.
    Cleared(MavMissionType),
    /// An upload ended without replacing the stored list.
    UploadFailed(MavMissionType, MavMissionResult),
}

/// The three stores and the transfer state.
#[derive(Debug, Clone)]
pub struct MissionServer {
    personality: Personality,
    capacity: usize,
    stores: [Store; 3],
    upload: Option<Upload>,
    next_opaque: u32,
    /// ArduPilot home item reported at seq 0 (lat/lon degE7, alt m AMSL).
    home: Option<(i32, i32, f32)>,
    /// Last completed upload (type, count, peer) to re-acknowledge a repeated final item.
    last_done: Option<(MavMissionType, u16, Peer)>,
    /// Re-request timeout, link seconds ([`RETRY_TIMEOUT_S`] unless set).
    retry_timeout_s: f64,
}

fn type_index(t: MavMissionType) -> usize {
    match t {
        MavMissionType::MAV_MISSION_TYPE_FENCE => 1,
        MavMissionType::MAV_MISSION_TYPE_RALLY => 2,
        _ => 0,
    }
}

/// Fence points PX4 stores (dataman `DM_KEY_FENCE_POINTS_MAX`).
pub const PX4_FENCE_POINTS_MAX: usize = 64;

/// The mission item `$m` as a `$ty` (MISSION_ITEM or MISSION_ITEM_INT): the
/// same fields, `x` and `y` through `$xy`.
macro_rules! item_as {
    ($ty:ident, $m:expr, $xy:expr) => {{
        let (m, xy) = ($m, $xy);
        $ty {
            param1: m.param1,
            param2: m.param2,
            param3: m.param3,
            param4: m.param4,
            x: xy(m.x),
            y: xy(m.y),
            z: m.z,
            seq: m.seq,
            command: m.command,
            target_system: m.target_system,
            target_component: m.target_component,
            frame: m.frame,
            current: m.current,
            autocontinue: m.autocontinue,
            mission_type: m.mission_type,
        }
    }};
}

/// Converts a legacy float MISSION_ITEM into the integer form (degrees → degE7 for global frames).
pub fn item_from_float(m: &MISSION_ITEM_DATA) -> MISSION_ITEM_INT_DATA {
    let global = is_global_frame(m.frame);
    let conv = |v: f32| {
        if global {
            (f64::from(v) * 1e7).round() as i32
        } else {
            (f64::from(v) * 1e4).round() as i32
        }
    };
    item_as!(MISSION_ITEM_INT_DATA, m, conv)
}

/// Converts a stored item into the legacy float MISSION_ITEM.
pub fn item_to_float(m: &MISSION_ITEM_INT_DATA) -> MISSION_ITEM_DATA {
    let global = is_global_frame(m.frame);
    let conv = |v: i32| {
        if global {
            (f64::from(v) * 1e-7) as f32
        } else {
            (f64::from(v) * 1e-4) as f32
        }
    };
    item_as!(MISSION_ITEM_DATA, m, conv)
}

/// Whether `x`/`y` of an item in this frame are latitude/longitude. The same list as
/// `scanplan::mavlink_out::mission::is_global_frame` (kept separate: the emulator does not
/// depend on the planner): GLOBAL, GLOBAL_RELATIVE_ALT, GLOBAL_TERRAIN_ALT and their _INT forms.
pub fn is_global_frame(f: MavFrame) -> bool {
    matches!(
        f,
        MavFrame::MAV_FRAME_GLOBAL
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MavFrame::MAV_FRAME_GLOBAL_INT
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT
            | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
    )
}

/// Whether the altitude `z` of an item in this frame is relative to the ground at home (else
/// AMSL). The emulated terrain is flat at home's altitude, so terrain-relative altitudes are
/// home-relative.
pub fn is_relative_frame(f: MavFrame) -> bool {
    matches!(
        f,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT
            | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
    )
}

/// The DO items the emulator runs between NAV items (speed, gimbal, camera):
/// no position, and they complete at once.
pub fn is_do_action(c: MavCmd) -> bool {
    use MavCmd::*;
    matches!(
        c,
        MAV_CMD_DO_CHANGE_SPEED
            | MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
            | MAV_CMD_DO_MOUNT_CONTROL
            | MAV_CMD_IMAGE_START_CAPTURE
            | MAV_CMD_IMAGE_STOP_CAPTURE
            | MAV_CMD_DO_DIGICAM_CONTROL
            | MAV_CMD_DO_SET_CAM_TRIGG_DIST
    )
}

/// Whether the personality's firmware accepts command `c` in a mission (in the frame it
/// takes it in: MAV_FRAME_MISSION for PX4 DO items, a global frame for navigation items).
pub fn mission_command_supported(p: Personality, c: MavCmd) -> bool {
    let probe = |frame| MISSION_ITEM_INT_DATA {
        command: c,
        frame,
        ..MISSION_ITEM_INT_DATA::DEFAULT
    };
    match p {
        Personality::ArduPilot => {
            crate::mission_rules::ardupilot_store(&probe(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT))
                .is_ok()
        }
        Personality::Px4 => {
            crate::mission_rules::px4_accept(&probe(MavFrame::MAV_FRAME_MISSION)).is_ok()
                || crate::mission_rules::px4_accept(&probe(
                    MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                ))
                .is_ok()
        }
    }
}

/// Whether `c` is a navigation item (it moves the vehicle or waits in place; everything
/// else is a DO / condition item): `AP_Mission::is_nav_cmd` (ids up to NAV_LAST, 95), the
/// same set for PX4.
pub fn is_nav_command(c: MavCmd) -> bool {
    (c as u32) <= 95
}

/// Checks an uploaded item the way the personality's firmware does and returns it as stored
/// (see [`crate::mission_rules`]), or the MISSION_ACK error.
fn validate(
    p: Personality,
    t: MavMissionType,
    item: &MISSION_ITEM_INT_DATA,
) -> Result<MISSION_ITEM_INT_DATA, MavMissionResult> {
    use MavCmd::*;
    let cmd_ok = match t {
        MavMissionType::MAV_MISSION_TYPE_FENCE => matches!(
            item.command,
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
                | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
                | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
                | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
                | MAV_CMD_NAV_FENCE_RETURN_POINT
        ),
        MavMissionType::MAV_MISSION_TYPE_RALLY => item.command == MAV_CMD_NAV_RALLY_POINT,
        _ => true,
    };
    if !cmd_ok {
        return Err(MavMissionResult::MAV_MISSION_UNSUPPORTED);
    }
    let mission = type_index(t) == 0;
    if mission && p == Personality::ArduPilot {
        // AP_Mission's own checks and storage format (seq 0 too: it is checked, then
        // replaced by home).
        return crate::mission_rules::ardupilot_store(item);
    }
    if mission {
        crate::mission_rules::px4_accept(item)?;
    }
    let positional = is_global_frame(item.frame)
        && (!mission || crate::mission_rules::ardupilot_has_location(item.command));
    if !(mission || is_global_frame(item.frame) || item.frame == MavFrame::MAV_FRAME_MISSION) {
        return Err(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME);
    }
    if positional {
        // The emulator needs a finite position to fly to (PX4 leaves this to its
        // feasibility check after the upload).
        let lat_ok = item.x.abs() <= 900_000_000;
        let lon_ok = item.y.abs() <= 1_800_000_000;
        if !lat_ok {
            return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM5_X);
        }
        if !lon_ok {
            return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y);
        }
        if !item.z.is_finite() {
            return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM7);
        }
    }
    let mut stored = item.clone();
    stored.target_system = 0;
    stored.target_component = 0;
    Ok(stored)
}

impl MissionServer {
    /// Empty stores holding at most `capacity` items each.
    pub fn new(personality: Personality, capacity: usize) -> Self {
        Self {
            personality,
            capacity,
            stores: Default::default(),
            upload: None,
            next_opaque: 1,
            home: None,
            last_done: None,
            retry_timeout_s: RETRY_TIMEOUT_S,
        }
    }

    /// Sets the re-request timeout (link seconds; the protocol default is [`RETRY_TIMEOUT_S`]).
    pub fn set_retry_timeout_s(&mut self, s: f64) {
        self.retry_timeout_s = s;
    }

    /// The stored list of `t`.
    pub fn store(&self, t: MavMissionType) -> &Store {
        &self.stores[type_index(t)]
    }

    /// The mission items (type MISSION).
    pub fn mission(&self) -> &[MISSION_ITEM_INT_DATA] {
        &self.stores[0].items
    }

    /// Whether an upload is in progress.
    pub fn uploading(&self) -> bool {
        self.upload.is_some()
    }

    /// Sets the home reported as ArduPilot seq 0 (lat/lon degE7, altitude m AMSL).
    pub fn set_home(&mut self, lat_e7: i32, lon_e7: i32, alt_m: f32) {
        self.home = Some((lat_e7, lon_e7, alt_m));
    }

    fn seq0_is_home(&self, t: MavMissionType) -> bool {
        self.personality == Personality::ArduPilot && type_index(t) == 0
    }

    fn fresh_opaque(&mut self) -> u32 {
        let id = self.next_opaque;
        self.next_opaque = self.next_opaque.wrapping_add(1).max(1);
        id
    }

    fn ack(peer: Peer, t: MavMissionType, r: MavMissionResult, opaque_id: u32) -> MavMessage {
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: peer.0,
            target_component: peer.1,
            mavtype: r,
            mission_type: t,
            opaque_id,
        })
    }

    fn request(&self, peer: Peer, t: MavMissionType, seq: u16) -> MavMessage {
        if self.personality == Personality::ArduPilot {
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                seq,
                target_system: peer.0,
                target_component: peer.1,
                mission_type: t,
            })
        } else {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: peer.0,
                target_component: peer.1,
                mission_type: t,
            })
        }
    }

    /// MISSION_COUNT from `peer` at link time `now_s`.
    pub fn on_count(
        &mut self,
        d: &MISSION_COUNT_DATA,
        peer: Peer,
        now_s: f64,
    ) -> (Vec<MavMessage>, Option<MissionEvent>) {
        let t = d.mission_type;
        // A new COUNT ends whatever came before: a repeated final item of an earlier upload
        // must not be re-acknowledged as ACCEPTED after it (found by the property tests).
        self.last_done = None;
        if t == MavMissionType::MAV_MISSION_TYPE_ALL {
            let ack = Self::ack(peer, t, MavMissionResult::MAV_MISSION_UNSUPPORTED, 0);
            return (vec![ack], None);
        }
        if let Some(u) = &self.upload {
            if u.peer == peer && u.mission_type == t && u.count == d.count && u.items.is_empty() {
                // The GCS resent COUNT because our first request got lost: request again.
                let req = self.request(peer, t, 0);
                if let Some(u) = &mut self.upload {
                    u.last_request_s = now_s;
                }
                return (vec![req], None);
            }
        }
        // PX4's dataman holds 64 fence points (DM_KEY_FENCE_POINTS_MAX).
        let capacity = match (self.personality, t) {
            (Personality::Px4, MavMissionType::MAV_MISSION_TYPE_FENCE) => {
                self.capacity.min(PX4_FENCE_POINTS_MAX)
            }
            _ => self.capacity,
        };
        if usize::from(d.count) > capacity {
            self.upload = None;
            let ack = Self::ack(peer, t, MavMissionResult::MAV_MISSION_NO_SPACE, 0);
            return (
                vec![ack],
                Some(MissionEvent::UploadFailed(
                    t,
                    MavMissionResult::MAV_MISSION_NO_SPACE,
                )),
            );
        }
        if d.count == 0 {
            self.upload = None;
            let id = self.fresh_opaque();
            let s = &mut self.stores[type_index(t)];
            s.items.clear();
            s.opaque_id = id;
            let ack = Self::ack(peer, t, MavMissionResult::MAV_MISSION_ACCEPTED, id);
            return (vec![ack], Some(MissionEvent::Cleared(t)));
        }
        self.upload = Some(Upload {
            mission_type: t,
            count: d.count,
            items: Vec::with_capacity(usize::from(d.count)),
            peer,
            last_request_s: now_s,
            retries: 0,
        });
        self.last_done = None;
        (vec![self.request(peer, t, 0)], None)
    }

    /// MISSION_ITEM_INT (or a converted MISSION_ITEM) from `peer`.
    pub fn on_item(
        &mut self,
        item: &MISSION_ITEM_INT_DATA,
        peer: Peer,
        now_s: f64,
    ) -> (Vec<MavMessage>, Option<MissionEvent>) {
        let personality = self.personality;
        let Some(u) = &mut self.upload else {
            // The final ACK may have been lost and the GCS repeats the last item: ack again.
            if let Some((t, count, p)) = self.last_done {
                if p == peer && item.mission_type == t && item.seq + 1 == count {
                    let id = self.stores[type_index(t)].opaque_id;
                    return (
                        vec![Self::ack(
                            peer,
                            t,
                            MavMissionResult::MAV_MISSION_ACCEPTED,
                            id,
                        )],
                        None,
                    );
                }
            }
            return (vec![], None);
        };
        if u.peer != peer {
            // Another GCS talks while an upload is running: refuse it, keep the transfer.
            let ack = Self::ack(
                peer,
                item.mission_type,
                MavMissionResult::MAV_MISSION_DENIED,
                0,
            );
            return (vec![ack], None);
        }
        let t = u.mission_type;
        if item.mission_type != t {
            let ack = Self::ack(peer, t, MavMissionResult::MAV_MISSION_INVALID, 0);
            self.upload = None;
            return (
                vec![ack],
                Some(MissionEvent::UploadFailed(
                    t,
                    MavMissionResult::MAV_MISSION_INVALID,
                )),
            );
        }
        let expected = u.items.len() as u16;
        if item.seq != expected {
            // Duplicate or skipped item: ask (again) for the one we need.
            u.last_request_s = now_s;
            let req = self.request(peer, t, expected);
            return (vec![req], None);
        }
        let stored = match validate(personality, t, item) {
            Ok(s) => s,
            Err(r) => {
                self.upload = None;
                return (
                    vec![Self::ack(peer, t, r, 0)],
                    Some(MissionEvent::UploadFailed(t, r)),
                );
            }
        };
        u.items.push(stored);
        u.retries = 0;
        u.last_request_s = now_s;
        if u.items.len() == usize::from(u.count) {
            // Complete: only now does the new list replace the old one.
            let Some(u) = self.upload.take() else {
                unreachable!("upload checked above")
            };
            if t == MavMissionType::MAV_MISSION_TYPE_FENCE {
                if let Err(r) = crate::fence::validate_list(&u.items) {
                    return (
                        vec![Self::ack(peer, t, r, 0)],
                        Some(MissionEvent::UploadFailed(t, r)),
                    );
                }
            }
            let id = self.fresh_opaque();
            let s = &mut self.stores[type_index(t)];
            s.items = u.items;
            for (i, it) in s.items.iter_mut().enumerate() {
                it.current = u8::from(i == 0);
            }
            s.opaque_id = id;
            self.last_done = Some((t, u.count, peer));
            let ack = Self::ack(peer, t, MavMissionResult::MAV_MISSION_ACCEPTED, id);
            return (vec![ack], Some(MissionEvent::Replaced(t)));
        }
        let next = u.items.len() as u16;
        (vec![self.request(peer, t, next)], None)
    }

    /// MISSION_ACK from the GCS: during an upload an error ACK cancels it (old list stays);
    /// otherwise it ends a download and needs no answer. An ACCEPTED during an upload is a
    /// late (delayed, reordered or duplicated) end of an earlier download: ignored.
    pub fn on_ack(&mut self, d: &MISSION_ACK_DATA, peer: Peer) -> Option<MissionEvent> {
        match &self.upload {
            Some(u)
                if u.peer == peer
                    && u.mission_type == d.mission_type
                    && d.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED =>
            {
                let t = u.mission_type;
                self.upload = None;
                Some(MissionEvent::UploadFailed(t, d.mavtype))
            }
            _ => None,
        }
    }

    /// Re-requests the expected item when the GCS has been silent for [`RETRY_TIMEOUT_S`];
    /// cancels the upload after [`MAX_RETRIES`].
    pub fn tick(&mut self, now_s: f64) -> (Vec<MavMessage>, Option<MissionEvent>) {
        let Some(u) = &mut self.upload else {
            return (vec![], None);
        };
        if now_s - u.last_request_s < self.retry_timeout_s {
            return (vec![], None);
        }
        let (peer, t) = (u.peer, u.mission_type);
        if u.retries >= MAX_RETRIES {
            self.upload = None;
            let r = MavMissionResult::MAV_MISSION_OPERATION_CANCELLED;
            return (
                vec![Self::ack(peer, t, r, 0)],
                Some(MissionEvent::UploadFailed(t, r)),
            );
        }
        u.retries += 1;
        u.last_request_s = now_s;
        let seq = u.items.len() as u16;
        (vec![self.request(peer, t, seq)], None)
    }

    /// Number of items reported for `t` (ArduPilot always has home at seq 0).
    pub fn count(&self, t: MavMissionType) -> u16 {
        let n = self.stores[type_index(t)].items.len();
        let n = if self.seq0_is_home(t) { n.max(1) } else { n };
        n as u16
    }

    /// MISSION_REQUEST_LIST: the count (and the list's opaque id).
    pub fn on_request_list(&self, t: MavMissionType, peer: Peer) -> Vec<MavMessage> {
        vec![MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: self.count(t),
            target_system: peer.0,
            target_component: peer.1,
            mission_type: t,
            opaque_id: self.stores[type_index(t)].opaque_id,
        })]
    }

    /// The item `seq` of `t` as MISSION_REQUEST_INT downloads it (ArduPilot seq 0 = current
    /// home; PX4 global items in the _INT frames).
    pub fn download_item(&self, t: MavMissionType, seq: u16) -> Option<MISSION_ITEM_INT_DATA> {
        self.download_item_as(t, seq, true)
    }

    fn download_item_as(
        &self,
        t: MavMissionType,
        seq: u16,
        int: bool,
    ) -> Option<MISSION_ITEM_INT_DATA> {
        if seq >= self.count(t) {
            return None;
        }
        let stored = self.stores[type_index(t)]
            .items
            .get(usize::from(seq))
            .cloned();
        if self.seq0_is_home(t) && seq == 0 {
            let (lat, lon, alt) = self.home.unwrap_or((0, 0, 0.0));
            return Some(MISSION_ITEM_INT_DATA {
                x: lat,
                y: lon,
                z: alt,
                seq: 0,
                command: MavCmd::MAV_CMD_NAV_WAYPOINT,
                frame: MavFrame::MAV_FRAME_GLOBAL,
                current: 0,
                autocontinue: 1,
                mission_type: t,
                ..MISSION_ITEM_INT_DATA::DEFAULT
            });
        }
        match self.personality {
            // Fence and rally points are stored without autocontinue (dataman's
            // mission_fence_point_s / mission_safe_point_s).
            Personality::Px4 if t != MavMissionType::MAV_MISSION_TYPE_MISSION => {
                stored.map(|s| MISSION_ITEM_INT_DATA {
                    autocontinue: 0,
                    ..crate::mission_rules::px4_download(&s, int)
                })
            }
            Personality::Px4 => stored.map(|s| crate::mission_rules::px4_download(&s, int)),
            // AC_PolyFence keeps a fence point's command, vertex count / radius and
            // position; MissionItemProtocol_Fence returns it in frame 0 with
            // autocontinue 0.
            Personality::ArduPilot if t == MavMissionType::MAV_MISSION_TYPE_FENCE => {
                stored.map(|s| MISSION_ITEM_INT_DATA {
                    param2: 0.0,
                    param3: 0.0,
                    param4: 0.0,
                    z: 0.0,
                    frame: MavFrame::MAV_FRAME_GLOBAL,
                    autocontinue: 0,
                    ..s
                })
            }
            Personality::ArduPilot => stored,
        }
    }

    /// MISSION_REQUEST_INT (`int = true`) or MISSION_REQUEST for item `seq`.
    pub fn on_request(
        &self,
        t: MavMissionType,
        seq: u16,
        int: bool,
        peer: Peer,
    ) -> Vec<MavMessage> {
        if let Some(u) = &self.upload {
            if u.peer == peer && u.mission_type == t {
                // A request from the GCS during its own upload makes no sense; ignore.
                return vec![];
            }
        }
        match self.download_item_as(t, seq, int) {
            None => vec![Self::ack(
                peer,
                t,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                0,
            )],
            Some(mut item) => {
                item.target_system = peer.0;
                item.target_component = peer.1;
                item.mission_type = t;
                if int {
                    vec![MavMessage::MISSION_ITEM_INT(item)]
                } else {
                    let m = MavMessage::MISSION_ITEM(item_to_float(&item));
                    vec![m]
                }
            }
        }
    }

    /// MISSION_CLEAR_ALL for `t` (ALL clears the three stores).
    pub fn on_clear_all(
        &mut self,
        t: MavMissionType,
        peer: Peer,
    ) -> (Vec<MavMessage>, MissionEvent) {
        let idx: &[usize] = if t == MavMissionType::MAV_MISSION_TYPE_ALL {
            &[0, 1, 2]
        } else {
            match type_index(t) {
                0 => &[0],
                1 => &[1],
                _ => &[2],
            }
        };
        for &i in idx {
            let id = self.fresh_opaque();
            self.stores[i].items.clear();
            self.stores[i].opaque_id = id;
        }
        if self
            .upload
            .as_ref()
            .is_some_and(|u| t == MavMissionType::MAV_MISSION_TYPE_ALL || u.mission_type == t)
        {
            self.upload = None;
        }
        let id = self.stores[type_index(t)].opaque_id;
        (
            vec![Self::ack(
                peer,
                t,
                MavMissionResult::MAV_MISSION_ACCEPTED,
                id,
            )],
            MissionEvent::Cleared(t),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GCS: Peer = (255, 190);

    fn wp(seq: u16, lat: i32) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            seq,
            x: lat,
            y: -1_223_080_000,
            z: 20.0,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            autocontinue: 1,
            target_system: 1,
            target_component: 1,
            ..MISSION_ITEM_INT_DATA::DEFAULT
        }
    }

    fn count(n: u16) -> MISSION_COUNT_DATA {
        MISSION_COUNT_DATA {
            count: n,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        }
    }

    fn requested(m: &[MavMessage]) -> Option<u16> {
        match m {
            [MavMessage::MISSION_REQUEST_INT(r)] => Some(r.seq),
            [MavMessage::MISSION_REQUEST(r)] => Some(r.seq),
            _ => None,
        }
    }

    fn upload(s: &mut MissionServer, items: &[MISSION_ITEM_INT_DATA]) -> u32 {
        let (out, _) = s.on_count(&count(items.len() as u16), GCS, 0.0);
        assert_eq!(requested(&out), Some(0));
        let mut last = vec![];
        for it in items {
            last = s.on_item(it, GCS, 0.1).0;
        }
        match last.as_slice() {
            [MavMessage::MISSION_ACK(a)] => {
                assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_ACCEPTED);
                a.opaque_id
            }
            other => panic!("expected ACK, got {other:?}"),
        }
    }

    #[test]
    fn upload_then_download_round_trips_and_changes_opaque_id() {
        let mut s = MissionServer::new(Personality::Px4, 100);
        let items: Vec<_> = (0..3).map(|i| wp(i, 476_550_000 + i32::from(i))).collect();
        let id1 = upload(&mut s, &items);
        let id2 = upload(&mut s, &items);
        assert_ne!(id1, id2);
        let t = MavMissionType::MAV_MISSION_TYPE_MISSION;
        assert_eq!(s.count(t), 3);
        for i in 0..3 {
            let out = s.on_request(t, i, true, GCS);
            let [MavMessage::MISSION_ITEM_INT(it)] = out.as_slice() else {
                panic!("{out:?}")
            };
            assert_eq!((it.seq, it.x, it.z), (i, items[usize::from(i)].x, 20.0));
            assert_eq!(it.target_system, GCS.0);
        }
        let out = s.on_request(t, 3, true, GCS);
        assert!(matches!(out.as_slice(), [MavMessage::MISSION_ACK(a)]
            if a.mavtype == MavMissionResult::MAV_MISSION_INVALID_SEQUENCE));
    }

    #[test]
    fn re_requests_on_timeout_and_out_of_sequence_then_gives_up() {
        let mut s = MissionServer::new(Personality::Px4, 100);
        s.on_count(&count(2), GCS, 0.0);
        assert!(s.tick(1.0).0.is_empty());
        assert_eq!(requested(&s.tick(1.6).0), Some(0));
        // Item 1 before item 0: ask for 0 again.
        assert_eq!(requested(&s.on_item(&wp(1, 1), GCS, 1.7).0), Some(0));
        assert_eq!(requested(&s.on_item(&wp(0, 1), GCS, 1.8).0), Some(1));
        let mut t = 1.8;
        for _ in 0..MAX_RETRIES {
            t += 1.6;
            assert_eq!(requested(&s.tick(t).0), Some(1));
        }
        t += 1.6;
        let (out, ev) = s.tick(t);
        assert!(matches!(out.as_slice(), [MavMessage::MISSION_ACK(a)]
            if a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED));
        assert!(matches!(ev, Some(MissionEvent::UploadFailed(..))));
        assert!(s.mission().is_empty());
    }

    #[test]
    fn failed_upload_keeps_the_old_mission() {
        let mut s = MissionServer::new(Personality::Px4, 100);
        let old: Vec<_> = (0..2).map(|i| wp(i, 7)).collect();
        upload(&mut s, &old);
        // GCS cancels mid-upload.
        s.on_count(&count(3), GCS, 0.0);
        s.on_item(&wp(0, 9), GCS, 0.0);
        let ack = MISSION_ACK_DATA {
            mavtype: MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            ..MISSION_ACK_DATA::DEFAULT
        };
        assert!(s.on_ack(&ack, GCS).is_some());
        assert_eq!(
            s.mission(),
            old.iter()
                .map(|i| MISSION_ITEM_INT_DATA {
                    target_system: 0,
                    target_component: 0,
                    current: u8::from(i.seq == 0),
                    ..i.clone()
                })
                .collect::<Vec<_>>()
                .as_slice()
        );
        // Vehicle rejects an item (unsupported frame) mid-upload.
        s.on_count(&count(3), GCS, 0.0);
        s.on_item(&wp(0, 9), GCS, 0.0);
        let bad = MISSION_ITEM_INT_DATA {
            frame: MavFrame::MAV_FRAME_BODY_FRD,
            ..wp(1, 9)
        };
        let (out, _) = s.on_item(&bad, GCS, 0.0);
        assert!(matches!(out.as_slice(), [MavMessage::MISSION_ACK(a)]
            if a.mavtype == MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME));
        assert_eq!(s.mission().len(), 2);
        assert_eq!(s.mission()[0].x, 7);
    }

    #[test]
    fn terrain_frames_are_global_like_the_planner_says() {
        use MavFrame::*;
        for f in [
            MAV_FRAME_GLOBAL,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            MAV_FRAME_GLOBAL_INT,
            MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MAV_FRAME_GLOBAL_TERRAIN_ALT,
            MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        ] {
            assert!(is_global_frame(f), "{f:?}");
        }
        for f in [MAV_FRAME_MISSION, MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_FRD] {
            assert!(!is_global_frame(f), "{f:?}");
        }
        // A terrain-frame waypoint is accepted at upload and its lat/lon survive the legacy
        // float conversion as degrees (not as local metres).
        // (ArduPilot keeps terrain frames; PX4 refuses them.)
        let mut s = MissionServer::new(Personality::ArduPilot, 10);
        let it = MISSION_ITEM_INT_DATA {
            frame: MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
            ..wp(0, 476_551_234)
        };
        upload(&mut s, std::slice::from_ref(&it));
        let f = item_to_float(&s.mission()[0]);
        assert!((f64::from(f.x) - 47.655_123_4).abs() < 1e-5, "{}", f.x);
        assert!((item_from_float(&f).y + 1_223_080_000).abs() < 100);
        assert!(is_relative_frame(MAV_FRAME_GLOBAL_TERRAIN_ALT));
    }

    #[test]
    fn px4_holds_64_fence_points_without_autocontinue() {
        let mut s = MissionServer::new(Personality::Px4, 1000);
        let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
        let (out, _) = s.on_count(
            &MISSION_COUNT_DATA {
                count: 65,
                mission_type: fence,
                ..count(65)
            },
            (255, 190),
            0.0,
        );
        assert!(out.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a)
            if a.mavtype == MavMissionResult::MAV_MISSION_NO_SPACE)));
        let v = MISSION_ITEM_INT_DATA {
            command: MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            param1: 100.0,
            autocontinue: 1,
            mission_type: fence,
            ..wp(0, 476_550_000)
        };
        s.stores[type_index(fence)].items = vec![v];
        let got = s.download_item(fence, 0).unwrap();
        assert_eq!(got.autocontinue, 0);
        assert_eq!(got.frame, MavFrame::MAV_FRAME_GLOBAL_INT);
        assert_eq!(got.param1, 100.0);
    }

    #[test]
    fn capacity_and_personality_rules() {
        let mut s = MissionServer::new(Personality::Px4, 2);
        let (out, _) = s.on_count(&count(3), GCS, 0.0);
        assert!(matches!(out.as_slice(), [MavMessage::MISSION_ACK(a)]
            if a.mavtype == MavMissionResult::MAV_MISSION_NO_SPACE));
        // PX4 has no CONDITION_YAW in missions.
        s.on_count(&count(1), GCS, 0.0);
        let cy = MISSION_ITEM_INT_DATA {
            command: MavCmd::MAV_CMD_CONDITION_YAW,
            frame: MavFrame::MAV_FRAME_MISSION,
            ..wp(0, 0)
        };
        let (out, _) = s.on_item(&cy, GCS, 0.0);
        assert!(matches!(out.as_slice(), [MavMessage::MISSION_ACK(a)]
            if a.mavtype == MavMissionResult::MAV_MISSION_UNSUPPORTED));
        // ArduPilot: legacy requests, home at seq 0, CONDITION_YAW accepted.
        let mut a = MissionServer::new(Personality::ArduPilot, 10);
        a.set_home(476_550_000, -1_223_080_000, 30.0);
        let t = MavMissionType::MAV_MISSION_TYPE_MISSION;
        assert_eq!(a.count(t), 1);
        let (out, _) = a.on_count(&count(2), GCS, 0.0);
        let legacy = matches!(out.as_slice(), [MavMessage::MISSION_REQUEST(_)]);
        assert!(legacy);
        a.on_item(&wp(0, 0), GCS, 0.0);
        let (out, _) = a.on_item(&MISSION_ITEM_INT_DATA { seq: 1, ..cy }, GCS, 0.0);
        assert!(matches!(out.as_slice(), [MavMessage::MISSION_ACK(a)]
            if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED));
        let home = a.download_item(t, 0).unwrap();
        assert_eq!((home.x, home.z), (476_550_000, 30.0));
        // Legacy download answers with float MISSION_ITEM in degrees.
        let out = a.on_request(t, 0, false, GCS);
        let [MavMessage::MISSION_ITEM(f)] = out.as_slice() else {
            panic!("{out:?}")
        };
        assert!((f.x - 47.655).abs() < 1e-4);
    }
}
