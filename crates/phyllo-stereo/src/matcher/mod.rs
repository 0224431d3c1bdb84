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

use multiversion::multiversion;
use phyllo_image::{GrayF32, Image};
use rayon::prelude::*;

use crate::error::{Result, StereoError};

#[cfg(target_arch = "x86_64")]
mod avx2;
mod lanes;

use lanes::Aligned;

/// The matching criterion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
}

/// Matching parameters. Defaults are the seed's canopy settings: C2, a 17 × 7 window,
/// parabola sub-pixel refinement, left-right check with 1 px tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchParams {
    /// Window width (odd, px): 2n + 1.
    pub window_width: usize,
    /// Window height (odd, px): 2m + 1.
    pub window_height: usize,
    /// Smallest disparity searched (px; may be negative).
    pub min_disparity: i32,
    /// Largest disparity searched (px).
    pub max_disparity: i32,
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
            window_width: 17,
            window_height: 7,
            min_disparity: 0,
            max_disparity: 63,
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
            ("window width", self.window_width),
            ("window height", self.window_height),
        ] {
            if v % 2 == 0 || v == 0 {
                return Err(invalid(name, v as f64, "must be odd (2n + 1)"));
            }
        }
        if self.window_width > width || self.window_height > height {
            return Err(StereoError::WindowTooLarge {
                window: (self.window_width, self.window_height),
                image: (width, height),
            });
        }
        if self.min_disparity > self.max_disparity {
            return Err(invalid(
                "disparity range",
                f64::from(self.min_disparity),
                "the minimum must not exceed the maximum",
            ));
        }
        let span = i64::from(self.max_disparity) - i64::from(self.min_disparity) + 1;
        let widest = i64::from(
            self.min_disparity
                .unsigned_abs()
                .max(self.max_disparity.unsigned_abs()),
        );
        if widest + self.window_width as i64 / 2 >= width as i64 || span > width as i64 {
            return Err(StereoError::RangeTooWide {
                min: self.min_disparity,
                max: self.max_disparity,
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

/// Per-row window statistics of one image: Σ I and Σ I² over the window around each pixel.
struct RowStats {
    sum: Vec<f32>,
    sum_sq: Vec<f32>,
}

/// Box sums along a row of per-column sums of both images (`[Σ L, Σ L², Σ R, Σ R²]` per
/// column): `Σ_{|k| ≤ n} col[x + k]` for `x ∈ [n, w − n)`, 0 elsewhere, into the left and
/// right row statistics. In f64 so that long rows do not drift; the four sums run side by
/// side in one vector.
#[multiversion(targets("x86_64+avx2+fma"))]
fn box_rows(col: &[[f64; 4]], n: usize, left: &mut RowStats, right: &mut RowStats) {
    let w = col.len();
    for v in [
        &mut left.sum,
        &mut left.sum_sq,
        &mut right.sum,
        &mut right.sum_sq,
    ] {
        v.fill(0.0);
    }
    if w < 2 * n + 1 {
        return;
    }
    let (ls, lq) = (&mut left.sum[..w], &mut left.sum_sq[..w]);
    let (rs, rq) = (&mut right.sum[..w], &mut right.sum_sq[..w]);
    let mut s = [0.0f64; 4];
    for c in &col[..2 * n + 1] {
        for k in 0..4 {
            s[k] += c[k];
        }
    }
    let mut put = |x: usize, s: &[f64; 4]| {
        ls[x] = s[0] as f32;
        lq[x] = s[1] as f32;
        rs[x] = s[2] as f32;
        rq[x] = s[3] as f32;
    };
    put(n, &s);
    for x in n + 1..w - n {
        let (a, b) = (col[x + n], col[x - n - 1]);
        for k in 0..4 {
            s[k] += a[k] - b[k];
        }
        put(x, &s);
    }
}

/// The per-pixel score factors of a row, see [`ScoreTerms`] (the right ones not yet
/// reversed).
struct Factors<'a> {
    a_left: &'a mut [f32],
    b_left: &'a mut [f32],
    s_right: &'a mut [f32],
    i_right: &'a mut [f32],
}

/// The score factors `(S − a_L·s_R)·b_L·i_R` of a row for the criterion, from the window
/// statistics of both images.
#[multiversion(targets("x86_64+avx2+fma"))]
fn score_factors(criterion: Criterion, area: f32, ls: &RowStats, rs: &RowStats, f: Factors<'_>) {
    // 1/√v, or 0 for a flat window; written without a branch so that it vectorises.
    let inv_sqrt = |v: f32| {
        let r = 1.0 / v.sqrt();
        if v > 1e-6 * area { r } else { 0.0 }
    };
    let centred_sq = |sum: f32, sq: f32| sq - sum * sum / area;
    let Factors {
        a_left,
        b_left,
        s_right,
        i_right,
    } = f;
    match criterion {
        Criterion::C2 => {
            a_left.fill(0.0);
            s_right.fill(0.0);
            for (b, &sq) in b_left.iter_mut().zip(&ls.sum_sq) {
                *b = inv_sqrt(sq);
            }
            for (i, &sq) in i_right.iter_mut().zip(&rs.sum_sq) {
                *i = inv_sqrt(sq);
            }
        }
        Criterion::Zncc => {
            for (((a, b), &sum), &sq) in a_left
                .iter_mut()
                .zip(b_left.iter_mut())
                .zip(&ls.sum)
                .zip(&ls.sum_sq)
            {
                *a = sum / area;
                *b = inv_sqrt(centred_sq(sum, sq));
            }
            for (((s, i), &sum), &sq) in s_right
                .iter_mut()
                .zip(i_right.iter_mut())
                .zip(&rs.sum)
                .zip(&rs.sum_sq)
            {
                *s = sum;
                *i = inv_sqrt(centred_sq(sum, sq));
            }
        }
        Criterion::Sad => {
            a_left.fill(0.0);
            b_left.fill(-1.0);
            s_right.fill(0.0);
            i_right.fill(1.0);
        }
    }
}

/// Per-column sums `[Σ L, Σ L², Σ R, Σ R²]` over the 2m + 1 rows of a window, moved down one
/// row at a time (the entering rows added, the leaving ones subtracted; exact in f64 for 8-
/// and 16-bit images).
struct ColumnSums {
    c: Vec<[f64; 4]>,
}

/// `sign · [l, l², r, r²]`.
#[inline(always)]
fn row_terms(l: f32, r: f32, sign: f64) -> [f64; 4] {
    let (l, r) = (f64::from(l), f64::from(r));
    // Written out: `array::map` here is not inlined into the loops (a fifth of a match).
    [sign * l * 1.0, sign * l * l, sign * r * 1.0, sign * r * r]
}

/// `c += sign · [l, l², r, r²]` per column.
#[multiversion(targets("x86_64+avx2+fma"))]
fn add_rows(c: &mut [[f64; 4]], l: &[f32], r: &[f32], sign: f64) {
    for ((c, &l), &r) in c.iter_mut().zip(l).zip(r) {
        let t = row_terms(l, r, sign);
        for k in 0..4 {
            c[k] += t[k];
        }
    }
}

/// [`add_rows`] of the entering rows, then of the leaving ones (`[l_new, r_new, l_old,
/// r_old]`), in one pass: the same operations in the same order.
#[multiversion(targets("x86_64+avx2+fma"))]
fn move_rows(c: &mut [[f64; 4]], rows: [&[f32]; 4]) {
    let [l_new, r_new, l_old, r_old] = rows;
    for ((((c, &ln), &rn), &lo), &ro) in c.iter_mut().zip(l_new).zip(r_new).zip(l_old).zip(r_old) {
        let (tn, to) = (row_terms(ln, rn, 1.0), row_terms(lo, ro, -1.0));
        for k in 0..4 {
            c[k] = c[k] + tn[k] + to[k];
        }
    }
}

impl ColumnSums {
    /// The sums over rows `y − m ..= y + m`.
    fn new(left: Padded<'_>, right: Padded<'_>, y: usize, m: usize) -> Self {
        let mut c = Self {
            c: vec![[0.0; 4]; left.zeros.len()],
        };
        for yy in y - m..=y + m {
            add_rows(&mut c.c, left.row(yy), right.row(yy), 1.0);
        }
        c
    }

    /// Moves the window from rows `y − 1 − m ..= y − 1 + m` to `y − m ..= y + m`.
    fn advance(&mut self, left: Padded<'_>, right: Padded<'_>, y: usize, m: usize) {
        let (l_new, r_new) = (left.row(y + m), right.row(y + m));
        let (l_old, r_old) = (left.row(y - m - 1), right.row(y - m - 1));
        move_rows(&mut self.c, [l_new, r_new, l_old, r_old]);
    }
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

/// `row` reversed into `out`, `pad` floats in: `out` is `row.len() + 2·pad` long, and its
/// padding zero (the reversed, zero-padded right row that [`Layout`] describes).
#[multiversion(targets("x86_64+avx2+fma"))]
fn reverse_into(row: &[f32], pad: usize, out: &mut [f32]) {
    for (o, &v) in out[pad..pad + row.len()].iter_mut().zip(row.iter().rev()) {
        *o = v;
    }
}

/// `col[x·D + di] += sign · p(l[x], r(x − d))` for every x and disparity.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
fn update_columns(col: &mut [f32], lay: Layout, l: &[f32], r_rev: &[f32], sign: f32, sad: bool) {
    for (x, (cx, &lv)) in col.chunks_exact_mut(lay.stride).zip(l).enumerate() {
        let b = lay.base(x);
        let rr = &r_rev[b..b + lay.stride];
        if sad {
            for (c, &rv) in cx.iter_mut().zip(rr) {
                *c += sign * (lv - rv).abs();
            }
        } else {
            let k = sign * lv;
            for (c, &rv) in cx.iter_mut().zip(rr) {
                *c += k * rv;
            }
        }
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

/// The per-row outputs of the sweep.
pub(super) struct RowOut<'a> {
    /// Per left pixel x.
    peaks: &'a mut Peaks,
    /// Right-to-left search: per reversed right index `w − 1 − xr`, the best score.
    rb: &'a mut [f32],
}

/// The rows entering and leaving the window when it moves down one row.
pub(super) struct RowDelta<'a> {
    l_new: &'a [f32],
    r_new: &'a [f32],
    l_old: &'a [f32],
    r_old: &'a [f32],
}

/// Per-pixel factors of the score `(S − a_L·s_R) · b_L · i_R`.
pub(super) struct ScoreTerms<'a> {
    a_left: &'a [f32],
    b_left: &'a [f32],
    s_right_rev: &'a [f32],
    i_right_rev: &'a [f32],
    /// ZNCC: the score subtracts the means.
    centred: bool,
    /// SAD (the column sums of the zero padding are not zero, see [`zero_blocks_from`]).
    sad: bool,
}

/// Sweeps one row: moves every column's window down one row (when `delta` is given), runs
/// the horizontal window sums, scores, the right-to-left maxima, the left peak with its
/// neighbours and second best, and for the left-right check the best score among the right
/// pixel's candidates within `t` disparities of the left peak.
///
/// Per pixel there is one pass over the disparities, eight at a time ([`pixel_pass`]): the
/// column and window sums, the score, the right maxima and the left peak, all in one loop.
/// `ring` holds the score rows of the last few pixels (see [`Ring`]), so the left-right check
/// needs no per-disparity index tracking.
#[allow(clippy::too_many_arguments, reason = "one row's buffers")]
fn sweep_row(
    col: &mut [f32],
    delta: Option<&RowDelta<'_>>,
    lay: Layout,
    terms: &ScoreTerms<'_>,
    s: &mut [f32],
    ring: &mut [f32],
    t: usize,
    out: &mut RowOut<'_>,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2::sweep_row(col, delta, lay, terms, s, ring, t, out) {
        return;
    }
    sweep_row_portable(col, delta, lay, terms, s, ring, t, out);
}

/// [`sweep_row`] with the portable pass, for any CPU: the definition that the AVX2 sweep
/// (`avx2::sweep_avx2`) follows step for step.
#[allow(clippy::too_many_arguments, reason = "one row's buffers")]
fn sweep_row_portable(
    col: &mut [f32],
    delta: Option<&RowDelta<'_>>,
    lay: Layout,
    terms: &ScoreTerms<'_>,
    s: &mut [f32],
    ring: &mut [f32],
    t: usize,
    out: &mut RowOut<'_>,
) {
    let (w, n) = (lay.w, lay.n);
    let geo = Ring::new(lay.stride, t);
    // A pixel's peak is found one pixel later, when its pass has long finished, so that the
    // next pass need not wait for it; its left-right check `lag` pixels later, when the
    // scores of its right neighbours are all known and its own peak was recorded an
    // iteration before (so that the check does not wait for that either).
    let lag = t + 2;
    let stride = lay.stride;
    let sad = terms.sad;
    s.fill(0.0);
    ring.fill(f32::NEG_INFINITY);
    out.rb.fill(f32::NEG_INFINITY);
    out.peaks.reset();
    let zeros = vec![0.0f32; stride];
    let mut last_xc = None;
    // The last pixel passed, waiting for its peak.
    let mut pending: Option<Pending> = None;
    for x in 0..w {
        // Column x's window moves down one row (the entering row added, the leaving one
        // dropped); column x − 2n − 1 leaves the horizontal window.
        let rbase = lay.base(x);
        let (ln, lo_v, rn, ro) = match delta {
            Some(dl) => (
                dl.l_new[x],
                dl.l_old[x],
                &dl.r_new[rbase..rbase + stride],
                &dl.r_old[rbase..rbase + stride],
            ),
            None => (0.0, 0.0, &zeros[..], &zeros[..]),
        };
        let (head, tail) = col.split_at_mut(x * stride);
        let cx = &mut tail[..stride];
        let leave: &[f32] = if x > 2 * n {
            &head[(x - 2 * n - 1) * stride..(x - 2 * n) * stride]
        } else {
            &zeros
        };
        if x < 2 * n {
            move_columns(cx, s, leave, rn, ro, ln, lo_v, sad);
            continue;
        }
        let xc = x - n;
        last_xc = Some(xc);
        let at = geo.row_start(xc);
        let row = &mut ring[at..at + stride];
        let passed = if let Some((lo, hi)) = lay.index_range(xc) {
            let b = lay.base(xc);
            let st = Streams {
                leave,
                rn,
                ro,
                sr: &terms.s_right_rev[b..b + stride],
                ir: &terms.i_right_rev[b..b + stride],
            };
            let sc = PixelScore {
                ln,
                lo: lo_v,
                a_l: terms.a_left[xc],
                b_l: terms.b_left[xc],
                lo_i: lo,
                hi_i: hi,
                skip_from: zero_blocks_from(x, lay.d_min, stride / 8, terms.sad),
            };
            let rbs = &mut out.rb[b..b + stride];
            let lanes = match (delta.is_some(), sad, terms.centred) {
                (false, _, true) => pixel_pass::<false, false, true>(cx, s, row, rbs, &st, &sc),
                (false, _, false) => pixel_pass::<false, false, false>(cx, s, row, rbs, &st, &sc),
                (true, true, _) => pixel_pass::<true, true, false>(cx, s, row, rbs, &st, &sc),
                (true, false, true) => pixel_pass::<true, false, true>(cx, s, row, rbs, &st, &sc),
                (true, false, false) => pixel_pass::<true, false, false>(cx, s, row, rbs, &st, &sc),
            };
            Some(Pending {
                xc,
                at,
                lanes,
                lo,
                hi,
            })
        } else {
            row.fill(f32::NEG_INFINITY);
            move_columns(cx, s, leave, rn, ro, ln, lo_v, sad);
            None
        };
        if let Some(p) = pending.take() {
            finish_pixel(ring, stride, p, out);
        }
        pending = passed;
        if xc >= lag {
            lr_candidates(ring, geo, t, xc - lag, xc, out);
        }
    }
    if let Some(p) = pending.take() {
        finish_pixel(ring, stride, p, out);
    }
    // The last pixels' checks: their right neighbours beyond the last pixel were never scored.
    if let Some(last) = last_xc {
        for x0 in (last + 1).saturating_sub(lag)..=last {
            lr_candidates(ring, geo, t, x0, last, out);
        }
    }
}

/// Where the sweep keeps the score rows of the last pixels for a left-right tolerance of `t`
/// disparities: at least those of the 2t + 1 candidates of the pixel being checked, `t + 2`
/// pixels back, and of the two pixels after them (the one whose peak is being found and the
/// one being scored). The AVX2 sweep, which finds peaks and checks eight pixels at a time,
/// needs more: see [`Ring::new`]. Pixel x's row is in slot `x mod slots`, `slots` a power of
/// two. Rows start on a cache line and are at least `t` floats apart, with `t` floats before
/// the first: the floats between rows stay −∞, so that a candidate up to `t` disparities
/// outside the row reads −∞ and needs no test.
#[derive(Clone, Copy)]
struct Ring {
    slots: usize,
    /// Floats from one row's start to the next.
    pitch: usize,
    /// The first row's start.
    lead: usize,
}

impl Ring {
    /// The ring for rows of `stride` floats and tolerance `t`. The AVX2 sweep checks pixels
    /// in groups of eight, as soon as the eight's candidates are all scored and their peaks
    /// found. A pixel at a time, that is at most `lag = 8·⌈(7 + max(t, 1))/8⌉` pixels behind
    /// the pixel just scored, and the group's candidates reach `t` further back: `lag + t + 1`
    /// rows. Eight pixels at a time ([`avx2`]'s `pass8`), seven more pixels are scored before
    /// the check, so it keeps `lag + t + 8` rows (32 for 2 ≤ t ≤ 8); for t ≤ 1 `pass8` splits
    /// the check around its passes instead, and 16 rows do. More than the portable sweep's
    /// 2t + 3 either way.
    fn new(stride: usize, t: usize) -> Self {
        let guard = t.max(1);
        let lag = (7 + t.max(1)).next_multiple_of(8);
        let rows = if t <= 1 { lag + t + 1 } else { lag + t + 8 };
        Self {
            slots: rows.next_power_of_two(),
            pitch: (stride + guard).next_multiple_of(16),
            lead: guard.next_multiple_of(16),
        }
    }

    /// The floats the ring takes.
    fn len(&self) -> usize {
        self.lead + self.slots * self.pitch
    }

    /// Where pixel x's row starts.
    #[inline(always)]
    fn row_start(&self, x: usize) -> usize {
        self.lead + (x & (self.slots - 1)) * self.pitch
    }
}

/// A pixel whose pass has run and whose peak is still to be found.
struct Pending {
    xc: usize,
    /// Where its score row starts in the ring.
    at: usize,
    lanes: LanePeaks,
    /// Its valid disparity indices `lo..=hi`.
    lo: usize,
    hi: usize,
}

/// Finds and records the peak of a pixel passed earlier.
#[inline(always)]
fn finish_pixel(ring: &[f32], stride: usize, p: Pending, out: &mut RowOut<'_>) {
    let Pending {
        xc,
        at,
        lanes,
        lo,
        hi,
    } = p;
    if let Some(peak) = finish_peak(lanes) {
        record_peak(out, xc, &ring[at..at + stride], &peak, lo, hi);
    }
}

/// The read-only streams of one pixel's pass, all `stride` long: the column leaving the
/// horizontal window, the right rows entering and leaving the vertical window, and the right
/// windows' score factors.
pub(super) struct Streams<'a> {
    leave: &'a [f32],
    rn: &'a [f32],
    ro: &'a [f32],
    sr: &'a [f32],
    ir: &'a [f32],
}

