//! The reconstructor under a hostile stream: garbage frames, duplicates, reordering, gaps, resets.

use ehorizon::adasis::{self, short_type, Message, ProfileLong, ProfileShort};
use ehorizon::{
    Provider, ProviderConfig, Reconstructor, ReconstructorConfig, Scenario, ScenarioParams,
};
use proptest::prelude::*;

fn hill_stream() -> (ehorizon::Route, Vec<Vec<Message>>) {
    let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
    let mut p = Provider::new(&route, ProviderConfig::default()).unwrap();
    let mut cycles = Vec::new();
    for i in 0..route.segment_count() {
        let mut m = Vec::new();
        p.advance(i as f64 * 50.0, 20.0, &mut m);
        cycles.push(m);
    }
    (route.clone(), cycles)
}

#[test]
fn duplicates_and_reordering_within_a_cycle_change_nothing() {
    let (route, cycles) = hill_stream();
    let mut clean = Reconstructor::new(ReconstructorConfig::default());
    let mut messy = Reconstructor::new(ReconstructorConfig::default());
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (i, cycle) in cycles.iter().enumerate() {
        for m in cycle {
            clean.push(m).unwrap();
        }
        // POSITION first (the unwrap reference), then the rest reversed, each twice.
        let (pos, rest): (Vec<_>, Vec<_>) = cycle
            .iter()
            .partition(|m| matches!(m, Message::Position(_)));
        for m in pos.iter().chain(rest.iter().rev()).chain(rest.iter()) {
            let _ = messy.push(m);
        }
        clean.segments_ahead(50.0, 170, &mut a);
        messy.segments_ahead(50.0, 170, &mut b);
        assert_eq!(a, b, "at segment {i}");
    }
    assert_eq!(a.len(), 170);
    let _ = route;
}

#[test]
fn a_lost_message_leaves_its_segment_unknown() {
    let (route, cycles) = hill_stream();
    let mut r = Reconstructor::new(ReconstructorConfig {
        ..Default::default()
    });
    // The first cycle sends 160 slope messages; drop the one for segment 40.
    let lost_offset = 40 * 50;
    for m in &cycles[0] {
        if let Message::ProfileShort(s) = m {
            if s.offset == lost_offset {
                continue;
            }
        }
        r.push(m).unwrap();
    }
    let mut ahead = Vec::new();
    r.segments_ahead(50.0, 160, &mut ahead);
    assert_eq!(ahead[40], None, "the gap stays unknown, never flat");
    assert!(ahead[39].is_some() && ahead[41].is_some());
    assert_eq!(r.known_ahead_m(), 40.0 * 50.0);
    // The periodic retransmission fills it in again.
    for cycle in &cycles[1..41] {
        for m in cycle {
            r.push(m).unwrap();
        }
    }
    r.segments_ahead(50.0, 10, &mut ahead);
    assert!(ahead.iter().all(Option::is_some));
    assert!((ahead[0].unwrap() - route.grade()[40]).abs() < 5e-4);
}

#[test]
fn not_available_values_are_unknown_and_invalid_fields_rejected() {
    let mut r = Reconstructor::new(ReconstructorConfig::default());
    let short = |offset, value0, distance1| {
        Message::ProfileShort(ProfileShort {
            offset,
            cyclic_counter: 0,
            retransmission: false,
            control_point: false,
            path_index: 8,
            profile_type: short_type::SLOPE_LINEAR,
            update: false,
            accuracy: 0,
            value0,
            distance1,
            value1: value0,
        })
    };
    assert_eq!(
        r.push(&short(0, 511, 50)),
        Err(ehorizon::reconstructor::Rejected::BeforePosition)
    );
    let (_, cycles) = hill_stream();
    r.push(&cycles[0][1]).unwrap(); // POSITION at 0
    r.push(&short(0, 511, 50)).unwrap();
    r.push(&short(50, adasis::VALUE_NOT_AVAILABLE, 50)).unwrap();
    r.push(&short(100, 521, 50)).unwrap();
    assert_eq!(
        r.push(&short(150, 521, 1023)),
        Err(ehorizon::reconstructor::Rejected::Invalid)
    );
    assert_eq!(
        r.push(&short(adasis::OFFSET_NOT_AVAILABLE, 521, 50)),
        Err(ehorizon::reconstructor::Rejected::Invalid)
    );
    let mut ahead = Vec::new();
    r.segments_ahead(50.0, 4, &mut ahead);
    assert_eq!(
        ahead,
        vec![
            Some(0.0),
            None,
            Some(0.01 + (521.0 * 0.1 - 51.1 - 1.0) / 100.0),
            None
        ]
    );
    assert_eq!(r.known_ahead_m(), 50.0);
}

