//! Reading and writing images: PNG, JPEG, TIFF, PGM and PFM.
//!
//! The format of a file being read is recognised from its first bytes, not its name; the
//! format of a file being written comes from its extension. Every decoder reads the header
//! first and checks `width × height` against [`ReadLimits`] before it allocates the pixel
//! buffer, so a forged header (a 100000×100000 PNG) costs nothing. A corrupt or truncated file
//! is an [`ImageError`] that names the file.
//!
//! | format | read | write |
//! |---|---|---|
//! | PNG | gray/RGB, 8 and 16 bit (alpha dropped, palettes expanded) | gray/RGB 8 and 16 bit |
//! | JPEG | gray/RGB 8 bit | gray/RGB 8 bit (quality 95) |
//! | TIFF | gray/RGB 8 and 16 bit, gray/RGB f32 (uncompressed, LZW, Deflate, PackBits) | same, uncompressed |
//! | PGM | P5 (binary) and P2 (ASCII), maxval up to 65535 | P5 |
//! | PFM | `Pf` (gray) and `PF` (RGB), either byte order | little-endian |
//!
//! PFM follows Middlebury's convention: rows are stored bottom-to-top (they are flipped on read
//! and write so row 0 is the top row in memory), the scale field is negative for little-endian
//! data, and `+inf` marks unknown disparities. Values are kept as stored; use
//! [`Image::unknown_to_nan`](crate::Image::unknown_to_nan) for phyllo's NaN convention.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek};
use std::path::Path;

use image::ImageDecoder;

use crate::error::{ImageError, Result};
use crate::image::{GrayF32, Image};

mod encode;

pub use encode::{encode, encode_png, write};

/// Limits checked before any pixel buffer is allocated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReadLimits {
    /// Largest accepted `width × height`. Default: 2²⁸ (268 megapixels, e.g. 16384 × 16384),
    /// far above the 8-megapixel DSLR images of the seed and large mosaics.
    pub max_pixels: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self {
            max_pixels: 1 << 28,
        }
    }
}

/// The file formats phyllo reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// Portable Network Graphics.
    Png,
    /// JPEG (JFIF).
    Jpeg,
    /// Tagged Image File Format.
    Tiff,
    /// Portable Gray Map.
    Pgm,
    /// Portable Float Map.
    Pfm,
}

