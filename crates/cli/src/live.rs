//! `hevmpc run`: the deployable loop. Reads JSON lines (from stdin or UDP datagrams):
//!
//! - `{"t": 12.5, "frame": "8a0b…"}` — one ADASIS v2 8-byte CAN frame as 16 hex digits, with its
//!   timestamp in s;
//! - `{"t": 12.6, "state": {"position_m": 1050.0, "speed_mps": 19.4, "soc": 0.61, "gear": 5}}` —
//!   the vehicle state; on each new segment (position / segment length) the controller replans;
//! - `{"end": true}` — stop.
//!
//! For every new segment it writes one JSON line: `{"segment", "t", "demand", "controller",
//! "solve_time_ms", "deadline_ms", "deadline_missed", "known_ahead_m"}`. It keeps running through
//! bad lines and frames (counted, logged to stderr), a stalled horizon (less than one segment known
//! ahead: the charge-sustaining rule-based controller decides until the horizon is valid again) and
//! deadline misses (the previous plan's next action, counted). Speed targets come from a route
//! recording (`--speed-from`) or a constant set speed. With a [`LiveRecorder`] everything seen and
//! done is also recorded for `hevmpc replay` (see [`crate::live_record`]).

use std::io::Write;

use ehorizon::{Message, Reconstructor, ReconstructorConfig};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::{RuleBased, RuleBasedParams};
use ems::{Controller, Observation};
use hev_model::{Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use crate::live_record::{Level, LiveRecorder, NodeTarget, StateRow};

/// Where the speed targets come from.
pub enum Targets {
    /// Per node, m/s (from a route recording), with the coasting cap and flag.
    Profile {
        target_mps: Vec<f64>,
        /// Standstill at the end of each segment, s (stops).
        dwell_s: Vec<f64>,
        max_mps: f64,
        coast: bool,
    },
    /// A constant set speed, m/s.
    Constant(f64),
}

impl Targets {
    /// Fills the targets and stops of the `count` segments from `segment`; returns the limits.
    fn ahead(
        &self,
        segment: usize,
        count: usize,
        out: &mut Vec<f64>,
        dwell: &mut Vec<f64>,
    ) -> (f64, bool) {
        out.clear();
        dwell.clear();
        match self {
            Targets::Profile {
                target_mps,
                dwell_s,
                ..
            } => {
                let last = *target_mps.last().unwrap_or(&20.0);
                out.extend(
                    (0..count).map(|k| target_mps.get(segment + 1 + k).copied().unwrap_or(last)),
                );
                dwell.extend((0..count).map(|k| dwell_s.get(segment + k).copied().unwrap_or(0.0)));
            }
            Targets::Constant(v) => {
                out.resize(count, *v);
                dwell.resize(count, 0.0);
            }
        }
        self.limits()
    }

    /// Standstill at node `i` (the end of segment `i − 1`), s.
    pub fn dwell_at_node(&self, i: usize) -> f64 {
        match self {
            Targets::Profile { dwell_s, .. } => i
                .checked_sub(1)
                .and_then(|k| dwell_s.get(k).copied())
                .unwrap_or(0.0),
            Targets::Constant(_) => 0.0,
        }
    }

    /// Target at node `i` (the start of segment `i`), m/s; None past the profile's end.
    pub fn node(&self, i: usize) -> Option<f64> {
        match self {
            Targets::Profile { target_mps, .. } => target_mps.get(i).copied(),
            Targets::Constant(v) => Some(*v),
        }
    }

    /// The coasting cap (m/s) and flag.
    pub fn limits(&self) -> (f64, bool) {
        match self {
            Targets::Profile { max_mps, coast, .. } => (*max_mps, *coast),
            Targets::Constant(v) => (*v, false),
        }
    }

    fn remaining(&self, segment: usize) -> usize {
        match self {
            Targets::Profile { target_mps, .. } => target_mps.len().saturating_sub(segment + 1),
            Targets::Constant(_) => usize::MAX,
        }
    }
}

#[derive(Deserialize)]
struct StateIn {
    position_m: f64,
    speed_mps: f64,
    soc: f64,
    gear: u8,
    /// Whether the engine runs; when the car does not say, the loop assumes it stopped long ago.
    #[serde(default)]
    engine_on: Option<bool>,
}

#[derive(Deserialize)]
struct Line {
    t: Option<f64>,
    frame: Option<String>,
    state: Option<StateIn>,
    #[serde(default)]
    end: bool,
}

#[derive(Serialize)]
struct Command<'a> {
    segment: usize,
    t: f64,
    demand: f64,
    controller: &'a str,
    solve_time_ms: f64,
    deadline_ms: f64,
    deadline_missed: bool,
    known_ahead_m: f64,
}

