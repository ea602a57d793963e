//! The scene stage as one function: mission settings in, [`Scene`] out.
//!
//! read (or generate) → voxel downsample → statistical outlier removal →
//! ground removal (PMF) → Euclidean clusters of the rest → target selection →
//! outward normals on the target → keep-out zones of the target and of every
//! other cluster.

use std::path::PathBuf;

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use super::cloud::PointCloud;
use super::io::{read_cloud, CloudReadError, OffsetMode, ReadOptions};
use super::keepout::{keep_out_zone, KeepOut, KeepOutError, KeepOutKind};
use super::normals::{estimate_normals, Orientation};
use super::{cluster, filter, ground, synthetic};
use crate::mission::{Mission, OffsetSpec, SceneSection, SyntheticLayout, TargetSelect};
use crate::spatial::KdIndex;

/// Largest ground raster the PMF may allocate (cells).
const MAX_GROUND_CELLS: f64 = 5e7;

/// A failure of the scene stage.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The cloud file could not be read.
    #[error(transparent)]
    Read(#[from] CloudReadError),
    /// A processing step left no points.
    #[error("scene {source_name}: no points left after {step} ({before} before); check the {field} settings")]
    Emptied {
        /// Where the cloud came from.
        source_name: String,
        /// The step that removed everything.
        step: &'static str,
        /// Points before the step.
        before: usize,
        /// The mission field that controls the step.
        field: &'static str,
    },
    /// The ground raster would be too large for the cloud's extent.
    #[error("scene {source_name}: scene.ground.cell_m = {cell_m} m over a {:.0} m × {:.0} m cloud needs {cells:.3e} raster cells (limit 5e7); use a larger cell or check scene.units", extent_m[0], extent_m[1])]
    GroundRaster {
        /// Where the cloud came from.
        source_name: String,
        /// Cells needed.
        cells: f64,
        /// The cell size asked for.
        cell_m: f64,
        /// Extent of the cloud in x and y, metres.
        extent_m: [f64; 2],
    },
    /// No cluster passed the size limits.
    #[error("scene {source_name}: no cluster of {min_points}..={max_points} points among {points} non-ground points at tolerance {tolerance_m} m (scene.cluster)")]
    NoClusters {
        /// Where the cloud came from.
        source_name: String,
        /// Non-ground points.
        points: usize,
        /// Tolerance used.
        tolerance_m: f64,
        /// Size limits.
        min_points: usize,
        /// Size limits.
        max_points: usize,
    },
    /// The target rule matched no cluster.
    #[error("scene {source_name}: scene.target: {problem}")]
    NoTarget {
        /// Where the cloud came from.
        source_name: String,
        /// Why no cluster matched.
        problem: String,
    },
    /// A keep-out zone could not be built.
    #[error("scene {source_name}: keep-out zone: {source}")]
    KeepOut {
        /// Where the cloud came from.
        source_name: String,
        /// The hull error.
        source: KeepOutError,
    },
}

/// A cluster of non-ground points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cluster {
    /// Id: rank by size, 0 is the largest.
    pub id: usize,
    /// Indices into [`Scene::cloud`], ascending.
    #[serde(skip)]
    pub indices: Vec<usize>,
    /// Number of points.
    pub points: usize,
    /// Bounding box lower corner, local ENU metres.
    pub min_m: [f64; 3],
    /// Bounding box upper corner, local ENU metres.
    pub max_m: [f64; 3],
    /// Centroid, local ENU metres.
    pub centroid_m: [f64; 3],
}

/// The target: one cluster, or several merged.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Ids of the clusters it is made of (the chosen one first).
    pub cluster_ids: Vec<usize>,
    /// Indices into [`Scene::cloud`], ascending.
    pub indices: Vec<usize>,
    /// The target's points with outward unit normals.
    pub cloud: PointCloud,
    /// Per-point surface variation from the normal estimation.
    pub curvature: Vec<f64>,
}

/// Everything the scene stage produces. Frames: local ENU metres.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where the points came from (`builtin` or the file path).
    pub source_name: String,
    /// Points in the source.
    pub points_read: usize,
    /// The processed cloud (downsampled, outliers removed).
    pub cloud: PointCloud,
    /// Indices of ground points in `cloud`, ascending.
    pub ground: Vec<usize>,
    /// Clusters of non-ground points, largest first.
    pub clusters: Vec<Cluster>,
    /// The target.
    pub target: Target,
    /// Keep-out zones: the target's first, then every obstacle cluster.
    pub keep_outs: Vec<KeepOut>,
    /// Ground elevation estimate under the target (lowest ground point within
    /// 5 m of its footprint, or the target's lowest point), metres.
    pub target_ground_z_m: f64,
}

