//! Scene files: a whole synthetic set-up in one documented TOML file, deterministic from its
//! seed. `phyllo synth SCENE.toml -o DIR` renders one.
//!
//! ```toml
//! seed = 7                        # textures and noise
//!
//! [camera]                        # pinhole + Brown–Conrady, pixels
//! width_px = 800
//! height_px = 600
//! intrinsics = { fx_px = 1500.0, fy_px = 1500.0, cx_px = 399.5, cy_px = 299.5 }
//! distortion = { k1 = 0.0, k2 = 0.0, p1 = 0.0, p2 = 0.0 }
//! # a fisheye lens: { model = "fisheye", k1 = 0.05, k2 = 0.0, k3 = 0.0, k4 = 0.0, p1 = 0.0, p2 = 0.0 }
//!
//! [rig]                           # where the camera(s) are; world: x east, y north, z up, mm
//! type = "stereo"                 # "mono", "stereo" or "stage"
//! eye_mm = [0.0, -700.0, 700.0]   # the left camera (or the first stage position)
//! target_mm = [0.0, 0.0, 120.0]   # what it looks at
//! baseline_mm = 130.0             # stereo: between the cameras; stage: per step
//! convergence_deg = 7.6           # stereo only: angle between the optical axes
//! frames = 5                      # stage only
//!
//! [light]
//! toward_light = [0.2, -0.6, 1.0]
//! ambient = 0.4
//! shadows = true
//!
//! [[objects]]
//! name = "leaflet"
//! kind = "leaf"                   # leaf, disc, chessboard, reference, background
//! position_mm = [0.0, 0.0, 120.0] # where the shape's origin goes
//! zenith_deg = 40.0               # tilt of the front normal from straight up
//! azimuth_deg = 180.0             # compass bearing of the tilt, clockwise from north
//! spin_deg = 0.0                  # turn about the normal before tilting
//! shape = { type = "leaf", length_mm = 80.0, width_mm = 42.0, ovate = false }
//! texture = { type = "leaf", rgb = [0.22, 0.45, 0.12], variation = 0.35, feature_mm = 6.0, vein_spacing_mm = 7.0, dot_mm = 1.0, seed = 3 }
//! ```
//!
//! Shapes: `polygon` (`outline`), `bent-polygon` (`outline`, `radius_mm`), `disc`
//! (`radius_mm`), `rect` (`width_mm`, `height_mm`), and the generated `leaf` (`length_mm`,
//! `width_mm`, `ovate`, optional `bend_radius_mm`). Textures: `solid`, `noise`, `leaf`,
//! `checker` (see [`crate::texture::Texture`]).

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use phyllo_camera::{Camera, StereoRig};
use serde::Deserialize;

use crate::error::{Result, SynthError};
use crate::output::Shot;
use crate::presets::orient;
use crate::render::View;
use crate::scene::{Kind, Light, Object, Scene};
use crate::shape::{Shape, leaf_outline};
use crate::texture::{Albedo, Texture};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    seed: u64,
    camera: Camera,
    rig: RigSpec,
    #[serde(default)]
    light: Light,
    #[serde(default = "default_background")]
    background: [f64; 3],
    objects: Vec<ObjectSpec>,
}

