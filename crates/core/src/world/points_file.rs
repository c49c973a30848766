//! Point files: what a scanner or a mapping stack writes, read into points for a [`super::PointCloud`].
//!
//! - PLY (`.ply`): `format ascii 1.0` or `binary_little_endian 1.0`, an `element vertex N` whose properties include
//!   `x`, `y` and `z` (float or double; other scalar properties are skipped); later elements are ignored.
//! - Text (`.xyz`, `.csv`, `.txt`): one point per line, its first three numbers x y z separated by spaces, tabs or
//!   commas; blank lines and lines starting with `#` are skipped, and so is a first line that is not numbers (a
//!   CSV header).
//!
//! Every error names the file and, where it applies, the line and the value. Files are read whole up to
//! [`MAX_POINTS_FILE_BYTES`].

use std::path::Path;

use nalgebra::Vector3;

use crate::file::FileError;

/// Largest point file read, bytes (about 20 million points in binary PLY).
pub const MAX_POINTS_FILE_BYTES: u64 = 512 * 1024 * 1024;

fn invalid(
    path: &Path,
    line: Option<usize>,
    field: &str,
    value: Option<String>,
    reason: impl Into<String>,
) -> FileError {
    FileError::Invalid { path: path.display().to_string(), line, field: field.into(), value, reason: reason.into() }
}

/// Reads the points of a PLY or text point file (by its extension; anything but `.ply` is text).
pub fn read_points(path: &Path) -> Result<Vec<Vector3<f64>>, FileError> {
    let io = |source| FileError::Io { path: path.display().to_string(), source };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > MAX_POINTS_FILE_BYTES {
        return Err(FileError::TooLarge { path: path.display().to_string(), limit: MAX_POINTS_FILE_BYTES });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    let ply = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ply"));
    if ply { parse_ply(path, &bytes) } else { parse_text(path, &bytes) }
}

/// Points of a text file's bytes.
pub fn parse_text(path: &Path, bytes: &[u8]) -> Result<Vec<Vector3<f64>>, FileError> {
    let text = std::str::from_utf8(bytes).map_err(|e| invalid(path, None, "text", None, format!("not UTF-8: {e}")))?;
    let mut points = Vec::new();
    let mut seen_data = false;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = t.split(|c: char| c == ',' || c.is_whitespace()).filter(|f| !f.is_empty()).collect();
        let numbers: Vec<Result<f64, _>> = fields.iter().take(3).map(|f| f.parse::<f64>()).collect();
        if !seen_data && numbers.iter().any(|n| n.is_err()) {
            // A header line.
            seen_data = true;
            continue;
        }
        seen_data = true;
        if fields.len() < 3 {
            return Err(invalid(path, Some(line_no), "point", Some(format!("{t:?}")), "needs three numbers x y z"));
        }
        let mut p = [0.0; 3];
        for (k, (n, f)) in numbers.into_iter().zip(&fields).enumerate() {
            p[k] = n.map_err(|_| {
                invalid(path, Some(line_no), ["x", "y", "z"][k], Some(f.to_string()), "is not a number")
            })?;
        }
        points.push(Vector3::from(p));
    }
    Ok(points)
}

