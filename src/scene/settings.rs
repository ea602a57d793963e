//! The scene stage's settings: the `[scene]` section of a mission file and its
//! sub-sections map onto these types (the stage owns them, `mission` reads
//! them), with their defaults and range checks.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Where the point cloud comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SceneSource {
    /// `"builtin"`: the deterministic synthetic scene, or a path to a cloud file.
    Named(String),
}

impl SceneSource {
    /// The file path, or `None` for the built-in scene.
    pub fn path(&self) -> Option<PathBuf> {
        match self {
            SceneSource::Named(s) if s == "builtin" => None,
            SceneSource::Named(s) => Some(PathBuf::from(s)),
        }
    }
}

impl Default for SceneSource {
    fn default() -> Self {
        SceneSource::Named("builtin".into())
    }
}

/// Which site `source = "builtin"` generates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SyntheticLayout {
    /// The built-in scene (`scene.seed` sets its sampling noise only).
    #[default]
    Builtin,
    /// A layout drawn from `scene.seed`: towers, courtyards, arches or
    /// bridges, trees close to the walls, steep ground, several buildings
    /// (`scene::synthetic::random_layout`).
    Random,
}

/// Units of the file's coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum UnitsSpec {
    /// `"m"`, `"ft"` (international foot, 0.3048 m) or `"us-ft"` (US survey foot, 1200/3937 m).
    Name(String),
    /// Metres per file unit.
    MetresPerUnit(f64),
}

impl Default for UnitsSpec {
    fn default() -> Self {
        UnitsSpec::Name("m".into())
    }
}

impl UnitsSpec {
    /// Metres per file unit, or an explanation of what was expected.
    pub fn metres_per_unit(&self) -> Result<f64, String> {
        match self {
            UnitsSpec::Name(n) => match n.as_str() {
                "m" | "metre" | "meter" | "metres" | "meters" => Ok(1.0),
                "ft" | "foot" | "feet" => Ok(0.3048),
                "us-ft" | "us_ft" | "us-survey-foot" => Ok(1200.0 / 3937.0),
                "cm" => Ok(0.01),
                "mm" => Ok(0.001),
                other => Err(format!(
                    "is \"{other}\", expected \"m\", \"ft\", \"us-ft\", \"cm\", \"mm\" or a number of metres per unit"
                )),
            },
            UnitsSpec::MetresPerUnit(s) if s.is_finite() && *s > 0.0 => Ok(*s),
            UnitsSpec::MetresPerUnit(s) => Err(format!("is {s}, expected a positive number of metres per unit")),
        }
    }
}

/// How to re-centre the cloud to the local frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OffsetSpec {
    /// `"auto"` (x, y: the bounding box centre rounded to the metre; z = 0 on
    /// the ground surface the ground filter found, the median height of its
    /// ground points, see `scene::pipeline::ZDatum::Ground`) or `"none"`.
    Mode(String),
    /// A fixed offset in metres (after unit scaling), subtracted from every point.
    Fixed([f64; 3]),
}

impl Default for OffsetSpec {
    fn default() -> Self {
        OffsetSpec::Mode("auto".into())
    }
}

/// Statistical outlier removal settings (PCL's StatisticalOutlierRemoval).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutlierSection {
    /// Enable the filter.
    pub enabled: bool,
    /// Neighbours per point for the mean distance.
    pub k: usize,
    /// Points whose mean distance exceeds mean + std_ratio · σ are removed.
    pub std_ratio: f64,
}

impl Default for OutlierSection {
    fn default() -> Self {
        Self {
            enabled: true,
            k: 16,
            std_ratio: 3.0,
        }
    }
}

/// Normal estimation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NormalsSection {
    /// Neighbours per point for the PCA.
    pub k: usize,
}

impl Default for NormalsSection {
    fn default() -> Self {
        Self { k: 20 }
    }
}

