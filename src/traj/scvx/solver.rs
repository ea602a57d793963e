//! The SCvx loop: iterate ([`super::iterate`]), take or reject the step and
//! adapt the trust weight ([`super::trust_region`]), test for convergence and
//! raise the weights of buffers whose slack persists
//! ([`super::convergence`]), until converged or at `max_iterations`.

use std::time::Instant;

use super::convergence::{raise_buffer_weights, Convergence, Verdict};
use super::cost::Weights;
use super::iterate::{iterate, Candidate};
use super::log;
use super::solution::{IterationLog, NotConverged};
use super::subproblem::Subproblem;
use super::trust_region;
use super::variables::Iterate;
use super::workspace::Workspace;
use crate::traj::discretize::Segment;
use crate::traj::error::TrajectoryError;

/// What the loop ends with.
pub(super) struct Outcome {
    /// The last accepted iterate.
    pub re: Iterate,
    /// Per-iteration log.
    pub history: Vec<IterationLog>,
    /// What still had slack, when the loop stopped without converging.
    pub not_converged: Option<NotConverged>,
    /// Seconds in the loop.
    pub iterations_s: f64,
}

/// What the loop carries from one iteration to the next.
pub(super) struct Scvx {
    /// The reference: the last accepted iterate.
    re: Iterate,
    /// Its discretisation.
    disc: Vec<Segment>,
    /// Its nonlinear merit.
    j_ref: f64,
    /// The trust and buffer weights.
    w: Weights,
}

impl Scvx {
    /// The loop about the first guess `re` / `disc`.
    pub fn new(sp: &Subproblem<'_>, re: Iterate, disc: Vec<Segment>) -> Self {
        let w = Weights::initial(sp.set);
        let j_ref = sp.merit(&re, &disc, &w.buffer);
        Self { re, disc, j_ref, w }
    }

    /// The workspace of the first iteration (Clarabel's setup).
    pub fn workspace(&self, sp: &Subproblem<'_>) -> Result<Workspace, TrajectoryError> {
        Workspace::new(sp, &self.re, &self.disc, &self.w)
    }

    /// Runs SCvx to convergence or `max_iterations`.
    pub fn run(
        mut self,
        sp: &Subproblem<'_>,
        ws: &mut Workspace,
    ) -> Result<Outcome, TrajectoryError> {
        let set = sp.set;
        let t_iters = Instant::now();
        let trace = log::trace_enabled();
        let mut history = Vec::new();
        let mut conv = Convergence::new();
        let mut converged = false;
        for it in 0..set.max_iterations {
            let cand = iterate(sp, ws, &self.re, &self.disc, &self.w, it)?;
            if trace {
                log::trace_step(sp, &self.re, &cand);
            }
            let (step, nu_l1, bufs) = (cand.step, cand.nu_l1, cand.bufs);
            let h = self.take(sp, it, cand, trace);
            history.push(h);
            log::report_iteration(set, it, &h, t_iters.elapsed().as_secs_f64());
            match conv.test(set, h.accepted, step, nu_l1, &bufs) {
                Verdict::Converged => {
                    converged = true;
                    break;
                }
                Verdict::RaiseBuffers(groups) => {
                    raise_buffer_weights(set, &mut self.w.buffer, &groups);
                    self.j_ref = sp.merit(&self.re, &self.disc, &self.w.buffer);
                    if trace {
                        eprintln!("   raised buffer weights {:?}", self.w.buffer);
                    }
                }
                Verdict::Continue => {}
            }
        }
        let not_converged = (!converged).then(|| conv.not_converged(sp, history.len()));
        Ok(Outcome {
            re: self.re,
            history,
            not_converged,
            iterations_s: t_iters.elapsed().as_secs_f64(),
        })
    }

    /// The trust-region decision on `cand`: the reference moves to it when
    /// accepted, and the trust weight adapts.
    fn take(
        &mut self,
        sp: &Subproblem<'_>,
        it: usize,
        cand: Candidate,
        trace: bool,
    ) -> IterationLog {
        let rho = trust_region::ratio(self.j_ref, cand.l_pred, cand.j);
        let w_used = self.w.trust;
        let accepted = trust_region::update(sp.set, &mut self.w.trust, rho, cand.step);
        let h = IterationLog {
            w_trust: w_used,
            rho,
            step: cand.step,
            virtual_l1: cand.nu_l1,
            merit: if accepted { cand.j } else { self.j_ref },
            accepted,
            discretise_s: cand.discretise_s,
            solve_s: cand.solve_s,
            update_s: cand.update_s,
            ipm_iterations: cand.ipm_iterations,
        };
        if accepted {
            self.j_ref = cand.j;
            self.re = cand.it;
            self.disc = cand.disc;
        }
        if trace {
            log::trace_iteration(sp, it, &h, cand.b_sum, cand.j, &cand.bufs, &self.re);
        }
        h
    }
}
