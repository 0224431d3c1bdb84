//! The `phyllo` command: measure the 3D structure of plants from images.
//!
//! Raw flags are parsed by clap in [`cli`]; [`commands`] turns them into a workflow's config,
//! input and outputs, runs the workflow of the `phyllo` facade and prints its summary. No
//! workflow logic lives here.

mod cli;
mod commands;
mod convert;
mod info;
mod light;
mod screen;
mod screen_args;

use std::process::ExitCode;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use phyllo::progress::Progress;
use phyllo::workflow::{Report, Workflow};

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    init_logging(args.verbose);
    match commands::dispatch(&args.command, args.json) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            report(&err);
            ExitCode::FAILURE
        }
    }
}

/// Logs go to stderr; `-v` info, `-vv` debug, `-vvv` trace; `RUST_LOG` overrides.
fn init_logging(verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
}

/// One sentence for the error, then its causes, one per line.
#[expect(
    clippy::print_stderr,
    reason = "the binary's one place that reports errors to the user"
)]
fn report(err: &anyhow::Error) {
    eprintln!("error: {err}");
    for cause in err.chain().skip(1) {
        eprintln!("  caused by: {cause}");
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal) driven by a workflow's
/// [`Progress`] reports.
struct Bar(ProgressBar);

impl Bar {
    fn new() -> Self {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("{msg:>10} {bar:40} {pos}/{len} {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self(bar)
    }
}

impl Progress for Bar {
    fn stage(&self, name: &str, total: u64) {
        self.0.set_message(name.to_string());
        self.0.set_length(total);
        self.0.set_position(0);
    }

    fn advance(&self, steps: u64) {
        self.0.inc(steps);
    }
}

/// Prints `value` as one JSON line, or the text.
#[expect(clippy::print_stdout, reason = "stdout is the command's output")]
fn emit(
    value: &serde_json::Value,
    json: bool,
    text: impl FnOnce() -> String,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(value)?);
    } else {
        println!("{}", text());
    }
    Ok(())
}

/// Runs workflow `W` with a progress bar, writes its report and prints its summary.
fn execute<W: Workflow>(
    input: &W::Input,
    config: &W::Config,
    outputs: &<W::Report as Report>::Outputs,
    json: bool,
) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let bar = Bar::new();
    let report = W::run(input, config, &bar);
    bar.0.finish_and_clear();
    let report = report.with_context(|| format!("{} failed", W::NAME))?;
    let written = report
        .write(outputs)
        .with_context(|| format!("cannot write the {} report", W::NAME))?;
    emit(&report.summary(outputs, &written), json, || {
        report.text(outputs, &written)
    })
}
