//! The ray caster: supersampled images and exact per-pixel ground truth.

use nalgebra::{Isometry3, Point3, Vector3};
use phyllo_camera::Camera;
use phyllo_image::{GrayF32, Image};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::rng::lattice;
use crate::scene::Scene;

/// A camera placed in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// The camera model (size, intrinsics, distortion).
    pub camera: Camera,
    /// Pose of the camera frame (x right, y down, z forward) in the world (mm).
    pub world_from_camera: Isometry3<f64>,
}

impl View {
    /// A camera at `eye` looking at `target`, with image "up" toward `up` (world frame, mm).
    pub fn look_at(
        camera: Camera,
        eye: Point3<f64>,
        target: Point3<f64>,
        up: Vector3<f64>,
    ) -> Self {
        // Camera frame: z toward the target, y (image down) along −up, x = y × z (image right).
        let z = (target - eye).normalize();
        let x = (-up).cross(&z).normalize();
        let x = if x.norm().is_finite() {
            x
        } else {
            Vector3::x()
        };
        let y = z.cross(&x);
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        Self {
            camera,
            world_from_camera: Isometry3::from_parts(
                eye.coords.into(),
                nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
            ),
        }
    }
}

impl View {
    /// The same camera moved `distance_mm` along its own x axis (a stage step, or the
    /// second camera of a parallel rig), orientation unchanged.
    pub fn moved_along_x(&self, distance_mm: f64) -> Self {
        let x = self.world_from_camera.rotation * Vector3::x();
        let eye = self.world_from_camera.translation.vector + x * distance_mm;
        Self {
            camera: self.camera,
            world_from_camera: Isometry3::from_parts(eye.into(), self.world_from_camera.rotation),
        }
    }
}

/// How to turn light into pixel values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RenderSettings {
    /// Supersampling: `n × n` samples per pixel (at least 4 → 16 samples).
    pub samples_per_axis: u32,
    /// Gain from reflected light to 8-bit values (1.0: a white surface in full light is 255).
    pub exposure: f64,
    /// Standard deviation of additive Gaussian noise (8-bit levels).
    pub noise_sigma: f64,
    /// Shot noise: variance = gain × signal (8-bit levels); 0 for none.
    pub shot_noise_gain: f64,
    /// Vignetting: brightness falls as 1 − a·(r / r_corner)²; 0 for none.
    pub vignetting: f64,
    /// Near-infrared gray images instead of RGB.
    pub nir: bool,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            samples_per_axis: 4,
            exposure: 1.0,
            noise_sigma: 0.0,
            shot_noise_gain: 0.0,
            vignetting: 0.0,
            nir: false,
            seed: 1,
        }
    }
}

/// One rendered view with its ground truth.
#[derive(Clone, Debug)]
pub struct Render {
    /// The image (RGB, or gray in NIR mode).
    pub rgb: Image<[u8; 3]>,
    /// The NIR gray image (when [`RenderSettings::nir`] is set; otherwise luma of `rgb`).
    pub gray: Image<u8>,
    /// `gray` before rounding to 8 bits (same scale, noise included): an ideal sensor.
    pub gray_linear: GrayF32,
    /// Depth Z along the optical axis at each pixel centre (mm); NaN where nothing is hit.
    pub depth_mm: GrayF32,
    /// Object id at each pixel centre; 0 where nothing is hit.
    pub labels: Image<u16>,
    /// The flat-field reference: what a uniform white surface gives (vignetting only).
    pub flat_field: Image<u8>,
}

/// Reflected RGB and NIR light at a hit: Lambertian (two-sided: thin leaves are lit from
/// either side), ambient plus a directional light, with a shadow ray.
fn shade(scene: &Scene, hit: &crate::scene::Hit, point: &Point3<f64>) -> ([f64; 3], f64) {
    let a = scene.objects[hit.object].texture.at(hit.uv[0], hit.uv[1]);
    let l = Vector3::from(scene.light.toward_light).normalize();
    let cos = hit.normal_world.dot(&l).abs();
    let lit = !scene.light.shadows || !scene.occluded(point, &l, f64::INFINITY);
    let k = scene.light.ambient + (1.0 - scene.light.ambient) * if lit { cos } else { 0.0 };
    (a.rgb.map(|c| c * k), a.nir * k)
}

