//! `scanplan scene` and `scanplan ground`.

use std::path::PathBuf;

use anyhow::Result;

use scanplan::mission::Mission;
use scanplan::scene;

use super::print_json;
use crate::args::{GroundArgs, SceneArgs};

/// `scanplan scene`.
pub fn scene(args: SceneArgs) -> Result<()> {
    let m = Mission::from_file(&args.mission)?;
    let out = args.out.unwrap_or_else(|| m.output_dir());
    let (_, s) = run_scene(&m, out, args.json)?;
    if args.json {
        print_json(&s)?;
    }
    Ok(())
}

/// `scanplan ground`.
pub fn ground(args: GroundArgs) -> Result<()> {
    let m = Mission::from_mission_or_cloud(&args.input)?;
    let g = scene::pipeline::ground_section(&m.scene, &m.base_dir)?;
    let out = args.out.unwrap_or_else(|| m.output_dir());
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

/// Runs the scene stage; prints the text summary unless `json`, and returns
/// the scene with its summary as JSON.
pub fn run_scene(
    mission: &Mission,
    out: PathBuf,
    json: bool,
) -> Result<(scene::pipeline::Scene, serde_json::Value)> {
    let t0 = std::time::Instant::now();
    let scene = match scene::pipeline::process_section(&mission.scene, &mission.base_dir) {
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
