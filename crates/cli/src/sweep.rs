//! `hevmpc sweep`: a grid of scenarios × speed profiles × SoC settings (default: thesis Table 14),
//! run in parallel with a progress bar. Each finished cell is appended (and flushed) to the shard's
//! results file at once, so an interrupted sweep keeps what it finished and a rerun skips it.
//! `--shard K/N` runs every N-th cell (so a batch scheduler can spread a sweep); `--merge` joins the
//! shards' results into `results.csv` and `results.json`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context};
use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};
use ems::{run_closed_loop, LoopConfig};
use hev_model::Vehicle;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use recording::atomic::write_text;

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
    pub fn table14(controller: &str) -> Self {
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
            seed: 1,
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

/// The header line of a results file (the fields of [`CellResult`]).
fn header() -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(CellResult::default())
        .expect("a result serialises to CSV");
    let text = String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8");
    text.lines().next().unwrap_or_default().to_string()
}

/// One result as a CSV line (no newline).
fn to_line(r: &CellResult) -> String {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.serialize(r).expect("a result serialises to CSV");
    let text = String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8");
    text.trim_end().to_string()
}

/// Finished cells in a results file; a torn last line (interrupted write) is ignored.
pub fn read_results(path: &Path) -> anyhow::Result<Vec<CellResult>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .from_reader(text.as_bytes());
    // A row that does not parse is a line torn by an interrupted write: that cell reruns.
    Ok(rdr.deserialize().filter_map(Result::ok).collect())
}

/// Parses `K/N` (1 ≤ K ≤ N).
pub fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let (k, n) = s
        .split_once('/')
        .with_context(|| format!("--shard {s}: expected K/N, e.g. 2/8"))?;
    let (k, n): (usize, usize) = (
        k.parse()
            .with_context(|| format!("--shard {s}: K is not a number"))?,
        n.parse()
            .with_context(|| format!("--shard {s}: N is not a number"))?,
    );
    if n == 0 || k == 0 || k > n {
        bail!("--shard {s}: need 1 ≤ K ≤ N");
    }
    Ok((k, n))
}

pub fn shard_file(dir: &Path, k: usize, n: usize) -> PathBuf {
    dir.join(format!("results.shard-{k}-of-{n}.csv"))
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
        &ems::receding_abc::RecedingAbcConfig::default(),
        ems::dp_controller::DEFAULT_DP_GRID,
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

/// A stable 64-bit FNV-1a digest of the parts, as 16 hex digits.
fn fnv1a(parts: &[&str]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain(std::iter::once(0xff)) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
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
        controller,
        &seed.to_string(),
        &format!("{v:?}"),
        &format!("{rb:?}"),
        env!("CARGO_PKG_VERSION"),
    ])
}

/// The key of a cell's result under a configuration fingerprint.
fn result_key(c: &Cell, config: &str) -> String {
    format!("{}_cfg{config}", c.key())
}

/// The cell part and the configuration part of a result key.
fn split_key(key: &str) -> (&str, &str) {
    key.rsplit_once("_cfg").unwrap_or((key, ""))
}

/// Runs this shard's unfinished cells (at most `max_cells` of them); returns (done now, skipped).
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
    let config = fingerprint(vehicle, rb, &grid.controller, grid.seed);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (k, n) = shard;
    let file = shard_file(dir, k, n);
    let done: std::collections::HashSet<String> =
        read_results(&file)?.into_iter().map(|r| r.key).collect();
    let mine: Vec<Cell> = grid
        .cells()
        .into_iter()
        .enumerate()
        .filter(|(i, _)| i % n == k - 1)
        .map(|(_, c)| c)
        .collect();
    let skipped = mine
        .iter()
        .filter(|c| done.contains(&result_key(c, &config)))
        .count();
    let mut todo: Vec<Cell> = mine
        .into_iter()
        .filter(|c| !done.contains(&result_key(c, &config)))
        .collect();
    if let Some(m) = max_cells {
        todo.truncate(m);
    }
    let fresh = !file.exists()
        || std::fs::metadata(&file)
            .map(|m| m.len() == 0)
            .unwrap_or(true);
    // A line torn by an interrupted write must be terminated, or the next row would be glued to it.
    let torn = !fresh
        && std::fs::read(&file)
            .map(|b| b.last() != Some(&b'\n'))
            .unwrap_or(false);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&file)
        .with_context(|| format!("cannot open {}", file.display()))?;
    if fresh {
        writeln!(f, "{}", header())?;
    } else if torn {
        writeln!(f)?;
    }
    let out = Mutex::new(f);
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    if progress {
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} cells, {elapsed} elapsed, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    todo.par_iter().try_for_each(|c| -> anyhow::Result<()> {
        let mut r = run_cell(vehicle, rb, &grid.controller, grid.seed, c)
            .with_context(|| format!("cell {}", c.key()))?;
        r.key = result_key(c, &config);
        let mut f = out
            .lock()
            .map_err(|_| anyhow::anyhow!("results file lock poisoned"))?;
        writeln!(f, "{}", to_line(&r))?;
        f.flush()?;
        bar.inc(1);
        bar.set_message(c.key());
        Ok(())
    })?;
    bar.finish_and_clear();
    Ok((todo.len(), skipped))
}

/// Joins every shard file in `dir` into results.csv and results.json (sorted by key, one row per
/// cell). Refuses a folder whose results come from more than one configuration, and duplicate
/// rows of one cell that disagree. Returns the number of cells.
pub fn merge(dir: &Path) -> anyhow::Result<usize> {
    let mut rows: BTreeMap<String, CellResult> = BTreeMap::new();
    let mut origin: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut configs: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut files = 0;
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let p = e?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        if name.starts_with("results.shard-") && name.ends_with(".csv") {
            files += 1;
            for r in read_results(&p)? {
                let config = split_key(&r.key).1.to_string();
                if let Some((other, first)) = configs.iter().find(|(c, _)| **c != config) {
                    bail!(
                        "{}: results of two configurations ({} in {}, {} in {}): a sweep folder holds one configuration (controller, seed, vehicle, tuning, version); rerun into a fresh --out",
                        dir.display(),
                        other,
                        first.display(),
                        config,
                        p.display()
                    );
                }
                configs.entry(config).or_insert_with(|| p.clone());
                if let Some(prev) = rows.get(&r.key) {
                    // Timing may differ between two runs of a cell; results may not.
                    let same = |a: &CellResult, b: &CellResult| {
                        CellResult {
                            latency_p99_ms: 0.0,
                            ..a.clone()
                        } == CellResult {
                            latency_p99_ms: 0.0,
                            ..b.clone()
                        }
                    };
                    if !same(prev, &r) {
                        bail!(
                            "{}: cell {} has conflicting results in {} and {} ({} g vs {} g)",
                            dir.display(),
                            split_key(&r.key).0,
                            origin[&r.key].display(),
                            p.display(),
                            prev.fuel_g,
                            r.fuel_g
                        );
                    }
                    continue;
                }
                origin.insert(r.key.clone(), p.clone());
                rows.insert(r.key.clone(), r);
            }
        }
    }
    if files == 0 {
        bail!("{}: no results.shard-*.csv files to merge", dir.display());
    }
    let mut csv = format!("{}\n", header());
    for r in rows.values() {
        csv += &to_line(r);
        csv.push('\n');
    }
    write_text(&dir.join("results.csv"), &csv)?;
    let all: Vec<&CellResult> = rows.values().collect();
    write_text(
        &dir.join("results.json"),
        &serde_json::to_string_pretty(&all)?,
    )?;
    Ok(rows.len())
}
