//! Ground-station jobs as the CLI (and a later `demo`) calls them: build the
//! MAVLink outputs for a trajectory, export them, upload and verify a mission,
//! fly it, or stream it offboard. Each job is one function over plain values.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMissionType;

use nalgebra::Point3;

use crate::frames::LocalFrame;
use crate::link::offboard::{StreamConfig, StreamReport};
use crate::link::{Link, LinkConfig, LinkError, Vehicle};
use crate::mavlink_out::export::{self, ExportFiles};
use crate::mavlink_out::fence::{build_fence, FencePlan};
use crate::mavlink_out::limits::{retime, AutopilotLimits};
use crate::mavlink_out::{
    build_mission, resample, ExportError, Flavour, MissionConfig, MissionPlan, SetpointConfig,
    SetpointStream,
};
use crate::mission::{FenceAction, KeepOutFence};
use crate::safety::{self, SafetyContext, SafetyError, SafetyReport};
use crate::traj::SampledTrajectory;

/// What guards an upload or a stream: the safety gate's context, and
/// whether (and how) the geofence and keep-outs go to the vehicle as fence items.
#[derive(Debug, Clone)]
pub struct Guard {
    /// The gate's geofence, ground, keep-outs and limits.
    pub safety: SafetyContext,
    /// `Some`: upload a fence with the mission (keep-outs as, breach action).
    pub fence: Option<(KeepOutFence, FenceAction)>,
    /// Where the flown trajectory's frame origin (the vehicle's home, the
    /// take-off point) lies in the frame of `safety` (the mission origin's
    /// local ENU, metres): the gate and the fence move the trajectory by it.
    /// Zero when the trajectory is in the mission frame already.
    pub home_enu_m: nalgebra::Point3<f64>,
    /// `Some`: before an upload, the vehicle's home must lie within this
    /// horizontal distance of the plan's take-off point, metres (the mission's
    /// relative altitudes and the take-off are measured from the vehicle's home).
    pub home_tolerance_m: Option<f64>,
}

/// The default [`Guard::home_tolerance_m`]: a few metres of GPS and placement.
pub const HOME_TOLERANCE_M: f64 = 3.0;

impl Guard {
    /// `traj` (about the vehicle's home) in the frame of the safety context.
    fn in_mission_frame(&self, traj: &SampledTrajectory) -> SampledTrajectory {
        shifted(traj, &nalgebra::Point3::from(-self.home_enu_m.coords))
    }
}

/// Runs the safety gate on `traj` (about the vehicle's home, see
/// [`Guard::home_enu_m`]); the CLI calls it before it opens a link.
pub fn gate(traj: &SampledTrajectory, guard: &Guard) -> Result<SafetyReport, FlightError> {
    Ok(safety::check(&guard.in_mission_frame(traj), &guard.safety)?)
}

/// The fence items `guard` asks for (None when it asks for none); `traj` and
/// `frame` about the vehicle's home.
pub fn fence_for(
    traj: &SampledTrajectory,
    frame: &LocalFrame,
    guard: &Guard,
) -> Result<Option<FencePlan>, ExportError> {
    let mission_frame =
        LocalFrame::new(frame.enu_to_geodetic(&nalgebra::Point3::from(-guard.home_enu_m.coords)));
    let traj = guard.in_mission_frame(traj);
    guard
        .fence
        .map(|(keep_outs, action)| {
            let s = &guard.safety;
            build_fence(
                &s.inclusion,
                &s.keep_outs,
                keep_outs,
                action,
                &mission_frame,
                Some(&traj),
            )
        })
        .transpose()
}

