//! Input files (robots, scenarios): the one error type their loaders return, and where in a TOML text a field is,
//! so that every message names the file, the line, the field and the value.

use serde::de::DeserializeOwned;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Why an input file could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// The file could not be read.
    #[error("{path}: cannot read the file")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not valid TOML or does not have the schema's fields and types.
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What the parser says.
        message: String,
    },
    /// A field has a value that is not allowed.
    #[error("{path}{}: {field} = {value}: {reason}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Invalid {
        /// The file.
        path: String,
        /// 1-based line of the field, when it is in the file.
        line: Option<usize>,
        /// The field, e.g. `sections[1].cable_length`.
        field: String,
        /// The value found.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// 1-based line and column of a byte offset in `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Reads a file to a string.
pub fn read(path: &std::path::Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|source| FileError::Io { path: path.display().to_string(), source })
}

/// Deserialises TOML text into `T`; syntax and schema errors carry line and column.
pub fn parse<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, FileError> {
    toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| line_column(text, s.start));
        FileError::Syntax { path: origin.to_string(), line, column, message: e.message().trim().to_string() }
    })
}

/// One step of a field path: a table key or an array index.
pub enum Step<'a> {
    /// A table key.
    Key(&'a str),
    /// An array index.
    Index(usize),
}

/// Splits `a.b[2].c` into steps.
pub fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if !key.is_empty() {
            out.push(Step::Key(key));
        }
        for index in rest.split('[') {
            if let Ok(i) = index.trim_end_matches(']').parse() {
                out.push(Step::Index(i));
            }
        }
    }
    out
}

/// The 1-based line where the field at `path` (e.g. `sections[1].guides`) is written in TOML `text`, or of the
/// deepest enclosing table that is there.
pub fn locate(text: &str, path: &str) -> Option<usize> {
    let table = DeTable::parse(text).ok()?;
    let mut span = None;
    let mut current: Option<&DeValue> = None;
    let mut root: Option<&DeTable> = Some(table.get_ref());
    for step in steps(path) {
        let next: Option<&Spanned<DeValue>> = match (step, root, current) {
            (Step::Key(k), Some(t), _) => t.iter().find(|(key, _)| key.get_ref().as_ref() == k).map(|(_, v)| v),
            (Step::Key(k), None, Some(DeValue::Table(t))) => {
                t.iter().find(|(key, _)| key.get_ref().as_ref() == k).map(|(_, v)| v)
            }
            (Step::Index(i), None, Some(DeValue::Array(a))) => a.get(i),
            _ => None,
        };
        let Some(next) = next else { break };
        span = Some(next.span());
        root = None;
        current = Some(next.get_ref());
    }
    span.map(|s| line_column(text, s.start).0)
}

/// Builds an [`FileError::Invalid`] for the field at `path`, with its line looked up in `text`.
pub fn invalid(
    origin: &str,
    text: &str,
    path: &str,
    value: impl std::fmt::Debug,
    reason: impl Into<String>,
) -> FileError {
    FileError::Invalid {
        path: origin.to_string(),
        line: locate(text, path),
        field: path.to_string(),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}

/// The checks every loader makes of its fields, each error naming the file, the line, the field and the value.
#[derive(Clone, Copy)]
pub struct Fields<'a> {
    /// The file, as messages name it.
    pub origin: &'a str,
    /// Its text, to find lines in.
    pub text: &'a str,
}

impl Fields<'_> {
    /// An error for `field`.
    pub fn invalid(&self, field: &str, value: impl std::fmt::Debug, reason: impl Into<String>) -> FileError {
        invalid(self.origin, self.text, field, value, reason)
    }

    /// A finite value in (0, max]; `unit` completes the message.
    pub fn positive(&self, field: &str, v: f64, max: f64, unit: &str) -> Result<f64, FileError> {
        if !(v.is_finite() && v > 0.0) {
            return Err(self.invalid(field, v, "must be a positive, finite number"));
        }
        if v > max {
            return Err(self.invalid(field, v, format!("is implausibly large (at most {max} {unit} allowed)")));
        }
        Ok(v)
    }

    /// The value of an optional field that this kind of thing needs; `why` ends the message ("for a …").
    pub fn required<T>(&self, field: &str, v: Option<T>, why: &str) -> Result<T, FileError> {
        v.ok_or_else(|| self.invalid(field, "missing", format!("is required {why}")))
    }

    /// Rejects the first of `fields` (name, present) that is present under `prefix`: it does not apply to `what`.
    pub fn absent(&self, prefix: &str, fields: &[(&str, bool)], what: &str) -> Result<(), FileError> {
        match fields.iter().find(|(_, present)| *present) {
            Some((f, _)) => Err(self.invalid(&format!("{prefix}.{f}"), "present", format!("does not apply to {what}"))),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str =
        "name = \"x\"\n\n[[sections]]\nlength = [0.2, 0.3]\n\n[[sections]]\nguides = 8\nlength = [1, 2]\n";

    #[test]
    fn finds_fields_in_arrays_of_tables() {
        assert_eq!(locate(TEXT, "name"), Some(1));
        assert_eq!(locate(TEXT, "sections[1].guides"), Some(7));
        assert_eq!(locate(TEXT, "sections[1].length"), Some(8));
        assert_eq!(locate(TEXT, "sections[0].length"), Some(4));
        // A missing field: the enclosing table's line.
        assert_eq!(locate(TEXT, "sections[0].guides"), Some(3));
        assert_eq!(locate("not toml [", "a"), None);
    }

    #[test]
    fn invalid_names_file_line_field_value() {
        let e = invalid("r.toml", TEXT, "sections[1].guides", 8, "too many").to_string();
        assert_eq!(e, "r.toml:7: sections[1].guides = 8: too many");
    }

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("ab", 0), (1, 1));
    }
}
