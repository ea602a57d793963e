//! The safety gate (geofence, height above ground, keep-out clearance,
//! vehicle limits on the ≥ 100 Hz resampled trajectory) and the fence items
//! (golden values, pymavlink decoding, upload + verify through
//! `flight::upload` against the emulator).

use std::process::Command;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::{MavCmd, MavFrame, MavMessage, MavMissionType};
use nalgebra::{Point3, Vector3};
use scanplan::flight::{self, FlightError, Guard};
use scanplan::frames::{e7_to_deg, Geodetic};
use scanplan::link::{Link, LinkConfig};
use scanplan::mavlink_out::fence::build_fence;
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{Flavour, MissionConfig};
use scanplan::mission::{FenceAction, GeofenceSection, Inclusion, KeepOutFence, VehicleSection};
use scanplan::safety::{check, GroundGrid, SafetyContext, SafetyError, SafetyReport};
use scanplan::scene::keepout::{keep_out_zone, KeepOut, KeepOutKind};
use scanplan::traj::{SampledTrajectory, TrajectorySample};
use scanplan_sitl::Personality;

use crate::common::{assert_success, frame, frame_bytes, pymavlink, udpout, Emulator};

/// A box of points [lo, hi] (5 per side) as a keep-out with `margin_m`.
fn box_zone(id: usize, lo: [f64; 3], hi: [f64; 3], margin_m: f64) -> KeepOut {
    let mut pts = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                let f = |a: usize, d: usize| lo[d] + (hi[d] - lo[d]) * a as f64 / 4.0;
                pts.push(Point3::new(f(i, 0), f(j, 1), f(k, 2)));
            }
        }
    }
    keep_out_zone(&pts, id, KeepOutKind::Obstacle, margin_m).unwrap()
}

/// Default context: circle of 100 m, flat ground z = 0, 120 m ceiling, one
/// 6 m × 6 m × 12 m target at the origin (2 m margin), default vehicle.
fn ctx() -> SafetyContext {
    let mut c = SafetyContext::new(
        &GeofenceSection::default(),
        &VehicleSection::default(),
        None,
    );
    c.keep_outs = vec![box_zone(0, [-3.0, -3.0, 0.0], [3.0, 3.0, 12.0], 2.0)];
    c
}

/// Straight flight along +x at y = 0, z = 10 m from x = x0 with speed v0 and
/// acceleration a, sampled every `dt_s`.
fn line(x0: f64, v0: f64, a: f64, duration_s: f64, dt_s: f64) -> SampledTrajectory {
    let n = (duration_s / dt_s).round() as usize;
    let samples = (0..=n)
        .map(|k| {
            let t = k as f64 * dt_s;
            TrajectorySample {
                t_s: t,
                position_enu_m: Point3::new(x0 + v0 * t + 0.5 * a * t * t, 0.0, 10.0),
                velocity_enu_m_s: Vector3::new(v0 + a * t, 0.0, 0.0),
                accel_enu_m_s2: Vector3::new(a, 0.0, 0.0),
                attitude_wxyz: [1.0, 0.0, 0.0, 0.0],
                yaw_enu_rad: 0.0,
                yaw_rate_rad_s: 0.0,
                thrust_n: 1.5 * 9.81,
                camera_pitch_rad: 0.0,
            }
        })
        .collect();
    SampledTrajectory {
        samples,
        views: vec![],
    }
}

fn refused(traj: &SampledTrajectory, c: &SafetyContext) -> SafetyReport {
    match check(traj, c) {
        Err(SafetyError::Refused { report }) => report,
        other => panic!("expected a refusal, got {other:?}"),
    }
}

fn failed<'a>(r: &'a SafetyReport, name: &str) -> &'a scanplan::safety::Check {
    r.failures()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("{name} did not fail:\n{r}"))
}

#[test]
fn a_good_orbit_passes_every_check() {
    let r = check(&orbit(20.0, 10.0, 60.0, 8), &ctx()).expect("passes");
    assert!(r.passed());
    // 60 s at 100 Hz, both ends.
    assert!(r.instants >= 6001, "{}", r.instants);
    let names: Vec<&str> = r.checks.iter().map(|c| c.name).collect();
    assert_eq!(
        names,
        ["geofence", "max_agl", "keep_out", "speed", "tilt", "thrust", "yaw_rate"]
    );
    let keep = &r.checks[2];
    // Orbit radius 20 m, box half-width 3 m: the face-plane bound is least
    // on the diagonal, 20 cos 45° − 3 = 11.14 m (the corner is 15.8 m away).
    assert!((keep.worst - 11.142).abs() < 0.01, "{keep}");
    assert!((keep.t_s - 7.5).abs() < 0.02, "{keep}");
    let speed = &r.checks[3];
    let v = 2.0 * std::f64::consts::PI * 20.0 / 60.0;
    assert!((speed.worst - v).abs() < 0.01, "{speed}");
}

