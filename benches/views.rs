//! Views-stage benchmarks (`cargo bench --bench views`).
//!
//! - visibility (frustum → HPR → glance → range → obstacle line of sight) of
//!   500 candidates against the lion's target downsampled to about 170 k
//!   points (voxel 10.8 mm), surface cells of 15 cm, the figure the README compares with Open3D's
//!   `hidden_point_removal` (~0.18 s CPU per view here, ~90 s for 500);
//! - the whole views stage (surface, candidates, visibility) on the built-in
//!   scene.

use std::sync::OnceLock;

use nalgebra::Vector3;
use scanplan::mission::{Mission, VehicleSection, ViewsSection};
use scanplan::scene::pipeline::{process, process_section, Scene};
use scanplan::scene::synthetic;
use scanplan::views::candidates::{self, Candidate, TargetFrame};
use scanplan::views::surface::{build_surface, Surface};
use scanplan::views::visibility::{viewability, Occluder, VisibilityParams};
use scanplan::views::{self, params};

fn lion_views() -> ViewsSection {
    ViewsSection {
        min_range_m: 0.5,
        max_range_m: 12.0,
        standoff_m: 2.0,
        ring_heights: vec![0.1, 0.3, 0.5, 0.7, 0.9, 1.1],
        ring_views: 70,
        sphere_views: 260,
        surface_spacing_m: 0.0,
        cell_m: 0.15,
        ..ViewsSection::default()
    }
}

struct Lion {
    pts: Vec<Vector3<f64>>,
    surface: Surface,
    candidates: Vec<Candidate>,
    params: VisibilityParams,
    occluders: Vec<Occluder>,
}

fn lion() -> &'static Lion {
    static L: OnceLock<Lion> = OnceLock::new();
    L.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/missions/lion.toml");
        let mut m = Mission::from_file(path.as_ref()).unwrap();
        m.scene.voxel_m = 0.0108;
        m.views = lion_views();
        let scene: Scene = process_section(&m.scene, &m.base_dir).unwrap();
        let cloud = &scene.target.cloud;
        let normals = cloud.normals.clone().unwrap();
        let surface = build_surface(&cloud.positions_m, &normals, m.views.cell_m);
        let zone = &scene.keep_outs[0];
        let frame = TargetFrame::of(zone, scene.target_ground_z_m);
        let (cp, vp) = params(&m.views, &VehicleSection::default());
        let (all, _) = candidates::generate(&frame, &surface, &scene.keep_outs, &cp);
        // 500 evenly strided over rings and hemisphere.
        let n = all.len();
        assert!(n >= 500, "only {n} candidates");
        let candidates: Vec<Candidate> = (0..500).map(|i| all[i * n / 500]).collect();
        eprintln!(
            "lion target: {} points, {} cells, {} candidates (of {n}), {} obstacles",
            cloud.len(),
            surface.len(),
            candidates.len(),
            scene.keep_outs.len() - 1
        );
        Lion {
            pts: cloud.positions_m.iter().map(|p| p.coords).collect(),
            surface,
            candidates,
            params: vp,
            occluders: views::occluders(&scene.keep_outs),
        }
    })
}

#[divan::bench(sample_count = 3)]
fn visibility_lion_170k_500_candidates() -> usize {
    let l = lion();
    let a = viewability(&l.pts, &l.surface, &l.candidates, &l.params, &l.occluders);
    a.nnz()
}

fn builtin_scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| {
        process(
            "builtin".into(),
            synthetic::generate(7).cloud,
            &Mission::builtin().scene,
        )
        .unwrap()
    })
}

#[divan::bench(sample_count = 3)]
fn views_stage_builtin() -> usize {
    let m = Mission::builtin();
    views::plan(builtin_scene(), &m.views, &m.vehicle)
        .unwrap()
        .viewability
        .nnz()
}

fn main() {
    divan::main();
}
