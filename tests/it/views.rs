//! Views stage: hidden-point removal, glance angle, occlusion, candidates and
//! coverage on the built-in scene, bad input.

use std::sync::OnceLock;

use nalgebra::{Point3, Vector3};
use scanplan::cover::Method;
use scanplan::mission::{Mission, VehicleSection, ViewsSection};
use scanplan::scene::keepout::{keep_out_zone, KeepOutKind};
use scanplan::scene::pipeline::{process, Scene};
use scanplan::scene::synthetic::generate;
use scanplan::views::camera::{Camera, Pose};
use scanplan::views::candidates::{Candidate, CandidateKind};
use scanplan::views::export::coverage_counts;
use scanplan::views::hpr::{self, HprOutcome, HprScratch};
use scanplan::views::surface::build_surface;
use scanplan::views::visibility::{viewability, Occluder, VisibilityParams};
use scanplan::views::{self, ViewsError};

fn fibonacci_sphere(n: usize, centre: Vector3<f64>, r: f64) -> Vec<Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let s = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            centre + Vector3::new(s * phi.cos(), s * phi.sin(), z) * r
        })
        .collect()
}

#[test]
fn hpr_sphere_near_side_visible_far_side_hidden() {
    let centre = Vector3::new(10.0, 0.0, 0.0);
    let pts = fibonacci_sphere(4000, centre, 1.0);
    let c = Vector3::zeros();
    let mut s = HprScratch::default();
    let mut vis = Vec::new();
    assert_eq!(
        hpr::visible(&c, &pts, 2.0, &mut s, &mut vis),
        HprOutcome::Hull
    );
    let (mut near_vis, mut near, mut far_vis, mut far) = (0, 0, 0, 0);
    for (p, &v) in pts.iter().zip(&vis) {
        // The part of the sphere facing C within 60° of the line of sight
        // must be visible; the far hemisphere must be hidden.
        let n = (p - centre).normalize();
        let to_c = (c - p).normalize();
        if n.dot(&to_c) > 0.5 {
            near += 1;
            near_vis += v as usize;
        } else if p.x > centre.x {
            far += 1;
            far_vis += v as usize;
        }
    }
    assert!(
        near_vis as f64 > 0.95 * near as f64,
        "near {near_vis}/{near}"
    );
    assert_eq!(far_vis, 0, "far side: {far_vis}/{far} marked visible");
}

fn box_points(lo: Vector3<f64>, hi: Vector3<f64>, step: f64) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut out = Vec::new();
    let n = ((hi - lo) / step).map(|v| v.round() as usize);
    for axis in 0..3 {
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0.0, 1.0] {
            for i in 0..=n[a] {
                for j in 0..=n[b] {
                    let mut p = lo;
                    p[axis] = if side == 0.0 { lo[axis] } else { hi[axis] };
                    p[a] = lo[a] + (hi[a] - lo[a]) * i as f64 / n[a] as f64;
                    p[b] = lo[b] + (hi[b] - lo[b]) * j as f64 / n[b] as f64;
                    let mut nrm = Vector3::zeros();
                    nrm[axis] = if side == 0.0 { -1.0 } else { 1.0 };
                    out.push((p, nrm));
                }
            }
        }
    }
    out
}

