//! The control lattice: u = min + k·step for k in 0..levels, with a slew limit between stages.

use serde::{Deserialize, Serialize};

/// A control lattice with an optional slew limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lattice {
    pub min: f64,
    pub step: f64,
    pub levels: usize,
    /// Most lattice steps between consecutive stages (None: any jump).
    pub slew: Option<usize>,
    /// Level applied before stage 0, constraining stage 0 by the slew (None: stage 0 is free).
    pub initial_level: Option<usize>,
}

/// Why a lattice was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LatticeError {
    #[error("lattice {field} = {value}: {reason}")]
    Bad {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

impl Lattice {
    /// A lattice over [min, max] with `step` (max − min must be a whole number of steps).
    pub fn new(min: f64, max: f64, step: f64, slew: Option<usize>) -> Result<Self, LatticeError> {
        let bad = |field, value, reason| {
            Err(LatticeError::Bad {
                field,
                value,
                reason,
            })
        };
        if !(step.is_finite() && step > 0.0) {
            return bad("step", step, "must be positive");
        }
        if !(min.is_finite() && max.is_finite() && max >= min) {
            return bad("max", max, "must be finite and not below min");
        }
        let n = (max - min) / step;
        if (n - n.round()).abs() > 1e-6 || n.round() > 65_000.0 {
            return bad(
                "step",
                step,
                "(max − min) must be a whole number of steps (at most 65000)",
            );
        }
        if slew == Some(0) {
            return bad("slew", 0.0, "must be at least one step");
        }
        Ok(Lattice {
            min,
            step,
            levels: n.round() as usize + 1,
            slew,
            initial_level: None,
        })
    }

    /// Control value of level `k`.
    #[inline]
    pub fn value(&self, k: usize) -> f64 {
        self.min + k as f64 * self.step
    }

    /// Nearest level to a control value (clamped).
    pub fn level_of(&self, u: f64) -> usize {
        (((u - self.min) / self.step).round().max(0.0) as usize).min(self.levels - 1)
    }

    /// Highest level index.
    pub fn top(&self) -> usize {
        self.levels - 1
    }

    /// Allowed levels at a stage whose predecessor level is `prev` (None: unconstrained), inclusive.
    #[inline]
    pub fn window(&self, prev: Option<usize>) -> (usize, usize) {
        match (prev, self.slew) {
            (Some(p), Some(k)) => (p.saturating_sub(k), (p + k).min(self.top())),
            _ => (0, self.top()),
        }
    }

    /// Whether a level path respects the slew limit (including the initial level).
    pub fn admissible(&self, levels: &[u16]) -> bool {
        let mut prev = self.initial_level;
        for &l in levels {
            let (lo, hi) = self.window(prev);
            if (l as usize) < lo || (l as usize) > hi {
                return false;
            }
            prev = Some(l as usize);
        }
        true
    }

    /// Makes a path admissible by clamping each level into the window of its (clamped)
    /// predecessor, from stage `from` on. Returns the first stage that changed (or None).
    pub fn clamp_forward(&self, levels: &mut [u16], from: usize) -> Option<usize> {
        let mut first = None;
        let mut prev = if from == 0 {
            self.initial_level
        } else {
            Some(levels[from - 1] as usize)
        };
        for (i, l) in levels.iter_mut().enumerate().skip(from) {
            let (lo, hi) = self.window(prev);
            let c = (*l as usize).clamp(lo, hi) as u16;
            if c != *l {
                *l = c;
                first.get_or_insert(i);
            }
            prev = Some(c as usize);
        }
        first
    }

    /// Number of admissible paths over `stages` (saturating), for sizing exhaustive searches.
    pub fn path_count(&self, stages: usize) -> u128 {
        let mut counts: Vec<u128> = (0..self.levels)
            .map(|l| {
                let (lo, hi) = self.window(self.initial_level);
                u128::from(l >= lo && l <= hi)
            })
            .collect();
        for _ in 1..stages {
            let mut next = vec![0u128; self.levels];
            for (l, c) in counts.iter().enumerate() {
                let (lo, hi) = self.window(Some(l));
                for n in next.iter_mut().take(hi + 1).skip(lo) {
                    *n = n.saturating_add(*c);
                }
            }
            counts = next;
        }
        counts.iter().fold(0u128, |a, &c| a.saturating_add(c))
    }
}
