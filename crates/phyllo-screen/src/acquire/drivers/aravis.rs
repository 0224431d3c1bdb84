//! GenICam industrial cameras (GigE Vision, USB3 Vision) through aravis 0.8 (feature `aravis`;
//! Debian `libaravis-dev`): the kind of NIR camera GROWSCREEN 3D uses. The exposure time and
//! gain of each capture are set through GenICam; one buffer is acquired per frame (Mono8 or
//! Mono16) and `frames` of them are averaged. The camera is chosen by its aravis device id
//! (`arv-tool-0.8` lists them), or the first found.

use std::ffi::{CStr, CString, c_char, c_double, c_int, c_void};

use phyllo::image::Image;
use phyllo::image::io::DynImage;

use crate::acquire::devices::{self, Camera, Clock, Exposure, Frame};
use crate::error::{Result, ScreenError};

#[repr(C)]
struct GError {
    domain: u32,
    code: c_int,
    message: *const c_char,
}

#[link(name = "aravis-0.8")]
#[link(name = "gobject-2.0")]
#[link(name = "glib-2.0")]
unsafe extern "C" {
    fn arv_camera_new(name: *const c_char, error: *mut *mut GError) -> *mut c_void;
    fn arv_camera_set_exposure_time(camera: *mut c_void, us: c_double, error: *mut *mut GError);
    fn arv_camera_set_gain(camera: *mut c_void, gain: c_double, error: *mut *mut GError);
    fn arv_camera_acquisition(
        camera: *mut c_void,
        timeout_us: u64,
        error: *mut *mut GError,
    ) -> *mut c_void;
    fn arv_camera_get_model_name(camera: *mut c_void, error: *mut *mut GError) -> *const c_char;
    fn arv_buffer_get_status(buffer: *mut c_void) -> c_int;
    fn arv_buffer_get_data(buffer: *mut c_void, size: *mut usize) -> *const c_void;
    fn arv_buffer_get_image_width(buffer: *mut c_void) -> c_int;
    fn arv_buffer_get_image_height(buffer: *mut c_void) -> c_int;
    fn arv_buffer_get_image_pixel_format(buffer: *mut c_void) -> u32;
    fn g_object_unref(object: *mut c_void);
    fn g_error_free(error: *mut GError);
}

/// GenICam pixel formats (PFNC).
const MONO8: u32 = 0x0108_0001;
const MONO16: u32 = 0x0110_0007;

/// Turns a GError into an error naming `what`; frees it.
fn take(what: &str, e: *mut GError) -> Result<()> {
    if e.is_null() {
        return Ok(());
    }
    // SAFETY: a non-null GError from aravis has a NUL-terminated message; freed once here.
    let text = unsafe {
        let t = CStr::from_ptr((*e).message).to_string_lossy().to_string();
        g_error_free(e);
        t
    };
    Err(ScreenError::invalid(
        "aravis camera",
        format!("{what}: {text}"),
    ))
}

/// A GenICam camera.
pub struct AravisCamera {
    camera: *mut c_void,
    model: String,
    clock: std::sync::Arc<dyn Clock>,
}

// SAFETY: the camera object is used from one thread at a time (`&mut self`).
unsafe impl Send for AravisCamera {}

impl AravisCamera {
    /// Opens the camera `id` (the first found when empty).
    pub fn open(id: &str, clock: std::sync::Arc<dyn Clock>) -> Result<Self> {
        let name = CString::new(id)
            .map_err(|_| ScreenError::invalid("camera.device", "contains a NUL byte"))?;
        let mut err = std::ptr::null_mut();
        // SAFETY: a NUL-terminated name (or NULL for the first camera) and an out-pointer.
        let camera = unsafe {
            arv_camera_new(
                if id.is_empty() {
                    std::ptr::null()
                } else {
                    name.as_ptr()
                },
                &mut err,
            )
        };
        take("open the camera", err)?;
        if camera.is_null() {
            return Err(ScreenError::invalid("aravis camera", "no camera found"));
        }
        let mut err = std::ptr::null_mut();
        // SAFETY: a live camera; the returned string belongs to it and is copied at once.
        let model = unsafe {
            let m = arv_camera_get_model_name(camera, &mut err);
            if m.is_null() {
                String::new()
            } else {
                CStr::from_ptr(m).to_string_lossy().to_string()
            }
        };
        let cam = Self {
            camera,
            model,
            clock,
        };
        take("read the model", err)?;
        Ok(cam)
    }

    fn frame(&mut self) -> Result<DynImage> {
        let mut err = std::ptr::null_mut();
        // SAFETY: a live camera; the buffer is read (and copied) before it is released.
        unsafe {
            let buf = arv_camera_acquisition(self.camera, 10_000_000, &mut err);
            take("acquire", err)?;
            if buf.is_null() {
                return Err(ScreenError::invalid(
                    "aravis camera",
                    "no buffer within 10 s",
                ));
            }
            let r = (|| {
                if arv_buffer_get_status(buf) != 0 {
                    return Err(ScreenError::invalid(
                        "aravis camera",
                        "the buffer is incomplete",
                    ));
                }
                let (w, h) = (
                    arv_buffer_get_image_width(buf).max(0) as usize,
                    arv_buffer_get_image_height(buf).max(0) as usize,
                );
                let mut size = 0usize;
                let data = arv_buffer_get_data(buf, &mut size).cast::<u8>();
                let bytes = std::slice::from_raw_parts(data, size);
                match arv_buffer_get_image_pixel_format(buf) {
                    MONO8 if size >= w * h => Ok(DynImage::GrayU8(
                        Image::from_vec(w, h, bytes[..w * h].to_vec())
                            .map_err(|e| ScreenError::invalid("aravis camera", e.to_string()))?,
                    )),
                    MONO16 if size >= 2 * w * h => Ok(DynImage::GrayU16(
                        Image::from_vec(
                            w,
                            h,
                            bytes[..2 * w * h]
                                .chunks_exact(2)
                                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                                .collect(),
                        )
                        .map_err(|e| ScreenError::invalid("aravis camera", e.to_string()))?,
                    )),
                    f => Err(ScreenError::invalid(
                        "aravis camera",
                        format!(
                            "pixel format 0x{f:08x} is not Mono8 or Mono16: set PixelFormat on the camera"
                        ),
                    )),
                }
            })();
            g_object_unref(buf);
            r
        }
    }
}

impl Camera for AravisCamera {
    fn name(&self) -> String {
        format!("aravis {}", self.model)
    }

    fn capture(&mut self, exposure: &Exposure) -> Result<Frame> {
        let mut err = std::ptr::null_mut();
        // SAFETY: a live camera and an out-pointer.
        unsafe { arv_camera_set_exposure_time(self.camera, exposure.exposure_us, &mut err) };
        take("set the exposure time", err)?;
        let mut err = std::ptr::null_mut();
        // SAFETY: as above.
        unsafe { arv_camera_set_gain(self.camera, exposure.gain, &mut err) };
        take("set the gain", err)?;
        let (name, clock) = (self.name(), self.clock.clone());
        devices::capture_averaged(name, &*clock, exposure, || self.frame())
    }
}

impl Drop for AravisCamera {
    fn drop(&mut self) {
        // SAFETY: the camera object was created in `open` and is released once.
        unsafe { g_object_unref(self.camera) };
    }
}
