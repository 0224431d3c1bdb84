//! Hardware camera drivers, each behind a cargo feature of its own (they link system
//! libraries): `gphoto2` (DSLRs), `aravis` (GenICam industrial cameras), `v4l2` (USB and other
//! Video4Linux2 cameras). The stage driver for GRBL controllers needs no library and is always
//! built ([`super::grbl`]).

#[cfg(feature = "aravis")]
#[allow(unsafe_code, reason = "the aravis C API")]
pub mod aravis;
#[cfg(feature = "gphoto2")]
#[allow(unsafe_code, reason = "the libgphoto2 C API")]
pub mod gphoto2;
#[cfg(feature = "v4l2")]
#[allow(unsafe_code, reason = "the libv4l2 C API")]
pub mod v4l2;

use std::sync::Arc;

use super::devices::{Camera, Clock};
use super::rig::CameraSpec;
use crate::error::{Result, ScreenError};

/// Opens the hardware camera `spec` names.
pub fn open_camera(spec: &CameraSpec, clock: Arc<dyn Clock>) -> Result<Box<dyn Camera>> {
    let _ = &clock;
    match spec.driver.as_str() {
        #[cfg(feature = "gphoto2")]
        "gphoto2" => Ok(Box::new(gphoto2::Gphoto2Camera::open(&spec.device, clock)?)),
        #[cfg(feature = "aravis")]
        "aravis" => Ok(Box::new(aravis::AravisCamera::open(&spec.device, clock)?)),
        #[cfg(feature = "v4l2")]
        "v4l2" => Ok(Box::new(v4l2::V4l2Camera::open(&spec.device, clock)?)),
        other => Err(ScreenError::invalid(
            "rig: camera.driver",
            format!(
                "the '{other}' camera driver is not built into this phyllo (cargo feature '{other}')"
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::devices::{Exposure, WallClock};

    /// Captures one frame with each built driver's first camera; a driver without a camera
    /// attached says so and is skipped (this machine has none).
    #[test]
    #[allow(clippy::print_stderr, reason = "says which driver was skipped and why")]
    fn each_built_driver_captures_from_its_first_camera_when_one_is_attached() {
        for driver in ["gphoto2", "aravis", "v4l2"] {
            if !super::super::rig::CAMERA_DRIVERS
                .iter()
                .any(|d| d.0 == driver && d.1)
            {
                eprintln!("{driver}: not built (cargo feature '{driver}'), skipped");
                continue;
            }
            let spec = CameraSpec {
                driver: driver.into(),
                device: String::new(),
            };
            match open_camera(&spec, Arc::new(WallClock)) {
                Ok(mut cam) => {
                    let f = cam
                        .capture(&Exposure {
                            frames: 2,
                            ..Exposure::default()
                        })
                        .expect("a frame from the attached camera");
                    let (w, h) = f.image.size();
                    assert!(w > 0 && h > 0, "{driver}: empty frame");
                    eprintln!("{driver}: {} gave {w}×{h}", cam.name());
                }
                Err(e) => eprintln!("{driver}: no camera attached ({e}), skipped"),
            }
        }
    }
}
