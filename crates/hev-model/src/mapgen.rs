//! Builds the shipped vehicle maps from public component data (see `data/README.md`).
//!
//! - Engine: a Willans-line fuel model, ṁ = (T + T₀(ω))·ω / (e·Q_LHV), with the efficiency slope `e`
//!   and the friction mean effective pressure p_me0(c_m) fitted to the ADVISOR Prius map, transferred
//!   to the Kappa 1.6 geometry, and the friction scaled so that T₀ at idle equals the thesis' 15 Nm.
//!   A low-load correction (hat function between the friction line and the minimum boost torque)
//!   raises idle fuel to the thesis' 0.16 g/s without touching the clutched operating range.
//! - Motor: the ADVISOR Prius motor/inverter map scaled in torque (305 → 170 Nm) and speed (so that
//!   the constant-power region is 32 kW).
//! - Battery: the ADVISOR Saft Li-ion cell at 25 °C scaled to a 75-cell, 5.3 Ah pack.
//!
//! The real-car profile (`ioniq-hybrid-2020`) replaces the engine by a CO2MPAS-form FMEP model
//! ([`FmepEngine`]), whose marginal efficiency varies with load and speed as measured maps do, and
//! the battery by the real 64-cell, 6.5 Ah pack ([`PackScaling::ioniq_pack`]).
//!
//! Pure functions; the `build_ioniq_maps` example does the file I/O.

use std::f64::consts::PI;
use std::fmt::Write;

/// Willans-line engine with a low-load idle correction.
#[derive(Debug, Clone, PartialEq)]
pub struct WillansEngine {
    /// Willans efficiency slope e (p_me = e·p_mf − p_me0).
    pub e: f64,
    /// p_me0 = c0 + c1·c_m + c2·c_m² in bar, c_m mean piston speed in m/s.
    pub pme0_bar: [f64; 3],
    /// Multiplies p_me0 (friction calibration).
    pub friction_scale: f64,
    pub displacement_m3: f64,
    pub stroke_m: f64,
    pub lhv_j_per_g: f64,
    pub idle_rpm: f64,
    /// Target fuel rate at idle speed and zero torque, g/s (None: pure Willans).
    pub idle_fuel_g_s: Option<f64>,
    /// Torque where the low-load correction has faded out, Nm.
    pub knee_nm: f64,
}

/// ADVISOR FC_PRIUS_JPN Willans fit (shipped in `data/sources/`): e and the p_me0 polynomial.
pub const PRIUS_WILLANS_E: f64 = 0.4437;
pub const PRIUS_PME0_BAR: [f64; 3] = [2.1734, -0.2598, 0.02032];

impl WillansEngine {
    /// Friction torque magnitude T₀ at `rpm`, Nm.
    pub fn friction_nm(&self, rpm: f64) -> f64 {
        let cm = 2.0 * self.stroke_m * rpm / 60.0;
        let [c0, c1, c2] = self.pme0_bar;
        let pme0_pa = (c0 + c1 * cm + c2 * cm * cm) * 1e5 * self.friction_scale;
        pme0_pa * self.displacement_m3 / (4.0 * PI)
    }

    /// Pure Willans fuel rate, g/s (0 at and below the friction line).
    pub fn willans_fuel_g_s(&self, rpm: f64, torque_nm: f64) -> f64 {
        let w = rpm * PI / 30.0;
        ((torque_nm + self.friction_nm(rpm)) * w / (self.e * self.lhv_j_per_g)).max(0.0)
    }

    /// Fuel rate with the low-load correction, g/s.
    pub fn fuel_g_s(&self, rpm: f64, torque_nm: f64) -> f64 {
        let base = self.willans_fuel_g_s(rpm, torque_nm);
        let Some(idle) = self.idle_fuel_g_s else {
            return base;
        };
        let delta_idle = (idle - self.willans_fuel_g_s(self.idle_rpm, 0.0)).max(0.0);
        // Extra pumping/part-load fuel, proportional to speed (constant extra mean pressure).
        let delta = delta_idle * rpm / self.idle_rpm;
        let t_f = -self.friction_nm(rpm);
        let hat = if torque_nm <= t_f || torque_nm >= self.knee_nm {
            0.0
        } else if torque_nm <= 0.0 {
            (torque_nm - t_f) / -t_f
        } else {
            1.0 - torque_nm / self.knee_nm
        };
        base + delta * hat
    }

