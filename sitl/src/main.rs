//! `scanplan-sitl`: the loopback autopilot emulator binary.
//!
//! Prints `listening on udpin:HOST:PORT` (the real port when 0 was asked) on stdout, then runs
//! until killed, until `--duration` simulated seconds, or until a TCP client disconnects.
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use scanplan_sitl::fault::FaultConfig;
use scanplan_sitl::geo::GeoPoint;
use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PersonalityArg {
    Px4,
    Ardupilot,
}

/// Loopback MAVLink autopilot emulator (PX4-like or ArduPilot-like quadrotor).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Firmware personality.
    #[arg(long, value_enum, default_value = "px4")]
    personality: PersonalityArg,
    /// Listen address: udpin:HOST:PORT, tcpin:HOST:PORT (port 0 = any free port) or
    /// serial:PATH:BAUD (a serial device or pty).
    #[arg(long, default_value = "udpin:127.0.0.1:14540")]
    listen: String,
    /// MAVLink system id.
    #[arg(long, default_value_t = 1)]
    sysid: u8,
    /// MAVLink component id.
    #[arg(long, default_value_t = 1)]
    compid: u8,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Seed of all random choices (sensor noise, injected faults).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Flight log (CSV states); events go to <stem>.events.csv next to it.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Home as LAT,LON,ALT (degrees, degrees, metres AMSL), or a scanplan
    /// `plan.json` whose take-off point (`home`) becomes the home.
    #[arg(long, value_parser = parse_home)]
    home: Option<GeoPoint>,
    /// Simulated seconds until GPS fix / EKF settle allow arming.
    #[arg(long, default_value_t = 5.0)]
    prearm_s: f64,
    /// Stop after this many simulated seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Inbound (GCS → vehicle) loss, percent.
    #[arg(long, default_value_t = 0.0)]
    loss_in: f64,
    /// Outbound (vehicle → GCS) loss, percent.
    #[arg(long, default_value_t = 0.0)]
    loss_out: f64,
    /// Inbound duplication, percent.
    #[arg(long, default_value_t = 0.0)]
    dup_in: f64,
    /// Outbound duplication, percent.
    #[arg(long, default_value_t = 0.0)]
    dup_out: f64,
    /// Inbound delay, milliseconds.
    #[arg(long, default_value_t = 0.0)]
    delay_in_ms: f64,
    /// Outbound delay, milliseconds.
    #[arg(long, default_value_t = 0.0)]
    delay_out_ms: f64,
    /// Constant wind (air velocity) as X,Y,Z in ENU m/s (x east, y north, z up).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    wind_enu_m_s: Option<[f64; 3]>,
    /// Gust standard deviation, m/s (horizontal; half of it vertical; 2 s correlation).
    #[arg(long, default_value_t = 0.0)]
    gust_m_s: f64,
    /// Position-estimate (GPS-aided) error standard deviation, m (horizontal; 1.5x vertical).
    #[arg(long, default_value_t = 0.0)]
    gps_noise_m: f64,
    /// Inbound jitter: uniform extra delay up to this, milliseconds.
    #[arg(long, default_value_t = 0.0)]
    jitter_in_ms: f64,
    /// Outbound jitter, milliseconds.
    #[arg(long, default_value_t = 0.0)]
    jitter_out_ms: f64,
    /// Inbound reordering: share of messages held back 20 ms, percent.
    #[arg(long, default_value_t = 0.0)]
    reorder_in: f64,
    /// Outbound reordering, percent.
    #[arg(long, default_value_t = 0.0)]
    reorder_out: f64,
    /// Inbound corruption (one byte flipped), percent.
    #[arg(long, default_value_t = 0.0)]
    corrupt_in: f64,
    /// Outbound corruption, percent.
    #[arg(long, default_value_t = 0.0)]
    corrupt_out: f64,
    /// MAVLink 2 signing key file: 32 raw bytes or 64 hex digits. Outgoing frames are signed;
    /// signed incoming frames must verify.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Refuse unsigned frames (needs a key, from --signing-key or a later SETUP_SIGNING).
    #[arg(long)]
    require_signing: bool,
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err("expected X,Y,Z (three finite numbers, m/s)".into()),
    }
}