#[test]
fn hpr_box_faces_toward_the_camera_visible_back_faces_hidden() {
    // A 2 m cube seen from the −x side, a little above: the −x and +z faces
    // are visible, the +x face (and inner parts of ±y? no: they face sideways)
    // is hidden.
    let pts = box_points(
        Vector3::new(8.0, -1.0, 0.0),
        Vector3::new(10.0, 1.0, 2.0),
        0.1,
    );
    let c = Vector3::new(0.0, 0.0, 4.0);
    let xs: Vec<Vector3<f64>> = pts.iter().map(|(p, _)| *p).collect();
    let mut s = HprScratch::default();
    let mut vis = Vec::new();
    assert_eq!(
        hpr::visible(&c, &xs, 2.0, &mut s, &mut vis),
        HprOutcome::Hull
    );
    let frac = |f: &dyn Fn(&Vector3<f64>, &Vector3<f64>) -> bool| {
        let sel: Vec<bool> = pts
            .iter()
            .zip(&vis)
            .filter(|((p, n), _)| f(p, n))
            .map(|(_, &v)| v)
            .collect();
        sel.iter().filter(|&&v| v).count() as f64 / sel.len() as f64
    };
    let front = frac(&|p, n| n.x < -0.5 && p.y.abs() < 0.95 && p.z > 0.05 && p.z < 1.95);
    let back = frac(&|p, n| n.x > 0.5 && p.y.abs() < 0.95 && p.z > 0.05 && p.z < 1.95);
    let top = frac(&|p, n| n.z > 0.5 && p.x > 8.05 && p.x < 9.95 && p.y.abs() < 0.95);
    let bottom = frac(&|p, n| n.z < -0.5 && p.x > 8.05 && p.x < 9.95 && p.y.abs() < 0.95);
    assert!(front > 0.9, "front face {front}");
    assert!(top > 0.8, "top face {top}");
    assert_eq!(back, 0.0, "back face {back}");
    assert_eq!(bottom, 0.0, "bottom face {bottom}");
}

#[test]
fn hpr_point_behind_a_wall_is_hidden() {
    // A 4 m × 4 m wall at x = 5 between the camera and a point at x = 8.
    let mut pts = Vec::new();
    for i in 0..=40 {
        for j in 0..=40 {
            pts.push(Vector3::new(
                5.0,
                -2.0 + 0.1 * i as f64,
                -2.0 + 0.1 * j as f64,
            ));
        }
    }
    let hidden = pts.len();
    pts.push(Vector3::new(8.0, 0.05, 0.05));
    // And one beside the wall, in plain sight.
    let seen = pts.len();
    pts.push(Vector3::new(8.0, 4.0, 0.0));
    let mut s = HprScratch::default();
    let mut vis = Vec::new();
    hpr::visible(&Vector3::zeros(), &pts, 2.0, &mut s, &mut vis);
    assert!(!vis[hidden], "point behind the wall marked visible");
    assert!(vis[seen], "point beside the wall marked hidden");
    let wall_vis = vis[..hidden].iter().filter(|&&v| v).count();
    assert!(
        wall_vis as f64 > 0.9 * hidden as f64,
        "wall {wall_vis}/{hidden}"
    );
}

fn plane_cells(normal: Vector3<f64>) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    // A 2 m × 2 m patch in the plane x = 10, 5 cm spacing.
    let mut p = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            p.push(Vector3::new(10.0, -1.0 + 0.05 * i as f64, 0.05 * j as f64));
        }
    }
    let n = vec![normal; p.len()];
    (p, n)
}

fn params() -> VisibilityParams {
    VisibilityParams {
        camera: Camera {
            hfov_rad: 80f64.to_radians(),
            vfov_rad: 60f64.to_radians(),
            min_range_m: 0.5,
            max_range_m: 50.0,
        },
        glance_max_rad: 60f64.to_radians(),
        hpr_gamma: 2.0,
        min_visible_fraction: 0.5,
        hpr_points_per_cell: 0,
    }
}

fn candidate_at(pos: Point3<f64>, aim: Point3<f64>) -> Candidate {
    Candidate {
        pose: Pose::look_at(pos, aim).unwrap(),
        look_at_m: aim.coords.into(),
        kind: CandidateKind::Hemisphere { index: 0 },
    }
}

