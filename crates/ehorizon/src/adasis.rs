//! ADASIS v2 horizon messages and their 8-byte CAN frame form, in the layout and type codes of
//! the ADASIS v2 specification (v2.0.5.0, March 2024; the same as the open implementation
//! `kashiwado/adasisv2`).
//!
//! The 64 bits are big-endian (Motorola): byte 0 bit 7 is the frame's first bit, fields follow
//! in the order listed, each field's own bits most significant first. Message type codes:
//! 1 POSITION, 2 SEGMENT, 3 STUB, 4 PROFILE SHORT, 5 PROFILE LONG, 6 META-DATA (SEGMENT and STUB
//! are not used here and are refused).
//!
//! | message | fields (bits) |
//! |---|---|
//! | POSITION | type 3, cyclic counter 2, path index 6, offset 13, position index 2, position age 9, speed 9, relative heading 8, position probability 5, position confidence 3, current lane 3, reserved 1 |
//! | PROFILE SHORT | type 3, cyclic counter 2, retransmission 1, path index 6, offset 13, update 1, profile type 5, control point 1, value0 10, distance1 10, value1 10, accuracy 2 |
//! | PROFILE LONG | type 3, cyclic counter 2, retransmission 1, path index 6, offset 13, update 1, profile type 5, control point 1, value 32 |
//! | META-DATA | type 3, cyclic counter 2, country code 10, region code 15, driving side 1, speed units 1, protocol major 2, minor 4, sub-minor 3, hardware version 9, map provider 3, map year 6, map quarter 2, reserved 3 |
//!
//! Values: offsets are metres along the path, cyclic modulo 8191 (0–8190; 8191 = not available).
//! PROFILE SHORT type 1 curvature (passed through raw), 3 slope step and 4 slope linear: slope =
//! raw × 0.1 − 51.1 % (raw 1023 = not available); distance1 is metres from the offset to
//! value1's position (1023 = not available). PROFILE LONG type 1 longitude = raw × 10⁻⁷ − 180°,
//! 2 latitude = raw × 10⁻⁷ − 90°, 3 altitude = raw × 0.01 − 1000 m (0xFFFFFFFF = not
//! available). POSITION speed = (raw − 64) × 0.2 m/s (511 = not available).
//!
//! hevmpc before 0.2 used its own field order, slope types 4/5, signed PROFILE LONG values and
//! speed = raw × 0.2 m/s; recordings of that layout are migrated on reading
//! (`recording::route`, schema version 1).

use serde::{Deserialize, Serialize};

/// Offsets wrap modulo this (13 bits, 8191 reserved for "not available").
pub const OFFSET_MODULUS: u32 = 8191;
/// The 13-bit offset value meaning "not available".
pub const OFFSET_NOT_AVAILABLE: u16 = 8191;
/// 10-bit value meaning "not available".
pub const VALUE_NOT_AVAILABLE: u16 = 1023;

/// PROFILE SHORT profile types used here (specification Table 14).
pub mod short_type {
    pub const CURVATURE: u8 = 1;
    pub const SLOPE_STEP: u8 = 3;
    pub const SLOPE_LINEAR: u8 = 4;
}

/// PROFILE LONG profile types used here (specification Table 17).
pub mod long_type {
    pub const LONGITUDE: u8 = 1;
    pub const LATITUDE: u8 = 2;
    pub const ALTITUDE: u8 = 3;
}

/// POSITION: where the vehicle is on the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Position {
    pub offset: u16,
    pub cyclic_counter: u8,
    pub path_index: u8,
    pub position_index: u8,
    pub position_age: u16,
    /// Speed, (raw − 64) × 0.2 m/s; 511 = not available.
    pub speed_raw: u16,
    pub relative_heading: u8,
    pub position_probability: u8,
    pub position_confidence: u8,
    pub current_lane: u8,
}

/// PROFILE SHORT: slope (step or linear) or curvature at an offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProfileShort {
    pub offset: u16,
    pub cyclic_counter: u8,
    pub retransmission: bool,
    pub control_point: bool,
    pub path_index: u8,
    pub profile_type: u8,
    pub update: bool,
    pub accuracy: u8,
    pub value0: u16,
    pub distance1: u16,
    pub value1: u16,
}

/// PROFILE LONG: a 32-bit value (altitude, latitude, longitude) at an offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProfileLong {
    pub offset: u16,
    pub cyclic_counter: u8,
    pub retransmission: bool,
    pub control_point: bool,
    pub path_index: u8,
    pub profile_type: u8,
    pub update: bool,
    pub value: u32,
}

