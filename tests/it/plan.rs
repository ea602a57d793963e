//! The planning pipeline end to end: the built-in mission planned once per
//! test binary, its CSV round trip and report; the CLI `plan`, a refused plan
//! and a bad trajectory CSV.

use std::path::Path;
use std::sync::OnceLock;

use scanplan::mission::Mission;
use scanplan::plan::{self, PlanOutcome, PlanReport};
use scanplan::traj::{csv, CaptureKind};

use crate::common::{builtin_toml_with, export_rebuilds_the_mission, plan_cli, scanplan};

pub fn builtin() -> &'static PlanOutcome {
    static PLAN: OnceLock<PlanOutcome> = OnceLock::new();
    PLAN.get_or_init(
        || match plan::run(&Mission::builtin(), &plan::PlanOptions::default()) {
            Ok(o) => o,
            Err(e) => panic!("{e}"),
        },
    )
}

#[test]
fn builtin_plan_converges_verifies_and_round_trips() {
    let o = builtin();
    assert_eq!(o.kind(), plan::PlanKind::Scvx);
    let t = o.trajectory.as_ref().expect("the SCvx trajectory");
    assert!(t.converged, "{} iterations", t.iterations());
    for v in &t.report.constraints {
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
    assert!(t.report.samples as f64 >= 100.0 * t.report.final_time_s);
    // every selected view is a camera event, once, in flight order; detours
    // are not; the images in passing follow with ids n, n + 1, …
    let n = o.views.selected.len();
    assert!(n >= 3, "{n} views");
    let m = o.in_passing_poses.len();
    assert_eq!(o.sampled.views.len(), n + m);
    assert_eq!(o.in_passing.images, m);
    let mut ids: Vec<usize> = o.sampled.views.iter().map(|v| v.view_id).collect();
    assert!(o.sampled.views.windows(2).all(|w| w[0].t_s < w[1].t_s));
    ids.sort();
    assert_eq!(ids, (0..n + m).collect::<Vec<_>>());
    for ev in &o.sampled.views {
        assert_eq!(ev.kind == CaptureKind::View, ev.view_id < n, "{ev:?}");
        if ev.view_id < n {
            let want = o.views.planned[ev.view_id].position_m;
            assert!((ev.position_enu_m - want).norm() <= o.problem.view_tolerance_m + 0.01);
        }
    }
    assert_eq!(o.image_poses().len(), n + m);
    // the start is clear of every keep-out
    assert!(o
        .problem
        .keep_outs
        .iter()
        .all(|e| !e.contains(&o.problem.start_m)));

    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.csv");
    let meta = csv::CsvMeta {
        origin: None,
        home_enu_m: Some(o.home_enu_m),
    };
    csv::write(&p, &o.sampled, Some(t), &meta).unwrap();
    let back = csv::read(&p).unwrap();
    assert_eq!(back.trajectory, o.sampled, "CSV round trip");
    assert_eq!(back.meta.home_enu_m, Some(o.home_enu_m));
    assert_eq!(back.nodes, t.states.len());
    // the ω column is the optimiser's body rate at the sample times
    let text = std::fs::read_to_string(&p).unwrap();
    let row = text
        .lines()
        .find(|l| l.starts_with("node,5,"))
        .expect("node row 5");
    let f: Vec<&str> = row.split(',').collect();
    let om: f64 = f[16].parse().unwrap();
    assert_eq!(om, t.states[5][10]);

    // plan.json carries the figures of the thesis' Table 5.2 and the iterations
    let mission = Mission::builtin();
    let files = plan::write(
        o,
        &mission,
        dir.path(),
        &scanplan::mavlink_out::MissionConfig::new(scanplan::mavlink_out::Flavour::Px4),
        &scanplan::mavlink_out::SetpointConfig::default(),
    )
    .unwrap();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files.plan_json).unwrap()).unwrap();
    for k in ["time_s", "distance_m", "energy_n2_s", "views", "coverage"] {
        assert!(j["flight"][k].is_number(), "flight.{k}: {}", j["flight"]);
    }
    assert_eq!(j["flight"]["views"].as_u64(), Some(n as u64));
    assert_eq!(j["iterations"].as_array().unwrap().len(), t.iterations());
    assert_eq!(j["kind"], "scvx");
    assert!(j["fallback"].is_null());
    assert!(j["iterations"][0]["virtual_control_l1"].is_number());
    assert!(j["verification"]
        .as_array()
        .unwrap()
        .iter()
        .any(|v| v["constraint"] == "line_of_sight" && v["ok"] == true));
    for k in ["scene_s", "views_s", "cover_s", "trajectory_s", "total_s"] {
        assert!(j["times"][k].as_f64().unwrap() >= 0.0, "times.{k}");
    }
    // the MAVLink exports fly the planned trajectory: home is the take-off point
    let plan_text = std::fs::read_to_string(&files.exports.plan).unwrap();
    let qgc: serde_json::Value = serde_json::from_str(&plan_text).unwrap();
    let home = &qgc["mission"]["plannedHomePosition"];
    let rep = PlanReport::of(o, &mission);
    assert!((home[0].as_f64().unwrap() - rep.home.lat_deg).abs() < 1e-7);
    assert!((home[1].as_f64().unwrap() - rep.home.lon_deg).abs() < 1e-7);
    let back = csv::read(&files.trajectory_csv).unwrap();
    assert_eq!(back.trajectory, o.sampled);
}

