//! Our plan against the patterns a ground station already offers, on the same
//! scene, camera and vehicle (issue 7).
//!
//! ```text
//! Mission ─► Scene ─► plan::run_on_scene: views, cover, SCvx, verification
//!        ├─► ours: the verified SCvx trajectory        ┐
//!        └─► baselines: survey, orbits, structure scan │─► images + flown path
//!               ─► waypoint speed profile (waypoint_flight.rs) ┘
//!        ─► metrics (same visibility model for every plan) ─► table
//! ```
//!
//! The baselines are waypoint missions ([`baselines`]); they are flown with
//! [`profile::fly`] — trapezoidal per leg at the vehicle's speed limit, with
//! the acceleration limited to a = min(g sin θ_tilt, T_max/m − g) (so the tilt of
//! a + g ẑ stays within θ_tilt in any direction), stopping at
//! turns ≥ 45° and passing through gentler ones (orbits, the straight runs
//! of a survey line). SCvx is not tractable for their hundreds of images
//! (N ≥ images + 2 nodes), and a ground station flies them exactly this way.
//!
//! Our plan is [`crate::plan::run_on_scene`]'s (the scene is processed once
//! and shared). Its images are the poses the optimised trajectory actually
//! reaches at its view nodes (position and camera axis of the state),
//! not the planned look-at poses; its samples are the SCvx states and
//! controls propagated between the nodes (thrust from the optimised control,
//! body rate ω and attitude from the state). When the pipeline gives no
//! trajectory (SCvx fails, or verification refuses the converged plan), our
//! views are flown as a waypoint mission like the baselines and the row is
//! named `ours (fallback)`.

pub mod aim;
pub mod baselines;
pub mod fly;
pub mod metrics;
pub mod reconstructability;
/// The autopilot's flight of a waypoint mission (now [`crate::waypoint_flight`]).
pub use crate::waypoint_flight as profile;

use nalgebra::{Point3, UnitQuaternion, Vector3, Vector4};
use serde::Serialize;

use std::sync::Arc;

use crate::mission::Mission;
use crate::plan::{PlanError, PlanOptions};
use crate::scene::keepout::KeepOutKind;
use crate::scene::pipeline::Scene;
use crate::traj::model::{rotation, G0};
use crate::traj::{PlannedView, SampledTrajectory, Trajectory};
use crate::views::camera::{Camera, Pose};
use crate::views::{ViewPlan, ViewsError};
pub use aim::{Aim, AimEntry, Markup};
use baselines::{BaselineParams, Footprint};
use metrics::{PathSample, PlanMetrics};
use profile::Waypoint;

