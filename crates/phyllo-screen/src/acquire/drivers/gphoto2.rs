//! DSLRs through libgphoto2 (feature `gphoto2`; Debian `libgphoto2-dev`): the cameras of the
//! leaf-angle rig of §5.1 (two Nikon/Canon bodies in manual mode, triggered together). A
//! capture asks the camera to take a picture, downloads it, deletes it from the card and
//! decodes it (JPEG; set the camera to JPEG). Exposure time and gain are the camera's own
//! manual settings: set them on the body, as the dissertation did, so both cameras match.
//! The camera is chosen by its port (`usb:001,004`, from `gphoto2 --auto-detect`), or the
//! first found.

use std::ffi::{CStr, CString, c_char, c_int, c_ulong, c_void};

use phyllo::image::io::{self, ReadLimits};

use crate::acquire::devices::{self, Camera, Clock, Exposure, Frame};
use crate::error::{Result, ScreenError};

#[repr(C)]
struct CameraFilePath {
    name: [c_char; 128],
    folder: [c_char; 1024],
}

#[link(name = "gphoto2")]
#[link(name = "gphoto2_port")]
unsafe extern "C" {
    fn gp_context_new() -> *mut c_void;
    fn gp_context_unref(context: *mut c_void);
    fn gp_camera_new(camera: *mut *mut c_void) -> c_int;
    fn gp_camera_init(camera: *mut c_void, context: *mut c_void) -> c_int;
    fn gp_camera_exit(camera: *mut c_void, context: *mut c_void) -> c_int;
    fn gp_camera_unref(camera: *mut c_void) -> c_int;
    fn gp_camera_set_port_info(camera: *mut c_void, info: *mut c_void) -> c_int;
    fn gp_camera_capture(
        camera: *mut c_void,
        kind: c_int,
        path: *mut CameraFilePath,
        context: *mut c_void,
    ) -> c_int;
    fn gp_camera_file_get(
        camera: *mut c_void,
        folder: *const c_char,
        file: *const c_char,
        kind: c_int,
        camera_file: *mut c_void,
        context: *mut c_void,
    ) -> c_int;
    fn gp_camera_file_delete(
        camera: *mut c_void,
        folder: *const c_char,
        file: *const c_char,
        context: *mut c_void,
    ) -> c_int;
    fn gp_file_new(file: *mut *mut c_void) -> c_int;
    fn gp_file_unref(file: *mut c_void) -> c_int;
    fn gp_file_get_data_and_size(
        file: *mut c_void,
        data: *mut *const c_char,
        size: *mut c_ulong,
    ) -> c_int;
    fn gp_port_info_list_new(list: *mut *mut c_void) -> c_int;
    fn gp_port_info_list_load(list: *mut c_void) -> c_int;
    fn gp_port_info_list_lookup_path(list: *mut c_void, path: *const c_char) -> c_int;
    fn gp_port_info_list_get_info(list: *mut c_void, n: c_int, info: *mut *mut c_void) -> c_int;
    fn gp_port_info_list_free(list: *mut c_void) -> c_int;
    fn gp_result_as_string(result: c_int) -> *const c_char;
}

/// GP_CAPTURE_IMAGE.
const CAPTURE_IMAGE: c_int = 0;
/// GP_FILE_TYPE_NORMAL.
const FILE_NORMAL: c_int = 1;

fn check(what: &str, code: c_int) -> Result<()> {
    if code >= 0 {
        return Ok(());
    }
    // SAFETY: gp_result_as_string returns a static string for every code.
    let text = unsafe { CStr::from_ptr(gp_result_as_string(code)) }
        .to_string_lossy()
        .to_string();
    Err(ScreenError::invalid(
        "gphoto2 camera",
        format!("{what}: {text} ({code})"),
    ))
}

/// A camera through libgphoto2.
pub struct Gphoto2Camera {
    camera: *mut c_void,
    context: *mut c_void,
    port: String,
    clock: std::sync::Arc<dyn Clock>,
}

