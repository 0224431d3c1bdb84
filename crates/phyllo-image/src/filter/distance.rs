//! Exact Euclidean distance transform in linear time.
//!
//! Meijster, Roerdink & Hesselink (2000), "A general algorithm for computing distance
//! transforms in linear time": a column pass finds each pixel's distance to the nearest
//! background pixel in its column, and a row pass takes the lower envelope of the parabolas
//! `(x − i)² + g(i)²` with integer arithmetic only, so the squared distances are exact.
//! The result equals scipy's `distance_transform_edt` (distance of every foreground pixel to
//! the nearest background pixel; 0 on background). Only pixels inside the image count as
//! background; an image without background gives `+inf` everywhere.

use rayon::prelude::*;

use super::ROWS_PER_TASK;
use crate::image::{GrayF32, Image, Mask};

/// Squared Euclidean distance (px²) of every pixel to the nearest `false` pixel of `mask`.
///
/// Values are exact integers (stored as `f64`); `+inf` where the mask has no `false` pixel.
pub fn squared_distance_transform(mask: &Mask) -> Image<f64> {
    let (w, h) = mask.size();
    if w == 0 || h == 0 {
        return Image::new(w, h, 0.0);
    }
    // "Infinity" larger than any in-image distance, small enough that its square fits i64.
    let inf = (w + h) as i64;
    // Column pass, vectorised across each row.
    let mut g = vec![0i64; w * h];
    for y in 0..h {
        let (done, rest) = g.split_at_mut(y * w);
        let row = &mut rest[..w];
        let m = mask.row(y);
        if y == 0 {
            for (gv, &fg) in row.iter_mut().zip(m) {
                *gv = if fg { inf } else { 0 };
            }
        } else {
            let above = &done[(y - 1) * w..];
            for ((gv, &fg), &a) in row.iter_mut().zip(m).zip(above) {
                *gv = if fg { (a + 1).min(inf) } else { 0 };
            }
        }
    }
    for y in (0..h.saturating_sub(1)).rev() {
        let (head, tail) = g.split_at_mut((y + 1) * w);
        let row = &mut head[y * w..];
        for (gv, &b) in row.iter_mut().zip(&tail[..w]) {
            *gv = (*gv).min(b + 1);
        }
    }
    // Row pass: lower envelope of parabolas.
    let mut out = Image::new(w, h, 0.0f64);
    out.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let mut s = vec![0usize; w];
            let mut t = vec![0i64; w];
            for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                let y = band * ROWS_PER_TASK + i;
                let gr = &g[y * w..(y + 1) * w];
                let f = |x: i64, i: usize| (x - i as i64).pow(2) + gr[i].pow(2);
                // Intersection of the parabolas of i < u, rounded down.
                let sep = |i: usize, u: usize| {
                    let (iu, uu) = (i as i64, u as i64);
                    (uu * uu - iu * iu + gr[u].pow(2) - gr[i].pow(2)).div_euclid(2 * (uu - iu))
                };
                let mut q: isize = 0;
                s[0] = 0;
                t[0] = 0;
                for u in 1..w {
                    while q >= 0 && f(t[q as usize], s[q as usize]) > f(t[q as usize], u) {
                        q -= 1;
                    }
                    if q < 0 {
                        q = 0;
                        s[0] = u;
                    } else {
                        let v = 1 + sep(s[q as usize], u);
                        if v < w as i64 {
                            q += 1;
                            s[q as usize] = u;
                            t[q as usize] = v;
                        }
                    }
                }
                for u in (0..w).rev() {
                    let d = f(u as i64, s[q as usize]);
                    out_row[u] = if d >= inf * inf {
                        f64::INFINITY
                    } else {
                        d as f64
                    };
                    if u as i64 == t[q as usize] {
                        q -= 1;
                    }
                }
            }
        });
    out
}

/// Euclidean distance (px) of every pixel to the nearest `false` pixel of `mask`, as `f32`.
pub fn distance_transform(mask: &Mask) -> GrayF32 {
    squared_distance_transform(mask).map(|d| d.sqrt() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::random_mask;
    use proptest::prelude::*;

    fn naive(mask: &Mask) -> Image<f64> {
        let (w, h) = mask.size();
        let bg: Vec<(i64, i64)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| !mask[(x, y)])
            .map(|(x, y)| (x as i64, y as i64))
            .collect();
        Image::from_fn(w, h, |x, y| {
            bg.iter()
                .map(|&(bx, by)| ((bx - x as i64).pow(2) + (by - y as i64).pow(2)) as f64)
                .fold(f64::INFINITY, f64::min)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn matches_brute_force(w in 1usize..40, h in 1usize..40, seed in 0u64.., p in prop_oneof![0.5f32..1.0, Just(0.999f32), Just(1.0f32)]) {
            let m = random_mask(w, h, seed, p);
            prop_assert_eq!(squared_distance_transform(&m), naive(&m));
        }
    }

    #[test]
    fn single_background_pixel() {
        let mut m = Mask::new(9, 7, true);
        m[(2, 3)] = false;
        let d = distance_transform(&m);
        assert_eq!(d[(2, 3)], 0.0);
        assert_eq!(d[(5, 3)], 3.0);
        assert_eq!(d[(5, 7 - 1)], (9.0f32 + 9.0).sqrt());
    }
}
