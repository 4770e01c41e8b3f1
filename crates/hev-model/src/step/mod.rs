//! The segment step (thesis §5.3): (state, motor demand, segment) → (next state, fuel, diagnostics).
//!
//! Order of work, as in Fig. 17 of the thesis:
//! 1. Traction (§5.3.1): the end speed is the profile target, or free coasting up to v_max when the
//!    slope pulls harder than rolling + aero resistance and coasting is allowed.
//! 2. Feasible gears (eq. 36–38): gearbox input speed inside its window; for each, the torque split.
//! 3. Split (§5.3.3–5.3.4): the motor follows the demand (fraction of its max torque at this speed,
//!    negative = generation), the engine fills the rest; an engine share below the minimum boost
//!    torque is covered by the motor (EV) if it can. Braking is series regeneration, friction takes
//!    the rest.
//! 4. Gear (§5.3.2.2–3): the feasible gear with the best driveline efficiency, with shift inhibit.
//! 5. Battery (§5.3.5): Rint flow and Coulomb counting; the accessories draw their constant load.
//! 6. Engine stop/start: with a stop/start profile the engine stops when declutched, unless it
//!    started less than `min_on_s` ago (then it idles); a stopped engine stays off for `min_off_s`
//!    if the motor can drive alone; a start costs fuel and battery energy. Without one, the engine
//!    idles whenever declutched (the thesis).
//! 7. Dwell: a stop at the segment's end is spent standing, engine off (or idling as above),
//!    accessories on the battery.
//!
//! If the powertrain cannot deliver (or the brakes cannot absorb) the force, the end speed is
//! recomputed from the force actually delivered and the segment re-evaluated; the result says so.
//!
//! No allocation, no I/O, never panics, finite outputs for any input.
//!
//! The step is split by concern into private modules: `gear` (candidate gears and the choice
//! among them), `drive` (the torque split when the wheels need traction), `brake` (regeneration
//! and friction), `electric` (motor power and the battery's limits) and `across_soc` (one split
//! reused over many SoCs). This file holds the entry points.

mod across_soc;
mod brake;
mod drive;
mod electric;
mod gear;

use crate::dynamics::RoadForces;
use crate::step_types::*;
use crate::vehicle::Vehicle;

pub use across_soc::{ClockRestep, ServedRun, SocGates, SplitAcrossSoc, SplitOverSoc};
use gear::EvalPre;

/// Lowest mean speed at which a segment is traversed, m/s (the distance domain cannot stand still).
pub const SPEED_FLOOR_MPS: f64 = 0.5;
/// Highest speed the step accepts, m/s.
pub const SPEED_CEILING_MPS: f64 = 100.0;
/// Steepest grade the step accepts, rise/run.
pub const GRADE_LIMIT: f64 = 0.5;
/// Below this traction force magnitude the vehicle is taken to be coasting, N.
const FORCE_EPS_N: f64 = 1e-6;
/// Force residual the speed correction aims for, N.
const FORCE_TOL_N: f64 = 0.5;
/// Duration of an engine crank, s: the start energy is drawn at start_energy / this.
pub const CRANK_TIME_S: f64 = 0.5;

/// The part of a step that depends only on the entry speed and the segment: the sanitised
/// segment, the aimed end speed and, per candidate gear, shaft speeds, torque requests and
/// full-load torques. A planner that evaluates many demands (and SoCs) for the same segment and
/// entry speed prepares it once ([`Vehicle::prepare`]) and finishes each candidate with
/// [`Vehicle::step_prepared`], which gives exactly what [`Vehicle::step`] gives.
#[derive(Debug, Clone, Copy)]
pub struct PreparedSegment {
    /// The entry speed and segment as given (a state with another speed is stepped afresh).
    speed_mps: f64,
    segment: Segment,
    flags: Clipped,
    v0: f64,
    length: f64,
    /// Sanitised standstill at the segment's end, s.
    dwell: f64,
    forces: RoadForces,
    first: EvalPre,
}

