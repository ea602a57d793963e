//! The comparison against the ground-station patterns (issue 7): baseline
//! geometry, the speed profile, metrics on a known case, the built-in run,
//! and the plots / HTML report.

use std::sync::OnceLock;

use nalgebra::{Point2, Point3, Vector3};
use scanplan::compare::baselines::{self, BaselineParams, Footprint};
use scanplan::compare::metrics::{self, PathSample};
use scanplan::compare::profile::{self, SpeedLimits, Waypoint};
use scanplan::compare::{Comparison, Silent};
use scanplan::mission::Mission;
use scanplan::views::camera::{Camera, Pose};
use scanplan::views::surface::build_surface;
use scanplan::views::visibility::{viewability_of_poses, VisibilityParams};

fn square_footprint() -> Footprint {
    // A 10 m × 6 m box standing on z = 0, 12 m tall.
    Footprint {
        polygon_xy_m: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [0.0, 6.0]],
        ground_z_m: 0.0,
        top_z_m: 12.0,
        centre_m: [5.0, 3.0, 6.0],
        radius_m: (25.0f64 + 9.0).sqrt(),
        axis_xy_m: [5.0, 3.0],
        scan_ground_z_m: 0.0,
        orbit_ground_z_m: 0.0,
    }
}

#[test]
fn survey_spacing_follows_overlap_and_fov() {
    // h = 10 m, hfov 90° → 20 m across track; vfov with tan(v/2) = 0.5 → 10 m along.
    let v = 2.0 * 0.5f64.atan();
    let (spacing, trigger) = baselines::survey_spacing_m(10.0, 90f64.to_radians(), v, 0.8, 0.7);
    assert!((spacing - 6.0).abs() < 1e-9, "{spacing}");
    assert!((trigger - 2.0).abs() < 1e-9, "{trigger}");

    let fp = square_footprint();
    let p = BaselineParams::defaults(5.0, 2.0);
    let home = Point3::new(-10.0, 3.0, 2.0);
    let wps = baselines::survey(&fp, &p, 84f64.to_radians(), 62f64.to_radians(), home);
    let images: Vec<&Waypoint> = wps.iter().filter(|w| w.image).collect();
    let alt = fp.top_z_m + p.survey_above_top_m;
    let (sp, tr) = baselines::survey_spacing_m(
        alt - fp.ground_z_m,
        84f64.to_radians(),
        62f64.to_radians(),
        p.survey_front_overlap,
        p.survey_side_overlap,
    );
    for w in &images {
        assert!((w.position_m.z - alt).abs() < 1e-9);
        assert!((w.camera_dir - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        // Over the footprint + margin.
        assert!(w.position_m.x >= -5.0 - 1e-9 && w.position_m.x <= 15.0 + 1e-9);
        assert!(w.position_m.y >= -5.0 - 1e-9 && w.position_m.y <= 11.0 + 1e-9);
    }
    // Line spacing and trigger distance never exceed the overlap-derived ones.
    let mut ys: Vec<f64> = images.iter().map(|w| w.position_m.y).collect();
    ys.sort_by(f64::total_cmp);
    ys.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    assert!(ys.len() >= 2);
    for w in ys.windows(2) {
        assert!(
            w[1] - w[0] <= sp + 1e-9,
            "line spacing {} > {sp}",
            w[1] - w[0]
        );
    }
    for w in images.windows(2) {
        if (w[0].position_m.y - w[1].position_m.y).abs() < 1e-9 {
            let d = (w[1].position_m - w[0].position_m).norm();
            assert!(d <= tr + 1e-9 && d > 0.5 * tr, "trigger {d} vs {tr}");
        }
    }
    assert_eq!(wps.first().map(|w| w.position_m), Some(home));
    assert_eq!(wps.last().map(|w| w.position_m), Some(home));
}

#[test]
fn orbits_sit_on_their_radius_and_altitudes_aiming_at_the_centre() {
    let fp = square_footprint();
    let p = BaselineParams::defaults(5.0, 2.0);
    let r = baselines::orbit_radius_m(&fp, &p);
    assert!((r - (fp.radius_m + 5.0)).abs() < 1e-12);
    let alts = baselines::orbit_altitudes_m(&fp, &p);
    assert_eq!(alts.len(), p.orbit_fractions.len());
    for (z, f) in alts.iter().zip(&p.orbit_fractions) {
        assert!((z - (f * 12.0).max(2.0)).abs() < 1e-9);
    }
    let wps = baselines::orbits(&fp, &p, Point3::new(-10.0, 3.0, 2.0));
    let images: Vec<&Waypoint> = wps.iter().filter(|w| w.image).collect();
    let per = (std::f64::consts::TAU / p.orbit_step_rad).round() as usize;
    assert_eq!(images.len(), per * alts.len());
    let c = Point3::from(fp.centre_m);
    for w in images {
        let d = (w.position_m.x - 5.0).hypot(w.position_m.y - 3.0);
        assert!((d - r).abs() < 1e-9);
        assert!(alts.iter().any(|z| (z - w.position_m.z).abs() < 1e-9));
        assert!((w.camera_dir - (c - w.position_m).normalize()).norm() < 1e-12);
    }
}

/// The lion (`compare missions/lion.toml --fly`): the ground under the target
/// is its lowest ground point, 0.55 m below the ground the vehicle takes off
/// from, and the structure scan's first layer (half a 0.96 m layer step
/// above it) was at z = −0.05 m, under home: the emulated vehicle sat on the
/// ground at a waypoint it could not reach, armed in AUTO.MISSION, and the
/// flight never ended. The lowest layer and orbit keep the clearance above
/// the highest ground under their path.
#[test]
fn lowest_layer_and_orbit_keep_the_clearance_above_the_ground_under_their_path() {
    let fp = Footprint {
        polygon_xy_m: vec![[0.0, -1.0], [2.0, -1.0], [2.0, 1.0], [0.0, 1.0]],
        ground_z_m: -0.55,
        top_z_m: 4.0,
        centre_m: [1.0, 0.0, 1.7],
        radius_m: 2f64.sqrt(),
        axis_xy_m: [1.0, 0.0],
        scan_ground_z_m: -0.55,
        orbit_ground_z_m: -0.55,
    };
    let p = BaselineParams::defaults(2.0, 0.5);
    let (hfov, vfov) = (84f64.to_radians(), 62f64.to_radians());
    // Without the ground under the path: the layer the lion flew into.
    let (layers, _) = baselines::structure_layers(&fp, &p, hfov, vfov);
    assert!(layers[0] < 0.0, "{layers:?}");
    // The ground rises to 0.3 m on the east side (x > 3 m), 0 elsewhere.
    let ground = |x: f64, _y: f64| if x > 3.0 { 0.3 } else { 0.0 };
    let fp = fp.with_ground_under_paths(&p, ground);
    assert!(
        (fp.scan_ground_z_m - 0.3).abs() < 1e-12,
        "{}",
        fp.scan_ground_z_m
    );
    assert!(
        (fp.orbit_ground_z_m - 0.3).abs() < 1e-12,
        "{}",
        fp.orbit_ground_z_m
    );
    let (layers, _) = baselines::structure_layers(&fp, &p, hfov, vfov);
    assert!((layers[0] - 0.8).abs() < 1e-9, "{layers:?}");
    assert!((layers.last().copied().unwrap_or(0.0) - 4.0).abs() < 1e-9);
    let home = Point3::new(-6.0, 0.0, 1.0);
    let scan = baselines::structure_scan(&fp, &p, hfov, vfov, home);
    let orbits = baselines::orbits(&fp, &p, home);
    for w in scan.iter().chain(&orbits).filter(|w| w.image) {
        let q = w.position_m;
        assert!(
            q.z >= ground(q.x, q.y) + p.min_clearance_m - 1e-9,
            "waypoint {q:?} within {} m of the ground",
            p.min_clearance_m
        );
    }
    assert!(baselines::orbit_altitudes_m(&fp, &p)[0] >= 0.8 - 1e-9);
}

#[test]
fn structure_scan_keeps_its_standoff_and_faces_the_walls() {
    let fp = square_footprint();
    let p = BaselineParams::defaults(4.0, 1.0);
    let wps = baselines::structure_scan(
        &fp,
        &p,
        84f64.to_radians(),
        62f64.to_radians(),
        Point3::new(-10.0, 3.0, 2.0),
    );
    let images: Vec<&Waypoint> = wps.iter().filter(|w| w.image).collect();
    assert!(!images.is_empty());
    let (layers, trigger) =
        baselines::structure_layers(&fp, &p, 84f64.to_radians(), 62f64.to_radians());
    // Layer spacing from the side overlap: 2 d tan(v/2) (1 − 0.6).
    let step = 2.0 * 4.0 * (31f64.to_radians()).tan() * 0.4;
    assert!(layers.windows(2).all(|w| w[1] - w[0] <= step + 1e-9));
    assert!((layers.last().copied().unwrap_or(0.0) - 12.0).abs() < 1e-9);
    assert!((trigger - 2.0 * 4.0 * 42f64.to_radians().tan() * 0.3).abs() < 1e-9);
    for w in images {
        // Distance to the box footprint (outside it) is the standoff along
        // the edges and at least the standoff at the mitred corners.
        let (x, y) = (w.position_m.x, w.position_m.y);
        let dx = (0.0 - x).max(x - 10.0).max(0.0);
        let dy = (0.0 - y).max(y - 6.0).max(0.0);
        let d = dx.hypot(dy);
        assert!(
            d >= 4.0 - 1e-9 && d <= 4.0 * 2f64.sqrt() + 1e-9,
            "standoff {d}"
        );
        assert!(w.camera_dir.z.abs() < 1e-12, "camera horizontal");
        // Facing the structure: the box centre is in front.
        let to_c = Vector3::new(5.0 - x, 3.0 - y, 0.0);
        assert!(w.camera_dir.dot(&to_c) > 0.0);
        assert!(layers.iter().any(|z| (z - w.position_m.z).abs() < 1e-9));
    }
}

#[test]
fn offset_polygon_and_hull() {
    let pts: Vec<Point2<f64>> = [
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 2.0],
        [0.0, 2.0],
        [1.0, 1.0],
        [1.0, 0.0],
    ]
    .iter()
    .map(|p| Point2::new(p[0], p[1]))
    .collect();
    let hull = baselines::convex_hull_2d(&pts);
    assert_eq!(
        hull.len(),
        4,
        "interior and collinear points dropped: {hull:?}"
    );
    let poly: Vec<[f64; 2]> = hull.iter().map(|p| [p.x, p.y]).collect();
    let off = baselines::offset_polygon(&poly, 1.0);
    for q in off {
        assert!((q[0] - 1.0).abs() - 2.0 < 1e-9 && ((q[0] - 1.0).abs() - 2.0).abs() < 1e-9);
        assert!(((q[1] - 1.0).abs() - 2.0).abs() < 1e-9);
    }
}

#[test]
fn speed_profile_is_trapezoidal_within_limits() {
    let lim = SpeedLimits {
        cruise_m_s: 5.0,
        accel_m_s2: 2.0,
        stop_turn_rad: 45f64.to_radians(),
        mass_kg: 1.5,
    };
    let wp = |x: f64, y: f64| Waypoint {
        position_m: Point3::new(x, y, 10.0),
        camera_dir: Vector3::new(0.0, 0.0, -1.0),
        image: true,
    };
    // 100 m straight: 2.5 s up, 2.5 s down (6.25 m each), 87.5 m at 5 m/s.
    let f = profile::fly(&[wp(0.0, 0.0), wp(50.0, 0.0), wp(100.0, 0.0)], &lim, 50.0);
    assert!(
        (f.duration_s - (5.0 + 87.5 / 5.0)).abs() < 1e-9,
        "{}",
        f.duration_s
    );
    assert!((profile::rest_to_rest_time_s(100.0, 5.0, 2.0) - f.duration_s).abs() < 1e-9);
    // Short leg: a triangle 2 √(l / a).
    assert!((profile::rest_to_rest_time_s(2.0, 5.0, 2.0) - 2.0).abs() < 1e-9);
    for s in &f.samples {
        assert!(s.velocity_m_s.norm() <= 5.0 + 1e-9);
        assert!(s.accel_m_s2.norm() <= 2.0 + 1e-9);
    }
    // A right-angle corner stops; a gentle one does not.
    let sharp = profile::fly(&[wp(0.0, 0.0), wp(20.0, 0.0), wp(20.0, 20.0)], &lim, 10.0);
    assert!(sharp.waypoint_speeds_m_s[1].abs() < 1e-12);
    let gentle = profile::fly(&[wp(0.0, 0.0), wp(20.0, 0.0), wp(40.0, 3.0)], &lim, 10.0);
    assert!(gentle.waypoint_speeds_m_s[1] > 2.0);
    assert!(gentle.duration_s < sharp.duration_s);
    // Hover energy: a still vehicle ∫‖T‖² = (m g)² t.
    let hover: Vec<PathSample> = (0..=10)
        .map(|i| PathSample {
            t_s: i as f64,
            position_m: Point3::new(0.0, 0.0, 5.0),
            velocity_m_s: Vector3::zeros(),
            camera_dir: Vector3::x(),
            thrust_n: 1.5 * 9.80665,
            tilt_rad: 0.0,
            rate_rad_s: 0.0,
        })
        .collect();
    assert!((metrics::energy_n2_s(&hover) - (1.5f64 * 9.80665).powi(2) * 10.0).abs() < 1e-6);
    assert_eq!(metrics::path_length_m(&hover), 0.0);
}

#[test]
fn metrics_on_a_plate_seen_by_known_cameras() {
    // A 4 m × 4 m plate at z = 0, points every 0.1 m, normals up, 1 m cells.
    let mut pts = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            pts.push(Point3::new(
                0.05 + 0.1 * i as f64,
                0.05 + 0.1 * j as f64,
                0.0,
            ));
        }
    }
    let normals = vec![Vector3::z(); pts.len()];
    let surface = build_surface(&pts, &normals, 1.0);
    assert!(surface.len() >= 16);
    let params = VisibilityParams {
        camera: Camera {
            // Half-width 1 m at 3 m below: x in [0.5, 2.5] for a camera at x = 1.5.
            hfov_rad: 2.0 * (1.0f64 / 3.0).atan(),
            vfov_rad: 170f64.to_radians(),
            min_range_m: 0.5,
            max_range_m: 50.0,
        },
        glance_max_rad: 80f64.to_radians(),
        hpr_gamma: 3.0,
        min_visible_fraction: 0.5,
        hpr_points_per_cell: 0,
    };
    let nadir = |x: f64, y: f64, z: f64| {
        Pose::look_at(Point3::new(x, y, z), Point3::new(x, y, 0.0)).expect("pose")
    };
    let strip = Pose {
        yaw_rad: std::f64::consts::FRAC_PI_2, // image width along x
        ..nadir(1.5, 2.0, 3.0)
    };
    let up = Pose::look_at(Point3::new(2.0, 2.0, 3.0), Point3::new(2.0, 2.0, 10.0)).expect("pose");
    let v: Vec<nalgebra::Vector3<f64>> = pts.iter().map(|p| p.coords).collect();
    let a = viewability_of_poses(&v, &surface, &[strip, up], &params, &[]);
    // Expected: the cells with at least half their points in x ∈ [0.5, 2.5].
    let expected: Vec<u32> = (0..surface.len())
        .filter(|&c| {
            let idx = surface.points_of(c);
            let inside = idx
                .iter()
                .filter(|&&i| (0.5..=2.5).contains(&pts[i as usize].x))
                .count();
            2 * inside >= idx.len()
        })
        .map(|c| c as u32)
        .collect();
    assert!(!expected.is_empty() && expected.len() < surface.len());
    assert_eq!(a.column(0), expected.as_slice(), "the strip camera");
    assert!(a.column(1).is_empty(), "looking up sees nothing");
    // Counts and coverage figures over the two cameras plus a second strip.
    let counts = metrics::cell_counts(
        surface.len(),
        vec![
            a.column(0).to_vec(),
            a.column(0).to_vec(),
            a.column(1).to_vec(),
        ],
    );
    assert_eq!(metrics::covered(&counts, 1), expected.len());
    assert_eq!(metrics::covered(&counts, 2), expected.len());
    assert_eq!(metrics::covered(&counts, 3), 0);
    // Line of sight: facing the target is −(1 − cos ψ); facing away 1 + cos ψ.
    let s = PathSample {
        t_s: 0.0,
        position_m: Point3::new(0.0, 0.0, 0.0),
        velocity_m_s: Vector3::zeros(),
        camera_dir: Vector3::x(),
        thrust_n: 0.0,
        tilt_rad: 0.0,
        rate_rad_s: 0.0,
    };
    let cos = 45f64.to_radians().cos();
    let t = Point3::new(10.0, 0.0, 0.0);
    assert!((metrics::los_value(cos, &t, &s) - (cos - 1.0)).abs() < 1e-12);
    let back = Point3::new(-10.0, 0.0, 0.0);
    assert!((metrics::los_value(cos, &back, &s) - (cos + 1.0)).abs() < 1e-12);
}

