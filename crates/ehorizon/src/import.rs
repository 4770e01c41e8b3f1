//! Route importers: CSV by distance, 1 Hz drive cycles with grade, GPX tracks, and
//! [`route_from_file`], which tells them apart.

use std::path::Path;

use crate::error::RouteError;
use crate::route::{LatLon, Route};

/// Largest route file the importers read, bytes.
pub const MAX_INPUT_BYTES: u64 = 128 << 20;
/// Most data rows a CSV route or cycle may have (a 1 Hz cycle of 23 days).
pub const MAX_INPUT_ROWS: usize = 2_000_000;

fn read_text(path: &Path) -> Result<String, RouteError> {
    use std::io::Read;
    let file = path.display().to_string();
    let f = std::fs::File::open(path)
        .map_err(|e| RouteError::input(&file, format!("cannot read: {e}")))?;
    let meta = f
        .metadata()
        .map_err(|e| RouteError::input(&file, format!("cannot read: {e}")))?;
    if !meta.is_file() {
        return Err(RouteError::input(&file, "not a regular file"));
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(RouteError::input(
            &file,
            format!(
                "{} bytes, more than the {MAX_INPUT_BYTES} bytes a route file may have",
                meta.len()
            ),
        ));
    }
    let mut text = String::new();
    f.take(MAX_INPUT_BYTES)
        .read_to_string(&mut text)
        .map_err(|e| RouteError::input(&file, format!("cannot read: {e}")))?;
    // FASTSim's cycle files often start with a UTF-8 byte-order mark.
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// The kinds of route file the importers read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RouteFileKind {
    /// CSV by distance (a `distance_m` column).
    DistanceCsv,
    /// 1 Hz drive cycle (CSV in one of [`FASTSIM_LAYOUTS`], or with named columns).
    DriveCycle,
    /// GPX track.
    Gpx,
}

impl RouteFileKind {
    /// The kind of `path`, from its extension (`.gpx`, `.csv`) and, for CSV, its header: a
    /// `distance_m` column makes it a route by distance, anything else a drive cycle. `None` for
    /// other extensions.
    pub fn of(path: &Path) -> Result<Option<RouteFileKind>, RouteError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        Ok(match ext.as_deref() {
            Some("gpx") => Some(RouteFileKind::Gpx),
            Some("csv") => {
                let text = read_text(path)?;
                let header = text
                    .lines()
                    .find(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
                    .unwrap_or_default();
                let by_distance = header.split(',').any(|c| c.trim() == "distance_m");
                Some(if by_distance {
                    RouteFileKind::DistanceCsv
                } else {
                    RouteFileKind::DriveCycle
                })
            }
            _ => None,
        })
    }
}

/// A route from any file the importers read ([`RouteFileKind::of`] says which importer);
/// `columns` names a drive cycle's columns when it is not in a FASTSim layout.
pub fn route_from_file(
    path: &Path,
    segment_length_m: f64,
    columns: Option<&CycleColumns>,
) -> Result<Route, RouteError> {
    match RouteFileKind::of(path)? {
        Some(RouteFileKind::Gpx) => route_from_gpx(path, segment_length_m),
        Some(RouteFileKind::DistanceCsv) => route_from_distance_csv(path, segment_length_m),
        Some(RouteFileKind::DriveCycle) => match columns {
            Some(c) => route_from_drive_cycle_columns(path, segment_length_m, c),
            None => route_from_drive_cycle(path, segment_length_m),
        },
        None => Err(RouteError::input(
            &path.display().to_string(),
            "not a route file: expected .gpx or .csv (by distance or a drive cycle)",
        )),
    }
}

/// Column names and (file line, values) rows of a numeric CSV.
type NumericCsv = (Vec<String>, Vec<(usize, Vec<f64>)>);

/// Header and numeric rows of a CSV (comment lines start with `#`). `row` numbers are file lines.
fn numeric_csv(path: &Path, text: &str) -> Result<NumericCsv, RouteError> {
    numeric_columns(path, text, |h| Ok((0..h.len()).collect()))
}

