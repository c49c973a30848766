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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_ramp() {
        let mut v: Vec<f64> = (0..1001).map(f64::from).collect();
        v.reverse();
        assert_eq!(percentiles(&mut v), [500.0, 990.0, 999.0, 1000.0]);
    }
}
