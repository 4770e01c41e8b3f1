//! A receding horizon that ends before the trip: the observation says so, the planners value the
//! SoC left by its SoC-dependent worth there instead of holding it to the target, and the trip
//! still ends charge-balanced.

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::equivalence::{continuing_value_g, fuel_value_g, RECHARGE_EFFICIENCY, USE_EQUIVALENCE};
use ems::hev_problem::{route_segments, DemandLattice, HevProblem, HorizonEnd};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::{initial_state, run_closed_loop, Controller, Decision, LoopConfig, Observation};
use hev_model::Vehicle;

fn vehicle() -> Vehicle {
    Vehicle::ioniq().unwrap().with_soc_window(0.3, 0.8).unwrap()
}

/// The hill scenario, 12 km: longer than the 8 km horizon.
fn long_hill() -> (ehorizon::Route, SpeedPlan) {
    let route = Scenario::Hill
        .route(&ScenarioParams {
            section_length_m: 3000.0,
            ..Default::default()
        })
        .unwrap();
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
    (route, speed)
}

#[test]
fn continuing_value_is_zero_at_the_target_and_its_rate_runs_from_recharge_to_use() {
    let v = vehicle();
    let b = v.battery();
    let target = 0.6;
    assert_eq!(continuing_value_g(&v, target, target), 0.0);
    // Decreasing in SoC: less charge left costs more, more earns more.
    let mut last = f64::INFINITY;
    for k in 0..=50 {
        let soc = b.soc_min + (b.soc_max - b.soc_min) * k as f64 / 50.0;
        let value = continuing_value_g(&v, soc, target);
        assert!(
            value < last,
            "not decreasing at SoC {soc}: {value} after {last}"
        );
        last = value;
    }
    // The marginal worth of charge: the deficit rate at SoC_min, the use rate at SoC_max, as
    // the same equivalence prices them (one tenth of a %-point either side).
    let h = 0.001;
    let marginal = |soc: f64| {
        (continuing_value_g(&v, soc - h / 2.0, target)
            - continuing_value_g(&v, soc + h / 2.0, target))
            / h
    };
    let per_soc = |delta: f64| fuel_value_g(&v, delta, target).abs() / delta.abs();
    let deficit = per_soc(-h);
    let use_value = per_soc(h);
    assert!((marginal(b.soc_min) / deficit - 1.0).abs() < 1e-3);
    assert!((marginal(b.soc_max) / use_value - 1.0).abs() < 1e-3);
    assert!((deficit / use_value - 1.0 / (RECHARGE_EFFICIENCY * USE_EQUIVALENCE)).abs() < 1e-9);
}

#[test]
fn a_continuing_horizon_values_the_soc_left_instead_of_holding_it_to_the_target() {
    let v = vehicle();
    let (route, speed) = long_hill();
    let segs = route_segments(&route, &speed)[..40].to_vec();
    let s0 = initial_state(&v, &route, &speed, 0.6);
    let lattice = DemandLattice::default().lattice();
    let trip_end = HevProblem::new(&v, segs.clone(), s0, 0.6, lattice);
    let continuing =
        HevProblem::new(&v, segs, s0, 0.6, lattice).with_horizon_end(HorizonEnd::Continuing);
    use abc_opt::Problem;
    let at = |p: &HevProblem<'_>, soc: f64| p.terminal_cost(&hev_model::VehicleState { soc, ..s0 });
    let b = v.battery();
    for k in 0..=20 {
        let soc = b.soc_min + (b.soc_max - b.soc_min) * k as f64 / 20.0;
        let c = at(&continuing, soc);
        assert!(c >= 0.0, "negative terminal cost {c} at SoC {soc}");
        let value = c - continuing.terminal_offset_g();
        assert!((value - continuing_value_g(&v, soc, 0.6)).abs() < 1e-9);
    }
    // Five %-points short: the trip's end charges the steep term, a continuing horizon the
    // charge's worth only; a surplus of five earns its worth there and next to nothing at the end.
    let short = (
        at(&trip_end, 0.55),
        at(&continuing, 0.55) - continuing.terminal_offset_g(),
    );
    assert!(short.0 > 10.0 * short.1, "short of the target: {short:?}");
    let surplus_trip_end = at(&trip_end, 0.60) - at(&trip_end, 0.65);
    let surplus_continuing = at(&continuing, 0.60) - at(&continuing, 0.65);
    assert!(
        surplus_continuing > 5.0 * surplus_trip_end,
        "{surplus_continuing} vs {surplus_trip_end}"
    );
}

/// Records what each observation says about the trip's end.
struct Watcher {
    inner: RecedingAbc,
    seen: Vec<(usize, usize, bool)>,
}

impl Controller for Watcher {
    fn name(&self) -> &str {
        "watcher"
    }
    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        self.seen
            .push((obs.segment, obs.horizon.len(), obs.trip_ends_in_horizon));
        self.inner.decide(obs)
    }
}

#[test]
fn on_a_trip_longer_than_the_horizon_the_abc_still_ends_charge_balanced() {
    let v = vehicle();
    let (route, speed) = long_hill();
    let n = route.segment_count();
    assert!(n > 160, "the route must be longer than the horizon");
    let cfg = LoopConfig {
        soc_init: 0.6,
        ..Default::default()
    };
    let mut watcher = Watcher {
        inner: RecedingAbc::new(v.clone(), RecedingAbcConfig::default()),
        seen: Vec::new(),
    };
    let abc = run_closed_loop(&v, &route, &speed, &mut watcher, &cfg).unwrap();
    // The horizon reaches the trip's end exactly from 160 segments before it.
    for &(segment, ahead, ends) in &watcher.seen {
        assert_eq!(
            ends,
            segment + ahead == n,
            "segment {segment}, {ahead} ahead"
        );
    }
    assert_eq!(watcher.seen.iter().filter(|s| !s.2).count(), n - 160);
    let a = &abc.summary;
    assert!(
        (a.soc_end - a.soc_start).abs() < 0.005,
        "ABC ΔSoC {} %-points",
        100.0 * (a.soc_end - a.soc_start)
    );
    let params = RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap();
    let rb = run_closed_loop(
        &v,
        &route,
        &speed,
        &mut RuleBased::new(v.clone(), params),
        &cfg,
    )
    .unwrap();
    assert!(
        a.fuel_corrected_g < rb.summary.fuel_corrected_g,
        "abc {} vs rule-based {}",
        a.fuel_corrected_g,
        rb.summary.fuel_corrected_g
    );
}
