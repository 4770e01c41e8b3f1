//! The real-world anchors the real-car profile is validated against (docs/validation.md), and
//! the runs that produce the model's side: public drive cycles driven by a controller, steady
//! speeds on a flat road.

use std::path::{Path, PathBuf};

use ehorizon::import::route_from_drive_cycle;
use ehorizon::{Route, SpeedPlan};
use hev_model::units::GASOLINE_DENSITY_KG_M3;
use hev_model::{Segment, Vehicle, VehicleState};

use crate::summary::Summary;

/// L/100 km from US miles per gallon.
pub fn mpg_to_l_per_100km(mpg: f64) -> f64 {
    235.214_583 / mpg
}

/// One EPA dyno result of the 2022 IONIQ hybrid Blue (Test Car List, ETW 3250 lb, unadjusted).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// Cycle file stem in `data/cycles/`.
    pub cycle: &'static str,
    /// EPA test procedure the figure comes from.
    pub procedure: &'static str,
    pub mpg: f64,
}

impl Anchor {
    pub fn l_per_100km(&self) -> f64 {
        mpg_to_l_per_100km(self.mpg)
    }

    /// The anchor as fuel mass over a distance, g (at the density hevmpc reports volumes with).
    pub fn fuel_g(&self, distance_m: f64) -> f64 {
        self.l_per_100km() * distance_m / 100_000.0 * GASOLINE_DENSITY_KG_M3
    }
}

/// The EPA anchors (data/sources/epa/epa_test_car_list_MY2022_ioniq_niro_hev.csv, RND_ADJ_FE).
pub const ANCHORS: [Anchor; 3] = [
    Anchor {
        cycle: "udds",
        procedure: "FTP-75 (includes a cold-start bag)",
        mpg: 80.8,
    },
    Anchor {
        cycle: "hwfet",
        procedure: "HWFE",
        mpg: 80.1,
    },
    Anchor {
        cycle: "us06",
        procedure: "US06",
        mpg: 54.1,
    },
];

/// The shipped drive cycle `name` (e.g. "udds"), found relative to this crate.
pub fn cycle_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../data/cycles/{name}.csv"))
}

/// A shipped cycle as a route (50 m segments, stops kept) with its recorded speed as target.
pub fn cycle_route(name: &str) -> Result<(Route, SpeedPlan), ehorizon::RouteError> {
    let route = route_from_drive_cycle(&cycle_path(name), 50.0)?;
    let speed = SpeedPlan::recorded(&route)?;
    Ok((route, speed))
}

/// Duration of a 1 Hz cycle file (last time stamp minus first), s.
pub fn cycle_duration_s(name: &str) -> Result<f64, String> {
    let text = std::fs::read_to_string(cycle_path(name)).map_err(|e| e.to_string())?;
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.trim().parse().ok())
        .collect();
    match (times.first(), times.last()) {
        (Some(a), Some(b)) => Ok(b - a),
        _ => Err(format!("{name}: no time column")),
    }
}

/// Relative deviation of a model figure from its anchor, %.
pub fn deviation_percent(model: &Summary, anchor: &Anchor) -> f64 {
    (model.fuel_corrected_g / anchor.fuel_g(model.distance_m) - 1.0) * 100.0
}

/// Fuel of `length_m` on a flat road at constant `speed_mps` with motor demand `demand`, g, and
/// the state after it (the SoC change shows what the demand charged or spent).
pub fn steady_fuel_g(
    vehicle: &Vehicle,
    speed_mps: f64,
    length_m: f64,
    soc: f64,
    demand: f64,
) -> (f64, VehicleState) {
    let seg = Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: speed_mps,
        max_speed_mps: speed_mps,
        coast: false,
        dwell_s: 0.0,
    };
    let mut s = VehicleState::new(speed_mps, soc, 1);
    s.gear = vehicle.step(&s, 0.0, &seg).next.gear;
    let mut fuel = 0.0;
    for _ in 0..(length_m / 50.0).round() as usize {
        let o = vehicle.step(&s, demand, &seg);
        fuel += o.fuel_g;
        s = o.next;
    }
    (fuel, s)
}