    /// Brake efficiency at an operating point.
    pub fn efficiency(&self, rpm: f64, torque_nm: f64) -> f64 {
        let f = self.fuel_g_s(rpm, torque_nm);
        if f <= 0.0 || torque_nm <= 0.0 {
            return 0.0;
        }
        torque_nm * rpm * PI / 30.0 / (f * self.lhv_j_per_g)
    }
}

/// The Ioniq 1.6 GDi engine model: Prius Willans slope and friction shape, Kappa geometry
/// (72 × 97 mm, 1.580 L), thesis LHV, friction scaled to 15 Nm at 1000 rpm, idle fuel 0.16 g/s.
pub fn ioniq_engine() -> WillansEngine {
    let mut e = WillansEngine {
        e: PRIUS_WILLANS_E,
        pme0_bar: PRIUS_PME0_BAR,
        friction_scale: 1.0,
        displacement_m3: 1.580e-3,
        stroke_m: 0.097,
        lhv_j_per_g: 43_400.0,
        idle_rpm: 1000.0,
        idle_fuel_g_s: Some(0.16),
        knee_nm: 40.0,
    };
    e.friction_scale = 15.0 / e.friction_nm(1000.0);
    e
}

/// The Willans model with the Prius' own geometry (1.496 L, 84.7 mm) and LHV (42.6 kJ/g), to check
/// the model form against the ADVISOR table it was fitted to.
pub fn prius_engine() -> WillansEngine {
    WillansEngine {
        e: PRIUS_WILLANS_E,
        pme0_bar: PRIUS_PME0_BAR,
        friction_scale: 1.0,
        displacement_m3: 1.496e-3,
        stroke_m: 0.0847,
        lhv_j_per_g: 42_600.0,
        idle_rpm: 1000.0,
        idle_fuel_g_s: None,
        knee_nm: 40.0,
    }
}

/// CO2MPAS-form engine (JRC): BMEP = (a + b·c_m + c·c_m²)·FMEP + a2·FMEP² + (l + l2·c_m²), in bar,
/// with c_m the mean piston speed (m/s), warm engine. The fuel rate follows from FMEP =
/// ṁ·Q_LHV·4π/(V_d·ω). At zero fuel the engine delivers the friction BMEP l + l2·c_m² (< 0).
#[derive(Debug, Clone, PartialEq)]
pub struct FmepEngine {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub a2: f64,
    pub l: f64,
    pub l2: f64,
    pub displacement_m3: f64,
    pub stroke_m: f64,
    pub lhv_j_per_g: f64,
}

/// Multiplier on CO2MPAS' `a` for the Kappa 1.6 GDi: brings the peak brake efficiency to the
/// published 40 % (data/sources/ioniq_hev_specs_public.csv, `engine_peak_BTE_claim`).
pub const KAPPA_A_SCALE: f64 = 1.15;

impl FmepEngine {
    /// CO2MPAS' naturally aspirated gasoline defaults (from `co2mpas_fmep_default_params.csv`), `a`
    /// × [`KAPPA_A_SCALE`], Kappa geometry 72 × 97 mm / 1.580 L, LHV 42.6 kJ/g.
    pub fn kappa(params: &[(String, f64)]) -> Result<Self, String> {
        let get = |k: &str| {
            params
                .iter()
                .find(|(n, _)| n == k)
                .map(|p| p.1)
                .ok_or_else(|| format!("CO2MPAS parameter `{k}` missing"))
        };
        Ok(FmepEngine {
            a: get("a")? * KAPPA_A_SCALE,
            b: get("b")?,
            c: get("c")?,
            a2: get("a2")?,
            l: get("l")?,
            l2: get("l2")?,
            displacement_m3: 1.580e-3,
            stroke_m: 0.097,
            lhv_j_per_g: 42_600.0,
        })
    }

