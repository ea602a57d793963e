//! The planning pipeline as one function: mission in, a verified trajectory out.
//!
//! ```text
//! Mission ─► scene::pipeline::process_section ─► Scene
//!         ─► views::plan (surface, candidates, A) ─► views::select (set cover)
//!         ─► TrajectoryProblem (start / end = home, node count from the views)
//!         ─► traj::tour::of_problem (view order) ─► traj::scvx (SCvx through it)
//!         ─► verification at ≥ 100 Hz ─► Trajectory
//!         ─► Trajectory::sampled(rate) ─► SampledTrajectory (what MAVLink reads)
//! ```
//!
//! **Start and end (home).** `[trajectory] start_m` / `end_m` when given (ENU m
//! of the mission frame). Otherwise the take-off point is chosen on a ring
//! about the target: at the horizontal radius of the farthest selected view
//! plus 2 m (growing in 2 m steps if needed), at the height
//! max(`trajectory.min_altitude_m`, ground under the target +
//! `vehicle.min_clearance_m`), in the direction (of 72) whose point is clear of
//! every keep-out ellipsoid inflated by 20 % and nearest to a selected view.
//! The end is the start (back home). `home_enu_m` is the ground point under
//! the start (z = the scene's ground estimate under the target); the MAVLink
//! outputs use a local frame centred there ([`home_frame`]).
//!
//! **Node count.** `max(trajectory.nodes, nodes_per_view · (views + detours) + 2)`, 10 per view by default (3, 6 and 8 did not converge on the built-in scene): the
//! initial guess puts every view on a node, and with one or two nodes between
//! consecutive views the FOH controls cannot both turn the camera to the next
//! view and keep the line of sight in between.
//!
//! **Verification.** `traj::solve` refuses on the worst violation alone;
//! here `traj::scvx::solve_unchecked` returns the verified iterate (after its
//! fallback to a slower initial guess, listed in `guess_attempts`) and the
//! plan is refused here, so that a refusal ([`PlanError::Refused`]) carries the
//! whole report (every constraint's worst sample), not only the worst one.
//!
//! **Refusal or fallback.** When the SCvx plan cannot be used — SCvx did not
//! converge, the plan fails verification, the convex solver failed, a
//! requirement is found unreachable before optimising, or no take-off point
//! was found — the cause is said in the user's terms ([`refusal::Refusal`]:
//! the cause, the constraints by keep-out cluster / view number and position
//! in degrees, metres, m/s, the mission settings that would help with their
//! current values). Unless [`PlanOptions::strict`], the selected views are
//! then flown as a waypoint mission ([`fallback`]); that fallback is offered
//! ([`PlanKind::Fallback`], with the cause) only when it passes the safety
//! gate (`safety::check` with the mission's `[geofence]` and `[vehicle]`)
//! and stays within `trajectory.min_altitude_m` and `vehicle.max_alt_m`;
//! otherwise the plan is refused ([`PlanError::Refused`]) saying why the
//! fallback was not offered either.

pub mod captures;
pub mod fallback;
pub mod refusal;

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::cover::{Method, Selection};
use crate::frames::{Geodetic, LocalFrame};
use crate::mavlink_out::{ExportError, MissionConfig, SetpointConfig};
use crate::mission::Mission;
use crate::output::OutputError;
use crate::scene::export::SceneSummary;
use crate::scene::keepout::KeepOutKind;
use crate::scene::pipeline::{Scene, SceneError};
use crate::traj::{
    PlannedView, SampledTrajectory, ScvxSettings, Trajectory, TrajectoryError, TrajectoryProblem,
    VerificationReport,
};
use crate::views::camera::Pose;
use crate::views::{ViewPlan, ViewsError};

/// Options of [`run`] that are not in the mission file.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// Set-cover method (None: the mission's `views.method`).
    pub method: Option<Method>,
    /// Nodes per selected view: N = max(trajectory.nodes, nodes_per_view · views + 2).
    pub nodes_per_view: usize,
    /// Refuse when the SCvx plan cannot be used, instead of offering the
    /// waypoint fallback.
    pub strict: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            method: None,
            nodes_per_view: 10,
            strict: false,
        }
    }
}

/// Which plan was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanKind {
    /// The SCvx trajectory, converged and verified.
    Scvx,
    /// The waypoint fallback through the same views (the SCvx plan could
    /// not be used: see [`FallbackOutcome::cause`]).
    Fallback,
}

/// What the waypoint fallback is, and why it was made.
#[derive(Debug, Clone)]
pub struct FallbackOutcome {
    /// Why the SCvx plan was not used.
    pub cause: refusal::Refusal,
    /// The safety gate's report on the fallback (passed).
    pub gate: crate::safety::SafetyReport,
    /// The route and its speed profile.
    pub flight: fallback::FallbackFlight,
    /// The SCvx trajectory that was not used (None when SCvx gave none).
    pub scvx_attempt: Option<Box<Trajectory>>,
}

/// A failure of the planning pipeline: each stage's error, or a refused plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The scene stage failed.
    #[error("plan: scene stage: {0}")]
    Scene(SceneError),
    /// The views stage (or its set cover) failed.
    #[error("plan: views stage: {0}")]
    Views(ViewsError),
    /// `views.method` is not a set-cover method.
    #[error("plan: views.method: {0}")]
    Method(String),
    /// The set cover chose no view.
    #[error("plan: the set cover chose no view ({candidates} candidates, {cells} cells)")]
    NoViews {
        /// Candidates.
        candidates: usize,
        /// Surface cells.
        cells: usize,
    },
    /// No clear take-off point was found.
    #[error("plan: no take-off point clear of the {keep_outs} keep-out zones within {radius_m:.1} m of the target; set trajectory.start_m")]
    NoStart {
        /// Keep-out zones.
        keep_outs: usize,
        /// Largest ring radius tried, m.
        radius_m: f64,
    },
    /// The trajectory stage failed (malformed or infeasible problem, solver failure).
    #[error("plan: trajectory stage: {0}")]
    Trajectory(TrajectoryError),
    /// The SCvx plan cannot be used (not converged, fails verification,
    /// solver failure, unreachable requirement, no take-off point) and no
    /// waypoint fallback is offered (`strict`, or it fails the safety gate).
    #[error("{refusal}")]
    Refused {
        /// Cause, constraints and settings, in the user's terms.
        refusal: Box<refusal::Refusal>,
        /// What `plan_refused.json` holds.
        report: Box<RefusedReport>,
    },
    /// Building the MAVLink outputs failed.
    #[error("plan: MAVLink outputs: {0}")]
    Export(ExportError),
    /// An output file could not be written.
    #[error("plan: {0}")]
    Output(OutputError),
    /// The trajectory CSV could not be written.
    #[error("plan: {0}")]
    Csv(crate::traj::csv::CsvError),
}

// The stage errors are embedded in the message (not chained as sources), so
// `{:#}` printing does not repeat them.
macro_rules! from_stage {
    ($($t:ty => $v:ident),*) => {$(
        impl From<$t> for PlanError {
            fn from(e: $t) -> Self {
                PlanError::$v(e)
            }
        }
    )*};
}
from_stage!(SceneError => Scene, ViewsError => Views, TrajectoryError => Trajectory,
    ExportError => Export, OutputError => Output, crate::traj::csv::CsvError => Csv);

