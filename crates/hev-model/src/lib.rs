//! Black-box model of a P2 parallel hybrid (engine and motor on the gearbox input), after §4 and
//! §5.3 of the reference thesis: parameters (TOML), component maps (CSV) and the segment step
//! `(state, motor demand, segment) → (next state, fuel, diagnostics)`.
//!
//! Physics only: no I/O or allocation inside [`Vehicle::step`]. SI units throughout (m, s, N, W,
//! rad/s, J, g of fuel); rpm and km/h only in files, see [`units`].

pub mod battery;
pub mod dynamics;
pub mod error;
#[cfg(feature = "mapgen")]
pub mod mapgen;
pub mod maps;
pub mod operating_points;
pub mod params;
pub mod shipped;
pub mod step;
pub mod step_types;
pub mod table;
pub mod units;
pub mod vehicle;

pub use error::ModelError;
pub use params::VehicleFile;
pub use step::{ClockRestep, PreparedSegment, ServedRun, SocGates, SplitAcrossSoc, SplitOverSoc};
pub use step_types::{
    Clipped, Clutch, Diagnostics, Mode, Segment, ShiftInhibit, StepOutput, VehicleState,
};
pub use vehicle::Vehicle;
