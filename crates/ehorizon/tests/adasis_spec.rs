//! hevmpc's ADASIS v2 frames against the specification's field tables (v2.0.5.0, Tables 5, 13,
//! 16, 18; the same order as the open implementation `kashiwado/adasisv2`), laid out here
//! independently of hevmpc's encoder: each table is a list of (field, bits), packed as a string
//! of binary digits, most significant first. Three frames are also given as bytes worked out by
//! hand from the tables.

use ehorizon::adasis::{
    long_type, short_type, Message, MetaData, Position, ProfileLong, ProfileShort,
};
use ehorizon::{Provider, ProviderConfig, Scenario, ScenarioParams};

/// The fields of each message, in frame order, with their widths (bits).
const POSITION: [(&str, u32); 12] = [
    ("message type", 3),
    ("cyclic counter", 2),
    ("path index", 6),
    ("offset", 13),
    ("position index", 2),
    ("position age", 9),
    ("speed", 9),
    ("relative heading", 8),
    ("position probability", 5),
    ("position confidence", 3),
    ("current lane", 3),
    ("reserved", 1),
];
const PROFILE_SHORT: [(&str, u32); 12] = [
    ("message type", 3),
    ("cyclic counter", 2),
    ("retransmission", 1),
    ("path index", 6),
    ("offset", 13),
    ("update", 1),
    ("profile type", 5),
    ("control point", 1),
    ("value0", 10),
    ("distance1", 10),
    ("value1", 10),
    ("accuracy", 2),
];
const PROFILE_LONG: [(&str, u32); 9] = [
    ("message type", 3),
    ("cyclic counter", 2),
    ("retransmission", 1),
    ("path index", 6),
    ("offset", 13),
    ("update", 1),
    ("profile type", 5),
    ("control point", 1),
    ("value", 32),
];
const META_DATA: [(&str, u32); 16] = [
    ("message type", 3),
    ("cyclic counter", 2),
    ("country code", 10),
    ("region code 1", 5),
    ("region code 2", 5),
    ("region code 3", 5),
    ("driving side", 1),
    ("speed units", 1),
    ("major protocol version", 2),
    ("minor protocol version", 4),
    ("minor protocol sub-version", 3),
    ("hardware version", 9),
    ("map provider", 3),
    ("map version year", 6),
    ("map version quarter", 2),
    ("reserved", 3),
];

/// The table's fields with these values, as a frame.
fn pack(table: &[(&str, u32)], values: &[u64]) -> [u8; 8] {
    assert_eq!(table.len(), values.len());
    let mut bits = String::new();
    for ((name, width), v) in table.iter().zip(values) {
        let digits = format!("{v:b}");
        assert!(
            digits.len() <= *width as usize,
            "{name} = {v} needs more than {width} bits"
        );
        bits += &"0".repeat(*width as usize - digits.len());
        bits += &digits;
    }
    assert_eq!(bits.len(), 64, "a table covers 64 bits");
    let mut f = [0u8; 8];
    for (i, b) in f.iter_mut().enumerate() {
        *b = u8::from_str_radix(&bits[8 * i..8 * i + 8], 2).unwrap();
    }
    f
}

/// The table's fields read from a frame.
fn unpack(table: &[(&str, u32)], frame: [u8; 8]) -> Vec<u64> {
    let bits: String = frame.iter().map(|b| format!("{b:08b}")).collect();
    let mut at = 0;
    table
        .iter()
        .map(|(_, w)| {
            let v = u64::from_str_radix(&bits[at..at + *w as usize], 2).unwrap();
            at += *w as usize;
            v
        })
        .collect()
}

fn hex(s: &str) -> [u8; 8] {
    let mut f = [0u8; 8];
    for (i, b) in f.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).unwrap();
    }
    f
}

#[test]
fn the_tables_cover_64_bits_and_hand_worked_frames_agree() {
    for t in [&POSITION[..], &PROFILE_SHORT, &PROFILE_LONG, &META_DATA] {
        assert_eq!(t.iter().map(|f| f.1).sum::<u32>(), 64);
    }
    // POSITION: counter 2, path 8, offset 0x1ABC, speed 164 (20 m/s), probability 31.
    assert_eq!(
        pack(&POSITION, &[1, 2, 8, 0x1ABC, 0, 0, 164, 0, 31, 0, 0, 0]),
        hex("311abc000a400f80")
    );
    // PROFILE SHORT slope linear (4): 8 % (raw 591) over 50 m at offset 1234, accuracy 3.
    assert_eq!(
        pack(
            &PROFILE_SHORT,
            &[4, 1, 0, 8, 1234, 0, 4, 0, 591, 50, 591, 3]
        ),
        hex("8882690893c3293f")
    );
    // PROFILE LONG altitude (3): 250.5 m = raw 125050, retransmitted, offset 50.
    assert_eq!(
        pack(&PROFILE_LONG, &[5, 3, 1, 8, 50, 0, 3, 0, 125_050]),
        hex("bc8019060001e87a")
    );
}

