//! `scanplan demo`: scene → views → plan → dry run on the built-in mission.

use anyhow::{Context, Result};

use scanplan::mission::Mission;

use super::dry_run::run_dry_run;
use super::plan::run_plan;
use super::print_json;
use super::scene::run_scene;
use super::views::run_views;
use crate::args::DemoArgs;

/// `scanplan demo`.
pub fn demo(args: DemoArgs) -> Result<()> {
    let DemoArgs { out, json, dry } = args;
    let mission = Mission::builtin();
    let t0 = std::time::Instant::now();
    let (scene, s) = run_scene(&mission, out.join("scene"), json).context("demo: scene stage")?;
    let scene_s = t0.elapsed().as_secs_f64();
    // The views stage once: its outputs and the plan both come from it.
    let opts = scanplan::plan::PlanOptions::default();
    let vo = scanplan::plan::run_views(&scene, &mission, &opts).context("demo: views stage")?;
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
    let (o, p) = run_plan(&mission, r, &out, dry.personality, json).context("demo: plan")?;
    let (d, flight) =
        run_dry_run(&mission, &scene, &o, &dry, &out, json).context("demo: dry run")?;
    // The report shows a flight that missed its coverage too; the exit code says so after it.
    let report = scanplan::report::demo::write(&out, &mission, &scene, &o, Some(&flight))
        .context("demo: report")?;
    let graded = flight.report.check();
    if json {
        if graded.is_ok() {
            print_json(&serde_json::json!({
                "scene": s, "views": v, "plan": p, "dry_run": d, "report": report
            }))?;
        }
    } else {
        println!(
            "demo: scene → views → plan → dry run in {:.1} s wall",
            t0.elapsed().as_secs_f64()
        );
        println!("{}", report.display());
    }
    graded?;
    Ok(())
}
