//! hevmpc's MCAP formats, for any Rust program that reads or writes hevmpc routes and traces.
//!
//! - [`route`]: a route recording (`hevmpc route`): route metadata, the road profile, the speed
//!   target and the eHorizon's ADASIS-v2-style frames per segment. Replayable by `hevmpc replay`.
//! - [`live`]: what `hevmpc run --record` writes: a route recording of a live drive plus the
//!   states received and the commands sent; it implements [`ems::supervisor::Observer`].
//! - [`trace`]: a replay trace (`hevmpc replay -o`): everything a controller saw and did, per
//!   segment, on JSON topics with log time = simulated time (Foxglove opens it as is).
//! - [`schemas`]: the JSON Schemas of every topic, embedded in the files; docs/recording.md
//!   describes them for readers in other languages.
//! - [`mcap_io`]: the bounded, validating MCAP reader and the writer they share.
//! - [`atomic`]: outputs written to a temporary file and renamed when complete.

pub mod atomic;
pub mod live;
pub mod mcap_io;
pub mod route;
pub mod schemas;
pub mod trace;

pub use live::LiveRecorder;
pub use route::RouteRecording;
