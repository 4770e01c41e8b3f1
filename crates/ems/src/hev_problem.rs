//! The hybrid's energy management posed as an `abc-opt` problem.
//!
//! - State: the model's [`VehicleState`] (speed, SoC, gear, engine on/off and its dwell clock);
//!   control: motor demand on a lattice. Stops ahead are in the segments (their dwell).
//! - Stage cost: fuel burnt over the segment, g (never negative).
//! - Terminal treatment (charge balance): the SoC difference to the target is valued in fuel by
//!   [`crate::equivalence`] (a deficit costs, a surplus earns less), plus a steep quadratic
//!   term for a deficit beyond a 0.1 %-point tolerance, so plans end at or above the target; a
//!   surplus beyond 0.25 %-points earns nothing, so plans spend it wherever that saves fuel and
//!   end within the ±0.5 %-point band when the route allows it. A
//!   constant offset keeps the terminal cost non-negative (the optimum does not move), which lets
//!   the colony abandon hopeless candidates early. That is the trip's end; a receding horizon
//!   that ends before it ([`HorizonEnd::Continuing`]) values the SoC left by
//!   [`crate::equivalence::continuing_value_g`] instead, and is not held to the target there.
//! - Defaults: demand in [−1, 1] with step 0.02 and slew one step per 50 m segment, i.e. the
//!   thesis' ramp rate (0.01 per 25 m: full boost builds up over 2.5 km) at twice its segment
//!   length. DP and ABC always take the lattice from here.

use abc_opt::{DpProblem, GridStep, Lattice, Problem, SharedSteps, Transition};
use hev_model::battery::SocPoint;
use hev_model::{PreparedSegment, Segment, Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use crate::engine_clock::EngineModes;
use crate::equivalence::{continuing_value_g, fuel_value_g};
use crate::gear_modes::{DpGear, GearModes};

mod grid_steps;

/// Demand lattice step and slew limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemandLattice {
    pub step: f64,
    pub slew_steps: usize,
}

impl Default for DemandLattice {
    fn default() -> Self {
        DemandLattice {
            step: 0.02,
            slew_steps: 1,
        }
    }
}

impl DemandLattice {
    pub fn lattice(&self) -> Lattice {
        Lattice::new(-1.0, 1.0, self.step, Some(self.slew_steps))
            .expect("demand lattice step must divide 2")
    }
}

/// SoC shortfall tolerated before the steep terminal term applies.
pub const SOC_TOLERANCE: f64 = 0.001;
/// SoC surplus that still earns its fuel value; a surplus beyond it earns nothing, so a plan
/// spends it wherever that saves any fuel (the trip must end within ±0.5 %-points of its target).
pub const SOC_SURPLUS_CREDITED: f64 = 0.0025;
/// Steep terminal term, g per (unit SoC)².
pub const SOC_HARD_PENALTY_G: f64 = 2e5;

/// How DP discretises the state besides the engine's stop/start modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DpGrid {
    /// SoC grid points over the vehicle's SoC window.
    pub soc_points: usize,
    /// Whether the engaged gear is a DP coordinate.
    pub gear: DpGear,
}

impl DpGrid {
    /// `soc_points` SoC points, the gear carried.
    pub fn soc(soc_points: usize) -> Self {
        DpGrid {
            soc_points,
            gear: DpGear::Carried,
        }
    }
}

/// What lies beyond a plan's last segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HorizonEnd {
    /// The trip ends there: its charge balance applies.
    #[default]
    TripEnd,
    /// The trip goes on beyond what is known: the charge-sustaining objective values the SoC
    /// left at its SoC-dependent worth ([`crate::equivalence::continuing_value_g`]) instead of
    /// holding it to the target.
    Continuing,
}

