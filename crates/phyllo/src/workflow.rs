//! The one shape of every workflow: a [`Settings`] type (the `Config`), a `run` that takes the
//! input, the config and a [`Progress`] hook, and a [`Report`] that writes its own files.
//!
//! ```text
//! Config::read(path)? or Config { .. } ──┐
//! Input { files… } ──────────────────────┼─► W::run(&input, &config, &progress)? ─► Report
//!                                        │                     report.write(&outputs)? ─► files
//!                                        └─ config.validate()? (run calls it too)
//! ```
//!
//! | workflow | module | command |
//! |---|---|---|
//! | [`Calibrate`](crate::calibration::Calibrate) | [`calibration`](crate::calibration) | `phyllo calibrate` |
//! | [`Rectify`](crate::rectification::Rectify) | [`rectification`](crate::rectification) | `phyllo rectify` |
//! | [`Stereo`](crate::stereo::Stereo) | [`stereo`](crate::stereo) | `phyllo disparity`, `phyllo reconstruct` |
//! | [`LeafAngleWorkflow`](crate::leaf_angles::LeafAngleWorkflow) | [`leaf_angles`](crate::leaf_angles) | `phyllo leaf-angles` |
//! | [`Analyze`](crate::analyze::Analyze) | [`analyze`](crate::analyze) | `phyllo analyze` |
//! | [`LightFit`](crate::light::fit::LightFit) | [`light::fit`](crate::light::fit) | `phyllo light fit` |
//! | [`LightCanopy`](crate::light::canopy::LightCanopy) | [`light::canopy`](crate::light::canopy) | `phyllo light canopy` |
//! | [`FlowDepth`](crate::flow_depth::FlowDepth) | [`flow_depth`](crate::flow_depth) | `phyllo flow-depth` |
//! | [`Mosaic`](crate::mosaic::Mosaic) | [`mosaic`](crate::mosaic) | `phyllo mosaic` |
//! | [`DiscCampaign`](crate::campaign::DiscCampaign) | [`campaign`](crate::campaign) | `phyllo discs` |
//! | [`Synth`](crate::synthetic::Synth) | [`synthetic`](crate::synthetic) | `phyllo synth` |
//! | [`Demo`](crate::demo::Demo) | [`demo`](crate::demo) | `phyllo demo` |
//!
//! Configs are serde types whose defaults are Biskup (2009)'s values (each field says where
//! it comes from); unknown keys in a settings file are errors that name the file and the key.
//! A job of the screening platform is a workflow's name, its config as JSON and its input.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Error, Result};
use crate::progress::Progress;

/// A workflow's configuration: serde, defaults from the dissertation, checked by
/// [`Settings::validate`].
pub trait Settings: Default + Serialize + DeserializeOwned {
    /// What a settings file of this type is called in errors ("leaf-angle settings file").
    const WHAT: &'static str;

    /// Checks every value; an error names the key.
    fn validate(&self) -> Result<()>;

    /// Parses TOML text (unknown keys are errors) and validates it; `path` names the source
    /// in errors.
    fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let c: Self = toml::from_str(text).map_err(|e| Error::Settings {
            path: path.to_path_buf(),
            what: Self::WHAT,
            source: Box::new(e),
        })?;
        c.validate().map_err(|e| Error::Settings {
            path: path.to_path_buf(),
            what: Self::WHAT,
            source: Box::new(e),
        })?;
        Ok(c)
    }

    /// Reads a TOML settings file ([`Settings::from_toml`]).
    fn read(path: &Path) -> Result<Self> {
        Self::from_toml(&crate::error::read_text(path)?, path)
    }

    /// The file, or the defaults when there is none.
    fn read_or_default(path: Option<&Path>) -> Result<Self> {
        path.map_or_else(|| Ok(Self::default()), Self::read)
    }

    /// The config as JSON (what reports record).
    fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

/// What a workflow gives back: it writes its own files and summarises itself.
pub trait Report {
    /// Where the files go: a folder, or one path per file.
    type Outputs;

    /// Writes the files; returns their paths in the order written.
    fn write(&self, outputs: &Self::Outputs) -> Result<Vec<PathBuf>>;

    /// The machine-readable summary (`phyllo --json`), given the outputs asked for and what
    /// [`Report::write`] wrote. Its keys are sorted.
    fn summary(&self, outputs: &Self::Outputs, written: &[PathBuf]) -> serde_json::Value;

    /// The same for a person, a few lines.
    fn text(&self, outputs: &Self::Outputs, written: &[PathBuf]) -> String;
}

/// One workflow: its name, input, config and report.
pub trait Workflow {
    /// The name jobs and logs use (`"leaf-angles"`).
    const NAME: &'static str;
    /// What it works on (files, in-memory images).
    type Input;
    /// How.
    type Config: Settings;
    /// What it gives.
    type Report: Report;

    /// Runs it. Validates the config first; reports progress and stops when cancelled.
    fn run(
        input: &Self::Input,
        config: &Self::Config,
        progress: &dyn Progress,
    ) -> Result<Self::Report>;
}

/// Paths as text, for summaries.
pub(crate) fn display_paths(paths: &[PathBuf]) -> Vec<String> {
    paths.iter().map(|p| p.display().to_string()).collect()
}

/// A serializable value as JSON with sorted keys (what summaries and `summary.json` files
/// hold).
pub(crate) fn json(value: &impl Serialize) -> serde_json::Value {
    serde_json::to_value(value).unwrap_or(serde_json::Value::Null)
}
