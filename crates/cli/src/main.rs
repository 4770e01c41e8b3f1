//! `hevmpc`: the command-line front end of the predictive energy manager.

mod atomic;
mod bench;
mod controllers;
#[cfg(test)]
mod fuzz;
mod live;
mod live_record;
mod mcap_io;
mod plot;
mod recording;
mod schemas;
mod sweep;
mod trace;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Parser, Subcommand};
use ehorizon::{CruiseParams, ProviderConfig, Scenario, ScenarioParams, SpeedPlan};
use ems::receding_abc::RecedingAbcConfig;
use ems::rule_based::RuleBasedParams;
use ems::{run_closed_loop_with, LoopConfig, LoopResult, Summary};
use hev_model::Vehicle;

use recording::RouteRecording;

#[derive(Parser)]
#[command(
    name = "hevmpc",
    version,
    about = "Route-aware energy management for parallel hybrids: record horizons, replay controllers, compare."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Make a route recording (ADASIS-v2-style messages, speed target, metadata) as MCAP.
    Route(RouteArgs),
    /// Run a controller on a recorded route; print a summary, write the trace as MCAP.
    Replay(ReplayArgs),
    /// Run every controller on one recorded route and print the comparison.
    Compare(CompareArgs),
    /// The main job on a shipped default: hill route, receding-horizon ABC vs rule-based.
    Demo(DemoArgs),
    /// Run a grid of scenarios × speed profiles × SoC (default: thesis Table 14); resumable, shardable.
    Sweep(SweepArgs),
    /// Plot a replay trace: road, speed, SoC, demand, gear, fuel, engine operating points.
    Plot(PlotArgs),
    /// Replay a route (default: the hill) and report replan latency, misses, gap to DP, memory.
    Bench(BenchArgs),
    /// The deployable loop: ADASIS frames and vehicle states in (stdin or UDP), demand commands out.
    Run(LiveArgs),
}

#[derive(Args)]
struct LiveArgs {
    /// Listen for JSON-line datagrams on this UDP address (default: read stdin).
    #[arg(long)]
    udp: Option<String>,
    /// Take the speed targets from a route recording.
    #[arg(long, conflicts_with = "set_speed")]
    speed_from: Option<PathBuf>,
    /// Constant set speed, km/h.
    #[arg(long)]
    set_speed: Option<f64>,
    /// Segment length, m (default: the recording's, else 50).
    #[arg(long)]
    segment_length: Option<f64>,
    /// SoC the trip must end at, % (default: the first state's).
    #[arg(long)]
    soc_target: Option<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Vehicle TOML (default: the shipped Ioniq).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Rule-based parameters TOML for the stall fallback (default: data/controllers/rule-based.toml).
    #[arg(long)]
    rule_based: Option<PathBuf>,
    /// Lowest SoC, % (default: the vehicle's).
    #[arg(long)]
    soc_min: Option<f64>,
    /// Most model steps a warm-started ABC replan may simulate (0: no cap; default 24000).
    #[arg(long)]
    replan_budget: Option<u64>,
    /// Record everything seen and done as MCAP, replayable with `hevmpc replay` (written to
    /// FILE.partial until the run ends; `hevmpc replay --recover` reads a partial one).
    #[arg(long)]
    record: Option<PathBuf>,
}

#[derive(Args)]
struct BenchArgs {
    /// Route recording (default: the thesis hill scenario, made in memory).
    route: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
    /// Solve the same horizon with DP every N replans to measure the plan's gap.
    #[arg(long, default_value_t = 20)]
    dp_every: usize,
    /// Report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct PlotArgs {
    /// Replay trace (from `hevmpc replay -o`).
    trace: PathBuf,
    /// Picture to write: .svg or .png.
    #[arg(short, long)]
    output: PathBuf,
    /// Vehicle whose engine map is drawn (default: the shipped Ioniq).
    #[arg(long)]
    vehicle: Option<PathBuf>,
}

