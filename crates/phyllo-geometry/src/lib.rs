//! `phyllo-geometry`: point clouds, planes, angles and areas. So far:
//!
//! - [`plane`]: seeded RANSAC plane fits refined by PCA, model error and inlier share; zenith
//!   and azimuth against a reference frame; dihedral angles.
//! - [`mosaic`]: pan/tilt views fused into one world frame, block-mean meshes, height maps.
//! - [`area`]: 3D surface areas: the mesh of the pixel grid (one routine, two boundary rules)
//!   and the footprint of pixels on a fitted plane.
//! - [`ply`]: point clouds (position in mm, colour, confidence, optional normals) as binary
//!   little-endian PLY, the format MeshLab, CloudCompare and Open3D read; and a reader for
//!   the files phyllo writes (binary little-endian or ASCII, vertex elements).

pub mod area;
pub mod mosaic;
pub mod plane;
pub mod ply;
