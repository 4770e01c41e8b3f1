//! `hevmpc bench`: replan latency, misses, gap to DP and memory on a route.

use anyhow::bail;
use ehorizon::{CruiseParams, ProviderConfig, Scenario, ScenarioParams, SpeedPlan};
use recording::{atomic, RouteRecording};

use super::read_route;
use crate::args::BenchArgs;
use crate::settings::Setup;

pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    if a.dp_every == 0 {
        bail!("--dp-every 0: must be at least 1 (DP every N replans)");
    }
    // Before the worker pool starts (Setup applies --threads): the workers inherit both.
    let pinned = crate::scheduling::apply(&a.scheduling)?;
    let mut run = a.run.clone();
    run.threads = run.threads.or(pinned);
    let s = Setup::from_args(&run)?;
    let (rec, name) = match &a.route {
        Some(p) => (read_route(p, a.run.recover)?, p.display().to_string()),
        None => {
            let route = Scenario::Hill.route(&ScenarioParams::default())?;
            let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default())?;
            (
                RouteRecording::record(route, speed, ProviderConfig::default())?,
                "scenario:hill (70/90/50 km/h)".to_string(),
            )
        }
    };
    let r = crate::bench::run(&rec, &name, &s.vehicle, &s.cfg, &s.abc, s.seed, a.dp_every);
    println!("route               {}", r.route);
    println!(
        "replans             {} ({} threads; {} on one thread, other processes taking the cores)",
        r.replans, r.threads, r.serial_replans
    );
    println!(
        "deadline            {:.0} ms per segment (median)",
        r.deadline_ms
    );
    let l = &r.latency_percentiles_ms;
    println!(
        "replan latency      p50 {:.2} ms, p90 {:.2} ms, p99 {:.2} ms, max {:.2} ms; misses {}",
        l.p50, l.p90, l.p99, l.max, r.deadline_misses
    );
    println!("evaluations/replan  {:.0}", r.evaluations_per_replan);
    let al = &r.allocations_per_replan;
    println!(
        "allocations/replan  mean {:.2}, max {} ({:.0} bytes mean) over {} steady-state replans",
        al.mean, al.max, al.bytes_mean, al.replans
    );
    println!(
        "gap to DP           mean {:.3} %, max {:.3} % over {} sampled horizons",
        r.dp_gap_percent_mean, r.dp_gap_percent_max, r.dp_gap_samples
    );
    println!("peak memory         {:.1} MB", r.peak_memory_mb);
    let steps: Vec<String> = r
        .step_ns
        .iter()
        .map(|s| format!("{} {:.0}", s.case, s.ns))
        .collect();
    println!("model step, ns      {}", steps.join(", "));
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&r)?)?;
    }
    Ok(())
}
