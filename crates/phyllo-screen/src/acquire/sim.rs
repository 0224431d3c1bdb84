//! The simulated rig: a camera on X, Y and X2 stages over leaf discs that float in the wells
//! of the rig's plates, rendered by `phyllo-synth`. The discs grow with a diel pattern of
//! relative growth rate per treatment (day and night rates of the rig's `[sim]` section, for
//! the treatments of the campaign layout), bend as they grow, and sink with the water level;
//! the clock can run faster than real time, or skip every wait. The true area of each disc at
//! any time is known ([`SimWorld::area_mm2`]), so a simulated campaign checks the whole system.
//!
//! Each view shows the well under the camera only: the real rig's wells have walls and the
//! neighbouring wells fall outside the discs' regions of interest, so the simulation leaves
//! them out rather than render 24 wells for every image.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use phyllo::camera::{Camera as PinholeCamera, Distortion, Intrinsics};
use phyllo::image::Image;
use phyllo::image::io::DynImage;
use phyllo::synth::presets::{disc_texture, well_scene, well_water};
use phyllo::synth::render::{RenderSettings, View, render};
use phyllo::synth::scene::{Kind, Object};
use phyllo::synth::shape::Shape;

use super::devices::{Camera, Clock, Exposure, Frame, FrameMeta, Stage, StagePosition};
use super::rig::{Rig, SimSpec};
use crate::error::{Result, ScreenError};

/// The simulated clock: `speed` simulated seconds per wall second, waits skipped when `speed`
/// is 0. It starts at a given time (a resumed acquisition starts where it stopped).
pub struct SimClock {
    speed: f64,
    state: Mutex<(f64, Instant)>,
}

impl SimClock {
    /// A clock at `start_s` (seconds since the epoch) running at `speed` (0: skip waits).
    pub fn new(start_s: f64, speed: f64) -> Self {
        Self {
            speed,
            state: Mutex::new((start_s, Instant::now())),
        }
    }

    /// Sets the clock to `now_s`.
    pub fn set(&self, now_s: f64) {
        if let Ok(mut s) = self.state.lock() {
            *s = (now_s, Instant::now());
        }
    }
}

impl Clock for SimClock {
    fn now_s(&self) -> f64 {
        let Ok(s) = self.state.lock() else {
            return 0.0;
        };
        if self.speed == 0.0 {
            s.0
        } else {
            s.0 + s.1.elapsed().as_secs_f64() * self.speed
        }
    }

    fn sleep_s(&self, seconds: f64) {
        if seconds <= 0.0 {
            return;
        }
        if self.speed == 0.0 {
            if let Ok(mut s) = self.state.lock() {
                s.0 += seconds;
            }
        } else {
            std::thread::sleep(std::time::Duration::from_secs_f64(seconds / self.speed));
        }
    }

    fn speed(&self) -> f64 {
        self.speed
    }
}

/// One simulated leaf disc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimDisc {
    /// The well's centre (mm, world).
    pub centre_mm: [f64; 2],
    /// Initial radius (mm).
    pub radius0_mm: f64,
    /// Rotation about the vertical (°).
    pub spin_deg: f64,
    /// Offset from the well's centre (mm).
    pub offset_mm: [f64; 2],
    /// [day, night] relative growth rate (%/h).
    pub rgr_percent_per_h: [f64; 2],
    /// Texture seed.
    pub seed: u64,
}

/// The radius of a well of a 24-well plate (mm).
pub const WELL_RADIUS_MM: f64 = 7.8;

/// The simulated plates: a disc per acquisition position, and the water.
pub struct SimWorld {
    spec: SimSpec,
    baseline_mm: f64,
    discs: BTreeMap<(String, String), SimDisc>,
    start_s: f64,
}

