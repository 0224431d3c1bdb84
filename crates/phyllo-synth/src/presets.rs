//! Ready-made scenes, each deterministic from a seed.
//!
//! | preset | what |
//! |---|---|
//! | `chessboard` | 20 stereo views of a 9×6 (inner corners) board of 25 mm squares, random poses, a lens with barrel distortion |
//! | `fisheye-chessboard` | 20 stereo views of a 9×6 board of 25 mm squares through two equidistant fisheye lenses (Kannala–Brandt, f = 230 px, about 150° across the 640 px width), boards up to 60° off the axis |
//! | `disc-pair` | one GROWSCREEN 3D pair: three leaf discs at 112 mm, 1280×960, f = 3500 px, 20 mm stage |
//! | `small-baseline` | a textured surface, three leaves and a background seen by one camera on a stage: 5 frames 2 mm apart at 200–400 mm (shift : distance ≈ 1 : 100) |
//! | `leaflet-pairs` | the seed's §5.1 Fig. 3 set-up: a horizontal reference plate and a leaflet at zenith 0°–80°, seen by a converging stereo rig (b = 130 mm, 7.6°) from 20°–70° below horizontal |
//! | `canopy` | 12 soybean-like plants (3 trifoliate leaves each) on soil, leaflet zenith ~ N(45°, 15°) clipped to [0°, 85°], azimuth uniform, parallel stereo rig (b = 200 mm) |
//! | `drought` | two canopies: `control` with zenith ~ N(65.5°, 10°) and `drought` with steeper leaflets ~ N(75°, 7°) (the seed's medians, §5.1) |
//! | `leaf-movement` | a leaflet every 15 min from 00:00 to 10:00, drooping from its base: its midvein's signed inclination is −(50° ± 15°), with a 4 h period that shortens to 70 min after sunrise at 06:00 (§5.1) |
//! | `cylinder-target` | the seed's disc-area calibration target (§5.4): paper discs glued onto a cylinder of radius 8.25 mm at inclinations −36°..+36°, seen from above by the plate's stage camera |
//! | `plate` | a 24-well plate seen from above by a camera on a stage (b = 20 mm): leaf discs floating at a sinking water level, growing with a diel RGR (2.0 %/h by day, 0.8 %/h by night) and bending as they grow, every 1.5 h for 72 h (§5.4) |

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use phyllo_camera::{Camera, Distortion, Intrinsics, StereoRig};

use crate::error::{Result, SynthError};
use crate::output::Shot;
use crate::render::View;
use crate::rng::Rng;
use crate::scene::{Kind, Light, Object, Scene};
use crate::shape::{Shape, leaf_outline};
use crate::texture::{Albedo, LEAF_GREEN, Texture};

/// The preset names.
pub const PRESETS: [&str; 9] = [
    "chessboard",
    "fisheye-chessboard",
    "small-baseline",
    "leaflet-pairs",
    "canopy",
    "drought",
    "leaf-movement",
    "plate",
    "disc-pair",
];

/// Options of the presets that have them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PresetOptions {
    /// `canopy`: mean leaflet zenith (°) of the normal distribution. Default 45°.
    pub canopy_zenith_mean_deg: f64,
    /// `canopy`: standard deviation of the leaflet zenith (°). Default 15°.
    pub canopy_zenith_sd_deg: f64,
    /// `small-baseline`: stage step between frames (mm). Default 2 mm (u_x 4.5–9 px/frame,
    /// for coarse-to-fine flow); 0.2 mm keeps u_x within the 0.2–1 px/frame of plain flow.
    pub small_baseline_step_mm: f64,
}

impl Default for PresetOptions {
    fn default() -> Self {
        Self {
            canopy_zenith_mean_deg: 45.0,
            canopy_zenith_sd_deg: 15.0,
            small_baseline_step_mm: 2.0,
        }
    }
}

/// The shots of preset `name` for `seed`, with default options.
pub fn preset(name: &str, seed: u64) -> Result<Vec<Shot>> {
    preset_with(name, seed, &PresetOptions::default())
}

/// The shots of preset `name` for `seed` and `options`.
pub fn preset_with(name: &str, seed: u64, options: &PresetOptions) -> Result<Vec<Shot>> {
    match name {
        "chessboard" => chessboard(seed, 9, 6, 25.0, 20),
        "fisheye-chessboard" => fisheye_chessboard(seed, 9, 6, 25.0, 20),
        "small-baseline" => Ok(vec![small_baseline(
            seed,
            5,
            options.small_baseline_step_mm,
        )?]),
        "leaflet-pairs" => leaflet_pairs(seed),
        "canopy" => Ok(vec![canopy(
            seed,
            options.canopy_zenith_mean_deg,
            options.canopy_zenith_sd_deg,
        )?]),
        "drought" => {
            let mut control = canopy(seed, 65.5, 10.0)?;
            control.name = "control".into();
            let mut drought = canopy(seed.wrapping_add(1), 75.0, 7.0)?;
            drought.name = "drought".into();
            Ok(vec![control, drought])
        }
        "leaf-movement" => leaf_movement(seed),
        "plate" => plate(seed, 72.0, 1.5),
        "cylinder-target" => Ok(vec![cylinder_target(seed)?]),
        "disc-pair" => Ok(vec![disc_pair(seed)?]),
        _ => Err(SynthError::UnknownPreset {
            name: name.to_string(),
            available: PRESETS.join(", "),
        }),
    }
}

const SKY: Albedo = Albedo {
    rgb: [0.55, 0.6, 0.65],
    nir: 0.3,
};

fn noise(rgb: [f64; 3], variation: f64, feature_mm: f64, nir: f64, seed: u64) -> Texture {
    Texture::Noise {
        rgb,
        variation,
        feature_mm,
        nir,
        seed,
    }
}

