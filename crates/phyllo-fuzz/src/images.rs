//! The image decoders: PNG, JPEG, TIFF, PGM, PFM (`phyllo_image::io`).
//!
//! Each target decodes the bytes with a [`MAX_PIXELS`](crate::MAX_PIXELS) limit; a decoded
//! image must respect it, and must survive a round trip: encoded again (in its own format when
//! that is lossless, as PNG when it was a JPEG) and decoded, every sample is the same, bit for
//! bit (NaN included).

use std::path::Path;

use phyllo::image::io::{self, DynImage, Format, ReadLimits};

fn decode(data: &[u8], ext: &str) {
    let name = format!("{}.{ext}", crate::INPUT);
    let name = Path::new(&name);
    let limits = ReadLimits {
        max_pixels: crate::MAX_PIXELS,
    };
    let img = match io::decode_bytes(data, name, &limits) {
        Ok(img) => img,
        Err(e) => return crate::assert_names_input(&e.to_string()),
    };
    let (w, h) = img.size();
    assert!(w > 0 && h > 0, "a decoded image of {w} x {h}");
    assert!(
        (w as u64) * (h as u64) <= crate::MAX_PIXELS,
        "a decoded image of {w} x {h} is over the limit of {} pixels",
        crate::MAX_PIXELS
    );
    let Some(format) = Format::from_magic(data) else {
        panic!("decoded an image whose first bytes name no format");
    };
    let again = if format == Format::Jpeg {
        Format::Png
    } else {
        format
    };
    let bytes = io::encode(&img, again, name)
        .unwrap_or_else(|e| panic!("a decoded {} image does not encode: {e}", img.pixel_type()));
    let back = io::decode_bytes(&bytes, name, &limits)
        .unwrap_or_else(|e| panic!("an encoded image does not decode: {e}"));
    assert!(
        same_samples(&img, &back),
        "{again} round trip changed a {} image of {w} x {h}",
        img.pixel_type()
    );
}

/// Same size, pixel type and samples (bit for bit).
pub fn same_samples(a: &DynImage, b: &DynImage) -> bool {
    a.size() == b.size()
        && a.pixel_type() == b.pixel_type()
        && a.samples_f32()
            .iter()
            .zip(b.samples_f32())
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// PNG.
pub fn png(data: &[u8]) {
    decode(data, "png");
}

/// JPEG, with phyllo's marker-structure check before the decoder.
pub fn jpeg(data: &[u8]) {
    decode(data, "jpg");
}

/// TIFF.
pub fn tiff(data: &[u8]) {
    decode(data, "tif");
}

/// PGM.
pub fn pgm(data: &[u8]) {
    decode(data, "pgm");
}

/// PFM.
pub fn pfm(data: &[u8]) {
    decode(data, "pfm");
}
