//! `hevmpc run`'s wire format: JSON lines (from stdin or UDP datagrams) in, JSON lines out,
//! around the live supervisor ([`ems::supervisor`]), which makes the decisions.
//!
//! - `{"t": 12.5, "frame": "8a0b…"}` — one ADASIS v2 8-byte CAN frame as 16 hex digits, with its
//!   timestamp in s;
//! - `{"t": 12.6, "state": {"position_m": 1050.0, "speed_mps": 19.4, "soc": 0.61, "gear": 5}}` —
//!   the vehicle state (SoC as a fraction); on each new segment the controller replans;
//! - `{"end": true}` — stop.
//!
//! For every new segment it writes one JSON line: `{"segment", "t", "demand", "controller",
//! "solve_time_ms", "deadline_ms", "deadline_missed", "known_ahead_m"}`. Bad lines, frames and
//! states are counted, warned about on stderr (and in the recording) and skipped; the loop goes
//! on. Warnings are printed at most in a burst of 100, then 10 a second
//! ([`crate::live_warnings`]); the counters and the recording hold every one. With a
//! [`LiveRecorder`] everything seen and done is also recorded for `hevmpc replay`.

use std::io::Write;
use std::time::Instant;

use canbus::candump::LineError;
use canbus::StateFrame;
use ehorizon::Message;
use ems::supervisor::{Level, Observer, StateReport, Supervisor};
use recording::LiveRecorder;
use serde::{Deserialize, Serialize};

use crate::live_can::{CanBridge, CanStats};
use crate::live_warnings::WarningLimit;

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

/// Counters of the input protocol.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct LineStats {
    pub lines: u64,
    pub frames: u64,
    /// Lines skipped: not UTF-8, longer than [`MAX_LINE_BYTES`], not JSON of the input format.
    pub bad_lines: u64,
    pub bad_frames: u64,
    /// Warnings the rate limit kept off stderr ([`crate::live_warnings`]; each still recorded,
    /// and what it was about counted above).
    pub warnings_not_printed: u64,
}

/// Counters of a live run: the protocol's and the supervisor's (bad states, replans, fallback
/// segments, deadline misses).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LiveStats {
    #[serde(flatten)]
    pub lines: LineStats,
    #[serde(flatten)]
    pub decisions: ems::supervisor::SupervisorStats,
    /// With `--can-in`: the CAN input's counters.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub can: Option<CanStats>,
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

/// The supervisor with its input protocol, its counters and its recorder.
pub struct Live {
    supervisor: Supervisor,
    recorder: Option<LiveRecorder>,
    stats: LineStats,
    warnings: WarningLimit,
}

impl Live {
    pub fn new(supervisor: Supervisor) -> Self {
        Live {
            supervisor,
            recorder: None,
            stats: LineStats::default(),
            warnings: WarningLimit::default(),
        }
    }

    /// Records everything from now on.
    pub fn with_recorder(mut self, recorder: LiveRecorder) -> Self {
        self.recorder = Some(recorder);
        self
    }

    /// Ends the run: closes the recording, if any (its path and segment count).
    pub fn finish(self) -> anyhow::Result<Option<(std::path::PathBuf, usize)>> {
        let (end, end_dwell) = self.supervisor.end_node();
        self.recorder.map(|r| r.finish(end, end_dwell)).transpose()
    }

    /// A warning: recorded, and printed unless the rate limit holds it back (then counted). The
    /// recording keeps every one, so that what it holds does not depend on the machine's speed.
    fn warn(&mut self, t: f64, message: String) {
        match self.warnings.admit(Instant::now()) {
            Some(0) => eprintln!("warning: {message}"),
            Some(held) => {
                eprintln!("warning: {message} ({held} warnings before this one not printed)")
            }
            None => self.stats.warnings_not_printed += 1,
        }
        self.recorder.log(t, Level::Warning, message);
    }

