//! The closed loop: plant (the model step, optionally sub-stepped finer than the controller's
//! segments) and horizon provider on one side; reconstructor and controller on the other. The
//! controller sees the road only through the rebuilt horizon; the plant drives the true route.

use ehorizon::{
    Message, Provider, ProviderConfig, Reconstructor, ReconstructorConfig, Route, SpeedPlan,
};
use hev_model::{Segment, StepOutput, Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use std::ops::ControlFlow;

use crate::charge_reach::end_soc_reach;
use crate::controller::{Controller, Decision, Observation};
use crate::summary::Summary;
pub use crate::trace::TraceRow;

/// Loop settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    pub soc_init: f64,
    /// SoC the trip must end at (default: the initial SoC).
    pub soc_target: Option<f64>,
    /// Horizon segments offered to the controller.
    pub horizon_segments: usize,
    /// Plant sub-steps per controller segment (1 = same resolution as the controller's model).
    pub substeps: usize,
    pub provider: ProviderConfig,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            soc_init: 0.6,
            soc_target: None,
            horizon_segments: 160,
            substeps: 1,
            provider: ProviderConfig::default(),
        }
    }
}

/// A finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopResult {
    pub controller: String,
    pub trace: Vec<TraceRow>,
    pub summary: Summary,
}

/// The state a run starts in: the profile's first speed, in the gear the model picks there.
pub fn initial_state(
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    soc: f64,
) -> VehicleState {
    let state = VehicleState::new(speed.target_mps[0], soc, 1);
    let seg = Segment {
        length_m: route.segment_length_m(),
        grade: route.grade()[0],
        target_speed_mps: speed.target_mps[0],
        max_speed_mps: speed.max_mps,
        coast: false,
        dwell_s: 0.0,
    };
    VehicleState {
        gear: vehicle.step(&state, 0.0, &seg).next.gear,
        ..state
    }
}

/// Where the horizon messages come from: called before each segment with (segment index,
/// position m, speed m/s); appends the messages that arrive then.
pub type MessageSource<'s> = dyn FnMut(usize, f64, f64, &mut Vec<Message>) + 's;

/// Drives `route` with `controller`, with a live horizon provider on the route.
pub fn run_closed_loop(
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    controller: &mut dyn Controller,
    cfg: &LoopConfig,
) -> Result<LoopResult, ehorizon::RouteError> {
    let mut provider = Provider::new(route, cfg.provider)?;
    let mut source =
        |_i: usize, pos: f64, v: f64, out: &mut Vec<Message>| provider.advance(pos, v, out);
    Ok(run_closed_loop_into(
        vehicle,
        route,
        speed,
        controller,
        cfg,
        &mut source,
        &mut DiscardSegments,
    ))
}

/// Runs `f` on a worker thread of rayon's global pool (after the pool is configured), the way
/// to drive a loop of replans: the colony's parallel work then starts from that worker's own
/// queue instead of the pool's shared injector, which a thread outside the pool must go
/// through — a wake-up per replan and, every 63 jobs, an allocation (docs/performance.md:
/// replan p99 8–9 → 5 ms on the hill bench).
pub fn on_pool_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// Receives every segment as soon as the loop has driven it, so that a recorder can write a
/// long route out as it goes instead of holding every plan and message.
pub trait SegmentSink {
    /// The horizon messages that arrived before the segment, its trace row and the decision
    /// that drove it. `Break` ends the run after this segment (e.g. the output failed).
    fn segment(
        &mut self,
        messages: &[Message],
        row: &TraceRow,
        decision: &Decision,
    ) -> ControlFlow<()>;
}

/// Keeps nothing of a segment (the loop keeps its trace rows itself): for runs that need only
/// their summary.
pub struct DiscardSegments;

