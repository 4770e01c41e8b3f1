//! End-to-end tests: run the `hevmpc` binary as a user would.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod can;
mod fleet;
mod hostile;
mod installed;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hevmpc"))
}

/// The repository root (the shipped data).
fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A test's scratch folder: removed when the test passes, kept for a look when it fails.
/// (Left behind, the installed-binary test alone would leave a binary's copy per run.)
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn dir(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("hevmpc-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("binary runs")
}

/// Runs `cmd` with `input` on its stdin; its output.
fn with_input(cmd: &mut Command, input: &[u8]) -> Output {
    use std::io::Write;
    let mut child = cmd
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary runs");
    child.stdin.take().unwrap().write_all(input).unwrap();
    child.wait_with_output().unwrap()
}

fn ok(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(
        out.status.success(),
        "failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

fn fails(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(
        !out.status.success(),
        "should fail: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn no_leftovers(d: &Path) {
    for e in std::fs::read_dir(d).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(
            !name.ends_with(".tmp"),
            "temporary file left behind: {name}"
        );
    }
}

fn short_route(d: &Path, scenario: &str) -> PathBuf {
    let p = d.join(format!("{scenario}.mcap"));
    ok(bin()
        .args([
            "route",
            "--scenario",
            scenario,
            "--section-length",
            "600",
            "-o",
        ])
        .arg(&p));
    p
}

#[test]
fn route_then_replay_for_each_scenario() {
    let d = dir("scenarios");
    for s in ["hill", "valley", "ascent", "descent"] {
        let route = short_route(&d, s);
        let trace = d.join(format!("{s}-trace.mcap"));
        let json = d.join(format!("{s}.json"));
        let out = ok(bin()
            .arg("replay")
            .arg(&route)
            .args(["--soc-init", "60", "--soc-min", "40", "-o"])
            .arg(&trace)
            .arg("--json")
            .arg(&json));
        assert!(
            out.contains("fuel at ΔSoC = 0") && out.contains("p99"),
            "{out}"
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        for key in [
            "controller",
            "distance_m",
            "duration_s",
            "fuel_g",
            "fuel_l_per_100km",
            "soc_start_pct",
            "soc_end_pct",
            "fuel_corrected_g",
            "deadline_misses",
        ] {
            assert!(v.get(key).is_some(), "{s}: summary lacks {key}");
        }
        for key in ["p50", "p99", "max"] {
            assert!(v["latency_ms"].get(key).is_some());
        }
        assert_eq!(v["controller"], "abc");
        assert!((v["distance_m"].as_f64().unwrap() - 2400.0).abs() < 1e-6);
        assert!(
            (v["soc_end_pct"].as_f64().unwrap() - 60.0).abs() < 0.5,
            "{s}: charge-sustaining (SoC in % in summaries)"
        );
        assert!(trace.exists());
    }
    no_leftovers(&d);
}

#[test]
fn the_same_seed_replays_identically() {
    // Deadlines aside (the colony stops on the clock when one passes, and a cold start may
    // search for half a segment's time): a fixed generous deadline leaves only the seed.
    let d = dir("seed");
    let route = short_route(&d, "hill");
    let a = ok(bin()
        .arg("replay")
        .arg(&route)
        .args([
            "--seed",
            "7",
            "--threads",
            "1",
            "--deadline-ms",
            "60000",
            "--json",
        ])
        .arg(d.join("a.json")));
    let b = ok(bin()
        .arg("replay")
        .arg(&route)
        .args([
            "--seed",
            "7",
            "--threads",
            "2",
            "--deadline-ms",
            "60000",
            "--json",
        ])
        .arg(d.join("b.json")));
    let fuel = |p: &str| -> f64 {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(p)).unwrap()).unwrap();
        v["fuel_g"].as_f64().unwrap()
    };
    assert_eq!(fuel("a.json"), fuel("b.json"), "{a}\n{b}");
}

#[test]
fn compare_runs_every_controller() {
    let d = dir("compare");
    let route = short_route(&d, "valley");
    let json = d.join("cmp.json");
    let csv = d.join("cmp.csv");
    let out = ok(bin()
        .arg("compare")
        .arg(&route)
        .args(["--soc-min", "40", "--json"])
        .arg(&json)
        .arg("--csv")
        .arg(&csv));
    for name in [
        "abc",
        "thesis",
        "rule-based",
        "ecms",
        "ecms-adaptive",
        "dp",
        "rh-dp",
    ] {
        assert!(out.contains(name), "{out}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 7);
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 8);
    // DP is the yardstick: nothing beats it by more than its grid resolution.
    let corrected: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["fuel_corrected_g"].as_f64().unwrap())
        .collect();
    let dp = corrected[5];
    assert!(corrected.iter().all(|&c| c >= dp * 0.995), "{corrected:?}");
}

/// A memory cap on DP's value layers changes its storage, not its plan: under a cap the whole
/// table would exceed, the drive is the uncapped one to the bit and DP says how it fit (with
/// room for the whole table it says nothing, whether it keeps it or checkpoints as the
/// faster); a cap no checkpointing can meet is refused, naming the flag.
#[test]
fn dp_under_a_memory_cap_drives_the_same_plan() {
    let d = dir("dp-memory");
    let route = short_route(&d, "valley");
    let replay = |mb: &str, json: &str| {
        let mut c = bin();
        c.arg("replay")
            .arg(&route)
            .args([
                "--controller",
                "dp",
                "--dp-refine",
                "1",
                "--dp-memory-mb",
                mb,
            ])
            .arg("--json")
            .arg(d.join(json));
        c
    };
    let out = run(&mut replay("1024", "full.json"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!String::from_utf8_lossy(&out.stderr).contains("checkpoint"));
    let out = run(&mut replay("40", "capped.json"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("checkpoint levels") && err.contains("--dp-memory-mb 40"),
        "{err}"
    );
    let summary = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
    };
    let (full, capped) = (summary("full.json"), summary("capped.json"));
    for key in ["fuel_g", "soc_end_pct", "duration_s"] {
        assert_eq!(full[key], capped[key], "{key}");
    }
    let err = fails(&mut replay("1", "none.json"));
    assert!(
        err.contains("--dp-memory-mb 1") && err.contains("limit is 1048576"),
        "{err}"
    );
    let err = fails(&mut replay("0", "none.json"));
    assert!(err.contains("--dp-memory-mb 0: must be 1 to"), "{err}");
}

#[test]
fn a_file_that_is_not_mcap_is_refused_without_output() {
    let d = dir("notmcap");
    let bogus = d.join("bogus.mcap");
    std::fs::write(&bogus, "hello, not an mcap file").unwrap();
    let trace = d.join("t.mcap");
    let err = fails(bin().arg("replay").arg(&bogus).arg("-o").arg(&trace));
    assert!(
        err.contains("bogus.mcap") && err.contains("not an MCAP"),
        "{err}"
    );
    assert!(!trace.exists());
    no_leftovers(&d);
}

#[test]
fn a_truncated_recording_says_how_much_is_readable_and_recovers() {
    let d = dir("truncated");
    let route = short_route(&d, "hill");
    let bytes = std::fs::read(&route).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let trace = d.join("t.mcap");
    let err = fails(bin().arg("replay").arg(&cut).arg("-o").arg(&trace));
    assert!(
        err.contains("cut.mcap") && err.contains("--recover") && err.contains("readable"),
        "{err}"
    );
    assert!(!trace.exists(), "no partial output");
    let out = run(bin()
        .arg("replay")
        .arg(&cut)
        .args(["--recover", "--controller", "rule-based", "-o"])
        .arg(&trace));
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        assert!(stderr.contains("readable"), "{stderr}");
        assert!(trace.exists());
    } else {
        // Cut before any complete segment: still a clear message.
        assert!(stderr.contains("cut.mcap"), "{stderr}");
    }
    no_leftovers(&d);
}

/// Writes an MCAP with hand-made route topics (for the bad-content cases).
fn custom_recording(path: &Path, info: serde_json::Value, grade: f64, with_profile: bool) {
    let f = std::fs::File::create(path).unwrap();
    let mut w = mcap::Writer::new(std::io::BufWriter::new(f)).unwrap();
    let sid = w.add_schema("s", "jsonschema", b"{}").unwrap();
    let put = |w: &mut mcap::Writer<_>, topic: &str, seq: u32, v: serde_json::Value| {
        let cid = w
            .add_channel(sid, topic, "json", &Default::default())
            .unwrap();
        let data = serde_json::to_vec(&v).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: seq,
                log_time: 0,
                publish_time: 0,
            },
            &data,
        )
        .unwrap();
    };
    put(&mut w, "/route/info", 1, info);
    if with_profile {
        put(
            &mut w,
            "/route/profile",
            2,
            serde_json::json!({"segment": 0, "grade": grade, "altitude_m": 0.0}),
        );
    }
    put(
        &mut w,
        "/route/speed_target",
        3,
        serde_json::json!({"node": 0, "distance_m": 0.0, "speed_mps": 20.0}),
    );
    put(
        &mut w,
        "/route/speed_target",
        4,
        serde_json::json!({"node": 1, "distance_m": 50.0, "speed_mps": 20.0}),
    );
    put(
        &mut w,
        "/ehorizon/adasis",
        5,
        serde_json::json!({"segment": 0, "frame_hex": "", "message": {"message": "META_DATA", "cyclic_counter": 0, "country_code": 0, "region_code": 0, "driving_side_right": true, "speed_units_mph": false, "protocol_major": 2, "protocol_minor": 0, "protocol_sub": 0, "hardware_version": 0, "map_provider": 0, "map_version_year": 26, "map_version_quarter": 0}}),
    );
    w.finish().unwrap();
}