    fn cm(&self, rpm: f64) -> f64 {
        2.0 * self.stroke_m * rpm / 60.0
    }

    fn bar_per_nm(&self) -> f64 {
        4.0 * PI / self.displacement_m3 * 1e-5
    }

    /// Friction torque magnitude (torque at zero fuel), Nm.
    pub fn friction_nm(&self, rpm: f64) -> f64 {
        let cm = self.cm(rpm);
        -(self.l + self.l2 * cm * cm) / self.bar_per_nm()
    }

    /// Fuel rate, g/s (0 at and below the friction line).
    pub fn fuel_g_s(&self, rpm: f64, torque_nm: f64) -> f64 {
        let cm = self.cm(rpm);
        let k1 = self.a + self.b * cm + self.c * cm * cm;
        let d = torque_nm * self.bar_per_nm() - (self.l + self.l2 * cm * cm);
        if d <= 0.0 {
            return 0.0;
        }
        // a2·F² + k1·F − d = 0, the root that tends to d/k1 as a2 → 0.
        let fmep_bar = 2.0 * d / (k1 + (k1 * k1 + 4.0 * self.a2 * d).max(0.0).sqrt());
        let w = rpm * PI / 30.0;
        fmep_bar * 1e5 * self.displacement_m3 * w / (4.0 * PI * self.lhv_j_per_g)
    }

    /// Brake efficiency at an operating point.
    pub fn efficiency(&self, rpm: f64, torque_nm: f64) -> f64 {
        let f = self.fuel_g_s(rpm, torque_nm);
        if f <= 0.0 || torque_nm <= 0.0 {
            return 0.0;
        }
        torque_nm * rpm * PI / 30.0 / (f * self.lhv_j_per_g)
    }

    /// Marginal efficiency dP/dP_fuel at an operating point (a central difference of 1 Nm).
    pub fn marginal_efficiency(&self, rpm: f64, torque_nm: f64) -> f64 {
        let w = rpm * PI / 30.0;
        let df = self.fuel_g_s(rpm, torque_nm + 0.5) - self.fuel_g_s(rpm, torque_nm - 0.5);
        w / (df * self.lhv_j_per_g)
    }
}

/// The naturally aspirated rows of the CO2MPAS parameter file as (name, value).
pub fn co2mpas_na_params(path: &std::path::Path) -> Result<Vec<(String, f64)>, String> {
    let rows = source_rows(path)?;
    rows.iter()
        .filter(|r| r.len() >= 3 && r[0] == "positive natural aspiration")
        .map(|r| Ok((r[1].clone(), num(path, &r[2])?)))
        .collect()
}

/// The real engine's fuel-rate map CSV, g/s over rpm × Nm, on the shipped grid.
pub fn fmep_engine_fuel_csv(engine: &FmepEngine) -> String {
    let (speeds, torques) = engine_grid();
    let comment = format!(
        "hevmpc engine fuel-rate map, g/s, rows speed rpm, columns torque Nm. GENERATED by\n\
         `cargo run -p hev-model --features mapgen --example build_ioniq_maps` (crates/hev-model/src/mapgen.rs); see data/README.md.\n\
         CO2MPAS FMEP model (JRC, EUPL; data/sources/co2mpas/NOTICE), naturally aspirated gasoline defaults with\n\
         a x {KAPPA_A_SCALE} (a = {:.5}), Kappa 1.6 GDi geometry 72 x 97 mm / 1.580 L, LHV {} J/g, warm engine.\n\
         Cells above full load are model extrapolation (the step never uses them).",
        engine.a, engine.lhv_j_per_g
    );
    grid_csv(&comment, &speeds, &torques, |n, t| engine.fuel_g_s(n, t), 5)
}

