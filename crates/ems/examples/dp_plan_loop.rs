//! The default 8 km DP plan, over and over in one process, each plan's wall time, cost and
//! evaluations (grid points valued, over its solves) printed: the loop behind
//! docs/performance.md's "scratch loop" figures, and what to run under `valgrind
//! --tool=callgrind` (with `RAYON_NUM_THREADS=1`) or `perf record` to profile DP.
//!
//! `cargo run --release -p ems --example dp_plan_loop -- [PLANS] [--passes N] [--nominal-gear]
//! [--fresh-workspace]`: PLANS plans (default 3) of the thesis hill (real car, SoC 70 %, window
//! 50–80 %, 401 SoC points, the gear and the engine's clock carried) with N tube passes
//! (default 2, as `realtime/dp_8km_default_grid`), each in the workspace the last one left
//! unless `--fresh-workspace` (then as the criterion benchmark: a new workspace a plan).

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::dp_controller::{DpController, DEFAULT_DP_GRID};
use ems::dp_tube::TubeRefinement;
use ems::gear_modes::DpGear;
use ems::hev_problem::{route_segments, DemandLattice, DpGrid};
use ems::initial_state;
use hev_model::Vehicle;

struct Options {
    plans: usize,
    passes: usize,
    nominal_gear: bool,
    fresh_workspace: bool,
}

fn options() -> Result<Options, String> {
    let mut o = Options {
        plans: 3,
        passes: TubeRefinement::default().passes,
        nominal_gear: false,
        fresh_workspace: false,
    };
    let mut args = std::env::args().skip(1);
    let count = |name: &str, value: Option<String>| -> Result<usize, String> {
        let value = value.ok_or_else(|| format!("{name} needs a number"))?;
        value
            .parse()
            .map_err(|_| format!("{name} = {value:?}: not a whole number"))
    };
    while let Some(a) = args.next() {
        match a.as_str() {
            "--passes" => o.passes = count("--passes", args.next())?,
            "--nominal-gear" => o.nominal_gear = true,
            "--fresh-workspace" => o.fresh_workspace = true,
            _ if !a.starts_with('-') => o.plans = count("PLANS", Some(a))?,
            _ => return Err(format!("unknown option {a:?}")),
        }
    }
    Ok(o)
}

fn main() {
    let o = options().unwrap_or_else(|e| {
        eprintln!("dp_plan_loop: {e}");
        std::process::exit(2)
    });
    // On a pool worker, as criterion's loop and the CLI plan.
    ems::on_pool_worker(|| run(&o))
}

fn run(o: &Options) {
    let v = Vehicle::ioniq()
        .and_then(|v| v.with_soc_window(0.5, 0.8))
        .expect("the shipped vehicle loads");
    let route = Scenario::Hill
        .route(&ScenarioParams::default())
        .expect("the hill scenario");
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).expect("its speeds");
    let segs = route_segments(&route, &speed);
    let s0 = initial_state(&v, &route, &speed, 0.7);
    let mut grid = DpGrid::soc(DEFAULT_DP_GRID);
    if o.nominal_gear {
        grid.gear = DpGear::Nominal;
    }
    let mut workspace = abc_opt::DpWorkspace::new();
    for _ in 0..o.plans {
        if o.fresh_workspace {
            workspace = abc_opt::DpWorkspace::new();
        }
        let t = std::time::Instant::now();
        let plan = DpController::plan_refined(
            &v,
            segs.clone(),
            s0,
            0.7,
            DemandLattice::default(),
            grid,
            TubeRefinement {
                passes: o.passes,
                ..Default::default()
            },
            Default::default(),
            &mut workspace,
            &mut |_, _| {},
        )
        .expect("the hill's DP fits the default memory limit");
        println!(
            "{:.1} ms, cost {}, evaluations {}",
            t.elapsed().as_secs_f64() * 1e3,
            plan.solution.cost,
            plan.solution.evaluations
        );
    }
}
