//! Area-based block matching on a rectified pair: the seed's C2 criterion (Faugeras et al.
//! 1993; the seed's equation (1)), ZNCC and SAD, parabola sub-pixel refinement, and the
//! left-right consistency check from the same disparity space (Mühlmann et al. 2002).
//!
//! # How it is computed
//!
//! Rows are processed in bands, in parallel (rayon). Within a band one buffer holds, for
//! every column x and disparity d, the sum over the window's rows of `I_L(x, y)·I_R(x − d, y)`
//! (|I_L − I_R| for SAD). Moving down one row adds the entering row and subtracts the leaving
//! one; moving right along a row adds the entering column and subtracts the leaving one. So
//! the cost per pixel and disparity is a handful of operations whatever the window size, and
//! memory is O(W·D) per band, never the W·H·D volume. The loops run along the disparities,
//! contiguous in memory (the right row is stored reversed), so they vectorise; they are
//! compiled for AVX2+FMA and SSE4.2 besides the baseline and picked at run time.
//!
//! During the sweep of a row each pixel keeps its best disparity (left to right search), and
//! each right pixel `x − d` keeps its best left match (right to left search), so the
//! left-right check needs no second search.
//!
//! # Scores
//!
//! With window sums `S_LR = Σ I_L·I_R`, `S_L = Σ I_L`, `S_LL = Σ I_L²` (likewise for R) over
//! N pixels:
//! - C2 = S_LR / √(S_LL·S_RR): no mean subtraction, invariant to a gain per image;
//! - ZNCC = (S_LR − S_L·S_R/N) / √((S_LL − S_L²/N)(S_RR − S_R²/N)): also invariant to an offset;
//! - SAD = Σ |I_L − I_R| (minimised).
//!
//! Confidence: the peak score, and the *peak ratio* — for C2 and ZNCC (1 − second)/(1 − best),
//! for SAD second/best, where "second" is the best score at least 2 disparities from the
//! peak: 1 means ambiguous, larger is more distinct.

use phyllo_image::{GrayF32, Image, ImageView};
use rayon::prelude::*;

use crate::error::{Result, StereoError};

mod columns;
mod lanes;
mod params;
mod post;
mod sweep;

use columns::{ColumnSums, Factors, box_rows, reverse_into, score_factors, update_columns};
use lanes::Aligned;
pub use params::{Criterion, DisparitySpan, MatchParams, ParseValueError, Window};
use post::{PostParams, RowMaps, right_best, row_outputs};
use sweep::{Ring, RowDelta, RowOut, ScoreTerms, sweep_row};

/// The result of matching.
#[derive(Clone, Debug, PartialEq)]
pub struct Disparity {
    /// Disparity `d = x_left − x_right` (px), NaN where invalid (image border, failed checks).
    pub disparity: GrayF32,
    /// The peak score (C2 or ZNCC in [−1, 1]; −SAD), NaN where no disparity was searched.
    pub peak: GrayF32,
    /// The peak ratio (≥ 1; larger is more distinct), NaN where not defined.
    pub peak_ratio: GrayF32,
}

/// Per-row window statistics of one image: Σ I and Σ I² over the window around each pixel.
struct RowStats {
    sum: Vec<f32>,
    sum_sq: Vec<f32>,
}

/// Geometry of the padded, reversed right rows: `R(x − d)` for disparity index `di` is at
/// `pad + (w − 1 − x) + d_min + di` in the padded reversed row.
#[derive(Clone, Copy)]
pub(super) struct Layout {
    w: usize,
    nd: usize,
    n: usize,
    d_min: i32,
    pad: usize,
    /// `nd` rounded up to a multiple of 8: the row length of every per-disparity buffer.
    stride: usize,
}

impl Layout {
    /// Pixel xc's valid disparity indices `lo..=hi` (the right window
    /// [xc − d − n, xc − d + n] inside the image), or `None` if there are none.
    fn index_range(&self, xc: usize) -> Option<(usize, usize)> {
        let d_min = i64::from(self.d_min);
        let d_hi = (xc as i64 - self.n as i64).min(d_min + self.nd as i64 - 1);
        let d_lo = (xc as i64 - (self.w - 1 - self.n) as i64).max(d_min);
        (d_lo <= d_hi).then(|| ((d_lo - d_min) as usize, (d_hi - d_min) as usize))
    }

    fn base(&self, x: usize) -> usize {
        (self.pad as i64 + (self.w - 1 - x) as i64 + i64::from(self.d_min)) as usize
    }
}

