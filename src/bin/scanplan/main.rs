//! `scanplan`: the command line. Parses arguments ([`args`]) and makes one
//! call per subcommand ([`commands`]) into the library's stages; nothing else
//! happens here.
//!
//! Exit codes ([`exit`]): 0 success; 2 for any error (bad input, a refused
//! plan, an output that could not be written), with a message naming the
//! file, field or value; 3 when a dry run's flight misses the planned
//! coverage by more than the margin; 4 when the command succeeded but the plan
//! it made is the waypoint fallback, not the SCvx trajectory (`--strict`
//! refuses instead). Outputs are written atomically, so a failed run leaves
//! none.

use std::process::ExitCode;

use clap::Parser;

mod args;
mod commands;
mod exit;
mod logging;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    logging::init(cli.verbose);
    let result = commands::run(cli.command);
    scanplan::progress::idle();
    exit::code(result)
}
