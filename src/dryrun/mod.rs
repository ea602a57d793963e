//! The end-to-end dry run: fly a plan on the loopback emulator and compare the
//! flight with the plan.
//!
//! ```text
//! DryRunInput (trajectory, frame, mission / setpoint configs, planned view poses,
//!              the views stage's visibility model)
//!   ─► emulator (scanplan-sitl, in-process, UDP port 0, own thread, sped up)
//!   ─► link: upload + verify + fly in AUTO  (mode Mission)
//!            or take off + stream offboard  (mode Offboard), then land
//!   ─► wait until landed and disarmed (timeout scaled by the speed-up)
//!   ─► flight log: states (sim time, ≥ 50 Hz) and captures with their camera pose
//!   ─► DryRunReport: tracking error, captures vs planned views, coverage planned vs
//!                    achieved (recomputed with the same visibility model), times
//! ```
//!
//! **Placement.** The emulator's home (its local NED origin, where it stands at
//! boot) is put on the ground under the trajectory's first sample, so the mission's
//! take-off (in place) ends at the trajectory's start. Every position crosses
//! between the emulator and the plan as WGS84 (`frames::LocalFrame`), never as the
//! emulator's own NED, so the offset between the planning origin and home does
//! not matter; the offboard stream is therefore sent as SET_POSITION_TARGET_GLOBAL_INT
//! with relative altitudes (home is at the planning origin's altitude).
//!
//! **Speed-up.** The emulator runs `speedup` simulated seconds per wall second.
//! The mission protocol and the mission flight need nothing else; the offboard
//! stream is resampled at `offboard_wall_rate_hz / speedup` Hz of trajectory
//! time and sent at `offboard_wall_rate_hz` wall Hz, so every setpoint reaches the
//! vehicle at its own simulated time.
//!
//! **Comparison.**
//! - *Tracking, time-aligned*: flown position at `o + τ` against the plan at τ
//!   for every planned sample, with the constant offset `o` (start of the planned
//!   flight in simulated time) that minimises the RMS (searched around the
//!   departure from the start point); max and RMS.
//! - *Tracking, nearest path*: for every flown state between departure from the
//!   start and arrival at the end, the distance to the planned polyline (max,
//!   RMS), and the largest distance of a planned sample from the flown polyline
//!   (a skipped part of the plan shows here).
//! - *Captures*: matched to the planned views in flight order when the counts
//!   agree, else greedily by distance; per view the camera position error and
//!   the angle between the planned and the flown boresight.
//! - *Coverage*: the cells of `coverable_cells` seen by at least one planned pose
//!   (planned) and by at least one capture pose (achieved), both with
//!   [`VisibilityModel::cells_seen`], i.e. exactly the test that built the
//!   viewability matrix. The run passes when achieved ≥ planned − `coverage_margin`
//!   (fractions of the coverable cells).
//!
//! **Any plan.** The input is a trajectory with camera triggers and the planned
//! pose of every image, so a ground station's waypoint pattern (survey, orbits,
//! structure scan) flies through exactly the same mission builder, emulator and
//! comparison as our plan ([`DryRunInput::for_poses`]; `scanplan compare --fly`).
//!
//! Outputs (atomic): `flight_log.csv` (states, local ENU), `captures.json`
//! (capture poses, matched views, errors), `dryrun.json` (the report).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::{Point3, UnitQuaternion, Vector3};
use serde::Serialize;

use scanplan_sitl::geo::GeoPoint;
use scanplan_sitl::log::LogRecord;
use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
use scanplan_sitl::sim::{Capture, Sim, SimConfig};
use scanplan_sitl::{Personality, SitlError};

use crate::flight::{self, FlightError};
use crate::frames::{self, AltitudeFrame, Geodetic, LocalFrame};
use crate::link::command::FlightMode;
use crate::link::offboard::StreamConfig;
use crate::link::{Link, LinkError};
use crate::mavlink_out::{Flavour, MissionConfig, SetpointConfig};
use crate::output::{write_atomic, write_json, OutputError};
use crate::spatial::point_segment_distance;
use crate::traj::SampledTrajectory;
use crate::views::camera::Pose;
use crate::views::visibility::VisibilityModel;

/// Everything a dry run compares against, as plain values.
#[derive(Debug, Clone)]
pub struct DryRunInput {
    /// The planned flight (local ENU of `frame`); its `views` carry the camera triggers.
    pub trajectory: SampledTrajectory,
    /// The planning frame (mission origin).
    pub frame: LocalFrame,
    /// How to build the mission (its flavour is replaced by the vehicle's).
    pub mission: MissionConfig,
    /// How to resample the offboard stream (its rate is replaced, see the module doc).
    pub setpoints: SetpointConfig,
    /// The planned camera poses, indexed by `ViewEvent::view_id` (the cover
    /// selection as the trajectory problem got it). Planned coverage is computed
    /// from all of them.
    pub planned_views: Vec<Pose>,
    /// The views stage's visibility model (`views::visibility_model`).
    pub visibility: VisibilityModel,
    /// Cells seen by at least one candidate (rows of A with a nonzero), ascending.
    pub coverable_cells: Vec<u32>,
    /// The take-off point, on the ground (local ENU of `frame`): the vehicle's
    /// home. The mission and the stream are built about it, as `plan`,
    /// `upload` and `fly` build them (relative altitudes above this point),
    /// and the emulator starts there.
    pub home_enu_m: Point3<f64>,
}

/// The take-off point when none is given: under the trajectory's start, at z = 0.
pub fn default_home_enu_m(trajectory: &SampledTrajectory) -> Point3<f64> {
    let s = trajectory.samples[0].position_enu_m;
    Point3::new(s.x, s.y, 0.0)
}

impl DryRunInput {
    /// The input for any plan flown as a MAVLink mission, ours or a ground
    /// station's pattern: `trajectory` is its modelled flight (for a waypoint
    /// mission, its speed profile sampled as a [`SampledTrajectory`], see
    /// `compare::fly::waypoint_trajectory`), whose `views` are the camera
    /// triggers (one IMAGE_START_CAPTURE each) with `ViewEvent::view_id`
    /// indexing `planned_views`, the camera pose planned for every image;
    /// `mission` says how the items are built (hold at views, acceptance
    /// radius, end); `visibility` and `coverable_cells` as in [`Self::from_plan`].
    pub fn for_poses(
        trajectory: SampledTrajectory,
        frame: LocalFrame,
        mission: MissionConfig,
        planned_views: Vec<Pose>,
        visibility: VisibilityModel,
        coverable_cells: Vec<u32>,
    ) -> Self {
        Self {
            home_enu_m: default_home_enu_m(&trajectory),
            trajectory,
            frame,
            mission,
            setpoints: SetpointConfig::default(),
            planned_views,
            visibility,
            coverable_cells,
        }
    }

