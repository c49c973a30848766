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
}
