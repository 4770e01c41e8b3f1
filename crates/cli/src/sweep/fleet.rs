//! The route sweep: route files × controllers, one result per pair, each replayed as `hevmpc
//! route` + `hevmpc replay` would. The merge adds every row's saving over rule-based on the same
//! route and the distribution of the savings (`savings.*`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::savings;
use super::shards::{self, fnv1a, Plan, Row, SweepKind};
use crate::commands::replay_one;
use crate::controllers::ControllerKind;
use crate::route_files::Import;
use crate::settings::Setup;

/// One route file of the sweep.
#[derive(Debug, Clone)]
pub struct RouteFile {
    /// The file name: the route's name in the results (unique in a sweep).
    pub name: String,
    pub path: PathBuf,
    /// Digest of the file's bytes: a changed file is a new cell.
    pub digest: String,
}

impl RouteFile {
    pub fn open(path: &Path) -> anyhow::Result<RouteFile> {
        let bytes =
            std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .with_context(|| format!("{}: not a file name", path.display()))?;
        Ok(RouteFile {
            name,
            path: path.to_path_buf(),
            digest: fnv1a(&[&bytes])[..8].to_string(),
        })
    }
}

/// One cell: a route and a controller.
#[derive(Debug, Clone)]
pub struct FleetCell {
    pub route: usize,
    pub controller: ControllerKind,
}

/// The sweep: its routes and its cells, in the plan's (key) order.
pub struct Fleet {
    pub routes: Vec<RouteFile>,
    pub cells: Vec<FleetCell>,
    pub plan: Plan,
}

fn cell_key(r: &RouteFile, c: ControllerKind) -> String {
    format!("{}_{}_{}", r.name, c.name(), r.digest)
}

impl Fleet {
    /// Every route × controller; `config` is the fingerprint of the settings.
    pub fn new(
        files: &[PathBuf],
        controllers: &[ControllerKind],
        config: String,
    ) -> anyhow::Result<Fleet> {
        let routes: Vec<RouteFile> = files
            .par_iter()
            .map(|p| RouteFile::open(p))
            .collect::<anyhow::Result<_>>()?;
        let mut by_name: std::collections::BTreeMap<&str, &Path> = Default::default();
        for r in &routes {
            if let Some(other) = by_name.insert(&r.name, &r.path) {
                bail!(
                    "two routes are named {} ({} and {}): a route's file name is its name in the results; rename one",
                    r.name,
                    other.display(),
                    r.path.display()
                );
            }
        }
        let mut controllers = controllers.to_vec();
        controllers.dedup();
        let mut cells: Vec<(String, FleetCell)> = Vec::new();
        for (i, r) in routes.iter().enumerate() {
            for &c in &controllers {
                cells.push((
                    cell_key(r, c),
                    FleetCell {
                        route: i,
                        controller: c,
                    },
                ));
            }
        }
        cells.sort_by(|a, b| a.0.cmp(&b.0));
        let plan = Plan::new(
            SweepKind::Routes,
            config,
            cells.iter().map(|(k, _)| k.clone()).collect(),
        )?;
        Ok(Fleet {
            routes,
            cells: cells.into_iter().map(|(_, c)| c).collect(),
            plan,
        })
    }
}

/// What every route result depends on besides its route and controller.
pub fn fingerprint(s: &Setup, import: &Import) -> String {
    let v = s.vehicle.clone().with_source(PathBuf::new());
    let c = &import.cruise;
    fnv1a(&[
        b"routes",
        format!("{v:?}").as_bytes(),
        format!("{:?}", s.rule_based).as_bytes(),
        format!("{:?}", s.cfg).as_bytes(),
        format!("{:?}", s.abc).as_bytes(),
        // DP's grid and passes, not its memory limit (the same plan whatever the limit), in the
        // form fingerprints took before the limit was a setting: finished fleets stay finished.
        format!(
            "seed {} dp DpSettings {{ grid: {:?}, refine: {:?} }}",
            s.seed, s.dp.grid, s.dp.refine
        )
        .as_bytes(),
        format!(
            "segment {} columns {:?} cruise {} {} {} {:?} {} recover {}",
            import.segment_length_m,
            import.columns,
            c.v_entry,
            c.v_max,
            c.v_min,
            c.v_exit,
            c.no_coast,
            import.recover
        )
        .as_bytes(),
        env!("CARGO_PKG_VERSION").as_bytes(),
    ])
}

