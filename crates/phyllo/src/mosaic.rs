//! The mosaic pipeline: a views file (pan/tilt head, camera, one depth map per view) →
//! confident points of every view in one world frame, the seed's block-mean mesh over the
//! pan/tilt grid and a height map of the outer canopy.
//!
//! The views file (TOML; paths relative to it):
//!
//! ```toml
//! [head]
//! origin_mm = [0, 0, 15000]          # a point on the pan axis, world frame (x east, y north, z up)
//! tilt_axis_offset_mm = [0, 0, 0]    # optional: tilt axis from the pan axis, panned frame
//! camera_offset_mm = [0, 1000, 0]    # optional: camera from the tilt axis, tilted frame
//! pan_zero_bearing_deg = 0           # optional: bearing of the view at pan 0 (0 = north)
//!
//! [camera]
//! focal_px = 900                     # or fx_px and fy_px
//! width_px = 640                     # image size: needed with `points`
//! height_px = 480
//! # cx_px, cy_px: principal point; default the image centre
//!
//! [[view]]
//! pan_deg = -20
//! tilt_deg = -40
//! points = "view_00/cloud.ply"       # phyllo flow-depth --points (camera frame, mm)
//!
//! [[view]]
//! pan_deg = 0
//! tilt_deg = -40
//! depth = "view_01/depth.pfm"        # or a depth map: mm, NaN where not confident
//! ```
//!
//! Prefer `points`: flow-depth places each point where its window's estimate holds, which is
//! exact on planar surfaces; a depth map holds per-pixel values moved there by the flow's
//! gradient.

use std::path::{Path, PathBuf};

use phyllo_camera::Intrinsics;
use phyllo_geometry::mosaic::{self, CutParams, HeightMap, Mesh, MosaicView, PanTiltHead};
use phyllo_geometry::ply::PointCloud;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::files::{file_hash, write_map, write_sidecar};
use crate::progress::Progress;
use crate::workflow::{Report, Settings, Workflow, display_paths, json};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HeadFile {
    origin_mm: [f64; 3],
    #[serde(default)]
    tilt_axis_offset_mm: [f64; 3],
    #[serde(default)]
    camera_offset_mm: [f64; 3],
    #[serde(default)]
    pan_zero_bearing_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    focal_px: Option<f64>,
    fx_px: Option<f64>,
    fy_px: Option<f64>,
    cx_px: Option<f64>,
    cy_px: Option<f64>,
    width_px: Option<usize>,
    height_px: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ViewFile {
    pan_deg: f64,
    tilt_deg: f64,
    depth: Option<PathBuf>,
    points: Option<PathBuf>,
}

/// Where a view's points come from.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewSource {
    /// A depth map (PFM, mm, NaN where not confident).
    Depth(PathBuf),
    /// A point cloud in the camera frame (PLY, mm).
    Points(PathBuf),
}

