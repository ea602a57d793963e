//! File exports of a mission and a setpoint stream, and readers for the
//! mission formats (to round-trip and to load plans made elsewhere).
//!
//! - QGroundControl `.plan` (JSON): `fileType "Plan"`, `version 1`,
//!   `groundStation`, `mission {version 2, firmwareType, vehicleType,
//!   cruiseSpeed, hoverSpeed, globalPlanAltitudeMode, plannedHomePosition
//!   [lat, lon, alt AMSL], items[]}`, `geoFence {version 2, circles, polygons}`,
//!   `rallyPoints {version 2, points}`. Items are `SimpleItem`s with
//!   `command, frame, params[7], autoContinue, doJumpId` (+ `Altitude`,
//!   `AltitudeMode`, `AMSLAltAboveTerrain` for positional items, as QGC writes);
//!   NaN params are written as `null`, as QGC does. ArduPilot's seq-0 home is
//!   not an item in a `.plan` (it is `plannedHomePosition`); the reader puts it
//!   back for ArduPilot plans.
//! - ArduPilot / Mission Planner `QGC WPL 110` text: one item per line,
//!   tab-separated `seq current frame command p1 p2 p3 p4 lat lon alt
//!   autocontinue`, line 0 the home position, 8 decimals for lat/lon.
//! - Setpoint CSV, GeoJSON (path, mission polyline, views) and KML.
//!
//! All writes go through [`crate::output::write_atomic`].

use std::fmt::Write as _;
use std::path::Path;

use mavlink::dialects::ardupilotmega::{MavCmd, MavFrame};
use num_traits::{FromPrimitive, ToPrimitive};
use serde_json::{json, Value};

use super::fence::FencePlan;
use super::mission::{MissionItem, MissionPlan};
use super::setpoints::SetpointStream;
use super::{ExportError, Flavour};
use crate::frames::{self, LocalFrame};
use crate::output::write_atomic;
use crate::traj::SampledTrajectory;

fn cmd_id(c: MavCmd) -> u32 {
    // Every MavCmd has a u32 discriminant.
    c.to_u32().unwrap_or(0)
}

fn frame_id(f: MavFrame) -> u32 {
    f.to_u32().unwrap_or(0)
}

fn f32_json(v: f32) -> Value {
    if v.is_finite() {
        json!(v as f64)
    } else {
        Value::Null
    }
}

/// MAV_FRAME of a `.plan` / WPL item that these formats give numerically.
fn frame_from(id: u64, path: &Path, line: usize) -> Result<MavFrame, ExportError> {
    u32::try_from(id)
        .ok()
        .and_then(MavFrame::from_u32)
        .ok_or_else(|| parse_err(path, line, format!("unknown MAV_FRAME {id}")))
}

fn cmd_from(id: u64, path: &Path, line: usize) -> Result<MavCmd, ExportError> {
    u32::try_from(id)
        .ok()
        .and_then(MavCmd::from_u32)
        .ok_or_else(|| parse_err(path, line, format!("unknown MAV_CMD {id}")))
}

fn parse_err(path: &Path, line: usize, reason: String) -> ExportError {
    ExportError::Parse {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

fn xy_deg(it: &MissionItem) -> (f64, f64) {
    if it.is_global() {
        (frames::e7_to_deg(it.x), frames::e7_to_deg(it.y))
    } else {
        (f64::from(it.x), f64::from(it.y))
    }
}

/// The `.plan` document for `plan`.
pub fn plan_json(plan: &MissionPlan, fence: Option<&FencePlan>) -> Value {
    let skip = usize::from(plan.flavour == Flavour::ArduPilot);
    let items: Vec<Value> = plan
        .items
        .iter()
        .skip(skip)
        .enumerate()
        .map(|(i, it)| {
            let (lat, lon) = xy_deg(it);
            let mut o = json!({
                "type": "SimpleItem",
                "command": cmd_id(it.command),
                "frame": frame_id(it.frame),
                "params": [
                    f32_json(it.params[0]), f32_json(it.params[1]),
                    f32_json(it.params[2]), f32_json(it.params[3]),
                    lat, lon, f32_json(it.z),
                ],
                "autoContinue": it.autocontinue,
                "doJumpId": i + 1,
            });
            if it.is_global() {
                o["Altitude"] = f32_json(it.z);
                o["AltitudeMode"] = json!(if it.frame == MavFrame::MAV_FRAME_GLOBAL {
                    2
                } else {
                    1
                });
                o["AMSLAltAboveTerrain"] = Value::Null;
            }
            o
        })
        .collect();
    let h = plan.home;
    json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "scanplan",
        "mission": {
            "version": 2,
            "firmwareType": plan.flavour.mav_autopilot(),
            "vehicleType": 2,
            "cruiseSpeed": plan.cruise_speed_m_s,
            "hoverSpeed": plan.cruise_speed_m_s,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [h.lat_deg, h.lon_deg, h.alt_amsl_m],
            "items": items,
        },
        "geoFence": fence_json(fence),
        "rallyPoints": {"version": 2, "points": []},
    })
}