fn info(version: u32) -> serde_json::Value {
    serde_json::json!({"schema_version": version, "name": "x", "source": "test", "segment_length_m": 50.0, "segments": 1,
        "length_m": 50.0, "altitude_min_m": 0.0, "altitude_max_m": 0.0, "max_speed_mps": 25.0, "coast": true, "hevmpc_version": "0"})
}

#[test]
fn bad_recording_contents_are_named() {
    let d = dir("contents");
    let p = d.join("missing.mcap");
    custom_recording(&p, info(1), 0.0, false);
    let err = fails(bin().arg("replay").arg(&p));
    assert!(
        err.contains("missing.mcap") && err.contains("/route/profile"),
        "{err}"
    );
    let p = d.join("version.mcap");
    custom_recording(&p, info(99), 0.0, true);
    let err = fails(bin().arg("replay").arg(&p));
    assert!(err.contains("schema_version 99"), "{err}");
    let p = d.join("grade.mcap");
    custom_recording(&p, info(1), 0.9, true);
    let err = fails(bin().arg("replay").arg(&p));
    assert!(err.contains("grade") && err.contains("0.9"), "{err}");
    let mut empty = info(1);
    empty["segments"] = 0.into();
    let p = d.join("empty.mcap");
    custom_recording(&p, empty, 0.0, true);
    let err = fails(bin().arg("replay").arg(&p));
    assert!(err.contains("empty"), "{err}");
}

