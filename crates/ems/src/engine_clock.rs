//! The engine's stop/start state as DP modes: on or off, and how long ago it switched.
//!
//! With stop/start the step depends on more than on/off: an engine started less than
//! `min_on_s` ago idles instead of stopping, one stopped less than `min_off_s` ago stays off if
//! the motor can drive alone, and at a stop it idles out its minimum on-time. A DP that took
//! every engine as switched long ago would plan starts for one segment and stops right after,
//! and its plan would pay for idling it never saw.
//!
//! So DP's engine modes are, per stage, a short list of (on/off, clock) representatives:
//! - mode 0 and 1: off and on, *settled* (the clock past every rule: it no longer matters);
//! - modes 2…: the *recent* states a plan can be in at that stage. They are found by propagating
//!   every switch along the nominal run's segment times: a switch k segments ago leaves the
//!   clock at the sum of those k moving times, and a stop idles out what is left of the minimum
//!   on-time, then stands off. A clock at or past its rule is settled.
//!
//! A state maps to the representative with its on/off and the nearest clock (settled when it is
//! past the rule, or when the stage has no recent representative of its kind — a charge at
//! SoC_min during a stop can leave such a clock). The speeds come from the nominal run, as DP's
//! other coordinates do.

use hev_model::vehicle::StopStart;
use hev_model::VehicleState;

/// Recent clocks closer than this are one representative, s.
const MERGE_S: f64 = 0.05;

/// Per stage, the recent (on/off, clock) representatives DP carries as modes 2, 3, ….
#[derive(Debug, Clone, Default)]
pub struct EngineModes {
    rules: Option<StopStart>,
    /// Stage 0..=N → its recent representatives (on, clock s), sorted.
    recent: Vec<Vec<(bool, f64)>>,
    modes: usize,
}

impl EngineModes {
    /// No stop/start: one mode, the engine always on.
    pub fn always_on() -> Self {
        EngineModes {
            rules: None,
            recent: Vec::new(),
            modes: 1,
        }
    }

    /// The modes of a trip from `initial` over segments whose nominal (moving time, stop at the
    /// end) are `times_s`, s: the segment's travel time without its stop, and the stop.
    pub fn propagate(rules: StopStart, initial: &VehicleState, times_s: &[(f64, f64)]) -> Self {
        let settle = |on: bool, clock: f64| -> Option<(bool, f64)> {
            (clock.is_finite() && rules.holds(on, clock)).then_some((on, clock.max(0.0)))
        };
        let mut recent = Vec::with_capacity(times_s.len() + 1);
        let mut now: Vec<(bool, f64)> = settle(initial.engine_on, initial.engine_state_s)
            .into_iter()
            .collect();
        for &(t, dwell) in times_s {
            let mut next = Vec::new();
            let settled = [(false, f64::INFINITY), (true, f64::INFINITY)];
            for &(on, clock) in now.iter().chain(&settled) {
                // Over the segment: stay, or switch (a recent start cannot stop).
                let mut moved = vec![(on, clock + t)];
                if !on || clock >= rules.min_on_s {
                    moved.push((!on, t));
                }
                for (on, clock) in moved {
                    let (on, clock) = if dwell > 0.0 {
                        after_stop(&rules, on, clock, dwell)
                    } else {
                        (on, clock)
                    };
                    if let Some(r) = settle(on, clock) {
                        next.push(r);
                    }
                }
            }
            recent.push(std::mem::replace(&mut now, merged(next)));
        }
        recent.push(now);
        let modes = 2 + recent.iter().map(Vec::len).max().unwrap_or(0);
        EngineModes {
            rules: Some(rules),
            recent,
            modes,
        }
    }

    /// Modes DP carries (the most any stage needs).
    pub fn modes(&self) -> usize {
        self.modes
    }

    /// How many modes stand for a state at `stage`: modes 0..that (the others are not computed).
    pub fn modes_in_use(&self, stage: usize) -> usize {
        2.min(self.modes) + self.recent.get(stage).map_or(0, Vec::len)
    }

    /// The on/off state and clock (s) of `mode` at `stage`.
    pub fn state(&self, stage: usize, mode: usize) -> (bool, f64) {
        let cap = hev_model::step_types::ENGINE_STATE_CAP_S;
        match (self.rules, mode) {
            (None, _) => (true, cap),
            (Some(_), 0 | 1) => (mode == 1, cap),
            (Some(_), m) => self
                .recent
                .get(stage)
                .and_then(|r| r.get(m - 2))
                .copied()
                .unwrap_or((true, cap)),
        }
    }

    /// The mode that stands for `state` at `stage`.
    pub fn mode_of(&self, stage: usize, state: &VehicleState) -> usize {
        let Some(rules) = self.rules else { return 0 };
        let (on, clock) = (state.engine_on, state.engine_state_s);
        let settled = usize::from(on);
        // Past the rule, or not a number (the step reads that as long ago): settled.
        if !rules.holds(on, clock) {
            return settled;
        }
        self.recent
            .get(stage)
            .into_iter()
            .flatten()
            .enumerate()
            .filter(|(_, r)| r.0 == on)
            .min_by(|a, b| (a.1 .1 - clock).abs().total_cmp(&(b.1 .1 - clock).abs()))
            .map_or(settled, |(k, _)| 2 + k)
    }
}

/// The on/off state and clock after a stop of `dwell` s that the engine enters `on` with `clock`
/// (as the model's step: a recent start idles out its minimum on-time, then the engine stops).
fn after_stop(rules: &StopStart, on: bool, clock: f64, dwell: f64) -> (bool, f64) {
    if !on {
        return (false, clock + dwell);
    }
    let idle = rules.idle_at_stop_s(clock, dwell);
    if idle < dwell {
        (false, dwell - idle)
    } else {
        (true, clock + dwell)
    }
}

/// `states` sorted, with clocks within [`MERGE_S`] of each other (same on/off) made one.
fn merged(mut states: Vec<(bool, f64)>) -> Vec<(bool, f64)> {
    states.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut out: Vec<(bool, f64)> = Vec::with_capacity(states.len());
    for s in states {
        match out.last() {
            Some(l) if l.0 == s.0 && s.1 - l.1 < MERGE_S => {}
            _ => out.push(s),
        }
    }
    out
}
