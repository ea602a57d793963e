//! Plots and the self-contained HTML report of a [`Comparison`].
//!
//! Every figure is drawn once per backend with `plotters`: PNG (bitmap
//! backend, encoded with `image`) and SVG; text uses DejaVu Sans shipped in
//! `assets/fonts/` and compiled in (plotters' `ab_glyph`), so no system font
//! or fontconfig is needed. `report.html` inlines every SVG, the tables and
//! the interactive 3D view ([`view3d`]: our own WebGL viewer, compiled in).
//! [`demo`] writes the `report.html` of `scanplan demo` (its plan and flight).
//!
//! Figures (file stems):
//! - `scene_top`, `scene_side`: ground / target / obstacle points (subsampled),
//!   keep-out hull outlines, each plan's path and image poses (one panel per plan);
//! - `line_of_sight`: g(t) = cos ψ_max − c·û over time (≤ 0 holds; thesis
//!   Figs. 5.7b, 5.8b), ours alone and every plan;
//! - `dynamics`: our speed, thrust, tilt and body rate against their limits;
//! - `coverage`: per surface cell the number of images that see it, unrolled
//!   about the target axis (azimuth × height), one panel per plan;
//! - `convergence`: SCvx merit, virtual-control ℓ1 (defect), trust-region
//!   weight and step per iteration.
//!
//! All files are written atomically.

pub mod demo;
pub mod view3d;

use std::path::{Path, PathBuf};

use nalgebra::{Point2, Point3};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::compare::aim::sentence as aim_sentence;
use crate::compare::baselines::convex_hull_2d;
use crate::compare::metrics::los_value;
use crate::compare::{Comparison, Markup};
use crate::output::{write_atomic, OutputError};

/// A failure to draw or write the report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Drawing a figure failed.
    #[error("report: drawing {figure}: {message}")]
    Draw {
        /// Figure name.
        figure: String,
        /// What plotters said.
        message: String,
    },
    /// A file could not be written.
    #[error("report: {0}")]
    Output(#[from] OutputError),
    /// The shipped font did not load.
    #[error("report: the shipped font assets/fonts/DejaVuSans.ttf is not a valid font")]
    Font,
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Draws `chart`'s legend in the plot font at `size`, on translucent white with a black
/// border, at `pos` (plotters' default place when `None`).
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    size: u32,
    pos: Option<SeriesLabelPosition>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut labels = chart.configure_series_labels();
    labels
        .label_font((FONT_FAMILY, size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK);
    if let Some(p) = pos {
        labels.position(p);
    }
    labels.draw()?;
    Ok(())
}

/// Registers the shipped DejaVu Sans as plotters' `sans-serif` (once).
pub(crate) fn register_font() -> Result<(), ReportError> {
    crate::font::register().map_err(|_| ReportError::Font)
}

/// Colours of the plans, in `Comparison::plans` order (tab10).
pub const PLAN_COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
];

fn plan_colour(i: usize) -> RGBColor {
    PLAN_COLOURS[i % PLAN_COLOURS.len()]
}

const FONT_FAMILY: &str = "sans-serif";

/// A rendered figure.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem.
    pub name: String,
    /// What it shows (the HTML caption).
    pub caption: String,
    /// The SVG document.
    pub svg: String,
    /// The PNG bytes.
    pub png: Vec<u8>,
}

macro_rules! render {
    ($name:expr, $caption:expr, $size:expr, $f:ident, $c:expr) => {{
        let (w, h): (u32, u32) = $size;
        let err = |e: Box<dyn std::error::Error>| ReportError::Draw {
            figure: $name.to_string(),
            message: e.to_string(),
        };
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
            $f(&root, $c).map_err(err)?;
            root.present().map_err(|e| err(Box::new(e)))?;
        }
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            $f(&root, $c).map_err(err)?;
            root.present().map_err(|e| err(Box::new(e)))?;
        }
        let mut png = Vec::new();
        {
            use image::ImageEncoder;
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(&buf, w, h, image::ColorType::Rgb8)
                .map_err(|e| err(Box::new(e)))?;
        }
        Figure {
            name: $name.to_string(),
            caption: $caption.to_string(),
            svg,
            png,
        }
    }};
}

