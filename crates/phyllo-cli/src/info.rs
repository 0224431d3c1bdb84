//! `phyllo info`, and the one place that prints summaries (text or JSON).

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use phyllo::inspect::{self, ImageSummary};

use crate::cli::InfoArgs;

/// Prints `value` as one JSON line, or the text from `text`.
#[expect(clippy::print_stdout, reason = "stdout is the command's output")]
pub fn emit<T: serde::Serialize>(
    value: &T,
    json: bool,
    text: impl FnOnce() -> String,
) -> Result<()> {
    if json {
        println!(
            "{}",
            serde_json::to_string(value).context("cannot encode the summary as JSON")?
        );
    } else {
        println!("{}", text());
    }
    Ok(())
}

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
        emit(s, json, || describe(s))?;
    }
    Ok(())
}
