//! Normalized convolution (Knutsson & Westin 1993), to fill unknown pixels of a map.
//!
//! With a signal `f`, a certainty `c ∈ [0, 1]` per pixel and a Gaussian applicability `a`,
//! the estimate is `(a ∗ (c·f)) / (a ∗ c)`: a local average that weights each pixel by how
//! much it is trusted and ignores pixels with zero certainty. NaN signal values count as
//! certainty 0. The convolutions read zeros outside the image, which is exactly "no data
//! there", so borders need no other rule.

use super::Border;
use super::gaussian::{convolve_separable, gaussian_kernel};
use crate::error::{Result, invalid};
use crate::image::GrayF32;

/// Below this share of the applicability's total weight carrying certainty, the estimate is
/// NaN (no trustworthy data within reach of the kernel).
pub const MIN_CERTAINTY_WEIGHT: f32 = 1e-6;

/// The normalized-convolution estimate at every pixel, with a Gaussian applicability of
/// standard deviation `sigma_px`.
pub fn normalized_convolution(
    signal: &GrayF32,
    certainty: &GrayF32,
    sigma_px: f64,
) -> Result<GrayF32> {
    signal.check_same_size(certainty, "signal and certainty map")?;
    if let Some(c) = certainty
        .as_slice()
        .iter()
        .find(|c| !(0.0..=1.0).contains(*c))
    {
        return Err(invalid("certainty", c, "must lie in [0, 1]"));
    }
    let k = gaussian_kernel(sigma_px)?;
    let mut weighted = signal.clone();
    let mut cert = certainty.clone();
    for (f, c) in weighted.as_mut_slice().iter_mut().zip(cert.as_mut_slice()) {
        if f.is_nan() {
            *c = 0.0;
            *f = 0.0;
        } else {
            *f *= *c;
        }
    }
    let num = convolve_separable(&weighted, &k, &k, Border::Zero)?;
    let den = convolve_separable(&cert, &k, &k, Border::Zero)?;
    let mut out = num;
    for (o, d) in out.as_mut_slice().iter_mut().zip(den.as_slice()) {
        *o = if *d > MIN_CERTAINTY_WEIGHT {
            *o / d
        } else {
            f32::NAN
        };
    }
    Ok(out)
}

/// Keeps every pixel with certainty > 0 and a finite value, and replaces the others (NaN, or
/// certainty 0) by the [`normalized_convolution`] estimate.
pub fn fill_unknown(signal: &GrayF32, certainty: &GrayF32, sigma_px: f64) -> Result<GrayF32> {
    let estimate = normalized_convolution(signal, certainty, sigma_px)?;
    let mut out = signal.clone();
    for ((o, e), c) in out
        .as_mut_slice()
        .iter_mut()
        .zip(estimate.as_slice())
        .zip(certainty.as_slice())
    {
        if o.is_nan() || *c == 0.0 {
            *o = *e;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{SplitMix, assert_close, random_f32_with_nan};
    use proptest::prelude::*;

    fn naive(f: &GrayF32, c: &GrayF32, sigma: f64) -> GrayF32 {
        let k = gaussian_kernel(sigma).expect("valid");
        let r = (k.len() / 2) as isize;
        let (w, h) = f.size();
        GrayF32::from_fn(w, h, |x, y| {
            let (mut n, mut d) = (0.0f64, 0.0f64);
            for j in -r..=r {
                for i in -r..=r {
                    let (sx, sy) = (x as isize + i, y as isize + j);
                    if (0..w as isize).contains(&sx) && (0..h as isize).contains(&sy) {
                        let (v, cv) =
                            (f[(sx as usize, sy as usize)], c[(sx as usize, sy as usize)]);
                        if v.is_nan() {
                            continue;
                        }
                        let a = f64::from(k[(i + r) as usize]) * f64::from(k[(j + r) as usize]);
                        n += a * f64::from(v) * f64::from(cv);
                        d += a * f64::from(cv);
                    }
                }
            }
            if d > f64::from(MIN_CERTAINTY_WEIGHT) {
                (n / d) as f32
            } else {
                f32::NAN
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn matches_naive(w in 1usize..35, h in 1usize..35, sigma in 0.5f64..3.0, seed in 0u64..) {
            let f = random_f32_with_nan(w, h, seed, 0.3).map(|v| 10.0 + v);
            let mut rng = SplitMix(seed ^ 0xABCD);
            let c = GrayF32::from_fn(w, h, |_, _| if rng.uniform_f32() < 0.3 { 0.0 } else { rng.uniform_f32() });
            assert_close(&normalized_convolution(&f, &c, sigma).expect("valid"), &naive(&f, &c, sigma), 1e-5);
        }
    }

    #[test]
    fn fills_holes_of_constant_and_planar_maps() {
        let hole = |x: usize, y: usize| (25..32).contains(&x) && (20..27).contains(&y);
        let c = GrayF32::from_fn(60, 50, |x, y| if hole(x, y) { 0.0 } else { 1.0 });
        // A constant map is filled exactly everywhere.
        let f = GrayF32::from_fn(60, 50, |x, y| if hole(x, y) { f32::NAN } else { 7.25 });
        let filled = fill_unknown(&f, &c, 2.0).expect("valid");
        assert!(filled.as_slice().iter().all(|v| (v - 7.25).abs() < 1e-5));
        // A plane is filled exactly where the known pixels lie symmetrically: the hole centre.
        let ramp = GrayF32::from_fn(60, 50, |x, y| {
            if hole(x, y) {
                f32::NAN
            } else {
                100.0 + 0.5 * x as f32
            }
        });
        let filled = fill_unknown(&ramp, &c, 2.0).expect("valid");
        assert!(
            (filled[(28, 23)] - 114.0).abs() < 1e-3,
            "{}",
            filled[(28, 23)]
        );
        assert_eq!(filled[(3, 3)], 101.5);
        assert!(normalized_convolution(&f, &GrayF32::new(3, 3, 1.0), 1.0).is_err());
    }
}
