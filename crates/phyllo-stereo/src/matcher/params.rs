//! The matcher's parameters: criterion, window, disparity range, checks; their defaults are
//! Biskup (2009)'s canopy settings. [`Window`] and [`DisparitySpan`] are the one spelling of
//! those two values everywhere in phyllo: `"17x7"` and `"0:159"` as text (command lines,
//! settings files), `[17, 7]` and `[0, 159]` accepted too.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Result, StereoError};

/// A value given as text that does not parse: what it should be, the text, and why not.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("'{text}' is not a {what}: {reason}")]
pub struct ParseValueError {
    /// What the text should be ("window WxH").
    pub what: &'static str,
    /// The text.
    pub text: String,
    /// Why not.
    pub reason: String,
}

fn parse_error(what: &'static str, text: &str, reason: impl Into<String>) -> ParseValueError {
    ParseValueError {
        what,
        text: text.to_string(),
        reason: reason.into(),
    }
}

/// A correlation window of `width_px × height_px` pixels, both odd (2n + 1 by 2m + 1). Text
/// form `17x7`; in settings files also `[17, 7]`.
///
/// ```
/// use phyllo_stereo::matcher::Window;
///
/// let w: Window = "35x15".parse().unwrap();
/// assert_eq!((w.width_px, w.height_px), (35, 15));
/// assert_eq!(w.to_string(), "35x15");
/// assert!("16x7".parse::<Window>().is_err()); // even
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "PairOrText<usize>", into = "String")]
pub struct Window {
    /// Width (px, odd).
    pub width_px: usize,
    /// Height (px, odd).
    pub height_px: usize,
}

impl Window {
    /// The window `width_px × height_px` (not checked; [`MatchParams::validate`] checks).
    pub const fn new(width_px: usize, height_px: usize) -> Self {
        Self {
            width_px,
            height_px,
        }
    }

    /// Biskup (2009)'s canopy window, 17 × 7 (§5.1).
    pub const CANOPY: Self = Self::new(17, 7);

    /// n of a width 2n + 1.
    pub const fn half_width(&self) -> usize {
        self.width_px / 2
    }

    /// m of a height 2m + 1.
    pub const fn half_height(&self) -> usize {
        self.height_px / 2
    }

    /// Pixels in the window.
    pub const fn area(&self) -> usize {
        self.width_px * self.height_px
    }

    /// Whether both sides are odd, as the matcher needs.
    pub const fn is_odd(&self) -> bool {
        self.width_px % 2 == 1 && self.height_px % 2 == 1
    }

    fn checked(self, text: &str) -> Result<Self, ParseValueError> {
        if !self.is_odd() {
            return Err(parse_error(
                "window WxH",
                text,
                "both sides must be odd (2n + 1), e.g. 17x7",
            ));
        }
        Ok(self)
    }
}

impl FromStr for Window {
    type Err = ParseValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |r: &str| parse_error("window WxH", s, r);
        let lower = s.trim().to_ascii_lowercase().replace('×', "x");
        let (a, b) = lower
            .split_once('x')
            .ok_or_else(|| bad("expected WxH in pixels, e.g. 17x7"))?;
        let side = |t: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| bad("expected WxH in pixels, e.g. 17x7"))
        };
        Self::new(side(a)?, side(b)?).checked(s)
    }
}

impl fmt::Display for Window {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.width_px, self.height_px)
    }
}

impl From<Window> for String {
    fn from(w: Window) -> Self {
        w.to_string()
    }
}

/// The disparities searched, `min_px..=max_px` (px, `d = x_left − x_right`; may be
/// negative). Text form `MIN:MAX`; in settings files also `[MIN, MAX]`.
///
/// ```
/// use phyllo_stereo::matcher::DisparitySpan;
///
/// let d: DisparitySpan = "-8:55".parse().unwrap();
/// assert_eq!((d.min_px, d.max_px, d.count()), (-8, 55, 64));
/// assert!("9:3".parse::<DisparitySpan>().is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "PairOrText<i32>", into = "String")]
pub struct DisparitySpan {
    /// Smallest disparity searched (px).
    pub min_px: i32,
    /// Largest disparity searched (px).
    pub max_px: i32,
}

impl DisparitySpan {
    /// `min_px..=max_px` (not checked; [`MatchParams::validate`] checks).
    pub const fn new(min_px: i32, max_px: i32) -> Self {
        Self { min_px, max_px }
    }

    /// The number of disparities searched (0 for an empty span).
    pub fn count(&self) -> usize {
        usize::try_from(i64::from(self.max_px) - i64::from(self.min_px) + 1).unwrap_or(0)
    }

    fn checked(self, text: &str) -> Result<Self, ParseValueError> {
        if self.min_px > self.max_px {
            return Err(parse_error(
                "disparity range MIN:MAX",
                text,
                "the minimum exceeds the maximum",
            ));
        }
        Ok(self)
    }
}

impl FromStr for DisparitySpan {
    type Err = ParseValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            parse_error(
                "disparity range MIN:MAX",
                s,
                "expected MIN:MAX in pixels, e.g. 0:159",
            )
        };
        let (a, b) = s.trim().split_once(':').ok_or_else(bad)?;
        let end = |t: &str| t.trim().parse::<i32>().map_err(|_| bad());
        Self::new(end(a)?, end(b)?).checked(s)
    }
}

impl fmt::Display for DisparitySpan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.min_px, self.max_px)
    }
}

impl From<DisparitySpan> for String {
    fn from(d: DisparitySpan) -> Self {
        d.to_string()
    }
}

