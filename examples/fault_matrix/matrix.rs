//! The mission-transfer fault matrix: for each fault setting of the emulator's link, seeded
//! runs of "upload mission A + verify, then upload mission B + verify" between our [`Link`]
//! and an in-process `scanplan-sitl` (PX4 on even seeds, ArduPilot on odd ones).
//!
//! Each run is classified by the B transfer:
//! - **verified**: upload and verifying download of B succeeded, and the emulator's active
//!   mission at the end is B;
//! - **clean failure**: a typed [`LinkError`] (timeout after bounded retries, an error
//!   MISSION_ACK, …) and the emulator's active mission is one of the missions it had before or
//!   was sent (empty, A, B) — never a partial or mixed one;
//! - **other**: anything else (reported success with a different active mission, a partial
//!   mission, a verification mismatch).
//!
//! Shared by `examples/fault_matrix/main.rs` (full matrix) and the integration tests
//! (reduced matrix).
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMissionType, MISSION_ITEM_INT_DATA};
use scanplan::frames::{Geodetic, LocalFrame};
use scanplan::link::{Link, LinkConfig, LinkError};
use scanplan::mavlink_out::mission::MissionItem;
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{build_mission, Flavour, MissionConfig};
use scanplan_sitl::fault::FaultConfig;
use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

/// One fault setting (the same faults in both directions unless named otherwise).
#[derive(Debug, Clone)]
pub struct Setting {
    /// Printed name.
    pub name: String,
    /// Faults on frames the vehicle receives.
    pub fault_in: FaultConfig,
    /// Faults on frames the vehicle sends.
    pub fault_out: FaultConfig,
}

fn both(name: &str, f: FaultConfig) -> Setting {
    Setting {
        name: name.to_string(),
        fault_in: f,
        fault_out: f,
    }
}

fn loss(pct: f64) -> FaultConfig {
    FaultConfig {
        loss_pct: pct,
        ..Default::default()
    }
}

/// The full matrix.
pub fn settings() -> Vec<Setting> {
    let mut v = vec![both("clean", FaultConfig::default())];
    for pct in [5.0, 10.0, 20.0, 30.0] {
        v.push(both(&format!("loss {pct}% both ways"), loss(pct)));
    }
    v.push(both(
        "dup 10% both ways",
        FaultConfig {
            dup_pct: 10.0,
            ..Default::default()
        },
    ));
    v.push(both(
        "dup 30% both ways",
        FaultConfig {
            dup_pct: 30.0,
            ..Default::default()
        },
    ));
    v.push(both(
        "reorder 10% (+20 ms) both ways",
        FaultConfig {
            reorder_pct: 10.0,
            ..Default::default()
        },
    ));
    v.push(both(
        "reorder 30% + jitter 10 ms",
        FaultConfig {
            reorder_pct: 30.0,
            jitter_s: 0.010,
            ..Default::default()
        },
    ));
    v.push(both(
        "delay 20 ms + jitter 20 ms",
        FaultConfig {
            delay_s: 0.020,
            jitter_s: 0.020,
            ..Default::default()
        },
    ));
    v.push(both(
        "corrupt 5% both ways",
        FaultConfig {
            corrupt_pct: 5.0,
            ..Default::default()
        },
    ));
    v.push(both(
        "loss 10 + dup 10 + reorder 10",
        FaultConfig {
            loss_pct: 10.0,
            dup_pct: 10.0,
            reorder_pct: 10.0,
            ..Default::default()
        },
    ));
    v
}

/// Protocol timing used in the matrix: the protocol's retry counts, short waits (loopback).
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Our per-wait timeout.
    pub gcs_timeout: Duration,
    /// The emulator's re-request timeout, seconds.
    pub vehicle_retry_s: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            gcs_timeout: Duration::from_millis(120),
            vehicle_retry_s: 0.05,
        }
    }
}

/// How one run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Verified identical mission, and the emulator has it.
    Verified,
    /// A typed error (kind, message); the emulator's active mission is a whole one (empty,
    /// A or B).
    Clean(String, String),
    /// Anything else.
    Other(String),
}

/// The two missions of a run, per flavour.
pub struct Missions {
    px4: (Vec<MissionItem>, Vec<MissionItem>),
    ardupilot: (Vec<MissionItem>, Vec<MissionItem>),
}