impl Format {
    /// Short upper-case name (`"PNG"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Png => "PNG",
            Self::Jpeg => "JPEG",
            Self::Tiff => "TIFF",
            Self::Pgm => "PGM",
            Self::Pfm => "PFM",
        }
    }

    /// The format named by a path's extension (case-insensitive), if phyllo knows it.
    pub fn from_extension(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "png" => Self::Png,
            "jpg" | "jpeg" => Self::Jpeg,
            "tif" | "tiff" => Self::Tiff,
            "pgm" => Self::Pgm,
            "pfm" => Self::Pfm,
            _ => return None,
        })
    }

    /// The format recognised from the first bytes of a file.
    pub fn from_magic(head: &[u8]) -> Option<Self> {
        Some(match head {
            [0x89, b'P', b'N', b'G', ..] => Self::Png,
            [0xFF, 0xD8, 0xFF, ..] => Self::Jpeg,
            [b'I', b'I', 42, 0, ..]
            | [b'M', b'M', 0, 42, ..]
            | [b'I', b'I', 43, 0, ..]
            | [b'M', b'M', 0, 43, ..] => Self::Tiff,
            [b'P', b'5' | b'2', ..] => Self::Pgm,
            [b'P', b'f' | b'F', ..] => Self::Pfm,
            _ => return None,
        })
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An image of any pixel type phyllo reads.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum DynImage {
    /// Gray, 8 bit.
    GrayU8(Image<u8>),
    /// Gray, 16 bit.
    GrayU16(Image<u16>),
    /// Gray, 32-bit float.
    GrayF32(Image<f32>),
    /// RGB, 8 bit per channel.
    RgbU8(Image<[u8; 3]>),
    /// RGB, 16 bit per channel.
    RgbU16(Image<[u16; 3]>),
    /// RGB, 32-bit float per channel.
    RgbF32(Image<[f32; 3]>),
}

impl DynImage {
    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        match self {
            Self::GrayU8(i) => i.size(),
            Self::GrayU16(i) => i.size(),
            Self::GrayF32(i) => i.size(),
            Self::RgbU8(i) => i.size(),
            Self::RgbU16(i) => i.size(),
            Self::RgbF32(i) => i.size(),
        }
    }

    /// Pixel type as text: `"gray u8"`, `"rgb f32"`, ….
    pub fn pixel_type(&self) -> &'static str {
        match self {
            Self::GrayU8(_) => "gray u8",
            Self::GrayU16(_) => "gray u16",
            Self::GrayF32(_) => "gray f32",
            Self::RgbU8(_) => "rgb u8",
            Self::RgbU16(_) => "rgb u16",
            Self::RgbF32(_) => "rgb f32",
        }
    }

    /// Number of channels (1 or 3).
    pub fn channels(&self) -> usize {
        match self {
            Self::GrayU8(_) | Self::GrayU16(_) | Self::GrayF32(_) => 1,
            _ => 3,
        }
    }

    /// The image as gray `f32`, values unscaled (RGB through [`crate::color::rgb_to_gray_f32`]).
    pub fn to_gray_f32(&self) -> GrayF32 {
        match self {
            Self::GrayU8(i) => i.to_f32(),
            Self::GrayU16(i) => i.to_f32(),
            Self::GrayF32(i) => i.clone(),
            Self::RgbU8(i) => crate::color::rgb_to_gray_f32(&i.map(|p| p.map(f32::from))),
            Self::RgbU16(i) => crate::color::rgb_to_gray_f32(&i.map(|p| p.map(f32::from))),
            Self::RgbF32(i) => crate::color::rgb_to_gray_f32(i),
        }
    }

    /// All samples as `f32`, channel-interleaved (for statistics).
    pub fn samples_f32(&self) -> Vec<f32> {
        match self {
            Self::GrayU8(i) => i.as_slice().iter().map(|&v| f32::from(v)).collect(),
            Self::GrayU16(i) => i.as_slice().iter().map(|&v| f32::from(v)).collect(),
            Self::GrayF32(i) => i.as_slice().to_vec(),
            Self::RgbU8(i) => i
                .as_slice()
                .iter()
                .flatten()
                .map(|&v| f32::from(v))
                .collect(),
            Self::RgbU16(i) => i
                .as_slice()
                .iter()
                .flatten()
                .map(|&v| f32::from(v))
                .collect(),
            Self::RgbF32(i) => i.as_slice().iter().flatten().copied().collect(),
        }
    }
}

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ImageError + '_ {
    move |source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn decode_err(path: &Path, format: Format, reason: impl ToString) -> ImageError {
    ImageError::Decode {
        path: path.to_path_buf(),
        format: format.name(),
        reason: reason.to_string(),
    }
}

