//! The validated vehicle in SI units, built from a [`VehicleFile`] and its CSV maps.

use std::path::{Path, PathBuf};

use crate::error::ModelError;
use crate::maps::{self, BatteryTables};
use crate::params::VehicleFile;
use crate::shipped;
use crate::table::{Table1, Table2};
use crate::units::rpm_to_rad_s;

/// Most gears a vehicle may have (the step evaluates gears in fixed-size arrays).
pub const MAX_GEARS: usize = 8;

/// A P2 parallel hybrid ready to simulate. Cheap to clone (maps are small).
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub(crate) name: String,
    /// Where the vehicle was loaded from (for trace metadata); empty if built in memory.
    pub(crate) source: PathBuf,
    /// Mass for inertia and grade force, kg.
    pub(crate) mass_kg: f64,
    /// Flat-road resistance F = A + B·v + C·v², from either form the file gives.
    pub(crate) road_load: RoadLoad,
    pub(crate) wheel_radius_m: f64,
    pub(crate) max_brake_force_n: f64,
    /// Constant electric load on the battery besides the motor, W.
    pub(crate) accessory_load_w: f64,
    pub(crate) air_density_kg_m3: f64,
    pub(crate) gravity_m_s2: f64,
    pub(crate) gear_ratios: Vec<f64>,
    pub(crate) gear_efficiencies: Vec<f64>,
    pub(crate) final_drive_ratio: f64,
    pub(crate) final_drive_efficiency: f64,
    pub(crate) input_speed_min_rad_s: f64,
    pub(crate) input_speed_max_rad_s: f64,
    pub(crate) engine: EngineModel,
    pub(crate) motor: MotorModel,
    pub(crate) battery: BatteryModel,
    pub(crate) shift_efficiency_hysteresis: f64,
    pub(crate) shift_battery_equivalence: f64,
    /// Per gear: gearbox input speed per vehicle speed, (rad/s)/(m/s). Derived at load.
    pub(crate) speed_factor: [f64; MAX_GEARS],
    /// Per gear: overall ratio r_G·r_FD. Derived at load.
    pub(crate) overall: [f64; MAX_GEARS],
    /// Per gear: η_G·η_FD. Derived at load.
    pub(crate) driveline_eta: [f64; MAX_GEARS],
    /// Coulombic efficiency over a current that carries the accessories at every SoC
    /// ([`BatteryModel::carrying_current_bound_a`]), s/C: charge above SoC_min times this is a
    /// segment time over which the battery surely carries them (0: no such current). Derived
    /// at load.
    pub(crate) accessory_window_s_per_c: f64,
}

/// Read access to the validated parameters: a vehicle changes only through its constructors and
/// `with_*` methods, so the per-gear factors derived at load can never go stale.
impl Vehicle {
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Where the vehicle was loaded from (for trace metadata); empty if built in memory.
    pub fn source(&self) -> &Path {
        &self.source
    }
    /// Mass for inertia and grade force, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }
    /// Flat-road resistance F = A + B·v + C·v², from either form the file gives.
    pub fn road_load(&self) -> &RoadLoad {
        &self.road_load
    }
    pub fn wheel_radius_m(&self) -> f64 {
        self.wheel_radius_m
    }
    pub fn max_brake_force_n(&self) -> f64 {
        self.max_brake_force_n
    }
    /// Constant electric load on the battery besides the motor, W.
    pub fn accessory_load_w(&self) -> f64 {
        self.accessory_load_w
    }
    pub fn air_density_kg_m3(&self) -> f64 {
        self.air_density_kg_m3
    }
    pub fn gravity_m_s2(&self) -> f64 {
        self.gravity_m_s2
    }
    pub fn gear_ratios(&self) -> &[f64] {
        &self.gear_ratios
    }
    pub fn gear_efficiencies(&self) -> &[f64] {
        &self.gear_efficiencies
    }
    pub fn final_drive_ratio(&self) -> f64 {
        self.final_drive_ratio
    }
    pub fn final_drive_efficiency(&self) -> f64 {
        self.final_drive_efficiency
    }
    pub fn input_speed_min_rad_s(&self) -> f64 {
        self.input_speed_min_rad_s
    }
    pub fn input_speed_max_rad_s(&self) -> f64 {
        self.input_speed_max_rad_s
    }
    pub fn engine(&self) -> &EngineModel {
        &self.engine
    }
    pub fn motor(&self) -> &MotorModel {
        &self.motor
    }
    pub fn battery(&self) -> &BatteryModel {
        &self.battery
    }
    /// The battery's cell point at `soc` with its limits' SoC-only parts, for a planner that
    /// steps many segments from the same SoCs ([`Vehicle::step_with_split`], DP's grid); it
    /// knows this vehicle's accessory load, so use it with this vehicle only.
    #[inline]
    pub fn soc_point(&self, soc: f64) -> crate::battery::SocPoint {
        self.battery.soc_point_carrying(soc, self.accessory_load_w)
    }

