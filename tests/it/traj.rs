//! Trajectory stage: tour against brute force, model Jacobians against finite
//! differences, discretisation against direct integration, SCvx on a small
//! view problem around a keep-out, and infeasible inputs.

use std::path::Path;

use nalgebra::{Point3, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scanplan::mission::{Mission, MissionError};
use scanplan::traj::bench_problems::{arc_views, openscvx_gates, ring_views, sphere};
use scanplan::traj::discretize::{propagate, segment};
use scanplan::traj::model::model_of;
use scanplan::traj::model::{Control, Model, State, NU, NX};
use scanplan::traj::tour::{brute_force, chord_inside_m, leg_cost_m, of_problem, plan};
use scanplan::traj::{
    solve, CameraMount, LosMode, LosParams, ScvxSettings, TrajectoryError, TrajectoryProblem,
    VehicleParams,
};

/// The mission of TOML `text` (file `m.toml`, base folder `.`).
fn mission_of(text: &str) -> Result<Mission, MissionError> {
    Mission::from_toml_str(text, Path::new("m.toml"), Path::new("."))
}

#[test]
fn tour_matches_brute_force_on_small_instances() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let ko = [sphere([0.0, 0.0, 0.0], 3.0)];
    let mut optimal = 0;
    let trials = 30;
    for _ in 0..trials {
        let n = rng.random_range(3..=7);
        let mut p = || {
            Point3::new(
                rng.random_range(-10.0..10.0),
                rng.random_range(-10.0..10.0),
                rng.random_range(-2.0..2.0),
            )
        };
        let start = p();
        let end = p();
        let views: Vec<_> = (0..n).map(|_| p()).collect();
        let h = plan(&start, &end, &views, &ko);
        let b = brute_force(&start, &end, &views, &ko);
        let mut sorted = h.order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "a permutation");
        assert!(h.cost_m >= b.cost_m - 1e-9);
        assert!(
            h.cost_m <= b.cost_m * 1.02 + 1e-9,
            "{} vs {}",
            h.cost_m,
            b.cost_m
        );
        if h.cost_m <= b.cost_m + 1e-9 {
            optimal += 1;
        }
    }
    assert!(
        optimal >= trials * 9 / 10,
        "optimal in {optimal} of {trials}"
    );
}

#[test]
fn tour_goes_around_keep_outs() {
    let ko = [sphere([0.0, 0.0, 0.0], 2.0)];
    let a = Point3::new(-5.0, 0.0, 0.0);
    let b = Point3::new(5.0, 0.0, 0.0);
    assert!((chord_inside_m(&a, &b, &ko[0]) - 4.0).abs() < 1e-9);
    assert!(leg_cost_m(&a, &b, &ko) > 10.0 + 2.0);
    assert_eq!(
        chord_inside_m(&a, &Point3::new(-5.0, 5.0, 0.0), &ko[0]),
        0.0
    );
    // two views on either side: visiting the near one first, around the
    // sphere, beats crossing it twice
    let start = Point3::new(-6.0, 0.5, 0.0);
    let views = [Point3::new(6.0, 0.5, 0.0), Point3::new(-6.0, -0.5, 0.0)];
    let end = Point3::new(6.0, -0.5, 0.0);
    let t = plan(&start, &end, &views, &ko);
    assert_eq!(t.order, vec![1, 0]);
}

fn test_model() -> Model {
    let p = arc_views(4, 16);
    model_of(&p)
}

fn random_state(rng: &mut ChaCha8Rng) -> (State, Control) {
    let mut x = State::from_fn(|_, _| rng.random_range(-1.0..1.0));
    x[0] += 6.0; // outside the keep-out, but close enough for it to be active sometimes
    x[2] += 5.0;
    let q = Vector4::new(1.0, 0.2, -0.3, 0.4).normalize();
    x.fixed_rows_mut::<4>(6).copy_from(&q);
    let u = Control::new(15.0, 0.1, -0.2, 0.05, 0.3);
    (x, u)
}

#[test]
fn model_jacobians_match_finite_differences() {
    // on a gimbal (the default) and with a body-fixed camera
    for camera in [CameraMount::default(), CameraMount::Body] {
        let mut model = test_model();
        model.camera = camera;
        jacobians_match_finite_differences(model);
    }
}

