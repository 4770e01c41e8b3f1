//! `hevmpc bench`'s model-step timing: the median time per step at each reference operating
//! point (`hev_model::operating_points`), plain and prepared (the planners' path), measured in
//! process so that a board without criterion can check the step's target.

use std::hint::black_box;
use std::time::Instant;

use hev_model::operating_points::reference_points;
use hev_model::Vehicle;
use serde::Serialize;

/// Steps per timed batch, and batches per case (the median batch is reported).
const BATCH: u32 = 20_000;
const BATCHES: usize = 15;

/// Median ns per step of one operating point.
#[derive(Debug, Clone, Serialize)]
pub struct StepTime {
    pub case: String,
    pub ns: f64,
}

fn median_ns(mut step: impl FnMut()) -> f64 {
    for _ in 0..BATCH {
        step(); // warm-up: caches and branch predictors
    }
    let mut batches: Vec<f64> = (0..BATCHES)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..BATCH {
                step();
            }
            t0.elapsed().as_secs_f64() * 1e9 / f64::from(BATCH)
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    batches[BATCHES / 2]
}

/// Times every reference point, plain then prepared, on this thread.
pub fn measure(v: &Vehicle) -> Vec<StepTime> {
    let points = reference_points();
    let mut out = Vec::with_capacity(2 * points.len());
    for p in &points {
        let ns = median_ns(|| {
            black_box(v.step(
                black_box(&p.state),
                black_box(p.demand),
                black_box(&p.segment),
            ));
        });
        out.push(StepTime {
            case: p.name.to_string(),
            ns,
        });
    }
    for p in &points {
        let prep = v.prepare(p.state.speed_mps, &p.segment);
        let ns = median_ns(|| {
            black_box(v.step_prepared(black_box(&prep), black_box(&p.state), black_box(p.demand)));
        });
        out.push(StepTime {
            case: format!("prepared_{}", p.name),
            ns,
        });
    }
    out
}
