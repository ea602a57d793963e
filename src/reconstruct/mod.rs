//! The photogrammetry check: would a real structure-from-motion tool rebuild
//! the target from the images a plan takes?
//!
//! ```text
//! plan's image poses ─► render (render.rs: z-buffered surfels of the scene cloud)
//!        ─► images/*.png ─► COLMAP (colmap.rs): SIFT, matching of co-visible pairs,
//!              ├─ mapper: free SfM  ─► registered images, points, Umeyama alignment
//!              └─ point_triangulator with the planned poses
//!        ─► metrics.rs: completeness at 2 / 5 cm and accuracy against the target's points
//! ```
//!
//! **Pairs.** Each image is matched with the `neighbours` images that show the
//! most surfels in common with it (the renderer knows which surfels each image
//! shows), all pairs when there are at most `exhaustive_up_to` images — what
//! COLMAP's own spatial or vocabulary-tree matchers approximate with GPS or
//! image retrieval.
//!
//! The judge is COLMAP, not our visibility model: the same images that our
//! model says cover the target may not chain (too few shared features between
//! consecutive images) or may not triangulate (too small a baseline).

pub mod colmap;
pub mod metrics;
pub mod render;

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use crate::views::camera::Pose;
use colmap::{image_name, write_known_model, Colmap, Model};
use metrics::{quality, umeyama, Quality};
use render::{Colouring, Intrinsics, SplatCloud};

/// A failure of the photogrammetry check.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    /// COLMAP is not installed.
    #[error(
        "`{program}` does not run: the photogrammetry check needs COLMAP (Debian/Ubuntu: \
         `apt-get install colmap`), or set {} to its path",
        colmap::COLMAP_ENV
    )]
    ColmapMissing {
        /// What was tried.
        program: String,
    },
    /// A COLMAP step failed.
    #[error("colmap {step} failed (log: {log}); its last lines:\n{tail}")]
    ColmapStep {
        /// The COLMAP command.
        step: String,
        /// The log file.
        log: String,
        /// The log's last lines.
        tail: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A model file COLMAP wrote could not be read.
    #[error("{path}: {what}")]
    Model {
        /// The file.
        path: String,
        /// What was wrong.
        what: String,
    },
    /// An image could not be encoded.
    #[error("{path}: PNG: {what}")]
    Png {
        /// The file.
        path: String,
        /// The encoder's message.
        what: String,
    },
    /// A plan name that the comparison does not have.
    #[error("no plan named `{name}` (the plans are: {known})")]
    UnknownPlan {
        /// The name asked for.
        name: String,
        /// The names there are.
        known: String,
    },
    /// Nothing to check.
    #[error("plan `{plan}` takes no images")]
    NoImages {
        /// The plan.
        plan: String,
    },
}

/// How the check runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CheckSettings {
    /// Rendered image width, pixels (the height follows from the fields of view).
    pub width_px: u32,
    /// SIFT features per image at most.
    pub max_features: usize,
    /// Images each image is matched with.
    pub neighbours: usize,
    /// Match all pairs up to this many images.
    pub exhaustive_up_to: usize,
    /// Threads COLMAP may use.
    pub threads: usize,
}

impl Default for CheckSettings {
    fn default() -> Self {
        Self {
            width_px: 1280,
            max_features: 4096,
            neighbours: 20,
            exhaustive_up_to: 40,
            threads: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2),
        }
    }
}

/// Free SfM's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FreeSfm {
    /// Images in the largest model.
    pub registered: usize,
    /// Models the mapper made (1 when the images chain into one).
    pub models: usize,
    /// Points of the largest model.
    pub points: usize,
    /// Mean track length, images per point.
    pub mean_track: f64,
    /// Mean reprojection error, pixels.
    pub mean_reprojection_px: f64,
    /// RMS distance of its cameras to the planned ones after the similarity
    /// fit, m (None with fewer than three registered images).
    pub alignment_rms_m: Option<f64>,
    /// Completeness and accuracy after the fit.
    pub quality: Option<Quality>,
}