    /// The input for a plan made by the views stage on `scene`: the visibility
    /// model and the coverable cells come from `view_plan`; `planned_views` are
    /// the camera poses in the order of the trajectory problem's views (what
    /// `ViewEvent::view_id` indexes); the mission and setpoint configs are the
    /// defaults for `flavour` with a 1 s hold at each view.
    pub fn from_plan(
        trajectory: SampledTrajectory,
        frame: LocalFrame,
        scene: &crate::scene::pipeline::Scene,
        view_plan: &crate::views::ViewPlan,
        planned_views: Vec<Pose>,
        flavour: Flavour,
    ) -> Self {
        let a = &view_plan.viewability;
        Self {
            home_enu_m: default_home_enu_m(&trajectory),
            trajectory,
            frame,
            mission: MissionConfig {
                hold_at_views_s: 1.0,
                ..MissionConfig::new(flavour)
            },
            setpoints: SetpointConfig::default(),
            planned_views,
            visibility: crate::views::visibility_model(scene, view_plan),
            coverable_cells: (0..a.n_cells as u32)
                .filter(|&i| a.views_per_cell[i as usize] > 0)
                .collect(),
        }
    }

    /// The same input with the take-off point `home_enu_m` (the plan's
    /// `PlanOutcome::home_enu_m`).
    pub fn with_home(self, home_enu_m: Point3<f64>) -> Self {
        Self { home_enu_m, ..self }
    }

    /// The trajectory and frame the vehicle flies: about its home.
    fn flown_frame(&self) -> (SampledTrajectory, LocalFrame) {
        (
            crate::plan::shifted(&self.trajectory, &self.home_enu_m),
            crate::plan::home_frame(&self.frame, &self.home_enu_m),
        )
    }
}

/// How the plan is flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DryRunMode {
    /// Upload + verify the mission and fly it in AUTO (PX4 AUTO.MISSION, ArduPilot AUTO).
    Mission,
    /// Take off and stream the setpoints offboard (PX4 OFFBOARD, ArduPilot GUIDED).
    Offboard,
}

/// Which vehicle flies.
#[derive(Debug, Clone, PartialEq)]
pub enum VehicleTarget {
    /// Start scanplan-sitl in-process on 127.0.0.1, UDP port 0.
    Emulator {
        /// Firmware personality.
        personality: Flavour,
        /// Seed of the emulator's random choices.
        seed: u64,
    },
    /// A vehicle (or emulator) already running at `address` (link syntax,
    /// e.g. `udpout:127.0.0.1:14540`). Its flight log is recorded from its
    /// telemetry (GLOBAL_POSITION_INT, ATTITUDE, CAMERA_IMAGE_CAPTURED).
    Connect {
        /// Link address.
        address: String,
        /// System id to fly (None: the first vehicle heard).
        sysid: Option<u8>,
    },
}

/// Dry-run options.
#[derive(Debug, Clone, PartialEq)]
pub struct DryRunConfig {
    /// Mission or offboard.
    pub mode: DryRunMode,
    /// The vehicle.
    pub vehicle: VehicleTarget,
    /// Simulated seconds per wall second (the emulator's `--speedup`; for a
    /// connected vehicle, what it runs at; 1 for a real one).
    pub speedup: f64,
    /// Largest allowed loss of coverage, fraction of the coverable cells (default 0.01).
    pub coverage_margin: f64,
    /// Offboard: setpoints per wall second.
    pub offboard_wall_rate_hz: f64,
    /// Wall-time limit of the whole flight, seconds (None: (planned duration +
    /// 180 s) / speedup + 30 s).
    pub timeout_s: Option<f64>,
    /// Where to write `flight_log.csv`, `captures.json`, `dryrun.json` (None: nowhere).
    pub out_dir: Option<PathBuf>,
}

impl DryRunConfig {
    /// Defaults: in-process emulator with `personality`, seed 0, 10× speed-up,
    /// 1 % coverage margin, 100 Hz offboard stream, no output files.
    pub fn new(mode: DryRunMode, personality: Flavour) -> Self {
        Self {
            mode,
            vehicle: VehicleTarget::Emulator {
                personality,
                seed: 0,
            },
            speedup: 10.0,
            coverage_margin: 0.01,
            offboard_wall_rate_hz: 100.0,
            timeout_s: None,
            out_dir: None,
        }
    }
}

/// A failed dry run.
#[derive(Debug, thiserror::Error)]
pub enum DryRunError {
    /// An input or configuration value is out of range.
    #[error("dry run: {field}: {reason}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The emulator could not start or failed while running.
    #[error("dry run: emulator: {0}")]
    Emulator(#[from] SitlError),
    /// Building, uploading or flying failed.
    #[error("dry run: {0}")]
    Flight(#[from] FlightError),
    /// The link failed.
    #[error("dry run: link: {0}")]
    Link(#[from] LinkError),
    /// The vehicle did not land and disarm in time.
    #[error("dry run: vehicle still {state} after {waited_s:.1} s wall time (limit)")]
    Timeout {
        /// What the vehicle was doing.
        state: String,
        /// Seconds waited.
        waited_s: f64,
    },
    /// The flight log has no airborne states.
    #[error("dry run: the flight log has no airborne state ({states} states recorded)")]
    EmptyLog {
        /// States recorded.
        states: usize,
    },
    /// The flown coverage misses the planned one by more than the margin
    /// (fractions of the coverable cells); see [`DryRunReport::check`].
    #[error("dry run: achieved coverage {:.2} % is below the planned {:.2} % by more than the {:.2} % margin", .achieved * 100.0, .planned * 100.0, .margin * 100.0)]
    CoverageShortfall {
        /// Planned coverage, fraction.
        planned: f64,
        /// Achieved coverage, fraction.
        achieved: f64,
        /// Allowed shortfall, fraction.
        margin: f64,
    },
    /// An output file could not be written.
    #[error("dry run: {0}")]
    Output(#[from] OutputError),
}

/// One flown state, local ENU of the planning frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlownState {
    /// Simulated (vehicle) time since boot, s.
    pub t_s: f64,
    /// Position, ENU m.
    pub position_enu_m: Point3<f64>,
    /// Velocity, ENU m/s.
    pub velocity_enu_m_s: Vector3<f64>,
    /// Heading of body x, ENU (counter-clockwise from east), rad.
    pub yaw_enu_rad: f64,
    /// Armed.
    pub armed: bool,
}

/// One image the vehicle took, with its camera pose in the planning frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlownCapture {
    /// The vehicle's image index.
    pub index: i32,
    /// Simulated time, s.
    pub t_s: f64,
    /// Camera pose (position ENU m, boresight yaw / pitch).
    pub pose: Pose,
}

/// What the vehicle did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FlightLog {
    /// States in time order.
    pub states: Vec<FlownState>,
    /// Captures in time order.
    pub captures: Vec<FlownCapture>,
}

/// Distances of the flown path from the planned one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingError {
    /// Time-aligned: largest ‖flown(o + τ) − planned(τ)‖, m.
    pub time_aligned_max_m: f64,
    /// Time-aligned RMS, m.
    pub time_aligned_rms_m: f64,
    /// The offset o: simulated time of the planned t = 0, s.
    pub time_offset_s: f64,
    /// Largest distance of a flown state (departure → arrival) from the planned path, m.
    pub nearest_max_m: f64,
    /// RMS of those distances, m.
    pub nearest_rms_m: f64,
    /// Largest distance of a planned sample from the flown path, m.
    pub planned_to_flown_max_m: f64,
    /// Flown states compared (departure → arrival).
    pub states_compared: usize,
}

