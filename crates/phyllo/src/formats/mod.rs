//! phyllo's file formats: one module per format, its reader beside its writer, so that what one
//! workflow writes the next reads through the same type.
//!
//! | module | file | written by | read by |
//! |---|---|---|---|
//! | [`patches`] | `patches.csv`: one row per leaf patch | leaf angles, demo | analyze |
//! | [`observations`] | `observations.csv`: one row per disc and capture | disc campaign | (tables, the platform) |
//! | [`growth`] | `growth.csv`: RGR per plant between captures | disc campaign | (tables) |
//! | [`layout`] | plate layout CSV: treatment, genotype, leaf per well | (the user, the platform) | disc campaign |
//! | [`captures`] | captures CSV: one stereo pair per capture, plate and well | (the user, acquisition) | disc campaign |
//! | [`orientations`] | `orientations.csv`: a leaflet's midvein inclination, roll and dihedral per pair | leaf angles ([`crate::orientation`]) | analyze |
//! | [`keyed`] | `left,group` and `left,hours` tables | (the user) | analyze |
//! | [`series`] | `series.csv`: MTA per group and time | analyze | (tables) |
//! | [`rois`] | ROI JSON: manual leaf regions as polygons | (the user) | leaf angles |
//!
//! CSV is read and written with the `csv` crate: fields holding a comma, a quote or a line break
//! are quoted (RFC 4180), headers are matched by name (trimmed, any case), blank lines and lines
//! starting with `#` are skipped, and every error names the file and the line.

pub mod captures;
pub mod growth;
pub mod keyed;
pub mod layout;
pub mod observations;
pub mod orientations;
pub mod patches;
pub mod rois;
pub mod series;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The largest table file read: 64 MiB (some 300,000 observations or leaf patches).
pub const MAX_TABLE_BYTES: u64 = 64 << 20;

/// The largest settings, ROI or views file read: 16 MiB.
pub const MAX_TEXT_FILE_BYTES: u64 = 16 << 20;

/// A CSV table read whole: its header (trimmed, lower-case) and its rows with their 1-based
/// line numbers.
#[derive(Clone, Debug)]
pub struct Table {
    /// The file.
    pub path: PathBuf,
    /// Column names, trimmed and lower-case.
    pub header: Vec<String>,
    /// (line, fields) per row, fields trimmed; every row has at least as many fields as the
    /// header.
    pub rows: Vec<(u64, Vec<String>)>,
}

impl Table {
    /// Reads a table; errors name the file and line (a missing file, a row shorter than the
    /// header, text that is not UTF-8, a quote left open).
    /// Files over [`MAX_TABLE_BYTES`] are refused before they are read.
    pub fn read(path: &Path) -> Result<Self> {
        let text = phyllo_image::io::read_file_limited(path, MAX_TABLE_BYTES)
            .map_err(|e| Error::io("read", path, e))?;
        Self::parse(&text, path)
    }

