//! Log lines and progress bars on stderr.

use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::Layer;

/// Logs at WARN and up, more with each `-v`; progress bars unless `-v`
/// (which prints the progress events as lines instead).
pub fn init(verbose: u8) {
    let level = match verbose {
        0 => tracing::Level::WARN,
        1 => tracing::Level::INFO,
        2 => tracing::Level::DEBUG,
        _ => tracing::Level::TRACE,
    };
    let logs = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_filter(tracing_subscriber::filter::LevelFilter::from_level(level));
    // -v prints the progress events as lines: no bar then
    let bar = scanplan::progress::BarLayer::new(verbose > 0).with_filter(
        tracing_subscriber::filter::Targets::new()
            .with_target(scanplan::progress::TARGET, tracing::Level::INFO),
    );
    tracing_subscriber::registry().with(logs).with(bar).init();
}
