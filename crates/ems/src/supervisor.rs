//! The live supervisor: what runs on the car. It takes eHorizon messages and vehicle states as
//! they arrive, replans on every new segment with the receding-horizon ABC, and keeps the loop
//! alive whatever happens:
//!
//! - a state that cannot be true (non-finite, out of range) is refused and the last one kept;
//! - a stalled horizon (less than one segment known ahead) hands the decision to the
//!   charge-sustaining rule-based controller until the horizon is valid again;
//! - a replan that misses its deadline applies the previous plan's next action (counted);
//! - the engine's stop/start state the car does not report is predicted from the last command.
//!
//! Everything seen and done goes to an [`Observer`] (the MCAP recorder of `hevmpc run
//! --record`); the wire format of inputs and commands is the caller's (JSON lines in `hevmpc run`).

use ehorizon::{Message, Reconstructor, ReconstructorConfig};
use hev_model::{Vehicle, VehicleState};
use serde::Serialize;

use crate::receding_abc::{RecedingAbc, RecedingAbcConfig};
use crate::rule_based::{RuleBased, RuleBasedParams};
use crate::{Controller, Observation};

/// Segments planned ahead at most (8 km at 50 m).
pub const HORIZON_SEGMENTS: usize = 160;

/// Where the speed targets come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Targets {
    /// Per node, m/s (from a route recording), with the coasting cap and flag.
    Profile {
        target_mps: Vec<f64>,
        /// Standstill at the end of each segment, s (stops).
        dwell_s: Vec<f64>,
        max_mps: f64,
        coast: bool,
    },
    /// A constant set speed, m/s.
    Constant(f64),
}

impl Targets {
    /// Fills the targets and stops of the `count` segments from `segment`; returns the limits.
    fn ahead(
        &self,
        segment: usize,
        count: usize,
        out: &mut Vec<f64>,
        dwell: &mut Vec<f64>,
    ) -> (f64, bool) {
        out.clear();
        dwell.clear();
        match self {
            Targets::Profile {
                target_mps,
                dwell_s,
                ..
            } => {
                let last = *target_mps.last().unwrap_or(&20.0);
                out.extend(
                    (0..count).map(|k| target_mps.get(segment + 1 + k).copied().unwrap_or(last)),
                );
                dwell.extend((0..count).map(|k| dwell_s.get(segment + k).copied().unwrap_or(0.0)));
            }
            Targets::Constant(v) => {
                out.resize(count, *v);
                dwell.resize(count, 0.0);
            }
        }
        self.limits()
    }

    /// Standstill at node `i` (the end of segment `i − 1`), s.
    pub fn dwell_at_node(&self, i: usize) -> f64 {
        match self {
            Targets::Profile { dwell_s, .. } => i
                .checked_sub(1)
                .and_then(|k| dwell_s.get(k).copied())
                .unwrap_or(0.0),
            Targets::Constant(_) => 0.0,
        }
    }

    /// Target at node `i` (the start of segment `i`), m/s; None past the profile's end.
    pub fn node(&self, i: usize) -> Option<f64> {
        match self {
            Targets::Profile { target_mps, .. } => target_mps.get(i).copied(),
            Targets::Constant(v) => Some(*v),
        }
    }

    /// The coasting cap (m/s) and flag.
    pub fn limits(&self) -> (f64, bool) {
        match self {
            Targets::Profile { max_mps, coast, .. } => (*max_mps, *coast),
            Targets::Constant(v) => (*v, false),
        }
    }

    /// Segments left after `segment` (unbounded for a set speed).
    fn remaining(&self, segment: usize) -> usize {
        match self {
            Targets::Profile { target_mps, .. } => target_mps.len().saturating_sub(segment + 1),
            Targets::Constant(_) => usize::MAX,
        }
    }
}

/// A vehicle state as the car reports it (SI; SoC as a fraction).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StateReport {
    /// Distance along the route, m.
    pub position_m: f64,
    pub speed_mps: f64,
    /// State of charge, fraction 0–1.
    pub soc: f64,
    pub gear: u8,
    /// Whether the engine runs; when the car does not say, it is predicted from the last command.
    pub engine_on: Option<bool>,
}

