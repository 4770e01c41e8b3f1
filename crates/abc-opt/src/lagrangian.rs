//! Lagrangian seeding for problems whose state carries one scalar resource (e.g. stored charge).
//!
//! Around a reference path, each stage's cost c_i(l) and resource use Δr_i(l) are tabulated for
//! the levels within a band of the reference level, with the stage starting from the reference
//! path's state (one transition per cell). For a multiplier λ the separable surrogate
//! min Σ c_i(l_i) + λ·Δr_i(l_i) under the slew limit is then solved exactly by a DP over
//! (stage, level) that costs no transitions; λ is chosen by a golden-section search on the *true*
//! simulated cost of the surrogate's path, so the terminal cost, repairs and feasibility are all
//! the problem's own. Rounds re-centre the band on the best path found.
//!
//! Why: on budgeted paths (spend a battery on a climb) the optimum balances marginal cost against
//! marginal resource use across all stages; random local moves find that balance slowly, because
//! each move must be re-simulated to the horizon's end. The surrogate finds it with a few hundred
//! transitions per stage of band, and the colony refines what the linearisation missed.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::lattice::Lattice;
use crate::path::Path;
use crate::problem::Problem;

/// Band and search budget of the seeder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LagrangianConfig {
    /// Levels tabulated either side of the reference level (0 disables the seeder).
    pub band: usize,
    /// True-cost evaluations of the budget search in the first round (half in later rounds).
    pub lambda_evaluations: usize,
    /// Rounds (the band is re-centred on the best path after each).
    pub rounds: usize,
    /// Also seed when the solve is warm-started. Off by default: in receding-horizon replans the
    /// shifted previous plan is already close, and the tables cost more than they gain there.
    pub with_warm_start: bool,
}

impl Default for LagrangianConfig {
    fn default() -> Self {
        LagrangianConfig {
            band: 6,
            lambda_evaluations: 8,
            rounds: 2,
            with_warm_start: false,
        }
    }
}

/// Reusable tables of the seeder (no allocation once sized).
#[derive(Debug, Default)]
pub struct LagrangianSeeder {
    width: usize,
    /// Per cell: lattice level (u16::MAX outside the lattice), cost and resource use.
    level: Vec<u16>,
    cost: Vec<f64>,
    used: Vec<f64>,
    value: Vec<f64>,
    back: Vec<u16>,
    band: usize,
    /// Band centre level per stage.
    centre: Vec<u16>,
    /// Smallest positive difference in resource use between neighbouring levels of the band.
    smallest_step_use: f64,
    /// Per-stage cost/use slopes (scratch of [`Self::lambda_scale`]).
    slopes: Vec<f64>,
    /// The surrogate path: band cell per stage and its lattice levels.
    cell: Vec<u16>,
    candidate: Vec<u16>,
    /// The surrogate's resource use per log λ (its bits) solved since the last tabulation: the
    /// budgets of one round bisect the same λ range, so their searches share their first steps.
    use_at_log_lambda: Vec<(u64, f64)>,
    /// The log λ (its bits) whose exact surrogate path `candidate` and `cell` hold, if any.
    candidate_log_lambda: Option<u64>,
    /// Surrogate DPs solved since the seeder was made (a profile's count, not a result).
    surrogate_solves: u64,
}

/// Result of one seeding: transitions spent and whether `best` was improved.
pub struct SeedOutcome {
    pub transitions: u64,
    pub improved: bool,
}

impl LagrangianSeeder {
    /// Sizes the tables; they only allocate when they grow (a receding horizon shrinks at the
    /// route's end without reallocating).
    fn ensure(&mut self, stages: usize, width: usize) {
        let cells = stages * width;
        self.width = width;
        self.level.resize(cells, 0);
        self.cost.resize(cells, 0.0);
        self.used.resize(cells, 0.0);
        self.value.resize(cells, 0.0);
        self.back.resize(cells, 0);
        self.cell.resize(stages, 0);
        self.centre.resize(stages, 0);
        self.candidate.resize(stages, 0);
        self.slopes.reserve(stages);
        // A round's budgets take at most 19 bisection steps each (28 in log λ down to 1e-4), far
        // below the capacity, so the memo never grows in steady state.
        self.use_at_log_lambda.reserve(MEMO_CAPACITY);
    }