/// QGroundControl's `geoFence` object of `fence`: polygons (runs of
/// FENCE_POLYGON_VERTEX items, param1 = vertex count) and circles (param1 =
/// radius), each with `inclusion`.
pub fn fence_json(fence: Option<&FencePlan>) -> Value {
    let (mut circles, mut polygons) = (Vec::new(), Vec::new());
    let items = fence.map_or(&[][..], |f| &f.items[..]);
    let mut i = 0;
    while i < items.len() {
        let it = &items[i];
        let (lat, lon) = (frames::e7_to_deg(it.x), frames::e7_to_deg(it.y));
        match it.command {
            MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
                let n = (it.params[0].max(1.0) as usize).min(items.len() - i);
                let vertices: Vec<Value> = items[i..i + n]
                    .iter()
                    .map(|v| json!([frames::e7_to_deg(v.x), frames::e7_to_deg(v.y)]))
                    .collect();
                polygons.push(json!({
                    "inclusion": it.command == MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    "polygon": vertices,
                    "version": 1,
                }));
                i += n;
                continue;
            }
            MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
            | MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => {
                circles.push(json!({
                    "circle": {"center": [lat, lon], "radius": f32_json(it.params[0])},
                    "inclusion": it.command == MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                    "version": 1,
                }));
            }
            _ => {}
        }
        i += 1;
    }
    json!({"version": 2, "circles": circles, "polygons": polygons})
}

