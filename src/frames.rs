//! Frames: the one place where the planning frame (local ENU about the
//! mission origin) is converted to what MAVLink speaks (local NED, WGS84
//! lat/lon in degE7, altitudes relative to home or AMSL).
//!
//! - ENU ↔ NED (positions, velocities, accelerations): `(e, n, u) ↔ (n, e, −u)`;
//!   the map is its own inverse.
//! - Yaw: `yaw_ned = π/2 − yaw_enu`, wrapped to (−π, π]; also its own inverse.
//!   Yaw rate: `ψ̇_ned = −ψ̇_enu` (NED z points down).
//! - Local ENU ↔ WGS84: exact, through ECEF. Geodetic → ECEF is closed form;
//!   ECEF → geodetic iterates Bowring's latitude formula to machine precision
//!   (a few iterations, sub-millimetre anywhere outside the poles' 1 m core).
//!   The ENU axes are those of the tangent plane at the origin (x east, y
//!   north, z up along the ellipsoid normal).
//! - Altitudes: the origin's `alt_m` is the height of local z = 0 above mean sea
//!   level. No geoid model is applied: WGS84 ellipsoidal height and AMSL are
//!   treated as the same number (the same convention as the autopilot's home,
//!   which is all a relative mission depends on). Relative altitude is height
//!   above the origin (home), i.e. `alt_amsl − origin.alt_m`.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Point3, Vector3};

use serde::{Deserialize, Serialize};

/// The geodetic origin of the local ENU planning frame (WGS84).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Origin {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Altitude of the local frame's z = 0, metres above mean sea level (AMSL).
    pub alt_m: f64,
}

impl Default for Origin {
    fn default() -> Self {
        // The University of Washington quad, Seattle: where the thesis flew.
        Self {
            lat_deg: 47.6573,
            lon_deg: -122.3076,
            alt_m: 50.0,
        }
    }
}

/// WGS84 semi-major axis, metres.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS84 first eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// Wraps an angle to (−π, π], radians.
pub fn wrap_pi(a_rad: f64) -> f64 {
    let mut a = (a_rad + PI).rem_euclid(2.0 * PI) - PI;
    if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// ENU vector (position, velocity or acceleration) → NED. Self-inverse.
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// NED vector → ENU. Self-inverse.
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// ENU point → NED point (both about the same origin).
pub fn enu_point_to_ned(p: &Point3<f64>) -> Point3<f64> {
    Point3::from(enu_to_ned(&p.coords))
}

/// NED point → ENU point.
pub fn ned_point_to_enu(p: &Point3<f64>) -> Point3<f64> {
    Point3::from(ned_to_enu(&p.coords))
}

/// ENU heading (counter-clockwise from east) → NED heading (clockwise from
/// north), radians, wrapped to (−π, π].
pub fn yaw_enu_to_ned(yaw_enu_rad: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_enu_rad)
}

/// NED heading → ENU heading, radians, wrapped to (−π, π].
pub fn yaw_ned_to_enu(yaw_ned_rad: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_ned_rad)
}

/// ENU yaw rate (about up) → NED yaw rate (about down), rad/s.
pub fn yaw_rate_enu_to_ned(rate_enu_rad_s: f64) -> f64 {
    -rate_enu_rad_s
}

/// NED heading in degrees [0, 360) as mission items and CONDITION_YAW want it.
pub fn yaw_ned_deg_0_360(yaw_ned_rad: f64) -> f64 {
    let d = yaw_ned_rad.to_degrees().rem_euclid(360.0);
    if d >= 360.0 {
        0.0
    } else {
        d
    }
}

/// Degrees → degE7 integer (rounded), as MAVLink INT messages carry lat/lon.
pub fn deg_to_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// degE7 integer → degrees.
pub fn e7_to_deg(e7: i32) -> f64 {
    f64::from(e7) * 1e-7
}

/// A WGS84 position.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Geodetic {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Altitude above mean sea level, metres (ellipsoidal height; see module doc).
    pub alt_amsl_m: f64,
}

