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
//! With an initial level and a slew limit (a receding horizon continuing from the control it
//! applied), stage i can only apply levels within i + 1 slews of it: the backward pass computes
//! those alone (the first stages of a 160-segment horizon a few of 101 levels), and the rows of
//! the others, which no path reads, are +∞.
//!
//! Memory: one value layer is modes × L_prev × G values of 4 bytes (L_prev: the number of levels
//! when a slew limit applies, else 1; G: the grid size; a stage's layer stops at its last mode in
//! use), each an f32 from the stage's least value (`Layer`); everything computed is f64. When
//! all N + 1 layers fit in `full_table_bytes` they are kept (unless their fresh pages are
//! priced, [`DynamicProgramming::fresh_layer_stages`], and checkpoints come out faster).
//! Otherwise the backward pass keeps only every K-th layer, and the forward pass recomputes the
//! K layers of each block from its checkpoint just before driving through it — the same
//! values, so the same plan. With K ≈ √N that is ≈ 2√N layers of memory and one more backward
//! pass of time; where even that exceeds `memory_limit_bytes` (an 805 km route with many
//! modes), the checkpoints nest: each level sweeps one block of the level above at a time, up
//! to [`MAX_CHECKPOINT_LEVELS`]; beyond that DP refuses. A block is recomputed when the forward
//! pass reaches its start, where the control applied before it is known: with a slew limit only
//! the controls reachable from that one are valued (as from an initial level), 2k + 1 slews'
//! worth k stages into the block, so a block much shorter than levels / slew stages costs a
//! fraction of its stages. So shorter blocks, which take more checkpoints, recompute less: by
//! default the strides are those of the least modelled time within the memory limit (the
//! recomputation, plus the held layers' fresh pages where they are priced;
//! [`CheckpointStrides::Fastest`]), else the fewest evenly spaced levels that fit, strides
//! N^((L−1)/L), …, N^(1/L), 1 (the least memory of L levels, [`CheckpointStrides::Even`]).
//! A solve in a [`DpWorkspace`] ([`DynamicProgramming::solve_in`]) writes over the layers an
//! earlier solve left there instead of memory mapped afresh, and leaves its own for the next.

use std::mem::MaybeUninit;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::problem::{Problem, Transition, INFEASIBLE_PENALTY};
use crate::report::{ConvergencePoint, Solution};

mod plan;
mod workspace;

use plan::{even_strides, fastest_strides, plan_with, Plan, RecomputeCost};
pub use plan::{CheckpointStrides, MAX_CHECKPOINT_LEVELS};
pub use workspace::DpWorkspace;

/// Bytes of one value in a layer.
const VALUE_BYTES: usize = std::mem::size_of::<f32>();

/// One stage's value layer, J = `offset` + `values`: the offset is the least finite cost-to-go
/// the stage computed, so each f32 holds only the rest (the spread of a layer's values, a few
/// hundred grams on a real trip, not the whole cost-to-go, 25 kg on an 805 km one). That keeps a
/// value within 2^-24 of the spread of where it would be in f64, far inside the grid's own
/// interpolation error, at half the memory: twice the layers fit, and a long route recomputes
/// less.
#[derive(Debug, Clone, Default)]
struct Layer {
    offset: f64,
    values: Vec<f32>,
}

/// The terminal layer of `p` (stage `n`): each mode's terminal costs once in f64, the same for
/// every previous control. (Built without an f64 copy of the whole layer: freeing one that
/// large early would make glibc serve every later layer from its heap, which keeps freed
/// layers, instead of mapping each.)
fn terminal_layer<P: DpProblem>(p: &P, shape: Layout, n: usize, mut layer: Layer) -> Layer {
    let costs: Vec<f64> = (0..shape.modes)
        .flat_map(|m| {
            (0..shape.grid).map(move |x| {
                if p.mode_in_use(n, m) {
                    p.terminal_cost(&p.grid_state_in_mode(n, x, m))
                } else {
                    f64::INFINITY
                }
            })
        })
        .collect();
    let offset = offset_above(least_of(&costs));
    let len = shape.stage_layer_len(p, n);
    let values = &mut layer.values;
    workspace::ready(values, len, len, shape.keep_larger);
    // The modes a layer stores (up to its last in use), each row once per previous control.
    for row in costs
        .chunks(shape.grid)
        .take(len / (shape.prev * shape.grid))
    {
        for _ in 0..shape.prev {
            values.extend(row.iter().map(|&v| (v - offset) as f32));
        }
    }
    layer.offset = offset;
    layer
}

/// Grid points the window minimum takes at a time (on the stack, in f64).
const WINDOW_BLOCK: usize = 64;

/// The least of `row` that is not NaN (∞ for none), in independent lanes: one chain of
/// compares would wait on itself, and lanes of [`least`] are what `minpd` computes.
#[inline]
fn least_of(row: &[f64]) -> f64 {
    let mut lanes = [f64::INFINITY; 8];
    let mut blocks = row.chunks_exact(8);
    for b in &mut blocks {
        for (o, v) in lanes.iter_mut().zip(b) {
            *o = least(*o, *v);
        }
    }
    let tail = blocks
        .remainder()
        .iter()
        .fold(f64::INFINITY, |o, &v| least(o, v));
    lanes.into_iter().fold(tail, least)
}