fn frame() -> LocalFrame {
    LocalFrame::new(Geodetic {
        lat_deg: 47.655,
        lon_deg: -122.308,
        alt_amsl_m: 30.0,
    })
}

impl Missions {
    /// A (orbit r = 20 m) and B (orbit r = 30 m, more views) for both flavours.
    pub fn new() -> Self {
        let plan = |f: Flavour, r: f64, views: usize| {
            let mut c = MissionConfig::new(f);
            c.max_deviation_m = 3.0;
            // A fixed, valid orbit: building it cannot fail.
            build_mission(&orbit(r, 10.0, 60.0, views), &frame(), &c)
                .map(|p| p.items)
                .unwrap_or_default()
        };
        Self {
            px4: (plan(Flavour::Px4, 20.0, 2), plan(Flavour::Px4, 30.0, 4)),
            ardupilot: (
                plan(Flavour::ArduPilot, 20.0, 2),
                plan(Flavour::ArduPilot, 30.0, 4),
            ),
        }
    }

    /// Item counts (A, B) of the PX4 missions.
    pub fn sizes(&self) -> (usize, usize) {
        (self.px4.0.len(), self.px4.1.len())
    }
}

impl Default for Missions {
    fn default() -> Self {
        Self::new()
    }
}

/// Whether the emulator's stored list equals `expected` (ArduPilot seq 0 = home: command only).
fn same(stored: &[MISSION_ITEM_INT_DATA], expected: &[MissionItem], ardupilot: bool) -> bool {
    stored.len() == expected.len()
        && stored.iter().zip(expected).enumerate().all(|(i, (s, e))| {
            let s = MissionItem::from_mavlink(s);
            if i == 0 && ardupilot {
                s.command == e.command
            } else {
                let flavour = if ardupilot {
                    scanplan::mavlink_out::Flavour::ArduPilot
                } else {
                    scanplan::mavlink_out::Flavour::Px4
                };
                scanplan::link::stored::compare(
                    e,
                    &s,
                    flavour,
                    mavlink::dialects::ardupilotmega::MavMissionType::MAV_MISSION_TYPE_MISSION,
                )
                .is_ok()
            }
        })
}

fn kind(e: &LinkError) -> String {
    match e {
        LinkError::Timeout { .. } => "timeout".into(),
        LinkError::MissionRejected { result, .. } => format!("{result:?}"),
        LinkError::MissionProtocol { .. } => "protocol".into(),
        LinkError::NoVehicle { .. } => "no vehicle".into(),
        LinkError::VerifyMismatch { .. } => "verify mismatch".into(),
        LinkError::CommandRejected { .. } => "command rejected".into(),
        other => format!("{other}"),
    }
}

/// One seeded run.
pub fn run_one(setting: &Setting, seed: u64, missions: &Missions, timing: Timing) -> Outcome {
    let ardupilot = seed % 2 == 1;
    let (personality, (a, b)) = if ardupilot {
        (Personality::ArduPilot, &missions.ardupilot)
    } else {
        (Personality::Px4, &missions.px4)
    };
    let mut sim_cfg = SimConfig::new(personality);
    sim_cfg.seed = seed;
    sim_cfg.mission_retry_timeout_s = timing.vehicle_retry_s;
    let listen = ListenAddr::UdpIn(SocketAddr::from(([127, 0, 0, 1], 0)));
    let mut cfg = ServerConfig::new(listen);
    cfg.fault_in = setting.fault_in;
    cfg.fault_out = setting.fault_out;
    let mut server = match Server::bind(cfg, Sim::new(sim_cfg)) {
        Ok(s) => s,
        Err(e) => return Outcome::Other(format!("emulator bind: {e}")),
    };
    let port = server.local_addr().port();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let th = std::thread::spawn(move || {
        let r = server.run(s2);
        (r.map(|_| ()), server.sim().missions().mission().to_vec())
    });
    let link_cfg = LinkConfig {
        timeout: timing.gcs_timeout,
        ..LinkConfig::default()
    };
    let result = (|| -> Result<(), LinkError> {
        let mut link = Link::connect_with(&format!("udpout:127.0.0.1:{port}"), link_cfg)?;
        link.discover(None, Duration::from_secs(3))?;
        let t = MavMissionType::MAV_MISSION_TYPE_MISSION;
        // Phase A: its result does not matter, only that it leaves a whole mission.
        if link.upload(a, t).is_ok() {
            let _ = link.verify(a, t);
        }
        link.upload(b, t)?;
        link.verify(b, t)?;
        Ok(())
    })();
    stop.store(true, Ordering::Relaxed);
    let (run, stored) = match th.join() {
        Ok(x) => x,
        Err(_) => return Outcome::Other("emulator thread panicked".into()),
    };
    if let Err(e) = run {
        return Outcome::Other(format!("emulator: {e}"));
    }
    let is_b = same(&stored, b, ardupilot);
    let whole = stored.is_empty() || is_b || same(&stored, a, ardupilot);
    match result {
        Ok(()) if is_b => Outcome::Verified,
        Ok(()) => Outcome::Other(format!(
            "verified, but the emulator holds {} items, not B",
            stored.len()
        )),
        Err(e @ LinkError::VerifyMismatch { .. }) => Outcome::Other(format!("{e}")),
        Err(e) if whole => Outcome::Clean(kind(&e), e.to_string()),
        Err(e) => Outcome::Other(format!(
            "{e}; and the emulator holds a partial mission of {} items",
            stored.len()
        )),
    }
}