impl HorizonEnd {
    /// Where a plan over the first `planned` segments of `obs`'s horizon ends: at the trip's end
    /// only if the horizon reaches it and the plan covers the whole horizon (no gap, no cap).
    pub fn of(obs: &crate::controller::Observation<'_>, planned: usize) -> Self {
        if obs.trip_ends_in_horizon && planned == obs.horizon.len() {
            HorizonEnd::TripEnd
        } else {
            HorizonEnd::Continuing
        }
    }
}

/// What a plan is judged by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Objective {
    /// Fuel, plus the charge-sustaining terminal value of the SoC left (the product planners).
    ChargeSustaining,
    /// Fuel only; SoC_min is still enforced by the model (the thesis' brute-force experiment).
    FuelOnly,
    /// Fuel only, each demand lowered until the SoC stays above `soc_floor` (the thesis' climb
    /// colony and its repair, Fig. 23).
    FuelAboveFloor { soc_floor: f64 },
    /// No fuel: end at SoC `target`; cost |target − SoC_end| in %-points (the thesis' generation
    /// colony).
    SocTarget(f64),
    /// The yardstick's: fuel corrected to ΔSoC = 0 exactly as a run's summary corrects it
    /// (`fuel_corrected_g`), for any end within [`YARDSTICK_BAND`] of the target; a deficit
    /// beyond it pays a steep penalty on top, a surplus beyond it earns nothing more. Whatever ends in the charge-balance band is judged by that same figure, so
    /// the whole-route DP minimises what it is compared on, over every end it is compared with.
    CorrectedInBand,
}

/// How far from the target the yardstick may end, fraction: inside the summaries' ±0.5 %-point
/// band ([`crate::summary::DELTA_SOC_FLAG`]), with 0.05 %-points to spare.
pub const YARDSTICK_BAND: f64 = 0.0045;

/// One planning problem: drive `segments` from `initial`, end at `soc_target`.
#[derive(Debug, Clone)]
pub struct HevProblem<'a> {
    pub vehicle: &'a Vehicle,
    pub segments: Vec<Segment>,
    pub initial: VehicleState,
    pub soc_target: f64,
    pub lattice: Lattice,
    pub objective: Objective,
    /// Whether the trip ends at the last segment (what the charge-sustaining terminal does).
    pub horizon_end: HorizonEnd,
    nominal: Vec<VehicleState>,
    /// DP's engine modes (on/off and the switch clock; [`crate::engine_clock`]).
    engine_modes: EngineModes,
    /// DP's gear modes ([`crate::gear_modes`]); a stage's DP mode is its gear mode × its engine
    /// modes in use + its engine mode.
    gear_modes: GearModes,
    /// The most DP modes a stage has.
    dp_modes: usize,
    dp_grid: usize,
    /// DP's grid SoCs with the battery at each (looked up once, not per step).
    dp_cells: Vec<SocPoint>,
    /// Per stage, the SoC range DP's grid spans instead of the whole window (empty: none; see
    /// [`Self::with_dp_tube`]).
    dp_tube: Vec<(f64, f64)>,
    /// The identity of DP's grid as [`Self::with_dp`] and [`Self::with_dp_tube`] last made it
    /// (its problem's clones share it), so that a thread's grid steps look a tube's battery
    /// points up once per stage ([`Self::tube_key`]), not once per demand.
    dp_grid_id: u64,
    /// Per segment, the step prepared for the entry speed the plan reaches when nothing limits
    /// it (empty: not prepared). Candidates entering at that speed skip the demand-independent
    /// work; others are stepped afresh, with the same result.
    prepared: Preparation,
}

/// A tube's grid points at one stage: the grid's identity and the stage
/// ([`HevProblem::tube_key`]).
pub(super) type TubeKey = (u64, usize);

/// DP's grid at one stage, read once for every step into it: the SoC range it spans and
/// whether that range is a tube (a step leaving it is infeasible).
#[derive(Debug, Clone, Copy)]
struct GridAt {
    lo: f64,
    hi: f64,
    tube: bool,
    points: usize,
}