#[test]
fn cli_plan_writes_the_outputs_and_export_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan");
    let r = scanplan()
        .args(["plan", "missions/builtin.toml", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in [
        "trajectory.csv",
        "plan.json",
        "mission.plan",
        "mission.waypoints",
        "setpoints.csv",
        "flight.geojson",
        "flight.kml",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    export_rebuilds_the_mission(&out, &dir.path().join("export"));
}

/// `scanplan plan` on `mission_text` (written to `dir/mission.toml`, outputs
/// to `dir/out`): expects exit 2 and gives its stderr.
fn plan_refused(dir: &Path, mission_text: &str) -> String {
    let (r, _, err) = plan_cli(dir, mission_text, &[]);
    assert_eq!(r.status.code(), Some(2), "{err}");
    err
}

/// (Refusals of the trajectory stage, and the fallback: `refusal.rs`.)
#[test]
fn bad_vehicle_is_refused_before_planning_and_writes_no_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // thrust below hover: refused before planning, naming the field
    let err = plan_refused(
        dir.path(),
        &builtin_toml_with("[vehicle]\nthrust_max_n = 10.0"),
    );
    assert!(
        err.contains("thrust_max_n") && err.contains("hover"),
        "{err}"
    );
    assert!(!out.join("trajectory.csv").exists());
}

#[test]
fn bad_trajectory_csv_is_refused_naming_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.csv");
    let o = builtin();
    csv::write(&p, &o.sampled, None, &csv::CsvMeta::default()).unwrap();
    let back = csv::read(&p).unwrap();
    assert_eq!(
        back.trajectory, o.sampled,
        "round trip without the optimiser's nodes"
    );
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // line 5 (1-based): the 3rd sample; column 5 is r_n_m
    let mut f: Vec<String> = lines[4].split(',').map(String::from).collect();
    f[4] = "north".into();
    lines[4] = f.join(",");
    std::fs::write(&p, lines.join("\n")).unwrap();
    match csv::read(&p) {
        Err(csv::CsvError::Parse {
            line, column, name, ..
        }) => {
            assert_eq!((line, column, name.as_str()), (5, 5, "r_n_m"));
        }
        other => panic!("{other:?}"),
    }
    let out = dir.path().join("export");
    let r = scanplan()
        .args(["export", "--trajectory"])
        .arg(&p)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("line 5") && err.contains("r_n_m"), "{err}");
    assert!(!out.exists(), "no output");
    // time going backwards
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[6].split(',').map(String::from).collect();
    f[2] = "0".into();
    lines[6] = f.join(",");
    std::fs::write(&p, lines.join("\n")).unwrap();
    let e = csv::read(&p).unwrap_err().to_string();
    assert!(e.contains("line 7") && e.contains("t_s"), "{e}");
}

