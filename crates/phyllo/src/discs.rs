//! The GROWSCREEN 3D leaf-disc pipeline (the seed's §5.4 and Appendix S1): one stereo pair
//! from a camera that a stage shifts by `b` → per disc its projected area A2D and its 3D
//! surface area A3D.
//!
//! Per pair: flat-field correction with reference images (optional); rotation of both images
//! about the image centre by the rig's scan-line angle; disc segmentation of the first image
//! and of the second, matched by expected disparity ([`phyllo_segment::discs`]); per matched
//! disc, C2 matching in its ROI (window and disparity range of the set-up profile), a disc
//! median filter on the disparity, normalized convolution filling unmatched pixels,
//! triangulation with the stage rig (R = I, t = (b, 0, 0): Z = f·b/d), a disc mean filter on
//! Z, and A3D as the area of the triangle mesh over every `grid_step`-th pixel.
//!
//! **Boundary.** The seed sums the triangles of the subsampled grid inside the mask. A cell
//! of the grid (s × s pixels, s = 7) that the disc's outline crosses is counted with the
//! share of its pixels inside the mask: A3D = Σ over cells of (area of the cell's two
//! triangles) × (mask pixels in the cell / s²). The cell's vertices outside the mask take the
//! filled, smoothed Z, which continues the disc's surface. Counting only cells wholly inside
//! the mask would drop a rim about s/2 px wide (≈ 4 % of a 300 px disc); the tests measure the
//! bias of this rule on rendered discs.

use phyllo_camera::Intrinsics;
use phyllo_geometry::area::{Boundary, surface_area_mm2};
use phyllo_image::filter::mean::mean_disc;
use phyllo_image::filter::median::median_disc;
use phyllo_image::filter::normconv::fill_unknown;
use phyllo_image::resample::sample_bilinear;
use phyllo_image::{GrayF32, Mask};
use phyllo_segment::discs::{Disc, DiscParams, flat_field, match_discs, segment_discs};
use phyllo_stereo::matcher::{DisparitySpan, MatchParams, Window, match_pair};
use phyllo_stereo::triangulate::Rectified;

use crate::error::Error;
use crate::stereo::StereoPair;
use crate::workflow::Settings;

/// A set-up profile (the settings of the disc pipeline and of a disc campaign): every key
/// optional in its TOML file, Biskup (2009)'s values by default (§5.4 and Appendix S1: a
/// 1280 × 960 NIR camera on a 20 mm stage).
///
/// ```toml
/// focal_px = 3500
/// principal_point_px = [639.5, 479.5]
/// baseline_mm = 20
/// scan_line_angle_deg = -0.09
/// disparities = "620:680"              # or [620, 680]
/// window = "35x15"                     # or [35, 15]
/// median_radius_px = 25
/// mean_radius_px = 15
/// grid_step_px = 7
/// fill_sigma_px = 7
/// warp_range_px = 4                     # warped passes (phyllo's); 0 for the seed's one pass
/// rgr_running_mean_h = 2.5              # 0 for none
/// lights_on_h = 6                       # light schedule (clock hours)
/// lights_off_h = 22
///
/// [segmentation]
/// min_gray = 100
/// max_gray = 255
/// erosion_px = 10
/// ring_fraction = 0.6
/// min_area_px = 500
/// disparity_tolerance_px = 100
/// max_dy_px = 50
/// track_radius_px = 360
/// roi_margin_px = 20
/// ```
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscConfig {
    /// Focal length (px). Default 3500.
    pub focal_px: f64,
    /// Principal point (px). Default the centre of a 1280 × 960 image, [639.5, 479.5].
    pub principal_point_px: [f64; 2],
    /// Stage shift between the two images (mm). Default 20.
    pub baseline_mm: f64,
    /// Angle between the scan lines and the stage motion (°): both images are rotated by it.
    /// Default −0.09.
    pub scan_line_angle_deg: f64,
    /// Disparity range (px). Default 620:680.
    pub disparities: DisparitySpan,
    /// C2 window (px). Default 35 × 15.
    pub window: Window,
    /// Disc median filter on disparity (px). Default 25.
    pub median_radius_px: usize,
    /// Disc mean filter on Z (px). Default 15.
    pub mean_radius_px: usize,
    /// Mesh grid step (px). Default 7.
    pub grid_step_px: usize,
    /// σ of the normalized convolution that fills unmatched pixels (px). Default 7.
    pub fill_sigma_px: f64,
    /// Half-range (px) of the second, warped matching pass; 0 for the seed's single pass.
    /// Default 4. The second image is warped by the first pass's disparity surface (a robust
    /// quadratic over the disc), so that a disc tilted along the stage's motion, whose
    /// disparity changes by several pixels across the 35 px window, is matched without the
    /// fronto-parallel window's stretch; the second pass searches ±this range about it.
    pub warp_range_px: u32,
    /// Running mean of RGR (h); 0 for none. Default 2.5.
    pub rgr_running_mean_h: f64,
    /// Lights on (clock hour). Default 6: phyllo's, not the dissertation's (its plants grew
    /// at 12 h / 12 h without the clock hours given).
    pub lights_on_h: f64,
    /// Lights off (clock hour). Default 22 (phyllo's).
    pub lights_off_h: f64,
    /// Segmentation (its `expected_disparity_px` follows from `disparities`).
    pub segmentation: DiscParams,
}

