//! The report's interactive 3D view: the scene cloud, the keep-out volumes,
//! each plan's path coloured by speed, its images as camera frusta and the
//! coverage per surface cell, drawn by our own small WebGL 1 viewer
//! (`viewer.js`, compiled in with `include_str!`; no library, no network, so
//! the page works when opened from `file://`).
//!
//! The data goes into the page as one JSON document (`<script
//! type="application/json" id="view3d-data">`), numbers rounded (positions to
//! the centimetre, angles to the milliradian), arrays flattened. The cloud is
//! subsampled deterministically (even strides per class) to at most
//! [`MAX_CLOUD_POINTS`] points, ground and obstacles cropped to the
//! neighbourhood of the plans; each path to at most [`MAX_PATH_VERTICES`]
//! vertices.
//!
//! The viewer writes its state into the DOM: the section's `data-status` is
//! `drawn` (with `data-drawn` = "N points, M cells, K images, P path
//! vertices" and `data-rect` = the canvas's page rectangle "x,y,w,h" in CSS
//! pixels) or `error` (with `data-error` and the same text shown over the
//! canvas). Frames: local ENU metres (x east, y north, z up).

use nalgebra::Point3;
use serde::Serialize;

use crate::compare::Comparison;
use crate::scene::keepout::{KeepOut, KeepOutKind};
use crate::scene::pipeline::Scene;
use crate::views::camera::{Camera, Pose};
use crate::views::surface::Surface;

/// The viewer, shipped in the binary.
pub const VIEWER_JS: &str = include_str!("viewer.js");

/// At most this many cloud points go into the page.
pub const MAX_CLOUD_POINTS: usize = 20_000;

/// At most this many vertices per path go into the page.
pub const MAX_PATH_VERTICES: usize = 5_000;

/// Cloud point classes, as the viewer colours them.
const CLASS_GROUND: u8 = 0;
const CLASS_TARGET: u8 = 1;
const CLASS_OBSTACLE: u8 = 2;
const CLASS_OTHER: u8 = 3;

/// How a layer is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LayerStyle {
    /// A plan: thick path coloured by speed, frusta in the layer's colour.
    Plan,
    /// A flight (emulator): thin dark path, frusta (or dots) dark.
    Flown,
}

/// Why an image is in a layer (the viewer's frustum colours).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[repr(u8)]
pub enum ImageKind {
    /// A view of the cover selection (or a baseline's image).
    View = 0,
    /// An image in passing.
    InPassing = 1,
    /// An image the vehicle took, with its pose.
    Capture = 2,
    /// An image the vehicle took, position only (drawn as a dot).
    CapturePosition = 3,
}

/// One plan or flight in the view.
#[derive(Debug, Clone, Serialize)]
pub struct Layer {
    /// Name (the layer's checkbox).
    pub name: String,
    /// Plan or flight.
    pub style: LayerStyle,
    /// The layer's colour (its views' frusta), sRGB.
    pub colour: [u8; 3],
    /// Path vertices, ENU m, flattened x, y, z.
    pub path_enu_m: Vec<f64>,
    /// Speed at each path vertex, m/s (empty: not known).
    pub speed_m_s: Vec<f64>,
    /// Images, flattened x, y, z (ENU m), yaw, pitch (rad, ENU from east,
    /// positive up; see [`Pose`]).
    pub images: Vec<f64>,
    /// Per image, an [`ImageKind`] as a number.
    pub image_kind: Vec<u8>,
    /// Per surface cell, how many of the layer's images see it (empty: not computed).
    pub cell_counts: Vec<u32>,
    /// One line on the layer (legend).
    pub summary: String,
    /// Shown when the page opens.
    pub visible: bool,
}

impl Layer {
    /// A layer with a path (positions with their speeds) and no image yet.
    pub fn new(
        name: impl Into<String>,
        style: LayerStyle,
        colour: [u8; 3],
        path: impl IntoIterator<Item = (Point3<f64>, Option<f64>)>,
    ) -> Self {
        let path: Vec<(Point3<f64>, Option<f64>)> = path.into_iter().collect();
        let path = stride_keep_last(&path, MAX_PATH_VERTICES);
        let with_speed = !path.is_empty() && path.iter().all(|p| p.1.is_some());
        Self {
            name: name.into(),
            style,
            colour,
            path_enu_m: path.iter().flat_map(|p| cm3(&p.0)).collect(),
            speed_m_s: if with_speed {
                path.iter().map(|p| cm(p.1.unwrap_or(0.0))).collect()
            } else {
                Vec::new()
            },
            images: Vec::new(),
            image_kind: Vec::new(),
            cell_counts: Vec::new(),
            summary: String::new(),
            visible: true,
        }
    }