/// Points of a PLY file's bytes.
pub fn parse_ply(path: &Path, bytes: &[u8]) -> Result<Vec<Vector3<f64>>, FileError> {
    let header_end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or_else(|| invalid(path, None, "header", None, "no `end_header` line (not a PLY file?)"))?;
    let header = std::str::from_utf8(&bytes[..header_end])
        .map_err(|_| invalid(path, None, "header", None, "the header is not text"))?;
    let body = &bytes[header_end + 11..];
    let mut lines = header.lines().enumerate();
    if lines.next().map(|(_, l)| l.trim()) != Some("ply") {
        return Err(invalid(path, Some(1), "magic", None, "the first line must be `ply`"));
    }
    let (mut binary, mut vertices, mut in_vertex, mut seen_vertex) = (None, None, false, false);
    // (name, size in bytes, is double) of the vertex element's properties, in order.
    let mut props: Vec<(String, usize, &str)> = Vec::new();
    for (i, line) in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        let at = Some(i + 1);
        match words.as_slice() {
            ["format", "ascii", _] => binary = Some(false),
            ["format", "binary_little_endian", _] => binary = Some(true),
            ["format", other, _] => {
                return Err(invalid(
                    path,
                    at,
                    "format",
                    Some(other.to_string()),
                    "only ascii and binary_little_endian are read",
                ));
            }
            ["element", name, n] => {
                in_vertex = *name == "vertex" && !seen_vertex;
                if in_vertex {
                    seen_vertex = true;
                    vertices = Some(
                        n.parse::<usize>()
                            .map_err(|_| invalid(path, at, "element vertex", Some(n.to_string()), "is not a count"))?,
                    );
                }
            }
            ["property", "list", ..] if in_vertex => {
                return Err(invalid(path, at, "property", Some(line.into()), "a vertex list property cannot be read"));
            }
            ["property", ty, name] if in_vertex => {
                let size = match *ty {
                    "char" | "uchar" | "int8" | "uint8" => 1,
                    "short" | "ushort" | "int16" | "uint16" => 2,
                    "int" | "uint" | "int32" | "uint32" | "float" | "float32" => 4,
                    "double" | "float64" => 8,
                    other => return Err(invalid(path, at, "property", Some(other.to_string()), "unknown type")),
                };
                props.push((name.to_string(), size, ty));
            }
            _ => {}
        }
    }
    let binary = binary.ok_or_else(|| invalid(path, None, "format", None, "no `format` line"))?;
    let n = vertices.ok_or_else(|| invalid(path, None, "element vertex", None, "no vertex element"))?;
    let index = |axis: &str| {
        props.iter().position(|p| p.0 == axis).ok_or_else(|| {
            invalid(path, None, "property", Some(axis.to_string()), "the vertex element has no such property")
        })
    };
    let xyz = [index("x")?, index("y")?, index("z")?];
    for &k in &xyz {
        if !matches!(props[k].2, "float" | "float32" | "double" | "float64") {
            return Err(invalid(
                path,
                None,
                "property",
                Some(props[k].0.clone()),
                "x, y and z must be float or double",
            ));
        }
    }
    let mut points = Vec::with_capacity(n.min(body.len()));
    if binary {
        let stride: usize = props.iter().map(|p| p.1).sum();
        let needed = n.checked_mul(stride).filter(|&b| b <= body.len()).ok_or_else(|| {
            invalid(
                path,
                None,
                "element vertex",
                Some(n.to_string()),
                format!("needs {n} × {stride} bytes, the file has {}", body.len()),
            )
        })?;
        let offsets: Vec<usize> = props
            .iter()
            .scan(0, |o, p| {
                let at = *o;
                *o += p.1;
                Some(at)
            })
            .collect();
        for rec in body[..needed].chunks_exact(stride) {
            let mut p = [0.0; 3];
            for (a, &k) in xyz.iter().enumerate() {
                let b = &rec[offsets[k]..offsets[k] + props[k].1];
                p[a] = if props[k].1 == 8 {
                    f64::from_le_bytes(b.try_into().expect("8 bytes"))
                } else {
                    f64::from(f32::from_le_bytes(b.try_into().expect("4 bytes")))
                };
            }
            points.push(Vector3::from(p));
        }
    } else {
        let text =
            std::str::from_utf8(body).map_err(|_| invalid(path, None, "data", None, "ascii data is not text"))?;
        let header_lines = header.lines().count() + 1;
        let mut rows = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        for _ in 0..n {
            let (i, line) = rows.next().ok_or_else(|| {
                invalid(
                    path,
                    None,
                    "element vertex",
                    Some(n.to_string()),
                    format!("only {} vertices follow", points.len()),
                )
            })?;
            let words: Vec<&str> = line.split_whitespace().collect();
            let mut p = [0.0; 3];
            for (a, &k) in xyz.iter().enumerate() {
                let w = words.get(k).copied().unwrap_or("");
                p[a] = w.parse().map_err(|_| {
                    invalid(
                        path,
                        Some(header_lines + i + 1),
                        ["x", "y", "z"][a],
                        Some(w.to_string()),
                        "is not a number",
                    )
                })?;
            }
            points.push(Vector3::from(p));
        }
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_files_with_a_header_comments_and_commas() {
        let p = Path::new("scan.csv");
        let pts = parse_text(p, b"x,y,z,intensity\n# a comment\n0.1,0.2,0.3,7\n\n1 2 3\n").unwrap();
        assert_eq!(pts, vec![Vector3::new(0.1, 0.2, 0.3), Vector3::new(1.0, 2.0, 3.0)]);
        let e = parse_text(p, b"0 0 0\n1 2 oops\n").unwrap_err().to_string();
        assert_eq!(e, "scan.csv:2: z = oops: is not a number");
        let e = parse_text(p, b"0 0 0\n1 2\n").unwrap_err().to_string();
        assert_eq!(e, "scan.csv:2: point = \"1 2\": needs three numbers x y z");
    }

    #[test]
    fn ply_ascii_and_binary_give_the_same_points() {
        let p = Path::new("scan.ply");
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n0.5 1 2 255\n-1 0 0.25 0\n";
        let a = parse_ply(p, ascii).unwrap();
        let mut bin = b"ply\nformat binary_little_endian 1.0\ncomment made by a test\nelement vertex 2\nproperty uchar red\nproperty double x\nproperty double y\nproperty double z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
        for v in &a {
            bin.push(9);
            for c in v.iter() {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        assert_eq!(parse_ply(p, &bin).unwrap(), a);
        assert_eq!(a[0], Vector3::new(0.5, 1.0, 2.0));
        let e = parse_ply(p, &bin[..bin.len() - 1]).unwrap_err().to_string();
        assert!(e.contains("element vertex = 2: needs 2 × 25 bytes, the file has 49"), "{e}");
        let e = parse_ply(p, b"ply\nformat binary_big_endian 1.0\nend_header\n").unwrap_err().to_string();
        assert!(e.contains("format = binary_big_endian"), "{e}");
        let no_z = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n";
        let e = parse_ply(p, no_z).unwrap_err().to_string();
        assert!(e.contains("property = z: the vertex element has no such property"), "{e}");
    }
}
