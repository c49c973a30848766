//! The seeded random numbers of everything reproducible in wholearm: family instances, injected faults, the soak.
//! One generator, so that "instance k of seed s" means the same draws in every crate, shard and machine.

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast, and stable across versions and platforms.
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator for instance `k` of a family with `seed`.
    pub fn new(seed: u64, k: usize) -> Self {
        SplitMix64(seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u = self.unit().max(f64::MIN_POSITIVE);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.unit()).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generator_is_uniform_and_reproducible() {
        let mut a = SplitMix64::new(7, 3);
        let mut b = SplitMix64::new(7, 3);
        let xs: Vec<f64> = (0..10_000).map(|_| a.unit()).collect();
        assert!(xs.iter().zip((0..10_000).map(|_| b.unit())).all(|(x, y)| *x == y));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.01 && xs.iter().all(|x| (0.0..1.0).contains(x)));
        assert_ne!(SplitMix64::new(7, 4).unit(), SplitMix64::new(7, 3).unit());
    }
}
