//! What the ground station asks of the vehicle besides missions and commands:
//! the telemetry it needs to watch a flight, the vehicle's home, and
//! parameters.
//!
//! - [`Link::request_telemetry`]: MAV_CMD_SET_MESSAGE_INTERVAL for
//!   GLOBAL_POSITION_INT (5 Hz) and EXTENDED_SYS_STATE (1 Hz), as a ground
//!   station does (ArduPilot sends nothing on a link whose stream rates
//!   nobody set). Fire and forget: the answers are not waited for.
//! - [`Link::home_position`]: MAV_CMD_REQUEST_MESSAGE(HOME_POSITION = 242),
//!   answered by HOME_POSITION.
//! - [`Link::param_get`]: PARAM_REQUEST_READ by name, answered by PARAM_VALUE
//!   (values as floats: both autopilots send integer parameters as their
//!   float value over MAVLink, PX4 bytewise — see [`param_value`]).

use std::time::Duration;

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavParamType, PARAM_REQUEST_READ_DATA, PARAM_VALUE_DATA,
};

use super::command::command_long;
use super::{Link, LinkError};
use crate::frames::Geodetic;
use crate::mavlink_out::Flavour;

/// GLOBAL_POSITION_INT message id.
const GLOBAL_POSITION_INT: f32 = 33.0;
/// EXTENDED_SYS_STATE message id.
const EXTENDED_SYS_STATE: f32 = 245.0;
/// HOME_POSITION message id.
const HOME_POSITION: f32 = 242.0;

/// A PARAM_VALUE's value as a number: PX4 puts integer parameters' bits in the
/// float (bytewise encoding), ArduPilot converts them (C cast encoding).
pub fn param_value(flavour: Flavour, p: &PARAM_VALUE_DATA) -> f64 {
    let int_type = matches!(
        p.param_type,
        MavParamType::MAV_PARAM_TYPE_INT32
            | MavParamType::MAV_PARAM_TYPE_UINT32
            | MavParamType::MAV_PARAM_TYPE_INT16
            | MavParamType::MAV_PARAM_TYPE_UINT16
            | MavParamType::MAV_PARAM_TYPE_INT8
            | MavParamType::MAV_PARAM_TYPE_UINT8
    );
    match flavour {
        Flavour::Px4 if int_type => f64::from(p.param_value.to_bits() as i32),
        _ => f64::from(p.param_value),
    }
}

fn param_id(name: &str) -> [u8; 16] {
    let mut id = [0u8; 16];
    for (d, s) in id.iter_mut().zip(name.bytes()) {
        *d = s;
    }
    id
}

impl Link {
    /// Asks for the telemetry the flight jobs watch (see the module doc).
    pub fn request_telemetry(&mut self) -> Result<(), LinkError> {
        let target = self.target()?;
        for (id, period_us) in [(GLOBAL_POSITION_INT, 200_000.0), (EXTENDED_SYS_STATE, 1e6)] {
            self.send(&command_long(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [id, period_us, 0.0, 0.0, 0.0, 0.0, 0.0],
                target,
                0,
            ))?;
        }
        Ok(())
    }

    /// The vehicle's home (HOME_POSITION), asked for and retried; `None` when
    /// the vehicle has none yet (no position estimate) after the retries.
    pub fn home_position(&mut self) -> Result<Option<Geodetic>, LinkError> {
        let target = self.target()?;
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        for attempt in 0..=retries {
            self.send(&command_long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [HOME_POSITION, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                target,
                attempt.min(255) as u8,
            ))?;
            let got = self.recv_until(timeout, |_, m| {
                matches!(m, MavMessage::HOME_POSITION(_)).then_some(())
            })?;
            if got.is_some() {
                return Ok(self.state.home);
            }
        }
        Ok(None)
    }

    /// Reads parameter `name` (retried); [`LinkError::Param`] when the vehicle
    /// does not answer (it has no such parameter).
    pub fn param_get(&mut self, name: &str) -> Result<f64, LinkError> {
        let v = self.vehicle()?;
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        let id = param_id(name);
        for _ in 0..=retries.min(2) {
            self.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: v.sysid,
                target_component: v.compid,
                param_id: id.into(),
            }))?;
            let got = self.recv_until(timeout, |_, m| match m {
                MavMessage::PARAM_VALUE(p) if p.param_id.as_slice() == id.as_slice() => {
                    Some(param_value(v.flavour, p))
                }
                _ => None,
            })?;
            if let Some(value) = got {
                return Ok(value);
            }
        }
        Err(LinkError::Param {
            name: name.to_string(),
            reason: format!(
                "no PARAM_VALUE after {} requests: the {:?} vehicle has no such parameter",
                retries.min(2) + 1,
                v.flavour
            ),
        })
    }

    /// Waits `d` while receiving (keeps the state current).
    pub fn idle(&mut self, d: Duration) -> Result<(), LinkError> {
        let end = std::time::Instant::now() + d;
        while std::time::Instant::now() < end {
            self.recv_timeout(Duration::from_millis(20))?;
        }
        Ok(())
    }
}
