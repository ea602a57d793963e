//! One function per subcommand: from its parsed arguments to the library's
//! calls and what is printed. [`run`] picks it.

use anyhow::Result;

use crate::args::Command;

mod compare;
mod demo;
mod dry_run;
mod flight;
mod plan;
mod reconstruct;
mod scene;
mod vehicle;
mod views;

/// Runs the subcommand `command`.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Scene(a) => scene::scene(a),
        Command::Ground(a) => scene::ground(a),
        Command::Views(a) => views::views(a),
        Command::Cover(a) => cover(a),
        Command::Plan(a) => plan::plan(a),
        Command::Export(a) => flight::export(a),
        Command::DryRun(a) => dry_run::dry_run(a),
        Command::Upload(a) => vehicle::upload(a),
        Command::Fly(a) => vehicle::fly(a),
        Command::Stream(a) => vehicle::stream(a),
        Command::Compare(a) => compare::compare(a),
        Command::ReconstructCheck(a) => reconstruct::reconstruct_check(a),
        Command::Demo(a) => demo::demo(a),
        Command::Mission { action } => vehicle::mission(action),
        Command::Completions { shell } => completions(shell),
    }
}

/// `scanplan cover`.
fn cover(args: scanplan::cover::cli::CoverArgs) -> Result<()> {
    let report = scanplan::cover::cli::run(&args)?;
    print!("{}", report.render(args.json)?);
    Ok(())
}

/// `scanplan completions`.
fn completions(shell: clap_complete::Shell) -> Result<()> {
    use clap::CommandFactory;
    clap_complete::generate(
        shell,
        &mut crate::args::Cli::command(),
        "scanplan",
        &mut std::io::stdout(),
    );
    Ok(())
}

/// Prints `v` as pretty JSON on stdout.
fn print_json(v: &serde_json::Value) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}