fn splitmix(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn uniform(x: &mut u64) -> f64 {
    (splitmix(x) >> 11) as f64 / (1u64 << 53) as f64
}

impl SimWorld {
    /// The world of `rig` for a campaign whose layout gives each (plate, well) its treatment;
    /// `start_s` is the campaign's start on the acquisition clock. Every treatment of an
    /// imaged well needs its rates in `[sim] rgr_percent_per_h`.
    pub fn new(
        rig: &Rig,
        treatments: &BTreeMap<(String, String), String>,
        start_s: f64,
    ) -> Result<Self> {
        let spec = rig
            .file
            .sim
            .clone()
            .ok_or_else(|| ScreenError::invalid("rig", "has no [sim] section"))?;
        let baseline_mm = rig.baseline_mm();
        let mut discs = BTreeMap::new();
        for p in &rig.positions {
            let key = (p.plate.clone(), p.well.clone());
            let treatment = treatments.get(&key).ok_or_else(|| {
                ScreenError::invalid(
                    format!("rig position {} {}", p.plate, p.well),
                    "is not in the campaign's layout",
                )
            })?;
            let rgr = *spec.rgr_percent_per_h.get(treatment).ok_or_else(|| {
                ScreenError::invalid(
                    "rig: sim.rgr_percent_per_h",
                    format!("has no [day, night] rates for treatment '{treatment}'"),
                )
            })?;
            let mut s = spec.seed
                ^ crate::blob::sha256_hex(format!("{}/{}", p.plate, p.well).as_bytes())
                    .bytes()
                    .fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
            let r = spec.radius_mm[0] + (spec.radius_mm[1] - spec.radius_mm[0]) * uniform(&mut s);
            discs.insert(
                key,
                SimDisc {
                    // The camera's first and second positions straddle the well's centre.
                    centre_mm: [p.x_mm + baseline_mm / 2.0, p.y_mm],
                    radius0_mm: r,
                    spin_deg: 360.0 * uniform(&mut s),
                    offset_mm: [uniform(&mut s) - 0.5, uniform(&mut s) - 0.5],
                    rgr_percent_per_h: rgr,
                    seed: splitmix(&mut s),
                },
            );
        }
        Ok(Self {
            spec,
            baseline_mm,
            discs,
            start_s,
        })
    }

    /// Hours since the campaign's start at clock time `t_s`.
    pub fn hours(&self, t_s: f64) -> f64 {
        (t_s - self.start_s) / 3600.0
    }

    /// Whether it is day `h` hours after the start.
    pub fn is_day_h(&self, h: f64) -> bool {
        let clock = (self.spec.start_clock_h + h).rem_euclid(24.0);
        clock >= self.spec.day_h[0] && clock < self.spec.day_h[1]
    }

    /// The relative growth rate (%/h) of a disc at `h` hours since the start.
    pub fn rgr_percent_per_h(&self, disc: &SimDisc, h: f64) -> f64 {
        if self.is_day_h(h) {
            disc.rgr_percent_per_h[0]
        } else {
            disc.rgr_percent_per_h[1]
        }
    }

    /// ∫ RGR dt / 100 from the start to `h`: exact, by summing the pieces between the day's
    /// switch times.
    pub fn log_growth(&self, disc: &SimDisc, h: f64) -> f64 {
        let mut t = 0.0;
        let mut acc = 0.0;
        while t < h {
            let clock = (self.spec.start_clock_h + t).rem_euclid(24.0);
            let mut next_switch = [self.spec.day_h[0], self.spec.day_h[1], 24.0]
                .into_iter()
                .filter(|&s| s > clock + 1e-12)
                .fold(f64::INFINITY, f64::min);
            if !next_switch.is_finite() {
                next_switch = 24.0;
            }
            let step = (next_switch - clock).min(h - t);
            acc += self.rgr_percent_per_h(disc, t + step / 2.0) / 100.0 * step;
            t += step;
        }
        acc
    }

    /// The true area (mm², the disc's own surface) of the disc of `plate`/`well` at `t_s`.
    pub fn area_mm2(&self, plate: &str, well: &str, t_s: f64) -> Option<f64> {
        let d = self.discs.get(&(plate.to_string(), well.to_string()))?;
        let h = self.hours(t_s);
        Some(std::f64::consts::PI * d.radius0_mm * d.radius0_mm * self.log_growth(d, h).exp())
    }

    /// The simulated discs.
    pub fn discs(&self) -> &BTreeMap<(String, String), SimDisc> {
        &self.discs
    }

    /// The water's height at `h` hours (mm; 0 at the start, sinking linearly and then staying).
    fn water_mm(&self, h: f64) -> f64 {
        -self.spec.water_drop_mm * (h / self.spec.water_drop_h).clamp(0.0, 1.0)
    }

    /// Renders what the camera at stage position `at` sees at clock time `t_s` (noise-free,
    /// linear grey levels).
    pub fn view(&self, at: StagePosition, t_s: f64) -> phyllo::image::GrayF32 {
        let h = self.hours(t_s);
        let eye_x = at.x_mm + at.x2_mm;
        let eye_y = at.y_mm;
        // The well under the camera: the disc whose centre is nearest the middle of the pair.
        let mid = [at.x_mm + self.baseline_mm / 2.0, at.y_mm];
        let nearest = self.discs.values().min_by(|a, b| {
            let da = (a.centre_mm[0] - mid[0]).hypot(a.centre_mm[1] - mid[1]);
            let db = (b.centre_mm[0] - mid[0]).hypot(b.centre_mm[1] - mid[1]);
            da.total_cmp(&db)
        });
        let water = self.water_mm(h);
        let mut objects = Vec::new();
        // The water fills the well (a 24-well plate's wells are 15.6 mm wide); around it lies
        // the dark, untextured plate.
        let mut w = well_water(water, self.spec.seed ^ 0x3A7E);
        w.shape = Shape::Disc {
            radius_mm: WELL_RADIUS_MM,
        };
        w.world_from_object = Isometry3::translation(mid[0], mid[1], water);
        objects.push(w);
        if let Some(d) = nearest {
            let radius = d.radius0_mm * (self.log_growth(d, h) / 2.0).exp();
            // Discs bend as they grow: radius of curvature from 200 mm toward 80 mm in 72 h.
            let bend = 200.0 / (1.0 + 1.5 * (h / 72.0).clamp(0.0, 1.0));
            let outline: Vec<[f64; 2]> = (0..96)
                .map(|j| {
                    let a = std::f64::consts::TAU * f64::from(j) / 96.0;
                    [radius * a.cos(), radius * a.sin()]
                })
                .collect();
            objects.push(Object {
                id: 2,
                name: "disc".into(),
                kind: Kind::Disc,
                shape: Shape::BentPolygon {
                    outline,
                    radius_mm: bend,
                },
                texture: disc_texture(d.seed),
                world_from_object: Isometry3::from_parts(
                    Translation3::new(
                        d.centre_mm[0] + d.offset_mm[0],
                        d.centre_mm[1] + d.offset_mm[1],
                        water + 0.05,
                    ),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), d.spin_deg.to_radians()),
                ),
            });
        }
        let scene = well_scene(objects);
        let (w, ht, f) = (self.spec.width, self.spec.height, self.spec.focal_px);
        let cam = PinholeCamera::new(
            w,
            ht,
            Intrinsics::new(f, f, f64::from(w) / 2.0 - 0.5, f64::from(ht) / 2.0 - 0.5),
            Distortion::NONE,
        );
        let Ok(cam) = cam else {
            return phyllo::image::GrayF32::new(w as usize, ht as usize, 0.0);
        };
        let z = self.spec.distance_mm;
        let view = View::look_at(
            cam,
            Point3::new(eye_x, eye_y, z),
            Point3::new(eye_x, eye_y, 0.0),
            Vector3::y(),
        );
        let settings = RenderSettings {
            samples_per_axis: 2,
            ..RenderSettings::default()
        };
        render(&scene, &view, &settings).gray_linear
    }

    /// The leaf-disc profile (TOML) of this rig's optics ([`profile_toml`]).
    pub fn profile_toml(&self) -> String {
        profile_toml(&self.spec, self.baseline_mm)
    }
}