    /// Everything counted so far (with the CAN input's counters, if it is the input).
    pub fn stats(&self, can: Option<&CanBridge>) -> LiveStats {
        LiveStats {
            lines: self.stats,
            decisions: self.supervisor.stats(),
            can: can.map(|c| c.stats),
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
                    self.supervisor.frame(t, &m, &mut self.recorder);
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
            let report = StateReport {
                position_m: s.position_m,
                speed_mps: s.speed_mps,
                soc: s.soc,
                gear: s.gear,
                engine_on: s.engine_on,
            };
            self.apply_state(t, &report, out, None)?;
        }
        Ok(true)
    }

    /// A state: the supervisor decides; a command goes out as a JSON line and, with a CAN
    /// bridge, as CAN frames on `iface`.
    fn apply_state(
        &mut self,
        t: f64,
        report: &StateReport,
        out: &mut dyn Write,
        can: Option<(&mut CanBridge, &str)>,
    ) -> std::io::Result<()> {
        match self.supervisor.state(t, report, &mut self.recorder) {
            Err(why) => {
                let msg = format!("line {}: state {why}; skipped", self.stats.lines);
                self.warn(t, msg);
            }
            Ok(Some(cmd)) => {
                writeln!(out, "{}", serde_json::to_string(&cmd).unwrap_or_default())?;
                out.flush()?;
                if let Some((bridge, iface)) = can {
                    if let Some(w) = bridge.send(t, iface, &cmd)? {
                        self.warn(t, w);
                    }
                }
            }
            Ok(None) => {}
        }
        Ok(())
    }

    /// Handles one candump -L line: an ADASIS v2 frame, a part of the vehicle state (a complete
    /// state is decided on), or something to count and skip. Never ends the run.
    pub fn can_line(
        &mut self,
        text: &str,
        out: &mut dyn Write,
        bridge: &mut CanBridge,
    ) -> std::io::Result<()> {
        let text = text.trim();
        if text.is_empty() {
            return Ok(());
        }
        self.stats.lines += 1;
        let line = match canbus::parse_line(text) {
            Ok(l) => l,
            Err(LineError::Remote | LineError::ErrorFrame) => {
                bridge.stats.other_frames += 1;
                return Ok(());
            }
            Err(e) => {
                self.stats.bad_lines += 1;
                let msg = format!("line {}: {e}: {}; skipped", self.stats.lines, quote(text));
                self.warn(0.0, msg);
                return Ok(());
            }
        };
        let (t, f) = (line.t_s, line.frame);
        if bridge.is_adasis(&f) {
            self.stats.frames += 1;
            bridge.stats.adasis_frames += 1;
            match f
                .data8()
                .ok_or("is not 8 bytes")
                .and_then(|d| Message::decode(d).map_err(|_| "is not a known ADASIS v2 frame"))
            {
                Ok(m) => self.supervisor.frame(t, &m, &mut self.recorder),
                Err(why) => {
                    self.stats.bad_frames += 1;
                    let msg = format!("line {}: ADASIS frame {why}; skipped", self.stats.lines);
                    self.warn(t, msg);
                }
            }
            return Ok(());
        }
        match bridge.assembler.frame(&f) {
            StateFrame::NotState => {
                if bridge.assembler.bus().is_command(f.id, f.extended) {
                    bridge.stats.command_frames_in += 1;
                } else {
                    bridge.stats.other_frames += 1;
                }
            }
            StateFrame::Part => bridge.stats.state_frames += 1,
            StateFrame::State(report) => {
                bridge.stats.state_frames += 1;
                bridge.stats.states += 1;
                self.apply_state(t, &report, out, Some((bridge, &line.interface)))?;
            }
            StateFrame::Incomplete(missing) => {
                bridge.stats.state_frames += 1;
                bridge.stats.incomplete_states += 1;
                let msg = format!(
                    "line {}: a position before any {missing}: no state yet; skipped",
                    self.stats.lines
                );
                self.warn(t, msg);
            }
            StateFrame::Bad(why) => {
                self.stats.bad_frames += 1;
                let msg = format!("line {}: state frame {why}; skipped", self.stats.lines);
                self.warn(t, msg);
            }
        }
        Ok(())
    }
}