/// Everything the MAVLink stage makes of one trajectory.
#[derive(Debug, Clone)]
pub struct FlightOutputs {
    /// The local frame (origin = home).
    pub frame: LocalFrame,
    /// The autopilot limits the mission and the stream were retimed to.
    pub limits: AutopilotLimits,
    /// The flight as the vehicle is asked to fly it: the trajectory retimed to `limits`.
    pub flown: SampledTrajectory,
    /// The mission.
    pub plan: MissionPlan,
    /// The offboard stream.
    pub stream: SetpointStream,
    /// The fence items uploaded with the mission (and written into `.plan`), if any.
    pub fence: Option<FencePlan>,
}

/// Builds mission and stream for `traj`, retimed to the default limits of
/// the mission's autopilot ([`AutopilotLimits::defaults`]).
pub fn build(
    traj: &SampledTrajectory,
    frame: LocalFrame,
    mission: &MissionConfig,
    setpoints: &SetpointConfig,
) -> Result<FlightOutputs, ExportError> {
    build_within(
        traj,
        frame,
        mission,
        setpoints,
        AutopilotLimits::defaults(mission.flavour),
    )
}

/// [`build`] retimed to `limits` (e.g. read from the vehicle: [`vehicle_limits`]).
pub fn build_within(
    traj: &SampledTrajectory,
    frame: LocalFrame,
    mission: &MissionConfig,
    setpoints: &SetpointConfig,
    limits: AutopilotLimits,
) -> Result<FlightOutputs, ExportError> {
    let flown = retime(traj, &limits);
    Ok(FlightOutputs {
        plan: build_mission(&flown, &frame, mission)?,
        stream: resample(&flown, &frame, setpoints)?,
        fence: None,
        frame,
        limits,
        flown,
    })
}

/// The vehicle's speed limits from its parameters (PX4 `MPC_XY_CRUISE`,
/// `MPC_Z_V_AUTO_UP` / `_DN`; ArduPilot `WPNAV_SPEED`, `WPNAV_SPEED_UP` /
/// `_DN`), each parameter the vehicle lacks at its firmware default.
pub fn vehicle_limits(link: &mut Link) -> Result<AutopilotLimits, FlightError> {
    let flavour = link.vehicle()?.flavour;
    let d = AutopilotLimits::defaults(flavour);
    let mut got = [d.horizontal_m_s, d.climb_m_s, d.descent_m_s];
    for (slot, (name, scale)) in got.iter_mut().zip(AutopilotLimits::parameters(flavour)) {
        match link.param_get(name) {
            Ok(v) if v.is_finite() && v > 0.0 => *slot = v * scale,
            Ok(_) | Err(LinkError::Param { .. }) => {}
            Err(e) => return Err(e.into()),
        }
    }
    Ok(AutopilotLimits {
        horizontal_m_s: got[0],
        climb_m_s: got[1],
        descent_m_s: got[2],
    })
}

/// Writes every export of `out` into `dir`.
pub fn export_all(
    dir: &Path,
    traj: &SampledTrajectory,
    out: &FlightOutputs,
) -> Result<ExportFiles, ExportError> {
    export::write_all(
        dir,
        traj,
        &out.plan,
        out.fence.as_ref(),
        &out.stream,
        &out.frame,
    )
}

/// What an upload job did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct UploadSummary {
    /// Vehicle system id.
    pub sysid: u8,
    /// Vehicle flavour.
    pub flavour: Flavour,
    /// Items uploaded and verified.
    pub items: usize,
    /// Upload + verification wall time, seconds.
    pub elapsed_s: f64,
    /// Fence items uploaded and verified (0: no fence).
    pub fence_items: usize,
    /// The safety gate's report.
    pub safety: SafetyReport,
}

