//! Scene defaults for real scans: z = 0 on the ground the filter found,
//! LAS classes in target selection, whole clusters before ones cut by the
//! scan's edge, the same offset in every PLY, the top view, and a refusal in
//! user terms when nothing above the ground forms an object.

use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use scanplan::mission::{Mission, SceneSection, TargetSelect};
use scanplan::scene::export::{write_partial, write_scene};
use scanplan::scene::pipeline::{
    process, process_section, process_with, DatumRule, SceneError, ZDatum, CLASS_BUILDING,
};
use scanplan::scene::PointCloud;

/// A small deterministic jitter in [-a, a].
fn jitter(i: usize, a: f64) -> f64 {
    let h = (i as u64)
        .wrapping_mul(6_364_136_223_846_793_005)
        .rotate_left(29);
    ((h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * a
}

/// Flat ground at `ground_z` over 60 m × 60 m (0.3 m grid, 2 cm noise) and a
/// 10 m × 10 m × 10 m box building at the centre.
fn flat_scene(ground_z: f64) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    let n = 200;
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (-30.0 + 0.3 * i as f64, -30.0 + 0.3 * j as f64);
            if x.abs() < 5.2 && y.abs() < 5.2 {
                continue;
            }
            pts.push([x, y, ground_z + jitter(pts.len(), 0.02)]);
        }
    }
    for k in 0..=40 {
        let z = ground_z + 0.25 * k as f64;
        for s in 0..=40 {
            let t = -5.0 + 0.25 * s as f64;
            for p in [[t, -5.0], [t, 5.0], [-5.0, t], [5.0, t]] {
                pts.push([p[0], p[1], z]);
            }
        }
    }
    for a in 0..=40 {
        for b in 0..=40 {
            pts.push([
                -5.0 + 0.25 * a as f64,
                -5.0 + 0.25 * b as f64,
                ground_z + 10.0,
            ]);
        }
    }
    pts
}

fn write_xyz(path: &Path, pts: &[[f64; 3]]) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for p in pts {
        writeln!(f, "{} {} {}", p[0], p[1], p[2]).unwrap();
    }
}

fn file_mission(dir: &Path, cloud: &Path) -> Mission {
    let text = format!(
        "name = \"t\"\n[origin]\nlat_deg = 0.0\nlon_deg = 0.0\nalt_m = 0.0\n[scene]\nsource = \"{}\"\noffset = \"auto\"\n",
        cloud.file_name().unwrap().to_string_lossy()
    );
    Mission::from_toml_str(&text, &dir.join("m.toml"), dir).expect("mission")
}

#[test]
fn auto_offset_puts_z0_on_the_ground_and_a_low_outlier_does_not_move_it() {
    let dir = tempfile::tempdir().unwrap();
    let clean = flat_scene(102.37);
    // A multipath ghost 30 m under the ground: a clump of 400 points in a
    // 2 m × 2 m × 0.6 m box, dense enough to survive the statistical outlier
    // removal.
    let mut dirty = clean.clone();
    for k in 0..400 {
        dirty.push([
            25.0 + jitter(1_000_000 + 3 * k, 1.0),
            25.0 + jitter(1_000_001 + 3 * k, 1.0),
            72.37 + jitter(1_000_002 + 3 * k, 0.3),
        ]);
    }
    let mut scenes = Vec::new();
    for (name, pts) in [("clean.xyz", &clean), ("dirty.xyz", &dirty)] {
        let path = dir.path().join(name);
        write_xyz(&path, pts);
        let scene =
            process_section(&file_mission(dir.path(), &path).scene, dir.path()).expect("scene");
        scenes.push(scene);
    }
    let (clean, dirty) = (&scenes[0], &scenes[1]);
    // The ghost is still in the processed cloud: the test exercises it.
    let lowest = dirty.cloud.bounds_m().unwrap().0.z;
    assert!(
        lowest < -25.0,
        "lowest point {lowest} m: the ghost was removed"
    );
    for s in [clean, dirty] {
        // z = 0 is the ground: the offset's z is the ground's height in the
        // file, and the roof is 10 m above z = 0.
        assert!(
            (s.cloud.offset_m.z - 102.37).abs() < 0.011,
            "offset {:?}",
            s.cloud.offset_m
        );
        assert!(
            matches!(s.z_datum, ZDatum::Ground { .. }),
            "{:?}",
            s.z_datum
        );
        let (_, hi) = s.target.cloud.bounds_m().unwrap();
        assert!((hi.z - 10.0).abs() < 0.05, "roof at {} m", hi.z);
        assert!(
            s.target_ground_z_m.abs() < 0.05,
            "ground under the target {} m",
            s.target_ground_z_m
        );
        // source = offset + position, exactly as read.
        let p = s.target.cloud.positions_m[0];
        assert!((p.z + s.cloud.offset_m.z - 102.37).abs() < 10.01);
    }
    assert!((clean.cloud.offset_m.z - dirty.cloud.offset_m.z).abs() < 0.011);
    // Every PLY the stage writes carries the same, real offset.
    let out = dir.path().join("out");
    let files = write_scene(dirty, &out).expect("write");
    let offset_line = |p: &PathBuf| {
        let bytes = std::fs::read(p).unwrap();
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(600)]).to_string();
        head.lines()
            .find(|l| l.starts_with("comment offset_m"))
            .unwrap()
            .to_string()
    };
    let want = offset_line(&files.target_ply);
    assert!(want.contains("102.37"), "{want}");
    assert_eq!(offset_line(&files.ground_ply), want);
    assert_eq!(offset_line(&files.clusters_ply), want);
    // The top view is a PNG with the target drawn in red.
    let img = image::open(&files.top_view_png).expect("png").to_rgb8();
    assert_eq!(img.width(), 1400);
    let red = img
        .pixels()
        .filter(|p| p[0] > 200 && p[1] < 40 && p[2] < 40)
        .count();
    assert!(red > 500, "{red} red pixels");
}

