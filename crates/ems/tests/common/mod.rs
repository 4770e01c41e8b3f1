//! What several of these tests build their routes from.

use hev_model::Segment;

/// A 50 m segment ending at `kmh` (coasting allowed up to 3 m/s above it) on `grade`, with a
/// stop of `dwell_s` s at its end.
pub fn segment(grade: f64, kmh: f64, dwell_s: f64) -> Segment {
    Segment {
        length_m: 50.0,
        grade,
        target_speed_mps: kmh / 3.6,
        max_speed_mps: kmh / 3.6 + 3.0,
        coast: true,
        dwell_s,
    }
}
