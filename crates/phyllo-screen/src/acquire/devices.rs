//! The device layer: small traits for a camera, a stage and a trigger, which the simulated rig
//! and the hardware drivers implement. Every call blocks until the device has done it.

use phyllo::image::io::DynImage;
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// Exposure settings of one capture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Exposure {
    /// Exposure time (µs).
    pub exposure_us: f64,
    /// Analogue gain (1 = none).
    pub gain: f64,
    /// Frames averaged into one image (the dissertation averages five; Appendix S1).
    pub frames: u32,
}

impl Default for Exposure {
    fn default() -> Self {
        Self {
            exposure_us: 20_000.0,
            gain: 1.0,
            frames: 5,
        }
    }
}

/// What a camera reports with a frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameMeta {
    /// The camera (its driver and model or serial).
    pub device: String,
    /// When the exposure started: seconds on the acquisition clock.
    pub time_s: f64,
    /// The exposure used.
    pub exposure: Exposure,
}

/// One captured image (already averaged over `exposure.frames`).
#[derive(Clone, Debug)]
pub struct Frame {
    /// The image (grey 8 or 16 bit, or RGB).
    pub image: DynImage,
    /// Its metadata.
    pub meta: FrameMeta,
}

/// A camera.
pub trait Camera: Send {
    /// Its name (driver and model or serial), recorded with every frame.
    fn name(&self) -> String;
    /// Captures one image with `exposure`, the mean of `exposure.frames` frames.
    fn capture(&mut self, exposure: &Exposure) -> Result<Frame>;
}

/// A stage position: the X and Y stages and the baseline stage X2 (mm).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StagePosition {
    /// X (mm).
    pub x_mm: f64,
    /// Y (mm).
    pub y_mm: f64,
    /// The baseline stage (mm); 0 for the first image of a pair.
    pub x2_mm: f64,
}

/// A positioning system: the X, Y and baseline axes of one controller.
pub trait Stage: Send {
    /// Its name.
    fn name(&self) -> String;
    /// Moves to `target` and returns when every axis has arrived (settling is the caller's).
    fn move_to(&mut self, target: StagePosition) -> Result<()>;
    /// Where the axes are.
    fn position(&mut self) -> Result<StagePosition>;
    /// Homes every axis (to its reference switch, or to zero).
    fn home(&mut self) -> Result<()>;
}

/// A trigger that fires several cameras at once (the two DSLRs of the leaf-angle rig, §5.1).
pub trait Trigger: Send {
    /// Fires every camera; returns each camera's frame in the order the rig lists them.
    fn fire(&mut self, exposure: &Exposure) -> Result<Vec<Frame>>;
}

/// The clock of an acquisition: real time, or the simulated rig's clock that can run faster.
pub trait Clock: Send + Sync {
    /// Seconds since the Unix epoch on this clock.
    fn now_s(&self) -> f64;
    /// Waits `seconds` on this clock.
    fn sleep_s(&self, seconds: f64);
    /// Clock seconds per wall-clock second; 0 for a clock that skips its waits.
    fn speed(&self) -> f64 {
        1.0
    }
}

/// The wall clock.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallClock;

impl Clock for WallClock {
    fn now_s(&self) -> f64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64())
    }

    fn sleep_s(&self, seconds: f64) {
        if seconds > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(seconds));
        }
    }
}

/// Triggers cameras together, each on a thread of its own released by one barrier, so that
/// their exposures start as close together as the drivers allow; what they report as their
/// start times says how close.
pub struct ThreadTrigger {
    /// The cameras.
    pub cameras: Vec<Box<dyn Camera>>,
}

impl Trigger for ThreadTrigger {
    fn fire(&mut self, exposure: &Exposure) -> Result<Vec<Frame>> {
        let barrier = std::sync::Barrier::new(self.cameras.len());
        std::thread::scope(|s| {
            let handles: Vec<_> = self
                .cameras
                .iter_mut()
                .map(|cam| {
                    let b = &barrier;
                    s.spawn(move || {
                        b.wait();
                        cam.capture(exposure)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(crate::ScreenError::invalid("camera", "its driver panicked"))
                    })
                })
                .collect()
        })
    }
}

/// One capture of a hardware camera: `exposure.frames` frames from `frame`, averaged, with
/// the camera's `name` and the clock time at which the first started.
pub fn capture_averaged(
    name: String,
    clock: &dyn Clock,
    exposure: &Exposure,
    mut frame: impl FnMut() -> Result<DynImage>,
) -> Result<Frame> {
    let t0 = clock.now_s();
    let frames = (0..exposure.frames.max(1))
        .map(|_| frame())
        .collect::<Result<Vec<_>>>()?;
    Ok(Frame {
        image: average(frames)?,
        meta: FrameMeta {
            device: name,
            time_s: t0,
            exposure: exposure.clone(),
        },
    })
}

/// The mean of several frames of one size and pixel type, in that type (rounded); the frames'
/// own type when there is one. An error when they differ.
pub fn average(frames: Vec<DynImage>) -> Result<DynImage> {
    use phyllo::image::Image;
    let mut it = frames.into_iter();
    let Some(first) = it.next() else {
        return Err(crate::ScreenError::invalid("camera", "no frame captured"));
    };
    let rest: Vec<DynImage> = it.collect();
    if rest.is_empty() {
        return Ok(first);
    }
    let n = (rest.len() + 1) as f64;
    let mismatch =
        || crate::ScreenError::invalid("camera", "its frames differ in size or pixel type");
    macro_rules! mean {
        ($variant:ident, $img:expr, $zero:expr, $add:expr, $div:expr) => {{
            let mut acc: Vec<_> = $img.as_slice().iter().map(|v| ($add)($zero, v)).collect();
            for f in &rest {
                let DynImage::$variant(o) = f else {
                    return Err(mismatch());
                };
                if o.width() != $img.width() || o.height() != $img.height() {
                    return Err(mismatch());
                }
                for (a, v) in acc.iter_mut().zip(o.as_slice()) {
                    *a = ($add)(*a, v);
                }
            }
            let data = acc.into_iter().map(|a| ($div)(a)).collect();
            DynImage::$variant(
                Image::from_vec($img.width(), $img.height(), data).map_err(|_| mismatch())?,
            )
        }};
    }
    Ok(match &first {
        DynImage::GrayU8(i) => mean!(
            GrayU8,
            i,
            0.0f64,
            |a: f64, v: &u8| a + f64::from(*v),
            |a: f64| (a / n).round() as u8
        ),
        DynImage::GrayU16(i) => mean!(
            GrayU16,
            i,
            0.0f64,
            |a: f64, v: &u16| a + f64::from(*v),
            |a: f64| (a / n).round() as u16
        ),
        DynImage::RgbU8(i) => mean!(
            RgbU8,
            i,
            [0.0f64; 3],
            |a: [f64; 3], v: &[u8; 3]| [
                a[0] + f64::from(v[0]),
                a[1] + f64::from(v[1]),
                a[2] + f64::from(v[2])
            ],
            |a: [f64; 3]| a.map(|c| (c / n).round() as u8)
        ),
        _ => {
            return Err(crate::ScreenError::invalid(
                "camera",
                "frames of this pixel type cannot be averaged",
            ));
        }
    })
}