    /// Tabulates cost and resource use around `reference` (whose states must be simulated),
    /// over the rayon pool when `parallel`, else on the calling thread (the same tables).
    fn tabulate<P: Problem>(
        &mut self,
        p: &P,
        reference: &Path<P::State>,
        band: usize,
        parallel: bool,
    ) -> bool {
        let w = self.width;
        let lat = *p.lattice();
        // Centre the band on the reference made admissible (a repair may have broken the slew
        // limit, which would disconnect the band).
        self.band = band;
        self.use_at_log_lambda.clear();
        self.candidate_log_lambda = None;
        self.centre.copy_from_slice(&reference.levels);
        lat.clamp_forward(&mut self.centre, 0);
        let centres = &self.centre;
        let min_stages_per_task = if parallel { 1 } else { self.centre.len() };
        let ok = self
            .level
            .par_chunks_mut(w)
            .zip(self.cost.par_chunks_mut(w))
            .zip(self.used.par_chunks_mut(w))
            .enumerate()
            .with_min_len(min_stages_per_task.max(1))
            .map(|(i, ((lev, cost), used))| {
                let s = reference.states[i];
                let Some(r0) = p.resource(&s) else {
                    return false;
                };
                let centre = centres[i] as i64;
                for j in 0..w {
                    let l = centre - band as i64 + j as i64;
                    if l < 0 || l > lat.top() as i64 {
                        lev[j] = u16::MAX;
                        continue;
                    }
                    let t = p.transition(i, &s, lat.value(l as usize));
                    lev[j] = l as u16;
                    // Feasibility is left to the true simulation: it depends on the state, which
                    // the table holds at the reference's.
                    cost[j] = t.cost;
                    used[j] = p.resource(&t.next).map_or(f64::NAN, |r1| r0 - r1);
                }
                true
            })
            .reduce(|| true, |a, b| a && b);
        self.smallest_step_use = (0..self.level.len().saturating_sub(1))
            .filter(|&c| {
                (c + 1) % w != 0 && self.level[c] != u16::MAX && self.level[c + 1] != u16::MAX
            })
            .map(|c| (self.used[c + 1] - self.used[c]).abs())
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
        if !self.smallest_step_use.is_finite() {
            self.smallest_step_use = 0.0;
        }
        ok && self.used.iter().all(|u| u.is_finite())
    }

    /// The λ at which most stages trade cost for resource: the median slope across the band.
    fn lambda_scale(&mut self) -> f64 {
        let w = self.width;
        self.slopes.clear();
        for i in 0..self.level.len() / w {
            let mut valid = (i * w..(i + 1) * w).filter(|&c| self.level[c] != u16::MAX);
            let Some(a) = valid.next() else { continue };
            let b = valid.next_back().unwrap_or(a);
            let du = self.used[b] - self.used[a];
            let dc = self.cost[a] - self.cost[b];
            if du.abs() > 1e-300 && (dc / du).is_finite() {
                self.slopes.push((dc / du).abs());
            }
        }
        if self.slopes.is_empty() {
            return 1.0;
        }
        let mid = self.slopes.len() / 2;
        let (_, m, _) = self.slopes.select_nth_unstable_by(mid, f64::total_cmp);
        if *m > 0.0 && m.is_finite() {
            *m
        } else {
            1.0
        }
    }

    /// Exact minimiser of Σ cost + λ·used over the band under the slew limit, into `candidate`.
    fn solve_surrogate(&mut self, lat: &Lattice, lambda: f64) -> f64 {
        self.surrogate_solves += 1;
        let w = self.width;
        let n = self.level.len() / w;
        let (lo0, hi0) = lat.window(lat.initial_level);
        for j in 0..w {
            let l = self.level[j];
            self.value[j] = if l != u16::MAX && (lo0..=hi0).contains(&(l as usize)) {
                self.cost[j] + lambda * self.used[j]
            } else {
                f64::INFINITY
            };
        }
        for i in 1..n {
            let (done, rest) = self.value.split_at_mut(i * w);
            let row = i * w..(i + 1) * w;
            surrogate_stage(
                &done[(i - 1) * w..],
                SurrogateRow {
                    level: &self.level[row.clone()],
                    cost: &self.cost[row.clone()],
                    used: &self.used[row.clone()],
                    shift: self.centre[i] as i64 - self.centre[i - 1] as i64,
                },
                lat.slew,
                lambda,
                &mut rest[..w],
                &mut self.back[row],
            );
        }
        let last = (n - 1) * w;
        let mut j = (0..w)
            .min_by(|&a, &b| self.value[last + a].total_cmp(&self.value[last + b]))
            .unwrap_or(0);
        let mut used = 0.0;
        for i in (0..n).rev() {
            self.candidate[i] = self.level[i * w + j];
            self.cell[i] = j as u16;
            used += self.used[i * w + j];
            j = self.back[i * w + j] as usize;
        }
        used
    }

