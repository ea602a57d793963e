//! Scene stage on the built-in scene (with its ground truth) and on the ISPRS
//! ground-filter reference samples.

use std::path::PathBuf;

use nalgebra::Point3;
use scanplan::mission::{GroundSection, Mission, SceneSection};
use scanplan::scene::ground::{classification_errors, ground_indices, GroundErrors};
use scanplan::scene::io::{read_cloud, OffsetMode, ReadOptions};
use scanplan::scene::keepout::KeepOutKind;
use scanplan::scene::normals::{estimate_normals, Orientation};
use scanplan::scene::pipeline::process;
use scanplan::scene::synthetic::{generate, SyntheticLabel};

use crate::data;

#[test]
fn builtin_scene_is_deterministic_and_lidar_like() {
    let a = generate(7);
    let b = generate(7);
    assert_eq!(a.cloud, b.cloud);
    let c = generate(8);
    assert_ne!(a.cloud.positions_m[100], c.cloud.positions_m[100]);
    let n = a.cloud.len();
    assert!((100_000..400_000).contains(&n), "{n} points");
    let count = |l: SyntheticLabel| a.labels.iter().filter(|&&x| x == l).count();
    assert!(count(SyntheticLabel::Building) > 20_000);
    assert!(count(SyntheticLabel::Tower) > 2_000);
    assert!(count(SyntheticLabel::Noise) > 10);
    assert!((0..7).all(|t| count(SyntheticLabel::Tree(t)) > 300));
}

#[test]
fn builtin_pipeline_finds_building_ground_and_obstacles() {
    let syn = generate(7);
    let s = SceneSection::default();
    let scene = process("builtin".into(), syn.cloud.clone(), &s).expect("scene stage");
    // Map processed points back to labels through the nearest source point.
    let index = scanplan::spatial::KdIndex::new(&syn.cloud.positions_m);
    let label_of = |p: &Point3<f64>| syn.labels[index.nearest_k(p, 1)[0].0];
    let labels: Vec<SyntheticLabel> = scene.cloud.positions_m.iter().map(label_of).collect();
    // Ground: few misclassified points.
    let mut is_ground = vec![false; labels.len()];
    for &i in &scene.ground {
        is_ground[i] = true;
    }
    let wrong = (0..labels.len())
        .filter(|&i| is_ground[i] != (labels[i] == SyntheticLabel::Ground))
        .count();
    let err = 100.0 * wrong as f64 / labels.len() as f64;
    assert!(err < 2.0, "ground total error {err:.2} %");
    // Target is the building, the whole building.
    let t_building = scene
        .target
        .indices
        .iter()
        .filter(|&&i| labels[i] == SyntheticLabel::Building)
        .count();
    let building = labels
        .iter()
        .filter(|&&l| l == SyntheticLabel::Building)
        .count();
    let purity = t_building as f64 / scene.target.indices.len() as f64;
    let recall = t_building as f64 / building as f64;
    assert!(purity > 0.97, "target purity {purity:.3}");
    assert!(recall > 0.93, "target recall {recall:.3}");
    // The building's top (roof slab + chimney) is in the target box.
    let (lo, hi) = scene.target.cloud.bounds_m().unwrap();
    assert!(
        hi.z - lo.z > 9.0 && hi.x - lo.x > 24.0 && hi.y - lo.y > 20.0,
        "{lo:?} {hi:?}"
    );
    // Outliers are gone.
    let noise = labels
        .iter()
        .filter(|&&l| l == SyntheticLabel::Noise)
        .count();
    assert!(noise <= 3, "{noise} outliers survived");
    // Keep-outs: target first, the tower and every tree as obstacles.
    assert_eq!(scene.keep_outs[0].kind, KeepOutKind::Target);
    let tower_pts: Vec<Point3<f64>> = syn
        .cloud
        .positions_m
        .iter()
        .zip(&syn.labels)
        .filter(|(_, &l)| l == SyntheticLabel::Tower)
        .map(|(p, _)| *p)
        .collect();
    let tower_zone = scene
        .keep_outs
        .iter()
        .find(|k| k.kind == KeepOutKind::Obstacle && k.contains(&tower_pts[0]))
        .expect("a keep-out around the tower");
    let inside = tower_pts.iter().filter(|p| tower_zone.contains(p)).count();
    assert!(inside as f64 > 0.999 * tower_pts.len() as f64);
    assert!(tower_pts.iter().all(|p| tower_zone.ellipsoid.contains(p)));
    // The margin holds: a point 1.9 m outside the tank's side (margin 2 m) is inside.
    assert!(tower_zone.contains(&Point3::new(-24.0 + 3.0 + 1.9, 16.0, 15.0)));
    assert!(!tower_zone.contains(&Point3::new(-24.0 + 3.0 + 2.6, 16.0, 15.0)));
    let obstacles = scene
        .keep_outs
        .iter()
        .filter(|k| k.kind == KeepOutKind::Obstacle)
        .count();
    assert!(
        obstacles >= 8,
        "{obstacles} obstacle zones (tower + 7 trees expected)"
    );
}

