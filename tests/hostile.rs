//! Issue 12's reproductions, one test per defect class: hostile inputs get a clear error (or, in
//! the live loop, a counted skip), a non-zero exit where the command fails, no panic, no abort,
//! no hang, nothing destroyed and nothing left behind.

use std::io::Write;
use std::path::Path;
use std::process::Stdio;

use super::{
    bin, custom_recording, dir, fails, info, no_leftovers, ok, run, short_route, workspace,
};

/// The command failed cleanly: not by a panic or an abort.
fn no_crash(err: &str) {
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "crashed: {err}"
    );
}

fn patched(from: &Path, to: &Path, edit: impl Fn(&mut Vec<u8>)) {
    let mut b = std::fs::read(from).unwrap();
    edit(&mut b);
    std::fs::write(to, b).unwrap();
}

/// Offset of the first chunk record's compressed data.
fn first_chunk_data(b: &[u8]) -> usize {
    let mut i = 8;
    loop {
        let op = b[i];
        let len = u64::from_le_bytes(b[i + 1..i + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            let j = i + 9 + 8 + 8 + 8 + 4;
            let clen = u32::from_le_bytes(b[j..j + 4].try_into().unwrap()) as usize;
            return j + 4 + clen + 8;
        }
        i += 9 + len;
    }
}

#[test]
fn class1_mcap_length_and_chunk_damage_are_errors_not_crashes() {
    let d = dir("h1");
    let route = short_route(&d, "hill");
    let long = d.join("len.mcap");
    patched(&route, &long, |b| b[9..17].copy_from_slice(&[0xff; 8]));
    let flip = d.join("flip.mcap");
    patched(&route, &flip, |b| {
        let at = first_chunk_data(b) + 20;
        b[at] ^= 0x10;
    });
    for (p, why) in [(&long, "length exceeds"), (&flip, "damaged")] {
        for cmd in [vec!["replay"], vec!["compare"], vec!["bench"]] {
            let err = fails(bin().args(&cmd).arg(p));
            no_crash(&err);
            assert!(
                err.contains(p.file_name().unwrap().to_str().unwrap()) && err.contains(why),
                "{err}"
            );
        }
        // Nothing whole is readable: said as such (which part is missing), not a crash.
        let err = fails(bin().arg("replay").arg(p).arg("--recover"));
        no_crash(&err);
        assert!(
            err.contains("empty") || err.contains("missing topic"),
            "{err}"
        );
    }
    let err = fails(bin().arg("plot").arg(&flip).arg("-o").arg(d.join("p.svg")));
    no_crash(&err);
    no_leftovers(&d);
}

#[test]
fn class2_route_sizes_are_bounded_before_allocation() {
    let d = dir("h2");
    let csv = d.join("far.csv");
    std::fs::write(&csv, "distance_m,grade\n0,0\n1e15,0\n").unwrap();
    let err = fails(
        bin()
            .args(["route", "--csv"])
            .arg(&csv)
            .arg("-o")
            .arg(d.join("a.mcap")),
    );
    assert!(err.contains("far.csv") && err.contains("200000"), "{err}");
    let cyc = d.join("gap.csv");
    std::fs::write(
        &cyc,
        "cycSecs,cycMps,cycGrade\n0,0,0\n1,10,0\n1e12,10,0\n1000000000001,0,0\n",
    )
    .unwrap();
    let err = fails(
        bin()
            .args(["route", "--cycle"])
            .arg(&cyc)
            .arg("-o")
            .arg(d.join("b.mcap")),
    );
    assert!(err.contains("gap.csv") && err.contains("200000"), "{err}");
    let err = fails(
        bin()
            .args([
                "route",
                "--scenario",
                "hill",
                "--section-length",
                "1e12",
                "-o",
            ])
            .arg(d.join("c.mcap")),
    );
    assert!(err.contains("200000"), "{err}");
    let err = fails(bin().args(["replay", "/dev/zero"]));
    assert!(
        err.contains("/dev/zero") && err.contains("not a regular file"),
        "{err}"
    );
    no_leftovers(&d);
}

/// Runs the live loop on `input` with a constant set speed; (stdout, stderr, exit ok).
fn live(input: &[u8], extra: &[&str]) -> (String, String, bool) {
    live_in_parts(&[input], std::time::Duration::ZERO, extra)
}

/// [`live`] fed `parts` one after another, `pause` between them (the pipe holds the writer
/// back until the loop has read nearly all of a part).
fn live_in_parts(
    parts: &[&[u8]],
    pause: std::time::Duration,
    extra: &[&str],
) -> (String, String, bool) {
    let mut c = bin()
        .args(["run", "--set-speed", "70"])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = c.stdin.take().unwrap();
    let parts: Vec<Vec<u8>> = parts.iter().map(|p| p.to_vec()).collect();
    let feeder = std::thread::spawn(move || {
        for (k, part) in parts.iter().enumerate() {
            if k > 0 {
                std::thread::sleep(pause);
            }
            let _ = stdin.write_all(part);
            let _ = stdin.flush();
        }
    });
    let out = c.wait_with_output().unwrap();
    feeder.join().unwrap();
    (
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
        out.status.success(),
    )
}

fn state(pos: f64, speed: f64, soc: f64, gear: i64) -> String {
    format!("{{\"t\": 0, \"state\": {{\"position_m\": {pos}, \"speed_mps\": {speed}, \"soc\": {soc}, \"gear\": {gear}}}}}\n")
}

fn stat(stderr: &str, key: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("stats: "))
        .expect("stats line");
    let v: serde_json::Value = serde_json::from_str(&line[7..]).unwrap();
    v[key].as_u64().unwrap()
}

