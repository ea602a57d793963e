//! The report's 3D view in a real browser: headless Chromium (`chromium` on
//! PATH, or `$SCANPLAN_CHROMIUM`; `.ci/run` installs Debian's) opens the
//! report.html of `scanplan demo` from `file://` with no network, and its
//! WebGL view must draw the scene; without WebGL it must say so on the page.
//! Without a browser these tests print SKIPPED (and fail on CI).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use crate::common::scanplan;

/// The environment variable naming the browser.
const CHROMIUM_ENV: &str = "SCANPLAN_CHROMIUM";

/// The flags every run uses: headless, software WebGL (SwiftShader through
/// ANGLE: no GPU here), nothing fetched, a window the view fits in.
const FLAGS: [&str; 11] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=1200,800",
    "--virtual-time-budget=5000",
];

/// The viewer's clear colour (viewer.js BACKGROUND).
const BACKGROUND: [u8; 3] = [238, 241, 245];

/// The browser, or None after printing SKIPPED (a panic on CI, where
/// `.ci/run` installs it).
fn chromium(test: &str) -> Option<PathBuf> {
    let program = std::env::var_os(CHROMIUM_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("chromium"));
    let runs = Command::new(&program)
        .arg("--version")
        .stdin(Stdio::null())
        .output()
        .is_ok_and(|o| o.status.success());
    if runs {
        return Some(program);
    }
    let why = format!(
        "{} does not run (apt-get install chromium, or set {CHROMIUM_ENV})",
        program.display()
    );
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: {why}; .ci/run installs it"
    );
    eprintln!("\n!! SKIPPED {test}: {why} !!\n");
    None
}

/// `scanplan demo`'s report.html, made once for this module's tests (about
/// half a minute in a debug build).
fn demo_report() -> &'static Path {
    static REPORT: OnceLock<PathBuf> = OnceLock::new();
    REPORT.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report_view");
        let _ = std::fs::remove_dir_all(&dir);
        let out = dir.join("demo");
        let t0 = Instant::now();
        let r = scanplan()
            .args(["demo", "--out"])
            .arg(&out)
            .output()
            .expect("scanplan runs");
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        eprintln!("demo: {:.1} s", t0.elapsed().as_secs_f64());
        let stdout = String::from_utf8_lossy(&r.stdout);
        let report = out.join("report.html");
        assert_eq!(
            stdout.lines().last().map(PathBuf::from),
            Some(report.clone()),
            "the report's path is the last line of stdout:\n{stdout}"
        );
        report
    })
}

/// What the browser made of a page.
struct Rendered {
    /// The DOM after the scripts ran (`--dump-dom`).
    dom: String,
    /// The screenshot of the window.
    shot: image::RgbImage,
}

/// The demo report rendered by headless chromium with the `extra` flags, timed on
/// stderr; `None` when there is no chromium (test `test` then skips).
fn rendered_demo(test: &str, extra: &[&str]) -> Option<Rendered> {
    let browser = chromium(test)?;
    let report = demo_report();
    let t0 = Instant::now();
    let r = render(&browser, report, extra);
    eprintln!("chromium: {:.1} s", t0.elapsed().as_secs_f64());
    Some(r)
}

/// Opens `page` in `browser` (the [`FLAGS`] plus `extra`), taking a
/// screenshot and the DOM in one run.
fn render(browser: &Path, page: &Path, extra: &[&str]) -> Rendered {
    let tmp = tempfile::tempdir().expect("tempdir");
    let shot = tmp.path().join("shot.png");
    let dom = tmp.path().join("dom.html");
    let mut child = Command::new(browser)
        .args(FLAGS)
        .args(extra)
        .arg(format!(
            "--user-data-dir={}",
            tmp.path().join("profile").display()
        ))
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&dom).expect("dom file"))
        .stderr(std::fs::File::create(tmp.path().join("stderr.txt")).expect("stderr file"))
        .spawn()
        .expect("chromium starts");
    let deadline = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("chromium did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let log = std::fs::read_to_string(tmp.path().join("stderr.txt")).unwrap_or_default();
    assert!(status.success(), "chromium: {status}\n{log}");
    let bytes = std::fs::read(&shot).unwrap_or_else(|e| panic!("no screenshot ({e}):\n{log}"));
    Rendered {
        dom: std::fs::read_to_string(&dom).expect("dom"),
        shot: image::load_from_memory(&bytes)
            .expect("the screenshot decodes")
            .to_rgb8(),
    }
}

