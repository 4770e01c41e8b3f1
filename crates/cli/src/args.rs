//! The command line: every subcommand's flags (clap). Units at this edge: km/h, %, ms.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::controllers::ControllerKind;

#[derive(Parser)]
#[command(
    name = "hevmpc",
    version,
    about = "Route-aware energy management for parallel hybrids: record horizons, replay controllers, compare."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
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
    /// The data shipped inside the binary (vehicle profiles, rule-based tuning).
    Data(DataArgs),
}

/// The vehicle and the rule-based tuning (every command that simulates).
#[derive(Args, Clone, Default)]
pub struct ModelArgs {
    /// Vehicle: a shipped profile's name (ioniq-hybrid-2020, the real car; ioniq-hybrid-2020-thesis)
    /// or a vehicle TOML (default: ioniq-hybrid-2020, embedded in the binary).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Rule-based parameters TOML (default: the shipped tuning, embedded in the binary).
    #[arg(long)]
    pub rule_based: Option<PathBuf>,
}

/// The receding-horizon ABC's options, shared by replays and the live loop.
#[derive(Args, Clone)]
pub struct AbcArgs {
    /// Random seed of the bee colony.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Most model steps a warm-started ABC replan may simulate, capping its latency (0: no cap;
    /// default: ems::receding_abc::WARM_MAX_EVALUATIONS = 24000; docs/performance.md).
    #[arg(long)]
    pub replan_budget: Option<u64>,
    /// SoC points of the coarse DP whose plan seeds a trip's first ABC plan (0: no seed, the
    /// colony alone; default: 41; docs/results.md, the cold start's DP seed).
    #[arg(long)]
    pub cold_dp_seed: Option<usize>,
    /// Spread every warm replan over all workers, even while other processes leave the loop's
    /// CPUs less than 1.5 cores (default: such replans run on one thread, which does not wait
    /// for a worker the scheduler sets aside; the plan is the same; docs/deploy.md).
    #[arg(long)]
    pub no_load_aware: bool,
}

/// Where and how urgently the replan loop runs (`run`, `bench`; docs/deploy.md).
#[derive(Args, Clone, Default)]
pub struct SchedulingArgs {
    /// Pin the loop and its workers to these CPUs, as `taskset -c` takes them (2,3 or 2-3):
    /// cores kept free of other load hold the replan latency (docs/deploy.md).
    #[arg(long, value_name = "LIST")]
    pub cpus: Option<String>,
    /// Run the loop and its workers with real-time FIFO priority N (1–99; needs CAP_SYS_NICE or
    /// RLIMIT_RTPRIO, docs/deploy.md).
    #[arg(long, value_name = "N")]
    pub rt_priority: Option<i32>,
}

#[derive(Args)]
pub struct LiveArgs {
    /// Listen for JSON-line datagrams on this UDP address (default: read stdin).
    #[arg(long)]
    pub udp: Option<String>,
    /// Take the speed targets from a route recording.
    #[arg(long, conflicts_with = "set_speed")]
    pub speed_from: Option<PathBuf>,
    /// Constant set speed, km/h.
    #[arg(long)]
    pub set_speed: Option<f64>,
    /// Segment length, m (default: the recording's, else 50).
    #[arg(long)]
    pub segment_length: Option<f64>,
    /// SoC the trip must end at, % (default: the first state's).
    #[arg(long)]
    pub soc_target: Option<f64>,
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub abc: AbcArgs,
    /// Lowest SoC, % (default: the vehicle's).
    #[arg(long)]
    pub soc_min: Option<f64>,
    /// Worker threads of the replan (default: one per CPU the process may run on, i.e. those of
    /// --cpus).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub scheduling: SchedulingArgs,
    /// Record everything seen and done as MCAP, replayable with `hevmpc replay` (written to
    /// FILE.partial until the run ends; `hevmpc replay --recover` reads a partial one).
    #[arg(long)]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub can: CanArgs,
}

