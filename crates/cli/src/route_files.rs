//! Route files for `route` and `sweep --routes`: which files folders and glob patterns name, and a
//! file turned into a route recording (imported and given its speed profile, or read as recorded).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use ehorizon::import::CycleColumns;
use ehorizon::{CruiseParams, ProviderConfig, Route, SpeedPlan};
use recording::RouteRecording;

use crate::args::CruiseArgs;

/// Extensions a folder is searched for (case-insensitive).
pub const ROUTE_EXTENSIONS: [&str; 3] = ["gpx", "csv", "mcap"];

fn has_route_extension(p: &Path) -> bool {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .is_some_and(|e| ROUTE_EXTENSIONS.contains(&e.as_str()))
}

/// The route files under `dir`, recursively, in path order.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the folder", dir.display()))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: cannot read the folder", dir.display()))?;
    entries.sort();
    for p in entries {
        if p.is_dir() {
            walk(&p, out)?;
        } else if has_route_extension(&p) {
            out.push(p);
        }
    }
    Ok(())
}

/// The files the `--routes` arguments name: a folder gives its route files (recursively), a file
/// itself, a pattern (`*`, `?`, `[…]`) the files and folders it matches. Sorted, without repeats.
pub fn collect(specs: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for spec in specs {
        let p = Path::new(spec);
        let before = out.len();
        if p.is_dir() {
            walk(p, &mut out)?;
        } else if p.is_file() {
            out.push(p.to_path_buf());
        } else if spec.contains(['*', '?', '[']) {
            let paths = glob::glob(spec)
                .with_context(|| format!("--routes {spec}: not a valid pattern"))?;
            for m in paths {
                let m = m.with_context(|| format!("--routes {spec}: cannot read a match"))?;
                if m.is_dir() {
                    walk(&m, &mut out)?;
                } else if has_route_extension(&m) {
                    out.push(m);
                }
            }
        } else {
            bail!("--routes {spec}: no such file or folder");
        }
        if out.len() == before {
            bail!(
                "--routes {spec}: no route files (.{})",
                ROUTE_EXTENSIONS.join(", .")
            );
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// The speed profile of a route: its recorded speeds (drive cycles), else the cruise profile.
pub fn speed_plan(route: &Route, c: &CruiseArgs) -> anyhow::Result<SpeedPlan> {
    Ok(if route.recorded_speed_mps().is_some() {
        SpeedPlan::recorded(route)?
    } else {
        let mut p =
            CruiseParams::from_kmh(c.v_entry, c.v_exit.unwrap_or(c.v_entry), c.v_min, c.v_max)?;
        p.coast = !c.no_coast;
        SpeedPlan::cruise(route, &p)?
    })
}

/// How route files become recordings.
#[derive(Clone)]
pub struct Import {
    pub segment_length_m: f64,
    pub columns: Option<CycleColumns>,
    pub cruise: CruiseArgs,
    /// Replay the readable part of a damaged route recording.
    pub recover: bool,
}

impl Import {
    /// `path` as a route recording: an `.mcap` as recorded (a recovery note beside it), any other
    /// route file imported, given its speed profile and recorded as `hevmpc route` would.
    pub fn recording(&self, path: &Path) -> anyhow::Result<(RouteRecording, Option<String>)> {
        let is_mcap = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
        if is_mcap {
            return RouteRecording::read(path, self.recover);
        }
        let route =
            ehorizon::import::route_from_file(path, self.segment_length_m, self.columns.as_ref())?;
        let speed = speed_plan(&route, &self.cruise)
            .with_context(|| format!("{}: no speed profile", path.display()))?;
        Ok((
            RouteRecording::record(route, speed, ProviderConfig::default())?,
            None,
        ))
    }
}