#[test]
fn through_a_keep_out_is_refused_naming_the_check_and_time() {
    let mut c = ctx();
    // An obstacle across the orbit at (0, 20): the orbit is there at t = 15 s.
    c.keep_outs
        .push(box_zone(4, [-2.0, 18.0, 0.0], [2.0, 22.0, 15.0], 2.0));
    let r = refused(&orbit(20.0, 10.0, 60.0, 0), &c);
    let k = failed(&r, "keep_out");
    assert!(k.worst < 0.0, "inside the hull: {k}");
    assert!((k.t_s - 15.0).abs() < 0.5, "{k}");
    assert!(k.detail.contains("cluster 4"), "{k}");
    let msg = SafetyError::Refused { report: r.clone() }.to_string();
    assert!(
        msg.contains("keep_out FAILED") && msg.contains("t = 15."),
        "{msg}"
    );
    // Only the keep-out failed.
    assert_eq!(r.failures().count(), 1, "{r}");
}

#[test]
fn a_thin_keep_out_between_samples_is_caught_by_resampling() {
    let mut c = ctx();
    c.keep_outs = vec![box_zone(1, [11.4, -1.0, 0.0], [11.6, 1.0, 20.0], 0.0)];
    c.min_keep_out_clearance_m = 0.0;
    // 2 m/s, samples every 0.5 s at x = 10, 11, 12: none inside the 0.2 m slab.
    let traj = line(10.0, 2.0, 0.0, 5.0, 0.5);
    for s in &traj.samples {
        assert!(!c.keep_outs[0].contains(&s.position_enu_m));
    }
    let r = refused(&traj, &c);
    let k = failed(&r, "keep_out");
    assert!((k.t_s - 0.75).abs() < 0.03, "{k}");
}

#[test]
fn too_high_above_a_valley_is_refused_where_the_ground_drops() {
    let mut c = ctx();
    c.keep_outs.clear();
    // Ground at z = 0 east of x = 0 and z = −30 west of it (a quarry).
    let mut ground = Vec::new();
    for i in -50..=50 {
        for j in -50..=50 {
            let (x, y) = (i as f64, j as f64);
            ground.push(Point3::new(x, y, if x < 0.0 { -30.0 } else { 0.0 }));
        }
    }
    c.ground = GroundGrid::from_points(&ground, 2.0).unwrap();
    // 100 m above z = 0: fine over the east half, 130 m AGL over the west.
    let r = refused(&orbit(20.0, 100.0, 60.0, 0), &c);
    let h = failed(&r, "max_agl");
    assert!((h.worst - 130.0).abs() < 1e-6, "{h}");
    assert!(h.position_enu_m[0] < 0.0, "{h}");
    assert!(h.t_s > 14.0 && h.t_s < 46.0, "{h}");
    assert_eq!(r.failures().count(), 1, "{r}");
    // The same orbit over flat ground passes.
    c.ground = GroundGrid::flat(0.0);
    check(&orbit(20.0, 100.0, 60.0, 0), &c).unwrap();
}

#[test]
fn outside_the_fence_is_refused_at_the_farthest_point() {
    let mut c = ctx();
    c.inclusion = Inclusion::Polygon(vec![
        [-30.0, -30.0],
        [30.0, -30.0],
        [30.0, 15.0],
        [-30.0, 15.0],
    ]);
    let r = refused(&orbit(20.0, 10.0, 60.0, 0), &c);
    let g = failed(&r, "geofence");
    // Farthest out at (0, 20), t = 15 s, 5 m beyond the edge y = 15.
    assert!((g.worst + 5.0).abs() < 0.01, "{g}");
    assert!((g.t_s - 15.0).abs() < 0.05, "{g}");
    assert_eq!(r.failures().count(), 1, "{r}");
}

