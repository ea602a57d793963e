//! The waypoint fallback: when the SCvx trajectory cannot be used, the
//! selected views flown as a waypoint mission, the way a ground station
//! flies a survey.
//!
//! ```text
//! start ─► tour order of the views (traj::tour, around the keep-out ellipsoids)
//!       ─► every leg that cuts a keep-out ellipsoid gets the optimiser's detours
//!          (plan::detours: the leg's point nearest the centre moved across the
//!          leg to 1.25× the boundary, depth ≤ 3)
//!       ─► waypoint_flight::fly: straight legs, trapezoidal speed at the speed
//!          limit, a = min(g sin θ_tilt, T_max/m − g), stop at turns ≥ 45°
//!       ─► camera aim: at a view its look-at; between two waypoints the aim
//!          point moves (smoothstep in time) from the first's look-at to the
//!          line-of-sight target at mid-leg and on to the next's look-at
//!          (detours, start and end aim at the target)
//!       ─► waypoint_flight::waypoint_trajectory: attitude from a + g ẑ and the
//!          camera's heading ─► SampledTrajectory + a ViewEvent per view
//! ```
//!
//! The result is the same [`SampledTrajectory`] a SCvx plan gives (mission
//! ENU frame, view ids in cover order), so the mission builder, setpoints,
//! safety gate and dry run take it unchanged. `plan` offers it only when it
//! passes the safety gate and stays within the altitude limits.

use nalgebra::{Point3, Vector3};

use crate::scene::keepout::Ellipsoid;
use crate::traj::model::G0;
use crate::traj::{CaptureKind, PlannedView, SampledTrajectory, VehicleParams, ViewEvent};
use crate::waypoint_flight::{self as profile, FlownMission, SpeedLimits, Waypoint};

/// One point of the fallback route.
#[derive(Debug, Clone, PartialEq)]
pub struct RoutePoint {
    /// Position, ENU m.
    pub position_m: Point3<f64>,
    /// Where the camera looks here, ENU m.
    pub aim_m: Point3<f64>,
    /// The views taken here (indices into the selection); empty for the
    /// start, the end and detours.
    pub views: Vec<usize>,
}

/// The waypoint mission's speed limits for a vehicle: its speed limit, and an
/// acceleration whose thrust direction stays within the tilt limit in any
/// direction, g sin θ (and within the thrust: T_max/m − g), at least 0.5 m/s².
pub fn speed_limits(v: &VehicleParams) -> SpeedLimits {
    let accel = (G0 * v.max_tilt_rad.sin())
        .min(v.thrust_max_n / v.mass_kg - G0)
        .max(0.5);
    SpeedLimits {
        cruise_m_s: v.max_speed_m_s,
        accel_m_s2: accel,
        stop_turn_rad: 45f64.to_radians(),
        mass_kg: v.mass_kg,
    }
}

/// The route from `start_m` through `views` in tour order (around
/// `keep_outs`) to `end_m`, with the detours of every leg that cuts a
/// keep-out ellipsoid; consecutive points closer than 1 mm are merged.
pub fn route(
    start_m: &Point3<f64>,
    end_m: &Point3<f64>,
    views: &[PlannedView],
    target_m: &Point3<f64>,
    keep_outs: &[Ellipsoid],
    min_altitude_m: f64,
) -> Vec<RoutePoint> {
    let pts: Vec<Point3<f64>> = views.iter().map(|v| v.position_m).collect();
    let tour = crate::traj::tour::plan(start_m, end_m, &pts, keep_outs);
    let mut seq: Vec<RoutePoint> = vec![RoutePoint {
        position_m: *start_m,
        aim_m: *target_m,
        views: Vec::new(),
    }];
    let stops = tour
        .order
        .iter()
        .map(|&i| (views[i].position_m, views[i].look_at_m, Some(i)))
        .chain([(*end_m, *target_m, None)]);
    for (q, aim, view) in stops {
        let from = seq.last().map_or(*start_m, |r| r.position_m);
        let mut detours = Vec::new();
        super::leg_detours(&from, &q, keep_outs, min_altitude_m, 3, &mut detours);
        seq.extend(detours.into_iter().map(|d| RoutePoint {
            position_m: d,
            aim_m: *target_m,
            views: Vec::new(),
        }));
        seq.push(RoutePoint {
            position_m: q,
            aim_m: aim,
            views: view.into_iter().collect(),
        });
    }
    let mut merged: Vec<RoutePoint> = Vec::with_capacity(seq.len());
    for r in seq {
        match merged.last_mut() {
            Some(last) if (last.position_m - r.position_m).norm() < 1e-3 => {
                if !r.views.is_empty() {
                    if last.views.is_empty() {
                        last.aim_m = r.aim_m;
                    }
                    last.views.extend(r.views);
                }
            }
            _ => merged.push(r),
        }
    }
    merged
}

