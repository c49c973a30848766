//! Input files (robots, scenarios): the one error type their loaders return, and where in a TOML text a field is,
//! so that every message names the file, the line, the field and the value.

use serde::de::DeserializeOwned;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Why an input file could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// The file could not be read (the OS's reason is part of the message).
    #[error("{path}: cannot read the file: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is larger than any input file may be ([`MAX_FILE_BYTES`]); it was not read whole.
    #[error("{path}: the file is larger than {limit} bytes (the most an input file may be)")]
    TooLarge {
        /// The file.
        path: String,
        /// The limit, bytes.
        limit: u64,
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
    /// A field has a value that is not allowed (or is missing: then there is no value).
    #[error(
        "{path}{}: {field}{}: {reason}",
        line.map(|l| format!(":{l}")).unwrap_or_default(),
        value.as_ref().map(|v| format!(" = {v}")).unwrap_or_default()
    )]
    Invalid {
        /// The file.
        path: String,
        /// 1-based line of the field, when it is in the file.
        line: Option<usize>,
        /// The field, e.g. `sections[1].cable_length`.
        field: String,
        /// The value found, as a file writes it (`[0.35, 1000000.0]`, `1e-12`, `"box"`); none for a missing field.
        value: Option<String>,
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

/// The largest input file (robot, scenario) read, bytes: 16 MiB, far above any real one (the shipped files are a
/// few kilobytes, a scenario with a large mesh a few hundred), so that `--robot /dev/zero` is an error, not a
/// process that grows without bound.
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// Reads a file to a string, at most [`MAX_FILE_BYTES`] of it: a longer file (or an endless one, a device or a pipe)
/// is [`FileError::TooLarge`], and every OS error keeps its reason.
pub fn read(path: &std::path::Path) -> Result<String, FileError> {
    read_limited(path, MAX_FILE_BYTES)
}

/// [`read`] with another limit.
pub fn read_limited(path: &std::path::Path, limit: u64) -> Result<String, FileError> {
    use std::io::Read;
    let name = || path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| FileError::Io { path: name(), source })?;
    let mut text = String::new();
    file.take(limit.saturating_add(1))
        .read_to_string(&mut text)
        .map_err(|source| FileError::Io { path: name(), source })?;
    if text.len() as u64 > limit {
        return Err(FileError::TooLarge { path: name(), limit });
    }
    Ok(text)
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

/// Splits `a.b[2].c` into steps; a quoted key (`family.vary."obstacles[0].radius"`) is one step.
pub fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    let mut rest = path;
    while !rest.is_empty() {
        if let Some(quoted) = rest.strip_prefix('"') {
            let end = quoted.find('"').unwrap_or(quoted.len());
            out.push(Step::Key(&quoted[..end]));
            rest = quoted.get(end + 1..).unwrap_or("");
        } else if let Some(index) = rest.strip_prefix('[') {
            let end = index.find(']').unwrap_or(index.len());
            if let Ok(i) = index[..end].parse() {
                out.push(Step::Index(i));
            }
            rest = index.get(end + 1..).unwrap_or("");
        } else if let Some(after) = rest.strip_prefix('.') {
            rest = after;
        } else {
            let end = rest.find(['.', '[']).unwrap_or(rest.len());
            out.push(Step::Key(&rest[..end]));
            rest = &rest[end..];
        }
    }
    out
}

/// Where the field at `path` (e.g. `sections[1].guides`) is written in TOML `text`: its value's byte span, and
/// whether that is the field's own (else it is the deepest enclosing table that is there).
fn find(text: &str, path: &str) -> Option<(std::ops::Range<usize>, bool)> {
    let table = DeTable::parse(text).ok()?;
    let mut span = None;
    let mut current: Option<&DeValue> = None;
    let mut root: Option<&DeTable> = Some(table.get_ref());
    let all = steps(path);
    let mut found = 0;
    for step in &all {
        let next: Option<&Spanned<DeValue>> = match (step, root, current) {
            (Step::Key(k), Some(t), _) => t.iter().find(|(key, _)| key.get_ref().as_ref() == *k).map(|(_, v)| v),
            (Step::Key(k), None, Some(DeValue::Table(t))) => {
                t.iter().find(|(key, _)| key.get_ref().as_ref() == *k).map(|(_, v)| v)
            }
            (Step::Index(i), None, Some(DeValue::Array(a))) => a.get(*i),
            _ => None,
        };
        let Some(next) = next else { break };
        span = Some(next.span());
        root = None;
        current = Some(next.get_ref());
        found += 1;
    }
    span.map(|s| (s, found == all.len()))
}

