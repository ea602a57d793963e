//! Geofence geometry: the uploaded fence list (MAV_MISSION_TYPE_FENCE) compiled into local
//! polygons and circles, plus the parameter limits (max altitude, max distance from home),
//! and the breach test.
//!
//! Fence items (MAVLink common): MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION
//! (param1 = vertex count of the polygon, x/y = lat/lon, consecutive items form one polygon),
//! MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION (param1 = radius m, x/y = centre),
//! MAV_CMD_NAV_FENCE_RETURN_POINT (ignored here).
//!
//! Inclusion semantics differ: PX4 requires the vehicle to be inside at least one inclusion
//! zone (union, `Geofence::isInsidePolygonOrCircle`); ArduPilot requires it to be inside every
//! inclusion zone (intersection, `AC_PolyFence_loader::breached`). Both: never inside an
//! exclusion zone.
use mavlink::dialects::ardupilotmega::{MavCmd, MavMissionResult, MISSION_ITEM_INT_DATA};
use nalgebra::Vector2;

use crate::geo::{GeoOrigin, GeoPoint};
use crate::personality::Personality;

/// One fence zone in local NE metres from home.
#[derive(Debug, Clone, PartialEq)]
pub enum Zone {
    /// Polygon, vertices (north, east) m, in order.
    Polygon {
        /// Vertices.
        vertices: Vec<Vector2<f64>>,
        /// Inclusion (true) or exclusion.
        inclusion: bool,
    },
    /// Circle.
    Circle {
        /// Centre (north, east) m.
        centre: Vector2<f64>,
        /// Radius, m.
        radius_m: f64,
        /// Inclusion (true) or exclusion.
        inclusion: bool,
    },
}

impl Zone {
    /// Whether the point (north, east) m is inside the zone (boundary counts as inside).
    pub fn contains(&self, p: &Vector2<f64>) -> bool {
        match self {
            Zone::Circle {
                centre, radius_m, ..
            } => (p - centre).norm() <= *radius_m,
            Zone::Polygon { vertices, .. } => point_in_polygon(p, vertices),
        }
    }
    /// Whether this is an inclusion zone.
    pub fn inclusion(&self) -> bool {
        match self {
            Zone::Polygon { inclusion, .. } | Zone::Circle { inclusion, .. } => *inclusion,
        }
    }
}

/// Even-odd ray casting in the NE plane.
pub fn point_in_polygon(p: &Vector2<f64>, v: &[Vector2<f64>]) -> bool {
    let mut inside = false;
    let n = v.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (v[i], v[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x;
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Checks a complete uploaded fence list: polygons must be runs of exactly `param1` (≥ 3)
/// vertices of one kind, circles must have a positive radius. Returns the protocol error of
/// the first bad item.
pub fn validate_list(items: &[MISSION_ITEM_INT_DATA]) -> Result<(), MavMissionResult> {
    compile(
        items,
        &GeoOrigin::new(GeoPoint {
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        }),
    )
    .map(|_| ())
}

/// Compiles fence items into zones around `origin`.
pub fn compile(
    items: &[MISSION_ITEM_INT_DATA],
    origin: &GeoOrigin,
) -> Result<Vec<Zone>, MavMissionResult> {
    use MavCmd::*;
    let ne = |it: &MISSION_ITEM_INT_DATA| {
        let p = origin.to_ned(&GeoPoint {
            lat_deg: f64::from(it.x) * 1e-7,
            lon_deg: f64::from(it.y) * 1e-7,
            alt_m: origin.point.alt_m,
        });
        Vector2::new(p.x, p.y)
    };
    let mut zones = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let it = &items[i];
        match it.command {
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
                let n = it.param1;
                if !(n.is_finite() && n >= 3.0 && n.fract() == 0.0) {
                    return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM1);
                }
                let n = n as usize;
                if i + n > items.len() {
                    return Err(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE);
                }
                let run = &items[i..i + n];
                if run
                    .iter()
                    .any(|v| v.command != it.command || v.param1 != it.param1)
                {
                    return Err(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE);
                }
                zones.push(Zone::Polygon {
                    vertices: run.iter().map(ne).collect(),
                    inclusion: it.command == MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                });
                i += n;
            }
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => {
                if !(it.param1.is_finite() && it.param1 > 0.0) {
                    return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM1);
                }
                zones.push(Zone::Circle {
                    centre: ne(it),
                    radius_m: f64::from(it.param1),
                    inclusion: it.command == MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                });
                i += 1;
            }
            _ => i += 1, // return point (and anything the store accepted but we do not fence)
        }
    }
    Ok(zones)
}

/// Limits from parameters, all optional.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limits {
    /// Maximum altitude above home, m.
    pub max_alt_m: Option<f64>,
    /// Maximum horizontal distance from home, m.
    pub max_dist_m: Option<f64>,
    /// Whether the uploaded zones are enforced.
    pub zones: bool,
}

