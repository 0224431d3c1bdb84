//! Every workflow of the facade on files, as the `phyllo` command runs it: the input and the
//! config as JSON (the keys of the input struct and of the TOML settings file), the outputs
//! in one folder under the command's file names.

use std::path::PathBuf;

use phyllo::calibration::{Calibrate, CalibrationOutputs};
use phyllo::campaign::DiscCampaign;
use phyllo::discs::{DiscStatus, PairMeasurement};
use phyllo::flow_depth::{FlowDepth, FlowOutputs};
use phyllo::leaf_angles::{LeafAngleOutputs, LeafAngleWorkflow};
use phyllo::light::canopy::{LightCanopy, LightCanopyOutputs};
use phyllo::light::fit::{LightFit, LightFitOutputs};
use phyllo::mosaic::{Mosaic, MosaicOutputs};
use phyllo::progress::checkpoint;
use phyllo::rectification::Rectify;
use phyllo::stereo::{Stereo, StereoOutputs};
use phyllo::synthetic::Synth;
use phyllo::workflow::{Report, Settings, Workflow};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::de::DeserializeOwned;

use crate::{errors, parse_config, run};

/// What [`run_workflow`] gives back: the summary (JSON text, as `phyllo --json` prints it),
/// the files written, and the summary for a person.
type Ran = (String, Vec<String>, String);

fn parse_input<T: DeserializeOwned>(py: Python<'_>, json: &str) -> PyResult<T> {
    crate::from_json(json).map_err(|e| errors::input(py, "input", e.to_string()))
}

