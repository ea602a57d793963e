//! The safety gate: the last check before a plan touches a vehicle.
//!
//! [`check`] resamples the trajectory at [`SafetyContext::rate_hz`]
//! (≥ 100 Hz, plus every original sample time) with the same interpolation
//! the setpoint stream uses ([`crate::mavlink_out::setpoints::sample_at`]:
//! cubic Hermite positions, linear velocity / acceleration / yaw rate), and
//! checks at every instant:
//!
//! | check | value | passes when |
//! |---|---|---|
//! | `geofence` | signed horizontal distance to the inclusion boundary (+ inside) | ≥ 0 m |
//! | `max_agl` | z − ground height under the vehicle | ≤ `max_agl_m` |
//! | `min_agl` | z − the highest ground point in the cell under the vehicle (only with a scene's ground) | ≥ 0 m |
//! | `keep_out` | least distance bound to any keep-out hull: max over its faces of nᵢ·p − dᵢ (a lower bound on the distance to a convex polytope, negative inside) | ≥ `min_keep_out_clearance_m` |
//! | `speed` | max(‖v‖, ‖Δp‖/Δt) | ≤ `max_speed_m_s` (1 + tol) |
//! | `tilt` | angle between a + g ẑ and ẑ (the thrust direction a multirotor needs) | ≤ `max_tilt_rad` (1 + tol) |
//! | `thrust` | m ‖a + g ẑ‖ | ≤ `thrust_max_n` (1 + tol) |
//! | `yaw_rate` | max(‖ψ̇‖, ‖Δψ‖/Δt) | ≤ `max_yaw_rate_rad_s` (1 + tol) |
//!
//! Keep-out distances use the half-spaces of [`crate::scene::keepout`]
//! with the zone's margin taken back off, i.e. the distance is to the hull
//! itself; the bounding ellipsoid is coarser (it contains the polytope) and
//! is not what a vehicle must avoid.
//!
//! Ground height: a [`GroundGrid`] of the lowest ground point per cell
//! (empty cells take their nearest filled cell's height, breadth-first);
//! the lowest point makes the `max_agl` check conservative. `min_agl` uses a
//! second grid of the highest ground point per 1 m cell (the grid the
//! baselines of `compare` keep their lowest layer above), so that it is
//! conservative too: a trajectory into a slope, a step or the ground beside
//! the target is refused. Outside the grid the nearest edge cell is used.
//! Without ground points the ground is z = 0, and `min_agl` is not checked.
//!
//! Every check reports its worst value, where (t, position) and the limit;
//! any failure refuses the plan with [`SafetyError::Refused`].

use std::collections::VecDeque;
use std::fmt;

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::mavlink_out::setpoints::sample_at;
use crate::mission::{GeofenceSection, Inclusion, VehicleSection};
use crate::scene::keepout::KeepOut;
use crate::scene::pipeline::Scene;
use crate::traj::SampledTrajectory;

/// Standard gravity, m/s².
const G_M_S2: f64 = 9.80665;

/// A failure of the safety gate.
#[derive(Debug, thiserror::Error)]
pub enum SafetyError {
    /// The plan breaks at least one check.
    #[error("safety gate refused the plan: {}", report.failures_text())]
    Refused {
        /// Every check, failed ones included.
        report: SafetyReport,
    },
    /// The trajectory cannot be checked (too short, non-monotonic times, NaN).
    #[error("safety gate: trajectory {0}")]
    Trajectory(String),
    /// A context value is out of range.
    #[error("safety gate: {field} {problem}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// Cell side of the grid of the highest ground point per cell
/// ([`GroundGrid::top_of_scene`]), metres.
pub const GROUND_TOP_CELL_M: f64 = 1.0;

/// Ground heights on a regular (x, y) grid, local ENU metres.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundGrid {
    /// (x, y) of the lower-left corner of cell (0, 0), metres.
    origin_xy_m: [f64; 2],
    /// Cell side, metres.
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// Row-major (y, x) heights, metres.
    heights_m: Vec<f64>,
}

