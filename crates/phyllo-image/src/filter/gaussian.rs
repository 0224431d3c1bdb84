//! Separable Gaussian smoothing and Gaussian high-pass.

use rayon::prelude::*;

use super::{Border, ROWS_PER_TASK};
use crate::error::{Result, invalid};
use crate::image::GrayF32;
use crate::rows;

/// The sampled, normalised Gaussian kernel of standard deviation `sigma_px`.
///
/// Its radius is `round(4σ)` (the kernel size `round(8σ + 1) | 1` that OpenCV's
/// `GaussianBlur` picks for float images when no size is given), so results can be put beside
/// OpenCV's. Taps are `exp(−i² / 2σ²)` divided by their sum.
pub fn gaussian_kernel(sigma_px: f64) -> Result<Vec<f32>> {
    if !(sigma_px.is_finite() && sigma_px > 0.0) {
        return Err(invalid("sigma_px", sigma_px, "must be finite and > 0"));
    }
    let size = ((sigma_px * 8.0 + 1.0).round() as usize) | 1;
    let radius = (size / 2).max(1) as i64;
    let taps: Vec<f64> = (-radius..=radius)
        .map(|i| (-((i * i) as f64) / (2.0 * sigma_px * sigma_px)).exp())
        .collect();
    let sum: f64 = taps.iter().sum();
    Ok(taps.iter().map(|t| (t / sum) as f32).collect())
}

/// Convolves with `kernel_x` along rows and `kernel_y` along columns (both odd-length,
/// centred). `border` decides what is read outside the image. NaN propagates.
pub fn convolve_separable(
    image: &GrayF32,
    kernel_x: &[f32],
    kernel_y: &[f32],
    border: Border,
) -> Result<GrayF32> {
    for (name, k) in [("kernel_x", kernel_x), ("kernel_y", kernel_y)] {
        if k.len() % 2 == 0 {
            return Err(invalid(
                name,
                format!("{} taps", k.len()),
                "must have an odd number of taps",
            ));
        }
    }
    let (w, h) = image.size();
    if w == 0 || h == 0 {
        return Ok(image.clone());
    }
    // One pass per output row: the vertical kernel over 2·ry + 1 input rows (which stay in
    // cache for neighbouring rows) into a padded row buffer, then the horizontal kernel from
    // that buffer into the output. No intermediate image, so memory traffic is one read of the
    // input and one write of the output.
    let (rx, ry) = (kernel_x.len() / 2, kernel_y.len() / 2);
    let (sym_x, sym_y) = (is_symmetric(kernel_x), is_symmetric(kernel_y));
    let zeros = vec![0.0f32; w];
    let src_row = |y: isize| border.map(y, h).map_or(&zeros[..], |s| image.row(s));
    let mut out = GrayF32::new(w, h, 0.0);
    out.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, out)| {
            let mut padded = vec![0.0f32; w + 2 * rx];
            for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                let y = (band * ROWS_PER_TASK + i) as isize;
                let col = &mut padded[rx..rx + w];
                col.fill(0.0);
                if sym_y {
                    rows::axpy(col, src_row(y), kernel_y[ry]);
                    for t in 1..=ry {
                        rows::axpy_sym(
                            col,
                            src_row(y - t as isize),
                            src_row(y + t as isize),
                            kernel_y[ry + t],
                        );
                    }
                } else {
                    for (t, &k) in kernel_y.iter().enumerate() {
                        rows::axpy(col, src_row(y + t as isize - ry as isize), k);
                    }
                }
                for j in (0..rx).chain(rx + w..w + 2 * rx) {
                    padded[j] = border
                        .map(j as isize - rx as isize, w)
                        .map_or(0.0, |s| padded[rx + s]);
                }
                if sym_x {
                    rows::axpy(out_row, &padded[rx..rx + w], kernel_x[rx]);
                    for t in 1..=rx {
                        rows::axpy_sym(
                            out_row,
                            &padded[rx - t..rx - t + w],
                            &padded[rx + t..rx + t + w],
                            kernel_x[rx + t],
                        );
                    }
                } else {
                    for (t, &k) in kernel_x.iter().enumerate() {
                        rows::axpy(out_row, &padded[t..t + w], k);
                    }
                }
            }
        });
    Ok(out)
}

