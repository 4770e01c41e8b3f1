//! The charge balance's reach: a balance no plan can meet is told apart from one a controller
//! missed, and the extreme plans bound where every controller ends.

mod common;

use common::shortened;
use ehorizon::{Route, Scenario, SpeedPlan};
use ems::charge_reach::end_soc_reach;
use ems::dp_controller::DpController;
use ems::hev_problem::{route_segments, DemandLattice, DpGrid};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::summary::DELTA_SOC_FLAG;
use ems::{initial_state, run_closed_loop, Controller, LoopConfig, Summary};
use hev_model::Vehicle;

fn hill() -> (Route, SpeedPlan) {
    shortened(Scenario::Hill)
}

fn dp(vehicle: &Vehicle, route: &Route, speed: &SpeedPlan, soc: f64) -> DpController {
    DpController::plan(
        vehicle,
        route_segments(route, speed),
        initial_state(vehicle, route, speed, soc),
        soc,
        DemandLattice::default(),
        DpGrid::soc(101),
    )
    .unwrap()
}

fn drive(
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    c: &mut dyn Controller,
    soc: f64,
) -> Summary {
    let cfg = LoopConfig {
        soc_init: soc,
        ..Default::default()
    };
    run_closed_loop(vehicle, route, speed, c, &cfg)
        .unwrap()
        .summary
}

#[test]
fn a_long_stop_at_the_trip_end_puts_the_balance_out_of_reach_for_every_controller() {
    let vehicle = Vehicle::ioniq().unwrap();
    let (route, mut speed) = hill();
    // Parked with the accessories on for 8 h 20 min (FASTSim's long-haul cycle ends so): they
    // drain the battery to SoC_min, where the engine starts to carry them.
    *speed.dwell_s.last_mut().unwrap() = 30_000.0;
    let soc = 0.6;
    let reach = end_soc_reach(
        &vehicle,
        &route,
        &speed,
        initial_state(&vehicle, &route, &speed, soc),
        1,
    );
    assert!(
        reach.highest < soc - DELTA_SOC_FLAG,
        "full generation ends at {}",
        reach.highest
    );
    let params = RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap();
    let rb = drive(
        &vehicle,
        &route,
        &speed,
        &mut RuleBased::new(vehicle.clone(), params),
        soc,
    );
    let d = drive(
        &vehicle,
        &route,
        &speed,
        &mut dp(&vehicle, &route, &speed, soc),
        soc,
    );
    for s in [&rb, &d] {
        assert!(s.delta_soc_flag, "{}: ends at {}", s.controller, s.soc_end);
        assert_eq!(s.soc_end_reach, Some(reach), "{}", s.controller);
        assert!(s.balance_out_of_reach(), "{}", s.controller);
        assert!(
            s.soc_end <= reach.highest + 1e-9,
            "{} ends at {} above full generation's {}",
            s.controller,
            s.soc_end,
            reach.highest
        );
    }
}

#[test]
fn the_extreme_plans_bound_where_dp_and_rule_based_end_and_admit_a_balance_they_meet() {
    let vehicle = Vehicle::ioniq().unwrap().with_soc_window(0.5, 0.8).unwrap();
    let (route, speed) = hill();
    let params = RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap();
    for soc in [0.55, 0.7] {
        let reach = end_soc_reach(
            &vehicle,
            &route,
            &speed,
            initial_state(&vehicle, &route, &speed, soc),
            1,
        );
        assert!(reach.admits(soc, DELTA_SOC_FLAG), "{reach:?} from {soc}");
        let d = drive(
            &vehicle,
            &route,
            &speed,
            &mut dp(&vehicle, &route, &speed, soc),
            soc,
        );
        let rb = drive(
            &vehicle,
            &route,
            &speed,
            &mut RuleBased::new(vehicle.clone(), params),
            soc,
        );
        for s in [&d, &rb] {
            assert!(
                (reach.lowest..=reach.highest).contains(&s.soc_end),
                "{} from {soc} ends at {}, outside {reach:?}",
                s.controller,
                s.soc_end
            );
            assert!(!s.balance_out_of_reach(), "{}", s.controller);
        }
        assert!(!d.delta_soc_flag, "dp from {soc} ends at {}", d.soc_end);
    }
}
