//! Property tests: for any finite (and some non-finite) inputs the step is total and physical.

use hev_model::operating_points::reference_points;
use hev_model::{Clipped, Clutch, Segment, SplitAcrossSoc, Vehicle, VehicleState};
use proptest::prelude::*;
use std::sync::OnceLock;

fn vehicle() -> &'static Vehicle {
    static V: OnceLock<Vehicle> = OnceLock::new();
    V.get_or_init(|| Vehicle::ioniq().unwrap())
}

fn check(state: VehicleState, demand: f64, seg: Segment) -> Result<(), TestCaseError> {
    let v = vehicle();
    let o = v.step(&state, demand, &seg);
    let d = &o.diag;
    let all = [
        o.next.speed_mps,
        o.next.soc,
        o.fuel_g,
        o.time_s,
        d.acceleration_mps2,
        d.traction_force_n,
        d.brake_force_n,
        d.engine_speed_rad_s,
        d.engine_torque_nm,
        d.engine_fuel_rate_g_s,
        d.motor_speed_rad_s,
        d.motor_torque_nm,
        d.motor_efficiency,
        d.motor_electrical_power_w,
        d.battery_current_a,
        d.battery_voltage_v,
        d.battery_joule_loss_w,
        d.battery_coulomb_loss_w,
        d.battery_chemical_energy_j,
        d.battery_terminal_energy_j,
        d.battery_loss_j,
        d.engine_work_j,
        d.accessory_energy_j,
        d.brake_work_j,
        d.dwell_fuel_g,
        o.next.engine_state_s,
        d.force_residual_n,
    ];
    prop_assert!(
        all.iter().all(|x| x.is_finite()),
        "non-finite output: {:?}",
        o
    );
    prop_assert!(o.fuel_g >= 0.0);
    prop_assert!(o.time_s > 0.0);
    prop_assert!((0.0..=1.0).contains(&o.next.soc));
    prop_assert!((1..=6).contains(&o.next.gear));
    let b = &v.battery();
    let soc0 = if state.soc.is_finite() {
        state.soc.clamp(0.0, 1.0)
    } else {
        b.soc_min
    };
    // Neither the motor nor the accessories take the SoC below SoC_min, nor lower where it
    // already is (at the floor the motor generates their load); only an engine's crank draws
    // regardless.
    let start_j = match (d.engine_started, v.engine().stop_start) {
        (true, Some(ss)) => ss.start_energy_j,
        _ => 0.0,
    };
    // (1.5: the Rint losses of the draw, up to a third at an empty cell).
    let crank_soc = 1.5 * start_j
        / (b.coulombic_efficiency
            * b.capacity_c()
            * b.tables.ocv_v.eval(0.0).min(b.tables.ocv_v.eval(soc0)))
        + 1e-12;
    if soc0 >= b.soc_min && soc0 <= b.soc_max {
        prop_assert!(
            o.next.soc >= b.soc_min - crank_soc && o.next.soc <= b.soc_max + 1e-12,
            "left SoC window: {} -> {} ({:?})",
            soc0,
            o.next.soc,
            o
        );
    } else if soc0 < b.soc_min {
        prop_assert!(
            o.next.soc >= soc0 - crank_soc,
            "discharged below SoC_min: {} -> {} ({:?})",
            soc0,
            o.next.soc,
            o
        );
    } else {
        prop_assert!(o.next.soc <= soc0 + 1e-12, "charged above SoC_max");
    }
    // Battery energy balance: chemical = terminal + losses.
    let losses = d.battery_loss_j;
    let lhs = d.battery_chemical_energy_j;
    let rhs = d.battery_terminal_energy_j + losses;
    prop_assert!(
        (lhs - rhs).abs() <= 1e-6 * lhs.abs().max(rhs.abs()).max(1.0),
        "{lhs} vs {rhs}"
    );
    prop_assert!(d.battery_joule_loss_w >= 0.0 && d.battery_coulomb_loss_w >= 0.0);
    // Component limits.
    let e = &v.engine();
    if d.clutch != Clutch::Open {
        prop_assert!(d.engine_torque_nm >= 0.0);
        prop_assert!(d.engine_speed_rad_s <= e.max_speed_rad_s + 1e-9);
        prop_assert!(d.engine_speed_rad_s >= e.idle_speed_rad_s - 1e-9);
        prop_assert!(d.engine_torque_nm <= e.max_torque.eval(d.engine_speed_rad_s) + 1e-9);
    } else {
        prop_assert_eq!(d.engine_torque_nm, 0.0);
    }
    prop_assert!(d.motor_torque_nm.abs() <= v.motor().max_torque.eval(d.motor_speed_rad_s) + 1e-9);
    prop_assert!(d.brake_force_n >= 0.0 && d.brake_force_n <= v.max_brake_force_n() + 1e-9);
    prop_assert!(d.motor_electrical_power_w <= b.max_discharge_power_w + 1e-6);
    prop_assert!(-d.motor_electrical_power_w <= b.max_charge_power_w + 1e-6);
    Ok(())
}

