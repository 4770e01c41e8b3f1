//! Building a controller by name for a recorded route.

use ehorizon::{Route, SpeedPlan};
use ems::dp_controller::DpController;
use ems::ecms::{tune_equivalence, Ecms, Equivalence};
use ems::hev_problem::{route_segments, DemandLattice};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::thesis_strategy::ThesisStrategy;
use ems::{Controller, LoopConfig};
use hev_model::Vehicle;

/// The controllers a replay can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerKind {
    /// Receding-horizon ABC over the eHorizon (the product controller).
    Abc,
    /// The reference thesis' strategy (one ABC plan for the whole route, Fig. 23).
    Thesis,
    /// Production-style rules, charge-sustaining.
    RuleBased,
    /// ECMS with the equivalence factor tuned for charge balance on the route.
    Ecms,
    /// ECMS with a SoC-feedback equivalence factor (no route knowledge).
    EcmsAdaptive,
    /// Dynamic programming over the whole route (the yardstick).
    Dp,
    /// Dynamic programming over the ABC's horizon at every segment (optimiser vs information).
    RhDp,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 7] = [
        ControllerKind::Abc,
        ControllerKind::Thesis,
        ControllerKind::RuleBased,
        ControllerKind::Ecms,
        ControllerKind::EcmsAdaptive,
        ControllerKind::Dp,
        ControllerKind::RhDp,
    ];

    /// The name on the command line, in summaries and traces.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Abc => "abc",
            ControllerKind::Thesis => "thesis",
            ControllerKind::RuleBased => "rule-based",
            ControllerKind::Ecms => "ecms",
            ControllerKind::EcmsAdaptive => "ecms-adaptive",
            ControllerKind::Dp => "dp",
            ControllerKind::RhDp => "rh-dp",
        }
    }

    /// The controller called `name` (as in a sweep grid file).
    pub fn parse(name: &str) -> anyhow::Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                anyhow::anyhow!("controller `{name}` is not one of {}", names.join(", "))
            })
    }
}

/// What a controller was built with (for trace metadata).
pub struct Built {
    pub controller: Box<dyn Controller>,
    pub parameters: String,
}

#[allow(clippy::too_many_arguments)]
pub fn build(
    kind: ControllerKind,
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    cfg: &LoopConfig,
    seed: u64,
    rule_based: &RuleBasedParams,
    abc: &RecedingAbcConfig,
    dp: crate::settings::DpSettings,
) -> anyhow::Result<Built> {
    let dp_grid = dp.grid;
    let lattice = DemandLattice::default();
    Ok(match kind {
        ControllerKind::Abc => {
            let mut c = *abc;
            c.abc.seed = seed;
            let parameters = format!("{c:?}");
            Built {
                controller: Box::new(RecedingAbc::new(vehicle.clone(), c)),
                parameters,
            }
        }
        ControllerKind::Thesis => {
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
        ControllerKind::RuleBased => Built {
            controller: Box::new(RuleBased::new(vehicle.clone(), *rule_based)),
            parameters: format!("{rule_based:?}"),
        },
        ControllerKind::Ecms => {
            let (equivalence, runs) = tune_equivalence(vehicle, route, speed, cfg, lattice)?;
            Built {
                controller: Box::new(Ecms::new(vehicle.clone(), equivalence, lattice)),
                parameters: match equivalence {
                    Equivalence::Fixed(l) => format!("lambda {l:.4} (bisection, {runs} runs)"),
                    Equivalence::Tuned { lambda0, kp } | Equivalence::Adaptive { lambda0, kp } => {
                        format!(
                            "lambda0 {lambda0:.4}, kp {kp} (no fixed lambda balances the route; \
                             bisection, {runs} runs)"
                        )
                    }
                },
            }
        }
        ControllerKind::EcmsAdaptive => Built {
            controller: Box::new(Ecms::adaptive(vehicle.clone(), lattice)),
            parameters: "lambda0 2.5, kp 30".into(),
        },
        ControllerKind::Dp => {
            let segs = route_segments(route, speed);
            let s0 = ems::initial_state(vehicle, route, speed, cfg.soc_init);
            let target = cfg.soc_target.unwrap_or(cfg.soc_init);
            // A bar for solves long enough to wait for (drawn only on a terminal).
            let bar = indicatif::ProgressBar::new(0);
            if segs.len() < 2000 {
                bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
            } else {
                bar.set_style(
                    indicatif::ProgressStyle::with_template(
                        "DP {bar:40} {percent} %, {elapsed} elapsed, ETA {eta}",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
            }
            let planned = DpController::plan_refined(
                vehicle,
                segs,
                s0,
                target,
                lattice,
                dp_grid,
                dp.refine,
                dp.solver(),
                &mut abc_opt::DpWorkspace::new(),
                &mut |done, total| {
                    bar.set_length(total as u64);
                    bar.set_position(done as u64);
                },
            )
            .map_err(|e| match e {
                abc_opt::dp::DpError::TooLarge { .. } => anyhow::anyhow!(
                    "dp: {e} (--dp-memory-mb {}); more memory, fewer SoC points (--dp-grid {}) \
                     or --dp-gear nominal (about a third of the memory and time, but then not a \
                     strict bound) make it fit",
                    dp.memory_limit_bytes >> 20,
                    dp_grid.soc_points
                ),
                e => anyhow::anyhow!("dp: {e}"),
            })?;
            bar.finish_and_clear();
            let storage = planned.storage;
            // Said where the limit binds (more memory would buy time); checkpoints chosen as
            // faster than a whole table that fits are the trace's parameters' business.
            if storage.checkpoint_levels > 1 && storage.whole_table_bytes > dp.memory_limit_bytes {
                // In the flag's unit, MB of 2^20 bytes, so that the two compare.
                eprintln!(
                    "dp: value layers {:.0} MB in {} checkpoint levels (every {} stages; \
                     recomputing ≈ {:.2} backward passes' worth) to fit --dp-memory-mb {}",
                    storage.bytes as f64 / (1u64 << 20) as f64,
                    storage.checkpoint_levels,
                    storage.stride,
                    storage.recompute_passes,
                    dp.memory_limit_bytes >> 20
                );
            }
            // The plan's cost after the whole-window solve and after each tube pass.
            let costs: Vec<String> = planned
                .solution
                .convergence
                .iter()
                .map(|c| format!("{:.3}", c.best_cost))
                .collect();
            Built {
                parameters: format!(
                    "SoC grid {}, gear {:?}, value layers {:.0} MB in {} checkpoint level(s), \
                     tube passes {} × {} points (plan cost {} g), lattice {lattice:?}",
                    dp_grid.soc_points,
                    dp_grid.gear,
                    planned.storage.bytes as f64 / 1e6,
                    planned.storage.checkpoint_levels,
                    dp.refine.passes,
                    dp.refine.points,
                    costs.join(" → ")
                ),
                controller: Box::new(planned),
            }
        }
        ControllerKind::RhDp => {
            let c = ems::receding_dp::RecedingDpConfig {
                deadline_s: abc.deadline_s,
                grid: ems::hev_problem::DpGrid {
                    gear: dp_grid.gear,
                    ..ems::hev_problem::DpGrid::soc(ems::receding_dp::RH_DP_GRID)
                },
                ..Default::default()
            };
            Built {
                controller: Box::new(ems::receding_dp::RecedingDp::new(vehicle.clone(), c)),
                parameters: format!("{c:?}"),
            }
        }
    })
}
