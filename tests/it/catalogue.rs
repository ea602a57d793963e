//! The bad-input catalogue: every case runs the real `scanplan` binary on a
//! bad input written into a fresh temporary folder and asserts exit code 2,
//! a message with the specific fragments (file name and field / line),
//! no panic text, and no output left behind (the output folder absent or
//! empty, no temporary files beside the inputs).

use std::path::Path;
use std::process::Command;

/// One bad input.
struct Case {
    /// Short name (printed).
    name: &'static str,
    /// Files to write into the temporary folder: (name, contents).
    files: Vec<(&'static str, Vec<u8>)>,
    /// Arguments; `{dir}` is replaced by the temporary folder, `{out}` by
    /// `{dir}/out` (which must not be written to).
    args: Vec<&'static str>,
    /// Fragments stderr must contain.
    expect: Vec<&'static str>,
}

fn case(
    name: &'static str,
    files: Vec<(&'static str, Vec<u8>)>,
    args: &[&'static str],
    expect: &[&'static str],
) -> Case {
    Case {
        name,
        files,
        args: args.to_vec(),
        expect: expect.to_vec(),
    }
}

/// A mission file `m.toml` with `text`, run as `scanplan scene m.toml --out {out}`.
fn mission(name: &'static str, text: &str, expect: &[&'static str]) -> Case {
    case(
        name,
        vec![("m.toml", text.as_bytes().to_vec())],
        &["scene", "{dir}/m.toml", "--out", "{out}"],
        expect,
    )
}

/// A cloud file `file` read through a mission, run as `scanplan scene`.
fn cloud(name: &'static str, file: &'static str, bytes: Vec<u8>, expect: &[&'static str]) -> Case {
    let m = format!("[scene]\nsource = \"{file}\"\n");
    case(
        name,
        vec![("m.toml", m.into_bytes()), (file, bytes)],
        &["scene", "{dir}/m.toml", "--out", "{out}"],
        expect,
    )
}

/// An OR-Library file `sc.txt`, run as `scanplan cover`.
fn cover(name: &'static str, text: &str, expect: &[&'static str]) -> Case {
    case(
        name,
        vec![("sc.txt", text.as_bytes().to_vec())],
        &["cover", "{dir}/sc.txt", "--method", "greedy"],
        expect,
    )
}

/// A binary little-endian PLY with `declared` vertices and the bytes of `n` (x, y, z) f32.
fn binary_ply(declared: usize, pts: &[[f32; 3]]) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {declared}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    .into_bytes();
    for p in pts {
        for v in p {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

fn shared(rel: &str) -> Vec<u8> {
    std::fs::read(crate::data(rel)).unwrap()
}

fn cases() -> Vec<Case> {
    let laz = shared("scenes/autzen_trim.laz");
    let pcd = shared("scenes/lamppost.pcd");
    let mut las_header = b"LASF".to_vec();
    las_header.extend(std::iter::repeat_n(0xAB, 300));
    vec![
        // ----- point clouds --------------------------------------------------------------
        cloud("empty xyz", "cloud.xyz", vec![], &["cloud.xyz", "empty file"]),
        cloud(
            "truncated binary ply",
            "trunc.ply",
            binary_ply(3, &[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]),
            &["trunc.ply", "vertex 2 of 3"],
        ),
        cloud(
            "ply header without end_header",
            "hdr.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n".to_vec(),
            &["hdr.ply", "end_header"],
        ),
        cloud(
            "ply wrong property count (no z)",
            "noz.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n".to_vec(),
            &["noz.ply", "property 'z'"],
        ),
        cloud(
            "ply ascii row with too few values",
            "short.ply",
            b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 2\n".to_vec(),
            &["short.ply", "line 9", "vertex 1"],
        ),
        cloud(
            "ply x is a list",
            "list.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\nproperty float y\nproperty float z\nend_header\n1 0.5 2 3\n".to_vec(),
            &["list.ply", "\"x\""],
        ),
        cloud(
            "NaN in ascii ply",
            "nan.ply",
            b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 nan 2\n".to_vec(),
            &["nan.ply", "point 1, line 9"],
        ),
        cloud(
            "NaN in binary ply",
            "nanb.ply",
            binary_ply(2, &[[0.0, 0.0, 0.0], [f32::NAN, 1.0, 1.0]]),
            &["nanb.ply", "non-finite", "point 1"],
        ),
        cloud(
            "NaN coordinate in xyz",
            "nan.xyz",
            b"x y z\n1 2 3\nNaN 2 3\n".to_vec(),
            &["nan.xyz", "line 3"],
        ),
        cloud(
            "xyz line with two columns",
            "short.txt",
            b"1 2 3\n1 2\n".to_vec(),
            &["short.txt", "line 2"],
        ),
        cloud(
            "inf in pcd ascii",
            "inf.pcd",
            b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n1 inf 3\n".to_vec(),
            &["inf.pcd", "non-finite", "point 1, line 11"],
        ),
        cloud(
            "truncated pcd",
            "half.pcd",
            pcd[..pcd.len() / 2].to_vec(),
            &["half.pcd", "truncated", "point 884 of 1771"],
        ),
        cloud(
            "ply renamed to pcd",
            "bunny.pcd",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n".to_vec(),
            &["bunny.pcd", "ply"],
        ),
        // Found by `scripts/fuzz.sh` (cloud_las): a header whose 64 KiB point records
        // made the reader ask for 4 GiB per batch.
        cloud(
            "fuzz regression: LAZ with 64 KiB records",
            "fuzz.laz",
            include_bytes!("fuzz_regressions/cloud_las_oom_huge_record_length.bin")[1..].to_vec(),
            &["fuzz.laz", "LAS/LAZ"],
        ),
        cloud("las bad header", "bad.las", las_header, &["bad.las", "inside the header"]),
        cloud(
            "truncated laz",
            "half.laz",
            laz[..laz.len() / 2].to_vec(),
            &["half.laz", "LAS/LAZ"],
        ),
        cloud(
            "unknown extension",
            "cloud.e57",
            b"whatever".to_vec(),
            &["cloud.e57", ".ply"],
        ),
        mission(
            "missing cloud file",
            "[scene]\nsource = \"missing.laz\"\n",
            &["missing.laz"],
        ),
        // ----- mission files -------------------------------------------------------------
        mission(
            "unknown key",
            "[scene]\nsource = \"builtin\"\nvoxl_m = 0.1\n",
            &["m.toml", "line 3", "voxl_m"],
        ),
        mission(
            "wrong type",
            "[scene.ground]\ncell_m = \"one\"\n",
            &["m.toml", "line 2", "cell_m = \"one\"", "expected f64"],
        ),
        mission(
            "latitude out of range",
            "[origin]\nlat_deg = 123.0\nlon_deg = 0.0\nalt_m = 0.0\n",
            &["m.toml", "origin.lat_deg", "123"],
        ),
        mission(
            "missing origin field",
            "[origin]\nlat_deg = 12.0\n",
            &["m.toml", "missing field", "lon_deg"],
        ),
        mission("not toml", "this is not toml", &["m.toml", "line 1"]),
        mission(
            "unknown units",
            "[scene]\nunits = \"furlong\"\n",
            &["m.toml", "scene.units", "furlong"],
        ),
        mission(
            "cluster min_points zero",
            "[scene.cluster]\nmin_points = 0\n",
            &["m.toml", "scene.cluster.min_points"],
        ),
        mission(
            "target id that does not exist",
            "[scene.target]\nselect = \"id\"\nid = 999\n",
            &["scene.target", "999"],
        ),
        mission(
            "target box with no points",
            "[scene.target]\nselect = \"box\"\nbox_min = [500.0, 500.0, 0.0]\nbox_max = [501.0, 501.0, 1.0]\n",
            &["scene.target", "box"],
        ),
        mission(
            "ground raster too fine",
            "[scene.ground]\ncell_m = 0.002\nmax_window_m = 4.0\n",
            &["scene builtin", "scene.ground.cell_m", "raster"],
        ),
        mission(
            "geofence polygon with two vertices",
            "[geofence]\npolygon_enu_m = [[0.0, 0.0], [10.0, 0.0]]\n",
            &["m.toml", "geofence.polygon_enu_m", "at least 3"],
        ),
        mission(
            "geofence polygon that crosses itself",
            "[geofence]\npolygon_enu_m = [[0.0, 0.0], [50.0, 50.0], [50.0, 0.0], [0.0, 60.0]]\n",
            &["m.toml", "geofence.polygon_enu_m", "cross"],
        ),
        mission(
            "geofence polygon and radius both",
            "[geofence]\nradius_m = 50.0\npolygon_enu_m = [[0.0, 0.0], [50.0, 0.0], [0.0, 50.0]]\n",
            &["m.toml", "geofence.radius_m"],
        ),
        mission(
            "geofence negative ceiling",
            "[geofence]\nmax_agl_m = -5.0\n",
            &["m.toml", "geofence.max_agl_m", "-5"],
        ),
        mission(
            "geofence unknown action",
            "[geofence]\naction = \"explode\"\n",
            &["m.toml", "line 2", "explode"],
        ),
        mission(
            "geofence unknown key",
            "[geofence]\nceiling_m = 100.0\n",
            &["m.toml", "line 2", "ceiling_m"],
        ),
        case(
            "views with zero field of view",
            vec![("m.toml", b"[views]\nvfov_deg = 0.0\n".to_vec())],
            &["views", "{dir}/m.toml", "--out", "{out}"],
            &["m.toml", "views.vfov_deg"],
        ),
        // ----- infeasible plans -----------------------------------------------------------
        mission(
            "thrust below hover",
            "[vehicle]\nmass_kg = 2.0\nthrust_max_n = 15.0\n",
            &["m.toml", "vehicle.thrust_max_n", "hover"],
        ),
        case(
            "plan outside the geofence",
            vec![(
                "m.toml",
                b"[scene]\nsource = \"builtin\"\n[geofence]\nradius_m = 10.0\n".to_vec(),
            )],
            &[
                "upload", "--mission", "{dir}/m.toml", "--orbit", "20,60,60,0",
                "--connect", "udpout:127.0.0.1:9", "--wait-s", "0.2",
            ],
            &["safety gate refused", "geofence FAILED", "t = "],
        ),
        case(
            "plan too fast for the vehicle",
            vec![],
            &[
                "stream", "--orbit", "30,20,20,0", "--connect", "udpout:127.0.0.1:9",
                "--wait-s", "0.2",
            ],
            &["safety gate refused", "speed FAILED", "limit <= 5.250"],
        ),
        case(
            "plan above the ceiling",
            vec![(
                "m.toml",
                b"[scene]\nsource = \"builtin\"\n[geofence]\nmax_agl_m = 50.0\n".to_vec(),
            )],
            &[
                "upload", "--mission", "{dir}/m.toml", "--orbit", "60,80,120,0",
                "--connect", "udpout:127.0.0.1:9", "--wait-s", "0.2",
            ],
            &["safety gate refused", "max_agl FAILED"],
        ),
        // ----- set-cover files (OR-Library) -------------------------------------------------
        cover("set cover empty", "", &["sc.txt:1", "row count", "end of file"]),
        cover(
            "set cover truncated",
            "3 4\n1 1 1 1\n2 1 2\n2 2\n",
            &["sc.txt:5", "row 2 of 3", "end of file"],
        ),
        cover(
            "set cover negative cost",
            "2 2\n1 -3\n1 1\n1 2\n",
            &["sc.txt:2", "cost of column 2", "-3"],
        ),
        cover(
            "set cover column out of range",
            "2 2\n1 1\n1 1\n1 7\n",
            &["sc.txt:4", "in 1..=2", "found 7"],
        ),
        // (A row no column covers is valid: it is the thesis' uncoverable δ row, reported.)
        cover(
            "set cover column index zero (1-based)",
            "2 2\n1 1\n1 1\n1 0\n",
            &["sc.txt:4", "in 1..=2", "found 0"],
        ),
        cover(
            "set cover not a number",
            "2 two\n1 1\n1 1\n1 2\n",
            &["sc.txt:1", "two"],
        ),
        // ----- MAVLink / link -------------------------------------------------------------
        case(
            "unknown flavour",
            vec![],
            &["export", "--flavour", "inav", "--out", "{out}"],
            &["inav", "px4 or ardupilot"],
        ),
        case(
            "bad orbit",
            vec![],
            &["export", "--orbit", "15,8", "--out", "{out}"],
            &["--orbit", "15,8"],
        ),
        case(
            "bad connection address",
            vec![],
            &["upload", "--orbit", "15,8,30,4", "--connect", "carrier-pigeon:coop", "--wait-s", "0.2"],
            &["carrier-pigeon:coop"],
        ),
        case(
            "no vehicle",
            vec![],
            &["upload", "--orbit", "15,8,30,4", "--connect", "udpout:127.0.0.1:9", "--wait-s", "0.3"],
            &["no vehicle HEARTBEAT within 0.3 s"],
        ),
        case(
            "mission file for export with a bad field",
            vec![("m.toml", b"[origin]\nlat_deg = 47.0\nlon_deg = 222.0\nalt_m = 0.0\n".to_vec())],
            &["export", "--orbit", "15,8,30,4", "--mission", "{dir}/m.toml", "--out", "{out}"],
            &["m.toml", "origin.lon_deg", "222"],
        ),
    ]
}

/// Every file under `dir`, relative.
fn files_under(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                v.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    v.sort();
    v
}

#[test]
fn bad_input_catalogue() {
    let cases = cases();
    let mut failures = Vec::new();
    for c in &cases {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        for (name, bytes) in &c.files {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        let d = dir.display().to_string();
        let out = dir.join("out");
        let args: Vec<String> = c
            .args
            .iter()
            .map(|a| {
                a.replace("{out}", &out.display().to_string())
                    .replace("{dir}", &d)
            })
            .collect();
        let r = Command::new(env!("CARGO_BIN_EXE_scanplan"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        let mut problems = Vec::new();
        if r.status.code() != Some(2) {
            problems.push(format!("exit code {:?}", r.status.code()));
        }
        for f in &c.expect {
            if !err.contains(f) {
                problems.push(format!("stderr lacks {f:?}"));
            }
        }
        if err.contains("panicked") || err.contains("RUST_BACKTRACE") {
            problems.push("panic".into());
        }
        let mut want: Vec<String> = c.files.iter().map(|(n, _)| n.to_string()).collect();
        want.sort();
        let got = files_under(dir);
        if got != want {
            problems.push(format!("files left behind: {got:?} (inputs {want:?})"));
        }
        println!(
            "catalogue: {:<45} {}",
            c.name,
            if problems.is_empty() { "ok" } else { "FAILED" }
        );
        if !problems.is_empty() {
            failures.push(format!(
                "{}: {} — stderr: {err}",
                c.name,
                problems.join(", ")
            ));
        }
    }
    println!(
        "catalogue: {} cases, {} failed",
        cases.len(),
        failures.len()
    );
    assert!(cases.len() >= 30);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
