//! `scanplan`: the command line. Parses arguments into a validated mission and
//! calls the library's stages; nothing else happens here.
//!
//! Exit codes: 0 success; 2 for any error (bad input, a refused plan, an
//! output that could not be written), with a message naming the file, field
//! or value; 3 when a dry run's flight misses the planned coverage by more
//! than the margin; 4 when the command succeeded but the plan it made is the
//! waypoint fallback, not the SCvx trajectory (`--strict` refuses instead).
//! Outputs are written atomically, so a failed run leaves none.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use scanplan::cover::Method;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use scanplan::flight;
use scanplan::frames::{AltitudeFrame, LocalFrame};
use scanplan::link::offboard::{StreamConfig, StreamEnd};
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{Flavour, MissionConfig, MissionEnd, SetpointConfig};
use scanplan::mission::Mission;
use scanplan::{scene, views};

#[derive(Parser)]
#[command(
    name = "scanplan",
    version,
    about = "Plan camera flights for 3D reconstruction and fly them over MAVLink"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// More log output on stderr (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole job on the built-in default scene and write its outputs.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Print one JSON object {scene, views, plan, dry_run} instead of text.
        #[arg(long)]
        json: bool,
        /// How the plan is flown on the emulator.
        #[command(flatten)]
        dry: DryRunArgs,
    },
    /// Plan MISSION, then fly it on the in-process emulator (or --connect) and
    /// compare the flight with the plan: tracking, captures, recomputed coverage
    /// (exit 3 when the flight misses the planned coverage by more than the margin).
    DryRun {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output folder (default: the mission's output.dir + /plan); the flight goes to DIR/dryrun.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print one JSON object {plan, dry_run} instead of text.
        #[arg(long)]
        json: bool,
        /// How the plan is flown.
        #[command(flatten)]
        dry: DryRunArgs,
        /// Refuse (exit 2) when the SCvx trajectory cannot be used, instead of
        /// flying the waypoint fallback (exit 4).
        #[arg(long)]
        strict: bool,
    },
    /// Views stage: surface cells, candidate views, visibility (matrix A) and the set cover.
    Views {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output folder (default: the mission's output.dir); files go to DIR/views.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Set-cover method: greedy, sip, lagrangian or exact (default: views.method).
        #[arg(long)]
        method: Option<String>,
        /// Print the report as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Solve a set-cover instance (OR-Library format).
    Cover(scanplan::cover::cli::CoverArgs),
    /// Build the mission and setpoint stream and write .plan, .waypoints, CSV, GeoJSON, KML.
    Export {
        #[command(flatten)]
        plan: PlanArgs,
        /// Output folder.
        #[arg(long, default_value = "out/flight")]
        out: PathBuf,
    },
    /// Upload the mission to a vehicle and verify it by download.
    Upload {
        #[command(flatten)]
        plan: PlanArgs,
        #[command(flatten)]
        link: LinkArgs,
    },
    /// Upload, verify, arm and start the mission.
    Fly {
        #[command(flatten)]
        plan: PlanArgs,
        #[command(flatten)]
        link: LinkArgs,
        /// Then watch the flight until the last item is reached; leaving the mission mode or
        /// losing telemetry (3 s) is an error.
        #[arg(long)]
        watch: bool,
    },
    /// Arm, take off and stream the trajectory as offboard setpoints.
    Stream {
        #[command(flatten)]
        plan: PlanArgs,
        #[command(flatten)]
        link: LinkArgs,
        /// Send SET_POSITION_TARGET_GLOBAL_INT (relative altitude) instead of _LOCAL_NED.
        #[arg(long)]
        global: bool,
        /// What the vehicle does when the stream ends (or Ctrl-C stops it).
        #[arg(long, value_enum, default_value = "hold")]
        at_end: StreamEnd,
    },
    /// The vehicle's mission list: clear it, or choose the item it flies next.
    Mission {
        #[command(subcommand)]
        action: MissionAction,
    },
    /// Plan: scene → views → cover → tour → SCvx trajectory → verification; writes
    /// trajectory.csv, plan.json and the MAVLink exports. When the SCvx plan
    /// cannot be used, the waypoint fallback through the same views is written
    /// instead if it passes the safety gate (exit 4); otherwise (or with
    /// --strict) exit 2 and only plan_refused.json, saying why and what to change.
    Plan {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output folder (default: the mission's output.dir + /plan).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print plan.json to stdout instead of text.
        #[arg(long)]
        json: bool,
        /// Autopilot flavour of the exported mission.
        #[arg(long, default_value = "px4")]
        flavour: Flavour,
        /// SCvx nodes per view (N = max(trajectory.nodes, this · waypoints + 2); default 10).
        #[arg(long)]
        nodes_per_view: Option<usize>,
        /// Refuse (exit 2) when the SCvx trajectory cannot be used, instead of
        /// writing the waypoint fallback (exit 4).
        #[arg(long)]
        strict: bool,
    },
    /// Our plan against a survey, orbits and a structure scan on the same scene: table + plots + report.html.
    Compare {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output folder (default: the mission's output.dir); files go to DIR/compare.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print compare.json to stdout instead of the table.
        #[arg(long)]
        json: bool,
        /// Also fly every plan (ours and each baseline) on the in-process
        /// emulator and report the flown figures beside the modelled ones.
        #[arg(long)]
        fly: bool,
        /// With --fly: emulator speed-up (simulated seconds per wall second, 0.1..=100).
        #[arg(long, default_value_t = 10.0)]
        speedup: f64,
        /// With --fly: emulator personality (and mission flavour).
        #[arg(long, default_value = "px4")]
        personality: Flavour,
        /// With --fly: hold at each baseline image waypoint, s (QGC practice: 0).
        #[arg(long, default_value_t = 0.0)]
        baseline_hold_s: f64,
        /// With --fly: hold at each of our view waypoints, s (as the baselines: 0; the dry run holds 1 s).
        #[arg(long, default_value_t = 0.0)]
        ours_hold_s: f64,
    },
    /// Photogrammetry check: render the images each plan takes (ours and the
    /// baselines of `compare`) and reconstruct them with COLMAP, free SfM and
    /// triangulation from the planned poses; completeness and accuracy
    /// against the target's points. Needs `colmap` (apt-get install colmap).
    ReconstructCheck {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output folder (default: the mission's output.dir); files go to DIR/reconstruct/PLAN.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Plans to check, comma-separated: ours, survey, orbits, structure_scan (default: all).
        #[arg(long, value_delimiter = ',')]
        plans: Vec<String>,
        /// Rendered image width, pixels.
        #[arg(long, default_value_t = 1280)]
        width_px: u32,
        /// SIFT features per image at most.
        #[arg(long, default_value_t = 4096)]
        max_features: usize,
        /// Images each image is matched with (all pairs up to 40 images).
        #[arg(long, default_value_t = 20)]
        neighbours: usize,
        /// Print reconstruct.json to stdout instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Scene stage: read the cloud, remove ground, cluster, pick the target, build keep-outs.
    Scene {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output folder (default: the mission's output.dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the summary as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Ground filter alone: writes ground.ply and non_ground.ply.
    Ground {
        /// Mission file (.toml) or point cloud file (default settings).
        input: PathBuf,
        /// Output folder (default: the mission's output.dir).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// What to fly: a trajectory CSV (`scanplan plan` writes one), a mission to
/// plan first, or (explicitly) a synthetic orbit about the origin.
#[derive(Args)]
struct PlanArgs {
    /// Trajectory CSV written by `scanplan plan` (trajectory.csv).
    #[arg(long, conflicts_with_all = ["plan", "orbit"])]
    trajectory: Option<PathBuf>,
    /// Plan this mission first (scene → views → trajectory) and fly the result
    /// (the waypoint fallback when the SCvx plan cannot be used: exit 4).
    #[arg(long, conflicts_with_all = ["trajectory", "orbit"])]
    plan: Option<PathBuf>,
    /// With --plan: refuse (exit 2) instead of using the waypoint fallback.
    #[arg(long, requires = "plan")]
    strict: bool,
    /// Mission file whose [origin] is the frame origin when the trajectory CSV
    /// names none (default: the built-in mission's origin).
    #[arg(long)]
    mission: Option<PathBuf>,
    /// Synthetic orbit instead of a planned trajectory: radius_m,alt_m,duration_s,views.
    #[arg(long)]
    orbit: Option<String>,
    /// Autopilot flavour for export (upload uses the vehicle's own).
    #[arg(long, default_value = "px4")]
    flavour: Flavour,
    /// Largest distance between mission path and trajectory, m.
    #[arg(long, default_value_t = 0.5)]
    max_deviation_m: f64,
    /// End with LAND at the last waypoint instead of RTL.
    #[arg(long)]
    land: bool,
    /// Setpoint rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
}

#[derive(Subcommand)]
enum MissionAction {
    /// Remove the mission (and with --fence, the fence) from the vehicle.
    Clear {
        #[command(flatten)]
        link: LinkArgs,
        /// Clear the fence list too.
        #[arg(long)]
        fence: bool,
    },
    /// Make item SEQ the current one (the next the vehicle flies to).
    SetCurrent {
        /// Mission item sequence number.
        seq: u16,
        #[command(flatten)]
        link: LinkArgs,
    },
}

#[derive(Args)]
struct LinkArgs {
    /// udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD.
    #[arg(long)]
    connect: String,
    /// Only talk to this system id.
    #[arg(long)]
    sysid: Option<u8>,
    /// Seconds to wait for the vehicle's HEARTBEAT.
    #[arg(long, default_value_t = 10.0)]
    wait_s: f64,
    /// Sign every frame with this MAVLink 2 key (file: 32 raw bytes or 64 hex digits);
    /// unsigned vehicle frames are then dropped.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Signing link id of this connection.
    #[arg(long, default_value_t = 0)]
    signing_link_id: u8,
    /// Refuse an upload when the vehicle's home is farther than this from the
    /// plan's take-off point, m (horizontal).
    #[arg(long, default_value_t = flight::HOME_TOLERANCE_M)]
    home_tolerance_m: f64,
    /// Do not compare the vehicle's home with the plan's take-off point.
    #[arg(long)]
    no_home_check: bool,
}

impl LinkArgs {
    fn home_tolerance_m(&self) -> Option<f64> {
        (!self.no_home_check).then_some(self.home_tolerance_m)
    }

    /// Connects and discovers the vehicle.
    fn open(&self) -> Result<scanplan::link::Link> {
        let mut l = scanplan::link::Link::connect_with(&self.connect, self.link_config()?)?;
        l.discover(self.sysid, Duration::from_secs_f64(self.wait_s))?;
        Ok(l)
    }

    fn link_config(&self) -> Result<scanplan::link::LinkConfig> {
        let mut cfg = scanplan::link::LinkConfig::default();
        if let Some(p) = &self.signing_key {
            let key = scanplan::link::signing::load_key(p)?;
            cfg.signing = Some(scanplan::link::signing::LinkSigning {
                link_id: self.signing_link_id,
                ..scanplan::link::signing::LinkSigning::new(key)
            });
        }
        Ok(cfg)
    }
}

impl PlanArgs {
    /// The trajectory in the frame of its home, that frame, and where the home
    /// lies in the mission frame (the safety gate's).
    fn trajectory(
        &self,
    ) -> Result<(
        scanplan::traj::SampledTrajectory,
        LocalFrame,
        nalgebra::Point3<f64>,
    )> {
        let zero = nalgebra::Point3::origin();
        let mission_origin = || -> Result<LocalFrame> {
            Ok(match &self.mission {
                Some(p) => LocalFrame::from_origin(&Mission::from_file(p)?.origin),
                None => LocalFrame::from_origin(&Mission::builtin().origin),
            })
        };
        if let Some(path) = &self.trajectory {
            let f = scanplan::traj::csv::read(path)?;
            let frame = match f.meta.origin {
                Some(o) => LocalFrame::new(o),
                None => mission_origin()?,
            };
            return Ok(match f.meta.home_enu_m {
                Some(h) => (
                    scanplan::plan::shifted(&f.trajectory, &h),
                    scanplan::plan::home_frame(&frame, &h),
                    h,
                ),
                None => (f.trajectory, frame, zero),
            });
        }
        if let Some(path) = &self.plan {
            let m = Mission::from_file(path)?;
            let opts = scanplan::plan::PlanOptions {
                strict: self.strict,
                ..scanplan::plan::PlanOptions::default()
            };
            let o = scanplan::plan::run(&m, &opts)
                .with_context(|| format!("--plan {}", path.display()))?;
            note_fallback(&o);
            let frame = LocalFrame::from_origin(&m.origin);
            return Ok((
                scanplan::plan::shifted(&o.sampled, &o.home_enu_m),
                scanplan::plan::home_frame(&frame, &o.home_enu_m),
                o.home_enu_m,
            ));
        }
        let Some(orbit_spec) = &self.orbit else {
            anyhow::bail!("nothing to fly: give --trajectory FILE (from `scanplan plan`), --plan MISSION or --orbit radius_m,alt_m,duration_s,views");
        };
        let f: Vec<f64> = orbit_spec
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("--orbit {orbit_spec:?}: expected four numbers"))?;
        let [r, alt, dur, views] = f[..] else {
            anyhow::bail!("--orbit {orbit_spec:?}: expected radius_m,alt_m,duration_s,views");
        };
        if !(r > 0.0 && alt > 0.0 && dur > 0.0 && views >= 0.0) {
            anyhow::bail!("--orbit {orbit_spec:?}: radius, altitude and duration must be positive");
        }
        Ok((orbit(r, alt, dur, views as usize), mission_origin()?, zero))
    }

    /// The trajectory (about its home), its MAVLink outputs, the mission
    /// settings, and the guard (safety gate, fence) about the same home; with
    /// `--mission` and `geofence.upload` the fence is in the outputs too.
    fn build(
        &self,
    ) -> Result<(
        scanplan::traj::SampledTrajectory,
        flight::FlightOutputs,
        MissionConfig,
        flight::Guard,
    )> {
        let (traj, frame, home_enu_m) = self.trajectory()?;
        let mut mc = MissionConfig::new(self.flavour);
        mc.max_deviation_m = self.max_deviation_m;
        if self.land {
            mc.end = MissionEnd::Land;
        }
        let sc = SetpointConfig {
            rate_hz: self.rate_hz,
            ..SetpointConfig::default()
        };
        let mut out = flight::build(&traj, frame, &mc, &sc)?;
        let guard = self.guard(home_enu_m)?;
        out.fence = flight::fence_for(&traj, &out.frame, &guard)?;
        Ok((traj, out, mc, guard))
    }

    /// The safety gate's context: with `--mission`, its [geofence] and
    /// [vehicle] over its scene (ground, keep-outs), and its fence uploaded
    /// when `geofence.upload`; without, the defaults over flat ground, no fence.
    fn guard(&self, home_enu_m: nalgebra::Point3<f64>) -> Result<flight::Guard> {
        let Some(p) = &self.mission else {
            let m = Mission::builtin();
            return Ok(flight::Guard {
                safety: scanplan::safety::SafetyContext::new(&m.geofence, &m.vehicle, None),
                fence: None,
                home_enu_m,
                home_tolerance_m: Some(flight::HOME_TOLERANCE_M),
            });
        };
        let m = Mission::from_file(p)?;
        let scene = scene::pipeline::process_mission(&m)?;
        let g = &m.geofence;
        Ok(flight::Guard {
            safety: scanplan::safety::SafetyContext::new(g, &m.vehicle, Some(&scene)),
            fence: g.upload.then_some((g.keep_outs, g.action)),
            home_enu_m,
            home_tolerance_m: Some(flight::HOME_TOLERANCE_M),
        })
    }
}

/// `scanplan plan` (and the plan part of `demo` and `dry-run`): `r` is the
/// plan of `mission` (`plan::run` or a later entry point); write the outputs
/// into `out`, print a summary (or the report as JSON). A refused plan writes
/// only `plan_refused.json`.
fn run_plan(
    mission: &Mission,
    r: Result<scanplan::plan::PlanOutcome, scanplan::plan::PlanError>,
    out: &std::path::Path,
    flavour: Flavour,
    json: bool,
) -> Result<(scanplan::plan::PlanOutcome, serde_json::Value)> {
    use scanplan::plan::{self, PlanError};
    scanplan::progress::idle();
    let o = match r {
        Ok(o) => o,
        Err(e) => {
            if let PlanError::Refused { report, .. } = &e {
                let p = plan::write_refusal(report, out)?;
                eprintln!("wrote the refusal's report to {}", p.display());
            }
            return Err(e.into());
        }
    };
    note_fallback(&o);
    let mc = MissionConfig::new(flavour);
    let files = plan::write(&o, mission, out, &mc, &SetpointConfig::default())?;
    let report = plan::PlanReport::of(&o, mission);
    if !json && o.fallback.is_some() {
        let t = &o.times;
        let f = &report.flight;
        if let Some(fb) = &o.fallback {
            println!(
                "plan: FALLBACK — the waypoint mission through the {} views, not the SCvx trajectory, because:\n  {}",
                f.views,
                fb.cause.to_string().replace('\n', "\n  ")
            );
            println!(
                "  fallback: {} waypoints (start, detours, views, end), time {:.2} s, distance {:.1} m; {}",
                fb.flight.route.len(),
                f.time_s,
                f.distance_m,
                fb.gate.to_string().lines().next().unwrap_or("")
            );
        }
        println!(
            "  stages: scene {:.2} s, views {:.2} s, cover {:.3} s, trajectory {:.2} s, fallback {:.3} s, total {:.2} s",
            t.scene_s, t.views_s, t.cover_s, t.trajectory_s, t.sampling_s, t.total_s
        );
        println!(
            "  wrote {} (plan.json \"kind\": \"fallback\")",
            out.display()
        );
        println!("{}", serde_json::to_string_pretty(&files)?);
    } else if !json {
        let t = &o.times;
        let f = &report.flight;
        println!(
            "plan: {} views ({} of {} coverable cells), {} nodes, SCvx {} iterations (converged {}), time {:.2} s, distance {:.1} m, energy {:.0} N²s",
            f.views,
            f.covered_cells,
            f.coverable_cells,
            report.nodes,
            report.iterations.len(),
            report.converged,
            f.time_s,
            f.distance_m,
            f.energy_n2_s
        );
        println!(
            "  stages: scene {:.2} s, views {:.2} s, cover {:.3} s, trajectory {:.2} s, verify {:.3} s, sampling {:.3} s, total {:.2} s",
            t.scene_s, t.views_s, t.cover_s, t.trajectory_s, t.verify_s, t.sampling_s, t.total_s
        );
        println!(
            "  verification: every constraint within tolerance ({} samples)",
            report.verification_samples
        );
        let ip = &report.in_passing;
        println!(
            "  images in passing: {} (cells covered at the poses the trajectory reaches: views {} → {} of {}; by ≥ {} images {} → {}), {:.2} s",
            ip.images,
            ip.covered_by_views,
            ip.covered_with_in_passing,
            ip.coverable_cells,
            mission.views.in_passing_k.max(mission.views.k),
            ip.covered_robust_by_views,
            ip.covered_robust_with_in_passing,
            t.in_passing_s
        );
        if ip.overlap_images > 0 {
            println!(
                "    of which {} along the way at ≥ {:.0} % front overlap (least between consecutive images {}), {} filling gaps",
                ip.overlap_images,
                mission.views.front_overlap_pct,
                ip.min_front_overlap_pct
                    .map(|o| format!("{o:.0} %"))
                    .unwrap_or_else(|| "-".into()),
                ip.images - ip.overlap_images
            );
        }
        println!("  wrote {}", out.display());
        println!("{}", serde_json::to_string_pretty(&files)?);
    }
    let v = serde_json::to_value(&report)?;
    Ok((o, v))
}

/// How `demo` and `dry-run` fly the plan.
#[derive(clap::Args, Debug, Clone)]
struct DryRunArgs {
    /// mission (upload, verify, fly in AUTO) or offboard (stream setpoints).
    #[arg(long, value_enum, default_value = "mission")]
    mode: DryMode,
    /// Emulator personality (ignored with --connect).
    #[arg(long, default_value = "px4")]
    personality: Flavour,
    /// Simulated seconds per wall second of the vehicle (default: 10 for the
    /// in-process emulator, 1 for a vehicle given with --connect).
    #[arg(long)]
    speedup: Option<f64>,
    /// Largest allowed coverage loss, fraction of the coverable cells.
    #[arg(long, default_value_t = 0.01)]
    coverage_margin: f64,
    /// Emulator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Fly a vehicle already running at this address (e.g. udpout:127.0.0.1:14540)
    /// instead of the in-process emulator (give its speed-up with --speedup).
    #[arg(long)]
    connect: Option<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum DryMode {
    Mission,
    Offboard,
}

/// The dry run of a plan: safety gate, then the flight on the emulator (or a
/// connected vehicle) and the comparison with the plan; writes DIR/dryrun/.
/// A flight that misses the planned coverage by more than the margin is an
/// error (`DryRunError::CoverageShortfall`, exit code 3).
fn run_dry_run(
    mission: &Mission,
    scene: &scene::pipeline::Scene,
    o: &scanplan::plan::PlanOutcome,
    args: &DryRunArgs,
    out: &std::path::Path,
    json: bool,
) -> Result<(serde_json::Value, scanplan::report::demo::Flight)> {
    use scanplan::dryrun::{self, DryRunConfig, DryRunInput, DryRunMode, VehicleTarget};
    // The gate of `upload` and `stream`; the dry run uploads no fence.
    let guard = flight::Guard {
        safety: scanplan::safety::SafetyContext::new(
            &mission.geofence,
            &mission.vehicle,
            Some(scene),
        ),
        fence: None,
        home_enu_m: nalgebra::Point3::origin(),
        home_tolerance_m: None,
    };
    let gate = flight::gate(&o.sampled, &guard)?;
    if !json {
        print!("{gate}");
    }
    let poses = o.image_poses();
    let input = DryRunInput::from_plan(
        o.sampled.clone(),
        scanplan::frames::LocalFrame::from_origin(&mission.origin),
        scene,
        &o.views.plan,
        poses,
        args.personality,
    )
    .with_home(o.home_enu_m);
    let mode = match args.mode {
        DryMode::Mission => DryRunMode::Mission,
        DryMode::Offboard => DryRunMode::Offboard,
    };
    let mut cfg = DryRunConfig::new(mode, args.personality);
    if let Some(address) = &args.connect {
        cfg.vehicle = VehicleTarget::Connect {
            address: address.clone(),
            sysid: None,
        };
    } else {
        cfg.vehicle = VehicleTarget::Emulator {
            personality: args.personality,
            seed: args.seed,
        };
    }
    cfg.speedup = args
        .speedup
        .unwrap_or(if args.connect.is_some() { 1.0 } else { 10.0 });
    cfg.coverage_margin = args.coverage_margin;
    let dir = out.join("dryrun");
    cfg.out_dir = Some(dir.clone());
    let (report, log) = dryrun::run_with_log(&input, &cfg)?;
    scanplan::progress::idle();
    if !json {
        println!("{report}");
        println!("  wrote {}", dir.display());
    }
    let v = serde_json::json!({ "safety": gate, "dryrun": report });
    report.check()?;
    Ok((v, scanplan::report::demo::Flight { report, log }))
}

fn run_upload(
    plan: &PlanArgs,
    link: &LinkArgs,
) -> Result<(scanplan::link::Link, scanplan::mavlink_out::MissionPlan)> {
    // The link settings (a signing key file) first: cheap, and a bad key
    // should not wait for a plan.
    let link_cfg = link.link_config()?;
    let (traj, out, mc, mut guard) = plan.build()?;
    guard.home_tolerance_m = link.home_tolerance_m();
    let (l, p, summary) = flight::upload_with(
        &link.connect,
        link_cfg,
        link.sysid,
        Duration::from_secs_f64(link.wait_s),
        &traj,
        out.frame,
        &mc,
        &guard,
    )?;
    if summary.fence_items > 0 {
        println!("uploaded and verified {} fence items", summary.fence_items);
    }
    println!(
        "uploaded and verified {} items to system {} ({:?}) in {:.2} s; mission path within {:.2} m of the trajectory",
        summary.items, summary.sysid, summary.flavour, summary.elapsed_s, p.max_deviation_m
    );
    Ok((l, p))
}

/// Set by Ctrl-C while streaming: the streamer stops and the vehicle holds.
static STOP: AtomicBool = AtomicBool::new(false);

/// Set when the plan this command made (and used) is the waypoint fallback:
/// success then exits 4, not 0.
static FALLBACK: AtomicBool = AtomicBool::new(false);

/// Notes (for the exit code) and says on stderr that `o` is the waypoint fallback.
fn note_fallback(o: &scanplan::plan::PlanOutcome) {
    if let Some(fb) = &o.fallback {
        FALLBACK.store(true, std::sync::atomic::Ordering::Relaxed);
        eprintln!(
            "warning: using the waypoint FALLBACK, not the SCvx trajectory: {}",
            fb.cause.cause
        );
    }
}

extern "C" fn on_sigint(_: libc::c_int) {
    // Storing to an atomic is async-signal-safe.
    STOP.store(true, std::sync::atomic::Ordering::Relaxed);
}

fn install_ctrl_c() {
    // SAFETY: the handler only stores to a static atomic.
    unsafe {
        libc::signal(
            libc::SIGINT,
            on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
        );
    }
}

/// Runs the scene stage; prints the text summary unless `json`, and returns
/// the scene with its summary as JSON.
fn run_scene(
    mission: &Mission,
    out: PathBuf,
    json: bool,
) -> Result<(scene::pipeline::Scene, serde_json::Value)> {
    let t0 = std::time::Instant::now();
    let scene = match scene::pipeline::process_mission(mission) {
        Ok(s) => s,
        Err(e) => {
            // Write what the stage found (the ground) so the user can look.
            if let Some(partial) = e.partial() {
                match scene::export::write_partial(partial, &out) {
                    Ok(files) => {
                        for p in files {
                            eprintln!("  wrote {}", p.display());
                        }
                    }
                    Err(w) => eprintln!("  (could not write the partial scene: {w})"),
                }
            }
            return Err(e.into());
        }
    };
    let summary = scene::export::SceneSummary::of(&scene);
    let files = scene::export::write_scene(&scene, &out)?;
    scanplan::progress::idle();
    if !json {
        println!("{summary}");
        println!(
            "  wrote {} ({:.2} s)",
            out.display(),
            t0.elapsed().as_secs_f64()
        );
        for p in [
            &files.ground_ply,
            &files.clusters_ply,
            &files.target_ply,
            &files.summary_json,
            &files.keep_outs_json,
            &files.top_view_png,
        ] {
            println!("    {}", p.display());
        }
    }
    Ok((scene, serde_json::to_value(&summary)?))
}

/// Runs the views stage (or, given `done` = a view plan and its seconds,
/// only its set covers and outputs); prints the report unless `json`, and
/// returns it as JSON.
fn run_views(
    mission: &Mission,
    scene: &scene::pipeline::Scene,
    done: Option<(&views::ViewPlan, f64)>,
    method: Option<String>,
    out: PathBuf,
    json: bool,
) -> Result<serde_json::Value> {
    let method: Method = method.as_deref().unwrap_or(&mission.views.method).parse()?;
    let (report, files) = match done {
        Some((plan, views_s)) => {
            // the demo's views report: its own method only (the greedy / SIP
            // comparison is `scanplan views`')
            views::write_report(plan, views_s, mission.views.k as u32, method, false, &out)?
        }
        None => views::run(scene, &mission.views, &mission.vehicle, method, &out)?,
    };
    if !json {
        println!("{report}");
        println!("  wrote {}", out.display());
        for p in [
            &files.candidates_json,
            &files.matrix_mtx,
            &files.coverage_json,
            &files.coverage_ply,
        ] {
            println!("    {}", p.display());
        }
    }
    Ok(serde_json::to_value(&report)?)
}

fn print_json(v: &serde_json::Value) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo { out, json, dry } => {
            let mission = Mission::builtin();
            let t0 = std::time::Instant::now();
            let (scene, s) =
                run_scene(&mission, out.join("scene"), json).context("demo: scene stage")?;
            let scene_s = t0.elapsed().as_secs_f64();
            // The views stage once: its outputs and the plan both come from it.
            let opts = scanplan::plan::PlanOptions::default();
            let vo =
                scanplan::plan::run_views(&scene, &mission, &opts).context("demo: views stage")?;
            let v = run_views(
                &mission,
                &scene,
                Some((&vo.0.plan, vo.1)),
                None,
                out.join("views"),
                json,
            )
            .context("demo: views stage")?;
            let r = scanplan::plan::run_on_views(&scene, scene_s, vo, &mission, &opts);
            let (o, p) =
                run_plan(&mission, r, &out, dry.personality, json).context("demo: plan")?;
            let (d, flight) =
                run_dry_run(&mission, &scene, &o, &dry, &out, json).context("demo: dry run")?;
            let report = scanplan::report::demo::write(&out, &mission, &scene, &o, Some(&flight))
                .context("demo: report")?;
            if json {
                print_json(
                    &serde_json::json!({ "scene": s, "views": v, "plan": p, "dry_run": d, "report": report }),
                )?;
            } else {
                println!(
                    "demo: scene → views → plan → dry run in {:.1} s wall",
                    t0.elapsed().as_secs_f64()
                );
                println!("{}", report.display());
            }
            Ok(())
        }
        Command::DryRun {
            mission,
            out,
            json,
            dry,
            strict,
        } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir().join("plan"));
            let t0 = std::time::Instant::now();
            let scene = scene::pipeline::process_mission(&m)?;
            let opts = scanplan::plan::PlanOptions {
                strict,
                ..scanplan::plan::PlanOptions::default()
            };
            let r = scanplan::plan::run_on_scene(&scene, t0.elapsed().as_secs_f64(), &m, &opts);
            let (o, p) = run_plan(&m, r, &out, dry.personality, json)?;
            let (d, _) = run_dry_run(&m, &scene, &o, &dry, &out, json)?;
            if json {
                print_json(&serde_json::json!({ "plan": p, "dry_run": d }))?;
            }
            Ok(())
        }
        Command::Plan {
            mission,
            out,
            json,
            flavour,
            nodes_per_view,
            strict,
        } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir().join("plan"));
            let mut opts = scanplan::plan::PlanOptions {
                strict,
                ..scanplan::plan::PlanOptions::default()
            };
            if let Some(n) = nodes_per_view {
                opts.nodes_per_view = n;
            }
            let (_, p) = run_plan(&m, scanplan::plan::run(&m, &opts), &out, flavour, json)?;
            if json {
                print_json(&p)?;
            }
            Ok(())
        }
        Command::Views {
            mission,
            out,
            method,
            json,
        } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir());
            let scene = scene::pipeline::process_mission(&m)?;
            let v = run_views(&m, &scene, None, method, out.join("views"), json)?;
            if json {
                print_json(&v)?;
            }
            Ok(())
        }
        Command::Cover(args) => {
            let report = scanplan::cover::cli::run(&args)?;
            print!("{}", report.render(args.json)?);
            Ok(())
        }
        Command::Export { plan, out } => {
            let (traj, o, _, _) = plan.build()?;
            let files = flight::export_all(&out, &traj, &o)?;
            println!(
                "{} mission items ({:?}), {} waypoints within {:.2} m of the trajectory, {} setpoints at {} Hz",
                o.plan.items.len(),
                o.plan.flavour,
                o.plan.waypoints_enu_m.len(),
                o.plan.max_deviation_m,
                o.stream.setpoints.len(),
                o.stream.rate_hz
            );
            println!("{}", serde_json::to_string_pretty(&files)?);
            Ok(())
        }
        Command::Upload { plan, link } => run_upload(&plan, &link).map(|_| ()),
        Command::Fly { plan, link, watch } => {
            let (mut l, p) = run_upload(&plan, &link)?;
            flight::fly(&mut l, Duration::from_secs(60))?;
            println!("armed; mission started");
            if watch {
                let r =
                    l.monitor_mission(&p.items, Duration::from_secs(3600), Duration::from_secs(3))?;
                println!(
                    "mission flown: {} of {} items reached, {} images reported, {} in {:.1} s",
                    r.reached.len(),
                    p.items.len(),
                    r.images,
                    if r.landed {
                        "landed and disarmed"
                    } else {
                        "holding at the end"
                    },
                    r.elapsed_s
                );
            }
            Ok(())
        }
        Command::Stream {
            plan,
            link,
            global,
            at_end,
        } => {
            link.link_config()?; // a bad signing key should not wait for a plan
            let (traj, o, _, guard) = plan.build()?;
            print!("{}", flight::gate(&traj, &guard)?);
            let mut l = link.open()?;
            let cfg = StreamConfig {
                global: global.then_some(AltitudeFrame::Relative),
                end: at_end,
                ..StreamConfig::default()
            };
            install_ctrl_c();
            let r = flight::stream(
                &mut l,
                &traj,
                &guard,
                &o,
                Duration::from_secs(60),
                &cfg,
                &STOP,
            )?;
            if r.interrupted {
                println!("interrupted (Ctrl-C): vehicle told to {at_end:?}");
            }
            println!(
                "streamed {} setpoints; {} of {} camera triggers and {} of {} gimbal commands accepted",
                r.setpoints_sent, r.captures_accepted, r.captures_sent, r.gimbal_accepted, r.gimbal_sent
            );
            println!("{}", serde_json::to_string_pretty(&r)?);
            Ok(())
        }
        Command::Mission { action } => {
            use mavlink::dialects::ardupilotmega::MavMissionType;
            match action {
                MissionAction::Clear { link, fence } => {
                    let mut l = link.open()?;
                    l.clear(MavMissionType::MAV_MISSION_TYPE_MISSION)?;
                    if fence {
                        l.clear(MavMissionType::MAV_MISSION_TYPE_FENCE)?;
                    }
                    let n = l.download(MavMissionType::MAV_MISSION_TYPE_MISSION)?.len();
                    println!(
                        "mission cleared{}; the vehicle now holds {n} mission items{}",
                        if fence { " (and the fence)" } else { "" },
                        if n == 1 {
                            " (ArduPilot keeps its home as item 0)"
                        } else {
                            ""
                        }
                    );
                }
                MissionAction::SetCurrent { seq, link } => {
                    let mut l = link.open()?;
                    let n = l.download(MavMissionType::MAV_MISSION_TYPE_MISSION)?.len();
                    if usize::from(seq) >= n {
                        anyhow::bail!(
                            "mission set-current {seq}: the vehicle holds {n} items (0..={})",
                            n.saturating_sub(1)
                        );
                    }
                    l.set_current(seq)?;
                    println!("item {seq} of {n} is current");
                }
            }
            Ok(())
        }
        Command::Compare {
            mission,
            out,
            json,
            fly,
            speedup,
            personality,
            baseline_hold_s,
            ours_hold_s,
        } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir()).join("compare");
            let fly = fly.then(|| scanplan::compare::fly::FlyConfig {
                speedup,
                baseline_hold_s,
                ours_hold_s,
                out_dir: Some(out.join("flown")),
                ..scanplan::compare::fly::FlyConfig::new(personality)
            });
            run_compare(&m, &out, json, fly)
        }
        Command::ReconstructCheck {
            mission,
            out,
            plans,
            width_px,
            max_features,
            neighbours,
            json,
        } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir()).join("reconstruct");
            let settings = scanplan::reconstruct::CheckSettings {
                width_px,
                max_features,
                neighbours,
                ..Default::default()
            };
            run_reconstruct_check(&m, &out, &plans, settings, json)
        }
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "scanplan",
                &mut std::io::stdout(),
            );
            Ok(())
        }
        Command::Ground { input, out } => {
            let m = Mission::from_mission_or_cloud(&input)?;
            let g = scene::pipeline::ground_mission(&m)?;
            let out = out.unwrap_or_else(|| m.output_dir());
            let files = scene::export::write_ground(&g, &out)?;
            println!(
                "{}: {} of {} points are ground ({} variant)",
                g.source_name,
                g.ground.len(),
                g.cloud.len(),
                m.scene.ground.variant
            );
            for f in files {
                println!("  wrote {}", f.display());
            }
            Ok(())
        }
        Command::Scene { mission, out, json } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir());
            let (_, s) = run_scene(&m, out, json)?;
            if json {
                print_json(&s)?;
            }
            Ok(())
        }
    }
}