// SAFETY: the handles are used by one thread at a time (`&mut self`); libgphoto2 keeps no
// thread-local state for them.
unsafe impl Send for Gphoto2Camera {}

impl Gphoto2Camera {
    /// Opens the camera on `port` (the first found when empty).
    pub fn open(port: &str, clock: std::sync::Arc<dyn Clock>) -> Result<Self> {
        let mut camera = std::ptr::null_mut();
        // SAFETY: out-pointers to locals; every handle is released in Drop or on error.
        unsafe {
            let context = gp_context_new();
            check("create a camera", gp_camera_new(&mut camera))?;
            let cam = Self {
                camera,
                context,
                port: port.to_string(),
                clock,
            };
            if !port.is_empty() {
                let path = CString::new(port)
                    .map_err(|_| ScreenError::invalid("camera.device", "contains a NUL byte"))?;
                let mut list = std::ptr::null_mut();
                check("list ports", gp_port_info_list_new(&mut list))?;
                let r = (|| {
                    check("load ports", gp_port_info_list_load(list))?;
                    let n = gp_port_info_list_lookup_path(list, path.as_ptr());
                    check(&format!("find port {port}"), n)?;
                    let mut info = std::ptr::null_mut();
                    check(
                        "read the port",
                        gp_port_info_list_get_info(list, n, &mut info),
                    )?;
                    check("choose the port", gp_camera_set_port_info(cam.camera, info))
                })();
                gp_port_info_list_free(list);
                r?;
            }
            check(
                "open the camera (is one connected and switched on?)",
                gp_camera_init(cam.camera, cam.context),
            )?;
            Ok(cam)
        }
    }

    fn shoot(&mut self) -> Result<Vec<u8>> {
        let mut path = CameraFilePath {
            name: [0; 128],
            folder: [0; 1024],
        };
        // SAFETY: the handles are live; `path` and `file` are locals the library fills; the
        // data pointer is read before the file is released.
        unsafe {
            check(
                "capture",
                gp_camera_capture(self.camera, CAPTURE_IMAGE, &mut path, self.context),
            )?;
            let mut file = std::ptr::null_mut();
            check("create a file", gp_file_new(&mut file))?;
            let r = (|| {
                check(
                    "download",
                    gp_camera_file_get(
                        self.camera,
                        path.folder.as_ptr(),
                        path.name.as_ptr(),
                        FILE_NORMAL,
                        file,
                        self.context,
                    ),
                )?;
                let mut data = std::ptr::null();
                let mut size: c_ulong = 0;
                check(
                    "read the file",
                    gp_file_get_data_and_size(file, &mut data, &mut size),
                )?;
                Ok(std::slice::from_raw_parts(data.cast::<u8>(), size as usize).to_vec())
            })();
            gp_file_unref(file);
            let _ = gp_camera_file_delete(
                self.camera,
                path.folder.as_ptr(),
                path.name.as_ptr(),
                self.context,
            );
            r
        }
    }
}

impl Camera for Gphoto2Camera {
    fn name(&self) -> String {
        if self.port.is_empty() {
            "gphoto2 camera".into()
        } else {
            format!("gphoto2 camera on {}", self.port)
        }
    }

    fn capture(&mut self, exposure: &Exposure) -> Result<Frame> {
        let (name, clock) = (self.name(), self.clock.clone());
        devices::capture_averaged(name, &*clock, exposure, || {
            let bytes = self.shoot()?;
            Ok(
                io::decode_bytes(&bytes, "capture.jpg".as_ref(), &ReadLimits::default())
                    .map_err(phyllo::Error::from)?,
            )
        })
    }
}

impl Drop for Gphoto2Camera {
    fn drop(&mut self) {
        // SAFETY: the handles were created in `open` and are released once.
        unsafe {
            gp_camera_exit(self.camera, self.context);
            gp_camera_unref(self.camera);
            gp_context_unref(self.context);
        }
    }
}
