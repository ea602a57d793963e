//! `scanplan dry-run`, and the flight part of `demo`.

use std::path::Path;

use anyhow::Result;

use scanplan::dryrun::{self, DryRunConfig, DryRunInput, DryRunMode, VehicleTarget};
use scanplan::flight;
use scanplan::frames::LocalFrame;
use scanplan::mission::Mission;
use scanplan::scene;

use super::plan::run_plan;
use super::print_json;
use crate::args::{DryMode, DryRunArgs, DryRunCmdArgs};

/// `scanplan dry-run`.
pub fn dry_run(args: DryRunCmdArgs) -> Result<()> {
    let DryRunCmdArgs {
        mission,
        out,
        json,
        dry,
        strict,
    } = args;
    let m = Mission::from_file(&mission)?;
    let out = out.unwrap_or_else(|| m.output_dir().join("plan"));
    let t0 = std::time::Instant::now();
    let scene = scene::pipeline::process_section(&m.scene, &m.base_dir)?;
    let opts = scanplan::plan::PlanOptions {
        strict,
        ..scanplan::plan::PlanOptions::default()
    };
    let r = scanplan::plan::run_on_scene(&scene, t0.elapsed().as_secs_f64(), &m, &opts);
    let (o, p) = run_plan(&m, r, &out, dry.personality, json)?;
    let (d, flight) = run_dry_run(&m, &scene, &o, &dry, &out, json)?;
    flight.report.check()?;
    if json {
        print_json(&serde_json::json!({ "plan": p, "dry_run": d }))?;
    }
    Ok(())
}

/// The dry run of a plan: safety gate, then the flight on the emulator (or a
/// connected vehicle) and the comparison with the plan; writes DIR/dryrun/.
/// The caller grades the flight with `report.check()`: one that misses the
/// planned coverage by more than the margin is an error
/// (`DryRunError::CoverageShortfall`, exit code 3).
pub fn run_dry_run(
    mission: &Mission,
    scene: &scene::pipeline::Scene,
    o: &scanplan::plan::PlanOutcome,
    args: &DryRunArgs,
    out: &Path,
    json: bool,
) -> Result<(serde_json::Value, scanplan::report::demo::Flight)> {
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
        LocalFrame::from_origin(&mission.origin),
        scene,
        &o.views.plan,
        poses,
        args.personality,
    )
    .with_home(o.home_enu_m);
    let dir = out.join("dryrun");
    let cfg = dry_run_config(args, dir.clone());
    let (report, log) = dryrun::run_with_log(&input, &cfg)?;
    scanplan::progress::idle();
    if !json {
        println!("{report}");
        println!("  wrote {}", dir.display());
    }
    let v = serde_json::json!({ "safety": gate, "dryrun": report });
    Ok((v, scanplan::report::demo::Flight { report, log }))
}

/// The dry run's settings from the command line; its files go to `dir`.
fn dry_run_config(args: &DryRunArgs, dir: std::path::PathBuf) -> DryRunConfig {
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
    cfg.out_dir = Some(dir);
    cfg
}