/// What the views stage chose.
#[derive(Debug, Clone)]
pub struct ViewsOutcome {
    /// Surface cells, candidates and the viewability matrix.
    pub plan: ViewPlan,
    /// The set-cover result.
    pub selection: Selection,
    /// Chosen candidate ids, ascending (view index i of the trajectory is `selected[i]`).
    pub selected: Vec<usize>,
    /// The chosen views as trajectory waypoints, in `selected` order.
    pub planned: Vec<PlannedView>,
    /// Coverable cells seen by at least min(k, its candidates) chosen views.
    pub covered_cells: usize,
    /// Cells seen by at least one candidate.
    pub coverable_cells: usize,
    /// Candidates left out of the cover: inside a keep-out ellipsoid, below
    /// `trajectory.min_altitude_m`, pitched beyond max_tilt + view_look, or
    /// looking more than los_max + view_look away from the target (and, in
    /// the triggered mode, pitched beyond slow_zone_max_tilt + view_look).
    pub unreachable_candidates: usize,
    /// The same candidates by reason (the first that applies).
    pub unflyable: UnflyableCounts,
}

/// Why a candidate cannot be flown as a view (the first reason that applies,
/// in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Unflyable {
    /// Inside a keep-out's bounding ellipsoid (the optimiser's keep-out,
    /// larger than the hull the views stage filtered with).
    InsideKeepOut,
    /// Below `trajectory.min_altitude_m`.
    BelowMinAltitude,
    /// The camera is fixed to the body (`vehicle.camera_mount = "body"`): its
    /// pitch is the body's, so it must be within max_tilt + view_look (minus
    /// 2° of slack) of the horizon. (On a gimbal the views stage keeps the
    /// candidates within the gimbal's pitch range.)
    PitchedBeyondTilt,
    /// Its camera axis is more than los_max + view_look (minus 2°) away from
    /// the direction to the line-of-sight target.
    OutsideLosCone,
    /// Triggered mode with a body-fixed camera: the view lies in a slow zone,
    /// where the vehicle flies near hover and cannot hold a large tilt (a
    /// tilt θ accelerates it at g·tan θ); its camera pitch must be within
    /// `trajectory.slow_zone_max_tilt_deg` + view_look of the horizon.
    PitchedBeyondSlowZoneTilt,
}

/// Candidates left out of the cover, by [`Unflyable`] reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct UnflyableCounts {
    /// [`Unflyable::InsideKeepOut`].
    pub inside_keep_out: usize,
    /// [`Unflyable::BelowMinAltitude`].
    pub below_min_altitude: usize,
    /// [`Unflyable::PitchedBeyondTilt`].
    pub pitched_beyond_tilt: usize,
    /// [`Unflyable::OutsideLosCone`].
    pub outside_los_cone: usize,
    /// [`Unflyable::PitchedBeyondSlowZoneTilt`].
    pub pitched_beyond_slow_zone_tilt: usize,
}

impl UnflyableCounts {
    /// Counts the reasons (None: flyable).
    pub fn of(reasons: &[Option<Unflyable>]) -> Self {
        let mut c = Self::default();
        for r in reasons.iter().flatten() {
            match r {
                Unflyable::InsideKeepOut => c.inside_keep_out += 1,
                Unflyable::BelowMinAltitude => c.below_min_altitude += 1,
                Unflyable::PitchedBeyondTilt => c.pitched_beyond_tilt += 1,
                Unflyable::OutsideLosCone => c.outside_los_cone += 1,
                Unflyable::PitchedBeyondSlowZoneTilt => c.pitched_beyond_slow_zone_tilt += 1,
            }
        }
        c
    }

    /// All reasons together.
    pub fn total(&self) -> usize {
        self.inside_keep_out
            + self.below_min_altitude
            + self.pitched_beyond_tilt
            + self.outside_los_cone
            + self.pitched_beyond_slow_zone_tilt
    }
}

/// The limits a candidate must meet to be flown as a view (see [`Unflyable`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlyableLimits {
    /// Lowest altitude, ENU z m.
    pub min_altitude_m: f64,
    /// Largest |camera pitch|, rad (None: on a gimbal, the body does not pitch
    /// to aim).
    pub pitch_max_rad: Option<f64>,
    /// Largest angle between the camera axis and the direction to the target, rad.
    pub cone_rad: f64,
    /// Triggered mode: largest |camera pitch| in a slow zone, rad (None: always mode).
    pub slow_zone_pitch_max_rad: Option<f64>,
}

impl FlyableLimits {
    /// The limits of a mission.
    pub fn of(mission: &Mission) -> Self {
        let tr = &mission.trajectory;
        let body_fixed = mission.vehicle.camera_mount == crate::vehicle::CameraMountKind::Body;
        Self {
            min_altitude_m: tr.min_altitude_m,
            pitch_max_rad: body_fixed
                .then(|| (mission.vehicle.max_tilt_deg + tr.view_look_deg - 2.0).to_radians()),
            cone_rad: (tr.los_max_deg + tr.view_look_deg - 2.0).to_radians(),
            slow_zone_pitch_max_rad: match tr.los_mode {
                _ if !body_fixed => None,
                crate::mission::traj::LosModeSetting::Always => None,
                crate::mission::traj::LosModeSetting::Triggered => Some(
                    (tr.slow_zone_max_tilt_deg.min(mission.vehicle.max_tilt_deg)
                        + tr.view_look_deg)
                        .to_radians(),
                ),
            },
        }
    }

    /// Why `c` cannot be flown (None: it can), for the line-of-sight target
    /// `target` and the optimiser's keep-out ellipsoids.
    pub fn check(
        &self,
        c: &crate::views::candidates::Candidate,
        target: &Point3<f64>,
        ellipsoids: &[crate::scene::keepout::Ellipsoid],
    ) -> Option<Unflyable> {
        let q = Point3::from(c.pose.position_m);
        let look = (Point3::from(c.look_at_m) - q).try_normalize(1e-9);
        let to_target = (target - q).try_normalize(1e-9);
        let in_cone = match (look, to_target) {
            (Some(a), Some(b)) => a.dot(&b).clamp(-1.0, 1.0).acos() <= self.cone_rad,
            _ => false,
        };
        let pitch = c.pose.pitch_rad.abs();
        if ellipsoids.iter().any(|e| e.contains(&q)) {
            Some(Unflyable::InsideKeepOut)
        } else if q.z < self.min_altitude_m {
            Some(Unflyable::BelowMinAltitude)
        } else if self.pitch_max_rad.is_some_and(|m| pitch > m) {
            Some(Unflyable::PitchedBeyondTilt)
        } else if !in_cone {
            Some(Unflyable::OutsideLosCone)
        } else if self.slow_zone_pitch_max_rad.is_some_and(|m| pitch > m) {
            Some(Unflyable::PitchedBeyondSlowZoneTilt)
        } else {
            None
        }
    }
}

/// Wall time of each stage, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StageTimes {
    /// Scene stage.
    pub scene_s: f64,
    /// Surface, candidates and visibility.
    pub views_s: f64,
    /// Set cover.
    pub cover_s: f64,
    /// Tour + SCvx + the solver's verification.
    pub trajectory_s: f64,
    /// The second verification with the mission's tolerances.
    pub verify_s: f64,
    /// Resampling.
    pub sampling_s: f64,
    /// Images in passing.
    pub in_passing_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// Everything the pipeline produced (mission ENU frame throughout).
