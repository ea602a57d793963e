//! Writing the scene stage's results: coloured PLY files of the ground, the
//! clusters and the target (with its normals), a JSON summary and the
//! keep-out zones as JSON. Every file is written atomically.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::Serialize;

use super::cloud::PointCloud;
use super::io::write_ply;
use super::keepout::{Cylinder, Ellipsoid, KeepOutKind};
use super::pipeline::{Cluster, GroundAgreement, Grounded, Scene, ZDatum};
pub use super::topview::palette;
use super::topview::write_top_view;
use crate::output::{write_json, OutputError};

/// One line per keep-out zone in the summary.
#[derive(Debug, Clone, Serialize)]
pub struct KeepOutSummary {
    /// Cluster id.
    pub cluster_id: usize,
    /// Target or obstacle.
    pub kind: KeepOutKind,
    /// Hull vertices.
    pub hull_vertices: usize,
    /// Half-spaces.
    pub half_spaces: usize,
    /// Bounding ellipsoid.
    pub ellipsoid: Ellipsoid,
    /// Bounding cylinder.
    pub cylinder: Cylinder,
}

/// The scene stage in numbers (what `scanplan scene` prints and writes to
/// `scene.json`). Local ENU metres.
#[derive(Debug, Clone, Serialize)]
pub struct SceneSummary {
    /// Source of the points.
    pub source: String,
    /// Offset subtracted from the source coordinates, metres (every PLY the
    /// stage writes carries it in its `comment offset_m` line).
    pub offset_m: [f64; 3],
    /// Where z = 0 is.
    pub z_datum: ZDatum,
    /// The ground filter against the file's ground class, when classified.
    pub ground_vs_class: Option<GroundAgreement>,
    /// Points read.
    pub points_read: usize,
    /// Points after downsampling and outlier removal.
    pub points_kept: usize,
    /// Ground points.
    pub ground_points: usize,
    /// Clusters, largest first.
    pub clusters: Vec<Cluster>,
    /// Cluster ids making up the target.
    pub target_cluster_ids: Vec<usize>,
    /// Target points.
    pub target_points: usize,
    /// Target bounding box lower corner.
    pub target_min_m: [f64; 3],
    /// Target bounding box upper corner.
    pub target_max_m: [f64; 3],
    /// Ground elevation under the target.
    pub target_ground_z_m: f64,
    /// Keep-out zones.
    pub keep_outs: Vec<KeepOutSummary>,
}

impl SceneSummary {
    /// Summarises a scene.
    pub fn of(scene: &Scene) -> Self {
        let (lo, hi) = scene
            .target
            .cloud
            .bounds_m()
            .unwrap_or((Point3::origin(), Point3::origin()));
        Self {
            source: scene.source_name.clone(),
            offset_m: scene.cloud.offset_m.into(),
            z_datum: scene.z_datum,
            ground_vs_class: scene.ground_vs_class,
            points_read: scene.points_read,
            points_kept: scene.cloud.len(),
            ground_points: scene.ground.len(),
            clusters: scene.clusters.clone(),
            target_cluster_ids: scene.target.cluster_ids.clone(),
            target_points: scene.target.indices.len(),
            target_min_m: lo.coords.into(),
            target_max_m: hi.coords.into(),
            target_ground_z_m: scene.target_ground_z_m,
            keep_outs: scene
                .keep_outs
                .iter()
                .map(|k| KeepOutSummary {
                    cluster_id: k.cluster_id,
                    kind: k.kind,
                    hull_vertices: k.hull_vertices_m.len(),
                    half_spaces: k.half_spaces.len(),
                    ellipsoid: k.ellipsoid,
                    cylinder: k.cylinder,
                })
                .collect(),
        }
    }
}

impl std::fmt::Display for SceneSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "scene: {}", self.source)?;
        writeln!(
            f,
            "  points read {}, kept {} (downsampled, outliers removed), ground {}",
            self.points_read, self.points_kept, self.ground_points
        )?;
        let [ox, oy, oz] = self.offset_m;
        match self.z_datum {
            ZDatum::Source => writeln!(f, "  offset [{ox}, {oy}, {oz}] m; z as in the source")?,
            ZDatum::Ground {
                points,
                above_lowest_m,
            } => writeln!(
                f,
                "  offset [{ox}, {oy}, {oz}] m; z = 0 is the ground surface (median height of the {points} ground points, {above_lowest_m:.2} m above the lowest point)"
            )?,
        }
        if let Some(a) = self.ground_vs_class {
            writeln!(
                f,
                "  ground filter vs LAS class 2: {:.1} % of the {} class-2 points found, {:.1} % of the {} found are class 2",
                100.0 * a.class_ground_found,
                a.class_ground,
                100.0 * a.filter_ground_in_class,
                a.filter_ground
            )?;
        }
        writeln!(f, "  clusters: {}", self.clusters.len())?;
        for c in self.clusters.iter().take(12) {
            let class = c
                .main_class
                .map(|(k, share)| format!("  class {k} {:.0} %", 100.0 * share))
                .unwrap_or_default();
            writeln!(
                f,
                "    #{:<3} {:>8} pts  box [{:.1}, {:.1}, {:.1}] .. [{:.1}, {:.1}, {:.1}] m{class}{}",
                c.id,
                c.points,
                c.min_m[0],
                c.min_m[1],
                c.min_m[2],
                c.max_m[0],
                c.max_m[1],
                c.max_m[2],
                if c.at_edge { "  at the scan's edge" } else { "" }
            )?;
        }
        if self.clusters.len() > 12 {
            writeln!(f, "    ... {} more", self.clusters.len() - 12)?;
        }
        writeln!(
            f,
            "  target: clusters {:?}, {} pts, box [{:.1}, {:.1}, {:.1}] .. [{:.1}, {:.1}, {:.1}] m, ground z {:.2} m",
            self.target_cluster_ids,
            self.target_points,
            self.target_min_m[0],
            self.target_min_m[1],
            self.target_min_m[2],
            self.target_max_m[0],
            self.target_max_m[1],
            self.target_max_m[2],
            self.target_ground_z_m
        )?;
        let obstacles = self
            .keep_outs
            .iter()
            .filter(|k| k.kind == KeepOutKind::Obstacle)
            .count();
        write!(
            f,
            "  keep-outs: {} (target 1, obstacles {obstacles})",
            self.keep_outs.len()
        )
    }
}

