//! `patches.csv`: one row per leaf patch of a stereo pair, kept or not (and why not).
//!
//! Columns: `left,right,id,region,pixels,pixels_with_points,area_mm2,zenith_deg,azimuth_deg,
//! variance_mm2,rms_mm,inlier_share,kept,rejected_by,centroid_x_mm,centroid_y_mm,
//! centroid_z_mm,u_px,v_px,normal_e,normal_n,normal_u`. Areas in mm² (one decimal), angles in degrees (two), variance and
//! RMS of the plane fit in mm² and mm (four), the centroid in mm in the rectified left camera's
//! frame and in px in the rectified left image; the plane's unit normal in the reference
//! frame (east, north, up; five decimals) turned upward. `azimuth_deg` is empty where the
//! zenith is outside the azimuth range, the centroid and normal where no plane was fitted. The reader needs `left`,
//! `region`, `area_mm2`, `zenith_deg`, `azimuth_deg` and `kept`, and takes the others when
//! present.

use std::path::Path;

use phyllo_analysis::angles::PatchAngle;

use super::{Table, csv_bytes, opt, opt_number};
use crate::error::Result;
use crate::leaf::PatchRow;

/// The header, in column order.
pub const HEADER: [&str; 22] = [
    "left",
    "right",
    "id",
    "region",
    "pixels",
    "pixels_with_points",
    "area_mm2",
    "zenith_deg",
    "azimuth_deg",
    "variance_mm2",
    "rms_mm",
    "inlier_share",
    "kept",
    "rejected_by",
    "centroid_x_mm",
    "centroid_y_mm",
    "centroid_z_mm",
    "u_px",
    "v_px",
    "normal_e",
    "normal_n",
    "normal_u",
];

/// One row of `patches.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchRecord {
    /// The pair's left image (as given).
    pub left: String,
    /// Its right image.
    pub right: String,
    /// The patch's label in the pair.
    pub id: u32,
    /// The manual region's id, empty for automatic segments.
    pub region: String,
    /// Pixels of the patch.
    pub pixels: usize,
    /// Pixels with a 3D point.
    pub pixels_with_points: usize,
    /// 3D area (mm²).
    pub area_mm2: f64,
    /// Zenith (degrees), NaN without a plane.
    pub zenith_deg: f64,
    /// Azimuth (degrees from north), where defined.
    pub azimuth_deg: Option<f64>,
    /// Plane-fit variance (mm²).
    pub variance_mm2: f64,
    /// Its square root (mm).
    pub rms_mm: f64,
    /// Share of RANSAC inliers.
    pub inlier_share: f64,
    /// Whether the patch passed every filter.
    pub kept: bool,
    /// The first filter it failed (empty when kept).
    pub rejected_by: String,
    /// The plane's centroid (mm), when fitted.
    pub centroid_mm: Option<[f64; 3]>,
    /// The mean pixel position (px).
    pub centroid_px: [f64; 2],
    /// The plane's unit normal (east, north, up), turned upward, when fitted.
    pub normal_enu: Option<[f64; 3]>,
}

impl PatchRecord {
    /// The record of a measured patch of the pair `left`, `right`.
    pub fn from_row(left: &str, right: &str, row: &PatchRow) -> Self {
        Self {
            left: left.to_string(),
            right: right.to_string(),
            id: row.id,
            region: row.name.clone().unwrap_or_default(),
            pixels: row.pixels,
            pixels_with_points: row.pixels_with_points,
            area_mm2: row.area_mm2,
            zenith_deg: row.zenith_deg,
            azimuth_deg: row.azimuth_deg,
            variance_mm2: row.variance_mm2,
            rms_mm: row.variance_mm2.sqrt(),
            inlier_share: row.inlier_share,
            kept: row.kept,
            rejected_by: row.rejected_by.unwrap_or("").to_string(),
            centroid_mm: row.centroid_mm,
            centroid_px: row.centroid_px,
            normal_enu: row.normal_enu,
        }
    }

    /// The patch as the angle statistics take it.
    pub fn angle(&self) -> PatchAngle {
        PatchAngle {
            zenith_deg: self.zenith_deg,
            area_mm2: self.area_mm2,
            azimuth_deg: self.azimuth_deg,
        }
    }

    fn fields(&self) -> Vec<String> {
        let c = self.centroid_mm;
        let n = self.normal_enu;
        vec![
            self.left.clone(),
            self.right.clone(),
            self.id.to_string(),
            self.region.clone(),
            self.pixels.to_string(),
            self.pixels_with_points.to_string(),
            format!("{:.1}", self.area_mm2),
            format!("{:.2}", self.zenith_deg),
            opt(self.azimuth_deg, 2),
            format!("{:.4}", self.variance_mm2),
            format!("{:.4}", self.rms_mm),
            format!("{:.3}", self.inlier_share),
            self.kept.to_string(),
            self.rejected_by.clone(),
            opt(c.map(|c| c[0]), 2),
            opt(c.map(|c| c[1]), 2),
            opt(c.map(|c| c[2]), 2),
            format!("{:.1}", self.centroid_px[0]),
            format!("{:.1}", self.centroid_px[1]),
            opt(n.map(|n| n[0]), 5),
            opt(n.map(|n| n[1]), 5),
            opt(n.map(|n| n[2]), 5),
        ]
    }
}

/// Writes `patches.csv`.
pub fn write(path: &Path, records: &[PatchRecord]) -> Result<()> {
    crate::error::write_file(path, to_csv(records)?)
}