#[derive(Debug, Clone)]
pub struct PlanOutcome {
    /// The scene stage in numbers.
    pub scene: SceneSummary,
    /// The views.
    pub views: ViewsOutcome,
    /// What the optimiser was given.
    pub problem: TrajectoryProblem,
    /// The converged, verified SCvx trajectory (its `report` is the
    /// verification with the mission's tolerances); None for the fallback.
    pub trajectory: Option<Trajectory>,
    /// Set when this is the waypoint fallback.
    pub fallback: Option<FallbackOutcome>,
    /// What is flown: the SCvx trajectory at `trajectory.sample_rate_hz`
    /// with a view event per view and per image in passing, or the waypoint
    /// fallback's flight.
    pub sampled: SampledTrajectory,
    /// Images in passing added to `sampled` ([`captures`]).
    pub in_passing: captures::InPassingSummary,
    /// Their camera poses; image `views.planned.len() + i` of `sampled.views`.
    pub in_passing_poses: Vec<Pose>,
    /// The ground point under the start, ENU m (MAVLink home).
    pub home_enu_m: Point3<f64>,
    /// Stage wall times.
    pub times: StageTimes,
    /// The SCvx settings used.
    pub settings: ScvxSettings,
}

impl PlanOutcome {
    /// The camera pose planned for every image, indexed by
    /// `ViewEvent::view_id`: the selected views (looking at their targets,
    /// as the mission aims the gimbal), then the images in passing.
    pub fn image_poses(&self) -> Vec<Pose> {
        image_poses(&self.views.planned, &self.in_passing_poses)
    }

    /// The SCvx plan's verification report (None for the fallback).
    pub fn report(&self) -> Option<&VerificationReport> {
        self.trajectory.as_ref().map(|t| &t.report)
    }

    /// SCvx or the waypoint fallback.
    pub fn kind(&self) -> PlanKind {
        if self.fallback.is_some() {
            PlanKind::Fallback
        } else {
            PlanKind::Scvx
        }
    }
}

/// The camera pose planned for every image, indexed by `ViewEvent::view_id`:
/// the views `planned` looking at their targets (as the mission aims the
/// gimbal; a view at its own target, which the views stage never makes,
/// looks level), then the images `in_passing`.
pub fn image_poses(planned: &[PlannedView], in_passing: &[Pose]) -> Vec<Pose> {
    planned
        .iter()
        .map(|v| {
            Pose::look_at(v.position_m, v.look_at_m).unwrap_or(Pose {
                position_m: v.position_m.coords.into(),
                yaw_rad: 0.0,
                pitch_rad: 0.0,
            })
        })
        .chain(in_passing.iter().copied())
        .collect()
}

pub use crate::flight::{home_frame, shifted};

/// Runs scene → views → cover → tour + trajectory → verification → sampling.
pub fn run(mission: &Mission, opts: &PlanOptions) -> Result<PlanOutcome, PlanError> {
    let t = Instant::now();
    crate::progress::report(
        "scene",
        0,
        0,
        "reading the cloud, outliers, ground, clusters, keep-outs",
    );
    let scene = crate::scene::pipeline::process_section(&mission.scene, &mission.base_dir)?;
    run_on_scene(&scene, t.elapsed().as_secs_f64(), mission, opts)
}

/// [`run`] after the scene stage (`scene_s`: its wall time, for the report).
pub fn run_on_scene(
    scene: &Scene,
    scene_s: f64,
    mission: &Mission,
    opts: &PlanOptions,
) -> Result<PlanOutcome, PlanError> {
    let (views, views_s, cover_s) = run_views(scene, mission, opts)?;
    run_on_views(scene, scene_s, (views, views_s, cover_s), mission, opts)
}

/// [`run_on_scene`] after the views stage: `views` is what [`run_views`]
/// returned for this scene, mission and `opts` (the outcome, views stage
/// seconds, cover seconds), so a caller that also writes the views stage's
/// outputs runs it once.
pub fn run_on_views(
    scene: &Scene,
    scene_s: f64,
    views: (ViewsOutcome, f64, f64),
    mission: &Mission,
    opts: &PlanOptions,
) -> Result<PlanOutcome, PlanError> {
    let t_all = Instant::now();
    let (views, views_s, cover_s) = views;
    let mut times = StageTimes {
        scene_s,
        views_s,
        cover_s,
        ..StageTimes::default()
    };
    let ctx = refusal::Context {
        mission,
        keep_outs: &scene.keep_outs,
        selected: &views.selected,
        nodes_per_view: opts.nodes_per_view,
    };
    let settings = mission.trajectory.settings();
    let problem = match trajectory_problem(scene, &views, mission, opts) {
        Ok(p) => p,
        Err(PlanError::NoStart {
            keep_outs,
            radius_m,
        }) => {
            let mut r = ctx.no_start(keep_outs, radius_m);
            // The fallback flies no optimised path near the keep-outs: a
            // start clear of the keep-out ellipsoids themselves (not
            // inflated by 20 %), on rings out to twice as far, will do.
            let target = target_of(scene, &views);
            let start = if opts.strict {
                None
            } else {
                start_on_rings(scene, &views.planned, &target, mission, 1.0, 40)
            };
            let Some(start) = start else {
                r.fallback = Some(if opts.strict {
                    STRICT.into()
                } else {
                    "no start clear of the keep-out ellipsoids for it either".into()
                });
                return Err(refused(r, mission, &views, None));
            };
            let p = problem_from(scene, &views, mission, opts, start);
            let home_enu_m = home_of(scene, &p);
            return offer_fallback(
                scene,
                mission,
                opts,
                Parts {
                    views,
                    problem: p,
                    home_enu_m,
                    times,
                    settings,
                    t_all,
                },
                r,
                None,
            );
        }
        Err(e) => return Err(e),
    };
    let home_enu_m = home_of(scene, &problem);
    let t = Instant::now();
    // unchecked: a plan that did not converge or fails the verification is
    // refused (or replaced by the fallback) below, with the whole report
    let tour = crate::traj::tour::of_problem(&problem);
    let solved = crate::traj::scvx::solve_unchecked(&problem, &tour, &settings);
    // A trajectory to fly, or the refusal (and the attempt, if any) to offer the fallback with.
    let checked = match solved {
        Err(e @ TrajectoryError::Invalid { .. }) => return Err(PlanError::Trajectory(e)),
        Err(e) => {
            times.trajectory_s = t.elapsed().as_secs_f64();
            Err((ctx.trajectory_error(&problem, &e), None))
        }
        Ok(trajectory) => {
            times.verify_s = trajectory.timing.verify_s;
            times.trajectory_s = t.elapsed().as_secs_f64() - times.verify_s;
            // SCvx stopped at max_iterations but its last iterate passes the
            // nonlinear verification: feasible and flyable, taken (flagged
            // `converged: false`); not verified either: refused
            let verified = refusal::exceeded(&trajectory).is_empty();
            match &trajectory.not_converged {
                Some(nc) if !verified => Err((
                    ctx.not_converged(&problem, &trajectory, nc),
                    Some(trajectory),
                )),
                None if !verified => {
                    Err((ctx.verification(&problem, &trajectory), Some(trajectory)))
                }
                _ => Ok(trajectory),
            }
        }
    };
    let trajectory = match checked {
        Ok(trajectory) => trajectory,
        Err((r, attempt)) => {
            let parts = Parts {
                views,
                problem,
                home_enu_m,
                times,
                settings,
                t_all,
            };
            return offer_fallback(scene, mission, opts, parts, r, attempt);
        }
    };
    let t = Instant::now();
    let mut sampled = trajectory.sampled(mission.trajectory.sample_rate_hz);
    // detour waypoints (view ids past the selection) trigger no camera
    let n_views = views.planned.len();
    sampled.views.retain(|v| v.view_id < n_views);
    times.sampling_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    crate::progress::report(
        "images in passing",
        0,
        0,
        "scanning the trajectory for cells the views miss",
    );
    let (in_passing_poses, in_passing) = captures::add_in_passing(
        &mut sampled,
        n_views,
        &captures::reached_view_poses(&trajectory, n_views),
        &crate::views::visibility_model(scene, &views.plan),
        &views.plan.viewability.views_per_cell,
        mission.views.k as u32,
        &in_passing_settings(mission, mission.views.in_passing_max),
    );
    times.in_passing_s = t.elapsed().as_secs_f64();
    times.total_s = scene_s + views_s + cover_s + t_all.elapsed().as_secs_f64();
    Ok(PlanOutcome {
        scene: SceneSummary::of(scene),
        views,
        problem,
        trajectory: Some(trajectory),
        fallback: None,
        sampled,
        in_passing,
        in_passing_poses,
        home_enu_m,
        times,
        settings,
    })
}