impl PreparedSegment {
    /// The entry speed it was prepared for, m/s.
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// The standstill at the segment's end, s, as the step reads it (sanitised).
    pub fn dwell_s(&self) -> f64 {
        self.dwell
    }

    /// The gears the step chooses among on this segment, as a mask (bit g − 1: gear g): those
    /// whose input speed is in the window at the aimed mean speed, else first or top gear. The
    /// gear a step ends in is one of them unless the powertrain or the brakes fall short of the
    /// aimed end speed (then the gears of the corrected speed). The entering gear matters only
    /// when it is one of them (shift inhibit, thesis §5.3.2.3).
    pub fn candidate_gears(&self) -> u8 {
        self.first.candidates
    }

    /// Whether this is what [`Vehicle::prepare`] gives for `speed_mps` and `seg` on the vehicle
    /// that made it: the same inputs, bit for bit. A planner that replans over the same road
    /// keeps such a preparation, and what it learnt on it, instead of preparing it again.
    pub fn is_preparation_of(&self, speed_mps: f64, seg: &Segment) -> bool {
        self.speed_mps.to_bits() == speed_mps.to_bits()
            && segment_bits(&self.segment) == segment_bits(seg)
    }

    /// The time the segment takes at its aimed end speed, s (before any dwell): what the
    /// battery's gate of a step that reaches that speed is worked out for
    /// ([`Vehicle::fill_soc_gates`]).
    pub fn aimed_time_s(&self) -> f64 {
        self.first.time_s
    }

    /// End speed the segment aims for, m/s (the next segment's entry speed unless the powertrain
    /// or the brakes fall short).
    pub fn aimed_end_speed_mps(&self) -> f64 {
        // A stop at the end: the next segment starts standing.
        if self.dwell > 0.0 {
            0.0
        } else {
            self.first.v1
        }
    }
}

/// A segment's every field, bit for bit (the pattern names them all, so a field added to
/// [`Segment`] cannot be left out of [`PreparedSegment::is_preparation_of`]).
fn segment_bits(
    &Segment {
        length_m,
        grade,
        target_speed_mps,
        max_speed_mps,
        coast,
        dwell_s,
    }: &Segment,
) -> [u64; 6] {
    [
        length_m.to_bits(),
        grade.to_bits(),
        target_speed_mps.to_bits(),
        max_speed_mps.to_bits(),
        dwell_s.to_bits(),
        u64::from(coast),
    ]
}

/// What the engine's stop/start state allows in a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EngineRule {
    /// A declutched engine idles (no stop/start, or held on by the minimum on-time).
    idle_declutched: bool,
    /// The motor drives alone whenever it can (held off by the minimum off-time).
    prefer_ev: bool,
}

/// A step's inputs after sanitising.
#[derive(Debug, Clone, Copy)]
struct StepInputs {
    /// The prepared segment's flags and those of the inputs.
    flags: Clipped,
    demand: f64,
    soc: f64,
    /// Current gear, 1-based.
    gear: usize,
    was_on: bool,
    /// Time in the engine's current on/off state, s.
    state_s: f64,
    rule: EngineRule,
}

/// What of a step's end does not depend on the SoC (the step's engine state and start).
#[derive(Debug, Clone, Copy)]
struct EngineOutcome {
    engine_on: bool,
    started: bool,
    start_fuel_g: f64,
    start_energy_j: f64,
    /// The engine's clock at the end of the drive (before a dwell), s.
    engine_state_s: f64,
}

/// The battery's part of a drive ([`Vehicle::drive_flows`]).
struct DriveFlows {
    flow: crate::battery::BatteryFlow,
    crank: Option<crate::battery::BatteryFlow>,
    /// SoC at the end of the drive, before any dwell.
    soc: f64,
}

/// The battery's terminal power during an engine crank of `start_energy_j` J, W: the crank is
/// its own short draw of [`CRANK_TIME_S`], whatever the segment's length.
#[inline(always)]
fn crank_battery_w(start_energy_j: f64) -> f64 {
    start_energy_j / CRANK_TIME_S
}

