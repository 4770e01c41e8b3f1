//! The default bee colony, designed for lattice paths (controls over N stages with a slew limit).
//!
//! Differences from the thesis' colony ([`crate::ThesisAbc`]), each chosen for these problems:
//! - **Seeding**: a golden-section line search over constant-level paths (often near-optimal on a
//!   hill: the thesis itself found an even spread), plus a warm start (e.g. the previous plan shifted
//!   by one stage) when given; the rest of the colony are perturbations of those.
//! - **Moves** that respect the slew limit by construction (a forward clamp turns any edit into
//!   ramps): shift a window up or down, transfer (raise one window, lower another: moves a spent
//!   budget in time), copy a window from the best path, flatten a window, or re-draw a suffix as a
//!   random walk (the thesis' scout move, kept for diversity).
//! - **Prefix caching**: every path keeps its states and cumulative costs, so a candidate is
//!   simulated only from its first changed stage; with non-negative costs a candidate is abandoned
//!   as soon as its partial cost reaches the cost it must beat.
//! - **Phases**: employed (one move per bee), onlookers (extra local trials given to bees by
//!   rank-based roulette), scouts (bees stuck for `trial_limit` trials restart near the best).
//! - **Budgets**: iterations, evaluations, wall-clock deadline, and a stall limit.
//! - **Parallel and deterministic**: candidates are simulated with rayon; each draws from its own
//!   random stream keyed by (seed, iteration, phase, bee), and bees are updated only from their own
//!   candidates, so a seed gives the same path for any number of threads (deadlines aside).
//! - **No allocation in steady state**: the colony's buffers live in the [`Abc`] value and are
//!   reused by the next `solve` of the same size.

use std::time::Instant;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::lagrangian::{LagrangianConfig, LagrangianSeeder};
use crate::lattice::Lattice;
use crate::path::Path;
use crate::problem::Problem;
use crate::report::{ConvergencePoint, Solution};
use crate::rng::stream;

/// Colony size, budgets and move parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AbcConfig {
    pub population: usize,
    pub max_iterations: usize,
    /// Stop after this many transitions (None: no limit).
    pub max_evaluations: Option<u64>,
    /// Stop after this wall time, s (None: no limit). Makes results machine-dependent.
    pub deadline_s: Option<f64>,
    /// Stop after this many iterations without improvement.
    pub stall_iterations: usize,
    /// A bee that failed this many trials in a row restarts near the best (scout).
    pub trial_limit: u32,
    /// Longest window a move edits, stages (0: a quarter of the stages).
    pub max_window: usize,
    /// Constant-level paths tried by the seeding line search.
    pub line_search_evaluations: usize,
    /// Lagrangian seeding for problems with a scalar resource (band 0: off).
    pub lagrangian: LagrangianConfig,
    pub seed: u64,
    /// Spread the bees (and the seeder's table rows) over the rayon pool; false keeps them on
    /// the calling thread. The result is the same either way: a caller whose cores are taken by
    /// other processes runs on one thread rather than wait at every iteration for a worker the
    /// scheduler has set aside.
    pub parallel: bool,
}

impl Default for AbcConfig {
    fn default() -> Self {
        AbcConfig {
            population: 8,
            max_iterations: 60,
            max_evaluations: None,
            deadline_s: None,
            stall_iterations: 12,
            trial_limit: 6,
            max_window: 0,
            line_search_evaluations: 6,
            lagrangian: LagrangianConfig::default(),
            seed: 1,
            parallel: true,
        }
    }
}

struct Bee<S> {
    path: Path<S>,
    cand: Path<S>,
    trials: u32,
    onlooker_trials: u32,
}

/// The default bee colony with reusable buffers.
pub struct Abc<S> {
    pub config: AbcConfig,
    bees: Vec<Bee<S>>,
    best: Option<Path<S>>,
    /// The seeding's reference path (warm start or best constant, then the Lagrangian seed).
    reference: Option<Path<S>>,
    seeder: LagrangianSeeder,
    convergence: Vec<ConvergencePoint>,
    fitness: Vec<f64>,
    order: Vec<usize>,
}