/// One pixel's scalars for its pass: the left values entering and leaving the column, its
/// score factors, its valid disparity indices `lo_i..=hi_i`, and the block from which on
/// (when beyond `hi_i`) the pass leaves the buffers alone, see [`zero_blocks_from`].
pub(super) struct PixelScore {
    ln: f32,
    lo: f32,
    a_l: f32,
    b_l: f32,
    lo_i: usize,
    hi_i: usize,
    skip_from: usize,
}

/// The first block of disparity indices whose column sums at entering column `x` are all
/// zero and stay zero, for the product criteria (not SAD): every disparity of the block
/// exceeds x, so the right pixel x − d lies in the zero padding of the right rows, and so does
/// that of every column before x. Their window sums are then zero too (a row starts them at
/// zero), and no pixel up to x scores them, so the pass need not move them; their score rows
/// in the ring keep the −∞ the row started with (pixels further left skip more). For the
/// left image border this saves about a tenth of all blocks on Jadeplant-Q and full Aloe.
fn zero_blocks_from(x: usize, d_min: i32, nb: usize, sad: bool) -> usize {
    if sad {
        return nb;
    }
    match usize::try_from(x as i64 - i64::from(d_min)) {
        Ok(v) => (v / 8 + 1).min(nb),
        Err(_) => 0,
    }
}

