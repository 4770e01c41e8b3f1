//! The grid sweep: scenarios × speed profiles × SoC settings (default: thesis Table 14), one
//! controller.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::{run_closed_loop, LoopConfig};
use hev_model::Vehicle;
use serde::{Deserialize, Serialize};

use super::shards::{self, fnv1a, Plan, Row, SweepKind};

/// One scenario's axes.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioAxes {
    pub name: String,
    pub v_entry_kmh: Vec<f64>,
    pub v_max_kmh: Vec<f64>,
    pub v_min_kmh: f64,
    pub soc_init_pct: Vec<f64>,
    /// SoC_min = SoC_init − this, %.
    pub soc_min_below_init_pct: f64,
    #[serde(default = "default_section")]
    pub section_length_m: f64,
}

fn default_section() -> f64 {
    2000.0
}

/// A sweep grid (TOML).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub controller: String,
    #[serde(default)]
    pub seed: u64,
    pub scenario: Vec<ScenarioAxes>,
}

impl Grid {
    /// Thesis Table 14, with SoC_min as in the thesis' result figures (Figs. 31–34): 20 %-points
    /// below SoC_init on hill and ascent, equal to it on valley and descent. 72 cells.
    pub fn table14(controller: &str, seed: u64) -> Self {
        let axes = |name: &str, socs: [f64; 3], below: f64| ScenarioAxes {
            name: name.into(),
            v_entry_kmh: vec![70.0, 80.0, 90.0],
            v_max_kmh: vec![90.0, 100.0],
            v_min_kmh: 50.0,
            soc_init_pct: socs.to_vec(),
            soc_min_below_init_pct: below,
            section_length_m: 2000.0,
        };
        Grid {
            controller: controller.into(),
            seed,
            scenario: vec![
                axes("hill", [60.0, 70.0, 80.0], 20.0),
                axes("valley", [40.0, 50.0, 60.0], 0.0),
                axes("ascent", [40.0, 50.0, 60.0], 20.0),
                axes("descent", [40.0, 50.0, 60.0], 0.0),
            ],
        }
    }

    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let g: Grid = toml::from_str(&text)
            .with_context(|| format!("{}: not a valid sweep grid", path.display()))?;
        for s in &g.scenario {
            if Scenario::parse(&s.name).is_none() {
                bail!(
                    "{}: scenario `{}` is not hill, valley, ascent or descent",
                    path.display(),
                    s.name
                );
            }
        }
        Ok(g)
    }

    pub fn cells(&self) -> Vec<Cell> {
        let mut out = Vec::new();
        for s in &self.scenario {
            for &ve in &s.v_entry_kmh {
                for &vm in &s.v_max_kmh {
                    for &soc in &s.soc_init_pct {
                        out.push(Cell {
                            scenario: s.name.clone(),
                            v_entry_kmh: ve,
                            v_max_kmh: vm,
                            v_min_kmh: s.v_min_kmh,
                            soc_init_pct: soc,
                            soc_min_pct: soc - s.soc_min_below_init_pct,
                            section_length_m: s.section_length_m,
                        });
                    }
                }
            }
        }
        out.sort_by_key(Cell::key);
        out
    }
}

/// One grid cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub scenario: String,
    pub v_entry_kmh: f64,
    pub v_max_kmh: f64,
    pub v_min_kmh: f64,
    pub soc_init_pct: f64,
    pub soc_min_pct: f64,
    pub section_length_m: f64,
}

impl Cell {
    pub fn key(&self) -> String {
        format!(
            "{}_ve{}_vmax{}_vmin{}_soc{}_min{}_sec{}",
            self.scenario,
            self.v_entry_kmh,
            self.v_max_kmh,
            self.v_min_kmh,
            self.soc_init_pct,
            self.soc_min_pct,
            self.section_length_m
        )
    }
}

/// One finished cell.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    pub key: String,
    pub scenario: String,
    pub v_entry_kmh: f64,
    pub v_max_kmh: f64,
    pub soc_init_pct: f64,
    pub soc_min_pct: f64,
    pub controller: String,
    pub fuel_g: f64,
    pub soc_end_pct: f64,
    pub fuel_corrected_g: f64,
    pub duration_s: f64,
    pub latency_p99_ms: f64,
    pub deadline_misses: usize,
}

