//! The rig description file (TOML): the devices, the stage axes with their limits and speeds,
//! the baseline stage, the acquisition positions (plates of wells, or free positions in mm),
//! the cycle time and the image format. Everything is checked when the file is read, before
//! anything moves: an unknown device, a position outside the stage limits or a missing baseline
//! is an error naming the file and key.
//!
//! ```toml
//! cycle_h = 1.5            # one pass over every position
//! order = "optimal"        # optimal | raster | serpentine | dijkstra | listed
//! settle_s = 0.3           # after each move
//! format = "png"           # lossless PNG
//!
//! [exposure]
//! exposure_us = 20000
//! gain = 1.0
//! frames = 5               # averaged per image (Appendix S1)
//!
//! [camera]
//! driver = "sim"           # sim | gphoto2 | aravis | v4l2
//!
//! [stage]
//! driver = "sim"           # sim | grbl
//! x = { min_mm = 0, max_mm = 300, speed_mm_s = 20, accel_mm_s2 = 50 }
//! y = { min_mm = 0, max_mm = 200, speed_mm_s = 20, accel_mm_s2 = 50 }
//! x2 = { min_mm = 0, max_mm = 25, speed_mm_s = 10, accel_mm_s2 = 50 }
//!
//! [baseline]
//! mm = 20                  # the stereo baseline, moved by the X2 stage
//!
//! [[plate]]
//! name = "P1"
//! a1_mm = [20, 20]         # the camera's position for well A1 (first image)
//! rows = 4                 # wells A…D
//! columns = 6              # wells 1…6
//! pitch_mm = 19.3
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::devices::Exposure;
use super::order::{AxisMotion, Motion, Order};
use crate::error::{Result, ScreenError};

/// One stage axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Lower travel limit (mm).
    pub min_mm: f64,
    /// Upper travel limit (mm).
    pub max_mm: f64,
    /// Top speed (mm/s).
    pub speed_mm_s: f64,
    /// Acceleration (mm/s²).
    pub accel_mm_s2: f64,
}

impl Axis {
    /// Its motion model.
    pub fn motion(&self) -> AxisMotion {
        AxisMotion {
            speed_mm_s: self.speed_mm_s,
            accel_mm_s2: self.accel_mm_s2,
        }
    }
}

/// The camera section.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// sim, gphoto2, aravis or v4l2.
    pub driver: String,
    /// Which device of the driver: a gphoto2 port (`usb:001,004`), a GenICam device id, a
    /// V4L2 node (`/dev/video0`); the first found when empty.
    #[serde(default)]
    pub device: String,
}

/// The stage section: the controller and its axes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    /// sim or grbl.
    pub driver: String,
    /// The serial port of a GRBL controller.
    #[serde(default)]
    pub port: String,
    /// Its baud rate (default 115200).
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// The X axis.
    pub x: Axis,
    /// The Y axis.
    pub y: Axis,
    /// The baseline axis X2, when the rig has one.
    pub x2: Option<Axis>,
}

fn default_baud() -> u32 {
    115_200
}

/// The stereo baseline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    /// The baseline (mm), moved by the X2 stage.
    pub mm: f64,
}

/// A plate of wells at regular pitch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlateSpec {
    /// The plate's name in the campaign layout.
    pub name: String,
    /// The camera's position (first image) for well A1 (mm).
    pub a1_mm: [f64; 2],
    /// Rows (A, B, …), along +y.
    pub rows: u32,
    /// Columns (1, 2, …), along +x.
    pub columns: u32,
    /// Well pitch (mm).
    pub pitch_mm: f64,
    /// The wells to image (all when empty), as `A1`, `B3`, ….
    #[serde(default)]
    pub wells: Vec<String>,
}

/// A free acquisition position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreePosition {
    /// The plate it belongs to in the layout.
    pub plate: String,
    /// The well.
    pub well: String,
    /// X (mm).
    pub x_mm: f64,
    /// Y (mm).
    pub y_mm: f64,
}