#[derive(Args)]
struct SweepArgs {
    /// Grid TOML (default: thesis Table 14, 72 cells).
    #[arg(long)]
    grid: Option<PathBuf>,
    /// Controller for the default grid.
    #[arg(long, default_value = "abc")]
    controller: String,
    /// Results directory (shard files, merged results).
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Run the K-th of N parts (1-based), e.g. 3/8.
    #[arg(long, default_value = "1/1")]
    shard: String,
    /// Join the shards' results into results.csv and results.json instead of running.
    #[arg(long)]
    merge: bool,
    /// Stop after this many new cells (the rest stays for a rerun).
    #[arg(long)]
    max_cells: Option<usize>,
    /// Vehicle TOML (default: the shipped Ioniq).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Rule-based parameters TOML (default: data/controllers/rule-based.toml).
    #[arg(long)]
    rule_based: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct RouteArgs {
    /// Thesis scenario: hill, valley, ascent or descent.
    #[arg(long, conflicts_with_all = ["csv", "cycle", "gpx"])]
    scenario: Option<String>,
    /// CSV by distance (distance_m + grade_percent | grade | elevation_m).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// 1 Hz drive cycle with grade (cycSecs,cycMps,cycGrade or time_seconds,speed_meters_per_second,grade).
    #[arg(long)]
    cycle: Option<PathBuf>,
    /// GPX track.
    #[arg(long)]
    gpx: Option<PathBuf>,
    /// Entry speed, km/h.
    #[arg(long, default_value_t = 70.0)]
    v_entry: f64,
    /// Maximum speed (descents, coasting cap), km/h.
    #[arg(long, default_value_t = 90.0)]
    v_max: f64,
    /// Minimum speed (end of climbs), km/h.
    #[arg(long, default_value_t = 50.0)]
    v_min: f64,
    /// Exit speed, km/h (default: v_entry).
    #[arg(long)]
    v_exit: Option<f64>,
    /// Scenario section length, m.
    #[arg(long, default_value_t = 2000.0)]
    section_length: f64,
    /// Scenario grade, %.
    #[arg(long, default_value_t = 8.0)]
    grade: f64,
    /// Segment length, m.
    #[arg(long, default_value_t = 50.0)]
    segment_length: f64,
    /// Disable free coasting on descents.
    #[arg(long)]
    no_coast: bool,
    /// Output MCAP file.
    #[arg(short, long)]
    output: PathBuf,
}

#[derive(Args, Clone)]
struct RunArgs {
    /// Vehicle TOML (default: the shipped Ioniq Hybrid 2020).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Rule-based parameters TOML (default: data/controllers/rule-based.toml).
    #[arg(long)]
    rule_based: Option<PathBuf>,
    /// Initial SoC, % (the trip must end there).
    #[arg(long, default_value_t = 60.0)]
    soc_init: f64,
    /// Lowest SoC, % (default: the vehicle's).
    #[arg(long)]
    soc_min: Option<f64>,
    /// Highest SoC, % (default: the vehicle's).
    #[arg(long)]
    soc_max: Option<f64>,
    /// Random seed of the bee colony.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Replay the readable part of a damaged recording.
    #[arg(long)]
    recover: bool,
    /// Fixed replan deadline, ms (default: the time the car needs to cover the segment).
    #[arg(long)]
    deadline_ms: Option<f64>,
    /// Most model steps a warm-started ABC replan may simulate, capping its latency (0: no cap;
    /// default: ems::receding_abc::WARM_MAX_EVALUATIONS = 24000; docs/performance.md).
    #[arg(long)]
    replan_budget: Option<u64>,
    /// Plant sub-steps per 50 m segment (model mismatch: the plant integrates finer than the plan).
    #[arg(long, default_value_t = 1)]
    substeps: usize,
}

#[derive(Args)]
struct ReplayArgs {
    /// Route recording (from `hevmpc route`).
    route: PathBuf,
    /// abc, thesis, rule-based, ecms, ecms-adaptive or dp.
    #[arg(long, default_value = "abc")]
    controller: String,
    #[command(flatten)]
    run: RunArgs,
    /// Trace output (MCAP).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Summary output (JSON).
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct CompareArgs {
    route: PathBuf,
    #[command(flatten)]
    run: RunArgs,
    /// Summaries as a JSON array.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Summaries as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
}

#[derive(Args)]
struct DemoArgs {
    /// Where the route, traces and summaries go.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn percent(name: &str, v: f64) -> anyhow::Result<f64> {
    if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
        bail!("--{name} {v}: SoC is given in %, 0 to 100");
    }
    Ok(v / 100.0)
}

/// `--replan-budget`: absent = the default budget, 0 = no cap.
fn replan_budget(flag: Option<u64>) -> Option<u64> {
    match flag {
        None => RecedingAbcConfig::default().warm_max_evaluations,
        Some(0) => None,
        b => b,
    }
}

struct Setup {
    vehicle: Vehicle,
    rule_based: RuleBasedParams,
    cfg: LoopConfig,
    /// Receding-horizon ABC settings from the flags (the seed is set per run).
    abc: RecedingAbcConfig,
}

/// Most worker threads a command may ask for.
const MAX_THREADS: usize = 256;
/// Most plant sub-steps per segment.
const MAX_SUBSTEPS: usize = 100;

/// `--threads N` within 1..=MAX_THREADS.
fn check_threads(threads: Option<usize>) -> anyhow::Result<()> {
    match threads {
        Some(t) if t == 0 || t > MAX_THREADS => {
            bail!("--threads {t}: must be 1 to {MAX_THREADS}")
        }
        _ => Ok(()),
    }
}

fn setup(a: &RunArgs) -> anyhow::Result<Setup> {
    check_threads(a.threads)?;
    if a.substeps == 0 || a.substeps > MAX_SUBSTEPS {
        bail!("--substeps {}: must be 1 to {MAX_SUBSTEPS}", a.substeps);
    }
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .context("cannot set --threads")?;
    }
    let path = a.vehicle.clone().unwrap_or_else(Vehicle::default_path);
    let mut vehicle = Vehicle::load(&path)?;
    let soc_min = a
        .soc_min
        .map(|v| percent("soc-min", v))
        .transpose()?
        .unwrap_or(vehicle.battery.soc_min);
    let soc_max = a
        .soc_max
        .map(|v| percent("soc-max", v))
        .transpose()?
        .unwrap_or(vehicle.battery.soc_max);
    vehicle = vehicle.with_soc_window(soc_min, soc_max)?;
    let soc = percent("soc-init", a.soc_init)?;
    if soc < soc_min || soc > soc_max {
        bail!(
            "--soc-init {} % is outside the SoC window {:.0}–{:.0} %",
            a.soc_init,
            soc_min * 100.0,
            soc_max * 100.0
        );
    }
    let rule_based = RuleBasedParams::load_or_default(a.rule_based.as_deref())?;
    let deadline_s = match a.deadline_ms {
        Some(d) if d.is_finite() && d > 0.0 => Some(d / 1000.0),
        Some(d) => bail!("--deadline-ms {d}: must be a positive number of milliseconds"),
        None => None,
    };
    Ok(Setup {
        vehicle,
        rule_based,
        abc: RecedingAbcConfig {
            deadline_s,
            warm_max_evaluations: replan_budget(a.replan_budget),
            ..Default::default()
        },
        cfg: LoopConfig {
            soc_init: soc,
            substeps: a.substeps.clamp(1, 100),
            ..Default::default()
        },
    })
}

