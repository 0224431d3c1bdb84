//! A leaf-disc growth campaign (`phyllo discs`, GROWSCREEN 3D: Biskup 2009, §5.4): the plate
//! layout, the capture list and a set-up profile → observations per disc and capture,
//! growth rates per plant, and group statistics per capture time. The screening platform's
//! workers run the same workflow per capture.
//!
//! Inputs: a layout ([`crate::formats::layout`]) and a captures table
//! ([`crate::formats::captures`]); each capture is one stereo pair, whose discs take the
//! treatment of its plate and well. Outputs: `observations.csv`, `growth.csv`
//! ([`crate::formats::observations`], [`crate::formats::growth`]), `statistics.json`,
//! `statistics.md`, and the plots `a2d.svg`, `a3d.svg`, `rgr.svg` (mean ± SE per treatment
//! over time, nights shaded); with windows, the RGR of A3D per replicate over each
//! (`rgr_window_0-24h.csv`, [`crate::growth_window`]) with its treatment comparison in the
//! statistics.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use phyllo_analysis::growth::rgr_series;
use serde::{Deserialize, Serialize};

use crate::discs::{DiscConfig, DiscStatus, measure_pair};
use crate::error::{Error, Result};
use crate::files::{file_hash, read_gray_f32, write_json, write_text};
pub use crate::formats::captures::Capture;
pub use crate::formats::growth::Growth;
pub use crate::formats::layout::{Layout, Well};
pub use crate::formats::observations::Observation;
use crate::formats::{captures, growth, layout, observations, write_csv};
use crate::growth_window::{
    CSV_HEADER, RgrWindow, WindowRgr, compare_groups, csv_rows, markdown, window_rgr,
};
use crate::plot::{Series, time_plot};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, display_paths};

/// Known discs of one well: (index, latest centroid in px), in the order first seen.
pub type KnownDiscs = Vec<(u64, (f64, f64))>;

/// The plant indices of the discs of one capture of a well (Biskup 2009, §5.4, step 6): a
/// disc takes the index of the nearest known disc within `radius_px` that no earlier disc of
/// this capture took, else a new one (the count of known discs plus one); the known list
/// keeps each disc's latest centroid.
pub fn assign_plants(known: &mut KnownDiscs, centroids: &[(f64, f64)], radius_px: f64) -> Vec<u64> {
    let mut used: Vec<u64> = Vec::new();
    for &c in centroids {
        let free: KnownDiscs = known
            .iter()
            .filter(|e| !used.contains(&e.0))
            .copied()
            .collect();
        let id = match phyllo_segment::discs::track(&free, c, radius_px) {
            Some(id) => {
                if let Some(e) = known.iter_mut().find(|e| e.0 == id) {
                    e.1 = c;
                }
                id
            }
            None => {
                let id = known.len() as u64 + 1;
                known.push((id, c));
                id
            }
        };
        used.push(id);
    }
    used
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
    progress: &dyn Progress,
) -> Result<Campaign> {
    config.validate()?;
    progress.stage("captures", captures.len() as u64);
    let mut observations = Vec::new();
    // Known discs per (plate, well): (index, centroid).
    let mut known: BTreeMap<(String, String), KnownDiscs> = BTreeMap::new();
    let mut order: Vec<&Capture> = captures.iter().collect();
    order.sort_by(|a, b| a.time_h.total_cmp(&b.time_h));
    for cap in order {
        checkpoint(progress)?;
        let key = (cap.plate.clone(), cap.well.clone());
        let Some(well) = layout.get(&key) else {
            return Err(Error::config(
                format!("capture {}", cap.capture),
                format!("plate {} well {} is not in the layout", cap.plate, cap.well),
            ));
        };
        let (a, b) = (read_gray_f32(&cap.first)?, read_gray_f32(&cap.second)?);
        let refs = match &cap.references {
            Some((ra, rb)) => Some((read_gray_f32(ra)?, read_gray_f32(rb)?)),
            None => None,
        };
        let m = measure_pair(&a, &b, refs.as_ref().map(|(x, y)| (x, y)), config)
            .map_err(|e| e.during(format!("capture {}", cap.capture)))?;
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
        let centroids: Vec<(f64, f64)> = m.discs.iter().map(|d| d.disc.centroid_px).collect();
        let ids = assign_plants(list, &centroids, config.segmentation.track_radius_px);
        for (d, id) in m.discs.into_iter().zip(ids) {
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
        progress.advance(1);
    }
    let growth = growth_rates(&observations, config.running_mean_h());
    let statistics = statistics(&observations);
    Ok(Campaign {
        observations,
        growth,
        statistics,
    })
}

/// Writes a disc's ROI crop of `image` and its mask as `STEM.png` and `STEM_mask.png` into
/// `dir` (8-bit).
pub fn write_crops(
    dir: &Path,
    stem: &str,
    image: &phyllo_image::GrayF32,
    disc: &phyllo_segment::discs::Disc,
) -> Result<()> {
    use phyllo_image::io::DynImage;
    crate::error::create_dir(dir)?;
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
        crate::files::write_image(&dir.join(name), &DynImage::GrayU8(img))?;
    }
    Ok(())
}