/// The offset of a layer whose least value is `least` ([`least_of`]): that value (+0 for a −0,
/// whichever thread's minimum came first), 0 when none is finite.
fn offset_above(least: f64) -> f64 {
    if least.is_finite() {
        least + 0.0
    } else {
        0.0
    }
}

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
    /// are left as they are), and in `shared` (cleared first) the runs of grid points whose
    /// transitions repeat an earlier mode's, point for point ([`SharedSteps`]): the backward
    /// pass copies that mode's values there instead of interpolating them again, so a run's
    /// points may be left as they are in `out` (no need to copy the steps it repeats). Default:
    /// [`Problem::transition`] from each [`Self::grid_state_in_mode`], nothing shared. A problem
    /// whose transitions share work across grid points or modes overrides it; it must give what
    /// the default gives in `out` at every point no run names, and name a run in `shared` only
    /// where the steps are equal, in the order [`SharedSteps`] gives.
    fn grid_steps(
        &self,
        stage: usize,
        u: f64,
        out: &mut [GridStep],
        shared: &mut Vec<SharedSteps>,
    ) {
        grid_steps_one_by_one(self, stage, u, out);
        shared.clear();
    }
}

/// Grid points `start..end` of mode `mode` whose transitions are mode `from`'s, point for
/// point ([`DpProblem::grid_steps`]). Listed by mode, then by point; `from` is an earlier mode
/// in use. A run out of that order, or naming a later mode, breaks the contract: its points
/// are then interpolated from `out` as any other, so they must have been written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SharedSteps {
    pub mode: usize,
    pub from: usize,
    pub start: usize,
    pub end: usize,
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
    /// Up to this size all layers are kept (no recomputation); beyond it, checkpoints. By
    /// default the memory limit: DP spends the memory it may have on not recomputing.
    pub full_table_bytes: usize,
    /// How checkpoints are spaced where the whole table is not kept: by default the least
    /// modelled time within the memory limit (and within the whole table's size), else the
    /// least memory of the fewest levels that fit.
    #[serde(default)]
    pub strides: CheckpointStrides,
    /// What one layer costs to hold in fresh memory (the kernel maps and zeroes its pages on
    /// first write), in stages of the first backward pass: the fastest strides weigh it against
    /// their recomputation, and above [`SMALL_TABLE_BYTES`] a whole table that fits is kept
    /// only where it is the faster. 0 (the default) counts memory as free: the whole table
    /// wherever it fits, else the least recomputation. Worth setting ([`FRESH_LAYER_STAGES`])
    /// where a process solves one large DP; repeated solves that keep their workspace (rh-dp's
    /// replans) find their layers in place and are faster without it. A fresh workspace per
    /// solve finds its memory held by the allocator or given back to the kernel, depending on
    /// what the process did before (docs/performance.md).
    #[serde(default)]
    pub fresh_layer_stages: f64,
}

/// [`DynamicProgramming::fresh_layer_stages`] for one large solve in a process (`hevmpc`'s
/// whole-route DP): on the 8 km hill (401 SoC points, the gear and the engine's clock as
/// modes; docs/performance.md) a layer's fresh pages cost about a third of the stage that
/// writes it.
pub const FRESH_LAYER_STAGES: f64 = 0.3;

/// A whole table up to this size is kept where it fits, whatever its pages cost: they cost a
/// few milliseconds at most, and such a table may come from memory the allocator holds.
pub const SMALL_TABLE_BYTES: usize = 32 << 20;

/// DP's default memory limit, bytes: the value layers of the 805 km long-haul cycle on 401 SoC
/// points with the gear and the engine's clock as modes (three checkpoint levels) fit it within
/// a 512 MB peak, the rest of the process included.
pub const DEFAULT_MEMORY_LIMIT_BYTES: usize = 448 << 20;

impl Default for DynamicProgramming {
    fn default() -> Self {
        DynamicProgramming {
            memory_limit_bytes: DEFAULT_MEMORY_LIMIT_BYTES,
            full_table_bytes: DEFAULT_MEMORY_LIMIT_BYTES,
            strides: CheckpointStrides::Fastest,
            fresh_layer_stages: 0.0,
        }
    }
}

/// Why DP refused to run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DpError {
    #[error("value layers need {need} bytes with {levels} checkpoint levels, limit is {limit}")]
    TooLarge {
        need: usize,
        limit: usize,
        levels: usize,
    },
    #[error("grid needs at least 2 points and at most 2^31 - 1, has {0}")]
    Grid(usize),
}

/// The lesser of `o` and `v`, `o` when `v` is NaN: `f64::min` for an `o` that is never NaN,
/// in one compare (`min` also tests `o` for NaN, which costs the backward pass' window minimum
/// about three instructions a value).
#[inline(always)]
fn least(o: f64, v: f64) -> f64 {
    if v < o {
        v
    } else {
        o
    }
}

#[inline]
fn interp(row: &[f32], x: f64) -> f64 {
    let g = row.len();
    // Every row is a grid's, and the solver refuses grids of fewer than 2 points.
    debug_assert!(g >= 2, "a row of {g} points");
    let x = x.clamp(0.0, (g - 1) as f64);
    // x in [0, g − 1], or NaN (the clamp keeps it), whose cell is the first as a cast's would
    // be: the truncation is the floor, without a call into libm where the target has no
    // rounding instruction.
    let i = if x >= 0.0 {
        // SAFETY: 0 ≤ x ≤ g − 1 < 2^31 (the solver refuses larger grids): it fits an i32.
        // Through i32: one conversion instruction, where x86-64 has none to u64.
        (unsafe { x.to_int_unchecked::<i32>() } as usize).min(g - 2)
    } else {
        0
    };
    let f = x - i as f64;
    // SAFETY: i ≤ g − 2, so both points are in the row.
    let (a, b) = unsafe {
        (
            f64::from(*row.get_unchecked(i)),
            f64::from(*row.get_unchecked(i + 1)),
        )
    };
    a + f * (b - a)
}

