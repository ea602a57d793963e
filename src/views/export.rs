//! Writing the views stage's results, atomically: `candidates.json`,
//! `viewability.mtx` (Matrix Market, coordinate pattern, cells × candidates,
//! 1-based), `coverage.json` (per cell: centroid, normal, points, views that
//! see it, selected views that see it) and `coverage.ply` (cell centroids
//! coloured by how many selected views see them: red 0, orange 1, yellow 2,
//! green ≥ 3; grey for cells no candidate sees).

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::candidates::Candidate;
use super::ViewPlan;
use crate::output::{write_atomic, write_json, OutputError};

/// Paths written by [`write_views`].
#[derive(Debug, Clone)]
pub struct ViewsFiles {
    /// Candidate poses.
    pub candidates_json: PathBuf,
    /// The matrix A.
    pub matrix_mtx: PathBuf,
    /// Per-cell coverage.
    pub coverage_json: PathBuf,
    /// Cells coloured by coverage.
    pub coverage_ply: PathBuf,
}

#[derive(Serialize)]
struct CandidateOut<'a> {
    id: usize,
    #[serde(flatten)]
    c: &'a Candidate,
    cells_seen: usize,
    selected: bool,
}

#[derive(Serialize)]
struct CellOut {
    id: usize,
    centroid_m: [f64; 3],
    normal: [f64; 3],
    points: u32,
    candidates_seeing: u32,
    selected_seeing: u32,
}

/// Per cell, how many of the `selected` candidates see it.
pub fn coverage_counts(plan: &ViewPlan, selected: &[usize]) -> Vec<u32> {
    let mut c = vec![0u32; plan.surface.len()];
    for &j in selected {
        for &r in plan.viewability.column(j) {
            c[r as usize] += 1;
        }
    }
    c
}

fn colour(count: u32, coverable: bool) -> [u8; 3] {
    if !coverable {
        return [128, 128, 128];
    }
    match count {
        0 => [220, 30, 30],
        1 => [255, 140, 0],
        2 => [240, 220, 0],
        _ => [30, 190, 60],
    }
}

/// Writes the plan's files into `dir` (created if needed); `selected` are
/// candidate ids chosen by the set cover (may be empty).
pub fn write_views(
    plan: &ViewPlan,
    selected: &[usize],
    dir: &Path,
) -> Result<ViewsFiles, OutputError> {
    let files = ViewsFiles {
        candidates_json: dir.join("candidates.json"),
        matrix_mtx: dir.join("viewability.mtx"),
        coverage_json: dir.join("coverage.json"),
        coverage_ply: dir.join("coverage.ply"),
    };
    let mut is_sel = vec![false; plan.candidates.len()];
    for &j in selected {
        if let Some(s) = is_sel.get_mut(j) {
            *s = true;
        }
    }
    let cands: Vec<CandidateOut> = plan
        .candidates
        .iter()
        .enumerate()
        .map(|(id, c)| CandidateOut {
            id,
            c,
            cells_seen: plan.viewability.column(id).len(),
            selected: is_sel[id],
        })
        .collect();
    write_json(&files.candidates_json, &cands)?;
    let a = &plan.viewability;
    write_atomic(&files.matrix_mtx, |w| {
        writeln!(w, "%%MatrixMarket matrix coordinate pattern general")?;
        writeln!(
            w,
            "% scanplan viewability: rows = surface cells, columns = candidate views"
        )?;
        writeln!(w, "{} {} {}", a.n_cells, a.n_candidates, a.nnz())?;
        for j in 0..a.n_candidates {
            for &r in a.column(j) {
                writeln!(w, "{} {}", r + 1, j + 1)?;
            }
        }
        Ok(())
    })?;
    let counts = coverage_counts(plan, selected);
    let cells: Vec<CellOut> = plan
        .surface
        .cells
        .iter()
        .enumerate()
        .map(|(i, c)| CellOut {
            id: i,
            centroid_m: c.centroid_m,
            normal: c.normal,
            points: c.points,
            candidates_seeing: a.views_per_cell[i],
            selected_seeing: counts[i],
        })
        .collect();
    write_json(&files.coverage_json, &cells)?;
    write_atomic(&files.coverage_ply, |w| {
        writeln!(w, "ply\nformat ascii 1.0\ncomment scanplan surface cells coloured by selected views seeing them")?;
        writeln!(w, "element vertex {}", cells.len())?;
        writeln!(w, "property float x\nproperty float y\nproperty float z")?;
        writeln!(w, "property float nx\nproperty float ny\nproperty float nz")?;
        writeln!(
            w,
            "property uchar red\nproperty uchar green\nproperty uchar blue"
        )?;
        writeln!(w, "property uint coverage\nend_header")?;
        for c in &cells {
            let [r, g, b] = colour(c.selected_seeing, c.candidates_seeing > 0);
            let [x, y, z] = c.centroid_m;
            let [nx, ny, nz] = c.normal;
            writeln!(
                w,
                "{x} {y} {z} {nx} {ny} {nz} {r} {g} {b} {}",
                c.selected_seeing
            )?;
        }
        Ok(())
    })?;
    Ok(files)
}
