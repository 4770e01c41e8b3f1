//! Optimisers against known optima, each other, and the thesis' colony.

use abc_opt::dp::CheckpointStrides;
use abc_opt::synthetic::{BoostClimb, ChargeBudget};
use abc_opt::{
    evaluate, exhaustive_search, Abc, AbcConfig, DpProblem, DpWorkspace, DynamicProgramming,
    Lattice, Problem, ThesisAbc, ThesisAbcConfig, Transition,
};

/// DP's solution of `p`, checked against exhaustive search: the same cost, admissible paths
/// whose reported costs are their real costs, both feasible.
fn dp_agreeing_with_exhaustive_search(p: &ChargeBudget, seed: u64) -> abc_opt::Solution {
    let ex = exhaustive_search(p, 1 << 24).unwrap();
    let dp = DynamicProgramming::default().solve(p).unwrap();
    assert!(
        (ex.cost - dp.cost).abs() < 1e-9,
        "seed {seed}: exhaustive {} dp {}",
        ex.cost,
        dp.cost
    );
    assert!(p.lattice().admissible(&dp.levels) && p.lattice().admissible(&ex.levels));
    assert!((evaluate(p, &dp.levels).0 - dp.cost).abs() < 1e-9);
    assert!((evaluate(p, &ex.levels).0 - ex.cost).abs() < 1e-9);
    assert!(ex.feasible && dp.feasible);
    dp
}

#[test]
fn exhaustive_and_dp_agree_on_grid_exact_problems() {
    for (seed, slew) in [(1, None), (2, Some(1)), (3, Some(2)), (4, None)] {
        dp_agreeing_with_exhaustive_search(&ChargeBudget::random(8, 5, slew, seed), seed);
    }
}

/// With an initial level and a slew limit, DP computes only the controls a path can reach
/// (the first stages' few) and still finds the optimum.
#[test]
fn dp_from_an_initial_level_finds_the_optimum_computing_only_reachable_controls() {
    for (seed, slew, initial) in [(5, 1, 0), (6, 1, 3), (7, 2, 6), (8, 1, 6)] {
        let mut p = ChargeBudget::random(8, 7, Some(slew), seed);
        let free = DynamicProgramming::default().solve(&p).unwrap();
        p.lattice.initial_level = Some(initial);
        let dp = dp_agreeing_with_exhaustive_search(&p, seed);
        // Stage i reaches initial ± slew·(i + 1): 8 stages of 7 levels, the first ones fewer.
        assert!(
            dp.evaluations < free.evaluations,
            "seed {seed}: {} evaluations from level {initial}, {} free",
            dp.evaluations,
            free.evaluations
        );
    }
}

/// A charge budget whose every stage costs `base` more: a cost-to-go many orders of magnitude
/// above the differences that decide the plan.
struct Heavy {
    inner: ChargeBudget,
    base: f64,
}

impl Problem for Heavy {
    type State = i32;
    fn stages(&self) -> usize {
        self.inner.stages()
    }
    fn initial_state(&self) -> i32 {
        self.inner.initial_state()
    }
    fn lattice(&self) -> &Lattice {
        self.inner.lattice()
    }
    fn transition(&self, stage: usize, state: &i32, u: f64) -> Transition<i32> {
        let mut t = self.inner.transition(stage, state, u);
        t.cost += self.base;
        t
    }
    fn terminal_cost(&self, state: &i32) -> f64 {
        self.inner.terminal_cost(state)
    }
}

impl DpProblem for Heavy {
    fn grid_len(&self) -> usize {
        self.inner.grid_len()
    }
    fn grid_state(&self, stage: usize, j: usize) -> i32 {
        self.inner.grid_state(stage, j)
    }
    fn grid_position(&self, stage: usize, s: &i32) -> f64 {
        self.inner.grid_position(stage, s)
    }
}

