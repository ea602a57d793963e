//! A trajectory as a MAVLink mission (MISSION_ITEM_INT list).
//!
//! Layout, in execution order:
//!
//! ```text
//! [ArduPilot only] seq 0: home (NAV_WAYPOINT, MAV_FRAME_GLOBAL, AMSL)
//! NAV_TAKEOFF to the first waypoint's height above home (over home)
//! DO_CHANGE_SPEED (the first leg's speed)
//! [PX4, gimbal v2, any view] DO_GIMBAL_MANAGER_CONFIGURE (−2, −2: the mission takes control)
//! for each thinned waypoint k:
//!     [speed changed by > speed_step] DO_CHANGE_SPEED (leg k−1 → k)
//!     [view at k] gimbal pitch/yaw toward the look-at point
//!                 (DO_GIMBAL_MANAGER_PITCHYAW with the yaw in the earth frame,
//!                 or DO_MOUNT_CONTROL with the yaw relative to the vehicle)
//!     [ArduPilot] CONDITION_YAW (heading at k, absolute, degrees 0..360) — last:
//!                 it blocks ArduPilot's DO queue until the heading is reached
//!     NAV_WAYPOINT k (acceptance radius, pass-through; PX4: heading in param4)
//!     [view at k] IMAGE_START_CAPTURE (one image, sequence = view index + 1)
//! NAV_RETURN_TO_LAUNCH, or NAV_LAND at the last waypoint
//! ```
//!
//! What each autopilot accepts and keeps: ArduPilot refuses NaN in every
//! param but param4 of NAV_WAYPOINT / LAND / TAKEOFF and stores gimbal angles
//! in whole degrees and holds in whole seconds, so its items carry 0 for "no
//! rate", rounded angles and holds rounded up; PX4 keeps what it is sent.
//!
//! Both autopilots run the DO / CONDITION items that stand between two NAV
//! items when the first NAV item completes (= the second starts), so a DO item
//! placed before NAV_WAYPOINT k acts on the leg to k and one placed after it
//! acts on arrival at k.
//!
//! Capture lead: an autopilot completes a waypoint on entering its
//! acceptance radius, so an image after a pass-through waypoint would be
//! taken one acceptance radius short of its position. A view that is not held
//! at (images in passing; every view when `hold_at_views_s` = 0) therefore
//! carries its waypoint one acceptance radius further along the trajectory
//! (path length, and never past the next image), and its gimbal is aimed from
//! the image position itself. A held view keeps its waypoint at the image
//! position: the vehicle converges onto it during the hold.
//!
//! Thinning: the trajectory is densified (10 Hz, plus the exact view
//! positions) and simplified with Douglas–Peucker in 3-D with tolerance
//! `max_deviation_m`; view positions and both ends are always kept. The
//! largest distance from any dense trajectory point to the mission polyline
//! over its leg is reported in [`MissionPlan::max_deviation_m`] (≤ tolerance).

use mavlink::dialects::ardupilotmega::{
    GimbalManagerFlags, MavCmd, MavFrame, MavMissionType, MISSION_ITEM_INT_DATA,
};
use nalgebra::Point3;

use super::setpoints::{aim_gimbal, sample_at};
use super::{validate_trajectory, ExportError, Flavour};
use crate::frames::{self, AltitudeFrame, Geodetic, LocalFrame};
use crate::spatial::point_segment_distance;
use crate::traj::{CaptureKind, SampledTrajectory, ViewEvent};

/// How the mission ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MissionEnd {
    /// NAV_RETURN_TO_LAUNCH.
    Rtl,
    /// NAV_LAND at the last waypoint.
    Land,
}

/// Which gimbal command the mission uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GimbalCommand {
    /// MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (gimbal protocol v2).
    ManagerPitchYaw,
    /// MAV_CMD_DO_MOUNT_CONTROL (older firmware).
    MountControl,
}

/// How to build the mission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionConfig {
    /// Target autopilot.
    pub flavour: Flavour,
    /// Douglas–Peucker tolerance, metres: the mission path stays this close to the trajectory.
    pub max_deviation_m: f64,
    /// Waypoint acceptance radius (param2), metres.
    pub acceptance_radius_m: f64,
    /// Hold time at each view waypoint (param1), seconds; images in passing
    /// ([`CaptureKind::InPassing`]) are never held at.
    pub hold_at_views_s: f64,
    /// Take-off height above home, metres (None: the first waypoint's height, at least 2 m).
    pub takeoff_alt_m: Option<f64>,
    /// A DO_CHANGE_SPEED is emitted when the leg speed changes by more than this, m/s.
    pub speed_step_m_s: f64,
    /// Gimbal command flavour.
    pub gimbal: GimbalCommand,
    /// Final item.
    pub end: MissionEnd,
    /// Altitude frame of the waypoints.
    pub altitude: AltitudeFrame,
}

