//! `phyllo flow-depth` and `phyllo bench flow`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use phyllo::flow::{self, FlowInput, Optics};
use phyllo::image::io::{self, DynImage};
use phyllo::stereo_match::flow::{FlowClass, FlowParams, estimate_flow};
use serde::Serialize;

use crate::cli::{BenchFlowArgs, FlowDepthArgs, FlowSettings, MosaicArgs};
use crate::info::emit;
use crate::stereo::{ensure_parent, timed_runs, write_map};

fn params(s: &FlowSettings) -> FlowParams {
    FlowParams {
        tensor_sigma_px: s.sigma,
        prefilter_sigma_px: s.prefilter,
        levels: s.levels,
        max_sd_ux_px: s.max_sd,
        max_model_error: s.max_model_error,
        ..FlowParams::default()
    }
}

#[derive(Serialize)]
struct Summary<'a> {
    record: &'a flow::FlowRecord,
    outputs: Vec<String>,
    points: Option<usize>,
}

/// Writes `value` as pretty JSON beside `output` (same name, `.json`); returns its path.
fn write_sidecar(output: &Path, value: &impl Serialize) -> Result<String> {
    let side = output.with_extension("json");
    std::fs::write(
        &side,
        serde_json::to_string_pretty(value).context("cannot encode the record")?,
    )
    .with_context(|| format!("cannot write {}", side.display()))?;
    Ok(side.display().to_string())
}

pub fn run(a: &FlowDepthArgs, json: bool) -> Result<()> {
    let optics = match (&a.rig, a.focal_px) {
        (Some(r), _) => Optics::Rig(r.clone()),
        (None, Some(f)) => Optics::FocalPx(f),
        (None, None) => bail!("give --focal-px F or --rig RIG"),
    };
    let input = FlowInput {
        frames: a.frames.clone(),
        exposures: a.exposures,
        step_mm: a.step_mm,
        optics,
        params: params(&a.settings),
    };
    let run = flow::run(&input).context("small-baseline flow failed")?;
    write_map(&a.output, &run.depth_mm)?;
    let mut outputs = vec![a.output.display().to_string()];
    outputs.push(write_sidecar(&a.output, &run.record)?);
    if let Some(p) = &a.confidence {
        write_map(p, &run.flow.sd_ux_px)?;
        outputs.push(p.display().to_string());
    }
    if let Some(p) = &a.flow {
        write_map(p, &run.flow.ux_px)?;
        outputs.push(p.display().to_string());
    }
    if let Some(p) = &a.classes {
        let img = run.flow.class.map(|c| match FlowClass::from_u8(c) {
            Some(FlowClass::Valid) => 128u8,
            Some(FlowClass::VarianceTooHigh) => 0,
            Some(FlowClass::ModelErrorTooHigh) => 255,
            _ => 64,
        });
        ensure_parent(p)?;
        io::write(p, &DynImage::GrayU8(img))
            .with_context(|| format!("cannot write {}", p.display()))?;
        outputs.push(p.display().to_string());
    }
    let mut points = None;
    if let Some(p) = &a.points {
        let cloud = run.cloud();
        ensure_parent(p)?;
        phyllo::geometry::ply::write(p, &cloud).context("cannot write the point cloud")?;
        points = Some(cloud.points_mm.len());
        outputs.push(p.display().to_string());
    }
    let s = Summary {
        record: &run.record,
        outputs,
        points,
    };
    emit(&s, json, || {
        let [v, var, me, b] = run.record.class_shares;
        format!(
            "flow of {}×{} px from {} positions: {:.1} % valid ({:.1} % variance too high, {:.1} % \
             model error too high, {:.1} % border), median u_x {:.3} px/frame, median |u_y| {:.4}, \
             {:.3} s; wrote {}",
            run.record.size_px.0,
            run.record.size_px.1,
            run.record.positions,
            100.0 * v,
            100.0 * var,
            100.0 * me,
            100.0 * b,
            run.record.median_ux_px.unwrap_or(f64::NAN),
            run.record.median_abs_uy_px.unwrap_or(f64::NAN),
            run.record.flow_s,
            s.outputs.join(", ")
        )
    })
}

