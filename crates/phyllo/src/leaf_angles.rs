//! The leaf-angle workflow (Biskup 2009, §5.1): per stereo pair, rectify, match, segment
//! (automatic segments or manual regions), fit a plane to each leaf patch, measure its zenith,
//! azimuth and 3D area against a reference plane and north, filter, and summarise the
//! area-weighted distributions.
//!
//! The settings file (TOML; every table and key optional, the dissertation's values by
//! default):
//!
//! ```toml
//! reference = { roi = [300, 420, 600, 560] }   # or { normal = [0, 0, -1] } (left camera frame)
//! north = { vector = [0, -1, 0] }              # or { points = [x0, y0, x1, y1] } on the reference
//!
//! [matching]
//! window = "17x7"
//! disparities = "auto"        # or "150:450" (px), or "depth:800:1500" (mm, from the rig)
//! criterion = "c2"
//! lr_tolerance_px = 1         # or "off"
//!
//! [foliage]                   # HSV bounds of green pixels
//! hue_deg = [49, 169]
//! saturation = [0.196, 1.0]
//! value = [0.137, 1.0]
//! open_radius_px = 2
//! close_radius_px = 2
//!
//! [segmentation]              # Felzenszwalb–Huttenlocher
//! sigma = 0.5
//! k = 100
//! min_size = 100
//! surface_step_px = 1         # split segments at disparity steps; 0 for off (phyllo's)
//!
//! [ransac]
//! iterations = 200
//! seed = 1
//! # inlier_mm = 2             # a fixed inlier distance instead of the ±1 SD rule
//!
//! rois_inset_px = 0           # shrink manual regions by this many px (the dissertation: ~10 at 691×461)
//! # downsample = 5            # work at 1/5 of the resolution (the dissertation's 691×461 of 3456×2304)
//!
//! [filters]                   # the dissertation's Fig. 2 filters
//! max_variance_mm2 = 1
//! area_mm2 = [200, 5000]
//! max_zenith_deg = 80
//! pixels_at_691x461 = [100, 1000]
//! min_inlier_share = 0.2
//! azimuth_zenith_deg = [20, 70]
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use phyllo_analysis::angles::{AngleSummary, PatchAngle};
use phyllo_camera::StereoRig;
use phyllo_geometry::plane::{InlierRule, RansacParams, ReferenceFrame, fit_plane};
use phyllo_geometry::ply::PointCloud;
use phyllo_image::RgbU8;
use phyllo_segment::felzenszwalb::FhParams;
use phyllo_segment::foliage::FoliageParams;
use phyllo_stereo::matcher::DisparitySpan;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files;
use crate::formats::patches::{self, PatchRecord};
use crate::formats::rois::{self, Region};
use crate::leaf::{
    DEFAULT_SURFACE_STEP_PX, LeafAngles, PatchFilters, automatic_labels, exclude_labels,
    fit_patches, inset_labels, overlay, patch_table, point_near, region_labels,
};
use crate::progress::{Progress, checkpoint};
use crate::stereo::{MatchConfig, StereoPair, read_stereo_rig};
use crate::workflow::{Report, Settings, Workflow, display_paths, json};

/// Where "up" comes from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum Reference {
    /// A unit-free normal in the left camera's frame (x right, y down, z forward).
    Normal([f64; 3]),
    /// The plane fitted to the 3D points in this rectangle `[x0, y0, x1, y1]` of the left
    /// image (the dissertation's horizontal board); up is its normal towards the camera.
    Roi([f64; 4]),
}

/// Where north comes from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum North {
    /// A direction in the left camera's frame.
    Vector([f64; 3]),
    /// From the first to the second of two points `[x0, y0, x1, y1]` of the left image on the
    /// reference plane (e.g. marks on the board).
    Points([f64; 4]),
}

/// The `[segmentation]` table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentationConfig {
    /// Gaussian smoothing (px). Default 0.5 (Biskup 2009, §5.1).
    pub sigma: f32,
    /// Felzenszwalb's k (gray levels). Default 100.
    pub k: f32,
    /// Smallest segment (px). Default 100.
    pub min_size: usize,
    /// Largest disparity step between neighbours inside one patch (px); 0 switches the
    /// split off. Default 1 (phyllo's, see [`DEFAULT_SURFACE_STEP_PX`]).
    pub surface_step_px: f32,
}

