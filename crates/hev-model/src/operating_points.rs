//! The reference operating points the step is timed and profiled at (criterion's
//! `model_step`, `hevmpc bench`'s `step_ns`, the `step_loop` profiling example), so that every
//! figure quoted for "the step" means the same cases: 70 km/h in 4th gear at 60 % SoC on 50 m
//! segments.

use crate::step_types::{Segment, VehicleState};

/// One operating point: an entry state, a motor demand and a segment.
#[derive(Debug, Clone, Copy)]
pub struct OperatingPoint {
    /// Name used in reports (`flat_cruise`, `climb_boost`, …).
    pub name: &'static str,
    pub state: VehicleState,
    pub demand: f64,
    pub segment: Segment,
}

/// Flat cruise on the engine alone, an 8 % climb with boost 0.5, flat with generation −0.3,
/// and an 8 % descent coasting with regeneration.
pub fn reference_points() -> [OperatingPoint; 4] {
    let cruise = Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: 70.0 / 3.6,
        max_speed_mps: 25.0,
        coast: true,
        dwell_s: 0.0,
    };
    let state = VehicleState::new(70.0 / 3.6, 0.6, 4);
    let point = |name, demand, segment| OperatingPoint {
        name,
        state,
        demand,
        segment,
    };
    [
        point("flat_cruise", 0.0, cruise),
        point(
            "climb_boost",
            0.5,
            Segment {
                grade: 0.08,
                target_speed_mps: 19.0,
                ..cruise
            },
        ),
        point("flat_generation", -0.3, cruise),
        point(
            "descent_regeneration",
            0.0,
            Segment {
                grade: -0.08,
                target_speed_mps: 20.0,
                ..cruise
            },
        ),
    ]
}
