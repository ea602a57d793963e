//! `report.html` of `scanplan demo`: the plan and its flight on the emulator
//! in one self-contained page — the 3D view ([`super::view3d`]) of the scene,
//! the keep-outs, the planned path by speed, its images (views and images in
//! passing), the flown path and the captures, and the coverage per surface
//! cell of the planned images and of the captures (the views stage's
//! visibility model, as `compare` scores plans); then the plan's and the
//! flight's figures and links to the other outputs of the folder.

use std::path::{Path, PathBuf};

use crate::compare::metrics::{cell_counts, covered};
use crate::dryrun::{DryRunReport, FlightLog};
use crate::mission::Mission;
use crate::output::write_atomic;
use crate::plan::{PlanKind, PlanOutcome, PlanReport};
use crate::scene::pipeline::Scene;
use crate::views::camera::Pose;

use super::view3d::{self, ImageKind, Layer, LayerStyle, View3d};
use super::{esc, ReportError};

/// The dry run of the demo's plan: its report and what the vehicle did.
#[derive(Debug, Clone)]
pub struct Flight {
    /// The comparison of the flight with the plan.
    pub report: DryRunReport,
    /// The flown states and captures, planning frame.
    pub log: FlightLog,
}

/// The colour of the plan's views (ours in `compare`).
const PLAN_RGB: [u8; 3] = [214, 39, 40];
/// The flown path and captures.
const FLOWN_RGB: [u8; 3] = [40, 40, 40];

/// Per surface cell of `plan`'s view plan, how many of `poses` see it.
fn counts_of(scene: &Scene, plan: &PlanOutcome, poses: &[Pose]) -> Vec<u32> {
    let vp = &plan.views.plan;
    let a = crate::views::seen_by(vp, scene, poses);
    cell_counts(vp.surface.len(), a.columns())
}

fn coverage_line(counts: &[u32], coverable: usize, k: u32, images: usize) -> String {
    format!(
        "{images} images: {} of {coverable} coverable cells seen ≥ 1, {} ≥ {k}",
        covered(counts, 1),
        covered(counts, k)
    )
}

/// The 3D view of the demo: the plan, then the flight when there is one.
pub fn view(
    mission: &Mission,
    scene: &Scene,
    plan: &PlanOutcome,
    flight: Option<&Flight>,
) -> View3d {
    let k = (mission.views.k as u32).max(2);
    let coverable = plan.views.coverable_cells;
    let poses = plan.image_poses();
    let n_views = plan.views.planned.len().min(poses.len());
    let counts = counts_of(scene, plan, &poses);
    let name = if plan.fallback.is_some() {
        "plan (waypoint fallback)"
    } else {
        "plan"
    };
    let mut layers = vec![Layer::new(
        name,
        LayerStyle::Plan,
        PLAN_RGB,
        plan.sampled
            .samples
            .iter()
            .map(|s| (s.position_enu_m, Some(s.velocity_enu_m_s.norm()))),
    )
    .with_images(&poses[..n_views], ImageKind::View)
    .with_images(&poses[n_views..], ImageKind::InPassing)
    .with_cells(
        counts.clone(),
        coverage_line(&counts, coverable, k, poses.len()),
    )];
    if let Some(f) = flight {
        let captures: Vec<Pose> = f.log.captures.iter().map(|c| c.pose).collect();
        let counts = counts_of(scene, plan, &captures);
        layers.push(
            Layer::new(
                "flight (emulator)",
                LayerStyle::Flown,
                FLOWN_RGB,
                f.log
                    .states
                    .iter()
                    .filter(|s| s.armed)
                    .map(|s| (s.position_enu_m, Some(s.velocity_enu_m_s.norm()))),
            )
            .with_images(&captures, ImageKind::Capture)
            .with_cells(
                counts.clone(),
                coverage_line(&counts, coverable, k, captures.len()),
            ),
        );
    }
    View3d::new(
        format!("3D view: {}", mission_name(mission)),
        scene,
        &plan.views.plan.surface,
        &plan.views.plan.visibility.camera,
        &plan.home_enu_m,
        k,
        layers,
    )
}

fn mission_name(mission: &Mission) -> &str {
    mission.name.as_deref().unwrap_or("mission")
}

/// Writes `dir/report.html` for the demo's plan and flight; returns its path.
pub fn write(
    dir: &Path,
    mission: &Mission,
    scene: &Scene,
    plan: &PlanOutcome,
    flight: Option<&Flight>,
) -> Result<PathBuf, ReportError> {
    let v = view(mission, scene, plan, flight);
    let page = html(dir, mission, plan, flight, &v);
    let p = dir.join("report.html");
    write_atomic(&p, |w| w.write_all(page.as_bytes()))?;
    Ok(p)
}