impl MissionConfig {
    /// Defaults for `flavour`: 0.5 m deviation, 1 m acceptance, no hold,
    /// gimbal v2, RTL, relative altitudes.
    pub fn new(flavour: Flavour) -> Self {
        Self {
            flavour,
            max_deviation_m: 0.5,
            acceptance_radius_m: 1.0,
            hold_at_views_s: 0.0,
            takeoff_alt_m: None,
            speed_step_m_s: 0.5,
            gimbal: GimbalCommand::ManagerPitchYaw,
            end: MissionEnd::Rtl,
            altitude: AltitudeFrame::Relative,
        }
    }
}

/// One mission item, as MISSION_ITEM_INT carries it (without seq and targets:
/// the seq is the item's index in [`MissionPlan::items`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    /// Coordinate frame.
    pub frame: MavFrame,
    /// Command.
    pub command: MavCmd,
    /// param1..param4.
    pub params: [f32; 4],
    /// param5: latitude degE7 in global frames, else the integer param.
    pub x: i32,
    /// param6: longitude degE7 in global frames, else the integer param.
    pub y: i32,
    /// param7: altitude, metres (in `frame`), or the float param.
    pub z: f32,
    /// Continue to the next item automatically.
    pub autocontinue: bool,
}

impl MissionItem {
    /// A non-positional command (MAV_FRAME_MISSION) with params 1..4 and param7.
    pub fn command(command: MavCmd, params: [f32; 4], z: f32) -> Self {
        Self {
            frame: MavFrame::MAV_FRAME_MISSION,
            command,
            params,
            x: 0,
            y: 0,
            z,
            autocontinue: true,
        }
    }

    /// The home item: a NAV_WAYPOINT at `home` in the GLOBAL frame (AMSL), as
    /// ArduPilot's item 0 and the first line of a `QGC WPL 110` file.
    pub fn home(home: &Geodetic) -> Self {
        Self {
            frame: MavFrame::MAV_FRAME_GLOBAL,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            params: [0.0; 4],
            x: frames::deg_to_e7(home.lat_deg),
            y: frames::deg_to_e7(home.lon_deg),
            z: home.alt_amsl_m as f32,
            autocontinue: true,
        }
    }

    /// Whether x / y are latitude / longitude in degE7.
    pub fn is_global(&self) -> bool {
        is_global_frame(self.frame)
    }

    /// The MAVLink message body for sequence number `seq`.
    pub fn to_mavlink(
        &self,
        seq: u16,
        target: (u8, u8),
        mission_type: MavMissionType,
    ) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            param1: self.params[0],
            param2: self.params[1],
            param3: self.params[2],
            param4: self.params[3],
            x: self.x,
            y: self.y,
            z: self.z,
            seq,
            command: self.command,
            target_system: target.0,
            target_component: target.1,
            frame: self.frame,
            current: u8::from(seq == 0),
            autocontinue: u8::from(self.autocontinue),
            mission_type,
        }
    }

    /// The item of a received MISSION_ITEM_INT.
    pub fn from_mavlink(m: &MISSION_ITEM_INT_DATA) -> Self {
        Self {
            frame: m.frame,
            command: m.command,
            params: [m.param1, m.param2, m.param3, m.param4],
            x: m.x,
            y: m.y,
            z: m.z,
            autocontinue: m.autocontinue != 0,
        }
    }

    /// Field-by-field equality as a verification wants it: NaN equals NaN,
    /// floats within 1e-4 relative (they may have gone through f32 text).
    pub fn same_as(&self, o: &MissionItem) -> Result<(), String> {
        let feq = |a: f32, b: f32| {
            (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-4 * a.abs().max(1.0)
        };
        if self.command != o.command {
            return Err(format!("command {:?} != {:?}", self.command, o.command));
        }
        if self.frame != o.frame {
            return Err(format!("frame {:?} != {:?}", self.frame, o.frame));
        }
        for i in 0..4 {
            if !feq(self.params[i], o.params[i]) {
                return Err(format!(
                    "param{} {} != {}",
                    i + 1,
                    self.params[i],
                    o.params[i]
                ));
            }
        }
        if self.x != o.x {
            return Err(format!("x {} != {}", self.x, o.x));
        }
        if self.y != o.y {
            return Err(format!("y {} != {}", self.y, o.y));
        }
        if !feq(self.z, o.z) {
            return Err(format!("z {} != {}", self.z, o.z));
        }
        if self.autocontinue != o.autocontinue {
            return Err(format!(
                "autocontinue {} != {}",
                self.autocontinue, o.autocontinue
            ));
        }
        Ok(())
    }
}

