//! A production-style rule-based controller in the spirit of thesis §5.5 (Ricardo IGNITE's
//! "Parallel Hybrid Vehicle Controller"), using only what such a controller knows: SoC, the
//! driver's demand and the engine speed — no horizon.
//!
//! Driver demand d = traction power the next segment needs / engine's maximum power. Fuzzy ramps
//! (0 → 1 between two breakpoints) are combined by product:
//! - boost = ramp↑(d; boost_demand) · ramp↑(SoC; boost_soc) · boost_max;
//! - EV at low demand: demand 1 (the motor covers the request) when d < ev_demand_max,
//!   SoC > ev_soc_min and speed < ev_speed_max;
//! - generation = gen_max · ramp↓(SoC; gen_soc) · ramp↓(d; gen_demand) · [engine speed in window];
//! - charge balancing = surplus_max · ramp↑(SoC; target + surplus_soc) while driving: spends charge
//!   above the trip's target (e.g. regenerated on a descent), as the thesis had to add by hand (§6.3);
//! - motor demand = the largest of boost, EV and balancing, minus generation.
//!
//! Series regeneration (limited by SoC_max), friction brakes for the rest, engine idle and the
//! hybrid clutch are the vehicle model's. Parameters live in a TOML file
//! (`data/controllers/rule-based.toml`).

use std::path::Path;

use hev_model::units::{kmh_to_mps, rpm_to_rad_s};
use hev_model::Vehicle;
use serde::{Deserialize, Serialize};

use crate::controller::{Controller, Decision, Observation};

/// Rule-based parameters (fractions unless the name says otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleBasedParams {
    pub boost_demand_lo: f64,
    pub boost_demand_hi: f64,
    /// SoC ramp for boost, relative to the vehicle's SoC_min (offsets, fractions).
    pub boost_soc_lo_above_min: f64,
    pub boost_soc_hi_above_min: f64,
    pub boost_max: f64,
    pub ev_demand_max: f64,
    pub ev_soc_min: f64,
    pub ev_speed_max_kmh: f64,
    /// SoC ramp for generation, relative to the trip's SoC target (offsets below it).
    pub gen_soc_full_below_target: f64,
    pub gen_soc_none_below_target: f64,
    pub gen_demand_lo: f64,
    pub gen_demand_hi: f64,
    pub gen_max: f64,
    pub gen_engine_speed_min_rpm: f64,
    pub gen_engine_speed_max_rpm: f64,
    /// SoC ramp (offsets above the trip's target) for spending surplus charge.
    pub surplus_soc_lo_above_target: f64,
    pub surplus_soc_hi_above_target: f64,
    pub surplus_max: f64,
}

impl Default for RuleBasedParams {
    fn default() -> Self {
        RuleBasedParams {
            boost_demand_lo: 0.35,
            boost_demand_hi: 0.65,
            boost_soc_lo_above_min: 0.0,
            boost_soc_hi_above_min: 0.15,
            boost_max: 1.0,
            ev_demand_max: 0.06,
            ev_soc_min: 0.55,
            ev_speed_max_kmh: 60.0,
            gen_soc_full_below_target: 0.05,
            gen_soc_none_below_target: 0.0,
            gen_demand_lo: 0.25,
            gen_demand_hi: 0.45,
            gen_max: 0.4,
            gen_engine_speed_min_rpm: 1500.0,
            gen_engine_speed_max_rpm: 3300.0,
            surplus_soc_lo_above_target: 0.0,
            surplus_soc_hi_above_target: 0.02,
            surplus_max: 0.6,
        }
    }
}

/// Why a rule-based file was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
}

/// The shipped tuning's text (`data/controllers/rule-based.toml`), embedded at build time.
pub const SHIPPED_TOML: &str = include_str!("../../../data/controllers/rule-based.toml");
/// How the shipped tuning is named in errors and metadata.
pub const SHIPPED_SOURCE: &str = "shipped:controllers/rule-based.toml";

