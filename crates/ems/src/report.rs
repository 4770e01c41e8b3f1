//! Reports of runs for people and tools: the fixed-width comparison table and CSV. User-facing
//! outputs give SoC in % and name the unit in the key (`soc_end_pct`); inside, SoC is a fraction.

use serde::Serialize;

use crate::summary::Summary;

/// Serde for a fraction that users read in %: written ×100, read ÷100.
pub mod pct {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(fraction: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(fraction * 100.0)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(f64::deserialize(d)? / 100.0)
    }
}

/// A fixed-width comparison table of summaries.
pub fn table(rows: &[Summary]) -> String {
    let mut s = format!(
        "{:<14} {:>9} {:>9} {:>8} {:>8} {:>10} {:>9} {:>9} {:>7}\n",
        "controller",
        "fuel g",
        "L/100km",
        "SoC0 %",
        "SoC1 %",
        "corr. g",
        "p99 ms",
        "max ms",
        "misses"
    );
    for r in rows {
        s += &format!(
            "{:<14} {:>9.1} {:>9.2} {:>8.2} {:>8.2} {:>10.1} {:>9.2} {:>9.2} {:>7}{}\n",
            r.controller,
            r.fuel_g,
            r.fuel_l_per_100km,
            r.soc_start * 100.0,
            r.soc_end * 100.0,
            r.fuel_corrected_g,
            r.latency_ms.p99,
            r.latency_ms.max,
            r.deadline_misses,
            if r.balance_out_of_reach() {
                "  |ΔSoC|>0.5% (out of reach)"
            } else if r.delta_soc_flag {
                "  |ΔSoC|>0.5%"
            } else {
                ""
            }
        );
    }
    s
}

/// SAE J1711-style charge correction: fuel against ΔSoC over runs from several initial SoCs on
/// the same route, fitted by least squares; the intercept is the fuel at ΔSoC = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct J1711 {
    /// Fuel at ΔSoC = 0, g.
    pub fuel_at_zero_g: f64,
    /// Fuel per unit ΔSoC, g (negative: charge left costs fuel).
    pub slope_g: f64,
    pub runs: usize,
    /// Spread of ΔSoC over the runs, unit SoC: below 10⁻⁴ the slope is not identifiable and the
    /// intercept is the runs' mean fuel.
    pub delta_soc_spread: f64,
    /// Whether ΔSoC = 0 lies within the runs' ΔSoC (or they all balance): otherwise the
    /// intercept is an extrapolation, which J1711 does not allow.
    pub brackets_zero: bool,
}

impl J1711 {
    /// Fits `runs` of (ΔSoC as a fraction, fuel g).
    pub fn fit(runs: &[(f64, f64)]) -> J1711 {
        let n = runs.len().max(1) as f64;
        let mx = runs.iter().map(|r| r.0).sum::<f64>() / n;
        let my = runs.iter().map(|r| r.1).sum::<f64>() / n;
        let sxx: f64 = runs.iter().map(|r| (r.0 - mx).powi(2)).sum();
        let sxy: f64 = runs.iter().map(|r| (r.0 - mx) * (r.1 - my)).sum();
        let (lo, hi) = runs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
                (a.min(r.0), b.max(r.0))
            });
        let spread = if runs.is_empty() { 0.0 } else { hi - lo };
        let slope = if spread < 1e-4 { 0.0 } else { sxy / sxx };
        J1711 {
            fuel_at_zero_g: my - slope * mx,
            slope_g: slope,
            runs: runs.len(),
            delta_soc_spread: spread,
            brackets_zero: spread < 1e-4 || (lo <= 0.0 && hi >= 0.0),
        }
    }
}