/// The 1-based line where the field at `path` (e.g. `sections[1].guides`) is written in TOML `text`, or of the
/// deepest enclosing table that is there.
pub fn locate(text: &str, path: &str) -> Option<usize> {
    find(text, path).map(|(s, _)| line_column(text, s.start).0)
}

/// The field's value as written in `text` (runs of white space, new lines among them, made one space), if the field
/// is there.
pub fn written(text: &str, path: &str) -> Option<String> {
    let (span, own) = find(text, path)?;
    let raw = text.get(span)?;
    own.then(|| raw.split_whitespace().collect::<Vec<_>>().join(" "))
}

/// A value as messages show it: as a TOML file writes it (`0.35`, `1e-12`, `[0.35, 1000000.0]`, `"box"`), never
/// Rust's debug form (`Some(..)`, `Array([Float(..)])`).
pub trait Shown {
    /// The text, or none for a value that is not there ([`Missing`]).
    fn shown(&self) -> Option<String>;
}

/// A field that is not in the file: its message has no ` = value`.
pub struct Missing;

/// Text shown as it is (already in the file's own words, e.g. from [`written`]).
pub struct Verbatim(pub String);

impl Shown for Missing {
    fn shown(&self) -> Option<String> {
        None
    }
}

impl Shown for Verbatim {
    fn shown(&self) -> Option<String> {
        Some(self.0.clone())
    }
}

impl Shown for f64 {
    fn shown(&self) -> Option<String> {
        // Rust's shortest round-trip form (`1e-12`, `1000000.0`), with TOML's names for the special values.
        Some(if self.is_nan() {
            "nan".into()
        } else if self.is_infinite() {
            if *self > 0.0 { "inf".into() } else { "-inf".into() }
        } else {
            format!("{self:?}")
        })
    }
}

macro_rules! shown_display {
    ($($t:ty),+) => {
        $(impl Shown for $t {
            fn shown(&self) -> Option<String> {
                Some(self.to_string())
            }
        })+
    };
}
shown_display!(u32, u64, usize, i32, i64, bool);

impl Shown for str {
    fn shown(&self) -> Option<String> {
        // A TOML basic string: quoted, with `"` and `\` escaped.
        Some(format!("{self:?}"))
    }
}

impl Shown for String {
    fn shown(&self) -> Option<String> {
        self.as_str().shown()
    }
}

impl<T: Shown> Shown for [T] {
    fn shown(&self) -> Option<String> {
        let items: Vec<String> = self.iter().map(|v| v.shown().unwrap_or_default()).collect();
        Some(format!("[{}]", items.join(", ")))
    }
}

impl<T: Shown, const N: usize> Shown for [T; N] {
    fn shown(&self) -> Option<String> {
        self[..].shown()
    }
}

impl<T: Shown> Shown for Vec<T> {
    fn shown(&self) -> Option<String> {
        self[..].shown()
    }
}

impl<T: Shown> Shown for Option<T> {
    fn shown(&self) -> Option<String> {
        self.as_ref().and_then(Shown::shown)
    }
}

impl<T: Shown + ?Sized> Shown for &T {
    fn shown(&self) -> Option<String> {
        (**self).shown()
    }
}

impl Shown for toml::Value {
    fn shown(&self) -> Option<String> {
        match self {
            toml::Value::Float(v) => v.shown(),
            toml::Value::String(v) => v.shown(),
            toml::Value::Array(a) => a.shown(),
            other => Some(other.to_string()),
        }
    }
}

