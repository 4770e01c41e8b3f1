//! How DP keeps its value layers within a memory limit: the whole table, or checkpoint levels
//! with strides (a plan), chosen as [`CheckpointStrides`] says.
//!
//! A checkpointed plan recomputes each block of a level when the forward pass reaches it, from
//! the control applied just before it. With a slew limit only the controls reachable from that
//! one are valued, 2·slew·j + 1 of the levels j stages into the block: a short block costs a
//! fraction of its stages, a long one nearly all of them. So memory buys time twice over:
//! fewer levels, and shorter blocks at each.

use serde::{Deserialize, Serialize};

/// How a checkpointed DP chooses its strides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CheckpointStrides {
    /// The least recomputation the memory limit allows: two or three levels with the shortest
    /// blocks that fit (or evenly spaced deeper levels where those do not).
    #[default]
    Fastest,
    /// The fewest levels that fit, strides ⌈N^((L − 1 − l)/L)⌉ (√N for two): the least memory
    /// of that many levels, whatever the limit.
    Even,
}

/// Checkpoint levels, each with a stride, and what they cost.
///
/// Level 0 keeps every `strides[0]`-th layer of the route (and the last); level l keeps, within
/// one block of level l − 1 at a time, every `strides[l]`-th layer from the block's start. The
/// last stride is 1: its block is kept whole. `[1]` is the full table.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Plan {
    pub strides: Vec<usize>,
    /// Bytes the layers take at most.
    pub bytes: usize,
    /// Bytes each layer is made room for: the widest stage's where checkpoints reuse layers
    /// for any stage, 0 (each its own stage's) for the full table.
    pub layer_room_bytes: usize,
    /// Stages the forward pass recomputes (every level's sweeps of its blocks).
    pub recomputed: usize,
    /// What that recomputation costs, in backward passes ([`RecomputeCost`]; a model).
    pub recompute_passes: f64,
    /// Bytes all N + 1 layers take, each at its stage's size (the full table's `bytes`).
    pub whole_bytes: usize,
}

/// Most checkpoint levels DP uses before it refuses (each level costs one more backward pass of
/// time and divides memory by about stages^(1/levels)).
pub const MAX_CHECKPOINT_LEVELS: usize = 8;

/// The smallest integer s with s^levels ≥ n^k, i.e. ⌈n^(k/levels)⌉ without rounding error.
pub(super) fn root_ceil(n: usize, k: u32, levels: u32) -> usize {
    let pow = |b: u128, e: u32| b.checked_pow(e).unwrap_or(u128::MAX);
    let target = pow(n as u128, k);
    let mut s = ((n as f64).powf(k as f64 / levels as f64).ceil() as usize).max(1);
    while s > 1 && pow(s as u128 - 1, levels) >= target {
        s -= 1;
    }
    while pow(s as u128, levels) < target {
        s += 1;
    }
    s
}

/// The blocks `(start, end]` of stages 0..=n at each level of `strides` (level 0: the route's).
pub(super) fn for_each_block(n: usize, strides: &[usize], f: &mut dyn FnMut(usize, usize, usize)) {
    // (level, start, end): level l's block, whose layers level l + 1 sweeps.
    let mut stack: Vec<(usize, usize, usize)> = (0..n.div_ceil(strides[0]))
        .map(|k| (0, k * strides[0], ((k + 1) * strides[0]).min(n)))
        .rev()
        .collect();
    while let Some((l, a, e)) = stack.pop() {
        f(l, a, e);
        if let Some(&s) = strides.get(l + 1) {
            let blocks = (e - a).div_ceil(s);
            stack.extend(
                (0..blocks)
                    .rev()
                    .map(|k| (l + 1, a + k * s, (a + (k + 1) * s).min(e))),
            );
        }
    }
}

/// Even strides for `levels` checkpoint levels over `n` stages: ⌈n^((levels − 1 − l)/levels)⌉.
pub(super) fn even_strides(n: usize, levels: usize) -> Vec<usize> {
    let levels = levels.max(1);
    let mut strides: Vec<usize> = (0..levels)
        .map(|l| root_ceil(n.max(1), (levels - 1 - l) as u32, levels as u32))
        .collect();
    strides.dedup();
    strides
}

/// Layers held at once beyond those kept: the one being computed, and at an intermediate level
/// of three or more the one before it, which that level does not keep.
fn in_flight(levels: usize) -> usize {
    match levels {
        0 | 1 => 0,
        2 => 1,
        _ => 2,
    }
}

