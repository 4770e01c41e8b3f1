//! One torque split for many SoCs: a planner that steps the same segment, entry state and demand
//! from many SoCs (DP's grid) splits once and finishes each SoC with only the battery's part.
//! Likewise for engine clocks: a split that never consulted the stop/start rule serves a state
//! whose engine switched at another time ([`Vehicle::restep_for_clock`]); and for the gear a
//! state enters in: a split records the gear its choice takes from every entering gear, and
//! serves a state whose gear leads to the same choice ([`Vehicle::same_step_in_gear`]).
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

use super::electric::{DischargeGate, SplitAsks};
use super::gear::Eval;
use super::{EngineOutcome, EngineRule};
use super::{PreparedSegment, StepInputs};
use crate::battery::{CellPoint, SocPoint};
use crate::step_types::{Clipped, ShiftInhibit, StepOutput, VehicleState, ENGINE_STATE_CAP_S};
use crate::vehicle::{Vehicle, MAX_GEARS};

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

    /// Whether any question was asked of this limit.
    fn asked(&self) -> bool {
        self.passed_w > f64::NEG_INFINITY || self.clipped_at_w.is_some()
    }

    /// Whether `limit_w` answers every recorded question alike.
    fn admitted_by(&self, limit_w: f64) -> bool {
        self.passed_w <= limit_w
            && self
                .clipped_at_w
                .is_none_or(|c| c.to_bits() == limit_w.to_bits())
    }
}

/// [`Asks::accessory_deficit_bits`] of a split that never asked (a NaN's bits, which no
/// deficit has: it is ≥ 0).
const NOT_ASKED: u64 = u64::MAX;

/// The questions a split asked of the battery's gate, and the answers.
#[derive(Debug, Clone, Copy)]
struct Asks {
    discharge: LimitAsks,
    charge: LimitAsks,
    /// Whether the motor was allowed to discharge (None: not asked).
    boost: Option<bool>,
    /// Whether the motor was allowed to charge (None: not asked).
    generation: Option<bool>,
    /// The accessories' load the battery could not carry, W, as bits ([`NOT_ASKED`]: not asked):
    /// the generator's torque depends on its exact value.
    accessory_deficit_bits: u64,
    /// Whether a fuel rate depended on the minimum on-time (a declutched engine idling). Always
    /// so when the chosen gear is declutched: then the rule also decides whether the engine
    /// stops, and a split that did not ask it has the engine running.
    idle_rule: bool,
    /// Whether an EV fill depended on the minimum off-time.
    ev_rule: bool,
    /// Per entering gear index, the gear index the choice would take.
    choices: [u8; MAX_GEARS],
    /// Per entering gear index, why that choice is not the best gear.
    inhibits: [ShiftInhibit; MAX_GEARS],
}

impl Default for Asks {
    fn default() -> Self {
        Asks {
            discharge: LimitAsks::default(),
            charge: LimitAsks::default(),
            boost: None,
            generation: None,
            accessory_deficit_bits: NOT_ASKED,
            idle_rule: false,
            ev_rule: false,
            choices: [0; MAX_GEARS],
            inhibits: [ShiftInhibit::None; MAX_GEARS],
        }
    }
}

impl SplitAsks for Asks {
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
    fn accessory_deficit(&mut self, w: f64) {
        self.accessory_deficit_bits = w.to_bits();
    }
    fn idle_rule(&mut self) {
        self.idle_rule = true;
    }
    fn ev_rule(&mut self) {
        self.ev_rule = true;
    }
    fn wants_gear_choices(&self) -> bool {
        true
    }
    fn gear_choice(&mut self, current: usize, chosen: usize, inhibit: ShiftInhibit) {
        self.choices[current] = chosen as u8;
        self.inhibits[current] = inhibit;
    }
}

impl Asks {
    /// Whether the battery's gate at `cell` over `time_s` answers every recorded question as the
    /// split's own gate did. Only the sides the split asked about are looked at (a split that
    /// never asked about charging does not compute the charge limit).
    #[inline(always)]
    fn admitted_at(&self, v: &Vehicle, at: &SocPoint, time_s: f64) -> bool {
        let (cell, l) = (&at.cell, &at.limits);
        self.admitted_by_gate(
            at,
            time_s,
            || v.discharge_gate(cell, l, time_s),
            || v.charge_gate(cell, l, time_s),
        )
    }

    /// [`Self::admitted_at`] with the gate's sides given by `discharge` and `charge` (each
    /// asked only where the split asked that side): worked out here, or read from a
    /// [`SocGate`] worked out once for many splits.
    #[inline(always)]
    fn admitted_by_gate(
        &self,
        at: &SocPoint,
        time_s: f64,
        discharge: impl FnOnce() -> DischargeGate,
        charge: impl FnOnce() -> (f64, bool),
    ) -> bool {
        // The deficit is all of the accessories' load or nothing: a split that found none
        // needs the gate only where the SoC window might leave them short, one that found it
        // only above SoC_min (at or below it the window gives nothing).
        let deficit = self.accessory_deficit_bits;
        let deficit_needs_gate = match deficit {
            NOT_ASKED => false,
            0 => time_s.max(1e-9) > at.load_window_s,
            _ => at.limits.above_min_c > 0.0,
        };
        if self.boost.is_some() || self.discharge.asked() || deficit_needs_gate {
            let d = discharge();
            if !(self.boost.is_none_or(|a| a == d.boost_ok)
                && self.discharge.admitted_by(d.limit_w)
                && (deficit == NOT_ASKED || deficit == d.accessory_deficit_w.to_bits()))
            {
                return false;
            }
        }
        if self.generation.is_some() || self.charge.asked() {
            let (limit_w, gen_ok) = charge();
            if !(self.generation.is_none_or(|a| a == gen_ok) && self.charge.admitted_by(limit_w)) {
                return false;
            }
        }
        true
    }

    /// These questions made ready to put to many gates worked out beforehand
    /// ([`GateTest::admits`]).
    #[inline(always)]
    fn gate_test(&self) -> GateTest {
        let deficit = self.accessory_deficit_bits;
        // The gate's bit for an answer asked, and the bit the answer needs.
        let answer = |asked: Option<bool>, bit: u8| match asked {
            None => (0, 0),
            Some(true) => (bit, bit),
            Some(false) => (bit, 0),
        };
        let (boost_mask, boost_want) = answer(self.boost, GATE_BOOST_OK);
        let (gen_mask, gen_want) = answer(self.generation, GATE_GEN_OK);
        GateTest {
            discharge_where: if self.boost.is_some() || self.discharge.asked() {
                GATE_ANY
            } else {
                match deficit {
                    NOT_ASKED => 0,
                    0 => GATE_WINDOW_SHORT,
                    _ => GATE_ABOVE_MIN,
                }
            },
            boost_mask,
            boost_want,
            discharge: LimitTest::of(&self.discharge),
            deficit_any: deficit == NOT_ASKED,
            deficit_bits: deficit,
            charge_asked: self.generation.is_some() || self.charge.asked(),
            gen_mask,
            gen_want,
            charge: LimitTest::of(&self.charge),
        }
    }

