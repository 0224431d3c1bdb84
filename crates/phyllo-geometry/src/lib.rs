//! `phyllo-geometry`: point clouds and their files. So far:
//!
//! - [`ply`]: point clouds (position in mm, colour, confidence, optional normals) as binary
//!   little-endian PLY, the format MeshLab, CloudCompare and Open3D read; and a reader for
//!   the files phyllo writes (binary little-endian or ASCII, vertex elements).

pub mod ply;