/// DP keeps its value layers in f32 from each stage's least value: a cost-to-go of 10^8 (where
/// an f32 alone resolves only steps of 8) still decides as finely as exhaustive search, and as
/// the plain problem does.
#[test]
fn dp_decides_exactly_under_a_cost_to_go_far_above_its_spread() {
    for (seed, slew) in [(5, None), (6, Some(1)), (7, Some(2))] {
        let inner = ChargeBudget::random(8, 5, slew, seed);
        let plain = DynamicProgramming::default().solve(&inner).unwrap();
        let heavy = Heavy {
            inner,
            base: 1.25e7,
        };
        let ex = exhaustive_search(&heavy, 1 << 24).unwrap();
        let dp = DynamicProgramming::default().solve(&heavy).unwrap();
        assert_eq!(dp.levels, ex.levels, "seed {seed}");
        assert_eq!(dp.levels, plain.levels, "seed {seed}");
        assert!((dp.cost - ex.cost).abs() < 1e-6, "seed {seed}");
    }
}

#[test]
fn exhaustive_counts_every_tree_node_and_refuses_huge_spaces() {
    let p = ChargeBudget::random(6, 4, None, 9);
    let ex = exhaustive_search(&p, 1 << 20).unwrap();
    // 4 + 16 + … + 4^6 tree nodes, plus the re-simulated two-stage prefixes of the 16 tasks.
    let nodes: u64 = (1..=6).map(|k| 4u64.pow(k)).sum();
    assert_eq!(ex.evaluations, nodes + 16 - 4);
    assert!(exhaustive_search(&ChargeBudget::random(30, 5, None, 1), 1 << 20).is_err());
}

#[test]
fn dp_refuses_a_table_beyond_its_memory_bound() {
    let p = ChargeBudget::random(50, 21, Some(1), 1);
    let dp = DynamicProgramming {
        memory_limit_bytes: 1000,
        ..Default::default()
    };
    let e = dp.solve(&p).unwrap_err().to_string();
    assert!(e.contains("bytes"), "{e}");
    // 51 layers of 21 previous levels × 7 grid points, an f32 each.
    assert_eq!(
        DynamicProgramming::default().table_bytes(&p),
        51 * 21 * 7 * 4
    );
}

/// A memory limit below the whole table (and below `full_table_bytes`) makes DP keep
/// checkpoints within it, with the whole table's plan, rather than refuse.
#[test]
fn a_memory_limit_below_the_whole_table_takes_checkpoints() {
    let p = ChargeBudget::random(300, 7, Some(1), 3);
    let whole = DynamicProgramming::default();
    assert_eq!(whole.checkpoint_levels(&p), 1);
    let limit = whole.table_bytes(&p) / 2;
    let capped = DynamicProgramming {
        memory_limit_bytes: limit,
        ..Default::default()
    };
    assert!(limit < capped.full_table_bytes);
    assert!(capped.checkpoint_levels(&p) >= 2);
    assert!(capped.table_bytes(&p) <= limit);
    let (a, b) = (whole.solve(&p).unwrap(), capped.solve(&p).unwrap());
    assert_eq!(a.levels, b.levels);
    assert_eq!(a.cost, b.cost);
}

/// A whole table beyond [`abc_opt::dp::SMALL_TABLE_BYTES`] that fits the memory limit is still
/// checkpointed where its fresh pages cost more than the recomputation (at
/// [`abc_opt::dp::FRESH_LAYER_STAGES`], a third of a stage a layer), with the whole table's
/// plan for a few per cent more evaluations; counting memory as free (the default) keeps the
/// whole table.
#[test]
fn a_large_table_is_checkpointed_where_its_fresh_pages_cost_more_than_recomputing() {
    // 161 layers of 101 previous levels × 1 001 charges: 65 MB.
    let p = ChargeBudget::random_with_capacity(160, 101, Some(1), 21, 1000);
    let paged = DynamicProgramming {
        fresh_layer_stages: abc_opt::dp::FRESH_LAYER_STAGES,
        ..Default::default()
    };
    let free = DynamicProgramming::default();
    let (s, w) = (paged.storage(&p), free.storage(&p));
    assert_eq!(w.checkpoint_levels, 1);
    assert!(w.bytes > abc_opt::dp::SMALL_TABLE_BYTES && w.bytes <= paged.memory_limit_bytes);
    assert_eq!(s.whole_table_bytes, w.bytes);
    assert_eq!(s.checkpoint_levels, 2, "{s:?}");
    assert!(s.bytes * 3 < w.bytes, "{s:?}");
    let (a, b) = (free.solve(&p).unwrap(), paged.solve(&p).unwrap());
    assert_eq!(a.levels, b.levels);
    assert_eq!(a.cost, b.cost);
    assert!(
        (b.evaluations - a.evaluations) * 10 < a.evaluations,
        "{} vs {} evaluations",
        b.evaluations,
        a.evaluations
    );
}