impl Default for SegmentationConfig {
    fn default() -> Self {
        let fh = FhParams::default();
        Self {
            sigma: fh.sigma,
            k: fh.k,
            min_size: fh.min_size,
            surface_step_px: DEFAULT_SURFACE_STEP_PX,
        }
    }
}

/// The `[ransac]` table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RansacConfig {
    /// 3-point samples. Default 200.
    pub iterations: usize,
    /// Seed of the draws (each patch's stream is this seed xor its label). Default 1.
    pub seed: u64,
    /// Inliers within this distance (mm); absent: within 1 SD of the sample plane's
    /// distances (the dissertation's rule).
    pub inlier_mm: Option<f64>,
}

impl Default for RansacConfig {
    fn default() -> Self {
        let r = RansacParams::default();
        Self {
            iterations: r.iterations,
            seed: r.seed,
            inlier_mm: None,
        }
    }
}

/// The settings of the leaf-angle workflow (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LeafAngleConfig {
    /// The reference plane (required).
    pub reference: Option<Reference>,
    /// North (required).
    pub north: Option<North>,
    /// Stereo matching.
    pub matching: MatchConfig,
    /// Foliage mask.
    pub foliage: FoliageParams,
    /// Segmentation.
    pub segmentation: SegmentationConfig,
    /// Plane fits.
    pub ransac: RansacConfig,
    /// Patch filters.
    pub filters: PatchFilters,
    /// Manual regions shrink by this many pixels of the rectified left image before the
    /// plane fits. Default 0. The dissertation dropped about 10 px at 691 × 461 px, which is
    /// about 50 px at its cameras' full 3456 × 2304.
    pub rois_inset_px: f64,
    /// Work at 1/k of the images' resolution: images averaged over k × k blocks, the rig,
    /// regions, reference region and north points scaled with them. Default 1. The
    /// dissertation worked at 1/5 of 3456 × 2304. None (the default): full resolution.
    pub downsample: Option<usize>,
}

impl Settings for LeafAngleConfig {
    const WHAT: &'static str = "leaf-angle settings file";

    fn validate(&self) -> Result<()> {
        self.matching.validate("matching.")?;
        if let Some(k) = self.downsample
            && !(1..=64).contains(&k)
        {
            return Err(Error::config("downsample", format!("{k}: must be 1 to 64")));
        }
        let f = &self.filters;
        let s = &self.segmentation;
        let numbers = [
            ("filters.max_variance_mm2", f.max_variance_mm2),
            ("filters.area_mm2", f.area_mm2.0),
            ("filters.area_mm2", f.area_mm2.1),
            ("filters.max_zenith_deg", f.max_zenith_deg),
            ("filters.pixels_at_691x461", f.pixels_at_691x461.0),
            ("filters.pixels_at_691x461", f.pixels_at_691x461.1),
            ("filters.min_inlier_share", f.min_inlier_share),
            ("filters.azimuth_zenith_deg", f.azimuth_zenith_deg.0),
            ("filters.azimuth_zenith_deg", f.azimuth_zenith_deg.1),
            ("segmentation.sigma", f64::from(s.sigma)),
            ("segmentation.k", f64::from(s.k)),
            ("segmentation.surface_step_px", f64::from(s.surface_step_px)),
            ("ransac.inlier_mm", self.ransac.inlier_mm.unwrap_or(0.0)),
            ("rois_inset_px", self.rois_inset_px),
        ];
        for (key, v) in numbers {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::config(
                    key,
                    format!("{v}: every number must be finite and ≥ 0"),
                ));
            }
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self.reference {
            Some(Reference::Normal(n)) if !finite(&n) => {
                return Err(Error::config("reference.normal", "must be finite"));
            }
            Some(Reference::Roi(r)) if !finite(&r) => {
                return Err(Error::config("reference.roi", "must be finite"));
            }
            _ => {}
        }
        match self.north {
            Some(North::Vector(n)) if !finite(&n) => {
                Err(Error::config("north.vector", "must be finite"))
            }
            Some(North::Points(p)) if !finite(&p) => {
                Err(Error::config("north.points", "must be finite"))
            }
            _ => Ok(()),
        }
    }
}

