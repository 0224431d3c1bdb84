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

/// 3 × 5 pixel glyphs of `0-9 . - e +` (one bit per pixel, rows top to bottom).
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        '+' => [0b000, 0b010, 0b111, 0b010, 0b000],
        'e' => [0b000, 0b111, 0b111, 0b100, 0b111],
        _ => return None,
    })
}

fn draw_text(img: &mut RgbU8, text: &str, x0: usize, y0: usize, scale: usize, color: [u8; 3]) {
    let (w, h) = img.size();
    for (k, c) in text.chars().enumerate() {
        let Some(g) = glyph(c) else { continue };
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (0b100 >> col) == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let (x, y) = (x0 + (k * 4 + col) * scale + dx, y0 + row * scale + dy);
                        if x < w && y < h {
                            img[(x, y)] = color;
                        }
                    }
                }
            }
        }
    }
}

/// Appends a legend below a preview: the colour bar from `range.0` (left) to `range.1`
/// (right) with both values printed, so the colours can be read back as numbers.
pub fn with_legend(preview: &RgbU8, colormap: Colormap, range: (f32, f32)) -> RgbU8 {
    let (w, h) = preview.size();
    let scale = if w >= 600 { 2 } else { 1 };
    let bar_h = 8 * scale;
    let text_h = 7 * scale;
    let mut out = RgbU8::new(w, h + bar_h + text_h + 2 * scale, [255, 255, 255]);
    for y in 0..h {
        out.row_mut(y).copy_from_slice(preview.row(y));
    }
    let margin = 4 * scale;
    let bar_w = w.saturating_sub(2 * margin).max(1);
    for y in h + scale..h + scale + bar_h {
        for x in 0..bar_w {
            let t = x as f32 / (bar_w.max(2) - 1) as f32;
            out[(margin + x, y)] = colormap.color(t);
        }
    }
    let fmt = |v: f32| {
        if v.abs() >= 1e5 || (v != 0.0 && v.abs() < 1e-2) {
            format!("{v:.2e}")
        } else {
            format!("{v:.2}")
        }
    };
    let (lo, hi) = (fmt(range.0), fmt(range.1));
    let ty = h + 2 * scale + bar_h;
    draw_text(&mut out, &lo, margin, ty, scale, [0, 0, 0]);
    let hi_w = hi.chars().count() * 4 * scale;
    draw_text(
        &mut out,
        &hi,
        (margin + bar_w).saturating_sub(hi_w),
        ty,
        scale,
        [0, 0, 0],
    );
    out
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

    #[test]
    fn legend_adds_a_colour_bar_and_numbers() {
        let map = GrayF32::from_fn(64, 20, |x, _| x as f32);
        let (rgb, r) = preview(&map, Colormap::Viridis, None);
        let out = with_legend(&rgb, Colormap::Viridis, r.expect("range"));
        assert_eq!(out.width(), 64);
        assert!(out.height() > 20 + 8);
        // The bar runs from the colour of the minimum to that of the maximum.
        let bar_y = 20 + 4;
        assert_eq!(out[(4, bar_y)], Colormap::Viridis.color(0.0));
        assert_eq!(out[(59, bar_y)], Colormap::Viridis.color(1.0));
        // Some text pixels are black under the bar.
        let text = (bar_y + 6..out.height()).flat_map(|y| (0..64).map(move |x| (x, y)));
        assert!(text.into_iter().any(|(x, y)| out[(x, y)] == [0, 0, 0]));
    }
}

/// How [`convert`] maps values that the output format cannot hold onto 8 bits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mapping {
    /// Viridis colours; unknown (NaN, ±inf) pixels black.
    #[default]
    Viridis,
    /// 8-bit gray.
    Gray,
}

/// An image converted for an output format.
#[derive(Clone, Debug)]
pub struct Converted {
    /// The image in a pixel type the format holds.
    pub image: phyllo_image::io::DynImage,
    /// The value range mapped onto 0..=255, when the values were rescaled.
    pub mapped_range: Option<(f32, f32)>,
    /// The colour map used ("viridis", "gray"), for float maps.
    pub colormap: Option<&'static str>,
}

/// Turns `input` into a pixel type `format` holds, rescaling only when needed: float and
/// 16-bit values that an 8-bit format cannot hold are mapped over `range` (default: their
/// finite minimum and maximum), float maps into colour or gray previews.
pub fn convert(
    input: &phyllo_image::io::DynImage,
    format: phyllo_image::io::Format,
    range: Option<(f32, f32)>,
    mapping: Mapping,
) -> Result<Converted, crate::Error> {
    use phyllo_image::color;
    use phyllo_image::io::{DynImage, Format};
    let plain = |image: DynImage| Converted {
        image,
        mapped_range: None,
        colormap: None,
    };
    let float_preview = |map: &GrayF32| match mapping {
        Mapping::Viridis => {
            let (rgb, r) = preview(map, Colormap::Viridis, range);
            Converted {
                image: DynImage::RgbU8(rgb),
                mapped_range: r,
                colormap: Some("viridis"),
            }
        }
        Mapping::Gray => {
            let (g, r) = to_gray_u8(map, range);
            Converted {
                image: DynImage::GrayU8(g),
                mapped_range: r,
                colormap: Some("gray"),
            }
        }
    };
    let eight_bit_only = matches!(format, Format::Jpeg);
    let holds_16 = matches!(format, Format::Png | Format::Tiff | Format::Pgm);
    let gray_only = matches!(format, Format::Pgm);
    Ok(match (input, format) {
        // Float formats: keep values.
        (DynImage::GrayF32(_) | DynImage::RgbF32(_), Format::Pfm | Format::Tiff) => {
            plain(input.clone())
        }
        (DynImage::RgbU8(i), Format::Pfm) => plain(DynImage::RgbF32(i.map(|p| p.map(f32::from)))),
        (DynImage::RgbU16(i), Format::Pfm) => plain(DynImage::RgbF32(i.map(|p| p.map(f32::from)))),
        (_, Format::Pfm) => plain(DynImage::GrayF32(input.to_gray_f32())),
        // Integer images into formats that hold them.
        (DynImage::GrayU8(_), _) => plain(input.clone()),
        (DynImage::RgbU8(i), _) if gray_only => plain(DynImage::GrayU8(color::rgb_to_gray(i))),
        (DynImage::RgbU8(_), _) => plain(input.clone()),
        (DynImage::GrayU16(_), _) if holds_16 => plain(input.clone()),
        (DynImage::RgbU16(_), _) if holds_16 && !gray_only => plain(input.clone()),
        (DynImage::RgbU16(i), Format::Pgm) => plain(DynImage::GrayU16(
            color::rgb_to_gray_f32(&i.map(|p| p.map(f32::from))).to_u16_scaled(1.0, 0.0),
        )),
        // 16-bit into JPEG: rescale to 8 bits over the range.
        (DynImage::GrayU16(_) | DynImage::RgbU16(_), _) if eight_bit_only => {
            let (g, r) = to_gray_u8(&input.to_gray_f32(), range);
            Converted {
                image: DynImage::GrayU8(g),
                mapped_range: r,
                colormap: None,
            }
        }
        // Float maps into 8-bit formats: a colour-mapped or gray preview.
        (DynImage::GrayF32(i), _) => float_preview(i),
        (DynImage::RgbF32(_), _) => float_preview(&input.to_gray_f32()),
        (other, f) => {
            return Err(crate::Error::Input(format!(
                "cannot convert a {} image to {f}",
                other.pixel_type()
            )));
        }
    })
}