/// A failure of the comparison.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// The scene stage failed.
    #[error("compare: scene: {0}")]
    Scene(#[from] crate::scene::pipeline::SceneError),
    /// The views stage failed.
    #[error("compare: {0}")]
    Views(#[from] ViewsError),
    /// Our plan failed before its trajectory stage (scene, views, cover).
    #[error("compare: our plan: {0}")]
    Plan(#[from] PlanError),
    /// The scene has no target keep-out zone.
    #[error("compare: the scene has no target keep-out zone")]
    NoTargetZone,
    /// Our plan came back without its SCvx trajectory although asked for it
    /// (strict).
    #[error("compare: our plan has no SCvx trajectory")]
    NoTrajectory,
    /// An output could not be written.
    #[error("compare: {0}")]
    Output(#[from] crate::output::OutputError),
    /// JSON encoding failed.
    #[error("compare: JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// One plan's images and flown path.
#[derive(Debug, Clone, Serialize)]
pub struct PlanRecord {
    /// Plan name.
    pub name: String,
    /// One line on how it was made.
    pub description: String,
    /// Image poses, ENU.
    pub images: Vec<Pose>,
    /// The flown path.
    #[serde(skip)]
    pub samples: Vec<PathSample>,
    /// Per surface cell, how many images see it.
    #[serde(skip)]
    pub cell_counts: Vec<u32>,
    /// Per surface cell, the multi-view geometry of the images that see it.
    #[serde(skip)]
    pub cell_geometry: Vec<reconstructability::CellGeometry>,
    /// The waypoint mission (baselines only).
    #[serde(skip)]
    pub waypoints: Vec<Waypoint>,
    /// What the MAVLink stage uploads for it (`compare --fly`).
    #[serde(skip)]
    pub mission: Option<fly::MissionSource>,
}

/// Our plan: the views chosen by the cover and the trajectory through them,
/// as [`crate::plan::run_on_scene`] made it.
#[derive(Debug, Clone)]
pub struct OurPlan {
    /// Candidate ids chosen by the cover.
    pub selected: Vec<usize>,
    /// The chosen views (planned poses), in cover order.
    pub views: Vec<PlannedView>,
    /// The optimiser's waypoints: `views`, then the detours around the
    /// keep-outs (no images).
    pub route: Vec<PlannedView>,
    /// The converged, verified trajectory and its resampling, or why the
    /// pipeline gave none (then ours is flown as a waypoint mission).
    pub flight: Result<(Trajectory, SampledTrajectory), Arc<PlanError>>,
    /// Camera poses of the images in passing (`plan::captures`), whose
    /// triggers follow the views' in the sampled trajectory (ids from
    /// `views.len()`); empty for the waypoint fallback.
    pub in_passing_poses: Vec<Pose>,
    /// Where the flight ends, ENU m (the start unless `trajectory.end_m`).
    pub end_m: Point3<f64>,
}

/// Limits the dynamics plots draw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    /// Speed, m/s.
    pub max_speed_m_s: f64,
    /// Thrust interval, N.
    pub thrust_n: [f64; 2],
    /// Tilt, rad.
    pub max_tilt_rad: f64,
    /// Body rate, rad/s.
    pub max_rate_rad_s: f64,
    /// Line-of-sight cone half-angle, rad.
    pub los_max_rad: f64,
    /// Waypoint-mission acceleration, m/s².
    pub accel_m_s2: f64,
}

/// Everything `scanplan compare` computes.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// Mission name.
    pub mission: String,
    /// The scene.
    pub scene: Scene,
    /// The views stage's surface and candidates.
    pub view_plan: ViewPlan,
    /// The baselines' settings.
    pub baseline_params: BaselineParams,
    /// The footprint they were built on.
    pub footprint: Footprint,
    /// Home (start and end of every plan), ENU m.
    pub home_m: Point3<f64>,
    /// The line-of-sight aim point, ENU m.
    pub target_centre_m: Point3<f64>,
    /// Our plan.
    pub ours: OurPlan,
    /// Ours first, then survey, orbits, structure scan.
    pub plans: Vec<PlanRecord>,
    /// The table, same order as `plans`.
    pub rows: Vec<PlanMetrics>,
    /// Limits of the vehicle.
    pub limits: Limits,
    /// Every plan flown on the emulator ([`fly::fly_all`]), same order as
    /// `plans`; None until flown.
    pub flown: Option<Vec<fly::FlownRow>>,
    /// The safety gate on our plan's modelled flight (what `plan` and
    /// `dry-run` check before anything flies).
    pub ours_gate: fly::GateVerdict,
}

impl Comparison {
    /// The aim's verdict on the modelled figures; None without a baseline.
    pub fn aim(&self) -> Option<Aim> {
        let e: Vec<AimEntry> = self
            .rows
            .iter()
            .map(|r| AimEntry {
                plan: &r.plan,
                coverage_pct: r.coverage_1_pct,
                flight_time_s: r.flight_time_s,
            })
            .collect();
        let (ours, baselines) = e.split_first()?;
        Aim::of(*ours, baselines, self.ours.flight.is_ok())
            .map(|a| a.with_unsafe(self.ours_unsafe()))
    }

    /// Why our plan may not be flown: it fails the safety gate, or its
    /// modelled flight enters a keep-out hull (None: neither).
    pub fn ours_unsafe(&self) -> Option<String> {
        if !self.ours_gate.passed {
            return Some(format!(
                "ours fails the safety gate: {}",
                self.ours_gate.summary
            ));
        }
        self.rows
            .first()
            .filter(|r| r.min_clearance_m < 0.0)
            .map(|r| {
                format!(
                    "ours enters a keep-out: least clearance {:.2} m",
                    r.min_clearance_m
                )
            })
    }

    /// The aim's verdict on the flown figures (emulator flight time, coverage
    /// from the capture poses), over the plans whose flight completed; None
    /// when not flown or when ours or every baseline did not complete.
    pub fn aim_flown(&self) -> Option<Aim> {
        let rows = self.flown.as_ref()?;
        fn entry(r: &fly::FlownRow) -> Option<AimEntry<'_>> {
            r.flown.as_ref().map(|f| AimEntry {
                plan: &r.plan,
                coverage_pct: f.coverage_1_pct,
                flight_time_s: f.flight_time_s,
            })
        }
        let (ours, baselines) = rows.split_first()?;
        let baselines: Vec<AimEntry> = baselines.iter().filter_map(entry).collect();
        Aim::of(entry(ours)?, &baselines, self.ours.flight.is_ok())
            .map(|a| a.with_unsafe(self.ours_unsafe()))
    }

    /// The JSON document of `compare.json`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "mission": self.mission,
            "cells": self.view_plan.surface.len(),
            "coverable_cells": self.view_plan.viewability.coverable_cells(),
            "home_m": [self.home_m.x, self.home_m.y, self.home_m.z],
            "target_centre_m": [self.target_centre_m.x, self.target_centre_m.y, self.target_centre_m.z],
            "baselines": self.baseline_params,
            "limits": self.limits,
            "rows": self.rows,
            "plans": self.plans.iter().map(|p| serde_json::json!({
                "name": p.name, "description": p.description, "images": p.images.len(),
            })).collect::<Vec<_>>(),
            "scvx_iterations": self.ours.flight.as_ref().map(|f| f.0.iterations()).ok(),
            "scvx_converged": self.ours.flight.as_ref().map(|f| f.0.converged).ok(),
            "scvx_error": self.ours.flight.as_ref().err().map(|e| e.to_string()),
            "ours_from_scvx": self.ours.flight.is_ok(),
            "ours_gate": self.ours_gate,
            "aim": self.aim(),
            "flown": self.flown,
            "aim_flown": self.aim_flown(),
        })
    }
}