#[test]
fn fixed_or_no_offset_keeps_the_source_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.xyz");
    write_xyz(&path, &flat_scene(50.0));
    let mut m = file_mission(dir.path(), &path);
    m.scene.offset = scanplan::mission::OffsetSpec::Mode("none".into());
    let s = process_section(&m.scene, &m.base_dir).expect("scene");
    assert_eq!(s.z_datum, ZDatum::Source);
    assert_eq!(s.cloud.offset_m, Vector3::zeros());
    assert!((s.target_ground_z_m - 50.0).abs() < 0.05);
}

/// Ground (class 2) over 80 m × 60 m, and boxes of points with a class each:
/// (centre x, centre y, half size, height, spacing, class).
fn classified(boxes: &[(f64, f64, f64, f64, f64, u8)]) -> PointCloud {
    let mut pos = Vec::new();
    let mut cls = Vec::new();
    for i in 0..=160 {
        for j in 0..=120 {
            pos.push(Point3::new(
                -40.0 + 0.5 * i as f64,
                -30.0 + 0.5 * j as f64,
                jitter(pos.len(), 0.02),
            ));
            cls.push(2);
        }
    }
    for &(cx, cy, h, top, step, class) in boxes {
        let n = (2.0 * h / step).round() as usize;
        let m = (top / step).round() as usize;
        for a in 0..=n {
            for b in 0..=n {
                for c in 1..=m {
                    // Surface points only (walls and roof).
                    if a == 0 || b == 0 || a == n || b == n || c == m {
                        pos.push(Point3::new(
                            cx - h + step * a as f64,
                            cy - h + step * b as f64,
                            step * c as f64,
                        ));
                        cls.push(class);
                    }
                }
            }
        }
    }
    PointCloud {
        positions_m: pos,
        classes: Some(cls),
        ..PointCloud::default()
    }
}

fn quick_section() -> SceneSection {
    let mut s = SceneSection {
        voxel_m: 0.0,
        ..SceneSection::default()
    };
    s.outliers.enabled = false;
    s
}