/// The bytes [`write`] writes.
pub fn to_csv(records: &[PatchRecord]) -> Result<Vec<u8>> {
    csv_bytes(&HEADER, records.iter().map(PatchRecord::fields))
}

/// Reads a `patches.csv`, every row (kept or not).
pub fn read(path: &Path) -> Result<Vec<PatchRecord>> {
    from_table(Table::read(path)?)
}

/// [`read`] on a table already read ([`Table::parse`](crate::formats::Table::parse) reads
/// one from bytes).
pub fn from_table(t: Table) -> Result<Vec<PatchRecord>> {
    let hint = " (is this a patches.csv of phyllo leaf-angles?)";
    let need = |name: &str| {
        t.column(name)
            .map_err(|_| t.error(1, format!("no column '{name}'{hint}")))
    };
    let (cl, cg, ca, cz, caz, ck) = (
        need("left")?,
        need("region")?,
        need("area_mm2")?,
        need("zenith_deg")?,
        need("azimuth_deg")?,
        need("kept")?,
    );
    let col = |name: &str| t.optional_column(name);
    let mut out = Vec::with_capacity(t.rows.len());
    for (line, f) in &t.rows {
        let line = *line;
        let text = |c: Option<usize>| c.map_or(String::new(), |c| f[c].clone());
        let num = |c: Option<usize>| -> Result<Option<f64>> {
            match c {
                Some(c) => opt_number(&t, line, f, c),
                None => Ok(None),
            }
        };
        let count = |c: Option<usize>| -> Result<usize> {
            match c {
                Some(c) if !f[c].is_empty() => t.number(line, f, c),
                _ => Ok(0),
            }
        };
        let kept = match f[ck].as_str() {
            "true" => true,
            "false" => false,
            other => return Err(t.error(line, format!("kept '{other}' is not true or false"))),
        };
        let centroid = match (
            num(col("centroid_x_mm"))?,
            num(col("centroid_y_mm"))?,
            num(col("centroid_z_mm"))?,
        ) {
            (Some(x), Some(y), Some(z)) => Some([x, y, z]),
            _ => None,
        };
        let normal = match (
            num(col("normal_e"))?,
            num(col("normal_n"))?,
            num(col("normal_u"))?,
        ) {
            (Some(e), Some(n), Some(u)) => {
                let len = (e * e + n * n + u * u).sqrt();
                if !(len.is_finite() && (len - 1.0).abs() < 1e-3) {
                    return Err(
                        t.error(line, format!("normal ({e}, {n}, {u}) is not a unit vector"))
                    );
                }
                Some([e, n, u])
            }
            _ => None,
        };
        let (area_mm2, zenith_deg): (f64, f64) = (t.number(line, f, ca)?, t.number(line, f, cz)?);
        // A kept patch enters the distributions: it needs a zenith angle and an area.
        if kept && !(area_mm2.is_finite() && area_mm2 >= 0.0 && (0.0..=180.0).contains(&zenith_deg))
        {
            return Err(t.error(
                line,
                format!(
                    "a kept patch needs a zenith angle from 0 to 180° and an area of 0 mm² or \
                     more, not {zenith_deg}° and {area_mm2} mm²"
                ),
            ));
        }
        out.push(PatchRecord {
            left: f[cl].clone(),
            right: text(col("right")),
            id: match col("id") {
                Some(c) if !f[c].is_empty() => t.number(line, f, c)?,
                _ => 0,
            },
            region: f[cg].clone(),
            pixels: count(col("pixels"))?,
            pixels_with_points: count(col("pixels_with_points"))?,
            area_mm2,
            zenith_deg,
            azimuth_deg: opt_number(&t, line, f, caz)?,
            variance_mm2: num(col("variance_mm2"))?.unwrap_or(f64::NAN),
            rms_mm: num(col("rms_mm"))?.unwrap_or(f64::NAN),
            inlier_share: num(col("inlier_share"))?.unwrap_or(f64::NAN),
            kept,
            rejected_by: text(col("rejected_by")),
            centroid_mm: centroid,
            centroid_px: [
                num(col("u_px"))?.unwrap_or(f64::NAN),
                num(col("v_px"))?.unwrap_or(f64::NAN),
            ],
            normal_enu: normal,
        });
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    /// What the writer writes the reader reads, a left path with a comma and a quote included.
    #[test]
    fn round_trip_with_quoting() {
        let dir = std::env::temp_dir().join(format!("phyllo-patches-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rec = PatchRecord {
            left: "pairs/a,\"b\".png".into(),
            right: "pairs/b.png".into(),
            id: 7,
            region: "leaf 1".into(),
            pixels: 1200,
            pixels_with_points: 1100,
            area_mm2: 812.3,
            zenith_deg: 41.25,
            azimuth_deg: Some(93.5),
            variance_mm2: 0.0123,
            rms_mm: 0.1109,
            inlier_share: 0.912,
            kept: true,
            rejected_by: String::new(),
            centroid_mm: Some([1.5, -2.25, 990.0]),
            centroid_px: [320.5, 200.0],
            normal_enu: Some([0.6, 0.0, 0.8]),
        };
        let mut other = rec.clone();
        (other.id, other.kept, other.rejected_by) = (8, false, "area".into());
        (other.azimuth_deg, other.centroid_mm, other.normal_enu) = (None, None, None);
        let p = dir.join("patches.csv");
        write(&p, &[rec.clone(), other.clone()]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("\"pairs/a,\"\"b\"\".png\""), "{text}");
        assert_eq!(read(&p).unwrap(), vec![rec, other]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