fn builtin() -> &'static Comparison {
    static C: OnceLock<Comparison> = OnceLock::new();
    C.get_or_init(
        || match scanplan::compare::run(&Mission::builtin(), &Silent) {
            Ok(c) => c,
            Err(e) => panic!("compare on the built-in scene: {e}"),
        },
    )
}

#[test]
fn builtin_comparison_has_ours_and_three_baselines() {
    let c = builtin();
    let names: Vec<&str> = c.rows.iter().map(|r| r.plan.as_str()).collect();
    assert_eq!(names, ["ours", "survey", "orbits", "structure_scan"]);
    eprintln!("{}", scanplan::compare::table_text(&c.rows));
    for r in &c.rows {
        for v in [
            r.coverage_1_pct,
            r.coverage_k_pct,
            r.path_length_m,
            r.flight_time_s,
            r.energy_n2_s,
            r.max_los_value,
            r.max_los_angle_deg,
            r.min_clearance_m,
        ] {
            assert!(v.is_finite(), "{r:?}");
        }
        assert!(
            r.images > 0 && r.flight_time_s > 0.0 && r.path_length_m > 0.0,
            "{r:?}"
        );
        assert!(r.coverage_k_pct <= r.coverage_1_pct);
        // Reconstructable needs 3 images within 60° of the normal: never more than seen once.
        assert!(
            r.reconstructable_pct > 0.0 && r.reconstructable_pct <= r.coverage_1_pct,
            "{r:?}"
        );
        assert!(r.cells == c.view_plan.surface.len());
        // A flight of t seconds costs at least hover thrust² × t… minus the
        // time spent accelerating downward; half of it is a safe floor.
        assert!(
            r.energy_n2_s > 0.5 * (1.5f64 * 9.8).powi(2) * r.flight_time_s,
            "{r:?}"
        );
    }
    // Waypoint flights keep the tilt of a + g within the vehicle's limit.
    for p in &c.plans[1..] {
        for s in &p.samples {
            assert!(
                s.tilt_rad <= c.limits.max_tilt_rad + 1e-9,
                "{} tilt {}",
                p.name,
                s.tilt_rad
            );
            assert!(s.velocity_m_s.norm() <= c.limits.max_speed_m_s + 1e-9);
        }
    }
    // Ours keeps the line of sight (SCvx constraint, verified) and its keep-outs.
    let ours = &c.rows[0];
    assert!(ours.max_los_value <= 1e-2, "{ours:?}");
    // The SCvx trajectory keeps out of the keep-out ellipsoids, which hold
    // the hulls inflated by their margin: its clearance to the raw hulls is
    // at least the smallest margin.
    let margin = c
        .scene
        .keep_outs
        .iter()
        .map(|k| k.margin_m)
        .fold(f64::INFINITY, f64::min);
    assert!(ours.min_clearance_m >= margin - 1e-3, "{ours:?}");
    // Nadir survey images cannot keep the target centre in a 45° cone from far away.
    assert!(c.rows[1].max_los_value > 0.0);
    let md = scanplan::compare::markdown(c);
    assert!(md.contains("| ours") && md.contains("| structure_scan"));
    let j = c.to_json();
    assert_eq!(j["rows"].as_array().map(|a| a.len()), Some(4));
    assert_eq!(j["ours_from_scvx"], true);
    // The aim is decided on the table: the baseline row with the most
    // coverage, its time and ours.
    let aim = c.aim().expect("baselines in the table");
    let best = c.rows[1..]
        .iter()
        .max_by(|a, b| a.coverage_1_pct.total_cmp(&b.coverage_1_pct))
        .expect("baselines");
    assert_eq!(aim.best_baseline, best.plan);
    assert_eq!(aim.baseline_coverage_pct, best.coverage_1_pct);
    assert_eq!(aim.baseline_time_s, best.flight_time_s);
    assert_eq!(aim.our_time_s, ours.flight_time_s);
    assert_eq!(j["aim"]["best_baseline"], best.plan.as_str());
    assert_aim_said_alike(c, &aim, "modelled");
}