    /// The surrogate path whose predicted resource use is closest to `target` (bisection on
    /// log λ around `scale`; no transitions), into `candidate`.
    fn path_for_use(&mut self, lat: &Lattice, scale: f64, target: f64) {
        let (mut lo, mut hi) = (scale.ln() - 14.0, scale.ln() + 14.0);
        // Use of the surrogate's path for `hi`, once solved.
        let mut at_hi = None;
        // To 1e-4 in log λ (0.01 %), or until less than one level's use is left to spend.
        while hi - lo > 1e-4 {
            let mid = 0.5 * (lo + hi);
            let used = self.use_at(lat, mid);
            // More value on the resource, less of it used.
            if used > target {
                lo = mid;
                at_hi = None;
            } else {
                hi = mid;
                at_hi = Some(used);
                if target - used < self.smallest_step_use {
                    break;
                }
            }
        }
        let used = match at_hi {
            Some(u) if self.candidate_log_lambda == Some(hi.to_bits()) => u,
            _ => self.solve_into_candidate(lat, hi),
        };
        self.fill_to(lat, used, target);
        self.candidate_log_lambda = None;
    }

    /// The surrogate's resource use at log λ `x`, solved (into `candidate`) only the first time
    /// since the tables were made: the same λ on the same tables gives the same path.
    fn use_at(&mut self, lat: &Lattice, x: f64) -> f64 {
        let key = x.to_bits();
        if let Some(&(_, used)) = self.use_at_log_lambda.iter().find(|(k, _)| *k == key) {
            return used;
        }
        let used = self.solve_into_candidate(lat, x);
        if self.use_at_log_lambda.len() < MEMO_CAPACITY {
            self.use_at_log_lambda.push((key, used));
        }
        used
    }

    /// Solves the surrogate at log λ `x` into `candidate` and `cell`; returns its resource use.
    fn solve_into_candidate(&mut self, lat: &Lattice, x: f64) -> f64 {
        let used = self.solve_surrogate(lat, x.exp());
        self.candidate_log_lambda = Some(x.to_bits());
        used
    }

    /// Spends what the multiplier left of `target` (a discrete lattice cannot hit every budget)
    /// greedily: one level at a time where it saves most cost per unit of resource.
    fn fill_to(&mut self, lat: &Lattice, mut used: f64, target: f64) {
        let w = self.width;
        let n = self.cell.len();
        for _ in 0..4 * n {
            let mut pick: Option<(f64, usize, usize)> = None;
            for i in 0..n {
                let j = self.cell[i] as usize;
                let c = i * w + j;
                for nj in [j + 1, j.wrapping_sub(1)] {
                    if nj >= w || self.level[i * w + nj] == u16::MAX {
                        continue;
                    }
                    let nc = i * w + nj;
                    let du = self.used[nc] - self.used[c];
                    let saved = self.cost[c] - self.cost[nc];
                    if du <= 0.0 || used + du > target || saved <= 0.0 {
                        continue;
                    }
                    let l = self.level[nc] as usize;
                    let prev = if i == 0 {
                        lat.initial_level
                    } else {
                        Some(self.candidate[i - 1] as usize)
                    };
                    let (lo, hi) = lat.window(prev);
                    let next_ok = i + 1 == n || {
                        let (lo, hi) = lat.window(Some(l));
                        (lo..=hi).contains(&(self.candidate[i + 1] as usize))
                    };
                    let rate = saved / du;
                    if (lo..=hi).contains(&l) && next_ok && pick.is_none_or(|(r, _, _)| rate > r) {
                        pick = Some((rate, i, nj));
                    }
                }
            }
            let Some((_, i, nj)) = pick else { break };
            used += self.used[i * w + nj] - self.used[i * w + self.cell[i] as usize];
            self.cell[i] = nj as u16;
            self.candidate[i] = self.level[i * w + nj];
        }
    }

