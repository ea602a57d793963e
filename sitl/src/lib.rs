//! Loopback MAVLink autopilot emulator for scanplan dry runs.
//!
//! This crate grows into a PX4-like and ArduPilot-like vehicle that accepts the
//! same MAVLink traffic a real autopilot does (see `../shared/DESIGN.md`).
#![warn(missing_docs)]

/// Personality of the emulated autopilot: which firmware's conventions it follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Personality {
    /// PX4 conventions (custom modes main<<16 | sub<<24, yaw via NAV_WAYPOINT param4).
    Px4,
    /// ArduPilot Copter conventions (mode numbers, seq 0 is home, legacy MISSION_REQUEST).
    ArduPilot,
}
