//! Every plan of the comparison — ours and each baseline — flown on the
//! loopback emulator through the same MAVLink stage (`scanplan compare --fly`).
//!
//! ```text
//! PlanRecord.mission (modelled flight as a SampledTrajectory + a camera pose per image)
//!   ─► safety gate on the modelled flight (pass / refused: reason — recorded, not enforced)
//!   ─► dryrun::run_with_log: mavlink_out::build_mission (take-off, thinned
//!        waypoints with yaw, DO_CHANGE_SPEED, a gimbal command + NAV_WAYPOINT +
//!        IMAGE_START_CAPTURE per image, land) → in-process scanplan-sitl on UDP
//!        port 0 → upload + verify + AUTO → flight log and capture poses
//!   ─► flown figures: emulator flight time (departure from the start → arrival
//!        at the end), captures, coverage ≥ 1 / ≥ k recomputed from the capture
//!        poses with the views stage's visibility kernel, tracking
//! ```
//!
//! **Waypoint missions as trajectories.** A baseline is a list of waypoints
//! flown with the speed profile of [`super::profile`]; [`waypoint_trajectory`]
//! samples that profile as a [`SampledTrajectory`] (heading = the camera's,
//! turning to ±east as it goes nadir, the yaw of a nadir image pose; attitude from the thrust direction a + g ẑ
//! and that heading; a [`ViewEvent`](crate::traj::ViewEvent) per image at its arrival time, looking
//! along its camera direction). The mission builder keeps every view
//! position as a waypoint (Douglas–Peucker with forced points), so the
//! uploaded mission has one NAV_WAYPOINT per image plus the corners, and a
//! trigger per image: the capture count equals the image count when every
//! waypoint is reached. Our plan uploads its SCvx trajectory exactly as
//! `scanplan dry-run` does.
//!
//! **Same items.** All plans use the same [`MissionConfig`] (flavour, 0.5 m
//! thinning, 1 m acceptance radius, gimbal v2, NAV_LAND at the end, which is
//! home for every plan) and by default the same hold at the image waypoints,
//! none (QGC's Survey / Structure Scan do not stop per image): `ours_hold_s`
//! and `baseline_hold_s` change that (`scanplan dry-run` holds ours 1 s).
//!
//! **The gate.** Orbits and the structure scan pass through the keep-outs of
//! the built-in scene (negative clearance): they are flown anyway, and the
//! gate's verdict on the modelled flight is recorded in the row, not hidden.
//!
//! The flights run in parallel (one emulator and one link per plan, each on
//! its own UDP port); the emulator runs `speedup` simulated seconds per wall
//! second.

use std::path::PathBuf;

use serde::Serialize;

use super::metrics;
use super::Comparison;
use crate::dryrun::{self, DryRunConfig, DryRunInput, DryRunMode, VehicleTarget};
use crate::frames::LocalFrame;
use crate::mavlink_out::{Flavour, MissionConfig, MissionEnd};
use crate::mission::Mission;
use crate::safety::{SafetyContext, SafetyError};
use crate::traj::SampledTrajectory;
use crate::views::camera::Pose;
pub use crate::waypoint_flight::waypoint_trajectory;

/// A plan as the MAVLink stage takes it: the modelled flight with its camera
/// triggers, and the planned camera pose of every image (indexed by
/// `ViewEvent::view_id`).
#[derive(Debug, Clone)]
pub struct MissionSource {
    /// The modelled flight, local ENU of the mission frame.
    pub trajectory: SampledTrajectory,
    /// Planned camera poses, indexed by the trajectory's view ids.
    pub planned_poses: Vec<Pose>,
    /// Whether this is our plan (its hold at views is `ours_hold_s`).
    pub ours: bool,
}

/// How the plans are flown.
#[derive(Debug, Clone, PartialEq)]
pub struct FlyConfig {
    /// Emulator personality (and mission flavour).
    pub personality: Flavour,
    /// Simulated seconds per wall second (0.1..=100).
    pub speedup: f64,
    /// Emulator seed.
    pub seed: u64,
    /// Hold at our view waypoints, s.
    pub ours_hold_s: f64,
    /// Hold at the baselines' image waypoints, s.
    pub baseline_hold_s: f64,
    /// Fly the plans at the same time (one emulator each).
    pub parallel: bool,
    /// Where each plan's flight log goes (DIR/PLAN/flight_log.csv, captures.json,
    /// dryrun.json); None: nowhere.
    pub out_dir: Option<PathBuf>,
}

