//! `hevmpc route --can-log FILE`: a route recording from a drive's candump -L log. The log is run
//! through the live loop with recording on (the same code as `hevmpc run --can-in … --record`),
//! so the route is what the eHorizon announced for each driven segment and the speed target is
//! what the car drove (the speed of the state at each segment's start). The loop's commands are
//! not used, so its replans get a small budget.

use std::path::Path;

use anyhow::{bail, Context};
use canbus::{StateAssembler, StateFrame, VehicleBus};
use ems::supervisor::{Supervisor, Targets};
use recording::route::LIVE_SOURCE_PREFIX;
use recording::LiveRecorder;

use crate::args::{AbcArgs, RouteArgs};
use crate::live::Live;
use crate::live_can::{self, CanBridge, Sink};

/// Model steps per replan while converting (the commands are thrown away).
const CONVERSION_REPLAN_BUDGET: u64 = 500;

/// The speed at each node: the state's at the segment it starts; nodes the log skipped keep the
/// speed before them; the end node the last state's.
fn node_speeds(text: &str, bus: &VehicleBus, l: f64) -> anyhow::Result<Vec<f64>> {
    let mut a = StateAssembler::new(bus.clone());
    let mut speeds: Vec<Option<f64>> = Vec::new();
    for line in text.lines() {
        let Ok(line) = canbus::parse_line(line) else {
            continue;
        };
        if let StateFrame::State(s) = a.frame(&line.frame) {
            if !(s.position_m.is_finite() && s.position_m >= 0.0 && s.speed_mps.is_finite()) {
                continue;
            }
            let node = (s.position_m / l + 1e-6).floor() as usize;
            if node >= ehorizon::route::MAX_SEGMENTS {
                continue;
            }
            if speeds.len() <= node {
                speeds.resize(node + 1, None);
            }
            speeds[node].get_or_insert(s.speed_mps.max(0.0));
        }
    }
    if speeds.is_empty() {
        bail!("no complete vehicle state in the log (speed, SoC, gear and then the position)");
    }
    let mut out = Vec::with_capacity(speeds.len() + 1);
    let mut last = speeds.iter().flatten().next().copied().unwrap_or(0.0);
    for s in &speeds {
        last = s.unwrap_or(last);
        out.push(last);
    }
    out.push(last);
    Ok(out)
}

pub fn run(a: &RouteArgs, log: &Path) -> anyhow::Result<()> {
    let l = a.segment_length;
    if !(l.is_finite() && l > 0.0) {
        bail!("--segment-length {l}: must be a positive length in m");
    }
    let bytes = std::fs::read(log).with_context(|| format!("{}: cannot read", log.display()))?;
    let text = String::from_utf8_lossy(&bytes);
    let db = live_can::database(a.bus.dbc.as_deref())?;
    let bus = VehicleBus::from_dbc(&db)?;
    let speeds = node_speeds(&text, &bus, l).with_context(|| log.display().to_string())?;
    let max_mps = speeds.iter().copied().fold(1.0, f64::max);
    let vehicle = hev_model::Vehicle::ioniq()?;
    let targets = Targets::Profile {
        dwell_s: vec![0.0; speeds.len() - 1],
        target_mps: speeds,
        max_mps,
        coast: false,
    };
    let abc = crate::settings::abc_config(
        &AbcArgs {
            seed: 1,
            replan_budget: Some(CONVERSION_REPLAN_BUDGET),
            cold_dp_seed: None,
            no_load_aware: false,
        },
        None,
    )?;
    let source = format!("{LIVE_SOURCE_PREFIX}, CAN log {}", log.display());
    let recorder = LiveRecorder::create(&a.output, l, max_mps, false, source)?;
    let rb = ems::rule_based::RuleBasedParams::shipped()?;
    let mut live =
        Live::new(Supervisor::new(&vehicle, rb, targets, l, abc, None)).with_recorder(recorder);
    let ids = live_can::parse_ids(a.bus.adasis_id.as_slice())?;
    let mut bridge = CanBridge::new(&db, ids, None, None)?;
    let mut sink = Sink::Null;
    for line in text.lines() {
        live.can_line(line, &mut sink, &mut bridge)?;
    }
    let stats = live.stats(Some(&bridge));
    let (path, n) = live.finish()?.context("the recording was not kept")?;
    println!(
        "wrote {}: {n} segments of {l} m from {} ({} ADASIS frames, {} states; {} bad lines, {} bad frames)",
        path.display(),
        log.display(),
        bridge.stats.adasis_frames,
        bridge.stats.states,
        stats.lines.bad_lines,
        stats.lines.bad_frames
    );
    Ok(())
}