/// One finished route × controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RouteResult {
    pub key: String,
    /// The route file's name.
    pub route: String,
    pub controller: String,
    pub distance_m: f64,
    pub duration_s: f64,
    pub fuel_g: f64,
    pub fuel_l_per_100km: f64,
    /// Fuel with the battery's end-of-trip imbalance valued in fuel (ΔSoC = 0), g.
    pub fuel_corrected_g: f64,
    pub soc_start_pct: f64,
    pub soc_end_pct: f64,
    /// SoC at the end minus at the start, %-points.
    pub delta_soc_pp: f64,
    /// The trip ended outside the ±0.5 %-point charge-balance band.
    pub balance_missed: bool,
    /// It missed a band that no plan reaches: even full generation (or full boost) on every
    /// segment ends beyond it (`ems::charge_reach`; absent in results of earlier versions).
    #[serde(default)]
    pub balance_out_of_reach: bool,
    /// Corrected fuel saved over rule-based on the same route, % of rule-based's (filled by the
    /// merge when rule-based is in the sweep).
    pub saving_vs_rule_based_pct: Option<f64>,
    pub latency_p99_ms: f64,
    pub deadline_misses: usize,
    /// Wall time of the replay, s.
    pub wall_s: f64,
}

impl Row for RouteResult {
    fn key(&self) -> &str {
        &self.key
    }
    fn set_key(&mut self, key: String) {
        self.key = key;
    }
    fn untimed(&self) -> Self {
        RouteResult {
            latency_p99_ms: 0.0,
            deadline_misses: 0,
            wall_s: 0.0,
            ..self.clone()
        }
    }
    fn fuel_g(&self) -> f64 {
        self.fuel_g
    }
}

/// Runs this part's unfinished cells; every route it needs is imported first, so a bad file
/// stops the part before any cell runs. Returns (done now, skipped).
pub fn run(
    fleet: &Fleet,
    setup: &Setup,
    import: &Import,
    dir: &Path,
    shard: (usize, usize),
    max_cells: Option<usize>,
    progress: bool,
) -> anyhow::Result<(usize, usize)> {
    let p = shards::pending::<RouteResult>(dir, &fleet.plan, shard, max_cells)?;
    let mut needed: Vec<usize> = p.todo.iter().map(|&i| fleet.cells[i].route).collect();
    needed.sort_unstable();
    needed.dedup();
    let recordings: std::collections::HashMap<usize, recording::RouteRecording> = needed
        .par_iter()
        .map(|&r| {
            let (rec, note) = import.recording(&fleet.routes[r].path)?;
            if let Some(n) = note {
                eprintln!("warning: {n}");
            }
            Ok((r, rec))
        })
        .collect::<anyhow::Result<_>>()?;
    shards::execute(dir, &fleet.plan, shard, &p.todo, progress, |i| {
        let cell = &fleet.cells[i];
        let route = &fleet.routes[cell.route];
        let t = Instant::now();
        let (result, _) = replay_one(&recordings[&cell.route], setup, cell.controller)?;
        let s = result.summary;
        Ok(RouteResult {
            key: String::new(),
            route: route.name.clone(),
            controller: cell.controller.name().to_string(),
            distance_m: s.distance_m,
            duration_s: s.duration_s,
            fuel_g: s.fuel_g,
            fuel_l_per_100km: s.fuel_l_per_100km,
            fuel_corrected_g: s.fuel_corrected_g,
            soc_start_pct: s.soc_start * 100.0,
            soc_end_pct: s.soc_end * 100.0,
            delta_soc_pp: (s.soc_end - s.soc_start) * 100.0,
            balance_missed: s.delta_soc_flag,
            balance_out_of_reach: s.balance_out_of_reach(),
            saving_vs_rule_based_pct: None,
            latency_p99_ms: s.latency_ms.p99,
            deadline_misses: s.deadline_misses,
            wall_s: t.elapsed().as_secs_f64(),
        })
    })?;
    Ok((p.todo.len(), p.skipped))
}

/// Every row's saving over rule-based on its route (rows of routes without a rule-based result,
/// or with none of its fuel, get none).
pub fn fill_savings(rows: &mut [RouteResult]) {
    let base: std::collections::HashMap<String, f64> = rows
        .iter()
        .filter(|r| r.controller == ControllerKind::RuleBased.name())
        .map(|r| (r.route.clone(), r.fuel_corrected_g))
        .collect();
    for r in rows.iter_mut() {
        r.saving_vs_rule_based_pct = base
            .get(&r.route)
            .filter(|&&b| b > 0.0)
            .map(|&b| (b - r.fuel_corrected_g) / b * 100.0);
    }
}

/// Merges a route sweep: results with savings, then the savings' summary and plots. Returns
/// the number of rows and the summary table (empty without rule-based).
pub fn merge(dir: &Path, plan: &Plan) -> anyhow::Result<(usize, String)> {
    let mut rows = shards::merge_rows::<RouteResult>(dir, plan)?;
    fill_savings(&mut rows);
    shards::write_results(dir, &rows)?;
    let table = savings::write(dir, &rows)?;
    Ok((rows.len(), table))
}
