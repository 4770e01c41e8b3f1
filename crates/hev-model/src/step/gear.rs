//! Candidate gears, their evaluation and the choice among them (thesis §5.3.2, eq. 36–38).

use super::electric::{BatteryGate, MotorSpeed, SplitAsks};
use super::{EngineRule, FORCE_EPS_N};
use crate::battery::CellPoint;
use crate::dynamics::RoadForces;
use crate::step_types::*;
use crate::vehicle::{Vehicle, MAX_GEARS};

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct GearEval {
    pub(super) gear: u8,
    pub(super) feasible: bool,
    pub(super) input_speed: f64,
    pub(super) engine_speed: f64,
    pub(super) engine_torque: f64,
    pub(super) clutch: Clutch,
    pub(super) fuel_rate: f64,
    pub(super) motor_torque: f64,
    pub(super) motor_eff: f64,
    /// Battery terminal power for the motor, W (+ discharge).
    pub(super) elec_power: f64,
    /// Force delivered at the wheels, N.
    pub(super) wheel_force: f64,
    pub(super) brake_force: f64,
    pub(super) efficiency: f64,
    pub(super) clipped: Clipped,
}

/// Per-gear quantities of a split that do not depend on SoC or demand.
#[derive(Debug, Clone, Copy)]
pub(super) struct GearPre {
    /// Gearbox input (motor) speed, rad/s.
    pub(super) w_in: f64,
    /// The motor at that speed, located on its efficiency map.
    pub(super) motor: MotorSpeed,
    /// The engine speed's cell on the fuel map's speed axis (drive only).
    pub(super) fuel_cell: (usize, f64),
    /// Torque the wheels ask at the gearbox input (drive, eq. 30) or the generator shaft
    /// (brake, eq. 32), N·m.
    pub(super) t_req: f64,
    /// Motor full-load torque at `w_in`, N·m.
    pub(super) t_mmax: f64,
    /// Engine full-load torque at the engine speed (0 above its top speed), N·m.
    pub(super) t_wot: f64,
    /// The generator torque that delivers the whole accessory load (≤ 0), N·m
    /// ([`Vehicle::accessory_torque_nm`]), where a planner's preparation worked it out
    /// ([`Vehicle::prepare_for_planning`]); NaN where it did not (then worked out when needed).
    pub(super) t_acc_nm: f64,
}

impl Default for GearPre {
    /// Zeros, and the accessories' torque not worked out (NaN): only
    /// [`Vehicle::prepare_for_planning`] sets it.
    fn default() -> Self {
        GearPre {
            w_in: 0.0,
            motor: MotorSpeed::default(),
            fuel_cell: (0, 0.0),
            t_req: 0.0,
            t_mmax: 0.0,
            t_wot: 0.0,
            t_acc_nm: f64::NAN,
        }
    }
}

/// What [`Vehicle::evaluate`] knows before SoC, current gear and demand.
#[derive(Debug, Clone, Copy)]
pub(super) struct EvalPre {
    pub(super) v1: f64,
    pub(super) v_mean: f64,
    pub(super) time_s: f64,
    pub(super) required_force: f64,
    pub(super) candidates: u8,
    pub(super) clipped: Clipped,
    pub(super) gears: [GearPre; MAX_GEARS],
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Eval {
    pub(super) v1: f64,
    pub(super) time_s: f64,
    pub(super) required_force: f64,
    pub(super) chosen: GearEval,
    pub(super) feasible_mask: u8,
    pub(super) inhibit: ShiftInhibit,
    pub(super) clipped: Clipped,
}

impl Vehicle {
    /// Evaluates all candidate gears for a given end speed and picks one (what is asked of the
    /// battery's gate told to `asks`).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn evaluate<A: SplitAsks>(
        &self,
        v0: f64,
        v1: f64,
        current_gear: usize,
        cell: &CellPoint,
        demand: f64,
        forces: &RoadForces,
        length: f64,
        rule: EngineRule,
        asks: &mut A,
    ) -> Eval {
        let pre = self.evaluate_pre(v0, v1, forces, length);
        self.evaluate_with(&pre, current_gear, cell, demand, rule, asks)
    }