impl GridAt {
    /// Whether a step may end at `soc` ([`Problem::transition`]'s feasibility).
    #[inline]
    fn holds(&self, soc: f64) -> bool {
        !self.tube || (self.lo..=self.hi).contains(&soc)
    }

    /// Where `soc` lies on the grid, in grid points ([`DpProblem::grid_position`]).
    #[inline]
    fn position(&self, soc: f64) -> f64 {
        (soc - self.lo) / (self.hi - self.lo) * (self.points - 1) as f64
    }

    /// [`Self::position`] of each of `socs`, into `out`: a run's points in one loop of
    /// nothing else, so that their divisions go two at a time (four where the CPU has AVX2):
    /// the same IEEE operations in the same order, so the same bits.
    #[inline]
    fn positions(&self, socs: &[f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            unsafe { self.positions_avx2(socs, out) };
            return;
        }
        self.positions_kernel(socs, out);
    }

    /// [`Self::positions_kernel`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn positions_avx2(&self, socs: &[f64], out: &mut [f64]) {
        self.positions_kernel(socs, out);
    }

    /// [`Self::positions`]' loop.
    #[inline(always)]
    fn positions_kernel(&self, socs: &[f64], out: &mut [f64]) {
        for (o, &soc) in out.iter_mut().zip(socs) {
            *o = self.position(soc);
        }
    }
}

/// A problem's prepared steps and, per step, its identity in the threads' split memos
/// ([`crate::split_memo`]). A controller hands it from one replan's problem to the next
/// ([`HevProblem::with_prepared`], [`HevProblem::take_prepared`]): where the new horizon's
/// segment is the previous horizon's next one prepared alike (the same entry speed and segment,
/// bit for bit), the step and its identity are kept, so the splits the last replan made on it
/// serve this one too. Give it back only to problems of the vehicle it was taken from.
#[derive(Debug, Clone, Default)]
pub struct Preparation {
    steps: Vec<PreparedSegment>,
    ids: Vec<u64>,
    /// Address of the vehicle that prepared `steps` (compared, never read through): a problem
    /// of another vehicle prepares every step afresh.
    vehicle: usize,
    /// Steps the last [`HevProblem::with_prepared`] kept from the problem before.
    kept: usize,
}

impl Preparation {
    /// Room for `segments` steps (no allocation up to that horizon).
    pub fn with_capacity(segments: usize) -> Self {
        Preparation {
            steps: Vec::with_capacity(segments),
            ids: Vec::with_capacity(segments),
            vehicle: 0,
            kept: 0,
        }
    }

    /// The prepared step of stage `stage` and its identity in the split memo.
    #[inline]
    fn get(&self, stage: usize) -> Option<(&PreparedSegment, u64)> {
        Some((self.steps.get(stage)?, self.ids[stage]))
    }
}

impl<'a> HevProblem<'a> {
    pub fn new(
        vehicle: &'a Vehicle,
        segments: Vec<Segment>,
        initial: VehicleState,
        soc_target: f64,
        lattice: Lattice,
    ) -> Self {
        HevProblem {
            vehicle,
            segments,
            initial,
            soc_target,
            lattice,
            objective: Objective::ChargeSustaining,
            horizon_end: HorizonEnd::TripEnd,
            nominal: Vec::new(),
            engine_modes: EngineModes::always_on(),
            gear_modes: GearModes::nominal(),
            dp_modes: 1,
            dp_grid: 0,
            dp_cells: Vec::new(),
            dp_tube: Vec::new(),
            dp_grid_id: 0,
            prepared: Preparation::default(),
        }
    }