/// Like [`numeric_csv`], but only the columns `pick` chooses from the header must be numbers;
/// rows hold their values in `pick`'s order.
fn numeric_columns(
    path: &Path,
    text: &str,
    pick: impl FnOnce(&[String]) -> Result<Vec<usize>, RouteError>,
) -> Result<NumericCsv, RouteError> {
    let file = path.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| RouteError::input(&file, format!("bad header: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let picked = pick(&headers)?;
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| RouteError::input(&file, format!("bad row: {e}")))?;
        if rows.len() == MAX_INPUT_ROWS {
            return Err(RouteError::input(
                &file,
                format!("more than {MAX_INPUT_ROWS} data rows"),
            ));
        }
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let mut vals = Vec::with_capacity(picked.len());
        for &i in &picked {
            let cell = rec.get(i).unwrap_or("");
            let field = || headers.get(i).cloned().unwrap_or_default();
            let v: f64 = cell.parse().map_err(|_| RouteError::BadValue {
                file: file.clone(),
                row: line,
                field: field(),
                value: cell.to_string(),
                reason: "not a number".into(),
            })?;
            if !v.is_finite() {
                return Err(RouteError::BadValue {
                    file: file.clone(),
                    row: line,
                    field: field(),
                    value: cell.to_string(),
                    reason: "not finite".into(),
                });
            }
            vals.push(v);
        }
        rows.push((line, vals));
    }
    if rows.len() < 2 {
        return Err(RouteError::input(&file, "needs at least two data rows"));
    }
    let names = picked.iter().map(|&i| headers[i].clone()).collect();
    Ok((names, rows))
}

fn column(headers: &[String], names: &[&str]) -> Option<usize> {
    headers.iter().position(|h| names.contains(&h.as_str()))
}