/// Triangulation from the known poses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KnownPoses {
    /// Triangulated points.
    pub points: usize,
    /// Mean track length, images per point.
    pub mean_track: f64,
    /// Mean reprojection error, pixels.
    pub mean_reprojection_px: f64,
    /// Completeness and accuracy.
    pub quality: Quality,
}

/// The check of one image set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageSetReport {
    /// The plan.
    pub plan: String,
    /// Images.
    pub images: usize,
    /// Image pairs matched.
    pub pairs: usize,
    /// Free structure from motion.
    pub free: FreeSfm,
    /// Triangulation with the planned poses.
    pub known: KnownPoses,
    /// Wall time of the check, s.
    pub seconds: f64,
    /// The workspace (images, database, models, log).
    pub workspace: PathBuf,
}

/// Surfels shown per image kept for pair scoring (one in this many).
const PAIR_SUBSAMPLE: u32 = 8;

/// Renders `poses` into `ws/images` and returns the (subsampled) surfels
/// each image shows.
fn render_images(
    cloud: &SplatCloud,
    intr: &Intrinsics,
    poses: &[Pose],
    ws: &Path,
) -> Result<Vec<Vec<u32>>, ReconstructError> {
    let dir = ws.join("images");
    fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    poses
        .par_iter()
        .enumerate()
        .map(|(i, pose)| {
            let r = cloud.render(intr, pose);
            let path = dir.join(image_name(i));
            r.image.save(&path).map_err(|e| ReconstructError::Png {
                path: path.display().to_string(),
                what: e.to_string(),
            })?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) as u64 + 1;
            crate::progress::report(
                "render",
                n,
                poses.len() as u64,
                &format!("{n}/{} images", poses.len()),
            );
            Ok(r.visible
                .into_iter()
                .filter(|&s| s % PAIR_SUBSAMPLE == 0)
                .collect())
        })
        .collect()
}

/// The image pairs to match: every pair up to `exhaustive_up_to` images,
/// else each image with its `neighbours` most co-visible others.
pub fn pairs(
    visible: &[Vec<u32>],
    neighbours: usize,
    exhaustive_up_to: usize,
) -> Vec<(usize, usize)> {
    let n = visible.len();
    if n <= exhaustive_up_to {
        return (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .collect();
    }
    let mut by_surfel: HashMap<u32, Vec<u32>> = HashMap::new();
    for (i, v) in visible.iter().enumerate() {
        for &s in v {
            by_surfel.entry(s).or_default().push(i as u32);
        }
    }
    let mut out = std::collections::BTreeSet::new();
    let mut shared = vec![0u32; n];
    for (i, v) in visible.iter().enumerate() {
        shared.iter_mut().for_each(|c| *c = 0);
        for s in v {
            for &j in &by_surfel[s] {
                shared[j as usize] += 1;
            }
        }
        shared[i] = 0;
        let mut order: Vec<usize> = (0..n).filter(|&j| shared[j] > 0).collect();
        order.sort_by(|&a, &b| shared[b].cmp(&shared[a]).then(a.cmp(&b)));
        for &j in order.iter().take(neighbours) {
            out.insert((i.min(j), i.max(j)));
        }
    }
    out.into_iter().collect()
}

fn track_stats(m: &Model) -> (f64, f64) {
    let n = m.points.len().max(1) as f64;
    (
        m.points.iter().map(|p| p.track_length as f64).sum::<f64>() / n,
        m.points.iter().map(|p| p.error_px).sum::<f64>() / n,
    )
}

/// What every image set is judged with: the scene's surfels, the camera,
/// the target's reference points and COLMAP.
pub struct Checker<'a> {
    /// The scene, ready to render.
    pub cloud: &'a SplatCloud,
    /// The rendering camera.
    pub intrinsics: Intrinsics,
    /// The target's points, planning frame.
    pub reference_m: &'a [Point3<f64>],
    /// Their unit normals, when known (accuracy to the surface).
    pub reference_normals: Option<&'a [Vector3<f64>]>,
    /// How the check runs.
    pub settings: CheckSettings,
    /// The COLMAP to run.
    pub colmap: Colmap,
}