#[derive(Serialize)]
struct BenchLine {
    tool: &'static str,
    width: usize,
    height: usize,
    frames: usize,
    sigma_px: f64,
    levels: usize,
    threads: usize,
    runs: usize,
    median_ms: f64,
    min_ms: f64,
    pixel_frames_per_s: f64,
}

#[expect(
    clippy::print_stdout,
    reason = "the benchmark's one JSON line is its output"
)]
pub fn bench(a: &BenchFlowArgs) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let frames = a
        .frames
        .iter()
        .map(|p| io::read_gray_f32(p).with_context(|| format!("cannot read {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let p = params(&a.settings);
    estimate_flow(&frames, &p).context("flow failed")?;
    let (median_ms, min_ms) =
        timed_runs(a.runs, || estimate_flow(&frames, &p).context("flow failed"))?;
    let (w, h) = frames[0].size();
    let line = BenchLine {
        tool: "phyllo",
        width: w,
        height: h,
        frames: frames.len(),
        sigma_px: p.tensor_sigma_px,
        levels: p.levels,
        threads: phyllo::stereo_match::threads(),
        runs: a.runs,
        median_ms,
        min_ms,
        pixel_frames_per_s: (w * h * frames.len()) as f64 / (median_ms / 1e3),
    };
    println!("{}", serde_json::to_string(&line).context("cannot encode")?);
    Ok(())
}

#[derive(Serialize)]
struct MosaicSummary<'a> {
    record: &'a phyllo::mosaic::MosaicRecord,
    outputs: Vec<String>,
    mesh_vertices: Option<usize>,
    mesh_faces: Option<usize>,
    height_map: Option<HeightMapInfo>,
}

#[derive(Serialize)]
struct HeightMapInfo {
    x0_mm: f64,
    y0_mm: f64,
    cell_mm: f64,
    width: usize,
    height: usize,
    note: &'static str,
}

pub fn mosaic(a: &MosaicArgs, json: bool) -> Result<()> {
    let run = phyllo::mosaic::run(
        &a.views,
        a.mesh.as_ref().map(|_| a.blocks),
        a.height_map.as_ref().map(|_| a.cell_mm),
    )
    .with_context(|| format!("cannot build the mosaic of {}", a.views.display()))?;
    ensure_parent(&a.output)?;
    phyllo::geometry::ply::write(&a.output, &run.cloud).context("cannot write the point cloud")?;
    let mut outputs = vec![a.output.display().to_string()];
    outputs.push(write_sidecar(&a.output, &run.record)?);
    let (mut mesh_vertices, mut mesh_faces) = (None, None);
    if let (Some(p), Some(mesh)) = (&a.mesh, &run.mesh) {
        ensure_parent(p)?;
        let comments = vec![
            format!(
                "phyllo mosaic: {}x{} block means per view",
                a.blocks, a.blocks
            ),
            "frame: world (x east, y north, z up); unit: mm".to_string(),
        ];
        phyllo::geometry::ply::write_mesh(p, mesh, &comments).context("cannot write the mesh")?;
        mesh_vertices = Some(mesh.vertices.len());
        mesh_faces = Some(mesh.faces.len());
        outputs.push(p.display().to_string());
    }
    let mut height_map = None;
    if let (Some(p), Some(hm)) = (&a.height_map, &run.height_map) {
        write_map(p, &hm.z_mm)?;
        let info = HeightMapInfo {
            x0_mm: hm.x0_mm,
            y0_mm: hm.y0_mm,
            cell_mm: hm.cell_mm,
            width: hm.z_mm.width(),
            height: hm.z_mm.height(),
            note: "column i covers world x in [x0 + i·cell, x0 + (i+1)·cell); row j covers y in \
                   (y0 − (j+1)·cell, y0 − j·cell]; value: highest z (mm)",
        };
        outputs.push(p.display().to_string());
        outputs.push(write_sidecar(p, &info)?);
        height_map = Some(info);
    }
    let s = MosaicSummary {
        record: &run.record,
        outputs,
        mesh_vertices,
        mesh_faces,
        height_map,
    };
    emit(&s, json, || {
        format!(
            "{} views, {} points in the world frame; wrote {}",
            run.record.views.len(),
            run.record.points,
            s.outputs.join(", ")
        )
    })
}