#[test]
fn class3_the_live_loop_counts_and_skips_bad_input_and_keeps_commanding() {
    let mut input = Vec::new();
    input.extend(state(0.0, 19.0, 0.6, 5).bytes());
    input.extend(state(50.0, 19.0, 0.6, 0).bytes()); // gear 0
    input.extend(state(60.0, 19.0, 0.6, 9).bytes()); // gear 9 on a 6-speed box
    input.extend(state(70.0, 19.0, 0.6, 7).bytes());
    input.extend(b"{\"t\": 0, \"frame\": \"\xff\xfe\"}\n"); // not UTF-8
    input.extend(state(80.0, 19.0, 5.0, 5).bytes()); // SoC 5.0
    input.extend(state(90.0, -30.0, 0.6, 5).bytes()); // speed −30
    input.extend(format!("{{\"frame\": \"{}\"}}\n", "ab".repeat(5_000_000)).bytes()); // 10 MB
    input.extend(state(100.0, 19.0, 0.6, 5).bytes());
    input.extend(state(150.0, 19.0, 0.6, 5).bytes());
    input.extend(b"{\"end\": true}\n");
    let (stdout, stderr, success) = live(&input, &[]);
    no_crash(&stderr);
    assert!(success, "{stderr}");
    assert_eq!(
        stdout.lines().count(),
        3,
        "commands for segments 0, 2, 3: {stdout}"
    );
    assert_eq!(stat(&stderr, "bad_states"), 5, "{stderr}");
    assert_eq!(stat(&stderr, "bad_lines"), 2, "{stderr}");
    assert!(
        stderr.len() < 20_000,
        "bad input echoed whole: {} bytes",
        stderr.len()
    );
}

#[test]
fn class3_a_flood_of_bad_lines_is_counted_whole_and_warned_about_in_part() {
    // 200 000 lines of garbage between two states: every one counted, the warnings printed held
    // to the rate limit's burst and rate (100, then 10 a second), and the loop still commands
    // after. A pause after the flood, then one more bad line: it is printed, and says what was
    // held back.
    let flood = 200_000u64;
    let mut first = Vec::new();
    first.extend(state(0.0, 19.0, 0.6, 5).bytes());
    for k in 0..flood {
        first.extend(format!("garbage {k}\n").bytes());
    }
    let mut then = b"garbage after a pause\n".to_vec();
    then.extend(state(50.0, 19.0, 0.6, 5).bytes());
    then.extend(b"{\"end\": true}\n");
    let (stdout, stderr, success) = live_in_parts(
        &[&first, &then],
        std::time::Duration::from_millis(1500),
        &[],
    );
    no_crash(&stderr);
    let tail: Vec<&str> = stderr.lines().rev().take(20).collect();
    assert!(success, "{tail:?}");
    assert_eq!(
        stdout.lines().count(),
        2,
        "commands for segments 0, 1: {stdout}"
    );
    assert_eq!(stat(&stderr, "bad_lines"), flood + 1);
    let shown = stderr
        .lines()
        .filter(|l| l.starts_with("warning: "))
        .count() as u64;
    assert!(shown > 100 && shown < 2_000, "{shown} warnings shown");
    assert_eq!(stat(&stderr, "warnings_not_printed"), flood + 1 - shown);
    let last = stderr
        .lines()
        .rfind(|l| l.starts_with("warning: "))
        .unwrap();
    assert!(
        last.contains("garbage after a pause")
            && last.contains("warnings before this one not printed"),
        "{last}"
    );
}

