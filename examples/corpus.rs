//! The corpus: `plan` on every real scene and on seeded random layouts, one
//! row per scene.
//!
//! ```text
//! cargo run --release --example corpus -- [--seeds 0..30] [--scenes all|real|seeded|NAME,…]
//!                                         [--timeout-s 300] [--out out/corpus]
//! ```
//!
//! `--scenes`: `real` (the missions `lion`, `autzen`, `ahn3`, `csite2` of
//! `missions/`), `seeded` (`missions/builtin.toml` with `scene.layout =
//! "random"` and `scene.seed` from `--seeds`), `all` (both, the default), or
//! a comma list of names: a mission stem (`lion`) or `seed:N`. `--seeds`
//! takes `A..B` (B excluded) or a comma list.
//!
//! Each scene is planned (`scanplan::plan::run`, what `scanplan plan` runs)
//! in a child process of this example, killed after `--timeout-s`, so that a
//! slow scene cannot stall the run. The child writes the plan's outputs (or
//! `plan_refused.json`) to `OUT/scenes/NAME/` and its row as JSON on stdout;
//! the parent shows the scene it is on and the elapsed time, prints the
//! table and writes `OUT/corpus.json` and `OUT/corpus.md`.

use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use scanplan::mavlink_out::{MissionConfig, SetpointConfig};
use scanplan::mission::{Mission, SyntheticLayout};
use scanplan::plan::{self, PlanError, PlanOptions, PlanOutcome};
use scanplan::scene::synthetic::random_layout;
use serde::{Deserialize, Serialize};

const MISSIONS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/missions");
/// The real scenes: mission stems in `missions/`.
const REAL: [&str; 4] = ["lion", "autzen", "ahn3", "csite2"];
/// The child's stdout line that carries its row.
const ROW_TAG: &str = "CORPUS_ROW ";

/// How a scene ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Outcome {
    /// An SCvx trajectory that passed verification.
    Verified,
    /// A flagged fallback plan (not produced by the planner yet).
    Fallback,
    /// The planner refused (verification failed or SCvx did not converge).
    Refused,
    /// An earlier stage failed (scene, views, take-off point, outputs).
    Failed,
    /// Killed at the time limit.
    Timeout,
    /// The child process died without a row.
    Crashed,
}

impl Outcome {
    fn name(self) -> &'static str {
        match self {
            Outcome::Verified => "SCvx verified",
            Outcome::Fallback => "fallback",
            Outcome::Refused => "refused",
            Outcome::Failed => "failed",
            Outcome::Timeout => "timeout",
            Outcome::Crashed => "crashed",
        }
    }
}

/// One scene's figures; `None` where the run did not get that far.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Row {
    /// `lion`, `seed:12`, …
    scene: String,
    /// The random layout in words (seeded scenes).
    layout: Option<String>,
    /// Points read.
    points: Option<usize>,
    /// Selected views.
    views: Option<usize>,
    /// Trajectory nodes N.
    nodes: Option<usize>,
    /// SCvx iterations (of the last guess attempt).
    iterations: Option<usize>,
    /// How it ended.
    outcome: Outcome,
    /// First line of the refusal or error.
    reason: Option<String>,
    /// The planner's own wall time, all stages, s.
    plan_s: Option<f64>,
    /// The child process's wall time (reading, planning, writing), s.
    wall_s: f64,
    /// Planned flight time, s.
    flight_s: Option<f64>,
    /// Covered / coverable surface cells of the selected views.
    coverage: Option<f64>,
}

impl Row {
    fn empty(scene: &str, layout: Option<String>, outcome: Outcome) -> Self {
        Self {
            scene: scene.into(),
            layout,
            points: None,
            views: None,
            nodes: None,
            iterations: None,
            outcome,
            reason: None,
            plan_s: None,
            wall_s: 0.0,
            flight_s: None,
            coverage: None,
        }
    }
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or("").trim().to_string()
}

