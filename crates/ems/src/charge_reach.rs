//! Whether a trip's charge balance can be met at all: the end SoCs of the two extreme plans,
//! full generation on every segment and full boost on every segment, driven by the plant over
//! the whole route. A run that misses the ±0.5 %-point band where even the most-charging plan
//! ends below it (a long stop at the trip's end that the accessories drain to SoC_min, as on
//! FASTSim's long-haul cycle) has met an impossible target, not failed it: the summary says which.
//!
//! The extremes start at full demand on the first segment, without the slew limit a controller's
//! ramp obeys. They are the model's full demand, not a proven optimum: the tests check that DP's
//! and the rule-based controller's ends lie between them.

use ehorizon::{Route, SpeedPlan};
use hev_model::{Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use crate::closed_loop::drive_segment;

/// The end SoCs the extreme plans reach, fractions 0–1 (in JSON: %).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SocReach {
    /// End SoC of full boost (demand +1) on every segment.
    #[serde(rename = "lowest_pct", with = "crate::report::pct")]
    pub lowest: f64,
    /// End SoC of full generation (demand −1) on every segment.
    #[serde(rename = "highest_pct", with = "crate::report::pct")]
    pub highest: f64,
}

impl SocReach {
    /// Whether an end within `band` of `target` lies between the extremes.
    pub fn admits(&self, target: f64, band: f64) -> bool {
        target >= self.lowest - band && target <= self.highest + band
    }
}

/// The end SoCs of full boost and of full generation on every segment of `route`, from
/// `initial`, driven as the closed loop's plant drives (`substeps` per segment).
pub fn end_soc_reach(
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    initial: VehicleState,
    substeps: usize,
) -> SocReach {
    let end_soc = |demand: f64| {
        let mut state = initial;
        for i in 0..route.segment_count() {
            state = drive_segment(vehicle, route, speed, i, substeps, &state, demand)
                .0
                .next;
        }
        state.soc
    };
    SocReach {
        lowest: end_soc(1.0),
        highest: end_soc(-1.0),
    }
}