fn bad(path: &Path, row: usize, field: &str, value: f64, reason: &str) -> RouteError {
    RouteError::BadValue {
        file: path.display().to_string(),
        row,
        field: field.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

/// CSV by distance: `distance_m` plus one of `grade_percent`, `grade` (fraction, rise/run) or
/// `elevation_m`/`altitude_m`. A grade at a row holds until the next row.
pub fn route_from_distance_csv(path: &Path, segment_length_m: f64) -> Result<Route, RouteError> {
    let text = read_text(path)?;
    let (headers, rows) = numeric_csv(path, &text)?;
    let file = path.display().to_string();
    let d = column(&headers, &["distance_m"])
        .ok_or_else(|| RouteError::input(&file, "missing column `distance_m`"))?;
    let mut dist = Vec::with_capacity(rows.len());
    for (line, r) in &rows {
        let x = r[d];
        if let Some(&prev) = dist.last() {
            if x <= prev {
                return Err(bad(path, *line, "distance_m", x, "distance must increase"));
            }
        } else if x < 0.0 {
            return Err(bad(path, *line, "distance_m", x, "must not be negative"));
        }
        dist.push(x);
    }
    let alt: Vec<f64> = if let Some(e) = column(&headers, &["elevation_m", "altitude_m"]) {
        rows.iter().map(|(_, r)| r[e]).collect()
    } else {
        let (g, scale, name) = if let Some(g) = column(&headers, &["grade_percent"]) {
            (g, 0.01, "grade_percent")
        } else if let Some(g) = column(&headers, &["grade"]) {
            (g, 1.0, "grade")
        } else {
            return Err(RouteError::input(
                &file,
                "needs a `grade_percent`, `grade` (fraction) or `elevation_m` column",
            ));
        };
        let mut a = vec![0.0];
        for i in 1..rows.len() {
            let (line, r) = &rows[i - 1];
            let grade = r[g] * scale;
            if grade.abs() > 0.5 {
                return Err(bad(path, *line, name, r[g], "grade beyond ±50 %"));
            }
            a.push(a[i - 1] + grade * (dist[i] - dist[i - 1]));
        }
        a
    };
    let name = path
        .file_stem()
        .map_or("route".into(), |s| s.to_string_lossy().to_string());
    Route::from_altitude_profile(&name, &file, &dist, &alt, segment_length_m, None, None)
}

/// Speed below which a drive-cycle sample counts as standing still, m/s.
pub const STANDSTILL_MPS: f64 = 1e-3;

/// 1 Hz drive cycle with grade, in any of FASTSim's layouts: `cycSecs,cycMps,cycGrade` (FASTSim
/// 2's cycles, with or without a byte-order mark and CRLF line ends), `time_s,mps,grade`
/// (FASTSim's real-trip files) or `time_seconds,speed_meters_per_second,grade` (grade as a
/// fraction). Other files say which column is what with [`route_from_drive_cycle_columns`].
/// Distance is the trapezoidal integral of speed; the recorded speed becomes the speed target.
///
/// Stops are kept: the cycle is cut into micro-trips at its standstills, each micro-trip is
/// stretched to a whole number of segments (at most half a segment longer or shorter; its grade
/// kept, its climb stretched with it) so that every stop falls on a node, and the standstill time becomes that node's dwell. A micro-trip
/// shorter than half a segment is not driven: its time is added to the stop before it. The
/// standstill before the first move is added to the last stop (the same total in another place:
/// a route starts moving).
pub fn route_from_drive_cycle(path: &Path, segment_length_m: f64) -> Result<Route, RouteError> {
    let text = read_text(path)?;
    let (names, rows) = numeric_columns(path, &text, |headers| {
        FASTSIM_LAYOUTS
            .iter()
            .find_map(|l| {
                let c: Vec<usize> = l.iter().filter_map(|n| column(headers, &[n])).collect();
                (c.len() == 3).then_some(c)
            })
            .ok_or_else(|| unknown_cycle_header(path, headers))
    })?;
    let columns = CycleColumns {
        time: (names[0].clone(), TimeUnit::Second),
        speed: (names[1].clone(), SpeedUnit::MetrePerSecond),
        road: Road::Grade(names[2].clone(), GradeUnit::Fraction),
    };
    cycle_route(path, &columns, &rows, segment_length_m)
}

/// The header spellings of FASTSim's cycle files: time, speed (m/s), grade (fraction).
pub const FASTSIM_LAYOUTS: [[&str; 3]; 3] = [
    ["cycSecs", "cycMps", "cycGrade"],
    ["time_s", "mps", "grade"],
    ["time_seconds", "speed_meters_per_second", "grade"],
];

fn unknown_cycle_header(path: &Path, headers: &[String]) -> RouteError {
    let layouts: Vec<String> = FASTSIM_LAYOUTS.iter().map(|l| l.join(",")).collect();
    RouteError::input(
        &path.display().to_string(),
        format!(
            "found columns {}; expected FASTSim's {}; for other files say which column is what, e.g. `hevmpc route --cycle FILE --columns time=<col>:s,speed=<col>:km/h,grade=<col>:%`",
            headers.join(","),
            layouts.join(" or ")
        ),
    )
}

/// A drive cycle whose columns are named by `columns` (see [`CycleColumns::parse`]); otherwise as
/// [`route_from_drive_cycle`].
pub fn route_from_drive_cycle_columns(
    path: &Path,
    segment_length_m: f64,
    columns: &CycleColumns,
) -> Result<Route, RouteError> {
    let text = read_text(path)?;
    let wanted: Vec<&str> = columns.names();
    let (_, rows) = numeric_columns(path, &text, |headers| {
        wanted
            .iter()
            .map(|w| {
                column(headers, &[w]).ok_or_else(|| {
                    RouteError::input(
                        &path.display().to_string(),
                        format!(
                            "--columns names `{w}`, but the file's columns are {}",
                            headers.join(",")
                        ),
                    )
                })
            })
            .collect()
    })?;
    cycle_route(path, columns, &rows, segment_length_m)
}

/// Unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    Second,
}

/// Unit of a speed column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedUnit {
    MetrePerSecond,
    KilometrePerHour,
    MilePerHour,
}

impl SpeedUnit {
    fn to_mps(self, v: f64) -> f64 {
        match self {
            SpeedUnit::MetrePerSecond => v,
            SpeedUnit::KilometrePerHour => v / 3.6,
            SpeedUnit::MilePerHour => v * 0.447_04,
        }
    }
}

/// Unit of a grade column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradeUnit {
    /// Rise over run.
    Fraction,
    Percent,
}

/// Unit of an elevation column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    Metre,
    Foot,
}

/// Where a cycle's road comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Road {
    /// A grade column.
    Grade(String, GradeUnit),
    /// An elevation column: the grade of each second is its rise over the distance driven.
    Elevation(String, LengthUnit),
    /// No road column: flat.
    Flat,
}

/// Which column of a drive cycle is time, speed and grade (or elevation), in which unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CycleColumns {
    pub time: (String, TimeUnit),
    pub speed: (String, SpeedUnit),
    pub road: Road,
}

