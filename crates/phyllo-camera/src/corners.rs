//! Sub-pixel refinement of chessboard corners.
//!
//! At an ideal corner q of a chessboard, the image gradient g at every nearby pixel p is
//! orthogonal to p − q (on the edges the gradient is across the edge through q; in flat
//! squares it vanishes). So q solves Σ w·g gᵀ q = Σ w·g gᵀ p over a window, with Gaussian
//! weights w (Förstner & Gülch 1987; the method of OpenCV's `cornerSubPix`). Iterated from
//! an initial guess until the step is below 1e-4 px. On anti-aliased synthetic corners the
//! error is 0.02–0.05 px, depending on the sub-pixel phase (bilinear interpolation of the
//! window); the chessboard test of phyllo-synth measures 0.04 px RMS.

use nalgebra::{Matrix2, Vector2};
use phyllo_image::GrayF32;

/// Refines a corner near `guess` (px) in `image`, using the gradients within `radius_px` of
/// the current estimate. `None` if the window leaves the image, the gradients are degenerate
/// (no corner), or the estimate wanders more than `radius_px` from the guess.
pub fn refine_corner(image: &GrayF32, guess: (f64, f64), radius_px: usize) -> Option<(f64, f64)> {
    let r = radius_px.max(2) as i64;
    let sigma = r as f64 / 2.0;
    // The patch holds the window plus one pixel for the central differences.
    let side = (2 * r + 3) as usize;
    let weights: Vec<f64> = (-r..=r)
        .flat_map(|dy| {
            (-r..=r).map(move |dx| (-((dx * dx + dy * dy) as f64) / (2.0 * sigma * sigma)).exp())
        })
        .collect();
    let mut patch = vec![0.0f64; side * side];
    let (w, h) = image.size();
    let (cols, rows) = (w as f64, h as f64);
    let data = image.as_slice();
    let (mut cu, mut cv) = guess;
    for _ in 0..30 {
        // Samples on a grid centred exactly on the current estimate (bilinear interpolation),
        // so the window is symmetric about it and the estimate is unbiased.
        let (x0, y0) = (cu - (r + 1) as f64, cv - (r + 1) as f64);
        if x0 < 0.0
            || y0 < 0.0
            || x0 + (side - 1) as f64 >= cols - 1.0
            || y0 + (side - 1) as f64 >= rows - 1.0
        {
            return None;
        }
        let (ix, iy) = (x0.floor() as usize, y0.floor() as usize);
        let (fx, fy) = (x0 - ix as f64, y0 - iy as f64);
        let (w00, w10, w01, w11) = (
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        );
        for py in 0..side {
            let top = &data[(iy + py) * w + ix..];
            let bottom = &data[(iy + py + 1) * w + ix..];
            for px in 0..side {
                patch[py * side + px] = w00 * f64::from(top[px])
                    + w10 * f64::from(top[px + 1])
                    + w01 * f64::from(bottom[px])
                    + w11 * f64::from(bottom[px + 1]);
            }
        }
        let mut a = Matrix2::<f64>::zeros();
        let mut rhs = Vector2::<f64>::zeros();
        let mut k = 0;
        for dy in -r..=r {
            let py = (dy + r + 1) as usize;
            for dx in -r..=r {
                let px = (dx + r + 1) as usize;
                let gx = (patch[py * side + px + 1] - patch[py * side + px - 1]) / 2.0;
                let gy = (patch[(py + 1) * side + px] - patch[(py - 1) * side + px]) / 2.0;
                let wgt = weights[k];
                k += 1;
                let (gxx, gxy, gyy) = (wgt * gx * gx, wgt * gx * gy, wgt * gy * gy);
                let (qx, qy) = (cu + dx as f64, cv + dy as f64);
                a[(0, 0)] += gxx;
                a[(0, 1)] += gxy;
                a[(1, 1)] += gyy;
                rhs.x += gxx * qx + gxy * qy;
                rhs.y += gxy * qx + gyy * qy;
            }
        }
        a[(1, 0)] = a[(0, 1)];
        // A corner needs gradients in two directions: both eigenvalues well above zero.
        let det = a.determinant();
        let tr = a.trace();
        if det.is_nan() || det <= 1e-9 * tr * tr {
            return None;
        }
        let q = a.lu().solve(&rhs)?;
        let step = (q.x - cu).hypot(q.y - cv);
        (cu, cv) = (q.x, q.y);
        if (cu - guess.0).hypot(cv - guess.1) > r as f64 {
            return None;
        }
        if step < 1e-4 {
            break;
        }
    }
    Some((cu, cv))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An anti-aliased checker corner at (qx, qy): area coverage by 16×16 supersampling.
    fn corner_image(qx: f64, qy: f64) -> GrayF32 {
        GrayF32::from_fn(40, 40, |x, y| {
            let mut s = 0.0;
            for j in 0..16 {
                for i in 0..16 {
                    let u = x as f64 - 0.5 + (i as f64 + 0.5) / 16.0 - qx;
                    let v = y as f64 - 0.5 + (j as f64 + 0.5) / 16.0 - qy;
                    s += if (u > 0.0) == (v > 0.0) { 200.0 } else { 30.0 };
                }
            }
            (s / 256.0) as f32
        })
    }

    #[test]
    fn finds_a_corner_within_six_hundredths_of_a_pixel() {
        for (qx, qy) in [(21.77, 18.12), (20.45, 19.3), (19.3, 20.45)] {
            let img = phyllo_image::filter::gaussian::gaussian_blur(
                &corner_image(qx, qy),
                1.5,
                phyllo_image::filter::Border::Reflect101,
            )
            .expect("blur");
            let (u, v) =
                refine_corner(&img, (qx.round() + 1.0, qy.round() - 1.0), 5).expect("corner");
            assert!(
                (u - qx).abs() < 0.06 && (v - qy).abs() < 0.06,
                "({u}, {v}) vs ({qx}, {qy})"
            );
        }
        // A flat image has no corner.
        assert!(refine_corner(&GrayF32::new(40, 40, 7.0), (20.0, 20.0), 5).is_none());
        // Too close to the border for the window.
        assert!(refine_corner(&corner_image(20.0, 20.0), (2.0, 2.0), 5).is_none());
    }
}
