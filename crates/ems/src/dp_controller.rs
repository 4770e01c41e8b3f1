//! Dynamic programming over the whole route (known in advance): the global optimum on the same
//! model and lattice, within SoC-grid resolution — the yardstick for every other controller.

use abc_opt::{DynamicProgramming, Solution};
use hev_model::{Segment, Vehicle, VehicleState};

use crate::controller::{Controller, Decision, Observation};
use crate::hev_problem::{DemandLattice, DpGrid, HevProblem};

/// SoC grid points DP uses by default (0.15 %-point spacing over a 20–80 % window; converged
/// within 0.05 % against 801 points on three of the four scenarios, docs/results.md).
pub const DEFAULT_DP_GRID: usize = 401;

pub struct DpController {
    plan: Vec<f64>,
    pub solution: Solution,
}

impl DpController {
    /// Solves the whole route before driving it.
    pub fn plan(
        vehicle: &Vehicle,
        segments: Vec<Segment>,
        initial: VehicleState,
        soc_target: f64,
        lattice: DemandLattice,
        grid: DpGrid,
    ) -> Result<Self, abc_opt::dp::DpError> {
        Self::plan_with_progress(
            vehicle,
            segments,
            initial,
            soc_target,
            lattice,
            grid,
            &mut |_, _| {},
        )
    }

    /// [`Self::plan`], telling `progress(done, total)` as the solve goes (long routes).
    pub fn plan_with_progress(
        vehicle: &Vehicle,
        segments: Vec<Segment>,
        initial: VehicleState,
        soc_target: f64,
        lattice: DemandLattice,
        grid: DpGrid,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self, abc_opt::dp::DpError> {
        let problem = HevProblem::new(vehicle, segments, initial, soc_target, lattice.lattice())
            .with_objective(crate::hev_problem::Objective::CorrectedInBand)
            .with_dp(grid)
            .with_prepared(Vec::new());
        let solution = DynamicProgramming::default().solve_with_progress(&problem, progress)?;
        Ok(DpController {
            plan: solution.controls.clone(),
            solution,
        })
    }
}

impl Controller for DpController {
    fn name(&self) -> &str {
        "dp"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let demand = self.plan.get(obs.segment).copied().unwrap_or(0.0);
        Decision {
            demand,
            plan: crate::controller::plan_ahead(&self.plan, obs),
            plan_cost_g: self.solution.cost,
            ..Default::default()
        }
    }
}
