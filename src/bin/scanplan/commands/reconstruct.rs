//! `scanplan reconstruct-check`.

use std::path::Path;

use anyhow::Result;

use scanplan::mission::Mission;
use scanplan::reconstruct::CheckSettings;

use super::compare::Bars;
use super::print_json;
use crate::args::ReconstructCheckArgs;

/// `scanplan reconstruct-check`.
pub fn reconstruct_check(args: ReconstructCheckArgs) -> Result<()> {
    let m = Mission::from_file(&args.mission)?;
    let out = args
        .out
        .unwrap_or_else(|| m.output_dir())
        .join("reconstruct");
    let settings = CheckSettings {
        width_px: args.width_px,
        max_features: args.max_features,
        neighbours: args.neighbours,
        ..Default::default()
    };
    run_reconstruct_check(&m, &out, &args.plans, settings, args.json)
}

fn run_reconstruct_check(
    m: &Mission,
    out: &Path,
    plans: &[String],
    settings: CheckSettings,
    json: bool,
) -> Result<()> {
    if !(64..=8192).contains(&settings.width_px) {
        anyhow::bail!("--width-px is {}, expected 64..=8192", settings.width_px);
    }
    // COLMAP first: no point planning for a check that cannot run.
    scanplan::reconstruct::colmap::Colmap::locate(1)?;
    let bars = Bars::spinner();
    let c = scanplan::compare::run(m, &bars)?;
    bars.0.finish_and_clear();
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