/// A comparison as a Markdown table: fuel, ΔSoC, fuel at ΔSoC = 0 (energy equivalence and, where
/// fitted, J1711), the gap to DP and the share of DP's saving over rule-based each controller
/// captures (when both are among the rows), and the replan latency.
pub fn markdown(rows: &[Summary], j1711: &[Option<J1711>]) -> String {
    let find = |name: &str| rows.iter().find(|r| r.controller == name);
    let dp = find("dp").map(|r| r.fuel_corrected_g);
    let rb = find("rule-based").map(|r| r.fuel_corrected_g);
    let mut s = String::from(
        "| controller | fuel g | SoC end % | ΔSoC %-pt | fuel at ΔSoC=0 g | J1711 g | vs DP | share of DP saving | replan p99 ms |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (i, r) in rows.iter().enumerate() {
        let j = match j1711.get(i).copied().flatten() {
            Some(j) if j.brackets_zero => format!("{:.1}", j.fuel_at_zero_g),
            Some(_) => "no bracket".to_string(),
            None => "–".to_string(),
        };
        let vs_dp = dp.map_or("–".to_string(), |d| {
            format!("{:+.2} %", (r.fuel_corrected_g / d - 1.0) * 100.0)
        });
        let share = match (dp, rb) {
            (Some(d), Some(b)) if b - d > 1e-9 => {
                format!("{:.0} %", (b - r.fuel_corrected_g) / (b - d) * 100.0)
            }
            _ => "–".to_string(),
        };
        s += &format!(
            "| {} | {:.1} | {:.2} | {:+.2}{} | {:.1} | {j} | {vs_dp} | {share} | {:.1} |\n",
            r.controller,
            r.fuel_g,
            r.soc_end * 100.0,
            (r.soc_end - r.soc_start) * 100.0,
            if r.balance_out_of_reach() {
                " ⚠ out of reach"
            } else if r.delta_soc_flag {
                " ⚠"
            } else {
                ""
            },
            r.fuel_corrected_g,
            r.latency_ms.p99
        );
    }
    s
}

/// One CSV line of a summary (units in the column names).
#[derive(Serialize)]
struct CsvRow<'a> {
    controller: &'a str,
    distance_m: f64,
    duration_s: f64,
    fuel_g: f64,
    fuel_l_per_100km: f64,
    soc_start_pct: f64,
    soc_end_pct: f64,
    fuel_corrected_g: f64,
    latency_p50_ms: f64,
    latency_p99_ms: f64,
    latency_max_ms: f64,
    deadline_misses: usize,
}

