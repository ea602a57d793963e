//! PLY: reader (ascii, binary little / big endian) and binary writer.
//!
//! The header is parsed by `ply-rs-bw`; the body is decoded here, because only
//! the elements up to `vertex` are needed (faces come after and are never read)
//! and because its ascii grammar rejects `nan`, `inf` and `.5`, which we want to
//! report as what they are (a non-finite coordinate, or a plain number).

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use nalgebra::{Point3, Vector3};
use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{DefaultElement, ElementDef, Encoding, PropertyType, ScalarType};

use super::{body_io_error, printable_prefix, CloudReadError, RawCloud};
use crate::output::{write_atomic, OutputError};
use crate::scene::cloud::{PointCloud, Rgb8};

/// What a vertex property is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Pos(usize),
    Normal(usize),
    Color(usize),
    Skip,
}

/// How a colour property's value maps to 0–255.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ColorScale {
    /// Integer 0–255 as is (clamped).
    Byte,
    /// 16-bit integer 0–65535.
    Word,
    /// Float 0–1.
    Unit,
}

fn scalar_name(t: &ScalarType) -> &'static str {
    match t {
        ScalarType::Char => "char",
        ScalarType::UChar => "uchar",
        ScalarType::Short => "short",
        ScalarType::UShort => "ushort",
        ScalarType::Int => "int",
        ScalarType::UInt => "uint",
        ScalarType::Float => "float",
        ScalarType::Double => "double",
    }
}

fn type_name(t: &PropertyType) -> String {
    match t {
        PropertyType::Scalar(s) => scalar_name(s).to_string(),
        PropertyType::List(i, s) => format!("list {} {}", scalar_name(i), scalar_name(s)),
    }
}

fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Reads one binary scalar as f64.
fn read_scalar<R: Read>(r: &mut R, t: &ScalarType, big: bool) -> std::io::Result<f64> {
    let mut b = [0u8; 8];
    let n = scalar_size(t);
    r.read_exact(&mut b[..n])?;
    macro_rules! conv {
        ($ty:ty, $n:expr) => {{
            let mut a = [0u8; $n];
            a.copy_from_slice(&b[..$n]);
            if big {
                <$ty>::from_be_bytes(a) as f64
            } else {
                <$ty>::from_le_bytes(a) as f64
            }
        }};
    }
    Ok(match t {
        ScalarType::Char => conv!(i8, 1),
        ScalarType::UChar => conv!(u8, 1),
        ScalarType::Short => conv!(i16, 2),
        ScalarType::UShort => conv!(u16, 2),
        ScalarType::Int => conv!(i32, 4),
        ScalarType::UInt => conv!(u32, 4),
        ScalarType::Float => conv!(f32, 4),
        ScalarType::Double => conv!(f64, 8),
    })
}

/// Skips (binary) one instance of `elem`, lists included.
fn skip_binary_instance<R: Read>(r: &mut R, elem: &ElementDef, big: bool) -> std::io::Result<()> {
    for prop in elem.properties.values() {
        match &prop.data_type {
            PropertyType::Scalar(t) => {
                read_scalar(r, t, big)?;
            }
            PropertyType::List(it, t) => {
                let n = read_scalar(r, it, big)?;
                // A negative or fractional count is corrupt data; treat it as zero
                // length and let the next reads fail or misalign detectably.
                let n = if n.is_finite() && n > 0.0 {
                    n as u64
                } else {
                    0
                };
                let bytes = n.saturating_mul(scalar_size(t) as u64);
                let copied = std::io::copy(&mut r.take(bytes), &mut std::io::sink())?;
                if copied < bytes {
                    return Err(std::io::ErrorKind::UnexpectedEof.into());
                }
            }
        }
    }
    Ok(())
}

fn header_error(path: &Path, e: ParseError) -> CloudReadError {
    let text = e.to_string();
    let message = match e.line() {
        Some(l) => text
            .strip_prefix(&format!("Line {l}: "))
            .unwrap_or(&text)
            .to_string(),
        None => text,
    };
    let message = if e.kind() == std::io::ErrorKind::UnexpectedEof {
        format!("{message} (expected a header ending in 'end_header')")
    } else {
        message
    };
    CloudReadError::BadHeader {
        path: path.to_path_buf(),
        line: e.line(),
        message,
    }
}

/// The vertex properties in file order with their roles, and what the
/// vertices carry besides positions.
struct VertexLayout {
    roles: Vec<(Role, PropertyType)>,
    has_normals: bool,
    has_colors: bool,
    color_scale: [ColorScale; 3],
}

