//! The route recording (`hevmpc route -o route.mcap`): what a car would have received while
//! driving the route's speed target — the ADASIS-v2-style messages (`/ehorizon/adasis`), the speed
//! target (`/route/speed_target`) and route metadata (`/route/info`) — plus the road itself
//! (`/route/profile`), which only the simulated plant reads in a replay, never the controller.

use std::path::Path;

use anyhow::{anyhow, bail, Context};
use ehorizon::{Message, Provider, ProviderConfig, Route, SpeedPlan};
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::mcap_io::{for_each_message, McapOut};
use crate::schemas::{self, OLDEST_READABLE_SCHEMA_VERSION, RECORDING_SCHEMA_VERSION};

pub const TOPIC_INFO: &str = "/route/info";
pub const TOPIC_PROFILE: &str = "/route/profile";
pub const TOPIC_SPEED: &str = "/route/speed_target";
pub const TOPIC_ADASIS: &str = "/ehorizon/adasis";
/// How `/route/info` source of a live drive (`hevmpc run --record`) begins.
pub const LIVE_SOURCE_PREFIX: &str = "hevmpc run";

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RouteInfo {
    pub schema_version: u32,
    pub name: String,
    pub source: String,
    pub segment_length_m: f64,
    pub segments: usize,
    pub length_m: f64,
    pub altitude_min_m: f64,
    pub altitude_max_m: f64,
    pub max_speed_mps: f64,
    pub coast: bool,
    pub hevmpc_version: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProfileRow {
    pub segment: usize,
    pub grade: f64,
    /// Altitude at the segment's start, m.
    pub altitude_m: f64,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub lat_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub lon_deg: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpeedRow {
    pub node: usize,
    pub distance_m: f64,
    pub speed_mps: f64,
    /// Standstill at this node, s (a stop; 0 = none). Absent in recordings before stops existed.
    #[serde(default)]
    pub dwell_s: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AdasisRow {
    /// Segment before which the message arrived.
    pub segment: usize,
    pub frame_hex: String,
    pub message: Message,
}

/// A horizon message as hevmpc 0.1 recorded it (schema 1: its own frame layout, slope types
/// 4 step / 5 linear, PROFILE LONG altitude in signed decimetres and latitude/longitude in
/// signed 10⁻⁷ degrees, POSITION speed = raw × 0.2 m/s) in the specification's terms. The
/// fields are taken from the recorded message, not its frame, so the old layout never matters.
pub fn migrate_schema1(m: Message) -> Message {
    use ehorizon::adasis::{self as a, long_type};
    match m {
        Message::Position(mut p) => {
            if p.speed_raw < a::SPEED_NOT_AVAILABLE {
                p.speed_raw = a::speed_mps_to_raw(p.speed_raw as f64 * 0.2);
            }
            Message::Position(p)
        }
        Message::ProfileShort(mut s) => {
            s.profile_type = match s.profile_type {
                4 => a::short_type::SLOPE_STEP,
                5 => a::short_type::SLOPE_LINEAR,
                t => t,
            };
            Message::ProfileShort(s)
        }
        Message::ProfileLong(mut l) => {
            let signed = l.value as i32 as f64;
            l.value = match l.profile_type {
                long_type::ALTITUDE => a::altitude_m_to_raw(signed / 10.0),
                long_type::LATITUDE => a::latitude_deg_to_raw(signed * 1e-7),
                long_type::LONGITUDE => a::longitude_deg_to_raw(signed * 1e-7),
                _ => l.value,
            };
            Message::ProfileLong(l)
        }
        Message::MetaData(d) => Message::MetaData(d),
    }
}

/// Declares the four topics every route recording has (`hevmpc replay` reads these).
pub fn declare_route_topics<W: std::io::Write + std::io::Seek>(
    out: &mut McapOut<W>,
) -> anyhow::Result<()> {
    out.topic(TOPIC_INFO, "hevmpc.RouteInfo", &schemas::route_info())?;
    out.topic(
        TOPIC_PROFILE,
        "hevmpc.RouteProfile",
        &schemas::route_profile(),
    )?;
    out.topic(TOPIC_SPEED, "hevmpc.SpeedTarget", &schemas::speed_target())?;
    out.topic(TOPIC_ADASIS, "hevmpc.AdasisFrame", &schemas::adasis())
}

/// A route recording in memory.
#[derive(Debug, Clone)]
pub struct RouteRecording {
    pub info: RouteInfo,
    pub route: Route,
    pub speed: SpeedPlan,
    /// Messages per segment (index = segment before which they arrived).
    pub messages: Vec<Vec<Message>>,
}

/// Node times along the speed target (constant acceleration per segment, stops included), s.
pub fn node_times(speed: &SpeedPlan, segment_length_m: f64) -> Vec<f64> {
    speed.node_times_s(segment_length_m)
}

pub fn hex(frame: &[u8; 8]) -> String {
    frame.iter().map(|b| format!("{b:02x}")).collect()
}

impl RouteRecording {
    /// Records what the provider emits as the car follows the speed target.
    pub fn record(
        route: Route,
        speed: SpeedPlan,
        provider: ProviderConfig,
    ) -> anyhow::Result<Self> {
        let n = route.segment_count();
        let mut p = Provider::new(&route, provider)?;
        let mut messages = Vec::with_capacity(n);
        for i in 0..n {
            let mut out = Vec::new();
            p.advance(
                i as f64 * route.segment_length_m(),
                speed.target_mps[i],
                &mut out,
            );
            messages.push(out);
        }
        let (lo, hi) = route.altitude_range_m();
        let info = RouteInfo {
            schema_version: RECORDING_SCHEMA_VERSION,
            name: route.name().to_string(),
            source: route.source().to_string(),
            segment_length_m: route.segment_length_m(),
            segments: n,
            length_m: route.length_m(),
            altitude_min_m: lo,
            altitude_max_m: hi,
            max_speed_mps: speed.max_mps,
            coast: speed.coast,
            hevmpc_version: env!("CARGO_PKG_VERSION").to_string(),
        };
        Ok(RouteRecording {
            info,
            route,
            speed,
            messages,
        })
    }

    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        write_atomic(path, |w| {
            let mut out = McapOut::new(w)?;
            declare_route_topics(&mut out)?;
            let t = node_times(&self.speed, self.route.segment_length_m());
            let ns = |s: f64| (s * 1e9).round() as u64;
            out.write(TOPIC_INFO, 0, &self.info)?;
            for (i, g) in self.route.grade().iter().enumerate() {
                let c = self.route.coordinates().map(|c| c[i]);
                out.write(
                    TOPIC_PROFILE,
                    ns(t[i]),
                    &ProfileRow {
                        segment: i,
                        grade: *g,
                        altitude_m: self.route.altitude_m()[i],
                        lat_deg: c.map(|c| c.lat_deg),
                        lon_deg: c.map(|c| c.lon_deg),
                    },
                )?;
            }
            for (i, v) in self.speed.target_mps.iter().enumerate() {
                out.write(
                    TOPIC_SPEED,
                    ns(t[i]),
                    &SpeedRow {
                        node: i,
                        distance_m: i as f64 * self.route.segment_length_m(),
                        speed_mps: *v,
                        dwell_s: if i == 0 {
                            0.0
                        } else {
                            self.speed.dwell_after(i - 1)
                        },
                    },
                )?;
            }
            for (i, msgs) in self.messages.iter().enumerate() {
                for m in msgs {
                    out.write(
                        TOPIC_ADASIS,
                        ns(t[i]),
                        &AdasisRow {
                            segment: i,
                            frame_hex: hex(&m.encode()),
                            message: *m,
                        },
                    )?;
                }
            }
            out.finish()
        })
    }

    /// Reads a route recording. With `recover`, a damaged file yields the readable prefix of the
    /// route; without it, damage is an error that says how much is readable.
    pub fn read(path: &Path, recover: bool) -> anyhow::Result<(Self, Option<String>)> {
        let file = path.display().to_string();
        let mut info: Option<RouteInfo> = None;
        let mut profile: Vec<ProfileRow> = Vec::new();
        let mut speeds: Vec<SpeedRow> = Vec::new();
        let mut adasis: Vec<(usize, Message)> = Vec::new();
        let mut count = 0usize;
        // The first bad message; reported after the stream, so that damage is told first.
        let mut bad: Option<anyhow::Error> = None;
        let damage = for_each_message(path, |topic, encoding, data| {
            count += 1;
            if bad.is_some() {
                return;
            }
            let ctx = || format!("{file}: message {count} on {topic}");
            let parsed = (|| -> anyhow::Result<()> {
                if encoding != "jsonschema"
                    && [TOPIC_INFO, TOPIC_PROFILE, TOPIC_SPEED, TOPIC_ADASIS].contains(&topic)
                {
                    bail!(
                        "{}: schema encoding {encoding:?}, expected jsonschema",
                        ctx()
                    );
                }
                match topic {
                    // A live recording writes a provisional info (0 segments) first and the
                    // final one at its end; any other second info is refused, not silently
                    // preferred.
                    TOPIC_INFO if info.as_ref().is_some_and(|i: &RouteInfo| i.segments > 0) => {
                        bail!(
                            "{}: a second {TOPIC_INFO} record (a recording has one)",
                            ctx()
                        )
                    }
                    TOPIC_INFO => info = Some(serde_json::from_slice(data).with_context(ctx)?),
                    TOPIC_PROFILE => profile.push(serde_json::from_slice(data).with_context(ctx)?),
                    TOPIC_SPEED => speeds.push(serde_json::from_slice(data).with_context(ctx)?),
                    TOPIC_ADASIS => {
                        // Only the decoded message is kept (its hex copy is for readers).
                        let a: AdasisRow = serde_json::from_slice(data).with_context(ctx)?;
                        adasis.push((a.segment, a.message));
                    }
                    _ => {}
                }
                Ok(())
            })();
            if let Err(e) = parsed {
                bad = Some(e);
            }
        })?;
        if let Some(d) = &damage {
            if !recover {
                let readable = count;
                bail!(
                    "{file}: damaged MCAP ({d}); {readable} messages are readable before the damage — use --recover to replay the readable part"
                );
            }
        }
        if let Some(e) = bad {
            return Err(e);
        }
        let info = info.ok_or_else(|| {
            anyhow!("{file}: missing topic {TOPIC_INFO} (not a hevmpc route recording?)")
        })?;
        if !(OLDEST_READABLE_SCHEMA_VERSION..=RECORDING_SCHEMA_VERSION)
            .contains(&info.schema_version)
        {
            bail!("{file}: {TOPIC_INFO} schema_version {} is not supported (this hevmpc reads {OLDEST_READABLE_SCHEMA_VERSION} to {RECORDING_SCHEMA_VERSION}; a newer hevmpc wrote it?)", info.schema_version);
        }
        let migrate = info.schema_version == 1;
        // A live drive may have received no frame at all (its horizon stalled all the way).
        let live = info.source.starts_with(LIVE_SOURCE_PREFIX);
        for (topic, n) in [
            (TOPIC_PROFILE, profile.len()),
            (TOPIC_SPEED, speeds.len()),
            (TOPIC_ADASIS, adasis.len() + usize::from(live)),
        ] {
            if n == 0 {
                bail!("{file}: missing topic {topic}");
            }
        }
        profile.sort_by_key(|p| p.segment);
        speeds.sort_by_key(|s| s.node);
        if let Some(w) = profile.windows(2).find(|w| w[0].segment == w[1].segment) {
            bail!(
                "{file}: {TOPIC_PROFILE} segment {} is recorded twice",
                w[0].segment
            );
        }
        if let Some(w) = speeds.windows(2).find(|w| w[0].node == w[1].node) {
            bail!("{file}: {TOPIC_SPEED} node {} is recorded twice", w[0].node);
        }
        let l = info.segment_length_m;
        if !(l.is_finite() && (1.0..=1000.0).contains(&l)) {
            bail!("{file}: {TOPIC_INFO} segment_length_m = {l} is out of range [1, 1000] m");
        }
        let v_max = info.max_speed_mps;
        if !(v_max.is_finite() && v_max > 0.0 && v_max <= 100.0) {
            bail!("{file}: {TOPIC_INFO} max_speed_mps = {v_max} is out of range (0, 100]");
        }
        if info.segments > ehorizon::route::MAX_SEGMENTS {
            bail!(
                "{file}: {TOPIC_INFO} segments = {} is more than the {} a route may have",
                info.segments,
                ehorizon::route::MAX_SEGMENTS
            );
        }
        if info.segments > 0 {
            let total = info.segments;
            if let Some(p) = profile.iter().find(|p| p.segment >= total) {
                bail!(
                    "{file}: {TOPIC_PROFILE} segment {} is beyond the route's {total} segments",
                    p.segment
                );
            }
            if let Some(s) = speeds.iter().find(|s| s.node > total) {
                bail!(
                    "{file}: {TOPIC_SPEED} node {} is beyond the route's {total} segments",
                    s.node
                );
            }
            if let Some((segment, _)) = adasis.iter().find(|a| a.0 >= total) {
                bail!(
                    "{file}: {TOPIC_ADASIS} segment {segment} is beyond the route's {total} segments"
                );
            }
        }
        // The readable route: contiguous segments with both their profile and both speed nodes.
        let mut n = 0;
        while n < profile.len()
            && profile[n].segment == n
            && n + 1 < speeds.len()
            && speeds[n].node == n
            && speeds[n + 1].node == n + 1
        {
            n += 1;
        }
        // Damage cuts the horizon messages too: they come in segment order, so only the segments
        // before the last one with a readable message are complete.
        if damage.is_some() {
            let complete = adasis.iter().map(|a| a.0).max().unwrap_or(0);
            n = n.min(complete);
        }
        if info.segments == 0 {
            // A live recording whose run did not end cleanly (`hevmpc run --record`).
            if !recover {
                bail!(
                    "{file}: an unfinished live recording (the run did not end cleanly); {n} segments are readable — use --recover to replay them"
                );
            }
        } else if n < info.segments {
            if !recover {
                bail!(
                    "{file}: only {n} of {} segments are present; use --recover to replay them",
                    info.segments
                );
            }
        } else {
            n = info.segments;
        }
        if n == 0 {
            bail!("{file}: the route is empty (no segment is readable whole)");
        }
        for p in &profile[..n] {
            // The importers' bound: what `route` writes, `replay` reads.
            let max = ehorizon::route::MAX_GRADE;
            if !(p.grade.is_finite() && p.grade.abs() <= max) {
                bail!(
                    "{file}: {TOPIC_PROFILE} segment {} grade = {} is out of range (±{max})",
                    p.segment,
                    p.grade
                );
            }
            if !p.altitude_m.is_finite() {
                bail!(
                    "{file}: {TOPIC_PROFILE} segment {} altitude_m = {} is not finite",
                    p.segment,
                    p.altitude_m
                );
            }
        }
        for s in &speeds[..=n] {
            if !(s.speed_mps.is_finite() && s.speed_mps >= 0.0 && s.speed_mps <= 100.0) {
                bail!(
                    "{file}: {TOPIC_SPEED} node {} speed_mps = {} is out of range [0, 100]",
                    s.node,
                    s.speed_mps
                );
            }
            if !(s.dwell_s.is_finite() && (0.0..=86_400.0).contains(&s.dwell_s)) {
                bail!(
                    "{file}: {TOPIC_SPEED} node {} dwell_s = {} is out of range [0, 86400]",
                    s.node,
                    s.dwell_s
                );
            }
        }
        let grade: Vec<f64> = profile[..n].iter().map(|p| p.grade).collect();
        let mut altitude: Vec<f64> = profile[..n].iter().map(|p| p.altitude_m).collect();
        altitude.push(altitude[n - 1] + grade[n - 1] * l);
        let coordinates = if profile[..n]
            .iter()
            .all(|p| p.lat_deg.is_some() && p.lon_deg.is_some())
        {
            let mut c: Vec<ehorizon::LatLon> = profile[..n]
                .iter()
                .map(|p| ehorizon::LatLon {
                    lat_deg: p.lat_deg.unwrap_or(0.0),
                    lon_deg: p.lon_deg.unwrap_or(0.0),
                })
                .collect();
            c.push(c[n - 1]);
            Some(c)
        } else {
            None
        };
        let route = Route::from_nodes(
            &info.name,
            &format!("{file} ({})", info.source),
            l,
            grade,
            altitude,
            coordinates,
            Some(speeds[1..=n].iter().map(|s| s.dwell_s).collect()),
        )?;
        let speed = SpeedPlan {
            target_mps: speeds[..=n].iter().map(|s| s.speed_mps).collect(),
            max_mps: info.max_speed_mps,
            coast: info.coast,
            dwell_s: speeds[1..=n].iter().map(|s| s.dwell_s).collect(),
        };
        let mut messages = vec![Vec::new(); n];
        let mut horizon_messages = 0usize;
        for (segment, message) in adasis {
            if segment < n {
                messages[segment].push(if migrate {
                    migrate_schema1(message)
                } else {
                    message
                });
                horizon_messages += 1;
            }
        }
        let note = match (damage, info.segments) {
            (Some(d), 0) => Some(format!(
                "{file}: unfinished live recording, damaged ({d}); replaying its readable {n} segments, whose chunks pass their CRC ({horizon_messages} horizon messages)"
            )),
            (None, 0) => Some(format!(
                "{file}: unfinished live recording; replaying its {n} segments ({horizon_messages} horizon messages)"
            )),
            (Some(d), total) => Some(format!(
                "{file}: damaged ({d}); replaying the readable first {n} of {total} segments, whose chunks pass their CRC ({horizon_messages} horizon messages)"
            )),
            (None, _) => None,
        };
        Ok((
            RouteRecording {
                info,
                route,
                speed,
                messages,
            },
            note,
        ))
    }
}
