//! `phyllo convert`: any supported image format to any other.

use anyhow::{Context, Result, bail};
use phyllo::image::io::{self, DynImage, Format};
use phyllo::preview::{Mapping, convert};

use crate::cli::{ColormapArg, ConvertArgs};

pub fn run(args: &ConvertArgs, json: bool) -> Result<()> {
    let Some(format) = Format::from_extension(&args.output) else {
        bail!(
            "{}: unknown output extension (use .png, .jpg, .tif, .pgm or .pfm)",
            args.output.display()
        );
    };
    let mut input = io::read(&args.input)
        .with_context(|| format!("cannot read the input image {}", args.input.display()))?;
    if args.inf_to_nan
        && let DynImage::GrayF32(i) = input
    {
        input = DynImage::GrayF32(i.unknown_to_nan());
    }
    let mapping = match args.colormap {
        ColormapArg::Viridis => Mapping::Viridis,
        ColormapArg::Gray => Mapping::Gray,
    };
    let c = convert(&input, format, args.range, mapping)?;
    io::write(&args.output, &c.image)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    let (width, height) = c.image.size();
    let summary = serde_json::json!({
        "input": args.input.display().to_string(),
        "output": args.output.display().to_string(),
        "width": width,
        "height": height,
        "input_type": input.pixel_type(),
        "output_type": c.image.pixel_type(),
        "mapped_range": c.mapped_range,
        "colormap": c.colormap,
    });
    tracing::info!(%summary, "converted");
    crate::emit(&summary, json, || {
        let mut s = format!(
            "wrote {} ({width}x{height} {})",
            args.output.display(),
            c.image.pixel_type()
        );
        if let Some((lo, hi)) = c.mapped_range {
            s += &format!(", {} over [{lo}, {hi}]", c.colormap.unwrap_or("gray"));
        }
        s
    })
}
