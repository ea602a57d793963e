#![no_main]
//! The LAS / LAZ reader on arbitrary bytes (first byte: even → .las, odd → .laz).
use libfuzzer_sys::fuzz_target;

#[path = "cloud_common.rs"]
mod cloud_common;

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    cloud_common::read_as(if sel % 2 == 0 { "las" } else { "laz" }, rest);
});