#[test]
fn class4_a_runaway_position_neither_stops_control_nor_grows_the_recording() {
    let d = dir("h4");
    let rec = d.join("drive.mcap");
    let mut input = String::new();
    input += &state(0.0, 19.0, 0.6, 5);
    input += &state(1e300, 19.0, 0.6, 5); // beyond any route: skipped
    input += &state(5e6, 19.0, 0.6, 5); // 100 000 segments ahead: control goes on, recording ends
    input += &state(5e6 + 50.0, 19.0, 0.6, 5);
    input += "{\"end\": true}\n";
    let t0 = std::time::Instant::now();
    let (stdout, stderr, success) = live(input.as_bytes(), &["--record", rec.to_str().unwrap()]);
    no_crash(&stderr);
    // Control went on to the end; the exit says the recording is incomplete, the .partial stays.
    assert!(
        !success && stderr.contains("keeps what was written"),
        "{stderr}"
    );
    assert!(t0.elapsed().as_secs_f64() < 30.0);
    assert_eq!(stdout.lines().count(), 3, "{stdout}");
    assert_eq!(stat(&stderr, "bad_states"), 1, "{stderr}");
    assert!(stderr.contains("jumped"), "{stderr}");
    let partial = d.join("drive.mcap.partial");
    let size = std::fs::metadata(&partial).map(|m| m.len()).unwrap_or(0);
    assert!(size < 1_000_000, "the recording grew to {size} bytes");
}

#[test]
fn class5_recover_drives_only_the_crc_valid_prefix_and_says_so() {
    let d = dir("h5");
    let route = short_route(&d, "hill");
    let full = std::fs::read(&route).unwrap();
    let cut = d.join("cut.mcap");
    // Cut inside the second chunk: only the first chunk passes its CRC.
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    let out = run(bin()
        .arg("replay")
        .arg(&cut)
        .args(["--recover", "--json"])
        .arg(d.join("s.json")));
    let err = String::from_utf8_lossy(&out.stderr);
    no_crash(&err);
    if out.status.success() {
        assert!(
            err.contains("pass their CRC") && err.contains("horizon messages"),
            "{err}"
        );
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
        let n: f64 = err
            .split("readable first ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|t| t.parse().ok())
            .expect("segment count in the note");
        assert!(
            (s["distance_m"].as_f64().unwrap() - n * 50.0).abs() < 1e-6,
            "{s}"
        );
    } else {
        assert!(err.contains("cut.mcap") && err.contains("empty"), "{err}");
    }
    let err = fails(bin().arg("replay").arg(&cut));
    assert!(
        err.contains("readable") && err.contains("--recover"),
        "{err}"
    );
    no_leftovers(&d);
}

#[test]
fn class6_outputs_never_destroy_inputs_or_each_other() {
    let d = dir("h6");
    let route = short_route(&d, "descent");
    let before = std::fs::read(&route).unwrap();
    let r = route.to_str().unwrap();
    for args in [
        vec!["replay", r, "-o", r],
        vec!["compare", r, "--csv", r],
        vec!["replay", r, "--json", r],
    ] {
        let err = fails(bin().args(&args));
        assert!(err.contains("input"), "{err}");
    }
    let x = d.join("x.out");
    let err = fails(
        bin()
            .args(["replay", r, "-o"])
            .arg(&x)
            .arg("--json")
            .arg(&x),
    );
    assert!(err.contains("same file"), "{err}");
    let err = fails(bin().args(["replay", r, "--controller", "rule-based", "-o", "/dev/null"]));
    assert!(err.contains("not a regular file"), "{err}");
    assert_eq!(
        std::fs::read(&route).unwrap(),
        before,
        "the route was changed"
    );
    // Through a symlink the target is written and the link kept.
    let target = d.join("target.json");
    std::fs::write(&target, "old").unwrap();
    let link = d.join("link.json");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    ok(bin()
        .args(["replay", r, "--controller", "rule-based", "--json"])
        .arg(&link));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&target).unwrap().contains("fuel_g"));
    no_leftovers(&d);
}