/// Draws every figure.
pub fn figures(c: &Comparison) -> Result<Vec<Figure>, ReportError> {
    register_font()?;
    Ok(vec![
        render!(
            "scene_top",
            "Top view (x east, y north): ground (light grey), target (dark), obstacles (brown), keep-out hulls (purple); each plan's path and its images (dots, with the camera direction); with --fly, the path flown on the emulator (thin black) and its captures (hollow circles).",
            (1400, 1200),
            draw_scene_top,
            c
        ),
        render!(
            "scene_side",
            "Side view (x east, z up), same content.",
            (1400, 1000),
            draw_scene_side,
            c
        ),
        render!(
            "line_of_sight",
            "Line-of-sight constraint g(t) = cos ψ_max − c·û to the target centre (≤ 0 holds): ours, and every plan.",
            (1400, 900),
            draw_los,
            c
        ),
        render!(
            "dynamics",
            "Our trajectory: speed, thrust, tilt and body rate against their limits (dashed).",
            (1400, 900),
            draw_dynamics,
            c
        ),
        render!(
            "coverage",
            "Coverage per surface cell, unrolled about the target axis (azimuth × height): red unseen, orange 1 image, light green 2, green ≥ 3.",
            (1400, 1000),
            draw_coverage,
            c
        ),
        render!(
            "convergence",
            "SCvx per iteration: merit, virtual-control ℓ1 (defect), trust-region weight and largest step (hollow: rejected step).",
            (1400, 800),
            draw_convergence,
            c
        ),
    ])
}