impl CycleColumns {
    /// Parses `time=COL[:s],speed=COL[:m/s|km/h|mph],grade=COL[:fraction|%]` or
    /// `...,elevation=COL[:m|ft]` (without a grade or elevation the road is flat). Units default
    /// to s, m/s, fraction and m.
    pub fn parse(spec: &str) -> Result<Self, RouteError> {
        let err = |why: String| RouteError::input(&format!("--columns {spec}"), why);
        let (mut time, mut speed, mut road) = (None, None, Road::Flat);
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, rest) = part
                .split_once('=')
                .ok_or_else(|| err(format!("`{part}` is not KEY=COLUMN[:UNIT]")))?;
            let (col, unit) = match rest.rsplit_once(':') {
                Some((c, u)) => (c.trim(), Some(u.trim())),
                None => (rest.trim(), None),
            };
            if col.is_empty() {
                return Err(err(format!("`{part}` names no column")));
            }
            let col = col.to_string();
            let bad_unit =
                |u: &str, allowed: &str| err(format!("{key}: unit `{u}` is not one of {allowed}"));
            match key.trim() {
                "time" => {
                    match unit {
                        None | Some("s") => {}
                        Some(u) => return Err(bad_unit(u, "s")),
                    }
                    time = Some((col, TimeUnit::Second));
                }
                "speed" => {
                    let u = match unit {
                        None | Some("m/s") | Some("mps") => SpeedUnit::MetrePerSecond,
                        Some("km/h") | Some("kmh") | Some("kph") => SpeedUnit::KilometrePerHour,
                        Some("mph") => SpeedUnit::MilePerHour,
                        Some(u) => return Err(bad_unit(u, "m/s, km/h, mph")),
                    };
                    speed = Some((col, u));
                }
                "grade" | "elevation" if road != Road::Flat => {
                    return Err(err("give a grade or an elevation column, not both".into()))
                }
                "grade" => {
                    let u = match unit {
                        None | Some("fraction") => GradeUnit::Fraction,
                        Some("%") | Some("percent") => GradeUnit::Percent,
                        Some(u) => return Err(bad_unit(u, "fraction, %")),
                    };
                    road = Road::Grade(col, u);
                }
                "elevation" => {
                    let u = match unit {
                        None | Some("m") => LengthUnit::Metre,
                        Some("ft") => LengthUnit::Foot,
                        Some(u) => return Err(bad_unit(u, "m, ft")),
                    };
                    road = Road::Elevation(col, u);
                }
                other => {
                    return Err(err(format!(
                        "unknown key `{other}`; keys are time, speed, grade, elevation"
                    )))
                }
            }
        }
        Ok(CycleColumns {
            time: time.ok_or_else(|| err("needs time=COLUMN".into()))?,
            speed: speed.ok_or_else(|| err("needs speed=COLUMN".into()))?,
            road,
        })
    }

    /// The columns read, in the order time, speed, road.
    fn names(&self) -> Vec<&str> {
        let mut n = vec![self.time.0.as_str(), self.speed.0.as_str()];
        match &self.road {
            Road::Grade(c, _) | Road::Elevation(c, _) => n.push(c),
            Road::Flat => {}
        }
        n
    }
}

