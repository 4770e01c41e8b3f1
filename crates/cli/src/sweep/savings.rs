//! The distribution of a route sweep's savings over rule-based: per controller the mean, median,
//! 10th and 90th percentile, printed and written (`savings.csv`, `savings.json`), and their
//! cumulative distribution drawn (`savings.svg`, `savings.png`).

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use super::fleet::RouteResult;
use crate::controllers::ControllerKind;
use crate::plot::{Err, Figure};
use recording::atomic::write_text;

/// One controller's savings over rule-based across the routes, % of rule-based's corrected fuel.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SavingStats {
    pub controller: String,
    pub routes: usize,
    pub mean_pct: f64,
    pub median_pct: f64,
    pub p10_pct: f64,
    pub p90_pct: f64,
    pub min_pct: f64,
    pub max_pct: f64,
    /// Routes this controller ended outside the charge-balance band (their saving still counts
    /// the imbalance, valued in fuel).
    pub balance_missed: usize,
    /// Of those, the routes whose band no plan reaches (`ems::charge_reach`).
    pub balance_out_of_reach: usize,
}

/// The `q`-quantile (0–1) of sorted values, linearly interpolated between order statistics.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Every controller's savings, sorted, in the order of [`ControllerKind::ALL`] (rule-based left
/// out: its saving is zero by definition).
fn savings_by_controller(rows: &[RouteResult]) -> Vec<(&'static str, Vec<f64>)> {
    ControllerKind::ALL
        .iter()
        .filter(|&&k| k != ControllerKind::RuleBased)
        .filter_map(|k| {
            let mut s: Vec<f64> = rows
                .iter()
                .filter(|r| r.controller == k.name())
                .filter_map(|r| r.saving_vs_rule_based_pct)
                .collect();
            s.sort_by(f64::total_cmp);
            (!s.is_empty()).then_some((k.name(), s))
        })
        .collect()
}

pub fn stats(rows: &[RouteResult]) -> Vec<SavingStats> {
    // A controller's routes with `flag` set.
    let count = |name: &str, flag: fn(&RouteResult) -> bool| {
        rows.iter()
            .filter(|r| r.controller == name && flag(r))
            .count()
    };
    savings_by_controller(rows)
        .into_iter()
        .map(|(name, s)| SavingStats {
            controller: name.to_string(),
            routes: s.len(),
            mean_pct: s.iter().sum::<f64>() / s.len() as f64,
            median_pct: quantile(&s, 0.5),
            p10_pct: quantile(&s, 0.1),
            p90_pct: quantile(&s, 0.9),
            min_pct: s[0],
            max_pct: s[s.len() - 1],
            balance_missed: count(name, |r| r.balance_missed),
            balance_out_of_reach: count(name, |r| r.balance_out_of_reach),
        })
        .collect()
}

/// The statistics as a terminal table.
pub fn table(stats: &[SavingStats]) -> String {
    let mut t = format!(
        "{:<14} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9}\n",
        "saving vs rb",
        "routes",
        "mean %",
        "median",
        "p10",
        "p90",
        "min",
        "max",
        "unbal.",
        "unreach."
    );
    for s in stats {
        t += &format!(
            "{:<14} {:>6} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>9} {:>9}\n",
            s.controller,
            s.routes,
            s.mean_pct,
            s.median_pct,
            s.p10_pct,
            s.p90_pct,
            s.min_pct,
            s.max_pct,
            s.balance_missed,
            s.balance_out_of_reach
        );
    }
    t
}