/// Progress callbacks (the CLI draws bars; the library stays silent).
pub trait Progress {
    /// A stage begins.
    fn stage(&self, _name: &str) {}
}

/// No progress output.
pub struct Silent;
impl Progress for Silent {}

/// Runs the whole comparison for a mission: the scene once, then our plan by
/// [`crate::plan::run_on_scene`] (views, cover, SCvx, verification) and the
/// baselines on that scene and view plan.
///
/// When the pipeline fails in its trajectory stage (SCvx fails, no take-off
/// point, or the converged plan is refused by verification), our views are
/// flown as a waypoint mission in tour order like the baselines, and the
/// table says so; any other failure is an error.
pub fn run(mission: &Mission, progress: &dyn Progress) -> Result<Comparison, CompareError> {
    progress.stage("scene");
    let t = std::time::Instant::now();
    let scene = crate::scene::pipeline::process_section(&mission.scene, &mission.base_dir)?;
    let scene_s = t.elapsed().as_secs_f64();
    progress.stage("views, cover, SCvx, verification (ours)");
    // strict: the SCvx plan or its refusal; the fallback is built below,
    // with the same route and profile `plan` offers, and flagged.
    let opts = PlanOptions {
        strict: true,
        ..PlanOptions::default()
    };
    let (ours, view_plan, home_m) = match crate::plan::run_on_scene(&scene, scene_s, mission, &opts)
    {
        Ok(crate::plan::PlanOutcome {
            trajectory: Some(trajectory),
            views,
            problem,
            sampled,
            in_passing_poses,
            ..
        }) => {
            let home_m = problem.start_m;
            (
                OurPlan {
                    selected: views.selected,
                    views: views.planned,
                    route: problem.views,
                    flight: Ok((trajectory, sampled)),
                    in_passing_poses,
                    end_m: problem.end_m,
                },
                views.plan,
                home_m,
            )
        }
        Ok(_) => return Err(CompareError::NoTrajectory),
        Err(
            e @ (PlanError::Trajectory(_) | PlanError::Refused { .. } | PlanError::NoStart { .. }),
        ) => {
            tracing::warn!(error = %e, "our plan failed in its trajectory stage: waypoint fallback");
            progress.stage("views + cover (ours, waypoint fallback)");
            let (views, _, _) = crate::plan::run_views(&scene, mission, &opts)?;
            // The same start and end the optimiser was given (a home of our
            // own when no start was found).
            let (home_m, end_m, route) =
                match crate::plan::trajectory_problem(&scene, &views, mission, &opts) {
                    Ok(p) => (p.start_m, p.end_m, p.views),
                    Err(_) => {
                        let zone = target_zone(&scene)?;
                        let bp = baseline_params(mission);
                        let top = crate::safety::GroundGrid::top_of_scene(&scene);
                        let fp = footprint_of(&views.plan.frame, zone, &bp, top.as_ref());
                        let home = home_point(&scene, &fp, &bp, mission);
                        (home, home, views.planned.clone())
                    }
                };
            (
                OurPlan {
                    selected: views.selected,
                    views: views.planned,
                    route,
                    flight: Err(std::sync::Arc::new(e)),
                    in_passing_poses: Vec::new(),
                    end_m,
                },
                views.plan,
                home_m,
            )
        }
        Err(e) => return Err(CompareError::Plan(e)),
    };
    compare_on(mission, scene, view_plan, ours, home_m, progress)
}

/// The baselines' footprint of the target `zone` with the ground under their
/// paths: `ground_top`, the top of the scene's ground the safety gate's
/// `min_agl` checks against ([`crate::safety::GroundGrid::top_of_scene`]), so
/// that the lowest layer and orbit keep their clearance above the ground the
/// vehicle flies over.
fn footprint_of(
    frame: &crate::views::candidates::TargetFrame,
    zone: &crate::scene::keepout::KeepOut,
    bp: &BaselineParams,
    ground_top: Option<&crate::safety::GroundGrid>,
) -> Footprint {
    let fp = Footprint::of(frame, &zone.hull_vertices_m);
    match ground_top {
        Some(g) => fp.with_ground_under_paths(bp, |x, y| g.height_m(x, y)),
        None => fp,
    }
}

fn target_zone(scene: &Scene) -> Result<&crate::scene::keepout::KeepOut, CompareError> {
    scene
        .keep_outs
        .iter()
        .find(|k| k.kind == KeepOutKind::Target)
        .ok_or(CompareError::NoTargetZone)
}