/// Speeds (rpm) and torques (Nm) of the shipped engine fuel map grid.
pub fn engine_grid() -> (Vec<f64>, Vec<f64>) {
    let speeds = (0..=20).map(|i| 1000.0 + 250.0 * i as f64).collect();
    let torques = (0..=36).map(|i| -25.0 + 5.0 * i as f64).collect();
    (speeds, torques)
}

fn grid_csv(
    comment: &str,
    speeds: &[f64],
    torques: &[f64],
    value: impl Fn(f64, f64) -> f64,
    digits: usize,
) -> String {
    let mut s = String::new();
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    s.push_str("speed_rpm\\torque_Nm");
    for t in torques {
        let _ = write!(s, ",{}", fmt_num(*t, 4));
    }
    s.push('\n');
    for &n in speeds {
        let _ = write!(s, "{}", fmt_num(n, 2));
        for &t in torques {
            let _ = write!(s, ",{:.*}", digits, value(n, t));
        }
        s.push('\n');
    }
    s
}

fn fmt_num(x: f64, digits: usize) -> String {
    let s = format!("{x:.digits$}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// The engine fuel-rate map CSV, g/s over rpm × Nm.
pub fn engine_fuel_csv(engine: &WillansEngine) -> String {
    let (speeds, torques) = engine_grid();
    let comment = format!(
        "hevmpc engine fuel-rate map, g/s, rows speed rpm, columns torque Nm. GENERATED by\n\
         `cargo run -p hev-model --features mapgen --example build_ioniq_maps` (crates/hev-model/src/mapgen.rs); see data/README.md.\n\
         Willans line fitted to NREL ADVISOR FC_PRIUS_JPN (Copyright (C) 2002-2011 Alliance for Sustainable Energy, LLC;\n\
         see data/sources/advisor/NOTICE), transferred to Kappa 1.6 geometry: e = {:.4}, friction scale {:.4},\n\
         idle correction to {:.2} g/s at {:.0} rpm. Cells above full load are model extrapolation (the step never uses them).",
        engine.e,
        engine.friction_scale,
        engine.idle_fuel_g_s.unwrap_or(0.0),
        engine.idle_rpm
    );
    grid_csv(&comment, &speeds, &torques, |n, t| engine.fuel_g_s(n, t), 5)
}

/// Full-load curve CSV from (rpm, Nm) points.
pub fn curve_csv(comment: &str, points: &[(f64, f64)]) -> String {
    let mut s = String::new();
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    s.push_str("speed_rpm,max_torque_Nm\n");
    for (n, t) in points {
        let _ = writeln!(s, "{},{}", fmt_num(*n, 2), fmt_num(*t, 4));
    }
    s
}

/// Torque and speed scale factors from the Prius motor (305 Nm, `base_power_w`) to 170 Nm / 32 kW.
pub fn motor_scaling(prius_peak_nm: f64, prius_base_rpm: f64) -> (f64, f64) {
    let k_t = 170.0 / prius_peak_nm;
    let new_base_rpm = 32_000.0 / 170.0 * 30.0 / PI;
    (k_t, new_base_rpm / prius_base_rpm)
}

/// Motor efficiency map CSV scaled from the Prius map (speeds × k_s, torques × k_t, values kept).
pub fn motor_eff_csv(
    speeds_rpm: &[f64],
    torques_nm: &[f64],
    eff: &[f64],
    k_t: f64,
    k_s: f64,
) -> String {
    let ny = torques_nm.len();
    let sp: Vec<f64> = speeds_rpm.iter().map(|s| s * k_s).collect();
    let tq: Vec<f64> = torques_nm.iter().map(|t| t * k_t).collect();
    let comment = format!(
        "hevmpc motor+inverter efficiency, fraction, rows speed rpm, columns torque Nm (negative = generator).\n\
         GENERATED by `cargo run -p hev-model --features mapgen --example build_ioniq_maps`; see data/README.md.\n\
         NREL ADVISOR MC_PRIUS_JPN (Copyright (C) 2002-2011 Alliance for Sustainable Energy, LLC; data/sources/advisor/NOTICE)\n\
         scaled: torque x {k_t:.5} (305 -> 170 Nm), speed x {k_s:.5} (constant-power region 32 kW). Efficiency values unchanged."
    );
    let mut s = String::new();
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    s.push_str("speed_rpm\\torque_Nm");
    for t in &tq {
        let _ = write!(s, ",{}", fmt_num(*t, 3));
    }
    s.push('\n');
    for (i, n) in sp.iter().enumerate() {
        let _ = write!(s, "{}", fmt_num(*n, 1));
        for j in 0..ny {
            let _ = write!(s, ",{:.5}", eff[i * ny + j]);
        }
        s.push('\n');
    }
    s
}

/// Battery pack from the Li-ion cell: series cells, capacity ratio for resistance.
#[derive(Debug, Clone, PartialEq)]
pub struct PackScaling {
    pub series_cells: f64,
    pub cell_capacity_ah: f64,
    pub pack_capacity_ah: f64,
}

impl PackScaling {
    /// The thesis pack: 270 V nominal (75 × 3.6 V), 5.3 Ah, from the 7.035 Ah (C/3, 25 °C) cell.
    pub fn thesis_pack() -> Self {
        PackScaling {
            series_cells: 75.0,
            cell_capacity_ah: 7.035,
            pack_capacity_ah: 5.3,
        }
    }

    /// Resistance multiplier: series count times cell/pack capacity (same chemistry, smaller cells).
    pub fn resistance_factor(&self) -> f64 {
        self.series_cells * self.cell_capacity_ah / self.pack_capacity_ah
    }
}

/// The real Ioniq Hybrid pack: 64 cells in series, 6.5 Ah, 240 V nominal (shop manual,
/// data/sources/ioniq_hev_specs_public.csv). The Saft cell's curves give the shapes over SoC;
/// the OCV is scaled so that the pack reads 240 V at 50 % SoC, and the resistance so that the
/// pack has [`IONIQ_PACK_R_OHM`] on discharge at 55 % SoC (derivation in data/README.md).
#[derive(Debug, Clone, PartialEq)]
pub struct RealPack {
    pub series_cells: f64,
    pub nominal_voltage_v: f64,
    pub r_discharge_ohm_at_55: f64,
}

/// Pack discharge resistance at 55 % SoC, Ω: inside the bounds that the published limits set
/// (≤ 0.29 Ω for 42 kW at 250 A above 168 V, ≤ 0.24 Ω for 39 kW charge below 275 V).
pub const IONIQ_PACK_R_OHM: f64 = 0.18;

impl RealPack {
    pub fn ioniq() -> Self {
        RealPack {
            series_cells: 64.0,
            nominal_voltage_v: 240.0,
            r_discharge_ohm_at_55: IONIQ_PACK_R_OHM,
        }
    }
}

fn lerp_rows(
    rows: &[(f64, f64, f64, f64)],
    soc: f64,
    pick: impl Fn(&(f64, f64, f64, f64)) -> f64,
) -> f64 {
    let i = rows
        .windows(2)
        .position(|w| soc <= w[1].0)
        .unwrap_or(rows.len() - 2);
    let (a, b) = (&rows[i], &rows[i + 1]);
    let f = (soc - a.0) / (b.0 - a.0);
    pick(a) + f * (pick(b) - pick(a))
}

/// The real pack's battery CSV from per-cell rows (soc fraction, ocv V, r_dis Ω, r_chg Ω).
pub fn real_battery_csv(cell_rows: &[(f64, f64, f64, f64)], pack: &RealPack) -> String {
    let ocv50 = lerp_rows(cell_rows, 0.5, |r| r.1);
    let kv = pack.nominal_voltage_v / (ocv50 * pack.series_cells);
    let rd55 = lerp_rows(cell_rows, 0.55, |r| r.2);
    let kr = pack.r_discharge_ohm_at_55 / (rd55 * pack.series_cells);
    let mut s = format!(
        "# hevmpc battery pack of the real Ioniq Hybrid (64 cells, 6.5 Ah, 240 V), Rint model. GENERATED by\n\
         # `cargo run -p hev-model --features mapgen --example build_ioniq_maps`; see data/README.md. Shapes over SoC: NREL ADVISOR\n\
         # ESS_LI7_temp (Saft Li-ion cell, 25 C; Copyright (C) 2002-2011 Alliance for Sustainable Energy, LLC;\n\
         # data/sources/advisor/NOTICE). OCV x {} cells x {kv:.5} (240 V at 50 % SoC); resistance x {} cells x {kr:.5}\n\
         # ({} ohm on discharge at 55 % SoC).\n\
         soc,ocv_V,r_discharge_ohm,r_charge_ohm\n",
        pack.series_cells, pack.series_cells, pack.r_discharge_ohm_at_55
    );
    for &(soc, ocv, rd, rc) in cell_rows {
        let n = pack.series_cells;
        let _ = writeln!(
            s,
            "{},{:.4},{:.5},{:.5}",
            fmt_num(soc, 3),
            ocv * n * kv,
            rd * n * kr,
            rc * n * kr
        );
    }
    s
}

/// Battery CSV from per-cell rows (soc fraction, ocv V, r_dis Ω, r_chg Ω).
pub fn battery_csv(cell_rows: &[(f64, f64, f64, f64)], pack: &PackScaling) -> String {
    let kr = pack.resistance_factor();
    let mut s = format!(
        "# hevmpc battery pack, Rint model. GENERATED by `cargo run -p hev-model --features mapgen --example build_ioniq_maps`; see data/README.md.\n\
         # NREL ADVISOR ESS_LI7_temp (Saft Li-ion cell, 25 C; Copyright (C) 2002-2011 Alliance for Sustainable Energy, LLC;\n\
         # data/sources/advisor/NOTICE) scaled: OCV x {} series cells, resistance x {:.4} ({} cells x {} Ah / {} Ah).\n\
         soc,ocv_V,r_discharge_ohm,r_charge_ohm\n",
        pack.series_cells, kr, pack.series_cells, pack.cell_capacity_ah, pack.pack_capacity_ah
    );
    for &(soc, ocv, rd, rc) in cell_rows {
        let _ = writeln!(
            s,
            "{},{:.4},{:.5},{:.5}",
            fmt_num(soc, 3),
            ocv * pack.series_cells,
            rd * kr,
            rc * kr
        );
    }
    s
}

/// Rows of a source CSV with comment lines (`#` or `"#`) removed, split on commas.
fn source_rows(path: &std::path::Path) -> Result<Vec<Vec<String>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#') && !l.starts_with("\"#"))
        .map(|l| l.split(',').map(|c| c.trim().to_string()).collect())
        .collect())
}

