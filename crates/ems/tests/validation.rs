//! The real-car profile against the real car (docs/validation.md): EPA dyno results on the
//! public cycles, cycle durations and stops, the thesis profile against the thesis, and a trip
//! energy balance on every shipped route. The numbers come from the model; the bands from the
//! anchors.

use ehorizon::{CruiseParams, Route, Scenario, ScenarioParams, SpeedPlan};
use ems::hev_problem::route_segments;
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::validation::{self, ANCHORS};
use ems::{run_closed_loop, Controller, LoopConfig, Summary};
use hev_model::{units, Vehicle, VehicleState};

fn rule_based_params() -> RuleBasedParams {
    RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap()
}

fn drive(vehicle: &Vehicle, route: &Route, speed: &SpeedPlan, c: &mut dyn Controller) -> Summary {
    let cfg = LoopConfig {
        soc_init: 0.6,
        ..Default::default()
    };
    run_closed_loop(vehicle, route, speed, c, &cfg)
        .unwrap()
        .summary
}

fn anchor(cycle: &str) -> validation::Anchor {
    *ANCHORS.iter().find(|a| a.cycle == cycle).unwrap()
}

#[test]
fn rule_based_on_the_real_car_is_within_10_percent_of_epa_on_udds_and_hwfet() {
    let v = Vehicle::ioniq().unwrap();
    for cycle in ["udds", "hwfet"] {
        let (route, speed) = validation::cycle_route(cycle).unwrap();
        let s = drive(
            &v,
            &route,
            &speed,
            &mut RuleBased::new(v.clone(), rule_based_params()),
        );
        let dev = validation::deviation_percent(&s, &anchor(cycle));
        println!(
            "rule-based {cycle}: {:.1} g corrected, {dev:+.1} % vs EPA",
            s.fuel_corrected_g
        );
        assert!(dev.abs() <= 10.0, "{cycle}: {dev:+.1} % vs EPA");
    }
}

#[test]
fn receding_abc_on_the_real_car_is_within_10_percent_of_epa_and_beats_rule_based() {
    let v = Vehicle::ioniq().unwrap();
    for cycle in ["udds", "hwfet"] {
        let (route, speed) = validation::cycle_route(cycle).unwrap();
        let a = drive(
            &v,
            &route,
            &speed,
            &mut RecedingAbc::new(v.clone(), RecedingAbcConfig::default()),
        );
        let r = drive(
            &v,
            &route,
            &speed,
            &mut RuleBased::new(v.clone(), rule_based_params()),
        );
        let dev = validation::deviation_percent(&a, &anchor(cycle));
        println!(
            "abc {cycle}: {:.1} g corrected, {dev:+.1} % vs EPA",
            a.fuel_corrected_g
        );
        assert!(dev.abs() <= 10.0, "{cycle}: {dev:+.1} % vs EPA");
        assert!(
            (a.soc_end - a.soc_start).abs() <= 0.005,
            "{cycle} ΔSoC {}",
            a.soc_end - a.soc_start
        );
        assert!(
            a.fuel_corrected_g < r.fuel_corrected_g,
            "{cycle}: abc {} rule-based {}",
            a.fuel_corrected_g,
            r.fuel_corrected_g
        );
    }
}

#[test]
fn imported_cycles_keep_every_stop_and_their_duration_within_2_percent() {
    let v = Vehicle::ioniq().unwrap();
    // Standstills in the cycle files: UDDS stands 15 times (the final stop included; it also
    // touches 0 twice without standing) for 241 s in all, the leading 20 s included; HWFET stands
    // at its start and end, 4 s; US06 stands 5 times, 39 s.
    for (cycle, stops, standing_s) in [("udds", 15, 241.0), ("hwfet", 1, 4.0), ("us06", 5, 39.0)] {
        let (route, speed) = validation::cycle_route(cycle).unwrap();
        assert_eq!(route.stop_count(), stops, "{cycle}");
        assert!(
            (route.total_dwell_s() - standing_s).abs() < 1e-9,
            "{cycle}: {} s",
            route.total_dwell_s()
        );
        let want = validation::cycle_duration_s(cycle).unwrap();
        let planned = speed.node_times_s(route.segment_length_m());
        let planned = planned[planned.len() - 1];
        let driven = drive(
            &v,
            &route,
            &speed,
            &mut RuleBased::new(v.clone(), rule_based_params()),
        )
        .duration_s;
        for (what, t) in [("speed plan", planned), ("closed loop", driven)] {
            assert!(
                (t / want - 1.0).abs() <= 0.02,
                "{cycle} {what}: {t:.0} s vs {want:.0} s"
            );
        }
    }
}