impl GroundGrid {
    /// Flat ground at height `z_m`.
    pub fn flat(z_m: f64) -> Self {
        Self {
            origin_xy_m: [0.0, 0.0],
            cell_m: 1.0,
            nx: 1,
            ny: 1,
            heights_m: vec![z_m],
        }
    }

    /// The grid of the lowest point per `cell_m` cell; `None` without finite
    /// points. The cell grows when the extent would need more than 4·10⁶ cells.
    pub fn from_points(points_m: &[Point3<f64>], cell_m: f64) -> Option<Self> {
        Self::of_points(points_m, cell_m, f64::min)
    }

    /// The grid of the highest point per `cell_m` cell (empty cells as in
    /// [`Self::from_points`]); `None` without finite points. What a height
    /// *above* the ground is kept from (the lowest point would let a vehicle
    /// fly into a slope or a step within the cell).
    pub fn highest_from_points(points_m: &[Point3<f64>], cell_m: f64) -> Option<Self> {
        Self::of_points(points_m, cell_m, f64::max)
    }

    /// [`Self::highest_from_points`] of a scene's ground points; `None` when
    /// the scene has none.
    pub fn highest_from_scene(scene: &Scene, cell_m: f64) -> Option<Self> {
        Self::highest_from_points(&Self::scene_ground(scene), cell_m)
    }

    /// The top of a scene's ground: its highest point per
    /// [`GROUND_TOP_CELL_M`] cell, what `min_agl` keeps the vehicle above
    /// (and the baselines of `compare` their lowest layer); `None` when the
    /// scene has no ground.
    pub fn top_of_scene(scene: &Scene) -> Option<Self> {
        Self::highest_from_scene(scene, GROUND_TOP_CELL_M)
    }

    fn scene_ground(scene: &Scene) -> Vec<Point3<f64>> {
        scene
            .ground
            .iter()
            .filter_map(|&i| scene.cloud.positions_m.get(i).copied())
            .collect()
    }