/// The aim says the same words in the terminal, markdown and HTML reports,
/// only marked up differently.
fn assert_aim_said_alike(c: &Comparison, aim: &scanplan::compare::Aim, figures: &str) {
    use scanplan::compare::Markup;
    let plain = aim.sentence(Markup::Plain);
    let md = aim.sentence(Markup::Markdown);
    let html = aim.sentence(Markup::Html);
    assert!(
        plain.starts_with(&format!(
            "best baseline {} {:.2} %, ours {:.2} % in ",
            aim.best_baseline, aim.baseline_coverage_pct, aim.our_coverage_pct
        )) && plain.contains(" % of its flight time → "),
        "{plain}"
    );
    assert_eq!(md.replace(['`', '*'], ""), plain);
    let untagged = ["<code>", "</code>", "<b>", "</b>"]
        .iter()
        .fold(html.clone(), |s, t| s.replace(t, ""));
    assert_eq!(untagged, plain);
    let text = scanplan::compare::report_text(c);
    assert!(
        text.contains(&format!("aim ({figures}): {plain}\n")),
        "{text}"
    );
    let doc = scanplan::compare::markdown(c);
    assert!(doc.contains(&format!("{md}.\n")), "{doc}");
    let page = scanplan::report::html(c, &[]);
    assert!(page.contains(&format!("{html}.</p>")));
}