fn replay_one(
    rec: &RouteRecording,
    s: &Setup,
    name: &str,
    seed: u64,
) -> anyhow::Result<(LoopResult, String)> {
    let built = controllers::build(
        name,
        &s.vehicle,
        &rec.route,
        &rec.speed,
        &s.cfg,
        seed,
        &s.rule_based,
        &s.abc,
    )?;
    let mut controller = built.controller;
    let mut source = |i: usize, _pos: f64, _v: f64, out: &mut Vec<ehorizon::Message>| {
        out.extend_from_slice(&rec.messages[i])
    };
    let result = run_closed_loop_with(
        &s.vehicle,
        &rec.route,
        &rec.speed,
        controller.as_mut(),
        &s.cfg,
        &mut source,
    );
    Ok((result, built.parameters))
}

fn print_summary(s: &Summary) {
    println!("controller        {}", s.controller);
    println!(
        "distance          {:.2} km in {:.1} s",
        s.distance_m / 1000.0,
        s.duration_s
    );
    println!(
        "fuel              {:.1} g ({:.2} L/100 km)",
        s.fuel_g, s.fuel_l_per_100km
    );
    println!(
        "SoC               {:.2} % -> {:.2} %{}",
        s.soc_start * 100.0,
        s.soc_end * 100.0,
        if s.delta_soc_flag {
            "  (|ΔSoC| > 0.5 %)"
        } else {
            ""
        }
    );
    println!("fuel at ΔSoC = 0  {:.1} g", s.fuel_corrected_g);
    println!(
        "replan latency    p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms (deadline {:.0} ms), misses {}",
        s.latency_ms.p50, s.latency_ms.p99, s.latency_ms.max, s.deadline_ms, s.deadline_misses
    );
}