/// Layers a plan with `strides` over `n` stages holds at once, and the stages its forward pass
/// recomputes.
fn held_layers(n: usize, strides: &[usize]) -> (usize, usize) {
    if strides.len() <= 1 {
        // Every layer, none recomputed (the full table, as few stages make even strides).
        return (n + 1, 0);
    }
    // Level 0: the layers the backward pass keeps.
    let level0 = (0..=n)
        .filter(|&i| i.is_multiple_of(strides[0]) || i == n)
        .count();
    // Deeper levels: the widest block's kept layers, one block per level at a time.
    let mut widest_kept = vec![0usize; strides.len()];
    let mut recomputed = 0usize;
    for_each_block(n, &strides[..strides.len() - 1], &mut |l, a, e| {
        let s = strides[l + 1];
        let kept = ((a + 1)..e).filter(|i| (i - a).is_multiple_of(s)).count();
        widest_kept[l + 1] = widest_kept[l + 1].max(kept);
        recomputed += (e - a).saturating_sub(1);
    });
    let layers = widest_kept.iter().sum::<usize>() + level0 + in_flight(strides.len());
    (layers, recomputed)
}

/// The plan with `strides` for layers of `layer_bytes[i]` bytes at stages 0..=N (its
/// recomputation's cost left at 0, for the caller that has the cost model). The full table
/// holds each layer at its stage's size; checkpoints reuse the layers they are done with for
/// any stage, so each held layer counts as the widest.
pub(super) fn plan_with(layer_bytes: &[usize], strides: &[usize]) -> Plan {
    let n = layer_bytes.len().saturating_sub(1);
    let whole_bytes = layer_bytes.iter().fold(0usize, |a, &b| a.saturating_add(b));
    if strides.len() <= 1 {
        return Plan {
            strides: vec![1],
            bytes: whole_bytes,
            layer_room_bytes: 0,
            recomputed: 0,
            recompute_passes: 0.0,
            whole_bytes,
        };
    }
    let widest = layer_bytes.iter().copied().max().unwrap_or(0);
    let (layers, recomputed) = held_layers(n, strides);
    Plan {
        strides: strides.to_vec(),
        bytes: layers.saturating_mul(widest),
        layer_room_bytes: widest,
        recomputed,
        recompute_passes: 0.0,
        whole_bytes,
    }
}

/// What recomputing a block costs, in stages of the first backward pass: with a slew limit of
/// `slew` lattice steps over `levels` levels, stage j of a block values min(2·slew·(j + 1) + 1,
/// levels) of the levels (the controls reachable from the one applied before the block);
/// without one, all.
#[derive(Debug, Clone)]
pub(super) struct RecomputeCost {
    /// `block[b]`: the cost of recomputing a block of b stages (its stages 1..b; stage 0's
    /// layer is the checkpoint it starts from).
    block: Vec<f64>,
}

impl RecomputeCost {
    pub fn new(n: usize, levels: usize, slew: Option<usize>) -> Self {
        let levels = levels.max(1);
        let mut block = Vec::with_capacity(n + 1);
        block.push(0.0);
        let mut c = 0.0;
        for j in 0..n {
            if j > 0 {
                c += match slew {
                    Some(k) => {
                        let reach = k.saturating_mul(2).saturating_mul(j + 1).saturating_add(1);
                        reach.min(levels) as f64 / levels as f64
                    }
                    None => 1.0,
                };
            }
            block.push(c);
        }
        RecomputeCost { block }
    }

    /// Recomputation of a plan with `strides` over `n` stages, in first-pass stages: each level
    /// but the last sweeps its ≈ n / stride blocks.
    pub fn of(&self, n: usize, strides: &[usize]) -> f64 {
        let n = n.min(self.block.len() - 1);
        strides[..strides.len().saturating_sub(1)]
            .iter()
            .map(|&s| {
                let s = s.clamp(1, n.max(1));
                n as f64 / s as f64 * self.block[s.min(n)]
            })
            .sum()
    }
}

