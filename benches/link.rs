//! Link benchmarks over loopback against the in-process emulator
//! (`cargo bench --bench link`):
//!
//! - upload + verified download of a 300-item mission (issue target ≤ 0.5 s);
//! - a 2 s, 50 Hz offboard stream; the period jitter (standard deviation) is
//!   printed to stderr (issue target ≤ 2 ms).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMissionType;
use scanplan::frames::{Geodetic, LocalFrame};
use scanplan::link::offboard::StreamConfig;
use scanplan::link::Link;
use scanplan::mavlink_out::mission::MissionItem;
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{build_mission, resample, Flavour, MissionConfig, SetpointConfig};
use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

fn main() {
    divan::main();
}

fn frame() -> LocalFrame {
    LocalFrame::new(Geodetic {
        lat_deg: 47.655,
        lon_deg: -122.308,
        alt_amsl_m: 30.0,
    })
}

struct Emu {
    stop: Arc<AtomicBool>,
    port: u16,
}

impl Drop for Emu {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn emu(tick_s: f64, tweak: impl FnOnce(&mut SimConfig)) -> Emu {
    let mut cfg = SimConfig::new(Personality::Px4);
    tweak(&mut cfg);
    let listen = ListenAddr::UdpIn("127.0.0.1:0".parse().unwrap());
    let mut scfg = ServerConfig::new(listen);
    scfg.tick_s = tick_s;
    let mut server = Server::bind(scfg, Sim::new(cfg)).unwrap();
    let port = server.local_addr().port();
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    std::thread::spawn(move || server.run(s));
    Emu { stop, port }
}

fn mission_300() -> Vec<MissionItem> {
    // A tight tolerance on a long orbit gives plenty of waypoints; cut to 300.
    let traj = orbit(40.0, 15.0, 600.0, 40);
    let mut cfg = MissionConfig::new(Flavour::Px4);
    cfg.max_deviation_m = 0.005;
    let mut items = build_mission(&traj, &frame(), &cfg).unwrap().items;
    assert!(items.len() >= 300, "{} items", items.len());
    items.truncate(300);
    items
}

/// Against the emulator's default 5 ms loop (each answer waits for its next tick)
/// and a 0.5 ms loop (closer to a real autopilot's MAVLink handling).
#[divan::bench(sample_count = 5, args = [0.005, 0.0005])]
fn upload_and_verify_300_items(b: divan::Bencher, emulator_tick_s: f64) {
    let e = emu(emulator_tick_s, |_| {});
    let mut link = Link::connect(&format!("udpout:127.0.0.1:{}", e.port)).unwrap();
    link.discover(None, Duration::from_secs(5)).unwrap();
    let items = mission_300();
    b.bench_local(|| {
        link.upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
            .unwrap();
        link.verify(&items, MavMissionType::MAV_MISSION_TYPE_MISSION)
            .unwrap();
    });
}

#[divan::bench(sample_count = 3)]
fn stream_2_s_at_50_hz(b: divan::Bencher) {
    let e = emu(0.005, |c| c.prearm_settle_s = 0.5);
    let mut link = Link::connect(&format!("udpout:127.0.0.1:{}", e.port)).unwrap();
    link.discover(None, Duration::from_secs(5)).unwrap();
    link.arm(Duration::from_secs(10)).unwrap();
    link.takeoff(10.0, 30.0).unwrap();
    let traj = orbit(10.0, 10.0, 2.0, 2);
    let stream = resample(&traj, &frame(), &SetpointConfig::default()).unwrap();
    let cfg = StreamConfig {
        pre_stream_s: 0.2,
        end: scanplan::link::offboard::StreamEnd::Leave,
        ..StreamConfig::default()
    };
    let stop = AtomicBool::new(false);
    b.bench_local(|| {
        let r = link
            .stream_offboard(&stream, &frame(), &cfg, &stop)
            .unwrap();
        eprintln!(
            "50 Hz stream: mean period {:.3} ms, jitter (std) {:.3} ms, max late {:.3} ms",
            r.period_mean_ms, r.period_std_ms, r.max_late_ms
        );
    });
}
