//! One segment step of the Ioniq model in typical operating points (target ≤ 100–150 ns median).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hev_model::{Segment, Vehicle, VehicleState};

fn bench_step(c: &mut Criterion) {
    let v = Vehicle::ioniq().expect("shipped vehicle");
    let cruise = Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: 70.0 / 3.6,
        max_speed_mps: 25.0,
        coast: true,
        dwell_s: 0.0,
    };
    let climb = Segment {
        grade: 0.08,
        target_speed_mps: 19.0,
        ..cruise
    };
    let descent = Segment {
        grade: -0.08,
        target_speed_mps: 20.0,
        ..cruise
    };
    let s = VehicleState::new(70.0 / 3.6, 0.6, 4);
    let mut g = c.benchmark_group("model_step");
    g.bench_function("flat_cruise_engine_only", |b| {
        b.iter(|| v.step(black_box(&s), black_box(0.0), black_box(&cruise)))
    });
    g.bench_function("climb_8pct_boost_0.5", |b| {
        b.iter(|| v.step(black_box(&s), black_box(0.5), black_box(&climb)))
    });
    g.bench_function("flat_generation_-0.3", |b| {
        b.iter(|| v.step(black_box(&s), black_box(-0.3), black_box(&cruise)))
    });
    g.bench_function("descent_8pct_coast_regen", |b| {
        b.iter(|| v.step(black_box(&s), black_box(0.0), black_box(&descent)))
    });
    // The planner's path: the demand-independent part prepared once per segment and entry speed.
    let prep_cruise = v.prepare(s.speed_mps, &cruise);
    let prep_climb = v.prepare(s.speed_mps, &climb);
    g.bench_function("prepared_flat_cruise_engine_only", |b| {
        b.iter(|| v.step_prepared(black_box(&prep_cruise), black_box(&s), black_box(0.0)))
    });
    g.bench_function("prepared_climb_8pct_boost_0.5", |b| {
        b.iter(|| v.step_prepared(black_box(&prep_climb), black_box(&s), black_box(0.5)))
    });
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