/// Ground filter settings: SMRF (Pingel et al. 2013) or the Progressive
/// Morphological Filter (Zhang et al. 2003; PCL names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundSection {
    /// Enable ground removal.
    pub enabled: bool,
    /// `"grid"` (Zhang's raster PMF with a final surface test, the default),
    /// `"smrf"` (Pingel et al. 2013) or `"pcl"` (PCL's point-wise PMF).
    pub variant: String,
    /// Cell size c, metres.
    pub cell_m: f64,
    /// Largest window (side, or disk diameter for `smrf`), metres.
    pub max_window_m: f64,
    /// Terrain slope s (rise over run).
    pub slope: f64,
    /// Initial height threshold dh0, metres.
    pub initial_distance_m: f64,
    /// Maximum height threshold dh_max, metres.
    pub max_distance_m: f64,
    /// Window growth: exponential (w_k = c(2·b^k + 1)) when true, linear otherwise.
    pub exponential: bool,
    /// Window growth base b.
    pub base: f64,
    /// `smrf`: elevation scalar eₛ, metres per unit slope of the provisional
    /// DEM (a point is ground within `initial_distance_m + scalar_m · |∇z|`).
    pub scalar_m: f64,
    /// `smrf`: spacing of the net cut into the minimum surface, metres
    /// (0 = no net cut).
    pub cut_m: f64,
}

impl Default for GroundSection {
    /// The `grid` PMF ([`GroundSection::grid`]). SMRF
    /// ([`GroundSection::smrf`]) has the lower error over the 15 ISPRS samples
    /// (3.92 % against 5.27 %, docs/ground.md) and keeps the same targets on
    /// the five mission scenes, but with it as the default the built-in
    /// scene's plan fails three dry-run tests (`tests/it/dryrun.rs`), so it
    /// is not the default yet (docs/ground.md, "The default").
    fn default() -> Self {
        Self::grid()
    }
}

impl GroundSection {
    /// SMRF (Pingel et al. 2013): cell 1 m and slope 0.15 as in
    /// the paper, and window 60 m (radius 30 m; paper 18 m), elevation
    /// threshold 0.4 m (0.5 m) and scalar 2 m (1.25 m), chosen on the ISPRS
    /// samples 11, 12, 22, 41 and 53 (docs/ground.md: 6.81 % mean total
    /// error on 11, 12, 22, 53 with the paper's settings, 5.56 % with window
    /// 48 m; 3.92 % over all 15 with window 60 m and the ±3 m slope of
    /// `smrf.rs`).
    pub fn smrf() -> Self {
        Self {
            enabled: true,
            variant: "smrf".into(),
            cell_m: 1.0,
            max_window_m: 60.0,
            slope: 0.15,
            initial_distance_m: 0.4,
            max_distance_m: 10.0,
            exponential: false,
            base: 1.0,
            scalar_m: 2.0,
            cut_m: 0.0,
        }
    }

    /// The `grid` PMF with the settings chosen for it on ISPRS samp11 /
    /// samp12 (9.7 % / 3.4 % total error): linear window growth by one cell
    /// a side per step (the default).
    pub fn grid() -> Self {
        Self {
            enabled: true,
            variant: "grid".into(),
            cell_m: 1.0,
            max_window_m: 20.0,
            slope: 0.9,
            initial_distance_m: 0.25,
            max_distance_m: 10.0,
            exponential: false,
            base: 1.0,
            scalar_m: 1.25,
            cut_m: 0.0,
        }
    }

    /// PCL's tutorial settings with PCL's algorithm (`variant = "pcl"`):
    /// `-max_window_size 20 -slope 1.0 -initial_distance 0.5 -max_distance 3.0
    /// -cell_size 1.0`, exponential windows with base 2.
    pub fn pcl_tutorial() -> Self {
        Self {
            enabled: true,
            variant: "pcl".into(),
            cell_m: 1.0,
            max_window_m: 20.0,
            slope: 1.0,
            initial_distance_m: 0.5,
            max_distance_m: 3.0,
            exponential: true,
            base: 2.0,
            scalar_m: 1.25,
            cut_m: 0.0,
        }
    }
}

/// Euclidean clustering settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClusterSection {
    /// Two points closer than this are in the same cluster, metres.
    pub tolerance_m: f64,
    /// Clusters with fewer points are dropped (as noise).
    pub min_points: usize,
    /// Clusters with more points are dropped (PCL semantics).
    pub max_points: usize,
}

impl Default for ClusterSection {
    fn default() -> Self {
        Self {
            tolerance_m: 0.6,
            min_points: 30,
            max_points: usize::MAX / 2,
        }
    }
}

