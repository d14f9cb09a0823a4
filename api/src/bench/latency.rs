//! A latency histogram that many tasks record into at once: fixed 10 µs
//! buckets, allocated up front so that recording allocates nothing (a memory
//! benchmark must not measure its own samples).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Latencies in 10 µs buckets up to 100 ms (one more for anything slower),
/// allocated and touched up front so recording them grows no memory.
pub(super) struct Histogram(Vec<AtomicU64>);

pub(super) const BUCKET_US: u64 = 10;
const BUCKETS: usize = 10_000;

impl Histogram {
    pub(super) fn new() -> Self {
        Self((0..=BUCKETS).map(|_| AtomicU64::new(0)).collect())
    }

    pub(super) fn record(&self, d: Duration) {
        let b = ((d.as_micros() as u64) / BUCKET_US).min(BUCKETS as u64) as usize;
        self.0[b].fetch_add(1, Ordering::Relaxed);
    }

    pub(super) fn sum(histograms: &[Histogram]) -> Self {
        let total = |i: usize| {
            histograms
                .iter()
                .map(|h| h.0[i].load(Ordering::Relaxed))
                .sum()
        };
        Self((0..=BUCKETS).map(|i| AtomicU64::new(total(i))).collect())
    }

    pub(super) fn count(&self) -> u64 {
        self.0.iter().map(|b| b.load(Ordering::Relaxed)).sum()
    }

    /// The `q` quantile's bucket's upper edge, ms (nearest rank).
    pub(super) fn quantile_ms(&self, q: f64) -> f64 {
        let n = self.count();
        let rank = ((q * n as f64).ceil() as u64).clamp(1, n.max(1));
        let mut seen = 0;
        for (i, b) in self.0.iter().enumerate() {
            seen += b.load(Ordering::Relaxed);
            if seen >= rank {
                return ((i as u64 + 1) * BUCKET_US) as f64 / 1e3;
            }
        }
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_bucket_upper_edges() {
        let h = Histogram::new();
        for ms in 1..=100 {
            h.record(Duration::from_millis(ms));
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.quantile_ms(0.5), 50.01);
        assert_eq!(h.quantile_ms(0.99), 99.01);
        let both = Histogram::sum(&[Histogram::new(), h]);
        assert_eq!(both.count(), 100);
    }
}