/// Shape of one value layer: J[mode][prev][x].
#[derive(Debug, Clone, Copy)]
struct Layout {
    modes: usize,
    /// Previous-control slots (levels with a slew limit, else 1).
    prev: usize,
    grid: usize,
    levels: usize,
    /// Values a new layer is made room for (at least its stage's): with checkpoints the widest
    /// stage's, so that a layer done with serves any stage; else each its own.
    capacity: usize,
    /// A layer larger than its stage is written as it is, not cut down (a solve that keeps
    /// its whole table: [`DpWorkspace`]).
    keep_larger: bool,
}

impl Layout {
    fn of<P: DpProblem>(p: &P) -> Self {
        let lat = p.lattice();
        Layout {
            modes: p.modes().max(1),
            prev: if lat.slew.is_some() { lat.levels } else { 1 },
            grid: p.grid_len(),
            levels: lat.levels,
            capacity: 0,
            keep_larger: false,
        }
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
    fn row<'a>(&self, layer: &'a [f32], mode: usize, u: usize) -> Option<&'a [f32]> {
        let prev = if self.prev > 1 { u } else { 0 };
        layer
            .get((mode * self.prev + prev) * self.grid..)?
            .get(..self.grid)
    }
    /// The interpolated cost-to-go of (mode, u) at x in a layer of the next stage.
    #[inline]
    fn value(&self, layer: &Layer, mode: usize, u: usize, x: f64) -> f64 {
        self.row(&layer.values, mode, u)
            .map_or(f64::INFINITY, |r| layer.offset + interp(r, x))
    }
}

/// How DP keeps its value layers for a problem ([`DynamicProgramming::storage`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableStorage {
    /// Bytes the layers take at most.
    pub bytes: usize,
    /// Checkpoint levels (1: the full table); each beyond it costs up to one more backward
    /// pass.
    pub checkpoint_levels: usize,
    /// The level-0 stride (1: the full table).
    pub stride: usize,
    /// What the checkpoints' recomputation costs, in backward passes: the stages it values,
    /// counted by the controls reachable in each ([`CheckpointStrides`]; a model, not a
    /// measurement).
    pub recompute_passes: f64,
    /// Bytes the whole table would take: above the checkpoints' where they were chosen as the
    /// faster though it fits the limit ([`DynamicProgramming::fresh_layer_stages`]).
    pub whole_table_bytes: usize,
}

impl DynamicProgramming {
    /// How the value layers of `p` are kept with these settings: bytes at most, and the
    /// checkpoint levels (1: the full table; more where it does not fit, as `strides` says).
    pub fn storage<P: DpProblem>(&self, p: &P) -> TableStorage {
        let plan = self.plan(p);
        TableStorage {
            bytes: plan.bytes,
            checkpoint_levels: plan.strides.len(),
            stride: plan.strides[0],
            recompute_passes: plan.recompute_passes,
            whole_table_bytes: plan.whole_bytes,
        }
    }

    /// Bytes the value layers of `p` take with these settings (at most).
    pub fn table_bytes<P: DpProblem>(&self, p: &P) -> usize {
        self.storage(p).bytes
    }

    /// Checkpoint levels the backward pass uses for `p` ([`Self::storage`]).
    pub fn checkpoint_levels<P: DpProblem>(&self, p: &P) -> usize {
        self.storage(p).checkpoint_levels
    }

    /// The full table if it fits in `full_table_bytes` (and the memory limit) and is small or
    /// faster than checkpoints; else, as `strides` says, the checkpoints of the least modelled
    /// time (recomputation and fresh pages) within the memory limit and the whole table's
    /// size, or the fewest evenly spaced levels that fit; else the deepest even plan (which the
    /// solve refuses).
    fn plan<P: DpProblem>(&self, p: &P) -> Plan {
        let shape = Layout::of(p);
        let n = p.stages();
        let bytes: Vec<usize> = (0..=n)
            .map(|i| shape.stage_layer_len(p, i) * VALUE_BYTES)
            .collect();
        let full = plan_with(&bytes, &[1]);
        // A full table is kept only within the memory limit too (a limit below
        // `full_table_bytes` asks for checkpoints, not for a refusal).
        let whole_allowed = full.bytes <= self.full_table_bytes.min(self.memory_limit_bytes);
        let page_stages = self.fresh_layer_stages.max(0.0);
        let weigh_pages = page_stages > 0.0
            && full.bytes > SMALL_TABLE_BYTES
            && self.strides == CheckpointStrides::Fastest;
        if whole_allowed && !weigh_pages {
            return full;
        }
        let lat = p.lattice();
        let cost = RecomputeCost::new(n, lat.levels, lat.slew);
        // Fresh pages in first-pass stages per byte: a layer of the mean stage's size costs
        // `page_stages`.
        let per_byte = if weigh_pages {
            page_stages * (n + 1) as f64 / full.bytes as f64
        } else {
            0.0
        };
        let fastest = match self.strides {
            CheckpointStrides::Fastest => {
                let widest = bytes.iter().copied().max().unwrap_or(0);
                let budget = self.memory_limit_bytes.min(full.bytes);
                fastest_strides(n, widest, budget, &cost, per_byte * widest as f64)
                    .map(|strides| plan_with(&bytes, &strides))
                    .filter(|plan| plan.bytes <= self.memory_limit_bytes)
            }
            CheckpointStrides::Even => None,
        };
        if whole_allowed {
            let checkpoints_faster = fastest.as_ref().is_some_and(|c| {
                let pages = |b: usize| per_byte * b as f64;
                cost.of(n, &c.strides) + pages(c.bytes) < pages(full.bytes)
            });
            if !checkpoints_faster {
                return full;
            }
        }
        let mut plan = fastest.unwrap_or_else(|| self.fewest_even_levels(&bytes));
        plan.recompute_passes = cost.of(n, &plan.strides) / n.max(1) as f64;
        plan
    }

