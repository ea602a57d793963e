//! Scene-stage benchmarks on real data (`cargo bench --bench scene`).
//!
//! - PMF on ISPRS samp11 (38,010 points), PCL variant with PCL's tutorial
//!   settings and the default grid variant;
//! - PCA normals with k = 30 on the lion cloud voxel-downsampled to ~170 k
//!   points (the figure PCL and Open3D are compared with in the README);
//! - the whole scene stage on the built-in scene.

use std::sync::OnceLock;

use nalgebra::Point3;
use scanplan::mission::{GroundSection, SceneSection};
use scanplan::scene::io::{read_cloud, ReadOptions};
use scanplan::scene::normals::{estimate_normals, Orientation};
use scanplan::scene::{filter, ground, pipeline, synthetic};

fn data(rel: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")).join(rel)
}

fn samp11() -> &'static Vec<Point3<f64>> {
    static C: OnceLock<Vec<Point3<f64>>> = OnceLock::new();
    C.get_or_init(|| {
        read_cloud(&data("ground/samp11-utm.pcd"), &ReadOptions::default())
            .unwrap()
            .positions_m
    })
}

/// The lion voxel-downsampled to about 170 k points.
fn lion_170k() -> &'static Vec<Point3<f64>> {
    static C: OnceLock<Vec<Point3<f64>>> = OnceLock::new();
    C.get_or_init(|| {
        let c = read_cloud(
            &data("scenes/lion_takanawa.copc.laz"),
            &ReadOptions::default(),
        )
        .unwrap();
        let d = filter::voxel_downsample(&c, 0.0135);
        eprintln!("lion downsampled: {} points", d.len());
        d.positions_m
    })
}

#[divan::bench(sample_count = 10)]
fn pmf_samp11_pcl_variant() -> usize {
    ground::ground_indices(samp11(), &GroundSection::pcl_tutorial()).len()
}

#[divan::bench(sample_count = 10)]
fn pmf_samp11_grid_variant() -> usize {
    ground::ground_indices(samp11(), &GroundSection::default()).len()
}

#[divan::bench(sample_count = 5)]
fn normals_k30_lion_170k_viewpoint() -> usize {
    let n = estimate_normals(
        lion_170k(),
        30,
        Orientation::TowardViewpoint(Point3::new(0.0, 0.0, 50.0)),
    );
    n.normals.len()
}

#[divan::bench(sample_count = 5)]
fn normals_k30_lion_170k_outward_mst() -> usize {
    let n = estimate_normals(lion_170k(), 30, Orientation::Outward);
    n.normals.len()
}

#[divan::bench(sample_count = 3)]
fn scene_stage_builtin() -> usize {
    let syn = synthetic::generate(7);
    pipeline::process("builtin".into(), syn.cloud, &SceneSection::default())
        .unwrap()
        .keep_outs
        .len()
}

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 5)]
fn knn30_lion_170k_kdtree_one_thread() -> usize {
    let pts = lion_170k();
    let idx = scanplan::spatial::KdIndex::new(pts);
    pts.iter().map(|p| idx.nearest_k(p, 30).len()).sum()
}

#[divan::bench(sample_count = 5)]
fn knn30_lion_170k_voxel_one_thread() -> usize {
    let pts = lion_170k();
    let idx = scanplan::spatial::VoxelKnn::new(pts, 30);
    let (mut s, mut o) = (Vec::new(), Vec::new());
    pts.iter()
        .map(|p| {
            idx.nearest_k_into(p, 30, &mut s, &mut o);
            o.len()
        })
        .sum()
}
