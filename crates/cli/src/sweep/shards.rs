//! What both kinds of sweep share: the plan (every cell of the sweep, written into the output
//! folder by every part), the shard's results file (one CSV line per finished cell, appended and
//! flushed at once, so a killed part keeps what it finished and a rerun skips it), and the merge,
//! which refuses missing, duplicate and conflicting results.

use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context};
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use recording::atomic::write_text;

/// One finished cell as a results file holds it.
pub trait Row: Serialize + DeserializeOwned + Default + Clone + PartialEq + Send {
    /// The cell's key and the configuration fingerprint, `<cell>_cfg<config>`.
    fn key(&self) -> &str;
    fn set_key(&mut self, key: String);
    /// This row with its timing fields cleared: two runs of one cell agree on the rest.
    fn untimed(&self) -> Self;
    /// Fuel, g (named in conflict messages).
    fn fuel_g(&self) -> f64;
}

/// Which kind of sweep a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepKind {
    /// Scenario × speed × SoC grid.
    Grid,
    /// Route files × controllers.
    Routes,
}

/// Every cell of a sweep, whichever part runs it: part K of N runs the cells at the indices `i`
/// with `i % N == K − 1`. Every part writes the same plan, so a merge knows what is missing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub kind: SweepKind,
    /// Fingerprint of what every result depends on besides its cell.
    pub config: String,
    /// Cell keys, sorted.
    pub cells: Vec<String>,
}

impl Plan {
    pub fn new(kind: SweepKind, config: String, mut cells: Vec<String>) -> anyhow::Result<Plan> {
        cells.sort();
        if let Some(w) = cells.windows(2).find(|w| w[0] == w[1]) {
            bail!("two cells of the sweep have the key {}", w[0]);
        }
        Ok(Plan {
            kind,
            config,
            cells,
        })
    }

    /// The indices of the cells part `k` of `n` runs.
    pub fn shard(&self, (k, n): (usize, usize)) -> Vec<usize> {
        (0..self.cells.len()).filter(|i| i % n == k - 1).collect()
    }

    /// The key a cell's result is stored under.
    pub fn result_key(&self, cell: usize) -> String {
        format!("{}_cfg{}", self.cells[cell], self.config)
    }
}

fn plan_file(dir: &Path, config: &str) -> PathBuf {
    dir.join(format!("plan-{config}.json"))
}

fn load_plan(path: &Path) -> anyhow::Result<Plan> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a sweep plan", path.display()))
}

/// The files in `dir` with their names, in name order.
fn files_in(dir: &Path) -> anyhow::Result<Vec<(PathBuf, String)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let p = e?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        out.push((p, name));
    }
    out.sort();
    Ok(out)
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

/// `(K, N)` of a file named `results.shard-K-of-N.csv`.
fn shard_of_file(name: &str) -> Option<(usize, usize)> {
    let mid = name.strip_prefix("results.shard-")?.strip_suffix(".csv")?;
    let (k, n) = mid.split_once("-of-")?;
    Some((k.parse().ok()?, n.parse().ok()?))
}

/// The header line of a results file (the fields of `R`).
pub fn header<R: Row>() -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(R::default())
        .expect("a result serialises to CSV");
    let text = String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8");
    text.lines().next().unwrap_or_default().to_string()
}

/// One result as a CSV line (no newline).
pub fn to_line<R: Row>(r: &R) -> String {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.serialize(r).expect("a result serialises to CSV");
    let text = String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8");
    text.trim_end().to_string()
}