/// Writes `plan` (and its `fence`) as a QGroundControl `.plan` file.
pub fn write_plan(
    path: &Path,
    plan: &MissionPlan,
    fence: Option<&FencePlan>,
) -> Result<(), ExportError> {
    let text = serde_json::to_string_pretty(&plan_json(plan, fence)).map_err(|e| {
        crate::output::OutputError::Serialise {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    Ok(write_atomic(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?)
}

/// A mission read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadMission {
    /// Firmware the file is for (`.plan` firmwareType; WPL files are ArduPilot's).
    pub flavour: Flavour,
    /// Items in upload order (ArduPilot: home first).
    pub items: Vec<MissionItem>,
}

/// Reads a `.plan` document (`path` names it in errors). SimpleItems only.
pub fn read_plan(text: &str, path: &Path) -> Result<ReadMission, ExportError> {
    let v: Value = serde_json::from_str(text)
        .map_err(|e| parse_err(path, e.line(), format!("not JSON: {e}")))?;
    if v["fileType"] != "Plan" {
        return Err(parse_err(path, 0, "fileType is not \"Plan\"".into()));
    }
    let m = &v["mission"];
    let flavour = match m["firmwareType"].as_u64() {
        Some(3) => Flavour::ArduPilot,
        Some(12) | Some(0) => Flavour::Px4,
        other => {
            return Err(parse_err(
                path,
                0,
                format!("mission.firmwareType {other:?}: expected 12 (PX4) or 3 (ArduPilot)"),
            ))
        }
    };
    let mut items = Vec::new();
    if flavour == Flavour::ArduPilot {
        let h = m["plannedHomePosition"]
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| {
                parse_err(
                    path,
                    0,
                    "mission.plannedHomePosition is not [lat, lon, alt]".into(),
                )
            })?;
        let f = |i: usize| h[i].as_f64().unwrap_or(f64::NAN);
        items.push(MissionItem {
            frame: MavFrame::MAV_FRAME_GLOBAL,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            params: [0.0; 4],
            x: frames::deg_to_e7(f(0)),
            y: frames::deg_to_e7(f(1)),
            z: f(2) as f32,
            autocontinue: true,
        });
    }
    let list = m["items"]
        .as_array()
        .ok_or_else(|| parse_err(path, 0, "mission.items is not an array".into()))?;
    for (i, it) in list.iter().enumerate() {
        let field = |name: &str| format!("mission.items[{i}].{name}");
        if it["type"] != "SimpleItem" {
            return Err(parse_err(
                path,
                0,
                format!(
                    "{}: only SimpleItem is supported, got {}",
                    field("type"),
                    it["type"]
                ),
            ));
        }
        let id = |name: &str| {
            it[name]
                .as_u64()
                .ok_or_else(|| parse_err(path, 0, format!("{} missing", field(name))))
        };
        let command = cmd_from(id("command")?, path, 0)?;
        let frame = frame_from(id("frame")?, path, 0)?;
        let p = it["params"]
            .as_array()
            .filter(|a| a.len() == 7)
            .ok_or_else(|| parse_err(path, 0, format!("{} is not 7 numbers", field("params"))))?;
        let pf = |k: usize| p[k].as_f64().map_or(f32::NAN, |x| x as f32);
        let mut item = MissionItem {
            frame,
            command,
            params: [pf(0), pf(1), pf(2), pf(3)],
            x: 0,
            y: 0,
            z: pf(6),
            autocontinue: it["autoContinue"].as_bool().unwrap_or(true),
        };
        set_xy(
            &mut item,
            p[4].as_f64().unwrap_or(0.0),
            p[5].as_f64().unwrap_or(0.0),
        );
        items.push(item);
    }
    Ok(ReadMission { flavour, items })
}

/// x, y of a read item: latitude, longitude (degrees) in a global frame, else
/// the file's numbers rounded.
fn set_xy(item: &mut MissionItem, a: f64, b: f64) {
    if item.is_global() {
        item.x = frames::deg_to_e7(a);
        item.y = frames::deg_to_e7(b);
    } else {
        item.x = a.round() as i32;
        item.y = b.round() as i32;
    }
}

fn wpl_num(v: f32) -> String {
    if v.is_nan() {
        "nan".into()
    } else {
        format!("{:.8}", f64::from(v))
    }
}

/// The `QGC WPL 110` text for `plan`. PX4 plans get a home line 0 (the format
/// always starts with home); ArduPilot plans already have it.
pub fn wpl_text(plan: &MissionPlan) -> String {
    let mut items = plan.items.clone();
    if plan.flavour == Flavour::Px4 {
        items.insert(0, MissionItem::home(&plan.home));
    }
    let mut s = String::from("QGC WPL 110\n");
    for (i, it) in items.iter().enumerate() {
        let (lat, lon) = xy_deg(it);
        let _ = writeln!(
            s,
            "{i}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{lat:.8}\t{lon:.8}\t{}\t{}",
            u8::from(i == 0),
            frame_id(it.frame),
            cmd_id(it.command),
            wpl_num(it.params[0]),
            wpl_num(it.params[1]),
            wpl_num(it.params[2]),
            wpl_num(it.params[3]),
            wpl_num(it.z),
            u8::from(it.autocontinue),
        );
    }
    s
}

/// Writes `plan` as a `QGC WPL 110` file.
pub fn write_wpl(path: &Path, plan: &MissionPlan) -> Result<(), ExportError> {
    let text = wpl_text(plan);
    Ok(write_atomic(path, |w| w.write_all(text.as_bytes()))?)
}

/// Reads `QGC WPL 110` text (home included as item 0).
pub fn read_wpl(text: &str, path: &Path) -> Result<ReadMission, ExportError> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim() == "QGC WPL 110" => {}
        other => {
            return Err(parse_err(
                path,
                1,
                format!(
                    "expected header \"QGC WPL 110\", got {:?}",
                    other.map(|o| o.1)
                ),
            ))
        }
    }
    let mut items = Vec::new();
    for (n, line) in lines {
        let ln = n + 1;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split('\t').map(str::trim).collect();
        if f.len() != 12 {
            return Err(parse_err(
                path,
                ln,
                format!("{} tab-separated fields, expected 12", f.len()),
            ));
        }
        let num = |k: usize, name: &str| -> Result<f64, ExportError> {
            f[k].parse::<f64>()
                .map_err(|_| parse_err(path, ln, format!("{name} {:?} is not a number", f[k])))
        };
        let seq = num(0, "seq")?;
        if seq as usize != items.len() {
            return Err(parse_err(
                path,
                ln,
                format!("seq {seq}, expected {}", items.len()),
            ));
        }
        let frame = frame_from(num(2, "frame")? as u64, path, ln)?;
        let command = cmd_from(num(3, "command")? as u64, path, ln)?;
        let mut it = MissionItem {
            frame,
            command,
            params: [
                num(4, "param1")? as f32,
                num(5, "param2")? as f32,
                num(6, "param3")? as f32,
                num(7, "param4")? as f32,
            ],
            x: 0,
            y: 0,
            z: num(10, "alt")? as f32,
            autocontinue: num(11, "autocontinue")? != 0.0,
        };
        set_xy(&mut it, num(8, "lat")?, num(9, "lon")?);
        items.push(it);
    }
    Ok(ReadMission {
        flavour: Flavour::ArduPilot,
        items,
    })
}