    /// [`Self::soc_point`] for a point used once (a planner's step at a SoC of its own): its
    /// load window from one bound for all SoCs, cheaper to find and shorter than the point's
    /// own, which spares most steps far from SoC_min the battery's gate.
    #[inline]
    pub fn soc_point_once(&self, soc: f64) -> crate::battery::SocPoint {
        let bat = &self.battery;
        bat.soc_point_within(bat.soc_point(soc), self.accessory_window_s_per_c)
    }

    pub fn shift_efficiency_hysteresis(&self) -> f64 {
        self.shift_efficiency_hysteresis
    }
    pub fn shift_battery_equivalence(&self) -> f64 {
        self.shift_battery_equivalence
    }

    /// A copy that says it came from `source` (a path, or `shipped:…`); for metadata only.
    pub fn with_source(mut self, source: impl Into<PathBuf>) -> Self {
        self.source = source.into();
        self
    }
}

/// Engine maps and constants, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineModel {
    /// Fuel rate, g/s over (rad/s, Nm).
    pub fuel_map: Table2,
    /// Full-load torque, Nm over rad/s.
    pub max_torque: Table1,
    pub lhv_j_per_g: f64,
    pub friction_torque_nm: f64,
    pub idle_speed_rad_s: f64,
    pub idle_fuel_g_s: f64,
    pub min_boost_torque_nm: f64,
    pub launch_speed_rad_s: f64,
    pub max_speed_rad_s: f64,
    /// Stop/start rules; None: the engine idles whenever declutched.
    pub stop_start: Option<StopStart>,
}

/// Engine stop/start rules, SI (see [`crate::params::StopStartParams`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopStart {
    pub min_on_s: f64,
    pub min_off_s: f64,
    pub start_fuel_g: f64,
    pub start_energy_j: f64,
}

impl StopStart {
    /// Whether an engine `engine_on` for `clock_s` s is still held by its rule (the minimum
    /// on-time keeps a started engine running, the minimum off-time a stopped one off).
    #[inline]
    pub fn holds(&self, engine_on: bool, clock_s: f64) -> bool {
        clock_s
            < if engine_on {
                self.min_on_s
            } else {
                self.min_off_s
            }
    }

    /// How long a running engine, on for `clock_s` s, idles at a stop of `dwell_s` s before it
    /// may stop, s (what is left of its minimum on-time, at most the stop).
    #[inline]
    pub fn idle_at_stop_s(&self, clock_s: f64, dwell_s: f64) -> f64 {
        (self.min_on_s - clock_s).clamp(0.0, dwell_s)
    }
}

/// Flat-road resistance F(v) = A + B·v + C·v², N with v in m/s. On a grade A is scaled by cos α.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadLoad {
    pub a_n: f64,
    pub b_n_per_mps: f64,
    pub c_n_per_mps2: f64,
    /// Which form the file used (for traces and docs).
    pub form: RoadLoadForm,
}

