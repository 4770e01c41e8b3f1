//! The trip's first plan: warm replans only polish it, so where it puts the charge decides the
//! trip. On the real car's descent (8 km, inside one horizon) the cold colony alone put it in
//! the wrong place for seeds 1 and 3 (+0.64 / +0.86 % above DP); the coarse DP that seeds the
//! cold colony is what keeps every seed at DP. DP, refined in a tube around its plan
//! (`ems::dp_tube`), must stay the bound: the whole-window grid alone ended 0.04 % above the
//! colony's best plan here.

use ehorizon::{CruiseParams, Route, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::DpController;
use ems::hev_problem::{route_segments, DemandLattice, DpGrid};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::{run_closed_loop, LoopConfig};
use hev_model::{Vehicle, VehicleState};

/// The real car on the descent, SoC 60 % and SoC_min 60 %: a trip that must end where it starts,
/// at the bottom of its window.
fn descent_from_soc_min() -> (Vehicle, Route, SpeedPlan, LoopConfig) {
    let vehicle = Vehicle::ioniq().unwrap().with_soc_window(0.6, 0.8).unwrap();
    let route = Scenario::Descent.route(&ScenarioParams::default()).unwrap();
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
    let cfg = LoopConfig {
        soc_init: 0.6,
        ..Default::default()
    };
    (vehicle, route, speed, cfg)
}

#[test]
fn every_seed_plans_the_descent_as_dp_does() {
    let (vehicle, route, speed, cfg) = descent_from_soc_min();
    let init = VehicleState::new(speed.target_mps[0], 0.6, 5);
    let mut dp = DpController::plan(
        &vehicle,
        route_segments(&route, &speed),
        init,
        0.6,
        DemandLattice::default(),
        DpGrid::soc(401),
    )
    .unwrap();
    let dp = run_closed_loop(&vehicle, &route, &speed, &mut dp, &cfg)
        .unwrap()
        .summary
        .fuel_corrected_g;
    for seed in [1, 3] {
        let mut c = RecedingAbcConfig {
            // The evaluation budget stops the colonies, not the machine's speed.
            deadline_s: Some(60.0),
            ..Default::default()
        };
        c.abc.seed = seed;
        let abc = run_closed_loop(
            &vehicle,
            &route,
            &speed,
            &mut RecedingAbc::new(vehicle.clone(), c),
            &cfg,
        )
        .unwrap()
        .summary;
        assert!(
            (abc.soc_end - 0.6).abs() < 0.005,
            "seed {seed}: ends at SoC {}",
            abc.soc_end
        );
        // Without the DP seed: +0.77 / +0.99 % above the whole-window DP (401 points, 54.233 g);
        // with it +0.00 / +0.11 % above this one (its tube passes: 54.211 g).
        assert!(
            abc.fuel_corrected_g <= dp * 1.002,
            "seed {seed}: abc {} g, dp {dp} g",
            abc.fuel_corrected_g
        );
        // Without the tube passes DP is 54.233 g, 0.04 % above seed 1's 54.211 g.
        assert!(
            dp <= abc.fuel_corrected_g * 1.0001,
            "seed {seed}: dp {dp} g is not a bound on abc {} g",
            abc.fuel_corrected_g
        );
    }
}

#[test]
fn a_cold_plan_that_overruns_its_deadline_is_still_driven() {
    // A board too slow for any replan: every one misses its deadline, and the loop applies what
    // the plan it has says. The trip's first plan is kept although it overran, so the car drives
    // it (one lattice step per segment at most) instead of holding the demand at zero.
    let (vehicle, route, speed, cfg) = descent_from_soc_min();
    let c = RecedingAbcConfig {
        deadline_s: Some(1e-9),
        ..Default::default()
    };
    let run = run_closed_loop(
        &vehicle,
        &route,
        &speed,
        &mut RecedingAbc::new(vehicle.clone(), c),
        &cfg,
    )
    .unwrap();
    assert!(run.trace.iter().all(|r| r.deadline_missed));
    let step = DemandLattice::default().step;
    let moving = run.trace.iter().filter(|r| r.demand.abs() > 1e-9).count();
    assert!(
        moving > run.trace.len() / 4,
        "{moving} of {} segments with a demand",
        run.trace.len()
    );
    for w in run.trace.windows(2) {
        assert!(
            (w[1].demand - w[0].demand).abs() <= step + 1e-9,
            "segment {}: {} after {}",
            w[1].segment,
            w[1].demand,
            w[0].demand
        );
    }
}
