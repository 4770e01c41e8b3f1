//! Rint battery model (thesis eq. 10–20) with one sign convention throughout:
//! **positive terminal power and current = discharge** (energy leaves the battery).
//!
//! - Terminal: V_t = V_oc − I·R, P_t = V_t·I, so R·I² − V_oc·I + P_t = 0 (the thesis' eq. 13–14 mixes
//!   a charge-positive power with a discharge-positive Ohm's law; this form is the consistent one).
//! - Effective (stored-charge) current: I_eff = I/η_c when discharging, I·η_c when charging (eq. 15).
//! - SoC_{i+1} = SoC_i − I_eff·t / (3600·C) (eq. 16 with the sign of this convention).
//! - Losses, both ≥ 0: Joule I²R (eq. 18), Coulomb V_oc·|I − I_eff| (eq. 17).
//! - Chemical power V_oc·I_eff = P_t + P_joule + P_coulomb exactly (eq. 19–20), which is the energy
//!   balance the property tests check.

use crate::vehicle::BatteryModel;

/// Electrical state of the battery over one segment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BatteryFlow {
    /// Terminal power, W (+ discharge).
    pub terminal_power_w: f64,
    /// Terminal current, A (+ discharge).
    pub current_a: f64,
    /// Terminal voltage, V.
    pub terminal_voltage_v: f64,
    /// Open-circuit voltage, V.
    pub ocv_v: f64,
    /// Effective (stored-charge) current, A (+ discharge).
    pub effective_current_a: f64,
    /// Joule loss, W (≥ 0).
    pub joule_loss_w: f64,
    /// Coulomb loss, W (≥ 0).
    pub coulomb_loss_w: f64,
    /// Rate of change of chemical energy, W (+ discharge) = terminal power + losses.
    pub chemical_power_w: f64,
}

/// Terminal power limits for one segment, W (both ≥ 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerLimits {
    pub discharge_w: f64,
    pub charge_w: f64,
}

/// Open-circuit voltage and resistances at one SoC, looked up once per segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellPoint {
    pub soc: f64,
    pub ocv_v: f64,
    pub r_discharge_ohm: f64,
    pub r_charge_ohm: f64,
}

/// A cell point with the SoC-only parts of its power limits ([`BatteryModel::soc_point`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SocPoint {
    pub cell: CellPoint,
    pub limits: CellLimits,
    /// The longest segment, s, over which [`BatteryModel::discharge_limit_w`] at this point is
    /// sure to carry the load it was made for (the vehicle's accessories,
    /// [`crate::Vehicle::soc_point`]), with a margin for rounding; 0 where the point's other
    /// limits might not carry it, it is at or below SoC_min, or no load was given. It lets a
    /// split that found no accessory deficit know the same of this point without its gate.
    pub(crate) load_window_s: f64,
}

/// The parts of the power limits that depend on the SoC alone ([`BatteryModel::cell_limits`]):
/// a planner stepping many segments from the same SoCs (DP's grid) computes them once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellLimits {
    /// Charge above SoC_min, C (may be negative).
    pub(crate) above_min_c: f64,
    /// Charge room below SoC_max, C (may be negative).
    below_max_c: f64,
    /// Matched-load discharge current V_oc/(2R), A.
    matched_current_a: f64,
    /// Discharge current that keeps the terminal voltage at its minimum, A (≥ 0).
    voltage_discharge_a: f64,
    /// Charge current that keeps the terminal voltage at its maximum, A (≥ 0).
    voltage_charge_a: f64,
}

impl CellPoint {
    /// Terminal current for a terminal power at this point (eq. 14 in this convention), A: the
    /// stable form of (V_oc − √(V_oc² − 4RP)) / 2R. `power_w` must not exceed the matched-load
    /// maximum V_oc²/(4R) (beyond it, the matched current).
    #[inline]
    fn current_for_power(&self, power_w: f64) -> f64 {
        let voc = self.ocv_v;
        let r = self.resistance(power_w > 0.0);
        let disc = (voc * voc - 4.0 * r * power_w).max(0.0);
        2.0 * power_w / (voc + disc.sqrt())
    }