/// The setpoint CSV: one row per setpoint (NED, SI units, WGS84), with the
/// view id in `capture_view` on the rows that carry a camera trigger.
pub fn setpoints_csv(stream: &SetpointStream, frame: &LocalFrame) -> String {
    let mut s = String::from(
        "t_s,x_ned_m,y_ned_m,z_ned_m,vx_ned_m_s,vy_ned_m_s,vz_ned_m_s,ax_ned_m_s2,ay_ned_m_s2,az_ned_m_s2,\
         yaw_ned_rad,yaw_rate_ned_rad_s,lat_deg,lon_deg,alt_amsl_m,alt_rel_m,gimbal_pitch_rad,gimbal_yaw_rad,capture_view\n",
    );
    let mut trig = stream.triggers.iter().peekable();
    for (k, sp) in stream.setpoints.iter().enumerate() {
        let mut views = Vec::new();
        while let Some(t) = trig.peek() {
            if t.setpoint_index == k {
                views.push(t.view_id.to_string());
                trig.next();
            } else {
                break;
            }
        }
        let (p, v, a) = (sp.position_ned_m, sp.velocity_ned_m_s, sp.accel_ned_m_s2);
        let _ = writeln!(
            s,
            "{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.8},{:.8},{:.3},{:.3},{:.5},{:.5},{}",
            sp.t_s, p.x, p.y, p.z, v.x, v.y, v.z, a.x, a.y, a.z,
            sp.yaw_ned_rad, sp.yaw_rate_ned_rad_s,
            sp.geo.lat_deg, sp.geo.lon_deg, sp.geo.alt_amsl_m,
            frame.altitude_m(&sp.geo, frames::AltitudeFrame::Relative),
            sp.gimbal_pitch_rad, sp.gimbal_yaw_rad,
            views.join(";"),
        );
    }
    s
}

/// Writes the setpoint CSV.
pub fn write_setpoints_csv(
    path: &Path,
    stream: &SetpointStream,
    frame: &LocalFrame,
) -> Result<(), ExportError> {
    let text = setpoints_csv(stream, frame);
    Ok(write_atomic(path, |w| w.write_all(text.as_bytes()))?)
}

fn lon_lat_alt(frame: &LocalFrame, p: &nalgebra::Point3<f64>) -> [f64; 3] {
    let g = frame.enu_to_geodetic(p);
    [g.lon_deg, g.lat_deg, g.alt_amsl_m]
}

/// GeoJSON FeatureCollection: the trajectory (LineString, `"kind":"trajectory"`),
/// the mission polyline (`"kind":"mission"`), and one Point per view; positions
/// `[lon, lat, alt AMSL]`.
pub fn geojson(traj: &SampledTrajectory, plan: &MissionPlan, frame: &LocalFrame) -> Value {
    let path: Vec<[f64; 3]> = traj
        .samples
        .iter()
        .map(|s| lon_lat_alt(frame, &s.position_enu_m))
        .collect();
    let wps: Vec<[f64; 3]> = plan
        .waypoints_enu_m
        .iter()
        .map(|p| lon_lat_alt(frame, p))
        .collect();
    let mut features = vec![
        json!({"type": "Feature", "properties": {"kind": "trajectory", "duration_s": traj.duration_s()},
               "geometry": {"type": "LineString", "coordinates": path}}),
        json!({"type": "Feature", "properties": {"kind": "mission", "max_deviation_m": plan.max_deviation_m},
               "geometry": {"type": "LineString", "coordinates": wps}}),
    ];
    for v in &traj.views {
        features.push(json!({"type": "Feature",
            "properties": {"kind": match v.kind {
                               crate::traj::CaptureKind::View => "view",
                               crate::traj::CaptureKind::InPassing => "in_passing",
                           }, "view_id": v.view_id, "t_s": v.t_s,
                           "look_at": lon_lat_alt(frame, &v.look_at_enu_m)},
            "geometry": {"type": "Point", "coordinates": lon_lat_alt(frame, &v.position_enu_m)}}));
    }
    json!({"type": "FeatureCollection", "features": features})
}