#[test]
fn outward_normals_match_the_true_surfaces() {
    let syn = generate(7);
    let idx: Vec<usize> = (0..syn.cloud.len())
        .filter(|&i| syn.labels[i] == SyntheticLabel::Building)
        .collect();
    let pts: Vec<Point3<f64>> = idx
        .iter()
        .map(|&i| syn.cloud.positions_m[i])
        .step_by(2)
        .collect();
    let truth: Vec<_> = idx
        .iter()
        .map(|&i| syn.true_normals[i])
        .step_by(2)
        .collect();
    let n = estimate_normals(&pts, 20, Orientation::Outward);
    let good = n
        .normals
        .iter()
        .zip(&truth)
        .filter(|(a, b)| a.dot(b) > 30f64.to_radians().cos())
        .count();
    let frac = good as f64 / pts.len() as f64;
    let flipped = n
        .normals
        .iter()
        .zip(&truth)
        .filter(|(a, b)| a.dot(b) < -(30f64.to_radians().cos()))
        .count();
    // The rest (~12 %) sit on the roof slab's 0.3 m edges and corners, where a
    // 20-neighbour PCA blurs two faces together.
    assert!(
        frac > 0.8,
        "only {:.1} % of normals within 30° of the outward truth",
        100.0 * frac
    );
    let sign_ok = good as f64 / (good + flipped) as f64;
    assert!(
        sign_ok > 0.94,
        "{:.1} % of well-estimated normals point outward",
        100.0 * sign_ok
    );
    // Without orientation about half would point inward somewhere: the sign matters.
    let raw = estimate_normals(&pts, 20, Orientation::None);
    let line_ok = raw
        .normals
        .iter()
        .zip(&truth)
        .filter(|(a, b)| a.dot(b).abs() > 30f64.to_radians().cos())
        .count();
    assert!(line_ok as f64 / pts.len() as f64 > 0.8);
}

fn isprs(sample: &str) -> (Vec<Point3<f64>>, Vec<Point3<f64>>) {
    // One fixed offset for both files, so coordinates match exactly.
    let all = read_cloud(
        &data(&format!("ground/{sample}-utm.pcd")),
        &ReadOptions {
            units_to_m: 1.0,
            offset: OffsetMode::Auto,
        },
    )
    .unwrap();
    let opts = ReadOptions {
        units_to_m: 1.0,
        offset: OffsetMode::Fixed(all.offset_m),
    };
    let gr = read_cloud(&data(&format!("ground/{sample}-utm-ground.pcd")), &opts).unwrap();
    (all.positions_m, gr.positions_m)
}

/// The ground filter with settings `p` on ISPRS sample `sample`: its errors against the
/// reference ground (within 1 cm) and the reference's point count.
fn isprs_errors(sample: &str, p: &GroundSection) -> (GroundErrors, usize) {
    let (all, gr) = isprs(sample);
    let g = ground_indices(&all, p);
    (classification_errors(&all, &g, &gr, 0.01), gr.len())
}

#[test]
fn pmf_pcl_variant_reproduces_pcl_on_isprs() {
    // PCL 1.13 with the tutorial settings: samp11 14.9 %, samp12 4.3 % total error.
    for (sample, pcl_total) in [("samp11", 14.9), ("samp12", 4.3)] {
        let (e, reference_ground) = isprs_errors(sample, &GroundSection::pcl_tutorial());
        assert!(
            e.reference_ground as f64 > 0.99 * reference_ground as f64,
            "reference matching failed"
        );
        assert!((e.total_pct - pcl_total).abs() < 0.1, "{sample}: {e:?}");
    }
}

#[test]
fn pmf_grid_variant_beats_pcl_on_isprs() {
    for (sample, limit) in [("samp11", 10.0), ("samp12", 4.0)] {
        let (e, _) = isprs_errors(sample, &GroundSection::grid());
        assert!(e.total_pct <= limit, "{sample}: {e:?}");
        assert!(
            e.type_i_pct < 15.0 && e.type_ii_pct < 15.0,
            "{sample}: {e:?}"
        );
    }
}