/// A spinner per stage on stderr (hidden when stderr is not a terminal).
struct Bars(indicatif::ProgressBar);

impl scanplan::compare::Progress for Bars {
    fn stage(&self, name: &str) {
        tracing::info!(stage = name, "compare");
        self.0.set_message(name.to_string());
        self.0.tick();
    }
}

fn run_reconstruct_check(
    m: &Mission,
    out: &std::path::Path,
    plans: &[String],
    settings: scanplan::reconstruct::CheckSettings,
    json: bool,
) -> Result<()> {
    if !(64..=8192).contains(&settings.width_px) {
        anyhow::bail!("--width-px is {}, expected 64..=8192", settings.width_px);
    }
    // COLMAP first: no point planning for a check that cannot run.
    scanplan::reconstruct::colmap::Colmap::locate(1)?;
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(Duration::from_millis(120));
    let c = scanplan::compare::run(m, &Bars(bar.clone()))?;
    bar.finish_and_clear();
    let rows = scanplan::reconstruct::check_comparison(&c, plans, settings, out)?;
    scanplan::progress::idle();
    let doc = serde_json::json!({ "mission": c.mission, "settings": settings, "plans": rows });
    scanplan::output::write_json(&out.join("reconstruct.json"), &doc)?;
    if json {
        print_json(&doc)?;
    } else {
        print!("{}", scanplan::reconstruct::table(&rows));
        println!("wrote {}", out.join("reconstruct.json").display());
    }
    Ok(())
}

