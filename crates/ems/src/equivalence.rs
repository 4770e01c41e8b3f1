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