prop_compose! {
    fn finite_case()(speed in 0.0f64..45.0, soc in 0.0f64..1.0, gear in 1u8..=6,
                     demand in -1.5f64..1.5, length in 1.0f64..300.0, grade in -0.12f64..0.12,
                     target in 0.0f64..45.0, extra in 0.0f64..10.0, coast in any::<bool>(),
                     dwell in prop_oneof![Just(0.0), 0.0f64..60.0], on in any::<bool>(), clock in 0.0f64..20.0)
        -> (VehicleState, f64, Segment) {
        (VehicleState { engine_on: on, engine_state_s: clock, ..VehicleState::new(speed, soc, gear) }, demand,
         Segment { length_m: length, grade, target_speed_mps: target, max_speed_mps: target + extra, coast, dwell_s: dwell })
    }
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-1e300),
        Just(1e300),
        -1e3f64..1e3
    ]
}

/// A planner's preparation, which works out the generator torque that carries the accessories
/// beforehand, steps exactly as a plain step where the motor must generate them (at, just above
/// and below SoC_min, driving, coasting and braking, at speed and at walking pace): every output
/// bit for bit, and some of the steps generate.
#[test]
fn a_planners_preparation_steps_as_the_plain_step_where_the_motor_carries_the_accessories() {
    let v = vehicle();
    let soc_min = v.battery().soc_min;
    let mut generating = 0;
    for p in reference_points() {
        for speed_mps in [p.state.speed_mps, 1.5] {
            let state = VehicleState {
                speed_mps,
                ..p.state
            };
            let planned = v.prepare_for_planning(speed_mps, &p.segment);
            for demand in [-1.0, -0.3, 0.0, 0.4, 1.0] {
                for soc in [soc_min - 0.01, soc_min, soc_min + 1e-7, 0.6] {
                    let s = VehicleState { soc, ..state };
                    let a = v.step_prepared(&planned, &s, demand);
                    let b = v.step(&s, demand, &p.segment);
                    assert_eq!(
                        format!("{a:?}"),
                        format!("{b:?}"),
                        "{} {demand} {soc}",
                        p.name
                    );
                    generating +=
                        usize::from(a.diag.clipped.contains(Clipped::ACCESSORY_GENERATION));
                }
            }
        }
    }
    assert!(
        generating >= 20,
        "{generating} steps generated the accessories"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn step_is_total_and_physical((s, d, seg) in finite_case()) {
        check(s, d, seg)?;
    }

    /// A prepared step gives bit for bit what a plain step gives, for the speed it was prepared
    /// for and (falling back) for any other; garbage included.
    #[test]
    fn prepared_step_is_the_plain_step((s, d, seg) in finite_case(), other in any_f64(),
                                       d2 in any_f64(), soc2 in any_f64(), gear2 in any::<u8>()) {
        let v = vehicle();
        let prep = v.prepare(s.speed_mps, &seg);
        prop_assert_eq!(v.step_prepared(&prep, &s, d), v.step(&s, d, &seg));
        let s2 = VehicleState { soc: soc2, gear: gear2, ..s };
        let a = v.step_prepared(&prep, &s2, d2);
        let b = v.step(&s2, d2, &seg);
        prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
        let s3 = VehicleState { speed_mps: other, ..s };
        let a = v.step_prepared(&prep, &s3, d);
        let b = v.step(&s3, d, &seg);
        prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
        let planned = v.prepare_for_planning(s.speed_mps, &seg);
        for state in [s, s2] {
            let a = v.step_prepared(&planned, &state, d2);
            let b = v.step(&state, d2, &seg);
            prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
    }

    /// One split carried across SoCs gives bit for bit what a plain step gives at each of them:
    /// the window's edges, its inside, the state's own SoC and garbage; and for states that
    /// differ in more than SoC, one thing at a time (the engine's clock, its on/off, the gear)
    /// and all at once (none of them may be taken from the state stepped before).
    #[test]
    fn split_across_soc_is_the_plain_step((s, d, seg) in finite_case(), soc2 in any_f64(),
                                          gear2 in 1u8..=6, clock2 in 0.0f64..20.0) {
        let v = vehicle();
        let b = v.battery();
        let prep = v.prepare(s.speed_mps, &seg);
        let mut split = SplitAcrossSoc::new(d);
        let socs = (0..=40).map(|k| k as f64 / 40.0)
            .chain([s.soc, soc2, b.soc_min, b.soc_max, b.soc_min + 1e-12, b.soc_max - 1e-12]);
        for soc in socs {
            let at = VehicleState { soc, ..s };
            let a = v.step_with_split(&prep, &mut split, &at);
            let p = v.step(&at, d, &seg);
            prop_assert_eq!(format!("{a:?}"), format!("{p:?}"), "SoC {}", soc);
        }
        let others = [
            VehicleState { engine_state_s: clock2, ..s },
            VehicleState { engine_on: !s.engine_on, ..s },
            VehicleState { gear: gear2, ..s },
            VehicleState { gear: gear2, engine_state_s: clock2, engine_on: !s.engine_on, ..s },
        ];
        for other in others {
            let a = v.step_with_split(&prep, &mut split, &other);
            let p = v.step(&other, d, &seg);
            prop_assert_eq!(format!("{a:?}"), format!("{p:?}"), "{:?}", other);
        }
    }

    #[test]
    fn step_survives_garbage(speed in any_f64(), soc in any_f64(), gear in any::<u8>(), demand in any_f64(),
                             length in any_f64(), grade in any_f64(), target in any_f64(), cap in any_f64(),
                             dwell in any_f64(), on in any::<bool>(), clock in any_f64()) {
        check(VehicleState { engine_on: on, engine_state_s: clock, ..VehicleState::new(speed, soc, gear) },
              demand,
              Segment { length_m: length, grade, target_speed_mps: target, max_speed_mps: cap, coast: true, dwell_s: dwell })?;
    }
}