/// A route from cycle rows holding (time, speed, road) in `columns`' units.
fn cycle_route(
    path: &Path,
    columns: &CycleColumns,
    rows: &[(usize, Vec<f64>)],
    segment_length_m: f64,
) -> Result<Route, RouteError> {
    let file = path.display().to_string();
    let (time_name, speed_name) = (&columns.time.0, &columns.speed.0);
    // Speeds and times first: an elevation becomes a grade over the distance driven.
    let mut tv: Vec<(f64, f64)> = Vec::with_capacity(rows.len());
    for (line, r) in rows {
        let (t, v) = (r[0], columns.speed.1.to_mps(r[1]));
        if !(0.0..=100.0).contains(&v) {
            return Err(bad(
                path,
                *line,
                speed_name,
                r[1],
                "speed must be in [0, 100] m/s",
            ));
        }
        if let Some(&(pt, _)) = tv.last() {
            if t <= pt {
                return Err(bad(path, *line, time_name, t, "time must increase"));
            }
        }
        tv.push((t, v));
    }
    let mut samples = Vec::with_capacity(rows.len());
    let mut last_grade = 0.0;
    for (i, (line, r)) in rows.iter().enumerate() {
        let (t, v) = tv[i];
        let (g, name, raw, why) = match &columns.road {
            Road::Flat => (0.0, "", 0.0, ""),
            Road::Grade(c, GradeUnit::Fraction) => (
                r[2],
                c.as_str(),
                r[2],
                "grade beyond ±50 % (grade is a fraction)",
            ),
            Road::Grade(c, GradeUnit::Percent) => (
                r[2] / 100.0,
                c.as_str(),
                r[2],
                "grade beyond ±50 % (grade in %)",
            ),
            Road::Elevation(c, unit) => {
                let scale = match unit {
                    LengthUnit::Metre => 1.0,
                    LengthUnit::Foot => 0.3048,
                };
                // The rise to the next sample over the distance driven to it; held at standstill.
                let g = match (tv.get(i + 1), rows.get(i + 1)) {
                    (Some(&(t1, v1)), Some((_, r1))) => {
                        let dx = 0.5 * (v + v1) * (t1 - t);
                        if dx > 0.5 {
                            (r1[2] - r[2]) * scale / dx
                        } else {
                            last_grade
                        }
                    }
                    _ => last_grade,
                };
                (g, c.as_str(), g, "rise over distance driven beyond ±50 %")
            }
        };
        if g.abs() > 0.5 {
            return Err(bad(path, *line, name, raw, why));
        }
        last_grade = g;
        samples.push((t, v, g));
    }
    let trips = micro_trips(&samples);
    if trips.trips.is_empty() {
        return Err(RouteError::input(&file, "the vehicle never moves"));
    }
    let name = path
        .file_stem()
        .map_or("cycle".into(), |s| s.to_string_lossy().to_string());
    route_from_micro_trips(&name, &file, &trips, segment_length_m)
}

/// One stretch of driving between standstills: (distance m, altitude m, speed m/s, time s)
/// points from standstill to standstill, and the standstill time after it, s.
#[derive(Debug, Clone, PartialEq)]
struct MicroTrip {
    points: Vec<(f64, f64, f64, f64)>,
    dwell_after_s: f64,
}

impl MicroTrip {
    /// Time at distance `x` along the trip, s (exact for the constant acceleration of a 1 Hz
    /// cycle between its samples).
    fn time_at(&self, x: f64) -> f64 {
        let p = &self.points;
        let k = p.partition_point(|q| q.0 <= x).clamp(1, p.len() - 1) - 1;
        let (x0, _, v0, t0) = p[k];
        let (_, _, v1, t1) = p[k + 1];
        let a = (v1 - v0) / (t1 - t0);
        let dx = (x - x0).max(0.0);
        let root = (v0 * v0 + 2.0 * a * dx).max(0.0).sqrt();
        if v0 + root <= 0.0 {
            return t0;
        }
        (t0 + 2.0 * dx / (v0 + root)).min(t1)
    }
}

/// Weight of staying near the cycle's own node speeds against matching each segment's time
/// (see [`time_true_speeds`]).
const NODE_SPEED_WEIGHT: f64 = 0.05;

/// Node speeds of one micro-trip that keep its segment times. The model crosses a segment in
/// 2L/(v_i + v_{i+1}) (constant acceleration), which is shorter than the cycle's time wherever the
/// speed dips between nodes; so the interior node speeds v are chosen to minimise
/// Σ ((v_i + v_{i+1})/2 − L/T_i)² + μ·Σ (v_j − w_j)², with T_i the cycle's segment times, w the
/// cycle's node speeds and the trip's end speeds fixed: a tridiagonal system.
fn time_true_speeds(w: &[f64], segment_times_s: &[f64], length_m: f64) -> Vec<f64> {
    let m = segment_times_s.len();
    let mut v = w.to_vec();
    if m < 2 {
        return v;
    }
    let u: Vec<f64> = segment_times_s
        .iter()
        .map(|&t| length_m / t.max(1e-6))
        .collect();
    let mu = NODE_SPEED_WEIGHT;
    // Interior unknowns j = 1..m-1: ¼v_{j-1} + (½+μ)v_j + ¼v_{j+1} = ½(u_{j-1}+u_j) + μw_j.
    let k = m - 1;
    let (mut c, mut d) = (vec![0.0; k], vec![0.0; k]);
    for i in 0..k {
        let j = i + 1;
        let mut rhs = 0.5 * (u[j - 1] + u[j]) + mu * w[j];
        if j == 1 {
            rhs -= 0.25 * w[0];
        }
        if j == m - 1 {
            rhs -= 0.25 * w[m];
        }
        let (a, b, cu) = (if i == 0 { 0.0 } else { 0.25 }, 0.5 + mu, 0.25);
        let denom = b - a * if i == 0 { 0.0 } else { c[i - 1] };
        c[i] = if i + 1 < k { cu / denom } else { 0.0 };
        d[i] = (rhs - a * if i == 0 { 0.0 } else { d[i - 1] }) / denom;
    }
    for i in (0..k).rev() {
        let next = if i + 1 < k { v[i + 2] } else { 0.0 };
        v[i + 1] = (d[i] - c[i] * next).max(0.0);
    }
    v
}