fn leaf_texture(seed: u64) -> Texture {
    Texture::Leaf {
        rgb: LEAF_GREEN,
        variation: 0.35,
        feature_mm: 6.0,
        vein_spacing_mm: 7.0,
        dot_mm: 1.0,
        seed,
    }
}

/// The rotation that turns local +z into the upward normal with zenith `zenith_deg` and
/// azimuth `azimuth_deg` (DESIGN.md §3), after spinning the object by `spin_deg` about +z.
pub fn orient(zenith_deg: f64, azimuth_deg: f64, spin_deg: f64) -> UnitQuaternion<f64> {
    let (z, a) = (zenith_deg.to_radians(), azimuth_deg.to_radians());
    let n = Vector3::new(z.sin() * a.sin(), z.sin() * a.cos(), z.cos());
    let tilt = UnitQuaternion::rotation_between(&Vector3::z(), &n)
        .unwrap_or_else(UnitQuaternion::identity);
    tilt * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin_deg.to_radians())
}

fn object(
    id: u16,
    name: String,
    kind: Kind,
    shape: Shape,
    texture: Texture,
    pose: Isometry3<f64>,
) -> Object {
    Object {
        id,
        name,
        kind,
        shape,
        texture,
        world_from_object: pose,
    }
}

/// `count` random stereo views of a board with `cols × rows` inner corners.
pub fn chessboard(
    seed: u64,
    cols: u32,
    rows: u32,
    square_mm: f64,
    count: usize,
) -> Result<Vec<Shot>> {
    let cam = Camera::new(
        640,
        480,
        Intrinsics::new(536.0, 536.0, 321.5, 236.0),
        Distortion::pinhole(-0.26, 0.08, 0.0012, -0.0004, 0.0),
    )?;
    // The right camera 80 mm to the right, turned 2° toward the left one.
    let right_from_left = Isometry3::from_parts(
        Translation3::new(-80.0, 0.6, 0.3),
        UnitQuaternion::from_euler_angles(0.002, (-2.0f64).to_radians(), 0.001),
    );
    let board = BoardSpec {
        cols,
        rows,
        square_mm,
    };
    let placement = Placement {
        distance_boards: (1.4, 2.6),
        offset: (0.25, 0.2),
        tilt_deg: 40.0,
    };
    chessboard_views(
        seed,
        &board,
        count,
        StereoRig::new(cam, cam, right_from_left)?,
        &placement,
    )
}

/// `count` random stereo views of a board with `cols × rows` inner corners through two
/// equidistant fisheye lenses (Kannala & Brandt 2006, OpenCV's `cv::fisheye` model):
/// 640 × 480 px, f = 230 px, the right camera 120 mm to the right and turned 3° inwards. Boards are placed up to about 60° off
/// the optical axis, where a pinhole model cannot follow the lens.
pub fn fisheye_chessboard(
    seed: u64,
    cols: u32,
    rows: u32,
    square_mm: f64,
    count: usize,
) -> Result<Vec<Shot>> {
    let cam = |fx: f64, cx: f64, cy: f64, k1: f64| {
        Camera::new(
            640,
            480,
            Intrinsics::new(fx, fx * 1.001, cx, cy),
            Distortion::fisheye(k1, -0.018, 0.0042, -0.0006),
        )
    };
    let right_from_left = Isometry3::from_parts(
        Translation3::new(-120.0, 0.8, -0.5),
        UnitQuaternion::from_euler_angles(-0.003, (-3.0f64).to_radians(), 0.002),
    );
    let board = BoardSpec {
        cols,
        rows,
        square_mm,
    };
    let placement = Placement {
        distance_boards: (0.8, 1.6),
        offset: (1.2, 0.9),
        tilt_deg: 35.0,
    };
    let rig = StereoRig::new(
        cam(230.0, 322.4, 238.1, 0.052)?,
        cam(227.5, 317.2, 243.6, 0.047)?,
        right_from_left,
    )?;
    chessboard_views(seed, &board, count, rig, &placement)
}

/// A chessboard: inner corners and square size.
struct BoardSpec {
    cols: u32,
    rows: u32,
    square_mm: f64,
}

/// Where [`chessboard_views`] puts the board: its distance in board widths, the largest
/// offset of its centre from the axis per unit distance (x, y), and the largest tilt.
struct Placement {
    distance_boards: (f64, f64),
    offset: (f64, f64),
    tilt_deg: f64,
}