/// The left pixels' peaks as the sweep records them, one array per quantity (so that the
/// AVX2 sweep stores eight pixels' at once), each [`Peaks::PAD`] longer than the row.
pub(super) struct Peaks {
    /// The best disparity index (−1: none).
    index: Vec<i32>,
    /// The best score (NaN: none).
    best: Vec<f32>,
    /// The scores one index below and above the peak (NaN at the ends of the valid range).
    left_nb: Vec<f32>,
    right_nb: Vec<f32>,
    /// The best score at least 2 indices from the peak (NaN: no peak).
    second: Vec<f32>,
    /// For the left-right check: the best score of its right pixel within the tolerance of
    /// its peak (−∞: no peak).
    lr: Vec<f32>,
}

impl Peaks {
    /// Floats past the row's end, so that eight pixels from any pixel of the row fit.
    const PAD: usize = 8;

    /// No peaks, for a row of `w` pixels.
    fn new(w: usize) -> Self {
        let len = w + Self::PAD;
        Self {
            index: vec![-1; len],
            best: vec![f32::NAN; len],
            left_nb: vec![f32::NAN; len],
            right_nb: vec![f32::NAN; len],
            second: vec![f32::NAN; len],
            lr: vec![f32::NEG_INFINITY; len],
        }
    }

    /// Every pixel back to no peak.
    fn reset(&mut self) {
        self.reset_outside(0, 0);
    }

    /// Every pixel outside `a..b` back to no peak.
    fn reset_outside(&mut self, a: usize, b: usize) {
        let len = self.len();
        for r in [0..a.min(len), b.min(len)..len] {
            self.index[r.clone()].fill(-1);
            for v in [
                &mut self.best,
                &mut self.left_nb,
                &mut self.right_nb,
                &mut self.second,
            ] {
                v[r.clone()].fill(f32::NAN);
            }
            self.lr[r].fill(f32::NEG_INFINITY);
        }
    }

    /// The pixels the arrays hold (the row and its padding).
    fn len(&self) -> usize {
        self.index.len()
    }
}

/// Zero-pads an image by `px` columns and `py` rows on every side.
pub(crate) fn zero_pad(img: &GrayF32, px: usize, py: usize) -> GrayF32 {
    let (w, h) = img.size();
    let mut out = GrayF32::new(w + 2 * px, h + 2 * py, 0.0);
    for y in 0..h {
        out.row_mut(y + py)[px..px + w].copy_from_slice(img.row(y));
    }
    out
}

/// Crops the padding of [`zero_pad`] off every map of a result.
pub(crate) fn crop(d: Disparity, px: usize, py: usize, w: usize, h: usize) -> Disparity {
    let cut = |m: &GrayF32| {
        let mut out = GrayF32::new(w, h, 0.0);
        for y in 0..h {
            out.row_mut(y).copy_from_slice(&m.row(y + py)[px..px + w]);
        }
        out
    };
    Disparity {
        disparity: cut(&d.disparity),
        peak: cut(&d.peak),
        peak_ratio: cut(&d.peak_ratio),
    }
}

/// Which implementation of the row sweep runs. Both give the same bits; a test compares them
/// on every machine that has AVX2.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Kernel {
    /// AVX2 and FMA where the CPU has them (checked once at run time), else portable.
    #[default]
    Auto,
    /// The portable sweep, whatever the CPU: the definition the AVX2 sweep follows.
    Portable,
}

/// Matches a rectified pair (gray, same size): `d = x_left − x_right`.
pub fn match_pair(left: &GrayF32, right: &GrayF32, params: &MatchParams) -> Result<Disparity> {
    match_pair_with(left, right, params, Kernel::Auto)
}

/// [`match_pair`] with a chosen [`Kernel`].
pub fn match_pair_with(
    left: &GrayF32,
    right: &GrayF32,
    params: &MatchParams,
    kernel: Kernel,
) -> Result<Disparity> {
    match_views(left.as_view(), right.as_view(), params, kernel, &|| false)
}

/// [`match_pair_with`] on borrowed images (a caller's buffer, read in place: the Python
/// package matches NumPy arrays without copying them), asking `cancelled` before each band
/// of rows: when it answers true, the match stops with [`StereoError::Cancelled`]. The maps
/// are those of [`match_pair_with`], bit for bit.
pub fn match_views(
    left: ImageView<'_, f32>,
    right: ImageView<'_, f32>,
    params: &MatchParams,
    kernel: Kernel,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<Disparity> {
    if params.truncate_border_windows && params.criterion == Criterion::C2 {
        // Zero rows above and below, read in place (not copied): every row's pixels are
        // matched, with the windows of the top and bottom m rows cut to the image.
        return match_interior(
            left,
            right,
            params,
            params.window.half_height(),
            kernel,
            cancelled,
        );
    }
    if params.criterion == Criterion::Zncc {
        // ZNCC ignores an offset per image; removing each image's mean first keeps the
        // window sums small, so that Σ L·R − Σ L·Σ R / N does not cancel in f32.
        let centre = |img: ImageView<'_, f32>| {
            let img = img.to_image();
            let mean =
                img.as_slice().iter().map(|&v| f64::from(v)).sum::<f64>() / img.len().max(1) as f64;
            img.map(|v| (f64::from(v) - mean) as f32)
        };
        let (l, r) = (centre(left), centre(right));
        return match_interior(l.as_view(), r.as_view(), params, 0, kernel, cancelled);
    }
    match_interior(left, right, params, 0, kernel, cancelled)
}