    fn of_points(points_m: &[Point3<f64>], cell_m: f64, keep: fn(f64, f64) -> f64) -> Option<Self> {
        let pts: Vec<&Point3<f64>> = points_m
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect();
        let first = pts.first()?;
        let (mut lo, mut hi) = ([first.x, first.y], [first.x, first.y]);
        for p in &pts {
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        let mut cell = cell_m.max(1e-3);
        let cells = |c: f64| {
            (
                ((hi[0] - lo[0]) / c).floor() as usize + 1,
                ((hi[1] - lo[1]) / c).floor() as usize + 1,
            )
        };
        while {
            let (nx, ny) = cells(cell);
            nx.saturating_mul(ny) > 4_000_000
        } {
            cell *= 2.0;
        }
        let (nx, ny) = cells(cell);
        let mut h = vec![f64::INFINITY; nx * ny];
        for p in &pts {
            let i = (((p.x - lo[0]) / cell) as usize).min(nx - 1);
            let j = (((p.y - lo[1]) / cell) as usize).min(ny - 1);
            let k = j * nx + i;
            h[k] = if h[k].is_finite() {
                keep(h[k], p.z)
            } else {
                p.z
            };
        }
        // Fill empty cells breadth-first from the filled ones.
        let mut q: VecDeque<usize> = (0..h.len()).filter(|&k| h[k].is_finite()).collect();
        while let Some(k) = q.pop_front() {
            let (i, j) = (k % nx, k / nx);
            let mut nb = Vec::with_capacity(4);
            if i > 0 {
                nb.push(k - 1);
            }
            if i + 1 < nx {
                nb.push(k + 1);
            }
            if j > 0 {
                nb.push(k - nx);
            }
            if j + 1 < ny {
                nb.push(k + nx);
            }
            for m in nb {
                if h[m].is_infinite() {
                    h[m] = h[k];
                    q.push_back(m);
                }
            }
        }
        Some(Self {
            origin_xy_m: lo,
            cell_m: cell,
            nx,
            ny,
            heights_m: h,
        })
    }

    /// The grid of a scene's ground points (`scene.ground` indices into its
    /// cloud), `cell_m` cells; flat z = 0 when the scene has no ground.
    pub fn from_scene(scene: &Scene, cell_m: f64) -> Self {
        Self::from_points(&Self::scene_ground(scene), cell_m).unwrap_or_else(|| Self::flat(0.0))
    }

    /// Ground height under (x, y), metres (the nearest cell outside the grid).
    pub fn height_m(&self, x: f64, y: f64) -> f64 {
        let idx = |v: f64, o: f64, n: usize| {
            let f = ((v - o) / self.cell_m).floor();
            if f.is_nan() || f < 0.0 {
                0
            } else {
                (f as usize).min(n - 1)
            }
        };
        let i = idx(x, self.origin_xy_m[0], self.nx);
        let j = idx(y, self.origin_xy_m[1], self.ny);
        self.heights_m[j * self.nx + i]
    }
}

/// The vehicle limits the gate enforces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VehicleLimits {
    /// Mass, kg (for the thrust a manoeuvre needs).
    pub mass_kg: f64,
    /// Largest speed, m/s.
    pub max_speed_m_s: f64,
    /// Largest tilt, radians.
    pub max_tilt_rad: f64,
    /// Largest collective thrust, N.
    pub thrust_max_n: f64,
    /// Largest yaw rate, rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// Relative tolerance on these limits (0.05 = 5 % over is still accepted):
    /// resampling and the planner's own discretisation overshoot a little.
    pub tolerance_frac: f64,
}

impl VehicleLimits {
    /// The limits of a mission's `[vehicle]` (yaw rate = body-rate limit), 5 % tolerance.
    pub fn from_vehicle(v: &VehicleSection) -> Self {
        Self {
            mass_kg: v.mass_kg,
            max_speed_m_s: v.max_speed_m_s,
            max_tilt_rad: v.max_tilt_deg.to_radians(),
            thrust_max_n: v.thrust_max_n,
            max_yaw_rate_rad_s: v.max_rate_deg_s.to_radians(),
            tolerance_frac: 0.05,
        }
    }
}

/// What the gate checks a trajectory against (local ENU metres).
#[derive(Debug, Clone)]
pub struct SafetyContext {
    /// Where the vehicle may fly.
    pub inclusion: Inclusion,
    /// Highest height above the ground, metres.
    pub max_agl_m: f64,
    /// Ground heights (the lowest point per cell): what `max_agl` is measured from.
    pub ground: GroundGrid,
    /// The highest ground point per 1 m cell, when the ground is known (a scene):
    /// the vehicle never goes below it (`min_agl`, limit 0 m). `None`
    /// without a scene: the frame's z = 0 need not be the ground there.
    pub ground_top: Option<GroundGrid>,
    /// Keep-out zones.
    pub keep_outs: Vec<KeepOut>,
    /// Least distance to any keep-out hull, metres.
    pub min_keep_out_clearance_m: f64,
    /// Vehicle limits.
    pub limits: VehicleLimits,
    /// Resampling rate, Hz (≥ 100).
    pub rate_hz: f64,
}

/// Largest horizontal distance of any scene point from home (the origin), metres.
pub fn scene_extent_m(scene: &Scene) -> f64 {
    scene
        .cloud
        .positions_m
        .iter()
        .map(|p| p.x.hypot(p.y))
        .filter(|d| d.is_finite())
        .fold(0.0, f64::max)
}