/// A built mission and what it says about the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionPlan {
    /// Target autopilot.
    pub flavour: Flavour,
    /// Items; index = seq (ArduPilot: items[0] is home).
    pub items: Vec<MissionItem>,
    /// Home (= origin), WGS84.
    pub home: Geodetic,
    /// The waypoints (thinned trajectory), local ENU, metres.
    pub waypoints_enu_m: Vec<Point3<f64>>,
    /// Indices into `waypoints_enu_m` of the view waypoints.
    pub view_waypoints: Vec<usize>,
    /// Largest distance between the dense trajectory and the mission polyline, metres.
    pub max_deviation_m: f64,
    /// Trajectory points (dense) the thinning started from.
    pub dense_points: usize,
    /// Mean speed over the trajectory, m/s (QGC cruiseSpeed).
    pub cruise_speed_m_s: f64,
    /// Take-off height above home, metres.
    pub takeoff_alt_m: f64,
}

/// Douglas–Peucker in 3-D: indices of the points kept (sorted, first and last
/// always), with every point within `tol` of its kept segment. `forced` points
/// are kept too.
pub fn douglas_peucker(points: &[Point3<f64>], tol: f64, forced: &[bool]) -> Vec<usize> {
    let n = points.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    for (k, f) in keep.iter_mut().zip(forced) {
        *k |= *f;
    }
    // Split into runs between forced points, then simplify each run.
    let anchors: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
    let mut stack: Vec<(usize, usize)> = anchors.windows(2).map(|w| (w[0], w[1])).collect();
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (mut worst, mut dmax) = (a, -1.0);
        for i in a + 1..b {
            let d = point_segment_distance(&points[i], &points[a], &points[b]);
            if d > dmax {
                dmax = d;
                worst = i;
            }
        }
        if dmax > tol {
            keep[worst] = true;
            stack.push((a, worst));
            stack.push((worst, b));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// Largest distance from `points` to the polyline through the kept indices,
/// each point measured against its own leg.
pub fn polyline_deviation(points: &[Point3<f64>], kept: &[usize]) -> f64 {
    kept.windows(2)
        .flat_map(|w| {
            (w[0]..=w[1])
                .map(move |i| point_segment_distance(&points[i], &points[w[0]], &points[w[1]]))
        })
        .fold(0.0, f64::max)
}

struct DensePoint {
    t_s: f64,
    p: Point3<f64>,
    view: Option<usize>,
}

/// The time after `t_s` at which the trajectory has flown `lead_m` of path
/// (sampled every 10 ms), kept 10 ms before `before_s` (the next image) and
/// within the trajectory.
fn lead_time_s(traj: &SampledTrajectory, t_s: f64, lead_m: f64, before_s: f64) -> f64 {
    let end_s = (before_s - 0.01).min(traj.duration_s()).max(t_s);
    let mut t = t_s;
    let mut p = sample_at(traj, t).position_enu_m;
    let mut flown = 0.0;
    while t < end_s {
        let t_next = (t + 0.01).min(end_s);
        let q = sample_at(traj, t_next).position_enu_m;
        let step = (q - p).norm();
        if flown + step >= lead_m {
            let f = if step > 0.0 {
                (lead_m - flown) / step
            } else {
                0.0
            };
            return t + f * (t_next - t);
        }
        flown += step;
        t = t_next;
        p = q;
    }
    end_s
}

fn speed_cmd(speed: f64) -> MissionItem {
    // param1 = 1 ground speed, param3 = −1 throttle unchanged, param4 = 0 absolute.
    MissionItem::command(
        MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [1.0, speed as f32, -1.0, 0.0],
        0.0,
    )
}

/// Builds the mission for `traj` about `frame` (home = the frame's origin).
pub fn build_mission(
    traj: &SampledTrajectory,
    frame: &LocalFrame,
    cfg: &MissionConfig,
) -> Result<MissionPlan, ExportError> {
    validate_trajectory(traj)?;
    check_config(cfg)?;
    let dur = traj.duration_s();
    let held = |v: &ViewEvent| is_held(v, cfg);
    let dense = dense_polyline(traj, cfg);
    let pts: Vec<Point3<f64>> = dense.iter().map(|d| d.p).collect();
    let forced: Vec<bool> = dense.iter().map(|d| d.view.is_some()).collect();
    let kept = douglas_peucker(&pts, cfg.max_deviation_m, &forced);
    let max_dev = polyline_deviation(&pts, &kept);

    let alt_of = |p: &Point3<f64>| {
        let g = frame.enu_to_geodetic(p);
        (g, frame.altitude_m(&g, cfg.altitude) as f32)
    };
    let wp_frame = match cfg.altitude {
        AltitudeFrame::Relative => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        AltitudeFrame::Amsl => MavFrame::MAV_FRAME_GLOBAL,
    };
    let home = frame.origin();
    let first = &dense[kept[0]];
    let takeoff_alt = cfg
        .takeoff_alt_m
        .unwrap_or_else(|| first.p.z.max(2.0))
        .max(1.0);
    let mut items = start_items(traj, frame, cfg, first.t_s, takeoff_alt, wp_frame);

    // Leg speeds: trajectory path length over time between kept points.
    let leg_speed = |a: usize, b: usize| {
        let len: f64 = (a..b).map(|i| (pts[i + 1] - pts[i]).norm()).sum();
        let dt = dense[b].t_s - dense[a].t_s;
        if dt > 1e-9 {
            len / dt
        } else {
            0.0
        }
    };
    let mut current_speed = if kept.len() >= 2 {
        leg_speed(kept[0], kept[1]).max(0.5)
    } else {
        1.0
    };
    items.push(speed_cmd(current_speed));
    if cfg.flavour == Flavour::Px4
        && cfg.gimbal == GimbalCommand::ManagerPitchYaw
        && !traj.views.is_empty()
    {
        // PX4's gimbal manager denies pitch / yaw until someone takes control:
        // param1 / param2 −2 = the mission itself (primary), param3 / param4 −1 =
        // secondary unchanged, param7 (z) gimbal device 0 = all.
        items.push(MissionItem::command(
            MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
            [-2.0, -2.0, -1.0, -1.0],
            0.0,
        ));
    }

    let mut waypoints = Vec::with_capacity(kept.len());
    let mut view_waypoints = Vec::new();
    for (k, &i) in kept.iter().enumerate() {
        let d = &dense[i];
        if k > 0 {
            let s = leg_speed(kept[k - 1], i).max(0.5);
            if (s - current_speed).abs() > cfg.speed_step_m_s {
                items.push(speed_cmd(s));
                current_speed = s;
            }
        }
        let st = sample_at(traj, d.t_s);
        let yaw_deg = frames::yaw_ned_deg_0_360(frames::yaw_enu_to_ned(st.yaw_enu_rad)) as f32;
        if let Some(vi) = d.view {
            items.push(gimbal_item(&traj.views[vi], st.yaw_enu_rad, cfg));
        }
        if cfg.flavour == Flavour::ArduPilot {
            // Last of the leg's DO / CONDITION items: ArduPilot holds its DO queue until
            // a CONDITION_YAW's heading is reached and drops what is still queued when the
            // waypoint completes, so nothing may stand behind it.
            // param1 angle, param2 rate (0 = default), param3 direction (0 = shortest), param4 0 = absolute.
            items.push(MissionItem::command(
                MavCmd::MAV_CMD_CONDITION_YAW,
                [yaw_deg, 0.0, 0.0, 0.0],
                0.0,
            ));
        }
        let (g, alt) = alt_of(&d.p);
        // Images in passing fill gaps on the way: never held at.
        let hold = if d.view.is_some_and(|vi| held(&traj.views[vi])) {
            match cfg.flavour {
                // ArduPilot keeps the hold in whole seconds: round up, never drop it.
                Flavour::ArduPilot => cfg.hold_at_views_s.ceil() as f32,
                Flavour::Px4 => cfg.hold_at_views_s as f32,
            }
        } else {
            0.0
        };
        items.push(MissionItem {
            frame: wp_frame,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            // param1 hold, param2 acceptance radius, param3 0 = pass through, param4 yaw.
            params: [
                hold,
                cfg.acceptance_radius_m as f32,
                0.0,
                match cfg.flavour {
                    Flavour::Px4 => yaw_deg,
                    Flavour::ArduPilot => 0.0,
                },
            ],
            x: frames::deg_to_e7(g.lat_deg),
            y: frames::deg_to_e7(g.lon_deg),
            z: alt,
            autocontinue: true,
        });
        if let Some(vi) = d.view {
            // param2 interval 0, param3 one image, param4 sequence number.
            items.push(MissionItem::command(
                MavCmd::MAV_CMD_IMAGE_START_CAPTURE,
                [0.0, 0.0, 1.0, (vi + 1) as f32],
                0.0,
            ));
            view_waypoints.push(waypoints.len());
        }
        waypoints.push(d.p);
    }
    items.push(end_item(cfg, frame, wp_frame, waypoints.last().copied()));
    if items.len() > usize::from(u16::MAX) {
        return Err(ExportError::Mission(format!(
            "{} items do not fit MISSION_COUNT (max 65535): raise max_deviation_m",
            items.len()
        )));
    }
    let length = traj.path_length_m();
    Ok(MissionPlan {
        flavour: cfg.flavour,
        items,
        home,
        waypoints_enu_m: waypoints,
        view_waypoints,
        max_deviation_m: max_dev,
        dense_points: pts.len(),
        cruise_speed_m_s: if dur > 0.0 { length / dur } else { 0.0 },
        takeoff_alt_m: takeoff_alt,
    })
}

/// The settings' ranges, or the field and what was expected.
fn check_config(cfg: &MissionConfig) -> Result<(), ExportError> {
    let positive = |field, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(ExportError::Config {
                field,
                reason: format!("is {v}, expected a positive number"),
            })
        }
    };
    positive("max_deviation_m", cfg.max_deviation_m)?;
    positive("acceptance_radius_m", cfg.acceptance_radius_m)?;
    positive("speed_step_m_s", cfg.speed_step_m_s)?;
    if !(cfg.hold_at_views_s.is_finite() && cfg.hold_at_views_s >= 0.0) {
        return Err(ExportError::Config {
            field: "hold_at_views_s",
            reason: format!("is {}, expected ≥ 0", cfg.hold_at_views_s),
        });
    }
    Ok(())
}