impl Checker<'_> {
    /// Renders, reconstructs and scores one plan's images in workspace `ws`
    /// (emptied of an earlier run's images, database and models first).
    pub fn check(
        &self,
        plan: &str,
        poses: &[Pose],
        ws: &Path,
    ) -> Result<ImageSetReport, ReconstructError> {
        if poses.is_empty() {
            return Err(ReconstructError::NoImages { plan: plan.into() });
        }
        let (intr, colmap) = (&self.intrinsics, &self.colmap);
        let t0 = Instant::now();
        for old in ["images", "sparse", "triangulated", "known"] {
            let _ = fs::remove_dir_all(ws.join(old));
        }
        for old in ["database.db", "colmap.log", "pairs.txt"] {
            let _ = fs::remove_file(ws.join(old));
        }
        fs::create_dir_all(ws).map_err(|e| io_err(ws, e))?;
        let visible = render_images(self.cloud, intr, poses, ws)?;
        let pair_list = pairs(
            &visible,
            self.settings.neighbours,
            self.settings.exhaustive_up_to,
        );
        let text: String = pair_list
            .iter()
            .map(|&(a, b)| format!("{} {}\n", image_name(a), image_name(b)))
            .collect();
        let pairs_path = ws.join("pairs.txt");
        fs::write(&pairs_path, text).map_err(|e| io_err(&pairs_path, e))?;
        colmap.extract(ws, intr, self.settings.max_features)?;
        colmap.match_pairs(ws)?;
        write_known_model(ws, intr, poses)?;
        colmap.triangulate(ws)?;
        let tri = colmap.read_model(ws, &ws.join("triangulated"))?;
        let (track, err) = track_stats(&tri);
        let known_pts: Vec<Point3<f64>> = tri.points.iter().map(|p| p.position).collect();
        let known = KnownPoses {
            points: tri.points.len(),
            mean_track: track,
            mean_reprojection_px: err,
            quality: quality(self.reference_m, self.reference_normals, &known_pts),
        };
        colmap.map(ws)?;
        let (model, models) = Model::largest_mapped(colmap, ws)?;
        let free = free_sfm(
            model.as_ref(),
            models,
            poses,
            self.reference_m,
            self.reference_normals,
        );
        Ok(ImageSetReport {
            plan: plan.into(),
            images: poses.len(),
            pairs: pair_list.len(),
            free,
            known,
            seconds: t0.elapsed().as_secs_f64(),
            workspace: ws.to_path_buf(),
        })
    }
}

fn free_sfm(
    model: Option<&Model>,
    models: usize,
    poses: &[Pose],
    reference_m: &[Point3<f64>],
    normals: Option<&[Vector3<f64>]>,
) -> FreeSfm {
    let Some(m) = model else {
        return FreeSfm {
            registered: 0,
            models,
            points: 0,
            mean_track: 0.0,
            mean_reprojection_px: f64::NAN,
            alignment_rms_m: None,
            quality: None,
        };
    };
    let planned: HashMap<String, Point3<f64>> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| (image_name(i), p.position()))
        .collect();
    let (src, dst): (Vec<_>, Vec<_>) = m
        .camera_centres
        .iter()
        .filter_map(|(name, c)| planned.get(name).map(|p| (*c, *p)))
        .unzip();
    let sim = umeyama(&src, &dst);
    let (track, err) = track_stats(m);
    FreeSfm {
        registered: m.camera_centres.len(),
        models,
        points: m.points.len(),
        mean_track: track,
        mean_reprojection_px: err,
        alignment_rms_m: sim.map(|s| s.rms_m),
        quality: sim.map(|s| {
            let pts: Vec<Point3<f64>> = m.points.iter().map(|p| s.apply(&p.position)).collect();
            quality(reference_m, normals, &pts)
        }),
    }
}