/// On the hybrid-shaped climb (smooth, budget-constrained) the colony matches DP.
#[test]
fn abc_matches_dp_on_the_boost_climb() {
    for seed in 1..=4 {
        let p = BoostClimb::thesis_size(80, 0.01, seed);
        let dp = DynamicProgramming::default().solve(&p).unwrap();
        let mut abc = Abc::new(AbcConfig {
            seed,
            ..Default::default()
        });
        let s = abc.solve(&p, None);
        println!(
            "seed {seed}: abc {:.4} dp {:.4} ({} vs {} transitions)",
            s.cost, dp.cost, s.evaluations, dp.evaluations
        );
        assert!(
            s.cost <= dp.cost * 1.001,
            "seed {seed}: abc {} vs dp {}",
            s.cost,
            dp.cost
        );
        assert!(s.feasible && dp.feasible);
    }
}

/// On a rugged integer problem with hard state limits the colony is not exact: we state 5 %
/// (worst measured 4.4 % over these seeds; tighter capacities are worse, see docs/results.md).
#[test]
fn abc_is_within_five_percent_on_a_rugged_integer_problem() {
    for seed in 1..=6 {
        let p = ChargeBudget::random_with_capacity(16, 7, Some(2), seed, 20);
        let opt = DynamicProgramming::default().solve(&p).unwrap().cost;
        let mut abc = Abc::new(AbcConfig {
            seed,
            max_iterations: 300,
            stall_iterations: 80,
            ..Default::default()
        });
        let s = abc.solve(&p, None);
        assert!(
            s.cost <= opt * 1.05 + 1e-9,
            "seed {seed}: abc {} vs optimum {opt}",
            s.cost
        );
        assert!(p.lattice().admissible(&s.levels));
        assert!(
            (evaluate(&p, &s.levels).0 - s.cost).abs() < 1e-9,
            "reported cost is the path's cost"
        );
    }
}

#[test]
fn same_seed_same_path_for_1_2_and_4_threads() {
    let run = |threads: usize, thesis: bool| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let p = BoostClimb::thesis_size(80, 0.01, 3);
            if thesis {
                ThesisAbc::new(ThesisAbcConfig {
                    population: 20,
                    iterations: 10,
                    seed: 5,
                })
                .solve(&p)
                .levels
            } else {
                Abc::new(AbcConfig {
                    seed: 5,
                    ..Default::default()
                })
                .solve(&p, None)
                .levels
            }
        })
    };
    for thesis in [false, true] {
        let one = run(1, thesis);
        assert_eq!(one, run(2, thesis), "thesis={thesis}");
        assert_eq!(one, run(4, thesis), "thesis={thesis}");
    }
}

/// A problem that notes which pool thread (None: not a pool thread) simulates each transition.
struct ThreadsSeen<P> {
    inner: P,
    seen: std::sync::Mutex<std::collections::BTreeSet<Option<usize>>>,
}

impl<P: Problem> Problem for ThreadsSeen<P> {
    type State = P::State;
    fn stages(&self) -> usize {
        self.inner.stages()
    }
    fn initial_state(&self) -> Self::State {
        self.inner.initial_state()
    }
    fn lattice(&self) -> &abc_opt::Lattice {
        self.inner.lattice()
    }
    fn transition(
        &self,
        stage: usize,
        state: &Self::State,
        u: f64,
    ) -> abc_opt::Transition<P::State> {
        self.seen
            .lock()
            .unwrap()
            .insert(rayon::current_thread_index());
        self.inner.transition(stage, state, u)
    }
    fn terminal_cost(&self, state: &Self::State) -> f64 {
        self.inner.terminal_cost(state)
    }
    fn nonnegative_costs(&self) -> bool {
        self.inner.nonnegative_costs()
    }
    fn resource(&self, state: &Self::State) -> Option<f64> {
        self.inner.resource(state)
    }
}

/// Further pool solves the serial-colony test may take to see the pool spread its work.
const POOL_TRIES: usize = 20;