#[test]
fn too_fast_is_refused_at_the_fastest_instant() {
    let mut c = ctx();
    c.inclusion = Inclusion::Circle {
        centre_enu_m: [0.0, 0.0],
        radius_m: 200.0,
    };
    // From rest at 0.5 m/s² along y = 0 starting 20 m east of the target:
    // 10 m/s after 20 s, twice the 5 m/s limit.
    let r = refused(&line(20.0, 0.0, 0.5, 20.0, 0.5), &c);
    let s = failed(&r, "speed");
    assert!(
        (s.worst - 10.0).abs() < 1e-6 && (s.t_s - 20.0).abs() < 1e-9,
        "{s}"
    );
    assert!((s.limit - 5.25).abs() < 1e-9, "{s}");
    assert_eq!(r.failures().count(), 1, "{r}");
    // Within the 5 % tolerance: 5.2 m/s at the end passes.
    check(&line(20.0, 0.0, 0.26, 20.0, 0.5), &c).unwrap();
}

#[test]
fn a_flight_below_the_highest_ground_breaks_min_agl() {
    // Without a scene's ground there is no min_agl check.
    let r = check(&line(20.0, 1.0, 0.0, 5.0, 0.5), &ctx()).expect("passes");
    assert!(r.checks.iter().all(|c| c.name != "min_agl"), "{r}");
    // The line flies at z = 10 m; ground whose highest point is 9.5 m passes,
    // 10.5 m (the vehicle 0.5 m into it) is refused, named and placed.
    let mut c = ctx();
    c.ground_top = Some(GroundGrid::flat(9.5));
    let r = check(&line(20.0, 1.0, 0.0, 5.0, 0.5), &c).expect("passes");
    let above = r
        .checks
        .iter()
        .find(|c| c.name == "min_agl")
        .expect("checked");
    assert!((above.worst - 0.5).abs() < 1e-9, "{above}");
    c.ground_top = Some(GroundGrid::flat(10.5));
    let r = refused(&line(20.0, 1.0, 0.0, 5.0, 0.5), &c);
    let below = failed(&r, "min_agl");
    assert!((below.worst + 0.5).abs() < 1e-9, "{below}");
    assert!(below.to_string().contains("ground at 10.50 m"), "{below}");
}

#[test]
fn a_tight_fast_turn_breaks_tilt_and_a_yaw_flip_breaks_yaw_rate() {
    let c = ctx();
    // r = 10 m in 6 s: v = 10.5 m/s, a = 11 m/s² → 48° tilt, thrust 22 N.
    let r = refused(&orbit(10.0, 10.0, 6.0, 0), &c);
    failed(&r, "tilt");
    failed(&r, "speed");
    // A 180° heading change within one 0.5 s sample interval: 6.3 rad/s.
    let mut t = line(20.0, 1.0, 0.0, 5.0, 0.5);
    for s in t.samples.iter_mut().skip(5) {
        s.yaw_enu_rad = std::f64::consts::PI - 1e-3;
    }
    let r = refused(&t, &c);
    let y = failed(&r, "yaw_rate");
    assert!(y.t_s > 2.0 && y.t_s <= 2.5, "{y}");
}

#[test]
fn bad_trajectories_and_contexts_are_typed_errors() {
    let mut t = line(20.0, 1.0, 0.0, 2.0, 0.5);
    t.samples[2].position_enu_m.x = f64::NAN;
    assert!(matches!(check(&t, &ctx()), Err(SafetyError::Trajectory(_))));
    let mut c = ctx();
    c.rate_hz = 50.0;
    let e = check(&line(20.0, 1.0, 0.0, 2.0, 0.5), &c).unwrap_err();
    assert!(e.to_string().contains("rate_hz"), "{e}");
}

// ----- fence items ---------------------------------------------------------------------