    /// Predicted resource-use range of the band (each stage at its extremes).
    fn use_span(&self) -> f64 {
        let w = self.width;
        (0..self.level.len() / w)
            .map(|i| {
                let cells = i * w..(i + 1) * w;
                let (lo, hi) = cells
                    .filter(|&c| self.level[c] != u16::MAX)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                        (lo.min(self.used[c]), hi.max(self.used[c]))
                    });
                if hi >= lo {
                    hi - lo
                } else {
                    0.0
                }
            })
            .sum()
    }

    /// Improves `best` (simulated, admissible) using `scratch` as working space. Returns the
    /// transitions spent; does nothing when the problem has no resource.
    ///
    /// Each round searches (golden section, true costs) over the total resource use the path is
    /// allowed, around the reference path's own use; for each such budget the surrogate's
    /// multiplier is found by bisection. `parallel`: tabulate over the rayon pool (else on the
    /// calling thread; the same result).
    pub fn improve<P: Problem>(
        &mut self,
        p: &P,
        cfg: LagrangianConfig,
        parallel: bool,
        best: &mut Path<P::State>,
        scratch: &mut Path<P::State>,
    ) -> SeedOutcome {
        let mut out = SeedOutcome {
            transitions: 0,
            improved: false,
        };
        let n = p.stages();
        let Some(r_start) = p.resource(&p.initial_state()) else {
            return out;
        };
        if cfg.band == 0 || n == 0 {
            return out;
        }
        let lat = *p.lattice();
        self.ensure(n, 2 * cfg.band + 1);
        let mut half_width = 0.05;
        let mut budget = cfg.lambda_evaluations.max(2);
        for _ in 0..cfg.rounds.max(1) {
            if !self.tabulate(p, best, cfg.band, parallel) {
                return out;
            }
            out.transitions += (n * self.width) as u64;
            let Some(r_end) = p.resource(&best.states[n]) else {
                return out;
            };
            let centre = r_start - r_end;
            let half = half_width * self.use_span();
            let scale = self.lambda_scale();
            let mut eval = |target: f64, seeder: &mut Self, out: &mut SeedOutcome| -> f64 {
                seeder.path_for_use(&lat, scale, target);
                scratch.levels.copy_from_slice(&seeder.candidate);
                lat.clamp_forward(&mut scratch.levels, 0);
                out.transitions += scratch.simulate_from(p, 0);
                let c = scratch.total;
                if c < best.total {
                    std::mem::swap(best, scratch);
                    out.improved = true;
                }
                c
            };
            let phi = 0.618_033_988_75;
            let (mut lo, mut hi) = (centre - half, centre + half);
            let mut x1 = hi - phi * (hi - lo);
            let mut x2 = lo + phi * (hi - lo);
            let mut f1 = eval(x1, self, &mut out);
            let mut f2 = eval(x2, self, &mut out);
            for _ in 2..budget {
                if f1 <= f2 {
                    hi = x2;
                    x2 = x1;
                    f2 = f1;
                    x1 = hi - phi * (hi - lo);
                    f1 = eval(x1, self, &mut out);
                } else {
                    lo = x1;
                    x1 = x2;
                    f1 = f2;
                    x2 = lo + phi * (hi - lo);
                    f2 = eval(x2, self, &mut out);
                }
            }
            // Later rounds start nearer: a narrower bracket and half the evaluations.
            half_width *= 0.3;
            budget = (budget / 2).max(2);
        }
        out
    }
}

/// Entries of the seeder's memo of surrogate solves (a round's budgets × one bisection each is
/// well under this; beyond it the searches solve again rather than allocate).
const MEMO_CAPACITY: usize = 512;