fn run_compare(
    m: &Mission,
    out: &std::path::Path,
    json: bool,
    fly: Option<scanplan::compare::fly::FlyConfig>,
) -> Result<()> {
    let t0 = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(Duration::from_millis(120));
    let bars = Bars(bar);
    let mut c = scanplan::compare::run(m, &bars)?;
    if let Some(cfg) = &fly {
        if !(cfg.speedup.is_finite() && (0.1..=100.0).contains(&cfg.speedup)) {
            anyhow::bail!("--speedup is {}, expected 0.1..=100", cfg.speedup);
        }
        for (name, v) in [
            ("--ours-hold-s", cfg.ours_hold_s),
            ("--baseline-hold-s", cfg.baseline_hold_s),
        ] {
            if !(v.is_finite() && (0.0..=60.0).contains(&v)) {
                anyhow::bail!("{name} is {v}, expected 0..=60 s");
            }
        }
        bars.0.set_message(format!(
            "flying {} plans on the emulator ({}×)",
            c.plans.len(),
            cfg.speedup
        ));
        c.flown = Some(scanplan::compare::fly::fly_all(&c, m, cfg));
    }
    bars.0.set_message("plots + report");
    let files = scanplan::report::write_all(&c, out)?;
    bars.0.finish_and_clear();
    if json {
        print_json(&c.to_json())?;
    } else {
        print!("{}", scanplan::compare::report_text(&c));
        for f in files {
            println!("wrote {}", f.display());
        }
        println!("wall time {:.1} s", t0.elapsed().as_secs_f64());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => tracing::Level::WARN,
        1 => tracing::Level::INFO,
        2 => tracing::Level::DEBUG,
        _ => tracing::Level::TRACE,
    };
    {
        use tracing_subscriber::layer::SubscriberExt;
        use tracing_subscriber::util::SubscriberInitExt;
        use tracing_subscriber::Layer;
        let logs = tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .with_filter(tracing_subscriber::filter::LevelFilter::from_level(level));
        // -v prints the progress events as lines: no bar then
        let bar = scanplan::progress::BarLayer::new(cli.verbose > 0).with_filter(
            tracing_subscriber::filter::Targets::new()
                .with_target(scanplan::progress::TARGET, tracing::Level::INFO),
        );
        tracing_subscriber::registry().with(logs).with(bar).init();
    }
    let result = run(cli);
    scanplan::progress::idle();
    match result {
        Ok(()) if FALLBACK.load(std::sync::atomic::Ordering::Relaxed) => ExitCode::from(4),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The typed errors embed their source in their own message, so
            // `{:#}` would print it twice: add a cause only when it is new.
            let mut msg = e.to_string();
            for cause in e.chain().skip(1) {
                let c = cause.to_string();
                if !msg.contains(&c) {
                    msg.push_str(": ");
                    msg.push_str(&c);
                }
            }
            eprintln!("error: {msg}");
            // A plan that flew but missed its coverage is not bad input.
            let shortfall = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<scanplan::dryrun::DryRunError>(),
                    Some(scanplan::dryrun::DryRunError::CoverageShortfall { .. })
                )
            });
            ExitCode::from(if shortfall { 3 } else { 2 })
        }
    }
}