/// `count` random stereo views of a board seen by `rig`, each with every corner in both
/// images.
fn chessboard_views(
    seed: u64,
    spec: &BoardSpec,
    count: usize,
    rig: StereoRig,
    placement: &Placement,
) -> Result<Vec<Shot>> {
    let (cols, rows, square_mm) = (spec.cols, spec.rows, spec.square_mm);
    let (cam, right_cam, right_from_left) = (rig.left, rig.right, rig.right_from_left);
    let (squares_x, squares_y) = (cols + 1, rows + 1);
    let (board_w, board_h) = (
        f64::from(squares_x) * square_mm,
        f64::from(squares_y) * square_mm,
    );
    let corners_local: Vec<[f64; 2]> = (0..rows)
        .flat_map(|j| {
            (0..cols).map(move |i| {
                [
                    (f64::from(i) + 1.0 - f64::from(squares_x) / 2.0) * square_mm,
                    (f64::from(j) + 1.0 - f64::from(squares_y) / 2.0) * square_mm,
                ]
            })
        })
        .collect();
    // World = left camera frame (x right, y down, z forward).
    let left_view = View {
        camera: cam,
        world_from_camera: Isometry3::identity(),
    };
    let right_view = View {
        camera: right_cam,
        world_from_camera: right_from_left.inverse(),
    };
    let mut rng = Rng::new(seed);
    let mut shots = Vec::with_capacity(count);
    for k in 0..count {
        let mut placed = None;
        for _ in 0..500 {
            let z = rng.range(placement.distance_boards.0, placement.distance_boards.1) * board_w;
            let tilt = placement.tilt_deg;
            let rot = UnitQuaternion::from_euler_angles(
                std::f64::consts::PI + rng.range(-tilt, tilt).to_radians(),
                rng.range(-tilt, tilt).to_radians(),
                rng.range(-20.0, 20.0).to_radians(),
            );
            let (ox, oy) = placement.offset;
            let centre = Vector3::new(rng.range(-ox, ox) * z, rng.range(-oy, oy) * z, z);
            let pose = Isometry3::from_parts(centre.into(), rot);
            let world: Vec<[f64; 3]> = corners_local
                .iter()
                .map(|c| pose * Point3::new(c[0], c[1], 0.0))
                .map(|p| [p.x, p.y, p.z])
                .collect();
            let margin = 12.0;
            let visible = |v: &View| {
                let inv = v.world_from_camera.inverse();
                world.iter().all(|c| {
                    v.camera
                        .project(&(inv * Point3::new(c[0], c[1], c[2])).coords)
                        .is_some_and(|(u, vv)| {
                            u > margin
                                && vv > margin
                                && u < f64::from(v.camera.width_px) - margin
                                && vv < f64::from(v.camera.height_px) - margin
                        })
                })
            };
            if visible(&left_view) && visible(&right_view) {
                placed = Some((pose, world));
                break;
            }
        }
        let Some((pose, world)) = placed else {
            return Err(SynthError::Placement {
                preset: "chessboard",
                reason: format!("no pose of view {k} keeps all corners in both images"),
            });
        };
        let board = object(
            1,
            "chessboard".into(),
            Kind::Chessboard,
            Shape::Rect {
                width_mm: board_w + 2.0 * square_mm,
                height_mm: board_h + 2.0 * square_mm,
            },
            Texture::Checker {
                cols: squares_x,
                rows: squares_y,
                square_mm,
            },
            pose,
        );
        let wall = object(
            2,
            "background".into(),
            Kind::Background,
            Shape::Rect {
                width_mm: 40_000.0,
                height_mm: 40_000.0,
            },
            noise([0.45, 0.42, 0.38], 0.3, 80.0, 0.3, seed ^ 0xBAC),
            Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 8.0 * board_w),
                UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
            ),
        );
        let light = Light {
            toward_light: [0.2, -0.3, -1.0],
            ambient: 0.5,
            shadows: false,
        };
        shots.push(Shot {
            name: format!("view_{k:02}"),
            scene: Scene::new(vec![board, wall], light, SKY),
            views: vec![("left".into(), left_view), ("right".into(), right_view)],
            stereo: Some(rig),
            rectified_baseline_mm: None,
            board_corners_world: world,
        });
    }
    Ok(shots)
}

/// One camera on a translation stage: `frames` views `step_mm` apart along the camera's x.
pub fn small_baseline(seed: u64, frames: usize, step_mm: f64) -> Result<Shot> {
    let cam = Camera::new(
        640,
        480,
        Intrinsics::new(900.0, 900.0, 319.5, 239.5),
        Distortion::NONE,
    )?;
    let mut rng = Rng::new(seed);
    // World = first camera frame.
    let mut objects = vec![object(
        1,
        "background".into(),
        Kind::Background,
        Shape::Rect {
            width_mm: 2000.0,
            height_mm: 2000.0,
        },
        noise([0.5, 0.4, 0.3], 0.45, 4.0, 0.25, seed ^ 0x51),
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 400.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI + 0.25, 0.15, 0.0),
        ),
    )];
    for i in 0..3u16 {
        let pose = Isometry3::from_parts(
            Translation3::new(
                rng.range(-60.0, 40.0),
                rng.range(-50.0, 30.0),
                rng.range(200.0, 320.0),
            ),
            UnitQuaternion::from_euler_angles(
                std::f64::consts::PI + rng.range(-0.6, 0.6),
                rng.range(-0.6, 0.6),
                rng.range(0.0, std::f64::consts::TAU),
            ),
        );
        objects.push(object(
            i + 2,
            format!("leaf_{i}"),
            Kind::Leaf,
            Shape::BentPolygon {
                outline: leaf_outline(90.0, 45.0, true, 48),
                radius_mm: rng.range(80.0, 200.0),
            },
            leaf_texture(seed ^ u64::from(i)),
            pose,
        ));
    }
    let light = Light {
        toward_light: [0.3, -0.5, -1.0],
        ambient: 0.4,
        shadows: true,
    };
    let views = (0..frames)
        .map(|k| {
            let pose = Isometry3::translation(k as f64 * step_mm, 0.0, 0.0);
            (
                format!("frame_{k:03}"),
                View {
                    camera: cam,
                    world_from_camera: pose,
                },
            )
        })
        .collect();
    Ok(Shot {
        name: String::new(),
        scene: Scene::new(objects, light, SKY),
        views,
        stereo: None,
        rectified_baseline_mm: Some(step_mm),
        board_corners_world: Vec::new(),
    })
}