impl LeafAngleConfig {
    /// The segmentation's parameters.
    pub fn fh(&self) -> FhParams {
        FhParams {
            sigma: self.segmentation.sigma,
            k: self.segmentation.k,
            min_size: self.segmentation.min_size,
        }
    }

    /// The surface split, `None` when off.
    pub fn surface_step_px(&self) -> Option<f32> {
        let s = self.segmentation.surface_step_px;
        (s > 0.0).then_some(s)
    }

    /// The plane fits' parameters.
    pub fn ransac(&self) -> RansacParams {
        RansacParams {
            rule: self
                .ransac
                .inlier_mm
                .map_or(InlierRule::OneSd, InlierRule::ThresholdMm),
            iterations: self.ransac.iterations,
            seed: self.ransac.seed,
        }
    }
}

/// Rectifies, matches, segments (automatically, or by the given regions) and measures one
/// pair with `rig`. The reference and north of `config` (required) are turned into the
/// rectified frame.
pub fn analyze_pair(
    left: &RgbU8,
    right: &RgbU8,
    rig: &StereoRig,
    regions: Option<&[Region]>,
    config: &LeafAngleConfig,
) -> Result<LeafAngles> {
    analyze_pair_masked(left, right, rig, regions, None, config)
}

/// [`analyze_pair`] with an exclusion mask over the left image (true = not foliage: the
/// reference board, pots, labels), of the left image's size.
pub fn analyze_pair_masked(
    left: &RgbU8,
    right: &RgbU8,
    rig: &StereoRig,
    regions: Option<&[Region]>,
    exclude: Option<&phyllo_image::Mask>,
    config: &LeafAngleConfig,
) -> Result<LeafAngles> {
    if let Some(m) = exclude
        && m.size() != left.size()
    {
        return Err(Error::config(
            "exclude mask",
            format!(
                "is {}×{} px but the left image is {}×{} px",
                m.width(),
                m.height(),
                left.width(),
                left.height()
            ),
        ));
    }
    let (Some(reference), Some(north)) = (config.reference, config.north) else {
        return Err(Error::config(
            "reference, north",
            "leaf angles need the reference plane (normal or roi) and north (vector or points)",
        ));
    };
    let t0 = Instant::now();
    let pair = StereoPair::from_rgb(left, right, rig, false)?;
    let t1 = Instant::now();
    let disparities = pair.span(config.matching.disparities, config.matching.window)?;
    let d = pair.match_with(&config.matching.params(disparities))?;
    let rc = pair.rectified.ok_or_else(|| {
        Error::config("rig", "the rectified rig gives no triangulation constants")
    })?;
    let points = rc.point_map(&d.disparity);
    let t2 = Instant::now();
    let size = pair.size();
    let lrgb = pair.left_rgb.clone().unwrap_or_else(|| left.clone());
    let mut labels = match regions {
        Some(r) => inset_labels(&region_labels(r, &pair, size), config.rois_inset_px),
        None => automatic_labels(
            &lrgb,
            &d.disparity,
            &config.foliage,
            &config.fh(),
            config.surface_step_px(),
        ),
    };
    if let Some(m) = exclude {
        exclude_labels(&mut labels, m, &pair);
    }
    let t3 = Instant::now();
    let ransac = config.ransac();
    let patches = fit_patches(&points, &labels, &ransac, (rc.f_px, rc.cx_px, rc.cy_px));
    let up = match reference {
        Reference::Normal(n) => pair.rectified_from_left * Vector3::from(n),
        Reference::Roi([x0, y0, x1, y1]) => {
            let (a, b) = (pair.to_rectified_px(x0, y0), pair.to_rectified_px(x1, y1));
            let (Some(a), Some(b)) = (a, b) else {
                return Err(Error::config(
                    "reference.roi",
                    "the reference region lies outside the rectified image",
                ));
            };
            let (w, h) = size;
            let mut pts = Vec::new();
            for y in (a.1.min(b.1).max(0.0) as usize)..(a.1.max(b.1).min(h as f64) as usize) {
                for x in (a.0.min(b.0).max(0.0) as usize)..(a.0.max(b.0).min(w as f64) as usize) {
                    let p = points[(x, y)];
                    if p.iter().all(|v| v.is_finite()) {
                        pts.push(Vector3::new(
                            f64::from(p[0]),
                            f64::from(p[1]),
                            f64::from(p[2]),
                        ));
                    }
                }
            }
            if pts.len() < 10 {
                return Err(Error::config(
                    "reference.roi",
                    format!(
                        "the reference region [{x0}, {y0}, {x1}, {y1}] has {} valid 3D points; it \
                         needs at least 10 (is it on the textured board, inside the disparity range?)",
                        pts.len()
                    ),
                ));
            }
            fit_plane(&pts, &ransac)
                .ok_or_else(|| {
                    Error::config("reference.roi", "no plane fits the reference region")
                })?
                .normal
        }
    };
    let north_v = match north {
        North::Vector(v) => pair.rectified_from_left * Vector3::from(v),
        North::Points([x0, y0, x1, y1]) => {
            let p = |x: f64, y: f64| {
                pair.to_rectified_px(x, y)
                    .and_then(|(u, v)| point_near(&points, u, v))
                    .ok_or_else(|| {
                        Error::config(
                            "north.points",
                            format!("the north point ({x}, {y}) has no valid 3D point within 5 px"),
                        )
                    })
            };
            p(x1, y1)? - p(x0, y0)?
        }
    };
    let frame = ReferenceFrame::new(up, north_v).ok_or_else(|| {
        Error::config(
            "reference, north",
            "the reference normal and north are parallel or zero",
        )
    })?;
    let mut rows = patch_table(&patches, &frame, &config.filters, size);
    let mut orientations = Vec::new();
    if let Some(r) = regions {
        // Manual regions are the user's choice: keep them whatever their size.
        for row in &mut rows {
            row.name = r.get(row.id as usize - 1).map(|g| g.id.clone());
            if matches!(row.rejected_by, Some("pixels" | "area")) {
                row.rejected_by = None;
                row.kept = true;
            }
        }
        // The leaflets whose midvein is given.
        for (k, region) in r.iter().enumerate() {
            let (Some(b), Some(t)) = (region.base, region.tip) else {
                continue;
            };
            let label = k as u32 + 1;
            let plane = patches
                .iter()
                .find(|p| p.id == label)
                .and_then(|p| p.plane.as_ref());
            let ends = (
                pair.to_rectified_px(b[0], b[1]),
                pair.to_rectified_px(t[0], t[1]),
            );
            let orientation = match (plane, ends) {
                (Some(plane), (Some(bp), Some(tp))) => crate::orientation::orientation(
                    &points,
                    &labels,
                    label,
                    plane,
                    bp,
                    tp,
                    (rc.f_px, rc.cx_px, rc.cy_px),
                    &frame,
                    &ransac,
                ),
                _ => None,
            };
            orientations.push((region.id.clone(), orientation));
        }
    }
    let t4 = Instant::now();
    Ok(LeafAngles {
        left_rgb: lrgb,
        disparity: d.disparity,
        labels,
        points,
        rows,
        orientations,
        timings_s: [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
            (t4 - t3).as_secs_f64(),
        ],
        disparities,
    })
}

