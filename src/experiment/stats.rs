//! Success rates with their uncertainty.

use serde::Serialize;

/// `k` successes of `n` runs, with the 95 % Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    pub successes: usize,
    pub runs: usize,
    pub rate: f64,
    /// 95 % Wilson interval `[low, high]` of the success probability.
    pub wilson95: [f64; 2],
}

impl Rate {
    pub fn new(successes: usize, runs: usize) -> Rate {
        Rate {
            successes,
            runs,
            rate: if runs == 0 { 0.0 } else { successes as f64 / runs as f64 },
            wilson95: wilson(successes, runs, 1.959_963_984_540_054),
        }
    }
}

impl std::fmt::Display for Rate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}/{} ({:.0} %, 95 % CI {:.0}-{:.0} %)",
            self.successes,
            self.runs,
            100.0 * self.rate,
            100.0 * self.wilson95[0],
            100.0 * self.wilson95[1]
        )
    }
}

/// Wilson score interval of `k` successes in `n` trials at normal quantile `z`; `[0, 1]` for
/// no trials.
pub fn wilson(k: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Minimum, median and maximum of `v` (None when empty).
pub fn min_median_max(v: &[f64]) -> Option<[f64; 3]> {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| [v[0], v[v.len() / 2], v[v.len() - 1]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // Brown, Cai & DasGupta (2001) / any statistics table: 8 of 10 -> [0.490, 0.943];
        // 3 of 10 -> [0.108, 0.603]; 0 of 20 -> [0, 0.161]; 20 of 20 -> [0.839, 1].
        let z = 1.959_963_984_540_054;
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 5e-4 && (a[1] - b[1]).abs() < 5e-4;
        assert!(close(wilson(8, 10, z), [0.4902, 0.9433]), "{:?}", wilson(8, 10, z));
        assert!(close(wilson(3, 10, z), [0.1078, 0.6032]), "{:?}", wilson(3, 10, z));
        assert!(close(wilson(0, 20, z), [0.0, 0.1611]), "{:?}", wilson(0, 20, z));
        assert!(close(wilson(20, 20, z), [0.8389, 1.0]), "{:?}", wilson(20, 20, z));
        assert_eq!(wilson(0, 0, z), [0.0, 1.0]);
        let r = Rate::new(8, 10);
        assert_eq!(r.to_string(), "8/10 (80 %, 95 % CI 49-94 %)");
    }

    #[test]
    fn medians() {
        assert_eq!(min_median_max(&[3.0, 1.0, 2.0, f64::NAN]), Some([1.0, 2.0, 3.0]));
        assert_eq!(min_median_max(&[]), None);
    }
}
