//! The one stereo pipeline of phyllo, and the disparity/reconstruct workflow on it.
//!
//! [`StereoPair`] is a pair made ready for matching — rectified with a rig (Bouguet), taken as
//! it is when already rectified, or, for a single camera on a stage, rotated so that the
//! stage motion runs along the scan lines — with the triangulation constants of its geometry.
//! Leaf angles, the leaf-disc pipeline and [`Stereo`] (`phyllo disparity`, `phyllo
//! reconstruct`) all match and triangulate through it. [`MatchConfig`] is the `[matching]`
//! table of their settings; its [`DisparityRange`] may be fixed, found by a coarse search
//! ([`DisparityRange::Auto`]), or derived from the rig and a depth range.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Rotation3;
use phyllo_camera::StereoRig;
use phyllo_camera::rectify::{self, Keep, Rectification};
use phyllo_camera::rigfile::{self, Rig};
use phyllo_geometry::ply::PointCloud;
use phyllo_image::io::DynImage;
use phyllo_image::{GrayF32, ImageView, RgbU8};
use phyllo_stereo::matcher::{
    Criterion, Disparity, DisparitySpan, MatchParams, ParseValueError, Window, match_pair,
};
use phyllo_stereo::triangulate::{PointMap, Rectified};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::{self, hashed};
use crate::preview::{Colormap, preview, with_legend};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, display_paths, json};

/// The disparities a workflow searches: given, found by a coarse search, or from a depth
/// range. Text forms: `MIN:MAX` (px), `auto`, `depth:NEAR:FAR` (mm).
///
/// ```
/// use phyllo::stereo::DisparityRange;
///
/// assert!(matches!("auto".parse(), Ok(DisparityRange::Auto)));
/// let d: DisparityRange = "depth:800:1500".parse().unwrap();
/// assert_eq!(d, DisparityRange::Depth { near_mm: 800.0, far_mm: 1500.0 });
/// assert_eq!("150:450".parse::<DisparityRange>().unwrap().to_string(), "150:450");
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RangeText", into = "String")]
pub enum DisparityRange {
    /// These disparities (px).
    Span(DisparitySpan),
    /// Found by matching the pair at a quarter of its size over most of the possible range:
    /// the 2nd to 98th percentile of the confident disparities, with a margin.
    #[default]
    Auto,
    /// The disparities of points between `near_mm` and `far_mm` from the rectified left
    /// camera (d = f·b/Z − doffs), widened by 15 % and 8 px on each side; needs a rig.
    Depth {
        /// Nearest depth (mm).
        near_mm: f64,
        /// Farthest depth (mm).
        far_mm: f64,
    },
}

impl std::str::FromStr for DisparityRange {
    type Err = ParseValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(Self::Auto);
        }
        if let Some(rest) = t.strip_prefix("depth:") {
            let bad = || ParseValueError {
                what: "depth range depth:NEAR:FAR",
                text: s.to_string(),
                reason: "expected depth:NEAR:FAR in mm with 0 < NEAR < FAR, e.g. depth:800:1500"
                    .into(),
            };
            let (a, b) = rest.split_once(':').ok_or_else(bad)?;
            let (near_mm, far_mm): (f64, f64) = (
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            );
            if !(near_mm.is_finite() && far_mm.is_finite() && near_mm > 0.0 && near_mm < far_mm) {
                return Err(bad());
            }
            return Ok(Self::Depth { near_mm, far_mm });
        }
        t.parse()
            .map(Self::Span)
            .map_err(|e: ParseValueError| ParseValueError {
                what: "disparity range (MIN:MAX, auto or depth:NEAR:FAR)",
                ..e
            })
    }
}

impl std::fmt::Display for DisparityRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Span(s) => s.fmt(f),
            Self::Auto => f.write_str("auto"),
            Self::Depth { near_mm, far_mm } => write!(f, "depth:{near_mm}:{far_mm}"),
        }
    }
}