/// Connects to `address` over a link opened with `link_cfg` (e.g. with signing),
/// discovers the vehicle (within `discover`), builds the mission for the
/// vehicle's own flavour, uploads it and verifies it by download. The safety
/// gate runs first: a refused plan never opens the link. With `guard.fence`,
/// the fence items follow (mission_type FENCE, verified too).
#[allow(clippy::too_many_arguments)]
pub fn upload(
    address: &str,
    link_cfg: LinkConfig,
    sysid: Option<u8>,
    discover: Duration,
    traj: &SampledTrajectory,
    frame: LocalFrame,
    mission: &MissionConfig,
    guard: &Guard,
) -> Result<(Link, MissionPlan, UploadSummary), FlightError> {
    let safety = gate(traj, guard)?;
    let fence = fence_for(traj, &frame, guard)?;
    let t0 = std::time::Instant::now();
    let mut link = Link::connect_with(address, link_cfg)?;
    let v: Vehicle = link.discover(sysid, discover)?;
    let cfg = MissionConfig {
        flavour: v.flavour,
        ..*mission
    };
    let limits = vehicle_limits(&mut link)?;
    let plan = build_mission(&retime(traj, &limits), &frame, &cfg)?;
    if let Some(tol) = guard.home_tolerance_m {
        check_home(&mut link, &frame, tol)?;
    }
    check_payload_params(
        &mut link,
        !traj.views.is_empty(),
        !traj.views.is_empty()
            && cfg.gimbal == crate::mavlink_out::mission::GimbalCommand::ManagerPitchYaw,
    )?;
    // The fence first: a mission must never be flyable without its fence.
    if let Some(f) = &fence {
        let most = crate::mavlink_out::fence::PX4_MAX_FENCE_ITEMS;
        if v.flavour == Flavour::Px4 && f.items.len() > most {
            return Err(FlightError::Export(ExportError::Mission(format!(
                "the fence has {} items and PX4 stores at most {most}: set [geofence] keep_outs = \"circle\" (one item per keep-out) or fewer keep-outs",
                f.items.len()
            ))));
        }
        link.upload(&f.items, MavMissionType::MAV_MISSION_TYPE_FENCE)?;
        link.verify(&f.items, MavMissionType::MAV_MISSION_TYPE_FENCE)?;
    }
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)?;
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)?;
    let summary = UploadSummary {
        sysid: v.sysid,
        flavour: v.flavour,
        items: plan.items.len(),
        elapsed_s: t0.elapsed().as_secs_f64(),
        fence_items: fence.map_or(0, |f| f.items.len()),
        safety,
    };
    Ok((link, plan, summary))
}

/// Arms the vehicle on `link` (pre-arm checks may take up to `arm_within`)
/// and starts the uploaded mission.
pub fn fly(link: &mut Link, arm_within: Duration) -> Result<(), FlightError> {
    Ok(link.fly_mission(arm_within)?)
}

/// Arms, takes off to the stream's first setpoint height, and streams it
/// offboard; `stop` ends the stream early (then the vehicle holds). The
/// safety gate runs on `traj` before anything is sent.
#[allow(clippy::too_many_arguments)]
pub fn stream(
    link: &mut Link,
    traj: &SampledTrajectory,
    guard: &Guard,
    out: &FlightOutputs,
    arm_within: Duration,
    cfg: &StreamConfig,
    stop: &AtomicBool,
) -> Result<StreamReport, FlightError> {
    gate(traj, guard)?;
    // Retimed to this vehicle's own limits.
    let limits = vehicle_limits(link)?;
    let out = FlightOutputs {
        stream: resample(
            &retime(traj, &limits),
            &out.frame,
            &setpoints_of(&out.stream),
        )?,
        limits,
        ..out.clone()
    };
    stream_gated(link, &out, arm_within, cfg, stop)
}

/// The resampling settings a stream was made with.
fn setpoints_of(s: &SetpointStream) -> SetpointConfig {
    SetpointConfig {
        rate_hz: s.rate_hz,
        fields: s.fields,
        gimbal_every: s.gimbal_every,
    }
}