pub(crate) fn io_err(p: &Path, e: std::io::Error) -> ReconstructError {
    ReconstructError::Io {
        path: p.display().to_string(),
        source: e,
    }
}

/// The folder name of a plan's workspace (`structure scan` → `structure_scan`).
pub fn slug(plan: &str) -> String {
    plan.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect::<String>()
        .trim_matches('_')
        .to_string()
}

/// Checks the comparison's plans named in `names` (every plan when empty;
/// `ours` also picks `ours (fallback)`), each in `out/<slug>`.
pub fn check_comparison(
    c: &crate::compare::Comparison,
    names: &[String],
    settings: CheckSettings,
    out: &Path,
) -> Result<Vec<ImageSetReport>, ReconstructError> {
    let chosen: Vec<&crate::compare::PlanRecord> = if names.is_empty() {
        c.plans.iter().collect()
    } else {
        names
            .iter()
            .map(|n| {
                c.plans
                    .iter()
                    .find(|p| {
                        slug(&p.name) == slug(n)
                            || (slug(n) == "ours" && p.name.starts_with("ours"))
                    })
                    .ok_or_else(|| ReconstructError::UnknownPlan {
                        name: n.clone(),
                        known: c
                            .plans
                            .iter()
                            .map(|p| slug(&p.name))
                            .collect::<Vec<_>>()
                            .join(", "),
                    })
            })
            .collect::<Result<_, _>>()?
    };
    let colmap = Colmap::locate(settings.threads)?;
    crate::progress::report("render", 0, 0, "surfels of the scene cloud");
    // A synthetic scene's colours are per class, without texture.
    let colouring = if c.scene.source_name.starts_with("builtin") {
        Colouring::Procedural
    } else {
        Colouring::Own
    };
    let cloud = SplatCloud::new(&c.scene.cloud, colouring);
    let checker = Checker {
        cloud: &cloud,
        intrinsics: Intrinsics::of_camera(&c.view_plan.visibility.camera, settings.width_px),
        reference_m: &c.scene.target.cloud.positions_m,
        reference_normals: c.scene.target.cloud.normals.as_deref(),
        settings,
        colmap,
    };
    let mut rows = Vec::with_capacity(chosen.len());
    for p in chosen {
        let ws = out.join(slug(&p.name));
        let r = checker.check(&p.name, &p.images, &ws)?;
        // Each plan's figures as soon as they are known (a long run that is
        // stopped keeps what it finished).
        let path = ws.join("report.json");
        let text = serde_json::to_string_pretty(&r).map_err(|e| ReconstructError::Model {
            path: path.display().to_string(),
            what: e.to_string(),
        })?;
        fs::write(&path, text).map_err(|e| io_err(&path, e))?;
        rows.push(r);
    }
    Ok(rows)
}

/// The check's table: one row per plan.
pub fn table(rows: &[ImageSetReport]) -> String {
    let mut s = String::from(
        "plan              images  pairs  free SfM: registered models points  track  reproj px  compl 5 cm | known poses: points  track  reproj px  compl 2 cm  compl 5 cm  acc median cm\n",
    );
    for r in rows {
        let fq = r
            .free
            .quality
            .map(|q| format!("{:>9.1} %", q.completeness_5cm_pct))
            .unwrap_or_else(|| format!("{:>11}", "-"));
        let q = r.known.quality;
        s.push_str(&format!(
            "{:<17} {:>6} {:>6} {:>20} {:>6} {:>6} {:>6.2} {:>10.2} {} | {:>19} {:>6.2} {:>10.2} {:>9.1} % {:>9.1} % {:>14.1}\n",
            r.plan,
            r.images,
            r.pairs,
            format!("{}/{}", r.free.registered, r.images),
            r.free.models,
            r.free.points,
            r.free.mean_track,
            r.free.mean_reprojection_px,
            fq,
            r.known.points,
            r.known.mean_track,
            r.known.mean_reprojection_px,
            q.completeness_2cm_pct,
            q.completeness_5cm_pct,
            100.0 * q.accuracy_median_m,
        ));
    }
    s
}
