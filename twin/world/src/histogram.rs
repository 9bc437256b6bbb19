//! A fixed-memory log-linear histogram of times, for the percentiles of runs without an end:
//! its memory is set when it is made (about 50 KiB) and does not grow with the samples, so an
//! hour-long or endless real-time run reports the percentiles of all of it at a flat footprint.
//! A percentile is within 0.4 % of the sample it stands for; the maximum is exact.

use crate::report::Percentiles;

/// Sub-buckets per power of two (2^7): a bucket spans 1/128 of its octave, and its midpoint is
/// within 1/256 (0.4 %) of every value in it.
const SUB_BITS: u32 = 7;
/// The smallest octave kept, 2^-10 (about a nanosecond in microseconds); below it a sample
/// counts as zero.
const MIN_EXP: i32 = -10;
/// One past the largest octave, 2^40 (twelve days in microseconds); above it a sample counts
/// in the last bucket (and still as the maximum).
const MAX_EXP: i32 = 40;
const BUCKETS: usize = ((MAX_EXP - MIN_EXP) as usize) << SUB_BITS;

/// Counts of non-negative samples in log-linear buckets; recording allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    counts: Box<[u64]>,
    zeros: u64,
    n: u64,
    max: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram (its whole memory, allocated once).
    pub fn new() -> Self {
        Histogram {
            counts: vec![0; BUCKETS].into_boxed_slice(),
            zeros: 0,
            n: 0,
            max: 0.0,
        }
    }

    /// Counts `x`; a negative sample counts as zero, a NaN is not counted.
    pub fn record(&mut self, x: f64) {
        if x.is_nan() {
            return;
        }
        self.n += 1;
        // the maximum starts at zero, where a negative sample counts
        self.max = self.max.max(x);
        match bucket(x) {
            Some(i) => self.counts[i] += 1,
            None => self.zeros += 1,
        }
    }

    /// Samples counted.
    pub fn len(&self) -> u64 {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Forgets every sample, keeping the memory.
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.zeros = 0;
        self.n = 0;
        self.max = 0.0;
    }

    /// The sample of rank `round((n - 1) p)` in sorted order (as [`Percentiles::of`] picks),
    /// as its bucket's midpoint, never above the maximum.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((self.n - 1) as f64 * p.clamp(0.0, 1.0)).round() as u64;
        let mut seen = self.zeros;
        if rank < seen {
            return 0.0;
        }
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if rank < seen {
                return midpoint(i).min(self.max);
            }
        }
        self.max
    }

    /// p50, p99 and the exact maximum.
    pub fn percentiles(&self) -> Percentiles {
        if self.n == 0 {
            return Percentiles::default();
        }
        Percentiles {
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: self.max,
        }
    }
}

/// The bucket of `x` (not a NaN), or `None` when it counts as zero.
fn bucket(x: f64) -> Option<usize> {
    if x < f64::powi(2.0, MIN_EXP) {
        return None;
    }
    let bits = x.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i32 - 1023;
    if exp >= MAX_EXP {
        return Some(BUCKETS - 1);
    }
    let sub = ((bits >> (52 - SUB_BITS)) & ((1 << SUB_BITS) - 1)) as usize;
    Some((((exp - MIN_EXP) as usize) << SUB_BITS) | sub)
}

/// The middle of bucket `i`.
fn midpoint(i: usize) -> f64 {
    let exp = (i >> SUB_BITS) as i32 + MIN_EXP;
    let sub = (i & ((1 << SUB_BITS) - 1)) as f64;
    f64::powi(2.0, exp) * (1.0 + (sub + 0.5) / f64::from(1u32 << SUB_BITS))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn percentiles_are_within_half_a_percent_of_the_sorted_samples() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for n in [1usize, 2, 3, 10, 999, 100_000] {
            // latencies from 1 us to 100 ms, log-uniform, and some zeros
            let mut xs: Vec<f64> = (0..n)
                .map(|_| {
                    if rng.gen_bool(0.05) {
                        0.0
                    } else {
                        10f64.powf(rng.gen_range(0.0..5.0))
                    }
                })
                .collect();
            let mut h = Histogram::new();
            xs.iter().for_each(|&x| h.record(x));
            assert_eq!(h.len(), n as u64);
            let exact = Percentiles::of(&mut xs);
            let got = h.percentiles();
            for (e, g) in [(exact.p50, got.p50), (exact.p99, got.p99)] {
                assert!(
                    (g - e).abs() <= e * (1.0 / 256.0) + 1e-12,
                    "n {n}: {g} for {e}"
                );
            }
            assert_eq!(got.max, exact.max);
        }
    }

    #[test]
    fn zeros_negatives_nan_and_huge_samples_are_counted_safely() {
        let mut h = Histogram::new();
        assert_eq!(h.percentiles(), Percentiles::default());
        h.record(f64::NAN);
        assert!(h.is_empty());
        h.record(-3.0);
        h.record(0.0);
        h.record(1e300);
        assert_eq!(h.len(), 3);
        assert_eq!(h.quantile(0.0), 0.0);
        assert_eq!(h.quantile(0.5), 0.0);
        assert_eq!(h.percentiles().max, 1e300);
        assert!(h.quantile(1.0) > 1e12 && h.quantile(1.0) <= 1e300);
        h.clear();
        assert!(h.is_empty());
        h.record(5.0);
        assert!((h.quantile(0.5) - 5.0).abs() < 5.0 / 256.0);
        assert_eq!(h.percentiles().max, 5.0);
    }
}
