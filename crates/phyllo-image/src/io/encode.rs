//! Encoding images in memory, and writing them to files.

use std::io::{Cursor, Write};
use std::path::Path;

use super::{DynImage, Format, io_err};
use crate::error::{ImageError, Result};

fn encode_err(path: &Path, format: Format, reason: impl ToString) -> ImageError {
    ImageError::Encode {
        path: path.to_path_buf(),
        format: format.name(),
        reason: reason.to_string(),
    }
}

/// An 8- or 16-bit gray or RGB image encoded as PNG in memory (the bytes [`write`] writes to a
/// `.png` file); `name` names the image in errors.
pub fn encode_png(image: &DynImage, name: &Path) -> Result<Vec<u8>> {
    encode(image, Format::Png, name)
}

/// An image encoded in `format` in memory: the bytes [`write`] writes to a file of that
/// format. `name` names the image in errors.
///
/// Fails with [`ImageError::Encode`] when the format cannot hold the pixel type (f32 as PNG:
/// convert it first, e.g. with `phyllo convert`, which colour-maps float maps).
pub fn encode(image: &DynImage, format: Format, name: &Path) -> Result<Vec<u8>> {
    let cannot = || {
        encode_err(
            name,
            format,
            format!("{} images cannot be stored in {format}", image.pixel_type()),
        )
    };
    let (w, h) = image.size();
    let mut out = Vec::new();
    match format {
        Format::Png | Format::Jpeg => {
            let (bytes, color): (Vec<u8>, image::ExtendedColorType) = match image {
                DynImage::GrayU8(i) => (i.as_slice().to_vec(), image::ExtendedColorType::L8),
                DynImage::RgbU8(i) => (
                    i.as_slice().iter().flatten().copied().collect(),
                    image::ExtendedColorType::Rgb8,
                ),
                DynImage::GrayU16(i) if format == Format::Png => (
                    i.as_slice().iter().flat_map(|v| v.to_ne_bytes()).collect(),
                    image::ExtendedColorType::L16,
                ),
                DynImage::RgbU16(i) if format == Format::Png => (
                    i.as_slice()
                        .iter()
                        .flatten()
                        .flat_map(|v| v.to_ne_bytes())
                        .collect(),
                    image::ExtendedColorType::Rgb16,
                ),
                _ => return Err(cannot()),
            };
            let (w, h) = (
                u32::try_from(w).map_err(|_| cannot())?,
                u32::try_from(h).map_err(|_| cannot())?,
            );
            let res = if format == Format::Png {
                // The image crate takes 16-bit samples in native byte order.
                image::ImageEncoder::write_image(
                    image::codecs::png::PngEncoder::new(&mut out),
                    &bytes,
                    w,
                    h,
                    color,
                )
            } else {
                image::ImageEncoder::write_image(
                    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95),
                    &bytes,
                    w,
                    h,
                    color,
                )
            };
            res.map_err(|e| encode_err(name, format, e))?;
        }
        Format::Tiff => out = encode_tiff(name, image)?,
        Format::Pgm => {
            let header = |maxval: u32| format!("P5\n{w} {h}\n{maxval}\n").into_bytes();
            match image {
                DynImage::GrayU8(i) => {
                    out = header(255);
                    out.extend_from_slice(i.as_slice());
                }
                DynImage::GrayU16(i) => {
                    out = header(65535);
                    out.extend(i.as_slice().iter().flat_map(|v| v.to_be_bytes()));
                }
                _ => return Err(cannot()),
            }
        }
        Format::Pfm => {
            let (magic, rows): (&str, Vec<Vec<f32>>) = match image {
                DynImage::GrayF32(i) => ("Pf", i.rows().map(<[f32]>::to_vec).collect()),
                DynImage::RgbF32(i) => (
                    "PF",
                    i.rows()
                        .map(|r| r.iter().flatten().copied().collect())
                        .collect(),
                ),
                _ => return Err(cannot()),
            };
            out = format!("{magic}\n{w} {h}\n-1\n").into_bytes();
            // Middlebury's convention: the bottom row first.
            for row in rows.iter().rev() {
                out.extend(row.iter().flat_map(|v| v.to_le_bytes()));
            }
        }
    }
    Ok(out)
}

/// Writes an image in the format named by the extension of `path` (the bytes of [`encode`]),
/// and syncs the file.
///
/// Fails with [`ImageError::Encode`] when the format cannot hold the pixel type (f32 as PNG:
/// convert it first, e.g. with `phyllo convert`, which colour-maps float maps).
pub fn write(path: impl AsRef<Path>, image: &DynImage) -> Result<()> {
    let path = path.as_ref();
    let Some(format) = Format::from_extension(path) else {
        return Err(ImageError::Unsupported {
            path: path.to_path_buf(),
            reason: "unknown extension (use .png, .jpg, .tif, .pgm or .pfm)".into(),
        });
    };
    let bytes = encode(image, format, path)?;
    let mut file = std::fs::File::create(path).map_err(io_err(path))?;
    file.write_all(&bytes).map_err(io_err(path))?;
    file.sync_all().map_err(io_err(path))
}

fn encode_tiff(path: &Path, image: &DynImage) -> Result<Vec<u8>> {
    use tiff::encoder::{TiffEncoder, colortype as ct};
    let ee = |e: tiff::TiffError| encode_err(path, Format::Tiff, e);
    let (w, h) = image.size();
    let (w, h) = (
        u32::try_from(w).map_err(|_| encode_err(path, Format::Tiff, "width too large"))?,
        u32::try_from(h).map_err(|_| encode_err(path, Format::Tiff, "height too large"))?,
    );
    let mut out = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut out).map_err(ee)?;
        match image {
            DynImage::GrayU8(i) => enc.write_image::<ct::Gray8>(w, h, i.as_slice()),
            DynImage::GrayU16(i) => enc.write_image::<ct::Gray16>(w, h, i.as_slice()),
            DynImage::GrayF32(i) => enc.write_image::<ct::Gray32Float>(w, h, i.as_slice()),
            DynImage::RgbU8(i) => enc.write_image::<ct::RGB8>(
                w,
                h,
                &i.as_slice().iter().flatten().copied().collect::<Vec<_>>(),
            ),
            DynImage::RgbU16(i) => enc.write_image::<ct::RGB16>(
                w,
                h,
                &i.as_slice().iter().flatten().copied().collect::<Vec<_>>(),
            ),
            DynImage::RgbF32(i) => enc.write_image::<ct::RGB32Float>(
                w,
                h,
                &i.as_slice().iter().flatten().copied().collect::<Vec<_>>(),
            ),
        }
        .map_err(ee)?;
    }
    Ok(out.into_inner())
}
