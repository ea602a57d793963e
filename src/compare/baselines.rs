//! The patterns a ground station already offers, generated on the same scene,
//! camera and vehicle as our plan (local ENU metres, radians):
//!
//! - **survey** (QGroundControl *Survey*): a lawnmower of nadir images over the
//!   target's footprint grown by a margin, at a fixed altitude h above the
//!   ground. With the camera's footprint on the ground W = 2 h tan(hfov/2)
//!   across track (image width, landscape) and H = 2 h tan(vfov/2) along track,
//!   the line spacing is W (1 − side overlap) and the trigger distance
//!   H (1 − front overlap), as QGC computes them;
//! - **orbits**: circles of radius R = r_target + standoff about the target's
//!   axis at several altitudes, the camera aimed at the target centre, one
//!   image every `orbit_step_rad` of azimuth;
//! - **structure scan** (QGC *Structure Scan*): the target's footprint
//!   polygon (convex hull of its hull vertices in xy) offset outward by the
//!   standoff, flown as layers from the bottom to the top of the structure;
//!   the camera faces the structure horizontally (perpendicular to the
//!   polygon edge, gimbal pitch 0); at distance d the image covers
//!   2 d tan(hfov/2) × 2 d tan(vfov/2), so the trigger distance along a
//!   layer is the width × (1 − front overlap) and the layer spacing the
//!   height × (1 − side overlap).
//!
//! Each pattern is a list of [`Waypoint`]s from home to home; the images are
//! the waypoints marked `image`.
//!
//! **Height above the ground.** A layer or orbit is flown at one altitude, so
//! its lowest one keeps `min_clearance_m` above the highest ground under any
//! of its waypoints ([`Footprint::scan_ground_z_m`], [`Footprint::orbit_ground_z_m`]
//! from the scene's ground, [`Footprint::with_ground_under_paths`]), as QGC's
//! structure scan keeps its bottom layer above the ground, not only above the
//! ground under the target: `ground_z_m` is the *lowest* ground near the
//! target, which may lie well below the ground the vehicle flies over (the
//! lion: 0.55 m below the ground it takes off from; a first layer at
//! `ground_z_m` + 0.5 m was 5 cm under its home, into the ground).

use nalgebra::{Point2, Point3, Vector2, Vector3};
use serde::Serialize;

use super::profile::Waypoint;
use crate::views::candidates::TargetFrame;

/// Settings of the three baselines.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineParams {
    /// Survey front (along-track) overlap, [0, 1).
    pub survey_front_overlap: f64,
    /// Survey side (across-track) overlap, [0, 1).
    pub survey_side_overlap: f64,
    /// Survey altitude above the target's top, m.
    pub survey_above_top_m: f64,
    /// Margin added around the footprint's bounding box, m.
    pub survey_margin_m: f64,
    /// Orbit altitudes as fractions of the target's height above its ground.
    pub orbit_fractions: Vec<f64>,
    /// Azimuth between two orbit images, rad.
    pub orbit_step_rad: f64,
    /// Standoff of orbits and structure scan from the footprint, m.
    pub standoff_m: f64,
    /// Structure-scan front overlap (along a layer), [0, 1).
    pub structure_front_overlap: f64,
    /// Structure-scan side overlap (between layers), [0, 1).
    pub structure_side_overlap: f64,
    /// Lowest layer / orbit height above the target's ground, m.
    pub min_clearance_m: f64,
}

impl BaselineParams {
    /// QGC-like defaults: 80 % / 70 % survey overlap, 70 % / 60 % structure
    /// scan overlap, orbits at ¼, ½, ¾ and 1 + ⅓ of the height... (see the
    /// field values), at the views' standoff.
    pub fn defaults(standoff_m: f64, min_clearance_m: f64) -> Self {
        Self {
            survey_front_overlap: 0.8,
            survey_side_overlap: 0.7,
            survey_above_top_m: standoff_m,
            survey_margin_m: standoff_m,
            orbit_fractions: vec![0.2, 0.55, 0.9, 1.25],
            orbit_step_rad: 15f64.to_radians(),
            standoff_m,
            structure_front_overlap: 0.7,
            structure_side_overlap: 0.6,
            min_clearance_m,
        }
    }
}

impl BaselineParams {
    /// The settings of a mission's `[compare]` section (standoff and survey
    /// height default to `views_standoff_m`; see [`crate::mission::CompareSection`]).
    pub fn from_section(
        c: &crate::mission::CompareSection,
        views_standoff_m: f64,
        min_clearance_m: f64,
    ) -> Self {
        let standoff_m = c.standoff_m.unwrap_or(views_standoff_m);
        Self {
            survey_front_overlap: c.survey_front_overlap_pct / 100.0,
            survey_side_overlap: c.survey_side_overlap_pct / 100.0,
            survey_above_top_m: c.survey_above_top_m.unwrap_or(views_standoff_m),
            survey_margin_m: standoff_m,
            orbit_fractions: c.orbit_height_fractions.clone(),
            orbit_step_rad: c.orbit_step_deg.to_radians(),
            standoff_m,
            structure_front_overlap: c.structure_front_overlap_pct / 100.0,
            structure_side_overlap: c.structure_side_overlap_pct / 100.0,
            min_clearance_m,
        }
    }
}

