//! The vehicle profiles shipped with hevmpc, embedded at build time: a program built on this crate
//! needs no data folder. `hevmpc data export DIR` writes them out for editing.

use std::path::Path;

/// A shipped file: its path under `data/` and its text.
#[derive(Debug, Clone, Copy)]
pub struct ShippedFile {
    pub path: &'static str,
    pub text: &'static str,
}

macro_rules! shipped {
    ($($p:literal),* $(,)?) => {
        &[$(ShippedFile { path: $p, text: include_str!(concat!("../../../data/", $p)) }),*]
    };
}

/// Every shipped vehicle file.
pub const FILES: &[ShippedFile] = shipped![
    "vehicles/ioniq-hybrid-2020/vehicle.toml",
    "vehicles/ioniq-hybrid-2020/engine_fuel_map.csv",
    "vehicles/ioniq-hybrid-2020/engine_max_torque.csv",
    "vehicles/ioniq-hybrid-2020/motor_efficiency.csv",
    "vehicles/ioniq-hybrid-2020/motor_max_torque.csv",
    "vehicles/ioniq-hybrid-2020/battery.csv",
    "vehicles/ioniq-hybrid-2020-thesis/vehicle.toml",
    "vehicles/ioniq-hybrid-2020-thesis/engine_fuel_map.csv",
    "vehicles/ioniq-hybrid-2020-thesis/engine_max_torque.csv",
    "vehicles/ioniq-hybrid-2020-thesis/motor_efficiency.csv",
    "vehicles/ioniq-hybrid-2020-thesis/motor_max_torque.csv",
    "vehicles/ioniq-hybrid-2020-thesis/battery.csv",
];

/// The real car, validated in docs/validation.md; the default everywhere.
pub const DEFAULT_VEHICLE: &str = "ioniq-hybrid-2020";
/// The reference thesis' parameters and rules, for reproducing it.
pub const THESIS_VEHICLE: &str = "ioniq-hybrid-2020-thesis";
/// The shipped profiles, by name.
pub const VEHICLES: [&str; 2] = [DEFAULT_VEHICLE, THESIS_VEHICLE];

/// How a shipped file is named in a vehicle's `source` and in error messages.
pub const PREFIX: &str = "shipped:";

/// The `source` path of a shipped profile's TOML, e.g. `shipped:vehicles/ioniq-hybrid-2020/vehicle.toml`.
pub fn vehicle_source(name: &str) -> String {
    format!("{PREFIX}vehicles/{name}/vehicle.toml")
}

/// The text of a shipped file named by its `source`-style path (`shipped:vehicles/…`).
pub fn text(path: &Path) -> Option<&'static str> {
    let rel = path.to_str()?.strip_prefix(PREFIX)?;
    FILES.iter().find(|f| f.path == rel).map(|f| f.text)
}

/// Whether `name` selects a shipped profile (a bare name, not a path).
pub fn is_vehicle(name: &str) -> bool {
    VEHICLES.contains(&name)
}