impl Default for DiscConfig {
    fn default() -> Self {
        Self {
            focal_px: 3500.0,
            principal_point_px: [639.5, 479.5],
            baseline_mm: 20.0,
            scan_line_angle_deg: -0.09,
            disparities: DisparitySpan::new(620, 680),
            window: Window::new(35, 15),
            median_radius_px: 25,
            mean_radius_px: 15,
            grid_step_px: 7,
            fill_sigma_px: 7.0,
            warp_range_px: 4,
            rgr_running_mean_h: 2.5,
            lights_on_h: 6.0,
            lights_off_h: 22.0,
            segmentation: DiscParams::default(),
        }
    }
}

impl Settings for DiscConfig {
    const WHAT: &'static str = "leaf-disc profile";

    fn validate(&self) -> Result<(), Error> {
        for (key, v) in [
            ("focal_px", self.focal_px),
            ("baseline_mm", self.baseline_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::config(key, format!("{v}: must be finite and > 0")));
            }
        }
        for (key, v) in [
            ("principal_point_px", self.principal_point_px[0]),
            ("principal_point_px", self.principal_point_px[1]),
            ("scan_line_angle_deg", self.scan_line_angle_deg),
            ("fill_sigma_px", self.fill_sigma_px),
            ("rgr_running_mean_h", self.rgr_running_mean_h),
            ("lights_on_h", self.lights_on_h),
            ("lights_off_h", self.lights_off_h),
        ] {
            if !v.is_finite() {
                return Err(Error::config(key, format!("{v}: must be finite")));
            }
        }
        if self.disparities.min_px > self.disparities.max_px {
            return Err(Error::config(
                "disparities",
                format!("{}: the minimum exceeds the maximum", self.disparities),
            ));
        }
        if !self.window.is_odd() {
            return Err(Error::config(
                "window",
                format!("{}: both sides must be odd", self.window),
            ));
        }
        if self.grid_step_px == 0 {
            return Err(Error::config("grid_step_px", "must be at least 1"));
        }
        if self.warp_range_px > 50 {
            return Err(Error::config(
                "warp_range_px",
                format!(
                    "{}: at most 50 (the warped passes correct the first pass by a few pixels)",
                    self.warp_range_px
                ),
            ));
        }
        Ok(())
    }
}

impl DiscConfig {
    /// The camera's intrinsics (square pixels).
    pub fn intrinsics(&self) -> Intrinsics {
        let [cx, cy] = self.principal_point_px;
        Intrinsics::new(self.focal_px, self.focal_px, cx, cy)
    }

