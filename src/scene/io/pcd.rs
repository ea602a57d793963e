//! PCD (Point Cloud Library format): ascii, binary and binary_compressed, read
//! with `pcd-rs`'s dynamic reader.
//!
//! The header is checked here first, and so are the body sizes: `pcd-rs`
//! indexes its decompressed buffer by the header's point count and would panic
//! on a file whose compressed block is smaller than the header says.

use std::fs::File;
use std::io::{Cursor, Read};
use std::path::Path;

use nalgebra::Vector3;
use pcd_rs::{DataKind, DynReader, Field, PcdMeta, ValueKind};

use super::{printable_prefix, CloudReadError, RawCloud};
use crate::scene::cloud::Rgb8;

/// Header keywords a PCD file may start with (after `#` comment lines).
const KEYWORDS: &[&str] = &[
    "VERSION",
    "FIELDS",
    "COLUMNS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
    "DATA",
];

fn check_magic(path: &Path, bytes: &[u8]) -> Result<(), CloudReadError> {
    let first = bytes
        .split(|&b| b == b'\n')
        .map(|l| String::from_utf8_lossy(l).trim().to_string())
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    let ok = first
        .as_deref()
        .and_then(|l| l.split_ascii_whitespace().next())
        .is_some_and(|t| KEYWORDS.contains(&t.to_ascii_uppercase().as_str()));
    if ok {
        Ok(())
    } else {
        Err(CloudReadError::WrongMagic {
            path: path.to_path_buf(),
            format: "PCD",
            expected: "a PCD header line (VERSION, FIELDS, ...) after any '#' comments",
            found: printable_prefix(bytes),
        })
    }
}

fn kind_name(k: ValueKind) -> &'static str {
    match k {
        ValueKind::U8 => "U 1",
        ValueKind::U16 => "U 2",
        ValueKind::U32 => "U 4",
        ValueKind::U64 => "U 8",
        ValueKind::I8 => "I 1",
        ValueKind::I16 => "I 2",
        ValueKind::I32 => "I 4",
        ValueKind::I64 => "I 8",
        ValueKind::F32 => "F 4",
        ValueKind::F64 => "F 8",
    }
}

