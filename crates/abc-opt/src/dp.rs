//! Dynamic programming over a discretised state, with the problem's own transition.
//!
//! The problem names one continuous coordinate of its state to discretise (for a hybrid: SoC),
//! optionally a few discrete modes (for a hybrid with stop/start: the engine off or on, and how
//! recently it switched; a stage may leave modes unused), and gives,
//! for each stage, grid point and mode, a representative full state (the other components, e.g.
//! speed and gear, from a nominal trajectory). The value function J_i(mode, u_prev, x) is computed
//! by backward recursion with the cost-to-go linearly interpolated in x; the previous control is
//! part of the DP state, so the slew limit is honoured exactly. A forward pass then re-simulates
//! from the true initial state, choosing at each stage the control that minimises stage cost plus
//! interpolated cost-to-go, so the returned path is feasible under the real model and its cost is
//! the real cost. Optimal within grid resolution (and exact when states fall on grid points).
//!
//! Memory: one value layer is modes × L_prev × G values of 8 bytes (L_prev: the number of levels
//! when a slew limit applies, else 1; G: the grid size; a stage's layer stops at its last mode in
//! use). When all N + 1 layers fit in
//! `full_table_bytes` they are kept; otherwise only every K-th layer (K ≈ √N) is kept by the
//! backward pass, and the forward pass recomputes the K layers of each block from its checkpoint
//! just before driving through it — the same values, so the same plan, for ≈ 2√N layers of memory
//! and one more backward pass of time. `memory_limit_bytes` bounds what is allocated either way.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::problem::{Problem, Transition, INFEASIBLE_PENALTY};
use crate::report::{ConvergencePoint, Solution};

/// What DP needs beyond [`Problem`].
pub trait DpProblem: Problem {
    /// Number of grid points of the discretised coordinate.
    fn grid_len(&self) -> usize;
    /// A full state at `stage` (0..=N) whose coordinate is grid point `j`.
    fn grid_state(&self, stage: usize, j: usize) -> Self::State;
    /// The coordinate of `state` at `stage`, in fractional grid units (clamped by the caller).
    fn grid_position(&self, stage: usize, state: &Self::State) -> f64;
    /// Number of discrete modes of the state besides the grid coordinate (default 1).
    fn modes(&self) -> usize {
        1
    }
    /// A full state at `stage` on grid point `j` in `mode` (default: [`Self::grid_state`]).
    fn grid_state_in_mode(&self, stage: usize, j: usize, _mode: usize) -> Self::State {
        self.grid_state(stage, j)
    }
    /// The mode of `state` at `stage`, in 0..modes() (default 0).
    fn mode_of(&self, _stage: usize, _state: &Self::State) -> usize {
        0
    }
    /// Whether `mode` stands for a state at `stage` (default: every mode). A mode not in use is
    /// neither computed nor valued (its cost-to-go is infinite): [`Self::mode_of`] must never
    /// give it at that stage.
    fn mode_in_use(&self, _stage: usize, _mode: usize) -> bool {
        true
    }
    /// The transitions under control `u` from every grid point of every mode in use at `stage`,
    /// into `out` (mode `m`'s grid points at `out[m * grid_len..][..grid_len]`; modes not in use
    /// are left as they are). Default: [`Problem::transition`] from each
    /// [`Self::grid_state_in_mode`]. A problem whose transitions share work across grid points
    /// or modes overrides it; it must give what the default gives.
    fn grid_steps(&self, stage: usize, u: f64, out: &mut [GridStep]) {
        grid_steps_one_by_one(self, stage, u, out);
    }
}

/// [`DpProblem::grid_steps`]' default: one [`Problem::transition`] per grid point and mode.
pub fn grid_steps_one_by_one<P: DpProblem + ?Sized>(
    p: &P,
    stage: usize,
    u: f64,
    out: &mut [GridStep],
) {
    let g = p.grid_len();
    for (mode, row) in out.chunks_mut(g).enumerate().take(p.modes().max(1)) {
        if !p.mode_in_use(stage, mode) {
            continue;
        }
        for (j, o) in row.iter_mut().enumerate() {
            let s = p.grid_state_in_mode(stage, j, mode);
            *o = GridStep::of(p, stage, &p.transition(stage, &s, u));
        }
    }
}

