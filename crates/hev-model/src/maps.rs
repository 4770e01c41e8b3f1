//! Component maps read from CSV. Lines starting with `#` are comments (provenance notes).
//!
//! Layouts:
//! - grid maps: header `speed_rpm\torque_Nm,T1,T2,…`, then one row per speed: `rpm,v1,v2,…`;
//! - curves: header `speed_rpm,max_torque_Nm`, one row per speed;
//! - battery: header `soc,ocv_V,r_discharge_ohm,r_charge_ohm`, one row per SoC (fraction).

use std::path::Path;

use crate::error::ModelError;
use crate::table::{Axis, Table1, Table2};

/// The text of a map file on disk.
pub fn read_text(path: &Path) -> Result<String, ModelError> {
    std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// The header and rows of a map's CSV `text` (`path` names it in errors).
fn rows(path: &Path, text: &str) -> Result<(Vec<String>, Vec<Vec<String>>), ModelError> {
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| parse_err(path, format!("bad header: {e}")))?
        .iter()
        .map(str::to_string)
        .collect::<Vec<_>>();
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| parse_err(path, format!("bad row: {e}")))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    if rows.is_empty() {
        return Err(parse_err(path, "no data rows".to_string()));
    }
    Ok((headers, rows))
}

fn parse_err(path: &Path, message: String) -> ModelError {
    ModelError::Parse {
        file: path.to_path_buf(),
        message,
    }
}

fn number(path: &Path, field: &str, text: &str) -> Result<f64, ModelError> {
    let v: f64 = text
        .parse()
        .map_err(|_| ModelError::invalid(path, field, format!("{text:?}"), "not a number"))?;
    if !v.is_finite() {
        return Err(ModelError::invalid(path, field, text, "not finite"));
    }
    Ok(v)
}

fn axis(path: &Path, field: &str, points: Vec<f64>) -> Result<Axis, ModelError> {
    Axis::new(points.clone())
        .map_err(|e| ModelError::invalid(path, field, format!("{points:?}"), e.to_string()))
}

/// A grid map over (speed rpm, torque Nm) from a file on disk.
pub fn read_speed_torque_grid(path: &Path) -> Result<Table2, ModelError> {
    parse_speed_torque_grid(path, &read_text(path)?)
}

/// A grid map over (speed rpm, torque Nm) with the speed axis converted to rad/s.
pub fn parse_speed_torque_grid(path: &Path, text: &str) -> Result<Table2, ModelError> {
    let (headers, rows) = rows(path, text)?;
    if headers.len() < 3 {
        return Err(parse_err(
            path,
            "grid header needs a corner cell and at least 2 torque columns".into(),
        ));
    }
    let torques = headers[1..]
        .iter()
        .map(|h| number(path, "header torque_Nm", h))
        .collect::<Result<Vec<_>, _>>()?;
    let torque_axis = axis(path, "header torque_Nm", torques)?;
    let mut speeds = Vec::with_capacity(rows.len());
    let mut values = Vec::with_capacity(rows.len() * torque_axis.points().len());
    for (r, row) in rows.iter().enumerate() {
        let line = r + 2;
        if row.len() != headers.len() {
            return Err(parse_err(
                path,
                format!(
                    "row {line}: {} columns, header has {}",
                    row.len(),
                    headers.len()
                ),
            ));
        }
        speeds.push(crate::units::rpm_to_rad_s(number(
            path,
            &format!("row {line} speed_rpm"),
            &row[0],
        )?));
        for (c, cell) in row[1..].iter().enumerate() {
            values.push(number(
                path,
                &format!("row {line} column {} ({} Nm)", c + 2, headers[c + 1]),
                cell,
            )?);
        }
    }
    let speed_axis = axis(path, "speed_rpm", speeds)?;
    Ok(Table2::new(speed_axis, torque_axis, values))
}

/// A curve over speed (rpm in the file, rad/s in the table) with one value column.
pub fn read_speed_curve(path: &Path, column: &str) -> Result<Table1, ModelError> {
    parse_speed_curve(path, &read_text(path)?, column)
}

/// A curve over speed (rpm → rad/s) from CSV `text`: the column named `column`.
pub fn parse_speed_curve(path: &Path, text: &str, column: &str) -> Result<Table1, ModelError> {
    let (headers, rows) = rows(path, text)?;
    let col = headers.iter().position(|h| h == column).ok_or_else(|| {
        parse_err(
            path,
            format!("missing column `{column}` (header: {})", headers.join(",")),
        )
    })?;
    if headers.first().map(String::as_str) != Some("speed_rpm") {
        return Err(parse_err(path, "first column must be `speed_rpm`".into()));
    }
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for (r, row) in rows.iter().enumerate() {
        let line = r + 2;
        if row.len() <= col {
            return Err(parse_err(path, format!("row {line}: missing `{column}`")));
        }
        xs.push(crate::units::rpm_to_rad_s(number(
            path,
            &format!("row {line} speed_rpm"),
            &row[0],
        )?));
        ys.push(number(path, &format!("row {line} {column}"), &row[col])?);
    }
    Ok(Table1::new(axis(path, "speed_rpm", xs)?, ys))
}

/// Battery tables over SoC: open-circuit voltage, discharge and charge resistance.
#[derive(Debug, Clone, PartialEq)]
pub struct BatteryTables {
    pub ocv_v: Table1,
    pub r_discharge_ohm: Table1,
    pub r_charge_ohm: Table1,
}

pub fn read_battery(path: &Path) -> Result<BatteryTables, ModelError> {
    parse_battery(path, &read_text(path)?)
}

/// Battery tables from CSV `text`.
pub fn parse_battery(path: &Path, text: &str) -> Result<BatteryTables, ModelError> {
    let (headers, rows) = rows(path, text)?;
    let want = ["soc", "ocv_V", "r_discharge_ohm", "r_charge_ohm"];
    let idx = want
        .iter()
        .map(|w| {
            headers.iter().position(|h| h == w).ok_or_else(|| {
                parse_err(
                    path,
                    format!("missing column `{w}` (header: {})", headers.join(",")),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut cols: [Vec<f64>; 4] = Default::default();
    for (r, row) in rows.iter().enumerate() {
        let line = r + 2;
        for (k, &i) in idx.iter().enumerate() {
            let cell = row
                .get(i)
                .ok_or_else(|| parse_err(path, format!("row {line}: missing `{}`", want[k])))?;
            let v = number(path, &format!("row {line} {}", want[k]), cell)?;
            cols[k].push(v);
        }
    }
    for (k, name) in want.iter().enumerate().skip(1) {
        for (r, &v) in cols[k].iter().enumerate() {
            if v <= 0.0 {
                return Err(ModelError::invalid(
                    path,
                    format!("row {} {name}", r + 2),
                    v,
                    "must be positive",
                ));
            }
        }
    }
    for (r, &s) in cols[0].iter().enumerate() {
        if !(0.0..=1.0).contains(&s) {
            return Err(ModelError::invalid(
                path,
                format!("row {} soc", r + 2),
                s,
                "SoC is a fraction in [0, 1]",
            ));
        }
    }
    let soc = axis(path, "soc", cols[0].clone())?; // one axis for all three tables
    let [_, ocv, rd, rc] = cols;
    Ok(BatteryTables {
        ocv_v: Table1::new(soc.clone(), ocv),
        r_discharge_ohm: Table1::new(soc.clone(), rd),
        r_charge_ohm: Table1::new(soc, rc),
    })
}