fn run_one<W>(
    py: Python<'_>,
    input: W::Input,
    config: &str,
    outputs: &<W::Report as Report>::Outputs,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Ran>
where
    W: Workflow,
    W::Input: DeserializeOwned + Sync,
    W::Config: Sync,
    <W::Report as Report>::Outputs: Sync,
{
    let config: W::Config = parse_config(py, config)?;
    run::detached(py, progress, |p| {
        let report = W::run(&input, &config, p)?;
        checkpoint(p)?;
        let written = report.write(outputs)?;
        let summary = report.summary(outputs, &written).to_string();
        let text = report.text(outputs, &written);
        let written = written.iter().map(|p| p.display().to_string()).collect();
        Ok((summary, written, text))
    })
}

/// Runs the workflow `name` (`"leaf-angles"`, as jobs name it) on `input` with `config` (both
/// JSON), writing into the folder `out`. `options`: `{"rig": "rig.toml"}` names calibrate's
/// rig file, `{"triangulate": true}` makes stereo write depth and points.
#[pyfunction]
#[pyo3(signature = (name, input, config, out, options="{}", progress=None))]
pub(crate) fn run_workflow(
    py: Python<'_>,
    name: &str,
    input: &str,
    config: &str,
    out: PathBuf,
    options: &str,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Ran> {
    let options: serde_json::Value = parse_input(py, options)?;
    let opt = |key: &str| options.get(key).and_then(serde_json::Value::as_str);
    let file = |key: &str, default: &str| out.join(opt(key).unwrap_or(default));
    let o = &out;
    match name {
        "calibrate" => {
            let outputs = CalibrationOutputs {
                rig: file("rig", "rig.toml"),
                draw: opt("draw").map(|d| o.join(d)),
            };
            run_one::<Calibrate>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        "rectify" => run_one::<Rectify>(py, parse_input(py, input)?, config, o, progress),
        "stereo" => {
            let triangulate = options.get("triangulate") == Some(&serde_json::Value::Bool(true));
            let outputs = StereoOutputs {
                disparity: Some(o.join("disparity.pfm")),
                confidence: Some(o.join("confidence.pfm")),
                peak_ratio: Some(o.join("peak_ratio.pfm")),
                preview: Some(o.join("disparity.png")),
                points: triangulate.then(|| o.join("points.ply")),
                depth: triangulate.then(|| o.join("depth.pfm")),
            };
            run_one::<Stereo>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        "leaf-angles" => {
            let outputs = LeafAngleOutputs {
                dir: o.clone(),
                points: options.get("points") == Some(&serde_json::Value::Bool(true)),
                timings: false,
            };
            run_one::<LeafAngleWorkflow>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        "analyze" => {
            run_one::<phyllo::analyze::Analyze>(py, parse_input(py, input)?, config, o, progress)
        }
        "flow-depth" => {
            let outputs = FlowOutputs {
                depth: o.join("depth.pfm"),
                confidence: Some(o.join("confidence.pfm")),
                flow: Some(o.join("flow.pfm")),
                classes: Some(o.join("classes.png")),
                points: Some(o.join("points.ply")),
            };
            run_one::<FlowDepth>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        "mosaic" => {
            let outputs = MosaicOutputs {
                cloud: o.join("mosaic.ply"),
                mesh: Some(o.join("mesh.ply")),
                height_map: Some(o.join("height.pfm")),
            };
            run_one::<Mosaic>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        "discs" => {
            let input: phyllo::campaign::CampaignInput = parse_input(py, input)?;
            for w in &input.rgr_windows {
                w.validate().map_err(|e| errors::to_py(py, &e))?;
            }
            run_one::<DiscCampaign>(py, input, config, o, progress)
        }
        "synth" => run_one::<Synth>(py, parse_input(py, input)?, config, o, progress),
        "light-fit" => {
            let outputs = LightFitOutputs { dir: o.clone() };
            run_one::<LightFit>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        "light-canopy" => {
            let outputs = LightCanopyOutputs { dir: o.clone() };
            run_one::<LightCanopy>(py, parse_input(py, input)?, config, &outputs, progress)
        }
        other => Err(errors::input(
            py,
            "name",
            format!("no workflow '{other}': {}", WORKFLOWS.join(", ")),
        )),
    }
}

/// The workflows [`run_workflow`] runs.
const WORKFLOWS: [&str; 11] = [
    "calibrate",
    "rectify",
    "stereo",
    "leaf-angles",
    "analyze",
    "flow-depth",
    "mosaic",
    "discs",
    "synth",
    "light-fit",
    "light-canopy",
];

fn default_json<C: Settings>() -> String {
    C::default().to_json().to_string()
}

/// A workflow's default config as JSON (the dissertation's values, as its TOML file has them).
#[pyfunction]
pub(crate) fn defaults(py: Python<'_>, name: &str) -> PyResult<String> {
    Ok(match name {
        "calibrate" => default_json::<<Calibrate as Workflow>::Config>(),
        "rectify" => default_json::<<Rectify as Workflow>::Config>(),
        "stereo" => default_json::<<Stereo as Workflow>::Config>(),
        "leaf-angles" => default_json::<<LeafAngleWorkflow as Workflow>::Config>(),
        "analyze" => default_json::<<phyllo::analyze::Analyze as Workflow>::Config>(),
        "flow-depth" => default_json::<<FlowDepth as Workflow>::Config>(),
        "mosaic" => default_json::<<Mosaic as Workflow>::Config>(),
        "discs" => default_json::<<DiscCampaign as Workflow>::Config>(),
        "synth" => default_json::<<Synth as Workflow>::Config>(),
        "light-fit" => default_json::<<LightFit as Workflow>::Config>(),
        "light-canopy" => default_json::<<LightCanopy as Workflow>::Config>(),
        other => {
            return Err(errors::input(
                py,
                "name",
                format!("no workflow '{other}': {}", WORKFLOWS.join(", ")),
            ));
        }
    })
}

/// One pair's discs as `{"discs": [dict, …], "invalid": str | None}`.
pub(crate) fn pair_to_py<'py>(
    py: Python<'py>,
    m: &PairMeasurement,
) -> PyResult<Bound<'py, PyDict>> {
    let discs = PyList::empty(py);
    for (i, d) in m.discs.iter().enumerate() {
        let row = PyDict::new(py);
        row.set_item("disc", i + 1)?;
        row.set_item("centroid_x_px", d.disc.centroid_px.0)?;
        row.set_item("centroid_y_px", d.disc.centroid_px.1)?;
        row.set_item("a2d_px", d.a2d_px)?;
        row.set_item("a2d_mm2", d.a2d_mm2)?;
        row.set_item("a3d_mm2", d.a3d_mm2)?;
        row.set_item("mean_z_mm", d.mean_z_mm)?;
        row.set_item("matched_share", d.matched_share)?;
        let status = match &d.status {
            DiscStatus::Valid => "VALID".to_owned(),
            DiscStatus::Invalid(why) => format!("INVALID: {why}"),
        };
        row.set_item("status", status)?;
        discs.append(row)?;
    }
    let out = PyDict::new(py);
    out.set_item("discs", discs)?;
    out.set_item("invalid", m.invalid.clone())?;
    Ok(out)
}
