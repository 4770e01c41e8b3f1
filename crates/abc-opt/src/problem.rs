//! The problem interface: a state carried through N stages, a lattice control per stage.

use crate::lattice::Lattice;

/// Result of one stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<S> {
    pub next: S,
    /// Stage cost (e.g. fuel, g).
    pub cost: f64,
    /// False when the stage violates a constraint the problem cannot repair.
    pub feasible: bool,
}

/// A sequential decision problem over `stages()` stages.
pub trait Problem: Sync {
    type State: Copy + Send + Sync;

    fn stages(&self) -> usize;
    fn initial_state(&self) -> Self::State;
    fn lattice(&self) -> &Lattice;
    /// One stage: `(stage, state, u) → (next state, stage cost, feasible?)`.
    fn transition(&self, stage: usize, state: &Self::State, u: f64) -> Transition<Self::State>;
    /// Cost of the final state (e.g. a charge-sustaining penalty).
    fn terminal_cost(&self, state: &Self::State) -> f64;
    /// Optional repair of a proposed level before it is applied (the thesis lowers the demand
    /// step by step until SoC stays above its minimum). Default: none.
    fn repair(&self, _stage: usize, _state: &Self::State, level: usize) -> usize {
        level
    }
    /// True if no stage or terminal cost is ever negative, which lets optimisers abandon a
    /// candidate as soon as its partial cost exceeds the cost it must beat. Default: false.
    fn nonnegative_costs(&self) -> bool {
        false
    }
    /// Optional scalar resource carried by the state (e.g. stored charge; more = more left).
    /// Optimisers may use it to trade stage cost against resource use with a Lagrangian
    /// surrogate (see [`crate::lagrangian`]). Default: none.
    fn resource(&self, _state: &Self::State) -> Option<f64> {
        None
    }
}

/// Cost added per infeasible stage, so infeasible paths always rank behind feasible ones.
pub const INFEASIBLE_PENALTY: f64 = 1e6;

/// Simulates a whole level path; returns (total cost incl. terminal and penalties, feasible,
/// final state). One transition per stage.
pub fn evaluate<P: Problem>(p: &P, levels: &[u16]) -> (f64, bool, P::State) {
    let lat = p.lattice();
    let mut s = p.initial_state();
    let mut cost = 0.0;
    let mut feasible = true;
    for (i, &l) in levels.iter().enumerate() {
        let t = p.transition(i, &s, lat.value(l as usize));
        cost += t.cost;
        if !t.feasible {
            cost += INFEASIBLE_PENALTY;
            feasible = false;
        }
        s = t.next;
    }
    (cost + p.terminal_cost(&s), feasible, s)
}