/// One planned view and the capture matched to it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ViewMatch {
    /// The view id (index into `planned_views`).
    pub view_id: usize,
    /// The matched capture's image index, if any.
    pub capture_index: Option<i32>,
    /// Distance between planned and flown camera positions, m.
    pub position_error_m: Option<f64>,
    /// Angle between planned and flown boresights, degrees.
    pub axis_error_deg: Option<f64>,
}

/// Captures against planned views.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaptureComparison {
    /// Planned views (`planned_views.len()`).
    pub planned: usize,
    /// Camera triggers in the flown plan (`trajectory.views.len()`).
    pub triggers: usize,
    /// Images the vehicle took.
    pub captured: usize,
    /// Per planned view.
    pub views: Vec<ViewMatch>,
    /// Largest position error of a matched view, m.
    pub max_position_error_m: f64,
    /// Largest boresight error of a matched view, degrees.
    pub max_axis_error_deg: f64,
}

/// Coverage planned vs achieved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoverageComparison {
    /// Coverable cells.
    pub coverable_cells: usize,
    /// Coverable cells seen by a planned pose.
    pub planned_cells: usize,
    /// Coverable cells seen by a capture pose.
    pub achieved_cells: usize,
    /// Planned cells no capture saw.
    pub lost_cells: Vec<u32>,
    /// planned_cells / coverable_cells.
    pub planned_fraction: f64,
    /// achieved_cells / coverable_cells.
    pub achieved_fraction: f64,
    /// Allowed shortfall, fraction.
    pub margin: f64,
    /// achieved_fraction ≥ planned_fraction − margin.
    pub passed: bool,
}

/// The result of a dry run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DryRunReport {
    /// Mission or offboard.
    pub mode: DryRunMode,
    /// The vehicle's flavour.
    pub flavour: Flavour,
    /// "emulator (in-process) at ADDRESS" or the connected address.
    pub vehicle: String,
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// Mission items uploaded and verified (mission mode), else 0.
    pub mission_items: usize,
    /// Offboard setpoints sent (offboard mode), else 0.
    pub setpoints_sent: usize,
    /// Path tracking.
    pub tracking: TrackingError,
    /// Captures.
    pub captures: CaptureComparison,
    /// Coverage.
    pub coverage: CoverageComparison,
    /// Planned flight time (trajectory duration), s.
    pub flight_time_planned_s: f64,
    /// The planned trajectory's duration retimed to the vehicle's speed
    /// limits (what it was asked to fly), s.
    pub flight_time_within_limits_s: f64,
    /// Flown time from departure at the start to arrival at the end, simulated s.
    pub flight_time_flown_s: f64,
    /// Simulated time of the whole run (boot → disarmed), s.
    pub sim_time_s: f64,
    /// Wall time of the whole dry run (emulator start → report), s.
    pub wall_time_s: f64,
    /// Whether the coverage check passed.
    pub passed: bool,
}

impl DryRunReport {
    /// `Err(CoverageShortfall)` when the flown coverage misses the plan's by more
    /// than the margin (what the CLI turns into a non-zero exit).
    pub fn check(&self) -> Result<(), DryRunError> {
        if self.coverage.passed {
            Ok(())
        } else {
            Err(DryRunError::CoverageShortfall {
                planned: self.coverage.planned_fraction,
                achieved: self.coverage.achieved_fraction,
                margin: self.coverage.margin,
            })
        }
    }
}

impl std::fmt::Display for DryRunReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = &self.tracking;
        let c = &self.captures;
        let v = &self.coverage;
        writeln!(
            f,
            "dry run ({:?}, {:?}, {}× on {}): {:.1} s wall, {:.1} s simulated",
            self.mode, self.flavour, self.speedup, self.vehicle, self.wall_time_s, self.sim_time_s
        )?;
        writeln!(
            f,
            "  tracking: time-aligned max {:.2} m, RMS {:.2} m (offset {:.2} s); nearest-path max {:.2} m, RMS {:.2} m; plan→flight max {:.2} m",
            t.time_aligned_max_m,
            t.time_aligned_rms_m,
            t.time_offset_s,
            t.nearest_max_m,
            t.nearest_rms_m,
            t.planned_to_flown_max_m
        )?;
        writeln!(
            f,
            "  captures: {} of {} planned images ({} triggers); position error max {:.2} m, camera axis error max {:.2}°",
            c.captured, c.planned, c.triggers, c.max_position_error_m, c.max_axis_error_deg
        )?;
        writeln!(
            f,
            "  flight time: planned {:.1} s ({:.1} s within the autopilot's speed limits), flown {:.1} s",
            self.flight_time_planned_s, self.flight_time_within_limits_s, self.flight_time_flown_s
        )?;
        write!(
            f,
            "  coverage: planned {:.2} % ({} cells), achieved {:.2} % ({} cells) of {} coverable; margin {:.2} % → {}",
            v.planned_fraction * 100.0,
            v.planned_cells,
            v.achieved_fraction * 100.0,
            v.achieved_cells,
            v.coverable_cells,
            v.margin * 100.0,
            if v.passed { "PASS" } else { "FAIL" }
        )
    }
}