/// A stereo rig converging by `convergence_deg` with baseline `baseline_mm`, centred on `eye`
/// and looking at `target` (world frame: x east, y north, z up).
///
/// The centre view looks at `target` with world z up; the cameras sit at ∓`baseline_mm`/2
/// along its x axis and keep its orientation, each turned about its own y axis by half the
/// convergence towards the other. So with `convergence_deg` = 0 the rig is exactly parallel:
/// no roll or pitch between the cameras, whatever the viewing elevation.
pub(crate) fn converging_rig(
    cam: Camera,
    eye: Point3<f64>,
    target: Point3<f64>,
    baseline_mm: f64,
    convergence_deg: f64,
) -> Result<(StereoRig, View, View)> {
    let centre = View::look_at(cam, eye, target, Vector3::z());
    let rotation = centre.world_from_camera.rotation;
    let x_axis = rotation * Vector3::x();
    let y_axis = rotation * Vector3::y_axis();
    let half = convergence_deg.to_radians() / 2.0;
    let place = |sign: f64| {
        let e = eye + x_axis * (sign * baseline_mm / 2.0);
        // About y (image down), a positive angle turns the optical axis towards +x: the
        // left camera (sign −1) turns right, the right camera left.
        let toe_in = UnitQuaternion::from_axis_angle(&y_axis, -sign * half);
        View {
            camera: cam,
            world_from_camera: Isometry3::from_parts(e.coords.into(), toe_in * rotation),
        }
    };
    let (left, right) = (place(-1.0), place(1.0));
    let right_from_left = right.world_from_camera.inverse() * left.world_from_camera;
    Ok((StereoRig::new(cam, cam, right_from_left)?, left, right))
}

fn reference_plate(seed: u64) -> Vec<Object> {
    vec![
        object(
            1,
            "reference".into(),
            Kind::Reference,
            Shape::Rect {
                width_mm: 400.0,
                height_mm: 400.0,
            },
            noise([0.75, 0.72, 0.65], 0.2, 10.0, 0.7, seed ^ 0x4EF),
            Isometry3::identity(),
        ),
        object(
            2,
            "north-mark".into(),
            Kind::Background,
            Shape::Rect {
                width_mm: 20.0,
                height_mm: 60.0,
            },
            Texture::Solid {
                rgb: [0.6, 0.05, 0.05],
                nir: 0.2,
            },
            Isometry3::translation(0.0, 160.0, 0.5),
        ),
    ]
}

/// A leaflet of zenith `zenith_deg` facing south above the reference plate, seen by the
/// seed's converging rig from `elevation_deg` below horizontal.
fn leaflet_shot(
    seed: u64,
    cam: Camera,
    name: String,
    zenith_deg: f64,
    elevation_deg: f64,
) -> Result<Shot> {
    let centre = Point3::new(0.0, 0.0, 120.0);
    // Leaflet facing the cameras (south, azimuth 180°), midrib east–west, centred.
    let pose = Isometry3::from_parts(centre.coords.into(), orient(zenith_deg, 180.0, 0.0))
        * Isometry3::translation(-40.0, 0.0, 0.0);
    leaflet_shot_posed(seed, cam, name, pose, elevation_deg)
}

/// Where the `leaf-movement` leaflet's midvein starts: its base stays there while the
/// leaflet droops and rises (world frame, mm).
pub const LEAF_MOVEMENT_BASE_MM: [f64; 3] = [0.0, 20.0, 140.0];

/// The `leaf-movement` leaflet's pose at a zenith: its midvein runs south (towards the
/// cameras) from [`LEAF_MOVEMENT_BASE_MM`], tipped down by `zenith_deg`, so its signed
/// midvein inclination is `−zenith_deg` and its normal faces south at that zenith. The
/// outline's base is the object origin, its tip `(80, 0)`.
pub fn leaf_movement_pose(zenith_deg: f64) -> Isometry3<f64> {
    let [x, y, z] = LEAF_MOVEMENT_BASE_MM;
    // Object +x (the midvein) to the south, then tipped down about the east–west axis.
    let south = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2);
    let droop = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), zenith_deg.to_radians());
    Isometry3::from_parts(Translation3::new(x, y, z), droop * south)
}

/// A leaflet at `pose` above the reference plate, seen by the seed's converging rig from
/// `elevation_deg` below horizontal.
fn leaflet_shot_posed(
    seed: u64,
    cam: Camera,
    name: String,
    pose: Isometry3<f64>,
    elevation_deg: f64,
) -> Result<Shot> {
    let mut objects = reference_plate(seed);
    let centre = Point3::new(0.0, 0.0, 120.0);
    objects.push(object(
        3,
        "leaflet".into(),
        Kind::Leaf,
        Shape::Polygon {
            outline: leaf_outline(80.0, 42.0, false, 48),
        },
        leaf_texture(seed ^ 0x1EAF),
        pose,
    ));
    let e = elevation_deg.to_radians();
    let eye = centre + Vector3::new(0.0, -e.cos(), e.sin()) * 1000.0;
    let (rig, left, right) = converging_rig(cam, eye, centre, 130.0, 7.6)?;
    Ok(Shot {
        name,
        scene: Scene::new(
            objects,
            Light {
                toward_light: [0.2, -0.6, 1.0],
                ambient: 0.4,
                shadows: true,
            },
            SKY,
        ),
        views: vec![("left".into(), left), ("right".into(), right)],
        stereo: Some(rig),
        rectified_baseline_mm: None,
        board_corners_world: Vec::new(),
    })
}

/// The seed's leaflet-pair validation: zenith 0°..80° × view elevation 20°, 45°, 70°.
pub fn leaflet_pairs(seed: u64) -> Result<Vec<Shot>> {
    let cam = Camera::new(
        800,
        600,
        Intrinsics::new(1500.0, 1500.0, 399.5, 299.5),
        Distortion::NONE,
    )?;
    let mut shots = Vec::new();
    for zenith in [0.0, 20.0, 40.0, 60.0, 80.0] {
        for elevation in [20.0f64, 45.0, 70.0] {
            shots.push(leaflet_shot(
                seed,
                cam,
                format!("zenith_{zenith:02.0}_elevation_{elevation:02.0}"),
                zenith,
                elevation,
            )?);
        }
    }
    Ok(shots)
}