#[test]
fn bad_flags_are_refused_clearly() {
    let d = dir("flags");
    let route = short_route(&d, "descent");
    let err = fails(bin().arg("replay").arg(&route).args(["--soc-init", "150"]));
    assert!(err.contains("soc-init") && err.contains("150"), "{err}");
    let err = fails(
        bin()
            .arg("replay")
            .arg(&route)
            .args(["--controller", "magic"]),
    );
    assert!(err.contains("magic") && err.contains("rule-based"), "{err}");
    let err = fails(
        bin()
            .args(["route", "--scenario", "mountain", "-o"])
            .arg(d.join("x.mcap")),
    );
    assert!(err.contains("mountain"), "{err}");
    let err = fails(
        bin()
            .arg("replay")
            .arg(&route)
            .arg("--vehicle")
            .arg(d.join("nope.toml")),
    );
    assert!(err.contains("nope.toml"), "{err}");
    let err =
        fails(
            bin()
                .arg("replay")
                .arg(&route)
                .args(["--soc-init", "60", "--cold-dp-seed", "1"]),
        );
    assert!(
        err.contains("--cold-dp-seed 1") && err.contains("0 (no seed)"),
        "{err}"
    );
    let err =
        fails(
            bin()
                .arg("replay")
                .arg(&route)
                .args(["--controller", "dp", "--dp-refine", "9"]),
        );
    assert!(
        err.contains("--dp-refine 9") && err.contains("0 (none) to 8 passes"),
        "{err}"
    );
    // The live loop's scheduling flags, refused before anything runs.
    for (flag, value, says) in [
        ("--cpus", "3-1", "runs backwards"),
        ("--cpus", "5000", "beyond"),
        ("--rt-priority", "0", "must be 1 to 99"),
        ("--threads", "0", "must be 1 to"),
    ] {
        let err = fails(bin().args(["run", "--set-speed", "50", flag, value]));
        assert!(
            err.contains(&format!("{flag} {value}")) && err.contains(says),
            "{err}"
        );
    }
}

fn tiny_grid(d: &Path) -> PathBuf {
    let p = d.join("grid.toml");
    std::fs::write(
        &p,
        r#"controller = "rule-based"
seed = 1
[[scenario]]
name = "hill"
v_entry_kmh = [70, 80]
v_max_kmh = [90, 100]
v_min_kmh = 50
soc_init_pct = [60, 70]
soc_min_below_init_pct = 20
section_length_m = 400
"#,
    )
    .unwrap();
    p
}

fn result_keys(p: &Path) -> Vec<String> {
    let mut k: Vec<String> = std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect();
    k.sort();
    k
}