/// Which altitude a MAVLink global position carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AltitudeFrame {
    /// Metres above the origin / home (MAV_FRAME_GLOBAL_RELATIVE_ALT).
    Relative,
    /// Metres above mean sea level (MAV_FRAME_GLOBAL).
    Amsl,
}

/// The local ENU tangent frame at a geodetic origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    origin: Geodetic,
    origin_ecef_m: Vector3<f64>,
    /// Rows: east, north, up unit vectors in ECEF.
    ecef_to_enu: Matrix3<f64>,
}

fn geodetic_to_ecef(g: &Geodetic) -> Vector3<f64> {
    let (lat, lon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians());
    let (sl, cl) = lat.sin_cos();
    let (so, co) = lon.sin_cos();
    let n = WGS84_A_M / (1.0 - WGS84_E2 * sl * sl).sqrt();
    let h = g.alt_amsl_m;
    Vector3::new(
        (n + h) * cl * co,
        (n + h) * cl * so,
        (n * (1.0 - WGS84_E2) + h) * sl,
    )
}

fn ecef_to_geodetic(p: &Vector3<f64>) -> Geodetic {
    let lon = p.y.atan2(p.x);
    let r = (p.x * p.x + p.y * p.y).sqrt();
    let mut lat = p.z.atan2(r * (1.0 - WGS84_E2));
    let mut h = 0.0;
    for _ in 0..8 {
        let sl = lat.sin();
        let n = WGS84_A_M / (1.0 - WGS84_E2 * sl * sl).sqrt();
        h = if lat.cos().abs() > 1e-9 {
            r / lat.cos() - n
        } else {
            p.z.abs() - n * (1.0 - WGS84_E2)
        };
        lat = p.z.atan2(r * (1.0 - WGS84_E2 * n / (n + h)));
    }
    Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        alt_amsl_m: h,
    }
}

impl LocalFrame {
    /// The tangent frame at `origin` (local z = 0 at `origin.alt_amsl_m`).
    pub fn new(origin: Geodetic) -> Self {
        let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
        let (sl, cl) = lat.sin_cos();
        let (so, co) = lon.sin_cos();
        #[rustfmt::skip]
        let ecef_to_enu = Matrix3::new(
            -so,       co,      0.0,
            -sl * co, -sl * so, cl,
             cl * co,  cl * so, sl,
        );
        Self {
            origin,
            origin_ecef_m: geodetic_to_ecef(&origin),
            ecef_to_enu,
        }
    }

    /// The tangent frame at a mission's origin.
    pub fn from_origin(o: &Origin) -> Self {
        Self::new(Geodetic {
            lat_deg: o.lat_deg,
            lon_deg: o.lon_deg,
            alt_amsl_m: o.alt_m,
        })
    }

    /// The origin.
    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    /// Local ENU point (m) → WGS84.
    pub fn enu_to_geodetic(&self, p_enu_m: &Point3<f64>) -> Geodetic {
        let ecef = self.origin_ecef_m + self.ecef_to_enu.transpose() * p_enu_m.coords;
        ecef_to_geodetic(&ecef)
    }

    /// WGS84 → local ENU point (m).
    pub fn geodetic_to_enu(&self, g: &Geodetic) -> Point3<f64> {
        Point3::from(self.ecef_to_enu * (geodetic_to_ecef(g) - self.origin_ecef_m))
    }

    /// The altitude of `g` in `frame`: AMSL as is, or relative to the origin.
    pub fn altitude_m(&self, g: &Geodetic, frame: AltitudeFrame) -> f64 {
        match frame {
            AltitudeFrame::Amsl => g.alt_amsl_m,
            AltitudeFrame::Relative => g.alt_amsl_m - self.origin.alt_amsl_m,
        }
    }