fn num(path: &std::path::Path, s: &str) -> Result<f64, String> {
    s.parse()
        .map_err(|_| format!("{}: not a number: {s:?}", path.display()))
}

/// A grid source file: (row axis, column axis, values row-major; empty cells as NaN).
/// Row axis, column axis and row-major values of a grid source file.
type SourceGrid = (Vec<f64>, Vec<f64>, Vec<f64>);

fn source_grid(path: &std::path::Path) -> Result<SourceGrid, String> {
    let rows = source_rows(path)?;
    let cols = rows[0][1..]
        .iter()
        .map(|c| num(path, c))
        .collect::<Result<Vec<_>, _>>()?;
    let mut xs = Vec::new();
    let mut vals = Vec::new();
    for r in &rows[1..] {
        xs.push(num(path, &r[0])?);
        for c in &r[1..] {
            vals.push(if c.is_empty() {
                f64::NAN
            } else {
                num(path, c)?
            });
        }
    }
    Ok((xs, cols, vals))
}

/// A two-column curve source file (extra columns ignored).
fn source_curve(path: &std::path::Path) -> Result<Vec<(f64, f64)>, String> {
    let rows = source_rows(path)?;
    rows[1..]
        .iter()
        .map(|r| Ok((num(path, &r[0])?, num(path, &r[1])?)))
        .collect()
}

