//! The light model's tables:
//!
//! - **fluorescence curves** (`curves.csv`, as a Mini-PAM export is laid out): a `ppfd`
//!   (or `par`) column, and `etr`, `dfm` (ΔF/Fm′; also `yield` or `y`) and/or `npq`; any
//!   other columns (a group such as `co2`, `plot`, `block`, `leaf`) are carried. An empty
//!   response field leaves that point out of that response's fit.
//! - **capture times** (`times.csv`): `left` (a pair's left image, as in `patches.csv`) and
//!   `time` (ISO 8601 with its UTC offset), and optionally `plot`, `treatment`, `block` and
//!   `slot` (a label pooling the pairs of one measurement round, default the time as
//!   written).
//! - **light** (`ppfd.csv`): `time`, and either `ppfd_dir_horizontal` (or
//!   `ppfd_dir_normal`) with `ppfd_diff`, or `ppfd_global` (split by Erbs et al. 1982).
//!   Values in µmol m⁻² s⁻¹. A pair's light is interpolated linearly in time between the
//!   rows around it; a pair more than `max_gap_min` from every row is an error.
//!
//! Every error names the file and the line.

use std::collections::BTreeMap;
use std::path::Path;

use phyllo_light::time::ZonedTime;

use crate::error::{Error, Result};
use crate::formats::Table;

fn first_column(t: &Table, names: &[&str]) -> Option<usize> {
    names.iter().find_map(|n| t.optional_column(n))
}

fn number(t: &Table, line: u64, fields: &[String], col: usize) -> Result<Option<f64>> {
    let text = fields[col].as_str();
    if text.is_empty() {
        return Ok(None);
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        _ => Err(t.error(
            line,
            format!("{} '{text}' is not a finite number", t.header[col]),
        )),
    }
}

fn time(t: &Table, line: u64, text: &str) -> Result<ZonedTime> {
    ZonedTime::parse(text).map_err(|e| t.error(line, e.to_string()))
}

/// One row of a fluorescence table.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvePoint {
    /// Line in the file.
    pub line: u64,
    /// PPFD at the leaf (µmol m⁻² s⁻¹).
    pub ppfd: f64,
    /// ETR as measured, if given.
    pub etr: Option<f64>,
    /// ΔF/Fm′, if given.
    pub dfm: Option<f64>,
    /// NPQ, if given.
    pub npq: Option<f64>,
    /// Every column by its (lower-case) name, as text.
    pub fields: BTreeMap<String, String>,
}

/// Reads a fluorescence table.
pub fn read_curves(path: &Path) -> Result<Vec<CurvePoint>> {
    curves_from_table(Table::read(path)?)
}

/// [`read_curves`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn curves_from_table(t: Table) -> Result<Vec<CurvePoint>> {
    let cp = first_column(&t, &["ppfd", "par"]).ok_or_else(|| {
        t.error(
            1,
            "no 'ppfd' (or 'par') column: the light at each measurement",
        )
    })?;
    let (ce, cd, cn) = (
        first_column(&t, &["etr"]),
        first_column(&t, &["dfm", "yield", "y", "df/fm'"]),
        first_column(&t, &["npq"]),
    );
    if ce.is_none() && cd.is_none() && cn.is_none() {
        return Err(t.error(
            1,
            "no response column: expected 'etr', 'dfm' (ΔF/Fm′) or 'npq'",
        ));
    }
    let mut out = Vec::with_capacity(t.rows.len());
    for (line, f) in &t.rows {
        let ppfd =
            number(&t, *line, f, cp)?.ok_or_else(|| t.error(*line, "the ppfd field is empty"))?;
        if ppfd < 0.0 {
            return Err(t.error(*line, format!("ppfd {ppfd} is negative")));
        }
        let get = |c: Option<usize>| c.map_or(Ok(None), |c| number(&t, *line, f, c));
        out.push(CurvePoint {
            line: *line,
            ppfd,
            etr: get(ce)?,
            dfm: get(cd)?,
            npq: get(cn)?,
            fields: t.header.iter().cloned().zip(f.iter().cloned()).collect(),
        });
    }
    if out.is_empty() {
        return Err(t.error(1, "no measurements"));
    }
    Ok(out)
}