#[test]
fn an_interrupted_sweep_resumes_where_it_stopped() {
    let d = dir("sweep-resume");
    let grid = tiny_grid(&d);
    let out = d.join("out");
    let first = ok(bin()
        .args(["sweep", "--quiet", "--max-cells", "3", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(&out));
    assert!(first.contains("3 cells run, 0 already finished"), "{first}");
    let shard = out.join("results.shard-1-of-1.csv");
    assert_eq!(result_keys(&shard).len(), 3);
    // A torn last line, as a kill mid-write leaves, is ignored and its cell rerun.
    let mut text = std::fs::read_to_string(&shard).unwrap();
    text.push_str("hill_ve80_vmax100_vmin50_soc70_min50_sec400,hill,80,10");
    std::fs::write(&shard, text).unwrap();
    let second = ok(bin()
        .args(["sweep", "--quiet", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(&out));
    assert!(
        second.contains("5 cells run, 3 already finished"),
        "{second}"
    );
    let third = ok(bin()
        .args(["sweep", "--quiet", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(&out));
    assert!(third.contains("0 cells run, 8 already finished"), "{third}");
    ok(bin().args(["sweep", "--merge", "--out"]).arg(&out));
    assert_eq!(result_keys(&out.join("results.csv")).len(), 8);
}

#[test]
fn shards_run_separately_merge_into_the_whole_sweep() {
    let d = dir("sweep-shards");
    let grid = tiny_grid(&d);
    let whole = d.join("whole");
    ok(bin()
        .args(["sweep", "--quiet", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(&whole));
    ok(bin().args(["sweep", "--merge", "--out"]).arg(&whole));
    let parts = d.join("parts");
    for k in 1..=3 {
        ok(bin()
            .args(["sweep", "--quiet", "--shard", &format!("{k}/3"), "--grid"])
            .arg(&grid)
            .arg("--out")
            .arg(&parts));
    }
    ok(bin().args(["sweep", "--merge", "--out"]).arg(&parts));
    // Same cells, same numbers, whichever way the sweep was split.
    assert_eq!(
        std::fs::read_to_string(whole.join("results.csv")).unwrap(),
        std::fs::read_to_string(parts.join("results.csv")).unwrap()
    );
    let shard_sizes: Vec<usize> = (1..=3)
        .map(|k| result_keys(&parts.join(format!("results.shard-{k}-of-3.csv"))).len())
        .collect();
    assert_eq!(shard_sizes, vec![3, 3, 2]);
    let err = fails(
        bin()
            .args(["sweep", "--shard", "4/3", "--grid"])
            .arg(&grid)
            .arg("--out")
            .arg(&parts),
    );
    assert!(err.contains("4/3"), "{err}");
}

#[test]
fn plot_writes_svg_and_png_and_refuses_other_types() {
    let d = dir("plot");
    let route = short_route(&d, "hill");
    let trace = d.join("t.mcap");
    ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--controller", "rule-based", "-o"])
        .arg(&trace));
    for ext in ["svg", "png"] {
        let out = d.join(format!("p.{ext}"));
        ok(bin().arg("plot").arg(&trace).arg("-o").arg(&out));
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.len() > 10_000, "{ext}: {} bytes", bytes.len());
        if ext == "svg" {
            let text = String::from_utf8(bytes).unwrap();
            assert!(
                text.contains("<svg")
                    && text.contains("SoC")
                    && text.contains("engine operating points")
            );
        } else {
            assert_eq!(&bytes[1..4], b"PNG");
        }
    }
    let err = fails(bin().arg("plot").arg(&trace).arg("-o").arg(d.join("p.gif")));
    assert!(err.contains(".gif"), "{err}");
    let err = fails(bin().arg("plot").arg(&route).arg("-o").arg(d.join("q.svg")));
    assert!(err.contains("replay trace"), "{err}");
    assert!(!d.join("q.svg").exists());
    no_leftovers(&d);
}

#[test]
fn bench_reports_latency_gap_to_dp_and_memory() {
    let d = dir("bench");
    let route = short_route(&d, "hill");
    let json = d.join("bench.json");
    let out = ok(bin()
        .arg("bench")
        .arg(&route)
        // Every 8th replan: on the real car the descent half of the hill burns no fuel, where a
        // relative gap is undefined and not sampled.
        .args(["--dp-every", "8", "--json"])
        .arg(&json));
    assert!(
        out.contains("gap to DP") && out.contains("peak memory"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["replans"], 48);
    assert_eq!(v["deadline_misses"], 0);
    assert!(v["dp_gap_samples"].as_u64().unwrap() >= 3);
    // The plan is within 0.5 % of the DP optimum of the same horizon.
    assert!(v["dp_gap_percent_max"].as_f64().unwrap() < 0.5, "{v}");
    assert!(v["peak_memory_mb"].as_f64().unwrap() > 0.0);
    for k in ["p50", "p99", "max"] {
        assert!(v["latency_ms"][k].as_f64().unwrap() > 0.0);
    }
    let p = &v["latency_percentiles_ms"];
    let q: Vec<f64> = ["p50", "p90", "p99", "p999", "max"]
        .iter()
        .map(|k| p[k].as_f64().unwrap())
        .collect();
    assert!(q[0] > 0.0 && q.windows(2).all(|w| w[0] <= w[1]), "{p}");
    // Steady-state replans allocate nothing, counted in the process itself.
    let a = &v["allocations_per_replan"];
    assert_eq!(a["replans"], 45, "{a}");
    assert_eq!(a["max"], 0, "{a}");
    // The step's time at every reference point, plain and prepared.
    let cases: Vec<&str> = v["step_ns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            assert!(c["ns"].as_f64().unwrap() > 0.0, "{c}");
            c["case"].as_str().unwrap()
        })
        .collect();
    assert_eq!(cases.len(), 8, "{cases:?}");
    assert!(cases.contains(&"climb_boost") && cases.contains(&"prepared_descent_regeneration"));
}

/// Topic rows of an MCAP file as JSON values.
fn topic_rows(path: &Path, topic: &str) -> Vec<serde_json::Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

/// The live input a car would have produced for the replayed drive: per segment the frames that
/// arrived, then the vehicle state at the segment's start (from the replay's own trace).
fn live_input(route_mcap: &Path, trace: &Path) -> (Vec<String>, Vec<f64>) {
    let route = ehorizon::Scenario::Hill
        .route(&ehorizon::ScenarioParams {
            section_length_m: 600.0,
            ..Default::default()
        })
        .unwrap();
    let speed =
        ehorizon::SpeedPlan::cruise(&route, &ehorizon::CruiseParams::thesis_default()).unwrap();
    let vehicle = hev_model::Vehicle::ioniq().unwrap();
    let s0 = ems::initial_state(&vehicle, &route, &speed, 0.6);
    let frames = topic_rows(route_mcap, "/ehorizon/adasis");
    let states = topic_rows(trace, "/vehicle/state");
    let demands: Vec<f64> = topic_rows(trace, "/powertrain")
        .iter()
        .map(|p| p["demand"].as_f64().unwrap())
        .collect();
    let mut segments = Vec::new();
    for i in 0..states.len() {
        let mut text = String::new();
        for f in frames
            .iter()
            .filter(|f| f["segment"].as_u64() == Some(i as u64))
        {
            text += &format!(
                "{{\"t\": {i}, \"frame\": \"{}\"}}\n",
                f["frame_hex"].as_str().unwrap()
            );
        }
        let (v, soc, gear) = if i == 0 {
            (s0.speed_mps, s0.soc, s0.gear as u64)
        } else {
            let s = &states[i - 1];
            (
                s["speed_mps"].as_f64().unwrap(),
                s["soc"].as_f64().unwrap(),
                s["gear"].as_u64().unwrap(),
            )
        };
        text += &format!("{{\"t\": {i}, \"state\": {{\"position_m\": {}, \"speed_mps\": {v}, \"soc\": {soc}, \"gear\": {gear}}}}}\n", i as f64 * 50.0);
        segments.push(text);
    }
    (segments, demands)
}

fn demands_of(stdout: &str) -> Vec<f64> {
    stdout
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["demand"]
                .as_f64()
                .unwrap()
        })
        .collect()
}

#[test]
fn live_mode_over_stdin_and_udp_matches_replay() {
    use std::io::{BufRead, BufReader, Write};
    let (_d, route, segments, replayed) = live_fixture("live");
    assert_eq!(segments.len(), 48);

    // stdin, with garbage mixed in: it is counted and skipped.
    let mut child = live_run(&route, None, std::process::Stdio::piped());
    {
        let mut stdin = child.stdin.take().unwrap();
        stdin
            .write_all(b"this is not json\n{\"t\": 0, \"frame\": \"zz\"}\n")
            .unwrap();
        for s in &segments {
            stdin.write_all(s.as_bytes()).unwrap();
        }
        stdin.write_all(b"{\"end\": true}\n").unwrap();
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("\"bad_lines\":1") && stderr.contains("\"bad_frames\":1"),
        "{stderr}"
    );
    assert_eq!(
        demands_of(&String::from_utf8_lossy(&out.stdout)),
        replayed,
        "stdin commands differ from replay"
    );

    // UDP on loopback: one datagram per segment, waiting for each command; pinned to one CPU
    // (one worker thread), which must not change a command.
    let mut child = bin()
        .arg("run")
        .args(["--udp", "127.0.0.1:0", "--seed", "3", "--cpus", "0"])
        .arg("--speed-from")
        .arg(&route)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    err.read_line(&mut first).unwrap();
    let addr = first
        .trim()
        .strip_prefix("listening on ")
        .expect("listening line")
        .to_string();
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut got = Vec::new();
    for s in &segments {
        sock.send_to(s.as_bytes(), &addr).unwrap();
        let l = lines.next().unwrap().unwrap();
        got.push(
            serde_json::from_str::<serde_json::Value>(&l).unwrap()["demand"]
                .as_f64()
                .unwrap(),
        );
    }
    sock.send_to(b"{\"end\": true}\n", &addr).unwrap();
    assert!(child.wait().unwrap().success());
    assert_eq!(got, replayed, "UDP commands differ from replay");
}

/// A short hill route in its own directory, replayed with seed 3 (summary in `route.json`), and
/// the live input that feeds `hevmpc run` the replay's states, with the commands it must give.
fn live_fixture(name: &str) -> (Scratch, PathBuf, Vec<String>, Vec<f64>) {
    let d = dir(name);
    let route = short_route(&d, "hill");
    let trace = d.join("trace.mcap");
    ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--seed", "3", "--json"])
        .arg(d.join("route.json"))
        .arg("-o")
        .arg(&trace));
    let (segments, replayed) = live_input(&route, &trace);
    (d, route, segments, replayed)
}

/// `hevmpc run --seed 3 --speed-from ROUTE [--record OUT]` with piped stdin and stdout.
fn live_run(
    route: &Path,
    record: Option<&Path>,
    stderr: std::process::Stdio,
) -> std::process::Child {
    let mut cmd = bin();
    cmd.args(["run", "--seed", "3", "--speed-from"]).arg(route);
    if let Some(out) = record {
        cmd.arg("--record").arg(out);
    }
    cmd.stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// `hevmpc run --record`: the recording holds every frame, state and command of the live run,
/// and `hevmpc replay` drives it like a route (the plant's road is the announced grade).
#[test]
fn a_recorded_live_drive_replays_with_the_same_horizon_and_commands() {
    use std::io::Write;
    let (d, route, segments, replayed) = live_fixture("live-record");
    let drive = d.join("drive.mcap");
    let mut child = live_run(&route, Some(&drive), std::process::Stdio::piped());
    {
        let mut stdin = child.stdin.take().unwrap();
        stdin.write_all(b"{\"t\": 0, \"frame\": \"zz\"}\n").unwrap();
        for s in &segments {
            stdin.write_all(s.as_bytes()).unwrap();
        }
        stdin.write_all(b"{\"end\": true}\n").unwrap();
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("recorded 48 segments"), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(demands_of(&stdout), replayed);
    no_leftovers(&d);
    assert!(drive.exists() && !d.join("drive.mcap.partial").exists());

    // Everything it saw and did.
    let sent: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(topic_rows(&drive, "/ems/command"), sent);
    assert_eq!(topic_rows(&drive, "/live/state").len(), 48);
    let frames = |p: &Path| -> Vec<(u64, String)> {
        topic_rows(p, "/ehorizon/adasis")
            .iter()
            .map(|f| {
                (
                    f["segment"].as_u64().unwrap(),
                    f["frame_hex"].as_str().unwrap().to_string(),
                )
            })
            .filter(|(s, _)| *s < 48)
            .collect()
    };
    assert_eq!(
        frames(&drive),
        frames(&route),
        "frames or their segments differ"
    );
    let logs: Vec<String> = topic_rows(&drive, "/log")
        .iter()
        .map(|l| l["message"].as_str().unwrap().to_string())
        .collect();
    assert!(logs.iter().any(|m| m.contains("frame \"zz\"")), "{logs:?}");
    assert!(
        logs.iter().any(|m| m.contains("replay with --soc-init 60")),
        "{logs:?}"
    );
    let speeds: Vec<f64> = topic_rows(&drive, "/route/speed_target")
        .iter()
        .map(|r| r["speed_mps"].as_f64().unwrap())
        .collect();
    let route_speeds: Vec<f64> = topic_rows(&route, "/route/speed_target")
        .iter()
        .map(|r| r["speed_mps"].as_f64().unwrap())
        .collect();
    assert_eq!(speeds, route_speeds[..=48]);

    // Replayed offline: the controller sees the same frames; the plant drives the announced
    // grade (0.1 % resolution) instead of the true one, so the fuel agrees closely, not exactly.
    ok(bin()
        .arg("replay")
        .arg(&drive)
        .args(["--seed", "3", "--json"])
        .arg(d.join("drive.json"))
        .arg("-o")
        .arg(d.join("drive-trace.mcap")));
    let fuel = |p: &Path| -> f64 {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v["fuel_corrected_g"].as_f64().unwrap()
    };
    let (a, b) = (fuel(&d.join("route.json")), fuel(&d.join("drive.json")));
    assert!(
        (a / b - 1.0).abs() < 0.005,
        "route {a} g vs recorded drive {b} g"
    );
    let redriven = topic_rows(&d.join("drive-trace.mcap"), "/powertrain");
    assert_eq!(redriven.len(), 48);
    let same = redriven
        .iter()
        .zip(&replayed)
        .filter(|(p, r)| p["demand"].as_f64() == Some(**r))
        .count();
    println!("recorded drive replayed: {same} of 48 commands identical, fuel {a:.3} vs {b:.3} g");
    assert!(same >= 40, "only {same} of 48 commands identical");

    // A run that dies keeps its finished chunks: killed after 25 segments, the partial file holds
    // the 20 flushed ones (the last needs its end node, so 19 replay) with --recover, and is
    // refused without it.
    let partial_target = d.join("killed.mcap");
    let mut child = live_run(&route, Some(&partial_target), std::process::Stdio::null());
    let mut stdin = child.stdin.take().unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(child.stdout.take().unwrap()));
    for s in &segments[..25] {
        stdin.write_all(s.as_bytes()).unwrap();
        stdin.flush().unwrap();
        lines.next().unwrap().unwrap();
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = d.join("killed.mcap.partial");
    assert!(partial.exists() && !partial_target.exists());
    let msg = fails(bin().arg("replay").arg(&partial));
    assert!(msg.contains("--recover"), "{msg}");
    let out = run(bin()
        .arg("replay")
        .arg(&partial)
        .args(["--recover", "--seed", "3", "--json"])
        .arg(d.join("killed.json")));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("unfinished live recording"), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("killed.json")).unwrap()).unwrap();
    let m = v["distance_m"].as_f64().unwrap();
    assert!(
        (940.0..1250.0).contains(&m),
        "replayed {m} m of the killed drive"
    );
}

#[test]
fn live_mode_falls_back_to_rule_based_while_the_horizon_is_stalled() {
    // No frames at all: every segment is decided by the rule-based fallback, nothing crashes.
    let mut input = String::new();
    for i in 0..5 {
        input += &format!("{{\"t\": {i}, \"state\": {{\"position_m\": {}, \"speed_mps\": 20.0, \"soc\": 0.6, \"gear\": 5}}}}\n", i as f64 * 50.0);
    }
    let d = dir("live-stalled");
    let drive = d.join("stalled.mcap");
    let out = with_input(
        bin()
            .args(["run", "--set-speed", "72", "--record"])
            .arg(&drive),
        input.as_bytes(),
    );
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.lines().count(), 5);
    assert!(
        stdout
            .lines()
            .all(|l| l.contains("\"controller\":\"rule-based\"")),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("\"fallback_segments\":5"));
    // The recording says why, and still replays (on a flat road: nothing was announced).
    let logs: Vec<String> = topic_rows(&drive, "/log")
        .iter()
        .map(|l| l["message"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        logs.iter().filter(|m| m.contains("grade unknown")).count(),
        5
    );
    assert_eq!(
        logs.iter()
            .filter(|m| m.contains("rule-based fallback"))
            .count(),
        5
    );
    ok(bin()
        .arg("replay")
        .arg(&drive)
        .args(["--controller", "rule-based"]));
}

#[test]
fn a_corrupted_chunk_fails_its_crc_and_is_reported() {
    let d = dir("corrupt");
    let route = short_route(&d, "valley");
    let mut bytes = std::fs::read(&route).unwrap();
    // Flip one byte at several places of the data section: chunk payloads fail their CRC (or
    // their decompression), damaged record framing fails to parse — either way the file is damaged.
    let n = bytes.len();
    for k in 1..=6 {
        bytes[n * k / 10] ^= 0xA5;
    }
    let bad = d.join("corrupt.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let err = fails(
        bin()
            .arg("replay")
            .arg(&bad)
            .arg("-o")
            .arg(d.join("t.mcap")),
    );
    assert!(
        err.contains("corrupt.mcap") && err.contains("damaged") && err.contains("--recover"),
        "{err}"
    );
    assert!(!d.join("t.mcap").exists());
}

#[test]
fn gpx_routes_carry_location_fixes_into_the_trace() {
    let d = dir("gpx");
    let mut s = String::from(
        r#"<?xml version="1.0"?><gpx version="1.1" creator="t" xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>"#,
    );
    for i in 0..=150 {
        let dist = i as f64 * 20.0;
        let lat = 50.0 + dist / 6_371_008.8_f64 * 180.0 / std::f64::consts::PI;
        s += &format!(
            r#"<trkpt lat="{lat:.8}" lon="14.4"><ele>{:.1}</ele></trkpt>"#,
            200.0 + 0.03 * dist.min(1500.0)
        );
    }
    s += "</trkseg></trk></gpx>";
    let gpx = d.join("t.gpx");
    std::fs::write(&gpx, s).unwrap();
    let route = d.join("gpx.mcap");
    ok(bin()
        .args(["route", "--gpx"])
        .arg(&gpx)
        .arg("-o")
        .arg(&route));
    let trace = d.join("trace.mcap");
    ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--controller", "rule-based", "-o"])
        .arg(&trace));
    let fixes = topic_rows(&trace, "/vehicle/location");
    assert_eq!(fixes.len(), 60);
    let lat = fixes[30]["latitude"].as_f64().unwrap();
    assert!((lat - 50.0135).abs() < 0.001, "{lat}");
}

#[test]
fn a_finer_plant_than_the_plan_stays_close() {
    let d = dir("substeps");
    let route = short_route(&d, "hill");
    let fuel = |extra: &[&str], name: &str| -> f64 {
        let j = d.join(name);
        ok(bin()
            .arg("replay")
            .arg(&route)
            .args(extra)
            .arg("--json")
            .arg(&j));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&j).unwrap()).unwrap();
        v["fuel_corrected_g"].as_f64().unwrap()
    };
    // On the thesis profile: its engine has no time-based stop/start rules. On the real car the
    // minimum on/off times act per plant sub-step, which the 50 m plan cannot see: 2.0 % on this
    // route (docs/validation.md, known limitations).
    let thesis = workspace().join("data/vehicles/ioniq-hybrid-2020-thesis/vehicle.toml");
    let thesis = thesis.to_str().unwrap();
    let coarse = fuel(&["--vehicle", thesis], "a.json");
    let fine = fuel(&["--vehicle", thesis, "--substeps", "5"], "b.json");
    // Model mismatch (the plant integrates 10 m steps, the plan 50 m) costs well under 2 %.
    assert!((fine / coarse - 1.0).abs() < 0.02, "{coarse} vs {fine}");
}

