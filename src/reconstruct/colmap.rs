//! Running COLMAP (the command-line program, Debian package `colmap`) on a
//! folder of rendered images, and reading the models it writes.
//!
//! One workspace per image set:
//!
//! ```text
//! images/      img_00000.png …       (the renders; names sort in pose order)
//! database.db                         feature_extractor: SIFT, one PINHOLE camera with the known intrinsics
//! pairs.txt                           matches_importer: the image pairs to match (see `pairs`)
//! sparse/N/                           mapper: free structure from motion (incremental SfM)
//! known/       cameras.txt images.txt points3D.txt   the planned poses
//! triangulated/                       point_triangulator: points from the known poses
//! */model.txt/                        model_converter: the same as text, read back here
//! ```
//!
//! COLMAP matches a known model to the database by image id, and
//! `feature_extractor` numbers the images in the order its threads finish
//! them; so `known/images.txt` takes the ids from the database's `images`
//! table ([`database_image_ids`]).
//!
//! Every step's output goes to `colmap.log` in the workspace; a failing step
//! is an error naming the step and quoting the log's last lines.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};

use super::render::Intrinsics;
use super::{io_err, ReconstructError};
use crate::views::camera::Pose;

/// The `colmap` program to run.
#[derive(Debug, Clone)]
pub struct Colmap {
    program: PathBuf,
    threads: usize,
}

/// Environment variable naming the `colmap` binary (default: `colmap` on PATH).
pub const COLMAP_ENV: &str = "SCANPLAN_COLMAP";

impl Colmap {
    /// `$SCANPLAN_COLMAP`, or `colmap` on PATH; an error saying how to install
    /// it when neither runs.
    pub fn locate(threads: usize) -> Result<Self, ReconstructError> {
        let program = std::env::var_os(COLMAP_ENV)
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("colmap"));
        let ok = Command::new(&program)
            .arg("help")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            return Err(ReconstructError::ColmapMissing {
                program: program.display().to_string(),
            });
        }
        Ok(Self {
            program,
            threads: threads.max(1),
        })
    }

    /// Runs `colmap STEP ARGS…`, its output appended to `log`; reports
    /// progress (elapsed seconds and COLMAP's latest `[i/n]` line) every
    /// half second while it runs.
    fn step(
        &self,
        step: &str,
        args: &[(&str, String)],
        log: &Path,
    ) -> Result<(), ReconstructError> {
        use std::io::Write;
        let mut f = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .map_err(|e| io_err(log, e))?;
        let _ = writeln!(f, "==== colmap {step}");
        let start = fs::metadata(log).map(|m| m.len()).unwrap_or(0);
        let mut cmd = Command::new(&self.program);
        cmd.arg(step);
        for (k, v) in args {
            cmd.arg(format!("--{k}")).arg(v);
        }
        let err_file = f.try_clone().map_err(|e| io_err(log, e))?;
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::from(f))
            .stderr(Stdio::from(err_file))
            .spawn()
            .map_err(|e| ReconstructError::Io {
                path: self.program.display().to_string(),
                source: e,
            })?;
        let t0 = std::time::Instant::now();
        let status = loop {
            match child.try_wait() {
                Ok(Some(st)) => break st,
                Ok(None) => {
                    std::thread::sleep(std::time::Duration::from_millis(500));
                    let latest = latest_progress_line(log, start).unwrap_or_default();
                    crate::progress::report(
                        "colmap",
                        0,
                        0,
                        &format!("{step} {:.0} s {latest}", t0.elapsed().as_secs_f64()),
                    );
                }
                Err(e) => return Err(io_err(log, e)),
            }
        };
        if !status.success() {
            let text = fs::read_to_string(log).unwrap_or_default();
            // The step's own lines, without glog's stack trace.
            let tail: Vec<&str> = text[(start as usize).min(text.len())..]
                .lines()
                .rev()
                .filter(|l| !l.trim_start().starts_with('@') && !l.contains("stack trace"))
                .take(6)
                .collect();
            return Err(ReconstructError::ColmapStep {
                step: step.to_string(),
                log: log.display().to_string(),
                tail: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
            });
        }
        Ok(())
    }

    fn threads(&self) -> String {
        self.threads.to_string()
    }

    /// SIFT features of every image in `ws/images`, one shared PINHOLE camera.
    pub fn extract(
        &self,
        ws: &Path,
        intr: &Intrinsics,
        max_features: usize,
    ) -> Result<(), ReconstructError> {
        let params = format!(
            "{},{},{},{}",
            intr.focal_px, intr.focal_px, intr.cx_px, intr.cy_px
        );
        self.step(
            "feature_extractor",
            &[
                ("database_path", path_str(&ws.join("database.db"))),
                ("image_path", path_str(&ws.join("images"))),
                ("ImageReader.camera_model", "PINHOLE".into()),
                ("ImageReader.single_camera", "1".into()),
                ("ImageReader.camera_params", params),
                ("SiftExtraction.use_gpu", "0".into()),
                ("SiftExtraction.num_threads", self.threads()),
                ("SiftExtraction.max_num_features", max_features.to_string()),
            ],
            &ws.join("colmap.log"),
        )
    }

    /// Matches the pairs of `ws/pairs.txt` (names), with geometric verification.
    pub fn match_pairs(&self, ws: &Path) -> Result<(), ReconstructError> {
        self.step(
            "matches_importer",
            &[
                ("database_path", path_str(&ws.join("database.db"))),
                ("match_list_path", path_str(&ws.join("pairs.txt"))),
                ("match_type", "pairs".into()),
                ("SiftMatching.use_gpu", "0".into()),
                ("SiftMatching.num_threads", self.threads()),
            ],
            &ws.join("colmap.log"),
        )
    }

    /// Free incremental SfM into `ws/sparse/N`; the intrinsics stay fixed (a
    /// calibrated camera).
    pub fn map(&self, ws: &Path) -> Result<(), ReconstructError> {
        let out = ws.join("sparse");
        fs::create_dir_all(&out).map_err(|e| io_err(&out, e))?;
        self.step(
            "mapper",
            &[
                ("database_path", path_str(&ws.join("database.db"))),
                ("image_path", path_str(&ws.join("images"))),
                ("output_path", path_str(&out)),
                ("Mapper.num_threads", self.threads()),
                ("Mapper.ba_refine_focal_length", "0".into()),
                ("Mapper.ba_refine_principal_point", "0".into()),
                ("Mapper.ba_refine_extra_params", "0".into()),
            ],
            &ws.join("colmap.log"),
        )
    }

    /// Triangulation with the poses of `ws/known` fixed, into `ws/triangulated`.
    pub fn triangulate(&self, ws: &Path) -> Result<(), ReconstructError> {
        let out = ws.join("triangulated");
        fs::create_dir_all(&out).map_err(|e| io_err(&out, e))?;
        self.step(
            "point_triangulator",
            &[
                ("database_path", path_str(&ws.join("database.db"))),
                ("image_path", path_str(&ws.join("images"))),
                ("input_path", path_str(&ws.join("known"))),
                ("output_path", path_str(&out)),
                ("Mapper.ba_refine_focal_length", "0".into()),
                ("Mapper.ba_refine_principal_point", "0".into()),
                ("Mapper.ba_refine_extra_params", "0".into()),
            ],
            &ws.join("colmap.log"),
        )
    }

    /// The binary model in `dir` as text in `dir/model.txt`, read back.
    pub fn read_model(&self, ws: &Path, dir: &Path) -> Result<Model, ReconstructError> {
        let txt = dir.join("model.txt");
        fs::create_dir_all(&txt).map_err(|e| io_err(&txt, e))?;
        self.step(
            "model_converter",
            &[
                ("input_path", path_str(dir)),
                ("output_path", path_str(&txt)),
                ("output_type", "TXT".into()),
            ],
            &ws.join("colmap.log"),
        )?;
        Model::read_text(&txt)
    }
}