#[test]
fn path_change_and_position_jump_reset_the_profile() {
    let (_, cycles) = hill_stream();
    let mut r = Reconstructor::new(ReconstructorConfig::default());
    for m in &cycles[0] {
        r.push(m).unwrap();
    }
    assert!(r.known_ahead_m() > 7000.0);
    // A jump of 3 km.
    let Message::Position(mut pos) = cycles[0][1] else {
        panic!()
    };
    pos.offset = 3000;
    r.push(&Message::Position(pos)).unwrap();
    assert_eq!(r.known_ahead_m(), 0.0);
    assert_eq!(r.stats().resets, 1);
    // Back to the start is a jump too.
    for m in &cycles[0] {
        let _ = r.push(m);
    }
    assert_eq!(r.stats().resets, 2);
    assert!(r.known_ahead_m() > 7000.0);
    // Another path index.
    pos.path_index = 9;
    r.push(&Message::Position(pos)).unwrap();
    assert_eq!(r.known_ahead_m(), 0.0);
    assert_eq!(r.stats().resets, 3);
    // Messages of the old path are now rejected.
    assert_eq!(
        r.push(&cycles[0][2]),
        Err(ehorizon::reconstructor::Rejected::OtherPath)
    );
}

#[test]
fn altitude_is_rebuilt_from_profile_long() {
    let (route, cycles) = hill_stream();
    let mut r = Reconstructor::new(ReconstructorConfig::default());
    for m in &cycles[0] {
        r.push(m).unwrap();
    }
    assert!((r.altitude_ahead_m(3000.0).unwrap() - route.altitude_m()[60]).abs() < 0.05);
    let _: Option<ProfileLong> = None;
}

/// Valid frames of every type with random fields; offsets mostly near each other so that
/// unwrapping, overlaps and pruning are exercised, sometimes anywhere.
fn any_message() -> impl Strategy<Value = Message> {
    let types = [1u64, 4, 5, 6];
    (
        0..4usize,
        any::<u64>(),
        prop_oneof![3 => 0u64..700, 1 => 0u64..8192],
        0u64..3,
    )
        .prop_map(move |(t, bits, offset, path)| {
            let mut b = (types[t] << 61) | (bits & ((1u64 << 61) - 1));
            if t != 3 {
                b = (b & !(0x1FFFu64 << 48)) | (offset << 48);
            }
            match t {
                // Path index: bits 45–40 in POSITION, 43–38 in PROFILE SHORT/LONG (see adasis.rs).
                0 => b = (b & !(0x3Fu64 << 40)) | ((8 + path) << 40),
                1 | 2 => b = (b & !(0x3Fu64 << 38)) | ((8 + path) << 38),
                _ => {}
            }
            if t == 0 {
                b &= !1;
            }
            if t == 3 {
                b &= !7;
            }
            Message::decode(b.to_be_bytes()).expect("constructed valid")
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn arbitrary_frames_never_panic_and_valid_ones_round_trip(frame in any::<[u8; 8]>()) {
        if let Ok(m) = Message::decode(frame) {
            prop_assert_eq!(m.encode(), frame);
            prop_assert_eq!(Message::decode(m.encode()), Ok(m));
        }
    }

    #[test]
    fn arbitrary_streams_never_panic_or_overclaim(msgs in proptest::collection::vec(any_message(), 0..300)) {
        let mut r = Reconstructor::new(ReconstructorConfig::default());
        let mut ahead = Vec::new();
        let mut furthest = f64::NEG_INFINITY;
        for m in &msgs {
            let ok = r.push(m).is_ok();
            if let (true, Message::ProfileShort(s), Some(pos)) = (ok, m, r.position_m()) {
                // Furthest point any accepted slope message could vouch for.
                let start = pos - 150.0 + ((s.offset as f64) - (pos - 150.0)).rem_euclid(8191.0);
                furthest = furthest.max(start + s.distance1 as f64);
            }
            r.segments_ahead(50.0, 20, &mut ahead);
            prop_assert_eq!(ahead.len(), 20);
            let known = r.known_ahead_m();
            prop_assert!(known >= 0.0 && known.is_finite());
            if let Some(pos) = r.position_m() {
                prop_assert!(pos + known <= furthest.max(pos) + 1e-6, "claims {} beyond what was received", known);
            }
        }
    }
}
