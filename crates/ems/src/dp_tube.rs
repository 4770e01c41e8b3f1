//! Iterative DP: a whole-route DP plan solved again on a finer SoC grid in a tube around it.
//!
//! DP interpolates its cost-to-go linearly between SoC grid points. Where that cost-to-go jumps
//! (an engine start that a slightly lower SoC cannot avoid, e.g. a trip that must end at SoC_min),
//! the interpolation smears the jump over a grid cell, and the smear grows by about a cell per
//! stage backwards: states just above the jump look dearer than they are, and the plan keeps a
//! margin from it that costs fuel. On the real car's descent (SoC 60 %, SoC_min 60 %) DP on 1601
//! points kept 0.07 %-points more charge than the colony's plan and burnt 0.17 % more; a finer
//! grid alone did not converge (401 / 801 / 1601 / 3201 points: 54.23 / 54.42 / 54.30 /
//! 54.28 g). A tube of ±0.2 %-points around the plan on 81 points (0.005 %-point spacing), then
//! one of ±0.1 %-points, find the colony's plan (54.23 g after one pass, 54.21 g after two), each
//! pass at about an eighth of a 401-point solve's time.
//!
//! Each pass re-centres on the best plan so far and halves the tube. A pass's plan is kept only
//! if its real cost (the forward pass re-simulates the model) is lower, so refining never makes
//! DP worse.

use abc_opt::dp::DpError;
use abc_opt::{ConvergencePoint, DpWorkspace, DynamicProgramming, Problem, Solution};
use serde::{Deserialize, Serialize};

use crate::hev_problem::{DpGrid, HevProblem};

/// How a DP plan is refined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TubeRefinement {
    /// Passes after the whole-window solve (0: none).
    pub passes: usize,
    /// SoC grid points across the tube.
    pub points: usize,
    /// The first pass' tube reaches this far either side of the plan, SoC fraction; each pass
    /// halves it.
    pub half_width: f64,
}

impl Default for TubeRefinement {
    fn default() -> Self {
        TubeRefinement {
            passes: 2,
            points: 81,
            half_width: 0.002,
        }
    }
}

impl TubeRefinement {
    /// No refinement: the whole-window solve alone.
    pub fn none() -> Self {
        TubeRefinement {
            passes: 0,
            ..Default::default()
        }
    }
}

/// The SoC at every stage (0..=N) when `problem` is driven by `controls`.
pub fn soc_trajectory(problem: &HevProblem<'_>, controls: &[f64]) -> Vec<f64> {
    let mut s = problem.initial_state();
    let mut socs = Vec::with_capacity(controls.len() + 1);
    socs.push(s.soc);
    for (i, &u) in controls.iter().enumerate() {
        s = problem.transition(i, &s, u).next;
        socs.push(s.soc);
    }
    socs
}

/// `coarse` (a DP solution of `problem`, whose gear is carried as `grid` says) refined by
/// `refine`'s passes, each solved by `solver` in `workspace` (a pass that keeps its whole table
/// reuses the memory of the pass before it, [`DpWorkspace`]); `progress(pass, passes, done,
/// total)` tells each pass' DP progress. Each pass re-grids `problem` itself rather than a
/// copy: a long route's problem holds a preparation per segment (16 MB on the 805 km cycle),
/// which a copy would add to what the passes hold.
pub fn refine(
    mut problem: HevProblem<'_>,
    grid: DpGrid,
    coarse: Solution,
    refine: TubeRefinement,
    solver: DynamicProgramming,
    workspace: &mut DpWorkspace,
    progress: &mut dyn FnMut(usize, usize, usize, usize),
) -> Result<Solution, DpError> {
    let mut best = coarse;
    let mut half_width = refine.half_width;
    for pass in 0..refine.passes {
        problem = problem.with_dp(DpGrid {
            soc_points: refine.points,
            ..grid
        });
        // The layers of the solve before that this pass may not hold (beyond the memory limit,
        // or all where it checkpoints) are released before the trajectory is driven.
        solver.fit_workspace(&problem, workspace);
        // The next states do not depend on DP's grid: the same trajectory from any pass'.
        let tube: Vec<(f64, f64)> = soc_trajectory(&problem, &best.controls)
            .iter()
            .map(|&soc| (soc - half_width, soc + half_width))
            .collect();
        problem = problem.with_dp_tube(&tube);
        let mut pass_progress = |done, total| progress(pass, refine.passes, done, total);
        let mut s = solver.solve_in(&problem, workspace, &mut pass_progress)?;
        // Whichever plan is kept, it took every solve so far.
        let evaluations = best.evaluations + s.evaluations;
        let wall_time_s = best.wall_time_s + s.wall_time_s;
        if s.feasible && s.cost < best.cost {
            s.convergence = std::mem::take(&mut best.convergence);
            best = s;
        }
        best.evaluations = evaluations;
        best.wall_time_s = wall_time_s;
        best.convergence.push(ConvergencePoint {
            iteration: pass as u32 + 1,
            evaluations,
            best_cost: best.cost,
        });
        half_width *= 0.5;
    }
    Ok(best)
}
