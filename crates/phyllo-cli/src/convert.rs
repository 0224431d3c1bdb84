//! `phyllo convert`: any supported format to any other.

use anyhow::{Context, Result, bail};
use phyllo::image::io::{self, DynImage, Format};
use phyllo::image::{GrayF32, color};
use phyllo::preview::{self, Colormap};

use crate::cli::{ColormapArg, ConvertArgs};

/// What a conversion did, for the summary.
#[derive(Debug, serde::Serialize)]
struct Summary {
    input: String,
    output: String,
    width: usize,
    height: usize,
    input_type: &'static str,
    output_type: &'static str,
    /// Value range mapped onto 0..=255, when the values were rescaled.
    mapped_range: Option<(f32, f32)>,
    colormap: Option<&'static str>,
}

pub fn run(args: &ConvertArgs, json: bool) -> Result<()> {
    let Some(format) = Format::from_extension(&args.output) else {
        bail!(
            "{}: unknown output extension (use .png, .jpg, .tif, .pgm or .pfm)",
            args.output.display()
        );
    };
    let mut input = io::read(&args.input)
        .with_context(|| format!("cannot read the input image {}", args.input.display()))?;
    if args.inf_to_nan {
        input = match input {
            DynImage::GrayF32(i) => DynImage::GrayF32(i.unknown_to_nan()),
            other => other,
        };
    }
    let (output, mapped_range, colormap) = adapt(&input, format, args)?;
    io::write(&args.output, &output)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    let (width, height) = output.size();
    let summary = Summary {
        input: args.input.display().to_string(),
        output: args.output.display().to_string(),
        width,
        height,
        input_type: input.pixel_type(),
        output_type: output.pixel_type(),
        mapped_range,
        colormap,
    };
    tracing::info!(?summary, "converted");
    crate::info::emit(&summary, json, || {
        let mut s = format!(
            "wrote {} ({width}x{height} {})",
            summary.output, summary.output_type
        );
        if let Some((lo, hi)) = mapped_range {
            s += &format!(", {} over [{lo}, {hi}]", colormap.unwrap_or("gray"));
        }
        s
    })
}

type Adapted = (DynImage, Option<(f32, f32)>, Option<&'static str>);

/// Turns the input into a pixel type the output format holds, rescaling only when needed.
fn adapt(input: &DynImage, format: Format, args: &ConvertArgs) -> Result<Adapted> {
    let eight_bit_only = matches!(format, Format::Jpeg);
    let holds_16 = matches!(format, Format::Png | Format::Tiff | Format::Pgm);
    let gray_only = matches!(format, Format::Pgm);
    Ok(match (input, format) {
        // Float formats: keep values.
        (DynImage::GrayF32(_) | DynImage::RgbF32(_), Format::Pfm | Format::Tiff) => {
            (input.clone(), None, None)
        }
        (DynImage::RgbU8(i), Format::Pfm) => {
            (DynImage::RgbF32(i.map(|p| p.map(f32::from))), None, None)
        }
        (DynImage::RgbU16(i), Format::Pfm) => {
            (DynImage::RgbF32(i.map(|p| p.map(f32::from))), None, None)
        }
        (_, Format::Pfm) => (DynImage::GrayF32(input.to_gray_f32()), None, None),
        // Integer images into formats that hold them.
        (DynImage::GrayU8(_), _) => (input.clone(), None, None),
        (DynImage::RgbU8(i), _) if gray_only => {
            (DynImage::GrayU8(color::rgb_to_gray(i)), None, None)
        }
        (DynImage::RgbU8(_), _) => (input.clone(), None, None),
        (DynImage::GrayU16(_), _) if holds_16 => (input.clone(), None, None),
        (DynImage::RgbU16(_), _) if holds_16 && !gray_only => (input.clone(), None, None),
        (DynImage::RgbU16(i), Format::Pgm) => (
            DynImage::GrayU16(
                color::rgb_to_gray_f32(&i.map(|p| p.map(f32::from))).to_u16_scaled(1.0, 0.0),
            ),
            None,
            None,
        ),
        // 16-bit into JPEG: rescale to 8 bits over the range.
        (DynImage::GrayU16(_) | DynImage::RgbU16(_), _) if eight_bit_only => {
            let (g, r) = preview::to_gray_u8(&input.to_gray_f32(), args.range);
            (DynImage::GrayU8(g), r, None)
        }
        // Float maps into 8-bit formats: a colour-mapped or gray preview.
        (DynImage::GrayF32(i), _) => float_preview(i, args),
        (DynImage::RgbF32(_), _) => float_preview(&input.to_gray_f32(), args),
        (other, f) => bail!("cannot convert a {} image to {f}", other.pixel_type()),
    })
}

fn float_preview(map: &GrayF32, args: &ConvertArgs) -> Adapted {
    match args.colormap {
        ColormapArg::Viridis => {
            let (rgb, r) = preview::preview(map, Colormap::Viridis, args.range);
            (DynImage::RgbU8(rgb), r, Some("viridis"))
        }
        ColormapArg::Gray => {
            let (g, r) = preview::to_gray_u8(map, args.range);
            (DynImage::GrayU8(g), r, Some("gray"))
        }
    }
}
