//! The README is the user's manual, so it is tested like code: its mission file reference must
//! list exactly the keys the mission reader accepts, with the reader's defaults, and its quick
//! tour must run as written.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use scanplan::mission::{Mission, MissionError};

const README: &str = include_str!("../../README.md");

/// The part of the README under the level-2 heading that starts with `title`.
fn section(title: &str) -> &'static str {
    let start = README
        .find(&format!("\n## {title}"))
        .unwrap_or_else(|| panic!("README has no `## {title}` section"));
    let body = &README[start + 1..];
    let end = body[3..].find("\n## ").map_or(body.len(), |i| i + 3);
    &body[..end]
}

/// The field names of the mission table at `path` (e.g. `["scene", "ground"]`), as the reader
/// itself lists them when it meets an unknown key; `None` when `path` is not a table of named
/// fields (a number, a list, a string or an enum).
fn fields_of(path: &[String]) -> Option<Vec<String>> {
    let header = if path.is_empty() {
        String::new()
    } else {
        format!("[{}]\n", path.join("."))
    };
    let text = format!("{header}__probe__ = 1\n");
    let err = Mission::from_toml_str(&text, Path::new("probe.toml"), Path::new("."))
        .expect_err("an unknown key must be refused");
    let MissionError::Parse { message, .. } = err else {
        panic!("probe of {path:?}: not a parse error: {err}");
    };
    let rest = message.split("unknown field `__probe__`").nth(1)?;
    if rest.contains("there are no fields") {
        return Some(Vec::new());
    }
    // The reader quotes the offending line after the list: `(in `__probe__ = 1`)`.
    let rest = rest.split(" (in `").next().unwrap_or(rest);
    let listed = rest.split("expected").nth(1)?;
    Some(
        listed
            .split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect(),
    )
}

/// Every key the mission reader accepts, as (table, key), found by probing the reader.
fn schema_keys() -> BTreeSet<(String, String)> {
    let mut keys = BTreeSet::new();
    let mut tables = vec![Vec::<String>::new()];
    while let Some(table) = tables.pop() {
        let fields = fields_of(&table).expect("a table lists its fields");
        for field in fields {
            let mut sub = table.clone();
            sub.push(field.clone());
            if fields_of(&sub).is_some() {
                tables.push(sub);
            } else {
                keys.insert((table.join("."), field));
            }
        }
    }
    keys
}

/// The README's mission reference: (table, key) → the "default" cell. A table's rows follow a
/// heading that names it in backticks, e.g. ``### `[scene.ground]` ``; the top level is `[]`.
fn readme_reference() -> BTreeMap<(String, String), String> {
    let text = section("Mission file reference");
    let mut table = None::<String>;
    let mut default_column = None::<usize>;
    let mut rows = BTreeMap::new();
    for line in text.lines() {
        if let Some(heading) = line.strip_prefix("### ") {
            table = heading
                .split('`')
                .nth(1)
                .and_then(|t| t.strip_prefix('['))
                .and_then(|t| t.strip_suffix(']'))
                .map(str::to_string);
            default_column = None;
            continue;
        }
        let Some(table) = &table else { continue };
        if !line.starts_with('|') {
            continue;
        }
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if cells.first() == Some(&"key") {
            default_column = cells.iter().position(|c| *c == "default");
            continue;
        }
        let Some(key) = cells
            .first()
            .and_then(|c| c.strip_prefix('`'))
            .and_then(|c| c.strip_suffix('`'))
        else {
            continue;
        };
        let column = default_column
            .unwrap_or_else(|| panic!("README table `[{table}]` has no `default` column"));
        let cell = cells.get(column).copied().unwrap_or("");
        let previous = rows.insert((table.clone(), key.to_string()), cell.to_string());
        assert!(previous.is_none(), "README lists `{table}.{key}` twice");
    }
    rows
}

/// The reader's default of every key that has one (keys without one are absent).
fn schema_defaults() -> BTreeMap<(String, String), toml::Value> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut BTreeMap<(String, String), toml::Value>) {
        for (key, value) in table {
            match value {
                toml::Value::Table(t) => {
                    let sub = if prefix.is_empty() {
                        key.clone()
                    } else {
                        format!("{prefix}.{key}")
                    };
                    walk(&sub, t, out);
                }
                v => {
                    out.insert((prefix.to_string(), key.clone()), v.clone());
                }
            }
        }
    }
    let text = toml::to_string(&Mission::default()).expect("the default mission serialises");
    let table: toml::Table = text.parse().expect("and reads back");
    let mut out = BTreeMap::new();
    walk("", &table, &mut out);
    out
}

/// A README default cell as a TOML value (`` `0.5` `` → 0.5, `` `30` (in metres) `` → 30), if
/// it starts with one.
fn cell_value(cell: &str) -> Option<toml::Value> {
    let inner = cell.strip_prefix('`')?.split('`').next()?;
    let doc: toml::Table = format!("v = {inner}").parse().ok()?;
    doc.get("v").cloned()
}