impl From<DisparityRange> for String {
    fn from(d: DisparityRange) -> Self {
        d.to_string()
    }
}

/// What a settings file may hold for a [`DisparityRange`].
#[derive(Deserialize)]
#[serde(untagged)]
enum RangeText {
    Text(String),
    Pair([i32; 2]),
}

impl TryFrom<RangeText> for DisparityRange {
    type Error = ParseValueError;

    fn try_from(v: RangeText) -> Result<Self, Self::Error> {
        match v {
            RangeText::Text(t) => t.parse(),
            RangeText::Pair([a, b]) => format!("{a}:{b}").parse(),
        }
    }
}

/// The left-right tolerance in settings files: a number of pixels, or `"off"`.
mod lr_tolerance {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Value {
        Px(f32),
        Word(String),
    }

    pub(super) fn serialize<S: Serializer>(v: &Option<f32>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(px) => s.serialize_f32(*px),
            None => s.serialize_str("off"),
        }
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f32>, D::Error> {
        match Value::deserialize(d)? {
            Value::Px(v) => Ok(Some(v)),
            Value::Word(w) if w == "off" || w == "none" => Ok(None),
            Value::Word(w) => Err(serde::de::Error::custom(format!(
                "'{w}': a number of pixels or \"off\""
            ))),
        }
    }
}

/// The matching settings (the `[matching]` table of a settings file). Defaults: Biskup
/// (2009)'s canopy settings (§5.1): C2, a 17 × 7 window, left-right check within 1 px; the
/// disparity range found automatically.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchConfig {
    /// Correlation window `WxH` (px, odd). Default 17x7 (35x15 for leaf discs).
    pub window: Window,
    /// Disparities searched: `MIN:MAX` (px, d = x_left − x_right), `auto`, or
    /// `depth:NEAR:FAR` (mm). Default `auto`.
    pub disparities: DisparityRange,
    /// Criterion: `c2` (the dissertation's), `zncc` or `sad`. Default c2.
    pub criterion: Criterion,
    /// Left-right check tolerance (px), or `"off"`. Default 1.
    #[serde(with = "lr_tolerance")]
    pub lr_tolerance_px: Option<f32>,
    /// Reject pixels whose peak ratio is below this (C2/ZNCC: (1 − second)/(1 − best)). Off
    /// by default.
    pub min_peak_ratio: Option<f32>,
    /// Reject pixels whose left window's standard deviation is below this (gray levels). Off
    /// by default.
    pub min_texture: Option<f32>,
}

impl Default for MatchConfig {
    fn default() -> Self {
        let p = MatchParams::default();
        Self {
            window: p.window,
            disparities: DisparityRange::Auto,
            criterion: p.criterion,
            lr_tolerance_px: p.lr_tolerance_px,
            min_peak_ratio: None,
            min_texture: None,
        }
    }
}

impl MatchConfig {
    /// The matcher's parameters for the disparities `span`.
    pub fn params(&self, span: DisparitySpan) -> MatchParams {
        MatchParams {
            window: self.window,
            disparities: span,
            criterion: self.criterion,
            lr_tolerance_px: self.lr_tolerance_px,
            min_peak_ratio: self.min_peak_ratio,
            min_texture: self.min_texture,
            ..MatchParams::default()
        }
    }

    /// Checks the values that do not depend on the images; `table` prefixes the keys
    /// (`matching.`).
    pub fn validate(&self, table: &str) -> Result<()> {
        let w = self.window;
        if !w.is_odd() {
            return Err(Error::config(
                format!("{table}window"),
                format!("{w}: both sides must be odd"),
            ));
        }
        for (key, v) in [
            ("lr_tolerance_px", self.lr_tolerance_px),
            ("min_peak_ratio", self.min_peak_ratio),
            ("min_texture", self.min_texture),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(Error::config(
                    format!("{table}{key}"),
                    format!("{v}: must be a finite number ≥ 0"),
                ));
            }
        }
        Ok(())
    }
}

