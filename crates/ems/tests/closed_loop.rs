//! The whole loop on shortened scenarios: charge sustenance, ordering against rule-based and DP,
//! deadlines, and the controller seeing the road only through the horizon.

mod common;

use common::shortened;
use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::DpController;
use ems::hev_problem::{route_segments, DemandLattice};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::{run_closed_loop, LoopConfig};
use hev_model::{Vehicle, VehicleState};

#[test]
fn receding_abc_is_charge_sustaining_beats_rule_based_and_meets_deadlines() {
    let vehicle = Vehicle::ioniq().unwrap().with_soc_window(0.5, 0.8).unwrap();
    let (route, speed) = shortened(Scenario::Hill);
    let cfg = LoopConfig {
        soc_init: 0.7,
        ..Default::default()
    };
    let abc = run_closed_loop(
        &vehicle,
        &route,
        &speed,
        &mut RecedingAbc::new(vehicle.clone(), RecedingAbcConfig::default()),
        &cfg,
    )
    .unwrap();
    let params = RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap();
    let rb = run_closed_loop(
        &vehicle,
        &route,
        &speed,
        &mut RuleBased::new(vehicle.clone(), params),
        &cfg,
    )
    .unwrap();
    let (a, r) = (&abc.summary, &rb.summary);
    assert!(
        (a.soc_end - a.soc_start).abs() < 0.002,
        "ABC ΔSoC {}",
        a.soc_end - a.soc_start
    );
    assert!(
        a.fuel_corrected_g < r.fuel_corrected_g,
        "abc {} vs rule-based {}",
        a.fuel_corrected_g,
        r.fuel_corrected_g
    );
    assert_eq!(a.deadline_misses, 0, "no replan may exceed its deadline");
    assert!(abc.trace.iter().all(|t| t.solve_time_s <= t.deadline_s));
    assert_eq!(abc.trace.len(), route.segment_count());
    // The controller planned over the whole remaining route (it is shorter than 8 km).
    assert_eq!(abc.trace[0].plan_length, route.segment_count());
}

/// The shipped rule-based tuning keeps each full thesis scenario charge-sustaining (§6.3).
#[test]
fn shipped_rule_based_tuning_is_charge_sustaining_on_the_four_scenarios() {
    let params = RuleBasedParams::load(&RuleBasedParams::default_path()).unwrap();
    for s in Scenario::ALL {
        let (soc, soc_min) = if s == Scenario::Hill {
            (0.7, 0.5)
        } else {
            (0.6, 0.4)
        };
        // The tuning's claim is made on the thesis profile (the thesis' scenarios and car).
        let vehicle = Vehicle::ioniq_thesis()
            .unwrap()
            .with_soc_window(soc_min, 0.8)
            .unwrap();
        let route = s.route(&ScenarioParams::default()).unwrap();
        let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
        let cfg = LoopConfig {
            soc_init: soc,
            ..Default::default()
        };
        let r = run_closed_loop(
            &vehicle,
            &route,
            &speed,
            &mut RuleBased::new(vehicle.clone(), params),
            &cfg,
        )
        .unwrap()
        .summary;
        assert!(
            !r.delta_soc_flag,
            "{}: {} -> {}",
            s.name(),
            r.soc_start,
            r.soc_end
        );
    }
}

#[test]
fn dp_is_the_lower_bound_of_the_receding_abc() {
    let vehicle = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let (route, speed) = shortened(Scenario::Valley);
    let cfg = LoopConfig {
        soc_init: 0.6,
        ..Default::default()
    };
    let segs = route_segments(&route, &speed);
    let init = VehicleState::new(speed.target_mps[0], 0.6, 5);
    let mut dp = DpController::plan(
        &vehicle,
        segs,
        init,
        0.6,
        DemandLattice::default(),
        ems::hev_problem::DpGrid::soc(201),
    )
    .unwrap();
    let d = run_closed_loop(&vehicle, &route, &speed, &mut dp, &cfg)
        .unwrap()
        .summary;
    let a = run_closed_loop(
        &vehicle,
        &route,
        &speed,
        &mut RecedingAbc::new(vehicle.clone(), RecedingAbcConfig::default()),
        &cfg,
    )
    .unwrap()
    .summary;
    // DP is optimal within grid resolution: allow 0.1 % for the grid.
    assert!(
        d.fuel_corrected_g <= a.fuel_corrected_g * 1.001,
        "dp {} abc {}",
        d.fuel_corrected_g,
        a.fuel_corrected_g
    );
    assert!(
        a.fuel_corrected_g <= d.fuel_corrected_g * 1.02,
        "abc within 2 % of dp: {} vs {}",
        a.fuel_corrected_g,
        d.fuel_corrected_g
    );
}