/// META-DATA: map and protocol identification, sent cyclically.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MetaData {
    pub cyclic_counter: u8,
    pub country_code: u16,
    pub region_code: u16,
    pub driving_side_right: bool,
    pub speed_units_mph: bool,
    pub protocol_major: u8,
    pub protocol_minor: u8,
    pub protocol_sub: u8,
    pub hardware_version: u16,
    pub map_provider: u8,
    pub map_version_year: u8,
    pub map_version_quarter: u8,
}

/// One horizon message (serde form, used in MCAP traces).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "message", rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Message {
    Position(Position),
    ProfileShort(ProfileShort),
    ProfileLong(ProfileLong),
    MetaData(MetaData),
}

/// Why a frame could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("unknown or unsupported message type {0}")]
    UnknownType(u8),
    #[error("reserved bits set in a {0} frame")]
    Reserved(&'static str),
}

/// Slope in % to the 10-bit raw value (rounded, saturating); NaN becomes "not available".
pub fn slope_percent_to_raw(percent: f64) -> u16 {
    if !percent.is_finite() {
        return VALUE_NOT_AVAILABLE;
    }
    (((percent + 51.1) * 10.0).round()).clamp(0.0, 1022.0) as u16
}

/// The 10-bit raw slope to % (None for "not available").
pub fn slope_raw_to_percent(raw: u16) -> Option<f64> {
    if raw >= VALUE_NOT_AVAILABLE {
        None
    } else {
        Some(raw as f64 * 0.1 - 51.1)
    }
}

/// 32-bit PROFILE LONG value meaning "not available".
pub const LONG_NOT_AVAILABLE: u32 = u32::MAX;
/// 9-bit POSITION speed meaning "not available".
pub const SPEED_NOT_AVAILABLE: u16 = 511;

/// A PROFILE LONG raw value `(x + offset) / scale`, rounded; outside 0..=0xFFFFFFFE (or NaN) it
/// is "not available".
fn long_raw(x: f64, offset: f64, scale: f64) -> u32 {
    let r = ((x + offset) / scale).round();
    if r.is_finite() && (0.0..=(u32::MAX - 1) as f64).contains(&r) {
        r as u32
    } else {
        LONG_NOT_AVAILABLE
    }
}

fn long_value(raw: u32, offset: f64, scale: f64) -> Option<f64> {
    (raw != LONG_NOT_AVAILABLE).then_some(raw as f64 * scale - offset)
}

/// Altitude, m, to PROFILE LONG type 3 (raw × 0.01 − 1000 m).
pub fn altitude_m_to_raw(altitude_m: f64) -> u32 {
    long_raw(altitude_m, 1000.0, 0.01)
}

/// PROFILE LONG type 3 to altitude, m.
pub fn altitude_raw_to_m(raw: u32) -> Option<f64> {
    long_value(raw, 1000.0, 0.01)
}

/// Latitude, degrees, to PROFILE LONG type 2 (raw × 10⁻⁷ − 90°).
pub fn latitude_deg_to_raw(lat_deg: f64) -> u32 {
    long_raw(lat_deg, 90.0, 1e-7)
}

/// PROFILE LONG type 2 to latitude, degrees.
pub fn latitude_raw_to_deg(raw: u32) -> Option<f64> {
    long_value(raw, 90.0, 1e-7)
}

/// Longitude, degrees, to PROFILE LONG type 1 (raw × 10⁻⁷ − 180°).
pub fn longitude_deg_to_raw(lon_deg: f64) -> u32 {
    long_raw(lon_deg, 180.0, 1e-7)
}

/// PROFILE LONG type 1 to longitude, degrees.
pub fn longitude_raw_to_deg(raw: u32) -> Option<f64> {
    long_value(raw, 180.0, 1e-7)
}

/// Speed, m/s, to the POSITION field ((raw − 64) × 0.2 m/s, −12.8 to 89.2 m/s, saturating);
/// NaN is "not available".
pub fn speed_mps_to_raw(speed_mps: f64) -> u16 {
    if !speed_mps.is_finite() {
        return SPEED_NOT_AVAILABLE;
    }
    (speed_mps / 0.2 + 64.0).round().clamp(0.0, 510.0) as u16
}

/// The POSITION speed field to m/s.
pub fn speed_raw_to_mps(raw: u16) -> Option<f64> {
    (raw < SPEED_NOT_AVAILABLE).then_some((raw as f64 - 64.0) * 0.2)
}