/// Zenith (°) of the `leaf-movement` leaflet at `hours` after midnight: 50° ± 15°, period
/// 4 h until sunrise at 06:00 and 70 min after, phase-continuous at sunrise.
pub fn leaf_movement_zenith_deg(hours: f64) -> f64 {
    let (sunrise, night_h, day_h) = (6.0, 4.0, 70.0 / 60.0);
    let phase = if hours <= sunrise {
        hours / night_h
    } else {
        sunrise / night_h + (hours - sunrise) / day_h
    };
    50.0 + 15.0 * (std::f64::consts::TAU * phase).sin()
}

/// A leaflet filmed every 15 min from 00:00 to 10:00 (41 stereo pairs), drooping from its
/// base ([`leaf_movement_pose`]): its midvein's signed inclination is `−zenith`.
pub fn leaf_movement(seed: u64) -> Result<Vec<Shot>> {
    let cam = Camera::new(
        640,
        480,
        Intrinsics::new(1200.0, 1200.0, 319.5, 239.5),
        Distortion::NONE,
    )?;
    (0..=40)
        .map(|k| {
            let minutes = 15 * k;
            let zenith = leaf_movement_zenith_deg(f64::from(minutes) / 60.0);
            leaflet_shot_posed(
                seed,
                cam,
                format!("t_{:02}h{:02}", minutes / 60, minutes % 60),
                leaf_movement_pose(zenith),
                45.0,
            )
        })
        .collect()
}

/// Relative growth rate (%/h) of the `plate` discs at `hours` since the start (00:00):
/// 2.0 %/h from 06:00 to 22:00, 0.8 %/h at night.
pub fn plate_rgr_percent_per_h(hours: f64) -> f64 {
    let clock = hours.rem_euclid(24.0);
    if (6.0..22.0).contains(&clock) {
        2.0
    } else {
        0.8
    }
}

/// Area factor A(t)/A(0) = exp(∫ RGR dt).
pub fn plate_area_factor(hours: f64) -> f64 {
    // Integrate in 6-minute steps: the RGR changes only at whole hours, so this is exact
    // for the times the preset renders (multiples of 6 min).
    let steps = (hours * 10.0).round() as i64;
    let integral: f64 = (0..steps)
        .map(|i| plate_rgr_percent_per_h((i as f64 + 0.5) / 10.0) / 100.0 * 0.1)
        .sum();
    integral.exp()
}

/// A 24-well plate (4 × 6 wells, pitch 19.3 mm) seen from above by a camera on a stage,
/// every `step_h` hours for `duration_h` hours.
pub fn plate(seed: u64, duration_h: f64, step_h: f64) -> Result<Vec<Shot>> {
    let cam = Camera::new(
        640,
        480,
        Intrinsics::new(1000.0, 1000.0, 319.5, 239.5),
        Distortion::NONE,
    )?;
    let baseline_mm = 20.0;
    let mut rng = Rng::new(seed);
    let pitch = 19.3;
    let wells: Vec<(usize, usize, f64, f64)> = (0..4)
        .flat_map(|r| (0..6).map(move |c| (r, c)))
        .map(|(r, c)| (r, c, (c as f64 - 2.5) * pitch, (1.5 - r as f64) * pitch))
        .collect();
    // Initial disc radius (mm), spin (°) and offset in the well (mm), per well.
    let discs: Vec<(f64, f64, f64, f64)> = wells
        .iter()
        .map(|_| {
            (
                rng.range(3.6, 4.4),
                rng.range(0.0, 360.0),
                rng.range(-0.8, 0.8),
                rng.range(-0.8, 0.8),
            )
        })
        .collect();
    let steps = (duration_h / step_h).round() as usize;
    let mut shots = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let hours = k as f64 * step_h;
        let water_mm = 8.0 - 1.5 * hours / 72.0; // the water level sinks 1.5 mm in 72 h
        let factor = plate_area_factor(hours);
        let mut objects = vec![object(
            1,
            "plate".into(),
            Kind::Background,
            Shape::Rect {
                width_mm: 127.8,
                height_mm: 85.5,
            },
            noise([0.85, 0.85, 0.82], 0.05, 5.0, 0.8, seed ^ 0x9A7E),
            Isometry3::identity(),
        )];
        let mut id = 2u16;
        for (i, &(r, c, x, y)) in wells.iter().enumerate() {
            // The water surface in the well (the plate is drawn as its white bottom).
            objects.push(object(
                id,
                format!("water_{r}{c}"),
                Kind::Background,
                Shape::Disc { radius_mm: 8.0 },
                Texture::Noise {
                    rgb: [0.12, 0.14, 0.18],
                    variation: 0.1,
                    feature_mm: 2.0,
                    nir: 0.05,
                    seed: seed ^ u64::from(id),
                },
                Isometry3::translation(x, y, water_mm),
            ));
            id += 1;
            let (r0, spin, dx, dy) = discs[i];
            let radius = r0 * factor.sqrt();
            // Discs bend as they grow: radius of curvature from 200 mm toward 25 mm.
            let bend = 200.0 / (1.0 + 7.0 * hours / 72.0);
            let outline: Vec<[f64; 2]> = (0..64)
                .map(|j| {
                    let a = std::f64::consts::TAU * f64::from(j) / 64.0;
                    [radius * a.cos(), radius * a.sin()]
                })
                .collect();
            let pose = Isometry3::from_parts(
                Translation3::new(x + dx, y + dy, water_mm + 0.05),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin.to_radians()),
            );
            objects.push(object(
                id,
                format!("disc_{r}{c}"),
                Kind::Disc,
                Shape::BentPolygon {
                    outline,
                    radius_mm: bend,
                },
                leaf_texture(seed ^ 0xD15C ^ i as u64),
                pose,
            ));
            id += 1;
        }
        let eye = Point3::new(-baseline_mm / 2.0, 0.0, 290.0);
        let left = View::look_at(
            cam,
            eye,
            Point3::new(-baseline_mm / 2.0, 0.0, 0.0),
            Vector3::y(),
        );
        let right = left.moved_along_x(baseline_mm);
        let minutes = (hours * 60.0).round() as i64;
        shots.push(Shot {
            name: format!("t_{:03}h{:02}", minutes / 60, minutes % 60),
            scene: Scene::new(
                objects,
                Light {
                    toward_light: [0.1, 0.2, 1.0],
                    ambient: 0.5,
                    shadows: true,
                },
                SKY,
            ),
            views: vec![("left".into(), left), ("right".into(), right)],
            stereo: Some(StereoRig::parallel(cam, baseline_mm)?),
            rectified_baseline_mm: Some(baseline_mm),
            board_corners_world: Vec::new(),
        });
    }
    Ok(shots)
}

