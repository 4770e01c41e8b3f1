//! One module per subcommand; what several share (replaying a recording) is here.

pub mod bench;
pub mod compare;
pub mod data;
pub mod demo;
pub mod plot;
pub mod replay;
pub mod route;
pub mod route_can;
pub mod run;
pub mod sweep;

use std::collections::BTreeMap;
use std::path::Path;

use ems::{run_closed_loop_into, LoopResult, SegmentSink, Summary};
use recording::RouteRecording;

use crate::controllers::{self, ControllerKind};
use crate::settings::Setup;

/// Reads a route recording; a recovery note goes to stderr.
pub fn read_route(path: &Path, recover: bool) -> anyhow::Result<RouteRecording> {
    let (rec, note) = RouteRecording::read(path, recover)?;
    if let Some(n) = note {
        eprintln!("warning: {n}");
    }
    Ok(rec)
}

/// Runs one controller on a recording (the horizon exactly as recorded); returns the result
/// (its trace rows; plans and messages are not kept) and what the controller was built with.
pub fn replay_one(
    rec: &RouteRecording,
    s: &Setup,
    kind: ControllerKind,
) -> anyhow::Result<(LoopResult, String)> {
    replay_into(rec, s, kind, &mut ems::DiscardSegments)
}

/// [`replay_one`], handing every segment to `sink` as it is driven (a trace writer). The loop
/// runs on a worker of the pool ([`ems::on_pool_worker`]).
pub fn replay_into(
    rec: &RouteRecording,
    s: &Setup,
    kind: ControllerKind,
    sink: &mut (dyn SegmentSink + Send),
) -> anyhow::Result<(LoopResult, String)> {
    ems::on_pool_worker(|| {
        let built = controllers::build(
            kind,
            &s.vehicle,
            &rec.route,
            &rec.speed,
            &s.cfg,
            s.seed,
            &s.rule_based,
            &s.abc,
            s.dp,
        )?;
        let mut controller = built.controller;
        let mut source = |i: usize, _pos: f64, _v: f64, out: &mut Vec<ehorizon::Message>| {
            out.extend_from_slice(&rec.messages[i])
        };
        let result = run_closed_loop_into(
            &s.vehicle,
            &rec.route,
            &rec.speed,
            controller.as_mut(),
            &s.cfg,
            &mut source,
            sink,
        );
        Ok((result, built.parameters))
    })
}

/// The `hevmpc` metadata record of a trace.
pub fn trace_meta(
    s: &Setup,
    route: &Path,
    kind: ControllerKind,
    params: &str,
) -> BTreeMap<String, String> {
    BTreeMap::from([
        (
            "hevmpc_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("route".to_string(), route.display().to_string()),
        (
            "vehicle".to_string(),
            s.vehicle.source().display().to_string(),
        ),
        ("controller".to_string(), kind.name().to_string()),
        ("controller_parameters".to_string(), params.to_string()),
        ("seed".to_string(), s.seed.to_string()),
        ("soc_init".to_string(), s.cfg.soc_init.to_string()),
    ])
}

/// The summary of one run, for a terminal.
pub fn print_summary(s: &Summary) {
    println!("controller        {}", s.controller);
    println!(
        "distance          {:.2} km in {:.1} s",
        s.distance_m / 1000.0,
        s.duration_s
    );
    println!(
        "fuel              {:.1} g ({:.2} L/100 km)",
        s.fuel_g, s.fuel_l_per_100km
    );
    let delta_pp = (s.soc_end - s.soc_start) * 100.0;
    let balance = match s.soc_end_reach {
        Some(r) if s.balance_out_of_reach() => {
            let (plan, end) = if s.soc_start > r.highest {
                ("full generation", r.highest)
            } else {
                ("full boost", r.lowest)
            };
            format!(
                "  (charge balance out of reach on this route: {plan} on every segment ends at \
                 {:.2} %; ΔSoC {delta_pp:+.2} %-points)",
                end * 100.0
            )
        }
        _ if s.delta_soc_flag => {
            format!("  (charge balance missed: ΔSoC {delta_pp:+.2} %-points, band ±0.5)")
        }
        _ => String::new(),
    };
    println!(
        "SoC               {:.2} % -> {:.2} %{balance}",
        s.soc_start * 100.0,
        s.soc_end * 100.0,
    );
    println!("fuel at ΔSoC = 0  {:.1} g", s.fuel_corrected_g);
    println!(
        "replan latency    p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms (deadline {:.0} ms), misses {}",
        s.latency_ms.p50, s.latency_ms.p99, s.latency_ms.max, s.deadline_ms, s.deadline_misses
    );
}
