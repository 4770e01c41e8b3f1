//! The torque split when the wheels need traction (thesis §5.3.3–5.3.4): the motor follows the
//! demand, the engine fills the rest, EV when the engine share is too small.

use super::electric::{BatteryGate, MotorMemo, MotorUse, SplitAsks};
use super::gear::{GearEval, GearPre};
use super::EngineRule;
use crate::step_types::*;
use crate::vehicle::Vehicle;

impl Vehicle {
    /// Torque split in gear index `g` (0-based) when the wheels need positive traction.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn eval_drive<A: SplitAsks>(
        &self,
        g: usize,
        pre: &GearPre,
        v_mean: f64,
        demand: f64,
        gate: &BatteryGate,
        rule: EngineRule,
        asks: &mut A,
    ) -> GearEval {
        let eng = &self.engine;
        let limits = &gate.limits;
        let ratio = self.overall[g];
        let eta = self.driveline_eta[g];
        let (w_in, t_req, t_mmax, t_wot) = (pre.w_in, pre.t_req, pre.t_mmax, pre.t_wot);
        let w_e = self.engine_speed_rad_s(w_in);
        let clutch_if_on = self.engaged_clutch(w_in);
        let mut flags = Clipped::NONE;
        let mut memo = MotorMemo::default();
        let (boost_ok, gen_ok) = (gate.boost_ok, gate.gen_ok);
        // Where the battery cannot carry the accessories above SoC_min the motor generates
        // their load, whatever the demand: the engine drives it on top of the traction.
        let t_acc = self.accessory_generation_torque(pre, gate, asks);

        let (mut t_m, mut t_e);
        if demand >= 0.0 {
            t_m = demand * t_mmax;
            if t_m > 0.0 {
                asks.boost(boost_ok);
            }
            if t_m > 0.0 && !boost_ok {
                t_m = 0.0;
                flags |= Clipped::SOC_MIN_BOOST;
            }
            if t_m > t_req {
                t_m = t_req;
                flags |= Clipped::DEMAND_ABOVE_REQUEST;
            }
            t_m = self.limit_power(
                MotorUse::Motoring,
                pre.motor,
                t_m,
                limits.discharge_w,
                &mut flags,
                &mut memo,
                asks,
            );
            t_e = t_req - t_m;
            // No boost with the engine below its minimum boost torque: the motor covers all if it
            // can (§5.3.2.1, §5.3.4); with zero demand the engine drives alone at any torque. Below
            // the lowest gear's window the car launches electrically if it can, else the clutch slips.
            // A stopped engine held off by its minimum off-time stays off if the motor can drive.
            let locked = clutch_if_on == Clutch::Locked;
            let ev_fill_anyway = (demand > 0.0 && t_e < eng.min_boost_torque_nm) || !locked;
            if t_e > 0.0 && !ev_fill_anyway {
                asks.ev_rule();
            }
            let ev_fill = ev_fill_anyway || rule.prefer_ev;
            if t_e > 0.0 && ev_fill {
                let mut f2 = Clipped::NONE;
                asks.boost(boost_ok);
                let full = if boost_ok {
                    self.limit_power(
                        MotorUse::Motoring,
                        pre.motor,
                        t_req.min(t_mmax),
                        limits.discharge_w,
                        &mut f2,
                        &mut memo,
                        asks,
                    )
                } else {
                    0.0
                };
                if full >= t_req * (1.0 - 1e-12) {
                    t_m = t_req;
                    t_e = 0.0;
                } else {
                    flags |= Clipped::ENGINE_BELOW_MIN_TORQUE;
                }
            }
            if t_acc < 0.0 {
                // No boost was allowed (t_m is 0): the motor generates instead.
                t_m = t_acc;
                t_e = t_req - t_m;
                flags |= Clipped::ACCESSORY_GENERATION;
            }
            if t_e > t_wot {
                t_e = t_wot;
            }
        } else {
            t_m = demand * t_mmax;
            asks.generation(gen_ok);
            if !gen_ok {
                t_m = 0.0;
                flags |= Clipped::SOC_MAX_CHARGE;
            }
            t_m = self.limit_power(
                MotorUse::Generating,
                pre.motor,
                t_m,
                limits.charge_w,
                &mut flags,
                &mut memo,
                asks,
            );
            if t_acc < t_m {
                t_m = t_acc;
                flags |= Clipped::ACCESSORY_GENERATION;
            }
            t_e = t_req - t_m;
            if t_e > t_wot {
                flags |= Clipped::GENERATION_LIMIT;
                t_e = t_wot;
                // Never less than the accessories need: the traction falls short instead.
                t_m = (t_req - t_wot).min(0.0).min(t_acc);
            }
        }
        t_e = t_e.max(0.0);
        let delivered_in = t_e + t_m;
        let wheel_force = delivered_in * ratio * eta / self.wheel_radius_m;
        let feasible =
            delivered_in >= t_req - 1e-9 * t_req.abs().max(1.0) && w_e <= eng.max_speed_rad_s;
        let (eff, p_elec) = self.motor_power_memo(pre.motor, t_m, &memo);
        let clutch = if t_e > 0.0 {
            clutch_if_on
        } else {
            Clutch::Open
        };
        let fuel_rate = if t_e > 0.0 {
            eng.fuel_map.eval_located(pre.fuel_cell, t_e).max(0.0)
        } else {
            self.declutched_fuel_rate(rule, asks)
        };
        let p_fuel = fuel_rate * eng.lhv_j_per_g;
        let p_wheel = wheel_force * v_mean;
        // Battery energy is valued in fuel energy so that gears are compared on one currency.
        let p_in = p_fuel + self.shift_battery_equivalence * p_elec;
        let efficiency = if p_in > 0.0 { p_wheel / p_in } else { f64::MAX };
        GearEval {
            gear: g as u8 + 1,
            feasible,
            input_speed: w_in,
            engine_speed: w_e,
            engine_torque: t_e,
            clutch,
            fuel_rate,
            motor_torque: t_m,
            motor_eff: eff,
            elec_power: p_elec,
            wheel_force,
            brake_force: 0.0,
            efficiency,
            clipped: flags,
        }
    }

    /// Fuel rate, g/s, of the engine at idle speed driving the motor as a generator that
    /// delivers `electric_w` W at its terminals (a stop at SoC_min: the accessories' power).
    /// Never below the idle rate.
    pub(super) fn idle_charge_fuel_rate_g_s(&self, electric_w: f64) -> f64 {
        let eng = &self.engine;
        let w = eng.idle_speed_rad_s;
        let m = self.motor_speed(w);
        let t_max = self.motor.max_torque.eval(w).max(0.0);
        // Generator torque whose electrical output is `electric_w`: P = |T|·w·η(w, T).
        let mut t = (electric_w / w).min(t_max);
        for _ in 0..3 {
            let eff = self.motor.efficiency.eval_located(m.cell, -t);
            t = (electric_w / (w * eff)).min(t_max);
        }
        let t_e = t.min(eng.max_torque.eval(w).max(0.0));
        eng.fuel_map.eval(w, t_e).max(eng.idle_fuel_g_s)
    }

    /// Fuel rate of a declutched engine: idling or stopped (which the rule decides: told to
    /// `asks`).
    #[inline]
    pub(super) fn declutched_fuel_rate<A: SplitAsks>(&self, rule: EngineRule, asks: &mut A) -> f64 {
        asks.idle_rule();
        if rule.idle_declutched {
            self.engine.idle_fuel_g_s
        } else {
            0.0
        }
    }
}