fn trace_meta(
    s: &Setup,
    route: &Path,
    controller: &str,
    params: &str,
    seed: u64,
) -> BTreeMap<String, String> {
    BTreeMap::from([
        (
            "hevmpc_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("route".to_string(), route.display().to_string()),
        (
            "vehicle".to_string(),
            s.vehicle.source.display().to_string(),
        ),
        ("controller".to_string(), controller.to_string()),
        ("controller_parameters".to_string(), params.to_string()),
        ("seed".to_string(), seed.to_string()),
        ("soc_init".to_string(), s.cfg.soc_init.to_string()),
    ])
}

fn cmd_route(a: &RouteArgs) -> anyhow::Result<()> {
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
        (None, None, Some(p), None) => ehorizon::import::route_from_drive_cycle(p, l)?,
        (None, None, None, Some(p)) => ehorizon::import::route_from_gpx(p, l)?,
        _ => bail!("give exactly one of --scenario, --csv, --cycle, --gpx"),
    };
    let speed = if route.recorded_speed_mps.is_some() {
        SpeedPlan::recorded(&route)?
    } else {
        let mut p =
            CruiseParams::from_kmh(a.v_entry, a.v_exit.unwrap_or(a.v_entry), a.v_min, a.v_max)?;
        p.coast = !a.no_coast;
        SpeedPlan::cruise(&route, &p)?
    };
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

fn read_route(path: &Path, recover: bool) -> anyhow::Result<RouteRecording> {
    let (rec, note) = RouteRecording::read(path, recover)?;
    if let Some(n) = note {
        eprintln!("warning: {n}");
    }
    Ok(rec)
}

fn cmd_replay(a: &ReplayArgs) -> anyhow::Result<()> {
    let s = setup(&a.run)?;
    let rec = read_route(&a.route, a.run.recover)?;
    let (result, params) = replay_one(&rec, &s, &a.controller, a.run.seed)?;
    print_summary(&result.summary);
    if let Some(o) = &a.output {
        trace::write_trace(
            o,
            &rec,
            &result,
            trace_meta(&s, &a.route, &a.controller, &params, a.run.seed),
        )?;
        println!("trace             {}", o.display());
    }
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&result.summary)?)?;
    }
    Ok(())
}

fn csv_of(rows: &[Summary]) -> String {
    let mut s = String::from("controller,distance_m,duration_s,fuel_g,fuel_l_per_100km,soc_start,soc_end,fuel_corrected_g,latency_p50_ms,latency_p99_ms,latency_max_ms,deadline_misses\n");
    for r in rows {
        s += &format!(
            "{},{:.1},{:.2},{:.3},{:.4},{:.5},{:.5},{:.3},{:.3},{:.3},{:.3},{}\n",
            r.controller,
            r.distance_m,
            r.duration_s,
            r.fuel_g,
            r.fuel_l_per_100km,
            r.soc_start,
            r.soc_end,
            r.fuel_corrected_g,
            r.latency_ms.p50,
            r.latency_ms.p99,
            r.latency_ms.max,
            r.deadline_misses
        );
    }
    s
}