/// `parallel: false` (a caller whose cores are taken) keeps the colony and its Lagrangian
/// seeding on the calling thread and finds the path the pool finds.
#[test]
fn a_serial_colony_stays_on_its_thread_and_finds_the_pools_path() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let solve = |parallel: bool| {
        let p = ThreadsSeen {
            inner: ChargeBudget::random(60, 21, Some(3), 7),
            seen: Default::default(),
        };
        let sol = pool.install(|| {
            Abc::new(AbcConfig {
                seed: 3,
                population: 16,
                parallel,
                ..Default::default()
            })
            .solve(&p, None)
        });
        (sol.levels, sol.cost, p.seen.into_inner().unwrap())
    };
    let (pool_levels, pool_cost, mut pool_threads) = solve(true);
    // Work stealing is not promised: on a loaded machine the installing worker may run every
    // task before another wakes. Until the pool has been seen spreading, solve again (each
    // solve must find the same path).
    for _ in 0..POOL_TRIES {
        if pool_threads.len() > 1 {
            break;
        }
        let (l, c, t) = solve(true);
        assert_eq!((l, c.to_bits()), (pool_levels.clone(), pool_cost.to_bits()));
        pool_threads = t;
    }
    let (levels, cost, threads) = solve(false);
    assert_eq!(levels, pool_levels);
    assert_eq!(cost.to_bits(), pool_cost.to_bits());
    assert_eq!(threads.len(), 1, "serial colony ran on {threads:?}");
    assert!(
        pool_threads.len() > 1,
        "the pool's colony ran on {pool_threads:?} in {} solves",
        POOL_TRIES + 1
    );
}

#[test]
fn buffers_are_reused_across_solves_with_warm_start() {
    let p = BoostClimb::thesis_size(80, 0.01, 4);
    let mut abc = Abc::new(AbcConfig::default());
    let first = abc.solve(&p, None);
    // Warm-started from its own answer, the colony can only keep or improve it.
    let second = abc.solve(&p, Some(&first.levels));
    assert!(second.cost <= first.cost + 1e-12);
}

/// Thesis size (80 segments, Δ = 0.01, 50 bees × 50 iterations): the default colony must be at
/// least as good on average over seeds and reach the thesis colony's final cost with at least 20×
/// fewer transitions (every transition the default colony spends, seeding included, is counted).
#[test]
fn default_abc_beats_thesis_abc_at_thesis_size() {
    let (mut sum_thesis, mut sum_default) = (0.0, 0.0);
    for seed in 1..=5u64 {
        let p = BoostClimb::thesis_size(80, 0.01, seed);
        let thesis = ThesisAbc::new(ThesisAbcConfig {
            population: 50,
            iterations: 50,
            seed,
        })
        .solve(&p);
        let mut abc = Abc::new(AbcConfig {
            seed,
            max_iterations: 200,
            stall_iterations: 40,
            ..Default::default()
        });
        let ours = abc.solve(&p, None);
        let reach = ours.evaluations_to_reach(thesis.cost).unwrap_or_else(|| {
            panic!(
                "seed {seed}: default {} never reached thesis {}",
                ours.cost, thesis.cost
            )
        });
        let ratio = thesis.evaluations as f64 / reach as f64;
        println!(
            "seed {seed}: thesis {:.4} g in {} transitions; default {:.4} g in {} (reached thesis cost after {reach}, {ratio:.1}x)",
            thesis.cost, thesis.evaluations, ours.cost, ours.evaluations
        );
        assert!(
            ratio >= 20.0,
            "seed {seed}: only {ratio:.1}x fewer transitions"
        );
        sum_thesis += thesis.cost;
        sum_default += ours.cost;
    }
    println!(
        "mean cost: thesis {:.4} default {:.4}",
        sum_thesis / 5.0,
        sum_default / 5.0
    );
    assert!(
        sum_default <= sum_thesis,
        "default {sum_default} vs thesis {sum_thesis}"
    );
}