/// Largest relative error of the Prius-geometry Willans model against the ADVISOR Prius fuel
/// table, over cells at or below full load. Checks the model form the engine map rests on.
pub fn prius_willans_check(sources: &std::path::Path) -> Result<f64, String> {
    let fuel_path = sources.join("advisor/engine_FC_PRIUS_JPN_fuel_gps.csv");
    let (speeds, torques, fuel) = source_grid(&fuel_path)?;
    let wot = source_curve(&sources.join("advisor/engine_FC_PRIUS_JPN_max_torque.csv"))?;
    let model = prius_engine();
    let mut worst: f64 = 0.0;
    for (i, &n) in speeds.iter().enumerate() {
        let max_t = wot
            .iter()
            .find(|p| p.0 == n)
            .map(|p| p.1)
            .unwrap_or(f64::INFINITY);
        for (j, &t) in torques.iter().enumerate() {
            if t <= max_t + 1e-9 {
                let table = fuel[i * torques.len() + j];
                worst = worst.max((model.fuel_g_s(n, t) - table).abs() / table);
            }
        }
    }
    Ok(worst)
}

/// Every map file of the real-car profile (`ioniq-hybrid-2020`) as (file name, contents).
pub fn build_ioniq_real_maps(sources: &std::path::Path) -> Result<Vec<(String, String)>, String> {
    let params = co2mpas_na_params(&sources.join("co2mpas/co2mpas_fmep_default_params.csv"))?;
    let engine = FmepEngine::kappa(&params)?;
    let mut out = vec![(
        "engine_fuel_map.csv".to_string(),
        fmep_engine_fuel_csv(&engine),
    )];
    for (name, text) in build_ioniq_maps(sources)? {
        match name.as_str() {
            "engine_fuel_map.csv" => {}
            "battery.csv" => out.push((
                name,
                real_battery_csv(&saft_cell_rows(sources)?, &RealPack::ioniq()),
            )),
            _ => out.push((name, text)),
        }
    }
    Ok(out)
}

