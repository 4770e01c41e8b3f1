//! Settings resolved once from the flags: the vehicle (shipped or from a file), the rule-based
//! tuning, the SoC window, threads, deadlines. Flags are in % and ms; everything here is SI and
//! fractions.

use std::path::Path;

use anyhow::{bail, Context};
use ems::dp_tube::TubeRefinement;
use ems::gear_modes::DpGear;
use ems::hev_problem::DpGrid;
use ems::receding_abc::RecedingAbcConfig;
use ems::rule_based::RuleBasedParams;
use ems::LoopConfig;
use hev_model::Vehicle;

use crate::args::{AbcArgs, ModelArgs, RunArgs};

/// Most worker threads a command may ask for.
pub const MAX_THREADS: usize = 256;
/// Most plant sub-steps per segment.
pub const MAX_SUBSTEPS: usize = 100;
/// Replan deadline of batch runs (sweeps), ms: generous, so that the colony stops on its
/// budget, never on the clock, and a cell's figures do not depend on the machine's load or on
/// how the sweep is split across shards (as scripts/results.sh does with `--deadline-ms`).
pub const BATCH_DEADLINE_MS: f64 = 60_000.0;

/// `--NAME v` in % → a fraction, refused outside 0–100.
pub fn percent(name: &str, v: f64) -> anyhow::Result<f64> {
    if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
        bail!("--{name} {v}: SoC is given in %, 0 to 100");
    }
    Ok(v / 100.0)
}

/// `--replan-budget`: absent = the default budget, 0 = no cap.
pub fn replan_budget(flag: Option<u64>) -> Option<u64> {
    match flag {
        None => RecedingAbcConfig::default().warm_max_evaluations,
        Some(0) => None,
        b => b,
    }
}

/// Tube passes `--dp-refine` may ask for (each halves the tube: more than a few find nothing).
const DP_REFINE_PASSES: std::ops::RangeInclusive<usize> = 0..=8;

/// How the whole-route DP is solved: its grid (rh-dp takes the gear from it), the tube
/// passes that refine its plan, and the memory its value layers may take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DpSettings {
    pub grid: DpGrid,
    pub refine: TubeRefinement,
    /// Most bytes the value layers may take (`--dp-memory-mb`): beyond it DP checkpoints and
    /// recomputes (the same plan for more time), as little as the limit allows; within it every
    /// layer, unless checkpoints that spare a large table's fresh pages are faster.
    pub memory_limit_bytes: usize,
}

impl Default for DpSettings {
    fn default() -> Self {
        DpSettings {
            grid: DpGrid::soc(ems::dp_controller::DEFAULT_DP_GRID),
            refine: TubeRefinement::default(),
            memory_limit_bytes: abc_opt::DynamicProgramming::default().memory_limit_bytes,
        }
    }
}

impl DpSettings {
    /// The DP solver these settings ask for: one large solve in the process, so a layer's
    /// fresh pages are weighed ([`abc_opt::dp::FRESH_LAYER_STAGES`]) against the checkpoints'
    /// recomputation, within the limit.
    pub fn solver(&self) -> abc_opt::DynamicProgramming {
        abc_opt::DynamicProgramming {
            memory_limit_bytes: self.memory_limit_bytes,
            full_table_bytes: self.memory_limit_bytes,
            strides: abc_opt::dp::CheckpointStrides::Fastest,
            fresh_layer_stages: abc_opt::dp::FRESH_LAYER_STAGES,
        }
    }
}

/// `--dp-memory-mb` values: from 1 MB (a short route's checkpoints) to 1 TiB, or what the
/// target's address space can count in bytes (4 GiB − 1 MB on a 32-bit board).
const DP_MEMORY_MB: std::ops::RangeInclusive<usize> = 1..=if usize::BITS > 40 {
    1 << 20
} else {
    usize::MAX >> 20
};

/// The default of `--dp-memory-mb`, MB (the solver's default limit).
pub fn default_dp_memory_mb() -> usize {
    abc_opt::DynamicProgramming::default().memory_limit_bytes >> 20
}

/// SoC grid points a DP may be given (`--dp-grid`, `--cold-dp-seed`).
const DP_GRID_POINTS: std::ops::RangeInclusive<usize> = 2..=100_000;

/// `--cold-dp-seed`: absent = the default seed, 0 = none, else that many SoC points (the gear
/// nominal, as the default's).
pub fn cold_dp_seed(flag: Option<usize>) -> anyhow::Result<Option<DpGrid>> {
    Ok(match flag {
        None => RecedingAbcConfig::default().cold_dp_seed,
        Some(0) => None,
        Some(n) if DP_GRID_POINTS.contains(&n) => Some(DpGrid {
            soc_points: n,
            gear: DpGear::Nominal,
        }),
        Some(n) => bail!(
            "--cold-dp-seed {n}: must be 0 (no seed) or {} to {} points",
            DP_GRID_POINTS.start(),
            DP_GRID_POINTS.end()
        ),
    })
}

