//! Importers on small files the tests write, including the bad-input messages.

use std::path::{Path, PathBuf};

use ehorizon::import::{route_from_distance_csv, route_from_drive_cycle, route_from_gpx};
use ehorizon::{CruiseParams, Scenario, ScenarioParams, SpeedPlan};

/// A file the test wrote, in a temp dir of its own that is removed when it is dropped.
struct Written {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

impl std::ops::Deref for Written {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for Written {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

fn write(name: &str, text: &str) -> Written {
    let dir = tempfile::Builder::new()
        .prefix("hevmpc-import-")
        .tempdir()
        .unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    Written { _dir: dir, path }
}

#[test]
fn distance_csv_with_grade_percent_fraction_or_elevation() {
    let p = write(
        "pct.csv",
        "# a test route\ndistance_m,grade_percent\n0,0\n1000,5\n2000,0\n3000,0\n",
    );
    let r = route_from_distance_csv(&p, 50.0).unwrap();
    assert_eq!(r.segment_count(), 60);
    assert!((r.grade()[25] - 0.05).abs() < 1e-12 && r.grade()[5] == 0.0);
    assert!((r.altitude_m()[60] - 50.0).abs() < 1e-9);
    let p = write("frac.csv", "distance_m,grade\n0,0.02\n500,0.02\n");
    let r = route_from_distance_csv(&p, 25.0).unwrap();
    assert_eq!(r.segment_count(), 20);
    assert!(
        (r.altitude_m()[20] - 10.0).abs() < 1e-9,
        "the last row's grade is not used past its distance"
    );
    let p = write("elev.csv", "distance_m,elevation_m\n0,100\n1000,130\n");
    let r = route_from_distance_csv(&p, 50.0).unwrap();
    assert!(r.grade().iter().all(|g| (g - 0.03).abs() < 1e-12));
}

#[test]
fn distance_csv_errors_name_file_row_and_value() {
    let p = write("bad1.csv", "distance_m,grade_percent\n0,0\n100,abc\n");
    let e = route_from_distance_csv(&p, 50.0).unwrap_err().to_string();
    assert!(
        e.contains("bad1.csv")
            && e.contains("row 3")
            && e.contains("grade_percent")
            && e.contains("abc"),
        "{e}"
    );
    let p = write("bad2.csv", "distance_m,grade_percent\n0,0\n100,1\n50,1\n");
    let e = route_from_distance_csv(&p, 50.0).unwrap_err().to_string();
    assert!(e.contains("row 4") && e.contains("increase"), "{e}");
    let p = write("bad3.csv", "distance_m,slope\n0,0\n100,1\n");
    let e = route_from_distance_csv(&p, 50.0).unwrap_err().to_string();
    assert!(e.contains("grade_percent"), "{e}");
    let p = write("bad4.csv", "distance_m,grade_percent\n0,70\n100,1\n");
    let e = route_from_distance_csv(&p, 50.0).unwrap_err().to_string();
    assert!(e.contains("row 2") && e.contains("50 %"), "{e}");
}

#[test]
fn drive_cycles_in_both_layouts() {
    // 10 s standstill, accelerate to 20 m/s at 1 m/s², cruise 100 s on a 2 % grade.
    let mut fastsim = String::from("cycSecs,cycMps,cycGrade\n");
    let mut other = String::from("time_seconds,speed_meters_per_second,grade\n");
    for t in 0..=130 {
        let v = if t < 10 {
            0.0
        } else {
            ((t - 10) as f64).min(20.0)
        };
        let g = if t >= 30 { 0.02 } else { 0.0 };
        fastsim += &format!("{t},{v},{g}\n");
        other += &format!("{t},{v},{g}\n");
    }
    let a = route_from_drive_cycle(&write("c1.csv", &fastsim), 50.0).unwrap();
    let b = route_from_drive_cycle(&write("c2.csv", &other), 50.0).unwrap();
    assert_eq!(a.grade(), b.grade());
    // Distance: ½·20·20 = 200 m accelerating, then 100 s at 20 m/s = 2000 m.
    assert!((a.length_m() - 2200.0).abs() <= 25.0, "{}", a.length_m());
    let v = a.recorded_speed_mps().unwrap();
    assert!((v[v.len() - 1] - 20.0).abs() < 1e-9);
    assert!(
        (v[2] - (2.0f64 * 100.0).sqrt()).abs() < 0.6,
        "speed at 100 m {}",
        v[2]
    );
    assert!((a.grade()[20] - 0.02).abs() < 1e-9);
    let plan = SpeedPlan::recorded(&a).unwrap();
    assert_eq!(plan.target_mps.len(), a.segment_count() + 1);
    let e = route_from_drive_cycle(
        &write("c3.csv", "cycSecs,cycMps,cycGrade\n0,0,0\n1,-3,0\n"),
        50.0,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("cycMps") && e.to_string().contains("-3"),
        "{e}"
    );
    let e = route_from_drive_cycle(&write("c4.csv", "t,v\n0,0\n1,1\n"), 50.0).unwrap_err();
    assert!(e.to_string().contains("cycSecs"), "{e}");
}

#[test]
fn gpx_with_a_known_climb_keeps_the_climb_and_loses_the_noise() {
    // 6 km due north: 2 km flat, 2 km at 6 %, 2 km flat, GPS-like ±3 m elevation noise every 20 m.
    let mut s = String::from(
        r#"<?xml version="1.0"?><gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1"><trk><name>climb</name><trkseg>"#,
    );
    let mut state = 12345u64;
    for i in 0..=300 {
        let d = i as f64 * 20.0;
        let base = if d < 2000.0 {
            100.0
        } else if d < 4000.0 {
            100.0 + 0.06 * (d - 2000.0)
        } else {
            220.0
        };
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let noise = ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 6.0;
        let lat = 48.0 + d / 6_371_008.8_f64 * 180.0 / std::f64::consts::PI;
        s += &format!(
            r#"<trkpt lat="{lat:.8}" lon="14.0"><ele>{:.2}</ele></trkpt>"#,
            base + noise
        );
    }
    s += "</trkseg></trk></gpx>";
    let r = route_from_gpx(&write("climb.gpx", &s), 50.0).unwrap();
    assert!((r.length_m() - 6000.0).abs() <= 25.0, "{}", r.length_m());
    // Mid-climb segments keep the 6 % grade; flats stay flat; noise is gone.
    // Away from the climb's ends (±300 m), the 6 % grade is kept.
    let mid = &r.grade()[46..74];
    let mean: f64 = mid.iter().sum::<f64>() / mid.len() as f64;
    assert!((mean - 0.06).abs() < 0.002, "climb {mean}");
    assert!(
        mid.iter().all(|g| (g - 0.06).abs() < 0.012),
        "climb {mid:?}"
    );
    // On the flats the noise is gone to about 0.4 % rms.
    let flat: Vec<f64> = r.grade()[2..34]
        .iter()
        .chain(&r.grade()[86..118])
        .cloned()
        .collect();
    let rms = (flat.iter().map(|g| g * g).sum::<f64>() / flat.len() as f64).sqrt();
    assert!(rms < 0.005, "flat rms {rms}");
    assert!(flat.iter().all(|g| g.abs() < 0.012), "flat {flat:?}");
    let gain = r.altitude_m()[r.altitude_m().len() - 1] - r.altitude_m()[0];
    assert!((gain - 120.0).abs() < 4.0, "gain {gain}");
    assert!(r.coordinates().is_some());
    let e = route_from_gpx(&write("bad.gpx", "<gpx>nope"), 50.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.gpx") && e.contains("GPX"), "{e}");
}

#[test]
fn cruise_profile_follows_the_documented_shape() {
    let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
    let p = CruiseParams::thesis_default();
    let plan = SpeedPlan::cruise(&route, &p).unwrap();
    let t = &plan.target_mps;
    let kmh = |i: usize| t[i] * 3.6;
    assert!(
        (kmh(0) - 70.0).abs() < 1e-9 && (kmh(40) - 70.0).abs() < 1e-9,
        "flat holds v_entry"
    );
    assert!((kmh(80) - 50.0).abs() < 1e-9, "climb ends at v_min");
    assert!((kmh(120) - 90.0).abs() < 1e-9, "descent ends at v_max");
    assert!((kmh(160) - 70.0).abs() < 1e-9, "last flat ends at v_exit");
    // Linear in time: constant acceleration over the climb, so v² is linear in distance.
    let a: Vec<f64> = (41..=80)
        .map(|i| (t[i] * t[i] - t[i - 1] * t[i - 1]) / 100.0)
        .collect();
    assert!(a.iter().all(|x| (x - a[0]).abs() < 1e-9));
    assert!(SpeedPlan::cruise(
        &route,
        &CruiseParams {
            v_min_mps: 30.0,
            ..p
        }
    )
    .is_err());
}

/// A cycle with two stops: every standstill lands on a node with speed 0 and its standing time as
/// the node's dwell; the leading standstill joins the last stop; the time is kept.
#[test]
fn drive_cycle_stops_land_on_nodes_with_their_dwell() {
    // 5 s standing, 0→10 m/s in 10 s, 30 s cruise, 10→0 in 10 s, stand 25 s, again, stand 7 s.
    let mut text = String::from("cycSecs,cycMps,cycGrade\n");
    let mut t = 0;
    let mut push = |v: f64, text: &mut String| {
        *text += &format!("{t},{v},0\n");
        t += 1;
    };
    for _ in 0..5 {
        push(0.0, &mut text);
    }
    for _ in 0..2 {
        for k in 0..10 {
            push(k as f64, &mut text);
        }
        for _ in 0..30 {
            push(10.0, &mut text);
        }
        for k in (1..=10).rev() {
            push(k as f64, &mut text);
        }
        for _ in 0..25 {
            push(0.0, &mut text);
        }
    }
    let total_s = (t - 1) as f64;
    let r = route_from_drive_cycle(&write("stops.csv", &text), 50.0).unwrap();
    let dwell = r.dwell_s().unwrap();
    assert_eq!(r.stop_count(), 2, "{dwell:?}");
    // Standing: 5 s before the first move (it starts from a sample at 0), 25 s at the first stop,
    // 24 s at the last (the cycle ends there); the leading 5 s join the last stop.
    let stops: Vec<f64> = dwell.iter().copied().filter(|&d| d > 0.0).collect();
    assert_eq!(stops, vec![25.0, 29.0]);
    let plan = SpeedPlan::recorded(&r).unwrap();
    for (i, &d) in dwell.iter().enumerate() {
        if d > 0.0 {
            assert_eq!(plan.target_mps[i + 1], 0.0, "node {}", i + 1);
        }
    }
    let times = plan.node_times_s(50.0);
    let planned = times[times.len() - 1];
    assert!(
        (planned / total_s - 1.0).abs() < 0.02,
        "{planned} s vs {total_s} s"
    );
}

/// FASTSim's own files as they are: a byte-order mark and CRLF line ends (its built-in cycles),
/// and the `time_s,mps,grade` header of its real-trip files.
#[test]
fn fastsim_cycle_files_load_as_they_are() {
    let mut body = String::new();
    for t in 0..=60 {
        let v = (t as f64).min(15.0);
        body += &format!("{t},{v},0.01\r\n");
    }
    let bom = write(
        "bom.csv",
        &format!(
            "\u{feff}cycSecs,cycMps,cycGrade,cycRoadType\r\n{}",
            body.replace(",0.01\r\n", ",0.01,0\r\n")
        ),
    );
    let trip = write("trip.csv", &format!("time_s,mps,grade\r\n{body}"));
    let a = route_from_drive_cycle(&bom, 50.0).unwrap();
    let b = route_from_drive_cycle(&trip, 50.0).unwrap();
    assert_eq!(a.grade(), b.grade());
    assert_eq!(a.recorded_speed_mps(), b.recorded_speed_mps());
    assert!((a.grade()[5] - 0.01).abs() < 1e-9);
    let e =
        route_from_drive_cycle(&write("other.csv", "secs,speed\n0,0\n1,1\n"), 50.0).unwrap_err();
    assert!(
        e.to_string().contains("time_s,mps,grade") && e.to_string().contains("secs,speed"),
        "{e}"
    );
}

/// A 1 Hz cycle: accelerate, cruise on a 2 % grade, stop; as (t s, v m/s, grade fraction).
fn cycle_samples() -> Vec<(f64, f64, f64)> {
    let mut s = vec![(0.0, 0.0, 0.0)];
    for t in 1..=10 {
        s.push((t as f64, 2.0 * t as f64, 0.02));
    }
    for t in 11..=60 {
        s.push((t as f64, 20.0, 0.02));
    }
    for t in 61..=70 {
        s.push((t as f64, 20.0 - 2.0 * (t - 60) as f64, 0.02));
    }
    s.push((71.0, 0.0, 0.0));
    s
}

#[test]
fn columns_in_other_units_give_the_same_route_as_fastsim_layout() {
    use ehorizon::import::{route_from_drive_cycle_columns, CycleColumns};
    let s = cycle_samples();
    let mut fastsim = String::from("cycSecs,cycMps,cycGrade\n");
    let mut other = String::from("label,Zeit,Tempo,Steigung\n");
    for (t, v, g) in &s {
        fastsim += &format!("{t},{v},{g}\n");
        other += &format!("x,{t},{},{}\n", v * 3.6, g * 100.0);
    }
    let a = route_from_drive_cycle(&write("fs.csv", &fastsim), 50.0).unwrap();
    let spec = CycleColumns::parse("time=Zeit:s,speed=Tempo:km/h,grade=Steigung:%").unwrap();
    let b = route_from_drive_cycle_columns(&write("other.csv", &other), 50.0, &spec).unwrap();
    assert_eq!(a.segment_count(), b.segment_count());
    for (x, y) in a.grade().iter().zip(b.grade()) {
        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
    }
    let (va, vb) = (
        a.recorded_speed_mps().unwrap(),
        b.recorded_speed_mps().unwrap(),
    );
    for (x, y) in va.iter().zip(vb) {
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn an_elevation_column_becomes_the_grade_over_the_distance_driven() {
    use ehorizon::import::{route_from_drive_cycle_columns, CycleColumns};
    let mut text = String::from("t,mph,alt_ft\n");
    let mut x_m = 0.0;
    let mut last_v = 0.0;
    for (t, v, _) in cycle_samples() {
        x_m += 0.5 * (v + last_v);
        last_v = v;
        // A steady 3 % climb, in feet.
        text += &format!("{t},{},{}\n", v / 0.447_04, 0.03 * x_m / 0.3048);
    }
    let spec = CycleColumns::parse("time=t,speed=mph:mph,elevation=alt_ft:ft").unwrap();
    let r = route_from_drive_cycle_columns(&write("elev-cycle.csv", &text), 50.0, &spec).unwrap();
    let climb = r.altitude_m().last().unwrap() - r.altitude_m()[0];
    assert!(
        (climb / r.length_m() - 0.03).abs() < 1e-3,
        "mean grade {}",
        climb / r.length_m()
    );
}

#[test]
fn an_unknown_header_lists_its_columns_and_names_the_flag() {
    let p = write("unknown.csv", "Zeit,Tempo\n0,0\n1,1\n2,2\n");
    let e = route_from_drive_cycle(&p, 50.0).unwrap_err().to_string();
    assert!(e.contains("Zeit,Tempo") && e.contains("--columns"), "{e}");
    assert!(e.contains("cycSecs,cycMps,cycGrade"), "{e}");
}

#[test]
fn bad_column_specs_say_what_is_wrong() {
    use ehorizon::import::{route_from_drive_cycle_columns, CycleColumns};
    for (spec, needle) in [
        ("speed=v", "needs time"),
        ("time=t", "needs speed"),
        ("time=t,speed=v:furlongs", "furlongs"),
        ("time=t,speed=v,grade=g:%,elevation=e", "not both"),
        ("time=t,speed=v,slope=g", "unknown key `slope`"),
        ("time,speed=v", "KEY=COLUMN"),
    ] {
        let e = CycleColumns::parse(spec).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("--columns"), "{spec}: {e}");
    }
    let spec = CycleColumns::parse("time=t,speed=nope").unwrap();
    let p = write("cols.csv", "t,v\n0,0\n1,1\n2,0\n");
    let e = route_from_drive_cycle_columns(&p, 50.0, &spec)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`nope`") && e.contains("t,v"), "{e}");
}

#[test]
fn route_from_file_tells_the_kinds_apart() {
    use ehorizon::import::{route_from_file, RouteFileKind};
    let by_distance = write(
        "kind-d.csv",
        "# note\ndistance_m,grade_percent\n0,2\n1000,2\n",
    );
    let cycle = write(
        "kind-c.csv",
        "time_s,mps,grade\n0,0,0\n1,10,0.01\n2,10,0.01\n3,10,0.01\n4,10,0.01\n5,10,0.01\n6,0,0\n",
    );
    let gpx = workspace().join("data/routes/korita-zbevnica.gpx");
    assert_eq!(
        RouteFileKind::of(&by_distance).unwrap(),
        Some(RouteFileKind::DistanceCsv)
    );
    assert_eq!(
        RouteFileKind::of(&cycle).unwrap(),
        Some(RouteFileKind::DriveCycle)
    );
    assert_eq!(RouteFileKind::of(&gpx).unwrap(), Some(RouteFileKind::Gpx));
    assert_eq!(RouteFileKind::of(&write("notes.txt", "x")).unwrap(), None);
    let d = route_from_file(&by_distance, 50.0, None).unwrap();
    assert_eq!(
        d.grade(),
        route_from_distance_csv(&by_distance, 50.0).unwrap().grade()
    );
    let c = route_from_file(&cycle, 50.0, None).unwrap();
    assert!(c.recorded_speed_mps().is_some(), "a cycle keeps its speeds");
    let g = route_from_file(&gpx, 50.0, None).unwrap();
    assert_eq!(
        g.altitude_m(),
        route_from_gpx(&gpx, 50.0).unwrap().altitude_m()
    );
    let e = route_from_file(&write("notes.txt", "x"), 50.0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("notes.txt") && e.contains(".gpx"), "{e}");
}

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn the_shipped_thesis_route_files_are_the_thesis_scenarios() {
    for s in Scenario::ALL {
        let p = workspace().join(format!("data/routes/thesis-{}.csv", s.name()));
        let from_file = route_from_distance_csv(&p, 50.0).unwrap();
        let built = s.route(&ScenarioParams::default()).unwrap();
        assert_eq!(
            from_file.segment_count(),
            built.segment_count(),
            "{}",
            s.name()
        );
        for (a, b) in from_file.grade().iter().zip(built.grade()) {
            assert!((a - b).abs() < 1e-12, "{}: grade {a} vs {b}", s.name());
        }
    }
}