#[test]
fn the_real_car_stops_its_engine_and_spends_the_dwell_on_the_battery() {
    let v = Vehicle::ioniq().unwrap();
    let t = Vehicle::ioniq_thesis().unwrap();
    let seg = hev_model::Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: 0.0,
        max_speed_mps: 10.0,
        coast: false,
        dwell_s: 30.0,
    };
    let s = VehicleState::new(8.0, 0.6, 1);
    let real = v.step(&s, 0.0, &seg);
    let thesis = t.step(&s, 0.0, &seg);
    assert_eq!(real.next.speed_mps, 0.0);
    assert!(!real.next.engine_on);
    assert_eq!(real.diag.dwell_fuel_g, 0.0);
    assert!((real.diag.accessory_energy_j - 300.0 * real.time_s).abs() < 1e-6);
    // The thesis profile idles through the stop.
    assert!((thesis.diag.dwell_fuel_g - 30.0 * t.engine().idle_fuel_g_s).abs() < 1e-9);
}

#[test]
fn a_long_stop_at_soc_min_charges_at_idle_instead_of_emptying_the_battery() {
    let v = Vehicle::ioniq().unwrap();
    let b = v.battery();
    let e = v.engine();
    let ss = e.stop_start.unwrap();
    let stop = |dwell_s: f64| hev_model::Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: 0.0,
        max_speed_mps: 10.0,
        coast: false,
        dwell_s,
    };
    // An hour's stop starting just above SoC_min: 300 W would take ~1.1 kWh, the whole window.
    let s = VehicleState::new(8.0, b.soc_min + 0.002, 1);
    let o = v.step(&s, 0.0, &stop(3600.0));
    let d = &o.diag;
    assert!(
        (o.next.soc - b.soc_min).abs() < 1e-9,
        "SoC held at its minimum: {}",
        o.next.soc
    );
    assert!(o.next.engine_on, "the engine runs when the car sets off");
    assert!(
        d.idle_charge_s > 3400.0 && d.idle_charge_s < 3600.0,
        "{d:?}"
    );
    // The battery carried the accessories only until it reached SoC_min.
    let battery_s = 3600.0 - d.idle_charge_s;
    assert!(d.accessory_energy_j < 300.0 * (battery_s + o.time_s - 3600.0) + 1e-6);
    // Fuel: a start, then at least idle fuel for the charging time, and not much more (300 W
    // at idle speed costs a few per cent over idling).
    let idle = e.idle_fuel_g_s * d.idle_charge_s;
    println!(
        "charging at idle: {:.4} g/s over {:.0} s (idling: {:.4} g/s)",
        (d.dwell_fuel_g - ss.start_fuel_g) / d.idle_charge_s,
        d.idle_charge_s,
        e.idle_fuel_g_s
    );
    assert!(
        d.dwell_fuel_g > ss.start_fuel_g + idle,
        "{}",
        d.dwell_fuel_g
    );
    assert!(
        d.dwell_fuel_g < ss.start_fuel_g + 1.3 * idle,
        "{}",
        d.dwell_fuel_g
    );
    // A short stop with charge to spare is still spent on the battery, engine off.
    let short = v.step(&VehicleState::new(8.0, 0.6, 1), 0.0, &stop(30.0));
    assert_eq!(short.diag.idle_charge_s, 0.0);
    assert_eq!(short.diag.dwell_fuel_g, 0.0);
}

#[test]
fn the_real_car_road_load_is_the_epa_coast_down() {
    let v = Vehicle::ioniq().unwrap();
    // 255 N at 70 km/h from A, B, C (issue 11's derivation).
    let f = v.resistance_n(units::kmh_to_mps(70.0), 0.0);
    assert!((f - 255.2).abs() < 1.0, "{f}");
    assert!(
        (v.engine().idle_fuel_g_s - v.engine().fuel_map.eval(v.engine().idle_speed_rad_s, 0.0))
            .abs()
            < 1e-3
    );
}