fn jacobians_match_finite_differences(mut model: Model) {
    // tight limits so the CTCS penalty terms are active
    model.max_speed_m_s = 0.5;
    model.max_rate_rad_s = 0.5;
    model.sin2_half_tilt = 0.01;
    model.cos_los = 0.99;
    model.max_climb_m_s = 0.3;
    model.max_descent_m_s = 0.3;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..5 {
        let (x, u) = random_state(&mut rng);
        let (_, a, b) = model.f_jac(&x, &u, true);
        assert!(a[(13, 3)].abs() > 0.0, "speed penalty active");
        let h = 1e-6;
        for j in 0..NX {
            let mut xp = x;
            let mut xm = x;
            xp[j] += h;
            xm[j] -= h;
            let col = (model.f(&xp, &u) - model.f(&xm, &u)) / (2.0 * h);
            for i in 0..NX {
                let err = (col[i] - a[(i, j)]).abs();
                assert!(
                    err < 1e-5 * (1.0 + a[(i, j)].abs()),
                    "A[{i},{j}] {} vs {}",
                    a[(i, j)],
                    col[i]
                );
            }
        }
        for j in 0..NU {
            let mut up = u;
            let mut um = u;
            up[j] += h;
            um[j] -= h;
            let col = (model.f(&x, &up) - model.f(&x, &um)) / (2.0 * h);
            for i in 0..NX {
                assert!((col[i] - b[(i, j)]).abs() < 1e-6, "B[{i},{j}]");
            }
        }
    }
}

#[test]
fn discretisation_matches_nonlinear_integration() {
    let model = test_model();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (x0, u0) = random_state(&mut rng);
    let u1 = Control::new(14.0, -0.05, 0.1, 0.0, -0.2);
    let (s, dtau) = (12.0, 1.0 / 30.0);
    let seg = segment(&model, &x0, &u0, &u1, s, dtau, 50);
    // the affine model reproduces the nonlinear propagation at the reference
    let direct = propagate(&model, &x0, &u0, &u1, s * dtau, 400, |_, _, _| {});
    assert!(
        (seg.x_end - direct).amax() < 1e-7,
        "{}",
        (seg.x_end - direct).amax()
    );
    let lin = seg.a * x0 + seg.bm * u0 + seg.bp * u1 + seg.s * s + seg.z;
    assert!((lin - direct).amax() < 1e-7);
    // and predicts small perturbations to first order
    let dx = State::from_fn(|i, _| {
        if i != 13 {
            1e-4 * ((i % 3) as f64 - 1.0)
        } else {
            0.0
        }
    });
    let du = Control::new(0.05, 0.001, -0.001, 0.002, 0.001);
    let ds = 0.03;
    let pert = propagate(
        &model,
        &(x0 + dx),
        &(u0 + du),
        &(u1 - du),
        (s + ds) * dtau,
        400,
        |_, _, _| {},
    );
    let pred = direct + seg.a * dx + seg.bm * du - seg.bp * du + seg.s * ds;
    let first = (pert - direct).amax();
    let err = (pert - pred).amax();
    assert!(
        err < 0.02 * first,
        "linearisation error {err} vs change {first}"
    );
}

