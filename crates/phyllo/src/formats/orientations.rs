//! `orientations.csv` of `phyllo leaf-angles`: one row per manual region with a base and a
//! tip and per pair (the columns of [`crate::orientation::CSV_COLUMNS`]), read back by
//! `phyllo analyze` for the leaflets' orientation series (Biskup 2009, §5.1).
//!
//! `left`, `region` and `midvein_inclination_deg` are required; the other angle columns are
//! read where the table has them. An empty angle is one that could not be measured.

use std::path::Path;

use serde::Serialize;

use super::Table;
use crate::error::Result;

/// One region of one pair.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OrientationRecord {
    /// The pair's left image, as the table names it.
    pub left: String,
    /// The region's id.
    pub region: String,
    /// Signed inclination of the midvein, base to tip (°; tip below base is negative).
    pub midvein_inclination_deg: Option<f64>,
    /// The midvein's bearing from north (°).
    pub midvein_azimuth_deg: Option<f64>,
    /// Roll about the midvein (°).
    pub roll_deg: Option<f64>,
    /// Angle between the two halves of the blade (°; 180 = flat).
    pub dihedral_deg: Option<f64>,
    /// The line it was read from.
    #[serde(skip)]
    pub line: u64,
}

/// Reads an `orientations.csv`; errors name the file, line and column.
pub fn read(path: &Path) -> Result<Vec<OrientationRecord>> {
    from_table(Table::read(path)?)
}

/// [`read`] on a table already read.
pub fn from_table(t: Table) -> Result<Vec<OrientationRecord>> {
    let (left, region, incl) = (
        t.column("left")?,
        t.column("region")?,
        t.column("midvein_inclination_deg")?,
    );
    let (azimuth, roll, dihedral) = (
        t.optional_column("midvein_azimuth_deg"),
        t.optional_column("roll_deg"),
        t.optional_column("dihedral_deg"),
    );
    let angle = |line: u64, f: &[String], col: Option<usize>| -> Result<Option<f64>> {
        match col {
            Some(c) if !f[c].is_empty() => {
                let v: f64 = t.number(line, f, c)?;
                if !v.is_finite() {
                    return Err(t.error(line, format!("{} '{}' is not finite", t.header[c], f[c])));
                }
                Ok(Some(v))
            }
            _ => Ok(None),
        }
    };
    let mut out = Vec::with_capacity(t.rows.len());
    for (line, f) in &t.rows {
        if f[left].is_empty() || f[region].is_empty() {
            return Err(t.error(*line, "an empty left image or region: each row names both"));
        }
        out.push(OrientationRecord {
            left: f[left].clone(),
            region: f[region].clone(),
            midvein_inclination_deg: angle(*line, f, Some(incl))?,
            midvein_azimuth_deg: angle(*line, f, azimuth)?,
            roll_deg: angle(*line, f, roll)?,
            dihedral_deg: angle(*line, f, dihedral)?,
            line: *line,
        });
    }
    Ok(out)
}

/// The columns [`to_csv`] writes: those the reader reads.
pub const HEADER: [&str; 6] = [
    "left",
    "region",
    "midvein_inclination_deg",
    "midvein_azimuth_deg",
    "roll_deg",
    "dihedral_deg",
];

/// The records as CSV (the [`HEADER`] columns, angles in full precision, empty where not
/// measured): what [`from_table`] reads back unchanged.
pub fn to_csv(records: &[OrientationRecord]) -> Result<Vec<u8>> {
    let f = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    super::csv_bytes(
        &HEADER,
        records.iter().map(|r| {
            vec![
                r.left.clone(),
                r.region.clone(),
                f(r.midvein_inclination_deg),
                f(r.midvein_azimuth_deg),
                f(r.roll_deg),
                f(r.dihedral_deg),
            ]
        }),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<OrientationRecord>> {
        from_table(Table::parse(text.as_bytes(), Path::new("o.csv"))?)
    }

    #[test]
    fn reads_what_leaf_angles_writes() {
        let rows = crate::orientation::csv_rows("l.png", "r.png", &[("a".into(), None)]);
        let mut text = crate::orientation::CSV_COLUMNS.join(",");
        text += "\nl.png,r.png,b,80.00,-52.50,90.00,3.00,181.00,900,880\n";
        text += &rows[0].join(",");
        text += "\n";
        let r = parse(&text).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].region, "b");
        assert_eq!(r[0].midvein_inclination_deg, Some(-52.5));
        assert_eq!(r[0].dihedral_deg, Some(181.0));
        assert_eq!(
            (r[1].region.as_str(), r[1].midvein_inclination_deg),
            ("a", None)
        );
        let written = to_csv(&r).unwrap();
        let back = from_table(Table::parse(&written, Path::new("o.csv")).unwrap()).unwrap();
        let strip = |v: &[OrientationRecord]| -> Vec<OrientationRecord> {
            v.iter()
                .map(|r| OrientationRecord {
                    line: 0,
                    ..r.clone()
                })
                .collect()
        };
        assert_eq!(strip(&back), strip(&r));
    }

    #[test]
    fn bad_rows_name_the_line_and_column() {
        let e = parse("left,region,midvein_inclination_deg\nl.png,a,steep\n").unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("'steep'"),
            "{e}"
        );
        let e = parse("left,region,midvein_inclination_deg\nl.png,a,inf\n").unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        let e = parse("left,region,midvein_inclination_deg\n,a,1\n").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = parse("left,region\nl.png,a\n").unwrap_err();
        assert!(e.to_string().contains("midvein_inclination_deg"), "{e}");
    }
}
