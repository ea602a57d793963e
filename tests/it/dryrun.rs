//! End-to-end dry runs: a real plan on the built-in scene (scene → views → set
//! cover → trajectory), flown on the in-process emulator and compared.

use std::sync::OnceLock;

use nalgebra::{Point3, Vector3};
use scanplan::cover::Method;
use scanplan::dryrun::{self, DryRunConfig, DryRunError, DryRunInput, DryRunMode};
use scanplan::frames::LocalFrame;
use scanplan::mavlink_out::{Flavour, MissionConfig, SetpointConfig};
use scanplan::mission::Mission;
use scanplan::scene::pipeline::process_section;
use scanplan::traj::{keep_out_ellipsoids, solve, PlannedView};
use scanplan::views;

use crate::common::{ring_of_four_views, target_zone};

/// Nearest-path tracking bound of the mission flights (waypoints 0.5 m from the
/// trajectory, 1 m acceptance radius, corners cut), m.
const MISSION_NEAREST_MAX_M: f64 = 2.0;
/// Time-aligned tracking bound of the offboard flights (position + velocity +
/// acceleration setpoints), RMS over the flight, m. (The largest time-aligned
/// error measures one moment of lag; with the emulator in real time on a
/// loaded machine it was 1.0–1.35 m at RMS 0.15–0.19 m, PX4 and ArduPilot.)
const OFFBOARD_ALIGNED_RMS_M: f64 = 0.4;
/// Nearest-path bound of the offboard flights, m.
const OFFBOARD_NEAREST_MAX_M: f64 = 1.0;
/// Camera position error bound at a capture, m.
const CAPTURE_POSITION_MAX_M: f64 = 1.5;

/// The plan on the built-in scene, computed once for all tests here.
fn plan() -> &'static DryRunInput {
    static PLAN: OnceLock<DryRunInput> = OnceLock::new();
    PLAN.get_or_init(|| {
        let mission = Mission::builtin();
        let scene = process_section(&mission.scene, &mission.base_dir).expect("builtin scene");
        let vp = views::plan(&scene, &mission.views, &mission.vehicle).expect("views");
        let sel = views::select(&vp, Method::Greedy, 1).expect("cover");
        let chosen: Vec<&views::candidates::Candidate> = sel
            .columns
            .iter()
            .map(|&j| &vp.candidates[j as usize])
            .collect();
        let (c, reach) = target_zone(&scene);
        let zones = keep_out_ellipsoids(&scene.keep_outs);
        // A start on the ground-clearance level outside every zone, west of the target.
        let start = (0..16)
            .map(|k| {
                let a = std::f64::consts::PI + 0.4 * k as f64;
                Point3::new(
                    c.x + (reach + 5.0) * a.cos(),
                    c.y + (reach + 5.0) * a.sin(),
                    2.0,
                )
            })
            .find(|p| zones.iter().all(|z| !z.contains(p)))
            .expect("a free start point");
        // The candidates keep out of the hulls (+ margin), the trajectory out of
        // their bounding ellipsoids: move a view that lies inside one outward
        // (horizontally, away from the target axis) until it is free, still
        // looking at its point. These moved poses are the planned views.
        let pviews: Vec<PlannedView> = chosen
            .iter()
            .map(|cand| {
                let mut p = cand.pose.position();
                let mut out = Vector3::new(p.x - c.x, p.y - c.y, 0.0);
                if out.norm() < 1e-6 {
                    out = Vector3::x();
                }
                let out = out.normalize();
                let mut k = 0;
                while zones.iter().any(|z| z.contains(&p)) && k < 200 {
                    p += out * 0.25;
                    k += 1;
                }
                PlannedView {
                    position_m: p,
                    look_at_m: Point3::from(cand.look_at_m),
                }
            })
            .collect();
        let planned_views: Vec<views::camera::Pose> = pviews
            .iter()
            .map(|v| views::camera::Pose::look_at(v.position_m, v.look_at_m).expect("a pose"))
            .collect();
        let moved: Vec<f64> = pviews
            .iter()
            .zip(&chosen)
            .map(|(v, c)| (v.position_m - c.pose.position()).norm())
            .collect();
        eprintln!("views moved out of the keep-out ellipsoids by {moved:.2?} m");
        let mut section = mission.trajectory.clone();
        section.segment_time_max_s = 5.0;
        let attempt = |section: &scanplan::mission::TrajectorySection, pv: Vec<PlannedView>| {
            let problem = section.problem(
                &mission.vehicle,
                start,
                start + Vector3::new(0.0, 2.0, 0.0),
                pv,
                c,
                zones.clone(),
            );
            solve(&problem, &section.settings())
        };
        let mut solved = None;
        for nodes in [40, 60] {
            section.nodes = nodes;
            match attempt(&section, pviews.clone()) {
                Ok(t) => {
                    solved = Some((t, planned_views.clone()));
                    break;
                }
                Err(e) => eprintln!("{} selected views, N = {nodes}: {e}", pviews.len()),
            }
        }
        // SCvx does not converge on every selection yet (traj stage): then fly a
        // ring of 4 views around the target as in tests/it/traj.rs.
        let (t, planned_views) = solved.unwrap_or_else(|| {
            let ring = ring_of_four_views(c, reach + 6.0);
            section.nodes = 40;
            let poses = ring
                .iter()
                .map(|v| views::camera::Pose::look_at(v.position_m, v.look_at_m).expect("a pose"))
                .collect();
            eprintln!("falling back to a ring of 4 views");
            (attempt(&section, ring).expect("ring trajectory"), poses)
        });
        let trajectory = t.sampled(section.sample_rate_hz);
        eprintln!(
            "plan: {} views, {} nodes, t_f {:.1} s, path {:.0} m",
            planned_views.len(),
            section.nodes,
            trajectory.duration_s(),
            trajectory.path_length_m()
        );
        let coverable_cells: Vec<u32> = (0..vp.viewability.n_cells as u32)
            .filter(|&i| vp.viewability.views_per_cell[i as usize] > 0)
            .collect();
        DryRunInput {
            home_enu_m: scanplan::dryrun::default_home_enu_m(&trajectory),
            trajectory,
            frame: LocalFrame::from_origin(&mission.origin),
            // A 1 s hold at each view: the vehicle settles on the view point before
            // the picture (with the 1 m pass-through acceptance alone the captures are
            // up to 1.25 m off and the PX4 mission loses 1.3 % of the planned cells).
            mission: MissionConfig {
                hold_at_views_s: 1.0,
                ..MissionConfig::new(Flavour::Px4)
            },
            setpoints: SetpointConfig::default(),
            planned_views,
            visibility: views::visibility_model(&scene, &vp),
            coverable_cells,
        }
    })
}

