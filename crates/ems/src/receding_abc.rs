//! The product: receding-horizon bee colony. Every segment it re-optimises the demand over the
//! whole known horizon (≤ 160 segments = 8 km, or to the route's end), warm-started from the
//! previous plan shifted by one segment, applies the first segment, and repeats. The slew limit
//! also holds across replans (the applied level constrains the next plan's first stage).
//!
//! Deadline: by default the time the car needs to cover the segment at its current speed. The
//! colony stops early when the deadline passes; if the solve still overran, the previous plan's
//! next action is applied instead and the miss is counted.

use std::time::Instant;

use abc_opt::lagrangian::LagrangianConfig;
use abc_opt::{Abc, AbcConfig};
use hev_model::{Vehicle, VehicleState};

use crate::controller::{Controller, Decision, Observation};
use crate::gear_modes::DpGear;
use crate::hev_problem::{known_horizon, DemandLattice, DpGrid, HevProblem, HorizonEnd};
use crate::spare_cores::SpareCores;

/// Default transition budget of a warm-started replan (≈ 120 simulations of a 160-segment plan).
pub const WARM_MAX_EVALUATIONS: u64 = 24_000;

/// Receding-horizon ABC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecedingAbcConfig {
    pub abc: AbcConfig,
    pub lattice: DemandLattice,
    /// Longest horizon planned, segments.
    pub max_segments: usize,
    /// Fixed deadline per replan, s (None: the segment's travel time).
    pub deadline_s: Option<f64>,
    /// Transition budget of a warm-started replan (None: only the colony's own limits). The cold
    /// start (the first replan of a trip) is not capped: it happens once and has the whole plan
    /// to find, while a warm start only corrects the previous plan shifted by one segment.
    pub warm_max_evaluations: Option<u64>,
    /// Lagrangian seeding of a warm-started replan (None: the colony's own setting, which
    /// seeds cold starts only).
    pub warm_seeding: Option<LagrangianConfig>,
    /// The colony of a cold start (None: `abc`'s). A cold start has the whole plan to find
    /// and happens once a trip, so it may search far longer than a warm replan.
    pub cold_colony: Option<ColonySize>,
    /// A coarse DP over the cold start's horizon whose plan a third of the cold colony starts
    /// from (None: the colony's own seeding only). The DP's time counts against the cold share.
    pub cold_dp_seed: Option<DpGrid>,
    /// Run a warm replan on one thread while other processes leave less than one and a half
    /// cores of the CPUs this loop may use ([`crate::spare_cores`]; on two cores: while they
    /// take half a core or more); false: always over the pool. The plan is the same either
    /// way, only its latency differs.
    pub load_aware: bool,
}

/// Share of the segment's deadline a cold start's colony may search: it stops in time, so its
/// plan is applied rather than dropped as a miss (which would make the next replan cold again).
pub const COLD_DEADLINE_SHARE: f64 = 0.5;

/// Up to this size the cold start's seed DP keeps its whole value table; beyond it the DP
/// checkpoints, evenly spaced for the least memory (the same plan for one more backward pass).
/// Over a 160-segment horizon the whole table is ≈ 15 MB (the hill; 16 MB where the horizon
/// starts at a stop) — the largest allocation of a trip, which a replay's peak memory would
/// otherwise be.
pub const COLD_DP_SEED_FULL_TABLE_BYTES: usize = 4 << 20;

/// How large a colony is and how long it searches: the part of [`AbcConfig`] a cold start sets
/// apart from the warm replans (seed, moves and seeding stay `abc`'s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColonySize {
    pub population: usize,
    pub max_iterations: usize,
    pub stall_iterations: usize,
}

impl ColonySize {
    /// The size `c` gives.
    pub fn of(c: &AbcConfig) -> Self {
        ColonySize {
            population: c.population,
            max_iterations: c.max_iterations,
            stall_iterations: c.stall_iterations,
        }
    }
}