/// Counters of a live run.
#[derive(Debug, Default, Serialize)]
pub struct LiveStats {
    pub lines: u64,
    pub frames: u64,
    /// Lines skipped: not UTF-8, longer than [`MAX_LINE_BYTES`], not JSON of the input format.
    pub bad_lines: u64,
    pub bad_frames: u64,
    /// States skipped: non-finite or out of range (position, speed, SoC, gear).
    pub bad_states: u64,
    pub replans: u64,
    pub fallback_segments: u64,
    pub deadline_misses: u64,
}

/// Longest input line the loop takes, bytes; a longer one is counted and skipped.
pub const MAX_LINE_BYTES: usize = 64 * 1024;
/// How much of a bad input the warnings quote, characters.
const QUOTE_CHARS: usize = 80;

/// Reads one line of at most [`MAX_LINE_BYTES`] into `buf` (newline dropped). `None` at the end of
/// the input; `Some(true)` when the line was longer (the rest up to its newline is discarded,
/// never held in memory).
pub fn read_bounded_line(
    r: &mut impl std::io::BufRead,
    buf: &mut Vec<u8>,
) -> std::io::Result<Option<bool>> {
    buf.clear();
    let (mut any, mut cut) = (false, false);
    loop {
        let chunk = match r.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            return Ok(any.then_some(cut));
        }
        any = true;
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i, true),
            None => (chunk.len(), false),
        };
        let room = MAX_LINE_BYTES.saturating_sub(buf.len());
        buf.extend_from_slice(&chunk[..take.min(room)]);
        cut |= take > room;
        r.consume(take + usize::from(done));
        if done {
            return Ok(Some(cut));
        }
    }
}

/// The start of a bad input for a warning: the whole of it if short, else its first characters.
fn quote(text: &str) -> String {
    let mut q: String = text.chars().take(QUOTE_CHARS).collect();
    if q.len() < text.len() {
        q.push('…');
    }
    format!("{q:?}")
}