/// One pixel pass's buffers cut into eight-lane blocks, all as many as `cx` has.
pub(super) struct Blocks<'a> {
    pub(super) cx: &'a mut [[f32; 8]],
    pub(super) s: &'a mut [[f32; 8]],
    pub(super) row: &'a mut [[f32; 8]],
    pub(super) rb: &'a mut [[f32; 8]],
    pub(super) leave: &'a [[f32; 8]],
    pub(super) rn: &'a [[f32; 8]],
    pub(super) ro: &'a [[f32; 8]],
    pub(super) sr: &'a [[f32; 8]],
    pub(super) ir: &'a [[f32; 8]],
}

impl<'a> Blocks<'a> {
    #[inline(always)]
    pub(super) fn new(
        cx: &'a mut [f32],
        s: &'a mut [f32],
        row: &'a mut [f32],
        rb: &'a mut [f32],
        st: &Streams<'a>,
    ) -> Self {
        let (cx, _) = cx.as_chunks_mut::<8>();
        let nb = cx.len();
        Self {
            cx,
            s: &mut s.as_chunks_mut::<8>().0[..nb],
            row: &mut row.as_chunks_mut::<8>().0[..nb],
            rb: &mut rb.as_chunks_mut::<8>().0[..nb],
            leave: &st.leave.as_chunks::<8>().0[..nb],
            rn: &st.rn.as_chunks::<8>().0[..nb],
            ro: &st.ro.as_chunks::<8>().0[..nb],
            sr: &st.sr.as_chunks::<8>().0[..nb],
            ir: &st.ir.as_chunks::<8>().0[..nb],
        }
    }
}