#[derive(Clone, Copy)]
struct MoveCtx<'a, S> {
    best: &'a Path<S>,
    max_window: usize,
    max_delta: usize,
}

/// Copies a warm start of any length into `levels` (shorter: padded with its last level).
fn fill_from_warm_start(levels: &mut [u16], warm: &[u16], lat: &Lattice) {
    for (i, l) in levels.iter_mut().enumerate() {
        *l = warm[i.min(warm.len() - 1)].min(lat.top() as u16);
    }
}

/// Applies one random move to `cand` (a copy of its parent); returns the first changed stage.
fn random_move<S: Copy, R: Rng>(
    lat: &Lattice,
    cand: &mut Path<S>,
    ctx: MoveCtx<'_, S>,
    rng: &mut R,
    local: bool,
) -> usize {
    let n = cand.levels.len();
    let a = rng.random_range(0..n);
    let maxw = if local {
        (ctx.max_window / 4).max(2)
    } else {
        ctx.max_window
    };
    let len = rng.random_range(1..=maxw.max(1)).min(n - a);
    let top = lat.top() as i64;
    let kind = if local {
        rng.random_range(0..60)
    } else {
        rng.random_range(0..100)
    };
    let shift = |levels: &mut [u16], d: i64| {
        for l in levels {
            *l = (*l as i64 + d).clamp(0, top) as u16;
        }
    };
    let d = if local {
        1
    } else {
        rng.random_range(1..=ctx.max_delta.max(1))
    } as i64;
    let d = if rng.random::<bool>() { d } else { -d };
    let mut first = a;
    match kind {
        0..=29 => shift(&mut cand.levels[a..a + len], d),
        30..=59 => {
            // Transfer: raise one window and lower another by the same amount, which keeps a
            // budget (e.g. battery charge) roughly spent while moving it in time.
            let b = rng.random_range(0..n);
            let len_b = len.min(n - b);
            shift(&mut cand.levels[a..a + len], d);
            shift(&mut cand.levels[b..b + len_b], -d);
            first = a.min(b);
        }
        60..=79 => cand.levels[a..a + len].copy_from_slice(&ctx.best.levels[a..a + len]),
        80..=89 => {
            let v = cand.levels[a];
            cand.levels[a..a + len].fill(v);
        }
        _ => {
            // Random walk from `a` to the end, ±1 level per stage.
            let mut prev = if a == 0 {
                lat.initial_level.unwrap_or(cand.levels[0] as usize)
            } else {
                cand.levels[a - 1] as usize
            } as i64;
            for l in &mut cand.levels[a..] {
                prev = (prev + rng.random_range(-1..=1i64)).clamp(0, top);
                *l = prev as u16;
            }
        }
    }
    lat.clamp_forward(&mut cand.levels, first);
    first
}

impl<S: Copy + Send + Sync> Abc<S> {
    pub fn new(config: AbcConfig) -> Self {
        Abc {
            config,
            bees: Vec::new(),
            best: None,
            reference: None,
            seeder: LagrangianSeeder::default(),
            convergence: Vec::new(),
            fitness: Vec::new(),
            order: Vec::new(),
        }
    }

    fn ensure_buffers<P: Problem<State = S>>(&mut self, p: &P) {
        let n = p.stages();
        let npop = self.config.population.max(2);
        if self.bees.len() == npop && self.best.is_some() {
            // Same colony, maybe another horizon length: resized in place.
            if self.bees[0].path.levels.len() != n {
                for b in &mut self.bees {
                    b.path.fit(p);
                    b.cand.fit(p);
                }
                for path in [&mut self.best, &mut self.reference].into_iter().flatten() {
                    path.fit(p);
                }
            }
        } else {
            self.bees = (0..npop)
                .map(|_| Bee {
                    path: Path::new(p),
                    cand: Path::new(p),
                    trials: 0,
                    onlooker_trials: 0,
                })
                .collect();
            self.best = Some(Path::new(p));
            self.reference = Some(Path::new(p));
            self.fitness = vec![0.0; npop];
            self.order = (0..npop).collect();
            self.convergence = Vec::with_capacity(self.config.max_iterations + 2);
        }
        self.convergence.clear();
        for b in &mut self.bees {
            b.trials = 0;
            b.onlooker_trials = 0;
            // The initial state may differ between solves (receding horizon).
            b.path.states[0] = p.initial_state();
            b.cand.states[0] = p.initial_state();
        }
    }