#[derive(Debug, Clone, PartialEq)]
struct MicroTrips {
    trips: Vec<MicroTrip>,
    /// Standstill before the first move, s.
    leading_s: f64,
}

/// Cuts a cycle (time s, speed m/s, grade) at its standstills.
fn micro_trips(samples: &[(f64, f64, f64)]) -> MicroTrips {
    let mut out = MicroTrips {
        trips: Vec::new(),
        leading_s: 0.0,
    };
    let (mut x, mut z) = (0.0, 0.0);
    let mut current: Vec<(f64, f64, f64, f64)> = Vec::new();
    // Time the car has stood still since the last motion, s.
    let mut standing = 0.0;
    for w in samples.windows(2) {
        let ((pt, pv, pg), (t, v, g)) = (w[0], w[1]);
        let dx = 0.5 * (v + pv) * (t - pt);
        if pv <= STANDSTILL_MPS && v <= STANDSTILL_MPS || dx <= 1e-6 {
            standing += t - pt;
            continue;
        }
        if current.is_empty() {
            match out.trips.last_mut() {
                Some(last) => last.dwell_after_s += standing,
                None => out.leading_s += standing,
            }
            standing = 0.0;
            current.push((x, z, pv, pt));
        }
        x += dx;
        z += 0.5 * (g + pg) * dx;
        current.push((x, z, v, t));
        if v <= STANDSTILL_MPS {
            out.trips.push(MicroTrip {
                points: std::mem::take(&mut current),
                dwell_after_s: 0.0,
            });
        }
    }
    if !current.is_empty() {
        out.trips.push(MicroTrip {
            points: current,
            dwell_after_s: 0.0,
        });
    }
    if let Some(last) = out.trips.last_mut() {
        last.dwell_after_s += standing;
    }
    out
}

