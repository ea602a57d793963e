//! Runs a folder of OR-Library set-cover instances (either layout, see
//! `scanplan::cover::orlib`) with one method and time limit and prints a markdown table per
//! instance: cost, best known value, gap %, lower bound, time; then a summary.
//!
//! ```text
//! cargo run --release --example orlib_corpus -- DIR [--method M] [--time-limit S] [--seed N] [NAME…]
//! ```
//! `DIR` defaults to `$SCANPLAN_ORLIB_DIR`; without either the example prints
//! `skipped: …` and exits 0. `NAME…` restricts the run to those file stems. The held-out
//! instances are not in the repository: the OR-Library files (`scp4*` … `scpnrh*`, and
//! `rail507/516/582`) are in the public repository github.com/c4v4/cft under `instances/`.
//! Files whose stem has no entry in the best-known table below are skipped.
use std::path::{Path, PathBuf};
use std::time::Instant;

use scanplan::cover::{check_cover, orlib, solve, CoverOptions, Method};

/// Optimal or best-known costs from the literature (Beasley's OR-Library list; the rail
/// values as in Caprara–Fischetti–Toth 1999). `nrg*`/`nrh*` are best known.
const BEST_KNOWN: &[(&str, f64)] = &[
    ("scp41", 429.0),
    ("scp42", 512.0),
    ("scp43", 516.0),
    ("scp44", 494.0),
    ("scp45", 512.0),
    ("scp46", 560.0),
    ("scp47", 430.0),
    ("scp48", 492.0),
    ("scp49", 641.0),
    ("scp410", 514.0),
    ("scp51", 253.0),
    ("scp52", 302.0),
    ("scp53", 226.0),
    ("scp54", 242.0),
    ("scp55", 211.0),
    ("scp56", 213.0),
    ("scp57", 293.0),
    ("scp58", 288.0),
    ("scp59", 279.0),
    ("scp510", 265.0),
    ("scp61", 138.0),
    ("scp62", 146.0),
    ("scp63", 145.0),
    ("scp64", 131.0),
    ("scp65", 161.0),
    ("scpa1", 253.0),
    ("scpa2", 252.0),
    ("scpa3", 232.0),
    ("scpa4", 234.0),
    ("scpa5", 236.0),
    ("scpb1", 69.0),
    ("scpb2", 76.0),
    ("scpb3", 80.0),
    ("scpb4", 79.0),
    ("scpb5", 72.0),
    ("scpc1", 227.0),
    ("scpc2", 219.0),
    ("scpc3", 243.0),
    ("scpc4", 219.0),
    ("scpc5", 215.0),
    ("scpd1", 60.0),
    ("scpd2", 66.0),
    ("scpd3", 72.0),
    ("scpd4", 62.0),
    ("scpd5", 61.0),
    ("scpnre1", 29.0),
    ("scpnre2", 30.0),
    ("scpnre3", 27.0),
    ("scpnre4", 28.0),
    ("scpnre5", 28.0),
    ("scpnrf1", 14.0),
    ("scpnrf2", 15.0),
    ("scpnrf3", 14.0),
    ("scpnrf4", 14.0),
    ("scpnrf5", 13.0),
    ("scpnrg1", 176.0),
    ("scpnrg2", 154.0),
    ("scpnrg3", 166.0),
    ("scpnrg4", 168.0),
    ("scpnrg5", 168.0),
    ("scpnrh1", 63.0),
    ("scpnrh2", 63.0),
    ("scpnrh3", 59.0),
    ("scpnrh4", 58.0),
    ("scpnrh5", 55.0),
    ("rail507", 174.0),
    ("rail516", 182.0),
    ("rail582", 211.0),
];

struct Args {
    dir: PathBuf,
    method: Method,
    time_limit_s: f64,
    only: Vec<String>,
    seed: u64,
}

fn parse_args() -> Result<Option<Args>, Box<dyn std::error::Error>> {
    let mut dir = std::env::var_os("SCANPLAN_ORLIB_DIR").map(PathBuf::from);
    let mut method = Method::default();
    let mut time_limit_s = 10.0;
    let mut only = Vec::new();
    let mut seed = 0;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seed" => seed = it.next().ok_or("--seed needs a value")?.parse()?,
            "--method" => method = it.next().ok_or("--method needs a value")?.parse()?,
            "--time-limit" => {
                time_limit_s = it.next().ok_or("--time-limit needs seconds")?.parse()?
            }
            _ if Path::new(&a).is_dir() => dir = Some(PathBuf::from(a)),
            _ => only.push(a),
        }
    }
    Ok(dir.map(|dir| Args {
        dir,
        method,
        time_limit_s,
        only,
        seed,
    }))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(args) = parse_args()? else {
        println!("skipped: set SCANPLAN_ORLIB_DIR to a folder of OR-Library files (or pass it)");
        return Ok(());
    };
    let mut files: Vec<(String, PathBuf, f64)> = std::fs::read_dir(&args.dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let stem = p.file_stem()?.to_str()?.to_string();
            let best = BEST_KNOWN.iter().find(|(n, _)| *n == stem)?.1;
            (args.only.is_empty() || args.only.contains(&stem)).then_some((stem, p, best))
        })
        .collect();
    let order = |s: &str| BEST_KNOWN.iter().position(|(n, _)| *n == s);
    files.sort_by_key(|(s, _, _)| order(s));
    println!(
        "method {}, time limit {} s, seed {}, {} instances from {}\n",
        args.method,
        args.time_limit_s,
        args.seed,
        files.len(),
        args.dir.display()
    );
    println!("| instance | rows × cols | best known | cost | gap % | lower bound | time s |");
    println!("|---|---|---|---|---|---|---|");
    let (mut at_best, mut within_1pct, mut sum_gap, mut max_gap) = (0, 0, 0.0, 0.0f64);
    for (stem, path, best) in &files {
        let inst = orlib::read(path, orlib::Costs::Weighted)?;
        let opts = CoverOptions {
            method: args.method,
            time_limit_s: args.time_limit_s,
            seed: args.seed,
            ..CoverOptions::default()
        };
        let t0 = Instant::now();
        let sel = solve(&inst, &opts)?;
        let wall_s = t0.elapsed().as_secs_f64();
        check_cover(&inst, &sel.columns, 1)?;
        let gap_pct = 100.0 * (sel.cost - best) / best;
        at_best += usize::from(sel.cost <= *best);
        within_1pct += usize::from(gap_pct <= 1.0);
        sum_gap += gap_pct;
        max_gap = max_gap.max(gap_pct);
        println!(
            "| {stem} | {} × {} | {best} | {} | {gap_pct:.2} | {} | {wall_s:.2} |",
            inst.n_rows(),
            inst.n_cols(),
            sel.cost,
            sel.lower_bound.map_or("–".into(), |lb| format!(
                "{lb}{}",
                if sel.optimal { " (opt)" } else { "" }
            )),
        );
        if std::env::var_os("COVER_STAGES").is_some() {
            for st in &sel.stages {
                eprintln!(
                    "{stem}: {:<28} {:>10.2} {:.2} s",
                    st.name, st.value, st.elapsed_s
                );
            }
        }
    }
    let n = files.len().max(1) as f64;
    println!(
        "\nat best known: {at_best} / {}; within 1 %: {within_1pct} / {}; mean gap {:.2} %, max {:.2} %",
        files.len(),
        files.len(),
        sum_gap / n,
        max_gap
    );
    Ok(())
}