/// The distance domain cannot stand still: the segment's mean speed is at least the floor.
#[inline]
fn floor_end_speed(v0: f64, v1: f64, flags: &mut Clipped) -> f64 {
    if v0 + v1 < 2.0 * SPEED_FLOOR_MPS {
        *flags |= Clipped::SPEED_FLOOR;
        2.0 * SPEED_FLOOR_MPS - v0
    } else {
        v1
    }
}

/// How long, s (at most `dwell_s`), the battery can carry a standing draw `flow` from `soc`
/// before it reaches SoC_min (the whole dwell when it is not discharging; 0 below SoC_min).
#[inline]
fn battery_time_to_floor(
    bat: &crate::vehicle::BatteryModel,
    soc: f64,
    flow: &crate::battery::BatteryFlow,
    dwell_s: f64,
) -> f64 {
    let i_eff = flow.effective_current_a;
    if i_eff <= 0.0 {
        return dwell_s;
    }
    ((soc - bat.soc_min) * bat.capacity_c() / i_eff).clamp(0.0, dwell_s)
}

#[inline]
fn finite_or(x: f64, fallback: f64, flags: &mut Clipped) -> f64 {
    if x.is_finite() {
        x
    } else {
        *flags |= Clipped::BAD_INPUT;
        fallback
    }
}

#[inline]
fn clamp_flag(x: f64, lo: f64, hi: f64, flags: &mut Clipped) -> f64 {
    if x < lo || x > hi {
        *flags |= Clipped::BAD_INPUT;
    }
    x.clamp(lo, hi)
}

impl Vehicle {
    /// Simulates one segment. `demand` ∈ [−1, 1] is the motor torque as a fraction of the motor's
    /// maximum torque at the current speed; negative means generation.
    pub fn step(&self, state: &VehicleState, demand: f64, seg: &Segment) -> StepOutput {
        let prep = self.prepare(state.speed_mps, seg);
        self.finish_step(&prep, state, demand)
    }

    /// [`Self::step`] with the demand-independent part done beforehand by [`Self::prepare`] for
    /// the state's entry speed (a state with another speed is stepped afresh: same result).
    /// Inlined, so that a planner reading only the next state and the fuel does not pay for the
    /// diagnostics it ignores.
    #[inline]
    pub fn step_prepared(
        &self,
        prep: &PreparedSegment,
        state: &VehicleState,
        demand: f64,
    ) -> StepOutput {
        if prep.speed_mps.to_bits() != state.speed_mps.to_bits() {
            return self.step(state, demand, &prep.segment);
        }
        self.finish_step(prep, state, demand)
    }

    /// Everything of a step that depends only on the entry speed and the segment.
    #[inline(always)]
    pub fn prepare(&self, speed_mps: f64, seg: &Segment) -> PreparedSegment {
        let mut flags = Clipped::NONE;
        let length = finite_or(seg.length_m, 1.0, &mut flags);
        let length = clamp_flag(length, 1e-3, 1e5, &mut flags);
        let grade = clamp_flag(
            finite_or(seg.grade, 0.0, &mut flags),
            -GRADE_LIMIT,
            GRADE_LIMIT,
            &mut flags,
        );
        let v0 = clamp_flag(
            finite_or(speed_mps, 0.0, &mut flags),
            0.0,
            SPEED_CEILING_MPS,
            &mut flags,
        );
        let target = clamp_flag(
            finite_or(seg.target_speed_mps, v0, &mut flags),
            0.0,
            SPEED_CEILING_MPS,
            &mut flags,
        );
        let cap = finite_or(seg.max_speed_mps, target, &mut flags).clamp(target, SPEED_CEILING_MPS);
        let dwell = clamp_flag(
            finite_or(seg.dwell_s, 0.0, &mut flags),
            0.0,
            1e5,
            &mut flags,
        );
        let forces = self.road_forces(grade);

        // 1. Desired end speed: profile target, or free coasting (capped at v_max).
        let mut v1 = target;
        if seg.coast && -forces.slope_n > forces.resistance_n(v0) {
            let coast = self.end_speed_sq(&forces, v0, 0.0, length).max(0.0).sqrt();
            if coast >= target {
                v1 = coast.min(cap);
            }
        }
        v1 = floor_end_speed(v0, v1, &mut flags);
        PreparedSegment {
            speed_mps,
            segment: *seg,
            flags,
            v0,
            length,
            dwell,
            forces,
            first: self.evaluate_pre(v0, v1, &forces, length),
        }
    }