#[test]
fn a_cycle_with_other_columns_needs_and_takes_columns() {
    let d = dir("columns");
    let csv = d.join("trip.csv");
    let mut text = String::from("Zeit [s],Tempo [km/h],Steigung [%]\n");
    for t in 0..=120 {
        let v = if t < 10 {
            7.2 * t as f64
        } else if t > 110 {
            7.2 * (120 - t) as f64
        } else {
            72.0
        };
        text += &format!("{t},{v},1.5\n");
    }
    std::fs::write(&csv, text).unwrap();
    let out = d.join("trip.mcap");
    let err = fails(
        bin()
            .args(["route", "--cycle"])
            .arg(&csv)
            .arg("-o")
            .arg(&out),
    );
    assert!(
        err.contains("Zeit [s],Tempo [km/h],Steigung [%]") && err.contains("--columns"),
        "{err}"
    );
    assert!(!out.exists());
    let said = ok(bin()
        .args(["route", "--cycle"])
        .arg(&csv)
        .args([
            "--columns",
            "time=Zeit [s]:s,speed=Tempo [km/h]:km/h,grade=Steigung [%]:%",
            "-o",
        ])
        .arg(&out));
    // 1.5 % over the ~2.2 km driven: about 33 m of climb.
    assert!(said.contains("altitude 0–3"), "{said}");
    let s = ok(bin()
        .arg("replay")
        .arg(&out)
        .args(["--controller", "rule-based"]));
    assert!(s.contains("fuel"), "{s}");
}