fn run_cell(
    vehicle: &Vehicle,
    rb: &ems::rule_based::RuleBasedParams,
    controller: &str,
    seed: u64,
    c: &Cell,
) -> anyhow::Result<CellResult> {
    let scenario =
        Scenario::parse(&c.scenario).with_context(|| format!("unknown scenario {}", c.scenario))?;
    let v = vehicle.with_soc_window(c.soc_min_pct / 100.0, vehicle.battery().soc_max)?;
    let route = scenario.route(&ScenarioParams {
        section_length_m: c.section_length_m,
        ..Default::default()
    })?;
    let speed = SpeedPlan::cruise(
        &route,
        &CruiseParams::from_kmh(c.v_entry_kmh, c.v_entry_kmh, c.v_min_kmh, c.v_max_kmh)?,
    )?;
    let cfg = LoopConfig {
        soc_init: c.soc_init_pct / 100.0,
        ..Default::default()
    };
    let mut built = crate::controllers::build(
        crate::controllers::ControllerKind::parse(controller)?,
        &v,
        &route,
        &speed,
        &cfg,
        seed,
        rb,
        &ems::receding_abc::RecedingAbcConfig {
            deadline_s: Some(crate::settings::BATCH_DEADLINE_MS / 1000.0),
            ..Default::default()
        },
        crate::settings::DpSettings::default(),
    )?;
    let s = run_closed_loop(&v, &route, &speed, built.controller.as_mut(), &cfg)?.summary;
    Ok(CellResult {
        key: c.key(),
        scenario: c.scenario.clone(),
        v_entry_kmh: c.v_entry_kmh,
        v_max_kmh: c.v_max_kmh,
        soc_init_pct: c.soc_init_pct,
        soc_min_pct: c.soc_min_pct,
        controller: controller.into(),
        fuel_g: s.fuel_g,
        soc_end_pct: s.soc_end * 100.0,
        fuel_corrected_g: s.fuel_corrected_g,
        duration_s: s.duration_s,
        latency_p99_ms: s.latency_ms.p99,
        deadline_misses: s.deadline_misses,
    })
}

impl Row for CellResult {
    fn key(&self) -> &str {
        &self.key
    }
    fn set_key(&mut self, key: String) {
        self.key = key;
    }
    fn untimed(&self) -> Self {
        CellResult {
            latency_p99_ms: 0.0,
            ..self.clone()
        }
    }
    fn fuel_g(&self) -> f64 {
        self.fuel_g
    }
}

/// What a cell's result depends on besides the cell: controller, seed, the vehicle (all its
/// parameters and map values, not its path), the rule-based tuning and the program version. A
/// result is reused only under the same fingerprint.
pub fn fingerprint(
    vehicle: &Vehicle,
    rb: &ems::rule_based::RuleBasedParams,
    controller: &str,
    seed: u64,
) -> String {
    let v = vehicle.clone().with_source(PathBuf::new());
    fnv1a(&[
        controller.as_bytes(),
        seed.to_string().as_bytes(),
        format!("{v:?}").as_bytes(),
        format!("{rb:?}").as_bytes(),
        env!("CARGO_PKG_VERSION").as_bytes(),
    ])
}

/// Runs this part's unfinished cells (at most `max_cells` of them); returns (done now, skipped).
/// A cell counts as finished only if its result was made with the same configuration.
pub fn run(
    grid: &Grid,
    vehicle: &Vehicle,
    rb: &ems::rule_based::RuleBasedParams,
    dir: &Path,
    shard: (usize, usize),
    max_cells: Option<usize>,
    progress: bool,
) -> anyhow::Result<(usize, usize)> {
    let cells = grid.cells();
    let plan = Plan::new(
        SweepKind::Grid,
        fingerprint(vehicle, rb, &grid.controller, grid.seed),
        cells.iter().map(Cell::key).collect(),
    )?;
    let p = shards::pending::<CellResult>(dir, &plan, shard, max_cells)?;
    shards::execute(dir, &plan, shard, &p.todo, progress, |i| {
        run_cell(vehicle, rb, &grid.controller, grid.seed, &cells[i])
    })?;
    Ok((p.todo.len(), p.skipped))
}
