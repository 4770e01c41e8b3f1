//! `hevmpc sweep`: many runs, resumable and shardable. A grid of scenarios × speed profiles × SoC
//! settings (default: thesis Table 14) or a folder of route files × controllers, run in parallel
//! with a progress bar. `--shard K/N` runs every N-th cell (so a batch scheduler can spread a
//! sweep); `--merge` joins the parts' results into `results.csv` and `results.json`.

pub mod fleet;
pub mod grid;
mod savings;
pub mod shards;

use std::path::Path;

pub use shards::{parse_shard, shard_file};

/// What a merge made.
pub struct Merged {
    pub rows: usize,
    /// The savings table of a route sweep with rule-based in it (else empty).
    pub savings: String,
}

/// Joins the parts' results in `dir` (see [`shards::merge_rows`]).
pub fn merge(dir: &Path) -> anyhow::Result<Merged> {
    let plan = shards::read_plan(dir)?;
    match plan.kind {
        shards::SweepKind::Grid => {
            let rows = shards::merge_rows::<grid::CellResult>(dir, &plan)?;
            shards::write_results(dir, &rows)?;
            Ok(Merged {
                rows: rows.len(),
                savings: String::new(),
            })
        }
        shards::SweepKind::Routes => {
            let (rows, savings) = fleet::merge(dir, &plan)?;
            Ok(Merged { rows, savings })
        }
    }
}
