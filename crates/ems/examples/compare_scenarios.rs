//! Runs every controller on the four thesis scenarios (v_entry 70, v_max 90, v_min 50 km/h) and
//! prints the comparison: `cargo run --release -p ems --example compare_scenarios`.

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::{DpController, DEFAULT_DP_GRID};
use ems::ecms::{tune_lambda, Ecms, Equivalence};
use ems::hev_problem::{segments_from, DemandLattice};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::{run_closed_loop, Controller, LoopConfig, Summary};
use hev_model::{Vehicle, VehicleState};

fn main() {
    let vehicle = Vehicle::ioniq().unwrap();
    for scenario in Scenario::ALL {
        // Thesis Figs. 31–34: SoC 70 % (hill, min 50 %) or 60 % (others).
        let (soc, soc_min) = match scenario {
            Scenario::Hill => (0.7, 0.5),
            Scenario::Ascent => (0.6, 0.4),
            _ => (0.6, 0.4),
        };
        let v = vehicle.with_soc_window(soc_min, 0.8).unwrap();
        let route = scenario.route(&ScenarioParams::default()).unwrap();
        let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
        let cfg = LoopConfig {
            soc_init: soc,
            ..Default::default()
        };
        let lattice = DemandLattice::default();
        let mut rows = Vec::new();
        let mut run = |c: &mut dyn Controller| {
            let t = std::time::Instant::now();
            let r = run_closed_loop(&v, &route, &speed, c, &cfg).unwrap();
            eprintln!("  {} took {:.2} s", r.controller, t.elapsed().as_secs_f64());
            rows.push(r.summary);
        };
        run(&mut RuleBased::new(v.clone(), RuleBasedParams::default()));
        let (lambda, runs) = tune_lambda(&v, &route, &speed, &cfg, lattice).unwrap();
        eprintln!("  ecms lambda {lambda:.3} after {runs} runs");
        run(&mut Ecms::new(
            v.clone(),
            Equivalence::Fixed(lambda),
            lattice,
        ));
        run(&mut Ecms::adaptive(v.clone(), lattice));
        run(&mut RecedingAbc::new(
            v.clone(),
            RecedingAbcConfig::default(),
        ));
        let segs = segments_from(
            &route.grade,
            &speed.target_mps[1..],
            50.0,
            speed.max_mps,
            speed.coast,
        );
        let init = VehicleState {
            speed_mps: speed.target_mps[0],
            soc,
            gear: 5,
        };
        let t = std::time::Instant::now();
        let mut dp = DpController::plan(&v, segs, init, soc, lattice, DEFAULT_DP_GRID).unwrap();
        eprintln!(
            "  dp solve {:.2} s, planned {:.1} g",
            t.elapsed().as_secs_f64(),
            dp.solution.cost
        );
        run(&mut dp);
        println!("== {}\n{}", scenario.name(), Summary::table(&rows));
    }
}