    /// [`Self::prepare`] for a planner, which steps the segment many times: it also works out,
    /// per candidate gear, the generator torque that carries the accessories where the battery
    /// cannot (which [`Self::prepare`] leaves to the steps that need it). The same results.
    pub fn prepare_for_planning(&self, speed_mps: f64, seg: &Segment) -> PreparedSegment {
        let mut prep = self.prepare(speed_mps, seg);
        let candidates = prep.first.candidates;
        for (g, pre) in prep.first.gears.iter_mut().enumerate() {
            if candidates & (1 << g) != 0 {
                pre.t_acc_nm = self.accessory_torque_nm(pre.motor, pre.t_mmax);
            }
        }
        prep
    }

    #[inline(always)]
    fn finish_step(&self, prep: &PreparedSegment, state: &VehicleState, demand: f64) -> StepOutput {
        let inputs = self.step_inputs(prep, state, demand);
        let cell = self.battery.point(inputs.soc);
        let mut flags = inputs.flags;
        let (ev, _) = self.evaluate_corrected(prep, &inputs, &cell, &mut flags, &mut ());
        self.conclude(prep, &inputs, &cell, &ev, flags)
    }

    /// The step's inputs, sanitised (what was out of range is flagged).
    #[inline(always)]
    fn step_inputs(&self, prep: &PreparedSegment, state: &VehicleState, demand: f64) -> StepInputs {
        let mut inputs = self.step_inputs_but_soc(prep, state, demand);
        inputs.soc = self.sanitised_soc(state.soc, &mut inputs.flags);
        inputs
    }

    /// The SoC as the step reads it (what was out of range is flagged).
    #[inline(always)]
    fn sanitised_soc(&self, soc: f64, flags: &mut Clipped) -> f64 {
        clamp_flag(finite_or(soc, self.battery.soc_min, flags), 0.0, 1.0, flags)
    }

    /// [`Self::step_inputs`] but for the SoC (left NaN): all that a state's SoC does not enter.
    #[inline(always)]
    fn step_inputs_but_soc(
        &self,
        prep: &PreparedSegment,
        state: &VehicleState,
        demand: f64,
    ) -> StepInputs {
        let mut flags = prep.flags;
        let demand = clamp_flag(finite_or(demand, 0.0, &mut flags), -1.0, 1.0, &mut flags);
        let gear = (state.gear as usize).clamp(1, self.gear_count());
        if gear != state.gear as usize {
            flags |= Clipped::BAD_INPUT;
        }
        let was_on = state.engine_on;
        let state_s = finite_or(state.engine_state_s, ENGINE_STATE_CAP_S, &mut flags)
            .clamp(0.0, ENGINE_STATE_CAP_S);
        let rule = match self.engine.stop_start {
            None => EngineRule {
                idle_declutched: true,
                prefer_ev: false,
            },
            Some(ss) => EngineRule {
                idle_declutched: was_on && ss.holds(true, state_s),
                prefer_ev: !was_on && ss.holds(false, state_s),
            },
        };
        StepInputs {
            flags,
            demand,
            soc: f64::NAN,
            gear,
            was_on,
            state_s,
            rule,
        }
    }

