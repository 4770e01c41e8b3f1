//! The replay trace (`hevmpc replay -o trace.mcap`): everything the controller saw and did, on
//! named JSON topics with log time = simulated time, openable in Foxglove without setup.

use std::collections::BTreeMap;
use std::path::Path;

use ems::LoopResult;
use hev_model::{Clipped, Mode};
use serde_json::json;

use crate::atomic::write_atomic;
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

/// Writes the trace of `result` on `rec`, with `meta` as the `hevmpc` metadata record.
pub fn write_trace(
    path: &Path,
    rec: &RouteRecording,
    result: &LoopResult,
    meta: BTreeMap<String, String>,
) -> anyhow::Result<()> {
    write_atomic(path, |w| {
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
        out.metadata("hevmpc", meta)?;
        let ns = |s: f64| (s * 1e9).round() as u64;
        let mut start_ns = 0u64;
        let mut k = 0;
        let mut last_mode: Option<Mode> = None;
        let log = |out: &mut McapOut<_>, t: u64, level: u8, message: String| {
            out.write(TOPIC_LOG, t, &json!({"timestamp": stamp(t), "level": level, "message": message, "name": "hevmpc", "file": "", "line": 0}))
        };
        for (i, row) in result.trace.iter().enumerate() {
            // Messages that arrived before this segment, at its start time.
            while k < result.messages.len() && result.messages[k].0 == i {
                let m = &result.messages[k].1;
                out.write(
                    TOPIC_ADASIS,
                    start_ns,
                    &json!({"segment": i, "frame_hex": hex(&m.encode()), "message": m}),
                )?;
                k += 1;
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
            out.write(
                TOPIC_PLAN,
                start_ns,
                &json!({"segment": i, "demand": result.plans[i]}),
            )?;
            out.write(TOPIC_SOLVER, start_ns, &json!({
                "segment": i, "solve_time_ms": row.solve_time_s * 1e3, "deadline_ms": row.deadline_s * 1e3,
                "deadline_missed": row.deadline_missed, "evaluations": row.evaluations, "plan_cost_g": row.plan_cost_g,
                "known_ahead_m": row.known_ahead_m
            }))?;
            if let Some(c) = coords {
                let p = c[(i + 1).min(c.len() - 1)];
                out.write(TOPIC_LOCATION, t, &json!({
                    "timestamp": stamp(t), "frame_id": "wgs84", "latitude": p.lat_deg, "longitude": p.lon_deg,
                    "altitude": row.altitude_m, "position_covariance": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "position_covariance_type": 0
                }))?;
            }
            if row.deadline_missed {
                log(&mut out, t, 3, format!("segment {i}: replan took {:.1} ms, deadline {:.1} ms; previous plan applied", row.solve_time_s * 1e3, row.deadline_s * 1e3))?;
            }
            if last_mode != Some(row.mode) {
                log(
                    &mut out,
                    t,
                    2,
                    format!("segment {i}: mode {}", row.mode.as_str()),
                )?;
                last_mode = Some(row.mode);
            }
            let c = Clipped(row.clipped);
            if c.contains(Clipped::SOC_MIN_BOOST) || c.contains(Clipped::SOC_MAX_CHARGE) {
                log(
                    &mut out,
                    t,
                    2,
                    format!(
                        "segment {i}: SoC limit ({})",
                        c.names().collect::<Vec<_>>().join(", ")
                    ),
                )?;
            }
            start_ns = t;
        }
        out.finish()
    })
}
