//! A mutational fuzz harness on the stable toolchain, over every input path: the MCAP route and
//! trace readers, the ADASIS frame decoder and reconstructor, the live line parser, the CSV,
//! cycle and GPX importers and the vehicle loader. Each target starts from real files (a route
//! recording, a trace, a live input, the shipped cycles and vehicle), mutates them (bit flips,
//! byte runs, cuts, splices, numbers replaced by extremes) with a seeded RNG and checks that the
//! code returns — Ok or a clear Err — without panicking.
//!
//! Run by `.ci/run` as `cargo test -p hevmpc fuzz_ -- --ignored` (the test profile: optimised,
//! with overflow checks) with `HEVMPC_FUZZ_SECS` seconds per target (default 2).
//! `HEVMPC_FUZZ_SEED` (default 0, the one `.ci/run` uses) picks another stream of mutations, for
//! longer searches beside CI's. A crashing input is written to `target/fuzz-crashes/` and fails
//! the test; it then becomes a regression test.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn budget() -> Duration {
    let secs = std::env::var("HEVMPC_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(2.0);
    Duration::from_secs_f64(secs)
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A scratch directory for one target's inputs, removed when the target ends.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("hevmpc-fuzz-{name}-"))
        .tempdir()
        .unwrap()
}

const EXTREMES: [&str; 10] = [
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "18446744073709551615",
    "-1",
];

/// One mutation of `seed`.
fn mutate(rng: &mut ChaCha8Rng, seed: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut b = seed.to_vec();
    let rounds = rng.random_range(1..=4);
    for _ in 0..rounds {
        if b.is_empty() {
            b.push(rng.random());
            continue;
        }
        let at = rng.random_range(0..b.len());
        match rng.random_range(0..7) {
            0 => b[at] ^= 1 << rng.random_range(0..8),
            1 => {
                let n = rng.random_range(1..=16).min(b.len() - at);
                for x in &mut b[at..at + n] {
                    *x = rng.random();
                }
            }
            2 => b.truncate(at),
            3 => {
                let n = rng.random_range(1..=64);
                let run: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                b.splice(at..at, run);
            }
            4 => {
                let other = &corpus[rng.random_range(0..corpus.len())];
                if !other.is_empty() {
                    let from = rng.random_range(0..other.len());
                    let n = rng.random_range(1..=256).min(other.len() - from);
                    b.splice(at..at, other[from..from + n].iter().copied());
                }
            }
            5 => {
                // A number in text replaced by an extreme.
                let start = b[at..]
                    .iter()
                    .position(|c| c.is_ascii_digit())
                    .map(|i| at + i);
                if let Some(s) = start {
                    let end = b[s..]
                        .iter()
                        .position(|c| !(c.is_ascii_digit() || *c == b'.' || *c == b'e'))
                        .map_or(b.len(), |i| s + i);
                    let e = EXTREMES[rng.random_range(0..EXTREMES.len())];
                    b.splice(s..end, e.bytes());
                }
            }
            _ => {
                // Little-endian length fields: a u64 set to something huge.
                let n = 8.min(b.len() - at);
                let v: u64 = if rng.random() { u64::MAX } else { rng.random() };
                b[at..at + n].copy_from_slice(&v.to_le_bytes()[..n]);
            }
        }
    }
    b
}

/// The stream of mutations (`HEVMPC_FUZZ_SEED`, default 0).
fn stream() -> u64 {
    std::env::var("HEVMPC_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

/// Feeds mutations of `seeds` to `check` for the time budget; a panic is saved and fails.
fn fuzz(name: &str, seeds: Vec<Vec<u8>>, mut check: impl FnMut(&[u8])) {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6865_766d_7063 ^ name.len() as u64);
    let stream = stream();
    rng.set_stream(stream);
    let t0 = Instant::now();
    let mut runs = 0u64;
    // The seeds themselves first, then mutations.
    let mut next = seeds.clone();
    while t0.elapsed() < budget() || !next.is_empty() {
        let input = next.pop().unwrap_or_else(|| {
            let s = &seeds[rng.random_range(0..seeds.len())];
            mutate(&mut rng, s, &seeds)
        });
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(&input)));
        runs += 1;
        if caught.is_err() {
            let dir = workspace().join("target/fuzz-crashes");
            let _ = std::fs::create_dir_all(&dir);
            let file = dir.join(format!("{name}-{runs}.bin"));
            let _ = std::fs::write(&file, &input);
            panic!(
                "{name}: input {runs} of stream {stream} crashed; saved as {}",
                file.display()
            );
        }
    }
    eprintln!(
        "fuzz {name}: {runs} inputs of stream {stream} in {:.1} s, no crash",
        t0.elapsed().as_secs_f64()
    );
}