/// The rows of one band by default: about [`BAND_ROWS`], all bands of equal height (the last
/// no shorter than the others, so that none is left over to run alone), and at least 8m + 16
/// (each band re-reads 2m rows to start). It depends on the image alone, never on the number
/// of threads: a band starts its sums afresh, and where it starts changes the rounding of
/// images that are not integer-valued, so a thread-dependent split would make the result
/// depend on the machine.
fn default_band_rows(h: usize, m: usize) -> usize {
    let bands = h.div_ceil(BAND_ROWS).max(1);
    h.div_ceil(bands).max(8 * m + 16)
}

/// The target band height of [`default_band_rows`]: 8 bands for a 500-row image, enough for
/// the threads of a desktop machine.
const BAND_ROWS: usize = 64;

/// An image seen with `py` zero rows above and below it, without a copy.
#[derive(Clone, Copy)]
struct Padded<'a> {
    img: ImageView<'a, f32>,
    py: usize,
    /// A row of zeros, as wide as the image.
    zeros: &'a [f32],
}

impl<'a> Padded<'a> {
    fn height(&self) -> usize {
        self.img.height() + 2 * self.py
    }

    /// Row `yy` of the padded image.
    fn row(&self, yy: usize) -> &'a [f32] {
        match yy.checked_sub(self.py) {
            Some(y) if y < self.img.height() => self.img.row(y),
            _ => self.zeros,
        }
    }
}

