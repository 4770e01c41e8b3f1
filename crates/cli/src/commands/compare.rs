//! `hevmpc compare`: controllers on one recorded route, side by side.

use anyhow::bail;
use ems::report::{markdown, J1711};
use recording::atomic;

use super::{read_route, replay_one};
use crate::args::CompareArgs;
use crate::controllers::ControllerKind;
use crate::settings::{percent, Setup};

pub fn run(a: &CompareArgs) -> anyhow::Result<()> {
    let s = Setup::from_args(&a.run)?;
    let rec = read_route(&a.route, a.run.recover)?;
    let kinds: Vec<ControllerKind> = if a.controllers.is_empty() {
        ControllerKind::ALL.to_vec()
    } else {
        a.controllers.clone()
    };
    let socs = a
        .j1711
        .iter()
        .map(|&v| percent("j1711", v))
        .collect::<anyhow::Result<Vec<f64>>>()?;
    if let Some(bad) = socs
        .iter()
        .find(|&&v| v < s.vehicle.battery().soc_min || v > s.vehicle.battery().soc_max)
    {
        bail!(
            "--j1711 {} %: outside the SoC window {:.0}–{:.0} %",
            bad * 100.0,
            s.vehicle.battery().soc_min * 100.0,
            s.vehicle.battery().soc_max * 100.0
        );
    }
    let mut rows = Vec::new();
    let mut j1711 = Vec::new();
    for kind in kinds {
        let summary = replay_one(&rec, &s, kind)?.0.summary;
        let fit = if socs.is_empty() || kind == ControllerKind::RhDp {
            None
        } else {
            let mut runs = vec![(summary.soc_end - summary.soc_start, summary.fuel_g)];
            for &soc in &socs {
                let mut other = s.clone();
                other.cfg.soc_init = soc;
                let o = replay_one(&rec, &other, kind)?.0.summary;
                runs.push((o.soc_end - o.soc_start, o.fuel_g));
            }
            Some(J1711::fit(&runs))
        };
        rows.push(summary);
        j1711.push(fit);
    }
    print!("{}", ems::report::table(&rows));
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&rows)?)?;
    }
    if let Some(c) = &a.csv {
        atomic::write_text(c, &ems::report::csv(&rows))?;
    }
    if let Some(m) = &a.markdown {
        atomic::write_text(m, &markdown(&rows, &j1711))?;
    }
    Ok(())
}