/// The receding-horizon ABC configured by `--seed`, `--replan-budget` and `--cold-dp-seed`.
pub fn abc_config(a: &AbcArgs, deadline_s: Option<f64>) -> anyhow::Result<RecedingAbcConfig> {
    let mut c = RecedingAbcConfig {
        deadline_s,
        warm_max_evaluations: replan_budget(a.replan_budget),
        cold_dp_seed: cold_dp_seed(a.cold_dp_seed)?,
        load_aware: !a.no_load_aware,
        ..Default::default()
    };
    c.abc.seed = a.seed;
    Ok(c)
}

/// `--threads N`: checked (1..=MAX_THREADS) and applied to the global pool, whose workers size
/// their split memo as they start (`ems::split_memo::reserve`: no replan allocates it).
pub fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    let pool = || rayon::ThreadPoolBuilder::new().start_handler(|_| ems::split_memo::reserve());
    match threads {
        Some(t) if t == 0 || t > MAX_THREADS => {
            bail!("--threads {t}: must be 1 to {MAX_THREADS}")
        }
        Some(t) => pool()
            .num_threads(t)
            .build_global()
            .context("cannot set --threads"),
        // The default size; a pool already built (a caller's own) is kept as it is.
        None => {
            let _ = pool().build_global();
            Ok(())
        }
    }
}

/// The vehicle of `--vehicle` (a shipped name or a TOML), the shipped real car without it.
pub fn vehicle(flag: Option<&Path>) -> anyhow::Result<Vehicle> {
    Ok(match flag {
        Some(p) => Vehicle::open(p)?,
        None => Vehicle::ioniq()?,
    })
}

/// The vehicle and the rule-based tuning of [`ModelArgs`].
pub fn model(a: &ModelArgs) -> anyhow::Result<(Vehicle, RuleBasedParams)> {
    Ok((
        vehicle(a.vehicle.as_deref())?,
        RuleBasedParams::load_or_default(a.rule_based.as_deref())?,
    ))
}

/// Everything a replay needs besides the route.
#[derive(Clone)]
pub struct Setup {
    pub vehicle: Vehicle,
    pub rule_based: RuleBasedParams,
    pub cfg: LoopConfig,
    /// Receding-horizon ABC settings from the flags (the seed is set per run).
    pub abc: RecedingAbcConfig,
    pub seed: u64,
    /// How the whole-route DP is solved (rh-dp takes its gear setting).
    pub dp: DpSettings,
}

impl Setup {
    pub fn from_args(a: &RunArgs) -> anyhow::Result<Setup> {
        if a.substeps == 0 || a.substeps > MAX_SUBSTEPS {
            bail!("--substeps {}: must be 1 to {MAX_SUBSTEPS}", a.substeps);
        }
        set_threads(a.threads)?;
        let (mut vehicle, rule_based) = model(&a.model)?;
        let soc_min = a
            .soc_min
            .map(|v| percent("soc-min", v))
            .transpose()?
            .unwrap_or(vehicle.battery().soc_min);
        let soc_max = a
            .soc_max
            .map(|v| percent("soc-max", v))
            .transpose()?
            .unwrap_or(vehicle.battery().soc_max);
        vehicle = vehicle.with_soc_window(soc_min, soc_max)?;
        let soc = percent("soc-init", a.soc_init)?;
        if soc < soc_min || soc > soc_max {
            bail!(
                "--soc-init {} % is outside the SoC window {:.0}–{:.0} %",
                a.soc_init,
                soc_min * 100.0,
                soc_max * 100.0
            );
        }
        if !DP_GRID_POINTS.contains(&a.dp_grid) {
            bail!(
                "--dp-grid {}: must be {} to {} points",
                a.dp_grid,
                DP_GRID_POINTS.start(),
                DP_GRID_POINTS.end()
            );
        }
        if !DP_REFINE_PASSES.contains(&a.dp_refine) {
            bail!(
                "--dp-refine {}: must be {} (none) to {} passes",
                a.dp_refine,
                DP_REFINE_PASSES.start(),
                DP_REFINE_PASSES.end()
            );
        }
        if !DP_MEMORY_MB.contains(&a.dp_memory_mb) {
            bail!(
                "--dp-memory-mb {}: must be {} to {} MB",
                a.dp_memory_mb,
                DP_MEMORY_MB.start(),
                DP_MEMORY_MB.end()
            );
        }
        let deadline_s = match a.deadline_ms {
            Some(d) if d.is_finite() && d > 0.0 => Some(d / 1000.0),
            Some(d) => bail!("--deadline-ms {d}: must be a positive number of milliseconds"),
            None => None,
        };
        Ok(Setup {
            vehicle,
            rule_based,
            abc: abc_config(&a.abc, deadline_s)?,
            seed: a.abc.seed,
            dp: DpSettings {
                grid: DpGrid {
                    soc_points: a.dp_grid,
                    gear: a.dp_gear.into(),
                },
                refine: TubeRefinement {
                    passes: a.dp_refine,
                    ..Default::default()
                },
                memory_limit_bytes: a.dp_memory_mb << 20,
            },
            cfg: LoopConfig {
                soc_init: soc,
                substeps: a.substeps,
                ..Default::default()
            },
        })
    }
}