/// Whether the vehicle holds at the waypoint of `v` (views only, with a hold).
fn is_held(v: &ViewEvent, cfg: &MissionConfig) -> bool {
    v.kind == CaptureKind::View && cfg.hold_at_views_s > 0.0
}

/// The trajectory as a dense polyline: 10 Hz plus a point at each image's
/// waypoint instant (a held view's own time, else led by the acceptance
/// radius), which names its image.
fn dense_polyline(traj: &SampledTrajectory, cfg: &MissionConfig) -> Vec<DensePoint> {
    let dur = traj.duration_s();
    let t0 = traj.samples[0].t_s;
    let steps = ((dur - t0) * 10.0).ceil().max(1.0) as usize;
    let mut dense: Vec<DensePoint> = (0..=steps)
        .map(|k| {
            let t = (t0 + k as f64 * 0.1).min(dur);
            DensePoint {
                t_s: t,
                p: sample_at(traj, t).position_enu_m,
                view: None,
            }
        })
        .collect();
    for (vi, v) in traj.views.iter().enumerate() {
        let t_wp = if is_held(v, cfg) {
            v.t_s
        } else {
            let next_s = traj.views.get(vi + 1).map_or(dur, |n| n.t_s);
            lead_time_s(traj, v.t_s, cfg.acceptance_radius_m, next_s)
        };
        let pos = dense.partition_point(|d| d.t_s < t_wp);
        if pos < dense.len() && (dense[pos].t_s - t_wp).abs() < 1e-9 && dense[pos].view.is_none() {
            dense[pos].view = Some(vi);
        } else {
            dense.insert(
                pos,
                DensePoint {
                    t_s: t_wp,
                    p: sample_at(traj, t_wp).position_enu_m,
                    view: Some(vi),
                },
            );
        }
    }
    dense
}

