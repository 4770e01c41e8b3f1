//! Motor power (eq. 7–9) and the battery's power limits on the motor.

use super::gear::GearPre;
use crate::battery::{CellLimits, CellPoint, PowerLimits};
use crate::step_types::{Clipped, ShiftInhibit};
use crate::vehicle::Vehicle;

/// What the battery allows the motor over one segment, the accessories' load already taken.
#[derive(Debug, Clone, Copy)]
pub(super) struct BatteryGate {
    pub(super) limits: PowerLimits,
    /// The motor may discharge (SoC above SoC_min, some power left).
    pub(super) boost_ok: bool,
    /// The motor may charge (SoC below SoC_max, some power left).
    pub(super) gen_ok: bool,
    /// The accessories' load, W, where the battery cannot carry all of it over the segment
    /// without going below SoC_min (at or below SoC_min, and in a thin band above it), else 0:
    /// the motor must generate it ([`Vehicle::accessory_generation_torque`]). All of it rather
    /// than the shortfall: the battery then keeps the few joules it could have given in the band,
    /// and the step is the same at every SoC of the band (a planner's split serves them all).
    pub(super) accessory_deficit_w: f64,
}

/// The gate's discharge side ([`Vehicle::discharge_gate`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct DischargeGate {
    /// What the motor may draw, W.
    pub(super) limit_w: f64,
    /// Whether it may discharge at all.
    pub(super) boost_ok: bool,
    /// [`BatteryGate::accessory_deficit_w`].
    pub(super) accessory_deficit_w: f64,
}

/// The questions a split asks of the battery's gate and of the engine's stop/start rule, and the
/// answers: recorded when one split is to serve many SoCs and engine clocks
/// ([`super::across_soc`]), ignored (`()`) on the normal path, where it compiles to nothing.
pub(super) trait SplitAsks {
    /// A motoring power of `w` W was checked against the discharge limit `limit_w`.
    fn discharge(&mut self, _w: f64, _limit_w: f64) {}
    /// A generating power of `w` W (magnitude) was checked against the charge limit `limit_w`.
    fn charge(&mut self, _w: f64, _limit_w: f64) {}
    /// The split branched on whether the motor may discharge.
    fn boost(&mut self, _allowed: bool) {}
    /// The split branched on whether the motor may charge.
    fn generation(&mut self, _allowed: bool) {}
    /// The split generated (if > 0) the accessories' power the battery could not carry, W.
    fn accessory_deficit(&mut self, _w: f64) {}
    /// A gear's fuel rate depended on whether a declutched engine idles (the minimum on-time).
    fn idle_rule(&mut self) {}
    /// A gear's EV fill was decided by the minimum off-time alone.
    fn ev_rule(&mut self) {}
    /// Whether the gear each entering gear would lead to is wanted ([`Self::gear_choice`]).
    fn wants_gear_choices(&self) -> bool {
        false
    }
    /// Entering in gear index `current`, the choice would be gear index `chosen`, for the
    /// reason `inhibit`.
    fn gear_choice(&mut self, _current: usize, _chosen: usize, _inhibit: ShiftInhibit) {}
}

impl SplitAsks for () {}

/// Which way the motor's torque is meant to act.
#[derive(Debug, Clone, Copy)]
pub(super) enum MotorUse {
    Motoring,
    Generating,
}

/// The last motor operating point whose efficiency was looked up, so that the final power of a
/// split does not repeat the lookup its power limit already made.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MotorMemo {
    pub(super) torque: f64,
    pub(super) eff: f64,
    pub(super) power: f64,
    pub(super) valid: bool,
}

impl MotorMemo {
    fn of(torque: f64, eff: f64, power: f64) -> Self {
        MotorMemo {
            torque,
            eff,
            power,
            valid: true,
        }
    }
}

/// The motor's shaft speed, rad/s, and its cell on the efficiency map's speed axis: located
/// once per gear and segment, since every torque tried there shares it.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MotorSpeed {
    pub(super) w: f64,
    pub(super) cell: (usize, f64),
}

impl Vehicle {
    /// The battery's gate at `cell` over a segment of `time_s` s.
    #[inline]
    pub(super) fn battery_gate(&self, cell: &CellPoint, time_s: f64) -> BatteryGate {
        let l = self.battery.cell_limits(cell);
        let d = self.discharge_gate(cell, &l, time_s);
        let (charge_w, gen_ok) = self.charge_gate(cell, &l, time_s);
        BatteryGate {
            limits: PowerLimits {
                discharge_w: d.limit_w,
                charge_w,
            },
            boost_ok: d.boost_ok,
            gen_ok,
            accessory_deficit_w: d.accessory_deficit_w,
        }
    }

    /// The gate's discharge side. The accessories come first: the motor gets what the battery
    /// can give beyond them, and where the battery cannot give them all without going below
    /// SoC_min, the motor generates them.
    #[inline]
    pub(super) fn discharge_gate(
        &self,
        cell: &CellPoint,
        l: &CellLimits,
        time_s: f64,
    ) -> DischargeGate {
        let bat = &self.battery;
        let room_w = bat.discharge_limit_w(cell, l, time_s) - self.accessory_load_w;
        let limit_w = room_w.max(0.0);
        DischargeGate {
            limit_w,
            boost_ok: cell.soc > bat.soc_min && limit_w > 0.0,
            accessory_deficit_w: if room_w < 0.0 {
                self.accessory_load_w
            } else {
                0.0
            },
        }
    }