/// Writes compare.md, compare.json, every figure as PNG and SVG, and
/// report.html into `dir`; returns the paths written.
pub fn write_all(c: &Comparison, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    let md = crate::compare::markdown(c);
    let p = dir.join("compare.md");
    write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
    written.push(p);
    let p = dir.join("compare.json");
    crate::output::write_json(&p, &c.to_json())?;
    written.push(p);
    let figs = figures(c)?;
    for f in &figs {
        let p = dir.join(format!("{}.png", f.name));
        write_atomic(&p, |w| w.write_all(&f.png))?;
        written.push(p);
        let p = dir.join(format!("{}.svg", f.name));
        write_atomic(&p, |w| w.write_all(f.svg.as_bytes()))?;
        written.push(p);
    }
    let html = html(c, &figs);
    let p = dir.join("report.html");
    write_atomic(&p, |w| w.write_all(html.as_bytes()))?;
    written.push(p);
    Ok(written)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The self-contained report: tables and every figure's SVG inline.
pub fn html(c: &Comparison, figs: &[Figure]) -> String {
    let aim = c.aim();
    let mut s = String::new();
    s.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    s.push_str(&format!(
        "<title>scanplan compare: {}</title>",
        esc(&c.mission)
    ));
    s.push_str("<style>body{font-family:sans-serif;max-width:1450px;margin:auto;padding:1em;color:#222}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}td:first-child,th:first-child{text-align:left}th{background:#eee}figure{margin:2em 0}figure svg{max-width:100%;height:auto}figcaption{color:#444}</style></head><body>\n");
    s.push_str(&format!("<h1>Plan comparison: {}</h1>\n", esc(&c.mission)));
    s.push_str(&format!(
        "<p>{} surface cells of the target ({} coverable by the candidates); every plan starts and ends at home ({:.1}, {:.1}, {:.1}) m ENU.</p>\n",
        c.view_plan.surface.len(),
        c.view_plan.viewability.coverable_cells(),
        c.home_m.x,
        c.home_m.y,
        c.home_m.z
    ));
    let k = c.rows.first().map_or(2, |r| r.k);
    s.push_str("<table id=\"metrics\"><tr>");
    for h in [
        "plan".to_string(),
        "images".into(),
        "coverage ≥1 %".into(),
        format!("coverage ≥{k} %"),
        "reconstructable %".into(),
        "path m".into(),
        "flight time s".into(),
        "∫‖T‖²dt kN²·s".into(),
        "max LoS g".into(),
        "max LoS angle °".into(),
        "LoS violated % of time".into(),
        "min clearance m".into(),
    ] {
        s.push_str(&format!("<th>{}</th>", esc(&h)));
    }
    s.push_str("</tr>\n");
    for (i, r) in c.rows.iter().enumerate() {
        let col = plan_colour(i);
        s.push_str(&format!(
            "<tr><td><span style=\"color:rgb({},{},{})\">■</span> {}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.3}</td><td>{:.1}</td><td>{:.1}</td><td>{:.2}</td></tr>\n",
            col.0, col.1, col.2,
            esc(&r.plan), r.images, r.coverage_1_pct, r.coverage_k_pct, r.reconstructable_pct, r.path_length_m,
            r.flight_time_s, r.energy_n2_s / 1e3, r.max_los_value, r.max_los_angle_deg,
            r.los_violated_pct, r.min_clearance_m
        ));
    }
    s.push_str("</table>\n<table id=\"plans\"><tr><th>plan</th><th style=\"text-align:left\">how</th></tr>\n");
    for p in &c.plans {
        s.push_str(&format!(
            "<tr><td>{}</td><td style=\"text-align:left\">{}</td></tr>\n",
            esc(&p.name),
            esc(&p.description)
        ));
    }
    s.push_str("</table>\n");
    s.push_str(&format!(
        "<p>Baselines are flown as waypoint missions: trapezoidal speed per leg at {:.1} m/s with a = {:.2} m/s², stopping at turns ≥ 45° and passing through gentler ones. Coverage uses the views stage's visibility model on every plan's image poses (ours from SCvx: the poses the trajectory reaches at its view nodes). Clearance, the same for every plan and as the safety gate: max over faces of n·p − d of the raw keep-out hull (not inflated; negative inside; outside a lower bound on the distance).</p>\n",
        c.limits.max_speed_m_s, c.limits.accel_m_s2
    ));
    s.push_str(&format!(
        "<p><b>Aim</b> on the modelled figures (at least the coverage of the best baseline in at most 70 % of its flight time): {}.</p>\n",
        aim_sentence(aim.as_ref(), Markup::Html)
    ));
    s.push_str(&flown_html(c));
    s.push_str(&view3d::html_section(&view3d::of_comparison(c)));
    for f in figs {
        s.push_str(&format!("<figure id=\"{}\">\n", f.name));
        // Drop the XML prolog if any; the SVG element itself goes inline.
        let svg = match f.svg.find("<svg") {
            Some(i) => &f.svg[i..],
            None => &f.svg,
        };
        s.push_str(svg);
        s.push_str(&format!(
            "\n<figcaption>{}: {}</figcaption></figure>\n",
            f.name,
            esc(&f.caption)
        ));
    }
    s.push_str("</body></html>\n");
    s
}

/// The flown section: every plan on the emulator, modelled and flown figures
/// side by side, the gate verdict, and the aim on the flown figures (empty
/// when the comparison was not flown).
fn flown_html(c: &Comparison) -> String {
    let Some(flown) = &c.flown else {
        return String::new();
    };
    let k = c.rows.first().map_or(2, |r| r.k);
    let mut s = String::from("<h2>Flown on the emulator</h2>\n<p>Every plan turned into MISSION_ITEM_INTs by the same builder (take-off, waypoints thinned to 0.5 m keeping every image position, yaw, DO_CHANGE_SPEED, a gimbal command and IMAGE_START_CAPTURE per image, land), uploaded, verified and flown in AUTO on the in-process emulator. Gate: the safety gate on the modelled flight (the plan is flown anyway). Flown time: departure from the start to arrival at the end (simulated). Flown coverage: the views stage's visibility kernel on the capture poses the emulator reports. Tracking: distance of the flown path from the modelled one.</p>\n<table id=\"flown\"><tr>");
    for h in [
        "plan".to_string(),
        "gate".into(),
        "items".into(),
        "images".into(),
        "captures".into(),
        "hold at images s".into(),
        "time s modelled".into(),
        "time s flown".into(),
        "coverage ≥1 % modelled".into(),
        "coverage ≥1 % flown".into(),
        format!("coverage ≥{k} % modelled"),
        format!("coverage ≥{k} % flown"),
        "tracking max m".into(),
        "tracking RMS m".into(),
        "capture error max m".into(),
        "wall s".into(),
    ] {
        s.push_str(&format!("<th>{}</th>", esc(&h)));
    }
    s.push_str("</tr>\n");
    for (i, (r, f)) in c.rows.iter().zip(flown).enumerate() {
        let col = plan_colour(i);
        let gate_style = if f.gate.passed {
            ""
        } else {
            " style=\"color:#b00\""
        };
        s.push_str(&format!(
            "<tr><td><span style=\"color:rgb({},{},{})\">■</span> {}</td><td{} title=\"{}\">{}</td>",
            col.0,
            col.1,
            col.2,
            esc(&r.plan),
            gate_style,
            esc(&f.gate.detail).replace('"', "&quot;"),
            esc(&f.gate.summary)
        ));
        match &f.flown {
            Some(x) => s.push_str(&format!(
                "<td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}</td><td>{:.1}</td></tr>\n",
                x.mission_items, r.images, x.captures, x.hold_at_views_s, r.flight_time_s, x.flight_time_s,
                r.coverage_1_pct, x.coverage_1_pct, r.coverage_k_pct, x.coverage_k_pct,
                x.tracking_max_m, x.tracking_rms_m, x.capture_error_max_m, x.wall_time_s
            )),
            None => s.push_str(&format!(
                "<td colspan=\"14\" style=\"text-align:left\">not flown: {}</td></tr>\n",
                esc(f.error.as_deref().unwrap_or("unknown"))
            )),
        }
    }
    s.push_str("</table>\n");
    s.push_str(&format!(
        "<p><b>Aim on the flown figures</b>: {}.</p>\n",
        aim_sentence(c.aim_flown().as_ref(), Markup::Html)
    ));
    s
}

/// Points subsampled to at most `n` by an even stride.
fn stride_sample<T: Copy>(v: &[T], n: usize) -> Vec<T> {
    let step = v.len().div_ceil(n.max(1)).max(1);
    v.iter().step_by(step).copied().collect()
}

/// Expands a range pair so that one unit is the same number of pixels on both axes.
fn equal_aspect(
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (pw, ph): (f64, f64),
) -> ((f64, f64), (f64, f64)) {
    let (w, h) = ((x1 - x0).max(1e-6), (y1 - y0).max(1e-6));
    let scale = (w / pw).max(h / ph);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (
        (cx - scale * pw / 2.0, cx + scale * pw / 2.0),
        (cy - scale * ph / 2.0, cy + scale * ph / 2.0),
    )
}

struct ScenePts {
    ground: Vec<Point3<f64>>,
    target: Vec<Point3<f64>>,
    obstacles: Vec<Point3<f64>>,
}

fn scene_points(c: &Comparison) -> ScenePts {
    let cloud = &c.scene.cloud;
    let ground: Vec<Point3<f64>> = c
        .scene
        .ground
        .iter()
        .map(|&i| cloud.positions_m[i])
        .collect();
    let target = c.scene.target.cloud.positions_m.clone();
    let tset: std::collections::BTreeSet<usize> =
        c.scene.target.cluster_ids.iter().copied().collect();
    let obstacles: Vec<Point3<f64>> = c
        .scene
        .clusters
        .iter()
        .filter(|k| !tset.contains(&k.id))
        .flat_map(|k| k.indices.iter().map(|&i| cloud.positions_m[i]))
        .collect();
    ScenePts {
        ground: stride_sample(&ground, 3000),
        target: stride_sample(&target, 3000),
        obstacles: stride_sample(&obstacles, 2000),
    }
}

/// Bounding box (lo, hi) of the plans' paths and the target, with the
/// obstacles and ground only where they are near (within the paths' box).
fn plot_bounds(c: &Comparison, axes: (usize, usize)) -> ((f64, f64), (f64, f64)) {
    let (a, b) = axes;
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut see = |p: &Point3<f64>| {
        lo[0] = lo[0].min(p[a]);
        hi[0] = hi[0].max(p[a]);
        lo[1] = lo[1].min(p[b]);
        hi[1] = hi[1].max(p[b]);
    };
    for p in &c.plans {
        for s in &p.samples {
            see(&s.position_m);
        }
    }
    for p in &c.scene.target.cloud.positions_m {
        see(p);
    }
    let pad = 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    ((lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad))
}

fn draw_scene_view<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: &Comparison,
    axes: (usize, usize),
    labels: (&str, &str),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let pts = scene_points(c);
    let (xr, yr) = plot_bounds(c, axes);
    let panels = root.split_evenly((2, 2));
    let (a, b) = axes;
    let in_box = |p: &Point3<f64>, xr: (f64, f64), yr: (f64, f64)| {
        p[a] >= xr.0 && p[a] <= xr.1 && p[b] >= yr.0 && p[b] <= yr.1
    };
    for (i, (panel, plan)) in panels.iter().zip(&c.plans).enumerate() {
        let (pw, ph) = panel.dim_in_pixel();
        let (xr, yr) = equal_aspect(xr, yr, (pw as f64 - 70.0, ph as f64 - 80.0));
        let col = plan_colour(i);
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{} — {} images", plan.name, plan.images.len()),
                (FONT_FAMILY, 22).into_font().color(&col),
            )
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
        chart
            .configure_mesh()
            .x_desc(labels.0)
            .y_desc(labels.1)
            .label_style((FONT_FAMILY, 14))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        // The ground (grey) and the obstacles (brown) inside the panel's box.
        for (set, colour) in [
            (&pts.ground, RGBColor(205, 205, 205)),
            (&pts.obstacles, RGBColor(150, 110, 70)),
        ] {
            chart.draw_series(
                set.iter()
                    .filter(|p| in_box(p, xr, yr))
                    .map(|p| Circle::new((p[a], p[b]), 1, colour.filled())),
            )?;
        }
        let dark = RGBColor(60, 60, 60);
        chart.draw_series(
            pts.target
                .iter()
                .map(|p| Circle::new((p[a], p[b]), 1, dark.filled())),
        )?;
        let purple = RGBColor(148, 103, 189);
        for k in &c.scene.keep_outs {
            let v: Vec<Point2<f64>> = k
                .hull_vertices_m
                .iter()
                .map(|v| Point2::new(v[a], v[b]))
                .collect();
            let mut hull: Vec<(f64, f64)> = convex_hull_2d(&v).iter().map(|p| (p.x, p.y)).collect();
            if let Some(&f) = hull.first() {
                hull.push(f);
                if hull
                    .iter()
                    .all(|&(x, y)| x >= xr.0 && x <= xr.1 && y >= yr.0 && y <= yr.1)
                {
                    chart.draw_series(LineSeries::new(hull, purple.stroke_width(1)))?;
                }
            }
        }
        chart.draw_series(LineSeries::new(
            plan.samples
                .iter()
                .map(|s| (s.position_m[a], s.position_m[b])),
            col.stroke_width(2),
        ))?;
        let tick = 0.04 * (xr.1 - xr.0);
        for im in &plan.images {
            let (f, _, _) = im.axes();
            let p = im.position();
            chart.draw_series(LineSeries::new(
                vec![(p[a], p[b]), (p[a] + f[a] * tick, p[b] + f[b] * tick)],
                BLACK.stroke_width(1),
            ))?;
        }
        chart.draw_series(
            plan.images
                .iter()
                .map(|im| Circle::new((im.position_m[a], im.position_m[b]), 3, col.filled())),
        )?;
        // The flight on the emulator (compare --fly): thin black path, hollow captures.
        if let Some(x) = c
            .flown
            .as_ref()
            .and_then(|f| f.get(i))
            .and_then(|r| r.flown.as_ref())
        {
            chart.draw_series(LineSeries::new(
                x.track_enu_m.iter().map(|p| (p[a], p[b])),
                BLACK.mix(0.6).stroke_width(1),
            ))?;
            chart.draw_series(
                x.capture_positions_enu_m
                    .iter()
                    .map(|p| Circle::new((p[a], p[b]), 5, BLACK.stroke_width(1))),
            )?;
        }
        chart.draw_series(std::iter::once(TriangleMarker::new(
            (c.home_m[a], c.home_m[b]),
            7,
            BLACK.filled(),
        )))?;
    }
    Ok(())
}

