//! The captures of a disc campaign: one stereo pair per row.
//!
//! CSV with the header `capture,time_h,plate,well,first,second` and optionally
//! `first_reference,second_reference` (the flat-field images of the two stage positions).
//! `time_h` in hours since the start; image paths are relative to the CSV file (the reader
//! joins them to its folder; the writer writes them as given).

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{Table, csv_bytes};
use crate::error::Result;

/// One row of the captures CSV.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Capture {
    /// Capture name.
    pub capture: String,
    /// Time (h since the start).
    pub time_h: f64,
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// First image of the pair.
    pub first: PathBuf,
    /// Second image.
    pub second: PathBuf,
    /// Flat-field references of the two positions.
    pub references: Option<(PathBuf, PathBuf)>,
    /// The line of the CSV it was read from (0 for a capture made in code), for errors.
    #[serde(skip)]
    pub line: u64,
}

/// Reads a captures CSV; errors name the file and line; paths are joined to the CSV's folder.
pub fn read(path: &Path) -> Result<Vec<Capture>> {
    from_table(Table::read(path)?)
}

/// [`read`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn from_table(t: Table) -> Result<Vec<Capture>> {
    let c: Vec<usize> = ["capture", "time_h", "plate", "well", "first", "second"]
        .iter()
        .map(|n| t.column(n))
        .collect::<Result<_>>()?;
    let refs = (
        t.optional_column("first_reference"),
        t.optional_column("second_reference"),
    );
    let base = t.path.parent().unwrap_or_else(|| Path::new("."));
    let mut out = Vec::with_capacity(t.rows.len());
    for (line, f) in &t.rows {
        let time_h: f64 = f[c[1]]
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| t.error(*line, format!("time_h '{}' is not a number", f[c[1]])))?;
        let references = match refs {
            (Some(a), Some(b)) if !f[a].is_empty() && !f[b].is_empty() => {
                Some((base.join(&f[a]), base.join(&f[b])))
            }
            _ => None,
        };
        out.push(Capture {
            capture: f[c[0]].clone(),
            time_h,
            plate: f[c[2]].clone(),
            well: f[c[3]].clone(),
            first: base.join(&f[c[4]]),
            second: base.join(&f[c[5]]),
            references,
            line: *line,
        });
    }
    Ok(out)
}

/// Writes a captures CSV (with the reference columns when any capture has references).
pub fn write(path: &Path, captures: &[Capture]) -> Result<()> {
    crate::error::write_file(path, to_csv(captures)?)
}

/// The bytes [`write`] writes.
pub fn to_csv(captures: &[Capture]) -> Result<Vec<u8>> {
    let with_refs = captures.iter().any(|c| c.references.is_some());
    let mut header = vec!["capture", "time_h", "plate", "well", "first", "second"];
    if with_refs {
        header.extend(["first_reference", "second_reference"]);
    }
    let s = |p: &Path| p.display().to_string();
    csv_bytes(
        &header,
        captures.iter().map(|c| {
            let mut f = vec![
                c.capture.clone(),
                c.time_h.to_string(),
                c.plate.clone(),
                c.well.clone(),
                s(&c.first),
                s(&c.second),
            ];
            if with_refs {
                let (a, b) = c
                    .references
                    .as_ref()
                    .map_or((String::new(), String::new()), |(a, b)| (s(a), s(b)));
                f.extend([a, b]);
            }
            f
        }),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn round_trip_relative_to_the_file() {
        let dir = std::env::temp_dir().join(format!("phyllo-captures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let caps = vec![Capture {
            capture: "night 1, 02:00".into(),
            time_h: 20.5,
            plate: "P1".into(),
            well: "B3".into(),
            first: "img/a b.png".into(),
            second: "img/b.png".into(),
            references: Some(("ref/1.png".into(), "ref/2.png".into())),
            line: 2,
        }];
        let p = dir.join("captures.csv");
        write(&p, &caps).unwrap();
        let back = read(&p).unwrap();
        assert_eq!(back[0].capture, caps[0].capture);
        assert_eq!(back[0].first, dir.join("img/a b.png"));
        assert_eq!(
            back[0].references,
            Some((dir.join("ref/1.png"), dir.join("ref/2.png")))
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
