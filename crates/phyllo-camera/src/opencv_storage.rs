//! Reading OpenCV FileStorage files (YAML and XML) as OpenCV's calibration samples write them:
//! top-level scalars (`image_width: 640`) and `!!opencv-matrix` / `type_id="opencv-matrix"`
//! nodes with `rows`, `cols`, `dt` and `data`. Sequences and nested maps other than matrices
//! are skipped.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{CameraError, Result};

/// A value of a FileStorage file.
#[derive(Clone, Debug, PartialEq)]
pub enum Node {
    /// A number.
    Scalar(f64),
    /// A `rows × cols` matrix, row-major.
    Matrix {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Row-major values.
        data: Vec<f64>,
    },
}

fn err(path: &Path, reason: impl Into<String>) -> CameraError {
    CameraError::RigFile {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn number(path: &Path, key: &str, s: &str) -> Result<f64> {
    let t = s.trim().trim_end_matches(',');
    let v: f64 = match t.to_ascii_lowercase().as_str() {
        ".nan" | "nan" => f64::NAN,
        ".inf" | "inf" => f64::INFINITY,
        "-.inf" | "-inf" => f64::NEG_INFINITY,
        _ => t
            .parse()
            .map_err(|_| err(path, format!("{key}: {t:?} is not a number")))?,
    };
    Ok(v)
}

fn matrix(
    path: &Path,
    key: &str,
    rows: Option<f64>,
    cols: Option<f64>,
    data: Vec<f64>,
) -> Result<Node> {
    let (Some(rows), Some(cols)) = (rows, cols) else {
        return Err(err(path, format!("{key}: matrix without rows or cols")));
    };
    let (rows, cols) = (rows as usize, cols as usize);
    if rows.checked_mul(cols) != Some(data.len()) {
        return Err(err(
            path,
            format!("{key}: {rows}x{cols} matrix has {} values", data.len()),
        ));
    }
    Ok(Node::Matrix { rows, cols, data })
}

/// Reads the top-level scalars and matrices of a FileStorage YAML or XML file.
pub fn read(path: &Path) -> Result<BTreeMap<String, Node>> {
    parse(
        &crate::read_text_limited(path, crate::rigfile::MAX_RIG_FILE_BYTES)?,
        path,
    )
}

/// [`read`] on text already read; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<BTreeMap<String, Node>> {
    if text.trim_start().starts_with("<?xml") || text.trim_start().starts_with("<opencv_storage") {
        read_xml(path, text)
    } else {
        read_yaml(path, text)
    }
}

fn read_yaml(path: &Path, text: &str) -> Result<BTreeMap<String, Node>> {
    let mut out = BTreeMap::new();
    let lines: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        i += 1;
        if line.starts_with('%')
            || line.starts_with("---")
            || line.trim().is_empty()
            || line.starts_with(' ')
            || line.starts_with('#')
        {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            continue;
        };
        let (key, value) = (key.trim().to_string(), value.trim());
        if value.starts_with("!!opencv-matrix") {
            let (mut rows, mut cols, mut data) = (None, None, Vec::new());
            while i < lines.len() && lines[i].starts_with(' ') {
                let l = lines[i].trim();
                i += 1;
                if let Some(v) = l.strip_prefix("rows:") {
                    rows = Some(number(path, &key, v)?);
                } else if let Some(v) = l.strip_prefix("cols:") {
                    cols = Some(number(path, &key, v)?);
                } else if let Some(v) = l.strip_prefix("data:") {
                    let mut body = v.trim().trim_start_matches('[').to_string();
                    while !body.contains(']') && i < lines.len() {
                        body.push(' ');
                        body.push_str(lines[i].trim());
                        i += 1;
                    }
                    let body = body.split(']').next().unwrap_or_default();
                    for tok in body
                        .split(|c: char| c == ',' || c.is_whitespace())
                        .filter(|t| !t.is_empty())
                    {
                        data.push(number(path, &key, tok)?);
                    }
                }
            }
            out.insert(key.clone(), matrix(path, &key, rows, cols, data)?);
        } else if !value.is_empty()
            && !value.starts_with('[')
            && !value.starts_with('"')
            && !value.starts_with('{')
            && let Ok(v) = number(path, &key, value)
        {
            out.insert(key, Node::Scalar(v));
        }
    }
    Ok(out)
}

/// The text between `<tag ...>` and `</tag>` starting the search at `from`.
fn element<'a>(text: &'a str, tag: &str) -> Option<&'a str> {
    let open = text.find(&format!("<{tag}"))?;
    let start = open + text[open..].find('>')? + 1;
    let end = start + text[start..].find(&format!("</{tag}>"))?;
    Some(&text[start..end])
}

fn read_xml(path: &Path, text: &str) -> Result<BTreeMap<String, Node>> {
    let body =
        element(text, "opencv_storage").ok_or_else(|| err(path, "no <opencv_storage> element"))?;
    let mut out = BTreeMap::new();
    let mut rest = body;
    while let Some(open) = rest.find('<') {
        let after = &rest[open + 1..];
        let name_end = after
            .find(|c: char| c == '>' || c.is_whitespace())
            .unwrap_or(after.len());
        let name = after[..name_end].to_string();
        if name.starts_with('/')
            || name.starts_with('!')
            || name.starts_with('?')
            || name.is_empty()
        {
            rest = &after[name_end..];
            continue;
        }
        let close = format!("</{name}>");
        let Some(tag_end) = after.find('>') else {
            break;
        };
        // The closing tag is looked for after the opening one ends (the fuzz target
        // rig_opencv found `<M1 a="</M1>">`, whose closing tag comes first).
        let Some(close_at) = after[tag_end..].find(&close).map(|k| tag_end + k) else {
            break;
        };
        let attrs = &after[..tag_end];
        let inner = &after[tag_end + 1..close_at];
        if attrs.contains("opencv-matrix") {
            let field = |t: &str| element(inner, t).map(str::trim);
            let rows = field("rows").map(|v| number(path, &name, v)).transpose()?;
            let cols = field("cols").map(|v| number(path, &name, v)).transpose()?;
            let data = field("data")
                .unwrap_or_default()
                .split_whitespace()
                .map(|t| number(path, &name, t))
                .collect::<Result<Vec<_>>>()?;
            out.insert(name.clone(), matrix(path, &name, rows, cols, data)?);
        } else if let Ok(v) = number(path, &name, inner) {
            out.insert(name.clone(), Node::Scalar(v));
        }
        rest = &after[close_at + close.len()..];
    }
    Ok(out)
}
