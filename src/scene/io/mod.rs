//! Reading point clouds from files and writing them as PLY.
//!
//! [`read_cloud`] picks the format from the file extension (case-insensitive):
//!
//! | extension | format | what is read |
//! |---|---|---|
//! | `.ply` | PLY ascii, binary_little_endian, binary_big_endian | vertex `x y z` (any scalar type), optional `nx ny nz`, `red green blue` (uchar, or float 0–1); other properties and elements (faces) ignored |
//! | `.pcd` | PCD 0.5–0.7 ascii, binary, binary_compressed | fields `x y z`, optional `normal_x normal_y normal_z`, `rgb` (packed float or uint) or `rgba` |
//! | `.las`, `.laz` | LAS/LAZ 1.0–1.4, every point format (incl. COPC) | scaled coordinates; colours when the format has them (16 → 8 bit); the ASPRS classification when any point is classified (class > 1) |
//! | `.xyz`, `.txt`, `.csv`, `.pts` | text, one point per line | `x y z [r g b] ...` separated by whitespace, `,` or `;` |
//!
//! Every reader works in f64 from the file's values on: coordinates are
//! multiplied by [`ReadOptions::units_to_m`] and then the offset (see
//! [`OffsetMode`]) is subtracted, both in f64, so a UTM northing of ~5e6 m keeps
//! sub-millimetre precision. The subtracted offset is kept in
//! [`PointCloud::offset_m`]: source coordinate (in metres) = `offset_m + position`.
//!
//! Non-finite coordinates are an error ([`CloudReadError::NonFinite`]), with one
//! exception: PCD points whose x, y *and* z are all NaN are dropped, because that
//! is how PCL marks "no return" in organized clouds (`is_dense = false`); this is
//! what PCL's own `removeNaNFromPointCloud` does before any processing.
//!
//! [`write_ply`] writes binary little-endian PLY with f64 coordinates, atomically.

mod las;
mod pcd;
mod ply;
mod text;

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

use super::cloud::{PointCloud, Rgb8};

pub use ply::{write_ply, write_ply_colored};

/// The extensions [`read_cloud`] accepts (compared case-insensitively).
pub const ACCEPTED_EXTENSIONS: &[&str] = &["ply", "pcd", "las", "laz", "xyz", "txt", "csv", "pts"];

/// How the reader re-centres the cloud after unit scaling.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum OffsetMode {
    /// Subtract `(round(centre x), round(centre y), floor(min z))` of the
    /// bounding box, in metres: the cloud ends up near the origin with its lowest
    /// point at or just above z = 0, and the offset is a whole number of metres.
    /// (The scene stage then moves z = 0 onto the ground it finds: see
    /// `scene::pipeline::DatumRule::Ground`.)
    #[default]
    Auto,
    /// Subtract nothing: positions are the source coordinates times `units_to_m`.
    None,
    /// Subtract this offset, in metres (i.e. after unit scaling).
    Fixed(Vector3<f64>),
}

/// Options for [`read_cloud`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// Metres per source unit, e.g. `0.3048` for international feet. Must be
    /// finite and positive. Default 1.0.
    pub units_to_m: f64,
    /// How to re-centre the cloud. Default [`OffsetMode::Auto`].
    pub offset: OffsetMode,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            units_to_m: 1.0,
            offset: OffsetMode::Auto,
        }
    }
}

