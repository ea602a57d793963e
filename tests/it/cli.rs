//! The `scanplan` binary as a user runs it: exit codes, messages, outputs.

use crate::common::scanplan;

#[test]
fn demo_plans_and_flies_the_builtin_scene_on_the_emulator() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let r = scanplan()
        .args(["demo", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("target: clusters [0]") && text.contains("keep-outs"),
        "{text}"
    );
    // (stage folder, its files, the least size of each, bytes)
    for (stage, files, min_len) in [
        (
            "scene",
            [
                "ground.ply",
                "clusters.ply",
                "target.ply",
                "scene.json",
                "keep_outs.json",
            ],
            1000,
        ),
        (
            "views",
            [
                "candidates.json",
                "viewability.mtx",
                "coverage.json",
                "coverage.ply",
                "views.json",
            ],
            100,
        ),
    ] {
        for f in files {
            let p = out.join(stage).join(f);
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > min_len)
                    .unwrap_or(false),
                "{} missing or tiny",
                p.display()
            );
        }
    }
    // the demo's views report runs the mission's method only (the greedy /
    // SIP comparison belongs to `scanplan views`)
    assert!(
        text.contains("cover greedy") && !text.contains("cover sip"),
        "{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("views/views.json")).unwrap())
            .unwrap();
    assert_eq!(report["covered_cells"], report["coverable_cells"]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("scene/scene.json")).unwrap()).unwrap();
    assert!(summary["target_points"].as_u64().unwrap() > 10_000);
    assert!(summary["keep_outs"].as_array().unwrap().len() >= 9);
    // The target PLY reads back with normals.
    let t = scanplan::scene::io::read_cloud(
        &out.join("scene/target.ply"),
        &scanplan::scene::io::ReadOptions {
            units_to_m: 1.0,
            offset: scanplan::scene::io::OffsetMode::None,
        },
    )
    .unwrap();
    assert!(t.normals.is_some() && t.len() as u64 == summary["target_points"].as_u64().unwrap());
    // The plan: a verified trajectory and its exports.
    for f in [
        "trajectory.csv",
        "plan.json",
        "mission.plan",
        "mission.waypoints",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["converged"], true, "{plan}");
    let views = plan["flight"]["views"].as_u64().unwrap();
    let in_passing = plan["in_passing"]["images"].as_u64().unwrap();
    // The dry run flew it: every view and image in passing captured,
    // coverage within the margin.
    let d: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("dryrun/dryrun.json")).unwrap()).unwrap();
    assert_eq!(d["passed"], true, "{d}");
    assert_eq!(
        d["captures"]["captured"].as_u64(),
        Some(views + in_passing),
        "{d}"
    );
    let planned = d["coverage"]["planned_fraction"].as_f64().unwrap();
    let achieved = d["coverage"]["achieved_fraction"].as_f64().unwrap();
    assert!(planned - achieved <= 0.01 && achieved > 0.9, "{d}");
    assert!(out.join("dryrun/flight_log.csv").is_file());
    assert!(text.contains("→ PASS"), "{text}");
}

// The bad-input cases that lived here (bad missions, an empty cloud, a zero
// field of view) are in `catalogue.rs` with the rest.

#[test]
fn ground_command_splits_a_cloud_file_into_ground_and_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let sample = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/ground/samp12-utm.pcd"
    );
    let r = scanplan()
        .args(["ground", sample, "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(text.contains("points are ground (grid variant)"), "{text}");
    for f in ["ground.ply", "non_ground.ply"] {
        let len = std::fs::metadata(dir.path().join(f)).map(|m| m.len()).ok();
        assert!(len.unwrap_or(0) > 10_000, "{f}: {len:?}");
    }
    let r = scanplan()
        .args(["ground", "no-such-cloud.pcd", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("no-such-cloud.pcd"), "{err}");
}

/// The subcommands `scanplan --help` lists, in the pipeline's order.
const SUBCOMMANDS: [&str; 15] = [
    "scene",
    "ground",
    "views",
    "cover",
    "plan",
    "export",
    "dry-run",
    "upload",
    "fly",
    "stream",
    "compare",
    "reconstruct-check",
    "demo",
    "mission",
    "completions",
];

#[test]
fn help_lists_the_subcommands_in_pipeline_order_each_with_an_example() {
    let r = scanplan().arg("--help").output().unwrap();
    assert!(r.status.success());
    let text = String::from_utf8_lossy(&r.stdout);
    // The first word of each line of the "Commands:" block.
    let listed: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter(|l| l.starts_with("  ") && !l.starts_with("   "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|&w| w != "help")
        .collect();
    assert_eq!(listed, SUBCOMMANDS, "{text}");
    let nested = [vec!["mission", "clear"], vec!["mission", "set-current"]];
    for words in SUBCOMMANDS.iter().map(|&c| vec![c]).chain(nested) {
        let r = scanplan().args(&words).arg("--help").output().unwrap();
        assert!(r.status.success(), "{words:?}");
        let help = String::from_utf8_lossy(&r.stdout);
        let example = help
            .lines()
            .skip_while(|l| l.trim() != "Example:")
            .nth(1)
            .unwrap_or_default();
        assert!(
            example
                .trim()
                .starts_with(&format!("scanplan {}", words.join(" "))),
            "`scanplan {} --help` ends without an example of itself:\n{help}",
            words.join(" ")
        );
    }
}