/// Totals of one setting.
#[derive(Debug, Clone)]
pub struct Row {
    /// The setting's name.
    pub setting: String,
    /// Runs made.
    pub runs: u64,
    /// Verified runs.
    pub verified: u64,
    /// Clean failures.
    pub clean: u64,
    /// Anything else.
    pub other: u64,
    /// Clean failure kinds with counts.
    pub failure_kinds: BTreeMap<String, u64>,
    /// Descriptions of the first "other" runs.
    pub other_examples: Vec<String>,
    /// Messages of the first clean failures.
    pub clean_examples: Vec<String>,
    /// Wall seconds for the setting.
    pub elapsed_s: f64,
}

/// `runs` seeded runs (seeds 0..runs) of `setting`, `threads` at a time.
pub fn run_setting(
    setting: &Setting,
    runs: u64,
    threads: usize,
    missions: &Missions,
    timing: Timing,
) -> Row {
    let t0 = Instant::now();
    let next = AtomicU64::new(0);
    let outcomes = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let seed = next.fetch_add(1, Ordering::Relaxed);
                if seed >= runs {
                    break;
                }
                let o = run_one(setting, seed, missions, timing);
                if let Ok(mut v) = outcomes.lock() {
                    v.push((seed, o));
                }
            });
        }
    });
    let mut outcomes = outcomes.into_inner().unwrap_or_default();
    outcomes.sort_by_key(|(s, _)| *s);
    let mut row = Row {
        setting: setting.name.clone(),
        runs,
        verified: 0,
        clean: 0,
        other: 0,
        failure_kinds: BTreeMap::new(),
        other_examples: Vec::new(),
        clean_examples: Vec::new(),
        elapsed_s: 0.0,
    };
    for (seed, o) in outcomes {
        match o {
            Outcome::Verified => row.verified += 1,
            Outcome::Clean(k, msg) => {
                row.clean += 1;
                if row.clean_examples.len() < 3 {
                    row.clean_examples.push(format!("seed {seed}: {msg}"));
                }
                *row.failure_kinds.entry(k).or_default() += 1;
            }
            Outcome::Other(d) => {
                row.other += 1;
                if row.other_examples.len() < 3 {
                    row.other_examples.push(format!("seed {seed}: {d}"));
                }
            }
        }
    }
    row.elapsed_s = t0.elapsed().as_secs_f64();
    row
}

/// The rows as a Markdown table.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| setting | runs | verified | clean failures | anything else | failure kinds | wall s |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let kinds: Vec<String> = r
            .failure_kinds
            .iter()
            .map(|(k, n)| format!("{k} ×{n}"))
            .collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} |\n",
            r.setting,
            r.runs,
            r.verified,
            r.clean,
            r.other,
            if kinds.is_empty() {
                "–".into()
            } else {
                kinds.join(", ")
            },
            r.elapsed_s
        ));
    }
    for r in rows {
        for e in &r.other_examples {
            s.push_str(&format!("\n{}: {e}", r.setting));
        }
    }
    s
}