/// Lays micro-trips onto whole segments (see [`route_from_drive_cycle`]).
fn route_from_micro_trips(
    name: &str,
    source: &str,
    trips: &MicroTrips,
    segment_length_m: f64,
) -> Result<Route, RouteError> {
    crate::route::check_segment_length(segment_length_m)?;
    let (mut dist, mut alt, mut speed) = (Vec::new(), Vec::new(), Vec::new());
    // (node index, dwell s, ends standing) of every micro-trip end.
    let mut stops: Vec<(usize, f64, bool)> = Vec::new();
    let mut nodes = 0usize;
    let mut carry_s = 0.0;
    let mut last_z = 0.0;
    // (first node, the trip's true node times) of every driven micro-trip.
    let mut timed: Vec<(usize, Vec<f64>)> = Vec::new();
    for trip in &trips.trips {
        let (x0, z0, _, _) = trip.points[0];
        let (x1, _, _, _) = trip.points[trip.points.len() - 1];
        let d = x1 - x0;
        let segments = (d / segment_length_m).round();
        if nodes as f64 + segments > crate::route::MAX_SEGMENTS as f64 || segments.is_nan() {
            return Err(RouteError::input(
                source,
                format!(
                    "the cycle drives more than {} segments of {segment_length_m} m (a micro-trip of {d:.0} m ends after {:.0} m)",
                    crate::route::MAX_SEGMENTS,
                    nodes as f64 * segment_length_m + d
                ),
            ));
        }
        let n = segments as usize;
        if n == 0 {
            // Too short to drive on segments: its time (about 2d/v) joins the stop before it.
            let v_peak = trip.points.iter().map(|p| p.2).fold(0.0, f64::max);
            carry_s += 2.0 * d / v_peak.max(0.1) + trip.dwell_after_s;
            continue;
        }
        // Time carried from skipped micro-trips joins the stop before them (or, at the start, this
        // trip's own stop).
        let leading_carry = match stops.last_mut() {
            Some(s) => {
                s.1 += carry_s;
                0.0
            }
            None => carry_s,
        };
        carry_s = 0.0;
        let scale = n as f64 * segment_length_m / d;
        let x_start = nodes as f64 * segment_length_m;
        let times = (0..=n)
            .map(|j| trip.time_at(x0 + j as f64 * segment_length_m / scale))
            .collect();
        timed.push((nodes, times));
        for (k, &(x, z, v, _)) in trip.points.iter().enumerate() {
            if k == 0 && !dist.is_empty() {
                continue; // the previous trip's end point, same place
            }
            dist.push(x_start + (x - x0) * scale);
            // Stretched with the distance, so that the cycle's grade is kept.
            alt.push(last_z + (z - z0) * scale);
            speed.push(v);
        }
        last_z += (trip.points[trip.points.len() - 1].1 - z0) * scale;
        nodes += n;
        let standing = trip.points[trip.points.len() - 1].2 <= STANDSTILL_MPS;
        stops.push((nodes, trip.dwell_after_s + leading_carry, standing));
    }
    let Some(last) = stops.last_mut() else {
        return Err(RouteError::input(
            source,
            "the vehicle never moves more than half a segment",
        ));
    };
    last.1 += carry_s + trips.leading_s;
    let mut route = Route::from_altitude_profile(
        name,
        source,
        &dist,
        &alt,
        segment_length_m,
        None,
        Some(&speed),
    )?;
    let n = route.segment_count();
    let mut dwell = vec![0.0; n];
    for &(node, t, standing) in &stops {
        let node = node.clamp(1, n);
        if let Some(v) = route.recorded_speed_mps.as_mut() {
            // The micro-trip ends standing: exactly 0 at its node (the resampling may leave a hair).
            if standing {
                v[node] = 0.0;
            }
        }
        dwell[node - 1] += t;
    }
    route.dwell_s = Some(dwell);
    if let Some(v) = route.recorded_speed_mps.as_mut() {
        for (first, times) in &timed {
            let last = first + times.len() - 1;
            if last >= v.len() {
                continue;
            }
            let dt: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
            let fitted = time_true_speeds(&v[*first..=last], &dt, segment_length_m);
            v[*first..=last].copy_from_slice(&fitted);
        }
    }
    Ok(route)
}

/// Mean Earth radius, m (great-circle distances).
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// Great-circle (haversine) distance between two points, m.
pub fn haversine_m(a: LatLon, b: LatLon) -> f64 {
    let (p1, p2) = (a.lat_deg.to_radians(), b.lat_deg.to_radians());
    let dp = p2 - p1;
    let dl = (b.lon_deg - a.lon_deg).to_radians();
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * EARTH_RADIUS_M * h.sqrt().min(1.0).asin()
}

/// Elevation smoothing for GPS tracks: resample to this grid, m.
pub const GPX_GRID_M: f64 = 10.0;
/// Standard deviation of the Gaussian smoothing kernel over distance, m (truncated at ±3σ).
pub const GPX_SMOOTHING_SIGMA_M: f64 = 100.0;

/// Gaussian smoothing on a uniform grid, renormalised where the kernel runs off the ends.
fn gaussian_smooth(z: &[f64], sigma_points: f64) -> Vec<f64> {
    let half = (3.0 * sigma_points).ceil() as usize;
    let w: Vec<f64> = (0..=half)
        .map(|k| (-0.5 * (k as f64 / sigma_points).powi(2)).exp())
        .collect();
    (0..z.len())
        .map(|i| {
            let (mut acc, mut norm) = (0.0, 0.0);
            let lo = i.saturating_sub(half);
            let hi = (i + half).min(z.len() - 1);
            for (j, zj) in z.iter().enumerate().take(hi + 1).skip(lo) {
                let wj = w[i.abs_diff(j)];
                acc += wj * zj;
                norm += wj;
            }
            acc / norm
        })
        .collect()
}

