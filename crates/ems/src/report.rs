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
            if r.delta_soc_flag {
                "  |ΔSoC|>0.5%"
            } else {
                ""
            }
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
    fn the_table_flags_runs_off_charge_balance() {
        let t = table(&[summary()]);
        assert!(t.contains("|ΔSoC|>0.5%"), "{t}");
        assert!(t.contains("61.50"), "{t}");
    }
}
