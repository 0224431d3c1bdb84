//! Rendered leaf-disc wells (the set-up of `phyllo synth`'s well preset): a disc floating on
//! water, seen by a camera at 115 mm that moves 20 mm along x between the two images of a pair
//! (disparity f·20/115).

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use phyllo::camera::{Camera, Distortion, Intrinsics};
use phyllo::image::io::{self, DynImage};
use phyllo::synth::presets::{disc_texture, well_scene, well_water};
use phyllo::synth::render::{RenderSettings, View, render};
use phyllo::synth::scene::{Kind, Object};
use phyllo::synth::shape::Shape;

/// Image size and focal length of a rendered well: `full` 640×480 at f = 1750 px, otherwise
/// 320×240 at f = 875 px (the same geometry at half the resolution).
#[derive(Clone, Copy, Debug)]
pub struct Optics {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Focal length (px).
    pub focal_px: f64,
}

/// 640×480, f = 1750 px.
pub const FULL: Optics = Optics {
    width: 640,
    height: 480,
    focal_px: 1750.0,
};

/// 320×240, f = 875 px.
pub const HALF: Optics = Optics {
    width: 320,
    height: 240,
    focal_px: 875.0,
};

impl Optics {
    /// The leaf-disc profile of this set-up (TOML).
    pub fn profile(&self) -> String {
        let d = self.focal_px * 20.0 / 115.0;
        let scale = self.focal_px / 1750.0;
        format!(
            "focal_px = {}\nprincipal_point_px = [{}, {}]\nscan_line_angle_deg = 0\n\
             disparities = [{}, {}]\nrgr_running_mean_h = 0\n[segmentation]\nmin_area_px = {}\n",
            self.focal_px,
            f64::from(self.width) / 2.0 - 0.5,
            f64::from(self.height) / 2.0 - 0.5,
            (d - 44.0 * scale).round(),
            (d + 36.0 * scale).round(),
            (500.0 * scale * scale).round(),
        )
    }

    /// Renders the pair of one disc of `radius_mm` (or of the empty well) into
    /// `dir/name_{1,2}.png`; returns the two file names.
    pub fn pair(
        &self,
        dir: &Path,
        name: &str,
        radius_mm: Option<f64>,
        seed: u64,
    ) -> (String, String) {
        let mut objects = vec![well_water(-5.0, 3)];
        if let Some(r) = radius_mm {
            objects.push(Object {
                id: 2,
                name: "disc".into(),
                kind: Kind::Disc,
                shape: Shape::Disc { radius_mm: r },
                texture: disc_texture(seed),
                world_from_object: Isometry3::identity(),
            });
        }
        let scene = well_scene(objects);
        let cam = Camera::new(
            self.width,
            self.height,
            Intrinsics::new(
                self.focal_px,
                self.focal_px,
                f64::from(self.width) / 2.0 - 0.5,
                f64::from(self.height) / 2.0 - 0.5,
            ),
            Distortion::NONE,
        )
        .expect("camera");
        let x_eye = -150.0 * 115.0 / 1750.0;
        let first = View::look_at(
            cam,
            Point3::new(x_eye, 0.0, 115.0),
            Point3::new(x_eye, 0.0, 0.0),
            Vector3::y(),
        );
        let second = first.moved_along_x(20.0);
        let settings = RenderSettings {
            samples_per_axis: 2,
            ..RenderSettings::default()
        };
        let mut out = Vec::new();
        for (k, v) in [first, second].iter().enumerate() {
            let r = render(&scene, v, &settings);
            let file = format!("{name}_{}.png", k + 1);
            io::write(dir.join(&file), &DynImage::GrayU8(r.gray)).expect("write a rendered well");
            out.push(file);
        }
        (out[0].clone(), out[1].clone())
    }
}

/// A rendered campaign: `layout.csv`, `captures.csv` and `discs.toml` in `dir`, and the
/// images they name.
pub struct Rendered {
    /// Observations (captures rows).
    pub observations: usize,
}

/// Renders the campaign of the disc tests: two treatments × three wells × three capture
/// cycles (control discs grow 2 %/h, treated ones not) and one empty well (an INVALID pair),
/// on `plates` plates that share the rendered images (plate k's wells are plate 1's images).
pub fn campaign(dir: &Path, optics: Optics, plates: usize, cycles: usize) -> Rendered {
    std::fs::write(dir.join("discs.toml"), optics.profile()).expect("write the profile");
    let mut layout = String::from("plate,well,treatment,genotype,leaf,position\n");
    let mut captures = String::from("capture,time_h,plate,well,first,second\n");
    let mut rendered = Vec::new();
    for w in 0..6u32 {
        let mut per_cycle = Vec::new();
        for k in 0..cycles {
            let t = 1.5 * k as f64;
            let r0 = 3.6 + 0.2 * f64::from(w);
            let rate = if w < 3 { 0.02 } else { 0.0 };
            let r = r0 * (rate * t / 2.0).exp();
            per_cycle.push(optics.pair(dir, &format!("w{w}_t{k}"), Some(r), 10 + u64::from(w)));
        }
        rendered.push(per_cycle);
    }
    let empty = optics.pair(dir, "empty", None, 1);
    let mut observations = 0;
    for plate in 1..=plates {
        for w in 0..6 {
            let treatment = if w < 3 { "control" } else { "glyphosate" };
            layout += &format!("P{plate},A{w},{treatment},Col-0,3,middle\n");
        }
        layout += &format!("P{plate},B0,control,Col-0,3,tip\n");
    }
    for k in 0..cycles {
        for plate in 1..=plates {
            for (w, per_cycle) in rendered.iter().enumerate() {
                let (a, b) = &per_cycle[k];
                captures += &format!("c{k},{},P{plate},A{w},{a},{b}\n", 1.5 * k as f64);
                observations += 1;
            }
            if k == 0 {
                captures += &format!("c0,0,P{plate},B0,{},{}\n", empty.0, empty.1);
                observations += 1;
            }
        }
    }
    std::fs::write(dir.join("layout.csv"), layout).expect("write the layout");
    std::fs::write(dir.join("captures.csv"), captures).expect("write the captures");
    Rendered { observations }
}
