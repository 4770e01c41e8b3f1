//! `hevmpc replay`: one controller on a recorded route.

use recording::atomic;

use super::{print_summary, read_route, replay_one, trace_meta};
use crate::args::ReplayArgs;
use crate::settings::Setup;

pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    let s = Setup::from_args(&a.run)?;
    let rec = read_route(&a.route, a.run.recover)?;
    let (result, params) = replay_one(&rec, &s, a.controller)?;
    print_summary(&result.summary);
    if let Some(o) = &a.output {
        recording::trace::write_trace(
            o,
            &rec,
            &result,
            trace_meta(&s, &a.route, a.controller, &params),
        )?;
        println!("trace             {}", o.display());
    }
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&result.summary)?)?;
    }
    Ok(())
}