/// A vehicle state as received, filed under its segment (what the recorder keeps).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StateRow {
    pub segment: usize,
    /// Input timestamp, s.
    pub t: f64,
    pub position_m: f64,
    pub speed_mps: f64,
    /// State of charge, fraction 0–1.
    pub soc: f64,
    pub gear: u8,
}

/// The speed target and the stop at the node a segment starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeTarget {
    pub speed_mps: f64,
    /// Standstill at the node, s.
    pub dwell_s: f64,
}

/// The demand command for one segment, as sent to the car.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Command {
    pub segment: usize,
    /// Timestamp of the state that started the segment, s.
    pub t: f64,
    /// Motor demand, −1 (full generation) to 1 (full boost).
    pub demand: f64,
    /// `abc`, or `rule-based` while the horizon is stalled.
    pub controller: &'static str,
    pub solve_time_ms: f64,
    pub deadline_ms: f64,
    pub deadline_missed: bool,
    /// Horizon known ahead when the replan started, m.
    pub known_ahead_m: f64,
}

/// Log levels (those of foxglove.Log).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info = 2,
    Warning = 3,
}

/// What the supervisor reports as it goes; every method does nothing by default.
pub trait Observer {
    /// A decoded frame, consumed before `next_segment`'s replan.
    fn frame(&mut self, _t_s: f64, _next_segment: usize, _message: &Message) {}
    /// A state accepted.
    fn state(&mut self, _row: &StateRow) {}
    /// A new segment is being planned: the horizon it is planned on (`horizon[k]` = grade of
    /// segment `segment + k`), the previous replan's horizon and segment (for segments the input
    /// skipped), and the target at its node.
    fn segment(
        &mut self,
        _t_s: f64,
        _segment: usize,
        _horizon: &[Option<f64>],
        _previous: &[Option<f64>],
        _previous_segment: Option<usize>,
        _node: NodeTarget,
    ) {
    }
    /// The command sent for a segment.
    fn command(&mut self, _t_s: f64, _command: &Command) {}
    /// A note: fallbacks, deadline misses, the first state.
    fn log(&mut self, _t_s: f64, _level: Level, _message: String) {}
}

/// An observer that keeps nothing.
impl Observer for () {}

/// An observer that may be absent (`None` keeps nothing).
impl<T: Observer> Observer for Option<T> {
    fn frame(&mut self, t_s: f64, next_segment: usize, message: &Message) {
        if let Some(o) = self {
            o.frame(t_s, next_segment, message)
        }
    }
    fn state(&mut self, row: &StateRow) {
        if let Some(o) = self {
            o.state(row)
        }
    }
    fn segment(
        &mut self,
        t_s: f64,
        segment: usize,
        horizon: &[Option<f64>],
        previous: &[Option<f64>],
        previous_segment: Option<usize>,
        node: NodeTarget,
    ) {
        if let Some(o) = self {
            o.segment(t_s, segment, horizon, previous, previous_segment, node)
        }
    }
    fn command(&mut self, t_s: f64, command: &Command) {
        if let Some(o) = self {
            o.command(t_s, command)
        }
    }
    fn log(&mut self, t_s: f64, level: Level, message: String) {
        if let Some(o) = self {
            o.log(t_s, level, message)
        }
    }
}

/// Counters of the supervisor's decisions.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SupervisorStats {
    /// States refused: non-finite or out of range (position, speed, SoC, gear).
    pub bad_states: u64,
    pub replans: u64,
    /// Segments decided by the rule-based fallback (horizon stalled).
    pub fallback_segments: u64,
    pub deadline_misses: u64,
}

/// The live loop's decision logic; see the module documentation.
pub struct Supervisor {
    /// The model, to predict the engine's stop/start state the car does not report.
    vehicle: Vehicle,
    /// Predicted engine state at the start of a segment: (segment, running, clock s).
    engine: Option<(usize, bool, f64)>,
    abc: RecedingAbc,
    fallback: RuleBased,
    recon: Reconstructor,
    targets: Targets,
    segment_length_m: f64,
    soc_target: Option<f64>,
    last_segment: Option<usize>,
    horizon: Vec<Option<f64>>,
    previous_horizon: Vec<Option<f64>>,
    ahead: Vec<f64>,
    dwell_ahead: Vec<f64>,
    stats: SupervisorStats,
    /// Whether the last ABC replan ran on one thread (other processes took the loop's cores).
    on_one_thread: bool,
}