    /// Prepares every segment's step into `prep` (reused: no allocation once large enough),
    /// keeping the steps of the problem `prep` was taken from that are this one's: its stage
    /// i + 1 as this one's stage i (a receding horizon one segment on), prepared alike.
    pub fn with_prepared(mut self, mut prep: Preparation) -> Self {
        let vehicle = std::ptr::from_ref(self.vehicle) as usize;
        let before = if prep.vehicle == vehicle {
            prep.steps.len()
        } else {
            0
        };
        prep.vehicle = vehicle;
        prep.kept = 0;
        let mut v = self.initial.speed_mps;
        for (i, seg) in self.segments.iter().enumerate() {
            // Read before stage i is overwritten; stage i + 1 is still the old one.
            let (step, id) = match prep.steps.get(i + 1) {
                Some(old) if i + 1 < before && old.is_preparation_of(v, seg) => {
                    prep.kept += 1;
                    (*old, prep.ids[i + 1])
                }
                _ => (
                    self.vehicle.prepare_for_planning(v, seg),
                    crate::split_memo::next_preparation(),
                ),
            };
            v = step.aimed_end_speed_mps();
            if i < prep.steps.len() {
                prep.steps[i] = step;
                prep.ids[i] = id;
            } else {
                prep.steps.push(step);
                prep.ids.push(id);
            }
        }
        prep.steps.truncate(self.segments.len());
        prep.ids.truncate(self.segments.len());
        self.prepared = prep;
        self
    }

    /// Prepared steps this problem kept from the problem its preparation came from (the rest
    /// it prepared afresh).
    pub fn prepared_steps_kept(&self) -> usize {
        self.prepared.kept
    }

    /// Gives the preparation back for the next problem.
    pub fn take_prepared(&mut self) -> Preparation {
        std::mem::take(&mut self.prepared)
    }

    /// The same problem costing fuel only (SoC_min is still enforced by the model).
    pub fn fuel_only(self) -> Self {
        self.with_objective(Objective::FuelOnly)
    }

    /// The same problem with the trip ending, or not, at its last segment.
    pub fn with_horizon_end(mut self, end: HorizonEnd) -> Self {
        self.horizon_end = end;
        self
    }

    /// The same problem judged by `objective`.
    pub fn with_objective(mut self, objective: Objective) -> Self {
        self.objective = objective;
        self
    }

    /// Prepares DP: `grid` SoC points over the vehicle's SoC window; the speeds of the grid
    /// states come from a nominal run at zero demand (speed hardly depends on the demand). The
    /// engaged gear is a DP coordinate, as modes: the gears a state can be in that the segment's
    /// gear choice tells apart ([`crate::gear_modes`]), so the shift inhibit is seen. With
    /// stop/start so is the engine's state: off or on, settled or switched recently, with the
    /// clock the nominal run's segment times give ([`crate::engine_clock`]): start costs and the
    /// minimum on/off times are seen where they are paid.
    pub fn with_dp_grid(self, grid: usize) -> Self {
        self.with_dp(DpGrid::soc(grid))
    }

    /// [`Self::with_dp_grid`] with the gear carried or not as `dp` says.
    pub fn with_dp(mut self, dp: DpGrid) -> Self {
        let grid = dp.soc_points;
        let mut s = self.initial;
        self.nominal = Vec::with_capacity(self.segments.len() + 1);
        self.nominal.push(s);
        // Per segment, the nominal moving time and the stop at its end, s.
        let mut times_s = Vec::with_capacity(self.segments.len());
        let mut candidates = Vec::with_capacity(self.segments.len());
        for seg in &self.segments {
            let prep = self.vehicle.prepare(s.speed_mps, seg);
            let o = self.vehicle.step_prepared(&prep, &s, 0.0);
            times_s.push(((o.time_s - prep.dwell_s()).max(0.0), prep.dwell_s()));
            candidates.push(prep.candidate_gears());
            s = o.next;
            self.nominal.push(s);
        }
        self.engine_modes = match self.vehicle.engine().stop_start {
            Some(rules) => EngineModes::propagate(rules, &self.initial, &times_s),
            None => EngineModes::always_on(),
        };
        self.gear_modes = match dp.gear {
            DpGear::Carried => GearModes::propagate(self.initial.gear, &candidates),
            DpGear::Nominal => GearModes::nominal(),
        };
        self.dp_modes = (0..=self.segments.len())
            .map(|i| self.gear_modes.modes_in_use(i) * self.engines_at(i))
            .max()
            .unwrap_or(1);
        self.dp_grid = grid.max(2);
        let (lo, hi) = self.dp_soc_range();
        let last = (self.dp_grid - 1) as f64;
        let vehicle = &self.vehicle;
        self.dp_cells = (0..self.dp_grid)
            .map(|j| vehicle.soc_point(lo + (hi - lo) * j as f64 / last))
            .collect();
        self.dp_grid_id = crate::split_memo::next_preparation();
        self
    }

