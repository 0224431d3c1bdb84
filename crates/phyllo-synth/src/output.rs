//! Writing a rendered shot and its ground truth to a folder.

use std::path::Path;

use nalgebra::{Point3, Vector3};
use phyllo_camera::StereoRig;
use phyllo_camera::rigfile::{self, Rig};
use phyllo_image::DynImage;
use phyllo_image::io;
use serde::Serialize;

use crate::error::{Result, SynthError};
use crate::render::{Render, RenderSettings, View, render};
use crate::scene::{Kind, Scene};

/// One scene seen by one or more views, with what is known about it.
#[derive(Clone, Debug)]
pub struct Shot {
    /// Sub-folder of the output ("" for the output folder itself).
    pub name: String,
    /// The scene.
    pub scene: Scene,
    /// Named views: `left`/`right`, `view`, or `frame_000`, `frame_001`, ….
    pub views: Vec<(String, View)>,
    /// The rig, written as `rig.toml` and `rig.yml`.
    pub stereo: Option<StereoRig>,
    /// For rectified set-ups (parallel identical cameras without distortion, or a camera on a
    /// stage): the baseline (mm) between consecutive views; disparity ground truth
    /// `d = f·b/Z` is written for the first view.
    pub rectified_baseline_mm: Option<f64>,
    /// Chessboard inner corners in the world (mm), row by row as OpenCV orders them.
    pub board_corners_world: Vec<[f64; 3]>,
}

/// Ground truth of one object.
#[derive(Clone, Debug, Serialize)]
pub struct ObjectTruth {
    /// Label in the label maps.
    pub id: u16,
    /// Name.
    pub name: String,
    /// Role.
    pub kind: Kind,
    /// True 3D area (mm²).
    pub area_mm2: f64,
    /// Centroid of the surface, world frame (mm).
    pub centroid_world_mm: [f64; 3],
    /// Unit normal at the centroid, world frame, turned upward (z ≥ 0).
    pub normal_world: [f64; 3],
    /// The same normal in the first view's camera frame.
    pub normal_camera: [f64; 3],
    /// Zenith angle (°): between the normal and the world's up axis, on [0, 90].
    pub zenith_deg: f64,
    /// Azimuth (°): compass bearing of the normal's horizontal part, clockwise from north
    /// (+Y), on [0, 360); NaN (null in JSON) for a horizontal surface.
    pub azimuth_deg: f64,
    /// Pixels of the first view that show it.
    pub visible_px: usize,
}