#[test]
fn a_cell_past_the_glance_angle_is_not_counted() {
    // Patch normal −x (towards the origin side). A camera straight in front
    // sees it; one at 75° off the normal (glance max 60°) must not, although
    // the points themselves are in view and unoccluded; nor one at 75° on the
    // back side (the glance test is on the normal line, unsigned).
    let (p, n) = plane_cells(-Vector3::x());
    let pts: Vec<Point3<f64>> = p.iter().map(|v| Point3::from(*v)).collect();
    let surface = build_surface(&pts, &n, 4.0);
    assert_eq!(surface.len(), 1);
    let aim = Point3::new(10.0, 0.0, 1.0);
    let a = 75f64.to_radians();
    let front = candidate_at(Point3::new(4.0, 0.0, 1.0), aim);
    let oblique = candidate_at(Point3::new(10.0 - 6.0 * a.cos(), 6.0 * a.sin(), 1.0), aim);
    let behind = candidate_at(Point3::new(10.0 + 6.0 * a.cos(), -6.0 * a.sin(), 1.0), aim);
    let v = viewability(&p, &surface, &[front, oblique, behind], &params(), &[]);
    assert_eq!(v.column(0), &[0]);
    assert!(v.column(1).is_empty(), "seen at 75° from the normal");
    assert!(v.column(2).is_empty(), "seen at 75° from behind");
    assert_eq!(v.views_per_cell, vec![1]);
}

#[test]
fn an_obstacle_between_camera_and_cell_blocks_the_view() {
    let (p, n) = plane_cells(-Vector3::x());
    let pts: Vec<Point3<f64>> = p.iter().map(|v| Point3::from(*v)).collect();
    let surface = build_surface(&pts, &n, 4.0);
    // A 1 m cube at x = 6..7 in front of the patch.
    let cube: Vec<Point3<f64>> = box_points(
        Vector3::new(6.0, -0.5, 0.5),
        Vector3::new(7.0, 0.5, 1.5),
        0.25,
    )
    .into_iter()
    .map(|(p, _)| Point3::from(p))
    .collect();
    let zone = keep_out_zone(&cube, 1, KeepOutKind::Obstacle, 0.3).unwrap();
    let occ = [Occluder::of(&zone).unwrap()];
    let aim = Point3::new(10.0, 0.0, 1.0);
    let blocked = candidate_at(Point3::new(2.0, 0.0, 1.0), aim);
    let clear = candidate_at(Point3::new(4.0, 4.0, 1.0), aim);
    let v = viewability(&p, &surface, &[blocked, clear], &params(), &occ);
    assert!(v.column(0).is_empty(), "seen through the obstacle");
    assert_eq!(v.column(1), &[0]);
    assert_eq!(v.stats.rejected_occluded, 1);
}

pub struct Builtin {
    pub scene: Scene,
    pub plan: views::ViewPlan,
}

/// The built-in scene and its view plan, made once for the test binary.
pub fn builtin() -> &'static Builtin {
    static B: OnceLock<Builtin> = OnceLock::new();
    B.get_or_init(|| {
        let m = Mission::builtin();
        let scene = process("builtin".into(), generate(7).cloud, &m.scene).expect("scene");
        let plan = views::plan(&scene, &m.views, &m.vehicle).expect("views");
        Builtin { scene, plan }
    })
}

#[test]
fn builtin_candidates_are_outside_keep_outs_above_clearance_within_limits() {
    let b = builtin();
    let m = Mission::builtin();
    let s = b.plan.candidate_stats;
    assert!(s.kept > 50, "{s:?}");
    assert!(
        s.inside_keep_out > 0,
        "the tower or trees should remove some: {s:?}"
    );
    for c in &b.plan.candidates {
        let p = c.pose.position();
        for k in &b.scene.keep_outs {
            assert!(
                !k.contains(&p),
                "candidate {p:?} inside keep-out {}",
                k.cluster_id
            );
        }
        assert!(p.z >= b.scene.target_ground_z_m + m.vehicle.min_clearance_m);
        assert!(p.z <= m.vehicle.max_alt_m);
        let lo = m.vehicle.gimbal_pitch_min_deg.to_radians();
        let hi = m.vehicle.gimbal_pitch_max_deg.to_radians();
        assert!((lo - 1e-9..=hi + 1e-9).contains(&c.pose.pitch_rad));
    }
}

