//! `hevmpc route`: a route recording from a scenario, a distance CSV, a drive cycle or a GPX track.

use anyhow::{bail, Context};
use ehorizon::{ProviderConfig, Scenario, ScenarioParams};
use recording::RouteRecording;

use crate::args::RouteArgs;

pub fn run(a: &RouteArgs) -> anyhow::Result<()> {
    if let Some(log) = &a.can_log {
        return super::route_can::run(a, log);
    }
    let l = a.segment_length;
    let route = match (&a.scenario, &a.csv, &a.cycle, &a.gpx) {
        (Some(s), None, None, None) => {
            let sc = Scenario::parse(s).with_context(|| {
                format!("--scenario {s}: choose hill, valley, ascent or descent")
            })?;
            sc.route(&ScenarioParams {
                section_length_m: a.section_length,
                grade: a.grade / 100.0,
                segment_length_m: l,
            })?
        }
        (None, Some(p), None, None) => ehorizon::import::route_from_distance_csv(p, l)?,
        (None, None, Some(p), None) => match &a.columns {
            Some(spec) => {
                let columns = ehorizon::import::CycleColumns::parse(spec)?;
                ehorizon::import::route_from_drive_cycle_columns(p, l, &columns)?
            }
            None => ehorizon::import::route_from_drive_cycle(p, l)?,
        },
        (None, None, None, Some(p)) => ehorizon::import::route_from_gpx(p, l)?,
        _ => bail!("give exactly one of --scenario, --csv, --cycle, --gpx, --can-log"),
    };
    let speed = crate::route_files::speed_plan(&route, &a.cruise)?;
    let stops = match route.stop_count() {
        0 => String::new(),
        n => format!(", {n} stops standing {:.0} s", route.total_dwell_s()),
    };
    let rec = RouteRecording::record(route, speed, ProviderConfig::default())?;
    rec.write(&a.output)?;
    let msgs: usize = rec.messages.iter().map(Vec::len).sum();
    println!(
        "wrote {}: {} ({:.1} km, {} segments of {} m, altitude {:.0}–{:.0} m{stops}, {} horizon messages)",
        a.output.display(),
        rec.info.name,
        rec.info.length_m / 1000.0,
        rec.info.segments,
        rec.info.segment_length_m,
        rec.info.altitude_min_m,
        rec.info.altitude_max_m,
        msgs
    );
    Ok(())
}
