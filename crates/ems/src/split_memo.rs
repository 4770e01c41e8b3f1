//! This thread's last torque splits, per prepared segment and demand, so that a planner that
//! re-simulates paths over the same segments (the colony's candidates, DP's forward pass) splits
//! a (segment, demand) once and reuses the split at every SoC and state it serves
//! ([`hev_model::SplitAcrossSoc`]: exactly the plain step's result either way).
//!
//! A colony's candidate differs from its parent in a short window of demands; after it, the same
//! demands meet slightly different SoCs, which a split recorded for the parent serves as long as
//! the battery's gate answers alike. On the hill that saves 37 % of an ABC replay's
//! instructions (docs/performance.md).
//!
//! Direct-mapped and fixed in size ([`SLOTS`] per thread, ≈ 4.6 MB, allocated at a thread's
//! first step or by [`reserve`]): a slot holds the split of the last (prepared step, demand)
//! mapped to it, and another key replaces it. A prepared step's identity is given once
//! ([`next_preparation`]) and kept only with the step itself
//! ([`crate::hev_problem::Preparation`]: a receding horizon's next replan keeps the steps of the
//! segments it shares with the last one), so a split never serves another segment.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

use hev_model::{PreparedSegment, SplitAcrossSoc, Vehicle, VehicleState};

/// Slots per thread: every demand level of 162 prepared steps with consecutive identities (a
/// 160-segment horizon with 101 levels: 16 160) maps to a slot of its own. Half as many (steps
/// 81 apart sharing slots) cost the hill's ABC replay 16 % more instructions for 2.3 MB less
/// per thread.
pub const SLOTS: usize = 1 << 14;

/// A new identity for a prepared step (never 0).
pub fn next_preparation() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// What a slot's split was made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Key {
    /// The prepared step's identity (0: empty).
    step: u64,
    demand_bits: u64,
}

type Slot = (Key, SplitAcrossSoc);

thread_local! {
    static MEMO: RefCell<Vec<Slot>> = const { RefCell::new(Vec::new()) };
}

/// Sizes this thread's memo now (a worker pool's start handler calls it, so that no replan
/// allocates it later; the first step otherwise does).
pub fn reserve() {
    MEMO.with(|memo| fill(&mut memo.borrow_mut()));
}

/// An empty memo sized to [`SLOTS`].
fn fill(memo: &mut Vec<Slot>) {
    if memo.is_empty() {
        let empty = Key {
            step: 0,
            demand_bits: 0,
        };
        memo.resize(SLOTS, (empty, SplitAcrossSoc::new(0.0)));
    }
}

/// The next state and the fuel, g, of `vehicle.step_prepared(prep, state, demand)`, exactly,
/// with the split of this thread's slot for (`id`, `demand`) when it holds one (`id`: the
/// identity of `prep` by `vehicle`; `level`: the demand's level of `levels`, which picks the
/// slot). Only what a planner reads, so that none of the step's diagnostics is computed.
#[inline]
pub fn step(
    vehicle: &Vehicle,
    prep: &PreparedSegment,
    id: u64,
    level: usize,
    levels: usize,
    state: &VehicleState,
    demand: f64,
) -> (VehicleState, f64) {
    MEMO.with(|memo| {
        let mut memo = memo.borrow_mut();
        fill(&mut memo);
        let key = Key {
            step: id,
            demand_bits: demand.to_bits(),
        };
        let slot = &mut memo[((id as usize).wrapping_mul(levels).wrapping_add(level)) % SLOTS];
        if slot.0 != key {
            *slot = (key, SplitAcrossSoc::new(demand));
        }
        vehicle.step_with_split_next(prep, &mut slot.1, state, None)
    })
}
