//! Set-cover benchmarks: every method on OR-Library instances (weighted and unicost).
//! Run with `cargo bench --bench cover`.
use divan::Bencher;
use scanplan::cover::{orlib, solve, CoverOptions, Method, SetCoverInstance};

fn main() {
    divan::main();
}

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/setcover/");

const INSTANCES: &[&str] = &[
    "scp41", "scp51", "scp61", "scpa1", "scpb1", "scpc1", "scpd1", "scpnre1", "scpcyc06",
    "scpclr10",
];

fn load(name: &str, unicost: bool) -> SetCoverInstance {
    let costs = if unicost {
        orlib::Costs::Unicost
    } else {
        orlib::Costs::Weighted
    };
    // Benchmarks run on the shipped data; a missing file is a broken checkout.
    orlib::read(format!("{DATA}{name}.txt"), costs).expect("OR-Library instance")
}

/// Benchmarks `method` on instance `name`, with unit costs when `unicost` and always on
/// the cyclic and clique sets (unicost by nature).
fn run(bencher: Bencher, name: &str, unicost: bool, method: Method) {
    let unicost = unicost || name.starts_with("scpcyc") || name.starts_with("scpclr");
    let inst = load(name, unicost);
    let opts = CoverOptions {
        method,
        time_limit_s: 10.0,
        ..CoverOptions::default()
    };
    bencher.bench(|| solve(divan::black_box(&inst), &opts).expect("solve"));
}

#[divan::bench(args = INSTANCES, sample_count = 3, sample_size = 1)]
fn greedy(bencher: Bencher, name: &str) {
    run(bencher, name, false, Method::Greedy);
}

#[divan::bench(args = INSTANCES, sample_count = 3, sample_size = 1)]
fn lagrangian(bencher: Bencher, name: &str) {
    run(bencher, name, false, Method::Lagrangian);
}

#[divan::bench(args = INSTANCES, sample_count = 2, sample_size = 1)]
fn sip(bencher: Bencher, name: &str) {
    run(bencher, name, false, Method::Sip);
}

#[divan::bench(args = INSTANCES, sample_count = 3, sample_size = 1)]
fn greedy_unicost(bencher: Bencher, name: &str) {
    run(bencher, name, true, Method::Greedy);
}

#[divan::bench(args = INSTANCES, sample_count = 3, sample_size = 1)]
fn lagrangian_unicost(bencher: Bencher, name: &str) {
    run(bencher, name, true, Method::Lagrangian);
}

#[divan::bench(args = ["scp41", "scp51"], sample_count = 2, sample_size = 1)]
fn exact(bencher: Bencher, name: &str) {
    run(bencher, name, false, Method::Exact);
}