fn cmd_compare(a: &CompareArgs) -> anyhow::Result<()> {
    let s = setup(&a.run)?;
    let rec = read_route(&a.route, a.run.recover)?;
    let mut rows = Vec::new();
    for name in controllers::NAMES {
        rows.push(replay_one(&rec, &s, name, a.run.seed)?.0.summary);
    }
    print!("{}", Summary::table(&rows));
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&rows)?)?;
    }
    if let Some(c) = &a.csv {
        atomic::write_text(c, &csv_of(&rows))?;
    }
    Ok(())
}

fn cmd_demo(a: &DemoArgs) -> anyhow::Result<()> {
    let route_path = a.out.join("hill.mcap");
    cmd_route(&RouteArgs {
        scenario: Some("hill".into()),
        csv: None,
        cycle: None,
        gpx: None,
        v_entry: 70.0,
        v_max: 90.0,
        v_min: 50.0,
        v_exit: None,
        section_length: 2000.0,
        grade: 8.0,
        segment_length: 50.0,
        no_coast: false,
        output: route_path.clone(),
    })?;
    // Thesis Fig. 31: SoC 70 %, minimum 50 %.
    let run = RunArgs {
        vehicle: None,
        rule_based: None,
        soc_init: 70.0,
        soc_min: Some(50.0),
        soc_max: None,
        seed: a.seed,
        threads: None,
        recover: false,
        deadline_ms: None,
        replan_budget: None,
        substeps: 1,
    };
    let s = setup(&run)?;
    let rec = read_route(&route_path, false)?;
    let mut rows = Vec::new();
    for name in ["abc", "rule-based"] {
        let (result, params) = replay_one(&rec, &s, name, a.seed)?;
        let trace = a.out.join(format!("hill-{name}.mcap"));
        trace::write_trace(
            &trace,
            &rec,
            &result,
            trace_meta(&s, &route_path, name, &params, a.seed),
        )?;
        atomic::write_text(
            &a.out.join(format!("hill-{name}.json")),
            &serde_json::to_string_pretty(&result.summary)?,
        )?;
        println!("trace {}", trace.display());
        let svg = a.out.join(format!("hill-{name}.svg"));
        plot::plot(&trace, &svg, &s.vehicle)?;
        println!("plot  {}", svg.display());
        rows.push(result.summary);
    }
    println!();
    print!("{}", Summary::table(&rows));
    let saving = 1.0 - rows[0].fuel_corrected_g / rows[1].fuel_corrected_g;
    println!(
        "\nreceding-horizon ABC uses {:.1} % less fuel than rule-based (at ΔSoC = 0)",
        saving * 100.0
    );
    Ok(())
}

fn cmd_sweep(a: &SweepArgs) -> anyhow::Result<()> {
    if a.merge {
        let n = sweep::merge(&a.out)?;
        println!(
            "merged {n} cells into {}",
            a.out.join("results.csv").display()
        );
        return Ok(());
    }
    check_threads(a.threads)?;
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .context("cannot set --threads")?;
    }
    let grid = match &a.grid {
        Some(p) => sweep::Grid::load(p)?,
        None => sweep::Grid::table14(&a.controller),
    };
    if !controllers::NAMES.contains(&grid.controller.as_str()) {
        bail!(
            "controller `{}` is not one of {}",
            grid.controller,
            controllers::NAMES.join(", ")
        );
    }
    let shard = sweep::parse_shard(&a.shard)?;
    let vehicle = Vehicle::load(a.vehicle.clone().unwrap_or_else(Vehicle::default_path))?;
    let rb = RuleBasedParams::load_or_default(a.rule_based.as_deref())?;
    let (done, skipped) = sweep::run(&grid, &vehicle, &rb, &a.out, shard, a.max_cells, !a.quiet)?;
    println!(
        "shard {}/{}: {done} cells run, {skipped} already finished; results in {}",
        shard.0,
        shard.1,
        sweep::shard_file(&a.out, shard.0, shard.1).display()
    );
    Ok(())
}

