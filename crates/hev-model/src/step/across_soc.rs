//! One torque split for many SoCs: a planner that steps the same segment, entry state and demand
//! from many SoCs (DP's grid) splits once and finishes each SoC with only the battery's part.
//!
//! SoC enters the split only through the battery's gate: whether the motor may discharge or
//! charge and the power limits its power is checked against. A split records every question it
//! asked of the gate and the answer; at another SoC whose gate gives the same answers, every
//! branch and every number of the split is the same as a fresh step's, so
//! [`Vehicle::step_with_split`] gives exactly what [`Vehicle::step`] gives. Where the answers
//! would differ (across SoC_min or SoC_max, at a binding power limit), where a limit clipped the
//! motor and the limit differs (the clipped torque depends on its exact value; a limit set by the
//! pack's power rating is the same at every SoC), or where the split had to correct the end speed
//! (its gate then depends on the corrected time), the SoC is split afresh, and that split serves
//! the SoCs after it.

use super::electric::{BatteryAsks, BatteryGate};
use super::gear::Eval;
use super::{PreparedSegment, StepInputs};
use crate::battery::CellPoint;
use crate::step_types::{Clipped, StepOutput, VehicleState};
use crate::vehicle::Vehicle;

/// What a split asked of one of the battery's power limits.
#[derive(Debug, Clone, Copy)]
struct LimitAsks {
    /// Largest power that passed the limit, W (−∞: none asked).
    passed_w: f64,
    /// The limit's value when a power failed it (the torque then depends on it exactly).
    clipped_at_w: Option<f64>,
}

impl Default for LimitAsks {
    fn default() -> Self {
        LimitAsks {
            passed_w: f64::NEG_INFINITY,
            clipped_at_w: None,
        }
    }
}

impl LimitAsks {
    fn ask(&mut self, w: f64, limit_w: f64) {
        if w <= limit_w {
            self.passed_w = self.passed_w.max(w);
        } else {
            self.clipped_at_w = Some(limit_w);
        }
    }

    /// Whether `limit_w` answers every recorded question alike.
    fn admitted_by(&self, limit_w: f64) -> bool {
        self.passed_w <= limit_w
            && self
                .clipped_at_w
                .is_none_or(|c| c.to_bits() == limit_w.to_bits())
    }
}

/// The questions a split asked of the battery's gate, and the answers.
#[derive(Debug, Clone, Copy, Default)]
struct Asks {
    discharge: LimitAsks,
    charge: LimitAsks,
    /// Whether the motor was allowed to discharge (None: not asked).
    boost: Option<bool>,
    /// Whether the motor was allowed to charge (None: not asked).
    generation: Option<bool>,
}

impl BatteryAsks for Asks {
    fn discharge(&mut self, w: f64, limit_w: f64) {
        self.discharge.ask(w, limit_w);
    }
    fn charge(&mut self, w: f64, limit_w: f64) {
        self.charge.ask(w, limit_w);
    }
    fn boost(&mut self, allowed: bool) {
        self.boost = Some(allowed);
    }
    fn generation(&mut self, allowed: bool) {
        self.generation = Some(allowed);
    }
}

impl Asks {
    /// Whether `gate` answers every recorded question as the split's own gate did.
    fn admitted_by(&self, gate: &BatteryGate) -> bool {
        self.boost.is_none_or(|a| a == gate.boost_ok)
            && self.generation.is_none_or(|a| a == gate.gen_ok)
            && self.discharge.admitted_by(gate.limits.discharge_w)
            && self.charge.admitted_by(gate.limits.charge_w)
    }
}

/// A split made at one state, with what it asked of the battery.
#[derive(Debug, Clone, Copy)]
struct Made {
    gear: u8,
    engine_on: bool,
    engine_state_bits: u64,
    /// False: serves no other SoC (the end speed was corrected).
    reusable: bool,
    ev: Eval,
    /// Flags the end-speed check added.
    eval_flags: Clipped,
    asks: Asks,
}