/// GPX track (all segments of all tracks in order). Distance is great-circle between points;
/// elevation is resampled to a 10 m grid and smoothed with a Gaussian kernel of σ = 100 m. With
/// ±3 m of independent elevation noise every 20 m this leaves about 0.4 % rms grade noise on 50 m
/// segments (tested), while a real climb keeps its grade except over about ±250 m at its ends,
/// where the grade change is spread out rather than lost: altitude gained is preserved.
pub fn route_from_gpx(path: &Path, segment_length_m: f64) -> Result<Route, RouteError> {
    let file = path.display().to_string();
    let text = read_text(path)?;
    let gpx = gpx::read(text.as_bytes())
        .map_err(|e| RouteError::input(&file, format!("not a valid GPX file: {e}")))?;
    let mut pts: Vec<(LatLon, f64)> = Vec::new();
    for (ti, t) in gpx.tracks.iter().enumerate() {
        for s in &t.segments {
            for (pi, w) in s.points.iter().enumerate() {
                let p = w.point();
                let ll = LatLon {
                    lat_deg: p.y(),
                    lon_deg: p.x(),
                };
                let Some(e) = w.elevation else {
                    return Err(RouteError::BadValue {
                        file: file.clone(),
                        row: pi + 1,
                        field: format!("track {} trkpt ele", ti + 1),
                        value: "missing".into(),
                        reason: "every track point needs an elevation".into(),
                    });
                };
                if !(e.is_finite() && (-500.0..=9000.0).contains(&e)) {
                    return Err(RouteError::BadValue {
                        file: file.clone(),
                        row: pi + 1,
                        field: format!("track {} trkpt ele", ti + 1),
                        value: e.to_string(),
                        reason: "elevation out of range".into(),
                    });
                }
                pts.push((ll, e));
            }
        }
    }
    if pts.len() < 2 {
        return Err(RouteError::input(&file, "needs at least two track points"));
    }
    let mut dist = vec![0.0];
    let mut kept = vec![pts[0]];
    for w in pts.windows(2) {
        let d = haversine_m(w[0].0, w[1].0);
        if d > 0.01 {
            dist.push(dist[dist.len() - 1] + d);
            kept.push(w[1]);
        }
    }
    if kept.len() < 2 {
        return Err(RouteError::input(
            &file,
            "all track points are at the same place",
        ));
    }
    let total = dist[dist.len() - 1];
    if total / segment_length_m > crate::route::MAX_SEGMENTS as f64 || total.is_nan() {
        return Err(RouteError::input(
            &file,
            format!(
                "track of {total:.0} m is more than {} segments of {segment_length_m} m",
                crate::route::MAX_SEGMENTS
            ),
        ));
    }
    let n = (total / GPX_GRID_M).floor() as usize;
    let grid: Vec<f64> = (0..=n)
        .map(|i| i as f64 * GPX_GRID_M)
        .chain(std::iter::once(total))
        .collect();
    let grid: Vec<f64> = grid
        .windows(2)
        .filter(|w| w[1] > w[0])
        .map(|w| w[0])
        .chain(std::iter::once(total))
        .collect();
    let elev: Vec<f64> = kept.iter().map(|p| p.1).collect();
    let raw: Vec<f64> = grid
        .iter()
        .map(|&x| crate::route::interp(&dist, &elev, x))
        .collect();
    let smooth = gaussian_smooth(&raw, GPX_SMOOTHING_SIGMA_M / GPX_GRID_M);
    let lat: Vec<f64> = kept.iter().map(|p| p.0.lat_deg).collect();
    let lon: Vec<f64> = kept.iter().map(|p| p.0.lon_deg).collect();
    let coords: Vec<LatLon> = grid
        .iter()
        .map(|&x| LatLon {
            lat_deg: crate::route::interp(&dist, &lat, x),
            lon_deg: crate::route::interp(&dist, &lon, x),
        })
        .collect();
    let name = gpx
        .tracks
        .first()
        .and_then(|t| t.name.clone())
        .unwrap_or_else(|| {
            path.file_stem()
                .map_or("gpx".into(), |s| s.to_string_lossy().to_string())
        });
    Route::from_altitude_profile(
        &name,
        &file,
        &grid,
        &smooth,
        segment_length_m,
        Some(&coords),
        None,
    )
}