    /// Whether the layer is shown when the page opens.
    pub fn shown(mut self, visible: bool) -> Self {
        self.visible = visible;
        self
    }

    /// Adds the images `poses`, all of `kind`.
    pub fn with_images(mut self, poses: &[Pose], kind: ImageKind) -> Self {
        for p in poses {
            self.images.extend(cm3(&p.position()));
            self.images.push(mrad(p.yaw_rad));
            self.images.push(mrad(p.pitch_rad));
            self.image_kind.push(kind as u8);
        }
        self
    }

    /// Adds images known by position only (drawn as dots).
    pub fn with_image_positions(mut self, positions: &[Point3<f64>]) -> Self {
        for p in positions {
            self.images.extend(cm3(p));
            self.images.extend([0.0, 0.0]);
            self.image_kind.push(ImageKind::CapturePosition as u8);
        }
        self
    }

    /// Sets the per-cell image counts and the summary line.
    pub fn with_cells(mut self, cell_counts: Vec<u32>, summary: impl Into<String>) -> Self {
        self.cell_counts = cell_counts;
        self.summary = summary.into();
        self
    }

    fn positions(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.path_enu_m
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .chain(self.images.chunks_exact(5).map(|c| [c[0], c[1], c[2]]))
    }
}

/// The subsampled scene cloud.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CloudView {
    /// Positions, ENU m, flattened x, y, z.
    pub xyz_enu_m: Vec<f64>,
    /// Per point: 0 ground, 1 target, 2 obstacle, 3 other.
    pub class: Vec<u8>,
    /// Points in the scene before subsampling.
    pub points_in_scene: usize,
}

/// One keep-out zone: the hull (not inflated) and the inflated ellipsoid the
/// trajectory stage keeps out of.
#[derive(Debug, Clone, Serialize)]
pub struct KeepOutView {
    /// `target` or `obstacle`.
    pub kind: KeepOutKind,
    /// Hull vertices, ENU m, flattened.
    pub hull_enu_m: Vec<f64>,
    /// Hull triangles, flattened vertex indices.
    pub hull_triangles: Vec<u32>,
    /// Ellipsoid centre, ENU m.
    pub centre_enu_m: [f64; 3],
    /// Ellipsoid semi-axes, m (margin included).
    pub semi_axes_m: [f64; 3],
    /// Ellipsoid axes: row-major 3 × 3 whose columns are the unit axes.
    pub axes: [f64; 9],
}

/// The surface cells.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CellsView {
    /// Centroids, ENU m, flattened.
    pub centre_enu_m: Vec<f64>,
    /// Unit normals, flattened.
    pub normal: Vec<f64>,
    /// Radius per cell, m.
    pub radius_m: Vec<f64>,
}

/// Everything the 3D view shows.
#[derive(Debug, Clone, Serialize)]
pub struct View3d {
    /// Heading of the view.
    pub title: String,
    /// The box the camera is fitted to at first (lo, hi), ENU m.
    pub fit_enu_m: [[f64; 3]; 2],
    /// Home (take-off), ENU m.
    pub home_enu_m: [f64; 3],
    /// Horizontal and vertical field of view of the camera, rad.
    pub fov_rad: [f64; 2],
    /// The scene cloud.
    pub cloud: CloudView,
    /// Keep-out zones.
    pub keep_outs: Vec<KeepOutView>,
    /// Surface cells (the layers' `cell_counts` index them).
    pub cells: CellsView,
    /// Images needed for a cell to count as covered "robustly" (legend).
    pub k: u32,
    /// Plans and flights, first shown.
    pub layers: Vec<Layer>,
}

