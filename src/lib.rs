//! scanplan: plans camera flights for 3D reconstruction and speaks MAVLink.
//!
//! The library is a chain of stages, each a module with plain values in and out
//! (see `ARCHITECTURE.md`):
//!
//! ```text
//! Mission (toml) ─► Scene {cloud, ground, clusters, keep_outs} ─► ...
//! ```
//!
//! Frames: the planning frame is local ENU in metres (x east, y north, z up) at the
//! mission's geodetic origin.
#![warn(missing_docs)]

pub mod compare;
pub mod cover;
pub mod dryrun;
pub mod flight;
pub mod font;
pub mod frames;
pub mod link;
pub mod mavlink_out;
pub mod mission;
pub mod output;
pub mod plan;
pub mod progress;
pub mod reconstruct;
pub mod report;
pub mod safety;
pub mod scene;
pub mod spatial;
pub mod traj;
pub mod vehicle;
pub mod views;
pub mod waypoint_flight;
