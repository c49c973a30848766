//! Parsing of the numeric lists given on the command line.

use anyhow::{Context, bail};
use wholearm::kinematics::Shape;

/// Parses "a,b,c" into finite numbers; `what` names the flag in errors.
pub fn numbers(text: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .enumerate()
        .map(|(i, item)| {
            let item = item.trim();
            let v: f64 = item.parse().with_context(|| format!("{what}: value {i} {item:?} is not a number"))?;
            if !v.is_finite() {
                bail!("{what}: value {i} {item:?} is not finite");
            }
            Ok(v)
        })
        .collect()
}

/// Most backbone points per section `fk --samples` gives (a polyline finer than a tenth of a millimetre on any
/// shipped arm).
pub const MAX_SAMPLES: usize = 10_000;

/// Parses `--samples`: a whole number from 1 to [`MAX_SAMPLES`] (clap names the flag and the value).
pub fn samples(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if (1..=MAX_SAMPLES).contains(&n) => Ok(n),
        _ => Err(format!("must be a whole number from 1 to {MAX_SAMPLES} (points per section)")),
    }
}

/// Parses "s,kappa,phi;s,kappa,phi;..." into shapes.
pub fn shapes(text: &str, what: &str) -> anyhow::Result<Vec<Shape>> {
    text.trim_end_matches(';')
        .split(';')
        .enumerate()
        .map(|(i, section)| {
            let v = numbers(section, &format!("{what} section {i}"))?;
            if v.len() != 3 {
                bail!("{what}: section {i} {:?} needs three numbers s,kappa,phi, got {}", section.trim(), v.len());
            }
            Ok(Shape::from_polar(v[0], v[1], v[2]))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_lists_and_shapes() {
        assert_eq!(numbers("0.1, 0.2,3e-1", "--lengths").unwrap(), vec![0.1, 0.2, 0.3]);
        let s = shapes("0.3,0,0;0.2,2,1.5;", "--shape").unwrap();
        assert_eq!(s.len(), 2);
        assert!((s[1].kappa() - 2.0).abs() < 1e-15);
    }

    #[test]
    fn errors_name_the_value() {
        let e = numbers("0.1,x", "--lengths").unwrap_err().to_string();
        assert!(e.contains("value 1") && e.contains("\"x\""), "{e}");
        let e = shapes("0.3,0", "--shape").unwrap_err().to_string();
        assert!(e.contains("section 0") && e.contains("three numbers"), "{e}");
        assert!(numbers("inf", "--pressures").is_err());
    }

    #[test]
    fn samples_are_bounded() {
        assert_eq!(samples("1"), Ok(1));
        assert_eq!(samples("10000"), Ok(MAX_SAMPLES));
        for bad in ["0", "10001", "100000000", "-1", "x", "1e3"] {
            let e = samples(bad).unwrap_err();
            assert!(e.contains("from 1 to 10000"), "{bad}: {e}");
        }
    }
}
