//! Commands: COMMAND_LONG with COMMAND_ACK and retries, and the flight
//! commands built on it (arm, mode changes per flavour, take-off, mission start).
//!
//! A command is resent (with `confirmation` incremented, so the vehicle can
//! tell a retransmission) after each [`Link`] timeout without an ACK, at most
//! `retries` times. MAV_RESULT_IN_PROGRESS extends the wait; any result other
//! than ACCEPTED is an error naming the command and the vehicle's last
//! STATUSTEXT.

use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavLandedState, MavMessage, MavModeFlag, MavResult, COMMAND_LONG_DATA,
};

use super::{Link, LinkError};
use crate::mavlink_out::mission::MissionItem;
use crate::mavlink_out::Flavour;

/// A COMMAND_LONG body.
pub fn command_long(cmd: MavCmd, p: [f32; 7], target: (u8, u8), confirmation: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: cmd,
        target_system: target.0,
        target_component: target.1,
        confirmation,
    })
}

/// What [`Link::monitor_mission`] saw.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MissionReport {
    /// Distinct MISSION_ITEM_REACHED seq values while monitoring, in the order
    /// first reported.
    pub reached: Vec<u16>,
    /// Seconds monitored.
    pub elapsed_s: f64,
    /// Whether the mission ended with a landing that was watched to the disarm.
    pub landed: bool,
    /// Images the vehicle reported taken meanwhile (CAMERA_IMAGE_CAPTURED or
    /// CAMERA_FEEDBACK, each index once).
    pub images: usize,
}

/// Flight modes scanplan uses, mapped per flavour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// Fly the uploaded mission (PX4 AUTO.MISSION, ArduPilot AUTO).
    Mission,
    /// External setpoints (PX4 OFFBOARD, ArduPilot GUIDED).
    Offboard,
    /// Hold position (PX4 AUTO.LOITER, ArduPilot LOITER).
    Hold,
    /// Return to launch (PX4 AUTO.RTL, ArduPilot RTL).
    Rtl,
    /// Land (PX4 AUTO.LAND, ArduPilot LAND).
    Land,
}

impl FlightMode {
    /// HEARTBEAT.custom_mode of this mode: PX4 `main << 16 | sub << 24`
    /// (AUTO 4: LOITER 3, MISSION 4, RTL 5, LAND 6; OFFBOARD 6), ArduPilot
    /// Copter mode numbers (AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9).
    pub fn custom_mode(self, flavour: Flavour) -> u32 {
        let (main, sub) = self.main_sub(flavour);
        match flavour {
            Flavour::Px4 => (main << 16) | (sub << 24),
            Flavour::ArduPilot => main,
        }
    }

    /// (main, sub) as DO_SET_MODE param2 / param3 carry them.
    pub fn main_sub(self, flavour: Flavour) -> (u32, u32) {
        match (flavour, self) {
            (Flavour::Px4, FlightMode::Mission) => (4, 4),
            (Flavour::Px4, FlightMode::Offboard) => (6, 0),
            (Flavour::Px4, FlightMode::Hold) => (4, 3),
            (Flavour::Px4, FlightMode::Rtl) => (4, 5),
            (Flavour::Px4, FlightMode::Land) => (4, 6),
            (Flavour::ArduPilot, FlightMode::Mission) => (3, 0),
            (Flavour::ArduPilot, FlightMode::Offboard) => (4, 0),
            (Flavour::ArduPilot, FlightMode::Hold) => (5, 0),
            (Flavour::ArduPilot, FlightMode::Rtl) => (6, 0),
            (Flavour::ArduPilot, FlightMode::Land) => (9, 0),
        }
    }

    /// Whether a HEARTBEAT.custom_mode means this mode.
    pub fn matches(self, flavour: Flavour, custom_mode: u32) -> bool {
        match flavour {
            // PX4 uses the top two bytes only.
            Flavour::Px4 => custom_mode & 0xFFFF_0000 == self.custom_mode(flavour),
            Flavour::ArduPilot => custom_mode == self.custom_mode(flavour),
        }
    }
}

