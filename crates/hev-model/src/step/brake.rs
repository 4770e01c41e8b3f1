//! Braking: series regeneration up to what the motor and battery take, friction for the rest.

use super::electric::{BatteryGate, MotorMemo, MotorUse, SplitAsks};
use super::gear::{GearEval, GearPre};
use super::EngineRule;
use crate::step_types::*;
use crate::vehicle::Vehicle;

impl Vehicle {
    /// Series regenerative braking in gear index `g` (0-based) for a traction `force` ≤ 0 N;
    /// friction takes the rest.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn eval_brake<A: SplitAsks>(
        &self,
        g: usize,
        pre: &GearPre,
        force: f64,
        v_mean: f64,
        gate: &BatteryGate,
        rule: EngineRule,
        asks: &mut A,
    ) -> GearEval {
        let ratio = self.overall[g];
        let eta = self.driveline_eta[g];
        let mut flags = Clipped::NONE;
        let mut memo = MotorMemo::default();
        let (w_in, t_req, t_mmax) = (pre.w_in, pre.t_req, pre.t_mmax);
        let mut t_m = 0.0;
        if t_req < 0.0 {
            asks.generation(gate.gen_ok);
            if gate.gen_ok {
                t_m = t_req.max(-t_mmax);
                t_m = self.limit_power(
                    MotorUse::Generating,
                    pre.motor,
                    t_m,
                    gate.limits.charge_w,
                    &mut flags,
                    &mut memo,
                    asks,
                );
            } else {
                flags |= Clipped::SOC_MAX_CHARGE;
            }
        }
        // Where the battery cannot carry the accessories above SoC_min the motor generates
        // their load: the engine, clutched in, drives it beyond what the braking gives, so that
        // the car brakes (or coasts) as asked. Where the engine cannot, the wheels give it and
        // the car slows more than asked.
        let t_acc = self.accessory_generation_torque(pre, gate, asks);
        let (mut t_e, mut w_e, mut clutch) = (0.0, 0.0, Clutch::Open);
        let mut t_braking = t_m;
        if t_acc < t_m {
            flags |= Clipped::ACCESSORY_GENERATION;
            let w = self.engine_speed_rad_s(w_in);
            let need = t_m - t_acc;
            if need <= self.engine_full_load_nm(w) {
                (t_e, w_e, clutch) = (need, w, self.engaged_clutch(w_in));
            } else {
                t_braking = t_acc;
            }
            t_m = t_acc;
        }
        let regen_force = t_braking * ratio / (eta * self.wheel_radius_m);
        let brake = (regen_force - force).clamp(0.0, self.max_brake_force_n);
        let wheel_force = regen_force - brake;
        let (eff, p_elec) = self.motor_power_memo(pre.motor, t_m, &memo);
        let p_wheel = -force * v_mean;
        let efficiency = if p_wheel > 0.0 {
            (-p_elec).max(0.0) / p_wheel
        } else {
            0.0
        };
        GearEval {
            gear: g as u8 + 1,
            feasible: wheel_force <= force + 1e-9 * force.abs().max(1.0),
            input_speed: w_in,
            engine_speed: w_e,
            engine_torque: t_e,
            clutch,
            fuel_rate: if t_e > 0.0 {
                self.engine.fuel_map.eval(w_e, t_e).max(0.0)
            } else {
                self.declutched_fuel_rate(rule, asks)
            },
            motor_torque: t_m,
            motor_eff: eff,
            elec_power: p_elec,
            wheel_force,
            brake_force: brake,
            efficiency,
            clipped: flags,
        }
    }
}