fn is_symmetric(k: &[f32]) -> bool {
    k.iter().eq(k.iter().rev())
}

/// Gaussian smoothing with standard deviation `sigma_px` (kernel of [`gaussian_kernel`]).
pub fn gaussian_blur(image: &GrayF32, sigma_px: f64, border: Border) -> Result<GrayF32> {
    let k = gaussian_kernel(sigma_px)?;
    convolve_separable(image, &k, &k, border)
}

/// Gaussian high-pass: `image − gaussian_blur(image, σ)` with the [`Border::Reflect101`]
/// rule. Removes illumination gradients slower than about σ pixels.
pub fn gaussian_high_pass(image: &GrayF32, sigma_px: f64) -> Result<GrayF32> {
    let low = gaussian_blur(image, sigma_px, Border::Reflect101)?;
    let mut out = image.clone();
    for (o, l) in out.as_mut_slice().iter_mut().zip(low.as_slice()) {
        *o -= l;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{assert_close, random_f32};
    use proptest::prelude::*;

    fn naive(image: &GrayF32, k: &[f32], border: Border) -> GrayF32 {
        let r = (k.len() / 2) as isize;
        let (w, h) = image.size();
        GrayF32::from_fn(w, h, |x, y| {
            let mut s = 0.0f64;
            for (j, &ky) in k.iter().enumerate() {
                for (i, &kx) in k.iter().enumerate() {
                    let sx = border.map(x as isize + i as isize - r, w);
                    let sy = border.map(y as isize + j as isize - r, h);
                    if let (Some(sx), Some(sy)) = (sx, sy) {
                        s += f64::from(kx) * f64::from(ky) * f64::from(image[(sx, sy)]);
                    }
                }
            }
            s as f32
        })
    }

    #[test]
    fn kernel_matches_opencv_size_and_sums_to_one() {
        assert_eq!(gaussian_kernel(2.0).expect("valid").len(), 17);
        assert_eq!(gaussian_kernel(0.5).expect("valid").len(), 5);
        let s: f32 = gaussian_kernel(1.3).expect("valid").iter().sum();
        assert!((s - 1.0).abs() < 1e-6);
        assert!(gaussian_kernel(0.0).is_err());
        assert!(gaussian_kernel(f64::NAN).is_err());
    }

    #[test]
    fn constant_image_is_unchanged_and_high_pass_is_zero() {
        let img = GrayF32::new(23, 9, 3.5);
        let b = gaussian_blur(&img, 2.0, Border::Reflect101).expect("valid");
        assert_close(&b, &img, 1e-5);
        let hp = gaussian_high_pass(&img, 2.0).expect("valid");
        assert!(hp.as_slice().iter().all(|v| v.abs() < 1e-5));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn matches_naive_2d_convolution(w in 1usize..40, h in 1usize..40, sigma in 0.3f64..3.0, seed in 0u64.., b in 0usize..3) {
            let border = [Border::Reflect101, Border::Replicate, Border::Zero][b];
            let img = random_f32(w, h, seed);
            let k = gaussian_kernel(sigma).expect("valid");
            let fast = gaussian_blur(&img, sigma, border).expect("valid");
            assert_close(&fast, &naive(&img, &k, border), 1e-5);
        }

        #[test]
        fn asymmetric_kernels_match_naive(w in 1usize..30, h in 1usize..30, seed in 0u64..) {
            let img = random_f32(w, h, seed);
            let k = [0.1f32, 0.5, 0.25, 0.1, 0.05];
            let fast = convolve_separable(&img, &k, &k, Border::Reflect101).expect("valid");
            assert_close(&fast, &naive(&img, &k, Border::Reflect101), 1e-5);
        }
    }
}