/// The CAN side of `hevmpc run` (docs/deploy.md).
#[derive(Args, Clone, Default)]
pub struct CanArgs {
    /// Read candump -L log lines from FILE (or - for stdin) instead of JSON lines: ADASIS v2
    /// frames on --adasis-id, the vehicle state in the messages --dbc describes.
    #[arg(long, conflicts_with = "udp")]
    pub can_in: Option<String>,
    /// DBC file of the vehicle-state and command messages (default: the shipped
    /// data/can/hevmpc.dbc, embedded in the binary).
    #[arg(long)]
    pub dbc: Option<PathBuf>,
    /// CAN identifier of the ADASIS v2 frames: 0x-hex or decimal, above 0x7FF a 29-bit one;
    /// comma-separated or repeated [default: 0x3A0].
    #[arg(long, value_delimiter = ',')]
    pub adasis_id: Vec<String>,
    /// Also write each command as candump -L lines (encoded with --dbc) to FILE, or - for
    /// stdout (then the JSON commands go to --commands, or nowhere).
    #[arg(long)]
    pub can_out: Option<String>,
    /// Interface name in the --can-out lines [default: the interface the state came on].
    #[arg(long)]
    pub can_out_iface: Option<String>,
    /// Write the JSON commands to FILE instead of stdout.
    #[arg(long)]
    pub commands: Option<PathBuf>,
    /// Read and write a SocketCAN interface directly, e.g. can0 (built with the `socketcan`
    /// feature).
    #[arg(long, conflicts_with_all = ["udp", "can_in"])]
    pub can_if: Option<String>,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Route recording (default: the thesis hill scenario, made in memory).
    pub route: Option<PathBuf>,
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub scheduling: SchedulingArgs,
    /// Solve the same horizon with DP every N replans to measure the plan's gap.
    #[arg(long, default_value_t = 20)]
    pub dp_every: usize,
    /// Report as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args)]
pub struct PlotArgs {
    /// Replay trace (from `hevmpc replay -o`).
    pub trace: PathBuf,
    /// Picture to write: .svg or .png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Vehicle whose engine map is drawn: a shipped profile's name or a vehicle TOML (default:
    /// ioniq-hybrid-2020).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
}

#[derive(Args)]
pub struct SweepArgs {
    /// Route files to sweep instead of a grid: folders (searched recursively for .gpx, .csv and
    /// .mcap route recordings), files or glob patterns (quoted, e.g. 'trips/*.csv'); repeatable.
    /// One result per route × controller.
    #[arg(long, conflicts_with = "grid")]
    pub routes: Vec<String>,
    /// Grid TOML (default: thesis Table 14, 72 cells).
    #[arg(long)]
    pub grid: Option<PathBuf>,
    /// Controllers, comma-separated. A grid takes one (the default grid's; a grid file names
    /// its own); --routes takes a list, and with rule-based in it every row gets its saving.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "abc")]
    pub controller: Vec<ControllerKind>,
    /// Results directory (shard files, merged results).
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Run the K-th of N parts (1-based), e.g. 3/8.
    #[arg(long, default_value = "1/1")]
    pub shard: String,
    /// Join the shards' results into results.csv and results.json instead of running (and, for
    /// --routes, the savings summary and plot).
    #[arg(long)]
    pub merge: bool,
    /// Stop after this many new cells (the rest stays for a rerun).
    #[arg(long)]
    pub max_cells: Option<usize>,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Random seed of the bee colony (--routes and the default grid; a grid file sets its own).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Most model steps a warm-started ABC replan may simulate (--routes; see `replay`).
    #[arg(long, requires = "routes")]
    pub replan_budget: Option<u64>,
    /// Initial SoC, % (--routes; every trip must end there) [default: 60].
    #[arg(long, requires = "routes")]
    pub soc_init: Option<f64>,
    /// Lowest SoC, % (--routes; default: the vehicle's).
    #[arg(long, requires = "routes")]
    pub soc_min: Option<f64>,
    /// Highest SoC, % (--routes; default: the vehicle's).
    #[arg(long, requires = "routes")]
    pub soc_max: Option<f64>,
    /// SoC grid points of the whole-route DP (--routes).
    #[arg(long, default_value_t = ems::dp_controller::DEFAULT_DP_GRID)]
    pub dp_grid: usize,
    /// Whether DP carries the engaged gear in its state (--routes; as `replay --dp-gear`).
    #[arg(long, value_enum, default_value_t = DpGearArg::Carried)]
    pub dp_gear: DpGearArg,
    /// Tube passes that refine the whole-route DP (--routes; as `replay --dp-refine`).
    #[arg(long, default_value_t = ems::dp_tube::TubeRefinement::default().passes)]
    pub dp_refine: usize,
    /// Most memory the whole-route DP's value layers may take, MB (--routes; as `replay
    /// --dp-memory-mb`).
    #[arg(long, default_value_t = crate::settings::default_dp_memory_mb())]
    pub dp_memory_mb: usize,
    /// Segment length of imported routes, m (--routes).
    #[arg(long, default_value_t = 50.0)]
    pub segment_length: f64,
    /// Columns of drive cycles not in a FASTSim layout (--routes; as `route --columns`).
    #[arg(long, requires = "routes")]
    pub columns: Option<String>,
    #[command(flatten)]
    pub cruise: CruiseArgs,
    /// Replay the readable part of damaged route recordings (--routes).
    #[arg(long)]
    pub recover: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Clone)]
