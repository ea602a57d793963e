//! Loopback MAVLink autopilot emulator for scanplan dry runs.
//!
//! A [`sim::Sim`] is the whole vehicle — rigid-body quadrotor, personality (PX4-like or
//! ArduPilot-like), mission stores, mode machine, command handling, telemetry scheduling —
//! as a pure, steppable value: `step(dt_s)` advances simulated time and `handle(msg, header)`
//! answers one incoming MAVLink message; both return the messages the vehicle sends. Given a
//! seed and the same sequence of calls it produces the same output.
//!
//! A [`server::Server`] owns the MAVLink connection and drives a `Sim` in (sped-up) real time:
//! it receives, dispatches, sends, optionally injects faults and writes the flight log.
#![warn(missing_docs)]

pub mod error;
pub mod fault;
pub mod fence;
pub mod geo;
pub mod log;
pub mod mission;
pub mod mission_rules;
pub mod params;
pub mod personality;
pub mod serial;
pub mod server;
pub mod signing;
pub mod sim;
pub mod vehicle;

pub use error::SitlError;
pub use personality::{FlightMode, Personality};