    /// The fewest evenly spaced checkpoint levels (from two) whose layers fit the memory
    /// limit, else the deepest.
    fn fewest_even_levels(&self, bytes: &[usize]) -> Plan {
        let n = bytes.len() - 1;
        let mut plan = plan_with(bytes, &even_strides(n, 2));
        for levels in 3..=MAX_CHECKPOINT_LEVELS {
            if plan.bytes <= self.memory_limit_bytes {
                break;
            }
            plan = plan_with(bytes, &even_strides(n, levels));
        }
        plan
    }

    /// Fits `workspace` to a solve of `p` with these settings ([`DpWorkspace`]): releases the
    /// layers such a solve may not hold (all of them before one that checkpoints, those beyond
    /// the memory limit before one that keeps its whole table). [`Self::solve_in`] does it
    /// itself; a caller does it first where it has other work to do before the solve.
    pub fn fit_workspace<P: DpProblem>(&self, p: &P, workspace: &mut DpWorkspace) {
        let plan = self.plan(p);
        fit_to_plan(p, &plan, self.memory_limit_bytes, workspace);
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
        self.solve_in(p, &mut DpWorkspace::new(), progress)
    }

    /// [`Self::solve_with_progress`] in the memory `workspace` kept from earlier solves, which
    /// keeps this one's for the next ([`DpWorkspace`]): the same solution, without the page
    /// faults of memory mapped afresh.
    pub fn solve_in<P: DpProblem>(
        &self,
        p: &P,
        workspace: &mut DpWorkspace,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Solution, DpError> {
        let t0 = Instant::now();
        let n = p.stages();
        let lat = *p.lattice();
        let mut shape = Layout::of(p);
        // The interpolation's floor goes through i32 ([`interp`]).
        if shape.grid < 2 || shape.grid > i32::MAX as usize {
            return Err(DpError::Grid(shape.grid));
        }
        let plan = self.plan(p);
        shape.capacity = plan.layer_room_bytes / VALUE_BYTES;
        shape.keep_larger = plan.strides.len() == 1;
        if plan.bytes > self.memory_limit_bytes {
            return Err(DpError::TooLarge {
                need: plan.bytes,
                limit: self.memory_limit_bytes,
                levels: plan.strides.len(),
            });
        }
        let total = n + plan.recomputed + n;
        let mut done = 0;
        let mut evals: u64 = 0;
        // Layers no longer needed, reused for the next ones (no allocation, no page faults):
        // first those the workspace kept.
        fit_to_plan(p, &plan, self.memory_limit_bytes, workspace);
        let mut spare: Vec<Layer> = workspace.take_layers();
        // Backward pass: keep level 0's layers (multiples of its stride, and the last one).
        let terminal_len = shape.stage_layer_len(p, n);
        let terminal = terminal_layer(p, shape, n, take_fitting(&mut spare, terminal_len));
        let keep = |i: usize| i.is_multiple_of(plan.strides[0]) || i == n;
        let mut kept: std::collections::BTreeMap<usize, Layer> = Default::default();
        let mut next = terminal;
        let mut q = workspace.take_buffer();
        // As large as this solve's stages need, no larger (the stages make it so).
        q.clear();
        q.shrink_to(shape.levels * shape.modes * shape.grid);
        let start = lat.initial_level.map(|level| Anchor { level, stage: 0 });
        for i in (0..n).rev() {
            let mut cur = take_fitting(&mut spare, shape.stage_layer_len(p, i));
            backward_stage(
                p, &lat, shape, i, &next, start, &mut evals, &mut q, &mut cur,
            );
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
        // Forward pass on the true state; a layer not kept is recomputed with its blocks.
        let mut sweeps = Sweeps {
            levels: vec![Sweep::default(); plan.strides.len()],
            spare,
        };
        let mut s = p.initial_state();
        let mut prev = lat.initial_level;
        let mut levels = Vec::with_capacity(n);
        let mut cost = 0.0;
        let mut feasible = true;
        for i in 0..n {
            // A block recomputed now is read only by paths from this stage's previous control.
            let from = prev.map(|level| Anchor { level, stage: i });
            let mut recompute = |k: usize, later: &Layer, layer: &mut Layer| {
                backward_stage(p, &lat, shape, k, later, from, &mut evals, &mut q, layer);
                done += 1;
                progress(done, total);
            };
            let next = sweeps.layer(i + 1, n, &plan.strides, &kept, &mut recompute);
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
        let Sweeps {
            levels: swept,
            spare,
        } = sweeps;
        let swept = swept.into_iter().flat_map(|l| l.layers).map(|(_, l)| l);
        // What the next solve may be lent, but at least this plan's layers (a solve that
        // checkpoints leaves them for a whole-table solve after it; one that checkpoints too
        // releases them when fitted).
        let hold = workspace_hold(&plan, self.memory_limit_bytes).max(plan.bytes);
        workspace.keep(kept.into_values().chain(spare).chain(swept), q, hold);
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

/// The layers one checkpoint level holds: those it kept while sweeping `block`.
#[derive(Debug, Clone, Default)]
struct Sweep {
    /// The block `(start, end]` of the level above that was swept.
    block: Option<(usize, usize)>,
    /// (stage, layer), stages descending.
    layers: Vec<(usize, Layer)>,
}

impl Sweep {
    fn get(&self, stage: usize) -> Option<&Layer> {
        self.layers
            .iter()
            .find(|(k, _)| *k == stage)
            .map(|(_, l)| l)
    }
}

/// Computes J_k into its third argument from J_{k+1} (the second): one backward stage.
type Recompute<'a> = dyn FnMut(usize, &Layer, &mut Layer) + 'a;

/// The forward pass' recomputed layers: one swept block per checkpoint level below level 0.
struct Sweeps {
    levels: Vec<Sweep>,
    spare: Vec<Layer>,
}

impl Sweeps {
    /// J_t: kept at level 0, or found in (or recomputed into) the deeper levels' blocks that
    /// hold stage t; `recompute(k, J_{k+1}, J_k)` computes one layer.
    fn layer<'a>(
        &'a mut self,
        t: usize,
        n: usize,
        strides: &[usize],
        kept: &'a std::collections::BTreeMap<usize, Layer>,
        recompute: &mut Recompute<'_>,
    ) -> &'a Layer {
        if let Some(l) = kept.get(&t) {
            return l;
        }
        // Level 0's block holding t.
        let mut a = (t - 1) / strides[0] * strides[0];
        let mut e = (a + strides[0]).min(n);
        let mut found = None;
        for (l, &stride) in strides.iter().enumerate().skip(1) {
            if self.levels[l].block != Some((a, e)) {
                self.sweep(l, a, e, stride, kept, recompute);
            }
            if self.levels[l].get(t).is_some() {
                found = Some(l);
                break;
            }
            a += (t - 1 - a) / stride * stride;
            e = (a + stride).min(e);
        }
        let l = found.expect("the last level keeps its whole block");
        self.levels[l].get(t).expect("found above")
    }

    /// Level `l` sweeps block (a, e] backwards from J_e (kept by a level above), keeping every
    /// `stride`-th layer from a; the deeper levels' blocks lie in the old one and are dropped.
    fn sweep(
        &mut self,
        l: usize,
        a: usize,
        e: usize,
        stride: usize,
        kept: &std::collections::BTreeMap<usize, Layer>,
        recompute: &mut Recompute<'_>,
    ) {
        for level in &mut self.levels[l..] {
            level.block = None;
            self.spare
                .extend(level.layers.drain(..).map(|(_, layer)| layer));
        }
        let (upper, lower) = self.levels.split_at_mut(l);
        let end = kept
            .get(&e)
            .or_else(|| upper.iter().find_map(|u| u.get(e)))
            .expect("a block's end is kept by a level above");
        let here = &mut lower[0];
        let keeps = |k: usize| (k - a).is_multiple_of(stride);
        let mut later: Option<Layer> = None;
        for k in (a + 1..e).rev() {
            // The largest: every layer of a recomputed block is given the widest stage's room.
            let mut layer = take_fitting(&mut self.spare, usize::MAX);
            recompute(k, later.as_ref().unwrap_or(end), &mut layer);
            // J_{k+1} is done with: kept by this level, or spare.
            if let Some(v) = later.replace(layer) {
                if keeps(k + 1) {
                    here.layers.push((k + 1, v));
                } else {
                    self.spare.push(v);
                }
            }
        }
        if let Some(v) = later {
            if keeps(a + 1) {
                here.layers.push((a + 1, v));
            } else {
                self.spare.push(v);
            }
        }
        here.block = Some((a, e));
    }
}

/// Fits `workspace` to a solve of `p` by `plan` within `memory_limit` bytes ([`DpWorkspace`]):
/// a solve that keeps its whole table may be lent layers up to the limit, one a stage at most;
/// one that checkpoints
/// (a long route's, at its memory limit) reuses no layer: on the 805 km cycle, the second tube
/// pass reusing the first's raised the replay's peak RSS from 493 to 518 MB (beyond issue 13's
/// 512 MB), though the layers held were within the plan: the allocator's handling of the freed
/// layers, not the layers, must explain it (docs/performance.md).
fn fit_to_plan<P: DpProblem>(p: &P, plan: &Plan, memory_limit: usize, workspace: &mut DpWorkspace) {
    // A whole table: a layer per stage and the terminal one.
    workspace.fit(workspace_hold(plan, memory_limit), p.stages() + 1);
}

/// Bytes of layers a workspace may hold for or after a solve by `plan` within `memory_limit`
/// ([`fit_to_plan`]): up to the limit beside a whole table, none beside checkpoints.
fn workspace_hold(plan: &Plan, memory_limit: usize) -> usize {
    if plan.strides.len() > 1 {
        0
    } else {
        memory_limit.max(plan.bytes)
    }
}

/// The spare layer whose room fits `len` values most closely (the largest where none does),
/// else a new one.
fn take_fitting(spare: &mut Vec<Layer>, len: usize) -> Layer {
    let room = |l: &Layer| l.values.capacity();
    let fitting = spare
        .iter()
        .enumerate()
        .filter(|(_, l)| room(l) >= len)
        .min_by_key(|(_, l)| room(l))
        .or_else(|| spare.iter().enumerate().max_by_key(|(_, l)| room(l)))
        .map(|(k, _)| k);
    fitting.map_or_else(Layer::default, |k| spare.swap_remove(k))
}

/// A control level known to be applied just before `stage`: the lattice's initial level before
/// stage 0, or, for a block the forward pass recomputes as it reaches `stage`, the control it
/// applied before. Only the paths from it are valued at and after `stage`.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    level: usize,
    stage: usize,
}

/// J_i from J_{i+1}: for each level u, q[mode][x] = stage cost + interpolated cost-to-go over
/// every mode's grid (one [`DpProblem::grid_steps`] call); then J_i[mode][prev][x] = the least q
/// over the slew window of prev, into `cur` (every value written). With an anchor, only the
/// controls and previous controls its paths can have at stage i are valued (the other rows: ∞,
/// never read by them). `q` is scratch space, reused across stages, in f64 and without J_{i+1}'s
/// offset, which is added to the layer's: J_i's offset is J_{i+1}'s plus the least q, and only
/// what is above it is stored in f32 ([`Layer`]).
#[allow(clippy::too_many_arguments)]
fn backward_stage<P: DpProblem>(
    p: &P,
    lat: &crate::lattice::Lattice,
    shape: Layout,
    i: usize,
    next: &Layer,
    from: Option<Anchor>,
    evals: &mut u64,
    q: &mut Vec<f64>,
    cur: &mut Layer,
) {
    let g = shape.grid;
    let in_use: Vec<bool> = (0..shape.modes).map(|m| p.mode_in_use(i, m)).collect();
    // Only the controls a path can apply at stage i, and only the previous controls it can
    // have come with: the other rows are never read (∞).
    let (u_lo, u_hi) = levels_applied_before(lat, from, i + 1);
    let prev_range = levels_applied_before(lat, from, i);
    q.resize(shape.levels * shape.modes * g, 0.0);
    let rows_per_level = shape.modes * g;
    // The least q of the modes in use, which J_i's values are stored above; each level finds
    // its own while its rows are at hand.
    let least_q = q[u_lo * rows_per_level..(u_hi + 1) * rows_per_level]
        .par_chunks_mut(rows_per_level)
        .enumerate()
        .map_init(
            || (vec![GridStep::default(); shape.modes * g], Vec::new()),
            |(steps, shared), (k, rows)| {
                let u = u_lo + k;
                p.grid_steps(i, lat.value(u), steps, shared);
                // The next shared run to look at: runs come by mode.
                let mut c = 0;
                for (m, st) in steps.chunks(g).enumerate() {
                    while shared.get(c).is_some_and(|r| r.mode < m) {
                        c += 1;
                    }
                    if !in_use[m] {
                        continue;
                    }
                    let (done, rest) = rows.split_at_mut(m * g);
                    let row = &mut rest[..g];
                    // Most grid points of a mode go to one next mode: valued a run of them at
                    // a time, its row looked up once.
                    let value = |mut qx: &mut [f64], mut st: &[GridStep]| {
                        while let Some(first) = st.first() {
                            let to = first.mode;
                            let n = st.iter().position(|s| s.mode != to).unwrap_or(st.len());
                            let next_row = shape.row(&next.values, to.min(shape.modes - 1), u);
                            let (run_q, rest_q) = std::mem::take(&mut qx).split_at_mut(n);
                            value_run(run_q, &st[..n], next_row);
                            (qx, st) = (rest_q, &st[n..]);
                        }
                    };
                    // The points up to `x` are valued.
                    let mut x = 0;
                    while let Some(r) = shared.get(c).filter(|r| r.mode == m) {
                        c += 1;
                        // A repeated earlier mode's values (a run out of order is valued anew).
                        if r.from < m
                            && in_use[r.from]
                            && x <= r.start
                            && r.start <= r.end
                            && r.end <= g
                        {
                            value(&mut row[x..r.start], &st[x..r.start]);
                            row[r.start..r.end]
                                .copy_from_slice(&done[r.from * g..][r.start..r.end]);
                            x = r.end;
                        }
                    }
                    value(&mut row[x..], &st[x..]);
                }
                rows.chunks(g)
                    .zip(&in_use)
                    .filter(|(_, &used)| used)
                    .map(|(row, _)| least_of(row))
                    .fold(f64::INFINITY, least)
            },
        )
        .reduce(|| f64::INFINITY, least);
    let offset = offset_above(least_q);
    // Every value of J_i stands on J_{i+1}'s offset.
    cur.offset = next.offset + offset;
    let q = &q[..];
    // The stage's size; a layer is made big enough for any stage, so that checkpoints reuse
    // the layers they are done with (no allocation, and no heap left in pieces of every
    // stage's size).
    let len = shape.stage_layer_len(p, i);
    let values = &mut cur.values;
    workspace::ready(values, len, shape.capacity, shape.keep_larger);
    // Written in place, in parallel: a fresh layer's pages are first touched by the threads
    // that fill them, not by a serial fill beforehand.
    let room = &mut values.spare_capacity_mut()[..len];
    room.par_chunks_mut(g).enumerate().for_each(|(mp, out)| {
        let (m, prev) = (mp / shape.prev, mp % shape.prev);
        let (lo, hi) = if shape.prev > 1 {
            if !(prev_range.0..=prev_range.1).contains(&prev) {
                out.fill(MaybeUninit::new(f32::INFINITY));
                return;
            }
            lat.window(Some(prev))
        } else {
            (u_lo, u_hi)
        };
        if !in_use[m] {
            out.fill(MaybeUninit::new(f32::INFINITY));
            return;
        }
        let rows = |u: usize| &q[(u * shape.modes + m) * g..][..g];
        window_minimum(
            out,
            &Window {
                lo,
                hi,
                rows: &rows,
                offset,
            },
        );
    });
    // SAFETY: every chunk of the first `len` values was written above (each either filled
    // whole or written block by block), and `len` is within the capacity made above.
    unsafe { values.set_len(len) };
    let used = in_use.iter().filter(|&&b| b).count();
    *evals += (used * g * (u_hi + 1 - u_lo)) as u64;
}

/// `qx[k]`: the cost of step `st[k]` and the value it reaches on `row` (a next stage's row of
/// the steps' common mode; None: ∞). Four lanes to an instruction where the CPU has AVX2 and
/// the compiler finds them: the same IEEE operations in the same order, so the same bits.
#[inline]
fn value_run(qx: &mut [f64], st: &[GridStep], row: Option<&[f32]>) {
    let Some(row) = row else {
        for (q, s) in qx.iter_mut().zip(st) {
            *q = s.cost + f64::INFINITY;
        }
        return;
    };
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { value_run_avx2(qx, st, row) };
        return;
    }
    value_run_kernel(qx, st, row);
}

/// [`value_run_kernel`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn value_run_avx2(qx: &mut [f64], st: &[GridStep], row: &[f32]) {
    value_run_kernel(qx, st, row);
}