#[test]
fn fence_items_golden_values() {
    let fr = frame();
    let square = Inclusion::Polygon(vec![
        [-50.0, -50.0],
        [50.0, -50.0],
        [50.0, 50.0],
        [-50.0, 50.0],
    ]);
    let zones = vec![
        box_zone(0, [-3.0, -3.0, 0.0], [3.0, 3.0, 12.0], 2.0),
        box_zone(5, [20.0, 30.0, 0.0], [24.0, 32.0, 6.0], 1.0),
    ];
    let f = build_fence(
        &square,
        &zones,
        KeepOutFence::Polygon,
        FenceAction::Rtl,
        &fr,
        Some(&orbit(10.0, 15.0, 30.0, 0)),
    )
    .unwrap();
    // 4 inclusion vertices + 4 + 4 exclusion vertices.
    assert_eq!(f.items.len(), 12);
    assert_eq!(f.exclusions, 2);
    let it = &f.items[0];
    assert_eq!(
        it.command,
        MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    );
    assert_eq!(it.frame, MavFrame::MAV_FRAME_GLOBAL);
    assert_eq!(it.params[0], 4.0);
    // (−50, −50) m from (47.655, −122.308): 449.7 µdeg south, 665.5 µdeg west.
    let g = fr.enu_to_geodetic(&Point3::new(-50.0, -50.0, 0.0));
    assert_eq!(
        (it.x, it.y),
        (
            scanplan::frames::deg_to_e7(g.lat_deg),
            scanplan::frames::deg_to_e7(g.lon_deg)
        )
    );
    assert!(
        (e7_to_deg(it.x) - (47.655 - 0.000_449_7)).abs() < 2e-7,
        "{}",
        it.x
    );
    assert!(
        (e7_to_deg(it.y) - (-122.308 - 0.000_665_5)).abs() < 3e-7,
        "{}",
        it.y
    );
    // The second exclusion is the (20..24) × (30..32) footprint, counter-clockwise from (20, 30).
    let ex: Vec<_> = f.items[8..]
        .iter()
        .map(|i| {
            fr.geodetic_to_enu(&Geodetic {
                lat_deg: e7_to_deg(i.x),
                lon_deg: e7_to_deg(i.y),
                alt_amsl_m: 30.0,
            })
        })
        .collect();
    for (p, want) in ex
        .iter()
        .zip([[20.0, 30.0], [24.0, 30.0], [24.0, 32.0], [20.0, 32.0]])
    {
        assert!(
            (p.x - want[0]).abs() < 0.02 && (p.y - want[1]).abs() < 0.02,
            "{p} vs {want:?}"
        );
    }
    assert!(f.items[4..].iter().all(|i| i.command
        == MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        && i.params[0] == 4.0));

    // Circles: the inclusion circle about home and the cylinders' circles.
    let circle = Inclusion::Circle {
        centre_enu_m: [0.0, 0.0],
        radius_m: 80.0,
    };
    let f = build_fence(
        &circle,
        &zones,
        KeepOutFence::Circle,
        FenceAction::Hold,
        &fr,
        None,
    )
    .unwrap();
    assert_eq!(f.items.len(), 3);
    // The inclusion circle last (PX4 misreads polygons after a circle).
    assert_eq!(
        f.items[2].command,
        MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
    );
    assert_eq!(f.items[2].params[0], 80.0);
    assert_eq!((f.items[2].x, f.items[2].y), (476_550_000, -1_223_080_000));
    assert_eq!(
        f.items[1].command,
        MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    );
    // Smallest circle around a 4 × 2 m footprint, plus the 1 m margin.
    assert!(
        (f.items[1].params[0] - (5f32.sqrt() + 1.0)).abs() < 1e-4,
        "{}",
        f.items[1].params[0]
    );
}

#[test]
fn an_overflown_keep_out_gets_no_exclusion() {
    // The orbit of radius 10 m passes over a low wall at (10, 0).
    let wall = box_zone(3, [9.0, -1.0, 0.0], [11.0, 1.0, 2.0], 1.0);
    let circle = Inclusion::Circle {
        centre_enu_m: [0.0, 0.0],
        radius_m: 80.0,
    };
    let f = build_fence(
        &circle,
        &[wall],
        KeepOutFence::Polygon,
        FenceAction::Rtl,
        &frame(),
        Some(&orbit(10.0, 15.0, 30.0, 0)),
    )
    .unwrap();
    assert_eq!(f.items.len(), 1);
    assert_eq!(f.overflown_keep_outs, vec![3]);
}