#[test]
fn builtin_ours_is_the_verified_scvx_plan() {
    let c = builtin();
    // plan::run converges and verifies on the built-in mission: ours is its
    // trajectory, not the waypoint fallback.
    let (traj, sampled) = match &c.ours.flight {
        Ok(f) => f,
        Err(e) => panic!("ours fell back to waypoints: {e}"),
    };
    assert!(traj.converged);
    assert!(c.aim().expect("baselines in the table").ours_from_scvx);
    assert_eq!(c.rows[0].plan, "ours");
    assert!(c.plans[0].description.contains("SCvx trajectory"));
    assert!(
        c.plans[0].waypoints.is_empty(),
        "no waypoint mission for ours"
    );
    // The convergence figure draws the real iteration log.
    assert_eq!(traj.history.len(), traj.iterations());
    assert!(traj.history.len() >= 2);
    // Flight time and energy are the optimised trajectory's: ∫ u₀² dt by the
    // trapezoid rule over its own nodes agrees with the samples' figure.
    let tf = traj.final_time_s();
    let ours = &c.rows[0];
    assert!(
        (ours.flight_time_s - tf).abs() < 1e-6,
        "{} vs {tf}",
        ours.flight_time_s
    );
    assert!((sampled.duration_s() - tf).abs() < 1e-6);
    let nodes_energy: f64 = (0..traj.segment_dt_s.len())
        .map(|k| {
            let (a, b) = (traj.controls[k][0], traj.controls[k + 1][0]);
            // FOH: ∫ (a + (b − a)s)² ds over [0, 1]
            traj.segment_dt_s[k] * (a * a + a * b + b * b) / 3.0
        })
        .sum();
    let rel = (ours.energy_n2_s - nodes_energy).abs() / nodes_energy;
    assert!(rel < 0.02, "energy {} vs {nodes_energy}", ours.energy_n2_s);
    // Body rates come from the state ω (not zero as for the point mass), and
    // stay within the vehicle's limit.
    let s = &c.plans[0].samples;
    let max_rate = s.iter().map(|x| x.rate_rad_s).fold(0.0, f64::max);
    assert!(
        max_rate > 1e-3 && max_rate <= c.limits.max_rate_rad_s * 1.02,
        "{max_rate}"
    );
    // Images: one per selected view, at the state the trajectory reaches at
    // its view node (position and body-x boresight), not the planned pose,
    // then the images in passing.
    let n = c.ours.views.len();
    assert_eq!(c.plans[0].images.len(), n + c.ours.in_passing_poses.len());
    assert_eq!(&c.plans[0].images[n..], &c.ours.in_passing_poses[..]);
    let mut reached: Vec<(usize, usize)> = traj
        .view_nodes
        .iter()
        .copied()
        .filter(|&(_, v)| v < c.ours.views.len())
        .collect();
    reached.sort();
    for (img, &(node, _)) in c.plans[0].images.iter().zip(&reached) {
        let x = &traj.states[node];
        let p = img.position();
        assert!((p - Point3::new(x[0], x[1], x[2])).norm() < 1e-9);
    }
    // Coverage is recomputed from those poses with the views stage's model.
    let a = scanplan::views::seen_by(&c.view_plan, &c.scene, &c.plans[0].images);
    let counts = metrics::cell_counts(c.view_plan.surface.len(), a.columns());
    assert_eq!(counts, c.plans[0].cell_counts);
    let planned: Vec<Pose> = c
        .ours
        .views
        .iter()
        .filter_map(|v| Pose::look_at(v.position_m, v.look_at_m))
        .collect();
    assert!(c.plans[0]
        .images
        .iter()
        .zip(&planned)
        .any(|(r, p)| (r.position() - p.position()).norm() > 1e-6
            || (r.yaw_rad - p.yaw_rad).abs() > 1e-6
            || (r.pitch_rad - p.pitch_rad).abs() > 1e-6));
}

