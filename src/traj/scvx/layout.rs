//! Where each decision variable of the subproblem sits in Clarabel's vector.
//!
//! ```text
//! [ x̂_0 … x̂_{N−1} | û_0 … û_{N−1} | ŝ_0 … ŝ_{N−2} | ν⁺ | ν⁻ | b ]
//!   N·14            N·4             N−1             (N−1)·14 each
//! b = [ CTCS (N−1) | keep-out (one per pair) | line of sight (N) | view look (views) | slow zone (N or 0) ]
//! ```
//!
//! x̂, û, ŝ are scaled (see [`super::subproblem`]); ν = ν⁺ − ν⁻ is the virtual
//! control of each segment and b ≥ 0 the virtual buffers of the linearised
//! nonconvex rows, in the five groups of [`BUFFER_GROUPS`]. Only x̂, û and ŝ
//! have a quadratic cost (the trust region and the effort), so P is diagonal
//! on the first `ivp` columns.
//!
//! A keep-out gets a linearised row only at the nodes whose first guess is
//! near it ([`KEEP_OUT_ROW_REACH_M`]); the others are left to the CTCS
//! integral.

use nalgebra::Vector3;

use crate::traj::model::{State, NU, NX};
use crate::traj::problem::{LosMode, TrajectoryProblem};

/// The groups of virtual buffers, in layout order.
pub const BUFFER_GROUPS: [&str; 5] = [
    "ctcs",
    "keep_out",
    "line_of_sight",
    "view_look",
    "slow_zone",
];

/// A keep-out gets a linearised row at a node when the node's first guess
/// is within this distance of the ellipsoid (beyond its largest semi-axis),
/// plus twice the guess's longest segment. The rest are far enough that the
/// trust region does not bring the node near them; they stay in the CTCS
/// integral and in the verification, so a node that does get near one is
/// still penalised and refused. On a small scene every pair has a row.
pub const KEEP_OUT_ROW_REACH_M: f64 = 15.0;

/// The column of every variable.
pub(super) struct Layout {
    pub n: usize,
    /// Keep-out ellipsoids (all of them are in the CTCS integral).
    pub n_ko: usize,
    /// The (node, keep-out) pairs with a linearised row, by node: keep-outs
    /// far from a node's reference are left to the CTCS integral.
    pub ko_pairs: Vec<(usize, usize)>,
    /// `ko_pairs[ko_start[k]..ko_start[k + 1]]` are node k's.
    pub ko_start: Vec<usize>,
    pub n_views: usize,
    /// Slow-zone rows (n in the triggered mode, else 0).
    pub n_slow: usize,
    pub iu: usize,
    pub is: usize,
    pub ivp: usize,
    pub ivm: usize,
    pub ib: usize,
    pub nvar: usize,
}

impl Layout {
    /// The layout of `p` with the keep-out rows of the first guess `guess_x`.
    pub fn new(p: &TrajectoryProblem, guess_x: &[State]) -> Self {
        let n = p.nodes;
        let iu = n * NX;
        let is = iu + n * NU;
        let ivp = is + (n - 1);
        let ivm = ivp + (n - 1) * NX;
        let ib = ivm + (n - 1) * NX;
        let (ko_pairs, ko_start) = keep_out_pairs(p, guess_x);
        let mut l = Layout {
            n,
            n_ko: p.keep_outs.len(),
            ko_pairs,
            ko_start,
            n_views: p.views.len(),
            n_slow: if p.los.mode == LosMode::Triggered {
                n
            } else {
                0
            },
            iu,
            is,
            ivp,
            ivm,
            ib,
            nvar: 0,
        };
        l.nvar = ib + l.n_buffers();
        l
    }

    pub fn x(&self, k: usize, i: usize) -> usize {
        k * NX + i
    }
    pub fn u(&self, k: usize, j: usize) -> usize {
        self.iu + k * NU + j
    }
    pub fn s(&self, k: usize) -> usize {
        self.is + k
    }
    pub fn nu_p(&self, k: usize, i: usize) -> usize {
        self.ivp + k * NX + i
    }
    pub fn nu_m(&self, k: usize, i: usize) -> usize {
        self.ivm + k * NX + i
    }
    // buffers: CTCS (n−1), keep-out (one per pair), LoS (n), view look (n_views)
    pub fn b_ctcs(&self, k: usize) -> usize {
        self.ib + k
    }
    pub fn b_ko(&self, pair: usize) -> usize {
        self.ib + (self.n - 1) + pair
    }
    pub fn b_los(&self, k: usize) -> usize {
        self.ib + (self.n - 1) + self.ko_pairs.len() + k
    }
    pub fn b_view(&self, v: usize) -> usize {
        self.ib + (self.n - 1) + self.ko_pairs.len() + self.n + v
    }
    pub fn b_slow(&self, k: usize) -> usize {
        self.ib + (self.n - 1) + self.ko_pairs.len() + self.n + self.n_views + k
    }
    /// Start column and length of each buffer group.
    pub fn groups(&self) -> [(usize, usize); 5] {
        [
            (self.b_ctcs(0), self.n - 1),
            (self.ib + (self.n - 1), self.ko_pairs.len()),
            (self.b_los(0), self.n),
            (self.b_view(0), self.n_views),
            (self.b_slow(0), self.n_slow),
        ]
    }
    fn n_buffers(&self) -> usize {
        (self.n - 1) + self.ko_pairs.len() + self.n + self.n_views + self.n_slow
    }
}

/// The (node, keep-out) pairs of the linearised keep-out rows, by node, and
/// where each node's pairs start.
fn keep_out_pairs(p: &TrajectoryProblem, xs: &[State]) -> (Vec<(usize, usize)>, Vec<usize>) {
    let longest_m = xs
        .windows(2)
        .map(|w| (w[1].fixed_rows::<3>(0) - w[0].fixed_rows::<3>(0)).norm())
        .fold(0.0, f64::max);
    let reach_m = KEEP_OUT_ROW_REACH_M + 2.0 * longest_m;
    let mut pairs = Vec::new();
    let mut start = Vec::with_capacity(xs.len() + 1);
    for (k, x) in xs.iter().enumerate() {
        start.push(pairs.len());
        let r = x.fixed_rows::<3>(0).into_owned();
        for (e, ko) in p.keep_outs.iter().enumerate() {
            let c = Vector3::from(ko.centre_m);
            let a = ko.semi_axes_m.iter().copied().fold(0.0, f64::max);
            if (r - c).norm() - a <= reach_m {
                pairs.push((k, e));
            }
        }
    }
    start.push(pairs.len());
    (pairs, start)
}
