//! Fixed-size latency statistics: a log-linear histogram from 1 µs to ~1 s, so p50/p99 of a
//! long run cost constant memory and no allocation per sample.

/// Sub-buckets per power of two (relative resolution about 1/16 = 6 %).
const SUB: usize = 16;
/// Powers of two covered above 1 µs (2^20 µs ≈ 1.05 s).
const OCTAVES: usize = 21;
/// Bucket 0: below 1 µs; then `SUB` per octave; the last: 2^OCTAVES µs and above.
const BUCKETS: usize = SUB * OCTAVES + 2;
const OVERFLOW: usize = BUCKETS - 1;

/// A histogram of durations in seconds.
#[derive(Debug, Clone)]
pub struct Histogram {
    counts: [u64; BUCKETS],
    n: u64,
    max: f64,
    sum: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram.
    pub fn new() -> Self {
        Self {
            counts: [0; BUCKETS],
            n: 0,
            max: 0.0,
            sum: 0.0,
        }
    }

    fn bucket(seconds: f64) -> usize {
        let us = (seconds * 1e6).max(0.0);
        if us < 1.0 {
            return 0;
        }
        let octave = us.log2().floor() as usize;
        if octave >= OCTAVES {
            return OVERFLOW;
        }
        let base = (1u64 << octave) as f64;
        let sub = (((us - base) / base) * SUB as f64).floor() as usize;
        1 + octave * SUB + sub.min(SUB - 1)
    }

    fn upper_edge(bucket: usize) -> f64 {
        if bucket == 0 {
            return 1e-6;
        }
        if bucket == OVERFLOW {
            return f64::INFINITY;
        }
        let i = bucket - 1;
        let (octave, sub) = (i / SUB, i % SUB);
        let base = (1u64 << octave) as f64;
        (base + base * (sub + 1) as f64 / SUB as f64) * 1e-6
    }

    /// Records one duration, seconds. Non-finite values are ignored.
    pub fn record(&mut self, seconds: f64) {
        if !seconds.is_finite() {
            return;
        }
        self.counts[Self::bucket(seconds)] += 1;
        self.n += 1;
        self.sum += seconds;
        self.max = self.max.max(seconds);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Largest sample, seconds.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Mean, seconds.
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum / self.n as f64
        }
    }

    /// The `q`-quantile (0 ≤ q ≤ 1), as the upper edge of its bucket (an over-estimate by at
    /// most one bucket, ~6 %), capped at the maximum seen.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Self::upper_edge(b).min(self.max);
            }
        }
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_a_bucket() {
        let mut h = Histogram::new();
        for i in 1..=1000 {
            h.record(i as f64 * 1e-6); // 1 µs … 1 ms, uniform
        }
        let p50 = h.quantile(0.5);
        let p99 = h.quantile(0.99);
        assert!((500e-6..=500e-6 * 1.07).contains(&p50), "{p50}");
        assert!((990e-6..=1000e-6).contains(&p99), "{p99}");
        assert_eq!(h.count(), 1000);
        assert_eq!(h.max(), 1e-3);
    }

    #[test]
    fn extremes_do_not_panic() {
        let mut h = Histogram::new();
        for v in [0.0, 1e-9, 5.0, 1e9, f64::NAN, -1.0] {
            h.record(v);
        }
        assert_eq!(h.count(), 5);
        assert!(h.quantile(1.0) <= 1e9);
    }
}
