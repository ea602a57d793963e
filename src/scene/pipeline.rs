//! The scene stage as one function: mission settings in, [`Scene`] out.
//!
//! read (or generate) → voxel downsample → statistical outlier removal →
//! ground removal (PMF) → Euclidean clusters of the rest → target selection →
//! outward normals on the target → keep-out zones of the target and of every
//! other cluster.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use super::cloud::PointCloud;
use super::io::{read_cloud, CloudReadError, OffsetMode, ReadOptions};
use super::keepout::{keep_out_zone, KeepOut, KeepOutError, KeepOutKind};
use super::normals::{estimate_normals, Orientation};
use super::settings::{ClusterSection, OffsetSpec, SceneSection, SyntheticLayout, TargetSelect};
use super::{cluster, filter, ground, synthetic};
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
    #[error("scene {source_name}: no object to plan for: the {points} points above the ground form no group of at least {min_points} points{} at most {tolerance_m} m apart (the largest group has {largest} points; median spacing between the points above the ground {spacing_m:.2} m). Raise scene.cluster.tolerance_m above the spacing (e.g. {:.1}) or lower scene.cluster.min_points; ground.ply and top_view.png show what was found", max_text(*max_points), (2.5 * spacing_m).max(*tolerance_m * 1.5))]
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
        /// Points in the largest connected group found.
        largest: usize,
        /// Median distance from a point above the ground to its 4th nearest
        /// neighbour, metres.
        spacing_m: f64,
        /// What was found so far (ground, clusters none), for the user to look at.
        partial: Box<Scene>,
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

fn max_text(max_points: usize) -> String {
    if max_points >= usize::MAX / 2 {
        String::new()
    } else {
        format!(" (and at most {max_points}, scene.cluster.max_points)")
    }
}

impl SceneError {
    /// What the stage found before it failed (cloud, ground), when it got that
    /// far: the `scene` command writes it so the user can look.
    pub fn partial(&self) -> Option<&Scene> {
        match self {
            SceneError::NoClusters { partial, .. } => Some(partial),
            _ => None,
        }
    }
}

/// The ASPRS class of buildings (LAS classification 6).
pub const CLASS_BUILDING: u8 = 6;
/// The ASPRS class of ground points (LAS classification 2).
pub const CLASS_GROUND: u8 = 2;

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
    /// The most frequent LAS class among its points and that class's share
    /// (0..1), when the cloud is classified.
    pub main_class: Option<(u8, f64)>,
    /// Its 2-D box comes within the clustering tolerance of the cloud's 2-D
    /// box: the object probably goes on beyond the edge of the scan.
    pub at_edge: bool,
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
    /// Ground elevation estimate under the target: the lowest ground point
    /// within 5 m of its footprint that is not a low outlier (see
    /// [`robust_low_z`]), or the target's lowest point, metres.
    pub target_ground_z_m: f64,
    /// Where z = 0 is.
    pub z_datum: ZDatum,
    /// How the ground filter agrees with the file's ground class, when the
    /// cloud is classified.
    pub ground_vs_class: Option<GroundAgreement>,
}

/// Where z = 0 of the local frame is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum ZDatum {
    /// As read (`offset = "none"` or a fixed offset) or as generated (the
    /// built-in scene, whose ground passes through z = 0 at the origin).
    Source,
    /// `offset = "auto"`: z = 0 is the ground surface the filter found, the
    /// median height of its ground points (to the centimetre).
    Ground {
        /// Ground points the median was taken over.
        points: usize,
        /// How far the ground surface lies above the cloud's lowest point
        /// (after outlier removal), metres.
        above_lowest_m: f64,
    },
}

/// The ground filter's result against the LAS ground class (2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GroundAgreement {
    /// Points the file classes as ground.
    pub class_ground: usize,
    /// Points the filter found ground.
    pub filter_ground: usize,
    /// Of the file's ground points, the share the filter also found (0..1).
    pub class_ground_found: f64,
    /// Of the filter's ground points, the share the file classes as ground (0..1).
    pub filter_ground_in_class: f64,
}