/// [`value_run`]'s loop.
#[inline(always)]
fn value_run_kernel(qx: &mut [f64], st: &[GridStep], row: &[f32]) {
    for (q, s) in qx.iter_mut().zip(st) {
        *q = s.cost + interp(row, s.position);
    }
}

/// The rows `rows(u)`, `u` in `lo..=hi`, of one output of the window minimum, and the offset
/// its values are stored from.
#[derive(Clone, Copy)]
struct Window<'q> {
    lo: usize,
    hi: usize,
    rows: &'q dyn Fn(usize) -> &'q [f64],
    offset: f64,
}

/// `out[x]`: the least of `rows(u)[x]` over `u` in `lo..=hi` from ∞ (a NaN stays out), stored
/// from `offset` as f32 ([`Window`]): in one pass for two or three rows (a slew limit of one
/// level), else a block of points at a time in f64. Four lanes to an instruction where the CPU
/// has AVX2: the same IEEE operations in the same order, so the same bits.
#[inline]
fn window_minimum(out: &mut [MaybeUninit<f32>], w: &Window<'_>) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { window_minimum_avx2(out, w) };
        return;
    }
    window_minimum_kernel(out, w);
}

/// [`window_minimum_kernel`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn window_minimum_avx2(out: &mut [MaybeUninit<f32>], w: &Window<'_>) {
    window_minimum_kernel(out, w);
}