/// The Saft cell at 25 °C as (soc fraction, ocv V, r_dis Ω, r_chg Ω) rows.
fn saft_cell_rows(sources: &std::path::Path) -> Result<Vec<(f64, f64, f64, f64)>, String> {
    let bat_path = sources.join("advisor/battery_ESS_LI7_temp_percell.csv");
    let rows = source_rows(&bat_path)?;
    let header = &rows[0];
    let soc_cols: Vec<(usize, f64)> = header
        .iter()
        .enumerate()
        .filter_map(|(i, h)| {
            h.strip_prefix("soc_")
                .map(|v| (i, v.parse::<f64>().unwrap_or(f64::NAN) / 100.0))
        })
        .collect();
    let pick = |q: &str| -> Result<Vec<f64>, String> {
        let r = rows[1..]
            .iter()
            .find(|r| r[0] == "25" && r[3] == q)
            .ok_or_else(|| format!("{}: no 25 C row for {q}", bat_path.display()))?;
        soc_cols
            .iter()
            .map(|&(i, _)| num(&bat_path, &r[i]))
            .collect()
    };
    let (ocv, rd, rc) = (pick("ocv_V")?, pick("r_dis_ohm")?, pick("r_chg_ohm")?);
    Ok(soc_cols
        .iter()
        .enumerate()
        .map(|(k, &(_, s))| (s, ocv[k], rd[k], rc[k]))
        .collect())
}

