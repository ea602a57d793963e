//! The tour: the order in which the chosen views are flown, an open path from
//! the start to the end (thesis §5.3.3).
//!
//! The cost of a leg a → b is its length plus a detour estimate for every
//! keep-out ellipsoid it crosses: in the ellipsoid's unit-sphere coordinates
//! p = diag(1/aᵢ) Rᵀ (x − c) the leg's chord through the sphere is found in
//! closed form; going around a sphere instead of through it costs π/2 times
//! the chord (half the great circle over the chord's diameter), so the leg is
//! charged (π/2 − 1) × the chord's length in metres. A leg that merely passes
//! close costs its length.
//!
//! The order: nearest neighbour from the start, then 2-opt (reverse a run of
//! interior views) and Or-opt (move a run of 1–3 views elsewhere, either
//! direction) until neither improves by more than 1e-9 m. The start and the
//! end stay fixed. [`brute_force`] is the exact reference for small instances.

use nalgebra::{Point3, Vector3};

use super::problem::TrajectoryProblem;
use crate::scene::keepout::Ellipsoid;

/// An ordered tour.
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    /// View indices (into the input slice) in flight order.
    pub order: Vec<usize>,
    /// Total cost, metres (length plus detour estimates).
    pub cost_m: f64,
}

/// Length of the chord of segment a–b inside the ellipsoid, metres (0 when it misses).
pub fn chord_inside_m(a: &Point3<f64>, b: &Point3<f64>, e: &Ellipsoid) -> f64 {
    let c = Vector3::from(e.centre_m);
    let to_unit = |p: &Point3<f64>| {
        let d = p.coords - c;
        Vector3::from_fn(|i, _| {
            let axis = Vector3::new(e.axes[0][i], e.axes[1][i], e.axes[2][i]);
            axis.dot(&d) / e.semi_axes_m[i]
        })
    };
    let (p0, p1) = (to_unit(a), to_unit(b));
    let d = p1 - p0;
    let qa = d.norm_squared();
    if qa < 1e-18 {
        return 0.0;
    }
    let qb = 2.0 * p0.dot(&d);
    let qc = p0.norm_squared() - 1.0;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc <= 0.0 {
        return 0.0;
    }
    let sq = disc.sqrt();
    let t0 = ((-qb - sq) / (2.0 * qa)).max(0.0);
    let t1 = ((-qb + sq) / (2.0 * qa)).min(1.0);
    if t1 <= t0 {
        return 0.0;
    }
    (t1 - t0) * (b - a).norm()
}

/// Cost of the leg a → b, metres.
pub fn leg_cost_m(a: &Point3<f64>, b: &Point3<f64>, keep_outs: &[Ellipsoid]) -> f64 {
    let detour: f64 = keep_outs
        .iter()
        .map(|e| chord_inside_m(a, b, e) * (std::f64::consts::FRAC_PI_2 - 1.0))
        .sum();
    (b - a).norm() + detour
}

fn matrix(
    start: &Point3<f64>,
    end: &Point3<f64>,
    views: &[Point3<f64>],
    keep_outs: &[Ellipsoid],
) -> Vec<Vec<f64>> {
    // node 0 = start, 1..=n views, n+1 = end
    let mut pts = vec![*start];
    pts.extend_from_slice(views);
    pts.push(*end);
    pts.iter()
        .map(|a| pts.iter().map(|b| leg_cost_m(a, b, keep_outs)).collect())
        .collect()
}

fn path_cost(d: &[Vec<f64>], seq: &[usize]) -> f64 {
    seq.windows(2).map(|w| d[w[0]][w[1]]).sum()
}

/// The tour of a trajectory problem: its views in the given order when
/// `keep_view_order` is set (the gates of a race course), else [`plan`]'s.
pub fn of_problem(p: &TrajectoryProblem) -> Tour {
    let views: Vec<Point3<f64>> = p.views.iter().map(|v| v.position_m).collect();
    if !p.keep_view_order {
        return plan(&p.start_m, &p.end_m, &views, &p.keep_outs);
    }
    let mut cost_m = 0.0;
    let mut prev = p.start_m;
    for q in views.iter().chain([&p.end_m]) {
        cost_m += leg_cost_m(&prev, q, &p.keep_outs);
        prev = *q;
    }
    Tour {
        order: (0..views.len()).collect(),
        cost_m,
    }
}