fn parse_home(s: &str) -> Result<GeoPoint, String> {
    if s.ends_with(".json") {
        return home_of_plan(std::path::Path::new(s));
    }
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [lat, lon, alt] if lat.abs() <= 90.0 && lon.abs() <= 180.0 && alt.is_finite() => {
            Ok(GeoPoint {
                lat_deg: *lat,
                lon_deg: *lon,
                alt_m: *alt,
            })
        }
        _ => Err("expected LAT,LON,ALT with |LAT| <= 90 and |LON| <= 180".into()),
    }
}

/// The take-off point of a scanplan `plan.json` (`"home": {lat_deg, lon_deg, alt_amsl_m}`).
fn home_of_plan(path: &std::path::Path) -> Result<GeoPoint, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let plan: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let field = |key: &str| plan["home"][key].as_f64();
    match (field("lat_deg"), field("lon_deg"), field("alt_amsl_m")) {
        (Some(lat), Some(lon), Some(alt)) => parse_home(&format!("{lat},{lon},{alt}")),
        _ => Err(format!(
            "{}: expected a scanplan plan.json with home.lat_deg, home.lon_deg and home.alt_amsl_m",
            path.display()
        )),
    }
}

fn run(args: Args) -> Result<()> {
    if !(args.speedup > 0.0 && args.speedup.is_finite()) {
        bail!("--speedup must be a positive number, got {}", args.speedup);
    }
    if !(args.prearm_s >= 0.0 && args.prearm_s.is_finite()) {
        bail!(
            "--prearm-s must be a non-negative number, got {}",
            args.prearm_s
        );
    }
    let personality = match args.personality {
        PersonalityArg::Px4 => Personality::Px4,
        PersonalityArg::Ardupilot => Personality::ArduPilot,
    };
    let mut sim_cfg = SimConfig::new(personality);
    sim_cfg.sysid = args.sysid;
    sim_cfg.compid = args.compid;
    sim_cfg.seed = args.seed;
    sim_cfg.speedup = args.speedup;
    sim_cfg.prearm_settle_s = args.prearm_s;
    if let Some(h) = args.home {
        sim_cfg.home = h;
    }
    for (name, v) in [
        ("--gust-m-s", args.gust_m_s),
        ("--gps-noise-m", args.gps_noise_m),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            bail!("{name} must be a non-negative number, got {v}");
        }
    }
    if let Some([e, n, u]) = args.wind_enu_m_s {
        // ENU on the command line, NED inside the vehicle.
        sim_cfg.wind_ned_m_s = nalgebra::Vector3::new(n, e, -u);
    }
    sim_cfg.gust_m_s = args.gust_m_s;
    sim_cfg.gps_noise_m = args.gps_noise_m;
    let listen: ListenAddr = args.listen.parse()?;
    let mut cfg = ServerConfig::new(listen);
    cfg.log = args.log.clone();
    cfg.max_sim_s = args.duration;
    // One direction's fault flags, delays in ms on the command line.
    let fault = |[loss_pct, dup_pct, delay_ms, jitter_ms, reorder_pct, corrupt_pct]: [f64; 6]| {
        FaultConfig {
            loss_pct,
            dup_pct,
            delay_s: delay_ms / 1000.0,
            jitter_s: jitter_ms / 1000.0,
            reorder_pct,
            corrupt_pct,
            ..Default::default()
        }
    };
    cfg.fault_in = fault([
        args.loss_in,
        args.dup_in,
        args.delay_in_ms,
        args.jitter_in_ms,
        args.reorder_in,
        args.corrupt_in,
    ]);
    cfg.fault_out = fault([
        args.loss_out,
        args.dup_out,
        args.delay_out_ms,
        args.jitter_out_ms,
        args.reorder_out,
        args.corrupt_out,
    ]);
    cfg.signing = scanplan_sitl::signing::SigningConfig {
        key: match &args.signing_key {
            Some(p) => Some(scanplan_sitl::signing::load_key(p)?),
            None => None,
        },
        require: args.require_signing,
    };
    let mut server = Server::bind(cfg, Sim::new(sim_cfg)).context("starting the emulator")?;
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "listening on {}", server.local_url())?;
        out.flush()?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let summary = server.run(stop).context("running the emulator")?;
    eprintln!(
        "scanplan-sitl: stopped after {:.1} s simulated; {} received, {} sent",
        summary.sim_s, summary.received, summary.sent
    );
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("scanplan-sitl: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
