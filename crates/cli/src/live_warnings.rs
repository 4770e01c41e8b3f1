//! The live loop's warnings on stderr, limited in rate: a flood of bad input is counted in full
//! (the run's stats) and recorded, but printed only in part, so that printing cannot become the
//! loop's work (300 000 garbage lines made 32 MB of stderr, one write each). A token bucket over
//! wall time, as journald limits a service: a burst at once, then a steady rate; the next warning
//! printed says how many were held back before it.

use std::time::Instant;

/// Warnings printed at once before the rate applies.
pub const BURST: f64 = 100.0;
/// Warnings printed per second after the burst.
pub const PER_SECOND: f64 = 10.0;

/// Which warnings are printed.
#[derive(Debug, Clone)]
pub struct WarningLimit {
    /// Warnings that may be printed now (at most [`BURST`]).
    tokens: f64,
    /// When the last warning came.
    last: Option<Instant>,
    /// Warnings held back since the last one printed.
    held: u64,
}

impl Default for WarningLimit {
    fn default() -> Self {
        WarningLimit {
            tokens: BURST,
            last: None,
            held: 0,
        }
    }
}

impl WarningLimit {
    /// Whether a warning that comes at `now` is printed: if so, how many were held back before
    /// it (None: this one is held back).
    pub fn admit(&mut self, now: Instant) -> Option<u64> {
        if let Some(last) = self.last {
            let refill = now.saturating_duration_since(last).as_secs_f64() * PER_SECOND;
            self.tokens = (self.tokens + refill).min(BURST);
        }
        self.last = Some(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            Some(std::mem::take(&mut self.held))
        } else {
            self.held += 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_flood_is_printed_as_a_burst_then_at_the_rate_each_saying_what_it_held_back() {
        let mut limit = WarningLimit::default();
        let t0 = Instant::now();
        let shown = (0..1000).filter(|_| limit.admit(t0).is_some()).count();
        assert_eq!(shown, BURST as usize);
        // A second later the rate has made room for ten: the first says 900 came before it.
        let t1 = t0 + Duration::from_secs(1);
        assert_eq!(limit.admit(t1), Some(900));
        let more = (0..100).filter(|_| limit.admit(t1).is_some()).count();
        assert_eq!(more, PER_SECOND as usize - 1);
        // After a quiet spell the whole burst is back, never more.
        let t2 = t1 + Duration::from_secs(3600);
        let after = (0..1000).filter(|_| limit.admit(t2).is_some()).count();
        assert_eq!(after, BURST as usize);
    }
}
