//! Helpers shared by the unit tests: seeded random images and tolerant comparison.

use crate::image::{GrayF32, Image, Mask};

pub(crate) use crate::rng::SplitMix64 as SplitMix;

/// Uniform random values on [0, 1).
pub(crate) fn random_f32(w: usize, h: usize, seed: u64) -> GrayF32 {
    let mut r = SplitMix(seed);
    Image::from_fn(w, h, |_, _| r.uniform_f32())
}

/// Random values on [0, 1) with a share `nan_share` of NaN.
pub(crate) fn random_f32_with_nan(w: usize, h: usize, seed: u64, nan_share: f32) -> GrayF32 {
    let mut r = SplitMix(seed);
    Image::from_fn(w, h, |_, _| {
        if r.uniform_f32() < nan_share {
            f32::NAN
        } else {
            r.uniform_f32()
        }
    })
}

/// Random mask with foreground share `p`.
pub(crate) fn random_mask(w: usize, h: usize, seed: u64, p: f32) -> Mask {
    let mut r = SplitMix(seed);
    Image::from_fn(w, h, |_, _| r.uniform_f32() < p)
}

/// Asserts `|a − b| ≤ rel · max(|b|, 1)` for every pixel, and NaN exactly where `b` is NaN.
#[track_caller]
pub(crate) fn assert_close(a: &GrayF32, b: &GrayF32, rel: f32) {
    assert_eq!(a.size(), b.size(), "sizes differ");
    for (i, (&x, &y)) in a.as_slice().iter().zip(b.as_slice()).enumerate() {
        let (px, py) = (i % a.width(), i / a.width());
        if y.is_nan() || x.is_nan() {
            assert!(x.is_nan() && y.is_nan(), "pixel ({px}, {py}): {x} vs {y}");
            continue;
        }
        if y.is_infinite() {
            assert_eq!(x, y, "pixel ({px}, {py})");
            continue;
        }
        assert!(
            (x - y).abs() <= rel * y.abs().max(1.0),
            "pixel ({px}, {py}): {x} vs {y}"
        );
    }
}

/// The non-NaN values of `image` under the disc of `radius` (dx² + dy² ≤ r²) around `(x, y)`,
/// clipped to the image: what the naive disc filters reduce.
pub(crate) fn disc_values(image: &GrayF32, x: usize, y: usize, radius: usize) -> Vec<f32> {
    let (w, h) = image.size();
    let r = radius as isize;
    let mut v = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            let (sx, sy) = (x as isize + dx, y as isize + dy);
            if dx * dx + dy * dy <= r * r
                && (0..w as isize).contains(&sx)
                && (0..h as isize).contains(&sy)
            {
                let p = image[(sx as usize, sy as usize)];
                if !p.is_nan() {
                    v.push(p);
                }
            }
        }
    }
    v
}
