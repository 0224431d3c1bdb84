//! Resampling: bilinear sampling, remapping through coordinate maps, small rotations.
//!
//! Coordinates are OpenCV's: the centre of pixel `(x, y)` is at `(x, y)`, so an image of width
//! `w` spans `[−0.5, w − 0.5]`. A point inside that span is interpolated bilinearly from the
//! four nearest pixel centres, with edge pixels replicated in the outer half pixel; a point
//! outside gets the caller's `fill` value (NaN for maps). NaN propagates through interpolation.

use rayon::prelude::*;

use crate::error::Result;
use crate::image::{GrayF32, Image, Pixel};

/// Pixel types that can be interpolated.
pub trait Interpolate: Pixel {
    /// `(1−fy)·((1−fx)·a + fx·b) + fy·((1−fx)·c + fx·d)` for `a=(x0,y0)`, `b=(x1,y0)`,
    /// `c=(x0,y1)`, `d=(x1,y1)`; integer types round to nearest.
    fn bilinear(a: Self, b: Self, c: Self, d: Self, fx: f32, fy: f32) -> Self;
}

#[inline]
fn lerp2(a: f32, b: f32, c: f32, d: f32, fx: f32, fy: f32) -> f32 {
    let top = a + fx * (b - a);
    let bottom = c + fx * (d - c);
    top + fy * (bottom - top)
}

impl Interpolate for f32 {
    fn bilinear(a: Self, b: Self, c: Self, d: Self, fx: f32, fy: f32) -> Self {
        lerp2(a, b, c, d, fx, fy)
    }
}
impl Interpolate for u8 {
    fn bilinear(a: Self, b: Self, c: Self, d: Self, fx: f32, fy: f32) -> Self {
        lerp2(a.into(), b.into(), c.into(), d.into(), fx, fy)
            .round()
            .clamp(0.0, 255.0) as u8
    }
}
impl Interpolate for u16 {
    fn bilinear(a: Self, b: Self, c: Self, d: Self, fx: f32, fy: f32) -> Self {
        lerp2(a.into(), b.into(), c.into(), d.into(), fx, fy)
            .round()
            .clamp(0.0, 65535.0) as u16
    }
}
impl Interpolate for [u8; 3] {
    fn bilinear(a: Self, b: Self, c: Self, d: Self, fx: f32, fy: f32) -> Self {
        std::array::from_fn(|i| u8::bilinear(a[i], b[i], c[i], d[i], fx, fy))
    }
}
impl Interpolate for [f32; 3] {
    fn bilinear(a: Self, b: Self, c: Self, d: Self, fx: f32, fy: f32) -> Self {
        std::array::from_fn(|i| lerp2(a[i], b[i], c[i], d[i], fx, fy))
    }
}

/// The bilinear value at `(x, y)`, or `None` outside `[−0.5, w − 0.5] × [−0.5, h − 0.5]` (and
/// for non-finite coordinates).
pub fn sample_bilinear<T: Interpolate>(image: &Image<T>, x: f32, y: f32) -> Option<T> {
    let (w, h) = image.size();
    let (wf, hf) = (w as f32, h as f32);
    if !(x >= -0.5 && x <= wf - 0.5 && y >= -0.5 && y <= hf - 0.5) {
        return None;
    }
    let xc = x.clamp(0.0, wf - 1.0);
    let yc = y.clamp(0.0, hf - 1.0);
    let (x0, y0) = (xc.floor() as usize, yc.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (xc - x0 as f32, yc - y0 as f32);
    let d = image.as_slice();
    Some(T::bilinear(
        d[y0 * w + x0],
        d[y0 * w + x1],
        d[y1 * w + x0],
        d[y1 * w + x1],
        fx,
        fy,
    ))
}

/// `out(x, y) = image(map_x(x, y), map_y(x, y))` by [`sample_bilinear`], `fill` outside.
///
/// The output has the size of the maps, which must match each other.
pub fn remap<T: Interpolate>(
    image: &Image<T>,
    map_x: &GrayF32,
    map_y: &GrayF32,
    fill: T,
) -> Result<Image<T>> {
    map_x.check_same_size(map_y, "x and y remap tables")?;
    let (w, h) = map_x.size();
    let mut out = Image::new(w, h, fill);
    if w == 0 {
        return Ok(out);
    }
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            for ((o, &mx), &my) in row.iter_mut().zip(map_x.row(y)).zip(map_y.row(y)) {
                *o = sample_bilinear(image, mx, my).unwrap_or(fill);
            }
        });
    Ok(out)
}

