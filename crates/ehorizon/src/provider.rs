//! Horizon provider: turns a route and the vehicle's position into the ADASIS-v2-style message
//! stream a car would receive while it advances.
//!
//! Each call to [`Provider::advance`] emits, in this order: META-DATA when due (cyclically), one
//! POSITION, the slope of every segment that newly entered the horizon as a PROFILE SHORT "slope
//! linear" message spanning exactly that segment (value0 = value1 = the segment's mean grade), the
//! altitude (and coordinates, where known) of the new nodes as PROFILE LONG messages, and, when due,
//! a retransmission of the whole horizon ahead with the retransmission flag set (so that a receiver
//! that missed messages or was reset recovers). Offsets are cyclic modulo 8191 m, so the horizon
//! ahead plus the trailing part kept behind the car must stay below 8191 m.

use serde::{Deserialize, Serialize};

use crate::adasis::{
    altitude_m_to_raw, latitude_deg_to_raw, long_type, longitude_deg_to_raw, short_type,
    slope_percent_to_raw, speed_mps_to_raw, Message, MetaData, Position, ProfileLong, ProfileShort,
    OFFSET_MODULUS,
};
use crate::error::RouteError;
use crate::route::Route;

/// Provider settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProviderConfig {
    /// How far ahead the profile is sent, m.
    pub horizon_m: f64,
    /// How far behind the car a receiver must keep the profile (part of the 8191 m offset budget), m.
    pub trailing_m: f64,
    /// Path index of the main path.
    pub path_index: u8,
    /// META-DATA every this many metres travelled.
    pub metadata_every_m: f64,
    /// Full retransmission of the horizon every this many metres travelled (0 = never).
    pub retransmit_every_m: f64,
}

impl Default for ProviderConfig {
    fn default() -> Self {
        ProviderConfig {
            horizon_m: 8000.0,
            trailing_m: 150.0,
            path_index: 8,
            metadata_every_m: 500.0,
            retransmit_every_m: 2000.0,
        }
    }
}

impl ProviderConfig {
    pub fn validate(&self, segment_length_m: f64) -> Result<(), RouteError> {
        if !(self.horizon_m.is_finite() && self.horizon_m >= segment_length_m) {
            return Err(RouteError::param(
                "horizon_m",
                self.horizon_m,
                "must be at least one segment",
            ));
        }
        if !(self.trailing_m.is_finite() && self.trailing_m >= 0.0) {
            return Err(RouteError::param(
                "trailing_m",
                self.trailing_m,
                "must not be negative",
            ));
        }
        // The furthest message starts one segment before the horizon end; its offset and the car's
        // trailing part must fit one offset cycle: horizon + trailing ≤ 8190 m.
        if self.horizon_m + self.trailing_m > (OFFSET_MODULUS - 1) as f64 {
            return Err(RouteError::param(
                "horizon_m",
                self.horizon_m,
                format!(
                    "horizon + trailing part must fit the 13-bit offset range (8190 m); trailing is {} m",
                    self.trailing_m
                ),
            ));
        }
        if self.path_index > 63 {
            return Err(RouteError::param(
                "path_index",
                self.path_index,
                "is a 6-bit field (0–63)",
            ));
        }
        Ok(())
    }
}

/// Emits the message stream for one route.
#[derive(Debug, Clone)]
pub struct Provider<'r> {
    route: &'r Route,
    cfg: ProviderConfig,
    /// Segments [0, sent) have been sent.
    sent: usize,
    counters: [u8; 4],
    next_metadata_m: f64,
    next_retransmit_m: f64,
}

/// Cyclic 13-bit offset of an absolute path position (whole metres).
pub fn cyclic_offset(position_m: f64) -> u16 {
    (position_m.max(0.0).round() as u64 % OFFSET_MODULUS as u64) as u16
}

impl<'r> Provider<'r> {
    pub fn new(route: &'r Route, cfg: ProviderConfig) -> Result<Self, RouteError> {
        cfg.validate(route.segment_length_m)?;
        let l = route.segment_length_m;
        if (l - l.round()).abs() > 1e-9 || l > 1022.0 {
            return Err(RouteError::param(
                "segment_length_m",
                l,
                "the provider needs whole metres up to 1022 m (offsets and distance1 are integer metres)",
            ));
        }
        Ok(Provider {
            route,
            cfg,
            sent: 0,
            counters: [0; 4],
            next_metadata_m: 0.0,
            next_retransmit_m: cfg.retransmit_every_m,
        })
    }