fn mission_with(compare: &str) -> Result<Mission, scanplan::mission::MissionError> {
    let text = format!("name = \"t\"\n[scene]\nsource = \"builtin\"\n{compare}");
    Mission::from_toml_str(
        &text,
        std::path::Path::new("t.toml"),
        std::path::Path::new("."),
    )
}

#[test]
fn compare_section_is_strict_validated_and_used() {
    // Defaults when absent: QGC-like, standoff from the views section.
    let m = mission_with("").expect("mission");
    let d = BaselineParams::from_section(&m.compare, m.views.standoff_m, 2.0);
    assert_eq!(d, BaselineParams::defaults(m.views.standoff_m, 2.0));
    let m = mission_with(
        "[compare]\nsurvey_side_overlap_pct = 50.0\norbit_height_fractions = [0.5]\nstandoff_m = 3.0\norbit_step_deg = 30.0\n",
    )
    .expect("mission");
    let p = BaselineParams::from_section(&m.compare, m.views.standoff_m, 2.0);
    assert_eq!(p.survey_side_overlap, 0.5);
    assert_eq!(p.orbit_fractions, vec![0.5]);
    assert_eq!(p.standoff_m, 3.0);
    let wps = baselines::orbits(&square_footprint(), &p, Point3::new(-10.0, 3.0, 2.0));
    assert_eq!(wps.iter().filter(|w| w.image).count(), 12);
    for (body, field) in [
        (
            "survey_front_overlap_pct = 99.0",
            "compare.survey_front_overlap_pct",
        ),
        (
            "orbit_height_fractions = []",
            "compare.orbit_height_fractions",
        ),
        (
            "orbit_height_fractions = [0.5, -1.0]",
            "compare.orbit_height_fractions",
        ),
        ("orbit_step_deg = 0.0", "compare.orbit_step_deg"),
        ("standoff_m = 0.0", "compare.standoff_m"),
        ("survey_above_top_m = nan", "compare.survey_above_top_m"),
    ] {
        match mission_with(&format!("[compare]\n{body}\n")) {
            Err(e @ scanplan::mission::MissionError::Invalid { .. }) => {
                assert!(e.to_string().contains(field), "{body}: {e}")
            }
            other => panic!("{body}: {other:?}"),
        }
    }
    match mission_with("[compare]\nsurvey_overlap = 70.0\n") {
        Err(e @ scanplan::mission::MissionError::Parse { .. }) => {
            assert!(e.to_string().contains("survey_overlap"), "{e}")
        }
        other => panic!("unknown key accepted: {other:?}"),
    }
}