/// The leaf-angle workflow (`phyllo leaf-angles`).
///
/// ```no_run
/// use phyllo::leaf_angles::{LeafAngleConfig, LeafAngleInput, LeafAngleOutputs, LeafAngleWorkflow};
/// use phyllo::progress::Quiet;
/// use phyllo::workflow::{Report, Settings, Workflow};
///
/// let config = LeafAngleConfig::read("leaf.toml".as_ref())?; // reference, north, filters…
/// let input = LeafAngleInput {
///     rig: "rig.toml".into(),
///     pairs: vec![("left.png".into(), "right.png".into())],
///     ..LeafAngleInput::default()
/// };
/// let report = LeafAngleWorkflow::run(&input, &config, &Quiet)?;
/// report.write(&LeafAngleOutputs {
///     dir: "angles".into(),
///     ..Default::default()
/// })?;
/// # Ok::<(), phyllo::Error>(())
/// ```
pub struct LeafAngleWorkflow;

/// Its input.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct LeafAngleInput {
    /// Rig file (phyllo TOML, OpenCV YAML/XML, Middlebury calib.txt); pairs are rectified
    /// with it.
    pub rig: PathBuf,
    /// The pairs (left, right).
    pub pairs: Vec<(PathBuf, PathBuf)>,
    /// Manual regions (ROI JSON) instead of the automatic segmentation.
    pub rois: Option<PathBuf>,
    /// The settings file the config came from, for the record.
    pub config_file: Option<PathBuf>,
    /// Keep each pair's labelled point cloud for the report (about 20 bytes per matched
    /// pixel and pair).
    pub keep_points: bool,
    /// A constant exclusion mask over the left images (an image of their size: nonzero
    /// pixels are excluded, such as the reference board and other fixed objects).
    pub exclude_mask: Option<PathBuf>,
}

