//! Latency histograms for the cycle: no allocation after creation.
//!
//! The distribution is kept by the `hdrhistogram` crate (HdrHistogram's
//! Rust port): values from 1 ns to 2⁴⁰ ns (about 18 min) with two
//! significant digits, so a reported percentile is within 1 % of the true
//! value; larger values are counted at the top of the range. The range is
//! fixed and auto-resizing off, so recording never allocates: checked by
//! `tests/no_alloc.rs` (`hdrhistogram_record_after_creation`: no
//! allocation in 100 000 records, a quantile and a reset, and
//! `histogram_record_does_not_allocate` for this type). Creating one does
//! allocate (its counts, about 35 kB), so the cycle [`reset`](Histogram::reset)s
//! its window's histograms rather than making new ones.
//!
//! Beside it the exact count, sum, minimum and maximum are kept (the
//! crate's own are those of its buckets). Negative values count as 0.
use hdrhistogram::Histogram as Hdr;

/// Smallest value told apart, ns.
const LOWEST_NS: u64 = 1;
/// Largest value kept, ns (larger ones count as this).
const HIGHEST_NS: u64 = 1 << 40;
/// Significant decimal digits of the buckets.
const SIGFIG: u8 = 2;

/// A histogram of non-negative durations in ns.
#[derive(Clone)]
pub struct Histogram {
    hdr: Hdr<u64>,
    n: u64,
    sum_ns: i128,
    min_ns: i64,
    max_ns: i64,
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram")
            .field("n", &self.n)
            .field("mean_ns", &self.mean_ns())
            .field("max_ns", &self.max_ns)
            .finish()
    }
}

impl Default for Histogram {
    fn default() -> Self {
        let mut hdr =
            Hdr::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGFIG).expect("constant, valid bounds");
        hdr.auto(false);
        Self {
            hdr,
            n: 0,
            sum_ns: 0,
            min_ns: i64::MAX,
            max_ns: 0,
        }
    }
}

impl Histogram {
    /// Record one value, ns (negative values count as 0).
    pub fn record(&mut self, v_ns: i64) {
        let v = v_ns.max(0);
        self.hdr.saturating_record(v as u64);
        self.n += 1;
        self.sum_ns += v as i128;
        self.min_ns = self.min_ns.min(v);
        self.max_ns = self.max_ns.max(v);
    }

    /// Values recorded.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Largest value, ns.
    pub fn max_ns(&self) -> i64 {
        self.max_ns
    }

    /// Mean, ns (0 when empty).
    pub fn mean_ns(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.n as f64
        }
    }

    /// The `q`-quantile (0…1), ns: the upper edge of its bucket, capped at the max.
    pub fn quantile_ns(&self, q: f64) -> i64 {
        if self.n == 0 {
            return 0;
        }
        let v = self.hdr.value_at_quantile(q.clamp(0.0, 1.0));
        i64::try_from(v).unwrap_or(i64::MAX).min(self.max_ns)
    }

    /// Forget everything, keeping the counts' memory (no allocation).
    pub fn reset(&mut self) {
        self.hdr.reset();
        self.n = 0;
        self.sum_ns = 0;
        self.min_ns = i64::MAX;
        self.max_ns = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_a_hundredth() {
        let mut h = Histogram::default();
        for v in 1..=10_000 {
            h.record(v * 100);
        }
        let p50 = h.quantile_ns(0.5) as f64;
        let p99 = h.quantile_ns(0.99) as f64;
        assert!((p50 / 500_000.0 - 1.0).abs() <= 0.01, "{p50}");
        assert!((p99 / 990_000.0 - 1.0).abs() <= 0.01, "{p99}");
        assert_eq!(h.quantile_ns(1.0), 1_000_000);
        assert_eq!(h.count(), 10_000);
        assert!((h.mean_ns() - 500_050.0).abs() < 1e-6);
    }

    #[test]
    fn small_negative_and_huge_values_and_reset() {
        let mut h = Histogram::default();
        for v in [-5, 0, 3, 7] {
            h.record(v);
        }
        assert_eq!(h.quantile_ns(0.5), 0, "-5 and 0 count as 0");
        assert_eq!(h.quantile_ns(0.75), 3, "small values are exact");
        assert_eq!((h.count(), h.max_ns()), (4, 7));
        h.record(1 << 50);
        assert_eq!(h.max_ns(), 1 << 50, "the exact max is kept");
        let top = h.quantile_ns(1.0) as f64;
        assert!((top / (1u64 << 40) as f64 - 1.0).abs() <= 0.01, "{top}");
        h.reset();
        assert_eq!((h.count(), h.quantile_ns(0.5), h.mean_ns()), (0, 0, 0.0));
        h.record(42);
        assert_eq!((h.quantile_ns(0.5), h.max_ns()), (42, 42));
    }
}