    /// The stage rig's triangulation constants (R = I, t = (b, 0, 0), Z = f·b/d).
    pub fn geometry(&self) -> Rectified {
        let [cx, cy] = self.principal_point_px;
        Rectified {
            f_px: self.focal_px,
            cx_px: cx,
            cy_px: cy,
            baseline_mm: self.baseline_mm,
            doffs_px: 0.0,
        }
    }

    /// The light schedule.
    pub fn schedule(&self) -> phyllo_analysis::growth::LightSchedule {
        phyllo_analysis::growth::LightSchedule {
            on_h: self.lights_on_h,
            off_h: self.lights_off_h,
        }
    }

    /// The RGR running-mean window (h), if any.
    pub fn running_mean_h(&self) -> Option<f64> {
        let w = self.rgr_running_mean_h;
        (w > 0.0).then_some(w)
    }
}

/// What became of a disc.
#[derive(Clone, Debug, PartialEq)]
pub enum DiscStatus {
    /// Measured.
    Valid,
    /// Not measured, and why.
    Invalid(String),
}

/// One disc of a pair.
#[derive(Clone, Debug)]
pub struct DiscMeasurement {
    /// The segmented disc of the first image (in the rotated frame).
    pub disc: Disc,
    /// A2D (px).
    pub a2d_px: usize,
    /// A2D (mm²) at the disc's mean distance: a2d_px × (Z/f)².
    pub a2d_mm2: Option<f64>,
    /// A3D (mm²).
    pub a3d_mm2: Option<f64>,
    /// Mean Z over the disc (mm).
    pub mean_z_mm: Option<f64>,
    /// Share of the disc's pixels that the matcher matched (before filling).
    pub matched_share: f64,
    /// Valid or why not.
    pub status: DiscStatus,
}

/// The discs of one pair; an empty list with `invalid` set when the pair shows none.
#[derive(Clone, Debug)]
pub struct PairMeasurement {
    /// Every disc of the first image.
    pub discs: Vec<DiscMeasurement>,
    /// Why the whole pair is INVALID (no disc found, none matched).
    pub invalid: Option<String>,
}

fn crop_padded(image: &GrayF32, x0: isize, y0: isize, w: usize, h: usize) -> GrayF32 {
    let (iw, ih) = (image.width() as isize, image.height() as isize);
    GrayF32::from_fn(w, h, |x, y| {
        let (gx, gy) = (x0 + x as isize, y0 + y as isize);
        if gx >= 0 && gy >= 0 && gx < iw && gy < ih {
            image[(gx as usize, gy as usize)]
        } else {
            0.0
        }
    })
}

/// The first step of a pair (Biskup 2009, §5.4 "segmentation"): the stage pair made ready
/// (flat-field corrected, rotated by the scan-line angle), the discs of its first image and
/// which of them matched a disc of the second.
#[derive(Clone, Debug)]
pub struct SegmentedPair {
    /// The pair, as [`measure_disc`] matches it.
    pub pair: StereoPair,
    /// The discs of the first image (in the rotated frame).
    pub discs: Vec<Disc>,
    /// Per disc, whether a disc of the second image matched it.
    pub matched: Vec<bool>,
}

/// Makes the pair ready for matching: checks the sizes and the profile, flat-field corrects
/// with the references (when given) and rotates both images by the scan-line angle.
pub fn prepare_pair(
    first: &GrayF32,
    second: &GrayF32,
    references: Option<(&GrayF32, &GrayF32)>,
    config: &DiscConfig,
) -> Result<StereoPair, Error> {
    if first.size() != second.size() {
        return Err(Error::SizeMismatch {
            a: "the first image of a pair".into(),
            a_size: first.size(),
            b: "the second".into(),
            b_size: second.size(),
            rule: "the images of a pair must have one size",
        });
    }
    config.validate()?;
    let (a, b) = match references {
        Some((ra, rb)) => (flat_field(first, ra)?, flat_field(second, rb)?),
        None => (first.clone(), second.clone()),
    };
    Ok(StereoPair::stage(
        a,
        b,
        config.geometry(),
        config.scan_line_angle_deg,
    ))
}

