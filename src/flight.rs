//! Ground-station jobs as the CLI (and a later `demo`) calls them: build the
//! MAVLink outputs for a trajectory, export them, upload and verify a mission,
//! fly it, or stream it offboard. Each job is one function over plain values.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mavlink::dialects::common::MavMissionType;

use crate::frames::LocalFrame;
use crate::link::offboard::{StreamConfig, StreamReport};
use crate::link::{Link, LinkConfig, LinkError, Vehicle};
use crate::mavlink_out::export::{self, ExportFiles};
use crate::mavlink_out::fence::{build_fence, FencePlan};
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
}

/// Runs the safety gate on `traj`; the CLI calls it before it opens a link.
pub fn gate(traj: &SampledTrajectory, guard: &Guard) -> Result<SafetyReport, FlightError> {
    Ok(safety::check(traj, &guard.safety)?)
}

/// The fence items `guard` asks for (None when it asks for none).
pub fn fence_for(
    traj: &SampledTrajectory,
    frame: &LocalFrame,
    guard: &Guard,
) -> Result<Option<FencePlan>, ExportError> {
    guard
        .fence
        .map(|(keep_outs, action)| {
            let s = &guard.safety;
            build_fence(
                &s.inclusion,
                &s.keep_outs,
                keep_outs,
                action,
                frame,
                Some(traj),
            )
        })
        .transpose()
}

/// Everything the MAVLink stage makes of one trajectory.
#[derive(Debug, Clone)]
pub struct FlightOutputs {
    /// The local frame (origin = home).
    pub frame: LocalFrame,
    /// The mission.
    pub plan: MissionPlan,
    /// The offboard stream.
    pub stream: SetpointStream,
}

/// Builds mission and stream for `traj`.
pub fn build(
    traj: &SampledTrajectory,
    frame: LocalFrame,
    mission: &MissionConfig,
    setpoints: &SetpointConfig,
) -> Result<FlightOutputs, ExportError> {
    Ok(FlightOutputs {
        plan: build_mission(traj, &frame, mission)?,
        stream: resample(traj, &frame, setpoints)?,
        frame,
    })
}

/// Writes every export of `out` into `dir`.
pub fn export_all(
    dir: &Path,
    traj: &SampledTrajectory,
    out: &FlightOutputs,
) -> Result<ExportFiles, ExportError> {
    export::write_all(dir, traj, &out.plan, &out.stream, &out.frame)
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

/// Connects to `address`, discovers the vehicle (within `discover`), builds
/// the mission for the vehicle's own flavour, uploads it and verifies it by
/// download. The safety gate runs first: a refused plan never opens the
/// link. With `guard.fence`, the fence items follow (mission_type FENCE,
/// verified too).
pub fn upload(
    address: &str,
    sysid: Option<u8>,
    discover: Duration,
    traj: &SampledTrajectory,
    frame: LocalFrame,
    mission: &MissionConfig,
    guard: &Guard,
) -> Result<(Link, MissionPlan, UploadSummary), FlightError> {
    upload_with(
        address,
        LinkConfig::default(),
        sysid,
        discover,
        traj,
        frame,
        mission,
        guard,
    )
}

/// [`upload`] over a link opened with `link_cfg` (e.g. with signing).
#[allow(clippy::too_many_arguments)]
pub fn upload_with(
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
    let plan = build_mission(traj, &frame, &cfg)?;
    link.upload(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)?;
    link.verify(&plan.items, MavMissionType::MAV_MISSION_TYPE_MISSION)?;
    if let Some(f) = &fence {
        link.upload(&f.items, MavMissionType::MAV_MISSION_TYPE_FENCE)?;
        link.verify(&f.items, MavMissionType::MAV_MISSION_TYPE_FENCE)?;
    }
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
    stream_gated(link, out, arm_within, cfg, stop)
}

/// [`stream`] for a caller that has already run the safety gate on the
/// trajectory `out` was built from (the dry run does, with its own report).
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
    let alt = (-first.position_ned_m.z).max(2.0);
    link.arm(arm_within)?;
    link.takeoff(alt, out.frame.origin().alt_amsl_m)?;
    Ok(link.stream_offboard(&out.stream, &out.frame, cfg, stop)?)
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
}