/// Plans the tour start → all views → end.
pub fn plan(
    start: &Point3<f64>,
    end: &Point3<f64>,
    views: &[Point3<f64>],
    keep_outs: &[Ellipsoid],
) -> Tour {
    let n = views.len();
    let d = matrix(start, end, views, keep_outs);
    // nearest neighbour
    let mut seq = vec![0usize];
    let mut left: Vec<usize> = (1..=n).collect();
    while !left.is_empty() {
        let cur = *seq.last().unwrap_or(&0);
        let (pos, _) = left
            .iter()
            .enumerate()
            .min_by(|a, b| d[cur][*a.1].total_cmp(&d[cur][*b.1]))
            .unwrap_or((0, &0)); // left is non-empty
        seq.push(left.remove(pos));
    }
    seq.push(n + 1);
    improve(&d, &mut seq);
    Tour {
        order: seq[1..=n].iter().map(|i| i - 1).collect(),
        cost_m: path_cost(&d, &seq),
    }
}

fn improve(d: &[Vec<f64>], seq: &mut Vec<usize>) {
    let m = seq.len();
    let mut best = path_cost(d, seq);
    for _round in 0..1000 {
        let mut improved = false;
        // 2-opt: reverse seq[i..=j] for interior i ≤ j
        for i in 1..m - 1 {
            for j in i + 1..m - 1 {
                let delta = d[seq[i - 1]][seq[j]] + d[seq[i]][seq[j + 1]]
                    - d[seq[i - 1]][seq[i]]
                    - d[seq[j]][seq[j + 1]];
                if delta < -1e-9 {
                    seq[i..=j].reverse();
                    improved = true;
                }
            }
        }
        // Or-opt: move a run of len 1..=3 to another place, maybe reversed
        for len in 1..=3usize {
            let mut i = 1;
            while i + len < m {
                let run: Vec<usize> = seq[i..i + len].to_vec();
                let mut rest: Vec<usize> = seq[..i].to_vec();
                rest.extend_from_slice(&seq[i + len..]);
                let mut done = false;
                for p in 1..rest.len() {
                    for rev in [false, true] {
                        let mut r = run.clone();
                        if rev {
                            r.reverse();
                        }
                        let mut cand = rest[..p].to_vec();
                        cand.extend_from_slice(&r);
                        cand.extend_from_slice(&rest[p..]);
                        let c = path_cost(d, &cand);
                        if c < best - 1e-9 {
                            *seq = cand;
                            best = c;
                            improved = true;
                            done = true;
                            break;
                        }
                    }
                    if done {
                        break;
                    }
                }
                i += 1;
            }
        }
        best = path_cost(d, seq);
        if !improved {
            break;
        }
    }
}

/// The exact tour by enumerating every order (for tests; n ≤ 9).
pub fn brute_force(
    start: &Point3<f64>,
    end: &Point3<f64>,
    views: &[Point3<f64>],
    keep_outs: &[Ellipsoid],
) -> Tour {
    let n = views.len();
    let d = matrix(start, end, views, keep_outs);
    let mut perm: Vec<usize> = (1..=n).collect();
    let mut best = (f64::INFINITY, perm.clone());
    heap(&mut perm, n, &mut |p| {
        let mut seq = vec![0];
        seq.extend_from_slice(p);
        seq.push(n + 1);
        let c = path_cost(&d, &seq);
        if c < best.0 {
            best = (c, p.to_vec());
        }
    });
    Tour {
        order: best.1.iter().map(|i| i - 1).collect(),
        cost_m: best.0,
    }
}

fn heap(a: &mut [usize], k: usize, visit: &mut impl FnMut(&[usize])) {
    if k <= 1 {
        visit(a);
        return;
    }
    for i in 0..k - 1 {
        heap(a, k - 1, visit);
        if k.is_multiple_of(2) {
            a.swap(i, k - 1);
        } else {
            a.swap(0, k - 1);
        }
    }
    heap(a, k - 1, visit);
}