/// The items before the first waypoint: ArduPilot's home (item 0), then the
/// take-off to `takeoff_alt` m facing the trajectory's first heading (at
/// `first_t_s`).
fn start_items(
    traj: &SampledTrajectory,
    frame: &LocalFrame,
    cfg: &MissionConfig,
    first_t_s: f64,
    takeoff_alt: f64,
    wp_frame: MavFrame,
) -> Vec<MissionItem> {
    let home = frame.origin();
    let mut items = Vec::new();
    if cfg.flavour == Flavour::ArduPilot {
        items.push(MissionItem::home(&home));
    }
    let first_yaw_ned = frames::yaw_enu_to_ned(sample_at(traj, first_t_s).yaw_enu_rad);
    items.push(MissionItem {
        frame: wp_frame,
        command: MavCmd::MAV_CMD_NAV_TAKEOFF,
        // param4 yaw (PX4; ArduPilot ignores it).
        params: [
            0.0,
            0.0,
            0.0,
            match cfg.flavour {
                Flavour::Px4 => frames::yaw_ned_deg_0_360(first_yaw_ned) as f32,
                Flavour::ArduPilot => 0.0,
            },
        ],
        x: frames::deg_to_e7(home.lat_deg),
        y: frames::deg_to_e7(home.lon_deg),
        z: frame.altitude_m(
            &Geodetic {
                alt_amsl_m: home.alt_amsl_m + takeoff_alt,
                ..home
            },
            cfg.altitude,
        ) as f32,
        autocontinue: true,
    });
    items
}