/// Maps each vertex property to its role, checking the types of those used.
fn vertex_layout(path: &Path, vertex: &ElementDef) -> Result<VertexLayout, CloudReadError> {
    let mut roles = Vec::with_capacity(vertex.properties.len());
    let mut seen = [false; 9];
    let mut color_scale = [ColorScale::Byte; 3];
    for (name, prop) in &vertex.properties {
        let role = match name.as_str() {
            "x" => Role::Pos(0),
            "y" => Role::Pos(1),
            "z" => Role::Pos(2),
            "nx" => Role::Normal(0),
            "ny" => Role::Normal(1),
            "nz" => Role::Normal(2),
            "red" | "diffuse_red" => Role::Color(0),
            "green" | "diffuse_green" => Role::Color(1),
            "blue" | "diffuse_blue" => Role::Color(2),
            _ => Role::Skip,
        };
        if role != Role::Skip {
            let PropertyType::Scalar(t) = &prop.data_type else {
                return Err(CloudReadError::UnsupportedType {
                    path: path.to_path_buf(),
                    property: name.clone(),
                    found: type_name(&prop.data_type),
                    expected: "a scalar (float or double for coordinates)",
                });
            };
            match role {
                Role::Pos(k) => seen[k] = true,
                Role::Normal(k) => seen[3 + k] = true,
                Role::Color(k) => {
                    seen[6 + k] = true;
                    color_scale[k] = match t {
                        ScalarType::Float | ScalarType::Double => ColorScale::Unit,
                        ScalarType::Short | ScalarType::UShort => ColorScale::Word,
                        _ => ColorScale::Byte,
                    };
                }
                Role::Skip => {}
            }
        }
        roles.push((role, prop.data_type.clone()));
    }
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        if !seen[k] {
            return Err(CloudReadError::MissingField {
                path: path.to_path_buf(),
                field: format!("vertex property '{axis}'"),
            });
        }
    }
    Ok(VertexLayout {
        roles,
        has_normals: seen[3..6].iter().all(|&s| s),
        has_colors: seen[6..9].iter().all(|&s| s),
        color_scale,
    })
}

/// A vertex's values by role: x y z, nx ny nz, red green blue.
type VertexValues = [f64; 9];

fn store(vals: &mut VertexValues, role: Role, v: f64) {
    match role {
        Role::Pos(k) => vals[k] = v,
        Role::Normal(k) => vals[3 + k] = v,
        Role::Color(k) => vals[6 + k] = v,
        Role::Skip => {}
    }
}

/// The vertices read so far.
struct Vertices<'a> {
    layout: &'a VertexLayout,
    positions: Vec<[f64; 3]>,
    normals: Vec<Vector3<f64>>,
    colors: Vec<[u8; 3]>,
}

impl<'a> Vertices<'a> {
    fn new(layout: &'a VertexLayout, n: usize) -> Self {
        Self {
            layout,
            positions: Vec::with_capacity(n.min(1 << 24)),
            normals: Vec::new(),
            colors: Vec::new(),
        }
    }

    fn push(&mut self, vals: &VertexValues) {
        self.positions.push([vals[0], vals[1], vals[2]]);
        if self.layout.has_normals {
            self.normals.push(Vector3::new(vals[3], vals[4], vals[5]));
        }
        if self.layout.has_colors {
            let mut c = [0u8; 3];
            for k in 0..3 {
                let v = vals[6 + k];
                let v = match self.layout.color_scale[k] {
                    ColorScale::Byte => v,
                    ColorScale::Word => v / 257.0,
                    ColorScale::Unit => v * 255.0,
                };
                // NaN maps to 0 with `as`; clamp keeps the rest in range.
                c[k] = v.round().clamp(0.0, 255.0) as u8;
            }
            self.colors.push(c);
        }
    }
}

/// A vertex whose position is not finite.
fn non_finite(path: &Path, i: usize, line: Option<usize>, vals: &VertexValues) -> CloudReadError {
    CloudReadError::NonFinite {
        path: path.to_path_buf(),
        point_index: i,
        line,
        x: vals[0],
        y: vals[1],
        z: vals[2],
    }
}

