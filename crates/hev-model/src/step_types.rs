//! Inputs and outputs of the segment step (thesis Table 9, extended with diagnostics).

use serde::{Deserialize, Serialize};

/// One road segment as the step sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Segment length, m.
    pub length_m: f64,
    /// Mean grade over the segment, rise/run (0.08 = 8 %), negative downhill.
    pub grade: f64,
    /// Speed target at the end of the segment, m/s (from the speed profile).
    pub target_speed_mps: f64,
    /// Highest speed free coasting may reach, m/s (v_max of the profile).
    pub max_speed_mps: f64,
    /// Free coasting allowed when the slope pulls harder than rolling and aero resistance
    /// (thesis `accOverride`, §5.3.1).
    pub coast: bool,
    /// Standstill at the end of the segment, s (a stop of a drive cycle; 0 = none). The target
    /// speed of a segment with a stop is 0.
    #[serde(default)]
    pub dwell_s: f64,
}

/// What the vehicle carries from segment to segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Speed, m/s.
    pub speed_mps: f64,
    /// State of charge, fraction.
    pub soc: f64,
    /// Engaged gear, 1-based.
    pub gear: u8,
    /// Whether the engine runs (always true once driven without stop/start).
    #[serde(default)]
    pub engine_on: bool,
    /// Time since the engine last started or stopped, s (saturates at [`ENGINE_STATE_CAP_S`]).
    #[serde(default = "engine_state_cap")]
    pub engine_state_s: f64,
}

/// Where [`VehicleState::engine_state_s`] stops counting, s: longer than any dwell rule.
pub const ENGINE_STATE_CAP_S: f64 = 1000.0;

fn engine_state_cap() -> f64 {
    ENGINE_STATE_CAP_S
}

impl VehicleState {
    /// A state with the engine stopped long enough ago that no dwell rule holds it.
    pub fn new(speed_mps: f64, soc: f64, gear: u8) -> Self {
        VehicleState {
            speed_mps,
            soc,
            gear,
            engine_on: false,
            engine_state_s: ENGINE_STATE_CAP_S,
        }
    }
}

/// Hybrid operating mode over a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Motor alone drives, engine declutched (idling or stopped).
    Ev,
    /// Engine and motor drive together.
    Boost,
    /// Engine alone drives.
    EngineOnly,
    /// Engine drives and also charges the battery through the generator.
    Generation,
    /// Braking with the generator (friction brakes may add).
    Regeneration,
    /// No traction and no braking.
    Coasting,
    /// Braking with friction brakes only.
    FrictionBraking,
    /// Standing or creeping at the speed floor without traction.
    Idle,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Ev => "ev",
            Mode::Boost => "boost",
            Mode::EngineOnly => "engine_only",
            Mode::Generation => "generation",
            Mode::Regeneration => "regeneration",
            Mode::Coasting => "coasting",
            Mode::FrictionBraking => "friction_braking",
            Mode::Idle => "idle",
        }
    }
}

/// State of the engine clutch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Clutch {
    /// Engine declutched (idling or stopped).
    #[default]
    Open,
    /// Engine turns with the gearbox input.
    Locked,
    /// Launch below the lowest gear's minimum input speed: the engine holds its launch speed.
    Slipping,
}

/// Why the step did not shift into the most efficient gear.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShiftInhibit {
    /// No inhibit: the selected gear is the optimal one (or the current one was infeasible).
    #[default]
    None,
    /// The optimal gear is better than the current gear by less than the hysteresis.
    GainBelowThreshold,
    /// Two or more gears away: the intermediate gear towards the optimum was taken instead.
    IntermediateGear,
}

/// What the step had to clip to keep the result feasible (bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clipped(pub u16);

impl Clipped {
    pub const NONE: Clipped = Clipped(0);
    /// A non-finite or out-of-range input was replaced.
    pub const BAD_INPUT: Clipped = Clipped(1 << 0);
    /// Engine and motor could not deliver the traction: speed fell short of the target.
    pub const TRACTION_LIMIT: Clipped = Clipped(1 << 1);
    /// Regeneration and friction brakes could not slow the vehicle enough.
    pub const BRAKE_LIMIT: Clipped = Clipped(1 << 2);
    /// Motor power cut by the battery (power, current or SoC-window limit).
    pub const BATTERY_LIMIT: Clipped = Clipped(1 << 3);
    /// Boost demanded at or below SoC_min: no boost.
    pub const SOC_MIN_BOOST: Clipped = Clipped(1 << 4);
    /// Generation or regeneration at or above SoC_max: none.
    pub const SOC_MAX_CHARGE: Clipped = Clipped(1 << 5);
    /// Generation cut because the engine would exceed full load.
    pub const GENERATION_LIMIT: Clipped = Clipped(1 << 6);
    /// The engine ran below the minimum boost torque because the motor could not cover the request.
    pub const ENGINE_BELOW_MIN_TORQUE: Clipped = Clipped(1 << 7);
    /// No gear keeps the gearbox input inside its speed window (launch or over-speed).
    pub const NO_GEAR_IN_WINDOW: Clipped = Clipped(1 << 8);
    /// Both speeds were below the speed floor: the segment was traversed at the floor speed.
    pub const SPEED_FLOOR: Clipped = Clipped(1 << 9);
    /// The motor demand was cut to the traction request (more would not be used in EV).
    pub const DEMAND_ABOVE_REQUEST: Clipped = Clipped(1 << 10);
    /// At SoC_min the motor generated the accessories' load the battery could not carry (the
    /// engine drove it, or the wheels when braking or coasting).
    pub const ACCESSORY_GENERATION: Clipped = Clipped(1 << 11);