/// Writes `savings.csv`, `savings.json`, `savings.svg` and `savings.png` into `dir` when the
/// sweep has savings; returns the table (empty when there are none).
pub fn write(dir: &Path, rows: &[RouteResult]) -> anyhow::Result<String> {
    let st = stats(rows);
    if st.is_empty() {
        return Ok(String::new());
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    for s in &st {
        w.serialize(s)?;
    }
    write_text(
        &dir.join("savings.csv"),
        &String::from_utf8(w.into_inner()?)?,
    )?;
    write_text(
        &dir.join("savings.json"),
        &serde_json::to_string_pretty(&st)?,
    )?;
    let fig = SavingsFigure {
        series: savings_by_controller(rows),
    };
    for name in ["savings.svg", "savings.png"] {
        crate::plot::save(&dir.join(name), (900, 560), &fig)?;
    }
    Ok(table(&st))
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// One cumulative distribution per controller: the share of routes saving at most x %.
struct SavingsFigure {
    series: Vec<(&'static str, Vec<f64>)>,
}

impl Figure for SavingsFigure {
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), Err>
    where
        DB::ErrorType: 'static,
    {
        draw(root, &self.series)
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    series: &[(&'static str, Vec<f64>)],
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let all = series.iter().flat_map(|(_, s)| s.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let pad = 0.05 * (hi - lo);
    let routes = series.iter().map(|(_, s)| s.len()).max().unwrap_or(0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Fuel saved over rule-based per route (at ΔSoC = 0), {routes} routes"),
            ("sans-serif", 20),
        )
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d((lo - pad)..(hi + pad), 0.0..100.0)?;
    chart
        .configure_mesh()
        .x_desc("saving over rule-based, %")
        .y_desc("routes saving at most this, %")
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 14))
        .draw()?;
    for (i, (name, s)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        let n = s.len() as f64;
        let mut steps = vec![(lo - pad, 0.0)];
        for (j, &v) in s.iter().enumerate() {
            steps.push((v, j as f64 / n * 100.0));
            steps.push((v, (j + 1) as f64 / n * 100.0));
        }
        steps.push((hi + pad, 100.0));
        chart
            .draw_series(LineSeries::new(steps, c.stroke_width(2)))?
            .label(format!("{name} (median {:.1} %)", quantile(s, 0.5)))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&s, 0.5), 3.0);
        assert!((quantile(&s, 0.1) - 1.4).abs() < 1e-12);
        assert!((quantile(&s, 0.9) - 4.6).abs() < 1e-12);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn savings_are_per_controller_without_rule_based() {
        let row = |route: &str, c: &str, s: f64| RouteResult {
            route: route.into(),
            controller: c.into(),
            saving_vs_rule_based_pct: Some(s),
            ..Default::default()
        };
        let rows = vec![
            row("a", "rule-based", 0.0),
            row("a", "abc", 4.0),
            row("b", "rule-based", 0.0),
            row("b", "abc", 2.0),
            row("a", "dp", 5.0),
        ];
        let st = stats(&rows);
        assert_eq!(st.len(), 2);
        assert_eq!((st[0].controller.as_str(), st[0].routes), ("abc", 2));
        assert_eq!((st[0].mean_pct, st[0].median_pct), (3.0, 3.0));
        assert_eq!((st[1].controller.as_str(), st[1].routes), ("dp", 1));
        assert_eq!((st[0].balance_missed, st[0].balance_out_of_reach), (0, 0));
    }

    #[test]
    fn the_statistics_count_balances_out_of_reach_among_those_missed() {
        let row = |route: &str, c: &str, missed: bool, beyond: bool| RouteResult {
            route: route.into(),
            controller: c.into(),
            saving_vs_rule_based_pct: Some(1.0),
            balance_missed: missed,
            balance_out_of_reach: beyond,
            ..Default::default()
        };
        let rows = vec![
            row("a", "abc", true, true),
            row("b", "abc", true, false),
            row("c", "abc", false, false),
        ];
        let st = stats(&rows);
        assert_eq!((st[0].balance_missed, st[0].balance_out_of_reach), (2, 1));
        let t = table(&st);
        assert!(
            t.lines().next().unwrap().ends_with("unbal.  unreach."),
            "{t}"
        );
        assert!(
            t.lines().nth(1).unwrap().ends_with("        2         1"),
            "{t}"
        );
    }
}
