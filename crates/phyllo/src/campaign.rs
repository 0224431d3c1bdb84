//! A leaf-disc growth campaign from files: the plate layout, the capture list, the set-up
//! profile → observations per disc and capture, growth rates per plant, and group statistics
//! per capture time. One call for `phyllo discs` and, later, the screening platform
//! (phyllo-screen).
//!
//! - **Layout** CSV (header required): `plate,well,treatment,genotype,leaf,position` with
//!   `position` one of `base`, `middle`, `tip` (empty allowed for genotype, leaf, position).
//! - **Captures** CSV: `capture,time_h,plate,well,first,second[,first_reference,
//!   second_reference]`; image paths relative to the CSV. Each row is one stereo pair; its
//!   discs take the treatment of its plate and well.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use phyllo_analysis::groups::{anova, cv_percent, levene, mean, outliers, pairwise_t};
use phyllo_analysis::growth::rgr_series;
use serde::Serialize;

use crate::calibration::{Error, file_hash};
use crate::discs::{DiscConfig, DiscStatus, measure_pair};

/// One well of the layout.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Well {
    /// Treatment.
    pub treatment: String,
    /// Genotype.
    pub genotype: String,
    /// Leaf number.
    pub leaf: Option<u32>,
    /// Position on the lamina: base, middle or tip.
    pub position: String,
}

/// (plate, well) → its description.
pub type Layout = BTreeMap<(String, String), Well>;

/// A CSV's header and its rows with their 1-based line numbers (every row at least as long as
/// the header).
type CsvRows = (Vec<String>, Vec<(usize, Vec<String>)>);

/// Known discs of one well: (index, centroid in px).
type KnownDiscs = Vec<(u64, (f64, f64))>;

fn csv_rows(path: &Path) -> Result<CsvRows, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Input(format!("{}: {e}", path.display())))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(Error::Input(format!("{}: empty file", path.display())));
    };
    let header: Vec<String> = header.split(',').map(|s| s.trim().to_lowercase()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines {
        let f: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
        if f.len() < header.len() {
            return Err(Error::Input(format!(
                "{}: line {}: {} fields, the header has {}",
                path.display(),
                i + 1,
                f.len(),
                header.len()
            )));
        }
        rows.push((i + 1, f));
    }
    Ok((header, rows))
}

fn column(path: &Path, header: &[String], name: &str) -> Result<usize, Error> {
    header.iter().position(|h| h == name).ok_or_else(|| {
        Error::Input(format!(
            "{}: line 1: no column '{name}' in the header",
            path.display()
        ))
    })
}

/// Reads a layout CSV; errors name the file and line.
pub fn read_layout(path: &Path) -> Result<Layout, Error> {
    let (header, rows) = csv_rows(path)?;
    let c: Vec<usize> = ["plate", "well", "treatment", "genotype", "leaf", "position"]
        .iter()
        .map(|n| column(path, &header, n))
        .collect::<Result<_, _>>()?;
    let mut layout = Layout::new();
    for (line, f) in rows {
        let at = |msg: String| Error::Input(format!("{}: line {line}: {msg}", path.display()));
        let (plate, well) = (f[c[0]].clone(), f[c[1]].clone());
        if plate.is_empty() || well.is_empty() || f[c[2]].is_empty() {
            return Err(at("plate, well and treatment must not be empty".into()));
        }
        let leaf = if f[c[4]].is_empty() {
            None
        } else {
            Some(
                f[c[4]]
                    .parse::<u32>()
                    .map_err(|_| at(format!("leaf '{}' is not a number", f[c[4]])))?,
            )
        };
        let position = f[c[5]].to_lowercase();
        if !["", "base", "middle", "tip"].contains(&position.as_str()) {
            return Err(at(format!("position '{}': base, middle or tip", f[c[5]])));
        }
        let w = Well {
            treatment: f[c[2]].clone(),
            genotype: f[c[3]].clone(),
            leaf,
            position,
        };
        if layout.insert((plate.clone(), well.clone()), w).is_some() {
            return Err(at(format!("plate {plate} well {well} appears twice")));
        }
    }
    Ok(layout)
}

/// One row of the captures CSV.
#[derive(Clone, Debug, PartialEq)]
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
}

/// Reads a captures CSV; errors name the file and line; paths are relative to the CSV.
pub fn read_captures(path: &Path) -> Result<Vec<Capture>, Error> {
    let (header, rows) = csv_rows(path)?;
    let c: Vec<usize> = ["capture", "time_h", "plate", "well", "first", "second"]
        .iter()
        .map(|n| column(path, &header, n))
        .collect::<Result<_, _>>()?;
    let refs = (
        header.iter().position(|h| h == "first_reference"),
        header.iter().position(|h| h == "second_reference"),
    );
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let mut out = Vec::with_capacity(rows.len());
    for (line, f) in rows {
        let at = |msg: String| Error::Input(format!("{}: line {line}: {msg}", path.display()));
        let time_h: f64 = f[c[1]]
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| at(format!("time_h '{}' is not a number", f[c[1]])))?;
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
        });
    }
    Ok(out)
}