/// A stereo pair ready for matching: both images rectified (gray, f32), the rectified left
/// image in colour where there is one, and the pair's geometry.
#[derive(Clone, Debug)]
pub struct StereoPair {
    /// The rectified left image (gray).
    pub left_gray: GrayF32,
    /// The rectified right image (gray).
    pub right_gray: GrayF32,
    /// The rectified left image in colour (for point colours, overlays, foliage masks).
    pub left_rgb: Option<RgbU8>,
    /// The rectification phyllo applied, when it rectified the pair.
    pub rectification: Option<Rectification>,
    /// Triangulation constants, where the geometry is known.
    pub rectified: Option<Rectified>,
    /// Rotation from the left camera's frame to the frame of the point maps (identity when
    /// the pair came rectified): vectors given in the left camera frame (a reference normal,
    /// north) are turned by it before they are compared with the points.
    pub rectified_from_left: Rotation3<f64>,
}

impl StereoPair {
    /// Rectifies a pair with `rig` (Bouguet, valid pixels only); `left_rgb`, `right_rgb` are
    /// rectified too when given.
    pub fn rectify(
        gray: (&GrayF32, &GrayF32),
        rgb: Option<(&RgbU8, &RgbU8)>,
        rig: &StereoRig,
    ) -> Result<Self> {
        let rect = rectify::rectify(rig, Keep::ValidOnly)?;
        let (left_gray, right_gray) = rect.apply(gray.0, gray.1, 0.0)?;
        let left_rgb = match rgb {
            Some((l, r)) => Some(rect.apply(l, r, [0, 0, 0])?.0),
            None => None,
        };
        Ok(Self {
            left_gray,
            right_gray,
            left_rgb,
            rectified: Some(Rectified::from_rig(&rect.rig)?),
            rectified_from_left: rect.rectified_from_left,
            rectification: Some(rect),
        })
    }

    /// A pair that is already rectified, with its (rectified) rig if known.
    pub fn rectified(
        left_gray: GrayF32,
        right_gray: GrayF32,
        left_rgb: Option<RgbU8>,
        rig: Option<&StereoRig>,
    ) -> Result<Self> {
        Ok(Self {
            left_gray,
            right_gray,
            left_rgb,
            rectification: None,
            rectified: rig.map(Rectified::from_rig).transpose()?,
            rectified_from_left: Rotation3::identity(),
        })
    }

    /// A single camera on a stage (Biskup 2009, §5.4): the two images rotated about their
    /// centre by the scan-line angle, so that the stage motion runs along the rows, with the
    /// stage rig's constants (R = I, t = (b, 0, 0), Z = f·b/d).
    pub fn stage(
        first: GrayF32,
        second: GrayF32,
        geometry: Rectified,
        scan_line_angle_deg: f64,
    ) -> Self {
        let rotate = |img: GrayF32| {
            if scan_line_angle_deg == 0.0 {
                img
            } else {
                phyllo_image::resample::rotate_about_centre(&img, scan_line_angle_deg, 0.0)
            }
        };
        Self {
            left_gray: rotate(first),
            right_gray: rotate(second),
            left_rgb: None,
            rectification: None,
            rectified: Some(geometry),
            rectified_from_left: Rotation3::identity(),
        }
    }

    /// The pair from two colour images, gray as 8-bit BT.601 (the leaf-angle pipeline's
    /// input), rectified with `rig` unless `already_rectified`.
    pub fn from_rgb(
        left: &RgbU8,
        right: &RgbU8,
        rig: &StereoRig,
        already_rectified: bool,
    ) -> Result<Self> {
        let gray = |c: &RgbU8| phyllo_image::color::rgb_to_gray(c).to_f32();
        let (lg, rg) = (gray(left), gray(right));
        if already_rectified {
            Self::rectified(lg, rg, Some(left.clone()), Some(rig))
        } else {
            Self::rectify((&lg, &rg), Some((left, right)), rig)
        }
    }

