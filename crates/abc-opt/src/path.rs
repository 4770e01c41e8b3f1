//! A candidate path with its simulated states and cumulative costs, so that a change from stage
//! k on re-simulates only stages k..N.

use crate::problem::{Problem, INFEASIBLE_PENALTY};

/// Levels, states (N+1), cumulative stage cost and infeasible-stage count (N+1) of one path.
#[derive(Debug, Clone)]
pub struct Path<S> {
    pub levels: Vec<u16>,
    pub states: Vec<S>,
    /// Cumulative stage cost including penalties, N+1 entries.
    pub cumulative: Vec<f64>,
    /// Cumulative count of infeasible stages, N+1 entries.
    pub infeasible: Vec<u32>,
    /// cumulative\[N\] + terminal cost.
    pub total: f64,
}

impl<S: Copy> Path<S> {
    pub fn new<P: Problem<State = S>>(p: &P) -> Self {
        let n = p.stages();
        Path {
            levels: vec![0; n],
            states: vec![p.initial_state(); n + 1],
            cumulative: vec![0.0; n + 1],
            infeasible: vec![0; n + 1],
            total: f64::INFINITY,
        }
    }

    /// Resizes the path to `p`'s stages (levels 0, stale states and costs): no allocation
    /// when it had that many stages or more, so a receding horizon that shrinks toward the
    /// route's end reuses its buffers.
    pub fn fit<P: Problem<State = S>>(&mut self, p: &P) {
        let n = p.stages();
        let s0 = p.initial_state();
        self.levels.resize(n, 0);
        self.states.resize(n + 1, s0);
        self.cumulative.resize(n + 1, 0.0);
        self.infeasible.resize(n + 1, 0);
        self.total = f64::INFINITY;
    }

    /// Copies `other` into `self` without allocating.
    pub fn copy_from(&mut self, other: &Path<S>) {
        self.levels.copy_from_slice(&other.levels);
        self.states.copy_from_slice(&other.states);
        self.cumulative.copy_from_slice(&other.cumulative);
        self.infeasible.copy_from_slice(&other.infeasible);
        self.total = other.total;
    }

    /// Simulates stage `i` only (the problem's repair may change its level); later stages go stale
    /// until they are simulated too and [`Self::finish`] is called.
    #[inline]
    pub fn simulate_stage<P: Problem<State = S>>(&mut self, p: &P, i: usize) {
        if i == 0 {
            self.states[0] = p.initial_state();
        }
        let s = self.states[i];
        let l = p.repair(i, &s, self.levels[i] as usize) as u16;
        self.levels[i] = l;
        let t = p.transition(i, &s, p.lattice().value(l as usize));
        let bad = !t.feasible;
        self.cumulative[i + 1] =
            self.cumulative[i] + t.cost + if bad { INFEASIBLE_PENALTY } else { 0.0 };
        self.infeasible[i + 1] = self.infeasible[i] + bad as u32;
        self.states[i + 1] = t.next;
    }

    /// Sets the total after stage-wise simulation.
    pub fn finish<P: Problem<State = S>>(&mut self, p: &P) {
        let n = self.levels.len();
        self.total = self.cumulative[n] + p.terminal_cost(&self.states[n]);
    }

    /// Re-simulates stages `from..N`. Returns the number of transitions evaluated.
    pub fn simulate_from<P: Problem<State = S>>(&mut self, p: &P, from: usize) -> u64 {
        let n = self.levels.len();
        for i in from..n {
            self.simulate_stage(p, i);
        }
        self.finish(p);
        (n - from) as u64
    }

    /// Like [`Self::simulate_from`], but stops early (returning None) once the cost so far
    /// reaches `bound`; valid when no later stage or terminal cost can be negative.
    pub fn simulate_bounded<P: Problem<State = S>>(
        &mut self,
        p: &P,
        from: usize,
        bound: f64,
        evals: &mut u64,
    ) -> Option<f64> {
        let n = self.levels.len();
        for i in from..n {
            self.simulate_stage(p, i);
            *evals += 1;
            if self.cumulative[i + 1] >= bound {
                return None;
            }
        }
        self.finish(p);
        Some(self.total)
    }

    pub fn feasible(&self) -> bool {
        self.infeasible[self.levels.len()] == 0
    }
}
