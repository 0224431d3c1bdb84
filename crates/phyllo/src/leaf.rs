//! Leaf patches: the 3D points of labelled image regions, their planes and angles.
//!
//! A patch is a set of pixels of the (rectified) left image with a label (a segment, a manual
//! polygon, a synthetic object id). Its points come from the point map, its plane from the
//! seeded RANSAC + PCA fit of [`phyllo_geometry::plane`], its 3D area from the triangles of
//! the pixel grid ([`phyllo_geometry::area`]).

use std::collections::BTreeMap;

use nalgebra::Vector3;
use phyllo_geometry::plane::{PlaneFit, RansacParams, fit_plane};
use phyllo_image::Image;

/// One patch's geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// The label.
    pub id: u32,
    /// Pixels of the patch with a valid 3D point.
    pub pixels_with_points: usize,
    /// Pixels of the patch.
    pub pixels: usize,
    /// The plane, when at least 3 points were found.
    pub plane: Option<PlaneFit>,
    /// 3D area of the patch surface (mm²), full-resolution grid.
    pub area_mm2: f64,
}

/// Fits a plane to every labelled patch of a point map (label 0 = none).
pub fn fit_patches(
    points: &Image<[f32; 3]>,
    labels: &Image<u32>,
    ransac: &RansacParams,
) -> Vec<Patch> {
    let (w, h) = points.size();
    let mut groups: BTreeMap<u32, (usize, Vec<Vector3<f64>>)> = BTreeMap::new();
    for y in 0..h {
        for x in 0..w {
            let id = labels[(x, y)];
            if id == 0 {
                continue;
            }
            let e = groups.entry(id).or_default();
            e.0 += 1;
            let p = points[(x, y)];
            if p.iter().all(|v| v.is_finite()) {
                e.1.push(Vector3::new(
                    f64::from(p[0]),
                    f64::from(p[1]),
                    f64::from(p[2]),
                ));
            }
        }
    }
    groups
        .into_iter()
        .map(|(id, (pixels, pts))| {
            let mask = labels.map(|l| l == id);
            let (area_mm2, _) = phyllo_geometry::area::surface_area_mm2(points, &mask, 1);
            Patch {
                id,
                pixels_with_points: pts.len(),
                pixels,
                plane: fit_plane(
                    &pts,
                    &RansacParams {
                        seed: ransac.seed ^ u64::from(id),
                        ..*ransac
                    },
                ),
                area_mm2,
            }
        })
        .collect()
}