/// A transition as the backward pass reads it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GridStep {
    /// Stage cost, plus [`INFEASIBLE_PENALTY`] when the stage is infeasible.
    pub cost: f64,
    /// Where the next state lies on the next stage's grid, fractional grid units.
    pub position: f64,
    /// The next state's mode.
    pub mode: usize,
}

impl GridStep {
    /// The backward pass' view of transition `t` of `stage`.
    #[inline]
    pub fn of<P: DpProblem + ?Sized>(p: &P, stage: usize, t: &Transition<P::State>) -> Self {
        GridStep {
            cost: t.cost + if t.feasible { 0.0 } else { INFEASIBLE_PENALTY },
            position: p.grid_position(stage + 1, &t.next),
            mode: p.mode_of(stage + 1, &t.next),
        }
    }
}

/// Dynamic programming settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DynamicProgramming {
    /// Most bytes the value layers may take.
    pub memory_limit_bytes: usize,
    /// Up to this size all layers are kept (no recomputation); beyond it, checkpoints.
    pub full_table_bytes: usize,
}

impl Default for DynamicProgramming {
    fn default() -> Self {
        DynamicProgramming {
            memory_limit_bytes: 1 << 30,
            full_table_bytes: 256 << 20,
        }
    }
}

/// Why DP refused to run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DpError {
    #[error("value layers need {need} bytes, limit is {limit} (checkpointed: about 2√stages × modes × levels × grid × 8)")]
    TooLarge { need: usize, limit: usize },
    #[error("grid needs at least 2 points, has {0}")]
    Grid(usize),
}

#[inline]
fn interp(row: &[f64], x: f64) -> f64 {
    let g = row.len();
    let x = x.clamp(0.0, (g - 1) as f64);
    // x ≥ 0 (or NaN, which casts to 0 as its floor would): the cast is the floor, without a
    // call into libm where the target has no rounding instruction.
    let i = (x as usize).min(g - 2);
    let f = x - i as f64;
    row[i] + f * (row[i + 1] - row[i])
}

/// Shape of one value layer: J[mode][prev][x].
#[derive(Debug, Clone, Copy)]
struct Layout {
    modes: usize,
    /// Previous-control slots (levels with a slew limit, else 1).
    prev: usize,
    grid: usize,
    levels: usize,
}

impl Layout {
    fn of<P: DpProblem>(p: &P) -> Self {
        let lat = p.lattice();
        Layout {
            modes: p.modes().max(1),
            prev: if lat.slew.is_some() { lat.levels } else { 1 },
            grid: p.grid_len(),
            levels: lat.levels,
        }
    }
    fn layer_len(&self) -> usize {
        self.modes * self.prev * self.grid
    }
    /// The length of stage `i`'s layer: up to its last mode in use (the modes after it are not
    /// stored; their cost-to-go is infinite).
    fn stage_layer_len<P: DpProblem>(&self, p: &P, i: usize) -> usize {
        let used = (0..self.modes).rev().find(|&m| p.mode_in_use(i, m));
        used.map_or(0, |m| m + 1) * self.prev * self.grid
    }
    /// The row over x of (mode, control u) in a layer of the next stage (None: a mode past the
    /// layer's last one in use).
    #[inline]
    fn row<'a>(&self, layer: &'a [f64], mode: usize, u: usize) -> Option<&'a [f64]> {
        let prev = if self.prev > 1 { u } else { 0 };
        layer
            .get((mode * self.prev + prev) * self.grid..)?
            .get(..self.grid)
    }
    /// The interpolated cost-to-go of (mode, u) at x in a layer of the next stage.
    #[inline]
    fn value(&self, layer: &[f64], mode: usize, u: usize, x: f64) -> f64 {
        self.row(layer, mode, u)
            .map_or(f64::INFINITY, |r| interp(r, x))
    }
}

/// How the backward pass keeps its layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Plan {
    /// Layers kept between checkpoints (N: all of them).
    block: usize,
    /// Bytes the layers take at most.
    bytes: usize,
}

