//! DP's backward pass steps every SoC grid point with one torque split per mode and demand, gear
//! modes whose gear choice agrees once, and recent engine modes of one kind once
//! (`HevProblem::grid_steps`); it must give exactly what
//! stepping each grid state alone gives, so that the yardstick's values do not depend on the
//! shortcut.

mod common;

use abc_opt::dp::{grid_steps_one_by_one, DpProblem, GridStep, SharedSteps};
use abc_opt::Problem;
use ems::gear_modes::DpGear;
use ems::hev_problem::{DemandLattice, DpGrid, HevProblem};
use hev_model::{Segment, Vehicle, VehicleState};

/// Cruise, a steep climb that exhausts boost and traction, a descent into regeneration, a
/// stop, and a launch from standstill.
fn segments() -> Vec<Segment> {
    let seg = common::segment;
    let mut v = Vec::new();
    v.extend((0..6).map(|_| seg(0.0, 80.0, 0.0)));
    v.extend((0..6).map(|k| seg(0.12, 80.0 + 5.0 * k as f64, 0.0)));
    v.extend((0..6).map(|_| seg(-0.09, 90.0, 0.0)));
    v.push(seg(0.0, 0.0, 30.0));
    v.extend((0..4).map(|k| seg(0.02, 15.0 * (k + 1) as f64, 0.0)));
    v
}

/// Checks every stage, mode and level; returns the most modes a stage uses.
fn check(vehicle: &Vehicle) -> usize {
    check_with(vehicle, DpGear::Carried)
}

fn check_with(vehicle: &Vehicle, gear: DpGear) -> usize {
    check_problem(problem(vehicle, gear)).modes
}

fn problem(vehicle: &Vehicle, gear: DpGear) -> HevProblem<'_> {
    let init = VehicleState::new(80.0 / 3.6, 0.6, 5);
    HevProblem::new(
        vehicle,
        segments(),
        init,
        0.6,
        DemandLattice::default().lattice(),
    )
    .with_dp(DpGrid {
        soc_points: 61,
        gear,
    })
    .with_prepared(Default::default())
}

/// What [`check_problem`] saw.
struct Checked {
    /// The most modes a stage uses.
    modes: usize,
    /// Grid steps that left a tube (an infeasible step's cost).
    outside: usize,
    /// Grid steps checked.
    steps: usize,
    /// Rows (stage, level, mode) named as repeating an earlier mode's at every grid point.
    shared_rows: usize,
    /// Grid points named as repeating an earlier mode's.
    shared_points: usize,
}

/// Checks every stage, mode and level of `p`, and that the grid points named as repeating an
/// earlier mode's do, in the order the backward pass reads them (by mode, then by point).
fn check_problem(p: HevProblem<'_>) -> Checked {
    let lat = *p.lattice();
    let g = p.grid_len();
    let mut shared = vec![GridStep::default(); p.modes() * g];
    let mut alone = shared.clone();
    let mut runs: Vec<SharedSteps> = Vec::new();
    let mut recent_modes = 0;
    let (mut outside, mut checked, mut shared_rows, mut shared_points) = (0, 0, 0, 0);
    for stage in 0..p.stages() {
        let in_use: Vec<usize> = (0..p.modes())
            .filter(|&m| p.mode_in_use(stage, m))
            .collect();
        recent_modes = recent_modes.max(in_use.len());
        for k in 0..lat.levels {
            p.grid_steps(stage, lat.value(k), &mut shared, &mut runs);
            grid_steps_one_by_one(&p, stage, lat.value(k), &mut alone);
            for &mode in &in_use {
                // The points a shared run names need not be written (checked below against
                // the mode they repeat).
                let named = |j: usize| {
                    runs.iter()
                        .any(|r| r.mode == mode && (r.start..r.end).contains(&j))
                };
                for j in (0..g).filter(|&j| !named(j)) {
                    let (s, a) = (shared[mode * g + j], alone[mode * g + j]);
                    assert_eq!(s, a, "stage {stage} mode {mode} level {k} point {j}");
                    outside += usize::from(s.cost >= abc_opt::problem::INFEASIBLE_PENALTY);
                    checked += 1;
                }
            }
            for (n, r) in runs.iter().enumerate() {
                let at = format!("stage {stage} level {k}: {r:?}");
                assert!(r.from < r.mode && in_use.contains(&r.mode), "{at}");
                assert!(in_use.contains(&r.from), "{at}");
                assert!(r.start < r.end && r.end <= g, "{at}");
                if let Some(before) = n.checked_sub(1).map(|b| runs[b]) {
                    assert!(
                        (before.mode, before.end) <= (r.mode, r.start),
                        "{at} after {before:?}"
                    );
                }
                let points = |m: usize| alone[m * g..][r.start..r.end].to_vec();
                assert_eq!(points(r.mode), points(r.from), "{at}");
                shared_points += r.end - r.start;
                shared_rows += usize::from(r.start == 0 && r.end == g);
            }
        }
    }
    Checked {
        modes: recent_modes,
        outside,
        steps: checked,
        shared_rows,
        shared_points,
    }
}

#[test]
fn tube_grid_steps_are_the_one_by_one_steps() {
    // A tube of ±1 %-point around the SoC at zero demand (`dp_tube`'s refinement): the grid
    // moves with the stage and a step that leaves the next stage's tube is infeasible, in the
    // shared split's steps as in the plain transition.
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let p = problem(&v, DpGear::Carried);
    let socs = ems::dp_tube::soc_trajectory(&p, &vec![0.0; p.stages()]);
    let tube: Vec<(f64, f64)> = socs.iter().map(|&s| (s - 0.01, s + 0.01)).collect();
    let Checked {
        modes,
        outside,
        steps: checked,
        ..
    } = check_problem(p.with_dp_tube(&tube));
    assert!(modes >= 4, "the route exercises recent engine modes");
    assert!(
        outside > 0 && outside < checked / 2,
        "some steps leave the tube, most do not: {outside} of {checked}"
    );
}

#[test]
fn shared_split_grid_steps_are_the_one_by_one_steps_with_stop_start() {
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    assert!(v.engine().stop_start.is_some());
    // Off and on settled, and two recent starts whose steps are shared (80 km/h: 2.25 s a
    // segment against a 5 s minimum on-time).
    assert!(check(&v) >= 4, "the route exercises recent engine modes");
}

#[test]
fn shared_split_grid_steps_are_the_one_by_one_steps_on_the_thesis_car() {
    let v = Vehicle::ioniq_thesis().unwrap();
    // No stop/start: the modes are the gears a stage can be entered in that its gear choice
    // tells apart (at 80 km/h more than one gear is in the speed window).
    assert!(check(&v) >= 2, "the route exercises gear modes");
    assert_eq!(check_with(&v, DpGear::Nominal), 1);
}

#[test]
fn gear_modes_whose_every_step_agrees_are_named_shared() {
    // The thesis car's gear modes: wherever the choice is the same from every entering gear at
    // every SoC (cruise in the middle of the window), a mode's whole row repeats an earlier one.
    let v = Vehicle::ioniq_thesis().unwrap();
    let c = check_problem(problem(&v, DpGear::Carried));
    assert!(c.shared_rows > 0, "no row named shared");
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let c = check_problem(problem(&v, DpGear::Carried));
    assert!(c.shared_rows > 0);
    assert!(
        c.shared_points > c.shared_rows * 61,
        "no run shorter than a row named shared: {} points in {} rows",
        c.shared_points,
        c.shared_rows
    );
}
