//! What SCvx tells while it runs: a progress line per iteration (through
//! [`crate::progress`]) and, with `SCANPLAN_SCVX_TRACE` set, diagnostics on
//! stderr (the views' nodes, the worst step and defect of each candidate, the
//! buffers, the look-at angle at each view at the end).

use super::convergence::BufferMax;
use super::iterate::Candidate;
use super::settings::ScvxSettings;
use super::solution::{GuessAttempt, IterationLog};
use super::subproblem::Subproblem;
use super::variables::Iterate;
use crate::traj::model::{camera_axis_of, NU, NX};

/// Whether `SCANPLAN_SCVX_TRACE` asks for the diagnostics.
pub(super) fn trace_enabled() -> bool {
    std::env::var_os("SCANPLAN_SCVX_TRACE").is_some()
}

/// Progress: the run is set up.
pub(super) fn report_start(sp: &Subproblem<'_>, setup_s: f64) {
    let set = sp.set;
    crate::progress::report(
        "trajectory",
        0,
        set.max_iterations as u64,
        &format!(
            "SCvx: {} views, {} nodes, {} variables, up to {} iterations (guess at {:.0} % of the speed limit, setup {:.1} s)",
            sp.p.views.len(),
            sp.p.nodes,
            sp.lay.nvar,
            set.max_iterations,
            100.0 * set.guess_speed_fraction,
            setup_s
        ),
    );
}

/// Progress: iteration `it` (0-based) is done, `elapsed_s` into the iterations.
pub(super) fn report_iteration(set: &ScvxSettings, it: usize, h: &IterationLog, elapsed_s: f64) {
    let per_it = elapsed_s / (it + 1) as f64;
    crate::progress::report(
        "trajectory",
        (it + 1) as u64,
        set.max_iterations as u64,
        &format!(
            "SCvx iteration {}/{}: ν {:.2e}, step {:.1e}, trust weight {:.1e}, merit {:.5e}{}, {elapsed_s:.1} s, ≤ {:.0} s left",
            it + 1,
            set.max_iterations,
            h.virtual_l1,
            h.step,
            h.w_trust,
            h.merit,
            if h.accepted { "" } else { " (rejected)" },
            per_it * (set.max_iterations - it - 1) as f64
        ),
    );
}

/// Progress: attempt `i` (0-based) of `of` starts with the settings `s`
/// after the last one, `last`, failed.
pub(super) fn report_attempt(i: usize, of: usize, s: &ScvxSettings, last: Option<&GuessAttempt>) {
    crate::progress::report(
        "trajectory",
        0,
        0,
        &format!(
            "SCvx attempt {} of {of}: from the {} guess at {:.0} % of the speed limit (the last: {})",
            i + 1,
            s.guess.name(),
            100.0 * s.guess_speed_fraction,
            last.and_then(|a| a.failure.clone()).unwrap_or_default()
        ),
    );
}

/// Trace: each view's node on the first guess `re`.
pub(super) fn trace_views(sp: &Subproblem<'_>, re: &Iterate) {
    let p = sp.p;
    for &(k, v) in &sp.view_nodes {
        let d = p.views[v].look_at_m - p.views[v].position_m;
        let el = d.z.atan2(d.xy().norm()).to_degrees();
        let prev = if k > 0 {
            (re.x[k].fixed_rows::<3>(0) - re.x[k - 1].fixed_rows::<3>(0)).norm()
        } else {
            0.0
        };
        eprintln!("view {v} node {k}: elevation {el:.1} deg, pos {:?}, look_at {:?}, node spacing {prev:.2} m", p.views[v].position_m, p.views[v].look_at_m);
    }
}

/// Trace: the candidate's largest step from the reference `re`, its largest
/// defect and its largest |‖q‖ − 1|.
pub(super) fn trace_step(sp: &Subproblem<'_>, re: &Iterate, cand: &Candidate) {
    let c = &cand.it;
    let mut worst = (0.0, String::new());
    let mut see = |d: f64, what: &dyn Fn() -> String| {
        if d > worst.0 {
            worst = (d, what());
        }
    };
    for k in 0..sp.lay.n {
        let dxk = sp.scale_x(&(c.x[k] - re.x[k]));
        for i in 0..NX {
            see(dxk[i].abs(), &|| {
                format!("x[{k}][{i}] {} -> {}", re.x[k][i], c.x[k][i])
            });
        }
        let duk = sp.scale_u(&(c.u[k] - re.u[k]));
        for j in 0..NU {
            see(duk[j].abs(), &|| {
                format!("u[{k}][{j}] {} -> {}", re.u[k][j], c.u[k][j])
            });
        }
    }
    let mut dmax = (0.0, 0, 0);
    for (k, sg) in cand.disc.iter().enumerate() {
        let d = (sg.x_end - c.x[k + 1]).component_div(&sp.dx);
        for i in 0..NX {
            if d[i].abs() > dmax.0 {
                dmax = (d[i].abs(), k, i);
            }
        }
    }
    let qn =
        c.x.iter()
            .map(|x| (x.fixed_rows::<4>(6).norm() - 1.0).abs())
            .fold(0.0f64, f64::max);
    eprintln!(
        "   worst step {} ; worst defect {dmax:?} ; max |‖q‖-1| {qn:.2e}",
        worst.1
    );
}

/// Trace: iteration `it` (`h`) with the candidate's Σ b, merit and largest
/// buffers; `re` is the reference after the iteration.
pub(super) fn trace_iteration(
    sp: &Subproblem<'_>,
    it: usize,
    h: &IterationLog,
    b_sum: f64,
    j_cand: f64,
    bufs: &[BufferMax; 5],
    re: &Iterate,
) {
    eprintln!(
        "scvx {it}: w_tr {:.3e} rho {:.3} step {:.2e} nu {:.2e} b {:.2e} J {:.4e} (ref {:.4e}) acc {} tf {:.2}",
        h.w_trust,
        h.rho,
        h.step,
        h.virtual_l1,
        b_sum,
        j_cand,
        h.merit,
        h.accepted,
        re.s.iter().sum::<f64>() * sp.dtau
    );
    eprintln!(
        "   buffers max {:?}",
        (0..5)
            .map(|g| format!("{} {:.1e}", sp.buffer_name(g, bufs[g].index), bufs[g].value))
            .collect::<Vec<_>>()
    );
}

/// Trace: the look-at constraint and angle at each view's node of `re`.
pub(super) fn trace_final_views(sp: &Subproblem<'_>, re: &Iterate) {
    for &(k, v) in &sp.view_nodes {
        let (g, _) = sp.view_look(v, &re.x[k]);
        let q = re.x[k].fixed_rows::<4>(6).into_owned();
        let c = camera_axis_of(&sp.p.vehicle.camera, &re.x[k]);
        let r = re.x[k].fixed_rows::<3>(0).into_owned();
        let dir = (sp.p.views[v].look_at_m.coords - r).normalize();
        eprintln!(
            "VIEW {v} node {k}: g {g:.3e} ang {:.3} deg qn {:.2e}",
            c.dot(&dir).clamp(-1.0, 1.0).acos().to_degrees(),
            q.norm() - 1.0
        );
    }
}
