//! One energy equivalence between stored charge and fuel, used both in the planners' terminal cost
//! and in the reported correction to ΔSoC = 0, so plans optimise exactly what the comparison
//! measures. It is asymmetric on purpose:
//!
//! - a **deficit** of chemical energy E = ΔSoC·C·V_oc costs the fuel that would put it back by
//!   load-point shifting: E / (Q_LHV·η_recharge), η_recharge = 0.36 = the engine's marginal
//!   (Willans) efficiency 0.4437 × generator/inverter 0.88 × battery charging 0.92;
//! - a **surplus** is worth the fuel it displaces when used for boost, at the margin: E·k_use/Q_LHV
//!   with k_use = battery discharge 0.90 × motor/inverter 0.85 / engine marginal 0.4437 = 1.72.
//!
//! A symmetric value would either over-credit a surplus or under-charge a deficit (the gap is the
//! round-trip loss). Crediting more than the use value makes banking charge look profitable:
//! measured on the hill scenario, ending 10 %-points higher costs 1.84 J of fuel per J stored, so
//! any credit above that lets DP and the colony fill the battery for the credit. At 1.72 spending
//! the charge pays slightly more than keeping it, as it should.

use hev_model::Vehicle;

/// Fuel energy → stored chemical energy, by load-point shifting at the margin.
pub const RECHARGE_EFFICIENCY: f64 = 0.36;
/// Fuel energy displaced per unit of stored chemical energy when it is used for boost.
pub const USE_EQUIVALENCE: f64 = 1.72;

/// Fuel (g) the SoC left at a plan's last segment is worth, relative to `soc_target`, when the
/// trip goes on beyond it (a receding horizon that does not reach the trip's end): positive for
/// `soc` below the target (a cost), negative above (a credit).
///
/// The marginal value of charge depends on how full the battery is, between the two rates above:
/// at SoC_min the next unit must be made by load-point shifting (1/[`RECHARGE_EFFICIENCY`]), at
/// SoC_max a unit is worth only what it displaces when spent ([`USE_EQUIVALENCE`]), since the
/// regeneration a full battery cannot take is lost. In between it is linear in SoC, and the value
/// is its integral from `soc` to the target. A horizon end held to the target instead keeps a
/// full battery charging on the flat ahead of a climb or descent the horizon does not yet see;
/// a single rate, whichever, makes the plan depend on where it lies between the two
/// (docs/results.md, the mountain road).
pub fn continuing_value_g(vehicle: &Vehicle, soc: f64, soc_target: f64) -> f64 {
    let b = vehicle.battery();
    let (lo, hi) = (b.soc_min, b.soc_max);
    let at_min = 1.0 / RECHARGE_EFFICIENCY;
    let slope = (USE_EQUIVALENCE - at_min) / (hi - lo);
    let rate = |x: f64| at_min + slope * (x - lo);
    // The integral of a linear rate: the mean of its ends times the span.
    let fuel_energy_per_soc = 0.5 * (rate(soc) + rate(soc_target)) * (soc_target - soc);
    fuel_energy_per_soc * b.capacity_c() * b.tables.ocv_v.eval(soc_target)
        / vehicle.engine().lhv_j_per_g
}

/// Fuel (g) a change of stored charge is worth: positive `delta_soc` (charge gained) is a credit,
/// returned negative; a deficit returns a positive cost. `soc` sets the OCV used.
pub fn fuel_value_g(vehicle: &Vehicle, delta_soc: f64, soc: f64) -> f64 {
    let b = &vehicle.battery();
    let energy_j = delta_soc * b.capacity_c() * b.tables.ocv_v.eval(soc);
    let lhv = vehicle.engine().lhv_j_per_g;
    if energy_j >= 0.0 {
        -energy_j * USE_EQUIVALENCE / lhv
    } else {
        -energy_j / (lhv * RECHARGE_EFFICIENCY)
    }
}