#[test]
fn checkpointed_dp_gives_the_plan_of_the_full_table_in_less_memory() {
    for (stages, slew) in [(97, Some(1)), (50, None), (1, Some(2)), (2, Some(1))] {
        let p = ChargeBudget::random(stages, 9, slew, 7);
        let full = DynamicProgramming::default();
        let checkpointed = DynamicProgramming {
            full_table_bytes: 0,
            strides: CheckpointStrides::Even,
            ..Default::default()
        };
        let a = full.solve(&p).unwrap();
        let mut calls = (0, 0);
        let b = checkpointed
            .solve_with_progress(&p, &mut |done, total| calls = (done, total))
            .unwrap();
        assert_eq!(a.levels, b.levels, "{stages} stages");
        assert_eq!(a.cost, b.cost);
        assert_eq!(calls.0, calls.1, "progress ends at its total");
        if stages > 4 {
            assert!(
                checkpointed.table_bytes(&p) * 3 < full.table_bytes(&p),
                "{} vs {} bytes",
                checkpointed.table_bytes(&p),
                full.table_bytes(&p)
            );
        }
    }
}

/// A block the forward pass recomputes is read only by paths from the control applied just
/// before it, so with a slew limit DP values only the controls those can reach: on 41 control
/// levels with a slew of one, the two-level plan's recomputed blocks (of about √N stages, over
/// which the reachable controls widen by two a stage) cost under 70 % of a second whole backward
/// pass, and the plan is the full table's. Without a slew limit every control is reachable and
/// a recomputed block costs what it did in the first pass.
#[test]
fn recomputed_blocks_value_only_the_controls_reachable_from_the_one_applied() {
    for (stages, seed) in [(400, 11), (150, 12)] {
        let p = ChargeBudget::random(stages, 41, Some(1), seed);
        let full = DynamicProgramming::default().solve(&p).unwrap();
        let two = DynamicProgramming {
            full_table_bytes: 0,
            strides: CheckpointStrides::Even,
            ..Default::default()
        };
        assert_eq!(two.checkpoint_levels(&p), 2);
        let s = two.solve(&p).unwrap();
        assert_eq!(s.levels, full.levels, "{stages} stages");
        assert_eq!(s.cost, full.cost);
        let extra = s.evaluations - full.evaluations;
        assert!(
            extra * 10 < full.evaluations * 7,
            "{stages} stages: {extra} more evaluations than the full table's {}",
            full.evaluations
        );
    }
    let free = ChargeBudget::random(400, 41, None, 11);
    let full = DynamicProgramming::default().solve(&free).unwrap();
    let s = DynamicProgramming {
        full_table_bytes: 0,
        strides: CheckpointStrides::Even,
        ..Default::default()
    }
    .solve(&free)
    .unwrap();
    assert_eq!(s.levels, full.levels);
    assert!((s.evaluations - full.evaluations) * 10 > full.evaluations * 7);
}

/// With room beyond the least memory, checkpoints spaced for the least recomputation
/// (the default) give the full table's plan for fewer evaluations than evenly spaced ones at
/// the same limit, within it; and more room never costs more of them.
#[test]
fn checkpoints_spaced_by_the_memory_they_may_take_recompute_less() {
    for (stages, seed) in [(400, 11), (150, 12), (1000, 13)] {
        let p = ChargeBudget::random(stages, 41, Some(1), seed);
        let full = DynamicProgramming::default().solve(&p).unwrap();
        let even = |limit| DynamicProgramming {
            full_table_bytes: 0,
            memory_limit_bytes: limit,
            strides: CheckpointStrides::Even,
            ..Default::default()
        };
        let least = even(usize::MAX).table_bytes(&p);
        let mut last = u64::MAX;
        for room in [1, 2, 4, 8] {
            let limit = least * room;
            let fast = DynamicProgramming {
                strides: CheckpointStrides::Fastest,
                ..even(limit)
            };
            assert!(
                fast.table_bytes(&p) <= limit,
                "{stages} stages, limit {limit}"
            );
            let (e, f) = (even(limit).solve(&p).unwrap(), fast.solve(&p).unwrap());
            assert_eq!(f.levels, full.levels, "{stages} stages, limit {limit}");
            assert_eq!(f.cost, full.cost);
            assert!(f.evaluations <= last, "{stages} stages, limit {limit}");
            if room > 1 {
                assert!(
                    f.evaluations < e.evaluations,
                    "{stages} stages, limit {limit}: {} vs {} evaluations evenly spaced",
                    f.evaluations,
                    e.evaluations
                );
            }
            last = f.evaluations;
        }
        // Room for half the table: blocks of two or three stages, whose recomputation values
        // 5 and 7 of the 41 levels, cost about a tenth of a backward pass (evenly spaced: over
        // half of one).
        let half = DynamicProgramming {
            strides: CheckpointStrides::Fastest,
            ..even(DynamicProgramming::default().table_bytes(&p) / 2)
        }
        .solve(&p)
        .unwrap();
        let extra = half.evaluations - full.evaluations;
        assert!(
            extra * 20 < full.evaluations * 3,
            "{stages} stages: {extra} more than the full table's {}",
            full.evaluations
        );
    }
}