#[test]
fn cli_prints_an_error_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let m = dir.path().join("m.toml");
    std::fs::write(&m, "name = \"x\"\n[scene]\nsource = \"nope.ply\"\n").expect("write");
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_scanplan"))
        .arg("compare")
        .arg(&m)
        .output()
        .expect("run");
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("nope.ply"), "{err}");
    assert_eq!(err.matches("nope.ply").count(), 1, "{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

#[test]
fn builtin_report_files_are_real() {
    let c = builtin();
    let dir = tempfile::tempdir().expect("tempdir");
    let files = match scanplan::report::write_all(c, dir.path()) {
        Ok(f) => f,
        Err(e) => panic!("{e}"),
    };
    let html = std::fs::read_to_string(dir.path().join("report.html")).expect("html");
    assert!(html.contains("<table id=\"metrics\"") && html.contains("structure_scan"));
    // The 3D view: every plan a layer, its coverage per cell; a bounded cloud.
    let v = crate::report_view::view_data(&html);
    let layers = v["layers"].as_array().expect("layers");
    assert_eq!(layers.len(), 4, "ours and the three baselines");
    let cells = c.view_plan.surface.len();
    for (l, p) in layers.iter().zip(&c.plans) {
        assert_eq!(l["name"], p.name.as_str());
        assert_eq!(l["cell_counts"].as_array().map(Vec::len), Some(cells));
        assert_eq!(
            l["image_kind"].as_array().map(Vec::len),
            Some(p.images.len())
        );
    }
    let points = v["cloud"]["class"].as_array().map_or(0, Vec::len);
    assert!((5_000..=20_000).contains(&points), "{points} cloud points");
    for stem in [
        "scene_top",
        "scene_side",
        "line_of_sight",
        "dynamics",
        "coverage",
        "convergence",
    ] {
        let png = dir.path().join(format!("{stem}.png"));
        let bytes = std::fs::read(&png).expect("png");
        assert!(bytes.len() > 20_000, "{stem}.png is {} bytes", bytes.len());
        let img = image::load_from_memory(&bytes).expect("PNG decodes");
        assert!(img.width() >= 1000 && img.height() >= 700);
        let svg = std::fs::read_to_string(dir.path().join(format!("{stem}.svg"))).expect("svg");
        {
            assert!(
                svg.contains("<svg") && (svg.contains("<polyline") || svg.contains("<path")),
                "{stem}.svg"
            );
        }
        assert!(svg.contains("<text"), "{stem}.svg has labels");
        assert!(
            html.contains(&format!("<figure id=\"{stem}\">\n<svg")),
            "{stem} embedded"
        );
    }
    assert!(files.iter().any(|f| f.ends_with("compare.json")));
    let j: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("compare.json")).expect("json"),
    )
    .expect("valid json");
    assert_eq!(j["rows"][0]["plan"], "ours");
}

