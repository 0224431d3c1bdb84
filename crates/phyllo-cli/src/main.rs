//! The `phyllo` command: measure the 3D structure of plants from images.
//!
//! Raw flags are parsed by clap in [`cli`] and turned into validated settings there; each
//! subcommand lives in its own module and calls the `phyllo` facade.

mod analyze;
mod calibrate;
mod cli;
mod convert;
mod demo;
mod discs;
mod flow;
mod info;
mod leaf;
mod plot;
mod rectify;
mod stereo;
mod synth;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    init_logging(args.verbose);
    let result = match &args.command {
        cli::Command::Convert(a) => convert::run(a, args.json),
        cli::Command::Info(a) => info::run(a, args.json),
        cli::Command::Synth(a) => synth::run(a, args.json),
        cli::Command::Calibrate(a) => calibrate::run(a, args.json),
        cli::Command::Rectify(a) => rectify::run(a, args.json),
        cli::Command::StageAngle(a) => rectify::stage_angle(a, args.json),
        cli::Command::Analyze(a) => analyze::run(a, args.json),
        cli::Command::Demo(a) => demo::run(a, args.json),
        cli::Command::LeafAngles(a) => leaf::run(a, args.json),
        cli::Command::Disparity(a) => stereo::disparity(a, args.json),
        cli::Command::Reconstruct(a) => stereo::reconstruct(a, args.json),
        cli::Command::Bench(cli::BenchCommand::Stereo(a)) => stereo::bench(a),
        cli::Command::Bench(cli::BenchCommand::Segment(a)) => stereo::bench_segment(a),
        cli::Command::Bench(cli::BenchCommand::Flow(a)) => flow::bench(a),
        cli::Command::FlowDepth(a) => flow::run(a, args.json),
        cli::Command::Mosaic(a) => flow::mosaic(a, args.json),
        cli::Command::Discs(a) => discs::run(a, args.json),
        cli::Command::Bench(cli::BenchCommand::Discs(a)) => discs::bench(a),
        cli::Command::Bench(cli::BenchCommand::LeafAngles(a)) => demo::bench(a),
    };
    match result {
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