/// How a road load was specified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RoadLoadForm {
    /// c_roll·m·g + ½·ρ·C_d·A·v² (thesis eq. 21, 23).
    Physical {
        rolling_resistance: f64,
        drag_coefficient: f64,
        frontal_area_m2: f64,
    },
    /// Published coast-down coefficients.
    CoastDown,
}

/// Motor/generator maps, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorModel {
    /// Combined motor+inverter efficiency over (rad/s, Nm), negative torque = generator.
    pub efficiency: Table2,
    /// Maximum torque magnitude, Nm over rad/s.
    pub max_torque: Table1,
}

/// Battery Rint model parameters, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct BatteryModel {
    pub tables: BatteryTables,
    pub capacity_ah: f64,
    pub nominal_voltage_v: f64,
    pub coulombic_efficiency: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    pub max_discharge_power_w: f64,
    pub max_charge_power_w: f64,
    pub max_current_a: f64,
    /// Terminal voltage window, V (0 and infinity when the file gives none).
    pub min_voltage_v: f64,
    pub max_voltage_v: f64,
}

impl BatteryModel {
    /// Charge capacity in coulombs.
    pub fn capacity_c(&self) -> f64 {
        self.capacity_ah * 3600.0
    }
}

struct Check<'a> {
    file: &'a Path,
}

impl Check<'_> {
    fn positive(&self, field: &str, v: f64) -> Result<f64, ModelError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(ModelError::invalid(
                self.file,
                field,
                v,
                "must be a positive finite number",
            ))
        }
    }
    fn efficiency(&self, field: &str, v: f64) -> Result<f64, ModelError> {
        if v.is_finite() && v > 0.0 && v <= 1.0 {
            Ok(v)
        } else {
            Err(ModelError::invalid(
                self.file,
                field,
                v,
                "efficiency must be in (0, 1]",
            ))
        }
    }
    fn fraction(&self, field: &str, v: f64) -> Result<f64, ModelError> {
        if v.is_finite() && (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(ModelError::invalid(
                self.file,
                field,
                v,
                "must be a fraction in [0, 1]",
            ))
        }
    }
    fn range(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ModelError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(ModelError::invalid(
                self.file,
                field,
                v,
                format!("must be in [{lo}, {hi}]"),
            ))
        }
    }
}

