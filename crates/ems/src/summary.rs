//! Run summaries and the fair comparison: raw fuel, fuel corrected to ΔSoC = 0 by the energy
//! equivalence of [`crate::equivalence`], and a flag for runs whose |ΔSoC| exceeds 0.5 %-points.

use hev_model::units::fuel_l_per_100km;
use hev_model::Vehicle;
use serde::{Deserialize, Serialize};

use crate::charge_reach::SocReach;
use crate::equivalence::fuel_value_g;
use crate::trace::TraceRow;

/// |ΔSoC| above which a comparison flags the run.
pub const DELTA_SOC_FLAG: f64 = 0.005;

/// Replan latency statistics, ms.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Latency {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// What a run achieved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub controller: String,
    pub distance_m: f64,
    pub duration_s: f64,
    pub fuel_g: f64,
    pub fuel_l_per_100km: f64,
    /// SoC at the start, fraction 0–1 (in JSON: `soc_start_pct`, %).
    #[serde(rename = "soc_start_pct", with = "crate::report::pct")]
    pub soc_start: f64,
    /// SoC at the end, fraction 0–1 (in JSON: `soc_end_pct`, %).
    #[serde(rename = "soc_end_pct", with = "crate::report::pct")]
    pub soc_end: f64,
    /// Fuel corrected to ΔSoC = 0, g.
    pub fuel_corrected_g: f64,
    pub delta_soc_flag: bool,
    /// Where the balance was missed over a whole route: the end SoCs the extreme plans reach
    /// ([`crate::charge_reach`]), which say whether the band could be met at all.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soc_end_reach: Option<SocReach>,
    pub latency_ms: Latency,
    /// Median deadline per segment, ms.
    pub deadline_ms: f64,
    pub deadline_misses: usize,
    pub evaluations_per_replan: f64,
}

/// The `q` quantile (0–1) of ascending `sorted` values, nearest rank (0 when empty).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let idx = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[idx.min(sorted.len() - 1)]
}

impl Summary {
    /// Whether the run missed the charge balance where no plan could have met it: the band
    /// around the start SoC lies outside what the extreme plans reach.
    pub fn balance_out_of_reach(&self) -> bool {
        self.delta_soc_flag
            && self
                .soc_end_reach
                .is_some_and(|r| !r.admits(self.soc_start, DELTA_SOC_FLAG))
    }

    pub fn from_trace(
        vehicle: &Vehicle,
        controller: &str,
        soc_start: f64,
        trace: &[TraceRow],
    ) -> Self {
        let last = trace.last();
        let distance = last.map_or(0.0, |r| r.position_m);
        let fuel = last.map_or(0.0, |r| r.cumulative_fuel_g);
        let soc_end = last.map_or(soc_start, |r| r.soc);
        let mut lat: Vec<f64> = trace.iter().map(|r| r.solve_time_s * 1e3).collect();
        lat.sort_by(f64::total_cmp);
        let mut dl: Vec<f64> = trace.iter().map(|r| r.deadline_s * 1e3).collect();
        dl.sort_by(f64::total_cmp);
        let corrected = fuel + fuel_value_g(vehicle, soc_end - soc_start, soc_start);
        Summary {
            controller: controller.to_string(),
            distance_m: distance,
            duration_s: last.map_or(0.0, |r| r.time_s),
            fuel_g: fuel,
            fuel_l_per_100km: fuel_l_per_100km(fuel, distance),
            soc_start,
            soc_end,
            fuel_corrected_g: corrected,
            delta_soc_flag: (soc_end - soc_start).abs() > DELTA_SOC_FLAG,
            soc_end_reach: None,
            latency_ms: Latency {
                p50: percentile(&lat, 0.5),
                p99: percentile(&lat, 0.99),
                max: lat.last().copied().unwrap_or(0.0),
            },
            deadline_ms: percentile(&dl, 0.5),
            deadline_misses: trace.iter().filter(|r| r.deadline_missed).count(),
            evaluations_per_replan: if trace.is_empty() {
                0.0
            } else {
                trace.iter().map(|r| r.evaluations as f64).sum::<f64>() / trace.len() as f64
            },
        }
    }
}