#[test]
fn fence_items_decode_identically_in_pymavlink() {
    if !pymavlink() {
        return;
    }
    let zones = vec![box_zone(5, [20.0, 30.0, 0.0], [24.0, 32.0, 6.0], 1.0)];
    let square = Inclusion::Polygon(vec![
        [-50.0, -50.0],
        [50.0, -50.0],
        [50.0, 50.0],
        [-50.0, 50.0],
    ]);
    let mut items = Vec::new();
    for mode in [KeepOutFence::Polygon, KeepOutFence::Circle] {
        let f = build_fence(&square, &zones, mode, FenceAction::Rtl, &frame(), None).unwrap();
        items.extend(f.to_mavlink((1, 1)));
    }
    let hex: Vec<String> = items
        .iter()
        .map(|m| {
            frame_bytes(&MavMessage::MISSION_ITEM_INT(m.clone()))
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect()
        })
        .collect();
    let py = r#"
import sys, json, os
os.environ['MAVLINK20'] = '1'
from pymavlink.dialects.v20 import common as m
mav = m.MAVLink(None)
out = []
for h in sys.stdin.read().split():
    msgs = mav.parse_buffer(bytes.fromhex(h))
    assert len(msgs) == 1, msgs
    x = msgs[0]
    out.append([x.get_type(), x.seq, x.command, x.frame, x.mission_type, x.param1, x.x, x.y, x.z])
print(json.dumps(out))
"#;
    let mut child = Command::new("python3")
        .args(["-c", py])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(hex.join("\n").as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_success(&out);
    let got: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(got.len(), items.len());
    for (g, m) in got.iter().zip(&items) {
        assert_eq!(g[0], "MISSION_ITEM_INT");
        assert_eq!(g[1], m.seq);
        assert_eq!(g[2], m.command as u32);
        assert_eq!(g[3], m.frame as u32);
        assert_eq!(g[4], 1, "mission_type FENCE");
        assert_eq!(g[5].as_f64().unwrap() as f32, m.param1);
        assert_eq!(g[6], m.x);
        assert_eq!(g[7], m.y);
        assert_eq!(g[8].as_f64().unwrap() as f32, m.z);
    }
    // The commands pymavlink saw are the fence commands.
    let cmds: Vec<u64> = got.iter().map(|g| g[2].as_u64().unwrap()).collect();
    assert_eq!(&cmds[..4], &[5001; 4]); // POLYGON_VERTEX_INCLUSION
    assert_eq!(&cmds[4..8], &[5002; 4]); // POLYGON_VERTEX_EXCLUSION
    assert_eq!(&cmds[12..], &[5004]); // CIRCLE_EXCLUSION
}

#[test]
fn flight_upload_gates_then_uploads_mission_and_fence() {
    for p in [Personality::Px4, Personality::ArduPilot] {
        let v = Emulator::new(p);
        let traj = orbit(20.0, 10.0, 60.0, 4);
        let guard = Guard {
            safety: ctx(),
            fence: Some((KeepOutFence::Polygon, FenceAction::Rtl)),
            home_enu_m: nalgebra::Point3::origin(),
            home_tolerance_m: None,
        };
        let addr = udpout(v.port);
        let (mut link, plan, s) = flight::upload(
            &addr,
            LinkConfig::default(),
            None,
            Duration::from_secs(5),
            &traj,
            frame(),
            &MissionConfig::new(Flavour::Px4),
            &guard,
        )
        .expect("upload");
        // Circle inclusion + the target's footprint (4 vertices).
        assert_eq!(s.fence_items, 5, "{p:?}");
        assert!(s.safety.passed());
        let fence = link
            .download(MavMissionType::MAV_MISSION_TYPE_FENCE)
            .unwrap();
        assert_eq!(fence.len(), 5);
        let last = fence.len() - 1;
        assert_eq!(
            fence[last].command,
            MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
        );
        assert_eq!(fence[last].params[0] as f64, 100.0);
        assert_eq!(
            link.download(MavMissionType::MAV_MISSION_TYPE_MISSION)
                .unwrap()
                .len(),
            plan.items.len()
        );
    }
}

#[test]
fn a_refused_plan_never_reaches_the_vehicle() {
    let v = Emulator::new(Personality::Px4);
    let mut c = ctx();
    c.keep_outs
        .push(box_zone(4, [-2.0, 18.0, 0.0], [2.0, 22.0, 15.0], 2.0));
    let guard = Guard {
        safety: c,
        fence: None,
        home_enu_m: nalgebra::Point3::origin(),
        home_tolerance_m: None,
    };
    let addr = udpout(v.port);
    let e = flight::upload(
        &addr,
        LinkConfig::default(),
        None,
        Duration::from_secs(5),
        &orbit(20.0, 10.0, 60.0, 4),
        frame(),
        &MissionConfig::new(Flavour::Px4),
        &guard,
    )
    .err()
    .expect("refused");
    assert!(
        matches!(e, FlightError::Safety(SafetyError::Refused { .. })),
        "{e}"
    );
    // The vehicle still has no mission.
    let mut link = Link::connect(&addr).unwrap();
    link.discover(None, Duration::from_secs(5)).unwrap();
    assert!(link
        .download(MavMissionType::MAV_MISSION_TYPE_MISSION)
        .unwrap()
        .is_empty());
}