fn cluster_of(id: usize, indices: Vec<usize>, cloud: &PointCloud) -> Cluster {
    let pts: Vec<Point3<f64>> = indices.iter().map(|&i| cloud.positions_m[i]).collect();
    let (lo, hi) = pts.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let c = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / pts.len().max(1) as f64;
    Cluster {
        id,
        points: indices.len(),
        indices,
        min_m: lo.coords.into(),
        max_m: hi.coords.into(),
        centroid_m: c.into(),
    }
}

/// Loads the mission's cloud: the built-in scene or the file, re-centred.
pub fn load_cloud(mission: &Mission) -> Result<(String, PointCloud), SceneError> {
    let s = &mission.scene;
    match s.source.path() {
        None => Ok(match s.layout {
            SyntheticLayout::Builtin => ("builtin".into(), synthetic::generate(s.seed).cloud),
            SyntheticLayout::Random => (
                format!("builtin random layout, seed {}", s.seed),
                synthetic::generate_random(s.seed).cloud,
            ),
        }),
        Some(p) => {
            let path: PathBuf = mission.resolve(&p);
            let opts = ReadOptions {
                // Validated in Mission::validate.
                units_to_m: s.units.metres_per_unit().unwrap_or(1.0),
                offset: match &s.offset {
                    OffsetSpec::Fixed(v) => OffsetMode::Fixed(Vector3::from(*v)),
                    OffsetSpec::Mode(m) if m == "none" => OffsetMode::None,
                    OffsetSpec::Mode(_) => OffsetMode::Auto,
                },
            };
            let cloud = read_cloud(&path, &opts)?;
            Ok((path.display().to_string(), cloud))
        }
    }
}

/// Runs the scene stage on a mission.
pub fn process_mission(mission: &Mission) -> Result<Scene, SceneError> {
    let (name, cloud) = load_cloud(mission)?;
    process(name, cloud, &mission.scene)
}

/// Runs the scene stage on a cloud already in the local frame.
pub fn process(
    source_name: String,
    raw: PointCloud,
    s: &SceneSection,
) -> Result<Scene, SceneError> {
    let points_read = raw.len();
    let emptied = |step, before, field| SceneError::Emptied {
        source_name: source_name.clone(),
        step,
        before,
        field,
    };
    if raw.is_empty() {
        return Err(emptied("reading", 0, "scene.source"));
    }
    let mut cloud = filter::voxel_downsample(&raw, s.voxel_m);
    drop(raw);
    if s.outliers.enabled {
        let keep =
            filter::statistical_inliers(&cloud.positions_m, s.outliers.k, s.outliers.std_ratio);
        if keep.is_empty() {
            return Err(emptied("outlier removal", cloud.len(), "scene.outliers"));
        }
        cloud = cloud.select(&keep);
    }
    if s.ground.enabled {
        if let Some((lo, hi)) = cloud.bounds_m() {
            let cells =
                ((hi.x - lo.x) / s.ground.cell_m + 1.0) * ((hi.y - lo.y) / s.ground.cell_m + 1.0);
            if cells > MAX_GROUND_CELLS {
                return Err(SceneError::GroundRaster {
                    source_name,
                    cells,
                    cell_m: s.ground.cell_m,
                    extent_m: [hi.x - lo.x, hi.y - lo.y],
                });
            }
        }
    }
    let ground_idx = if s.ground.enabled {
        ground::ground_indices(&cloud.positions_m, &s.ground)
    } else {
        Vec::new()
    };
    let mut is_ground = vec![false; cloud.len()];
    for &i in &ground_idx {
        is_ground[i] = true;
    }
    let above: Vec<usize> = (0..cloud.len()).filter(|&i| !is_ground[i]).collect();
    if above.is_empty() {
        return Err(emptied("ground removal", cloud.len(), "scene.ground"));
    }
    let above_pts: Vec<Point3<f64>> = above.iter().map(|&i| cloud.positions_m[i]).collect();
    let c = &s.cluster;
    let clusters: Vec<Cluster> =
        cluster::euclidean_clusters(&above_pts, c.tolerance_m, c.min_points, c.max_points)
            .into_iter()
            .enumerate()
            .map(|(id, members)| {
                cluster_of(id, members.into_iter().map(|k| above[k]).collect(), &cloud)
            })
            .collect();
    if clusters.is_empty() {
        return Err(SceneError::NoClusters {
            source_name,
            points: above.len(),
            tolerance_m: c.tolerance_m,
            min_points: c.min_points,
            max_points: c.max_points,
        });
    }
    let chosen = select_target(&clusters, &cloud, s).map_err(|problem| SceneError::NoTarget {
        source_name: source_name.clone(),
        problem,
    })?;
    let mut ids = vec![chosen];
    if s.target.merge_within_m > 0.0 {
        let tpts: Vec<Point3<f64>> = clusters[chosen]
            .indices
            .iter()
            .map(|&i| cloud.positions_m[i])
            .collect();
        let tindex = KdIndex::new(&tpts);
        for cl in &clusters {
            if cl.id == chosen {
                continue;
            }
            let near = cl.indices.iter().any(|&i| {
                tindex
                    .nearest_k(&cloud.positions_m[i], 1)
                    .first()
                    .is_some_and(|&(_, d2)| d2.sqrt() <= s.target.merge_within_m)
            });
            if near {
                ids.push(cl.id);
            }
        }
    }
    let mut tidx: Vec<usize> = ids
        .iter()
        .flat_map(|&id| clusters[id].indices.iter().copied())
        .collect();
    tidx.sort_unstable();
    let mut tcloud = cloud.select(&tidx);
    let nrm = estimate_normals(&tcloud.positions_m, s.normals.k, Orientation::Outward);
    tcloud.normals = Some(nrm.normals);
    let target = Target {
        cluster_ids: ids.clone(),
        indices: tidx,
        cloud: tcloud,
        curvature: nrm.curvature,
    };
    let margin = s.keep_out.margin_m;
    let keep_err = |source| SceneError::KeepOut {
        source_name: source_name.clone(),
        source,
    };
    let mut keep_outs = vec![keep_out_zone(
        &target.cloud.positions_m,
        chosen,
        KeepOutKind::Target,
        margin,
    )
    .map_err(keep_err)?];
    for cl in &clusters {
        if ids.contains(&cl.id) || cl.points < s.keep_out.min_points.max(4) {
            continue;
        }
        let pts: Vec<Point3<f64>> = cl.indices.iter().map(|&i| cloud.positions_m[i]).collect();
        match keep_out_zone(&pts, cl.id, KeepOutKind::Obstacle, margin) {
            Ok(k) => keep_outs.push(k),
            // A cluster whose points are all identical has no volume to avoid.
            Err(KeepOutError::TooFewPoints { .. }) => {}
            Err(e) => return Err(keep_err(e)),
        }
    }
    let target_ground_z_m = ground_under(&cloud, &ground_idx, &target);
    Ok(Scene {
        source_name,
        points_read,
        cloud,
        ground: ground_idx,
        clusters,
        target,
        keep_outs,
        target_ground_z_m,
    })
}

