//! The geofence and the keep-outs as fence items (MISSION_ITEM_INT list of
//! mission_type FENCE), in the global frame via [`LocalFrame`]:
//!
//! - the inclusion area: one MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION per
//!   vertex (param1 = vertex count, the polygon's vertices consecutive), or
//!   one MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION (param1 = radius, x/y = centre),
//!   which goes after the exclusions (PX4 misreads polygons after a circle);
//! - each keep-out, by [`KeepOutFence`]: an exclusion polygon of its hull's
//!   ground footprint (2-D convex hull of the hull vertices' x, y; Andrew's
//!   monotone chain, counter-clockwise), with more than
//!   [`MAX_EXCLUSION_VERTICES`] vertices replaced by the smallest of a few
//!   circumscribed octagons (eight support lines of the hull, the octagon
//!   turned in 5° steps), which contains the footprint: autopilots hold few
//!   fence points (PX4: 64 in all), or an exclusion circle of its
//!   bounding vertical cylinder (MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
//!   param1 = radius, margin included).
//!
//! Fence areas are 2-D: an exclusion keeps the vehicle out of the whole
//! column above the footprint. A keep-out whose footprint the planned path
//! overflies (a pass above a low wall, over the target's roof) would be
//! breached by the plan itself, so it gets no exclusion item; it is listed
//! in [`FencePlan::overflown_keep_outs`] and the 3-D safety gate still
//! guards it. Items are MAV_FRAME_GLOBAL with z = 0 (unused by fences).

use mavlink::dialects::ardupilotmega::{MavCmd, MavFrame, MavMissionType, MISSION_ITEM_INT_DATA};
use nalgebra::Point3;

use super::mission::MissionItem;
use super::setpoints::sample_at;
use super::ExportError;
use crate::frames::{deg_to_e7, LocalFrame};
use crate::mission::geofence::point_in_polygon;
use crate::mission::{FenceAction, Inclusion, KeepOutFence};
use crate::scene::keepout::KeepOut;
use crate::traj::SampledTrajectory;

/// Fence items and what went into them.
#[derive(Debug, Clone, PartialEq)]
pub struct FencePlan {
    /// The items; index = seq.
    pub items: Vec<MissionItem>,
    /// Exclusion areas among them.
    pub exclusions: usize,
    /// Cluster ids of keep-outs left out because the path overflies their footprint.
    pub overflown_keep_outs: Vec<usize>,
    /// The breach action the vehicle's fence should take (a vehicle parameter).
    pub action: FenceAction,
}

impl FencePlan {
    /// The items as MISSION_ITEM_INT bodies (mission_type FENCE) for `target`.
    pub fn to_mavlink(&self, target: (u8, u8)) -> Vec<MISSION_ITEM_INT_DATA> {
        self.items
            .iter()
            .enumerate()
            .map(|(i, it)| {
                let mut m = it.to_mavlink(i as u16, target, MavMissionType::MAV_MISSION_TYPE_FENCE);
                m.current = 0;
                m
            })
            .collect()
    }
}

/// 2-D convex hull, counter-clockwise, no repeated or collinear vertices.
pub fn convex_hull_2d(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 1e-12
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop(); // the last point starts the other chain
    }
    hull
}

/// Most vertices of one keep-out's exclusion polygon.
pub const MAX_EXCLUSION_VERTICES: usize = 8;

/// Most fence items PX4 stores (dataman `DM_KEY_FENCE_POINTS_MAX`).
pub const PX4_MAX_FENCE_ITEMS: usize = 64;

