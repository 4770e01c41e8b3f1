//! `hevmpc compare`: every controller on one recorded route.

use recording::atomic;

use super::{read_route, replay_one};
use crate::args::CompareArgs;
use crate::controllers::ControllerKind;
use crate::settings::Setup;

pub fn run(a: &CompareArgs) -> anyhow::Result<()> {
    let s = Setup::from_args(&a.run)?;
    let rec = read_route(&a.route, a.run.recover)?;
    let mut rows = Vec::new();
    for kind in ControllerKind::ALL {
        rows.push(replay_one(&rec, &s, kind)?.0.summary);
    }
    print!("{}", ems::report::table(&rows));
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&rows)?)?;
    }
    if let Some(c) = &a.csv {
        atomic::write_text(c, &ems::report::csv(&rows))?;
    }
    Ok(())
}