    /// DP's grid spans `tube[stage]` (SoC, fraction; cut to the grid's window) at each stage
    /// instead of the whole window, with [`Self::with_dp`]'s number of points: a finer grid
    /// around an earlier plan ([`crate::dp_tube`]). A step that leaves the next stage's tube is
    /// infeasible, so neither pass values a state the tube does not hold by its edge's value.
    /// Stages past the tube's end use the whole window.
    pub fn with_dp_tube(mut self, tube: &[(f64, f64)]) -> Self {
        let (lo, hi) = self.dp_soc_range();
        self.dp_tube.clear();
        self.dp_tube.extend(
            tube.iter()
                .map(|&(a, b)| (a.max(lo), b.min(hi).max(a.max(lo)))),
        );
        self.dp_grid_id = crate::split_memo::next_preparation();
        self
    }

    /// What a tube's grid points at `stage` are made of (None where the stage has no tube):
    /// the grid's identity, which every change of the grid renews, and the stage.
    #[inline]
    fn tube_key(&self, stage: usize) -> Option<TubeKey> {
        (stage < self.dp_tube.len()).then_some((self.dp_grid_id, stage))
    }

    /// DP's grid at `stage`: its tube there, else the whole window.
    #[inline]
    fn grid_at(&self, stage: usize) -> GridAt {
        let (tube, (lo, hi)) = match self.dp_tube.get(stage) {
            Some(&range) => (true, range),
            None => (false, self.dp_soc_range()),
        };
        GridAt {
            lo,
            hi,
            tube,
            points: self.dp_grid,
        }
    }

    /// The SoC of DP grid point `j` at `stage`.
    #[inline]
    fn grid_soc(&self, stage: usize, j: usize) -> f64 {
        match self.dp_tube.get(stage) {
            Some(&(lo, hi)) => lo + (hi - lo) * j as f64 / (self.dp_grid - 1) as f64,
            None => self.dp_cells[j].cell.soc,
        }
    }

    /// Terminal cost of [`Objective::CorrectedInBand`], g (≥ 0; includes the constant offset).
    fn yardstick_terminal_g(&self, soc: f64) -> f64 {
        let d = soc - self.soc_target;
        // A deficit is always charged its fuel value, and steeply beyond the band; a surplus
        // earns its value up to the band, nothing beyond.
        let value = fuel_value_g(self.vehicle, d.min(YARDSTICK_BAND), self.soc_target);
        let beyond = (-d - YARDSTICK_BAND).max(0.0);
        (value + self.terminal_offset_g()).max(0.0) + SOC_HARD_PENALTY_G * beyond * beyond
    }

    /// Terminal cost for ending at `soc`, g (≥ 0; includes the constant offset).
    pub fn terminal_penalty_g(&self, soc: f64) -> f64 {
        if self.objective == Objective::CorrectedInBand {
            return self.yardstick_terminal_g(soc);
        }
        if self.continues() {
            let value = continuing_value_g(self.vehicle, soc, self.soc_target);
            return (value + self.terminal_offset_g()).max(0.0);
        }
        let deficit = self.soc_target - soc;
        let beyond = (deficit - SOC_TOLERANCE).max(0.0);
        let credited = deficit.max(-SOC_SURPLUS_CREDITED);
        let value = fuel_value_g(self.vehicle, -credited, self.soc_target);
        (value + self.terminal_offset_g()).max(0.0) + SOC_HARD_PENALTY_G * beyond * beyond
    }