impl ViewSource {
    /// The file.
    pub fn path(&self) -> &Path {
        match self {
            Self::Depth(p) | Self::Points(p) => p,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ViewsFile {
    head: HeadFile,
    camera: CameraFile,
    #[serde(rename = "view")]
    views: Vec<ViewFile>,
}

/// A parsed views file.
#[derive(Clone, Debug)]
pub struct Views {
    /// The head.
    pub head: PanTiltHead,
    /// Focal lengths (px) and principal point (px; `None`: the image centre).
    pub focal_px: (f64, f64),
    /// Principal point (px), if given.
    pub principal_point_px: Option<(f64, f64)>,
    /// Image size (px), when given.
    pub size_px: Option<(usize, usize)>,
    /// (pan °, tilt °, source) per view.
    pub views: Vec<(f64, f64, ViewSource)>,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::config(path.display().to_string(), what.to_string())
}

/// Reads and checks a views file.
pub fn read_views(path: &Path) -> Result<Views, Error> {
    let text = crate::error::read_text(path)?;
    let file: ViewsFile = toml::from_str(&text).map_err(|e| Error::Settings {
        path: path.to_path_buf(),
        what: "views file",
        source: Box::new(e),
    })?;
    let h = &file.head;
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(&h.origin_mm)
        || !finite(&h.tilt_axis_offset_mm)
        || !finite(&h.camera_offset_mm)
        || !h.pan_zero_bearing_deg.is_finite()
    {
        return Err(bad(path, "[head] holds a NaN or infinite value"));
    }
    let c = &file.camera;
    let (fx, fy) = match (c.focal_px, c.fx_px, c.fy_px) {
        (Some(f), None, None) => (f, f),
        (None, Some(fx), Some(fy)) => (fx, fy),
        _ => {
            return Err(bad(path, "[camera] needs focal_px, or fx_px and fy_px"));
        }
    };
    if !(fx.is_finite() && fx > 0.0 && fy.is_finite() && fy > 0.0) {
        return Err(bad(path, "[camera] focal lengths must be finite and > 0"));
    }
    let pp = match (c.cx_px, c.cy_px) {
        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Some((x, y)),
        (None, None) => None,
        _ => {
            return Err(bad(
                path,
                "[camera] needs both cx_px and cy_px, finite, or neither",
            ));
        }
    };
    let size = match (c.width_px, c.height_px) {
        (Some(w), Some(h)) if w > 0 && h > 0 => Some((w, h)),
        (None, None) => None,
        _ => {
            return Err(bad(
                path,
                "[camera] needs both width_px and height_px (> 0), or neither",
            ));
        }
    };
    if file.views.is_empty() {
        return Err(bad(path, "no [[view]] entries"));
    }
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let mut views = Vec::with_capacity(file.views.len());
    for (i, v) in file.views.iter().enumerate() {
        if !(v.pan_deg.is_finite() && v.tilt_deg.is_finite()) {
            return Err(bad(
                path,
                format!("view {} has a NaN or infinite angle", i + 1),
            ));
        }
        let source = match (&v.depth, &v.points) {
            (Some(d), None) => ViewSource::Depth(base.join(d)),
            (None, Some(p)) => {
                if size.is_none() {
                    return Err(bad(
                        path,
                        format!(
                            "view {} gives points: [camera] needs width_px and height_px",
                            i + 1
                        ),
                    ));
                }
                ViewSource::Points(base.join(p))
            }
            _ => {
                return Err(bad(
                    path,
                    format!(
                        "view {} needs exactly one of depth = \"…\" or points = \"…\"",
                        i + 1
                    ),
                ));
            }
        };
        views.push((v.pan_deg, v.tilt_deg, source));
    }
    Ok(Views {
        head: PanTiltHead {
            origin_mm: h.origin_mm,
            tilt_axis_offset_mm: h.tilt_axis_offset_mm,
            camera_offset_mm: h.camera_offset_mm,
            pan_zero_bearing_deg: h.pan_zero_bearing_deg,
        },
        focal_px: (fx, fy),
        principal_point_px: pp,
        size_px: size,
        views,
    })
}

/// What [`run`] gives.
#[derive(Clone, Debug)]
pub struct MosaicRun {
    /// Confident points of all views, world frame (mm).
    pub cloud: PointCloud,
    /// The block-mean mesh, when asked for.
    pub mesh: Option<Mesh>,
    /// The height map, when asked for.
    pub height_map: Option<HeightMap>,
    /// Provenance.
    pub record: MosaicRecord,
}

/// The provenance of a mosaic.
#[derive(Clone, Debug, Serialize)]
pub struct MosaicRecord {
    /// The views file and its SHA-256.
    pub views_file: (String, String),
    /// (path, SHA-256, confident points) per view.
    pub views: Vec<(String, String, usize)>,
    /// Points in the mosaic.
    pub points: usize,
    /// The cut of the overlaps (`None`: every view's points kept, `keep_overlaps`).
    pub cut: Option<CutRecord>,
    /// Blocks per view side of the mesh.
    pub blocks: Option<usize>,
    /// Height-map cell (mm).
    pub cell_mm: Option<f64>,
}

/// What the cut of the overlaps did, and with which parameters.
#[derive(Clone, Debug, Serialize)]
pub struct CutRecord {
    /// Points dropped because another view sees their surface closer to its axis.
    pub dropped_overlap: usize,
    /// Points dropped at the region borders.
    pub dropped_seam: usize,
    /// Views whose projection could not be fitted to their points (cut by the seam pass only).
    pub unfitted_views: usize,
    /// Kept points per view, in the views file's order.
    pub kept_per_view: Vec<usize>,
    /// The same-surface tolerance used (fraction of the range).
    pub same_surface_tolerance: f64,
    /// The seam separation used (pixel footprints).
    pub seam_separation_px: f64,
}

/// The views of a views file as points in their camera frames, with each file's SHA-256.
pub fn load_views(views: &Views) -> Result<Vec<(MosaicView, String)>, Error> {
    let mut out = Vec::with_capacity(views.views.len());
    for (pan, tilt, source) in &views.views {
        let path = source.path().to_path_buf();
        let view = match source {
            ViewSource::Depth(p) => {
                let depth = phyllo_image::io::read_pfm(p)?;
                let (w, h) = depth.size();
                let (cx, cy) = views
                    .principal_point_px
                    .unwrap_or(((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0));
                let k = Intrinsics::new(views.focal_px.0, views.focal_px.1, cx, cy);
                MosaicView::from_point_map(*pan, *tilt, &phyllo_flow::point_map(&depth, &k))
            }
            ViewSource::Points(p) => {
                let cloud = phyllo_geometry::ply::read(p)?;
                let (w, h) = views.size_px.unwrap_or((1, 1));
                let pp = views
                    .principal_point_px
                    .unwrap_or(((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0));
                MosaicView::from_points(*pan, *tilt, &cloud.points_mm, views.focal_px, pp, (w, h))
            }
        };
        let hash = file_hash(&path)?;
        out.push((view, hash));
    }
    Ok(out)
}

/// The settings of the mosaic workflow.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MosaicConfig {
    /// Build the block-mean mesh with this many blocks per view side (the dissertation's
    /// quadrants: 2); none by default.
    pub mesh_blocks: Option<usize>,
    /// Build a height map of the outer canopy with cells of this size (mm); none by default.
    pub height_map_cell_mm: Option<f64>,
    /// Keep every view's points where views overlap (doubled layers). By default the views
    /// are cut to non-overlapping regions, each surface point kept from the view that sees it
    /// closest to its axis (the dissertation's Fig. 5c,d; [`mosaic::cut`]).
    pub keep_overlaps: bool,
    /// The cut's same-surface test: a better-placed view's point counts as the same surface
    /// when its range differs by at most this fraction (dimensionless). Default 0.02.
    pub same_surface_tolerance: f64,
    /// The cut's smallest distance between points of different views, in pixel footprints
    /// (`range / f`). Default 1.
    pub seam_separation_px: f64,
}

impl Default for MosaicConfig {
    fn default() -> Self {
        let cut = CutParams::default();
        Self {
            mesh_blocks: None,
            height_map_cell_mm: None,
            keep_overlaps: false,
            same_surface_tolerance: cut.same_surface_tolerance,
            seam_separation_px: cut.seam_separation_px,
        }
    }
}

impl Settings for MosaicConfig {
    const WHAT: &'static str = "mosaic settings file";

    fn validate(&self) -> Result<(), Error> {
        if self.mesh_blocks == Some(0) {
            return Err(Error::config("mesh_blocks", "must be at least 1"));
        }
        if let Some(c) = self.height_map_cell_mm
            && !(c.is_finite() && c > 0.0)
        {
            return Err(Error::config(
                "height_map_cell_mm",
                format!("{c}: must be finite and > 0"),
            ));
        }
        for (name, v, max) in [
            ("same_surface_tolerance", self.same_surface_tolerance, 1.0),
            ("seam_separation_px", self.seam_separation_px, 100.0),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(Error::config(
                    name,
                    format!("{v}: must be finite, > 0 and at most {max}"),
                ));
            }
        }
        Ok(())
    }
}

/// The mosaic workflow (`phyllo mosaic`); its input is the views file.
pub struct Mosaic;

impl Workflow for Mosaic {
    const NAME: &'static str = "mosaic";
    type Input = PathBuf;
    type Config = MosaicConfig;
    type Report = MosaicRun;

    fn run(
        views: &PathBuf,
        config: &MosaicConfig,
        progress: &dyn Progress,
    ) -> Result<MosaicRun, Error> {
        config.validate()?;
        progress.stage("views", 1);
        let run = run(views, config)
            .map_err(|e| e.during(format!("the mosaic of {}", views.display())))?;
        progress.advance(1);
        Ok(run)
    }
}

/// Runs the pipeline on a views file.
pub fn run(views_path: &Path, config: &MosaicConfig) -> Result<MosaicRun, Error> {
    let views = read_views(views_path)?;
    config.validate()?;
    let (blocks, cell_mm) = (config.mesh_blocks, config.height_map_cell_mm);
    let loaded = load_views(&views)?;
    let list: Vec<MosaicView> = loaded.iter().map(|(v, _)| v.clone()).collect();
    let params = CutParams {
        same_surface_tolerance: config.same_surface_tolerance,
        seam_separation_px: config.seam_separation_px,
    };
    let cut = (!config.keep_overlaps).then(|| mosaic::cut(&views.head, &list, &params));
    let (points, _) = mosaic::merge_kept(&views.head, &list, cut.as_ref());
    let mesh = blocks.map(|k| mosaic::grid_mesh(&views.head, &list, k));
    let height_map = match cell_mm {
        Some(c) => Some(mosaic::height_map(&points, c).ok_or_else(|| {
            Error::config(
                "height_map_cell_mm",
                format!(
                    "no height map: no confident points, or {c} mm cells make more than 64 million"
                ),
            )
        })?),
        None => None,
    };
    let record = MosaicRecord {
        views_file: (views_path.display().to_string(), file_hash(views_path)?),
        views: views
            .views
            .iter()
            .zip(&loaded)
            .map(|((_, _, src), (v, hash))| {
                (
                    src.path().display().to_string(),
                    hash.clone(),
                    v.points_mm.len(),
                )
            })
            .collect(),
        points: points.len(),
        cut: cut.as_ref().map(|c| CutRecord {
            dropped_overlap: c.dropped_overlap,
            dropped_seam: c.dropped_seam,
            unfitted_views: c.unfitted_views,
            kept_per_view: c
                .keep
                .iter()
                .map(|k| k.iter().filter(|k| **k).count())
                .collect(),
            same_surface_tolerance: params.same_surface_tolerance,
            seam_separation_px: params.seam_separation_px,
        }),
        blocks,
        cell_mm,
    };
    let cloud = PointCloud {
        points_mm: points,
        comments: vec![
            if cut.is_some() {
                "phyllo mosaic: confident points of all views, overlaps cut".into()
            } else {
                "phyllo mosaic: confident points of all views, overlaps kept".into()
            },
            "frame: world (x east, y north, z up); unit: mm".into(),
        ],
        ..PointCloud::default()
    };
    Ok(MosaicRun {
        cloud,
        mesh,
        height_map,
        record,
    })
}

/// Where a [`MosaicRun`] writes.
#[derive(Clone, Debug, Default)]
pub struct MosaicOutputs {
    /// The merged point cloud (binary PLY, mm, world frame: x east, y north, z up), with a JSON
    /// sidecar of the record.
    pub cloud: PathBuf,
    /// The block-mean mesh (binary PLY with faces), when the config builds one.
    pub mesh: Option<PathBuf>,
    /// The height map (PFM, highest world z per cell, mm; NaN where empty) and a JSON sidecar
    /// of its grid, when the config builds one.
    pub height_map: Option<PathBuf>,
}

/// The grid of a height map, for its sidecar.
#[derive(Serialize)]
struct HeightMapInfo {
    x0_mm: f64,
    y0_mm: f64,
    cell_mm: f64,
    width: usize,
    height: usize,
    note: &'static str,
}

impl MosaicRun {
    fn height_map_info(&self) -> Option<HeightMapInfo> {
        self.height_map.as_ref().map(|hm| HeightMapInfo {
            x0_mm: hm.x0_mm,
            y0_mm: hm.y0_mm,
            cell_mm: hm.cell_mm,
            width: hm.z_mm.width(),
            height: hm.z_mm.height(),
            note: "column i covers world x in [x0 + i·cell, x0 + (i+1)·cell); row j covers y in \
                   (y0 − (j+1)·cell, y0 − j·cell]; value: highest z (mm)",
        })
    }
}

impl Report for MosaicRun {
    type Outputs = MosaicOutputs;

    fn write(&self, o: &MosaicOutputs) -> Result<Vec<PathBuf>, Error> {
        crate::error::create_parent(&o.cloud)?;
        phyllo_geometry::ply::write(&o.cloud, &self.cloud)?;
        let mut written = vec![o.cloud.clone(), write_sidecar(&o.cloud, &self.record)?];
        if let (Some(p), Some(mesh)) = (&o.mesh, &self.mesh) {
            crate::error::create_parent(p)?;
            let blocks = self.record.blocks.unwrap_or(0);
            let comments = vec![
                format!("phyllo mosaic: {blocks}x{blocks} block means per view"),
                "frame: world (x east, y north, z up); unit: mm".to_string(),
            ];
            phyllo_geometry::ply::write_mesh(p, mesh, &comments)?;
            written.push(p.clone());
        }
        if let (Some(p), Some(hm), Some(info)) =
            (&o.height_map, &self.height_map, self.height_map_info())
        {
            write_map(p, &hm.z_mm)?;
            written.push(p.clone());
            written.push(write_sidecar(p, &info)?);
        }
        Ok(written)
    }

    fn summary(&self, o: &MosaicOutputs, written: &[PathBuf]) -> serde_json::Value {
        let mesh = o.mesh.as_ref().and(self.mesh.as_ref());
        serde_json::json!({
            "record": json(&self.record),
            "outputs": display_paths(written),
            "mesh_vertices": mesh.map(|m| m.vertices.len()),
            "mesh_faces": mesh.map(|m| m.faces.len()),
            "height_map": o.height_map.as_ref().and(self.height_map_info()).map(|i| json(&i)),
        })
    }

    fn text(&self, _: &MosaicOutputs, written: &[PathBuf]) -> String {
        let cut = match &self.record.cut {
            Some(c) => format!(
                " ({} dropped where a view sees the surface better, {} at the seams)",
                c.dropped_overlap, c.dropped_seam
            ),
            None => " (overlaps kept)".into(),
        };
        format!(
            "{} views, {} points in the world frame{cut}; wrote {}",
            self.record.views.len(),
            self.record.points,
            display_paths(written).join(", ")
        )
    }
}
