//! Mean over a disc, for any radius, with NaN as "unknown".
//!
//! The seed smooths depth maps with a disc mean of radius 15 px (§5.4, Appendix S1). Each row
//! of the image gets prefix sums of its values and of its valid-pixel counts (in `f64`); the
//! disc is a stack of 2r + 1 row segments, each summed from two prefix entries, so the cost
//! per pixel is O(r) and the inner loop runs over contiguous memory.
//!
//! Border rule: the disc is clipped to the image. NaN pixels are ignored; a disc without any
//! value gives NaN.

use rayon::prelude::*;

use super::{ROWS_PER_TASK, disc_half_widths};
use crate::image::GrayF32;
use crate::rows;

/// Mean over the disc of `radius_px` (offsets with dx² + dy² ≤ r²) around each pixel.
pub fn mean_disc(image: &GrayF32, radius_px: usize) -> GrayF32 {
    let (w, h) = image.size();
    if w == 0 || h == 0 {
        return image.clone();
    }
    let has_nan = rows::any_nan(image.as_slice());
    // prefix[y * (w + 1) + x] = sum of row y over columns 0..x (and counts, with NaN).
    let stride = w + 1;
    let prefix = row_prefix(image, |v| if v.is_nan() { 0.0 } else { f64::from(v) });
    let counts = if has_nan {
        row_prefix(image, |v| if v.is_nan() { 0.0 } else { 1.0 })
    } else {
        Vec::new()
    };
    let r = radius_px as isize;
    let half = disc_half_widths(radius_px);
    // seg_len[hw][x]: in-image length of the row segment [x − hw, x + hw].
    let seg_len: Vec<Vec<f64>> = (0..=radius_px)
        .map(|hw| {
            (0..w)
                .map(|x| ((x + hw + 1).min(w) - x.saturating_sub(hw)) as f64)
                .collect()
        })
        .collect();
    // Without NaN the count only depends on how the disc is clipped: rows at least r from the
    // top and bottom share one count row.
    let mut interior_count = vec![0.0f64; w];
    for &hw in &half {
        rows::add_assign(&mut interior_count, &seg_len[hw]);
    }
    let mut out = GrayF32::new(w, h, 0.0);
    out.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let mut sum = vec![0.0f64; w];
            let mut num = vec![0.0f64; w];
            for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                let y = (band * ROWS_PER_TASK + i) as isize;
                let interior = !has_nan && y >= r && y + r < h as isize;
                sum.fill(0.0);
                num.fill(0.0);
                for dy in -r..=r {
                    let sy = y + dy;
                    if !(0..h as isize).contains(&sy) {
                        continue;
                    }
                    let hw = half[(dy + r) as usize];
                    let span = sy as usize * stride..(sy as usize + 1) * stride;
                    add_segments(&mut sum, &prefix[span.clone()], hw);
                    if has_nan {
                        add_segments(&mut num, &counts[span], hw);
                    } else if !interior {
                        rows::add_assign(&mut num, &seg_len[hw]);
                    }
                }
                let num = if interior { &interior_count } else { &num };
                for ((o, s), n) in out_row.iter_mut().zip(&sum).zip(num) {
                    *o = if *n > 0.0 { (s / n) as f32 } else { f32::NAN };
                }
            }
        });
    out
}

/// Per-row prefix sums of `f(pixel)`, rows `w + 1` long starting with 0.
fn row_prefix(image: &GrayF32, f: impl Fn(f32) -> f64 + Sync) -> Vec<f64> {
    let (w, h) = image.size();
    let stride = w + 1;
    let mut prefix = vec![0.0f64; stride * h];
    prefix
        .par_chunks_mut(stride * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, p)| {
            for (i, p) in p.chunks_exact_mut(stride).enumerate() {
                // The running sum stays in a register: no store-to-load chain through memory.
                let mut s = 0.0f64;
                for (o, &v) in p[1..].iter_mut().zip(image.row(band * ROWS_PER_TASK + i)) {
                    s += f(v);
                    *o = s;
                }
            }
        });
    prefix
}

/// `acc[x] += prefix[min(x + hw + 1, w)] − prefix[max(x − hw, 0)]`, split so the interior loop
/// has no bounds arithmetic.
#[inline]
fn add_segments(acc: &mut [f64], prefix: &[f64], hw: usize) {
    let w = acc.len();
    let lo = hw.min(w);
    let hi = w.saturating_sub(hw).max(lo);
    for x in (0..lo).chain(hi..w) {
        acc[x] += prefix[(x + hw + 1).min(w)] - prefix[x.saturating_sub(hw)];
    }
    if lo < hi {
        rows::add_diff(
            &mut acc[lo..hi],
            &prefix[lo + hw + 1..hi + hw + 1],
            &prefix[lo - hw..hi - hw],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{assert_close, disc_values, random_f32_with_nan};
    use proptest::prelude::*;

    fn naive(image: &GrayF32, radius: usize) -> GrayF32 {
        let (w, h) = image.size();
        GrayF32::from_fn(w, h, |x, y| {
            let v = disc_values(image, x, y, radius);
            if v.is_empty() {
                f32::NAN
            } else {
                (v.iter().map(|&p| f64::from(p)).sum::<f64>() / v.len() as f64) as f32
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn matches_naive(w in 1usize..45, h in 1usize..45, r in 0usize..15, seed in 0u64.., nan in prop_oneof![Just(0.0f32), 0.0f32..0.7]) {
            let img = random_f32_with_nan(w, h, seed, nan);
            assert_close(&mean_disc(&img, r), &naive(&img, r), 1e-5);
        }
    }
}