const STRICT: &str = "--strict: the waypoint fallback is not offered";

fn in_passing_settings(mission: &Mission, max_images: usize) -> captures::InPassingSettings {
    captures::InPassingSettings {
        max_images,
        min_interval_s: mission.views.in_passing_interval_s,
        scan_rate_hz: 10.0,
        min_new_cells: 1,
        robust_k: mission.views.in_passing_k as u32,
        front_overlap: mission.views.front_overlap_pct / 100.0,
        // Slow zones exist for sharp pictures: in triggered mode images in
        // passing are taken only at slow-zone speed.
        max_speed_m_s: matches!(
            mission.trajectory.los_mode,
            crate::mission::traj::LosModeSetting::Triggered
        )
        .then_some(mission.trajectory.slow_zone_speed_m_s),
    }
}

/// The ground point under the start (the MAVLink home).
fn home_of(scene: &Scene, p: &TrajectoryProblem) -> Point3<f64> {
    // on the ground under the take-off point (the top of the scene's ground
    // there; the target's ground when the scene has none)
    let ground_z_m = crate::safety::GroundGrid::top_of_scene(scene)
        .map_or(scene.target_ground_z_m, |g| {
            g.height_m(p.start_m.x, p.start_m.y)
        });
    Point3::new(p.start_m.x, p.start_m.y, ground_z_m.min(p.start_m.z))
}

/// What the trajectory stage had when the SCvx plan could not be used.
struct Parts {
    views: ViewsOutcome,
    problem: TrajectoryProblem,
    home_enu_m: Point3<f64>,
    times: StageTimes,
    settings: ScvxSettings,
    t_all: Instant,
}

/// The refusal `r` as an error, with its `plan_refused.json`.
fn refused(
    r: refusal::Refusal,
    mission: &Mission,
    views: &ViewsOutcome,
    plan: Option<PlanReport>,
) -> PlanError {
    let report = RefusedReport {
        mission: mission.name.clone(),
        kind: "refused",
        refusal: r.clone(),
        views: views.planned.len(),
        selected: views.selected.clone(),
        plan,
    };
    PlanError::Refused {
        refusal: Box::new(r),
        report: Box::new(report),
    }
}

/// The waypoint fallback for `parts` (refused with `r` unless
/// `opts.strict` is off and the fallback passes the safety gate and the
/// altitude limits); `attempt` is the SCvx trajectory that was not used.
fn offer_fallback(
    scene: &Scene,
    mission: &Mission,
    opts: &PlanOptions,
    parts: Parts,
    mut r: refusal::Refusal,
    attempt: Option<Trajectory>,
) -> Result<PlanOutcome, PlanError> {
    let coverage = ViewCoverage {
        mission,
        views: &parts.views,
        visibility: crate::views::visibility_model(scene, &parts.views.plan),
    };
    let refuse = |r: refusal::Refusal| {
        // The refused attempt's report (what plan_refused.json carries).
        let rep = attempt
            .as_ref()
            .map(|t| attempt_report(scene, mission, &parts, t, &coverage, &r));
        refused(r, mission, &parts.views, rep)
    };
    if opts.strict {
        r.fallback = Some(STRICT.into());
        return Err(refuse(r));
    }
    let mut times = parts.times;
    let t = Instant::now();
    let mut flight = fly_fallback(mission, &parts.views, &parts.problem);
    times.sampling_s = t.elapsed().as_secs_f64();
    let gate = match fallback_altitude_refusal(mission, &parts.problem, &flight) {
        Some(why) => Err(why),
        None => gate_fallback(scene, mission, &flight, &mut r),
    };
    let gate = match gate {
        Ok(g) => g,
        Err(why) => {
            r.fallback = Some(why);
            return Err(refuse(r));
        }
    };
    let t = Instant::now();
    let planned = image_poses(&parts.views.planned, &[]);
    let in_passing = coverage.of(&mut flight.sampled, &planned);
    times.in_passing_s = t.elapsed().as_secs_f64();
    times.total_s =
        times.scene_s + times.views_s + times.cover_s + parts.t_all.elapsed().as_secs_f64();
    let Parts {
        views,
        problem,
        home_enu_m,
        settings,
        ..
    } = parts;
    Ok(PlanOutcome {
        scene: SceneSummary::of(scene),
        views,
        problem,
        trajectory: None,
        sampled: flight.sampled.clone(),
        fallback: Some(FallbackOutcome {
            cause: r,
            gate,
            flight,
            scvx_attempt: attempt.map(Box::new),
        }),
        in_passing,
        in_passing_poses: Vec::new(),
        home_enu_m,
        times,
        settings,
    })
}

/// The coverage figures of a flight's captures at the planned views alone
/// (no front overlap of captures in passing).
struct ViewCoverage<'a> {
    mission: &'a Mission,
    views: &'a ViewsOutcome,
    visibility: crate::views::visibility::VisibilityModel,
}

impl ViewCoverage<'_> {
    /// The coverage of `sampled` with images taken at `poses`.
    fn of(&self, sampled: &mut SampledTrajectory, poses: &[Pose]) -> captures::InPassingSummary {
        captures::add_in_passing(
            sampled,
            self.views.planned.len(),
            poses,
            &self.visibility,
            &self.views.plan.viewability.views_per_cell,
            self.mission.views.k as u32,
            // Coverage figures of the views alone.
            &captures::InPassingSettings {
                front_overlap: 0.0,
                ..in_passing_settings(self.mission, 0)
            },
        )
        .1
    }
}