#[test]
fn smrf_on_isprs() {
    // Measured: samp11 type I 6.68, type II 12.04, total 8.97 %; samp12 1.84,
    // 4.01, 2.90 % (all 15 samples: docs/ground.md).
    for (sample, max_i, max_ii, max_total) in
        [("samp11", 7.0, 12.5, 9.2), ("samp12", 2.1, 4.3, 3.1)]
    {
        let p = GroundSection::smrf();
        assert_eq!(p.variant, "smrf");
        let (e, _) = isprs_errors(sample, &p);
        assert!(
            e.type_i_pct <= max_i && e.type_ii_pct <= max_ii && e.total_pct <= max_total,
            "{sample}: {e:?}"
        );
    }
}

#[test]
fn mission_typo_is_reported_with_line_and_key() {
    let text = "[origin]\nlat_deg = 47.0\nlon_deg = -122.0\nalt_m = 10.0\n\n[scene.ground]\ncell_size = 1.0\n";
    let err = Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("m.toml") && msg.contains("line 7") && msg.contains("cell_size"),
        "{msg}"
    );
    // (mission text, what its error names)
    for (text, names) in [
        ("[scene]\nvoxel_m = \"big\"\n", "line 2"),
        ("[scene.ground]\ncell_m = -1.0\n", "scene.ground.cell_m"),
        (
            "[scene.target]\nselect = \"nearest\"\n",
            "scene.target.point",
        ),
    ] {
        let err = Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref()).unwrap_err();
        assert!(err.to_string().contains(names), "{text:?}: {err}");
    }
}