/// One pair's capture.
#[derive(Clone, Debug, PartialEq)]
pub struct Capture {
    /// Its time.
    pub time: ZonedTime,
    /// The plot (default "all").
    pub plot: String,
    /// The treatment (default the plot).
    pub treatment: String,
    /// The block, if given.
    pub block: Option<String>,
    /// The measurement round.
    pub slot: String,
}

/// Reads a capture-times table, keyed by left image.
pub fn read_times(path: &Path) -> Result<BTreeMap<String, Capture>> {
    times_from_table(Table::read(path)?)
}

/// [`read_times`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn times_from_table(t: Table) -> Result<BTreeMap<String, Capture>> {
    let (cl, ct) = (t.column("left")?, t.column("time")?);
    let (cp, ctr, cb, cs) = (
        t.optional_column("plot"),
        t.optional_column("treatment"),
        t.optional_column("block"),
        t.optional_column("slot"),
    );
    let mut out = BTreeMap::new();
    for (line, f) in &t.rows {
        let text = |c: Option<usize>| c.map(|c| f[c].clone()).filter(|s| !s.is_empty());
        let plot = text(cp).unwrap_or_else(|| "all".to_string());
        let capture = Capture {
            time: time(&t, *line, &f[ct])?,
            treatment: text(ctr).unwrap_or_else(|| plot.clone()),
            plot,
            block: text(cb),
            slot: text(cs).unwrap_or_else(|| f[ct].clone()),
        };
        if out.insert(f[cl].clone(), capture).is_some() {
            return Err(t.error(*line, format!("left image '{}' is listed twice", f[cl])));
        }
    }
    if out.is_empty() {
        return Err(t.error(1, "no captures"));
    }
    Ok(out)
}

/// What a light row gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightValues {
    /// Direct (on the horizontal) and diffuse PPFD.
    Horizontal {
        /// Direct on the horizontal.
        direct: f64,
        /// Diffuse.
        diffuse: f64,
    },
    /// Direct normal to the beam and diffuse.
    Normal {
        /// Direct normal to the beam.
        direct: f64,
        /// Diffuse.
        diffuse: f64,
    },
    /// Global PPFD on the horizontal, to be split.
    Global(f64),
}

impl LightValues {
    fn lerp(a: &Self, b: &Self, w: f64) -> Self {
        let m = |x: f64, y: f64| x + (y - x) * w;
        match (*a, *b) {
            (
                Self::Horizontal {
                    direct: d0,
                    diffuse: f0,
                },
                Self::Horizontal {
                    direct: d1,
                    diffuse: f1,
                },
            ) => Self::Horizontal {
                direct: m(d0, d1),
                diffuse: m(f0, f1),
            },
            (
                Self::Normal {
                    direct: d0,
                    diffuse: f0,
                },
                Self::Normal {
                    direct: d1,
                    diffuse: f1,
                },
            ) => Self::Normal {
                direct: m(d0, d1),
                diffuse: m(f0, f1),
            },
            (Self::Global(g0), Self::Global(g1)) => Self::Global(m(g0, g1)),
            _ => *a,
        }
    }
}

/// The light table, in time order.
#[derive(Clone, Debug)]
pub struct LightTable {
    /// The file.
    pub path: std::path::PathBuf,
    /// (time, values) in time order.
    pub rows: Vec<(ZonedTime, LightValues)>,
}

/// Reads a light table.
pub fn read_ppfd(path: &Path) -> Result<LightTable> {
    ppfd_from_table(Table::read(path)?)
}