impl View3d {
    /// The view of `layers` over `scene` and its `surface`; the camera is
    /// fitted to the layers and the target.
    pub fn new(
        title: impl Into<String>,
        scene: &Scene,
        surface: &Surface,
        camera: &Camera,
        home_enu_m: &Point3<f64>,
        k: u32,
        layers: Vec<Layer>,
    ) -> Self {
        let fit = fit_box(scene, home_enu_m, &layers);
        Self {
            title: title.into(),
            fit_enu_m: [cm3_arr(&fit.0), cm3_arr(&fit.1)],
            home_enu_m: cm3_arr(&home_enu_m.coords.into()),
            fov_rad: [mrad(camera.hfov_rad), mrad(camera.vfov_rad)],
            cloud: cloud_view(scene, &fit),
            keep_outs: scene.keep_outs.iter().map(keep_out_view).collect(),
            cells: cells_view(surface),
            k,
            layers,
        }
    }

    /// Points, cells, images and path vertices in the view.
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        (
            self.cloud.class.len(),
            self.cells.radius_m.len(),
            self.layers.iter().map(|l| l.image_kind.len()).sum(),
            self.layers.iter().map(|l| l.path_enu_m.len() / 3).sum(),
        )
    }

    /// The compact JSON document the page embeds.
    pub fn to_json(&self) -> String {
        // Only plain numbers, strings and arrays: serialising cannot fail.
        serde_json::to_string(self).unwrap_or_else(|_| "null".into())
    }
}

/// The view of a comparison: every plan a layer (ours shown first), the
/// flights on the emulator (`compare --fly`) as layers of their own.
pub fn of_comparison(c: &Comparison) -> View3d {
    let mut layers = Vec::new();
    for (i, p) in c.plans.iter().enumerate() {
        let colour = super::plan_colour(i);
        let layer = Layer::new(
            p.name.clone(),
            LayerStyle::Plan,
            [colour.0, colour.1, colour.2],
            p.samples
                .iter()
                .map(|s| (s.position_m, Some(s.velocity_m_s.norm()))),
        );
        // Ours: the views the trajectory reaches, then the images in passing.
        let n_passing = if i == 0 {
            c.ours.in_passing_poses.len().min(p.images.len())
        } else {
            0
        };
        let (views, passing) = p.images.split_at(p.images.len() - n_passing);
        let summary = match c.rows.get(i) {
            Some(r) => format!(
                "{} images, {:.1} % of cells seen ≥ 1, {:.1} % ≥ {}; {:.0} m, {:.0} s",
                r.images, r.coverage_1_pct, r.coverage_k_pct, r.k, r.path_length_m, r.flight_time_s
            ),
            None => String::new(),
        };
        layers.push(
            layer
                .with_images(views, ImageKind::View)
                .with_images(passing, ImageKind::InPassing)
                .with_cells(p.cell_counts.clone(), summary)
                .shown(i == 0),
        );
    }
    for row in c.flown.iter().flatten() {
        if let Some(f) = &row.flown {
            layers.push(
                Layer::new(
                    format!("{} flown", row.plan),
                    LayerStyle::Flown,
                    [40, 40, 40],
                    f.track_enu_m.iter().map(|p| (*p, None)),
                )
                .with_image_positions(&f.capture_positions_enu_m)
                .with_cells(
                    Vec::new(),
                    format!(
                        "emulator: {} captures, {:.1} % of cells seen ≥ 1",
                        f.captures, f.coverage_1_pct
                    ),
                )
                .shown(c.plans.first().is_some_and(|p| p.name == row.plan)),
            );
        }
    }
    let k = c.rows.first().map_or(2, |r| r.k);
    View3d::new(
        format!("3D view: {}", c.mission),
        &c.scene,
        &c.view_plan.surface,
        &c.view_plan.visibility.camera,
        &c.home_m,
        k,
        layers,
    )
}

