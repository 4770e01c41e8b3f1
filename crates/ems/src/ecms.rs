//! Equivalent consumption minimisation (thesis eq. 1): each segment, the demand on the lattice
//! that minimises fuel + λ · (battery chemical energy used) / Q_LHV, evaluated with one model step
//! per candidate. λ (dimensionless equivalence factor) is either fixed — found per route by
//! bisection so that ΔSoC = 0 (or, where that leaves λ open, for least corrected fuel), the
//! offline-tuned best case — or adapted online from the SoC error
//! (λ = λ₀ + k_p·(SoC_target − SoC)), which needs no route knowledge. ECMS uses the demand lattice
//! but not its slew limit: it is instantaneous by design.

use hev_model::{Segment, Vehicle};

use crate::controller::{Controller, Decision, Observation};
use crate::hev_problem::DemandLattice;

/// How λ is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Equivalence {
    Fixed(f64),
    Adaptive { lambda0: f64, kp: f64 },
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
            Equivalence::Fixed(_) => "ecms",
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
            Equivalence::Adaptive { lambda0, kp } => {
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
        let mut best: (f64, f64) = (f64::INFINITY, 0.0);
        for k in 0..self.lattice.levels {
            let u = self.lattice.value(k);
            let o = self.vehicle.step(&obs.state, u, &seg);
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

/// The fixed λ for a route (the offline-tuned best case): by bisection on closed-loop runs, the λ
/// that ends at the target SoC. Where that does not pin λ down — the SoC window's edge makes every
/// λ below some value end at the target, as with SoC_min = SoC_init — a golden-section search picks
/// the λ with the least fuel corrected to ΔSoC = 0 instead. Returns λ and the runs it took.
pub fn tune_lambda(
    vehicle: &Vehicle,
    route: &ehorizon::Route,
    speed: &ehorizon::SpeedPlan,
    cfg: &crate::LoopConfig,
    lattice: DemandLattice,
) -> Result<(f64, usize), ehorizon::RouteError> {
    let target = cfg.soc_target.unwrap_or(cfg.soc_init);
    let run = |lambda: f64| -> Result<crate::Summary, ehorizon::RouteError> {
        let mut c = Ecms::new(vehicle.clone(), Equivalence::Fixed(lambda), lattice);
        Ok(crate::run_closed_loop(vehicle, route, speed, &mut c, cfg)?.summary)
    };
    const LO: f64 = 0.5;
    const HI: f64 = 8.0;
    // Higher λ makes battery energy dearer: end SoC rises with λ.
    let (mut lo, mut hi) = (LO, HI);
    let mut runs = 0;
    while hi - lo > 1e-3 && runs < 30 {
        let mid = 0.5 * (lo + hi);
        runs += 1;
        if run(mid)?.soc_end < target - 1e-4 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let lambda = 0.5 * (lo + hi);
    if lambda > LO + 0.01 && lambda < HI - 0.01 {
        return Ok((lambda, runs));
    }
    // Not pinned by ΔSoC = 0: least corrected fuel over [LO, 4].
    let phi = 0.618_033_988_75;
    let (mut a, mut b) = (LO, 4.0);
    let mut x1 = b - phi * (b - a);
    let mut x2 = a + phi * (b - a);
    let (mut f1, mut f2) = (run(x1)?.fuel_corrected_g, run(x2)?.fuel_corrected_g);
    runs += 2;
    while b - a > 0.01 {
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - phi * (b - a);
            f1 = run(x1)?.fuel_corrected_g;
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + phi * (b - a);
            f2 = run(x2)?.fuel_corrected_g;
        }
        runs += 1;
    }
    Ok((0.5 * (a + b), runs))
}
