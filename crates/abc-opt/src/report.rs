//! What every optimiser reports.

use serde::{Deserialize, Serialize};

/// Best cost after an iteration (or a search milestone).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConvergencePoint {
    pub iteration: u32,
    /// Transitions evaluated so far.
    pub evaluations: u64,
    pub best_cost: f64,
}

/// An optimiser's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// Lattice level per stage.
    pub levels: Vec<u16>,
    /// Control value per stage.
    pub controls: Vec<f64>,
    /// Total cost including terminal cost and infeasibility penalties.
    pub cost: f64,
    pub feasible: bool,
    /// Transitions evaluated (one per stage simulated).
    pub evaluations: u64,
    pub wall_time_s: f64,
    pub convergence: Vec<ConvergencePoint>,
}

impl Solution {
    /// No stages, nothing evaluated: a buffer for [`crate::Abc::solve_into`].
    pub fn empty() -> Self {
        Solution {
            levels: Vec::new(),
            controls: Vec::new(),
            cost: 0.0,
            feasible: true,
            evaluations: 0,
            wall_time_s: 0.0,
            convergence: Vec::new(),
        }
    }

    /// Evaluations needed to first reach a cost at or below `target` (None if never).
    pub fn evaluations_to_reach(&self, target: f64) -> Option<u64> {
        self.convergence
            .iter()
            .find(|c| c.best_cost <= target)
            .map(|c| c.evaluations)
    }
}