    /// The pair from images as read (gray in f32 as stored, colour as 8-bit RGB), rectified
    /// with `rig` unless `already_rectified`; without a rig it must be `already_rectified`.
    pub fn from_images(
        left: &DynImage,
        right: &DynImage,
        rig: Option<&StereoRig>,
        already_rectified: bool,
    ) -> Result<Self> {
        let (lg, rg) = (left.to_gray_f32(), right.to_gray_f32());
        let left_rgb = files::rgb_u8_of(left);
        match (rig, already_rectified) {
            (None, false) => Err(Error::config(
                "rectified",
                "the pair is not marked rectified and no rig was given: give a rig to \
                 rectify it with, or mark the pair rectified",
            )),
            (None, true) => Self::rectified(lg, rg, Some(left_rgb), None),
            (Some(rig), true) => Self::rectified(lg, rg, Some(left_rgb), Some(rig)),
            (Some(rig), false) => {
                Self::rectify((&lg, &rg), Some((&left_rgb, &files::rgb_u8_of(right))), rig)
            }
        }
    }

    /// Image size (px).
    pub fn size(&self) -> (usize, usize) {
        self.left_gray.size()
    }

    /// A left-image pixel (before rectification) in the rectified left image; the pixel
    /// itself when phyllo did not rectify the pair.
    pub fn to_rectified_px(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        match &self.rectification {
            Some(r) => r.left_point(x, y),
            None => Some((x, y)),
        }
    }

    /// `f·b` of the rectified pair (px·mm): from the rectification phyllo applied, else from
    /// the triangulation constants.
    fn fb(&self) -> Option<(f64, f64)> {
        match (&self.rectification, &self.rectified) {
            (Some(r), _) => Some((r.rig.left.intrinsics.fx_px * r.baseline_mm, r.doffs_px)),
            (None, Some(r)) => Some((r.f_px * r.baseline_mm, r.doffs_px)),
            (None, None) => None,
        }
    }

    /// The disparities to search for `range` with `window`.
    pub fn span(&self, range: DisparityRange, window: Window) -> Result<DisparitySpan> {
        match range {
            DisparityRange::Span(s) => Ok(s),
            DisparityRange::Depth { near_mm, far_mm } => {
                let (fb, doffs) = self.fb().ok_or_else(|| {
                    Error::config(
                        "disparities",
                        "a depth range needs the rig: give a rig, or the range as MIN:MAX",
                    )
                })?;
                Ok(DisparitySpan::new(
                    ((fb / far_mm - doffs) * 0.85) as i32 - 8,
                    ((fb / near_mm - doffs) * 1.15) as i32 + 8,
                ))
            }
            DisparityRange::Auto => {
                coarse_span(self.left_gray.as_view(), self.right_gray.as_view(), window)
            }
        }
    }

    /// Matches the pair.
    pub fn match_with(&self, params: &MatchParams) -> Result<Disparity> {
        Ok(match_pair(&self.left_gray, &self.right_gray, params)?)
    }

    /// Depth (mm) of a disparity map, where the geometry is known.
    pub fn depth_map(&self, disparity: &GrayF32) -> Option<GrayF32> {
        self.rectified.map(|r| r.depth_map(disparity))
    }

    /// Point map (mm, rectified left camera frame) of a disparity map, where the geometry is
    /// known.
    pub fn point_map(&self, disparity: &GrayF32) -> Option<PointMap> {
        self.rectified.map(|r| r.point_map(disparity))
    }
}