/// The one place that maps a plan result to a row (extend it when the
/// outcome grows a kind).
fn row_of(
    scene: &str,
    layout: Option<String>,
    result: &Result<PlanOutcome, PlanError>,
    mission: &Mission,
) -> Row {
    match result {
        Ok(o) => {
            let r = plan::PlanReport::of(o, mission);
            let (outcome, reason) = match &o.fallback {
                Some(f) => (Outcome::Fallback, Some(first_line(&f.cause.cause))),
                None => (Outcome::Verified, None),
            };
            Row {
                reason,
                points: Some(o.scene.points_read),
                views: Some(r.flight.views),
                nodes: Some(r.nodes),
                iterations: Some(r.iterations.len()),
                plan_s: Some(o.times.total_s),
                flight_s: Some(r.flight.time_s),
                coverage: Some(r.flight.coverage),
                ..Row::empty(scene, layout, outcome)
            }
        }
        Err(e) => {
            let mut row = Row::empty(scene, layout, Outcome::Failed);
            row.reason = Some(first_line(&e.to_string()));
            match e {
                PlanError::Refused { report, .. } => {
                    row.outcome = Outcome::Refused;
                    row.reason = Some(first_line(&report.refusal.cause));
                    row.views = Some(report.views);
                    if let Some(pr) = &report.plan {
                        row.points = Some(pr.scene.points_read);
                        row.nodes = Some(pr.nodes);
                        row.iterations = Some(pr.iterations.len());
                        row.plan_s = Some(pr.times.total_s);
                        row.flight_s = Some(pr.flight.time_s);
                        row.coverage = Some(pr.flight.coverage);
                    }
                }
                PlanError::Trajectory(scanplan::traj::TrajectoryError::NotConverged {
                    iterations,
                    ..
                }) => {
                    row.outcome = Outcome::Refused;
                    row.iterations = Some(*iterations);
                }
                _ => {}
            }
            row
        }
    }
}

/// A scene of the corpus: its name and mission.
fn mission_of(name: &str) -> Result<(Mission, Option<String>), String> {
    if let Some(seed) = name.strip_prefix("seed:") {
        let seed: u64 = seed
            .parse()
            .map_err(|_| format!("scene {name}: expected seed:N with N a whole number"))?;
        let path = Path::new(MISSIONS).join("builtin.toml");
        let mut m = Mission::from_file(&path).map_err(|e| e.to_string())?;
        m.scene.layout = SyntheticLayout::Random;
        m.scene.seed = seed;
        m.name = Some(format!("random layout, seed {seed}"));
        let f = random_layout(seed).features();
        let mut words = vec![format!("{:?}", f.kind).to_lowercase()];
        if f.buildings > 1 {
            words.push(format!("{} bldg", f.buildings));
        }
        if f.towers > 0 {
            words.push(format!("{} tower", f.towers));
        }
        if f.trees_near_walls > 0 {
            words.push(format!("{} tree ≤2 m", f.trees_near_walls));
        }
        if f.steep_ground {
            words.push("steep".into());
        }
        if f.overhang {
            words.push("eaves".into());
        }
        m.validate().map_err(|e| e.to_string())?;
        Ok((m, Some(words.join(", "))))
    } else {
        let path = Path::new(MISSIONS).join(format!("{name}.toml"));
        if !path.is_file() {
            return Err(format!(
                "scene {name}: no mission {} (expected real, seeded, all, a mission stem or seed:N)",
                path.display()
            ));
        }
        Ok((Mission::from_file(&path).map_err(|e| e.to_string())?, None))
    }
}

/// The child: plans one scene, writes its outputs, prints its row.
fn run_one(name: &str, out: &Path) -> Result<(), String> {
    let t = Instant::now();
    let (mission, layout) = mission_of(name)?;
    let dir = out.join("scenes").join(name.replace(':', "_"));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let result = plan::run(&mission, &PlanOptions::default());
    match &result {
        Ok(o) => {
            let mc = MissionConfig::new(scanplan::mavlink_out::Flavour::Px4);
            if let Err(e) = plan::write(o, &mission, &dir, &mc, &SetpointConfig::default()) {
                eprintln!("{name}: writing the plan: {e}");
            }
        }
        Err(PlanError::Refused { report, .. }) => {
            if let Err(e) = plan::write_refusal(report, &dir) {
                eprintln!("{name}: writing plan_refused.json: {e}");
            }
        }
        Err(e) => eprintln!("{name}: {e}"),
    }
    let mut row = row_of(name, layout, &result, &mission);
    row.wall_s = t.elapsed().as_secs_f64();
    let json = serde_json::to_string(&row).map_err(|e| e.to_string())?;
    println!("{ROW_TAG}{json}");
    Ok(())
}

