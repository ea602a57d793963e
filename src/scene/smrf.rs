//! The Simple Morphological Filter (SMRF; Pingel, Clarke, McBride 2013,
//! ISPRS J. Photogramm. Remote Sens. 77, 21–30), the `smrf` variant of the
//! ground filter.
//!
//! With cell size c, slope s, largest window radius R = ⌈w_max / 2c⌉ cells,
//! elevation threshold eₜ and elevation scalar eₛ:
//!
//! 1. **Minimum surface** ZImin: the lowest return of each cell; empty cells
//!    are inpainted (nearest fill, then harmonic / Laplace smoothing).
//! 2. **Low outliers**: the progressive filter below run on −ZImin with one
//!    window of radius 1 cell and threshold 5 m flags cells more than 5 m
//!    below their surroundings (Pingel's `Low` mask).
//! 3. **Net cut** (when `cut_m` > 0): the cells on a net of lines every
//!    ⌈cut_m / c⌉ cells take the value of ZImin opened with a disk of radius
//!    ⌈cut_m / c⌉, cutting buildings larger than the windows into pieces.
//! 4. **Progressive opening** with linearly growing disks, radius r = 1 … R
//!    cells: S₀ = ZImin, Sᵣ = (Sᵣ₋₁ ⊖ Dᵣ) ⊕ Dᵣ; a cell is an object when for
//!    some r, Sᵣ₋₁ − Sᵣ > s · r · c (the slope-scaled threshold).
//! 5. **Provisional DEM** ZIpro: the minimum surface with empty, low-outlier
//!    and object cells removed, inpainted.
//! 6. **Point test**: with t = eₜ + eₛ · |∇ZIpro| at its cell, a point is
//!    ground when −2t ≤ z − ZIpro(x, y) ≤ t (ZIpro interpolated bilinearly
//!    between cell centres; the gradient by central differences over ±3 m,
//!    [`SLOPE_HALF_SPAN_M`], not over ±1 cell).
//! 7. **Refinement**: ZIpro is rebuilt from the mean height of each cell's
//!    ground points and the points are tested again ([`REFINE_PASSES`]).
//!
//! Where this differs from the paper (each chosen on the tuning samples of
//! docs/ground.md, figures at the constants): the point test's slope is
//! measured over a fixed baseline in metres (the paper differentiates the DEM
//! cell to cell), ground may lie up to 2 thresholds below ZIpro (the paper:
//! |z − ZIpro| ≤ t), and step 7 is ours. The window of `GroundSection::smrf()` is 60 m (the
//! paper's best single setting: 18 m).
//!
//! Disks: radius ≤ 2 cells exactly, by one running extremum per row offset
//! (the disk's half-width on that row); larger radii by the regular octagon of
//! inradius r, the Minkowski sum of a horizontal, a vertical and two diagonal
//! segments (half-lengths a ≈ (√2 − 1) r and b ≈ (1 − 1/√2) r), each a
//! van Herk / Gil–Werman running extremum: O(1) per cell per radius. The
//! octagon's area is 1.055 × the disk's (MATLAB's `strel('disk', r)` used by
//! the reference code is an approximation of the same kind).

use nalgebra::Point3;

use super::raster::{
    classify_against_model, fill_nearest, inpaint_harmonic, refine, running_extremum, PointTest,
    Raster,
};
use super::settings::GroundSection;

/// Threshold of the low-outlier pass (Pingel's code), metres.
const LOW_OUTLIER_M: f64 = 5.0;

/// A ground point may lie this many thresholds below the provisional DEM
/// (objects stand above the ground; below it the DEM is what is off, on
/// convex breaks). Chosen on samp11, 12, 22, 53: 1 → 5.61 %, 2 → 5.56 %,
/// 4 → 5.56 % mean total error.
const BELOW_THRESHOLDS: f64 = 2.0;