/// One demand's torque split on one prepared segment, made at the first SoC stepped and reused
/// for every later SoC it serves ([`Vehicle::step_with_split`]); the other state components
/// (entry speed, gear, engine on/off and its clock) must match for a reuse.
#[derive(Debug, Clone, Copy)]
pub struct SplitAcrossSoc {
    demand: f64,
    made: Option<Made>,
}

impl SplitAcrossSoc {
    /// A split of `demand` (the motor demand as in [`Vehicle::step`]), made at the first step.
    pub fn new(demand: f64) -> Self {
        SplitAcrossSoc { demand, made: None }
    }

    /// Whether the split made so far serves `state` at `gate`.
    fn serves(&self, state: &VehicleState, gate: impl FnOnce(f64) -> BatteryGate) -> bool {
        match &self.made {
            Some(m) => {
                m.reusable
                    && state.gear == m.gear
                    && state.engine_on == m.engine_on
                    && state.engine_state_s.to_bits() == m.engine_state_bits
                    && m.asks.admitted_by(&gate(m.ev.time_s))
            }
            None => false,
        }
    }
}

impl Vehicle {
    /// [`Self::step`] of `state` with `split`'s demand on `prep` (prepared for `state`'s entry
    /// speed; another speed is stepped afresh): the split is reused when it serves `state`,
    /// else made anew there. Exactly [`Self::step`]'s result either way.
    #[inline]
    pub fn step_with_split(
        &self,
        prep: &PreparedSegment,
        split: &mut SplitAcrossSoc,
        state: &VehicleState,
    ) -> StepOutput {
        if prep.speed_mps.to_bits() != state.speed_mps.to_bits() {
            return self.step(state, split.demand, &prep.segment);
        }
        let inputs = self.step_inputs(prep, state, split.demand);
        let cell = self.battery.point(inputs.soc);
        if !split.serves(state, |time_s| self.battery_gate(&cell, time_s)) {
            split.made = Some(self.split_at(prep, state, &inputs, &cell));
        }
        let m = split.made.as_ref().expect("made above");
        self.conclude(prep, &inputs, &cell, &m.ev, inputs.flags | m.eval_flags)
    }

    /// The split of `state` (its sanitised `inputs`, its battery `cell`) on `prep`.
    fn split_at(
        &self,
        prep: &PreparedSegment,
        state: &VehicleState,
        inputs: &StepInputs,
        cell: &CellPoint,
    ) -> Made {
        let mut eval_flags = Clipped::NONE;
        let mut asks = Asks::default();
        let (ev, re_evaluated) =
            self.evaluate_corrected(prep, inputs, cell, &mut eval_flags, &mut asks);
        Made {
            gear: state.gear,
            engine_on: state.engine_on,
            engine_state_bits: state.engine_state_s.to_bits(),
            reusable: !re_evaluated,
            ev,
            eval_flags,
            asks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operating_points::reference_points;

    /// The reuse is real: one split made at SoC 60 % serves the whole inside of the SoC window
    /// at every reference point, and boosting at SoC_min (the gate says no) is not served.
    #[test]
    fn a_split_serves_the_window_and_not_its_edge() {
        let v = Vehicle::ioniq().unwrap();
        let (soc_min, soc_max) = (v.battery().soc_min, v.battery().soc_max);
        let gate = |soc: f64, time_s| v.battery_gate(&v.battery.point(soc), time_s);
        for p in reference_points() {
            let prep = v.prepare(p.state.speed_mps, &p.segment);
            let mut split = SplitAcrossSoc::new(p.demand);
            v.step_with_split(&prep, &mut split, &p.state);
            for k in 1..20 {
                let soc = soc_min + (soc_max - soc_min) * k as f64 / 20.0;
                let at = VehicleState { soc, ..p.state };
                assert!(
                    split.serves(&at, |t| gate(soc, t)),
                    "{} at SoC {soc}",
                    p.name
                );
            }
        }
        let climb = reference_points()[1];
        let prep = v.prepare(climb.state.speed_mps, &climb.segment);
        let mut split = SplitAcrossSoc::new(climb.demand);
        v.step_with_split(&prep, &mut split, &climb.state);
        let at = VehicleState {
            soc: soc_min,
            ..climb.state
        };
        assert!(!split.serves(&at, |t| gate(soc_min, t)));
    }
}
