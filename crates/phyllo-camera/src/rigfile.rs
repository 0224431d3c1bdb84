//! Rig files: phyllo's own TOML format, and OpenCV's FileStorage YAML.
//!
//! phyllo's format (`.toml`) names every unit and frame:
//!
//! ```toml
//! format = "phyllo-rig"
//! version = 1
//!
//! [left]                 # the reference camera
//! width_px = 640
//! height_px = 480
//! fx_px = 536.07
//! fy_px = 536.02
//! cx_px = 342.37
//! cy_px = 235.54
//! skew_px = 0.0
//! k1 = -0.265        # Brown–Conrady, OpenCV's order and definition
//! k2 = -0.047
//! p1 = 0.0018
//! p2 = -0.00031
//! k3 = 0.25
//!
//! [right]                # same keys as [left]
//! # ...
//!
//! [right_from_left]      # maps left-camera coordinates into the right camera's frame
//! rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]   # row-major
//! translation_mm = [-80.0, 0.0, 0.0]
//! ```
//!
//! A fisheye camera (the equidistant Kannala–Brandt model, as OpenCV's `cv::fisheye`) says
//! `model = "fisheye"` and gives `k1 k2 k3 k4` without `p1 p2`; `model = "pinhole"` is the
//! default.
//!
//! A file with only `[left]` describes a single camera. OpenCV's format (`.yml`, `.yaml`)
//! holds `M1 D1 M2 D2 R T` as written by OpenCV's `stereo_calib` sample; the image size is
//! stored beside them as `image_width`, `image_height`. A fisheye camera's `D` holds OpenCV's
//! four fisheye coefficients, and the file says `fisheye: 1` (OpenCV's FileStorage has no
//! standard key for the model; without it four coefficients read as k1 k2 p1 p2).

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{CameraError, Result};
use crate::model::{Camera, Distortion, Intrinsics, LensModel};
use crate::stereo::StereoRig;

/// The `format` value of phyllo rig files.
pub const FORMAT: &str = "phyllo-rig";
/// The version of the format this code writes.
pub const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraEntry {
    width_px: u32,
    height_px: u32,
    fx_px: f64,
    fy_px: f64,
    cx_px: f64,
    cy_px: f64,
    #[serde(default)]
    skew_px: f64,
    k1: f64,
    k2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    p1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    p2: Option<f64>,
    #[serde(default)]
    k3: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k4: Option<f64>,
    #[serde(default, skip_serializing_if = "is_pinhole")]
    model: LensModel,
}

