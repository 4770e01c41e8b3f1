//! Dynamic programming over a discretised state, with the problem's own transition.
//!
//! The problem names one continuous coordinate of its state to discretise (for a hybrid: SoC) and
//! gives, for each stage and grid point, a representative full state (the other components, e.g.
//! speed and gear, from a nominal trajectory). The value function J_i(x, u_prev) is computed by
//! backward recursion with the cost-to-go linearly interpolated in x; the previous control is part
//! of the DP state, so the slew limit is honoured exactly. A forward pass then re-simulates from
//! the true initial state, choosing at each stage the control that minimises stage cost plus
//! interpolated cost-to-go, so the returned path is feasible under the real model and its cost is
//! the real cost. Optimal within grid resolution (and exact when states fall on grid points).
//!
//! Memory: (N+1) × L_prev × G values of 8 bytes, where L_prev is the number of levels when a slew
//! limit applies (else 1) and G the grid size; checked against `memory_limit_bytes` before running.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::problem::{Problem, INFEASIBLE_PENALTY};
use crate::report::{ConvergencePoint, Solution};

/// What DP needs beyond [`Problem`].
pub trait DpProblem: Problem {
    /// Number of grid points of the discretised coordinate.
    fn grid_len(&self) -> usize;
    /// A full state at `stage` (0..=N) whose coordinate is grid point `j`.
    fn grid_state(&self, stage: usize, j: usize) -> Self::State;
    /// The coordinate of `state` at `stage`, in fractional grid units (clamped by the caller).
    fn grid_position(&self, stage: usize, state: &Self::State) -> f64;
}

/// Dynamic programming settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DynamicProgramming {
    pub memory_limit_bytes: usize,
}

impl Default for DynamicProgramming {
    fn default() -> Self {
        DynamicProgramming {
            memory_limit_bytes: 1 << 30,
        }
    }
}

/// Why DP refused to run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DpError {
    #[error("value table needs {need} bytes, limit is {limit} (stages × levels × grid × 8)")]
    TooLarge { need: usize, limit: usize },
    #[error("grid needs at least 2 points, has {0}")]
    Grid(usize),
}

#[inline]
fn interp(row: &[f64], x: f64) -> f64 {
    let g = row.len();
    let x = x.clamp(0.0, (g - 1) as f64);
    let i = (x.floor() as usize).min(g - 2);
    let f = x - i as f64;
    row[i] + f * (row[i + 1] - row[i])
}

impl DynamicProgramming {
    /// Bytes the value table of `p` needs.
    pub fn table_bytes<P: DpProblem>(p: &P) -> usize {
        let lat = p.lattice();
        let lp = if lat.slew.is_some() { lat.levels } else { 1 };
        (p.stages() + 1) * lp * p.grid_len() * 8
    }

    pub fn solve<P: DpProblem>(&self, p: &P) -> Result<Solution, DpError> {
        let t0 = Instant::now();
        let n = p.stages();
        let lat = *p.lattice();
        let g = p.grid_len();
        if g < 2 {
            return Err(DpError::Grid(g));
        }
        let need = Self::table_bytes(p);
        if need > self.memory_limit_bytes {
            return Err(DpError::TooLarge {
                need,
                limit: self.memory_limit_bytes,
            });
        }
        let l = lat.levels;
        let lp = if lat.slew.is_some() { l } else { 1 };
        let stride = lp * g;
        // j[i][prev][x]
        let mut j = vec![0.0f64; (n + 1) * stride];
        {
            let last = &mut j[n * stride..];
            for x in 0..g {
                let v = p.terminal_cost(&p.grid_state(n, x));
                for prev in 0..lp {
                    last[prev * g + x] = v;
                }
            }
        }
        let mut evals: u64 = 0;
        for i in (0..n).rev() {
            let (head, tail) = j.split_at_mut((i + 1) * stride);
            let next = &tail[..stride];
            let cur = &mut head[i * stride..];
            // For each grid point: q[u] = stage cost + cost-to-go; then J[prev] = min over window.
            let cols: Vec<Vec<f64>> = (0..g)
                .into_par_iter()
                .map(|x| {
                    let s = p.grid_state(i, x);
                    let q: Vec<f64> = (0..l)
                        .map(|u| {
                            let t = p.transition(i, &s, lat.value(u));
                            let pos = p.grid_position(i + 1, &t.next);
                            let row = &next[(if lp > 1 { u } else { 0 }) * g..][..g];
                            t.cost
                                + if t.feasible { 0.0 } else { INFEASIBLE_PENALTY }
                                + interp(row, pos)
                        })
                        .collect();
                    (0..lp)
                        .map(|prev| {
                            let (lo, hi) = lat.window(if lp > 1 { Some(prev) } else { None });
                            q[lo..=hi].iter().cloned().fold(f64::INFINITY, f64::min)
                        })
                        .collect()
                })
                .collect();
            for (x, col) in cols.iter().enumerate() {
                for (prev, v) in col.iter().enumerate() {
                    cur[prev * g + x] = *v;
                }
            }
            evals += (g * l) as u64;
        }
        // Forward pass on the true state.
        let mut s = p.initial_state();
        let mut prev = lat.initial_level;
        let mut levels = Vec::with_capacity(n);
        let mut cost = 0.0;
        let mut feasible = true;
        for i in 0..n {
            let (lo, hi) = lat.window(prev);
            let next = &j[(i + 1) * stride..][..stride];
            let mut best = (f64::INFINITY, lo, None);
            for u in lo..=hi {
                let t = p.transition(i, &s, lat.value(u));
                evals += 1;
                let pos = p.grid_position(i + 1, &t.next);
                let row = &next[(if lp > 1 { u } else { 0 }) * g..][..g];
                let v =
                    t.cost + if t.feasible { 0.0 } else { INFEASIBLE_PENALTY } + interp(row, pos);
                if v < best.0 {
                    best = (v, u, Some(t));
                }
            }
            let t = best.2.expect("window is never empty");
            cost += t.cost + if t.feasible { 0.0 } else { INFEASIBLE_PENALTY };
            feasible &= t.feasible;
            s = t.next;
            levels.push(best.1 as u16);
            prev = Some(best.1);
        }
        cost += p.terminal_cost(&s);
        Ok(Solution {
            controls: levels.iter().map(|&k| lat.value(k as usize)).collect(),
            levels,
            cost,
            feasible,
            evaluations: evals,
            wall_time_s: t0.elapsed().as_secs_f64(),
            convergence: vec![ConvergencePoint {
                iteration: 0,
                evaluations: evals,
                best_cost: cost,
            }],
        })
    }
}