fn cmd_run(a: &LiveArgs) -> anyhow::Result<()> {
    let mut vehicle = Vehicle::load(a.vehicle.clone().unwrap_or_else(Vehicle::default_path))?;
    if let Some(m) = a.soc_min {
        vehicle = vehicle.with_soc_window(percent("soc-min", m)?, vehicle.battery.soc_max)?;
    }
    let rb = RuleBasedParams::load_or_default(a.rule_based.as_deref())?;
    let (targets, rec_len) = match (&a.speed_from, a.set_speed) {
        (Some(p), None) => {
            let (rec, _) = RouteRecording::read(p, false)?;
            (
                live::Targets::Profile {
                    target_mps: rec.speed.target_mps.clone(),
                    dwell_s: rec.speed.dwell_s.clone(),
                    max_mps: rec.speed.max_mps,
                    coast: rec.speed.coast,
                },
                Some(rec.route.segment_length_m),
            )
        }
        (None, Some(v)) if v.is_finite() && v > 0.0 && v <= 250.0 => {
            (live::Targets::Constant(v / 3.6), None)
        }
        (None, Some(v)) => bail!("--set-speed {v}: must be in (0, 250] km/h"),
        _ => bail!("give --speed-from ROUTE.mcap or --set-speed KMH"),
    };
    let l = a.segment_length.or(rec_len).unwrap_or(50.0);
    let soc_target = a.soc_target.map(|v| percent("soc-target", v)).transpose()?;
    if !(l.is_finite() && l > 0.0) {
        bail!("--segment-length {l}: must be a positive length in m");
    }
    let recorder = match &a.record {
        Some(path) => {
            let (max_mps, coast) = targets.limits();
            let source = match &a.udp {
                Some(addr) => format!("{}, UDP {addr}", recording::LIVE_SOURCE_PREFIX),
                None => format!("{}, stdin", recording::LIVE_SOURCE_PREFIX),
            };
            Some(live_record::LiveRecorder::create(
                path, l, max_mps, coast, source,
            )?)
        }
        None => None,
    };
    let mut abc = RecedingAbcConfig {
        warm_max_evaluations: replan_budget(a.replan_budget),
        ..Default::default()
    };
    abc.abc.seed = a.seed;
    let mut live = live::Live::new(&vehicle, rb, targets, l, abc, soc_target);
    if let Some(r) = recorder {
        live = live.with_recorder(r);
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match &a.udp {
        None => {
            let stdin = std::io::stdin();
            let mut input = stdin.lock();
            let mut buf = Vec::new();
            loop {
                match live::read_bounded_line(&mut input, &mut buf) {
                    Ok(None) => break,
                    Ok(Some(cut)) => {
                        if !live.line_bytes(&buf, cut, &mut out)? {
                            break;
                        }
                    }
                    Err(e) => {
                        eprintln!("warning: stdin: {e}; ending the run as at the end of input");
                        break;
                    }
                }
            }
        }
        Some(addr) => {
            let sock = std::net::UdpSocket::bind(addr)
                .with_context(|| format!("--udp {addr}: cannot bind"))?;
            eprintln!("listening on {}", sock.local_addr()?);
            let mut buf = vec![0u8; 65536];
            'recv: loop {
                let (n, _) = sock.recv_from(&mut buf)?;
                for line in buf[..n].split(|&b| b == b'\n') {
                    if !live.line_bytes(line, false, &mut out)? {
                        break 'recv;
                    }
                }
            }
        }
    }
    eprintln!("stats: {}", serde_json::to_string(&live.stats)?);
    if let Some((path, n)) = live.finish()? {
        eprintln!("recorded {n} segments to {}", path.display());
    }
    Ok(())
}

