//! Hand-computed checks of the model's physics against the thesis equations.

use hev_model::units::{kmh_to_mps, rad_s_to_rpm};
use hev_model::{Mode, Segment, Vehicle, VehicleState};

fn ioniq() -> Vehicle {
    // Hand computations use the thesis' numbers: the thesis profile.
    Vehicle::ioniq_thesis().expect("shipped thesis profile loads")
}

fn close(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{a} vs {b} (tol {tol})");
}

#[test]
fn resistive_forces_at_90_kmh() {
    let v = ioniq();
    let speed = kmh_to_mps(90.0); // 25 m/s
                                  // Flat: rolling 0.015·1600·9.81 = 235.44 N; aero ½·1.2·2.63·0.24·25² = 236.70 N.
    close(v.resistance_n(speed, 0.0), 235.44 + 236.7, 0.01);
    // 8 % grade: α = atan(0.08), cos α = 0.996815, sin α = 0.079745.
    // rolling 234.690 N, slope 15696·0.079745 = 1251.68 N, aero 236.70 N.
    close(
        v.resistance_n(speed, 0.08),
        234.690 + 1251.68 + 236.70,
        0.05,
    );
    let f = v.road_forces(0.08);
    close(f.slope_n, 1251.68, 0.02);
    close(f.rolling_n, 234.690, 0.01);
}

#[test]
fn gearbox_input_speed_per_gear_at_90_kmh() {
    let v = ioniq();
    // ω_wheel = 25/0.308 = 81.169 rad/s = 775.10 rpm; × 4.188 = 3246.13 rpm, × r_G (eq. 29).
    let expected_rpm = [12552.8, 7196.7, 4450.4, 3018.9, 2256.1, 1811.3];
    for (g, want) in expected_rpm.iter().enumerate() {
        close(rad_s_to_rpm(v.input_speed_rad_s(25.0, g + 1)), *want, 0.5);
    }
}

#[test]
fn battery_current_for_charge_and_discharge_power() {
    let v = ioniq();
    let b = &v.battery();
    // SoC 0.6: OCV 271.2 V, R_dis 0.50274 Ω, R_chg 0.46093 Ω (data/vehicles/.../battery.csv).
    // Discharge 10 kW: I = (V − √(V² − 4RP)) / 2R = 39.81 A.
    let i_dis = b.current_for_power(0.6, 10_000.0);
    close(
        i_dis,
        (271.2 - (271.2f64.powi(2) - 4.0 * 0.50274 * 10_000.0).sqrt()) / (2.0 * 0.50274),
        1e-9,
    );
    close(i_dis, 39.81, 0.01);
    // Charge 10 kW (P = −10 kW in the discharge-positive convention): I = −34.81 A.
    let i_chg = b.current_for_power(0.6, -10_000.0);
    close(
        i_chg,
        (271.2 - (271.2f64.powi(2) + 4.0 * 0.46093 * 10_000.0).sqrt()) / (2.0 * 0.46093),
        1e-9,
    );
    close(i_chg, -34.81, 0.01);
    // The flow reproduces the power it was asked for.
    close(b.flow(0.6, 10_000.0).terminal_power_w, 10_000.0, 1e-6);
    close(b.flow(0.6, -10_000.0).terminal_power_w, -10_000.0, 1e-6);
}

#[test]
fn soc_change_for_known_current_and_time() {
    let v = ioniq();
    let b = &v.battery();
    // 20 A discharge for 100 s: I_eff = 20/0.97 A, ΔSoC = −I_eff·t/(3600·5.3) = −0.108064.
    let p = {
        let voc = b.tables.ocv_v.eval(0.6);
        let r = b.tables.r_discharge_ohm.eval(0.6);
        voc * 20.0 - r * 400.0
    };
    let flow = b.flow(0.6, p);
    close(flow.current_a, 20.0, 1e-9);
    close(b.next_soc(0.6, &flow, 100.0) - 0.6, -0.108064, 1e-6);
    // 20 A charge: I_eff = 20·0.97, ΔSoC = +0.101677.
    let voc = b.tables.ocv_v.eval(0.6);
    let r = b.tables.r_charge_ohm.eval(0.6);
    let flow = b.flow(0.6, -(voc * 20.0 + r * 400.0));
    close(flow.current_a, -20.0, 1e-9);
    close(b.next_soc(0.6, &flow, 100.0) - 0.6, 0.101677, 1e-6);
}

/// Thesis Fig. 31: the flat 2 km at 70 km/h costs 52.43 g. Our maps differ (data/README.md), so we
/// accept 10 %; the value is reported in docs/results.md.
#[test]
fn flat_engine_only_cruise_at_70_kmh_is_close_to_thesis() {
    let v = ioniq();
    let speed = kmh_to_mps(70.0);
    let seg = Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: speed,
        max_speed_mps: speed,
        coast: true,
        dwell_s: 0.0,
    };
    let mut s = VehicleState::new(speed, 0.7, 5);
    let mut fuel = 0.0;
    for _ in 0..40 {
        let o = v.step(&s, 0.0, &seg);
        assert_eq!(o.mode, Mode::EngineOnly);
        fuel += o.fuel_g;
        s = o.next;
    }
    assert!(
        (fuel - 52.43).abs() / 52.43 < 0.10,
        "flat 2 km at 70 km/h: {fuel:.2} g"
    );
    close(s.soc, 0.7, 1e-12);
}

