//! The thesis' brute-force experiment (§5.4.3.2, Table 11): the hill climb alone (2 km at 8 %) in
//! 8 segments of 250 m, v_entry 80 → v_min 50 km/h (v_max 100, v_exit 80), SoC 0.8 with SoC_min 0.2,
//! motor demand in {0, 0.2, …, 1} with no slew limit, fuel only: 6⁸ = 1 679 616 trajectories.

use ehorizon::{CruiseParams, Route, SpeedPlan};
use hev_model::Vehicle;

use crate::hev_problem::{route_segments, HevProblem};

/// The climb route and its speed plan.
pub fn climb() -> (Route, SpeedPlan) {
    let route = Route::from_sections("table11", "thesis Table 11", &[(2000.0, 0.08)], 0.0, 250.0)
        .expect("valid");
    let speed = SpeedPlan::cruise(
        &route,
        &CruiseParams::from_kmh(80.0, 80.0, 50.0, 100.0).expect("valid"),
    )
    .expect("valid");
    (route, speed)
}

/// The brute-force problem on `vehicle` (its SoC window is set to 0.2–0.8 here).
pub fn problem(vehicle: &Vehicle) -> (Vehicle, Route, SpeedPlan) {
    let v = vehicle.with_soc_window(0.2, 0.8).expect("valid window");
    let (route, speed) = climb();
    (v, route, speed)
}

/// Builds the `HevProblem` for a vehicle prepared by [`problem`].
pub fn hev_problem<'a>(v: &'a Vehicle, route: &Route, speed: &SpeedPlan) -> HevProblem<'a> {
    let segs = route_segments(route, speed);
    let s0 = crate::initial_state(v, route, speed, 0.8);
    let lattice = abc_opt::Lattice::new(0.0, 1.0, 0.2, None).expect("valid");
    HevProblem::new(v, segs, s0, 0.8, lattice)
        .fuel_only()
        .with_prepared(Default::default())
}