    /// Whether `rule` answers every rule question as `made_with` did.
    fn rule_admitted(&self, made_with: EngineRule, rule: EngineRule) -> bool {
        (!self.idle_rule || made_with.idle_declutched == rule.idle_declutched)
            && (!self.ev_rule || made_with.prefer_ev == rule.prefer_ev)
    }
}

/// A split's questions of the battery's gate ([`Asks`]), with what depends on the split alone
/// decided once, for a run of points whose gates were worked out beforehand ([`SocGate`]).
#[derive(Debug, Clone, Copy)]
struct GateTest {
    /// Where the discharge side is looked at: the [`SocGate::kind`] bits of the points
    /// (everywhere where boost or a discharge limit was asked; where the point's load window
    /// is shorter than the segment where no deficit was found; above SoC_min where the whole
    /// accessory load was one).
    discharge_where: u8,
    /// The gate's boost bit where boost was asked, and the bit the answer needs.
    boost_mask: u8,
    boost_want: u8,
    discharge: LimitTest,
    /// No deficit was asked, else its bits.
    deficit_any: bool,
    deficit_bits: u64,
    /// The charge side is looked at (generation or a charge limit was asked).
    charge_asked: bool,
    /// The gate's generation bit where generation was asked, and the bit the answer needs.
    gen_mask: u8,
    gen_want: u8,
    charge: LimitTest,
}

/// [`LimitAsks`] as [`GateTest::admits`] puts it: the same answers.
#[derive(Debug, Clone, Copy)]
struct LimitTest {
    passed_w: f64,
    clipped: bool,
    clipped_at_bits: u64,
}

impl LimitTest {
    fn of(asks: &LimitAsks) -> Self {
        LimitTest {
            passed_w: asks.passed_w,
            clipped: asks.clipped_at_w.is_some(),
            clipped_at_bits: asks.clipped_at_w.map_or(0, f64::to_bits),
        }
    }

    /// [`LimitAsks::admitted_by`].
    #[inline(always)]
    fn admitted_by(&self, limit_w: f64) -> bool {
        self.passed_w <= limit_w && (!self.clipped || self.clipped_at_bits == limit_w.to_bits())
    }
}

impl GateTest {
    /// [`Asks::admitted_at`] at a point with `gate`, its gate over the split's time: the same
    /// answer.
    #[inline(always)]
    fn admits(&self, gate: &SocGate) -> bool {
        let k = gate.kind;
        if self.discharge_where & k != 0
            && !(k & self.boost_mask == self.boost_want
                && self.discharge.admitted_by(gate.discharge_w)
                && (self.deficit_any || self.deficit_bits == gate.deficit_bits))
        {
            return false;
        }
        !self.charge_asked
            || (k & self.gen_mask == self.gen_want && self.charge.admitted_by(gate.charge_w))
    }
}

/// The battery's gate at one SoC point over one segment's time, both sides: what every split
/// reused at that point asks of it (one of [`SocGates`]).
#[derive(Debug, Clone, Copy)]
struct SocGate {
    /// What the motor may draw, W ([`DischargeGate::limit_w`]).
    discharge_w: f64,
    /// [`DischargeGate::accessory_deficit_w`], as bits.
    deficit_bits: u64,
    /// What the motor may feed in, W.
    charge_w: f64,
    /// [`GATE_ANY`], with [`GATE_WINDOW_SHORT`] where the point's load window is shorter than
    /// the segment and [`GATE_ABOVE_MIN`] where it lies above SoC_min (where a split that found
    /// no deficit, or the whole load as one, looks at the discharge side,
    /// [`Asks::admitted_by_gate`]), [`GATE_SOC_IN_RANGE`], and the gate's answers
    /// [`GATE_BOOST_OK`] and [`GATE_GEN_OK`].
    kind: u8,
}

/// SoC points with the battery's gate at each over one segment's time
/// ([`Vehicle::fill_soc_gates`]). A planner that reuses many splits at the same points over
/// the same segment (DP's grid: every demand and mode of a stage) works the gates out once
/// ([`SplitOverSoc::step_served_gated`]); the points are held with them, so that a gate is
/// never put to another point than its own.
#[derive(Debug, Clone, Default)]
pub struct SocGates {
    /// The segment's time the gates were made for, as bits.
    time_bits: u64,
    points: Vec<SocPoint>,
    gates: Vec<SocGate>,
}

/// [`SocGate::kind`]'s bits.
const GATE_ANY: u8 = 1;
const GATE_WINDOW_SHORT: u8 = 2;
const GATE_ABOVE_MIN: u8 = 4;
/// The point's SoC lies in [0, 1]: its own sanitised SoC (a step from outside sets a flag, so
/// no split serves it).
const GATE_SOC_IN_RANGE: u8 = 8;
/// The motor may discharge, may charge.
const GATE_BOOST_OK: u8 = 16;
const GATE_GEN_OK: u8 = 32;

impl Vehicle {
    /// Makes `gates` the battery's gates at `points` over a segment of `time_s` s (a prepared
    /// segment's [`PreparedSegment::aimed_time_s`]), for this vehicle's splits; its memory is
    /// reused.
    pub fn fill_soc_gates(&self, gates: &mut SocGates, points: &[SocPoint], time_s: f64) {
        gates.time_bits = time_s.to_bits();
        gates.points.clear();
        gates.points.extend_from_slice(points);
        gates.gates.clear();
        gates
            .gates
            .extend(points.iter().map(|p| self.soc_gate(p, time_s)));
    }

    /// The battery's gate at `at` over a segment of `time_s` s.
    #[inline]
    fn soc_gate(&self, at: &SocPoint, time_s: f64) -> SocGate {
        let (cell, l) = (&at.cell, &at.limits);
        let window_short = time_s.max(1e-9) > at.load_window_s;
        let above_min = l.above_min_c > 0.0;
        let d = self.discharge_gate(cell, l, time_s);
        let (charge_w, gen_ok) = self.charge_gate(cell, l, time_s);
        let bit = |on: bool, bit: u8| if on { bit } else { 0 };
        SocGate {
            discharge_w: d.limit_w,
            deficit_bits: d.accessory_deficit_w.to_bits(),
            charge_w,
            kind: GATE_ANY
                | bit(window_short, GATE_WINDOW_SHORT)
                | bit(above_min, GATE_ABOVE_MIN)
                | bit(d.boost_ok, GATE_BOOST_OK)
                | bit(gen_ok, GATE_GEN_OK)
                | bit((0.0..=1.0).contains(&cell.soc), GATE_SOC_IN_RANGE),
        }
    }
}

/// A split made at one state, with what it asked of the battery.
#[derive(Debug, Clone, Copy)]
struct Made {
    gear: u8,
    /// The stop/start rule it was made under (the engine's state enters the split only so).
    rule: EngineRule,
    /// False: serves no other SoC (the end speed was corrected).
    reusable: bool,
    ev: Eval,
    /// Flags the end-speed check added.
    eval_flags: Clipped,
    asks: Asks,
}