/// Where two checkpoint levels do not fit in the memory limit, DP checkpoints deeper (three,
/// four, … levels: one more backward pass of time each) and still gives the full table's plan;
/// it refuses only below what its deepest plan needs.
#[test]
fn deeper_checkpoints_fit_a_tighter_memory_limit_with_the_same_plan() {
    for (stages, slew, seed) in [(300, Some(1), 3), (131, None, 4), (64, Some(2), 5)] {
        let p = ChargeBudget::random(stages, 7, slew, seed);
        let full = DynamicProgramming::default().solve(&p).unwrap();
        let two = DynamicProgramming {
            full_table_bytes: 0,
            strides: CheckpointStrides::Even,
            ..Default::default()
        };
        assert_eq!(two.checkpoint_levels(&p), 2);
        let mut limit = two.table_bytes(&p);
        let mut seen = vec![];
        loop {
            limit = limit * 15 / 16;
            let dp = DynamicProgramming {
                full_table_bytes: 0,
                memory_limit_bytes: limit,
                strides: CheckpointStrides::Even,
                ..Default::default()
            };
            let mut calls = (0, 0);
            let Ok(s) = dp.solve_with_progress(&p, &mut |d, t| calls = (d, t)) else {
                break;
            };
            let levels = dp.checkpoint_levels(&p);
            assert!(
                dp.table_bytes(&p) <= limit,
                "{stages} stages, {levels} levels"
            );
            assert_eq!(s.levels, full.levels, "{stages} stages, {levels} levels");
            assert_eq!(s.cost, full.cost);
            assert_eq!(calls.0, calls.1, "progress ends at its total");
            // Each level recomputes at most one backward pass more.
            assert!(
                s.evaluations <= full.evaluations * levels as u64,
                "{stages} stages, {levels} levels: {} vs {}",
                s.evaluations,
                full.evaluations
            );
            if let Some(&(l, e)) = seen.last() {
                assert!(l < levels || e == s.evaluations, "{seen:?}");
                assert!(l == levels || e < s.evaluations, "{seen:?}");
            }
            seen.push((levels, s.evaluations));
        }
        assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0), "{seen:?}");
        let levels: Vec<usize> = seen.iter().map(|&(l, _)| l).collect();
        assert!(
            levels.contains(&3) && levels.contains(&4),
            "{stages} stages: {seen:?}"
        );
    }
}

/// [`ChargeBudget`] with a discrete mode: how many of the last controls were high (0, 1, 2 or
/// more), which makes a high control cheaper. Mode 2 cannot occur before stage 2 and mode 1
/// not at stage 0: those modes are not in use there, so the first layers are shorter.
#[derive(Debug, Clone)]
struct ChargeWithStreak(ChargeBudget);

impl ChargeWithStreak {
    fn high(&self, u: f64) -> bool {
        u >= ((self.0.lattice.levels - 1) / 2) as f64
    }
}

impl Problem for ChargeWithStreak {
    type State = (i32, usize);
    fn stages(&self) -> usize {
        self.0.stages()
    }
    fn initial_state(&self) -> (i32, usize) {
        (self.0.initial_state(), 0)
    }
    fn lattice(&self) -> &abc_opt::Lattice {
        self.0.lattice()
    }
    fn transition(
        &self,
        stage: usize,
        &(charge, streak): &(i32, usize),
        u: f64,
    ) -> abc_opt::Transition<(i32, usize)> {
        let t = self.0.transition(stage, &charge, u);
        let high = self.high(u);
        abc_opt::Transition {
            next: (t.next, if high { (streak + 1).min(2) } else { 0 }),
            cost: t.cost - if high { 0.3 * streak as f64 } else { 0.0 },
            feasible: t.feasible,
        }
    }
    fn terminal_cost(&self, &(charge, _): &(i32, usize)) -> f64 {
        self.0.terminal_cost(&charge)
    }
    fn nonnegative_costs(&self) -> bool {
        true
    }
}

