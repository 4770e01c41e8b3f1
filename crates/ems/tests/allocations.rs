//! Replans in steady state allocate nothing: a counting global allocator measures every replan
//! after warm-up, with the decision handed back as the closed loop does
//! ([`Controller::recycle`]). The problem's segments and preparation, the colony's working
//! buffers and answer, and the plan returned are all reused buffers. Documented in
//! docs/performance.md; `hevmpc bench` reports the same count for a whole drive.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::{Controller, ReplanSnapshot};
use hev_model::Vehicle;

/// Counts the allocations of the thread that makes them: the replan runs on the one thread of
/// its pool, and nothing another thread does (the test harness) can blur the count.
struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

fn count(bytes: usize) {
    ALLOCS.with(|a| a.set(a.get() + 1));
    BYTES.with(|b| b.set(b.get() + bytes as u64));
}

fn counted() -> (u64, u64) {
    (ALLOCS.with(Cell::get), BYTES.with(Cell::get))
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count(n);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_replans_allocate_nothing() {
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
            let d = abc.decide(&obs); // warm-up: buffers sized
            abc.recycle(d);
        }
        let mut counts = Vec::new();
        let mut bytes = Vec::new();
        for _ in 0..10 {
            let (a0, b0) = counted();
            let d = abc.decide(&obs);
            assert!(d.evaluations > 1000, "the replan did real work");
            assert_eq!(d.plan.len(), 160, "the plan covers the horizon");
            abc.recycle(d);
            let (a1, b1) = counted();
            counts.push(a1 - a0);
            bytes.push(b1 - b0);
        }
        println!("allocations per replan: {counts:?}, bytes: {bytes:?}");
        assert!(
            counts.iter().all(|&c| c == 0),
            "{counts:?} ({bytes:?} bytes)"
        );
    });
}
