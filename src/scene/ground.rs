//! Ground removal: SMRF ([`super::smrf`]) or the Progressive
//! Morphological Filter (Zhang, Chen, Whitman, Shyu, Yan, Zhang 2003, IEEE
//! TGRS 41(4)) in two variants.
//!
//! **Windows and thresholds** (both variants, PCL's parameter names). With cell
//! size c, base b and iteration k = 0, 1, …, the window is
//! wₖ = c (2 bᵏ + 1) (exponential) or wₖ = c (2 (k + 1) b + 1) (linear), grown
//! while w_{k−1} < w_max, and the height threshold is
//! dh₀ = dh_init, dhₖ = min(s (wₖ − w_{k−1}) c + dh_init, dh_max)  (Zhang eq. 6),
//! with s the terrain slope.
//!
//! **`pcl` variant** — exactly PCL's `ProgressiveMorphologicalFilter`: the
//! morphological opening is applied to the points themselves. For window w,
//! erosion gives each point the minimum z of all (still-ground) points in the
//! axis-aligned square of side w centred on it, dilation then the maximum of
//! the eroded values over the same square; a point stays ground while
//! z − z_opened < dhₖ. Range minima and maxima come from a 2-D k-d tree with
//! per-node aggregates, O(√n) per query instead of PCL's octree box search.
//!
//! **`grid` variant** — Zhang's raster formulation plus a final
//! surface test. The lowest return of each cell of size c forms a surface
//! (empty cells filled from their nearest filled neighbour); it is opened with
//! square windows of wₖ / c cells (van Herk / Gil–Werman running min/max, O(1)
//! per cell per pass); a cell whose surface drops by more than dhₖ in one
//! opening is an object cell. Object cells are then removed and re-filled from
//! the remaining ground cells, giving a bare-earth model that is bilinearly
//! interpolated at every point; a point is ground when it lies within
//! dh_init + s · c · |∇z| of that model (the slope-scaled elevation test of
//! SMRF, Pingel et al. 2013). Classifying every point against the final model,
//! instead of against the opened surface of its own cell, is what lowers the
//! type I error on steep terrain: ground points on a slope stay ground.

use nalgebra::Point3;

use super::raster::{
    classify_against_model, fill_nearest, refine, running_extremum, PointTest, Raster,
};
use super::settings::GroundSection;

/// The series of (window size m, height threshold m) of the filter.
pub fn windows_and_thresholds(p: &GroundSection) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut window = 0.0;
    let mut k = 0i32;
    while window < p.max_window_m {
        window = if p.exponential {
            p.cell_m * (2.0 * p.base.powi(k) + 1.0)
        } else {
            p.cell_m * (2.0 * (k + 1) as f64 * p.base + 1.0)
        };
        let thr = match out.last() {
            None => p.initial_distance_m,
            Some(&(prev, _)) => p.slope * (window - prev) * p.cell_m + p.initial_distance_m,
        };
        out.push((window, thr.min(p.max_distance_m)));
        k += 1;
    }
    out
}

/// Indices of ground points (ascending) by the chosen variant.
pub fn ground_indices(points_m: &[Point3<f64>], p: &GroundSection) -> Vec<usize> {
    if points_m.is_empty() {
        return Vec::new();
    }
    match p.variant.as_str() {
        "pcl" => pmf_pcl(points_m, p),
        "grid" => pmf_grid(points_m, p),
        _ => super::smrf::smrf(points_m, p),
    }
}

// ---------------------------------------------------------------- pcl variant

/// A static 2-D k-d tree over (x, y) with per-node min and max of a value.
struct RangeTree {
    /// Point indices, permuted into tree order.
    order: Vec<u32>,
    xy: Vec<[f64; 2]>,
    nodes: Vec<Node>,
}

#[derive(Clone, Copy)]
struct Node {
    lo: [f64; 2],
    hi: [f64; 2],
    start: u32,
    end: u32,
    left: u32, // 0 = leaf
    right: u32,
}

const LEAF: usize = 12;

impl RangeTree {
    fn new(xy: Vec<[f64; 2]>) -> Self {
        let mut order: Vec<u32> = (0..xy.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * xy.len() / LEAF + 2);
        Self::build(&xy, &mut order, 0, xy.len(), 0, &mut nodes);
        Self { order, xy, nodes }
    }