    #[inline]
    fn resistance(&self, discharging: bool) -> f64 {
        if discharging {
            self.r_discharge_ohm
        } else {
            self.r_charge_ohm
        }
    }
}

impl BatteryModel {
    /// The tables evaluated at `soc`.
    #[inline]
    pub fn point(&self, soc: f64) -> CellPoint {
        // The three tables share one SoC axis (checked at load), so one cell search serves all.
        let (i, f) = self.tables.ocv_v.axis().locate(soc);
        let lerp = |t: &crate::table::Table1| {
            let y = t.values();
            y[i] + f * (y[i + 1] - y[i])
        };
        CellPoint {
            soc,
            ocv_v: lerp(&self.tables.ocv_v),
            r_discharge_ohm: lerp(&self.tables.r_discharge_ohm),
            r_charge_ohm: lerp(&self.tables.r_charge_ohm),
        }
    }

    /// The cell point at `soc` and its limits' SoC-only parts (with no load to carry: a split
    /// at it always consults the gate; [`crate::Vehicle::soc_point`] gives the vehicle's).
    #[inline]
    pub fn soc_point(&self, soc: f64) -> SocPoint {
        let cell = self.point(soc);
        SocPoint {
            cell,
            limits: self.cell_limits(&cell),
            load_window_s: 0.0,
        }
    }

    /// [`Self::soc_point`] with [`SocPoint::load_window_s`] for `load_w`.
    #[inline]
    pub(crate) fn soc_point_carrying(&self, soc: f64, load_w: f64) -> SocPoint {
        let p = self.soc_point(soc);
        let i_a = self.window_current_carrying(&p.cell, &p.limits, load_w);
        self.soc_point_within(p, self.coulombic_efficiency / i_a)
    }

    /// `p` with the load window of a SoC-window current that carries the load: its charge
    /// above SoC_min times `window_s_per_c` (the coulombic efficiency over that current; 0: no
    /// window), a hair less. The window's current is above_min·η/t: at least that current up
    /// to this time. [`Self::soc_point_carrying`] takes the point's own current;
    /// [`crate::Vehicle::soc_point_once`] one bound for all ([`Self::carrying_current_bound_a`]),
    /// which needs no square root and gives a window never longer.
    #[inline]
    pub(crate) fn soc_point_within(&self, mut p: SocPoint, window_s_per_c: f64) -> SocPoint {
        let window_s = p.limits.above_min_c * window_s_per_c * (1.0 - 1e-9);
        p.load_window_s = if window_s > 0.0 { window_s } else { 0.0 };
        p
    }