/// Segments the discs of a pair and matches them between its images (steps 1–5 and 7 of the
/// dissertation's segmentation; the plant ids, step 6, are the caller's: they need the
/// campaign's earlier captures).
pub fn segment_pair(
    first: &GrayF32,
    second: &GrayF32,
    references: Option<(&GrayF32, &GrayF32)>,
    config: &DiscConfig,
) -> Result<SegmentedPair, Error> {
    let pair = prepare_pair(first, second, references, config)?;
    let d = config.disparities;
    let mut params = config.segmentation.clone();
    params.expected_disparity_px = 0.5 * f64::from(d.min_px + d.max_px);
    let discs = segment_discs(&pair.left_gray, &params)?;
    if discs.is_empty() {
        return Ok(SegmentedPair {
            pair,
            discs,
            matched: Vec::new(),
        });
    }
    let db = segment_discs(&pair.right_gray, &params)?;
    let matched = match_discs(&discs, &db, &params)
        .into_iter()
        .map(|m| m.is_some())
        .collect();
    Ok(SegmentedPair {
        pair,
        discs,
        matched,
    })
}

/// The measurement of a disc that no disc of the second image matched.
pub fn unmatched(disc: Disc, config: &DiscConfig) -> DiscMeasurement {
    let d = config.disparities;
    DiscMeasurement {
        a2d_px: disc.a2d_px,
        disc,
        a2d_mm2: None,
        a3d_mm2: None,
        mean_z_mm: None,
        matched_share: 0.0,
        status: DiscStatus::Invalid(format!(
            "no disc in the second image at disparity {}..{} px",
            d.min_px, d.max_px
        )),
    }
}

/// Why a pair is INVALID as a whole, from its measured discs.
pub fn pair_invalid(discs: &[DiscMeasurement]) -> Option<String> {
    if discs.is_empty() {
        return Some("no disc found in the first image".into());
    }
    discs
        .iter()
        .all(|d| d.status != DiscStatus::Valid)
        .then(|| "no disc of the first image matched one of the second".to_string())
}

/// Measures the discs of one pair (`first`, `second`: gray images of one size, the stage
/// moving the camera by +b along x between them; `references`: the flat-field images of the
/// two positions): [`segment_pair`], then [`measure_disc`] for each matched disc.
pub fn measure_pair(
    first: &GrayF32,
    second: &GrayF32,
    references: Option<(&GrayF32, &GrayF32)>,
    config: &DiscConfig,
) -> Result<PairMeasurement, Error> {
    let seg = segment_pair(first, second, references, config)?;
    let mut out = Vec::with_capacity(seg.discs.len());
    for (disc, matched) in seg.discs.into_iter().zip(seg.matched) {
        out.push(if matched {
            measure_disc(&seg.pair, disc, config)?
        } else {
            unmatched(disc, config)
        });
    }
    let invalid = pair_invalid(&out);
    Ok(PairMeasurement {
        discs: out,
        invalid,
    })
}

