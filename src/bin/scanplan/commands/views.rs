//! `scanplan views`.

use std::path::PathBuf;

use anyhow::Result;

use scanplan::cover::Method;
use scanplan::mission::Mission;
use scanplan::{scene, views};

use super::print_json;
use crate::args::ViewsArgs;

/// `scanplan views`.
pub fn views(args: ViewsArgs) -> Result<()> {
    let m = Mission::from_file(&args.mission)?;
    let out = args.out.unwrap_or_else(|| m.output_dir());
    let scene = scene::pipeline::process_section(&m.scene, &m.base_dir)?;
    let v = run_views(&m, &scene, None, args.method, out.join("views"), args.json)?;
    if args.json {
        print_json(&v)?;
    }
    Ok(())
}

/// Runs the views stage (or, given `done` = a view plan and its seconds,
/// only its set covers and outputs); prints the report unless `json`, and
/// returns it as JSON.
pub fn run_views(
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