fn is_pinhole(m: &LensModel) -> bool {
    *m == LensModel::Pinhole
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseEntry {
    rotation: [[f64; 3]; 3],
    translation_mm: [f64; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    format: String,
    version: u32,
    left: CameraEntry,
    #[serde(skip_serializing_if = "Option::is_none")]
    right: Option<CameraEntry>,
    #[serde(skip_serializing_if = "Option::is_none")]
    right_from_left: Option<PoseEntry>,
}

impl From<&Camera> for CameraEntry {
    fn from(c: &Camera) -> Self {
        let (i, d) = (&c.intrinsics, &c.distortion);
        Self {
            width_px: c.width_px,
            height_px: c.height_px,
            fx_px: i.fx_px,
            fy_px: i.fy_px,
            cx_px: i.cx_px,
            cy_px: i.cy_px,
            skew_px: i.skew_px,
            k1: d.k1,
            k2: d.k2,
            p1: (d.model == LensModel::Pinhole).then_some(d.p1),
            p2: (d.model == LensModel::Pinhole).then_some(d.p2),
            k3: d.k3,
            k4: (d.model == LensModel::Fisheye).then_some(d.k4),
            model: d.model,
        }
    }
}

fn rig_err(path: &Path, reason: impl Into<String>) -> CameraError {
    CameraError::RigFile {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn camera_from(entry: &CameraEntry, key: &str, path: &Path) -> Result<Camera> {
    let distortion = match entry.model {
        LensModel::Pinhole => {
            let need = |name: &str, v: Option<f64>| {
                v.ok_or_else(|| {
                    rig_err(
                        path,
                        format!(
                            "[{key}] has no {name}: a pinhole camera needs k1, k2, p1, p2 \
                             (and optionally k3)"
                        ),
                    )
                })
            };
            if entry.k4.is_some() {
                return Err(rig_err(
                    path,
                    format!("[{key}] k4 is a fisheye coefficient: add model = \"fisheye\""),
                ));
            }
            Distortion::pinhole(
                entry.k1,
                entry.k2,
                need("p1", entry.p1)?,
                need("p2", entry.p2)?,
                entry.k3,
            )
        }
        LensModel::Fisheye => {
            if entry.p1.is_some() || entry.p2.is_some() {
                return Err(rig_err(
                    path,
                    format!(
                        "[{key}] model = \"fisheye\" has no tangential terms: remove p1 and p2"
                    ),
                ));
            }
            Distortion::fisheye(entry.k1, entry.k2, entry.k3, entry.k4.unwrap_or(0.0))
        }
    };
    let cam = Camera {
        width_px: entry.width_px,
        height_px: entry.height_px,
        intrinsics: Intrinsics {
            fx_px: entry.fx_px,
            fy_px: entry.fy_px,
            cx_px: entry.cx_px,
            cy_px: entry.cy_px,
            skew_px: entry.skew_px,
        },
        distortion,
    };
    cam.validate().map_err(|e| match e {
        CameraError::InvalidParameter {
            name,
            value,
            reason,
        } => rig_err(path, format!("{key}.{name} = {value}: {reason}")),
        other => other,
    })?;
    Ok(cam)
}

fn pose_from(entry: &PoseEntry, path: &Path) -> Result<Isometry3<f64>> {
    let r = &entry.rotation;
    let m = Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    );
    if m.iter().any(|v| !v.is_finite()) {
        return Err(rig_err(
            path,
            "right_from_left.rotation has a non-finite entry",
        ));
    }
    let t = entry.translation_mm;
    if t.iter().any(|v| !v.is_finite()) {
        return Err(rig_err(
            path,
            "right_from_left.translation_mm has a non-finite entry",
        ));
    }
    let orth = (m.transpose() * m - Matrix3::identity()).abs().max();
    if orth > 1e-6 || m.determinant() < 0.0 {
        return Err(rig_err(
            path,
            format!("right_from_left.rotation is not a rotation (|RᵀR − I| = {orth:.2e})"),
        ));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    Ok(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        rot,
    ))
}

/// What a rig file holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rig {
    /// One camera.
    Mono(Camera),
    /// Two cameras and their pose.
    Stereo(StereoRig),
}

/// Reads a phyllo TOML rig file.
pub fn read_toml(path: &Path) -> Result<Rig> {
    parse_toml(&read_text(path)?, path)
}

/// Reads a rig file's text, refusing files larger than [`MAX_RIG_FILE_BYTES`].
fn read_text(path: &Path) -> Result<String> {
    crate::read_text_limited(path, MAX_RIG_FILE_BYTES)
}

/// The largest rig file read (1 MiB; a rig file holds a few dozen numbers).
pub const MAX_RIG_FILE_BYTES: u64 = 1 << 20;

/// [`read_toml`] on text already read; `path` names it in errors.
pub fn parse_toml(text: &str, path: &Path) -> Result<Rig> {
    let file: RigFile = toml::from_str(text).map_err(|e| rig_err(path, e.to_string()))?;
    if file.format != FORMAT {
        return Err(rig_err(
            path,
            format!("format = {:?}, expected {FORMAT:?}", file.format),
        ));
    }
    if file.version != VERSION {
        return Err(rig_err(
            path,
            format!(
                "version = {}, this phyllo reads version {VERSION}",
                file.version
            ),
        ));
    }
    let left = camera_from(&file.left, "left", path)?;
    match (file.right, file.right_from_left) {
        (None, None) => Ok(Rig::Mono(left)),
        (Some(r), Some(p)) => {
            let right = camera_from(&r, "right", path)?;
            let pose = pose_from(&p, path)?;
            StereoRig::new(left, right, pose)
                .map(Rig::Stereo)
                .map_err(|e| rig_err(path, e.to_string()))
        }
        (Some(_), None) => Err(rig_err(path, "[right] needs [right_from_left]")),
        (None, Some(_)) => Err(rig_err(path, "[right_from_left] needs [right]")),
    }
}

/// Writes a phyllo TOML rig file.
pub fn write_toml(path: &Path, rig: &Rig) -> Result<()> {
    let text = to_toml(rig, path)?;
    std::fs::write(path, text).map_err(|source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The text of a phyllo TOML rig file ([`write_toml`] writes it); `path` names the rig in
/// errors.
pub fn to_toml(rig: &Rig, path: &Path) -> Result<String> {
    let file = match rig {
        Rig::Mono(c) => RigFile {
            format: FORMAT.into(),
            version: VERSION,
            left: c.into(),
            right: None,
            right_from_left: None,
        },
        Rig::Stereo(s) => {
            let m = s.right_from_left.rotation.to_rotation_matrix().into_inner();
            let t = s.right_from_left.translation.vector;
            RigFile {
                format: FORMAT.into(),
                version: VERSION,
                left: (&s.left).into(),
                right: Some((&s.right).into()),
                right_from_left: Some(PoseEntry {
                    rotation: [
                        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
                    ],
                    translation_mm: [t.x, t.y, t.z],
                }),
            }
        }
    };
    let text = toml::to_string(&file).map_err(|e| rig_err(path, e.to_string()))?;
    let header = "# phyllo rig file: pixels (px), millimetres (mm); camera frames x right, y down, z forward.\n\
                  # right_from_left maps left-camera coordinates into the right camera's frame.\n";
    Ok(format!("{header}{text}"))
}

fn yaml_matrix(name: &str, rows: usize, cols: usize, data: &[f64]) -> String {
    let values: Vec<String> = data.iter().map(|v| format!("{v:.17e}")).collect();
    format!(
        "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
        values.join(", ")
    )
}

fn camera_matrix(c: &Camera) -> [f64; 9] {
    let i = &c.intrinsics;
    [
        i.fx_px, i.skew_px, i.cx_px, 0.0, i.fy_px, i.cy_px, 0.0, 0.0, 1.0,
    ]
}

/// The lens model of every camera of a rig, for OpenCV's files (which hold one).
fn opencv_model(path: &Path, rig: &Rig) -> Result<LensModel> {
    match rig {
        Rig::Mono(c) => Ok(c.distortion.model),
        Rig::Stereo(r) if r.left.distortion.model == r.right.distortion.model => {
            Ok(r.left.distortion.model)
        }
        Rig::Stereo(_) => Err(rig_err(
            path,
            "the cameras have different lens models, which an OpenCV file cannot say: write .toml",
        )),
    }
}

/// Writes OpenCV FileStorage YAML: `M1 D1` for a single camera, `M1 D1 M2 D2 R T` for a rig
/// (as OpenCV's `stereo_calib` sample writes them; T in mm), and `fisheye: 1` for fisheye
/// cameras (whose `D` holds k1..k4).
pub fn write_opencv_yaml(path: &Path, rig: &Rig) -> Result<()> {
    let mut s = String::from("%YAML:1.0\n---\n");
    let left = match rig {
        Rig::Mono(c) => c,
        Rig::Stereo(r) => &r.left,
    };
    s += &format!(
        "image_width: {}\nimage_height: {}\n",
        left.width_px, left.height_px
    );
    if opencv_model(path, rig)? == LensModel::Fisheye {
        s += "fisheye: 1\n";
    }
    let d1 = left.distortion.coefficients();
    s += &yaml_matrix("M1", 3, 3, &camera_matrix(left));
    s += &yaml_matrix("D1", 1, d1.len(), &d1);
    if let Rig::Stereo(r) = rig {
        let d2 = r.right.distortion.coefficients();
        s += &yaml_matrix("M2", 3, 3, &camera_matrix(&r.right));
        s += &yaml_matrix("D2", 1, d2.len(), &d2);
        let m = r.right_from_left.rotation.to_rotation_matrix().into_inner();
        let rows: Vec<f64> = (0..3)
            .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
            .collect();
        s += &yaml_matrix("R", 3, 3, &rows);
        let t: Vector3<f64> = r.right_from_left.translation.vector;
        s += &yaml_matrix("T", 3, 1, &[t.x, t.y, t.z]);
    }
    std::fs::write(path, s).map_err(|source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes OpenCV FileStorage XML with the same nodes as [`write_opencv_yaml`].
pub fn write_opencv_xml(path: &Path, rig: &Rig) -> Result<()> {
    fn matrix(name: &str, rows: usize, cols: usize, data: &[f64]) -> String {
        let values: Vec<String> = data.iter().map(|v| format!("{v:.17e}")).collect();
        format!(
            "<{name} type_id=\"opencv-matrix\">\n  <rows>{rows}</rows>\n  <cols>{cols}</cols>\n  \
             <dt>d</dt>\n  <data>\n    {}</data></{name}>\n",
            values.join(" ")
        )
    }
    let mut s = String::from("<?xml version=\"1.0\"?>\n<opencv_storage>\n");
    let left = match rig {
        Rig::Mono(c) => c,
        Rig::Stereo(r) => &r.left,
    };
    s += &format!(
        "<image_width>{}</image_width>\n<image_height>{}</image_height>\n",
        left.width_px, left.height_px
    );
    if opencv_model(path, rig)? == LensModel::Fisheye {
        s += "<fisheye>1</fisheye>\n";
    }
    let d1 = left.distortion.coefficients();
    s += &matrix("M1", 3, 3, &camera_matrix(left));
    s += &matrix("D1", 1, d1.len(), &d1);
    if let Rig::Stereo(r) = rig {
        let d2 = r.right.distortion.coefficients();
        s += &matrix("M2", 3, 3, &camera_matrix(&r.right));
        s += &matrix("D2", 1, d2.len(), &d2);
        let m = r.right_from_left.rotation.to_rotation_matrix().into_inner();
        let rows: Vec<f64> = (0..3)
            .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
            .collect();
        s += &matrix("R", 3, 3, &rows);
        let t: Vector3<f64> = r.right_from_left.translation.vector;
        s += &matrix("T", 3, 1, &[t.x, t.y, t.z]);
    }
    s += "</opencv_storage>\n";
    std::fs::write(path, s).map_err(|source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a rig file in the format its extension names: `.toml` phyllo's, `.yml`/`.yaml`
/// OpenCV YAML, `.xml` OpenCV XML.
pub fn write(path: &Path, rig: &Rig) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("toml") => write_toml(path, rig),
        Some("yml" | "yaml") => write_opencv_yaml(path, rig),
        Some("xml") => write_opencv_xml(path, rig),
        _ => Err(rig_err(
            path,
            "unknown rig file extension to write (use .toml, .yml, .yaml or .xml)",
        )),
    }
}

fn opencv_camera(
    path: &Path,
    nodes: &std::collections::BTreeMap<String, crate::opencv_storage::Node>,
    m_key: &str,
    d_key: &str,
    size: (u32, u32),
    model: LensModel,
) -> Result<Camera> {
    use crate::opencv_storage::Node;
    let m = match nodes.get(m_key) {
        Some(Node::Matrix {
            rows: 3,
            cols: 3,
            data,
        }) => data,
        Some(_) => return Err(rig_err(path, format!("{m_key} is not a 3x3 matrix"))),
        None => return Err(rig_err(path, format!("missing key {m_key}"))),
    };
    let d = match nodes.get(d_key) {
        Some(Node::Matrix { data, .. }) if matches!(data.len(), 4 | 5 | 8 | 12 | 14) => data,
        Some(_) => {
            return Err(rig_err(
                path,
                format!("{d_key} must hold 4, 5, 8, 12 or 14 coefficients"),
            ));
        }
        None => return Err(rig_err(path, format!("missing key {d_key}"))),
    };
    if model == LensModel::Fisheye && d.len() != 4 {
        return Err(rig_err(
            path,
            format!(
                "{d_key}: a fisheye camera (fisheye: 1) has 4 coefficients, not {}",
                d.len()
            ),
        ));
    }
    if d.len() > 5 && d[5..].iter().any(|&v| v != 0.0) {
        return Err(rig_err(
            path,
            format!("{d_key}: the rational/thin-prism terms beyond k3 are not supported"),
        ));
    }
    let cam = Camera {
        width_px: size.0,
        height_px: size.1,
        intrinsics: Intrinsics {
            fx_px: m[0],
            fy_px: m[4],
            cx_px: m[2],
            cy_px: m[5],
            skew_px: m[1],
        },
        distortion: match model {
            LensModel::Pinhole => {
                Distortion::pinhole(d[0], d[1], d[2], d[3], d.get(4).copied().unwrap_or(0.0))
            }
            LensModel::Fisheye => Distortion::fisheye(d[0], d[1], d[2], d[3]),
        },
    };
    cam.validate().map_err(|e| match e {
        CameraError::InvalidParameter {
            name,
            value,
            reason,
        } => rig_err(path, format!("{m_key}/{d_key}: {name} = {value}: {reason}")),
        other => other,
    })?;
    Ok(cam)
}

/// Reads an OpenCV FileStorage file (YAML or XML): `M1 D1 [M2 D2 R T]` as `stereo_calib`
/// writes them, or `camera_matrix` + `distortion_coefficients` as `calibration` writes them.
///
/// The image size comes from `image_width`/`image_height` in the file, else from
/// `image_size` (OpenCV's stereo sample does not store it).
pub fn read_opencv(path: &Path, image_size: Option<(u32, u32)>) -> Result<Rig> {
    parse_opencv(&read_text(path)?, path, image_size)
}

/// [`read_opencv`] on text already read; `path` names it in errors.
pub fn parse_opencv(text: &str, path: &Path, image_size: Option<(u32, u32)>) -> Result<Rig> {
    use crate::opencv_storage::{self, Node};
    let nodes = opencv_storage::parse(text, path)?;
    let scalar = |k: &str| match nodes.get(k) {
        Some(Node::Scalar(v)) if *v >= 1.0 && *v <= f64::from(u32::MAX) => Some(*v as u32),
        _ => None,
    };
    let size = match (scalar("image_width"), scalar("image_height"), image_size) {
        (Some(w), Some(h), _) => (w, h),
        (_, _, Some(s)) => s,
        _ => {
            return Err(rig_err(
                path,
                "no image_width/image_height in the file: give the image size",
            ));
        }
    };
    let model = match nodes.get("fisheye") {
        None => LensModel::Pinhole,
        Some(Node::Scalar(v)) if *v == 0.0 => LensModel::Pinhole,
        Some(Node::Scalar(v)) if *v == 1.0 => LensModel::Fisheye,
        Some(_) => return Err(rig_err(path, "fisheye must be 0 or 1")),
    };
    if nodes.contains_key("camera_matrix") {
        return opencv_camera(
            path,
            &nodes,
            "camera_matrix",
            "distortion_coefficients",
            size,
            model,
        )
        .map(Rig::Mono);
    }
    let left = opencv_camera(path, &nodes, "M1", "D1", size, model)?;
    if !nodes.contains_key("M2") {
        return Ok(Rig::Mono(left));
    }
    let right = opencv_camera(path, &nodes, "M2", "D2", size, model)?;
    let (r, t) = match (nodes.get("R"), nodes.get("T")) {
        (
            Some(Node::Matrix {
                rows: 3,
                cols: 3,
                data: r,
            }),
            Some(Node::Matrix { data: t, .. }),
        ) if t.len() == 3 => (r, t),
        (None, _) | (_, None) => {
            return Err(rig_err(
                path,
                "has M2/D2 but no R and T (OpenCV's stereo_calib writes them to extrinsics.yml)",
            ));
        }
        _ => return Err(rig_err(path, "R must be 3x3 and T must hold 3 values")),
    };
    let pose = pose_from(
        &PoseEntry {
            rotation: [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            translation_mm: [t[0], t[1], t[2]],
        },
        path,
    )?;
    StereoRig::new(left, right, pose)
        .map(Rig::Stereo)
        .map_err(|e| rig_err(path, e.to_string()))
}

/// Reads any rig file phyllo knows, by extension: `.toml` (phyllo), `.yml`/`.yaml`/`.xml`
/// (OpenCV; `image_size` as in [`read_opencv`]), `.txt` (Middlebury `calib.txt`).
pub fn read(path: &Path, image_size: Option<(u32, u32)>) -> Result<Rig> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("toml") => read_toml(path),
        Some("yml" | "yaml" | "xml") => read_opencv(path, image_size),
        Some("txt") => crate::middlebury::read(path).map(|m| Rig::Stereo(m.rig)),
        _ => Err(rig_err(
            path,
            "unknown rig file extension (use .toml, .yml, .yaml, .xml or calib.txt)",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_written_format_reads_back() {
        let dir =
            std::env::temp_dir().join(format!("phyllo-rigfile-formats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let r = Rig::Stereo(rig());
        for ext in ["toml", "yml", "yaml", "xml"] {
            let p = dir.join(format!("rig.{ext}"));
            write(&p, &r).expect("write");
            let Rig::Stereo(back) = read(&p, None).expect("read back") else {
                panic!("{ext}: not a stereo rig");
            };
            let t = (back.right_from_left.translation.vector
                - rig().right_from_left.translation.vector)
                .norm();
            assert!(t < 1e-9, "{ext}: translation differs by {t}");
            assert!((back.left.intrinsics.fx_px - 536.07).abs() < 1e-9, "{ext}");
            assert_eq!(
                (back.left.width_px, back.left.height_px),
                (640, 480),
                "{ext}"
            );
        }
        assert!(write(&dir.join("rig.json"), &r).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_fisheye_rig_reads_back_in_every_format() {
        let dir =
            std::env::temp_dir().join(format!("phyllo-rigfile-fisheye-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let mut s = rig();
        let d = Distortion::fisheye(0.052, -0.018, 0.0042, -0.0006);
        s.left.distortion = d;
        s.right.distortion = d;
        let r = Rig::Stereo(s);
        for ext in ["toml", "yml", "xml"] {
            let p = dir.join(format!("rig.{ext}"));
            write(&p, &r).expect("write");
            let Rig::Stereo(back) = read(&p, None).expect("read back") else {
                panic!("{ext}: not a stereo rig");
            };
            assert_eq!(back.left.distortion, d, "{ext}");
            assert_eq!(back.right.distortion, d, "{ext}");
        }
        let text = std::fs::read_to_string(dir.join("rig.toml")).expect("toml");
        assert!(
            text.contains("model = \"fisheye\"") && !text.contains("p1"),
            "{text}"
        );
        // Mixed models cannot go into one OpenCV file.
        let mut mixed = s;
        mixed.right.distortion = Distortion::NONE;
        let e = write(&dir.join("mixed.yml"), &Rig::Stereo(mixed)).expect_err("mixed");
        assert!(e.to_string().contains("lens models"), "{e}");
        // A model's missing or foreign coefficients are named.
        let p = Path::new("cam.toml");
        let head = "format = \"phyllo-rig\"\nversion = 1\n[left]\nwidth_px = 640\nheight_px = 480\n\
                    fx_px = 230.0\nfy_px = 230.0\ncx_px = 320.0\ncy_px = 240.0\nk1 = 0.05\nk2 = 0.0\n";
        let e = parse_toml(
            &format!("{head}model = \"fisheye\"\np1 = 0.0\np2 = 0.0\n"),
            p,
        )
        .expect_err("fisheye with p1");
        assert!(e.to_string().contains("remove p1 and p2"), "{e}");
        let e = parse_toml(&format!("{head}k4 = 0.01\n"), p).expect_err("k4 without model");
        assert!(e.to_string().contains("model = \"fisheye\""), "{e}");
        let e = parse_toml(&format!("{head}p1 = 0.0\n"), p).expect_err("no p2");
        assert!(e.to_string().contains("no p2"), "{e}");
        let e = parse_toml(&format!("{head}model = \"kb8\"\n"), p).expect_err("bad model");
        assert!(e.to_string().contains("model"), "{e}");
        let Rig::Mono(c) =
            parse_toml(&format!("{head}model = \"fisheye\"\nk4 = 0.01\n"), p).expect("fisheye")
        else {
            panic!("mono");
        };
        assert_eq!(c.distortion, Distortion::fisheye(0.05, 0.0, 0.0, 0.01));
        let yml = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\nfisheye: 1\n\
                   M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   \
                   data: [ 230., 0., 320., 0., 230., 240., 0., 0., 1. ]\n\
                   D1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n";
        let e = parse_opencv(yml, Path::new("cam.yml"), None).expect_err("5 fisheye terms");
        assert!(e.to_string().contains("4 coefficients"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn rig() -> StereoRig {
        let cam = Camera::new(
            640,
            480,
            Intrinsics::new(536.07, 536.02, 342.37, 235.54),
            Distortion::pinhole(-0.265, -0.047, 0.0018, -0.00031, 0.25),
        )
        .expect("valid");
        let rot = UnitQuaternion::from_euler_angles(0.01, -0.066, 0.003);
        StereoRig::new(
            cam,
            cam,
            Isometry3::from_parts(Translation3::new(-83.5, 1.2, 0.4), rot),
        )
        .expect("valid")
    }

    #[test]
    fn toml_round_trip_is_exact() {
        let dir = std::env::temp_dir().join(format!("phyllo-rigfile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let p = dir.join("rig.toml");
        let r = rig();
        write_toml(&p, &Rig::Stereo(r)).expect("write");
        let Rig::Stereo(back) = read_toml(&p).expect("read") else {
            panic!("stereo rig read as mono")
        };
        assert_eq!(back.left, r.left);
        assert!(
            (back.right_from_left.translation.vector - r.right_from_left.translation.vector).norm()
                < 1e-12
        );
        assert!(
            back.right_from_left
                .rotation
                .angle_to(&r.right_from_left.rotation)
                < 1e-12
        );
        // A NaN is reported with its key.
        let text =
            std::fs::read_to_string(&p)
                .expect("read")
                .replacen("k1 = -0.265", "k1 = nan", 1);
        std::fs::write(&p, text).expect("write");
        let e = read_toml(&p).expect_err("NaN k1");
        assert!(
            e.to_string().contains("left.k1") && e.to_string().contains("rig.toml"),
            "{e}"
        );
        // A missing key too.
        let text = std::fs::read_to_string(&p)
            .expect("read")
            .replacen("fy_px", "fyy_px", 1);
        std::fs::write(&p, text).expect("write");
        let e = read_toml(&p).expect_err("missing key");
        assert!(e.to_string().contains("fy_px"), "{e}");
        write_opencv_yaml(&dir.join("rig.yml"), &Rig::Stereo(r)).expect("yaml");
        let y = std::fs::read_to_string(dir.join("rig.yml")).expect("read");
        assert!(
            y.starts_with("%YAML:1.0")
                && y.contains("M2: !!opencv-matrix")
                && y.contains("T: !!opencv-matrix")
        );
        let _ = std::fs::remove_dir_all(dir);
    }
}
