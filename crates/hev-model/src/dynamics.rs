//! Longitudinal dynamics over a segment (thesis eq. 21–27) in the distance domain.
//!
//! Within a segment the acceleration is constant, so v² is linear in distance: the segment time is
//! 2L/(v_i + v_{i+1}), the distance-average of v² is (v_i² + v_{i+1}²)/2 and the distance-average
//! of v is ⅔·(v_i² + v_i·v_{i+1} + v_{i+1}²)/(v_i + v_{i+1}), which makes the road-load work
//! F = A + B·v + C·v² over the segment exact. The road grade is rise over run (tan α).

use crate::vehicle::Vehicle;

/// Grade-dependent forces on the vehicle, N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadForces {
    /// Speed-independent road load A·cos α (thesis eq. 21: c_roll·m·g·cos α).
    pub rolling_n: f64,
    /// Gradient resistance m·g·sin α (eq. 22), negative downhill.
    pub slope_n: f64,
    /// Linear road-load coefficient B, N/(m/s) (0 in the thesis' physical form).
    pub linear_k: f64,
    /// Quadratic road-load coefficient C, N/(m/s)² (eq. 23: F_aero = ½ρS_xC_x·v²).
    pub aero_k: f64,
}

/// Distance-average speed over a segment of constant acceleration from `v0` to `v1`, m/s.
#[inline]
pub fn distance_mean_speed(v0: f64, v1: f64) -> f64 {
    let s = v0 + v1;
    if s <= 0.0 {
        return 0.0;
    }
    (2.0 / 3.0) * (v0 * v0 + v0 * v1 + v1 * v1) / s
}

impl RoadForces {
    /// Road load without the grade's component at steady speed `v`, N.
    #[inline]
    pub fn resistance_n(&self, speed_mps: f64) -> f64 {
        self.rolling_n + self.linear_k * speed_mps + self.aero_k * speed_mps * speed_mps
    }

    /// Mean road load (without grade) over a segment from `v0` to `v1`, N (exact for the kinematics).
    #[inline]
    pub fn mean_resistance_n(&self, v0: f64, v1: f64) -> f64 {
        self.rolling_n
            + self.linear_k * distance_mean_speed(v0, v1)
            + self.aero_k * 0.5 * (v0 * v0 + v1 * v1)
    }
}

impl Vehicle {
    /// Road-load and gradient forces for a grade (rise/run).
    #[inline]
    pub fn road_forces(&self, grade: f64) -> RoadForces {
        let inv = 1.0 / (1.0 + grade * grade).sqrt();
        let (sin_a, cos_a) = (grade * inv, inv);
        let rl = &self.road_load;
        RoadForces {
            rolling_n: rl.a_n * cos_a,
            slope_n: self.mass_kg * self.gravity_m_s2 * sin_a,
            linear_k: rl.b_n_per_mps,
            aero_k: rl.c_n_per_mps2,
        }
    }

    /// Total resistance at steady speed `v` on `grade`, N (road load + gradient).
    pub fn resistance_n(&self, speed_mps: f64, grade: f64) -> f64 {
        let f = self.road_forces(grade);
        // Summed in the thesis' order, the linear term last: bit for bit the thesis form at B = 0.
        f.rolling_n + f.slope_n + f.aero_k * speed_mps * speed_mps + f.linear_k * speed_mps
    }

    /// Traction force at the wheels needed to go from `v0` to `v1` over `length_m`, N (eq. 24).
    #[inline]
    pub fn traction_force_n(&self, f: &RoadForces, v0: f64, v1: f64, length_m: f64) -> f64 {
        let a = (v1 * v1 - v0 * v0) / (2.0 * length_m);
        let v2_mean = 0.5 * (v0 * v0 + v1 * v1);
        self.mass_kg * a
            + f.rolling_n
            + f.slope_n
            + f.aero_k * v2_mean
            + f.linear_k * distance_mean_speed(v0, v1)
    }

    /// End speed squared reached with a constant traction force over `length_m` (exact for this
    /// kinematics; may be negative when the vehicle cannot make it). With a linear road-load term
    /// the mean speed depends on the end speed: a few fixed-point steps settle it (the term is
    /// small against the inertia, so each step gains two digits or more).
    #[inline]
    pub fn end_speed_sq(&self, f: &RoadForces, v0: f64, traction_n: f64, length_m: f64) -> f64 {
        let m2l = self.mass_kg / (2.0 * length_m);
        let k2 = 0.5 * f.aero_k;
        let base = v0 * v0 * (m2l - k2) + traction_n - f.rolling_n - f.slope_n;
        let mut u = (base - f.linear_k * v0) / (m2l + k2);
        if f.linear_k != 0.0 {
            for _ in 0..4 {
                if u < 0.0 {
                    break;
                }
                let v_mean = distance_mean_speed(v0, u.sqrt());
                let next = (base - f.linear_k * v_mean) / (m2l + k2);
                let settled = (next - u).abs() <= 1e-12 * u.max(1.0);
                u = next;
                if settled {
                    break;
                }
            }
        }
        u
    }
}
