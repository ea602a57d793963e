//! The views stage (thesis ch. 3): which camera poses see the target's surface.
//!
//! ```text
//! Scene ─► Surface (octree cells) ─► Candidates (poses on primitives)
//!       ─► Viewability A (cells × candidates, sparse) ─► set cover (crate::cover)
//! ```
//!
//! - [`surface`]: octree leaves of the target as surface cells (3.3.3);
//! - [`camera`]: field of view, range, pose from a look-at point (3.3.1);
//! - [`candidates`]: cylinder rings, hemisphere and surface-offset views with
//!   keep-out, clearance, altitude and gimbal filters (3.3.1);
//! - [`hpr`]: Katz–Tal–Basri hidden-point removal (3.3.2);
//! - [`visibility`]: frustum → HPR → glance angle → range → obstacle line of
//!   sight, into the binary matrix A of eq. 3.1 (a_ij = 1 when view j sees
//!   cell i) (3.3.2).
//!
//! The set cover of A (3.4) then picks the fewest views v ∈ {0,1}ⁿ with
//! A v + δ ≥ k·1, δ marking the cells no candidate sees.
//!
//! Everything is local ENU metres; angles in radians inside (degrees only in
//! the mission file).

pub mod camera;
pub mod candidates;
pub mod export;
pub mod hpr;
pub mod settings;
pub mod surface;
pub mod visibility;

use nalgebra::Vector3;
use serde::Serialize;

pub use settings::ViewsSection;

use crate::scene::keepout::{KeepOut, KeepOutKind};
use crate::scene::pipeline::Scene;
use crate::vehicle::VehicleSection;
use camera::Camera;
use candidates::{Candidate, CandidateParams, CandidateStats, TargetFrame};
use surface::Surface;
use visibility::{Occluder, Viewability, VisibilityParams};