fn draw_scene_top<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Comparison) -> DrawResult
where
    DB::ErrorType: 'static,
{
    draw_scene_view(root, c, (0, 1), ("x east, m", "y north, m"))
}

fn draw_scene_side<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Comparison) -> DrawResult
where
    DB::ErrorType: 'static,
{
    draw_scene_view(root, c, (0, 2), ("x east, m", "z up, m"))
}

fn draw_los<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Comparison) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let cos = c.limits.los_max_rad.cos();
    let panels = root.split_evenly((2, 1));
    let series: Vec<Vec<(f64, f64)>> = c
        .plans
        .iter()
        .map(|p| {
            p.samples
                .iter()
                .map(|s| (s.t_s, los_value(cos, &c.target_centre_m, s)))
                .collect()
        })
        .collect();
    for (pi, panel) in panels.iter().enumerate() {
        let shown: Vec<usize> = if pi == 0 {
            vec![0]
        } else {
            (0..series.len()).collect()
        };
        let t1 = shown
            .iter()
            .flat_map(|&i| series[i].last().map(|p| p.0))
            .fold(1.0, f64::max);
        let (mut g0, mut g1) = (f64::INFINITY, f64::NEG_INFINITY);
        for &i in &shown {
            for &(_, g) in &series[i] {
                g0 = g0.min(g);
                g1 = g1.max(g);
            }
        }
        let pad = 0.05 * (g1 - g0).max(0.05);
        let (g0, g1) = ((g0 - pad).min(-pad), (g1 + pad).max(pad));
        let title = if pi == 0 {
            format!(
                "ours: line of sight g(t), ψ_max = {:.0}°",
                c.limits.los_max_rad.to_degrees()
            )
        } else {
            "every plan".to_string()
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(title, (FONT_FAMILY, 22))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t1, g0..g1)?;
        chart
            .configure_mesh()
            .x_desc("t, s")
            .y_desc("g = cos ψmax − c·û")
            .label_style((FONT_FAMILY, 14))
            .draw()?;
        chart.draw_series(LineSeries::new(
            vec![(0.0, 0.0), (t1, 0.0)],
            BLACK.stroke_width(1),
        ))?;
        for &i in &shown {
            let col = plan_colour(i);
            chart
                .draw_series(LineSeries::new(series[i].clone(), col.stroke_width(2)))?
                .label(c.plans[i].name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
        }
        legend(&mut chart, 15, Some(SeriesLabelPosition::UpperRight))?;
    }
    Ok(())
}