/// The parent: runs one child with a time limit, showing progress.
fn run_child(name: &str, out: &Path, timeout: Duration, label: &str) -> Row {
    let layout = if name.starts_with("seed:") {
        mission_of(name).ok().and_then(|m| m.1)
    } else {
        None
    };
    let logs = out.join("logs");
    let _ = std::fs::create_dir_all(&logs);
    let log_path = logs.join(format!("{}.log", name.replace(':', "_")));
    let stderr = std::fs::File::create(&log_path)
        .map(Stdio::from)
        .unwrap_or_else(|_| Stdio::null());
    let exe = std::env::current_exe().expect("the running example has a path");
    let t = Instant::now();
    let child = Command::new(exe)
        .arg("--one")
        .arg(name)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) => {
            let mut r = Row::empty(name, layout, Outcome::Crashed);
            r.reason = Some(format!("could not start the child process: {e}"));
            return r;
        }
    };
    let tty = std::io::stderr().is_terminal();
    let mut last_note = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) => {}
            Err(_) => break None,
        }
        let el = t.elapsed();
        if el >= timeout {
            // our own child, by its handle
            let _ = child.kill();
            let _ = child.wait();
            let mut r = Row::empty(name, layout, Outcome::Timeout);
            r.reason = Some(format!("killed at the {} s time limit", timeout.as_secs()));
            r.wall_s = el.as_secs_f64();
            if tty {
                eprintln!();
            }
            return r;
        }
        if tty {
            eprint!(
                "\r\x1b[2K{label} {name}: planning, {:.0} s",
                el.as_secs_f64()
            );
            let _ = std::io::stderr().flush();
        } else if last_note.elapsed() >= Duration::from_secs(30) {
            eprintln!("{label} {name}: still planning, {:.0} s", el.as_secs_f64());
            last_note = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(250));
    };
    if tty {
        eprint!("\r\x1b[2K");
    }
    let wall = t.elapsed().as_secs_f64();
    let row = child.stdout.take().and_then(|s| {
        std::io::BufReader::new(s)
            .lines()
            .map_while(Result::ok)
            .find_map(|l| l.strip_prefix(ROW_TAG).map(str::to_string))
            .and_then(|j| serde_json::from_str::<Row>(&j).ok())
    });
    match row {
        Some(mut r) => {
            r.wall_s = wall;
            r
        }
        None => {
            let mut r = Row::empty(name, layout, Outcome::Crashed);
            let log = std::fs::read_to_string(&log_path).unwrap_or_default();
            r.reason = Some(format!(
                "exited ({}) without a row: {}",
                status.map_or("unknown status".into(), |s| s.to_string()),
                first_line(log.lines().last().unwrap_or(""))
            ));
            r.wall_s = wall;
            r
        }
    }
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or("–".into(), |v| v.to_string())
}

fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| scene | layout | points | views | nodes | SCvx it. | outcome | plan wall s | flight s | coverage |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let outcome = match &r.reason {
            Some(why) if r.outcome != Outcome::Verified => {
                format!("{}: {}", r.outcome.name(), why.replace('|', "\\|"))
            }
            _ => r.outcome.name().to_string(),
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.scene,
            r.layout.as_deref().unwrap_or(""),
            opt(r.points),
            opt(r.views),
            opt(r.nodes),
            opt(r.iterations),
            outcome,
            r.plan_s
                .map_or(format!("({:.1} wall)", r.wall_s), |p| format!("{p:.1}")),
            opt(r.flight_s.map(|v| format!("{v:.1}"))),
            opt(r.coverage.map(|v| format!("{:.1} %", 100.0 * v))),
        );
    }
    s
}

/// Totals per group (real, seeded): scenes and count per outcome.
#[derive(Debug, Clone, Serialize)]
struct Totals {
    group: String,
    scenes: usize,
    verified: usize,
    fallback: usize,
    refused: usize,
    failed: usize,
    timeout: usize,
    crashed: usize,
    wall_s: f64,
}

fn totals(group: &str, rows: &[&Row]) -> Totals {
    let n = |o: Outcome| rows.iter().filter(|r| r.outcome == o).count();
    Totals {
        group: group.into(),
        scenes: rows.len(),
        verified: n(Outcome::Verified),
        fallback: n(Outcome::Fallback),
        refused: n(Outcome::Refused),
        failed: n(Outcome::Failed),
        timeout: n(Outcome::Timeout),
        crashed: n(Outcome::Crashed),
        wall_s: rows.iter().map(|r| r.wall_s).sum(),
    }
}

fn totals_text(t: &Totals) -> String {
    let pct = |k: usize| 100.0 * k as f64 / t.scenes.max(1) as f64;
    format!(
        "{}: {} scenes — SCvx verified {} ({:.0} %), fallback {}, refused {}, failed {}, timeout {}, crashed {}; {:.0} s wall",
        t.group,
        t.scenes,
        t.verified,
        pct(t.verified),
        t.fallback,
        t.refused,
        t.failed,
        t.timeout,
        t.crashed,
        t.wall_s
    )
}