/// One pair's result in the report.
#[derive(Clone, Debug)]
pub struct PairResult {
    /// Left image.
    pub left: PathBuf,
    /// Right image.
    pub right: PathBuf,
    /// Its patches, as `patches.csv` holds them.
    pub records: Vec<PatchRecord>,
    /// The disparities searched.
    pub disparities: DisparitySpan,
    /// The kept patches' distributions.
    pub angles: AngleSummary,
    /// Seconds per stage: rectify, match, segment, planes.
    pub timings_s: [f64; 4],
    /// The overlay (kept patches coloured by zenith, their normals drawn).
    pub overlay: RgbU8,
    /// The labelled point cloud, when the input asked to keep it.
    pub cloud: Option<PointCloud>,
    /// The orientation of each region with a base and a tip (`None`: its plane or an end
    /// could not be found), by region id.
    pub orientations: Vec<(String, Option<crate::orientation::Orientation>)>,
}

/// What the workflow gives.
#[derive(Clone, Debug)]
pub struct LeafAngleReport {
    /// Per pair.
    pub pairs: Vec<PairResult>,
    /// Pairs without foliage patches, and the like.
    pub warnings: Vec<String>,
    /// The settings used.
    pub config: LeafAngleConfig,
    /// The settings file, if any.
    pub config_file: Option<PathBuf>,
}

/// Where the report goes.
#[derive(Clone, Debug, Default)]
pub struct LeafAngleOutputs {
    /// Folder: `patches.csv`, `summary.json`, `overlay_NNN.png` per pair.
    pub dir: PathBuf,
    /// Also `points_NNN.ply` per pair (needs [`LeafAngleInput::keep_points`]).
    pub points: bool,
    /// The text summary names each stage's time.
    pub timings: bool,
}

impl Workflow for LeafAngleWorkflow {
    const NAME: &'static str = "leaf-angles";
    type Input = LeafAngleInput;
    type Config = LeafAngleConfig;
    type Report = LeafAngleReport;

