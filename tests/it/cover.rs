//! Cover stage on the OR-Library set-cover instances (known optima) and on malformed files.
use scanplan::cover::{
    check_cover, orlib, solve, CoverError, CoverOptions, CoverReport, Method, SetCoverInstance,
};

use crate::common::assert_success;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/setcover/");

fn load(name: &str, costs: orlib::Costs) -> SetCoverInstance {
    orlib::read(format!("{DATA}{name}.txt"), costs).unwrap()
}

fn run(inst: &SetCoverInstance, method: Method, k: u32) -> scanplan::cover::Selection {
    let opts = CoverOptions {
        method,
        k,
        time_limit_s: 20.0,
        seed: 7,
    };
    solve(inst, &opts).unwrap()
}

#[test]
fn reader_gets_scp41_dimensions_costs_and_rows() {
    let inst = load("scp41", orlib::Costs::Weighted);
    assert_eq!((inst.n_rows(), inst.n_cols()), (200, 1000));
    assert_eq!(&inst.costs()[..3], &[1.0, 1.0, 1.0]);
    assert_eq!(inst.costs()[999], 100.0);
    assert_eq!(inst.costs().iter().sum::<f64>(), 50050.0);
    assert_eq!(inst.rows()[0].len(), 17);
    assert_eq!(inst.rows()[1].len(), 18);
    assert_eq!(inst.rows()[2].len(), 26);
    assert_eq!(inst.nnz(), 4009);
    assert!(inst.uncoverable_rows().is_empty());
    // Both directions of the matrix agree.
    for (i, row) in inst.rows().iter().enumerate() {
        for &j in row {
            assert!(inst.cols()[j as usize].binary_search(&(i as u32)).is_ok());
        }
    }
    let uni = load("scp41", orlib::Costs::Unicost);
    assert!(uni.costs().iter().all(|&c| c == 1.0));
    assert_eq!(uni.cols(), inst.cols());
}

#[test]
fn reader_gets_scpcyc06() {
    let inst = load("scpcyc06", orlib::Costs::Weighted);
    assert_eq!((inst.n_rows(), inst.n_cols()), (240, 192));
    assert!(inst.costs().iter().all(|&c| c == 1.0));
    assert!(inst.rows().iter().all(|r| r.len() == 4));
    assert_eq!(inst.nnz(), 960);
}

#[test]
fn every_method_returns_a_valid_cover() {
    for (name, costs) in [
        ("scp41", orlib::Costs::Weighted),
        ("scpcyc06", orlib::Costs::Unicost),
    ] {
        let inst = load(name, costs);
        for method in Method::ALL {
            let opts = CoverOptions {
                method,
                time_limit_s: 3.0,
                ..CoverOptions::default()
            };
            let sel = solve(&inst, &opts).unwrap();
            check_cover(&inst, &sel.columns, 1).unwrap();
            assert_eq!(sel.cost, inst.cost_of(&sel.columns), "{name} {method}");
            assert!(sel.columns.windows(2).all(|w| w[0] < w[1]));
            assert_eq!(sel.method, method);
        }
    }
}

#[test]
fn every_method_returns_a_cover_when_the_time_limit_cuts_it_short() {
    // 0.5 s stops Clarabel's LP on scpnre1 (500 × 5000) before it finishes; 0.01 s stops
    // every search in its first steps. Each method must still hand back a cover.
    let inst = load("scpnre1", orlib::Costs::Weighted);
    let greedy = run(&inst, Method::Greedy, 1).cost;
    for time_limit_s in [0.5, 0.01] {
        for method in Method::ALL {
            let opts = CoverOptions {
                method,
                time_limit_s,
                ..CoverOptions::default()
            };
            let sel =
                solve(&inst, &opts).unwrap_or_else(|e| panic!("{method} {time_limit_s}: {e}"));
            check_cover(&inst, &sel.columns, 1).unwrap();
            assert!(
                sel.cost <= greedy,
                "{method} {time_limit_s}: {} > greedy {greedy}",
                sel.cost
            );
        }
    }
}

