//! The one integration-test binary of scanplan (one binary: each relinks the stack).
//! Each stage has its own module here.

use std::path::PathBuf;

mod catalogue;
mod cli;
mod common;
mod compare;
mod cover;
mod dryrun;
mod mavlink;
mod plan;
mod plan_triggered;
mod readme;
mod reconstruct;
mod refusal;
mod report_view;
mod robustness;
mod safety;
mod scene;
mod scene_defaults;
mod scene_io;
mod security;
mod shape;
mod synthetic;
mod traj;
mod views;

/// A file under `../shared/data` (read-only test data).
pub fn data(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")).join(rel)
}
