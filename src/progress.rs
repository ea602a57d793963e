//! Progress of long stages, as `tracing` events drawn by one terminal bar.
//!
//! The library reports progress with [`report`] (target
//! `scanplan::progress`, level INFO): a stage name, a position and length
//! when known, and a message with the figure that matters (SCvx: iteration,
//! ν, trust weight, merit, elapsed, remaining). [`BarLayer`] turns those
//! events into an `indicatif` bar on stderr; it draws nothing when stderr is
//! not a terminal (and then uses no colour or cursor codes). With `-v` the
//! same events are printed line by line by the ordinary log output instead,
//! so `-v` gives the SCvx iteration table.

use std::fmt::Write as _;
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tracing::field::{Field, Visit};
use tracing::{Event, Subscriber};
use tracing_subscriber::layer::Context;
use tracing_subscriber::Layer;

/// Target of the progress events.
pub const TARGET: &str = "scanplan::progress";

/// Reports `position` of `length` (0: unknown) of `stage`, with `message`.
pub fn report(stage: &str, position: u64, length: u64, message: &str) {
    tracing::info!(
        target: TARGET,
        stage,
        position,
        length,
        "{stage}: {message}"
    );
}

/// Clears the bar (before a command prints its results); the next report
/// draws it again.
pub fn idle() {
    report(IDLE, 0, 0, "done");
}

const IDLE: &str = "idle";

#[derive(Default)]
struct Fields {
    stage: String,
    position: u64,
    length: u64,
    message: String,
}

impl Visit for Fields {
    fn record_u64(&mut self, field: &Field, value: u64) {
        match field.name() {
            "position" => self.position = value,
            "length" => self.length = value,
            _ => {}
        }
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "stage" {
            self.stage = value.to_string();
        }
    }
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.message, "{value:?}");
        }
    }
}

/// Draws the progress events on one bar (hidden when stderr is not a terminal).
pub struct BarLayer {
    bar: ProgressBar,
    stage: Mutex<String>,
}

impl BarLayer {
    /// A bar on stderr; `hidden` (e.g. with `-v`, when the events are logged
    /// as lines) draws nothing.
    pub fn new(hidden: bool) -> Self {
        let target = if hidden {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        };
        let bar = ProgressBar::with_draw_target(None, target);
        bar.set_style(spinner_style());
        bar.enable_steady_tick(Duration::from_millis(200));
        Self {
            bar,
            stage: Mutex::new(String::new()),
        }
    }

    /// Clears the bar (before the final output).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// A handle on the bar (e.g. to print above it).
    pub fn bar(&self) -> ProgressBar {
        self.bar.clone()
    }
}

fn spinner_style() -> ProgressStyle {
    ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_spinner())
}

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
}

impl<S: Subscriber> Layer<S> for BarLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        if event.metadata().target() != TARGET {
            return;
        }
        let mut f = Fields::default();
        event.record(&mut f);
        let mut stage = self.stage.lock().unwrap_or_else(|e| e.into_inner());
        if f.stage == IDLE {
            self.bar.finish_and_clear();
            stage.clear();
            return;
        }
        if self.bar.is_finished() {
            self.bar.reset();
            self.bar.enable_steady_tick(Duration::from_millis(200));
        }
        if *stage != f.stage {
            *stage = f.stage.clone();
            self.bar.reset_elapsed();
            self.bar.set_style(if f.length > 0 {
                bar_style()
            } else {
                spinner_style()
            });
        }
        if f.length > 0 {
            self.bar.set_length(f.length);
            self.bar.set_position(f.position);
        }
        self.bar.set_message(f.message);
    }
}