impl Default for RecedingAbcConfig {
    fn default() -> Self {
        RecedingAbcConfig {
            // Measured on the four thesis scenarios: closed loop within 0.05 % of DP; replans within
            // 0.3 % of the DP optimum of their horizon (docs/results.md, docs/performance.md).
            abc: AbcConfig {
                population: 16,
                max_iterations: 60,
                stall_iterations: 15,
                line_search_evaluations: 10,
                ..AbcConfig::default()
            },
            lattice: DemandLattice::default(),
            max_segments: 160,
            deadline_s: None,
            // Without the warm-start seeding above this cap cost the descent 1.3 %; with it the
            // four thesis scenarios keep (or improve) their fuel (docs/performance.md).
            warm_max_evaluations: Some(WARM_MAX_EVALUATIONS),
            // Every warm replan re-balances fuel against charge with the Lagrangian surrogate
            // around the shifted previous plan (one round, 6 budgets), so the colony only
            // polishes: that is what lets the budget above cap latency at no fuel cost.
            warm_seeding: Some(LagrangianConfig {
                band: 6,
                lambda_evaluations: 6,
                rounds: 1,
                with_warm_start: true,
            }),
            // The first plan decides where charge is made and spent over the whole horizon; warm
            // replans only polish it. On the real car's hill, valley and descent (seeds 1–6) this
            // colony took the mean gap to DP from +0.21 / +0.67 / +2.21 % to +0.05 / −0.09 /
            // −0.32 % (worst seed +0.14 / −0.06 / +0.35 %), in 0.3–1.1 s once per trip on 2
            // cores; 64 × 400 left +0.75 % on a valley seed, 256 × 400 took twice as long for
            // little more (docs/results.md).
            cold_colony: Some(ColonySize {
                population: 128,
                max_iterations: 400,
                stall_iterations: 60,
            }),
            // Warm replans never move charge far from where the first plan put it, and on the
            // real car's descent a cold colony put it in the wrong place for two seeds of six
            // (+0.64 / +0.86 % above DP, seeds 1 and 3). A coarse DP (41 SoC points, the gear
            // nominal: ≈ 0.15 s on 2 cores over 160 segments) finds where; its own plan is poor
            // (57.4 g against the colony's 54.8 g there: the coarse grid), so it seeds a third
            // of the colony rather than replacing the colony's seeding. With it seeds 1–6 end
            // 0.05–0.17 % below DP (1601 points) on the descent; the hill, valley and ascent
            // move by +0.05 / −0.01 / +0.00 %-points on the mean of their seeds (docs/results.md).
            cold_dp_seed: Some(DpGrid {
                soc_points: 41,
                gear: DpGear::Nominal,
            }),
            // With the other core busy, `hevmpc bench`'s replan p99 was 11–32 ms over the pool,
            // 7–14 ms load-aware (docs/performance.md).
            load_aware: true,
        }
    }
}

pub struct RecedingAbc {
    vehicle: Vehicle,
    cfg: RecedingAbcConfig,
    abc: Abc<VehicleState>,
    plan: Vec<u16>,
    warm: Vec<u16>,
    applied: Option<usize>,
    grades: Vec<f64>,
    /// Reused buffers of the planning problem: its segments and their preparation.
    segments: Vec<hev_model::Segment>,
    prepared: crate::hev_problem::Preparation,
    /// Reused colony answer, and a plan buffer handed back by [`Controller::recycle`].
    solution: abc_opt::Solution,
    spare_plan: Vec<f64>,
    spare_cores: SpareCores,
    serial_replans: u64,
}

impl RecedingAbc {
    pub fn new(vehicle: Vehicle, cfg: RecedingAbcConfig) -> Self {
        RecedingAbc {
            vehicle,
            abc: Abc::new(cfg.abc),
            cfg,
            plan: Vec::new(),
            warm: Vec::new(),
            applied: None,
            grades: Vec::with_capacity(cfg.max_segments),
            segments: Vec::with_capacity(cfg.max_segments),
            prepared: crate::hev_problem::Preparation::with_capacity(cfg.max_segments),
            solution: abc_opt::Solution::empty(),
            spare_plan: Vec::with_capacity(cfg.max_segments),
            spare_cores: SpareCores::default(),
            serial_replans: 0,
        }
    }

    /// Replans run on one thread so far because other processes took the loop's cores.
    pub fn serial_replans(&self) -> u64 {
        self.serial_replans
    }

    /// Whether warm replans run on one thread at the last replan because other processes took
    /// the loop's cores (a cold start keeps the pool all the same).
    pub fn last_replan_on_one_thread(&self) -> bool {
        self.cfg.load_aware && !self.spare_cores.last_answer()
    }

    /// The cores of the loop's CPUs other processes left when last measured
    /// ([`crate::spare_cores`]; None before two measurements, off Linux, or not load-aware).
    pub fn spare_cores(&self) -> Option<f64> {
        self.spare_cores.spare_cores()
    }
}