impl Vehicle {
    /// Loads a vehicle TOML and the CSV maps it names (paths relative to the TOML file).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::load_with(path.as_ref(), &maps::read_text)
    }

    /// Loads a shipped profile by name ([`shipped::VEHICLES`]), from the copy embedded in the
    /// program.
    pub fn shipped(name: &str) -> Result<Self, ModelError> {
        if !shipped::is_vehicle(name) {
            return Err(ModelError::invalid(
                Path::new("<shipped vehicles>"),
                "name",
                name,
                format!(
                    "is not a shipped profile ({})",
                    shipped::VEHICLES.join(", ")
                ),
            ));
        }
        let path = PathBuf::from(shipped::vehicle_source(name));
        Self::load_with(&path, &|p: &Path| {
            shipped::text(p).map(str::to_string).ok_or_else(|| {
                ModelError::invalid(p, "file", p.display(), "is not among the shipped files")
            })
        })
    }

    /// A vehicle named on a command line: a shipped profile's name (`ioniq-hybrid-2020`,
    /// `ioniq-hybrid-2020-thesis`), else the path of a vehicle TOML.
    pub fn open(spec: &Path) -> Result<Self, ModelError> {
        match spec.to_str() {
            Some(name) if shipped::is_vehicle(name) => Self::shipped(name),
            _ => Self::load(spec),
        }
    }

    /// Loads a vehicle TOML and its maps through `read` (a file system, or the shipped files).
    fn load_with(
        path: &Path,
        read: &dyn Fn(&Path) -> Result<String, ModelError>,
    ) -> Result<Self, ModelError> {
        let text = read(path)?;
        let file: VehicleFile = toml::from_str(&text).map_err(|e| ModelError::Parse {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or_else(|| Path::new("."));
        let mut v = Self::from_file(&file, dir, path, read)?;
        v.source = path.to_path_buf();
        Ok(v)
    }

    /// Builds and validates a vehicle from parsed parameters; `dir` resolves the map paths,
    /// `read` reads them and `file` names the TOML in error messages.
    fn from_file(
        p: &VehicleFile,
        dir: &Path,
        file: &Path,
        read: &dyn Fn(&Path) -> Result<String, ModelError>,
    ) -> Result<Self, ModelError> {
        let c = Check { file };
        let t = &p.transmission;
        let n = t.gear_ratios.len();
        if n == 0 || n > MAX_GEARS {
            return Err(ModelError::invalid(
                file,
                "transmission.gear_ratios",
                format!("{:?}", t.gear_ratios),
                format!("needs 1 to {MAX_GEARS} gears"),
            ));
        }
        if t.gear_efficiencies.len() != n {
            return Err(ModelError::invalid(
                file,
                "transmission.gear_efficiencies",
                format!("{:?}", t.gear_efficiencies),
                format!("needs one efficiency per gear ({n})"),
            ));
        }
        for (i, &r) in t.gear_ratios.iter().enumerate() {
            c.positive(&format!("transmission.gear_ratios[{i}]"), r)?;
            if i > 0 && r >= t.gear_ratios[i - 1] {
                return Err(ModelError::invalid(
                    file,
                    format!("transmission.gear_ratios[{i}]"),
                    r,
                    "gear ratios must decrease from first to last gear",
                ));
            }
        }
        for (i, &e) in t.gear_efficiencies.iter().enumerate() {
            c.efficiency(&format!("transmission.gear_efficiencies[{i}]"), e)?;
        }
        let e = &p.engine;
        let b = &p.battery;
        c.fraction("battery.soc_min", b.soc_min)?;
        c.fraction("battery.soc_max", b.soc_max)?;
        if b.soc_min >= b.soc_max {
            return Err(ModelError::invalid(
                file,
                "battery.soc_min",
                b.soc_min,
                "must be below battery.soc_max",
            ));
        }
        let in_min = c.positive("transmission.input_speed_min_rpm", t.input_speed_min_rpm)?;
        let in_max = c.positive("transmission.input_speed_max_rpm", t.input_speed_max_rpm)?;
        if in_min >= in_max {
            return Err(ModelError::invalid(
                file,
                "transmission.input_speed_min_rpm",
                in_min,
                "must be below transmission.input_speed_max_rpm",
            ));
        }
        if e.friction_torque_nm.is_nan() || e.friction_torque_nm >= 0.0 {
            return Err(ModelError::invalid(
                file,
                "engine.friction_torque_nm",
                e.friction_torque_nm,
                "must be negative",
            ));
        }
        let rel = |s: &str| -> PathBuf { dir.join(s) };
        let grid = |s: &str| maps::parse_speed_torque_grid(&rel(s), &read(&rel(s))?);
        let curve = |s: &str| maps::parse_speed_curve(&rel(s), &read(&rel(s))?, "max_torque_Nm");
        let fuel_map = grid(&e.fuel_map)?;
        let eng_max = curve(&e.max_torque_curve)?;
        let mot_eff = grid(&p.motor.efficiency_map)?;
        let mot_max = curve(&p.motor.max_torque_curve)?;
        let bat = maps::parse_battery(&rel(&b.map), &read(&rel(&b.map))?)?;
        validate_maps(
            &rel(&e.fuel_map),
            &fuel_map,
            &rel(&p.motor.efficiency_map),
            &mot_eff,
        )?;
        for (i, &tq) in eng_max.values().iter().enumerate() {
            if tq.is_nan() || tq <= 0.0 {
                return Err(ModelError::invalid(
                    rel(&e.max_torque_curve),
                    format!("row {} max_torque_Nm", i + 2),
                    tq,
                    "must be positive",
                ));
            }
        }
        for (i, &tq) in mot_max.values().iter().enumerate() {
            if tq.is_nan() || tq < 0.0 {
                return Err(ModelError::invalid(
                    rel(&p.motor.max_torque_curve),
                    format!("row {} max_torque_Nm", i + 2),
                    tq,
                    "must not be negative",
                ));
            }
        }
        let eng_max_speed = rpm_to_rad_s(c.positive("engine.max_speed_rpm", e.max_speed_rpm)?);
        // The maps must cover the speed range the gearbox allows with the engine clutched.
        let need_hi = rpm_to_rad_s(in_max);
        let need_lo = rpm_to_rad_s(e.idle_speed_rpm.min(in_min));
        for (name, lo, hi) in [
            (
                e.fuel_map.as_str(),
                fuel_map.x_axis().first(),
                fuel_map.x_axis().last(),
            ),
            (
                e.max_torque_curve.as_str(),
                eng_max.axis().first(),
                eng_max.axis().last(),
            ),
        ] {
            if lo > need_lo + 1e-9 || hi < need_hi - 1e-9 {
                return Err(ModelError::invalid(
                    rel(name),
                    "speed_rpm",
                    format!(
                        "{:.0}..{:.0}",
                        crate::units::rad_s_to_rpm(lo),
                        crate::units::rad_s_to_rpm(hi)
                    ),
                    format!(
                        "map must cover idle/min input speed to max input speed ({:.0}..{:.0} rpm)",
                        crate::units::rad_s_to_rpm(need_lo),
                        in_max
                    ),
                ));
            }
        }
        if mot_eff.x_axis().last() < need_hi - 1e-9 || mot_max.axis().last() < need_hi - 1e-9 {
            return Err(ModelError::invalid(
                rel(&p.motor.efficiency_map),
                "speed_rpm",
                crate::units::rad_s_to_rpm(mot_eff.x_axis().last().min(mot_max.axis().last())),
                format!("motor maps must reach the max input speed {in_max} rpm"),
            ));
        }
        let ch = &p.chassis;
        let mass_kg = c.positive("chassis.mass_kg", ch.mass_kg)?;
        let air_density = c.positive(
            "environment.air_density_kg_m3",
            p.environment.air_density_kg_m3,
        )?;
        let gravity = c.positive("environment.gravity_m_s2", p.environment.gravity_m_s2)?;
        let road_load = road_load(&c, p, mass_kg * gravity, air_density)?;
        let stop_start = match &e.stop_start {
            None => None,
            Some(s) => Some(StopStart {
                min_on_s: c.range("engine.stop_start.min_on_s", s.min_on_s, 0.0, 600.0)?,
                min_off_s: c.range("engine.stop_start.min_off_s", s.min_off_s, 0.0, 600.0)?,
                start_fuel_g: c.range(
                    "engine.stop_start.start_fuel_g",
                    s.start_fuel_g,
                    0.0,
                    10.0,
                )?,
                start_energy_j: c.range(
                    "engine.stop_start.start_energy_j",
                    s.start_energy_j,
                    0.0,
                    1e5,
                )?,
            }),
        };
        let (min_voltage_v, max_voltage_v) = voltage_window(&c, b, &bat)?;
        let mut v = Vehicle {
            name: p.name.clone(),
            source: PathBuf::new(),
            mass_kg,
            road_load,
            wheel_radius_m: c.positive("chassis.wheel_radius_m", ch.wheel_radius_m)?,
            max_brake_force_n: c.positive("chassis.max_brake_force_n", ch.max_brake_force_n)?,
            accessory_load_w: c.range(
                "accessories.electric_load_w",
                p.accessories.electric_load_w,
                0.0,
                2e4,
            )?,
            air_density_kg_m3: air_density,
            gravity_m_s2: gravity,
            gear_ratios: t.gear_ratios.clone(),
            gear_efficiencies: t.gear_efficiencies.clone(),
            final_drive_ratio: c.positive("transmission.final_drive_ratio", t.final_drive_ratio)?,
            final_drive_efficiency: c.efficiency(
                "transmission.final_drive_efficiency",
                t.final_drive_efficiency,
            )?,
            input_speed_min_rad_s: rpm_to_rad_s(in_min),
            input_speed_max_rad_s: rpm_to_rad_s(in_max),
            engine: EngineModel {
                fuel_map,
                max_torque: eng_max,
                lhv_j_per_g: c.positive("engine.lhv_j_per_g", e.lhv_j_per_g)?,
                friction_torque_nm: e.friction_torque_nm,
                idle_speed_rad_s: rpm_to_rad_s(
                    c.positive("engine.idle_speed_rpm", e.idle_speed_rpm)?,
                ),
                idle_fuel_g_s: c.range("engine.idle_fuel_g_s", e.idle_fuel_g_s, 0.0, 10.0)?,
                min_boost_torque_nm: c.range(
                    "engine.min_boost_torque_nm",
                    e.min_boost_torque_nm,
                    0.0,
                    1e4,
                )?,
                launch_speed_rad_s: rpm_to_rad_s(
                    c.positive("engine.launch_speed_rpm", e.launch_speed_rpm)?,
                ),
                max_speed_rad_s: eng_max_speed,
                stop_start,
            },
            motor: MotorModel {
                efficiency: mot_eff,
                max_torque: mot_max,
            },
            battery: BatteryModel {
                tables: bat,
                capacity_ah: c.positive("battery.capacity_ah", b.capacity_ah)?,
                nominal_voltage_v: c.positive("battery.nominal_voltage_v", b.nominal_voltage_v)?,
                coulombic_efficiency: c
                    .efficiency("battery.coulombic_efficiency", b.coulombic_efficiency)?,
                soc_min: b.soc_min,
                soc_max: b.soc_max,
                max_discharge_power_w: c
                    .positive("battery.max_discharge_power_w", b.max_discharge_power_w)?,
                max_charge_power_w: c
                    .positive("battery.max_charge_power_w", b.max_charge_power_w)?,
                max_current_a: c.positive("battery.max_current_a", b.max_current_a)?,
                min_voltage_v,
                max_voltage_v,
            },
            shift_efficiency_hysteresis: c.range(
                "shift.efficiency_hysteresis",
                p.shift.efficiency_hysteresis,
                0.0,
                0.5,
            )?,
            shift_battery_equivalence: c.range(
                "shift.battery_equivalence",
                p.shift.battery_equivalence,
                0.0,
                10.0,
            )?,
            speed_factor: [0.0; MAX_GEARS],
            overall: [0.0; MAX_GEARS],
            driveline_eta: [0.0; MAX_GEARS],
            accessory_window_s_per_c: 0.0,
        };
        v.derive_gear_factors();
        v.derive_accessory_window();
        Ok(v)
    }

    /// Computes the per-gear factors the step uses from the transmission (at construction).
    fn derive_gear_factors(&mut self) {
        for g in 0..self.gear_count() {
            self.overall[g] = self.gear_ratios[g] * self.final_drive_ratio;
            self.speed_factor[g] = self.overall[g] / self.wheel_radius_m;
            self.driveline_eta[g] = self.gear_efficiencies[g] * self.final_drive_efficiency;
        }
    }

    /// Derives [`Self::accessory_window_s_per_c`] from the battery and the accessories (at
    /// construction; a SoC window of its own does not enter it).
    fn derive_accessory_window(&mut self) {
        let i_a = self.battery.carrying_current_bound_a(self.accessory_load_w);
        let k = self.battery.coulombic_efficiency / i_a;
        self.accessory_window_s_per_c = if k.is_finite() && k > 0.0 { k } else { 0.0 };
    }

    /// The source tree's copy of the default vehicle file (the real car), for tools that
    /// regenerate or compare it; programs use [`Vehicle::ioniq`] (the embedded copy).
    pub fn default_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/vehicles/ioniq-hybrid-2020/vehicle.toml")
    }

    /// The source tree's copy of the thesis profile (see [`Vehicle::default_path`]).
    pub fn thesis_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/vehicles/ioniq-hybrid-2020-thesis/vehicle.toml")
    }

    /// Loads the shipped Ioniq Hybrid 2020 (the real car, validated in docs/validation.md).
    pub fn ioniq() -> Result<Self, ModelError> {
        Self::shipped(shipped::DEFAULT_VEHICLE)
    }

    /// Loads the shipped thesis profile of the Ioniq Hybrid 2020.
    pub fn ioniq_thesis() -> Result<Self, ModelError> {
        Self::shipped(shipped::THESIS_VEHICLE)
    }

    /// A copy with another SoC window (thesis Table 14 varies SoC_min per run).
    pub fn with_soc_window(&self, soc_min: f64, soc_max: f64) -> Result<Self, ModelError> {
        let file = Path::new("<soc window>");
        let c = Check { file };
        c.fraction("soc_min", soc_min)?;
        c.fraction("soc_max", soc_max)?;
        if soc_min >= soc_max {
            return Err(ModelError::invalid(
                file,
                "soc_min",
                soc_min,
                "must be below soc_max",
            ));
        }
        let mut v = self.clone();
        v.battery.soc_min = soc_min;
        v.battery.soc_max = soc_max;
        Ok(v)
    }

    /// Number of gears.
    pub fn gear_count(&self) -> usize {
        self.gear_ratios.len()
    }

    /// Overall ratio wheel → gearbox input in gear `g` (1-based; a gear outside the box is
    /// taken as the nearest one, as the step does).
    pub fn overall_ratio(&self, gear: usize) -> f64 {
        self.overall[gear.clamp(1, self.gear_count()) - 1]
    }

    /// Gearbox input speed, rad/s, at vehicle speed `v` m/s in gear `g` (eq. 25, 29).
    /// A gear outside the box is taken as the nearest one, as the step does.
    pub fn input_speed_rad_s(&self, speed_mps: f64, gear: usize) -> f64 {
        speed_mps * self.speed_factor[gear.clamp(1, self.gear_count()) - 1]
    }
}

