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
