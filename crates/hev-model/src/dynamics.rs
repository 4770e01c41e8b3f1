//! Longitudinal dynamics over a segment (thesis eq. 21–27) in the distance domain.
//!
//! Within a segment the acceleration is constant, so v² is linear in distance: the segment time is
//! 2L/(v_i + v_{i+1}) and the distance-average of v² is (v_i² + v_{i+1}²)/2, which makes the aero
//! work over the segment exact. The road grade is rise over run (tan α).

use crate::vehicle::Vehicle;

/// Grade-dependent forces on the vehicle, N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadForces {
    /// Rolling resistance c_roll·m·g·cos α (eq. 21).
    pub rolling_n: f64,
    /// Gradient resistance m·g·sin α (eq. 22), negative downhill.
    pub slope_n: f64,
    /// Aerodynamic coefficient ½ρS_xC_x, N/(m/s)² (eq. 23: F_aero = k·v²).
    pub aero_k: f64,
}

impl Vehicle {
    /// Rolling and gradient forces for a grade (rise/run) and the aero coefficient.
    #[inline]
    pub fn road_forces(&self, grade: f64) -> RoadForces {
        let inv = 1.0 / (1.0 + grade * grade).sqrt();
        let (sin_a, cos_a) = (grade * inv, inv);
        let mg = self.mass_kg * self.gravity_m_s2;
        RoadForces {
            rolling_n: self.rolling_resistance * mg * cos_a,
            slope_n: mg * sin_a,
            aero_k: 0.5 * self.air_density_kg_m3 * self.frontal_area_m2 * self.drag_coefficient,
        }
    }

    /// Total resistance at steady speed `v` on `grade`, N (rolling + aero + gradient).
    pub fn resistance_n(&self, speed_mps: f64, grade: f64) -> f64 {
        let f = self.road_forces(grade);
        f.rolling_n + f.slope_n + f.aero_k * speed_mps * speed_mps
    }

    /// Traction force at the wheels needed to go from `v0` to `v1` over `length_m`, N (eq. 24).
    #[inline]
    pub fn traction_force_n(&self, f: &RoadForces, v0: f64, v1: f64, length_m: f64) -> f64 {
        let a = (v1 * v1 - v0 * v0) / (2.0 * length_m);
        let v2_mean = 0.5 * (v0 * v0 + v1 * v1);
        self.mass_kg * a + f.rolling_n + f.slope_n + f.aero_k * v2_mean
    }

    /// End speed squared reached with a constant traction force over `length_m` (exact for this
    /// kinematics; may be negative when the vehicle cannot make it).
    #[inline]
    pub fn end_speed_sq(&self, f: &RoadForces, v0: f64, traction_n: f64, length_m: f64) -> f64 {
        let m2l = self.mass_kg / (2.0 * length_m);
        let k2 = 0.5 * f.aero_k;
        (v0 * v0 * (m2l - k2) + traction_n - f.rolling_n - f.slope_n) / (m2l + k2)
    }
}