fn mission(name: &str) -> Mission {
    Mission::from_file(&PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/missions")).join(name))
        .expect("example mission")
}

#[test]
fn lion_statue_with_pedestal_is_the_target() {
    let scene = {
        let m = mission("lion.toml");
        scanplan::scene::pipeline::process_section(&m.scene, &m.base_dir)
    }
    .expect("lion scene");
    assert_eq!(scene.points_read, 341_989);
    let (lo, hi) = scene.target.cloud.bounds_m().unwrap();
    // Statue + pedestal: ~2.4 m × 3.7 m footprint, ~3.9 m tall; the walls and
    // bushes around it (x < -1, y > 2.4) stay out of the target.
    assert!(
        lo.x > -1.0 && hi.x < 1.8 && lo.y > -1.7 && hi.y < 2.4,
        "target box {lo:?} .. {hi:?}"
    );
    assert!(
        hi.z - lo.z > 3.5 && hi.z - lo.z < 4.5,
        "target height {}",
        hi.z - lo.z
    );
    // Measured 227 839 target points with the default `grid` (SMRF:
    // `lion_with_smrf_keeps_the_statue`), every ground point at most 0.66 m
    // above z = 0.
    assert_lion_statue_kept(&scene);
    let others = scene.clusters.len() - scene.target.cluster_ids.len();
    assert!(
        others >= 10,
        "only {others} non-target clusters (bushes, wall parts)"
    );
    assert!(scene.keep_outs.len() > others / 2);
    // Ground is below the pedestal top.
    assert!(scene.target_ground_z_m < lo.z + 0.5);
}

#[test]
fn lion_with_smrf_keeps_the_statue() {
    // SMRF at the lion's 0.25 m cells. Measured: 212 253 target points (the
    // statue and pedestal), every ground point at most 0.57 m above z = 0.
    // With the slope of the point test over ±1 cell SMRF took the statue's
    // base as ground (161 767 target points, ground up to 2 m above z = 0).
    let mut m = mission("lion.toml");
    m.scene.ground = GroundSection {
        cell_m: m.scene.ground.cell_m,
        ..GroundSection::smrf()
    };
    let scene =
        scanplan::scene::pipeline::process_section(&m.scene, &m.base_dir).expect("lion scene");
    let (lo, hi) = scene.target.cloud.bounds_m().unwrap();
    assert!(
        lo.x > -1.0 && hi.x < 1.8 && lo.y > -1.7 && hi.y < 2.4 && hi.z - lo.z > 3.5,
        "target box {lo:?} .. {hi:?}"
    );
    assert_lion_statue_kept(&scene);
}

/// The lion's statue is the target and not ground: more than 200 000 target
/// points, and every ground point within 1 m of the ground surface (z = 0).
fn assert_lion_statue_kept(scene: &scanplan::scene::pipeline::Scene) {
    assert!(
        scene.target.indices.len() > 200_000,
        "{} target points",
        scene.target.indices.len()
    );
    let top = scene
        .ground
        .iter()
        .map(|&i| scene.cloud.positions_m[i].z)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(top < 1.0, "a ground point {top:.2} m above z = 0");
}

#[test]
fn autzen_in_feet_gets_the_right_ground() {
    let m = mission("autzen.toml");
    let scene =
        scanplan::scene::pipeline::process_section(&m.scene, &m.base_dir).expect("autzen scene");
    let (lo, hi) = scene.cloud.bounds_m().unwrap();
    // The tile is ~1,000 ft (~300 m) across once in metres, not ~1,000 m.
    assert!(
        hi.x - lo.x > 200.0 && hi.x - lo.x < 400.0,
        "x extent {} m",
        hi.x - lo.x
    );
    // Compare with the file's own classification (class 2 = ground).
    let path = m.resolve(m.scene.source.path().as_ref().unwrap());
    let mut reader = las::Reader::from_path(&path).unwrap();
    let n = reader.header().number_of_points();
    let pd = reader.read_points(n).unwrap();
    let truth: Vec<Point3<f64>> = pd
        .x()
        .zip(pd.y())
        .zip(pd.z())
        .zip(pd.classification())
        .filter(|&(_, class)| class == 2)
        .map(|(((x, y), z), _)| {
            Point3::from(nalgebra::Vector3::new(x, y, z) * 0.3048 - scene.cloud.offset_m)
        })
        .collect();
    let e = classification_errors(&scene.cloud.positions_m, &scene.ground, &truth, 0.01);
    // The file labels only part of the bare earth as class 2 (the rest of the
    // open ground is left unclassified, class 1): every class-2 point must be
    // found as ground, and everything we call ground must lie at the
    // elevation of the class-2 surface nearby (measured: 95.0 % within 0.5 m).
    assert!(e.reference_ground > 20_000, "{e:?}");
    assert!(e.type_i_pct < 1.0, "{e:?}");
    let flat: Vec<Point3<f64>> = truth.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let index = scanplan::spatial::KdIndex::new(&flat);
    let (mut near, mut on_surface) = (0, 0);
    for &i in &scene.ground {
        let p = scene.cloud.positions_m[i];
        let nn = index.nearest_k(&Point3::new(p.x, p.y, 0.0), 4);
        if nn.iter().all(|&(_, d2)| d2 < 25.0) {
            near += 1;
            let z = nn.iter().map(|&(j, _)| truth[j].z).sum::<f64>() / nn.len() as f64;
            if (p.z - z).abs() < 1.0 {
                on_surface += 1;
            }
        }
    }
    let frac = on_surface as f64 / near as f64;
    assert!(
        near > 30_000 && frac > 0.95,
        "{on_surface} of {near} ground points within 1 m of the class-2 surface"
    );
}

#[test]
fn pipeline_target_normals_face_outward_on_every_wall() {
    // Each face of the building, by its true normal: the estimated normals must
    // point outward on all walls and the roof, not only on most points.
    let syn = generate(7);
    let scene = process(
        "builtin".into(),
        syn.cloud.clone(),
        &SceneSection::default(),
    )
    .unwrap();
    let index = scanplan::spatial::KdIndex::new(&syn.cloud.positions_m);
    let t = &scene.target.cloud;
    let est = t.normals.as_ref().unwrap();
    let mut faces: std::collections::BTreeMap<(i8, i8, i8), (usize, usize)> = Default::default();
    for (p, n) in t.positions_m.iter().zip(est) {
        let truth = syn.true_normals[index.nearest_k(p, 1)[0].0];
        let key = (
            truth.x.round() as i8,
            truth.y.round() as i8,
            truth.z.round() as i8,
        );
        let e = faces.entry(key).or_default();
        if n.dot(&truth) > 0.5 {
            e.0 += 1;
        } else if n.dot(&truth) < -0.5 {
            e.1 += 1;
        }
    }
    for dir in [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1)] {
        let (ok, flipped) = faces[&dir];
        assert!(
            ok > 1000 && (flipped as f64) < 0.02 * ok as f64,
            "face {dir:?}: {ok} outward, {flipped} inward"
        );
    }
    let (ok, flipped): (usize, usize) = faces.values().fold((0, 0), |a, v| (a.0 + v.0, a.1 + v.1));
    assert!(
        (flipped as f64) < 0.03 * (ok + flipped) as f64,
        "{flipped} of {} inward",
        ok + flipped
    );
}
