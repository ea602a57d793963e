//! The convergence test, and what is reported when SCvx stops without it.
//!
//! SCvx has converged when the accepted step (∞-norm, scaled) is below
//! `tol_step`, the virtual control ‖ν‖₁ (scaled) below `tol_virtual`, and
//! every virtual buffer on a linearised constraint below its group's tolerance
//! (`tol_buffer_ctcs` for the CTCS group, `tol_buffer` for the others): a
//! buffer is slack the linearisation leaves in a nonconvex constraint.
//!
//! Slack that persists once the steps are small (below 10 `tol_step`, ν
//! within tolerance) means the exact-penalty weight of its group is below the
//! constraint's multiplier: the group's weight is raised by `w_buffer_growth`
//! (up to `w_buffer_max`).

use super::layout::Layout;
use super::settings::ScvxSettings;
use super::solution::NotConverged;
use super::subproblem::Subproblem;

/// Largest buffer of one group in a subproblem solution.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BufferMax {
    /// Largest buffer value.
    pub value: f64,
    /// Its index within the group (segment, node·zones + zone, node, view).
    pub index: usize,
    /// Sum of the group's buffers.
    pub sum: f64,
}

/// Largest buffer of each group in a subproblem solution.
pub(super) fn buffers(lay: &Layout, sol: &[f64]) -> [BufferMax; 5] {
    let mut out = [BufferMax::default(); 5];
    for (g, (c0, len)) in lay.groups().iter().enumerate() {
        for (i, b) in sol[*c0..c0 + len].iter().enumerate() {
            let b = b.max(0.0);
            out[g].sum += b;
            if b > out[g].value {
                out[g].value = b;
                out[g].index = i;
            }
        }
    }
    out
}

/// Tolerance of a buffer group.
fn buffer_tol(set: &ScvxSettings, g: usize) -> f64 {
    if g == 0 {
        set.tol_buffer_ctcs
    } else {
        set.tol_buffer
    }
}

/// What the test decided after one iteration.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Verdict {
    /// Step, virtual control and every buffer within tolerance.
    Converged,
    /// Small steps, but these buffer groups still have slack: raise their weights.
    RaiseBuffers(Vec<usize>),
    /// Neither.
    Continue,
}

/// The test's memory: what the last iteration left above tolerance.
pub(super) struct Convergence {
    /// The group with the largest buffer relative to its tolerance.
    last_slack: Option<(usize, BufferMax)>,
    /// The last step (scaled ∞-norm).
    last_step: f64,
    /// The last ‖ν‖₁ (scaled).
    last_virtual: f64,
}

impl Convergence {
    pub fn new() -> Self {
        Self {
            last_slack: None,
            last_step: f64::INFINITY,
            last_virtual: f64::INFINITY,
        }
    }

    /// The test after an iteration with this step, ‖ν‖₁ and buffers.
    pub fn test(
        &mut self,
        set: &ScvxSettings,
        accepted: bool,
        step: f64,
        nu_l1: f64,
        bufs: &[BufferMax; 5],
    ) -> Verdict {
        // honest convergence: the step, the virtual control and every
        // buffer on a linearised constraint below tolerance
        let slack: Vec<usize> = (0..5)
            .filter(|&g| bufs[g].value > buffer_tol(set, g))
            .collect();
        self.last_slack = slack.iter().map(|&g| (g, bufs[g])).max_by(|a, b| {
            (a.1.value / buffer_tol(set, a.0)).total_cmp(&(b.1.value / buffer_tol(set, b.0)))
        });
        self.last_step = step;
        self.last_virtual = nu_l1;
        if accepted && step < set.tol_step && nu_l1 < set.tol_virtual && slack.is_empty() {
            return Verdict::Converged;
        }
        // slack that persists once the steps are small: the exact-penalty
        // weight is below the constraint's multiplier, so raise it
        if accepted && step < 10.0 * set.tol_step && nu_l1 < set.tol_virtual && !slack.is_empty() {
            return Verdict::RaiseBuffers(slack);
        }
        Verdict::Continue
    }

    /// Why SCvx stopped without converging after `iterations`: the worst
    /// buffer, else the virtual control, else the step.
    pub fn not_converged(&self, sp: &Subproblem<'_>, iterations: usize) -> NotConverged {
        let set = sp.set;
        match self.last_slack {
            Some((g, b)) => NotConverged {
                constraint: sp.buffer_name(g, b.index),
                value: b.value,
                tolerance: buffer_tol(set, g),
                iterations,
            },
            None if self.last_virtual >= set.tol_virtual => NotConverged {
                constraint: "virtual_control".into(),
                value: self.last_virtual,
                tolerance: set.tol_virtual,
                iterations,
            },
            None => NotConverged {
                constraint: "trust_region_step".into(),
                value: self.last_step,
                tolerance: set.tol_step,
                iterations,
            },
        }
    }
}

/// Raises the weights of the buffer `groups` by `w_buffer_growth`, up to `w_buffer_max`.
pub(super) fn raise_buffer_weights(set: &ScvxSettings, w_buf: &mut [f64; 5], groups: &[usize]) {
    for &g in groups {
        w_buf[g] = (w_buf[g] * set.w_buffer_growth).min(set.w_buffer_max);
    }
}