/// RGR per plant between consecutive valid observations (A2D and A3D; the A3D series with the
/// running mean when given), plants in id order.
pub fn growth_rates(obs: &[Observation], running_mean_h: Option<f64>) -> Vec<Growth> {
    let mut by_plant: BTreeMap<&str, Vec<&Observation>> = BTreeMap::new();
    for o in obs.iter().filter(|o| o.is_valid()) {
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

/// The group statistics of A3D per capture time of the valid observations.
pub fn statistics(obs: &[Observation]) -> Vec<TimeStats> {
    let mut times: Vec<f64> = obs.iter().map(|o| o.time_h).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let mut out = Vec::new();
    for t in times {
        let mut groups: BTreeMap<&str, Vec<(&str, f64)>> = BTreeMap::new();
        for o in obs.iter().filter(|o| o.time_h == t && o.is_valid()) {
            if let Some(a) = o.a3d_mm2 {
                groups
                    .entry(o.treatment.as_str())
                    .or_default()
                    .push((o.plant_id.as_str(), a));
            }
        }
        let c = compare_groups(&groups, false);
        out.push(TimeStats {
            time_h: t,
            n: c.n,
            outliers: c.outliers,
            mean_a3d_mm2: c.mean,
            cv_percent: c.cv_percent,
            anova: c.anova,
            levene: c.levene,
            pairwise: c
                .pairwise
                .into_iter()
                .map(|(a, b, t, _, p, ph)| (a, b, t, p, ph))
                .collect(),
            treatments: c.treatments,
        });
    }
    out
}

/// The disc-campaign workflow (`phyllo discs`).
pub struct DiscCampaign;

/// Its input: the tables, and where to put each disc's crops.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CampaignInput {
    /// Captures CSV ([`crate::formats::captures`]).
    pub captures: PathBuf,
    /// Plate layout CSV ([`crate::formats::layout`]).
    pub layout: PathBuf,
    /// Write each measured disc's ROI crop and mask (PNG) into this folder.
    pub crops: Option<PathBuf>,
    /// Windows for the RGR of A3D per replicate and its treatment comparison
    /// ([`crate::growth_window`]); none by default.
    #[serde(default)]
    pub rgr_windows: Vec<RgrWindow>,
}

/// What the workflow gives: the campaign and the profile it used.
#[derive(Clone, Debug)]
pub struct CampaignReport {
    /// Observations, growth, statistics.
    pub campaign: Campaign,
    /// The profile.
    pub config: DiscConfig,
    /// The window RGR per replicate, one per window asked for.
    pub windows: Vec<WindowRgr>,
}

impl Workflow for DiscCampaign {
    const NAME: &'static str = "discs";
    type Input = CampaignInput;
    type Config = DiscConfig;
    type Report = CampaignReport;

    fn run(
        input: &CampaignInput,
        config: &DiscConfig,
        progress: &dyn Progress,
    ) -> Result<CampaignReport> {
        let layout = layout::read(&input.layout)?;
        let captures = captures::read(&input.captures)?;
        if captures.is_empty() {
            return Err(Error::table(&input.captures, 1, "no captures"));
        }
        let campaign = run(&layout, &captures, config, input.crops.as_deref(), progress)?;
        let windows = input
            .rgr_windows
            .iter()
            .map(|w| window_rgr(&campaign.observations, &layout, w))
            .collect::<Result<Vec<_>>>()?;
        Ok(CampaignReport {
            campaign,
            config: config.clone(),
            windows,
        })
    }
}

/// Mean and standard error per (treatment, time).
fn mean_se(values: &[(String, f64, f64)]) -> Vec<Series> {
    let mut g: BTreeMap<&str, BTreeMap<i64, Vec<f64>>> = BTreeMap::new();
    for (tr, t, v) in values {
        if v.is_finite() {
            g.entry(tr.as_str())
                .or_default()
                .entry((t * 1000.0).round() as i64)
                .or_default()
                .push(*v);
        }
    }
    g.into_iter()
        .map(|(name, by_t)| Series {
            name: name.to_string(),
            points: by_t
                .into_iter()
                .map(|(t, v)| {
                    let n = v.len() as f64;
                    let m = v.iter().sum::<f64>() / n;
                    let se = if v.len() > 1 {
                        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                            / n.sqrt()
                    } else {
                        0.0
                    };
                    (t as f64 / 1000.0, m, se)
                })
                .collect(),
        })
        .collect()
}

impl Campaign {
    /// `statistics.md`: per capture time the treatments' n, mean A3D, CV and removed outliers,
    /// ANOVA, Levene and the pairwise t tests with Holm's correction.
    pub fn statistics_md(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::from(
            "# Leaf-disc statistics (A3D)\n\nPer capture time: outliers beyond ±2 SD of the group median removed, \
             one-way ANOVA, Levene's test (median-centred), pairwise t tests with Holm's correction, CV.\n\n",
        );
        for t in &self.statistics {
            let _ = writeln!(s, "## t = {:.2} h\n", t.time_h);
            let _ = writeln!(
                s,
                "| treatment | n | mean A3D (mm²) | CV (%) | outliers removed |\n|---|---|---|---|---|"
            );
            for i in 0..t.treatments.len() {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.3} | {:.2} | {} |",
                    t.treatments[i],
                    t.n[i],
                    t.mean_a3d_mm2[i],
                    t.cv_percent[i],
                    t.outliers[i].join(" ")
                );
            }
            if let Some((f, p)) = t.anova {
                let _ = writeln!(s, "\nANOVA F = {f:.4}, P = {p:.4e}");
            }
            if let Some((w, p)) = t.levene {
                let _ = writeln!(s, "Levene W = {w:.4}, P = {p:.4e}");
            }
            for (a, b, tv, p, ph) in &t.pairwise {
                let _ = writeln!(
                    s,
                    "- {a} vs {b}: t = {tv:.4}, P = {p:.4e}, Holm P = {ph:.4e}"
                );
            }
            s.push('\n');
        }
        s
    }

    fn valid(&self) -> Vec<&Observation> {
        self.observations.iter().filter(|o| o.is_valid()).collect()
    }

    fn plants(&self) -> usize {
        let mut plants: Vec<&str> = self.valid().iter().map(|o| o.plant_id.as_str()).collect();
        plants.sort_unstable();
        plants.dedup();
        plants.len()
    }
}