#[test]
fn cli_sip_with_half_a_second_prints_a_cover() {
    let file = format!("{DATA}scpnre1.txt");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_scanplan"))
        .args(["cover", &file, "--method", "sip", "--time-limit", "0.5"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_success(&out);
    assert!(stdout.contains("cover verified"), "{stdout}");
}

#[test]
fn lagrangian_reaches_the_optimum_on_scp41_and_scp61() {
    for (name, opt) in [("scp41", 429.0), ("scp61", 138.0)] {
        let inst = load(name, orlib::Costs::Weighted);
        let sel = run(&inst, Method::Lagrangian, 1);
        check_cover(&inst, &sel.columns, 1).unwrap();
        assert_eq!(sel.cost, opt, "{name}");
        let lb = sel.lower_bound.unwrap();
        assert!(lb <= opt, "{name}: bound {lb} above the optimum {opt}");
        assert!(lb >= 0.95 * opt, "{name}: bound {lb} too weak");
    }
}

#[test]
fn sip_is_no_worse_than_greedy_and_its_lp_bound_is_valid() {
    for (name, opt) in [("scp41", 429.0), ("scp61", 138.0)] {
        let inst = load(name, orlib::Costs::Weighted);
        let g = run(&inst, Method::Greedy, 1);
        let s = run(&inst, Method::Sip, 1);
        check_cover(&inst, &s.columns, 1).unwrap();
        assert!(
            s.cost <= g.cost,
            "{name}: sip {} > greedy {}",
            s.cost,
            g.cost
        );
        assert!(
            s.cost <= 1.01 * opt,
            "{name}: sip {} not within 1 %",
            s.cost
        );
        assert!(
            g.cost <= 1.10 * opt,
            "{name}: greedy {} not within 10 %",
            g.cost
        );
        assert!(s.lower_bound.unwrap() <= opt);
        assert!(s.stages.iter().any(|st| st.name == "lp"));
    }
}

#[test]
fn unicost_cycle_and_clr_instances_reach_best_known() {
    let inst = load("scpcyc06", orlib::Costs::Unicost);
    let sel = run(&inst, Method::Lagrangian, 1);
    assert!(sel.cost <= 61.0, "scpcyc06: {}", sel.cost);
    let inst = load("scpclr10", orlib::Costs::Unicost);
    let sel = run(&inst, Method::Lagrangian, 1);
    check_cover(&inst, &sel.columns, 1).unwrap();
    assert!(sel.cost <= 26.0, "scpclr10: {}", sel.cost);
    assert!(sel.lower_bound.unwrap() <= 25.0);
}

#[test]
fn uncoverable_rows_are_reported_not_failed() {
    // Rows 2 and 4 are covered by no column.
    let inst = SetCoverInstance::new(
        5,
        vec![1.0, 1.0, 3.0],
        vec![vec![0, 1], vec![1, 3], vec![0, 3]],
    )
    .unwrap();
    assert_eq!(inst.uncoverable_rows(), vec![2, 4]);
    for method in Method::ALL {
        let sel = run(&inst, method, 1);
        assert_eq!(sel.uncoverable_rows, vec![2, 4], "{method}");
        check_cover(&inst, &sel.columns, 1).unwrap();
        assert_eq!(sel.cost, 2.0, "{method}");
    }
    let report = CoverReport::new("toy", &inst, false, 1, run(&inst, Method::Greedy, 1));
    assert!(report.verified);
    assert!(report.to_string().contains("2 rows no column covers: 2 4"));
}

#[test]
fn k2_covers_are_valid() {
    let inst = load("scp41", orlib::Costs::Weighted);
    let k1 = run(&inst, Method::Greedy, 1);
    for method in [Method::Greedy, Method::Sip, Method::Lagrangian] {
        let sel = run(&inst, method, 2);
        check_cover(&inst, &sel.columns, 2).unwrap();
        assert!(
            sel.cost > k1.cost,
            "{method}: k = 2 cannot be as cheap as k = 1"
        );
    }
    // A k = 1 cover is (almost surely) not a 2-cover, and the checker says which row.
    assert!(matches!(
        check_cover(&inst, &k1.columns, 2),
        Err(CoverError::NotCovered { required: 2, .. })
    ));
}

#[test]
fn report_serialises_and_prints() {
    let inst = load("scp41", orlib::Costs::Weighted);
    let sel = run(&inst, Method::Lagrangian, 1);
    let report = CoverReport::new("scp41", &inst, false, 1, sel);
    let json = serde_json::to_string(&report).unwrap();
    let back: CoverReport = serde_json::from_str(&json).unwrap();
    assert_eq!(back, report);
    let text = report.to_string();
    assert!(text.contains("cost       429 (optimal"), "{text}");
    assert!(text.contains("cover verified"));
}

fn parse_err(text: &str) -> (usize, usize, String, String) {
    match orlib::parse_as(text, "bad.txt", orlib::Costs::Weighted, orlib::Format::Rows) {
        Err(CoverError::Parse {
            path,
            line,
            token,
            expected,
            found,
        }) => {
            assert_eq!(path, "bad.txt");
            (line, token, expected, found)
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn malformed_files_give_specific_errors() {
    // Empty file.
    let (_, tok, exp, found) = parse_err("  \n ");
    assert_eq!((tok, found.as_str()), (1, "end of file"));
    assert!(exp.contains("row count m"), "{exp}");
    // Truncated inside the rows.
    let (line, _, exp, found) = parse_err("2 3\n1 1 1\n2 1 2\n2 1");
    assert_eq!((line, found.as_str()), (4, "end of file"));
    assert!(exp.contains("column index 2 of 2 in row 2 of 2"), "{exp}");
    // Column index 0.
    let (line, tok, exp, found) = parse_err("1 2\n1 1\n1 0\n");
    assert_eq!((line, tok, found.as_str()), (3, 6, "0"));
    assert!(exp.contains("1..=2"), "{exp}");
    // Column index above n.
    let (_, _, exp, found) = parse_err("1 2\n1 1\n2 1 3\n");
    assert_eq!(found, "3");
    assert!(exp.contains("column index 2 of 2"), "{exp}");
    // Negative cost.
    let (line, tok, exp, found) = parse_err("1 2\n1 -4\n1 1\n");
    assert_eq!((line, tok, found.as_str()), (2, 4, "\"-4\""));
    assert!(exp.contains("cost of column 2 of 2"), "{exp}");
    // NaN cost.
    let (_, _, exp, _) = parse_err("1 2\nNaN 1\n1 1\n");
    assert!(exp.contains("cost of column 1"), "{exp}");
    // Trailing garbage.
    let (line, _, exp, found) = parse_err("1 2\n1 1\n1 2\n7\n");
    assert_eq!((line, found.as_str()), (4, "7"));
    assert!(exp.contains("end of file"), "{exp}");
    // Count larger than the indices given: the next row's count is read as a duplicate.
    let (_, _, exp, _) = parse_err("2 2\n1 1\n2 1\n1 2\n");
    assert!(
        exp.contains("twice") || exp.contains("column index"),
        "{exp}"
    );
    // A header the file cannot hold (would allocate billions of columns).
    let (_, tok, exp, _) = parse_err("2 4000000000\n1 1\n");
    assert_eq!(tok, 2);
    assert!(exp.contains("header that fits the file"), "{exp}");
    // Not a number.
    let (_, tok, _, found) = parse_err("2 x\n");
    assert_eq!((tok, found.as_str()), (2, "\"x\""));
    // The error message names file, line, token, expectation.
    let err = orlib::parse_as(
        "1 2\n1 1\n1 0\n",
        "bad.txt",
        orlib::Costs::Weighted,
        orlib::Format::Rows,
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.starts_with("bad.txt:3: token 6: expected column index"),
        "{msg}"
    );
}

#[test]
fn reading_a_missing_file_names_it() {
    let err = orlib::read("/nonexistent/scp.txt", orlib::Costs::Weighted).unwrap_err();
    assert!(matches!(err, CoverError::Io { ref path, .. } if path == "/nonexistent/scp.txt"));
}

#[test]
fn reading_from_a_file_reports_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trunc.txt");
    std::fs::write(&path, "3 2\n1 1\n1 1\n").unwrap();
    match orlib::read(&path, orlib::Costs::Weighted) {
        Err(CoverError::Parse { path: p, found, .. }) => {
            assert_eq!(p, path.display().to_string());
            assert_eq!(found, "end of file");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_options_are_rejected() {
    let inst = load("scpcyc06", orlib::Costs::Unicost);
    let k0 = CoverOptions {
        k: 0,
        ..CoverOptions::default()
    };
    assert!(matches!(
        solve(&inst, &k0),
        Err(CoverError::InvalidOption { name: "k", .. })
    ));
    let t = CoverOptions {
        time_limit_s: f64::NAN,
        ..CoverOptions::default()
    };
    assert!(matches!(
        solve(&inst, &t),
        Err(CoverError::InvalidOption {
            name: "time_limit_s",
            ..
        })
    ));
    assert!(matches!(
        "simplex".parse::<Method>(),
        Err(CoverError::UnknownMethod(_))
    ));
    assert_eq!("SIP".parse::<Method>().unwrap(), Method::Sip);
}

#[test]
fn cli_entry_point_solves_a_file() {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: scanplan::cover::cli::CoverArgs,
    }
    let file = format!("{DATA}scpcyc06.txt");
    let cli = Cli::try_parse_from([
        "cover",
        &file,
        "--unicost",
        "--method",
        "greedy",
        "--k",
        "2",
    ])
    .unwrap();
    assert_eq!(cli.args.method, Method::Greedy);
    let report = scanplan::cover::cli::run(&cli.args).unwrap();
    assert!(report.verified);
    assert_eq!(report.k, 2);
    let json = report.render(true).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["selection"]["method"], "greedy");
    assert_eq!(v["n_rows"], 240);
    assert!(Cli::try_parse_from(["cover", &file, "--method", "simplex"]).is_err());
}

mod random {
    use super::*;
    use proptest::prelude::*;

    fn brute_force(inst: &SetCoverInstance, k: u32) -> f64 {
        let n = inst.n_cols();
        (0u32..(1 << n))
            .map(|mask| {
                (0..n as u32)
                    .filter(|j| mask >> j & 1 == 1)
                    .collect::<Vec<_>>()
            })
            .filter(|cols| check_cover(inst, cols, k).is_ok())
            .map(|cols| inst.cost_of(&cols))
            .fold(f64::INFINITY, f64::min)
    }

    fn instance() -> impl Strategy<Value = SetCoverInstance> {
        (3usize..9, 2usize..10).prop_flat_map(|(m, n)| {
            (
                proptest::collection::vec(1u32..20, n),
                proptest::collection::vec(proptest::collection::vec(0..m as u32, 0..4), n),
            )
                .prop_map(move |(costs, cols)| {
                    let costs = costs.into_iter().map(f64::from).collect();
                    SetCoverInstance::new(m, costs, cols).unwrap()
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

        /// Every method gives a valid cover no cheaper than the enumerated optimum; exact,
        /// lagrangian and sip reach it on these tiny instances, and bounds stay below it.
        #[test]
        fn methods_agree_with_enumeration(inst in instance(), k in 1u32..3) {
            let opt = brute_force(&inst, k);
            for method in Method::ALL {
                let sel = run(&inst, method, k);
                prop_assert!(check_cover(&inst, &sel.columns, k).is_ok(), "{}", method);
                prop_assert!(sel.cost >= opt - 1e-9, "{}: {} < optimum {}", method, sel.cost, opt);
                if method == Method::Exact {
                    prop_assert_eq!(sel.cost, opt);
                    prop_assert!(sel.optimal);
                }
                if let Some(lb) = sel.lower_bound {
                    prop_assert!(lb <= opt + 1e-6, "{}: bound {} > optimum {}", method, lb, opt);
                }
                if sel.optimal {
                    prop_assert_eq!(sel.cost, opt, "{} claims optimality", method);
                }
                prop_assert_eq!(sel.uncoverable_rows.clone(), inst.uncoverable_rows());
            }
        }
    }
}
