//! Refusals that say what to do, and the waypoint fallback (issue 13, items 2
//! and 3): one test per refusal kind — not converged, verification (a view's
//! camera angle, a keep-out), convex solver failure, unreachable requirement,
//! no take-off point, a fallback that fails the safety gate — each asserting
//! the message names the cause, the constraint in user terms and the setting
//! to change; the fallback written with exit code 4 (and refused by
//! `--strict`); the verification tolerances as mission settings.

use std::path::Path;
use std::sync::OnceLock;

use scanplan::mission::{Mission, TolerancesSection};
use scanplan::plan::refusal::{Context, Refusal, RefusalKind};
use scanplan::scene::pipeline::Scene;
use scanplan::traj::scvx::NotConverged;
use scanplan::traj::{Tolerances, TrajectoryError};

use crate::common::{builtin_toml_with, export_rebuilds_the_mission, plan_cli, scanplan};

/// The first line of the `error: ` message.
fn first_error_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find_map(|l| l.strip_prefix("error: "))
        .unwrap_or_else(|| panic!("no error line in {stderr}"))
}

/// Asserts that `text` contains `needle`; the whole text is the message otherwise.
#[track_caller]
fn says(text: &str, needle: &str) {
    assert!(text.contains(needle), "{needle:?} not in:\n{text}");
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// No internal row names (`keep_out[3]`, `view_look[2]`, `(node 40)`, radians) in a message.
fn assert_user_terms(msg: &str) {
    for internal in ["keep_out[", "view_look[", "(node ", " rad"] {
        assert!(
            !msg.contains(internal),
            "internal name {internal:?} in:\n{msg}"
        );
    }
}

fn setting<'a>(r: &'a serde_json::Value, key: &str) -> &'a serde_json::Value {
    r["settings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["setting"] == key)
        .unwrap_or_else(|| panic!("no setting {key} in {r}"))
}

const NOT_CONVERGED: &str = "[trajectory]\nmax_iterations = 2";

#[test]
fn not_converged_refusal_says_nu_iterations_nodes_and_the_settings() {
    let dir = tempfile::tempdir().unwrap();
    let (r, _, err) = plan_cli(dir.path(), &builtin_toml_with(NOT_CONVERGED), &["--strict"]);
    assert_eq!(r.status.code(), Some(2), "{err}");
    let first = first_error_line(&err);
    assert!(
        first.starts_with("SCvx did not converge: virtual control ν = ")
            && first.contains("after 2 iterations at N = "),
        "{first}"
    );
    says(&err, "[trajectory] max_iterations = 2  (");
    says(&err, "[trajectory] nodes = 30  (N = ");
    says(&err, "scanplan plan --nodes-per-view = 10");
    says(
        &err,
        "no waypoint fallback: --strict: the waypoint fallback is not offered",
    );
    assert_user_terms(&err);
    let out = dir.path().join("out");
    for f in ["trajectory.csv", "plan.json", "mission.plan"] {
        assert!(!out.join(f).exists(), "{f} written by a refusal");
    }
    let j = json(&out.join("plan_refused.json"));
    assert_eq!(j["kind"], "refused");
    assert_eq!(j["refusal"]["kind"], "not_converged");
    assert_eq!(
        setting(&j["refusal"], "[trajectory] max_iterations")["current"],
        "2"
    );
    assert!(first.starts_with(j["refusal"]["cause"].as_str().unwrap()));
    // the SCvx run that was refused, with its iterations
    assert_eq!(j["plan"]["iterations"].as_array().unwrap().len(), 2);
}