/// One demand's torque split on one prepared segment, made at the first SoC stepped and reused
/// for every later SoC it serves ([`Vehicle::step_with_split`]); the entry speed and gear must
/// match for a reuse, and the stop/start rule where the split consulted it.
#[derive(Debug, Clone, Copy)]
pub struct SplitAcrossSoc {
    demand: f64,
    made: Option<Made>,
    /// The last state's sanitised inputs but for the SoC, and what of the state they came from
    /// (gear, engine on, clock bits): the states a split steps differ mostly in SoC alone.
    inputs: Option<((u8, bool, u64), StepInputs)>,
    /// How many times the split was made ([`Self::splits_made`]).
    splits_made: u32,
}

impl SplitAcrossSoc {
    /// A split of `demand` (the motor demand as in [`Vehicle::step`]), made at the first step.
    pub fn new(demand: f64) -> Self {
        SplitAcrossSoc {
            demand,
            made: None,
            inputs: None,
            splits_made: 0,
        }
    }

    /// How many times the split was made so far (once at the first step, again at every SoC it
    /// did not serve). An answer about the split ([`Vehicle::same_step_in_gear`],
    /// [`Vehicle::clock_restep`]) holds for every SoC it serves: a caller that steps many SoCs
    /// keeps the answer until this count changes.
    pub fn splits_made(&self) -> u32 {
        self.splits_made
    }

    /// What of `state` its inputs but for the SoC depend on (the entry speed is the prepared
    /// segment's).
    fn key(state: &VehicleState) -> (u8, bool, u64) {
        (state.gear, state.engine_on, state.engine_state_s.to_bits())
    }

    /// `state`'s inputs on `prep` but for the SoC: remembered from the last state when it
    /// differed only in SoC, else sanitised afresh and remembered.
    #[inline]
    fn inputs_but_soc(
        &mut self,
        v: &Vehicle,
        prep: &PreparedSegment,
        state: &VehicleState,
    ) -> StepInputs {
        let key = Self::key(state);
        match self.inputs {
            Some((k, inputs)) if k == key => inputs,
            _ => {
                let inputs = v.step_inputs_but_soc(prep, state, self.demand);
                self.inputs = Some((key, inputs));
                inputs
            }
        }
    }

    /// Whether the split made so far serves `state` (sanitised as `inputs`, its battery at
    /// `at`).
    #[cfg(test)]
    fn serves(
        &self,
        v: &Vehicle,
        state: &VehicleState,
        inputs: &StepInputs,
        at: &SocPoint,
    ) -> bool {
        self.may_serve(state, inputs) && self.admitted_at(v, at)
    }

    /// Whether the battery's gate at `at` answers the split made so far as its own did.
    #[inline(always)]
    fn admitted_at(&self, v: &Vehicle, at: &SocPoint) -> bool {
        self.made
            .as_ref()
            .is_some_and(|m| m.asks.admitted_at(v, at, m.ev.time_s))
    }

    /// [`Self::serves`] but for the battery's gate: what does not depend on the SoC.
    #[inline(always)]
    fn may_serve(&self, state: &VehicleState, inputs: &StepInputs) -> bool {
        self.made.as_ref().is_some_and(|m| {
            m.reusable && state.gear == m.gear && m.asks.rule_admitted(m.rule, inputs.rule)
        })
    }
}

/// What the steps of a run of SoCs that one split served share
/// ([`SplitOverSoc::step_served`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServedRun {
    /// How many points were stepped.
    pub count: usize,
    /// The next state of each, but for its SoC (this one is the first point's).
    pub next: VehicleState,
    /// Fuel of each step, g.
    pub fuel_g: f64,
}

/// How a state's step follows from another's that differs only in the engine's clock
/// ([`Vehicle::clock_restep`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockRestep {
    /// Whether the state's engine was on when it entered.
    was_on: bool,
    /// Its clock at the end when the engine stays as it was, s.
    engine_state_s: f64,
}

impl ClockRestep {
    /// The state's next state, from the base step's: kept in its state, the engine counts on
    /// from its own clock; switched, from zero (as the base's).
    #[inline]
    pub fn next(&self, base_next: &VehicleState) -> VehicleState {
        let mut next = *base_next;
        if next.engine_on == self.was_on {
            next.engine_state_s = self.engine_state_s;
        }
        next
    }
}

/// [`Vehicle::step_with_split_next`] of one state at one SoC after another
/// ([`Vehicle::split_over`]), exactly: the inputs but for the SoC are sanitised once, and per
/// split made whether it may serve the state at all (its gear and stop/start rule) is asked once;
/// the battery's gate is asked at each SoC.
pub struct SplitOverSoc<'a> {
    vehicle: &'a Vehicle,
    prep: &'a PreparedSegment,
    split: &'a mut SplitAcrossSoc,
    state: VehicleState,
    /// None: the state's entry speed is not the preparation's (every SoC is stepped afresh).
    but_soc: Option<StepInputs>,
    /// Whether the split made so far may serve the state but for the battery's gate.
    may_serve: Option<bool>,
    /// The engine's outcome under the split made so far.
    engine: Option<EngineOutcome>,
}