/// The leaf-disc profile (TOML) of a simulated rig's optics, for `phyllo screen campaign
/// create`: its focal length and principal point, the baseline, the disparities of the water
/// from its start to its lowest level with a margin, lights as the simulated day, RGR without
/// a running mean.
pub fn profile_toml(s: &SimSpec, baseline_mm: f64) -> String {
    let near = s.focal_px * baseline_mm / s.distance_mm;
    let far = s.focal_px * baseline_mm / (s.distance_mm + s.water_drop_mm);
    let scale = s.focal_px / 1750.0;
    format!(
        "focal_px = {}\nprincipal_point_px = [{}, {}]\nscan_line_angle_deg = 0\n\
         baseline_mm = {}\ndisparities = [{}, {}]\nrgr_running_mean_h = 0\n\
         lights_on_h = {}\nlights_off_h = {}\n[segmentation]\nmin_area_px = {}\n",
        s.focal_px,
        f64::from(s.width) / 2.0 - 0.5,
        f64::from(s.height) / 2.0 - 0.5,
        baseline_mm,
        (far - 30.0 * scale).floor(),
        (near + 30.0 * scale).ceil(),
        (s.day_h[0] - s.start_clock_h).rem_euclid(24.0),
        (s.day_h[1] - s.start_clock_h).rem_euclid(24.0),
        (500.0 * scale * scale).round(),
    )
}