#[test]
fn hevmpc_encodes_every_message_in_the_specifications_layout() {
    let position = Position {
        offset: 0x1ABC,
        cyclic_counter: 2,
        path_index: 8,
        position_index: 1,
        position_age: 7,
        speed_raw: 164,
        relative_heading: 3,
        position_probability: 31,
        position_confidence: 5,
        current_lane: 2,
    };
    let f = Message::Position(position).encode();
    assert_eq!(
        f,
        pack(&POSITION, &[1, 2, 8, 0x1ABC, 1, 7, 164, 3, 31, 5, 2, 0])
    );
    let short = ProfileShort {
        offset: 1234,
        cyclic_counter: 1,
        retransmission: true,
        control_point: true,
        path_index: 9,
        profile_type: short_type::SLOPE_STEP,
        update: true,
        accuracy: 2,
        value0: 591,
        distance1: 50,
        value1: 1023,
    };
    assert_eq!(
        Message::ProfileShort(short).encode(),
        pack(
            &PROFILE_SHORT,
            &[4, 1, 1, 9, 1234, 1, 3, 1, 591, 50, 1023, 2]
        )
    );
    let long = ProfileLong {
        offset: 8190,
        cyclic_counter: 3,
        retransmission: false,
        control_point: true,
        path_index: 8,
        profile_type: long_type::LATITUDE,
        update: false,
        value: 1_355_000_000,
    };
    assert_eq!(
        Message::ProfileLong(long).encode(),
        pack(&PROFILE_LONG, &[5, 3, 0, 8, 8190, 0, 2, 1, 1_355_000_000])
    );
    let meta = MetaData {
        cyclic_counter: 1,
        country_code: 705,
        region_code: (3 << 10) | (4 << 5) | 5,
        driving_side_right: true,
        speed_units_mph: false,
        protocol_major: 2,
        protocol_minor: 5,
        protocol_sub: 0,
        hardware_version: 17,
        map_provider: 1,
        map_version_year: 26,
        map_version_quarter: 3,
    };
    assert_eq!(
        Message::MetaData(meta).encode(),
        pack(
            &META_DATA,
            &[6, 1, 705, 3, 4, 5, 1, 0, 2, 5, 0, 17, 1, 26, 3, 0]
        )
    );
    // And frames laid out from the tables decode to the same messages.
    for m in [
        Message::Position(position),
        Message::ProfileShort(short),
        Message::ProfileLong(long),
        Message::MetaData(meta),
    ] {
        assert_eq!(Message::decode(m.encode()), Ok(m));
    }
}

#[test]
fn a_providers_frames_read_by_the_tables_say_what_the_route_is() {
    let route = Scenario::Hill
        .route(&ScenarioParams {
            section_length_m: 500.0,
            ..Default::default()
        })
        .unwrap();
    let mut p = Provider::new(&route, ProviderConfig::default()).unwrap();
    let mut out = Vec::new();
    p.advance(0.0, 20.0, &mut out);
    let (mut slopes, mut positions, mut altitudes) = (0, 0, 0);
    for m in &out {
        let f = m.encode();
        match f[0] >> 5 {
            1 => {
                let v = unpack(&POSITION, f);
                assert_eq!(v[3], 0, "offset at the start");
                assert_eq!(v[6], 164, "20 m/s is (164 - 64) x 0.2");
                positions += 1;
            }
            4 => {
                let v = unpack(&PROFILE_SHORT, f);
                assert_eq!(v[6], 4, "slope linear is profile type 4");
                let segment = (v[4] / 50) as usize;
                let percent = v[8] as f64 * 0.1 - 51.1;
                assert!(
                    (percent - route.grade()[segment] * 100.0).abs() < 0.051,
                    "segment {segment}: {percent} %"
                );
                assert_eq!(v[9], 50, "distance1: the segment's length");
                slopes += 1;
            }
            5 => {
                let v = unpack(&PROFILE_LONG, f);
                if v[6] == 3 {
                    let alt = v[8] as f64 * 0.01 - 1000.0;
                    let node = (v[4] / 50) as usize;
                    assert!((alt - route.altitude_m()[node]).abs() < 0.006, "{alt}");
                    altitudes += 1;
                }
            }
            6 => {
                let v = unpack(&META_DATA, f);
                assert_eq!(v[8], 2, "protocol major version 2");
            }
            other => panic!("unexpected message type {other}"),
        }
    }
    assert_eq!(
        slopes,
        route.segment_count(),
        "the whole 2 km is within the horizon"
    );
    assert!(positions == 1 && altitudes > 0);
}