/// One disc in one capture.
#[derive(Clone, Debug, Serialize)]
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

/// RGR of one plant between two captures.
#[derive(Clone, Debug, Serialize)]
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

/// Group statistics of A3D at one capture time.
#[derive(Clone, Debug, Serialize)]
pub struct TimeStats {
    /// Time (h).
    pub time_h: f64,
    /// Treatments in order.
    pub treatments: Vec<String>,
    /// Values kept per treatment (after outlier removal).
    pub n: Vec<usize>,
    /// Removed outliers (plant ids) per treatment.
    pub outliers: Vec<Vec<String>>,
    /// Mean A3D per treatment (mm²).
    pub mean_a3d_mm2: Vec<f64>,
    /// Coefficient of variation of A3D per treatment (%).
    pub cv_percent: Vec<f64>,
    /// ANOVA (F, P), when computable.
    pub anova: Option<(f64, f64)>,
    /// Levene (W, P).
    pub levene: Option<(f64, f64)>,
    /// Pairwise t tests: (a, b, t, P, Holm P).
    pub pairwise: Vec<(String, String, f64, f64, f64)>,
}

/// Everything a campaign gives.
#[derive(Clone, Debug, Serialize)]
pub struct Campaign {
    /// One row per disc and capture (and one INVALID row per pair without discs).
    pub observations: Vec<Observation>,
    /// RGR per plant between consecutive valid captures.
    pub growth: Vec<Growth>,
    /// Statistics per capture time.
    pub statistics: Vec<TimeStats>,
}