impl SafetyContext {
    /// The context of a mission's `[geofence]` and `[vehicle]`, with the
    /// scene's ground and keep-outs when a scene is given (2 m cells of the
    /// lowest ground point, 1 m cells of the highest);
    /// without one: flat ground at z = 0 and no keep-outs.
    pub fn new(
        geofence: &GeofenceSection,
        vehicle: &VehicleSection,
        scene: Option<&Scene>,
    ) -> Self {
        Self {
            inclusion: geofence.inclusion(scene.map(scene_extent_m)),
            max_agl_m: geofence.max_agl_m,
            ground: scene.map_or_else(|| GroundGrid::flat(0.0), |s| GroundGrid::from_scene(s, 2.0)),
            ground_top: scene.and_then(GroundGrid::top_of_scene),
            keep_outs: scene.map(|s| s.keep_outs.clone()).unwrap_or_default(),
            min_keep_out_clearance_m: geofence.min_keep_out_clearance_m,
            limits: VehicleLimits::from_vehicle(vehicle),
            rate_hz: 100.0,
        }
    }
}

/// One check's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// `geofence`, `max_agl`, `min_agl`, `keep_out`, `speed`, `tilt`, `thrust` or `yaw_rate`.
    pub name: &'static str,
    /// Whether the worst value is within the limit.
    pub passed: bool,
    /// The worst value over the trajectory (in `unit`).
    pub worst: f64,
    /// The limit (tolerance included).
    pub limit: f64,
    /// `"<="` when the value must stay at or below the limit, `">="` above.
    pub sense: &'static str,
    /// Unit of `worst` and `limit`.
    pub unit: &'static str,
    /// When the worst value occurs, seconds since the start.
    pub t_s: f64,
    /// Where, local ENU metres.
    pub position_enu_m: [f64; 3],
    /// Extra detail (e.g. which keep-out).
    pub detail: String,
}

impl fmt::Display for Check {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.position_enu_m;
        write!(
            f,
            "{} {}: worst {:.3} {} (limit {} {:.3}) at t = {:.2} s, ENU ({:.1}, {:.1}, {:.1}) m",
            self.name,
            if self.passed { "ok" } else { "FAILED" },
            self.worst,
            self.unit,
            self.sense,
            self.limit,
            self.t_s,
            p[0],
            p[1],
            p[2]
        )?;
        if !self.detail.is_empty() {
            write!(f, " [{}]", self.detail)?;
        }
        Ok(())
    }
}

/// Every check of one trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafetyReport {
    /// Resampling rate, Hz.
    pub rate_hz: f64,
    /// Instants checked.
    pub instants: usize,
    /// The checks, in the order of the module table.
    pub checks: Vec<Check>,
}

impl SafetyReport {
    /// True when every check passed.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }

    /// The failed checks.
    pub fn failures(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| !c.passed)
    }

    /// The failed checks, one per `; `-separated clause.
    pub fn failures_text(&self) -> String {
        self.failures()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    }
}

impl fmt::Display for SafetyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "safety gate: {} instants at {} Hz: {}",
            self.instants,
            self.rate_hz,
            if self.passed() { "passed" } else { "REFUSED" }
        )?;
        for c in &self.checks {
            writeln!(f, "  {c}")?;
        }
        Ok(())
    }
}

/// Running worst value of one check.
struct Worst {
    name: &'static str,
    maximise_bad: bool, // true: larger is worse (≤ limit); false: smaller is worse (≥ limit)
    limit: f64,
    unit: &'static str,
    value: f64,
    t_s: f64,
    pos: [f64; 3],
    detail: String,
}

impl Worst {
    fn new(name: &'static str, upper: bool, limit: f64, unit: &'static str) -> Self {
        Self {
            name,
            maximise_bad: upper,
            limit,
            unit,
            value: if upper {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            },
            t_s: 0.0,
            pos: [0.0; 3],
            detail: String::new(),
        }
    }