fn parse_hex(s: &str) -> Option<[u8; 8]> {
    if s.len() != 16 {
        return None;
    }
    let mut f = [0u8; 8];
    for (i, b) in f.iter_mut().enumerate() {
        *b = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(f)
}

pub struct Live {
    /// The model, to predict the engine's stop/start state the car does not report.
    vehicle: Vehicle,
    /// Predicted engine state at the start of a segment: (segment, running, clock s).
    engine: Option<(usize, bool, f64)>,
    abc: RecedingAbc,
    fallback: RuleBased,
    recon: Reconstructor,
    targets: Targets,
    segment_length_m: f64,
    soc_target: Option<f64>,
    last_segment: Option<usize>,
    horizon: Vec<Option<f64>>,
    previous_horizon: Vec<Option<f64>>,
    ahead: Vec<f64>,
    dwell_ahead: Vec<f64>,
    recorder: Option<LiveRecorder>,
    pub stats: LiveStats,
}

impl Live {
    pub fn new(
        vehicle: &Vehicle,
        rule_based: RuleBasedParams,
        targets: Targets,
        segment_length_m: f64,
        abc: RecedingAbcConfig,
        soc_target: Option<f64>,
    ) -> Self {
        let c = abc;
        Live {
            vehicle: vehicle.clone(),
            engine: None,
            abc: RecedingAbc::new(vehicle.clone(), c),
            fallback: RuleBased::new(vehicle.clone(), rule_based),
            recon: Reconstructor::new(ReconstructorConfig::default()),
            targets,
            segment_length_m,
            soc_target,
            last_segment: None,
            horizon: Vec::with_capacity(160),
            previous_horizon: Vec::with_capacity(160),
            ahead: Vec::with_capacity(160),
            dwell_ahead: Vec::with_capacity(160),
            recorder: None,
            stats: LiveStats::default(),
        }
    }

    /// Records everything from now on.
    pub fn with_recorder(mut self, recorder: LiveRecorder) -> Self {
        self.recorder = Some(recorder);
        self
    }

    /// Ends the run: closes the recording, if any (its path and segment count).
    pub fn finish(self) -> anyhow::Result<Option<(std::path::PathBuf, usize)>> {
        let end = self.last_segment.and_then(|s| self.targets.node(s + 1));
        let end_dwell = self
            .last_segment
            .map_or(0.0, |s| self.targets.dwell_at_node(s + 1));
        self.recorder.map(|r| r.finish(end, end_dwell)).transpose()
    }

    fn warn(&mut self, t: f64, message: String) {
        eprintln!("warning: {message}");
        if let Some(r) = &mut self.recorder {
            r.log(t, Level::Warning, message);
        }
    }

    /// Handles one input line as bytes (not UTF-8, or cut at [`MAX_LINE_BYTES`]: counted and
    /// skipped); returns false on `end`.
    pub fn line_bytes(
        &mut self,
        bytes: &[u8],
        cut: bool,
        out: &mut dyn Write,
    ) -> std::io::Result<bool> {
        let text = if cut {
            Err(format!("longer than {MAX_LINE_BYTES} bytes"))
        } else {
            std::str::from_utf8(bytes).map_err(|e| format!("not UTF-8 ({e})"))
        };
        match text {
            Ok(text) => self.line(text, out),
            Err(why) => {
                self.stats.lines += 1;
                self.stats.bad_lines += 1;
                let msg = format!("line {}: {why}; skipped", self.stats.lines);
                self.warn(0.0, msg);
                Ok(true)
            }
        }
    }

    /// Why a state cannot be used, if it cannot: the loop skips it and keeps the last one.
    fn state_problem(&self, s: &StateIn) -> Option<String> {
        let max_position = ehorizon::route::MAX_SEGMENTS as f64 * self.segment_length_m;
        let gears = self.vehicle.gear_count();
        if !(s.position_m.is_finite() && (0.0..=max_position).contains(&s.position_m)) {
            Some(format!(
                "position_m = {:?} is outside [0, {max_position}]",
                s.position_m
            ))
        } else if !(s.speed_mps.is_finite()
            && (0.0..=hev_model::step::SPEED_CEILING_MPS).contains(&s.speed_mps))
        {
            Some(format!(
                "speed_mps = {:?} is outside [0, {}]",
                s.speed_mps,
                hev_model::step::SPEED_CEILING_MPS
            ))
        } else if !(s.soc.is_finite() && (0.0..=1.0).contains(&s.soc)) {
            Some(format!("soc = {:?} is outside [0, 1] (a fraction)", s.soc))
        } else if !(1..=gears).contains(&(s.gear as usize)) {
            Some(format!("gear = {} is outside 1..={gears}", s.gear))
        } else {
            None
        }
    }

    /// Handles one input line; returns false on `end`.
    pub fn line(&mut self, text: &str, out: &mut dyn Write) -> std::io::Result<bool> {
        let text = text.trim();
        if text.is_empty() {
            return Ok(true);
        }
        self.stats.lines += 1;
        let line: Line = match serde_json::from_str(text) {
            Ok(l) => l,
            Err(e) => {
                self.stats.bad_lines += 1;
                let msg = format!(
                    "line {}: not a valid input line ({e}): {}; skipped",
                    self.stats.lines,
                    quote(text)
                );
                self.warn(0.0, msg);
                return Ok(true);
            }
        };
        if line.end {
            return Ok(false);
        }
        let t = line.t.unwrap_or(0.0);
        if let Some(hex) = &line.frame {
            self.stats.frames += 1;
            match parse_hex(hex)
                .ok_or("not 16 hex digits")
                .and_then(|f| Message::decode(f).map_err(|_| "not a known ADASIS v2 frame"))
            {
                Ok(m) => {
                    let _ = self.recon.push(&m);
                    let next = self.last_segment.map_or(0, |s| s + 1);
                    if let Some(r) = &mut self.recorder {
                        r.frame(t, next, &m);
                    }
                }
                Err(why) => {
                    self.stats.bad_frames += 1;
                    let msg = format!(
                        "line {}: frame {} {why}; skipped",
                        self.stats.lines,
                        quote(hex)
                    );
                    self.warn(t, msg);
                }
            }
        }
        if let Some(s) = line.state {
            if let Some(why) = self.state_problem(&s) {
                self.stats.bad_states += 1;
                let msg = format!("line {}: state {why}; skipped", self.stats.lines);
                self.warn(t, msg);
                return Ok(true);
            }
            let segment = (s.position_m / self.segment_length_m + 1e-6).floor() as usize;
            if let Some(r) = &mut self.recorder {
                r.state(&StateRow {
                    segment,
                    t,
                    position_m: s.position_m,
                    speed_mps: s.speed_mps,
                    soc: s.soc,
                    gear: s.gear,
                });
            }
            if self.last_segment.is_none() {
                if let Some(r) = &mut self.recorder {
                    let msg = format!(
                        "first state: segment {segment}, {:.2} m/s, SoC {:.2} % (replay with --soc-init {:.2})",
                        s.speed_mps,
                        s.soc * 100.0,
                        s.soc * 100.0
                    );
                    r.log(t, Level::Info, msg);
                }
            }
            if self.last_segment != Some(segment) {
                let previous = self.last_segment.replace(segment);
                self.replan(
                    previous,
                    segment,
                    t,
                    self.with_engine(
                        segment,
                        s.engine_on,
                        VehicleState::new(s.speed_mps, s.soc, s.gear),
                    ),
                    out,
                )?;
            }
        }
        Ok(true)
    }

    /// The engine part of the state: as the car reports it, else as predicted from the last
    /// command (stopped long ago when nothing is known). A report that contradicts the
    /// prediction restarts the dwell clock.
    fn with_engine(
        &self,
        segment: usize,
        reported: Option<bool>,
        state: VehicleState,
    ) -> VehicleState {
        let predicted = self.engine.filter(|e| e.0 == segment).map(|e| (e.1, e.2));
        let (on, clock) = match (reported, predicted) {
            (Some(r), Some((p, c))) if r == p => (r, c),
            (Some(r), Some(_)) => (r, 0.0),
            (Some(r), None) => (r, state.engine_state_s),
            (None, Some(p)) => p,
            (None, None) => (state.engine_on, state.engine_state_s),
        };
        VehicleState {
            engine_on: on,
            engine_state_s: clock,
            ..state
        }
    }

    fn replan(
        &mut self,
        previous_segment: Option<usize>,
        segment: usize,
        t: f64,
        state: VehicleState,
        out: &mut dyn Write,
    ) -> std::io::Result<()> {
        let soc_target = *self.soc_target.get_or_insert(state.soc);
        let count = 160.min(self.targets.remaining(segment)).max(1);
        self.recon
            .segments_ahead(self.segment_length_m, count, &mut self.horizon);
        let (max_mps, coast) =
            self.targets
                .ahead(segment, count, &mut self.ahead, &mut self.dwell_ahead);
        let obs = Observation {
            state,
            segment,
            position_m: segment as f64 * self.segment_length_m,
            segment_length_m: self.segment_length_m,
            horizon: &self.horizon,
            targets_mps: &self.ahead,
            dwell_s: &self.dwell_ahead,
            max_speed_mps: max_mps,
            coast,
            soc_target,
        };
        let known = self.recon.known_ahead_m();
        let stalled = known < self.segment_length_m - 1e-6;
        if let Some(r) = &mut self.recorder {
            let target = self.targets.node(segment).unwrap_or(state.speed_mps);
            r.segment(
                t,
                segment,
                &self.horizon,
                &self.previous_horizon,
                previous_segment,
                NodeTarget {
                    speed_mps: target,
                    dwell_s: self.targets.dwell_at_node(segment),
                },
            );
            if stalled {
                r.log(
                    t,
                    Level::Warning,
                    format!("segment {segment}: horizon stalled ({known:.0} m known ahead); rule-based fallback"),
                )
                ;
            }
        }
        let (d, name) = if stalled {
            self.stats.fallback_segments += 1;
            (self.fallback.decide(&obs), "rule-based")
        } else {
            (self.abc.decide(&obs), "abc")
        };
        self.stats.replans += 1;
        self.stats.deadline_misses += d.deadline_missed as u64;
        let first = hev_model::Segment {
            length_m: self.segment_length_m,
            grade: self.horizon.first().copied().flatten().unwrap_or(0.0),
            target_speed_mps: self.ahead.first().copied().unwrap_or(state.speed_mps),
            max_speed_mps: max_mps.max(self.ahead.first().copied().unwrap_or(0.0)),
            coast,
            dwell_s: self.dwell_ahead.first().copied().unwrap_or(0.0),
        };
        let next = self.vehicle.step(&state, d.demand, &first).next;
        self.engine = Some((segment + 1, next.engine_on, next.engine_state_s));
        let cmd = Command {
            segment,
            t,
            demand: d.demand,
            controller: name,
            solve_time_ms: d.solve_time_s * 1e3,
            deadline_ms: d.deadline_s * 1e3,
            deadline_missed: d.deadline_missed,
            known_ahead_m: known,
        };
        writeln!(out, "{}", serde_json::to_string(&cmd).unwrap_or_default())?;
        out.flush()?;
        if let Some(r) = &mut self.recorder {
            r.command(t, &cmd);
            if d.deadline_missed {
                r.log(
                    t,
                    Level::Warning,
                    format!(
                        "segment {segment}: replan took {:.1} ms, deadline {:.1} ms; previous plan applied",
                        cmd.solve_time_ms, cmd.deadline_ms
                    ),
                )
                ;
            }
        }
        std::mem::swap(&mut self.previous_horizon, &mut self.horizon);
        Ok(())
    }
}
