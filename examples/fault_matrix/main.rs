//! The mission-transfer fault matrix (see `matrix.rs`): every setting × 100 seeded runs of
//! upload + verified download against the in-process emulator, printed as a Markdown table.
//!
//! `cargo run --release --example fault_matrix [-- RUNS [THREADS]]` (defaults 100 runs, 4
//! threads; runs wait on the network mostly, so more threads than cores is fine).

mod matrix;

fn main() {
    let mut args = std::env::args().skip(1);
    let runs: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    let threads: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(4);
    let missions = matrix::Missions::new();
    let timing = matrix::Timing::default();
    let (a, b) = missions.sizes();
    println!(
        "fault matrix: {runs} runs per setting, {threads} at a time; missions A {a} / B {b} items (PX4; ArduPilot +home); GCS timeout {} ms, vehicle re-request {} ms, 5 retries\n",
        timing.gcs_timeout.as_millis(),
        (timing.vehicle_retry_s * 1e3).round()
    );
    let mut rows = Vec::new();
    let only = std::env::var("FAULT_MATRIX_ONLY").ok();
    for s in matrix::settings() {
        if only.as_ref().is_some_and(|o| !s.name.contains(o.as_str())) {
            continue;
        }
        let row = matrix::run_setting(&s, runs, threads, &missions, timing);
        eprintln!(
            "{}: {}/{} verified, {} clean, {} other ({:.1} s)",
            row.setting, row.verified, row.runs, row.clean, row.other, row.elapsed_s
        );
        rows.push(row);
    }
    println!("{}", matrix::table(&rows));
    if std::env::var_os("FAULT_MATRIX_VERBOSE").is_some() {
        for r in &rows {
            for e in &r.clean_examples {
                println!("{}: {e}", r.setting);
            }
        }
    }
}