/// The live loop the input targets drive: the real car at a constant set speed, replans cut off
/// after 2 ms (the fuzzer is after crashes, not plans).
fn fuzzed_live() -> crate::live::Live {
    let vehicle = hev_model::Vehicle::ioniq().unwrap();
    let abc = ems::receding_abc::RecedingAbcConfig {
        deadline_s: Some(0.002),
        ..Default::default()
    };
    crate::live::Live::new(ems::supervisor::Supervisor::new(
        &vehicle,
        ems::rule_based::RuleBasedParams::default(),
        ems::supervisor::Targets::Constant(19.4),
        50.0,
        abc,
        None,
    ))
}

fn route_seed(dir: &Path) -> Vec<u8> {
    let route = ehorizon::Scenario::Hill
        .route(&ehorizon::ScenarioParams {
            section_length_m: 300.0,
            ..Default::default()
        })
        .unwrap();
    let speed =
        ehorizon::SpeedPlan::cruise(&route, &ehorizon::CruiseParams::thesis_default()).unwrap();
    let rec = recording::RouteRecording::record(route, speed, Default::default()).unwrap();
    let p = dir.join("seed.mcap");
    rec.write(&p).unwrap();
    std::fs::read(p).unwrap()
}

#[test]
#[ignore = "time-bounded fuzzing: run by .ci/run"]
fn fuzz_mcap_route_and_trace_readers() {
    let scratch_dir = scratch("mcap");
    let d = scratch_dir.path();
    let seeds = vec![route_seed(d)];
    let p = d.join("in.mcap");
    fuzz("mcap", seeds, |b| {
        std::fs::write(&p, b).unwrap();
        for recover in [false, true] {
            let _ = recording::RouteRecording::read(&p, recover);
        }
        let _ = recording::mcap_io::read_all(&p);
    });
}

#[test]
#[ignore = "time-bounded fuzzing: run by .ci/run"]
fn fuzz_adasis_decoder_and_reconstructor() {
    let scratch_dir = scratch("adasis");
    let d = scratch_dir.path();
    let rec = recording::RouteRecording::read(
        &{
            let p = d.join("seed.mcap");
            std::fs::write(&p, route_seed(d)).unwrap();
            p
        },
        false,
    )
    .unwrap()
    .0;
    let frames: Vec<Vec<u8>> = rec
        .messages
        .iter()
        .flatten()
        .map(|m| m.encode().to_vec())
        .collect();
    // A stream of frames: decode each, push what decodes, query the horizon.
    let seeds = vec![frames.concat()];
    fuzz("adasis", seeds, |b| {
        let mut recon = ehorizon::Reconstructor::new(Default::default());
        let mut out = Vec::new();
        for f in b.chunks(8) {
            let mut frame = [0u8; 8];
            frame[..f.len()].copy_from_slice(f);
            if let Ok(m) = ehorizon::Message::decode(frame) {
                let _ = recon.push(&m);
            }
        }
        recon.segments_ahead(50.0, 160, &mut out);
        let _ = recon.known_ahead_m();
    });
}