/// Builds an [`FileError::Invalid`] for the field at `path`, with its line looked up in `text`.
pub fn invalid(origin: &str, text: &str, path: &str, value: impl Shown, reason: impl Into<String>) -> FileError {
    FileError::Invalid {
        path: origin.to_string(),
        line: locate(text, path),
        field: path.to_string(),
        value: value.shown(),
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
    pub fn invalid(&self, field: &str, value: impl Shown, reason: impl Into<String>) -> FileError {
        invalid(self.origin, self.text, field, value, reason)
    }

    /// An error for `field` that shows its value as the file writes it.
    pub fn invalid_as_written(&self, field: &str, reason: impl Into<String>) -> FileError {
        let value = written(self.text, field).map_or(Verbatim("…".into()), Verbatim);
        self.invalid(field, value, reason)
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
        v.ok_or_else(|| self.invalid(field, Missing, format!("is required {why}")))
    }

    /// Rejects the first of `fields` (name, present) that is present under `prefix`: it does not apply to `what`.
    pub fn absent(&self, prefix: &str, fields: &[(&str, bool)], what: &str) -> Result<(), FileError> {
        match fields.iter().find(|(_, present)| *present) {
            Some((f, _)) => Err(self.invalid_as_written(&format!("{prefix}.{f}"), format!("does not apply to {what}"))),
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
    fn quoted_keys_are_one_step() {
        let text = "[family]\ncount = 2\n\n[family.vary]\n\"a.b[0]\" = [1, 2]\n";
        assert_eq!(locate(text, "family.vary.\"a.b[0]\""), Some(5));
        assert_eq!(written(text, "family.vary.\"a.b[0]\"").as_deref(), Some("[1, 2]"));
        let keys: Vec<String> = steps("x[1][2].\"y.z\".w")
            .iter()
            .map(|s| match s {
                Step::Key(k) => k.to_string(),
                Step::Index(i) => i.to_string(),
            })
            .collect();
        assert_eq!(keys, ["x", "1", "2", "y.z", "w"]);
    }

    /// Values in messages are shown as the file writes them, never in Rust's debug form.
    #[test]
    fn values_are_shown_as_toml() {
        assert_eq!(Some([[0.35, 1e6, 0.0]]).shown().as_deref(), Some("[[0.35, 1000000.0, 0.0]]"));
        let v: toml::Value = toml::from_str::<toml::Table>("a = [0.45, 2, \"x\"]").unwrap()["a"].clone();
        assert_eq!(v.shown().as_deref(), Some("[0.45, 2, \"x\"]"));
        assert_eq!(1e-12.shown().as_deref(), Some("1e-12"));
        assert_eq!(f64::NAN.shown().as_deref(), Some("nan"));
        assert_eq!(Missing.shown(), None);
        let e = Fields { origin: "r.toml", text: TEXT }.required::<f64>("sections[0].guides", None, "here");
        assert_eq!(e.unwrap_err().to_string(), "r.toml:3: sections[0].guides: is required here");
        let e = Fields { origin: "r.toml", text: TEXT }.absent("sections[1]", &[("length", true)], "x");
        assert_eq!(e.unwrap_err().to_string(), "r.toml:8: sections[1].length = [1, 2]: does not apply to x");
    }

    #[test]
    fn invalid_names_file_line_field_value() {
        let e = invalid("r.toml", TEXT, "sections[1].guides", 8, "too many").to_string();
        assert_eq!(e, "r.toml:7: sections[1].guides = 8: too many");
    }

    #[test]
    fn reading_is_bounded_and_keeps_the_os_reason() {
        let e = read(std::path::Path::new("/nonexistent/robot.toml")).unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent/robot.toml: cannot read the file: "), "{e}");
        assert!(e.contains("No such file or directory"), "the OS reason: {e}");
        // An endless file stops at the limit.
        let e = read_limited(std::path::Path::new("/dev/zero"), 1000).unwrap_err().to_string();
        assert_eq!(e, "/dev/zero: the file is larger than 1000 bytes (the most an input file may be)");
        let dir = std::env::temp_dir().join(format!("wholearm-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("exact.toml");
        std::fs::write(&path, "a = 1\n").unwrap();
        assert_eq!(read_limited(&path, 6).unwrap(), "a = 1\n");
        assert!(matches!(read_limited(&path, 5), Err(FileError::TooLarge { limit: 5, .. })));
        let e = read(&dir).unwrap_err().to_string();
        assert!(e.contains("cannot read the file: ") && e.contains("directory"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("ab", 0), (1, 1));
    }
}