impl abc_opt::DpProblem for ChargeWithStreak {
    fn grid_len(&self) -> usize {
        self.0.grid_len()
    }
    fn grid_state(&self, stage: usize, j: usize) -> (i32, usize) {
        (self.0.grid_state(stage, j), 0)
    }
    fn grid_position(&self, stage: usize, &(charge, _): &(i32, usize)) -> f64 {
        self.0.grid_position(stage, &charge)
    }
    fn modes(&self) -> usize {
        3
    }
    fn grid_state_in_mode(&self, stage: usize, j: usize, mode: usize) -> (i32, usize) {
        (self.0.grid_state(stage, j), mode)
    }
    fn mode_of(&self, _stage: usize, &(_, streak): &(i32, usize)) -> usize {
        streak
    }
    fn mode_in_use(&self, stage: usize, mode: usize) -> bool {
        mode <= stage
    }
}

/// DP with modes, some not in use at the first stages (their layers end early), is exact on a
/// grid-exact problem: it agrees with exhaustive search, with the full table and checkpointed.
#[test]
fn dp_with_modes_not_in_use_agrees_with_exhaustive_search() {
    for (seed, slew, stages) in [(1, None, 8), (2, Some(1), 8), (3, Some(2), 7), (4, None, 1)] {
        let p = ChargeWithStreak(ChargeBudget::random(stages, 5, slew, seed));
        let ex = exhaustive_search(&p, 1 << 24).unwrap();
        for dp in [
            DynamicProgramming::default(),
            DynamicProgramming {
                full_table_bytes: 0,
                ..Default::default()
            },
            DynamicProgramming {
                full_table_bytes: 0,
                strides: CheckpointStrides::Even,
                ..Default::default()
            },
        ] {
            let s = dp.solve(&p).unwrap();
            assert!(
                (ex.cost - s.cost).abs() < 1e-9,
                "seed {seed}: exhaustive {} dp {}",
                ex.cost,
                s.cost
            );
            assert!((evaluate(&p, &s.levels).0 - s.cost).abs() < 1e-9);
        }
    }
}

/// A plan from another solver seeds the first colony: a colony too small to find the optimum on
/// its own returns it when seeded with it (the answer is never worse than its seed), and a
/// shorter seed is padded like a warm start.
#[test]
fn a_seeded_colony_is_never_worse_than_its_seed() {
    for seed in 1..=3 {
        let p = ChargeBudget::random(30, 11, Some(1), seed);
        let dp = DynamicProgramming::default().solve(&p).unwrap();
        let mut abc = Abc::new(AbcConfig {
            population: 6,
            max_iterations: 1,
            line_search_evaluations: 2,
            lagrangian: abc_opt::lagrangian::LagrangianConfig {
                band: 0,
                ..Default::default()
            },
            seed,
            ..Default::default()
        });
        let alone = abc.solve(&p, None);
        assert!(
            alone.cost > dp.cost + 1e-6,
            "seed {seed}: the tiny colony alone must miss the optimum for this test to say anything ({} vs {})",
            alone.cost,
            dp.cost
        );
        let mut seeded = abc_opt::Solution::empty();
        abc.solve_seeded_into(&p, None, Some(&dp.levels), &mut seeded);
        assert!(
            seeded.cost <= dp.cost + 1e-9,
            "seed {seed}: seeded {} dp {}",
            seeded.cost,
            dp.cost
        );
        assert!(p.lattice().admissible(&seeded.levels));
        // A shorter seed is padded with its last level, as a warm start is.
        let mut short = abc_opt::Solution::empty();
        abc.solve_seeded_into(&p, None, Some(&dp.levels[..20]), &mut short);
        assert_eq!(short.levels.len(), 30);
        assert!((evaluate(&p, &short.levels).0 - short.cost).abs() < 1e-9);
    }
}