/// Half the baseline over which the slope |∇ZIpro| of the point test is
/// measured, metres (the gradient is the central difference over ±3 m, a 6 m
/// baseline, at any cell size). Over ±1 cell (1 m on ISPRS) the slope of a
/// DEM of cell minima is noisy: every small step of the surface widens the
/// threshold there, and at the lion's 0.25 m cells the one-cell slope of a
/// rough DEM (mean ≈ 0.4) let the test take 0.5 to 2 m of the statue's base as
/// ground. Chosen on samp11, 12, 22, 41, 53 (window 48 m): ±1 cell 5.43 %,
/// ±2 m 5.16 %, ±3 m 5.10 % mean total error; with window 60 m ±2 m 4.89 %,
/// ±3 m 4.86 %.
const SLOPE_HALF_SPAN_M: f64 = 3.0;

/// Passes rebuilding the DEM from the mean height of the ground points per
/// cell (the cell minimum lies low on slopes). Chosen on samp11, 12, 22, 53
/// (window 48 m, eₜ 0.4 m, eₛ 2 m, one threshold below): 0 → 5.77 %,
/// 1 → 5.61 %.
const REFINE_PASSES: usize = 1;

/// Erosion (`take_min`) or dilation of a raster by a disk of `r` cells.
pub(crate) fn disk_extremum(
    src: &[f64],
    nx: usize,
    ny: usize,
    r: usize,
    take_min: bool,
) -> Vec<f64> {
    if r <= 2 {
        disk_rows(src, nx, ny, r, take_min)
    } else {
        octagon(src, nx, ny, r, take_min)
    }
}

fn pick(take_min: bool) -> fn(f64, f64) -> f64 {
    if take_min {
        f64::min
    } else {
        f64::max
    }
}

/// Exact disk {dx² + dy² ≤ r²}: a row running extremum per half-width.
fn disk_rows(src: &[f64], nx: usize, ny: usize, r: usize, take_min: bool) -> Vec<f64> {
    let f = pick(take_min);
    let mut out = src.to_vec();
    let mut row = vec![0.0; nx * ny];
    for dy in 0..=r {
        let hx = (((r * r - dy * dy) as f64).sqrt() + 1e-9).floor() as usize;
        line_extremum(src, &mut row, nx, ny, [1, 0], hx, take_min);
        for j in 0..ny {
            for sj in [j.checked_sub(dy), Some(j + dy).filter(|&v| v < ny)]
                .into_iter()
                .flatten()
            {
                for i in 0..nx {
                    out[j * nx + i] = f(out[j * nx + i], row[sj * nx + i]);
                }
            }
        }
    }
    out
}

/// Regular octagon of inradius r (r ≥ 3) as four segment passes.
fn octagon(src: &[f64], nx: usize, ny: usize, r: usize, take_min: bool) -> Vec<f64> {
    let rf = r as f64;
    let b = (rf * (1.0 - std::f64::consts::FRAC_1_SQRT_2)).round() as usize;
    let a = r.saturating_sub(2 * b).max(1);
    let mut x = src.to_vec();
    let mut y = vec![0.0; nx * ny];
    for (dir, h) in [([1, 0], a), ([0, 1], a), ([1, 1], b), ([1, -1], b)] {
        line_extremum(&x, &mut y, nx, ny, dir, h, take_min);
        std::mem::swap(&mut x, &mut y);
    }
    x
}

/// Running extremum of half-length `h` along every grid line of direction
/// `dir` ((1,0) rows, (0,1) columns, (1,±1) diagonals), clipped at the edges.
fn line_extremum(
    src: &[f64],
    out: &mut [f64],
    nx: usize,
    ny: usize,
    dir: [isize; 2],
    h: usize,
    take_min: bool,
) {
    let (mut g, mut hh, mut vals, mut res) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut idx: Vec<usize> = Vec::new();
    for (i0, j0) in line_starts(nx, ny, dir) {
        idx.clear();
        let (mut i, mut j) = (i0 as isize, j0 as isize);
        while i >= 0 && j >= 0 && (i as usize) < nx && (j as usize) < ny {
            idx.push(j as usize * nx + i as usize);
            i += dir[0];
            j += dir[1];
        }
        vals.clear();
        vals.extend(idx.iter().map(|&k| src[k]));
        res.resize(vals.len(), 0.0);
        running_extremum(&vals, h, take_min, &mut g, &mut hh, &mut res);
        for (&k, &v) in idx.iter().zip(&res) {
            out[k] = v;
        }
    }
}