/// [`read_ppfd`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn ppfd_from_table(t: Table) -> Result<LightTable> {
    let ct = t.column("time")?;
    let (ch, cn, cf, cg) = (
        t.optional_column("ppfd_dir_horizontal"),
        t.optional_column("ppfd_dir_normal"),
        t.optional_column("ppfd_diff"),
        t.optional_column("ppfd_global"),
    );
    let kind = match (ch, cn, cf, cg) {
        (Some(h), None, Some(f), _) => (0, h, f),
        (None, Some(n), Some(f), _) => (1, n, f),
        (None, None, None, Some(g)) => (2, g, g),
        (Some(_), Some(_), _, _) => {
            return Err(t.error(1, "give ppfd_dir_horizontal or ppfd_dir_normal, not both"));
        }
        _ => {
            return Err(t.error(
                1,
                "the PPFD columns are missing: expected ppfd_dir_horizontal (or ppfd_dir_normal) \
                 with ppfd_diff, or ppfd_global",
            ));
        }
    };
    let mut rows = Vec::with_capacity(t.rows.len());
    for (line, f) in &t.rows {
        let tm = time(&t, *line, &f[ct])?;
        let get = |c: usize| -> Result<f64> {
            let v = number(&t, *line, f, c)?
                .ok_or_else(|| t.error(*line, format!("{} is empty", t.header[c])))?;
            if v < 0.0 {
                return Err(t.error(*line, format!("{} {v} is negative", t.header[c])));
            }
            Ok(v)
        };
        let values = match kind {
            (0, d, f) => LightValues::Horizontal {
                direct: get(d)?,
                diffuse: get(f)?,
            },
            (1, d, f) => LightValues::Normal {
                direct: get(d)?,
                diffuse: get(f)?,
            },
            (_, g, _) => LightValues::Global(get(g)?),
        };
        rows.push((tm, values));
    }
    if rows.is_empty() {
        return Err(t.error(1, "no rows"));
    }
    rows.sort_by(|a, b| a.0.unix_s.total_cmp(&b.0.unix_s));
    Ok(LightTable {
        path: t.path.clone(),
        rows,
    })
}

impl LightTable {
    /// The light at `time`: interpolated between the rows around it, or the nearest row
    /// within `max_gap_min` outside the table's span.
    pub fn at(&self, time: &ZonedTime, max_gap_min: f64) -> Result<LightValues> {
        let s = time.unix_s;
        let gap = max_gap_min * 60.0;
        let (first, last) = (&self.rows[0], &self.rows[self.rows.len() - 1]);
        let out_of_span = |row: &(ZonedTime, LightValues)| {
            if (row.0.unix_s - s).abs() <= gap {
                Ok(row.1)
            } else {
                Err(Error::table(
                    &self.path,
                    1,
                    format!(
                        "no light for {}: the table runs from {} to {} (allowed gap {max_gap_min} min)",
                        time.to_rfc3339(),
                        first.0.to_rfc3339(),
                        last.0.to_rfc3339()
                    ),
                ))
            }
        };
        if s <= first.0.unix_s {
            return out_of_span(first);
        }
        if s >= last.0.unix_s {
            return out_of_span(last);
        }
        let i = self.rows.partition_point(|r| r.0.unix_s <= s);
        let (a, b) = (&self.rows[i - 1], &self.rows[i]);
        let span = b.0.unix_s - a.0.unix_s;
        let w = if span > 0.0 {
            (s - a.0.unix_s) / span
        } else {
            0.0
        };
        Ok(LightValues::lerp(&a.1, &b.1, w))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    fn file(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("phyllo-light-tables-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let p = file(
            "t1.csv",
            "left,time\na.png,2006-08-01T09:00:00-05:00\nb.png,2006-08-01T09:00:00\n",
        );
        let e = read_times(&p).unwrap_err().to_string();
        assert!(
            e.contains("t1.csv") && e.contains("line 3") && e.contains("no time zone"),
            "{e}"
        );
        let p = file("p1.csv", "time,direct\n2006-08-01T09:00:00-05:00,100\n");
        let e = read_ppfd(&p).unwrap_err().to_string();
        assert!(
            e.contains("p1.csv") && e.contains("PPFD columns are missing"),
            "{e}"
        );
        let p = file("c1.csv", "ppfd,etr\n100,20\n200,abc\n");
        let e = read_curves(&p).unwrap_err().to_string();
        assert!(
            e.contains("c1.csv") && e.contains("line 3") && e.contains("abc"),
            "{e}"
        );
        let p = file(
            "p2.csv",
            "time,ppfd_dir_horizontal,ppfd_diff\n2006-08-01T09:00:00-05:00,100,50\n2006-08-01T10:00:00-05:00,300,70\n",
        );
        let t = read_ppfd(&p).unwrap();
        let mid = ZonedTime::parse("2006-08-01T14:30:00Z").unwrap();
        assert_eq!(
            t.at(&mid, 30.0).unwrap(),
            LightValues::Horizontal {
                direct: 200.0,
                diffuse: 60.0
            }
        );
        let late = ZonedTime::parse("2006-08-01T12:00:00-05:00").unwrap();
        assert!(
            t.at(&late, 30.0)
                .unwrap_err()
                .to_string()
                .contains("no light for")
        );
    }
}