/// The simulated rig's world (used with the `sim` drivers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSpec {
    /// Seed of the discs' sizes, textures and sensor noise.
    pub seed: u64,
    /// Simulated seconds per wall-clock second; 0 runs as fast as the computer allows (waits
    /// are skipped).
    pub speed: f64,
    /// Time of day (h) at which the campaign starts.
    pub start_clock_h: f64,
    /// Camera height above the water at the start (mm).
    pub distance_mm: f64,
    /// How far the water sinks over `water_drop_h` (mm).
    pub water_drop_mm: f64,
    /// The time over which it sinks (h).
    pub water_drop_h: f64,
    /// Image width, height (px) and focal length (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length (px).
    pub focal_px: f64,
    /// The discs' initial radius range (mm).
    pub radius_mm: [f64; 2],
    /// Day from/to (clock hours).
    pub day_h: [f64; 2],
    /// Relative growth rate per treatment of the campaign layout: [day, night] (%/h).
    pub rgr_percent_per_h: BTreeMap<String, [f64; 2]>,
    /// Sensor noise (grey levels, standard deviation per frame).
    pub noise: f64,
}

impl Default for SimSpec {
    fn default() -> Self {
        Self {
            seed: 1,
            speed: 0.0,
            start_clock_h: 0.0,
            distance_mm: 115.0,
            water_drop_mm: 5.0,
            water_drop_h: 72.0,
            width: 640,
            height: 480,
            focal_px: 1750.0,
            radius_mm: [3.2, 3.8],
            day_h: [6.0, 22.0],
            rgr_percent_per_h: BTreeMap::new(),
            noise: 2.0,
        }
    }
}

/// Image file format of the acquired images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageFormat {
    /// PNG (lossless, deflate-compressed). TIFF is not offered: phyllo writes TIFF
    /// uncompressed, and the dissertation's images were compressed (PackBits).
    Png,
}

impl ImageFormat {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png => "png",
        }
    }
}

/// A rig file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    /// Cycle time (h).
    pub cycle_h: f64,
    /// Position order.
    #[serde(default = "default_order")]
    pub order: Order,
    /// Settling time after each move (s).
    #[serde(default = "default_settle")]
    pub settle_s: f64,
    /// Image format.
    #[serde(default = "default_format")]
    pub format: ImageFormat,
    /// Exposure of every capture.
    #[serde(default)]
    pub exposure: Exposure,
    /// The camera.
    pub camera: CameraSpec,
    /// The stage controller and axes.
    pub stage: StageSpec,
    /// The baseline.
    pub baseline: Option<Baseline>,
    /// Plates.
    #[serde(default)]
    pub plate: Vec<PlateSpec>,
    /// Free positions.
    #[serde(default)]
    pub position: Vec<FreePosition>,
    /// The simulated world.
    pub sim: Option<SimSpec>,
}

fn default_order() -> Order {
    Order::Optimal
}

fn default_settle() -> f64 {
    0.3
}

fn default_format() -> ImageFormat {
    ImageFormat::Png
}

/// One acquisition position.
#[derive(Clone, Debug, PartialEq)]
pub struct Position {
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// X (mm) of the first image.
    pub x_mm: f64,
    /// Y (mm).
    pub y_mm: f64,
}

/// A checked rig: its file, its positions in acquisition order and its hash.
#[derive(Clone, Debug)]
pub struct Rig {
    /// As written.
    pub file: RigFile,
    /// The positions in the order they are visited each cycle.
    pub positions: Vec<Position>,
    /// The positions as the file lists them.
    pub listed: Vec<Position>,
    /// SHA-256 of the file's canonical JSON.
    pub hash: String,
}

/// Camera drivers this binary knows, with whether it was built with them.
pub const CAMERA_DRIVERS: &[(&str, bool)] = &[
    ("sim", true),
    ("gphoto2", cfg!(feature = "gphoto2")),
    ("aravis", cfg!(feature = "aravis")),
    ("v4l2", cfg!(feature = "v4l2")),
];

/// Stage drivers this binary knows.
pub const STAGE_DRIVERS: &[(&str, bool)] = &[("sim", true), ("grbl", true)];

/// The well name of row `r`, column `c` (0-based): `A1`.
pub fn well_name(r: u32, c: u32) -> String {
    let row = char::from(b'A' + (r % 26) as u8);
    format!("{row}{}", c + 1)
}

