//! `phyllo leaf-angles`: per-patch leaf angles of stereo pairs, and their distributions.

use std::fmt::Write as _;

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::Vector3;
use phyllo::analysis::angles::{circular_mean_deg, fwhm_deg, histogram, mean_tilt_deg};
use phyllo::calibration::read_rgb_u8;
use phyllo::camera::rigfile::{self, Rig};
use phyllo::geometry::plane::{InlierRule, RansacParams};
use phyllo::image::io::{self, DynImage};
use phyllo::leaf::{
    LeafAngleConfig, North, PatchFilters, Reference, Region, analyze_pair, overlay,
};
use phyllo::segment::felzenszwalb::FhParams;
use phyllo::segment::foliage::FoliageParams;
use phyllo::stereo_match::matcher::MatchParams;
use serde::Serialize;

use crate::cli::LeafAnglesArgs;
use crate::info::emit;
use crate::stereo::{range, window};

fn numbers<const N: usize>(spec: &str, flag: &str) -> Result<[f64; N]> {
    let v: Vec<f64> = spec
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow!("{flag} '{spec}': expected {N} comma-separated numbers"))?;
    let arr: [f64; N] = v
        .try_into()
        .map_err(|_| anyhow!("{flag} '{spec}': expected {N} comma-separated numbers"))?;
    if arr.iter().any(|x| !x.is_finite()) {
        bail!("{flag} '{spec}': the numbers must be finite");
    }
    Ok(arr)
}

#[derive(Serialize)]
struct PairSummary {
    left: String,
    right: String,
    patches: usize,
    kept: usize,
    mta_deg: Option<f64>,
    fwhm_deg: Option<f64>,
    zenith_share_10deg: Vec<f64>,
    azimuth_circular_mean_deg: Option<f64>,
    azimuth_resultant_length: Option<f64>,
    timings_s: [f64; 4],
}

/// The optional settings file of `phyllo leaf-angles`.
#[derive(Debug, Default, serde::Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    #[serde(default)]
    ransac: RansacFile,
    #[serde(default)]
    segmentation: SegmentationFile,
    #[serde(default)]
    filters: FiltersFile,
}

#[derive(Debug, Default, serde::Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct RansacFile {
    iterations: Option<usize>,
    seed: Option<u64>,
    inlier_mm: Option<f64>,
}

#[derive(Debug, Default, serde::Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct SegmentationFile {
    sigma: Option<f32>,
    k: Option<f32>,
    min_size: Option<usize>,
    /// 0 switches the split off.
    surface_step_px: Option<f32>,
}

#[derive(Debug, Default, serde::Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct FiltersFile {
    max_variance_mm2: Option<f64>,
    area_mm2: Option<[f64; 2]>,
    max_zenith_deg: Option<f64>,
    pixels_at_691x461: Option<[f64; 2]>,
    min_inlier_share: Option<f64>,
    azimuth_zenith_deg: Option<[f64; 2]>,
}

fn read_config(path: Option<&std::path::Path>) -> Result<ConfigFile> {
    let Some(p) = path else {
        return Ok(ConfigFile::default());
    };
    let text =
        std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
    let c: ConfigFile = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", p.display()))?;
    let f = &c.filters;
    let all = [
        f.max_variance_mm2,
        f.max_zenith_deg,
        f.min_inlier_share,
        c.ransac.inlier_mm,
        c.segmentation.surface_step_px.map(f64::from),
    ]
    .into_iter()
    .flatten()
    .chain(f.area_mm2.into_iter().flatten())
    .chain(f.pixels_at_691x461.into_iter().flatten())
    .chain(f.azimuth_zenith_deg.into_iter().flatten());
    for v in all {
        if !v.is_finite() || v < 0.0 {
            bail!(
                "{}: every number must be finite and ≥ 0 (found {v})",
                p.display()
            );
        }
    }
    Ok(c)
}

/// The pairs: the arguments two by two, or the left/right images of one folder.
fn pairs(args: &[std::path::PathBuf]) -> Result<Vec<(std::path::PathBuf, std::path::PathBuf)>> {
    if let [dir] = args
        && dir.is_dir()
    {
        let mut out = Vec::new();
        let mut names: Vec<std::path::PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in &names {
            let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if !name.contains("left") {
                continue;
            }
            let right = p.with_file_name(name.replacen("left", "right", 1));
            if !right.is_file() {
                bail!("{}: no {} beside it", p.display(), right.display());
            }
            out.push((p.clone(), right));
        }
        if out.is_empty() {
            bail!("{}: no images whose names hold \"left\"", dir.display());
        }
        return Ok(out);
    }
    if !args.len().is_multiple_of(2) {
        bail!(
            "give the images as pairs: LEFT RIGHT [LEFT RIGHT ...], or one folder ({} paths given)",
            args.len()
        );
    }
    Ok(args
        .chunks(2)
        .map(|p| (p[0].clone(), p[1].clone()))
        .collect())
}

