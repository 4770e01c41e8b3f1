//! Speed targets over distance (thesis §5.2, Table 7).
//!
//! The cruise profile, since Fig. 15 is not available, is defined as follows. The route is cut into
//! sections by grade: climb (grade > +1 %), descent (grade < −1 %), flat otherwise, merging equal
//! neighbours. Speed starts at v_entry. Over each section it changes with constant acceleration
//! (linear in time) from its value at the section start to the section's end value:
//! climb → v_min, descent → v_max, flat before the first climb or descent → v_entry (held),
//! any later flat → v_exit. With coasting allowed (`accOverride`), the vehicle model may exceed the
//! target on descents by free coasting, up to v_max.
//!
//! Recorded speeds (drive cycles) are the other kind: the trace itself is the target.

use serde::{Deserialize, Serialize};

use crate::error::RouteError;
use crate::route::Route;

/// The four Table 7 speeds, m/s, and the coasting flag.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CruiseParams {
    pub v_entry_mps: f64,
    pub v_exit_mps: f64,
    pub v_min_mps: f64,
    pub v_max_mps: f64,
    /// Free coasting on descents (thesis `accOverride`).
    pub coast: bool,
}

impl CruiseParams {
    /// From km/h, as users and the thesis give them.
    pub fn from_kmh(v_entry: f64, v_exit: f64, v_min: f64, v_max: f64) -> Result<Self, RouteError> {
        let p = CruiseParams {
            v_entry_mps: v_entry / 3.6,
            v_exit_mps: v_exit / 3.6,
            v_min_mps: v_min / 3.6,
            v_max_mps: v_max / 3.6,
            coast: true,
        };
        p.validate()?;
        Ok(p)
    }

    /// The thesis' best combination: v_entry 70, v_max 90, v_min 50, v_exit 70 km/h.
    pub fn thesis_default() -> Self {
        Self::from_kmh(70.0, 70.0, 50.0, 90.0).expect("valid constants")
    }

    pub fn validate(&self) -> Result<(), RouteError> {
        for (name, v) in [
            ("v_entry", self.v_entry_mps),
            ("v_exit", self.v_exit_mps),
            ("v_min", self.v_min_mps),
            ("v_max", self.v_max_mps),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 70.0) {
                return Err(RouteError::param(
                    name,
                    format!("{:.1} km/h", v * 3.6),
                    "must be in (0, 252] km/h",
                ));
            }
        }
        if self.v_min_mps > self.v_max_mps {
            return Err(RouteError::param(
                "v_min",
                format!("{:.1} km/h", self.v_min_mps * 3.6),
                "must not exceed v_max",
            ));
        }
        Ok(())
    }
}

/// Speed targets at every node of a route, plus the coasting cap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedPlan {
    /// Target speed at each node, m/s.
    pub target_mps: Vec<f64>,
    /// Highest speed coasting may reach, m/s.
    pub max_mps: f64,
    /// Free coasting allowed.
    pub coast: bool,
    /// Standstill at the end of each segment, s (one per segment; stops of a drive cycle).
    #[serde(default)]
    pub dwell_s: Vec<f64>,
}

/// Grade above which a segment counts as a climb (below minus it, a descent).
pub const SECTION_GRADE_THRESHOLD: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Flat,
    Climb,
    Descent,
}

fn kind(g: f64) -> Kind {
    if g > SECTION_GRADE_THRESHOLD {
        Kind::Climb
    } else if g < -SECTION_GRADE_THRESHOLD {
        Kind::Descent
    } else {
        Kind::Flat
    }
}

impl SpeedPlan {
    /// The cruise-control-like profile described in the module docs.
    pub fn cruise(route: &Route, p: &CruiseParams) -> Result<SpeedPlan, RouteError> {
        p.validate()?;
        let n = route.segment_count();
        let l = route.segment_length_m;
        let mut target = vec![p.v_entry_mps; n + 1];
        let mut seen_hill = false;
        let mut i = 0;
        let mut v_start = p.v_entry_mps;
        while i < n {
            let k = kind(route.grade[i]);
            let mut j = i;
            while j < n && kind(route.grade[j]) == k {
                j += 1;
            }
            let v_end = match k {
                Kind::Climb => p.v_min_mps,
                Kind::Descent => p.v_max_mps,
                Kind::Flat if seen_hill => p.v_exit_mps,
                Kind::Flat => p.v_entry_mps,
            };
            seen_hill |= k != Kind::Flat;
            let len = (j - i) as f64 * l;
            for (m, t) in target.iter_mut().enumerate().take(j + 1).skip(i + 1) {
                let x = (m - i) as f64 * l;
                *t = (v_start * v_start + (v_end * v_end - v_start * v_start) * x / len).sqrt();
            }
            v_start = v_end;
            i = j;
        }
        Ok(SpeedPlan {
            target_mps: target,
            max_mps: p.v_max_mps,
            coast: p.coast,
            dwell_s: vec![0.0; n],
        })
    }

    /// The route's recorded speed trace as target (drive cycles), with the route's stops. Speeds
    /// below 0.5 m/s are raised to 0.5 m/s (the distance-indexed model moves while it drives),
    /// except at a stop, where the target is 0 and the car stands for the stop's dwell.
    pub fn recorded(route: &Route) -> Result<SpeedPlan, RouteError> {
        let v = route
            .recorded_speed_mps
            .as_ref()
            .ok_or_else(|| RouteError::input(&route.source, "route has no recorded speed"))?;
        let n = route.segment_count();
        let dwell = route.dwell_s.clone().unwrap_or_else(|| vec![0.0; n]);
        let target: Vec<f64> = v
            .iter()
            .enumerate()
            .map(|(i, &s)| {
                let stop = i > 0 && dwell.get(i - 1).is_some_and(|&d| d > 0.0);
                if stop {
                    0.0
                } else {
                    s.max(0.5)
                }
            })
            .collect();
        let max = target.iter().cloned().fold(0.0, f64::max);
        Ok(SpeedPlan {
            target_mps: target,
            max_mps: max,
            coast: false,
            dwell_s: dwell,
        })
    }

    /// Dwell at the end of segment `i`, s (0 where the plan has none).
    pub fn dwell_after(&self, i: usize) -> f64 {
        self.dwell_s.get(i).copied().unwrap_or(0.0)
    }

    /// Time at every node following the targets (constant acceleration per segment, stops
    /// included: node i+1's time includes the dwell at its end), s.
    pub fn node_times_s(&self, segment_length_m: f64) -> Vec<f64> {
        let mut t = vec![0.0];
        for (i, w) in self.target_mps.windows(2).enumerate() {
            let v = (w[0] + w[1]).max(2.0 * 0.5);
            t.push(t[t.len() - 1] + 2.0 * segment_length_m / v + self.dwell_after(i));
        }
        t
    }
}
