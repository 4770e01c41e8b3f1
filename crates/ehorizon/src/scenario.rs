//! The thesis' four terrain scenarios (§5.1, Fig. 15): four equal sections of constant grade.

use serde::{Deserialize, Serialize};

use crate::error::RouteError;
use crate::route::Route;

/// Which scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// Flat, climb, descent, flat.
    Hill,
    /// Flat, descent, climb, flat.
    Valley,
    /// Flat, climb, flat, flat.
    Ascent,
    /// Flat, descent, flat, flat.
    Descent,
}

impl Scenario {
    pub const ALL: [Scenario; 4] = [
        Scenario::Hill,
        Scenario::Valley,
        Scenario::Ascent,
        Scenario::Descent,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::Hill => "hill",
            Scenario::Valley => "valley",
            Scenario::Ascent => "ascent",
            Scenario::Descent => "descent",
        }
    }

    pub fn parse(s: &str) -> Option<Scenario> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// Grade sign of each of the four sections.
    fn signs(self) -> [f64; 4] {
        match self {
            Scenario::Hill => [0.0, 1.0, -1.0, 0.0],
            Scenario::Valley => [0.0, -1.0, 1.0, 0.0],
            Scenario::Ascent => [0.0, 1.0, 0.0, 0.0],
            Scenario::Descent => [0.0, -1.0, 0.0, 0.0],
        }
    }

    /// The route for these parameters.
    pub fn route(self, p: &ScenarioParams) -> Result<Route, RouteError> {
        if !(p.grade.is_finite() && p.grade >= 0.0 && p.grade <= 0.3) {
            return Err(RouteError::param(
                "grade",
                p.grade,
                "must be in [0, 0.3] (rise/run)",
            ));
        }
        let sections: Vec<(f64, f64)> = self
            .signs()
            .iter()
            .map(|s| (p.section_length_m, s * p.grade))
            .collect();
        // Start high enough that a descent never goes below sea level (cosmetic only).
        let alt0 = if matches!(self, Scenario::Descent | Scenario::Valley) {
            p.section_length_m * p.grade
        } else {
            0.0
        };
        Route::from_sections(
            self.name(),
            &format!("scenario:{}", self.name()),
            &sections,
            alt0,
            p.segment_length_m,
        )
    }
}

/// Scenario parameters (thesis: 2 km sections, 8 % grade, 25 m segments; hevmpc default 50 m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScenarioParams {
    pub section_length_m: f64,
    /// Grade of climbs and descents, rise/run.
    pub grade: f64,
    pub segment_length_m: f64,
}

impl Default for ScenarioParams {
    fn default() -> Self {
        ScenarioParams {
            section_length_m: 2000.0,
            grade: 0.08,
            segment_length_m: 50.0,
        }
    }
}
