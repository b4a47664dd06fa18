//! Latency statistics: HDR histograms of durations and their percentiles (used by the
//! benchmark and by the co-simulation client's round-trip record).

use hdrhistogram::Histogram;
use serde::Serialize;

/// Percentiles of a latency histogram, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest sample.
    pub max_us: f64,
    /// Number of samples.
    pub samples: u64,
}

/// A histogram of durations in ns (1 ns … 60 s, 3 significant digits).
#[must_use]
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// Percentiles of `h`.
#[must_use]
pub fn latency(h: &Histogram<u64>) -> Latency {
    let q = |p: f64| h.value_at_quantile(p) as f64 / 1e3;
    Latency {
        p50_us: q(0.5),
        p90_us: q(0.9),
        p99_us: q(0.99),
        p999_us: q(0.999),
        max_us: h.max() as f64 / 1e3,
        samples: h.len(),
    }
}