/// A convex polygon (CCW) with at most [`MAX_EXCLUSION_VERTICES`] vertices
/// that contains the convex `hull` (CCW): the hull itself when small enough,
/// else the smallest-area octagon bounded by the hull's support lines in
/// eight directions 45° apart, the directions turned in 5° steps.
pub fn enclosing_polygon(hull: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if hull.len() <= MAX_EXCLUSION_VERTICES {
        return hull.to_vec();
    }
    let k = 8;
    let area = |v: &[[f64; 2]]| {
        0.5 * (0..v.len())
            .map(|i| {
                let (a, b) = (v[i], v[(i + 1) % v.len()]);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum::<f64>()
    };
    let octagon = |rot: f64| -> Vec<[f64; 2]> {
        let lines: Vec<([f64; 2], f64)> = (0..k)
            .map(|i| {
                let th = rot + std::f64::consts::TAU * i as f64 / k as f64;
                let n = [th.cos(), th.sin()];
                let h = hull
                    .iter()
                    .map(|p| n[0] * p[0] + n[1] * p[1])
                    .fold(f64::NEG_INFINITY, f64::max);
                (n, h)
            })
            .collect();
        // Consecutive support lines meet at the octagon's vertices (CCW).
        (0..k)
            .map(|i| {
                let ((a, ha), (b, hb)) = (lines[i], lines[(i + 1) % k]);
                let det = a[0] * b[1] - a[1] * b[0];
                [(ha * b[1] - hb * a[1]) / det, (a[0] * hb - b[0] * ha) / det]
            })
            .collect()
    };
    (0..9)
        .map(|s| octagon((s as f64 * 5.0).to_radians()))
        .min_by(|a, b| area(a).total_cmp(&area(b)))
        .unwrap_or_else(|| hull.to_vec())
}

fn global_item(frame: &LocalFrame, command: MavCmd, param1: f32, x: f64, y: f64) -> MissionItem {
    let g = frame.enu_to_geodetic(&Point3::new(x, y, 0.0));
    MissionItem {
        frame: MavFrame::MAV_FRAME_GLOBAL,
        command,
        params: [param1, 0.0, 0.0, 0.0],
        x: deg_to_e7(g.lat_deg),
        y: deg_to_e7(g.lon_deg),
        z: 0.0,
        autocontinue: true,
    }
}

fn polygon_items(frame: &LocalFrame, command: MavCmd, v: &[[f64; 2]]) -> Vec<MissionItem> {
    v.iter()
        .map(|p| global_item(frame, command, v.len() as f32, p[0], p[1]))
        .collect()
}

/// The trajectory's (x, y) every 0.1 s and at every sample.
fn path_xy(traj: &SampledTrajectory) -> Vec<[f64; 2]> {
    if traj.samples.len() < 2 {
        return traj
            .samples
            .iter()
            .map(|s| [s.position_enu_m.x, s.position_enu_m.y])
            .collect();
    }
    let n = (traj.duration_s() / 0.1).ceil() as usize;
    (0..=n)
        .map(|k| sample_at(traj, k as f64 * 0.1))
        .chain(traj.samples.iter().copied())
        .map(|s| [s.position_enu_m.x, s.position_enu_m.y])
        .collect()
}

/// Builds the fence: the inclusion area, then one exclusion per keep-out
/// (as `keep_outs` says) whose footprint `traj`'s path does not overfly.
pub fn build_fence(
    inclusion: &Inclusion,
    keep_outs: &[KeepOut],
    mode: KeepOutFence,
    action: FenceAction,
    frame: &LocalFrame,
    traj: Option<&SampledTrajectory>,
) -> Result<FencePlan, ExportError> {
    let mut items = match inclusion {
        Inclusion::Polygon(v) => {
            crate::mission::geofence::validate_polygon(v).map_err(|reason| {
                ExportError::Config {
                    field: "geofence.polygon_enu_m",
                    reason,
                }
            })?;
            polygon_items(frame, MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, v)
        }
        Inclusion::Circle {
            centre_enu_m,
            radius_m,
        } => {
            if !(radius_m.is_finite() && *radius_m > 0.0) {
                return Err(ExportError::Config {
                    field: "geofence.radius_m",
                    reason: format!("is {radius_m}, expected > 0"),
                });
            }
            vec![global_item(
                frame,
                MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                *radius_m as f32,
                centre_enu_m[0],
                centre_enu_m[1],
            )]
        }
    };
    let path = traj.map(path_xy).unwrap_or_default();
    let mut exclusions = 0;
    let mut overflown = Vec::new();
    for k in keep_outs {
        let c = k.cylinder;
        match mode {
            KeepOutFence::None => {}
            KeepOutFence::Polygon => {
                let xy: Vec<[f64; 2]> = k.hull_vertices_m.iter().map(|v| [v[0], v[1]]).collect();
                let hull = convex_hull_2d(&xy);
                if hull.len() < 3 {
                    continue; // a vertical sliver: no area to exclude
                }
                if path.iter().any(|p| point_in_polygon(&hull, p[0], p[1])) {
                    overflown.push(k.cluster_id);
                    continue;
                }
                let outline = enclosing_polygon(&hull);
                if path.iter().any(|p| point_in_polygon(&outline, p[0], p[1])) {
                    // The path passes between the footprint and its octagon: the
                    // exact hull, as many points as it takes.
                    items.extend(polygon_items(
                        frame,
                        MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                        &hull,
                    ));
                } else {
                    items.extend(polygon_items(
                        frame,
                        MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                        &outline,
                    ));
                }
                exclusions += 1;
            }
            KeepOutFence::Circle => {
                let inside = |p: &[f64; 2]| {
                    (p[0] - c.centre_xy_m[0]).hypot(p[1] - c.centre_xy_m[1]) <= c.radius_m
                };
                if path.iter().any(inside) {
                    overflown.push(k.cluster_id);
                    continue;
                }
                items.push(global_item(
                    frame,
                    MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                    c.radius_m as f32,
                    c.centre_xy_m[0],
                    c.centre_xy_m[1],
                ));
                exclusions += 1;
            }
        }
    }
    // An inclusion circle goes last: PX4's geofence (Geofence::_updateFence, main
    // of 2026-03) carries a circle flag over into the polygons after it and then
    // misreads them (false breaches on real PX4 SITL); after them it is harmless.
    if let Inclusion::Circle { .. } = inclusion {
        let circle = items.remove(0);
        items.push(circle);
    }
    if items.len() > usize::from(u16::MAX) {
        return Err(ExportError::Mission(format!(
            "{} fence items: MISSION_COUNT.count holds at most 65535",
            items.len()
        )));
    }
    Ok(FencePlan {
        items,
        exclusions,
        overflown_keep_outs: overflown,
        action,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_enclosing_octagon_contains_the_hull_and_stays_close() {
        // A 60-gon on a circle of radius 5 about (10, -3).
        let hull: Vec<[f64; 2]> = (0..60)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / 60.0;
                [10.0 + 5.0 * t.cos(), -3.0 + 5.0 * t.sin()]
            })
            .collect();
        let o = enclosing_polygon(&hull);
        assert_eq!(o.len(), 8);
        for p in &hull {
            // Inside or on the boundary: every octagon edge has p on its left.
            for i in 0..8 {
                let (a, b) = (o[i], o[(i + 1) % 8]);
                let cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
                assert!(cross >= -1e-9, "{p:?} outside edge {i}");
            }
        }
        // A regular octagon about a circle: vertices at r / cos(22.5°).
        let far = o
            .iter()
            .map(|v| (v[0] - 10.0).hypot(v[1] + 3.0))
            .fold(0.0, f64::max);
        assert!(far < 5.0 / (22.5f64.to_radians().cos()) + 1e-6, "{far}");
        let small = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert_eq!(enclosing_polygon(&small), small.to_vec());
    }

    #[test]
    fn hull_of_a_square_with_inner_and_collinear_points() {
        let h = convex_hull_2d(&[
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [1.0, 1.0],
            [0.0, 0.0],
        ]);
        assert_eq!(h, vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
    }
}