/// Writes the GeoJSON.
pub fn write_geojson(
    path: &Path,
    traj: &SampledTrajectory,
    plan: &MissionPlan,
    frame: &LocalFrame,
) -> Result<(), ExportError> {
    Ok(crate::output::write_json(
        path,
        &geojson(traj, plan, frame),
    )?)
}

/// KML document: trajectory and mission as absolute-altitude LineStrings, views as Points.
pub fn kml(traj: &SampledTrajectory, plan: &MissionPlan, frame: &LocalFrame) -> String {
    let coords = |pts: &mut dyn Iterator<Item = [f64; 3]>| {
        pts.map(|c| format!("{:.8},{:.8},{:.3}", c[0], c[1], c[2]))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let line = |name: &str, c: String| {
        format!(
            "<Placemark><name>{name}</name><LineString><altitudeMode>absolute</altitudeMode>\
             <coordinates>{c}</coordinates></LineString></Placemark>\n"
        )
    };
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document><name>scanplan</name>\n",
    );
    s += &line(
        "trajectory",
        coords(
            &mut traj
                .samples
                .iter()
                .map(|p| lon_lat_alt(frame, &p.position_enu_m)),
        ),
    );
    s += &line(
        "mission",
        coords(&mut plan.waypoints_enu_m.iter().map(|p| lon_lat_alt(frame, p))),
    );
    for v in &traj.views {
        let c = lon_lat_alt(frame, &v.position_enu_m);
        let _ = writeln!(
            s,
            "<Placemark><name>view {}</name><Point><altitudeMode>absolute</altitudeMode>\
             <coordinates>{:.8},{:.8},{:.3}</coordinates></Point></Placemark>",
            v.view_id, c[0], c[1], c[2]
        );
    }
    s += "</Document>\n</kml>\n";
    s
}

/// Writes the KML.
pub fn write_kml(
    path: &Path,
    traj: &SampledTrajectory,
    plan: &MissionPlan,
    frame: &LocalFrame,
) -> Result<(), ExportError> {
    let text = kml(traj, plan, frame);
    Ok(write_atomic(path, |w| w.write_all(text.as_bytes()))?)
}

/// Paths written by [`write_all`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExportFiles {
    /// QGroundControl plan.
    pub plan: std::path::PathBuf,
    /// QGC WPL 110 text.
    pub waypoints: std::path::PathBuf,
    /// Setpoint CSV.
    pub setpoints_csv: std::path::PathBuf,
    /// GeoJSON.
    pub geojson: std::path::PathBuf,
    /// KML.
    pub kml: std::path::PathBuf,
}

impl ExportFiles {
    /// The files of an export into `dir`.
    pub fn in_dir(dir: &Path) -> Self {
        Self {
            plan: dir.join("mission.plan"),
            waypoints: dir.join("mission.waypoints"),
            setpoints_csv: dir.join("setpoints.csv"),
            geojson: dir.join("flight.geojson"),
            kml: dir.join("flight.kml"),
        }
    }
}

/// Writes every export into `dir` (`mission.plan`, `mission.waypoints`,
/// `setpoints.csv`, `flight.geojson`, `flight.kml`).
pub fn write_all(
    dir: &Path,
    traj: &SampledTrajectory,
    plan: &MissionPlan,
    fence: Option<&FencePlan>,
    stream: &SetpointStream,
    frame: &LocalFrame,
) -> Result<ExportFiles, ExportError> {
    let f = ExportFiles::in_dir(dir);
    write_plan(&f.plan, plan, fence)?;
    write_wpl(&f.waypoints, plan)?;
    write_setpoints_csv(&f.setpoints_csv, stream, frame)?;
    write_geojson(&f.geojson, traj, plan, frame)?;
    write_kml(&f.kml, traj, plan, frame)?;
    Ok(f)
}