/// Writes `OUT/corpus.md` and `OUT/corpus.json` (and prints the table when `last`).
fn write_tables(
    rows: &[Row],
    args: &Args,
    command: &[String],
    last: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let real: Vec<&Row> = rows
        .iter()
        .filter(|r| !r.scene.starts_with("seed:"))
        .collect();
    let seeded: Vec<&Row> = rows
        .iter()
        .filter(|r| r.scene.starts_with("seed:"))
        .collect();
    let mut all_totals = Vec::new();
    if !real.is_empty() {
        all_totals.push(totals("real", &real));
    }
    if !seeded.is_empty() {
        all_totals.push(totals("seeded", &seeded));
    }
    let md = markdown(rows);
    let totals_md: Vec<String> = all_totals.iter().map(totals_text).collect();
    if last {
        println!("{md}");
        for t in &totals_md {
            println!("{t}");
        }
    }
    let doc = format!(
        "corpus (`cargo run --release --example corpus -- {}`), time limit {} s per scene{}\n\n{md}\n{}\n",
        command.join(" "),
        args.timeout.as_secs_f64(),
        if last { "" } else { " (still running)" },
        totals_md.join("  \n")
    );
    std::fs::write(args.out.join("corpus.md"), doc)?;
    let json = serde_json::json!({
        "args": command,
        "timeout_s": args.timeout.as_secs_f64(),
        "complete": last,
        "rows": rows,
        "totals": all_totals,
    });
    std::fs::write(
        args.out.join("corpus.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    Ok(())
}

fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad =
        || format!("--seeds {s}: expected A..B (B excluded) or a comma list of whole numbers");
    if let Some((a, b)) = s.split_once("..") {
        let (a, b): (u64, u64) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
        if a >= b {
            return Err(bad());
        }
        Ok((a..b).collect())
    } else {
        s.split(',')
            .map(|x| x.trim().parse().map_err(|_| bad()))
            .collect()
    }
}

struct Args {
    seeds: Vec<u64>,
    scenes: String,
    timeout: Duration,
    out: PathBuf,
    one: Option<String>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        seeds: (0..30).collect(),
        scenes: "all".into(),
        timeout: Duration::from_secs(300),
        out: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/out/corpus")),
        one: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{k} needs a value"));
        match k.as_str() {
            "--seeds" => a.seeds = parse_seeds(&value()?)?,
            "--scenes" => a.scenes = value()?,
            "--timeout-s" => {
                let v = value()?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0)
                    .ok_or_else(|| {
                        format!("--timeout-s {v}: expected a positive number of seconds")
                    })?;
                a.timeout = Duration::from_secs_f64(s);
            }
            "--out" => a.out = PathBuf::from(value()?),
            "--one" => a.one = Some(value()?),
            "-h" | "--help" => {
                println!(
                    "corpus [--seeds 0..30] [--scenes all|real|seeded|NAME,…] [--timeout-s 300] [--out DIR]"
                );
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other} (try --help)")),
        }
    }
    Ok(a)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args()?;
    if let Some(name) = &args.one {
        return run_one(name, &args.out).map_err(Into::into);
    }
    let seeded: Vec<String> = args.seeds.iter().map(|s| format!("seed:{s}")).collect();
    let names: Vec<String> = match args.scenes.as_str() {
        "all" => REAL.iter().map(|s| s.to_string()).chain(seeded).collect(),
        "real" => REAL.iter().map(|s| s.to_string()).collect(),
        "seeded" => seeded,
        list => list.split(',').map(|s| s.trim().to_string()).collect(),
    };
    for n in &names {
        mission_of(n)?;
    }
    std::fs::create_dir_all(&args.out)?;
    let started = Instant::now();
    let command: Vec<String> = std::env::args().skip(1).collect();
    let mut rows = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let label = format!(
            "[{}/{}, {:.0} s]",
            i + 1,
            names.len(),
            started.elapsed().as_secs_f64()
        );
        let r = run_child(name, &args.out, args.timeout, &label);
        eprintln!(
            "{label} {name}: {}{} ({:.1} s)",
            r.outcome.name(),
            r.reason
                .as_deref()
                .filter(|_| r.outcome != Outcome::Verified)
                .map(|w| format!(": {w}"))
                .unwrap_or_default(),
            r.wall_s
        );
        rows.push(r);
        // After every scene, so that a run stopped early leaves its table.
        write_tables(&rows, &args, &command, i + 1 == names.len())?;
    }
    eprintln!("wrote {}/corpus.md and corpus.json", args.out.display());
    Ok(())
}
