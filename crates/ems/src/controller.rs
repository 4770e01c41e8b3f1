//! The controller interface.

use hev_model::VehicleState;
use serde::{Deserialize, Serialize};

/// What a controller sees before a segment.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    pub state: VehicleState,
    /// Index of the segment about to be driven.
    pub segment: usize,
    pub position_m: f64,
    pub segment_length_m: f64,
    /// Grade (rise/run) of the segments ahead as rebuilt from the horizon messages, starting with
    /// the next one; None where unknown.
    pub horizon: &'a [Option<f64>],
    /// Speed targets at the nodes ahead (node 0 = end of the next segment), m/s, as many as
    /// `horizon` has entries.
    pub targets_mps: &'a [f64],
    /// Standstill at the end of each segment ahead, s (stops), as many as `targets_mps`.
    pub dwell_s: &'a [f64],
    /// Highest coasting speed, m/s, and whether free coasting is allowed.
    pub max_speed_mps: f64,
    pub coast: bool,
    /// SoC the trip must end at (charge-sustaining target).
    pub soc_target: f64,
    /// Whether the horizon's last segment is the trip's last (where the charge balance applies);
    /// false when the trip goes on beyond what is known, or its end is not known at all.
    pub trip_ends_in_horizon: bool,
}

/// A controller's decision and what it cost to make it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Motor demand for the next segment, in [−1, 1].
    pub demand: f64,
    /// Planned demand over the horizon (first = `demand`), if the controller plans.
    pub plan: Vec<f64>,
    /// Planned fuel over the horizon incl. terminal penalty, g.
    pub plan_cost_g: f64,
    pub solve_time_s: f64,
    pub deadline_s: f64,
    pub deadline_missed: bool,
    pub evaluations: u64,
}

/// The part of a whole-route plan a decision reports: from `segment`, as far as the horizon
/// reaches (a pre-planned controller's plan over the rest of the route would make every trace
/// quadratic in the route's length).
pub fn plan_ahead(plan: &[f64], obs: &Observation<'_>) -> Vec<f64> {
    let end = (obs.segment + obs.horizon.len().max(1)).min(plan.len());
    plan.get(obs.segment..end)
        .map(<[f64]>::to_vec)
        .unwrap_or_default()
}

/// Observe, decide the next segment.
pub trait Controller {
    fn name(&self) -> &str;
    fn decide(&mut self, obs: &Observation<'_>) -> Decision;
    /// Hands a decision back once its caller is done with it, so that a planner can reuse its
    /// plan's buffer for the next decision (no allocation per replan). Optional for callers;
    /// the default drops it.
    fn recycle(&mut self, _decision: Decision) {}
}