impl Link {
    /// Sends `cmd` to the vehicle and waits for its COMMAND_ACK (retrying).
    pub fn command(&mut self, cmd: MavCmd, params: [f32; 7]) -> Result<(), LinkError> {
        let target = self.target()?;
        self.drain()?;
        let attempts = self.config().retries + 1;
        let timeout = self.config().timeout;
        for attempt in 0..attempts {
            self.send(&command_long(cmd, params, target, attempt.min(255) as u8))?;
            let mut end = Instant::now() + timeout;
            loop {
                let left = end.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                let ack = self.recv_until(left, |_, m| match m {
                    MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
                    _ => None,
                })?;
                match ack {
                    Some(MavResult::MAV_RESULT_ACCEPTED) => return Ok(()),
                    Some(MavResult::MAV_RESULT_IN_PROGRESS) => {
                        end = Instant::now() + timeout * 2;
                    }
                    Some(result) => {
                        // The STATUSTEXT that says why follows the refusal (PX4: ~140 ms
                        // later, in 50-byte chunks): collect it for 300 ms.
                        let _ = self.recv_until(Duration::from_millis(300), |_, _| None::<()>);
                        return Err(LinkError::CommandRejected {
                            command: cmd,
                            result,
                            text: self.last_statustext(),
                        });
                    }
                    None => break,
                }
            }
        }
        Err(LinkError::Timeout {
            what: format!("COMMAND_ACK for {cmd:?}"),
            attempts,
            timeout_ms: timeout.as_millis() as u64,
        })
    }

    /// Sends `cmd` like [`Link::command`]; while the vehicle answers
    /// TEMPORARILY_REJECTED, DENIED or FAILED (GPS fix / EKF / pre-arm checks
    /// not passed yet: PX4 says TEMPORARILY_REJECTED or DENIED, ArduPilot
    /// FAILED with a "PreArm: …" / "Arm: …" STATUSTEXT) it is asked again
    /// every second until `within` has passed. After that the last refusal is
    /// returned as [`LinkError::NotReady`] with the vehicle's reason (or as
    /// the plain [`LinkError::CommandRejected`] when `within` is zero).
    pub fn command_when_ready(
        &mut self,
        cmd: MavCmd,
        params: [f32; 7],
        within: Duration,
    ) -> Result<(), LinkError> {
        let t0 = Instant::now();
        let end = t0 + within;
        loop {
            match self.command(cmd, params) {
                Err(LinkError::CommandRejected {
                    command,
                    result:
                        result @ (MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                        | MavResult::MAV_RESULT_DENIED
                        | MavResult::MAV_RESULT_FAILED),
                    text,
                }) => {
                    if Instant::now() + Duration::from_secs(1) < end {
                        std::thread::sleep(Duration::from_secs(1));
                    } else if within.is_zero() {
                        return Err(LinkError::CommandRejected {
                            command,
                            result,
                            text,
                        });
                    } else {
                        return Err(LinkError::NotReady {
                            command,
                            waited_s: t0.elapsed().as_secs_f64(),
                            result,
                            text,
                        });
                    }
                }
                other => return other,
            }
        }
    }

    /// Arms (MAV_CMD_COMPONENT_ARM_DISARM 1), asking again while pre-arm
    /// checks refuse it, until `within` has passed. The accepted ARM counts as
    /// armed at once (the vehicle sends its ACK after arming, so every later
    /// HEARTBEAT is newer): a HEARTBEAT that then says disarmed is a disarm.
    pub fn arm(&mut self, within: Duration) -> Result<(), LinkError> {
        self.command_when_ready(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            within,
        )?;
        self.state.armed = true;
        Ok(())
    }

