//! The ground-station side of the MAVLink mission protocol, for the mission,
//! fence and rally lists.
//!
//! Upload: MISSION_COUNT; each MISSION_REQUEST_INT or legacy MISSION_REQUEST
//! is answered with MISSION_ITEM_INT; the vehicle's MISSION_ACK ends it. If no
//! request arrives within the timeout, COUNT is resent (only while nothing has
//! been requested yet; other items are never resent unasked — the vehicle
//! re-requests — except the last one while its MISSION_ACK is overdue, which
//! a vehicle answers with the ACK again), at most `retries` times. Only MISSION_ACK ACCEPTED after the
//! last item was requested is success; any other ACK result, a premature
//! ACCEPTED or silence is an error (and the vehicle keeps its old list).
//!
//! Download: MISSION_REQUEST_LIST → MISSION_COUNT; MISSION_REQUEST_INT per
//! item (retried) → MISSION_ITEM_INT (a legacy MISSION_ITEM is converted);
//! the GCS ends with MISSION_ACK ACCEPTED.

#![allow(deprecated)] // MISSION_REQUEST / MISSION_ITEM / MISSION_SET_CURRENT: still what autopilots send.

use std::time::Instant;

use mavlink::dialects::ardupilotmega::{
    MavMessage, MavMissionResult, MavMissionType, MISSION_ACK_DATA, MISSION_CLEAR_ALL_DATA,
    MISSION_COUNT_DATA, MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA, MISSION_REQUEST_INT_DATA,
    MISSION_REQUEST_LIST_DATA, MISSION_SET_CURRENT_DATA,
};

use super::{Link, LinkError};
use crate::mavlink_out::mission::MissionItem;
use crate::mavlink_out::Flavour;

/// What an upload did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UploadReport {
    /// Items sent (count).
    pub items: u16,
    /// MISSION_ITEM_INT frames sent (more than `items` if the vehicle re-requested).
    pub frames_sent: u32,
    /// Requests that came as legacy MISSION_REQUEST.
    pub legacy_requests: u32,
    /// Times MISSION_COUNT was resent.
    pub count_resends: u32,
    /// Wall time, seconds.
    pub elapsed_s: f64,
}

