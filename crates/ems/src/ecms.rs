//! Equivalent consumption minimisation (thesis eq. 1): each segment, the demand on the lattice
//! that minimises fuel + λ · (battery chemical energy used) / Q_LHV, evaluated with one model step
//! per candidate. λ (dimensionless equivalence factor) is either tuned for the route — fixed,
//! found by bisection so that ΔSoC = 0 (or, where that leaves λ open, for least corrected fuel),
//! or, where no fixed λ balances the trip, a tuned λ₀ with SoC feedback: the offline-tuned best
//! case (`ecms`) — or adapted online from the SoC error (λ = λ₀ + k_p·(SoC_target − SoC)) from a
//! default λ₀, which needs no route knowledge (`ecms-adaptive`). ECMS uses the demand lattice but
//! not its slew limit: it is instantaneous by design.

use hev_model::{Segment, Vehicle};
use rayon::prelude::*;

use crate::controller::{Controller, Decision, Observation};
use crate::hev_problem::DemandLattice;

/// How λ is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Equivalence {
    Fixed(f64),
    /// λ₀ tuned for the route, with SoC feedback (`ecms` where no fixed λ balances the route).
    Tuned {
        lambda0: f64,
        kp: f64,
    },
    /// The untuned default λ₀ with SoC feedback (`ecms-adaptive`).
    Adaptive {
        lambda0: f64,
        kp: f64,
    },
}

pub struct Ecms {
    vehicle: Vehicle,
    pub equivalence: Equivalence,
    lattice: abc_opt::Lattice,
    name: &'static str,
}

impl Ecms {
    pub fn new(vehicle: Vehicle, equivalence: Equivalence, lattice: DemandLattice) -> Self {
        let name = match equivalence {
            Equivalence::Fixed(_) | Equivalence::Tuned { .. } => "ecms",
            Equivalence::Adaptive { .. } => "ecms-adaptive",
        };
        Ecms {
            vehicle,
            equivalence,
            lattice: lattice.lattice(),
            name,
        }
    }

    /// The adaptive default: λ₀ = 2.5, k_p = 30 per unit SoC.
    pub fn adaptive(vehicle: Vehicle, lattice: DemandLattice) -> Self {
        Self::new(
            vehicle,
            Equivalence::Adaptive {
                lambda0: 2.5,
                kp: 30.0,
            },
            lattice,
        )
    }
}

impl Controller for Ecms {
    fn name(&self) -> &str {
        self.name
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let t0 = std::time::Instant::now();
        let lambda = match self.equivalence {
            Equivalence::Fixed(l) => l,
            Equivalence::Tuned { lambda0, kp } | Equivalence::Adaptive { lambda0, kp } => {
                (lambda0 + kp * (obs.soc_target - obs.state.soc)).max(0.0)
            }
        };
        let grade = obs.horizon.first().copied().flatten().unwrap_or(0.0);
        let seg = Segment {
            length_m: obs.segment_length_m,
            grade,
            target_speed_mps: obs
                .targets_mps
                .first()
                .copied()
                .unwrap_or(obs.state.speed_mps),
            max_speed_mps: obs.max_speed_mps,
            coast: obs.coast,
            dwell_s: 0.0,
        };
        let lhv = self.vehicle.engine().lhv_j_per_g;
        // Every candidate steps the same state over the same segment: the demand-independent
        // part once (the same results as a plain step each).
        let prep = self.vehicle.prepare(obs.state.speed_mps, &seg);
        let mut best: (f64, f64) = (f64::INFINITY, 0.0);
        for k in 0..self.lattice.levels {
            let u = self.lattice.value(k);
            let o = self.vehicle.step_prepared(&prep, &obs.state, u);
            let cost = o.fuel_g + lambda * o.diag.battery_chemical_energy_j / lhv;
            // Ties (e.g. braking, where demand does not matter) go to the smallest |u|.
            if cost < best.0 - 1e-12 || (cost <= best.0 + 1e-12 && u.abs() < best.1.abs()) {
                best = (cost, u);
            }
        }
        Decision {
            demand: best.1,
            solve_time_s: t0.elapsed().as_secs_f64(),
            evaluations: self.lattice.levels as u64,
            ..Default::default()
        }
    }
}

/// SoC-feedback gains tried, in order, when no fixed λ balances a route ([`tune_equivalence`]).
pub const FALLBACK_KP: [f64; 3] = [10.0, 30.0, 100.0];

/// The equivalence for a route (the offline-tuned best case), charge-balanced: the fixed λ of
/// [`tune_lambda`] where it ends the trip inside the summaries' ±0.5 %-point band; where it does
/// not (the end SoC jumps across the target between neighbouring λ once the engine stops and
/// starts), a tuned λ₀ with SoC feedback, λ = λ₀ + k_p·(SoC_target − SoC), k_p the first of
/// [`FALLBACK_KP`] that ends within ±0.25 %-points; else whatever came closest (the summary then
/// flags |ΔSoC|).
/// Returns it and the closed-loop runs the tuning took.
pub fn tune_equivalence(
    vehicle: &Vehicle,
    route: &ehorizon::Route,
    speed: &ehorizon::SpeedPlan,
    cfg: &crate::LoopConfig,
    lattice: DemandLattice,
) -> Result<(Equivalence, usize), ehorizon::RouteError> {
    let mut runs = 0;
    let mut closest: Option<Tuned> = None;
    for kp in std::iter::once(None).chain(FALLBACK_KP.iter().copied().map(Some)) {
        let of = |l: f64| match kp {
            None => Equivalence::Fixed(l),
            Some(kp) => Equivalence::Tuned { lambda0: l, kp },
        };
        let t = tune(vehicle, route, speed, cfg, lattice, of)?;
        runs += t.runs;
        // A fixed λ that keeps the summaries' ±0.5 %-point band stays: the feedback law, tuned
        // in its place, costs more fuel where both balance (the thesis hill: +5.4 %).
        if t.balanced || (kp.is_none() && t.miss.abs() < crate::summary::DELTA_SOC_FLAG) {
            return Ok((t.equivalence, runs));
        }
        if closest.as_ref().is_none_or(|c| t.miss.abs() < c.miss.abs()) {
            closest = Some(t);
        }
    }
    Ok((closest.expect("tried").equivalence, runs))
}