impl Report for CampaignReport {
    /// The output folder.
    type Outputs = PathBuf;

    fn write(&self, dir: &PathBuf) -> Result<Vec<PathBuf>> {
        crate::error::create_dir(dir)?;
        let c = &self.campaign;
        let mut written = Vec::new();
        let p = dir.join("observations.csv");
        observations::write(&p, &c.observations)?;
        written.push(p);
        let p = dir.join("growth.csv");
        growth::write(&p, &c.growth)?;
        written.push(p);
        let mut md = c.statistics_md();
        for w in &self.windows {
            md += &markdown(w);
            let p = dir.join(format!("rgr_window_{}.csv", w.window.label()));
            write_csv(&p, &CSV_HEADER, csv_rows(w))?;
            written.push(p);
        }
        let p = dir.join("statistics.md");
        write_text(&p, &md)?;
        written.push(p);
        let p = dir.join("statistics.json");
        write_json(
            &p,
            &serde_json::json!({
                "config": crate::workflow::json(&self.config),
                "statistics": crate::workflow::json(&c.statistics),
                "windows": crate::workflow::json(&self.windows),
            }),
        )?;
        written.push(p);
        let valid = c.valid();
        let (t0, t1) = valid.iter().fold((f64::MAX, f64::MIN), |(a, b), o| {
            (a.min(o.time_h), b.max(o.time_h))
        });
        let nights = self.config.schedule().nights(t0.min(t1), t1.max(t0));
        let series = |f: &dyn Fn(&Observation) -> Option<f64>| -> Vec<(String, f64, f64)> {
            valid
                .iter()
                .map(|o| (o.treatment.clone(), o.time_h, f(o).unwrap_or(f64::NAN)))
                .collect()
        };
        let rgr: Vec<(String, f64, f64)> = c
            .growth
            .iter()
            .map(|g| (g.treatment.clone(), g.time_h, g.rgr_a3d_percent_per_h))
            .collect();
        for (name, title, label, values) in [
            (
                "a2d.svg",
                "Projected area A2D (mean ± SE)",
                "A2D (mm²)",
                series(&|o| o.a2d_mm2),
            ),
            (
                "a3d.svg",
                "3D area A3D (mean ± SE)",
                "A3D (mm²)",
                series(&|o| o.a3d_mm2),
            ),
            (
                "rgr.svg",
                "Relative growth rate of A3D (mean ± SE)",
                "RGR (%/h)",
                rgr,
            ),
        ] {
            let p = dir.join(name);
            write_text(&p, &time_plot(title, label, &mean_se(&values), &nights))?;
            written.push(p);
        }
        Ok(written)
    }

    fn summary(&self, _: &PathBuf, written: &[PathBuf]) -> serde_json::Value {
        let c = &self.campaign;
        let valid = c.valid().len();
        serde_json::json!({
            "observations": c.observations.len(),
            "valid": valid,
            "invalid": c.observations.len() - valid,
            "plants": c.plants(),
            "outputs": display_paths(written),
        })
    }

    fn text(&self, _: &PathBuf, written: &[PathBuf]) -> String {
        let c = &self.campaign;
        let valid = c.valid().len();
        format!(
            "{} observations ({} valid, {} invalid) of {} plants; wrote {}",
            c.observations.len(),
            valid,
            c.observations.len() - valid,
            c.plants(),
            display_paths(written).join(", ")
        )
    }
}