/// How the target cluster is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetSelect {
    /// The cluster with the most points; in a classified cloud, among those
    /// mostly of the building class (6) if there are any; and among those not
    /// cut by the edge of the scan if there are any.
    Largest,
    /// The largest cluster whose most frequent LAS class is `class` (whole
    /// clusters before those cut by the edge of the scan); needs a classified
    /// LAS / LAZ file.
    Class,
    /// The cluster whose nearest point is closest to `point`.
    Nearest,
    /// The cluster with the most points inside `box_min`..`box_max`.
    Box,
    /// The cluster with the given id (ids are ordered by size, largest first).
    Id,
}

/// Target selection settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetSection {
    /// Rule.
    pub select: TargetSelect,
    /// For `nearest`: a point in the local frame, metres.
    pub point: Option<[f64; 3]>,
    /// For `box`: lower corner, local frame, metres.
    pub box_min: Option<[f64; 3]>,
    /// For `box`: upper corner, local frame, metres.
    pub box_max: Option<[f64; 3]>,
    /// For `id`: cluster id.
    pub id: Option<usize>,
    /// For `class`: the ASPRS class (6 building, 5 high vegetation, ...).
    pub class: u8,
    /// Also merge every other cluster that touches the chosen one within this
    /// distance, metres (a statue's pedestal, a chimney): 0 disables.
    pub merge_within_m: f64,
}

impl Default for TargetSection {
    fn default() -> Self {
        Self {
            select: TargetSelect::Largest,
            point: None,
            box_min: None,
            box_max: None,
            id: None,
            class: 6,
            merge_within_m: 0.0,
        }
    }
}

/// Keep-out zone settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KeepOutSection {
    /// Safety margin added around every hull, metres.
    pub margin_m: f64,
    /// Obstacle clusters with fewer points do not get a keep-out.
    pub min_points: usize,
}

impl Default for KeepOutSection {
    fn default() -> Self {
        Self {
            margin_m: 2.0,
            min_points: 30,
        }
    }
}

/// The `[scene]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneSection {
    /// `"builtin"` or a path to a cloud file.
    pub source: SceneSource,
    /// Seed of the built-in scene generator.
    pub seed: u64,
    /// With `source = "builtin"`: `"builtin"` (the built-in site) or
    /// `"random"` (a layout drawn from `seed`).
    pub layout: SyntheticLayout,
    /// Units of the file's coordinates.
    pub units: UnitsSpec,
    /// Re-centring.
    pub offset: OffsetSpec,
    /// Voxel size for downsampling, metres (0 disables).
    pub voxel_m: f64,
    /// Outlier removal.
    pub outliers: OutlierSection,
    /// Normal estimation.
    pub normals: NormalsSection,
    /// Ground removal.
    pub ground: GroundSection,
    /// Clustering.
    pub cluster: ClusterSection,
    /// Target selection.
    pub target: TargetSection,
    /// Keep-out zones.
    pub keep_out: KeepOutSection,
}

impl Default for SceneSection {
    fn default() -> Self {
        Self {
            source: SceneSource::default(),
            seed: 7,
            layout: SyntheticLayout::Builtin,
            units: UnitsSpec::default(),
            offset: OffsetSpec::default(),
            voxel_m: 0.1,
            outliers: OutlierSection::default(),
            normals: NormalsSection::default(),
            ground: GroundSection::default(),
            cluster: ClusterSection::default(),
            target: TargetSection::default(),
            keep_out: KeepOutSection::default(),
        }
    }
}

fn positive(field: &str, v: f64) -> Result<(), (String, String)> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("is {v}, expected a positive number")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), (String, String)> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("is {v}, expected a number >= 0")))
    }
}