fn default_background() -> [f64; 3] {
    [0.55, 0.6, 0.65]
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
enum RigSpec {
    Mono {
        eye_mm: [f64; 3],
        target_mm: [f64; 3],
    },
    Stereo {
        eye_mm: [f64; 3],
        target_mm: [f64; 3],
        baseline_mm: f64,
        #[serde(default)]
        convergence_deg: f64,
    },
    Stage {
        eye_mm: [f64; 3],
        target_mm: [f64; 3],
        baseline_mm: f64,
        frames: usize,
    },
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
enum ShapeSpec {
    Leaf {
        length_mm: f64,
        width_mm: f64,
        #[serde(default)]
        ovate: bool,
        #[serde(default)]
        bend_radius_mm: Option<f64>,
    },
    Polygon {
        outline: Vec<[f64; 2]>,
    },
    BentPolygon {
        outline: Vec<[f64; 2]>,
        radius_mm: f64,
    },
    Disc {
        radius_mm: f64,
    },
    Rect {
        width_mm: f64,
        height_mm: f64,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectSpec {
    name: String,
    kind: Kind,
    position_mm: [f64; 3],
    #[serde(default)]
    zenith_deg: f64,
    #[serde(default)]
    azimuth_deg: f64,
    #[serde(default)]
    spin_deg: f64,
    shape: ShapeSpec,
    texture: Texture,
}

fn bad(path: &Path, reason: impl Into<String>) -> SynthError {
    SynthError::SceneFile {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Reads a scene file into a shot named after the file, and the file's seed.
pub fn read(path: &Path) -> Result<(Shot, u64)> {
    let text =
        phyllo_image::io::read_text_limited(path, MAX_SCENE_FILE_BYTES).map_err(|source| {
            SynthError::Io {
                path: path.to_path_buf(),
                source,
            }
        })?;
    parse(&text, path)
}

/// The largest scene file read (16 MiB: some 100,000 objects).
pub const MAX_SCENE_FILE_BYTES: u64 = 16 << 20;

/// [`read`] on text already read; `path` names it in errors and names the shot.
pub fn parse(text: &str, path: &Path) -> Result<(Shot, u64)> {
    let file: SceneFile = toml::from_str(text).map_err(|e| bad(path, e.to_string()))?;
    file.camera
        .validate()
        .map_err(|e| bad(path, format!("camera: {e}")))?;
    if file.objects.len() > usize::from(u16::MAX) {
        return Err(bad(path, "more than 65535 objects"));
    }
    let mut objects = Vec::with_capacity(file.objects.len());
    for (i, o) in file.objects.iter().enumerate() {
        let key = format!("objects[{i}] ({})", o.name);
        let finite = o
            .position_mm
            .iter()
            .chain([&o.zenith_deg, &o.azimuth_deg, &o.spin_deg])
            .all(|v| v.is_finite());
        if !finite {
            return Err(bad(
                path,
                format!("{key}: position and angles must be finite"),
            ));
        }
        let shape = match &o.shape {
            ShapeSpec::Leaf {
                length_mm,
                width_mm,
                ovate,
                bend_radius_mm,
            } => {
                if !(*length_mm > 0.0 && *width_mm > 0.0) {
                    return Err(bad(
                        path,
                        format!("{key}: length_mm and width_mm must be > 0"),
                    ));
                }
                let outline = leaf_outline(*length_mm, *width_mm, *ovate, 48);
                match bend_radius_mm {
                    Some(r) => Shape::BentPolygon {
                        outline,
                        radius_mm: *r,
                    },
                    None => Shape::Polygon { outline },
                }
            }
            ShapeSpec::Polygon { outline } if outline.len() >= 3 => Shape::Polygon {
                outline: outline.clone(),
            },
            ShapeSpec::BentPolygon { outline, radius_mm } if outline.len() >= 3 => {
                Shape::BentPolygon {
                    outline: outline.clone(),
                    radius_mm: *radius_mm,
                }
            }
            ShapeSpec::Polygon { .. } | ShapeSpec::BentPolygon { .. } => {
                return Err(bad(
                    path,
                    format!("{key}: an outline needs at least 3 vertices"),
                ));
            }
            ShapeSpec::Disc { radius_mm } => Shape::Disc {
                radius_mm: *radius_mm,
            },
            ShapeSpec::Rect {
                width_mm,
                height_mm,
            } => Shape::Rect {
                width_mm: *width_mm,
                height_mm: *height_mm,
            },
        };
        let p = o.position_mm;
        objects.push(Object {
            id: (i + 1) as u16,
            name: o.name.clone(),
            kind: o.kind,
            shape,
            texture: o.texture.clone(),
            world_from_object: Isometry3::from_parts(
                Vector3::new(p[0], p[1], p[2]).into(),
                orient(o.zenith_deg, o.azimuth_deg, o.spin_deg),
            ),
        });
    }
    let scene = Scene::new(
        objects,
        file.light,
        Albedo {
            rgb: file.background,
            nir: 0.3,
        },
    );
    let cam = file.camera;
    let pt = |a: [f64; 3]| Point3::new(a[0], a[1], a[2]);
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scene")
        .to_string();
    let (views, stereo, rectified) = match file.rig {
        RigSpec::Mono { eye_mm, target_mm } => (
            vec![(
                "view".to_string(),
                View::look_at(cam, pt(eye_mm), pt(target_mm), Vector3::z()),
            )],
            None,
            None,
        ),
        RigSpec::Stereo {
            eye_mm,
            target_mm,
            baseline_mm,
            convergence_deg,
        } => {
            let (rig, left, right) = crate::presets::converging_rig(
                cam,
                pt(eye_mm),
                pt(target_mm),
                baseline_mm,
                convergence_deg,
            )
            .map_err(|e| bad(path, format!("rig: {e}")))?;
            let rectified =
                (convergence_deg == 0.0 && cam.distortion.is_none()).then_some(baseline_mm);
            (
                vec![("left".to_string(), left), ("right".to_string(), right)],
                Some::<StereoRig>(rig),
                rectified,
            )
        }
        RigSpec::Stage {
            eye_mm,
            target_mm,
            baseline_mm,
            frames,
        } => {
            let first = View::look_at(cam, pt(eye_mm), pt(target_mm), Vector3::z());
            let views = (0..frames.max(1))
                .map(|k| {
                    (
                        format!("frame_{k:03}"),
                        first.moved_along_x(k as f64 * baseline_mm),
                    )
                })
                .collect();
            (views, None, cam.distortion.is_none().then_some(baseline_mm))
        }
    };
    Ok((
        Shot {
            name,
            scene,
            views,
            stereo,
            rectified_baseline_mm: rectified,
            board_corners_world: Vec::new(),
        },
        file.seed,
    ))
}
