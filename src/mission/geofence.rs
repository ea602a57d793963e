//! `[geofence]`: where the vehicle may fly, how high, how close to the
//! keep-outs, and what it should do on a breach. The safety gate
//! ([`crate::safety`]) checks a trajectory against it before anything is
//! uploaded or streamed, and the fence items ([`crate::mavlink_out::fence`])
//! carry it to the autopilot.
//!
//! ```toml
//! [geofence]
//! # inclusion area: a polygon of local ENU (x east, y north) vertices in metres ...
//! polygon_enu_m = [[-60.0, -60.0], [60.0, -60.0], [60.0, 60.0], [-60.0, 60.0]]
//! # ... or a circle about home (the origin) — give at most one of the two
//! # radius_m = 80.0
//! margin_m = 30.0                # derived radius = scene extent about home + margin
//! max_agl_m = 120.0              # highest height above the ground under the vehicle
//! min_keep_out_clearance_m = 1.0 # least distance to any keep-out hull
//! action = "rtl"                 # rtl | hold | land | report
//! upload = true                  # upload the fence items with the mission
//! keep_outs = "none"             # keep-outs as exclusion polygons | circles | none
//! ```
//!
//! Defaults, when the section or a key is missing:
//! - inclusion area: a circle about home whose radius is the largest
//!   horizontal distance of any scene point from home plus `margin_m`
//!   (30 m); with no scene at hand (a dry run of a synthetic trajectory),
//!   [`NO_SCENE_RADIUS_M`] (100 m);
//! - `max_agl_m` 120 m (the common legal ceiling for small drones, 400 ft);
//! - `min_keep_out_clearance_m` 1 m, measured from the keep-out *hull*
//!   (not from its inflated zone), so a plan made with the default 2 m
//!   keep-out margin passes with 1 m to spare;
//! - `action` rtl, `upload` true, `keep_outs` none: an autopilot's fence is
//!   2-D (an exclusion bars the whole column over its footprint) and
//!   predictive (PX4 brakes when its stopping point would cross a boundary),
//!   so an exclusion around a keep-out the plan passes at its clearance trips
//!   the vehicle's failsafe mid-flight (seen on real PX4 SITL: the stream was
//!   switched to Hold); keep-outs are guarded by the 3-D safety gate, and
//!   `polygon` / `circle` are there for zones the plan keeps well away from.
//!
//! The breach action is what the vehicle's own fence should do (PX4
//! `GF_ACTION`, ArduPilot `FENCE_ACTION`); it is reported with the fence
//! but not written to the vehicle's parameters.

use serde::{Deserialize, Serialize};

/// Inclusion radius when neither a polygon, a radius nor a scene is given, metres.
pub const NO_SCENE_RADIUS_M: f64 = 100.0;

/// What the vehicle should do when it breaches the fence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FenceAction {
    /// Return to launch.
    Rtl,
    /// Hold / loiter in place.
    Hold,
    /// Land where it is.
    Land,
    /// Only report the breach.
    Report,
}

/// How keep-out zones become fence items.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KeepOutFence {
    /// Exclusion polygons: each hull's ground footprint (2-D convex hull).
    Polygon,
    /// Exclusion circles: each keep-out's bounding vertical cylinder.
    Circle,
    /// No exclusion items.
    None,
}

/// The `[geofence]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeofenceSection {
    /// Inclusion polygon, local ENU (x east, y north) metres, ≥ 3 vertices,
    /// simple (not self-intersecting), either winding.
    pub polygon_enu_m: Option<Vec<[f64; 2]>>,
    /// Inclusion circle about home (the origin), metres.
    pub radius_m: Option<f64>,
    /// Added to the scene's horizontal extent for the derived radius, metres.
    pub margin_m: f64,
    /// Highest height above the ground under the vehicle, metres.
    pub max_agl_m: f64,
    /// Least distance from any keep-out hull, metres.
    pub min_keep_out_clearance_m: f64,
    /// Breach action for the vehicle's fence.
    pub action: FenceAction,
    /// Upload the fence items along with the mission.
    pub upload: bool,
    /// How keep-outs become fence items.
    pub keep_outs: KeepOutFence,
}

impl Default for GeofenceSection {
    fn default() -> Self {
        Self {
            polygon_enu_m: None,
            radius_m: None,
            margin_m: 30.0,
            max_agl_m: 120.0,
            min_keep_out_clearance_m: 1.0,
            action: FenceAction::Rtl,
            upload: true,
            keep_outs: KeepOutFence::None,
        }
    }
}

/// The inclusion area, local ENU metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Inclusion {
    /// A polygon (x east, y north) vertices, metres.
    Polygon(Vec<[f64; 2]>),
    /// A circle.
    Circle {
        /// Centre (x east, y north), metres.
        centre_enu_m: [f64; 2],
        /// Radius, metres.
        radius_m: f64,
    },
}

impl Inclusion {
    /// Signed horizontal distance from `(x, y)` to the boundary, metres:
    /// positive inside, negative outside.
    pub fn signed_distance_m(&self, x: f64, y: f64) -> f64 {
        match self {
            Inclusion::Circle {
                centre_enu_m,
                radius_m,
            } => radius_m - (x - centre_enu_m[0]).hypot(y - centre_enu_m[1]),
            Inclusion::Polygon(v) => {
                let d = polygon_boundary_distance(v, x, y);
                if point_in_polygon(v, x, y) {
                    d
                } else {
                    -d
                }
            }
        }
    }
}

