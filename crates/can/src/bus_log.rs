//! A drive's bus as a candump -L log: the ADASIS v2 frames as the provider sent them, the vehicle
//! state and the loop's commands as the DBC describes them, in time order (what `hevmpc replay
//! --can-log` writes, and what `hevmpc run --can-in` reads back).

use ems::supervisor::{Command, StateReport};

use crate::candump::format_line;
use crate::dbc::DbcError;
use crate::frame::Frame;
use crate::vehicle::VehicleBus;

/// The log, built line by line.
pub struct BusLog<'a> {
    bus: &'a VehicleBus,
    interface: String,
    text: String,
    lines: usize,
}

impl<'a> BusLog<'a> {
    pub fn new(bus: &'a VehicleBus, interface: &str) -> Self {
        BusLog {
            bus,
            interface: interface.to_string(),
            text: String::new(),
            lines: 0,
        }
    }

    fn push(&mut self, t_s: f64, f: &Frame) {
        self.text += &format_line(t_s, &self.interface, f);
        self.text.push('\n');
        self.lines += 1;
    }

    /// An ADASIS v2 frame on identifier `id`.
    pub fn adasis(&mut self, t_s: f64, id: (u32, bool), frame: [u8; 8]) {
        if let Some(f) = Frame::new(id.0, id.1, false, &frame) {
            self.push(t_s, &f);
        }
    }

    /// A vehicle state (its frames, the position's last).
    pub fn state(&mut self, t_s: f64, s: &StateReport) -> Result<(), DbcError> {
        for f in self.bus.state_frames(s)? {
            self.push(t_s, &f);
        }
        Ok(())
    }

    /// A command (the demand's frame and the status frames the DBC has).
    pub fn command(&mut self, t_s: f64, c: &Command) -> Result<(), DbcError> {
        for f in self.bus.command_frames(c)? {
            self.push(t_s, &f);
        }
        Ok(())
    }

    pub fn lines(&self) -> usize {
        self.lines
    }

    pub fn into_text(self) -> String {
        self.text
    }
}
