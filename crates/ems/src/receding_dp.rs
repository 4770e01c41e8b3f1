//! Receding-horizon dynamic programming: at every segment, DP over exactly the horizon the ABC
//! sees (the contiguous known part, ≤ 160 segments), from the measured state, ending at the SoC
//! target; the first segment is applied. It separates the optimiser's quality (abc vs rh-dp: the
//! same information, a near-exact solver) from the value of the horizon (rh-dp vs dp, which knows
//! the whole route).
//!
//! A yardstick, not a product: a replan takes far longer than the ABC's (the latency is reported
//! the same way), and a replan that overruns the segment's deadline is still applied (counted as
//! a miss), so that the result shows what the information is worth, not what the clock allowed.

use std::time::Instant;

use abc_opt::{DpWorkspace, DynamicProgramming};
use hev_model::Vehicle;

use crate::controller::{Controller, Decision, Observation};
use crate::hev_problem::{known_horizon, DemandLattice, DpGrid, HevProblem, HorizonEnd};

/// SoC grid of each horizon's DP (0.3 %-point spacing over a 20–80 % window; coarser than the
/// full-route DP's, to keep a replan near a second).
pub const RH_DP_GRID: usize = 201;

/// Receding-horizon DP settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecedingDpConfig {
    pub lattice: DemandLattice,
    /// Longest horizon planned, segments (as the ABC).
    pub max_segments: usize,
    /// Each horizon's DP grid (the gear carried by default, as the whole-route DP's).
    pub grid: DpGrid,
    /// Fixed deadline per replan, s (None: the segment's travel time); for reporting only.
    pub deadline_s: Option<f64>,
}

impl Default for RecedingDpConfig {
    fn default() -> Self {
        RecedingDpConfig {
            lattice: DemandLattice::default(),
            max_segments: 160,
            grid: DpGrid::soc(RH_DP_GRID),
            deadline_s: None,
        }
    }
}

pub struct RecedingDp {
    vehicle: Vehicle,
    cfg: RecedingDpConfig,
    /// The level applied last (the slew limit holds across replans).
    applied: Option<usize>,
    plan: Vec<u16>,
    grades: Vec<f64>,
    prepared: crate::hev_problem::Preparation,
    /// The last replan's DP memory, for the next (about the same size): no page faults.
    workspace: DpWorkspace,
}

impl RecedingDp {
    pub fn new(vehicle: Vehicle, cfg: RecedingDpConfig) -> Self {
        RecedingDp {
            vehicle,
            cfg,
            applied: None,
            plan: Vec::new(),
            grades: Vec::with_capacity(cfg.max_segments),
            prepared: crate::hev_problem::Preparation::with_capacity(cfg.max_segments),
            workspace: DpWorkspace::new(),
        }
    }
}

impl Controller for RecedingDp {
    fn name(&self) -> &str {
        "rh-dp"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let t0 = Instant::now();
        let mut lattice = self.cfg.lattice.lattice();
        lattice.initial_level = self.applied;
        let deadline = self
            .cfg
            .deadline_s
            .unwrap_or(obs.segment_length_m / obs.state.speed_mps.max(1.0));
        let mut segments = Vec::new();
        known_horizon(obs, self.cfg.max_segments, &mut self.grades, &mut segments);
        if segments.is_empty() {
            // Nothing known ahead: the previous plan's next action.
            let level = self
                .plan
                .get(1)
                .copied()
                .map(usize::from)
                .or(self.applied)
                .unwrap_or(lattice.level_of(0.0));
            self.plan = self.plan.get(1..).map(<[u16]>::to_vec).unwrap_or_default();
            self.applied = Some(level);
            return Decision {
                demand: lattice.value(level),
                deadline_s: deadline,
                solve_time_s: t0.elapsed().as_secs_f64(),
                ..Default::default()
            };
        }
        let end = HorizonEnd::of(obs, segments.len());
        let mut problem =
            HevProblem::new(&self.vehicle, segments, obs.state, obs.soc_target, lattice)
                .with_horizon_end(end)
                .with_dp(self.cfg.grid)
                .with_prepared(std::mem::take(&mut self.prepared));
        let solved =
            DynamicProgramming::default().solve_in(&problem, &mut self.workspace, &mut |_, _| {});
        self.prepared = problem.take_prepared();
        let elapsed = t0.elapsed().as_secs_f64();
        let Ok(sol) = solved else {
            // A horizon of at most 160 segments always fits; keep driving regardless.
            let level = self.applied.unwrap_or(lattice.level_of(0.0));
            return Decision {
                demand: lattice.value(level),
                solve_time_s: elapsed,
                deadline_s: deadline,
                ..Default::default()
            };
        };
        let level = usize::from(sol.levels[0]);
        self.plan.clear();
        self.plan.extend_from_slice(&sol.levels);
        self.applied = Some(level);
        Decision {
            demand: lattice.value(level),
            plan: sol.controls,
            plan_cost_g: sol.cost,
            solve_time_s: elapsed,
            deadline_s: deadline,
            deadline_missed: elapsed > deadline,
            evaluations: sol.evaluations,
        }
    }
}