/// Rotates the image by `angle_deg` about its centre `((w − 1)/2, (h − 1)/2)`, keeping its size.
///
/// A positive angle turns the content counter-clockwise as displayed (x right, y down), as
/// OpenCV's `getRotationMatrix2D`: the content at offset `(u, v)` from the centre moves to
/// `(u cos θ + v sin θ, −u sin θ + v cos θ)`. The seed aligns scan lines with the stage motion
/// by rotating both images of a pair by −0.09° (§5.4). Pixels whose source lies outside the
/// image get `fill`.
pub fn rotate_about_centre<T: Interpolate>(image: &Image<T>, angle_deg: f64, fill: T) -> Image<T> {
    let (w, h) = image.size();
    let mut out = Image::new(w, h, fill);
    if w == 0 {
        return out;
    }
    let (s, c) = angle_deg.to_radians().sin_cos();
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let (wf, hf) = (w as f64, h as f64);
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            let v = y as f64 - cy;
            // Source of pixel (x, y) (inverse of the forward rotation above); it moves by (c, s)
            // per output pixel along the row.
            let sx0 = cx - cx * c - v * s;
            let sy0 = cy - cx * s + v * c;
            for (x, o) in row.iter_mut().enumerate() {
                let sx = sx0 + x as f64 * c;
                let sy = sy0 + x as f64 * s;
                if sx >= 0.0 && sy >= 0.0 && sx < wf - 1.0 && sy < hf - 1.0 {
                    // Interior: all four neighbours exist, no clamping needed.
                    let (x0, y0) = (sx as usize, sy as usize);
                    let (fx, fy) = ((sx - x0 as f64) as f32, (sy - y0 as f64) as f32);
                    let d = image.as_slice();
                    let i = y0 * w + x0;
                    *o = T::bilinear(d[i], d[i + 1], d[i + w], d[i + w + 1], fx, fy);
                } else {
                    *o = sample_bilinear(image, sx as f32, sy as f32).unwrap_or(fill);
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::random_f32;
    use proptest::prelude::*;

    #[test]
    fn samples_pixel_centres_and_midpoints() {
        let img = GrayF32::from_fn(3, 2, |x, y| (x + 10 * y) as f32);
        assert_eq!(sample_bilinear(&img, 1.0, 1.0), Some(11.0));
        assert_eq!(sample_bilinear(&img, 0.5, 0.5), Some(5.5));
        assert_eq!(sample_bilinear(&img, -0.5, 0.0), Some(0.0));
        assert_eq!(sample_bilinear(&img, 2.5, 1.5), Some(12.0));
        assert_eq!(sample_bilinear(&img, -0.6, 0.0), None);
        assert_eq!(sample_bilinear(&img, f32::NAN, 0.0), None);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn remap_identity_and_shift(w in 2usize..30, h in 2usize..30, seed in 0u64.., dx in -3i32..3) {
            let img = random_f32(w, h, seed);
            let mx = GrayF32::from_fn(w, h, |x, _| (x as i32 + dx) as f32);
            let my = GrayF32::from_fn(w, h, |_, y| y as f32);
            let out = remap(&img, &mx, &my, f32::NAN).expect("same size");
            for y in 0..h {
                for x in 0..w {
                    let sx = x as i32 + dx;
                    let want = if (0..w as i32).contains(&sx) { img[(sx as usize, y)] } else { f32::NAN };
                    let got = out[(x, y)];
                    prop_assert!(got == want || (got.is_nan() && want.is_nan()));
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn rotation_matches_per_pixel_formula(w in 1usize..40, h in 1usize..40, seed in 0u64.., angle in -30.0f64..30.0) {
            let img = random_f32(w, h, seed);
            let fast = rotate_about_centre(&img, angle, f32::NAN);
            let (s, c) = angle.to_radians().sin_cos();
            let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
            for y in 0..h {
                for x in 0..w {
                    let (u, v) = (x as f64 - cx, y as f64 - cy);
                    let (sx, sy) = (cx + u * c - v * s, cy + u * s + v * c);
                    let want = sample_bilinear(&img, sx as f32, sy as f32).unwrap_or(f32::NAN);
                    let got = fast[(x, y)];
                    // Within rounding of the sampling domain's edge, in or out may differ.
                    let near = |p: f64, n: usize| (p + 0.5).abs() < 1e-4 || (p - (n as f64 - 0.5)).abs() < 1e-4;
                    let edge = near(sx, w) || near(sy, h);
                    prop_assert!((got - want).abs() <= 1e-5 || (got.is_nan() && want.is_nan()) || edge, "({x},{y}): {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn rotation_moves_a_point_counter_clockwise() {
        // A bright dot right of the centre moves up (toward smaller y) for a positive angle.
        let (w, h) = (101usize, 101usize);
        let mut img = GrayF32::new(w, h, 0.0);
        img[(80, 50)] = 1.0;
        let rot = rotate_about_centre(&img, 90.0, f32::NAN);
        assert!((rot[(50, 20)] - 1.0).abs() < 1e-5, "{}", rot[(50, 20)]);
        let small = rotate_about_centre(&img, -0.09, f32::NAN);
        let total: f32 = small.as_slice().iter().filter(|v| v.is_finite()).sum();
        assert!((total - 1.0).abs() < 1e-4);
        // The rotation by −0.09° moves the dot 30 px right of centre down by 30·sin(0.09°) px.
        let (mut sy, mut m) = (0.0f32, 0.0f32);
        for y in 45..56 {
            for x in 75..86 {
                sy += small[(x, y)] * y as f32;
                m += small[(x, y)];
            }
        }
        assert!((sy / m - (50.0 + 30.0 * 0.09f32.to_radians().sin())).abs() < 1e-3);
        let id = rotate_about_centre(&img, 0.0, f32::NAN);
        assert_eq!(id, img);
    }
}
