//! Text point clouds: `.xyz`, `.txt`, `.csv`, `.pts`.
//!
//! One point per line, values separated by whitespace, `,` or `;` (mixed is
//! fine). Everything from `#` to the end of a line is a comment; blank lines are
//! skipped. The first non-comment line may be a header: it is taken as one when
//! it does not start with three numbers (a column-name line, or the point count
//! line of a `.pts` file). Columns: `x y z`; with 6 or more, `x y z r g b`
//! (colour values 0–255) and the rest ignored. In `.pts` files column 4 is the
//! intensity, so colours are columns 5–7 when there are 7 or more. Every data
//! line must have at least as many columns as the first one used.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::{CloudReadError, RawCloud};

fn split(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c.is_whitespace() || c == ',' || c == ';')
        .filter(|t| !t.is_empty())
}

pub(super) fn read(path: &Path, mut file: File, pts: bool) -> Result<RawCloud, CloudReadError> {
    let pb = || path.to_path_buf();
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes)
        .map_err(|source| CloudReadError::Io { path: pb(), source })?;
    let mut positions = Vec::new();
    let mut colors = Vec::new();
    // Column layout, fixed by the first data line: (columns needed, colour start).
    let mut layout: Option<(usize, Option<usize>)> = None;
    let mut header_allowed = true;
    let mut tokens: Vec<&str> = Vec::with_capacity(8);
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = i + 1;
        let bad = |message: String| CloudReadError::Parse {
            path: pb(),
            line: Some(line_no),
            message,
        };
        let text = std::str::from_utf8(raw).map_err(|_| bad("not valid UTF-8 text".into()))?;
        let text = if i == 0 {
            text.trim_start_matches('\u{feff}')
        } else {
            text
        };
        let text = text.split('#').next().unwrap_or("");
        tokens.clear();
        tokens.extend(split(text));
        if tokens.is_empty() {
            continue;
        }
        let first_three: Option<Vec<f64>> = (tokens.len() >= 3)
            .then(|| tokens[..3].iter().map(|t| t.parse::<f64>().ok()).collect())
            .flatten();
        if header_allowed {
            header_allowed = false;
            if first_three.is_none() {
                continue; // a header line
            }
        }
        let Some(xyz) = first_three else {
            return Err(bad(if tokens.len() < 3 {
                format!(
                    "expected at least 3 values (x y z), found {}: {:?}",
                    tokens.len(),
                    text.trim()
                )
            } else {
                format!("x y z are not all numbers: {:?}", tokens[..3].join(" "))
            }));
        };
        let (needed, color_at) = *layout.get_or_insert_with(|| {
            let color_at = match (pts, tokens.len()) {
                (true, n) if n >= 7 => Some(4),
                (false, n) if n >= 6 => Some(3),
                _ => None,
            };
            (color_at.map_or(3, |c| c + 3), color_at)
        });
        if tokens.len() < needed {
            return Err(bad(format!(
                "expected {needed} values as on the first data line, found {}",
                tokens.len()
            )));
        }
        if !xyz.iter().all(|v| v.is_finite()) {
            return Err(CloudReadError::NonFinite {
                path: pb(),
                point_index: positions.len(),
                line: Some(line_no),
                x: xyz[0],
                y: xyz[1],
                z: xyz[2],
            });
        }
        if let Some(c) = color_at {
            let mut rgb = [0u8; 3];
            for k in 0..3 {
                let t = tokens[c + k];
                rgb[k] = match t.parse::<f64>() {
                    Ok(v) if (0.0..=255.0).contains(&v) => v.round() as u8,
                    _ => {
                        return Err(bad(format!(
                            "colour value {t:?} in column {} is not a number in 0..=255",
                            c + k + 1
                        )))
                    }
                };
            }
            colors.push(rgb);
        }
        positions.push([xyz[0], xyz[1], xyz[2]]);
    }
    if positions.is_empty() {
        return Err(CloudReadError::NoPoints {
            path: pb(),
            detail: "no data line (only blank, comment or header lines)".into(),
        });
    }
    let has_colors = matches!(layout, Some((_, Some(_))));
    Ok(RawCloud {
        positions,
        colors: has_colors.then_some(colors),
        normals: None,
        classes: None,
    })
}