pub(super) fn read(path: &Path, file: File) -> Result<RawCloud, CloudReadError> {
    let pb = || path.to_path_buf();
    let mut buf = BufReader::new(file);
    let head = buf
        .fill_buf()
        .map_err(|source| CloudReadError::Io { path: pb(), source })?;
    if !(head.starts_with(b"ply\n") || head.starts_with(b"ply\r") || head == b"ply") {
        return Err(CloudReadError::WrongMagic {
            path: pb(),
            format: "PLY",
            expected: "\"ply\" alone on the first line",
            found: printable_prefix(head),
        });
    }
    let mut reader = Reader::new(buf);
    let header = Parser::<DefaultElement>::new()
        .read_header(&mut reader)
        .map_err(|e| header_error(path, e))?;
    // 1-based line number of the first body line (ascii only).
    let line = reader.line();
    let mut body = reader.into_inner();

    let Some(vertex_pos) = header.elements.keys().position(|k| k == "vertex") else {
        return Err(CloudReadError::MissingField {
            path: pb(),
            field: "element 'vertex'".into(),
        });
    };
    let vertex = &header.elements[vertex_pos];
    let layout = vertex_layout(path, vertex)?;
    let n = vertex.count;
    if n == 0 {
        return Err(CloudReadError::NoPoints {
            path: pb(),
            detail: "the PLY header declares 'element vertex 0'".into(),
        });
    }
    let before: Vec<&ElementDef> = header.elements.values().take(vertex_pos).collect();
    let mut out = Vertices::new(&layout, n);
    match header.encoding {
        Encoding::Ascii => read_ascii(path, &mut body, line, &before, n, &mut out)?,
        Encoding::BinaryLittleEndian | Encoding::BinaryBigEndian => {
            let big = header.encoding == Encoding::BinaryBigEndian;
            read_binary(path, &mut body, big, &before, n, &mut out)?;
        }
    }
    let Vertices {
        positions,
        normals,
        colors,
        ..
    } = out;
    Ok(RawCloud {
        positions,
        colors: layout.has_colors.then_some(colors),
        normals: layout.has_normals.then_some(normals),
        classes: None,
    })
}

/// The `n` vertices of an ascii body (after the elements `before` them),
/// whose first line is line `line` of the file.
fn read_ascii(
    path: &Path,
    body: &mut impl BufRead,
    mut line: usize,
    before: &[&ElementDef],
    n: usize,
    out: &mut Vertices,
) -> Result<(), CloudReadError> {
    let pb = || path.to_path_buf();
    let mut text = String::new();
    // Reads the next non-blank line into `text`; false at end of file.
    let mut next_line = |text: &mut String, line: &mut usize| -> Result<bool, CloudReadError> {
        loop {
            text.clear();
            let got = body.read_line(text).map_err(|e| CloudReadError::Parse {
                path: pb(),
                line: Some(*line),
                message: format!("cannot read line: {e}"),
            })?;
            if got == 0 {
                return Ok(false);
            }
            *line += 1;
            if !text.trim().is_empty() {
                return Ok(true);
            }
        }
    };
    for elem in before {
        for i in 0..elem.count {
            if !next_line(&mut text, &mut line)? {
                return Err(CloudReadError::Truncated {
                    path: pb(),
                    message: format!(
                        "ascii body ends at {} {i} of {} (before the vertices)",
                        elem.name, elem.count
                    ),
                });
            }
        }
    }
    for i in 0..n {
        if !next_line(&mut text, &mut line)? {
            return Err(CloudReadError::Truncated {
                path: pb(),
                message: format!("ascii body ends at vertex {i} of {n}"),
            });
        }
        let this_line = line - 1;
        let vals = ascii_vertex(path, &text, i, this_line, &out.layout.roles)?;
        if !vals[..3].iter().all(|v| v.is_finite()) {
            return Err(non_finite(path, i, Some(this_line), &vals));
        }
        out.push(&vals);
    }
    Ok(())
}

/// Vertex `i` from its ascii line `text` (line `this_line` of the file).
fn ascii_vertex(
    path: &Path,
    text: &str,
    i: usize,
    this_line: usize,
    roles: &[(Role, PropertyType)],
) -> Result<VertexValues, CloudReadError> {
    let bad = |message: String| CloudReadError::Parse {
        path: path.to_path_buf(),
        line: Some(this_line),
        message,
    };
    let mut tokens = text.split_ascii_whitespace();
    let mut vals = [0.0f64; 9];
    for (role, ty) in roles {
        let mut next_num = |what: &str| -> Result<f64, CloudReadError> {
            let tok = tokens
                .next()
                .ok_or_else(|| bad(format!("vertex {i}: line ends before {what}")))?;
            tok.parse::<f64>()
                .map_err(|_| bad(format!("vertex {i}: {what} is not a number: {tok:?}")))
        };
        match ty {
            PropertyType::Scalar(_) => {
                let v = next_num("a property value")?;
                store(&mut vals, *role, v);
            }
            PropertyType::List(_, _) => {
                let count = next_num("a list length")?;
                if !(count >= 0.0 && count.fract() == 0.0) {
                    return Err(bad(format!("vertex {i}: bad list length {count}")));
                }
                for _ in 0..count as u64 {
                    next_num("a list value")?;
                }
            }
        }
    }
    Ok(vals)
}

