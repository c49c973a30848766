//! Scenario families: parameter ranges expanded into seeded, reproducible instances.
//!
//! `[family.vary]` maps a field path of the scenario file (as error messages write them, e.g.
//! `"objects[0].radius"` or `"obstacles[1].position[2]"`) to a `[min, max]` range; instance k draws every field
//! uniformly from its range with a generator seeded by (seed, k), so instance k is the same on every machine and in
//! every shard. A field the file writes as an integer (`sensors.shape.points`, a seed) gets the nearest integer.

use wholearm_core::file::{self, FileError, Step};
use wholearm_core::rng::SplitMix64;

use super::raw::RawFamily;
use super::{Family, Validator};

/// Most instances a family may have (`family.count`; documented in scenarios/README.md). A sweep holds every
/// instance of every family in memory and gives each its own output directory, so the bound keeps a typo (one zero
/// too many) from exhausting memory or the disk.
pub const MAX_COUNT: usize = 10_000;

pub(super) fn validate(v: &Validator, f: &RawFamily) -> Result<Family, FileError> {
    if f.count == 0 || f.count > MAX_COUNT {
        return Err(v.invalid("family.count", f.count, format!("must be between 1 and {MAX_COUNT} (the maximum)")));
    }
    let mut vary = Vec::new();
    let mut table: toml::Table = file::parse(v.text, &v.origin)?;
    for (path, range) in &f.vary {
        let field = format!("family.vary.\"{path}\"");
        let pair = range.as_array().filter(|a| a.len() == 2).and_then(|a| Some((number(&a[0])?, number(&a[1])?)));
        let Some((min, max)) = pair else {
            return Err(v.invalid(&field, range, "must be [min, max] with two numbers"));
        };
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(v.invalid(&field, range, "needs finite min ≤ max"));
        }
        if lookup(&mut table, path).as_deref().and_then(number).is_none() {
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

/// The value at a field path of `table` (as error messages write it), if there is one.
fn lookup<'a>(table: &'a mut toml::Table, path: &str) -> Option<&'a mut toml::Value> {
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
/// range, and no `[family]`; and the values drawn (field path, value), in `fam.vary` order.
pub(super) fn instance(
    table: &toml::Table,
    text: &str,
    fam: &Family,
    k: usize,
    origin: &str,
) -> Result<(toml::Table, Vec<(String, f64)>), FileError> {
    let mut table = table.clone();
    table.remove("family");
    let mut rng = SplitMix64::new(fam.seed, k);
    let mut drawn = Vec::with_capacity(fam.vary.len());
    for (path, min, max) in &fam.vary {
        let value = rng.between(*min, *max);
        let slot = lookup(&mut table, path)
            .ok_or_else(|| file::invalid(origin, text, "family.vary", path, "names no field"))?;
        // A field written as an integer (a count, a seed) takes the nearest integer.
        let value = if slot.is_integer() { value.round() } else { value };
        *slot = if slot.is_integer() { toml::Value::Integer(value as i64) } else { toml::Value::Float(value) };
        drawn.push((path.clone(), value));
    }
    Ok((table, drawn))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_reach_nested_values() {
        let mut t: toml::Table = toml::from_str("[[objects]]\nposition = [1.0, 2, 3.0]\nradius = 0.1\n").unwrap();
        assert_eq!(lookup(&mut t, "objects[0].position[1]").as_deref().and_then(number), Some(2.0));
        assert_eq!(lookup(&mut t, "objects[0].radius").as_deref().and_then(number), Some(0.1));
        assert!(lookup(&mut t, "objects[1].radius").is_none());
    }

    /// A field the file writes as an integer (a count, a seed) is drawn as the nearest integer, so that it still
    /// reads as one; a float stays a float.
    #[test]
    fn an_integer_field_is_drawn_as_an_integer() {
        let text = "[sensors.shape]\npoints = 8\nrate = 50.0\n";
        let table: toml::Table = toml::from_str(text).unwrap();
        let vary = vec![("sensors.shape.points".to_string(), 2.0, 9.0), ("sensors.shape.rate".to_string(), 20.0, 21.0)];
        let fam = Family { count: 8, seed: 5, min_success: 1.0, vary };
        let mut drawn = Vec::new();
        for k in 0..8 {
            let (t, values) = instance(&table, text, &fam, k, "f.toml").unwrap();
            let shape = t["sensors"]["shape"].as_table().unwrap();
            let points = shape["points"].as_integer().unwrap();
            assert!((2..=9).contains(&points) && values[0].1 == points as f64, "{values:?}");
            let rate = shape["rate"].as_float().unwrap();
            assert!((20.0..21.0).contains(&rate) && rate.fract() != 0.0);
            drawn.push(points);
        }
        assert!(drawn.iter().any(|&p| p != drawn[0]), "{drawn:?}");
    }
}