/// [`stream`] for a caller that has already run the safety gate on the
/// trajectory `out` was built from (the dry run does, with its own report).
///
/// A vehicle on the ground is taken off first ([`Link::take_off_to`]: GUIDED
/// and arm on ArduPilot, arm on PX4, NAV_TAKEOFF to the first setpoint's
/// height, the climb watched) and the stream starts only at that height; a
/// vehicle already flying is streamed to from where it is.
pub fn stream_gated(
    link: &mut Link,
    out: &FlightOutputs,
    arm_within: Duration,
    cfg: &StreamConfig,
    stop: &AtomicBool,
) -> Result<StreamReport, FlightError> {
    let first = out
        .stream
        .setpoints
        .first()
        .ok_or_else(|| FlightError::Link(LinkError::Invalid("empty setpoint stream".into())))?;
    // Not below 3 m: PX4 takes off to at least MIS_TAKEOFF_ALT (2.5 m), and a
    // take-off of a metre or two is lost in the height noise after a landing.
    let alt = (-first.position_ned_m.z).max(3.0);
    // Fresh telemetry: is it flying, and where is its home?
    let end = std::time::Instant::now() + Duration::from_secs(3);
    while link.state.relative_alt_m.is_none() && std::time::Instant::now() < end {
        link.idle(Duration::from_millis(100))?;
    }
    check_payload_params(
        link,
        !out.stream.triggers.is_empty(),
        !out.stream.triggers.is_empty() || out.stream.gimbal_every > 0,
    )?;
    if !link.state.airborne() {
        let home_amsl_m = link
            .state
            .home
            .map_or(out.frame.origin().alt_amsl_m, |h| h.alt_amsl_m);
        // Slowest default climb of the two autopilots is ~1 m/s; allow 3× that.
        let climb_within = Duration::from_secs_f64(20.0 + 3.0 * alt);
        link.take_off_to(alt, home_amsl_m, arm_within, climb_within)?;
    }
    Ok(link.stream_offboard(&out.stream, &out.frame, cfg, stop)?)
}