/// The target geometry the baselines are built on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Footprint {
    /// Convex footprint polygon (counter-clockwise, xy m).
    pub polygon_xy_m: Vec<[f64; 2]>,
    /// Ground elevation under the target, m.
    pub ground_z_m: f64,
    /// Highest point of the target, m.
    pub top_z_m: f64,
    /// Target centre (the orbit and line-of-sight aim point), m.
    pub centre_m: [f64; 3],
    /// Radius of the target's bounding cylinder (no margin), m.
    pub radius_m: f64,
    /// Axis of that cylinder, xy m.
    pub axis_xy_m: [f64; 2],
    /// Highest ground under the structure scan's path (the footprint offset
    /// by the standoff), m; `ground_z_m` when unknown.
    pub scan_ground_z_m: f64,
    /// Highest ground under the orbits' circle, m; `ground_z_m` when unknown.
    pub orbit_ground_z_m: f64,
}

impl Footprint {
    /// From the views stage's target frame and the target's hull vertices.
    pub fn of(frame: &TargetFrame, hull_vertices_m: &[[f64; 3]]) -> Self {
        let pts: Vec<Point2<f64>> = hull_vertices_m
            .iter()
            .map(|v| Point2::new(v[0], v[1]))
            .collect();
        let mut polygon: Vec<[f64; 2]> = convex_hull_2d(&pts).iter().map(|p| [p.x, p.y]).collect();
        if polygon.len() < 3 {
            // A degenerate footprint: the bounding cylinder as a square.
            let (c, r) = (frame.axis_xy_m, frame.radius_m.max(0.5));
            polygon = vec![
                [c[0] - r, c[1] - r],
                [c[0] + r, c[1] - r],
                [c[0] + r, c[1] + r],
                [c[0] - r, c[1] + r],
            ];
        }
        Self {
            polygon_xy_m: polygon,
            ground_z_m: frame.ground_z_m,
            top_z_m: frame.z_range_m[1],
            centre_m: frame.centre_m,
            radius_m: frame.radius_m,
            axis_xy_m: frame.axis_xy_m,
            scan_ground_z_m: frame.ground_z_m,
            orbit_ground_z_m: frame.ground_z_m,
        }
    }

    /// The same footprint with the highest `ground` (height under x, y, m)
    /// along the structure scan's polygon and the orbits' circle of `p`,
    /// sampled every 0.25 m: what their lowest layer / orbit keeps
    /// `min_clearance_m` above.
    pub fn with_ground_under_paths(
        self,
        p: &BaselineParams,
        ground: impl Fn(f64, f64) -> f64,
    ) -> Self {
        let scan = offset_polygon(&self.polygon_xy_m, p.standoff_m);
        let r = orbit_radius_m(&self, p);
        let n = ((std::f64::consts::TAU * r / 0.25).ceil() as usize).clamp(64, 100_000);
        let circle: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                [
                    self.axis_xy_m[0] + r * a.cos(),
                    self.axis_xy_m[1] + r * a.sin(),
                ]
            })
            .collect();
        Self {
            scan_ground_z_m: highest_along(&scan, &ground).unwrap_or(self.scan_ground_z_m),
            orbit_ground_z_m: highest_along(&circle, &ground).unwrap_or(self.orbit_ground_z_m),
            ..self
        }
    }

    /// Height of the target above its ground, m.
    pub fn height_m(&self) -> f64 {
        (self.top_z_m - self.ground_z_m).max(0.0)
    }
}

/// The highest `ground` along the closed polygon `poly`, sampled every
/// 0.25 m (its vertices included); `None` without a finite value.
fn highest_along(poly: &[[f64; 2]], ground: &impl Fn(f64, f64) -> f64) -> Option<f64> {
    let n = poly.len();
    let mut best: Option<f64> = None;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let steps = ((len / 0.25).ceil() as usize).clamp(1, 100_000);
        for s in 0..steps {
            let f = s as f64 / steps as f64;
            let z = ground(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]));
            if z.is_finite() {
                best = Some(best.map_or(z, |m: f64| m.max(z)));
            }
        }
    }
    best
}