    /// 2–4. Evaluate; if the force cannot be delivered, correct the end speed and re-evaluate
    /// (what is asked of the battery's gate told to `asks`). Also says whether it re-evaluated.
    #[inline(always)]
    fn evaluate_corrected<A: electric::SplitAsks>(
        &self,
        prep: &PreparedSegment,
        inputs: &StepInputs,
        cell: &crate::battery::CellPoint,
        flags: &mut Clipped,
        asks: &mut A,
    ) -> (gear::Eval, bool) {
        let (v0, length, forces) = (prep.v0, prep.length, prep.forces);
        let (gear, demand, rule) = (inputs.gear, inputs.demand, inputs.rule);
        let floor = |v1: f64, flags: &mut Clipped| floor_end_speed(v0, v1, flags);
        let mut ev = self.evaluate_with(&prep.first, gear, cell, demand, rule, asks);
        let mut re_evaluated = false;
        for _ in 0..4 {
            let residual = ev.required_force - ev.chosen.wheel_force;
            if residual.abs() <= FORCE_TOL_N {
                break;
            }
            *flags |= if residual > 0.0 {
                Clipped::TRACTION_LIMIT
            } else {
                Clipped::BRAKE_LIMIT
            };
            let v1_new = floor(
                self.end_speed_sq(&forces, v0, ev.chosen.wheel_force, length)
                    .max(0.0)
                    .sqrt()
                    .min(SPEED_CEILING_MPS),
                flags,
            );
            if (v1_new - ev.v1).abs() < 1e-9 {
                break;
            }
            ev = self.evaluate(v0, v1_new, gear, cell, demand, &forces, length, rule, asks);
            re_evaluated = true;
        }
        (ev, re_evaluated)
    }

    /// 5–7 and the output: engine state, start cost, battery, dwell, for the evaluated split.
    #[inline(always)]
    fn conclude(
        &self,
        prep: &PreparedSegment,
        inputs: &StepInputs,
        cell: &crate::battery::CellPoint,
        ev: &gear::Eval,
        flags: Clipped,
    ) -> StepOutput {
        let engine = self.engine_outcome(inputs, ev);
        self.conclude_with(prep, inputs.soc, cell, ev, flags, engine)
    }

    /// 6. What of the step's end does not depend on the SoC: the engine's state and its start.
    #[inline(always)]
    fn engine_outcome(&self, inputs: &StepInputs, ev: &gear::Eval) -> EngineOutcome {
        let (was_on, state_s, rule) = (inputs.was_on, inputs.state_s, inputs.rule);
        let runs = ev.chosen.engine_torque > 0.0;
        let (engine_on, started, start_fuel_g, start_energy_j) = match self.engine.stop_start {
            None => (true, false, 0.0, 0.0),
            Some(ss) => {
                let started = runs && !was_on;
                let (f, e) = if started {
                    (ss.start_fuel_g, ss.start_energy_j)
                } else {
                    (0.0, 0.0)
                };
                (runs || rule.idle_declutched, started, f, e)
            }
        };
        let engine_state_s = if engine_on == was_on {
            state_s + ev.time_s
        } else {
            ev.time_s
        };
        EngineOutcome {
            engine_on,
            started,
            start_fuel_g,
            start_energy_j,
            engine_state_s,
        }
    }

    /// The battery's flows over the drive of `ev` from SoC `soc` at `cell` (the engine's crank,
    /// of `start_energy_j`, its own short draw after it) and the SoC they leave, before any
    /// dwell: all of a step's battery part that a step without a dwell needs for its next state.
    #[inline(always)]
    fn drive_flows(
        &self,
        soc: f64,
        cell: &crate::battery::CellPoint,
        ev: &gear::Eval,
        start_energy_j: f64,
    ) -> DriveFlows {
        let bat = &self.battery;
        let flow = bat.flow_at(cell, self.drive_battery_w(ev));
        let soc = bat.next_soc(soc, &flow, ev.time_s);
        if start_energy_j > 0.0 {
            let crank = bat.flow_at(cell, crank_battery_w(start_energy_j));
            DriveFlows {
                flow,
                crank: Some(crank),
                soc: bat.next_soc(soc, &crank, CRANK_TIME_S),
            }
        } else {
            DriveFlows {
                flow,
                crank: None,
                soc,
            }
        }
    }

