//! A route recording read back is the route that was recorded, to the last bit: a replay drives
//! exactly what `hevmpc route` imported (a sweep over the route file and a replay of its
//! recording give the same figures).

use std::path::Path;

use ehorizon::{ProviderConfig, SpeedPlan};
use recording::RouteRecording;

/// Indices where two series differ in any bit (or in length).
fn differing(a: &[f64], b: &[f64]) -> Vec<usize> {
    (0..a.len().max(b.len()))
        .filter(|&i| a.get(i).map(|v| v.to_bits()) != b.get(i).map(|v| v.to_bits()))
        .collect()
}

#[test]
fn a_recorded_drive_cycle_reads_back_bit_for_bit() {
    let cycle =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/cycles/TSDC_tripno_42648_cycle.csv");
    let route = ehorizon::import::route_from_file(&cycle, 50.0, None).unwrap();
    let speed = SpeedPlan::recorded(&route).unwrap();
    let recorded = RouteRecording::record(route, speed, ProviderConfig::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("hevmpc-round-trip-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("tsdc.mcap");
    recorded.write(&file).unwrap();
    let (read, note) = RouteRecording::read(&file, false).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(note.is_none());
    for (name, a, b) in [
        ("grade", recorded.route.grade(), read.route.grade()),
        (
            "altitude",
            recorded.route.altitude_m(),
            read.route.altitude_m(),
        ),
        (
            "speed target",
            &recorded.speed.target_mps[..],
            &read.speed.target_mps[..],
        ),
        (
            "dwell",
            &recorded.speed.dwell_s[..],
            &read.speed.dwell_s[..],
        ),
    ] {
        assert!(
            differing(a, b).is_empty(),
            "{name} differs at {:?}",
            differing(a, b)
        );
    }
    assert_eq!(
        recorded.speed.max_mps.to_bits(),
        read.speed.max_mps.to_bits()
    );
    assert_eq!(recorded.messages, read.messages);
}
