//! The `scanplan` binary as a user runs it: exit codes, messages, outputs.

use std::process::Command;

fn scanplan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_scanplan"))
}

#[test]
fn demo_writes_the_scene_outputs() {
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
    for f in [
        "ground.ply",
        "clusters.ply",
        "target.ply",
        "scene.json",
        "keep_outs.json",
    ] {
        let p = out.join("scene").join(f);
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{} missing or tiny",
            p.display()
        );
    }
    for f in [
        "candidates.json",
        "viewability.mtx",
        "coverage.json",
        "coverage.ply",
        "views.json",
    ] {
        let p = out.join("views").join(f);
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 100)
                .unwrap_or(false),
            "{} missing or tiny",
            p.display()
        );
    }
    assert!(
        text.contains("cover greedy") && text.contains("cover sip"),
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
}

fn run_bad(
    mission_text: &str,
    file_name: &str,
) -> (i32, String, std::path::PathBuf, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let m = dir.join(file_name);
    std::fs::write(&m, mission_text).unwrap();
    let out = dir.join("out");
    let r = scanplan()
        .arg("scene")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (
        r.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&r.stderr).into_owned(),
        out,
        tmp,
    )
}

#[test]
fn bad_missions_exit_2_with_a_clear_message_and_no_output() {
    let cases: &[(&str, &[&str])] = &[
        ("[scene]\nsource = \"builtin\"\nvoxl_m = 0.1\n", &["m.toml", "line 3", "voxl_m"]),
        ("[scene]\nsource = \"missing.laz\"\n", &["missing.laz"]),
        ("[scene]\nunits = \"furlong\"\n", &["scene.units", "furlong"]),
        ("[origin]\nlat_deg = 123.0\nlon_deg = 0.0\nalt_m = 0.0\n", &["origin.lat_deg", "123"]),
        ("[origin]\nlat_deg = 12.0\n", &["missing field", "lon_deg"]),
        ("[scene.cluster]\nmin_points = 0\n", &["scene.cluster.min_points"]),
        ("[scene.target]\nselect = \"id\"\nid = 999\n", &["scene.target", "999"]),
        ("[scene.target]\nselect = \"box\"\nbox_min = [500.0, 500.0, 0.0]\nbox_max = [501.0, 501.0, 1.0]\n", &["scene.target", "box"]),
        ("this is not toml", &["m.toml", "line 1"]),
        ("[scene.ground]\ncell_m = 0.002\nmax_window_m = 4.0\n", &["scene.ground.cell_m", "raster"]),
    ];
    for (text, needles) in cases {
        let (code, err, out, _tmp) = run_bad(text, "m.toml");
        assert_eq!(code, 2, "exit code for {text:?}: {err}");
        for n in *needles {
            assert!(err.contains(n), "message for {text:?} lacks {n:?}: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            !out.exists() || std::fs::read_dir(&out).unwrap().next().is_none(),
            "partial output for {text:?}"
        );
    }
}

#[test]
fn empty_cloud_file_is_refused_before_any_output() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("cloud.xyz"), "").unwrap();
    let m = dir.path().join("m.toml");
    std::fs::write(&m, "[scene]\nsource = \"cloud.xyz\"\n").unwrap();
    let out = dir.path().join("out");
    let r = scanplan()
        .arg("scene")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("cloud.xyz"), "{err}");
    assert!(!out.exists());
}

#[test]
fn views_with_a_zero_field_of_view_exits_2_naming_the_field_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let m = tmp.path().join("m.toml");
    std::fs::write(&m, "[views]\nvfov_deg = 0.0\n").unwrap();
    let out = tmp.path().join("out");
    let r = scanplan()
        .arg("views")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("views.vfov_deg") && err.contains("m.toml"),
        "{err}"
    );
    assert!(!out.exists());
}