fn gray(path: &Path) -> Result<phyllo_image::GrayF32, Error> {
    phyllo_image::io::read_gray_f32(path).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// Runs a campaign. With `crops`, each measured disc's ROI of the first image and its mask
/// are written there as `CAPTURE_PLANT.png` and `CAPTURE_PLANT_mask.png` (8-bit; ':' in the
/// plant id becomes '-'), for storage beside the table. The ROI is found after the scan-line
/// rotation and cut from the unrotated image: off by at most the rotation's displacement
/// (about 1 px at the corners of a 1280×960 image for −0.09°).
pub fn run(
    layout: &Layout,
    captures: &[Capture],
    config: &DiscConfig,
    crops: Option<&Path>,
) -> Result<Campaign, Error> {
    let setup = config.setup()?;
    let mut observations = Vec::new();
    // Known discs per (plate, well): (index, centroid).
    let mut known: BTreeMap<(String, String), KnownDiscs> = BTreeMap::new();
    let mut order: Vec<&Capture> = captures.iter().collect();
    order.sort_by(|a, b| a.time_h.total_cmp(&b.time_h));
    for cap in order {
        let key = (cap.plate.clone(), cap.well.clone());
        let Some(well) = layout.get(&key) else {
            return Err(Error::Input(format!(
                "capture {}: plate {} well {} is not in the layout",
                cap.capture, cap.plate, cap.well
            )));
        };
        let (a, b) = (gray(&cap.first)?, gray(&cap.second)?);
        let refs = match &cap.references {
            Some((ra, rb)) => Some((gray(ra)?, gray(rb)?)),
            None => None,
        };
        let m = measure_pair(&a, &b, refs.as_ref().map(|(x, y)| (x, y)), &setup)
            .map_err(|e| Error::Input(format!("capture {}: {e}", cap.capture)))?;
        let hashes = (file_hash(&cap.first)?, file_hash(&cap.second)?);
        let base = |plant_id: String, status: String| Observation {
            capture: cap.capture.clone(),
            time_h: cap.time_h,
            plate: cap.plate.clone(),
            well: cap.well.clone(),
            plant_id,
            treatment: well.treatment.clone(),
            a2d_px: 0,
            a2d_mm2: None,
            a3d_mm2: None,
            status,
            input_sha256: hashes.clone(),
        };
        if m.discs.is_empty() {
            observations.push(base(
                String::new(),
                format!("INVALID: {}", m.invalid.unwrap_or_default()),
            ));
            continue;
        }
        let list = known.entry(key).or_default();
        // Each known disc is claimed by at most one disc of this capture.
        let mut used: Vec<u64> = Vec::new();
        for d in m.discs {
            let c = d.disc.centroid_px;
            let free: KnownDiscs = list
                .iter()
                .filter(|e| !used.contains(&e.0))
                .copied()
                .collect();
            let radius = setup.segmentation.track_radius_px;
            let id = match phyllo_segment::discs::track(&free, c, radius) {
                Some(id) => {
                    if let Some(e) = list.iter_mut().find(|e| e.0 == id) {
                        e.1 = c;
                    }
                    id
                }
                None => {
                    let id = list.len() as u64 + 1;
                    list.push((id, c));
                    id
                }
            };
            used.push(id);
            let status = match &d.status {
                DiscStatus::Valid => "VALID".to_string(),
                DiscStatus::Invalid(r) => format!("INVALID: {r}"),
            };
            let mut o = base(format!("{}:{}:{id}", cap.plate, cap.well), status);
            if let Some(dir) = crops {
                write_crops(
                    dir,
                    &format!("{}_{}", cap.capture, o.plant_id.replace(':', "-")),
                    &a,
                    &d.disc,
                )?;
            }
            o.a2d_px = d.a2d_px;
            o.a2d_mm2 = d.a2d_mm2;
            o.a3d_mm2 = d.a3d_mm2;
            observations.push(o);
        }
    }
    let growth = growth_rates(&observations, config.running_mean_h());
    let statistics = statistics(&observations);
    Ok(Campaign {
        observations,
        growth,
        statistics,
    })
}

fn write_crops(
    dir: &Path,
    stem: &str,
    image: &phyllo_image::GrayF32,
    disc: &phyllo_segment::discs::Disc,
) -> Result<(), Error> {
    use phyllo_image::io::{DynImage, write};
    std::fs::create_dir_all(dir).map_err(|e| Error::Input(format!("{}: {e}", dir.display())))?;
    let roi = disc.roi;
    let (w, h) = image.size();
    let crop = phyllo_image::Image::from_fn(roi.width, roi.height, |x, y| {
        image[((x + roi.x).min(w - 1), (y + roi.y).min(h - 1))]
            .round()
            .clamp(0.0, 255.0) as u8
    });
    let mask = disc.mask.map(|m| if m { 255u8 } else { 0 });
    for (name, img) in [
        (format!("{stem}.png"), crop),
        (format!("{stem}_mask.png"), mask),
    ] {
        let p = dir.join(name);
        write(&p, &DynImage::GrayU8(img)).map_err(|source| Error::Image {
            path: p.clone(),
            source,
        })?;
    }
    Ok(())
}

fn growth_rates(obs: &[Observation], running_mean_h: Option<f64>) -> Vec<Growth> {
    let mut by_plant: BTreeMap<&str, Vec<&Observation>> = BTreeMap::new();
    for o in obs.iter().filter(|o| o.status == "VALID") {
        by_plant.entry(o.plant_id.as_str()).or_default().push(o);
    }
    let mut out = Vec::new();
    for (id, mut list) in by_plant {
        list.sort_by(|a, b| a.time_h.total_cmp(&b.time_h));
        let t: Vec<f64> = list.iter().map(|o| o.time_h).collect();
        let a2: Vec<f64> = list.iter().map(|o| o.a2d_mm2.unwrap_or(f64::NAN)).collect();
        let a3: Vec<f64> = list.iter().map(|o| o.a3d_mm2.unwrap_or(f64::NAN)).collect();
        let r2 = rgr_series(&t, &a2, running_mean_h);
        let r3 = rgr_series(&t, &a3, running_mean_h);
        for (g2, g3) in r2.into_iter().zip(r3) {
            out.push(Growth {
                plant_id: id.to_string(),
                treatment: list[0].treatment.clone(),
                time_h: g3.0,
                rgr_a2d_percent_per_h: g2.1,
                rgr_a3d_percent_per_h: g3.1,
            });
        }
    }
    out
}

fn statistics(obs: &[Observation]) -> Vec<TimeStats> {
    let mut times: Vec<f64> = obs.iter().map(|o| o.time_h).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let mut out = Vec::new();
    for t in times {
        let mut groups: BTreeMap<&str, Vec<(&str, f64)>> = BTreeMap::new();
        for o in obs.iter().filter(|o| o.time_h == t && o.status == "VALID") {
            if let Some(a) = o.a3d_mm2 {
                groups
                    .entry(o.treatment.as_str())
                    .or_default()
                    .push((o.plant_id.as_str(), a));
            }
        }
        let treatments: Vec<String> = groups.keys().map(|k| k.to_string()).collect();
        let mut kept: Vec<Vec<f64>> = Vec::new();
        let mut removed: Vec<Vec<String>> = Vec::new();
        for g in groups.values() {
            let v: Vec<f64> = g.iter().map(|x| x.1).collect();
            let (k, r) = outliers(&v, 2.0);
            kept.push(k.iter().map(|&i| v[i]).collect());
            removed.push(r.iter().map(|&i| g[i].0.to_string()).collect());
        }
        let refs: Vec<&[f64]> = kept.iter().map(Vec::as_slice).collect();
        let pairwise = pairwise_t(&refs)
            .map(|p| {
                p.into_iter()
                    .map(|q| {
                        (
                            treatments[q.a].clone(),
                            treatments[q.b].clone(),
                            q.test.t,
                            q.test.p,
                            q.p_holm,
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        out.push(TimeStats {
            time_h: t,
            n: kept.iter().map(Vec::len).collect(),
            outliers: removed,
            mean_a3d_mm2: kept.iter().map(|v| mean(v)).collect(),
            cv_percent: kept
                .iter()
                .map(|v| if v.len() > 1 { cv_percent(v) } else { f64::NAN })
                .collect(),
            anova: anova(&refs).ok().map(|f| (f.f, f.p)),
            levene: levene(&refs).ok().map(|f| (f.f, f.p)),
            pairwise,
            treatments,
        });
    }
    out
}
