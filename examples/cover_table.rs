//! Prints a markdown table method × OR-Library instance: value, gap to the optimum or best
//! known value, time. Run in release: `cargo run --release --example cover_table`.
//! Optional arguments: method names to run (default: greedy sip lagrangian). With the
//! environment variable `COVER_STAGES` set, each run's stages go to stderr.
use scanplan::cover::{check_cover, orlib, solve, CoverOptions, Method};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/setcover/");

/// (file stem, unicost?, optimum or best known).
const CASES: &[(&str, bool, f64)] = &[
    ("scp41", false, 429.0),
    ("scp51", false, 253.0),
    ("scp61", false, 138.0),
    ("scpa1", false, 253.0),
    ("scpb1", false, 69.0),
    ("scpc1", false, 227.0),
    ("scpd1", false, 60.0),
    ("scpnre1", false, 29.0),
    ("scp41", true, 38.0),
    ("scp51", true, 34.0),
    ("scp61", true, 21.0),
    ("scpa1", true, 38.0),
    ("scpb1", true, 22.0),
    ("scpc1", true, 43.0),
    ("scpd1", true, 24.0),
    ("scpnre1", true, 16.0),
    ("scpcyc06", true, 60.0),
    ("scpclr10", true, 25.0),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let methods: Vec<Method> = if args.is_empty() {
        vec![Method::Greedy, Method::Sip, Method::Lagrangian]
    } else {
        args.iter().map(|a| a.parse()).collect::<Result<_, _>>()?
    };
    println!(
        "| instance | best | {} |",
        methods
            .iter()
            .map(|m| format!("{m} value (gap, time)"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!("|---|---|{}", "---|".repeat(methods.len()));
    for &(name, unicost, best) in CASES {
        let costs = if unicost {
            orlib::Costs::Unicost
        } else {
            orlib::Costs::Weighted
        };
        let inst = orlib::read(format!("{DATA}{name}.txt"), costs)?;
        let mut cells = Vec::new();
        for &method in &methods {
            let opts = CoverOptions {
                method,
                time_limit_s: 10.0,
                ..CoverOptions::default()
            };
            let sel = solve(&inst, &opts)?;
            check_cover(&inst, &sel.columns, 1)?;
            if std::env::var_os("COVER_STAGES").is_some() {
                let st: Vec<String> = sel
                    .stages
                    .iter()
                    .map(|s| format!("{} {} {:.2}s", s.name, s.value, s.elapsed_s))
                    .collect();
                eprintln!(
                    "{name} {unicost} {method}: {} iters; {}",
                    sel.iterations,
                    st.join("; ")
                );
            }
            let gap = 100.0 * (sel.cost - best) / best;
            let lb = sel
                .lower_bound
                .map(|lb| format!(", lb {lb}"))
                .unwrap_or_default();
            cells.push(format!(
                "{} ({:+.1} %, {:.2} s{lb})",
                sel.cost, gap, sel.elapsed_s
            ));
        }
        let label = if unicost {
            format!("{name} unicost")
        } else {
            name.to_string()
        };
        println!("| {label} | {best} | {} |", cells.join(" | "));
    }
    Ok(())
}
