//! `scanplan`: the command line. Parses arguments into a validated mission and
//! calls the library's stages; nothing else happens here.
//!
//! Exit codes: 0 success; 2 for any error (bad input, a refused plan, an
//! output that could not be written), with a message naming the file, field
//! or value. Outputs are written atomically, so a failed run leaves none.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use scanplan::cover::Method;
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
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole job on the built-in default scene and write its outputs.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Print the summary as JSON instead of text.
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

fn run_scene(mission: &Mission, out: PathBuf, json: bool) -> Result<scene::pipeline::Scene> {
    let t0 = std::time::Instant::now();
    let scene = scene::pipeline::process_mission(mission)?;
    let summary = scene::export::SceneSummary::of(&scene);
    let files = scene::export::write_scene(&scene, &out)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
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
    Ok(scene)
}

fn run_views(
    mission: &Mission,
    scene: &scene::pipeline::Scene,
    method: Option<String>,
    out: PathBuf,
    json: bool,
) -> Result<()> {
    let method: Method = method.as_deref().unwrap_or(&mission.views.method).parse()?;
    let (report, files) = views::run(scene, &mission.views, &mission.vehicle, method, &out)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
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
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo { out, json } => {
            let mission = Mission::builtin();
            let scene =
                run_scene(&mission, out.join("scene"), json).context("demo: scene stage")?;
            run_views(&mission, &scene, None, out.join("views"), json).context("demo: views stage")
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
            run_views(&m, &scene, method, out.join("views"), json)
        }
        Command::Cover(args) => {
            let report = scanplan::cover::cli::run(&args)?;
            print!("{}", report.render(args.json)?);
            Ok(())
        }
        Command::Scene { mission, out, json } => {
            let m = Mission::from_file(&mission)?;
            let out = out.unwrap_or_else(|| m.output_dir());
            run_scene(&m, out, json).map(|_| ())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