impl Supervisor {
    /// A supervisor for segments of `segment_length_m`; the trip ends at `soc_target` (fraction),
    /// or at the first state's SoC when `None`.
    pub fn new(
        vehicle: &Vehicle,
        rule_based: RuleBasedParams,
        targets: Targets,
        segment_length_m: f64,
        abc: RecedingAbcConfig,
        soc_target: Option<f64>,
    ) -> Self {
        Supervisor {
            vehicle: vehicle.clone(),
            engine: None,
            abc: RecedingAbc::new(vehicle.clone(), abc),
            fallback: RuleBased::new(vehicle.clone(), rule_based),
            recon: Reconstructor::new(ReconstructorConfig::default()),
            targets,
            segment_length_m,
            soc_target,
            last_segment: None,
            horizon: Vec::with_capacity(HORIZON_SEGMENTS),
            previous_horizon: Vec::with_capacity(HORIZON_SEGMENTS),
            ahead: Vec::with_capacity(HORIZON_SEGMENTS),
            dwell_ahead: Vec::with_capacity(HORIZON_SEGMENTS),
            stats: SupervisorStats::default(),
            on_one_thread: false,
        }
    }

    pub fn stats(&self) -> SupervisorStats {
        self.stats
    }

    pub fn targets(&self) -> &Targets {
        &self.targets
    }

    /// The last segment planned, if any.
    pub fn last_segment(&self) -> Option<usize> {
        self.last_segment
    }

    /// Says when replans move to one thread (other processes took the loop's cores) and back.
    fn note_threads(&mut self, t: f64, segment: usize, observer: &mut dyn Observer) {
        let now = self.abc.last_replan_on_one_thread();
        if now == self.on_one_thread {
            return;
        }
        self.on_one_thread = now;
        let spare = self.abc.spare_cores().unwrap_or(f64::NAN);
        let message = if now {
            format!(
                "segment {segment}: other processes leave {spare:.2} cores of the loop's CPUs; replans run on one thread (docs/deploy.md)"
            )
        } else {
            format!(
                "segment {segment}: {spare:.2} cores spare again; replans run on the worker pool"
            )
        };
        observer.log(t, Level::Info, message);
    }

    /// The end node of the drive so far: its speed target (None past the profile) and stop, s.
    pub fn end_node(&self) -> (Option<f64>, f64) {
        let end = self.last_segment.and_then(|s| self.targets.node(s + 1));
        let dwell = self
            .last_segment
            .map_or(0.0, |s| self.targets.dwell_at_node(s + 1));
        (end, dwell)
    }

    /// Takes one eHorizon message (a message the reconstructor cannot place is dropped by it).
    pub fn frame(&mut self, t_s: f64, message: &Message, observer: &mut dyn Observer) {
        let _ = self.recon.push(message);
        let next = self.last_segment.map_or(0, |s| s + 1);
        observer.frame(t_s, next, message);
    }

    /// Why a state cannot be used, if it cannot.
    pub fn state_problem(&self, s: &StateReport) -> Option<String> {
        let max_position = ehorizon::route::MAX_SEGMENTS as f64 * self.segment_length_m;
        let gears = self.vehicle.gear_count();
        let ceiling = hev_model::step::SPEED_CEILING_MPS;
        if !(s.position_m.is_finite() && (0.0..=max_position).contains(&s.position_m)) {
            Some(format!(
                "position_m = {:?} is outside [0, {max_position}]",
                s.position_m
            ))
        } else if !(s.speed_mps.is_finite() && (0.0..=ceiling).contains(&s.speed_mps)) {
            Some(format!(
                "speed_mps = {:?} is outside [0, {ceiling}]",
                s.speed_mps
            ))
        } else if !(s.soc.is_finite() && (0.0..=1.0).contains(&s.soc)) {
            Some(format!("soc = {:?} is outside [0, 1] (a fraction)", s.soc))
        } else if !(1..=gears).contains(&(s.gear as usize)) {
            Some(format!("gear = {} is outside 1..={gears}", s.gear))
        } else {
            None
        }
    }

