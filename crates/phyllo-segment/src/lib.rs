//! `phyllo-segment`: which pixels are leaves, and which leaf.
//!
//! - [`foliage`]: HSV colour thresholds with the dissertation's bounds (H 49°–169°, S 19.6 %–100 %,
//!   V 13.7 %–100 %, §5.1), then binary opening and closing.
//! - [`felzenszwalb`]: graph-based segmentation (Felzenszwalb & Huttenlocher 2004) with the
//!   dissertation's σ = 0.5, k = 100, min size = 100, as scikit-image's `felzenszwalb` defines its
//!   parameters.
//! - [`surfaces`]: segments split where the disparity steps (one surface per segment).
//! - [`discs`]: the leaf-disc segmentation of GROWSCREEN 3D (Biskup 2009, §5.4): flat field,
//!   thresholds, erosion, radial disc bound, pair matching, tracking, crops.

pub mod discs;
pub mod felzenszwalb;
pub mod foliage;
pub mod surfaces;
