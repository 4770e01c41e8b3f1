//! Prints the validation tables of docs/validation.md: the real-car profile on the public EPA
//! cycles (rule-based and receding-horizon ABC) next to the EPA dyno results, steady speeds on a
//! flat road, and the thesis profile's Fig. 31 figure.
//!
//! `cargo run --release -p ems --example validate_real_car`

use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::validation::{self, ANCHORS};
use ems::{run_closed_loop, Controller, LoopConfig};
use hev_model::{units, Vehicle};

fn main() {
    let v = Vehicle::ioniq().expect("real-car profile");
    let rb = RuleBasedParams::load(&RuleBasedParams::default_path()).expect("rule-based tuning");
    println!("| cycle | EPA anchor | L/100 km | controller | model g (corr.) | L/100 km | Δ vs EPA | ΔSoC %-pt | duration s (cycle) | stops |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for a in &ANCHORS {
        let (route, speed) = validation::cycle_route(a.cycle).expect("shipped cycle");
        let want_s = validation::cycle_duration_s(a.cycle).expect("cycle duration");
        let mut controllers: Vec<Box<dyn Controller>> = vec![
            Box::new(RuleBased::new(v.clone(), rb)),
            Box::new(RecedingAbc::new(v.clone(), RecedingAbcConfig::default())),
        ];
        for c in controllers.iter_mut() {
            let cfg = LoopConfig {
                soc_init: 0.6,
                ..Default::default()
            };
            let s = run_closed_loop(&v, &route, &speed, c.as_mut(), &cfg)
                .expect("closed loop")
                .summary;
            println!(
                "| {} | {} {:.1} mpg | {:.2} | {} | {:.1} | {:.2} | {:+.1} % | {:+.2} | {:.0} ({:.0}) | {} |",
                a.cycle,
                a.procedure,
                a.mpg,
                a.l_per_100km(),
                s.controller,
                s.fuel_corrected_g,
                units::fuel_l_per_100km(s.fuel_corrected_g, s.distance_m),
                validation::deviation_percent(&s, a),
                (s.soc_end - s.soc_start) * 100.0,
                s.duration_s,
                want_s,
                route.stop_count()
            );
        }
    }
    println!();
    println!("| steady, flat | engine only (demand 0): L/100 km | road load N |");
    println!("|---|---|---|");
    for kmh in [70.0, 90.0, 110.0] {
        let vm = units::kmh_to_mps(kmh);
        let (fuel, _) = validation::steady_fuel_g(&v, vm, 10_000.0, 0.6, 0.0);
        println!(
            "| {kmh:.0} km/h | {:.2} | {:.0} |",
            units::fuel_l_per_100km(fuel, 10_000.0),
            v.resistance_n(vm, 0.0)
        );
    }
    let t = Vehicle::ioniq_thesis().expect("thesis profile");
    let (fuel, _) = validation::steady_fuel_g(&t, units::kmh_to_mps(70.0), 2000.0, 0.6, 0.0);
    println!(
        "\nthesis profile, flat 70 km/h, 2 km, engine only: {fuel:.2} g (thesis Fig. 31: 52.43 g, {:+.1} %)",
        (fuel / 52.43 - 1.0) * 100.0
    );
}