/// The first cell of every line of direction `dir` through the raster.
fn line_starts(nx: usize, ny: usize, dir: [isize; 2]) -> Vec<(usize, usize)> {
    match dir {
        [1, 0] => (0..ny).map(|j| (0, j)).collect(),
        [0, 1] => (0..nx).map(|i| (i, 0)).collect(),
        [1, 1] => (0..nx)
            .map(|i| (i, 0))
            .chain((1..ny).map(|j| (0, j)))
            .collect(),
        _ => (0..nx)
            .map(|i| (i, ny - 1))
            .chain((0..ny.saturating_sub(1)).map(|j| (0, j)))
            .collect(),
    }
}

/// Morphological opening by a disk of `r` cells.
fn open_disk(z: &[f64], nx: usize, ny: usize, r: usize) -> Vec<f64> {
    let e = disk_extremum(z, nx, ny, r, true);
    disk_extremum(&e, nx, ny, r, false)
}

/// Pingel's progressive filter: opens with disks of radius 1 … `radii`
/// cells and flags the cells the r-th opening lowers by more than
/// `slope · r · cell_m`.
pub(crate) fn progressive_filter(
    z: &[f64],
    nx: usize,
    ny: usize,
    cell_m: f64,
    slope: f64,
    radii: usize,
) -> Vec<bool> {
    let mut object = vec![false; z.len()];
    let mut last = z.to_vec();
    for r in 1..=radii {
        let this = open_disk(&last, nx, ny, r);
        let thr = slope * r as f64 * cell_m;
        for ((o, a), b) in object.iter_mut().zip(&last).zip(&this) {
            *o |= a - b > thr;
        }
        last = this;
    }
    object
}

/// Inpaints the NaN cells of a raster (nearest fill, then harmonic smoothing).
fn inpaint(z: &mut [f64], nx: usize, ny: usize) {
    let holes: Vec<bool> = z.iter().map(|v| v.is_nan()).collect();
    fill_nearest(z, nx, ny);
    inpaint_harmonic(z, &holes, nx, ny, 300);
}

/// Replaces the cells on a net of lines every `step` cells with `opened`.
fn cut_net(z: &mut [f64], opened: &[f64], nx: usize, ny: usize, step: usize) {
    for j in 0..ny {
        for i in 0..nx {
            if i % step == 0 || j % step == 0 {
                z[j * nx + i] = opened[j * nx + i];
            }
        }
    }
}