/// A Gaussian deviate from the pixel's hash: reproducible whatever the thread order.
fn pixel_normal(seed: u64, index: u64, channel: u64) -> f64 {
    let i = index as i64;
    let c = channel as i64;
    let u1 = lattice(seed, i, 2 * c).max(f64::MIN_POSITIVE);
    let u2 = lattice(seed, i, 2 * c + 1);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Renders `scene` from `view`.
pub fn render(scene: &Scene, view: &View, settings: &RenderSettings) -> Render {
    let cam = &view.camera;
    let (w, h) = (cam.width_px as usize, cam.height_px as usize);
    let n = settings.samples_per_axis.max(1) as usize;
    let origin = Point3::from(view.world_from_camera.translation.vector);
    let rot = view.world_from_camera.rotation;
    let (cx, cy) = (cam.intrinsics.cx_px, cam.intrinsics.cy_px);
    let corner2 = [
        (0.0, 0.0),
        (w as f64, 0.0),
        (0.0, h as f64),
        (w as f64, h as f64),
    ]
    .iter()
    .map(|(x, y)| (x - cx).powi(2) + (y - cy).powi(2))
    .fold(0.0f64, f64::max)
    .max(1.0);
    let vignette = |u: f64, v: f64| {
        1.0 - settings.vignetting * ((u - cx).powi(2) + (v - cy).powi(2)) / corner2
    };
    // Rays through pixel coordinates; the undistortion of each sample starts from the pixel
    // centre's solution (a few iterations instead of many).
    let trace_px = |u: f64, v: f64, guess: (f64, f64)| {
        let (x, y) = cam.pixel_to_normalized_near(u, v, guess)?;
        let d = rot * Vector3::new(x, y, 1.0);
        scene
            .trace(&origin, &d, f64::INFINITY)
            .map(|hit| (hit, origin + d * hit.t))
    };
    let rows: Vec<_> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut rgb = vec![[0u8; 3]; w];
            let mut gray = vec![0u8; w];
            let mut linear = vec![0f32; w];
            let mut depth = vec![f32::NAN; w];
            let mut labels = vec![0u16; w];
            let mut flat = vec![0u8; w];
            for x in 0..w {
                let centre = cam.pixel_to_normalized(x as f64, y as f64).unwrap_or((
                    (x as f64 - cx) / cam.intrinsics.fx_px,
                    (y as f64 - cy) / cam.intrinsics.fy_px,
                ));
                let mut acc = [0.0f64; 3];
                let mut acc_nir = 0.0f64;
                for j in 0..n {
                    for i in 0..n {
                        let u = x as f64 + (i as f64 + 0.5) / n as f64 - 0.5;
                        let v = y as f64 + (j as f64 + 0.5) / n as f64 - 0.5;
                        let (c, g) = match trace_px(u, v, centre) {
                            Some((hit, p)) => shade(scene, &hit, &p),
                            None => (scene.background.rgb, scene.background.nir),
                        };
                        let vg = vignette(u, v);
                        for k in 0..3 {
                            acc[k] += c[k] * vg;
                        }
                        acc_nir += g * vg;
                    }
                }
                let ns = (n * n) as f64;
                let index = (y * w + x) as u64;
                let sensor = |value: f64, channel: u64| {
                    let s = 255.0 * settings.exposure * value / ns;
                    let mut noisy = s;
                    if settings.noise_sigma > 0.0 {
                        noisy += settings.noise_sigma * pixel_normal(settings.seed, index, channel);
                    }
                    if settings.shot_noise_gain > 0.0 {
                        noisy += (settings.shot_noise_gain * s.max(0.0)).sqrt()
                            * pixel_normal(settings.seed ^ 0x5407, index, channel);
                    }
                    noisy
                };
                let to8 = |value: f64, channel: u64| {
                    sensor(value, channel).round().clamp(0.0, 255.0) as u8
                };
                rgb[x] = [to8(acc[0], 0), to8(acc[1], 1), to8(acc[2], 2)];
                let g = if settings.nir {
                    sensor(acc_nir, 3)
                } else {
                    sensor(0.299 * acc[0] + 0.587 * acc[1] + 0.114 * acc[2], 3)
                };
                gray[x] = g.round().clamp(0.0, 255.0) as u8;
                linear[x] = g as f32;
                flat[x] = (255.0 * settings.exposure * vignette(x as f64, y as f64))
                    .round()
                    .clamp(0.0, 255.0) as u8;
                if let Some((hit, _)) = trace_px(x as f64, y as f64, centre) {
                    depth[x] = hit.t as f32;
                    labels[x] = scene.objects[hit.object].id;
                }
            }
            (rgb, gray, linear, depth, labels, flat)
        })
        .collect();
    let mut out = Render {
        rgb: Image::new(w, h, [0; 3]),
        gray: Image::new(w, h, 0),
        gray_linear: GrayF32::new(w, h, 0.0),
        depth_mm: GrayF32::new(w, h, f32::NAN),
        labels: Image::new(w, h, 0),
        flat_field: Image::new(w, h, 0),
    };
    for (y, (rgb, gray, linear, depth, labels, flat)) in rows.into_iter().enumerate() {
        out.rgb.row_mut(y).copy_from_slice(&rgb);
        out.gray.row_mut(y).copy_from_slice(&gray);
        out.gray_linear.row_mut(y).copy_from_slice(&linear);
        out.depth_mm.row_mut(y).copy_from_slice(&depth);
        out.labels.row_mut(y).copy_from_slice(&labels);
        out.flat_field.row_mut(y).copy_from_slice(&flat);
    }
    out
}