/// What a settings file may hold for a [`Window`] or a [`DisparitySpan`]: the text form or a
/// two-element array.
#[derive(Deserialize)]
#[serde(untagged)]
enum PairOrText<T> {
    Text(String),
    Pair([T; 2]),
}

impl TryFrom<PairOrText<usize>> for Window {
    type Error = ParseValueError;

    fn try_from(v: PairOrText<usize>) -> Result<Self, Self::Error> {
        match v {
            PairOrText::Text(t) => t.parse(),
            PairOrText::Pair([w, h]) => Self::new(w, h).checked(&format!("[{w}, {h}]")),
        }
    }
}

impl TryFrom<PairOrText<i32>> for DisparitySpan {
    type Error = ParseValueError;

    fn try_from(v: PairOrText<i32>) -> Result<Self, Self::Error> {
        match v {
            PairOrText::Text(t) => t.parse(),
            PairOrText::Pair([a, b]) => Self::new(a, b).checked(&format!("[{a}, {b}]")),
        }
    }
}

/// The matching criterion. Text form `c2`, `zncc`, `sad`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// Normalised cross-correlation without mean subtraction (Faugeras et al. 1993), the
    /// seed's choice.
    C2,
    /// Zero-mean normalised cross-correlation.
    Zncc,
    /// Sum of absolute differences.
    Sad,
}

impl Criterion {
    /// Parses `c2`, `zncc` or `sad`.
    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "c2" => Some(Self::C2),
            "zncc" => Some(Self::Zncc),
            "sad" => Some(Self::Sad),
            _ => None,
        }
    }

    /// `c2`, `zncc` or `sad`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::C2 => "c2",
            Self::Zncc => "zncc",
            Self::Sad => "sad",
        }
    }
}

impl FromStr for Criterion {
    type Err = ParseValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s.trim()).ok_or_else(|| parse_error("criterion", s, "expected c2, zncc or sad"))
    }
}

impl fmt::Display for Criterion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Matching parameters. Defaults are the seed's canopy settings: C2, a 17 × 7 window,
/// parabola sub-pixel refinement, left-right check with 1 px tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchParams {
    /// The window (odd sides, px). Default 17 × 7 (Biskup 2009, §5.1).
    pub window: Window,
    /// The disparities searched (px; may be negative). Default 0:63.
    pub disparities: DisparitySpan,
    /// The criterion.
    pub criterion: Criterion,
    /// Left-right check: reject pixels whose left-to-right and right-to-left disparities
    /// differ by more than this (px). `None` switches the check off.
    pub lr_tolerance_px: Option<f32>,
    /// Reject pixels whose peak ratio is below this (see the module docs). `None`: off.
    pub min_peak_ratio: Option<f32>,
    /// Reject pixels whose left window has a standard deviation below this (gray levels).
    /// `None`: off.
    pub min_texture: Option<f32>,
    /// Refine the disparity by a three-point parabola through the peak.
    pub subpixel: bool,
    /// Rows per parallel band (0: chosen from the image height).
    pub band_rows: usize,
    /// Match the pixels of the top and bottom `m` rows too, with the window cut to the rows
    /// inside the image. Both windows lose the same rows, so (by zero padding) this is exactly
    /// C2 over the part of the window inside the image. Columns are not cut: at the left and
    /// right borders the two windows would lose different pixels, which biases the peak.
    /// Only for C2 (a cut window changes ZNCC's and SAD's meaning); default on.
    pub truncate_border_windows: bool,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            window: Window::CANOPY,
            disparities: DisparitySpan::new(0, 63),
            criterion: Criterion::C2,
            lr_tolerance_px: Some(1.0),
            min_peak_ratio: None,
            min_texture: None,
            subpixel: true,
            band_rows: 0,
            truncate_border_windows: true,
        }
    }
}

fn invalid(name: &str, value: f64, reason: &'static str) -> StereoError {
    StereoError::InvalidParameter {
        name: name.into(),
        value,
        reason,
    }
}

impl MatchParams {
    /// Checks the parameters against an image size.
    pub fn validate(&self, width: usize, height: usize) -> Result<()> {
        for (name, v) in [
            ("window width", self.window.width_px),
            ("window height", self.window.height_px),
        ] {
            if v % 2 == 0 || v == 0 {
                return Err(invalid(name, v as f64, "must be odd (2n + 1)"));
            }
        }
        if self.window.width_px > width || self.window.height_px > height {
            return Err(StereoError::WindowTooLarge {
                window: (self.window.width_px, self.window.height_px),
                image: (width, height),
            });
        }
        let (min_d, max_d) = (self.disparities.min_px, self.disparities.max_px);
        if min_d > max_d {
            return Err(invalid(
                "disparity range",
                f64::from(min_d),
                "the minimum must not exceed the maximum",
            ));
        }
        let span = i64::from(max_d) - i64::from(min_d) + 1;
        let widest = i64::from(min_d.unsigned_abs().max(max_d.unsigned_abs()));
        if widest + self.window.half_width() as i64 >= width as i64 || span > width as i64 {
            return Err(StereoError::RangeTooWide {
                min: min_d,
                max: max_d,
                width,
            });
        }
        for (name, v) in [
            ("lr tolerance", self.lr_tolerance_px),
            ("min peak ratio", self.min_peak_ratio),
            ("min texture", self.min_texture),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(invalid(name, f64::from(v), "must be a finite number ≥ 0"));
            }
        }
        Ok(())
    }
}
