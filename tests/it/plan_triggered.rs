//! Problem 2 (state-triggered line of sight + slow zone, thesis eqs. 4.22–4.26)
//! on the built-in scene: `missions/builtin_triggered.toml` plans, converges and
//! verifies, with the slow zone honoured at the 100 Hz verification and in the
//! sampled trajectory; with a body-fixed camera, candidates that need a tilt
//! the vehicle cannot hold while slow are left out of the cover with their
//! own reason (on the default gimbal nothing is).

use nalgebra::Point3;
use scanplan::mission::traj::LosModeSetting;
use scanplan::mission::Mission;
use scanplan::plan::{self, FlyableLimits, Unflyable};
use scanplan::traj::CaptureKind;
use scanplan::vehicle::CameraMountKind;
use scanplan::views::camera::Pose;
use scanplan::views::candidates::{Candidate, CandidateKind};

fn mission_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions")
        .join(name)
}

#[test]
fn builtin_triggered_plans_and_honours_the_slow_zone() {
    let mission = Mission::from_file(&mission_path("builtin_triggered.toml")).unwrap();
    assert_eq!(mission.trajectory.los_mode, LosModeSetting::Triggered);
    let o = match plan::run(&mission, &plan::PlanOptions::default()) {
        Ok(o) => o,
        Err(e) => panic!("{e}"),
    };
    let t = o.trajectory.as_ref().expect("the SCvx trajectory");
    assert!(t.converged, "{} iterations", t.iterations());
    let nu = t.history.last().unwrap().virtual_l1;
    assert!(nu <= 1e-6, "scaled virtual control {nu}");
    let r = &t.report;
    for v in &r.constraints {
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
    // the verification checked the slow zone (samples inside the zones)
    let slow = r
        .constraints
        .iter()
        .find(|v| v.constraint == "slow_zone_speed")
        .expect("slow_zone_speed in the report");
    let v_slow = mission.trajectory.slow_zone_speed_m_s;
    assert_eq!(slow.limit, v_slow);
    assert!(
        r.zone_samples > 100,
        "{} samples in the zones",
        r.zone_samples
    );
    assert!(r
        .constraints
        .iter()
        .any(|v| v.constraint == "line_of_sight"));
    // independently: every sample of the flown trajectory within the slow-zone
    // radius of a view is at most the slow-zone speed (+ the 0.02 m/s tolerance)
    let radius = mission.trajectory.slow_zone_radius_m;
    let mut inside = 0;
    for s in &o.sampled.samples {
        if o.problem
            .views
            .iter()
            .any(|v| (s.position_enu_m - v.position_m).norm() <= radius)
        {
            inside += 1;
            let speed = s.velocity_enu_m_s.norm();
            assert!(speed <= v_slow + 0.02, "{speed} m/s at t = {} s", s.t_s);
        }
    }
    assert!(inside > 0);
    // somewhere outside the zones it flies faster than the slow-zone limit
    let fastest = o
        .sampled
        .samples
        .iter()
        .map(|s| s.velocity_enu_m_s.norm())
        .fold(0.0, f64::max);
    assert!(fastest > v_slow + 0.1, "fastest {fastest} m/s");
    // images in passing are taken only at slow-zone speed
    for ev in o
        .sampled
        .views
        .iter()
        .filter(|v| v.kind == CaptureKind::InPassing)
    {
        let s = o
            .sampled
            .samples
            .iter()
            .find(|s| s.t_s == ev.t_s)
            .expect("an image in passing is at a sample");
        let speed = s.velocity_enu_m_s.norm();
        assert!(
            speed <= v_slow + 1e-9,
            "{speed} m/s at the image at {} s",
            ev.t_s
        );
    }
    // on the gimbal the vehicle need not tilt to aim, so the slow-zone tilt
    // filter (body-fixed cameras only) leaves nothing out
    assert!(mission.vehicle.camera_mount == CameraMountKind::Gimbal);
    assert_eq!(o.views.unflyable.pitched_beyond_slow_zone_tilt, 0);
    assert_eq!(o.views.unflyable.total(), o.views.unreachable_candidates);
    // and plan.json counts the reason
    let rep = plan::PlanReport::of(&o, &mission);
    let j = serde_json::to_value(&rep).unwrap();
    assert_eq!(
        j["flight"]["unflyable"]["pitched_beyond_slow_zone_tilt"].as_u64(),
        Some(o.views.unflyable.pitched_beyond_slow_zone_tilt as u64)
    );
}

fn candidate(pos: [f64; 3], look_at: [f64; 3]) -> Candidate {
    Candidate {
        pose: Pose::look_at(Point3::from(pos), Point3::from(look_at)).unwrap(),
        look_at_m: look_at,
        kind: CandidateKind::Hemisphere { index: 0 },
    }
}

#[test]
fn pitched_views_are_unflyable_only_in_the_triggered_mode() {
    let mut mission = Mission::builtin();
    mission.vehicle.camera_mount = CameraMountKind::Body;
    let target = Point3::new(0.0, 0.0, 5.0);
    // 30° below the horizon: within max_tilt 35 + view_look 10 − 2, beyond
    // slow_zone_max_tilt 5 + view_look 10
    let steep = candidate(
        [-10.0, 0.0, 5.0 + 10.0 * 30f64.to_radians().tan()],
        [0.0, 0.0, 5.0],
    );
    // 12° below: within both
    let shallow = candidate(
        [-10.0, 0.0, 5.0 + 10.0 * 12f64.to_radians().tan()],
        [0.0, 0.0, 5.0],
    );
    mission.trajectory.los_mode = LosModeSetting::Always;
    let always = FlyableLimits::of(&mission);
    assert_eq!(always.check(&steep, &target, &[]), None);
    assert_eq!(always.check(&shallow, &target, &[]), None);
    mission.trajectory.los_mode = LosModeSetting::Triggered;
    let triggered = FlyableLimits::of(&mission);
    assert_eq!(
        triggered.check(&steep, &target, &[]),
        Some(Unflyable::PitchedBeyondSlowZoneTilt)
    );
    assert_eq!(triggered.check(&shallow, &target, &[]), None);
    // a larger allowance admits the steep view again
    mission.trajectory.slow_zone_max_tilt_deg = 25.0;
    assert_eq!(
        FlyableLimits::of(&mission).check(&steep, &target, &[]),
        None
    );
    // on a gimbal the body does not pitch to aim: both are flyable
    mission.trajectory.slow_zone_max_tilt_deg = 5.0;
    mission.vehicle.camera_mount = CameraMountKind::Gimbal;
    let gimbal = FlyableLimits::of(&mission);
    assert_eq!(gimbal.check(&steep, &target, &[]), None);
    assert_eq!(gimbal.check(&shallow, &target, &[]), None);
    // and the mission validation names a bad value
    mission.trajectory.slow_zone_max_tilt_deg = 95.0;
    let e = mission.trajectory.validate().unwrap_err();
    assert_eq!(e.0, "trajectory.slow_zone_max_tilt_deg");
}