/// The report of the refused SCvx attempt `t`, refusal `r` in it.
fn attempt_report(
    scene: &Scene,
    mission: &Mission,
    parts: &Parts,
    t: &Trajectory,
    coverage: &ViewCoverage,
    r: &refusal::Refusal,
) -> PlanReport {
    let n_views = parts.views.planned.len();
    let mut sampled = t.sampled(mission.trajectory.sample_rate_hz);
    sampled.views.retain(|v| v.view_id < n_views);
    let in_passing = coverage.of(&mut sampled, &captures::reached_view_poses(t, n_views));
    let o = PlanOutcome {
        scene: SceneSummary::of(scene),
        views: parts.views.clone(),
        problem: parts.problem.clone(),
        trajectory: Some(t.clone()),
        fallback: None,
        sampled,
        in_passing,
        in_passing_poses: Vec::new(),
        home_enu_m: parts.home_enu_m,
        times: parts.times,
        settings: parts.settings,
    };
    let mut rep = PlanReport::of(&o, mission);
    rep.refusal = Some(r.clone());
    rep
}

/// The waypoint fallback: the route through the planned views around the
/// keep-outs, flown with the vehicle's speed limits and sampled.
fn fly_fallback(
    mission: &Mission,
    views: &ViewsOutcome,
    problem: &TrajectoryProblem,
) -> fallback::FallbackFlight {
    let route = fallback::route(
        &problem.start_m,
        &problem.end_m,
        &views.planned,
        &problem.target_centre_m,
        &problem.keep_outs,
        problem.min_altitude_m,
    );
    fallback::fly(
        route,
        &views.planned,
        &problem.target_centre_m,
        &fallback::speed_limits(&problem.vehicle),
        mission.trajectory.sample_rate_hz,
    )
}

/// Why the fallback `flight` is not offered for its altitude (below the
/// problem's least or above its greatest, beyond the tolerance), if so.
fn fallback_altitude_refusal(
    mission: &Mission,
    problem: &TrajectoryProblem,
    flight: &fallback::FallbackFlight,
) -> Option<String> {
    let tol_m = mission.trajectory.tolerances.altitude_m;
    let (lo, hi) = flight
        .sampled
        .samples
        .iter()
        .map(|s| s.position_enu_m.z)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
            (a.min(z), b.max(z))
        });
    if lo < problem.min_altitude_m - tol_m {
        Some(format!(
            "the waypoint fallback flies down to z = {lo:.2} m, below [trajectory] min_altitude_m = {}",
            refusal::num(problem.min_altitude_m)
        ))
    } else if hi > problem.max_altitude_m + tol_m {
        Some(format!(
            "the waypoint fallback climbs to z = {hi:.2} m, above [vehicle] max_alt_m = {}",
            refusal::num(problem.max_altitude_m)
        ))
    } else {
        None
    }
}

/// The safety gate's report on the fallback `flight`, or why it is not
/// offered; the settings behind each failed check go into `r`.
fn gate_fallback(
    scene: &Scene,
    mission: &Mission,
    flight: &fallback::FallbackFlight,
    r: &mut refusal::Refusal,
) -> Result<crate::safety::SafetyReport, String> {
    let ctx = crate::safety::SafetyContext::new(&mission.geofence, &mission.vehicle, Some(scene));
    match crate::safety::check(&flight.sampled, &ctx) {
        Ok(g) => Ok(g),
        Err(crate::safety::SafetyError::Refused { report }) => {
            for c in report.failures() {
                gate_settings(r, mission, c.name);
            }
            Err(format!(
                "the waypoint fallback fails the safety gate: {}",
                report.failures_text()
            ))
        }
        Err(e) => Err(format!(
            "the safety gate cannot check the waypoint fallback: {e}"
        )),
    }
}

/// The mission settings behind a failed safety-gate check.
fn gate_settings(r: &mut refusal::Refusal, mission: &Mission, check: &str) {
    let g = &mission.geofence;
    let v = &mission.vehicle;
    let num = |setting, x: f64, hint| (setting, refusal::num(x), hint);
    let (setting, current, hint) = match check {
        "keep_out" => num(
            "[geofence] min_keep_out_clearance_m",
            g.min_keep_out_clearance_m,
            "the gate's least distance to a keep-out hull",
        ),
        "max_agl" => num(
            "[geofence] max_agl_m",
            g.max_agl_m,
            "the gate's ceiling above the ground",
        ),
        "geofence" => (
            "[geofence] inclusion",
            "see the mission's [geofence]".to_string(),
            "the area the vehicle may fly in",
        ),
        "speed" => num(
            "[vehicle] max_speed_m_s",
            v.max_speed_m_s,
            "the speed limit",
        ),
        "tilt" => num("[vehicle] max_tilt_deg", v.max_tilt_deg, "the tilt limit"),
        "thrust" => num("[vehicle] thrust_max_n", v.thrust_max_n, "the thrust limit"),
        _ => num(
            "[vehicle] max_rate_deg_s",
            v.max_rate_deg_s,
            "the yaw-rate limit (the body-rate limit)",
        ),
    };
    if !r.settings.iter().any(|s| s.setting == setting) {
        r.settings.push(refusal::SettingHint {
            setting: setting.into(),
            current,
            hint: hint.into(),
        });
    }
}

/// The views stage and set cover of [`run_on_scene`] alone: (views, views
/// stage seconds, cover seconds).
pub fn run_views(
    scene: &Scene,
    mission: &Mission,
    opts: &PlanOptions,
) -> Result<(ViewsOutcome, f64, f64), PlanError> {
    let method = match opts.method {
        Some(m) => m,
        None => mission
            .views
            .method
            .parse::<Method>()
            .map_err(|e| PlanError::Method(e.to_string()))?,
    };
    let t = Instant::now();
    crate::progress::report("views", 0, 0, "surface cells, candidate views");
    let plan = crate::views::plan(scene, &mission.views, &mission.vehicle)?;
    let views_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let k = mission.views.k as u32;
    // Candidates inside a keep-out's bounding ellipsoid (the optimiser's
    // keep-out, larger than the hull the views stage filtered with) or below
    // the trajectory's lowest altitude cannot be flown to: their columns are
    // emptied so the cover does not pick them (reasons: [`Unflyable`]).
    let ellipsoids = crate::traj::keep_out_ellipsoids(&scene.keep_outs);
    let target = scene
        .keep_outs
        .iter()
        .find(|k| k.kind == KeepOutKind::Target)
        .map(|k| Point3::from(k.ellipsoid.centre_m))
        .unwrap_or_else(|| Point3::from(plan.frame.centre_m));
    let limits = FlyableLimits::of(mission);
    let reasons: Vec<Option<Unflyable>> = plan
        .candidates
        .iter()
        .map(|c| limits.check(c, &target, &ellipsoids))
        .collect();
    let unflyable = UnflyableCounts::of(&reasons);
    let reachable: Vec<bool> = reasons.iter().map(Option::is_none).collect();
    let unreachable_candidates = reachable.iter().filter(|r| !**r).count();
    let a = &plan.viewability;
    let columns: Vec<Vec<u32>> = (0..a.n_candidates)
        .map(|j| {
            if reachable[j] {
                a.column(j).to_vec()
            } else {
                Vec::new()
            }
        })
        .collect();
    let instance =
        crate::cover::SetCoverInstance::new(a.n_cells, vec![1.0; a.n_candidates], columns)
            .map_err(ViewsError::from)?;
    let options = crate::cover::CoverOptions {
        method,
        k,
        ..crate::cover::CoverOptions::default()
    };
    let selection = crate::cover::solve(&instance, &options).map_err(ViewsError::from)?;
    let cover_s = t.elapsed().as_secs_f64();
    let selected: Vec<usize> = selection.columns.iter().map(|&j| j as usize).collect();
    if selected.is_empty() {
        return Err(PlanError::NoViews {
            candidates: plan.candidates.len(),
            cells: plan.surface.len(),
        });
    }
    let planned = selected
        .iter()
        .map(|&j| {
            let c = &plan.candidates[j];
            PlannedView {
                position_m: Point3::from(c.pose.position_m),
                look_at_m: Point3::from(c.look_at_m),
            }
        })
        .collect();
    let counts = crate::views::export::coverage_counts(&plan, &selected);
    let a = &plan.viewability;
    let covered_cells = (0..a.n_cells)
        .filter(|&i| a.views_per_cell[i] > 0 && counts[i] >= a.views_per_cell[i].min(k))
        .count();
    let coverable_cells = a.coverable_cells();
    Ok((
        ViewsOutcome {
            unreachable_candidates,
            unflyable,
            plan,
            selection,
            selected,
            planned,
            covered_cells,
            coverable_cells,
        },
        views_s,
        cover_s,
    ))
}