/// Finished cells in a results file; a torn last line (interrupted write) is ignored.
pub fn read_results<R: Row>(path: &Path) -> anyhow::Result<Vec<R>> {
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

/// This part's unfinished cells.
pub struct Pending {
    /// Indices into the plan's cells, at most `--max-cells` of them.
    pub todo: Vec<usize>,
    /// This part's cells already finished.
    pub skipped: usize,
}

/// Records the plan in `dir` (refusing a folder that holds another sweep under the same
/// configuration) and finds what part `shard` still has to run.
pub fn pending<R: Row>(
    dir: &Path,
    plan: &Plan,
    shard: (usize, usize),
    max_cells: Option<usize>,
) -> anyhow::Result<Pending> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let pf = plan_file(dir, &plan.config);
    if pf.exists() {
        let old: Plan = serde_json::from_str(
            &std::fs::read_to_string(&pf)
                .with_context(|| format!("{}: cannot read", pf.display()))?,
        )
        .with_context(|| format!("{}: not a sweep plan", pf.display()))?;
        if old != *plan {
            let a: BTreeSet<&String> = old.cells.iter().collect();
            let b: BTreeSet<&String> = plan.cells.iter().collect();
            let only_old = a.difference(&b).next();
            let only_new = b.difference(&a).next();
            bail!(
                "{}: this folder holds another sweep under the same configuration ({} cells, this one {}; {}); run into a fresh --out",
                pf.display(),
                old.cells.len(),
                plan.cells.len(),
                match (only_old, only_new) {
                    (Some(o), _) => format!("e.g. {o} is only in the folder's"),
                    (None, Some(n)) => format!("e.g. {n} is only in this one"),
                    (None, None) => "another kind of sweep".to_string(),
                }
            );
        }
    } else {
        write_text(&pf, &serde_json::to_string_pretty(plan)?)?;
    }
    let file = shard_file(dir, shard.0, shard.1);
    let done: HashSet<String> = read_results::<R>(&file)?
        .into_iter()
        .map(|r| r.key().to_string())
        .collect();
    let mine = plan.shard(shard);
    let skipped = mine
        .iter()
        .filter(|&&i| done.contains(&plan.result_key(i)))
        .count();
    let mut todo: Vec<usize> = mine
        .into_iter()
        .filter(|&i| !done.contains(&plan.result_key(i)))
        .collect();
    if let Some(m) = max_cells {
        todo.truncate(m);
    }
    Ok(Pending { todo, skipped })
}

/// Runs the cells `todo` in parallel, appending each result to the shard's file as it finishes.
pub fn execute<R: Row>(
    dir: &Path,
    plan: &Plan,
    shard: (usize, usize),
    todo: &[usize],
    progress: bool,
    run: impl Fn(usize) -> anyhow::Result<R> + Sync,
) -> anyhow::Result<()> {
    let file = shard_file(dir, shard.0, shard.1);
    let fresh = std::fs::metadata(&file)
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
        writeln!(f, "{}", header::<R>())?;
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
    todo.par_iter().try_for_each(|&i| -> anyhow::Result<()> {
        let mut r = run(i).with_context(|| format!("cell {}", plan.cells[i]))?;
        r.set_key(plan.result_key(i));
        let mut f = out
            .lock()
            .map_err(|_| anyhow::anyhow!("results file lock poisoned"))?;
        writeln!(f, "{}", to_line(&r))?;
        f.flush()?;
        bar.inc(1);
        bar.set_message(plan.cells[i].clone());
        Ok(())
    })?;
    bar.finish_and_clear();
    Ok(())
}

/// The one plan in `dir`: none means not a sweep folder, two mean two configurations.
pub fn read_plan(dir: &Path) -> anyhow::Result<Plan> {
    let plans: Vec<PathBuf> = files_in(dir)?
        .into_iter()
        .filter(|(_, name)| name.starts_with("plan-") && name.ends_with(".json"))
        .map(|(p, _)| p)
        .collect();
    match plans.as_slice() {
        [] => bail!(
            "{}: no plan-*.json: not a sweep folder (or one written before hevmpc 0.2); run the sweep into it first",
            dir.display()
        ),
        [one] => load_plan(one),
        [a, b, ..] => bail!(
            "{}: results of two configurations ({} and {}): a sweep folder holds one configuration (controller, seed, vehicle, tuning, SoC, version); rerun into a fresh --out",
            dir.display(),
            a.display(),
            b.display()
        ),
    }
}