/// The coarse search of [`DisparityRange::Auto`]: both images box-averaged 4 × 4 (2 × 2 below
/// 400 px width), matched with C2 (11 × 7, left-right check within 1 px, peak ratio ≥ 1.05)
/// over disparities −w/8 ..= w/2 of the small image; the 2nd to 98th percentile of the valid
/// disparities, scaled back, widened by 10 % of the span and two coarse pixels on each side,
/// and cut to what the full image allows.
pub fn coarse_span(
    left: ImageView<'_, f32>,
    right: ImageView<'_, f32>,
    window: Window,
) -> Result<DisparitySpan> {
    let (w, h) = (left.width(), left.height());
    if (right.width(), right.height()) != (w, h) {
        return Err(phyllo_stereo::StereoError::SizeMismatch {
            left: (w, h),
            right: (right.width(), right.height()),
        }
        .into());
    }
    let k = if w >= 400 { 4 } else { 2 };
    let shrink = |img: ImageView<'_, f32>| {
        let (cw, ch) = (w / k, h / k);
        GrayF32::from_fn(cw, ch, |x, y| {
            let mut s = 0.0f32;
            for dy in 0..k {
                for dx in 0..k {
                    s += img.row(k * y + dy)[k * x + dx];
                }
            }
            s / (k * k) as f32
        })
    };
    let (l, r) = (shrink(left), shrink(right));
    let cw = l.width() as i32;
    let params = MatchParams {
        window: Window::new(11, 7),
        disparities: DisparitySpan::new(-cw / 8, cw / 2 - 7),
        min_peak_ratio: Some(1.05),
        ..MatchParams::default()
    };
    let found = || {
        Error::config(
            "disparities",
            "auto: too few confident matches in the coarse search to find the disparity \
             range; give it as MIN:MAX (px) or as depth:NEAR:FAR (mm)",
        )
    };
    let d = match_pair(&l, &r, &params).map_err(|_| found())?;
    let mut v: Vec<f32> = d
        .disparity
        .as_slice()
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    if v.len() < 50.max(l.len() / 100) {
        return Err(found());
    }
    v.sort_by(f32::total_cmp);
    let at = |q: f64| f64::from(v[((v.len() - 1) as f64 * q).round() as usize]) * k as f64;
    let (lo, hi) = (at(0.02), at(0.98));
    let margin = 0.1 * (hi - lo) + 2.0 * k as f64;
    let reach = (w as i32 - 1 - window.half_width() as i32).max(1);
    let min_px = ((lo - margin).floor() as i32).max(-reach);
    let max_px = ((hi + margin).ceil() as i32).min(reach);
    if min_px >= max_px {
        return Err(found());
    }
    Ok(DisparitySpan::new(min_px, max_px))
}

/// The `phyllo disparity` / `phyllo reconstruct` workflow.
pub struct Stereo;

/// Its input: the pair, and a rig file where there is one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StereoInput {
    /// Left image.
    pub left: PathBuf,
    /// Right image.
    pub right: PathBuf,
    /// Rig file (phyllo TOML, OpenCV YAML/XML, Middlebury calib.txt).
    pub rig: Option<PathBuf>,
}

/// Its settings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StereoConfig {
    /// Matching.
    pub matching: MatchConfig,
    /// The pair is already rectified (a rig, if given, is then a rectified one, e.g.
    /// Middlebury's calib.txt). Default false: the pair is rectified with the rig.
    pub rectified: bool,
    /// Triangulate: a rig is required. Default false.
    pub triangulate: bool,
}

impl Settings for StereoConfig {
    const WHAT: &'static str = "stereo settings file";

    fn validate(&self) -> Result<()> {
        self.matching.validate("matching.")
    }
}

/// Where [`StereoRun`] writes (each file only when given).
#[derive(Clone, Debug, Default)]
pub struct StereoOutputs {
    /// Disparity map (PFM or TIFF, f32, NaN = invalid).
    pub disparity: Option<PathBuf>,
    /// The peak score per pixel (PFM).
    pub confidence: Option<PathBuf>,
    /// The peak ratio per pixel (PFM; 1 = ambiguous).
    pub peak_ratio: Option<PathBuf>,
    /// Colour-mapped disparity with a legend (PNG; unknown pixels black).
    pub preview: Option<PathBuf>,
    /// Point cloud (binary PLY: x y z in mm, colour, confidence).
    pub points: Option<PathBuf>,
    /// Depth map (Z in mm, PFM, NaN = unknown).
    pub depth: Option<PathBuf>,
}

