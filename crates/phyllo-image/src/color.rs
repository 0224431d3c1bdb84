//! Colour conversions: RGB → gray, RGB ↔ HSV.
//!
//! Gray uses the ITU-R BT.601 luma weights (0.299, 0.587, 0.114), as OpenCV's
//! `cvtColor(…, COLOR_RGB2GRAY)`. HSV follows Smith (1978): hue in degrees on [0°, 360°),
//! saturation and value on [0, 1], with value = max(R, G, B) / 255 for 8-bit input. The
//! seed's foliage bounds (§5.1: H 49°–169°, S 19.6 %–100 %, V 13.7 %–100 %) are in this space.

use crate::image::{GrayF32, GrayU8, Image, RgbU8};

/// BT.601 luma weights of R, G and B.
pub const LUMA_WEIGHTS: [f32; 3] = [0.299, 0.587, 0.114];

/// RGB (u8) → gray (u8), rounded to nearest.
pub fn rgb_to_gray(image: &RgbU8) -> GrayU8 {
    image.map(|[r, g, b]| {
        let v = LUMA_WEIGHTS[0] * f32::from(r)
            + LUMA_WEIGHTS[1] * f32::from(g)
            + LUMA_WEIGHTS[2] * f32::from(b);
        v.round().clamp(0.0, 255.0) as u8
    })
}

/// RGB (any scale, as f32) → gray f32 on the same scale.
pub fn rgb_to_gray_f32(image: &Image<[f32; 3]>) -> GrayF32 {
    image.map(|[r, g, b]| LUMA_WEIGHTS[0] * r + LUMA_WEIGHTS[1] * g + LUMA_WEIGHTS[2] * b)
}

/// One RGB pixel with channels on [0, 1] → `[h_deg, s, v]`.
///
/// Gray pixels (R = G = B) have hue 0 and saturation 0.
pub fn rgb_to_hsv_pixel([r, g, b]: [f32; 3]) -> [f32; 3] {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let s = if max > 0.0 { delta / max } else { 0.0 };
    let h = if delta <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / delta)
    } else if max == g {
        60.0 * ((b - r) / delta) + 120.0
    } else {
        60.0 * ((r - g) / delta) + 240.0
    };
    let h = if h < 0.0 { h + 360.0 } else { h };
    [if h >= 360.0 { h - 360.0 } else { h }, s, max]
}

/// One HSV pixel `[h_deg, s, v]` → RGB with channels on [0, 1]. Hue is taken modulo 360°.
pub fn hsv_to_rgb_pixel([h, s, v]: [f32; 3]) -> [f32; 3] {
    let h = h.rem_euclid(360.0) / 60.0;
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let m = v - c;
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [r + m, g + m, b + m]
}

/// RGB (u8) → HSV image `[h_deg, s, v]`.
pub fn rgb_to_hsv(image: &RgbU8) -> Image<[f32; 3]> {
    image.map(|p| rgb_to_hsv_pixel(p.map(|c| f32::from(c) / 255.0)))
}

/// HSV image `[h_deg, s, v]` → RGB (u8), rounded to nearest.
pub fn hsv_to_rgb(image: &Image<[f32; 3]>) -> RgbU8 {
    image.map(|p| hsv_to_rgb_pixel(p).map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn known_colours() {
        let hsv = |r, g, b| rgb_to_hsv_pixel([r, g, b]);
        assert_eq!(hsv(1.0, 0.0, 0.0), [0.0, 1.0, 1.0]);
        assert_eq!(hsv(0.0, 1.0, 0.0), [120.0, 1.0, 1.0]);
        assert_eq!(hsv(0.0, 0.0, 1.0), [240.0, 1.0, 1.0]);
        assert_eq!(hsv(0.5, 0.5, 0.5), [0.0, 0.0, 0.5]);
        let [h, s, v] = hsv(1.0, 0.0, 0.5);
        assert!((h - 330.0).abs() < 1e-4 && s == 1.0 && v == 1.0);
        let gray = rgb_to_gray(&Image::new(1, 1, [255, 255, 255]));
        assert_eq!(gray.as_slice(), &[255]);
        let gray = rgb_to_gray(&Image::new(1, 1, [10, 200, 30]));
        assert_eq!(
            gray.as_slice(),
            &[(0.299f32 * 10.0 + 0.587 * 200.0 + 0.114 * 30.0).round() as u8]
        );
    }

    proptest! {
        #[test]
        fn hsv_round_trip_is_exact_for_u8(r in 0u8.., g in 0u8.., b in 0u8..) {
            let img = Image::new(1, 1, [r, g, b]);
            let hsv = rgb_to_hsv(&img);
            let [h, s, v] = hsv.as_slice()[0];
            prop_assert!((0.0..360.0).contains(&h) && (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&v));
            prop_assert_eq!(hsv_to_rgb(&hsv).as_slice()[0], [r, g, b]);
        }
    }
}
