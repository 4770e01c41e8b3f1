//! Exhaustive search over every admissible lattice path (for small N), in parallel.
//!
//! Reproduces the thesis' brute-force experiment (Table 11): every path is simulated, infeasible
//! ones are penalised (not repaired). A depth-first walk reuses each prefix's state, so the work
//! is one transition per tree node; the first two stages are split across threads.

use std::time::Instant;

use rayon::prelude::*;

use crate::problem::{Problem, INFEASIBLE_PENALTY};
use crate::report::{ConvergencePoint, Solution};

/// Why the search refused to run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExhaustiveError {
    #[error("{paths} admissible paths exceed the limit of {limit}")]
    TooLarge { paths: u128, limit: u128 },
}

struct Dfs<'a, P: Problem> {
    p: &'a P,
    levels: Vec<u16>,
    states: Vec<P::State>,
    cost: Vec<f64>,
    best_cost: f64,
    best: Vec<u16>,
    best_feasible: bool,
    infeasible: Vec<u32>,
    evals: u64,
}

impl<P: Problem> Dfs<'_, P> {
    fn go(&mut self, stage: usize) {
        let n = self.levels.len();
        if stage == n {
            let total = self.cost[n] + self.p.terminal_cost(&self.states[n]);
            // Ties go to the lexicographically first path (deterministic).
            if total < self.best_cost || (total == self.best_cost && self.levels < self.best) {
                self.best_cost = total;
                self.best.copy_from_slice(&self.levels);
                self.best_feasible = self.infeasible[n] == 0;
            }
            return;
        }
        let lat = self.p.lattice();
        let prev = if stage == 0 {
            lat.initial_level
        } else {
            Some(self.levels[stage - 1] as usize)
        };
        let (lo, hi) = lat.window(prev);
        for l in lo..=hi {
            self.apply(stage, l as u16);
            self.go(stage + 1);
        }
    }

    /// Sets `stage` to `level` and simulates it from the state before it.
    fn apply(&mut self, stage: usize, level: u16) {
        self.levels[stage] = level;
        let u = self.p.lattice().value(level as usize);
        let t = self.p.transition(stage, &self.states[stage], u);
        self.evals += 1;
        let bad = !t.feasible;
        self.cost[stage + 1] =
            self.cost[stage] + t.cost + if bad { INFEASIBLE_PENALTY } else { 0.0 };
        self.infeasible[stage + 1] = self.infeasible[stage] + bad as u32;
        self.states[stage + 1] = t.next;
    }
}

/// The best path of `p` by full enumeration; refuses when there are more than `max_paths` paths.
pub fn exhaustive_search<P: Problem>(p: &P, max_paths: u128) -> Result<Solution, ExhaustiveError> {
    let t0 = Instant::now();
    let n = p.stages();
    let lat = *p.lattice();
    let paths = lat.path_count(n);
    if paths > max_paths {
        return Err(ExhaustiveError::TooLarge {
            paths,
            limit: max_paths,
        });
    }
    // Prefixes of length min(2, n) are the parallel tasks.
    let k = n.min(2);
    let mut prefixes: Vec<Vec<u16>> = vec![vec![]];
    for stage in 0..k {
        let mut next = Vec::new();
        for pre in &prefixes {
            let prev = if stage == 0 {
                lat.initial_level
            } else {
                Some(pre[stage - 1] as usize)
            };
            let (lo, hi) = lat.window(prev);
            for l in lo..=hi {
                let mut q = pre.clone();
                q.push(l as u16);
                next.push(q);
            }
        }
        prefixes = next;
    }
    let results: Vec<(f64, Vec<u16>, bool, u64)> = prefixes
        .par_iter()
        .map(|pre| {
            let mut d = Dfs {
                p,
                levels: vec![0; n],
                states: vec![p.initial_state(); n + 1],
                cost: vec![0.0; n + 1],
                best_cost: f64::INFINITY,
                best: vec![u16::MAX; n],
                best_feasible: false,
                infeasible: vec![0; n + 1],
                evals: 0,
            };
            // Simulate the prefix, then search below it.
            for (stage, &l) in pre.iter().enumerate() {
                d.apply(stage, l);
            }
            d.go(pre.len());
            (d.best_cost, d.best, d.best_feasible, d.evals)
        })
        .collect();
    // Transitions actually run (each task re-simulates its two-stage prefix).
    let evals: u64 = results.iter().map(|r| r.3).sum();
    let best = results
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.cmp(&b.1)))
        .expect("at least one path");
    Ok(Solution {
        controls: best.1.iter().map(|&l| lat.value(l as usize)).collect(),
        levels: best.1,
        cost: best.0,
        feasible: best.2,
        evaluations: evals,
        wall_time_s: t0.elapsed().as_secs_f64(),
        convergence: vec![ConvergencePoint {
            iteration: 0,
            evaluations: evals,
            best_cost: best.0,
        }],
    })
}
