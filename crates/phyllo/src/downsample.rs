//! Working at a fraction of the cameras' resolution, as the dissertation does (§5.1: its
//! leaf-angle analysis runs at 1/5 of 3456 × 2304, 691 × 461 px): images averaged over k × k
//! blocks, and the rig, regions and reference points scaled with them, so that every
//! measurement stays in the geometry of the images it is made on.
//!
//! A pixel's centre `x` (0-based, centres at integers) becomes `(x + 0.5) / k − 0.5`; focal
//! lengths and skew divide by k; distortion, which acts on normalized coordinates, and the
//! rig's pose stay as they are.

use phyllo_camera::{Camera, Intrinsics, StereoRig};
use phyllo_image::{Image, Mask, RgbU8};

use crate::error::Result;

/// A pixel coordinate at 1/k.
pub fn coordinate(x: f64, k: usize) -> f64 {
    (x + 0.5) / k as f64 - 0.5
}

/// The image averaged over k × k blocks (the last partial row and column dropped).
pub fn rgb(image: &RgbU8, k: usize) -> RgbU8 {
    if k <= 1 {
        return image.clone();
    }
    let (w, h) = (image.width() / k, image.height() / k);
    let n = (k * k) as u32;
    Image::from_fn(w, h, |x, y| {
        let mut sum = [0u32; 3];
        for dy in 0..k {
            for dx in 0..k {
                let p = image[(x * k + dx, y * k + dy)];
                for c in 0..3 {
                    sum[c] += u32::from(p[c]);
                }
            }
        }
        sum.map(|s| ((s + n / 2) / n) as u8)
    })
}

/// A mask at 1/k: a block is set when any of its pixels is (an exclusion keeps its reach).
pub fn mask(mask: &Mask, k: usize) -> Mask {
    if k <= 1 {
        return mask.clone();
    }
    Image::from_fn(mask.width() / k, mask.height() / k, |x, y| {
        (0..k).any(|dy| (0..k).any(|dx| mask[(x * k + dx, y * k + dy)]))
    })
}

/// A camera at 1/k of its resolution.
pub fn camera(c: &Camera, k: usize) -> Result<Camera> {
    let i = &c.intrinsics;
    let s = k as f64;
    let mut intrinsics = Intrinsics::new(
        i.fx_px / s,
        i.fy_px / s,
        coordinate(i.cx_px, k),
        coordinate(i.cy_px, k),
    );
    intrinsics.skew_px = i.skew_px / s;
    Ok(Camera::new(
        c.width_px / k as u32,
        c.height_px / k as u32,
        intrinsics,
        c.distortion,
    )?)
}

/// A rig at 1/k.
pub fn rig(r: &StereoRig, k: usize) -> Result<StereoRig> {
    if k <= 1 {
        return Ok(*r);
    }
    Ok(StereoRig::new(
        camera(&r.left, k)?,
        camera(&r.right, k)?,
        r.right_from_left,
    )?)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;
    use phyllo_camera::Distortion;

    #[test]
    fn a_point_projects_to_the_scaled_pixel() {
        let c = Camera::new(
            3456,
            2304,
            Intrinsics::new(7000.0, 7000.0, 1727.5, 1151.5),
            Distortion::NONE,
        )
        .unwrap();
        let s = camera(&c, 5).unwrap();
        assert_eq!((s.width_px, s.height_px), (691, 460));
        // A point at (x, y, z) mm: full-resolution pixel u, scaled pixel (u + 0.5)/5 − 0.5.
        let (x, y, z) = (120.0, -40.0, 900.0);
        let u = c.intrinsics.fx_px * x / z + c.intrinsics.cx_px;
        let us = s.intrinsics.fx_px * x / z + s.intrinsics.cx_px;
        assert!((us - coordinate(u, 5)).abs() < 1e-9);
        let v = c.intrinsics.fy_px * y / z + c.intrinsics.cy_px;
        let vs = s.intrinsics.fy_px * y / z + s.intrinsics.cy_px;
        assert!((vs - coordinate(v, 5)).abs() < 1e-9);
        let img = Image::from_fn(10, 10, |x, _| [if x < 5 { 0 } else { 200 }, 10, 20]);
        let small = rgb(&img, 5);
        assert_eq!(small.size(), (2, 2));
        assert_eq!(small[(0, 0)], [0, 10, 20]);
        assert_eq!(small[(1, 1)], [200, 10, 20]);
    }
}