fn baseline_params(mission: &Mission) -> BaselineParams {
    BaselineParams::from_section(
        &mission.compare,
        mission.views.standoff_m,
        mission.vehicle.min_clearance_m,
    )
}

/// The comparison on an already processed scene, view plan and our plan;
/// every plan starts and ends at `home_m`.
pub fn compare_on(
    mission: &Mission,
    scene: Scene,
    view_plan: ViewPlan,
    ours: OurPlan,
    home_m: Point3<f64>,
    progress: &dyn Progress,
) -> Result<Comparison, CompareError> {
    let zone = target_zone(&scene)?;
    let bp = baseline_params(mission);
    let ctx = crate::safety::SafetyContext::new(&mission.geofence, &mission.vehicle, Some(&scene));
    let footprint = footprint_of(&view_plan.frame, zone, &bp, ctx.ground_top.as_ref());
    // The optimiser's line-of-sight aim point (plan::trajectory_problem).
    let target_centre_m = Point3::from(zone.ellipsoid.centre_m);
    let vp = mission.vehicle.params();
    // g sin θ keeps the tilt of a + g ẑ within θ for an acceleration in any
    // direction (a climb that decelerates too).
    let speed = crate::plan::fallback::speed_limits(&vp);
    let accel = speed.accel_m_s2;
    let limits = Limits {
        max_speed_m_s: vp.max_speed_m_s,
        thrust_n: [vp.thrust_min_n, vp.thrust_max_n],
        max_tilt_rad: vp.max_tilt_rad,
        max_rate_rad_s: vp.max_rate_rad_s,
        los_max_rad: mission.trajectory.los_max_deg.to_radians(),
        accel_m_s2: accel,
    };
    let k_report = (mission.views.k as u32).max(2);
    let cos_los = limits.los_max_rad.cos();
    let cam = view_plan.visibility.camera;

    let mut plans = vec![our_record(
        mission,
        &scene,
        &ours,
        home_m,
        &target_centre_m,
        &speed,
    )];
    plans.extend(baseline_records(
        mission, &footprint, &bp, &cam, &speed, home_m,
    ));
    progress.stage("visibility of every plan's images");
    let n_cells = view_plan.surface.len();
    for p in &mut plans {
        let a = crate::views::seen_by(&view_plan, &scene, &p.images);
        let columns = a.columns();
        let cameras_m: Vec<[f64; 3]> = p.images.iter().map(|i| i.position_m).collect();
        p.cell_geometry = reconstructability::per_cell(
            &view_plan.surface.cells,
            &cameras_m,
            &columns,
            &reconstructability::Criteria::default(),
        );
        p.cell_counts = metrics::cell_counts(n_cells, columns);
    }
    let rows = plans
        .iter()
        .map(|p| metrics::PlanMetrics {
            reconstructable_pct: reconstructability::share_pct(
                &p.cell_geometry,
                &reconstructability::Criteria::default(),
            ),
            ..metrics::score(
                &p.name,
                p.images.len(),
                &p.cell_counts,
                k_report,
                &p.samples,
                &target_centre_m,
                cos_los,
                &scene.keep_outs,
            )
        })
        .collect();
    let ours_gate = match plans.first().and_then(|p| p.mission.as_ref()) {
        Some(m) => fly::gate(&m.trajectory, &ctx),
        None => fly::GateVerdict {
            passed: false,
            summary: "error: no mission".into(),
            detail: String::new(),
        },
    };
    Ok(Comparison {
        mission: mission.name.clone().unwrap_or_else(|| "mission".into()),
        scene,
        view_plan,
        baseline_params: bp,
        footprint,
        home_m,
        target_centre_m,
        ours,
        plans,
        rows,
        limits,
        flown: None,
        ours_gate,
    })
}