/// The gimbal command aiming the camera of image `v` (the vehicle's heading
/// there `yaw_enu_rad`), by the configured command.
fn gimbal_item(v: &ViewEvent, yaw_enu_rad: f64, cfg: &MissionConfig) -> MissionItem {
    // Aimed from where the picture is taken (the waypoint may lead it).
    let (pitch, yaw) = aim_gimbal(&v.position_enu_m, &v.look_at_enu_m, yaw_enu_rad);
    let (pitch_deg, yaw_deg) = (pitch.to_degrees() as f32, yaw.to_degrees() as f32);
    match cfg.gimbal {
        // param1 pitch, param2 yaw (relative to the vehicle), param3/4 rates NaN,
        // param5 (x) flags 0, param7 (z) gimbal device 0 = all.
        // The yaw is given in the earth frame (flags YAW_LOCK | YAW_IN_EARTH_FRAME,
        // degrees from north, clockwise), so the picture's direction does not
        // depend on how well the vehicle's heading has converged (ArduPilot's
        // NAV_WAYPOINT turns the vehicle to face the next waypoint).
        GimbalCommand::ManagerPitchYaw => {
            let d = v.look_at_enu_m - v.position_enu_m;
            let cam_yaw_ned_deg = if d.x.hypot(d.y) < 1e-9 {
                frames::yaw_enu_to_ned(yaw_enu_rad).to_degrees()
            } else {
                frames::wrap_pi(frames::yaw_enu_to_ned(d.y.atan2(d.x))).to_degrees()
            };
            let _ = yaw_deg;
            let flags = GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_LOCK
                | GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME;
            // ArduPilot stores whole degrees and refuses NaN rates (0 = no rate
            // limit there); PX4 keeps the angles and NaN = "no rate given".
            let (pitch, yaw, rate) = match cfg.flavour {
                Flavour::ArduPilot => (pitch_deg.round(), cam_yaw_ned_deg.round() as f32, 0.0),
                Flavour::Px4 => (pitch_deg, cam_yaw_ned_deg as f32, f32::NAN),
            };
            MissionItem {
                x: flags.bits() as i32,
                ..MissionItem::command(
                    MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                    [pitch, yaw, rate, rate],
                    0.0,
                )
            }
        }
        // param1 pitch, param2 roll, param3 yaw; param7 (z) MAV_MOUNT_MODE_MAVLINK_TARGETING.
        // Deprecated in the XML, still what older firmware understands.
        #[allow(deprecated)]
        GimbalCommand::MountControl => MissionItem::command(
            MavCmd::MAV_CMD_DO_MOUNT_CONTROL,
            [pitch_deg, 0.0, yaw_deg, 0.0],
            2.0,
        ),
    }
}

/// The last item: RTL, or LAND below the last waypoint.
fn end_item(
    cfg: &MissionConfig,
    frame: &LocalFrame,
    wp_frame: MavFrame,
    last_waypoint: Option<Point3<f64>>,
) -> MissionItem {
    let home = frame.origin();
    match cfg.end {
        MissionEnd::Rtl => {
            MissionItem::command(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 4], 0.0)
        }
        MissionEnd::Land => {
            let last = last_waypoint.unwrap_or(Point3::origin());
            let g = frame.enu_to_geodetic(&last);
            MissionItem {
                frame: wp_frame,
                command: MavCmd::MAV_CMD_NAV_LAND,
                params: [0.0, 0.0, 0.0, f32::NAN],
                x: frames::deg_to_e7(g.lat_deg),
                y: frames::deg_to_e7(g.lon_deg),
                z: frame.altitude_m(&home, cfg.altitude) as f32,
                autocontinue: true,
            }
        }
    }
}