impl Rig {
    /// Reads and checks a rig file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ScreenError::io("read", path, e))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and checks a rig file's text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Self> {
        let file: RigFile = toml::from_str(text)
            .map_err(|e| ScreenError::invalid(source.to_string(), e.to_string()))?;
        let bad =
            |key: &str, reason: String| ScreenError::invalid(format!("{source}: {key}"), reason);
        if !(file.cycle_h.is_finite() && file.cycle_h > 0.0) {
            return Err(bad(
                "cycle_h",
                format!("{} is not a positive number of hours", file.cycle_h),
            ));
        }
        if !(file.settle_s.is_finite() && file.settle_s >= 0.0) {
            return Err(bad(
                "settle_s",
                format!("{} is not a time ≥ 0", file.settle_s),
            ));
        }
        if file.exposure.frames == 0
            || !file.exposure.exposure_us.is_finite()
            || file.exposure.exposure_us <= 0.0
        {
            return Err(bad(
                "exposure",
                "frames must be ≥ 1 and exposure_us > 0".into(),
            ));
        }
        check_driver(&file.camera.driver, CAMERA_DRIVERS).map_err(|r| bad("camera.driver", r))?;
        check_driver(&file.stage.driver, STAGE_DRIVERS).map_err(|r| bad("stage.driver", r))?;
        if file.stage.driver == "grbl" && file.stage.port.is_empty() {
            return Err(bad(
                "stage.port",
                "the grbl driver needs the controller's serial port".into(),
            ));
        }
        for (name, axis) in [
            ("x", Some(file.stage.x)),
            ("y", Some(file.stage.y)),
            ("x2", file.stage.x2),
        ] {
            let Some(a) = axis else { continue };
            let ok = [a.min_mm, a.max_mm, a.speed_mm_s, a.accel_mm_s2]
                .iter()
                .all(|v| v.is_finite())
                && a.min_mm < a.max_mm
                && a.speed_mm_s > 0.0
                && a.accel_mm_s2 > 0.0;
            if !ok {
                return Err(bad(
                    &format!("stage.{name}"),
                    "needs min_mm < max_mm and a positive speed_mm_s and accel_mm_s2".into(),
                ));
            }
        }
        let Some(baseline) = file.baseline else {
            return Err(bad(
                "baseline",
                "missing: a stereo rig needs `[baseline] mm = …`".into(),
            ));
        };
        let Some(x2) = file.stage.x2 else {
            return Err(bad(
                "stage.x2",
                "missing: the baseline is moved by the X2 stage".into(),
            ));
        };
        if !(baseline.mm.is_finite() && baseline.mm > 0.0) {
            return Err(bad(
                "baseline.mm",
                format!("{} is not a positive length", baseline.mm),
            ));
        }
        if x2.min_mm > 0.0 || x2.max_mm < baseline.mm {
            return Err(bad(
                "stage.x2",
                format!(
                    "its travel {}..{} mm does not reach from 0 to the baseline {} mm",
                    x2.min_mm, x2.max_mm, baseline.mm
                ),
            ));
        }
        let mut positions = Vec::new();
        for (k, plate) in file.plate.iter().enumerate() {
            let key = format!("plate[{k}] ({})", plate.name);
            if plate.name.is_empty()
                || plate.rows == 0
                || plate.columns == 0
                || !plate.pitch_mm.is_finite()
                || plate.pitch_mm <= 0.0
            {
                return Err(bad(
                    &key,
                    "needs a name, rows ≥ 1, columns ≥ 1 and pitch_mm > 0".into(),
                ));
            }
            let mut all = Vec::new();
            for r in 0..plate.rows {
                for c in 0..plate.columns {
                    all.push((
                        well_name(r, c),
                        plate.a1_mm[0] + f64::from(c) * plate.pitch_mm,
                        plate.a1_mm[1] + f64::from(r) * plate.pitch_mm,
                    ));
                }
            }
            for w in &plate.wells {
                if !all.iter().any(|a| &a.0 == w) {
                    return Err(bad(
                        &format!("{key}.wells"),
                        format!("well {w} is not on the plate"),
                    ));
                }
            }
            for (well, x, y) in all {
                if plate.wells.is_empty() || plate.wells.contains(&well) {
                    positions.push(Position {
                        plate: plate.name.clone(),
                        well,
                        x_mm: x,
                        y_mm: y,
                    });
                }
            }
        }
        for p in &file.position {
            positions.push(Position {
                plate: p.plate.clone(),
                well: p.well.clone(),
                x_mm: p.x_mm,
                y_mm: p.y_mm,
            });
        }
        if positions.is_empty() {
            return Err(bad("plate", "the rig lists no acquisition position".into()));
        }
        let mut seen = std::collections::BTreeSet::new();
        for p in &positions {
            let at = format!("position {} {}", p.plate, p.well);
            if !seen.insert((p.plate.clone(), p.well.clone())) {
                return Err(bad(&at, "listed twice".into()));
            }
            let s = &file.stage;
            let inside = |a: &Axis, v: f64| v.is_finite() && v >= a.min_mm && v <= a.max_mm;
            if !inside(&s.x, p.x_mm) || !inside(&s.y, p.y_mm) {
                return Err(bad(
                    &at,
                    format!(
                        "({}, {}) mm is outside the stage limits x {}..{}, y {}..{} mm",
                        p.x_mm, p.y_mm, s.x.min_mm, s.x.max_mm, s.y.min_mm, s.y.max_mm
                    ),
                ));
            }
        }
        if let Some(sim) = &file.sim {
            let ok = sim.speed.is_finite()
                && sim.speed >= 0.0
                && sim.distance_mm > sim.water_drop_mm
                && sim.water_drop_h > 0.0
                && sim.width >= 16
                && sim.height >= 16
                && sim.focal_px > 0.0
                && sim.radius_mm[0] > 0.0
                && sim.radius_mm[0] <= sim.radius_mm[1]
                && sim.noise >= 0.0;
            if !ok {
                return Err(bad("sim", "speed ≥ 0, distance_mm > water_drop_mm, positive sizes, radius_mm = [min, max]".into()));
            }
        } else if file.camera.driver == "sim" || file.stage.driver == "sim" {
            return Err(bad("sim", "the sim drivers need a `[sim]` section".into()));
        }
        let (_, hash) = crate::campaign::hashed_json(&file)?;
        let points: Vec<[f64; 2]> = positions.iter().map(|p| [p.x_mm, p.y_mm]).collect();
        let order = super::order::order(&points, &Self::motion_of(&file), file.order);
        let listed = positions.clone();
        let positions = order.into_iter().map(|i| positions[i].clone()).collect();
        Ok(Self {
            file,
            positions,
            listed,
            hash,
        })
    }

    fn motion_of(file: &RigFile) -> Motion {
        Motion {
            x: file.stage.x.motion(),
            y: file.stage.y.motion(),
            settle_s: file.settle_s,
        }
    }

    /// The X/Y travel-time model.
    pub fn motion(&self) -> Motion {
        Self::motion_of(&self.file)
    }

    /// The baseline (mm).
    pub fn baseline_mm(&self) -> f64 {
        self.file.baseline.map_or(0.0, |b| b.mm)
    }

    /// The cycle time (s).
    pub fn cycle_s(&self) -> f64 {
        self.file.cycle_h * 3600.0
    }

    /// The positioning time (s) of one cycle through `positions` in their order, the return
    /// to the first included: the X/Y moves with their settling, and at each position the
    /// baseline stage's move out and its settling (its move back overlaps the next X/Y move).
    pub fn cycle_travel_s(&self, positions: &[Position]) -> f64 {
        let m = self.motion();
        let pts: Vec<[f64; 2]> = positions.iter().map(|p| [p.x_mm, p.y_mm]).collect();
        let tour: Vec<usize> = (0..pts.len()).collect();
        let xy = super::order::tour_time_s(&m.matrix(&pts), &tour);
        let x2 = self
            .file
            .stage
            .x2
            .map_or(0.0, |a| a.motion().time_s(self.baseline_mm()));
        xy + pts.len() as f64 * (x2 + self.file.settle_s)
    }

    /// One cycle's positioning time (s) in every order, the rig's own first: the whole
    /// ([`Rig::cycle_travel_s`]) and its X/Y moves alone (with their settling).
    pub fn plan(&self) -> Vec<(Order, f64, f64)> {
        let pts: Vec<[f64; 2]> = self.listed.iter().map(|p| [p.x_mm, p.y_mm]).collect();
        let mut orders = vec![self.file.order];
        for o in [
            Order::Optimal,
            Order::Serpentine,
            Order::Raster,
            Order::Dijkstra,
            Order::Listed,
        ] {
            if !orders.contains(&o) {
                orders.push(o);
            }
        }
        orders
            .into_iter()
            .map(|o| {
                let idx = super::order::order(&pts, &self.motion(), o);
                let tour_xy = super::order::tour_time_s(&self.motion().matrix(&pts), &idx);
                let ps: Vec<Position> = idx.into_iter().map(|i| self.listed[i].clone()).collect();
                (o, self.cycle_travel_s(&ps), tour_xy)
            })
            .collect()
    }
}