/// Images in passing (`plan::captures`): recomputed independently with the
/// visibility model, they add the coverage the plan says, keep the camera's
/// trigger interval, look along the body camera axis of their sample, and
/// become pass-through capture waypoints (no hold) in the mission.
#[test]
fn images_in_passing_fill_coverage_gaps_without_holds() {
    use scanplan::mavlink_out::{build_mission, Flavour, MissionConfig};
    use scanplan::plan::captures::{self, InPassingSettings};
    let o = builtin();
    let mission = Mission::builtin();
    let n = o.views.planned.len();
    let ip = &o.in_passing;
    assert!(ip.images > 0, "{ip:?}");
    assert!(ip.covered_with_in_passing > ip.covered_by_views, "{ip:?}");

    // independent count: every image pose through the visibility model
    let scene =
        scanplan::scene::pipeline::process_section(&mission.scene, &mission.base_dir).unwrap();
    let model = scanplan::views::visibility_model(&scene, &o.views.plan);
    let a = &o.views.plan.viewability;
    let reached = captures::reached_view_poses(o.trajectory.as_ref().expect("SCvx"), n);
    let covered = |poses: &[scanplan::views::camera::Pose]| {
        let mut seen = vec![false; a.n_cells];
        for p in poses {
            for c in model.cells_seen(p) {
                seen[c as usize] = true;
            }
        }
        (0..a.n_cells)
            .filter(|&i| a.views_per_cell[i] > 0 && seen[i])
            .count()
    };
    assert_eq!(covered(&reached), ip.covered_by_views);
    let all: Vec<_> = reached
        .iter()
        .chain(o.in_passing_poses.iter())
        .copied()
        .collect();
    assert_eq!(covered(&all), ip.covered_with_in_passing);

    // the trigger interval, and the camera axis at the sample
    let interval = mission.views.in_passing_interval_s;
    for ev in o
        .sampled
        .views
        .iter()
        .filter(|v| v.kind == CaptureKind::InPassing)
    {
        for other in o.sampled.views.iter().filter(|v| v.view_id != ev.view_id) {
            assert!(
                (other.t_s - ev.t_s).abs() >= interval - 1e-9,
                "{ev:?} {other:?}"
            );
        }
        let s = o.sampled.samples.iter().find(|s| s.t_s == ev.t_s).unwrap();
        let want = captures::sample_camera_pose(s).unwrap();
        let got = &o.in_passing_poses[ev.view_id - n];
        assert_eq!(got, &want);
        let f = (ev.look_at_enu_m - ev.position_enu_m).normalize();
        assert!((f - want.axes().0).norm() < 1e-9);
    }

    // max_images = 0 disables it; a smaller budget picks a prefix of the
    // greedy order's coverage
    let views_only = || {
        let mut t = o.sampled.clone();
        t.views.retain(|v| v.kind == CaptureKind::View);
        t
    };
    let settings = InPassingSettings {
        max_images: 0,
        min_interval_s: interval,
        scan_rate_hz: 10.0,
        min_new_cells: 1,
        max_speed_m_s: None,
        robust_k: 1,
        front_overlap: 0.0,
    };
    let mut t = views_only();
    let (poses, sum) =
        captures::add_in_passing(&mut t, n, &reached, &model, &a.views_per_cell, 1, &settings);
    assert!(poses.is_empty() && t.views.len() == n);
    assert_eq!(sum.covered_with_in_passing, ip.covered_by_views);
    let mut t = views_only();
    let (poses, sum) = captures::add_in_passing(
        &mut t,
        n,
        &reached,
        &model,
        &a.views_per_cell,
        1,
        &InPassingSettings {
            max_images: 1,
            ..settings
        },
    );
    assert_eq!(poses.len(), 1);
    assert!(sum.covered_with_in_passing > sum.covered_by_views);
    assert!(sum.covered_with_in_passing <= ip.covered_with_in_passing);

    // the mission: one capture per image; held at views only
    let cfg = MissionConfig {
        hold_at_views_s: 1.0,
        ..MissionConfig::new(Flavour::Px4)
    };
    let plan = build_mission(
        &o.sampled,
        &scanplan::frames::LocalFrame::from_origin(&mission.origin),
        &cfg,
    )
    .unwrap();
    let mut held = 0;
    let mut passed = 0;
    for (i, item) in plan.items.iter().enumerate() {
        if item.command != mavlink::dialects::ardupilotmega::MavCmd::MAV_CMD_IMAGE_START_CAPTURE {
            continue;
        }
        let vi = item.params[3] as usize - 1;
        let wp = plan.items[..i]
            .iter()
            .rev()
            .find(|x| x.command == mavlink::dialects::ardupilotmega::MavCmd::MAV_CMD_NAV_WAYPOINT)
            .unwrap();
        match o.sampled.views[vi].kind {
            CaptureKind::View => {
                assert_eq!(wp.params[0], 1.0);
                held += 1;
            }
            CaptureKind::InPassing => {
                assert_eq!(wp.params[0], 0.0);
                passed += 1;
            }
        }
    }
    assert_eq!((held, passed), (n, ip.images));
}