/// The optimiser's input for a scene and its chosen views.
pub fn trajectory_problem(
    scene: &Scene,
    views: &ViewsOutcome,
    mission: &Mission,
    opts: &PlanOptions,
) -> Result<TrajectoryProblem, PlanError> {
    let target = target_of(scene, views);
    let start = match mission.trajectory.start_m {
        Some(s) => Point3::from(s),
        None => choose_start(scene, &views.planned, &target, mission)?,
    };
    Ok(problem_from(scene, views, mission, opts, start))
}

/// The line-of-sight target: the target zone's centre (the views' frame
/// centre when the scene has none).
fn target_of(scene: &Scene, views: &ViewsOutcome) -> Point3<f64> {
    scene
        .keep_outs
        .iter()
        .find(|k| k.kind == KeepOutKind::Target)
        .map(|k| Point3::from(k.ellipsoid.centre_m))
        .unwrap_or_else(|| Point3::from(views.plan.frame.centre_m))
}

/// [`trajectory_problem`] from the given start.
fn problem_from(
    scene: &Scene,
    views: &ViewsOutcome,
    mission: &Mission,
    opts: &PlanOptions,
    start: Point3<f64>,
) -> TrajectoryProblem {
    let tr = &mission.trajectory;
    let keep_outs = crate::traj::keep_out_ellipsoids(&scene.keep_outs);
    let target = target_of(scene, views);
    let end = tr.end_m.map(Point3::from).unwrap_or(start);
    let mut p = tr.problem(
        &mission.vehicle,
        start,
        end,
        views.planned.clone(),
        target,
        keep_outs,
    );
    p.views.extend(detours(&p));
    p.nodes = tr.nodes.max(opts.nodes_per_view.max(1) * p.views.len() + 2);
    p
}

/// Pass-through waypoints around the keep-outs (appended after the real views,
/// so view ids ≥ the number of selected views are detours; they carry no
/// camera trigger). The optimiser's initial guess is piecewise linear through
/// the tour: a leg through a keep-out ellipsoid (through the building, and
/// through the line-of-sight target at its centre, where the line-of-sight
/// gradient is singular) starts SCvx so far from feasible that it does not
/// recover. For every leg of the tour (start, views, end) that cuts an
/// ellipsoid, the point of the leg nearest the centre is moved horizontally,
/// across the leg, to 1.25× the ellipsoid's boundary; the two new legs are
/// checked again (depth ≤ 3). Each detour looks at the target.
pub fn detours(p: &TrajectoryProblem) -> Vec<PlannedView> {
    let pts: Vec<Point3<f64>> = p.views.iter().map(|v| v.position_m).collect();
    let tour = crate::traj::tour::plan(&p.start_m, &p.end_m, &pts, &p.keep_outs);
    let mut seq = vec![p.start_m];
    seq.extend(tour.order.iter().map(|&i| pts[i]));
    seq.push(p.end_m);
    let mut out = Vec::new();
    for w in seq.windows(2) {
        leg_detours(&w[0], &w[1], &p.keep_outs, p.min_altitude_m, 3, &mut out);
    }
    out.into_iter()
        .map(|q| PlannedView {
            position_m: q,
            look_at_m: p.target_centre_m,
        })
        .collect()
}

/// The detours of one leg a → b around `keep_outs` (see [`detours`]), in order.
pub(crate) fn leg_detours(
    a: &Point3<f64>,
    b: &Point3<f64>,
    keep_outs: &[crate::scene::keepout::Ellipsoid],
    min_altitude_m: f64,
    depth: usize,
    out: &mut Vec<Point3<f64>>,
) {
    if depth == 0 {
        return;
    }
    let Some(l) = (b - a).try_normalize(1e-9) else {
        return;
    };
    let hit = keep_outs
        .iter()
        .map(|e| (crate::traj::tour::chord_inside_m(a, b, e), e))
        .filter(|(d, _)| *d > 0.0)
        .max_by(|x, y| x.0.total_cmp(&y.0));
    let Some((_, e)) = hit else {
        return;
    };
    let c = Vector3::from(e.centre_m);
    let qi = e.shape_inverse();
    let t = (c - a.coords).dot(&l).clamp(0.0, (b - a).norm());
    let closest = a.coords + l * t;
    let across = l
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::y);
    let side = if (closest - c).dot(&across) < 0.0 {
        -across
    } else {
        across
    };
    // (d + s·side)ᵀQ⁻¹(d + s·side) = 1.25², s ≥ 0
    let d = closest - c;
    let (qa, qb, qc) = (
        side.dot(&(qi * side)),
        2.0 * d.dot(&(qi * side)),
        d.dot(&(qi * d)) - 1.5625,
    );
    let s = ((-qb + (qb * qb - 4.0 * qa * qc).max(0.0).sqrt()) / (2.0 * qa)).max(0.0);
    let mut q = Point3::from(closest + side * s);
    q.z = q.z.max(min_altitude_m + 0.5);
    if keep_outs.iter().any(|e| e.contains(&q)) {
        return;
    }
    leg_detours(a, &q, keep_outs, min_altitude_m, depth - 1, out);
    out.push(q);
    leg_detours(&q, b, keep_outs, min_altitude_m, depth - 1, out);
}

/// A take-off point on a ring about the target, clear of every keep-out
/// (inflated by 20 %), nearest to a view (see the module doc).
pub fn choose_start(
    scene: &Scene,
    views: &[PlannedView],
    target_m: &Point3<f64>,
    mission: &Mission,
) -> Result<Point3<f64>, PlanError> {
    start_on_rings(scene, views, target_m, mission, 1.2, 20).ok_or(PlanError::NoStart {
        keep_outs: scene.keep_outs.len(),
        radius_m: ring_radius_m(views, target_m, 20),
    })
}

fn ring_radius_m(views: &[PlannedView], target_m: &Point3<f64>, rings: usize) -> f64 {
    let reach = views
        .iter()
        .map(|v| (v.position_m.xy() - target_m.xy()).norm())
        .fold(0.0, f64::max);
    reach + 2.0 * (rings as f64 + 1.0)
}