fn check_size(path: &Path, width: u64, height: u64, limits: &ReadLimits) -> Result<(usize, usize)> {
    if width == 0 || height == 0 {
        return Err(ImageError::ZeroSized {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    let pixels = width.saturating_mul(height);
    if pixels > limits.max_pixels {
        return Err(ImageError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            limit_pixels: limits.max_pixels,
        });
    }
    Ok((width as usize, height as usize))
}

/// Reads an image with the default [`ReadLimits`].
pub fn read(path: impl AsRef<Path>) -> Result<DynImage> {
    read_with_limits(path, &ReadLimits::default())
}

/// Reads an image, refusing headers that declare more than `limits.max_pixels` pixels.
pub fn read_with_limits(path: impl AsRef<Path>, limits: &ReadLimits) -> Result<DynImage> {
    let path = path.as_ref();
    let file = File::open(path).map_err(io_err(path))?;
    decode_from(BufReader::new(file), path, limits)
}

/// Decodes an image held in memory (a file read once to be hashed too, a database blob).
/// `name` stands for the source in error messages.
pub fn decode_bytes(bytes: &[u8], name: &Path, limits: &ReadLimits) -> Result<DynImage> {
    decode_from(std::io::Cursor::new(bytes), name, limits)
}

fn decode_from<R: BufRead + Seek>(
    mut reader: R,
    path: &Path,
    limits: &ReadLimits,
) -> Result<DynImage> {
    let head = reader.fill_buf().map_err(io_err(path))?;
    if head.is_empty() {
        return Err(ImageError::Decode {
            path: path.to_path_buf(),
            format: "image",
            reason: "the file is empty".into(),
        });
    }
    let Some(format) = Format::from_magic(head) else {
        return Err(ImageError::Unsupported {
            path: path.to_path_buf(),
            reason: "not a PNG, JPEG, TIFF, PGM or PFM file (unrecognised first bytes)".into(),
        });
    };
    match format {
        Format::Png => read_with_image_crate(path, reader, format, limits),
        Format::Jpeg => {
            // The JPEG decoder fills missing data with gray instead of failing, so the marker
            // structure is checked first: a truncated file never reaches its EOI marker.
            let mut bytes = Vec::new();
            reader.read_to_end(&mut bytes).map_err(io_err(path))?;
            check_jpeg_structure(&bytes).map_err(|reason| decode_err(path, format, reason))?;
            read_with_image_crate(path, std::io::Cursor::new(bytes), format, limits)
        }
        Format::Tiff => read_tiff(path, reader, limits),
        Format::Pgm => read_pgm(path, reader, limits),
        Format::Pfm => read_pfm_from(path, reader, limits).map(|(img, _)| img),
    }
}

/// Reads a gray image as `f32` (values unscaled: an 8-bit 200 becomes 200.0; RGB is converted
/// with [`crate::color::rgb_to_gray_f32`]).
pub fn read_gray_f32(path: impl AsRef<Path>) -> Result<GrayF32> {
    read(path).map(|d| d.to_gray_f32())
}

/// Reads a mask: any gray or RGB image, foreground where the (gray) value is not zero.
pub fn read_mask(path: impl AsRef<Path>) -> Result<crate::Mask> {
    read(path).map(|d| d.to_gray_f32().map(|v| v != 0.0))
}

/// Walks the JPEG marker segments (ITU-T T.81 Annex B) and checks that the entropy-coded
/// data ends in an EOI marker.
/// The widest and tallest JPEG read (65535 less the 7 its decoder adds when it counts
/// 8-pixel blocks).
const MAX_JPEG_SIDE: u16 = u16::MAX - 7;

fn check_jpeg_structure(bytes: &[u8]) -> std::result::Result<(), String> {
    let truncated = || "truncated: the file ends before its end-of-image marker".to_string();
    let mut i = 2; // after SOI
    loop {
        // Fill bytes 0xFF may precede a marker.
        while bytes.get(i) == Some(&0xFF) && bytes.get(i + 1) == Some(&0xFF) {
            i += 1;
        }
        match (bytes.get(i), bytes.get(i + 1)) {
            (Some(0xFF), Some(&m)) => {
                i += 2;
                match m {
                    0xD9 => return Ok(()),
                    0x01 | 0xD0..=0xD7 => continue,
                    _ => {
                        let len = match (bytes.get(i), bytes.get(i + 1)) {
                            (Some(&a), Some(&b)) => usize::from(u16::from_be_bytes([a, b])),
                            _ => return Err(truncated()),
                        };
                        if len < 2 {
                            return Err(format!(
                                "marker segment 0x{m:02X} has invalid length {len}"
                            ));
                        }
                        // Start of frame (SOF0–SOF15 but DHT, JPG, DAC): P, Y, X. zune-jpeg
                        // rounds sizes up to whole 8-pixel blocks in 16-bit arithmetic, which
                        // overflows above 65528 (found by the fuzz target image_jpeg).
                        if matches!(m, 0xC0..=0xCF)
                            && !matches!(m, 0xC4 | 0xC8 | 0xCC)
                            && let Some(sof) = bytes.get(i + 2..i + 7)
                        {
                            let height = u16::from_be_bytes([sof[1], sof[2]]);
                            let width = u16::from_be_bytes([sof[3], sof[4]]);
                            if width > MAX_JPEG_SIDE || height > MAX_JPEG_SIDE {
                                return Err(format!(
                                    "a frame of {width} x {height} pixels: JPEG images wider \
                                     or taller than {MAX_JPEG_SIDE} are not read"
                                ));
                            }
                        }
                        i += len;
                        if i > bytes.len() {
                            return Err(truncated());
                        }
                        if m == 0xDA {
                            // Entropy-coded data: runs until a marker that is not a stuffed
                            // 0xFF00 or a restart marker.
                            loop {
                                match (bytes.get(i), bytes.get(i + 1)) {
                                    (Some(0xFF), Some(0x00 | 0xD0..=0xD7 | 0xFF)) => i += 1,
                                    (Some(0xFF), Some(_)) => break,
                                    (Some(_), _) => i += 1,
                                    (None, _) => return Err(truncated()),
                                }
                            }
                        }
                    }
                }
            }
            (None, _) | (Some(0xFF), None) => return Err(truncated()),
            (Some(&b), _) => return Err(format!("expected a marker at byte {i}, found 0x{b:02X}")),
        }
    }
}

fn read_with_image_crate<R: BufRead + Seek>(
    path: &Path,
    reader: R,
    format: Format,
    limits: &ReadLimits,
) -> Result<DynImage> {
    let de = |e: image::ImageError| decode_err(path, format, e);
    let mut lim = image::Limits::default();
    lim.max_alloc = Some(limits.max_pixels.saturating_mul(8));
    let decoder: Box<dyn ImageDecoder> = match format {
        Format::Png => {
            Box::new(image::codecs::png::PngDecoder::with_limits(reader, lim).map_err(de)?)
        }
        _ => {
            let mut d = image::codecs::jpeg::JpegDecoder::new(reader).map_err(de)?;
            d.set_limits(lim).map_err(de)?;
            Box::new(d)
        }
    };
    let (w, h) = decoder.dimensions();
    let (width, height) = check_size(path, u64::from(w), u64::from(h), limits)?;
    let color = decoder.color_type();
    let bytes = usize::try_from(decoder.total_bytes())
        .map_err(|_| decode_err(path, format, "image too large"))?;
    let mut buf = vec![0u8; bytes];
    decoder.read_image_boxed(&mut buf).map_err(de)?;
    use image::ColorType as C;
    let u16s = |buf: &[u8]| -> Vec<u16> {
        buf.chunks_exact(2)
            .map(|c| u16::from_ne_bytes([c[0], c[1]]))
            .collect()
    };
    let out = match color {
        C::L8 => DynImage::GrayU8(Image::from_vec(width, height, buf)?),
        C::La8 => DynImage::GrayU8(Image::from_vec(
            width,
            height,
            buf.iter().step_by(2).copied().collect(),
        )?),
        C::Rgb8 => DynImage::RgbU8(Image::from_vec(
            width,
            height,
            buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        )?),
        C::Rgba8 => DynImage::RgbU8(Image::from_vec(
            width,
            height,
            buf.chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect(),
        )?),
        C::L16 => DynImage::GrayU16(Image::from_vec(width, height, u16s(&buf))?),
        C::La16 => DynImage::GrayU16(Image::from_vec(
            width,
            height,
            u16s(&buf).into_iter().step_by(2).collect(),
        )?),
        C::Rgb16 | C::Rgba16 => {
            let ch = if color == C::Rgb16 { 3 } else { 4 };
            let v = u16s(&buf);
            DynImage::RgbU16(Image::from_vec(
                width,
                height,
                v.chunks_exact(ch).map(|c| [c[0], c[1], c[2]]).collect(),
            )?)
        }
        other => {
            return Err(ImageError::Unsupported {
                path: path.to_path_buf(),
                reason: format!("{format} pixel layout {other:?}"),
            });
        }
    };
    Ok(out)
}

fn rgb<T: Copy>(v: Vec<T>) -> Vec<[T; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// The most values a tag of the first IFD may hold (4 Mi: strip offsets of 4 Mi rows).
const MAX_TIFF_TAG_VALUES: u64 = 1 << 22;

/// Checks the first IFD of a TIFF (TIFF 6.0 §2, BigTIFF) before the decoder reads it: every
/// tag's values must fit in the file, and no tag may hold more than [`MAX_TIFF_TAG_VALUES`].
/// The `tiff` decoder reserves memory for a tag's declared count while it opens the file,
/// before its limits apply, so a forged count in a 100-byte file cost 256 MiB (found by the
/// fuzz target image_tiff). Leaves the reader at the start.
fn check_tiff_ifd<R: Read + Seek>(r: &mut R) -> std::result::Result<(), String> {
    let io = |e: std::io::Error| e.to_string();
    let len = r.seek(std::io::SeekFrom::End(0)).map_err(io)?;
    r.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
    let mut head = [0u8; 16];
    let got = r.read(&mut head).map_err(io)?;
    let little = head[0] == b'I';
    let u16_at = |b: &[u8]| {
        let a = [b[0], b[1]];
        if little {
            u16::from_le_bytes(a)
        } else {
            u16::from_be_bytes(a)
        }
    };
    let u32_at = |b: &[u8]| {
        let a = [b[0], b[1], b[2], b[3]];
        if little {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        }
    };
    let u64_at = |b: &[u8]| {
        let mut a = [0u8; 8];
        a.copy_from_slice(&b[..8]);
        if little {
            u64::from_le_bytes(a)
        } else {
            u64::from_be_bytes(a)
        }
    };
    let truncated = || "truncated: the file ends inside its header".to_string();
    if got < 8 {
        return Err(truncated());
    }
    let big = u16_at(&head[2..]) == 43;
    let (ifd, entry_len, count_len) = if big {
        if got < 16 {
            return Err(truncated());
        }
        (u64_at(&head[8..]), 20u64, 8u64)
    } else {
        (u64::from(u32_at(&head[4..])), 12, 2)
    };
    if ifd.saturating_add(count_len) > len {
        return Err(format!(
            "the first IFD at byte {ifd} lies outside the file of {len} bytes"
        ));
    }
    r.seek(std::io::SeekFrom::Start(ifd)).map_err(io)?;
    let mut b = [0u8; 8];
    r.read_exact(&mut b[..count_len as usize]).map_err(io)?;
    let entries = if big {
        u64_at(&b)
    } else {
        u64::from(u16_at(&b))
    };
    if entries.saturating_mul(entry_len) > len - ifd - count_len {
        return Err(format!(
            "the first IFD declares {entries} entries, more than the file holds"
        ));
    }
    let mut e = [0u8; 20];
    for _ in 0..entries {
        r.read_exact(&mut e[..entry_len as usize]).map_err(io)?;
        let (tag, ty) = (u16_at(&e), u16_at(&e[2..]));
        let count = if big {
            u64_at(&e[4..])
        } else {
            u64::from(u32_at(&e[4..]))
        };
        let size: u64 = match ty {
            3 | 8 => 2,
            4 | 9 | 11 | 13 => 4,
            5 | 10 | 12 | 16 | 17 | 18 => 8,
            _ => 1,
        };
        if count > MAX_TIFF_TAG_VALUES || count.saturating_mul(size) > len {
            return Err(format!(
                "tag {tag} declares {count} values, more than the file of {len} bytes can hold"
            ));
        }
    }
    r.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
    Ok(())
}

fn read_tiff<R: Read + Seek>(path: &Path, mut reader: R, limits: &ReadLimits) -> Result<DynImage> {
    use tiff::ColorType as C;
    use tiff::decoder::DecodingResult as D;
    let de = |e: tiff::TiffError| decode_err(path, Format::Tiff, e);
    let mut tl = tiff::decoder::Limits::default();
    tl.decoding_buffer_size =
        usize::try_from(limits.max_pixels.saturating_mul(12)).unwrap_or(usize::MAX);
    check_tiff_ifd(&mut reader).map_err(|reason| decode_err(path, Format::Tiff, reason))?;
    let mut dec = tiff::decoder::Decoder::new(reader)
        .map_err(de)?
        .with_limits(tl);
    let (w, h) = dec.dimensions().map_err(de)?;
    let (width, height) = check_size(path, u64::from(w), u64::from(h), limits)?;
    let color = dec.colortype().map_err(de)?;
    let data = dec.read_image().map_err(de)?;
    let unsupported = || ImageError::Unsupported {
        path: path.to_path_buf(),
        reason: format!("TIFF pixel layout {color:?} (phyllo reads gray/RGB 8/16-bit and f32)"),
    };
    Ok(match (color, data) {
        (C::Gray(8), D::U8(v)) => DynImage::GrayU8(Image::from_vec(width, height, v)?),
        (C::Gray(16), D::U16(v)) => DynImage::GrayU16(Image::from_vec(width, height, v)?),
        (C::Gray(32), D::F32(v)) => DynImage::GrayF32(Image::from_vec(width, height, v)?),
        (C::RGB(8), D::U8(v)) => DynImage::RgbU8(Image::from_vec(width, height, rgb(v))?),
        (C::RGB(16), D::U16(v)) => DynImage::RgbU16(Image::from_vec(width, height, rgb(v))?),
        (C::RGB(32), D::F32(v)) => DynImage::RgbF32(Image::from_vec(width, height, rgb(v))?),
        _ => return Err(unsupported()),
    })
    .map_err(|e| match e {
        ImageError::BufferLength { .. } => decode_err(
            path,
            Format::Tiff,
            "pixel data does not match the declared size",
        ),
        other => other,
    })
}

/// Maximum header length of PGM and PFM files (including comments), in bytes.
const MAX_NETPBM_HEADER_BYTES: usize = 4096;

/// Reads whitespace-separated header tokens of a Netpbm-style file, skipping `#` comments.
struct HeaderReader<'p, R> {
    reader: R,
    path: &'p Path,
    format: Format,
    consumed: usize,
}

impl<R: BufRead> HeaderReader<'_, R> {
    fn byte(&mut self) -> Result<Option<u8>> {
        if self.consumed >= MAX_NETPBM_HEADER_BYTES {
            return Err(decode_err(
                self.path,
                self.format,
                format!("header longer than {MAX_NETPBM_HEADER_BYTES} bytes"),
            ));
        }
        let mut b = [0u8; 1];
        match self.reader.read(&mut b).map_err(io_err(self.path))? {
            0 => Ok(None),
            _ => {
                self.consumed += 1;
                Ok(Some(b[0]))
            }
        }
    }

    /// The next token; the single whitespace byte after it is consumed.
    fn token(&mut self, what: &str) -> Result<String> {
        let mut tok = Vec::new();
        loop {
            let Some(b) = self.byte()? else {
                if tok.is_empty() {
                    return Err(decode_err(
                        self.path,
                        self.format,
                        format!("header ends before the {what}"),
                    ));
                }
                break;
            };
            if b == b'#' && tok.is_empty() {
                while let Some(c) = self.byte()? {
                    if c == b'\n' || c == b'\r' {
                        break;
                    }
                }
            } else if b.is_ascii_whitespace() {
                if !tok.is_empty() {
                    break;
                }
            } else {
                tok.push(b);
                if tok.len() > 64 {
                    return Err(decode_err(
                        self.path,
                        self.format,
                        format!("{what} field is too long"),
                    ));
                }
            }
        }
        String::from_utf8(tok)
            .map_err(|_| decode_err(self.path, self.format, format!("{what} is not text")))
    }

    fn number<T: std::str::FromStr>(&mut self, what: &str) -> Result<T> {
        let t = self.token(what)?;
        t.parse().map_err(|_| {
            decode_err(
                self.path,
                self.format,
                format!("{what} {t:?} is not a valid number"),
            )
        })
    }
}

fn read_exact_pixels<R: Read>(
    path: &Path,
    format: Format,
    reader: &mut R,
    buf: &mut [u8],
) -> Result<()> {
    reader.read_exact(buf).map_err(|e| match e.kind() {
        std::io::ErrorKind::UnexpectedEof => decode_err(
            path,
            format,
            format!(
                "truncated: pixel data shorter than the {} bytes the header declares",
                buf.len()
            ),
        ),
        _ => ImageError::Io {
            path: path.to_path_buf(),
            source: e,
        },
    })
}

fn read_pgm<R: BufRead>(path: &Path, reader: R, limits: &ReadLimits) -> Result<DynImage> {
    let mut hr = HeaderReader {
        reader,
        path,
        format: Format::Pgm,
        consumed: 0,
    };
    let magic = hr.token("magic number")?;
    let width: u64 = hr.number("width")?;
    let height: u64 = hr.number("height")?;
    let maxval: u32 = hr.number("maxval")?;
    if maxval == 0 || maxval > 65535 {
        return Err(decode_err(
            path,
            Format::Pgm,
            format!("maxval {maxval} outside 1..=65535"),
        ));
    }
    let (w, h) = check_size(path, width, height, limits)?;
    let n = w * h;
    let wide = maxval > 255;
    if magic == "P5" {
        let mut reader = hr.reader;
        let mut buf = vec![0u8; if wide { 2 * n } else { n }];
        read_exact_pixels(path, Format::Pgm, &mut reader, &mut buf)?;
        if wide {
            let v = buf
                .chunks_exact(2)
                .map(|c| u16::from_be_bytes([c[0], c[1]]))
                .collect();
            Ok(DynImage::GrayU16(Image::from_vec(w, h, v)?))
        } else {
            Ok(DynImage::GrayU8(Image::from_vec(w, h, buf)?))
        }
    } else if magic == "P2" {
        // ASCII samples: read them without the header length limit.
        hr.consumed = 0;
        let mut v: Vec<u16> = Vec::with_capacity(n);
        for _ in 0..n {
            hr.consumed = 0;
            let s: u32 = hr.number("sample").map_err(|_| {
                decode_err(
                    path,
                    Format::Pgm,
                    format!(
                        "truncated or invalid: expected {n} ASCII samples, found {}",
                        v.len()
                    ),
                )
            })?;
            if s > maxval {
                return Err(decode_err(
                    path,
                    Format::Pgm,
                    format!("sample {s} exceeds maxval {maxval}"),
                ));
            }
            v.push(s as u16);
        }
        if wide {
            Ok(DynImage::GrayU16(Image::from_vec(w, h, v)?))
        } else {
            Ok(DynImage::GrayU8(Image::from_vec(
                w,
                h,
                v.into_iter().map(|s| s as u8).collect(),
            )?))
        }
    } else {
        Err(decode_err(
            path,
            Format::Pgm,
            format!("magic {magic:?} is not P5 or P2"),
        ))
    }
}

/// Byte order of the samples of a PFM file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    /// Negative scale field.
    LittleEndian,
    /// Positive scale field.
    BigEndian,
}

