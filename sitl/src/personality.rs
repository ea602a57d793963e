//! Firmware personalities: how PX4 and ArduPilot Copter encode flight modes and identify
//! themselves, and which protocol variants they use.
//!
//! PX4 packs `custom_mode = main << 16 | sub << 24` (main: MANUAL 1, ALTCTL 2, POSCTL 3,
//! AUTO 4, ACRO 5, OFFBOARD 6, STABILIZED 7; AUTO sub: READY 1, TAKEOFF 2, LOITER 3,
//! MISSION 4, RTL 5, LAND 6). ArduPilot Copter uses plain numbers (STABILIZE 0, ALT_HOLD 2,
//! AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9, POSHOLD 16).
use mavlink::dialects::ardupilotmega::MavAutopilot;

/// Personality of the emulated autopilot: which firmware's conventions it follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Personality {
    /// PX4 conventions (custom modes main<<16 | sub<<24, yaw via NAV_WAYPOINT param4,
    /// MISSION_REQUEST_INT, no CONDITION_YAW in missions).
    Px4,
    /// ArduPilot Copter conventions (mode numbers, mission seq 0 is home, legacy
    /// MISSION_REQUEST during uploads, CONDITION_YAW for yaw).
    ArduPilot,
}

/// Internal flight mode, shared by both personalities (the encoding differs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// PX4 MANUAL/STABILIZED, ArduPilot STABILIZE. Without RC input the emulator holds position.
    Manual,
    /// PX4 ALTCTL, ArduPilot ALT_HOLD.
    AltHold,
    /// PX4 POSCTL, ArduPilot POSHOLD.
    PosHold,
    /// PX4 AUTO.LOITER (Hold), ArduPilot LOITER.
    Hold,
    /// PX4 AUTO.MISSION, ArduPilot AUTO.
    Mission,
    /// PX4 AUTO.TAKEOFF. (ArduPilot takes off inside GUIDED and never reports this.)
    Takeoff,
    /// PX4 AUTO.LAND, ArduPilot LAND.
    Land,
    /// PX4 AUTO.RTL, ArduPilot RTL.
    Rtl,
    /// PX4 OFFBOARD, ArduPilot GUIDED: follow SET_POSITION_TARGET_* setpoints.
    Guided,
}

impl FlightMode {
    /// A short human-readable name in the personality's own vocabulary.
    pub fn name(self, p: Personality) -> &'static str {
        match (p, self) {
            (Personality::Px4, FlightMode::Manual) => "MANUAL",
            (Personality::Px4, FlightMode::AltHold) => "ALTCTL",
            (Personality::Px4, FlightMode::PosHold) => "POSCTL",
            (Personality::Px4, FlightMode::Hold) => "AUTO.LOITER",
            (Personality::Px4, FlightMode::Mission) => "AUTO.MISSION",
            (Personality::Px4, FlightMode::Takeoff) => "AUTO.TAKEOFF",
            (Personality::Px4, FlightMode::Land) => "AUTO.LAND",
            (Personality::Px4, FlightMode::Rtl) => "AUTO.RTL",
            (Personality::Px4, FlightMode::Guided) => "OFFBOARD",
            (Personality::ArduPilot, FlightMode::Manual) => "STABILIZE",
            (Personality::ArduPilot, FlightMode::AltHold) => "ALT_HOLD",
            (Personality::ArduPilot, FlightMode::PosHold) => "POSHOLD",
            (Personality::ArduPilot, FlightMode::Hold) => "LOITER",
            (Personality::ArduPilot, FlightMode::Mission) => "AUTO",
            (Personality::ArduPilot, FlightMode::Takeoff) => "GUIDED",
            (Personality::ArduPilot, FlightMode::Land) => "LAND",
            (Personality::ArduPilot, FlightMode::Rtl) => "RTL",
            (Personality::ArduPilot, FlightMode::Guided) => "GUIDED",
        }
    }
}

/// PX4 main mode numbers.
pub mod px4 {
    /// MANUAL
    pub const MAIN_MANUAL: u32 = 1;
    /// ALTCTL
    pub const MAIN_ALTCTL: u32 = 2;
    /// POSCTL
    pub const MAIN_POSCTL: u32 = 3;
    /// AUTO
    pub const MAIN_AUTO: u32 = 4;
    /// ACRO
    pub const MAIN_ACRO: u32 = 5;
    /// OFFBOARD
    pub const MAIN_OFFBOARD: u32 = 6;
    /// STABILIZED
    pub const MAIN_STABILIZED: u32 = 7;
    /// AUTO.READY
    pub const SUB_READY: u32 = 1;
    /// AUTO.TAKEOFF
    pub const SUB_TAKEOFF: u32 = 2;
    /// AUTO.LOITER
    pub const SUB_LOITER: u32 = 3;
    /// AUTO.MISSION
    pub const SUB_MISSION: u32 = 4;
    /// AUTO.RTL
    pub const SUB_RTL: u32 = 5;
    /// AUTO.LAND
    pub const SUB_LAND: u32 = 6;
    /// `custom_mode` for a main/sub pair.
    pub fn custom_mode(main: u32, sub: u32) -> u32 {
        (main << 16) | (sub << 24)
    }
}

/// ArduPilot Copter mode numbers.
pub mod copter {
    /// STABILIZE
    pub const STABILIZE: u32 = 0;
    /// ALT_HOLD
    pub const ALT_HOLD: u32 = 2;
    /// AUTO
    pub const AUTO: u32 = 3;
    /// GUIDED
    pub const GUIDED: u32 = 4;
    /// LOITER
    pub const LOITER: u32 = 5;
    /// RTL
    pub const RTL: u32 = 6;
    /// LAND
    pub const LAND: u32 = 9;
    /// POSHOLD
    pub const POSHOLD: u32 = 16;
}