/// A failure while reading a point cloud file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CloudReadError {
    /// The file could not be opened (missing, no permission, a folder, ...).
    #[error("cannot open point cloud {}: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// An I/O error while reading an opened file (other than a premature end).
    #[error("cannot read point cloud {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The extension is not one of [`ACCEPTED_EXTENSIONS`].
    #[error(
        "cannot read point cloud {}: unknown extension {extension:?} (accepted: .ply, .pcd, .las, .laz, .xyz, .txt, .csv, .pts)",
        path.display()
    )]
    UnknownExtension {
        /// The file.
        path: PathBuf,
        /// The extension found (empty when the file name has none).
        extension: String,
    },
    /// The options are unusable (e.g. `units_to_m` not finite and positive).
    #[error("cannot read point cloud {}: {message}", path.display())]
    BadOptions {
        /// The file.
        path: PathBuf,
        /// What is wrong with the options.
        message: String,
    },
    /// The file is zero bytes long.
    #[error("point cloud {} is an empty file", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file is well formed but holds no points (e.g. a header with 0 points,
    /// a text file with only comments).
    #[error("point cloud {} has no points: {detail}", path.display())]
    NoPoints {
        /// The file.
        path: PathBuf,
        /// Why, e.g. "the LAS header says 0 points".
        detail: String,
    },
    /// The file does not start the way its format requires (a PLY renamed to
    /// `.pcd`, say).
    #[error("{} is not a {format} file: expected {expected}, found {found:?}", path.display())]
    WrongMagic {
        /// The file.
        path: PathBuf,
        /// The format implied by the extension.
        format: &'static str,
        /// What the file should start with.
        expected: &'static str,
        /// The first bytes actually found (lossy text).
        found: String,
    },
    /// The header is malformed or ends early.
    #[error("malformed header in {}{}: {message}", path.display(), at_line(*line))]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the header where it went wrong, when known.
        line: Option<usize>,
        /// What was wrong, and what was expected.
        message: String,
    },
    /// A required property / field / column is missing.
    #[error("point cloud {} has no {field}", path.display())]
    MissingField {
        /// The file.
        path: PathBuf,
        /// What is missing, e.g. "vertex property 'z'".
        field: String,
    },
    /// A property / field has a type the reader cannot use for what it means
    /// (e.g. `x` declared as a list).
    #[error("point cloud {}: property {property:?} has unsupported type {found} (expected {expected})", path.display())]
    UnsupportedType {
        /// The file.
        path: PathBuf,
        /// The property or field name.
        property: String,
        /// The type declared in the file.
        found: String,
        /// What would have been accepted.
        expected: &'static str,
    },
    /// The data ends before all points announced by the header were read.
    #[error("point cloud {} is truncated: {message}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// How far reading got, and what was expected.
        message: String,
    },
    /// A coordinate is NaN or infinite (in the file, or after unit scaling).
    #[error(
        "point cloud {}: non-finite coordinate ({x}, {y}, {z}) at point {point_index}{}",
        path.display(),
        at_line(*line)
    )]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 0-based index of the point (among points read so far).
        point_index: usize,
        /// The 1-based line of the file, for text formats.
        line: Option<usize>,
        /// The coordinate as read.
        x: f64,
        /// The coordinate as read.
        y: f64,
        /// The coordinate as read.
        z: f64,
    },
    /// A data line or record could not be parsed.
    #[error("cannot parse point cloud {}{}: {message}", path.display(), at_line(*line))]
    Parse {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file, when the format is text.
        line: Option<usize>,
        /// What was wrong.
        message: String,
    },
    /// Any other error reported by the LAS/LAZ reader.
    #[error("cannot read LAS/LAZ {}: {source}", path.display())]
    Las {
        /// The file.
        path: PathBuf,
        /// The las crate's error.
        source: ::las::Error,
    },
}

fn at_line(line: Option<usize>) -> String {
    match line {
        Some(l) => format!(", line {l}"),
        None => String::new(),
    }
}

/// What a format reader hands back: coordinates in source units, before scaling
/// and re-centring.
#[derive(Debug, Default)]
struct RawCloud {
    positions: Vec<[f64; 3]>,
    colors: Option<Vec<Rgb8>>,
    normals: Option<Vec<Vector3<f64>>>,
    classes: Option<Vec<u8>>,
}

