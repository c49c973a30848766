//! Scenario families: parameter ranges expanded into seeded, reproducible instances.
//!
//! `[family.vary]` maps a field path of the scenario file (as error messages write them, e.g.
//! `"objects[0].radius"` or `"obstacles[1].position[2]"`) to a `[min, max]` range; instance k draws every field
//! uniformly from its range with a generator seeded by (seed, k), so instance k is the same on every machine and in
//! every shard.

use super::raw::RawFamily;
use super::{Family, Validator};
use crate::file::{self, FileError, Step};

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

pub(super) fn validate(v: &Validator, f: &RawFamily) -> Result<Family, FileError> {
    if f.count == 0 || f.count > 100_000 {
        return Err(v.invalid("family.count", f.count, "must be between 1 and 100000"));
    }
    let mut vary = Vec::new();
    let table: toml::Table = file::parse(v.text, &v.origin)?;
    for (path, range) in &f.vary {
        let field = format!("family.vary.\"{path}\"");
        let pair = range.as_array().filter(|a| a.len() == 2).and_then(|a| Some((number(&a[0])?, number(&a[1])?)));
        let Some((min, max)) = pair else {
            return Err(v.invalid(&field, range, "must be [min, max] with two numbers"));
        };
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(v.invalid(&field, range, "needs finite min ≤ max"));
        }
        if lookup(&table, path).and_then(number).is_none() {
            return Err(v.invalid(&field, path, "names no number in this scenario"));
        }
        vary.push((path.clone(), min, max));
    }
    let min_success = f.min_success.unwrap_or(1.0);
    if !(0.0..=1.0).contains(&min_success) {
        return Err(v.invalid("family.min_success", min_success, "must be between 0 and 1"));
    }
    Ok(Family { count: f.count, seed: f.seed, min_success, vary })
}

fn number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

fn lookup<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut steps = file::steps(path).into_iter();
    let mut current = match steps.next()? {
        Step::Key(key) => table.get(key)?,
        Step::Index(_) => return None,
    };
    for step in steps {
        current = match step {
            Step::Key(key) => current.as_table()?.get(key)?,
            Step::Index(i) => current.as_array()?.get(i)?,
        };
    }
    Some(current)
}

fn lookup_mut<'a>(table: &'a mut toml::Table, path: &str) -> Option<&'a mut toml::Value> {
    let mut steps = file::steps(path).into_iter();
    let mut current = match steps.next()? {
        Step::Key(key) => table.get_mut(key)?,
        Step::Index(_) => return None,
    };
    for step in steps {
        current = match step {
            Step::Key(key) => current.as_table_mut()?.get_mut(key)?,
            Step::Index(i) => current.as_array_mut()?.get_mut(i)?,
        };
    }
    Some(current)
}

/// The TOML table of instance `k`: the file's `table` (its `text` parsed) with every varied field drawn from its
/// range, and no `[family]`.
pub(super) fn instance(
    table: &toml::Table,
    text: &str,
    fam: &Family,
    k: usize,
    origin: &str,
) -> Result<toml::Table, FileError> {
    let mut table = table.clone();
    table.remove("family");
    let mut rng = SplitMix64::new(fam.seed, k);
    for (path, min, max) in &fam.vary {
        let value = rng.between(*min, *max);
        let slot = lookup_mut(&mut table, path)
            .ok_or_else(|| file::invalid(origin, text, "family.vary", path, "names no field"))?;
        *slot = toml::Value::Float(value);
    }
    Ok(table)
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

    #[test]
    fn paths_reach_nested_values() {
        let t: toml::Table = toml::from_str("[[objects]]\nposition = [1.0, 2, 3.0]\nradius = 0.1\n").unwrap();
        assert_eq!(lookup(&t, "objects[0].position[1]").and_then(number), Some(2.0));
        assert_eq!(lookup(&t, "objects[0].radius").and_then(number), Some(0.1));
        assert!(lookup(&t, "objects[1].radius").is_none());
    }
}