pub struct CruiseArgs {
    /// Entry speed, km/h.
    #[arg(long, default_value_t = 70.0)]
    pub v_entry: f64,
    /// Maximum speed (descents, coasting cap), km/h.
    #[arg(long, default_value_t = 90.0)]
    pub v_max: f64,
    /// Minimum speed (end of climbs), km/h.
    #[arg(long, default_value_t = 50.0)]
    pub v_min: f64,
    /// Exit speed, km/h (default: v_entry).
    #[arg(long)]
    pub v_exit: Option<f64>,
    /// Disable free coasting on descents.
    #[arg(long)]
    pub no_coast: bool,
}

#[derive(Args)]
pub struct RouteArgs {
    /// Thesis scenario: hill, valley, ascent or descent.
    #[arg(long, conflicts_with_all = ["csv", "cycle", "gpx", "can_log"])]
    pub scenario: Option<String>,
    /// CSV by distance (distance_m + grade_percent | grade | elevation_m).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// 1 Hz drive cycle with grade: any FASTSim cycle (cycSecs,cycMps,cycGrade; time_s,mps,grade;
    /// FASTSim 3's time_seconds,speed_meters_per_second,grade), else say the columns with --columns.
    #[arg(long)]
    pub cycle: Option<PathBuf>,
    /// Which columns of --cycle are time, speed and grade (or elevation), with units, e.g.
    /// `time=t:s,speed=v:km/h,grade=slope:%` or `...,elevation=alt:m` (units: s; m/s, km/h, mph;
    /// %, fraction; m, ft).
    #[arg(long, requires = "cycle")]
    pub columns: Option<String>,
    /// GPX track.
    #[arg(long)]
    pub gpx: Option<PathBuf>,
    /// A candump -L log of a drive (`hevmpc replay --can-log`, or recorded on a car): the
    /// route is what its ADASIS frames announced, the speed target what the car drove.
    #[arg(long, conflicts_with_all = ["scenario", "csv", "cycle", "gpx"])]
    pub can_log: Option<PathBuf>,
    #[command(flatten)]
    pub bus: BusArgs,
    #[command(flatten)]
    pub cruise: CruiseArgs,
    /// Scenario section length, m.
    #[arg(long, default_value_t = 2000.0)]
    pub section_length: f64,
    /// Scenario grade, %.
    #[arg(long, default_value_t = 8.0)]
    pub grade: f64,
    /// Segment length, m.
    #[arg(long, default_value_t = 50.0)]
    pub segment_length: f64,
    /// Output MCAP file.
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Initial SoC, % (the trip must end there).
    #[arg(long, default_value_t = 60.0)]
    pub soc_init: f64,
    /// Lowest SoC, % (default: the vehicle's).
    #[arg(long)]
    pub soc_min: Option<f64>,
    /// Highest SoC, % (default: the vehicle's).
    #[arg(long)]
    pub soc_max: Option<f64>,
    #[command(flatten)]
    pub abc: AbcArgs,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Replay the readable part of a damaged recording.
    #[arg(long)]
    pub recover: bool,
    /// Fixed replan deadline, ms (default: the time the car needs to cover the segment). The
    /// colony stops where the deadline cuts it, so an ABC replay on a busy machine may differ
    /// from one on a quiet one; a deadline no replan reaches (e.g. 600000) makes replays
    /// comparable.
    #[arg(long)]
    pub deadline_ms: Option<f64>,
    /// Plant sub-steps per 50 m segment (model mismatch: the plant integrates finer than the plan).
    #[arg(long, default_value_t = 1)]
    pub substeps: usize,
    /// SoC grid points of the whole-route DP (`dp`); time and the grid error fall with fewer
    /// and rise with more (docs/results.md: grid convergence).
    #[arg(long, default_value_t = ems::dp_controller::DEFAULT_DP_GRID)]
    pub dp_grid: usize,
    /// Whether DP (`dp`, `rh-dp`) carries the engaged gear in its state. `nominal` takes the
    /// gear of a run at zero demand: about a third of the time and memory, but DP is then not
    /// a strict bound (docs/results.md).
    #[arg(long, value_enum, default_value_t = DpGearArg::Carried)]
    pub dp_gear: DpGearArg,
    /// Passes that solve the whole-route DP (`dp`) again on a finer SoC grid in a tube around
    /// its plan, each kept only if it lowers the plan's fuel (0: none). Linear interpolation
    /// between grid points smears a jump in the cost-to-go (an engine start a slightly lower
    /// SoC cannot avoid) and makes DP keep a costly margin from it; a pass costs about an
    /// eighth of a 401-point whole-window solve (docs/results.md: tube passes).
    #[arg(long, default_value_t = ems::dp_tube::TubeRefinement::default().passes)]
    pub dp_refine: usize,
    /// Most memory the whole-route DP's (`dp`) value layers may take, MB (2^20 bytes). Beyond
    /// it DP keeps only checkpoint layers, recomputing the rest as it drives, over the demands
    /// reachable from the one it applied: the same plan. The checkpoints are spaced for the
    /// least time within the limit, so more memory buys time (the default keeps the 805 km
    /// long-haul cycle under 512 MB; docs/performance.md). Within it DP keeps every layer, but
    /// of a table over 32 MB only where that beats checkpoints that spare it fresh pages (the
    /// 8 km hill: 70 of 285 MB, about 10 % faster).
    #[arg(long, default_value_t = crate::settings::default_dp_memory_mb())]
    pub dp_memory_mb: usize,
}

