//! Foliage masks from HSV thresholds (the seed's §5.1).

use phyllo_image::filter::morphology::{Element, close_mask, open_mask};
use phyllo_image::{Mask, RgbU8};

/// HSV bounds (H in degrees, S and V in [0, 1]) and the morphological clean-up.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FoliageParams {
    /// Hue range (degrees, inclusive).
    pub hue_deg: (f32, f32),
    /// Saturation range (0–1, inclusive).
    pub saturation: (f32, f32),
    /// Value range (0–1, inclusive).
    pub value: (f32, f32),
    /// Radius (px) of the disc for the binary opening (removes specks); 0: none.
    pub open_radius_px: usize,
    /// Radius (px) of the disc for the binary closing (fills pinholes); 0: none.
    pub close_radius_px: usize,
}

impl Default for FoliageParams {
    /// The seed's bounds: H 49°–169°, S 19.6 %–100 %, V 13.7 %–100 % (50/255 and 35/255 of
    /// the full scale), opening and closing with a disc of radius 2.
    fn default() -> Self {
        Self {
            hue_deg: (49.0, 169.0),
            saturation: (0.196, 1.0),
            value: (0.137, 1.0),
            open_radius_px: 2,
            close_radius_px: 2,
        }
    }
}

/// The foliage mask of an RGB image.
pub fn foliage_mask(image: &RgbU8, p: &FoliageParams) -> Mask {
    let hsv = phyllo_image::color::rgb_to_hsv(image);
    let inside = |v: f32, (lo, hi): (f32, f32)| v >= lo && v <= hi;
    let mut mask =
        hsv.map(|[h, s, v]| inside(h, p.hue_deg) && inside(s, p.saturation) && inside(v, p.value));
    if p.open_radius_px > 0 {
        mask = open_mask(
            &mask,
            Element::Disc {
                radius_px: p.open_radius_px,
            },
        );
    }
    if p.close_radius_px > 0 {
        mask = close_mask(
            &mask,
            Element::Disc {
                radius_px: p.close_radius_px,
            },
        );
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn green_is_foliage_soil_and_sky_are_not() {
        let img = RgbU8::from_fn(40, 20, |x, _| match x / 10 {
            0 => [60, 140, 40],   // leaf green, H ≈ 105°
            1 => [120, 90, 60],   // soil, H ≈ 30°
            2 => [20, 25, 20],    // dark shadow, V < 13.7 %
            _ => [150, 170, 220], // sky, H ≈ 223°
        });
        let m = foliage_mask(&img, &FoliageParams::default());
        assert!(m[(5, 10)] && !m[(15, 10)] && !m[(25, 10)] && !m[(35, 10)]);
        // A single green speck is opened away.
        let mut speck = RgbU8::new(30, 30, [120, 90, 60]);
        speck[(15, 15)] = [60, 140, 40];
        assert_eq!(foliage_mask(&speck, &FoliageParams::default()).count(), 0);
    }
}