    pub fn config(&self) -> &ProviderConfig {
        &self.cfg
    }

    fn counter(&mut self, k: usize) -> u8 {
        let c = self.counters[k];
        self.counters[k] = (c + 1) & 3;
        c
    }

    fn slope_message(&mut self, seg: usize, retransmission: bool) -> Message {
        let l = self.route.segment_length_m;
        let raw = slope_percent_to_raw(self.route.grade[seg] * 100.0);
        Message::ProfileShort(ProfileShort {
            offset: cyclic_offset(seg as f64 * l),
            cyclic_counter: self.counter(1),
            retransmission,
            control_point: false,
            path_index: self.cfg.path_index,
            profile_type: short_type::SLOPE_LINEAR,
            update: false,
            accuracy: 3,
            value0: raw,
            distance1: l as u16,
            value1: raw,
        })
    }

    fn long_message(
        &mut self,
        node: usize,
        profile_type: u8,
        value: u32,
        retransmission: bool,
    ) -> Message {
        Message::ProfileLong(ProfileLong {
            offset: cyclic_offset(node as f64 * self.route.segment_length_m),
            cyclic_counter: self.counter(2),
            retransmission,
            control_point: false,
            path_index: self.cfg.path_index,
            profile_type,
            update: false,
            value,
        })
    }

    fn node_messages(&mut self, node: usize, retransmission: bool, out: &mut Vec<Message>) {
        let alt = altitude_m_to_raw(self.route.altitude_m[node]);
        out.push(self.long_message(node, long_type::ALTITUDE, alt, retransmission));
        if let Some(c) = self.route.coordinates.as_ref().map(|c| c[node]) {
            let lat = latitude_deg_to_raw(c.lat_deg);
            let lon = longitude_deg_to_raw(c.lon_deg);
            out.push(self.long_message(node, long_type::LATITUDE, lat, retransmission));
            out.push(self.long_message(node, long_type::LONGITUDE, lon, retransmission));
        }
    }

    /// Messages for the vehicle at `position_m` (from the route start) moving at `speed_mps`.
    pub fn advance(&mut self, position_m: f64, speed_mps: f64, out: &mut Vec<Message>) {
        let l = self.route.segment_length_m;
        let n = self.route.segment_count();
        if position_m >= self.next_metadata_m {
            let cyclic_counter = self.counter(3);
            out.push(Message::MetaData(MetaData {
                cyclic_counter,
                country_code: 0,
                region_code: 0,
                driving_side_right: true,
                speed_units_mph: false,
                protocol_major: 2,
                protocol_minor: 0,
                protocol_sub: 0,
                hardware_version: 0,
                map_provider: 0,
                map_version_year: 26,
                map_version_quarter: 0,
            }));
            self.next_metadata_m = position_m + self.cfg.metadata_every_m;
        }
        let speed_raw = speed_mps_to_raw(speed_mps);
        let cyclic_counter = self.counter(0);
        out.push(Message::Position(Position {
            offset: cyclic_offset(position_m),
            cyclic_counter,
            path_index: self.cfg.path_index,
            position_index: 0,
            position_age: 0,
            speed_raw,
            relative_heading: 0,
            position_probability: 31,
            position_confidence: 0,
            current_lane: 0,
        }));
        let first_unsent = self.sent;
        let horizon_end = position_m + self.cfg.horizon_m;
        while self.sent < n && (self.sent + 1) as f64 * l <= horizon_end + 1e-9 {
            let s = self.sent;
            out.push(self.slope_message(s, false));
            if s == 0 {
                self.node_messages(0, false, out);
            }
            self.node_messages(s + 1, false, out);
            self.sent += 1;
        }
        if self.cfg.retransmit_every_m > 0.0 && position_m >= self.next_retransmit_m {
            let here = ((position_m / l).floor() as usize).min(n);
            for s in here..first_unsent {
                out.push(self.slope_message(s, true));
                self.node_messages(s, true, out);
            }
            self.next_retransmit_m = position_m + self.cfg.retransmit_every_m;
        }
    }
}
