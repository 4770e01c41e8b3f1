//! `hevmpc sweep`: a grid or a folder of routes, resumable and shardable; `--merge` joins the
//! parts.

use anyhow::bail;

use crate::args::{AbcArgs, RunArgs, SweepArgs};
use crate::controllers::ControllerKind;
use crate::route_files::{self, Import};
use crate::settings::{self, Setup};
use crate::sweep::{self, fleet, grid};

pub fn run(a: &SweepArgs) -> anyhow::Result<()> {
    if a.merge {
        let m = sweep::merge(&a.out)?;
        println!(
            "merged {} cells into {}",
            m.rows,
            a.out.join("results.csv").display()
        );
        if !m.savings.is_empty() {
            print!("{}", m.savings);
            println!(
                "savings in {} (plots: savings.svg, savings.png)",
                a.out.join("savings.csv").display()
            );
        }
        return Ok(());
    }
    let shard = sweep::parse_shard(&a.shard)?;
    let (done, skipped) = if a.routes.is_empty() {
        run_grid(a, shard)?
    } else {
        run_routes(a, shard)?
    };
    println!(
        "shard {}/{}: {done} cells run, {skipped} already finished; results in {}",
        shard.0,
        shard.1,
        sweep::shard_file(&a.out, shard.0, shard.1).display()
    );
    Ok(())
}

fn run_grid(a: &SweepArgs, shard: (usize, usize)) -> anyhow::Result<(usize, usize)> {
    settings::set_threads(a.threads)?;
    let controller = match a.controller.as_slice() {
        [one] => *one,
        _ => bail!("--controller: a grid sweep runs one controller; a list works with --routes"),
    };
    let g = match &a.grid {
        Some(p) => grid::Grid::load(p)?,
        None => grid::Grid::table14(controller.name(), a.seed),
    };
    ControllerKind::parse(&g.controller)?;
    let (vehicle, rb) = settings::model(&a.model)?;
    grid::run(&g, &vehicle, &rb, &a.out, shard, a.max_cells, !a.quiet)
}

fn run_routes(a: &SweepArgs, shard: (usize, usize)) -> anyhow::Result<(usize, usize)> {
    let setup = Setup::from_args(&RunArgs {
        model: a.model.clone(),
        soc_init: a.soc_init.unwrap_or(60.0),
        soc_min: a.soc_min,
        soc_max: a.soc_max,
        abc: AbcArgs {
            seed: a.seed,
            replan_budget: a.replan_budget,
            cold_dp_seed: None,
            no_load_aware: false,
        },
        threads: a.threads,
        recover: a.recover,
        deadline_ms: Some(settings::BATCH_DEADLINE_MS),
        substeps: 1,
        dp_grid: a.dp_grid,
        dp_gear: a.dp_gear,
        dp_refine: a.dp_refine,
        dp_memory_mb: a.dp_memory_mb,
    })?;
    let import = Import {
        segment_length_m: a.segment_length,
        columns: a
            .columns
            .as_deref()
            .map(ehorizon::import::CycleColumns::parse)
            .transpose()?,
        cruise: a.cruise.clone(),
        recover: a.recover,
    };
    let files = route_files::collect(&a.routes)?;
    let fleet = fleet::Fleet::new(&files, &a.controller, fleet::fingerprint(&setup, &import))?;
    fleet::run(
        &fleet,
        &setup,
        &import,
        &a.out,
        shard,
        a.max_cells,
        !a.quiet,
    )
}