/// Dry-runs the shared plan with `cfg` and checks the flight
/// ([`check_flight`]) and its tracking: the nearest distance to the path
/// for a mission, the time-aligned RMS and the nearest distance offboard.
fn fly_and_check(cfg: &DryRunConfig) -> dryrun::DryRunReport {
    let r = dryrun::run(plan(), cfg).expect("dry run");
    check_flight(&r);
    match cfg.mode {
        DryRunMode::Mission => {
            assert!(
                r.tracking.nearest_max_m <= MISSION_NEAREST_MAX_M,
                "{:?}",
                r.tracking
            )
        }
        DryRunMode::Offboard => {
            assert!(
                r.tracking.time_aligned_rms_m <= OFFBOARD_ALIGNED_RMS_M
                    && r.tracking.nearest_max_m <= OFFBOARD_NEAREST_MAX_M,
                "{:?}",
                r.tracking
            )
        }
    }
    r
}

fn check_flight(r: &dryrun::DryRunReport) {
    eprintln!("{r}");
    let c = &r.captures;
    assert_eq!(c.captured, c.planned, "one capture per planned view");
    for v in &c.views {
        let e = v.position_error_m.expect("every view matched");
        assert!(e <= CAPTURE_POSITION_MAX_M, "view {}: {e:.2} m", v.view_id);
    }
    assert!(r.coverage.planned_fraction > 0.3, "{:?}", r.coverage);
    assert!(
        r.coverage.achieved_fraction >= r.coverage.planned_fraction - 0.01,
        "{:?}",
        r.coverage
    );
    assert!(r.passed && r.check().is_ok());
    assert!(r.flight_time_flown_s > 0.5 * r.flight_time_planned_s);
}

