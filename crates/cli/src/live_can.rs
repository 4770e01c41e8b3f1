//! `hevmpc run --can-in`: candump -L log lines in — ADASIS v2 frames on their identifiers, the
//! vehicle state in the messages a DBC describes — and each command out as CAN frames of the same
//! DBC, as candump -L lines (so `candump -L can0 | hevmpc run --can-in - --can-out - | canplayer`
//! works on a board). Lines and frames that are not what they should be are counted, warned
//! about and skipped, like bad JSON lines.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use canbus::{format_line, Database, Frame, StateAssembler, VehicleBus};
use ems::supervisor::Command;
use serde::Serialize;

/// Counters of the CAN input.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct CanStats {
    /// ADASIS v2 frames (also counted in `frames`).
    pub adasis_frames: u64,
    /// Frames of the state messages.
    pub state_frames: u64,
    /// States completed and handed to the loop.
    pub states: u64,
    /// A position arrived before speed, SoC and gear had each been seen once.
    pub incomplete_states: u64,
    /// Frames of the command messages (the loop's own, e.g. in a replayed log): ignored.
    pub command_frames_in: u64,
    /// Frames on other identifiers, remote requests and error frames: ignored.
    pub other_frames: u64,
    /// Commands that could not be encoded into the DBC's messages.
    pub unsendable_commands: u64,
}

/// A stream written to `FILE.partial` and renamed to FILE when the run ends, so a run that dies
/// leaves what it wrote under a name that says so.
pub struct PartialFile {
    w: BufWriter<File>,
    partial: PathBuf,
    path: PathBuf,
}

impl PartialFile {
    pub fn create(path: &Path) -> anyhow::Result<PartialFile> {
        let partial = recording::live::partial_path(path);
        let f = File::create(&partial)
            .with_context(|| format!("{}: cannot create", partial.display()))?;
        Ok(PartialFile {
            w: BufWriter::new(f),
            partial,
            path: path.to_path_buf(),
        })
    }

    pub fn finish(mut self) -> anyhow::Result<PathBuf> {
        self.w.flush()?;
        std::fs::rename(&self.partial, &self.path).with_context(|| {
            format!(
                "cannot rename {} to {}",
                self.partial.display(),
                self.path.display()
            )
        })?;
        Ok(self.path)
    }
}

/// Where an output stream goes: stdout, a file (through [`PartialFile`]) or nowhere.
pub enum Sink {
    Stdout(std::io::Stdout),
    File(PartialFile),
    Null,
}

impl Sink {
    /// `-` is stdout, anything else a file.
    pub fn open(spec: &str) -> anyhow::Result<Sink> {
        Ok(if spec == "-" {
            Sink::Stdout(std::io::stdout())
        } else {
            Sink::File(PartialFile::create(Path::new(spec))?)
        })
    }

    /// Flushes, and puts a file in place; returns its path.
    pub fn finish(self) -> anyhow::Result<Option<PathBuf>> {
        match self {
            Sink::Stdout(mut s) => {
                s.flush()?;
                Ok(None)
            }
            Sink::File(f) => f.finish().map(Some),
            Sink::Null => Ok(None),
        }
    }
}

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Sink::Stdout(s) => s.write(buf),
            Sink::File(f) => f.w.write(buf),
            Sink::Null => Ok(buf.len()),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sink::Stdout(s) => s.flush(),
            Sink::File(f) => f.w.flush(),
            Sink::Null => Ok(()),
        }
    }
}

/// `--adasis-id` values: 0x-hex or decimal; above 0x7FF a 29-bit identifier.
pub fn parse_ids(specs: &[String]) -> anyhow::Result<Vec<(u32, bool)>> {
    if specs.is_empty() {
        return Ok(vec![(canbus::DEFAULT_ADASIS_ID, false)]);
    }
    specs
        .iter()
        .map(|s| {
            let t = s.trim();
            let v = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
                Some(h) => u32::from_str_radix(h, 16),
                None => t.parse(),
            }
            .ok()
            .filter(|&v| v <= canbus::frame::MAX_EXTENDED_ID)
            .with_context(|| {
                format!(
                    "--adasis-id {s}: not a CAN identifier (0x-hex or decimal, at most 0x1FFFFFFF)"
                )
            })?;
            Ok((v, v > canbus::frame::MAX_STANDARD_ID))
        })
        .collect()
}

/// The DBC of `--dbc`, or the shipped one.
pub fn database(path: Option<&Path>) -> anyhow::Result<Database> {
    Ok(match path {
        Some(p) => Database::open(p)?,
        None => Database::parse(canbus::SHIPPED_DBC, canbus::SHIPPED_DBC_PATH)?,
    })
}

/// The CAN side of the loop: where ADASIS frames are, how states are assembled, where commands go.
pub struct CanBridge {
    adasis_ids: Vec<(u32, bool)>,
    pub assembler: StateAssembler,
    out: Option<Sink>,
    out_iface: Option<String>,
    /// Where command frames go besides the log lines (a SocketCAN interface).
    frame_tx: Option<FrameTx>,
    pub stats: CanStats,
}

/// Sends one frame on a bus.
pub type FrameTx = Box<dyn FnMut(&Frame) -> std::io::Result<()> + Send>;

impl CanBridge {
    pub fn new(
        db: &Database,
        adasis_ids: Vec<(u32, bool)>,
        out: Option<Sink>,
        out_iface: Option<String>,
    ) -> anyhow::Result<CanBridge> {
        let bus = VehicleBus::from_dbc(db)?;
        for &(id, ext) in &adasis_ids {
            if bus.is_state(id, ext) || bus.is_command(id, ext) {
                bail!("--adasis-id {id:#x} is also a message of {}", db.source);
            }
        }
        Ok(CanBridge {
            adasis_ids,
            assembler: StateAssembler::new(bus),
            out,
            out_iface,
            frame_tx: None,
            stats: CanStats::default(),
        })
    }

    /// Also sends every command frame through `tx`.
    #[cfg_attr(not(feature = "socketcan"), allow(dead_code))]
    pub fn send_frames_to(&mut self, tx: FrameTx) {
        self.frame_tx = Some(tx);
    }

    pub fn is_adasis(&self, f: &Frame) -> bool {
        self.adasis_ids.contains(&(f.id, f.extended))
    }

    /// Sends a command as candump lines (when there is a CAN output); a command the DBC cannot
    /// carry is counted and returned as a warning, never an error.
    pub fn send(&mut self, t_s: f64, iface: &str, c: &Command) -> std::io::Result<Option<String>> {
        if self.out.is_none() && self.frame_tx.is_none() {
            return Ok(None);
        }
        match self.assembler.bus().command_frames(c) {
            Ok(frames) => {
                if let Some(tx) = self.frame_tx.as_mut() {
                    for f in &frames {
                        tx(f)?;
                    }
                }
                if let Some(out) = self.out.as_mut() {
                    let iface = self.out_iface.as_deref().unwrap_or(iface);
                    for f in &frames {
                        writeln!(out, "{}", format_line(t_s, iface, f))?;
                    }
                    out.flush()?;
                }
                Ok(None)
            }
            Err(e) => {
                self.stats.unsendable_commands += 1;
                Ok(Some(format!(
                    "segment {}: command not sent on CAN: {e}",
                    c.segment
                )))
            }
        }
    }

    /// Ends the output (a file is renamed into place); returns its path.
    pub fn finish(self) -> anyhow::Result<Option<PathBuf>> {
        match self.out {
            Some(s) => s.finish(),
            None => Ok(None),
        }
    }
}