impl RuleBasedParams {
    /// The source tree's copy of the shipped tuning file, found relative to this crate (for tools and tests).
    pub fn default_path() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/controllers/rule-based.toml")
    }

    /// `path`, or the shipped tuning (embedded in the program) when none is given.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ParamsError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::shipped(),
        }
    }

    /// The shipped tuning, `data/controllers/rule-based.toml`, from the copy embedded at build time.
    pub fn shipped() -> Result<Self, ParamsError> {
        Self::parse(SHIPPED_TOML, SHIPPED_SOURCE)
    }

    pub fn load(path: &Path) -> Result<Self, ParamsError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ParamsError::File {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &file)
    }

    /// Parses and checks a tuning TOML; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ParamsError> {
        let file = file.to_string();
        let p: RuleBasedParams = toml::from_str(text).map_err(|e| ParamsError::File {
            file: file.clone(),
            message: e.to_string(),
        })?;
        for (name, lo, hi) in [
            ("boost_demand", p.boost_demand_lo, p.boost_demand_hi),
            (
                "boost_soc",
                p.boost_soc_lo_above_min,
                p.boost_soc_hi_above_min,
            ),
            ("gen_demand", p.gen_demand_lo, p.gen_demand_hi),
            (
                "gen_engine_speed",
                p.gen_engine_speed_min_rpm,
                p.gen_engine_speed_max_rpm,
            ),
            (
                "surplus_soc",
                p.surplus_soc_lo_above_target,
                p.surplus_soc_hi_above_target,
            ),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ParamsError::File {
                    file,
                    message: format!("`{name}` ramp must have lo < hi, got {lo} and {hi}"),
                });
            }
        }
        Ok(p)
    }
}

/// 0 below `lo`, 1 above `hi`, linear between.
fn ramp_up(x: f64, lo: f64, hi: f64) -> f64 {
    ((x - lo) / (hi - lo)).clamp(0.0, 1.0)
}

pub struct RuleBased {
    vehicle: Vehicle,
    pub params: RuleBasedParams,
    engine_max_power_w: f64,
}

impl RuleBased {
    pub fn new(vehicle: Vehicle, params: RuleBasedParams) -> Self {
        let e = &vehicle.engine();
        let axis = e.max_torque.axis().points().to_vec();
        let engine_max_power_w = axis
            .iter()
            .map(|&w| w * e.max_torque.eval(w))
            .fold(0.0, f64::max);
        RuleBased {
            vehicle,
            params,
            engine_max_power_w,
        }
    }
}

impl Controller for RuleBased {
    fn name(&self) -> &str {
        "rule-based"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let p = &self.params;
        let v = &self.vehicle;
        let s = obs.state;
        let grade = obs.horizon.first().copied().flatten().unwrap_or(0.0);
        let target = obs.targets_mps.first().copied().unwrap_or(s.speed_mps);
        let forces = v.road_forces(grade);
        let f = v.traction_force_n(&forces, s.speed_mps, target, obs.segment_length_m);
        let v_mean = 0.5 * (s.speed_mps + target);
        let d = (f * v_mean / self.engine_max_power_w).max(0.0);
        let soc_min = v.battery().soc_min;
        let boost = p.boost_max
            * ramp_up(d, p.boost_demand_lo, p.boost_demand_hi)
            * ramp_up(
                s.soc,
                soc_min + p.boost_soc_lo_above_min,
                soc_min + p.boost_soc_hi_above_min,
            );
        let ev = if f > 0.0
            && d < p.ev_demand_max
            && s.soc > p.ev_soc_min
            && s.speed_mps < kmh_to_mps(p.ev_speed_max_kmh)
        {
            1.0
        } else {
            0.0
        };
        let w_e = v.input_speed_rad_s(s.speed_mps, s.gear as usize);
        let speed_ok = w_e >= rpm_to_rad_s(p.gen_engine_speed_min_rpm)
            && w_e <= rpm_to_rad_s(p.gen_engine_speed_max_rpm);
        let gen = if f > 0.0 && speed_ok {
            p.gen_max
                * (1.0
                    - ramp_up(
                        s.soc,
                        obs.soc_target - p.gen_soc_full_below_target,
                        obs.soc_target - p.gen_soc_none_below_target,
                    ))
                * (1.0 - ramp_up(d, p.gen_demand_lo, p.gen_demand_hi))
        } else {
            0.0
        };
        let surplus = if f > 0.0 {
            p.surplus_max
                * ramp_up(
                    s.soc,
                    obs.soc_target + p.surplus_soc_lo_above_target,
                    obs.soc_target + p.surplus_soc_hi_above_target,
                )
        } else {
            0.0
        };
        let demand = (boost.max(ev).max(surplus) - gen).clamp(-1.0, 1.0);
        Decision {
            demand,
            ..Default::default()
        }
    }
}
