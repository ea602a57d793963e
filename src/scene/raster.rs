//! The elevation raster the grid PMF ([`super::ground`]) and SMRF
//! ([`super::smrf`]) share: cells over the points' (x, y) extent, running
//! extrema, hole filling, and the classification of points against a
//! surface model with its refinement.

use nalgebra::Point3;

/// A raster of cells of `cell_m` covering the points' (x, y) extent.
pub(crate) struct Raster {
    pub x0: f64,
    pub y0: f64,
    pub cell_m: f64,
    pub nx: usize,
    pub ny: usize,
}

impl Raster {
    /// The raster of cells of `cell_m` whose corner is the points' lowest x, y.
    pub fn covering(points_m: &[Point3<f64>], cell_m: f64) -> Self {
        let (mut x0, mut y0, mut x1, mut y1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for q in points_m {
            x0 = x0.min(q.x);
            y0 = y0.min(q.y);
            x1 = x1.max(q.x);
            y1 = y1.max(q.y);
        }
        let nx = (((x1 - x0) / cell_m).floor() as usize + 1).max(1);
        let ny = (((y1 - y0) / cell_m).floor() as usize + 1).max(1);
        Self {
            x0,
            y0,
            cell_m,
            nx,
            ny,
        }
    }

    /// The lowest z of each cell (NaN where empty) and each point's cell.
    pub fn lowest(&self, points_m: &[Point3<f64>]) -> (Vec<f64>, Vec<usize>) {
        let mut zmin = vec![f64::NAN; self.nx * self.ny];
        let cells = points_m
            .iter()
            .map(|q| {
                let (i, j) = self.cell_of(q.x, q.y);
                let k = j * self.nx + i;
                if zmin[k].is_nan() || q.z < zmin[k] {
                    zmin[k] = q.z;
                }
                k
            })
            .collect();
        (zmin, cells)
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let i = (((x - self.x0) / self.cell_m).floor().max(0.0) as usize).min(self.nx - 1);
        let j = (((y - self.y0) / self.cell_m).floor().max(0.0) as usize).min(self.ny - 1);
        (i, j)
    }
}

/// Running minimum (or maximum) over windows of `2r + 1` samples, van Herk /
/// Gil–Werman: three passes, O(1) per sample whatever the window. `out[i]` is
/// the extremum of `v[i − r ..= i + r]` clipped to the ends.
pub(crate) fn running_extremum(
    v: &[f64],
    r: usize,
    take_min: bool,
    g: &mut Vec<f64>,
    h: &mut Vec<f64>,
    out: &mut [f64],
) {
    let n = v.len();
    let w = 2 * r + 1;
    let f = |a: f64, b: f64| if take_min { a.min(b) } else { a.max(b) };
    let pad = if take_min {
        f64::INFINITY
    } else {
        f64::NEG_INFINITY
    };
    // Padded sequence p of length n + 2r: pad^r, v, pad^r; blocks of length w.
    let m = n + 2 * r;
    let m_pad = m.div_ceil(w) * w;
    let at = |i: usize| if i < r || i >= r + n { pad } else { v[i - r] };
    g.clear();
    g.resize(m_pad, pad);
    h.clear();
    h.resize(m_pad, pad);
    for b in (0..m_pad).step_by(w) {
        g[b] = at(b);
        for i in b + 1..b + w {
            g[i] = f(g[i - 1], at(i));
        }
        h[b + w - 1] = at(b + w - 1);
        for i in (b..b + w - 1).rev() {
            h[i] = f(h[i + 1], at(i));
        }
    }
    // Window over padded indices [i, i + w − 1] corresponds to output i.
    for (i, o) in out.iter_mut().enumerate().take(n) {
        *o = f(h[i], g[i + w - 1]);
    }
}

/// Fills NaN cells with the value of the nearest filled cell (two-pass
/// chamfer propagation of the nearest source). All-NaN stays NaN.
pub(crate) fn fill_nearest(z: &mut [f64], nx: usize, ny: usize) {
    let mut src: Vec<i64> = z
        .iter()
        .enumerate()
        .map(|(i, v)| if v.is_nan() { -1 } else { i as i64 })
        .collect();
    let d2 = |c: usize, s: i64| -> f64 {
        if s < 0 {
            return f64::INFINITY;
        }
        let (ci, cj) = ((c % nx) as f64, (c / nx) as f64);
        let (si, sj) = ((s as usize % nx) as f64, (s as usize / nx) as f64);
        (ci - si).powi(2) + (cj - sj).powi(2)
    };
    let relax = |c: usize, nb: usize, src: &mut Vec<i64>| {
        let s = src[nb];
        if s >= 0 && d2(c, s) < d2(c, src[c]) {
            src[c] = s;
        }
    };
    for j in 0..ny {
        for i in 0..nx {
            let c = j * nx + i;
            if i > 0 {
                relax(c, c - 1, &mut src);
            }
            if j > 0 {
                relax(c, c - nx, &mut src);
                if i > 0 {
                    relax(c, c - nx - 1, &mut src);
                }
                if i + 1 < nx {
                    relax(c, c - nx + 1, &mut src);
                }
            }
        }
    }
    for j in (0..ny).rev() {
        for i in (0..nx).rev() {
            let c = j * nx + i;
            if i + 1 < nx {
                relax(c, c + 1, &mut src);
            }
            if j + 1 < ny {
                relax(c, c + nx, &mut src);
                if i + 1 < nx {
                    relax(c, c + nx + 1, &mut src);
                }
                if i > 0 {
                    relax(c, c + nx - 1, &mut src);
                }
            }
        }
    }
    for c in 0..z.len() {
        if z[c].is_nan() && src[c] >= 0 {
            z[c] = z[src[c] as usize];
        }
    }
}

/// Smooths the `holes` cells of a raster towards the harmonic (Laplace)
/// interpolation of the known cells: successive over-relaxation of the
/// four-neighbour average, starting from a nearest-neighbour fill. Bridges the
/// footprint of a removed building with a plane-like surface instead of the
/// staircase nearest-neighbour filling leaves on a slope.
pub(crate) fn inpaint_harmonic(z: &mut [f64], holes: &[bool], nx: usize, ny: usize, sweeps: usize) {
    let omega = 1.8;
    let cells: Vec<usize> = (0..nx * ny).filter(|&c| holes[c]).collect();
    for _ in 0..sweeps {
        let mut change = 0.0f64;
        for &c in &cells {
            let (i, j) = (c % nx, c / nx);
            let (mut s, mut n) = (0.0, 0.0);
            if i > 0 {
                s += z[c - 1];
                n += 1.0;
            }
            if i + 1 < nx {
                s += z[c + 1];
                n += 1.0;
            }
            if j > 0 {
                s += z[c - nx];
                n += 1.0;
            }
            if j + 1 < ny {
                s += z[c + nx];
                n += 1.0;
            }
            if n > 0.0 {
                let d = s / n - z[c];
                z[c] += omega * d;
                change = change.max(d.abs());
            }
        }
        if change < 1e-4 {
            break;
        }
    }
}

/// Refinement: the lowest return sits at the downhill edge of its cell, so a
/// model of cell minima lies low on slopes. Rebuilds the model from the mean
/// height of the points classified as ground and classifies again, `passes`
/// times.
pub(crate) fn refine(
    points_m: &[Point3<f64>],
    cells: &[usize],
    mut ground: Vec<usize>,
    raster: &Raster,
    test: PointTest,
    passes: usize,
) -> Vec<usize> {
    let n = raster.nx * raster.ny;
    for _ in 0..passes {
        let mut sum = vec![0.0; n];
        let mut count = vec![0u32; n];
        for &i in &ground {
            sum[cells[i]] += points_m[i].z;
            count[cells[i]] += 1;
        }
        let dem: Vec<f64> = (0..n)
            .map(|k| {
                if count[k] > 0 {
                    sum[k] / count[k] as f64
                } else {
                    f64::NAN
                }
            })
            .collect();
        if dem.iter().all(|v| v.is_nan()) {
            break;
        }
        ground = classify_against_model(points_m, cells, dem, raster, test);
    }
    ground
}

/// The test of a point against the bare-earth model z̄ with slope |∇z̄|:
/// with t = `et_m + es_m · |∇z̄|`, ground when −`below` · t ≤ z − z̄ ≤ t.
///
/// The slope |∇z̄| at a cell is the central difference of z̄ over
/// ±h cells, h = max(1, round(`slope_half_span_m` / cell)), i.e. over a
/// baseline of about 2 · `slope_half_span_m` whatever the cell size (clamped
/// at the raster's edges, as the one-cell difference always was).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PointTest {
    /// Elevation threshold, metres.
    pub et_m: f64,
    /// Elevation scalar, metres per unit slope.
    pub es_m: f64,
    /// How many thresholds a ground point may lie below the model.
    pub below: f64,
    /// Half the baseline the model's slope is measured over, metres (the
    /// cell size or less: ±1 cell).
    pub slope_half_span_m: f64,
}

