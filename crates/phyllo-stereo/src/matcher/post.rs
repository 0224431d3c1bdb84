//! A row's outputs from its peaks: the left-right check, the texture and peak-ratio tests, and
//! the parabola sub-pixel refinement, into the disparity, peak and peak-ratio maps.

use multiversion::multiversion;

use super::{Layout, Peaks, RowStats};

/// The right-to-left best score of each pixel's right pixel `x − d` (+∞ where outside `rb`:
/// that fails the check), for pixels `n..w − n`.
#[multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn right_best(index: &[i32], rb: &[f32], lay: Layout, back: &mut [f32]) {
    let (w, n) = (lay.w, lay.n);
    // base(x) = base(0) − x.
    let base0 = lay.base(0);
    for x in n..w - n {
        let j = base0 - x + index[x].max(0) as usize;
        back[x] = if j < rb.len() { rb[j] } else { f32::INFINITY };
    }
}

/// One row of the output maps.
pub(super) struct RowMaps<'a> {
    pub(super) disparity: &'a mut [f32],
    pub(super) peak: &'a mut [f32],
    pub(super) peak_ratio: &'a mut [f32],
}

/// What turns a row's peaks into its outputs: the rejection tests and the refinement.
#[derive(Clone, Copy)]
pub(super) struct PostParams {
    /// The disparity of index 0.
    pub(super) d_min: i32,
    pub(super) sad: bool,
    pub(super) lr_check: bool,
    /// The texture threshold (gray levels; −∞: off) and the window area.
    pub(super) min_texture: f32,
    pub(super) area: f32,
    pub(super) min_peak_ratio: Option<f32>,
    pub(super) subpixel: bool,
}

/// The disparity, peak and peak ratio of pixels `n..w − n` of a row from their peaks
/// (`back`: the best score of each pixel's right pixel, for the left-right check); pixels
/// without a peak stay NaN. Branch-free, so that it vectorises.
#[multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn row_outputs(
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
