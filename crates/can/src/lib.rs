//! CAN for hevmpc, knowing nothing of cars or horizons: frames, can-utils' candump log lines
//! (`candump -L`, what `canplayer` sends), and signals decoded and encoded with a DBC file.

pub mod bus_log;
pub mod candump;
pub mod dbc;
pub mod frame;
pub mod vehicle;

pub use candump::{format_line, parse_line, LogLine};
pub use dbc::{Database, DbcError, MessageDef, SignalDef};
pub use frame::Frame;
pub use vehicle::{StateAssembler, StateFrame, VehicleBus};

/// hevmpc's own DBC (`data/can/hevmpc.dbc`): the vehicle state and the command, as
/// `hevmpc run --dbc` uses it by default.
pub const SHIPPED_DBC: &str = include_str!("../../../data/can/hevmpc.dbc");
/// Where [`SHIPPED_DBC`] lives under the data folder.
pub const SHIPPED_DBC_PATH: &str = "can/hevmpc.dbc";
/// Default CAN identifier of the ADASIS v2 frames.
pub const DEFAULT_ADASIS_ID: u32 = 0x3A0;
