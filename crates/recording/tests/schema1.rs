//! A route recording written by hevmpc 0.1 (schema 1: hevmpc's own ADASIS layout and scalings,
//! `tests/fixtures/hill-schema1.mcap`, from `hevmpc route --scenario hill --section-length 200`)
//! reads as the same route recorded today, message for message.

use std::path::Path;

use ehorizon::{CruiseParams, ProviderConfig, Scenario, ScenarioParams, SpeedPlan};
use recording::RouteRecording;

#[test]
fn a_schema1_recording_reads_as_todays_recording_of_the_same_route() {
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/hill-schema1.mcap");
    let (old, note) = RouteRecording::read(&fixture, false).unwrap();
    assert!(note.is_none());
    let route = Scenario::Hill
        .route(&ScenarioParams {
            section_length_m: 200.0,
            ..Default::default()
        })
        .unwrap();
    // `hevmpc route`'s default cruise profile: 70 km/h in and out, 50–90 km/h, coasting.
    let mut p = CruiseParams::from_kmh(70.0, 70.0, 50.0, 90.0).unwrap();
    p.coast = true;
    let speed = SpeedPlan::cruise(&route, &p).unwrap();
    let fresh = RouteRecording::record(route, speed, ProviderConfig::default()).unwrap();
    assert_eq!(old.messages.len(), fresh.messages.len());
    for (i, (a, b)) in old.messages.iter().zip(&fresh.messages).enumerate() {
        assert_eq!(a, b, "segment {i}");
    }
    // The frames as they go on the bus now: the specification's slope type 4 (linear).
    let slope = fresh.messages[0]
        .iter()
        .find(|m| m.kind() == "PROFILE_SHORT")
        .unwrap()
        .encode();
    assert_eq!((u64::from_be_bytes(slope) >> 33) & 0x1F, 4);
}