#[test]
fn builtin_most_cells_are_coverable() {
    let b = builtin();
    let v = &b.plan.viewability;
    let share = v.coverable_cells() as f64 / v.n_cells as f64;
    // The walls, roof and chimney are in the open; only cells under the roof
    // overhang (soffit) and wall feet behind trees may be unseen.
    assert!(
        share > 0.9,
        "coverable {:.1} % of {} cells",
        100.0 * share,
        v.n_cells
    );
    assert_eq!(v.stats.hull_failures, 0);
}

#[test]
fn zero_field_of_view_is_rejected_naming_the_field() {
    let text = "[views]\nhfov_deg = 0.0\n";
    let e = Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("views.hfov_deg") && msg.contains("is 0"),
        "{msg}"
    );
    let text = "[views]\nmax_range_m = 1.0\nmin_range_m = 2.0\n";
    let msg = Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("views.max_range_m"), "{msg}");
}

#[test]
fn a_target_no_candidate_can_see_gives_no_coverable_cell() {
    let b = builtin();
    // A camera whose range ends before the standoff: nothing is in range.
    let views = ViewsSection {
        max_range_m: 2.0,
        min_range_m: 0.5,
        ..ViewsSection::default()
    };
    match views::plan(&b.scene, &views, &VehicleSection::default()) {
        Err(ViewsError::NoCoverableCell { cells, candidates }) => {
            assert!(cells > 100 && candidates > 10)
        }
        other => panic!(
            "expected NoCoverableCell, got {:?}",
            other.map(|p| p.candidates.len())
        ),
    }
    // A flight ceiling below the ground: every candidate is dropped.
    let vehicle = VehicleSection {
        max_alt_m: -100.0,
        ..VehicleSection::default()
    };
    match views::plan(&b.scene, &ViewsSection::default(), &vehicle) {
        Err(e @ ViewsError::NoCandidates { .. }) => {
            assert!(e.to_string().contains("above vehicle.max_alt_m"), "{e}")
        }
        other => panic!(
            "expected NoCandidates, got {:?}",
            other.map(|p| p.candidates.len())
        ),
    }
}

#[test]
fn builtin_selection_covers_every_coverable_cell() {
    let b = builtin();
    let a = &b.plan.viewability;
    for method in [Method::Greedy, Method::Sip] {
        let sel = views::select(&b.plan, method, 1).expect("cover");
        let chosen: Vec<usize> = sel.columns.iter().map(|&j| j as usize).collect();
        let counts = coverage_counts(&b.plan, &chosen);
        for (i, (&got, &can)) in counts.iter().zip(&a.views_per_cell).enumerate() {
            assert_eq!(
                got > 0,
                can > 0,
                "{method}: cell {i} seen by {can} candidates, {got} selected"
            );
        }
        assert_eq!(sel.uncoverable_rows.len(), a.n_cells - a.coverable_cells());
        // Far fewer views than candidates.
        assert!(
            chosen.len() * 3 < a.n_candidates,
            "{method}: {} of {}",
            chosen.len(),
            a.n_candidates
        );
    }
}

#[test]
fn views_report_keeps_the_best_cover_among_the_methods_it_ran() {
    let b = builtin();
    let dir = tempfile::tempdir().unwrap();
    let (report, _) =
        views::write_report(&b.plan, 0.0, 1, Method::Greedy, true, dir.path()).unwrap();
    let fewest = report.comparison.iter().map(|r| r.views).min().unwrap();
    assert_eq!(report.selected.len(), fewest, "{:?}", report.comparison);
    let used = report
        .comparison
        .iter()
        .find(|r| r.method == report.method)
        .unwrap();
    assert_eq!(used.views, fewest);
}

