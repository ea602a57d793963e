//! `scanplan plan`, and the plan part of `demo` and `dry-run`.

use std::path::Path;

use anyhow::Result;

use scanplan::mavlink_out::{Flavour, MissionConfig, SetpointConfig};
use scanplan::mission::Mission;
use scanplan::plan::{self, PlanError, PlanOutcome, PlanReport};

use super::print_json;
use crate::args::PlanArgs;
use crate::exit::note_fallback;

/// `scanplan plan`.
pub fn plan(args: PlanArgs) -> Result<()> {
    let m = Mission::from_file(&args.mission)?;
    let out = args.out.unwrap_or_else(|| m.output_dir().join("plan"));
    let mut opts = plan::PlanOptions {
        strict: args.strict,
        ..plan::PlanOptions::default()
    };
    if let Some(n) = args.nodes_per_view {
        opts.nodes_per_view = n;
    }
    let (_, p) = run_plan(&m, plan::run(&m, &opts), &out, args.flavour, args.json)?;
    if args.json {
        print_json(&p)?;
    }
    Ok(())
}

/// `r` is the plan of `mission` (`plan::run` or a later entry point); write
/// the outputs into `out`, print a summary (or the report as JSON). A refused
/// plan writes only `plan_refused.json`.
pub fn run_plan(
    mission: &Mission,
    r: Result<PlanOutcome, PlanError>,
    out: &Path,
    flavour: Flavour,
    json: bool,
) -> Result<(PlanOutcome, serde_json::Value)> {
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
    let report = PlanReport::of(&o, mission);
    if !json {
        if o.fallback.is_some() {
            print_fallback_summary(&o, &report, out);
        } else {
            print_plan_summary(&o, &report, mission, out);
        }
        println!("{}", serde_json::to_string_pretty(&files)?);
    }
    let v = serde_json::to_value(&report)?;
    Ok((o, v))
}

/// The text summary of a plan that is the waypoint fallback.
fn print_fallback_summary(o: &PlanOutcome, report: &PlanReport, out: &Path) {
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
    print_take_off(report, out);
    println!(
        "  wrote {} (plan.json \"kind\": \"fallback\")",
        out.display()
    );
}

/// The text summary of a verified SCvx plan.
fn print_plan_summary(o: &PlanOutcome, report: &PlanReport, mission: &Mission, out: &Path) {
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
    if let Some(nc) = o.trajectory.as_ref().and_then(|t| t.not_converged.as_ref()) {
        println!(
            "  note: SCvx stopped at its {} iterations before its convergence test ({} is {:.2e}, tolerance {:.1e}); the trajectory verified and is used as is (raise [trajectory] max_iterations for a closer optimum)",
            report.iterations.len(),
            nc.constraint,
            nc.value,
            nc.tolerance
        );
    }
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
    print_take_off(report, out);
    println!("  wrote {}", out.display());
}

/// Where the vehicle must set its home: every altitude of the mission is measured from it.
fn print_take_off(report: &PlanReport, out: &Path) {
    let h = &report.home;
    println!(
        "  take-off (the vehicle's home): {:.7}° N, {:.7}° E, {:.2} m AMSL (emulator: scanplan-sitl --home {})",
        h.lat_deg,
        h.lon_deg,
        h.alt_amsl_m,
        out.join("plan.json").display()
    );
}
