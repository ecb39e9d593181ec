//! Percentiles, one rule everywhere (run reports, the runtime's bench, the criterion benches'
//! percentile tables): the nearest rank, element `round((n - 1) q)` of the sorted samples, so
//! `q = 0` is the minimum, `q = 1` the maximum and `q = 0.5` the median of an odd count. For
//! a real-time loop that must not sort or grow, [`Histogram`] keeps fixed bins.

/// Index of the `q` quantile (clamped to [0, 1]) among `n > 0` sorted samples.
pub fn rank(n: usize, q: f64) -> usize {
    ((n.saturating_sub(1)) as f64 * q.clamp(0.0, 1.0)).round() as usize
}

/// The `q` quantile of `sorted` (ascending); 0 for no data.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() { 0.0 } else { sorted[rank(sorted.len(), q)] }
}

/// The `q` quantile of `sorted` (ascending); 0 for no data.
pub fn percentile_u64(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() { 0 } else { sorted[rank(sorted.len(), q)] }
}

/// Sorts `samples` and gives their p50, p99 and maximum.
pub fn p50_p99_max(samples: &mut [f64]) -> [f64; 3] {
    samples.sort_by(f64::total_cmp);
    [percentile(samples, 0.5), percentile(samples, 0.99), percentile(samples, 1.0)]
}

/// Non-negative samples in fixed bins of width `bin` (allocated once, no allocation per sample):
/// a quantile is the upper edge of its bin (at most the largest sample), so it is within one
/// bin width above the exact one. Samples past the last bin count in it.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Vec<u32>,
    bin: u64,
    n: u64,
    max: u64,
}

impl Histogram {
    /// `n_bins` bins of width `bin` (> 0).
    pub fn new(bin: u64, n_bins: usize) -> Histogram {
        Histogram { bins: vec![0; n_bins.max(1)], bin: bin.max(1), n: 0, max: 0 }
    }

    /// Adds one sample.
    pub fn add(&mut self, x: u64) {
        let i = ((x / self.bin) as usize).min(self.bins.len() - 1);
        self.bins[i] += 1;
        self.n += 1;
        self.max = self.max.max(x);
    }

    /// Samples added.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Largest sample (0 for none).
    pub fn max(&self) -> u64 {
        self.max
    }

    /// The `q` quantile: the upper edge of the bin holding the sample of rank `ceil(q n)`, at
    /// most the largest sample; 0 for none.
    pub fn quantile(&self, q: f64) -> u64 {
        let want = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &c) in self.bins.iter().enumerate() {
            seen += c as u64;
            if seen >= want {
                return ((i as u64 + 1) * self.bin).min(self.max);
            }
        }
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_on_small_sets() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!([percentile(&s, 0.0), percentile(&s, 0.5), percentile(&s, 1.0)], [1.0, 3.0, 5.0]);
        assert_eq!(percentile(&s, 0.99), 5.0);
        assert_eq!(percentile(&[], 0.5), 0.0);
        assert_eq!(percentile_u64(&[7, 9], 0.5), 9, "round((2 - 1) 0.5) = 1");
        assert_eq!(p50_p99_max(&mut [3.0, 1.0, 2.0]), [2.0, 3.0, 3.0]);
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 51.0); // round(99 * 0.5) = 50 (index) -> 51
        assert_eq!(percentile(&v, 0.99), 99.0); // round(98.01) = 98 -> 99
    }

    /// Quantiles against a sorted list (the oracle), to the bin width.
    #[test]
    fn histogram_quantiles_match_the_sorted_samples() {
        let mut h = Histogram::new(100_000, 10_000);
        let mut xs: Vec<u64> = (0..1000u64).map(|k| (k * 7919) % 25_000_000 + 1_000_000).collect();
        xs.iter().for_each(|&x| h.add(x));
        xs.sort();
        for q in [0.5, 0.99] {
            let exact = xs[((q * 1000.0) as usize).min(999) - 1];
            assert!(h.quantile(q).abs_diff(exact) <= 100_000, "q {q}: {} vs {exact}", h.quantile(q));
        }
        h.add(5_000_000_000);
        assert_eq!((h.max(), h.count()), (5_000_000_000, 1001), "a sample past the last bin still counts as the max");
    }
}