    fn run(
        input: &LeafAngleInput,
        config: &LeafAngleConfig,
        progress: &dyn Progress,
    ) -> Result<LeafAngleReport> {
        config.validate()?;
        if input.pairs.is_empty() {
            return Err(Error::config("pairs", "no stereo pairs given"));
        }
        let k = config.downsample.unwrap_or(1);
        let scale = |x: f64| crate::downsample::coordinate(x, k);
        let regions = input
            .rois
            .as_deref()
            .map(rois::read)
            .transpose()?
            .map(|rs| {
                rs.into_iter()
                    .map(|r| Region {
                        polygon: r
                            .polygon
                            .iter()
                            .map(|p| [scale(p[0]), scale(p[1])])
                            .collect(),
                        base: r.base.map(|p| [scale(p[0]), scale(p[1])]),
                        tip: r.tip.map(|p| [scale(p[0]), scale(p[1])]),
                        ..r
                    })
                    .collect::<Vec<_>>()
            });
        let exclude = input
            .exclude_mask
            .as_deref()
            .map(phyllo_image::io::read_mask)
            .transpose()?
            .map(|m| crate::downsample::mask(&m, k));
        // The reference region and north points are in full-resolution pixels.
        let mut scaled = *config;
        if let Some(Reference::Roi([x0, y0, x1, y1])) = config.reference {
            scaled.reference = Some(Reference::Roi([scale(x0), scale(y0), scale(x1), scale(y1)]));
        }
        if let Some(North::Points([x0, y0, x1, y1])) = config.north {
            scaled.north = Some(North::Points([scale(x0), scale(y0), scale(x1), scale(y1)]));
        }
        // A disparity span in pixels of the full-resolution pair.
        if let crate::stereo::DisparityRange::Span(d) = config.matching.disparities
            && k > 1
        {
            let k = k as i32;
            scaled.matching.disparities = crate::stereo::DisparityRange::Span(DisparitySpan::new(
                d.min_px.div_euclid(k),
                (d.max_px + k - 1).div_euclid(k),
            ));
        }
        progress.stage("pairs", input.pairs.len() as u64);
        let mut pairs = Vec::with_capacity(input.pairs.len());
        let mut warnings = Vec::new();
        for (lp, rp) in &input.pairs {
            checkpoint(progress)?;
            let (l, r) = (files::read_rgb_u8(lp)?, files::read_rgb_u8(rp)?);
            files::same_size(
                lp,
                l.size(),
                rp,
                r.size(),
                "a stereo pair must have one size",
            )?;
            let rig = crate::downsample::rig(&read_stereo_rig(&input.rig, l.size())?, k)?;
            let (l, r) = (crate::downsample::rgb(&l, k), crate::downsample::rgb(&r, k));
            let res =
                analyze_pair_masked(&l, &r, &rig, regions.as_deref(), exclude.as_ref(), &scaled)
                    .map_err(|e| e.during(format!("leaf angles of {}", lp.display())))?;
            if res.rows.is_empty() {
                warnings.push(format!(
                    "{}: no foliage patches (no green pixels with a valid disparity)",
                    lp.display()
                ));
            }
            let (ls, rs) = (lp.display().to_string(), rp.display().to_string());
            let records: Vec<PatchRecord> = res
                .rows
                .iter()
                .map(|row| PatchRecord::from_row(&ls, &rs, row))
                .collect();
            let kept: Vec<PatchAngle> = records
                .iter()
                .filter(|r| r.kept)
                .map(PatchRecord::angle)
                .collect();
            pairs.push(PairResult {
                left: lp.clone(),
                right: rp.clone(),
                angles: AngleSummary::of(&kept),
                records,
                disparities: res.disparities,
                timings_s: res.timings_s,
                overlay: overlay(&res),
                cloud: input.keep_points.then(|| res.cloud()),
                orientations: res.orientations.clone(),
            });
            progress.advance(1);
        }
        Ok(LeafAngleReport {
            pairs,
            warnings,
            config: *config,
            config_file: input.config_file.clone(),
        })
    }
}

/// How many of `records` each filter removed (the first filter a patch failed), in
/// [`crate::leaf::FILTERS`] order; other reasons are counted under their names.
pub fn removed_by(records: &[PatchRecord]) -> Vec<(String, usize)> {
    let mut counts: Vec<(String, usize)> = crate::leaf::FILTERS
        .iter()
        .map(|f| ((*f).to_string(), 0))
        .collect();
    for r in records
        .iter()
        .filter(|r| !r.kept && !r.rejected_by.is_empty())
    {
        match counts.iter_mut().find(|c| c.0 == r.rejected_by) {
            Some(c) => c.1 += 1,
            None => counts.push((r.rejected_by.clone(), 1)),
        }
    }
    counts
}

impl LeafAngleReport {
    /// The rows of `orientations.csv` ([`crate::orientation::csv_rows`]), every pair's.
    pub fn orientation_rows(&self) -> Vec<Vec<String>> {
        self.pairs
            .iter()
            .flat_map(|p| {
                crate::orientation::csv_rows(
                    &p.left.display().to_string(),
                    &p.right.display().to_string(),
                    &p.orientations,
                )
            })
            .collect()
    }

    /// Every pair's patches, in order.
    pub fn records(&self) -> Vec<PatchRecord> {
        self.pairs.iter().flat_map(|p| p.records.clone()).collect()
    }