/// Column and horizontal window updates only (disparities that are not scored here).
#[allow(clippy::too_many_arguments, reason = "the loop's streams")]
#[inline(always)]
fn move_columns(
    cx: &mut [f32],
    s: &mut [f32],
    leave: &[f32],
    rn: &[f32],
    ro: &[f32],
    ln: f32,
    lo: f32,
    sad: bool,
) {
    let len = cx.len();
    let (s, leave, rn, ro) = (&mut s[..len], &leave[..len], &rn[..len], &ro[..len]);
    for k in 0..len {
        let c = if sad {
            cx[k] + ((ln - rn[k]).abs() - (lo - ro[k]).abs())
        } else {
            (-lo).mul_add(ro[k], ln.mul_add(rn[k], cx[k]))
        };
        cx[k] = c;
        s[k] += c - leave[k];
    }
}

/// Lane-wise maximum written as a compare and select, which compiles to one `max`
/// instruction (`f32::max` adds NaN handling; scores are never NaN).
#[inline(always)]
fn vmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// One pixel's pass over its disparities, eight lanes at a time and all in one loop: the
/// column moves down a row (`MOVE`), the horizontal window sum, the score into `row`, the
/// right-to-left maxima `rb`, and each lane's best, second best (the two largest of its
/// scores, a tie counted twice) and the first index of its best, for [`finish_peak`].
/// Disparities outside `lo_i..=hi_i` are moved but not scored (−∞ in `row`).
#[inline(always)]
fn pixel_pass<const MOVE: bool, const SAD: bool, const CENTRED: bool>(
    cx: &mut [f32],
    s: &mut [f32],
    row: &mut [f32],
    rb: &mut [f32],
    st: &Streams<'_>,
    sc: &PixelScore,
) -> LanePeaks {
    let Blocks {
        cx,
        s,
        row,
        rb,
        leave,
        rn,
        ro,
        sr,
        ir,
    } = Blocks::new(cx, s, row, rb, st);
    let nb = cx.len();
    let (ln, lo, a_l, b_l) = (sc.ln, sc.lo, sc.a_l, sc.b_l);
    let (jlo, jhi) = (sc.lo_i / 8, sc.hi_i / 8);
    let mut b1 = [f32::NEG_INFINITY; 8];
    let mut b2 = [f32::NEG_INFINITY; 8];
    let mut bi = [0i32; 8];
    // Blocks beyond the scored ones from `skip_from` on are left alone.
    let end = if jlo > jhi || jhi >= nb {
        nb
    } else {
        sc.skip_from.clamp(jhi + 1, nb)
    };
    for j in 0..end {
        let mut sv = [0.0f32; 8];
        for k in 0..8 {
            let c = if MOVE {
                if SAD {
                    cx[j][k] + ((ln - rn[j][k]).abs() - (lo - ro[j][k]).abs())
                } else {
                    (-lo).mul_add(ro[j][k], ln.mul_add(rn[j][k], cx[j][k]))
                }
            } else {
                cx[j][k]
            };
            if MOVE {
                cx[j][k] = c;
            }
            sv[k] = s[j][k] + c - leave[j][k];
            s[j][k] = sv[k];
        }
        if j < jlo || j > jhi {
            row[j] = [f32::NEG_INFINITY; 8];
            continue;
        }
        let mut v = [0.0f32; 8];
        for k in 0..8 {
            v[k] = if CENTRED {
                (sv[k] - a_l * sr[j][k]) * b_l * ir[j][k]
            } else {
                sv[k] * b_l * ir[j][k]
            };
        }
        if j == jlo || j == jhi {
            for (k, vk) in v.iter_mut().enumerate() {
                let i = 8 * j + k;
                if i < sc.lo_i || i > sc.hi_i {
                    *vk = f32::NEG_INFINITY;
                }
            }
        }
        row[j] = v;
        let base = (8 * j) as i32;
        for k in 0..8 {
            rb[j][k] = vmax(rb[j][k], v[k]);
            let lower = if v[k] < b1[k] { v[k] } else { b1[k] };
            b2[k] = vmax(b2[k], lower);
            bi[k] = if v[k] > b1[k] { base + k as i32 } else { bi[k] };
            b1[k] = vmax(v[k], b1[k]);
        }
    }
    LanePeaks { b1, b2, bi }
}