fn read_pfm_from<R: BufRead>(
    path: &Path,
    reader: R,
    limits: &ReadLimits,
) -> Result<(DynImage, f32)> {
    let mut hr = HeaderReader {
        reader,
        path,
        format: Format::Pfm,
        consumed: 0,
    };
    let magic = hr.token("magic number")?;
    let channels = match magic.as_str() {
        "Pf" => 1,
        "PF" => 3,
        _ => {
            return Err(decode_err(
                path,
                Format::Pfm,
                format!("magic {magic:?} is not Pf or PF"),
            ));
        }
    };
    let width: u64 = hr.number("width")?;
    let height: u64 = hr.number("height")?;
    let scale: f32 = hr.number("scale")?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(decode_err(
            path,
            Format::Pfm,
            format!("scale {scale} must be finite and non-zero"),
        ));
    }
    let order = if scale < 0.0 {
        ByteOrder::LittleEndian
    } else {
        ByteOrder::BigEndian
    };
    let (w, h) = check_size(path, width, height, limits)?;
    let mut reader = hr.reader;
    let mut buf = vec![0u8; w * h * channels * 4];
    read_exact_pixels(path, Format::Pfm, &mut reader, &mut buf)?;
    let row_len = w * channels;
    let mut samples = Vec::with_capacity(w * h * channels);
    // Stored bottom-to-top: the last stored row is the top row.
    for y in (0..h).rev() {
        let row = &buf[y * row_len * 4..(y + 1) * row_len * 4];
        samples.extend(row.chunks_exact(4).map(|c| {
            let b = [c[0], c[1], c[2], c[3]];
            match order {
                ByteOrder::LittleEndian => f32::from_le_bytes(b),
                ByteOrder::BigEndian => f32::from_be_bytes(b),
            }
        }));
    }
    let img = if channels == 1 {
        DynImage::GrayF32(Image::from_vec(w, h, samples)?)
    } else {
        DynImage::RgbF32(Image::from_vec(
            w,
            h,
            samples
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
        )?)
    };
    Ok((img, scale.abs()))
}

