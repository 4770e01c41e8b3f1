//! Energy-management controllers and the closed loop that joins the vehicle model (`hev-model`),
//! the electronic horizon (`ehorizon`) and the optimisers (`abc-opt`).
//!
//! Every controller implements [`Controller`]: it observes the vehicle state and the horizon the
//! car has rebuilt from the message stream, and decides the motor demand for the next segment.

pub mod charge_reach;
pub mod closed_loop;
pub mod controller;
pub mod dp_controller;
pub mod dp_tube;
pub mod ecms;
pub mod engine_clock;
pub mod equivalence;
pub mod gear_modes;
pub mod hev_problem;
pub mod receding_abc;
pub mod receding_dp;
pub mod report;
pub mod rule_based;
pub mod spare_cores;
pub mod split_memo;
pub mod summary;
pub mod supervisor;
pub mod table11;
pub mod thesis_strategy;
pub mod trace;
pub mod validation;

pub use closed_loop::{
    initial_state, on_pool_worker, run_closed_loop, run_closed_loop_into, DiscardSegments,
    LoopConfig, LoopResult, MessageSource, ReplanSnapshot, SegmentSink, TraceRow,
};
pub use controller::{Controller, Decision, Observation};
pub use hev_problem::{DemandLattice, HevProblem, Preparation};
pub use summary::Summary;