fn ground_under(cloud: &PointCloud, ground: &[usize], target: &Target) -> f64 {
    let Some((lo, hi)) = target.cloud.bounds_m() else {
        return 0.0;
    };
    let near = ground
        .iter()
        .map(|&i| cloud.positions_m[i])
        .filter(|p| {
            p.x >= lo.x - 5.0 && p.x <= hi.x + 5.0 && p.y >= lo.y - 5.0 && p.y <= hi.y + 5.0
        })
        .map(|p| p.z)
        .fold(f64::INFINITY, f64::min);
    if near.is_finite() {
        near
    } else {
        lo.z
    }
}

fn select_target(
    clusters: &[Cluster],
    cloud: &PointCloud,
    s: &SceneSection,
) -> Result<usize, String> {
    let t = &s.target;
    match t.select {
        TargetSelect::Largest => Ok(0),
        TargetSelect::Id => {
            let id = t.id.unwrap_or(0);
            if id < clusters.len() {
                Ok(id)
            } else {
                Err(format!(
                    "id = {id}, but there are only {} clusters (0..={})",
                    clusters.len(),
                    clusters.len() - 1
                ))
            }
        }
        TargetSelect::Nearest => {
            let q = Point3::from(t.point.unwrap_or([0.0; 3]));
            clusters
                .iter()
                .map(|c| {
                    let d = c
                        .indices
                        .iter()
                        .map(|&i| (cloud.positions_m[i] - q).norm_squared())
                        .fold(f64::INFINITY, f64::min);
                    (c.id, d)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(id, _)| id)
                .ok_or_else(|| "no clusters".to_string())
        }
        TargetSelect::Box => {
            let (lo, hi) = (t.box_min.unwrap_or([0.0; 3]), t.box_max.unwrap_or([0.0; 3]));
            let inside = |p: &Point3<f64>| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]);
            let best = clusters
                .iter()
                .map(|c| {
                    (
                        c.id,
                        c.indices
                            .iter()
                            .filter(|&&i| inside(&cloud.positions_m[i]))
                            .count(),
                    )
                })
                .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)));
            match best {
                Some((id, n)) if n > 0 => Ok(id),
                _ => Err(format!(
                    "no cluster has a point inside box_min {lo:?} .. box_max {hi:?}"
                )),
            }
        }
    }
}
