//! `hevmpc sweep`: a grid of scenario runs, resumable and shardable; `--merge` joins the shards.

use crate::args::SweepArgs;
use crate::controllers::ControllerKind;
use crate::settings;
use crate::sweep;

pub fn run(a: &SweepArgs) -> anyhow::Result<()> {
    if a.merge {
        let n = sweep::merge(&a.out)?;
        println!(
            "merged {n} cells into {}",
            a.out.join("results.csv").display()
        );
        return Ok(());
    }
    settings::set_threads(a.threads)?;
    let grid = match &a.grid {
        Some(p) => sweep::Grid::load(p)?,
        None => sweep::Grid::table14(a.controller.name()),
    };
    ControllerKind::parse(&grid.controller)?;
    let shard = sweep::parse_shard(&a.shard)?;
    let (vehicle, rb) = settings::model(&a.model)?;
    let (done, skipped) = sweep::run(&grid, &vehicle, &rb, &a.out, shard, a.max_cells, !a.quiet)?;
    println!(
        "shard {}/{}: {done} cells run, {skipped} already finished; results in {}",
        shard.0,
        shard.1,
        sweep::shard_file(&a.out, shard.0, shard.1).display()
    );
    Ok(())
}