fn draw_dynamics<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Comparison) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let s = &c.plans[0].samples;
    let l = &c.limits;
    let t1 = s.last().map_or(1.0, |x| x.t_s).max(1e-3);
    type Getter = fn(&crate::compare::metrics::PathSample) -> f64;
    let panels = root.split_evenly((2, 2));
    let specs: [(&str, &str, Getter, Vec<f64>); 4] = [
        (
            "speed",
            "m/s",
            |x| x.velocity_m_s.norm(),
            vec![l.max_speed_m_s],
        ),
        (
            "thrust",
            "N",
            |x| x.thrust_n,
            vec![l.thrust_n[0], l.thrust_n[1]],
        ),
        (
            "tilt",
            "deg",
            |x| x.tilt_rad.to_degrees(),
            vec![l.max_tilt_rad.to_degrees()],
        ),
        (
            "body rate",
            "deg/s",
            |x| x.rate_rad_s.to_degrees(),
            vec![l.max_rate_rad_s.to_degrees()],
        ),
    ];
    let red = plan_colour(0);
    let how = if c.ours.flight.is_ok() {
        "SCvx"
    } else {
        "waypoint fallback, point mass"
    };
    for (panel, (name, unit, get, limits)) in panels.iter().zip(specs) {
        let vals: Vec<(f64, f64)> = s.iter().map(|x| (x.t_s, get(x))).collect();
        let vmax = vals
            .iter()
            .map(|v| v.1)
            .chain(limits.iter().copied())
            .fold(0.0, f64::max)
            * 1.08;
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("ours ({how}): {name}, limit dashed"),
                (FONT_FAMILY, 20),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t1, 0.0..vmax.max(1e-6))?;
        chart
            .configure_mesh()
            .x_desc("t, s")
            .y_desc(format!("{name}, {unit}"))
            .label_style((FONT_FAMILY, 14))
            .draw()?;
        for lim in limits {
            chart.draw_series(DashedLineSeries::new(
                vec![(0.0, lim), (t1, lim)],
                8,
                5,
                BLACK.stroke_width(2),
            ))?;
        }
        if name == "body rate" && c.ours.flight.is_err() {
            // A point mass has no attitude: a zero line would claim one.
            chart.draw_series(std::iter::once(Text::new(
                "not modelled: the waypoint fallback is a point mass".to_string(),
                (0.05 * t1, 0.5 * vmax),
                (FONT_FAMILY, 20).into_font(),
            )))?;
        } else {
            chart.draw_series(LineSeries::new(vals, red.stroke_width(2)))?;
        }
    }
    Ok(())
}