/// The `n` vertices of a binary body (after the elements `before` them).
fn read_binary(
    path: &Path,
    body: &mut impl Read,
    big: bool,
    before: &[&ElementDef],
    n: usize,
    out: &mut Vertices,
) -> Result<(), CloudReadError> {
    for elem in before {
        for i in 0..elem.count {
            skip_binary_instance(body, elem, big).map_err(|e| {
                body_io_error(path, e, || {
                    format!(
                        "binary body ends at {} {i} of {} (before the vertices)",
                        elem.name, elem.count
                    )
                })
            })?;
        }
    }
    for i in 0..n {
        let mut vals = [0.0f64; 9];
        let mut read_vertex = || -> std::io::Result<()> {
            for (role, ty) in &out.layout.roles {
                match ty {
                    PropertyType::Scalar(t) => {
                        let v = read_scalar(body, t, big)?;
                        store(&mut vals, *role, v);
                    }
                    PropertyType::List(it, t) => {
                        let count = read_scalar(body, it, big)?;
                        let count = if count > 0.0 { count as u64 } else { 0 };
                        for _ in 0..count {
                            read_scalar(body, t, big)?;
                        }
                    }
                }
            }
            Ok(())
        };
        read_vertex().map_err(|e| {
            body_io_error(path, e, || {
                format!("binary body ends at vertex {i} of {n} declared in the header")
            })
        })?;
        if !vals[..3].iter().all(|v| v.is_finite()) {
            return Err(non_finite(path, i, None, &vals));
        }
        out.push(&vals);
    }
    Ok(())
}

/// Writes `cloud` as a binary little-endian PLY, atomically: vertex `x y z` as
/// double (the cloud's local ENU positions in metres, not offset back), then
/// `nx ny nz` as double when the cloud has normals and `red green blue` as uchar
/// when it has colours. The cloud's `offset_m` is recorded in a header comment
/// (`comment offset_m <x> <y> <z>`) so the source coordinates can be recovered.
///
/// # Errors
/// [`OutputError::Serialise`] when the colours or normals are not one per point;
/// [`OutputError::Io`] when the file cannot be written (nothing is left behind).
pub fn write_ply(path: &Path, cloud: &PointCloud) -> Result<(), OutputError> {
    write_parts(
        path,
        &cloud.positions_m,
        cloud.normals.as_deref(),
        cloud.colors.as_deref(),
        &cloud.offset_m,
    )
}

/// Writes bare positions (local ENU, metres) with one colour each as a binary
/// little-endian PLY, atomically; a convenience for coloured segment output.
///
/// # Errors
/// [`OutputError::Serialise`] when `colors.len() != positions_m.len()`;
/// [`OutputError::Io`] when the file cannot be written.
pub fn write_ply_colored(
    path: &Path,
    positions_m: &[Point3<f64>],
    colors: &[Rgb8],
) -> Result<(), OutputError> {
    write_parts(path, positions_m, None, Some(colors), &Vector3::zeros())
}

fn write_parts(
    path: &Path,
    positions_m: &[Point3<f64>],
    normals: Option<&[Vector3<f64>]>,
    colors: Option<&[Rgb8]>,
    offset_m: &Vector3<f64>,
) -> Result<(), OutputError> {
    let n = positions_m.len();
    let mismatch = |what: &str, len: usize| OutputError::Serialise {
        path: path.to_path_buf(),
        message: format!("{len} {what} for {n} points"),
    };
    if let Some(c) = colors {
        if c.len() != n {
            return Err(mismatch("colours", c.len()));
        }
    }
    if let Some(v) = normals {
        if v.len() != n {
            return Err(mismatch("normals", v.len()));
        }
    }
    write_atomic(path, |w| {
        let mut h = String::new();
        h.push_str("ply\nformat binary_little_endian 1.0\n");
        h.push_str("comment written by scanplan; local ENU frame, metres\n");
        h.push_str(&format!(
            "comment offset_m {:?} {:?} {:?}\n",
            offset_m.x, offset_m.y, offset_m.z
        ));
        h.push_str(&format!("element vertex {n}\n"));
        h.push_str("property double x\nproperty double y\nproperty double z\n");
        if normals.is_some() {
            h.push_str("property double nx\nproperty double ny\nproperty double nz\n");
        }
        if colors.is_some() {
            h.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
        }
        h.push_str("end_header\n");
        w.write_all(h.as_bytes())?;
        let mut rec = Vec::with_capacity(51);
        for (i, p) in positions_m.iter().enumerate() {
            rec.clear();
            for v in [p.x, p.y, p.z] {
                rec.extend_from_slice(&v.to_le_bytes());
            }
            if let Some(nv) = normals {
                for v in [nv[i].x, nv[i].y, nv[i].z] {
                    rec.extend_from_slice(&v.to_le_bytes());
                }
            }
            if let Some(c) = colors {
                rec.extend_from_slice(&c[i]);
            }
            w.write_all(&rec)?;
        }
        Ok(())
    })
}
