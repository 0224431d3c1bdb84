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

/// Mean over the disc of `radius_px` (offsets with dx² + dy² ≤ r²) around each pixel.
pub fn mean_disc(image: &GrayF32, radius_px: usize) -> GrayF32 {
    let (w, h) = image.size();
    if w == 0 || h == 0 {
        return image.clone();
    }
    let has_nan = image.as_slice().iter().any(|v| v.is_nan());
    // prefix[y * (w + 1) + x] = sum of row y over columns 0..x.
    let stride = w + 1;
    let mut prefix = vec![0.0f64; stride * h];
    let mut counts = if has_nan {
        vec![0.0f64; stride * h]
    } else {
        Vec::new()
    };
    prefix
        .par_chunks_mut(stride)
        .enumerate()
        .for_each(|(y, p)| {
            for (x, &v) in image.row(y).iter().enumerate() {
                p[x + 1] = p[x] + if v.is_nan() { 0.0 } else { f64::from(v) };
            }
        });
    if has_nan {
        counts
            .par_chunks_mut(stride)
            .enumerate()
            .for_each(|(y, c)| {
                for (x, &v) in image.row(y).iter().enumerate() {
                    c[x + 1] = c[x] + if v.is_nan() { 0.0 } else { 1.0 };
                }
            });
    }
    let r = radius_px as isize;
    let half = disc_half_widths(radius_px);
    let mut out = GrayF32::new(w, h, 0.0);
    out.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let mut sum = vec![0.0f64; w];
            let mut num = vec![0.0f64; w];
            for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                let y = (band * ROWS_PER_TASK + i) as isize;
                sum.fill(0.0);
                num.fill(0.0);
                for dy in -r..=r {
                    let sy = y + dy;
                    if !(0..h as isize).contains(&sy) {
                        continue;
                    }
                    let hw = half[(dy + r) as usize];
                    let row = &prefix[sy as usize * stride..(sy as usize + 1) * stride];
                    add_segments(&mut sum, row, hw);
                    if has_nan {
                        add_segments(
                            &mut num,
                            &counts[sy as usize * stride..(sy as usize + 1) * stride],
                            hw,
                        );
                    } else {
                        add_widths(&mut num, hw);
                    }
                }
                for ((o, s), n) in out_row.iter_mut().zip(&sum).zip(&num) {
                    *o = if *n > 0.0 { (s / n) as f32 } else { f32::NAN };
                }
            }
        });
    out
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
        let ahead = &prefix[lo + hw + 1..hi + hw + 1];
        let behind = &prefix[lo - hw..hi - hw];
        for ((a, p), q) in acc[lo..hi].iter_mut().zip(ahead).zip(behind) {
            *a += p - q;
        }
    }
}

/// Adds the in-image length of each row segment (the count when no pixel is NaN).
#[inline]
fn add_widths(acc: &mut [f64], hw: usize) {
    let w = acc.len();
    for (x, a) in acc.iter_mut().enumerate() {
        *a += ((x + hw + 1).min(w) - x.saturating_sub(hw)) as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{assert_close, random_f32_with_nan};
    use proptest::prelude::*;

    fn naive(image: &GrayF32, radius: usize) -> GrayF32 {
        let (w, h) = image.size();
        let r = radius as isize;
        GrayF32::from_fn(w, h, |x, y| {
            let (mut s, mut n) = (0.0f64, 0usize);
            for dy in -r..=r {
                for dx in -r..=r {
                    let (sx, sy) = (x as isize + dx, y as isize + dy);
                    if dx * dx + dy * dy <= r * r
                        && (0..w as isize).contains(&sx)
                        && (0..h as isize).contains(&sy)
                    {
                        let p = image[(sx as usize, sy as usize)];
                        if !p.is_nan() {
                            s += f64::from(p);
                            n += 1;
                        }
                    }
                }
            }
            if n == 0 {
                f32::NAN
            } else {
                (s / n as f64) as f32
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
