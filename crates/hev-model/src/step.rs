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

use crate::battery::{CellPoint, PowerLimits};
use crate::dynamics::RoadForces;
use crate::step_types::*;
use crate::vehicle::{Vehicle, MAX_GEARS};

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

#[derive(Debug, Clone, Copy, Default)]
struct GearEval {
    gear: u8,
    feasible: bool,
    input_speed: f64,
    engine_speed: f64,
    engine_torque: f64,
    clutch: Clutch,
    fuel_rate: f64,
    motor_torque: f64,
    motor_eff: f64,
    /// Battery terminal power for the motor, W (+ discharge).
    elec_power: f64,
    /// Force delivered at the wheels, N.
    wheel_force: f64,
    brake_force: f64,
    efficiency: f64,
    clipped: Clipped,
}

/// Per-gear quantities of a split that do not depend on SoC or demand.
#[derive(Debug, Clone, Copy, Default)]
struct GearPre {
    /// Gearbox input (motor) speed, rad/s.
    w_in: f64,
    /// Torque the wheels ask at the gearbox input (drive, eq. 30) or the generator shaft
    /// (brake, eq. 32), N·m.
    t_req: f64,
    /// Motor full-load torque at `w_in`, N·m.
    t_mmax: f64,
    /// Engine full-load torque at the engine speed (0 above its top speed), N·m.
    t_wot: f64,
}

/// What [`Vehicle::evaluate`] knows before SoC, current gear and demand.
#[derive(Debug, Clone, Copy)]
struct EvalPre {
    v1: f64,
    v_mean: f64,
    time_s: f64,
    required_force: f64,
    candidates: u8,
    clipped: Clipped,
    gears: [GearPre; MAX_GEARS],
}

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

/// What the engine's stop/start state allows in a segment.
#[derive(Debug, Clone, Copy)]
struct EngineRule {
    /// A declutched engine idles (no stop/start, or held on by the minimum on-time).
    idle_declutched: bool,
    /// The motor drives alone whenever it can (held off by the minimum off-time).
    prefer_ev: bool,
}

#[derive(Debug, Clone, Copy)]
struct Eval {
    v1: f64,
    time_s: f64,
    required_force: f64,
    chosen: GearEval,
    feasible_mask: u8,
    inhibit: ShiftInhibit,
    clipped: Clipped,
}

/// Which way the motor's torque is meant to act.
#[derive(Debug, Clone, Copy)]
enum MotorUse {
    Motoring,
    Generating,
}

/// The last motor operating point whose efficiency was looked up, so that the final power of a
/// split does not repeat the lookup its power limit already made.
#[derive(Debug, Clone, Copy, Default)]
struct MotorMemo {
    torque: f64,
    eff: f64,
    power: f64,
    valid: bool,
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