#[test]
fn shipped_data_lists_and_exports_without_overwriting() {
    let d = dir("data-export");
    let list = ok(bin().args(["data", "list"]));
    assert!(
        list.contains("vehicles/ioniq-hybrid-2020/vehicle.toml"),
        "{list}"
    );
    assert!(list.contains("controllers/rule-based.toml"), "{list}");
    ok(bin().args(["data", "export"]).arg(&*d));
    let toml = d.join("vehicles/ioniq-hybrid-2020-thesis/vehicle.toml");
    std::fs::write(&toml, "edited").unwrap();
    let err = fails(bin().args(["data", "export"]).arg(&*d));
    assert!(err.contains("--force") && err.contains("exists"), "{err}");
    assert_eq!(std::fs::read_to_string(&toml).unwrap(), "edited");
    ok(bin().args(["data", "export", "--force"]).arg(&*d));
    assert_eq!(
        std::fs::read_to_string(&toml).unwrap(),
        std::fs::read_to_string(
            workspace().join("data/vehicles/ioniq-hybrid-2020-thesis/vehicle.toml")
        )
        .unwrap()
    );
    no_leftovers(&d.join("vehicles/ioniq-hybrid-2020"));
}

/// The rows of the Markdown table under `heading` in `doc`, without the latency column (the
/// last), as lists of cells.
fn table_rows(doc: &str, heading: &str) -> Vec<Vec<String>> {
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("docs/results.md has no table `{heading}`"));
    doc[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            let cells: Vec<String> = l.split('|').map(|c| c.trim().to_string()).collect();
            cells[1..cells.len() - 2].to_vec()
        })
        .collect()
}