impl Personality {
    /// The autopilot type announced in HEARTBEAT.
    pub fn autopilot(self) -> MavAutopilot {
        match self {
            Personality::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
            Personality::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        }
    }

    /// The mode the vehicle boots in.
    pub fn boot_mode(self) -> FlightMode {
        match self {
            Personality::Px4 => FlightMode::Hold,
            Personality::ArduPilot => FlightMode::Manual,
        }
    }

    /// HEARTBEAT `custom_mode` for `mode`.
    pub fn encode_mode(self, mode: FlightMode) -> u32 {
        use px4::*;
        match self {
            Personality::Px4 => match mode {
                FlightMode::Manual => custom_mode(MAIN_MANUAL, 0),
                FlightMode::AltHold => custom_mode(MAIN_ALTCTL, 0),
                FlightMode::PosHold => custom_mode(MAIN_POSCTL, 0),
                FlightMode::Hold => custom_mode(MAIN_AUTO, SUB_LOITER),
                FlightMode::Mission => custom_mode(MAIN_AUTO, SUB_MISSION),
                FlightMode::Takeoff => custom_mode(MAIN_AUTO, SUB_TAKEOFF),
                FlightMode::Land => custom_mode(MAIN_AUTO, SUB_LAND),
                FlightMode::Rtl => custom_mode(MAIN_AUTO, SUB_RTL),
                FlightMode::Guided => custom_mode(MAIN_OFFBOARD, 0),
            },
            Personality::ArduPilot => match mode {
                FlightMode::Manual => copter::STABILIZE,
                FlightMode::AltHold => copter::ALT_HOLD,
                FlightMode::PosHold => copter::POSHOLD,
                FlightMode::Hold => copter::LOITER,
                FlightMode::Mission => copter::AUTO,
                FlightMode::Takeoff | FlightMode::Guided => copter::GUIDED,
                FlightMode::Land => copter::LAND,
                FlightMode::Rtl => copter::RTL,
            },
        }
    }

    /// Decodes a PX4 (main, sub) pair or an ArduPilot mode number (in `main`) into a mode,
    /// or `None` if this personality has no such (supported) mode.
    pub fn decode_mode(self, main: u32, sub: u32) -> Option<FlightMode> {
        use px4::*;
        match self {
            Personality::Px4 => match main {
                MAIN_MANUAL | MAIN_STABILIZED | MAIN_ACRO => Some(FlightMode::Manual),
                MAIN_ALTCTL => Some(FlightMode::AltHold),
                MAIN_POSCTL => Some(FlightMode::PosHold),
                MAIN_OFFBOARD => Some(FlightMode::Guided),
                MAIN_AUTO => match sub {
                    SUB_READY | SUB_LOITER => Some(FlightMode::Hold),
                    SUB_TAKEOFF => Some(FlightMode::Takeoff),
                    SUB_MISSION => Some(FlightMode::Mission),
                    SUB_RTL => Some(FlightMode::Rtl),
                    SUB_LAND => Some(FlightMode::Land),
                    _ => None,
                },
                _ => None,
            },
            Personality::ArduPilot => match main {
                copter::STABILIZE => Some(FlightMode::Manual),
                copter::ALT_HOLD => Some(FlightMode::AltHold),
                copter::AUTO => Some(FlightMode::Mission),
                copter::GUIDED => Some(FlightMode::Guided),
                copter::LOITER => Some(FlightMode::Hold),
                copter::RTL => Some(FlightMode::Rtl),
                copter::LAND => Some(FlightMode::Land),
                copter::POSHOLD => Some(FlightMode::PosHold),
                _ => None,
            },
        }
    }

    /// Decodes a HEARTBEAT/SET_MODE style `custom_mode` word.
    pub fn decode_custom_mode(self, custom_mode: u32) -> Option<FlightMode> {
        match self {
            Personality::Px4 => {
                self.decode_mode((custom_mode >> 16) & 0xff, (custom_mode >> 24) & 0xff)
            }
            Personality::ArduPilot => self.decode_mode(custom_mode, 0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_custom_modes_match_the_firmware() {
        let p = Personality::Px4;
        assert_eq!(p.encode_mode(FlightMode::Mission), 0x0404_0000);
        assert_eq!(p.encode_mode(FlightMode::Hold), 0x0304_0000);
        assert_eq!(p.encode_mode(FlightMode::Guided), 0x0006_0000);
        assert_eq!(p.encode_mode(FlightMode::PosHold), 0x0003_0000);
        for m in [
            FlightMode::Manual,
            FlightMode::AltHold,
            FlightMode::PosHold,
            FlightMode::Hold,
            FlightMode::Mission,
            FlightMode::Takeoff,
            FlightMode::Land,
            FlightMode::Rtl,
            FlightMode::Guided,
        ] {
            assert_eq!(p.decode_custom_mode(p.encode_mode(m)), Some(m));
        }
    }

    #[test]
    fn copter_mode_numbers_match_the_firmware() {
        let p = Personality::ArduPilot;
        assert_eq!(p.encode_mode(FlightMode::Manual), 0);
        assert_eq!(p.encode_mode(FlightMode::Mission), 3);
        assert_eq!(p.encode_mode(FlightMode::Guided), 4);
        assert_eq!(p.encode_mode(FlightMode::Hold), 5);
        assert_eq!(p.encode_mode(FlightMode::Rtl), 6);
        assert_eq!(p.encode_mode(FlightMode::Land), 9);
        assert_eq!(p.decode_custom_mode(4), Some(FlightMode::Guided));
        assert_eq!(p.decode_custom_mode(1), None, "ACRO is not emulated");
    }
}
