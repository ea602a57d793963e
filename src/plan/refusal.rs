//! Why the SCvx trajectory was not used, said in the user's terms: the cause
//! on the first line, the constraints named as the mission knows them (a
//! keep-out by its cluster id and centre, a view by its number, candidate and
//! position, angles in degrees, metres, m/s), then the mission settings that
//! would help, with their current values.
//!
//! The optimiser and the verification name constraints by their internal
//! rows (`keep_out[3] (node 40)`, `view_look[2] (node 31)`, `line_of_sight`,
//! value c₁ = cos ψ_max − cos ψ, angles in radians); [`Refusal`] maps them
//! after the fact with the scene, the problem and the trajectory.

use std::fmt;

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::mission::Mission;
use crate::scene::keepout::KeepOut;
use crate::traj::{Trajectory, TrajectoryError, TrajectoryProblem, Violation};

/// What stopped the SCvx plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RefusalKind {
    /// SCvx stopped at `max_iterations` without meeting its convergence test.
    NotConverged,
    /// SCvx converged but the plan breaks a constraint between its nodes.
    Verification,
    /// The convex solver failed on a subproblem.
    Solver,
    /// No take-off point clear of the keep-outs was found.
    NoStart,
    /// A requirement no trajectory can meet, found before optimising.
    Unreachable,
}

/// A mission setting that would help, with its current value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingHint {
    /// `[section] key` as in the mission file (or a command-line option).
    pub setting: String,
    /// Its current value, in the mission's units.
    pub current: String,
    /// Which way to change it, and why.
    pub hint: String,
}

/// A refusal of the SCvx plan: cause, constraints, settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Refusal {
    /// What stopped the plan.
    pub kind: RefusalKind,
    /// One line, in user terms.
    pub cause: String,
    /// The constraints involved, in user terms (worst first).
    pub constraints: Vec<String>,
    /// Settings that would help.
    pub settings: Vec<SettingHint>,
    /// Why the waypoint fallback was not offered instead (None while it
    /// has not been tried, or when it was offered).
    pub fallback: Option<String>,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.cause)?;
        for c in &self.constraints {
            write!(f, "\n  - {c}")?;
        }
        if !self.settings.is_empty() {
            write!(f, "\n  mission settings that would help (current values):")?;
            for s in &self.settings {
                write!(f, "\n    {} = {}  ({})", s.setting, s.current, s.hint)?;
            }
        }
        if let Some(why) = &self.fallback {
            write!(f, "\n  no waypoint fallback: {why}")?;
        }
        Ok(())
    }
}

/// A number as a mission file would carry it (up to 4 decimals, no trailing zeros).
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() {
        "0".into()
    } else {
        s.to_string()
    }
}

fn xyz(p: &Point3<f64>) -> String {
    format!("({:.1}, {:.1}, {:.1}) m", p.x, p.y, p.z)
}

/// What a refusal is built from: the mission, the scene's keep-outs (in the
/// problem's order), the problem and the chosen views.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    /// The mission (current setting values).
    pub mission: &'a Mission,
    /// The scene's keep-out zones, in the order of `problem.keep_outs`.
    pub keep_outs: &'a [KeepOut],
    /// Candidate id of each selected view (view i = `selected[i]`).
    pub selected: &'a [usize],
    /// Nodes per waypoint (`plan --nodes-per-view`).
    pub nodes_per_view: usize,
}