/// The plan for layers of `layer_bytes[i]` bytes at stages 0..=N: all of them when they fit in
/// `full_table_bytes`, else checkpoints every K ≈ √N stages and one block's layers at a time.
fn storage_plan(layer_bytes: &[usize], full_table_bytes: usize) -> Plan {
    let stages = layer_bytes.len().saturating_sub(1);
    let all = layer_bytes.iter().fold(0usize, |a, &b| a.saturating_add(b));
    if all <= full_table_bytes {
        return Plan {
            block: stages.max(1),
            bytes: all,
        };
    }
    let block = ((stages as f64).sqrt().ceil() as usize).max(1);
    // Checkpoints at 0, K, 2K, … and N; between two of them, the block's layers the forward
    // pass recomputes; and the layer in flight (the backward pass' next one).
    let checkpoints: usize = layer_bytes
        .iter()
        .enumerate()
        .filter(|&(i, _)| i.is_multiple_of(block) || i == stages)
        .map(|(_, &b)| b)
        .sum();
    let widest_block = layer_bytes
        .chunks(block)
        .map(|c| c.iter().skip(1).sum::<usize>())
        .max()
        .unwrap_or(0);
    let widest = layer_bytes.iter().copied().max().unwrap_or(0);
    Plan {
        block,
        bytes: checkpoints + widest_block + widest,
    }
}

impl DynamicProgramming {
    /// Bytes the value layers of `p` take with these settings (at most).
    pub fn table_bytes<P: DpProblem>(&self, p: &P) -> usize {
        self.plan(p).bytes
    }

    fn plan<P: DpProblem>(&self, p: &P) -> Plan {
        let shape = Layout::of(p);
        let bytes: Vec<usize> = (0..=p.stages())
            .map(|i| shape.stage_layer_len(p, i) * 8)
            .collect();
        storage_plan(&bytes, self.full_table_bytes)
    }

    pub fn solve<P: DpProblem>(&self, p: &P) -> Result<Solution, DpError> {
        self.solve_with_progress(p, &mut |_, _| {})
    }