    fn build(
        xy: &[[f64; 2]],
        order: &mut [u32],
        start: usize,
        end: usize,
        depth: usize,
        nodes: &mut Vec<Node>,
    ) -> u32 {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for &i in &order[start..end] {
            let p = xy[i as usize];
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let id = nodes.len() as u32;
        nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            end: end as u32,
            left: 0,
            right: 0,
        });
        if end - start > LEAF {
            let axis = if hi[0] - lo[0] >= hi[1] - lo[1] {
                0
            } else {
                depth % 2
            };
            let mid = (start + end) / 2;
            order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
                xy[a as usize][axis].total_cmp(&xy[b as usize][axis])
            });
            let l = Self::build(xy, order, start, mid, depth + 1, nodes);
            let r = Self::build(xy, order, mid, end, depth + 1, nodes);
            nodes[id as usize].left = l;
            nodes[id as usize].right = r;
        }
        id
    }

    /// Per-node aggregate of `values` (indexed by original point index).
    fn aggregate(&self, values: &[f64], take_min: bool) -> Vec<f64> {
        let mut agg = vec![0.0; self.nodes.len()];
        // Children always have larger ids than their parent: go backwards.
        for id in (0..self.nodes.len()).rev() {
            let n = self.nodes[id];
            agg[id] = if n.left == 0 {
                let it = self.order[n.start as usize..n.end as usize]
                    .iter()
                    .map(|&i| values[i as usize]);
                if take_min {
                    it.fold(f64::INFINITY, f64::min)
                } else {
                    it.fold(f64::NEG_INFINITY, f64::max)
                }
            } else if take_min {
                agg[n.left as usize].min(agg[n.right as usize])
            } else {
                agg[n.left as usize].max(agg[n.right as usize])
            };
        }
        agg
    }

    /// Min (or max) of `values` over points with |x − qx| ≤ h and |y − qy| ≤ h.
    fn query(
        &self,
        q: [f64; 2],
        h: f64,
        values: &[f64],
        agg: &[f64],
        take_min: bool,
        stack: &mut Vec<u32>,
    ) -> f64 {
        let (blo, bhi) = ([q[0] - h, q[1] - h], [q[0] + h, q[1] + h]);
        let better = |a: f64, b: f64| if take_min { a < b } else { a > b };
        let mut best = if take_min {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        };
        stack.clear();
        stack.push(0);
        while let Some(id) = stack.pop() {
            let n = &self.nodes[id as usize];
            if n.hi[0] < blo[0] || n.lo[0] > bhi[0] || n.hi[1] < blo[1] || n.lo[1] > bhi[1] {
                continue;
            }
            if !better(agg[id as usize], best) {
                continue; // cannot improve
            }
            let inside =
                n.lo[0] >= blo[0] && n.hi[0] <= bhi[0] && n.lo[1] >= blo[1] && n.hi[1] <= bhi[1];
            if inside {
                best = agg[id as usize];
            } else if n.left == 0 {
                for &i in &self.order[n.start as usize..n.end as usize] {
                    let p = self.xy[i as usize];
                    if p[0] >= blo[0]
                        && p[0] <= bhi[0]
                        && p[1] >= blo[1]
                        && p[1] <= bhi[1]
                        && better(values[i as usize], best)
                    {
                        best = values[i as usize];
                    }
                }
            } else {
                stack.push(n.left);
                stack.push(n.right);
            }
        }
        best
    }
}

