//! The photogrammetry check: the renderer against the visibility model's
//! projection, and COLMAP on a few rendered images.

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};

use scanplan::reconstruct::colmap::Colmap;
use scanplan::reconstruct::render::{Colouring, Intrinsics, SplatCloud};
use scanplan::reconstruct::{pairs, CheckSettings, Checker};
use scanplan::scene::cloud::PointCloud;
use scanplan::views::camera::{Camera, Frustum, Pose};

fn camera() -> Camera {
    Camera {
        hfov_rad: 84f64.to_radians(),
        vfov_rad: 66f64.to_radians(),
        min_range_m: 0.0,
        max_range_m: 1e6,
    }
}

#[test]
fn a_point_is_in_the_image_exactly_when_it_is_in_the_frustum() {
    let cam = camera();
    let intr = Intrinsics::of_camera(&cam, 640);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..200 {
        let pose = Pose {
            position_m: [
                rng.random_range(-5.0..5.0),
                rng.random_range(-5.0..5.0),
                rng.random_range(0.0..5.0),
            ],
            yaw_rad: rng.random_range(-3.1..3.1),
            pitch_rad: rng.random_range(-1.5..1.5),
        };
        let fr = Frustum::new(&cam, &pose);
        for _ in 0..50 {
            let p = Point3::new(
                rng.random_range(-20.0..20.0),
                rng.random_range(-20.0..20.0),
                rng.random_range(-5.0..15.0),
            );
            let in_frustum = fr.contains(&p.coords);
            let in_image = intr
                .project(&pose, &p)
                .is_some_and(|(u, v, _)| intr.inside(u, v));
            // Points within a hundredth of a pixel of the border may go either way.
            let near_border = intr.project(&pose, &p).is_some_and(|(u, v, _)| {
                u.abs() < 0.01
                    || v.abs() < 0.01
                    || (u - intr.width_px as f64).abs() < 0.01
                    || (v - intr.height_px as f64).abs() < 0.01
            });
            if !near_border {
                assert_eq!(in_frustum, in_image, "pose {pose:?}, point {p:?}");
            }
            if in_image {
                inside += 1;
            } else {
                outside += 1;
            }
        }
    }
    assert!(inside > 500 && outside > 500, "{inside} in, {outside} out");
}

#[test]
fn the_known_pose_is_colmaps_world_to_camera() {
    let pose = Pose::look_at(Point3::new(3.0, -2.0, 5.0), Point3::new(0.0, 1.0, 0.0)).unwrap();
    let (q, t) = Intrinsics::world_to_camera(&pose);
    // The camera centre maps to the origin, the look-at point onto +z.
    let c = q * Vector3::new(3.0, -2.0, 5.0) + t;
    assert!(c.norm() < 1e-12, "{c}");
    let target = q * Vector3::new(0.0, 1.0, 0.0) + t;
    assert!(
        target.x.abs() < 1e-12 && target.y.abs() < 1e-12 && target.z > 0.0,
        "{target}"
    );
    // World up is image up: y (down in the image) is negative for a point above.
    let above = q * Vector3::new(0.0, 1.0, 1.0) + t;
    assert!(above.y < 0.0, "{above}");
}

#[test]
fn the_render_shows_the_cells_the_visibility_model_sees_where_it_projects_them() {
    let b = crate::views::builtin();
    let model = scanplan::views::visibility_model(&b.scene, &b.plan);
    let intr = Intrinsics::of_camera(&b.plan.visibility.camera, 480);
    let cloud = SplatCloud::new(&b.scene.cloud, Colouring::Procedural);
    let target_to_scene = &b.scene.target.indices;
    let scene_pts = &b.scene.cloud.positions_m;
    let (mut checked, mut agree) = (0usize, 0usize);
    for cand in b
        .plan
        .candidates
        .iter()
        .step_by(b.plan.candidates.len().div_ceil(8))
    {
        let pose = cand.pose;
        let r = cloud.render(&intr, &pose);
        for &ci in &model.cells_seen(&pose) {
            let ci = ci as usize;
            checked += 1;
            // Some point of the cell: in the image, and the surfel there is
            // on the cell (not something in front of it).
            let ok = model.surface.points_of(ci).iter().any(|&ti| {
                let p = scene_pts[target_to_scene[ti as usize]];
                let Some((u, v, _)) = intr.project(&pose, &p) else {
                    return false;
                };
                if !intr.inside(u, v) {
                    return false;
                }
                let k = v as usize * intr.width_px as usize + u as usize;
                let s = r.pixel_surfel[k];
                s != u32::MAX && (scene_pts[s as usize] - p).norm() <= 2.0 * model.surface.cell_m
            });
            agree += usize::from(ok);
        }
    }
    assert!(checked > 500, "only {checked} cells seen");
    let share = agree as f64 / checked as f64;
    assert!(
        share >= 0.97,
        "{agree} of {checked} seen cells show in the render where projected"
    );
}