#[test]
fn descent_coasts_to_v_max_and_regenerates() {
    let v = ioniq();
    let seg = Segment {
        length_m: 50.0,
        grade: -0.08,
        target_speed_mps: kmh_to_mps(70.0),
        max_speed_mps: kmh_to_mps(90.0),
        coast: true,
        dwell_s: 0.0,
    };
    let mut s = VehicleState::new(kmh_to_mps(70.0), 0.6, 4);
    let first = v.step(&s, 0.0, &seg);
    assert_eq!(first.mode, Mode::Coasting, "free coasting first");
    assert!(first.next.speed_mps > s.speed_mps);
    for _ in 0..40 {
        s = v.step(&s, 0.0, &seg).next;
    }
    close(s.speed_mps, kmh_to_mps(90.0), 1e-9);
    let o = v.step(&s, 0.0, &seg);
    assert_eq!(o.mode, Mode::Regeneration);
    assert!(o.next.soc > s.soc);
}

#[test]
fn electric_launch_from_standstill() {
    let v = ioniq();
    let seg = Segment {
        length_m: 10.0,
        grade: 0.0,
        target_speed_mps: 3.0,
        max_speed_mps: 3.0,
        coast: false,
        dwell_s: 0.0,
    };
    let s = VehicleState::new(0.0, 0.6, 1);
    let o = v.step(&s, 0.0, &seg);
    assert_eq!(o.mode, Mode::Ev);
    close(o.next.speed_mps, 3.0, 1e-9);
    assert!(o.time_s > 0.0 && o.time_s.is_finite());
    // Without charge the clutch slips the engine in instead.
    let s = VehicleState { soc: 0.2, ..s };
    let o = v.step(&s, 0.0, &seg);
    assert_eq!(o.diag.clutch, hev_model::Clutch::Slipping);
    assert!(o.fuel_g > 0.0);
}

#[test]
fn too_steep_for_the_powertrain_loses_speed_and_says_so() {
    let v = ioniq();
    // 8 % at 110 km/h needs ~56 kW; the engine is limited to 3500 rpm (thesis: v_max 110 failed).
    let speed = kmh_to_mps(110.0);
    let seg = Segment {
        length_m: 50.0,
        grade: 0.08,
        target_speed_mps: speed,
        max_speed_mps: speed,
        coast: false,
        dwell_s: 0.0,
    };
    let s = VehicleState::new(speed, 0.2, 5);
    let o = v.step(&s, 0.0, &seg);
    assert!(o.next.speed_mps < speed);
    assert!(o.diag.clipped.contains(hev_model::Clipped::TRACTION_LIMIT));
    assert!(
        o.diag.force_residual_n.abs() < 5.0,
        "delivered force matches the speed change"
    );
}

/// At SoC_min the accessories (300 W on the real car) are generated, not drawn: climbing on
/// the engine alone, the motor generates their load and the SoC stays at the floor; coasting
/// down a descent, the engine clutches in to drive the generator and the car coasts as freely
/// as above the floor. Above the floor's thin band the same steps draw it from the battery as
/// before.
#[test]
fn at_soc_min_the_motor_generates_the_accessories_load() {
    let v = Vehicle::ioniq().expect("shipped real-car profile loads");
    let (aux_w, soc_min) = (v.accessory_load_w(), v.battery().soc_min);
    assert!(aux_w > 0.0);
    let climb = Segment {
        length_m: 50.0,
        grade: 0.04,
        target_speed_mps: kmh_to_mps(60.0),
        max_speed_mps: kmh_to_mps(60.0),
        coast: false,
        dwell_s: 0.0,
    };
    let descent = Segment {
        grade: -0.08,
        max_speed_mps: kmh_to_mps(90.0),
        coast: true,
        ..climb
    };
    // The engine running and settled: no crank (which draws regardless) in these steps.
    let at = |soc: f64| VehicleState {
        engine_on: true,
        engine_state_s: 60.0,
        ..VehicleState::new(kmh_to_mps(60.0), soc, 4)
    };
    let clipped = |o: &hev_model::StepOutput| {
        o.diag
            .clipped
            .contains(hev_model::Clipped::ACCESSORY_GENERATION)
    };

    let o = v.step(&at(soc_min), 0.0, &climb);
    assert_eq!(o.mode, Mode::Generation);
    assert!(clipped(&o));
    assert!(o.next.soc >= soc_min, "{}", o.next.soc);
    // The motor delivers the accessories' load at its terminals, a hair more.
    let delivered = -o.diag.motor_electrical_power_w;
    assert!(
        delivered >= aux_w && delivered < aux_w * 1.001,
        "{delivered}"
    );
    close(o.next.speed_mps, kmh_to_mps(60.0), 1e-9);
    let above = v.step(&at(soc_min + 0.05), 0.0, &climb);
    assert_eq!(above.mode, Mode::EngineOnly);
    assert!(!clipped(&above) && above.next.soc < soc_min + 0.05);
    assert!(o.fuel_g > above.fuel_g, "generating costs fuel");

    let o = v.step(&at(soc_min), 0.0, &descent);
    let free = v.step(&at(soc_min + 0.05), 0.0, &descent);
    assert_eq!(free.mode, Mode::Coasting);
    assert!(clipped(&o) && o.next.soc >= soc_min, "{o:?}");
    assert_eq!(o.mode, Mode::Generation);
    assert_eq!(o.next.speed_mps, free.next.speed_mps);
    assert!(o.fuel_g > 0.0 && free.fuel_g == 0.0);
    assert!(-o.diag.motor_electrical_power_w >= aux_w);

    // Left below the floor (by a crank), the accessories take it no lower.
    let below = soc_min - 0.0002;
    let o = v.step(&at(below), 0.0, &climb);
    assert!(clipped(&o) && o.next.soc >= below, "{}", o.next.soc);
}