fn invalid(field: &'static str, reason: impl Into<String>) -> DryRunError {
    DryRunError::Invalid {
        field,
        reason: reason.into(),
    }
}

fn validate(input: &DryRunInput, cfg: &DryRunConfig) -> Result<(), DryRunError> {
    crate::mavlink_out::validate_trajectory(&input.trajectory)
        .map_err(|e| invalid("trajectory", e.to_string()))?;
    if !(cfg.speedup.is_finite() && (0.1..=100.0).contains(&cfg.speedup)) {
        return Err(invalid(
            "speedup",
            format!("is {}, expected 0.1..=100", cfg.speedup),
        ));
    }
    if !(cfg.coverage_margin.is_finite() && (0.0..=1.0).contains(&cfg.coverage_margin)) {
        return Err(invalid(
            "coverage_margin",
            format!("is {}, expected a fraction 0..=1", cfg.coverage_margin),
        ));
    }
    if !(cfg.offboard_wall_rate_hz.is_finite()
        && (2.0..=500.0).contains(&cfg.offboard_wall_rate_hz))
    {
        return Err(invalid(
            "offboard_wall_rate_hz",
            format!("is {}, expected 2..=500 Hz", cfg.offboard_wall_rate_hz),
        ));
    }
    if let Some(t) = cfg.timeout_s {
        if !(t.is_finite() && t > 0.0) {
            return Err(invalid("timeout_s", format!("is {t}, expected > 0")));
        }
    }
    for (i, v) in input.trajectory.views.iter().enumerate() {
        if v.view_id >= input.planned_views.len() {
            return Err(invalid(
                "trajectory.views",
                format!(
                    "views[{i}].view_id = {} but only {} planned views are given",
                    v.view_id,
                    input.planned_views.len()
                ),
            ));
        }
    }
    let n = input.visibility.surface.len();
    if let Some(&c) = input.coverable_cells.iter().find(|&&c| c as usize >= n) {
        return Err(invalid(
            "coverable_cells",
            format!("cell {c} does not exist (the surface has {n} cells)"),
        ));
    }
    Ok(())
}

/// Runs the dry run of `input` as `cfg` says; see the module doc. Returns the
/// report also when the coverage check fails (`report.passed == false`;
/// [`DryRunReport::check`] turns that into [`DryRunError::CoverageShortfall`]).
pub fn run(input: &DryRunInput, cfg: &DryRunConfig) -> Result<DryRunReport, DryRunError> {
    run_with_log(input, cfg).map(|(report, _)| report)
}

/// [`run`], also returning the flight log (states and capture poses in the
/// planning frame) the report was computed from.
pub fn run_with_log(
    input: &DryRunInput,
    cfg: &DryRunConfig,
) -> Result<(DryRunReport, FlightLog), DryRunError> {
    validate(input, cfg)?;
    let t_wall = Instant::now();
    let timeout = Duration::from_secs_f64(
        cfg.timeout_s
            .unwrap_or_else(|| (input.trajectory.duration_s() + 180.0) / cfg.speedup + 30.0),
    );
    let (log, outcome, vehicle) = match &cfg.vehicle {
        VehicleTarget::Emulator { personality, seed } => {
            fly_on_emulator(input, cfg, *personality, *seed, timeout)?
        }
        VehicleTarget::Connect { address, sysid } => {
            let mut link = Link::connect(address)?;
            link.tap = Some(Vec::new());
            let outcome = fly(&mut link, *sysid, input, cfg, timeout)?;
            let log = log_from_telemetry(&link.tap.take().unwrap_or_default(), &input.frame);
            (log, outcome, address.clone())
        }
    };
    let report = compare(input, cfg, &log, &outcome, vehicle, t_wall);
    if let Some(dir) = &cfg.out_dir {
        write_outputs(dir, &log, &report)?;
    }
    Ok((report, log))
}

/// What the flying part reports.
struct Outcome {
    flavour: Flavour,
    mission_items: usize,
    setpoints_sent: usize,
    sim_time_s: f64,
    /// The planned trajectory retimed to the vehicle's limits (mission frame):
    /// what it was asked to fly, and what the flight is compared with.
    within_limits: SampledTrajectory,
}

fn fly_on_emulator(
    input: &DryRunInput,
    cfg: &DryRunConfig,
    personality: Flavour,
    seed: u64,
    timeout: Duration,
) -> Result<(FlightLog, Outcome, String), DryRunError> {
    let home = input.frame.enu_to_geodetic(&input.home_enu_m);
    let mut sc = SimConfig::new(match personality {
        Flavour::Px4 => Personality::Px4,
        Flavour::ArduPilot => Personality::ArduPilot,
    });
    sc.seed = seed;
    sc.speedup = cfg.speedup;
    sc.home = GeoPoint {
        lat_deg: home.lat_deg,
        lon_deg: home.lon_deg,
        alt_m: home.alt_amsl_m,
    };
    let listen = ListenAddr::UdpIn(std::net::SocketAddr::from(([127, 0, 0, 1], 0)));
    let mut server = Server::bind(ServerConfig::new(listen), Sim::new(sc))?;
    server.keep_log_in_memory();
    let address = format!("udpout:{}", server.local_addr());
    let stop = Arc::new(AtomicBool::new(false));
    let thread = {
        let stop = stop.clone();
        std::thread::Builder::new()
            .name("scanplan-sitl".into())
            .spawn(move || {
                let r = server.run(stop);
                (server, r)
            })
            .map_err(|e| invalid("emulator", format!("cannot start its thread: {e}")))?
    };
    let flown = Link::connect(&address)
        .map_err(DryRunError::from)
        .and_then(|mut link| fly(&mut link, None, input, cfg, timeout));
    stop.store(true, Ordering::Relaxed);
    let (mut server, result) = thread
        .join()
        .map_err(|_| invalid("emulator", "its thread panicked"))?;
    let mut outcome = flown?;
    let summary = result?;
    outcome.sim_time_s = summary.sim_s;
    let records = server.take_log();
    let log = log_from_emulator(&records, server.sim().captures(), &input.frame);
    Ok((log, outcome, format!("emulator (in-process) at {address}")))
}

