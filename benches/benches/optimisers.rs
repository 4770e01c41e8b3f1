//! Each optimiser on synthetic problems (no vehicle): default ABC and thesis ABC on an 80-stage
//! boost climb, exhaustive search on 6^8 paths (the shape of thesis Table 11), DP on the climb.

use abc_opt::synthetic::{BoostClimb, ChargeBudget};
use abc_opt::{exhaustive_search, Abc, AbcConfig, DynamicProgramming, ThesisAbc, ThesisAbcConfig};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let climb = BoostClimb::thesis_size(80, 0.01, 1);
    let mut g = c.benchmark_group("optimisers");
    g.sample_size(10);
    g.bench_function("default_abc_80_stages", |b| {
        let mut abc = Abc::new(AbcConfig::default());
        b.iter(|| black_box(abc.solve(&climb, None).cost))
    });
    g.bench_function("thesis_abc_80_stages_50x50", |b| {
        let t = ThesisAbc::new(ThesisAbcConfig::default());
        b.iter(|| black_box(t.solve(&climb).cost))
    });
    let small = ChargeBudget::random(8, 6, None, 1);
    g.bench_function("exhaustive_6pow8", |b| {
        b.iter(|| black_box(exhaustive_search(&small, 1 << 24).unwrap().cost))
    });
    g.bench_function("dp_80_stages_401_grid", |b| {
        b.iter(|| black_box(DynamicProgramming::default().solve(&climb).unwrap().cost))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
