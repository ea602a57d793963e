//! Everything the `scanplan cover` subcommand needs, so `main.rs` stays a few lines:
//!
//! ```ignore
//! #[derive(clap::Subcommand)]
//! enum Command {
//!     /// Solve a set-cover instance (OR-Library format).
//!     Cover(scanplan::cover::cli::CoverArgs),
//!     // ...
//! }
//! // in main:
//! Command::Cover(args) => {
//!     let report = scanplan::cover::cli::run(&args)?;
//!     print!("{}", report.render(args.json)?);
//! }
//! ```
//!
//! `scanplan cover FILE [--format auto|rows|columns] [--unicost] [--method greedy|sip|lagrangian|exact] [--k K]
//! [--time-limit S] [--seed N] [--json]`

use std::path::PathBuf;

use super::{orlib, solve, CoverError, CoverOptions, CoverReport, Method};

/// Arguments of `scanplan cover`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct CoverArgs {
    /// Set-cover instance in OR-Library format (`m n`, then costs and rows, or per column
    /// cost and rows as in the rail files).
    pub file: PathBuf,
    /// Layout of the file: auto (row-major if it parses so, else column-major), rows or
    /// columns.
    #[arg(long, value_enum, default_value = "auto")]
    pub format: orlib::Format,
    /// Ignore the costs in the file: minimise the number of columns.
    #[arg(long)]
    pub unicost: bool,
    /// Algorithm: greedy, sip, lagrangian or exact.
    #[arg(long, default_value = "lagrangian")]
    pub method: Method,
    /// Coverage multiplicity: every row covered by at least K chosen columns (capped at
    /// the number of columns covering it).
    #[arg(long, default_value_t = 1)]
    pub k: u32,
    /// Wall-clock limit in seconds.
    #[arg(long = "time-limit", default_value_t = 10.0)]
    pub time_limit_s: f64,
    /// Seed of the local search.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the report as JSON instead of the terminal summary.
    #[arg(long)]
    pub json: bool,
}

/// Reads the instance, solves it and verifies the cover.
pub fn run(args: &CoverArgs) -> Result<CoverReport, CoverError> {
    let costs = if args.unicost {
        orlib::Costs::Unicost
    } else {
        orlib::Costs::Weighted
    };
    let instance = orlib::read_as(&args.file, costs, args.format)?;
    let options = CoverOptions {
        method: args.method,
        k: args.k,
        time_limit_s: args.time_limit_s,
        seed: args.seed,
    };
    let selection = solve(&instance, &options)?;
    Ok(CoverReport::new(
        args.file.display().to_string(),
        &instance,
        args.unicost,
        args.k,
        selection,
    ))
}

impl CoverReport {
    /// The report as pretty JSON (`json = true`) or as the terminal summary.
    pub fn render(&self, json: bool) -> Result<String, CoverError> {
        if json {
            serde_json::to_string_pretty(self)
                .map(|s| s + "\n")
                .map_err(|e| CoverError::Report(e.to_string()))
        } else {
            Ok(self.to_string())
        }
    }
}