/// Fills the holes (NaN) of a bare-earth raster, then keeps the points that
/// pass `test` against its bilinear interpolation.
pub(crate) fn classify_against_model(
    points_m: &[Point3<f64>],
    cells: &[usize],
    mut dem: Vec<f64>,
    raster: &Raster,
    test: PointTest,
) -> Vec<usize> {
    let (nx, ny, c, x0, y0) = (raster.nx, raster.ny, raster.cell_m, raster.x0, raster.y0);
    let holes: Vec<bool> = dem.iter().map(|v| v.is_nan()).collect();
    fill_nearest(&mut dem, nx, ny);
    inpaint_harmonic(&mut dem, &holes, nx, ny, 300);
    // Slope of the model (central differences, rise over run).
    let at = |i: isize, j: isize| -> f64 {
        let i = i.clamp(0, nx as isize - 1) as usize;
        let j = j.clamp(0, ny as isize - 1) as usize;
        dem[j * nx + i]
    };
    let h = ((test.slope_half_span_m / c).round() as isize).max(1);
    let span_m = 2.0 * h as f64 * c;
    let slope: Vec<f64> = (0..nx * ny)
        .map(|k| {
            let (i, j) = ((k % nx) as isize, (k / nx) as isize);
            let gx = (at(i + h, j) - at(i - h, j)) / span_m;
            let gy = (at(i, j + h) - at(i, j - h)) / span_m;
            (gx * gx + gy * gy).sqrt()
        })
        .collect();
    // Bilinear interpolation between cell centres.
    let model_at = |x: f64, y: f64| -> f64 {
        let u = ((x - x0) / c - 0.5).clamp(0.0, (nx - 1) as f64);
        let v = ((y - y0) / c - 0.5).clamp(0.0, (ny - 1) as f64);
        let (i, j) = (u.floor() as isize, v.floor() as isize);
        let (fu, fv) = (u - i as f64, v - j as f64);
        at(i, j) * (1.0 - fu) * (1.0 - fv)
            + at(i + 1, j) * fu * (1.0 - fv)
            + at(i, j + 1) * (1.0 - fu) * fv
            + at(i + 1, j + 1) * fu * fv
    };
    points_m
        .iter()
        .zip(cells)
        .enumerate()
        .filter(|&(_, (q, &k))| {
            let thr = test.et_m + test.es_m * slope[k];
            let d = q.z - model_at(q.x, q.y);
            d <= thr && d >= -test.below * thr
        })
        .map(|(i, _)| i)
        .collect()
}