impl SplitOverSoc<'_> {
    /// The state at `p`'s SoC stepped (`p`: [`crate::vehicle::BatteryModel::soc_point`] of
    /// it): its next state and fuel, g, as [`Vehicle::step_with_split_next`] gives them.
    #[inline(always)]
    pub fn step(&mut self, p: &SocPoint) -> (VehicleState, f64) {
        self.next_at(p.cell.soc, Some(p))
    }

    /// The next state and fuel, g, of the state at SoC `soc`; `at` is the battery's point at
    /// that SoC if the caller has it (a point of another SoC, or None, is looked up afresh).
    #[inline(always)]
    fn next_at(&mut self, soc: f64, at: Option<&SocPoint>) -> (VehicleState, f64) {
        // Apart from the prepared step's output, so that, inlined, none of its diagnostics is
        // computed (a result slot shared with the fresh step's whole output would keep them).
        let Some(but_soc) = self.but_soc else {
            let o = self.fresh_at(soc);
            return (o.next, o.fuel_g);
        };
        let o = self.prepared_at(but_soc, soc, at);
        (o.next, o.fuel_g)
    }

    /// [`Self::next_at`]'s whole output.
    #[inline(always)]
    fn output_at(&mut self, soc: f64, at: Option<&SocPoint>) -> StepOutput {
        match self.but_soc {
            Some(but_soc) => self.prepared_at(but_soc, soc, at),
            None => self.fresh_at(soc),
        }
    }

    /// The state at SoC `soc` stepped afresh (its entry speed is not the preparation's).
    fn fresh_at(&self, soc: f64) -> StepOutput {
        let s = VehicleState { soc, ..self.state };
        self.vehicle.step(&s, self.split.demand, &self.prep.segment)
    }

    /// [`Self::step`] where `base`, the split of a state that is this one but for the gear it
    /// enters in (`base_state`, its SoC aside), served that state at `p`: where the split made
    /// so far does not serve this state at `p`, the split made anew is `base`'s gear
    /// evaluations chosen from this state's gear, with only the gear chosen evaluated again
    /// (else, or where `base` does not serve there, made in full). Exactly [`Self::step`]'s
    /// result either way.
    #[inline(always)]
    pub fn step_beside(
        &mut self,
        p: &SocPoint,
        base: &SplitAcrossSoc,
        base_state: &VehicleState,
    ) -> (VehicleState, f64) {
        let Some(but_soc) = self.but_soc else {
            let o = self.fresh_at(p.cell.soc);
            return (o.next, o.fuel_g);
        };
        let o = self.prepared_beside(but_soc, p.cell.soc, Some(p), Some((base, base_state)));
        (o.next, o.fuel_g)
    }

    /// The state at SoC `soc` stepped on the preparation, its inputs but for the SoC `but_soc`.
    #[inline(always)]
    fn prepared_at(&mut self, but_soc: StepInputs, soc: f64, at: Option<&SocPoint>) -> StepOutput {
        self.prepared_beside(but_soc, soc, at, None)
    }

    /// [`Self::prepared_at`], a split made anew taken from `beside`'s where it can
    /// ([`Self::step_beside`]).
    #[inline(always)]
    fn prepared_beside(
        &mut self,
        but_soc: StepInputs,
        soc: f64,
        at: Option<&SocPoint>,
        beside: Option<(&SplitAcrossSoc, &VehicleState)>,
    ) -> StepOutput {
        let v = self.vehicle;
        let raw_soc = soc;
        let s = || VehicleState { soc, ..self.state };
        let mut flags = but_soc.flags;
        let soc = v.sanitised_soc(soc, &mut flags);
        let own;
        let at = match at {
            Some(p) if p.cell.soc.to_bits() == soc.to_bits() => p,
            _ => {
                // Used once: the gate is cheaper than the point's own load window, and the
                // vehicle-wide one cheaper still.
                own = v.soc_point_once(soc);
                &own
            }
        };
        let split = &mut *self.split;
        let may = *self
            .may_serve
            .get_or_insert_with(|| split.may_serve(&self.state, &but_soc));
        if !(may && split.admitted_at(v, at)) {
            let inputs = StepInputs {
                soc,
                flags,
                ..but_soc
            };
            let state = s();
            let made = beside
                .filter(|(base, _)| base.demand.to_bits() == split.demand.to_bits())
                .and_then(|(base, base_state)| {
                    let base_state = VehicleState {
                        soc: raw_soc,
                        ..*base_state
                    };
                    v.split_beside(self.prep, base, &base_state, &state, &inputs, at)
                });
            split.made =
                Some(made.unwrap_or_else(|| v.split_at(self.prep, &state, &inputs, &at.cell)));
            split.splits_made = split.splits_made.wrapping_add(1);
            self.may_serve = None;
            self.engine = None;
        }
        let m = split.made.as_ref().expect("made above");
        let engine = *self
            .engine
            .get_or_insert_with(|| v.engine_outcome(&but_soc, &m.ev));
        v.conclude_with(
            self.prep,
            soc,
            &at.cell,
            &m.ev,
            flags | m.eval_flags,
            engine,
        )
    }

    /// [`Self::step`] of the leading points of `points` (at most `socs.len()` of them) that
    /// the split made so far serves, with their next SoCs written to `socs`: every other
    /// output of those steps is the same, given once. None where no split serves the first
    /// point, or where the steps are not all alike but for the SoC (a segment that ends in a
    /// stop, whose dwell depends on the SoC; a state whose entry speed is not the
    /// preparation's): step that point with [`Self::step`], which makes the split anew.
    ///
    /// Each SoC is exactly what [`Self::step`] gives: the same split, engine outcome and
    /// battery arithmetic, in a loop that does nothing else, so that consecutive points' long
    /// divisions overlap instead of waiting on the rest of a step.
    #[inline(always)]
    pub fn step_served(&mut self, points: &[SocPoint], socs: &mut [f64]) -> Option<ServedRun> {
        self.step_served_with(points, None, socs)
    }

    /// [`Self::step_served`] of `gates`' points from `from` on, with their gates worked out
    /// beforehand ([`Vehicle::fill_soc_gates`], for the preparation's
    /// [`PreparedSegment::aimed_time_s`]): exactly the same run, without working the gate out
    /// at each point. Gates made for another time than the split's are not read (each point's
    /// gate is worked out afresh); the gates must come from this vehicle.
    #[inline(always)]
    pub fn step_served_gated(
        &mut self,
        gates: &SocGates,
        from: usize,
        socs: &mut [f64],
    ) -> Option<ServedRun> {
        self.step_served_with(&gates.points[from..], Some((gates, from)), socs)
    }

    #[inline(always)]
    fn step_served_with(
        &mut self,
        points: &[SocPoint],
        gates: Option<(&SocGates, usize)>,
        socs: &mut [f64],
    ) -> Option<ServedRun> {
        let v = self.vehicle;
        let but_soc = self.but_soc?;
        if self.prep.dwell > 0.0 {
            return None;
        }
        let split = &*self.split;
        let m = split.made.as_ref()?;
        if !*self
            .may_serve
            .get_or_insert_with(|| split.may_serve(&self.state, &but_soc))
        {
            return None;
        }
        let points = &points[..points.len().min(socs.len())];
        // A SoC inside [0, 1] is its own sanitised SoC and sets no flag.
        let time_s = m.ev.time_s;
        let in_window = |p: &SocPoint| (0.0..=1.0).contains(&p.cell.soc);
        let count = match gates {
            Some((gates, from)) if gates.time_bits == time_s.to_bits() => {
                let test = m.asks.gate_test();
                gates.gates[from..][..points.len()]
                    .iter()
                    .take_while(|g| g.kind & GATE_SOC_IN_RANGE != 0 && test.admits(g))
                    .count()
            }
            _ => points
                .iter()
                .take_while(|p| in_window(p) && m.asks.admitted_at(v, p, time_s))
                .count(),
        };
        if count == 0 {
            return None;
        }
        let engine = *self
            .engine
            .get_or_insert_with(|| v.engine_outcome(&but_soc, &m.ev));
        // What [`Vehicle::drive_flows`] gives each point, point by point.
        let (served, socs_out) = (&points[..count], &mut socs[..count]);
        for (soc, p) in socs_out.iter_mut().zip(served) {
            *soc = p.cell.soc;
        }
        let bat = &v.battery;
        bat.next_socs_at(served, v.drive_battery_w(&m.ev), m.ev.time_s, socs_out);
        if engine.start_energy_j > 0.0 {
            let crank_w = super::crank_battery_w(engine.start_energy_j);
            bat.next_socs_at(served, crank_w, super::CRANK_TIME_S, socs_out);
        }
        for soc in socs_out.iter_mut() {
            *soc = soc.clamp(0.0, 1.0);
        }
        let g = &m.ev.chosen;
        Some(ServedRun {
            count,
            next: VehicleState {
                speed_mps: m.ev.v1,
                soc: socs[0],
                gear: g.gear,
                engine_on: engine.engine_on,
                engine_state_s: engine.engine_state_s.min(ENGINE_STATE_CAP_S),
            },
            fuel_g: g.fuel_rate * m.ev.time_s + engine.start_fuel_g,
        })
    }

    /// The split as it stepped the last SoC.
    pub fn split(&self) -> &SplitAcrossSoc {
        self.split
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
        self.split_over(prep, split, state)
            .output_at(state.soc, None)
    }

    /// [`Self::step_with_split`]'s next state and fuel, g, with the battery at `state`'s SoC
    /// looked up beforehand (`at`: [`crate::vehicle::BatteryModel::soc_point`] of that SoC; a
    /// point of another SoC, or None, is looked up afresh): what a planner stepping the same SoCs
    /// over and over (DP's grid) reads. Only these two outputs, so that, inlined, none of the
    /// diagnostics is computed.
    #[inline(always)]
    pub fn step_with_split_next(
        &self,
        prep: &PreparedSegment,
        split: &mut SplitAcrossSoc,
        state: &VehicleState,
        at: Option<&SocPoint>,
    ) -> (VehicleState, f64) {
        self.split_over(prep, split, state).next_at(state.soc, at)
    }

    /// A stepper of `state` with `split` on `prep` at one SoC after another
    /// ([`SplitOverSoc::step`]; a state with another entry speed than `prep`'s is stepped
    /// afresh): what does not depend on the SoC is worked out once.
    #[inline(always)]
    pub fn split_over<'a>(
        &'a self,
        prep: &'a PreparedSegment,
        split: &'a mut SplitAcrossSoc,
        state: &VehicleState,
    ) -> SplitOverSoc<'a> {
        let but_soc = (prep.speed_mps.to_bits() == state.speed_mps.to_bits())
            .then(|| split.inputs_but_soc(self, prep, state));
        SplitOverSoc {
            vehicle: self,
            prep,
            split,
            state: *state,
            but_soc,
            may_serve: None,
            engine: None,
        }
    }

    /// The step of `state` given `base_state`'s on `prep`, which `split` made or reused last
    /// ([`Self::step_with_split`]) and which ended in `base_next`, where `state` differs from
    /// `base_state` only in the engine's clock. When the split did not consult the stop/start
    /// rule where the two clocks' rules differ, and the segment ends without a stop (whose
    /// idling the clock sets), `state`'s step is the base step but for the clock it leaves:
    /// this gives that step's next state, exactly, and every other output is the base step's.
    /// Otherwise None (step it).
    pub fn restep_for_clock(
        &self,
        prep: &PreparedSegment,
        split: &SplitAcrossSoc,
        base_state: &VehicleState,
        base_next: &VehicleState,
        state: &VehicleState,
    ) -> Option<VehicleState> {
        self.clock_restep(prep, split, base_state, state)
            .map(|r| r.next(base_next))
    }

    /// [`Self::restep_for_clock`]'s decision before the base step's next state is known: None
    /// where `state` must be stepped itself, else how its next state follows from the base
    /// step's ([`ClockRestep::next`]). It depends on the SoC only through its being `state`'s
    /// and `base_state`'s alike: for two states at another common SoC that the same split made
    /// serves ([`SplitAcrossSoc::splits_made`] unchanged) it is the same.
    pub fn clock_restep(
        &self,
        prep: &PreparedSegment,
        split: &SplitAcrossSoc,
        base_state: &VehicleState,
        state: &VehicleState,
    ) -> Option<ClockRestep> {
        let m = split.made.as_ref()?;
        if prep.dwell > 0.0
            || !m.reusable
            || state.gear != base_state.gear
            || !entered_alike(prep, base_state, state)
        {
            return None;
        }
        // The SoCs are the same: so are their flags, and the rest is compared without them.
        let inputs = self.step_inputs_but_soc(prep, state, split.demand);
        let base_flags = match split.inputs {
            Some((k, base)) if k == SplitAcrossSoc::key(base_state) => base.flags,
            _ => {
                self.step_inputs_but_soc(prep, base_state, split.demand)
                    .flags
            }
        };
        if inputs.flags != base_flags || !m.asks.rule_admitted(m.rule, inputs.rule) {
            return None;
        }
        Some(ClockRestep {
            was_on: inputs.was_on,
            engine_state_s: (inputs.state_s + m.ev.time_s).min(ENGINE_STATE_CAP_S),
        })
    }

    /// Whether `state`'s step on `prep` is `base_state`'s, which `split` made or reused last
    /// ([`Self::step_with_split`]), where `state` differs from `base_state` only in the gear it
    /// enters in: so when the split's gear choice from `state`'s gear is the one it made from
    /// `base_state`'s and the end speed was not corrected. Then every output but the
    /// shift-inhibit diagnostic is the base step's, exactly (the entering gear enters the step
    /// only through that choice).
    pub fn same_step_in_gear(
        &self,
        prep: &PreparedSegment,
        split: &SplitAcrossSoc,
        base_state: &VehicleState,
        state: &VehicleState,
    ) -> bool {
        let Some(m) = split.made.as_ref() else {
            return false;
        };
        let index = |g: u8| usize::from(g) - 1;
        self.made_beside(prep, m, base_state, state)
            && m.asks.choices[index(base_state.gear)] == m.asks.choices[index(state.gear)]
    }

    /// Whether `m`, a split made or reused for `base_state` on `prep` and not at a corrected
    /// end speed, was made from the inputs of `state` but for the gear it enters in: both
    /// states alike but for it (both gears in range, entered at the preparation's speed).
    fn made_beside(
        &self,
        prep: &PreparedSegment,
        m: &Made,
        base_state: &VehicleState,
        state: &VehicleState,
    ) -> bool {
        let in_range = |g: u8| (1..=self.gear_count()).contains(&usize::from(g));
        m.reusable
            && m.gear == base_state.gear
            && in_range(base_state.gear)
            && in_range(state.gear)
            && state.engine_state_s.to_bits() == base_state.engine_state_s.to_bits()
            && entered_alike(prep, base_state, state)
    }

    /// The split of `state` (its sanitised `inputs`, its battery at `at`) on `prep`, taken from
    /// `base`'s, made or reused for `base_state`, which is `state` but for the gear it enters
    /// in: the gears' evaluations do not depend on the entering gear, and `base` recorded the
    /// choice every entering gear leads to, so only the gear chosen is evaluated. Exactly
    /// [`Self::split_at`]'s split. None where `base` does not serve `base_state` at `at`, was
    /// made at a corrected end speed, or the gear chosen falls short of the force (the end
    /// speed would be corrected): make the split in full then.
    fn split_beside(
        &self,
        prep: &PreparedSegment,
        base: &SplitAcrossSoc,
        base_state: &VehicleState,
        state: &VehicleState,
        inputs: &StepInputs,
        at: &SocPoint,
    ) -> Option<Made> {
        let m = base.made.as_ref()?;
        // Gears in range: the two states' inputs are then alike but for the gear.
        let alike = self.made_beside(prep, m, base_state, state)
            && m.rule == inputs.rule
            && m.asks.admitted_at(self, at, m.ev.time_s);
        if !alike {
            return None;
        }
        let pre = &prep.first;
        let current = inputs.gear - 1;
        let g = usize::from(m.asks.choices[current]);
        let gate = self.battery_gate(&at.cell, pre.time_s);
        let gear = pre.gears.get(g)?;
        let chosen = self.eval_gear(pre, g, gear, inputs.demand, &gate, inputs.rule, &mut ());
        // As the correction of the end speed asks first ([`Self::evaluate_corrected`]; a NaN
        // residual is not delivered).
        let delivered = (pre.required_force - chosen.wheel_force).abs() <= super::FORCE_TOL_N;
        if !delivered {
            return None;
        }
        Some(Made {
            gear: state.gear,
            rule: inputs.rule,
            reusable: true,
            ev: Eval {
                chosen,
                inhibit: m.asks.inhibits[current],
                ..m.ev
            },
            eval_flags: Clipped::NONE,
            asks: m.asks,
        })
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
            rule: inputs.rule,
            reusable: !re_evaluated,
            ev,
            eval_flags,
            asks,
        }
    }
}