fn fly(
    link: &mut Link,
    sysid: Option<u8>,
    input: &DryRunInput,
    cfg: &DryRunConfig,
    timeout: Duration,
) -> Result<Outcome, DryRunError> {
    let t0 = Instant::now();
    let discover = Duration::from_secs(10);
    // Pre-arm checks (GPS / EKF) settle within seconds; a real vehicle may take longer.
    let arm_within = Duration::from_secs(60);
    let (traj, frame) = input.flown_frame();
    let traj = &traj;
    let v = link.discover(sysid, discover)?;
    if link.tap.is_some() {
        // A connected vehicle's log is its telemetry: ask for positions at ≥ 50 Hz
        // of vehicle time (MAV_CMD_SET_MESSAGE_INTERVAL, GLOBAL_POSITION_INT = 33).
        let interval_us = (1e6 / (50.0 * cfg.speedup)).max(1000.0) as f32;
        link.command(
            mavlink::dialects::ardupilotmega::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [33.0, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
        )?;
        // The gimbal's attitude (GIMBAL_DEVICE_ATTITUDE_STATUS = 285): ArduPilot's
        // CAMERA_FEEDBACK carries the vehicle's attitude, the camera's comes from
        // this, and ArduPilot sends it only when asked. Best effort: a vehicle
        // without a gimbal may refuse.
        let _ = link.command(
            mavlink::dialects::ardupilotmega::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [
                285.0,
                (1e6 / (10.0 * cfg.speedup)).max(1000.0) as f32,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        );
    }
    // What the vehicle is asked to fly: the plan retimed to its own limits.
    let limits = flight::vehicle_limits(link)?;
    let traj = &crate::mavlink_out::limits::retime(traj, &limits);
    let mut outcome = Outcome {
        flavour: v.flavour,
        mission_items: 0,
        setpoints_sent: 0,
        sim_time_s: 0.0,
        within_limits: crate::mavlink_out::limits::retime(&input.trajectory, &limits),
    };
    let mission_cfg = MissionConfig {
        flavour: v.flavour,
        ..input.mission
    };
    match cfg.mode {
        DryRunMode::Mission => {
            let plan = crate::mavlink_out::build_mission(traj, &frame, &mission_cfg)
                .map_err(FlightError::from)?;
            link.upload(
                &plan.items,
                mavlink::dialects::ardupilotmega::MavMissionType::MAV_MISSION_TYPE_MISSION,
            )?;
            link.verify(
                &plan.items,
                mavlink::dialects::ardupilotmega::MavMissionType::MAV_MISSION_TYPE_MISSION,
            )?;
            outcome.mission_items = plan.items.len();
            flight::fly(link, arm_within)?;
        }
        DryRunMode::Offboard => {
            // Trajectory-time rate so that the wall rate is what was asked for.
            let traj_rate = (cfg.offboard_wall_rate_hz / cfg.speedup).clamp(1.0, 1000.0);
            let sp_cfg = SetpointConfig {
                rate_hz: traj_rate,
                ..input.setpoints
            };
            let mut out =
                flight::build(traj, frame, &mission_cfg, &sp_cfg).map_err(FlightError::from)?;
            out.stream.rate_hz = traj_rate * cfg.speedup;
            let scfg = StreamConfig {
                // PX4 follows either; ArduPilot drops the acceleration feed-forward
                // of GLOBAL_INT targets (real ArduCopter overshot by 6 m in height).
                global: (v.flavour == Flavour::Px4).then_some(AltitudeFrame::Relative),
                pre_stream_s: 1.0,
                telemetry_timeout: Duration::from_secs(3),
                end: crate::link::offboard::StreamEnd::Hold,
                ..StreamConfig::default()
            };
            let never = AtomicBool::new(false);
            let rep = flight::stream_gated(link, &out, arm_within, &scfg, &never)?;
            outcome.setpoints_sent = rep.setpoints_sent;
            link.set_mode(FlightMode::Land)?;
        }
    }
    wait_disarmed(link, timeout.saturating_sub(t0.elapsed()), t0)?;
    Ok(outcome)
}

/// Waits until the vehicle, armed now, reports disarmed (it auto-disarms after landing).
fn wait_disarmed(link: &mut Link, within: Duration, t0: Instant) -> Result<(), DryRunError> {
    let end = Instant::now() + within;
    let mut seen_armed = link.state.armed;
    loop {
        if seen_armed && !link.state.armed {
            return Ok(());
        }
        if Instant::now() >= end {
            return Err(DryRunError::Timeout {
                state: if link.state.armed {
                    format!(
                        "armed (HEARTBEAT custom_mode {:#x}; {})",
                        link.state.custom_mode,
                        mission_progress(&link.state)
                    )
                } else {
                    "not reporting armed".into()
                },
                waited_s: t0.elapsed().as_secs_f64(),
            });
        }
        if link.heartbeat_age_s() > 5.0 {
            return Err(LinkError::TelemetryLost {
                silent_s: link.heartbeat_age_s(),
            }
            .into());
        }
        link.recv_timeout(Duration::from_millis(50))?;
        seen_armed |= link.state.armed;
    }
}

/// Where in its mission the vehicle is, in its own words (MISSION_CURRENT,
/// MISSION_ITEM_REACHED, height above home).
fn mission_progress(state: &crate::link::VehicleState) -> String {
    let current = state
        .mission_current
        .map_or("no MISSION_CURRENT".to_string(), |c| {
            format!("at mission item {c}")
        });
    let reached = state
        .reached
        .last()
        .map_or("no item reached".to_string(), |r| {
            format!("last reached item {r}")
        });
    let height = state
        .relative_alt_m
        .map_or(String::new(), |h| format!(", {h:.1} m above home"));
    format!("{current}, {reached}{height}")
}

fn geo_to_enu(frame: &LocalFrame, lat_deg: f64, lon_deg: f64, alt_m: f64) -> Point3<f64> {
    frame.geodetic_to_enu(&Geodetic {
        lat_deg,
        lon_deg,
        alt_amsl_m: alt_m,
    })
}

/// The camera pose of an NED attitude whose body x is the boresight.
///
/// Yaw from the boresight's heading, except within ~2.6° of straight down or
/// up (|f_z| > 0.999), where that heading is numerical noise: there the
/// image's orientation is the camera's right axis (body y, FRD), ψ =
/// atan2(r_x, −r_y) as in [`Pose::axes`] (r = (sin ψ, −cos ψ, 0)). Without it a
/// nadir capture got an arbitrary yaw (±45°, ±135° seen) and its footprint
/// rotated.
fn pose_of(position_enu_m: Point3<f64>, cam_att_ned: &UnitQuaternion<f64>) -> Pose {
    let f = frames::ned_to_enu(&(cam_att_ned * Vector3::x()));
    let r = frames::ned_to_enu(&(cam_att_ned * Vector3::y()));
    let yaw = if f.z.abs() > 0.999 && r.x.hypot(r.y) > 1e-6 {
        r.x.atan2(-r.y)
    } else if f.x.abs() < 1e-12 && f.y.abs() < 1e-12 {
        0.0
    } else {
        f.y.atan2(f.x)
    };
    Pose {
        position_m: position_enu_m.coords.into(),
        yaw_rad: yaw,
        pitch_rad: f.z.clamp(-1.0, 1.0).asin(),
    }
}

fn log_from_emulator(records: &[LogRecord], captures: &[Capture], frame: &LocalFrame) -> FlightLog {
    let states = records
        .iter()
        .filter_map(|r| match r {
            LogRecord::State(s) => Some(FlownState {
                t_s: s.t_s,
                position_enu_m: geo_to_enu(frame, s.lat_deg, s.lon_deg, s.alt_m),
                velocity_enu_m_s: frames::ned_to_enu(&Vector3::from(s.vel_ned_m_s)),
                yaw_enu_rad: frames::yaw_ned_to_enu(s.rpy_rad[2]),
                armed: s.armed,
            }),
            LogRecord::Event(_) => None,
        })
        .collect();
    let captures = captures
        .iter()
        .map(|c| FlownCapture {
            index: c.index,
            t_s: c.t_s,
            pose: pose_of(
                geo_to_enu(frame, c.geo.lat_deg, c.geo.lon_deg, c.geo.alt_m),
                &c.cam_att,
            ),
        })
        .collect();
    FlightLog { states, captures }
}

/// The camera attitude (NED) of an ArduPilot CAMERA_FEEDBACK: the gimbal's
/// last GIMBAL_DEVICE_ATTITUDE_STATUS — in the earth frame, or horizon-held
/// (roll / pitch lock flags) with its yaw turned by the vehicle's heading, or
/// else relative to the vehicle's body (turned by the vehicle's attitude) —
/// or, with no gimbal report, the vehicle's own attitude from the feedback (a
/// body-fixed camera).
fn feedback_attitude(
    f: &mavlink::dialects::ardupilotmega::CAMERA_FEEDBACK_DATA,
    gimbal: Option<&mavlink::dialects::ardupilotmega::GIMBAL_DEVICE_ATTITUDE_STATUS_DATA>,
) -> UnitQuaternion<f64> {
    use mavlink::dialects::ardupilotmega::GimbalDeviceFlags;
    let vehicle_yaw = f64::from(f.yaw).to_radians();
    match gimbal {
        Some(g) => {
            let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                f64::from(g.q[0]),
                f64::from(g.q[1]),
                f64::from(g.q[2]),
                f64::from(g.q[3]),
            ));
            let horizon = g.flags.intersects(
                GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_ROLL_LOCK
                    | GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_PITCH_LOCK,
            );
            if g.flags
                .contains(GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME)
            {
                q
            } else if horizon {
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), vehicle_yaw) * q
            } else {
                // Neither roll nor pitch held to the horizon (ArduPilot's servo
                // mount): the angles are relative to the vehicle's body.
                UnitQuaternion::from_euler_angles(
                    f64::from(f.roll).to_radians(),
                    f64::from(f.pitch).to_radians(),
                    vehicle_yaw,
                ) * q
            }
        }
        None => UnitQuaternion::from_euler_angles(
            f64::from(f.roll).to_radians(),
            f64::from(f.pitch).to_radians(),
            vehicle_yaw,
        ),
    }
}