    /// A SoC-window current, A, from which the discharge limit at every SoC carries `load_w`:
    /// [`Self::window_current_carrying`] at the tables' lowest open-circuit voltage and highest
    /// discharge resistance. Its current rises as the voltage falls and the resistance rises,
    /// and every other limit falls, so no point needs more (∞ where one might not carry it).
    pub(crate) fn carrying_current_bound_a(&self, load_w: f64) -> f64 {
        let t = &self.tables;
        let ocv = t
            .ocv_v
            .values()
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b));
        let r = t
            .r_discharge_ohm
            .values()
            .iter()
            .fold(0.0_f64, |a, &b| a.max(b));
        // A hair beyond the extremes: interpolation between two nodes may round past them.
        let worst = CellPoint {
            soc: 0.0,
            ocv_v: ocv * (1.0 - 1e-12),
            r_discharge_ohm: r * (1.0 + 1e-12),
            r_charge_ohm: r,
        };
        self.window_current_carrying(&worst, &self.cell_limits(&worst), load_w)
    }

    /// A SoC-window current, A, from which the discharge limit at the point carries `load_w`:
    /// the smaller root of R·I² − V_oc·I + P = 0 for P a hair above `load_w`, where the point's
    /// current limits reach it (∞ where they might not).
    fn window_current_carrying(&self, c: &CellPoint, l: &CellLimits, load_w: f64) -> f64 {
        let (voc, r) = (c.ocv_v, c.r_discharge_ohm);
        let p_need = load_w * (1.0 + 1e-6) + 1e-6;
        let i_cap = self
            .max_current_a
            .min(l.matched_current_a)
            .min(l.voltage_discharge_a);
        let p_cap = (voc * i_cap - r * i_cap * i_cap).min(self.max_discharge_power_w);
        if !(p_cap >= p_need && voc > 0.0) {
            return f64::INFINITY;
        }
        // P rises with I up to the matched current, so at least this current (or i_cap, which
        // gives p_cap) gives at least P.
        c.current_for_power(p_need) * (1.0 + 1e-6)
    }

    /// The SoC-only parts of the power limits at `c`.
    #[inline]
    pub fn cell_limits(&self, c: &CellPoint) -> CellLimits {
        let (soc, voc, r_d, r_c) = (c.soc, c.ocv_v, c.r_discharge_ohm, c.r_charge_ohm);
        let cap = self.capacity_c();
        CellLimits {
            above_min_c: (soc - self.soc_min) * cap,
            below_max_c: (self.soc_max - soc) * cap,
            matched_current_a: voc / (2.0 * r_d),
            voltage_discharge_a: ((voc - self.min_voltage_v) / r_d).max(0.0),
            voltage_charge_a: ((self.max_voltage_v - voc) / r_c).max(0.0),
        }
    }

    /// Terminal current for a terminal power (eq. 14 in this convention), A. `power_w` must not
    /// exceed the matched-load maximum V_oc²/(4R); callers respect [`Self::discharge_limit_w`].
    #[inline]
    pub fn current_for_power(&self, soc: f64, power_w: f64) -> f64 {
        self.point(soc).current_for_power(power_w)
    }

    /// Everything about a segment at terminal power `power_w` (+ discharge).
    #[inline]
    pub fn flow(&self, soc: f64, power_w: f64) -> BatteryFlow {
        self.flow_at(&self.point(soc), power_w)
    }

    /// [`Self::flow`] at a precomputed [`CellPoint`].
    #[inline]
    pub fn flow_at(&self, c: &CellPoint, power_w: f64) -> BatteryFlow {
        let voc = c.ocv_v;
        let discharging = power_w > 0.0;
        let r = c.resistance(discharging);
        let i = c.current_for_power(power_w);
        let eta = self.coulombic_efficiency;
        let i_eff = if discharging { i / eta } else { i * eta };
        let joule = i * i * r;
        let coulomb = voc * (i - i_eff).abs();
        let v_t = voc - i * r;
        // Terminal power recomputed from the current so the balance is exact even at the clamp.
        let p_t = v_t * i;
        BatteryFlow {
            terminal_power_w: p_t,
            current_a: i,
            terminal_voltage_v: v_t,
            ocv_v: voc,
            effective_current_a: i_eff,
            joule_loss_w: joule,
            coulomb_loss_w: coulomb,
            chemical_power_w: voc * i_eff,
        }
    }

    /// [`Self::next_soc`] of each of `socs` (in place) at the flow of terminal power `power_w`
    /// from the point beside it, over `time_s`, exactly: a grid's points in one loop of
    /// nothing else, so that their square roots and divisions go two at a time (four where the
    /// CPU has AVX2): the same IEEE operations in the same order, so the same bits.
    #[inline]
    pub(crate) fn next_socs_at(
        &self,
        points: &[SocPoint],
        power_w: f64,
        time_s: f64,
        socs: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            unsafe { self.next_socs_at_avx2(points, power_w, time_s, socs) };
            return;
        }
        self.next_socs_kernel(points, power_w, time_s, socs);
    }

    /// [`Self::next_socs_kernel`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn next_socs_at_avx2(&self, points: &[SocPoint], power_w: f64, time_s: f64, socs: &mut [f64]) {
        self.next_socs_kernel(points, power_w, time_s, socs);
    }

    /// [`Self::next_socs_at`]'s loop.
    #[inline(always)]
    fn next_socs_kernel(&self, points: &[SocPoint], power_w: f64, time_s: f64, socs: &mut [f64]) {
        let discharging = power_w > 0.0;
        let eta = self.coulombic_efficiency;
        let cap = self.capacity_c();
        for (soc, p) in socs.iter_mut().zip(points) {
            let c = &p.cell;
            let i = c.current_for_power(power_w);
            let i_eff = if discharging { i / eta } else { i * eta };
            *soc -= i_eff * time_s / cap;
        }
    }

    /// SoC after `time_s` at the effective current of `flow`.
    #[inline]
    pub fn next_soc(&self, soc: f64, flow: &BatteryFlow, time_s: f64) -> f64 {
        soc - flow.effective_current_a * time_s / self.capacity_c()
    }

    /// The terminal power limits over a segment of `time_s` from the cell point `c` (with its
    /// [`Self::cell_limits`] `l`): the spec power and current limits, the terminal-voltage
    /// window, the matched-load maximum, and the SoC window (no discharge below `soc_min`, no
    /// charge above `soc_max` by the end of the segment). This is the discharge side, W (≥ 0).
    #[inline]
    pub fn discharge_limit_w(&self, c: &CellPoint, l: &CellLimits, time_s: f64) -> f64 {
        let voc = c.ocv_v;
        let t = time_s.max(1e-9);
        // The SoC window over the segment, the current rating, the matched load and the
        // terminal-voltage window (the last two from the cell point).
        let r_d = c.r_discharge_ohm;
        let i_window = (l.above_min_c / t * self.coulombic_efficiency).max(0.0);
        let i_d = i_window
            .min(self.max_current_a)
            .min(l.matched_current_a)
            .min(l.voltage_discharge_a);
        let p_d = (voc * i_d - r_d * i_d * i_d)
            .min(self.max_discharge_power_w)
            .max(0.0);
        // Shave a hair so that rounding can never carry the SoC across the window edge.
        p_d * (1.0 - 1e-9)
    }

    /// [`Self::discharge_limit_w`]'s charge side (power magnitude), W (≥ 0).
    #[inline]
    pub fn charge_limit_w(&self, c: &CellPoint, l: &CellLimits, time_s: f64) -> f64 {
        let voc = c.ocv_v;
        let t = time_s.max(1e-9);
        let r_c = c.r_charge_ohm;
        let i_window_c = (l.below_max_c / (t * self.coulombic_efficiency)).max(0.0);
        let i_c = i_window_c.min(self.max_current_a).min(l.voltage_charge_a);
        let p_c = (voc * i_c + r_c * i_c * i_c)
            .min(self.max_charge_power_w)
            .max(0.0);
        p_c * (1.0 - 1e-9)
    }
}

