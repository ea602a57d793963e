//! The mission file: a TOML document that says which scene to plan for and how.
//!
//! Reading is strict. Unknown keys and wrong types are rejected with the file,
//! line, column and key (serde `deny_unknown_fields` plus the spans `toml`
//! keeps), and values are range-checked in [`Mission::validate`], which names
//! the field. A mission file's relative paths are relative to the file itself.
//!
//! ```toml
//! [origin]
//! lat_deg = 47.6537
//! lon_deg = -122.3078
//! alt_m = 30.0
//!
//! [scene]
//! source = "builtin"       # or a path: .ply .pcd .las .laz .xyz .csv .txt
//! layout = "builtin"       # builtin only: "builtin" or "random" (drawn from `seed`)
//! units = "m"              # m | ft | us-ft, or a number: metres per file unit
//! offset = "auto"          # auto | none | [x, y, z] in metres
//!
//! [scene.ground]
//! cell_m = 1.0
//! ```
//!
//! Later stages add their own sections; a stage's section is optional and has
//! documented defaults.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub mod compare;
pub mod geofence;
pub mod traj;

// The stages' own settings, under the names of their sections.
pub use crate::scene::settings as scene;
pub use crate::views::settings as views;

pub use crate::frames::Origin;
pub use crate::vehicle::VehicleSection;

pub use compare::CompareSection;
pub use geofence::{FenceAction, GeofenceSection, Inclusion, KeepOutFence};
pub use scene::{
    ClusterSection, GroundSection, KeepOutSection, NormalsSection, OffsetSpec, OutlierSection,
    SceneSection, SceneSource, SyntheticLayout, TargetSection, TargetSelect, UnitsSpec,
};
pub use traj::{TolerancesSection, TrajectorySection};
pub use views::ViewsSection;

/// A failure to read or validate a mission file.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The file could not be read.
    #[error("cannot read mission file {path}: {source}")]
    Io {
        /// The mission file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML, has an unknown key or a value of the wrong type.
    #[error("mission file {path}, line {line}, column {column}: {message}")]
    Parse {
        /// The mission file.
        path: PathBuf,
        /// 1-based line of the offending key or value.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the TOML reader said (names the key and what was expected).
        message: String,
    },
    /// A value is of the right type but out of range or inconsistent.
    #[error("mission file {path}: field `{field}` {problem}")]
    Invalid {
        /// The mission file.
        path: PathBuf,
        /// Dotted path of the field, e.g. `scene.ground.cell_m`.
        field: String,
        /// What is wrong and what was expected.
        problem: String,
    },
}

/// Where outputs go.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Output folder (relative to the mission file's folder unless absolute).
    #[serde(default = "default_output_dir")]
    pub dir: PathBuf,
}

fn default_output_dir() -> PathBuf {
    PathBuf::from("out")
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            dir: default_output_dir(),
        }
    }
}

/// A whole mission file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// Optional human-readable name.
    #[serde(default)]
    pub name: Option<String>,
    /// Geodetic origin of the local frame.
    #[serde(default)]
    pub origin: Origin,
    /// The scene stage.
    #[serde(default)]
    pub scene: SceneSection,
    /// The views stage (camera, candidates, visibility, cover).
    #[serde(default)]
    pub views: ViewsSection,
    /// The vehicle: mass, inertia, flight and gimbal limits.
    #[serde(default)]
    pub vehicle: VehicleSection,
    /// The trajectory stage.
    #[serde(default)]
    pub trajectory: TrajectorySection,
    /// Outputs.
    #[serde(default)]
    pub output: OutputSection,
    /// Geofence, altitude ceiling and keep-out clearance for the safety gate.
    #[serde(default)]
    pub geofence: GeofenceSection,
    /// Settings of the baselines `scanplan compare` flies against our plan.
    #[serde(default)]
    pub compare: CompareSection,
    /// Folder the mission came from; relative paths resolve against it.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file it was read from (for error messages), if any.
    #[serde(skip)]
    pub path: Option<PathBuf>,
}

impl Mission {
    /// Reads, parses and validates a mission file.
    pub fn from_file(path: &Path) -> Result<Self, MissionError> {
        let text = std::fs::read_to_string(path).map_err(|source| MissionError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base_dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Self::from_toml_str(&text, path, &base_dir)
    }

    /// Parses and validates mission text; `path` is used in messages and
    /// `base_dir` to resolve relative paths.
    pub fn from_toml_str(text: &str, path: &Path, base_dir: &Path) -> Result<Self, MissionError> {
        let mut mission: Mission = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            // Type errors do not name the key: quote the offending line too.
            let source_line = text.lines().nth(line - 1).unwrap_or("").trim();
            let message = if source_line.is_empty() || e.message().contains(source_line) {
                e.message().to_string()
            } else {
                format!("{} (in `{source_line}`)", e.message().trim_end())
            };
            MissionError::Parse {
                path: path.to_path_buf(),
                line,
                column,
                message,
            }
        })?;
        mission.base_dir = base_dir.to_path_buf();
        mission.path = Some(path.to_path_buf());
        mission.validate()?;
        Ok(mission)
    }

    /// A mission file (`.toml`) as [`Mission::from_file`] reads it, or else a
    /// point cloud file with the default settings (`scene.source` = the file).
    pub fn from_mission_or_cloud(path: &Path) -> Result<Self, MissionError> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
        {
            return Self::from_file(path);
        }
        let mission = Self {
            name: Some(path.display().to_string()),
            base_dir: PathBuf::from("."),
            scene: SceneSection {
                source: SceneSource::Named(path.display().to_string()),
                ..SceneSection::default()
            },
            ..Self::default()
        };
        mission.validate()?;
        Ok(mission)
    }

    /// The built-in default mission: the synthetic scene with default settings.
    pub fn builtin() -> Self {
        Self {
            name: Some("builtin default scene".into()),
            base_dir: PathBuf::from("."),
            ..Self::default()
        }
    }

    /// Checks ranges and consistency of every field; errors name the field.
    pub fn validate(&self) -> Result<(), MissionError> {
        let invalid = |field: &str, problem: String| MissionError::Invalid {
            path: self
                .path
                .clone()
                .unwrap_or_else(|| PathBuf::from("<builtin>")),
            field: field.to_string(),
            problem,
        };
        let o = &self.origin;
        if !(o.lat_deg.is_finite() && (-90.0..=90.0).contains(&o.lat_deg)) {
            return Err(invalid(
                "origin.lat_deg",
                format!("is {}, expected -90..=90", o.lat_deg),
            ));
        }
        if !(o.lon_deg.is_finite() && (-180.0..=180.0).contains(&o.lon_deg)) {
            return Err(invalid(
                "origin.lon_deg",
                format!("is {}, expected -180..=180", o.lon_deg),
            ));
        }
        if !(o.alt_m.is_finite() && (-500.0..=10_000.0).contains(&o.alt_m)) {
            return Err(invalid(
                "origin.alt_m",
                format!("is {}, expected -500..=10000 m", o.alt_m),
            ));
        }
        self.scene
            .validate()
            .and_then(|()| self.views.validate())
            .and_then(|()| self.vehicle.validate())
            .and_then(|()| self.trajectory.validate())
            .and_then(|()| self.geofence.validate())
            .and_then(|()| self.compare.validate())
            .map_err(|(field, problem)| invalid(&field, problem))
    }

    /// Resolves a path from the mission against the mission file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// The output folder, resolved.
    pub fn output_dir(&self) -> PathBuf {
        self.resolve(&self.output.dir)
    }
}

/// 1-based (line, column) of a byte offset in `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
    (line, column)
}