/// The water of a GROWSCREEN 3D well: a dark, faintly textured sheet (object id 1) at height
/// `z_mm`, 200 mm square.
pub fn well_water(z_mm: f64, texture_seed: u64) -> Object {
    object(
        1,
        "water".into(),
        Kind::Background,
        Shape::Rect {
            width_mm: 200.0,
            height_mm: 200.0,
        },
        noise([0.1, 0.11, 0.12], 0.2, 2.0, 0.05, texture_seed),
        Isometry3::translation(0.0, 0.0, z_mm),
    )
}

/// A leaf disc's texture: fine, light, bright in NIR.
pub fn disc_texture(seed: u64) -> Texture {
    noise([0.75, 0.75, 0.72], 0.35, 1.0, 0.8, seed)
}

/// A scene lit as GROWSCREEN 3D lights its wells: NIR light from around the camera (no
/// shadows) over a dark surround.
pub fn well_scene(objects: Vec<Object>) -> Scene {
    Scene::new(
        objects,
        Light {
            toward_light: [0.1, 0.2, 1.0],
            ambient: 0.55,
            shadows: false,
        },
        Albedo {
            rgb: [0.1, 0.1, 0.1],
            nir: 0.05,
        },
    )
}

/// One GROWSCREEN 3D acquisition as the seed's set-up sees it: a 1280×960 NIR camera
/// (f = 3500 px) 112 mm above three floating leaf discs (8–10 mm, slightly bent), shifted by a
/// stage 20 mm along x for the second image (disparity ≈ 625 px, inside the seed's 620..680).
pub fn disc_pair(seed: u64) -> Result<Shot> {
    let cam = Camera::new(
        1280,
        960,
        Intrinsics::new(3500.0, 3500.0, 639.5, 479.5),
        Distortion::NONE,
    )?;
    let (distance, baseline_mm) = (112.0, 20.0);
    let mut rng = Rng::new(seed);
    // The first camera sits so that the discs' column is 310 px right of the image centre.
    let x_eye = -310.0 * distance / 3500.0;
    let mut objects = vec![well_water(-4.0, seed ^ 0x3A7E)];
    for (i, y) in [-9.0f64, 0.0, 9.0].into_iter().enumerate() {
        let radius = rng.range(4.0, 5.0);
        let outline: Vec<[f64; 2]> = (0..96)
            .map(|j| {
                let a = std::f64::consts::TAU * f64::from(j) / 96.0;
                [radius * a.cos(), radius * a.sin()]
            })
            .collect();
        objects.push(object(
            2 + i as u16,
            format!("disc_{i}"),
            Kind::Disc,
            Shape::BentPolygon {
                outline,
                radius_mm: rng.range(30.0, 80.0),
            },
            disc_texture(seed ^ (0xD15C + i as u64)),
            Isometry3::from_parts(
                Translation3::new(0.0, y * (1.0 + 0.02 * rng.range(-1.0, 1.0)), 0.0),
                UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    rng.range(0.0, std::f64::consts::TAU),
                ),
            ),
        ));
    }
    let first = View::look_at(
        cam,
        Point3::new(x_eye, 0.0, distance),
        Point3::new(x_eye, 0.0, 0.0),
        Vector3::y(),
    );
    let second = first.moved_along_x(baseline_mm);
    Ok(Shot {
        name: String::new(),
        scene: well_scene(objects),
        views: vec![("first".into(), first), ("second".into(), second)],
        stereo: Some(StereoRig::parallel(cam, baseline_mm)?),
        rectified_baseline_mm: Some(baseline_mm),
        board_corners_world: Vec::new(),
    })
}

/// A stand of soybean-like plants; leaflet zenith ~ N(mean, sd) clipped to [0°, 85°],
/// azimuth uniform.
pub fn canopy(seed: u64, zenith_mean_deg: f64, zenith_sd_deg: f64) -> Result<Shot> {
    canopy_seen_from(
        seed,
        zenith_mean_deg,
        zenith_sd_deg,
        None,
        CanopyView::OBLIQUE,
    )
}

/// Where the canopy presets' stereo rig stands: 1.8 m from the canopy's centre, at
/// `elevation_deg` above the horizon, in the compass direction `azimuth_deg` (clockwise from
/// north, world +y) seen from the canopy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CanopyView {
    /// Height of the rig above the horizon seen from the canopy's centre (degrees).
    pub elevation_deg: f64,
    /// Compass direction from the canopy to the rig (degrees clockwise from north).
    pub azimuth_deg: f64,
}