    /// Takes one vehicle state. A state that cannot be true is refused (counted; the reason is
    /// returned). On a new segment the controller replans and the command is returned.
    pub fn state(
        &mut self,
        t_s: f64,
        s: &StateReport,
        observer: &mut dyn Observer,
    ) -> Result<Option<Command>, String> {
        if let Some(why) = self.state_problem(s) {
            self.stats.bad_states += 1;
            return Err(why);
        }
        let segment = (s.position_m / self.segment_length_m + 1e-6).floor() as usize;
        observer.state(&StateRow {
            segment,
            t: t_s,
            position_m: s.position_m,
            speed_mps: s.speed_mps,
            soc: s.soc,
            gear: s.gear,
        });
        if self.last_segment.is_none() {
            observer.log(
                t_s,
                Level::Info,
                format!(
                    "first state: segment {segment}, {:.2} m/s, SoC {:.2} % (replay with --soc-init {:.2})",
                    s.speed_mps,
                    s.soc * 100.0,
                    s.soc * 100.0
                ),
            );
        }
        if self.last_segment == Some(segment) {
            return Ok(None);
        }
        let previous = self.last_segment.replace(segment);
        let state = self.with_engine(
            segment,
            s.engine_on,
            VehicleState::new(s.speed_mps, s.soc, s.gear),
        );
        Ok(Some(self.replan(previous, segment, t_s, state, observer)))
    }

    /// The engine part of the state: as the car reports it, else as predicted from the last
    /// command (stopped long ago when nothing is known). A report that contradicts the
    /// prediction restarts the dwell clock.
    fn with_engine(
        &self,
        segment: usize,
        reported: Option<bool>,
        state: VehicleState,
    ) -> VehicleState {
        let predicted = self.engine.filter(|e| e.0 == segment).map(|e| (e.1, e.2));
        let (on, clock) = match (reported, predicted) {
            (Some(r), Some((p, c))) if r == p => (r, c),
            (Some(r), Some(_)) => (r, 0.0),
            (Some(r), None) => (r, state.engine_state_s),
            (None, Some(p)) => p,
            (None, None) => (state.engine_on, state.engine_state_s),
        };
        VehicleState {
            engine_on: on,
            engine_state_s: clock,
            ..state
        }
    }