/// The page section: canvas, legend and controls (built by the viewer), the
/// data and the viewer script. Until the script runs, a message over the
/// canvas says the view needs JavaScript; it stays (with the reason) when
/// WebGL is missing.
pub fn html_section(v: &View3d) -> String {
    let (points, cells, images, path) = v.counts();
    let mut s = String::new();
    s.push_str(STYLE);
    s.push_str(&format!(
        "<section id=\"view3d\" class=\"v3\" data-status=\"loading\">\n<h2>{}</h2>\n",
        super::esc(&v.title)
    ));
    s.push_str("<div class=\"v3-wrap\"><canvas id=\"view3d-canvas\"></canvas>");
    s.push_str("<div id=\"view3d-message\" class=\"v3-msg\">3D view unavailable: it needs JavaScript and WebGL.</div></div>\n");
    s.push_str("<div id=\"view3d-legend\" class=\"v3-legend\"></div>\n");
    s.push_str("<div id=\"view3d-controls\" class=\"v3-controls\"></div>\n");
    s.push_str(&format!(
        "<p class=\"v3-help\">Drag: orbit · right-drag or shift-drag: pan · wheel: zoom · double-click: reset. {points} of {} cloud points, {cells} surface cells, {images} images, {path} path vertices; x east, y north, z up (m).</p>\n",
        v.cloud.points_in_scene
    ));
    // "</" cannot end the script element early inside a JSON string.
    s.push_str("<script type=\"application/json\" id=\"view3d-data\">");
    s.push_str(&v.to_json().replace("</", "<\\/"));
    s.push_str("</script>\n<script>\n");
    s.push_str(VIEWER_JS);
    s.push_str("\n</script>\n</section>\n");
    s
}

const STYLE: &str = "<style>.v3-wrap{position:relative;width:100%;height:600px;border:1px solid #bbb}\
#view3d-canvas{display:block;width:100%;height:100%;background:#eef1f5;cursor:grab}\
.v3-msg{position:absolute;left:10%;right:10%;top:40%;padding:1em;background:#fff;border:2px solid #b00020;color:#b00020;font-weight:bold;text-align:center}\
.v3-legend{display:flex;flex-wrap:wrap;gap:2px 22px;margin:.4em 0;font-size:13px}\
.v3-legend .sw{display:inline-block;width:12px;height:12px;margin-right:4px;vertical-align:middle;border:1px solid #888}\
.v3-legend .bar{display:inline-block;width:120px;height:10px;vertical-align:middle;margin:0 4px}\
.v3-controls{margin:.4em 0;font-size:14px}.v3-controls label{margin-right:1.2em;white-space:nowrap}\
.v3-help{color:#555;font-size:13px;margin:.2em 0}</style>\n";

