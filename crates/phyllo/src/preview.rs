//! 8-bit previews of float maps: a value range mapped linearly onto a colour map.

use phyllo_image::{GrayF32, GrayU8, RgbU8};

/// A colour map for previews.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Colormap {
    /// Perceptually uniform, colour-blind safe (van der Walt & Smith's viridis for matplotlib),
    /// dark blue (low) to yellow (high).
    #[default]
    Viridis,
    /// Black (low) to white (high).
    Gray,
}

/// Viridis at nine equally spaced positions (matplotlib's published values); interpolated
/// linearly between them.
const VIRIDIS: [[u8; 3]; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2D, 0x7B],
    [0x3B, 0x52, 0x8B],
    [0x2C, 0x72, 0x8E],
    [0x21, 0x90, 0x8C],
    [0x27, 0xAD, 0x81],
    [0x5D, 0xC8, 0x63],
    [0xAA, 0xDC, 0x32],
    [0xFD, 0xE7, 0x25],
];

impl Colormap {
    /// The colour of `t ∈ [0, 1]` (clamped).
    pub fn color(self, t: f32) -> [u8; 3] {
        let t = t.clamp(0.0, 1.0);
        match self {
            Self::Gray => {
                let v = (t * 255.0).round() as u8;
                [v, v, v]
            }
            Self::Viridis => {
                let pos = t * (VIRIDIS.len() - 1) as f32;
                let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
                let f = pos - i as f32;
                let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
                std::array::from_fn(|c| {
                    (f32::from(a[c]) + f * (f32::from(b[c]) - f32::from(a[c]))).round() as u8
                })
            }
        }
    }
}

/// The finite range of `map`, or `range` if given. `None` when no pixel is finite.
fn effective_range(map: &GrayF32, range: Option<(f32, f32)>) -> Option<(f32, f32)> {
    range.or_else(|| map.finite_range())
}

fn normalise(v: f32, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }
}

/// Colour-maps `map` over `range` (default: its finite minimum and maximum). Non-finite
/// pixels (unknown) are black. Returns the preview and the range used.
pub fn preview(
    map: &GrayF32,
    colormap: Colormap,
    range: Option<(f32, f32)>,
) -> (RgbU8, Option<(f32, f32)>) {
    let range = effective_range(map, range);
    let rgb = map.map(|v| match range {
        Some(r) if v.is_finite() => colormap.color(normalise(v, r)),
        _ => [0, 0, 0],
    });
    (rgb, range)
}

/// Maps `map` linearly onto 0..=255 over `range` (default: its finite range); non-finite
/// pixels become 0. Returns the gray image and the range used.
pub fn to_gray_u8(map: &GrayF32, range: Option<(f32, f32)>) -> (GrayU8, Option<(f32, f32)>) {
    let range = effective_range(map, range);
    let gray = map.map(|v| match range {
        Some(r) if v.is_finite() => (normalise(v, r).clamp(0.0, 1.0) * 255.0).round() as u8,
        _ => 0,
    });
    (gray, range)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_of_the_maps() {
        assert_eq!(Colormap::Viridis.color(0.0), VIRIDIS[0]);
        assert_eq!(Colormap::Viridis.color(1.0), VIRIDIS[8]);
        assert_eq!(Colormap::Viridis.color(0.5), VIRIDIS[4]);
        assert_eq!(Colormap::Gray.color(2.0), [255; 3]);
        let map = GrayF32::from_vec(3, 1, vec![10.0, 20.0, f32::INFINITY]).expect("size");
        let (g, r) = to_gray_u8(&map, None);
        assert_eq!((g.as_slice(), r), (&[0u8, 255, 0][..], Some((10.0, 20.0))));
        let (g, _) = to_gray_u8(&map, Some((0.0, 40.0)));
        assert_eq!(g.as_slice(), &[64, 128, 0]);
    }
}
