//! USB and other Video4Linux2 cameras through libv4l2 (feature `v4l2`; Debian `libv4l-dev`),
//! which converts every camera's pixel format to 8-bit grey and emulates `read()` on drivers
//! that only stream. The device is a V4L2 node (`/dev/video0` when empty). The camera is asked
//! for 1280 × 960 (the dissertation's size) and gives its nearest; manual exposure is asked for
//! through `V4L2_CID_EXPOSURE_ABSOLUTE` (units of 100 µs) where the camera has it.

use std::ffi::{CString, c_char, c_int, c_ulong, c_void};

use phyllo::image::Image;
use phyllo::image::io::DynImage;

use crate::acquire::devices::{self, Camera, Clock, Exposure, Frame};
use crate::error::{Result, ScreenError};

#[link(name = "v4l2")]
unsafe extern "C" {
    fn v4l2_open(file: *const c_char, oflag: c_int, ...) -> c_int;
    fn v4l2_close(fd: c_int) -> c_int;
    fn v4l2_ioctl(fd: c_int, request: c_ulong, ...) -> c_int;
    fn v4l2_read(fd: c_int, buffer: *mut c_void, n: usize) -> isize;
}

/// `struct v4l2_format` (208 bytes on 64-bit Linux): the buffer type, then the 200-byte union
/// at offset 8 whose `pix` member starts with width, height, pixelformat, field, bytesperline,
/// sizeimage (u32 each).
#[repr(C, align(8))]
struct Format {
    kind: u32,
    pad: u32,
    pix: [u32; 50],
}

/// `struct v4l2_control`.
#[repr(C)]
struct Control {
    id: u32,
    value: i32,
}

const VIDIOC_S_FMT: c_ulong = 0xC0D0_5605;
const VIDIOC_S_CTRL: c_ulong = 0xC008_561C;
const BUF_TYPE_VIDEO_CAPTURE: u32 = 1;
const PIX_FMT_GREY: u32 = u32::from_le_bytes(*b"GREY");
const FIELD_NONE: u32 = 1;
const CID_EXPOSURE_AUTO: u32 = 0x009a_0901;
const CID_EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
const EXPOSURE_MANUAL: i32 = 1;
const O_RDWR: c_int = 2;

/// A V4L2 camera.
pub struct V4l2Camera {
    fd: c_int,
    path: String,
    width: usize,
    height: usize,
    clock: std::sync::Arc<dyn Clock>,
}

impl V4l2Camera {
    /// Opens `path` (`/dev/video0` when empty) for 8-bit grey capture.
    pub fn open(path: &str, clock: std::sync::Arc<dyn Clock>) -> Result<Self> {
        let path = if path.is_empty() { "/dev/video0" } else { path };
        let c = CString::new(path)
            .map_err(|_| ScreenError::invalid("camera.device", "contains a NUL byte"))?;
        // SAFETY: a NUL-terminated path.
        let fd = unsafe { v4l2_open(c.as_ptr(), O_RDWR) };
        if fd < 0 {
            return Err(ScreenError::io(
                "open",
                path,
                std::io::Error::last_os_error(),
            ));
        }
        let mut cam = Self {
            fd,
            path: path.to_string(),
            width: 0,
            height: 0,
            clock,
        };
        let mut f = Format {
            kind: BUF_TYPE_VIDEO_CAPTURE,
            pad: 0,
            pix: [0; 50],
        };
        f.pix[0] = 1280;
        f.pix[1] = 960;
        f.pix[2] = PIX_FMT_GREY;
        f.pix[3] = FIELD_NONE;
        // SAFETY: an open descriptor and a struct of the size and layout VIDIOC_S_FMT names.
        if unsafe { v4l2_ioctl(fd, VIDIOC_S_FMT, &mut f as *mut Format) } < 0 {
            return Err(ScreenError::invalid(
                format!("V4L2 camera {path}"),
                format!(
                    "cannot set 8-bit grey capture: {}",
                    std::io::Error::last_os_error()
                ),
            ));
        }
        if f.pix[2] != PIX_FMT_GREY {
            return Err(ScreenError::invalid(
                format!("V4L2 camera {path}"),
                "gives no 8-bit grey images",
            ));
        }
        cam.width = f.pix[0] as usize;
        cam.height = f.pix[1] as usize;
        Ok(cam)
    }

    fn control(&mut self, id: u32, value: i32) -> bool {
        let mut c = Control { id, value };
        // SAFETY: an open descriptor and a `struct v4l2_control`.
        unsafe { v4l2_ioctl(self.fd, VIDIOC_S_CTRL, &mut c as *mut Control) >= 0 }
    }

    fn frame(&mut self) -> Result<DynImage> {
        let mut buf = vec![0u8; self.width * self.height];
        // SAFETY: the buffer holds the `width × height` bytes asked for.
        let n = unsafe { v4l2_read(self.fd, buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            return Err(ScreenError::io(
                "read",
                &self.path,
                std::io::Error::last_os_error(),
            ));
        }
        if (n as usize) < buf.len() {
            return Err(ScreenError::invalid(
                format!("V4L2 camera {}", self.path),
                format!("a short frame: {n} of {} bytes", buf.len()),
            ));
        }
        Ok(DynImage::GrayU8(
            Image::from_vec(self.width, self.height, buf)
                .map_err(|e| ScreenError::invalid("V4L2 camera", e.to_string()))?,
        ))
    }
}

impl Camera for V4l2Camera {
    fn name(&self) -> String {
        format!("V4L2 {} {}x{}", self.path, self.width, self.height)
    }

    fn capture(&mut self, exposure: &Exposure) -> Result<Frame> {
        // Manual exposure where the camera has it; otherwise its own.
        if self.control(CID_EXPOSURE_AUTO, EXPOSURE_MANUAL) {
            let _ = self.control(
                CID_EXPOSURE_ABSOLUTE,
                (exposure.exposure_us / 100.0).round() as i32,
            );
        }
        let (name, clock) = (self.name(), self.clock.clone());
        devices::capture_averaged(name, &*clock, exposure, || self.frame())
    }
}

impl Drop for V4l2Camera {
    fn drop(&mut self) {
        // SAFETY: the descriptor was opened in `open` and is closed once.
        unsafe { v4l2_close(self.fd) };
    }
}