/// The 3D reconstruction of one matched disc (Biskup 2009, §5.4 "stereo matching and 3D
/// reconstruction"): C2 matching in its ROI, disc median filter, normalized-convolution
/// filling, triangulation, disc mean filter on Z, A3D on the grid, A2D in mm².
pub fn measure_disc(
    pair: &StereoPair,
    disc: Disc,
    config: &DiscConfig,
) -> Result<DiscMeasurement, Error> {
    let (a, b) = (&pair.left_gray, &pair.right_gray);
    let (wx, wy) = (config.window.half_width(), config.window.half_height());
    let roi = disc.roi;
    let (d_min, d_max) = (config.disparities.min_px, config.disparities.max_px);
    let span = (d_max - d_min) as usize;
    // Crops of one size: the first from the ROI's left edge (less the window) over the ROI
    // plus the disparity span; the second shifted left by the largest disparity.
    let lx0 = roi.x as isize - wx as isize;
    let ly0 = roi.y as isize - wy as isize;
    let (cw, ch) = (roi.width + 2 * wx + span, roi.height + 2 * wy);
    let rx0 = lx0 - d_max as isize;
    let left = crop_padded(a, lx0, ly0, cw, ch);
    let right = crop_padded(b, rx0, ly0, cw, ch);
    let offset = d_max; // d = d_crop + offset
    let p = MatchParams {
        window: config.window,
        disparities: DisparitySpan::new(d_min - offset, 0),
        ..MatchParams::default()
    };
    let d = match_pair(&left, &right, &p)?;
    // Disparity over the ROI, NaN outside the disc.
    let mask = &disc.mask;
    let (w, h) = mask.size();
    let mut disp = GrayF32::from_fn(w, h, |x, y| {
        let v = d.disparity[(x + wx, y + wy)];
        if mask[(x, y)] && v.is_finite() {
            v + offset as f32
        } else {
            f32::NAN
        }
    });
    if config.warp_range_px > 0
        && let Some(surface) = quadratic_fit(&disp)
    {
        // Second pass: warped by the robust quadratic of the first.
        let r = config.warp_range_px as usize;
        let second = warped_pass(pair, &disc, config, 2 * r, &|x, y| surface.at_f(x, y))?;
        // Third pass: warped by the second's own disparity map (median-filtered over 7 px,
        // holes filled, its quadratic beyond the disc), for shapes that a quadratic does not
        // follow (a disc bent on a cylinder of its own size).
        disp = match quadratic_fit(&second) {
            Some(trend) => {
                let map =
                    median_and_fill(&second, &disc.mask, Some(&trend), 7, config.fill_sigma_px)?;
                // Finite over the ROI: the trend where the fill left a hole.
                let map = GrayF32::from_fn(w, h, |x, y| {
                    let v = map[(x, y)];
                    if v.is_finite() {
                        v
                    } else {
                        trend.at(x, y) as f32
                    }
                });
                warped_pass(pair, &disc, config, r, &|x, y| {
                    sample_bilinear(&map, x as f32, y as f32)
                        .map_or_else(|| trend.at_f(x, y), f64::from)
                })?
            }
            None => second,
        };
    }
    let inside = mask.count().max(1);
    let matched = disp.as_slice().iter().filter(|v| v.is_finite()).count();
    let matched_share = matched as f64 / inside as f64;
    if matched == 0 {
        return Ok(DiscMeasurement {
            a2d_px: disc.a2d_px,
            disc,
            a2d_mm2: None,
            a3d_mm2: None,
            mean_z_mm: None,
            matched_share,
            status: DiscStatus::Invalid("no pixel of the disc matched".into()),
        });
    }
    // The disc's trend continued outside its mask (a robust quadratic surface in x, y), so
    // the median and mean filters see a symmetric neighbourhood at the rim instead of
    // flattening it toward the interior.
    let trend = quadratic_fit(&disp);
    let filled = median_and_fill(
        &disp,
        mask,
        trend.as_ref(),
        config.median_radius_px,
        config.fill_sigma_px,
    )?;
    // Z = f·b/d of the stage rig (the pair's geometry), then the disc mean filter.
    let k = pair.rectified.unwrap_or_else(|| config.geometry());
    let z = mean_disc(&k.depth_map(&filled), config.mean_radius_px);
    let point = |x: usize, y: usize| -> Option<[f64; 3]> {
        let zz = f64::from(z[(x, y)]);
        if !zz.is_finite() {
            return None;
        }
        let (gx, gy) = ((roi.x + x) as f64, (roi.y + y) as f64);
        Some([
            (gx - k.cx_px) * zz / k.f_px,
            (gy - k.cy_px) * zz / k.f_px,
            zz,
        ])
    };
    let (a3d, _) = surface_area_mm2(mask, config.grid_step_px, Boundary::CoverageWeighted, point);
    let zs: Vec<f64> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| mask[(x, y)] && z[(x, y)].is_finite())
        .map(|(x, y)| f64::from(z[(x, y)]))
        .collect();
    let mean_z = zs.iter().sum::<f64>() / zs.len().max(1) as f64;
    let a2d_mm2 = disc.a2d_px as f64 * (mean_z / k.f_px) * (mean_z / k.f_px);
    Ok(DiscMeasurement {
        a2d_px: disc.a2d_px,
        disc,
        a2d_mm2: Some(a2d_mm2),
        a3d_mm2: Some(a3d),
        mean_z_mm: Some(mean_z),
        matched_share,
        status: DiscStatus::Valid,
    })
}

