//! `observations.csv`: one row per leaf disc and capture of a disc campaign (and one INVALID
//! row per pair in which no disc was found).
//!
//! Columns: `capture,time_h,plate,well,plant_id,treatment,a2d_px,a2d_mm2,a3d_mm2,status,
//! first_sha256,second_sha256`. `time_h` in hours since the campaign's start, A2D in px and mm²
//! (at the disc's mean distance), A3D in mm² (four decimals; empty when not measured),
//! `status` `VALID` or `INVALID: reason`, and the SHA-256 of the pair's two images.

use std::path::Path;

use serde::Serialize;

use super::{Table, opt, opt_number, write_csv};
use crate::error::Result;

/// The header, in column order.
pub const HEADER: [&str; 12] = [
    "capture",
    "time_h",
    "plate",
    "well",
    "plant_id",
    "treatment",
    "a2d_px",
    "a2d_mm2",
    "a3d_mm2",
    "status",
    "first_sha256",
    "second_sha256",
];

/// One disc in one capture.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Observation {
    /// Capture name.
    pub capture: String,
    /// Time (h).
    pub time_h: f64,
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// Plant id (`plate:well:n`, kept across captures by tracking).
    pub plant_id: String,
    /// Treatment from the layout.
    pub treatment: String,
    /// A2D (px).
    pub a2d_px: usize,
    /// A2D (mm²) at the disc's distance.
    pub a2d_mm2: Option<f64>,
    /// A3D (mm²).
    pub a3d_mm2: Option<f64>,
    /// VALID or INVALID: reason.
    pub status: String,
    /// SHA-256 of the first and second image.
    pub input_sha256: (String, String),
}

impl Observation {
    /// Whether the disc was measured.
    pub fn is_valid(&self) -> bool {
        self.status == "VALID"
    }

    fn fields(&self) -> Vec<String> {
        vec![
            self.capture.clone(),
            self.time_h.to_string(),
            self.plate.clone(),
            self.well.clone(),
            self.plant_id.clone(),
            self.treatment.clone(),
            self.a2d_px.to_string(),
            opt(self.a2d_mm2, 4),
            opt(self.a3d_mm2, 4),
            self.status.clone(),
            self.input_sha256.0.clone(),
            self.input_sha256.1.clone(),
        ]
    }
}

/// Writes `observations.csv`.
pub fn write(path: &Path, observations: &[Observation]) -> Result<()> {
    write_csv(path, &HEADER, observations.iter().map(Observation::fields))
}

/// The bytes of `observations.csv` ([`write`]), for a download.
pub fn to_csv(observations: &[Observation]) -> Result<Vec<u8>> {
    super::csv_bytes(&HEADER, observations.iter().map(Observation::fields))
}

/// Reads an `observations.csv`.
pub fn read(path: &Path) -> Result<Vec<Observation>> {
    from_table(Table::read(path)?)
}

/// [`read`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn from_table(t: Table) -> Result<Vec<Observation>> {
    let c: Vec<usize> = HEADER.iter().map(|n| t.column(n)).collect::<Result<_>>()?;
    let mut out = Vec::with_capacity(t.rows.len());
    for (line, f) in &t.rows {
        let line = *line;
        out.push(Observation {
            capture: f[c[0]].clone(),
            time_h: t.number(line, f, c[1])?,
            plate: f[c[2]].clone(),
            well: f[c[3]].clone(),
            plant_id: f[c[4]].clone(),
            treatment: f[c[5]].clone(),
            a2d_px: t.number(line, f, c[6])?,
            a2d_mm2: opt_number(&t, line, f, c[7])?,
            a3d_mm2: opt_number(&t, line, f, c[8])?,
            status: f[c[9]].clone(),
            input_sha256: (f[c[10]].clone(), f[c[11]].clone()),
        });
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_quoting() {
        let dir = std::env::temp_dir().join(format!("phyllo-obs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let o = Observation {
            capture: "t0, plate \"A\"".into(),
            time_h: 1.25,
            plate: "P1".into(),
            well: "A1".into(),
            plant_id: "P1:A1:1".into(),
            treatment: "glyphosate 10 µM".into(),
            a2d_px: 31000,
            a2d_mm2: Some(28.125),
            a3d_mm2: Some(29.5),
            status: "VALID".into(),
            input_sha256: ("ab".into(), "cd".into()),
        };
        let mut bad = o.clone();
        (bad.a2d_mm2, bad.a3d_mm2, bad.status) = (None, None, "INVALID: no disc".into());
        let p = dir.join("observations.csv");
        write(&p, &[o.clone(), bad.clone()]).unwrap();
        assert_eq!(read(&p).unwrap(), vec![o, bad]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
