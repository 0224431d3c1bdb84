//! Reading a workflow's input files and writing its outputs: images in the pixel type a
//! pipeline needs, SHA-256 of every input (recorded in every report), glob patterns, stereo
//! pairs from a folder, and output files whose folder is created first.

use std::path::{Path, PathBuf};

use phyllo_image::io::DynImage;
use phyllo_image::{GrayF32, GrayU8, RgbU8};
use serde::Serialize;

use crate::error::{Error, Result, create_parent, write_file};

/// Reads an image as it is stored.
pub fn read_image(path: &Path) -> Result<DynImage> {
    Ok(phyllo_image::io::read(path)?)
}

/// Reads an image as 8-bit gray (RGB is converted with BT.601 weights; 16-bit and float
/// images are scaled to their range).
pub fn read_gray_u8(path: &Path) -> Result<GrayU8> {
    read_image(path).map(|img| gray_u8_of(&img))
}

/// Reads an image as 8-bit RGB (gray replicated into the three channels, converted as in
/// [`read_gray_u8`]).
pub fn read_rgb_u8(path: &Path) -> Result<RgbU8> {
    read_image(path).map(|img| rgb_u8_of(&img))
}

/// Reads an image as f32 gray (RGB by BT.601 weights, values as stored).
pub fn read_gray_f32(path: &Path) -> Result<GrayF32> {
    Ok(phyllo_image::io::read_gray_f32(path)?)
}

/// An image as 8-bit gray: RGB by BT.601 weights, 16-bit and float scaled to their range.
pub fn gray_u8_of(img: &DynImage) -> GrayU8 {
    match img {
        DynImage::GrayU8(g) => g.clone(),
        DynImage::RgbU8(c) => phyllo_image::color::rgb_to_gray(c),
        other => {
            let f = other.to_gray_f32();
            let (lo, hi) = f.finite_range().unwrap_or((0.0, 1.0));
            let scale = if hi > lo { 255.0 / (hi - lo) } else { 1.0 };
            f.to_u8_scaled(scale, -lo * scale)
        }
    }
}

/// An image as 8-bit RGB: RGB as it is, anything else through [`gray_u8_of`].
pub fn rgb_u8_of(img: &DynImage) -> RgbU8 {
    match img {
        DynImage::RgbU8(c) => c.clone(),
        other => gray_u8_of(other).map(|v| [v, v, v]),
    }
}

/// The SHA-256 of a file (hex): the input hash every workflow records.
pub fn file_hash(path: &Path) -> Result<String> {
    Ok(crate::inspect::file_sha256(path)?)
}

/// A path and its SHA-256, as reports record inputs.
pub fn hashed(path: &Path) -> Result<(String, String)> {
    Ok((path.display().to_string(), file_hash(path)?))
}

/// The two images of a pair must have one size; `what` names the rule.
pub fn same_size(
    a: &Path,
    a_size: (usize, usize),
    b: &Path,
    b_size: (usize, usize),
    rule: &'static str,
) -> Result<()> {
    if a_size == b_size {
        return Ok(());
    }
    Err(Error::SizeMismatch {
        a: a.display().to_string(),
        a_size,
        b: b.display().to_string(),
        b_size,
        rule,
    })
}

/// Expands a glob pattern into sorted file paths; `what` names the input in errors.
pub fn expand_glob(pattern: &str, what: &str) -> Result<Vec<PathBuf>> {
    let paths = glob::glob(pattern).map_err(|e| {
        Error::config(
            what,
            format!("'{pattern}' is not a valid glob pattern: {e}"),
        )
    })?;
    let mut paths: Vec<PathBuf> = paths
        .filter_map(std::result::Result::ok)
        .filter(|p| p.is_file())
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(Error::config(what, format!("no files match '{pattern}'")));
    }
    Ok(paths)
}

/// Stereo pairs from paths: LEFT RIGHT [LEFT RIGHT ...], or one folder, whose images with
/// "left" in their names are paired with the same names with "right" (sorted by name).
pub fn stereo_pairs(paths: &[PathBuf]) -> Result<Vec<(PathBuf, PathBuf)>> {
    if let [dir] = paths
        && dir.is_dir()
    {
        let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| Error::io("list", dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        let mut out = Vec::new();
        for p in &names {
            let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if !name.contains("left") {
                continue;
            }
            let right = p.with_file_name(name.replacen("left", "right", 1));
            if !right.is_file() {
                return Err(Error::config(
                    "pairs",
                    format!("{}: no {} beside it", p.display(), right.display()),
                ));
            }
            out.push((p.clone(), right));
        }
        if out.is_empty() {
            return Err(Error::config(
                "pairs",
                format!("{}: no images whose names hold \"left\"", dir.display()),
            ));
        }
        return Ok(out);
    }
    if paths.is_empty() || !paths.len().is_multiple_of(2) {
        return Err(Error::config(
            "pairs",
            format!(
                "give the images as pairs: LEFT RIGHT [LEFT RIGHT ...], or one folder ({} paths given)",
                paths.len()
            ),
        ));
    }
    Ok(paths
        .chunks(2)
        .map(|p| (p[0].clone(), p[1].clone()))
        .collect())
}

/// Writes an image (format from the extension), creating its folder.
pub fn write_image(path: &Path, image: &DynImage) -> Result<()> {
    create_parent(path)?;
    Ok(phyllo_image::io::write(path, image)?)
}

/// Writes an 8-bit RGB image.
pub fn write_rgb(path: &Path, image: &RgbU8) -> Result<()> {
    write_image(path, &DynImage::RgbU8(image.clone()))
}

/// Writes a float map (PFM or TIFF, NaN = unknown).
pub fn write_map(path: &Path, map: &GrayF32) -> Result<()> {
    write_image(path, &DynImage::GrayF32(map.clone()))
}

/// Writes pretty JSON, creating its folder.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    create_parent(path)?;
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Encode {
        what: path.display().to_string(),
        source: Box::new(e),
    })?;
    write_file(path, text)
}

/// Writes a text file, creating its folder.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    create_parent(path)?;
    write_file(path, text)
}

/// `value` as pretty JSON beside `output` (same name, `.json`); returns its path.
pub fn write_sidecar(output: &Path, value: &impl Serialize) -> Result<PathBuf> {
    let side = output.with_extension("json");
    write_json(&side, value)?;
    Ok(side)
}
