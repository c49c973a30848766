//! Scenario families: parameter ranges expanded into seeded, reproducible instances.
//!
//! `[family.vary]` maps a field path of the scenario file (as error messages write them, e.g.
//! `"objects[0].radius"` or `"obstacles[1].position[2]"`) to a `[min, max]` range; instance k draws every field
//! uniformly from its range with a generator seeded by (seed, k), so instance k is the same on every machine and in
//! every shard. A field the file writes as an integer (`sensors.shape.points`, a seed) gets the nearest integer.
//!
//! `[family.link]` maps a field path to `{ from = "<field path>", offset = <number> }`: after the draws, the
//! linked field is set to the value of `from` (drawn, or the file's if `from` is not varied) plus `offset`, so that
//! a support follows the object it carries (`"obstacles[0].position[0]" = { from = "objects[0].position[0]",
//! offset = 0.0 }`). A linked field is not varied itself, and does not follow another linked field (every link
//! reads a drawn or written value, whatever the order of the links).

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
    let mut link = Vec::new();
    for (path, spec) in &f.link {
        let field = format!("family.link.\"{path}\"");
        if vary.iter().any(|(p, _, _)| p == path) {
            return Err(v.invalid(&field, spec, "is also in [family.vary]: a field is either drawn or linked"));
        }
        if lookup(&mut table, path).as_deref().and_then(number).is_none() {
            return Err(v.invalid(&field, path, "names no number in this scenario"));
        }
        let Some(spec) = spec.as_table().filter(|t| t.keys().all(|k| k == "from" || k == "offset")) else {
            return Err(v.invalid(&field, spec, "must be { from = \"<field path>\", offset = <number> }"));
        };
        let from_field = format!("{field}.from");
        let from = match spec.get("from") {
            Some(toml::Value::String(from)) => from,
            Some(other) => {
                return Err(v.invalid(&from_field, other, "must be the field path (a string) this field follows"));
            }
            None => return Err(v.invalid(&from_field, file::Missing, "is missing: the field path this field follows")),
        };
        if lookup(&mut table, from).as_deref().and_then(number).is_none() {
            return Err(v.invalid(&from_field, from, "names no number in this scenario"));
        }
        if f.link.contains_key(from) {
            return Err(v.invalid(&from_field, from, "is itself linked: a link follows a drawn or written field"));
        }
        let offset = match spec.get("offset") {
            None => 0.0,
            Some(o) => match number(o).filter(|o| o.is_finite()) {
                Some(o) => o,
                None => return Err(v.invalid(&format!("{field}.offset"), o, "must be a finite number")),
            },
        };
        link.push((path.clone(), from.to_string(), offset));
    }
    let min_success = f.min_success.unwrap_or(1.0);
    if !(0.0..=1.0).contains(&min_success) {
        return Err(v.invalid("family.min_success", min_success, "must be between 0 and 1"));
    }
    Ok(Family { count: f.count, seed: f.seed, min_success, vary, link })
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

/// The TOML table of instance `k`'s draw `redraw` (0: its first): the file's `table` (its `text` parsed) with
/// every varied field drawn from its range, every linked field set from the field it follows, and no `[family]`;
/// and the values drawn (field path, value), in `fam.vary` order, then the linked fields' values, in `fam.link`
/// order. A redraw ([`SplitMix64::redraw`]) changes no other instance.
pub(super) fn instance(
    table: &toml::Table,
    text: &str,
    fam: &Family,
    (k, redraw): (usize, usize),
    origin: &str,
) -> Result<(toml::Table, Vec<(String, f64)>), FileError> {
    let mut table = table.clone();
    table.remove("family");
    let mut rng = if redraw == 0 { SplitMix64::new(fam.seed, k) } else { SplitMix64::redraw(fam.seed, k, redraw) };
    let mut drawn = Vec::with_capacity(fam.vary.len());
    for (path, min, max) in &fam.vary {
        let value = rng.between(*min, *max);
        drawn.push((path.clone(), set(&mut table, path, value, "family.vary", text, origin)?));
    }
    for (path, from, offset) in &fam.link {
        let source = lookup(&mut table, from).as_deref().and_then(number);
        let value =
            source.ok_or_else(|| file::invalid(origin, text, "family.link", from.as_str(), "names no number"))?;
        drawn.push((path.clone(), set(&mut table, path, value + offset, "family.link", text, origin)?));
    }
    Ok((table, drawn))
}