/// The attribute `name` of the view's `<section id="view3d">` in `dom`.
fn view_attr(dom: &str, name: &str) -> Option<String> {
    let start = dom.find("<section id=\"view3d\"")?;
    let tag = &dom[start..start + dom[start..].find('>')?];
    let key = format!(" {name}=\"");
    let at = tag.find(&key)? + key.len();
    let len = tag[at..].find('"')?;
    Some(
        tag[at..at + len]
            .replace("&quot;", "\"")
            .replace("&amp;", "&"),
    )
}

/// The canvas's rectangle on the page (the viewer's `data-rect`), clipped to
/// the screenshot: (x, y, w, h) in pixels.
fn canvas_rect(r: &Rendered) -> (u32, u32, u32, u32) {
    let rect = view_attr(&r.dom, "data-rect").expect("data-rect");
    let v: Vec<u32> = rect.split(',').map(|x| x.parse().expect(&rect)).collect();
    let (x, y) = (v[0].min(r.shot.width()), v[1].min(r.shot.height()));
    let w = v[2].min(r.shot.width() - x);
    let h = v[3].min(r.shot.height() - y);
    assert!(
        w >= v[2] / 2 && h >= v[3] / 2,
        "less than half the canvas ({rect}) is in the {}×{} window",
        r.shot.width(),
        r.shot.height()
    );
    (x, y, w, h)
}

fn near(p: &image::Rgb<u8>, c: [u8; 3], tol: i32) -> bool {
    p.0.iter()
        .zip(c)
        .all(|(&a, b)| (i32::from(a) - i32::from(b)).abs() <= tol)
}

/// The embedded view data of a report page.
pub fn view_data(html: &str) -> serde_json::Value {
    let open = "<script type=\"application/json\" id=\"view3d-data\">";
    let at = html.find(open).expect("the page embeds the view's data") + open.len();
    let len = html[at..].find("</script>").expect("its script ends");
    serde_json::from_str(&html[at..at + len].replace("<\\/", "</")).expect("the data is JSON")
}

#[test]
fn demo_report_embeds_the_plan_and_the_flight_for_the_view() {
    let report = demo_report();
    let html = std::fs::read_to_string(report).expect("report.html");
    assert!(
        html.len() < 3_000_000,
        "report.html is {} bytes",
        html.len()
    );
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    assert!(html.contains("<table id=\"plan\">") && html.contains("<table id=\"flight\">"));
    let v = view_data(&html);
    let points = v["cloud"]["class"].as_array().expect("classes").len();
    assert!((5_000..=20_000).contains(&points), "{points} cloud points");
    assert_eq!(
        v["cloud"]["xyz_enu_m"].as_array().map(Vec::len),
        Some(3 * points)
    );
    let cells = v["cells"]["radius_m"].as_array().expect("cells").len();
    assert!(cells > 500, "{cells} cells");
    assert!(v["keep_outs"].as_array().is_some_and(|k| k.len() >= 9));
    let layers = v["layers"].as_array().expect("layers");
    assert_eq!(layers.len(), 2, "the plan and the flight");
    let kinds = |l: &serde_json::Value, k: u64| {
        l["image_kind"]
            .as_array()
            .expect("kinds")
            .iter()
            .filter(|x| x.as_u64() == Some(k))
            .count()
    };
    let plan = &layers[0];
    assert!(
        kinds(plan, 0) > 0 && kinds(plan, 1) > 0,
        "views and images in passing"
    );
    let flight = &layers[1];
    assert_eq!(flight["style"], "flown");
    assert_eq!(
        kinds(flight, 2),
        kinds(plan, 0) + kinds(plan, 1),
        "every image captured"
    );
    for l in layers {
        assert_eq!(l["cell_counts"].as_array().map(Vec::len), Some(cells));
        let path = l["path_enu_m"].as_array().expect("path").len();
        assert!(path > 300 && path % 3 == 0, "{path}");
        assert_eq!(l["speed_m_s"].as_array().map(Vec::len), Some(path / 3));
    }
    // Rounded to the centimetre: no long fractions.
    let text = v.to_string();
    assert!(
        !text.contains("0000001") && !text.contains("9999999"),
        "numbers are rounded"
    );
}