    /// Whether the charge-sustaining objective values the SoC left as the trip going on.
    fn continues(&self) -> bool {
        self.horizon_end == HorizonEnd::Continuing && self.objective == Objective::ChargeSustaining
    }

    /// The constant part of [`Self::terminal_penalty_g`], g: subtract it to get the plan's fuel
    /// corrected to the target SoC.
    pub fn terminal_offset_g(&self) -> f64 {
        if self.continues() {
            // The most a horizon end can earn: a full battery.
            let b = self.vehicle.battery();
            return -continuing_value_g(self.vehicle, b.soc_max, self.soc_target);
        }
        let credited = match self.objective {
            Objective::CorrectedInBand => YARDSTICK_BAND,
            _ => SOC_SURPLUS_CREDITED,
        };
        -fuel_value_g(self.vehicle, credited, self.soc_target)
    }
}

impl Problem for HevProblem<'_> {
    type State = VehicleState;
    fn stages(&self) -> usize {
        self.segments.len()
    }
    fn initial_state(&self) -> VehicleState {
        self.initial
    }
    fn lattice(&self) -> &Lattice {
        &self.lattice
    }
    #[inline]
    fn transition(&self, stage: usize, state: &VehicleState, u: f64) -> Transition<VehicleState> {
        let (next, fuel_g) = match self.prepared.get(stage) {
            Some((p, id)) => crate::split_memo::step(
                self.vehicle,
                p,
                id,
                self.lattice.level_of(u),
                self.lattice.levels,
                state,
                u,
            ),
            None => {
                let o = self.vehicle.step(state, u, &self.segments[stage]);
                (o.next, o.fuel_g)
            }
        };
        Transition {
            next,
            cost: self.cost_of(fuel_g),
            feasible: self.grid_at(stage + 1).holds(next.soc),
        }
    }
    fn terminal_cost(&self, state: &VehicleState) -> f64 {
        match self.objective {
            Objective::ChargeSustaining | Objective::CorrectedInBand => {
                self.terminal_penalty_g(state.soc)
            }
            Objective::FuelOnly | Objective::FuelAboveFloor { .. } => 0.0,
            Objective::SocTarget(t) => (t - state.soc).abs() * 100.0,
        }
    }
    fn repair(&self, stage: usize, s: &VehicleState, mut level: usize) -> usize {
        if let Objective::FuelAboveFloor { soc_floor } = self.objective {
            let seg = &self.segments[stage];
            while level > 0
                && self
                    .vehicle
                    .step(s, self.lattice.value(level), seg)
                    .next
                    .soc
                    < soc_floor
            {
                level -= 1;
            }
        }
        level
    }
    fn nonnegative_costs(&self) -> bool {
        true
    }
    /// SoC is the budget fuel is traded against (lets the colony seed with a Lagrangian surrogate).
    fn resource(&self, state: &VehicleState) -> Option<f64> {
        Some(state.soc)
    }
}

/// How far below SoC_min the DP grid reaches, fraction. Neither the motor nor the accessories
/// discharge below SoC_min (at the floor the motor generates the accessories' load), but an
/// engine's crank does (≈ 0.024 %-points a start at the floor, on the real car); a grid that
/// stopped at SoC_min would value those states as SoC_min itself — optimistic. 2 %-points
/// cover some 80 starts at the floor; until 2026-12-23 they covered the accessories' drain.
pub const DP_GRID_BELOW_SOC_MIN: f64 = 0.02;