/// The first value of a field as f64 (fields we use have COUNT 1, checked).
fn as_f64(f: &Field) -> f64 {
    match f {
        Field::I8(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::I16(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::I32(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::I64(v) => v.first().map_or(f64::NAN, |&x| x as f64),
        Field::U8(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::U16(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::U32(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::U64(v) => v.first().map_or(f64::NAN, |&x| x as f64),
        Field::F32(v) => v.first().map_or(f64::NAN, |&x| x.into()),
        Field::F64(v) => v.first().copied().unwrap_or(f64::NAN),
    }
}

/// Field `i` of a record as f64 (NaN if absent, which the schema rules out).
fn val(f: &[Field], i: usize) -> f64 {
    f.get(i).map_or(f64::NAN, as_f64)
}

/// A packed PCL colour (`0x00RRGGBB` or `0xAARRGGBB`) from an `rgb`/`rgba` field.
fn packed_rgb(f: &Field) -> Rgb8 {
    let v: u32 = match f {
        Field::F32(v) => v.first().map_or(0, |x| x.to_bits()),
        Field::U32(v) => v.first().copied().unwrap_or(0),
        Field::I32(v) => v.first().map_or(0, |&x| x as u32),
        _ => 0,
    };
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

/// Reads a PCD file: its header and field layout, a check of the body's
/// size against the header, then the points.
pub(super) fn read(path: &Path, mut file: File) -> Result<RawCloud, CloudReadError> {
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes)
        .map_err(|source| CloudReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    check_magic(path, &bytes)?;
    let (meta, data_start) = read_header(path, &bytes)?;
    let fields = Fields::of(path, &meta)?;
    let n = check_body_size(path, &meta, &bytes[data_start..])?;
    let ascii = meta.data == DataKind::Ascii;
    read_points(path, &bytes, data_start, ascii, &fields, n)
}

/// The parsed header and the offset of the data after it.
fn read_header(path: &Path, bytes: &[u8]) -> Result<(PcdMeta, usize), CloudReadError> {
    let mut cur = Cursor::new(bytes);
    let meta = PcdMeta::from_reader(&mut cur).map_err(|e| match e {
        pcd_rs::Error::ParseError { line, desc } => CloudReadError::BadHeader {
            path: path.to_path_buf(),
            line: Some(line),
            message: desc,
        },
        other => CloudReadError::BadHeader {
            path: path.to_path_buf(),
            line: None,
            message: other.to_string(),
        },
    })?;
    Ok((meta, cur.position() as usize))
}

/// Where the fields we read stand in a record (padding `_` fields are not
/// in records): x, y, z, and the normal and packed colour if present.
struct Fields {
    xyz: [usize; 3],
    normal: Option<[usize; 3]>,
    rgb: Option<usize>,
}

impl Fields {
    /// The layout of `meta`'s records; a field we read must have COUNT 1,
    /// and a colour must be packed in 4 bytes.
    fn of(path: &Path, meta: &PcdMeta) -> Result<Self, CloudReadError> {
        let named: Vec<_> = meta.field_defs.iter().filter(|d| !d.is_padding()).collect();
        let find = |name: &str| -> Result<Option<usize>, CloudReadError> {
            let Some(i) = named.iter().position(|d| d.name == name) else {
                return Ok(None);
            };
            if named[i].count != 1 {
                return Err(CloudReadError::UnsupportedType {
                    path: path.to_path_buf(),
                    property: name.into(),
                    found: format!("{} with COUNT {}", kind_name(named[i].kind), named[i].count),
                    expected: "COUNT 1",
                });
            }
            Ok(Some(i))
        };
        let mut xyz = [0usize; 3];
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            xyz[k] = find(axis)?.ok_or_else(|| CloudReadError::MissingField {
                path: path.to_path_buf(),
                field: format!("field '{axis}'"),
            })?;
        }
        let normal = match (find("normal_x")?, find("normal_y")?, find("normal_z")?) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        let rgb = match find("rgb")? {
            Some(i) => Some(i),
            None => find("rgba")?,
        };
        if let Some(i) = rgb {
            let k = named[i].kind;
            if !matches!(k, ValueKind::F32 | ValueKind::U32 | ValueKind::I32) {
                return Err(CloudReadError::UnsupportedType {
                    path: path.to_path_buf(),
                    property: named[i].name.clone(),
                    found: kind_name(k).into(),
                    expected: "a packed colour of 4 bytes (F 4 or U 4)",
                });
            }
        }
        Ok(Self { xyz, normal, rgb })
    }
}

/// The header's point count, checked against the `data` after the header
/// (`pcd-rs` would panic on a compressed block smaller than the header says).
fn check_body_size(path: &Path, meta: &PcdMeta, data: &[u8]) -> Result<usize, CloudReadError> {
    let pb = || path.to_path_buf();
    let n = usize::try_from(meta.num_points).unwrap_or(usize::MAX);
    if n == 0 {
        return Err(CloudReadError::NoPoints {
            path: pb(),
            detail: "the PCD header says POINTS 0".into(),
        });
    }
    let record_bytes: usize = meta
        .field_defs
        .iter()
        .map(|d| d.kind.byte_size().saturating_mul(d.count as usize))
        .fold(0usize, |a, b| a.saturating_add(b));
    let body_bytes = n.saturating_mul(record_bytes);
    match meta.data {
        DataKind::Ascii => {}
        DataKind::Binary => {
            if data.len() < body_bytes {
                return Err(CloudReadError::Truncated {
                    path: pb(),
                    message: format!(
                        "binary data has {} bytes, the header needs {n} points x {record_bytes} bytes = {body_bytes}",
                        data.len()
                    ),
                });
            }
        }
        DataKind::BinaryCompressed => {
            if data.len() < 8 {
                return Err(CloudReadError::Truncated {
                    path: pb(),
                    message: "binary_compressed data ends before its two size words".into(),
                });
            }
            let word =
                |o: usize| u32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]);
            let (compressed, uncompressed) = (word(0) as usize, word(4) as usize);
            if data.len() - 8 < compressed {
                return Err(CloudReadError::Truncated {
                    path: pb(),
                    message: format!(
                        "compressed block announces {compressed} bytes, only {} follow",
                        data.len() - 8
                    ),
                });
            }
            if uncompressed != body_bytes {
                return Err(CloudReadError::Parse {
                    path: pb(),
                    line: None,
                    message: format!(
                        "compressed block decompresses to {uncompressed} bytes, the header needs {n} points x {record_bytes} bytes = {body_bytes}"
                    ),
                });
            }
        }
    }
    Ok(n)
}

/// The `n` points of the file `bytes` (data from `data_start`, `ascii` or
/// binary), NaN points dropped; an error names the point (and, in ascii,
/// its line).
fn read_points(
    path: &Path,
    bytes: &[u8],
    data_start: usize,
    ascii: bool,
    fields: &Fields,
    n: usize,
) -> Result<RawCloud, CloudReadError> {
    let pb = || path.to_path_buf();
    let data = &bytes[data_start..];
    let header_lines = bytes[..data_start].iter().filter(|&&b| b == b'\n').count();
    let reader = DynReader::from_bytes(bytes).map_err(|e| CloudReadError::BadHeader {
        path: pb(),
        line: None,
        message: e.to_string(),
    })?;
    let data_lines = if ascii {
        data.iter().filter(|&&b| b == b'\n').count() + usize::from(data.last() != Some(&b'\n'))
    } else {
        0
    };
    let mut positions = Vec::with_capacity(n.min(1 << 24));
    let mut normals = Vec::new();
    let mut colors = Vec::new();
    for (i, rec) in reader.enumerate() {
        let line = ascii.then_some(header_lines + i + 1);
        let rec = rec.map_err(|e| {
            if ascii && i >= data_lines {
                CloudReadError::Truncated {
                    path: pb(),
                    message: format!("ascii data ends at point {i} of {n}"),
                }
            } else {
                CloudReadError::Parse {
                    path: pb(),
                    line,
                    message: format!("point {i}: {e}"),
                }
            }
        })?;
        let f = &rec.0;
        let [xi, yi, zi] = fields.xyz;
        let p = [val(f, xi), val(f, yi), val(f, zi)];
        if p.iter().all(|v| v.is_nan()) {
            // PCL's "no measurement" point in organized clouds: dropped (module doc).
            continue;
        }
        if !p.iter().all(|v| v.is_finite()) {
            return Err(CloudReadError::NonFinite {
                path: pb(),
                point_index: i,
                line,
                x: p[0],
                y: p[1],
                z: p[2],
            });
        }
        positions.push(p);
        if let Some([a, b, c]) = fields.normal {
            normals.push(Vector3::new(val(f, a), val(f, b), val(f, c)));
        }
        if let Some(c) = fields.rgb {
            colors.push(f.get(c).map_or([0; 3], packed_rgb));
        }
    }
    if positions.is_empty() {
        return Err(CloudReadError::NoPoints {
            path: pb(),
            detail: format!("all {n} points are NaN"),
        });
    }
    Ok(RawCloud {
        positions,
        colors: fields.rgb.map(|_| colors),
        normals: fields.normal.map(|_| normals),
        classes: None,
    })
}