/// The fallback flown: the speed profile (camera aims set), the sampled
/// trajectory and the route it came from.
#[derive(Debug, Clone)]
pub struct FallbackFlight {
    /// The route.
    pub route: Vec<RoutePoint>,
    /// The speed profile with the camera directions of the aim (see the module doc).
    pub flown: FlownMission,
    /// The flight as the MAVLink stage takes it: mission ENU frame, a
    /// [`ViewEvent`] per view (id = index into the selection) looking at its
    /// look-at point.
    pub sampled: SampledTrajectory,
}

impl FallbackFlight {
    /// ∫‖T‖² dt of the point-mass profile, N²·s (trapezoidal rule).
    pub fn energy_n2_s(&self) -> f64 {
        self.flown
            .samples
            .windows(2)
            .map(|w| 0.5 * (w[0].thrust_n.powi(2) + w[1].thrust_n.powi(2)) * (w[1].t_s - w[0].t_s))
            .sum()
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Flies `route` with `limits`, sampled at `rate_hz`; `views` gives each
/// view's look-at point (the view events' look-at), `target_m` the aim
/// between waypoints.
pub fn fly(
    route: Vec<RoutePoint>,
    views: &[PlannedView],
    target_m: &Point3<f64>,
    limits: &SpeedLimits,
    rate_hz: f64,
) -> FallbackFlight {
    let dir = |p: &Point3<f64>, aim: &Point3<f64>| {
        (aim - p)
            .try_normalize(1e-9)
            .or_else(|| (target_m - p).try_normalize(1e-9))
            .unwrap_or_else(Vector3::x)
    };
    let wps: Vec<Waypoint> = route
        .iter()
        .map(|r| Waypoint {
            position_m: r.position_m,
            camera_dir: dir(&r.position_m, &r.aim_m),
            image: !r.views.is_empty(),
        })
        .collect();
    let mut flown = profile::fly(&wps, limits, rate_hz);
    // The profile merges only legs shorter than 1e-6 m; the route has none
    // shorter than 1e-3 m, so its waypoints are the route's.
    if flown.waypoints.len() == route.len() && route.len() >= 2 {
        let times = flown.waypoint_times_s.clone();
        let mut leg = 0;
        for s in &mut flown.samples {
            while leg + 2 < times.len() && times[leg + 1] <= s.t_s {
                leg += 1;
            }
            let (t0, t1) = (times[leg], times[leg + 1]);
            let f = if t1 > t0 {
                ((s.t_s - t0) / (t1 - t0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (a, b) = (&route[leg].aim_m, &route[leg + 1].aim_m);
            let aim = if f < 0.5 {
                a + (target_m - a) * smoothstep(2.0 * f)
            } else {
                target_m + (b - target_m) * smoothstep(2.0 * f - 1.0)
            };
            s.camera_dir = dir(&s.position_m, &aim);
        }
    }
    let (mut sampled, _) = crate::waypoint_flight::waypoint_trajectory(&flown);
    let end_s = sampled.duration_s();
    sampled.views = route
        .iter()
        .zip(&flown.waypoint_times_s)
        .flat_map(|(r, &t)| {
            r.views.iter().map(move |&v| ViewEvent {
                t_s: t.clamp(0.0, end_s),
                view_id: v,
                position_enu_m: r.position_m,
                look_at_enu_m: views[v].look_at_m,
                kind: CaptureKind::View,
            })
        })
        .collect();
    FallbackFlight {
        route,
        flown,
        sampled,
    }
}
