//! What several of these tests build their routes from.

use ehorizon::{CruiseParams, Route, Scenario, ScenarioParams, SpeedPlan};
use hev_model::Segment;

/// A 50 m segment ending at `kmh` (coasting allowed up to 3 m/s above it) on `grade`, with a
/// stop of `dwell_s` s at its end.
#[allow(dead_code)] // not every test that shares this module builds its own segments
pub fn segment(grade: f64, kmh: f64, dwell_s: f64) -> Segment {
    Segment {
        length_m: 50.0,
        grade,
        target_speed_mps: kmh / 3.6,
        max_speed_mps: kmh / 3.6 + 3.0,
        coast: true,
        dwell_s,
    }
}

/// The thesis scenario `s` with 800 m sections (about 4 km), cruised at the thesis' speeds.
#[allow(dead_code)] // not every test that shares this module drives a scenario
pub fn shortened(s: Scenario) -> (Route, SpeedPlan) {
    let route = s
        .route(&ScenarioParams {
            section_length_m: 800.0,
            ..Default::default()
        })
        .unwrap();
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
    (route, speed)
}