    const NAMES: [&'static str; 12] = [
        "bad_input",
        "traction_limit",
        "brake_limit",
        "battery_limit",
        "soc_min_boost",
        "soc_max_charge",
        "generation_limit",
        "engine_below_min_torque",
        "no_gear_in_window",
        "speed_floor",
        "demand_above_request",
        "accessory_generation",
    ];

    pub fn contains(self, other: Clipped) -> bool {
        self.0 & other.0 == other.0
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Names of the set bits, for logs.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::NAMES
            .iter()
            .enumerate()
            .filter(move |(i, _)| self.0 & (1 << i) != 0)
            .map(|(_, n)| *n)
    }
}

impl std::ops::BitOr for Clipped {
    type Output = Clipped;
    fn bitor(self, rhs: Clipped) -> Clipped {
        Clipped(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for Clipped {
    fn bitor_assign(&mut self, rhs: Clipped) {
        self.0 |= rhs.0;
    }
}

/// Everything the step computed, for traces and checks. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Mean acceleration over the segment, m/s².
    pub acceleration_mps2: f64,
    /// Traction force delivered at the wheels, N (negative = braking).
    pub traction_force_n: f64,
    /// Required minus delivered force when the step could not deliver exactly, N.
    pub force_residual_n: f64,
    /// Friction brake force at the wheels, N (≥ 0).
    pub brake_force_n: f64,
    pub engine_speed_rad_s: f64,
    pub engine_torque_nm: f64,
    pub engine_fuel_rate_g_s: f64,
    pub clutch: Clutch,
    pub motor_speed_rad_s: f64,
    /// Motor torque, Nm (+ motor, − generator).
    pub motor_torque_nm: f64,
    pub motor_efficiency: f64,
    /// Motor electrical power at the battery terminals, W (+ drawn from the battery).
    pub motor_electrical_power_w: f64,
    /// Battery terminal current, A (+ discharge).
    pub battery_current_a: f64,
    pub battery_voltage_v: f64,
    pub battery_ocv_v: f64,
    pub battery_joule_loss_w: f64,
    pub battery_coulomb_loss_w: f64,
    /// Chemical energy leaving the battery over the segment, J (+ discharge).
    pub battery_chemical_energy_j: f64,
    /// Energy at the battery terminals over the segment, J (+ discharge).
    pub battery_terminal_energy_j: f64,
    /// Energy lost in the battery (Joule and Coulomb) over the segment, J: every draw, crank
    /// and dwell included (the rates above are the driving draw's).
    pub battery_loss_j: f64,
    /// Mechanical work of the engine at its crankshaft over the segment, J.
    pub engine_work_j: f64,
    /// Whether the engine was started in this segment (its start cost is in fuel and battery energy).
    pub engine_started: bool,
    /// Fuel burnt standing still during the segment's dwell, g (part of the step's fuel).
    pub dwell_fuel_g: f64,
    /// Part of the dwell the engine ran at idle speed to carry the accessories because the
    /// battery had reached SoC_min, s (its fuel is in `dwell_fuel_g`).
    pub idle_charge_s: f64,
    /// Energy the accessories drew from the battery terminals, J (dwell included; not the part
    /// of a stop the engine carried them, `idle_charge_s`).
    pub accessory_energy_j: f64,
    /// Work of the friction brakes, J (with the kinetic energy braked away for a dwell).
    pub brake_work_j: f64,
    /// Driveline efficiency of the selected gear (the gear-choice criterion).
    pub driveline_efficiency: f64,
    /// Bit mask of gears (bit g-1) that were feasible.
    pub feasible_gears: u8,
    pub shift_inhibit: ShiftInhibit,
    pub clipped: Clipped,
}

/// Result of one segment step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    pub next: VehicleState,
    /// Fuel burnt over the segment, g.
    pub fuel_g: f64,
    /// Time to cover the segment, s.
    pub time_s: f64,
    pub mode: Mode,
    pub diag: Diagnostics,
}