#[test]
fn class7_no_leftovers_on_a_directory_output_or_a_signal() {
    let d = dir("h7");
    let route = short_route(&d, "descent");
    let out_dir = d.join("adir");
    std::fs::create_dir_all(&out_dir).unwrap();
    let err = fails(bin().arg("replay").arg(&route).arg("-o").arg(&out_dir));
    assert!(
        err.contains("adir") && err.contains("directory") && !err.contains(".tmp"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(&out_dir).unwrap().count(), 0);
    // SIGTERM while a long route is being written: the temporary file goes.
    let long = d.join("long.csv");
    std::fs::write(&long, "distance_m,grade\n0,0\n4000000,0\n").unwrap();
    let out = d.join("long.mcap");
    let mut c = bin()
        .args(["route", "--csv"])
        .arg(&long)
        .arg("-o")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let tmp_exists = || {
        std::fs::read_dir(&d)
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    };
    let t0 = std::time::Instant::now();
    while !tmp_exists() && t0.elapsed().as_secs() < 60 && c.try_wait().unwrap().is_none() {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // Writing 80 000 segments takes about a second; the poll sees its temporary file.
    assert!(tmp_exists(), "the write was not caught in progress");
    send_sigterm(c.id());
    let status = c.wait().unwrap();
    assert_eq!(
        status.code(),
        Some(128 + 15),
        "exit after SIGTERM: {status:?}"
    );
    assert!(!tmp_exists(), "temporary left after SIGTERM");
    assert!(!out.exists());
    no_leftovers(&d);
}

/// Sends SIGTERM with the system's `kill` (no libc binding needed).
fn send_sigterm(pid: u32) {
    let _ = std::process::Command::new("kill")
        .arg("-TERM")
        .arg(pid.to_string())
        .status();
}

#[test]
fn class8_sweep_resume_and_merge_respect_the_configuration() {
    let d = dir("h8");
    let grid = super::tiny_grid(&d);
    let out = d.join("sweep");
    let sweep = |extra: &[&str]| {
        ok(bin()
            .arg("sweep")
            .arg("--grid")
            .arg(&grid)
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .args(extra))
    };
    let first = sweep(&[]);
    assert!(first.contains("0 already finished"), "{first}");
    let again = sweep(&[]);
    assert!(again.contains(" 0 cells run"), "{again}");
    let thesis = workspace().join("data/vehicles/ioniq-hybrid-2020-thesis/vehicle.toml");
    let other = sweep(&["--vehicle", thesis.to_str().unwrap()]);
    assert!(
        other.contains("0 already finished"),
        "another vehicle reuses nothing: {other}"
    );
    let err = fails(bin().args(["sweep", "--merge", "--out"]).arg(&out));
    assert!(err.contains("two configurations"), "{err}");
    // Two shards that disagree on one cell: refused, not one of them picked.
    let one = d.join("one");
    ok(bin()
        .arg("sweep")
        .arg("--grid")
        .arg(&grid)
        .arg("--out")
        .arg(&one)
        .arg("--quiet"));
    let shard = one.join("results.shard-1-of-1.csv");
    let text = std::fs::read_to_string(&shard).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[1].split(',').map(String::from).collect();
    cells[7] = "1.000".into(); // fuel_g
    lines[1] = cells.join(",");
    std::fs::write(
        one.join("results.shard-1-of-2.csv"),
        lines.join("\n") + "\n",
    )
    .unwrap();
    let err = fails(bin().args(["sweep", "--merge", "--out"]).arg(&one));
    assert!(err.contains("conflicting results"), "{err}");
    no_leftovers(&d);
}

#[test]
fn class9_hostile_recordings_and_unreplayable_routes_are_refused() {
    let d = dir("h9");
    let cases: [(&str, serde_json::Value, &str); 3] = [
        (
            "len.mcap",
            serde_json::json!({"segment_length_m": 1e-6}),
            "segment_length_m",
        ),
        (
            "huge.mcap",
            serde_json::json!({"segment_length_m": 1e300}),
            "segment_length_m",
        ),
        (
            "vmax.mcap",
            serde_json::json!({"max_speed_mps": -5.0}),
            "max_speed_mps",
        ),
    ];
    for (name, patch, field) in cases {
        let mut i = info(1);
        for (k, v) in patch.as_object().unwrap() {
            i[k] = v.clone();
        }
        let p = d.join(name);
        custom_recording(&p, i, 0.0, true);
        let err = fails(bin().arg("replay").arg(&p));
        assert!(err.contains(name) && err.contains(field), "{err}");
    }
    let cliff = d.join("cliff.csv");
    std::fs::write(
        &cliff,
        "distance_m,elevation_m\n0,0\n500,0\n550,1000\n1000,1000\n",
    )
    .unwrap();
    let err = fails(
        bin()
            .args(["route", "--csv"])
            .arg(&cliff)
            .arg("-o")
            .arg(d.join("c.mcap")),
    );
    assert!(err.contains("cliff.csv") && err.contains("grade"), "{err}");
    no_leftovers(&d);
}

#[test]
fn class10_flags_are_bounded() {
    let d = dir("h10");
    let route = short_route(&d, "descent");
    let err = fails(
        bin()
            .arg("replay")
            .arg(&route)
            .args(["--threads", "100000"]),
    );
    assert!(err.contains("--threads 100000"), "{err}");
    let err = fails(bin().arg("replay").arg(&route).args(["--substeps", "0"]));
    assert!(err.contains("--substeps 0"), "{err}");
    let err = fails(bin().arg("bench").arg(&route).args(["--dp-every", "0"]));
    assert!(err.contains("--dp-every 0"), "{err}");
}
