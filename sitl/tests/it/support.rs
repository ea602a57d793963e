//! Set-up shared by the integration tests (`it.rs` and its `soak` module): the ground
//! station's identity and first messages, MAVLink clients on loopback, and in-process
//! emulators run on a thread of their own.
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::*;
use mavlink::MavConnection;
use scanplan_sitl::server::{RunSummary, Server};
use scanplan_sitl::SitlError;

/// A MAVLink connection shared between threads.
pub type Conn = Arc<dyn MavConnection<MavMessage> + Send + Sync>;

// The messages the vehicle's unit tests build the same way.
#[path = "../../src/sim/test_support.rs"]
mod messages;
pub use messages::{command_long, item, mission_count, GCS};

/// The ground station's HEARTBEAT.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A COMMAND_LONG to system 1, component 1, first transmission.
pub fn command(p: [f32; 7], command: MavCmd) -> MavMessage {
    command_long(command, p, 0)
}

/// The port of a bound address such as `udpin:127.0.0.1:14550`.
pub fn port_of(url: &str) -> u16 {
    url.rsplit(':')
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {url:?}"))
}

/// A MAVLink 2 `udpout` client of the emulator listening on 127.0.0.1:`port`.
pub fn udp_client(port: u16) -> Conn {
    let mut c =
        mavlink::connect::<MavMessage>(&format!("udpout:127.0.0.1:{port}")).expect("udpout");
    c.set_protocol_version(mavlink::MavlinkVersion::V2);
    Arc::new(c)
}

/// A MAVLink 2 `tcpout` client of the emulator listening on 127.0.0.1:`port`, retrying the
/// connection for up to 5 s.
pub fn tcp_client(port: u16) -> Conn {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        match mavlink::connect::<MavMessage>(&format!("tcpout:127.0.0.1:{port}")) {
            Ok(mut c) => {
                c.set_protocol_version(mavlink::MavlinkVersion::V2);
                return Arc::new(c);
            }
            Err(e) if Instant::now() > end => panic!("tcp connect: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Runs a bound in-process emulator on its own thread until `stop` is set.
pub fn serve(server: Server, stop: Arc<AtomicBool>) -> JoinHandle<Result<RunSummary, SitlError>> {
    std::thread::spawn(move || {
        let mut server = server;
        server.run(stop)
    })
}
