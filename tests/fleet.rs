//! `hevmpc sweep --routes`: a folder of route files × controllers, sharded and merged.

use std::path::{Path, PathBuf};

use super::{bin, dir, fails, ok, short_route, workspace};

/// Four routes of four kinds: a route by distance, a GPX track, a real drive cycle and a route
/// recording.
fn corpus(d: &Path) -> PathBuf {
    let c = d.join("routes");
    std::fs::create_dir_all(c.join("cycles")).unwrap();
    for (from, to) in [
        ("data/routes/thesis-hill.csv", "thesis-hill.csv"),
        (
            "data/routes/around-visnjan-with-car.gpx",
            "around-visnjan-with-car.gpx",
        ),
        (
            "data/cycles/TSDC_tripno_42648_cycle.csv",
            "cycles/TSDC_tripno_42648_cycle.csv",
        ),
    ] {
        std::fs::copy(workspace().join(from), c.join(to)).unwrap();
    }
    let valley = short_route(d, "valley");
    std::fs::rename(valley, c.join("valley.mcap")).unwrap();
    std::fs::write(c.join("README.txt"), "not a route: skipped").unwrap();
    c
}

/// `hevmpc sweep --quiet --controller rule-based,abc,ecms --routes ROUTES --out OUT EXTRA…`.
fn sweep_cmd(routes: &Path, out: &Path, extra: &[&str]) -> std::process::Command {
    let mut c = bin();
    c.args([
        "sweep",
        "--quiet",
        "--controller",
        "rule-based,abc,ecms",
        "--routes",
    ])
    .arg(routes)
    .arg("--out")
    .arg(out)
    .args(extra);
    c
}

fn sweep(routes: &Path, out: &Path, extra: &[&str]) -> String {
    ok(&mut sweep_cmd(routes, out, extra))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The rows without the fields that measure time.
fn untimed(rows: &serde_json::Value) -> Vec<serde_json::Value> {
    rows.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let mut r = r.clone();
            for k in ["latency_p99_ms", "deadline_misses", "wall_s"] {
                r.as_object_mut().unwrap().remove(k).expect(k);
            }
            r
        })
        .collect()
}

#[test]
fn a_route_sweep_split_three_ways_equals_the_whole_in_every_field_but_timings() {
    let d = dir("fleet-split");
    let routes = corpus(&d);
    let whole = d.join("whole");
    let first = sweep(&routes, &whole, &[]);
    assert!(
        first.contains("12 cells run, 0 already finished"),
        "{first}"
    );
    let merged = ok(bin().args(["sweep", "--merge", "--out"]).arg(&whole));
    assert!(merged.contains("merged 12 cells"), "{merged}");
    assert!(
        merged.contains("abc") && merged.contains("median"),
        "{merged}"
    );
    let parts = d.join("parts");
    for k in 1..=3 {
        sweep(&routes, &parts, &["--shard", &format!("{k}/3")]);
    }
    ok(bin().args(["sweep", "--merge", "--out"]).arg(&parts));
    let (a, b) = (
        json(&whole.join("results.json")),
        json(&parts.join("results.json")),
    );
    assert_eq!(untimed(&a), untimed(&b));
    assert_eq!(
        std::fs::read_to_string(whole.join("savings.csv")).unwrap(),
        std::fs::read_to_string(parts.join("savings.csv")).unwrap()
    );
    for plot in ["savings.svg", "savings.png"] {
        let n = std::fs::metadata(whole.join(plot)).unwrap().len();
        assert!(n > 5_000, "{plot}: {n} bytes");
    }

    // Every route of every kind, every controller; savings against rule-based on the same route.
    let rows = a.as_array().unwrap();
    assert_eq!(rows.len(), 12);
    let row = |route: &str, c: &str| -> &serde_json::Value {
        rows.iter()
            .find(|r| r["route"] == route && r["controller"] == c)
            .unwrap_or_else(|| panic!("no row {route} {c}"))
    };
    for route in [
        "thesis-hill.csv",
        "around-visnjan-with-car.gpx",
        "TSDC_tripno_42648_cycle.csv",
        "valley.mcap",
    ] {
        let rb = row(route, "rule-based")["fuel_corrected_g"]
            .as_f64()
            .unwrap();
        assert_eq!(row(route, "rule-based")["saving_vs_rule_based_pct"], 0.0);
        let abc = row(route, "abc");
        let want = (rb - abc["fuel_corrected_g"].as_f64().unwrap()) / rb * 100.0;
        let got = abc["saving_vs_rule_based_pct"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-9, "{route}: {got} vs {want}");
    }
    let stats = json(&whole.join("savings.json"));
    let abc = stats
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["controller"] == "abc")
        .unwrap();
    assert_eq!(abc["routes"], 4);

    // A row is what `hevmpc route` + `hevmpc replay` give for that file.
    let rec = d.join("tsdc.mcap");
    ok(bin()
        .arg("route")
        .arg("--cycle")
        .arg(routes.join("cycles/TSDC_tripno_42648_cycle.csv"))
        .arg("-o")
        .arg(&rec));
    let summary = d.join("tsdc-abc.json");
    ok(bin()
        .arg("replay")
        .arg(&rec)
        // A sweep's replans have the batch deadline (crates/cli/src/settings.rs).
        .args(["--controller", "abc", "--deadline-ms", "60000", "--json"])
        .arg(&summary));
    let s = json(&summary);
    let r = row("TSDC_tripno_42648_cycle.csv", "abc");
    assert_eq!(r["fuel_g"], s["fuel_g"]);
    assert_eq!(r["soc_end_pct"], s["soc_end_pct"]);
    assert_eq!(r["distance_m"], s["distance_m"]);
}