    fn pair_summaries(&self) -> Vec<serde_json::Value> {
        self.pairs
            .iter()
            .map(|p| {
                let mut v = json(&p.angles);
                if let serde_json::Value::Object(m) = &mut v {
                    m.insert("left".into(), p.left.display().to_string().into());
                    m.insert("right".into(), p.right.display().to_string().into());
                    m.insert("patches".into(), p.records.len().into());
                    m.insert(
                        "kept".into(),
                        p.records.iter().filter(|r| r.kept).count().into(),
                    );
                    let removed: serde_json::Map<String, serde_json::Value> =
                        removed_by(&p.records)
                            .into_iter()
                            .map(|(f, n)| (f, n.into()))
                            .collect();
                    m.insert("removed_by".into(), removed.into());
                    m.insert("disparities".into(), p.disparities.to_string().into());
                    if !p.orientations.is_empty() {
                        let list: Vec<serde_json::Value> = p
                            .orientations
                            .iter()
                            .map(|(id, o)| serde_json::json!({ "region": id, "orientation": o }))
                            .collect();
                        m.insert("orientations".into(), list.into());
                    }
                    m.insert("timings_s".into(), json(&p.timings_s));
                }
                v
            })
            .collect()
    }

    /// The content of `summary.json`.
    pub fn summary_json(&self) -> serde_json::Value {
        serde_json::json!({
            "pairs": self.pair_summaries(),
            "warnings": self.warnings,
            "parameters": json(&self.config),
            "config_file": self.config_file.as_ref().map(|p| p.display().to_string()),
        })
    }
}

impl Report for LeafAngleReport {
    type Outputs = LeafAngleOutputs;

    fn write(&self, o: &LeafAngleOutputs) -> Result<Vec<PathBuf>> {
        crate::error::create_dir(&o.dir)?;
        let mut written = Vec::new();
        for (k, p) in self.pairs.iter().enumerate() {
            let out = o.dir.join(format!("overlay_{k:03}.png"));
            files::write_rgb(&out, &p.overlay)?;
            written.push(out);
            if o.points {
                let cloud = p.cloud.as_ref().ok_or_else(|| {
                    Error::config("points", "the run did not keep the point clouds")
                })?;
                let ply = o.dir.join(format!("points_{k:03}.ply"));
                phyllo_geometry::ply::write(&ply, cloud)?;
                written.push(ply);
            }
        }
        let csv = o.dir.join("patches.csv");
        patches::write(&csv, &self.records())?;
        written.push(csv);
        if self.pairs.iter().any(|p| !p.orientations.is_empty()) {
            let csv = o.dir.join("orientations.csv");
            crate::formats::write_csv(
                &csv,
                crate::orientation::CSV_COLUMNS,
                self.orientation_rows(),
            )?;
            written.push(csv);
        }
        let summary = o.dir.join("summary.json");
        files::write_json(&summary, &self.summary_json())?;
        written.push(summary);
        Ok(written)
    }

    fn summary(&self, _: &LeafAngleOutputs, written: &[PathBuf]) -> serde_json::Value {
        let mut v = self.summary_json();
        if let serde_json::Value::Object(m) = &mut v {
            m.insert("outputs".into(), display_paths(written).into());
        }
        v
    }

    fn text(&self, o: &LeafAngleOutputs, _: &[PathBuf]) -> String {
        use std::fmt::Write as _;
        let mut t = String::new();
        for p in &self.pairs {
            let _ = writeln!(
                t,
                "{}: {} of {} patches kept, MTA {} (disparities {})",
                p.left.display(),
                p.records.iter().filter(|r| r.kept).count(),
                p.records.len(),
                p.angles
                    .mta_deg
                    .map_or("n/a".into(), |m| format!("{m:.1}°")),
                p.disparities
            );
            let removed: Vec<String> = removed_by(&p.records)
                .iter()
                .filter(|(_, n)| *n > 0)
                .map(|(f, n)| format!("{f} {n}"))
                .collect();
            if !removed.is_empty() {
                let _ = writeln!(t, "  removed by: {}", removed.join(", "));
            }
            if o.timings {
                let ts = p.timings_s;
                let _ = writeln!(
                    t,
                    "  rectify {:.3} s, match {:.3} s, segment {:.3} s, planes {:.3} s",
                    ts[0], ts[1], ts[2], ts[3]
                );
            }
        }
        for w in &self.warnings {
            let _ = writeln!(t, "warning: {w}");
        }
        let _ = write!(t, "wrote {}", o.dir.join("patches.csv").display());
        t
    }
}

/// Reads the settings file if given (the defaults otherwise).
pub fn read_config(path: Option<&Path>) -> Result<LeafAngleConfig> {
    LeafAngleConfig::read_or_default(path)
}