/// Summaries as CSV, a header line and one line per run.
pub fn csv(rows: &[Summary]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(CsvRow {
            controller: &r.controller,
            distance_m: r.distance_m,
            duration_s: r.duration_s,
            fuel_g: r.fuel_g,
            fuel_l_per_100km: r.fuel_l_per_100km,
            soc_start_pct: r.soc_start * 100.0,
            soc_end_pct: r.soc_end * 100.0,
            fuel_corrected_g: r.fuel_corrected_g,
            latency_p50_ms: r.latency_ms.p50,
            latency_p99_ms: r.latency_ms.p99,
            latency_max_ms: r.latency_ms.max,
            deadline_misses: r.deadline_misses,
        })
        .expect("a summary serialises to CSV");
    }
    let bytes = w.into_inner().expect("writing to memory cannot fail");
    String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::Latency;

    fn summary() -> Summary {
        Summary {
            controller: "abc".into(),
            distance_m: 6000.0,
            duration_s: 300.0,
            fuel_g: 150.0,
            fuel_l_per_100km: 3.3,
            soc_start: 0.6,
            soc_end: 0.615,
            fuel_corrected_g: 148.0,
            delta_soc_flag: true,
            soc_end_reach: None,
            latency_ms: Latency {
                p50: 1.0,
                p99: 2.0,
                max: 3.0,
            },
            deadline_ms: 2500.0,
            deadline_misses: 0,
            evaluations_per_replan: 1000.0,
        }
    }

    #[test]
    fn json_and_csv_give_soc_in_percent_and_say_so() {
        let s = summary();
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["soc_start_pct"], 60.0);
        assert!((v["soc_end_pct"].as_f64().unwrap() - 61.5).abs() < 1e-9);
        assert!(v.get("soc_start").is_none());
        let back: Summary = serde_json::from_value(v).unwrap();
        assert!((back.soc_end - 0.615).abs() < 1e-12);
        let csv = csv(&[s]);
        let mut lines = csv.lines();
        let header: Vec<_> = lines.next().unwrap().split(',').collect();
        let row: Vec<_> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(col("soc_start_pct"), "60.0");
        assert_eq!(col("controller"), "abc");
        assert_eq!(col("fuel_g"), "150.0");
    }

    #[test]
    fn j1711_recovers_a_known_line_and_the_markdown_shares_add_up() {
        let j = J1711::fit(&[(-0.02, 110.0), (0.0, 100.0), (0.03, 85.0)]);
        assert!((j.fuel_at_zero_g - 100.0).abs() < 1e-9 && (j.slope_g + 500.0).abs() < 1e-9);
        let flat = J1711::fit(&[(0.0, 100.0), (0.0, 102.0)]);
        assert_eq!((flat.fuel_at_zero_g, flat.slope_g), (101.0, 0.0));
        assert!(j.brackets_zero && flat.brackets_zero);
        let one_sided = J1711::fit(&[(0.02, 90.0), (0.03, 85.0)]);
        assert!(!one_sided.brackets_zero);
        assert!(markdown(&[summary()], &[Some(one_sided)]).contains("no bracket"));
        let mk = |name: &str, g: f64| Summary {
            controller: name.into(),
            fuel_corrected_g: g,
            soc_end: 0.6,
            delta_soc_flag: false,
            soc_end_reach: None,
            ..summary()
        };
        let t = markdown(
            &[mk("rule-based", 200.0), mk("abc", 181.0), mk("dp", 180.0)],
            &[None, Some(j), None],
        );
        assert!(
            t.contains("| abc | 150.0 | 60.00 | +0.00 | 181.0 | 100.0 | +0.56 % | 95 % |"),
            "{t}"
        );
        assert!(
            t.contains("| dp |") && t.contains("| +0.00 % | 100 % |"),
            "{t}"
        );
        assert!(t.contains("| rule-based |") && t.contains("| 0 % |"), "{t}");
    }

    #[test]
    fn the_table_flags_runs_off_charge_balance() {
        let t = table(&[summary()]);
        assert!(t.contains("|ΔSoC|>0.5%"), "{t}");
        assert!(t.contains("61.50"), "{t}");
        assert!(!t.contains("out of reach"), "{t}");
    }

    #[test]
    fn the_tables_tell_a_balance_out_of_reach_from_one_missed() {
        use crate::charge_reach::SocReach;
        let within = Summary {
            soc_end_reach: Some(SocReach {
                lowest: 0.2,
                highest: 0.8,
            }),
            ..summary()
        };
        // Full generation on every segment ends at 20 %, far below the 60 % start.
        let beyond = Summary {
            soc_end: 0.2,
            soc_end_reach: Some(SocReach {
                lowest: 0.1,
                highest: 0.2,
            }),
            ..summary()
        };
        assert!(!within.balance_out_of_reach() && beyond.balance_out_of_reach());
        let t = table(&[within.clone(), beyond.clone()]);
        assert_eq!(t.matches("(out of reach)").count(), 1, "{t}");
        assert!(
            t.lines()
                .nth(2)
                .unwrap()
                .ends_with("|ΔSoC|>0.5% (out of reach)"),
            "{t}"
        );
        let m = markdown(&[within, beyond.clone()], &[None, None]);
        assert_eq!(m.matches("⚠ out of reach").count(), 1, "{m}");
        let v = serde_json::to_value(&beyond).unwrap();
        assert_eq!(v["soc_end_reach"]["highest_pct"], 20.0);
        let back: Summary = serde_json::from_value(v).unwrap();
        assert_eq!(back, beyond);
        // A summary written before the field existed still reads.
        let mut old = serde_json::to_value(summary()).unwrap();
        assert!(old.get("soc_end_reach").is_none());
        old.as_object_mut().unwrap().remove("soc_end_reach");
        assert_eq!(serde_json::from_value::<Summary>(old).unwrap(), summary());
    }
}