#[test]
fn cells_seen_reproduces_the_viewability_columns() {
    let input = plan();
    let mission = Mission::builtin();
    let scene = process_section(&mission.scene, &mission.base_dir).expect("builtin scene");
    let vp = views::plan(&scene, &mission.views, &mission.vehicle).expect("views");
    let model = views::visibility_model(&scene, &vp);
    for j in (0..vp.candidates.len()).step_by(7) {
        assert_eq!(
            model.cells_seen(&vp.candidates[j].pose),
            vp.viewability.column(j),
            "candidate {j}"
        );
    }
    // The selection's coverage recomputed is the cover's: every coverable cell.
    let sel = views::select(&vp, Method::Greedy, 1).expect("cover");
    let poses: Vec<views::camera::Pose> = sel
        .columns
        .iter()
        .map(|&j| vp.candidates[j as usize].pose)
        .collect();
    let covered = dryrun::covered_cells(&model, &input.coverable_cells, &poses);
    assert_eq!(covered.len(), input.coverable_cells.len());
    let planned = dryrun::covered_cells(
        &input.visibility,
        &input.coverable_cells,
        &input.planned_views,
    );
    eprintln!(
        "planned views (moved out of the ellipsoids) cover {} of {} coverable cells",
        planned.len(),
        input.coverable_cells.len()
    );
}

#[test]
fn dry_run_mission_px4() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = DryRunConfig::new(DryRunMode::Mission, Flavour::Px4);
    cfg.out_dir = Some(dir.path().to_path_buf());
    let r = fly_and_check(&cfg);
    assert!(r.mission_items > 0);
    for f in ["flight_log.csv", "captures.json", "dryrun.json"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let log = std::fs::read_to_string(dir.path().join("flight_log.csv")).unwrap();
    let n = log.lines().count() - 1;
    // ≥ 50 Hz of simulated time.
    assert!(
        n as f64 >= 50.0 * 0.99 * r.flight_time_flown_s,
        "{n} states"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("dryrun.json")).unwrap())
            .unwrap();
    assert_eq!(json["passed"], true);
}

#[test]
fn dry_run_mission_ardupilot() {
    let cfg = DryRunConfig::new(DryRunMode::Mission, Flavour::ArduPilot);
    fly_and_check(&cfg);
}

#[test]
fn dry_run_offboard_px4() {
    let cfg = DryRunConfig::new(DryRunMode::Offboard, Flavour::Px4);
    let r = fly_and_check(&cfg);
    assert!(r.setpoints_sent > 0);
}

#[test]
fn dry_run_without_capture_items_reports_the_shortfall() {
    // The same plan, but the mission carries no camera triggers.
    let mut input = plan().clone();
    input.trajectory.views.clear();
    let cfg = DryRunConfig::new(DryRunMode::Mission, Flavour::Px4);
    let r = dryrun::run(&input, &cfg).expect("dry run");
    eprintln!("{r}");
    assert_eq!(r.captures.captured, 0);
    assert_eq!(r.coverage.achieved_cells, 0);
    assert!(!r.passed);
    match r.check() {
        Err(DryRunError::CoverageShortfall {
            planned,
            achieved,
            margin,
        }) => {
            assert!(planned > 0.3 && achieved == 0.0 && (margin - 0.01).abs() < 1e-12);
        }
        other => panic!("expected a coverage shortfall, got {other:?}"),
    }
}

#[test]
fn dry_run_refuses_bad_config() {
    let mut cfg = DryRunConfig::new(DryRunMode::Mission, Flavour::Px4);
    cfg.coverage_margin = 2.0;
    let e = dryrun::run(plan(), &cfg).unwrap_err().to_string();
    assert!(e.contains("coverage_margin"), "{e}");
    cfg.coverage_margin = 0.01;
    cfg.speedup = f64::NAN;
    let e = dryrun::run(plan(), &cfg).unwrap_err().to_string();
    assert!(e.contains("speedup"), "{e}");
}

#[test]
fn dry_run_offboard_ardupilot() {
    let mut cfg = DryRunConfig::new(DryRunMode::Offboard, Flavour::ArduPilot);
    cfg.speedup = 20.0;
    fly_and_check(&cfg);
}