fn pmf_pcl(points_m: &[Point3<f64>], p: &GroundSection) -> Vec<usize> {
    use rayon::prelude::*;
    let mut ground: Vec<usize> = (0..points_m.len()).collect();
    for (window, thr) in windows_and_thresholds(p) {
        let h = window / 2.0;
        let xy: Vec<[f64; 2]> = ground
            .iter()
            .map(|&i| [points_m[i].x, points_m[i].y])
            .collect();
        let z: Vec<f64> = ground.iter().map(|&i| points_m[i].z).collect();
        let tree = RangeTree::new(xy);
        // The minimum (erosion) or maximum (dilation) of `v` within the window round
        // each point.
        let window_extreme = |v: &[f64], take_min: bool| -> Vec<f64> {
            let agg = tree.aggregate(v, take_min);
            (0..ground.len())
                .into_par_iter()
                .map_init(Vec::new, |stack, k| {
                    tree.query(tree.xy[k], h, v, &agg, take_min, stack)
                })
                .collect()
        };
        let opened = window_extreme(&window_extreme(&z, true), false);
        ground = ground
            .iter()
            .enumerate()
            .filter(|&(k, _)| z[k] - opened[k] < thr)
            .map(|(_, &i)| i)
            .collect();
    }
    ground
}

// --------------------------------------------------------------- grid variant

/// Separable square-window erosion or dilation of a raster, `r` cells each side.
fn morph(src: &[f64], nx: usize, ny: usize, r: usize, take_min: bool) -> Vec<f64> {
    let mut tmp = vec![0.0; nx * ny];
    let (mut g, mut h) = (Vec::new(), Vec::new());
    let mut row_out = vec![0.0; nx];
    for j in 0..ny {
        running_extremum(
            &src[j * nx..(j + 1) * nx],
            r,
            take_min,
            &mut g,
            &mut h,
            &mut row_out,
        );
        tmp[j * nx..(j + 1) * nx].copy_from_slice(&row_out);
    }
    let mut out = vec![0.0; nx * ny];
    let mut col = vec![0.0; ny];
    let mut col_out = vec![0.0; ny];
    for i in 0..nx {
        for j in 0..ny {
            col[j] = tmp[j * nx + i];
        }
        running_extremum(&col, r, take_min, &mut g, &mut h, &mut col_out);
        for j in 0..ny {
            out[j * nx + i] = col_out[j];
        }
    }
    out
}

/// Model refinement passes of the grid variant (measured on ISPRS samp11:
/// 0 → 10.6 %, 1 → 9.96 %, 2 → 9.69 % total error).
const REFINE_PASSES: usize = 2;