#[test]
fn docs_results_are_what_compare_prints() {
    // One table of docs/results.md (scripts/results.sh) against a fresh `hevmpc compare`, every
    // controller but rh-dp (minutes of DP per route; its row is checked by the script alone).
    let d = dir("results-doc");
    let doc = std::fs::read_to_string(workspace().join("docs/results.md")).unwrap();
    let heading = "### real car — descent (SoC 60 %, SoC_min 60 %; J1711 also from 65, 70 %)";
    let expected: Vec<Vec<String>> = table_rows(&doc, heading)
        .into_iter()
        .filter(|r| r[0] != "rh-dp")
        .collect();
    assert_eq!(expected.len(), 6, "{expected:?}");
    let route = d.join("descent.mcap");
    ok(bin()
        .args(["route", "--scenario", "descent", "-o"])
        .arg(&route));
    let md = d.join("t.md");
    ok(bin()
        .arg("compare")
        .arg(&route)
        .args([
            "--controllers",
            "abc,thesis,rule-based,ecms,ecms-adaptive,dp",
            "--soc-init",
            "60",
            "--soc-min",
            "60",
            "--j1711",
            "65,70",
            "--threads",
            "2",
            "--deadline-ms",
            "60000",
            "--seed",
            "1",
            "--dp-grid",
            "1601",
            "--markdown",
        ])
        .arg(&md));
    let fresh = format!("{heading}\n\n{}", std::fs::read_to_string(&md).unwrap());
    assert_eq!(table_rows(&fresh, heading), expected);
}

