//! Latency and sample statistics shared by runs, benchmarks, the soak and review: one definition of a percentile.

/// p50, p99, p99.9 and max of a sample, in the sample's units (sorts it).
pub fn percentiles(samples: &mut [f64]) -> [f64; 4] {
    if samples.is_empty() {
        return [f64::NAN; 4];
    }
    samples.sort_by(f64::total_cmp);
    let at = |p: f64| samples[((samples.len() - 1) as f64 * p).round() as usize];
    [at(0.5), at(0.99), at(0.999), samples[samples.len() - 1]]
}

/// [`percentiles`] of durations in seconds, reported in µs (all 0 for no samples, as in reports and JSON).
pub fn percentiles_us(samples: &mut [f64]) -> [f64; 4] {
    percentiles(samples).map(|v| if v.is_finite() { v * 1e6 } else { 0.0 })
}

/// The Wilson score interval of a success rate: `passed` of `runs` trials, at z standard deviations (1.96 for
/// 95 %), as (low, high) in [0, 1]. Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or
/// `runs` successes (Wilson 1927; Brown, Cai & DasGupta 2001 recommend it for small samples). No runs: (0, 1).
pub fn wilson(passed: usize, runs: usize, z: f64) -> (f64, f64) {
    if runs == 0 {
        return (0.0, 1.0);
    }
    let n = runs as f64;
    let p = passed.min(runs) as f64 / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// z of a two-sided 95 % interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// One bin of a success rate over a varied quantity: its range, its trials and successes, and the rate's Wilson
/// 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RateBin {
    /// The bin's range of the quantity, [low, high) (the last bin of a set includes its high end).
    pub range: (f64, f64),
    /// Trials whose value falls in it.
    pub runs: usize,
    /// Of them, the successes.
    pub passed: usize,
    /// The Wilson 95 % interval of passed / runs ((0, 1) for an empty bin).
    pub interval: (f64, f64),
}

impl RateBin {
    /// The bin [low, high) with `passed` of `runs` successes.
    pub fn new(range: (f64, f64), passed: usize, runs: usize) -> RateBin {
        RateBin { range, runs, passed, interval: wilson(passed, runs, Z95) }
    }

    /// passed / runs (NaN for an empty bin).
    pub fn rate(&self) -> f64 {
        self.passed as f64 / self.runs as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values from Newcombe (1998), Table I, method 3 (the score interval): 81/263 → 0.2553–0.3662, 15/148 →
    /// 0.0624–0.1605, 0/20 → 0–0.1611, 1/29 → 0.0061–0.1718.
    #[test]
    fn wilson_intervals_match_published_values() {
        for (k, n, lo, hi) in
            [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)]
        {
            let (l, h) = wilson(k, n, Z95);
            assert!((l - lo).abs() < 5e-5 && (h - hi).abs() < 5e-5, "{k}/{n}: {l:.4}–{h:.4}, published {lo}–{hi}");
        }
        let (l, h) = wilson(20, 20, Z95);
        assert!(h == 1.0 && (l - 0.8389).abs() < 5e-5, "{l}");
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
    }

    #[test]
    fn percentiles_of_a_ramp() {
        let mut v: Vec<f64> = (0..1001).map(f64::from).collect();
        v.reverse();
        assert_eq!(percentiles(&mut v), [500.0, 990.0, 999.0, 1000.0]);
    }
}
