//! LAS / LAZ (1.0–1.4, every point format, COPC included) via the `las` crate,
//! which applies each file's scale and offset in f64.
//!
//! Colours: LAS stores 16-bit channels, but many writers put 8-bit values in
//! them. As PDAL and CloudCompare do, if no channel value in the file exceeds 255
//! the values are taken as 8-bit; otherwise they are scaled down from 16 bits.
//!
//! Classification: each point's ASPRS class (2 ground, 6 building, ...) is kept
//! when at least one point has a class other than 0 (never classified) or 1
//! (unclassified).

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use super::{printable_prefix, CloudReadError, RawCloud};

/// Points decoded per batch: bounds memory if a corrupt header claims billions.
const BATCH: u64 = 1 << 16;

fn las_error(path: &Path, e: ::las::Error, at: &str) -> CloudReadError {
    match e {
        ::las::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            CloudReadError::Truncated {
                path: path.to_path_buf(),
                message: format!("file ends {at}"),
            }
        }
        other => CloudReadError::Las {
            path: path.to_path_buf(),
            source: other,
        },
    }
}

pub(super) fn read(path: &Path, file: File) -> Result<RawCloud, CloudReadError> {
    let mut buf = BufReader::new(file);
    let head = buf.fill_buf().map_err(|source| CloudReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if !head.starts_with(b"LASF") {
        return Err(CloudReadError::WrongMagic {
            path: path.to_path_buf(),
            format: "LAS/LAZ",
            expected: "the signature \"LASF\"",
            found: printable_prefix(head),
        });
    }
    let mut reader =
        ::las::Reader::new(buf).map_err(|e| las_error(path, e, "inside the header"))?;
    let n = reader.header().number_of_points();
    if n == 0 {
        return Err(CloudReadError::NoPoints {
            path: path.to_path_buf(),
            detail: "the LAS header says 0 points".into(),
        });
    }
    let has_color = reader.header().point_format().has_color;
    // The header's counts are untrusted: read in batches of at most 16 MiB of
    // records (a record may be up to 64 KiB long), and reserve no more points
    // than the file could hold (a LAZ point takes at least one byte).
    let record_len = u64::from(reader.header().point_format().len()).max(1);
    let batch = BATCH.min(((16u64 << 20) / record_len).max(1));
    let file_len = std::fs::metadata(path).map_or(u64::MAX, |m| m.len());
    let cap = usize::try_from(n.min(file_len))
        .unwrap_or(usize::MAX)
        .min(1 << 24);
    let mut positions = Vec::with_capacity(cap);
    let mut colors16: Vec<[u16; 3]> = Vec::with_capacity(if has_color { cap } else { 0 });
    let mut classes: Vec<u8> = Vec::with_capacity(cap);
    let mut done = 0u64;
    while done < n {
        let pd = reader.read_points(batch.min(n - done)).map_err(|e| {
            las_error(
                path,
                e,
                &format!("in the point records, at point {done} of {n} in the header"),
            )
        })?;
        if pd.is_empty() {
            return Err(CloudReadError::Truncated {
                path: path.to_path_buf(),
                message: format!("point records end at point {done} of {n} in the header"),
            });
        }
        positions.extend(pd.x().zip(pd.y()).zip(pd.z()).map(|((x, y), z)| [x, y, z]));
        if let Some(rgb) = pd.rgb() {
            colors16.extend(rgb.map(|(r, g, b)| [r, g, b]));
        }
        classes.extend(pd.classification());
        done += pd.len() as u64;
    }
    let colors = has_color.then(|| {
        let eight_bit = colors16.iter().flatten().all(|&v| v <= 255);
        colors16
            .iter()
            .map(|c| {
                c.map(|v| {
                    if eight_bit {
                        v as u8
                    } else {
                        // (v + 128) / 257 rounds 0..=65535 onto 0..=255.
                        ((u32::from(v) + 128) / 257) as u8
                    }
                })
            })
            .collect()
    });
    // A file whose every point is class 0 ("created, never classified") or 1
    // ("unclassified") carries no classification worth using.
    let classified = classes.iter().any(|&c| c > 1);
    Ok(RawCloud {
        positions,
        colors,
        normals: None,
        classes: (classified && classes.len() == done as usize).then_some(classes),
    })
}