impl CanopyView {
    /// [`canopy`]'s view: 60° above the horizon, from the south.
    pub const OBLIQUE: Self = Self {
        elevation_deg: 60.0,
        azimuth_deg: 180.0,
    };

    /// The elevation of the hinge angle (degrees): a view 57.5° from the zenith, where a
    /// leaf's projected area averaged over azimuths is about half its area whatever its
    /// inclination (Warren Wilson 1960; Ross 1981), so that leaves of every inclination
    /// show about the same mean size.
    pub const HINGE_ELEVATION_DEG: f64 = 32.5;

    /// A view at the hinge angle from the compass direction `azimuth_deg`.
    pub fn hinge(azimuth_deg: f64) -> Self {
        Self {
            elevation_deg: Self::HINGE_ELEVATION_DEG,
            azimuth_deg,
        }
    }
}

/// [`canopy`] (with `facing`: [`canopy_facing`]'s leaflets, azimuth mean and κ) seen from
/// `view`. The same seed gives the same plants whatever the view, so several views of one
/// canopy can be pooled.
pub fn canopy_seen_from(
    seed: u64,
    zenith_mean_deg: f64,
    zenith_sd_deg: f64,
    facing: Option<(f64, f64)>,
    view: CanopyView,
) -> Result<Shot> {
    let cam = Camera::new(
        1024,
        768,
        Intrinsics::new(1400.0, 1400.0, 511.5, 383.5),
        Distortion::NONE,
    )?;
    let mut rng = Rng::new(seed);
    let mut objects = vec![object(
        1,
        "soil".into(),
        Kind::Background,
        Shape::Rect {
            width_mm: 3000.0,
            height_mm: 3000.0,
        },
        noise([0.42, 0.32, 0.22], 0.4, 15.0, 0.2, seed ^ 0x501),
        Isometry3::identity(),
    )];
    let mut id = 2u16;
    for row in 0..3 {
        for col in 0..4 {
            let base = Vector3::new(
                (f64::from(col) - 1.5) * 220.0 + rng.range(-30.0, 30.0),
                (f64::from(row) - 1.0) * 220.0 + rng.range(-30.0, 30.0),
                0.0,
            );
            for leaf in 0..3 {
                let tip = base
                    + Vector3::new(
                        rng.range(-40.0, 40.0),
                        rng.range(-40.0, 40.0),
                        rng.range(200.0, 380.0) + 40.0 * f64::from(leaf),
                    );
                let heading = rng.range(0.0, 360.0);
                for (k, offset) in [0.0, 100.0, -100.0].into_iter().enumerate() {
                    let zenith = (zenith_mean_deg + zenith_sd_deg * rng.normal()).clamp(0.0, 85.0);
                    let azimuth = match facing {
                        None => rng.range(0.0, 360.0),
                        Some((mean, kappa)) => rng
                            .von_mises(mean.to_radians(), kappa)
                            .to_degrees()
                            .rem_euclid(360.0),
                    };
                    let spin = heading + offset;
                    let pose = Isometry3::from_parts(tip.into(), orient(zenith, azimuth, spin));
                    let (len, wid) = if k == 0 { (80.0, 45.0) } else { (70.0, 40.0) };
                    objects.push(object(
                        id,
                        format!("plant_{row}{col}_leaf_{leaf}_leaflet_{k}"),
                        Kind::Leaf,
                        Shape::Polygon {
                            outline: leaf_outline(len, wid, true, 32),
                        },
                        leaf_texture(seed ^ u64::from(id)),
                        pose,
                    ));
                    id += 1;
                }
            }
        }
    }
    let target = Point3::new(0.0, 0.0, 150.0);
    let (e, a) = (
        view.elevation_deg.to_radians(),
        view.azimuth_deg.to_radians(),
    );
    let eye = target + Vector3::new(a.sin() * e.cos(), a.cos() * e.cos(), e.sin()) * 1800.0;
    let (rig, left, right) = converging_rig(cam, eye, target, 200.0, 0.0)?;
    Ok(Shot {
        name: String::new(),
        scene: Scene::new(
            objects,
            Light {
                toward_light: [0.3, -0.2, 1.0],
                ambient: 0.35,
                shadows: true,
            },
            SKY,
        ),
        views: vec![("left".into(), left), ("right".into(), right)],
        stereo: Some(rig),
        rectified_baseline_mm: Some(200.0),
        board_corners_world: Vec::new(),
    })
}

/// [`canopy`] with leaflets that face one way: azimuth (degrees clockwise from north,
/// world +y) ~ von Mises around `azimuth_mean_deg` with concentration `kappa`, as
/// heliotropic leaflets turned towards the sun.
pub fn canopy_facing(
    seed: u64,
    zenith_mean_deg: f64,
    zenith_sd_deg: f64,
    azimuth_mean_deg: f64,
    kappa: f64,
) -> Result<Shot> {
    canopy_seen_from(
        seed,
        zenith_mean_deg,
        zenith_sd_deg,
        Some((azimuth_mean_deg, kappa)),
        CanopyView::OBLIQUE,
    )
}

