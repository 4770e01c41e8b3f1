//! One row per segment of a closed-loop run: what the plant did and what the controller decided.

use hev_model::Mode;
use serde::{Deserialize, Serialize};

/// One segment of the trace (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    pub segment: usize,
    /// Position at the end of the segment, m.
    pub position_m: f64,
    pub altitude_m: f64,
    pub grade: f64,
    pub time_s: f64,
    pub speed_mps: f64,
    pub target_speed_mps: f64,
    pub soc: f64,
    pub gear: u8,
    pub mode: Mode,
    pub demand: f64,
    pub fuel_g: f64,
    pub cumulative_fuel_g: f64,
    pub engine_speed_rad_s: f64,
    pub engine_torque_nm: f64,
    pub motor_speed_rad_s: f64,
    pub motor_torque_nm: f64,
    pub battery_power_w: f64,
    pub brake_force_n: f64,
    pub plan_length: usize,
    pub plan_cost_g: f64,
    pub solve_time_s: f64,
    pub deadline_s: f64,
    pub deadline_missed: bool,
    pub evaluations: u64,
    pub known_ahead_m: f64,
    pub clipped: u16,
}