    /// The battery's terminal power over the drive of `ev`, W (+ discharge): the motor's and
    /// the accessories'.
    #[inline(always)]
    fn drive_battery_w(&self, ev: &gear::Eval) -> f64 {
        ev.chosen.elec_power + self.accessory_load_w
    }

    /// [`Self::conclude`] from the SoC `soc` (sanitised) with the engine's outcome known.
    #[inline(always)]
    fn conclude_with(
        &self,
        prep: &PreparedSegment,
        soc: f64,
        cell: &crate::battery::CellPoint,
        ev: &gear::Eval,
        mut flags: Clipped,
        engine: EngineOutcome,
    ) -> StepOutput {
        let bat = &self.battery;
        let (v0, length) = (prep.v0, prep.length);
        let stop_start = self.engine.stop_start;

        // 5–6. Engine state, start cost, battery.
        let g = &ev.chosen;
        let EngineOutcome {
            engine_on,
            started,
            start_fuel_g: start_fuel,
            start_energy_j: start_energy,
            engine_state_s,
        } = engine;
        let mut engine_state_s = engine_state_s;
        let aux = self.accessory_load_w;
        let DriveFlows {
            flow,
            crank,
            soc: mut next_soc,
        } = self.drive_flows(soc, cell, ev, start_energy);
        let loss_w = |f: &crate::battery::BatteryFlow| f.joule_loss_w + f.coulomb_loss_w;
        let (mut chemical_j, mut terminal_j, mut loss_j) = (
            flow.chemical_power_w * ev.time_s,
            flow.terminal_power_w * ev.time_s,
            loss_w(&flow) * ev.time_s,
        );
        if let Some(crank) = crank {
            chemical_j += crank.chemical_power_w * CRANK_TIME_S;
            terminal_j += crank.terminal_power_w * CRANK_TIME_S;
            loss_j += loss_w(&crank) * CRANK_TIME_S;
        }
        let mut fuel_g = g.fuel_rate * ev.time_s + start_fuel;
        let mut accessory_j = aux * ev.time_s;
        let mut brake_work_j = g.brake_force * length;
        flags |= ev.clipped | g.clipped;

        // 7. Dwell: standstill at the end of the segment.
        let (mut v_next, mut engine_next, mut dwell_fuel) = (ev.v1, engine_on, 0.0);
        let mut idle_charging_s = 0.0;
        if prep.dwell > 0.0 {
            let dwell = prep.dwell;
            // Whatever speed is left when the car must stand is braked away.
            brake_work_j += 0.5 * self.mass_kg * ev.v1 * ev.v1;
            v_next = 0.0;
            let idle_s = match stop_start {
                None => dwell,
                Some(ss) if engine_on => ss.idle_at_stop_s(engine_state_s, dwell),
                Some(_) => 0.0,
            };
            dwell_fuel = self.engine.idle_fuel_g_s * idle_s;
            // The battery carries the accessories while it can; once SoC_min is reached the
            // engine runs at idle speed and the motor, as a generator, carries them for the rest
            // of the stop: a hybrid charges at standstill rather than empty its battery.
            let standing = bat.flow_at(&bat.point(next_soc.clamp(0.0, 1.0)), aux);
            let on_battery_s = battery_time_to_floor(bat, next_soc, &standing, dwell);
            next_soc = bat.next_soc(next_soc, &standing, on_battery_s);
            chemical_j += standing.chemical_power_w * on_battery_s;
            terminal_j += standing.terminal_power_w * on_battery_s;
            loss_j += loss_w(&standing) * on_battery_s;
            accessory_j += aux * on_battery_s;
            let charging_s = dwell - on_battery_s;
            if charging_s > 0.0 {
                // Still idling when the battery reaches its floor (or never stopped): no start.
                let continuous = engine_on && idle_s >= on_battery_s;
                let mut generated_w = aux;
                if let (false, Some(ss)) = (continuous, stop_start) {
                    dwell_fuel += ss.start_fuel_g;
                    // The crank's energy is generated back before the car sets off.
                    generated_w += ss.start_energy_j / charging_s;
                }
                // The charging rate replaces the idle rate counted for the same time.
                let idle_overlap_s = (idle_s - on_battery_s).clamp(0.0, charging_s);
                dwell_fuel += self.idle_charge_fuel_rate_g_s(generated_w) * charging_s
                    - self.engine.idle_fuel_g_s * idle_overlap_s;
                engine_next = true;
                engine_state_s = if continuous {
                    engine_state_s + dwell
                } else {
                    charging_s
                };
                idle_charging_s = charging_s;
            } else if engine_on && idle_s < dwell {
                engine_next = false;
                engine_state_s = dwell - idle_s;
            } else {
                engine_state_s += dwell;
            }
            fuel_g += dwell_fuel;
        }
        let next_soc = next_soc.clamp(0.0, 1.0);
        let time_s = ev.time_s + prep.dwell;

        let mode = if g.motor_torque > 0.0 && g.engine_torque > 0.0 {
            Mode::Boost
        } else if g.motor_torque > 0.0 {
            Mode::Ev
        } else if g.motor_torque < 0.0 && g.engine_torque > 0.0 {
            Mode::Generation
        } else if g.engine_torque > 0.0 {
            Mode::EngineOnly
        } else if g.motor_torque < 0.0 {
            Mode::Regeneration
        } else if g.brake_force > 0.0 {
            Mode::FrictionBraking
        } else if flags.contains(Clipped::SPEED_FLOOR) {
            Mode::Idle
        } else {
            Mode::Coasting
        };

        StepOutput {
            next: VehicleState {
                speed_mps: v_next,
                soc: next_soc,
                gear: g.gear,
                engine_on: engine_next,
                engine_state_s: engine_state_s.min(ENGINE_STATE_CAP_S),
            },
            fuel_g,
            time_s,
            mode,
            diag: Diagnostics {
                acceleration_mps2: (ev.v1 * ev.v1 - v0 * v0) / (2.0 * length),
                traction_force_n: g.wheel_force,
                force_residual_n: ev.required_force - g.wheel_force,
                brake_force_n: g.brake_force,
                engine_speed_rad_s: if g.clutch == Clutch::Open {
                    if g.fuel_rate > 0.0 {
                        self.engine.idle_speed_rad_s
                    } else {
                        0.0
                    }
                } else {
                    g.engine_speed
                },
                engine_torque_nm: g.engine_torque,
                engine_fuel_rate_g_s: g.fuel_rate,
                clutch: g.clutch,
                motor_speed_rad_s: g.input_speed,
                motor_torque_nm: g.motor_torque,
                motor_efficiency: g.motor_eff,
                motor_electrical_power_w: g.elec_power,
                battery_current_a: flow.current_a,
                battery_voltage_v: flow.terminal_voltage_v,
                battery_ocv_v: flow.ocv_v,
                battery_joule_loss_w: flow.joule_loss_w,
                battery_coulomb_loss_w: flow.coulomb_loss_w,
                battery_chemical_energy_j: chemical_j,
                battery_terminal_energy_j: terminal_j,
                battery_loss_j: loss_j,
                engine_work_j: g.engine_torque * g.engine_speed * ev.time_s,
                engine_started: started,
                dwell_fuel_g: dwell_fuel,
                idle_charge_s: idle_charging_s,
                accessory_energy_j: accessory_j,
                brake_work_j,
                driveline_efficiency: g.efficiency,
                feasible_gears: ev.feasible_mask,
                shift_inhibit: ev.inhibit,
                clipped: flags,
            },
        }
    }
}
