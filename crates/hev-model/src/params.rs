//! The vehicle parameter file (TOML), as written by people: edge units (rpm, %) are named in the
//! field names. [`crate::Vehicle::load`] validates it and converts it to SI.

use serde::{Deserialize, Serialize};

/// One P2 parallel hybrid: chassis, environment, transmission, engine, motor, battery, shift logic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleFile {
    /// Human-readable name, e.g. "Hyundai Ioniq Hybrid 2020 (hevmpc model)".
    pub name: String,
    pub chassis: ChassisParams,
    pub environment: EnvironmentParams,
    pub transmission: TransmissionParams,
    pub engine: EngineParams,
    pub motor: MotorParams,
    pub battery: BatteryParams,
    #[serde(default)]
    pub shift: ShiftParams,
    /// Road load in the coast-down form; when given, the chassis' rolling resistance, drag
    /// coefficient and frontal area must be left out.
    #[serde(default)]
    pub road_load: Option<RoadLoadParams>,
    #[serde(default)]
    pub accessories: AccessoryParams,
}

/// Mass, aerodynamics, tyres and brakes (thesis Table 2, §4.6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisParams {
    /// Total vehicle mass including payload, kg.
    pub mass_kg: f64,
    /// Aerodynamic drag coefficient C_x, dimensionless (physical road load; not with `[road_load]`).
    #[serde(default)]
    pub drag_coefficient: Option<f64>,
    /// Frontal area S_x, m² (physical road load; not with `[road_load]`).
    #[serde(default)]
    pub frontal_area_m2: Option<f64>,
    /// Dynamic tyre radius r_dyn, m.
    pub wheel_radius_m: f64,
    /// Rolling resistance coefficient c_roll, dimensionless (physical road load; not with `[road_load]`).
    #[serde(default)]
    pub rolling_resistance: Option<f64>,
    /// Maximum friction brake force at the wheels, N.
    pub max_brake_force_n: f64,
}

/// Ambient constants (thesis Table 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentParams {
    /// Air density, kg/m³.
    pub air_density_kg_m3: f64,
    /// Gravitational acceleration, m/s².
    pub gravity_m_s2: f64,
}

/// Gearbox and final drive (thesis Table 5, §5.3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransmissionParams {
    /// Ratio of each gear, first gear first (1 to 8 gears).
    pub gear_ratios: Vec<f64>,
    /// Efficiency of each gear, in (0, 1].
    pub gear_efficiencies: Vec<f64>,
    pub final_drive_ratio: f64,
    /// Final drive efficiency, in (0, 1].
    pub final_drive_efficiency: f64,
    /// Gearbox input speed below which a gear is not used with the engine clutched (downshift bound), rpm.
    pub input_speed_min_rpm: f64,
    /// Gearbox input speed above which a gear is not used (upshift bound), rpm.
    pub input_speed_max_rpm: f64,
}

/// Combustion engine (thesis §4.2, §5.3.2.1, §5.3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineParams {
    /// CSV fuel-rate map, g/s over rpm × Nm, relative to the TOML file.
    pub fuel_map: String,
    /// CSV full-load (wide-open-throttle) torque curve, Nm over rpm, relative to the TOML file.
    pub max_torque_curve: String,
    /// Lower heating value of the fuel, J/g (thesis: 43.4 MJ/kg = 43 400 J/g).
    pub lhv_j_per_g: f64,
    /// Friction (zero-fuel) torque at idle speed, Nm; negative.
    pub friction_torque_nm: f64,
    /// Idle speed, rpm.
    pub idle_speed_rpm: f64,
    /// Fuel rate when idling declutched, g/s.
    pub idle_fuel_g_s: f64,
    /// Below this torque the engine is declutched and idles while the motor covers the request, Nm.
    pub min_boost_torque_nm: f64,
    /// Engine speed held while the clutch slips to launch from below the lowest gear's minimum input speed, rpm.
    pub launch_speed_rpm: f64,
    /// Maximum engine speed, rpm.
    pub max_speed_rpm: f64,
    /// Engine stop/start. Absent: the engine idles whenever it is declutched (the thesis' rule).
    #[serde(default)]
    pub stop_start: Option<StopStartParams>,
}