/// [`window_minimum`]'s loops.
#[inline(always)]
fn window_minimum_kernel(out: &mut [MaybeUninit<f32>], w: &Window<'_>) {
    let Window {
        lo,
        hi,
        rows,
        offset,
    } = *w;
    let store = |v: f64| MaybeUninit::new((v - offset) as f32);
    match hi.checked_sub(lo) {
        Some(1) => {
            for ((o, a), b) in out.iter_mut().zip(rows(lo)).zip(rows(hi)) {
                *o = store(least(least(f64::INFINITY, *a), *b));
            }
            return;
        }
        Some(2) => {
            let rows = rows(lo).iter().zip(rows(lo + 1)).zip(rows(hi));
            for (o, ((a, b), c)) in out.iter_mut().zip(rows) {
                *o = store(least(least(least(f64::INFINITY, *a), *b), *c));
            }
            return;
        }
        _ => {}
    }
    for (k, out) in out.chunks_mut(WINDOW_BLOCK).enumerate() {
        let x = k * WINDOW_BLOCK;
        let mut block = [f64::INFINITY; WINDOW_BLOCK];
        let block = &mut block[..out.len()];
        for u in lo..=hi {
            for (o, v) in block.iter_mut().zip(&rows(u)[x..]) {
                *o = least(*o, *v);
            }
        }
        for (o, v) in out.iter_mut().zip(block.iter()) {
            *o = store(*v);
        }
    }
}

