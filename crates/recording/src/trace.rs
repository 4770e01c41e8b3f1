//! The replay trace (`hevmpc replay -o trace.mcap`): everything the controller saw and did, on
//! named JSON topics with log time = simulated time, openable in Foxglove without setup.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::ops::ControlFlow;
use std::path::Path;

use ehorizon::Message;
use ems::{Decision, SegmentSink, TraceRow};
use hev_model::{Clipped, Mode};
use serde_json::json;

use crate::atomic::AtomicFile;
use crate::mcap_io::McapOut;
use crate::route::{hex, RouteRecording, TOPIC_ADASIS};
use crate::schemas;

pub const TOPIC_STATE: &str = "/vehicle/state";
pub const TOPIC_POWERTRAIN: &str = "/powertrain";
pub const TOPIC_PLAN: &str = "/ems/plan";
pub const TOPIC_SOLVER: &str = "/ems/solver";
pub const TOPIC_LOG: &str = "/log";
pub const TOPIC_LOCATION: &str = "/vehicle/location";

fn stamp(ns: u64) -> serde_json::Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// A trace written segment by segment while the loop runs ([`ems::run_closed_loop_into`]), under
/// a temporary name until [`TraceWriter::finish`]: memory does not grow with the route.
pub struct TraceWriter<'a> {
    out: McapOut<BufWriter<File>>,
    file: AtomicFile,
    coords: Option<&'a [ehorizon::LatLon]>,
    start_ns: u64,
    last_mode: Option<Mode>,
    /// The first failed write: the run stops there and `finish` reports it.
    error: Option<anyhow::Error>,
}

fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

impl<'a> TraceWriter<'a> {
    /// Starts the trace of a run on `rec`.
    pub fn create(path: &Path, rec: &'a RouteRecording) -> anyhow::Result<Self> {
        let (file, w) = AtomicFile::create(path)?;
        let mut out = McapOut::new(w)?;
        out.topic(TOPIC_ADASIS, "hevmpc.AdasisFrame", &schemas::adasis())?;
        out.topic(
            TOPIC_STATE,
            "hevmpc.VehicleState",
            &schemas::vehicle_state(),
        )?;
        out.topic(
            TOPIC_POWERTRAIN,
            "hevmpc.Powertrain",
            &schemas::powertrain(),
        )?;
        out.topic(TOPIC_PLAN, "hevmpc.Plan", &schemas::plan())?;
        out.topic(TOPIC_SOLVER, "hevmpc.Solver", &schemas::solver())?;
        out.topic(TOPIC_LOG, "foxglove.Log", &schemas::foxglove_log())?;
        let coords = rec.route.coordinates();
        if coords.is_some() {
            out.topic(
                TOPIC_LOCATION,
                "foxglove.LocationFix",
                &schemas::foxglove_location_fix(),
            )?;
        }
        Ok(TraceWriter {
            out,
            file,
            coords,
            start_ns: 0,
            last_mode: None,
            error: None,
        })
    }

    fn log(&mut self, t: u64, level: u8, message: String) -> anyhow::Result<()> {
        self.out.write(TOPIC_LOG, t, &json!({"timestamp": stamp(t), "level": level, "message": message, "name": "hevmpc", "file": "", "line": 0}))
    }

    /// Writes one segment: the messages that arrived before it, its row and its plan.
    pub fn write_segment(
        &mut self,
        messages: &[Message],
        row: &TraceRow,
        plan: &[f64],
    ) -> anyhow::Result<()> {
        let i = row.segment;
        let start_ns = self.start_ns;
        let out = &mut self.out;
        // Messages that arrived before this segment, at its start time.
        for m in messages {
            out.write(
                TOPIC_ADASIS,
                start_ns,
                &json!({"segment": i, "frame_hex": hex(&m.encode()), "message": m}),
            )?;
        }
        let t = ns(row.time_s);
        out.write(TOPIC_STATE, t, &json!({
            "segment": i, "position_m": row.position_m, "altitude_m": row.altitude_m, "grade": row.grade,
            "speed_mps": row.speed_mps, "speed_kmh": row.speed_mps * 3.6, "target_speed_mps": row.target_speed_mps,
            "soc": row.soc, "soc_pct": row.soc * 100.0, "gear": row.gear, "mode": row.mode.as_str()
        }))?;
        out.write(TOPIC_POWERTRAIN, t, &json!({
            "demand": row.demand, "engine_speed_rad_s": row.engine_speed_rad_s, "engine_torque_nm": row.engine_torque_nm,
            "motor_speed_rad_s": row.motor_speed_rad_s, "motor_torque_nm": row.motor_torque_nm,
            "battery_power_w": row.battery_power_w, "brake_force_n": row.brake_force_n,
            "fuel_g": row.fuel_g, "cumulative_fuel_g": row.cumulative_fuel_g
        }))?;
        out.write(TOPIC_PLAN, start_ns, &json!({"segment": i, "demand": plan}))?;
        out.write(TOPIC_SOLVER, start_ns, &json!({
            "segment": i, "solve_time_ms": row.solve_time_s * 1e3, "deadline_ms": row.deadline_s * 1e3,
            "deadline_missed": row.deadline_missed, "evaluations": row.evaluations, "plan_cost_g": row.plan_cost_g,
            "known_ahead_m": row.known_ahead_m
        }))?;
        if let Some(c) = self.coords {
            let p = c[(i + 1).min(c.len() - 1)];
            out.write(TOPIC_LOCATION, t, &json!({
                "timestamp": stamp(t), "frame_id": "wgs84", "latitude": p.lat_deg, "longitude": p.lon_deg,
                "altitude": row.altitude_m, "position_covariance": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "position_covariance_type": 0
            }))?;
        }
        if row.deadline_missed {
            self.log(
                t,
                3,
                format!(
                    "segment {i}: replan took {:.1} ms, deadline {:.1} ms; previous plan applied",
                    row.solve_time_s * 1e3,
                    row.deadline_s * 1e3
                ),
            )?;
        }
        if self.last_mode != Some(row.mode) {
            self.log(t, 2, format!("segment {i}: mode {}", row.mode.as_str()))?;
            self.last_mode = Some(row.mode);
        }
        let c = Clipped(row.clipped);
        if c.contains(Clipped::SOC_MIN_BOOST) || c.contains(Clipped::SOC_MAX_CHARGE) {
            self.log(
                t,
                2,
                format!(
                    "segment {i}: SoC limit ({})",
                    c.names().collect::<Vec<_>>().join(", ")
                ),
            )?;
        }
        self.start_ns = t;
        Ok(())
    }

    /// Ends the trace with `meta` as its `hevmpc` metadata record (known once the run is set
    /// up) and puts it in place, or reports the write that failed during the run (the temporary
    /// is then removed).
    pub fn finish(mut self, meta: BTreeMap<String, String>) -> anyhow::Result<()> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.out.metadata("hevmpc", meta)?;
        let w = self.out.into_inner()?;
        self.file.commit(w)
    }
}

impl SegmentSink for TraceWriter<'_> {
    fn segment(&mut self, messages: &[Message], row: &TraceRow, d: &Decision) -> ControlFlow<()> {
        match self.write_segment(messages, row, &d.plan) {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                self.error = Some(e);
                ControlFlow::Break(())
            }
        }
    }
}