/// Without `--strict` the same mission gives the waypoint fallback: checked
/// by the safety gate, labelled in the terminal and plan.json, exit 4, and
/// the exports read it like any plan.
#[test]
fn not_converged_without_strict_writes_the_gate_checked_fallback_with_exit_4() {
    let dir = tempfile::tempdir().unwrap();
    let (r, stdout, err) = plan_cli(dir.path(), &builtin_toml_with(NOT_CONVERGED), &[]);
    assert_eq!(r.status.code(), Some(4), "{err}\n{stdout}");
    assert!(stdout.starts_with("plan: FALLBACK"), "{stdout}");
    says(&stdout, "SCvx did not converge");
    says(&stdout, "safety gate:");
    says(&stdout, "passed");
    says(&err, "warning: using the waypoint FALLBACK");
    let out = dir.path().join("out");
    let j = json(&out.join("plan.json"));
    assert_eq!(j["kind"], "fallback");
    assert_eq!(j["fallback"]["cause"]["kind"], "not_converged");
    let checks = j["fallback"]["safety"]["checks"].as_array().unwrap();
    assert!(
        checks.len() >= 6 && checks.iter().all(|c| c["passed"] == true),
        "{checks:?}"
    );
    assert!(checks.iter().any(|c| c["name"] == "keep_out"));
    // every selected view once, in the flight order, at its planned position
    let n = j["flight"]["views"].as_u64().unwrap() as usize;
    let order = j["view_order"].as_array().unwrap();
    assert_eq!(order.len(), n);
    let mut ids: Vec<u64> = order.iter().map(|v| v["view"].as_u64().unwrap()).collect();
    ids.sort();
    assert_eq!(ids, (0..n as u64).collect::<Vec<_>>());
    assert!(j["flight"]["time_s"].as_f64().unwrap() > 0.0);
    let back = scanplan::traj::csv::read(&out.join("trajectory.csv")).unwrap();
    assert_eq!(back.trajectory.views.len(), n, "a camera event per view");
    assert_eq!(back.nodes, 0, "no SCvx nodes in a fallback's CSV");
    assert!(out.join("mission.plan").is_file());
    export_rebuilds_the_mission(&out, &dir.path().join("export"));
}

/// `dry-run` flies the fallback unchanged (mission builder, gate, emulator) and exits 4.
#[test]
fn dry_run_flies_the_fallback_and_exits_4() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("mission.toml");
    std::fs::write(&m, builtin_toml_with(NOT_CONVERGED)).unwrap();
    let r = scanplan()
        .arg("dry-run")
        .arg(&m)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&r.stdout);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(4), "{err}\n{out}");
    assert!(out.starts_with("plan: FALLBACK"), "{out}");
    assert!(
        out.contains("safety gate: ") && out.contains(": passed"),
        "{out}"
    );
    says(&out, "→ PASS");
    let j = json(&dir.path().join("out/dryrun/dryrun.json"));
    assert_eq!(j["captures"]["captured"], j["captures"]["triggers"], "{j}");
}

#[test]
fn unreachable_refusal_names_the_leg_and_the_segment_time_setting() {
    let dir = tempfile::tempdir().unwrap();
    let text = builtin_toml_with("[trajectory]\nsegment_time_max_s = 0.06");
    let (r, _, err) = plan_cli(dir.path(), &text, &["--strict"]);
    assert_eq!(r.status.code(), Some(2), "{err}");
    let first = first_error_line(&err);
    assert!(
        first.starts_with("the trajectory cannot be planned: ") && first.contains("the leg "),
        "{first}"
    );
    says(&err, "[trajectory] segment_time_max_s = 0.06  (");
    says(&err, "[trajectory] nodes = 30");
    let j = json(&dir.path().join("out/plan_refused.json"));
    assert_eq!(j["refusal"]["kind"], "unreachable");
    assert!(j["plan"].is_null(), "no SCvx run");
    // and without --strict, the fallback (nothing was optimised)
    let (r, stdout, err) = plan_cli(dir.path(), &text, &[]);
    assert_eq!(r.status.code(), Some(4), "{err}");
    assert!(stdout.starts_with("plan: FALLBACK"), "{stdout}");
}

#[test]
fn a_fallback_that_fails_the_safety_gate_is_not_offered() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        builtin_toml_with("[trajectory]\nsegment_time_max_s = 0.06\n\n[geofence]\nmax_agl_m = 1.0");
    let (r, _, err) = plan_cli(dir.path(), &text, &[]);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        first_error_line(&err).starts_with("the trajectory cannot be planned: "),
        "{err}"
    );
    assert!(
        err.contains(
            "no waypoint fallback: the waypoint fallback fails the safety gate: max_agl FAILED"
        ),
        "{err}"
    );
    says(&err, "[geofence] max_agl_m = 1  (");
    let out = dir.path().join("out");
    assert!(!out.join("plan.json").exists());
    let j = json(&out.join("plan_refused.json"));
    assert!(j["refusal"]["fallback"]
        .as_str()
        .unwrap()
        .contains("max_agl"));
}

/// The built-in scene (for the keep-outs' cluster ids and centres).
fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| {
        scanplan::scene::pipeline::process_section(
            &Mission::builtin().scene,
            std::path::Path::new("."),
        )
        .unwrap()
    })
}

fn mission() -> &'static Mission {
    static M: OnceLock<Mission> = OnceLock::new();
    M.get_or_init(Mission::builtin)
}