/// `compare --fly` on the built-in scene: every plan, ours and each baseline,
/// through the same mission builder, the emulator (PX4, 50×) and the capture
/// poses it reports.
#[test]
fn builtin_every_plan_flies_on_the_emulator() {
    use scanplan::compare::fly::{fly_all, FlyConfig};
    use scanplan::mavlink_out::Flavour;
    let mut c = builtin().clone();
    let mission = Mission::builtin();
    let cfg = FlyConfig {
        speedup: 50.0,
        ..FlyConfig::new(Flavour::Px4)
    };
    let flown = fly_all(&c, &mission, &cfg);
    c.flown = Some(flown.clone());
    eprintln!("{}", scanplan::compare::report_text(&c));
    assert_eq!(flown.len(), c.rows.len());
    let limit = mission.geofence.min_keep_out_clearance_m;
    for (r, f) in c.rows.iter().zip(&flown) {
        assert_eq!(f.plan, r.plan);
        let x = f
            .flown
            .as_ref()
            .unwrap_or_else(|| panic!("{}: not flown: {:?}", r.plan, f.error));
        // A trigger per image, and every one of them fired.
        assert_eq!(x.triggers, r.images, "{}", r.plan);
        assert_eq!(x.captures, r.images, "{}", r.plan);
        assert!(x.mission_items > 2 * r.images, "{}: {x:?}", r.plan);
        // The emulator flies no faster than the model's limit-speed profile
        // (a little slack for SCvx's own timing), and finishes.
        assert!(
            x.flight_time_s >= 0.8 * r.flight_time_s && x.flight_time_s <= 4.0 * r.flight_time_s,
            "{}: flown {:.1} s, modelled {:.1} s",
            r.plan,
            x.flight_time_s,
            r.flight_time_s
        );
        // Captures where they were planned: within the 1 m acceptance radius
        // (+ the position controller's lag), the path close to the model.
        assert!(x.capture_error_max_m <= 1.5, "{}: {x:?}", r.plan);
        assert!(
            x.tracking_max_m <= 8.0 && x.tracking_rms_m <= 2.0,
            "{}: {x:?}",
            r.plan
        );
        assert!(x.coverage_k_pct <= x.coverage_1_pct);
        if r.plan != "ours" {
            // The dry run's kernel on the planned poses is the modelled coverage.
            assert_eq!(x.planned_covered_1, r.covered_1, "{}", r.plan);
        }
        // Flown coverage near the modelled one. The survey's nadir images see
        // the target at their frustum edges, where a capture 1 m early along
        // the line (the acceptance radius, no hold) adds or loses whole wall
        // strips: measured +6.8 points (with a 1 s hold: equal, see the next
        // test); it must not lose coverage.
        let d = x.coverage_1_pct - r.coverage_1_pct;
        if r.plan == "survey" {
            assert!((-3.0..=10.0).contains(&d), "survey: Δ = {d:.1} points");
        } else if r.plan == "ours" {
            // ours' modelled row scores the body-fixed camera at the attitudes
            // SCvx reaches (axis up to view_look_deg off); the uploaded
            // mission aims the gimbal at the planned look-at points, which
            // sees at least as much (measured +8.1 points)
            assert!((-4.0..=15.0).contains(&d), "ours: Δ = {d:.1} points");
        } else {
            assert!(d.abs() <= 4.0, "{}: Δ = {d:.1} points", r.plan);
        }
        // The gate on the modelled flight: a plan inside a keep-out is refused
        // for it (and flown anyway); one that keeps its clearance is not.
        if r.min_clearance_m < limit - 0.05 {
            assert!(
                !f.gate.passed && f.gate.summary.contains("keep_out"),
                "{}: clearance {:.2} m but gate {:?}",
                r.plan,
                r.min_clearance_m,
                f.gate
            );
        }
        if f.gate.summary.contains("keep_out") {
            assert!(r.min_clearance_m < limit + 0.05, "{}: {:?}", r.plan, f.gate);
        }
    }
    assert!(flown[0].gate.passed, "ours: {:?}", flown[0].gate);
    let aim = c.aim_flown().expect("an aim on the flown figures");
    assert_eq!(
        aim.our_coverage_pct,
        flown[0].flown.as_ref().map_or(0.0, |x| x.coverage_1_pct)
    );
    let j = c.to_json();
    assert_eq!(j["flown"].as_array().map(|a| a.len()), Some(4));
    assert!(j["aim_flown"]["time_ratio"].as_f64().is_some());
    let md = scanplan::compare::markdown(&c);
    assert!(md.contains("## Flown on the emulator") && md.contains("refused: keep_out"));
    let figs: Vec<scanplan::report::Figure> = Vec::new();
    let html = scanplan::report::html(&c, &figs);
    assert!(html.contains("<table id=\"flown\">") && html.contains("Aim on the flown figures"));
    assert_aim_said_alike(&c, &aim, "flown");
}