/// A failure of the views stage.
#[derive(Debug, thiserror::Error)]
pub enum ViewsError {
    /// The target has no points.
    #[error("views: the target has no points")]
    EmptyTarget,
    /// The target cloud carries no normals (the scene stage estimates them).
    #[error("views: the target cloud has no normals")]
    MissingNormals,
    /// The scene has no keep-out zone of kind `target`.
    #[error(
        "views: the scene has no target keep-out zone (its hull and cylinder place the candidates)"
    )]
    NoTargetZone,
    /// Every sampled candidate was filtered out.
    #[error("views: all {generated} candidate views were dropped ({inside_keep_out} inside keep-outs, {below_clearance} below the ground clearance, {above_max_alt} above vehicle.max_alt_m, {pitch_out_of_limits} outside the gimbal pitch limits); check views.standoff_m and [vehicle]")]
    NoCandidates {
        /// Poses sampled.
        generated: usize,
        /// Inside keep-outs.
        inside_keep_out: usize,
        /// Below clearance.
        below_clearance: usize,
        /// Above the altitude limit.
        above_max_alt: usize,
        /// Gimbal pitch out of limits.
        pitch_out_of_limits: usize,
    },
    /// The set cover failed.
    #[error("views: set cover: {0}")]
    Cover(#[from] crate::cover::CoverError),
    /// An output file could not be written.
    #[error("views: {0}")]
    Output(#[from] crate::output::OutputError),
    /// No candidate sees any surface cell.
    #[error("views: none of the {cells} surface cells is seen by any of the {candidates} candidates (check views.max_range_m, views.glance_max_deg, views.min_visible_fraction, views.standoff_m)")]
    NoCoverableCell {
        /// Surface cells.
        cells: usize,
        /// Candidates.
        candidates: usize,
    },
}

/// Everything the views stage computes before the set cover.
#[derive(Debug, Clone)]
pub struct ViewPlan {
    /// The target geometry the primitives were built on.
    pub frame: TargetFrame,
    /// Surface cells.
    pub surface: Surface,
    /// Candidate viewpoints (columns of A, in order).
    pub candidates: Vec<Candidate>,
    /// What the candidate filters removed.
    pub candidate_stats: CandidateStats,
    /// The viewability matrix the cover reads (field of view narrowed by
    /// `views.pointing_margin_deg`).
    pub viewability: Viewability,
    /// Visibility settings with the full field of view (what flown and
    /// baseline poses are scored with).
    pub visibility: VisibilityParams,
}

/// Converts the mission sections to the stage's SI parameters.
pub fn params(
    views: &ViewsSection,
    vehicle: &VehicleSection,
) -> (CandidateParams, VisibilityParams) {
    let cp = CandidateParams {
        standoff_m: views.standoff_m,
        ring_heights: views.ring_heights.clone(),
        ring_views: views.ring_views,
        sphere_views: views.sphere_views,
        surface_spacing_m: views.surface_spacing_m,
        pitch_min_rad: vehicle.gimbal_pitch_min_deg.to_radians(),
        pitch_max_rad: vehicle.gimbal_pitch_max_deg.to_radians(),
        max_alt_m: vehicle.max_alt_m,
        min_clearance_m: vehicle.min_clearance_m,
    };
    let vp = VisibilityParams {
        camera: Camera {
            hfov_rad: views.hfov_deg.to_radians(),
            vfov_rad: views.vfov_deg.to_radians(),
            min_range_m: views.min_range_m,
            max_range_m: views.max_range_m,
        },
        glance_max_rad: views.glance_max_deg.to_radians(),
        hpr_gamma: views.hpr_gamma,
        min_visible_fraction: views.min_visible_fraction,
        hpr_points_per_cell: views.hpr_points_per_cell,
    };
    (cp, vp)
}

/// The obstacle keep-outs (not the target's) as line-of-sight blockers.
pub fn occluders(keep_outs: &[KeepOut]) -> Vec<Occluder> {
    keep_outs
        .iter()
        .filter(|k| k.kind == KeepOutKind::Obstacle)
        .filter_map(Occluder::of)
        .collect()
}

/// The visibility model `plan` was computed with (target points of `scene`,
/// its surface, camera, thresholds and occluders), for recomputing coverage
/// from other poses ([`visibility::VisibilityModel::cells_seen`]).
pub fn visibility_model(scene: &Scene, plan: &ViewPlan) -> visibility::VisibilityModel {
    visibility::VisibilityModel {
        points_m: scene
            .target
            .cloud
            .positions_m
            .iter()
            .map(|p| p.coords)
            .collect(),
        surface: plan.surface.clone(),
        params: plan.visibility,
        occluders: occluders(&scene.keep_outs),
    }
}

/// Runs surface → candidates → visibility on a scene.
pub fn plan(
    scene: &Scene,
    views: &ViewsSection,
    vehicle: &VehicleSection,
) -> Result<ViewPlan, ViewsError> {
    let cloud = &scene.target.cloud;
    if cloud.is_empty() {
        return Err(ViewsError::EmptyTarget);
    }
    let normals = cloud.normals.as_ref().ok_or(ViewsError::MissingNormals)?;
    let zone = scene
        .keep_outs
        .iter()
        .find(|k| k.kind == KeepOutKind::Target)
        .ok_or(ViewsError::NoTargetZone)?;
    let frame = TargetFrame::of(zone, scene.target_ground_z_m);
    let (cp, vp) = params(views, vehicle);
    let surface = surface::build_surface(&cloud.positions_m, normals, views.cell_m);
    let (candidates, candidate_stats) =
        candidates::generate(&frame, &surface, &scene.keep_outs, &cp);
    if candidates.is_empty() {
        let s = candidate_stats;
        return Err(ViewsError::NoCandidates {
            generated: s.generated,
            inside_keep_out: s.inside_keep_out,
            below_clearance: s.below_clearance,
            above_max_alt: s.above_max_alt,
            pitch_out_of_limits: s.pitch_out_of_limits,
        });
    }
    let pts: Vec<Vector3<f64>> = cloud.positions_m.iter().map(|p| p.coords).collect();
    // the cover's matrix: field of view narrowed by the pointing margin
    let margin_rad = views.pointing_margin_deg.to_radians();
    let mut vp_cover = vp;
    vp_cover.camera.hfov_rad -= 2.0 * margin_rad;
    vp_cover.camera.vfov_rad -= 2.0 * margin_rad;
    let viewability = visibility::viewability(
        &pts,
        &surface,
        &candidates,
        &vp_cover,
        &occluders(&scene.keep_outs),
    );
    if viewability.coverable_cells() == 0 {
        return Err(ViewsError::NoCoverableCell {
            cells: surface.len(),
            candidates: candidates.len(),
        });
    }
    Ok(ViewPlan {
        frame,
        surface,
        candidates,
        candidate_stats,
        viewability,
        visibility: vp,
    })
}

/// Which of `plan`'s surface cells the camera `poses` see, with the same
/// visibility model and settings as the candidates (frustum → HPR → glance →
/// range → obstacle hulls of `scene`): column j lists the cells of `poses[j]`.
/// Used to score plans that did not come from the candidates (baselines, the
/// attitudes a trajectory reaches).
pub fn seen_by(plan: &ViewPlan, scene: &Scene, poses: &[camera::Pose]) -> Viewability {
    let pts: Vec<Vector3<f64>> = scene
        .target
        .cloud
        .positions_m
        .iter()
        .map(|p| p.coords)
        .collect();
    visibility::viewability_of_poses(
        &pts,
        &plan.surface,
        poses,
        &plan.visibility,
        &occluders(&scene.keep_outs),
    )
}

/// The set cover of A with every view costing 1: the fewest candidates such
/// that every coverable cell is seen by min(k, its candidate count) of them
/// (thesis 3.4; the cells no candidate sees are δ, reported in
/// `uncoverable_rows`).
pub fn select(
    plan: &ViewPlan,
    method: crate::cover::Method,
    k: u32,
) -> Result<crate::cover::Selection, ViewsError> {
    let a = &plan.viewability;
    let instance =
        crate::cover::SetCoverInstance::new(a.n_cells, vec![1.0; a.n_candidates], a.columns())?;
    let options = crate::cover::CoverOptions {
        method,
        k,
        ..crate::cover::CoverOptions::default()
    };
    Ok(crate::cover::solve(&instance, &options)?)
}

/// One method's result in a [`ViewsReport`].
#[derive(Debug, Clone, Serialize)]
pub struct MethodResult {
    /// Method name.
    pub method: String,
    /// Views chosen.
    pub views: usize,
    /// Proven lower bound on the number of views, if the method has one.
    pub lower_bound: Option<f64>,
    /// Wall-clock time, seconds.
    pub elapsed_s: f64,
}

/// What `scanplan views` reports (and writes as `views.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ViewsReport {
    /// Stage numbers.
    pub summary: ViewsSummary,
    /// Method whose selection was written.
    pub method: String,
    /// Chosen candidate ids, ascending.
    pub selected: Vec<u32>,
    /// Coverable cells the selection sees at least k times (or as often as
    /// any candidates can).
    pub covered_cells: usize,
    /// Coverable cells.
    pub coverable_cells: usize,
    /// Cells no candidate sees (δ).
    pub uncoverable_cells: usize,
    /// Greedy, SIP and the chosen method, side by side.
    pub comparison: Vec<MethodResult>,
    /// Time of surface + candidates + visibility, seconds.
    pub views_elapsed_s: f64,
}