#[cfg(test)]
mod tests {
    use crate::Vehicle;

    /// The batch of SoCs a DP grid's served run takes is each point's own flow and SoC, bit
    /// for bit, whether it runs four at a time (AVX2, where the CPU has it), two at a time or
    /// one by one: discharging and charging, from every point of a grid over the whole SoC
    /// range, and on from SoCs that are not the points' own (an engine crank after a drive).
    #[test]
    fn a_batch_of_socs_is_each_points_own_next_soc() {
        let v = Vehicle::ioniq().unwrap();
        let bat = v.battery();
        let points: Vec<_> = (0..=401).map(|k| v.soc_point(k as f64 / 401.0)).collect();
        for power_w in [-45e3, -3e3, -1.0, 0.0, 300.0, 2.6e3, 40e3] {
            for time_s in [0.5, 2.57, 90.0] {
                let from = |k: usize| points[k].cell.soc - 1e-3 * (k % 7) as f64;
                let mut batch: Vec<f64> = (0..points.len()).map(from).collect();
                let mut portable = batch.clone();
                bat.next_socs_at(&points, power_w, time_s, &mut batch);
                bat.next_socs_kernel(&points, power_w, time_s, &mut portable);
                for (k, p) in points.iter().enumerate() {
                    let flow = bat.flow_at(&p.cell, power_w);
                    let own = bat.next_soc(from(k), &flow, time_s);
                    let at = format!("point {k}, {power_w} W, {time_s} s");
                    assert_eq!(batch[k].to_bits(), own.to_bits(), "{at}");
                    assert_eq!(portable[k].to_bits(), own.to_bits(), "{at}");
                }
            }
        }
    }
}