/// The levels a path from `from` can have applied just before `stage` (at stage − 1),
/// inclusive: the anchor's own before its stage, widening by the slew each stage after (every
/// level without an anchor or a slew limit, and before the anchor's stage).
fn levels_applied_before(
    lat: &crate::lattice::Lattice,
    from: Option<Anchor>,
    stage: usize,
) -> (usize, usize) {
    match (from, lat.slew) {
        (Some(Anchor { level: l, stage: s }), Some(k)) if stage >= s => {
            let reach = k.saturating_mul(stage - s);
            (
                l.saturating_sub(reach),
                l.saturating_add(reach).min(lat.top()),
            )
        }
        _ => (0, lat.top()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Lattice;

    /// Two modes over 11 grid points (x = 0..10); mode 1's transitions are mode 0's at x in
    /// 3..7 and dearer elsewhere. It names `named` as shared.
    struct TwoModes {
        lattice: Lattice,
        named: Vec<SharedSteps>,
    }

    impl Problem for TwoModes {
        type State = (usize, f64);
        fn stages(&self) -> usize {
            3
        }
        fn initial_state(&self) -> (usize, f64) {
            (0, 5.0)
        }
        fn lattice(&self) -> &Lattice {
            &self.lattice
        }
        fn transition(
            &self,
            _stage: usize,
            &(m, x): &(usize, f64),
            u: f64,
        ) -> Transition<(usize, f64)> {
            let extra = if m == 1 && !(3.0..7.0).contains(&x) {
                1.0 + 0.01 * x
            } else {
                0.0
            };
            let next = (x + 2.0 * u).clamp(0.0, 10.0);
            Transition {
                next: (usize::from(next > 5.0), next),
                cost: 0.1 * (x - 4.0) * (x - 4.0) + u * u + extra,
                feasible: true,
            }
        }
        fn terminal_cost(&self, _s: &(usize, f64)) -> f64 {
            0.0
        }
    }

    impl DpProblem for TwoModes {
        fn grid_len(&self) -> usize {
            11
        }
        fn grid_state(&self, _stage: usize, j: usize) -> (usize, f64) {
            (0, j as f64)
        }
        fn grid_state_in_mode(&self, _stage: usize, j: usize, mode: usize) -> (usize, f64) {
            (mode, j as f64)
        }
        fn grid_position(&self, _stage: usize, s: &(usize, f64)) -> f64 {
            s.1
        }
        fn modes(&self) -> usize {
            2
        }
        fn mode_of(&self, _stage: usize, s: &(usize, f64)) -> usize {
            s.0
        }
        fn grid_steps(
            &self,
            stage: usize,
            u: f64,
            out: &mut [GridStep],
            shared: &mut Vec<SharedSteps>,
        ) {
            grid_steps_one_by_one(self, stage, u, out);
            shared.clone_from(&self.named);
        }
    }

    /// One backward stage of `p` from a next layer that differs by mode and point.
    fn stage_values(p: &TwoModes) -> Vec<f64> {
        let shape = Layout::of(p);
        let next: Vec<f64> = (0..shape.modes * shape.prev * shape.grid)
            .map(|k| ((k % 11) as f64 - 5.0).powi(2) + (k / 11) as f64 * 0.3)
            .collect();
        let offset = offset_above(least_of(&next));
        let next = Layer {
            offset,
            values: next.iter().map(|&v| (v - offset) as f32).collect(),
        };
        let (mut q, mut cur, mut evals) = (Vec::new(), Layer::default(), 0);
        backward_stage(
            p,
            p.lattice(),
            shape,
            1,
            &next,
            None,
            &mut evals,
            &mut q,
            &mut cur,
        );
        cur.values
            .iter()
            .map(|&v| cur.offset + f64::from(v))
            .collect()
    }

    #[test]
    fn the_backward_pass_copies_the_values_of_shared_runs_exactly() {
        let lattice = Lattice::new(-1.0, 1.0, 0.5, None).unwrap();
        let run = |mode, from, start, end| SharedSteps {
            mode,
            from,
            start,
            end,
        };
        let plain = stage_values(&TwoModes {
            lattice,
            named: Vec::new(),
        });
        // The true run, and runs the pass must not use: from a later mode, from itself, out
        // of order, past the grid.
        let named = vec![
            run(0, 1, 0, 11),
            run(1, 0, 3, 7),
            run(1, 1, 7, 9),
            run(1, 0, 4, 6),
            run(1, 0, 9, 12),
        ];
        let shared = stage_values(&TwoModes { lattice, named });
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&shared), bits(&plain));
        // A run named where the steps differ is copied as named: the pass does read the runs.
        let wrong = stage_values(&TwoModes {
            lattice,
            named: vec![run(1, 0, 0, 3)],
        });
        assert_ne!(bits(&wrong), bits(&plain));
    }

    /// A run of steps is valued as step by step: its cost plus the value interpolated where it
    /// lands (clamped to the row, a NaN position at its first point), ∞ without a row; the
    /// kernel the CPU takes and the plain one alike.
    #[test]
    fn a_run_of_steps_is_valued_as_each_step_alone() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
        let row: Vec<f32> = (0..9).map(|_| rng.random_range(-5.0..5.0_f32)).collect();
        let positions = [f64::NAN, -1.0, 0.0, 7.5, 8.0, 9.5, f64::INFINITY];
        let steps: Vec<GridStep> = (0..37)
            .map(|k| GridStep {
                cost: rng.random_range(0.0..2.0),
                position: positions
                    .get(k)
                    .copied()
                    .unwrap_or_else(|| rng.random_range(0.0..8.0)),
                mode: 0,
            })
            .collect();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let expect: Vec<f64> = steps
            .iter()
            .map(|s| s.cost + interp(&row, s.position))
            .collect();
        let mut got = vec![0.0; steps.len()];
        value_run(&mut got, &steps, Some(&row));
        assert_eq!(bits(&got), bits(&expect));
        value_run_kernel(&mut got, &steps, &row);
        assert_eq!(bits(&got), bits(&expect));
        value_run(&mut got, &steps, None);
        assert!(got.iter().all(|&v| v == f64::INFINITY));
    }

    /// The window minimum's one-pass windows and its blocks give, bit for bit, the least of
    /// each point's rows in row order from ∞ with NaN left out, the kernel the CPU takes and
    /// the plain one alike: over NaN, ±∞, ±0 and ties, for windows of one to five rows and
    /// rows longer than a block.
    #[test]
    fn the_window_minimum_is_the_least_of_its_rows_in_order() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let specials = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1.0];
        let g = WINDOW_BLOCK * 2 + 7;
        let rows: Vec<Vec<f64>> = (0..7)
            .map(|_| {
                (0..g)
                    .map(|_| {
                        if rng.random_bool(0.3) {
                            specials[rng.random_range(0..specials.len())]
                        } else {
                            rng.random_range(-3.0..3.0_f64).round()
                        }
                    })
                    .collect()
            })
            .collect();
        let row = |u: usize| &rows[u][..];
        // An offset of 0 keeps the sign of a least zero, which the rows' order decides.
        for (offset, lo, hi) in
            (0..3).flat_map(|lo| (lo..lo + 5).flat_map(move |hi| [(0.0, lo, hi), (0.5, lo, hi)]))
        {
            let expect: Vec<u32> = (0..g)
                .map(|x| {
                    let v = (lo..=hi).fold(f64::INFINITY, |o, u| least(o, rows[u][x]));
                    ((v - offset) as f32).to_bits()
                })
                .collect();
            let w = Window {
                lo,
                hi,
                rows: &row,
                offset,
            };
            for kernel in [window_minimum, window_minimum_kernel] {
                let mut out = vec![MaybeUninit::new(f32::NAN); g];
                kernel(&mut out, &w);
                // SAFETY: every value was initialised above.
                let got: Vec<u32> = out
                    .iter()
                    .map(|v| unsafe { v.assume_init() }.to_bits())
                    .collect();
                assert_eq!(got, expect, "rows {lo}..={hi}, offset {offset}");
            }
        }
    }
}