/// Which fence was breached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Breach {
    /// Above the maximum altitude.
    MaxAltitude,
    /// Farther from home than the maximum distance.
    MaxDistance,
    /// Outside the inclusion zone(s).
    Inclusion,
    /// Inside an exclusion zone.
    Exclusion,
}

impl Breach {
    /// Short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Breach::MaxAltitude => "max altitude",
            Breach::MaxDistance => "max distance",
            Breach::Inclusion => "inclusion",
            Breach::Exclusion => "exclusion",
        }
    }
}

/// The first breach at position NED `pos` (m from home), if any.
pub fn check(
    personality: Personality,
    zones: &[Zone],
    limits: &Limits,
    pos_ned_m: &nalgebra::Vector3<f64>,
) -> Option<Breach> {
    let alt = -pos_ned_m.z;
    let ne = Vector2::new(pos_ned_m.x, pos_ned_m.y);
    if limits.max_alt_m.is_some_and(|m| alt > m) {
        return Some(Breach::MaxAltitude);
    }
    if limits.max_dist_m.is_some_and(|m| ne.norm() > m) {
        return Some(Breach::MaxDistance);
    }
    if !limits.zones {
        return None;
    }
    if zones.iter().any(|z| !z.inclusion() && z.contains(&ne)) {
        return Some(Breach::Exclusion);
    }
    let mut inc = zones.iter().filter(|z| z.inclusion()).peekable();
    if inc.peek().is_some() {
        let ok = match personality {
            Personality::Px4 => inc.any(|z| z.contains(&ne)),
            Personality::ArduPilot => inc.all(|z| z.contains(&ne)),
        };
        if !ok {
            return Some(Breach::Inclusion);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sq(c: (f64, f64), h: f64) -> Zone {
        Zone::Polygon {
            vertices: vec![
                Vector2::new(c.0 - h, c.1 - h),
                Vector2::new(c.0 + h, c.1 - h),
                Vector2::new(c.0 + h, c.1 + h),
                Vector2::new(c.0 - h, c.1 + h),
            ],
            inclusion: true,
        }
    }

    #[test]
    fn polygon_circle_and_personality_semantics() {
        let p = |n, e| nalgebra::Vector3::new(n, e, -10.0);
        let lim = Limits {
            zones: true,
            ..Limits::default()
        };
        let a = sq((0.0, 0.0), 10.0);
        let b = sq((15.0, 0.0), 10.0);
        let zones = vec![a, b];
        // (18, 0) is inside b only: PX4 (union) fine, ArduPilot (intersection) breached.
        assert_eq!(check(Personality::Px4, &zones, &lim, &p(18.0, 0.0)), None);
        assert_eq!(
            check(Personality::ArduPilot, &zones, &lim, &p(18.0, 0.0)),
            Some(Breach::Inclusion)
        );
        assert_eq!(
            check(Personality::ArduPilot, &zones, &lim, &p(7.0, 0.0)),
            None
        );
        let ex = vec![Zone::Circle {
            centre: Vector2::new(30.0, 0.0),
            radius_m: 5.0,
            inclusion: false,
        }];
        assert_eq!(
            check(Personality::Px4, &ex, &lim, &p(27.0, 1.0)),
            Some(Breach::Exclusion)
        );
        assert_eq!(check(Personality::Px4, &ex, &lim, &p(20.0, 0.0)), None);
        let alt = Limits {
            max_alt_m: Some(5.0),
            ..Limits::default()
        };
        assert_eq!(
            check(Personality::Px4, &[], &alt, &p(0.0, 0.0)),
            Some(Breach::MaxAltitude)
        );
        // Concave polygon (an L): the notch is outside.
        let l = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 0.0),
            Vector2::new(10.0, 4.0),
            Vector2::new(4.0, 4.0),
            Vector2::new(4.0, 10.0),
            Vector2::new(0.0, 10.0),
        ];
        assert!(point_in_polygon(&Vector2::new(2.0, 8.0), &l));
        assert!(!point_in_polygon(&Vector2::new(8.0, 8.0), &l));
    }

    #[test]
    fn malformed_lists_are_rejected() {
        let v = |param1: f32, cmd| MISSION_ITEM_INT_DATA {
            param1,
            command: cmd,
            ..MISSION_ITEM_INT_DATA::DEFAULT
        };
        let inc = MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION;
        assert!(validate_list(&[v(3.0, inc), v(3.0, inc), v(3.0, inc)]).is_ok());
        assert_eq!(
            validate_list(&[v(3.0, inc), v(3.0, inc)]),
            Err(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE)
        );
        assert_eq!(
            validate_list(&[v(2.0, inc), v(2.0, inc)]),
            Err(MavMissionResult::MAV_MISSION_INVALID_PARAM1)
        );
        let circle = MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION;
        assert_eq!(
            validate_list(&[v(0.0, circle)]),
            Err(MavMissionResult::MAV_MISSION_INVALID_PARAM1)
        );
    }
}