/// Reads a gray PFM file (a disparity or depth map) with the default limits.
///
/// Values are returned as stored, `+inf` included; see [`Image::unknown_to_nan`].
pub fn read_pfm(path: impl AsRef<Path>) -> Result<GrayF32> {
    let path = path.as_ref();
    let file = File::open(path).map_err(io_err(path))?;
    match read_pfm_from(path, BufReader::new(file), &ReadLimits::default())?.0 {
        DynImage::GrayF32(img) => Ok(img),
        _ => Err(ImageError::Unsupported {
            path: path.to_path_buf(),
            reason: "expected a gray (Pf) PFM, found colour (PF)".into(),
        }),
    }
}

impl GrayF32 {
    /// Replaces `+inf` and `-inf` (Middlebury's "unknown") by NaN (phyllo's "invalid").
    pub fn unknown_to_nan(mut self) -> Self {
        for v in self.as_mut_slice() {
            if v.is_infinite() {
                *v = f32::NAN;
            }
        }
        self
    }

    /// Replaces NaN by `+inf`, the "unknown" value of Middlebury's PFM files.
    pub fn nan_to_unknown(mut self) -> Self {
        for v in self.as_mut_slice() {
            if v.is_nan() {
                *v = f32::INFINITY;
            }
        }
        self
    }
}

/// Reads a whole file, refusing one larger than `max_bytes` (checked from its size before
/// anything is read, and again while reading, for files that grow or have no size).
pub fn read_file_limited(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    let file = File::open(path)?;
    let too_large = |len: u64| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("the file holds {len} bytes or more, over the {max_bytes} this reader accepts"),
        )
    };
    let declared = file.metadata()?.len();
    if declared > max_bytes {
        return Err(too_large(declared));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(declared).unwrap_or(0));
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_file_limited`] for text: the bytes must be UTF-8 (the error says at which byte they
/// are not).
pub fn read_text_limited(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    String::from_utf8(read_file_limited(path, max_bytes)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}
