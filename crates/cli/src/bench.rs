//! `hevmpc bench [ROUTE.mcap]`: replays a route with the receding-horizon ABC and reports replan
//! latency against the deadline (percentiles), misses, evaluations and allocations per replan,
//! the plan's gap to the DP optimum of the same horizon (sampled every N replans: DP takes
//! ~0.5 s per 8 km horizon), peak memory, and the model step's time at the reference operating
//! points ([`crate::step_timing`]).

use abc_opt::{DynamicProgramming, Problem};
use ems::dp_controller::DEFAULT_DP_GRID;
use ems::hev_problem::{segments_into, DemandLattice, HevProblem, HorizonEnd};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::summary::percentile;
use ems::{run_closed_loop_into, Controller, Decision, LoopConfig, Observation};
use hev_model::Vehicle;
use serde::Serialize;

use recording::RouteRecording;

/// The gap probe's DP keeps a whole table only up to this size, checkpoints above (the same
/// plan; evenly spaced, the least memory), so that the bench's peak memory stays near the
/// loop's rather than the ≈ 600 MB of an 8 km whole table.
const PROBE_FULL_TABLE_BYTES: usize = 256 << 20;

/// Delegates to the ABC and, every `every` replans, solves the same horizon with DP.
struct Probe<'a> {
    inner: RecedingAbc,
    vehicle: &'a Vehicle,
    every: usize,
    gaps: Vec<f64>,
    gap_segments: Vec<usize>,
    applied: Option<usize>,
    /// Allocations and bytes of each replan (the colony's decide alone, not the DP probe).
    allocations: Vec<(u64, u64)>,
}

impl Controller for Probe<'_> {
    fn name(&self) -> &str {
        "abc"
    }
    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let lattice_cfg = DemandLattice::default();
        let initial_level = self.applied;
        let before = crate::alloc_count::counted();
        let d = self.inner.decide(obs);
        let after = crate::alloc_count::counted();
        self.allocations
            .push((after.0 - before.0, after.1 - before.1));
        self.applied = Some(lattice_cfg.lattice().level_of(d.demand));
        if obs.segment.is_multiple_of(self.every) && !d.deadline_missed && !d.plan.is_empty() {
            let grades: Vec<f64> = obs
                .horizon
                .iter()
                .take(d.plan.len())
                .map_while(|g| *g)
                .collect();
            let n = grades.len();
            let mut segs = Vec::with_capacity(n);
            segments_into(
                &grades,
                &obs.targets_mps[..n],
                obs.dwell_s,
                obs.segment_length_m,
                obs.max_speed_mps,
                obs.coast,
                &mut segs,
            );
            let mut lattice = lattice_cfg.lattice();
            lattice.initial_level = initial_level;
            let p = HevProblem::new(self.vehicle, segs, obs.state, obs.soc_target, lattice)
                .with_horizon_end(HorizonEnd::of(obs, n))
                .with_dp_grid(DEFAULT_DP_GRID)
                .with_prepared(Default::default());
            let probe = DynamicProgramming {
                full_table_bytes: PROBE_FULL_TABLE_BYTES,
                strides: abc_opt::dp::CheckpointStrides::Even,
                ..Default::default()
            };
            if let Ok(dp) = probe.solve(&p) {
                let offset = p.terminal_offset_g();
                let (a, b) = (d.plan_cost_g - offset, dp.cost - offset);
                // A horizon that burns no fuel (the real car coasting down with its engine
                // stopped) has no relative gap.
                if b > 0.0 && p.stages() > 0 {
                    self.gaps.push((a / b - 1.0) * 100.0);
                    self.gap_segments.push(obs.segment);
                }
            }
        }
        d
    }

    fn recycle(&mut self, decision: Decision) {
        self.inner.recycle(decision);
    }
}