/// `--dp-gear`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DpGearArg {
    /// The gear is a DP coordinate: DP is optimal on the model, within its SoC grid.
    Carried,
    /// The gear of the nominal run (faster, not a strict bound).
    Nominal,
}

impl From<DpGearArg> for ems::gear_modes::DpGear {
    fn from(g: DpGearArg) -> Self {
        match g {
            DpGearArg::Carried => ems::gear_modes::DpGear::Carried,
            DpGearArg::Nominal => ems::gear_modes::DpGear::Nominal,
        }
    }
}

#[derive(Args)]
pub struct ReplayArgs {
    /// Route recording (from `hevmpc route`).
    pub route: PathBuf,
    #[arg(long, value_enum, default_value_t = ControllerKind::Abc)]
    pub controller: ControllerKind,
    #[command(flatten)]
    pub run: RunArgs,
    /// Trace output (MCAP).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Summary output (JSON).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// The drive's whole simulated bus as a candump -L log: the ADASIS frames as the provider
    /// sent them, the vehicle state and the demand commands as --dbc describes them.
    #[arg(long)]
    pub can_log: Option<PathBuf>,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// How the bus is laid out: the DBC of the vehicle state and commands, the ADASIS identifiers.
#[derive(Args, Clone, Default)]
pub struct BusArgs {
    /// DBC file of the vehicle-state and command messages (default: the shipped
    /// data/can/hevmpc.dbc).
    #[arg(long)]
    pub dbc: Option<PathBuf>,
    /// CAN identifier of the ADASIS v2 frames (0x-hex or decimal) [default: 0x3A0].
    #[arg(long)]
    pub adasis_id: Option<String>,
}

#[derive(Args)]
pub struct CompareArgs {
    pub route: PathBuf,
    #[command(flatten)]
    pub run: RunArgs,
    /// The controllers to run, comma-separated (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// Also run each controller (but rh-dp) from these initial SoCs, %, and report the SAE
    /// J1711-style fuel at ΔSoC = 0: the intercept of fuel against ΔSoC over all its runs.
    #[arg(long, value_delimiter = ',')]
    pub j1711: Vec<f64>,
    /// Summaries as a JSON array.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Summaries as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// The comparison as a Markdown table (gap to DP, share of DP's saving over rule-based),
    /// as docs/results.md shows it.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
}

#[derive(Args)]
pub struct DemoArgs {
    /// Where the route, traces and summaries go.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(Args)]
pub struct DataArgs {
    #[command(subcommand)]
    pub action: DataAction,
}

#[derive(Subcommand)]
pub enum DataAction {
    /// Write the shipped files into DIR (vehicles/…, controllers/…) for editing; then pass
    /// `--vehicle DIR/vehicles/NAME/vehicle.toml` or `--rule-based DIR/controllers/rule-based.toml`.
    Export {
        dir: PathBuf,
        /// Replace files that exist.
        #[arg(long)]
        force: bool,
    },
    /// List the shipped files.
    List,
}

/// A command's flags as the parser would make them from `args` (defaults filled in), for
/// commands built from others (demo).
pub fn parse_as<T: clap::FromArgMatches + clap::Args>(args: &[&str]) -> T {
    let cmd = T::augment_args(clap::Command::new("hevmpc"));
    let matches = cmd
        .try_get_matches_from(std::iter::once("hevmpc").chain(args.iter().copied()))
        .expect("built-in arguments parse");
    T::from_arg_matches(&matches).expect("built-in arguments match")
}