impl std::fmt::Display for ViewsReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.summary;
        writeln!(
            f,
            "views: {} surface cells (leaf {:.3} m), {} candidates kept of {} ({} in keep-outs, {} below clearance, {} above ceiling, {} gimbal, {} thinned)",
            s.cells,
            s.leaf_m,
            s.candidates.kept,
            s.candidates.generated,
            s.candidates.inside_keep_out,
            s.candidates.below_clearance,
            s.candidates.above_max_alt,
            s.candidates.pitch_out_of_limits,
            s.candidates.thinned
        )?;
        writeln!(
            f,
            "  viewability: {} nonzeros, {} coverable cells, {} seen by no candidate ({:.2} s)",
            s.nnz, self.coverable_cells, self.uncoverable_cells, self.views_elapsed_s
        )?;
        for m in &self.comparison {
            writeln!(
                f,
                "  cover {:<10} {:>4} views{} ({:.3} s)",
                m.method,
                m.views,
                m.lower_bound
                    .map(|b| format!(", lower bound {b:.1}"))
                    .unwrap_or_default(),
                m.elapsed_s
            )?;
        }
        write!(
            f,
            "  selection ({}): {} views cover {}/{} coverable cells",
            self.method,
            self.selected.len(),
            self.covered_cells,
            self.coverable_cells
        )
    }
}