/// The fixed λ for a route: the charge-balanced scan and bisection that [`tune_equivalence`]
/// starts with, over fixed equivalences only. Returns λ and the runs it took.
pub fn tune_lambda(
    vehicle: &Vehicle,
    route: &ehorizon::Route,
    speed: &ehorizon::SpeedPlan,
    cfg: &crate::LoopConfig,
    lattice: DemandLattice,
) -> Result<(f64, usize), ehorizon::RouteError> {
    let t = tune(vehicle, route, speed, cfg, lattice, Equivalence::Fixed)?;
    Ok((t.lambda, t.runs))
}

/// The results in order, or the first error in order (what a sequential loop would stop at).
fn in_order<T, E>(results: Vec<Result<T, E>>) -> Result<Vec<T>, E> {
    results.into_iter().collect()
}

/// What [`tune`] found.
struct Tuned {
    /// The λ (or λ₀) found, and the equivalence it gives.
    lambda: f64,
    equivalence: Equivalence,
    /// Whether it ends within ±0.25 %-points of the target.
    balanced: bool,
    /// Its end SoC minus the target, fraction.
    miss: f64,
    runs: usize,
}

/// λ (fixed, or λ₀ of a feedback law: `of` says which) for a route, charge-balanced:
/// closed-loop runs over a log-spaced scan of λ in [0.05, 20], each bracket whose end SoC
/// straddles the target, or a level half the band above or below it, refined by bisection; of
/// the λ that end within ±0.25 %-points of the target, the one with the least fuel. The end SoC
/// is not monotone in λ once the engine stops and starts, so a bisection over the whole range
/// alone can miss the balanced λ. The off-target levels find the edge of a floor: where SoC_min
/// is the target, no λ ends below it, and the least fuel is at the largest λ that still spends
/// down to it. Where no λ balances the trip, the one that comes closest.
fn tune(
    vehicle: &Vehicle,
    route: &ehorizon::Route,
    speed: &ehorizon::SpeedPlan,
    cfg: &crate::LoopConfig,
    lattice: DemandLattice,
    of: impl Fn(f64) -> Equivalence + Sync,
) -> Result<Tuned, ehorizon::RouteError> {
    /// End SoC within this of the target counts as balanced.
    const BALANCED: f64 = 0.0025;
    const SCAN: usize = 24;
    let target = cfg.soc_target.unwrap_or(cfg.soc_init);
    let run = |lambda: f64| -> Result<(f64, f64, f64), ehorizon::RouteError> {
        let mut c = Ecms::new(vehicle.clone(), of(lambda), lattice);
        let s = crate::run_closed_loop(vehicle, route, speed, &mut c, cfg)?.summary;
        Ok((lambda, s.soc_end - target, s.fuel_g))
    };
    let (lo, hi): (f64, f64) = (0.05, 20.0);
    let scan: Vec<f64> = (0..SCAN)
        .map(|k| lo * (hi / lo).powf(k as f64 / (SCAN - 1) as f64))
        .collect();
    // The closed-loop runs of the scan, and the bisections of its brackets, do not depend on
    // one another: run side by side (each deterministic), kept in the order a sequential tuning
    // takes them, so that the λ found and its ties are the same for any number of threads.
    let mut tried: Vec<(f64, f64, f64)> = in_order(scan.par_iter().map(|&l| run(l)).collect())?;
    // Refine every bracket where the end SoC crosses the target or a level half the band off it.
    let brackets: Vec<(f64, usize)> = [0.0, BALANCED / 2.0, -BALANCED / 2.0]
        .into_iter()
        .flat_map(|level| (0..SCAN - 1).map(move |k| (level, k)))
        .filter(|&(level, k)| (tried[k].1 < level) != (tried[k + 1].1 < level))
        .collect();
    let bisect = |&(level, k): &(f64, usize)| -> Result<Vec<_>, ehorizon::RouteError> {
        let ((mut a, da, _), (mut b, _, _)) = (tried[k], tried[k + 1]);
        let below_at_a = da < level;
        let mut steps = Vec::new();
        for _ in 0..12 {
            let m = 0.5 * (a + b);
            let step = run(m)?;
            steps.push(step);
            let d = step.1;
            if (d - level).abs() <= BALANCED / 4.0 {
                break;
            }
            if (d < level) == below_at_a {
                a = m;
            } else {
                b = m;
            }
        }
        Ok(steps)
    };
    let refined: Vec<Vec<_>> = in_order(brackets.par_iter().map(bisect).collect())?;
    tried.extend(refined.into_iter().flatten());
    let runs = tried.len();
    let balanced = tried
        .iter()
        .filter(|t| t.1.abs() <= BALANCED)
        .min_by(|x, y| x.2.total_cmp(&y.2));
    let best = balanced
        .or_else(|| tried.iter().min_by(|x, y| x.1.abs().total_cmp(&y.1.abs())))
        .expect("the scan ran");
    Ok(Tuned {
        lambda: best.0,
        equivalence: of(best.0),
        balanced: balanced.is_some(),
        miss: best.1,
        runs,
    })
}
