//! What is in an image file: size, pixel type, value range, unknown pixels, content hash.

use std::path::Path;

use phyllo_image::io::{self, DynImage, Format};
use sha2::{Digest, Sha256};

/// A summary of one image file, as `phyllo info` prints it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ImageSummary {
    /// The file as given.
    pub path: String,
    /// Format recognised from the file's first bytes.
    pub format: String,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixel type, e.g. `"gray u8"`, `"rgb u16"`, `"gray f32"`.
    pub pixel_type: String,
    /// Channels per pixel.
    pub channels: usize,
    /// Smallest finite sample (over all channels), if any.
    pub min: Option<f64>,
    /// Largest finite sample, if any.
    pub max: Option<f64>,
    /// Mean of the finite samples, if any.
    pub mean: Option<f64>,
    /// Share of pixels that are unknown (any channel NaN or ±inf); 0 for integer images.
    pub unknown_share: f64,
    /// Size of the file in bytes.
    pub file_bytes: u64,
    /// SHA-256 of the file's bytes, hex: the input hash phyllo records with every result.
    pub sha256: String,
}

fn hex_sha256(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// SHA-256 of a file's bytes, as lower-case hex.
pub fn file_sha256(path: &Path) -> Result<String, phyllo_image::ImageError> {
    let bytes = std::fs::read(path).map_err(|source| phyllo_image::ImageError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(hex_sha256(&bytes))
}

/// Reads `path` once, hashes and decodes it, and summarises it.
pub fn summarize(path: &Path) -> Result<ImageSummary, phyllo_image::ImageError> {
    let bytes = std::fs::read(path).map_err(|source| phyllo_image::ImageError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let image = io::decode_bytes(&bytes, path, &io::ReadLimits::default())?;
    let format = Format::from_magic(&bytes)
        .map_or("unknown", Format::name)
        .to_string();
    Ok(summarize_image(
        &image,
        path,
        format,
        bytes.len() as u64,
        hex_sha256(&bytes),
    ))
}

fn summarize_image(
    image: &DynImage,
    path: &Path,
    format: String,
    file_bytes: u64,
    sha256: String,
) -> ImageSummary {
    let (width, height) = image.size();
    let channels = image.channels();
    let samples = image.samples_f32();
    let (mut lo, mut hi, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, 0usize);
    let mut unknown = 0usize;
    for px in samples.chunks_exact(channels) {
        if px.iter().any(|v| !v.is_finite()) {
            unknown += 1;
        }
        for &v in px.iter().filter(|v| v.is_finite()) {
            let v = f64::from(v);
            lo = lo.min(v);
            hi = hi.max(v);
            sum += v;
            n += 1;
        }
    }
    ImageSummary {
        path: path.display().to_string(),
        format,
        width,
        height,
        pixel_type: image.pixel_type().to_string(),
        channels,
        min: (n > 0).then_some(lo),
        max: (n > 0).then_some(hi),
        mean: (n > 0).then(|| sum / n as f64),
        unknown_share: unknown as f64 / (width * height).max(1) as f64,
        file_bytes,
        sha256,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use phyllo_image::GrayF32;

    #[test]
    fn counts_unknown_pixels_and_finite_range() {
        let dir = std::env::temp_dir().join(format!("phyllo-inspect-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let p = dir.join("d.pfm");
        let map = GrayF32::from_vec(4, 1, vec![1.0, f32::INFINITY, 3.0, f32::NAN]).expect("size");
        io::write(&p, &DynImage::GrayF32(map)).expect("write");
        let s = summarize(&p).expect("summary");
        assert_eq!(
            (s.width, s.height, s.format.as_str(), s.pixel_type.as_str()),
            (4, 1, "PFM", "gray f32")
        );
        assert_eq!(
            (s.min, s.max, s.mean, s.unknown_share),
            (Some(1.0), Some(3.0), Some(2.0), 0.5)
        );
        assert_eq!(s.sha256.len(), 64);
        assert_eq!(s.sha256, file_sha256(&p).expect("hash"));
        let _ = std::fs::remove_dir_all(dir);
    }
}