impl HevProblem<'_> {
    /// The stage cost of a step that burns `fuel_g`.
    #[inline(always)]
    fn cost_of(&self, fuel_g: f64) -> f64 {
        match self.objective {
            Objective::SocTarget(_) => 0.0,
            _ => fuel_g,
        }
    }

    /// The SoC range the DP grid spans.
    fn dp_soc_range(&self) -> (f64, f64) {
        let b = self.vehicle.battery();
        ((b.soc_min - DP_GRID_BELOW_SOC_MIN).max(0.0), b.soc_max)
    }
}

/// What of a state its DP mode depends on: gear, engine on, engine clock (bits).
type EngagedKey = (u8, bool, u64);

impl HevProblem<'_> {
    /// The number of engine modes in use at `stage`.
    #[inline]
    fn engines_at(&self, stage: usize) -> usize {
        self.engine_modes.modes_in_use(stage)
    }

    /// DP mode `mode` of `stage` as (gear mode, engine mode). A stage numbers its own modes
    /// from 0, gear mode by gear mode, so its value layer holds no mode it does not use.
    #[inline]
    fn split_mode(&self, stage: usize, mode: usize) -> (usize, usize) {
        let e = self.engines_at(stage);
        (mode / e, mode % e)
    }

    /// The DP mode of `stage` with gear mode `gear` and engine mode `engine`.
    #[inline]
    fn join_mode(&self, stage: usize, gear: usize, engine: usize) -> usize {
        gear * self.engines_at(stage) + engine
    }
}

impl DpProblem for HevProblem<'_> {
    fn grid_len(&self) -> usize {
        self.dp_grid
    }
    fn grid_state(&self, stage: usize, j: usize) -> VehicleState {
        // The first gear mode, the engine on and settled (the only engine mode without
        // stop/start).
        let on = 1.min(self.engines_at(stage) - 1);
        self.grid_state_in_mode(stage, j, self.join_mode(stage, 0, on))
    }
    /// The gear modes ([`crate::gear_modes`]) times, with engine stop/start, the engine's modes
    /// ([`crate::engine_clock`]): off or on, settled or recently switched. Without stop/start the
    /// engine is always on (one engine mode).
    fn modes(&self) -> usize {
        self.dp_modes
    }
    fn mode_in_use(&self, stage: usize, mode: usize) -> bool {
        mode < self.gear_modes.modes_in_use(stage) * self.engines_at(stage)
    }
    /// Grid point `j` of the SoC window, the gear and the engine as `mode` says.
    fn grid_state_in_mode(&self, stage: usize, j: usize, mode: usize) -> VehicleState {
        let (gear_mode, engine_mode) = self.split_mode(stage, mode);
        let (engine_on, engine_state_s) = self.engine_modes.state(stage, engine_mode);
        let nominal = self.nominal[stage.min(self.nominal.len() - 1)];
        VehicleState {
            soc: self.grid_soc(stage, j),
            gear: self
                .gear_modes
                .gear(stage, gear_mode)
                .unwrap_or(nominal.gear),
            engine_on,
            engine_state_s,
            ..nominal
        }
    }
    fn grid_position(&self, stage: usize, s: &VehicleState) -> f64 {
        self.grid_at(stage).position(s.soc)
    }
    fn mode_of(&self, stage: usize, s: &VehicleState) -> usize {
        self.join_mode(
            stage,
            self.gear_modes.mode_of(stage, s.gear),
            self.engine_modes.mode_of(stage, s),
        )
    }
    /// The grid states of a mode differ only in SoC: one torque split serves most of them
    /// ([`hev_model::SplitAcrossSoc`]). A gear mode steps as an earlier one wherever the split's
    /// gear choice is the same from both gears ([`Vehicle::same_step_in_gear`]); a recent engine
    /// mode as the settled one (or an earlier recent one) of its kind and gear but for the clock
    /// wherever the split did not consult the stop/start rule ([`Vehicle::restep_for_clock`]).
    /// Exactly the plain step's results. The runs of grid points that copied an earlier gear
    /// mode's steps are named in `shared` (the backward pass copies that mode's values there).
    fn grid_steps(
        &self,
        stage: usize,
        u: f64,
        out: &mut [GridStep],
        shared: &mut Vec<SharedSteps>,
    ) {
        self.grid_steps_by_runs(stage, u, out, shared)
    }
}