#[test]
fn a_route_sweep_resumes_and_merge_refuses_missing_and_duplicate_parts() {
    let d = dir("fleet-parts");
    let routes = corpus(&d);
    let out = d.join("out");
    sweep(&routes, &out, &["--shard", "1/2"]);
    let err = fails(bin().args(["sweep", "--merge", "--out"]).arg(&out));
    assert!(
        err.contains("6 of 12 cells have no result") && err.contains("part 2/2"),
        "{err}"
    );
    // A killed part keeps what it finished; its rerun runs only the rest.
    let partial = sweep(&routes, &out, &["--shard", "2/2", "--max-cells", "2"]);
    assert!(
        partial.contains("2 cells run, 0 already finished"),
        "{partial}"
    );
    let rest = sweep(&routes, &out, &["--shard", "2/2"]);
    assert!(rest.contains("4 cells run, 2 already finished"), "{rest}");
    let again = sweep(&routes, &out, &["--shard", "1/2"]);
    assert!(again.contains("0 cells run, 6 already finished"), "{again}");
    ok(bin().args(["sweep", "--merge", "--out"]).arg(&out));
    // A part of another split in the same folder: its cells are duplicates.
    std::fs::copy(
        out.join("results.shard-1-of-2.csv"),
        out.join("results.shard-1-of-3.csv"),
    )
    .unwrap();
    let err = fails(bin().args(["sweep", "--merge", "--out"]).arg(&out));
    assert!(
        err.contains("is in both") && err.contains("two splits"),
        "{err}"
    );
    // Another set of routes into the same folder is another sweep.
    std::fs::remove_file(routes.join("valley.mcap")).unwrap();
    let err = fails(&mut sweep_cmd(&routes, &out, &[]));
    assert!(err.contains("another sweep"), "{err}");
}

#[test]
fn a_route_sweep_refuses_bad_route_files_before_running() {
    let d = dir("fleet-bad");
    let routes = corpus(&d);
    std::fs::write(
        routes.join("broken.csv"),
        "distance_m,grade_percent\n0,0\n100,abc\n",
    )
    .unwrap();
    let out = d.join("out");
    let err = fails(
        bin()
            .args(["sweep", "--quiet", "--controller", "rule-based", "--routes"])
            .arg(&routes)
            .arg("--out")
            .arg(&out),
    );
    assert!(err.contains("broken.csv") && err.contains("abc"), "{err}");
    let shard = out.join("results.shard-1-of-1.csv");
    assert!(!shard.exists(), "nothing ran");
    // Two files of one name in two folders.
    std::fs::remove_file(routes.join("broken.csv")).unwrap();
    let other = d.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::copy(
        routes.join("thesis-hill.csv"),
        other.join("thesis-hill.csv"),
    )
    .unwrap();
    let err = fails(
        bin()
            .args(["sweep", "--quiet", "--controller", "rule-based", "--routes"])
            .arg(&routes)
            .arg("--routes")
            .arg(&other)
            .arg("--out")
            .arg(d.join("out2")),
    );
    assert!(
        err.contains("two routes are named thesis-hill.csv"),
        "{err}"
    );
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = fails(
        bin()
            .args(["sweep", "--routes"])
            .arg(&empty)
            .arg("--out")
            .arg(d.join("out3")),
    );
    assert!(err.contains("no route files"), "{err}");
    // A quoted pattern, as a batch script passes it.
    let pattern = format!("{}/*.gpx", routes.display());
    let one = ok(bin()
        .args([
            "sweep",
            "--quiet",
            "--controller",
            "rule-based",
            "--routes",
            &pattern,
        ])
        .arg("--out")
        .arg(d.join("out4")));
    assert!(one.contains("1 cells run"), "{one}");
}