    /// [`Table::read`] on bytes already read; `path` names them in errors.
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Self> {
        // Comment lines (`#` after optional blanks) become empty lines, which the reader
        // skips, so that byte offsets and line numbers stay those of the file.
        // A line inside a quoted field is not a comment (the fuzz target csv_times found
        // such a line blanked).
        let mut text = bytes.to_vec();
        let (mut start, mut in_quotes) = (0, false);
        while start < text.len() {
            let end = text[start..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(text.len(), |k| start + k);
            let first = text[start..end]
                .iter()
                .position(|b| !b.is_ascii_whitespace());
            if !in_quotes && first.is_some_and(|k| text[start + k] == b'#') {
                text[start..end].fill(b' ');
            } else {
                in_quotes = quoted_after(&text[start..end], in_quotes);
            }
            start = end + 1;
        }
        let bytes = text.as_slice();
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(bytes);
        let mut header: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        // Line numbers counted from the byte offsets (the reader's own count skips comment
        // lines).
        let (mut seen, mut line) = (0usize, 1u64);
        let mut line_at = |byte: usize| {
            // A record's position may be that of the blank lines the reader skipped before it.
            let mut byte = byte.min(bytes.len());
            while byte < bytes.len() && matches!(bytes[byte], b'\n' | b'\r') {
                byte += 1;
            }
            if byte > seen {
                line += bytes[seen..byte].iter().filter(|&&b| b == b'\n').count() as u64;
                seen = byte;
            }
            line
        };
        for record in reader.records() {
            let record = record.map_err(|e| csv_error(path, &e, bytes))?;
            let line = line_at(record.position().map_or(0, |p| p.byte() as usize));
            let fields: Vec<String> = record.iter().map(str::to_string).collect();
            if fields.iter().all(String::is_empty) {
                continue;
            }
            match &header {
                None => header = Some(fields.iter().map(|f| f.to_lowercase()).collect()),
                Some(h) => {
                    if fields.len() < h.len() {
                        return Err(Error::table(
                            path,
                            line,
                            format!("{} fields, the header has {}", fields.len(), h.len()),
                        ));
                    }
                    rows.push((line, fields));
                }
            }
        }
        let header = header.ok_or_else(|| Error::table(path, 1, "empty file: no header"))?;
        Ok(Self {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    /// The index of column `name`; an error names the file and the column.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.optional_column(name)
            .ok_or_else(|| Error::table(&self.path, 1, format!("no column '{name}' in the header")))
    }

    /// The index of column `name`, if the table has it.
    pub fn optional_column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// An error at `line` of this table.
    pub fn error(&self, line: u64, reason: impl Into<String>) -> Error {
        Error::table(&self.path, line, reason)
    }

    /// Field `col` of a row parsed as a number; an error names the line, column and text.
    pub fn number<T: std::str::FromStr>(
        &self,
        line: u64,
        fields: &[String],
        col: usize,
    ) -> Result<T> {
        let text = &fields[col];
        text.parse::<T>().map_err(|_| {
            self.error(
                line,
                format!("{} '{text}' is not a number", self.header[col]),
            )
        })
    }
}

/// Whether a quoted field is still open after `line`, given whether one was open before it
/// (RFC 4180 as the `csv` crate reads it: a quote opens a field only at its start, `""` inside
/// a quoted field is a quote).
fn quoted_after(line: &[u8], mut in_quotes: bool) -> bool {
    let (mut i, mut field_start) = (0, !in_quotes);
    while i < line.len() {
        let b = line[i];
        if in_quotes {
            if b == b'"' {
                if line.get(i + 1) == Some(&b'"') {
                    i += 1;
                } else {
                    in_quotes = false;
                }
            }
        } else if b == b',' {
            field_start = true;
            i += 1;
            continue;
        } else if field_start && b == b'"' {
            in_quotes = true;
        }
        field_start = false;
        i += 1;
    }
    in_quotes
}

fn csv_error(path: &Path, e: &csv::Error, bytes: &[u8]) -> Error {
    let line = e.position().map_or(0, |p| {
        let byte = (p.byte() as usize).min(bytes.len());
        bytes[..byte].iter().filter(|&&b| b == b'\n').count() as u64 + 1
    });
    let reason = match e.kind() {
        csv::ErrorKind::Utf8 { .. } => "not valid UTF-8 text".to_string(),
        _ => e.to_string(),
    };
    Error::table(path, line, reason)
}

/// Writes a CSV file: the header, then the rows (fields quoted where RFC 4180 needs it).
pub fn write_csv<R, F>(path: &Path, header: &[&str], rows: R) -> Result<()>
where
    R: IntoIterator<Item = Vec<F>>,
    F: AsRef<[u8]>,
{
    crate::error::write_file(path, csv_bytes(header, rows)?)
}

/// The bytes of a CSV file ([`write_csv`]).
pub fn csv_bytes<R, F>(header: &[&str], rows: R) -> Result<Vec<u8>>
where
    R: IntoIterator<Item = Vec<F>>,
    F: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .flexible(false)
        .from_writer(Vec::new());
    let bad = |e: csv::Error| Error::Encode {
        what: "a CSV table".into(),
        source: Box::new(e),
    };
    w.write_record(header).map_err(bad)?;
    // Rows whose first field starts with `#` would read back as comment lines (the fuzz
    // target csv_groups found keys lost that way): their first field is quoted.
    let mut comment_like = Vec::new();
    for r in rows {
        if r.first().is_some_and(|f| {
            String::from_utf8_lossy(f.as_ref())
                .trim_start()
                .starts_with('#')
        }) {
            w.flush().map_err(|e| bad(e.into()))?;
            comment_like.push(w.get_ref().len());
        }
        w.write_record(&r).map_err(bad)?;
    }
    let mut out = w.into_inner().map_err(|e| Error::Encode {
        what: "a CSV table".into(),
        source: e.to_string().into(),
    })?;
    for &start in comment_like.iter().rev() {
        if out.get(start) == Some(&b'"') {
            continue; // quoted already
        }
        // Unquoted, so the field holds no comma, quote or line break.
        let end = out[start..]
            .iter()
            .position(|&b| matches!(b, b',' | b'\n' | b'\r'))
            .map_or(out.len(), |k| start + k);
        out.insert(end, b'"');
        out.insert(start, b'"');
    }
    Ok(out)
}

/// `v` with `digits` decimals, or an empty field.
pub(crate) fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or(String::new(), |v| format!("{v:.digits$}"))
}

/// An empty field as `None`, else the parsed number.
pub(crate) fn opt_number(
    table: &Table,
    line: u64,
    fields: &[String],
    col: usize,
) -> Result<Option<f64>> {
    if fields[col].is_empty() {
        Ok(None)
    } else {
        table.number(line, fields, col).map(Some)
    }
}