/// Indices of ground points (ascending) by SMRF.
pub fn smrf(points_m: &[Point3<f64>], p: &GroundSection) -> Vec<usize> {
    let raster = Raster::covering(points_m, p.cell_m);
    let (nx, ny, c) = (raster.nx, raster.ny, raster.cell_m);
    let (zmin, cells) = raster.lowest(points_m);
    let mut surface = zmin.clone();
    inpaint(&mut surface, nx, ny);
    let neg: Vec<f64> = surface.iter().map(|v| -v).collect();
    let low = progressive_filter(&neg, nx, ny, c, LOW_OUTLIER_M / c, 1);
    if p.cut_m > 0.0 {
        let step = (p.cut_m / c).ceil().max(1.0) as usize;
        let opened = open_disk(&surface, nx, ny, step);
        cut_net(&mut surface, &opened, nx, ny, step);
    }
    let radii = (p.max_window_m / (2.0 * c)).ceil().max(1.0) as usize;
    let object = progressive_filter(&surface, nx, ny, c, p.slope, radii);
    let dem: Vec<f64> = (0..nx * ny)
        .map(|k| {
            if object[k] || low[k] {
                f64::NAN
            } else {
                zmin[k]
            }
        })
        .collect();
    let dem = if dem.iter().all(|v| v.is_nan()) {
        surface
    } else {
        dem
    };
    let test = PointTest {
        et_m: p.initial_distance_m,
        es_m: p.scalar_m,
        below: BELOW_THRESHOLDS,
        slope_half_span_m: SLOPE_HALF_SPAN_M,
    };
    let ground = classify_against_model(points_m, &cells, dem, &raster, test);
    refine(points_m, &cells, ground, &raster, test, REFINE_PASSES)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(
        src: &[f64],
        nx: usize,
        ny: usize,
        inside: impl Fn(isize, isize) -> bool,
        take_min: bool,
    ) -> Vec<f64> {
        let f = pick(take_min);
        let mut out = vec![0.0; nx * ny];
        for j in 0..ny as isize {
            for i in 0..nx as isize {
                let mut best = if take_min {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                };
                for sj in 0..ny as isize {
                    for si in 0..nx as isize {
                        if inside(si - i, sj - j) {
                            best = f(best, src[(sj * nx as isize + si) as usize]);
                        }
                    }
                }
                out[(j * nx as isize + i) as usize] = best;
            }
        }
        out
    }

    fn raster(nx: usize, ny: usize) -> Vec<f64> {
        (0..nx * ny)
            .map(|k| ((k * 7919) % 101) as f64 * 0.1)
            .collect()
    }

    #[test]
    fn small_disks_are_exact() {
        let (nx, ny) = (13, 9);
        let z = raster(nx, ny);
        for r in 0..=2isize {
            for take_min in [true, false] {
                let got = disk_extremum(&z, nx, ny, r as usize, take_min);
                let want = naive(&z, nx, ny, |dx, dy| dx * dx + dy * dy <= r * r, take_min);
                assert_eq!(got, want, "r={r} min={take_min}");
            }
        }
    }

    #[test]
    fn large_disks_are_octagons_close_to_the_disk() {
        let (nx, ny) = (23, 19);
        let z = raster(nx, ny);
        for r in [3usize, 5, 8] {
            let rf = r as f64;
            let b = (rf * (1.0 - std::f64::consts::FRAC_1_SQRT_2)).round() as isize;
            let a = (r as isize - 2 * b).max(1);
            // Minkowski sum of [-a,a]² and the diagonal segments of half-length b.
            let inside = |dx: isize, dy: isize| {
                (-b..=b).any(|s| {
                    (-b..=b).any(|t| {
                        let (ex, ey) = (dx - s - t, dy - s + t);
                        ex.abs() <= a && ey.abs() <= a
                    })
                })
            };
            // Away from the edges (where the segment passes clip one by one).
            let got = disk_extremum(&z, nx, ny, r, true);
            let want = naive(&z, nx, ny, inside, true);
            for j in r..ny - r {
                for i in r..nx - r {
                    assert_eq!(got[j * nx + i], want[j * nx + i], "r={r} ({i},{j})");
                }
            }
            // The octagon holds the disk of radius r − 1 and lies in the disk of radius 1.1 r + 1.
            for dy in -(2 * r as isize)..=2 * r as isize {
                for dx in -(2 * r as isize)..=2 * r as isize {
                    let d = ((dx * dx + dy * dy) as f64).sqrt();
                    if d <= rf - 1.0 {
                        assert!(inside(dx, dy), "r={r} ({dx},{dy})");
                    }
                    if inside(dx, dy) {
                        assert!(d <= 1.1 * rf + 1.0, "r={r} ({dx},{dy})");
                    }
                }
            }
        }
    }

    #[test]
    fn progressive_filter_flags_a_block_and_keeps_a_slope() {
        // A 30 × 30 plane rising 0.1 per cell with a 6 × 6 block 3 m high.
        let (nx, ny) = (30, 30);
        let mut z: Vec<f64> = (0..nx * ny).map(|k| 0.1 * (k % nx) as f64).collect();
        for j in 12..18 {
            for i in 12..18 {
                z[j * nx + i] += 3.0;
            }
        }
        let obj = progressive_filter(&z, nx, ny, 1.0, 0.15, 5);
        for j in 0..ny {
            for i in 0..nx {
                let block = (12..18).contains(&i) && (12..18).contains(&j);
                assert_eq!(obj[j * nx + i], block, "cell ({i},{j})");
            }
        }
    }
}