/// The files written by [`write_scene`].
#[derive(Debug, Clone, Serialize)]
pub struct SceneFiles {
    /// Ground points PLY.
    pub ground_ply: PathBuf,
    /// Clusters PLY, one colour per cluster.
    pub clusters_ply: PathBuf,
    /// Target PLY with normals.
    pub target_ply: PathBuf,
    /// Summary JSON.
    pub summary_json: PathBuf,
    /// Keep-out zones JSON (hulls, half-spaces, ellipsoids, cylinders).
    pub keep_outs_json: PathBuf,
    /// Top view PNG (ground, clusters with ids and boxes, the target, scale).
    pub top_view_png: PathBuf,
}

fn painted(cloud: &PointCloud, indices: &[usize], colors: Vec<[u8; 3]>) -> PointCloud {
    let mut c = cloud.select(indices);
    c.colors = Some(colors);
    c.normals = None;
    c
}

/// Writes `ground.ply` and `top_view.png` of a scene stage that stopped
/// before choosing a target ([`super::pipeline::SceneError::partial`]), so the
/// user can see what the filter found. Returns the files written.
pub fn write_partial(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, OutputError> {
    let ground_ply = dir.join("ground.ply");
    let top_view_png = dir.join("top_view.png");
    write_ply(
        &ground_ply,
        &painted(
            &scene.cloud,
            &scene.ground,
            vec![[139, 115, 85]; scene.ground.len()],
        ),
    )?;
    write_top_view(scene, &top_view_png)?;
    Ok(vec![ground_ply, top_view_png])
}

/// Writes `ground.ply` (brown) and `non_ground.ply` (grey) of the ground
/// filter's split (`scanplan ground`) into `dir`. Returns the two files.
pub fn write_ground(g: &Grounded, dir: &Path) -> Result<[PathBuf; 2], OutputError> {
    let ground_ply = dir.join("ground.ply");
    let non_ground_ply = dir.join("non_ground.ply");
    let rest = g.non_ground();
    write_ply(
        &ground_ply,
        &painted(&g.cloud, &g.ground, vec![[139, 115, 85]; g.ground.len()]),
    )?;
    write_ply(
        &non_ground_ply,
        &painted(&g.cloud, &rest, vec![[170, 170, 170]; rest.len()]),
    )?;
    Ok([ground_ply, non_ground_ply])
}

/// Writes the scene's files into `dir`. Every PLY carries the cloud's offset.
pub fn write_scene(scene: &Scene, dir: &Path) -> Result<SceneFiles, OutputError> {
    let files = SceneFiles {
        ground_ply: dir.join("ground.ply"),
        clusters_ply: dir.join("clusters.ply"),
        target_ply: dir.join("target.ply"),
        summary_json: dir.join("scene.json"),
        keep_outs_json: dir.join("keep_outs.json"),
        top_view_png: dir.join("top_view.png"),
    };
    write_ply(
        &files.ground_ply,
        &painted(
            &scene.cloud,
            &scene.ground,
            vec![[139, 115, 85]; scene.ground.len()],
        ),
    )?;
    let mut cidx = Vec::new();
    let mut ccol = Vec::new();
    for c in &scene.clusters {
        let col = if scene.target.cluster_ids.contains(&c.id) {
            [230, 30, 30]
        } else {
            palette(c.id + 1)
        };
        for &i in &c.indices {
            cidx.push(i);
            ccol.push(col);
        }
    }
    write_ply(&files.clusters_ply, &painted(&scene.cloud, &cidx, ccol))?;
    write_ply(&files.target_ply, &scene.target.cloud)?;
    write_json(&files.summary_json, &SceneSummary::of(scene))?;
    write_json(&files.keep_outs_json, &scene.keep_outs)?;
    write_top_view(scene, &files.top_view_png)?;
    Ok(files)
}