impl SegmentSink for DiscardSegments {
    fn segment(&mut self, _: &[Message], _: &TraceRow, _: &Decision) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// Drives `route` (the plant's truth) with `controller`, which sees the road only through the
/// messages `source` delivers (live provider or a recording), handing each segment's messages,
/// row and decision to `sink` as it is driven (a recorder writes them out; [`DiscardSegments`]
/// keeps nothing), so memory does not grow with the route but for the trace rows. Each
/// decision goes back to the controller afterwards ([`Controller::recycle`]). A sink's `Break`
/// ends the run early: the result covers the segments driven.
pub fn run_closed_loop_into(
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    controller: &mut dyn Controller,
    cfg: &LoopConfig,
    source: &mut MessageSource<'_>,
    sink: &mut dyn SegmentSink,
) -> LoopResult {
    let n = route.segment_count();
    let l = route.segment_length_m();
    let soc_target = cfg.soc_target.unwrap_or(cfg.soc_init);
    let mut recon = Reconstructor::new(ReconstructorConfig {
        trailing_m: cfg.provider.trailing_m,
        ..Default::default()
    });
    let start = initial_state(vehicle, route, speed, cfg.soc_init);
    let mut state = start;
    let mut msgs = Vec::new();
    let mut horizon = Vec::with_capacity(cfg.horizon_segments);
    let mut trace = Vec::with_capacity(n);
    let (mut time, mut fuel) = (0.0, 0.0);
    let k = cfg.substeps.max(1);
    for i in 0..n {
        let pos = i as f64 * l;
        msgs.clear();
        source(i, pos, state.speed_mps, &mut msgs);
        for m in &msgs {
            let _ = recon.push(m);
        }
        let count = cfg.horizon_segments.min(n - i);
        recon.segments_ahead(l, count, &mut horizon);
        let obs = Observation {
            state,
            segment: i,
            position_m: pos,
            segment_length_m: l,
            horizon: &horizon,
            targets_mps: &speed.target_mps[i + 1..i + 1 + count],
            dwell_s: dwell_ahead(speed, i, count),
            max_speed_mps: speed.max_mps,
            coast: speed.coast,
            soc_target,
            trip_ends_in_horizon: i + count == n,
        };
        let d = controller.decide(&obs);
        let (o, seg_fuel, seg_time) = drive_segment(vehicle, route, speed, i, k, &state, d.demand);
        state = o.next;
        time += seg_time;
        fuel += seg_fuel;
        trace.push(TraceRow {
            segment: i,
            position_m: pos + l,
            altitude_m: route.altitude_m()[i + 1],
            grade: route.grade()[i],
            time_s: time,
            speed_mps: state.speed_mps,
            target_speed_mps: speed.target_mps[i + 1],
            soc: state.soc,
            gear: state.gear,
            mode: o.mode,
            demand: d.demand,
            fuel_g: seg_fuel,
            cumulative_fuel_g: fuel,
            engine_speed_rad_s: o.diag.engine_speed_rad_s,
            engine_torque_nm: o.diag.engine_torque_nm,
            motor_speed_rad_s: o.diag.motor_speed_rad_s,
            motor_torque_nm: o.diag.motor_torque_nm,
            battery_power_w: o.diag.motor_electrical_power_w,
            brake_force_n: o.diag.brake_force_n,
            plan_length: d.plan.len(),
            plan_cost_g: d.plan_cost_g,
            solve_time_s: d.solve_time_s,
            deadline_s: d.deadline_s,
            deadline_missed: d.deadline_missed,
            evaluations: d.evaluations,
            known_ahead_m: recon.known_ahead_m(),
            clipped: o.diag.clipped.0,
        });
        let flow = sink.segment(&msgs, trace.last().expect("just pushed"), &d);
        controller.recycle(d);
        if flow.is_break() {
            break;
        }
    }
    let mut summary = Summary::from_trace(vehicle, controller.name(), cfg.soc_init, &trace);
    // A missed balance over the whole route: was it within reach at all?
    if summary.delta_soc_flag && trace.len() == n {
        summary.soc_end_reach = Some(end_soc_reach(vehicle, route, speed, start, k));
    }
    LoopResult {
        controller: controller.name().to_string(),
        trace,
        summary,
    }
}

/// The plant driving segment `i` of `route` from `state` at `demand`: the true route grade,
/// `substeps` sub-steps, targets interpolated in v² (constant acceleration), a stop at the
/// segment's end spent in its last sub-step. The last sub-step's output (its `next` is the
/// state at the segment's end), and the segment's fuel, g, and time, s.
pub(crate) fn drive_segment(
    vehicle: &Vehicle,
    route: &Route,
    speed: &SpeedPlan,
    i: usize,
    substeps: usize,
    state: &VehicleState,
    demand: f64,
) -> (StepOutput, f64, f64) {
    let k = substeps.max(1);
    let l = route.segment_length_m();
    let (v0, v1) = (speed.target_mps[i], speed.target_mps[i + 1]);
    let (mut fuel, mut time) = (0.0, 0.0);
    let mut s = *state;
    let mut last = None;
    for j in 1..=k {
        let f = j as f64 / k as f64;
        let target = (v0 * v0 + (v1 * v1 - v0 * v0) * f).sqrt();
        let seg = Segment {
            length_m: l / k as f64,
            grade: route.grade()[i],
            target_speed_mps: target,
            max_speed_mps: speed.max_mps.max(target),
            coast: speed.coast,
            dwell_s: if j == k { speed.dwell_after(i) } else { 0.0 },
        };
        let o = vehicle.step(&s, demand, &seg);
        fuel += o.fuel_g;
        time += o.time_s;
        s = o.next;
        last = Some(o);
    }
    (last.expect("at least one sub-step"), fuel, time)
}

/// The stops at the ends of the `count` segments from `i` (empty when the plan has none).
fn dwell_ahead(speed: &SpeedPlan, i: usize, count: usize) -> &[f64] {
    speed.dwell_s.get(i..i + count).unwrap_or(&[])
}

/// What a controller observes at the start of a route, with the horizon rebuilt from the
/// provider's first messages: one replan, reproducible outside the loop (benchmarks, tests).
#[derive(Debug, Clone)]
pub struct ReplanSnapshot {
    pub state: VehicleState,
    pub horizon: Vec<Option<f64>>,
    pub targets_mps: Vec<f64>,
    pub dwell_s: Vec<f64>,
    pub segment_length_m: f64,
    pub max_speed_mps: f64,
    pub coast: bool,
    pub soc_target: f64,
    pub trip_ends_in_horizon: bool,
}

impl ReplanSnapshot {
    pub fn at_start(
        vehicle: &Vehicle,
        route: &Route,
        speed: &SpeedPlan,
        soc: f64,
        segments: usize,
    ) -> Result<Self, ehorizon::RouteError> {
        let mut msgs = Vec::new();
        Provider::new(route, ProviderConfig::default())?.advance(
            0.0,
            speed.target_mps[0],
            &mut msgs,
        );
        let mut recon = Reconstructor::new(ReconstructorConfig::default());
        for m in &msgs {
            let _ = recon.push(m);
        }
        let n = segments.min(route.segment_count());
        let mut horizon = Vec::new();
        recon.segments_ahead(route.segment_length_m(), n, &mut horizon);
        Ok(ReplanSnapshot {
            state: initial_state(vehicle, route, speed, soc),
            horizon,
            targets_mps: speed.target_mps[1..=n].to_vec(),
            dwell_s: dwell_ahead(speed, 0, n).to_vec(),
            segment_length_m: route.segment_length_m(),
            max_speed_mps: speed.max_mps,
            coast: speed.coast,
            soc_target: soc,
            trip_ends_in_horizon: n == route.segment_count(),
        })
    }

    pub fn observation(&self) -> Observation<'_> {
        Observation {
            state: self.state,
            segment: 0,
            position_m: 0.0,
            segment_length_m: self.segment_length_m,
            horizon: &self.horizon,
            targets_mps: &self.targets_mps,
            dwell_s: &self.dwell_s,
            max_speed_mps: self.max_speed_mps,
            coast: self.coast,
            soc_target: self.soc_target,
            trip_ends_in_horizon: self.trip_ends_in_horizon,
        }
    }
}