#[test]
fn demo_report_draws_its_3d_view_in_headless_chromium() {
    let Some(r) = rendered_demo("demo_report_draws_its_3d_view_in_headless_chromium", &[]) else {
        return;
    };
    let status = view_attr(&r.dom, "data-status");
    assert_eq!(
        status.as_deref(),
        Some("drawn"),
        "error: {:?}",
        view_attr(&r.dom, "data-error")
    );
    let drawn = view_attr(&r.dom, "data-drawn").expect("data-drawn");
    let n: Vec<usize> = drawn
        .split(", ")
        .map(|x| {
            x.split(' ')
                .next()
                .and_then(|n| n.parse().ok())
                .expect(&drawn)
        })
        .collect();
    assert!(
        n[0] >= 5_000 && n[1] > 500 && n[2] > 40 && n[3] > 100,
        "{drawn}"
    );
    let (x, y, w, h) = canvas_rect(&r);
    let area = image::imageops::crop_imm(&r.shot, x, y, w, h).to_image();
    let total = area.pixels().count();
    let drawn_px = area.pixels().filter(|p| !near(p, BACKGROUND, 6)).count();
    let share = drawn_px as f64 / total as f64;
    let mut bins = std::collections::HashMap::new();
    for p in area.pixels() {
        *bins.entry(p.0.map(|c| c >> 4)).or_insert(0usize) += 1;
    }
    let colours = bins.values().filter(|&&c| c >= 30).count();
    eprintln!(
        "{drawn}; canvas {w}×{h}: {:.1} % drawn, {colours} colours",
        100.0 * share
    );
    assert!(
        share > 0.08,
        "only {:.1} % of the canvas is drawn",
        100.0 * share
    );
    assert!(colours >= 40, "only {colours} distinct colours");
    // The layers are there: coverage cells (green, ≥ 3 images), the views'
    // frusta (red), the images in passing (blue), the obstacles (brown).
    for (what, c, least) in [
        ("coverage cells", [26, 152, 80], 2_000),
        ("view frusta", [214, 39, 40], 100),
        ("in-passing frusta", [31, 119, 180], 300),
        ("obstacle points", [150, 110, 70], 1_000),
    ] {
        let k = area.pixels().filter(|p| near(p, c, 30)).count();
        assert!(k >= least, "{what}: {k} pixels near {c:?}");
    }
    assert!(
        !r.dom.contains("3D view unavailable: this"),
        "no error shown"
    );
}

#[test]
fn without_webgl_the_report_says_so_over_the_canvas() {
    let flags = ["--disable-3d-apis", "--disable-webgl"];
    let Some(r) = rendered_demo("without_webgl_the_report_says_so_over_the_canvas", &flags) else {
        return;
    };
    assert_eq!(view_attr(&r.dom, "data-status").as_deref(), Some("error"));
    let error = view_attr(&r.dom, "data-error").expect("data-error");
    assert!(error.contains("WebGL"), "{error}");
    assert!(
        r.dom.contains(&format!("3D view unavailable: {error}")),
        "the reason is on the page"
    );
    // Visible: the message's red border and text are in the canvas area.
    let (x, y, w, h) = canvas_rect(&r);
    let area = image::imageops::crop_imm(&r.shot, x, y, w, h).to_image();
    let red = area.pixels().filter(|p| near(p, [176, 0, 32], 40)).count();
    assert!(red > 1_000, "{red} red pixels");
}
