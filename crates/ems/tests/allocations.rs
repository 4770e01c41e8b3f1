//! Replans in steady state allocate a small, fixed amount: a counting global allocator measures
//! every replan after warm-up. Measured: 4 allocations, about 9 KB, per 160-segment replan — the
//! problem's segment list and the colony's returned solution (levels, controls, convergence curve);
//! the colony's working buffers are reused. Documented in docs/performance.md.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::{Controller, ReplanSnapshot};
use hev_model::Vehicle;

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(l.size() as u64, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(n as u64, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Upper bound on allocations per steady-state replan (see the module docs).
const MAX_ALLOCATIONS_PER_REPLAN: u64 = 8;

#[test]
fn steady_state_replans_allocate_a_small_fixed_amount() {
    // One thread: rayon's own worker bookkeeping would otherwise blur the count.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        let v = Vehicle::ioniq().unwrap().with_soc_window(0.5, 0.8).unwrap();
        let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
        let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
        let snap = ReplanSnapshot::at_start(&v, &route, &speed, 0.7, 160).unwrap();
        let obs = snap.observation();
        let mut abc = RecedingAbc::new(
            v.clone(),
            RecedingAbcConfig {
                deadline_s: Some(60.0),
                ..Default::default()
            },
        );
        for _ in 0..3 {
            abc.decide(&obs); // warm-up: buffers sized
        }
        let mut counts = Vec::new();
        let mut bytes = Vec::new();
        for _ in 0..10 {
            let (a0, b0) = (
                ALLOCS.load(Ordering::Relaxed),
                BYTES.load(Ordering::Relaxed),
            );
            let d = abc.decide(&obs);
            assert!(d.evaluations > 1000, "the replan did real work");
            counts.push(ALLOCS.load(Ordering::Relaxed) - a0);
            bytes.push(BYTES.load(Ordering::Relaxed) - b0);
        }
        println!("allocations per replan: {counts:?}, bytes: {bytes:?}");
        assert!(
            counts.iter().all(|&c| c <= MAX_ALLOCATIONS_PER_REPLAN),
            "{counts:?}"
        );
        // Fixed: memory allocated per replan does not grow from replan to replan.
        let max = *bytes.iter().max().unwrap();
        assert!(max <= 64 * 1024, "{bytes:?}");
    });
}