#[test]
fn builtin_inner_wall_of_the_l_is_hidden_behind_the_other_wing() {
    // The L's inner wall x = 4 (facing west, y 4..16) seen from the south-west
    // at 3 m: every line of sight crosses the south wing (x −12..12, y −4..4,
    // 9 m high), and the glance angle (≈ 50°) alone would accept it, so only
    // hidden-point removal — with the default per-cell point cap — can reject
    // it. From the west, in the notch of the L, the same wall is in plain view.
    let b = builtin();
    let m = Mission::builtin();
    let cloud = &b.scene.target.cloud;
    let pts: Vec<Vector3<f64>> = cloud.positions_m.iter().map(|p| p.coords).collect();
    let surface = &b.plan.surface;
    let inner: Vec<u32> = surface
        .cells
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            let [x, y, z] = c.centroid_m;
            (x - 4.0).abs() < 0.6
                && c.normal[0] < -0.8
                && (5.5..14.5).contains(&y)
                && (1.0..8.0).contains(&z)
        })
        .map(|(i, _)| i as u32)
        .collect();
    assert!(inner.len() > 20, "{} inner-wall cells", inner.len());
    let (_, vp) = views::params(&m.views, &m.vehicle);
    assert_eq!(vp.hpr_points_per_cell, 4);
    let aim = Point3::new(4.0, 10.0, 3.0);
    let hidden = candidate_at(Point3::new(-16.0, -20.0, 3.0), aim);
    let open = candidate_at(Point3::new(-16.0, 10.0, 3.0), aim);
    let v = viewability(&pts, surface, &[hidden, open], &vp, &[]);
    let seen = |j: usize| {
        inner
            .iter()
            .filter(|c| v.column(j).binary_search(c).is_ok())
            .count()
    };
    assert_eq!(seen(0), 0, "inner wall seen through the south wing");
    assert!(
        seen(1) * 10 > inner.len() * 8,
        "only {} of {} seen from the notch",
        seen(1),
        inner.len()
    );
}

#[test]
fn builtin_two_coverage_sees_every_cell_twice_where_possible() {
    let b = builtin();
    let a = &b.plan.viewability;
    let one = views::select(&b.plan, Method::Greedy, 1).unwrap();
    let two = views::select(&b.plan, Method::Greedy, 2).unwrap();
    let chosen: Vec<usize> = two.columns.iter().map(|&j| j as usize).collect();
    let counts = coverage_counts(&b.plan, &chosen);
    for (i, (&got, &can)) in counts.iter().zip(&a.views_per_cell).enumerate() {
        assert!(
            got >= can.min(2),
            "cell {i}: {got} selected of {can} candidates"
        );
    }
    assert!(two.columns.len() > one.columns.len());
}

#[test]
fn builtin_views_are_deterministic() {
    let b = builtin();
    let m = Mission::builtin();
    let again = views::plan(&b.scene, &m.views, &m.vehicle).unwrap();
    assert_eq!(again.candidates, b.plan.candidates);
    assert_eq!(again.viewability, b.plan.viewability);
}