#[test]
fn four_views_around_a_keep_out_converge_and_verify() {
    let p = arc_views(4, 20);
    let set = ScvxSettings::default();
    let t = match solve(&p, &set) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    for h in &t.history {
        eprintln!("{h:?}");
    }
    eprintln!("{:#?}", t.report);
    assert!(t.converged, "{} iterations", t.iterations());
    assert!(t.not_converged.is_none());
    let rep = &t.report;
    for v in &rep.constraints {
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
    assert!(rep.get("keep_out[0]").unwrap().value <= 1e-3);
    assert!(rep.get("line_of_sight").unwrap().value <= 1e-3);
    assert!(rep.samples as f64 >= 100.0 * rep.final_time_s);
    // every view visited in order, at increasing times
    let s = t.sampled(20.0);
    assert_eq!(s.views.len(), 4);
    assert!(s.views.windows(2).all(|w| w[0].t_s < w[1].t_s));
    for ev in &s.views {
        assert!((ev.position_enu_m - p.views[ev.view_id].position_m).norm() <= 0.31);
    }
    assert!((s.duration_s() - t.final_time_s()).abs() < 1e-9);
    assert!(s.samples.len() as f64 >= 20.0 * t.final_time_s());
    // the samples are consistent with themselves: a ≈ Δv/Δt, yaw rate ≈ Δyaw/Δt
    for w in s.samples.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        if dt < 0.04 {
            continue; // the last, shorter step
        }
        let a_fd = (w[1].velocity_enu_m_s - w[0].velocity_enu_m_s) / dt;
        let a_mid = (w[0].accel_enu_m_s2 + w[1].accel_enu_m_s2) / 2.0;
        assert!(
            (a_fd - a_mid).norm() < 0.1,
            "at {} s: {a_fd:?} vs {a_mid:?}",
            w[0].t_s
        );
        let dyaw = (w[1].yaw_enu_rad - w[0].yaw_enu_rad + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let yr = (w[0].yaw_rate_rad_s + w[1].yaw_rate_rad_s) / 2.0;
        assert!(
            (dyaw / dt - yr).abs() < 0.05,
            "yaw rate at {} s: {} vs {yr}",
            w[0].t_s,
            dyaw / dt
        );
        let q = w[0].attitude_wxyz;
        assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    }
    let first = s.samples[0];
    assert!((first.position_enu_m - p.start_m).norm() < 1e-9);
    let last = s.samples.last().unwrap();
    assert!((last.position_enu_m - p.end_m).norm() < 0.02);
    assert!(s
        .samples
        .iter()
        .all(|x| x.thrust_n <= p.vehicle.thrust_max_n + 1e-6));
    // faster vehicle, shorter flight: the final time is free
    let mut fast = p.clone();
    fast.vehicle.max_speed_m_s = 8.0;
    fast.vehicle.max_tilt_rad = 45f64.to_radians();
    let tf = solve(&fast, &set).expect("fast variant");
    eprintln!(
        "final time {} s vs {} s",
        t.final_time_s(),
        tf.final_time_s()
    );
    assert!(tf.final_time_s() < 0.95 * t.final_time_s());
}

#[test]
fn thrust_below_hover_is_infeasible() {
    let mut p = arc_views(3, 12);
    p.vehicle.thrust_max_n = 10.0; // 1.5 kg needs 14.7 N
    match solve(&p, &ScvxSettings::default()) {
        Err(TrajectoryError::Infeasible {
            constraint,
            value,
            limit,
            ..
        }) => {
            assert!(constraint.contains("thrust"));
            assert!((value - 1.5 * 9.80665).abs() < 1e-9);
            assert_eq!(limit, 10.0);
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
}

#[test]
fn unreachable_in_time_is_refused_with_the_constraint() {
    // 0.05 s per segment at most: 19 segments cannot cover the ring
    let mut p = arc_views(3, 12);
    p.segment_time_bounds_s = (0.01, 0.05);
    let set = ScvxSettings {
        max_iterations: 8,
        ..ScvxSettings::default()
    };
    match solve(&p, &set) {
        Err(TrajectoryError::Unreachable {
            requirement,
            detail,
        }) => {
            eprintln!("{requirement}: {detail}");
            assert_eq!(requirement, "trajectory.segment_time_max_s");
            assert!(detail.contains("needs"), "{detail}");
        }
        other => panic!("expected a refusal, got {:?}", other.map(|t| t.report)),
    }
}

#[test]
fn view_inside_a_keep_out_or_underground_is_refused() {
    let mut p = arc_views(3, 12);
    p.views[1].position_m = Point3::new(1.0, 0.0, 5.0);
    match solve(&p, &ScvxSettings::default()) {
        Err(TrajectoryError::Infeasible { constraint, .. }) => {
            assert!(constraint.contains("keep_out[0]"), "{constraint}")
        }
        other => panic!("{:?}", other.map(|t| t.report)),
    }
    let mut p = arc_views(3, 12);
    p.views[2].position_m.z = -1.0;
    match solve(&p, &ScvxSettings::default()) {
        Err(TrajectoryError::Infeasible { constraint, .. }) => {
            assert!(constraint.contains("altitude of view 2"), "{constraint}")
        }
        other => panic!("{:?}", other.map(|t| t.report)),
    }
}

#[test]
fn mission_vehicle_and_trajectory_sections() {
    let text = "[vehicle]\nmass_kg = 2.0\nmax_tilt_deg = 30.0\n\n[trajectory]\nnodes = 12\nlos_max_deg = 40.0\n";
    let m = mission_of(text).unwrap();
    let v = m.vehicle.params();
    assert_eq!(v.mass_kg, 2.0);
    assert!((v.max_tilt_rad - 30f64.to_radians()).abs() < 1e-12);
    assert_eq!(v.thrust_max_n, VehicleParams::default().thrust_max_n);
    let p = m.trajectory.problem(
        &m.vehicle,
        Point3::new(-12.0, 0.0, 2.0),
        Point3::new(-12.0, 3.0, 2.0),
        arc_views(3, 12).views,
        Point3::new(0.0, 0.0, 5.0),
        vec![sphere([0.0, 0.0, 5.0], 3.0)],
    );
    assert_eq!(p.nodes, 12);
    assert!((p.los.psi_max_rad - 40f64.to_radians()).abs() < 1e-12);
    // unknown key, with its line
    let bad = "[vehicle]\nmass_kg = 2.0\nmass_lb = 4.0\n";
    match mission_of(bad) {
        Err(MissionError::Parse { line, message, .. }) => {
            assert_eq!(line, 3);
            assert!(message.contains("mass_lb"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    // too weak to hover
    let weak = "[vehicle]\nmass_kg = 4.0\nthrust_max_n = 30.0\n";
    match mission_of(weak) {
        Err(MissionError::Invalid { field, problem, .. }) => {
            assert_eq!(field, "vehicle.thrust_max_n");
            assert!(problem.contains("hover"), "{problem}");
        }
        other => panic!("{other:?}"),
    }
    let few = "[trajectory]\nnodes = 2\n";
    assert!(matches!(
        mission_of(few),
        Err(MissionError::Invalid { field, .. }) if field == "trajectory.nodes"
    ));
}

#[test]
fn active_keep_out_holds_between_nodes() {
    // a 6 m sphere: the straight chords between neighbouring views (5.7 m from
    // the centre) would cut it, so the path must bend around it
    let mut p = arc_views(4, 24);
    p.keep_outs = vec![sphere([0.0, 0.0, 5.0], 6.0)];
    let t = match solve(&p, &ScvxSettings::default()) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    let ko = t.report.get("keep_out[0]").unwrap();
    eprintln!(
        "{} iterations, converged {}, t_f {:.2} s, keep-out {:?}",
        t.iterations(),
        t.converged,
        t.final_time_s(),
        ko
    );
    assert!(ko.value <= 1e-3, "{ko:?}");
    assert!(ko.value > -0.05, "the keep-out is active: {ko:?}");
    let los = t.report.get("line_of_sight").unwrap();
    assert!(los.value <= 1e-3, "{los:?}");
}

/// The built-in scene's target zone (a 23 m ellipsoid) and its 8 obstacle
/// zones, a ring of 4 views just outside it (with a CTCS budget of 2e-7 the
/// target zone was entered by 1.2e-3; the default 1e-7 keeps it within 1e-3).
#[test]
fn builtin_scene_ring_of_views_converges() {
    use crate::common::{ring_of_four_views, target_zone};
    use scanplan::scene::pipeline::process_section;
    use scanplan::traj::keep_out_ellipsoids;
    let scene = process_section(&Mission::builtin().scene, std::path::Path::new("."))
        .expect("builtin scene");
    let (c, reach) = target_zone(&scene);
    let radius = reach + 6.0;
    let views = ring_of_four_views(c, radius);
    let start = Point3::new(c.x - radius - 4.0, c.y, 2.0);
    let zones = keep_out_ellipsoids(&scene.keep_outs);
    eprintln!("target {c:?} reach {reach:.1} m, {} zones", zones.len());
    let p = TrajectoryProblem {
        start_m: start,
        end_m: start + Vector3::new(0.0, 3.0, 0.0),
        views,
        target_centre_m: c,
        keep_outs: zones,
        vehicle: VehicleParams::default(),
        los: LosParams::default(),
        min_altitude_m: 1.0,
        view_tolerance_m: 0.3,
        nodes: 40,
        segment_time_bounds_s: (0.05, 5.0),
        ..TrajectoryProblem::default()
    };
    let t = match solve(&p, &ScvxSettings::default()) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    eprintln!(
        "{} iterations, converged {}, t_f {:.2} s, {:#?}",
        t.iterations(),
        t.converged,
        t.final_time_s(),
        t.report.constraints
    );
    for v in &t.report.constraints {
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
}

#[test]
fn hop_without_views_and_non_finite_input() {
    let mut p = arc_views(1, 10);
    p.views.clear();
    p.end_m = Point3::new(-12.0, 10.0, 4.0);
    let t = match solve(&p, &ScvxSettings::default()) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    assert!(t.converged);
    assert!(t.sampled(10.0).views.is_empty());
    assert!(t.report.path_length_m >= 10.0 * 0.999);
    p.start_m.x = f64::NAN;
    assert!(matches!(
        solve(&p, &ScvxSettings::default()),
        Err(TrajectoryError::Invalid { .. })
    ));
}

fn print_figures(label: &str, t: &scanplan::traj::Trajectory) {
    let g = |n: &str| t.report.get(n).map_or(f64::NAN, |v| v.value);
    let ko = t
        .report
        .constraints
        .iter()
        .filter(|v| v.constraint.starts_with("keep_out"))
        .map(|v| v.value)
        .fold(f64::NEG_INFINITY, f64::max);
    let nu = t.history.last().map_or(f64::NAN, |h| h.virtual_l1);
    eprintln!(
        "{label}: {} it, converged {}, |nu|_1 {nu:.1e}, t_f {:.2} s, c1_los {:.2e}, keep-out worst {ko:.3e}, \
         speed {:.3}, slow-zone speed {:.3}, rate {:.3}, tilt {:.2} deg, thrust {:.2}..{:.2} N, zone samples {}",
        t.iterations(),
        t.converged,
        t.final_time_s(),
        g("line_of_sight"),
        g("speed"),
        g("slow_zone_speed"),
        g("rate"),
        g("tilt").to_degrees(),
        -g("thrust_min"),
        g("thrust_max"),
        t.report.zone_samples,
    );
}

#[test]
fn triggered_line_of_sight_honours_the_slow_zone() {
    let always = solve(&arc_views(4, 40), &ScvxSettings::default()).expect("always mode");
    print_figures("ring, always", &always);
    let mut p = arc_views(4, 40);
    p.los.mode = LosMode::Triggered;
    p.los.trigger_radius_m = 2.0;
    p.los.slow_speed_m_s = 1.5;
    let t = match solve(&p, &ScvxSettings::default()) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    print_figures("ring, triggered", &t);
    assert!(t.converged);
    assert!(t.history.last().unwrap().virtual_l1 <= 1e-6);
    let slow = t.report.get("slow_zone_speed").expect("zone samples");
    assert!(t.report.zone_samples > 0);
    assert!(slow.value <= 1.5 + 0.02, "{slow:?}");
    let los = t.report.get("line_of_sight").unwrap();
    assert!(los.value <= 1e-3, "{los:?}");
    for v in &t.report.constraints {
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
    // with line of sight everywhere the camera slows the turns; the slow zone
    // costs time near the views: report which wins
    eprintln!(
        "t_f always {:.2} s, triggered {:.2} s",
        always.final_time_s(),
        t.final_time_s()
    );
}

#[test]
fn openscvx_gate_course_converges_with_timing() {
    let p = openscvx_gates(33);
    let t = match solve(&p, &ScvxSettings::default()) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    print_figures("openscvx gates N=33", &t);
    assert!(t.converged);
    assert!(t.report.get("line_of_sight").unwrap().value <= 1e-3);
    assert!(t
        .history
        .iter()
        .all(|h| h.discretise_s > 0.0 && h.solve_s > 0.0));
    let tm = t.timing;
    assert!(tm.total_s >= tm.iterations_s && tm.iterations_s >= tm.solve_s);
    // the gates in their given order, at increasing times
    let order: Vec<usize> = t.view_nodes.iter().map(|&(_, v)| v).collect();
    assert_eq!(order, (0..10).collect::<Vec<_>>());
}

#[test]
fn sixty_views_three_hundred_nodes_solve() {
    let p = ring_views(60, 300);
    let t = match solve(&p, &ScvxSettings::default()) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    print_figures("helix 60 views N=300", &t);
    assert_eq!(t.view_nodes.len(), 60);
    for v in &t.report.constraints {
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
}

#[test]
fn unreachable_views_are_refused_by_name() {
    let mut p = arc_views(3, 12);
    p.max_altitude_m = 4.0;
    match solve(&p, &ScvxSettings::default()) {
        Err(TrajectoryError::Unreachable {
            requirement,
            detail,
        }) => {
            assert!(requirement.starts_with("view 0"), "{requirement}");
            assert!(detail.contains("max_altitude_m"), "{detail}");
        }
        other => panic!("{:?}", other.map(|t| t.report)),
    }
    let mut p = arc_views(3, 12);
    p.keep_outs.push(sphere([-12.0, 3.0, 2.0], 1.0));
    p.keep_out_names = vec!["target".into(), "bush 3".into()];
    match solve(&p, &ScvxSettings::default()) {
        Err(e @ TrajectoryError::Infeasible { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("keep_out[1] (bush 3) contains end"), "{msg}");
        }
        other => panic!("{:?}", other.map(|t| t.report)),
    }
}

#[test]
fn mission_los_mode_and_slow_zone() {
    let text = "[trajectory]\nlos_mode = \"triggered\"\nslow_zone_radius_m = 2.5\nslow_zone_speed_m_s = 0.8\n";
    let m = mission_of(text).unwrap();
    let los = m.trajectory.los();
    assert_eq!(los.mode, LosMode::Triggered);
    assert_eq!(los.trigger_radius_m, 2.5);
    assert_eq!(los.slow_speed_m_s, 0.8);
    let p = m.trajectory.problem(
        &m.vehicle,
        Point3::new(0.0, 0.0, 2.0),
        Point3::new(0.0, 1.0, 2.0),
        Vec::new(),
        Point3::new(5.0, 0.0, 2.0),
        Vec::new(),
    );
    assert_eq!(p.max_altitude_m, m.vehicle.max_alt_m);
    let bad = "[trajectory]\nlos_mode = \"sometimes\"\n";
    assert!(matches!(mission_of(bad), Err(MissionError::Parse { .. })));
    let bad = "[trajectory]\nslow_zone_speed_m_s = 0.0\n";
    assert!(matches!(
        mission_of(bad),
        Err(MissionError::Invalid { field, .. }) if field == "trajectory.slow_zone_speed_m_s"
    ));
}

/// SCvx stopped early is not "converged": with the verification switched off
/// (infinite tolerances) three iterations give a typed `NotConverged` naming
/// what is still above tolerance, and `solve_unchecked` marks the iterate.
#[test]
fn stopped_early_is_not_converged_and_names_the_slack() {
    use scanplan::traj::scvx::solve_unchecked;
    use scanplan::traj::Tolerances;
    let p = arc_views(4, 20);
    let inf = f64::INFINITY;
    let set = ScvxSettings {
        max_iterations: 3,
        tolerances: Tolerances {
            keep_out_m: inf,
            line_of_sight: inf,
            speed_m_s: inf,
            rate_rad_s: inf,
            tilt_rad: inf,
            altitude_m: inf,
            defect_m: inf,
            defect_q: inf,
            view_m: inf,
            view_rad: inf,
            control_rel: inf,
            ..Tolerances::default()
        },
        ..ScvxSettings::default()
    };
    match solve(&p, &set) {
        Err(TrajectoryError::NotConverged {
            constraint,
            value,
            tolerance,
            iterations,
        }) => {
            eprintln!("{constraint}: {value:.3e} > {tolerance:.3e} after {iterations}");
            assert_eq!(iterations, 3);
            assert!(value > tolerance, "{value} vs {tolerance}");
            assert!(!constraint.is_empty());
        }
        other => panic!(
            "expected NotConverged, got {:?}",
            other.map(|t| t.converged)
        ),
    }
    let t = solve_unchecked(&p, &of_problem(&p), &set).unwrap();
    assert!(!t.converged);
    let nc = t.not_converged.as_ref().unwrap();
    assert_eq!(nc.iterations, 3);
}

/// Vertical speed limits (PX4's MPC_Z_VEL_MAX_UP / _DN): the 4-view ring climbs
/// 3 m and comes down 3 m; with 1 m/s up and 0.6 m/s down the plan converges,
/// verifies the limits between nodes and flies longer than without them.
#[test]
fn vertical_speed_limits_hold_between_nodes() {
    let free = arc_views(4, 24);
    let mut limited = free.clone();
    limited.vehicle.max_climb_m_s = 1.0;
    limited.vehicle.max_descent_m_s = 0.6;
    let set = ScvxSettings::default();
    let t_free = solve(&free, &set).unwrap_or_else(|e| panic!("free: {e}"));
    let t = solve(&limited, &set).unwrap_or_else(|e| panic!("limited: {e}"));
    let vz = |t: &scanplan::traj::Trajectory| {
        let s = t.sampled(100.0);
        s.samples.iter().fold((0.0f64, 0.0f64), |(up, dn), x| {
            (up.max(x.velocity_enu_m_s.z), dn.max(-x.velocity_enu_m_s.z))
        })
    };
    let (up_free, dn_free) = vz(&t_free);
    assert!(
        up_free > 1.2 || dn_free > 0.8,
        "the limits would not bind: {up_free} / {dn_free}"
    );
    let (up, dn) = vz(&t);
    assert!(up <= 1.0 + 0.02 && dn <= 0.6 + 0.02, "{up} / {dn} m/s");
    for name in ["climb_rate", "descent_rate"] {
        let v = t
            .report
            .get(name)
            .unwrap_or_else(|| panic!("{name} in the report"));
        assert!(v.excess() <= v.tolerance, "{v:?}");
    }
    assert!(t_free.report.get("climb_rate").is_none());
    assert!(t.final_time_s() > t_free.final_time_s());
    // and a mission file asks for them by name
    let text = "[vehicle]\nmax_descent_m_s = -1.0\n";
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.toml");
    std::fs::write(&path, format!("[origin]\nlat_deg = 47.0\nlon_deg = 8.0\nalt_m = 400.0\n[scene]\nsource = \"builtin\"\n{text}")).unwrap();
    let e = scanplan::mission::Mission::from_file(&path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("vehicle.max_descent_m_s"), "{e}");
}

#[test]
fn the_flatness_guess_alone_converges_and_verifies() {
    use scanplan::traj::scvx::{solve_unchecked, GuessKind};
    let p = arc_views(4, 30);
    let set = ScvxSettings {
        guess: GuessKind::Flat,
        ..ScvxSettings::default()
    };
    let t = solve_unchecked(&p, &of_problem(&p), &set).expect("solves");
    let first = &t.guess_attempts[0];
    assert_eq!(first.guess, "flat");
    assert!(
        first.failure.is_none(),
        "the flat guess did not converge and verify: {:?}",
        t.guess_attempts
    );
    assert_eq!(t.guess_attempts.len(), 1);
    // it starts near dynamically feasible: the first iteration's virtual
    // control is far below the linear guess's
    let lin = scanplan::traj::scvx::solve_once(
        &p,
        &of_problem(&p),
        &ScvxSettings {
            guess: GuessKind::Linear,
            max_iterations: 1,
            ..ScvxSettings::default()
        },
    )
    .expect("one iteration");
    let nu_flat = t.history[0].virtual_l1;
    let nu_lin = lin.history[0].virtual_l1;
    assert!(
        nu_flat < nu_lin,
        "first-iteration ν: flat {nu_flat:.3e}, linear {nu_lin:.3e}"
    );
}

#[test]
fn every_scvx_iteration_reports_progress() {
    use std::sync::{Arc, Mutex};
    use tracing_subscriber::layer::SubscriberExt;

    #[derive(Clone, Default)]
    struct Lines(Arc<Mutex<Vec<String>>>);
    impl std::io::Write for Lines {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0
                .lock()
                .unwrap()
                .push(String::from_utf8_lossy(b).into_owned());
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let p = arc_views(4, 20);
    // Another test's thread, running with no subscriber, may cache a call
    // site as disabled between the rebuild and the event (tracing's interest
    // cache is global): then nothing is captured at all. Up to three tries
    // for a run that captured the header; the assertions below hold on it.
    let mut captured = None;
    for _ in 0..3 {
        let lines = Lines::default();
        let sink = lines.clone();
        let sub = tracing_subscriber::registry().with(
            tracing_subscriber::fmt::layer()
                .with_ansi(false)
                .with_writer(move || sink.clone()),
        );
        let t = tracing::subscriber::with_default(sub, || {
            tracing::callsite::rebuild_interest_cache();
            solve(&p, &ScvxSettings::default()).expect("solves")
        });
        let text = lines.0.lock().unwrap().concat();
        let header = text.contains("SCvx: 4 views, 20 nodes");
        captured = Some((t, text));
        if header {
            break;
        }
    }
    let (t, text) = captured.expect("ran");
    assert!(text.contains("SCvx: 4 views, 20 nodes"), "{text}");
    let its = text.matches("SCvx iteration ").count();
    assert_eq!(its, t.iterations(), "{text}");
    assert!(text.contains("ν "), "{text}");
    assert!(
        !text.contains('\u{1b}'),
        "colour codes in a non-terminal log"
    );
}

#[test]
fn infeasible_angles_are_reported_in_degrees() {
    let e = TrajectoryError::Infeasible {
        constraint: "view_look".into(),
        t_s: 9.203,
        value: 0.381072,
        limit: 10f64.to_radians(),
    };
    assert_eq!(
        e.to_string(),
        "infeasible: view_look at t = 9.203 s is 21.83°, limit 10.00°"
    );
    let e = TrajectoryError::Infeasible {
        constraint: "speed".into(),
        t_s: 1.0,
        value: 5.5,
        limit: 5.0,
    };
    assert!(e.to_string().contains("is 5.500000, limit 5.000000"), "{e}");
}

/// Views around a target from above, each looking 60° down at it: on the
/// default gimbal SCvx meets the look-at with the gimbal (body x is pitched
/// far less than the camera, the sampled camera pitch is the gimbal's); with a body-fixed camera and a 35° tilt limit no
/// trajectory can look so steeply down, and SCvx does not return one.
#[test]
fn a_view_looking_steeply_down_is_met_by_the_gimbal_not_by_tilting() {
    let mut p = arc_views(3, 30);
    let down = 60f64.to_radians();
    for v in &mut p.views {
        let h = (v.position_m - p.target_centre_m).xy().norm();
        v.position_m.z = p.target_centre_m.z + h * down.tan();
    }
    let set = ScvxSettings::default();
    let t = solve(&p, &set).unwrap_or_else(|e| panic!("gimbal: {e}"));
    assert!(t.converged, "{} iterations", t.iterations());
    let s = t.sampled(20.0);
    for ev in &s.views {
        let x = &t.states[t.view_nodes.iter().find(|n| n.1 == ev.view_id).unwrap().0];
        let q = Vector4::new(x[6], x[7], x[8], x[9]).normalize();
        let body_pitch = scanplan::traj::model::boresight(&q).0.z.asin().to_degrees();
        assert!(
            body_pitch > -40.0,
            "view {}: body x {body_pitch:.1}°",
            ev.view_id
        );
        let pitch = x[scanplan::traj::model::PHI].to_degrees();
        assert!(
            (pitch + 60.0).abs() <= 10.5,
            "view {}: gimbal {pitch:.1}°",
            ev.view_id
        );
        let smp = s
            .samples
            .iter()
            .min_by(|a, b| (a.t_s - ev.t_s).abs().total_cmp(&(b.t_s - ev.t_s).abs()));
        let smp = smp.unwrap();
        assert!(
            (smp.camera_pitch_rad.to_degrees() - pitch).abs() < 1.0,
            "{smp:?}"
        );
    }
    // every gimbal sample within its range and rate
    let gp = t
        .report
        .get("gimbal_pitch_min")
        .expect("checked on a gimbal");
    assert!(gp.excess() <= gp.tolerance, "{gp:?}");
    assert!(t.report.get("gimbal_rate").is_some());

    p.vehicle.camera = CameraMount::Body;
    assert!(
        solve(&p, &set).is_err(),
        "a body-fixed camera cannot look 60° down at 35° tilt"
    );
}