/// A start on `rings` rings about the target (every 2 m from the farthest
/// view's radius + 2 m), clear of every keep-out ellipsoid scaled by
/// `inflation`, nearest to a view; its height `min_clearance_m` above the
/// target's ground and above the highest ground within 1 m of it, and at
/// least `min_altitude_m`.
fn start_on_rings(
    scene: &Scene,
    views: &[PlannedView],
    target_m: &Point3<f64>,
    mission: &Mission,
    inflation: f64,
    rings: usize,
) -> Option<Point3<f64>> {
    // at least the clearance above the target's ground, and above the highest
    // ground within a metre of the point itself (a take-off point on a slope
    // or a terrace above the target's ground; what the gate's min_agl checks)
    let z_floor = mission
        .trajectory
        .min_altitude_m
        .max(scene.target_ground_z_m + mission.vehicle.min_clearance_m);
    let top = crate::safety::GroundGrid::top_of_scene(scene);
    let z_at = |x: f64, y: f64| match &top {
        None => z_floor,
        Some(g) => {
            let mut ground = f64::NEG_INFINITY;
            for dx in [-1.0, 0.0, 1.0] {
                for dy in [-1.0, 0.0, 1.0] {
                    ground = ground.max(g.height_m(x + dx, y + dy));
                }
            }
            z_floor.max(ground + mission.vehicle.min_clearance_m)
        }
    };
    let reach = views
        .iter()
        .map(|v| (v.position_m.xy() - target_m.xy()).norm())
        .fold(0.0, f64::max);
    let shapes: Vec<(Vector3<f64>, nalgebra::Matrix3<f64>)> = scene
        .keep_outs
        .iter()
        .map(|k| {
            (
                Vector3::from(k.ellipsoid.centre_m),
                k.ellipsoid.shape_inverse(),
            )
        })
        .collect();
    let clear = |q: &Point3<f64>| {
        shapes.iter().all(|(c, qi)| {
            let d = q.coords - c;
            d.dot(&(qi * d)) > inflation * inflation
        })
    };
    let mut radius = reach + 2.0;
    for _ in 0..rings {
        let best = (0..72)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 72.0;
                let (x, y) = (target_m.x + radius * a.cos(), target_m.y + radius * a.sin());
                Point3::new(x, y, z_at(x, y))
            })
            .filter(clear)
            .map(|q| {
                let d = views
                    .iter()
                    .map(|v| (v.position_m - q).norm())
                    .fold(f64::INFINITY, f64::min);
                (d, q)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, q)) = best {
            return Some(q);
        }
        radius += 2.0;
    }
    None
}

/// One SCvx iteration in the report.
#[derive(Debug, Clone, Serialize)]
pub struct IterationJson {
    /// Iteration, from 0.
    pub iteration: usize,
    /// Merit (penalised cost) of the reference after the iteration.
    pub merit: f64,
    /// Scaled ‖ν‖₁ of the subproblem's virtual control.
    pub virtual_control_l1: f64,
    /// Trust-region weight used.
    pub trust_weight: f64,
    /// Largest scaled step.
    pub step: f64,
    /// Actual / predicted merit decrease.
    pub rho: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Discretisation time, s.
    pub discretise_s: f64,
    /// Clarabel time, s.
    pub solve_s: f64,
    /// Clarabel interior-point iterations.
    pub ipm_iterations: u32,
}

/// One constraint's worst sample in the report.
#[derive(Debug, Clone, Serialize)]
pub struct ViolationJson {
    /// Constraint name.
    pub constraint: String,
    /// Value at the worst sample.
    pub value: f64,
    /// Limit.
    pub limit: f64,
    /// value − limit (positive: violated).
    pub excess: f64,
    /// Allowed excess.
    pub tolerance: f64,
    /// Time of the worst sample, s.
    pub t_s: f64,
    /// Whether the excess is within the tolerance.
    pub ok: bool,
}

/// `plan_refused.json`: why no plan was written.
#[derive(Debug, Clone, Serialize)]
pub struct RefusedReport {
    /// Mission name.
    pub mission: Option<String>,
    /// Always `"refused"`.
    pub kind: &'static str,
    /// Cause, constraints and settings, in the user's terms (`fallback`:
    /// why the waypoint fallback was not offered).
    pub refusal: refusal::Refusal,
    /// Selected views.
    pub views: usize,
    /// Their candidate ids.
    pub selected: Vec<usize>,
    /// The refused SCvx plan's report, when SCvx gave a trajectory.
    pub plan: Option<PlanReport>,
}

/// The fallback in `plan.json`.
#[derive(Debug, Clone, Serialize)]
pub struct FallbackJson {
    /// Why the SCvx plan was not used.
    pub cause: refusal::Refusal,
    /// The safety gate on the fallback (passed).
    pub safety: crate::safety::SafetyReport,
    /// Waypoints of the route (start, detours, views, end).
    pub waypoints: usize,
}

/// Flight figures in the style of the thesis' Table 5.2.
#[derive(Debug, Clone, Serialize)]
pub struct FlightFigures {
    /// Final time, s.
    pub time_s: f64,
    /// Length of the integrated path, m.
    pub distance_m: f64,
    /// Energy proxy ∫‖T‖² dt, N²·s.
    pub energy_n2_s: f64,
    /// Views flown.
    pub views: usize,
    /// Tour length through the views (around keep-outs), m.
    pub tour_m: f64,
    /// Coverable surface cells covered by the planned views.
    pub covered_cells: usize,
    /// Coverable surface cells.
    pub coverable_cells: usize,
    /// covered / coverable.
    pub coverage: f64,
    /// Candidates left out of the cover (inside a keep-out ellipsoid or too low).
    pub unreachable_candidates: usize,
    /// The same by reason.
    pub unflyable: UnflyableCounts,
}

/// `plan.json`: what the pipeline did and what it planned.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// Mission name.
    pub mission: Option<String>,
    /// Time, distance, energy, views, coverage.
    pub flight: FlightFigures,
    /// Stage wall times.
    pub times: StageTimes,
    /// `scvx` (the optimised trajectory) or `fallback` (the waypoint
    /// mission through the same views).
    pub kind: PlanKind,
    /// Set for the fallback: why, and its safety gate.
    pub fallback: Option<FallbackJson>,
    /// Set in `plan_refused.json`'s `plan`: why this SCvx plan was not used.
    pub refusal: Option<refusal::Refusal>,
    /// SCvx convergence test met (for the fallback: of the SCvx run that
    /// was not used; false when there was none).
    pub converged: bool,
    /// SCvx iterations (the log has no per-iteration dynamics defect: the
    /// final defects are the `defect_*` constraints of `verification`).
    pub iterations: Vec<IterationJson>,
    /// Every constraint's worst sample between nodes (≥ 100 Hz) (for the
    /// fallback: of the SCvx run that was not used).
    pub verification: Vec<ViolationJson>,
    /// Samples the verification checked.
    pub verification_samples: usize,
    /// The SCvx runs, one per initial-guess speed tried.
    pub guess_attempts: Vec<crate::traj::scvx::GuessAttempt>,
    /// Images in passing: coverage of the views as the trajectory reaches
    /// them, and with the images in passing added.
    pub in_passing: captures::InPassingSummary,
    /// Nodes N.
    pub nodes: usize,
    /// Pass-through waypoints added around keep-outs.
    pub detours: usize,
    /// Take-off / hover start, ENU m.
    pub start_enu_m: [f64; 3],
    /// End, ENU m.
    pub end_enu_m: [f64; 3],
    /// Home (ground under the start), ENU m.
    pub home_enu_m: [f64; 3],
    /// Home, WGS84.
    pub home: Geodetic,
    /// Line-of-sight target, ENU m.
    pub target_enu_m: [f64; 3],
    /// Keep-out zones in the problem.
    pub keep_outs: usize,
    /// Set-cover method.
    pub cover_method: String,
    /// Chosen candidate ids (view i = selected[i]).
    pub selected: Vec<usize>,
    /// Candidate ids in flight order, with node (fallback: route
    /// waypoint) and time.
    pub view_order: Vec<ViewOrderJson>,
    /// Scene summary.
    pub scene: SceneSummary,
}