/// TOML values equal as a user means them: 1 and 1.0 are the same number.
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Array, Float, Integer};
    match (a, b) {
        (Integer(x), Float(y)) | (Float(y), Integer(x)) => {
            (*x as f64 - y).abs() <= 5e-4 * y.abs().max(1e-9)
        }
        // The README rounds to four significant digits (1.146 for 1.1459…).
        (Float(x), Float(y)) => (x - y).abs() <= 5e-4 * x.abs().max(y.abs()),
        (Array(x), Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q))
        }
        _ => a == b,
    }
}

#[test]
fn mission_reference_lists_every_key_the_reader_accepts_with_its_default() {
    let schema = schema_keys();
    assert!(
        schema.len() > 100,
        "probing found only {} keys: {schema:?}",
        schema.len()
    );
    let readme = readme_reference();
    let documented: BTreeSet<_> = readme.keys().cloned().collect();
    let show = |s: &BTreeSet<(String, String)>| {
        s.iter()
            .map(|(t, k)| format!("[{t}] {k}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let missing: BTreeSet<_> = schema.difference(&documented).cloned().collect();
    let unknown: BTreeSet<_> = documented.difference(&schema).cloned().collect();
    assert!(
        missing.is_empty() && unknown.is_empty(),
        "README's mission reference is out of date.\n  not documented: {}\n  documented but not read: {}",
        show(&missing),
        show(&unknown)
    );
    let defaults = schema_defaults();
    let mut wrong = Vec::new();
    for (key, cell) in &readme {
        match (defaults.get(key), cell_value(cell)) {
            (Some(d), Some(v)) if !same_value(d, &v) => {
                wrong.push(format!("[{}] {}: README {cell}, reader {d}", key.0, key.1))
            }
            (Some(d), None) => wrong.push(format!(
                "[{}] {}: README `{cell}` is not a value, reader default {d}",
                key.0, key.1
            )),
            (None, Some(_)) => wrong.push(format!(
                "[{}] {}: README gives a default {cell}, the reader has none",
                key.0, key.1
            )),
            _ => {}
        }
    }
    assert!(
        wrong.is_empty(),
        "README defaults differ from the reader's:\n  {}",
        wrong.join("\n  ")
    );
}

/// The quick tour's files (a ```toml block whose first line is `# NAME`) and its commands
/// (every ```sh block, in order).
fn quick_tour() -> (Vec<(String, String)>, String) {
    let text = section("Quick tour");
    let mut files = Vec::new();
    let mut script = String::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        let Some(lang) = line.trim().strip_prefix("```") else {
            continue;
        };
        let lang = lang.trim().to_string();
        let body: Vec<&str> = lines.by_ref().take_while(|l| l.trim() != "```").collect();
        match lang.as_str() {
            "sh" => {
                script.push_str(&body.join("\n"));
                script.push('\n');
            }
            "toml" => {
                let name = body
                    .first()
                    .and_then(|l| l.strip_prefix("# "))
                    .expect("a tour TOML block starts with `# FILE`");
                files.push((name.trim().to_string(), body.join("\n") + "\n"));
            }
            _ => {}
        }
    }
    (files, script)
}

/// The folder of the built binaries, with `scanplan-sitl` built if it is not there yet.
fn binaries() -> PathBuf {
    let scanplan = PathBuf::from(env!("CARGO_BIN_EXE_scanplan"));
    let dir = scanplan.parent().unwrap().to_path_buf();
    if !dir.join("scanplan-sitl").exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-p", "scanplan-sitl", "--bin", "scanplan-sitl"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("cargo runs");
        assert!(status.success(), "cargo build -p scanplan-sitl failed");
    }
    assert!(
        dir.join("scanplan-sitl").exists(),
        "no scanplan-sitl in {dir:?}"
    );
    dir
}

#[test]
fn quick_tour_runs_as_written() {
    let (files, script) = quick_tour();
    assert!(
        script.contains("scanplan plan") && script.contains("scanplan-sitl"),
        "the tour plans and flies: {script}"
    );
    // A checkout of our own beside a `shared` folder, as the README assumes.
    let root = tempfile::tempdir().unwrap();
    let checkout = root.path().join("scanplan");
    std::fs::create_dir(&checkout).unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::os::unix::fs::symlink(repo.join("missions"), checkout.join("missions")).unwrap();
    std::os::unix::fs::symlink(repo.join("../shared"), root.path().join("shared")).unwrap();
    for (name, body) in &files {
        std::fs::write(checkout.join(name), body).unwrap();
    }
    // The tour's emulator port, moved to a free one so parallel tests cannot collide.
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let script = script.replace("14540", &port.to_string());
    let path = format!(
        "{}:{}",
        binaries().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new("bash")
        .args(["-euo", "pipefail", "-c", &script])
        .current_dir(&checkout)
        .env("PATH", path)
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "the quick tour failed ({}):\n--- script\n{script}\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        out.status
    );
    for (name, _) in &files {
        let stem = name.trim_end_matches(".toml");
        for f in ["plan.json", "trajectory.csv", "mission.plan"] {
            let p = checkout.join("out").join(stem).join(f);
            assert!(p.exists(), "the tour should have written {p:?}\n{stdout}");
        }
    }
}