/// Our plan as the comparison flies and scores it: the SCvx trajectory with
/// the poses it reaches, or (no SCvx plan) the waypoint fallback `plan` offers.
fn our_record(
    mission: &Mission,
    scene: &Scene,
    ours: &OurPlan,
    home_m: Point3<f64>,
    target_centre_m: &Point3<f64>,
    speed: &profile::SpeedLimits,
) -> PlanRecord {
    let rate_hz = mission.trajectory.sample_rate_hz;
    let n_views = ours.views.len();
    let (our_samples, our_images, our_description, our_mission) = match &ours.flight {
        Ok((traj, _)) => {
            // The poses the optimised trajectory reaches at its view nodes
            // (position and camera axis of the state), detours excluded,
            // then the images in passing.
            let images: Vec<Pose> = crate::plan::captures::reached_view_poses(traj, n_views)
                .into_iter()
                .chain(ours.in_passing_poses.iter().copied())
                .collect();
            let d = format!(
                "{} views by {} cover + {} images in passing, SCvx trajectory ({} nodes, {} iterations, {}, verified); images at the poses the trajectory reaches",
                n_views,
                ours.in_passing_poses.len(),
                mission.views.method,
                traj.states.len(),
                traj.iterations(),
                if traj.converged { "converged" } else { "not converged" },
            );
            // What `scanplan dry-run` uploads: the sampled SCvx trajectory
            // with a trigger per view (ids in cover order) at its look-at
            // pose, then one per image in passing.
            let mission = ours
                .flight
                .as_ref()
                .ok()
                .map(|(_, sampled)| fly::MissionSource {
                    trajectory: sampled.clone(),
                    planned_poses: crate::plan::image_poses(&ours.views, &ours.in_passing_poses),
                    ours: true,
                });
            (samples_of_scvx(traj, rate_hz), images, d, mission)
        }
        Err(e) => {
            // No SCvx plan: the waypoint fallback `plan` offers — the same
            // views in tour order with the detours of every leg that cuts a
            // keep-out, the baselines' profile, the camera on each view's
            // look-at at the view and on the target between — and say so.
            let zones = crate::traj::keep_out_ellipsoids(&scene.keep_outs);
            let route = crate::plan::fallback::route(
                &home_m,
                &ours.end_m,
                &ours.views,
                target_centre_m,
                &zones,
                mission.trajectory.min_altitude_m,
            );
            let fb =
                crate::plan::fallback::fly(route, &ours.views, target_centre_m, speed, rate_hz);
            let images = ours
                .views
                .iter()
                .filter_map(|v| Pose::look_at(v.position_m, v.look_at_m))
                .collect();
            let d = format!(
                "NOT SCvx: {} views by {} cover flown as a waypoint mission in tour order, because the pipeline gave no trajectory ({e})",
                n_views, mission.views.method
            );
            let mission = Some(fly::MissionSource {
                trajectory: fb.sampled.clone(),
                planned_poses: crate::plan::image_poses(&ours.views, &[]),
                ours: true,
            });
            (point_mass_samples(&fb.flown), images, d, mission)
        }
    };
    PlanRecord {
        name: if ours.flight.is_ok() {
            "ours".into()
        } else {
            "ours (fallback)".into()
        },
        description: our_description,
        images: our_images,
        samples: our_samples,
        cell_counts: Vec::new(),
        cell_geometry: Vec::new(),
        waypoints: Vec::new(),
        mission: our_mission,
    }
}

/// The baselines (survey, orbits, structure scan) about the same footprint,
/// flown with the autopilot's waypoint profile at `speed`.
fn baseline_records(
    mission: &Mission,
    footprint: &Footprint,
    bp: &BaselineParams,
    cam: &Camera,
    speed: &profile::SpeedLimits,
    home_m: Point3<f64>,
) -> Vec<PlanRecord> {
    let (spacing, trigger) = baselines::survey_spacing_m(
        footprint.top_z_m + bp.survey_above_top_m - footprint.ground_z_m,
        cam.hfov_rad,
        cam.vfov_rad,
        bp.survey_front_overlap,
        bp.survey_side_overlap,
    );
    let (layers, layer_trigger) =
        baselines::structure_layers(footprint, bp, cam.hfov_rad, cam.vfov_rad);
    let alts = baselines::orbit_altitudes_m(footprint, bp);
    let patterns = [
        (
            "survey",
            format!(
                "nadir lawnmower {:.1} m above ground, {:.0}/{:.0} % overlap: lines {:.2} m apart, trigger {:.2} m",
                footprint.top_z_m + bp.survey_above_top_m - footprint.ground_z_m,
                100.0 * bp.survey_front_overlap,
                100.0 * bp.survey_side_overlap,
                spacing,
                trigger
            ),
            baselines::survey(footprint, bp, cam.hfov_rad, cam.vfov_rad, home_m),
        ),
        (
            "orbits",
            format!(
                "{} orbits r = {:.2} m at z = {}, image every {:.0}°, camera at the centre",
                alts.len(),
                baselines::orbit_radius_m(footprint, bp),
                alts.iter().map(|z| format!("{z:.1}")).collect::<Vec<_>>().join("/"),
                bp.orbit_step_rad.to_degrees()
            ),
            baselines::orbits(footprint, bp, home_m),
        ),
        (
            "structure_scan",
            format!(
                "{} layers at z = {:.1}..{:.1}, {:.1} m standoff, {:.0}/{:.0} % overlap, trigger {:.2} m, camera horizontal",
                layers.len(),
                layers.first().copied().unwrap_or(f64::NAN),
                layers.last().copied().unwrap_or(f64::NAN),
                bp.standoff_m,
                100.0 * bp.structure_front_overlap,
                100.0 * bp.structure_side_overlap,
                layer_trigger
            ),
            baselines::structure_scan(footprint, bp, cam.hfov_rad, cam.vfov_rad, home_m),
        ),
    ];
    let mut plans = Vec::new();
    for (name, description, wps) in patterns {
        let flown = profile::fly(&wps, speed, mission.trajectory.sample_rate_hz);
        let images: Vec<Pose> = flown
            .waypoints
            .iter()
            .filter(|w| w.image)
            .filter_map(|w| Pose::look_at(w.position_m, w.position_m + w.camera_dir))
            .collect();
        let samples = point_mass_samples(&flown);
        let (trajectory, planned_poses) = fly::waypoint_trajectory(&flown);
        plans.push(PlanRecord {
            name: name.into(),
            description,
            images,
            samples,
            cell_counts: Vec::new(),
            cell_geometry: Vec::new(),
            waypoints: flown.waypoints,
            mission: Some(fly::MissionSource {
                trajectory,
                planned_poses,
                ours: false,
            }),
        });
    }
    plans
}

