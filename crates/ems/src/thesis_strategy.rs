//! The thesis' offline strategy (Fig. 23, §5.4), to reproduce its results. The whole route is known.
//!
//! 1. Sections by grade (climb > +1 %, descent < −1 %, else flat), as the speed profile does.
//! 2. Climbs: the thesis' bee colony ([`abc_opt::ThesisAbc`], nPop 50, maxIt 50, Δ 0.01) chooses
//!    the boost demand in [0, 1] minimising the climb's fuel; its repair lowers the demand until
//!    SoC stays above SoC_min.
//! 3. Descents: no demand — the model coasts freely to v_max, then regenerates.
//! 4. Flats: engine only; then, on the last flat, either a generation colony (nPop 20, demand in
//!    [−1, 0], cost |SoC_init − SoC_end|) restores the initial SoC, or — where the trip would end
//!    above it (a descent-only route) — a boost colony spends the surplus down to SoC_init (§6.1).

use abc_opt::{Lattice, ThesisAbc, ThesisAbcConfig};
use hev_model::{Segment, Vehicle, VehicleState};

use crate::controller::{Controller, Decision, Observation};
use crate::hev_problem::{HevProblem, Objective};

/// The thesis strategy as a pre-planned controller.
pub struct ThesisStrategy {
    plan: Vec<f64>,
    /// Transitions the colonies evaluated.
    pub evaluations: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Flat,
    Climb,
    Descent,
}

impl ThesisStrategy {
    /// Plans the route `segments` from `initial`, ending at `soc_target`.
    pub fn plan(
        vehicle: &Vehicle,
        segments: &[Segment],
        initial: VehicleState,
        soc_target: f64,
        seed: u64,
    ) -> Self {
        let kind = |g: f64| {
            if g > ehorizon::speed::SECTION_GRADE_THRESHOLD {
                Kind::Climb
            } else if g < -ehorizon::speed::SECTION_GRADE_THRESHOLD {
                Kind::Descent
            } else {
                Kind::Flat
            }
        };
        let n = segments.len();
        let mut sections = Vec::new();
        let mut i = 0;
        while i < n {
            let k = kind(segments[i].grade);
            let mut j = i;
            while j < n && kind(segments[j].grade) == k {
                j += 1;
            }
            sections.push((k, i, j));
            i = j;
        }
        let boost = Lattice::new(0.0, 1.0, 0.01, Some(1)).expect("valid");
        let gen = Lattice::new(-1.0, 0.0, 0.01, Some(1)).expect("valid");
        let mut plan = vec![0.0; n];
        let mut evaluations = 0;
        let simulate = |plan: &[f64], upto: usize| {
            let mut s = initial;
            for (seg, &u) in segments.iter().zip(plan).take(upto) {
                s = vehicle.step(&s, u, seg).next;
            }
            s
        };
        let colony = |plan: &mut [f64],
                      a: usize,
                      b: usize,
                      lattice: Lattice,
                      objective: Objective,
                      npop: usize,
                      evals: &mut u64| {
            let target = match objective {
                Objective::SocTarget(t) => t,
                _ => soc_target,
            };
            let p = HevProblem::new(
                vehicle,
                segments[a..b].to_vec(),
                simulate(plan, a),
                target,
                lattice,
            )
            .with_objective(objective);
            let sol = ThesisAbc::new(ThesisAbcConfig {
                population: npop,
                iterations: 50,
                seed,
            })
            .solve(&p);
            *evals += sol.evaluations;
            plan[a..b].copy_from_slice(&sol.controls);
        };
        for &(k, a, b) in &sections {
            if k == Kind::Climb {
                colony(
                    &mut plan,
                    a,
                    b,
                    boost,
                    Objective::FuelAboveFloor {
                        soc_floor: vehicle.battery().soc_min,
                    },
                    50,
                    &mut evaluations,
                );
            }
        }
        if let Some(&(Kind::Flat, a, b)) = sections.last() {
            let end = simulate(&plan, n).soc;
            if end < soc_target - 1e-4 {
                colony(
                    &mut plan,
                    a,
                    b,
                    gen,
                    Objective::SocTarget(soc_target),
                    20,
                    &mut evaluations,
                );
            } else if end > soc_target + 1e-4 {
                colony(
                    &mut plan,
                    a,
                    b,
                    boost,
                    Objective::FuelAboveFloor {
                        soc_floor: soc_target,
                    },
                    50,
                    &mut evaluations,
                );
            }
        }
        ThesisStrategy { plan, evaluations }
    }
}

impl Controller for ThesisStrategy {
    fn name(&self) -> &str {
        "thesis"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        Decision {
            demand: self.plan.get(obs.segment).copied().unwrap_or(0.0),
            plan: crate::controller::plan_ahead(&self.plan, obs),
            ..Default::default()
        }
    }
}