struct BitWriter {
    bits: u64,
    used: u32,
}

impl BitWriter {
    fn new() -> Self {
        BitWriter { bits: 0, used: 0 }
    }
    fn put(&mut self, width: u32, value: u64) -> &mut Self {
        let mask = if width == 64 {
            u64::MAX
        } else {
            (1u64 << width) - 1
        };
        self.used += width;
        debug_assert!(self.used <= 64);
        self.bits |= (value & mask) << (64 - self.used);
        self
    }
    fn finish(&self) -> [u8; 8] {
        debug_assert_eq!(self.used, 64);
        self.bits.to_be_bytes()
    }
}

struct BitReader {
    bits: u64,
    used: u32,
}

impl BitReader {
    fn take(&mut self, width: u32) -> u64 {
        self.used += width;
        let mask = (1u64 << width) - 1;
        (self.bits >> (64 - self.used)) & mask
    }
}

const POSITION: u8 = 1;
const PROFILE_SHORT: u8 = 4;
const PROFILE_LONG: u8 = 5;
const META_DATA: u8 = 6;

impl Message {
    /// The 8-byte CAN frame.
    pub fn encode(&self) -> [u8; 8] {
        let mut w = BitWriter::new();
        match self {
            Message::Position(p) => {
                w.put(3, POSITION as u64)
                    .put(2, p.cyclic_counter as u64)
                    .put(6, p.path_index as u64)
                    .put(13, p.offset as u64)
                    .put(2, p.position_index as u64)
                    .put(9, p.position_age as u64)
                    .put(9, p.speed_raw as u64)
                    .put(8, p.relative_heading as u64)
                    .put(5, p.position_probability as u64)
                    .put(3, p.position_confidence as u64)
                    .put(3, p.current_lane as u64)
                    .put(1, 0);
            }
            Message::ProfileShort(p) => {
                w.put(3, PROFILE_SHORT as u64)
                    .put(2, p.cyclic_counter as u64)
                    .put(1, p.retransmission as u64)
                    .put(6, p.path_index as u64)
                    .put(13, p.offset as u64)
                    .put(1, p.update as u64)
                    .put(5, p.profile_type as u64)
                    .put(1, p.control_point as u64)
                    .put(10, p.value0 as u64)
                    .put(10, p.distance1 as u64)
                    .put(10, p.value1 as u64)
                    .put(2, p.accuracy as u64);
            }
            Message::ProfileLong(p) => {
                w.put(3, PROFILE_LONG as u64)
                    .put(2, p.cyclic_counter as u64)
                    .put(1, p.retransmission as u64)
                    .put(6, p.path_index as u64)
                    .put(13, p.offset as u64)
                    .put(1, p.update as u64)
                    .put(5, p.profile_type as u64)
                    .put(1, p.control_point as u64)
                    .put(32, p.value as u64);
            }
            Message::MetaData(m) => {
                w.put(3, META_DATA as u64)
                    .put(2, m.cyclic_counter as u64)
                    .put(10, m.country_code as u64)
                    .put(15, m.region_code as u64)
                    .put(1, m.driving_side_right as u64)
                    .put(1, m.speed_units_mph as u64)
                    .put(2, m.protocol_major as u64)
                    .put(4, m.protocol_minor as u64)
                    .put(3, m.protocol_sub as u64)
                    .put(9, m.hardware_version as u64)
                    .put(3, m.map_provider as u64)
                    .put(6, m.map_version_year as u64)
                    .put(2, m.map_version_quarter as u64)
                    .put(3, 0);
            }
        }
        w.finish()
    }

