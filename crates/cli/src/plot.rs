//! `hevmpc plot TRACE.mcap -o FILE.svg|png`: one picture per trace — altitude and grade, speed,
//! SoC, motor demand, gear and cumulative fuel over distance, and the engine operating points on
//! the engine's efficiency map.

use std::path::Path;

use anyhow::{bail, Context};
use hev_model::units::rad_s_to_rpm;
use hev_model::Vehicle;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Deserialize;

use recording::mcap_io::read_all;
use recording::trace::{TOPIC_POWERTRAIN, TOPIC_STATE};

#[derive(Deserialize)]
struct State {
    position_m: f64,
    altitude_m: f64,
    grade: f64,
    speed_mps: f64,
    target_speed_mps: f64,
    soc: f64,
    gear: u8,
}

#[derive(Deserialize)]
struct Power {
    demand: f64,
    engine_speed_rad_s: f64,
    engine_torque_nm: f64,
    cumulative_fuel_g: f64,
}

/// DejaVu Sans locations (text layout needs a font for both SVG and PNG).
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

fn register_font() -> anyhow::Result<()> {
    let path = FONT_PATHS
        .iter()
        .find(|p| Path::new(p).exists())
        .context("plots need the DejaVu Sans font (Debian package fonts-dejavu-core)")?;
    let bytes: &'static [u8] = Box::leak(std::fs::read(path)?.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| anyhow::anyhow!("{path}: not a usable font"))?;
    Ok(())
}

pub type Err = Box<dyn std::error::Error + 'static>;

