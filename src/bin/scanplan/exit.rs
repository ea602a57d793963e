//! The exit code and the error message of a run.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Result;

/// Set when the plan this command made (and used) is the waypoint fallback:
/// success then exits 4, not 0.
static FALLBACK: AtomicBool = AtomicBool::new(false);

/// Notes (for the exit code) and says on stderr that `o` is the waypoint fallback.
pub fn note_fallback(o: &scanplan::plan::PlanOutcome) {
    if let Some(fb) = &o.fallback {
        FALLBACK.store(true, Ordering::Relaxed);
        eprintln!(
            "warning: using the waypoint FALLBACK, not the SCvx trajectory: {}",
            fb.cause.cause
        );
    }
}

/// 0, or 4 for a success on the waypoint fallback; an error is printed and
/// exits 3 when a flight missed its coverage, 2 otherwise.
pub fn code(result: Result<()>) -> ExitCode {
    match result {
        Ok(()) if FALLBACK.load(Ordering::Relaxed) => ExitCode::from(4),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            // A plan that flew but missed its coverage is not bad input.
            let shortfall = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<scanplan::dryrun::DryRunError>(),
                    Some(scanplan::dryrun::DryRunError::CoverageShortfall { .. })
                )
            });
            ExitCode::from(if shortfall { 3 } else { 2 })
        }
    }
}

/// The error and its causes. The typed errors embed their source in their own
/// message, so `{:#}` would print it twice: a cause is added only when it is new.
fn message(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}
