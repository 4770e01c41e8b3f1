//! A route: a distance-indexed road profile resampled to equal segments.

use serde::{Deserialize, Serialize};

use crate::error::RouteError;

/// WGS-84 coordinates, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatLon {
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// A road profile over equal segments. Nodes are the segment boundaries: node i is at i·L.
///
/// Its per-segment and per-node vectors always have the lengths they must (n and n + 1): a route
/// is built only by its validated constructors and read through accessors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Route {
    pub(crate) name: String,
    /// Where the route came from (scenario name or file path), for metadata.
    pub(crate) source: String,
    /// Segment length L, m.
    pub(crate) segment_length_m: f64,
    /// Mean grade of each segment, rise/run (altitude difference / L).
    pub(crate) grade: Vec<f64>,
    /// Altitude at each node, m (one more than segments).
    pub(crate) altitude_m: Vec<f64>,
    /// Coordinates at each node, where known.
    pub(crate) coordinates: Option<Vec<LatLon>>,
    /// Recorded speed at each node, m/s (drive cycles), where known.
    pub(crate) recorded_speed_mps: Option<Vec<f64>>,
    /// Standstill at the end of each segment, s (the stops of a drive cycle), where known.
    #[serde(default)]
    pub(crate) dwell_s: Option<Vec<f64>>,
}

/// Read access; a route changes only through its constructors, so its vectors stay consistent.
impl Route {
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Where the route came from (scenario name or file path), for metadata.
    pub fn source(&self) -> &str {
        &self.source
    }
    /// Segment length L, m.
    pub fn segment_length_m(&self) -> f64 {
        self.segment_length_m
    }
    /// Mean grade of each segment, rise/run (altitude difference / L); one per segment.
    pub fn grade(&self) -> &[f64] {
        &self.grade
    }
    /// Altitude at each node, m (one more than segments).
    pub fn altitude_m(&self) -> &[f64] {
        &self.altitude_m
    }
    /// Coordinates at each node, where known.
    pub fn coordinates(&self) -> Option<&[LatLon]> {
        self.coordinates.as_deref()
    }
    /// Recorded speed at each node, m/s (drive cycles), where known.
    pub fn recorded_speed_mps(&self) -> Option<&[f64]> {
        self.recorded_speed_mps.as_deref()
    }
    /// Standstill at the end of each segment, s (the stops of a drive cycle), where known.
    pub fn dwell_s(&self) -> Option<&[f64]> {
        self.dwell_s.as_deref()
    }

    /// A route from its per-segment grades and per-node altitudes as stored (a route recording):
    /// checked for lengths (n grades, n + 1 altitudes and coordinates, n dwells), finite values,
    /// grades within ±[`MAX_GRADE`] and at most [`MAX_SEGMENTS`] segments.
    #[allow(clippy::too_many_arguments)]
    pub fn from_nodes(
        name: &str,
        source: &str,
        segment_length_m: f64,
        grade: Vec<f64>,
        altitude_m: Vec<f64>,
        coordinates: Option<Vec<LatLon>>,
        dwell_s: Option<Vec<f64>>,
    ) -> Result<Route, RouteError> {
        check_segment_length(segment_length_m)?;
        let n = grade.len();
        if n == 0 || n > MAX_SEGMENTS {
            return Err(RouteError::input(
                source,
                format!("{n} segments; a route has 1 to {MAX_SEGMENTS}"),
            ));
        }
        if altitude_m.len() != n + 1 {
            return Err(RouteError::input(
                source,
                format!(
                    "{} altitudes for {n} segments (needs {})",
                    altitude_m.len(),
                    n + 1
                ),
            ));
        }
        if let Some((i, g)) = grade
            .iter()
            .enumerate()
            .find(|(_, g)| !(g.is_finite() && g.abs() <= MAX_GRADE))
        {
            return Err(RouteError::input(
                source,
                format!("grade of segment {i} = {g} is not within ±{MAX_GRADE}"),
            ));
        }
        if let Some((i, a)) = altitude_m.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(RouteError::input(
                source,
                format!("altitude of node {i} is not finite ({a})"),
            ));
        }
        if let Some(c) = &coordinates {
            if c.len() != n + 1 {
                return Err(RouteError::input(
                    source,
                    format!("{} coordinates for {n} segments (needs {})", c.len(), n + 1),
                ));
            }
        }
        let route = Route {
            name: name.to_string(),
            source: source.to_string(),
            segment_length_m,
            grade,
            altitude_m,
            coordinates,
            recorded_speed_mps: None,
            dwell_s: None,
        };
        match dwell_s {
            Some(d) => route.with_dwell(d),
            None => Ok(route),
        }
    }

    /// The same route with a standstill at the end of each segment, s (one per segment, finite,
    /// 0 to 86 400).
    pub fn with_dwell(mut self, dwell_s: Vec<f64>) -> Result<Route, RouteError> {
        let n = self.segment_count();
        if dwell_s.len() != n {
            return Err(RouteError::input(
                &self.source,
                format!("{} dwell times for {n} segments", dwell_s.len()),
            ));
        }
        if let Some((i, d)) = dwell_s
            .iter()
            .enumerate()
            .find(|(_, d)| !(d.is_finite() && (0.0..=86_400.0).contains(*d)))
        {
            return Err(RouteError::input(
                &self.source,
                format!("dwell at the end of segment {i} = {d} s is not within [0, 86400]"),
            ));
        }
        self.dwell_s = Some(dwell_s);
        Ok(self)
    }
}