/// What a stereo run produced.
#[derive(Clone, Debug)]
pub struct StereoRun {
    /// Disparity and confidence, in the (rectified) left image.
    pub result: Disparity,
    /// The rectified left image in colour (for point colours).
    pub left_rgb: RgbU8,
    /// Triangulation constants, where a rig was given.
    pub rectified: Option<Rectified>,
    /// See [`StereoPair::rectified_from_left`].
    pub rectified_from_left: Rotation3<f64>,
    /// The record of the run.
    pub record: StereoRecord,
}

/// Provenance and settings of a run.
#[derive(Clone, Debug, Serialize)]
pub struct StereoRecord {
    /// Left image and its SHA-256.
    pub left: (String, String),
    /// Right image and its SHA-256.
    pub right: (String, String),
    /// Rig file and its SHA-256.
    pub rig: Option<(String, String)>,
    /// Whether phyllo rectified the pair.
    pub rectified_here: bool,
    /// The matcher's parameters (the disparity range as searched).
    pub params: MatchParams,
    /// Image size (px).
    pub size_px: (usize, usize),
    /// Share of pixels with a valid disparity.
    pub valid_share: f64,
    /// Matching time (s).
    pub match_s: f64,
}

/// Reads a rig file that must hold two cameras of the images' size.
pub fn read_stereo_rig(path: &Path, size: (usize, usize)) -> Result<StereoRig> {
    let rig = match rigfile::read(path, Some((size.0 as u32, size.1 as u32)))? {
        Rig::Stereo(s) => s,
        Rig::Mono(_) => {
            return Err(phyllo_camera::CameraError::RigFile {
                path: path.to_path_buf(),
                reason: "it holds one camera; stereo needs a rig of two (for a stage set-up, \
                         rectify with the stage baseline first)"
                    .into(),
            }
            .into());
        }
    };
    if (rig.left.width_px as usize, rig.left.height_px as usize) != size {
        return Err(Error::SizeMismatch {
            a: format!("the cameras of {}", path.display()),
            a_size: (rig.left.width_px as usize, rig.left.height_px as usize),
            b: "the images".into(),
            b_size: size,
            rule: "a rig must describe the cameras that took the images",
        });
    }
    Ok(rig)
}

impl Workflow for Stereo {
    const NAME: &'static str = "stereo";
    type Input = StereoInput;
    type Config = StereoConfig;
    type Report = StereoRun;

    fn run(
        input: &StereoInput,
        config: &StereoConfig,
        progress: &dyn Progress,
    ) -> Result<StereoRun> {
        config.validate()?;
        if config.triangulate && input.rig.is_none() {
            return Err(Error::config(
                "rig",
                "triangulation needs a rig: the focal length and baseline",
            ));
        }
        progress.stage("read", 2);
        let l = files::read_image(&input.left)?;
        let r = files::read_image(&input.right)?;
        files::same_size(
            &input.left,
            l.size(),
            &input.right,
            r.size(),
            "a stereo pair must have one size",
        )?;
        let rig = input
            .rig
            .as_deref()
            .map(|p| read_stereo_rig(p, l.size()))
            .transpose()?;
        checkpoint(progress)?;
        progress.stage("match", 1);
        let pair = StereoPair::from_images(&l, &r, rig.as_ref(), config.rectified)?;
        let span = pair.span(config.matching.disparities, config.matching.window)?;
        let params = config.matching.params(span);
        let t = Instant::now();
        let result = pair.match_with(&params)?;
        let match_s = t.elapsed().as_secs_f64();
        progress.advance(1);
        let valid = result
            .disparity
            .as_slice()
            .iter()
            .filter(|v| v.is_finite())
            .count();
        let size_px = pair.size();
        let record = StereoRecord {
            left: hashed(&input.left)?,
            right: hashed(&input.right)?,
            rig: input.rig.as_deref().map(hashed).transpose()?,
            rectified_here: pair.rectification.is_some(),
            params,
            size_px,
            valid_share: valid as f64 / (size_px.0 * size_px.1).max(1) as f64,
            match_s,
        };
        Ok(StereoRun {
            result,
            left_rgb: pair
                .left_rgb
                .unwrap_or_else(|| RgbU8::new(size_px.0, size_px.1, [0; 3])),
            rectified: pair.rectified,
            rectified_from_left: pair.rectified_from_left,
            record,
        })
    }
}