/// The page: heading, the 3D view, the plan's and the flight's tables, the
/// folder's other outputs (relative links, those that exist in `dir`).
pub fn html(
    dir: &Path,
    mission: &Mission,
    plan: &PlanOutcome,
    flight: Option<&Flight>,
    v: &View3d,
) -> String {
    let name = esc(mission_name(mission));
    let r = PlanReport::of(plan, mission);
    let f = &r.flight;
    let mut s = String::from("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    s.push_str(&format!("<title>scanplan demo: {name}</title>"));
    s.push_str("<style>body{font-family:sans-serif;max-width:1450px;margin:auto;padding:1em;color:#222}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}td:first-child,th:first-child{text-align:left}th{background:#eee}</style></head><body>\n");
    s.push_str(&format!("<h1>scanplan demo: {name}</h1>\n"));
    s.push_str(&format!(
        "<p>{} plan: {} views and {} images in passing, {:.1} s, {:.1} m; {}.</p>\n",
        if plan.fallback.is_some() {
            "Waypoint-fallback"
        } else {
            "SCvx"
        },
        f.views,
        r.in_passing.images,
        f.time_s,
        f.distance_m,
        match flight {
            Some(x) => format!(
                "flown on the emulator: {} of {} images captured, coverage {:.2} % planned, {:.2} % achieved ({})",
                x.report.captures.captured,
                x.report.captures.planned,
                100.0 * x.report.coverage.planned_fraction,
                100.0 * x.report.coverage.achieved_fraction,
                if x.report.passed { "pass" } else { "SHORTFALL" }
            ),
            None => "not flown".into(),
        }
    ));
    s.push_str(&view3d::html_section(v));
    s.push_str(&plan_table(&r, plan));
    if let Some(x) = flight {
        s.push_str(&flight_table(&x.report));
    }
    s.push_str(&outputs_list(dir));
    s.push_str("</body></html>\n");
    s
}

fn rows_table(id: &str, title: &str, rows: &[(&str, String)]) -> String {
    let mut s = format!("<h2>{title}</h2>\n<table id=\"{id}\">\n");
    for (k, v) in rows {
        s.push_str(&format!(
            "<tr><td>{}</td><td>{}</td></tr>\n",
            esc(k),
            esc(v)
        ));
    }
    s.push_str("</table>\n");
    s
}

fn plan_table(r: &PlanReport, plan: &PlanOutcome) -> String {
    let f = &r.flight;
    let ip = &r.in_passing;
    rows_table(
        "plan",
        "Plan",
        &[
            (
                "kind",
                match r.kind {
                    PlanKind::Scvx => "SCvx trajectory".to_string(),
                    PlanKind::Fallback => "waypoint fallback".to_string(),
                },
            ),
            ("views (cover)", f.views.to_string()),
            ("images in passing", ip.images.to_string()),
            (
                "coverable cells covered by the views",
                format!("{} of {}", f.covered_cells, f.coverable_cells),
            ),
            (
                "covered with the images in passing (at the reached poses)",
                format!("{} of {}", ip.covered_with_in_passing, ip.coverable_cells),
            ),
            ("flight time, s", format!("{:.1}", f.time_s)),
            ("distance, m", format!("{:.1}", f.distance_m)),
            ("energy ∫‖T‖²dt, N²·s", format!("{:.0}", f.energy_n2_s)),
            (
                "SCvx",
                format!(
                    "{} nodes, {} iterations, converged {}",
                    r.nodes,
                    r.iterations.len(),
                    r.converged
                ),
            ),
            (
                "planning wall time, s",
                format!("{:.1}", plan.times.total_s),
            ),
        ],
    )
}

fn flight_table(d: &DryRunReport) -> String {
    let tr = &d.tracking;
    let c = &d.captures;
    let cov = &d.coverage;
    rows_table(
        "flight",
        "Flight on the emulator",
        &[
            ("mode, autopilot", format!("{:?}, {:?}", d.mode, d.flavour)),
            ("vehicle", d.vehicle.clone()),
            ("mission items", d.mission_items.to_string()),
            (
                "captures",
                format!("{} of {} planned images", c.captured, c.planned),
            ),
            (
                "capture error max",
                format!(
                    "{:.2} m, {:.2}°",
                    c.max_position_error_m, c.max_axis_error_deg
                ),
            ),
            (
                "distance to the planned path, max / RMS, m",
                format!("{:.2} / {:.2}", tr.nearest_max_m, tr.nearest_rms_m),
            ),
            (
                "flight time planned / within limits / flown, s",
                format!(
                    "{:.1} / {:.1} / {:.1}",
                    d.flight_time_planned_s, d.flight_time_within_limits_s, d.flight_time_flown_s
                ),
            ),
            (
                "coverage planned / achieved",
                format!(
                    "{:.2} % / {:.2} % of {} coverable cells (margin {:.2} %)",
                    100.0 * cov.planned_fraction,
                    100.0 * cov.achieved_fraction,
                    cov.coverable_cells,
                    100.0 * cov.margin
                ),
            ),
            ("passed", d.passed.to_string()),
        ],
    )
}

/// The demo's other outputs, linked relative to the page.
fn outputs_list(dir: &Path) -> String {
    let files = [
        ("scene/scene.json", "scene summary"),
        ("scene/keep_outs.json", "keep-out zones"),
        ("scene/target.ply", "target cloud"),
        ("views/views.json", "views report"),
        ("views/coverage.ply", "coverage per cell (PLY)"),
        ("plan.json", "plan report"),
        ("trajectory.csv", "sampled trajectory"),
        ("mission.plan", "QGroundControl mission"),
        ("flight.kml", "flight (KML)"),
        ("dryrun/dryrun.json", "dry-run report"),
        ("dryrun/flight_log.csv", "flown states"),
        ("dryrun/captures.json", "captures"),
    ];
    let mut s = String::from("<h2>Outputs</h2>\n<ul id=\"outputs\">\n");
    for (rel, what) in files {
        if dir.join(rel).exists() {
            s.push_str(&format!(
                "<li><a href=\"{rel}\"><code>{rel}</code></a>: {what}</li>\n"
            ));
        }
    }
    s.push_str("</ul>\n");
    s
}
