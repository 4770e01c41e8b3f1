//! Trajectory optimisers for sequential decision problems whose control lives on a lattice with a
//! slew limit: artificial bee colony (the thesis' algorithm and an improved parallel one),
//! exhaustive search and dynamic programming. Knows nothing of vehicles: the problem comes in
//! through the [`Problem`] trait.

pub mod abc;
pub mod dp;
pub mod exhaustive;
pub mod lagrangian;
pub mod lattice;
pub mod path;
pub mod problem;
pub mod report;
pub mod rng;
pub mod synthetic;
pub mod thesis_abc;

pub use abc::{Abc, AbcConfig};
pub use dp::{DpProblem, DpWorkspace, DynamicProgramming, GridStep, SharedSteps};
pub use exhaustive::exhaustive_search;
pub use lattice::Lattice;
pub use problem::{evaluate, Problem, Transition};
pub use report::{ConvergencePoint, Solution};
pub use thesis_abc::{ThesisAbc, ThesisAbcConfig};
