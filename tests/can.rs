//! The CAN side: `hevmpc replay --can-log` writes a drive's bus as a candump -L log, `hevmpc run
//! --can-in` drives on such a log and sends its demands as CAN frames, `hevmpc route --can-log`
//! turns a log back into a route recording.

use std::path::Path;

use super::{bin, demands_of, fails, live_fixture, ok, topic_rows, with_input};

/// `hevmpc run --seed 3 --speed-from ROUTE --can-in - …` fed `input`; (stdout, stderr).
fn run_on_can(route: &Path, input: &str, extra: &[&str]) -> (String, String) {
    let out = with_input(
        bin()
            .args(["run", "--seed", "3", "--speed-from"])
            .arg(route)
            .args(["--can-in", "-"])
            .args(extra),
        input.as_bytes(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The payloads of the frames on `id` (3 hex digits) in a candump log, in order.
fn payloads(log: &str, id: &str) -> Vec<String> {
    log.lines()
        .filter_map(|l| l.split_whitespace().nth(2))
        .filter_map(|f| f.split_once('#'))
        .filter(|(i, _)| *i == id)
        .map(|(_, d)| d.to_string())
        .collect()
}

#[test]
fn a_replayed_bus_fed_back_to_the_live_loop_gives_the_same_demands() {
    let (d, route, _, replayed) = live_fixture("can-loop");
    let log = d.join("bus.log");
    ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--seed", "3", "--can-log"])
        .arg(&log));
    let bus = std::fs::read_to_string(&log).unwrap();
    let demand_frames = payloads(&bus, "200");
    assert_eq!(
        demand_frames.len(),
        replayed.len(),
        "one demand frame per segment"
    );
    assert!(payloads(&bus, "3A0").len() > 100, "the ADASIS frames");
    // Without its demand and status frames, plus bad lines and frames, which are counted.
    let mut input: String = bus
        .lines()
        .filter(|l| !l.contains(" 200#") && !l.contains(" 201#"))
        .map(|l| format!("{l}\n"))
        .collect();
    input.insert_str(
        0,
        "not a candump line\n(0.0) can0 3A0#0011\n(0.0) can0 3A0#E000000000000000\n(0.0) can0 123#00\n(0.0) can0 100#R\n",
    );
    let can_out = d.join("out.log");
    let (stdout, stderr) = run_on_can(&route, &input, &["--can-out", can_out.to_str().unwrap()]);
    assert_eq!(
        demands_of(&stdout),
        replayed,
        "JSON commands differ from replay"
    );
    assert!(
        stderr.contains("\"bad_lines\":1")
            && stderr.contains("\"bad_frames\":2")
            && stderr.contains("\"other_frames\":2")
            && stderr.contains("\"states\":48"),
        "{stderr}"
    );
    let sent = std::fs::read_to_string(&can_out).unwrap();
    assert_eq!(
        payloads(&sent, "200"),
        demand_frames,
        "CAN demands differ from replay"
    );
    assert_eq!(payloads(&sent, "201").len(), replayed.len());

    // The whole log, its own demand frames included: they are recognised and ignored.
    let (stdout, stderr) = run_on_can(&route, &bus, &[]);
    assert_eq!(demands_of(&stdout), replayed);
    assert!(stderr.contains("\"command_frames_in\":96"), "{stderr}");

    // `--can-out -`: stdout carries candump lines only (for canplayer); JSON to --commands.
    let commands = d.join("commands.jsonl");
    let (stdout, _) = run_on_can(
        &route,
        &input,
        &["--can-out", "-", "--commands", commands.to_str().unwrap()],
    );
    assert!(stdout.lines().all(canbus_line), "{stdout}");
    assert_eq!(payloads(&stdout, "200"), demand_frames);
    assert_eq!(
        demands_of(&std::fs::read_to_string(&commands).unwrap()),
        replayed
    );
}

fn canbus_line(l: &str) -> bool {
    l.starts_with('(') && l.contains(") can0 ") && l.contains('#')
}

#[test]
fn a_can_log_becomes_a_route_recording() {
    let (d, route, _, _) = live_fixture("can-route");
    let log = d.join("bus.log");
    ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--seed", "3", "--controller", "rule-based", "--can-log"])
        .arg(&log));
    let back = d.join("from-can.mcap");
    let out = ok(bin()
        .arg("route")
        .arg("--can-log")
        .arg(&log)
        .arg("-o")
        .arg(&back));
    assert!(out.contains("48 segments"), "{out}");
    let grade = |p: &Path| -> Vec<f64> {
        topic_rows(p, "/route/profile")
            .iter()
            .map(|r| r["grade"].as_f64().unwrap())
            .collect()
    };
    let (a, b) = (grade(&route), grade(&back));
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!((x - y).abs() <= 0.0005, "segment {i}: {x} vs {y}");
    }
    // The speed target is what the car drove: the replay's speeds at each segment's start.
    let target: Vec<f64> = topic_rows(&back, "/route/speed_target")
        .iter()
        .map(|s| s["speed_mps"].as_f64().unwrap())
        .collect();
    assert_eq!(target.len(), 49);
    // Node 0 is the loop's initial speed; the trace's state k is the end of segment k, i.e.
    // node k + 1.
    let rb_trace = d.join("rb.mcap");
    ok(bin()
        .arg("replay")
        .arg(&route)
        .args(["--controller", "rule-based", "-o"])
        .arg(&rb_trace));
    let rb: Vec<f64> = topic_rows(&rb_trace, "/vehicle/state")
        .iter()
        .map(|s| s["speed_mps"].as_f64().unwrap())
        .collect();
    assert_eq!(&target[1..48], &rb[..47]);
    ok(bin().arg("replay").arg(&back).args(["--controller", "abc"]));
    // A log without states is refused with the reason.
    let empty = d.join("empty.log");
    std::fs::write(&empty, "(0.0) can0 3A0#C000000280000340\n").unwrap();
    let err = fails(
        bin()
            .arg("route")
            .arg("--can-log")
            .arg(&empty)
            .arg("-o")
            .arg(d.join("x.mcap")),
    );
    assert!(err.contains("no complete vehicle state"), "{err}");
}
