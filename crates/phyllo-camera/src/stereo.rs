//! Two cameras and the pose between them.

use nalgebra::{Isometry3, Vector3};

use crate::error::{CameraError, Result, check_finite};
use crate::model::Camera;

/// A stereo rig: two cameras and `right_from_left`, which maps points of the left camera's
/// frame into the right camera's frame (translation in mm; OpenCV's `R`, `T`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoRig {
    /// The reference camera.
    pub left: Camera,
    /// The second camera.
    pub right: Camera,
    /// Pose of the left frame in the right frame.
    pub right_from_left: Isometry3<f64>,
}

impl StereoRig {
    /// A rig, with every parameter checked.
    pub fn new(left: Camera, right: Camera, right_from_left: Isometry3<f64>) -> Result<Self> {
        left.validate()?;
        right.validate()?;
        let t = right_from_left.translation.vector;
        for (name, v) in [("T[0]", t.x), ("T[1]", t.y), ("T[2]", t.z)] {
            check_finite(name, v)?;
        }
        let q = right_from_left.rotation.quaternion();
        check_finite("R", q.w + q.i + q.j + q.k)?;
        if t.norm() == 0.0 {
            return Err(CameraError::InvalidParameter {
                name: "T".into(),
                value: 0.0,
                reason: "baseline must not be zero",
            });
        }
        Ok(Self {
            left,
            right,
            right_from_left,
        })
    }

    /// Baseline: distance between the optical centres (mm).
    pub fn baseline_mm(&self) -> f64 {
        self.right_from_left.translation.vector.norm()
    }

    /// Angle between the two optical axes (degrees): 0 for a parallel rig.
    pub fn convergence_deg(&self) -> f64 {
        let z_right_in_left = self.right_from_left.rotation.inverse() * Vector3::z();
        z_right_in_left.angle(&Vector3::z()).to_degrees()
    }

    /// A parallel rig of two identical cameras, the right one `baseline_mm` along the left
    /// camera's +x axis (as a rectified pair: disparity d = f·b/Z).
    pub fn parallel(camera: Camera, baseline_mm: f64) -> Result<Self> {
        Self::new(
            camera,
            camera,
            Isometry3::translation(-baseline_mm, 0.0, 0.0),
        )
    }
}