/// One pixel pass's lane peaks (lane `k` holds the indices `k mod 8`): each lane's best,
/// second best, and the first index of its best.
#[derive(Clone, Copy)]
struct LanePeaks {
    b1: [f32; 8],
    b2: [f32; 8],
    bi: [i32; 8],
}

/// The row's peak from its lane peaks (see [`pixel_pass`]); `None` when no disparity was
/// scored. The index is the first that scores the best. The second best — the best score at
/// least 2 indices from the peak — is the best lane value over all lanes, except that a lane
/// whose best sits next to or at the peak contributes its second best instead (its other
/// entries lie ≥ 7 indices from the peak).
#[inline(always)]
fn finish_peak(lanes: LanePeaks) -> Option<Peak> {
    let LanePeaks { b1, b2, bi } = lanes;
    let best = b1.iter().copied().fold(f32::NEG_INFINITY, vmax);
    if !best.is_finite() {
        return None;
    }
    let mut index = i32::MAX;
    for k in 0..8 {
        if b1[k] == best {
            index = index.min(bi[k]);
        }
    }
    let mut second = f32::NEG_INFINITY;
    for k in 0..8 {
        let near = (bi[k] - index).abs() <= 1;
        second = vmax(second, if near { b2[k] } else { b1[k] });
    }
    Some(Peak {
        best,
        index: index as usize,
        second,
    })
}

