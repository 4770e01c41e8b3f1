//! Dynamic programming over the whole route (known in advance): the global optimum on the same
//! model and lattice, within SoC-grid resolution — the yardstick for every other controller. The
//! whole-window solve is refined by tube passes on a finer grid around its plan
//! ([`crate::dp_tube`]), which find what the coarse grid's interpolation smears.

use abc_opt::{DpWorkspace, DynamicProgramming, Solution};
use hev_model::{Segment, Vehicle, VehicleState};

use crate::controller::{Controller, Decision, Observation};
use crate::dp_tube::TubeRefinement;
use crate::hev_problem::{DemandLattice, DpGrid, HevProblem};

/// SoC grid points DP uses by default (0.15 %-point spacing over a 20–80 % window; converged
/// within 0.05 % against 801 points on three of the four scenarios, docs/results.md).
pub const DEFAULT_DP_GRID: usize = 401;

pub struct DpController {
    plan: Vec<f64>,
    pub solution: Solution,
    /// How the whole-window solve kept its value layers in the memory limit.
    pub storage: abc_opt::dp::TableStorage,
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
        Self::plan_refined(
            vehicle,
            segments,
            initial,
            soc_target,
            lattice,
            grid,
            TubeRefinement::default(),
            DynamicProgramming::default(),
            &mut DpWorkspace::new(),
            &mut |_, _| {},
        )
    }

    /// [`Self::plan`], the whole-window solve refined in a tube around its plan as `refine`
    /// says ([`crate::dp_tube`]; `plan` takes the default), every solve with `solver`'s memory
    /// settings and in `workspace` (kept from earlier plans, and keeping this one's memory for
    /// the next, [`DpWorkspace`]: a process that plans route after route is spared mapping
    /// each plan's memory afresh; the same plan whatever it holds), telling
    /// `progress(done, total)` as the solves go (long routes): every pass counts, the
    /// whole-window solve's stages weighted by its grid size against a tube pass'.
    #[allow(clippy::too_many_arguments)]
    pub fn plan_refined(
        vehicle: &Vehicle,
        segments: Vec<Segment>,
        initial: VehicleState,
        soc_target: f64,
        lattice: DemandLattice,
        grid: DpGrid,
        refine: TubeRefinement,
        solver: DynamicProgramming,
        workspace: &mut DpWorkspace,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self, abc_opt::dp::DpError> {
        let problem = HevProblem::new(vehicle, segments, initial, soc_target, lattice.lattice())
            .with_objective(crate::hev_problem::Objective::CorrectedInBand)
            .with_dp(grid)
            .with_prepared(Default::default());
        // Work in grid points × stages: a pass' work is its points against the coarse grid's.
        let (coarse_w, pass_w) = (grid.soc_points.max(2), refine.points.max(2));
        let all = coarse_w + refine.passes * pass_w;
        let scaled = |w: usize, offset: usize, done: usize, total: usize| {
            let total = total.max(1);
            ((offset * total + w * done) / all, total)
        };
        let storage = solver.storage(&problem);
        let coarse = solver.solve_in(&problem, workspace, &mut |d, t| {
            let (d, t) = scaled(coarse_w, 0, d, t);
            progress(d, t)
        })?;
        let solution = crate::dp_tube::refine(
            problem,
            grid,
            coarse,
            refine,
            solver,
            workspace,
            &mut |pass, _, d, t| {
                let (d, t) = scaled(pass_w, coarse_w + pass * pass_w, d, t);
                progress(d, t)
            },
        )?;
        Ok(DpController {
            plan: solution.controls.clone(),
            solution,
            storage,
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