fn cmd_bench(a: &BenchArgs) -> anyhow::Result<()> {
    if a.dp_every == 0 {
        bail!("--dp-every 0: must be at least 1 (DP every N replans)");
    }
    let s = setup(&a.run)?;
    let (rec, name) = match &a.route {
        Some(p) => (read_route(p, a.run.recover)?, p.display().to_string()),
        None => {
            let route = Scenario::Hill.route(&ScenarioParams::default())?;
            let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default())?;
            (
                RouteRecording::record(route, speed, ProviderConfig::default())?,
                "scenario:hill (70/90/50 km/h)".to_string(),
            )
        }
    };
    let r = bench::run(
        &rec, &name, &s.vehicle, &s.cfg, &s.abc, a.run.seed, a.dp_every,
    );
    println!("route               {}", r.route);
    println!("replans             {} ({} threads)", r.replans, r.threads);
    println!(
        "deadline            {:.0} ms per segment (median)",
        r.deadline_ms
    );
    println!(
        "replan latency      p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; misses {}",
        r.latency_ms.p50, r.latency_ms.p99, r.latency_ms.max, r.deadline_misses
    );
    println!("evaluations/replan  {:.0}", r.evaluations_per_replan);
    println!(
        "gap to DP           mean {:.3} %, max {:.3} % over {} sampled horizons",
        r.dp_gap_percent_mean, r.dp_gap_percent_max, r.dp_gap_samples
    );
    println!("peak memory         {:.1} MB", r.peak_memory_mb);
    if let Some(j) = &a.json {
        atomic::write_text(j, &serde_json::to_string_pretty(&r)?)?;
    }
    Ok(())
}

/// The files a command reads and the files it writes (flag, path), for [`atomic::check_outputs`].
fn files_of(c: &Command) -> (Vec<&Path>, Vec<(&'static str, &Path)>) {
    fn opt<'a>(flag: &'static str, p: &'a Option<PathBuf>) -> Option<(&'static str, &'a Path)> {
        p.as_deref().map(|p| (flag, p))
    }
    fn run_in(r: &RunArgs) -> impl Iterator<Item = &Path> {
        r.vehicle
            .as_deref()
            .into_iter()
            .chain(r.rule_based.as_deref())
    }
    match c {
        Command::Route(a) => (
            [&a.csv, &a.cycle, &a.gpx]
                .into_iter()
                .filter_map(|p| p.as_deref())
                .collect(),
            vec![("-o", a.output.as_path())],
        ),
        Command::Replay(a) => (
            std::iter::once(a.route.as_path())
                .chain(run_in(&a.run))
                .collect(),
            [opt("-o", &a.output), opt("--json", &a.json)]
                .into_iter()
                .flatten()
                .collect(),
        ),
        Command::Compare(a) => (
            std::iter::once(a.route.as_path())
                .chain(run_in(&a.run))
                .collect(),
            [opt("--json", &a.json), opt("--csv", &a.csv)]
                .into_iter()
                .flatten()
                .collect(),
        ),
        Command::Bench(a) => (
            a.route
                .as_deref()
                .into_iter()
                .chain(run_in(&a.run))
                .collect(),
            opt("--json", &a.json).into_iter().collect(),
        ),
        Command::Run(a) => (
            a.speed_from
                .as_deref()
                .into_iter()
                .chain(a.vehicle.as_deref())
                .collect(),
            opt("--record", &a.record).into_iter().collect(),
        ),
        Command::Plot(a) => (
            std::iter::once(a.trace.as_path())
                .chain(a.vehicle.as_deref())
                .collect(),
            vec![("-o", a.output.as_path())],
        ),
        Command::Demo(_) | Command::Sweep(_) => (Vec::new(), Vec::new()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = atomic::clean_up_on_signals() {
        eprintln!("warning: {e:#}");
    }
    let (inputs, outputs) = files_of(&cli.command);
    if let Err(e) = atomic::check_outputs(&inputs, &outputs) {
        eprintln!("error: {e:#}");
        return ExitCode::from(2);
    }
    let r = match &cli.command {
        Command::Route(a) => cmd_route(a),
        Command::Replay(a) => cmd_replay(a),
        Command::Compare(a) => cmd_compare(a),
        Command::Demo(a) => cmd_demo(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Run(a) => cmd_run(a),
        Command::Plot(a) => Vehicle::load(a.vehicle.clone().unwrap_or_else(Vehicle::default_path))
            .map_err(anyhow::Error::from)
            .and_then(|v| {
                plot::plot(&a.trace, &a.output, &v)
                    .map(|_| println!("wrote {}", a.output.display()))
            }),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