/// Home: on the −x side of the target beyond the orbit radius, 2 m above its
/// ground (at least the trajectory's minimum altitude + 1 m), pushed further
/// out until it is outside every keep-out.
fn home_point(
    scene: &Scene,
    fp: &Footprint,
    bp: &BaselineParams,
    mission: &Mission,
) -> Point3<f64> {
    let z = (fp.ground_z_m + 2.0).max(mission.trajectory.min_altitude_m + 1.0);
    let mut d = fp.radius_m + bp.standoff_m + 3.0;
    for _ in 0..200 {
        let p = Point3::new(fp.axis_xy_m[0] - d, fp.axis_xy_m[1], z);
        let inside = scene
            .keep_outs
            .iter()
            .any(|k| k.ellipsoid.contains(&p) || k.contains(&p));
        if !inside {
            return p;
        }
        d += 0.5;
    }
    Point3::new(fp.axis_xy_m[0] - d, fp.axis_xy_m[1], z)
}

/// A flown waypoint mission as [`PathSample`]s (point mass: tilt of
/// a + g ẑ, no body rate).
pub fn point_mass_samples(flown: &profile::FlownMission) -> Vec<PathSample> {
    flown
        .samples
        .iter()
        .map(|s| {
            let t = s.accel_m_s2 + Vector3::new(0.0, 0.0, G0);
            PathSample {
                t_s: s.t_s,
                position_m: s.position_m,
                velocity_m_s: s.velocity_m_s,
                camera_dir: s.camera_dir,
                thrust_n: s.thrust_n,
                tilt_rad: (t.z / t.norm()).clamp(-1.0, 1.0).acos(),
                rate_rad_s: 0.0,
            }
        })
        .collect()
}

/// The sampled trajectory as [`PathSample`]s (boresight = the sample's camera
/// axis; body rate from consecutive attitudes).
pub fn samples_of_trajectory(s: &SampledTrajectory) -> Vec<PathSample> {
    let q_of = |a: &[f64; 4]| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(a[0], a[1], a[2], a[3]))
    };
    let n = s.samples.len();
    (0..n)
        .map(|i| {
            let x = &s.samples[i];
            let q = q_of(&x.attitude_wxyz);
            let c = x.camera_dir_enu();
            let zb = q * Vector3::z();
            let rate = if n < 2 {
                0.0
            } else {
                let (a, b) = if i + 1 < n { (i, i + 1) } else { (i - 1, i) };
                let dt = s.samples[b].t_s - s.samples[a].t_s;
                let dq =
                    q_of(&s.samples[a].attitude_wxyz).inverse() * q_of(&s.samples[b].attitude_wxyz);
                if dt > 0.0 {
                    dq.angle() / dt
                } else {
                    0.0
                }
            };
            PathSample {
                t_s: x.t_s,
                position_m: x.position_enu_m,
                velocity_m_s: x.velocity_enu_m_s,
                camera_dir: c,
                thrust_n: x.thrust_n,
                tilt_rad: zb.z.clamp(-1.0, 1.0).acos(),
                rate_rad_s: rate,
            }
        })
        .collect()
}

/// The SCvx trajectory as [`PathSample`]s at about `rate_hz`: each segment's
/// node state propagated (RK4, ≤ 5 ms steps) under the first-order-hold
/// control, as [`Trajectory::sampled`] does, keeping the whole state — thrust
/// T = u₀ of the optimised control, tilt of body z from the attitude, body
/// rate ‖ω‖ of the state, boresight the camera axis of the state.
pub fn samples_of_scvx(traj: &Trajectory, rate_hz: f64) -> Vec<PathSample> {
    let rate = if rate_hz.is_finite() && rate_hz > 0.0 {
        rate_hz
    } else {
        10.0
    };
    let mut out: Vec<PathSample> = Vec::new();
    let mut next_t = 0.0;
    let n_seg = traj.segment_dt_s.len();
    traj.propagate_segments(0.005, |k, t, x, u| {
        let ts = traj.node_times_s[k] + t;
        let end = k + 1 == n_seg && (traj.segment_dt_s[k] - t).abs() < 1e-9;
        if ts + 1e-9 < next_t && !end {
            return;
        }
        next_t = ts + 1.0 / rate;
        let qv = Vector4::new(x[6], x[7], x[8], x[9]);
        let r = rotation(&(qv / qv.norm()));
        let zb = r * Vector3::z();
        out.push(PathSample {
            t_s: ts,
            position_m: Point3::new(x[0], x[1], x[2]),
            velocity_m_s: Vector3::new(x[3], x[4], x[5]),
            camera_dir: crate::traj::model::camera_axis_of(&traj.model.camera, x),
            thrust_n: u[0],
            tilt_rad: zb.z.clamp(-1.0, 1.0).acos(),
            rate_rad_s: Vector3::new(x[10], x[11], x[12]).norm(),
        });
    });
    out
}