impl FlyConfig {
    /// PX4, 10× speed-up, seed 0, 1 s hold for ours, none for the baselines,
    /// parallel, no files.
    pub fn new(personality: Flavour) -> Self {
        Self {
            personality,
            speedup: 10.0,
            seed: 0,
            ours_hold_s: 0.0,
            baseline_hold_s: 0.0,
            parallel: true,
            out_dir: None,
        }
    }
}

/// The safety gate's verdict on a plan's modelled flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateVerdict {
    /// Every check passed.
    pub passed: bool,
    /// `pass`, or `refused: CHECK WORST UNIT, …`, or `error: …` (the table cell).
    pub summary: String,
    /// The failed checks in full (empty when passed).
    pub detail: String,
}

/// What the emulator flew for one plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlownFigures {
    /// MISSION_ITEM_INTs uploaded and verified.
    pub mission_items: usize,
    /// Camera triggers in the mission (images of the plan).
    pub triggers: usize,
    /// Images the emulator took.
    pub captures: usize,
    /// Hold at the image waypoints, s.
    pub hold_at_views_s: f64,
    /// Flight time from departure at the start to arrival at the end, simulated s.
    pub flight_time_s: f64,
    /// Simulated time of the whole run (boot, take-off, landing included), s.
    pub sim_time_s: f64,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
    /// Surface cells seen by ≥ 1 planned pose with the same kernel (for a
    /// baseline: the modelled covered_1; for ours: of the look-at poses the
    /// gimbal aims at, not the attitudes the trajectory reaches).
    pub planned_covered_1: usize,
    /// Surface cells seen by ≥ 1 capture.
    pub covered_1: usize,
    /// Surface cells seen by ≥ k captures.
    pub covered_k: usize,
    /// covered_1 / surface cells, %.
    pub coverage_1_pct: f64,
    /// covered_k / surface cells, %.
    pub coverage_k_pct: f64,
    /// Largest distance of a flown state from the modelled path, m.
    pub tracking_max_m: f64,
    /// RMS of those distances, m.
    pub tracking_rms_m: f64,
    /// Largest distance of a modelled sample from the flown path, m.
    pub modelled_to_flown_max_m: f64,
    /// Largest distance of a capture from its planned camera position, m.
    pub capture_error_max_m: f64,
    /// Largest angle between a capture's and its planned boresight, degrees.
    pub capture_axis_error_max_deg: f64,
    /// The flown path while armed (every 5th state, ≈ 10 Hz), ENU m (for the figures).
    #[serde(skip)]
    pub track_enu_m: Vec<nalgebra::Point3<f64>>,
    /// Where the images were taken, ENU m (for the figures).
    #[serde(skip)]
    pub capture_positions_enu_m: Vec<nalgebra::Point3<f64>>,
}

/// One plan's row of the flown table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlownRow {
    /// Plan name (as in the modelled table).
    pub plan: String,
    /// The safety gate on the modelled flight.
    pub gate: GateVerdict,
    /// The flight, when it completed.
    pub flown: Option<FlownFigures>,
    /// Why the flight did not complete.
    pub error: Option<String>,
}