/// Andrew's monotone chain; counter-clockwise, no collinear points.
pub fn convex_hull_2d(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut p: Vec<Point2<f64>> = points
        .iter()
        .copied()
        .filter(|q| q.x.is_finite() && q.y.is_finite())
        .collect();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup_by(|a, b| (*a - *b).norm() < 1e-9);
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut lower: Vec<Point2<f64>> = Vec::new();
    for q in &p {
        while lower.len() >= 2
            && cross(&lower[lower.len() - 2], &lower[lower.len() - 1], q) <= 1e-12
        {
            lower.pop();
        }
        lower.push(*q);
    }
    let mut upper: Vec<Point2<f64>> = Vec::new();
    for q in p.iter().rev() {
        while upper.len() >= 2
            && cross(&upper[upper.len() - 2], &upper[upper.len() - 1], q) <= 1e-12
        {
            upper.pop();
        }
        upper.push(*q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Offsets a counter-clockwise convex polygon outward by `d_m` (mitred
/// corners: every edge moves d along its outward normal).
pub fn offset_polygon(polygon: &[[f64; 2]], d_m: f64) -> Vec<[f64; 2]> {
    let n = polygon.len();
    let p = |i: usize| Vector2::new(polygon[i % n][0], polygon[i % n][1]);
    let out_normal = |i: usize| {
        let e = p(i + 1) - p(i);
        Vector2::new(e.y, -e.x).normalize()
    };
    (0..n)
        .map(|i| {
            let n0 = out_normal(i + n - 1);
            let n1 = out_normal(i);
            let bis = (n0 + n1).normalize();
            let scale = d_m / bis.dot(&n1).max(0.2);
            let q = p(i) + bis * scale;
            [q.x, q.y]
        })
        .collect()
}

/// Survey spacing: (line spacing, trigger distance), m, at height `h_m` above
/// the surveyed surface for the given fields of view and overlaps.
pub fn survey_spacing_m(
    h_m: f64,
    hfov_rad: f64,
    vfov_rad: f64,
    front_overlap: f64,
    side_overlap: f64,
) -> (f64, f64) {
    let w = 2.0 * h_m * (hfov_rad / 2.0).tan();
    let hh = 2.0 * h_m * (vfov_rad / 2.0).tan();
    (w * (1.0 - side_overlap), hh * (1.0 - front_overlap))
}

fn down() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -1.0)
}

/// The lawnmower: lines along x (east) over the footprint's bounding box
/// plus margin, alternating direction, images every trigger distance.
pub fn survey(
    fp: &Footprint,
    p: &BaselineParams,
    hfov_rad: f64,
    vfov_rad: f64,
    home_m: Point3<f64>,
) -> Vec<Waypoint> {
    let alt = fp.top_z_m + p.survey_above_top_m;
    let h = alt - fp.ground_z_m;
    let (spacing, trigger) = survey_spacing_m(
        h,
        hfov_rad,
        vfov_rad,
        p.survey_front_overlap,
        p.survey_side_overlap,
    );
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for v in &fp.polygon_xy_m {
        for k in 0..2 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    let m = p.survey_margin_m;
    let (x0, x1, y0, y1) = (lo[0] - m, hi[0] + m, lo[1] - m, hi[1] + m);
    let lines = ((y1 - y0) / spacing).ceil().max(1.0) as usize + 1;
    let y_step = (y1 - y0) / (lines - 1).max(1) as f64;
    let shots = ((x1 - x0) / trigger).ceil().max(1.0) as usize + 1;
    let x_step = (x1 - x0) / (shots - 1).max(1) as f64;
    let mut wps = vec![home_waypoint(home_m, fp)];
    for li in 0..lines {
        let y = y0 + y_step * li as f64;
        for s in 0..shots {
            let si = if li % 2 == 0 { s } else { shots - 1 - s };
            wps.push(Waypoint {
                position_m: Point3::new(x0 + x_step * si as f64, y, alt),
                camera_dir: down(),
                image: true,
            });
        }
    }
    wps.push(home_waypoint(home_m, fp));
    wps
}

fn home_waypoint(home_m: Point3<f64>, fp: &Footprint) -> Waypoint {
    let c = Point3::from(fp.centre_m);
    let dir = Vector3::new(c.x - home_m.x, c.y - home_m.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    Waypoint {
        position_m: home_m,
        camera_dir: dir,
        image: false,
    }
}

/// The orbit radius: the target's bounding radius plus the standoff, m.
pub fn orbit_radius_m(fp: &Footprint, p: &BaselineParams) -> f64 {
    fp.radius_m + p.standoff_m
}

/// The orbit altitudes (ENU z, m), lowest first: each at least
/// `min_clearance_m` above the target's ground and above the highest ground
/// under the circle.
pub fn orbit_altitudes_m(fp: &Footprint, p: &BaselineParams) -> Vec<f64> {
    let floor = fp.ground_z_m.max(fp.orbit_ground_z_m) + p.min_clearance_m;
    p.orbit_fractions
        .iter()
        .map(|f| (fp.ground_z_m + f * fp.height_m()).max(floor))
        .collect()
}

/// Orbits at [`orbit_altitudes_m`], lowest first, each started at the
/// azimuth of home, one image every `orbit_step_rad`, the camera at the
/// target centre; climbs between orbits at that azimuth.
pub fn orbits(fp: &Footprint, p: &BaselineParams, home_m: Point3<f64>) -> Vec<Waypoint> {
    let r = orbit_radius_m(fp, p);
    let (ax, ay) = (fp.axis_xy_m[0], fp.axis_xy_m[1]);
    let c = Point3::from(fp.centre_m);
    let a0 = (home_m.y - ay).atan2(home_m.x - ax);
    let per = (std::f64::consts::TAU / p.orbit_step_rad).round().max(3.0) as usize;
    let mut wps = vec![home_waypoint(home_m, fp)];
    for z in orbit_altitudes_m(fp, p) {
        for k in 0..=per {
            let a = a0 + std::f64::consts::TAU * k as f64 / per as f64;
            let pos = Point3::new(ax + r * a.cos(), ay + r * a.sin(), z);
            wps.push(Waypoint {
                position_m: pos,
                camera_dir: (c - pos).normalize(),
                // The closing point repeats the first image.
                image: k < per,
            });
        }
    }
    wps.push(home_waypoint(home_m, fp));
    wps
}

/// Structure-scan layer altitudes (ENU z, m) and the trigger distance along
/// a layer, m. The lowest layer is half a layer step above the target's
/// ground (the images' lower edge at its foot), and at least
/// `min_clearance_m` above that ground and above the highest ground under
/// the path.
pub fn structure_layers(
    fp: &Footprint,
    p: &BaselineParams,
    hfov_rad: f64,
    vfov_rad: f64,
) -> (Vec<f64>, f64) {
    let d = p.standoff_m;
    let w = 2.0 * d * (hfov_rad / 2.0).tan();
    let hgt = 2.0 * d * (vfov_rad / 2.0).tan();
    let layer_step = hgt * (1.0 - p.structure_side_overlap);
    let trigger = w * (1.0 - p.structure_front_overlap);
    let z0 = (fp.ground_z_m + p.min_clearance_m.max(0.5 * layer_step))
        .max(fp.scan_ground_z_m + p.min_clearance_m);
    let z1 = fp.top_z_m;
    let count = (((z1 - z0) / layer_step).ceil().max(0.0) as usize) + 1;
    let step = if count > 1 {
        (z1 - z0) / (count - 1) as f64
    } else {
        0.0
    };
    ((0..count).map(|i| z0 + step * i as f64).collect(), trigger)
}

/// The structure scan: the footprint offset by the standoff, one loop per
/// layer from the bottom up, images every trigger distance along each edge
/// with the camera perpendicular to the edge, horizontal.
pub fn structure_scan(
    fp: &Footprint,
    p: &BaselineParams,
    hfov_rad: f64,
    vfov_rad: f64,
    home_m: Point3<f64>,
) -> Vec<Waypoint> {
    let poly = offset_polygon(&fp.polygon_xy_m, p.standoff_m);
    let n = poly.len();
    // Start at the vertex nearest home.
    let first = (0..n)
        .min_by(|&i, &j| {
            let di = (poly[i][0] - home_m.x).hypot(poly[i][1] - home_m.y);
            let dj = (poly[j][0] - home_m.x).hypot(poly[j][1] - home_m.y);
            di.total_cmp(&dj)
        })
        .unwrap_or(0);
    let (layers, trigger) = structure_layers(fp, p, hfov_rad, vfov_rad);
    let mut wps = vec![home_waypoint(home_m, fp)];
    for z in layers {
        for e in 0..n {
            let a = Vector2::from(poly[(first + e) % n]);
            let b = Vector2::from(poly[(first + e + 1) % n]);
            let edge = b - a;
            let len = edge.norm();
            if len < 1e-9 {
                continue;
            }
            let inward = Vector3::new(-edge.y, edge.x, 0.0) / len;
            let shots = (len / trigger).ceil().max(1.0) as usize;
            for s in 0..=shots {
                // The edge's end is the next edge's start: only the last edge
                // of a layer closes the loop.
                if s == shots && e + 1 < n {
                    continue;
                }
                let q = a + edge * (s as f64 / shots as f64);
                wps.push(Waypoint {
                    position_m: Point3::new(q.x, q.y, z),
                    camera_dir: inward,
                    image: s < shots,
                });
            }
        }
    }
    wps.push(home_waypoint(home_m, fp));
    wps
}