/// Both states enter `prep` alike as far as a reused split's step looks at them beside the
/// gear and the engine's clock: the same engine state, speed and SoC, bit for bit, at the
/// speed `prep` was made for.
fn entered_alike(prep: &PreparedSegment, base_state: &VehicleState, state: &VehicleState) -> bool {
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
    state.engine_on == base_state.engine_on
        && same(state.speed_mps, base_state.speed_mps)
        && same(state.soc, base_state.soc)
        && same(prep.speed_mps, state.speed_mps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operating_points::{reference_points, OperatingPoint};
    use crate::step_types::Segment;

    /// The reference operating points, each also at a walking pace of 1.5 m/s (the battery's
    /// gates over a long segment; the pace, if any, beside): what the SoC tests step from.
    fn paced_reference_points() -> Vec<(OperatingPoint, Option<f64>)> {
        reference_points()
            .into_iter()
            .flat_map(|p| {
                [None, Some(1.5)].map(|pace_mps: Option<f64>| {
                    let state = VehicleState {
                        speed_mps: pace_mps.unwrap_or(p.state.speed_mps),
                        ..p.state
                    };
                    let segment = Segment {
                        target_speed_mps: pace_mps.unwrap_or(p.segment.target_speed_mps),
                        ..p.segment
                    };
                    (
                        OperatingPoint {
                            state,
                            segment,
                            ..p
                        },
                        pace_mps,
                    )
                })
            })
            .collect()
    }

    /// A split taken from another entering gear's is the split made in full, field for field,
    /// and stepping beside a base split gives each state's plain step: at every reference point
    /// and a launch, over demands, entering gears, engine states and the SoC range (SoC_min and
    /// SoC_max included, where the gate's answers change). Most derivations succeed (the test
    /// fails if the shortcut is never taken).
    #[test]
    fn a_split_taken_from_another_gears_is_the_split_made_in_full() {
        let v = Vehicle::ioniq().unwrap();
        let launch = Segment {
            length_m: 50.0,
            grade: 0.03,
            target_speed_mps: 8.0,
            max_speed_mps: 25.0,
            coast: false,
            dwell_s: 0.0,
        };
        let mut cases: Vec<(VehicleState, Segment)> = reference_points()
            .iter()
            .map(|p| (p.state, p.segment))
            .collect();
        cases.push((VehicleState::new(3.0, 0.6, 1), launch));
        let n = v.gear_count() as u8;
        let (mut taken, mut tried) = (0, 0);
        for (state, segment) in cases {
            let prep = v.prepare(state.speed_mps, &segment);
            for demand in [-1.0, -0.3, 0.0, 0.4, 1.0] {
                for (engine_on, engine_state_s) in [(true, 100.0), (false, 100.0), (true, 0.5)] {
                    let at = |soc: f64, gear: u8| VehicleState {
                        soc,
                        gear,
                        engine_on,
                        engine_state_s,
                        ..state
                    };
                    for base_gear in 1..=n {
                        let mut base = SplitAcrossSoc::new(demand);
                        for k in 0..=24 {
                            let soc = k as f64 / 24.0;
                            let point = v.soc_point(soc);
                            let base_state = at(soc, base_gear);
                            v.step_with_split(&prep, &mut base, &base_state);
                            for own_gear in (1..=n).filter(|&g| g != base_gear) {
                                let own = at(soc, own_gear);
                                let inputs = v.step_inputs(&prep, &own, demand);
                                let made = v.split_at(&prep, &own, &inputs, &point.cell);
                                tried += 1;
                                if let Some(beside) =
                                    v.split_beside(&prep, &base, &base_state, &own, &inputs, &point)
                                {
                                    taken += 1;
                                    assert_eq!(
                                        format!("{beside:?}"),
                                        format!("{made:?}"),
                                        "demand {demand} gears {base_gear} -> {own_gear} SoC {soc}"
                                    );
                                }
                                let plain = v.step(&own, demand, &segment);
                                let mut split = SplitAcrossSoc::new(demand);
                                let mut over = v.split_over(&prep, &mut split, &own);
                                assert_eq!(
                                    over.step_beside(&point, &base, &base_state),
                                    (plain.next, plain.fuel_g),
                                    "demand {demand} gears {base_gear} -> {own_gear} SoC {soc}"
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(taken * 2 > tried, "taken {taken} of {tried}");
    }

    /// The reuse is real: one split made at SoC 60 % serves the whole inside of the SoC window
    /// at every reference point, and boosting at SoC_min (the gate says no) is not served.
    #[test]
    fn a_split_serves_the_window_and_not_its_edge() {
        let v = Vehicle::ioniq().unwrap();
        let (soc_min, soc_max) = (v.battery().soc_min, v.battery().soc_max);
        for p in reference_points() {
            let prep = v.prepare(p.state.speed_mps, &p.segment);
            let mut split = SplitAcrossSoc::new(p.demand);
            v.step_with_split(&prep, &mut split, &p.state);
            for k in 1..20 {
                let soc = soc_min + (soc_max - soc_min) * k as f64 / 20.0;
                let at = VehicleState { soc, ..p.state };
                let inputs = v.step_inputs(&prep, &at, p.demand);
                assert!(
                    split.serves(&v, &at, &inputs, &v.soc_point(soc)),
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
        let inputs = v.step_inputs(&prep, &at, climb.demand);
        assert!(!split.serves(&v, &at, &inputs, &v.soc_point(soc_min)));
    }

    /// Stepping one state over many SoCs gives each SoC's plain step: across the whole SoC
    /// range (splits made anew past SoC_min and SoC_max), at every reference point and demand,
    /// with the engine on and off, and for a state whose entry speed is not the preparation's.
    #[test]
    fn a_state_stepped_over_many_socs_is_stepped_as_alone() {
        let v = Vehicle::ioniq().unwrap();
        let mut remade = 0;
        for p in reference_points() {
            let prep = v.prepare(p.state.speed_mps, &p.segment);
            for demand in [-1.0, -0.3, 0.0, 0.5, 1.0] {
                for (on, speed) in [(true, 0.0), (false, 0.0), (true, 1.0)] {
                    let state = VehicleState {
                        engine_on: on,
                        speed_mps: p.state.speed_mps + speed,
                        ..p.state
                    };
                    let points: Vec<SocPoint> =
                        (0..=60).map(|k| v.soc_point(k as f64 / 60.0)).collect();
                    let mut split = SplitAcrossSoc::new(demand);
                    let mut over = v.split_over(&prep, &mut split, &state);
                    for pt in &points {
                        let at = VehicleState {
                            soc: pt.cell.soc,
                            ..state
                        };
                        let plain = v.step(&at, demand, &p.segment);
                        assert_eq!(
                            over.step(pt),
                            (plain.next, plain.fuel_g),
                            "{} demand {demand} on {on} SoC {}",
                            p.name,
                            pt.cell.soc
                        );
                    }
                    remade += split.splits_made().saturating_sub(1);
                }
            }
        }
        assert!(remade > 0, "no split was made anew");
    }

    /// A point used once takes its load window from one bound for every SoC: never longer than
    /// the point's own window (so a split that found no deficit skips the gate only where the
    /// gate finds none: checked at the window's end and inside it), and long enough that every
    /// segment of up to 100 s at 5 %-points above SoC_min or more skips it, on both shipped
    /// vehicles and another SoC window.
    #[test]
    fn a_point_used_once_skips_the_gate_only_where_the_battery_carries_the_accessories() {
        let real = Vehicle::ioniq().unwrap();
        let narrow = real.with_soc_window(0.5, 0.8).unwrap();
        for v in [real, narrow, Vehicle::ioniq_thesis().unwrap()] {
            let soc_min = v.battery.soc_min;
            let near_floor = (0..=48).map(|k| soc_min + 10f64.powf(-12.0 + k as f64 / 4.0));
            let across = (0..=1000).map(|k| k as f64 / 1000.0);
            for soc in near_floor.chain(across) {
                let (once, own) = (v.soc_point_once(soc), v.soc_point(soc));
                assert!(
                    once.load_window_s <= own.load_window_s,
                    "{}: SoC {soc}: {} s > the point's own {} s",
                    v.name(),
                    once.load_window_s,
                    own.load_window_s
                );
                let w = once.load_window_s;
                for t in [w, 0.5 * w, w.min(1e-3)].into_iter().filter(|&t| t > 0.0) {
                    let d = v.discharge_gate(&once.cell, &once.limits, t);
                    assert_eq!(d.accessory_deficit_w, 0.0, "{}: SoC {soc}, {t} s", v.name());
                }
                if soc >= soc_min + 0.05 {
                    assert!(w >= 100.0, "{}: SoC {soc}: window {w} s", v.name());
                }
            }
        }
    }

    /// Where the SoC window alone decides whether the battery carries the accessories (a thin
    /// band above SoC_min, wider on slow segments), a split that found no deficit serves only
    /// the points that have none: stepped over SoCs log-spaced from 1e-12 to 1e-2 above and below
    /// SoC_min and from 1e-12 to 1e-1 of the band's width either side of its edge, every point
    /// as alone, at every reference point and demand, also on a segment driven at walking pace.
    #[test]
    fn a_split_crosses_the_band_where_the_accessories_start_to_need_the_motor() {
        let v = Vehicle::ioniq().unwrap();
        let soc_min = v.battery.soc_min;
        let offsets: Vec<f64> = (0..=40)
            .map(|k| 10f64.powf(-12.0 + k as f64 / 4.0))
            .collect();
        let around = |at: f64, width: f64| -> Vec<f64> {
            offsets
                .iter()
                .filter(|&&d| d <= 0.1)
                .flat_map(|d| [at + d * width, at - d * width])
                .collect()
        };
        let mut with_deficit = 0;
        for (p, pace_mps) in paced_reference_points() {
            let (state, segment) = (p.state, p.segment);
            let prep = v.prepare(state.speed_mps, &segment);
            for demand in [-1.0, -0.3, 0.0, 0.5, 1.0] {
                let short = |soc: f64| {
                    let at = VehicleState { soc, ..state };
                    let o = v.step(&at, demand, &segment);
                    o.diag.clipped.contains(Clipped::ACCESSORY_GENERATION)
                };
                // The band's edge, by bisection, where the step has one.
                let mut socs: Vec<f64> = around(soc_min, 1.0);
                let (mut lo, mut hi) = (soc_min, soc_min + 0.05);
                if short(lo) && !short(hi) {
                    for _ in 0..80 {
                        let m = 0.5 * (lo + hi);
                        if short(m) {
                            lo = m;
                        } else {
                            hi = m;
                        }
                    }
                    socs.extend(around(hi, hi - soc_min));
                }
                socs.sort_by(|a, b| b.total_cmp(a));
                let down: Vec<SocPoint> = socs.iter().map(|&s| v.soc_point(s)).collect();
                let up: Vec<SocPoint> = down.iter().rev().copied().collect();
                // Both ways: a split made without a deficit meets points with one, and one
                // made with it meets points without.
                for points in [&down, &up] {
                    let mut split = SplitAcrossSoc::new(demand);
                    let mut over = v.split_over(&prep, &mut split, &state);
                    for pt in points {
                        let stepped = over.step(pt);
                        let at = VehicleState {
                            soc: pt.cell.soc,
                            ..state
                        };
                        let plain = v.step(&at, demand, &segment);
                        if plain.diag.clipped.contains(Clipped::ACCESSORY_GENERATION) {
                            with_deficit += 1;
                        }
                        assert_eq!(
                            stepped,
                            (plain.next, plain.fuel_g),
                            "{} pace {pace_mps:?} demand {demand} SoC_min + {:e}",
                            p.name,
                            pt.cell.soc - soc_min
                        );
                    }
                }
            }
        }
        assert!(with_deficit > 0, "no point had an accessory deficit");
    }

    /// A split's gate questions, put to gates worked out beforehand ([`GateTest::admits`]),
    /// answer as the gate worked out at the point does ([`Asks::admitted_at`]): for splits made
    /// at every reference point and demand, engine on and off, walking pace too, at SoCs across
    /// the window (and outside it) and close either side of SoC_min, where the accessories'
    /// deficit appears, each put to every one of those points.
    #[test]
    fn the_gate_test_answers_as_the_gate_at_the_point() {
        let v = Vehicle::ioniq().unwrap();
        let soc_min = v.battery.soc_min;
        let mut socs: Vec<f64> = (-3..=63).map(|k| k as f64 / 60.0).collect();
        socs.extend((0..=40).flat_map(|k| {
            let d = 10f64.powf(-12.0 + k as f64 / 4.0);
            [soc_min + d, soc_min - d]
        }));
        let points: Vec<SocPoint> = socs.iter().map(|&s| v.soc_point(s)).collect();
        let (mut admitted, mut refused) = (0usize, 0usize);
        let mut kinds = [0usize; 3];
        for (p, pace_mps) in paced_reference_points() {
            let (state, segment) = (p.state, p.segment);
            let prep = v.prepare(state.speed_mps, &segment);
            for demand in [-1.0, -0.3, 0.0, 0.5, 1.0] {
                for engine_on in [true, false] {
                    let state = VehicleState { engine_on, ..state };
                    for made_at in points.iter().step_by(3) {
                        let mut split = SplitAcrossSoc::new(demand);
                        v.split_over(&prep, &mut split, &state).step(made_at);
                        let Some(m) = split.made.as_ref() else {
                            continue;
                        };
                        let time_s = m.ev.time_s;
                        let test = m.asks.gate_test();
                        match test.discharge_where {
                            GATE_ANY => kinds[0] += 1,
                            GATE_WINDOW_SHORT => kinds[1] += 1,
                            GATE_ABOVE_MIN => kinds[2] += 1,
                            _ => {}
                        }
                        let mut gates = SocGates::default();
                        v.fill_soc_gates(&mut gates, &points, time_s);
                        for (q, g) in points.iter().zip(&gates.gates) {
                            let expect = m.asks.admitted_at(&v, q, time_s);
                            assert_eq!(
                                test.admits(g),
                                expect,
                                "{} pace {pace_mps:?} demand {demand} engine {engine_on} \
                                     made at SoC {} put to SoC {}",
                                p.name,
                                made_at.cell.soc,
                                q.cell.soc
                            );
                            if expect {
                                admitted += 1;
                            } else {
                                refused += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(
            admitted > 1000 && refused > 1000,
            "{admitted} admitted, {refused} refused"
        );
        // Splits that ask the discharge side everywhere, where the load window is short (no
        // deficit found) and above SoC_min (the whole load a deficit).
        assert!(kinds.iter().all(|&k| k > 0), "{kinds:?}");
    }

    /// The points a split serves, stepped as a run, are stepped as alone: at every reference
    /// point and demand, with the engine on and off, after a stop-start crank, for a state
    /// whose entry speed is not the preparation's (never a run) and on a segment that ends in a
    /// stop (never a run: the dwell depends on the SoC), across SoCs that cross the window's
    /// edges and fall outside [0, 1]. The same runs with the battery's gates worked out
    /// beforehand ([`SplitOverSoc::step_served_gated`]), and with gates made for another
    /// segment time (not used: worked out afresh).
    #[test]
    fn a_run_of_served_socs_is_stepped_as_alone() {
        let v = Vehicle::ioniq().unwrap();
        let points: Vec<SocPoint> = (-3..=63).map(|k| v.soc_point(k as f64 / 60.0)).collect();
        let counts: Vec<(usize, usize, usize)> = ["none", "own", "other time"]
            .into_iter()
            .map(|gates| served_runs_checked(&v, &points, gates))
            .collect();
        assert!(
            counts.iter().all(|c| *c == counts[0]),
            "gates change the runs: {counts:?}"
        );
        let (in_runs, runs, cranked) = counts[0];
        // Most of the points that may be (no stop, the preparation's speed: 4 020) are stepped
        // in runs, and the runs are long.
        assert!(
            in_runs > 3_000 && in_runs > 10 * runs,
            "{in_runs} points in {runs} runs"
        );
        assert!(cranked > 0, "no run started the engine");
    }

    /// [`a_run_of_served_socs_is_stepped_as_alone`] with `gates` ("none", the preparation's
    /// "own", made for an "other time"): points in runs, runs, runs that cranked the engine.
    fn served_runs_checked(v: &Vehicle, points: &[SocPoint], gates: &str) -> (usize, usize, usize) {
        let (mut in_runs, mut runs, mut cranked) = (0, 0, 0);
        for p in reference_points() {
            for dwell_s in [0.0, 20.0] {
                let segment = Segment {
                    dwell_s,
                    ..p.segment
                };
                let prep = v.prepare(p.state.speed_mps, &segment);
                let time_s = prep.aimed_time_s();
                let mut gated = SocGates::default();
                match gates {
                    "none" => {}
                    "own" => v.fill_soc_gates(&mut gated, points, time_s),
                    _ => v.fill_soc_gates(&mut gated, points, 2.0 * time_s),
                }
                for demand in [-1.0, -0.3, 0.0, 0.5, 1.0] {
                    for (on, clock, speed) in [
                        (true, ENGINE_STATE_CAP_S, 0.0),
                        (false, ENGINE_STATE_CAP_S, 0.0),
                        (false, 0.3, 0.0),
                        (true, ENGINE_STATE_CAP_S, 1.0),
                    ] {
                        let state = VehicleState {
                            engine_on: on,
                            engine_state_s: clock,
                            speed_mps: p.state.speed_mps + speed,
                            ..p.state
                        };
                        let mut split = SplitAcrossSoc::new(demand);
                        let mut over = v.split_over(&prep, &mut split, &state);
                        let mut socs = vec![f64::NAN; points.len()];
                        let mut j = 0;
                        while j < points.len() {
                            let run = if gated.points.is_empty() {
                                over.step_served(&points[j..], &mut socs)
                            } else {
                                over.step_served_gated(&gated, j, &mut socs)
                            };
                            let stepped: Vec<(VehicleState, f64)> = match run {
                                Some(run) => {
                                    assert!(dwell_s == 0.0 && speed == 0.0, "{}", p.name);
                                    runs += 1;
                                    in_runs += run.count;
                                    socs[..run.count]
                                        .iter()
                                        .map(|&soc| (VehicleState { soc, ..run.next }, run.fuel_g))
                                        .collect()
                                }
                                None => vec![over.step(&points[j])],
                            };
                            for (k, got) in stepped.iter().enumerate() {
                                let at = VehicleState {
                                    soc: points[j + k].cell.soc,
                                    ..state
                                };
                                let plain = v.step(&at, demand, &segment);
                                if stepped.len() > 1 && plain.diag.engine_started {
                                    cranked += 1;
                                }
                                assert_eq!(
                                    *got,
                                    (plain.next, plain.fuel_g),
                                    "{} dwell {dwell_s} demand {demand} on {on} clock {clock} SoC {}",
                                    p.name,
                                    at.soc
                                );
                            }
                            j += stepped.len();
                        }
                    }
                }
            }
        }
        (in_runs, runs, cranked)
    }

    /// A settled engine's split serves a recent one's clock exactly where the rule was not
    /// asked: at every reference point and demand, the restep is the plain step, it happens
    /// with the engine driving, and it is refused where a just-started engine must idle.
    #[test]
    fn a_split_serves_another_clock_where_the_rule_was_not_asked() {
        let v = Vehicle::ioniq().unwrap();
        let (mut served, mut refused) = (0, 0);
        for p in reference_points() {
            let prep = v.prepare(p.state.speed_mps, &p.segment);
            for demand in [-1.0, -0.4, 0.0, 0.4, 1.0] {
                for on in [false, true] {
                    let settled = VehicleState {
                        engine_on: on,
                        engine_state_s: ENGINE_STATE_CAP_S,
                        ..p.state
                    };
                    let recent = VehicleState {
                        engine_state_s: 0.7,
                        ..settled
                    };
                    let mut split = SplitAcrossSoc::new(demand);
                    let base = v.step_with_split(&prep, &mut split, &settled);
                    let plain = v.step(&recent, demand, &p.segment);
                    match v.restep_for_clock(&prep, &split, &settled, &base.next, &recent) {
                        Some(next) => {
                            let o = StepOutput { next, ..base };
                            assert_eq!(o, plain, "{} demand {demand} on {on}", p.name);
                            served += 1;
                        }
                        None => refused += 1,
                    }
                }
            }
        }
        assert!(
            served > 0 && refused > 0,
            "served {served}, refused {refused}"
        );
    }
}
