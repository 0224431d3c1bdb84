//! Box sums and box means by running sums: the cost per pixel does not depend on the box size.
//!
//! Border rule: the box is clipped to the image (pixels outside count as absent: zero in sums,
//! not counted in means). Sums accumulate in `f64`, so megapixel images with large boxes keep
//! full `f32` precision. NaN propagates to every box that contains it.

use rayon::prelude::*;

use super::ROWS_PER_TASK;
use crate::image::GrayF32;

/// Sum over the `(2·half_width + 1) × (2·half_height + 1)` box centred on each pixel.
pub fn box_sum(image: &GrayF32, half_width: usize, half_height: usize) -> GrayF32 {
    box_filter(image, half_width, half_height, false)
}

/// Mean over the in-image part of the box centred on each pixel.
pub fn box_mean(image: &GrayF32, half_width: usize, half_height: usize) -> GrayF32 {
    box_filter(image, half_width, half_height, true)
}

fn box_filter(image: &GrayF32, hw: usize, hh: usize, mean: bool) -> GrayF32 {
    let (w, h) = image.size();
    if w == 0 || h == 0 {
        return image.clone();
    }
    // Horizontal window sums per row, from a running prefix sum.
    let mut rows = vec![0.0f64; w * h];
    rows.par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let mut prefix = vec![0.0f64; w + 1];
            for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                let row = image.row(band * ROWS_PER_TASK + i);
                for x in 0..w {
                    prefix[x + 1] = prefix[x] + f64::from(row[x]);
                }
                for (x, o) in out_row.iter_mut().enumerate() {
                    *o = prefix[(x + hw + 1).min(w)] - prefix[x.saturating_sub(hw)];
                }
            }
        });
    // Vertical running sums over bands of rows; each band starts its own running sum.
    let mut out = GrayF32::new(w, h, 0.0);
    out.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let y0 = band * ROWS_PER_TASK;
            let mut acc = vec![0.0f64; w];
            let (mut lo, mut hi) = (y0.saturating_sub(hh), y0.saturating_sub(hh)); // rows lo..hi summed
            for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                let y = y0 + i;
                let (want_lo, want_hi) = (y.saturating_sub(hh), (y + hh + 1).min(h));
                while hi < want_hi {
                    acc.iter_mut()
                        .zip(&rows[hi * w..(hi + 1) * w])
                        .for_each(|(a, r)| *a += r);
                    hi += 1;
                }
                while lo < want_lo {
                    acc.iter_mut()
                        .zip(&rows[lo * w..(lo + 1) * w])
                        .for_each(|(a, r)| *a -= r);
                    lo += 1;
                }
                // A NaN entering and leaving the running sum would leave NaN behind; recompute
                // this row's sums from scratch when the window holds no NaN any more.
                if acc.iter().any(|a| a.is_nan()) {
                    for (x, a) in acc.iter_mut().enumerate() {
                        *a = (lo..hi).map(|r| rows[r * w + x]).sum();
                    }
                }
                let rows_in = (hi - lo) as f64;
                for (x, (o, a)) in out_row.iter_mut().zip(&acc).enumerate() {
                    *o = if mean {
                        let cols = ((x + hw + 1).min(w) - x.saturating_sub(hw)) as f64;
                        (a / (rows_in * cols)) as f32
                    } else {
                        *a as f32
                    };
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{assert_close, random_f32};
    use proptest::prelude::*;

    fn naive(image: &GrayF32, hw: usize, hh: usize, mean: bool) -> GrayF32 {
        let (w, h) = image.size();
        GrayF32::from_fn(w, h, |x, y| {
            let (mut s, mut n) = (0.0f64, 0usize);
            for sy in y.saturating_sub(hh)..(y + hh + 1).min(h) {
                for sx in x.saturating_sub(hw)..(x + hw + 1).min(w) {
                    s += f64::from(image[(sx, sy)]);
                    n += 1;
                }
            }
            if mean {
                (s / n as f64) as f32
            } else {
                s as f32
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn matches_naive(w in 1usize..50, h in 1usize..50, hw in 0usize..30, hh in 0usize..30, seed in 0u64..) {
            let img = random_f32(w, h, seed);
            assert_close(&box_sum(&img, hw, hh), &naive(&img, hw, hh, false), 1e-5);
            assert_close(&box_mean(&img, hw, hh), &naive(&img, hw, hh, true), 1e-5);
        }
    }

    #[test]
    fn nan_stays_local() {
        let mut img = GrayF32::new(5, 40, 1.0);
        img[(2, 3)] = f32::NAN;
        let s = box_sum(&img, 1, 1);
        assert!(s[(2, 4)].is_nan());
        assert_eq!(s[(2, 30)], 9.0);
    }
}
