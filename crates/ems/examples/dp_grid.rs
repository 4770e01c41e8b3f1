//! DP's grid convergence: the four thesis scenarios solved on SoC grids of 201, 401, 801 and
//! 1601 points, with each plan's fuel at ΔSoC = 0 after driving it in the closed loop:
//! `cargo run --release -p ems --example dp_grid [VEHICLE]` (a shipped name or a TOML; default
//! the real car).

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::DpController;
use ems::hev_problem::{route_segments, DemandLattice, DpGrid};
use ems::{initial_state, run_closed_loop, LoopConfig};
use hev_model::Vehicle;

fn main() {
    let vehicle = match std::env::args().nth(1) {
        Some(v) => Vehicle::open(std::path::Path::new(&v)).unwrap(),
        None => Vehicle::ioniq().unwrap(),
    };
    println!(
        "| scenario | grid 201 g | grid 401 g | grid 801 g | grid 1601 g | 401 vs 801 | \
         801 vs 1601 | solve 401 s |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for scenario in [
        Scenario::Hill,
        Scenario::Valley,
        Scenario::Ascent,
        Scenario::Descent,
    ] {
        let route = scenario.route(&ScenarioParams::default()).unwrap();
        let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
        let cfg = LoopConfig {
            soc_init: 0.6,
            ..Default::default()
        };
        let segs = route_segments(&route, &speed);
        let s0 = initial_state(&vehicle, &route, &speed, 0.6);
        let mut fuel = Vec::new();
        let mut time = 0.0;
        for grid in [201, 401, 801, 1601] {
            let t = std::time::Instant::now();
            let mut dp = DpController::plan(
                &vehicle,
                segs.clone(),
                s0,
                0.6,
                DemandLattice::default(),
                DpGrid::soc(grid),
            )
            .unwrap();
            if grid == 401 {
                time = t.elapsed().as_secs_f64();
            }
            let r = run_closed_loop(&vehicle, &route, &speed, &mut dp, &cfg).unwrap();
            fuel.push(r.summary.fuel_corrected_g);
            eprintln!(
                "{} grid {grid}: raw {:.2} g, SoC end {:.3} %",
                scenario.name(),
                r.summary.fuel_g,
                r.summary.soc_end * 100.0
            );
        }
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:+.3} % | {:+.3} % | {time:.2} |",
            scenario.name(),
            fuel[0],
            fuel[1],
            fuel[2],
            fuel[3],
            (fuel[1] / fuel[2] - 1.0) * 100.0,
            (fuel[2] / fuel[3] - 1.0) * 100.0
        );
    }
}
