//! COMMAND_LONG / COMMAND_INT handling with COMMAND_ACK.
//!
//! A repeated COMMAND_LONG within 3 s link time is answered with the cached ACK and not
//! executed again when it is the same frame delivered twice (same sender, command, parameters,
//! confirmation and packet sequence number) or a retransmission of it (higher confirmation).
//! A fresh attempt (new sequence number, same confirmation) is executed again, so a GCS may
//! retry a refused command once conditions changed. Commands the emulator does not implement get MAV_RESULT_UNSUPPORTED.
use mavlink::dialects::ardupilotmega::{
    GimbalManagerFlags, MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, COMMAND_ACK_DATA,
    COMMAND_INT_DATA,
};
use nalgebra::Vector3;

use super::{CachedAck, Peer, Sim};
use crate::personality::{FlightMode, Personality};

/// `param2` value that forces arming/disarming (bypasses checks), as in both firmwares.
pub const FORCE_MAGIC: f32 = 21196.0;

impl Sim {
    pub(super) fn on_command(
        &mut self,
        command: MavCmd,
        params: [f32; 7],
        int: Option<&COMMAND_INT_DATA>,
        (confirmation, sequence): (u8, u8),
        peer: super::Peer,
    ) -> Vec<MavMessage> {
        let cmd_id = command as u32;
        let bits = params.map(f32::to_bits);
        let idempotent = matches!(
            command,
            MavCmd::MAV_CMD_REQUEST_MESSAGE | MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
        );
        if int.is_none() && !idempotent {
            if let Some(c) = &self.cached_ack {
                if c.peer == peer
                    && c.command == cmd_id
                    && c.params == bits
                    && (confirmation > c.confirmation
                        || (confirmation == c.confirmation && sequence == c.sequence))
                    && self.link_s - c.link_s <= 3.0
                {
                    let reply = c.reply.clone();
                    self.event("command", format!("{command:?} duplicate: cached ack"));
                    return reply;
                }
            }
        }
        let mut extra = Vec::new();
        self.no_ack = false;
        let result = self.execute(command, params, int, peer, &mut extra);
        if std::mem::take(&mut self.no_ack) {
            // Nothing on the firmware handles it (its module is not running): no ACK at all.
            self.event("command", format!("{command:?} -> no ack"));
            return extra;
        }
        self.event("command", format!("{command:?} -> {result:?}"));
        let mut reply = vec![MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: peer.0,
            target_component: peer.1,
        })];
        reply.extend(extra);
        if int.is_none() {
            self.cached_ack = Some(CachedAck {
                peer,
                sequence,
                command: cmd_id,
                params: bits,
                confirmation,
                link_s: self.link_s,
                reply: reply.clone(),
            });
        }
        reply
    }

    fn deny(&mut self, r: MavResult, text: &str) -> MavResult {
        self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, text);
        r
    }

    /// Runs one command and says how it went; replies other than the ACK
    /// (a requested message) go to `extra`. Each group of commands has a
    /// step of its own below.
    fn execute(
        &mut self,
        command: MavCmd,
        p: [f32; 7],
        int: Option<&COMMAND_INT_DATA>,
        peer: super::Peer,
        extra: &mut Vec<MavMessage>,
    ) -> MavResult {
        use MavCmd::*;
        use MavResult::*;
        match command {
            MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = p[1] == FORCE_MAGIC;
                if p[0] >= 0.5 {
                    self.arm_command(force)
                } else {
                    self.disarm_command(force)
                }
            }
            MAV_CMD_NAV_TAKEOFF => self.takeoff_command(p, int),
            MAV_CMD_NAV_LAND => self.mode_result(FlightMode::Land),
            MAV_CMD_NAV_RETURN_TO_LAUNCH => self.mode_result(FlightMode::Rtl),
            MAV_CMD_DO_SET_MODE => {
                let base = MavModeFlag::from_bits_retain(p[0] as u8);
                if !base.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) {
                    return MAV_RESULT_UNSUPPORTED;
                }
                match self.cfg.personality.decode_mode(p[1] as u32, p[2] as u32) {
                    Some(m) => self.mode_result(m),
                    None => self.deny(MAV_RESULT_UNSUPPORTED, "Unsupported mode"),
                }
            }
            MAV_CMD_MISSION_START => self.mission_start_command(p),
            MAV_CMD_DO_SET_MISSION_CURRENT => {
                let seq = p[0];
                if seq < 0.0 {
                    return MAV_RESULT_ACCEPTED; // −1: leave the current item.
                }
                match self.set_current_item(seq as u16) {
                    Ok(()) => MAV_RESULT_ACCEPTED,
                    Err(()) => MAV_RESULT_DENIED,
                }
            }
            MAV_CMD_DO_CHANGE_SPEED => {
                if p[1].is_nan() || p[1].is_infinite() {
                    return MAV_RESULT_DENIED;
                }
                if p[1] > 0.0 {
                    self.cruise_speed_m_s = f64::from(p[1]).min(super::MAX_CRUISE_M_S);
                }
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_CONDITION_YAW => self.condition_yaw_command(p),
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
            | MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
            | MAV_CMD_DO_MOUNT_CONTROL => self.gimbal_command(command, p, peer),
            MAV_CMD_IMAGE_START_CAPTURE
            | MAV_CMD_IMAGE_STOP_CAPTURE
            | MAV_CMD_DO_DIGICAM_CONTROL
            | MAV_CMD_DO_SET_CAM_TRIGG_DIST => self.camera_command(command, p),
            MAV_CMD_REQUEST_MESSAGE
            | MAV_CMD_SET_MESSAGE_INTERVAL
            | MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
            | MAV_CMD_GET_HOME_POSITION => self.message_command(command, p, extra),
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    /// Whether the emulator plays PX4 (else ArduPilot).
    fn is_px4(&self) -> bool {
        self.cfg.personality == Personality::Px4
    }

    /// COMPONENT_ARM_DISARM param1 1: arms unless a check refuses (`force`:
    /// the checks bypassed), with each firmware's result and text.
    fn arm_command(&mut self, force: bool) -> MavResult {
        use MavResult::*;
        let px4 = self.is_px4();
        if self.armed {
            return MAV_RESULT_ACCEPTED;
        }
        if !self.home_set && !force {
            // ArduPilot: every arming failure is MAV_RESULT_FAILED, the checks'
            // texts prefixed "Arm: " when run by an arming request.
            return if px4 {
                self.deny(
                    MAV_RESULT_TEMPORARILY_REJECTED,
                    "Preflight Fail: GPS fix / EKF not ready",
                )
            } else {
                self.deny(MAV_RESULT_FAILED, "Arm: Need Position Estimate")
            };
        }
        if !px4
            && matches!(
                self.mode,
                FlightMode::Mission | FlightMode::Rtl | FlightMode::Land
            )
            && !force
        {
            let text = format!(
                "Arm: {} mode not armable",
                self.mode.name(Personality::ArduPilot)
            );
            return self.deny(MAV_RESULT_FAILED, &text);
        }
        if px4 && self.mode == FlightMode::Guided && !self.external_stream_ok() {
            return self.deny(MAV_RESULT_DENIED, "Arming denied: no offboard signal");
        }
        self.arm();
        MAV_RESULT_ACCEPTED
    }

    /// COMPONENT_ARM_DISARM param1 0: disarms unless in the air (`force`:
    /// even then).
    fn disarm_command(&mut self, force: bool) -> MavResult {
        use MavResult::*;
        if !self.armed {
            return MAV_RESULT_ACCEPTED;
        }
        if self.airborne && !force {
            if !self.is_px4() {
                return MAV_RESULT_FAILED; // Copter: silently refused in the air
            }
            return self.deny(MAV_RESULT_DENIED, "Disarm denied: vehicle in air");
        }
        self.disarm("command");
        MAV_RESULT_ACCEPTED
    }

    /// NAV_TAKEOFF: sets the takeoff target above the vehicle (at least 1 m
    /// above home) if armed and, on ArduPilot, in GUIDED on the ground.
    fn takeoff_command(&mut self, p: [f32; 7], int: Option<&COMMAND_INT_DATA>) -> MavResult {
        use MavResult::*;
        let px4 = self.is_px4();
        if !self.armed {
            if !px4 {
                return MAV_RESULT_FAILED; // do_user_takeoff: not armed
            }
            return self.deny(MAV_RESULT_DENIED, "Takeoff denied: disarmed");
        }
        if !px4 && self.mode != FlightMode::Guided {
            return self.deny(MAV_RESULT_FAILED, "Takeoff: mode must be GUIDED");
        }
        if !px4 && (self.airborne || self.takeoff_target.is_some()) {
            // Copter's do_user_takeoff: "can't takeoff again" unless landed.
            return MAV_RESULT_FAILED;
        }
        let home_alt = self.cfg.home.alt_m;
        // COMMAND_INT says its frame; COMMAND_LONG follows the firmware: PX4 param7 is
        // AMSL, ArduPilot param7 is relative to home.
        let rel_alt = match int {
            Some(c) if crate::mission::is_relative_frame(c.frame) => f64::from(c.z),
            Some(c) => f64::from(c.z) - home_alt,
            None if px4 => f64::from(p[6]) - home_alt,
            None => f64::from(p[6]),
        };
        let rel_alt = if rel_alt.is_finite() {
            rel_alt
        } else {
            self.default_takeoff_alt_m()
        };
        let rel_alt = if rel_alt < 1.0 {
            self.statustext(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Takeoff altitude too low: 1 m",
            );
            1.0
        } else {
            rel_alt
        };
        let pos = self.pos();
        self.takeoff_target = Some(Vector3::new(pos.x, pos.y, -rel_alt));
        if px4 {
            self.enter_mode(FlightMode::Takeoff);
            // enter_mode keeps an existing target; make sure ours is used.
            self.takeoff_target = Some(Vector3::new(pos.x, pos.y, -rel_alt));
        }
        MAV_RESULT_ACCEPTED
    }

    /// MISSION_START: flies the mission from item param1 (the current one
    /// when 0 and already in mission mode).
    fn mission_start_command(&mut self, p: [f32; 7]) -> MavResult {
        use MavResult::*;
        if self.missions.mission().is_empty() {
            return self.deny(MAV_RESULT_DENIED, "Mission start denied: no mission");
        }
        let first = p[0].max(0.0) as u16;
        if (first > 0 || self.mode != FlightMode::Mission) && self.set_current_item(first).is_err()
        {
            return MAV_RESULT_DENIED;
        }
        self.mode_result(FlightMode::Mission)
    }

    /// CONDITION_YAW (ArduPilot only): holds the yaw param1 degrees,
    /// absolute or (param4 1) relative in the direction of param3.
    fn condition_yaw_command(&mut self, p: [f32; 7]) -> MavResult {
        use MavResult::*;
        if self.is_px4() {
            return MAV_RESULT_UNSUPPORTED;
        }
        if !p[0].is_finite() {
            return MAV_RESULT_DENIED;
        }
        let cur = self.yaw();
        let mut target = f64::from(p[0]).to_radians();
        if p[3] >= 1.0 {
            target = cur + if p[2] < 0.0 { -target } else { target };
        }
        self.hold_yaw = crate::vehicle::wrap_pi(target);
        self.external_yaw = self.hold_yaw;
        if let Some(e) = &mut self.external {
            e.yaw = Some(self.hold_yaw);
            e.yaw_rate = None;
        }
        MAV_RESULT_ACCEPTED
    }

    /// The gimbal commands: GIMBAL_MANAGER_CONFIGURE, GIMBAL_MANAGER_PITCHYAW
    /// and MOUNT_CONTROL (`peer`: who sent it).
    fn gimbal_command(&mut self, command: MavCmd, p: [f32; 7], peer: Peer) -> MavResult {
        use MavCmd::*;
        use MavResult::*;
        let px4 = self.is_px4();
        if !self.gimbal_enabled() {
            // PX4 MNT_MODE_IN -1: the gimbal module is not running and the commander
            // leaves gimbal commands to it, so nothing answers. ArduPilot MNT1_TYPE 0:
            // AP_Mount has no backend → FAILED.
            if px4 {
                self.no_ack = true;
            }
            return MAV_RESULT_FAILED;
        }
        match command {
            MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE => {
                if px4 {
                    self.gimbal_configure(p[0], p[1], peer);
                }
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW => {
                if px4 && self.gimbal_primary != peer {
                    self.event(
                        "gimbal",
                        format!(
                            "PITCHYAW from {}/{} denied, in control: {}/{}",
                            peer.0, peer.1, self.gimbal_primary.0, self.gimbal_primary.1
                        ),
                    );
                    return MAV_RESULT_DENIED;
                }
                let flags = GimbalManagerFlags::from_bits_retain(p[4] as u32);
                let lock = flags.contains(GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_LOCK)
                    || flags.contains(GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME);
                self.set_gimbal(p[0].into(), p[1].into(), lock);
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_DO_MOUNT_CONTROL => {
                // PX4 (gimbal v2 input) moves only in MAV_MOUNT_MODE_MAVLINK_TARGETING (param7 2).
                if !px4 || p[6].round() == 2.0 {
                    self.set_gimbal(p[0].into(), p[2].into(), false);
                }
                MAV_RESULT_ACCEPTED
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    /// The camera commands: IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE,
    /// DIGICAM_CONTROL and SET_CAM_TRIGG_DIST.
    fn camera_command(&mut self, command: MavCmd, p: [f32; 7]) -> MavResult {
        use MavCmd::*;
        use MavResult::*;
        let px4 = self.is_px4();
        match command {
            MAV_CMD_IMAGE_START_CAPTURE | MAV_CMD_IMAGE_STOP_CAPTURE if px4 => {
                // PX4's commander answers camera-protocol commands sent to the autopilot
                // itself: they are meant for a MAVLink camera component.
                MAV_RESULT_UNSUPPORTED
            }
            MAV_CMD_DO_DIGICAM_CONTROL | MAV_CMD_DO_SET_CAM_TRIGG_DIST
                if px4 && !self.camera_enabled() =>
            {
                // TRIG_MODE 0: camera_trigger is not started; nothing answers.
                self.no_ack = true;
                MAV_RESULT_FAILED
            }
            MAV_CMD_IMAGE_START_CAPTURE => {
                let (interval, count) = (p[1], p[2]);
                if !(interval.is_finite() && interval >= 0.0 && count.is_finite() && count >= 0.0)
                    || (interval == 0.0 && count > super::MAX_BURST as f32)
                {
                    return MAV_RESULT_DENIED;
                }
                if p[0] < 0.0 {
                    return MAV_RESULT_UNSUPPORTED;
                }
                if !self.camera_enabled() {
                    return MAV_RESULT_FAILED; // AP_Camera: no backend took the picture
                }
                self.start_capture(interval.into(), count as u32);
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_IMAGE_STOP_CAPTURE => {
                self.camera.interval_s = 0.0;
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_DO_DIGICAM_CONTROL => {
                if p[4].round() == 1.0 && self.camera_enabled() {
                    self.capture();
                }
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_DO_SET_CAM_TRIGG_DIST => {
                if self.camera_enabled() {
                    self.camera.trigger_dist_m = f64::from(p[0]).max(0.0);
                    self.camera.last_trigger_pos = Some(self.pos());
                    if p[2] >= 1.0 {
                        self.capture();
                    }
                }
                MAV_RESULT_ACCEPTED
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    /// The message commands: REQUEST_MESSAGE, SET_MESSAGE_INTERVAL,
    /// REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION; the messages
    /// asked for go to `extra`.
    fn message_command(
        &mut self,
        command: MavCmd,
        p: [f32; 7],
        extra: &mut Vec<MavMessage>,
    ) -> MavResult {
        use MavCmd::*;
        use MavResult::*;
        match command {
            MAV_CMD_REQUEST_MESSAGE | MAV_CMD_SET_MESSAGE_INTERVAL
                if !(p[0].is_finite() && p[0] >= 0.0) =>
            {
                // A message id must be a non-negative number.
                MAV_RESULT_DENIED
            }
            MAV_CMD_REQUEST_MESSAGE => match self.build_message(p[0] as u32) {
                Some(m) => {
                    extra.push(m);
                    MAV_RESULT_ACCEPTED
                }
                None => MAV_RESULT_UNSUPPORTED,
            },
            MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                extra.push(self.autopilot_version_msg());
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_GET_HOME_POSITION => {
                extra.push(self.home_position_msg());
                MAV_RESULT_ACCEPTED
            }
            MAV_CMD_SET_MESSAGE_INTERVAL => {
                if self.set_interval(p[0] as u32, p[1]) {
                    MAV_RESULT_ACCEPTED
                } else {
                    MAV_RESULT_UNSUPPORTED
                }
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    /// PX4 DO_GIMBAL_MANAGER_CONFIGURE (command or mission item from `source`): param1 /
    /// param2 = new primary sysid / compid; −1 leave, −2 the autopilot itself, −3 release if
    /// `source` is in control; 0..255 that id.
    pub(super) fn gimbal_configure(&mut self, sysid: f32, compid: f32, source: Peer) {
        let own = (self.cfg.sysid, self.cfg.compid);
        let pick = |v: f32, cur: u8, me: u8, src: u8| -> u8 {
            match v.round() as i64 {
                n @ 0..=255 => n as u8,
                -2 => me,
                -3 if cur == src => 0,
                _ => cur,
            }
        };
        let new = (
            pick(sysid, self.gimbal_primary.0, own.0, source.0),
            pick(compid, self.gimbal_primary.1, own.1, source.1),
        );
        if new != self.gimbal_primary {
            self.event(
                "gimbal",
                format!(
                    "primary control {}/{} -> {}/{}",
                    self.gimbal_primary.0, self.gimbal_primary.1, new.0, new.1
                ),
            );
            self.gimbal_primary = new;
        }
    }

    fn mode_result(&mut self, m: FlightMode) -> MavResult {
        match self.request_mode(m) {
            Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
            Err(_) => MavResult::MAV_RESULT_DENIED,
        }
    }
}
