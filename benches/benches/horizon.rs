//! eHorizon: one segment advance in steady state (provider emits, reconstructor takes the messages
//! and rebuilds the 160 segments ahead), and a cold rebuild of a full 8 km horizon.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use ehorizon::{Message, Provider, ProviderConfig, Reconstructor, ReconstructorConfig, Route};

fn long_route() -> Route {
    let sections: Vec<(f64, f64)> = (0..100)
        .map(|i| (1000.0, ((i * 37 % 17) as f64 - 8.0) / 100.0))
        .collect();
    Route::from_sections("bench", "bench", &sections, 500.0, 50.0).unwrap()
}

fn bench_horizon(c: &mut Criterion) {
    let route = long_route();
    let n = route.segment_count();
    let mut g = c.benchmark_group("ehorizon");
    g.bench_function("advance_one_segment_8km", |b| {
        let mut p = Provider::new(&route, ProviderConfig::default()).unwrap();
        let mut r = Reconstructor::new(ReconstructorConfig::default());
        let mut msgs: Vec<Message> = Vec::new();
        let mut ahead = Vec::with_capacity(160);
        let mut i = 0usize;
        b.iter(|| {
            if i + 170 >= n {
                p = Provider::new(&route, ProviderConfig::default()).unwrap();
                r = Reconstructor::new(ReconstructorConfig::default());
                i = 0;
            }
            msgs.clear();
            p.advance(i as f64 * 50.0, 25.0, &mut msgs);
            for m in &msgs {
                let _ = r.push(m);
            }
            r.segments_ahead(50.0, 160, &mut ahead);
            i += 1;
            black_box(&ahead);
        })
    });
    g.bench_function("rebuild_full_8km_horizon", |b| {
        let mut msgs = Vec::new();
        Provider::new(&route, ProviderConfig::default())
            .unwrap()
            .advance(0.0, 25.0, &mut msgs);
        let mut ahead = Vec::with_capacity(160);
        b.iter(|| {
            let mut r = Reconstructor::new(ReconstructorConfig::default());
            for m in &msgs {
                let _ = r.push(m);
            }
            r.segments_ahead(50.0, 160, &mut ahead);
            black_box(&ahead);
        })
    });
    g.finish();
}

criterion_group!(benches, bench_horizon);
criterion_main!(benches);