/// A textured open box (floor and three walls, 4 m) with the procedural
/// texture: enough structure for SIFT.
fn textured_box() -> PointCloud {
    let mut pts = Vec::new();
    let step = 0.02;
    let n = (4.0 / step) as i32;
    for i in 0..=n {
        for j in 0..=n {
            let (a, b) = (i as f64 * step - 2.0, j as f64 * step);
            pts.push(Point3::new(a, b - 2.0, 0.0)); // floor
            pts.push(Point3::new(a, 2.0, b)); // back wall
            pts.push(Point3::new(-2.0, a, b)); // left wall
            pts.push(Point3::new(2.0, a, b)); // right wall
        }
    }
    PointCloud::from_positions(pts)
}

#[test]
fn colmap_registers_a_short_arc_of_rendered_images_and_triangulates_at_the_planned_poses() {
    let colmap = match Colmap::locate(2) {
        Ok(c) => c,
        Err(e) => panic!("{e} (.ci/run installs it)"),
    };
    let cloud_pts = textured_box();
    let cloud = SplatCloud::new(&cloud_pts, Colouring::Own);
    assert!(!cloud.has_own_colours());
    let look = Point3::new(0.0, 0.5, 1.0);
    let poses: Vec<Pose> = (0..6)
        .map(|i| {
            let a = -0.5 + 0.2 * i as f64;
            Pose::look_at(Point3::new(3.5 * a.sin(), -3.0 * a.cos() + 0.5, 2.2), look).unwrap()
        })
        .collect();
    let settings = CheckSettings {
        width_px: 640,
        max_features: 2048,
        threads: 2,
        ..Default::default()
    };
    let ws = tempfile::tempdir().unwrap();
    let checker = Checker {
        cloud: &cloud,
        intrinsics: Intrinsics::of_camera(&camera(), settings.width_px),
        reference_m: &cloud_pts.positions_m,
        reference_normals: None,
        settings,
        colmap,
    };
    let r = match checker.check("arc", &poses, ws.path()) {
        Ok(r) => r,
        Err(e) => {
            let log = std::fs::read_to_string(ws.path().join("colmap.log")).unwrap_or_default();
            panic!("{e}\n---- colmap.log:\n{log}");
        }
    };
    eprintln!("{r:#?}");
    assert_eq!(r.pairs, 15, "6 images: all pairs");
    assert_eq!(r.free.registered, 6, "{:?}", r.free);
    assert_eq!(r.free.models, 1);
    // The free model, fitted onto the planned cameras, lands on them.
    assert!(r.free.alignment_rms_m.unwrap() < 0.05, "{:?}", r.free);
    assert!(r.known.points > 300, "{:?}", r.known);
    assert!(r.known.mean_reprojection_px < 1.5, "{:?}", r.known);
    // Points from the known poses lie on the box.
    assert!(
        r.known.quality.accuracy_median_m < 0.02,
        "{:?}",
        r.known.quality
    );
    assert!(ws.path().join("images/img_00005.png").exists());
}

#[test]
fn pairs_are_exhaustive_for_small_sets_and_co_visible_neighbours_for_large() {
    assert_eq!(pairs(&vec![vec![1u32]; 4], 2, 10).len(), 6);
    // 50 images along a strip: image i shows surfels i..i+5.
    let vis: Vec<Vec<u32>> = (0..50u32).map(|i| (i..i + 5).collect()).collect();
    let p = pairs(&vis, 2, 10);
    assert!(p.iter().all(|&(a, b)| b - a <= 2), "{p:?}");
    assert!(p.contains(&(0, 1)) && p.contains(&(48, 49)));
}
