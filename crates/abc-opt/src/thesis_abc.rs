//! The bee colony of thesis §5.4.1, as written, to reproduce the thesis (not the default).
//!
//! - Initialisation: each bee's first level is random; every next level is the previous one plus
//!   {−Δ, 0, +Δ} with probability 1/3 each (eq. 39), clamped to the lattice, repaired by the problem.
//! - Cost: the sum of stage costs (eq. 40) plus the terminal cost.
//! - Each iteration: normalised error O_b = (C_max − C_b)/(C_max − C_min) (eq. 41), fitness
//!   P_b = exp(−(O_max − O_b)) (eq. 42); for every bee b a scout copies a parent chosen by roulette
//!   on P_b and re-draws the walk from a random stage to the end; if the scout beats bee b it
//!   replaces it (greedy); the best is tracked.
//!
//! Scouts of one iteration are simulated in parallel; each has its own random stream, so the
//! result for a seed does not depend on the number of threads.

use std::time::Instant;

use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::path::Path;
use crate::problem::Problem;
use crate::report::{ConvergencePoint, Solution};
use crate::rng::stream;

/// nPop, maxIt and the seed (Δ is the problem's lattice step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThesisAbcConfig {
    pub population: usize,
    pub iterations: usize,
    pub seed: u64,
}

impl Default for ThesisAbcConfig {
    fn default() -> Self {
        ThesisAbcConfig {
            population: 50,
            iterations: 50,
            seed: 1,
        }
    }
}

/// The thesis' artificial bee colony.
#[derive(Debug, Clone, Copy)]
pub struct ThesisAbc {
    pub config: ThesisAbcConfig,
}

/// Random walk from stage `from` (levels before it are kept).
fn random_walk<P: Problem, R: Rng>(
    p: &P,
    path: &mut Path<P::State>,
    from: usize,
    rng: &mut R,
) -> u64 {
    let lat = p.lattice();
    let top = lat.top() as i64;
    let n = path.levels.len();
    let mut evals = 0;
    // Draw and simulate stage by stage: the repair needs the state at each stage.
    for i in from..n {
        let prev = if i == 0 {
            lat.initial_level
        } else {
            Some(path.levels[i - 1] as usize)
        };
        let l = match prev {
            None => rng.random_range(0..=lat.top()) as i64,
            Some(pv) => (pv as i64 + rng.random_range(-1..=1i64)).clamp(0, top),
        };
        let (lo, hi) = lat.window(prev);
        path.levels[i] = (l as usize).clamp(lo, hi) as u16;
        // Simulate just this stage: the repair needs the state it starts from.
        path.simulate_stage(p, i);
        evals += 1;
    }
    path.finish(p);
    evals
}

impl ThesisAbc {
    pub fn new(config: ThesisAbcConfig) -> Self {
        ThesisAbc { config }
    }

    pub fn solve<P: Problem>(&self, p: &P) -> Solution {
        let t0 = Instant::now();
        let cfg = self.config;
        let n = p.stages();
        let npop = cfg.population.max(1);
        let mut pop: Vec<Path<P::State>> = (0..npop).map(|_| Path::new(p)).collect();
        let mut evals: u64 = pop
            .par_iter_mut()
            .enumerate()
            .map(|(b, bee)| {
                let mut rng = stream(cfg.seed, 0, 0, b as u64);
                random_walk(p, bee, 0, &mut rng)
            })
            .sum();
        let best_of = |pop: &[Path<P::State>]| {
            let mut b = 0;
            for (i, x) in pop.iter().enumerate() {
                if x.total < pop[b].total {
                    b = i;
                }
            }
            b
        };
        let mut best = pop[best_of(&pop)].clone();
        let mut convergence = vec![ConvergencePoint {
            iteration: 0,
            evaluations: evals,
            best_cost: best.total,
        }];
        let mut scouts: Vec<Path<P::State>> = (0..npop).map(|_| Path::new(p)).collect();
        let mut fitness = vec![0.0; npop];
        for it in 1..=cfg.iterations {
            // Eq. 41–42.
            let (cmin, cmax) = pop
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| {
                    (lo.min(b.total), hi.max(b.total))
                });
            let span = cmax - cmin;
            for (f, b) in fitness.iter_mut().zip(&pop) {
                let o = if span > 0.0 {
                    (cmax - b.total) / span
                } else {
                    1.0
                };
                *f = (-(1.0 - o)).exp();
            }
            let total_fit: f64 = fitness.iter().sum();
            let pop_ref = &pop;
            let fit_ref = &fitness;
            evals += scouts
                .par_iter_mut()
                .enumerate()
                .map(|(b, scout)| {
                    let mut rng = stream(cfg.seed, it as u64, 1, b as u64);
                    // Roulette selection of the parent.
                    let mut r = rng.random::<f64>() * total_fit;
                    let mut parent = npop - 1;
                    for (k, f) in fit_ref.iter().enumerate() {
                        if r < *f {
                            parent = k;
                            break;
                        }
                        r -= f;
                    }
                    scout.copy_from(&pop_ref[parent]);
                    let from = if n == 0 { 0 } else { rng.random_range(0..n) };
                    random_walk(p, scout, from, &mut rng)
                })
                .sum::<u64>();
            for (bee, scout) in pop.iter_mut().zip(&scouts) {
                if scout.total < bee.total {
                    bee.copy_from(scout);
                }
            }
            let b = best_of(&pop);
            if pop[b].total < best.total {
                best.copy_from(&pop[b]);
            }
            convergence.push(ConvergencePoint {
                iteration: it as u32,
                evaluations: evals,
                best_cost: best.total,
            });
        }
        let lat = p.lattice();
        Solution {
            controls: best.levels.iter().map(|&l| lat.value(l as usize)).collect(),
            feasible: best.feasible(),
            levels: best.levels,
            cost: best.total,
            evaluations: evals,
            wall_time_s: t0.elapsed().as_secs_f64(),
            convergence,
        }
    }
}