/// Reads a point cloud from `path`, format by extension (see the module doc),
/// scales it to metres and re-centres it as `opts` says.
///
/// The result's positions are `source * units_to_m - offset_m` (f64 throughout),
/// with `offset_m` chosen by [`ReadOptions::offset`].
///
/// # Errors
/// A [`CloudReadError`] naming the file: it cannot be opened, has an unknown
/// extension, is empty or holds no points, has a wrong magic number or a
/// malformed / truncated header or body, an unsupported property type, or a
/// non-finite coordinate.
pub fn read_cloud(path: &Path, opts: &ReadOptions) -> Result<PointCloud, CloudReadError> {
    let p = || path.to_path_buf();
    if !(opts.units_to_m.is_finite() && opts.units_to_m > 0.0) {
        return Err(CloudReadError::BadOptions {
            path: p(),
            message: format!(
                "units_to_m must be finite and positive, got {}",
                opts.units_to_m
            ),
        });
    }
    if let OffsetMode::Fixed(o) = opts.offset {
        if !o.iter().all(|v| v.is_finite()) {
            return Err(CloudReadError::BadOptions {
                path: p(),
                message: format!("fixed offset must be finite, got {o:?}"),
            });
        }
    }
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !ACCEPTED_EXTENSIONS.contains(&extension.as_str()) {
        return Err(CloudReadError::UnknownExtension {
            path: p(),
            extension,
        });
    }

    let file =
        std::fs::File::open(path).map_err(|source| CloudReadError::Open { path: p(), source })?;
    let meta = file
        .metadata()
        .map_err(|source| CloudReadError::Open { path: p(), source })?;
    if meta.is_dir() {
        return Err(CloudReadError::Open {
            path: p(),
            source: std::io::Error::other("it is a directory"),
        });
    }
    if meta.len() == 0 {
        return Err(CloudReadError::Empty { path: p() });
    }

    let raw = match extension.as_str() {
        "ply" => ply::read(path, file)?,
        "pcd" => pcd::read(path, file)?,
        "las" | "laz" => las::read(path, file)?,
        _ => text::read(path, file, extension == "pts")?,
    };
    finish(path, raw, opts)
}

/// Scales, checks and re-centres a raw cloud.
fn finish(path: &Path, raw: RawCloud, opts: &ReadOptions) -> Result<PointCloud, CloudReadError> {
    if raw.positions.is_empty() {
        return Err(CloudReadError::NoPoints {
            path: path.to_path_buf(),
            detail: "no point was read".into(),
        });
    }
    let s = opts.units_to_m;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut scaled = Vec::with_capacity(raw.positions.len());
    for (i, q) in raw.positions.iter().enumerate() {
        let m = [q[0] * s, q[1] * s, q[2] * s];
        if !m.iter().all(|v| v.is_finite()) {
            return Err(CloudReadError::NonFinite {
                path: path.to_path_buf(),
                point_index: i,
                line: None,
                x: q[0],
                y: q[1],
                z: q[2],
            });
        }
        for k in 0..3 {
            lo[k] = lo[k].min(m[k]);
            hi[k] = hi[k].max(m[k]);
        }
        scaled.push(m);
    }
    let offset_m = match opts.offset {
        OffsetMode::None => Vector3::zeros(),
        OffsetMode::Fixed(o) => o,
        OffsetMode::Auto => Vector3::new(
            (0.5 * (lo[0] + hi[0])).round(),
            (0.5 * (lo[1] + hi[1])).round(),
            lo[2].floor(),
        ),
    };
    let positions_m = scaled
        .into_iter()
        .map(|m| Point3::new(m[0] - offset_m.x, m[1] - offset_m.y, m[2] - offset_m.z))
        .collect();
    Ok(PointCloud {
        positions_m,
        colors: raw.colors,
        normals: raw.normals,
        classes: raw.classes,
        offset_m,
    })
}

/// The first bytes of a file as printable text, for [`CloudReadError::WrongMagic`].
fn printable_prefix(bytes: &[u8]) -> String {
    let n = bytes.len().min(16);
    String::from_utf8_lossy(&bytes[..n])
        .chars()
        .map(|c| if c.is_control() { '.' } else { c })
        .collect()
}

/// Maps an I/O error while reading a body: a premature end is
/// [`CloudReadError::Truncated`], anything else [`CloudReadError::Io`].
fn body_io_error(path: &Path, e: std::io::Error, what: impl FnOnce() -> String) -> CloudReadError {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        CloudReadError::Truncated {
            path: path.to_path_buf(),
            message: what(),
        }
    } else {
        CloudReadError::Io {
            path: path.to_path_buf(),
            source: e,
        }
    }
}