/// The colour of a cell seen by `n` images.
pub fn count_colour(n: u32) -> RGBColor {
    match n {
        0 => RGBColor(215, 48, 39),
        1 => RGBColor(253, 174, 97),
        2 => RGBColor(166, 217, 106),
        _ => RGBColor(26, 152, 80),
    }
}

fn draw_coverage<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Comparison) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let cells = &c.view_plan.surface.cells;
    let ax = c.footprint.axis_xy_m;
    let unrolled: Vec<(f64, f64)> = cells
        .iter()
        .map(|cell| {
            let p = cell.centroid_m;
            ((p[1] - ax[1]).atan2(p[0] - ax[0]).to_degrees(), p[2])
        })
        .collect();
    let (z0, z1) = unrolled
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let pad = 0.05 * (z1 - z0).max(0.5);
    // The azimuths the cells occupy (the axis may sit off a concave target).
    let (a0, a1) = unrolled
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let (a0, a1) = if a0 < a1 {
        ((a0 - 5.0).max(-180.0), (a1 + 5.0).min(180.0))
    } else {
        (-180.0, 180.0)
    };
    let panels = root.split_evenly((2, 2));
    for (i, (panel, plan)) in panels.iter().zip(&c.plans).enumerate() {
        let row = &c.rows[i];
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!(
                    "{}: {:.1} % seen ≥1, {:.1} % ≥{}",
                    plan.name, row.coverage_1_pct, row.coverage_k_pct, row.k
                ),
                (FONT_FAMILY, 20).into_font().color(&plan_colour(i)),
            )
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(a0..a1, (z0 - pad)..(z1 + pad))?;
        chart
            .configure_mesh()
            .x_desc("azimuth about the target axis, deg (ENU, from east)")
            .y_desc("z, m")
            .label_style((FONT_FAMILY, 13))
            .draw()?;
        // Draw the best-covered cells first so the gaps stay visible on top.
        let mut order: Vec<usize> = (0..cells.len()).collect();
        order.sort_by_key(|&j| std::cmp::Reverse(plan.cell_counts.get(j).copied().unwrap_or(0)));
        chart.draw_series(order.iter().map(|&j| {
            let n = plan.cell_counts.get(j).copied().unwrap_or(0);
            Circle::new(unrolled[j], 3, count_colour(n).filled())
        }))?;
        if i == 0 {
            for (n, label) in [(0, "0"), (1, "1"), (2, "2"), (3, "≥ 3")] {
                let col = count_colour(n);
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                    .label(format!("{label} images"))
                    .legend(move |(x, y)| Circle::new((x + 8, y), 5, col.filled()));
            }
            legend(&mut chart, 14, Some(SeriesLabelPosition::LowerRight))?;
        }
    }
    Ok(())
}