/// The table as fixed-width text (the terminal).
pub fn table_text(rows: &[PlanMetrics]) -> String {
    table(rows, false)
}

/// The table as GitHub markdown.
pub fn table_markdown(rows: &[PlanMetrics]) -> String {
    table(rows, true)
}

fn table(rows: &[PlanMetrics], md: bool) -> String {
    let k = rows.first().map_or(2, |r| r.k);
    let head = [
        "plan".to_string(),
        "images".into(),
        "cov ≥1 %".into(),
        format!("cov ≥{k} %"),
        "recon. %".into(),
        "path m".into(),
        "time s".into(),
        "∫‖T‖²dt kN²s".into(),
        "max LoS g".into(),
        "max LoS °".into(),
        "LoS viol. % t".into(),
        "min clear. m".into(),
    ];
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.plan.clone(),
                r.images.to_string(),
                format!("{:.1}", r.coverage_1_pct),
                format!("{:.1}", r.coverage_k_pct),
                format!("{:.1}", r.reconstructable_pct),
                format!("{:.1}", r.path_length_m),
                format!("{:.1}", r.flight_time_s),
                format!("{:.1}", r.energy_n2_s / 1e3),
                format!("{:.3}", r.max_los_value),
                format!("{:.1}", r.max_los_angle_deg),
                format!("{:.1}", r.los_violated_pct),
                format!("{:.2}", r.min_clearance_m),
            ]
        })
        .collect();
    render(&head, &body, md)
}

/// The flown table, modelled and flown figures side by side (None when not flown).
pub fn flown_table(c: &Comparison, md: bool) -> Option<String> {
    let flown = c.flown.as_ref()?;
    let k = c.rows.first().map_or(2, |r| r.k);
    let head = [
        "plan".to_string(),
        "gate".into(),
        "items".into(),
        "images".into(),
        "captures".into(),
        "time s model".into(),
        "time s flown".into(),
        "cov ≥1 % model".into(),
        "cov ≥1 % flown".into(),
        format!("cov ≥{k} % model"),
        format!("cov ≥{k} % flown"),
        "track max m".into(),
        "track RMS m".into(),
        "capture err m".into(),
        "wall s".into(),
    ];
    let body: Vec<Vec<String>> = c
        .rows
        .iter()
        .zip(flown)
        .map(|(r, f)| {
            let mut row = vec![r.plan.clone(), f.gate.summary.clone()];
            match &f.flown {
                Some(x) => row.extend([
                    x.mission_items.to_string(),
                    r.images.to_string(),
                    x.captures.to_string(),
                    format!("{:.1}", r.flight_time_s),
                    format!("{:.1}", x.flight_time_s),
                    format!("{:.1}", r.coverage_1_pct),
                    format!("{:.1}", x.coverage_1_pct),
                    format!("{:.1}", r.coverage_k_pct),
                    format!("{:.1}", x.coverage_k_pct),
                    format!("{:.2}", x.tracking_max_m),
                    format!("{:.2}", x.tracking_rms_m),
                    format!("{:.2}", x.capture_error_max_m),
                    format!("{:.1}", x.wall_time_s),
                ]),
                None => {
                    row.extend([
                        "-".to_string(),
                        r.images.to_string(),
                        "-".into(),
                        format!("{:.1}", r.flight_time_s),
                        "-".into(),
                        format!("{:.1}", r.coverage_1_pct),
                        "-".into(),
                        format!("{:.1}", r.coverage_k_pct),
                        "-".into(),
                        "-".into(),
                        "-".into(),
                        "-".into(),
                        "-".into(),
                    ]);
                }
            }
            row
        })
        .collect();
    let mut out = render(&head, &body, md);
    for f in flown {
        if let Some(e) = &f.error {
            out.push_str(&format!("{}: not flown: {e}\n", f.plan));
        }
    }
    Some(out)
}

/// The aim as one line, on the modelled or the flown figures.
pub fn aim_line(aim: Option<&Aim>, figures: &str) -> String {
    format!("aim ({figures}): {}", aim::sentence(aim, Markup::Plain))
}

/// The terminal output: the modelled table, the flown one when flown, and the aim on each.
pub fn report_text(c: &Comparison) -> String {
    let mut s = table_text(&c.rows);
    s.push_str(&aim_line(c.aim().as_ref(), "modelled"));
    s.push('\n');
    if let Some(t) = flown_table(c, false) {
        s.push_str("\nflown on the emulator (same MAVLink mission builder for every plan):\n");
        s.push_str(&t);
        s.push_str(&aim_line(c.aim_flown().as_ref(), "flown"));
        s.push('\n');
    }
    s
}