#[test]
fn receding_abc_is_deterministic_for_a_seed() {
    let vehicle = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let (route, speed) = shortened(Scenario::Descent);
    let cfg = LoopConfig {
        soc_init: 0.6,
        ..Default::default()
    };
    let run = |threads| {
        in_pool(threads, || {
            let mut c = RecedingAbc::new(
                vehicle.clone(),
                RecedingAbcConfig {
                    deadline_s: Some(60.0),
                    ..Default::default()
                },
            );
            run_closed_loop(&vehicle, &route, &speed, &mut c, &cfg)
                .unwrap()
                .trace
                .iter()
                .map(|t| t.demand)
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(run(1), run(2));
}

/// `f`, run in a pool of its own of `threads` threads.
fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Thesis Table 11: 6⁸ trajectories of the 2 km climb; the default colony finds the same optimum.
#[test]
fn table11_brute_force_and_the_colony_agree() {
    let (v, route, speed) = ems::table11::problem(&Vehicle::ioniq_thesis().unwrap());
    let p = ems::table11::hev_problem(&v, &route, &speed);
    assert_eq!(abc_opt::Problem::lattice(&p).path_count(8), 1_679_616);
    let ex = abc_opt::exhaustive_search(&p, 2_000_000).unwrap();
    println!(
        "Table 11: FC_min {:.2} g (thesis 58.19 g), {} transitions, {:.2} s",
        ex.cost, ex.evaluations, ex.wall_time_s
    );
    for seed in 1..=3 {
        let cfg = abc_opt::AbcConfig {
            seed,
            population: 16,
            max_iterations: 200,
            stall_iterations: 50,
            ..Default::default()
        };
        let s = abc_opt::Abc::new(cfg).solve(&p, None);
        assert!(
            s.cost <= ex.cost * (1.0 + 1e-9),
            "seed {seed}: abc {} vs exhaustive {}",
            s.cost,
            ex.cost
        );
        assert!(
            s.evaluations < ex.evaluations / 100,
            "{} transitions",
            s.evaluations
        );
    }
}

/// The real car on a whole 8 km scenario from SoC 60 % with SoC_min `soc_min`, driven by ECMS:
/// the summary of a run with equivalence `e`.
struct EcmsCase {
    vehicle: Vehicle,
    route: ehorizon::Route,
    speed: SpeedPlan,
    cfg: LoopConfig,
    lattice: DemandLattice,
}

impl EcmsCase {
    fn new(scenario: Scenario, soc_min: f64) -> Self {
        let route = scenario.route(&ScenarioParams::default()).unwrap();
        let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
        EcmsCase {
            vehicle: Vehicle::ioniq()
                .unwrap()
                .with_soc_window(soc_min, 0.8)
                .unwrap(),
            route,
            speed,
            cfg: LoopConfig {
                soc_init: 0.6,
                ..Default::default()
            },
            lattice: DemandLattice::default(),
        }
    }

    fn run(&self, e: ems::ecms::Equivalence) -> ems::Summary {
        let mut c = ems::ecms::Ecms::new(self.vehicle.clone(), e, self.lattice);
        run_closed_loop(&self.vehicle, &self.route, &self.speed, &mut c, &self.cfg)
            .unwrap()
            .summary
    }

    fn tuned(&self) -> ems::ecms::Equivalence {
        let c = self;
        ems::ecms::tune_equivalence(&c.vehicle, &c.route, &c.speed, &c.cfg, c.lattice)
            .unwrap()
            .0
    }
}

#[test]
fn tuned_ecms_balances_the_ascent_where_no_fixed_lambda_does() {
    // The real car's 8 km ascent (SoC 60 %, SoC_min 40 %): with a fixed λ the end SoC jumps
    // across the target (38 % ↔ 80 % between neighbouring λ); the tuning falls back to λ₀ with
    // SoC feedback, which ends within the ±0.5 %-point band.
    use ems::ecms::{tune_lambda, Equivalence};
    let c = EcmsCase::new(Scenario::Ascent, 0.4);
    let (lambda, _) = tune_lambda(&c.vehicle, &c.route, &c.speed, &c.cfg, c.lattice).unwrap();
    let fixed = c.run(Equivalence::Fixed(lambda)).soc_end;
    assert!(
        (fixed - 0.6).abs() > 0.005,
        "a fixed λ balances now: {fixed}"
    );
    let e = c.tuned();
    assert!(matches!(e, Equivalence::Tuned { .. }), "{e:?}");
    let tuned = c.run(e).soc_end;
    assert!((tuned - 0.6).abs() <= 0.0025, "tuned ECMS ends at {tuned}");
}

#[test]
fn ecms_tuning_is_the_same_for_any_number_of_threads() {
    // The tuning's closed-loop runs go side by side; the λ it settles on, and how many runs it
    // took, must be a sequential tuning's. The ascent takes the longest path: every fixed λ
    // misses, so each feedback gain is tuned in turn, with bisections.
    let c = EcmsCase::new(Scenario::Ascent, 0.4);
    let tune = |threads| {
        in_pool(threads, || {
            ems::ecms::tune_equivalence(&c.vehicle, &c.route, &c.speed, &c.cfg, c.lattice).unwrap()
        })
    };
    let one = tune(1);
    assert_eq!(one, tune(3));
    assert!(one.1 > 24, "a single scan's runs: {}", one.1);
}

#[test]
fn tuned_ecms_finds_the_edge_of_a_floor_at_the_target() {
    // The real car's valley with SoC_min at the initial 60 %: no λ ends below the target, so
    // there is no crossing to bisect; the least fuel in the band is at the edge where the
    // controller stops spending down to the floor. The tuning must find it about as well as a
    // fine scan of fixed λ does (before it did not: 194.2 g against 180.9 g).
    use ems::ecms::Equivalence;
    let c = EcmsCase::new(Scenario::Valley, 0.6);
    let best_scanned = (0..120)
        .map(|k| c.run(Equivalence::Fixed(0.05 * 400f64.powf(k as f64 / 119.0))))
        .filter(|s| (s.soc_end - 0.6).abs() <= 0.0025)
        .map(|s| s.fuel_corrected_g)
        .fold(f64::INFINITY, f64::min);
    let tuned = c.run(c.tuned());
    assert!(
        (tuned.soc_end - 0.6).abs() <= 0.0025,
        "tuned ECMS ends at {}",
        tuned.soc_end
    );
    assert!(
        tuned.fuel_corrected_g <= best_scanned * 1.005,
        "tuned {} g against {best_scanned} g on a fine scan",
        tuned.fuel_corrected_g
    );
}