impl SceneSection {
    /// Range checks; the error is (dotted field, problem).
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.units
            .metres_per_unit()
            .map_err(|p| ("scene.units".to_string(), p))?;
        match &self.offset {
            OffsetSpec::Mode(m) if m == "auto" || m == "none" => {}
            OffsetSpec::Mode(m) => {
                return Err((
                    "scene.offset".into(),
                    format!("is \"{m}\", expected \"auto\", \"none\" or [x, y, z]"),
                ))
            }
            OffsetSpec::Fixed(v) if v.iter().all(|x| x.is_finite()) => {}
            OffsetSpec::Fixed(v) => {
                return Err((
                    "scene.offset".into(),
                    format!("is {v:?}, expected finite numbers"),
                ))
            }
        }
        if let Some(p) = self.source.path() {
            if p.as_os_str().is_empty() {
                return Err((
                    "scene.source".into(),
                    "is empty, expected \"builtin\" or a file path".into(),
                ));
            }
            if self.layout != SyntheticLayout::Builtin {
                return Err((
                    "scene.layout".into(),
                    format!(
                        "is \"random\", but scene.source is the file {}: a layout is drawn only with source = \"builtin\"",
                        p.display()
                    ),
                ));
            }
        }
        non_negative("scene.voxel_m", self.voxel_m)?;
        if self.outliers.enabled {
            if self.outliers.k < 2 {
                return Err((
                    "scene.outliers.k".into(),
                    format!("is {}, expected >= 2", self.outliers.k),
                ));
            }
            positive("scene.outliers.std_ratio", self.outliers.std_ratio)?;
        }
        if self.normals.k < 3 {
            return Err((
                "scene.normals.k".into(),
                format!("is {}, expected >= 3", self.normals.k),
            ));
        }
        let g = &self.ground;
        if !["grid", "pcl", "smrf"].contains(&g.variant.as_str()) {
            return Err((
                "scene.ground.variant".into(),
                format!(
                    "is \"{}\", expected \"smrf\", \"grid\" or \"pcl\"",
                    g.variant
                ),
            ));
        }
        positive("scene.ground.cell_m", g.cell_m)?;
        positive("scene.ground.max_window_m", g.max_window_m)?;
        non_negative("scene.ground.slope", g.slope)?;
        non_negative("scene.ground.initial_distance_m", g.initial_distance_m)?;
        positive("scene.ground.max_distance_m", g.max_distance_m)?;
        non_negative("scene.ground.scalar_m", g.scalar_m)?;
        non_negative("scene.ground.cut_m", g.cut_m)?;
        if !(g.base.is_finite() && (g.base > 1.0 || (!g.exponential && g.base > 0.0))) {
            return Err((
                "scene.ground.base".into(),
                format!("is {}, expected > 1 (exponential) or > 0 (linear)", g.base),
            ));
        }
        if g.max_window_m / g.cell_m > 4096.0 {
            return Err((
                "scene.ground.max_window_m".into(),
                format!(
                    "is {} m, more than 4096 cells of {} m",
                    g.max_window_m, g.cell_m
                ),
            ));
        }
        positive("scene.cluster.tolerance_m", self.cluster.tolerance_m)?;
        if self.cluster.min_points == 0 || self.cluster.min_points > self.cluster.max_points {
            return Err((
                "scene.cluster.min_points".into(),
                format!(
                    "is {}, expected 1..=max_points ({})",
                    self.cluster.min_points, self.cluster.max_points
                ),
            ));
        }
        let t = &self.target;
        non_negative("scene.target.merge_within_m", t.merge_within_m)?;
        match t.select {
            TargetSelect::Nearest if t.point.is_none() => {
                return Err((
                    "scene.target.point".into(),
                    "is missing, required by select = \"nearest\"".into(),
                ))
            }
            TargetSelect::Box => match (t.box_min, t.box_max) {
                (Some(lo), Some(hi)) => {
                    if !(0..3).all(|i| lo[i] < hi[i]) {
                        return Err((
                            "scene.target.box_max".into(),
                            format!("is {hi:?}, expected every coordinate above box_min {lo:?}"),
                        ));
                    }
                }
                _ => {
                    return Err((
                        "scene.target.box_min".into(),
                        "box_min and box_max are required by select = \"box\"".into(),
                    ))
                }
            },
            TargetSelect::Id if t.id.is_none() => {
                return Err((
                    "scene.target.id".into(),
                    "is missing, required by select = \"id\"".into(),
                ))
            }
            _ => {}
        }
        non_negative("scene.keep_out.margin_m", self.keep_out.margin_m)?;
        Ok(())
    }
}