/// Paper discs (radius 3 mm) glued onto a cylinder of radius 8.25 mm whose axis runs
/// east–west, at inclinations −36°, −24°, …, +36° around it, seen from above by the `plate`
/// camera on its stage (b = 20 mm). A glued disc follows the cylinder: it is a disc bent
/// with the cylinder's radius, so its true area stays π r².
pub fn cylinder_target(seed: u64) -> Result<Shot> {
    let cam = Camera::new(
        640,
        480,
        Intrinsics::new(1000.0, 1000.0, 319.5, 239.5),
        Distortion::NONE,
    )?;
    let (radius_cyl, radius_disc, baseline_mm) = (8.25, 3.0, 20.0);
    let axis_height = 40.0;
    let mut objects = vec![object(
        1,
        "table".into(),
        Kind::Background,
        Shape::Rect {
            width_mm: 200.0,
            height_mm: 200.0,
        },
        noise([0.2, 0.2, 0.22], 0.2, 4.0, 0.1, seed ^ 0x7AB),
        Isometry3::identity(),
    )];
    // The cylinder itself: a sheet bent all the way round, drawn as two half sheets.
    for (k, spin) in [0.0f64, 180.0].into_iter().enumerate() {
        let half = std::f64::consts::PI * radius_cyl;
        let outline = vec![
            [-half / 2.0, -40.0],
            [half / 2.0, -40.0],
            [half / 2.0, 40.0],
            [-half / 2.0, 40.0],
        ];
        // Bent about local y; local y along world x (the cylinder axis).
        let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), spin.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let top = rot * Vector3::new(0.0, 0.0, -radius_cyl);
        objects.push(object(
            2 + k as u16,
            format!("cylinder_{k}"),
            Kind::Background,
            Shape::BentPolygon {
                outline,
                radius_mm: -radius_cyl,
            },
            noise([0.35, 0.33, 0.3], 0.1, 3.0, 0.3, seed ^ 0xC71),
            Isometry3::from_parts((Vector3::new(0.0, 0.0, axis_height) - top).into(), rot),
        ));
    }
    for (i, inclination) in [-36.0f64, -24.0, -12.0, 0.0, 12.0, 24.0, 36.0]
        .into_iter()
        .enumerate()
    {
        let outline: Vec<[f64; 2]> = (0..64)
            .map(|j| {
                let a = std::f64::consts::TAU * f64::from(j) / 64.0;
                [radius_disc * a.cos(), radius_disc * a.sin()]
            })
            .collect();
        // Each disc sits on the cylinder top turned by its inclination about the axis (x),
        // spread along the axis 9 mm apart.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), inclination.to_radians());
        let rot =
            turn * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let x = (i as f64 - 3.0) * 9.0;
        let surface = turn * Vector3::new(0.0, 0.0, radius_cyl + 0.02);
        objects.push(object(
            4 + i as u16,
            format!("disc_{inclination:+03.0}deg"),
            Kind::Disc,
            Shape::BentPolygon {
                outline,
                radius_mm: -(radius_cyl + 0.02),
            },
            Texture::Solid {
                rgb: [0.9, 0.9, 0.88],
                nir: 0.85,
            },
            Isometry3::from_parts((Vector3::new(x, 0.0, axis_height) + surface).into(), rot),
        ));
    }
    let eye = Point3::new(-baseline_mm / 2.0, 0.0, 200.0);
    let left = View::look_at(
        cam,
        eye,
        Point3::new(-baseline_mm / 2.0, 0.0, 0.0),
        Vector3::y(),
    );
    let right = left.moved_along_x(baseline_mm);
    Ok(Shot {
        name: String::new(),
        scene: Scene::new(
            objects,
            Light {
                toward_light: [0.1, 0.2, 1.0],
                ambient: 0.5,
                shadows: true,
            },
            SKY,
        ),
        views: vec![("left".into(), left), ("right".into(), right)],
        stereo: Some(StereoRig::parallel(cam, baseline_mm)?),
        rectified_baseline_mm: Some(baseline_mm),
        board_corners_world: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rig is what was asked for at every viewing elevation: the baseline along the left
    /// camera's x axis, the optical axes meeting at the convergence angle, no roll between
    /// the cameras (their y axes stay parallel, so a parallel rig needs no rectification).
    #[test]
    fn converging_rig_has_the_asked_geometry_at_any_elevation() {
        let cam = Camera::new(
            640,
            480,
            Intrinsics::new(800.0, 800.0, 319.5, 239.5),
            Distortion::NONE,
        )
        .expect("camera");
        let target = Point3::new(0.0, 0.0, 0.0);
        for elevation_deg in [10.0f64, 45.0, 60.0, 85.0, 89.5] {
            for convergence_deg in [0.0, 7.6] {
                let e = elevation_deg.to_radians();
                let eye = target + Vector3::new(0.0, -e.cos(), e.sin()) * 1500.0;
                let (rig, left, right) =
                    converging_rig(cam, eye, target, 200.0, convergence_deg).expect("rig");
                let r = &rig.right_from_left;
                let case = format!("elevation {elevation_deg}°, convergence {convergence_deg}°");
                assert!((rig.baseline_mm() - 200.0).abs() < 1e-9, "{case}");
                assert!(
                    (rig.convergence_deg() - convergence_deg).abs() < 1e-9,
                    "{case}: {}",
                    rig.convergence_deg()
                );
                // The right camera's y axis seen from the left camera: no roll, no pitch.
                let y = r.rotation.inverse() * Vector3::y();
                assert!((y - Vector3::y()).norm() < 1e-12, "{case}: {y:?}");
                // The left camera's centre in the right frame: along the baseline (−x), when
                // the cameras are parallel.
                if convergence_deg == 0.0 {
                    let t = r.translation.vector;
                    assert!((t - Vector3::new(-200.0, 0.0, 0.0)).norm() < 1e-9, "{t:?}");
                }
                // Both look at the target's side of the scene, symmetric about the centre.
                let mid = (left.world_from_camera.translation.vector
                    + right.world_from_camera.translation.vector)
                    / 2.0;
                assert!((mid - eye.coords).norm() < 1e-9, "{case}");
            }
        }
    }
}
