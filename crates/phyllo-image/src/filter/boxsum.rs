//! Box sums and box means by running sums: the cost per pixel does not depend on the box size.
//!
//! Border rule: the box is clipped to the image (pixels outside count as absent: zero in sums,
//! not counted in means). Running sums accumulate in `f64`, so megapixel images with large
//! boxes keep full `f32` precision. NaN propagates to every box that contains it (images with
//! NaN take a slower path that recomputes sums instead of sliding them).

use rayon::prelude::*;

use super::ROWS_PER_TASK;
use crate::image::GrayF32;
use crate::rows;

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
    let has_nan = rows::any_nan(image.as_slice());
    // Horizontal window sums per row, from a running sum in f64 (stored as f32: a sum of
    // 2·hw + 1 samples keeps f32's relative precision).
    let mut rows = GrayF32::new(w, h, 0.0);
    rows.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let y0 = band * ROWS_PER_TASK;
            let done = (out.len() / w) / 4 * 4;
            // Four rows at a time: four independent running sums keep the FPU busy.
            let mut chunks = out.chunks_exact_mut(4 * w);
            for (q, quad) in (&mut chunks).enumerate() {
                let src: [&[f32]; 4] = std::array::from_fn(|j| image.row(y0 + 4 * q + j));
                let mut s: [f64; 4] = std::array::from_fn(|j| {
                    src[j][..hw.min(w)].iter().map(|&v| f64::from(v)).sum()
                });
                for x in 0..w {
                    for j in 0..4 {
                        if x + hw < w {
                            s[j] += f64::from(src[j][x + hw]);
                        }
                        if x > hw {
                            s[j] -= f64::from(src[j][x - hw - 1]);
                        }
                        quad[j * w + x] = s[j] as f32;
                    }
                }
            }
            for (i, out_row) in chunks.into_remainder().chunks_exact_mut(w).enumerate() {
                let row = image.row(y0 + done + i);
                let mut s: f64 = row[..hw.min(w)].iter().map(|&v| f64::from(v)).sum();
                for (x, o) in out_row.iter_mut().enumerate() {
                    if x + hw < w {
                        s += f64::from(row[x + hw]);
                    }
                    if x > hw {
                        s -= f64::from(row[x - hw - 1]);
                    }
                    *o = s as f32;
                }
            }
            if has_nan {
                // A NaN that left a running sum would poison it: recompute the band directly.
                for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                    let row = image.row(y0 + i);
                    for (x, o) in out_row.iter_mut().enumerate() {
                        *o = row[x.saturating_sub(hw)..(x + hw + 1).min(w)]
                            .iter()
                            .map(|&v| f64::from(v))
                            .sum::<f64>() as f32;
                    }
                }
            }
        });
    let inv_cols: Vec<f64> = (0..w)
        .map(|x| 1.0 / ((x + hw + 1).min(w) - x.saturating_sub(hw)) as f64)
        .collect();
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
                    rows::add_f32_to_f64(&mut acc, rows.row(hi));
                    hi += 1;
                }
                while lo < want_lo {
                    rows::sub_f32_from_f64(&mut acc, rows.row(lo));
                    lo += 1;
                }
                if has_nan {
                    acc.fill(0.0);
                    for r in lo..hi {
                        rows::add_f32_to_f64(&mut acc, rows.row(r));
                    }
                }
                if mean {
                    rows::scaled_to_f32(out_row, &acc, &inv_cols, 1.0 / (hi - lo) as f64);
                } else {
                    for (o, a) in out_row.iter_mut().zip(&acc) {
                        *o = *a as f32;
                    }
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