/// The second matching pass: the second image warped along its rows by the disparity surface
/// `surface` of the first pass (ROI coordinates), matched again over ±`warp_range_px`, and
/// the disparity `d = d' + surface(x − d', y)` of each disc pixel (NaN outside the disc and
/// where the second pass finds no peak).
///
/// A window that is fronto-parallel in the warped image follows the surface in the original:
/// the two windows hold the same surface patch, not one stretched by the disparity gradient
/// (on the seed's stage, 0.08 px/px for a disc tilted 25° along the motion: 2.9 px over the
/// 35 px window). The idea is that of iterative image deformation in PIV (Scarano 2002) and
/// of the warped second pass the issue names.
fn warped_pass(
    pair: &StereoPair,
    disc: &Disc,
    config: &DiscConfig,
    r: usize,
    surface: &dyn Fn(f64, f64) -> f64,
) -> Result<GrayF32, Error> {
    let (a, b) = (&pair.left_gray, &pair.right_gray);
    let (wx, wy) = (config.window.half_width(), config.window.half_height());
    let roi = disc.roi;
    let span = 2 * r;
    let lx0 = roi.x as isize - wx as isize;
    let ly0 = roi.y as isize - wy as isize;
    let (cw, ch) = (roi.width + 2 * wx + span, roi.height + 2 * wy);
    let left = crop_padded(a, lx0, ly0, cw, ch);
    // Warped column c of the second crop: the second image at the left column c − r less the
    // surface's disparity there, so that crop disparities −2r..0 stand for d' = −r..r.
    let right = GrayF32::from_fn(cw, ch, |c, row| {
        let (xr, yr) = (c as f64 - r as f64 - wx as f64, row as f64 - wy as f64);
        let gx = lx0 as f64 + c as f64 - r as f64 - surface(xr, yr);
        sample_bilinear(b, gx as f32, (ly0 + row as isize) as f32).unwrap_or(0.0)
    });
    let p = MatchParams {
        window: config.window,
        disparities: DisparitySpan::new(-(span as i32), 0),
        ..MatchParams::default()
    };
    let d = match_pair(&left, &right, &p)?;
    let mask = &disc.mask;
    let (w, h) = mask.size();
    Ok(GrayF32::from_fn(w, h, |x, y| {
        let v = d.disparity[(x + wx, y + wy)];
        if mask[(x, y)] && v.is_finite() {
            let d1 = f64::from(v) + r as f64;
            (d1 + surface(x as f64 - d1, y as f64)) as f32
        } else {
            f32::NAN
        }
    }))
}

/// The seed's disc median on a disparity map, then normalized convolution for the pixels of
/// the disc left without a value; outside the disc, before the median and after the fill,
/// the disc's `trend` (NaN without one), for the rim cells' outer vertices and the filters
/// that follow.
fn median_and_fill(
    disp: &GrayF32,
    mask: &Mask,
    trend: Option<&Quadratic>,
    median_radius_px: usize,
    fill_sigma_px: f64,
) -> Result<GrayF32, Error> {
    let (w, h) = mask.size();
    let extend = |img: &GrayF32| -> GrayF32 {
        GrayF32::from_fn(w, h, |x, y| {
            if mask[(x, y)] {
                img[(x, y)]
            } else {
                trend.map_or(f32::NAN, |q| q.at(x, y) as f32)
            }
        })
    };
    let smooth = median_disc(&extend(disp), median_radius_px);
    let certainty = GrayF32::from_fn(w, h, |x, y| {
        if mask[(x, y)] && smooth[(x, y)].is_finite() {
            1.0
        } else {
            0.0
        }
    });
    let masked = GrayF32::from_fn(w, h, |x, y| {
        if mask[(x, y)] {
            smooth[(x, y)]
        } else {
            f32::NAN
        }
    });
    Ok(extend(&fill_unknown(&masked, &certainty, fill_sigma_px)?))
}