/// Conversions of the US coast-down units.
const N_PER_LBF: f64 = 4.448_221_615_260_5;
const MPS_PER_MPH: f64 = 0.447_04;

/// The road load from exactly one of its forms: physical (chassis fields) or coast-down.
fn road_load(c: &Check<'_>, p: &VehicleFile, mg: f64, rho: f64) -> Result<RoadLoad, ModelError> {
    let ch = &p.chassis;
    let physical = [
        ch.rolling_resistance,
        ch.drag_coefficient,
        ch.frontal_area_m2,
    ];
    let Some(r) = &p.road_load else {
        let names = [
            "chassis.rolling_resistance",
            "chassis.drag_coefficient",
            "chassis.frontal_area_m2",
        ];
        let mut vals = [0.0; 3];
        for ((name, v), out) in names.iter().zip(physical).zip(&mut vals) {
            let v = v.ok_or_else(|| {
                ModelError::invalid(
                    c.file,
                    *name,
                    "missing",
                    "needed unless [road_load] is given",
                )
            })?;
            *out = if *name == "chassis.rolling_resistance" {
                c.range(name, v, 0.0, 0.5)?
            } else {
                c.positive(name, v)?
            };
        }
        let [c_rr, cd, area] = vals;
        return Ok(RoadLoad {
            a_n: c_rr * mg,
            b_n_per_mps: 0.0,
            // The thesis' order of the product (bit-identical results on its profile).
            c_n_per_mps2: 0.5 * rho * area * cd,
            form: RoadLoadForm::Physical {
                rolling_resistance: c_rr,
                drag_coefficient: cd,
                frontal_area_m2: area,
            },
        });
    };
    if let Some(i) = physical.iter().position(Option::is_some) {
        let name = ["rolling_resistance", "drag_coefficient", "frontal_area_m2"][i];
        return Err(ModelError::invalid(
            c.file,
            format!("chassis.{name}"),
            physical[i].unwrap_or_default(),
            "give either the chassis' physical road load or [road_load], not both",
        ));
    }
    let si = [r.a_n, r.b_n_per_mps, r.c_n_per_mps2];
    let us = [r.a_lbf, r.b_lbf_per_mph, r.c_lbf_per_mph2];
    let (values, names, factors) = match (si.iter().all(Option::is_some), us.iter().all(Option::is_some)) {
        (true, false) if us.iter().all(Option::is_none) => (
            si,
            ["road_load.a_n", "road_load.b_n_per_mps", "road_load.c_n_per_mps2"],
            [1.0, 1.0, 1.0],
        ),
        (false, true) if si.iter().all(Option::is_none) => (
            us,
            ["road_load.a_lbf", "road_load.b_lbf_per_mph", "road_load.c_lbf_per_mph2"],
            [
                N_PER_LBF,
                N_PER_LBF / MPS_PER_MPH,
                N_PER_LBF / (MPS_PER_MPH * MPS_PER_MPH),
            ],
        ),
        _ => {
            return Err(ModelError::invalid(
                c.file,
                "road_load",
                format!("{r:?}"),
                "give all three of a_n, b_n_per_mps, c_n_per_mps2, or all three of a_lbf, b_lbf_per_mph, c_lbf_per_mph2",
            ))
        }
    };
    let mut abc = [0.0; 3];
    for i in 0..3 {
        let v = values[i].unwrap_or_default();
        abc[i] = c.range(names[i], v, 0.0, 1e4)? * factors[i];
    }
    if abc[0] + abc[2] <= 0.0 {
        return Err(ModelError::invalid(
            c.file,
            names[0],
            abc[0],
            "A and C cannot both be zero",
        ));
    }
    Ok(RoadLoad {
        a_n: abc[0],
        b_n_per_mps: abc[1],
        c_n_per_mps2: abc[2],
        form: RoadLoadForm::CoastDown,
    })
}

