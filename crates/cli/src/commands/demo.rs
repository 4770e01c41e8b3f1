//! `hevmpc demo`: the main job on a shipped default — the hill route, receding-horizon ABC
//! against rule-based, with traces, summaries and plots. Built from the other commands' own
//! defaults (their flags as the parser fills them in).

use recording::atomic;

use super::{read_route, replay_into, trace_meta};
use crate::args::{parse_as, DemoArgs, RouteArgs, RunArgs};
use crate::controllers::ControllerKind;
use crate::settings::Setup;

pub fn run(a: &DemoArgs) -> anyhow::Result<()> {
    let route_path = a.out.join("hill.mcap");
    let route_path_text = route_path.to_string_lossy().to_string();
    let route: RouteArgs = parse_as(&["--scenario", "hill", "-o", &route_path_text]);
    super::route::run(&route)?;
    // Thesis Fig. 31: SoC 70 %, minimum 50 %.
    let seed = a.seed.to_string();
    let mut run: RunArgs = parse_as(&["--soc-init", "70", "--soc-min", "50", "--seed", &seed]);
    run.model = a.model.clone();
    let s = Setup::from_args(&run)?;
    let rec = read_route(&route_path, false)?;
    let mut rows = Vec::new();
    for kind in [ControllerKind::Abc, ControllerKind::RuleBased] {
        let name = kind.name();
        let trace = a.out.join(format!("hill-{name}.mcap"));
        let mut writer = recording::trace::TraceWriter::create(&trace, &rec)?;
        let (result, params) = replay_into(&rec, &s, kind, &mut writer)?;
        writer.finish(trace_meta(&s, &route_path, kind, &params))?;
        atomic::write_text(
            &a.out.join(format!("hill-{name}.json")),
            &serde_json::to_string_pretty(&result.summary)?,
        )?;
        println!("trace {}", trace.display());
        let svg = a.out.join(format!("hill-{name}.svg"));
        crate::plot::plot(&trace, &svg, &s.vehicle)?;
        println!("plot  {}", svg.display());
        rows.push(result.summary);
    }
    println!();
    print!("{}", ems::report::table(&rows));
    let saving = 1.0 - rows[0].fuel_corrected_g / rows[1].fuel_corrected_g;
    println!(
        "\nreceding-horizon ABC uses {:.1} % less fuel than rule-based (at ΔSoC = 0)",
        saving * 100.0
    );
    Ok(())
}
