//! Fixed-bucket latency histogram (no allocation): 50 µs buckets up to 5 ms, then overflow.

use core::fmt;

/// Width of one bucket (ns).
pub const BUCKET_NS: u64 = 50_000;
/// Number of regular buckets (the last bucket collects everything ≥ `BUCKETS × BUCKET_NS`).
pub const BUCKETS: usize = 100;

/// Latency histogram.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct LatencyHistogram {
    counts: [u64; BUCKETS + 1],
    n: u64,
    sum_ns: u128,
    max_ns: u64,
    min_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            counts: [0; BUCKETS + 1],
            n: 0,
            sum_ns: 0,
            max_ns: 0,
            min_ns: u64::MAX,
        }
    }
}

impl LatencyHistogram {
    /// Record one latency.
    pub fn record(&mut self, ns: u64) {
        let b = ((ns / BUCKET_NS) as usize).min(BUCKETS);
        self.counts[b] += 1;
        self.n += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
        self.min_ns = self.min_ns.min(ns);
    }
    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// Largest sample (ns), 0 when empty.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }
    /// Mean (ns), 0 when empty.
    pub fn mean_ns(&self) -> u64 {
        if self.n == 0 {
            0
        } else {
            (self.sum_ns / u128::from(self.n)) as u64
        }
    }
    /// Upper edge of the bucket holding quantile `q` in [0, 1] (ns); the max for the overflow bucket.
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let target = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut acc = 0;
        for (i, c) in self.counts.iter().enumerate() {
            acc += c;
            if acc >= target {
                return if i == BUCKETS {
                    self.max_ns
                } else {
                    ((i as u64 + 1) * BUCKET_NS).min(self.max_ns)
                };
            }
        }
        self.max_ns
    }
}

impl fmt::Debug for LatencyHistogram {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "LatencyHistogram({self})")
    }
}

impl fmt::Display for LatencyHistogram {
    /// One line: count, min, mean, p50, p99, p99.9, max in µs.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.n == 0 {
            return write!(f, "n=0");
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        write!(
            f,
            "n={} min={:.1}us mean={:.1}us p50<={:.0}us p99<={:.0}us p99.9<={:.0}us max={:.1}us",
            self.n,
            us(self.min_ns),
            us(self.mean_ns()),
            us(self.quantile_ns(0.5)),
            us(self.quantile_ns(0.99)),
            us(self.quantile_ns(0.999)),
            us(self.max_ns)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_bucket_edges() {
        let mut h = LatencyHistogram::default();
        for i in 0..100u64 {
            h.record(i * 10_000); // 0 .. 990 µs
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.max_ns(), 990_000);
        assert_eq!(h.quantile_ns(0.5), 500_000);
        assert_eq!(h.quantile_ns(1.0), 990_000);
        h.record(60_000_000);
        assert_eq!(h.quantile_ns(1.0), 60_000_000);
    }
}