    /// The SoC- and demand-independent part of [`Self::evaluate`].
    #[inline(always)]
    pub(super) fn evaluate_pre(
        &self,
        v0: f64,
        v1: f64,
        forces: &RoadForces,
        length: f64,
    ) -> EvalPre {
        let v_mean = 0.5 * (v0 + v1);
        let time_s = length / v_mean;
        let mut required = self.traction_force_n(forces, v0, v1, length);
        if required.abs() < FORCE_EPS_N {
            required = 0.0;
        }
        let n = self.gear_count();
        let mut clipped = Clipped::NONE;
        // Candidate gears: those in the speed window; else first gear (launch/creep) or top gear
        // (over-speed).
        let mut candidates = 0u8;
        let mut gears = [GearPre::default(); MAX_GEARS];
        for (g, pre) in gears.iter_mut().enumerate().take(n) {
            let w = v_mean * self.speed_factor[g];
            pre.w_in = w;
            if w >= self.input_speed_min_rad_s && w <= self.input_speed_max_rad_s {
                candidates |= 1 << g;
            }
        }
        if candidates == 0 {
            clipped |= Clipped::NO_GEAR_IN_WINDOW;
            candidates = if gears[0].w_in < self.input_speed_min_rad_s {
                1
            } else {
                1 << (n - 1)
            };
        }
        for (g, pre) in gears.iter_mut().enumerate().take(n) {
            if candidates & (1 << g) != 0 {
                *pre = if required > 0.0 {
                    self.gear_pre_drive(g, pre.w_in, required)
                } else {
                    self.gear_pre_brake(g, pre.w_in, required)
                };
            }
        }
        EvalPre {
            v1,
            v_mean,
            time_s,
            required_force: required,
            candidates,
            clipped,
            gears,
        }
    }

    /// Finishes [`Self::evaluate`] for a battery cell, current gear and demand.
    pub(super) fn evaluate_with<A: SplitAsks>(
        &self,
        pre: &EvalPre,
        current_gear: usize,
        cell: &CellPoint,
        demand: f64,
        rule: EngineRule,
        asks: &mut A,
    ) -> Eval {
        let gate = self.battery_gate(cell, pre.time_s);
        let n = self.gear_count();
        let candidates = pre.candidates;
        let required = pre.required_force;
        let mut evals = [GearEval::default(); MAX_GEARS];
        let mut feasible = 0u8;
        for (g, (eval, gear)) in evals.iter_mut().zip(&pre.gears).enumerate().take(n) {
            if candidates & (1 << g) == 0 {
                continue;
            }
            *eval = self.eval_gear(pre, g, gear, demand, &gate, rule, asks);
            if eval.feasible {
                feasible |= 1 << g;
            }
        }
        // The best gear does not depend on the entering gear: found once for every choice.
        let best = best_gear(&evals[..n], candidates, feasible, required > 0.0);
        let (chosen, inhibit) = self.choose_gear(&evals[..n], feasible, best, current_gear);
        if asks.wants_gear_choices() {
            let choose = |g: usize| self.choose_gear(&evals[..n], feasible, best, g + 1);
            // Every entering gear that is not a candidate leads to the same choice.
            let mut other = None;
            for g in 0..n {
                let (c, inhibit) = if candidates & (1 << g) != 0 {
                    choose(g)
                } else {
                    *other.get_or_insert_with(|| choose(g))
                };
                asks.gear_choice(g, c, inhibit);
            }
        }
        Eval {
            v1: pre.v1,
            time_s: pre.time_s,
            required_force: required,
            chosen: evals[chosen],
            feasible_mask: feasible,
            inhibit,
            clipped: pre.clipped,
        }
    }

