//! Real-time figures (issue 7): one steady-state 160-segment replan of the receding-horizon ABC,
//! the whole 8 km closed loop, DP over 8 km, and the thesis' Table 11 brute force (6⁸ paths).
//! Run on a worker of the thread pool, as `hevmpc` runs its loops ([`ems::on_pool_worker`]).

use criterion::{black_box, criterion_group, Criterion};
use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::{DpController, DEFAULT_DP_GRID};
use ems::gear_modes::DpGear;
use ems::hev_problem::{route_segments, DemandLattice, DpGrid};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::{initial_state, run_closed_loop, Controller, LoopConfig, ReplanSnapshot};
use hev_model::Vehicle;

fn bench(c: &mut Criterion) {
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.5, 0.8).unwrap();
    let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
    let mut g = c.benchmark_group("realtime");
    g.sample_size(20);

    // One replan over the full 8 km horizon at the route start, warm-started (steady state).
    let snap = ReplanSnapshot::at_start(&v, &route, &speed, 0.7, 160).unwrap();
    let obs = snap.observation();
    let mut abc = RecedingAbc::new(
        v.clone(),
        RecedingAbcConfig {
            deadline_s: Some(10.0),
            ..Default::default()
        },
    );
    abc.decide(&obs);
    g.bench_function("replan_160_segments", |b| {
        b.iter(|| black_box(abc.decide(&obs).demand))
    });

    let cfg = LoopConfig {
        soc_init: 0.7,
        ..Default::default()
    };
    g.sample_size(10);
    g.bench_function("closed_loop_8km_abc", |b| {
        b.iter(|| {
            let mut c = RecedingAbc::new(v.clone(), RecedingAbcConfig::default());
            black_box(
                run_closed_loop(&v, &route, &speed, &mut c, &cfg)
                    .unwrap()
                    .summary
                    .fuel_g,
            )
        })
    });
    let segs = route_segments(&route, &speed);
    let s0 = initial_state(&v, &route, &speed, 0.7);
    // The default DP carries the gear (a bound on the model); the nominal run's gear takes
    // about a third of the modes but is not a strict bound (`ems::gear_modes::DpGear`).
    for (name, gear) in [
        ("dp_8km_default_grid", DpGear::Carried),
        ("dp_8km_default_grid_nominal_gear", DpGear::Nominal),
    ] {
        let grid = DpGrid {
            gear,
            ..DpGrid::soc(DEFAULT_DP_GRID)
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                black_box(
                    DpController::plan(&v, segs.clone(), s0, 0.7, DemandLattice::default(), grid)
                        .unwrap()
                        .solution
                        .cost,
                )
            })
        });
    }
    // The default DP in a process that keeps its workspace from plan to plan (as rh-dp's replans
    // do). A fresh workspace per plan (above) maps the ~300 MB of value layers again wherever
    // the allocator gave them back to the kernel, which depends on what the process did before
    // (on a 2-core VM up to ~90 ms a plan); with a kept one the tube passes write into the
    // whole window's layers and the next plan finds them again: nothing is mapped in steady
    // state.
    let mut kept = abc_opt::DpWorkspace::new();
    let grid = DpGrid::soc(DEFAULT_DP_GRID);
    g.bench_function("dp_8km_default_grid_kept_workspace", |b| {
        b.iter(|| {
            black_box(
                DpController::plan_refined(
                    &v,
                    segs.clone(),
                    s0,
                    0.7,
                    DemandLattice::default(),
                    grid,
                    Default::default(),
                    Default::default(),
                    &mut kept,
                    &mut |_, _| {},
                )
                .unwrap()
                .solution
                .cost,
            )
        })
    });
    let (tv, troute, tspeed) = ems::table11::problem(&v);
    let p = ems::table11::hev_problem(&tv, &troute, &tspeed);
    g.bench_function("table11_brute_force_6pow8", |b| {
        b.iter(|| black_box(abc_opt::exhaustive_search(&p, 2_000_000).unwrap().cost))
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    // What criterion_main! does, on a pool worker: a replan's parallel work then starts from
    // that worker's queue, not the pool's injector (no wake-up, no allocation per replan).
    ems::on_pool_worker(benches);
    Criterion::default().configure_from_args().final_summary();
}