    fn finish_step(&self, prep: &PreparedSegment, state: &VehicleState, demand: f64) -> StepOutput {
        let mut flags = prep.flags;
        let bat = &self.battery;
        let (v0, length, forces) = (prep.v0, prep.length, prep.forces);
        let demand = clamp_flag(finite_or(demand, 0.0, &mut flags), -1.0, 1.0, &mut flags);
        let soc = clamp_flag(
            finite_or(state.soc, bat.soc_min, &mut flags),
            0.0,
            1.0,
            &mut flags,
        );
        let gear = (state.gear as usize).clamp(1, self.gear_count());
        if gear != state.gear as usize {
            flags |= Clipped::BAD_INPUT;
        }
        let cell = bat.point(soc);
        let floor = |v1: f64, flags: &mut Clipped| floor_end_speed(v0, v1, flags);
        let stop_start = self.engine.stop_start;
        let was_on = state.engine_on;
        let state_s = finite_or(state.engine_state_s, ENGINE_STATE_CAP_S, &mut flags)
            .clamp(0.0, ENGINE_STATE_CAP_S);
        let rule = match stop_start {
            None => EngineRule {
                idle_declutched: true,
                prefer_ev: false,
            },
            Some(ss) => EngineRule {
                idle_declutched: was_on && state_s < ss.min_on_s,
                prefer_ev: !was_on && state_s < ss.min_off_s,
            },
        };

        // 2–4. Evaluate; if the force cannot be delivered, correct the end speed and re-evaluate.
        let mut ev = self.evaluate_with(&prep.first, gear, &cell, demand, rule);
        for _ in 0..4 {
            let residual = ev.required_force - ev.chosen.wheel_force;
            if residual.abs() <= FORCE_TOL_N {
                break;
            }
            flags |= if residual > 0.0 {
                Clipped::TRACTION_LIMIT
            } else {
                Clipped::BRAKE_LIMIT
            };
            let v1_new = floor(
                self.end_speed_sq(&forces, v0, ev.chosen.wheel_force, length)
                    .max(0.0)
                    .sqrt()
                    .min(SPEED_CEILING_MPS),
                &mut flags,
            );
            if (v1_new - ev.v1).abs() < 1e-9 {
                break;
            }
            ev = self.evaluate(v0, v1_new, gear, &cell, demand, &forces, length, rule);
        }

        // 5–6. Engine state, start cost, battery.
        let g = &ev.chosen;
        let runs = g.engine_torque > 0.0;
        let (engine_on, started, start_fuel, start_energy) = match stop_start {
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
        let mut engine_state_s = if engine_on == was_on {
            state_s + ev.time_s
        } else {
            ev.time_s
        };
        let aux = self.accessory_load_w;
        let flow = bat.flow_at(&cell, g.elec_power + aux);
        let mut next_soc = bat.next_soc(soc, &flow, ev.time_s);
        let loss_w = |f: &crate::battery::BatteryFlow| f.joule_loss_w + f.coulomb_loss_w;
        let (mut chemical_j, mut terminal_j, mut loss_j) = (
            flow.chemical_power_w * ev.time_s,
            flow.terminal_power_w * ev.time_s,
            loss_w(&flow) * ev.time_s,
        );
        if start_energy > 0.0 {
            // The crank is its own short draw, whatever the segment's length.
            let crank = bat.flow_at(&cell, start_energy / CRANK_TIME_S);
            next_soc = bat.next_soc(next_soc, &crank, CRANK_TIME_S);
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
        if prep.dwell > 0.0 {
            let dwell = prep.dwell;
            // Whatever speed is left when the car must stand is braked away.
            brake_work_j += 0.5 * self.mass_kg * ev.v1 * ev.v1;
            v_next = 0.0;
            let idle_s = match stop_start {
                None => dwell,
                Some(ss) if engine_on => (ss.min_on_s - engine_state_s).clamp(0.0, dwell),
                Some(_) => 0.0,
            };
            dwell_fuel = self.engine.idle_fuel_g_s * idle_s;
            if engine_on && idle_s < dwell {
                engine_next = false;
                engine_state_s = dwell - idle_s;
            } else {
                engine_state_s += dwell;
            }
            let standing = bat.flow_at(&bat.point(next_soc.clamp(0.0, 1.0)), aux);
            next_soc = bat.next_soc(next_soc, &standing, dwell);
            chemical_j += standing.chemical_power_w * dwell;
            terminal_j += standing.terminal_power_w * dwell;
            loss_j += loss_w(&standing) * dwell;
            accessory_j += aux * dwell;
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
                accessory_energy_j: accessory_j,
                brake_work_j,
                driveline_efficiency: g.efficiency,
                feasible_gears: ev.feasible_mask,
                shift_inhibit: ev.inhibit,
                clipped: flags,
            },
        }
    }

    /// Evaluates all candidate gears for a given end speed and picks one.
    #[allow(clippy::too_many_arguments)]
    fn evaluate(
        &self,
        v0: f64,
        v1: f64,
        current_gear: usize,
        cell: &CellPoint,
        demand: f64,
        forces: &RoadForces,
        length: f64,
        rule: EngineRule,
    ) -> Eval {
        let pre = self.evaluate_pre(v0, v1, forces, length);
        self.evaluate_with(&pre, current_gear, cell, demand, rule)
    }

    /// The SoC- and demand-independent part of [`Self::evaluate`].
    #[inline(always)]
    fn evaluate_pre(&self, v0: f64, v1: f64, forces: &RoadForces, length: f64) -> EvalPre {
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

    /// Finishes [`Self::evaluate`] for a SoC, current gear and demand.
    fn evaluate_with(
        &self,
        pre: &EvalPre,
        current_gear: usize,
        cell: &CellPoint,
        demand: f64,
        rule: EngineRule,
    ) -> Eval {
        let soc = cell.soc;
        // The accessories come first: the motor gets what the battery can give beyond them.
        let mut limits = self.battery.limits(cell, pre.time_s);
        limits.discharge_w = (limits.discharge_w - self.accessory_load_w).max(0.0);
        limits.charge_w += self.accessory_load_w;
        let n = self.gear_count();
        let candidates = pre.candidates;
        let required = pre.required_force;
        let mut evals = [GearEval::default(); MAX_GEARS];
        let mut feasible = 0u8;
        for (g, (eval, gear)) in evals.iter_mut().zip(&pre.gears).enumerate().take(n) {
            if candidates & (1 << g) == 0 {
                continue;
            }
            *eval = if required > 0.0 {
                self.eval_drive(g, gear, pre.v_mean, demand, soc, &limits, rule)
            } else {
                self.eval_brake(g, gear, required, pre.v_mean, soc, &limits, rule)
            };
            if eval.feasible {
                feasible |= 1 << g;
            }
        }
        let (chosen, inhibit) = self.choose_gear(
            &evals[..n],
            candidates,
            feasible,
            current_gear,
            required > 0.0,
        );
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

    /// Best feasible gear with shift inhibit; if none is feasible, the candidate delivering most.
    fn choose_gear(
        &self,
        evals: &[GearEval],
        candidates: u8,
        feasible: u8,
        current_gear: usize,
        driving: bool,
    ) -> (usize, ShiftInhibit) {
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
            return (best, ShiftInhibit::None);
        }
        let mut opt = usize::MAX;
        for g in (0..n).filter(|g| feasible & (1 << g) != 0) {
            if opt == usize::MAX || evals[g].efficiency > evals[opt].efficiency {
                opt = g;
            }
        }
        let cur = current_gear - 1;
        if cur == opt || feasible & (1 << cur) == 0 {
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
    fn gear_pre_drive(&self, g: usize, w_in: f64, force: f64) -> GearPre {
        let eng = &self.engine;
        // Eq. 30: torque at the gearbox input.
        let t_req = force * self.wheel_radius_m / (self.overall[g] * self.driveline_eta[g]);
        let w_e = self.engine_speed_rad_s(w_in);
        GearPre {
            w_in,
            t_req,
            t_mmax: self.motor.max_torque.eval(w_in).max(0.0),
            t_wot: if w_e <= eng.max_speed_rad_s {
                eng.max_torque.eval(w_e).max(0.0)
            } else {
                0.0
            },
        }
    }

    /// Engine speed at gearbox input speed `w_in`: locked to it in the gear window, else the
    /// clutch slips at the launch speed, rad/s.
    #[inline]
    fn engine_speed_rad_s(&self, w_in: f64) -> f64 {
        if w_in >= self.input_speed_min_rad_s {
            w_in
        } else {
            self.engine.launch_speed_rad_s.max(w_in)
        }
    }

    /// Generator-shaft torque request and motor full-load torque in gear index `g` for a
    /// traction `force` ≤ 0 N.
    #[inline]
    fn gear_pre_brake(&self, g: usize, w_in: f64, force: f64) -> GearPre {
        // Eq. 32: braking torque available at the generator shaft.
        GearPre {
            w_in,
            t_req: force * self.wheel_radius_m * self.driveline_eta[g] / self.overall[g],
            t_mmax: self.motor.max_torque.eval(w_in).max(0.0),
            ..GearPre::default()
        }
    }

    /// Torque split in gear index `g` (0-based) when the wheels need positive traction.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn eval_drive(
        &self,
        g: usize,
        pre: &GearPre,
        v_mean: f64,
        demand: f64,
        soc: f64,
        limits: &PowerLimits,
        rule: EngineRule,
    ) -> GearEval {
        let eng = &self.engine;
        let bat = &self.battery;
        let ratio = self.overall[g];
        let eta = self.driveline_eta[g];
        let (w_in, t_req, t_mmax, t_wot) = (pre.w_in, pre.t_req, pre.t_mmax, pre.t_wot);
        let locked = w_in >= self.input_speed_min_rad_s;
        let w_e = self.engine_speed_rad_s(w_in);
        let clutch_if_on = if locked {
            Clutch::Locked
        } else {
            Clutch::Slipping
        };
        let mut flags = Clipped::NONE;
        let mut memo = MotorMemo::default();
        let boost_ok = soc > bat.soc_min && limits.discharge_w > 0.0;
        let gen_ok = soc < bat.soc_max && limits.charge_w > 0.0;

        let (mut t_m, mut t_e);
        if demand >= 0.0 {
            t_m = demand * t_mmax;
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
                w_in,
                t_m,
                limits.discharge_w,
                &mut flags,
                &mut memo,
            );
            t_e = t_req - t_m;
            // No boost with the engine below its minimum boost torque: the motor covers all if it
            // can (§5.3.2.1, §5.3.4); with zero demand the engine drives alone at any torque. Below
            // the lowest gear's window the car launches electrically if it can, else the clutch slips.
            // A stopped engine held off by its minimum off-time stays off if the motor can drive.
            let ev_fill =
                (demand > 0.0 && t_e < eng.min_boost_torque_nm) || !locked || rule.prefer_ev;
            if t_e > 0.0 && ev_fill {
                let mut f2 = Clipped::NONE;
                let full = if boost_ok {
                    self.limit_power(
                        MotorUse::Motoring,
                        w_in,
                        t_req.min(t_mmax),
                        limits.discharge_w,
                        &mut f2,
                        &mut memo,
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
            if t_e > t_wot {
                t_e = t_wot;
            }
        } else {
            t_m = demand * t_mmax;
            if !gen_ok {
                t_m = 0.0;
                flags |= Clipped::SOC_MAX_CHARGE;
            }
            t_m = self.limit_power(
                MotorUse::Generating,
                w_in,
                t_m,
                limits.charge_w,
                &mut flags,
                &mut memo,
            );
            t_e = t_req - t_m;
            if t_e > t_wot {
                flags |= Clipped::GENERATION_LIMIT;
                t_e = t_wot;
                t_m = (t_req - t_wot).min(0.0);
            }
        }
        t_e = t_e.max(0.0);
        let delivered_in = t_e + t_m;
        let wheel_force = delivered_in * ratio * eta / self.wheel_radius_m;
        let feasible =
            delivered_in >= t_req - 1e-9 * t_req.abs().max(1.0) && w_e <= eng.max_speed_rad_s;
        let (eff, p_elec) = self.motor_power_memo(w_in, t_m, &memo);
        let clutch = if t_e > 0.0 {
            clutch_if_on
        } else {
            Clutch::Open
        };
        let fuel_rate = if t_e > 0.0 {
            eng.fuel_map.eval(w_e, t_e).max(0.0)
        } else {
            self.declutched_fuel_rate(rule)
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

    /// Series regenerative braking in gear index `g` (0-based) for a traction `force` ≤ 0 N;
    /// friction takes the rest.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn eval_brake(
        &self,
        g: usize,
        pre: &GearPre,
        force: f64,
        v_mean: f64,
        soc: f64,
        limits: &PowerLimits,
        rule: EngineRule,
    ) -> GearEval {
        let bat = &self.battery;
        let ratio = self.overall[g];
        let eta = self.driveline_eta[g];
        let mut flags = Clipped::NONE;
        let mut memo = MotorMemo::default();
        let (w_in, t_req, t_mmax) = (pre.w_in, pre.t_req, pre.t_mmax);
        let gen_ok = soc < bat.soc_max && limits.charge_w > 0.0;
        let mut t_m = 0.0;
        if t_req < 0.0 {
            if gen_ok {
                t_m = t_req.max(-t_mmax);
                t_m = self.limit_power(
                    MotorUse::Generating,
                    w_in,
                    t_m,
                    limits.charge_w,
                    &mut flags,
                    &mut memo,
                );
            } else {
                flags |= Clipped::SOC_MAX_CHARGE;
            }
        }
        let regen_force = t_m * ratio / (eta * self.wheel_radius_m);
        let brake = (regen_force - force).clamp(0.0, self.max_brake_force_n);
        let wheel_force = regen_force - brake;
        let (eff, p_elec) = self.motor_power_memo(w_in, t_m, &memo);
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
            engine_speed: 0.0,
            engine_torque: 0.0,
            clutch: Clutch::Open,
            fuel_rate: self.declutched_fuel_rate(rule),
            motor_torque: t_m,
            motor_eff: eff,
            elec_power: p_elec,
            wheel_force,
            brake_force: brake,
            efficiency,
            clipped: flags,
        }
    }

    /// Fuel rate of a declutched engine: idling or stopped.
    #[inline]
    fn declutched_fuel_rate(&self, rule: EngineRule) -> f64 {
        if rule.idle_declutched {
            self.engine.idle_fuel_g_s
        } else {
            0.0
        }
    }

    /// Motor efficiency and terminal power (+ drawn) for torque `t` at speed `w` (eq. 7–9).
    #[inline]
    fn motor_power(&self, w: f64, t: f64) -> (f64, f64) {
        if t == 0.0 {
            // No torque, no power: the efficiency is not defined and not looked up.
            return (0.0, 0.0);
        }
        let eff = self.motor.efficiency.eval(w, t);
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
    fn motor_power_memo(&self, w: f64, t: f64, memo: &MotorMemo) -> (f64, f64) {
        if memo.valid && memo.torque == t {
            (memo.eff, memo.power)
        } else {
            self.motor_power(w, t)
        }
    }

    /// Torque of at most |t| in the motor's `use_` direction (the other sign is cut to 0) whose
    /// electrical power, drawn when motoring or delivered when generating, stays within `p_max` W.
    #[inline]
    fn limit_power(
        &self,
        use_: MotorUse,
        w: f64,
        mut t: f64,
        p_max: f64,
        flags: &mut Clipped,
        memo: &mut MotorMemo,
    ) -> f64 {
        let sign = match use_ {
            MotorUse::Motoring => 1.0,
            MotorUse::Generating => -1.0,
        };
        if sign * t <= 0.0 || w <= 0.0 {
            return match use_ {
                MotorUse::Motoring => t.max(0.0),
                MotorUse::Generating => t.min(0.0),
            };
        }
        for _ in 0..8 {
            let (eff, p) = self.motor_power(w, t);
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
