//! Fixed-size latency histograms for the cycle: no allocation after creation.
//!
//! Log-linear buckets (8 per power of two, so a reported percentile is within
//! 12.5 % of the true value) over 1 ns … 2⁴⁰ ns, plus exact count, sum, min and
//! max. Recording is a few integer operations, cheap enough for every cycle.

const SUB: usize = 8;
const OCTAVES: usize = 41;
const BUCKETS: usize = OCTAVES * SUB;

/// A histogram of non-negative durations in ns.
#[derive(Clone)]
pub struct Histogram {
    counts: [u32; BUCKETS],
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
        Self {
            counts: [0; BUCKETS],
            n: 0,
            sum_ns: 0,
            min_ns: i64::MAX,
            max_ns: 0,
        }
    }
}

fn bucket(v: u64) -> usize {
    if v < SUB as u64 {
        return v as usize;
    }
    let octave = 63 - v.leading_zeros() as usize; // ≥ 3
    let mantissa = ((v >> (octave - 3)) & 0b111) as usize;
    ((octave - 2) * SUB + mantissa).min(BUCKETS - 1)
}

fn bucket_upper(i: usize) -> u64 {
    if i < SUB {
        return i as u64;
    }
    let octave = i / SUB + 2;
    let mantissa = (i % SUB) as u64;
    ((SUB as u64 + mantissa + 1) << (octave - 3)) - 1
}

impl Histogram {
    /// Record one value, ns (negative values count as 0).
    pub fn record(&mut self, v_ns: i64) {
        let v = v_ns.max(0);
        self.counts[bucket(v as u64)] = self.counts[bucket(v as u64)].saturating_add(1);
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
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c as u64;
            if seen >= rank {
                return (bucket_upper(i) as i64).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// Forget everything.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_monotonic_and_cover_their_values() {
        let mut last = 0;
        for v in (0..100_000u64).chain([1 << 20, 1 << 30, (1 << 39) + 5]) {
            let b = bucket(v);
            assert!(b >= last || v < 100_000, "{v}");
            assert!(
                bucket_upper(b) >= v,
                "{v} above bucket {b} upper {}",
                bucket_upper(b)
            );
            if b > 0 {
                assert!(bucket_upper(b - 1) < v, "{v}");
            }
            last = b;
        }
    }

    #[test]
    fn quantiles_are_within_an_eighth() {
        let mut h = Histogram::default();
        for v in 1..=10_000 {
            h.record(v * 100);
        }
        let p50 = h.quantile_ns(0.5) as f64;
        let p99 = h.quantile_ns(0.99) as f64;
        assert!((p50 / 500_000.0 - 1.0).abs() <= 0.125, "{p50}");
        assert!((p99 / 990_000.0 - 1.0).abs() <= 0.125, "{p99}");
        assert_eq!(h.quantile_ns(1.0), 1_000_000);
        assert_eq!(h.count(), 10_000);
        assert!((h.mean_ns() - 500_050.0).abs() < 1e-6);
    }
}