/// The last line of `log` after byte `start` that shows a count (`[i/n]`
/// or `#i`), for the progress line.
fn latest_progress_line(log: &Path, start: u64) -> Option<String> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = fs::File::open(log).ok()?;
    let len = f.metadata().ok()?.len();
    let from = len.saturating_sub(4096).max(start);
    f.seek(SeekFrom::Start(from)).ok()?;
    let mut bytes = Vec::new();
    f.take(4096).read_to_end(&mut bytes).ok()?;
    String::from_utf8_lossy(&bytes)
        .lines()
        .rev()
        .find(|l| l.contains('[') && l.contains('/') || l.contains('#'))
        .map(|l| l.trim().chars().take(60).collect())
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

/// The image file name of pose `i`.
pub fn image_name(i: usize) -> String {
    format!("img_{i:05}.png")
}

/// The image ids `feature_extractor` gave the images of `ws/database.db`, by name.
pub fn database_image_ids(ws: &Path) -> Result<BTreeMap<String, i64>, ReconstructError> {
    let path = ws.join("database.db");
    let db_err = |e: rusqlite::Error| ReconstructError::Model {
        path: path.display().to_string(),
        what: format!("reading the images table: {e}"),
    };
    let db =
        rusqlite::Connection::open_with_flags(&path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
            .map_err(db_err)?;
    let mut st = db
        .prepare("SELECT image_id, name FROM images")
        .map_err(db_err)?;
    let rows = st
        .query_map([], |r| Ok((r.get::<_, String>(1)?, r.get::<_, i64>(0)?)))
        .map_err(db_err)?;
    rows.collect::<Result<_, _>>().map_err(db_err)
}

/// Writes `known/` (cameras, images with no observations, no points) for the
/// poses, with the database's image ids.
pub fn write_known_model(
    ws: &Path,
    intr: &Intrinsics,
    poses: &[Pose],
) -> Result<(), ReconstructError> {
    let ids = database_image_ids(ws)?;
    let dir = ws.join("known");
    fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let cameras = format!(
        "1 PINHOLE {} {} {} {} {} {}\n",
        intr.width_px, intr.height_px, intr.focal_px, intr.focal_px, intr.cx_px, intr.cy_px
    );
    let mut images = String::new();
    for (i, p) in poses.iter().enumerate() {
        let (q, t) = Intrinsics::world_to_camera(p);
        let q = q.quaternion();
        let name = image_name(i);
        let Some(id) = ids.get(&name) else {
            return Err(ReconstructError::Model {
                path: ws.join("database.db").display().to_string(),
                what: format!("feature_extractor did not add {name}"),
            });
        };
        images.push_str(&format!(
            "{} {} {} {} {} {} {} {} 1 {}\n\n",
            id, q.w, q.i, q.j, q.k, t.x, t.y, t.z, name
        ));
    }
    for (name, text) in [
        ("cameras.txt", cameras),
        ("images.txt", images),
        ("points3D.txt", String::new()),
    ] {
        let path = dir.join(name);
        fs::write(&path, text).map_err(|e| io_err(&path, e))?;
    }
    Ok(())
}

/// A COLMAP model as read from its text files.
#[derive(Debug, Clone, Default)]
pub struct Model {
    /// Registered images: name → camera centre in the model's frame.
    pub camera_centres: BTreeMap<String, Point3<f64>>,
    /// Triangulated points.
    pub points: Vec<ModelPoint>,
}

/// One triangulated point.
#[derive(Debug, Clone, Copy)]
pub struct ModelPoint {
    /// Position in the model's frame.
    pub position: Point3<f64>,
    /// Mean reprojection error, pixels.
    pub error_px: f64,
    /// Number of images that observe it.
    pub track_length: usize,
}

impl Model {
    /// Reads `images.txt` and `points3D.txt` from `dir`.
    pub fn read_text(dir: &Path) -> Result<Self, ReconstructError> {
        let images_path = dir.join("images.txt");
        let images = fs::read_to_string(&images_path).map_err(|e| io_err(&images_path, e))?;
        let mut camera_centres = BTreeMap::new();
        // Image lines alternate with their observation lines.
        let mut lines = images.lines().filter(|l| !l.starts_with('#'));
        while let Some(line) = lines.next() {
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split_whitespace().collect();
            let bad = || ReconstructError::Model {
                path: images_path.display().to_string(),
                what: format!("expected `ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`, got `{line}`"),
            };
            if f.len() < 10 {
                return Err(bad());
            }
            let v: Vec<f64> = f[1..8]
                .iter()
                .map(|s| s.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad())?;
            let q = UnitQuaternion::from_quaternion(Quaternion::new(v[0], v[1], v[2], v[3]));
            let t = Vector3::new(v[4], v[5], v[6]);
            let centre = -(q.inverse() * t);
            camera_centres.insert(f[9].to_string(), Point3::from(centre));
            lines.next();
        }
        let points_path = dir.join("points3D.txt");
        let text = fs::read_to_string(&points_path).map_err(|e| io_err(&points_path, e))?;
        let mut points = Vec::new();
        for line in text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        {
            let f: Vec<&str> = line.split_whitespace().collect();
            let bad = || ReconstructError::Model {
                path: points_path.display().to_string(),
                what: format!(
                    "expected `ID X Y Z R G B ERROR TRACK…`, got `{}`",
                    &line[..line.len().min(80)]
                ),
            };
            if f.len() < 8 {
                return Err(bad());
            }
            let v: Vec<f64> = [1, 2, 3, 7]
                .iter()
                .map(|&k| f[k].parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad())?;
            points.push(ModelPoint {
                position: Point3::new(v[0], v[1], v[2]),
                error_px: v[3],
                track_length: (f.len() - 8) / 2,
            });
        }
        Ok(Self {
            camera_centres,
            points,
        })
    }

    /// The largest of the models `mapper` wrote under `sparse/` (by
    /// registered images) and how many there were.
    pub fn largest_mapped(
        colmap: &Colmap,
        ws: &Path,
    ) -> Result<(Option<Model>, usize), ReconstructError> {
        let sparse = ws.join("sparse");
        let mut dirs: Vec<PathBuf> = match fs::read_dir(&sparse) {
            Ok(rd) => rd
                .filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.join("images.bin").exists())
                .collect(),
            Err(_) => Vec::new(),
        };
        dirs.sort();
        let n = dirs.len();
        let mut best: Option<Model> = None;
        for d in dirs {
            let m = colmap.read_model(ws, &d)?;
            if best
                .as_ref()
                .is_none_or(|b| m.camera_centres.len() > b.camera_centres.len())
            {
                best = Some(m);
            }
        }
        Ok((best, n))
    }
}
