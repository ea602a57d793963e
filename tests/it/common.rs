//! Set-up shared by the test modules: the emulator in-process, a hand-scripted
//! raw-UDP vehicle, pymavlink, the `scanplan` binary, the built-in mission and
//! its target zone.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use nalgebra::Point3;
use scanplan::frames::{Geodetic, LocalFrame};
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{resample, SetpointConfig, SetpointStream};
use scanplan::scene::keepout::KeepOutKind;
use scanplan::scene::pipeline::Scene;
use scanplan::traj::PlannedView;
use scanplan_sitl::server::{ListenAddr, RunSummary, Server, ServerConfig};
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

/// The emulator's home: the origin of the link tests' plans.
pub fn frame() -> LocalFrame {
    LocalFrame::new(Geodetic {
        lat_deg: 47.655,
        lon_deg: -122.308,
        alt_amsl_m: 30.0,
    })
}

/// The ground station's address for an emulator on 127.0.0.1 `port`.
pub fn udpout(port: u16) -> String {
    format!("udpout:127.0.0.1:{port}")
}

/// An in-process emulator on 127.0.0.1 (UDP, port 0), stopped on drop; its
/// thread hands back a `T` made from the run summary and the stopped server.
pub struct Emulator<T = ()> {
    /// Set to stop the emulator.
    pub stop: Arc<AtomicBool>,
    /// Set to cut the emulator's link (it keeps simulating).
    pub cut: Arc<AtomicBool>,
    /// Its UDP port.
    pub port: u16,
    /// The emulator thread (None once joined).
    pub thread: Option<JoinHandle<T>>,
}

impl Emulator {
    /// With the defaults of `personality`.
    pub fn new(personality: Personality) -> Self {
        Self::new_with(personality, |_| {}, |_| {})
    }

    /// With its simulation and server settings changed by `sim` and `server`.
    pub fn new_with(
        personality: Personality,
        sim: impl FnOnce(&mut SimConfig),
        server: impl FnOnce(&mut ServerConfig),
    ) -> Self {
        Self::spawn(personality, sim, server, |_, _| ())
    }
}

impl<T: Send + 'static> Emulator<T> {
    /// [`Emulator::new_with`] whose thread ends with `finish(summary, server)`.
    pub fn spawn(
        personality: Personality,
        sim: impl FnOnce(&mut SimConfig),
        server: impl FnOnce(&mut ServerConfig),
        finish: impl FnOnce(RunSummary, &Server) -> T + Send + 'static,
    ) -> Self {
        let mut cfg = SimConfig::new(personality);
        sim(&mut cfg);
        let mut scfg = ServerConfig::new(ListenAddr::UdpIn("127.0.0.1:0".parse().unwrap()));
        server(&mut scfg);
        let mut s = Server::bind(scfg, Sim::new(cfg)).expect("bind emulator");
        let port = s.local_addr().port();
        let cut = s.link_cut();
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let thread = std::thread::spawn(move || {
            let r = s.run(s2).expect("emulator run");
            finish(r, &s)
        });
        Self {
            stop,
            cut,
            port,
            thread: Some(thread),
        }
    }

    /// Stops the emulator and returns what its thread made.
    pub fn finish(mut self) -> T {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().expect("emulator thread")
    }
}

impl<T> Drop for Emulator<T> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A hand-scripted vehicle on a raw UDP socket of 127.0.0.1 (port 0), system
/// 1: a PX4 quadrotor HEARTBEAT every 300 ms, AUTOPILOT_VERSION (MISSION_INT)
/// on MAV_CMD_REQUEST_MESSAGE, and every other frame it receives given to
/// `on_frame(state, frame, send)` until the returned flag is set. The thread
/// returns the final state.
pub fn raw_vehicle<S: Send + 'static>(
    mut state: S,
    mut on_frame: impl FnMut(&mut S, &MavMessage, &dyn Fn(&MavMessage)) + Send + 'static,
) -> (u16, Arc<AtomicBool>, JoinHandle<S>) {
    use mavlink::dialects::ardupilotmega::*;
    use mavlink::MavConnection;
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = sock.local_addr().unwrap().port();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let th = std::thread::spawn(move || {
        let conn = mavlink::UdpConfig::from_socket(sock, mavlink::UdpMode::Udpin)
            .unwrap()
            .read_timeout(Duration::from_millis(20));
        let conn = mavlink::Connectable::connect::<MavMessage>(&conn).unwrap();
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        let send = |m: &MavMessage| {
            let _ = conn.send(&h, m);
        };
        let mut last_hb = Instant::now() - Duration::from_secs(1);
        while !s2.load(Ordering::Relaxed) {
            if last_hb.elapsed() > Duration::from_millis(300) {
                send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: 0,
                    mavtype: MavType::MAV_TYPE_QUADROTOR,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                    base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    system_status: MavState::MAV_STATE_STANDBY,
                    mavlink_version: 3,
                }));
                last_hb = Instant::now();
            }
            let Ok((_, m)) = conn.recv() else { continue };
            match m {
                MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                    send(&MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
                        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                        ..AUTOPILOT_VERSION_DATA::DEFAULT
                    }));
                }
                m => on_frame(&mut state, &m, &send),
            }
        }
        state
    });
    (port, stop, th)
}

