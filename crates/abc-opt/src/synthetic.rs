//! Synthetic problems with known structure, for tests and benchmarks (no vehicle involved).

use rand::{Rng, SeedableRng};

use crate::dp::DpProblem;
use crate::lattice::Lattice;
use crate::problem::{Problem, Transition};

/// An integer "charge budget" problem whose states always fall on the DP grid, so DP is exact and
/// must agree with exhaustive search. Level u ∈ 0..L moves the charge by (L−1)/2 − u; stage cost
/// is w_i·(d_i − u)² + 1; charge must stay in [0, capacity]; terminal cost penalises ending away
/// from the start charge.
#[derive(Debug, Clone)]
pub struct ChargeBudget {
    pub lattice: Lattice,
    pub weights: Vec<f64>,
    pub desired: Vec<f64>,
    pub capacity: u32,
    pub start: u32,
}

impl ChargeBudget {
    /// Random weights and desired levels; charge capacity 6 starting at 3.
    pub fn random(stages: usize, levels: usize, slew: Option<usize>, seed: u64) -> Self {
        Self::random_with_capacity(stages, levels, slew, seed, 6)
    }

    /// As [`Self::random`] with another capacity (starting half full).
    pub fn random_with_capacity(
        stages: usize,
        levels: usize,
        slew: Option<usize>,
        seed: u64,
        capacity: u32,
    ) -> Self {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let lattice = Lattice::new(0.0, (levels - 1) as f64, 1.0, slew).expect("valid");
        ChargeBudget {
            lattice,
            weights: (0..stages).map(|_| rng.random_range(0.2..3.0)).collect(),
            desired: (0..stages)
                .map(|_| rng.random_range(0.0..(levels - 1) as f64))
                .collect(),
            capacity,
            start: capacity / 2,
        }
    }
}

impl Problem for ChargeBudget {
    type State = i32;
    fn stages(&self) -> usize {
        self.weights.len()
    }
    fn initial_state(&self) -> i32 {
        self.start as i32
    }
    fn lattice(&self) -> &Lattice {
        &self.lattice
    }
    fn transition(&self, stage: usize, state: &i32, u: f64) -> Transition<i32> {
        let mid = (self.lattice.levels as i32 - 1) / 2;
        let next = state + mid - u as i32;
        let feasible = (0..=self.capacity as i32).contains(&next);
        Transition {
            next: next.clamp(0, self.capacity as i32),
            cost: self.weights[stage] * (self.desired[stage] - u).powi(2) + 1.0,
            feasible,
        }
    }
    fn terminal_cost(&self, state: &i32) -> f64 {
        5.0 * (state - self.start as i32).abs() as f64
    }
    fn nonnegative_costs(&self) -> bool {
        true
    }
    fn resource(&self, charge: &i32) -> Option<f64> {
        Some(*charge as f64)
    }
}

impl DpProblem for ChargeBudget {
    fn grid_len(&self) -> usize {
        self.capacity as usize + 1
    }
    fn grid_state(&self, _stage: usize, j: usize) -> i32 {
        j as i32
    }
    fn grid_position(&self, _stage: usize, s: &i32) -> f64 {
        *s as f64
    }
}

/// A hill-climb boost problem shaped like the thesis' (§5.4.3.4): motor demand u ∈ [0, 1] per
/// stage, engine covers the rest of a varying power demand with a convex (Willans-like) fuel
/// rate, the battery pays with quadratic losses, SoC may not fall below its minimum (the thesis'
/// repair lowers the demand until it does not).
#[derive(Debug, Clone)]
pub struct BoostClimb {
    pub lattice: Lattice,
    /// Power demand per stage, W.
    pub demand_w: Vec<f64>,
    /// Stage duration, s.
    pub stage_time_s: f64,
    pub motor_max_w: f64,
    pub battery_energy_j: f64,
    pub soc0: f64,
    pub soc_min: f64,
}

impl BoostClimb {
    /// `stages` stages of 25 m at ~18 m/s, demand 30–45 kW, 0.2 of a 1.4 kWh battery to spend.
    pub fn thesis_size(stages: usize, step: f64, seed: u64) -> Self {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut demand = Vec::with_capacity(stages);
        let mut d: f64 = 38_000.0;
        for _ in 0..stages {
            d = (d + rng.random_range(-1500.0..1500.0)).clamp(30_000.0, 45_000.0);
            demand.push(d);
        }
        BoostClimb {
            lattice: Lattice::new(0.0, 1.0, step, Some(1)).expect("valid"),
            demand_w: demand,
            stage_time_s: 25.0 / 18.0,
            motor_max_w: 30_000.0,
            battery_energy_j: 1.4 * 3.6e6,
            soc0: 0.7,
            soc_min: 0.5,
        }
    }

    fn fuel_g_s(p_w: f64) -> f64 {
        let p = p_w.max(0.0) / 1000.0;
        0.16 + p / (0.42 * 43.4) + 0.00012 * p * p
    }

    fn next_soc(&self, stage: usize, soc: f64, u: f64) -> f64 {
        let pm = u * self.motor_max_w.min(self.demand_w[stage]);
        let pb = pm / 0.9 + 4e-6 * pm * pm;
        soc - pb * self.stage_time_s / self.battery_energy_j
    }
}

impl Problem for BoostClimb {
    type State = f64;
    fn stages(&self) -> usize {
        self.demand_w.len()
    }
    fn initial_state(&self) -> f64 {
        self.soc0
    }
    fn lattice(&self) -> &Lattice {
        &self.lattice
    }
    fn transition(&self, stage: usize, soc: &f64, u: f64) -> Transition<f64> {
        let pm = u * self.motor_max_w.min(self.demand_w[stage]);
        let next = self.next_soc(stage, *soc, u);
        Transition {
            next,
            cost: Self::fuel_g_s(self.demand_w[stage] - pm) * self.stage_time_s,
            feasible: next >= self.soc_min - 1e-12,
        }
    }
    fn terminal_cost(&self, _soc: &f64) -> f64 {
        0.0
    }
    fn repair(&self, stage: usize, soc: &f64, mut level: usize) -> usize {
        while level > 0 && self.next_soc(stage, *soc, self.lattice.value(level)) < self.soc_min {
            level -= 1;
        }
        level
    }
    fn nonnegative_costs(&self) -> bool {
        true
    }
    fn resource(&self, soc: &f64) -> Option<f64> {
        Some(*soc)
    }
}

/// SoC grid points used by DP on [`BoostClimb`].
pub const BOOST_CLIMB_GRID: usize = 401;

impl DpProblem for BoostClimb {
    fn grid_len(&self) -> usize {
        BOOST_CLIMB_GRID
    }
    fn grid_state(&self, _stage: usize, j: usize) -> f64 {
        self.soc_min + (self.soc0 - self.soc_min) * j as f64 / (BOOST_CLIMB_GRID - 1) as f64
    }
    fn grid_position(&self, _stage: usize, soc: &f64) -> f64 {
        (soc - self.soc_min) / (self.soc0 - self.soc_min) * (BOOST_CLIMB_GRID - 1) as f64
    }
}
