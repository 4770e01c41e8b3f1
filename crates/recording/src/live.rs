//! `hevmpc run --record drive.mcap`: everything the live loop saw and did, written as a route
//! recording that `hevmpc replay` accepts, plus what only a live drive has.
//!
//! - Route topics: `/route/info`, `/ehorizon/adasis` (every decoded frame, filed under the segment
//!   before which it arrived, as the loop consumed it), `/route/speed_target` (the targets the loop
//!   used) and `/route/profile` — the road for the replay's plant, which a live loop never
//!   measures: the grade the eHorizon announced for each driven segment (0.1 % resolution; 0 where
//!   the horizon was stalled, logged).
//! - Live topics: `/live/state` (each vehicle state received), `/ems/command` (each command sent,
//!   exactly as written to the output) and `/log` (bad lines and frames, fallbacks, misses).
//!
//! The file is written to `NAME.partial` and renamed when the run ends. A chunk is closed every
//! [`FLUSH_EVERY_SEGMENTS`] segments, so if the process dies the `.partial` file keeps the drive up
//! to the last closed chunk; `hevmpc replay --recover NAME.partial` replays it.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use ehorizon::Message;
use ems::supervisor::{Command, Level, NodeTarget, Observer, StateRow};
use serde_json::json;

use crate::mcap_io::McapOut;
use crate::route::{
    declare_route_topics, hex, AdasisRow, ProfileRow, RouteInfo, SpeedRow, TOPIC_ADASIS,
    TOPIC_INFO, TOPIC_PROFILE, TOPIC_SPEED,
};
use crate::schemas::{self, RECORDING_SCHEMA_VERSION};
use crate::trace::TOPIC_LOG;

pub const TOPIC_LIVE_STATE: &str = "/live/state";
pub const TOPIC_COMMAND: &str = "/ems/command";
/// Segments between closed chunks (what a crash can lose at most).
pub const FLUSH_EVERY_SEGMENTS: usize = 10;

/// Most segments one state may advance the recording by (20 km at 50 m); a longer jump ends it.
pub const MAX_RECORDED_GAP_SEGMENTS: usize = 400;

pub struct LiveRecorder {
    out: McapOut<BufWriter<File>>,
    partial: PathBuf,
    path: PathBuf,
    info: RouteInfo,
    /// Profile rows written so far (= the next segment to describe).
    profiled: usize,
    altitude_m: f64,
    altitude_range_m: (f64, f64),
    last_t_ns: u64,
    last_target_mps: f64,
    /// Set by the first failed write; later writes are skipped (the loop must go on).
    failed: Option<String>,
}

fn ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).round() as u64
    } else {
        0
    }
}

/// `drive.mcap` → `drive.mcap.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

impl LiveRecorder {
    /// Starts a recording; `source` says where the inputs came from.
    pub fn create(
        path: &Path,
        segment_length_m: f64,
        max_speed_mps: f64,
        coast: bool,
        source: String,
    ) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create directory {}", dir.display()))?;
        }
        let partial = partial_path(path);
        let file = File::create(&partial)
            .with_context(|| format!("--record: cannot create {}", partial.display()))?;
        let mut out = McapOut::new(BufWriter::new(file))?;
        declare_route_topics(&mut out)?;
        out.topic(TOPIC_LIVE_STATE, "hevmpc.LiveState", &schemas::live_state())?;
        out.topic(TOPIC_COMMAND, "hevmpc.Command", &schemas::command())?;
        out.topic(TOPIC_LOG, "foxglove.Log", &schemas::foxglove_log())?;
        let info = RouteInfo {
            schema_version: RECORDING_SCHEMA_VERSION,
            name: "live drive".into(),
            source,
            segment_length_m,
            // 0 until the run ends: marks an unfinished live recording.
            segments: 0,
            length_m: 0.0,
            altitude_min_m: 0.0,
            altitude_max_m: 0.0,
            max_speed_mps,
            coast,
            hevmpc_version: env!("CARGO_PKG_VERSION").to_string(),
        };
        out.write(TOPIC_INFO, 0, &info)?;
        Ok(LiveRecorder {
            out,
            partial,
            path: path.to_path_buf(),
            info,
            profiled: 0,
            altitude_m: 0.0,
            altitude_range_m: (0.0, 0.0),
            last_t_ns: 0,
            last_target_mps: 0.0,
            failed: None,
        })
    }

    /// Runs one write; the first failure is reported once and ends the recording, not the loop.
    fn guard(&mut self, f: impl FnOnce(&mut Self) -> anyhow::Result<()>) {
        if self.failed.is_some() {
            return;
        }
        if let Err(e) = f(self) {
            eprintln!(
                "warning: recording to {} failed ({e:#}); the loop goes on unrecorded, the file keeps what was written",
                self.partial.display()
            );
            self.failed = Some(format!("{e:#}"));
        }
    }

    fn stamp(&mut self, t_s: f64) -> u64 {
        // Log times never run backwards, whatever the input's clock does.
        self.last_t_ns = self.last_t_ns.max(ns(t_s));
        self.last_t_ns
    }

    fn write_log(&mut self, t_s: f64, level: Level, message: String) -> anyhow::Result<()> {
        let t = self.stamp(t_s);
        let body = json!({
            "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
            "level": level as u8, "message": message, "name": "hevmpc run", "file": "", "line": 0,
        });
        self.out.write(TOPIC_LOG, t, &body)
    }

    /// Closes the route (the end node's target is `end_target_mps`, its stop `end_dwell_s`), writes
    /// the final info and renames the file into place. Returns the path and the number of segments.
    pub fn finish(
        mut self,
        end_target_mps: Option<f64>,
        end_dwell_s: f64,
    ) -> anyhow::Result<(PathBuf, usize)> {
        if let Some(e) = &self.failed {
            anyhow::bail!(
                "recording failed during the run ({e}); {} keeps what was written before",
                self.partial.display()
            );
        }
        let n = self.profiled;
        let t = self.last_t_ns;
        self.out.write(
            TOPIC_SPEED,
            t,
            &SpeedRow {
                node: n,
                distance_m: n as f64 * self.info.segment_length_m,
                speed_mps: end_target_mps.unwrap_or(self.last_target_mps),
                dwell_s: end_dwell_s,
            },
        )?;
        self.info.segments = n;
        self.info.length_m = n as f64 * self.info.segment_length_m;
        (self.info.altitude_min_m, self.info.altitude_max_m) = self.altitude_range_m;
        self.out.write(TOPIC_INFO, t, &self.info)?;
        self.out.finish()?;
        std::fs::rename(&self.partial, &self.path).with_context(|| {
            format!(
                "cannot rename {} to {}",
                self.partial.display(),
                self.path.display()
            )
        })?;
        Ok((self.path, n))
    }
}

