//! JSON Schemas of the MCAP topics (encoding `jsonschema`, messages `json`), so Foxglove and other
//! readers can type the fields without setup.

/// Version of the route and trace recordings. 2: ADASIS v2 frames in the specification's layout
/// and value scalings; 1 (hevmpc 0.1): hevmpc's own layout, migrated on reading
/// ([`crate::route::migrate_schema1`]). Other versions are refused.
pub const RECORDING_SCHEMA_VERSION: u32 = 2;
/// The oldest recording version readers still take.
pub const OLDEST_READABLE_SCHEMA_VERSION: u32 = 1;

fn object(title: &str, props: &[(&str, &str)]) -> String {
    let p: Vec<String> = props
        .iter()
        .map(|(k, t)| format!("\"{k}\":{{\"type\":\"{t}\"}}"))
        .collect();
    let req: Vec<String> = props.iter().map(|(k, _)| format!("\"{k}\"")).collect();
    format!(
        "{{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\",\"title\":\"{title}\",\"type\":\"object\",\"properties\":{{{}}},\"required\":[{}]}}",
        p.join(","),
        req.join(",")
    )
}

pub fn route_info() -> String {
    object(
        "hevmpc.RouteInfo",
        &[
            ("schema_version", "integer"),
            ("name", "string"),
            ("source", "string"),
            ("segment_length_m", "number"),
            ("segments", "integer"),
            ("length_m", "number"),
            ("altitude_min_m", "number"),
            ("altitude_max_m", "number"),
            ("max_speed_mps", "number"),
            ("coast", "boolean"),
            ("hevmpc_version", "string"),
        ],
    )
}

pub fn route_profile() -> String {
    object(
        "hevmpc.RouteProfile",
        &[
            ("segment", "integer"),
            ("grade", "number"),
            ("altitude_m", "number"),
        ],
    )
}

pub fn speed_target() -> String {
    object(
        "hevmpc.SpeedTarget",
        &[
            ("node", "integer"),
            ("distance_m", "number"),
            ("speed_mps", "number"),
            ("dwell_s", "number"),
        ],
    )
}

pub fn adasis() -> String {
    object(
        "hevmpc.AdasisFrame",
        &[
            ("segment", "integer"),
            ("frame_hex", "string"),
            ("message", "object"),
        ],
    )
}

pub fn vehicle_state() -> String {
    object(
        "hevmpc.VehicleState",
        &[
            ("segment", "integer"),
            ("position_m", "number"),
            ("altitude_m", "number"),
            ("grade", "number"),
            ("speed_mps", "number"),
            ("speed_kmh", "number"),
            ("target_speed_mps", "number"),
            ("soc", "number"),
            ("soc_pct", "number"),
            ("gear", "integer"),
            ("mode", "string"),
        ],
    )
}

pub fn powertrain() -> String {
    object(
        "hevmpc.Powertrain",
        &[
            ("demand", "number"),
            ("engine_speed_rad_s", "number"),
            ("engine_torque_nm", "number"),
            ("motor_speed_rad_s", "number"),
            ("motor_torque_nm", "number"),
            ("battery_power_w", "number"),
            ("brake_force_n", "number"),
            ("fuel_g", "number"),
            ("cumulative_fuel_g", "number"),
        ],
    )
}

pub fn plan() -> String {
    object(
        "hevmpc.Plan",
        &[("segment", "integer"), ("demand", "array")],
    )
}

pub fn solver() -> String {
    object(
        "hevmpc.Solver",
        &[
            ("segment", "integer"),
            ("solve_time_ms", "number"),
            ("deadline_ms", "number"),
            ("deadline_missed", "boolean"),
            ("evaluations", "integer"),
            ("plan_cost_g", "number"),
            ("known_ahead_m", "number"),
        ],
    )
}

pub fn live_state() -> String {
    object(
        "hevmpc.LiveState",
        &[
            ("segment", "integer"),
            ("t", "number"),
            ("position_m", "number"),
            ("speed_mps", "number"),
            ("soc", "number"),
            ("gear", "integer"),
        ],
    )
}

pub fn command() -> String {
    object(
        "hevmpc.Command",
        &[
            ("segment", "integer"),
            ("t", "number"),
            ("demand", "number"),
            ("controller", "string"),
            ("solve_time_ms", "number"),
            ("deadline_ms", "number"),
            ("deadline_missed", "boolean"),
            ("known_ahead_m", "number"),
        ],
    )
}

/// foxglove.Log (well-known schema).
pub fn foxglove_log() -> String {
    r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"foxglove.Log","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"level":{"type":"integer"},"message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer"}}}"#.to_string()
}

/// foxglove.LocationFix (well-known schema).
pub fn foxglove_location_fix() -> String {
    r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"foxglove.LocationFix","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"latitude":{"type":"number"},"longitude":{"type":"number"},"altitude":{"type":"number"},"position_covariance":{"type":"array","items":{"type":"number"}},"position_covariance_type":{"type":"integer"}}}"#.to_string()
}