fn ctx() -> Context<'static> {
    let o = crate::plan::builtin();
    Context {
        mission: mission(),
        keep_outs: &scene().keep_outs,
        selected: &o.views.selected,
        nodes_per_view: 10,
    }
}

fn settings_text(r: &Refusal) -> String {
    r.settings
        .iter()
        .map(|s| format!("{} = {}\n", s.setting, s.current))
        .collect()
}

#[test]
fn verification_refusal_names_the_view_its_angle_in_degrees_and_the_settings() {
    let o = crate::plan::builtin();
    let mut t = o.trajectory.clone().expect("SCvx");
    let (node, view) = *t.view_nodes.iter().find(|(_, v)| *v < 3).unwrap();
    let v = t
        .report
        .constraints
        .iter_mut()
        .find(|c| c.constraint == "view_look")
        .unwrap();
    v.value = 23f64.to_radians();
    v.t_s = t.node_times_s[node];
    let r = ctx().verification(&o.problem, &t);
    assert_eq!(r.kind, RefusalKind::Verification);
    let p = o.problem.views[view].position_m;
    let want = format!(
        "the SCvx plan fails verification at 100 Hz: view {view} (candidate {}) at ({:.1}, {:.1}, {:.1}) m: the camera is 23.0° off its look-at, limit 10°",
        o.views.selected[view], p.x, p.y, p.z
    );
    assert!(r.cause.starts_with(&want), "{}\nwant {want}", r.cause);
    let s = settings_text(&r);
    says(&s, "[trajectory] view_look_deg = 10\n");
    says(&s, "[trajectory.tolerances] view_look_deg = 0.2865\n");
    assert_user_terms(&r.to_string());
}

#[test]
fn keep_out_excess_names_the_cluster_and_its_centre_in_metres() {
    let o = crate::plan::builtin();
    let mut t = o.trajectory.clone().expect("SCvx");
    let i = scene().keep_outs.len() - 1;
    let k = &scene().keep_outs[i];
    let v = t
        .report
        .constraints
        .iter_mut()
        .find(|c| c.constraint == format!("keep_out[{i}]"))
        .unwrap();
    v.value = 0.2;
    let r = ctx().verification(&o.problem, &t);
    let c = k.ellipsoid.centre_m;
    let want = format!(
        "the path enters the keep-out of cluster {} ({}) centred at ({:.1}, {:.1}, {:.1}) m ≈ ",
        k.cluster_id,
        format!("{:?}", k.kind).to_lowercase(),
        c[0],
        c[1],
        c[2]
    );
    assert!(r.cause.contains(&want), "{}\nwant {want}", r.cause);
    assert!(r.cause.contains(" m deep at t = "), "{}", r.cause);
    let s = settings_text(&r);
    for want in [
        "[scene.keep_out] margin_m = 2\n",
        "[trajectory.tolerances] keep_out_m = 0.05\n",
        "[geofence] min_keep_out_clearance_m = 1\n",
    ] {
        assert!(s.contains(want), "{want} not in {s}");
    }
    assert_user_terms(&r.to_string());
}

#[test]
fn not_converged_on_a_buffer_names_the_view_and_the_view_look_setting() {
    let o = crate::plan::builtin();
    let t = o.trajectory.clone().expect("SCvx");
    let nc = NotConverged {
        constraint: "view_look[2] (node 31)".into(),
        value: 0.012,
        tolerance: 1e-5,
        iterations: 40,
    };
    let r = ctx().not_converged(&o.problem, &t, &nc);
    assert_eq!(r.kind, RefusalKind::NotConverged);
    let head = format!(
        "SCvx did not converge: virtual control ν = {:.2e} after 40 iterations at N = {} nodes; the camera angle at view 2 (candidate {}) at (",
        t.history.last().unwrap().virtual_l1,
        o.problem.nodes,
        o.views.selected[2]
    );
    assert!(r.cause.starts_with(&head), "{}\nwant {head}", r.cause);
    assert!(
        r.cause.contains("(limit 10°) still needs slack"),
        "{}",
        r.cause
    );
    let s = settings_text(&r);
    assert!(s.starts_with("[trajectory] max_iterations = 40\n"), "{s}");
    says(&s, "[trajectory] view_look_deg = 10\n");
    // a keep-out buffer: the cluster
    let nc = NotConverged {
        constraint: "keep_out[0] (node 5)".into(),
        ..nc
    };
    let r = ctx().not_converged(&o.problem, &t, &nc);
    let k = &scene().keep_outs[0];
    assert!(
        r.cause
            .contains(&format!("the keep-out of cluster {} (", k.cluster_id))
            && r.cause.contains("at node 5 (t = "),
        "{}",
        r.cause
    );
    assert!(settings_text(&r).contains("[scene.keep_out] margin_m = 2\n"));
    assert_user_terms(&r.to_string());
}