/// Even-odd point-in-polygon test (vertices in order, either winding).
pub fn point_in_polygon(v: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let n = v.len();
    for i in 0..n {
        let (a, b) = (v[i], v[(i + 1) % n]);
        if (a[1] > y) != (b[1] > y) {
            let xc = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if x < xc {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance from `(x, y)` to the nearest polygon edge, metres.
pub fn polygon_boundary_distance(v: &[[f64; 2]], x: f64, y: f64) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            let s = if l2 > 0.0 {
                (((x - a[0]) * dx + (y - a[1]) * dy) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x - a[0] - s * dx).hypot(y - a[1] - s * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn segments_cross(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let d1 = cross(q1, q2, p1);
    let d2 = cross(q1, q2, p2);
    let d3 = cross(p1, p2, q1);
    let d4 = cross(p1, p2, q2);
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

/// Checks a polygon: ≥ 3 finite vertices, non-zero area, no two
/// non-adjacent edges crossing. The error says what is wrong.
pub fn validate_polygon(v: &[[f64; 2]]) -> Result<(), String> {
    if v.len() < 3 {
        return Err(format!("has {} vertices, expected at least 3", v.len()));
    }
    if let Some(i) = v
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(format!("vertex [{i}] = {:?} is not finite", v[i]));
    }
    let n = v.len();
    let area2: f64 = (0..n)
        .map(|i| v[i][0] * v[(i + 1) % n][1] - v[(i + 1) % n][0] * v[i][1])
        .sum();
    if area2.abs() < 1e-6 {
        return Err("has zero area (collinear or repeated vertices)".into());
    }
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // adjacent through the closing edge
            }
            if segments_cross(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]) {
                return Err(format!(
                    "edges {i}–{} and {j}–{} cross: the polygon must not intersect itself",
                    i + 1,
                    (j + 1) % n
                ));
            }
        }
    }
    Ok(())
}

impl GeofenceSection {
    /// The inclusion area: the polygon, the circle, or the derived circle of
    /// radius `scene_extent_m + margin_m` about home (`NO_SCENE_RADIUS_M`
    /// without a scene).
    pub fn inclusion(&self, scene_extent_m: Option<f64>) -> Inclusion {
        if let Some(p) = &self.polygon_enu_m {
            return Inclusion::Polygon(p.clone());
        }
        let radius_m = self.radius_m.unwrap_or(match scene_extent_m {
            Some(e) => e + self.margin_m,
            None => NO_SCENE_RADIUS_M,
        });
        Inclusion::Circle {
            centre_enu_m: [0.0, 0.0],
            radius_m,
        }
    }

    /// Range checks; the error names the field (`geofence.…`).
    pub fn validate(&self) -> Result<(), (String, String)> {
        if self.polygon_enu_m.is_some() && self.radius_m.is_some() {
            return Err((
                "geofence.radius_m".into(),
                "is given together with geofence.polygon_enu_m: give one inclusion area".into(),
            ));
        }
        if let Some(p) = &self.polygon_enu_m {
            validate_polygon(p).map_err(|e| ("geofence.polygon_enu_m".to_string(), e))?;
        }
        if let Some(r) = self.radius_m {
            if !(r.is_finite() && r > 0.0) {
                return Err(("geofence.radius_m".into(), format!("is {r}, expected > 0")));
            }
        }
        let checks = [
            ("geofence.margin_m", self.margin_m, 0.0, false),
            ("geofence.max_agl_m", self.max_agl_m, 0.0, true),
            (
                "geofence.min_keep_out_clearance_m",
                self.min_keep_out_clearance_m,
                0.0,
                false,
            ),
        ];
        for (field, v, lo, strict) in checks {
            let ok = v.is_finite() && if strict { v > lo } else { v >= lo };
            if !ok {
                let rel = if strict { ">" } else { ">=" };
                return Err((field.into(), format!("is {v}, expected {rel} {lo}")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_inside_outside_and_distance() {
        let sq = Inclusion::Polygon(vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]);
        assert!((sq.signed_distance_m(5.0, 5.0) - 5.0).abs() < 1e-12);
        assert!((sq.signed_distance_m(12.0, 5.0) + 2.0).abs() < 1e-12);
        assert!((sq.signed_distance_m(1.0, 5.0) - 1.0).abs() < 1e-12);
        let c = Inclusion::Circle {
            centre_enu_m: [0.0, 0.0],
            radius_m: 5.0,
        };
        assert!((c.signed_distance_m(3.0, 4.0)).abs() < 1e-12);
    }

    #[test]
    fn bad_polygons_are_named() {
        assert!(validate_polygon(&[[0.0, 0.0], [1.0, 0.0]])
            .unwrap_err()
            .contains("at least 3"));
        assert!(validate_polygon(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
            .unwrap_err()
            .contains("zero area"));
        // A bow tie.
        assert!(
            validate_polygon(&[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.2]])
                .unwrap_err()
                .contains("cross")
        );
        assert!(validate_polygon(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_ok());
    }

    #[test]
    fn derived_radius_is_extent_plus_margin() {
        let g = GeofenceSection::default();
        assert_eq!(
            g.inclusion(Some(40.0)),
            Inclusion::Circle {
                centre_enu_m: [0.0, 0.0],
                radius_m: 70.0
            }
        );
        assert_eq!(
            g.inclusion(None),
            Inclusion::Circle {
                centre_enu_m: [0.0, 0.0],
                radius_m: NO_SCENE_RADIUS_M
            }
        );
    }
}
