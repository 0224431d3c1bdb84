//! `growth.csv`: the relative growth rate of each plant between consecutive valid captures.
//!
//! Columns: `plant_id,treatment,time_h,rgr_a2d_percent_per_h,rgr_a3d_percent_per_h,
//! rgr_a2d_percent_per_day,rgr_a3d_percent_per_day`; `time_h` is the midpoint of the two
//! captures, RGR = 100 · ln(A₂/A₁)/(t₂ − t₁) in %/h (A3D with the configured running mean),
//! and the same × 24 in %/day.

use std::path::Path;

use serde::Serialize;

use super::{Table, write_csv};
use crate::error::Result;

/// The header, in column order.
pub const HEADER: [&str; 7] = [
    "plant_id",
    "treatment",
    "time_h",
    "rgr_a2d_percent_per_h",
    "rgr_a3d_percent_per_h",
    "rgr_a2d_percent_per_day",
    "rgr_a3d_percent_per_day",
];

/// RGR of one plant between two captures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Growth {
    /// Plant id.
    pub plant_id: String,
    /// Treatment.
    pub treatment: String,
    /// Midpoint time (h).
    pub time_h: f64,
    /// RGR of A2D (%/h).
    pub rgr_a2d_percent_per_h: f64,
    /// RGR of A3D (%/h), running mean applied when configured.
    pub rgr_a3d_percent_per_h: f64,
}

impl Growth {
    fn fields(&self) -> Vec<String> {
        vec![
            self.plant_id.clone(),
            self.treatment.clone(),
            format!("{:.3}", self.time_h),
            format!("{:.4}", self.rgr_a2d_percent_per_h),
            format!("{:.4}", self.rgr_a3d_percent_per_h),
            per_day(self.rgr_a2d_percent_per_h),
            per_day(self.rgr_a3d_percent_per_h),
        ]
    }
}

/// A %/day column: 24 × the %/h value as written (4 decimals), so that a file read and
/// written again is the same file (the fuzz target `csv_tables` found that 24 × the unrounded
/// value is not).
fn per_day(percent_per_h: f64) -> String {
    let written: f64 = format!("{percent_per_h:.4}")
        .parse()
        .unwrap_or(percent_per_h);
    format!("{:.3}", 24.0 * written)
}

/// Writes `growth.csv`.
pub fn write(path: &Path, growth: &[Growth]) -> Result<()> {
    write_csv(path, &HEADER, growth.iter().map(Growth::fields))
}

/// The bytes of `growth.csv` ([`write`]), for a download.
pub fn to_csv(growth: &[Growth]) -> Result<Vec<u8>> {
    super::csv_bytes(&HEADER, growth.iter().map(Growth::fields))
}

/// Reads a `growth.csv` (the %/h columns; the %/day ones are the same × 24).
pub fn read(path: &Path) -> Result<Vec<Growth>> {
    from_table(Table::read(path)?)
}

/// [`read`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn from_table(t: Table) -> Result<Vec<Growth>> {
    let c: Vec<usize> = HEADER[..5]
        .iter()
        .map(|n| t.column(n))
        .collect::<Result<_>>()?;
    t.rows
        .iter()
        .map(|(line, f)| {
            Ok(Growth {
                plant_id: f[c[0]].clone(),
                treatment: f[c[1]].clone(),
                time_h: t.number(*line, f, c[2])?,
                rgr_a2d_percent_per_h: t.number(*line, f, c[3])?,
                rgr_a3d_percent_per_h: t.number(*line, f, c[4])?,
            })
        })
        .collect()
}