#[test]
fn solver_failure_names_the_iteration_the_status_and_coincident_views() {
    let o = crate::plan::builtin();
    let mut p = o.problem.clone();
    // the case: one pose selected twice
    p.views[1].position_m = p.views[0].position_m;
    let e = TrajectoryError::Solver {
        iteration: 8,
        status: "PrimalInfeasible".into(),
    };
    let r = ctx().trajectory_error(&p, &e);
    assert_eq!(r.kind, RefusalKind::Solver);
    assert!(
        r.cause.starts_with(&format!(
            "the convex solver failed at SCvx iteration 8 (PrimalInfeasible) at N = {} nodes, {} views + ",
            p.nodes,
            o.views.selected.len()
        )),
        "{}",
        r.cause
    );
    let q = p.views[0].position_m;
    let want = format!(
        "view 0 (candidate {}) at ({:.1}, {:.1}, {:.1}) m and view 1 (candidate {}) at ({:.1}, {:.1}, {:.1}) m are 0.00 m apart",
        o.views.selected[0], q.x, q.y, q.z, o.views.selected[1], q.x, q.y, q.z
    );
    assert!(
        r.constraints.iter().any(|c| c.starts_with(&want)),
        "{:?}\nwant {want}",
        r.constraints
    );
    let s = settings_text(&r);
    says(&s, "[trajectory] nodes = 30\n");
    says(&s, "scanplan plan --nodes-per-view = 10\n");
    says(&s, "[trajectory] segment_time_min_s = 0.05\n");
}

#[test]
fn no_start_refusal_names_the_keep_outs_and_start_m() {
    let n = scene().keep_outs.len();
    let r = ctx().no_start(n, 42.0);
    assert_eq!(r.kind, RefusalKind::NoStart);
    assert!(
        r.cause
            .starts_with("no take-off point found: every point tried on rings up to 42.0 m"),
        "{}",
        r.cause
    );
    let k = &scene().keep_outs[0];
    assert!(r.constraints[0].starts_with(&format!("the keep-out of cluster {} (", k.cluster_id)));
    let s = settings_text(&r);
    says(&s, "[trajectory] start_m = not set (chosen by plan)\n");
    says(&s, "[scene.keep_out] margin_m = 2\n");
}

#[test]
fn verification_tolerances_are_mission_settings_with_the_same_defaults() {
    let (d, t) = (
        TolerancesSection::default().tolerances(),
        Tolerances::default(),
    );
    // (field, the mission's default, the code's default) of every tolerance.
    macro_rules! both {
        ($($f:ident),*) => {
            [$((stringify!($f), d.$f, t.$f)),*]
        };
    }
    for (field, a, b) in both!(
        check_dt_s,
        keep_out_m,
        line_of_sight,
        speed_m_s,
        rate_rad_s,
        tilt_rad,
        altitude_m,
        defect_m,
        defect_q,
        view_m,
        view_rad,
        control_rel
    ) {
        assert!((a - b).abs() <= 1e-15 * b.abs(), "{field}: {a} vs {b}");
    }
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("m.toml");
    std::fs::write(
        &m,
        builtin_toml_with("[trajectory.tolerances]\nline_of_sight = 0.002\nview_look_deg = 1.0"),
    )
    .unwrap();
    let s = Mission::from_file(&m).unwrap().trajectory.settings();
    assert_eq!(s.tolerances.line_of_sight, 0.002);
    assert!((s.tolerances.view_rad - 1f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.tolerances.keep_out_m, t.keep_out_m);
    for (text, field) in [
        ("check_dt_s = 0.05", "trajectory.tolerances.check_dt_s"),
        ("keep_out_m = -1.0", "trajectory.tolerances.keep_out_m"),
        ("line_of_sight = 0.0", "trajectory.tolerances.line_of_sight"),
    ] {
        std::fs::write(
            &m,
            builtin_toml_with(&format!("[trajectory.tolerances]\n{text}")),
        )
        .unwrap();
        let e = Mission::from_file(&m).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("m.toml"), "{e}");
    }
    std::fs::write(&m, builtin_toml_with("[trajectory.tolerances]\nlos = 1.0")).unwrap();
    let e = Mission::from_file(&m).unwrap_err().to_string();
    assert!(e.contains("los") && e.contains("line"), "{e}");
}