/// Every planned cell's result, sorted by key, from the shard files in `dir`. Refuses a result
/// of another configuration, a cell in two shard files (shards of two splits), two different
/// results of one cell, and planned cells without a result (naming the parts to rerun).
pub fn merge_rows<R: Row>(dir: &Path, plan: &Plan) -> anyhow::Result<Vec<R>> {
    let files: Vec<(PathBuf, (usize, usize))> = files_in(dir)?
        .into_iter()
        .filter_map(|(p, name)| shard_of_file(&name).map(|kn| (p, kn)))
        .collect();
    if files.is_empty() {
        bail!("{}: no results.shard-*.csv files to merge", dir.display());
    }
    let mut rows: BTreeMap<String, (R, PathBuf)> = BTreeMap::new();
    for (p, _) in &files {
        for r in read_results::<R>(p)? {
            let config = r.key().rsplit_once("_cfg").map_or("", |(_, c)| c);
            if config != plan.config {
                bail!(
                    "{}: results of two configurations ({} in {}, {} in the folder's plan): a sweep folder holds one configuration; rerun into a fresh --out",
                    dir.display(),
                    config,
                    p.display(),
                    plan.config
                );
            }
            match rows.get(r.key()) {
                Some((prev, origin)) if prev.untimed() != r.untimed() => bail!(
                    "{}: cell {} has conflicting results in {} and {} ({} g vs {} g)",
                    dir.display(),
                    r.key(),
                    origin.display(),
                    p.display(),
                    prev.fuel_g(),
                    r.fuel_g()
                ),
                Some((_, origin)) if origin != p => bail!(
                    "{}: cell {} is in both {} and {}: shards of two splits in one folder; keep one split's files",
                    dir.display(),
                    r.key(),
                    origin.display(),
                    p.display()
                ),
                // The same result twice in one file: one part run twice at once.
                Some(_) => {}
                None => {
                    rows.insert(r.key().to_string(), (r, p.clone()));
                }
            }
        }
    }
    let splits: BTreeSet<usize> = files.iter().map(|(_, (_, n))| *n).collect();
    if splits.len() > 1 {
        bail!(
            "{}: shard files of {} splits (of {}): a folder holds one split; keep one split's files",
            dir.display(),
            splits.len(),
            splits
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let n = splits.into_iter().next().unwrap_or(1);
    let planned: BTreeSet<String> = (0..plan.cells.len()).map(|i| plan.result_key(i)).collect();
    if let Some(extra) = rows.keys().find(|k| !planned.contains(*k)) {
        bail!("{}: cell {extra} is not in the sweep's plan", dir.display());
    }
    let mut missing: BTreeMap<usize, Vec<&str>> = BTreeMap::new();
    for i in 0..plan.cells.len() {
        if !rows.contains_key(&plan.result_key(i)) {
            missing.entry(i % n + 1).or_default().push(&plan.cells[i]);
        }
    }
    if !missing.is_empty() {
        let total: usize = missing.values().map(Vec::len).sum();
        let parts: Vec<String> = missing
            .iter()
            .map(|(k, cells)| {
                format!(
                    "part {k}/{n}: {} cell{} (e.g. {})",
                    cells.len(),
                    if cells.len() == 1 { "" } else { "s" },
                    cells[0]
                )
            })
            .collect();
        bail!(
            "{}: {total} of {} cells have no result: {}; rerun those parts (hevmpc sweep … --shard K/{n}) and merge again",
            dir.display(),
            plan.cells.len(),
            parts.join("; ")
        );
    }
    Ok(rows.into_values().map(|(r, _)| r).collect())
}

/// Writes `results.csv` and `results.json` (rows in key order).
pub fn write_results<R: Row>(dir: &Path, rows: &[R]) -> anyhow::Result<()> {
    let mut csv = format!("{}\n", header::<R>());
    for r in rows {
        csv += &to_line(r);
        csv.push('\n');
    }
    write_text(&dir.join("results.csv"), &csv)?;
    write_text(
        &dir.join("results.json"),
        &serde_json::to_string_pretty(rows)?,
    )?;
    Ok(())
}

/// A stable 64-bit FNV-1a digest of the parts, as 16 hex digits.
pub fn fnv1a(parts: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.iter().copied().chain(std::iter::once(0xff)) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::fleet::RouteResult;

    #[test]
    fn a_results_file_of_an_earlier_version_without_the_out_of_reach_column_still_reads() {
        let dir = std::env::temp_dir().join(format!("hevmpc-shards-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let r = RouteResult {
            key: "k".into(),
            route: "a.csv".into(),
            controller: "abc".into(),
            fuel_g: 12.5,
            balance_missed: true,
            balance_out_of_reach: true,
            ..Default::default()
        };
        let path = dir.join("results.csv");
        std::fs::write(
            &path,
            format!("{}\n{}\n", header::<RouteResult>(), to_line(&r)),
        )
        .unwrap();
        assert_eq!(read_results::<RouteResult>(&path).unwrap(), vec![r.clone()]);
        // The same row as an earlier version wrote it, without the column.
        let text = std::fs::read_to_string(&path).unwrap();
        let column = header::<RouteResult>()
            .split(',')
            .position(|h| h == "balance_out_of_reach")
            .unwrap();
        let without: Vec<String> = text
            .lines()
            .map(|l| {
                let mut cells: Vec<&str> = l.split(',').collect();
                cells.remove(column);
                cells.join(",")
            })
            .collect();
        std::fs::write(&path, without.join("\n") + "\n").unwrap();
        let old = read_results::<RouteResult>(&path).unwrap();
        assert_eq!(
            old,
            vec![RouteResult {
                balance_out_of_reach: false,
                ..r
            }]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