/// Every table of docs/results.md: DP's fuel at ΔSoC = 0 is at most every other controller's
/// plus 0.05 % (issue 13's bound), but for the exceptions listed here, which must still be
/// exceptions (so that a fix updates the list, and a new exception fails). Read from the `vs DP`
/// column (computed from the unrounded figures; the grams are printed to 0.1 g, too coarse for
/// 0.05 % of a 55 g trip).
#[test]
fn dp_is_the_lowest_fuel_in_every_results_table() {
    // (table heading start, controller): where DP is not a bound (docs/results.md says why: ECMS
    // is not slew-limited, DP plans under the slew limit). The real car's descent, where DP kept
    // a margin from an interpolated jump in its cost-to-go, left the list with the tube passes.
    const KNOWN: [(&str, &str); 1] = [("thesis profile — hill", "ecms")];
    let doc = std::fs::read_to_string(workspace().join("docs/results.md")).unwrap();
    let generated = doc
        .split("<!-- results:begin -->")
        .nth(1)
        .and_then(|g| g.split("<!-- results:end -->").next())
        .expect("the generated part");
    let mut tables = 0;
    let mut found = Vec::new();
    for block in generated.split("\n### ").skip(1) {
        let title = block.lines().next().unwrap();
        let rows = table_rows(block, title);
        let fuel =
            |r: &Vec<String>| -> f64 { r[4].trim_start_matches('⚠').trim().parse().unwrap() };
        let vs_dp_pct =
            |r: &Vec<String>| -> f64 { r[6].trim_end_matches('%').trim().parse().unwrap() };
        let dp_row = rows.iter().find(|r| r[0] == "dp").expect("a dp row");
        assert_eq!(vs_dp_pct(dp_row), 0.0, "{title}: the vs DP column");
        let dp = fuel(dp_row);
        for r in rows.iter().filter(|r| r[0] != "dp") {
            if vs_dp_pct(r) < -0.05 {
                found.push((title.to_string(), r[0].clone(), fuel(r), dp));
            }
        }
        tables += 1;
    }
    assert_eq!(tables, 10, "ten tables");
    let unexpected: Vec<_> = found
        .iter()
        .filter(|(t, c, _, _)| !KNOWN.iter().any(|(k, kc)| t.starts_with(k) && c == kc))
        .collect();
    assert!(
        unexpected.is_empty(),
        "below DP by more than 0.05 %: {unexpected:?}"
    );
    for (k, kc) in KNOWN {
        assert!(
            found.iter().any(|(t, c, _, _)| t.starts_with(k) && c == kc),
            "{k} {kc} is no longer below DP: take it off the list"
        );
    }
}

#[test]
fn a_trip_that_ends_parked_for_hours_says_its_charge_balance_was_out_of_reach() {
    let d = dir("parked");
    let csv = d.join("parked.csv");
    // FASTSim's layout: 2 km at 72 km/h, then 8 h 20 min standing (accessories on), as the
    // long-haul cycle ends.
    let mut text = String::from("cycSecs,cycMps,cycGrade\n");
    for t in 0..=30_120 {
        let v = match t {
            0..=9 => 2.0 * t as f64,
            10..=109 => 20.0,
            110..=119 => 2.0 * (120 - t) as f64,
            _ => 0.0,
        };
        text += &format!("{t},{v},0\n");
    }
    std::fs::write(&csv, text).unwrap();
    let route = d.join("parked.mcap");
    ok(bin()
        .args(["route", "--cycle"])
        .arg(&csv)
        .arg("-o")
        .arg(&route));
    let json = d.join("rb.json");
    let said = ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--controller", "rule-based", "--json"])
        .arg(&json));
    assert!(
        said.contains("charge balance out of reach on this route: full generation on every segment ends at 20.00 %"),
        "{said}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let reach = &summary["soc_end_reach"];
    assert!(
        (reach["highest_pct"].as_f64().unwrap() - 20.0).abs() < 1e-9,
        "{summary}"
    );
    // The same route without the stop: the balance is within reach, nothing of it is said.
    let short = d.join("short.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(
        &short,
        text.lines().take(200).collect::<Vec<_>>().join("\n"),
    )
    .unwrap();
    let route = d.join("short.mcap");
    ok(bin()
        .args(["route", "--cycle"])
        .arg(&short)
        .arg("-o")
        .arg(&route));
    let said = ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--controller", "rule-based"]));
    assert!(!said.contains("out of reach"), "{said}");
}
