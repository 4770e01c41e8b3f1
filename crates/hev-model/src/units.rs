//! Unit conversions used at the edges (files, CLI). Everything inside the model is SI.

use std::f64::consts::PI;

/// rad/s per rpm.
pub const RAD_S_PER_RPM: f64 = PI / 30.0;

/// Converts revolutions per minute to rad/s.
#[inline]
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * RAD_S_PER_RPM
}

/// Converts rad/s to revolutions per minute.
#[inline]
pub fn rad_s_to_rpm(rad_s: f64) -> f64 {
    rad_s / RAD_S_PER_RPM
}

/// Converts km/h to m/s.
#[inline]
pub fn kmh_to_mps(kmh: f64) -> f64 {
    kmh / 3.6
}

/// Converts m/s to km/h.
#[inline]
pub fn mps_to_kmh(mps: f64) -> f64 {
    mps * 3.6
}

/// Gasoline density used to report fuel volume, kg/m³ (EN 228 reference 745 kg/m³).
pub const GASOLINE_DENSITY_KG_M3: f64 = 745.0;

/// Converts fuel mass in grams over a distance in metres to litres per 100 km.
pub fn fuel_l_per_100km(fuel_g: f64, distance_m: f64) -> f64 {
    if distance_m <= 0.0 {
        return 0.0;
    }
    let litres = fuel_g / GASOLINE_DENSITY_KG_M3; // g / (kg/m³) = L
    litres * 100_000.0 / distance_m
}