/// One stage's cells of the surrogate: their levels (u16::MAX outside the lattice), costs and
/// resource uses, and the band centre's shift from the previous stage's.
#[derive(Clone, Copy)]
struct SurrogateRow<'a> {
    level: &'a [u16],
    cost: &'a [f64],
    used: &'a [f64],
    shift: i64,
}

/// The first of the smallest values below +∞ in `window` (NaN never wins), and its index.
#[inline(always)]
fn first_min(window: &[f64]) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut arg = 0;
    for (d, &v) in window.iter().enumerate() {
        if v < best {
            best = v;
            arg = d;
        }
    }
    (best, arg)
}

/// One stage of the surrogate's DP: each cell's best predecessor in `prev` within the slew
/// limit (the first of equals), into `value` (+∞ where there is none) and `back` (left as it
/// was there). Cell j of the stage is level centre_i − band + j, cell jp of the previous stage
/// is centre_{i−1} − band + jp: within the slew limit k when |j + shift − jp| ≤ k, a
/// contiguous range. Cells outside the lattice hold +∞ and never win. The cells whose range
/// lies inside the row (most) read their fixed-width windows in one pass, without clamping or
/// bounds checks; the band's edges clamp theirs.
#[inline]
fn surrogate_stage(
    prev: &[f64],
    row: SurrogateRow<'_>,
    slew: Option<usize>,
    lambda: f64,
    value: &mut [f64],
    back: &mut [u16],
) {
    let w = value.len() as i64;
    let shift = row.shift;
    // Cells whose whole window lies inside the previous row: first..=last (none without a slew).
    let (first, last, k) = match slew {
        Some(k) => {
            let k = k as i64;
            ((k - shift).max(0), (w - 1 - k - shift).min(w - 1), k)
        }
        None => (0, -1, 0),
    };
    if first > last {
        for j in 0..value.len() {
            surrogate_edge_cell(prev, &row, slew, lambda, j, value, back);
        }
        return;
    }
    for j in (0..first).chain(last + 1..w) {
        surrogate_edge_cell(prev, &row, slew, lambda, j as usize, value, back);
    }
    let (f, m, width) = (
        first as usize,
        (last - first + 1) as usize,
        2 * k as usize + 1,
    );
    // Cell f + t's window is prev[base + t..][..width] (first ≥ k − shift: base ≥ 0; last ≤
    // w − 1 − k − shift: the last window ends inside the row).
    let base = (first + shift - k) as usize;
    let windows = prev[base..base + m + width - 1].windows(width);
    let cells = row.level[f..f + m]
        .iter()
        .zip(&row.cost[f..f + m])
        .zip(&row.used[f..f + m])
        .zip(&mut value[f..f + m])
        .zip(&mut back[f..f + m])
        .zip(windows);
    for (t, (((((&level, &cost), &used), value), back), window)) in cells.enumerate() {
        *value = f64::INFINITY;
        if level == u16::MAX {
            continue;
        }
        let (best, d) = match window {
            // The usual slew of one level: three cells, unrolled.
            &[a, b, c] => first_min(&[a, b, c]),
            window => first_min(window),
        };
        if best.is_finite() {
            *value = best + (cost + lambda * used);
            *back = (base + t + d) as u16;
        }
    }
}

