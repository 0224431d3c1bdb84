//! `series.csv` of `phyllo analyze`: the mean tilt angle of each group at each capture time.
//!
//! Columns: `group,hours,patches,mta_deg,mta_running_deg,fwhm_deg` and, with resampling,
//! `mta_resampled_deg,mta_resampled_sd_deg,mta_resampled_running_deg,budget_reached` (empty
//! where no patch was drawn). Angles in degrees, the running mean over the configured window.

use std::path::Path;

use super::{Table, csv_bytes, opt, opt_number};
use crate::error::Result;

/// The columns without resampling.
pub const HEADER: [&str; 6] = [
    "group",
    "hours",
    "patches",
    "mta_deg",
    "mta_running_deg",
    "fwhm_deg",
];

/// The columns resampling adds.
pub const RESAMPLED: [&str; 4] = [
    "mta_resampled_deg",
    "mta_resampled_sd_deg",
    "mta_resampled_running_deg",
    "budget_reached",
];

/// The resampled MTA of one time point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResampledPoint {
    /// Mean MTA over the draws (degrees).
    pub mta_deg: f64,
    /// Its SD over the draws.
    pub mta_sd_deg: f64,
    /// Its running mean.
    pub mta_running_deg: f64,
    /// Whether the draws reached the leaf-area budget.
    pub budget_reached: bool,
}

/// One group at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesRow {
    /// The group.
    pub group: String,
    /// Time (h).
    pub hours: f64,
    /// Kept patches at this time.
    pub patches: usize,
    /// MTA (degrees; NaN without patches).
    pub mta_deg: f64,
    /// Its running mean.
    pub mta_running_deg: f64,
    /// FWHM of the zenith distribution (degrees).
    pub fwhm_deg: Option<f64>,
    /// With resampling: the resampled MTA, `None` where nothing was drawn.
    pub resampled: Option<ResampledPoint>,
}

/// Writes `series.csv`; `with_resampling` adds the resampled columns.
pub fn write(path: &Path, rows: &[SeriesRow], with_resampling: bool) -> Result<()> {
    crate::error::write_file(path, to_csv(rows, with_resampling)?)
}

/// The bytes [`write`] writes.
pub fn to_csv(rows: &[SeriesRow], with_resampling: bool) -> Result<Vec<u8>> {
    let mut header = HEADER.to_vec();
    if with_resampling {
        header.extend(RESAMPLED);
    }
    csv_bytes(
        &header,
        rows.iter().map(|r| {
            let mut f = vec![
                r.group.clone(),
                format!("{:.4}", r.hours),
                r.patches.to_string(),
                format!("{:.3}", r.mta_deg),
                format!("{:.3}", r.mta_running_deg),
                opt(r.fwhm_deg, 2),
            ];
            if with_resampling {
                match &r.resampled {
                    Some(p) => f.extend([
                        format!("{:.3}", p.mta_deg),
                        format!("{:.3}", p.mta_sd_deg),
                        format!("{:.3}", p.mta_running_deg),
                        p.budget_reached.to_string(),
                    ]),
                    None => f.extend([String::new(), String::new(), String::new(), String::new()]),
                }
            }
            f
        }),
    )
}

/// Reads a `series.csv`.
pub fn read(path: &Path) -> Result<Vec<SeriesRow>> {
    from_table(Table::read(path)?)
}

/// [`read`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn from_table(t: Table) -> Result<Vec<SeriesRow>> {
    let c: Vec<usize> = HEADER.iter().map(|n| t.column(n)).collect::<Result<_>>()?;
    let r: Option<Vec<usize>> = RESAMPLED.iter().map(|n| t.optional_column(n)).collect();
    t.rows
        .iter()
        .map(|(line, f)| {
            let line = *line;
            let resampled = match &r {
                Some(r) if !f[r[0]].is_empty() => Some(ResampledPoint {
                    mta_deg: t.number(line, f, r[0])?,
                    mta_sd_deg: t.number(line, f, r[1])?,
                    mta_running_deg: t.number(line, f, r[2])?,
                    budget_reached: f[r[3]] == "true",
                }),
                _ => None,
            };
            Ok(SeriesRow {
                group: f[c[0]].clone(),
                hours: t.number(line, f, c[1])?,
                patches: t.number(line, f, c[2])?,
                mta_deg: t.number(line, f, c[3])?,
                mta_running_deg: t.number(line, f, c[4])?,
                fwhm_deg: opt_number(&t, line, f, c[5])?,
                resampled,
            })
        })
        .collect()
}