impl MissionPlan {
    /// The items as MISSION_ITEM_INT bodies for `target`.
    pub fn to_mavlink(&self, target: (u8, u8)) -> Vec<MISSION_ITEM_INT_DATA> {
        self.items
            .iter()
            .enumerate()
            .map(|(i, it)| {
                it.to_mavlink(i as u16, target, MavMissionType::MAV_MISSION_TYPE_MISSION)
            })
            .collect()
    }

    /// Number of items with `command`.
    pub fn count(&self, command: MavCmd) -> usize {
        self.items.iter().filter(|i| i.command == command).count()
    }
}

/// Whether x, y of an item in this frame are latitude / longitude (degE7 in
/// MISSION_ITEM_INT), rather than local metres (× 1e4 in MISSION_ITEM_INT).
pub fn is_global_frame(frame: MavFrame) -> bool {
    use MavFrame::*;
    #[allow(deprecated)]
    let global = matches!(
        frame,
        MAV_FRAME_GLOBAL
            | MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MAV_FRAME_GLOBAL_INT
            | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            | MAV_FRAME_GLOBAL_TERRAIN_ALT
            | MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
    );
    global
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink_out::synthetic::orbit;

    fn frame() -> LocalFrame {
        LocalFrame::new(Geodetic {
            lat_deg: 47.6573,
            lon_deg: -122.3076,
            alt_amsl_m: 50.0,
        })
    }

    #[test]
    fn douglas_peucker_keeps_corners_and_drops_collinear_points() {
        let pts: Vec<Point3<f64>> = [
            (0.0, 0.0, 0.0),
            (1.0, 0.0, 0.0),
            (2.0, 0.0, 0.0),
            (2.0, 1.0, 0.0),
            (2.0, 2.0, 0.0),
        ]
        .iter()
        .map(|&(x, y, z)| Point3::new(x, y, z))
        .collect();
        assert_eq!(douglas_peucker(&pts, 0.01, &[false; 5]), vec![0, 2, 4]);
        let forced = [false, true, false, false, false];
        assert_eq!(douglas_peucker(&pts, 0.01, &forced), vec![0, 1, 2, 4]);
    }

    #[test]
    fn orbit_mission_px4_is_bounded_and_complete() {
        let traj = orbit(20.0, 10.0, 60.0, 8);
        let cfg = MissionConfig::new(Flavour::Px4);
        let plan = build_mission(&traj, &frame(), &cfg).unwrap();
        assert!(
            plan.max_deviation_m <= 0.5 + 1e-9,
            "{}",
            plan.max_deviation_m
        );
        // A chord of a 20 m circle with sagitta 0.5 m spans 2·acos(1 − 0.5/20) ≈ 25.6°:
        // at least 360 / 25.6 ≈ 14 legs.
        let wps = plan.count(MavCmd::MAV_CMD_NAV_WAYPOINT);
        assert!((14..=40).contains(&wps), "{wps} waypoints");
        assert_eq!(plan.count(MavCmd::MAV_CMD_IMAGE_START_CAPTURE), 8);
        assert_eq!(plan.count(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW), 8);
        assert_eq!(plan.count(MavCmd::MAV_CMD_CONDITION_YAW), 0);
        assert_eq!(plan.items[0].command, MavCmd::MAV_CMD_NAV_TAKEOFF);
        assert!((plan.items[0].z - 10.0).abs() < 1e-3);
        assert_eq!(
            plan.items.last().unwrap().command,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH
        );
        // Constant speed: one DO_CHANGE_SPEED of 2π·20/60 ≈ 2.09 m/s.
        assert_eq!(plan.count(MavCmd::MAV_CMD_DO_CHANGE_SPEED), 1);
        assert!((plan.items[1].params[1] - 2.094).abs() < 0.01);
        // First waypoint at (20, 0, 10) ENU faces the centre: west = 270° NED.
        let wp = plan
            .items
            .iter()
            .find(|i| i.command == MavCmd::MAV_CMD_NAV_WAYPOINT)
            .unwrap();
        assert!((wp.params[3] - 270.0).abs() < 0.1, "{:?}", wp);
    }

    #[test]
    fn ardupilot_flavour_has_home_and_condition_yaw() {
        let traj = orbit(20.0, 10.0, 60.0, 4);
        let mut cfg = MissionConfig::new(Flavour::ArduPilot);
        cfg.end = MissionEnd::Land;
        cfg.gimbal = GimbalCommand::MountControl;
        let plan = build_mission(&traj, &frame(), &cfg).unwrap();
        let home = &plan.items[0];
        assert_eq!(home.frame, MavFrame::MAV_FRAME_GLOBAL);
        assert_eq!(home.x, 476_573_000);
        assert!((home.z - 50.0).abs() < 1e-6);
        assert_eq!(plan.items[1].command, MavCmd::MAV_CMD_NAV_TAKEOFF);
        assert_eq!(
            plan.count(MavCmd::MAV_CMD_CONDITION_YAW),
            plan.waypoints_enu_m.len()
        );
        #[allow(deprecated)]
        let mount = MavCmd::MAV_CMD_DO_MOUNT_CONTROL;
        assert_eq!(plan.count(mount), 4);
        assert_eq!(plan.items.last().unwrap().command, MavCmd::MAV_CMD_NAV_LAND);
    }

    #[test]
    fn ardupilot_items_survive_its_storage_and_nothing_waits_behind_condition_yaw() {
        let traj = orbit(20.0, 10.0, 60.0, 6);
        let mut cfg = MissionConfig::new(Flavour::ArduPilot);
        cfg.hold_at_views_s = 0.5;
        let plan = build_mission(&traj, &frame(), &cfg).unwrap();
        let nan_ok = |it: &MissionItem, k: usize| {
            k == 3
                && matches!(
                    it.command,
                    MavCmd::MAV_CMD_NAV_WAYPOINT
                        | MavCmd::MAV_CMD_NAV_LAND
                        | MavCmd::MAV_CMD_NAV_TAKEOFF
                )
        };
        for (seq, it) in plan.items.iter().enumerate() {
            for (k, p) in it.params.iter().enumerate() {
                assert!(
                    !p.is_nan() || nan_ok(it, k),
                    "item {seq} {:?} param{} NaN",
                    it.command,
                    k + 1
                );
            }
            if it.command == MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW {
                assert_eq!(
                    it.params[0],
                    it.params[0].round(),
                    "item {seq}: whole degrees"
                );
                assert_eq!(
                    it.params[1],
                    it.params[1].round(),
                    "item {seq}: whole degrees"
                );
            }
            if it.command == MavCmd::MAV_CMD_NAV_WAYPOINT && it.params[0] > 0.0 {
                assert_eq!(
                    it.params[0], 1.0,
                    "a 0.5 s hold is kept as 1 s, not dropped"
                );
            }
            if it.command == MavCmd::MAV_CMD_CONDITION_YAW {
                assert_eq!(
                    plan.items[seq + 1].command,
                    MavCmd::MAV_CMD_NAV_WAYPOINT,
                    "item {seq}"
                );
            }
        }
        assert_eq!(
            plan.count(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE),
            0,
            "AP_Mission refuses 1001"
        );
    }

    #[test]
    fn px4_mission_takes_gimbal_control_before_the_first_gimbal_item() {
        let traj = orbit(20.0, 10.0, 60.0, 3);
        let plan = build_mission(&traj, &frame(), &MissionConfig::new(Flavour::Px4)).unwrap();
        let pos = |c| plan.items.iter().position(|i| i.command == c).unwrap();
        let configure = pos(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE);
        assert!(configure < pos(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW));
        assert_eq!(plan.items[configure].params[..2], [-2.0, -2.0]);
        let none = build_mission(
            &orbit(20.0, 10.0, 60.0, 0),
            &frame(),
            &MissionConfig::new(Flavour::Px4),
        )
        .unwrap();
        assert_eq!(none.count(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE), 0);
    }

    #[test]
    fn tighter_tolerance_gives_more_waypoints() {
        let traj = orbit(20.0, 10.0, 60.0, 0);
        let n = |tol| {
            let mut cfg = MissionConfig::new(Flavour::Px4);
            cfg.max_deviation_m = tol;
            let p = build_mission(&traj, &frame(), &cfg).unwrap();
            assert!(p.max_deviation_m <= tol + 1e-9);
            p.waypoints_enu_m.len()
        };
        assert!(n(0.05) > n(0.5));
        assert!(n(0.5) > n(2.0));
    }
}