#[test]
fn builtin_hpr_agrees_with_a_z_buffer_and_errs_on_the_hidden_side() {
    // Reference visibility: a 400 × 300 depth buffer of *all* target points
    // per view; a point is visible when it is within 0.3 m of its pixel's
    // nearest depth. HPR at the default γ, on the per-cell-capped points the
    // stage uses, must rarely call a hidden point visible (that would claim
    // coverage that is not there) and must find a fair share of the visible
    // ones (it is conservative: γ = 2 misses about half, γ = 3 a third with
    // ~3× the false positives, γ = 4 nearly none but ~25 % false positives).
    let b = builtin();
    let cloud = &b.scene.target.cloud;
    let surface = &b.plan.surface;
    let m = Mission::builtin();
    let (_, vp) = views::params(&m.views, &m.vehicle);
    let all: Vec<Vector3<f64>> = cloud.positions_m.iter().map(|p| p.coords).collect();
    let (mut n_true, mut n_vis, mut n_fp) = (0usize, 0usize, 0usize);
    for j in [0usize, 10, 30, 60, 100, 150] {
        let cand = &b.plan.candidates[j];
        let c = Vector3::from(cand.pose.position_m);
        let (f, r, u) = cand.pose.axes();
        let fr = scanplan::views::camera::Frustum::new(&vp.camera, &cand.pose);
        let (w, h) = (400usize, 300usize);
        let th = (vp.camera.hfov_rad / 2.0).tan();
        let tv = (vp.camera.vfov_rad / 2.0).tan();
        let pix = |p: &Vector3<f64>| {
            let d = p - c;
            let z = d.dot(&f);
            let x = d.dot(&r) / (z * th);
            let y = d.dot(&u) / (z * tv);
            let px = (((x + 1.0) / 2.0 * w as f64) as usize).min(w - 1);
            let py = (((y + 1.0) / 2.0 * h as f64) as usize).min(h - 1);
            (py * w + px, d.norm())
        };
        let mut zb = vec![f64::INFINITY; w * h];
        for p in &all {
            if fr.contains(p) {
                let (k, d) = pix(p);
                zb[k] = zb[k].min(d);
            }
        }
        let mut sel = Vec::new();
        for ci in 0..surface.len() {
            let pts = surface.points_of(ci);
            let stride = pts.len().div_ceil(4).max(1);
            for &pi in pts.iter().step_by(stride) {
                let p = all[pi as usize];
                if fr.contains(&p) {
                    sel.push(p);
                }
            }
        }
        let truth: Vec<bool> = sel
            .iter()
            .map(|p| {
                let (k, d) = pix(p);
                d <= zb[k] + 0.3
            })
            .collect();
        let mut s = HprScratch::default();
        let mut vis = Vec::new();
        hpr::visible(&c, &sel, vp.hpr_gamma, &mut s, &mut vis);
        n_true += truth.iter().filter(|v| **v).count();
        n_vis += vis.iter().filter(|v| **v).count();
        n_fp += vis.iter().zip(&truth).filter(|(v, t)| **v && !**t).count();
    }
    let fp = n_fp as f64 / n_vis as f64;
    let recall = (n_vis - n_fp) as f64 / n_true as f64;
    assert!(
        fp < 0.06,
        "{:.1} % of HPR-visible points are hidden in the z-buffer",
        100.0 * fp
    );
    assert!(
        recall > 0.35,
        "HPR finds only {:.1} % of the z-buffer-visible points",
        100.0 * recall
    );
}

#[test]
fn pointing_margin_narrows_the_cover_matrix_but_not_the_scoring_model() {
    let b = builtin();
    let m = Mission::builtin();
    let views = ViewsSection {
        pointing_margin_deg: 8.0,
        ..m.views.clone()
    };
    let narrow = views::plan(&b.scene, &views, &m.vehicle).expect("views");
    assert_eq!(narrow.candidates.len(), b.plan.candidates.len());
    // the scoring model keeps the full field of view
    assert_eq!(narrow.visibility, b.plan.visibility);
    let model = views::visibility_model(&b.scene, &narrow);
    let (mut fewer, mut total_narrow, mut total_full, mut outside) = (0, 0, 0, 0);
    for j in (0..narrow.candidates.len()).step_by(5) {
        let col: Vec<u32> = narrow.viewability.column(j).to_vec();
        let full = model.cells_seen(&narrow.candidates[j].pose);
        assert_eq!(full, b.plan.viewability.column(j), "candidate {j}");
        // a cell counted with the narrowed frame is seen with the full one
        // (up to hidden-point removal on a smaller point set)
        outside += col
            .iter()
            .filter(|c| full.binary_search(c).is_err())
            .count();
        fewer += usize::from(col.len() < full.len());
        total_narrow += col.len();
        total_full += full.len();
    }
    assert!(
        fewer > 0 && total_narrow < total_full,
        "{total_narrow} vs {total_full}"
    );
    assert!(100 * outside <= total_narrow, "{outside} of {total_narrow}");
    // a margin that leaves no field of view is refused by name
    let text = "[views]\nvfov_deg = 20.0\npointing_margin_deg = 10.0\n";
    let msg = Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("views.pointing_margin_deg") && msg.contains("is 10"),
        "{msg}"
    );
}