    /// The gate's charge side: what the motor may feed in, W, and whether it may charge at all
    /// (the accessories take their part of the charge first).
    #[inline]
    pub(super) fn charge_gate(&self, cell: &CellPoint, l: &CellLimits, time_s: f64) -> (f64, bool) {
        let bat = &self.battery;
        let w = bat.charge_limit_w(cell, l, time_s) + self.accessory_load_w;
        (w, cell.soc < bat.soc_max && w > 0.0)
    }

    /// The motor at shaft speed `w` rad/s.
    #[inline]
    pub(super) fn motor_speed(&self, w: f64) -> MotorSpeed {
        MotorSpeed {
            w,
            cell: self.motor.efficiency.x_axis().locate(w),
        }
    }

    /// Motor efficiency and terminal power (+ drawn) for torque `t` at speed `m` (eq. 7–9).
    #[inline]
    pub(super) fn motor_power(&self, m: MotorSpeed, t: f64) -> (f64, f64) {
        if t == 0.0 {
            // No torque, no power: the efficiency is not defined and not looked up.
            return (0.0, 0.0);
        }
        let w = m.w;
        let eff = self.motor.efficiency.eval_located(m.cell, t);
        let p_mech = t * w;
        let p = if p_mech >= 0.0 {
            p_mech / eff
        } else {
            p_mech * eff
        };
        (eff, p)
    }

    /// [`Self::motor_power`], reusing the memo when it holds the same torque (same result).
    #[inline]
    pub(super) fn motor_power_memo(&self, m: MotorSpeed, t: f64, memo: &MotorMemo) -> (f64, f64) {
        if memo.valid && memo.torque == t {
            (memo.eff, memo.power)
        } else {
            self.motor_power(m, t)
        }
    }

    /// The generator torque (≤ 0) in the gear of `pre` that delivers the gate's accessory
    /// deficit at the motor's terminals ([`Self::accessory_torque_nm`]; 0 without a deficit):
    /// the one `pre` holds when a planner's preparation worked it out.
    #[inline(always)]
    pub(super) fn accessory_generation_torque<A: SplitAsks>(
        &self,
        pre: &GearPre,
        gate: &BatteryGate,
        asks: &mut A,
    ) -> f64 {
        let need_w = gate.accessory_deficit_w;
        asks.accessory_deficit(need_w);
        // A deficit is the whole load or nothing: what a preparation works out.
        if need_w <= 0.0 {
            0.0
        } else if pre.t_acc_nm.is_nan() {
            self.accessory_torque_nm(pre.motor, pre.t_mmax)
        } else {
            pre.t_acc_nm
        }
    }

    /// The generator torque (≤ 0, at most `t_max` in magnitude) that delivers the accessories'
    /// load at the motor's terminals at speed `m`, at least all of it, so that they never take
    /// the battery below SoC_min (nor lower where it already is); 0 with the shaft standing.
    #[inline]
    pub(super) fn accessory_torque_nm(&self, m: MotorSpeed, t_max: f64) -> f64 {
        if m.w <= 0.0 || t_max <= 0.0 {
            return 0.0;
        }
        self.generator_torque_delivering(m, self.accessory_load_w, t_max)
    }

    /// [`Self::accessory_torque_nm`]'s solve, out of the common path's way.
    #[inline(never)]
    fn generator_torque_delivering(&self, m: MotorSpeed, need_w: f64, t_max: f64) -> f64 {
        // |P_elec| = |T|·w·η(w, T): a fixed point in T from the lossless torque, then scaled up
        // until the output is at least what is needed (η rises with the torque here, so a few
        // rounds settle it; the last hair keeps the SoC off the wrong side of the floor).
        let mut t = (need_w / m.w).min(t_max);
        for _ in 0..3 {
            let eff = self.motor.efficiency.eval_located(m.cell, -t);
            t = (need_w / (m.w * eff)).min(t_max);
        }
        for _ in 0..4 {
            let delivered_w = -self.motor_power(m, -t).1;
            if delivered_w >= need_w || t >= t_max {
                break;
            }
            t = (t * (need_w / delivered_w) * (1.0 + 1e-9)).min(t_max);
        }
        -t
    }

    /// Torque of at most |t| in the motor's `use_` direction (the other sign is cut to 0) whose
    /// electrical power, drawn when motoring or delivered when generating, stays within `p_max` W.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn limit_power<A: SplitAsks>(
        &self,
        use_: MotorUse,
        m: MotorSpeed,
        mut t: f64,
        p_max: f64,
        flags: &mut Clipped,
        memo: &mut MotorMemo,
        asks: &mut A,
    ) -> f64 {
        let sign = match use_ {
            MotorUse::Motoring => 1.0,
            MotorUse::Generating => -1.0,
        };
        if sign * t <= 0.0 || m.w <= 0.0 {
            return match use_ {
                MotorUse::Motoring => t.max(0.0),
                MotorUse::Generating => t.min(0.0),
            };
        }
        for k in 0..8 {
            let (eff, p) = self.motor_power(m, t);
            if k == 0 {
                match use_ {
                    MotorUse::Motoring => asks.discharge(p, p_max),
                    MotorUse::Generating => asks.charge(-p, p_max),
                }
            }
            if sign * p <= p_max {
                *memo = MotorMemo::of(t, eff, p);
                return t;
            }
            *flags |= Clipped::BATTERY_LIMIT;
            t *= (p_max / (sign * p)) * (1.0 - 1e-6);
        }
        0.0
    }
}