/// A view in flight order.
#[derive(Debug, Clone, Serialize)]
pub struct ViewOrderJson {
    /// View index (into `selected`).
    pub view: usize,
    /// Candidate id.
    pub candidate: usize,
    /// Node.
    pub node: usize,
    /// Time, s.
    pub t_s: f64,
}

impl PlanReport {
    /// The report of an outcome.
    pub fn of(o: &PlanOutcome, mission: &Mission) -> Self {
        let fb = o.fallback.as_ref();
        // The SCvx run: the plan's, or the one the fallback replaced.
        let t: Option<&Trajectory> = o
            .trajectory
            .as_ref()
            .or_else(|| fb.and_then(|f| f.scvx_attempt.as_deref()));
        let v = &o.views;
        let frame = LocalFrame::from_origin(&mission.origin);
        let (time_s, distance_m, energy_n2_s, tour_m) = match (fb, &o.trajectory) {
            (Some(f), _) => (
                o.sampled.duration_s(),
                f.flight.flown.length_m,
                f.flight.energy_n2_s(),
                f.flight.flown.length_m,
            ),
            (None, Some(t)) => (
                t.report.final_time_s,
                t.report.path_length_m,
                t.report.energy_n2_s,
                t.tour.cost_m,
            ),
            (None, None) => (0.0, 0.0, 0.0, 0.0),
        };
        let view_order = match (fb, t) {
            (Some(f), _) => {
                let mut order = Vec::new();
                for (k, r) in f.flight.route.iter().enumerate() {
                    for &i in &r.views {
                        order.push(ViewOrderJson {
                            view: i,
                            candidate: v.selected[i],
                            node: k,
                            t_s: f
                                .flight
                                .flown
                                .waypoint_times_s
                                .get(k)
                                .copied()
                                .unwrap_or(0.0),
                        });
                    }
                }
                order
            }
            (None, Some(t)) => t
                .view_nodes
                .iter()
                .filter(|(_, i)| *i < v.selected.len())
                .map(|&(k, i)| ViewOrderJson {
                    view: i,
                    candidate: v.selected[i],
                    node: k,
                    t_s: t.node_times_s[k],
                })
                .collect(),
            (None, None) => Vec::new(),
        };
        Self {
            mission: mission.name.clone(),
            flight: FlightFigures {
                time_s,
                distance_m,
                energy_n2_s,
                views: v.planned.len(),
                tour_m,
                covered_cells: v.covered_cells,
                coverable_cells: v.coverable_cells,
                coverage: v.covered_cells as f64 / v.coverable_cells.max(1) as f64,
                unreachable_candidates: v.unreachable_candidates,
                unflyable: v.unflyable,
            },
            times: o.times,
            kind: o.kind(),
            fallback: fb.map(|f| FallbackJson {
                cause: f.cause.clone(),
                safety: f.gate.clone(),
                waypoints: f.flight.route.len(),
            }),
            refusal: None,
            converged: t.is_some_and(|t| t.converged),
            iterations: t
                .map(|t| t.history.as_slice())
                .unwrap_or_default()
                .iter()
                .enumerate()
                .map(|(i, h)| IterationJson {
                    iteration: i,
                    merit: h.merit,
                    virtual_control_l1: h.virtual_l1,
                    trust_weight: h.w_trust,
                    step: h.step,
                    rho: h.rho,
                    accepted: h.accepted,
                    discretise_s: h.discretise_s,
                    solve_s: h.solve_s,
                    ipm_iterations: h.ipm_iterations,
                })
                .collect(),
            verification: t
                .map(|t| t.report.constraints.as_slice())
                .unwrap_or_default()
                .iter()
                .map(|c| ViolationJson {
                    constraint: c.constraint.clone(),
                    value: c.value,
                    limit: c.limit,
                    excess: c.excess(),
                    tolerance: c.tolerance,
                    t_s: c.t_s,
                    ok: c.excess() <= c.tolerance,
                })
                .collect(),
            verification_samples: t.map_or(0, |t| t.report.samples),
            guess_attempts: t.map(|t| t.guess_attempts.clone()).unwrap_or_default(),
            in_passing: o.in_passing.clone(),
            nodes: o.problem.nodes,
            detours: o.problem.views.len() - v.planned.len(),
            start_enu_m: o.problem.start_m.coords.into(),
            end_enu_m: o.problem.end_m.coords.into(),
            home_enu_m: o.home_enu_m.coords.into(),
            home: frame.enu_to_geodetic(&o.home_enu_m),
            target_enu_m: o.problem.target_centre_m.coords.into(),
            keep_outs: o.problem.keep_outs.len(),
            cover_method: v.selection.method.name().into(),
            selected: v.selected.clone(),
            view_order,
            scene: o.scene.clone(),
        }
    }
}

/// The files [`write`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct PlanFiles {
    /// The trajectory CSV (mission ENU frame).
    pub trajectory_csv: PathBuf,
    /// The report.
    pub plan_json: PathBuf,
    /// The MAVLink exports (home frame).
    pub exports: crate::mavlink_out::export::ExportFiles,
}

/// Writes `trajectory.csv`, `plan.json` and the MAVLink exports
/// (`flight::build` + `flight::export_all`) into `dir`, each atomically.
pub fn write(
    o: &PlanOutcome,
    mission: &Mission,
    dir: &Path,
    mc: &MissionConfig,
    sc: &SetpointConfig,
) -> Result<PlanFiles, PlanError> {
    let mission_frame = LocalFrame::from_origin(&mission.origin);
    let home = home_frame(&mission_frame, &o.home_enu_m);
    let flight_traj = shifted(&o.sampled, &o.home_enu_m);
    let out = crate::flight::build(&flight_traj, home, mc, sc)?;
    let trajectory_csv = dir.join("trajectory.csv");
    let meta = crate::traj::csv::CsvMeta {
        origin: Some(mission_frame.origin()),
        home_enu_m: Some(o.home_enu_m),
    };
    crate::traj::csv::write(&trajectory_csv, &o.sampled, o.trajectory.as_ref(), &meta)?;
    let plan_json = dir.join("plan.json");
    crate::output::write_json(&plan_json, &PlanReport::of(o, mission))?;
    let exports = crate::flight::export_all(dir, &flight_traj, &out)?;
    Ok(PlanFiles {
        trajectory_csv,
        plan_json,
        exports,
    })
}

/// Writes the report of a refused plan to `dir/plan_refused.json` (nothing else).
pub fn write_refusal(report: &RefusedReport, dir: &Path) -> Result<PathBuf, PlanError> {
    let p = dir.join("plan_refused.json");
    crate::output::write_json(&p, report)?;
    Ok(p)
}