fn draw_convergence<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Comparison) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let h: &[crate::traj::scvx::IterationLog] = match &c.ours.flight {
        Ok((t, _)) => &t.history,
        Err(e) => {
            // No iteration log to draw: say why, wrapped to the figure.
            let msg = format!("No SCvx plan (ours is the waypoint fallback): {e}");
            let mut lines: Vec<String> = vec![String::new()];
            for w in msg.split(' ') {
                let cur = lines.last_mut().expect("one line");
                if !cur.is_empty() && cur.chars().count() + w.chars().count() > 80 {
                    lines.push(w.to_string());
                } else {
                    if !cur.is_empty() {
                        cur.push(' ');
                    }
                    cur.push_str(w);
                }
            }
            for (i, l) in lines.iter().enumerate() {
                root.draw(&Text::new(
                    l.clone(),
                    (40, 60 + 36 * i as i32),
                    (FONT_FAMILY, 26).into_font(),
                ))?;
            }
            return Ok(());
        }
    };
    let n = h.len().max(1) as f64;
    let panels = root.split_evenly((1, 3));
    type Getter = fn(&crate::traj::scvx::IterationLog) -> f64;
    let specs: [(&str, Vec<(&str, Getter)>); 3] = [
        ("merit (cost + penalties)", vec![("merit", |x| x.merit)]),
        (
            "defect: virtual control ℓ1",
            vec![("‖ν‖₁", |x| x.virtual_l1)],
        ),
        (
            "trust region",
            vec![("weight", |x| x.w_trust), ("largest step", |x| x.step)],
        ),
    ];
    let floor = 1e-12;
    for (panel, (title, lines)) in panels.iter().zip(specs) {
        let vals: Vec<f64> = lines
            .iter()
            .flat_map(|(_, g)| h.iter().map(move |x| g(x).abs().max(floor)))
            .collect();
        let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo / 2.0, (hi * 2.0).max(lo * 4.0))
        } else {
            (1e-3, 1.0)
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(title, (FONT_FAMILY, 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(65)
            .build_cartesian_2d(0.0..n + 0.5, (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("SCvx iteration")
            .label_style((FONT_FAMILY, 13))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (li, (label, g)) in lines.into_iter().enumerate() {
            let col = if li == 0 {
                plan_colour(0)
            } else {
                plan_colour(1)
            };
            let pts: Vec<(f64, f64)> = h
                .iter()
                .enumerate()
                .map(|(i, x)| ((i + 1) as f64, g(x).abs().max(floor)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            chart.draw_series(pts.iter().zip(h).map(|(&p, x)| {
                if x.accepted {
                    Circle::new(p, 4, col.filled())
                } else {
                    Circle::new(p, 4, col.stroke_width(2))
                }
            }))?;
        }
        legend(&mut chart, 14, None)?;
    }
    Ok(())
}