/// What the live supervisor reports, recorded. A write that fails ends the recording (once,
/// with a warning), never the loop.
impl Observer for LiveRecorder {
    /// A decoded frame that will be consumed before `segment`'s replan.
    fn frame(&mut self, t_s: f64, segment: usize, m: &Message) {
        self.guard(|me| {
            let t = me.stamp(t_s);
            let row = AdasisRow {
                segment,
                frame_hex: hex(&m.encode()),
                message: *m,
            };
            me.out.write(TOPIC_ADASIS, t, &row)
        })
    }

    fn log(&mut self, t_s: f64, level: Level, message: String) {
        self.guard(|me| me.write_log(t_s, level, message))
    }

    fn state(&mut self, row: &StateRow) {
        self.guard(|me| {
            let t = me.stamp(row.t);
            me.out.write(TOPIC_LIVE_STATE, t, row)
        })
    }

    /// The road and speed target of the segments up to and including `segment`, from the horizon
    /// the loop planned on (`horizon[k]` = grade of segment `segment + k`; `previous` = the
    /// horizon of the last replan, for segments the input skipped) and the target of its node.
    fn segment(
        &mut self,
        t_s: f64,
        segment: usize,
        horizon: &[Option<f64>],
        previous: &[Option<f64>],
        previous_segment: Option<usize>,
        node: NodeTarget,
    ) {
        let NodeTarget {
            speed_mps: target_mps,
            dwell_s: node_dwell_s,
        } = node;
        self.guard(|me| {
            let t = me.stamp(t_s);
            // Bounded per call: a position that jumps far ahead ends the recording (the loop
            // goes on) instead of writing segments without end.
            let gap = segment.saturating_sub(me.profiled);
            if gap > MAX_RECORDED_GAP_SEGMENTS {
                me.write_log(
                    t_s,
                    Level::Warning,
                    format!("segment {segment}: the position jumped {gap} segments ahead; recording ends here"),
                )?;
                me.out.flush()?;
                anyhow::bail!(
                    "position jumped {gap} segments ahead (more than {MAX_RECORDED_GAP_SEGMENTS}); recording stopped"
                );
            }
            while me.profiled <= segment {
                let i = me.profiled;
                let grade = if i == segment {
                    horizon.first().copied().flatten()
                } else {
                    previous_segment
                        .and_then(|p| previous.get(i.checked_sub(p)?).copied().flatten())
                };
                if grade.is_none() {
                    me.write_log(
                        t_s,
                        Level::Warning,
                        format!(
                            "segment {i}: grade unknown (horizon stalled); recorded as 0 for replay"
                        ),
                    )?;
                }
                let grade = grade.unwrap_or(0.0);
                me.out.write(
                    TOPIC_PROFILE,
                    t,
                    &ProfileRow {
                        segment: i,
                        grade,
                        altitude_m: me.altitude_m,
                        lat_deg: None,
                        lon_deg: None,
                    },
                )?;
                me.out.write(
                    TOPIC_SPEED,
                    t,
                    &SpeedRow {
                        node: i,
                        distance_m: i as f64 * me.info.segment_length_m,
                        speed_mps: target_mps,
                        // A stop at a node the loop skipped is not known to it.
                        dwell_s: if i == segment { node_dwell_s } else { 0.0 },
                    },
                )?;
                me.altitude_m += grade * me.info.segment_length_m;
                me.altitude_range_m = (
                    me.altitude_range_m.0.min(me.altitude_m),
                    me.altitude_range_m.1.max(me.altitude_m),
                );
                me.profiled += 1;
                if me.profiled.is_multiple_of(FLUSH_EVERY_SEGMENTS) {
                    me.out.flush()?;
                }
            }
            me.last_target_mps = target_mps;
            Ok(())
        })
    }

    /// A command exactly as it was sent.
    fn command(&mut self, t_s: f64, cmd: &Command) {
        self.guard(|me| {
            let t = me.stamp(t_s);
            me.out.write(TOPIC_COMMAND, t, cmd)
        })
    }
}
