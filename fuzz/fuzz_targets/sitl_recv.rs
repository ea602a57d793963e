#![no_main]
//! The emulator's receive path: frames parsed from arbitrary bytes (MAVLink 1
//! and 2, unknown ids and bad CRCs skipped as the server skips them) handed
//! to `Sim::handle`, with the vehicle stepped between messages.
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let p = if sel % 2 == 0 {
        Personality::Px4
    } else {
        Personality::ArduPilot
    };
    let mut sim = Sim::new(SimConfig::new(p));
    let mut reader = mavlink::MavlinkReader::new(rest);
    for _ in 0..10_000 {
        match reader.read_any_message::<MavMessage>() {
            Ok((header, msg)) => {
                let _ = sim.handle(&msg, &header);
                let _ = sim.step(0.02);
            }
            Err(MessageReadError::Io(_)) => break, // end of input
            Err(_) => continue,                    // bad CRC / unknown id: skipped
        }
    }
    // Let whatever was started run on a little.
    for _ in 0..50 {
        let _ = sim.step(0.1);
    }
});
