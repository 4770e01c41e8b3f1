//! Building a controller by name for a recorded route.

use anyhow::bail;
use ehorizon::{Route, SpeedPlan};
use ems::dp_controller::{DpController, DEFAULT_DP_GRID};
use ems::ecms::{tune_lambda, Ecms, Equivalence};
use ems::hev_problem::{route_segments, DemandLattice};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::thesis_strategy::ThesisStrategy;
use ems::{Controller, LoopConfig};
use hev_model::Vehicle;

/// Controller names accepted by `--controller`.
pub const NAMES: [&str; 6] = ["abc", "thesis", "rule-based", "ecms", "ecms-adaptive", "dp"];

/// What a controller was built with (for trace metadata).
pub struct Built {
    pub controller: Box<dyn Controller>,
    pub parameters: String,
}

#[allow(clippy::too_many_arguments)]
pub fn build(
    name: &str,
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    cfg: &LoopConfig,
    seed: u64,
    rule_based: &RuleBasedParams,
    abc: &RecedingAbcConfig,
) -> anyhow::Result<Built> {
    let lattice = DemandLattice::default();
    Ok(match name {
        "abc" => {
            let mut c = *abc;
            c.abc.seed = seed;
            let parameters = format!("{c:?}");
            Built {
                controller: Box::new(RecedingAbc::new(vehicle.clone(), c)),
                parameters,
            }
        }
        "thesis" => {
            let segs = route_segments(route, speed);
            let s0 = ems::initial_state(vehicle, route, speed, cfg.soc_init);
            let t = ThesisStrategy::plan(
                vehicle,
                &segs,
                s0,
                cfg.soc_target.unwrap_or(cfg.soc_init),
                seed,
            );
            let parameters = format!(
                "thesis Fig. 23: nPop 50/20, maxIt 50, step 0.01; {} transitions",
                t.evaluations
            );
            Built {
                controller: Box::new(t),
                parameters,
            }
        }
        "rule-based" => Built {
            controller: Box::new(RuleBased::new(vehicle.clone(), *rule_based)),
            parameters: format!("{rule_based:?}"),
        },
        "ecms" => {
            let (lambda, runs) = tune_lambda(vehicle, route, speed, cfg, lattice)?;
            Built {
                controller: Box::new(Ecms::new(
                    vehicle.clone(),
                    Equivalence::Fixed(lambda),
                    lattice,
                )),
                parameters: format!("lambda {lambda:.4} (bisection, {runs} runs)"),
            }
        }
        "ecms-adaptive" => Built {
            controller: Box::new(Ecms::adaptive(vehicle.clone(), lattice)),
            parameters: "lambda0 2.5, kp 30".into(),
        },
        "dp" => {
            let segs = route_segments(route, speed);
            let s0 = ems::initial_state(vehicle, route, speed, cfg.soc_init);
            let target = cfg.soc_target.unwrap_or(cfg.soc_init);
            let dp = DpController::plan(vehicle, segs, s0, target, lattice, DEFAULT_DP_GRID)?;
            Built {
                controller: Box::new(dp),
                parameters: format!("SoC grid {DEFAULT_DP_GRID}, lattice {lattice:?}"),
            }
        }
        other => bail!(
            "unknown controller `{other}`; choose one of {}",
            NAMES.join(", ")
        ),
    })
}