/// A waypoint mission as the MAVLink stage takes it: the speed profile as a
/// sampled trajectory, one view event per image at its arrival, and the
/// mission builder's items: one NAV_WAYPOINT + gimbal + capture per image.
#[test]
fn waypoint_mission_becomes_a_trajectory_with_a_trigger_per_image() {
    use mavlink::dialects::ardupilotmega::MavCmd;
    use scanplan::compare::fly::waypoint_trajectory;
    use scanplan::frames::{Geodetic, LocalFrame};
    use scanplan::mavlink_out::{build_mission, Flavour, MissionConfig};
    let lim = SpeedLimits {
        cruise_m_s: 5.0,
        accel_m_s2: 3.0,
        stop_turn_rad: 45f64.to_radians(),
        mass_kg: 1.5,
    };
    let centre = Point3::new(0.0, 0.0, 5.0);
    // Home, then 8 images on a 20 m circle looking at the centre, then home.
    let home = Point3::new(-30.0, 0.0, 2.0);
    let mut wps = vec![Waypoint {
        position_m: home,
        camera_dir: Vector3::x(),
        image: false,
    }];
    for i in 0..8 {
        let a = std::f64::consts::PI + i as f64 * std::f64::consts::FRAC_PI_4 / 2.0;
        let p = Point3::new(20.0 * a.cos(), 20.0 * a.sin(), 5.0);
        wps.push(Waypoint {
            position_m: p,
            camera_dir: (centre - p).normalize(),
            image: true,
        });
    }
    wps.push(wps[0]);
    let flown = profile::fly(&wps, &lim, 10.0);
    let (traj, poses) = waypoint_trajectory(&flown);
    scanplan::mavlink_out::validate_trajectory(&traj).expect("a valid trajectory");
    assert_eq!(traj.views.len(), 8);
    assert_eq!(poses.len(), 8);
    assert!((traj.duration_s() - flown.duration_s).abs() < 0.2);
    for (k, v) in traj.views.iter().enumerate() {
        assert_eq!(v.view_id, k);
        // The view is where the profile is at that time, looking at the centre.
        let at = scanplan::mavlink_out::setpoints::sample_at(&traj, v.t_s);
        assert!((at.position_enu_m - v.position_enu_m).norm() < 0.05, "{k}");
        let dir = (v.look_at_enu_m - v.position_enu_m).normalize();
        assert!((dir - (centre - v.position_enu_m).normalize()).norm() < 1e-9);
        assert!((poses[k].position() - v.position_enu_m).norm() < 1e-12);
        // Heading = the camera's (horizontal here).
        let yaw = dir.y.atan2(dir.x);
        assert!(
            scanplan::frames::wrap_pi(at.yaw_enu_rad - yaw).abs() < 0.1,
            "{k}"
        );
    }
    for s in &traj.samples {
        // Body z along a + g ẑ.
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            s.attitude_wxyz[0],
            s.attitude_wxyz[1],
            s.attitude_wxyz[2],
            s.attitude_wxyz[3],
        ));
        let f = (s.accel_enu_m_s2 + Vector3::new(0.0, 0.0, 9.80665)).normalize();
        assert!((q * Vector3::z() - f).norm() < 1e-6);
    }
    let frame = LocalFrame::new(Geodetic {
        lat_deg: 47.6573,
        lon_deg: -122.3076,
        alt_amsl_m: 50.0,
    });
    let plan = build_mission(&traj, &frame, &MissionConfig::new(Flavour::Px4)).expect("a mission");
    assert_eq!(plan.count(MavCmd::MAV_CMD_IMAGE_START_CAPTURE), 8);
    assert_eq!(plan.count(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW), 8);
    assert_eq!(plan.view_waypoints.len(), 8);
    // Not held at: the waypoint leads its image by the acceptance radius
    // along the path (the autopilot completes it on entering the radius, so
    // the trigger fires at the image), or less before the next image.
    let r_acc = MissionConfig::new(Flavour::Px4).acceptance_radius_m;
    let mut led = 0;
    for (&w, v) in plan.view_waypoints.iter().zip(&traj.views) {
        let d = plan.waypoints_enu_m[w] - v.position_enu_m;
        assert!(d.norm() <= r_acc + 0.02, "{} m", d.norm());
        if d.norm() > 0.9 * r_acc {
            led += 1;
        }
    }
    assert!(
        led >= 4,
        "{led} of 8 image waypoints lead by the acceptance radius"
    );
    // Held at: the waypoint is the image position.
    let held = build_mission(
        &traj,
        &frame,
        &MissionConfig {
            hold_at_views_s: 1.0,
            ..MissionConfig::new(Flavour::Px4)
        },
    )
    .expect("a mission");
    for (&w, v) in held.view_waypoints.iter().zip(&traj.views) {
        assert!((held.waypoints_enu_m[w] - v.position_enu_m).norm() < 0.05);
    }
}

/// With a 1 s hold at every image waypoint the captures are where they were
/// planned, and the flown coverage of every baseline is the modelled one.
#[test]
fn builtin_baselines_held_at_their_images_fly_the_modelled_coverage() {
    use scanplan::compare::fly::{fly_all, FlyConfig};
    use scanplan::mavlink_out::Flavour;
    let c = builtin();
    let cfg = FlyConfig {
        speedup: 50.0,
        baseline_hold_s: 1.0,
        ..FlyConfig::new(Flavour::Px4)
    };
    let flown = fly_all(c, &Mission::builtin(), &cfg);
    for (r, f) in c.rows.iter().zip(&flown).skip(1) {
        let x = f
            .flown
            .as_ref()
            .unwrap_or_else(|| panic!("{}: not flown: {:?}", r.plan, f.error));
        eprintln!(
            "{}: captures {} / {}, error ≤ {:.2} m, coverage {:.1} % flown vs {:.1} % modelled, {:.1} s vs {:.1} s",
            r.plan, x.captures, r.images, x.capture_error_max_m, x.coverage_1_pct, r.coverage_1_pct,
            x.flight_time_s, r.flight_time_s
        );
        assert_eq!(x.captures, r.images);
        assert!(x.capture_error_max_m <= 0.6, "{}: {x:?}", r.plan);
        assert!(
            (x.coverage_1_pct - r.coverage_1_pct).abs() <= 1.0,
            "{}: {:.1} % flown vs {:.1} % modelled",
            r.plan,
            x.coverage_1_pct,
            r.coverage_1_pct
        );
        assert_eq!(x.hold_at_views_s, 1.0);
    }
}