/// A parameter that switches a payload on: (name, what it switches on,
/// accepted when, what to set).
type PayloadParam = (&'static str, &'static str, fn(f64) -> bool, &'static str);

/// The autopilot parameters a plan's camera and gimbal need, per flavour.
fn payload_params(flavour: Flavour) -> [PayloadParam; 2] {
    match flavour {
        Flavour::Px4 => [
            (
                "TRIG_MODE",
                "camera trigger",
                |v| v > 0.0,
                "4 (MAVLink-triggered)",
            ),
            (
                "MNT_MODE_IN",
                "gimbal input",
                |v| v >= 0.0,
                "4 (MAVLink gimbal v2)",
            ),
        ],
        Flavour::ArduPilot => [
            (
                "CAM1_TYPE",
                "camera",
                |v| v > 0.0,
                "1 (servo) or your camera's type, then reboot",
            ),
            (
                "MNT1_TYPE",
                "mount (gimbal)",
                |v| v > 0.0,
                "1 (servo) or your gimbal's type, then reboot",
            ),
        ],
    }
}

/// Reads the parameters that switch on the vehicle's camera (when
/// `camera`) and gimbal (when `gimbal`) and refuses with
/// [`FlightError::PayloadParam`] naming the one that is off (or missing):
/// otherwise every image of the plan would silently not be taken.
pub fn check_payload_params(
    link: &mut Link,
    camera: bool,
    gimbal: bool,
) -> Result<(), FlightError> {
    let flavour = link.vehicle()?.flavour;
    let [cam, gim] = payload_params(flavour);
    for ((name, what, ok, fix), needed) in [(cam, camera), (gim, gimbal)] {
        if !needed {
            continue;
        }
        let value = match link.param_get(name) {
            Ok(v) => Some(v),
            Err(LinkError::Param { .. }) => None,
            Err(e) => return Err(e.into()),
        };
        if !value.is_some_and(ok) {
            return Err(FlightError::PayloadParam {
                flavour,
                name,
                what,
                value,
                fix,
            });
        }
    }
    Ok(())
}

/// Asks the vehicle for its home and checks it against the plan's take-off
/// point (`frame`'s origin): [`FlightError::HomeMismatch`] beyond `tolerance_m`
/// horizontally, [`FlightError::NoHome`] when the vehicle has none yet.
pub fn check_home(
    link: &mut Link,
    frame: &LocalFrame,
    tolerance_m: f64,
) -> Result<(), FlightError> {
    let Some(home) = link.home_position()? else {
        return Err(FlightError::NoHome);
    };
    let plan = frame.origin();
    let d = frame.geodetic_to_enu(&home);
    let horizontal_m = d.x.hypot(d.y);
    if horizontal_m > tolerance_m {
        return Err(FlightError::HomeMismatch {
            horizontal_m,
            bearing_deg: crate::frames::yaw_ned_deg_0_360(crate::frames::yaw_enu_to_ned(
                d.y.atan2(d.x),
            )),
            vehicle: home,
            plan,
            tolerance_m,
        });
    }
    Ok(())
}

/// A failed job: building/exporting or the link.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    /// Building or writing outputs.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The link.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The safety gate refused the plan.
    #[error(transparent)]
    Safety(#[from] SafetyError),
    /// The vehicle's home is not the plan's take-off point.
    #[error("the vehicle's home ({:.7}°, {:.7}°, {:.1} m AMSL) is {horizontal_m:.1} m from the plan's take-off point ({:.7}°, {:.7}°; bearing {bearing_deg:.0}° from it), more than {tolerance_m} m: every altitude and the take-off are measured from the vehicle's home — place the vehicle at the take-off point (or reboot it there so its home is set there), or plan from where it stands", .vehicle.lat_deg, .vehicle.lon_deg, .vehicle.alt_amsl_m, .plan.lat_deg, .plan.lon_deg)]
    HomeMismatch {
        /// Horizontal distance, metres.
        horizontal_m: f64,
        /// Bearing of the vehicle's home from the plan's take-off point, degrees from north.
        bearing_deg: f64,
        /// The vehicle's home.
        vehicle: crate::frames::Geodetic,
        /// The plan's take-off point.
        plan: crate::frames::Geodetic,
        /// The tolerance, metres.
        tolerance_m: f64,
    },
    /// A parameter the plan's camera or gimbal needs is off or missing.
    #[error("{flavour:?} parameter {name} is {}: the vehicle's {what} is off, so the plan's images would not be taken as planned — set {name} to {fix}", .value.map_or("missing (no PARAM_VALUE)".to_string(), |v| format!("{v}")))]
    PayloadParam {
        /// The autopilot.
        flavour: Flavour,
        /// The parameter.
        name: &'static str,
        /// What it switches on.
        what: &'static str,
        /// Its value (None: the vehicle has no such parameter).
        value: Option<f64>,
        /// What to set it to.
        fix: &'static str,
    },
    /// The vehicle reports no home yet.
    #[error("the vehicle reports no home position (HOME_POSITION) yet: wait for its GPS fix, then upload again")]
    NoHome,
}

/// A local frame centred at `home_enu_m` of the mission frame (the MAVLink home).
pub fn home_frame(mission_origin: &LocalFrame, home_enu_m: &Point3<f64>) -> LocalFrame {
    LocalFrame::new(mission_origin.enu_to_geodetic(home_enu_m))
}

/// `traj` moved into the frame centred at `home_enu_m` (a translation: over a
/// few hundred metres the tilt between the two ENU frames is below 1e-4 rad).
pub fn shifted(traj: &SampledTrajectory, home_enu_m: &Point3<f64>) -> SampledTrajectory {
    let d = home_enu_m.coords;
    let mut out = traj.clone();
    for s in &mut out.samples {
        s.position_enu_m -= d;
    }
    for v in &mut out.views {
        v.position_enu_m -= d;
        v.look_at_enu_m -= d;
    }
    out
}