/// `msg` as the bytes of one MAVLink 2 frame from system 255, component 190, sequence 7.
pub fn frame_bytes(msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 7,
        },
        msg,
    );
    raw.raw_bytes().to_vec()
}

// The emulator's interop tests ask the same question of python3.
#[path = "../../sitl/tests/it/pymavlink.rs"]
mod pymavlink_check;

/// Whether python3 can import pymavlink (the independent MAVLink side); pip
/// installs it once if not. Says so on stderr when the interop tests skip.
pub fn pymavlink() -> bool {
    pymavlink_check::pymavlink_available()
}

/// Arms the vehicle on `link`, takes off to 10 m and returns the setpoints of a
/// 30 s orbit of 10 m radius at 10 m to stream next (the offboard-loss tests).
pub fn airborne_orbit_stream(link: &mut scanplan::link::Link) -> SetpointStream {
    link.arm(Duration::from_secs(10)).unwrap();
    link.takeoff(10.0, 30.0).unwrap();
    resample(
        &orbit(10.0, 10.0, 30.0, 0),
        &frame(),
        &SetpointConfig::default(),
    )
    .unwrap()
}

/// Asserts that a finished command exited 0; its status, stdout and stderr are the
/// message otherwise.
pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A script of `tests/it/py/`.
pub fn py_script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/it/py")
        .join(name)
}

/// The `scanplan` binary.
pub fn scanplan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_scanplan"))
}

/// `scanplan plan dir/mission.toml --out dir/out ARGS` on `mission_text`:
/// (output, stdout, stderr).
pub fn plan_cli(dir: &Path, mission_text: &str, args: &[&str]) -> (Output, String, String) {
    let m = dir.join("mission.toml");
    std::fs::write(&m, mission_text).unwrap();
    let r = scanplan()
        .arg("plan")
        .arg(&m)
        .arg("--out")
        .arg(dir.join("out"))
        .args(args)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&r.stdout).into_owned();
    let err = String::from_utf8_lossy(&r.stderr).into_owned();
    (r, out, err)
}

/// `scanplan export --trajectory OUT/trajectory.csv --out EXP` succeeds and
/// rebuilds the `mission.plan` of the plan output `out`.
pub fn export_rebuilds_the_mission(out: &Path, exp: &Path) {
    let r = scanplan()
        .args(["export", "--trajectory"])
        .arg(out.join("trajectory.csv"))
        .arg("--out")
        .arg(exp)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(
        std::fs::read_to_string(exp.join("mission.plan")).unwrap(),
        std::fs::read_to_string(out.join("mission.plan")).unwrap(),
        "export --trajectory rebuilds the same mission"
    );
}

/// `missions/builtin.toml` with `section` (TOML text) added before its `[output]`.
pub fn builtin_toml_with(section: &str) -> String {
    let root = env!("CARGO_MANIFEST_DIR");
    std::fs::read_to_string(format!("{root}/missions/builtin.toml"))
        .unwrap()
        .replace("[output]", &format!("{section}\n\n[output]"))
}

/// The centre of `scene`'s target zone and its largest semi-axis, m.
pub fn target_zone(scene: &Scene) -> (Point3<f64>, f64) {
    let target = scene
        .keep_outs
        .iter()
        .find(|k| k.kind == KeepOutKind::Target)
        .expect("a target zone");
    let reach = target
        .ellipsoid
        .semi_axes_m
        .iter()
        .copied()
        .fold(0.0, f64::max);
    (Point3::from(target.ellipsoid.centre_m), reach)
}

/// Four views 90° apart (from 0.3 rad) on a ring of `radius_m` about `c`, at
/// the height max(c.z, 4 m), looking at `c`.
pub fn ring_of_four_views(c: Point3<f64>, radius_m: f64) -> Vec<PlannedView> {
    let z = c.z.max(4.0);
    (0..4)
        .map(|i| {
            let a = std::f64::consts::FRAC_PI_2 * i as f64 + 0.3;
            PlannedView {
                position_m: Point3::new(c.x + radius_m * a.cos(), c.y + radius_m * a.sin(), z),
                look_at_m: c,
            }
        })
        .collect()
}