fn series<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x: &[f64],
    ys: &[(&[f64], RGBColor, &str)],
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (y, _, _) in ys {
        for v in y.iter() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if hi.is_nan() || hi <= lo {
        hi = lo + 1.0;
    }
    let pad = 0.05 * (hi - lo);
    let xmax = x.last().copied().unwrap_or(1.0).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(6)
        .x_label_area_size(22)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..xmax, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("distance km")
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 12))
        .draw()?;
    for (y, color, label) in ys {
        let c = *color;
        chart
            .draw_series(LineSeries::new(
                x.iter().zip(y.iter()).map(|(a, b)| (*a, *b)),
                c.stroke_width(2),
            ))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2)));
    }
    if ys.len() > 1 {
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .label_font(("sans-serif", 12))
            .draw()?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    st: &[State],
    pw: &[Power],
    vehicle: &Vehicle,
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 * 55 / 100);
    let panels = left.split_evenly((6, 1));
    let x: Vec<f64> = st.iter().map(|s| s.position_m / 1000.0).collect();
    let col = |f: &dyn Fn(&State) -> f64| st.iter().map(f).collect::<Vec<f64>>();
    let alt = col(&|s| s.altitude_m);
    let grade = col(&|s| s.grade * 100.0);
    series(
        &panels[0],
        "altitude m / grade %",
        &x,
        &[
            (&alt, RGBColor(90, 60, 20), "altitude m"),
            (&grade, RGBColor(200, 80, 0), "grade %"),
        ],
    )?;
    let v = col(&|s| s.speed_mps * 3.6);
    let vt = col(&|s| s.target_speed_mps * 3.6);
    series(
        &panels[1],
        "speed km/h",
        &x,
        &[
            (&v, BLUE, "speed"),
            (&vt, RGBColor(150, 150, 150), "target"),
        ],
    )?;
    let soc = col(&|s| s.soc * 100.0);
    series(
        &panels[2],
        "SoC %",
        &x,
        &[(&soc, RGBColor(0, 140, 60), "SoC")],
    )?;
    let demand: Vec<f64> = pw.iter().map(|p| p.demand).collect();
    series(
        &panels[3],
        "motor demand (−1 … 1)",
        &x,
        &[(&demand, RGBColor(140, 0, 140), "demand")],
    )?;
    let gear = col(&|s| s.gear as f64);
    series(&panels[4], "gear", &x, &[(&gear, BLACK, "gear")])?;
    let fuel: Vec<f64> = pw.iter().map(|p| p.cumulative_fuel_g).collect();
    series(&panels[5], "cumulative fuel g", &x, &[(&fuel, RED, "fuel")])?;

    // Engine operating points on the efficiency map.
    let e = &vehicle.engine();
    let (n_lo, n_hi) = (1000.0, 4000.0);
    let mut chart = ChartBuilder::on(&right)
        .caption(
            "engine operating points on brake efficiency",
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(n_lo..n_hi, 0.0..160.0)?;
    chart
        .configure_mesh()
        .x_desc("engine speed rpm")
        .y_desc("torque Nm")
        .label_style(("sans-serif", 12))
        .draw()?;
    let (nx, ny) = (60, 64);
    for i in 0..nx {
        for j in 0..ny {
            let n0 = n_lo + (n_hi - n_lo) * i as f64 / nx as f64;
            let t0 = 160.0 * j as f64 / ny as f64;
            let (n1, t1) = (n0 + (n_hi - n_lo) / nx as f64, t0 + 160.0 / ny as f64);
            let w = hev_model::units::rpm_to_rad_s(0.5 * (n0 + n1));
            let t = 0.5 * (t0 + t1);
            if t > e.max_torque.eval(w) {
                continue;
            }
            let fuel = e.fuel_map.eval(w, t);
            let eta = if fuel > 0.0 {
                (t * w / (fuel * e.lhv_j_per_g)).clamp(0.0, 0.45)
            } else {
                0.0
            };
            let c = HSLColor(0.66 - 0.66 * eta / 0.45, 0.7, 0.55);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(n0, t0), (n1, t1)],
                c.filled(),
            )))?;
        }
    }
    let wot: Vec<(f64, f64)> = (0..=60)
        .map(|k| n_lo + (n_hi - n_lo) * k as f64 / 60.0)
        .map(|n| (n, e.max_torque.eval(hev_model::units::rpm_to_rad_s(n))))
        .collect();
    chart
        .draw_series(LineSeries::new(wot, BLACK.stroke_width(2)))?
        .label("full load")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK));
    chart
        .draw_series(pw.iter().filter(|p| p.engine_torque_nm > 0.0).map(|p| {
            Circle::new(
                (rad_s_to_rpm(p.engine_speed_rad_s), p.engine_torque_nm),
                3,
                BLACK.filled(),
            )
        }))?
        .label("operating points (colour: efficiency, blue 0 → red 45 %)")
        .legend(|(x, y)| Circle::new((x + 7, y), 3, BLACK.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .label_font(("sans-serif", 12))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Plots `trace` into `output` (.svg or .png).
pub fn plot(trace: &Path, output: &Path, vehicle: &Vehicle) -> anyhow::Result<()> {
    let r = read_all(trace)?;
    if let Some(d) = &r.damage {
        bail!(
            "{}: damaged MCAP ({d}) after {} readable messages",
            trace.display(),
            r.messages.len()
        );
    }
    let mut st = Vec::new();
    let mut pw = Vec::new();
    for m in &r.messages {
        match m.topic.as_str() {
            TOPIC_STATE => st.push(
                serde_json::from_slice::<State>(&m.data)
                    .with_context(|| format!("{}: bad {TOPIC_STATE} message", trace.display()))?,
            ),
            TOPIC_POWERTRAIN => {
                pw.push(serde_json::from_slice::<Power>(&m.data).with_context(|| {
                    format!("{}: bad {TOPIC_POWERTRAIN} message", trace.display())
                })?)
            }
            _ => {}
        }
    }
    if st.is_empty() || st.len() != pw.len() {
        bail!("{}: needs {TOPIC_STATE} and {TOPIC_POWERTRAIN} with one message per segment (not a hevmpc replay trace?)", trace.display());
    }
    let title = format!(
        "hevmpc trace {}",
        trace
            .file_name()
            .map(|f| f.to_string_lossy().to_string())
            .unwrap_or_default()
    );
    save(
        output,
        (1500, 1100),
        &TraceFigure {
            title,
            st,
            pw,
            vehicle,
        },
    )
}

/// A picture that can be drawn on any backend (SVG or PNG).
pub trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), Err>
    where
        DB::ErrorType: 'static;
}

struct TraceFigure<'a> {
    title: String,
    st: Vec<State>,
    pw: Vec<Power>,
    vehicle: &'a Vehicle,
}

impl Figure for TraceFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), Err>
    where
        DB::ErrorType: 'static,
    {
        draw(root, &self.title, &self.st, &self.pw, self.vehicle)
    }
}

/// Draws `figure` into `output` (.svg or .png, by its extension) through a temporary file.
pub fn save(output: &Path, size: (u32, u32), figure: &impl Figure) -> anyhow::Result<()> {
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let tmp = output.with_file_name(format!(
        ".{}.{}.tmp.{ext}",
        output
            .file_name()
            .map(|f| f.to_string_lossy().to_string())
            .unwrap_or_default(),
        std::process::id()
    ));
    static FONT: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| register_font().map_err(|e| e.to_string()))
        .clone()
        .map_err(anyhow::Error::msg)?;
    let result = match ext.as_str() {
        "svg" => figure.draw(SVGBackend::new(&tmp, size).into_drawing_area()),
        "png" => figure.draw(BitMapBackend::new(&tmp, size).into_drawing_area()),
        other => bail!(
            "{}: unknown image type `.{other}`; use .svg or .png",
            output.display()
        ),
    };
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        bail!("{}: cannot draw: {e}", output.display());
    }
    std::fs::rename(&tmp, output).with_context(|| format!("cannot write {}", output.display()))?;
    Ok(())
}