    /// [`Self::solve`], telling `progress(stages done, stages to do)` as it goes (a stage of the
    /// backward pass, of a recomputed block, or of the forward pass each count one).
    pub fn solve_with_progress<P: DpProblem>(
        &self,
        p: &P,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Solution, DpError> {
        let t0 = Instant::now();
        let n = p.stages();
        let lat = *p.lattice();
        let shape = Layout::of(p);
        if shape.grid < 2 {
            return Err(DpError::Grid(shape.grid));
        }
        let plan = self.plan(p);
        if plan.bytes > self.memory_limit_bytes {
            return Err(DpError::TooLarge {
                need: plan.bytes,
                limit: self.memory_limit_bytes,
            });
        }
        let recompute = plan.block < n;
        let total = n + n + if recompute { n } else { 0 };
        let mut done = 0;
        let mut evals: u64 = 0;
        // Backward pass: keep the layers at multiples of the block and the last one.
        let mut terminal = vec![0.0f64; shape.layer_len()];
        for m in 0..shape.modes {
            for x in 0..shape.grid {
                let v = if p.mode_in_use(n, m) {
                    p.terminal_cost(&p.grid_state_in_mode(n, x, m))
                } else {
                    f64::INFINITY
                };
                for prev in 0..shape.prev {
                    terminal[(m * shape.prev + prev) * shape.grid + x] = v;
                }
            }
        }
        terminal.truncate(shape.stage_layer_len(p, n));
        terminal.shrink_to_fit();
        let keep = |i: usize| !recompute || i.is_multiple_of(plan.block) || i == n;
        let mut kept: std::collections::BTreeMap<usize, Vec<f64>> = Default::default();
        let mut next = terminal;
        let mut q = Vec::new();
        // Layers no longer needed, reused for the next ones (no allocation, no page faults).
        let mut spare: Vec<Vec<f64>> = Vec::new();
        for i in (0..n).rev() {
            let mut cur = spare.pop().unwrap_or_default();
            backward_stage(p, &lat, shape, i, &next, &mut evals, &mut q, &mut cur);
            if keep(i + 1) {
                kept.insert(i + 1, next);
            } else {
                spare.push(next);
            }
            next = cur;
            done += 1;
            progress(done, total);
        }
        kept.insert(0, next);
        // Forward pass on the true state, block by block.
        let mut s = p.initial_state();
        let mut prev = lat.initial_level;
        let mut levels = Vec::with_capacity(n);
        let mut cost = 0.0;
        let mut feasible = true;
        let mut block_layers: Vec<Vec<f64>> = Vec::new();
        let mut block_start = 0;
        for i in 0..n {
            // J_{i+1}: kept, or recomputed with its block from the block's end checkpoint.
            let next: &[f64] = if let Some(l) = kept.get(&(i + 1)) {
                l
            } else {
                if !(block_start..block_start + block_layers.len()).contains(&(i + 1)) {
                    let end = ((i + 1) / plan.block + 1) * plan.block;
                    let end = end.min(n);
                    block_start = (i + 1) / plan.block * plan.block + 1;
                    spare.append(&mut block_layers);
                    for k in (block_start..end).rev() {
                        let later = block_layers.last().unwrap_or(&kept[&end]);
                        let mut layer = spare.pop().unwrap_or_default();
                        backward_stage(p, &lat, shape, k, later, &mut evals, &mut q, &mut layer);
                        block_layers.push(layer);
                        done += 1;
                        progress(done, total);
                    }
                    block_layers.reverse();
                }
                &block_layers[i + 1 - block_start]
            };
            let (lo, hi) = lat.window(prev);
            let mut best = (f64::INFINITY, lo, None);
            for u in lo..=hi {
                let t = p.transition(i, &s, lat.value(u));
                evals += 1;
                let pos = p.grid_position(i + 1, &t.next);
                let mode = p.mode_of(i + 1, &t.next).min(shape.modes - 1);
                let v = t.cost
                    + if t.feasible { 0.0 } else { INFEASIBLE_PENALTY }
                    + shape.value(next, mode, u, pos);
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
            done += 1;
            progress(done, total);
        }
        cost += p.terminal_cost(&s);
        progress(total, total);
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

/// J_i from J_{i+1}: for each level u, q[mode][x] = stage cost + interpolated cost-to-go over
/// every mode's grid (one [`DpProblem::grid_steps`] call); then J_i[mode][prev][x] = the least q
/// over the slew window of prev, into `cur` (every value written). `q` is scratch space, reused
/// across stages.
#[allow(clippy::too_many_arguments)]
fn backward_stage<P: DpProblem>(
    p: &P,
    lat: &crate::lattice::Lattice,
    shape: Layout,
    i: usize,
    next: &[f64],
    evals: &mut u64,
    q: &mut Vec<f64>,
    cur: &mut Vec<f64>,
) {
    let g = shape.grid;
    let in_use: Vec<bool> = (0..shape.modes).map(|m| p.mode_in_use(i, m)).collect();
    q.resize(shape.levels * shape.modes * g, 0.0);
    q.par_chunks_mut(shape.modes * g).enumerate().for_each_init(
        || vec![GridStep::default(); shape.modes * g],
        |steps, (u, rows)| {
            p.grid_steps(i, lat.value(u), steps);
            for (m, (row, st)) in rows.chunks_mut(g).zip(steps.chunks(g)).enumerate() {
                if !in_use[m] {
                    continue;
                }
                for (qx, st) in row.iter_mut().zip(st) {
                    let mode = st.mode.min(shape.modes - 1);
                    *qx = st.cost + shape.value(next, mode, u, st.position);
                }
            }
        },
    );
    let q = &q[..];
    // Exactly the stage's size: a layer kept holds only its stage's modes.
    let len = shape.stage_layer_len(p, i);
    if cur.capacity() != len {
        *cur = Vec::with_capacity(len);
    }
    cur.resize(len, 0.0);
    cur.par_chunks_mut(g).enumerate().for_each(|(mp, out)| {
        let (m, prev) = (mp / shape.prev, mp % shape.prev);
        let (lo, hi) = lat.window(if shape.prev > 1 { Some(prev) } else { None });
        out.fill(f64::INFINITY);
        if !in_use[m] {
            return;
        }
        for u in lo..=hi {
            let row = &q[(u * shape.modes + m) * g..][..g];
            for (o, v) in out.iter_mut().zip(row) {
                *o = o.min(*v);
            }
        }
    });
    let used = in_use.iter().filter(|&&b| b).count();
    *evals += (used * g * shape.levels) as u64;
}