fn cm(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

fn mrad(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn cm3(p: &Point3<f64>) -> [f64; 3] {
    [cm(p.x), cm(p.y), cm(p.z)]
}

fn cm3_arr(p: &[f64; 3]) -> [f64; 3] {
    [cm(p[0]), cm(p[1]), cm(p[2])]
}

/// At most `n` items by an even stride, the last always kept.
fn stride_keep_last<T: Copy>(v: &[T], n: usize) -> Vec<T> {
    if v.len() <= n {
        return v.to_vec();
    }
    let step = v.len().div_ceil(n.saturating_sub(1).max(1));
    let mut out: Vec<T> = v.iter().step_by(step).copied().collect();
    if !(v.len() - 1).is_multiple_of(step) {
        if let Some(&last) = v.last() {
            out.push(last);
        }
    }
    out
}

type Box3 = ([f64; 3], [f64; 3]);

/// The box of the layers, home and the target cloud.
fn fit_box(scene: &Scene, home: &Point3<f64>, layers: &[Layer]) -> Box3 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut see = |p: [f64; 3]| {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    };
    see(home.coords.into());
    for p in &scene.target.cloud.positions_m {
        see(p.coords.into());
    }
    for l in layers {
        l.positions().for_each(&mut see);
    }
    (lo, hi)
}

/// The cloud by class, ground and the rest cropped to the fit box grown by
/// half its size across, then strided to at most [`MAX_CLOUD_POINTS`].
fn cloud_view(scene: &Scene, fit: &Box3) -> CloudView {
    let cloud = &scene.cloud;
    let mut class = vec![CLASS_OTHER; cloud.len()];
    for &i in &scene.ground {
        if let Some(c) = class.get_mut(i) {
            *c = CLASS_GROUND;
        }
    }
    for k in &scene.clusters {
        let c = if scene.target.cluster_ids.contains(&k.id) {
            CLASS_TARGET
        } else {
            CLASS_OBSTACLE
        };
        for &i in &k.indices {
            if let Some(x) = class.get_mut(i) {
                *x = c;
            }
        }
    }
    let grow = 0.5 * (fit.1[0] - fit.0[0]).max(fit.1[1] - fit.0[1]).max(1.0);
    let near = |p: &Point3<f64>| {
        p.x >= fit.0[0] - grow
            && p.x <= fit.1[0] + grow
            && p.y >= fit.0[1] - grow
            && p.y <= fit.1[1] + grow
    };
    let of_class = |c: u8, crop: bool| -> Vec<usize> {
        (0..cloud.len())
            .filter(|&i| class[i] == c && (!crop || near(&cloud.positions_m[i])))
            .collect()
    };
    let target = of_class(CLASS_TARGET, false);
    let obstacle = of_class(CLASS_OBSTACLE, true);
    let other = of_class(CLASS_OTHER, true);
    let ground = of_class(CLASS_GROUND, true);
    let mut left = MAX_CLOUD_POINTS;
    let mut budget = |n: usize, cap: usize| {
        let b = n.min(cap).min(left);
        left -= b;
        b
    };
    let picks = [
        (CLASS_TARGET, budget(target.len(), 9_000), &target),
        (CLASS_OBSTACLE, budget(obstacle.len(), 4_000), &obstacle),
        (CLASS_OTHER, budget(other.len(), 1_000), &other),
        (CLASS_GROUND, budget(ground.len(), usize::MAX), &ground),
    ];
    let mut v = CloudView {
        points_in_scene: cloud.len(),
        ..CloudView::default()
    };
    for (c, n, idx) in picks {
        if n == 0 {
            continue;
        }
        let step = idx.len().div_ceil(n).max(1);
        for &i in idx.iter().step_by(step) {
            v.xyz_enu_m.extend(cm3(&cloud.positions_m[i]));
            v.class.push(c);
        }
    }
    v
}

fn keep_out_view(k: &KeepOut) -> KeepOutView {
    let e = &k.ellipsoid;
    let mut axes = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            axes[3 * i + j] = mrad(e.axes[i][j]);
        }
    }
    KeepOutView {
        kind: k.kind,
        hull_enu_m: k.hull_vertices_m.iter().flat_map(cm3_arr).collect(),
        hull_triangles: k.hull_triangles.iter().flatten().copied().collect(),
        centre_enu_m: cm3_arr(&e.centre_m),
        semi_axes_m: cm3_arr(&e.semi_axes_m),
        axes,
    }
}

fn cells_view(surface: &Surface) -> CellsView {
    let mut v = CellsView::default();
    for c in &surface.cells {
        v.centre_enu_m.extend(cm3_arr(&c.centroid_m));
        v.normal.extend(c.normal.map(mrad));
        v.radius_m.push(cm(c.radius_m));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_keep_the_last_item_and_the_bound() {
        let v: Vec<usize> = (0..10_001).collect();
        let s = stride_keep_last(&v, 5_000);
        assert!(s.len() <= 5_000, "{}", s.len());
        assert_eq!(s.first(), Some(&0));
        assert_eq!(s.last(), Some(&10_000));
        let short: Vec<usize> = (0..7).collect();
        assert_eq!(stride_keep_last(&short, 5_000), short);
    }

    #[test]
    fn numbers_are_rounded_for_the_page() {
        let l = Layer::new(
            "p",
            LayerStyle::Plan,
            [1, 2, 3],
            [(Point3::new(1.23456, -2.0001, 3.0), Some(4.5678))],
        )
        .with_images(
            &[Pose {
                position_m: [0.5, 0.25, 10.0],
                yaw_rad: 0.12345,
                pitch_rad: -1.0,
            }],
            ImageKind::InPassing,
        );
        assert_eq!(l.path_enu_m, vec![1.23, -2.0, 3.0]);
        assert_eq!(l.speed_m_s, vec![4.57]);
        assert_eq!(l.images, vec![0.5, 0.25, 10.0, 0.123, -1.0]);
        assert_eq!(l.image_kind, vec![1]);
        let j = serde_json::to_string(&l).unwrap();
        assert!(j.contains("[1.23,-2.0,3.0]"), "{j}");
    }
}
