//! The seeded random numbers of everything reproducible in wholearm: family instances, injected faults, the soak.
//! One generator, so that "instance k of seed s" means the same draws in every crate, shard and machine.

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast, and stable across versions and platforms.
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator for instance `k` of a family with `seed`.
    pub fn new(seed: u64, k: usize) -> Self {
        SplitMix64(seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
    }

    /// A generator for draw `redraw` (from 1) of instance `k` of a family with `seed`, when its first draw
    /// ([`SplitMix64::new`]) could not be used: the state mixed from all three by the generator's own output
    /// function. [`SplitMix64::new`]'s streams for one seed start a multiple of the increment apart, so for some
    /// seeds one instance's stream runs on into another's; a redraw that stepped further along its own stream
    /// could repeat another instance's draws, and one from a mixed state does not.
    pub fn redraw(seed: u64, k: usize, redraw: usize) -> Self {
        let a = SplitMix64(seed).next_u64();
        let b = SplitMix64(a ^ k as u64).next_u64();
        SplitMix64(SplitMix64(b ^ (redraw as u64).rotate_left(32)).next_u64())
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

    /// The first 16 draws of 30 instances of a seed, and whether any two instances share a draw.
    fn shared(first: impl Fn(usize) -> SplitMix64) -> bool {
        let mut seen = std::collections::HashSet::new();
        (0..30).any(|k| {
            let mut g = first(k);
            let own: std::collections::HashSet<u64> = (0..16).map(|_| g.next_u64()).collect();
            let clash = own.iter().any(|x| seen.contains(x));
            seen.extend(own);
            clash
        })
    }

    /// For seed 1537 (hole-tilted-family's) some instances' first streams run into others' (why redraws do not
    /// step on along them); redraws, for every instance and the first ten redraws, share no draw with any
    /// instance's first stream or with one another.
    #[test]
    fn redraws_share_no_draw_with_any_instance() {
        assert!(shared(|k| SplitMix64::new(1537, k)), "the overlap a redraw must not walk into");
        for seed in [1537, 5, 20261212] {
            let mut all = std::collections::HashSet::new();
            for k in 0..30 {
                let mut g = SplitMix64::new(seed, k);
                all.extend((0..16).map(|_| g.next_u64()));
            }
            for k in 0..30 {
                for r in 1..=10 {
                    let mut g = SplitMix64::redraw(seed, k, r);
                    for _ in 0..16 {
                        assert!(all.insert(g.next_u64()), "seed {seed}, instance {k}, redraw {r}");
                    }
                }
            }
        }
    }
}
