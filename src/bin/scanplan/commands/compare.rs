//! `scanplan compare`.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;

use scanplan::compare::fly::FlyConfig;
use scanplan::mission::Mission;

use super::print_json;
use crate::args::CompareArgs;

/// `scanplan compare`.
pub fn compare(args: CompareArgs) -> Result<()> {
    let m = Mission::from_file(&args.mission)?;
    let out = args.out.unwrap_or_else(|| m.output_dir()).join("compare");
    let fly = args.fly.then(|| FlyConfig {
        speedup: args.speedup,
        baseline_hold_s: args.baseline_hold_s,
        ours_hold_s: args.ours_hold_s,
        out_dir: Some(out.join("flown")),
        ..FlyConfig::new(args.personality)
    });
    run_compare(&m, &out, args.json, fly)
}

/// A spinner per stage on stderr (hidden when stderr is not a terminal).
pub struct Bars(pub indicatif::ProgressBar);

impl Bars {
    /// A spinner ticking by itself.
    pub fn spinner() -> Self {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.enable_steady_tick(Duration::from_millis(120));
        Self(bar)
    }
}

impl scanplan::compare::Progress for Bars {
    fn stage(&self, name: &str) {
        tracing::info!(stage = name, "compare");
        self.0.set_message(name.to_string());
        self.0.tick();
    }
}

/// The `--fly` settings in range, or the flag and what was expected.
fn check_fly(cfg: &FlyConfig) -> Result<()> {
    if !(cfg.speedup.is_finite() && (0.1..=100.0).contains(&cfg.speedup)) {
        anyhow::bail!("--speedup is {}, expected 0.1..=100", cfg.speedup);
    }
    for (name, v) in [
        ("--ours-hold-s", cfg.ours_hold_s),
        ("--baseline-hold-s", cfg.baseline_hold_s),
    ] {
        if !(v.is_finite() && (0.0..=60.0).contains(&v)) {
            anyhow::bail!("{name} is {v}, expected 0..=60 s");
        }
    }
    Ok(())
}

fn run_compare(m: &Mission, out: &Path, json: bool, fly: Option<FlyConfig>) -> Result<()> {
    let t0 = std::time::Instant::now();
    let bars = Bars::spinner();
    let mut c = scanplan::compare::run(m, &bars)?;
    if let Some(cfg) = &fly {
        check_fly(cfg)?;
        bars.0.set_message(format!(
            "flying {} plans on the emulator ({}×)",
            c.plans.len(),
            cfg.speedup
        ));
        c.flown = Some(scanplan::compare::fly::fly_all(&c, m, cfg));
    }
    bars.0.set_message("plots + report");
    let files = scanplan::report::write_all(&c, out)?;
    bars.0.finish_and_clear();
    if json {
        print_json(&c.to_json())?;
    } else {
        print!("{}", scanplan::compare::report_text(&c));
        for f in files {
            println!("wrote {}", f.display());
        }
        println!("wall time {:.1} s", t0.elapsed().as_secs_f64());
    }
    Ok(())
}