/// A quadratic surface `c₀ + c₁u + c₂v + c₃u² + c₄uv + c₅v²` in coordinates normalised to
/// the ROI (`u = (x − s_x)/s_x`, `v = (y − s_y)/s_y`).
#[derive(Clone, Copy, Debug)]
struct Quadratic {
    c: [f64; 6],
    sx: f64,
    sy: f64,
}

impl Quadratic {
    fn basis(sx: f64, sy: f64, x: usize, y: usize) -> [f64; 6] {
        let (u, v) = ((x as f64 - sx) / sx.max(1.0), (y as f64 - sy) / sy.max(1.0));
        [1.0, u, v, u * u, u * v, v * v]
    }

    fn at(&self, x: usize, y: usize) -> f64 {
        Self::basis(self.sx, self.sy, x, y)
            .iter()
            .zip(&self.c)
            .map(|(b, c)| b * c)
            .sum()
    }

    /// The surface at fractional (or outside) ROI coordinates.
    fn at_f(&self, x: f64, y: f64) -> f64 {
        let (u, v) = (
            (x - self.sx) / self.sx.max(1.0),
            (y - self.sy) / self.sy.max(1.0),
        );
        [1.0, u, v, u * u, u * v, v * v]
            .iter()
            .zip(&self.c)
            .map(|(b, c)| b * c)
            .sum()
    }
}

/// Least-squares quadratic through the finite values of `img`, refitted once without
/// residuals beyond 3 robust SDs; `None` for fewer than 12 values or a singular system.
fn quadratic_fit(img: &GrayF32) -> Option<Quadratic> {
    let (w, h) = img.size();
    let (sx, sy) = (w as f64 / 2.0, h as f64 / 2.0);
    let solve = |keep: &dyn Fn(usize, usize, f64) -> bool| -> Option<Quadratic> {
        let mut ata = nalgebra::Matrix6::<f64>::zeros();
        let mut atb = nalgebra::Vector6::<f64>::zeros();
        let mut n = 0usize;
        for y in 0..h {
            for x in 0..w {
                let v = f64::from(img[(x, y)]);
                if !v.is_finite() || !keep(x, y, v) {
                    continue;
                }
                let b = nalgebra::Vector6::from_row_slice(&Quadratic::basis(sx, sy, x, y));
                ata += b * b.transpose();
                atb += b * v;
                n += 1;
            }
        }
        if n < 12 {
            return None;
        }
        let c = ata.cholesky()?.solve(&atb);
        Some(Quadratic {
            c: [c[0], c[1], c[2], c[3], c[4], c[5]],
            sx,
            sy,
        })
    };
    let first = solve(&|_, _, _| true)?;
    let mut res: Vec<f64> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| img[(x, y)].is_finite())
        .map(|(x, y)| (f64::from(img[(x, y)]) - first.at(x, y)).abs())
        .collect();
    res.sort_by(f64::total_cmp);
    let mad = res[res.len() / 2] * 1.4826;
    if mad == 0.0 {
        return Some(first);
    }
    solve(&|x, y, v| (v - first.at(x, y)).abs() <= 3.0 * mad).or(Some(first))
}

/// The ROI crops (image and mask) of a disc, for storage.
pub fn roi_crops(image: &GrayF32, disc: &Disc) -> (GrayF32, Mask) {
    (
        phyllo_segment::discs::crop(image, disc.roi),
        disc.mask.clone(),
    )
}