    /// Optimises `p`, starting from `warm_start` levels if given (any length: shorter is padded
    /// with its last level, longer is cut).
    pub fn solve<P: Problem<State = S>>(&mut self, p: &P, warm_start: Option<&[u16]>) -> Solution {
        let mut out = Solution::empty();
        self.solve_into(p, warm_start, &mut out);
        out
    }

    /// [`Self::solve`] into `out`, reusing its vectors: a receding-horizon planner that keeps
    /// one `Solution` allocates nothing in steady state.
    pub fn solve_into<P: Problem<State = S>>(
        &mut self,
        p: &P,
        warm_start: Option<&[u16]>,
        out: &mut Solution,
    ) {
        self.solve_seeded_into(p, warm_start, None, out);
    }

    /// [`Self::solve_into`] with a plan from another solver in the first colony: `seed` (padded
    /// or cut as a warm start is) replaces the third constant and what a third of the bees start
    /// from (perturbed), so the colony explores around it as well as around its own seeding,
    /// and (with three bees or more) the answer is never worse than the seed.
    pub fn solve_seeded_into<P: Problem<State = S>>(
        &mut self,
        p: &P,
        warm_start: Option<&[u16]>,
        seed: Option<&[u16]>,
        out: &mut Solution,
    ) {
        let t0 = Instant::now();
        let n = p.stages();
        let lat = *p.lattice();
        out.levels.clear();
        out.controls.clear();
        out.convergence.clear();
        if n == 0 {
            out.cost = p.terminal_cost(&p.initial_state());
            out.feasible = true;
            out.evaluations = 0;
            out.wall_time_s = 0.0;
            return;
        }
        self.ensure_buffers(p);
        let cfg = self.config;
        let npop = self.bees.len();
        let max_window = if cfg.max_window == 0 {
            (n / 4).max(2)
        } else {
            cfg.max_window
        };
        let max_delta = (lat.levels / 10).max(1);
        let mut evals: u64 = 0;
        // One task for the whole colony keeps it on this thread.
        let min_bees_per_task = if cfg.parallel { 1 } else { npop.max(1) };

        // Seeding 1: golden-section search over constant levels (done sequentially; each is a full path).
        let mut seeds: [(f64, usize); 3] = [(f64::INFINITY, 0); 3];
        {
            let scratch = &mut self.bees[0].cand;
            let mut eval_const = |level: usize, evals: &mut u64| {
                scratch.levels.fill(level as u16);
                lat.clamp_forward(&mut scratch.levels, 0);
                *evals += scratch.simulate_from(p, 0);
                let c = scratch.total;
                if c < seeds[2].0 {
                    seeds[2] = (c, level);
                    seeds.sort_by(|a, b| a.0.total_cmp(&b.0));
                }
                c
            };
            let (mut lo, mut hi) = (0usize, lat.top());
            let budget = cfg.line_search_evaluations.max(2);
            let mut used = 0;
            let phi = 0.618_033_988_75;
            let mut x1 = hi - ((hi - lo) as f64 * phi).round() as usize;
            let mut x2 = lo + ((hi - lo) as f64 * phi).round() as usize;
            let mut f1 = eval_const(x1, &mut evals);
            let mut f2 = eval_const(x2, &mut evals);
            used += 2;
            while used < budget && hi > lo + 2 {
                if f1 <= f2 {
                    hi = x2;
                    x2 = x1;
                    f2 = f1;
                    x1 = hi - ((hi - lo) as f64 * phi).round() as usize;
                    f1 = eval_const(x1, &mut evals);
                } else {
                    lo = x1;
                    x1 = x2;
                    f1 = f2;
                    x2 = lo + ((hi - lo) as f64 * phi).round() as usize;
                    f2 = eval_const(x2, &mut evals);
                }
                used += 1;
            }
        }
        // Seeding 2: the reference path is the warm start (or the best constant), improved by the
        // Lagrangian surrogate where the problem has a resource.
        let warm_start = warm_start.filter(|w| !w.is_empty());
        let seed = seed.filter(|s| !s.is_empty());
        let reference = self.reference.as_mut().expect("buffers");
        reference.states[0] = p.initial_state();
        match warm_start {
            Some(w) => fill_from_warm_start(&mut reference.levels, w, &lat),
            None => reference.levels.fill(seeds[0].1 as u16),
        }
        lat.clamp_forward(&mut reference.levels, 0);
        evals += reference.simulate_from(p, 0);
        if warm_start.is_none() || cfg.lagrangian.with_warm_start {
            evals += self
                .seeder
                .improve(
                    p,
                    cfg.lagrangian,
                    cfg.parallel,
                    reference,
                    &mut self.bees[0].cand,
                )
                .transitions;
        }
        let reference = &*reference;
        // Seeding 3: bee 0 = the reference; the others, for diversity, what seeded it: the warm
        // start (or best constant) and the next best constants, perturbed from bee 3 on; a
        // given seed takes bee 2 and the warm start's place.
        for (b, bee) in self.bees.iter_mut().enumerate() {
            let levels = &mut bee.path.levels;
            match (b, b % 3, warm_start, seed) {
                (0, ..) => levels.copy_from_slice(&reference.levels),
                (_, 0, _, Some(s)) | (2, _, _, Some(s)) => fill_from_warm_start(levels, s, &lat),
                (_, 0, Some(w), _) => fill_from_warm_start(levels, w, &lat),
                (_, k, ..) => levels.fill(seeds[k].1 as u16),
            }
            lat.clamp_forward(levels, 0);
        }
        // The perturbation moves below may copy windows from bee 1's path (not the reference, to
        // keep the colony diverse).
        let snapshot = self.best.as_mut().expect("buffers");
        snapshot
            .levels
            .copy_from_slice(&self.bees[1.min(npop - 1)].path.levels);
        let snapshot = &*snapshot;
        evals += self
            .bees
            .par_iter_mut()
            .enumerate()
            .with_min_len(min_bees_per_task)
            .map(|(b, bee)| {
                let mut rng = stream(cfg.seed, 0, 0, b as u64);
                if b == 0 {
                    bee.path.copy_from(reference);
                    return 0;
                }
                if b >= 3 {
                    let ctx = MoveCtx {
                        best: snapshot,
                        max_window,
                        max_delta,
                    };
                    for _ in 0..3 {
                        random_move(&lat, &mut bee.path, ctx, &mut rng, false);
                    }
                }
                bee.path.simulate_from(p, 0)
            })
            .sum::<u64>();
        let best = self.best.as_mut().expect("buffers");
        let mut bi = 0;
        for (i, b) in self.bees.iter().enumerate() {
            if b.path.total < self.bees[bi].path.total {
                bi = i;
            }
        }
        best.copy_from(&self.bees[bi].path);
        if seeds[0].0 < best.total {
            // The line search found something better than the colony: keep it.
            let scratch = &mut self.bees[bi].cand;
            scratch.levels.fill(seeds[0].1 as u16);
            lat.clamp_forward(&mut scratch.levels, 0);
            evals += scratch.simulate_from(p, 0);
            best.copy_from(scratch);
        }
        self.convergence.push(ConvergencePoint {
            iteration: 0,
            evaluations: evals,
            best_cost: best.total,
        });

        let bounded = p.nonnegative_costs();
        let mut stall = 0;
        for it in 1..=cfg.max_iterations {
            let before = self.best.as_ref().expect("buffers").total;
            // Onlooker allotment: rank-based roulette, drawn sequentially (deterministic).
            self.order.sort_by(|&a, &b| {
                self.bees[a]
                    .path
                    .total
                    .total_cmp(&self.bees[b].path.total)
                    .then(a.cmp(&b))
            });
            for (rank, &b) in self.order.iter().enumerate() {
                self.fitness[b] = (npop - rank) as f64;
            }
            let total_fit: f64 = self.fitness.iter().sum();
            let mut orng = stream(cfg.seed, it as u64, 2, 0);
            for b in &mut self.bees {
                b.onlooker_trials = 0;
            }
            for _ in 0..npop {
                let mut r = orng.random::<f64>() * total_fit;
                let mut pick = npop - 1;
                for (k, f) in self.fitness.iter().enumerate() {
                    if r < *f {
                        pick = k;
                        break;
                    }
                    r -= f;
                }
                self.bees[pick].onlooker_trials += 1;
            }
            let best_ref: &Path<S> = self.best.as_ref().expect("buffers");
            let ctx = MoveCtx {
                best: best_ref,
                max_window,
                max_delta,
            };
            let trial_limit = cfg.trial_limit;
            evals += self
                .bees
                .par_iter_mut()
                .enumerate()
                .with_min_len(min_bees_per_task)
                .map(|(b, bee)| {
                    let mut e = 0u64;
                    let mut rng: ChaCha8Rng = stream(cfg.seed, it as u64, 1, b as u64);
                    let try_move =
                        |bee: &mut Bee<S>, rng: &mut ChaCha8Rng, local: bool, e: &mut u64| {
                            bee.cand.copy_from(&bee.path);
                            let from = random_move(&lat, &mut bee.cand, ctx, rng, local);
                            let better = if bounded {
                                bee.cand
                                    .simulate_bounded(p, from, bee.path.total, e)
                                    .is_some_and(|c| c < bee.path.total)
                            } else {
                                *e += bee.cand.simulate_from(p, from);
                                bee.cand.total < bee.path.total
                            };
                            if better {
                                std::mem::swap(&mut bee.path, &mut bee.cand);
                                bee.trials = 0;
                            } else {
                                bee.trials += 1;
                            }
                        };
                    // Employed move, then onlooker trials (local refinement).
                    try_move(bee, &mut rng, false, &mut e);
                    for _ in 0..bee.onlooker_trials {
                        try_move(bee, &mut rng, true, &mut e);
                    }
                    // Scout: restart near the best after too many failures.
                    if bee.trials >= trial_limit && bee.path.total > ctx.best.total {
                        bee.path.copy_from(ctx.best);
                        let mut from = bee.path.levels.len();
                        for _ in 0..3 {
                            from = from.min(random_move(&lat, &mut bee.path, ctx, &mut rng, false));
                        }
                        e += bee.path.simulate_from(p, from);
                        bee.trials = 0;
                    }
                    e
                })
                .sum::<u64>();
            let best = self.best.as_mut().expect("buffers");
            for b in &self.bees {
                if b.path.total < best.total {
                    best.copy_from(&b.path);
                }
            }
            self.convergence.push(ConvergencePoint {
                iteration: it as u32,
                evaluations: evals,
                best_cost: best.total,
            });
            stall = if best.total < before - 1e-12 * before.abs().max(1.0) {
                0
            } else {
                stall + 1
            };
            if stall >= cfg.stall_iterations
                || cfg.max_evaluations.is_some_and(|m| evals >= m)
                || cfg
                    .deadline_s
                    .is_some_and(|d| t0.elapsed().as_secs_f64() >= d)
            {
                break;
            }
        }
        let best = self.best.as_ref().expect("buffers");
        out.levels.extend_from_slice(&best.levels);
        out.controls
            .extend(best.levels.iter().map(|&l| lat.value(l as usize)));
        out.cost = best.total;
        out.feasible = best.feasible();
        out.evaluations = evals;
        out.wall_time_s = t0.elapsed().as_secs_f64();
        out.convergence.extend_from_slice(&self.convergence);
    }
}