impl StereoRun {
    /// Depth (mm) and point map, where the run had a rig.
    pub fn geometry(&self) -> Option<(GrayF32, PointMap)> {
        self.rectified.map(|r| {
            (
                r.depth_map(&self.result.disparity),
                r.point_map(&self.result.disparity),
            )
        })
    }

    /// The point cloud: finite points with their colour and peak score, the frame and
    /// provenance in the header comments.
    pub fn cloud(&self) -> Option<PointCloud> {
        let (_, points) = self.geometry()?;
        let mut cloud =
            PointCloud::from_point_map(&points, Some(&self.left_rgb), Some(&self.result.peak));
        cloud.comments = vec![
            "phyllo stereo point cloud; mm; frame: left (rectified) camera, x right, y down, z forward".into(),
            format!("left {} sha256 {}", self.record.left.0, self.record.left.1),
            format!("right {} sha256 {}", self.record.right.0, self.record.right.1),
            format!("params {}", json(&self.record.params)),
        ];
        Some(cloud)
    }

    fn points(&self) -> usize {
        self.rectified.map_or(0, |r| {
            self.result
                .disparity
                .as_slice()
                .iter()
                .filter(|&&d| r.depth_mm(d).is_finite())
                .count()
        })
    }
}

impl Report for StereoRun {
    type Outputs = StereoOutputs;

    fn write(&self, o: &StereoOutputs) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        if let Some(p) = &o.points {
            let cloud = self.cloud().ok_or_else(|| {
                Error::config("rig", "a point cloud needs a rig to triangulate with")
            })?;
            crate::error::create_parent(p)?;
            phyllo_geometry::ply::write(p, &cloud)?;
            written.push(p.clone());
        }
        if let Some(p) = &o.depth {
            let (depth, _) = self
                .geometry()
                .ok_or_else(|| Error::config("rig", "a depth map needs a rig"))?;
            files::write_map(p, &depth)?;
            written.push(p.clone());
        }
        for (path, map) in [
            (&o.disparity, &self.result.disparity),
            (&o.confidence, &self.result.peak),
            (&o.peak_ratio, &self.result.peak_ratio),
        ] {
            if let Some(p) = path {
                files::write_map(p, map)?;
                written.push(p.clone());
            }
        }
        if let Some(p) = &o.preview {
            let (rgb, r) = preview(&self.result.disparity, Colormap::Viridis, None);
            files::write_rgb(
                p,
                &with_legend(&rgb, Colormap::Viridis, r.unwrap_or((0.0, 1.0))),
            )?;
            written.push(p.clone());
        }
        Ok(written)
    }

    fn summary(&self, o: &StereoOutputs, written: &[PathBuf]) -> serde_json::Value {
        serde_json::json!({
            "record": json(&self.record),
            "outputs": display_paths(written),
            "points": o.points.as_ref().map(|_| self.points()),
        })
    }

    fn text(&self, o: &StereoOutputs, written: &[PathBuf]) -> String {
        let files = display_paths(written).join(", ");
        if o.points.is_some() {
            return format!("{} points; wrote {files}", self.points());
        }
        format!(
            "disparity of {}×{} px: {:.1} % valid, matched in {:.3} s; wrote {files}",
            self.record.size_px.0,
            self.record.size_px.1,
            100.0 * self.record.valid_share,
            self.record.match_s,
        )
    }
}
