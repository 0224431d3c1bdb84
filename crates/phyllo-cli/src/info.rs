//! `phyllo info`: what is in image files.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use phyllo::inspect::{self, ImageSummary};

use crate::cli::InfoArgs;

fn describe(s: &ImageSummary) -> String {
    let range = match (s.min, s.max, s.mean) {
        (Some(lo), Some(hi), Some(m)) => format!("range [{lo}, {hi}], mean {m:.4}"),
        _ => "no finite values".to_string(),
    };
    format!(
        "{}: {} {}x{} {}, {range}, unknown {:.2} %, {} bytes, sha256 {}",
        s.path,
        s.format,
        s.width,
        s.height,
        s.pixel_type,
        100.0 * s.unknown_share,
        s.file_bytes,
        s.sha256
    )
}

pub fn run(args: &InfoArgs, json: bool) -> Result<()> {
    let bar = if args.files.len() > 1 {
        ProgressBar::new(args.files.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut summaries = Vec::with_capacity(args.files.len());
    for path in &args.files {
        bar.set_message(path.display().to_string());
        let s = inspect::summarize(path)
            .with_context(|| format!("cannot describe {}", path.display()))?;
        bar.inc(1);
        summaries.push(s);
    }
    bar.finish_and_clear();
    // One line per file: JSON Lines with --json.
    for s in &summaries {
        crate::emit(&serde_json::to_value(s)?, json, || describe(s))?;
    }
    Ok(())
}
