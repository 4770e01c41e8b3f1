//! One segment step of the real car at the reference operating points
//! (`hev_model::operating_points`; issue 15's target: ≤ 80 ns median each), plain and prepared.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hev_model::operating_points::reference_points;
use hev_model::Vehicle;

fn bench_step(c: &mut Criterion) {
    let v = Vehicle::ioniq().expect("shipped vehicle");
    let points = reference_points();
    let mut g = c.benchmark_group("model_step");
    for p in &points {
        g.bench_function(p.name, |b| {
            b.iter(|| {
                v.step(
                    black_box(&p.state),
                    black_box(p.demand),
                    black_box(&p.segment),
                )
            })
        });
    }
    // The planners' path: the demand-independent part prepared once per segment and entry speed.
    for p in &points {
        let prep = v.prepare(p.state.speed_mps, &p.segment);
        g.bench_function(format!("prepared_{}", p.name), |b| {
            b.iter(|| v.step_prepared(black_box(&prep), black_box(&p.state), black_box(p.demand)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