/// The gate's verdict on `traj` (recorded; the plan is flown either way).
pub fn gate(traj: &SampledTrajectory, ctx: &SafetyContext) -> GateVerdict {
    match crate::safety::check(traj, ctx) {
        Ok(_) => GateVerdict {
            passed: true,
            summary: "pass".into(),
            detail: String::new(),
        },
        Err(SafetyError::Refused { report }) => GateVerdict {
            passed: false,
            summary: format!(
                "refused: {}",
                report
                    .failures()
                    .map(|c| format!("{} {:.2} {}", c.name, c.worst, c.unit))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            detail: report.failures_text(),
        },
        Err(e) => GateVerdict {
            passed: false,
            summary: format!("error: {e}"),
            detail: e.to_string(),
        },
    }
}

/// Flies every plan of `c` that has a [`MissionSource`] and returns a row per
/// plan (same order as `c.plans`); a failed flight is a row with `error`.
pub fn fly_all(c: &Comparison, mission: &Mission, cfg: &FlyConfig) -> Vec<FlownRow> {
    let frame = LocalFrame::from_origin(&mission.origin);
    let ctx = SafetyContext::new(&mission.geofence, &mission.vehicle, Some(&c.scene));
    let visibility = crate::views::visibility_model(&c.scene, &c.view_plan);
    let a = &c.view_plan.viewability;
    let coverable: Vec<u32> = (0..a.n_cells as u32)
        .filter(|&i| a.views_per_cell[i as usize] > 0)
        .collect();
    let k = c.rows.first().map_or(2, |r| r.k);
    let n_cells = c.view_plan.surface.len();
    let fly_one = |i: usize| -> FlownRow {
        let p = &c.plans[i];
        let Some(src) = &p.mission else {
            return FlownRow {
                plan: p.name.clone(),
                gate: GateVerdict {
                    passed: false,
                    summary: "error: no mission".into(),
                    detail: String::new(),
                },
                flown: None,
                error: Some("the plan has no mission to fly".into()),
            };
        };
        let verdict = gate(&src.trajectory, &ctx);
        let hold = if src.ours {
            cfg.ours_hold_s
        } else {
            cfg.baseline_hold_s
        };
        let input = DryRunInput::for_poses(
            src.trajectory.clone(),
            frame,
            MissionConfig {
                hold_at_views_s: hold,
                end: MissionEnd::Land,
                ..MissionConfig::new(cfg.personality)
            },
            src.planned_poses.clone(),
            visibility.clone(),
            coverable.clone(),
        );
        let mut dc = DryRunConfig::new(DryRunMode::Mission, cfg.personality);
        dc.vehicle = VehicleTarget::Emulator {
            personality: cfg.personality,
            seed: cfg.seed,
        };
        dc.speedup = cfg.speedup;
        // Waypoint flights on the emulator's position controller are slower
        // than their model (it nearly stops at every waypoint): room for 3×.
        let images = src.trajectory.views.len() as f64;
        dc.timeout_s =
            Some((3.0 * src.trajectory.duration_s() + hold * images + 300.0) / cfg.speedup + 60.0);
        dc.out_dir = cfg.out_dir.as_ref().map(|d| d.join(&p.name));
        match dryrun::run_with_log(&input, &dc) {
            Ok((report, log)) => {
                let poses: Vec<Pose> = log.captures.iter().map(|c| c.pose).collect();
                let counts = dryrun::cell_counts(&input.visibility, &poses);
                let planned = dryrun::cell_counts(&input.visibility, &input.planned_views);
                let (c1, ck) = (metrics::covered(&counts, 1), metrics::covered(&counts, k));
                let pct = |x: usize| {
                    if n_cells > 0 {
                        100.0 * x as f64 / n_cells as f64
                    } else {
                        0.0
                    }
                };
                FlownRow {
                    plan: p.name.clone(),
                    gate: verdict,
                    flown: Some(FlownFigures {
                        mission_items: report.mission_items,
                        triggers: report.captures.triggers,
                        captures: report.captures.captured,
                        hold_at_views_s: hold,
                        flight_time_s: report.flight_time_flown_s,
                        sim_time_s: report.sim_time_s,
                        wall_time_s: report.wall_time_s,
                        planned_covered_1: metrics::covered(&planned, 1),
                        covered_1: c1,
                        covered_k: ck,
                        coverage_1_pct: pct(c1),
                        coverage_k_pct: pct(ck),
                        tracking_max_m: report.tracking.nearest_max_m,
                        tracking_rms_m: report.tracking.nearest_rms_m,
                        modelled_to_flown_max_m: report.tracking.planned_to_flown_max_m,
                        capture_error_max_m: report.captures.max_position_error_m,
                        capture_axis_error_max_deg: report.captures.max_axis_error_deg,
                        track_enu_m: log
                            .states
                            .iter()
                            .filter(|s| s.armed)
                            .step_by(5)
                            .map(|s| s.position_enu_m)
                            .collect(),
                        capture_positions_enu_m: poses.iter().map(|p| p.position()).collect(),
                    }),
                    error: None,
                }
            }
            Err(e) => FlownRow {
                plan: p.name.clone(),
                gate: verdict,
                flown: None,
                error: Some(e.to_string()),
            },
        }
    };
    if cfg.parallel {
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..c.plans.len())
                .map(|i| s.spawn(move || fly_one(i)))
                .collect();
            handles
                .into_iter()
                .enumerate()
                .map(|(i, h)| {
                    h.join().unwrap_or_else(|_| FlownRow {
                        plan: c.plans[i].name.clone(),
                        gate: GateVerdict {
                            passed: false,
                            summary: "error: not checked".into(),
                            detail: String::new(),
                        },
                        flown: None,
                        error: Some("the flight's thread panicked".into()),
                    })
                })
                .collect()
        })
    } else {
        (0..c.plans.len()).map(fly_one).collect()
    }
}