#[test]
#[ignore = "time-bounded fuzzing: run by .ci/run"]
fn fuzz_live_line_parser() {
    let seeds: Vec<Vec<u8>> = [
        "{\"t\": 0, \"state\": {\"position_m\": 0, \"speed_mps\": 19.4, \"soc\": 0.6, \"gear\": 5}}",
        "{\"t\": 1, \"frame\": \"1f00000000000000\"}",
        "{\"t\": 2, \"state\": {\"position_m\": 50, \"speed_mps\": 19.4, \"soc\": 0.6, \"gear\": 5, \"engine_on\": true}}",
        "{\"end\": true}",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    let mut live = fuzzed_live();
    let mut sink = std::io::sink();
    fuzz("live", seeds, |b| {
        for line in b.split(|&c| c == b'\n') {
            let _ = live.line_bytes(line, false, &mut sink);
        }
    });
}

#[test]
#[ignore = "time-bounded fuzzing: run by .ci/run"]
fn fuzz_route_importers() {
    let scratch_dir = scratch("import");
    let d = scratch_dir.path();
    let w = workspace();
    let cycle = std::fs::read(w.join("data/cycles/udds.csv")).unwrap();
    let csv = b"distance_m,grade_percent\n0,0\n1000,5\n2000,-3\n3000,0\n".to_vec();
    let gpx = br#"<?xml version="1.0"?><gpx version="1.1" creator="t"><trk><name>t</name><trkseg>
<trkpt lat="50.0" lon="8.0"><ele>100</ele></trkpt><trkpt lat="50.001" lon="8.0"><ele>105</ele></trkpt>
<trkpt lat="50.002" lon="8.0"><ele>110</ele></trkpt><trkpt lat="50.004" lon="8.001"><ele>108</ele></trkpt>
</trkseg></trk></gpx>"#
        .to_vec();
    let seeds = vec![cycle, csv, gpx];
    let p = d.join("in.txt");
    fuzz("import", seeds, |b| {
        std::fs::write(&p, b).unwrap();
        let _ = ehorizon::import::route_from_drive_cycle(&p, 50.0);
        let _ = ehorizon::import::route_from_distance_csv(&p, 50.0);
        let _ = ehorizon::import::route_from_gpx(&p, 50.0);
    });
}

#[test]
#[ignore = "time-bounded fuzzing: run by .ci/run"]
fn fuzz_vehicle_loader() {
    let scratch_dir = scratch("vehicle");
    let d = scratch_dir.path();
    let src = workspace().join("data/vehicles/ioniq-hybrid-2020");
    let names: Vec<String> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    for n in &names {
        std::fs::copy(src.join(n), d.join(n)).unwrap();
    }
    // Each input replaces one of the files (chosen by its first byte) with a mutation of it.
    let originals: Vec<Vec<u8>> = names
        .iter()
        .map(|n| std::fs::read(src.join(n)).unwrap())
        .collect();
    let seeds: Vec<Vec<u8>> = originals
        .iter()
        .enumerate()
        .map(|(i, b)| [vec![i as u8], b.clone()].concat())
        .collect();
    fuzz("vehicle", seeds, |b| {
        let Some((&which, body)) = b.split_first() else {
            return;
        };
        let i = which as usize % names.len();
        std::fs::write(d.join(&names[i]), body).unwrap();
        if let Ok(v) = hev_model::Vehicle::load(d.join("vehicle.toml")) {
            // A vehicle that loads must step without panicking.
            let seg = hev_model::Segment {
                length_m: 50.0,
                grade: 0.02,
                target_speed_mps: 20.0,
                max_speed_mps: 25.0,
                coast: true,
                dwell_s: 5.0,
            };
            let _ = v.step(&hev_model::VehicleState::new(18.0, 0.6, 3), 0.3, &seg);
        }
        std::fs::write(d.join(&names[i]), &originals[i]).unwrap();
    });
}

/// The CAN target's seeds and its check: candump lines through the live loop's CAN input, and the
/// same bytes as a DBC, parsed and used.
fn can_target() -> (Vec<Vec<u8>>, impl FnMut(&[u8])) {
    let db = crate::live_can::database(None).unwrap();
    let bus = canbus::VehicleBus::from_dbc(&db).unwrap();
    let state = ems::supervisor::StateReport {
        position_m: 50.0,
        speed_mps: 19.4,
        soc: 0.6,
        gear: 5,
        engine_on: None,
    };
    let mut log = canbus::bus_log::BusLog::new(&bus, "can0");
    log.adasis(
        0.0,
        (canbus::DEFAULT_ADASIS_ID, false),
        [0x31, 0x1a, 0xbc, 0, 0x0a, 0x40, 0x0f, 0x80],
    );
    log.state(0.0, &state).unwrap();
    let lines = log.into_text();
    // Seeds: a bus log (one line per input, and all of it) and the shipped DBC.
    let mut seeds: Vec<Vec<u8>> = lines.lines().map(|l| l.as_bytes().to_vec()).collect();
    seeds.push(lines.as_bytes().to_vec());
    seeds.push(canbus::SHIPPED_DBC.as_bytes().to_vec());
    let mut live = fuzzed_live();
    let mut bridge = crate::live_can::CanBridge::new(
        &db,
        vec![(canbus::DEFAULT_ADASIS_ID, false)],
        Some(crate::live_can::Sink::Null),
        None,
    )
    .unwrap();
    let check = move |b: &[u8]| {
        let mut sink = std::io::sink();
        let text = String::from_utf8_lossy(b);
        for line in text.lines() {
            let _ = live.can_line(line, &mut sink, &mut bridge);
        }
        // The same bytes as a DBC: parsed, and if it parses, its signals used.
        if let Ok(d) = canbus::Database::parse(&text, "fuzz.dbc") {
            for m in &d.messages {
                let data = vec![0xA5u8; m.size];
                let _ = m.decode(&data);
                let values: Vec<(&str, f64)> =
                    m.signals.iter().map(|s| (s.name.as_str(), 1.0)).collect();
                let _ = m.encode(&values);
            }
            if let Ok(vb) = canbus::VehicleBus::from_dbc(&d) {
                let _ = vb.state_frames(&state);
            }
        }
    };
    (seeds, check)
}

#[test]
#[ignore = "time-bounded fuzzing: run by .ci/run"]
fn fuzz_can_log_and_dbc() {
    let (seeds, check) = can_target();
    fuzz("can", seeds, check);
}

/// Inputs the harness once crashed on (`tests/fixtures/fuzz/can-*.bin`) stay fixed.
#[test]
fn can_inputs_that_once_crashed_do_not() {
    let (_, mut check) = can_target();
    let dir = workspace().join("tests/fixtures/fuzz");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.file_name().unwrap().to_string_lossy().starts_with("can-") {
            check(&std::fs::read(&p).unwrap());
            n += 1;
        }
    }
    assert!(n > 0, "no regression inputs in {}", dir.display());
}