/// A legacy float MISSION_ITEM as MISSION_ITEM_INT (degrees → degE7 in global frames).
pub fn item_from_float(m: &MISSION_ITEM_DATA) -> MISSION_ITEM_INT_DATA {
    let conv = |v: f32| {
        // MISSION_ITEM_INT: degE7 in global frames, metres × 1e4 in local ones.
        if crate::mavlink_out::mission::is_global_frame(m.frame) {
            (f64::from(v) * 1e7).round() as i32
        } else {
            (f64::from(v) * 1e4).round() as i32
        }
    };
    MISSION_ITEM_INT_DATA {
        param1: m.param1,
        param2: m.param2,
        param3: m.param3,
        param4: m.param4,
        x: conv(m.x),
        y: conv(m.y),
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
}

impl Link {
    /// Uploads `items` (seq = index) as list `mission_type`.
    pub fn upload(
        &mut self,
        items: &[MissionItem],
        mission_type: MavMissionType,
    ) -> Result<UploadReport, LinkError> {
        let target = self.target()?;
        let n = u16::try_from(items.len()).map_err(|_| {
            LinkError::Invalid(format!(
                "{} items: MISSION_COUNT.count holds at most 65535",
                items.len()
            ))
        })?;
        let t0 = Instant::now();
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        self.drain()?;
        let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: target.0,
            target_component: target.1,
            mission_type,
            opaque_id: 0,
        });
        self.send(&count)?;
        let mut report = UploadReport {
            items: n,
            frames_sent: 0,
            legacy_requests: 0,
            count_resends: 0,
            elapsed_s: 0.0,
        };
        let mut requested_any = false;
        let mut last_requested: Option<u16> = None;
        let mut highest: Option<u16> = None;
        let mut silent = 0u32;
        enum Ev {
            Req(u16, bool),
            Ack(MavMissionResult),
        }
        loop {
            let ev = self.recv_until(timeout, |_, m| match m {
                MavMessage::MISSION_REQUEST_INT(r) if r.mission_type == mission_type => {
                    Some(Ev::Req(r.seq, false))
                }
                MavMessage::MISSION_REQUEST(r) if r.mission_type == mission_type => {
                    Some(Ev::Req(r.seq, true))
                }
                MavMessage::MISSION_ACK(a) if a.mission_type == mission_type => {
                    Some(Ev::Ack(a.mavtype))
                }
                _ => None,
            })?;
            match ev {
                None => {
                    silent += 1;
                    if silent > retries {
                        // Tell the vehicle we gave up, so it does not wait for us either.
                        let _ = self.send(&ack(
                            target,
                            mission_type,
                            MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                        ));
                        return Err(LinkError::Timeout {
                            what: match last_requested {
                                None => format!("{mission_type:?} upload: MISSION_REQUEST(_INT) for item 0 of {n} after MISSION_COUNT"),
                                Some(s) => format!("{mission_type:?} upload: next MISSION_REQUEST(_INT) or MISSION_ACK after item {s} of {n}"),
                            },
                            attempts: silent,
                            timeout_ms: timeout.as_millis() as u64,
                        });
                    }
                    if !requested_any {
                        self.send(&count)?;
                        report.count_resends += 1;
                    } else if n > 0 && highest == Some(n - 1) {
                        // All items sent but no MISSION_ACK: it may have been lost. The
                        // vehicle answers a repeated last item with the ACK again.
                        let body =
                            items[usize::from(n - 1)].to_mavlink(n - 1, target, mission_type);
                        self.send(&MavMessage::MISSION_ITEM_INT(body))?;
                        report.frames_sent += 1;
                    }
                }
                Some(Ev::Req(seq, legacy)) => {
                    silent = 0;
                    requested_any = true;
                    if seq >= n {
                        let _ = self.send(&ack(
                            target,
                            mission_type,
                            MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                        ));
                        return Err(LinkError::MissionProtocol {
                            mission_type,
                            operation: "upload",
                            reason: format!("vehicle requested item {seq} of a {n}-item list"),
                        });
                    }
                    if legacy {
                        report.legacy_requests += 1;
                    }
                    last_requested = Some(seq);
                    highest = Some(highest.map_or(seq, |h| h.max(seq)));
                    let body = items[usize::from(seq)].to_mavlink(seq, target, mission_type);
                    self.send(&MavMessage::MISSION_ITEM_INT(body))?;
                    report.frames_sent += 1;
                }
                Some(Ev::Ack(MavMissionResult::MAV_MISSION_ACCEPTED))
                    if !requested_any && n > 0 =>
                {
                    // Before any request this can only be a late duplicate of an earlier
                    // exchange's ACK: ignore it (a vehicle that never requests times out).
                }
                Some(Ev::Ack(MavMissionResult::MAV_MISSION_ACCEPTED)) => {
                    if n > 0 && highest != Some(n - 1) {
                        return Err(LinkError::MissionProtocol {
                            mission_type,
                            operation: "upload",
                            reason: format!(
                                "MISSION_ACK ACCEPTED after only {} of {n} items were requested: not a complete upload",
                                highest.map_or(0, |h| u32::from(h) + 1)
                            ),
                        });
                    }
                    report.elapsed_s = t0.elapsed().as_secs_f64();
                    return Ok(report);
                }
                Some(Ev::Ack(result)) => {
                    return Err(LinkError::MissionRejected {
                        mission_type,
                        operation: "upload",
                        result,
                        at: last_requested,
                    })
                }
            }
        }
    }

    /// Downloads list `mission_type` (items in seq order).
    pub fn download(
        &mut self,
        mission_type: MavMissionType,
    ) -> Result<Vec<MissionItem>, LinkError> {
        let target = self.target()?;
        self.drain()?;
        let list = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: target.0,
            target_component: target.1,
            mission_type,
        });
        let n = self.download_step(
            &list,
            mission_type,
            None,
            format!("{mission_type:?} download: MISSION_COUNT after MISSION_REQUEST_LIST"),
            |m| match m {
                MavMessage::MISSION_COUNT(c) if c.mission_type == mission_type => Some(c.count),
                _ => None,
            },
        )?;
        let mut items = Vec::with_capacity(usize::from(n));
        for seq in 0..n {
            let req = MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: target.0,
                target_component: target.1,
                mission_type,
            });
            let i = self.download_step(
                &req,
                mission_type,
                Some(seq),
                format!("{mission_type:?} download: MISSION_ITEM_INT {seq} of {n}"),
                |m| match m {
                    MavMessage::MISSION_ITEM_INT(i)
                        if i.mission_type == mission_type && i.seq == seq =>
                    {
                        Some(i.clone())
                    }
                    MavMessage::MISSION_ITEM(i)
                        if i.mission_type == mission_type && i.seq == seq =>
                    {
                        Some(item_from_float(i))
                    }
                    _ => None,
                },
            )?;
            items.push(MissionItem::from_mavlink(&i));
        }
        self.send(&ack(
            target,
            mission_type,
            MavMissionResult::MAV_MISSION_ACCEPTED,
        ))?;
        Ok(items)
    }

    /// One request of a download: sends `req` (again after each silent
    /// timeout, at most `retries` + 1 times) until `answer` picks the reply.
    /// A MISSION_ACK of the list that is not ACCEPTED ends the transfer
    /// (`MissionRejected` at item `at`); an ACCEPTED is a late duplicate of an
    /// earlier exchange's ACK. Silence is a timeout awaiting `what`.
    fn download_step<T>(
        &mut self,
        req: &MavMessage,
        mission_type: MavMissionType,
        at: Option<u16>,
        what: String,
        mut answer: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Result<T, LinkError> {
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        for _ in 0..=retries {
            self.send(req)?;
            let got = self.recv_until(timeout, |_, m| match m {
                MavMessage::MISSION_ACK(a)
                    if a.mission_type == mission_type
                        && a.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED =>
                {
                    Some(Err(a.mavtype))
                }
                m => answer(m).map(Ok),
            })?;
            match got {
                Some(Ok(v)) => return Ok(v),
                Some(Err(result)) => {
                    return Err(LinkError::MissionRejected {
                        mission_type,
                        operation: "download",
                        result,
                        at,
                    })
                }
                None => {}
            }
        }
        Err(LinkError::Timeout {
            what,
            attempts: retries + 1,
            timeout_ms: timeout.as_millis() as u64,
        })
    }

    /// Downloads list `mission_type` and compares it item by item with
    /// `expected`, each as the vehicle's autopilot stores it
    /// ([`super::stored`]). ArduPilot's mission seq 0 is home, which the
    /// vehicle replaces with its own: only its command is compared.
    pub fn verify(
        &mut self,
        expected: &[MissionItem],
        mission_type: MavMissionType,
    ) -> Result<Vec<MissionItem>, LinkError> {
        let flavour = self.vehicle()?.flavour;
        let got = self.download(mission_type)?;
        if got.len() != expected.len() {
            return Err(LinkError::VerifyMismatch {
                mission_type,
                seq: got.len().min(expected.len()) as u16,
                detail: format!(
                    "vehicle has {} items, expected {}",
                    got.len(),
                    expected.len()
                ),
            });
        }
        let home_at_0 = flavour == Flavour::ArduPilot
            && mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION;
        for (seq, (e, g)) in expected.iter().zip(&got).enumerate() {
            let r = if seq == 0 && home_at_0 {
                if e.command == g.command {
                    Ok(())
                } else {
                    Err(format!("home command {:?} != {:?}", g.command, e.command))
                }
            } else {
                super::stored::compare(e, g, flavour, mission_type)
            };
            r.map_err(|detail| LinkError::VerifyMismatch {
                mission_type,
                seq: seq as u16,
                detail,
            })?;
        }
        Ok(got)
    }

    /// MISSION_CLEAR_ALL for `mission_type`; needs MISSION_ACK ACCEPTED.
    pub fn clear(&mut self, mission_type: MavMissionType) -> Result<(), LinkError> {
        let target = self.target()?;
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        self.drain()?;
        let msg = MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
            target_system: target.0,
            target_component: target.1,
            mission_type,
        });
        for _ in 0..=retries {
            self.send(&msg)?;
            let r = self.recv_until(timeout, |_, m| match m {
                MavMessage::MISSION_ACK(a) if a.mission_type == mission_type => Some(a.mavtype),
                _ => None,
            })?;
            match r {
                Some(MavMissionResult::MAV_MISSION_ACCEPTED) => return Ok(()),
                Some(result) => {
                    return Err(LinkError::MissionRejected {
                        mission_type,
                        operation: "clear",
                        result,
                        at: None,
                    })
                }
                None => continue,
            }
        }
        Err(LinkError::Timeout {
            what: format!("{mission_type:?} clear: MISSION_ACK after MISSION_CLEAR_ALL"),
            attempts: retries + 1,
            timeout_ms: timeout.as_millis() as u64,
        })
    }

    /// Makes item `seq` current (MISSION_SET_CURRENT; confirmed by MISSION_CURRENT).
    pub fn set_current(&mut self, seq: u16) -> Result<(), LinkError> {
        let target = self.target()?;
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        self.drain()?;
        let msg = MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
            seq,
            target_system: target.0,
            target_component: target.1,
        });
        for _ in 0..=retries {
            self.send(&msg)?;
            let r = self.recv_until(timeout, |_, m| match m {
                MavMessage::MISSION_CURRENT(c) if c.seq == seq => Some(()),
                _ => None,
            })?;
            if r.is_some() {
                return Ok(());
            }
        }
        Err(LinkError::Timeout {
            what: format!("MISSION_CURRENT.seq = {seq} after MISSION_SET_CURRENT"),
            attempts: retries + 1,
            timeout_ms: timeout.as_millis() as u64,
        })
    }
}

fn ack(target: (u8, u8), mission_type: MavMissionType, r: MavMissionResult) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: target.0,
        target_component: target.1,
        mavtype: r,
        mission_type,
        opaque_id: 0,
    })
}