/// Every map file of the thesis profile (`ioniq-hybrid-2020-thesis`) as (file name, contents),
/// built from `sources` (`data/sources`).
pub fn build_ioniq_maps(sources: &std::path::Path) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let engine = ioniq_engine();
    out.push(("engine_fuel_map.csv".to_string(), engine_fuel_csv(&engine)));
    let wot = source_curve(&sources.join("synthetic/engine_KAPPA16_SYNTHETIC_wot_ASSUMED.csv"))?;
    out.push((
        "engine_max_torque.csv".to_string(),
        curve_csv(
            "hevmpc engine full-load torque, Nm over rpm. GENERATED by `cargo run -p hev-model --features mapgen --example build_ioniq_maps`.\n\
             Published points only 147 Nm @ 4000 rpm and 129 Nm @ 5700 rpm (77 kW); every other point is an ASSUMED shape\n\
             (data/sources/synthetic/engine_KAPPA16_SYNTHETIC_wot_ASSUMED.csv); see data/README.md.",
            &wot,
        ),
    ));
    let eff_path = sources.join("advisor/motor_MC_PRIUS_JPN_eff.csv");
    let (m_speeds, m_torques, m_eff) = source_grid(&eff_path)?;
    let m_max = source_curve(&sources.join("advisor/motor_MC_PRIUS_JPN_max_torque.csv"))?;
    let peak = m_max.iter().map(|p| p.1).fold(0.0, f64::max);
    // Base speed: last point still at peak torque.
    let base = m_max
        .iter()
        .filter(|p| p.1 >= peak - 1e-9)
        .map(|p| p.0)
        .fold(0.0, f64::max);
    let (k_t, k_s) = motor_scaling(peak, base);
    out.push((
        "motor_efficiency.csv".to_string(),
        motor_eff_csv(&m_speeds, &m_torques, &m_eff, k_t, k_s),
    ));
    let scaled: Vec<(f64, f64)> = m_max.iter().map(|&(n, t)| (n * k_s, t * k_t)).collect();
    out.push((
        "motor_max_torque.csv".to_string(),
        curve_csv(
            &format!(
                "hevmpc motor max torque (motor and generator regime), Nm over rpm. GENERATED by\n\
                 `cargo run -p hev-model --features mapgen --example build_ioniq_maps`. NREL ADVISOR MC_PRIUS_JPN (Copyright (C) 2002-2011\n\
                 Alliance for Sustainable Energy, LLC; data/sources/advisor/NOTICE) scaled: torque x {k_t:.5}, speed x {k_s:.5}."
            ),
            &scaled,
        ),
    ));
    out.push((
        "battery.csv".to_string(),
        battery_csv(&saft_cell_rows(sources)?, &PackScaling::thesis_pack()),
    ));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ioniq_engine_meets_published_figures() {
        let e = ioniq_engine();
        // Friction calibrated to the thesis' −15 Nm at idle.
        assert!((e.friction_nm(1000.0) - 15.0).abs() < 1e-9);
        // Zero fuel on the friction line, thesis idle fuel at idle.
        assert_eq!(e.fuel_g_s(2000.0, -e.friction_nm(2000.0)), 0.0);
        assert!((e.fuel_g_s(1000.0, 0.0) - 0.16).abs() < 1e-9);
        // Peak brake efficiency about 40 % at full load near 2500 rpm (140 Nm on the assumed curve).
        let peak = e.efficiency(2500.0, 140.0);
        assert!((0.395..0.41).contains(&peak), "peak {peak}");
        // Fuel rises with torque everywhere on the grid (monotone map).
        let (s, t) = engine_grid();
        for &n in &s {
            for w in t.windows(2) {
                assert!(e.fuel_g_s(n, w[1]) >= e.fuel_g_s(n, w[0]), "{n} rpm {w:?}");
            }
        }
    }

    #[test]
    fn motor_scaling_gives_32_kw_and_170_nm() {
        let (k_t, k_s) = motor_scaling(305.0, 940.0);
        let p = 305.0 * k_t * 940.0 * k_s * PI / 30.0;
        assert!((305.0 * k_t - 170.0).abs() < 1e-9);
        assert!((p - 32_000.0).abs() < 1e-6, "{p}");
    }
}