/// Segments for `grades` ahead with speed targets at their end nodes and the stops at their
/// ends (`dwell_s`; missing entries are no stop), into `out` (cleared first; no allocation once
/// it is large enough).
pub fn segments_into(
    grades: &[f64],
    targets_mps: &[f64],
    dwell_s: &[f64],
    length_m: f64,
    max_speed_mps: f64,
    coast: bool,
    out: &mut Vec<Segment>,
) {
    out.clear();
    out.extend(
        grades
            .iter()
            .zip(targets_mps)
            .enumerate()
            .map(|(i, (&grade, &t))| Segment {
                length_m,
                grade,
                target_speed_mps: t,
                max_speed_mps: max_speed_mps.max(t),
                coast,
                dwell_s: dwell_s.get(i).copied().unwrap_or(0.0),
            }),
    );
}

/// The planning segments of the contiguous known part of an observation's horizon (at most
/// `max_segments`; none when nothing is known ahead), into `out`. `grades` and `out` are
/// buffers reused across calls: a replan allocates nothing for them in steady state.
pub fn known_horizon(
    obs: &crate::controller::Observation<'_>,
    max_segments: usize,
    grades: &mut Vec<f64>,
    out: &mut Vec<Segment>,
) {
    grades.clear();
    grades.extend(obs.horizon.iter().take(max_segments).map_while(|g| *g));
    let n = grades.len();
    segments_into(
        grades,
        &obs.targets_mps[..n],
        obs.dwell_s,
        obs.segment_length_m,
        obs.max_speed_mps,
        obs.coast,
        out,
    );
}

/// The whole route's segments with the speed plan's targets (the plant's and the planners' view
/// when the route is known in advance).
pub fn route_segments(route: &ehorizon::Route, speed: &ehorizon::SpeedPlan) -> Vec<Segment> {
    let mut out = Vec::with_capacity(route.segment_count());
    segments_into(
        route.grade(),
        &speed.target_mps[1..],
        &speed.dwell_s,
        route.segment_length_m(),
        speed.max_mps,
        speed.coast,
        &mut out,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::GridAt;

    /// A run's grid positions in one batch are each SoC's own, bit for bit, whether they go
    /// four at a time (AVX2, where the CPU has it) or one by one: on the whole window and on a
    /// tube, for SoCs inside, at the edges and outside.
    #[test]
    fn a_batch_of_positions_is_each_socs_own() {
        for grid in [
            GridAt {
                lo: 0.5,
                hi: 0.8,
                tube: false,
                points: 401,
            },
            GridAt {
                lo: 0.6983,
                hi: 0.7017,
                tube: true,
                points: 81,
            },
        ] {
            let socs: Vec<f64> = (0..=1003)
                .map(|k| grid.lo - 0.01 + (grid.hi - grid.lo + 0.02) * k as f64 / 1003.0)
                .chain([grid.lo, grid.hi, 0.0, 1.0])
                .collect();
            let mut batch = vec![f64::NAN; socs.len()];
            let mut portable = batch.clone();
            grid.positions(&socs, &mut batch);
            grid.positions_kernel(&socs, &mut portable);
            for (k, &soc) in socs.iter().enumerate() {
                let own = grid.position(soc).to_bits();
                assert_eq!(batch[k].to_bits(), own, "SoC {soc} on {grid:?}");
                assert_eq!(portable[k].to_bits(), own, "SoC {soc} on {grid:?}");
            }
        }
    }
}