    /// AMSL altitude from an altitude given in `frame`.
    pub fn altitude_amsl_m(&self, alt_m: f64, frame: AltitudeFrame) -> f64 {
        match frame {
            AltitudeFrame::Amsl => alt_m,
            AltitudeFrame::Relative => alt_m + self.origin.alt_amsl_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn uw() -> LocalFrame {
        LocalFrame::new(Geodetic {
            lat_deg: 47.6573,
            lon_deg: -122.3076,
            alt_amsl_m: 50.0,
        })
    }

    #[test]
    fn axes_and_yaw_conventions() {
        // East in ENU is y (east) in NED; up is −z.
        let v = enu_to_ned(&Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(v, Vector3::new(2.0, 1.0, -3.0));
        // Facing east: ENU yaw 0 = NED yaw 90°. Facing north: ENU 90° = NED 0.
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
        // Facing west: ENU π → NED −90° (270° in mission degrees).
        assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
        assert!((yaw_ned_deg_0_360(yaw_enu_to_ned(PI)) - 270.0).abs() < 1e-9);
    }

    #[test]
    fn a_point_100_m_north_is_0_0009_degrees_north() {
        let f = uw();
        let g = f.enu_to_geodetic(&Point3::new(0.0, 100.0, 0.0));
        // Meridian radius of curvature at 47.66°: M ≈ 6 370 354 m → 100 m ≈ 8.99413e-4°.
        assert!((g.lat_deg - 47.6573 - 8.99413e-4).abs() < 1e-8, "{g:?}");
        assert!((g.lon_deg + 122.3076).abs() < 1e-12);
        // The tangent plane curves away from the ellipsoid: 100 m out, ~0.8 mm higher.
        assert!((g.alt_amsl_m - 50.0 - 7.85e-4).abs() < 5e-5, "{g:?}");
    }

    proptest! {
        #[test]
        fn enu_ned_round_trip(x in -1e4f64..1e4, y in -1e4f64..1e4, z in -1e4f64..1e4) {
            let v = Vector3::new(x, y, z);
            prop_assert_eq!(ned_to_enu(&enu_to_ned(&v)), v);
        }

        #[test]
        fn yaw_round_trip(yaw in -10.0f64..10.0) {
            let back = yaw_ned_to_enu(yaw_enu_to_ned(yaw));
            prop_assert!(wrap_pi(back - yaw).abs() < 1e-12);
            let ned = yaw_enu_to_ned(yaw);
            prop_assert!(ned > -PI && ned <= PI);
        }

        #[test]
        fn local_geodetic_round_trip(
            lat in -80.0f64..80.0, lon in -180.0f64..180.0, alt in -100.0f64..3000.0,
            e in -5000.0f64..5000.0, n in -5000.0f64..5000.0, u in -200.0f64..500.0,
        ) {
            let f = LocalFrame::new(Geodetic { lat_deg: lat, lon_deg: lon, alt_amsl_m: alt });
            let p = Point3::new(e, n, u);
            let back = f.geodetic_to_enu(&f.enu_to_geodetic(&p));
            prop_assert!((back - p).norm() < 1e-6, "{:?} -> {:?}", p, back);
            let o = f.enu_to_geodetic(&Point3::origin());
            prop_assert!((o.lat_deg - lat).abs() < 1e-10 && (o.alt_amsl_m - alt).abs() < 1e-6);
        }

        #[test]
        fn altitude_frames_round_trip(alt in -100.0f64..500.0) {
            let f = uw();
            let g = Geodetic { lat_deg: 47.0, lon_deg: -122.0, alt_amsl_m: alt };
            let rel = f.altitude_m(&g, AltitudeFrame::Relative);
            prop_assert!((rel - (alt - 50.0)).abs() < 1e-12);
            prop_assert!((f.altitude_amsl_m(rel, AltitudeFrame::Relative) - alt).abs() < 1e-9);
        }

        #[test]
        fn e7_round_trip_is_within_half_a_unit(deg in -180.0f64..180.0) {
            prop_assert!((e7_to_deg(deg_to_e7(deg)) - deg).abs() <= 0.5e-7 + 1e-15);
        }
    }
}