/// The views stage as the CLI runs it: plan, set cover with greedy, SIP and
/// `method` (once each), write the files of the best selection into `dir`.
pub fn run(
    scene: &Scene,
    views: &ViewsSection,
    vehicle: &VehicleSection,
    method: crate::cover::Method,
    dir: &std::path::Path,
) -> Result<(ViewsReport, export::ViewsFiles), ViewsError> {
    let t0 = std::time::Instant::now();
    let plan = plan(scene, views, vehicle)?;
    let views_elapsed_s = t0.elapsed().as_secs_f64();
    write_report(&plan, views_elapsed_s, views.k as u32, method, true, dir)
}

/// The second half of [`run`], for a `plan` already made (`views_elapsed_s`:
/// the seconds it took): set cover with `method` and, when
/// `compare_methods`, with greedy and SIP too (once each, each view costing 1,
/// coverage `k`), the files of the best selection among those run (fewest
/// views; ties: `method`'s) and `views.json` into `dir`.
pub fn write_report(
    plan: &ViewPlan,
    views_elapsed_s: f64,
    k: u32,
    method: crate::cover::Method,
    compare_methods: bool,
    dir: &std::path::Path,
) -> Result<(ViewsReport, export::ViewsFiles), ViewsError> {
    use crate::cover::Method;
    let mut sel = select(plan, method, k)?;
    let result = |m: Method, sel: &crate::cover::Selection| MethodResult {
        method: m.name().into(),
        views: sel.columns.len(),
        lower_bound: sel.lower_bound,
        elapsed_s: sel.elapsed_s,
    };
    let mut comparison = Vec::new();
    let own = result(method, &sel);
    let mut used = method;
    for m in [Method::Greedy, Method::Sip] {
        if compare_methods && m != method {
            let other = select(plan, m, k)?;
            comparison.push(result(m, &other));
            // Keep the best cover among the methods run (ties: `method`'s).
            if other.cost < sel.cost {
                (sel, used) = (other, m);
            }
        }
    }
    comparison.push(own);
    let selected: Vec<usize> = sel.columns.iter().map(|&j| j as usize).collect();
    let counts = export::coverage_counts(plan, &selected);
    let a = &plan.viewability;
    let covered_cells = (0..a.n_cells)
        .filter(|&i| a.views_per_cell[i] > 0 && counts[i] >= a.views_per_cell[i].min(k))
        .count();
    let files = export::write_views(plan, &selected, dir)?;
    let report = ViewsReport {
        summary: ViewsSummary::of(plan),
        method: used.name().into(),
        selected: sel.columns.clone(),
        covered_cells,
        coverable_cells: a.coverable_cells(),
        uncoverable_cells: a.n_cells - a.coverable_cells(),
        comparison,
        views_elapsed_s,
    };
    crate::output::write_json(&dir.join("views.json"), &report)?;
    Ok((report, files))
}

/// One line of numbers about a plan (what the CLI prints and writes).
#[derive(Debug, Clone, Serialize)]
pub struct ViewsSummary {
    /// Surface cells.
    pub cells: usize,
    /// Leaf edge, metres.
    pub leaf_m: f64,
    /// Candidate filter counts.
    pub candidates: CandidateStats,
    /// Nonzeros of A.
    pub nnz: usize,
    /// Cells seen by at least one candidate.
    pub coverable_cells: usize,
    /// Visibility counters.
    pub visibility: visibility::VisibilityStats,
}

impl ViewsSummary {
    /// The summary of a plan.
    pub fn of(plan: &ViewPlan) -> Self {
        Self {
            cells: plan.surface.len(),
            leaf_m: plan.surface.leaf_m,
            candidates: plan.candidate_stats,
            nnz: plan.viewability.nnz(),
            coverable_cells: plan.viewability.coverable_cells(),
            visibility: plan.viewability.stats,
        }
    }
}