#[test]
fn thesis_profile_flat_70_kmh_engine_only_is_within_5_percent_of_fig_31() {
    let t = Vehicle::ioniq_thesis().unwrap();
    let (fuel, _) = validation::steady_fuel_g(&t, units::kmh_to_mps(70.0), 2000.0, 0.6, 0.0);
    assert!(
        (fuel / 52.43 - 1.0).abs() <= 0.05,
        "{fuel:.2} g vs thesis 52.43 g"
    );
}

/// Trip energy balance: engine work + battery chemical energy = road-load work + kinetic and
/// potential energy change + brakes + driveline, clutch, motor and battery losses + accessories
/// + starts, each side from its own diagnostics; on every shipped route, within 0.5 %.
#[test]
fn trip_energy_balance_closes_within_half_a_percent_on_every_shipped_route() {
    let v = Vehicle::ioniq().unwrap();
    let mut routes: Vec<(String, Route, SpeedPlan)> = Vec::new();
    for s in [
        Scenario::Hill,
        Scenario::Valley,
        Scenario::Ascent,
        Scenario::Descent,
    ] {
        let r = s.route(&ScenarioParams::default()).unwrap();
        let sp = SpeedPlan::cruise(&r, &CruiseParams::thesis_default()).unwrap();
        routes.push((s.name().to_string(), r, sp));
    }
    for c in ["udds", "hwfet", "us06"] {
        let (r, sp) = validation::cycle_route(c).unwrap();
        routes.push((c.to_string(), r, sp));
    }
    for (name, route, speed) in routes {
        let cfg = LoopConfig {
            soc_init: 0.6,
            ..Default::default()
        };
        let mut rb = RuleBased::new(v.clone(), rule_based_params());
        let res = run_closed_loop(&v, &route, &speed, &mut rb, &cfg).unwrap();
        let segs = route_segments(&route, &speed);
        let mut s = ems::initial_state(&v, &route, &speed, 0.6);
        let (mut supply, mut demand) = (0.0, 0.0);
        for (seg, row) in segs.iter().zip(&res.trace) {
            let o = v.step(&s, row.demand, seg);
            let d = &o.diag;
            let f = v.road_forces(seg.grade);
            let (v0, v1) = (
                s.speed_mps,
                (2.0 * seg.length_m * d.acceleration_mps2 + s.speed_mps.powi(2))
                    .max(0.0)
                    .sqrt(),
            );
            let moving_s = o.time_s - seg.dwell_s.max(0.0);
            let road = f.mean_resistance_n(v0, v1) * seg.length_m;
            let potential = f.slope_n * seg.length_m;
            let kinetic = 0.5 * v.mass_kg() * (o.next.speed_mps.powi(2) - v0 * v0);
            let p_in = (d.engine_torque_nm + d.motor_torque_nm) * d.motor_speed_rad_s * moving_s;
            let driveline = p_in - (d.traction_force_n + d.brake_force_n) * seg.length_m;
            let clutch =
                d.engine_torque_nm * (d.engine_speed_rad_s - d.motor_speed_rad_s) * moving_s;
            let motor = d.motor_electrical_power_w * moving_s
                - d.motor_torque_nm * d.motor_speed_rad_s * moving_s;
            let start = match (d.engine_started, v.engine().stop_start) {
                (true, Some(ss)) => ss.start_energy_j,
                _ => 0.0,
            };
            supply += d.engine_work_j + d.battery_chemical_energy_j;
            demand += road
                + potential
                + kinetic
                + d.brake_work_j
                + driveline
                + if d.engine_torque_nm > 0.0 {
                    clutch
                } else {
                    0.0
                }
                + motor
                + d.battery_loss_j
                + d.accessory_energy_j
                + start;
            s = o.next;
        }
        let gap = (supply - demand) / supply.abs().max(demand.abs());
        println!(
            "{name}: supply {:.3} MJ, demand {:.3} MJ, gap {:.4} %",
            supply / 1e6,
            demand / 1e6,
            gap * 100.0
        );
        assert!(
            gap.abs() <= 0.005,
            "{name}: energy balance gap {:.3} %",
            gap * 100.0
        );
    }
}