    /// Gear index `g`'s split (`gear`: its part of `pre`) for `demand` behind `gate`: traction
    /// where `pre` needs a positive force, else braking.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn eval_gear<A: SplitAsks>(
        &self,
        pre: &EvalPre,
        g: usize,
        gear: &GearPre,
        demand: f64,
        gate: &BatteryGate,
        rule: EngineRule,
        asks: &mut A,
    ) -> GearEval {
        if pre.required_force > 0.0 {
            self.eval_drive(g, gear, pre.v_mean, demand, gate, rule, asks)
        } else {
            let force = pre.required_force;
            self.eval_brake(g, gear, force, pre.v_mean, gate, rule, asks)
        }
    }

    /// The gear entered in `current_gear` (1-based) ends in: the best feasible gear `opt`
    /// ([`best_gear`]) with shift inhibit; if none is feasible, `opt` (the candidate
    /// delivering most).
    pub(super) fn choose_gear(
        &self,
        evals: &[GearEval],
        feasible: u8,
        opt: usize,
        current_gear: usize,
    ) -> (usize, ShiftInhibit) {
        let cur = current_gear - 1;
        if feasible == 0 || cur == opt || feasible & (1 << cur) == 0 {
            return (opt, ShiftInhibit::None);
        }
        let h = self.shift_efficiency_hysteresis;
        if evals[opt].efficiency - evals[cur].efficiency < h {
            return (cur, ShiftInhibit::GainBelowThreshold);
        }
        if opt.abs_diff(cur) >= 2 {
            let mid = if opt > cur { cur + 1 } else { cur - 1 };
            if feasible & (1 << mid) != 0 && evals[opt].efficiency - evals[mid].efficiency < h {
                return (mid, ShiftInhibit::IntermediateGear);
            }
        }
        (opt, ShiftInhibit::None)
    }

    /// Shaft speeds, torque request and full-load torques in gear index `g` for a positive
    /// traction `force`, N.
    #[inline]
    pub(super) fn gear_pre_drive(&self, g: usize, w_in: f64, force: f64) -> GearPre {
        let eng = &self.engine;
        // Eq. 30: torque at the gearbox input.
        let t_req = force * self.wheel_radius_m / (self.overall[g] * self.driveline_eta[g]);
        let w_e = self.engine_speed_rad_s(w_in);
        GearPre {
            w_in,
            motor: self.motor_speed(w_in),
            fuel_cell: eng.fuel_map.x_axis().locate(w_e),
            t_req,
            t_mmax: self.motor.max_torque.eval(w_in).max(0.0),
            t_wot: self.engine_full_load_nm(w_e),
            ..GearPre::default()
        }
    }

    /// The engine's full-load torque at engine speed `w_e`, N·m (0 above its maximum speed).
    #[inline]
    pub(super) fn engine_full_load_nm(&self, w_e: f64) -> f64 {
        let eng = &self.engine;
        if w_e <= eng.max_speed_rad_s {
            eng.max_torque.eval(w_e).max(0.0)
        } else {
            0.0
        }
    }

    /// The clutch of an engine that drives at gearbox input speed `w_in`: locked in the gear
    /// window, slipping below it ([`Self::engine_speed_rad_s`]).
    #[inline]
    pub(super) fn engaged_clutch(&self, w_in: f64) -> Clutch {
        if w_in >= self.input_speed_min_rad_s {
            Clutch::Locked
        } else {
            Clutch::Slipping
        }
    }

    /// Engine speed at gearbox input speed `w_in`: locked to it in the gear window, else the
    /// clutch slips at the launch speed, rad/s.
    #[inline]
    pub(super) fn engine_speed_rad_s(&self, w_in: f64) -> f64 {
        if w_in >= self.input_speed_min_rad_s {
            w_in
        } else {
            self.engine.launch_speed_rad_s.max(w_in)
        }
    }

    /// Generator-shaft torque request and motor full-load torque in gear index `g` for a
    /// traction `force` ≤ 0 N.
    #[inline]
    pub(super) fn gear_pre_brake(&self, g: usize, w_in: f64, force: f64) -> GearPre {
        // Eq. 32: braking torque available at the generator shaft.
        GearPre {
            w_in,
            motor: self.motor_speed(w_in),
            t_req: force * self.wheel_radius_m * self.driveline_eta[g] / self.overall[g],
            t_mmax: self.motor.max_torque.eval(w_in).max(0.0),
            ..GearPre::default()
        }
    }
}

/// The gear index a choice starts from, whatever gear the car enters in: the feasible gear of
/// the best driveline efficiency (the first of equals), or where none is feasible the candidate
/// delivering most (the most traction when `driving`, else the most braking).
fn best_gear(evals: &[GearEval], candidates: u8, feasible: u8, driving: bool) -> usize {
    let n = evals.len();
    if feasible == 0 {
        let mut best = usize::MAX;
        for g in (0..n).filter(|g| candidates & (1 << g) != 0) {
            let better = best == usize::MAX
                || if driving {
                    evals[g].wheel_force > evals[best].wheel_force
                } else {
                    evals[g].wheel_force < evals[best].wheel_force
                };
            if better {
                best = g;
            }
        }
        return best;
    }
    let mut opt = usize::MAX;
    for g in (0..n).filter(|g| feasible & (1 << g) != 0) {
        if opt == usize::MAX || evals[g].efficiency > evals[opt].efficiency {
            opt = g;
        }
    }
    opt
}