    fn replan(
        &mut self,
        previous_segment: Option<usize>,
        segment: usize,
        t: f64,
        state: VehicleState,
        observer: &mut dyn Observer,
    ) -> Command {
        let soc_target = *self.soc_target.get_or_insert(state.soc);
        let remaining = self.targets.remaining(segment);
        let count = HORIZON_SEGMENTS.min(remaining).max(1);
        self.recon
            .segments_ahead(self.segment_length_m, count, &mut self.horizon);
        let (max_mps, coast) =
            self.targets
                .ahead(segment, count, &mut self.ahead, &mut self.dwell_ahead);
        let obs = Observation {
            state,
            segment,
            position_m: segment as f64 * self.segment_length_m,
            segment_length_m: self.segment_length_m,
            horizon: &self.horizon,
            targets_mps: &self.ahead,
            dwell_s: &self.dwell_ahead,
            max_speed_mps: max_mps,
            coast,
            soc_target,
            trip_ends_in_horizon: remaining <= HORIZON_SEGMENTS,
        };
        let known = self.recon.known_ahead_m();
        let stalled = known < self.segment_length_m - 1e-6;
        observer.segment(
            t,
            segment,
            &self.horizon,
            &self.previous_horizon,
            previous_segment,
            NodeTarget {
                speed_mps: self.targets.node(segment).unwrap_or(state.speed_mps),
                dwell_s: self.targets.dwell_at_node(segment),
            },
        );
        if stalled {
            observer.log(
                t,
                Level::Warning,
                format!(
                    "segment {segment}: horizon stalled ({known:.0} m known ahead); rule-based fallback"
                ),
            );
        }
        let (d, name) = if stalled {
            self.stats.fallback_segments += 1;
            (self.fallback.decide(&obs), "rule-based")
        } else {
            let d = self.abc.decide(&obs);
            self.note_threads(t, segment, observer);
            (d, "abc")
        };
        self.stats.replans += 1;
        self.stats.deadline_misses += d.deadline_missed as u64;
        let first = hev_model::Segment {
            length_m: self.segment_length_m,
            grade: self.horizon.first().copied().flatten().unwrap_or(0.0),
            target_speed_mps: self.ahead.first().copied().unwrap_or(state.speed_mps),
            max_speed_mps: max_mps.max(self.ahead.first().copied().unwrap_or(0.0)),
            coast,
            dwell_s: self.dwell_ahead.first().copied().unwrap_or(0.0),
        };
        let next = self.vehicle.step(&state, d.demand, &first).next;
        self.engine = Some((segment + 1, next.engine_on, next.engine_state_s));
        let cmd = Command {
            segment,
            t,
            demand: d.demand,
            controller: name,
            solve_time_ms: d.solve_time_s * 1e3,
            deadline_ms: d.deadline_s * 1e3,
            deadline_missed: d.deadline_missed,
            known_ahead_m: known,
        };
        observer.command(t, &cmd);
        if d.deadline_missed {
            observer.log(
                t,
                Level::Warning,
                format!(
                    "segment {segment}: replan took {:.1} ms, deadline {:.1} ms; previous plan applied",
                    cmd.solve_time_ms, cmd.deadline_ms
                ),
            );
        }
        std::mem::swap(&mut self.previous_horizon, &mut self.horizon);
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ehorizon::{Provider, ProviderConfig, Scenario, ScenarioParams};

    /// Everything an observer is told, in order.
    #[derive(Default)]
    struct Log {
        frames: usize,
        states: Vec<usize>,
        segments: Vec<(usize, NodeTarget)>,
        commands: Vec<Command>,
        notes: Vec<(Level, String)>,
    }

    impl Observer for Log {
        fn frame(&mut self, _t: f64, _next: usize, _m: &Message) {
            self.frames += 1;
        }
        fn state(&mut self, row: &StateRow) {
            self.states.push(row.segment);
        }
        fn segment(
            &mut self,
            _t: f64,
            segment: usize,
            _h: &[Option<f64>],
            _p: &[Option<f64>],
            _ps: Option<usize>,
            node: NodeTarget,
        ) {
            self.segments.push((segment, node));
        }
        fn command(&mut self, _t: f64, c: &Command) {
            self.commands.push(*c);
        }
        fn log(&mut self, _t: f64, level: Level, message: String) {
            self.notes.push((level, message));
        }
    }

    fn supervisor(targets: Targets) -> Supervisor {
        let vehicle = Vehicle::ioniq().unwrap();
        let abc = RecedingAbcConfig {
            warm_max_evaluations: Some(2000),
            ..Default::default()
        };
        Supervisor::new(
            &vehicle,
            RuleBasedParams::default(),
            targets,
            50.0,
            abc,
            None,
        )
    }

    fn state(position_m: f64) -> StateReport {
        StateReport {
            position_m,
            speed_mps: 19.4,
            soc: 0.6,
            gear: 5,
            engine_on: None,
        }
    }

    /// Feeds the provider's messages for the car at `position_m`.
    fn feed(s: &mut Supervisor, p: &mut Provider, position_m: f64, log: &mut Log) {
        let mut out = Vec::new();
        p.advance(position_m, 19.4, &mut out);
        for m in &out {
            s.frame(0.0, m, log);
        }
    }

    #[test]
    fn without_a_horizon_the_rule_based_fallback_decides_and_says_so() {
        let mut s = supervisor(Targets::Constant(19.4));
        let mut log = Log::default();
        let c = s.state(0.0, &state(0.0), &mut log).unwrap().unwrap();
        assert_eq!(c.controller, "rule-based");
        assert_eq!(c.known_ahead_m, 0.0);
        assert_eq!(s.stats().fallback_segments, 1);
        assert!(log
            .notes
            .iter()
            .any(|(l, m)| *l == Level::Warning && m.contains("horizon stalled")));
    }

    #[test]
    fn with_the_horizon_known_the_abc_replans_once_per_segment() {
        let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
        let mut p = Provider::new(&route, ProviderConfig::default()).unwrap();
        let mut s = supervisor(Targets::Constant(19.4));
        let mut log = Log::default();
        let mut commands = 0;
        for k in 0..6 {
            let x = 25.0 * k as f64;
            feed(&mut s, &mut p, x, &mut log);
            if let Some(c) = s.state(x, &state(x), &mut log).unwrap() {
                assert_eq!(c.controller, "abc", "segment {}", c.segment);
                assert!(c.known_ahead_m >= 50.0);
                assert!((-1.0..=1.0).contains(&c.demand));
                commands += 1;
            }
        }
        // Positions 0, 25, …, 125 m lie on segments 0, 0, 1, 1, 2, 2.
        assert_eq!(commands, 3);
        assert_eq!(log.states, [0, 0, 1, 1, 2, 2]);
        assert_eq!(log.commands.len(), 3);
        assert_eq!(
            log.segments.iter().map(|s| s.0).collect::<Vec<_>>(),
            [0, 1, 2]
        );
        assert!(log.frames > 0);
        assert_eq!(s.stats().replans, 3);
        assert_eq!(s.stats().fallback_segments, 0);
        assert_eq!(s.last_segment(), Some(2));
    }

    #[test]
    fn impossible_states_are_refused_counted_and_the_loop_goes_on() {
        let mut s = supervisor(Targets::Constant(19.4));
        let mut log = Log::default();
        let bad = [
            StateReport {
                position_m: f64::NAN,
                ..state(0.0)
            },
            StateReport {
                position_m: -1.0,
                ..state(0.0)
            },
            StateReport {
                speed_mps: 1e9,
                ..state(0.0)
            },
            StateReport {
                soc: 60.0,
                ..state(0.0)
            },
            StateReport {
                gear: 0,
                ..state(0.0)
            },
            StateReport {
                gear: 99,
                ..state(0.0)
            },
        ];
        for b in &bad {
            let why = s.state(0.0, b, &mut log).unwrap_err();
            assert!(!why.is_empty());
        }
        assert_eq!(s.stats().bad_states, bad.len() as u64);
        assert!(log.states.is_empty(), "a refused state is not recorded");
        assert_eq!(s.last_segment(), None);
        assert!(s.state(0.0, &state(0.0), &mut log).unwrap().is_some());
    }

    #[test]
    fn a_soc_given_in_percent_is_named_in_the_refusal() {
        let s = supervisor(Targets::Constant(19.4));
        let why = s
            .state_problem(&StateReport {
                soc: 61.0,
                ..state(0.0)
            })
            .unwrap();
        assert!(
            why.contains("soc = 61.0") && why.contains("fraction"),
            "{why}"
        );
    }

    #[test]
    fn profile_targets_hold_the_last_value_past_the_end_and_give_stops_per_node() {
        let t = Targets::Profile {
            target_mps: vec![10.0, 12.0, 14.0],
            dwell_s: vec![0.0, 30.0],
            max_mps: 20.0,
            coast: true,
        };
        let (mut v, mut d) = (Vec::new(), Vec::new());
        assert_eq!(t.ahead(1, 3, &mut v, &mut d), (20.0, true));
        assert_eq!(v, [14.0, 14.0, 14.0]);
        assert_eq!(d, [30.0, 0.0, 0.0]);
        assert_eq!(t.dwell_at_node(2), 30.0);
        assert_eq!(t.dwell_at_node(0), 0.0);
        assert_eq!(t.node(3), None);
        assert_eq!(t.remaining(0), 2);
        assert_eq!(Targets::Constant(15.0).limits(), (15.0, false));
    }

    #[test]
    fn the_engine_state_follows_the_prediction_until_the_car_contradicts_it() {
        let mut s = supervisor(Targets::Constant(19.4));
        s.engine = Some((3, true, 4.0));
        let base = VehicleState::new(19.4, 0.6, 5);
        let predicted = s.with_engine(3, None, base);
        assert!(predicted.engine_on && predicted.engine_state_s == 4.0);
        let contradicted = s.with_engine(3, Some(false), base);
        assert!(!contradicted.engine_on && contradicted.engine_state_s == 0.0);
        let other_segment = s.with_engine(4, None, base);
        assert_eq!(other_segment.engine_on, base.engine_on);
    }

    #[test]
    fn the_end_node_is_the_one_after_the_last_segment() {
        let mut s = supervisor(Targets::Profile {
            target_mps: vec![10.0, 11.0, 12.0, 13.0],
            dwell_s: vec![0.0, 0.0, 25.0],
            max_mps: 20.0,
            coast: false,
        });
        assert_eq!(s.end_node(), (None, 0.0));
        s.state(0.0, &state(110.0), &mut ()).unwrap();
        assert_eq!(s.end_node(), (Some(13.0), 25.0));
    }
}
