//! DP carries the engaged gear: along its plan, every state it drives through is one its modes
//! stand for exactly, so its values are of states the car can be in (the shift inhibit makes the
//! next gear depend on the current one). With the nominal run's gear it is not so.

use abc_opt::dp::DpProblem;
use abc_opt::{DynamicProgramming, Problem};
use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::gear_modes::DpGear;
use ems::hev_problem::{route_segments, DemandLattice, DpGrid, HevProblem, Objective};
use hev_model::Vehicle;

/// Stages of DP's plan at which the state's gear is not its mode's gear.
fn gear_mismatches(gear: DpGear) -> (usize, f64) {
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.6, 0.8).unwrap();
    let route = Scenario::Descent
        .route(&ScenarioParams {
            section_length_m: 1000.0,
            ..Default::default()
        })
        .unwrap();
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
    let s0 = ems::initial_state(&v, &route, &speed, 0.6);
    let p = HevProblem::new(
        &v,
        route_segments(&route, &speed),
        s0,
        0.6,
        DemandLattice::default().lattice(),
    )
    .with_objective(Objective::CorrectedInBand)
    .with_dp(DpGrid {
        soc_points: 101,
        gear,
    })
    .with_prepared(Default::default());
    let plan = DynamicProgramming::default().solve(&p).unwrap();
    let lat = p.lattice();
    let mut s = p.initial_state();
    let mut mismatches = 0;
    for (i, &level) in plan.levels.iter().enumerate() {
        let mode = p.mode_of(i, &s);
        if p.grid_state_in_mode(i, 0, mode).gear != s.gear {
            mismatches += 1;
        }
        s = p.transition(i, &s, lat.value(usize::from(level))).next;
    }
    (mismatches, plan.cost - p.terminal_offset_g())
}

#[test]
fn dp_drives_only_through_gears_it_carries() {
    let (carried, carried_g) = gear_mismatches(DpGear::Carried);
    assert_eq!(carried, 0, "every state's gear has its mode");
    // The nominal gear is wrong wherever the plan drives electric in another gear.
    let (nominal, nominal_g) = gear_mismatches(DpGear::Nominal);
    assert!(nominal > 0, "the route makes the gear matter");
    assert!(carried_g <= nominal_g, "{carried_g} g vs {nominal_g} g");
}