/// The terminal-voltage window, checked against the OCV curve (which must lie inside it).
fn voltage_window(
    c: &Check<'_>,
    b: &crate::params::BatteryParams,
    tables: &BatteryTables,
) -> Result<(f64, f64), ModelError> {
    let lo = match b.min_voltage_v {
        Some(v) => c.positive("battery.min_voltage_v", v)?,
        None => 0.0,
    };
    let hi = match b.max_voltage_v {
        Some(v) => c.positive("battery.max_voltage_v", v)?,
        None => f64::INFINITY,
    };
    let ocv = tables.ocv_v.values();
    let (omin, omax) = ocv
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, z), &v| (a.min(v), z.max(v)));
    if lo >= omin {
        return Err(ModelError::invalid(
            c.file,
            "battery.min_voltage_v",
            lo,
            format!("must be below the lowest open-circuit voltage ({omin:.1} V)"),
        ));
    }
    if hi <= omax {
        return Err(ModelError::invalid(
            c.file,
            "battery.max_voltage_v",
            hi,
            format!("must be above the highest open-circuit voltage ({omax:.1} V)"),
        ));
    }
    Ok((lo, hi))
}

fn validate_maps(
    fuel_file: &Path,
    fuel: &Table2,
    eff_file: &Path,
    eff: &Table2,
) -> Result<(), ModelError> {
    for (i, &v) in fuel.values().iter().enumerate() {
        if v < 0.0 {
            let ny = fuel.y_axis().points().len();
            return Err(ModelError::invalid(
                fuel_file,
                format!("row {} column {}", i / ny + 2, i % ny + 2),
                v,
                "fuel rate must not be negative",
            ));
        }
    }
    for (i, &v) in eff.values().iter().enumerate() {
        if !(v > 0.0 && v <= 1.0) {
            let ny = eff.y_axis().points().len();
            return Err(ModelError::invalid(
                eff_file,
                format!("row {} column {}", i / ny + 2, i % ny + 2),
                v,
                "efficiency must be in (0, 1]",
            ));
        }
    }
    Ok(())
}