/// Replan latency percentiles, ms.
#[derive(Serialize)]
pub struct LatencyPercentiles {
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

/// Allocations of the replans after the first [`WARM_UP_REPLANS`] (buffers sized by then).
#[derive(Serialize)]
pub struct AllocationCount {
    pub replans: usize,
    pub mean: f64,
    pub max: u64,
    pub bytes_mean: f64,
}

/// Replans whose allocations are not counted: the first ones size the buffers.
pub const WARM_UP_REPLANS: usize = 3;

#[derive(Serialize)]
pub struct BenchReport {
    pub route: String,
    pub replans: usize,
    pub deadline_ms: f64,
    pub latency_ms: ems::summary::Latency,
    pub latency_percentiles_ms: LatencyPercentiles,
    pub deadline_misses: usize,
    pub evaluations_per_replan: f64,
    pub dp_gap_percent_mean: f64,
    pub dp_gap_percent_max: f64,
    pub dp_gap_samples: usize,
    /// Each sample: the replan's segment and its plan's gap to DP, %.
    pub dp_gaps: Vec<(usize, f64)>,
    /// Allocations per steady-state replan (counted in process).
    pub allocations_per_replan: AllocationCount,
    pub peak_memory_mb: f64,
    pub threads: usize,
    /// Warm replans run on one thread because other processes took the cores
    /// (`ems::spare_cores`; 0 with `--no-load-aware`).
    pub serial_replans: u64,
    /// Median ns per model step at each reference operating point (one thread).
    pub step_ns: Vec<crate::step_timing::StepTime>,
}

/// Peak resident memory of this process, MB (Linux VmHWM; 0 where unavailable).
fn peak_memory_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb / 1024.0)
}

pub fn run(
    rec: &RouteRecording,
    route_name: &str,
    vehicle: &Vehicle,
    cfg: &LoopConfig,
    abc: &RecedingAbcConfig,
    seed: u64,
    every: usize,
) -> BenchReport {
    let mut c = *abc;
    c.abc.seed = seed;
    let mut probe = Probe {
        inner: RecedingAbc::new(vehicle.clone(), c),
        vehicle,
        every: every.max(1),
        gaps: Vec::new(),
        gap_segments: Vec::new(),
        applied: None,
        allocations: Vec::with_capacity(rec.route.segment_count()),
    };
    let mut source = |i: usize, _p: f64, _v: f64, out: &mut Vec<ehorizon::Message>| {
        out.extend_from_slice(&rec.messages[i])
    };
    crate::alloc_count::start();
    let r = ems::on_pool_worker(|| {
        run_closed_loop_into(
            vehicle,
            &rec.route,
            &rec.speed,
            &mut probe,
            cfg,
            &mut source,
            &mut ems::DiscardSegments,
        )
    });
    let s = r.summary;
    let n = probe.gaps.len().max(1) as f64;
    let mut lat: Vec<f64> = r.trace.iter().map(|t| t.solve_time_s * 1e3).collect();
    lat.sort_by(f64::total_cmp);
    let steady = probe.allocations.get(WARM_UP_REPLANS..).unwrap_or_default();
    let k = steady.len().max(1) as f64;
    BenchReport {
        route: route_name.to_string(),
        replans: r.trace.len(),
        deadline_ms: s.deadline_ms,
        latency_ms: s.latency_ms,
        latency_percentiles_ms: LatencyPercentiles {
            p50: percentile(&lat, 0.5),
            p90: percentile(&lat, 0.9),
            p99: percentile(&lat, 0.99),
            p999: percentile(&lat, 0.999),
            max: lat.last().copied().unwrap_or(0.0),
        },
        deadline_misses: s.deadline_misses,
        evaluations_per_replan: s.evaluations_per_replan,
        dp_gap_percent_mean: probe.gaps.iter().sum::<f64>() / n,
        dp_gap_percent_max: probe
            .gaps
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(0.0),
        dp_gap_samples: probe.gaps.len(),
        dp_gaps: probe
            .gap_segments
            .iter()
            .copied()
            .zip(probe.gaps.iter().copied())
            .collect(),
        allocations_per_replan: AllocationCount {
            replans: steady.len(),
            mean: steady.iter().map(|a| a.0 as f64).sum::<f64>() / k,
            max: steady.iter().map(|a| a.0).max().unwrap_or(0),
            bytes_mean: steady.iter().map(|a| a.1 as f64).sum::<f64>() / k,
        },
        peak_memory_mb: peak_memory_mb(),
        threads: rayon::current_num_threads(),
        serial_replans: probe.inner.serial_replans(),
        step_ns: crate::step_timing::measure(vehicle),
    }
}