impl Controller for RecedingAbc {
    fn name(&self) -> &str {
        "abc"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let t0 = Instant::now();
        // Measured at every replan, cold ones too, so that the first warm replan knows.
        let pool_fits = !self.cfg.load_aware || self.spare_cores.parallel();
        let lattice_cfg = self.cfg.lattice;
        let mut lattice = lattice_cfg.lattice();
        lattice.initial_level = self.applied;
        let v = obs.state.speed_mps.max(1.0);
        let deadline = self.cfg.deadline_s.unwrap_or(obs.segment_length_m / v);
        let mut segments = std::mem::take(&mut self.segments);
        known_horizon(obs, self.cfg.max_segments, &mut self.grades, &mut segments);
        let fallback = |plan: &[u16], applied: Option<usize>| -> u16 {
            plan.get(1)
                .copied()
                .or(applied.map(|a| a as u16))
                .unwrap_or(lattice.level_of(0.0) as u16)
        };
        if segments.is_empty() {
            // Nothing known ahead: keep to the previous plan.
            self.segments = segments;
            let l = fallback(&self.plan, self.applied);
            drop_first(&mut self.plan);
            self.applied = Some(l as usize);
            return Decision {
                demand: lattice.value(l as usize),
                deadline_s: deadline,
                solve_time_s: t0.elapsed().as_secs_f64(),
                ..Default::default()
            };
        }
        let end = HorizonEnd::of(obs, segments.len());
        let mut problem =
            HevProblem::new(&self.vehicle, segments, obs.state, obs.soc_target, lattice)
                .with_horizon_end(end)
                .with_prepared(std::mem::take(&mut self.prepared));
        self.warm.clear();
        self.warm.extend(self.plan.iter().skip(1));
        let cold = self.warm.is_empty();
        // The cold colony's time is what the seed's DP leaves of its share.
        let dp_seed = match (cold, self.cfg.cold_dp_seed) {
            (true, Some(grid)) => abc_opt::DynamicProgramming {
                full_table_bytes: COLD_DP_SEED_FULL_TABLE_BYTES,
                strides: abc_opt::dp::CheckpointStrides::Even,
                ..Default::default()
            }
            .solve(&problem.clone().with_dp(grid))
            .ok()
            .map(|s| s.levels),
            _ => None,
        };
        let warm = (!cold).then_some(&self.warm[..]);
        // A cold start's colony is large and runs once: it keeps the pool.
        let parallel = cold || pool_fits;
        self.serial_replans += u64::from(!parallel);
        let (size, colony_deadline) = match (cold, self.cfg.cold_colony) {
            (true, Some(c)) => (
                c,
                (COLD_DEADLINE_SHARE * deadline - t0.elapsed().as_secs_f64()).max(0.0),
            ),
            _ => (ColonySize::of(&self.cfg.abc), deadline),
        };
        self.abc.config = AbcConfig {
            population: size.population,
            max_iterations: size.max_iterations,
            stall_iterations: size.stall_iterations,
            deadline_s: Some(colony_deadline),
            max_evaluations: match warm {
                Some(_) => self
                    .cfg
                    .warm_max_evaluations
                    .or(self.cfg.abc.max_evaluations),
                None => self.cfg.abc.max_evaluations,
            },
            lagrangian: match (warm, self.cfg.warm_seeding) {
                (Some(_), Some(seeding)) => seeding,
                _ => self.cfg.abc.lagrangian,
            },
            parallel: parallel && self.cfg.abc.parallel,
            ..self.cfg.abc
        };
        self.abc
            .solve_seeded_into(&problem, warm, dp_seed.as_deref(), &mut self.solution);
        let sol = &self.solution;
        self.prepared = problem.take_prepared();
        self.segments = std::mem::take(&mut problem.segments);
        let elapsed = t0.elapsed().as_secs_f64();
        let missed = elapsed > deadline;
        let level = if missed {
            fallback(&self.plan, self.applied)
        } else {
            sol.levels[0]
        };
        if !missed {
            self.plan.clear();
            self.plan.extend_from_slice(&sol.levels);
        } else if cold && sol.levels.len() > 1 {
            // A cold plan that overran is still the only plan there is: keep it, from the level
            // applied instead of its first, so that the next replan starts warm (the DP seed
            // and the colony's seeding are not bounded by the deadline) and a replan that misses
            // again falls back to it, not to a constant demand for the rest of the trip.
            self.plan.clear();
            self.plan.push(level);
            self.plan.extend_from_slice(&sol.levels[1..]);
            lattice.clamp_forward(&mut self.plan, 1);
        } else {
            drop_first(&mut self.plan);
        }
        self.applied = Some(level as usize);
        let mut plan = std::mem::take(&mut self.spare_plan);
        plan.clear();
        plan.extend_from_slice(&sol.controls);
        Decision {
            demand: lattice.value(level as usize),
            plan,
            plan_cost_g: sol.cost,
            solve_time_s: elapsed,
            deadline_s: deadline,
            deadline_missed: missed,
            evaluations: sol.evaluations,
        }
    }

    fn recycle(&mut self, decision: Decision) {
        if decision.plan.capacity() > self.spare_plan.capacity() {
            self.spare_plan = decision.plan;
        }
    }
}

/// Drops a plan's first stage in place (the segment just applied).
fn drop_first(plan: &mut Vec<u16>) {
    if !plan.is_empty() {
        plan.remove(0);
    }
}