fn pmf_grid(points_m: &[Point3<f64>], p: &GroundSection) -> Vec<usize> {
    let raster = Raster::covering(points_m, p.cell_m);
    let (nx, ny, c) = (raster.nx, raster.ny, raster.cell_m);
    let (zmin, cells) = raster.lowest(points_m);
    let occupied: Vec<bool> = zmin.iter().map(|v| !v.is_nan()).collect();
    let mut surface = zmin.clone();
    fill_nearest(&mut surface, nx, ny);
    // Progressive opening; flag cells whose surface drops by more than dh_k.
    let mut object = vec![false; nx * ny];
    for (window, thr) in windows_and_thresholds(p) {
        let r = ((window / c - 1.0) / 2.0).round().max(1.0) as usize;
        let eroded = morph(&surface, nx, ny, r, true);
        let opened = morph(&eroded, nx, ny, r, false);
        for k in 0..nx * ny {
            if surface[k] - opened[k] > thr {
                object[k] = true;
            }
        }
        surface = opened;
    }
    // Bare-earth model from the ground cells' lowest returns.
    let mut dem: Vec<f64> = (0..nx * ny)
        .map(|k| {
            if occupied[k] && !object[k] {
                zmin[k]
            } else {
                f64::NAN
            }
        })
        .collect();
    if dem.iter().all(|v| v.is_nan()) {
        dem = surface.clone();
    }
    let test = PointTest {
        et_m: p.initial_distance_m,
        es_m: p.slope * c,
        below: 1.0,
        slope_half_span_m: c,
    };
    let ground = classify_against_model(points_m, &cells, dem, &raster, test);
    refine(points_m, &cells, ground, &raster, test, REFINE_PASSES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pcl_window_series_matches_pcl_for_tutorial_settings() {
        let p = GroundSection::pcl_tutorial();
        let w = windows_and_thresholds(&p);
        assert_eq!(
            w,
            vec![(3.0, 0.5), (5.0, 2.5), (9.0, 3.0), (17.0, 3.0), (33.0, 3.0)]
        );
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn running_extremum_matches_naive() {
        let v: Vec<f64> = (0..37).map(|i| ((i * 7919) % 23) as f64 - 5.0).collect();
        for r in 0..6 {
            let mut out = vec![0.0; v.len()];
            let (mut g, mut h) = (Vec::new(), Vec::new());
            for take_min in [true, false] {
                running_extremum(&v, r, take_min, &mut g, &mut h, &mut out);
                for i in 0..v.len() {
                    let lo = i.saturating_sub(r);
                    let hi = (i + r).min(v.len() - 1);
                    let w = v[lo..=hi].iter().copied();
                    let e = if take_min {
                        w.fold(f64::INFINITY, f64::min)
                    } else {
                        w.fold(f64::NEG_INFINITY, f64::max)
                    };
                    assert_eq!(out[i], e, "r={r} i={i} min={take_min}");
                }
            }
        }
    }

    #[test]
    fn range_tree_matches_brute_force() {
        let pts: Vec<[f64; 2]> = (0..500)
            .map(|i| [((i * 37) % 101) as f64 * 0.3, ((i * 53) % 97) as f64 * 0.3])
            .collect();
        let z: Vec<f64> = (0..500).map(|i| ((i * 7) % 31) as f64).collect();
        let t = RangeTree::new(pts.clone());
        let agg = t.aggregate(&z, true);
        let mut st = Vec::new();
        for k in (0..500).step_by(7) {
            let q = pts[k];
            let got = t.query(q, 2.0, &z, &agg, true, &mut st);
            let want = (0..500)
                .filter(|&i| (pts[i][0] - q[0]).abs() <= 2.0 && (pts[i][1] - q[1]).abs() <= 2.0)
                .map(|i| z[i])
                .fold(f64::INFINITY, f64::min);
            assert_eq!(got, want);
        }
    }
}

/// Classification errors of a ground filter against reference ground points
/// (the ISPRS filter-test measures), in percent of points.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GroundErrors {
    /// Points in the sample.
    pub points: usize,
    /// Reference ground points matched in the sample.
    pub reference_ground: usize,
    /// Type I: ground points rejected, % of reference ground.
    pub type_i_pct: f64,
    /// Type II: object points accepted as ground, % of reference objects.
    pub type_ii_pct: f64,
    /// Total: misclassified points, % of all points.
    pub total_pct: f64,
}

/// Compares a predicted ground set with reference ground points, matching
/// points by coordinates within `tol_m` (exact duplicates are matched one to
/// one, as often as the reference lists them).
pub fn classification_errors(
    points_m: &[Point3<f64>],
    predicted_ground: &[usize],
    reference_ground_m: &[Point3<f64>],
    tol_m: f64,
) -> GroundErrors {
    use std::collections::HashMap;
    let key = |p: &Point3<f64>| {
        (
            (p.x / tol_m).round() as i64,
            (p.y / tol_m).round() as i64,
            (p.z / tol_m).round() as i64,
        )
    };
    let mut remaining: HashMap<(i64, i64, i64), usize> = HashMap::new();
    for p in reference_ground_m {
        *remaining.entry(key(p)).or_default() += 1;
    }
    let mut is_ref = vec![false; points_m.len()];
    for (i, p) in points_m.iter().enumerate() {
        if let Some(c) = remaining.get_mut(&key(p)) {
            if *c > 0 {
                *c -= 1;
                is_ref[i] = true;
            }
        }
    }
    let mut pred = vec![false; points_m.len()];
    for &i in predicted_ground {
        pred[i] = true;
    }
    let n_ref = is_ref.iter().filter(|&&g| g).count();
    let n_obj = points_m.len() - n_ref;
    let type_i = (0..points_m.len())
        .filter(|&i| is_ref[i] && !pred[i])
        .count();
    let type_ii = (0..points_m.len())
        .filter(|&i| !is_ref[i] && pred[i])
        .count();
    let pct = |a: usize, b: usize| {
        if b == 0 {
            0.0
        } else {
            100.0 * a as f64 / b as f64
        }
    };
    GroundErrors {
        points: points_m.len(),
        reference_ground: n_ref,
        type_i_pct: pct(type_i, n_ref),
        type_ii_pct: pct(type_ii, n_obj),
        total_pct: pct(type_i + type_ii, points_m.len()),
    }
}