    fn see(&mut self, v: f64, t_s: f64, p: &Point3<f64>) -> bool {
        let worse = if self.maximise_bad {
            v > self.value
        } else {
            v < self.value
        };
        if worse {
            self.value = v;
            self.t_s = t_s;
            self.pos = [p.x, p.y, p.z];
        }
        worse
    }

    fn done(self) -> Check {
        let passed = if self.maximise_bad {
            self.value <= self.limit
        } else {
            self.value >= self.limit
        };
        Check {
            name: self.name,
            passed,
            worst: self.value,
            limit: self.limit,
            sense: if self.maximise_bad { "<=" } else { ">=" },
            unit: self.unit,
            t_s: self.t_s,
            position_enu_m: self.pos,
            detail: self.detail,
        }
    }
}

fn validate(traj: &SampledTrajectory, ctx: &SafetyContext) -> Result<(), SafetyError> {
    crate::mavlink_out::validate_trajectory(traj).map_err(|e| {
        SafetyError::Trajectory(e.to_string().trim_start_matches("trajectory: ").to_string())
    })?;
    let cfg = |field, problem| Err(SafetyError::Config { field, problem });
    if !(ctx.rate_hz.is_finite() && (100.0..=10_000.0).contains(&ctx.rate_hz)) {
        return cfg(
            "rate_hz",
            format!("is {}, expected 100..=10000 Hz", ctx.rate_hz),
        );
    }
    let l = &ctx.limits;
    for (field, v) in [
        ("limits.mass_kg", l.mass_kg),
        ("limits.max_speed_m_s", l.max_speed_m_s),
        ("limits.max_tilt_rad", l.max_tilt_rad),
        ("limits.thrust_max_n", l.thrust_max_n),
        ("limits.max_yaw_rate_rad_s", l.max_yaw_rate_rad_s),
        ("max_agl_m", ctx.max_agl_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return cfg(field, format!("is {v}, expected > 0"));
        }
    }
    if !(l.tolerance_frac.is_finite() && (0.0..1.0).contains(&l.tolerance_frac)) {
        return cfg(
            "limits.tolerance_frac",
            format!("is {}, expected 0..1", l.tolerance_frac),
        );
    }
    if let Inclusion::Polygon(v) = &ctx.inclusion {
        crate::mission::geofence::validate_polygon(v).map_err(|problem| SafetyError::Config {
            field: "inclusion",
            problem,
        })?;
    }
    Ok(())
}

/// The instants the gate samples: every 1/rate_hz, every original sample
/// time, and the end; sorted, distinct.
fn instants(traj: &SampledTrajectory, rate_hz: f64) -> Vec<f64> {
    let end = traj.duration_s();
    let n = (end * rate_hz).floor() as usize;
    let mut t: Vec<f64> = (0..=n).map(|k| k as f64 / rate_hz).collect();
    t.extend(traj.samples.iter().map(|s| s.t_s));
    t.push(end);
    t.retain(|x| *x <= end);
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    t
}

