//! Scene stage on the built-in scene (with its ground truth) and on the ISPRS
//! ground-filter reference samples.

use nalgebra::Point3;
use scanplan::mission::{GroundSection, Mission, SceneSection};
use scanplan::scene::ground::{classification_errors, ground_indices};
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
    let t_building = scene.target.indices.iter().filter(|&&i| labels[i] == SyntheticLabel::Building).count();
    let building = labels.iter().filter(|&&l| l == SyntheticLabel::Building).count();
    let purity = t_building as f64 / scene.target.indices.len() as f64;
    let recall = t_building as f64 / building as f64;
    assert!(purity > 0.97, "target purity {purity:.3}");
    assert!(recall > 0.93, "target recall {recall:.3}");
    // The building's top (roof slab + chimney) is in the target box.
    let (lo, hi) = scene.target.cloud.bounds_m().unwrap();
    assert!(hi.z - lo.z > 9.0 && hi.x - lo.x > 24.0 && hi.y - lo.y > 20.0, "{lo:?} {hi:?}");
    // Outliers are gone.
    let noise = labels.iter().filter(|&&l| l == SyntheticLabel::Noise).count();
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
    assert!(tower_zone.contains(&Point3::new(-24.0 + 3.0 + 1.9, 16.0, 20.0)));
    assert!(!tower_zone.contains(&Point3::new(-24.0 + 3.0 + 2.6, 16.0, 20.0)));
    let obstacles = scene.keep_outs.iter().filter(|k| k.kind == KeepOutKind::Obstacle).count();
    assert!(obstacles >= 8, "{obstacles} obstacle zones (tower + 7 trees expected)");
}

#[test]
fn outward_normals_match_the_true_surfaces() {
    let syn = generate(7);
    let idx: Vec<usize> = (0..syn.cloud.len()).filter(|&i| syn.labels[i] == SyntheticLabel::Building).collect();
    let pts: Vec<Point3<f64>> = idx.iter().map(|&i| syn.cloud.positions_m[i]).step_by(2).collect();
    let truth: Vec<_> = idx.iter().map(|&i| syn.true_normals[i]).step_by(2).collect();
    let n = estimate_normals(&pts, 20, Orientation::Outward);
    let good = n
        .normals
        .iter()
        .zip(&truth)
        .filter(|(a, b)| a.dot(b) > 30f64.to_radians().cos())
        .count();
    let frac = good as f64 / pts.len() as f64;
    assert!(frac > 0.9, "only {:.1} % of normals within 30° of the outward truth", 100.0 * frac);
    // Without orientation about half would point inward somewhere: the sign matters.
    let raw = estimate_normals(&pts, 20, Orientation::None);
    let line_ok = raw.normals.iter().zip(&truth).filter(|(a, b)| a.dot(b).abs() > 30f64.to_radians().cos()).count();
    assert!(line_ok as f64 / pts.len() as f64 > 0.9);
}

fn isprs(sample: &str) -> (Vec<Point3<f64>>, Vec<Point3<f64>>) {
    // One fixed offset for both files, so coordinates match exactly.
    let all = read_cloud(&data(&format!("ground/{sample}-utm.pcd")), &ReadOptions { units_to_m: 1.0, offset: OffsetMode::Auto }).unwrap();
    let opts = ReadOptions { units_to_m: 1.0, offset: OffsetMode::Fixed(all.offset_m) };
    let gr = read_cloud(&data(&format!("ground/{sample}-utm-ground.pcd")), &opts).unwrap();
    (all.positions_m, gr.positions_m)
}

#[test]
fn pmf_pcl_variant_reproduces_pcl_on_isprs() {
    // PCL 1.13 with the tutorial settings: samp11 14.9 %, samp12 4.3 % total error.
    for (sample, pcl_total) in [("samp11", 14.9), ("samp12", 4.3)] {
        let (all, gr) = isprs(sample);
        let g = ground_indices(&all, &GroundSection::pcl_tutorial());
        let e = classification_errors(&all, &g, &gr, 0.01);
        assert!(e.reference_ground as f64 > 0.99 * gr.len() as f64, "reference matching failed");
        assert!((e.total_pct - pcl_total).abs() < 0.1, "{sample}: {e:?}");
    }
}

#[test]
fn pmf_grid_variant_beats_pcl_on_isprs() {
    for (sample, limit) in [("samp11", 10.0), ("samp12", 4.0)] {
        let (all, gr) = isprs(sample);
        let g = ground_indices(&all, &GroundSection::default());
        let e = classification_errors(&all, &g, &gr, 0.01);
        assert!(e.total_pct <= limit, "{sample}: {e:?}");
        assert!(e.type_i_pct < 15.0 && e.type_ii_pct < 15.0, "{sample}: {e:?}");
    }
}

#[test]
fn mission_typo_is_reported_with_line_and_key() {
    let text = "[origin]\nlat_deg = 47.0\nlon_deg = -122.0\nalt_m = 10.0\n\n[scene.ground]\ncell_size = 1.0\n";
    let err = Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("m.toml") && msg.contains("line 7") && msg.contains("cell_size"), "{msg}");
    let err = Mission::from_toml_str("[scene]\nvoxel_m = \"big\"\n", "m.toml".as_ref(), ".".as_ref()).unwrap_err();
    assert!(err.to_string().contains("line 2"), "{err}");
    let err = Mission::from_toml_str("[scene.ground]\ncell_m = -1.0\n", "m.toml".as_ref(), ".".as_ref()).unwrap_err();
    assert!(err.to_string().contains("scene.ground.cell_m"), "{err}");
    let err = Mission::from_toml_str("[scene.target]\nselect = \"nearest\"\n", "m.toml".as_ref(), ".".as_ref()).unwrap_err();
    assert!(err.to_string().contains("scene.target.point"), "{err}");
}