fn cluster_of(
    id: usize,
    indices: Vec<usize>,
    cloud: &PointCloud,
    extent_m: &(Point3<f64>, Point3<f64>),
    edge_m: f64,
) -> Cluster {
    let pts: Vec<Point3<f64>> = indices.iter().map(|&i| cloud.positions_m[i]).collect();
    let (lo, hi) = pts.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let c = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / pts.len().max(1) as f64;
    let main_class = cloud.classes.as_ref().and_then(|cl| {
        let mut count = [0usize; 256];
        for &i in &indices {
            count[cl[i] as usize] += 1;
        }
        let (k, n) = count
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))?;
        (!indices.is_empty()).then(|| (k as u8, *n as f64 / indices.len() as f64))
    });
    let (elo, ehi) = extent_m;
    let at_edge = lo.x <= elo.x + edge_m
        || lo.y <= elo.y + edge_m
        || hi.x >= ehi.x - edge_m
        || hi.y >= ehi.y - edge_m;
    Cluster {
        id,
        points: indices.len(),
        indices,
        min_m: lo.coords.into(),
        max_m: hi.coords.into(),
        centroid_m: c.into(),
        main_class,
        at_edge,
    }
}

/// The lowest of `z_m` that is not a low outlier: values more than
/// max(1 m, 5 · 1.4826 · MAD) below the median are left out (MAD: the median
/// absolute deviation from the median). `None` when empty.
pub fn robust_low_z(z_m: &[f64]) -> Option<f64> {
    let med = median(z_m)?;
    let dev: Vec<f64> = z_m.iter().map(|z| (z - med).abs()).collect();
    let mad = median(&dev).unwrap_or(0.0);
    let floor = med - (5.0 * 1.4826 * mad).max(1.0);
    z_m.iter()
        .copied()
        .filter(|&z| z >= floor)
        .min_by(f64::total_cmp)
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut w = v.to_vec();
    let mid = w.len() / 2;
    let (_, m, _) = w.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// The ground surface's height: the median z of the ground points, with the
/// number of points it was taken over; `None` without ground points. A median
/// is moved by no minority of outliers, however far below or above.
pub fn ground_datum_z(cloud: &PointCloud, ground: &[usize]) -> Option<(f64, usize)> {
    let z: Vec<f64> = ground.iter().map(|&i| cloud.positions_m[i].z).collect();
    median(&z).map(|m| (m, z.len()))
}

/// The points' spacing: the median distance from a point to its 4th nearest
/// neighbour, metres (on at most ~20 000 points, evenly strided). The 4th, not
/// the 1st: airborne scans are dense along a scan line and sparse across, and
/// the nearest neighbour sees only the along-line spacing.
fn median_spacing_m(points_m: &[Point3<f64>]) -> f64 {
    if points_m.len() < 2 {
        return 0.0;
    }
    let index = KdIndex::new(points_m);
    let stride = (points_m.len() / 20_000).max(1);
    let d: Vec<f64> = points_m
        .iter()
        .step_by(stride)
        .filter_map(|p| index.nearest_k(p, 5).get(4).map(|&(_, d2)| d2.sqrt()))
        .collect();
    median(&d).unwrap_or(0.0)
}

/// Loads the cloud `s` names: the built-in scene or the file (a relative path
/// is relative to `base_dir`, the mission file's folder), re-centred.
pub fn load_cloud(s: &SceneSection, base_dir: &Path) -> Result<(String, PointCloud), SceneError> {
    match s.source.path() {
        None => Ok(match s.layout {
            SyntheticLayout::Builtin => ("builtin".into(), synthetic::generate(s.seed).cloud),
            SyntheticLayout::Random => (
                format!("builtin random layout, seed {}", s.seed),
                synthetic::generate_random(s.seed).cloud,
            ),
        }),
        Some(p) => {
            let path: PathBuf = if p.is_absolute() { p } else { base_dir.join(p) };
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

/// Runs the scene stage on the cloud `s` names ([`load_cloud`]; relative to
/// `base_dir`). With a cloud file and `offset = "auto"`, z = 0 is moved to the
/// ground surface the filter found ([`ZDatum::Ground`]).
pub fn process_section(s: &SceneSection, base_dir: &Path) -> Result<Scene, SceneError> {
    let (name, cloud) = load_cloud(s, base_dir)?;
    process_with(name, cloud, s, datum_rule(s))
}

/// Where [`process_with`] puts z = 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatumRule {
    /// Keep the cloud's frame.
    Keep,
    /// Move z = 0 to the ground surface (see [`ground_datum_z`]), the offset
    /// to the centimetre; the offset takes the difference.
    Ground,
}

/// Runs the scene stage on a cloud already in the local frame, keeping its
/// frame ([`DatumRule::Keep`]).
pub fn process(
    source_name: String,
    raw: PointCloud,
    s: &SceneSection,
) -> Result<Scene, SceneError> {
    process_with(source_name, raw, s, DatumRule::Keep)
}

/// The cloud after downsampling, outlier removal and the ground filter.
#[derive(Debug, Clone)]
pub struct Grounded {
    /// Where the cloud came from.
    pub source_name: String,
    /// Points read before downsampling.
    pub points_read: usize,
    /// The cloud, z = 0 placed by the [`DatumRule`].
    pub cloud: PointCloud,
    /// Indices of the ground points (ascending).
    pub ground: Vec<usize>,
    /// Where z = 0 is.
    pub z_datum: ZDatum,
}

impl Grounded {
    /// Indices of the points that are not ground (ascending).
    pub fn non_ground(&self) -> Vec<usize> {
        let mut is_ground = vec![false; self.cloud.len()];
        for &i in &self.ground {
            is_ground[i] = true;
        }
        (0..self.cloud.len()).filter(|&i| !is_ground[i]).collect()
    }
}

/// Runs the scene stage of [`process_section`] up to the ground filter
/// (`scanplan ground`): it needs no structure on the ground.
pub fn ground_section(s: &SceneSection, base_dir: &Path) -> Result<Grounded, SceneError> {
    let (name, cloud) = load_cloud(s, base_dir)?;
    ground_stage(name, cloud, s, datum_rule(s))
}

fn datum_rule(s: &SceneSection) -> DatumRule {
    match (&s.source.path(), &s.offset) {
        (Some(_), OffsetSpec::Mode(m)) if m == "auto" => DatumRule::Ground,
        _ => DatumRule::Keep,
    }
}

/// Downsampling, outlier removal, the ground filter and the z datum.
pub fn ground_stage(
    source_name: String,
    raw: PointCloud,
    s: &SceneSection,
    datum: DatumRule,
) -> Result<Grounded, SceneError> {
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
    let mut z_datum = ZDatum::Source;
    if datum == DatumRule::Ground {
        if let Some((z, points)) = ground_datum_z(&cloud, &ground_idx) {
            // The new offset to the centimetre, the points moved by exactly
            // the change.
            let lowest_z = cloud
                .positions_m
                .iter()
                .map(|p| p.z)
                .fold(f64::INFINITY, f64::min);
            let oz = ((cloud.offset_m.z + z) * 100.0).round() / 100.0;
            let dz = oz - cloud.offset_m.z;
            for p in &mut cloud.positions_m {
                p.z -= dz;
            }
            cloud.offset_m.z = oz;
            z_datum = ZDatum::Ground {
                points,
                above_lowest_m: z - lowest_z,
            };
        }
    }
    Ok(Grounded {
        source_name,
        points_read,
        cloud,
        ground: ground_idx,
        z_datum,
    })
}

/// Runs the scene stage on a cloud, z = 0 placed by `datum`: the ground
/// removed, what stands above it clustered, the target chosen (and merged
/// with its close neighbours), keep-outs round it and the other clusters.
pub fn process_with(
    source_name: String,
    raw: PointCloud,
    s: &SceneSection,
    datum: DatumRule,
) -> Result<Scene, SceneError> {
    let grounded = ground_stage(source_name, raw, s, datum)?;
    let ground_vs_class = ground_agreement(&grounded.cloud, &grounded.ground);
    let above = AboveGround::cluster(&grounded, &s.cluster)?;
    if above.clusters.is_empty() {
        return Err(no_clusters(grounded, above, &s.cluster, ground_vs_class));
    }
    let Grounded {
        source_name,
        points_read,
        cloud,
        ground: ground_idx,
        z_datum,
    } = grounded;
    let clusters = above.clusters;
    let chosen = select_target(&clusters, &cloud, s).map_err(|problem| SceneError::NoTarget {
        source_name: source_name.clone(),
        problem,
    })?;
    let ids = merged_target_ids(&clusters, &cloud, chosen, s.target.merge_within_m);
    let target = target_of(&clusters, &cloud, &ids, s.normals.k);
    let keep_outs =
        keep_outs_of(&target, &clusters, &cloud, chosen, &ids, s).map_err(|source| {
            SceneError::KeepOut {
                source_name: source_name.clone(),
                source,
            }
        })?;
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
        z_datum,
        ground_vs_class,
    })
}

/// What stands above the ground, clustered.
struct AboveGround {
    /// Indices of the points that are not ground (ascending).
    indices: Vec<usize>,
    /// Their positions, metres.
    points_m: Vec<Point3<f64>>,
    /// The clusters of an accepted size, ids in order.
    clusters: Vec<Cluster>,
    /// Points of the largest cluster of any size.
    largest: usize,
}

impl AboveGround {
    /// The points of `g` off its ground, in Euclidean clusters by `c`; an
    /// error if the ground is all there is.
    fn cluster(g: &Grounded, c: &ClusterSection) -> Result<Self, SceneError> {
        let cloud = &g.cloud;
        let mut is_ground = vec![false; cloud.len()];
        for &i in &g.ground {
            is_ground[i] = true;
        }
        let indices: Vec<usize> = (0..cloud.len()).filter(|&i| !is_ground[i]).collect();
        if indices.is_empty() {
            return Err(SceneError::Emptied {
                source_name: g.source_name.clone(),
                step: "ground removal",
                before: cloud.len(),
                field: "scene.ground",
            });
        }
        let points_m: Vec<Point3<f64>> = indices.iter().map(|&i| cloud.positions_m[i]).collect();
        let groups = cluster::euclidean_clusters(&points_m, c.tolerance_m, 1, usize::MAX);
        let largest = groups.first().map_or(0, Vec::len);
        let extent = cloud
            .bounds_m()
            .unwrap_or((Point3::origin(), Point3::origin()));
        let clusters: Vec<Cluster> = groups
            .into_iter()
            .filter(|g| g.len() >= c.min_points && g.len() <= c.max_points)
            .enumerate()
            .map(|(id, members)| {
                cluster_of(
                    id,
                    members.into_iter().map(|k| indices[k]).collect(),
                    cloud,
                    &extent,
                    c.tolerance_m,
                )
            })
            .collect();
        Ok(Self {
            indices,
            points_m,
            clusters,
            largest,
        })
    }
}

/// The error for a cloud with no cluster of an accepted size above its
/// ground, carrying the scene so far (no target, no keep-outs).
fn no_clusters(
    g: Grounded,
    above: AboveGround,
    c: &ClusterSection,
    ground_vs_class: Option<GroundAgreement>,
) -> SceneError {
    let target_ground_z_m = robust_low_z(
        &g.ground
            .iter()
            .map(|&i| g.cloud.positions_m[i].z)
            .collect::<Vec<_>>(),
    )
    .unwrap_or(0.0);
    SceneError::NoClusters {
        source_name: g.source_name.clone(),
        points: above.indices.len(),
        tolerance_m: c.tolerance_m,
        min_points: c.min_points,
        max_points: c.max_points,
        largest: above.largest,
        spacing_m: median_spacing_m(&above.points_m),
        partial: Box::new(Scene {
            source_name: g.source_name,
            points_read: g.points_read,
            cloud: g.cloud,
            ground: g.ground,
            clusters: Vec::new(),
            target: Target {
                cluster_ids: Vec::new(),
                indices: Vec::new(),
                cloud: PointCloud::default(),
                curvature: Vec::new(),
            },
            keep_outs: Vec::new(),
            target_ground_z_m,
            z_datum: g.z_datum,
            ground_vs_class,
        }),
    }
}

/// How the ground filter's points agree with the cloud's LAS class 2, if it
/// has classes (logged too).
fn ground_agreement(cloud: &PointCloud, ground_idx: &[usize]) -> Option<GroundAgreement> {
    let cl = cloud.classes.as_ref()?;
    let class_ground = cl.iter().filter(|&&c| c == CLASS_GROUND).count();
    let both = ground_idx
        .iter()
        .filter(|&&i| cl[i] == CLASS_GROUND)
        .count();
    let share = |n: usize, of: usize| if of == 0 { 0.0 } else { n as f64 / of as f64 };
    let a = GroundAgreement {
        class_ground,
        filter_ground: ground_idx.len(),
        class_ground_found: share(both, class_ground),
        filter_ground_in_class: share(both, ground_idx.len()),
    };
    tracing::info!(
        "ground filter vs LAS class 2: {:.1} % of the {} class-2 points found, {:.1} % of the {} filter ground points are class 2",
        100.0 * a.class_ground_found,
        a.class_ground,
        100.0 * a.filter_ground_in_class,
        a.filter_ground
    );
    Some(a)
}

/// The target's cluster ids: the `chosen` one, then (when `merge_within_m`
/// > 0) every cluster with a point within that distance of it, metres.
fn merged_target_ids(
    clusters: &[Cluster],
    cloud: &PointCloud,
    chosen: usize,
    merge_within_m: f64,
) -> Vec<usize> {
    let mut ids = vec![chosen];
    if merge_within_m <= 0.0 {
        return ids;
    }
    let tpts: Vec<Point3<f64>> = clusters[chosen]
        .indices
        .iter()
        .map(|&i| cloud.positions_m[i])
        .collect();
    let tindex = KdIndex::new(&tpts);
    for cl in clusters {
        if cl.id == chosen {
            continue;
        }
        let near = cl.indices.iter().any(|&i| {
            tindex
                .nearest_k(&cloud.positions_m[i], 1)
                .first()
                .is_some_and(|&(_, d2)| d2.sqrt() <= merge_within_m)
        });
        if near {
            ids.push(cl.id);
        }
    }
    ids
}

/// The target made of the clusters `ids`: its points (ascending indices)
/// with outward normals from `normals_k` neighbours, and their curvature.
fn target_of(clusters: &[Cluster], cloud: &PointCloud, ids: &[usize], normals_k: usize) -> Target {
    let mut tidx: Vec<usize> = ids
        .iter()
        .flat_map(|&id| clusters[id].indices.iter().copied())
        .collect();
    tidx.sort_unstable();
    let mut tcloud = cloud.select(&tidx);
    let nrm = estimate_normals(&tcloud.positions_m, normals_k, Orientation::Outward);
    tcloud.normals = Some(nrm.normals);
    Target {
        cluster_ids: ids.to_vec(),
        indices: tidx,
        cloud: tcloud,
        curvature: nrm.curvature,
    }
}

/// The keep-out zones: the target's (id `chosen`), then one per other
/// cluster of enough points (not in `ids`; one with no volume is left out).
fn keep_outs_of(
    target: &Target,
    clusters: &[Cluster],
    cloud: &PointCloud,
    chosen: usize,
    ids: &[usize],
    s: &SceneSection,
) -> Result<Vec<KeepOut>, KeepOutError> {
    let margin = s.keep_out.margin_m;
    let mut keep_outs = vec![keep_out_zone(
        &target.cloud.positions_m,
        chosen,
        KeepOutKind::Target,
        margin,
    )?];
    for cl in clusters {
        if ids.contains(&cl.id) || cl.points < s.keep_out.min_points.max(4) {
            continue;
        }
        let pts: Vec<Point3<f64>> = cl.indices.iter().map(|&i| cloud.positions_m[i]).collect();
        match keep_out_zone(&pts, cl.id, KeepOutKind::Obstacle, margin) {
            Ok(k) => keep_outs.push(k),
            // A cluster whose points are all identical has no volume to avoid.
            Err(KeepOutError::TooFewPoints { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(keep_outs)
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
        .collect::<Vec<_>>();
    robust_low_z(&near).unwrap_or(lo.z)
}

/// `select = "largest"`: the cluster with the most points, preferring (when
/// the cloud is classified) clusters whose main class is building (6) with at
/// least half their points, and then clusters not cut by the scan's edge
/// ([`Cluster::at_edge`]); each preference applies only when some cluster
/// meets it. Clusters are sorted largest first, so the first survivor wins.
fn largest_rule(clusters: &[Cluster], classified: bool) -> usize {
    let mut pool: Vec<&Cluster> = clusters.iter().collect();
    if classified {
        let buildings: Vec<&Cluster> = pool
            .iter()
            .copied()
            .filter(|c| {
                c.main_class
                    .is_some_and(|(k, f)| k == CLASS_BUILDING && f >= 0.5)
            })
            .collect();
        if !buildings.is_empty() {
            pool = buildings;
        }
    }
    let whole: Vec<&Cluster> = pool.iter().copied().filter(|c| !c.at_edge).collect();
    if !whole.is_empty() {
        pool = whole;
    }
    pool.first().map_or(0, |c| c.id)
}

fn select_target(
    clusters: &[Cluster],
    cloud: &PointCloud,
    s: &SceneSection,
) -> Result<usize, String> {
    let t = &s.target;
    match t.select {
        TargetSelect::Largest => Ok(largest_rule(clusters, cloud.classes.is_some())),
        TargetSelect::Class => {
            if cloud.classes.is_none() {
                return Err("select = \"class\" needs a classified cloud (LAS / LAZ with per-point classes) and this one has none; use select = \"largest\", \"nearest\", \"box\" or \"id\"".to_string());
            }
            let of_class: Vec<&Cluster> = clusters
                .iter()
                .filter(|c| c.main_class.is_some_and(|(k, _)| k == t.class))
                .collect();
            let whole: Vec<&&Cluster> = of_class.iter().filter(|c| !c.at_edge).collect();
            match (whole.first(), of_class.first()) {
                (Some(c), _) => Ok(c.id),
                (None, Some(c)) => Ok(c.id),
                (None, None) => {
                    let best = clusters
                        .iter()
                        .filter_map(|c| {
                            let cl = cloud.classes.as_ref()?;
                            let n = c.indices.iter().filter(|&&i| cl[i] == t.class).count();
                            Some((c.id, n as f64 / c.points.max(1) as f64))
                        })
                        .max_by(|a, b| a.1.total_cmp(&b.1));
                    Err(match best {
                        Some((id, f)) if f > 0.0 => format!(
                            "class = {}: no cluster is mostly class {} (the most is cluster #{id} with {:.0} %); see top_view.png and use select = \"id\"",
                            t.class, t.class, 100.0 * f
                        ),
                        _ => format!(
                            "class = {}: no cluster has a point of class {}",
                            t.class, t.class
                        ),
                    })
                }
            }
        }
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
