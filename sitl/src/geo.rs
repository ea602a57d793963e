//! Geodetic origin and the local tangent plane (NED, metres) around it.
//!
//! Uses the WGS84 meridional and prime-vertical radii of curvature at the origin, which is
//! accurate to centimetres within a few kilometres — the scale of a scan flight.
use nalgebra::Vector3;

const WGS84_A_M: f64 = 6_378_137.0;
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// A geodetic point: latitude and longitude in degrees (WGS84), altitude in metres AMSL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    /// Latitude, degrees, positive north.
    pub lat_deg: f64,
    /// Longitude, degrees, positive east.
    pub lon_deg: f64,
    /// Altitude above mean sea level, metres.
    pub alt_m: f64,
}

impl GeoPoint {
    /// Latitude in MAVLink's degE7 integer encoding.
    pub fn lat_deg_e7(&self) -> i32 {
        (self.lat_deg * 1e7).round() as i32
    }
    /// Longitude in MAVLink's degE7 integer encoding.
    pub fn lon_deg_e7(&self) -> i32 {
        (self.lon_deg * 1e7).round() as i32
    }
}

/// The origin of the local NED frame (the vehicle's home).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoOrigin {
    /// The origin point.
    pub point: GeoPoint,
    r_north_m: f64,
    r_east_m: f64,
}

impl GeoOrigin {
    /// An origin at `point`.
    pub fn new(point: GeoPoint) -> Self {
        let phi = point.lat_deg.to_radians();
        let s2 = phi.sin().powi(2);
        let rn = WGS84_A_M / (1.0 - WGS84_E2 * s2).sqrt();
        let rm = rn * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2);
        Self {
            point,
            r_north_m: rm + point.alt_m,
            r_east_m: (rn + point.alt_m) * phi.cos(),
        }
    }

    /// Local NED position (metres from the origin, down positive) to a geodetic point.
    pub fn to_geo(&self, ned_m: &Vector3<f64>) -> GeoPoint {
        GeoPoint {
            lat_deg: self.point.lat_deg + (ned_m.x / self.r_north_m).to_degrees(),
            lon_deg: self.point.lon_deg + (ned_m.y / self.r_east_m).to_degrees(),
            alt_m: self.point.alt_m - ned_m.z,
        }
    }

    /// A geodetic point to local NED metres.
    pub fn to_ned(&self, p: &GeoPoint) -> Vector3<f64> {
        Vector3::new(
            (p.lat_deg - self.point.lat_deg).to_radians() * self.r_north_m,
            (p.lon_deg - self.point.lon_deg).to_radians() * self.r_east_m,
            self.point.alt_m - p.alt_m,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_scale() {
        let o = GeoOrigin::new(GeoPoint {
            lat_deg: 47.6550,
            lon_deg: -122.3080,
            alt_m: 30.0,
        });
        let ned = Vector3::new(123.4, -56.7, -20.0);
        let g = o.to_geo(&ned);
        assert!((g.alt_m - 50.0).abs() < 1e-9);
        let back = o.to_ned(&g);
        assert!((back - ned).norm() < 1e-6);
        // One arc-minute of latitude is about 1852 m.
        let n = o.to_ned(&GeoPoint {
            lat_deg: 47.6550 + 1.0 / 60.0,
            ..o.point
        });
        assert!((n.x - 1853.0).abs() < 5.0, "{}", n.x);
    }
}