pub fn run(a: &LeafAnglesArgs, json: bool) -> Result<()> {
    let pairs = pairs(&a.pairs)?;
    let file = read_config(a.config.as_deref())?;
    let (min_disparity, max_disparity) = range(&a.disparities)?;
    let (window_width, window_height) = window(&a.window)?;
    let reference = match (&a.reference_roi, &a.reference_normal) {
        (Some(r), _) => Reference::Roi(numbers::<4>(r, "--reference-roi")?),
        (None, Some(n)) => Reference::Normal(Vector3::from(numbers::<3>(n, "--reference-normal")?)),
        (None, None) => bail!(
            "give the reference plane: --reference-roi X0,Y0,X1,Y1 or --reference-normal NX,NY,NZ"
        ),
    };
    let north = match (&a.north, &a.north_points) {
        (Some(v), _) => North::Vector(Vector3::from(numbers::<3>(v, "--north")?)),
        (None, Some(p)) => North::Points(numbers::<4>(p, "--north-points")?),
        (None, None) => bail!("give north: --north NX,NY,NZ or --north-points X0,Y0,X1,Y1"),
    };
    let regions: Option<Vec<Region>> = a
        .rois
        .as_ref()
        .map(|p| {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            let r: Vec<Region> = serde_json::from_str(&text).with_context(|| {
                format!(
                    "{}: expected a list of {{\"id\": \"...\", \"polygon\": [[x, y], ...]}}",
                    p.display()
                )
            })?;
            if let Some(bad) = r.iter().find(|g| g.polygon.len() < 3) {
                bail!(
                    "{}: region '{}' has {} vertices; a polygon needs at least 3",
                    p.display(),
                    bad.id,
                    bad.polygon.len()
                );
            }
            Ok(r)
        })
        .transpose()?;
    let fh = FhParams::default();
    let rp = RansacParams::default();
    let pf = PatchFilters::default();
    let (fs, ff) = (&file.segmentation, &file.filters);
    let config = LeafAngleConfig {
        matching: MatchParams {
            window_width,
            window_height,
            min_disparity,
            max_disparity,
            ..MatchParams::default()
        },
        foliage: FoliageParams::default(),
        segmentation: FhParams {
            sigma: fs.sigma.unwrap_or(fh.sigma),
            k: fs.k.unwrap_or(fh.k),
            min_size: fs.min_size.unwrap_or(fh.min_size),
        },
        surface_step_px: match fs.surface_step_px {
            Some(v) if v <= 0.0 => None,
            Some(v) => Some(v),
            None => Some(phyllo::leaf::DEFAULT_SURFACE_STEP_PX),
        },
        ransac: RansacParams {
            rule: a
                .inlier_mm
                .or(file.ransac.inlier_mm)
                .map_or(InlierRule::OneSd, InlierRule::ThresholdMm),
            iterations: file.ransac.iterations.unwrap_or(rp.iterations),
            seed: file.ransac.seed.unwrap_or(rp.seed),
        },
        filters: PatchFilters {
            max_variance_mm2: ff.max_variance_mm2.unwrap_or(pf.max_variance_mm2),
            area_mm2: ff.area_mm2.map_or(pf.area_mm2, |v| (v[0], v[1])),
            max_zenith_deg: ff.max_zenith_deg.unwrap_or(pf.max_zenith_deg),
            pixels_at_691x461: ff
                .pixels_at_691x461
                .map_or(pf.pixels_at_691x461, |v| (v[0], v[1])),
            min_inlier_share: ff.min_inlier_share.unwrap_or(pf.min_inlier_share),
            azimuth_zenith_deg: ff
                .azimuth_zenith_deg
                .map_or(pf.azimuth_zenith_deg, |v| (v[0], v[1])),
        },
    };
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    let mut csv = String::from(
        "left,right,id,region,pixels,pixels_with_points,area_mm2,zenith_deg,azimuth_deg,variance_mm2,rms_mm,inlier_share,kept,rejected_by,centroid_x_mm,centroid_y_mm,centroid_z_mm,u_px,v_px\n",
    );
    let mut summaries = Vec::new();
    let mut warnings = Vec::new();
    for (k, (lp, rp)) in pairs.iter().enumerate() {
        let (l, r) = (read_rgb_u8(lp)?, read_rgb_u8(rp)?);
        if l.size() != r.size() {
            bail!("{} and {} differ in size", lp.display(), rp.display());
        }
        let size = (l.width() as u32, l.height() as u32);
        let rig = match rigfile::read(&a.rig, Some(size)).context("cannot read the rig")? {
            Rig::Stereo(s) => s,
            Rig::Mono(_) => bail!(
                "{} holds one camera; leaf angles need a stereo rig",
                a.rig.display()
            ),
        };
        let res = analyze_pair(&l, &r, &rig, reference, north, regions.as_deref(), &config)
            .with_context(|| format!("leaf angles of {}", lp.display()))?;
        if res.rows.is_empty() {
            warnings.push(format!(
                "{}: no foliage patches (no green pixels with a valid disparity)",
                lp.display()
            ));
        }
        for row in &res.rows {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{:.1},{:.2},{},{:.4},{:.4},{:.3},{},{},{},{:.1},{:.1}",
                lp.display(),
                rp.display(),
                row.id,
                row.name.as_deref().unwrap_or(""),
                row.pixels,
                row.pixels_with_points,
                row.area_mm2,
                row.zenith_deg,
                row.azimuth_deg.map_or(String::new(), |v| format!("{v:.2}")),
                row.variance_mm2,
                row.variance_mm2.sqrt(),
                row.inlier_share,
                row.kept,
                row.rejected_by.unwrap_or(""),
                row.centroid_mm.map_or(",,".to_string(), |c| format!(
                    "{:.2},{:.2},{:.2}",
                    c[0], c[1], c[2]
                )),
                row.centroid_px[0],
                row.centroid_px[1]
            );
        }
        let kept: Vec<_> = res.rows.iter().filter(|r| r.kept).collect();
        let zen: Vec<f64> = kept.iter().map(|r| r.zenith_deg).collect();
        let area: Vec<f64> = kept.iter().map(|r| r.area_mm2).collect();
        let h = histogram(&zen, &area, 0.0, 90.0, 10.0);
        let az: Vec<(f64, f64)> = kept
            .iter()
            .filter_map(|r| r.azimuth_deg.map(|v| (v, r.area_mm2)))
            .collect();
        let circ = circular_mean_deg(
            &az.iter().map(|p| p.0).collect::<Vec<_>>(),
            &az.iter().map(|p| p.1).collect::<Vec<_>>(),
        );
        let out = a.output.join(format!("overlay_{k:03}.png"));
        io::write(&out, &DynImage::RgbU8(overlay(&res)))
            .with_context(|| format!("cannot write {}", out.display()))?;
        if a.points {
            let ply = a.output.join(format!("points_{k:03}.ply"));
            phyllo::geometry::ply::write(&ply, &res.cloud())
                .with_context(|| format!("cannot write {}", ply.display()))?;
        }
        summaries.push(PairSummary {
            left: lp.display().to_string(),
            right: rp.display().to_string(),
            patches: res.rows.len(),
            kept: kept.len(),
            mta_deg: mean_tilt_deg(&zen, &area),
            fwhm_deg: fwhm_deg(&h),
            zenith_share_10deg: h.share,
            azimuth_circular_mean_deg: circ.map(|c| c.0),
            azimuth_resultant_length: circ.map(|c| c.1),
            timings_s: res.timings_s,
        });
    }
    std::fs::write(a.output.join("patches.csv"), csv).context("cannot write patches.csv")?;
    let summary = serde_json::json!({
        "pairs": summaries,
        "warnings": warnings,
        "parameters": format!("{config:?}"),
        "config_file": a.config.as_ref().map(|p| p.display().to_string()),
    });
    std::fs::write(
        a.output.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )
    .context("cannot write summary.json")?;
    for w in &warnings {
        tracing::warn!("{w}");
    }
    emit(&summary, json, || {
        let mut t = String::new();
        for s in &summaries {
            let _ = writeln!(
                t,
                "{}: {} of {} patches kept, MTA {}",
                s.left,
                s.kept,
                s.patches,
                s.mta_deg.map_or("n/a".into(), |m| format!("{m:.1}°"))
            );
            if a.timings {
                let ts = s.timings_s;
                let _ = writeln!(
                    t,
                    "  rectify {:.3} s, match {:.3} s, segment {:.3} s, planes {:.3} s",
                    ts[0], ts[1], ts[2], ts[3]
                );
            }
        }
        for w in &warnings {
            let _ = writeln!(t, "warning: {w}");
        }
        let _ = write!(t, "wrote {}", a.output.join("patches.csv").display());
        t
    })
}