/// For pixel `x0` with left peak `d0`: the best score of its right pixel `x0 − d0` among the
/// candidates `(x0 + k, d0 + k)`, |k| ≤ t, that lie at or before pixel `x_last` (k = 0 is
/// the pixel's own peak). Candidates outside the disparity range read the −∞ between the
/// ring's rows.
#[inline(always)]
fn lr_candidates(
    ring: &[f32],
    geo: Ring,
    t: usize,
    x0: usize,
    x_last: usize,
    out: &mut RowOut<'_>,
) {
    let Ok(d0) = usize::try_from(out.peaks.index[x0]) else {
        return;
    };
    // Candidate k (0..=2t) is (x0 + k − t, d0 + k − t); it exists for x0 + k ≥ t and
    // x0 + k − t ≤ x_last. A row's start is at least t floats into the ring.
    let k_lo = t.saturating_sub(x0);
    let k_hi = (2 * t + 1).min(x_last + t + 1 - x0);
    let mut v = f32::NEG_INFINITY;
    for k in k_lo..k_hi {
        // The pixel's own candidate is its peak.
        let r = if k == t {
            out.peaks.best[x0]
        } else {
            ring[geo.row_start(x0 + k - t) + d0 + k - t]
        };
        v = if r > v { r } else { v };
    }
    out.peaks.lr[x0] = v;
}