impl Context<'_> {
    fn hint(&self, setting: &str, current: impl Into<String>, hint: &str) -> SettingHint {
        SettingHint {
            setting: setting.into(),
            current: current.into(),
            hint: hint.into(),
        }
    }

    /// A keep-out zone in user terms.
    pub fn keep_out(&self, i: usize) -> String {
        match self.keep_outs.get(i) {
            Some(k) => format!(
                "the keep-out of cluster {} ({}) centred at {}",
                k.cluster_id,
                format!("{:?}", k.kind).to_lowercase(),
                xyz(&Point3::from(k.ellipsoid.centre_m))
            ),
            None => format!("keep-out zone {i}"),
        }
    }

    /// A waypoint of the problem (a view, or a detour past the views) in user terms.
    pub fn waypoint(&self, p: &TrajectoryProblem, v: usize) -> String {
        let at = p
            .views
            .get(v)
            .map(|w| xyz(&w.position_m))
            .unwrap_or_default();
        match self.selected.get(v) {
            Some(c) => format!("view {v} (candidate {c}) at {at}"),
            None => format!(
                "detour waypoint {} (around a keep-out) at {at}",
                v - self.selected.len()
            ),
        }
    }

    fn nodes_hint(&self, p: &TrajectoryProblem, more: bool) -> [SettingHint; 2] {
        let tr = &self.mission.trajectory;
        let way = if more {
            "more"
        } else {
            "a different number of"
        };
        [
            self.hint(
                "[trajectory] nodes",
                tr.nodes.to_string(),
                &format!(
                    "N = {} was used = max(nodes, {} per waypoint · {} waypoints + 2); {way} nodes",
                    p.nodes,
                    self.nodes_per_view,
                    p.views.len()
                ),
            ),
            self.hint(
                "scanplan plan --nodes-per-view",
                self.nodes_per_view.to_string(),
                &format!("{way} nodes per waypoint"),
            ),
        ]
    }

    fn iterations_hint(&self) -> SettingHint {
        self.hint(
            "[trajectory] max_iterations",
            self.mission.trajectory.max_iterations.to_string(),
            "more SCvx iterations",
        )
    }

    /// Settings for a constraint (base name as the verification and the
    /// optimiser give it: `view_look`, `keep_out`, `speed`, …), by group.
    fn settings_for(&self, p: &TrajectoryProblem, base: &str) -> Vec<SettingHint> {
        match base {
            "view_look" | "view_position" | "keep_out" | "line_of_sight" => {
                self.view_settings(base)
            }
            "speed" | "climb_rate" | "descent_rate" | "slow_zone_speed" | "slow_zone" => {
                self.speed_settings(base)
            }
            "rate" | "tilt" | "altitude" | "altitude_max" => {
                self.attitude_and_altitude_settings(base)
            }
            "gimbal_pitch_max" | "gimbal_pitch_min" | "gimbal_rate" => self.gimbal_settings(base),
            "thrust_max" | "thrust_min" | "torque" | "thrust_rate" => self.control_settings(base),
            "defect_position" | "defect_attitude" | "ctcs" => self.convergence_settings(p, base),
            _ => Vec::new(),
        }
    }

    /// Settings for the view and scene constraints: `view_look`, `view_position`,
    /// `keep_out`, `line_of_sight`.
    fn view_settings(&self, base: &str) -> Vec<SettingHint> {
        let m = self.mission;
        let tr = &self.mission.trajectory;
        let tol = &self.mission.trajectory.tolerances;
        match base {
            "view_look" => vec![
                self.hint(
                    "[trajectory] view_look_deg",
                    num(tr.view_look_deg),
                    "larger: the camera may be further off a view's look-at at its node",
                ),
                self.hint(
                    "[trajectory.tolerances] view_look_deg",
                    num(tol.view_look_deg),
                    "larger: more excess allowed when verifying",
                ),
            ],
            "view_position" => vec![
                self.hint(
                    "[trajectory] view_tolerance_m",
                    num(tr.view_tolerance_m),
                    "larger: a view node may be further from its view",
                ),
                self.hint(
                    "[trajectory.tolerances] view_position_m",
                    num(tol.view_position_m),
                    "larger: more excess allowed when verifying",
                ),
            ],
            "keep_out" => vec![
                self.hint(
                    "[scene.keep_out] margin_m",
                    num(m.scene.keep_out.margin_m),
                    "smaller: thinner keep-out zones leave more room between them",
                ),
                self.hint(
                    "[trajectory.tolerances] keep_out_m",
                    num(tol.keep_out_m),
                    "larger: more depth inside the (already inflated) ellipsoid allowed when verifying",
                ),
                self.hint(
                    "[geofence] min_keep_out_clearance_m",
                    num(m.geofence.min_keep_out_clearance_m),
                    "the safety gate's least distance to a keep-out hull (the fallback must keep it)",
                ),
            ],
            "line_of_sight" => vec![
                self.hint(
                    "[trajectory] los_max_deg",
                    num(tr.los_max_deg),
                    "larger: the camera may look further from the target between views",
                ),
                self.hint(
                    "[trajectory.tolerances] line_of_sight",
                    num(tol.line_of_sight),
                    "larger: more excess of c₁ = cos(los_max) − cos(angle) allowed when verifying",
                ),
            ],
            _ => Vec::new(),
        }
    }

    /// Settings for the speed constraints: `speed`, `climb_rate`,
    /// `descent_rate`, `slow_zone_speed` / `slow_zone`.
    fn speed_settings(&self, base: &str) -> Vec<SettingHint> {
        let tr = &self.mission.trajectory;
        let tol = &self.mission.trajectory.tolerances;
        let v = &self.mission.vehicle;
        let opt = |x: Option<f64>| x.map_or_else(|| "not set (speed limit only)".into(), num);
        match base {
            "speed" => vec![
                self.hint(
                    "[vehicle] max_speed_m_s",
                    num(v.max_speed_m_s),
                    "the speed limit",
                ),
                self.hint(
                    "[trajectory.tolerances] speed_m_s",
                    num(tol.speed_m_s),
                    "more excess allowed when verifying",
                ),
            ],
            "climb_rate" => vec![
                self.hint(
                    "[vehicle] max_climb_m_s",
                    opt(v.max_climb_m_s),
                    "the climb limit",
                ),
                self.hint(
                    "[trajectory.tolerances] speed_m_s",
                    num(tol.speed_m_s),
                    "more excess allowed when verifying",
                ),
            ],
            "descent_rate" => vec![
                self.hint(
                    "[vehicle] max_descent_m_s",
                    opt(v.max_descent_m_s),
                    "the descent limit",
                ),
                self.hint(
                    "[trajectory.tolerances] speed_m_s",
                    num(tol.speed_m_s),
                    "more excess allowed when verifying",
                ),
            ],
            "slow_zone_speed" | "slow_zone" => vec![
                self.hint(
                    "[trajectory] slow_zone_speed_m_s",
                    num(tr.slow_zone_speed_m_s),
                    "larger: faster near the views",
                ),
                self.hint(
                    "[trajectory] slow_zone_radius_m",
                    num(tr.slow_zone_radius_m),
                    "smaller: shorter slow zones",
                ),
            ],
            _ => Vec::new(),
        }
    }

    /// Settings for the gimbal's constraints: `gimbal_pitch_max`,
    /// `gimbal_pitch_min`, `gimbal_rate`.
    fn gimbal_settings(&self, base: &str) -> Vec<SettingHint> {
        let v = &self.mission.vehicle;
        let mount = self.hint(
            "[vehicle] camera_mount",
            format!("\"{}\"", v.camera_mount.as_str()),
            "how the camera is carried (\"gimbal\" or \"body\")",
        );
        let limit = match base {
            "gimbal_pitch_max" => self.hint(
                "[vehicle] gimbal_pitch_max_deg",
                num(v.gimbal_pitch_max_deg),
                "the gimbal's highest pitch",
            ),
            "gimbal_pitch_min" => self.hint(
                "[vehicle] gimbal_pitch_min_deg",
                num(v.gimbal_pitch_min_deg),
                "the gimbal's lowest pitch",
            ),
            _ => self.hint(
                "[vehicle] gimbal_rate_deg_s",
                num(v.gimbal_rate_deg_s),
                "the gimbal's pitch-rate limit",
            ),
        };
        vec![limit, mount]
    }

    /// Settings for the body-rate, tilt and altitude constraints: `rate`,
    /// `tilt`, `altitude`, `altitude_max`.
    fn attitude_and_altitude_settings(&self, base: &str) -> Vec<SettingHint> {
        let tr = &self.mission.trajectory;
        let tol = &self.mission.trajectory.tolerances;
        let v = &self.mission.vehicle;
        match base {
            "rate" => vec![
                self.hint(
                    "[vehicle] max_rate_deg_s",
                    num(v.max_rate_deg_s),
                    "the body-rate limit",
                ),
                self.hint(
                    "[trajectory.tolerances] rate_deg_s",
                    num(tol.rate_deg_s),
                    "more excess allowed when verifying",
                ),
            ],
            "tilt" => vec![
                self.hint(
                    "[vehicle] max_tilt_deg",
                    num(v.max_tilt_deg),
                    "the tilt limit",
                ),
                self.hint(
                    "[trajectory.tolerances] tilt_deg",
                    num(tol.tilt_deg),
                    "more excess allowed when verifying",
                ),
            ],
            "altitude" => vec![
                self.hint(
                    "[trajectory] min_altitude_m",
                    num(tr.min_altitude_m),
                    "the lowest altitude (ENU z of the mission frame)",
                ),
                self.hint(
                    "[trajectory.tolerances] altitude_m",
                    num(tol.altitude_m),
                    "more excess allowed when verifying",
                ),
            ],
            "altitude_max" => vec![self.hint(
                "[vehicle] max_alt_m",
                num(v.max_alt_m),
                "the highest altitude (ENU z of the mission frame)",
            )],
            _ => Vec::new(),
        }
    }

    /// Settings for the thrust and torque constraints: `thrust_max`,
    /// `thrust_min`, `torque`, `thrust_rate`.
    fn control_settings(&self, base: &str) -> Vec<SettingHint> {
        let tol = &self.mission.trajectory.tolerances;
        let v = &self.mission.vehicle;
        match base {
            "thrust_max" | "thrust_min" | "torque" | "thrust_rate" => {
                let (key, val) = match base {
                    "thrust_max" => ("[vehicle] thrust_max_n", v.thrust_max_n),
                    "thrust_min" => ("[vehicle] thrust_min_n", v.thrust_min_n),
                    "torque" => ("[vehicle] max_torque_nm", v.max_torque_nm),
                    _ => ("[vehicle] max_thrust_rate_n_s", v.max_thrust_rate_n_s),
                };
                vec![
                    self.hint(key, num(val), "the vehicle's limit"),
                    self.hint(
                        "[trajectory.tolerances] control_rel",
                        num(tol.control_rel),
                        "more relative excess allowed when verifying",
                    ),
                ]
            }
            _ => Vec::new(),
        }
    }

    /// Settings for the constraints the optimiser meets by converging:
    /// `defect_position`, `defect_attitude`, `ctcs`.
    fn convergence_settings(&self, p: &TrajectoryProblem, base: &str) -> Vec<SettingHint> {
        let tr = &self.mission.trajectory;
        let tol = &self.mission.trajectory.tolerances;
        match base {
            "defect_position" | "defect_attitude" => {
                let mut s = vec![self.iterations_hint()];
                s.extend(self.nodes_hint(p, true));
                s.push(if base == "defect_position" {
                    self.hint(
                        "[trajectory.tolerances] defect_m",
                        num(tol.defect_m),
                        "more position jump allowed at a node when verifying",
                    )
                } else {
                    self.hint(
                        "[trajectory.tolerances] defect_attitude",
                        num(tol.defect_attitude),
                        "more attitude jump allowed at a node when verifying",
                    )
                });
                s
            }
            "ctcs" => {
                let mut s = self.nodes_hint(p, true).to_vec();
                s.push(self.hint(
                    "[trajectory] segment_time_max_s",
                    num(tr.segment_time_max_s),
                    "smaller: shorter segments between nodes",
                ));
                s
            }
            _ => Vec::new(),
        }
    }

    /// A constraint of the verification report in user terms.
    pub fn violation(&self, p: &TrajectoryProblem, t: &Trajectory, v: &Violation) -> String {
        let (base, index) = split_name(&v.constraint);
        let near = node_near(t, v.t_s)
            .map(|k| {
                let x = &t.states[k];
                format!(
                    " at t = {:.1} s near {}",
                    v.t_s,
                    xyz(&Point3::new(x[0], x[1], x[2]))
                )
            })
            .unwrap_or_else(|| format!(" at t = {:.1} s", v.t_s));
        let tol = v.tolerance;
        match base {
            "keep_out" => {
                let i = index.unwrap_or(0);
                let a_min = self
                    .keep_outs
                    .get(i)
                    .map(|k| k.ellipsoid.semi_axes_m.iter().copied().fold(f64::INFINITY, f64::min))
                    .unwrap_or(1.0);
                format!(
                    "the path enters {} ≈ {:.2} m deep{near} (bounding ellipsoid, margin included; allowed {:.2} m)",
                    self.keep_out(i),
                    0.5 * v.value * a_min,
                    0.5 * tol * a_min
                )
            }
            "line_of_sight" => {
                let c = p.los.psi_max_rad.cos();
                let psi = (c - v.value).clamp(-1.0, 1.0).acos().to_degrees();
                format!(
                    "the camera looks {psi:.1}° away from the target{near}, limit {}° ([trajectory] los_max_deg)",
                    num(p.los.psi_max_rad.to_degrees())
                )
            }
            "view_look" | "view_position" => {
                let w = view_at(t, v.t_s)
                    .map(|vi| self.waypoint(p, vi))
                    .unwrap_or_else(|| format!("a view at t = {:.1} s", v.t_s));
                if base == "view_look" {
                    format!(
                        "{w}: the camera is {:.1}° off its look-at, limit {}° (+{}° tolerance)",
                        v.value.to_degrees(),
                        num(v.limit.to_degrees()),
                        num(tol.to_degrees())
                    )
                } else {
                    format!(
                        "{w} is reached {:.2} m away, limit {} m (+{} m tolerance)",
                        v.value,
                        num(v.limit),
                        num(tol)
                    )
                }
            }
            "speed" | "climb_rate" | "descent_rate" | "slow_zone_speed" => format!(
                "{} {:.2} m/s{near}, limit {} m/s",
                base.replace('_', " "),
                v.value,
                num(v.limit)
            ),
            "rate" => format!(
                "body rate {:.1}°/s{near}, limit {}°/s",
                v.value.to_degrees(),
                num(v.limit.to_degrees())
            ),
            "tilt" => format!(
                "tilt {:.1}°{near}, limit {}°",
                v.value.to_degrees(),
                num(v.limit.to_degrees())
            ),
            "altitude" => format!(
                "altitude z = {:.2} m{near}, below the lowest altitude {} m",
                p.min_altitude_m - v.value,
                num(p.min_altitude_m)
            ),
            "altitude_max" => format!(
                "altitude z = {:.2} m{near}, above the highest altitude {} m",
                p.max_altitude_m + v.value,
                num(p.max_altitude_m)
            ),
            "thrust_max" => format!(
                "thrust {:.2} N{near}, limit {} N",
                v.value,
                num(v.limit)
            ),
            "thrust_min" => format!(
                "thrust {:.2} N{near}, least {} N",
                -v.value,
                num(-v.limit)
            ),
            "torque" => format!(
                "torque {:.3} N·m{near}, limit {} N·m",
                v.value,
                num(v.limit)
            ),
            "thrust_rate" => format!(
                "thrust rate {:.1} N/s{near}, limit {} N/s",
                v.value,
                num(v.limit)
            ),
            "defect_position" => format!(
                "the trajectory is not dynamically consistent: the flight from one node misses the next by {:.2} m{near} (allowed {} m)",
                v.value,
                num(tol)
            ),
            "defect_attitude" => format!(
                "the trajectory is not dynamically consistent: the attitude jumps by {:.3} (quaternion){near} (allowed {})",
                v.value,
                num(tol)
            ),
            _ => format!(
                "{} = {:.4}{near}, limit {:.4}",
                v.constraint, v.value, v.limit
            ),
        }
    }

    /// An optimiser buffer name (`keep_out[3] (node 40)`, `view_look[2]
    /// (node 31)`, `ctcs (segment 5)`, …) in user terms.
    pub fn buffer(&self, p: &TrajectoryProblem, t: &Trajectory, name: &str) -> String {
        let (base, index) = split_name(name);
        let node = bracket_after(name, "(node ");
        let at = |k: usize| {
            t.states.get(k).map_or(String::new(), |x| {
                format!(
                    " at node {k} (t = {:.1} s, {})",
                    t.node_times_s.get(k).copied().unwrap_or(f64::NAN),
                    xyz(&Point3::new(x[0], x[1], x[2]))
                )
            })
        };
        match base {
            "keep_out" => format!(
                "{}{}",
                self.keep_out(index.unwrap_or(0)),
                node.map(at).unwrap_or_default()
            ),
            "view_look" => format!(
                "the camera angle at {} (limit {}°)",
                self.waypoint(p, index.unwrap_or(0)),
                num(p.los.view_psi_rad.to_degrees())
            ),
            "line_of_sight" => format!(
                "the line of sight to the target (limit {}°){}",
                num(p.los.psi_max_rad.to_degrees()),
                node.map(at).unwrap_or_default()
            ),
            "slow_zone" => format!(
                "the slow-zone speed limit {} m/s{}",
                num(p.los.slow_speed_m_s),
                node.map(at).unwrap_or_default()
            ),
            "ctcs" => {
                let k = bracket_after(name, "(segment ").unwrap_or(0);
                format!(
                    "a path constraint between nodes (keep-out, line of sight, speed, rate, tilt or altitude) on segment {k}{}",
                    at(k)
                )
            }
            _ => name.to_string(),
        }
    }

    /// SCvx stopped at `max_iterations` (the trajectory's `not_converged` is set).
    pub fn not_converged(
        &self,
        p: &TrajectoryProblem,
        t: &Trajectory,
        nc: &crate::traj::scvx::NotConverged,
    ) -> Refusal {
        let nu = t.history.last().map_or(f64::NAN, |h| h.virtual_l1);
        let head = format!(
            "SCvx did not converge: virtual control ν = {} after {} iterations at N = {} nodes",
            sci(nu),
            nc.iterations,
            p.nodes
        );
        let (cause, base) = match nc.constraint.as_str() {
            "virtual_control" => (
                format!("{head} (tolerance {})", sci(nc.tolerance)),
                "virtual_control",
            ),
            "trust_region_step" => (
                format!(
                    "{head}; the step is still {} (tolerance {})",
                    sci(nc.value),
                    sci(nc.tolerance)
                ),
                "trust_region_step",
            ),
            name => (
                format!(
                    "{head}; {} still needs slack {} (tolerance {})",
                    self.buffer(p, t, name),
                    sci(nc.value),
                    sci(nc.tolerance)
                ),
                split_name(name).0,
            ),
        };
        let mut settings = vec![self.iterations_hint()];
        settings.extend(self.nodes_hint(p, true));
        for s in self.settings_for(p, base) {
            if !settings.iter().any(|x| x.setting == s.setting) {
                settings.push(s);
            }
        }
        let mut constraints = Vec::new();
        let worst = exceeded(t);
        for v in worst.iter().take(4) {
            constraints.push(format!(
                "the last iterate also fails verification: {}",
                self.violation(p, t, v)
            ));
        }
        Refusal {
            kind: RefusalKind::NotConverged,
            cause,
            constraints,
            settings,
            fallback: None,
        }
    }

    /// SCvx converged but the plan fails the verification between nodes.
    pub fn verification(&self, p: &TrajectoryProblem, t: &Trajectory) -> Refusal {
        let worst = exceeded(t);
        let first = worst
            .first()
            .map(|v| self.violation(p, t, v))
            .unwrap_or_default();
        let mut settings = Vec::new();
        for v in &worst {
            for s in self.settings_for(p, split_name(&v.constraint).0) {
                if !settings
                    .iter()
                    .any(|x: &SettingHint| x.setting == s.setting)
                {
                    settings.push(s);
                }
            }
        }
        Refusal {
            kind: RefusalKind::Verification,
            cause: format!(
                "the SCvx plan fails verification at 100 Hz: {first}{}",
                match worst.len() {
                    0 | 1 => String::new(),
                    n => format!(" ({} other constraint(s) also exceeded)", n - 1),
                }
            ),
            constraints: worst
                .iter()
                .skip(1)
                .take(5)
                .map(|v| self.violation(p, t, v))
                .collect(),
            settings,
            fallback: None,
        }
    }

    /// The trajectory stage's error (solver failure, a requirement found
    /// unreachable before optimising).
    pub fn trajectory_error(&self, p: &TrajectoryProblem, e: &TrajectoryError) -> Refusal {
        let tr = &self.mission.trajectory;
        match e {
            TrajectoryError::Solver { iteration, status } => {
                let mut constraints = Vec::new();
                if let Some((a, b, d)) = closest_waypoints(p) {
                    if d < 2.0 * tr.view_tolerance_m {
                        constraints.push(format!(
                            "{} and {} are {d:.2} m apart: nearly one pose, on different nodes",
                            self.waypoint(p, a),
                            self.waypoint(p, b)
                        ));
                    }
                }
                let mut settings = self.nodes_hint(p, false).to_vec();
                settings.push(self.hint(
                    "[trajectory] segment_time_min_s",
                    num(tr.segment_time_min_s),
                    "smaller: segments between close waypoints may be shorter",
                ));
                settings.push(self.iterations_hint());
                Refusal {
                    kind: RefusalKind::Solver,
                    cause: format!(
                        "the convex solver failed at SCvx iteration {iteration} ({status}) at N = {} nodes, {} views + {} detours",
                        p.nodes,
                        self.selected.len(),
                        p.views.len().saturating_sub(self.selected.len())
                    ),
                    constraints,
                    settings,
                    fallback: None,
                }
            }
            TrajectoryError::Unreachable { requirement, detail } => Refusal {
                kind: RefusalKind::Unreachable,
                cause: format!("the trajectory cannot be planned: {requirement}: {detail}"),
                constraints: Vec::new(),
                settings: self.requirement_settings(p, requirement),
                fallback: None,
            },
            TrajectoryError::Infeasible {
                constraint,
                t_s,
                value,
                limit,
            } => Refusal {
                kind: RefusalKind::Unreachable,
                cause: match split_name(constraint) {
                    // `keep_out[i] (name) contains view 3`: a waypoint inside a zone
                    ("keep_out", Some(i)) => format!(
                        "the trajectory cannot be planned: {} contains {} ({} m from its centre, semi-axes up to {} m)",
                        self.keep_out(i),
                        constraint.rsplit("contains ").next().unwrap_or("a waypoint"),
                        num(*value),
                        num(*limit)
                    ),
                    _ => format!(
                        "the trajectory cannot be planned: {constraint} is {} against a limit of {} (t = {t_s:.1} s)",
                        num(*value),
                        num(*limit)
                    ),
                },
                constraints: Vec::new(),
                settings: self.requirement_settings(p, constraint),
                fallback: None,
            },
            TrajectoryError::NotConverged {
                constraint,
                value,
                tolerance,
                iterations,
            } => Refusal {
                kind: RefusalKind::NotConverged,
                cause: format!(
                    "SCvx did not converge after {iterations} iterations at N = {} nodes: {constraint} is {}, tolerance {}",
                    p.nodes,
                    sci(*value),
                    sci(*tolerance)
                ),
                constraints: Vec::new(),
                settings: {
                    let mut s = vec![self.iterations_hint()];
                    s.extend(self.nodes_hint(p, true));
                    s
                },
                fallback: None,
            },
            TrajectoryError::Guess(why) => Refusal {
                kind: RefusalKind::Solver,
                cause: format!(
                    "no first guess could be built through the {} views + detours at N = {} nodes: {why}",
                    p.views.len(),
                    p.nodes
                ),
                constraints: Vec::new(),
                settings: self.nodes_hint(p, true).to_vec(),
                fallback: None,
            },
            TrajectoryError::Invalid { field, problem } => Refusal {
                kind: RefusalKind::Unreachable,
                cause: format!("the trajectory problem is malformed: {field} {problem}"),
                constraints: Vec::new(),
                settings: Vec::new(),
                fallback: None,
            },
        }
    }

    fn requirement_settings(&self, p: &TrajectoryProblem, requirement: &str) -> Vec<SettingHint> {
        let tr = &self.mission.trajectory;
        let r = requirement.to_lowercase();
        let mut s = Vec::new();
        if r.contains("segment") || r.contains("time") {
            s.push(self.hint(
                "[trajectory] segment_time_max_s",
                num(tr.segment_time_max_s),
                "larger: longer segments between nodes",
            ));
            s.extend(self.nodes_hint(p, true));
        }
        if r.contains("altitude") {
            s.push(self.hint(
                "[trajectory] min_altitude_m",
                num(tr.min_altitude_m),
                "the lowest altitude (ENU z of the mission frame)",
            ));
            s.push(self.hint(
                "[vehicle] max_alt_m",
                num(self.mission.vehicle.max_alt_m),
                "the highest altitude",
            ));
        }
        if r.contains("keep") {
            s.extend(self.settings_for(p, "keep_out"));
        }
        if r.contains("start") || r.contains("end") {
            s.push(
                self.hint(
                    "[trajectory] start_m",
                    tr.start_m
                        .map_or_else(|| "not set (chosen by plan)".into(), |q| format!("{q:?}")),
                    "a take-off point clear of the keep-outs, ENU m",
                ),
            );
        }
        if s.is_empty() {
            s.extend(self.nodes_hint(p, true));
        }
        s
    }

    /// No take-off point was found.
    pub fn no_start(&self, keep_outs: usize, radius_m: f64) -> Refusal {
        let m = self.mission;
        Refusal {
            kind: RefusalKind::NoStart,
            cause: format!(
                "no take-off point found: every point tried on rings up to {radius_m:.1} m from the target is inside one of the {keep_outs} keep-out zones (inflated by 20 %)"
            ),
            constraints: self
                .keep_outs
                .iter()
                .enumerate()
                .take(5)
                .map(|(i, _)| self.keep_out(i))
                .collect(),
            settings: vec![
                self.hint(
                    "[trajectory] start_m",
                    m.trajectory
                        .start_m
                        .map_or_else(|| "not set (chosen by plan)".into(), |q| format!("{q:?}")),
                    "give a take-off point clear of the keep-outs, ENU m",
                ),
                self.hint(
                    "[scene.keep_out] margin_m",
                    num(m.scene.keep_out.margin_m),
                    "smaller: thinner keep-out zones",
                ),
            ],
            fallback: None,
        }
    }
}

