#![no_main]
//! The PLY reader on arbitrary bytes.
use libfuzzer_sys::fuzz_target;

#[path = "cloud_common.rs"]
mod cloud_common;

fuzz_target!(|data: &[u8]| {
    cloud_common::read_as("ply", data);
});