/// A score row's peak.
pub(super) struct Peak {
    best: f32,
    index: usize,
    /// The best score at least 2 indices from the peak.
    second: f32,
}
#[inline(always)]
fn record_peak(out: &mut RowOut<'_>, xc: usize, row: &[f32], peak: &Peak, lo: usize, hi: usize) {
    let bi = peak.index;
    let p = &mut out.peaks;
    p.index[xc] = bi as i32;
    p.best[xc] = peak.best;
    p.left_nb[xc] = if bi > lo { row[bi - 1] } else { f32::NAN };
    p.right_nb[xc] = if bi < hi { row[bi + 1] } else { f32::NAN };
    p.second[xc] = peak.second;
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

/// Matches a rectified pair (gray, same size): `d = x_left − x_right`.
pub fn match_pair(left: &GrayF32, right: &GrayF32, params: &MatchParams) -> Result<Disparity> {
    if params.truncate_border_windows && params.criterion == Criterion::C2 {
        if left.size() != right.size() {
            return Err(StereoError::SizeMismatch {
                left: left.size(),
                right: right.size(),
            });
        }
        let (w, h) = left.size();
        params.validate(w, h)?;
        // Zero rows above and below, read in place (not copied): every row's pixels are
        // matched, with the windows of the top and bottom m rows cut to the image.
        return match_interior(left, right, params, params.window_height / 2);
    }
    if params.criterion == Criterion::Zncc {
        // ZNCC ignores an offset per image; removing each image's mean first keeps the
        // window sums small, so that Σ L·R − Σ L·Σ R / N does not cancel in f32.
        let centre = |img: &GrayF32| {
            let mean =
                img.as_slice().iter().map(|&v| f64::from(v)).sum::<f64>() / img.len().max(1) as f64;
            img.map(|v| (f64::from(v) - mean) as f32)
        };
        return match_interior(&centre(left), &centre(right), params, 0);
    }
    match_interior(left, right, params, 0)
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
    img: &'a GrayF32,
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
    left: &GrayF32,
    right: &GrayF32,
    params: &MatchParams,
    py: usize,
) -> Result<Disparity> {
    if left.size() != right.size() {
        return Err(StereoError::SizeMismatch {
            left: left.size(),
            right: right.size(),
        });
    }
    let (w, h) = left.size();
    params.validate(w, h)?;
    for (what, img) in [("left", left), ("right", right)] {
        if img
            .as_slice()
            .par_chunks(1 << 16)
            // A fold rather than `any`, so that it vectorises.
            .any(|c| !c.iter().fold(true, |ok, v| ok & v.is_finite()))
        {
            return Err(StereoError::NonFinite { image: what });
        }
    }
    let (n, m) = (params.window_width / 2, params.window_height / 2);
    let nd = (params.max_disparity - params.min_disparity + 1) as usize;
    let pad = params
        .min_disparity
        .unsigned_abs()
        .max(params.max_disparity.unsigned_abs()) as usize
        + n
        + 10;
    let lay = Layout {
        w,
        nd,
        n,
        d_min: params.min_disparity,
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
        .for_each(|(bidx, ((d_out, p_out), r_out))| {
            // Rows y0..y1 of the padded images.
            let y0 = bidx * band + py;
            let y1 = (y0 + band).min(h + py);
            match_band(left, right, params, lay, m, y0, y1, d_out, p_out, r_out);
        });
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
    let area = (params.window_width * params.window_height) as f32;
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
        area: (params.window_width * params.window_height) as f32,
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

/// The right-to-left best score of each pixel's right pixel `x − d` (+∞ where outside `rb`:
/// that fails the check), for pixels `n..w − n`.
#[multiversion(targets("x86_64+avx2+fma"))]
fn right_best(index: &[i32], rb: &[f32], lay: Layout, back: &mut [f32]) {
    let (w, n) = (lay.w, lay.n);
    // base(x) = base(0) − x.
    let base0 = lay.base(0);
    for x in n..w - n {
        let j = base0 - x + index[x].max(0) as usize;
        back[x] = if j < rb.len() { rb[j] } else { f32::INFINITY };
    }
}

/// One row of the output maps.
struct RowMaps<'a> {
    disparity: &'a mut [f32],
    peak: &'a mut [f32],
    peak_ratio: &'a mut [f32],
}

/// What turns a row's peaks into its outputs: the rejection tests and the refinement.
#[derive(Clone, Copy)]
struct PostParams {
    /// The disparity of index 0.
    d_min: i32,
    sad: bool,
    lr_check: bool,
    /// The texture threshold (gray levels; −∞: off) and the window area.
    min_texture: f32,
    area: f32,
    min_peak_ratio: Option<f32>,
    subpixel: bool,
}

/// The disparity, peak and peak ratio of pixels `n..w − n` of a row from their peaks
/// (`back`: the best score of each pixel's right pixel, for the left-right check); pixels
/// without a peak stay NaN. Branch-free, so that it vectorises.
#[multiversion(targets("x86_64+avx2+fma"))]
fn row_outputs(
    peaks: &Peaks,
    back: &[f32],
    ls: &RowStats,
    pp: &PostParams,
    n: usize,
    out: RowMaps<'_>,
) {
    // One loop per criterion kind and texture test, so that neither computes what the other
    // needs.
    match (pp.sad, pp.min_texture > f32::NEG_INFINITY) {
        (false, false) => outputs::<false, false>(peaks, back, ls, pp, n, out),
        (false, true) => outputs::<false, true>(peaks, back, ls, pp, n, out),
        (true, false) => outputs::<true, false>(peaks, back, ls, pp, n, out),
        (true, true) => outputs::<true, true>(peaks, back, ls, pp, n, out),
    }
}

/// [`row_outputs`] for SAD or not, with the texture test or without.
#[inline(always)]
fn outputs<const SAD: bool, const TEXTURE: bool>(
    peaks: &Peaks,
    back: &[f32],
    ls: &RowStats,
    pp: &PostParams,
    n: usize,
    out: RowMaps<'_>,
) {
    let w = out.disparity.len();
    let r = n..w - n;
    let (use_ratio, u) = match pp.min_peak_ratio {
        Some(u) => (true, u),
        None => (false, 0.0),
    };
    let it = peaks.index[r.clone()]
        .iter()
        .zip(&peaks.best[r.clone()])
        .zip(&peaks.second[r.clone()])
        .zip(&peaks.left_nb[r.clone()])
        .zip(&peaks.right_nb[r.clone()])
        .zip(&peaks.lr[r.clone()])
        .zip(&back[r.clone()])
        .zip(&ls.sum[r.clone()])
        .zip(&ls.sum_sq[r.clone()])
        .zip(&mut out.disparity[r.clone()])
        .zip(&mut out.peak[r.clone()])
        .zip(&mut out.peak_ratio[r]);
    for (((((((((((&bi, &best), &second), &a), &c), &lr), &back), &sum), &sq), d_o), p_o), r_o) in
        it
    {
        let valid = bi >= 0;
        let ratio = if SAD {
            if best < 0.0 {
                second / best
            } else {
                f32::INFINITY
            }
        } else {
            (1.0 - second) / (1.0 - best).max(1e-9)
        };
        let ratio = if second.is_finite() { ratio } else { f32::NAN };
        // Left-right check: the right pixel's own best match lies within the tolerance (no
        // NaN here: lr is a score or −∞, back a score or ±∞, sd ≥ 0).
        // Bitwise `|` and `&` rather than `||` and `&&` throughout: short-circuits become
        // masked stores, which are slow on AMD processors.
        let lr_ok = !pp.lr_check | (lr >= back);
        let texture_ok = !TEXTURE | {
            let mean = sum / pp.area;
            let sd = (sq / pp.area - mean * mean).max(0.0).sqrt();
            sd >= pp.min_texture
        };
        let ratio_ok = !use_ratio | !(ratio.is_nan() | (ratio < u));
        // A peak at the end of the searched range is not a located maximum.
        let located = !pp.subpixel | (a.is_finite() & c.is_finite());
        let denom = a - 2.0 * best + c;
        let step = if pp.subpixel & (denom < 0.0) {
            (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        let d = (pp.d_min + bi) as f32 + step;
        *p_o = if valid { best } else { f32::NAN };
        *r_o = if valid { ratio } else { f32::NAN };
        *d_o = if valid & lr_ok & texture_ok & ratio_ok & located {
            d
        } else {
            f32::NAN
        };
    }
}

/// Converts any gray image to f32 for matching.
pub fn to_f32<T: phyllo_image::Pixel + Into<f32>>(img: &Image<T>) -> GrayF32 {
    img.map(Into::into)
}

#[cfg(test)]
mod tests {
    use super::{LanePeaks, finish_peak, vmax};

    /// `finish_peak` from the lane peaks gives what its definition says, computed directly
    /// on the row: the best score, its first index, and the best score at least 2 indices
    /// away; rows with many ties and partly unscored (−∞) rows included.
    #[test]
    fn peak_from_lanes_is_the_row_peak() {
        let mut seed = 0x9e37_79b9_u64;
        let mut next = |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        for trial in 0..4000 {
            let len = 8 * (1 + next(6) as usize);
            let lo = next(len as u64) as usize;
            let hi = lo + next((len - lo) as u64) as usize;
            let levels = 2 + next(if trial % 2 == 0 { 3 } else { 40 });
            let row: Vec<f32> = (0..len)
                .map(|i| {
                    if (lo..=hi).contains(&i) {
                        next(levels) as f32
                    } else {
                        f32::NEG_INFINITY
                    }
                })
                .collect();
            let (mut b1, mut b2) = ([f32::NEG_INFINITY; 8], [f32::NEG_INFINITY; 8]);
            let mut bi = [0i32; 8];
            for (i, &v) in row.iter().enumerate() {
                let k = i % 8;
                b2[k] = vmax(b2[k], if v < b1[k] { v } else { b1[k] });
                if v > b1[k] {
                    bi[k] = i as i32;
                }
                b1[k] = vmax(v, b1[k]);
            }
            let peak = finish_peak(LanePeaks { b1, b2, bi }).expect("a scored row has a peak");
            let best = row.iter().copied().fold(f32::NEG_INFINITY, vmax);
            let index = row
                .iter()
                .position(|&v| v == best)
                .expect("the best is in the row");
            let second = row
                .iter()
                .enumerate()
                .filter(|(i, _)| i.abs_diff(index) >= 2)
                .map(|(_, &v)| v)
                .fold(f32::NEG_INFINITY, vmax);
            assert_eq!(
                (peak.best, peak.index, peak.second),
                (best, index, second),
                "row {row:?}"
            );
        }
        let unscored = LanePeaks {
            b1: [f32::NEG_INFINITY; 8],
            b2: [f32::NEG_INFINITY; 8],
            bi: [0; 8],
        };
        assert!(finish_peak(unscored).is_none());
    }
}