/// Sets the number at `path` of `table` to `value` (the nearest integer for a field written as an integer: a count,
/// a seed) and returns the value set; `section` names the family table that asked, for the error.
fn set(
    table: &mut toml::Table,
    path: &str,
    value: f64,
    section: &str,
    text: &str,
    origin: &str,
) -> Result<f64, FileError> {
    let slot = lookup(table, path).ok_or_else(|| file::invalid(origin, text, section, path, "names no field"))?;
    let value = if slot.is_integer() { value.round() } else { value };
    *slot = if slot.is_integer() { toml::Value::Integer(value as i64) } else { toml::Value::Float(value) };
    Ok(value)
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
        let fam = Family { count: 8, seed: 5, min_success: 1.0, vary, link: Vec::new() };
        let mut drawn = Vec::new();
        for k in 0..8 {
            let (t, values) = instance(&table, text, &fam, (k, 0), "f.toml").unwrap();
            let shape = t["sensors"]["shape"].as_table().unwrap();
            let points = shape["points"].as_integer().unwrap();
            assert!((2..=9).contains(&points) && values[0].1 == points as f64, "{values:?}");
            let rate = shape["rate"].as_float().unwrap();
            assert!((20.0..21.0).contains(&rate) && rate.fract() != 0.0);
            drawn.push(points);
        }
        assert!(drawn.iter().any(|&p| p != drawn[0]), "{drawn:?}");
    }

    /// A linked field takes the value of the field it follows plus the offset: the drawn value when that field is
    /// varied, the file's when it is not; the values it took follow the drawn ones.
    #[test]
    fn a_linked_field_follows_its_source() {
        let text = "[[objects]]\nposition = [0.7, 0.15, 0.3]\n[[obstacles]]\nposition = [0.0, 0.0, 0.1]\n";
        let table: toml::Table = toml::from_str(text).unwrap();
        let vary = vec![("objects[0].position[0]".to_string(), 0.6, 0.8)];
        let link = vec![
            ("obstacles[0].position[0]".to_string(), "objects[0].position[0]".to_string(), 0.0),
            ("obstacles[0].position[1]".to_string(), "objects[0].position[1]".to_string(), 0.02),
            ("obstacles[0].position[2]".to_string(), "objects[0].position[2]".to_string(), -0.2),
        ];
        let fam = Family { count: 4, seed: 9, min_success: 1.0, vary, link };
        let mut xs = Vec::new();
        for k in 0..4 {
            let (t, values) = instance(&table, text, &fam, (k, 0), "f.toml").unwrap();
            let at = |key: &str, i: usize| t[key].as_array().unwrap()[0]["position"][i].as_float().unwrap();
            let x = at("objects", 0);
            assert!((0.6..0.8).contains(&x) && x != 0.7);
            assert_eq!(at("obstacles", 0), x);
            assert!((at("obstacles", 1) - 0.17).abs() < 1e-12 && (at("obstacles", 2) - 0.1).abs() < 1e-12);
            let fields: Vec<&str> = values.iter().map(|(f, _)| f.as_str()).collect();
            assert_eq!(fields[..2], ["objects[0].position[0]", "obstacles[0].position[0]"]);
            assert_eq!((values.len(), values[1].1), (4, x));
            xs.push(x);
        }
        assert!(xs.windows(2).any(|w| w[0] != w[1]), "{xs:?}");
    }
}