/// What was written for one shot.
#[derive(Clone, Debug, Serialize)]
pub struct ShotSummary {
    /// Sub-folder.
    pub name: String,
    /// Views rendered.
    pub views: Vec<String>,
    /// Ground truth per object.
    pub objects: Vec<ObjectTruth>,
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| SynthError::Output {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Zenith and azimuth (°) of a normal, per DESIGN.md §3 (folded upward).
pub fn zenith_azimuth_deg(n: &Vector3<f64>) -> (f64, f64) {
    let n = if n.z < 0.0 { -n } else { *n }.normalize();
    let zenith = n.z.clamp(-1.0, 1.0).acos().to_degrees();
    let horizontal = n.x.hypot(n.y);
    let azimuth = if horizontal < 1e-12 {
        f64::NAN
    } else {
        n.x.atan2(n.y).to_degrees().rem_euclid(360.0)
    };
    (zenith, azimuth)
}

fn truths(scene: &Scene, first: &View, first_render: &Render) -> Vec<ObjectTruth> {
    let mut visible = std::collections::HashMap::new();
    for &l in first_render.labels.as_slice() {
        *visible.entry(l).or_insert(0usize) += 1;
    }
    scene
        .objects
        .iter()
        .map(|o| {
            let [u, v] = o.shape.centroid_uv();
            let (p, n) = o.shape.point_normal(u, v);
            let pw = o.world_from_object * Point3::new(p[0], p[1], p[2]);
            let nw = o.world_from_object.rotation * Vector3::new(n[0], n[1], n[2]);
            let nw = if nw.z < 0.0 { -nw } else { nw };
            let nc = first.world_from_camera.rotation.inverse() * nw;
            let (zenith_deg, azimuth_deg) = zenith_azimuth_deg(&nw);
            ObjectTruth {
                id: o.id,
                name: o.name.clone(),
                kind: o.kind,
                area_mm2: o.shape.area_mm2(),
                centroid_world_mm: [pw.x, pw.y, pw.z],
                normal_world: [nw.x, nw.y, nw.z],
                normal_camera: [nc.x, nc.y, nc.z],
                zenith_deg,
                azimuth_deg,
                visible_px: visible.get(&o.id).copied().unwrap_or(0),
            }
        })
        .collect()
}

fn csv(objects: &[ObjectTruth]) -> String {
    let mut s = String::from(
        "id,name,kind,area_mm2,centroid_x_mm,centroid_y_mm,centroid_z_mm,normal_x,normal_y,normal_z,\
         normal_cam_x,normal_cam_y,normal_cam_z,zenith_deg,azimuth_deg,visible_px\n",
    );
    for o in objects {
        let kind = serde_json::to_value(o.kind)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let f = |v: f64| {
            if v.is_nan() {
                String::new()
            } else {
                format!("{v:.9}")
            }
        };
        let c = o.centroid_world_mm;
        let n = o.normal_world;
        let m = o.normal_camera;
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            o.id,
            o.name,
            kind,
            f(o.area_mm2),
            f(c[0]),
            f(c[1]),
            f(c[2]),
            f(n[0]),
            f(n[1]),
            f(n[2]),
            f(m[0]),
            f(m[1]),
            f(m[2]),
            f(o.zenith_deg),
            f(o.azimuth_deg),
            o.visible_px
        );
    }
    s
}

/// Renders every view of `shot` and writes images and ground truth under `dir/shot.name`.
///
/// Per view `V`: `V.png` (or `V.jpg` with `jpeg`), `V_depth.pfm` (Z in mm, NaN where
/// nothing), `V_labels.png` (16-bit object ids), `V_corners.json` (projected chessboard
/// corners, px) for boards; for rectified shots `V_disparity.pfm` for the first view; per
/// shot `objects.json`, `objects.csv`, `rig.toml` + `rig.yml` (stereo) or `camera.toml`, and
/// `flat_field.png` when there is vignetting.
pub fn write_shot(
    dir: &Path,
    shot: &Shot,
    settings: &RenderSettings,
    jpeg: bool,
) -> Result<ShotSummary> {
    let out = if shot.name.is_empty() {
        dir.to_path_buf()
    } else {
        dir.join(&shot.name)
    };
    std::fs::create_dir_all(&out).map_err(|source| SynthError::Io {
        path: out.clone(),
        source,
    })?;
    let mut objects = Vec::new();
    for (i, (name, view)) in shot.views.iter().enumerate() {
        let mut s = *settings;
        s.seed = settings.seed.wrapping_add(i as u64 * 0x9E37);
        let r = render(&shot.scene, view, &s);
        let image = if settings.nir {
            DynImage::GrayU8(r.gray.clone())
        } else {
            DynImage::RgbU8(r.rgb.clone())
        };
        io::write(
            out.join(format!("{name}.{}", if jpeg { "jpg" } else { "png" })),
            &image,
        )?;
        io::write(
            out.join(format!("{name}_depth.pfm")),
            &DynImage::GrayF32(r.depth_mm.clone()),
        )?;
        io::write(
            out.join(format!("{name}_labels.png")),
            &DynImage::GrayU16(r.labels.clone()),
        )?;
        if i == 0 {
            if let Some(b) = shot.rectified_baseline_mm {
                let f = view.camera.intrinsics.fx_px;
                let disp = r.depth_mm.map(|z| (f * b / f64::from(z)) as f32);
                io::write(
                    out.join(format!("{name}_disparity.pfm")),
                    &DynImage::GrayF32(disp),
                )?;
            }
            if settings.vignetting > 0.0 {
                io::write(
                    out.join("flat_field.png"),
                    &DynImage::GrayU8(r.flat_field.clone()),
                )?;
            }
            objects = truths(&shot.scene, view, &r);
        }
        if !shot.board_corners_world.is_empty() {
            let inv = view.world_from_camera.inverse();
            let px: Vec<Option<[f64; 2]>> = shot
                .board_corners_world
                .iter()
                .map(|c| {
                    view.camera
                        .project(&(inv * Point3::new(c[0], c[1], c[2])).coords)
                        .map(|(u, v)| [u, v])
                })
                .collect();
            write_json(&out.join(format!("{name}_corners.json")), &px)?;
        }
    }
    write_json(&out.join("objects.json"), &objects)?;
    let csv_path = out.join("objects.csv");
    std::fs::write(&csv_path, csv(&objects)).map_err(|source| SynthError::Io {
        path: csv_path,
        source,
    })?;
    match (&shot.stereo, shot.views.first()) {
        (Some(rig), _) => {
            rigfile::write_toml(&out.join("rig.toml"), &Rig::Stereo(*rig))?;
            rigfile::write_opencv_yaml(&out.join("rig.yml"), &Rig::Stereo(*rig))?;
        }
        (None, Some((_, v))) => {
            rigfile::write_toml(&out.join("camera.toml"), &Rig::Mono(v.camera))?
        }
        (None, None) => {}
    }
    Ok(ShotSummary {
        name: shot.name.clone(),
        views: shot.views.iter().map(|(n, _)| n.clone()).collect(),
        objects,
    })
}