#[test]
fn largest_prefers_whole_buildings_over_trees_and_edge_cut_clusters() {
    // A dense tree clump (class 5, the most points), a building cut by the
    // scan's west edge (class 6, second), a whole building (class 6, third).
    let cloud = classified(&[
        (0.0, 0.0, 5.0, 9.0, 0.3, 5),
        (-38.0, 10.0, 6.0, 8.0, 0.5, 6),
        (20.0, -10.0, 5.0, 8.0, 0.5, 6),
    ]);
    let s = quick_section();
    let scene = process("t".into(), cloud.clone(), &s).expect("scene");
    // (points, main class, at the edge) per cluster.
    type Row = (usize, Option<(u8, f64)>, bool);
    let sizes: Vec<Row> = scene
        .clusters
        .iter()
        .map(|c| (c.points, c.main_class, c.at_edge))
        .collect();
    assert!(sizes.len() >= 3, "{sizes:?}");
    assert_eq!(sizes[0].1.map(|c| c.0), Some(5), "{sizes:?}");
    assert!(sizes[1].2 && !sizes[2].2, "{sizes:?}");
    let t = &scene.clusters[scene.target.cluster_ids[0]];
    assert_eq!(t.main_class.map(|c| c.0), Some(CLASS_BUILDING), "{t:?}");
    assert!(!t.at_edge, "{t:?}");
    assert!((t.centroid_m[0] - 20.0).abs() < 1.0, "{t:?}");
    assert!(scene.ground_vs_class.unwrap().class_ground_found > 0.9);

    // Without classes: the largest whole cluster (the tree), not the cut one.
    let mut bare = cloud.clone();
    bare.classes = None;
    let scene = process("t".into(), bare.clone(), &s).expect("scene");
    assert_eq!(scene.target.cluster_ids, vec![0]);

    // select = "class": the largest cluster of that class.
    let mut s5 = quick_section();
    s5.target.select = TargetSelect::Class;
    s5.target.class = 5;
    let scene = process("t".into(), cloud.clone(), &s5).expect("scene");
    assert_eq!(scene.target.cluster_ids, vec![0]);
    s5.target.class = 6;
    let scene = process("t".into(), cloud, &s5).expect("scene");
    let t = &scene.clusters[scene.target.cluster_ids[0]];
    assert!((t.centroid_m[0] - 20.0).abs() < 1.0, "{t:?}");
    // ... and a clear refusal on an unclassified cloud.
    let err = process("t".into(), bare, &s5).unwrap_err().to_string();
    assert!(err.contains("classified"), "{err}");
}

#[test]
fn a_scan_with_no_object_is_refused_in_user_terms_and_the_ground_is_written() {
    // Ground plus isolated points 1 m apart, 3 m up: no group of 30 at 0.6 m.
    let mut cloud = classified(&[]);
    let mut n = 0;
    for i in 0..20 {
        for j in 0..20 {
            cloud
                .positions_m
                .push(Point3::new(-10.0 + i as f64, -10.0 + j as f64, 3.0));
            n += 1;
        }
    }
    cloud.classes = None;
    let s = quick_section();
    let err = process_with("sparse.xyz".into(), cloud, &s, DatumRule::Ground).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, SceneError::NoClusters { .. }), "{text}");
    for want in [
        "sparse.xyz",
        &format!("the {n} points above the ground"),
        "at least 30 points",
        "largest group has 1 points",
        "median spacing between the points above the ground 1.00 m",
        "scene.cluster.tolerance_m",
        "scene.cluster.min_points",
    ] {
        assert!(text.contains(want), "missing {want:?} in: {text}");
    }
    assert!(!text.contains(&usize::MAX.to_string()), "{text}");
    assert!(!text.contains(&(usize::MAX / 2).to_string()), "{text}");
    let partial = err.partial().expect("partial scene");
    assert!(partial.ground.len() > 10_000);
    let dir = tempfile::tempdir().unwrap();
    let files = write_partial(partial, dir.path()).expect("write");
    assert_eq!(files.len(), 2);
    assert!(files.iter().all(|f| f.exists()));
}

#[test]
fn ahn3_largest_is_a_whole_building() {
    let m = Mission::from_file(
        &PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/missions")).join("ahn3.toml"),
    )
    .expect("mission");
    let scene = process_section(&m.scene, &m.base_dir).expect("ahn3 scene");
    let id = scene.target.cluster_ids[0];
    let t = &scene.clusters[id];
    let (k, share) = t.main_class.expect("classified");
    assert_eq!(k, CLASS_BUILDING, "{t:?}");
    assert!(share >= 0.5, "{t:?}");
    assert!(!t.at_edge, "{t:?}");
    // The file's ground class agrees with the filter where it says ground.
    let a = scene.ground_vs_class.expect("agreement");
    assert!(a.class_ground_found > 0.95, "{a:?}");
    // z = 0 on the ground (AHN3 is NAP metres; Delft's streets lie near 0).
    assert!(matches!(scene.z_datum, ZDatum::Ground { .. }));
    assert!(
        scene.target_ground_z_m.abs() < 1.5,
        "{}",
        scene.target_ground_z_m
    );
}
