//! DP's backward pass steps every SoC grid point with one torque split per mode and demand
//! (`HevProblem::grid_steps`); it must give exactly what stepping each grid state alone gives,
//! so that the yardstick's values do not depend on the shortcut.

use abc_opt::dp::{grid_steps_one_by_one, DpProblem, GridStep};
use abc_opt::Problem;
use ems::hev_problem::{DemandLattice, HevProblem};
use hev_model::{Segment, Vehicle, VehicleState};

/// Cruise, a steep climb that exhausts boost and traction, a descent into regeneration, a
/// stop, and a launch from standstill.
fn segments() -> Vec<Segment> {
    let seg = |grade: f64, kmh: f64, dwell_s: f64| Segment {
        length_m: 50.0,
        grade,
        target_speed_mps: kmh / 3.6,
        max_speed_mps: kmh / 3.6 + 3.0,
        coast: true,
        dwell_s,
    };
    let mut v = Vec::new();
    v.extend((0..6).map(|_| seg(0.0, 80.0, 0.0)));
    v.extend((0..6).map(|k| seg(0.12, 80.0 + 5.0 * k as f64, 0.0)));
    v.extend((0..6).map(|_| seg(-0.09, 90.0, 0.0)));
    v.push(seg(0.0, 0.0, 30.0));
    v.extend((0..4).map(|k| seg(0.02, 15.0 * (k + 1) as f64, 0.0)));
    v
}

fn check(vehicle: &Vehicle) {
    let init = VehicleState::new(80.0 / 3.6, 0.6, 5);
    let p = HevProblem::new(
        vehicle,
        segments(),
        init,
        0.6,
        DemandLattice::default().lattice(),
    )
    .with_dp_grid(61)
    .with_prepared(Vec::new());
    let lat = *p.lattice();
    let mut shared = vec![GridStep::default(); p.grid_len()];
    let mut alone = shared.clone();
    for stage in 0..p.stages() {
        for mode in 0..p.modes() {
            for k in 0..lat.levels {
                p.grid_steps(stage, mode, lat.value(k), &mut shared);
                grid_steps_one_by_one(&p, stage, mode, lat.value(k), &mut alone);
                assert_eq!(shared, alone, "stage {stage} mode {mode} level {k}");
            }
        }
    }
}

#[test]
fn shared_split_grid_steps_are_the_one_by_one_steps_with_stop_start() {
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    assert!(v.engine().stop_start.is_some());
    check(&v);
}

#[test]
fn shared_split_grid_steps_are_the_one_by_one_steps_on_the_thesis_car() {
    check(&Vehicle::ioniq_thesis().unwrap());
}