    /// PX4 goes back to the last mode a ground station chose after it lands
    /// (OFFBOARD after a stream, LAND after `--at-end land`) and then refuses
    /// to arm ("Resolve system health failures first"): a disarmed PX4 not in
    /// Hold is switched to Hold (AUTO.LOITER) first, which arms from anywhere.
    fn leave_offboard_before_arming(&mut self) -> Result<(), LinkError> {
        let flavour = self.vehicle()?.flavour;
        if flavour == Flavour::Px4
            && !self.state.armed
            && !FlightMode::Hold.matches(flavour, self.state.custom_mode)
        {
            self.set_mode_when_ready(FlightMode::Hold, Duration::from_secs(10))?;
        }
        Ok(())
    }

    /// Disarms (refused in the air unless the vehicle allows it).
    pub fn disarm(&mut self) -> Result<(), LinkError> {
        self.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7])
    }

    /// Switches to `mode` with MAV_CMD_DO_SET_MODE (custom mode enabled).
    pub fn set_mode(&mut self, mode: FlightMode) -> Result<(), LinkError> {
        self.set_mode_when_ready(mode, Duration::ZERO)
    }

    /// [`Link::set_mode`], asked again while the vehicle refuses the mode
    /// because it is not ready yet (no position estimate), until `within`.
    pub fn set_mode_when_ready(
        &mut self,
        mode: FlightMode,
        within: Duration,
    ) -> Result<(), LinkError> {
        let flavour = self.vehicle()?.flavour;
        let (main, sub) = mode.main_sub(flavour);
        let base = f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
        self.command_when_ready(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [base, main as f32, sub as f32, 0.0, 0.0, 0.0, 0.0],
            within,
        )
    }

    /// Takes off to `alt_rel_m` above home: PX4 param7 is AMSL (`home_amsl_m +
    /// alt_rel_m`); ArduPilot needs GUIDED (set first) and takes param7 relative.
    pub fn takeoff(&mut self, alt_rel_m: f64, home_amsl_m: f64) -> Result<(), LinkError> {
        let flavour = self.vehicle()?.flavour;
        let alt = match flavour {
            Flavour::Px4 => home_amsl_m + alt_rel_m,
            Flavour::ArduPilot => {
                self.set_mode(FlightMode::Offboard)?;
                alt_rel_m
            }
        };
        // param4 yaw, param5 / param6 position: NaN = current (PX4 would fly to
        // a finite 0, 0); ArduPilot reads only param7.
        let nan = f32::NAN;
        self.command(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, nan, nan, nan, alt as f32],
        )
    }

    /// From the ground to `alt_rel_m` above home, watched: ArduPilot is put in
    /// GUIDED first (accepted while disarmed, also after a landing in LAND,
    /// where it refuses to arm), then armed; PX4 is armed in its current mode.
    /// Both get NAV_TAKEOFF, and the climb is watched until the vehicle is
    /// within 0.5 m (or 10 %) of the height: a disarm on the way is
    /// [`LinkError::Disarmed`], no climb within `climb_within` is
    /// [`LinkError::TakeoffStalled`]. Arming waits up to `arm_within`.
    pub fn take_off_to(
        &mut self,
        alt_rel_m: f64,
        home_amsl_m: f64,
        arm_within: Duration,
        climb_within: Duration,
    ) -> Result<(), LinkError> {
        let flavour = self.vehicle()?.flavour;
        let end = Instant::now() + arm_within;
        if flavour == Flavour::ArduPilot {
            self.set_mode_when_ready(FlightMode::Offboard, arm_within)?;
        }
        self.leave_offboard_before_arming()?;
        self.arm(end.saturating_duration_since(Instant::now()))?;
        // PX4 sets its home again when it arms (a landing earlier moves it by a
        // metre or two): the take-off's sea-level target comes from the new one.
        let home_amsl_m = match flavour {
            Flavour::Px4 => self.home_position()?.map_or(home_amsl_m, |h| h.alt_amsl_m),
            Flavour::ArduPilot => home_amsl_m,
        };
        self.takeoff(alt_rel_m, home_amsl_m)?;
        let t0 = Instant::now();
        // Barometric heights after a landing drift by a metre (PX4 SITL: −1.1 …
        // +0.85 m seen), so "there" is within 0.7 m or 15 %, or PX4 saying it
        // is done (in the air, out of AUTO.TAKEOFF).
        let close = (alt_rel_m - (0.15 * alt_rel_m).max(0.7)).max(0.5);
        let px4_takeoff = (4u32 << 16) | (2 << 24);
        let mut highest: f64 = 0.0;
        loop {
            self.recv_timeout(Duration::from_millis(50))?;
            let px4_done = flavour == Flavour::Px4
                && t0.elapsed() > Duration::from_secs(2)
                && self.state.custom_mode & 0xFFFF_0000 != px4_takeoff
                && self.state.landed == Some(MavLandedState::MAV_LANDED_STATE_IN_AIR);
            if let Some(h) = self.state.relative_alt_m {
                highest = highest.max(h);
                if h >= close || px4_done {
                    return Ok(());
                }
            } else if t0.elapsed() > Duration::from_secs(5) {
                return Err(LinkError::NoTelemetry("GLOBAL_POSITION_INT"));
            }
            if !self.state.armed {
                return Err(LinkError::Disarmed {
                    during: "take-off",
                    relative_alt_m: self.state.relative_alt_m,
                    text: self.last_statustext(),
                });
            }
            let age = self.heartbeat_age_s();
            if age > 3.0 {
                return Err(LinkError::TelemetryLost { silent_s: age });
            }
            if t0.elapsed() > climb_within {
                return Err(LinkError::TakeoffStalled {
                    target_m: alt_rel_m,
                    reached_m: highest,
                    waited_s: t0.elapsed().as_secs_f64(),
                });
            }
        }
    }

    /// MAV_CMD_MISSION_START from the first item (PX4: → AUTO.MISSION;
    /// ArduPilot: → AUTO).
    pub fn mission_start(&mut self) -> Result<(), LinkError> {
        self.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7])
    }

    /// Arms and starts the uploaded mission (the mission's own NAV_TAKEOFF
    /// lifts off). ArduPilot refuses to arm in AUTO, so it is armed in GUIDED
    /// first; PX4 arms in its current mode.
    ///
    /// Both wait up to `arm_within` for the vehicle to become ready (GUIDED
    /// needs a position estimate, arming its pre-arm checks).
    pub fn fly_mission(&mut self, arm_within: Duration) -> Result<(), LinkError> {
        let end = Instant::now() + arm_within;
        if self.vehicle()?.flavour == Flavour::ArduPilot {
            self.set_mode_when_ready(FlightMode::Offboard, arm_within)?;
        }
        self.leave_offboard_before_arming()?;
        self.arm(end.saturating_duration_since(Instant::now()))?;
        // PX4 checks an uploaded mission's feasibility in the background and
        // denies MISSION_START ("No valid mission") until it has: asked again.
        self.command_when_ready(
            MavCmd::MAV_CMD_MISSION_START,
            [0.0; 7],
            Duration::from_secs(10),
        )
    }

    /// Watches a started mission (`items` as uploaded) to its end. Progress is
    /// MISSION_ITEM_REACHED (each item counted once: PX4 repeats the last one)
    /// and MISSION_CURRENT. A mission that ends with NAV_RETURN_TO_LAUNCH or
    /// NAV_LAND is watched to the landing (the vehicle disarmed), whatever
    /// mode the autopilot runs that end in (PX4 AUTO.RTL, ArduPilot AUTO /
    /// AUTO_RTL / RTL / LAND); any other mission ends when its last item is
    /// reached. Before the end, leaving the mission mode (or never entering it
    /// within `telemetry_timeout`) is [`LinkError::ModeLost`], a disarm
    /// [`LinkError::Disarmed`], a HEARTBEAT older than `telemetry_timeout`
    /// [`LinkError::TelemetryLost`], and `timeout` [`LinkError::Timeout`].
    pub fn monitor_mission(
        &mut self,
        items: &[MissionItem],
        timeout: Duration,
        telemetry_timeout: Duration,
    ) -> Result<MissionReport, LinkError> {
        let flavour = self.vehicle()?.flavour;
        let t0 = Instant::now();
        let first = self.state.reached.len();
        let first_image = self.state.images.len();
        let last = u16::try_from(items.len().saturating_sub(1)).unwrap_or(u16::MAX);
        let lands = items.last().is_some_and(|i| {
            matches!(
                i.command,
                MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH | MavCmd::MAV_CMD_NAV_LAND
            )
        });
        let mut seen_mode = false;
        let mut end_phase = false;
        loop {
            self.recv_timeout(Duration::from_millis(50))?;
            let reached = self.state.reached_distinct(first);
            let in_mode = FlightMode::Mission.matches(flavour, self.state.custom_mode);
            seen_mode |= in_mode;
            let at_end = reached.contains(&last)
                || (seen_mode && self.state.mission_current.is_some_and(|c| c >= last));
            end_phase |= lands
                && (at_end
                    || (seen_mode
                        && (FlightMode::Rtl.matches(flavour, self.state.custom_mode)
                            || FlightMode::Land.matches(flavour, self.state.custom_mode))));
            let done = if lands {
                end_phase && !self.state.armed
            } else {
                reached.contains(&last)
            };
            if done {
                return Ok(MissionReport {
                    reached,
                    elapsed_s: t0.elapsed().as_secs_f64(),
                    landed: lands,
                    images: self.state.images.len() - first_image,
                });
            }
            if !end_phase {
                if (seen_mode && !in_mode) || (!seen_mode && t0.elapsed() > telemetry_timeout) {
                    return Err(LinkError::ModeLost {
                        expected: format!("{flavour:?} Mission mode"),
                        custom_mode: self.state.custom_mode,
                    });
                }
                if seen_mode && !self.state.armed {
                    return Err(LinkError::Disarmed {
                        during: "mission",
                        relative_alt_m: self.state.relative_alt_m,
                        text: self.last_statustext(),
                    });
                }
            }
            let age = self.heartbeat_age_s();
            if age > telemetry_timeout.as_secs_f64() {
                return Err(LinkError::TelemetryLost { silent_s: age });
            }
            if t0.elapsed() > timeout {
                return Err(LinkError::Timeout {
                    what: if end_phase {
                        "the landing at the end of the mission (vehicle still armed)".into()
                    } else {
                        format!("MISSION_ITEM_REACHED {last} (end of the mission)")
                    },
                    attempts: 1,
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
        }
    }

    /// Waits until the vehicle's HEARTBEAT reports `mode` (or `timeout` passes).
    pub fn wait_mode(&mut self, mode: FlightMode, timeout: Duration) -> Result<bool, LinkError> {
        let flavour = self.vehicle()?.flavour;
        if mode.matches(flavour, self.state.custom_mode) {
            return Ok(true);
        }
        let (sys, comp) = self.target()?;
        Ok(self
            .recv_until(timeout, |h, m| match m {
                MavMessage::HEARTBEAT(hb)
                    if h.system_id == u32::from(sys)
                        && h.component_id == comp
                        && mode.matches(flavour, hb.custom_mode) =>
                {
                    Some(())
                }
                _ => None,
            })?
            .is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn custom_modes_follow_the_firmware_encodings() {
        assert_eq!(FlightMode::Offboard.custom_mode(Flavour::Px4), 6 << 16);
        assert_eq!(
            FlightMode::Mission.custom_mode(Flavour::Px4),
            (4 << 16) | (4 << 24)
        );
        assert_eq!(FlightMode::Offboard.custom_mode(Flavour::ArduPilot), 4);
        assert_eq!(FlightMode::Land.custom_mode(Flavour::ArduPilot), 9);
        assert!(FlightMode::Hold.matches(Flavour::Px4, (4 << 16) | (3 << 24) | 0x12));
        assert!(!FlightMode::Hold.matches(Flavour::Px4, (4 << 16) | (4 << 24)));
    }
}