/// Linear interpolation in a sorted table (clamped).
pub(crate) fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    let n = xs.len();
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    let i = xs.partition_point(|&p| p <= x) - 1;
    let f = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + f * (ys[i + 1] - ys[i])
}

/// Steepest mean grade of a segment, rise/run (the model's limit).
pub const MAX_GRADE: f64 = 0.5;

/// Most segments a route may have: 10 000 km at 50 m. Checked before anything is allocated, so
/// a hostile length (a cycle with a 10¹² s gap, a section of 10¹² m) is an error, not an abort.
pub const MAX_SEGMENTS: usize = 200_000;

pub(crate) fn check_segment_length(l: f64) -> Result<(), RouteError> {
    if !(l.is_finite() && (1.0..=1000.0).contains(&l)) {
        return Err(RouteError::param(
            "segment_length_m",
            l,
            "must be between 1 and 1000 m",
        ));
    }
    Ok(())
}

impl Route {
    /// Resamples a piecewise-linear altitude profile (distances strictly increasing from 0) to
    /// segments of `segment_length_m`. The route covers round(total/L) whole segments (a shorter
    /// remainder is dropped, a longer one extended at the last altitude); each segment's grade is
    /// its exact mean grade. Optional per-point coordinates and speeds are interpolated to nodes.
    pub fn from_altitude_profile(
        name: &str,
        source: &str,
        distance_m: &[f64],
        altitude_m: &[f64],
        segment_length_m: f64,
        coordinates: Option<&[LatLon]>,
        speed_mps: Option<&[f64]>,
    ) -> Result<Route, RouteError> {
        check_segment_length(segment_length_m)?;
        if distance_m.len() < 2 || distance_m.len() != altitude_m.len() {
            return Err(RouteError::input(
                source,
                "a route needs at least two points with distance and altitude",
            ));
        }
        for (i, w) in distance_m.windows(2).enumerate() {
            if w[1].is_nan() || w[1] <= w[0] {
                return Err(RouteError::input(
                    source,
                    format!(
                        "distance must increase: point {} at {} m after {} m",
                        i + 1,
                        w[1],
                        w[0]
                    ),
                ));
            }
        }
        if let Some((i, a)) = altitude_m.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(RouteError::input(
                source,
                format!("altitude of point {i} is not finite ({a})"),
            ));
        }
        let total = distance_m[distance_m.len() - 1] - distance_m[0];
        let segments = (total / segment_length_m).round();
        if segments > MAX_SEGMENTS as f64 || segments.is_nan() {
            return Err(RouteError::input(
                source,
                format!(
                    "route of {total:.0} m is {segments:.0} segments of {segment_length_m} m; at most {MAX_SEGMENTS} are supported"
                ),
            ));
        }
        let n = segments as usize;
        if n == 0 {
            return Err(RouteError::input(
                source,
                format!("route of {total} m is shorter than half a segment"),
            ));
        }
        let x0 = distance_m[0];
        let node_x: Vec<f64> = (0..=n).map(|i| x0 + i as f64 * segment_length_m).collect();
        let alt: Vec<f64> = node_x
            .iter()
            .map(|&x| interp(distance_m, altitude_m, x))
            .collect();
        let grade: Vec<f64> = alt
            .windows(2)
            .map(|w| (w[1] - w[0]) / segment_length_m)
            .collect();
        // The same bound every reader of a recording applies: a route is written only if it can
        // be replayed.
        if let Some((i, g)) = grade.iter().enumerate().find(|(_, g)| g.abs() > MAX_GRADE) {
            return Err(RouteError::input(
                source,
                format!(
                    "segment {i} ({:.0}–{:.0} m) has a grade of {:.1} % (altitude {:.1} → {:.1} m), beyond ±{:.0} %",
                    node_x[i] - x0,
                    node_x[i + 1] - x0,
                    g * 100.0,
                    alt[i],
                    alt[i + 1],
                    MAX_GRADE * 100.0
                ),
            ));
        }
        let coordinates = coordinates.map(|c| {
            let lat: Vec<f64> = c.iter().map(|p| p.lat_deg).collect();
            let lon: Vec<f64> = c.iter().map(|p| p.lon_deg).collect();
            node_x
                .iter()
                .map(|&x| LatLon {
                    lat_deg: interp(distance_m, &lat, x),
                    lon_deg: interp(distance_m, &lon, x),
                })
                .collect()
        });
        let recorded_speed_mps =
            speed_mps.map(|v| node_x.iter().map(|&x| interp(distance_m, v, x)).collect());
        Ok(Route {
            name: name.to_string(),
            source: source.to_string(),
            segment_length_m,
            grade,
            altitude_m: alt,
            coordinates,
            recorded_speed_mps,
            dwell_s: None,
        })
    }

    /// A route from sections of constant grade (lengths in m, grades rise/run), starting at `altitude0_m`.
    pub fn from_sections(
        name: &str,
        source: &str,
        sections: &[(f64, f64)],
        altitude0_m: f64,
        segment_length_m: f64,
    ) -> Result<Route, RouteError> {
        let mut d = vec![0.0];
        let mut a = vec![altitude0_m];
        for (i, &(len, g)) in sections.iter().enumerate() {
            if !(len.is_finite() && len > 0.0) {
                return Err(RouteError::param(
                    &format!("sections[{i}].length_m"),
                    len,
                    "must be positive",
                ));
            }
            if !(g.is_finite() && g.abs() <= 0.5) {
                return Err(RouteError::param(
                    &format!("sections[{i}].grade"),
                    g,
                    "must be within ±50 %",
                ));
            }
            d.push(d[d.len() - 1] + len);
            a.push(a[a.len() - 1] + g * len);
        }
        Self::from_altitude_profile(name, source, &d, &a, segment_length_m, None, None)
    }

    /// Number of segments.
    pub fn segment_count(&self) -> usize {
        self.grade.len()
    }

    /// Route length, m.
    pub fn length_m(&self) -> f64 {
        self.segment_count() as f64 * self.segment_length_m
    }

    /// Total standstill time of the route's stops, s.
    pub fn total_dwell_s(&self) -> f64 {
        self.dwell_s.as_ref().map_or(0.0, |d| d.iter().sum())
    }

    /// Number of stops (segments that end standing still).
    pub fn stop_count(&self) -> usize {
        self.dwell_s
            .as_ref()
            .map_or(0, |d| d.iter().filter(|&&t| t > 0.0).count())
    }

    /// Lowest and highest altitude, m.
    pub fn altitude_range_m(&self) -> (f64, f64) {
        self.altitude_m
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
                (lo.min(a), hi.max(a))
            })
    }

    /// The same road resampled to another segment length. Stops are kept at the node nearest to
    /// where they were (their dwell adds up where two fall on one node).
    pub fn resampled(&self, segment_length_m: f64) -> Result<Route, RouteError> {
        let xs: Vec<f64> = (0..self.altitude_m.len())
            .map(|i| i as f64 * self.segment_length_m)
            .collect();
        let mut r = Self::from_altitude_profile(
            &self.name,
            &self.source,
            &xs,
            &self.altitude_m,
            segment_length_m,
            self.coordinates.as_deref(),
            self.recorded_speed_mps.as_deref(),
        )?;
        if let Some(d) = &self.dwell_s {
            let n = r.segment_count();
            let mut out = vec![0.0; n];
            for (i, &t) in d.iter().enumerate().filter(|(_, &t)| t > 0.0) {
                let x = (i + 1) as f64 * self.segment_length_m;
                let node = ((x / segment_length_m).round() as usize).clamp(1, n);
                out[node - 1] += t;
                if let Some(v) = r.recorded_speed_mps.as_mut() {
                    v[node] = 0.0;
                }
            }
            r.dwell_s = Some(out);
        }
        Ok(r)
    }
}
