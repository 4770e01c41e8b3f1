//! Routes and the electronic horizon: distance-indexed road profiles, speed profiles, and the
//! ADASIS-v2-style message stream a car receives (provider) and rebuilds into the slope ahead
//! (reconstructor). Knows nothing of vehicles or optimisers. SI units: m, m/s, grade as rise/run.

pub mod adasis;
pub mod error;
pub mod import;
pub mod provider;
pub mod reconstructor;
pub mod route;
pub mod scenario;
pub mod speed;

pub use adasis::Message;
pub use error::RouteError;
pub use provider::{Provider, ProviderConfig};
pub use reconstructor::{Reconstructor, ReconstructorConfig};
pub use route::{LatLon, Route};
pub use scenario::{Scenario, ScenarioParams};
pub use speed::{CruiseParams, SpeedPlan};
