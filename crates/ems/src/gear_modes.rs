//! The engaged gear as DP modes.
//!
//! The step's gear choice has a shift inhibit (thesis §5.3.2.3): the car stays in its current
//! gear while the best gear is better by less than the hysteresis. So the next state depends on
//! the gear the car enters a segment in, and a DP that took every grid state in the nominal run's
//! gear valued states it could not be in: on the real car's descent that alone put DP 0.6 %
//! above the optimum (docs/results.md, "Where DP is not yet a bound").
//!
//! The entering gear matters only through the choice among the segment's candidate gears
//! ([`hev_model::PreparedSegment::candidate_gears`]): a gear that is not a candidate leaves the
//! choice to efficiency alone, as every other such gear does. And the gear a segment ends in is
//! one of its candidates. So a stage's modes are
//! - the gears the previous segment can end in that are candidates of this one, each its own
//!   mode;
//! - one mode for all the gears it can end in that are not (represented by the lowest of them);
//! - a single mode where this segment has one candidate (the entering gear cannot matter), and at
//!   the route's end (the terminal cost is SoC's alone).
//!
//! The candidates are those of the nominal run's speed, as DP's grid states' speeds are. A state
//! in a gear its stage has no mode for (the powertrain fell short of the nominal speed and the
//! gears were those of another speed) maps to the mode of the nearest gear.

use serde::{Deserialize, Serialize};

/// Whether DP carries the engaged gear in its state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DpGear {
    /// The gear is a DP coordinate ([`GearModes::propagate`]): DP is optimal on the model
    /// (within the SoC grid).
    #[default]
    Carried,
    /// The grid states take the nominal run's gear: about a third of the modes, so a third of
    /// the time and memory, but DP may value states the car cannot be in (up to 0.6 % off on
    /// the real car's descent), so it is not a strict bound.
    Nominal,
}

/// One stage's gear modes.
#[derive(Debug, Clone, Copy, Default)]
struct Stage {
    /// The representative gear of each mode, 1-based.
    gears: [u8; hev_model::vehicle::MAX_GEARS],
    len: u8,
    /// The candidate mask of the stage's segment (0 at the route's end: one mode).
    candidates: u8,
    /// The mode standing for every gear that is not a candidate, if any.
    other: Option<u8>,
}

/// Per stage, the gears DP carries as modes.
#[derive(Debug, Clone, Default)]
pub struct GearModes {
    stages: Vec<Stage>,
    modes: usize,
}

impl GearModes {
    /// One mode everywhere: the grid states keep the nominal run's gear.
    pub fn nominal() -> Self {
        GearModes {
            stages: Vec::new(),
            modes: 1,
        }
    }

    /// The modes of a trip that enters segment 0 in `initial_gear` (1-based) over segments whose
    /// candidate masks at the nominal speed are `candidates` (bit g − 1: gear g).
    pub fn propagate(initial_gear: u8, candidates: &[u8]) -> Self {
        let mut possible = gear_bit(initial_gear).unwrap_or(1);
        let mut stages = Vec::with_capacity(candidates.len() + 1);
        for &c in candidates {
            stages.push(Self::stage(possible, c));
            possible = if c == 0 { possible } else { c };
        }
        stages.push(Self::stage(possible, 0));
        let modes = stages.iter().map(|s| usize::from(s.len)).max().unwrap_or(1);
        GearModes { stages, modes }
    }

    /// A stage entered in one of the `possible` gears whose segment chooses among `candidates`.
    fn stage(possible: u8, candidates: u8) -> Stage {
        let lowest = |mask: u8| mask.trailing_zeros() as u8 + 1;
        let mut s = Stage {
            candidates,
            ..Stage::default()
        };
        let push = |s: &mut Stage, gear: u8| {
            s.gears[usize::from(s.len)] = gear;
            s.len += 1;
        };
        if candidates.count_ones() <= 1 || possible.count_ones() <= 1 {
            push(&mut s, lowest(possible));
            // One mode: whatever gear arrives maps to it.
            s.candidates = 0;
            return s;
        }
        let own = possible & candidates;
        for g in 0..8u8 {
            if own & (1 << g) != 0 {
                push(&mut s, g + 1);
            }
        }
        let rest = possible & !candidates;
        if rest != 0 {
            s.other = Some(s.len);
            push(&mut s, lowest(rest));
        }
        s
    }

    /// The most modes a stage has.
    pub fn modes(&self) -> usize {
        self.modes
    }

    /// The number of modes at `stage` (modes 0..that are in use).
    pub fn modes_in_use(&self, stage: usize) -> usize {
        self.stages.get(stage).map_or(1, |s| usize::from(s.len))
    }

    /// The gear mode `mode` stands for at `stage` (None: the nominal run's gear).
    pub fn gear(&self, stage: usize, mode: usize) -> Option<u8> {
        let s = self.stages.get(stage)?;
        Some(s.gears[mode.min(usize::from(s.len) - 1)])
    }

    /// The mode that stands for a state in `gear` at `stage`.
    pub fn mode_of(&self, stage: usize, gear: u8) -> usize {
        let Some(s) = self.stages.get(stage) else {
            return 0;
        };
        let gears = &s.gears[..usize::from(s.len)];
        if gears.len() == 1 {
            return 0;
        }
        if let Some(k) = gears.iter().position(|&g| g == gear) {
            return k;
        }
        let candidate = gear_bit(gear).is_some_and(|b| s.candidates & b != 0);
        match s.other {
            Some(k) if !candidate => usize::from(k),
            _ => (0..gears.len())
                .min_by_key(|&k| gears[k].abs_diff(gear))
                .unwrap_or(0),
        }
    }
}

/// Gear `gear`'s bit in a candidate mask (bit g − 1: gear g; None: no such bit).
fn gear_bit(gear: u8) -> Option<u8> {
    1u8.checked_shl(u32::from(gear.max(1)) - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stage_carries_the_candidates_it_can_be_entered_in_and_one_mode_for_the_rest() {
        // Enter in 3rd; segment 0 chooses among 3rd–5th, segment 1 among 4th–6th.
        let m = GearModes::propagate(3, &[0b0001_1100, 0b0011_1000]);
        assert_eq!(m.modes_in_use(0), 1, "one possible gear");
        // Stage 1 is entered in 3rd, 4th or 5th: 4th and 5th are candidates, 3rd is not.
        assert_eq!(m.modes_in_use(1), 3);
        assert_eq!(m.gear(1, 0), Some(4));
        assert_eq!(m.gear(1, 1), Some(5));
        assert_eq!(m.gear(1, 2), Some(3));
        assert_eq!(m.mode_of(1, 5), 1);
        assert_eq!(m.mode_of(1, 3), 2);
        assert_eq!(m.mode_of(1, 2), 2, "a non-candidate is the 'other' mode");
        assert_eq!(
            m.mode_of(1, 6),
            1,
            "an unforeseen candidate maps to the nearest gear"
        );
        assert_eq!(m.modes_in_use(2), 1, "the route's end");
        assert_eq!(m.modes(), 3);
    }

    #[test]
    fn a_segment_with_one_candidate_needs_one_mode() {
        let m = GearModes::propagate(2, &[0b0000_0110, 0b0000_0001]);
        assert_eq!(m.modes_in_use(1), 1);
        assert_eq!(m.mode_of(1, 3), 0);
    }
}
