//! Reproduces thesis Table 15: every controller on the four scenarios with the thesis' best
//! combination (v_entry 70, v_max 90, v_min 50 km/h) and SoC settings of Figs. 31–34, printed as a
//! Markdown table: `cargo run --release -p ems --example compare_scenarios [VEHICLE_TOML]`
//! (default: the thesis profile, which Table 15 is about; give
//! `data/vehicles/ioniq-hybrid-2020/vehicle.toml` for the real car).

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::{DpController, DEFAULT_DP_GRID};
use ems::ecms::{tune_equivalence, Ecms};
use ems::hev_problem::{route_segments, DemandLattice, DpGrid};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::thesis_strategy::ThesisStrategy;
use ems::{initial_state, run_closed_loop, Controller, LoopConfig, Summary};
use hev_model::Vehicle;

fn main() {
    let vehicle = match std::env::args().nth(1) {
        Some(path) => Vehicle::load(path).unwrap(),
        None => Vehicle::ioniq_thesis().unwrap(),
    };
    let rb = RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap();
    // (scenario, SoC_init, SoC_min, thesis MATLAB new controller g, thesis rule-based g)
    let cases = [
        (Scenario::Hill, 0.7, 0.5, 254.9, 295.0),
        (Scenario::Valley, 0.6, 0.6, 257.0, 291.8),
        (Scenario::Ascent, 0.6, 0.4, 364.5, 403.4),
        (Scenario::Descent, 0.6, 0.6, 128.2, 150.0),
    ];
    println!("| scenario | controller | fuel g | SoC end % | fuel at ΔSoC=0 g | vs DP | vs rule-based | replan p99 ms | thesis g |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for (scenario, soc, soc_min, thesis_new, thesis_rb) in cases {
        let v = vehicle.with_soc_window(soc_min, 0.8).unwrap();
        let route = scenario.route(&ScenarioParams::default()).unwrap();
        let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
        let cfg = LoopConfig {
            soc_init: soc,
            ..Default::default()
        };
        let lattice = DemandLattice::default();
        let segs = route_segments(&route, &speed);
        let s0 = initial_state(&v, &route, &speed, soc);
        let (equivalence, _) = tune_equivalence(&v, &route, &speed, &cfg, lattice).unwrap();
        let mut controllers: Vec<Box<dyn Controller>> = vec![
            Box::new(ThesisStrategy::plan(&v, &segs, s0, soc, 1)),
            Box::new(RuleBased::new(v.clone(), rb)),
            Box::new(Ecms::new(v.clone(), equivalence, lattice)),
            Box::new(Ecms::adaptive(v.clone(), lattice)),
            Box::new(RecedingAbc::new(v.clone(), RecedingAbcConfig::default())),
            Box::new(
                DpController::plan(
                    &v,
                    segs.clone(),
                    s0,
                    soc,
                    lattice,
                    DpGrid::soc(DEFAULT_DP_GRID),
                )
                .unwrap(),
            ),
        ];
        let rows: Vec<Summary> = controllers
            .iter_mut()
            .map(|c| {
                run_closed_loop(&v, &route, &speed, c.as_mut(), &cfg)
                    .unwrap()
                    .summary
            })
            .collect();
        let dp = rows[5].fuel_corrected_g;
        let rbc = rows[1].fuel_corrected_g;
        for r in &rows {
            let thesis = match r.controller.as_str() {
                "thesis" => format!("{thesis_new}"),
                "rule-based" => format!("{thesis_rb}"),
                _ => String::new(),
            };
            println!(
                "| {} | {} | {:.1} | {:.2} | {:.1} | {:+.2} % | {:+.2} % | {:.1} | {} |",
                scenario.name(),
                r.controller,
                r.fuel_g,
                r.soc_end * 100.0,
                r.fuel_corrected_g,
                (r.fuel_corrected_g / dp - 1.0) * 100.0,
                (r.fuel_corrected_g / rbc - 1.0) * 100.0,
                r.latency_ms.p99,
                thesis
            );
        }
        eprintln!("{}: ecms {equivalence:?}", scenario.name());
    }
}