/// [`surrogate_stage`] for cell `j` alone, its window clamped to the row.
#[inline]
fn surrogate_edge_cell(
    prev: &[f64],
    row: &SurrogateRow<'_>,
    slew: Option<usize>,
    lambda: f64,
    j: usize,
    value: &mut [f64],
    back: &mut [u16],
) {
    value[j] = f64::INFINITY;
    if row.level[j] == u16::MAX {
        return;
    }
    let (w, ji) = (value.len() as i64, j as i64);
    let (lo, hi) = match slew {
        Some(k) => (
            (ji + row.shift - k as i64).max(0),
            (ji + row.shift + k as i64).min(w - 1),
        ),
        None => (0, w - 1),
    };
    if lo > hi {
        return;
    }
    let (best, d) = first_min(&prev[lo as usize..=hi as usize]);
    if best.is_finite() {
        value[j] = best + (row.cost[j] + lambda * row.used[j]);
        back[j] = (lo as usize + d) as u16;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{BoostClimb, ChargeBudget};

    /// The surrogate stage as first written: every cell's window clamped and scanned.
    fn surrogate_stage_by_scan(
        prev: &[f64],
        row: &SurrogateRow<'_>,
        slew: Option<usize>,
        lambda: f64,
        value: &mut [f64],
        back: &mut [u16],
    ) {
        let w = value.len() as i64;
        for (j, v) in value.iter_mut().enumerate() {
            *v = f64::INFINITY;
            if row.level[j] == u16::MAX {
                continue;
            }
            let (lo, hi) = match slew {
                Some(k) => (
                    (j as i64 + row.shift - k as i64).max(0),
                    (j as i64 + row.shift + k as i64).min(w - 1),
                ),
                None => (0, w - 1),
            };
            let mut best = f64::INFINITY;
            let mut arg = 0u16;
            for jp in lo..=hi {
                if prev[jp as usize] < best {
                    best = prev[jp as usize];
                    arg = jp as u16;
                }
            }
            if best.is_finite() {
                *v = best + (row.cost[j] + lambda * row.used[j]);
                back[j] = arg;
            }
        }
    }

    /// The windowed stage gives the scan's values and predecessors, bit for bit, with ties,
    /// +∞ and NaN among the previous values, cells outside the lattice, every slew and shifts
    /// that put windows partly or wholly outside the row.
    #[test]
    fn surrogate_stage_is_the_plain_scan() {
        use rand::Rng;
        let mut rng = crate::rng::stream(7, 0, 0, 0);
        let mut checked = 0;
        for _ in 0..20_000 {
            let w = rng.random_range(1..16usize);
            let prev: Vec<f64> = (0..w)
                .map(|_| match rng.random_range(0..10) {
                    0 => f64::INFINITY,
                    1 => f64::NAN,
                    // Small integers: ties are common.
                    _ => rng.random_range(0..4) as f64,
                })
                .collect();
            let level: Vec<u16> = (0..w)
                .map(|j| {
                    if rng.random_range(0..8) == 0 {
                        u16::MAX
                    } else {
                        j as u16
                    }
                })
                .collect();
            let cost: Vec<f64> = (0..w).map(|_| rng.random_range(0.0..3.0)).collect();
            let used: Vec<f64> = (0..w).map(|_| rng.random_range(-1.0..1.0)).collect();
            let row = SurrogateRow {
                level: &level,
                cost: &cost,
                used: &used,
                shift: rng.random_range(-(w as i64) - 4..=w as i64 + 4),
            };
            let slew = match rng.random_range(0..6) {
                0 => None,
                k => Some(k - 1),
            };
            let lambda = rng.random_range(0.0..5.0);
            let (mut value, mut back) = (vec![0.0; w], vec![u16::MAX - 1; w]);
            let (mut want, mut want_back) = (vec![0.0; w], vec![u16::MAX - 1; w]);
            surrogate_stage(&prev, row, slew, lambda, &mut value, &mut back);
            surrogate_stage_by_scan(&prev, &row, slew, lambda, &mut want, &mut want_back);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&value),
                bits(&want),
                "{prev:?} {slew:?} shift {}",
                row.shift
            );
            assert_eq!(back, want_back, "{prev:?} {slew:?} shift {}", row.shift);
            checked += value.iter().filter(|v| v.is_finite()).count();
        }
        assert!(checked > 50_000, "{checked}");
    }

    /// The budgets of a round share their bisections' first steps through the memo, and a
    /// budget's path must be what it would be without the memo (the same λ, the same path).
    #[test]
    fn memo_gives_each_budget_the_path_it_would_solve_alone() {
        for s in 0..6 {
            let p = BoostClimb::thesis_size(60, 0.01, s);
            let lat = *p.lattice();
            let reference = constant_path(&p, 27);
            let mut shared = LagrangianSeeder::default();
            let mut alone = LagrangianSeeder::default();
            for seeder in [&mut shared, &mut alone] {
                seeder.ensure(p.stages(), 13);
                assert!(seeder.tabulate(&p, &reference, 6, true));
            }
            let scale = shared.lambda_scale();
            let span = shared.use_span();
            let r = |st: &f64| p.resource(st).unwrap();
            let centre = r(&reference.states[0]) - r(&reference.states[p.stages()]);
            let (mut solves_alone, before) = (0, shared.surrogate_solves);
            // Budgets revisited after others: their searches are all memo hits then, while the
            // paths last solved are another budget's.
            for k in [0, 7, 3, 0, 5, 7, 1, 3] {
                let target = centre + (k as f64 / 7.0 - 0.5) * 0.6 * span;
                shared.path_for_use(&lat, scale, target);
                alone.use_at_log_lambda.clear();
                let start = alone.surrogate_solves;
                alone.path_for_use(&lat, scale, target);
                solves_alone += alone.surrogate_solves - start;
                assert_eq!(shared.candidate, alone.candidate, "seed {s} budget {k}");
                assert_eq!(shared.cell, alone.cell, "seed {s} budget {k}");
            }
            let solves_shared = shared.surrogate_solves - before;
            assert!(
                solves_shared * 3 < solves_alone * 2,
                "seed {s}: {solves_shared} solves shared, {solves_alone} alone"
            );
        }
    }

    fn seed<P: Problem>(p: &P, best: &mut Path<P::State>) -> SeedOutcome {
        let mut scratch = Path::new(p);
        LagrangianSeeder::default().improve(
            p,
            LagrangianConfig::default(),
            true,
            best,
            &mut scratch,
        )
    }

    fn constant_path<P: Problem>(p: &P, level: u16) -> Path<P::State> {
        let mut path = Path::new(p);
        path.levels.fill(level);
        p.lattice().clamp_forward(&mut path.levels, 0);
        path.simulate_from(p, 0);
        path
    }

    /// On the climb the surrogate is exact but for the SoC floor, so from a constant path it must
    /// land close to the DP optimum, and it must never return worse than it was given.
    #[test]
    fn seeder_moves_a_constant_path_near_the_optimum_of_the_climb() {
        let p = BoostClimb::thesis_size(80, 0.01, 3);
        let dp = crate::DynamicProgramming::default().solve(&p).unwrap();
        let mut best = constant_path(&p, 27);
        let start = best.total;
        let out = seed(&p, &mut best);
        assert!(out.improved && best.total < start);
        // (The climb's repair may cut the last levels faster than the slew limit, as in the thesis.)
        assert!(best.feasible());
        assert!(
            best.total <= dp.cost * (1.0 + 2e-4),
            "seeded {} vs DP {} (start {start})",
            best.total,
            dp.cost
        );
        let expected = 2 * 13 * 80 + (8 + 4) * 80;
        assert_eq!(out.transitions, expected as u64);
    }

    #[test]
    fn seeder_never_worsens_and_keeps_paths_admissible_on_integer_problems() {
        for s in 0..20 {
            let p = ChargeBudget::random_with_capacity(24, 7, Some(1), s, 10);
            let mut best = constant_path(&p, 3);
            let start = best.total;
            seed(&p, &mut best);
            let seed = s;
            assert!(best.total <= start, "seed {seed}");
            assert!(p.lattice().admissible(&best.levels), "seed {seed}");
            let (cost, _, _) = crate::evaluate(&p, &best.levels);
            assert!((cost - best.total).abs() < 1e-9, "seed {seed}: stale total");
        }
    }

    /// A problem without a resource is left alone at no cost.
    #[test]
    fn seeder_is_a_no_op_without_a_resource() {
        struct NoResource(ChargeBudget);
        impl Problem for NoResource {
            type State = i32;
            fn stages(&self) -> usize {
                self.0.stages()
            }
            fn initial_state(&self) -> i32 {
                self.0.initial_state()
            }
            fn lattice(&self) -> &Lattice {
                self.0.lattice()
            }
            fn transition(&self, i: usize, s: &i32, u: f64) -> crate::Transition<i32> {
                self.0.transition(i, s, u)
            }
            fn terminal_cost(&self, s: &i32) -> f64 {
                self.0.terminal_cost(s)
            }
        }
        let p = NoResource(ChargeBudget::random(12, 5, Some(1), 4));
        let mut best = constant_path(&p, 2);
        let before = best.levels.clone();
        let out = seed(&p, &mut best);
        assert_eq!((out.transitions, out.improved), (0, false));
        assert_eq!(best.levels, before);
    }
}