fn check_driver(name: &str, known: &[(&str, bool)]) -> std::result::Result<(), String> {
    match known.iter().find(|k| k.0 == name) {
        Some((_, true)) => Ok(()),
        Some((_, false)) => Err(format!(
            "this phyllo was built without the '{name}' driver: build it with `--features {name}`"
        )),
        None => Err(format!(
            "unknown driver '{name}' (known: {})",
            known.iter().map(|k| k.0).collect::<Vec<_>>().join(", ")
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIM: &str = include_str!("../../rigs/sim-24.toml");

    fn err(text: &str) -> String {
        Rig::parse(text, "rig.toml")
            .expect_err("a bad rig")
            .to_string()
    }

    #[test]
    fn the_example_rigs_parse() {
        let r = Rig::parse(SIM, "sim-24.toml").expect("sim-24");
        assert_eq!(r.positions.len(), 24);
        assert_eq!(r.cycle_s(), 5400.0);
        let four =
            Rig::parse(include_str!("../../rigs/growscreen-4x24.toml"), "4x24").expect("4x24");
        assert_eq!(four.positions.len(), 96);
        let plan = four.plan();
        let t = |o| plan.iter().find(|p| p.0 == o).map(|p| p.1).expect("order");
        assert!(t(Order::Optimal) < t(Order::Raster));
        assert!(t(Order::Optimal) <= t(Order::Dijkstra));
    }

    /// Unknown devices, positions outside the limits and a missing baseline are errors that
    /// name the file and the key, before anything moves.
    #[test]
    fn bad_rigs_are_refused_with_the_key() {
        let e = err(&SIM.replace(
            "driver = \"sim\"\n\n[stage]",
            "driver = \"nikon\"\n\n[stage]",
        ));
        assert!(
            e.contains("rig.toml: camera.driver") && e.contains("unknown driver 'nikon'"),
            "{e}"
        );
        let e = err(&SIM.replace("a1_mm = [20, 20]", "a1_mm = [20, 190]"));
        assert!(
            e.contains("position P1 B1") && e.contains("outside the stage limits"),
            "{e}"
        );
        let e = err(&SIM.replace("[baseline]\nmm = 20\n", ""));
        assert!(
            e.contains("rig.toml: baseline") && e.contains("missing"),
            "{e}"
        );
        let e = err(&SIM.replace(
            "x2 = { min_mm = 0, max_mm = 25,",
            "x2 = { min_mm = 0, max_mm = 15,",
        ));
        assert!(
            e.contains("stage.x2") && e.contains("baseline 20 mm"),
            "{e}"
        );
        let e = err(&SIM.replace("cycle_h = 1.5", "cycle_h = -1"));
        assert!(e.contains("cycle_h"), "{e}");
        let e = err(&SIM.replace("[sim]\n", "[sim]\nwarp = 9\n"));
        assert!(e.contains("rig.toml") && e.contains("warp"), "{e}");
        let e = err(&SIM.replace("driver = \"sim\"\nx =", "driver = \"grbl\"\nx ="));
        assert!(e.contains("stage.port"), "{e}");
        let e = err(&SIM.replace(
            "pitch_mm = 19.3",
            "pitch_mm = 19.3\nwells = [\"A1\", \"E9\"]",
        ));
        assert!(e.contains("well E9 is not on the plate"), "{e}");
    }
}