fn sci(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-2..1e3).contains(&x.abs()) {
        format!("{x:.2e}")
    } else {
        format!("{x:.3}")
    }
}

/// The constraints beyond their tolerance, worst (excess / tolerance) first.
pub fn exceeded(t: &Trajectory) -> Vec<Violation> {
    let mut v: Vec<Violation> = t
        .report
        .constraints
        .iter()
        .filter(|v| v.excess() > v.tolerance)
        .cloned()
        .collect();
    v.sort_by(|a, b| (b.excess() / b.tolerance).total_cmp(&(a.excess() / a.tolerance)));
    v
}

/// `keep_out[3] (node 40)` → ("keep_out", Some(3)); `ctcs (segment 5)` → ("ctcs", None).
fn split_name(name: &str) -> (&str, Option<usize>) {
    let head = name.split(' ').next().unwrap_or(name);
    match head.split_once('[') {
        Some((base, rest)) => (base, rest.trim_end_matches(']').parse().ok()),
        None => (head, None),
    }
}

/// The number after `prefix` up to `)`: `(node 40)` → 40.
fn bracket_after(name: &str, prefix: &str) -> Option<usize> {
    let (_, rest) = name.split_once(prefix)?;
    rest.split(')').next()?.trim().parse().ok()
}

/// The node nearest in time to `t_s`.
fn node_near(t: &Trajectory, t_s: f64) -> Option<usize> {
    (0..t.node_times_s.len().min(t.states.len())).min_by(|&a, &b| {
        (t.node_times_s[a] - t_s)
            .abs()
            .total_cmp(&(t.node_times_s[b] - t_s).abs())
    })
}

/// The view whose node time is nearest to `t_s`.
fn view_at(t: &Trajectory, t_s: f64) -> Option<usize> {
    t.view_nodes
        .iter()
        .filter(|(k, _)| *k < t.node_times_s.len())
        .min_by(|a, b| {
            (t.node_times_s[a.0] - t_s)
                .abs()
                .total_cmp(&(t.node_times_s[b.0] - t_s).abs())
        })
        .map(|&(_, v)| v)
}

/// The two closest waypoints of the problem and their distance.
fn closest_waypoints(p: &TrajectoryProblem) -> Option<(usize, usize, f64)> {
    let mut best: Option<(usize, usize, f64)> = None;
    for (i, a) in p.views.iter().enumerate() {
        for (j, b) in p.views.iter().enumerate().skip(i + 1) {
            let d: Vector3<f64> = b.position_m - a.position_m;
            let d = d.norm();
            if best.is_none_or(|x| d < x.2) {
                best = Some((i, j, d));
            }
        }
    }
    best
}
