//! `scanplan`: the command line. Parses arguments into a validated mission and
//! calls the library's stages; nothing else happens here.
//!
//! Exit codes: 0 success; 2 for any error (bad input, a refused plan, an
//! output that could not be written), with a message naming the file, field
//! or value. Outputs are written atomically, so a failed run leaves none.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use scanplan::cover::Method;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use scanplan::flight;
use scanplan::frames::{AltitudeFrame, LocalFrame};
use scanplan::link::offboard::StreamConfig;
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
        /// Print one JSON object {scene, views} instead of text.
        #[arg(long)]
        json: bool,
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
}

/// What to fly. Until the optimiser writes trajectories, the trajectory is a
/// synthetic orbit about the origin.
#[derive(Args)]
struct PlanArgs {
    /// Mission file whose [origin] is home (default: the built-in mission's origin).
    #[arg(long)]
    mission: Option<PathBuf>,
    /// Orbit: radius_m,alt_m,duration_s,views.
    #[arg(long, default_value = "20,10,60,8")]
    orbit: String,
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
}

impl PlanArgs {
    fn build(
        &self,
    ) -> Result<(
        scanplan::traj::SampledTrajectory,
        flight::FlightOutputs,
        MissionConfig,
    )> {
        let origin = match &self.mission {
            Some(p) => Mission::from_file(p)?.origin,
            None => Mission::builtin().origin,
        };
        let f: Vec<f64> = self
            .orbit
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("--orbit {:?}: expected four numbers", self.orbit))?;
        let [r, alt, dur, views] = f[..] else {
            anyhow::bail!(
                "--orbit {:?}: expected radius_m,alt_m,duration_s,views",
                self.orbit
            );
        };
        if !(r > 0.0 && alt > 0.0 && dur > 0.0 && views >= 0.0) {
            anyhow::bail!(
                "--orbit {:?}: radius, altitude and duration must be positive",
                self.orbit
            );
        }
        let traj = orbit(r, alt, dur, views as usize);
        let mut mc = MissionConfig::new(self.flavour);
        mc.max_deviation_m = self.max_deviation_m;
        if self.land {
            mc.end = MissionEnd::Land;
        }
        let sc = SetpointConfig {
            rate_hz: self.rate_hz,
            ..SetpointConfig::default()
        };
        let out = flight::build(&traj, LocalFrame::from_origin(&origin), &mc, &sc)?;
        Ok((traj, out, mc))
    }
}

fn run_upload(plan: &PlanArgs, link: &LinkArgs) -> Result<scanplan::link::Link> {
    let (traj, out, mc) = plan.build()?;
    let (l, p, summary) = flight::upload(
        &link.connect,
        link.sysid,
        Duration::from_secs_f64(link.wait_s),
        &traj,
        out.frame,
        &mc,
    )?;
    println!(
        "uploaded and verified {} items to system {} ({:?}) in {:.2} s; mission path within {:.2} m of the trajectory",
        summary.items, summary.sysid, summary.flavour, summary.elapsed_s, p.max_deviation_m
    );
    Ok(l)
}

/// Set by Ctrl-C while streaming: the streamer stops and the vehicle holds.
static STOP: AtomicBool = AtomicBool::new(false);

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
    let scene = scene::pipeline::process_mission(mission)?;
    let summary = scene::export::SceneSummary::of(&scene);
    let files = scene::export::write_scene(&scene, &out)?;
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
        ] {
            println!("    {}", p.display());
        }
    }
    Ok((scene, serde_json::to_value(&summary)?))
}

fn run_views(
    mission: &Mission,
    scene: &scene::pipeline::Scene,
    method: Option<String>,
    out: PathBuf,
    json: bool,
) -> Result<serde_json::Value> {
    let method: Method = method.as_deref().unwrap_or(&mission.views.method).parse()?;
    let (report, files) = views::run(scene, &mission.views, &mission.vehicle, method, &out)?;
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
        Command::Demo { out, json } => {
            let mission = Mission::builtin();
            let (scene, s) =
                run_scene(&mission, out.join("scene"), json).context("demo: scene stage")?;
            let v = run_views(&mission, &scene, None, out.join("views"), json)
                .context("demo: views stage")?;
            if json {
                print_json(&serde_json::json!({ "scene": s, "views": v }))?;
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
            let v = run_views(&m, &scene, method, out.join("views"), json)?;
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
            let (traj, o, _) = plan.build()?;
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
        Command::Fly { plan, link } => {
            let mut l = run_upload(&plan, &link)?;
            flight::fly(&mut l, Duration::from_secs(60))?;
            println!("armed; mission started");
            Ok(())
        }
        Command::Stream { plan, link, global } => {
            let (_, o, _) = plan.build()?;
            let mut l = scanplan::link::Link::connect(&link.connect)?;
            l.discover(link.sysid, Duration::from_secs_f64(link.wait_s))?;
            let cfg = StreamConfig {
                global: global.then_some(AltitudeFrame::Relative),
                ..StreamConfig::default()
            };
            install_ctrl_c();
            let r = flight::stream(&mut l, &o, Duration::from_secs(60), &cfg, &STOP)?;
            if r.interrupted {
                println!("interrupted (Ctrl-C): vehicle switched to hold");
            }
            println!("{}", serde_json::to_string_pretty(&r)?);
            Ok(())
        }
        Command::Compare { mission, out, json } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir()).join("compare");
            run_compare(&m, &out, json)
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

fn run_compare(m: &Mission, out: &std::path::Path, json: bool) -> Result<()> {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(Duration::from_millis(120));
    let bars = Bars(bar);
    let c = scanplan::compare::run(m, &bars)?;
    bars.0.set_message("plots + report");
    let files = scanplan::report::write_all(&c, out)?;
    bars.0.finish_and_clear();
    if json {
        print_json(&c.to_json())?;
    } else {
        print!("{}", scanplan::compare::table_text(&c.rows));
        let aim = c.aim();
        println!(
            "aim: best baseline {} {:.1} %, ours {:.1} % in {:.0} % of its flight time -> {}",
            aim.best_baseline,
            aim.baseline_coverage_pct,
            aim.our_coverage_pct,
            100.0 * aim.time_ratio,
            if aim.met { "met" } else { "not met" }
        );
        for f in files {
            println!("wrote {}", f.display());
        }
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
    tracing_subscriber::fmt()
        .with_max_level(level)
        .with_writer(std::io::stderr)
        .init();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