/// The strides whose layers fit in `limit_bytes` (each `widest_bytes`) over `n` stages and
/// take the least modelled time, their recomputation plus `held_layer_stages` for each layer
/// held (its fresh pages, in the same first-pass stages), among two levels, three levels and
/// the even plans of up to [`MAX_CHECKPOINT_LEVELS`] levels; None if none fits. With
/// `held_layer_stages` 0 that is the least recomputation.
pub(super) fn fastest_strides(
    n: usize,
    widest_bytes: usize,
    limit_bytes: usize,
    cost: &RecomputeCost,
    held_layer_stages: f64,
) -> Option<Vec<usize>> {
    let layers = limit_bytes.checked_div(widest_bytes).unwrap_or(usize::MAX);
    // Layers level 0 keeps with stride s (the multiples of s in 0..=n, and n).
    let level0 = |s: usize| n / s + 1 + usize::from(!n.is_multiple_of(s));
    // Layers a deeper level keeps in a block of b stages with stride s (its multiples of s
    // in 1..b).
    let inner = |b: usize, s: usize| (b.min(n).saturating_sub(1)) / s;
    let mut best: Option<(f64, usize, Vec<usize>)> = None;
    let mut consider = |strides: &[usize], held: usize| {
        if held > layers {
            return;
        }
        let t = cost.of(n, strides) + held_layer_stages * held as f64;
        // The least time; at equal time, the fewer layers.
        let better = best
            .as_ref()
            .is_none_or(|(bt, bh, _)| t < *bt || (t == *bt && held < *bh));
        if better {
            best = Some((t, held, strides.to_vec()));
        }
    };
    // Recomputation grows with a stride and held layers fall with it (down to a least): with
    // memory free the shortest stride that fits is the fastest, else every one is weighed.
    let weigh_all = held_layer_stages > 0.0;
    // Two levels.
    for s in 2..=n {
        let held = level0(s) + inner(s, 1) + in_flight(2);
        if held <= layers {
            consider(&[s, 1], held);
            if !weigh_all {
                break;
            }
        }
    }
    // Three levels: for each level-0 stride, the level-1 strides that fit. The layers held
    // fall, then rise, with it: past their least (near √s0) it is not looked for further.
    for s0 in 3..=n {
        let Some(avail) = layers.checked_sub(level0(s0) + in_flight(3)) else {
            continue;
        };
        let mut s1 = 2;
        while s1 < s0 && s1.saturating_mul(s1) <= 4 * s0 {
            let held = inner(s0, s1) + inner(s1, 1);
            if held <= avail {
                consider(&[s0, s1, 1], level0(s0) + held + in_flight(3));
                if !weigh_all {
                    break;
                }
            }
            s1 += 1;
        }
    }
    // Deeper, evenly spaced (their layers counted as [`plan_with`] counts them).
    for levels in 2..=MAX_CHECKPOINT_LEVELS {
        let strides = even_strides(n, levels);
        let held = held_layers(n, &strides).0;
        consider(&strides, held);
    }
    best.map(|(_, _, s)| s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_are_exact_integer_roots() {
        // 127² = 16 129 ≥ 16 092 > 126².
        assert_eq!(root_ceil(16_092, 1, 2), 127);
        assert_eq!(root_ceil(10_000, 1, 2), 100);
        assert_eq!(root_ceil(1_000, 2, 3), 100);
        assert_eq!(root_ceil(1_000, 1, 3), 10);
        assert_eq!(root_ceil(7, 0, 3), 1);
        let plan = plan_with(&vec![8; 16_093], &even_strides(16_092, 3));
        assert_eq!(plan.strides, vec![638, 26, 1]);
        // Every stage but the checkpoints of level 0 is recomputed once per deeper level, less
        // each level's block boundaries.
        assert!(plan.recomputed < 2 * 16_092 && plan.recomputed > 16_092);
    }

    /// A block's recomputation with a slew of one over 101 levels: stage j values 2j + 3 of
    /// them until all are reachable.
    #[test]
    fn a_block_costs_the_controls_its_stages_can_reach() {
        let c = RecomputeCost::new(16_092, 101, Some(1));
        assert_eq!(c.block[1], 0.0);
        assert!((c.block[3] - (5.0 + 7.0) / 101.0).abs() < 1e-12);
        // Stages 1..=49 reach 5, 7, …, 101 levels; every later stage all of them.
        let first: f64 = (1..=49).map(|j| (2 * j + 3) as f64 / 101.0).sum();
        assert!((c.block[300] - (first + 250.0)).abs() < 1e-9);
        let free = RecomputeCost::new(1000, 101, None);
        assert_eq!(free.block[300], 299.0);
        // Two levels with stride 300 over 16 092 stages: 16 092 / 300 blocks.
        let t = c.of(16_092, &[300, 1]);
        assert!((t - 16_092.0 / 300.0 * c.block[300]).abs() < 1e-6);
    }

    /// The 805 km long-haul cycle's shape (16 092 stages, 101 levels, slew one, layers of
    /// 4.5 MB): within 448 MB the fastest strides are three levels that recompute less than the
    /// even ones, and fit; with more memory, less recomputation; with the limit of the even
    /// three levels' bytes, no more than they.
    #[test]
    fn the_fastest_strides_recompute_less_within_the_same_limit() {
        let (n, w) = (16_092, 4_541_632);
        let cost = RecomputeCost::new(n, 101, Some(1));
        let layers = vec![w; n + 1];
        let even = plan_with(&layers, &even_strides(n, 3));
        let limit = 448 << 20;
        assert!(even.bytes <= limit);
        let fast = plan_with(&layers, &fastest_strides(n, w, limit, &cost, 0.0).unwrap());
        assert!(fast.bytes <= limit, "{fast:?}");
        assert_eq!(fast.strides.len(), 3, "{fast:?}");
        let (t_even, t_fast) = (cost.of(n, &even.strides), cost.of(n, &fast.strides));
        assert!(t_fast < 0.9 * t_even, "{t_fast} vs {t_even}: {fast:?}");
        let roomier = fastest_strides(n, w, 1 << 30, &cost, 0.0).unwrap();
        assert!(cost.of(n, &roomier) < t_fast);
        assert!(plan_with(&layers, &roomier).bytes <= 1 << 30);
        // The even plan's own bytes: nothing that recomputes more.
        let tight = fastest_strides(n, w, even.bytes, &cost, 0.0).unwrap();
        assert!(cost.of(n, &tight) <= t_even);
        assert!(plan_with(&layers, &tight).bytes <= even.bytes);
        // Below the deepest even plan nothing fits.
        assert_eq!(fastest_strides(n, w, w, &cost, 0.0), None);
    }

    /// Where each held layer costs time too (its fresh pages), the search finds the plan of
    /// least recomputation plus layers, as trying every two- and three-level stride finds it;
    /// on the 8 km hill's shape (160 stages, 101 levels, slew one) that is blocks of a few
    /// stages, not the shortest that fit.
    #[test]
    fn weighing_held_layers_finds_the_least_modelled_time() {
        let n = 160;
        let cost = RecomputeCost::new(n, 101, Some(1));
        let time =
            |s: &[usize], per_layer: f64| cost.of(n, s) + per_layer * held_layers(n, s).0 as f64;
        for (limit_layers, per_layer) in [(161, 0.3), (161, 1.0), (60, 0.3), (40, 0.05)] {
            let found = fastest_strides(n, 1, limit_layers, &cost, per_layer).unwrap();
            assert!(held_layers(n, &found).0 <= limit_layers, "{found:?}");
            let mut best = f64::INFINITY;
            for s0 in 2..=n {
                for s1 in 1..s0 {
                    let s: &[usize] = if s1 == 1 { &[s0, 1] } else { &[s0, s1, 1] };
                    if held_layers(n, s).0 <= limit_layers {
                        best = best.min(time(s, per_layer));
                    }
                }
            }
            let t = time(&found, per_layer);
            assert!(
                t <= best + 1e-9,
                "{limit_layers} layers, {per_layer}: {found:?} {t} vs {best}"
            );
        }
        let hill = fastest_strides(n, 1, 161, &cost, 0.3).unwrap();
        assert_eq!(hill.len(), 2, "{hill:?}");
        assert!((3..=8).contains(&hill[0]), "{hill:?}");
        assert_eq!(fastest_strides(n, 1, 161, &cost, 0.0).unwrap(), vec![2, 1]);
    }

    /// The layers the search counts for a plan are the ones [`plan_with`] counts (the search
    /// never picks a plan over its limit), for uneven block ends too.
    #[test]
    fn the_search_counts_layers_as_the_plan_does() {
        for n in [7, 100, 161, 1_000, 2_345] {
            let cost = RecomputeCost::new(n, 21, Some(1));
            let layers = vec![1000; n + 1];
            for limit in [8_000, 20_000, 60_000, 200_000] {
                if let Some(s) = fastest_strides(n, 1000, limit, &cost, 0.3) {
                    let plan = plan_with(&layers, &s);
                    assert!(plan.bytes <= limit, "{n} stages, {limit}: {plan:?}");
                }
            }
        }
    }
}