/// A flight log from a connected vehicle's telemetry: GLOBAL_POSITION_INT
/// (position, velocity, heading), CAMERA_IMAGE_CAPTURED (PX4, cameras:
/// position, camera attitude) and CAMERA_FEEDBACK (ArduPilot: position and
/// vehicle attitude, the camera's from the gimbal's attitude report), stamped
/// with the vehicle's time_boot_ms.
fn log_from_telemetry(
    msgs: &[mavlink::dialects::ardupilotmega::MavMessage],
    frame: &LocalFrame,
) -> FlightLog {
    use mavlink::dialects::ardupilotmega::MavMessage;
    let mut log = FlightLog::default();
    let mut armed = false;
    let mut gimbal = None;
    for m in msgs {
        match m {
            MavMessage::GIMBAL_DEVICE_ATTITUDE_STATUS(g) => gimbal = Some(g.clone()),
            MavMessage::CAMERA_FEEDBACK(f) => {
                let index = i32::from(f.img_idx);
                if log.captures.iter().any(|k| k.index == index) {
                    continue;
                }
                log.captures.push(FlownCapture {
                    index,
                    t_s: log.states.last().map_or(0.0, |s| s.t_s),
                    pose: pose_of(
                        geo_to_enu(
                            frame,
                            frames::e7_to_deg(f.lat),
                            frames::e7_to_deg(f.lng),
                            f64::from(f.alt_msl),
                        ),
                        &feedback_attitude(f, gimbal.as_ref()),
                    ),
                });
            }
            MavMessage::HEARTBEAT(h) => {
                armed = h.base_mode.contains(
                    mavlink::dialects::ardupilotmega::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
                )
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let t_s = f64::from(g.time_boot_ms) * 1e-3;
                if log.states.last().is_some_and(|s| s.t_s >= t_s) {
                    continue;
                }
                let yaw_ned = if g.hdg == u16::MAX {
                    0.0
                } else {
                    f64::from(g.hdg).to_radians() * 0.01
                };
                log.states.push(FlownState {
                    t_s,
                    position_enu_m: geo_to_enu(
                        frame,
                        frames::e7_to_deg(g.lat),
                        frames::e7_to_deg(g.lon),
                        f64::from(g.alt) * 1e-3,
                    ),
                    velocity_enu_m_s: frames::ned_to_enu(&Vector3::new(
                        f64::from(g.vx) * 0.01,
                        f64::from(g.vy) * 0.01,
                        f64::from(g.vz) * 0.01,
                    )),
                    yaw_enu_rad: frames::yaw_ned_to_enu(frames::wrap_pi(yaw_ned)),
                    armed,
                });
            }
            MavMessage::CAMERA_IMAGE_CAPTURED(c) => {
                if log.captures.iter().any(|k| k.index == c.image_index) {
                    continue;
                }
                let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    f64::from(c.q[0]),
                    f64::from(c.q[1]),
                    f64::from(c.q[2]),
                    f64::from(c.q[3]),
                ));
                log.captures.push(FlownCapture {
                    index: c.image_index,
                    t_s: f64::from(c.time_boot_ms) * 1e-3,
                    pose: pose_of(
                        geo_to_enu(
                            frame,
                            frames::e7_to_deg(c.lat),
                            frames::e7_to_deg(c.lon),
                            f64::from(c.alt) * 1e-3,
                        ),
                        &q,
                    ),
                });
            }
            _ => {}
        }
    }
    log
}