/// Checks `traj` against `ctx`; `Ok` with the report when every check
/// passes, [`SafetyError::Refused`] with it when one fails.
pub fn check(traj: &SampledTrajectory, ctx: &SafetyContext) -> Result<SafetyReport, SafetyError> {
    validate(traj, ctx)?;
    let l = &ctx.limits;
    let tol = 1.0 + l.tolerance_frac;
    let mut fence = Worst::new("geofence", false, 0.0, "m");
    let mut agl = Worst::new("max_agl", true, ctx.max_agl_m, "m");
    let mut above = Worst::new("min_agl", false, 0.0, "m");
    let mut keep = Worst::new("keep_out", false, ctx.min_keep_out_clearance_m, "m");
    let mut speed = Worst::new("speed", true, l.max_speed_m_s * tol, "m/s");
    let mut tilt = Worst::new("tilt", true, l.max_tilt_rad.to_degrees() * tol, "deg");
    let mut thrust = Worst::new("thrust", true, l.thrust_max_n * tol, "N");
    let mut yaw = Worst::new(
        "yaw_rate",
        true,
        l.max_yaw_rate_rad_s.to_degrees() * tol,
        "deg/s",
    );
    let ts = instants(traj, ctx.rate_hz);
    let mut prev: Option<crate::traj::TrajectorySample> = None;
    for &t in &ts {
        let s = sample_at(traj, t);
        let p = s.position_enu_m;
        fence.see(ctx.inclusion.signed_distance_m(p.x, p.y), t, &p);
        agl.see(p.z - ctx.ground.height_m(p.x, p.y), t, &p);
        if let Some(top) = &ctx.ground_top {
            let g = top.height_m(p.x, p.y);
            if above.see(p.z - g, t, &p) {
                above.detail = format!("ground at {g:.2} m");
            }
        }
        for k in &ctx.keep_outs {
            let d = k.half_space_margin_m(&p) + k.margin_m;
            if keep.see(d, t, &p) {
                keep.detail = format!("cluster {} ({:?})", k.cluster_id, k.kind).to_lowercase();
            }
        }
        let (mut v, mut w) = (s.velocity_enu_m_s.norm(), s.yaw_rate_rad_s.abs());
        if let Some(q) = &prev {
            let dt = t - q.t_s;
            if dt > 1e-9 {
                v = v.max((p - q.position_enu_m).norm() / dt);
                w = w.max(crate::frames::wrap_pi(s.yaw_enu_rad - q.yaw_enu_rad).abs() / dt);
            }
        }
        speed.see(v, t, &p);
        yaw.see(w.to_degrees(), t, &p);
        let f = s.accel_enu_m_s2 + Vector3::new(0.0, 0.0, G_M_S2);
        let fnorm = f.norm();
        let tilt_deg = if fnorm > 1e-9 {
            (f.z / fnorm).clamp(-1.0, 1.0).acos().to_degrees()
        } else {
            180.0 // free fall: no thrust direction keeps it level
        };
        tilt.see(tilt_deg, t, &p);
        thrust.see(l.mass_kg * fnorm, t, &p);
        prev = Some(s);
    }
    let mut checks = vec![fence.done(), agl.done()];
    if ctx.ground_top.is_some() {
        checks.push(above.done());
    }
    if !ctx.keep_outs.is_empty() {
        checks.push(keep.done());
    }
    checks.extend([speed.done(), tilt.done(), thrust.done(), yaw.done()]);
    let report = SafetyReport {
        rate_hz: ctx.rate_hz,
        instants: ts.len(),
        checks,
    };
    if report.passed() {
        Ok(report)
    } else {
        Err(SafetyError::Refused { report })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_grid_fills_holes_and_takes_the_lowest_point() {
        let pts = vec![
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(0.5, 0.5, 0.5),
            Point3::new(9.9, 9.9, 3.0),
        ];
        let g = GroundGrid::from_points(&pts, 1.0).unwrap();
        assert_eq!(g.height_m(0.2, 0.2), 0.5);
        assert_eq!(g.height_m(9.5, 9.5), 3.0);
        // Outside the grid: the nearest edge cell.
        assert_eq!(g.height_m(-50.0, -50.0), 0.5);
        assert_eq!(g.height_m(50.0, 50.0), 3.0);
        // A hole takes a neighbour's height, not infinity.
        assert!(g.height_m(5.0, 5.0).is_finite());
        assert!(GroundGrid::from_points(&[], 1.0).is_none());
        // The highest point per cell (what a height above the ground keeps from).
        let g = GroundGrid::highest_from_points(&pts, 1.0).unwrap();
        assert_eq!(g.height_m(0.2, 0.2), 1.0);
        assert_eq!(g.height_m(9.5, 9.5), 3.0);
        assert!(g.height_m(5.0, 5.0).is_finite());
        assert!(GroundGrid::highest_from_points(&[], 1.0).is_none());
    }
}