/// The simulated stage: it takes the rig's travel time for every move, on the clock.
pub struct SimStage {
    rig: Rig,
    clock: Arc<dyn Clock>,
    at: Arc<Mutex<StagePosition>>,
}

impl SimStage {
    /// A stage at the origin.
    pub fn new(rig: &Rig, clock: Arc<dyn Clock>) -> Self {
        Self {
            rig: rig.clone(),
            clock,
            at: Arc::new(Mutex::new(StagePosition::default())),
        }
    }

    /// Where the stage is, shared with the simulated camera.
    pub fn shared_position(&self) -> Arc<Mutex<StagePosition>> {
        self.at.clone()
    }
}

impl Stage for SimStage {
    fn name(&self) -> String {
        "sim stage".into()
    }

    fn move_to(&mut self, target: StagePosition) -> Result<()> {
        let from = self.position()?;
        let s = &self.rig.file.stage;
        let x2 =
            s.x2.map_or(0.0, |a| a.motion().time_s(target.x2_mm - from.x2_mm));
        let t =
            s.x.motion()
                .time_s(target.x_mm - from.x_mm)
                .max(s.y.motion().time_s(target.y_mm - from.y_mm))
                .max(x2);
        self.clock.sleep_s(t);
        if let Ok(mut at) = self.at.lock() {
            *at = target;
        }
        Ok(())
    }

    fn position(&mut self) -> Result<StagePosition> {
        self.at
            .lock()
            .map(|a| *a)
            .map_err(|_| ScreenError::invalid("sim stage", "its state is poisoned"))
    }

    fn home(&mut self) -> Result<()> {
        self.move_to(StagePosition::default())
    }
}

/// The simulated camera: renders the world at the stage's position and the clock's time, adds
/// sensor noise to each frame and averages the frames.
pub struct SimCamera {
    world: Arc<SimWorld>,
    clock: Arc<dyn Clock>,
    at: Arc<Mutex<StagePosition>>,
    captures: u64,
}

impl SimCamera {
    /// A camera on the stage whose position `at` is.
    pub fn new(world: Arc<SimWorld>, clock: Arc<dyn Clock>, at: Arc<Mutex<StagePosition>>) -> Self {
        Self {
            world,
            clock,
            at,
            captures: 0,
        }
    }
}

impl Camera for SimCamera {
    fn name(&self) -> String {
        format!(
            "sim camera {}x{} f={} px",
            self.world.spec.width, self.world.spec.height, self.world.spec.focal_px
        )
    }

    fn capture(&mut self, exposure: &Exposure) -> Result<Frame> {
        let at = self
            .at
            .lock()
            .map(|a| *a)
            .map_err(|_| ScreenError::invalid("sim camera", "the stage state is poisoned"))?;
        let t0 = self.clock.now_s();
        let clean = self.world.view(at, t0);
        let frames = exposure.frames.max(1);
        let sigma = self.world.spec.noise * exposure.gain;
        let mut seed =
            self.world.spec.seed ^ (t0 * 1000.0) as u64 ^ self.captures.wrapping_mul(0x5851_F42D);
        self.captures += 1;
        let mut sum = vec![0.0f64; clean.as_slice().len()];
        for _ in 0..frames {
            for (s, &v) in sum.iter_mut().zip(clean.as_slice()) {
                // Box–Muller.
                let u1 = uniform(&mut seed).max(f64::MIN_POSITIVE);
                let u2 = uniform(&mut seed);
                let n = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                *s += f64::from(v) + sigma * n;
            }
        }
        let (w, h) = (clean.width(), clean.height());
        let img = Image::from_vec(
            w,
            h,
            sum.iter()
                .map(|s| (s / f64::from(frames)).round().clamp(0.0, 255.0) as u8)
                .collect(),
        )
        .map_err(|e| ScreenError::invalid("sim camera", e.to_string()))?;
        self.clock
            .sleep_s(exposure.exposure_us * 1e-6 * f64::from(frames));
        Ok(Frame {
            image: DynImage::GrayU8(img),
            meta: FrameMeta {
                device: self.name(),
                time_s: t0,
                exposure: exposure.clone(),
            },
        })
    }
}