/// [`match_pair`] on the pair with `py` zero rows above and below (read in place), for the
/// pixels whose window lies inside the padded images; the maps have the unpadded size.
fn match_interior(
    left: ImageView<'_, f32>,
    right: ImageView<'_, f32>,
    params: &MatchParams,
    py: usize,
    kernel: Kernel,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<Disparity> {
    let size = |v: &ImageView<'_, f32>| (v.width(), v.height());
    if size(&left) != size(&right) {
        return Err(StereoError::SizeMismatch {
            left: size(&left),
            right: size(&right),
        });
    }
    let (w, h) = size(&left);
    params.validate(w, h)?;
    for (what, img) in [("left", left), ("right", right)] {
        if (0..h)
            .into_par_iter()
            // A fold rather than `any`, so that it vectorises.
            .any(|y| !img.row(y).iter().fold(true, |ok, v| ok & v.is_finite()))
        {
            return Err(StereoError::NonFinite { image: what });
        }
    }
    let (n, m) = (params.window.half_width(), params.window.half_height());
    let (d_min, d_max) = (params.disparities.min_px, params.disparities.max_px);
    let nd = (d_max - d_min + 1) as usize;
    let pad = d_min.unsigned_abs().max(d_max.unsigned_abs()) as usize + n + 10;
    let lay = Layout {
        w,
        nd,
        n,
        d_min,
        pad,
        stride: nd.div_ceil(8) * 8,
    };
    // NaN where the bands write nothing (the border rows and columns).
    let mut disparity = GrayF32::new(w, h, f32::NAN);
    let mut peak = GrayF32::new(w, h, f32::NAN);
    let mut peak_ratio = GrayF32::new(w, h, f32::NAN);
    let band = if params.band_rows > 0 {
        params.band_rows
    } else {
        default_band_rows(h, m)
    };
    let zeros = vec![0.0f32; w];
    let (left, right) = (
        Padded {
            img: left,
            py,
            zeros: &zeros,
        },
        Padded {
            img: right,
            py,
            zeros: &zeros,
        },
    );
    disparity
        .as_mut_slice()
        .par_chunks_mut(band * w)
        .zip(peak.as_mut_slice().par_chunks_mut(band * w))
        .zip(peak_ratio.as_mut_slice().par_chunks_mut(band * w))
        .enumerate()
        .try_for_each(|(bidx, ((d_out, p_out), r_out))| {
            if cancelled() {
                return Err(StereoError::Cancelled);
            }
            // Rows y0..y1 of the padded images.
            let y0 = bidx * band + py;
            let y1 = (y0 + band).min(h + py);
            match_band(
                left, right, params, kernel, lay, m, y0, y1, d_out, p_out, r_out,
            );
            Ok(())
        })?;
    Ok(Disparity {
        disparity,
        peak,
        peak_ratio,
    })
}

#[allow(
    clippy::too_many_arguments,
    reason = "one band's inputs and output slices"
)]
fn match_band(
    left: Padded<'_>,
    right: Padded<'_>,
    params: &MatchParams,
    kernel: Kernel,
    lay: Layout,
    m: usize,
    y0: usize,
    y1: usize,
    d_out: &mut [f32],
    p_out: &mut [f32],
    r_out: &mut [f32],
) {
    let (w, h, n) = (lay.w, left.height(), lay.n);
    let first = y0.max(m);
    let last = y1.min(h - m); // exclusive
    if first >= last {
        return;
    }
    let sad = params.criterion == Criterion::Sad;
    let area = params.window.area() as f32;
    // The reversed, zero-padded right rows entering and leaving the window, and the right
    // score factors likewise, in buffers kept for the band (their padding stays zero).
    let buf = || vec![0.0f32; w + 2 * lay.pad];
    let (mut r_new, mut r_old, mut s_right_rev, mut i_right_rev) = (buf(), buf(), buf(), buf());
    let mut col = Aligned::new(w * lay.stride, 0.0);
    for yy in first - m..=first + m {
        reverse_into(right.row(yy), lay.pad, &mut r_new);
        update_columns(col.as_mut_slice(), lay, left.row(yy), &r_new, 1.0, sad);
    }
    let mut s = Aligned::new(lay.stride, 0.0);
    let t = params.lr_tolerance_px.map_or(0, |v| v.floor() as usize);
    let mut ring = Aligned::new(Ring::new(lay.stride, t).len(), 0.0);
    let mut peaks = Peaks::new(w);
    let mut back = vec![0.0f32; w];
    let post = PostParams {
        d_min: lay.d_min,
        sad,
        lr_check: params.lr_tolerance_px.is_some(),
        min_texture: params.min_texture.unwrap_or(f32::NEG_INFINITY),
        area: params.window.area() as f32,
        min_peak_ratio: params.min_peak_ratio,
        subpixel: params.subpixel,
    };
    let mut rb = vec![f32::NEG_INFINITY; w + 2 * lay.pad + lay.stride];
    let (mut a_left, mut b_left) = (vec![0.0f32; w], vec![0.0f32; w]);
    let (mut s_right, mut i_right) = (vec![0.0f32; w], vec![0.0f32; w]);
    let mut cols = ColumnSums::new(left, right, first, m);
    let empty = || RowStats {
        sum: vec![0.0; w],
        sum_sq: vec![0.0; w],
    };
    let (mut ls, mut rs) = (empty(), empty());
    for y in first..last {
        if y > first {
            reverse_into(right.row(y + m), lay.pad, &mut r_new);
            reverse_into(right.row(y - m - 1), lay.pad, &mut r_old);
        }
        let delta = (y > first).then(|| RowDelta {
            l_new: left.row(y + m),
            r_new: &r_new,
            l_old: left.row(y - m - 1),
            r_old: &r_old,
        });
        if y > first {
            cols.advance(left, right, y, m);
        }
        box_rows(&cols.c, n, &mut ls, &mut rs);
        let factors = Factors {
            a_left: &mut a_left,
            b_left: &mut b_left,
            s_right: &mut s_right,
            i_right: &mut i_right,
        };
        score_factors(params.criterion, area, &ls, &rs, factors);
        let terms = ScoreTerms {
            a_left: &a_left,
            b_left: &b_left,
            s_right_rev: {
                reverse_into(&s_right, lay.pad, &mut s_right_rev);
                &s_right_rev
            },
            i_right_rev: {
                reverse_into(&i_right, lay.pad, &mut i_right_rev);
                &i_right_rev
            },
            centred: params.criterion == Criterion::Zncc,
            sad,
        };
        let mut out = RowOut {
            peaks: &mut peaks,
            rb: &mut rb,
        };
        sweep_row(
            col.as_mut_slice(),
            delta.as_ref(),
            lay,
            &terms,
            s.as_mut_slice(),
            ring.as_mut_slice(),
            t,
            &mut out,
            kernel,
        );
        let row = (y - y0) * w;
        right_best(&peaks.index, &rb, lay, &mut back);
        let rows = RowMaps {
            disparity: &mut d_out[row..row + w],
            peak: &mut p_out[row..row + w],
            peak_ratio: &mut r_out[row..row + w],
        };
        row_outputs(&peaks, &back, &ls, &post, n, rows);
    }
}

/// Converts any gray image to f32 for matching.
pub fn to_f32<T: phyllo_image::Pixel + Into<f32>>(img: &Image<T>) -> GrayF32 {
    img.map(Into::into)
}