/// Engine stop/start: the engine stops when declutched, with dwell rules against chatter and a
/// cost per start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopStartParams {
    /// A started engine runs at least this long (idling when declutched before then), s.
    pub min_on_s: f64,
    /// A stopped engine stays off at least this long if the motor can drive alone, s.
    pub min_off_s: f64,
    /// Fuel of one start (injection before and during synchronisation), g.
    pub start_fuel_g: f64,
    /// Battery energy of one start (cranking the engine to idle speed), J at the terminals.
    pub start_energy_j: f64,
}

/// Road load F = A + B·v + C·v² on a flat road, as coast-down coefficients are published (EPA
/// target coefficients, WLTP road loads). Give the SI set or the US set, not both. The grade
/// force and the inertia come from `chassis.mass_kg`; A is scaled by cos(grade) as rolling
/// resistance is.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadLoadParams {
    pub a_n: Option<f64>,
    pub b_n_per_mps: Option<f64>,
    pub c_n_per_mps2: Option<f64>,
    pub a_lbf: Option<f64>,
    pub b_lbf_per_mph: Option<f64>,
    pub c_lbf_per_mph2: Option<f64>,
}

/// Electrical loads besides the traction motor.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessoryParams {
    /// Constant electric load on the high-voltage battery (12 V net through the DC/DC), W.
    #[serde(default)]
    pub electric_load_w: f64,
}

/// Motor/generator with inverter (thesis §4.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// CSV combined motor+inverter efficiency map over rpm × Nm (negative torque = generator), relative to the TOML.
    pub efficiency_map: String,
    /// CSV maximum torque curve (same in motor and generator regime), Nm over rpm, relative to the TOML.
    pub max_torque_curve: String,
}

/// High-voltage battery, Rint model (thesis §4.4, Table 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryParams {
    /// CSV with columns soc, ocv_V, r_discharge_ohm, r_charge_ohm, relative to the TOML.
    pub map: String,
    /// Capacity, Ah.
    pub capacity_ah: f64,
    /// Nominal voltage, V (informational; the OCV curve is what the model uses).
    pub nominal_voltage_v: f64,
    /// Coulombic efficiency, in (0, 1].
    pub coulombic_efficiency: f64,
    /// Lowest SoC, fraction: no boost below it.
    pub soc_min: f64,
    /// Highest SoC, fraction: no generation or regeneration above it.
    pub soc_max: f64,
    /// Maximum discharge power at the terminals, W.
    pub max_discharge_power_w: f64,
    /// Maximum charge power at the terminals, W.
    pub max_charge_power_w: f64,
    /// Maximum terminal current magnitude, A.
    pub max_current_a: f64,
    /// Lowest terminal voltage, V: discharge power is limited so the terminal stays above it.
    #[serde(default)]
    pub min_voltage_v: Option<f64>,
    /// Highest terminal voltage, V: charge power is limited so the terminal stays below it.
    #[serde(default)]
    pub max_voltage_v: Option<f64>,
}

/// Gear choice and shift inhibit (thesis §5.3.2.2–5.3.2.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftParams {
    /// A shift away from a feasible current gear happens only if the driveline efficiency gains at
    /// least this much (absolute, fraction), which stops oscillation between gears of near-equal merit.
    pub efficiency_hysteresis: f64,
    /// Fuel energy that one joule at the battery terminals is worth when gears are compared
    /// (the gear criterion is P_wheel / (P_fuel + s·P_battery)). About 1/(η_engine·η_generator) on the
    /// charge-sustaining path; 2.5 is the usual ECMS-range value.
    #[serde(default = "default_battery_equivalence")]
    pub battery_equivalence: f64,
}

fn default_battery_equivalence() -> f64 {
    2.5
}

impl Default for ShiftParams {
    fn default() -> Self {
        ShiftParams {
            efficiency_hysteresis: 0.005,
            battery_equivalence: default_battery_equivalence(),
        }
    }
}