fn render(head: &[String], body: &[Vec<String>], md: bool) -> String {
    let widths: Vec<usize> = (0..head.len())
        .map(|c| {
            body.iter()
                .map(|r| r[c].chars().count())
                .chain([head[c].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let pad = |s: &str, w: usize, left: bool| {
        let n = s.chars().count();
        let fill = " ".repeat(w.saturating_sub(n));
        if left {
            format!("{s}{fill}")
        } else {
            format!("{fill}{s}")
        }
    };
    let line = |cells: &[String]| {
        let parts: Vec<String> = cells
            .iter()
            .enumerate()
            .map(|(c, s)| pad(s, widths[c], c == 0))
            .collect();
        if md {
            format!("| {} |", parts.join(" | "))
        } else {
            parts.join("  ")
        }
    };
    let mut out = String::new();
    out.push_str(&line(head));
    out.push('\n');
    if md {
        let sep: Vec<String> = widths
            .iter()
            .enumerate()
            .map(|(c, w)| {
                if c == 0 {
                    format!(":{}", "-".repeat((*w).max(2) - 1))
                } else {
                    format!("{}:", "-".repeat((*w).max(2) - 1))
                }
            })
            .collect();
        out.push_str(&format!("| {} |\n", sep.join(" | ")));
    } else {
        out.push_str(&"-".repeat(widths.iter().sum::<usize>() + 2 * (widths.len() - 1)));
        out.push('\n');
    }
    for r in body {
        out.push_str(&line(r));
        out.push('\n');
    }
    out
}

/// The markdown document of `compare.md`: the table, what each plan is, the aim.
pub fn markdown(c: &Comparison) -> String {
    let aim = c.aim();
    let mut s = format!(
        "# Plan comparison: {}\n\n{} surface cells ({} coverable by the candidates), k = {}; every plan starts and ends at home ({:.1}, {:.1}, {:.1}) m ENU.\n\n",
        c.mission,
        c.view_plan.surface.len(),
        c.view_plan.viewability.coverable_cells(),
        c.rows.first().map_or(2, |r| r.k),
        c.home_m.x,
        c.home_m.y,
        c.home_m.z
    );
    s.push_str(&table_markdown(&c.rows));
    s.push_str("\n| plan | how |\n|:--|:--|\n");
    for p in &c.plans {
        s.push_str(&format!("| {} | {} |\n", p.name, p.description));
    }
    s.push_str(&format!(
        "\nBaselines flown as waypoint missions: trapezoidal speed per leg at {:.1} m/s, a = {:.2} m/s², stop at turns ≥ 45°, pass-through otherwise. Coverage: the views stage's visibility model on every plan's image poses (ours from SCvx: the poses the trajectory reaches at its view nodes). LoS g = cos ψ_max − c·û (ψ_max = {:.0}°, ≤ 0 holds). Clearance, the same for every plan and as the safety gate: max over faces of n·p − d of the raw keep-out hull (not inflated; negative: inside; outside a lower bound on the distance), least over the flight and the zones.\n\n",
        c.limits.max_speed_m_s,
        c.limits.accel_m_s2,
        c.limits.los_max_rad.to_degrees()
    ));
    s.push_str(&format!(
        "**Aim** on the modelled figures (≥ coverage of the best baseline in ≤ 70 % of its flight time): {}.\n",
        aim::sentence(aim.as_ref(), Markup::Markdown)
    ));
    if let Some(t) = flown_table(c, true) {
        s.push_str(&format!(
            "\n## Flown on the emulator\n\nEvery plan turned into MISSION_ITEM_INTs by the same builder (take-off, waypoints thinned to 0.5 m with every image position kept, yaw, DO_CHANGE_SPEED, a gimbal command and IMAGE_START_CAPTURE per image, land), uploaded, verified and flown in AUTO on the in-process emulator. Gate: the safety gate on the modelled flight (flown anyway). Time flown: departure from the start to arrival at the end, simulated s. Coverage flown: the visibility kernel on the capture poses the emulator reports. Tracking: distance of the flown path from the modelled one. Hold at image waypoints: ours {:.1} s, baselines {:.1} s.\n\n",
            c.flown.as_ref().and_then(|f| f.first()).and_then(|r| r.flown.as_ref()).map_or(f64::NAN, |x| x.hold_at_views_s),
            c.flown.as_ref().and_then(|f| f.get(1)).and_then(|r| r.flown.as_ref()).map_or(f64::NAN, |x| x.hold_at_views_s),
        ));
        s.push_str(&t);
        s.push_str(&format!(
            "\n**Aim on the flown figures**: {}.\n",
            aim::sentence(c.aim_flown().as_ref(), Markup::Markdown)
        ));
    }
    s
}