// ----- comparison ---------------------------------------------------------------------

fn polyline_distance(p: &Point3<f64>, line: &[Point3<f64>]) -> f64 {
    match line.len() {
        0 => f64::INFINITY,
        1 => (p - line[0]).norm(),
        _ => line
            .windows(2)
            .map(|w| point_segment_distance(p, &w[0], &w[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// Flown position at `t_s` (linear between states, clamped to the log).
fn flown_at(states: &[FlownState], t_s: f64) -> Point3<f64> {
    let i = states.partition_point(|s| s.t_s <= t_s);
    if i == 0 {
        return states[0].position_enu_m;
    }
    if i >= states.len() {
        return states[states.len() - 1].position_enu_m;
    }
    let (a, b) = (&states[i - 1], &states[i]);
    let u = ((t_s - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
    a.position_enu_m + (b.position_enu_m - a.position_enu_m) * u
}

fn aligned_errors(states: &[FlownState], traj: &SampledTrajectory, offset_s: f64) -> (f64, f64) {
    let (mut max, mut sum2) = (0.0f64, 0.0);
    for s in &traj.samples {
        let e = (flown_at(states, offset_s + s.t_s) - s.position_enu_m).norm();
        max = max.max(e);
        sum2 += e * e;
    }
    (max, (sum2 / traj.samples.len() as f64).sqrt())
}

/// Departure from the start and arrival at the end, as indices into `states`.
fn flight_window(states: &[FlownState], traj: &SampledTrajectory) -> (usize, usize) {
    let start = traj.samples[0].position_enu_m;
    let end = traj.samples[traj.samples.len() - 1].position_enu_m;
    let reach = traj
        .samples
        .iter()
        .map(|s| (s.position_enu_m - start).norm())
        .fold(0.0, f64::max);
    let tol = 1.0;
    // First state in the far half of the plan.
    let far = states
        .iter()
        .position(|s| (s.position_enu_m - start).norm() > 0.5 * reach)
        .unwrap_or(states.len() - 1);
    let near_start = |i: usize| (states[i].position_enu_m - start).norm();
    let near_end = |i: usize| (states[i].position_enu_m - end).norm();
    let begin = (0..=far)
        .rev()
        .find(|&i| near_start(i) <= tol)
        .unwrap_or_else(|| {
            (0..=far)
                .min_by(|&a, &b| near_start(a).total_cmp(&near_start(b)))
                .unwrap_or(0)
        });
    let arrive = (far..states.len())
        .find(|&i| near_end(i) <= tol)
        .unwrap_or_else(|| {
            (far..states.len())
                .min_by(|&a, &b| near_end(a).total_cmp(&near_end(b)))
                .unwrap_or(states.len() - 1)
        });
    (begin, arrive.max(begin))
}

fn tracking(states: &[FlownState], traj: &SampledTrajectory) -> (TrackingError, f64) {
    let (b, e) = flight_window(states, traj);
    // Best constant offset, coarse over the whole log (the departure found
    // by distance can be off by more than the take-off: a plan that lingers
    // near its start, a vehicle that turns before it leaves), then fine.
    let t_begin = states[b].t_s;
    let mut best = (f64::INFINITY, t_begin);
    let search = |lo: f64, hi: f64, step: f64, best: &mut (f64, f64)| {
        let n = ((hi - lo) / step).ceil() as usize;
        for k in 0..=n {
            let o = lo + k as f64 * step;
            let (_, rms) = aligned_errors(states, traj, o);
            if rms < best.0 {
                *best = (rms, o);
            }
        }
    };
    let t_first = states[0].t_s;
    let t_last = states[states.len() - 1].t_s;
    search(t_first - 10.0, t_last.max(t_begin + 10.0), 0.25, &mut best);
    let o = best.1;
    search(o - 0.25, o + 0.25, 0.005, &mut best);
    let (ta_max, ta_rms) = aligned_errors(states, traj, best.1);
    let planned: Vec<Point3<f64>> = traj.samples.iter().map(|s| s.position_enu_m).collect();
    let flown: Vec<Point3<f64>> = states[b..=e].iter().map(|s| s.position_enu_m).collect();
    let d: Vec<f64> = flown
        .iter()
        .map(|p| polyline_distance(p, &planned))
        .collect();
    let nearest_max = d.iter().copied().fold(0.0, f64::max);
    let nearest_rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
    let back = planned
        .iter()
        .map(|p| polyline_distance(p, &flown))
        .fold(0.0, f64::max);
    (
        TrackingError {
            time_aligned_max_m: ta_max,
            time_aligned_rms_m: ta_rms,
            time_offset_s: best.1,
            nearest_max_m: nearest_max,
            nearest_rms_m: nearest_rms,
            planned_to_flown_max_m: back,
            states_compared: flown.len(),
        },
        states[e].t_s - states[b].t_s,
    )
}

fn axis(p: &Pose) -> Vector3<f64> {
    p.axes().0
}

fn match_captures(input: &DryRunInput, captures: &[FlownCapture]) -> CaptureComparison {
    let order: Vec<usize> = {
        let mut v: Vec<&crate::traj::ViewEvent> = input.trajectory.views.iter().collect();
        v.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        v.iter().map(|e| e.view_id).collect()
    };
    let mut assigned: Vec<Option<usize>> = vec![None; input.planned_views.len()];
    if order.len() == captures.len() {
        for (k, &vid) in order.iter().enumerate() {
            assigned[vid] = Some(k);
        }
    } else {
        // Greedy by distance over all (triggered view, capture) pairs.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for &vid in &order {
            let p = input.planned_views[vid].position();
            for (k, c) in captures.iter().enumerate() {
                pairs.push(((c.pose.position() - p).norm(), vid, k));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut used = vec![false; captures.len()];
        for (_, vid, k) in pairs {
            if assigned[vid].is_none() && !used[k] {
                assigned[vid] = Some(k);
                used[k] = true;
            }
        }
    }
    let views: Vec<ViewMatch> = input
        .planned_views
        .iter()
        .enumerate()
        .map(|(vid, planned)| match assigned[vid] {
            Some(k) => {
                let c = &captures[k];
                let cos = axis(planned).dot(&axis(&c.pose)).clamp(-1.0, 1.0);
                ViewMatch {
                    view_id: vid,
                    capture_index: Some(c.index),
                    position_error_m: Some((c.pose.position() - planned.position()).norm()),
                    axis_error_deg: Some(cos.acos().to_degrees()),
                }
            }
            None => ViewMatch {
                view_id: vid,
                capture_index: None,
                position_error_m: None,
                axis_error_deg: None,
            },
        })
        .collect();
    CaptureComparison {
        planned: input.planned_views.len(),
        triggers: input.trajectory.views.len(),
        captured: captures.len(),
        max_position_error_m: views
            .iter()
            .filter_map(|v| v.position_error_m)
            .fold(0.0, f64::max),
        max_axis_error_deg: views
            .iter()
            .filter_map(|v| v.axis_error_deg)
            .fold(0.0, f64::max),
        views,
    }
}

/// Per surface cell, how many of `poses` see it ([`VisibilityModel::cells_seen`]),
/// e.g. the capture poses of a flight, for coverage by at least k images.
pub fn cell_counts(model: &VisibilityModel, poses: &[Pose]) -> Vec<u32> {
    let mut counts = vec![0u32; model.surface.len()];
    for p in poses {
        for c in model.cells_seen(p) {
            counts[c as usize] += 1;
        }
    }
    counts
}

/// Coverable cells seen by at least one of `poses` (ascending).
pub fn covered_cells(model: &VisibilityModel, coverable: &[u32], poses: &[Pose]) -> Vec<u32> {
    let mut seen = vec![false; model.surface.len()];
    for p in poses {
        for c in model.cells_seen(p) {
            seen[c as usize] = true;
        }
    }
    coverable
        .iter()
        .copied()
        .filter(|&c| seen[c as usize])
        .collect()
}

fn coverage(input: &DryRunInput, captures: &[FlownCapture], margin: f64) -> CoverageComparison {
    let n = input.coverable_cells.len();
    let planned = covered_cells(
        &input.visibility,
        &input.coverable_cells,
        &input.planned_views,
    );
    let poses: Vec<Pose> = captures.iter().map(|c| c.pose).collect();
    let achieved = covered_cells(&input.visibility, &input.coverable_cells, &poses);
    let lost: Vec<u32> = planned
        .iter()
        .copied()
        .filter(|c| achieved.binary_search(c).is_err())
        .collect();
    let frac = |k: usize| if n > 0 { k as f64 / n as f64 } else { 0.0 };
    let (pf, af) = (frac(planned.len()), frac(achieved.len()));
    CoverageComparison {
        coverable_cells: n,
        planned_cells: planned.len(),
        achieved_cells: achieved.len(),
        lost_cells: lost,
        planned_fraction: pf,
        achieved_fraction: af,
        margin,
        // A tiny slack for the floating-point subtraction.
        passed: af + 1e-12 >= pf - margin,
    }
}

fn compare(
    input: &DryRunInput,
    cfg: &DryRunConfig,
    log: &FlightLog,
    outcome: &Outcome,
    vehicle: String,
    t_wall: Instant,
) -> DryRunReport {
    let airborne: Vec<FlownState> = log.states.iter().filter(|s| s.armed).copied().collect();
    let (tracking, flown_s) = if airborne.is_empty() {
        (
            TrackingError {
                time_aligned_max_m: f64::INFINITY,
                time_aligned_rms_m: f64::INFINITY,
                time_offset_s: 0.0,
                nearest_max_m: f64::INFINITY,
                nearest_rms_m: f64::INFINITY,
                planned_to_flown_max_m: f64::INFINITY,
                states_compared: 0,
            },
            0.0,
        )
    } else {
        tracking(&airborne, &outcome.within_limits)
    };
    let captures = match_captures(input, &log.captures);
    let coverage = coverage(input, &log.captures, cfg.coverage_margin);
    DryRunReport {
        mode: cfg.mode,
        flavour: outcome.flavour,
        vehicle,
        speedup: cfg.speedup,
        mission_items: outcome.mission_items,
        setpoints_sent: outcome.setpoints_sent,
        tracking,
        captures,
        passed: coverage.passed,
        coverage,
        flight_time_planned_s: input.trajectory.duration_s(),
        flight_time_within_limits_s: outcome.within_limits.duration_s(),
        flight_time_flown_s: flown_s,
        sim_time_s: if outcome.sim_time_s > 0.0 {
            outcome.sim_time_s
        } else {
            log.states.last().map_or(0.0, |s| s.t_s)
        },
        wall_time_s: t_wall.elapsed().as_secs_f64(),
    }
}

#[derive(Serialize)]
struct CaptureRow<'a> {
    capture: &'a FlownCapture,
    matched_view: Option<&'a ViewMatch>,
}

fn write_outputs(dir: &Path, log: &FlightLog, report: &DryRunReport) -> Result<(), DryRunError> {
    write_atomic(&dir.join("flight_log.csv"), |w| {
        writeln!(w, "t_s,armed,e_m,n_m,u_m,ve_m_s,vn_m_s,vu_m_s,yaw_enu_rad")?;
        for s in &log.states {
            writeln!(
                w,
                "{:.4},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4}",
                s.t_s,
                u8::from(s.armed),
                s.position_enu_m.x,
                s.position_enu_m.y,
                s.position_enu_m.z,
                s.velocity_enu_m_s.x,
                s.velocity_enu_m_s.y,
                s.velocity_enu_m_s.z,
                s.yaw_enu_rad
            )?;
        }
        Ok(())
    })?;
    let rows: Vec<CaptureRow> = log
        .captures
        .iter()
        .map(|c| CaptureRow {
            capture: c,
            matched_view: report
                .captures
                .views
                .iter()
                .find(|v| v.capture_index == Some(c.index)),
        })
        .collect();
    write_json(&dir.join("captures.json"), &rows)?;
    write_json(&dir.join("dryrun.json"), report)?;
    Ok(())
}