/// One workspace serving solve after solve, of other sizes and in other storage (the whole
/// table, checkpoints, a smaller grid after a larger and back), gives each the plan, cost and
/// evaluations of a solve in fresh memory. After a solve that checkpoints it holds no more
/// than that solve's plan (its layers' bytes and its stage buffer); after one that keeps its
/// whole table, no more than the memory limit.
#[test]
fn a_workspace_kept_between_solves_changes_no_solution_and_holds_only_a_plans_memory() {
    let whole = DynamicProgramming {
        memory_limit_bytes: 4 << 20,
        ..Default::default()
    };
    let checkpointed = DynamicProgramming {
        full_table_bytes: 0,
        ..whole
    };
    let problems = [
        ChargeBudget::random_with_capacity(60, 21, Some(1), 3, 400),
        ChargeBudget::random(97, 9, Some(1), 7),
        ChargeBudget::random_with_capacity(60, 21, Some(1), 3, 400),
        ChargeBudget::random(50, 9, None, 5),
    ];
    let mut ws = DpWorkspace::new();
    for (k, p) in problems.iter().enumerate() {
        for dp in [whole, checkpointed, whole] {
            let fresh = dp.solve(p).unwrap();
            let reused = dp.solve_in(p, &mut ws, &mut |_, _| {}).unwrap();
            assert_eq!(reused.levels, fresh.levels, "problem {k}");
            assert_eq!(reused.cost.to_bits(), fresh.cost.to_bits(), "problem {k}");
            assert_eq!(reused.evaluations, fresh.evaluations, "problem {k}");
            // The stage buffer: a cost per control level and grid point.
            let buffer = p.lattice().levels * p.grid_len() * std::mem::size_of::<f64>();
            let bound = if dp.checkpoint_levels(p) > 1 {
                dp.table_bytes(p)
            } else {
                dp.memory_limit_bytes.max(dp.table_bytes(p))
            };
            assert!(
                ws.bytes() <= bound + buffer,
                "problem {k}: the workspace holds {} bytes, the bound {bound}",
                ws.bytes(),
            );
        }
    }
}

/// Plans that alternate between two shapes (a whole-window solve and a narrower one, as a
/// tube pass after it) in one workspace: the narrower solve writes into the wider one's
/// layers instead of new ones, so the workspace holds the wider table throughout and from the
/// second round on holds what it held in the first (no layer allocated anew). Within a memory
/// limit too small for more, it holds no more than the limit.
#[test]
fn a_narrower_solve_writes_into_the_layers_a_wider_one_left() {
    let wide = ChargeBudget::random_with_capacity(60, 21, Some(1), 3, 400);
    let narrow = ChargeBudget::random_with_capacity(60, 21, Some(1), 3, 40);
    let dp = DynamicProgramming::default();
    let (wide_bytes, narrow_bytes) = (dp.table_bytes(&wide), dp.table_bytes(&narrow));
    assert!(
        wide_bytes > 4 * narrow_bytes,
        "{wide_bytes} vs {narrow_bytes}"
    );
    assert_eq!(dp.checkpoint_levels(&wide), 1);
    let mut ws = DpWorkspace::new();
    let mut held = Vec::new();
    for _ in 0..3 {
        for p in [&wide, &narrow] {
            let fresh = dp.solve(p).unwrap();
            let reused = dp.solve_in(p, &mut ws, &mut |_, _| {}).unwrap();
            assert_eq!(reused.cost.to_bits(), fresh.cost.to_bits());
            assert_eq!(reused.levels, fresh.levels);
            held.push(ws.bytes());
        }
    }
    assert_eq!(held[..2], held[2..4], "held after each solve: {held:?}");
    assert_eq!(held[..2], held[4..], "held after each solve: {held:?}");
    assert!(held[1] >= wide_bytes, "after the narrow solve: {held:?}");

    let tight = DynamicProgramming {
        memory_limit_bytes: wide_bytes + narrow_bytes / 2,
        ..dp
    };
    let buffer = wide.lattice().levels * wide.grid_len() * std::mem::size_of::<f64>();
    for p in [&narrow, &wide, &narrow] {
        let fresh = tight.solve(p).unwrap();
        let reused = tight.solve_in(p, &mut ws, &mut |_, _| {}).unwrap();
        assert_eq!(reused.cost.to_bits(), fresh.cost.to_bits());
        assert!(
            ws.bytes() <= tight.memory_limit_bytes + buffer,
            "{} held within {}",
            ws.bytes(),
            tight.memory_limit_bytes
        );
    }
}