    /// Decodes an 8-byte frame. Never panics; unknown types and set reserved bits are errors.
    pub fn decode(frame: [u8; 8]) -> Result<Message, FrameError> {
        let mut r = BitReader {
            bits: u64::from_be_bytes(frame),
            used: 0,
        };
        let ty = r.take(3) as u8;
        Ok(match ty {
            POSITION => {
                let p = Position {
                    cyclic_counter: r.take(2) as u8,
                    path_index: r.take(6) as u8,
                    offset: r.take(13) as u16,
                    position_index: r.take(2) as u8,
                    position_age: r.take(9) as u16,
                    speed_raw: r.take(9) as u16,
                    relative_heading: r.take(8) as u8,
                    position_probability: r.take(5) as u8,
                    position_confidence: r.take(3) as u8,
                    current_lane: r.take(3) as u8,
                };
                if r.take(1) != 0 {
                    return Err(FrameError::Reserved("POSITION"));
                }
                Message::Position(p)
            }
            // Struct fields are read in the order written, which is the frame's order.
            PROFILE_SHORT => Message::ProfileShort(ProfileShort {
                cyclic_counter: r.take(2) as u8,
                retransmission: r.take(1) != 0,
                path_index: r.take(6) as u8,
                offset: r.take(13) as u16,
                update: r.take(1) != 0,
                profile_type: r.take(5) as u8,
                control_point: r.take(1) != 0,
                value0: r.take(10) as u16,
                distance1: r.take(10) as u16,
                value1: r.take(10) as u16,
                accuracy: r.take(2) as u8,
            }),
            PROFILE_LONG => Message::ProfileLong(ProfileLong {
                cyclic_counter: r.take(2) as u8,
                retransmission: r.take(1) != 0,
                path_index: r.take(6) as u8,
                offset: r.take(13) as u16,
                update: r.take(1) != 0,
                profile_type: r.take(5) as u8,
                control_point: r.take(1) != 0,
                value: r.take(32) as u32,
            }),
            META_DATA => {
                let m = MetaData {
                    cyclic_counter: r.take(2) as u8,
                    country_code: r.take(10) as u16,
                    region_code: r.take(15) as u16,
                    driving_side_right: r.take(1) != 0,
                    speed_units_mph: r.take(1) != 0,
                    protocol_major: r.take(2) as u8,
                    protocol_minor: r.take(4) as u8,
                    protocol_sub: r.take(3) as u8,
                    hardware_version: r.take(9) as u16,
                    map_provider: r.take(3) as u8,
                    map_version_year: r.take(6) as u8,
                    map_version_quarter: r.take(2) as u8,
                };
                if r.take(3) != 0 {
                    return Err(FrameError::Reserved("META-DATA"));
                }
                Message::MetaData(m)
            }
            other => return Err(FrameError::UnknownType(other)),
        })
    }

    /// A short name for logs.
    pub fn kind(&self) -> &'static str {
        match self {
            Message::Position(_) => "POSITION",
            Message::ProfileShort(_) => "PROFILE_SHORT",
            Message::ProfileLong(_) => "PROFILE_LONG",
            Message::MetaData(_) => "META_DATA",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_encoding_matches_the_v2_scale() {
        assert_eq!(slope_percent_to_raw(0.0), 511);
        assert_eq!(slope_percent_to_raw(8.0), 591);
        assert_eq!(slope_percent_to_raw(-51.1), 0);
        assert_eq!(slope_percent_to_raw(99.0), 1022);
        assert_eq!(slope_percent_to_raw(f64::NAN), VALUE_NOT_AVAILABLE);
        assert_eq!(slope_raw_to_percent(591), Some(591.0 * 0.1 - 51.1));
        assert_eq!(slope_raw_to_percent(1023), None);
    }

    #[test]
    fn value_scalings_are_the_specifications() {
        assert_eq!(altitude_m_to_raw(0.0), 100_000);
        assert_eq!(altitude_raw_to_m(100_000 + 25_050), Some(250.5));
        assert_eq!(altitude_m_to_raw(f64::NAN), LONG_NOT_AVAILABLE);
        assert_eq!(altitude_raw_to_m(LONG_NOT_AVAILABLE), None);
        assert_eq!(latitude_deg_to_raw(45.5), 1_355_000_000);
        assert_eq!(longitude_deg_to_raw(-13.25), 1_667_500_000);
        assert!((latitude_raw_to_deg(1_355_000_000).unwrap() - 45.5).abs() < 1e-9);
        assert_eq!(speed_mps_to_raw(0.0), 64);
        assert_eq!(speed_mps_to_raw(20.0), 164);
        assert_eq!(speed_mps_to_raw(-20.0), 0);
        assert_eq!(speed_mps_to_raw(f64::NAN), SPEED_NOT_AVAILABLE);
        assert_eq!(speed_raw_to_mps(164), Some(20.0));
        assert_eq!(speed_raw_to_mps(511), None);
    }

    #[test]
    fn unknown_type_is_an_error() {
        assert_eq!(Message::decode([0; 8]), Err(FrameError::UnknownType(0)));
        assert_eq!(
            Message::decode([0xE0, 0, 0, 0, 0, 0, 0, 0]),
            Err(FrameError::UnknownType(7))
        );
    }
}
