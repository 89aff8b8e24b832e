//! WGS-84 geodesy: ECEF <-> geodetic, local east-north-up frames, azimuth/elevation.

use nalgebra::{Matrix3, Vector3};

use super::constants::{WGS84_A_M, WGS84_F};

/// First eccentricity squared of WGS-84.
const E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// Geodetic coordinates on WGS-84: latitude/longitude in radians, ellipsoidal height in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lla {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
}

impl Lla {
    pub fn from_deg(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        Lla {
            lat_rad: lat_deg.to_radians(),
            lon_rad: lon_deg.to_radians(),
            height_m,
        }
    }

    pub fn to_ecef(&self) -> Vector3<f64> {
        let (sl, cl) = self.lat_rad.sin_cos();
        let n = WGS84_A_M / (1.0 - E2 * sl * sl).sqrt();
        Vector3::new(
            (n + self.height_m) * cl * self.lon_rad.cos(),
            (n + self.height_m) * cl * self.lon_rad.sin(),
            (n * (1.0 - E2) + self.height_m) * sl,
        )
    }

    /// Geodetic coordinates of an ECEF point: Bowring's parametric-latitude start,
    /// refined until the latitude changes by less than 1e-12 rad (one or two steps
    /// near the Earth's surface; sub-millimetre everywhere).
    pub fn from_ecef(ecef_m: &Vector3<f64>) -> Self {
        let b = WGS84_A_M * (1.0 - WGS84_F);
        let ep2 = E2 / (1.0 - E2);
        let p = ecef_m.x.hypot(ecef_m.y);
        let lon = ecef_m.y.atan2(ecef_m.x);
        let (st, ct) = (ecef_m.z * WGS84_A_M).atan2(p * b).sin_cos();
        let mut lat = (ecef_m.z + ep2 * b * st * st * st).atan2(p - E2 * WGS84_A_M * ct * ct * ct);
        let mut h = 0.0;
        for _ in 0..5 {
            let (sl, cl) = lat.sin_cos();
            let n = WGS84_A_M / (1.0 - E2 * sl * sl).sqrt();
            h = if cl.abs() > 1e-10 {
                p / cl - n
            } else {
                ecef_m.z.abs() - n * (1.0 - E2)
            };
            let next = ecef_m.z.atan2(p * (1.0 - E2 * n / (n + h)));
            let done = (next - lat).abs() < 1e-12;
            lat = next;
            if done {
                break;
            }
        }
        Lla {
            lat_rad: lat,
            lon_rad: lon,
            height_m: h,
        }
    }

    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }

    pub fn lon_deg(&self) -> f64 {
        self.lon_rad.to_degrees()
    }
}

/// A local east-north-up frame anchored at an origin; remembers its origin so
/// vectors from different frames are not mixed by accident.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnuFrame {
    pub origin_ecef_m: Vector3<f64>,
    /// Rows: east, north, up unit vectors in ECEF.
    pub rot: Matrix3<f64>,
}

impl EnuFrame {
    pub fn at(origin_ecef_m: Vector3<f64>) -> Self {
        let lla = Lla::from_ecef(&origin_ecef_m);
        Self::at_lla(origin_ecef_m, &lla)
    }

    pub fn at_lla(origin_ecef_m: Vector3<f64>, lla: &Lla) -> Self {
        let (sl, cl) = lla.lat_rad.sin_cos();
        let (so, co) = lla.lon_rad.sin_cos();
        #[rustfmt::skip]
        let rot = Matrix3::new(
            -so,       co,      0.0,
            -sl * co, -sl * so, cl,
            cl * co,   cl * so, sl,
        );
        EnuFrame { origin_ecef_m, rot }
    }

    /// ENU components (m) of the ECEF point `p`, relative to the origin.
    pub fn enu_of_point(&self, p_ecef_m: &Vector3<f64>) -> Vector3<f64> {
        self.rot * (p_ecef_m - self.origin_ecef_m)
    }

    /// ENU components of an ECEF direction/difference vector.
    pub fn enu_of_vector(&self, v_ecef: &Vector3<f64>) -> Vector3<f64> {
        self.rot * v_ecef
    }

    /// Azimuth and elevation (rad) of the point `target` seen from the origin.
    pub fn az_el(&self, target_ecef_m: &Vector3<f64>) -> (f64, f64) {
        let enu = self.enu_of_point(target_ecef_m);
        let horiz = enu.x.hypot(enu.y);
        let mut az = enu.x.atan2(enu.y);
        if az < 0.0 {
            az += 2.0 * std::f64::consts::PI;
        }
        (az, enu.z.atan2(horiz))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ecef_geodetic_round_trip() {
        // ZIMM reference (PROVENANCE.md): 4331296.838, 567556.163, 4633134.116
        let x = Vector3::new(4_331_296.838, 567_556.163, 4_633_134.116);
        let lla = Lla::from_ecef(&x);
        assert!((lla.lat_deg() - 46.877_1).abs() < 1e-3, "{}", lla.lat_deg());
        assert!((lla.lon_deg() - 7.465_3).abs() < 1e-3, "{}", lla.lon_deg());
        assert!((lla.height_m - 956.4).abs() < 1.0, "{}", lla.height_m);
        assert!((lla.to_ecef() - x).norm() < 1e-6);
        // 3040 from RTKLIB's PROVENANCE: 35.1320571, 139.6243066, 73.908
        let p = Vector3::new(-3_978_241.958, 3_382_840.234, 3_649_900.853);
        let l = Lla::from_ecef(&p);
        assert!((l.lat_deg() - 35.132_057_1).abs() < 2e-7);
        assert!((l.lon_deg() - 139.624_306_6).abs() < 2e-7);
        assert!((l.height_m - 73.908).abs() < 2e-3);
        for (lat, lon, h) in [(89.999, 10.0, 100.0), (-90.0, 0.0, -50.0), (0.0, -179.0, 20_200_000.0)] {
            let q = Lla::from_deg(lat, lon, h).to_ecef();
            assert!((Lla::from_ecef(&q).to_ecef() - q).norm() < 1e-6);
        }
    }

    #[test]
    fn azimuth_elevation() {
        let o = Lla::from_deg(45.0, 10.0, 0.0);
        let f = EnuFrame::at_lla(o.to_ecef(), &o);
        let up = Lla::from_deg(45.0, 10.0, 1000.0).to_ecef();
        assert!((f.az_el(&up).1 - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        let north = Lla::from_deg(45.01, 10.0, 0.0).to_ecef();
        let (az, el) = f.az_el(&north);
        assert!(az.abs() < 1e-6 || (az - 2.0 * std::f64::consts::PI).abs() < 1e-6);
        assert!(el < 0.0 && el > -0.01);
    }
}
