//! `hevmpc replay`: one controller on a recorded route.

use recording::atomic;

use super::{print_summary, read_route, replay_into, replay_one, trace_meta};
use crate::args::{BusArgs, ReplayArgs};
use crate::controllers::ControllerKind;
use crate::settings::Setup;

pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    let s = Setup::from_args(&a.run)?;
    let rec = read_route(&a.route, a.run.recover)?;
    // The trace is written while the route is driven (memory independent of its length).
    let mut trace = a
        .output
        .as_deref()
        .map(|o| recording::trace::TraceWriter::create(o, &rec))
        .transpose()?;
    let (result, params) = match trace.as_mut() {
        Some(w) => replay_into(&rec, &s, a.controller, w)?,
        None => replay_one(&rec, &s, a.controller)?,
    };
    print_summary(&result.summary);
    if let (Some(o), Some(w)) = (&a.output, trace) {
        w.finish(trace_meta(&s, &a.route, a.controller, &params))?;
        println!("trace             {}", o.display());
    }
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&result.summary)?)?;
    }
    if let Some(p) = &a.can_log {
        let lines = write_can_log(p, &rec, &result, &s, a.controller, &a.bus)?;
        println!("CAN log           {} ({lines} frames)", p.display());
    }
    Ok(())
}

/// The drive's bus, segment by segment: the frames that arrived before the segment's replan,
/// the state at its start (the first from the loop's initial state), then the command.
fn write_can_log(
    path: &std::path::Path,
    rec: &recording::RouteRecording,
    result: &ems::LoopResult,
    s: &Setup,
    kind: ControllerKind,
    bus_args: &BusArgs,
) -> anyhow::Result<usize> {
    let db = crate::live_can::database(bus_args.dbc.as_deref())?;
    let bus = canbus::VehicleBus::from_dbc(&db)?;
    let ids = crate::live_can::parse_ids(bus_args.adasis_id.as_slice())?;
    let mut log = canbus::bus_log::BusLog::new(&bus, "can0");
    let l = rec.route.segment_length_m();
    let start = ems::initial_state(&s.vehicle, &rec.route, &rec.speed, s.cfg.soc_init);
    for (i, row) in result.trace.iter().enumerate() {
        let (t, speed_mps, soc, gear) = match i.checked_sub(1).map(|k| &result.trace[k]) {
            None => (0.0, start.speed_mps, start.soc, start.gear),
            Some(prev) => (prev.time_s, prev.speed_mps, prev.soc, prev.gear),
        };
        for m in rec.messages.get(i).into_iter().flatten() {
            log.adasis(t, ids[0], m.encode());
        }
        log.state(
            t,
            &ems::supervisor::StateReport {
                position_m: i as f64 * l,
                speed_mps,
                soc,
                gear,
                engine_on: None,
            },
        )?;
        log.command(
            t + row.solve_time_s,
            &ems::supervisor::Command {
                segment: i,
                t,
                demand: row.demand,
                controller: kind.name(),
                solve_time_ms: row.solve_time_s * 1e3,
                deadline_ms: row.deadline_s * 1e3,
                deadline_missed: row.deadline_missed,
                known_ahead_m: row.known_ahead_m,
            },
        )?;
    }
    let n = log.lines();
    atomic::write_text(path, &log.into_text())?;
    Ok(n)
}
